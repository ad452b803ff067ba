"""A batched vector environment: many flights stepped together, on all cores, in one process.

:class:`OrnithopterVectorEnv` is a :class:`gymnasium.vector.VectorEnv` of ``num_envs``
:class:`~ornithopter.envs.OrnithopterEnv` flights sharing one trim. The flights are split
into ``workers`` slices; at each step the calling thread steps the first slice and one
long-lived thread each of the others. A flight's step is three compiled calls (the action
onto the joint reference, the integration, the observation, reward and checks) that release
the GIL, with a few microseconds of Python between them, so the threads overlap almost all
of the step. The batched infos are assembled from the flights' numbers directly.
Autoreset follows Gymnasium's default ``NEXT_STEP`` mode: the step after an episode ends
resets that flight (its action ignored, reward 0).
"""

from __future__ import annotations

import os
import threading
import weakref

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from .core import OrnithopterEnv

__all__ = ["OrnithopterVectorEnv"]


class OrnithopterVectorEnv(VectorEnv):
    """``num_envs`` flights of one task stepped together (module documentation).

    Parameters
    ----------
    num_envs : int
    task : str
        As :class:`~ornithopter.envs.OrnithopterEnv`; further keywords go to it too.
    workers : int, optional
        Threads (default: the machine's cores, at most ``num_envs``).
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, num_envs: int = 2, task: str = "level_flight", *, workers: int | None = None, **kwargs):
        if int(num_envs) < 1:
            from ..errors import InputError

            raise InputError("num_envs", num_envs, "must be at least 1")
        kwargs.pop("render_mode", None)
        self.num_envs = int(num_envs)
        self.envs = [OrnithopterEnv(task, **kwargs) for _ in range(self.num_envs)]
        e0 = self.envs[0]
        self.single_observation_space = e0.observation_space
        self.single_action_space = e0.action_space
        self.observation_space = batch_space(e0.observation_space, self.num_envs)
        self.action_space = batch_space(e0.action_space, self.num_envs)
        self.render_mode = None
        w = (os.cpu_count() or 1) if workers is None else int(workers)
        self.workers = max(1, min(w, self.num_envs))
        self._slices = [range(k, self.num_envs, self.workers) for k in range(self.workers)]
        self._needs_reset = np.zeros(self.num_envs, dtype=bool)
        self._obs = np.zeros((self.num_envs,) + e0.observation_space.shape, dtype=np.float32)
        self._rewards = np.zeros(self.num_envs)
        self._terminated = np.zeros(self.num_envs, dtype=bool)
        self._truncated = np.zeros(self.num_envs, dtype=bool)
        self._infos = [None] * self.num_envs
        self._threads = [_Worker(self._slices[k]) for k in range(1, self.workers)]
        # the workers end with the environment, closed or not
        self._finalizer = weakref.finalize(self, _stop_workers, self._threads)

    def _map(self, fn):
        """``fn(i)`` for every flight, the slices in parallel: the first in this thread, the others in the workers."""
        for w in self._threads:
            w.start_job(fn)
        error = None
        try:
            for i in self._slices[0]:
                fn(i)
        except BaseException as exc:   # wait for the workers before raising
            error = exc
        for w in self._threads:
            exc = w.wait()
            error = error or exc
        if error is not None:
            raise error

    def _batched_infos(self):
        """The flights' infos in Gymnasium's vector form (``key`` arrays and ``_key`` masks)."""
        infos = self._infos
        if any(info.keys() != _INFO_KEYS for info in infos):   # sensor tables or other extras: Gymnasium's merge
            out = {}
            for i, info in enumerate(infos):
                out = self._add_info(out, info, i)
            return out
        everyone = np.ones(self.num_envs, dtype=bool)
        out = {}
        for key in _FLOAT_KEYS:
            out[key] = np.array([info[key] for info in infos], dtype=float)
            out["_" + key] = everyone.copy()
        reasons = np.full(self.num_envs, None, dtype=object)
        reasons[:] = [info["reason"] for info in infos]
        out["reason"], out["_reason"] = reasons, everyone.copy()
        return out

    def reset(self, *, seed=None, options=None):
        """Reset every flight; ``seed`` an int (flight i gets seed + i) or a list of seeds."""
        if seed is None:
            seeds = [None] * self.num_envs
        elif isinstance(seed, (int, np.integer)):
            seeds = [int(seed) + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)

        def one(i):
            self._obs[i], self._infos[i] = self.envs[i].reset(seed=seeds[i], options=options)

        self._map(one)
        self._needs_reset[:] = False
        return self._obs.copy(), self._batched_infos()

    def step(self, actions):
        actions = np.asarray(actions)
        obs, rewards, infos = self._obs, self._rewards, self._infos
        terminated, truncated, needs_reset = self._terminated, self._truncated, self._needs_reset

        def one(i):
            env = self.envs[i]
            if needs_reset[i]:
                obs[i], infos[i] = env.reset()
                rewards[i], terminated[i], truncated[i] = 0.0, False, False
            else:
                obs[i], rewards[i], terminated[i], truncated[i], infos[i] = env.step(actions[i])

        self._map(one)
        np.logical_or(terminated, truncated, out=needs_reset)
        return obs.copy(), rewards.copy(), terminated.copy(), truncated.copy(), self._batched_infos()

    def close_extras(self, **kwargs):
        self._finalizer()
        self._threads = []


def _stop_workers(workers):
    for w in workers:
        w.stop()


#: The float entries of a flight's step info.
_FLOAT_KEYS = ("t", "altitude_error", "heading_error", "airspeed_error")
#: The keys of a flight's info in the state observation modes.
_INFO_KEYS = {*_FLOAT_KEYS, "reason"}
#: A worker's job that ends its thread.
_STOP = object()


class _Worker:
    """A long-lived thread that runs a job over its slice of flights when told to."""

    def __init__(self, indices):
        self.indices = indices
        self._go = threading.Event()
        self._done = threading.Event()
        self._job = None
        self._error = None
        self._thread = threading.Thread(target=self._loop, daemon=True, name="ornithopter-vector-env")
        self._thread.start()

    def _loop(self):
        while True:
            self._go.wait()
            self._go.clear()
            job, self._job = self._job, None
            if job is _STOP:
                self._done.set()
                return
            try:
                for i in self.indices:
                    job(i)
            except BaseException as exc:
                self._error = exc
            del job
            self._done.set()

    def start_job(self, job):
        self._job, self._error = job, None
        self._done.clear()
        self._go.set()

    def wait(self):
        self._done.wait()
        return self._error

    def stop(self):
        if self._thread.is_alive():
            self.start_job(_STOP)
            self._thread.join()
