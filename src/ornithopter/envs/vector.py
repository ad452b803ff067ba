"""A batched vector environment: many flights stepped together, on all cores, in one process.

:class:`OrnithopterVectorEnv` is a :class:`gymnasium.vector.VectorEnv` of ``num_envs``
:class:`~ornithopter.envs.OrnithopterEnv` flights sharing one trim. A step hands the flights
to a pool of threads, a slice each; their compiled integrations release the GIL, so the
flights advance in parallel (the Python around them — actions, observations, rewards —
still takes turns). Autoreset follows Gymnasium's default ``NEXT_STEP`` mode: the step after
an episode ends resets that flight (its action ignored, reward 0).
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor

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
        self._pool = ThreadPoolExecutor(self.workers) if self.workers > 1 else None
        self._slices = [range(k, self.num_envs, self.workers) for k in range(self.workers)]
        self._needs_reset = np.zeros(self.num_envs, dtype=bool)
        self._obs = np.zeros((self.num_envs,) + e0.observation_space.shape, dtype=np.float32)

    def _map(self, fn):
        if self._pool is None:
            return [fn(i) for i in range(self.num_envs)]
        out = [None] * self.num_envs

        def run(indices):
            for i in indices:
                out[i] = fn(i)

        list(self._pool.map(run, self._slices))
        return out

    def reset(self, *, seed=None, options=None):
        """Reset every flight; ``seed`` an int (flight i gets seed + i) or a list of seeds."""
        if seed is None:
            seeds = [None] * self.num_envs
        elif isinstance(seed, (int, np.integer)):
            seeds = [int(seed) + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
        results = self._map(lambda i: self.envs[i].reset(seed=seeds[i], options=options))
        infos = {}
        for i, (obs, info) in enumerate(results):
            self._obs[i] = obs
            infos = self._add_info(infos, info, i)
        self._needs_reset[:] = False
        return self._obs.copy(), infos

    def step(self, actions):
        actions = np.asarray(actions)

        def one(i):
            env = self.envs[i]
            if self._needs_reset[i]:
                obs, info = env.reset()
                return obs, 0.0, False, False, info
            return env.step(actions[i])

        results = self._map(one)
        rewards = np.zeros(self.num_envs)
        terminated = np.zeros(self.num_envs, dtype=bool)
        truncated = np.zeros(self.num_envs, dtype=bool)
        infos = {}
        for i, (obs, r, term, trunc, info) in enumerate(results):
            self._obs[i] = obs
            rewards[i], terminated[i], truncated[i] = r, term, trunc
            infos = self._add_info(infos, info, i)
        self._needs_reset = terminated | truncated
        return self._obs.copy(), rewards, terminated, truncated, infos

    def close_extras(self, **kwargs):
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None
