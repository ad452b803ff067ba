"""Slow reference path: the same strip loads assembled with explicit Jacobians.

Uses :func:`ornithopter.kinematics.body_jacobians`, :func:`point_jacobian` and
:func:`body_poses` and the pure-Python versions of the section functions, so
that the compiled kernel's tree recursion, wind rotation and projection are
checked against independent code. For tests and debugging only.
"""

from __future__ import annotations

import numpy as np

from ..kinematics import body_jacobians, body_poses, point_jacobian
from ..layout import THETA
from .coefficients import delaurier_section, qs_section, wagner_section

__all__: list[str] = []

_SECTIONS = (qs_section.py_func, wagner_section.py_func, delaurier_section.py_func)


def reference_loads(model, t: float, p, v, x=None):
    """Generalized force, state rates and strip loads of an aero model, the slow way.

    Returns
    -------
    Q : (nv,) ndarray, xdot : (n_states,) ndarray,
    F_b : (ns, 3) ndarray, M_b : (ns, 3) ndarray
        Strip forces and moments (about the quarter chord) in the body frames.
    """
    p = np.asarray(p, dtype=float)
    v = np.asarray(v, dtype=float)
    x = np.zeros(model.n_states) if x is None else np.asarray(x, dtype=float)
    veh = model.vehicle
    s = model.strips
    theta = p[THETA]
    J = body_jacobians(veh, theta)
    R_ib, r_ib = body_poses(veh, p)
    section = _SECTIONS[model._kind]
    par = model.parameter_rows
    rho = model.environment.density
    Q = np.zeros(model.nv)
    xdot = np.zeros(model.n_states)
    F_b = np.zeros((s.n, 3))
    M_b = np.zeros((s.n, 3))
    for i in range(s.n):
        b = int(s.body[i])
        c = float(s.chord[i])
        if c <= 0:
            continue
        rho_s = s.point[i]
        ec = s.e_c[i].copy()
        en = s.e_n[i].copy()
        es = s.e_s[i]
        if s.twist_index[i] >= 0:
            d = s.twist_coefficient[i] * v[s.twist_index[i]]
            ec, en = np.cos(d) * ec - np.sin(d) * en, np.cos(d) * en + np.sin(d) * ec
        Jp = point_jacobian(veh, theta, b, rho_s)
        Jw = J[b, 3:]
        r_i = r_ib[b] + R_ib[b] @ rho_s
        wind_b = R_ib[b].T @ model.environment.wind_at(t, r_i[None, :])[0]

        def rel(d_chord):
            Jq = point_jacobian(veh, theta, b, rho_s + d_chord * ec)
            return wind_b - Jq @ v

        u = rel(0.0)
        u = u - (u @ es) * es
        uc, w14 = u @ ec, u @ en
        w34 = rel(0.5 * c) @ en
        w2 = rel(0.25 * c) @ en
        fc, fn, m, _ = section(rho, uc, w14, w34, w2, c, par[i], x, 2 * i, xdot)
        F = s.width[i] * (fc * ec + fn * en)
        M = s.width[i] * m * np.cross(en, ec)
        Q += Jp.T @ F + Jw.T @ M
        F_b[i] = F
        M_b[i] = M
    return Q, xdot, F_b, M_b
