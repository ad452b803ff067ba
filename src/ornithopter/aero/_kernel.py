"""Compiled strip loop: section loads and their Jacobian-transpose projection, on the tree's kinematics workspace.

The kinematics pass of :func:`ornithopter.dynamics.recursive.forward_kinematics`
(done once per evaluation, shared with the dynamics in the simulator's fused
right-hand side) gives every body's rotation, origin and body-frame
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

from ..dynamics.recursive import NWORK, forward_kinematics, quat_rotation, quat_to_matrix
from ..protocols import FORCE_SIGNATURE
from .coefficients import delaurier_section, qs_section, wagner_section
from .gusts import field_wind

#: Model kinds understood by the kernel.
KIND_QUASI_STEADY = 0
KIND_WAGNER = 1
KIND_DELAURIER = 2

#: Columns of the per-strip detail array.
DETAIL_COLUMNS = ("F_b_x", "F_b_y", "F_b_z", "M_b_x", "M_b_y", "M_b_z", "alpha", "airspeed",
                  "cl", "cd", "lift", "drag", "F_0_x", "F_0_y", "F_0_z", "M_0_x", "M_0_y", "M_0_z",
                  "r_0_x", "r_0_y", "r_0_z", "w34", "w2", "uc")
N_DETAIL = len(DETAIL_COLUMNS)


@njit(cache=True, error_model="numpy")
def strip_positions(tree_f, parent, strip_f, strip_i, p):
    """(ns, 3) ndarray [m]: inertial positions of the strips' quarter-chord points."""
    nb = parent.shape[0]
    W = np.empty((nb, NWORK))
    forward_kinematics(parent, tree_f, p[7:], np.zeros(nb + 5), W)
    Ri0 = np.empty((3, 3))
    quat_to_matrix(p, Ri0)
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
    nb = parent.shape[0]
    W = np.empty((nb, NWORK))
    forward_kinematics(parent, tree_f, p[7:], v, W)
    nv = v.shape[0]
    out = np.zeros(nv + x.shape[0])
    _core(kind, tree_f, parent, strip_f, strip_i, par, p, v, x, W, wind, rho, want, detail, out[:nv], out[nv:])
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
def _core(kind, tree_f, parent, strip_f, strip_i, par, p, v, x, W, wind, rho, want, detail, Q, xdot):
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
    W : (nb, 27) ndarray
        Kinematics workspace of (p, v), filled by
        :func:`~ornithopter.dynamics.recursive.forward_kinematics`.
    wind : (1, 3) or (ns, 3) ndarray [m/s]
        Wind in K_I, one for all strips or one per strip.
    rho : float [kg/m^3]
    want : bool
        Fill ``detail`` (ns, N_DETAIL) with the per-strip outputs.

    Q : (6 + n,) ndarray
        The generalized aerodynamic force is added to it.
    xdot : (n_states,) ndarray
        Written with the lag-state rates.
    """
    nb = parent.shape[0]
    ns = strip_f.shape[0]
    # per body: wind in K_b (3), wrench at the body origin (6)
    S = np.zeros((nb, 9))
    xdot[:] = 0.0
    # body -> inertial rotation of the fuselage
    I00, I01, I02, I10, I11, I12, I20, I21, I22 = quat_rotation(p)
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
                    S[b, j] = W[b, j] * w0 + W[b, 3 + j] * w1 + W[b, 6 + j] * w2_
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
            ax = S[b, 0]
            ay = S[b, 1]
            az = S[b, 2]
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
        S[b, 3] += Fx
        S[b, 4] += Fy
        S[b, 5] += Fz
        S[b, 6] += py * Fz - pz * Fy + Mx
        S[b, 7] += pz * Fx - px * Fz + My
        S[b, 8] += px * Fy - py * Fx + Mz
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
        Q[6 + b - 1] += kx * S[b, 6] + ky * S[b, 7] + kz * S[b, 8]
        ox = tree_f[b, 9]
        oy = tree_f[b, 10]
        oz = tree_f[b, 11]
        f0 = W[b, 9] * S[b, 3] + W[b, 10] * S[b, 4] + W[b, 11] * S[b, 5]
        f1 = W[b, 12] * S[b, 3] + W[b, 13] * S[b, 4] + W[b, 14] * S[b, 5]
        f2 = W[b, 15] * S[b, 3] + W[b, 16] * S[b, 4] + W[b, 17] * S[b, 5]
        m0 = W[b, 9] * S[b, 6] + W[b, 10] * S[b, 7] + W[b, 11] * S[b, 8]
        m1 = W[b, 12] * S[b, 6] + W[b, 13] * S[b, 7] + W[b, 14] * S[b, 8]
        m2 = W[b, 15] * S[b, 6] + W[b, 16] * S[b, 7] + W[b, 17] * S[b, 8]
        S[a, 3] += f0
        S[a, 4] += f1
        S[a, 5] += f2
        S[a, 6] += m0 + oy * f2 - oz * f1
        S[a, 7] += m1 + oz * f0 - ox * f2
        S[a, 8] += m2 + ox * f1 - oy * f0
    for i in range(6):
        Q[i] += S[0, 3 + i]


#: :func:`_core` inlined into :func:`aero_force` (saves the call of a 14-argument function).
_core_inline = njit(error_model="numpy", inline="always")(_core.py_func)


@njit(cache=True, error_model="numpy", inline="always")
def _unpack(data):
    """Views of the constants packed by :func:`pack_data`, and the offset where they end."""
    nb = int(data[0])
    ns = int(data[1])
    npar = int(data[2])
    o = 8
    tree_f = data[o:o + 15 * nb].reshape((nb, 15))
    o += 15 * nb
    parent_f = data[o:o + nb]
    o += nb
    strip_f = data[o:o + 17 * ns].reshape((ns, 17))
    o += 17 * ns
    par = data[o:o + npar * ns].reshape((ns, npar))
    return int(data[3]), data[4], tree_f, parent_f, strip_f, par, o + npar * ns


@njit(FORCE_SIGNATURE, cache=True, error_model="numpy")
def aero_force(t, p, v, x, data, W, Q, xdot):
    """Force kernel (:data:`~ornithopter.protocols.FORCE_SIGNATURE`) of the strips; constants packed in
    ``data`` (:func:`pack_data`), constant wind."""
    kind, rho, tree_f, parent_f, strip_f, par, _ = _unpack(data)
    wind = data[5:8].reshape((1, 3))
    _core_inline(kind, tree_f, parent_f, strip_f, strip_f, par, p, v, x, W, wind, rho, False, par, Q, xdot)


@njit(FORCE_SIGNATURE, cache=True, error_model="numpy")
def aero_force_field(t, p, v, x, data, W, Q, xdot):
    """Force kernel of the strips in a frozen wind field: ``data`` = :func:`pack_data` then the field's
    packed parameters (:attr:`ornithopter.aero.gusts.WindField.packed`); each strip sees the constant wind
    plus the field at its own inertial quarter-chord point."""
    kind, rho, tree_f, parent_f, strip_f, par, o = _unpack(data)
    ns = strip_f.shape[0]
    fp = data[o:]
    I00, I01, I02, I10, I11, I12, I20, I21, I22 = quat_rotation(p)
    wind = np.empty((max(ns, 2), 3))
    q = np.empty(3)
    r = np.empty(3)
    w = np.empty(3)
    for s in range(ns):
        b = int(strip_f[s, 15])
        for i in range(3):
            q[i] = W[b, 18 + i] + W[b, 3 * i] * strip_f[s, 0] + W[b, 1 + 3 * i] * strip_f[s, 1] \
                + W[b, 2 + 3 * i] * strip_f[s, 2]
        r[0] = p[0] + I00 * q[0] + I01 * q[1] + I02 * q[2]
        r[1] = p[1] + I10 * q[0] + I11 * q[1] + I12 * q[2]
        r[2] = p[2] + I20 * q[0] + I21 * q[1] + I22 * q[2]
        w[0] = data[5]
        w[1] = data[6]
        w[2] = data[7]
        field_wind(fp, r, w)
        for i in range(3):
            wind[s, i] = w[i]
    if ns < 2:
        wind[1] = wind[0]
    _core_inline(kind, tree_f, parent_f, strip_f, strip_f, par, p, v, x, W, wind[:ns] if ns >= 2 else wind,
                 rho, False, par, Q, xdot)
