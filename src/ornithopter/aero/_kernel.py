"""Compiled strip loop: section loads and their Jacobian-transpose projection, on the tree's kinematics workspace.

The kinematics pass of :func:`ornithopter.dynamics.recursive.forward_kinematics`
(done once per evaluation, shared with the dynamics in the simulator's fused
right-hand side) gives every body's rotation, origin and body-frame
velocities; each strip's relative air velocity gives its section loads; the
strip wrenches are summed per body at the body origin and carried up the tree
(``f_a += R_ab f_b``, ``m_a += R_ab m_b + o_b × R_ab f_b``), the joint torque of
body b being ``z_b · m_b``. That is ``Q = Σ J_pointᵀ F + J_ωᵀ M`` without
forming a Jacobian.

The strip loop :func:`_core` is compiled once per section model (:func:`_strip_loop`:
the model kind is a constant of the compiled loop, so the other models' branches are
removed before Numba types them), and so are the kernels that call it
(:func:`kernels`: the force kernels in a constant wind and in a wind field, and
:func:`aero_kernel`); :func:`aero_force`, :func:`aero_force_field` and
:func:`aero_kernel` themselves take the model from the packed data (the
parasite-drag kernels call them). A model's Python paths (:func:`strip_loads`)
call the kinematics and its strip loop directly. The quasi-steady model's force
path runs the vectorised loop :func:`_qs_strips` (docs/aerodynamics.md, "Cost").

The section functions of :mod:`ornithopter.aero.coefficients` are inlined here and
:mod:`ornithopter.aero.parasite` calls :func:`aero_force`: Numba's disk cache does not
follow a change in another file, so a change of those needs the ``__pycache__``
cache files of this module (and of ``parasite``) cleared or this file touched.
"""

from __future__ import annotations

import math

import numpy as np
from llvmlite import ir as llvm_ir
from numba import njit, types
from numba.core import cgutils
from numba.core.imputils import impl_ret_borrowed
from numba.extending import intrinsic
from numba.np.arrayobj import make_array, populate_array

from ..dynamics.recursive import (BODY_RATE, G_AXIS, G_ORIGIN, NGEOM, NWORK, W_OMEGA, W_POS, W_REL, W_ROT, W_VEL,
                                  forward_kinematics, quat_rotation, quat_to_matrix)
from ..layout import P_THETA, P_X, P_Y, P_Z, V_THETA, V_U
from ..protocols import FORCE_SIGNATURE
from .coefficients import (SINCOS_BOUND, delaurier_section, fast_atan2, fast_sincos, logistic_parts, qs_section,
                           wagner_section)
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
#: First column of each group in the detail array (:data:`DETAIL_COLUMNS`): strip force and moment in the
#: body frame (3 each), angle of attack, airspeed, cl, cd, lift, drag, force and moment about the fuselage
#: origin in K_0 (3 each), quarter-chord point in K_0 (3), the normal velocities at 3/4 and 1/2 chord and the
#: chordwise velocity.
(D_F_B, D_M_B, D_ALPHA, D_AIRSPEED, D_CL, D_CD, D_LIFT, D_DRAG, D_F_0, D_M_0, D_R_0, D_W34, D_W2,
 D_UC) = (0, 3, 6, 7, 8, 9, 10, 11, 12, 15, 18, 21, 22, 23)

#: Columns of the float strip table ``strip_f`` (:meth:`~ornithopter.aero.geometry.StripGeometry.packed`):
#: quarter-chord point (3) [m], chordwise, spanwise and normal unit vectors (3 each), all body frame;
#: chord and width [m]; twist coefficient [s]. ``N_STRIP_F`` columns.
S_POINT, S_EC, S_ES, S_EN, S_CHORD, S_WIDTH, S_TWIST, N_STRIP_F = 0, 3, 6, 9, 12, 13, 14, 15
#: Columns of the integer strip table ``strip_i``, counted from its end: the strip's body and the index in
#: v of the rate that twists it (-1: none). From the end, so that the same index reads the (ns, 2) table
#: and the packed (ns, N_STRIP) table of :func:`pack_data`, where these columns follow the float ones.
S_BODY, S_RATE = -2, -1
#: Columns per strip in :func:`pack_data`'s strip table.
N_STRIP = N_STRIP_F + 2

#: The header of :func:`pack_data`: body and strip counts, parameters per strip, model kind, air density
#: [kg/m^3], constant wind in K_I (3) [m/s], number of strip segments, and 1 where the quasi-steady strips
#: take the vectorised loop :func:`_qs_strips` (0 otherwise); ``N_HEAD`` floats.
H_NB, H_NS, H_NPAR, H_KIND, H_RHO, H_WIND, H_NSEG, H_FAST, N_HEAD = 0, 1, 2, 3, 4, 5, 8, 9, 10

#: Columns of a strip segment (a run of consecutive strips on one body twisted by one rate) in
#: :func:`pack_data`: first strip, one past the last, body, index in v of the twisting rate (-1: none), and
#: the largest |twist coefficient| of the segment [s]; ``N_SEG`` columns.
G_START, G_END, G_BODY, G_RATE, G_TWIST, N_SEG = 0, 1, 2, 3, 4, 5

#: Rows of the by-column strip table of the quasi-steady loop (:func:`pack_data`, one row of ns values
#: each): quarter-chord point (3) [m], chordwise and normal unit vectors (3 each), pitch axis e_n × e_c (3)
#: (unchanged by the twist, a rotation about e_s), chord and width [m], twist coefficient [s]; then the
#: section constants: lift slope a [1/rad], zero-lift angle α0 [rad], C_D0, induced-drag factor k, blend
#: rate r [1/rad], r α_stall, C_D90, C_m0, (x_cp − ¼) C_D90, drag scale; ``N_COL`` rows.
(C_POINT, C_EC, C_EN, C_PITCH, C_CHORD, C_WIDTH, C_TWIST, C_SLOPE, C_ALPHA0, C_CD0, C_INDUCED, C_RATE,
 C_RATE_STALL, C_CD90, C_CM0, C_CP_MOMENT, C_DRAG_SCALE, N_COL) = (0, 3, 6, 9, 12, 13, 14, 15, 16, 17, 18, 19,
                                                                  20, 21, 22, 23, 24, 25)


#: Rows of the scratch of the passes of :func:`_qs_strips` (one row of ns values each): the chordwise and
#: the quarter- and three-quarter-chord normal air velocities [m/s], the sine and cosine of the twist angle,
#: the angle of attack [rad], the chordwise and normal force per unit span [N/m] and the section pitching
#: moment [N m]; ``N_PASS`` rows.
T_UC, T_W14, T_W34, T_SIN, T_COS, T_ALPHA, T_FC, T_FN, T_WM, N_PASS = 0, 1, 2, 3, 4, 5, 6, 7, 8, 9


#: Columns of the per-body scratch ``S`` of :func:`_core`: the wind in the body frame (3) [m/s], then the
#: strip wrench at the body origin, force (3) [N] and moment (3) [N m], body frame; ``N_BODY_SUM`` columns.
B_WIND, B_FORCE, B_MOMENT, N_BODY_SUM = 0, 3, 6, 9


@njit(cache=True, error_model="numpy")
def strip_positions(tree_f, parent, strip_f, strip_i, p):
    """(ns, 3) ndarray [m]: inertial positions of the strips' quarter-chord points."""
    nb = parent.shape[0]
    W = np.empty((nb, NWORK))
    forward_kinematics(parent, tree_f, p[P_THETA:], np.zeros(BODY_RATE + nb), W)
    Ri0 = np.empty((3, 3))
    quat_to_matrix(p, Ri0)
    ns = strip_f.shape[0]
    out = np.empty((ns, 3))
    for s in range(ns):
        b = int(strip_i[s, S_BODY])
        q = np.empty(3)
        for i in range(3):
            q[i] = (W[b, W_POS + i] + W[b, W_ROT + 3 * i] * strip_f[s, S_POINT]
                    + W[b, W_ROT + 1 + 3 * i] * strip_f[s, S_POINT + 1]
                    + W[b, W_ROT + 2 + 3 * i] * strip_f[s, S_POINT + 2])
        for i in range(3):
            out[s, i] = p[P_X + i] + Ri0[i, 0] * q[0] + Ri0[i, 1] * q[1] + Ri0[i, 2] * q[2]
    return out


def pack_data(kind, tree_f, parent, strip_f, strip_i, par, rho, wind) -> np.ndarray:
    """Pack the constant inputs of the kernels into one float array.

    ``[header (N_HEAD), tree_f, parent, strips (ns, N_STRIP), par (ns, P), segments (nseg, N_SEG),
    by-column strip table (N_COL, ns)]``; the last two serve the quasi-steady loop :func:`_qs_strips`,
    taken for the quasi-steady kind without Polhamus' vortex lift.
    """
    nb = tree_f.shape[0]
    ns = strip_f.shape[0]
    strip_i = np.asarray(strip_i).reshape(ns, 2)
    par = np.asarray(par, dtype=float).reshape(ns, -1)
    body, rate = strip_i[:, S_BODY], strip_i[:, S_RATE]
    segments = []
    for s in range(ns):
        if s == 0 or body[s] != body[s - 1] or rate[s] != rate[s - 1]:
            segments.append([s, s + 1, body[s], rate[s], 0.0])
        segments[-1][G_END] = s + 1
        segments[-1][G_TWIST] = max(segments[-1][G_TWIST], abs(float(strip_f[s, S_TWIST])))
    cols = np.zeros((N_COL, ns))
    fast = kind == KIND_QUASI_STEADY and par.shape[1] >= 16 and not np.any(par[:, 15] > 0.0)
    if fast:
        sf = np.asarray(strip_f, dtype=float)
        cols[C_POINT:C_POINT + 3] = sf[:, S_POINT:S_POINT + 3].T
        cols[C_EC:C_EC + 3] = sf[:, S_EC:S_EC + 3].T
        cols[C_EN:C_EN + 3] = sf[:, S_EN:S_EN + 3].T
        cols[C_PITCH:C_PITCH + 3] = np.cross(sf[:, S_EN:S_EN + 3], sf[:, S_EC:S_EC + 3]).T
        cols[C_CHORD] = sf[:, S_CHORD]
        cols[C_WIDTH] = sf[:, S_WIDTH]
        cols[C_TWIST] = np.where(rate >= 0, sf[:, S_TWIST], 0.0)
        cols[C_SLOPE] = par[:, 0]
        cols[C_ALPHA0] = par[:, 1]
        cols[C_CD0] = par[:, 2]
        cols[C_INDUCED] = par[:, 3]
        cols[C_RATE] = par[:, 5]
        cols[C_RATE_STALL] = par[:, 5] * par[:, 4]
        cols[C_CD90] = par[:, 6]
        cols[C_CM0] = par[:, 7]
        cols[C_CP_MOMENT] = (par[:, 8] - 0.25) * par[:, 6]
        cols[C_DRAG_SCALE] = par[:, 9]
    head = np.zeros(N_HEAD)
    head[H_NB], head[H_NS], head[H_NPAR], head[H_KIND], head[H_RHO] = nb, ns, par.shape[1], kind, rho
    head[H_WIND:H_WIND + 3] = np.ravel(wind)[:3]
    head[H_NSEG], head[H_FAST] = len(segments), float(fast)
    strips = np.concatenate([strip_f, strip_i.astype(float)], axis=1)
    seg = np.array(segments, dtype=float).reshape(-1, N_SEG)
    return np.ascontiguousarray(np.concatenate([head, np.ravel(tree_f), np.asarray(parent, dtype=float),
                                                strips.ravel(), par.ravel(), seg.ravel(), cols.ravel()]))


@njit(cache=True, error_model="numpy", inline="always")
def _qs_flow(body, px, py, pz, e0, e1, e2, n0, n1, n2, c, kt):
    """Pass one of a quasi-steady strip (:func:`_qs_strips`): the local flow of the twisted strip.

    ``body`` = (twisting rate, wind (3), ω (3), velocity (3)) of the strip's body (body frame); the others
    are the strip's columns of the by-column table (:data:`C_POINT` ...).

    Returns ``(uc, w14, w34, sd, cd)``: the chordwise and the quarter- and three-quarter-chord normal air
    velocities [m/s] and the sine and cosine of the twist angle (the last pass turns the strip axes again).
    """
    vj, ax, ay, az, wx, wy, wz, vx, vy, vz = body
    sd, cd_ = fast_sincos(kt * vj)
    ec0 = cd_ * e0 - sd * n0
    ec1 = cd_ * e1 - sd * n1
    ec2 = cd_ * e2 - sd * n2
    en0 = cd_ * n0 + sd * e0
    en1 = cd_ * n1 + sd * e1
    en2 = cd_ * n2 + sd * e2
    ux = ax - (vx + wy * pz - wz * py)
    uy = ay - (vy + wz * px - wx * pz)
    uz = az - (vz + wx * py - wy * px)
    uc = ux * ec0 + uy * ec1 + uz * ec2
    w14 = ux * en0 + uy * en1 + uz * en2
    rot = (wy * ec2 - wz * ec1) * en0 + (wz * ec0 - wx * ec2) * en1 + (wx * ec1 - wy * ec0) * en2
    w34 = w14 - 0.5 * c * rot
    return uc, w14, w34, sd, cd_


@njit(cache=True, error_model="numpy", inline="always")
def _qs_loads(hr, uc, w14, w34, alpha, c, width, slope, alpha0, cd0, induced, rate, rate_stall, cd90, cm0, cp_moment,
              drag_scale):
    """Pass three of a quasi-steady strip (:func:`_qs_strips`): the section loads, branch-free.

    ``hr`` = ½ρ [kg/m^3]; (uc, w14, w34) from :func:`_qs_flow` [m/s], ``alpha`` = atan2(w34, uc) [rad] from
    pass two; the others the strip's columns of the by-column table (:data:`C_CHORD` ...).

    Returns ``(fc, fn, wm)``: the chordwise and normal force per unit span [N/m] and the strip's section
    pitching moment [N m] (its width included).
    """
    U2 = uc * uc + w14 * w14
    ok = U2 >= 1e-24 and c > 0.0
    U = math.sqrt(U2)
    r2 = uc * uc + w34 * w34
    ir = 1.0 / math.sqrt(r2 if r2 > 0.0 else 1.0)
    sa = w34 * ir
    ca = uc * ir if r2 > 0.0 else 1.0
    ra = rate * alpha
    m1, d1 = logistic_parts(ra - rate_stall)
    m2, d2 = logistic_parts(-ra - rate_stall)
    att = (m1 * m2) / (d1 * d2)
    sig = 1.0 - att
    cl_att = slope * (alpha - alpha0)
    cl = att * cl_att + sig * (cd90 * sa * ca)
    cd = drag_scale * (att * (cd0 + induced * cl_att * cl_att) + sig * (cd0 * ca * ca + cd90 * sa * sa))
    cm = att * cm0 - sig * cp_moment * sa
    h = hr * c * U if ok else 0.0
    fc = h * (cd * uc - cl * w14)
    fn = h * (cl * uc + cd * w14)
    wm = width * (hr * U2 * c * c * cm if ok else 0.0)
    return fc, fn, wm


@njit(cache=True, error_model="numpy", fastmath={"contract"})
def _qs_strips(C, G, W, v, S, T, rho):
    """Quasi-steady section loads of all strips, by columns, in four vectorised passes.

    Parameters
    ----------
    C : (N_COL, ns) ndarray
        By-column strip table (:func:`pack_data`).
    G : (nseg, N_SEG) ndarray
        Segments: within one, the body's motion, its wind and the twisting rate are loop invariants.
    W : (nb, NWORK) ndarray
        Kinematics workspace.
    v : (6 + n,) ndarray
    S : (nb, N_BODY_SUM) ndarray
        Per-body scratch: its wind columns are read (zero in calm air), the strips' wrench at the body
        origin is added to its force and moment columns.
    T : (N_PASS, ns) ndarray
        Scratch of the passes (:data:`T_UC` ...), overwritten.
    rho : float [kg/m^3]

    Notes
    -----
    The section function is :func:`~ornithopter.aero.coefficients.qs_section` without Polhamus' vortex lift,
    rewritten branch-free: α by :func:`~ornithopter.aero.coefficients.fast_atan2`; the separation blend
    1 − σ = 1/((1 + e^(r(α − α_s)))(1 + e^(−r(α + α_s)))) by
    :func:`~ornithopter.aero.coefficients.logistic_parts` (one division); sin α and cos α from one
    reciprocal square root; the twist by :func:`~ornithopter.aero.coefficients.fast_sincos`; the lift and
    drag turned to the strip axes by ½ ρ c U (no division by U); a strip of no chord or of airspeed below
    1e-12 m/s carries no load.

    One strip's work is one long chain of dependent operations (twist, flow, α, blend, loads: ≈ 360
    instructions and ≈ 270 cycles of latency for a vector of four strips), so that a single loop over the
    strips had barely one vector iteration in flight. It runs as four loops instead, each storing its
    results by row in ``T`` and each vectorised four strips at a time: per segment the flow
    (:func:`_qs_flow`); over all strips the angle of attack, then the section loads (:func:`_qs_loads`; no
    body quantity, so one loop without segments); per segment the strip axes turned by the twist again and
    the wrench at the body origin, summed in six accumulators by :func:`_sum`, whose addition LLVM may
    reassociate, so that the loop vectorises as a reduction. The operations are those of the single loop;
    the stores between the loops change where FMA contraction fuses an operation, the last bit of a few
    results (3e-16 of the largest generalized force).
    """
    ns = C.shape[1]
    hr = 0.5 * rho
    for g in range(G.shape[0]):
        # unsigned strip indices: no negative-index wraparound, so the columns load and store as vectors
        s0 = np.uint64(max(int(G[g, G_START]), 0))
        s1 = np.uint64(max(int(G[g, G_END]), 0))
        b = int(G[g, G_BODY])
        jv = int(G[g, G_RATE])
        vj = v[jv] if jv >= 0 else 0.0
        body = (vj, S[b, B_WIND], S[b, B_WIND + 1], S[b, B_WIND + 2], W[b, W_OMEGA], W[b, W_OMEGA + 1],
                W[b, W_OMEGA + 2], W[b, W_VEL], W[b, W_VEL + 1], W[b, W_VEL + 2])
        for s in range(s0, s1):
            uc, w14, w34, sd, cd_ = _qs_flow(
                body, C[C_POINT, s], C[C_POINT + 1, s], C[C_POINT + 2, s], C[C_EC, s], C[C_EC + 1, s],
                C[C_EC + 2, s], C[C_EN, s], C[C_EN + 1, s], C[C_EN + 2, s], C[C_CHORD, s], C[C_TWIST, s])
            T[T_UC, s] = uc
            T[T_W14, s] = w14
            T[T_W34, s] = w34
            T[T_SIN, s] = sd
            T[T_COS, s] = cd_
    for s in range(np.uint64(ns)):
        T[T_ALPHA, s] = fast_atan2(T[T_W34, s], T[T_UC, s])
    for s in range(np.uint64(ns)):
        fc, fn, wm = _qs_loads(hr, T[T_UC, s], T[T_W14, s], T[T_W34, s], T[T_ALPHA, s], C[C_CHORD, s],
                               C[C_WIDTH, s], C[C_SLOPE, s], C[C_ALPHA0, s], C[C_CD0, s], C[C_INDUCED, s],
                               C[C_RATE, s], C[C_RATE_STALL, s], C[C_CD90, s], C[C_CM0, s], C[C_CP_MOMENT, s],
                               C[C_DRAG_SCALE, s])
        T[T_FC, s] = fc
        T[T_FN, s] = fn
        T[T_WM, s] = wm
    for g in range(G.shape[0]):
        s0 = np.uint64(max(int(G[g, G_START]), 0))
        s1 = np.uint64(max(int(G[g, G_END]), 0))
        b = int(G[g, G_BODY])
        sfx = 0.0
        sfy = 0.0
        sfz = 0.0
        smx = 0.0
        smy = 0.0
        smz = 0.0
        for s in range(s0, s1):
            px = C[C_POINT, s]
            py = C[C_POINT + 1, s]
            pz = C[C_POINT + 2, s]
            width = C[C_WIDTH, s]
            fc = T[T_FC, s]
            fn = T[T_FN, s]
            wm = T[T_WM, s]
            sd = T[T_SIN, s]
            cd_ = T[T_COS, s]
            e0 = C[C_EC, s]
            e1 = C[C_EC + 1, s]
            e2 = C[C_EC + 2, s]
            n0 = C[C_EN, s]
            n1 = C[C_EN + 1, s]
            n2 = C[C_EN + 2, s]
            ec0 = cd_ * e0 - sd * n0
            ec1 = cd_ * e1 - sd * n1
            ec2 = cd_ * e2 - sd * n2
            en0 = cd_ * n0 + sd * e0
            en1 = cd_ * n1 + sd * e1
            en2 = cd_ * n2 + sd * e2
            Fx = width * (fc * ec0 + fn * en0)
            Fy = width * (fc * ec1 + fn * en1)
            Fz = width * (fc * ec2 + fn * en2)
            Mx = wm * C[C_PITCH, s]
            My = wm * C[C_PITCH + 1, s]
            Mz = wm * C[C_PITCH + 2, s]
            sfx = _sum(sfx, Fx)
            sfy = _sum(sfy, Fy)
            sfz = _sum(sfz, Fz)
            smx = _sum(smx, py * Fz - pz * Fy + Mx)
            smy = _sum(smy, pz * Fx - px * Fz + My)
            smz = _sum(smz, px * Fy - py * Fx + Mz)
        S[b, B_FORCE] += sfx
        S[b, B_FORCE + 1] += sfy
        S[b, B_FORCE + 2] += sfz
        S[b, B_MOMENT] += smx
        S[b, B_MOMENT + 1] += smy
        S[b, B_MOMENT + 2] += smz


@njit(cache=True, error_model="numpy", fastmath={"reassoc"})
def _sum(a, b):
    """a + b, an addition that may be reassociated (the strips' sums in :func:`_qs_strips` vectorise)."""
    return a + b


@njit(cache=True, error_model="numpy", inline="always")
def _detail_row(detail, s, W, b, Fx, Fy, Fz, Mx, My, Mz, alpha, uc, w14, w34, w2, fc, fn, c, width, rho, px, py,
                pz):
    """Write strip ``s``'s row of the detail array (:data:`DETAIL_COLUMNS`)."""
    U2 = uc * uc + w14 * w14
    U = math.sqrt(U2)
    detail[s, D_F_B] = Fx
    detail[s, D_F_B + 1] = Fy
    detail[s, D_F_B + 2] = Fz
    detail[s, D_M_B] = Mx
    detail[s, D_M_B + 1] = My
    detail[s, D_M_B + 2] = Mz
    detail[s, D_ALPHA] = alpha
    detail[s, D_AIRSPEED] = U
    if U > 0.0:
        lift = width * (-fc * w14 + fn * uc) / U
        drag = width * (fc * uc + fn * w14) / U
    else:
        lift = 0.0
        drag = 0.0
    qS = 0.5 * rho * U2 * c * width
    detail[s, D_CL] = lift / qS if qS > 0.0 else 0.0
    detail[s, D_CD] = drag / qS if qS > 0.0 else 0.0
    detail[s, D_LIFT] = lift
    detail[s, D_DRAG] = drag
    F0x = W[b, W_ROT] * Fx + W[b, W_ROT + 1] * Fy + W[b, W_ROT + 2] * Fz
    F0y = W[b, W_ROT + 3] * Fx + W[b, W_ROT + 4] * Fy + W[b, W_ROT + 5] * Fz
    F0z = W[b, W_ROT + 6] * Fx + W[b, W_ROT + 7] * Fy + W[b, W_ROT + 8] * Fz
    M0x = W[b, W_ROT] * Mx + W[b, W_ROT + 1] * My + W[b, W_ROT + 2] * Mz
    M0y = W[b, W_ROT + 3] * Mx + W[b, W_ROT + 4] * My + W[b, W_ROT + 5] * Mz
    M0z = W[b, W_ROT + 6] * Mx + W[b, W_ROT + 7] * My + W[b, W_ROT + 8] * Mz
    r0x = W[b, W_POS] + W[b, W_ROT] * px + W[b, W_ROT + 1] * py + W[b, W_ROT + 2] * pz
    r0y = W[b, W_POS + 1] + W[b, W_ROT + 3] * px + W[b, W_ROT + 4] * py + W[b, W_ROT + 5] * pz
    r0z = W[b, W_POS + 2] + W[b, W_ROT + 6] * px + W[b, W_ROT + 7] * py + W[b, W_ROT + 8] * pz
    detail[s, D_F_0] = F0x
    detail[s, D_F_0 + 1] = F0y
    detail[s, D_F_0 + 2] = F0z
    detail[s, D_M_0] = r0y * F0z - r0z * F0y + M0x
    detail[s, D_M_0 + 1] = r0z * F0x - r0x * F0z + M0y
    detail[s, D_M_0 + 2] = r0x * F0y - r0y * F0x + M0z
    detail[s, D_R_0] = r0x
    detail[s, D_R_0 + 1] = r0y
    detail[s, D_R_0 + 2] = r0z
    detail[s, D_W34] = w34
    detail[s, D_W2] = w2
    detail[s, D_UC] = uc


@intrinsic
def _matrix(typingctx, flat, start, rows, cols):
    """``flat[start:start + rows * cols].reshape((rows, cols))`` without the reshape's library call, unchecked.

    A view (C-contiguous, sharing ``flat``'s memory and owner); the caller keeps ``start + rows * cols``
    within ``flat``. NumPy's reshape in compiled code calls a C helper (≈ 20 ns), five of them on every
    call of the strip loop.
    """
    if not (isinstance(flat, types.Array) and flat.ndim == 1 and flat.layout == "C"
            and all(isinstance(a, types.Integer) for a in (start, rows, cols))):
        return None
    retty = flat.copy(ndim=2, layout="C")

    def codegen(context, builder, signature, args):
        aryty, *ints = signature.args
        start_, rows_, cols_ = (context.cast(builder, a, t, types.intp) for a, t in zip(args[1:], ints))
        src = make_array(aryty)(context, builder, args[0])
        out = make_array(retty)(context, builder)
        itemsize = context.get_constant(types.intp, context.get_abi_sizeof(context.get_data_type(aryty.dtype)))
        populate_array(out, data=builder.gep(src.data, [start_]), shape=[rows_, cols_],
                       strides=[builder.mul(cols_, itemsize), itemsize], itemsize=itemsize, meminfo=src.meminfo,
                       parent=src.parent)
        return impl_ret_borrowed(context, builder, retty, out._getvalue())

    return retty(flat, start, rows, cols), codegen


#: Largest scratch table of the strip loop (float64 values, 16 KiB) kept on its stack; a larger one is allocated.
STACK_SCRATCH = 2048


@intrinsic
def _stack_matrix(typingctx, rows, cols):
    """A (rows, cols) C-contiguous float64 array in a fixed buffer of :data:`STACK_SCRATCH` values on the
    stack of the calling function, uninitialised and without an owner (nothing to count or free).

    Valid until that function returns, and only where it is not kept beyond; the caller keeps
    ``rows * cols`` within :data:`STACK_SCRATCH` (unchecked). Saves the heap allocation (and its release) of
    the strip loop's scratch on every call.
    """
    if not all(isinstance(a, types.Integer) for a in (rows, cols)):
        return None
    retty = types.Array(types.float64, 2, "C")

    def codegen(context, builder, signature, args):
        rows_, cols_ = (context.cast(builder, a, t, types.intp) for a, t in zip(args, signature.args))
        buf = cgutils.alloca_once(builder, llvm_ir.DoubleType(), size=context.get_constant(types.intp, STACK_SCRATCH))
        out = make_array(retty)(context, builder)
        itemsize = context.get_constant(types.intp, 8)
        populate_array(out, data=buf, shape=[rows_, cols_], strides=[builder.mul(cols_, itemsize), itemsize],
                       itemsize=itemsize, meminfo=None)
        return out._getvalue()

    return retty(rows, cols), codegen


@njit(cache=True, error_model="numpy", inline="always")
def _unpack(data):
    """Views of the constants packed by :func:`pack_data`, and the offset where they end."""
    nb = int(data[H_NB])
    ns = int(data[H_NS])
    npar = int(data[H_NPAR])
    o = N_HEAD
    tree_f = _matrix(data, o, nb, NGEOM)
    o += NGEOM * nb
    parent_f = data[o:o + nb]
    o += nb
    strip_f = _matrix(data, o, ns, N_STRIP)
    o += N_STRIP * ns
    par = _matrix(data, o, ns, npar)
    return (int(data[H_KIND]), data[H_RHO], tree_f, parent_f, strip_f, par,
            o + npar * ns + N_SEG * int(data[H_NSEG]) + N_COL * ns)


#: The strip loop's arguments ``(data, p, v, x, W, wind, want, detail, Q, xdot)``: every caller passes these
#: types (one compilation of each kind's loop).
_A1 = "float64[::1]"
_A2 = "float64[:, ::1]"
CORE_SIGNATURE = f"void({_A1}, {_A1}, {_A1}, {_A1}, {_A2}, {_A2}, boolean, {_A2}, {_A1}, {_A1})"

#: The strip loop and kernels that take the section model from the packed data (any of the three kinds).
KIND_ANY = -1
#: Name suffixes of the compiled functions of each kind.
_SUFFIX = {KIND_QUASI_STEADY: "quasi_steady", KIND_WAGNER: "wagner", KIND_DELAURIER: "delaurier", KIND_ANY: "any"}


def _compiled(func, kind, name):
    """``func`` (a closure over ``kind``) compiled lazily and cached, named ``name`` + the kind's suffix.

    Numba keys the disk cache of a closure by its cell contents (the integer kind), and its cache files by
    the qualified name set here, so each kind is compiled and cached on its own.
    """
    func.__name__ = func.__qualname__ = f"{name}_{_SUFFIX[kind]}"
    return njit(cache=True, error_model="numpy")(func)


def _strip_loop(kind):
    """The strip loop :func:`_core` of one section model ``kind`` (:data:`KIND_ANY`: the packed data's).

    ``kind`` is a constant of the compiled function: Numba removes the branches of the other section
    models before it types or inlines them, so a loop compiles only its own model (and the vectorised
    quasi-steady loop only for the quasi-steady kind and :data:`KIND_ANY`).
    """

    def core(data, p, v, x, W, wind, want, detail, Q, xdot):
        """Generalized aerodynamic force and state rates.

        Parameters
        ----------
        data : (k,) ndarray
            Packed constants (:func:`pack_data`).
        p : (7 + n,) ndarray, v : (6 + n,) ndarray, x : (n_states,) ndarray
        W : (nb, NWORK) ndarray
            Kinematics workspace of (p, v), filled by
            :func:`~ornithopter.dynamics.recursive.forward_kinematics`.
        wind : (0, 3), (1, 3) or (ns, 3) ndarray [m/s]
            Wind in K_I: none given (the packed constant wind of ``data``), one for all strips, or one per
            strip (ns ≥ 2).
        want : bool
            Fill ``detail`` (ns, N_DETAIL) with the per-strip outputs.

        Q : (6 + n,) ndarray
            The generalized aerodynamic force is added to it.
        xdot : (n_states,) ndarray
            Written with the lag-state rates.

        Notes
        -----
        The quasi-steady strips without vortex lift in a wind common to all strips take the vectorised loop
        :func:`_qs_strips` (while every twist angle is within the range of its sine and cosine) when no
        per-strip output is wanted; the other cases (and the inspection path, ``want``) the scalar loop over
        the section functions of :mod:`ornithopter.aero.coefficients`. The two agree to rounding (1e-15
        relative, tests/test_aero_approximations.py).
        """
        packed_kind, rho, tree_f, parent, strip_f, par, end = _unpack(data)
        nb = parent.shape[0]
        ns = strip_f.shape[0]
        # per body (rows 0 ... nb - 1) the wind in K_b (3) and the wrench at the body origin (6), then the rows
        # of the vectorised loop's passes (N_PASS): on the stack where it fits, else one allocation
        nrow = nb + N_PASS
        ncol = max(ns, N_BODY_SUM)
        if nrow * ncol <= STACK_SCRATCH:
            scratch = _stack_matrix(nrow, ncol)
        else:
            scratch = np.empty((nrow, ncol))
        S = scratch[:nb]
        for b in range(nb):
            for j in range(N_BODY_SUM):
                S[b, j] = 0.0
        xdot[:] = 0.0
        # body -> inertial rotation of the fuselage
        I00, I01, I02, I10, I11, I12, I20, I21, I22 = quat_rotation(p)
        nw = wind.shape[0]
        common = nw <= 1  # one wind for all strips: the given one, or (no row) the packed one
        has_wind = not common
        if common:
            if nw == 1:
                wi0, wi1, wi2 = wind[0, 0], wind[0, 1], wind[0, 2]
            else:
                wi0, wi1, wi2 = data[H_WIND], data[H_WIND + 1], data[H_WIND + 2]
            w0 = I00 * wi0 + I10 * wi1 + I20 * wi2
            w1 = I01 * wi0 + I11 * wi1 + I21 * wi2
            w2_ = I02 * wi0 + I12 * wi1 + I22 * wi2
            if w0 != 0.0 or w1 != 0.0 or w2_ != 0.0:
                has_wind = True
                for b in range(nb):
                    for j in range(3):
                        S[b, B_WIND + j] = W[b, W_ROT + j] * w0 + W[b, W_ROT + 3 + j] * w1 + W[b, W_ROT + 6 + j] * w2_
        fast = False
        if kind != KIND_WAGNER:  # a constant condition: the vectorised loop is compiled for these kinds only
            if kind != KIND_DELAURIER:
                fast = data[H_FAST] > 0.0 and common and not want
                o = end - N_COL * ns - N_SEG * int(data[H_NSEG])
                G = _matrix(data, o, int(data[H_NSEG]), N_SEG)
                if fast:
                    for g in range(G.shape[0]):
                        jv = int(G[g, G_RATE])
                        if jv >= 0 and not abs(v[jv]) * G[g, G_TWIST] <= SINCOS_BOUND:
                            fast = False
                if fast:
                    C = _matrix(data, end - N_COL * ns, N_COL, ns)
                    _qs_strips(C, G, W, v, S, scratch[nb:], rho)
        if not fast:
            for s in range(ns):
                b = int(strip_f[s, S_BODY])
                jv = int(strip_f[s, S_RATE])
                c = strip_f[s, S_CHORD]
                width = strip_f[s, S_WIDTH]
                if c <= 0.0:
                    continue
                px = strip_f[s, S_POINT]
                py = strip_f[s, S_POINT + 1]
                pz = strip_f[s, S_POINT + 2]
                ec0 = strip_f[s, S_EC]
                ec1 = strip_f[s, S_EC + 1]
                ec2 = strip_f[s, S_EC + 2]
                en0 = strip_f[s, S_EN]
                en1 = strip_f[s, S_EN + 1]
                en2 = strip_f[s, S_EN + 2]
                kt = strip_f[s, S_TWIST]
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
                elif common:
                    ax = S[b, B_WIND]
                    ay = S[b, B_WIND + 1]
                    az = S[b, B_WIND + 2]
                else:
                    g0 = I00 * wind[s, 0] + I10 * wind[s, 1] + I20 * wind[s, 2]
                    g1 = I01 * wind[s, 0] + I11 * wind[s, 1] + I21 * wind[s, 2]
                    g2 = I02 * wind[s, 0] + I12 * wind[s, 1] + I22 * wind[s, 2]
                    ax = W[b, W_ROT] * g0 + W[b, W_ROT + 3] * g1 + W[b, W_ROT + 6] * g2
                    ay = W[b, W_ROT + 1] * g0 + W[b, W_ROT + 4] * g1 + W[b, W_ROT + 7] * g2
                    az = W[b, W_ROT + 2] * g0 + W[b, W_ROT + 5] * g1 + W[b, W_ROT + 8] * g2
                wx = W[b, W_OMEGA]
                wy = W[b, W_OMEGA + 1]
                wz = W[b, W_OMEGA + 2]
                # relative air velocity at the quarter chord: u = wind - (v_b + w x rho)
                ux = ax - (W[b, W_VEL] + wy * pz - wz * py)
                uy = ay - (W[b, W_VEL + 1] + wz * px - wx * pz)
                uz = az - (W[b, W_VEL + 2] + wx * py - wy * px)
                uc = ux * ec0 + uy * ec1 + uz * ec2
                w14 = ux * en0 + uy * en1 + uz * en2
                # (w x e_c) . e_n: normal velocity gained per metre aft along the chord
                rot = (wy * ec2 - wz * ec1) * en0 + (wz * ec0 - wx * ec2) * en1 + (wx * ec1 - wy * ec0) * en2
                w34 = w14 - 0.5 * c * rot
                w2 = w14 - 0.25 * c * rot
                # constant conditions: only the section model of this loop's kind is compiled
                if kind == KIND_QUASI_STEADY:
                    fc, fn, m, alpha = qs_section(rho, uc, w14, w34, w2, c, par[s], x, 2 * s, xdot)
                elif kind == KIND_WAGNER:
                    fc, fn, m, alpha = wagner_section(rho, uc, w14, w34, w2, c, par[s], x, 2 * s, xdot)
                elif kind == KIND_DELAURIER:
                    fc, fn, m, alpha = delaurier_section(rho, uc, w14, w34, w2, c, par[s], x, 2 * s, xdot)
                elif packed_kind == KIND_QUASI_STEADY:
                    fc, fn, m, alpha = qs_section(rho, uc, w14, w34, w2, c, par[s], x, 2 * s, xdot)
                elif packed_kind == KIND_WAGNER:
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
                S[b, B_FORCE] += Fx
                S[b, B_FORCE + 1] += Fy
                S[b, B_FORCE + 2] += Fz
                S[b, B_MOMENT] += py * Fz - pz * Fy + Mx
                S[b, B_MOMENT + 1] += pz * Fx - px * Fz + My
                S[b, B_MOMENT + 2] += px * Fy - py * Fx + Mz
                if want:
                    _detail_row(detail, s, W, b, Fx, Fy, Fz, Mx, My, Mz, alpha, uc, w14, w34, w2, fc, fn, c, width, rho,
                                px, py, pz)
        for b in range(nb - 1, 0, -1):
            a = int(parent[b])
            kx = tree_f[b, G_AXIS]
            ky = tree_f[b, G_AXIS + 1]
            kz = tree_f[b, G_AXIS + 2]
            Q[BODY_RATE + b] += kx * S[b, B_MOMENT] + ky * S[b, B_MOMENT + 1] + kz * S[b, B_MOMENT + 2]
            ox = tree_f[b, G_ORIGIN]
            oy = tree_f[b, G_ORIGIN + 1]
            oz = tree_f[b, G_ORIGIN + 2]
            fx, fy, fz = S[b, B_FORCE], S[b, B_FORCE + 1], S[b, B_FORCE + 2]
            nx, ny, nz = S[b, B_MOMENT], S[b, B_MOMENT + 1], S[b, B_MOMENT + 2]
            f0 = W[b, W_REL] * fx + W[b, W_REL + 1] * fy + W[b, W_REL + 2] * fz
            f1 = W[b, W_REL + 3] * fx + W[b, W_REL + 4] * fy + W[b, W_REL + 5] * fz
            f2 = W[b, W_REL + 6] * fx + W[b, W_REL + 7] * fy + W[b, W_REL + 8] * fz
            m0 = W[b, W_REL] * nx + W[b, W_REL + 1] * ny + W[b, W_REL + 2] * nz
            m1 = W[b, W_REL + 3] * nx + W[b, W_REL + 4] * ny + W[b, W_REL + 5] * nz
            m2 = W[b, W_REL + 6] * nx + W[b, W_REL + 7] * ny + W[b, W_REL + 8] * nz
            S[a, B_FORCE] += f0
            S[a, B_FORCE + 1] += f1
            S[a, B_FORCE + 2] += f2
            S[a, B_MOMENT] += m0 + oy * f2 - oz * f1
            S[a, B_MOMENT + 1] += m1 + oz * f0 - ox * f2
            S[a, B_MOMENT + 2] += m2 + ox * f1 - oy * f0
        for i in range(V_THETA):  # the root wrench [force; moment] pairs with v's twist [v_b; ω_b]
            Q[V_U + i] += S[0, B_FORCE + i]

    return _compiled(core, kind, "_core")


#: The strip loop of each kind (:func:`_strip_loop`), compiled at first use.
_CORE_QUASI_STEADY = _strip_loop(KIND_QUASI_STEADY)
_CORE_WAGNER = _strip_loop(KIND_WAGNER)
_CORE_DELAURIER = _strip_loop(KIND_DELAURIER)
_CORE_ANY = _strip_loop(KIND_ANY)


@njit(cache=True, error_model="numpy", inline="always")
def _run_core(kind, data, p, v, x, W, wind, want, detail, Q, xdot):
    """The strip loop of ``kind`` (a constant of the caller, so that only that loop is typed and compiled).

    ``want`` reaches the loop as a plain boolean (a literal ``False`` would type a second loop).
    """
    want = bool(want)
    if kind == KIND_QUASI_STEADY:
        _CORE_QUASI_STEADY(data, p, v, x, W, wind, want, detail, Q, xdot)
    elif kind == KIND_WAGNER:
        _CORE_WAGNER(data, p, v, x, W, wind, want, detail, Q, xdot)
    elif kind == KIND_DELAURIER:
        _CORE_DELAURIER(data, p, v, x, W, wind, want, detail, Q, xdot)
    else:
        _CORE_ANY(data, p, v, x, W, wind, want, detail, Q, xdot)


def _kernels(kind):
    """The kernels of one section model ``kind`` (:data:`KIND_ANY`: the packed data's), compiled at first use.

    Returns ``(force, field, inspect)``: the force kernels (:data:`~ornithopter.protocols.FORCE_SIGNATURE`)
    in a constant wind (:func:`aero_force`) and in a frozen wind field (:func:`aero_force_field`), and the
    kernel called from Python (:func:`aero_kernel`). Each calls the strip loop of its own kind only.
    """

    def force(t, p, v, x, data, W, Q, xdot):
        """Force kernel (:data:`~ornithopter.protocols.FORCE_SIGNATURE`) of the strips; constants packed in
        ``data`` (:func:`pack_data`), constant wind."""
        _run_core(kind, data, p, v, x, W, W[:0], False, W, Q, xdot)  # no wind row: the packed wind

    def field(t, p, v, x, data, W, Q, xdot):
        """Force kernel of the strips in a frozen wind field: ``data`` = :func:`pack_data` then the field's
        packed parameters (:attr:`ornithopter.aero.gusts.WindField.packed`); each strip sees the constant
        wind plus the field at its own inertial quarter-chord point."""
        packed_kind, rho, tree_f, parent_f, strip_f, par, o = _unpack(data)
        ns = strip_f.shape[0]
        fp = data[o:]
        I00, I01, I02, I10, I11, I12, I20, I21, I22 = quat_rotation(p)
        wind = np.empty((max(ns, 2), 3))
        q = np.empty(3)
        r = np.empty(3)
        w = np.empty(3)
        for s in range(ns):
            b = int(strip_f[s, S_BODY])
            for i in range(3):
                q[i] = W[b, W_POS + i] + W[b, W_ROT + 3 * i] * strip_f[s, S_POINT] \
                    + W[b, W_ROT + 1 + 3 * i] * strip_f[s, S_POINT + 1] \
                    + W[b, W_ROT + 2 + 3 * i] * strip_f[s, S_POINT + 2]
            r[0] = p[P_X] + I00 * q[0] + I01 * q[1] + I02 * q[2]
            r[1] = p[P_Y] + I10 * q[0] + I11 * q[1] + I12 * q[2]
            r[2] = p[P_Z] + I20 * q[0] + I21 * q[1] + I22 * q[2]
            w[0] = data[H_WIND]
            w[1] = data[H_WIND + 1]
            w[2] = data[H_WIND + 2]
            field_wind(fp, r, w)
            for i in range(3):
                wind[s, i] = w[i]
        if ns < 2:
            wind[1] = wind[0]
        _run_core(kind, data[:o], p, v, x, W, wind[:ns] if ns >= 2 else wind, False, W, Q, xdot)

    def inspect(data, p, v, x, wind, want, detail):
        """Generalized aerodynamic force and state rates, returned as one array ``[Q, xdot]``.

        ``data`` from :func:`pack_data`; ``wind`` (1, 3) or (ns, 3) in K_I [m/s]; with ``want`` the
        per-strip outputs are written into ``detail`` (ns, N_DETAIL). All arrays C-contiguous float64.
        """
        nb = int(data[H_NB])
        tree_f = data[N_HEAD:N_HEAD + NGEOM * nb].reshape((nb, NGEOM))
        parent = data[N_HEAD + NGEOM * nb:N_HEAD + NGEOM * nb + nb].astype(np.int64)
        W = np.empty((nb, NWORK))
        forward_kinematics(parent, tree_f, p[P_THETA:], v, W)
        nv = v.shape[0]
        out = np.zeros(nv + x.shape[0])
        _run_core(kind, data, p, v, x, W, wind, want, detail, out[:nv], out[nv:])
        return out

    return (_compiled(force, kind, "aero_force"), _compiled(field, kind, "aero_force_field"),
            _compiled(inspect, kind, "aero_kernel"))


#: The kernels of each kind, ``{kind: (force, field, inspect)}`` (:func:`_kernels`); :func:`kernels`
#: hands them out.
_KERNELS = {kind: _kernels(kind) for kind in (KIND_QUASI_STEADY, KIND_WAGNER, KIND_DELAURIER, KIND_ANY)}
#: The kernels that take the section model from the packed data (:data:`KIND_ANY`): force kernel in a
#: constant wind, in a frozen wind field, and the kernel called from Python.
aero_force, aero_force_field, aero_kernel = _KERNELS[KIND_ANY]


def kernels(kind):
    """``(force, field, inspect)``: the kernels of section model ``kind`` (:data:`KIND_QUASI_STEADY` ...).

    As :func:`aero_force`, :func:`aero_force_field` and :func:`aero_kernel`, but compiling the strip loop
    of that one model (a run compiles the models it uses, not the others).
    """
    return _KERNELS[kind if kind in _KERNELS else KIND_ANY]


_CORES = {KIND_QUASI_STEADY: _CORE_QUASI_STEADY, KIND_WAGNER: _CORE_WAGNER, KIND_DELAURIER: _CORE_DELAURIER,
          KIND_ANY: _CORE_ANY}


def strip_loads(kind, data, p, v, x, wind, want, detail):
    """:func:`aero_kernel` of section model ``kind`` from Python, without a compiled function of its own.

    The kinematics (:func:`~ornithopter.dynamics.recursive.forward_kinematics`) and the strip loop of
    ``kind`` are called from Python, each the one compiled copy that the flight's right-hand side and the
    force kernel use, so the inspection path compiles nothing more (a compiled wrapper calling both
    would be a compilation of both again). Same arguments and result as :func:`aero_kernel`; the
    arrays C-contiguous float64.
    """
    nb = int(data[H_NB])
    tree_f = data[N_HEAD:N_HEAD + NGEOM * nb].reshape((nb, NGEOM))
    parent = data[N_HEAD + NGEOM * nb:N_HEAD + NGEOM * nb + nb].astype(np.int64)
    W = np.empty((nb, NWORK))
    forward_kinematics(parent, tree_f, p[P_THETA:], v, W)
    nv = v.shape[0]
    out = np.zeros(nv + x.shape[0])
    _CORES[kind if kind in _CORES else KIND_ANY](data, p, v, x, W, wind, bool(want), detail, out[:nv], out[nv:])
    return out


def force_kernel(kernel):
    """``kernel`` with its :data:`~ornithopter.protocols.FORCE_SIGNATURE` overload compiled (or loaded from the cache).

    The kernels that a run may not use (the wind-field and parasite-drag
    variants, the other section models) are not compiled when this module is
    imported but when a force model hands one out, so that a run compiles only
    its own kernel.
    """
    if tuple(FORCE_SIGNATURE.args) not in kernel.overloads:
        kernel.compile(FORCE_SIGNATURE)
    return kernel
