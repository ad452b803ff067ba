"""Compiled strip loop: tree kinematics, section loads, Jacobian-transpose projection.

One pass down the tree gives every body's rotation, origin and body-frame
velocities; each strip's relative air velocity gives its section loads; the
strip wrenches are summed per body at the body origin and carried up the tree
(``f_a += R_ab f_b``, ``m_a += R_ab m_b + o_b × R_ab f_b``), the joint torque of
body b being ``z_b · m_b``. That is ``Q = Σ J_pointᵀ F + J_ωᵀ M`` without
forming a Jacobian.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .coefficients import delaurier_section, qs_section, wagner_section

#: Model kinds understood by the kernel.
KIND_QUASI_STEADY = 0
KIND_WAGNER = 1
KIND_DELAURIER = 2

#: Columns of the per-strip detail array.
DETAIL_COLUMNS = ("F_b_x", "F_b_y", "F_b_z", "M_b_x", "M_b_y", "M_b_z", "alpha", "airspeed",
                  "cl", "cd", "lift", "drag", "F_0_x", "F_0_y", "F_0_z", "M_0_x", "M_0_y", "M_0_z",
                  "r_0_x", "r_0_y", "r_0_z", "w34", "w2", "uc")
N_DETAIL = len(DETAIL_COLUMNS)


def pack_tree(tree) -> tuple[np.ndarray, np.ndarray]:
    """(nb, 15) floats ``[R0 (row-major 9), origin (3), axis (3)]`` and (nb,) int64 parents."""
    f = np.concatenate([tree.R0.reshape(tree.nb, 9), tree.origin, tree.axis], axis=1)
    return np.ascontiguousarray(f, dtype=float), np.ascontiguousarray(tree.parent, dtype=np.int64)


@njit(cache=True, error_model="numpy")
def _quat_matrix(p):
    w = p[3]
    x = p[4]
    y = p[5]
    z = p[6]
    nrm = math.sqrt(w * w + x * x + y * y + z * z)
    w /= nrm
    x /= nrm
    y /= nrm
    z /= nrm
    R = np.empty((3, 3))
    R[0, 0] = 1 - 2 * (y * y + z * z)
    R[0, 1] = 2 * (x * y - w * z)
    R[0, 2] = 2 * (x * z + w * y)
    R[1, 0] = 2 * (x * y + w * z)
    R[1, 1] = 1 - 2 * (x * x + z * z)
    R[1, 2] = 2 * (y * z - w * x)
    R[2, 0] = 2 * (x * z - w * y)
    R[2, 1] = 2 * (y * z + w * x)
    R[2, 2] = 1 - 2 * (x * x + y * y)
    return R


@njit(cache=True, error_model="numpy")
def _forward(tree_f, parent, p, v, work):
    """Rotations R_0b, R_ab, origins r_0b and body-frame velocities of every body.

    ``work`` is a scratch array of at least ``nb * 27`` floats.
    """
    nb = parent.shape[0]
    R = work[0:9 * nb].reshape((nb, 3, 3))
    Rab = work[9 * nb:18 * nb].reshape((nb, 3, 3))
    r = work[18 * nb:21 * nb].reshape((nb, 3))
    vb = work[21 * nb:24 * nb].reshape((nb, 3))
    wb = work[24 * nb:27 * nb].reshape((nb, 3))
    r[0, 0] = 0.0
    r[0, 1] = 0.0
    r[0, 2] = 0.0
    for i in range(3):
        for j in range(3):
            R[0, i, j] = 1.0 if i == j else 0.0
            Rab[0, i, j] = R[0, i, j]
        vb[0, i] = v[i]
        wb[0, i] = v[3 + i]
    for b in range(1, nb):
        a = int(parent[b])
        kx = tree_f[b, 12]
        ky = tree_f[b, 13]
        kz = tree_f[b, 14]
        th = p[7 + b - 1]
        c = math.cos(th)
        s = math.sin(th)
        t = 1.0 - c
        A00 = c + kx * kx * t
        A01 = kx * ky * t - kz * s
        A02 = kx * kz * t + ky * s
        A10 = ky * kx * t + kz * s
        A11 = c + ky * ky * t
        A12 = ky * kz * t - kx * s
        A20 = kz * kx * t - ky * s
        A21 = kz * ky * t + kx * s
        A22 = c + kz * kz * t
        for i in range(3):
            r0 = tree_f[b, 3 * i]
            r1 = tree_f[b, 3 * i + 1]
            r2 = tree_f[b, 3 * i + 2]
            Rab[b, i, 0] = r0 * A00 + r1 * A10 + r2 * A20
            Rab[b, i, 1] = r0 * A01 + r1 * A11 + r2 * A21
            Rab[b, i, 2] = r0 * A02 + r1 * A12 + r2 * A22
        for i in range(3):
            for j in range(3):
                R[b, i, j] = R[a, i, 0] * Rab[b, 0, j] + R[a, i, 1] * Rab[b, 1, j] + R[a, i, 2] * Rab[b, 2, j]
        ox = tree_f[b, 9]
        oy = tree_f[b, 10]
        oz = tree_f[b, 11]
        for i in range(3):
            r[b, i] = r[a, i] + R[a, i, 0] * ox + R[a, i, 1] * oy + R[a, i, 2] * oz
        wa0 = wb[a, 0]
        wa1 = wb[a, 1]
        wa2 = wb[a, 2]
        va0 = vb[a, 0] + wa1 * oz - wa2 * oy
        va1 = vb[a, 1] + wa2 * ox - wa0 * oz
        va2 = vb[a, 2] + wa0 * oy - wa1 * ox
        rate = v[6 + b - 1]
        for j in range(3):
            wb[b, j] = Rab[b, 0, j] * wa0 + Rab[b, 1, j] * wa1 + Rab[b, 2, j] * wa2
            vb[b, j] = Rab[b, 0, j] * va0 + Rab[b, 1, j] * va1 + Rab[b, 2, j] * va2
        wb[b, 0] += kx * rate
        wb[b, 1] += ky * rate
        wb[b, 2] += kz * rate
    return R, Rab, r, vb, wb


@njit(cache=True, error_model="numpy")
def strip_positions(tree_f, parent, strip_f, strip_i, p):
    """(ns, 3) ndarray [m]: inertial positions of the strips' quarter-chord points."""
    v = np.zeros(6 + parent.shape[0] - 1)
    R, Rab, r, vb, wb = _forward(tree_f, parent, p, v, np.empty(27 * parent.shape[0]))
    Ri0 = _quat_matrix(p)
    ns = strip_f.shape[0]
    out = np.empty((ns, 3))
    for s in range(ns):
        b = int(strip_i[s, -2])
        q = np.empty(3)
        for i in range(3):
            q[i] = r[b, i] + R[b, i, 0] * strip_f[s, 0] + R[b, i, 1] * strip_f[s, 1] + R[b, i, 2] * strip_f[s, 2]
        for i in range(3):
            out[s, i] = p[i] + Ri0[i, 0] * q[0] + Ri0[i, 1] * q[1] + Ri0[i, 2] * q[2]
    return out


@njit(cache=True, error_model="numpy")
def aero_kernel(kind, tree_f, parent, strip_f, strip_i, par, p, v, x, wind, rho, want, detail):
    """Generalized aerodynamic force and state rates, returned as one array ``[Q, xdot]``."""
    out = np.empty(v.shape[0] + x.shape[0])
    _core(kind, tree_f, parent, strip_f, strip_i, par, p, v, x, wind, rho, want, detail, out)
    return out


@njit(cache=True, error_model="numpy")
def fast_kernel(data, p, v, x):
    """``[Q, xdot]`` with everything constant packed in ``data`` (:func:`pack_data`); constant wind."""
    nb = int(data[0])
    ns = int(data[1])
    npar = int(data[2])
    kind = int(data[3])
    rho = data[4]
    o = 8
    wind = data[5:8].reshape((1, 3))
    tree_f = data[o:o + 15 * nb].reshape((nb, 15))
    o += 15 * nb
    parent_f = data[o:o + nb]
    o += nb
    strip_f = data[o:o + 17 * ns].reshape((ns, 17))
    o += 17 * ns
    par = data[o:o + npar * ns].reshape((ns, npar))
    out = np.empty(v.shape[0] + x.shape[0])
    _core(kind, tree_f, parent_f, strip_f, strip_f, par, p, v, x, wind, rho, False, par, out)
    return out


def pack_data(kind, tree_f, parent, strip_f, strip_i, par, rho, wind) -> np.ndarray:
    """Pack the constant inputs of :func:`fast_kernel` into one float array."""
    nb = tree_f.shape[0]
    ns = strip_f.shape[0]
    head = np.array([nb, ns, par.shape[1], kind, rho, *np.ravel(wind)[:3]], dtype=float)
    strips = np.concatenate([strip_f, strip_i.astype(float)], axis=1)
    return np.ascontiguousarray(np.concatenate([head, tree_f.ravel(), parent.astype(float), strips.ravel(),
                                                par.ravel()]))


@njit(cache=True, error_model="numpy")
def _core(kind, tree_f, parent, strip_f, strip_i, par, p, v, x, wind, rho, want, detail, out):
    """Generalized aerodynamic force and state rates.

    Parameters
    ----------
    kind : int
        0 quasi-steady, 1 Wagner, 2 DeLaurier.
    tree_f, parent : packed tree (:func:`pack_tree`).
    strip_f, strip_i : packed strips (:meth:`StripGeometry.packed`).
    par : (ns, P) ndarray
        Section parameter rows.
    p : (7 + n,) ndarray, v : (6 + n,) ndarray, x : (n_states,) ndarray
    wind : (1, 3) or (ns, 3) ndarray [m/s]
        Wind in K_I, one for all strips or one per strip.
    rho : float [kg/m^3]
    want : bool
        Fill ``detail`` (ns, N_DETAIL) with the per-strip outputs.

    Returns
    -------
    Q : (6 + n,) ndarray, xdot : (n_states,) ndarray
    """
    nb = parent.shape[0]
    nv = v.shape[0]
    ns = strip_f.shape[0]
    nx = x.shape[0]
    work = np.empty(27 * nb + 9 * nb + 6)
    R, Rab, r, vb, wb = _forward(tree_f, parent, p, v, work)
    wind_b = work[27 * nb:30 * nb].reshape((nb, 3))
    wrench = work[30 * nb:36 * nb].reshape((nb, 6))
    ec = work[36 * nb:36 * nb + 3]
    en = work[36 * nb + 3:36 * nb + 6]
    wind_b[:, :] = 0.0
    wrench[:, :] = 0.0
    Q = out[:nv]
    xdot = out[nv:]
    xdot[:] = 0.0
    Ri0 = _quat_matrix(p)
    nw = wind.shape[0]
    if nw == 1:
        w0 = Ri0[0, 0] * wind[0, 0] + Ri0[1, 0] * wind[0, 1] + Ri0[2, 0] * wind[0, 2]
        w1 = Ri0[0, 1] * wind[0, 0] + Ri0[1, 1] * wind[0, 1] + Ri0[2, 1] * wind[0, 2]
        w2_ = Ri0[0, 2] * wind[0, 0] + Ri0[1, 2] * wind[0, 1] + Ri0[2, 2] * wind[0, 2]
        if w0 != 0.0 or w1 != 0.0 or w2_ != 0.0:
            for b in range(nb):
                for j in range(3):
                    wind_b[b, j] = R[b, 0, j] * w0 + R[b, 1, j] * w1 + R[b, 2, j] * w2_
    for s in range(ns):
        b = int(strip_i[s, -2])
        jv = int(strip_i[s, -1])
        c = strip_f[s, 12]
        width = strip_f[s, 13]
        if c <= 0.0:
            continue
        px = strip_f[s, 0]
        py = strip_f[s, 1]
        pz = strip_f[s, 2]
        for i in range(3):
            ec[i] = strip_f[s, 3 + i]
            en[i] = strip_f[s, 9 + i]
        kt = strip_f[s, 14]
        if jv >= 0 and kt != 0.0:
            d = kt * v[jv]
            cd_ = math.cos(d)
            sd = math.sin(d)
            for i in range(3):
                e1 = ec[i]
                e2 = en[i]
                ec[i] = cd_ * e1 - sd * e2
                en[i] = cd_ * e2 + sd * e1
        if nw == 1:
            ax = wind_b[b, 0]
            ay = wind_b[b, 1]
            az = wind_b[b, 2]
        else:
            g0 = Ri0[0, 0] * wind[s, 0] + Ri0[1, 0] * wind[s, 1] + Ri0[2, 0] * wind[s, 2]
            g1 = Ri0[0, 1] * wind[s, 0] + Ri0[1, 1] * wind[s, 1] + Ri0[2, 1] * wind[s, 2]
            g2 = Ri0[0, 2] * wind[s, 0] + Ri0[1, 2] * wind[s, 1] + Ri0[2, 2] * wind[s, 2]
            ax = R[b, 0, 0] * g0 + R[b, 1, 0] * g1 + R[b, 2, 0] * g2
            ay = R[b, 0, 1] * g0 + R[b, 1, 1] * g1 + R[b, 2, 1] * g2
            az = R[b, 0, 2] * g0 + R[b, 1, 2] * g1 + R[b, 2, 2] * g2
        wx = wb[b, 0]
        wy = wb[b, 1]
        wz = wb[b, 2]
        # relative air velocity at the quarter chord: u = wind - (v_b + w x rho)
        ux = ax - (vb[b, 0] + wy * pz - wz * py)
        uy = ay - (vb[b, 1] + wz * px - wx * pz)
        uz = az - (vb[b, 2] + wx * py - wy * px)
        uc = ux * ec[0] + uy * ec[1] + uz * ec[2]
        w14 = ux * en[0] + uy * en[1] + uz * en[2]
        # (w x e_c) . e_n: normal velocity gained per metre aft along the chord
        rot = (wy * ec[2] - wz * ec[1]) * en[0] + (wz * ec[0] - wx * ec[2]) * en[1] + (wx * ec[1] - wy * ec[0]) * en[2]
        w34 = w14 - 0.5 * c * rot
        w2 = w14 - 0.25 * c * rot
        if kind == 0:
            fc, fn, m, alpha = qs_section(rho, uc, w14, w34, w2, c, par[s], x, 2 * s, xdot)
        elif kind == 1:
            fc, fn, m, alpha = wagner_section(rho, uc, w14, w34, w2, c, par[s], x, 2 * s, xdot)
        else:
            fc, fn, m, alpha = delaurier_section(rho, uc, w14, w34, w2, c, par[s], x, 2 * s, xdot)
        # pitch axis e_n x e_c (nose up)
        mx = en[1] * ec[2] - en[2] * ec[1]
        my = en[2] * ec[0] - en[0] * ec[2]
        mz = en[0] * ec[1] - en[1] * ec[0]
        Fx = width * (fc * ec[0] + fn * en[0])
        Fy = width * (fc * ec[1] + fn * en[1])
        Fz = width * (fc * ec[2] + fn * en[2])
        Mx = width * m * mx
        My = width * m * my
        Mz = width * m * mz
        wrench[b, 0] += Fx
        wrench[b, 1] += Fy
        wrench[b, 2] += Fz
        wrench[b, 3] += py * Fz - pz * Fy + Mx
        wrench[b, 4] += pz * Fx - px * Fz + My
        wrench[b, 5] += px * Fy - py * Fx + Mz
        if want:
            U2 = uc * uc + w14 * w14
            U = math.sqrt(U2)
            detail[s, 0] = Fx
            detail[s, 1] = Fy
            detail[s, 2] = Fz
            detail[s, 3] = Mx
            detail[s, 4] = My
            detail[s, 5] = Mz
            detail[s, 6] = alpha
            detail[s, 7] = U
            if U > 0.0:
                lift = width * (-fc * w14 + fn * uc) / U
                drag = width * (fc * uc + fn * w14) / U
            else:
                lift = 0.0
                drag = 0.0
            qS = 0.5 * rho * U2 * c * width
            detail[s, 8] = lift / qS if qS > 0.0 else 0.0
            detail[s, 9] = drag / qS if qS > 0.0 else 0.0
            detail[s, 10] = lift
            detail[s, 11] = drag
            F0 = np.empty(3)
            M0 = np.empty(3)
            r0 = np.empty(3)
            for i in range(3):
                F0[i] = R[b, i, 0] * Fx + R[b, i, 1] * Fy + R[b, i, 2] * Fz
                M0[i] = R[b, i, 0] * Mx + R[b, i, 1] * My + R[b, i, 2] * Mz
                r0[i] = r[b, i] + R[b, i, 0] * px + R[b, i, 1] * py + R[b, i, 2] * pz
            detail[s, 12] = F0[0]
            detail[s, 13] = F0[1]
            detail[s, 14] = F0[2]
            detail[s, 15] = r0[1] * F0[2] - r0[2] * F0[1] + M0[0]
            detail[s, 16] = r0[2] * F0[0] - r0[0] * F0[2] + M0[1]
            detail[s, 17] = r0[0] * F0[1] - r0[1] * F0[0] + M0[2]
            detail[s, 18] = r0[0]
            detail[s, 19] = r0[1]
            detail[s, 20] = r0[2]
            detail[s, 21] = w34
            detail[s, 22] = w2
            detail[s, 23] = uc
    for b in range(nb - 1, 0, -1):
        a = int(parent[b])
        kx = tree_f[b, 12]
        ky = tree_f[b, 13]
        kz = tree_f[b, 14]
        Q[6 + b - 1] = kx * wrench[b, 3] + ky * wrench[b, 4] + kz * wrench[b, 5]
        ox = tree_f[b, 9]
        oy = tree_f[b, 10]
        oz = tree_f[b, 11]
        f0 = Rab[b, 0, 0] * wrench[b, 0] + Rab[b, 0, 1] * wrench[b, 1] + Rab[b, 0, 2] * wrench[b, 2]
        f1 = Rab[b, 1, 0] * wrench[b, 0] + Rab[b, 1, 1] * wrench[b, 1] + Rab[b, 1, 2] * wrench[b, 2]
        f2 = Rab[b, 2, 0] * wrench[b, 0] + Rab[b, 2, 1] * wrench[b, 1] + Rab[b, 2, 2] * wrench[b, 2]
        m0 = Rab[b, 0, 0] * wrench[b, 3] + Rab[b, 0, 1] * wrench[b, 4] + Rab[b, 0, 2] * wrench[b, 5]
        m1 = Rab[b, 1, 0] * wrench[b, 3] + Rab[b, 1, 1] * wrench[b, 4] + Rab[b, 1, 2] * wrench[b, 5]
        m2 = Rab[b, 2, 0] * wrench[b, 3] + Rab[b, 2, 1] * wrench[b, 4] + Rab[b, 2, 2] * wrench[b, 5]
        wrench[a, 0] += f0
        wrench[a, 1] += f1
        wrench[a, 2] += f2
        wrench[a, 3] += m0 + oy * f2 - oz * f1
        wrench[a, 4] += m1 + oz * f0 - ox * f2
        wrench[a, 5] += m2 + ox * f1 - oy * f0
    for i in range(6):
        Q[i] = wrench[0, i]
