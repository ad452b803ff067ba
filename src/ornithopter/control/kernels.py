"""Compiled kernels of the built-in control laws and of the sinusoidal joint reference.

Each kernel has the signature of :mod:`ornithopter.protocols` and is what the
laws' and the reference's ``compiled_kernel()`` hand to the simulator. They are
also the worked examples for a compiled law of one's own.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..dynamics.recursive import cholesky_solve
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
    return ref[2, k] + params[n + k] * (ref[1, k] - v[6 + k]) + params[k] * (ref[0, k] - p[7 + k])


@njit(LAW_SIGNATURE, cache=True)
def computed_torque(t, p, v, ref, params, M, h, tau):
    """The paper's eq (13), computed-torque reading: τ_j = M_jj a + h_j, base rows zero."""
    nv = h.size
    n = nv - 6
    a = np.empty(n)
    for k in range(n):
        a[k] = _commanded(v, p, ref, params, k, n)
    for i in range(6):
        tau[i] = 0.0
    for i in range(n):
        s = h[6 + i]
        for k in range(n):
            s += M[6 + i, 6 + k] * a[k]
        tau[6 + i] = s


@njit(cache=True)
def _collocated(M, h, a, tau):
    """τ with base rows zero that makes the joints accelerate by ``a`` exactly (Spong's collocated PFL)."""
    nv = h.size
    n = nv - 6
    Mbb = np.empty((6, 6))
    ab = np.empty(6)
    for i in range(6):
        s = h[i]
        for k in range(n):
            s += M[i, 6 + k] * a[k]
        ab[i] = -s
        for j in range(6):
            Mbb[i, j] = M[i, j]
    cholesky_solve(Mbb, ab, 6)
    for i in range(6):
        tau[i] = 0.0
    for i in range(n):
        s = h[6 + i]
        for k in range(6):
            s += M[6 + i, k] * ab[k]
        for k in range(n):
            s += M[6 + i, 6 + k] * a[k]
        tau[6 + i] = s


@njit(LAW_SIGNATURE, cache=True)
def partial_feedback_linearization(t, p, v, ref, params, M, h, tau):
    """Collocated partial feedback linearization with a ← θ̈_d + K_D ė + K_P e."""
    n = h.size - 6
    a = np.empty(n)
    for k in range(n):
        a[k] = _commanded(v, p, ref, params, k, n)
    _collocated(M, h, a, tau)


@njit(LAW_SIGNATURE, cache=True)
def prescribed_motion(t, p, v, ref, params, M, h, tau):
    """Inverse dynamics of the prescribed joint acceleration θ̈_d (joints on the reference)."""
    n = h.size - 6
    a = np.empty(n)
    for k in range(n):
        a[k] = ref[2, k]
    _collocated(M, h, a, tau)
