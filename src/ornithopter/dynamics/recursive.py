"""Numeric engine: recursive spatial-algebra dynamics of a floating-base tree.

The engine works for trees of any size without symbolic work. All kernels are
compiled with Numba and operate on body-frame quantities:

* spatial motion vectors are ``[linear; angular]`` (Pinocchio's order), force
  vectors ``[force; moment]``; every body quantity is expressed in the body's
  own frame, at the body frame origin;
* the root's spatial velocity is ``v[0:6]`` (velocity of the root origin and
  angular velocity, both in K_0), and joint ``k`` moves body ``k + 1`` with
  motion subspace ``S = [0; z]`` (``z`` the unit axis in the child frame);
* gravity enters as a fictitious upward acceleration of the root (the usual
  recursive Newton–Euler trick), ``a_0 = -[R(η)ᵀ g_I; 0]`` with
  ``g_I = [0, 0, g]`` (NED).

Algorithms (R. Featherstone, *Rigid Body Dynamics Algorithms*, 2008):

* ``mass_matrix`` — composite-rigid-body algorithm (CRBA);
* ``coriolis_vector``, ``generalized_gravity``, ``inverse_dynamics`` —
  recursive Newton–Euler (RNEA);
* ``forward_dynamics`` — articulated-body algorithm (ABA) for a floating
  base;
* ``coriolis_matrix`` — the factorization of the paper's eq (12) (a
  Christoffel-type form completed with the Boltzmann–Hamel term of the
  floating base), built from body Jacobians: with ``J_b`` the body-frame
  Jacobian of body ``b``, ``I_b`` its spatial inertia, ``V_b = J_b v`` and
  ``h_b = I_b V_b``,

  .. math::

      C = \\sum_b J_b^T \\left[ I_b \\dot J_b + \\tfrac12 \\left( V_b\\times^* I_b
          + I_b V_b\\times + \\bar{h}_b \\right) J_b \\right]
          + \\tfrac12 \\left( P^T \\bar{h}_0 P - P^T V_0\\times^* H + H^T (V_0\\times^*)^T P \\right)

  where ``P = [I_6, 0]`` selects the base, ``H = P M`` is the base row of the
  mass matrix, ``h_0 = H v`` the vehicle's spatial momentum in K_0 and
  ``\\bar{h} V = V \\times^* h``. The first sum is the body-level Christoffel
  construction (Echeandia & Wensing 2021, the one Pinocchio's
  ``computeCoriolisMatrix`` uses); the last bracket is skew-symmetric with
  zero product with ``v`` and turns it into eq (12). ``Ṁ − 2C`` is
  skew-symmetric and ``C v`` equals the RNEA's velocity term.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from ..kinematics import TreeArrays, tree_arrays
from ..vehicle.description import Vehicle

__all__ = ["RecursiveEngine", "PackedTree", "pack_tree", "spatial_inertia", "workspace", "forward_kinematics",
           "quat_to_matrix", "cholesky_solve", "NWORK"]

def spatial_inertia(mass: float, com, inertia) -> np.ndarray:
    """Spatial inertia of a rigid body about its frame origin, ``[linear; angular]`` order.

    Parameters
    ----------
    mass : float [kg]
    com : (3,) array_like [m]
        Centre of mass in the body frame.
    inertia : (3, 3) array_like [kg m^2]
        Inertia about the centre of mass, body frame.

    Returns
    -------
    I : (6, 6) ndarray [kg, kg m, kg m^2]
        ``[[m 1, -m S(c)], [m S(c), I_c - m S(c) S(c)]]``; the spatial momentum
        of a body moving with ``[v; ω]`` is ``I @ [v; ω]``.
    """
    c = np.asarray(com, dtype=float)
    Sc = np.array([[0.0, -c[2], c[1]], [c[2], 0.0, -c[0]], [-c[1], c[0], 0.0]])
    out = np.zeros((6, 6))
    out[:3, :3] = mass * np.eye(3)
    out[:3, 3:] = -mass * Sc
    out[3:, :3] = mass * Sc
    out[3:, 3:] = np.asarray(inertia, dtype=float) - mass * Sc @ Sc
    return out


#: Floats per body in the packed geometry: R0 (9, row-major), joint origin (3), unit joint axis (3).
NGEOM = 15
#: Columns per body of the kinematics workspace filled by :func:`forward_kinematics`:
#: ``R_0b`` (9, row-major, body → fuselage), ``R_ab`` (9, body → parent), ``r_0b`` (3, body origin in
#: K_0), ``v_b`` (3, body-origin velocity in the body frame), ``ω_b`` (3, body frame).
NWORK = 27


class PackedTree(NamedTuple):
    """The packed tree every compiled kernel reads (one layout for dynamics and aerodynamics).

    Attributes
    ----------
    parent : (nb,) int64 ndarray
        Parent index per body (-1 for the root, ``parent[b] < b``).
    geom : (nb, 15) float64 ndarray
        Per body: fixed rotation parent→child at zero angle ``R0`` (row-major, 9),
        joint origin in the parent frame (3) [m], unit joint axis in the child frame (3).
    inertia : (nb, 6, 6) float64 ndarray [kg, kg m, kg m^2]
        Spatial inertia of each body about its frame origin (:func:`spatial_inertia`).
    """

    parent: np.ndarray
    geom: np.ndarray
    inertia: np.ndarray


def pack_tree(tree: TreeArrays) -> PackedTree:
    """Pack a tree into the read-only arrays of :class:`PackedTree`."""
    nb = tree.nb
    geom = np.zeros((nb, NGEOM))
    inertia = np.zeros((nb, 6, 6))
    for b in range(nb):
        geom[b, 0:9] = np.asarray(tree.R0[b]).ravel()
        geom[b, 9:12] = tree.origin[b]
        geom[b, 12:15] = tree.axis[b]
        inertia[b] = spatial_inertia(tree.mass[b], tree.com[b], tree.inertia[b])
    parent = np.ascontiguousarray(tree.parent, dtype=np.int64)
    for a in (geom, inertia, parent):
        a.setflags(write=False)
    return PackedTree(parent, geom, inertia)


def workspace(nb: int) -> tuple[np.ndarray, np.ndarray]:
    """Preallocated kinematics workspace of a tree of ``nb`` bodies: ``X`` (nb, 6, 6) and ``W`` (nb, 27)."""
    return np.zeros((nb, 6, 6)), np.zeros((nb, NWORK))


# ---------------------------------------------------------------------------
# the one kinematics pass


@njit(cache=True)
def forward_kinematics(parent, geom, theta, v, X, W):
    """Fill the kinematics workspace in one pass down the tree.

    Parameters
    ----------
    parent, geom : packed tree (:class:`PackedTree`).
    theta : (n,) ndarray [rad]
        Joint angles.
    v : (6 + n,) ndarray
        Velocities ``[v_0, ω_0 (K_0), θ̇]``.
    X : (nb, 6, 6) ndarray, out
        Motion transforms parent → child, ``[linear; angular]`` order
        (``X[0]`` is the identity).
    W : (nb, 27) ndarray, out
        Per body ``[R_0b (9), R_ab (9), r_0b (3), v_b (3), ω_b (3)]``: rotations
        (row-major) body → fuselage and body → parent, the body origin in K_0,
        and the body's spatial velocity in its own frame.
    """
    nb = parent.shape[0]
    for i in range(6):
        for j in range(6):
            X[0, i, j] = 1.0 if i == j else 0.0
    for i in range(3):
        for j in range(3):
            W[0, 3 * i + j] = 1.0 if i == j else 0.0
            W[0, 9 + 3 * i + j] = W[0, 3 * i + j]
        W[0, 18 + i] = 0.0
        W[0, 21 + i] = v[i]
        W[0, 24 + i] = v[3 + i]
    for b in range(1, nb):
        a = parent[b]
        kx = geom[b, 12]
        ky = geom[b, 13]
        kz = geom[b, 14]
        th = theta[b - 1]
        c = math.cos(th)
        s = math.sin(th)
        t = 1.0 - c
        # Rodrigues: rotation about the joint axis, then R_ab = R0 A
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
            r0 = geom[b, 3 * i]
            r1 = geom[b, 3 * i + 1]
            r2 = geom[b, 3 * i + 2]
            W[b, 9 + 3 * i] = r0 * A00 + r1 * A10 + r2 * A20
            W[b, 10 + 3 * i] = r0 * A01 + r1 * A11 + r2 * A21
            W[b, 11 + 3 * i] = r0 * A02 + r1 * A12 + r2 * A22
        for i in range(3):
            for j in range(3):
                W[b, 3 * i + j] = (W[a, 3 * i] * W[b, 9 + j] + W[a, 1 + 3 * i] * W[b, 12 + j]
                                   + W[a, 2 + 3 * i] * W[b, 15 + j])
        ox = geom[b, 9]
        oy = geom[b, 10]
        oz = geom[b, 11]
        for i in range(3):
            W[b, 18 + i] = W[a, 18 + i] + W[a, 3 * i] * ox + W[a, 1 + 3 * i] * oy + W[a, 2 + 3 * i] * oz
        # X = [[E, -E S(o)], [0, E]] with E = R_abᵀ
        for i in range(3):
            e0 = W[b, 9 + i]
            e1 = W[b, 12 + i]
            e2 = W[b, 15 + i]
            X[b, i, 0] = e0
            X[b, i, 1] = e1
            X[b, i, 2] = e2
            X[b, 3 + i, 3] = e0
            X[b, 3 + i, 4] = e1
            X[b, 3 + i, 5] = e2
            X[b, 3 + i, 0] = 0.0
            X[b, 3 + i, 1] = 0.0
            X[b, 3 + i, 2] = 0.0
            X[b, i, 3] = -(e1 * oz - e2 * oy)
            X[b, i, 4] = -(e2 * ox - e0 * oz)
            X[b, i, 5] = -(e0 * oy - e1 * ox)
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


@njit(cache=True)
def quat_to_matrix(p, R):
    """Fill R (3, 3) with the rotation K_0 → K_I of the quaternion ``p[3:7]`` (normalised here)."""
    w = p[3]
    x = p[4]
    y = p[5]
    z = p[6]
    nrm = math.sqrt(w * w + x * x + y * y + z * z)
    w /= nrm
    x /= nrm
    y /= nrm
    z /= nrm
    R[0, 0] = 1 - 2 * (y * y + z * z)
    R[0, 1] = 2 * (x * y - w * z)
    R[0, 2] = 2 * (x * z + w * y)
    R[1, 0] = 2 * (x * y + w * z)
    R[1, 1] = 1 - 2 * (x * x + z * z)
    R[1, 2] = 2 * (y * z - w * x)
    R[2, 0] = 2 * (x * z - w * y)
    R[2, 1] = 2 * (y * z + w * x)
    R[2, 2] = 1 - 2 * (x * x + y * y)


# ---------------------------------------------------------------------------
# small fixed-size helpers (compiled, allocation-free)


@njit(cache=True)
def _mv(A, x, out):
    for i in range(6):
        s = 0.0
        for j in range(6):
            s += A[i, j] * x[j]
        out[i] = s


@njit(cache=True)
def _mtv_add(A, x, out):
    """out += A^T x."""
    for j in range(6):
        s = 0.0
        for i in range(6):
            s += A[i, j] * x[i]
        out[j] += s


@njit(cache=True)
def _congruence_add(X, B, out, T):
    """out += X^T B X (6x6); T is scratch."""
    for i in range(6):
        for j in range(6):
            s = 0.0
            for k in range(6):
                s += B[i, k] * X[k, j]
            T[i, j] = s
    for i in range(6):
        for j in range(6):
            s = 0.0
            for k in range(6):
                s += X[k, i] * T[k, j]
            out[i, j] += s


@njit(cache=True)
def _crm(V, u, out):
    """out = V x u (motion cross motion)."""
    vx, vy, vz, wx, wy, wz = V[0], V[1], V[2], V[3], V[4], V[5]
    ux, uy, uz, px, py, pz = u[0], u[1], u[2], u[3], u[4], u[5]
    out[0] = wy * uz - wz * uy + vy * pz - vz * py
    out[1] = wz * ux - wx * uz + vz * px - vx * pz
    out[2] = wx * uy - wy * ux + vx * py - vy * px
    out[3] = wy * pz - wz * py
    out[4] = wz * px - wx * pz
    out[5] = wx * py - wy * px


@njit(cache=True)
def _crf(V, f, out):
    """out = V x* f (motion cross force)."""
    vx, vy, vz, wx, wy, wz = V[0], V[1], V[2], V[3], V[4], V[5]
    fx, fy, fz, nx, ny, nz = f[0], f[1], f[2], f[3], f[4], f[5]
    out[0] = wy * fz - wz * fy
    out[1] = wz * fx - wx * fz
    out[2] = wx * fy - wy * fx
    out[3] = vy * fz - vz * fy + wy * nz - wz * ny
    out[4] = vz * fx - vx * fz + wz * nx - wx * nz
    out[5] = vx * fy - vy * fx + wx * ny - wy * nx


@njit(cache=True)
def _crm_matrix(V, out):
    vx, vy, vz, wx, wy, wz = V[0], V[1], V[2], V[3], V[4], V[5]
    for i in range(6):
        for j in range(6):
            out[i, j] = 0.0
    for o in (0, 3):
        out[o + 0, o + 1] = -wz
        out[o + 0, o + 2] = wy
        out[o + 1, o + 0] = wz
        out[o + 1, o + 2] = -wx
        out[o + 2, o + 0] = -wy
        out[o + 2, o + 1] = wx
    out[0, 4] = -vz
    out[0, 5] = vy
    out[1, 3] = vz
    out[1, 5] = -vx
    out[2, 3] = -vy
    out[2, 4] = vx


@njit(cache=True)
def _bar_matrix(h, out):
    """out @ V = V x* h, i.e. [[0, -S(f)], [-S(f), -S(n)]]."""
    fx, fy, fz, nx, ny, nz = h[0], h[1], h[2], h[3], h[4], h[5]
    for i in range(6):
        for j in range(6):
            out[i, j] = 0.0
    for (r, c) in ((0, 3), (3, 0)):
        out[r + 0, c + 1] = fz
        out[r + 0, c + 2] = -fy
        out[r + 1, c + 0] = -fz
        out[r + 1, c + 2] = fx
        out[r + 2, c + 0] = fy
        out[r + 2, c + 1] = -fx
    out[3, 4] = nz
    out[3, 5] = -ny
    out[4, 3] = -nz
    out[4, 5] = nx
    out[5, 3] = ny
    out[5, 4] = -nx


@njit(cache=True)
def _root_gravity(p, g, out):
    """out = [R(η)^T [0, 0, g]; 0] (gravity acceleration in K_0), η normalised."""
    w, x, y, z = p[3], p[4], p[5], p[6]
    nn = w * w + x * x + y * y + z * z
    out[0] = g * 2.0 * (x * z - w * y) / nn
    out[1] = g * 2.0 * (y * z + w * x) / nn
    out[2] = g * (1.0 - 2.0 * (x * x + y * y) / nn)
    out[3] = 0.0
    out[4] = 0.0
    out[5] = 0.0


@njit(cache=True)
def cholesky_solve(A, b, n):
    """Solve A x = b for SPD A (n x n) in place: A is overwritten by its factor, b by x."""
    for j in range(n):
        s = A[j, j]
        for k in range(j):
            s -= A[j, k] * A[j, k]
        d = math.sqrt(s)
        A[j, j] = d
        for i in range(j + 1, n):
            s = A[i, j]
            for k in range(j):
                s -= A[i, k] * A[j, k]
            A[i, j] = s / d
    for i in range(n):
        s = b[i]
        for k in range(i):
            s -= A[i, k] * b[k]
        b[i] = s / A[i, i]
    for i in range(n - 1, -1, -1):
        s = b[i]
        for k in range(i + 1, n):
            s -= A[k, i] * b[k]
        b[i] = s / A[i, i]


# ---------------------------------------------------------------------------
# kernels: each reads the transforms X (and the velocities in W) that forward_kinematics filled


@njit(cache=True)
def crba_ws(parent, geom, inertia, X, M, Ic, T):
    """Mass matrix into ``M`` (nv, nv) by the composite-rigid-body algorithm, from the filled ``X``.

    ``Ic`` (nb, 6, 6) and ``T`` (6, 6) are scratch.
    """
    nb = parent.shape[0]
    for b in range(nb):
        for i in range(6):
            for j in range(6):
                Ic[b, i, j] = inertia[b, i, j]
    for b in range(nb - 1, 0, -1):
        _congruence_add(X[b], Ic[b], Ic[parent[b]], T)
    nv = nb + 5
    for i in range(nv):
        for j in range(nv):
            M[i, j] = 0.0
    for i in range(6):
        for j in range(6):
            M[i, j] = Ic[0, i, j]
    F = np.empty(6)
    G = np.empty(6)
    for b in range(1, nb):
        col = 5 + b
        ax, ay, az = geom[b, 12], geom[b, 13], geom[b, 14]
        for i in range(6):
            F[i] = Ic[b, i, 3] * ax + Ic[b, i, 4] * ay + Ic[b, i, 5] * az
        M[col, col] = F[3] * ax + F[4] * ay + F[5] * az
        j = b
        while parent[j] > 0:
            for i in range(6):
                G[i] = 0.0
            _mtv_add(X[j], F, G)
            for i in range(6):
                F[i] = G[i]
            j = parent[j]
            val = F[3] * geom[j, 12] + F[4] * geom[j, 13] + F[5] * geom[j, 14]
            M[5 + j, col] = val
            M[col, 5 + j] = val
        for i in range(6):
            G[i] = 0.0
        _mtv_add(X[j], F, G)
        for i in range(6):
            M[i, col] = G[i]
            M[col, i] = G[i]


@njit(cache=True)
def rnea_ws(parent, geom, inertia, X, W, p, v, a, g, tau, A, F):
    """τ = M a + C v + E into ``tau`` (nv,) by recursive Newton–Euler, from the filled ``X`` and ``W``.

    ``W`` must hold the velocities of ``v``; ``A``, ``F`` (nb, 6) are scratch.
    """
    nb = parent.shape[0]
    ag = np.empty(6)
    _root_gravity(p, g, ag)
    for i in range(6):
        A[0, i] = a[i] - ag[i]
    tmp = np.empty(6)
    for b in range(1, nb):
        pb = parent[b]
        qd = v[5 + b]
        qdd = a[5 + b]
        ax, ay, az = geom[b, 12], geom[b, 13], geom[b, 14]
        _mv(X[b], A[pb], A[b])
        A[b, 3] += ax * qdd
        A[b, 4] += ay * qdd
        A[b, 5] += az * qdd
        # + V_b x (S qd), V_b = W[b, 21:27]
        sx = ax * qd
        sy = ay * qd
        sz = az * qd
        vx, vy, vz, wx, wy, wz = W[b, 21], W[b, 22], W[b, 23], W[b, 24], W[b, 25], W[b, 26]
        A[b, 0] += vy * sz - vz * sy
        A[b, 1] += vz * sx - vx * sz
        A[b, 2] += vx * sy - vy * sx
        A[b, 3] += wy * sz - wz * sy
        A[b, 4] += wz * sx - wx * sz
        A[b, 5] += wx * sy - wy * sx
    h = np.empty(6)
    Vb = np.empty(6)
    for b in range(nb):
        for i in range(6):
            Vb[i] = W[b, 21 + i]
        _mv(inertia[b], A[b], F[b])
        _mv(inertia[b], Vb, h)
        _crf(Vb, h, tmp)
        for i in range(6):
            F[b, i] += tmp[i]
    for b in range(nb - 1, 0, -1):
        tau[5 + b] = F[b, 3] * geom[b, 12] + F[b, 4] * geom[b, 13] + F[b, 5] * geom[b, 14]
        _mtv_add(X[b], F[b], F[parent[b]])
    for i in range(6):
        tau[i] = F[0, i]


@njit(cache=True)
def aba_ws(parent, geom, inertia, X, W, p, v, tau, g, qdd, c, IA, pA, U, d, u, T):
    """v̇ solving M v̇ + C v + E = τ into ``qdd`` (nv,) by the articulated-body algorithm.

    Reads the filled ``X`` and ``W`` (velocities of ``v``); the remaining arrays
    are scratch (:func:`aba_workspace`).
    """
    nb = parent.shape[0]
    tmp = np.empty(6)
    h = np.empty(6)
    Vb = np.empty(6)
    Sq = np.zeros(6)
    for i in range(6):
        c[0, i] = 0.0
    for b in range(1, nb):
        qd = v[5 + b]
        for i in range(6):
            Vb[i] = W[b, 21 + i]
        Sq[3] = geom[b, 12] * qd
        Sq[4] = geom[b, 13] * qd
        Sq[5] = geom[b, 14] * qd
        _crm(Vb, Sq, c[b])
    for b in range(nb):
        for i in range(6):
            Vb[i] = W[b, 21 + i]
            for j in range(6):
                IA[b, i, j] = inertia[b, i, j]
        _mv(inertia[b], Vb, h)
        _crf(Vb, h, pA[b])
    Ia = np.empty((6, 6))
    pa = np.empty(6)
    for b in range(nb - 1, 0, -1):
        ax, ay, az = geom[b, 12], geom[b, 13], geom[b, 14]
        for i in range(6):
            U[b, i] = IA[b, i, 3] * ax + IA[b, i, 4] * ay + IA[b, i, 5] * az
        d[b] = U[b, 3] * ax + U[b, 4] * ay + U[b, 5] * az
        u[b] = tau[5 + b] - (pA[b, 3] * ax + pA[b, 4] * ay + pA[b, 5] * az)
        inv = 1.0 / d[b]
        for i in range(6):
            for j in range(6):
                Ia[i, j] = IA[b, i, j] - U[b, i] * U[b, j] * inv
        _mv(Ia, c[b], pa)
        for i in range(6):
            pa[i] += pA[b, i] + U[b, i] * u[b] * inv
        pb = parent[b]
        _congruence_add(X[b], Ia, IA[pb], T)
        _mtv_add(X[b], pa, pA[pb])
    # root: IA0 a0' = tau0 - pA0, with a0' = a0 - a_g
    A0 = np.empty((6, 6))
    rhs = np.empty(6)
    for i in range(6):
        rhs[i] = tau[i] - pA[0, i]
        for j in range(6):
            A0[i, j] = IA[0, i, j]
    cholesky_solve(A0, rhs, 6)
    ag = np.empty(6)
    _root_gravity(p, g, ag)
    Acc = np.empty((nb, 6))
    for i in range(6):
        Acc[0, i] = rhs[i]
        qdd[i] = rhs[i] + ag[i]
    for b in range(1, nb):
        ax, ay, az = geom[b, 12], geom[b, 13], geom[b, 14]
        _mv(X[b], Acc[parent[b]], tmp)
        for i in range(6):
            tmp[i] += c[b, i]
        s = 0.0
        for i in range(6):
            s += U[b, i] * tmp[i]
        acc = (u[b] - s) / d[b]
        qdd[5 + b] = acc
        for i in range(6):
            Acc[b, i] = tmp[i]
        Acc[b, 3] += ax * acc
        Acc[b, 4] += ay * acc
        Acc[b, 5] += az * acc


@njit(cache=True)
def aba_workspace(nb):
    """Scratch arrays of :func:`aba_ws` for a tree of ``nb`` bodies."""
    return (np.empty((nb, 6)), np.empty((nb, 6, 6)), np.empty((nb, 6)), np.empty((nb, 6)), np.empty(nb),
            np.empty(nb), np.empty((6, 6)))


@njit(cache=True)
def crba(parent, geom, inertia, theta):
    """Mass matrix M(θ), (nv, nv), by the composite-rigid-body algorithm."""
    nb = parent.shape[0]
    X = np.empty((nb, 6, 6))
    W = np.empty((nb, NWORK))
    forward_kinematics(parent, geom, theta, np.zeros(nb + 5), X, W)
    M = np.empty((nb + 5, nb + 5))
    crba_ws(parent, geom, inertia, X, M, np.empty((nb, 6, 6)), np.empty((6, 6)))
    return M


@njit(cache=True)
def rnea(parent, geom, inertia, p, v, a, g):
    """τ = M(θ) a + C(p, v) v + E(p), (nv,), by recursive Newton–Euler."""
    nb = parent.shape[0]
    X = np.empty((nb, 6, 6))
    W = np.empty((nb, NWORK))
    forward_kinematics(parent, geom, p[7:], v, X, W)
    tau = np.empty(nb + 5)
    rnea_ws(parent, geom, inertia, X, W, p, v, a, g, tau, np.empty((nb, 6)), np.empty((nb, 6)))
    return tau


@njit(cache=True)
def aba(parent, geom, inertia, p, v, tau, g):
    """v̇ solving M v̇ + C v + E = τ, (nv,), by the articulated-body algorithm."""
    nb = parent.shape[0]
    X = np.empty((nb, 6, 6))
    W = np.empty((nb, NWORK))
    forward_kinematics(parent, geom, p[7:], v, X, W)
    qdd = np.empty(nb + 5)
    aba_ws(parent, geom, inertia, X, W, p, v, tau, g, qdd, *aba_workspace(nb))
    return qdd


@njit(cache=True)
def aba_batch(parent, geom, inertia, P, Vs, TAU, g):
    """Forward dynamics of many states: row k of the result solves state k, (N, nv)."""
    nb = parent.shape[0]
    N = P.shape[0]
    out = np.empty((N, nb + 5))
    X = np.empty((nb, 6, 6))
    W = np.empty((nb, NWORK))
    work = aba_workspace(nb)
    for k in range(N):
        forward_kinematics(parent, geom, P[k, 7:], Vs[k], X, W)
        aba_ws(parent, geom, inertia, X, W, P[k], Vs[k], TAU[k], g, out[k], *work)
    return out


@njit(cache=True)
def crba_rnea_solve(parent, geom, inertia, p, v, tau, g):
    """v̇ by CRBA + RNEA + Cholesky (the alternative to :func:`aba`) on one kinematics pass, (nv,)."""
    nb = parent.shape[0]
    nv = nb + 5
    X = np.empty((nb, 6, 6))
    W = np.empty((nb, NWORK))
    forward_kinematics(parent, geom, p[7:], v, X, W)
    M = np.empty((nv, nv))
    crba_ws(parent, geom, inertia, X, M, np.empty((nb, 6, 6)), np.empty((6, 6)))
    b = np.empty(nv)
    rnea_ws(parent, geom, inertia, X, W, p, v, np.zeros(nv), g, b, np.empty((nb, 6)), np.empty((nb, 6)))
    for i in range(nv):
        b[i] = tau[i] - b[i]
    cholesky_solve(M, b, nv)
    return b


@njit(cache=True)
def coriolis(parent, geom, inertia, theta, v):
    """Coriolis matrix C(θ, v) of the paper's eq (12) factorization, (nv, nv)."""
    nb = parent.shape[0]
    nv = nb + 5
    X = np.empty((nb, 6, 6))
    forward_kinematics(parent, geom, theta, v, X, np.empty((nb, NWORK)))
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
            ax, ay, az = geom[b, 12], geom[b, 13], geom[b, 14]
            qd = v[5 + b]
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
            J[b, 3, 5 + b] += ax
            J[b, 4, 5 + b] += ay
            J[b, 5, 5 + b] += az
            # Jd_b = X Jd_p - (S qd) x J_b
            for k in range(nv):
                for i in range(6):
                    col[i] = J[b, i, k]
                _crm(Sq, col, tmp)
                for i in range(6):
                    Jd[b, i, k] -= tmp[i]
        for i in range(6):
            s = 0.0
            for k in range(nv):
                s += J[b, i, k] * v[k]
            Vb[i] = s
        I = Ib[b]
        _mv(I, Vb, h)
        # B = 1/2 (V x* I + I V x + bar(h))
        _bar_matrix(h, B)
        _crm_matrix(Vb, Wm)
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
    _crm_matrix(Vb, Wm)
    _bar_matrix(h0, B)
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


# ---------------------------------------------------------------------------


class RecursiveEngine:
    """Numeric dynamics engine (spatial algebra, compiled with Numba).

    Parameters
    ----------
    vehicle : Vehicle or TreeArrays
        The tree to model.
    gravity : float, optional [m/s^2]
        Gravitational acceleration along +z_I (NED down); 0 switches it off.

    Attributes
    ----------
    tree : TreeArrays
    gravity : float
    packed : PackedTree
        The packed arrays every compiled kernel reads (also those the
        simulator fuses).
    """

    name = "numeric"

    def __init__(self, vehicle: Vehicle | TreeArrays, *, gravity: float = 9.80665):
        tree = vehicle if isinstance(vehicle, TreeArrays) else tree_arrays(vehicle)
        self.tree = tree
        self.gravity = float(gravity)
        self.packed = pack_tree(tree)
        self._zeros = np.zeros(tree.nv)
        self._zeros.setflags(write=False)

    def mass_matrix(self, p) -> np.ndarray:
        """(nv, nv) ndarray [kg, kg m, kg m^2]: mass matrix M(θ) (CRBA)."""
        return crba(*self.packed, p[7:])

    def coriolis_matrix(self, p, v) -> np.ndarray:
        """(nv, nv) ndarray: Coriolis matrix C(p, v) with Ṁ − 2C skew-symmetric."""
        return coriolis(*self.packed, p[7:], v)

    def coriolis_vector(self, p, v) -> np.ndarray:
        """(nv,) ndarray [N, N m]: C(p, v) v (RNEA without gravity)."""
        return rnea(*self.packed, p, v, self._zeros, 0.0)

    def generalized_gravity(self, p) -> np.ndarray:
        """(nv,) ndarray [N, N m]: gravity term E(p) of the left-hand side."""
        return rnea(*self.packed, p, self._zeros, self._zeros, self.gravity)

    def nonlinear_effects(self, p, v) -> np.ndarray:
        """(nv,) ndarray [N, N m]: C v + E."""
        return rnea(*self.packed, p, v, self._zeros, self.gravity)

    def inverse_dynamics(self, p, v, vdot) -> np.ndarray:
        """(nv,) ndarray [N, N m]: τ = M v̇ + C v + E (RNEA)."""
        return rnea(*self.packed, p, v,
                    vdot, self.gravity)

    def forward_dynamics(self, p, v, tau) -> np.ndarray:
        """(nv,) ndarray [m/s^2, rad/s^2]: v̇ solving M v̇ = τ − C v − E (ABA)."""
        return aba(*self.packed, p, v,
                   tau, self.gravity)

    def forward_dynamics_crba(self, p, v, tau) -> np.ndarray:
        """(nv,) ndarray: the same v̇ by CRBA + RNEA + Cholesky (for cross-checks and timing)."""
        return crba_rnea_solve(*self.packed, p, v,
                               tau, self.gravity)

    def forward_dynamics_batch(self, P, V, TAU) -> np.ndarray:
        """(N, nv) ndarray: forward dynamics of N states, rows of P (N, nq), V and TAU (N, nv)."""
        return aba_batch(*self.packed, P, V,
                         TAU, self.gravity)
