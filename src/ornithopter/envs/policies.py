"""Baseline policies of the flight environments, one interface: ``policy(observation) -> action``.

* ``"lqr"`` — the periodic-LQR autopilot (:func:`ornithopter.linear.design_autopilot`, inputs
  tail pitch, tail roll and stroke amplitude) as an expert: δu = −K(s) δx with the gain
  table K(s) and the orbit x*(s) interpolated at the observed stroke phase s, held over
  the control period;
* ``"pid"`` — the same inputs from fixed gains: the cycle average of the LQR gains on the
  rigid-body errors and the tail joints' angles and rates (proportional and rate terms, no
  phase schedule, no feedback of the flapping wings' joints), plus integral action on the
  altitude and heading errors;
* a policy file (``.npz``) — a multilayer perceptron run with NumPy alone (weights as plain
  arrays, observation normalisation, and, for a residual policy, the base policy whose
  action it corrects): what ``tools/train_policy.py`` exports from Stable-Baselines3.

Policies with memory (the PID's integrators) have ``reset()``; call it at each episode's start
(:func:`ornithopter.envs.evaluation.run_episode` does).
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from ..errors import InputError
from ._flight import expert_design
from .core import ACTION_SCALE

__all__ = ["make_policy", "POLICY_FORMAT"]

#: Format tag of a policy file.
POLICY_FORMAT = "ornithopter-mlp-1"
#: The shipped learned policy of Ornithopter/LevelFlight-v0 and its siblings (a residual on the LQR expert).
SHIPPED_POLICY = Path(__file__).parent / "data" / "residual_ppo.npz"


def _unwrapped(env):
    from .core import OrnithopterEnv

    base = getattr(env, "unwrapped", env)
    if not isinstance(base, OrnithopterEnv):
        raise InputError("env", type(env).__name__, "must be an ornithopter environment (OrnithopterEnv)")
    return base


def _interp_table(table, s):
    """Linear interpolation of a periodic table (N, ...) at phase s in [0, 1)."""
    N = table.shape[0]
    x = s * N
    k0 = int(math.floor(x)) % N
    f = x - math.floor(x)
    return (1.0 - f) * table[k0] + f * table[(k0 + 1) % N]


class _Expert:
    """What the LQR and PID policies share: the orbit tables and the map from inputs to actions."""

    def __init__(self, env):
        base = _unwrapped(env)
        if base.action_mode != "commands":
            raise InputError("policy", type(self).__name__.lower(), "needs an environment with action_mode='commands'")
        self.env = base
        ap = expert_design(base.flight)
        self.orbit = np.asarray(ap.orbit, float)          # (N, nx) [u v w p q r Φ Θ θ θ̇ Ψ h]
        self.gains = np.asarray(ap.gains, float)          # (N, nu, nx)
        self.limits = np.asarray(ap.limits, float)
        self.n = n = base.n
        self.nx = self.orbit.shape[1]
        # heading and altitude of the orbit relative to its start (the environment's command origin)
        self.orbit_rel = self.orbit.copy()
        self.orbit_rel[:, -2] -= self.orbit[0, -2]
        self.orbit_rel[:, -1] -= self.orbit[0, -1]
        # which action each input drives, and its scale
        names = ("tail_pitch", "tail_roll", "stroke_amplitude")
        self.slots = np.array([0, 1, 2])
        self.scale = ACTION_SCALE[self.slots]
        self.phase0 = base._phase0
        self.names = names

    def state_error(self, obs, *, scheduled: bool = True):
        """δx (nx,) of the observation from the orbit at its stroke phase (or from the orbit's cycle mean)."""
        n = self.n
        obs = np.asarray(obs, dtype=float)
        phi = math.atan2(obs[10 + 2 * n], obs[11 + 2 * n])
        s = ((phi - self.phase0) / (2.0 * math.pi)) % 1.0
        ref = _interp_table(self.orbit_rel, s) if scheduled else self.orbit_rel.mean(axis=0)
        dx = np.empty(self.nx)
        dx[0:8] = obs[0:8] - ref[0:8]
        dx[8:8 + 2 * n] = obs[10:10 + 2 * n] - ref[8:8 + 2 * n]
        dx[-2] = obs[8] - ref[-2]
        dx[-1] = obs[9] - ref[-1]
        return dx, s

    def action(self, du):
        du = np.clip(du, -self.limits, self.limits)
        a = np.zeros(len(ACTION_SCALE), dtype=np.float32)
        a[self.slots] = np.clip(du / self.scale, -1.0, 1.0)
        return a


class LQRPolicy(_Expert):
    """The periodic-LQR expert (module documentation)."""

    def __call__(self, obs):
        dx, s = self.state_error(obs)
        K = _interp_table(self.gains, s)
        return self.action(-K @ dx)


class PIDPolicy(_Expert):
    """Fixed-gain PID on the rigid-body and tail errors (module documentation).

    The defaults are the ``"pid"`` baseline; the keywords are the knobs its tuning search
    turned (docs/learning.md, "Baselines").

    Parameters
    ----------
    env : OrnithopterEnv
    integral_time : float [s]
        The integral terms' gain is the proportional gain over this time.
    inner, altitude, heading : float
        Scales of the cycle-averaged LQR gains: on the rigid-body and tail errors, on the
        altitude error and on the heading error (their integral terms scale with them).
    scheduled : bool
        Take the errors from the orbit at the observed stroke phase (True) or from the orbit's
        cycle mean (False); the gains are fixed either way.
    """

    def __init__(self, env, *, integral_time: float = 2.0, inner: float = 1.0, altitude: float = 1.0,
                 heading: float = 1.0, scheduled: bool = False):
        super().__init__(env)
        Kbar = self.gains.mean(axis=0)
        n = self.n
        keep = np.ones(self.nx, bool)
        stroke = self.env.flight.stroke
        keep[8:8 + n][stroke] = False                     # no feedback of the flapping joints
        keep[8 + n:8 + 2 * n][stroke] = False
        self.K = Kbar * keep
        self.K[:, :-2] *= float(inner)                    # the states end [..., Ψ, h]
        self.K[:, -2] *= float(heading)
        self.K[:, -1] *= float(altitude)
        self.Ki = np.zeros_like(self.K)
        self.Ki[:, -2:] = self.K[:, -2:] / float(integral_time)
        self.scheduled = bool(scheduled)
        self.dt = self.env.dt
        self.reset()

    def reset(self):
        """Clear the integrators (at an episode's start)."""
        self.integral = np.zeros(self.nx)

    def __call__(self, obs):
        dx, _ = self.state_error(obs, scheduled=self.scheduled)
        self.integral[-2:] += dx[-2:] * self.dt
        return self.action(-(self.K @ dx) - self.Ki @ self.integral)


class MLPPolicy:
    """A multilayer perceptron from a policy file, run with NumPy (module documentation).

    Parameters
    ----------
    path : path-like
        The ``.npz`` file (``tools/train_policy.py`` writes it).
    env : OrnithopterEnv
        The environment it acts in (its base policy, for a residual, is built on it).
    """

    def __init__(self, path, env):
        path = Path(path)
        base_env = _unwrapped(env)
        try:
            with np.load(path, allow_pickle=False) as f:
                data = {k: f[k] for k in f.files}
        except (OSError, ValueError) as exc:
            raise InputError("policy", str(path), f"cannot be read as a policy file (.npz): {exc}") from None
        fmt = str(data.get("format", ""))
        if fmt != POLICY_FORMAT:
            raise InputError("policy", str(path), f"format is {fmt!r}, expected {POLICY_FORMAT!r}")
        layers = int(data["n_layers"])
        self.weights = [np.asarray(data[f"W{k}"], float) for k in range(layers)]
        self.biases = [np.asarray(data[f"b{k}"], float) for k in range(layers)]
        self.obs_mean = np.asarray(data["obs_mean"], float)
        self.obs_std = np.sqrt(np.asarray(data["obs_var"], float) + float(data["obs_epsilon"]))
        self.clip_obs = float(data["clip_obs"])
        self.residual_scale = float(data["residual_scale"])
        n_obs = base_env.observation_space.shape[0]
        n_act = base_env.action_space.shape[0]
        if self.weights[0].shape[1] != n_obs or self.weights[-1].shape[0] != n_act:
            raise InputError("policy", str(path), f"the network maps {self.weights[0].shape[1]} observations to "
                             f"{self.weights[-1].shape[0]} actions, the environment has {n_obs} and {n_act}")
        base = str(data["base"])
        self.base_name = base
        self.base = None if base == "none" else make_policy(base, env)
        self.path = path
        self.metadata = {k: str(data[k]) for k in ("env_id", "algorithm", "trained") if k in data}

    def reset(self):
        if self.base is not None and hasattr(self.base, "reset"):
            self.base.reset()

    def network(self, obs):
        """The network's output (n_act,) for an observation (before the base policy and clipping)."""
        x = np.clip((np.asarray(obs, float) - self.obs_mean) / self.obs_std, -self.clip_obs, self.clip_obs)
        for W, b in zip(self.weights[:-1], self.biases[:-1]):
            x = np.tanh(W @ x + b)
        return self.weights[-1] @ x + self.biases[-1]

    def __call__(self, obs):
        out = self.network(obs)
        if self.base is not None:
            a = np.asarray(self.base(obs), float) + self.residual_scale * np.clip(out, -1.0, 1.0)
        else:
            a = out
        return np.clip(a, -1.0, 1.0).astype(np.float32)


def make_policy(name_or_file, env):
    """A baseline policy ``policy(observation) -> action`` for ``env``.

    Parameters
    ----------
    name_or_file : {"lqr", "pid", "learned"} or path-like
        ``"lqr"`` the periodic-LQR expert, ``"pid"`` the fixed-gain PID, ``"learned"`` the shipped
        learned policy (a residual on the LQR expert), or the path of a policy file (``.npz``).
    env : gymnasium.Env
        An ornithopter environment (``gymnasium.make("Ornithopter/...")`` or :class:`OrnithopterEnv`).

    Returns
    -------
    callable
        ``policy(obs (n_obs,)) -> action (n_act,) float32``; ``policy.reset()`` when it has memory.

    Raises
    ------
    InputError
        An unknown name, a missing or unreadable policy file, or an environment the policy does not fit.
    """
    if isinstance(name_or_file, str) and name_or_file in ("lqr", "pid", "learned"):
        if name_or_file == "lqr":
            return LQRPolicy(env)
        if name_or_file == "pid":
            return PIDPolicy(env)
        return MLPPolicy(SHIPPED_POLICY, env)
    if not isinstance(name_or_file, (str, os.PathLike)):
        raise InputError("policy", repr(name_or_file), "must be 'lqr', 'pid', 'learned' or the path of a .npz file")
    path = Path(name_or_file)
    if not path.is_file():
        raise InputError("policy", str(path), "no such policy file (or use 'lqr', 'pid', 'learned')")
    return MLPPolicy(path, env)
