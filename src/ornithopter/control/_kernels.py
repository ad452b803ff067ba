"""Compiled kernels of the control laws and joint references (used on the simulation hot path)."""

from __future__ import annotations

import numpy as np
from numba import njit

from ..dynamics.recursive import _cholesky_solve

#: Law codes understood by :func:`control_solve`.
COMPUTED_TORQUE = 0
PARTIAL_FEEDBACK_LINEARIZATION = 1
PRESCRIBED = 2


@njit(cache=True)
def reference_eval(t, amp, omega, bias, phase):
    """Sinusoid-plus-bias joint references and their two derivatives at time t."""
    n = amp.size
    th = np.empty(n)
    thd = np.empty(n)
    thdd = np.empty(n)
    for k in range(n):
        arg = omega[k] * t + phase[k]
        s = np.sin(arg)
        c = np.cos(arg)
        th[k] = bias[k] + amp[k] * s
        thd[k] = amp[k] * omega[k] * c
        thdd[k] = -amp[k] * omega[k] * omega[k] * s
    return th, thd, thdd


@njit(cache=True)
def _spd_solve(A, b):
    """x solving A x = b for symmetric positive definite A (copies; A and b are left unchanged)."""
    L = A.copy()
    x = b.copy()
    _cholesky_solve(L, x, x.size)
    return x


@njit(cache=True)
def control_solve(law, M, h, theta, theta_dot, th_d, thd_d, thdd_d, kp, kd):
    """Applied generalized force τ (base rows zero) and acceleration v̇ with M v̇ + h = τ.

    law: 0 computed torque (paper eq 13), 1 collocated partial feedback
    linearization, 2 prescribed motion (commanded acceleration = reference).
    """
    nv = h.size
    n = theta.size
    nb = nv - n
    a = np.empty(n)
    for k in range(n):
        if law == PRESCRIBED:
            a[k] = thdd_d[k]
        else:
            a[k] = thdd_d[k] + kd[k] * (thd_d[k] - theta_dot[k]) + kp[k] * (th_d[k] - theta[k])
    tau = np.zeros(nv)
    if law == COMPUTED_TORQUE:
        for i in range(n):
            s = h[nb + i]
            for k in range(n):
                s += M[nb + i, nb + k] * a[k]
            tau[nb + i] = s
        rhs = tau - h
        vdot = _spd_solve(M, rhs)
        return tau, vdot
    Mbb = M[:nb, :nb].copy()
    rb = np.empty(nb)
    for i in range(nb):
        s = h[i]
        for k in range(n):
            s += M[i, nb + k] * a[k]
        rb[i] = -s
    ab = _spd_solve(Mbb, rb)
    vdot = np.empty(nv)
    vdot[:nb] = ab
    vdot[nb:] = a
    for i in range(n):
        s = h[nb + i]
        for k in range(nv):
            s += M[nb + i, k] * vdot[k]
        tau[nb + i] = s
    return tau, vdot
