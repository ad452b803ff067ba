"""Fused compiled right-hand side of the mechanical state (numeric engine, sinusoidal references)."""

from __future__ import annotations

import numpy as np
from numba import njit

from ..aero._kernel import fast_kernel
from ..control._kernels import control_solve, reference_eval
from ..dynamics.kinematic_equation import position_derivative_stabilized
from ..dynamics.recursive import crba, rnea


@njit(cache=True)
def mechanics_rhs(t, y, nq, nv, nf, parent, geom, g, amp, omega, bias, phase, law, kp, kd, qgain, prescribed,
                  Q, xfdot):
    """ẏ for y = [p, v, x_f, W_joint, W_ext] given the external generalized force Q and ẋ_f."""
    p = y[:nq].copy()
    v = y[nq:nq + nv].copy()
    pdot = position_derivative_stabilized(p, v, qgain)
    nrm = np.sqrt(p[3] * p[3] + p[4] * p[4] + p[5] * p[5] + p[6] * p[6])
    for k in range(3, 7):
        p[k] /= nrm
    th, thd, thdd = reference_eval(t, amp, omega, bias, phase)
    n = nq - 7
    if prescribed:
        for k in range(n):
            p[7 + k] = th[k]
            v[6 + k] = thd[k]
            pdot[7 + k] = thd[k]
    M = crba(parent, geom, p[7:])
    h = rnea(parent, geom, p, v, np.zeros(nv), g)
    for i in range(nv):
        h[i] -= Q[i]
    tau, vdot = control_solve(law, M, h, p[7:], v[6:], th, thd, thdd, kp, kd)
    out = np.empty(nq + nv + nf + 2)
    out[:nq] = pdot
    out[nq:nq + nv] = vdot
    out[nq + nv:nq + nv + nf] = xfdot
    wj = 0.0
    for k in range(n):
        wj += tau[6 + k] * v[6 + k]
    we = 0.0
    for i in range(nv):
        we += Q[i] * v[i]
    out[nq + nv + nf] = wj
    out[nq + nv + nf + 1] = we
    return out


@njit(cache=True)
def flight_rhs(t, y, nq, nv, nf, parent, geom, g, amp, omega, bias, phase, law, kp, kd, qgain, prescribed,
               aero_data):
    """ẏ with the blade-element aerodynamics (packed constant data, no gust) evaluated in the same kernel."""
    p = y[:nq].copy()
    v = y[nq:nq + nv].copy()
    nrm = np.sqrt(p[3] * p[3] + p[4] * p[4] + p[5] * p[5] + p[6] * p[6])
    for k in range(3, 7):
        p[k] /= nrm
    if prescribed:
        th, thd, _ = reference_eval(t, amp, omega, bias, phase)
        for k in range(nq - 7):
            p[7 + k] = th[k]
            v[6 + k] = thd[k]
    out = fast_kernel(aero_data, p, v, y[nq + nv:nq + nv + nf].copy())
    return mechanics_rhs(t, y, nq, nv, nf, parent, geom, g, amp, omega, bias, phase, law, kp, kd, qgain,
                         prescribed, out[:nv].copy(), out[nv:].copy())
