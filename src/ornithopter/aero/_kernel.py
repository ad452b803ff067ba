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
def _forward(tree_f, parent, p, v, W):
    """Rotations R_0b, R_ab, origins r_0b and body-frame velocities of every body.

    ``W`` is an (nb, >= 27) table filled row by row: ``[R_0b (9, row-major),
    R_ab (9), r_0b (3), v_b (3), ω_b (3)]``; columns from 27 on are left alone.
    """
    nb = parent.shape[0]
    W[0, 18] = 0.0
    W[0, 19] = 0.0
    W[0, 20] = 0.0
    for i in range(3):
        for j in range(3):
            W[0, 3 * i + j] = 1.0 if i == j else 0.0
            W[0, 9 + 3 * i + j] = W[0, 3 * i + j]
        W[0, 21 + i] = v[i]
        W[0, 24 + i] = v[3 + i]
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
            W[b, 9 + 3 * i] = r0 * A00 + r1 * A10 + r2 * A20
            W[b, 10 + 3 * i] = r0 * A01 + r1 * A11 + r2 * A21
            W[b, 11 + 3 * i] = r0 * A02 + r1 * A12 + r2 * A22
        for i in range(3):
            for j in range(3):
                W[b, 3 * i + j] = W[a, 3 * i] * W[b, 9 + j] + W[a, 1 + 3 * i] * W[b, 12 + j] + W[a, 2 + 3 * i] * W[b, 15 + j]
        ox = tree_f[b, 9]
        oy = tree_f[b, 10]
        oz = tree_f[b, 11]
        for i in range(3):
            W[b, 18 + i] = W[a, 18 + i] + W[a, 3 * i] * ox + W[a, 1 + 3 * i] * oy + W[a, 2 + 3 * i] * oz
        wa0 = W[a, 24]
        wa1 = W[a, 25]
        wa2 = W[a, 26]
        va0 = W[a, 21] + wa1 * oz - wa2 * oy
        va1 = W[a, 22] + wa2 * ox - wa0 * oz
        va2 = W[a, 23] + wa0 * oy - wa1 * ox
        rate = v[6 + b - 1]
        for j in range(3):
            W[b, 24 + j] = W[b, 9 + j] * wa0 + W[b, 12 + j] * wa1 + W[b, 15 + j] * wa2
            W[b, 21 + j] = W[b, 9 + j] * va0 + W[b, 12 + j] * va1 + W[b, 15 + j] * va2
        W[b, 24] += kx * rate
        W[b, 25] += ky * rate
        W[b, 26] += kz * rate


@njit(cache=True, error_model="numpy")
def strip_positions(tree_f, parent, strip_f, strip_i, p):
    """(ns, 3) ndarray [m]: inertial positions of the strips' quarter-chord points."""
    v = np.zeros(6 + parent.shape[0] - 1)
    W = np.empty((parent.shape[0], 27))
    _forward(tree_f, parent, p, v, W)
    Ri0 = _quat_matrix(p)
    ns = strip_f.shape[0]
    out = np.empty((ns, 3))
    for s in range(ns):
        b = int(strip_i[s, -2])
        q = np.empty(3)
        for i in range(3):
            q[i] = W[b, 18 + i] + W[b, 3 * i] * strip_f[s, 0] + W[b, 1 + 3 * i] * strip_f[s, 1] + W[b, 2 + 3 * i] * strip_f[s, 2]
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
    _core_inline(kind, tree_f, parent_f, strip_f, strip_f, par, p, v, x, wind, rho, False, par, out)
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
    # per body: [R_0b (9), R_ab (9), r_0b (3), v_b (3), ω_b (3), wind in K_b (3), wrench at the origin (6)]
    W = np.empty((nb, 36))
    _forward(tree_f, parent, p, v, W)
    for b in range(nb):
        for k in range(27, 36):
            W[b, k] = 0.0
    Q = out[:nv]
    xdot = out[nv:]
    xdot[:] = 0.0
    # body -> inertial rotation of the fuselage (as _quat_matrix, kept in scalars)
    qw = p[3]
    qx = p[4]
    qy = p[5]
    qz = p[6]
    nrm = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
    qw /= nrm
    qx /= nrm
    qy /= nrm
    qz /= nrm
    I00 = 1 - 2 * (qy * qy + qz * qz)
    I01 = 2 * (qx * qy - qw * qz)
    I02 = 2 * (qx * qz + qw * qy)
    I10 = 2 * (qx * qy + qw * qz)
    I11 = 1 - 2 * (qx * qx + qz * qz)
    I12 = 2 * (qy * qz - qw * qx)
    I20 = 2 * (qx * qz - qw * qy)
    I21 = 2 * (qy * qz + qw * qx)
    I22 = 1 - 2 * (qx * qx + qy * qy)
    nw = wind.shape[0]
    has_wind = nw != 1
    if nw == 1:
        w0 = I00 * wind[0, 0] + I10 * wind[0, 1] + I20 * wind[0, 2]
        w1 = I01 * wind[0, 0] + I11 * wind[0, 1] + I21 * wind[0, 2]
        w2_ = I02 * wind[0, 0] + I12 * wind[0, 1] + I22 * wind[0, 2]
        if w0 != 0.0 or w1 != 0.0 or w2_ != 0.0:
            has_wind = True
            for b in range(nb):
                for j in range(3):
                    W[b, 27 + j] = W[b, j] * w0 + W[b, 3 + j] * w1 + W[b, 6 + j] * w2_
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
        ec0 = strip_f[s, 3]
        ec1 = strip_f[s, 4]
        ec2 = strip_f[s, 5]
        en0 = strip_f[s, 9]
        en1 = strip_f[s, 10]
        en2 = strip_f[s, 11]
        kt = strip_f[s, 14]
        if jv >= 0 and kt != 0.0:
            d = kt * v[jv]
            cd_ = math.cos(d)
            sd = math.sin(d)
            ec0, en0 = cd_ * ec0 - sd * en0, cd_ * en0 + sd * ec0
            ec1, en1 = cd_ * ec1 - sd * en1, cd_ * en1 + sd * ec1
            ec2, en2 = cd_ * ec2 - sd * en2, cd_ * en2 + sd * ec2
        if not has_wind:
            ax = 0.0
            ay = 0.0
            az = 0.0
        elif nw == 1:
            ax = W[b, 27]
            ay = W[b, 28]
            az = W[b, 29]
        else:
            g0 = I00 * wind[s, 0] + I10 * wind[s, 1] + I20 * wind[s, 2]
            g1 = I01 * wind[s, 0] + I11 * wind[s, 1] + I21 * wind[s, 2]
            g2 = I02 * wind[s, 0] + I12 * wind[s, 1] + I22 * wind[s, 2]
            ax = W[b, 0] * g0 + W[b, 3] * g1 + W[b, 6] * g2
            ay = W[b, 1] * g0 + W[b, 4] * g1 + W[b, 7] * g2
            az = W[b, 2] * g0 + W[b, 5] * g1 + W[b, 8] * g2
        wx = W[b, 24]
        wy = W[b, 25]
        wz = W[b, 26]
        # relative air velocity at the quarter chord: u = wind - (v_b + w x rho)
        ux = ax - (W[b, 21] + wy * pz - wz * py)
        uy = ay - (W[b, 22] + wz * px - wx * pz)
        uz = az - (W[b, 23] + wx * py - wy * px)
        uc = ux * ec0 + uy * ec1 + uz * ec2
        w14 = ux * en0 + uy * en1 + uz * en2
        # (w x e_c) . e_n: normal velocity gained per metre aft along the chord
        rot = (wy * ec2 - wz * ec1) * en0 + (wz * ec0 - wx * ec2) * en1 + (wx * ec1 - wy * ec0) * en2
        w34 = w14 - 0.5 * c * rot
        w2 = w14 - 0.25 * c * rot
        if kind == 0:
            fc, fn, m, alpha = qs_section(rho, uc, w14, w34, w2, c, par[s], x, 2 * s, xdot)
        elif kind == 1:
            fc, fn, m, alpha = wagner_section(rho, uc, w14, w34, w2, c, par[s], x, 2 * s, xdot)
        else:
            fc, fn, m, alpha = delaurier_section(rho, uc, w14, w34, w2, c, par[s], x, 2 * s, xdot)
        # pitch axis e_n x e_c (nose up)
        mx = en1 * ec2 - en2 * ec1
        my = en2 * ec0 - en0 * ec2
        mz = en0 * ec1 - en1 * ec0
        Fx = width * (fc * ec0 + fn * en0)
        Fy = width * (fc * ec1 + fn * en1)
        Fz = width * (fc * ec2 + fn * en2)
        Mx = width * m * mx
        My = width * m * my
        Mz = width * m * mz
        W[b, 30] += Fx
        W[b, 31] += Fy
        W[b, 32] += Fz
        W[b, 33] += py * Fz - pz * Fy + Mx
        W[b, 34] += pz * Fx - px * Fz + My
        W[b, 35] += px * Fy - py * Fx + Mz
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
                F0[i] = W[b, 3 * i] * Fx + W[b, 1 + 3 * i] * Fy + W[b, 2 + 3 * i] * Fz
                M0[i] = W[b, 3 * i] * Mx + W[b, 1 + 3 * i] * My + W[b, 2 + 3 * i] * Mz
                r0[i] = W[b, 18 + i] + W[b, 3 * i] * px + W[b, 1 + 3 * i] * py + W[b, 2 + 3 * i] * pz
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
        Q[6 + b - 1] = kx * W[b, 33] + ky * W[b, 34] + kz * W[b, 35]
        ox = tree_f[b, 9]
        oy = tree_f[b, 10]
        oz = tree_f[b, 11]
        f0 = W[b, 9] * W[b, 30] + W[b, 10] * W[b, 31] + W[b, 11] * W[b, 32]
        f1 = W[b, 12] * W[b, 30] + W[b, 13] * W[b, 31] + W[b, 14] * W[b, 32]
        f2 = W[b, 15] * W[b, 30] + W[b, 16] * W[b, 31] + W[b, 17] * W[b, 32]
        m0 = W[b, 9] * W[b, 33] + W[b, 10] * W[b, 34] + W[b, 11] * W[b, 35]
        m1 = W[b, 12] * W[b, 33] + W[b, 13] * W[b, 34] + W[b, 14] * W[b, 35]
        m2 = W[b, 15] * W[b, 33] + W[b, 16] * W[b, 34] + W[b, 17] * W[b, 35]
        W[a, 30] += f0
        W[a, 31] += f1
        W[a, 32] += f2
        W[a, 33] += m0 + oy * f2 - oz * f1
        W[a, 34] += m1 + oz * f0 - ox * f2
        W[a, 35] += m2 + ox * f1 - oy * f0
    for i in range(6):
        Q[i] = W[0, 30 + i]


#: :func:`_core` inlined into :func:`fast_kernel` (saves the call of a 14-argument function).
_core_inline = njit(error_model="numpy", inline="always")(_core.py_func)
