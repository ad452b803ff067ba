"""The numerics of an environment step around its integration, compiled: actions in, observation, reward and checks out.

A control step of :class:`~ornithopter.envs.OrnithopterEnv` is one compiled integration
(:meth:`ornithopter.sim.stepper.Stepper.advance_code`) between two compiled calls of this
module — :func:`apply_action` (the action onto the packed joint reference or joint torques)
and :func:`finish_step` (the observation, the commands, the reward and the termination
checks) — so the Python of a step is a handful of calls, not the arithmetic itself.
The functions release the GIL, as the integration does, so the flights of a vector
environment's threads overlap in them too.

The environment's per-episode numbers live in one float64 array ``num`` (indices ``N_*``):
the stroke's current angular frequency and phase offset, the trim's, the altitude origin,
the altitude and heading commands and the trim's mean airspeed.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..layout import P_ETA, P_THETA, P_Z, V_THETA

__all__: list[str] = []

#: Indices of the environment's numbers ``num``: stroke ω [rad/s] and phase offset φ₀ [rad] now, the
#: trim's ω, the altitude origin h₀ [m], the altitude and heading commands' totals [m, rad], the trim's
#: mean body u [m/s], and whether the episode follows a waypoint path (1.0) or not (0.0).
N_OMEGA, N_PHASE, N_OMEGA0, N_H0, N_ALT, N_HEADING, N_MEAN_U, N_PATH = range(8)
N_SIZE = 8

#: Indices of a step's scalar outputs ``out``: altitude, heading and airspeed errors [m, rad, m/s], reward.
O_ALT, O_HEADING, O_AIRSPEED, O_REWARD = range(4)

#: Termination codes of :func:`finish_step` (0: none).
STOPPED, NON_FINITE, ALTITUDE, HEADING = 1, 2, 3, 4

_TWO_PI = 2.0 * math.pi
_HEADING_RATE = math.radians(5.0)


@njit(cache=True, nogil=True)
def _wrap(a):
    return (a + math.pi) % _TWO_PI - math.pi


@njit(cache=True, nogil=True)
def _ramp(t, start, rate, total):
    """0 before ``start``, then rising at ``rate`` up to ``total`` (signed)."""
    if t <= start or total == 0.0:
        return 0.0
    return math.copysign(min(abs(total), rate * (t - start)), total)


@njit(cache=True, nogil=True)
def commands(t, north, east, num, path, lookahead, out):
    """Write the altitude and heading commands (h_c [m], Ψ_c [rad]) at time t and position to ``out[0:2]``.

    ``path`` (3, m): the waypoint path's north, east and altitude [m], the start first (used when
    ``num[N_PATH]`` is 1): the heading command points at the path ``lookahead`` [m] ahead, the
    altitude command is the path's altitude at the current north.
    """
    if num[N_PATH] != 0.0:
        ahead = np.interp(north + lookahead, path[0], path[1])
        out[1] = math.atan2(ahead - east, lookahead)
        out[0] = num[N_H0] + np.interp(north, path[0], path[2])
    else:
        out[0] = num[N_H0] + _ramp(t, 1.0, 0.25, num[N_ALT])
        out[1] = _ramp(t, 1.0, _HEADING_RATE, num[N_HEADING])


@njit(cache=True, nogil=True)
def apply_action(action, a, torque_mode, scale, base, ref, tail, stroke, n, num, t):
    """Clip ``action`` into ``a`` (float64) and apply it: joint torques, or offsets of the packed joint reference.

    Returns whether the packed parameters changed (if not, the right-hand side is the previous step's
    and its derivative at ``t`` need not be evaluated again).

    Parameters
    ----------
    action : (k,) array
        The policy's action (any float dtype).
    a : (k,) float64 ndarray, out
        The action clipped to [−1, 1].
    torque_mode : bool
        True: ``ref`` is the torque law's parameters, set to ``a × scale`` [N·m].
    scale : (k,) ndarray
        The actions' scale (commands: tail pitch, tail roll [rad], amplitude [rad], frequency [Hz]).
    base : (4 n,) ndarray
        The trimmed reference's packed ``[amp (n), ω (n), bias (n), phase (n)]``.
    ref : ndarray, in/out
        The packed parameters the compiled control reads.
    tail : (2,) int64 ndarray
        Packed indices of the tail pitch and roll biases (−1: the vehicle has none).
    stroke : (m,) int64 ndarray
        The stroke joints.
    n : int
    num : (N_SIZE,) ndarray, in/out
        The environment's numbers (a new frequency keeps the stroke phase ω t + φ₀ continuous at t).
    t : float [s]

    Returns
    -------
    bool
    """
    for i in range(a.size):
        x = float(action[i])
        a[i] = -1.0 if x < -1.0 else (1.0 if x > 1.0 else x)
    changed = False
    if torque_mode:
        for i in range(a.size):
            changed |= _put(ref, i, a[i] * scale[i])
        return changed
    for j in range(2):
        if tail[j] >= 0:
            changed |= _put(ref, tail[j], base[tail[j]] + a[j] * scale[j])
    d_amp = a[2] * scale[2]
    omega = num[N_OMEGA0] + _TWO_PI * (a[3] * scale[3])
    num[N_PHASE] += (num[N_OMEGA] - omega) * t
    num[N_OMEGA] = omega
    for k in range(stroke.size):
        j = stroke[k]
        changed |= _put(ref, j, base[j] + d_amp)
        changed |= _put(ref, n + j, omega)
        changed |= _put(ref, 3 * n + j, num[N_PHASE])
    return changed


@njit(cache=True, nogil=True)
def _put(x, i, value):
    """``x[i] = value``; whether that changed ``x[i]``."""
    if x[i] == value:
        return False
    x[i] = value
    return True


@njit(cache=True, nogil=True)
def observe(y, nq, n, t, num, path, lookahead, obs, out):
    """Fill the state observation ``obs[:13 + 2 n]`` (float32) and the errors ``out[O_ALT:O_AIRSPEED + 1]``.

    ``[u, v, w, p, q, r, Φ, Θ, Ψ − Ψ_c, h − h_c, θ (n), θ̇ (n), sin φ, cos φ, u − ū]`` of the
    integrated state ``y`` at time ``t`` (the module documentation of
    :mod:`ornithopter.envs.core`).
    """
    w, a, b, c = y[P_ETA], y[P_ETA + 1], y[P_ETA + 2], y[P_ETA + 3]
    nrm = math.sqrt(w * w + a * a + b * b + c * c)
    w, a, b, c = w / nrm, a / nrm, b / nrm, c / nrm
    for i in range(6):
        obs[i] = y[nq + i]
    obs[6] = math.atan2(2 * (b * c + w * a), 1 - 2 * (a * a + b * b))
    obs[7] = -math.asin(min(1.0, max(-1.0, 2 * (a * c - w * b))))
    yaw = math.atan2(2 * (a * b + w * c), 1 - 2 * (b * b + c * c))
    cmd = np.empty(2)
    commands(t, y[0], y[1], num, path, lookahead, cmd)
    e_psi = _wrap(yaw - cmd[1])
    e_h = -y[P_Z] - cmd[0]
    obs[8] = e_psi
    obs[9] = e_h
    for k in range(n):
        obs[10 + k] = y[P_THETA + k]
        obs[10 + n + k] = y[nq + V_THETA + k]
    phase = num[N_OMEGA] * t + num[N_PHASE]
    obs[10 + 2 * n] = math.sin(phase)
    obs[11 + 2 * n] = math.cos(phase)
    e_u = y[nq] - num[N_MEAN_U]
    obs[12 + 2 * n] = e_u
    out[O_ALT] = e_h
    out[O_HEADING] = e_psi
    out[O_AIRSPEED] = e_u


@njit(cache=True, nogil=True)
def _penalty(weight, scale, squared):
    return weight * min(1.0, squared / (scale * scale))


@njit(cache=True, nogil=True)
def finish_step(code, y, nq, n, t, num, path, lookahead, a, weights, max_altitude, max_heading, obs, out, sensors):
    """The end of a step: observation, reward and termination checks; returns the termination code.

    Parameters
    ----------
    code : int
        The integration's status code (above 1: the flight stopped).
    y, nq, n, t, num, path, lookahead, obs, out
        As :func:`observe` (``obs`` is filled but for the sensor channels).
    a : (k,) float64 ndarray
        The clipped action.
    weights : (4, 2) ndarray
        Weight and error scale of the altitude, heading, airspeed and action penalties.
    max_altitude, max_heading : float [m, rad]
        The termination limits of |h − h_c| and |Ψ − Ψ_c|.
    sensors : bool
        True: the caller completes ``obs`` and checks it is finite.

    Returns
    -------
    int
        0 (going on), :data:`STOPPED` (the integration stopped), :data:`NON_FINITE`,
        :data:`ALTITUDE` or :data:`HEADING`. ``out[O_REWARD]`` holds the reward (without the waypoint bonus).
    """
    observe(y, nq, n, t, num, path, lookahead, obs, out)
    e_h, e_psi, e_u = out[O_ALT], out[O_HEADING], out[O_AIRSPEED]
    aa = 0.0
    for i in range(a.size):
        aa += a[i] * a[i]
    out[O_REWARD] = 1.0 - _penalty(weights[0, 0], weights[0, 1], e_h * e_h) \
        - _penalty(weights[1, 0], weights[1, 1], e_psi * e_psi) \
        - _penalty(weights[2, 0], weights[2, 1], e_u * e_u) - _penalty(weights[3, 0], weights[3, 1], aa / a.size)
    if code > 1:
        reason = STOPPED
    elif not sensors and not _finite(obs):
        reason = NON_FINITE
    elif abs(e_h) > max_altitude:
        reason = ALTITUDE
    elif abs(e_psi) > max_heading:
        reason = HEADING
    else:
        reason = 0
    if reason != 0 and not sensors:
        zero_non_finite(obs)
    return reason


@njit(cache=True, nogil=True)
def _finite(x):
    for i in range(x.size):
        if not np.isfinite(x[i]):
            return False
    return True


@njit(cache=True, nogil=True)
def zero_non_finite(x):
    """Replace the non-finite entries of ``x`` by 0, in place."""
    for i in range(x.size):
        if not np.isfinite(x[i]):
            x[i] = 0.0
