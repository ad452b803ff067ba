"""Recursive algorithms on the packed tree, compiled with Numba.

R. Featherstone, *Rigid Body Dynamics Algorithms* (2008), on body-frame
quantities (spatial motion ``[linear; angular]``, force ``[force; moment]``,
each body's quantities in its own frame at its origin). The ``*_ws`` kernels
read a kinematics workspace ``W`` filled by
:func:`~ornithopter.dynamics._layout.forward_kinematics` and write into
preallocated outputs; the others allocate their own workspace:

* :func:`crba_ws`, :func:`crba` — mass matrix (composite-rigid-body algorithm);
* :func:`rnea_ws`, :func:`rnea` — ``τ = M a + C v + E`` (recursive Newton–Euler,
  gravity as a fictitious upward acceleration of the root,
  ``a_0 = -[R(η)ᵀ g_I; 0]``, ``g_I = [0, 0, g]`` NED);
* :func:`aba_ws`, :func:`aba`, :func:`aba_batch` — forward dynamics of a
  floating base (articulated-body algorithm), :func:`crba_rnea_solve` the same
  by CRBA + RNEA + Cholesky;
* :func:`forward_dynamics_packed`, :func:`forward_dynamics_packed_batch` —
  forward dynamics on one packed array of the tree (:func:`pack_context`),
  by CRBA + RNEA + Cholesky for a tree of at most :data:`FD_CRBA_MAX_BODIES`
  bodies and by ABA above (what :meth:`ornithopter.dynamics.Model.forward_dynamics`
  calls);
* :func:`coriolis` — the Coriolis matrix of the paper's eq (12) (see
  :mod:`ornithopter.dynamics.recursive`).

Joint ``k`` moves body ``k + 1`` with motion subspace ``S = [0; z]`` (``z`` the
unit axis in the child frame); ``v[TWIST]`` is the root's spatial velocity in K_0, and the rate of
the joint that moves body b is ``v[BODY_RATE + b]`` (:mod:`ornithopter.dynamics._layout`).
"""

from __future__ import annotations

import numpy as np
from numba import carray, njit, types
from numba.extending import intrinsic

from ..layout import P_THETA
from ._layout import BODY_RATE, G_AXIS, G_ORIGIN, NGEOM, NWORK, W_OMEGA, W_REL, W_VEL, forward_kinematics, motion_transforms
from ._spatial import (cholesky_solve, cross_force, cross_force_bar_matrix, cross_motion, cross_motion_matrix,
                       force_to_parent_add, inertia_to_parent, ldlt_factor6, ldlt_substitute6, motion_to_child,
                       mv6, quat_rotation, root_gravity)

__all__ = ["crba_ws", "rnea_ws", "aba_ws", "aba_workspace", "crba", "rnea", "aba", "aba_batch", "crba_rnea_solve",
           "FD_CRBA_MAX_BODIES", "CTX_HEAD", "pack_context", "forward_dynamics_packed", "forward_dynamics_packed_batch",
           "coriolis", "tree_solve", "tree_factor", "tree_substitute"]


@njit(cache=True, _nrt=False)
def _rel(W, b):
    """R_ab of body ``b`` (row-major, 9 scalars) from the filled ``W``, read without an array view."""
    return (W[b, W_REL], W[b, W_REL + 1], W[b, W_REL + 2], W[b, W_REL + 3], W[b, W_REL + 4], W[b, W_REL + 5],
            W[b, W_REL + 6], W[b, W_REL + 7], W[b, W_REL + 8])


@njit(cache=True, _nrt=False)
def _times_transpose(Ic, b, R):
    """(Ī Rᵀ) of composite ``b`` (``Ic[b, 4:13]`` row-major) and R (9 scalars), row-major 9 scalars."""
    i0, i1, i2 = Ic[b, 4], Ic[b, 5], Ic[b, 6]
    i3, i4, i5 = Ic[b, 7], Ic[b, 8], Ic[b, 9]
    i6, i7, i8 = Ic[b, 10], Ic[b, 11], Ic[b, 12]
    return (i0 * R[0] + i1 * R[1] + i2 * R[2], i0 * R[3] + i1 * R[4] + i2 * R[5], i0 * R[6] + i1 * R[7] + i2 * R[8],
            i3 * R[0] + i4 * R[1] + i5 * R[2], i3 * R[3] + i4 * R[4] + i5 * R[5], i3 * R[6] + i4 * R[7] + i5 * R[8],
            i6 * R[0] + i7 * R[1] + i8 * R[2], i6 * R[3] + i7 * R[4] + i8 * R[5], i6 * R[6] + i7 * R[7] + i8 * R[8])


@njit(cache=True, _nrt=False)
def _motion_to_child_at(W, geom, b, A, a, out):
    """A[out] = X_b A[a] (:func:`~ornithopter.dynamics._spatial.motion_to_child` on rows, no array views)."""
    o0, o1, o2 = geom[b, G_ORIGIN], geom[b, G_ORIGIN + 1], geom[b, G_ORIGIN + 2]
    R = _rel(W, b)
    a0, a1, a2, a3, a4, a5 = A[a, 0], A[a, 1], A[a, 2], A[a, 3], A[a, 4], A[a, 5]
    l0 = a0 + a4 * o2 - a5 * o1
    l1 = a1 + a5 * o0 - a3 * o2
    l2 = a2 + a3 * o1 - a4 * o0
    A[out, 0] = R[0] * l0 + R[3] * l1 + R[6] * l2
    A[out, 1] = R[1] * l0 + R[4] * l1 + R[7] * l2
    A[out, 2] = R[2] * l0 + R[5] * l1 + R[8] * l2
    A[out, 3] = R[0] * a3 + R[3] * a4 + R[6] * a5
    A[out, 4] = R[1] * a3 + R[4] * a4 + R[7] * a5
    A[out, 5] = R[2] * a3 + R[5] * a4 + R[8] * a5


@njit(cache=True, _nrt=False)
def _force_to_parent_add_at(W, geom, b, F, f, out):
    """F[out] += X_bᵀ F[f] (:func:`~ornithopter.dynamics._spatial.force_to_parent_add` on rows, no array views)."""
    o0, o1, o2 = geom[b, G_ORIGIN], geom[b, G_ORIGIN + 1], geom[b, G_ORIGIN + 2]
    R = _rel(W, b)
    f0, f1, f2, f3, f4, f5 = F[f, 0], F[f, 1], F[f, 2], F[f, 3], F[f, 4], F[f, 5]
    gx = R[0] * f0 + R[1] * f1 + R[2] * f2
    gy = R[3] * f0 + R[4] * f1 + R[5] * f2
    gz = R[6] * f0 + R[7] * f1 + R[8] * f2
    F[out, 0] += gx
    F[out, 1] += gy
    F[out, 2] += gz
    F[out, 3] += R[0] * f3 + R[1] * f4 + R[2] * f5 + o1 * gz - o2 * gy
    F[out, 4] += R[3] * f3 + R[4] * f4 + R[5] * f5 + o2 * gx - o0 * gz
    F[out, 5] += R[6] * f3 + R[7] * f4 + R[8] * f5 + o0 * gy - o1 * gx


@njit(cache=True, _nrt=False)
def crba_ws(parent, geom, inertia, W, M, Ic):
    """Mass matrix into ``M`` (nv, nv) by the composite-rigid-body algorithm, from the filled ``W``.

    Composite inertias are carried as ``[m, h (3), Ī (9)]`` (mass, first moment
    and rotational inertia about the body origin) and moved to the parent by
    rotation and the parallel-axis shift; ``Ic`` (nb, 13) is scratch.
    """
    nb = parent.shape[0]
    for b in range(nb):
        Ic[b, 0] = inertia[b, 0, 0]
        Ic[b, 1] = inertia[b, 5, 1]
        Ic[b, 2] = inertia[b, 3, 2]
        Ic[b, 3] = inertia[b, 4, 0]
        for i in range(3):
            for j in range(3):
                Ic[b, 4 + 3 * i + j] = inertia[b, 3 + i, 3 + j]
    nv = BODY_RATE + nb
    Mf = M.reshape(nv * nv)  # one flat loop (a single memset), not one per row
    for i in range(nv * nv):
        Mf[i] = 0.0
    for b in range(nb - 1, -1, -1):
        m = Ic[b, 0]
        hx = Ic[b, 1]
        hy = Ic[b, 2]
        hz = Ic[b, 3]
        if b > 0:
            col = BODY_RATE + b
            zx, zy, zz = geom[b, G_AXIS], geom[b, G_AXIS + 1], geom[b, G_AXIS + 2]
            # F = Ic S = [z × h; Ī z]
            fx = zy * hz - zz * hy
            fy = zz * hx - zx * hz
            fz = zx * hy - zy * hx
            nx = Ic[b, 4] * zx + Ic[b, 5] * zy + Ic[b, 6] * zz
            ny = Ic[b, 7] * zx + Ic[b, 8] * zy + Ic[b, 9] * zz
            nz = Ic[b, 10] * zx + Ic[b, 11] * zy + Ic[b, 12] * zz
            M[col, col] = zx * nx + zy * ny + zz * nz
            j = b
            while j > 0:
                r0, r1, r2, r3, r4, r5, r6, r7, r8 = _rel(W, j)
                ox, oy, oz = geom[j, G_ORIGIN], geom[j, G_ORIGIN + 1], geom[j, G_ORIGIN + 2]
                gx = r0 * fx + r1 * fy + r2 * fz
                gy = r3 * fx + r4 * fy + r5 * fz
                gz = r6 * fx + r7 * fy + r8 * fz
                mx = r0 * nx + r1 * ny + r2 * nz + oy * gz - oz * gy
                my = r3 * nx + r4 * ny + r5 * nz + oz * gx - ox * gz
                mz = r6 * nx + r7 * ny + r8 * nz + ox * gy - oy * gx
                fx, fy, fz, nx, ny, nz = gx, gy, gz, mx, my, mz
                j = parent[j]
                if j > 0:
                    val = nx * geom[j, G_AXIS] + ny * geom[j, G_AXIS + 1] + nz * geom[j, G_AXIS + 2]
                    M[BODY_RATE + j, col] = val
                    M[col, BODY_RATE + j] = val
            M[0, col] = fx
            M[1, col] = fy
            M[2, col] = fz
            M[3, col] = nx
            M[4, col] = ny
            M[5, col] = nz
            M[col, 0] = fx
            M[col, 1] = fy
            M[col, 2] = fz
            M[col, 3] = nx
            M[col, 4] = ny
            M[col, 5] = nz
            # composite of b into its parent: h' = R h, Ī' = R Ī Rᵀ, then the shift by the joint origin o
            R = _rel(W, b)
            ox, oy, oz = geom[b, G_ORIGIN], geom[b, G_ORIGIN + 1], geom[b, G_ORIGIN + 2]
            px = R[0] * hx + R[1] * hy + R[2] * hz
            py = R[3] * hx + R[4] * hy + R[5] * hz
            pz = R[6] * hx + R[7] * hy + R[8] * hz
            T = _times_transpose(Ic, b, R)  # (Ī Rᵀ)[i, k] at 3 i + k
            a = parent[b]
            oo = ox * ox + oy * oy + oz * oz
            oh = ox * px + oy * py + oz * pz
            o = (ox, oy, oz)
            hp = (px, py, pz)
            for i in range(3):
                for k in range(3):
                    s = R[3 * i] * T[k] + R[3 * i + 1] * T[3 + k] + R[3 * i + 2] * T[6 + k]
                    s -= m * o[i] * o[k] + hp[i] * o[k] + o[i] * hp[k]
                    if i == k:
                        s += m * oo + 2.0 * oh
                    Ic[a, 4 + 3 * i + k] += s
            Ic[a, 0] += m
            Ic[a, 1] += px + m * ox
            Ic[a, 2] += py + m * oy
            Ic[a, 3] += pz + m * oz
        else:
            for i in range(3):
                M[i, i] = m
            # [[m 1, -S(h)], [S(h), Ī]]
            M[0, 4] = hz
            M[0, 5] = -hy
            M[1, 3] = -hz
            M[1, 5] = hx
            M[2, 3] = hy
            M[2, 4] = -hx
            M[4, 0] = hz
            M[5, 0] = -hy
            M[3, 1] = -hz
            M[5, 1] = hx
            M[3, 2] = hy
            M[4, 2] = -hx
            for i in range(3):
                for j in range(3):
                    M[3 + i, 3 + j] = Ic[0, 4 + 3 * i + j]


@njit(cache=True, _nrt=False)
def rnea_ws(parent, geom, inertia, W, p, v, a, g, tau, A, F):
    """τ = M a + C v + E into ``tau`` (nv,) by recursive Newton–Euler, from the filled ``W``.

    ``W`` must hold the velocities of ``v``; ``A``, ``F`` (nb, 6) are scratch.
    Transforms act as rotations and cross products with the joint origins.
    """
    nb = parent.shape[0]
    r = quat_rotation(p)
    # root acceleration minus gravity: a_0 - [Rᵀ g_I; 0] (Rᵀ g_I = g × the last row of R)
    A[0, 0] = a[0] - g * r[6]
    A[0, 1] = a[1] - g * r[7]
    A[0, 2] = a[2] - g * r[8]
    A[0, 3] = a[3]
    A[0, 4] = a[4]
    A[0, 5] = a[5]
    for b in range(nb):
        if b > 0:
            pb = parent[b]
            qd = v[BODY_RATE + b]
            qdd = a[BODY_RATE + b]
            zx, zy, zz = geom[b, G_AXIS], geom[b, G_AXIS + 1], geom[b, G_AXIS + 2]
            _motion_to_child_at(W, geom, b, A, pb, b)  # X a_p
            # + S qdd + V_b × (S qd)
            vx, vy, vz = W[b, W_VEL], W[b, W_VEL + 1], W[b, W_VEL + 2]
            wx, wy, wz = W[b, W_OMEGA], W[b, W_OMEGA + 1], W[b, W_OMEGA + 2]
            sx = zx * qd
            sy = zy * qd
            sz = zz * qd
            A[b, 0] += vy * sz - vz * sy
            A[b, 1] += vz * sx - vx * sz
            A[b, 2] += vx * sy - vy * sx
            A[b, 3] += zx * qdd + wy * sz - wz * sy
            A[b, 4] += zy * qdd + wz * sx - wx * sz
            A[b, 5] += zz * qdd + wx * sy - wy * sx
        m = inertia[b, 0, 0]
        hx = inertia[b, 5, 1]
        hy = inertia[b, 3, 2]
        hz = inertia[b, 4, 0]
        vx, vy, vz = W[b, W_VEL], W[b, W_VEL + 1], W[b, W_VEL + 2]
        wx, wy, wz = W[b, W_OMEGA], W[b, W_OMEGA + 1], W[b, W_OMEGA + 2]
        ax, ay, az, bx, by, bz = A[b, 0], A[b, 1], A[b, 2], A[b, 3], A[b, 4], A[b, 5]
        # I a = [m a_lin + a_ang × h; h × a_lin + Ī a_ang]; momentum I V likewise
        f0 = m * ax + by * hz - bz * hy
        f1 = m * ay + bz * hx - bx * hz
        f2 = m * az + bx * hy - by * hx
        n0 = hy * az - hz * ay + inertia[b, 3, 3] * bx + inertia[b, 3, 4] * by + inertia[b, 3, 5] * bz
        n1 = hz * ax - hx * az + inertia[b, 4, 3] * bx + inertia[b, 4, 4] * by + inertia[b, 4, 5] * bz
        n2 = hx * ay - hy * ax + inertia[b, 5, 3] * bx + inertia[b, 5, 4] * by + inertia[b, 5, 5] * bz
        k0 = m * vx + wy * hz - wz * hy
        k1 = m * vy + wz * hx - wx * hz
        k2 = m * vz + wx * hy - wy * hx
        j0 = hy * vz - hz * vy + inertia[b, 3, 3] * wx + inertia[b, 3, 4] * wy + inertia[b, 3, 5] * wz
        j1 = hz * vx - hx * vz + inertia[b, 4, 3] * wx + inertia[b, 4, 4] * wy + inertia[b, 4, 5] * wz
        j2 = hx * vy - hy * vx + inertia[b, 5, 3] * wx + inertia[b, 5, 4] * wy + inertia[b, 5, 5] * wz
        # + V ×* (I V) = [ω × k; v × k + ω × j]
        F[b, 0] = f0 + wy * k2 - wz * k1
        F[b, 1] = f1 + wz * k0 - wx * k2
        F[b, 2] = f2 + wx * k1 - wy * k0
        F[b, 3] = n0 + vy * k2 - vz * k1 + wy * j2 - wz * j1
        F[b, 4] = n1 + vz * k0 - vx * k2 + wz * j0 - wx * j2
        F[b, 5] = n2 + vx * k1 - vy * k0 + wx * j1 - wy * j0
    for b in range(nb - 1, 0, -1):
        tau[BODY_RATE + b] = F[b, 3] * geom[b, G_AXIS] + F[b, 4] * geom[b, G_AXIS + 1] + F[b, 5] * geom[b, G_AXIS + 2]
        _force_to_parent_add_at(W, geom, b, F, b, parent[b])
    for i in range(6):
        tau[i] = F[0, i]



@njit(cache=True)
def aba_ws(parent, geom, inertia, W, p, v, tau, g, qdd, V6, du, IA, S33, S6):
    """v̇ solving M v̇ + C v + E = τ into ``qdd`` (nv,) by the articulated-body algorithm.

    Reads the filled ``W`` (velocities of ``v``); the remaining arrays are
    scratch (:func:`aba_workspace`). Transforms act as rotations and cross
    products with the joint origins.
    """
    nb = parent.shape[0]
    c = V6[0]
    pA = V6[1]
    U = V6[2]
    Acc = V6[3]
    d = du[0]
    u = du[1]
    Ia = IA[nb]
    tmp = S6[0]
    h = S6[1]
    Vb = S6[2]
    Sq = S6[3]
    pa = S6[4]
    ag = S6[5]
    for i in range(6):
        Sq[i] = 0.0
        c[0, i] = 0.0
    for b in range(nb):
        for i in range(6):
            Vb[i] = W[b, W_VEL + i]
            for j in range(6):
                IA[b, i, j] = inertia[b, i, j]
        if b > 0:
            qd = v[BODY_RATE + b]
            Sq[3] = geom[b, G_AXIS] * qd
            Sq[4] = geom[b, G_AXIS + 1] * qd
            Sq[5] = geom[b, G_AXIS + 2] * qd
            cross_motion(Vb, Sq, c[b])
        mv6(inertia[b], Vb, h)
        cross_force(Vb, h, pA[b])
    for b in range(nb - 1, 0, -1):
        ax, ay, az = geom[b, G_AXIS], geom[b, G_AXIS + 1], geom[b, G_AXIS + 2]
        for i in range(6):
            U[b, i] = IA[b, i, 3] * ax + IA[b, i, 4] * ay + IA[b, i, 5] * az
        d[b] = U[b, 3] * ax + U[b, 4] * ay + U[b, 5] * az
        u[b] = tau[BODY_RATE + b] - (pA[b, 3] * ax + pA[b, 4] * ay + pA[b, 5] * az)
        inv = 1.0 / d[b]
        for i in range(6):
            for j in range(6):
                Ia[i, j] = IA[b, i, j] - U[b, i] * U[b, j] * inv
        mv6(Ia, c[b], pa)
        for i in range(6):
            pa[i] += pA[b, i] + U[b, i] * u[b] * inv
        pb = parent[b]
        R = W[b, W_REL:W_REL + 9]
        o = geom[b, G_ORIGIN:G_ORIGIN + 3]
        inertia_to_parent(R, o, Ia, IA[pb], S33)
        force_to_parent_add(R, o, pa, pA[pb])
    # root: IA0 a0' = tau0 - pA0, with a0' = a0 - a_g
    for i in range(6):
        pa[i] = tau[i] - pA[0, i]
        for j in range(6):
            Ia[i, j] = IA[0, i, j]
    cholesky_solve(Ia, pa, Ia.shape[0])   # not a literal 6: one specialisation
    root_gravity(p, g, ag)
    for i in range(6):
        Acc[0, i] = pa[i]
        qdd[i] = pa[i] + ag[i]
    for b in range(1, nb):
        ax, ay, az = geom[b, G_AXIS], geom[b, G_AXIS + 1], geom[b, G_AXIS + 2]
        motion_to_child(W[b, W_REL:W_REL + 9], geom[b, G_ORIGIN:G_ORIGIN + 3], Acc[parent[b]], tmp)
        for i in range(6):
            tmp[i] += c[b, i]
        s = 0.0
        for i in range(6):
            s += U[b, i] * tmp[i]
        acc = (u[b] - s) / d[b]
        qdd[BODY_RATE + b] = acc
        for i in range(6):
            Acc[b, i] = tmp[i]
        Acc[b, 3] += ax * acc
        Acc[b, 4] += ay * acc
        Acc[b, 5] += az * acc


@njit(cache=True)
def aba_workspace(nb):
    """Scratch arrays of :func:`aba_ws` for a tree of ``nb`` bodies."""
    return np.empty((4, nb, 6)), np.empty((2, nb)), np.empty((nb + 1, 6, 6)), np.empty((6, 3, 3)), np.empty((6, 6))


@njit(cache=True)
def crba(parent, geom, inertia, theta):
    """Mass matrix M(θ), (nv, nv), by the composite-rigid-body algorithm."""
    nb = parent.shape[0]
    W = np.empty((nb, NWORK))
    forward_kinematics(parent, geom, theta, np.zeros(BODY_RATE + nb), W)
    M = np.empty((BODY_RATE + nb, BODY_RATE + nb))
    crba_ws(parent, geom, inertia, W, M, np.empty((nb, 13)))
    return M


@njit(cache=True)
def rnea(parent, geom, inertia, p, v, a, g):
    """τ = M(θ) a + C(p, v) v + E(p), (nv,), by recursive Newton–Euler."""
    nb = parent.shape[0]
    W = np.empty((nb, NWORK))
    forward_kinematics(parent, geom, p[P_THETA:], v, W)
    tau = np.empty(BODY_RATE + nb)
    rnea_ws(parent, geom, inertia, W, p, v, a, g, tau, np.empty((nb, 6)), np.empty((nb, 6)))
    return tau


@njit(cache=True)
def aba(parent, geom, inertia, p, v, tau, g):
    """v̇ solving M v̇ + C v + E = τ, (nv,), by the articulated-body algorithm."""
    nb = parent.shape[0]
    W = np.empty((nb, NWORK))
    forward_kinematics(parent, geom, p[P_THETA:], v, W)
    qdd = np.empty(BODY_RATE + nb)
    aba_ws(parent, geom, inertia, W, p, v, tau, g, qdd, *aba_workspace(nb))
    return qdd


@njit(cache=True)
def aba_into(parent, geom, inertia, p, v, tau, g, out):
    """v̇ solving M v̇ + C v + E = τ into ``out`` (nv,): :func:`aba` without the returned array.

    The same arithmetic as :func:`aba` (bit for bit); a caller from Python
    allocates ``out`` itself, cheaper than boxing a returned array.
    """
    nb = parent.shape[0]
    W = np.empty((nb, NWORK))
    forward_kinematics(parent, geom, p[P_THETA:], v, W)
    V6, du, IA, S33, S6 = aba_workspace(nb)
    aba_ws(parent, geom, inertia, W, p, v, tau, g, out, V6, du, IA, S33, S6)


@njit(cache=True)
def aba_batch(parent, geom, inertia, P, Vs, TAU, g):
    """Forward dynamics of many states: row k of the result solves state k, (N, nv)."""
    nb = parent.shape[0]
    N = P.shape[0]
    out = np.empty((N, BODY_RATE + nb))
    W = np.empty((nb, NWORK))
    work = aba_workspace(nb)
    for k in range(N):
        forward_kinematics(parent, geom, P[k, P_THETA:], Vs[k], W)
        aba_ws(parent, geom, inertia, W, P[k], Vs[k], TAU[k], g, out[k], *work)
    return out


@njit(cache=True)
def crba_rnea_solve(parent, geom, inertia, p, v, tau, g):
    """v̇ by CRBA + RNEA + Cholesky (the alternative to :func:`aba`) on one kinematics pass, (nv,)."""
    nb = parent.shape[0]
    nv = BODY_RATE + nb
    W = np.empty((nb, NWORK))
    forward_kinematics(parent, geom, p[P_THETA:], v, W)
    M = np.empty((nv, nv))
    crba_ws(parent, geom, inertia, W, M, np.empty((nb, 13)))
    b = np.empty(nv)
    rnea_ws(parent, geom, inertia, W, p, v, np.zeros(nv), g, b, np.empty((nb, 6)), np.empty((nb, 6)))
    for i in range(nv):
        b[i] = tau[i] - b[i]
    cholesky_solve(M, b, nv)
    return b


@njit(cache=True, _nrt=False)
def _dof_parent(parent, i):
    """The parent of velocity coordinate ``i`` in the tree of coordinates: i − 1 in the root's six, else the
    coordinate of the parent body's joint (the root's last, 5, for a child of the root); −1 for coordinate 0."""
    if i < BODY_RATE + 1:
        return i - 1
    a = parent[i - BODY_RATE]
    return BODY_RATE if a == 0 else BODY_RATE + a


@njit(cache=True, _nrt=False)
def tree_solve(parent, H, b, nv):
    """Solve H x = b for a mass matrix H (nv, nv) of the tree ``parent`` in place: b becomes x, H is overwritten.

    Featherstone's LTDL factorization H = Lᵀ D L exploiting the branch-induced sparsity (RBDA § 6.5): the
    joint coordinates are eliminated leaves first, each against its ancestors only (the joints above it and
    the root's six, the latter as one unrolled rank-one update), which leaves the root's articulated 6 × 6
    block, solved by an unrolled L D Lᵀ (the operations of :func:`~ornithopter.dynamics._spatial.ldlt_solve6`).
    Reads the lower triangle of H only. Each pivot's reciprocal is taken once (multiplications instead of
    divisions), so x agrees with :func:`cholesky_solve` to rounding, not bit for bit. :func:`tree_factor`
    then :func:`tree_substitute`: a caller may factor before b is known.
    """
    tree_factor(parent, H, nv)
    tree_substitute(parent, H, b, nv)


@njit(cache=True, _nrt=False)
def tree_factor(parent, H, nv):
    """The factorization of :func:`tree_solve` in place (it does not need b): H becomes its L, D⁻¹ (the joints)
    and the root's articulated block's L D Lᵀ (the operations of :func:`~ornithopter.dynamics._spatial.ldlt_solve6`)."""
    r = BODY_RATE + 1
    for k in range(nv - 1, r - 1, -1):  # joints, leaves first: H_kk is final when k is reached
        inv = 1.0 / H[k, k]
        i = _dof_parent(parent, k)
        while i >= r:  # the joints above k
            a = H[k, i] * inv
            j = i
            while j >= r:
                H[i, j] -= a * H[k, j]
                j = _dof_parent(parent, j)
            for j in range(r):
                H[i, j] -= a * H[k, j]
            H[k, i] = a
            i = _dof_parent(parent, i)
        # the root's block, row k's six entries held in registers: the same products as
        # ``a_i = H[k, i] inv; H[i, j] -= a_i H[k, j]`` without reloading row k after each store
        l0 = H[k, 0]
        l1 = H[k, 1]
        l2 = H[k, 2]
        l3 = H[k, 3]
        l4 = H[k, 4]
        l5 = H[k, 5]
        a0 = l0 * inv
        a1 = l1 * inv
        a2 = l2 * inv
        a3 = l3 * inv
        a4 = l4 * inv
        a5 = l5 * inv
        H[0, 0] -= a0 * l0
        H[1, 0] -= a1 * l0
        H[1, 1] -= a1 * l1
        H[2, 0] -= a2 * l0
        H[2, 1] -= a2 * l1
        H[2, 2] -= a2 * l2
        H[3, 0] -= a3 * l0
        H[3, 1] -= a3 * l1
        H[3, 2] -= a3 * l2
        H[3, 3] -= a3 * l3
        H[4, 0] -= a4 * l0
        H[4, 1] -= a4 * l1
        H[4, 2] -= a4 * l2
        H[4, 3] -= a4 * l3
        H[4, 4] -= a4 * l4
        H[5, 0] -= a5 * l0
        H[5, 1] -= a5 * l1
        H[5, 2] -= a5 * l2
        H[5, 3] -= a5 * l3
        H[5, 4] -= a5 * l4
        H[5, 5] -= a5 * l5
        H[k, 0] = a0
        H[k, 1] = a1
        H[k, 2] = a2
        H[k, 3] = a3
        H[k, 4] = a4
        H[k, 5] = a5
        H[k, k] = inv
    # the root's articulated block: L D Lᵀ in place, its lower triangle becoming L below the diagonal and
    # the reciprocal pivots on it (the tuple of ldlt_factor6, column by column)
    f = ldlt_factor6(H)
    n = 0
    for j in range(6):
        for i in range(j, 6):
            H[i, j] = f[n]
            n += 1


@njit(cache=True, _nrt=False)
def tree_substitute(parent, H, b, nv):
    """The substitutions of :func:`tree_solve` on the factor of :func:`tree_factor`: b becomes x."""
    r = BODY_RATE + 1
    for k in range(nv - 1, r - 1, -1):  # b ← L⁻ᵀ b over the joints
        bk = b[k]
        j = _dof_parent(parent, k)
        while j >= r:
            b[j] -= H[k, j] * bk
            j = _dof_parent(parent, j)
        for j in range(r):
            b[j] -= H[k, j] * bk
    # the root's articulated block on its factor (column by column, as tree_factor stored it)
    f = (H[0, 0], H[1, 0], H[2, 0], H[3, 0], H[4, 0], H[5, 0], H[1, 1], H[2, 1], H[3, 1], H[4, 1], H[5, 1],
         H[2, 2], H[3, 2], H[4, 2], H[5, 2], H[3, 3], H[4, 3], H[5, 3], H[4, 4], H[5, 4], H[5, 5])
    b[0], b[1], b[2], b[3], b[4], b[5] = ldlt_substitute6(f, b[0], b[1], b[2], b[3], b[4], b[5])
    for k in range(r, nv):  # x_k = D⁻¹ b_k − Σ L_kj x_j over the ancestors, root first
        s = b[k] * H[k, k]
        j = _dof_parent(parent, k)
        while j >= r:
            s -= H[k, j] * b[j]
            j = _dof_parent(parent, j)
        for j in range(r):
            s -= H[k, j] * b[j]
        b[k] = s


#: Largest tree (bodies) that :func:`forward_dynamics_packed` solves by CRBA + RNEA + Cholesky; ABA above it.
#: Both are exact; for a small tree the O(nv³) Cholesky of the mass matrix costs less than ABA's
#: 6 × 6 articulated-inertia products per body (``benchmarks/bench_dynamics.py``).
FD_CRBA_MAX_BODIES = 12
#: Floats ahead of the tree in a packed context (:func:`pack_context`): ``nb``, ``g``.
CTX_HEAD = 2


def pack_context(parent, geom, inertia, g) -> np.ndarray:
    """The tree, gravity and a scratch block in one float64 array, what :func:`forward_dynamics_packed` reads.

    Parameters
    ----------
    parent : (nb,) int array
        Parent index per body (``PackedTree.parent``).
    geom : (nb, NGEOM) float64 array
    inertia : (nb, 6, 6) float64 array [kg, kg m, kg m^2]
    g : float [m/s^2]
        Gravitational acceleration along +z_I.

    Returns
    -------
    ctx : float64 ndarray
        ``[nb, g]``, then the parent indices as int64 bit patterns, ``geom`` and
        ``inertia`` row-major (read only by the kernels), then the scratch
        block of :func:`forward_dynamics_packed` (overwritten by each call).
    """
    parent = np.ascontiguousarray(parent, dtype=np.int64)
    nb = parent.shape[0]
    o = CTX_HEAD + nb * (1 + NGEOM + 36)
    ctx = np.zeros(o + _fd_scratch_size(nb))
    ctx[0] = nb
    ctx[1] = g
    ctx[CTX_HEAD:CTX_HEAD + nb] = parent.view(np.float64)
    o = CTX_HEAD + nb
    ctx[o:o + nb * NGEOM] = np.asarray(geom, dtype=np.float64).reshape(-1)
    o += nb * NGEOM
    ctx[o:o + nb * 36] = np.asarray(inertia, dtype=np.float64).reshape(-1)
    return ctx


@intrinsic
def _f8_at(typingctx, arr, offset):
    """Pointer to the float64 ``arr.flat[offset]`` of a C-contiguous array (no bounds check)."""
    def codegen(context, builder, sig, args):
        ary = context.make_array(sig.args[0])(context, builder, args[0])
        return builder.gep(ary.data, [context.cast(builder, args[1], sig.args[1], types.intp)])

    return types.CPointer(types.float64)(arr, offset), codegen


@intrinsic
def _i8_at(typingctx, arr, offset):
    """``_f8_at`` read as a pointer to int64 (the parent indices' bit patterns)."""
    def codegen(context, builder, sig, args):
        ary = context.make_array(sig.args[0])(context, builder, args[0])
        ptr = builder.gep(ary.data, [context.cast(builder, args[1], sig.args[1], types.intp)])
        return builder.bitcast(ptr, context.get_value_type(types.int64).as_pointer())

    return types.CPointer(types.int64)(arr, offset), codegen


@njit(cache=True)
def _context_views(ctx):
    """``parent, geom, inertia, g`` of a packed context, as views (nothing copied).

    The views are made from raw pointers (``numba.carray``): no reshape and no
    reference count to update, valid while ``ctx`` is, so only for use inside
    compiled code during one call.
    """
    nb = int(ctx[0])
    parent = carray(_i8_at(ctx, CTX_HEAD), nb)
    o = CTX_HEAD + nb
    geom = carray(_f8_at(ctx, o), (nb, NGEOM))
    o += nb * NGEOM
    inertia = carray(_f8_at(ctx, o), (nb, 6, 6))
    return parent, geom, inertia, ctx[1]


@njit(cache=True)
def _fd_scratch_size(nb):
    nv = BODY_RATE + nb
    if nb <= FD_CRBA_MAX_BODIES:
        return nb * NWORK + nv * nv + nb * 13 + 2 * nv + 12 * nb
    return nb * NWORK + 24 * nb + 2 * nb + (nb + 1) * 36 + 54 + 36


@njit(cache=True)
def _fd_solve(parent, geom, inertia, g, p, v, tau, out, blk):
    """v̇ into ``out``: CRBA + RNEA + Cholesky up to FD_CRBA_MAX_BODIES bodies, ABA above; ``blk`` is scratch."""
    nb = parent.shape[0]
    nv = BODY_RATE + nb
    # views of the scratch block from raw pointers (numba.carray): no reshape, no reference counts
    W = carray(_f8_at(blk, 0), (nb, NWORK))
    o = nb * NWORK
    forward_kinematics(parent, geom, p[P_THETA:], v, W)
    if nb <= FD_CRBA_MAX_BODIES:
        M = carray(_f8_at(blk, o), (nv, nv))
        o += nv * nv
        Ic = carray(_f8_at(blk, o), (nb, 13))
        o += nb * 13
        a = carray(_f8_at(blk, o), nv)
        o += nv
        b = carray(_f8_at(blk, o), nv)
        o += nv
        A = carray(_f8_at(blk, o), (nb, 6))
        o += 6 * nb
        F = carray(_f8_at(blk, o), (nb, 6))
        crba_ws(parent, geom, inertia, W, M, Ic)
        for i in range(nv):
            a[i] = 0.0
        rnea_ws(parent, geom, inertia, W, p, v, a, g, b, A, F)
        for i in range(nv):
            b[i] = tau[i] - b[i]
        cholesky_solve(M, b, nv)
        for i in range(nv):
            out[i] = b[i]
    else:
        V6 = carray(_f8_at(blk, o), (4, nb, 6))
        o += 24 * nb
        du = carray(_f8_at(blk, o), (2, nb))
        o += 2 * nb
        IA = carray(_f8_at(blk, o), (nb + 1, 6, 6))
        o += (nb + 1) * 36
        S33 = carray(_f8_at(blk, o), (6, 3, 3))
        o += 54
        S6 = carray(_f8_at(blk, o), (6, 6))
        aba_ws(parent, geom, inertia, W, p, v, tau, g, out, V6, du, IA, S33, S6)


@njit(cache=True)
def forward_dynamics_packed(ctx, p, v, tau, out):
    """v̇ solving M v̇ + C v + E = τ into ``out`` (nv,), the tree read from one packed array.

    Parameters
    ----------
    ctx : float64 array
        :func:`pack_context` of the tree and gravity (its scratch tail is overwritten).
    p : (nq,) float64 array
    v, tau : (nv,) float64 arrays
    out : (nv,) float64 array
        Receives v̇ [m/s^2, rad/s^2]; may be the same array as ``v`` or ``tau``.

    Returns
    -------
    status : int
        0; or 1, 2, 3, 4 for the first of ``p``, ``v``, ``tau``, ``out`` of the
        wrong length or not contiguous (then nothing is written).

    Notes
    -----
    A tree of at most :data:`FD_CRBA_MAX_BODIES` bodies is solved by CRBA,
    RNEA and a Cholesky factorization of M on one kinematics pass (the
    arithmetic of :func:`crba_rnea_solve`, bit for bit), a larger one by
    :func:`aba_ws`. The scratch block is the tail of ``ctx``: nothing is
    allocated, and two calls must not run at once on one ``ctx`` (the
    kernel is compiled without ``nogil``, so a call holds the GIL throughout
    and threads calling it take turns).
    """
    parent, geom, inertia, g = _context_views(ctx)
    nb = parent.shape[0]
    nv = BODY_RATE + nb
    if p.shape[0] != nv + 1 or p.strides[0] != 8:
        return 1
    if v.shape[0] != nv or v.strides[0] != 8:
        return 2
    if tau.shape[0] != nv or tau.strides[0] != 8:
        return 3
    if out.shape[0] != nv or out.strides[0] != 8:
        return 4
    _fd_solve(parent, geom, inertia, g, p, v, tau, out, carray(_f8_at(ctx, CTX_HEAD + nb * (1 + NGEOM + 36)),
                                                               _fd_scratch_size(nb)))
    return 0


@njit(cache=True)
def forward_dynamics_packed_batch(ctx, P, Vs, TAU):
    """Row k solves state k (rows of P (N, nq), Vs and TAU (N, nv)) as :func:`forward_dynamics_packed`, (N, nv)."""
    parent, geom, inertia, g = _context_views(ctx)
    nb = parent.shape[0]
    N = P.shape[0]
    out = np.empty((N, BODY_RATE + nb))
    blk = np.empty(_fd_scratch_size(nb))
    for k in range(N):
        _fd_solve(parent, geom, inertia, g, P[k], Vs[k], TAU[k], out[k], blk)
    return out


@njit(cache=True)
def coriolis(parent, geom, inertia, theta, v):
    """Coriolis matrix C(θ, v) of the paper's eq (12) factorization, (nv, nv)."""
    nb = parent.shape[0]
    nv = BODY_RATE + nb
    X = np.empty((nb, 6, 6))
    W = np.empty((nb, NWORK))
    forward_kinematics(parent, geom, theta, v, W)
    motion_transforms(parent, geom, W, X)
    Ib = inertia
    J = np.zeros((nb, 6, nv))
    Jd = np.zeros((nb, 6, nv))
    for i in range(6):
        J[0, i, i] = 1.0
    C = np.zeros((nv, nv))
    H = np.zeros((6, nv))
    Vb = np.empty(6)
    h = np.empty(6)
    Sq = np.zeros(6)
    B = np.empty((6, 6))
    Wm = np.empty((6, 6))
    K = np.empty((6, nv))
    IJ = np.empty((6, nv))
    col = np.empty(6)
    tmp = np.empty(6)
    for b in range(nb):
        if b > 0:
            pb = parent[b]
            ax, ay, az = geom[b, G_AXIS], geom[b, G_AXIS + 1], geom[b, G_AXIS + 2]
            qd = v[BODY_RATE + b]
            Sq[3] = ax * qd
            Sq[4] = ay * qd
            Sq[5] = az * qd
            for k in range(nv):
                for i in range(6):
                    s = 0.0
                    t = 0.0
                    for j in range(6):
                        s += X[b, i, j] * J[pb, j, k]
                        t += X[b, i, j] * Jd[pb, j, k]
                    J[b, i, k] = s
                    Jd[b, i, k] = t
            J[b, 3, BODY_RATE + b] += ax
            J[b, 4, BODY_RATE + b] += ay
            J[b, 5, BODY_RATE + b] += az
            # Jd_b = X Jd_p - (S qd) x J_b
            for k in range(nv):
                for i in range(6):
                    col[i] = J[b, i, k]
                cross_motion(Sq, col, tmp)
                for i in range(6):
                    Jd[b, i, k] -= tmp[i]
        for i in range(6):
            s = 0.0
            for k in range(nv):
                s += J[b, i, k] * v[k]
            Vb[i] = s
        I = Ib[b]
        mv6(I, Vb, h)
        # B = 1/2 (V x* I + I V x + bar(h))
        cross_force_bar_matrix(h, B)
        cross_motion_matrix(Vb, Wm)
        for i in range(6):
            for j in range(6):
                s = 0.0
                t = 0.0
                for k in range(6):
                    # (V x*) = -(V x)^T  => (V x* I)[i, j] = -sum_k Wm[k, i] I[k, j]
                    s -= Wm[k, i] * I[k, j]
                    t += I[i, k] * Wm[k, j]
                B[i, j] = 0.5 * (B[i, j] + s + t)
        # K = I Jd + B J ; IJ = I J
        for i in range(6):
            for k in range(nv):
                s = 0.0
                t = 0.0
                for j in range(6):
                    s += I[i, j] * Jd[b, j, k] + B[i, j] * J[b, j, k]
                    t += I[i, j] * J[b, j, k]
                K[i, k] = s
                IJ[i, k] = t
        for r in range(nv):
            for k in range(nv):
                s = 0.0
                for i in range(6):
                    s += J[b, i, r] * K[i, k]
                C[r, k] += s
        for r in range(6):
            for k in range(nv):
                s = 0.0
                for i in range(6):
                    s += J[b, i, r] * IJ[i, k]
                H[r, k] += s
    # floating-base (Boltzmann–Hamel) completion
    h0 = np.empty(6)
    for i in range(6):
        s = 0.0
        for k in range(nv):
            s += H[i, k] * v[k]
        h0[i] = s
    for i in range(6):
        Vb[i] = v[i]
    cross_motion_matrix(Vb, Wm)
    cross_force_bar_matrix(h0, B)
    for i in range(6):
        for k in range(nv):
            s = 0.0
            for j in range(6):
                s -= Wm[j, i] * H[j, k]  # (V0 x* H)[i, k]
            C[i, k] -= 0.5 * s
            C[k, i] += 0.5 * s
    for i in range(6):
        for j in range(6):
            C[i, j] += 0.5 * B[i, j]
    return C
