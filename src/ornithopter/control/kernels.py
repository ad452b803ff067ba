"""Compiled kernels of the built-in control laws and of the sinusoidal joint reference.

Each kernel has the signature of :mod:`ornithopter.protocols` and is what the
laws' and the reference's ``compiled_kernel()`` hand to the simulator. They are
also the worked examples for a compiled law of one's own.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..dynamics.recursive import ldlt_solve6
from ..layout import P_THETA, V_THETA
from ..protocols import LAW_SIGNATURE, REFERENCE_SIGNATURE

__all__: list[str] = []


@njit(REFERENCE_SIGNATURE, cache=True)
def sinusoid_reference(t, params, out):
    """θ_d = bias + amp sin(ω t + phase) and two derivatives; ``params`` = [amp, ω, bias, phase] (4 n)."""
    n = out.shape[1]
    for k in range(n):
        amp = params[k]
        w = params[n + k]
        arg = w * t + params[3 * n + k]
        s = np.sin(arg)
        c = np.cos(arg)
        out[0, k] = params[2 * n + k] + amp * s
        out[1, k] = amp * w * c
        out[2, k] = -amp * w * w * s


@njit(cache=True)
def _commanded(v, p, ref, params, k, n):
    """θ̈_d + K_D (θ̇_d − θ̇) + K_P (θ_d − θ) of joint k; ``params`` = [kp (n), kd (n)]."""
    return ref[2, k] + params[n + k] * (ref[1, k] - v[V_THETA + k]) + params[k] * (ref[0, k] - p[P_THETA + k])


@njit(cache=True)
def _accel(v, p, ref, params, k, n, feedback):
    """The joint acceleration a_k a law imposes: :func:`_commanded` with ``feedback``, else θ̈_d."""
    if feedback:
        return _commanded(v, p, ref, params, k, n)
    return ref[2, k]


@njit(LAW_SIGNATURE, cache=True, _nrt=False)
def computed_torque(t, p, v, ref, params, M, h, tau):
    """The paper's eq (13), computed-torque reading: τ_j = M_jj a + h_j, base rows zero."""
    nv = h.size
    n = nv - V_THETA
    for i in range(V_THETA):
        tau[i] = 0.0
    for i in range(n):
        tau[V_THETA + i] = h[V_THETA + i]
    for k in range(n):  # column by column: each a_k once, each row summed in the order h, k = 0, 1, ...
        ak = _commanded(v, p, ref, params, k, n)
        for i in range(n):
            tau[V_THETA + i] += M[V_THETA + i, V_THETA + k] * ak


@njit(cache=True)
def _collocated(p, v, ref, params, feedback, M, h, tau):
    """τ with base rows zero that makes the joints accelerate by a (:func:`_accel`) exactly (Spong's collocated PFL).

    The base block's solve is an L D Lᵀ on scalars (``ldlt_solve6``) and the sums run column by column, each
    a_k computed where its column is used: nothing is allocated. τ agrees with a Cholesky solve of the base
    block on arrays to rounding.
    """
    nv = h.size
    n = nv - V_THETA
    for i in range(V_THETA):  # the base rows of τ hold h_b + M_bj a until the solve
        tau[i] = h[i]
    for k in range(n):
        ak = _accel(v, p, ref, params, k, n, feedback)
        for i in range(V_THETA):
            tau[i] += M[i, V_THETA + k] * ak
    ab = ldlt_solve6(M, -tau[0], -tau[1], -tau[2], -tau[3], -tau[4], -tau[5])
    for i in range(V_THETA):
        tau[i] = 0.0
    for i in range(n):
        s = h[V_THETA + i]
        for k in range(V_THETA):
            s += M[V_THETA + i, k] * ab[k]
        tau[V_THETA + i] = s
    for k in range(n):
        ak = _accel(v, p, ref, params, k, n, feedback)
        for i in range(n):
            tau[V_THETA + i] += M[V_THETA + i, V_THETA + k] * ak


@njit(LAW_SIGNATURE, cache=True, _nrt=False)
def partial_feedback_linearization(t, p, v, ref, params, M, h, tau):
    """Collocated partial feedback linearization with a ← θ̈_d + K_D ė + K_P e."""
    _collocated(p, v, ref, params, h.size > 0, M, h, tau)  # True, but not a literal: one specialisation


@njit(LAW_SIGNATURE, cache=True, _nrt=False)
def prescribed_motion(t, p, v, ref, params, M, h, tau):
    """Inverse dynamics of the prescribed joint acceleration θ̈_d (joints on the reference)."""
    _collocated(p, v, ref, params, h.size < 0, M, h, tau)  # False, but not a literal: one specialisation
