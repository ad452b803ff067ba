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


@njit(cache=True, _nrt=False)
def _collocated(p, v, ref, params, feedback, M, h, tau):
    """τ with base rows zero that makes the joints accelerate by a (:func:`_accel`) exactly (Spong's collocated PFL).

    The base block's solve is an L D Lᵀ on scalars (``ldlt_solve6``); the joint accelerations a are put in
    the joint rows of ``tau`` while the base rows are summed, and recomputed where the joint rows are: nothing
    is allocated, and every sum runs along a row of M (contiguous, no gathers). Each element is summed in the
    order h, base, joints k = 0, 1, ...; τ agrees with a Cholesky solve of the base block on arrays to rounding.
    """
    nv = h.size
    n = nv - V_THETA
    for k in range(n):  # a, held in the joint rows of τ until they are summed
        tau[V_THETA + k] = _accel(v, p, ref, params, k, n, feedback)
    t0 = h[0]
    t1 = h[1]
    t2 = h[2]
    t3 = h[3]
    t4 = h[4]
    t5 = h[5]
    for k in range(n):  # h_b + M_bj a
        ak = tau[V_THETA + k]
        t0 += M[0, V_THETA + k] * ak
        t1 += M[1, V_THETA + k] * ak
        t2 += M[2, V_THETA + k] * ak
        t3 += M[3, V_THETA + k] * ak
        t4 += M[4, V_THETA + k] * ak
        t5 += M[5, V_THETA + k] * ak
    ab = ldlt_solve6(M, -t0, -t1, -t2, -t3, -t4, -t5)
    for i in range(n - 1, -1, -1):  # last row first: a_k of the rows above i still in τ, those below recomputed
        r = V_THETA + i
        s = (h[r] + M[r, 0] * ab[0] + M[r, 1] * ab[1] + M[r, 2] * ab[2] + M[r, 3] * ab[3] + M[r, 4] * ab[4]
             + M[r, 5] * ab[5])
        for k in range(n):
            ak = tau[V_THETA + k] if k <= i else _accel(v, p, ref, params, k, n, feedback)
            s += M[r, V_THETA + k] * ak
        tau[r] = s
    for i in range(V_THETA):
        tau[i] = 0.0


@njit(LAW_SIGNATURE, cache=True, _nrt=False)
def partial_feedback_linearization(t, p, v, ref, params, M, h, tau):
    """Collocated partial feedback linearization with a ← θ̈_d + K_D ė + K_P e."""
    _collocated(p, v, ref, params, h.size > 0, M, h, tau)  # True, but not a literal: one specialisation


@njit(LAW_SIGNATURE, cache=True, _nrt=False)
def prescribed_motion(t, p, v, ref, params, M, h, tau):
    """Inverse dynamics of the prescribed joint acceleration θ̈_d (joints on the reference)."""
    _collocated(p, v, ref, params, h.size < 0, M, h, tau)  # False, but not a literal: one specialisation
