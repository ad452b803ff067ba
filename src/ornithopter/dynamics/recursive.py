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

Model/data split (as Pinocchio's): :func:`pack_tree` packs the tree once into a
:class:`PackedTree` (one layout, also read by the aerodynamic strips and the
simulator's fused right-hand side); :func:`forward_kinematics` fills a
preallocated workspace ``W`` (nb, 27) — every body's rotations, origin and
spatial velocity — in one pass down the tree, and the ``*_ws`` kernels (CRBA,
RNEA, ABA) read it. Transforms are applied as rotations and cross products with
the joint origins, not as 6 × 6 matrices.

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
           "motion_transforms", "quat_rotation", "quat_to_matrix", "cholesky_solve", "crba_ws", "rnea_ws", "aba_ws", "NWORK"]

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


def workspace(nb: int) -> np.ndarray:
    """Preallocated kinematics workspace ``W`` (nb, 27) of a tree of ``nb`` bodies (:func:`forward_kinematics`)."""
    return np.zeros((nb, NWORK))


# ---------------------------------------------------------------------------
# the one kinematics pass


@njit(cache=True)
def forward_kinematics(parent, geom, theta, v, W):
    """Fill the kinematics workspace in one pass down the tree.

    Parameters
    ----------
    parent, geom : packed tree (:class:`PackedTree`).
    theta : (n,) ndarray [rad]
        Joint angles.
    v : (6 + n,) ndarray
        Velocities ``[v_0, ω_0 (K_0), θ̇]``.
    W : (nb, 27) ndarray, out
        Per body ``[R_0b (9), R_ab (9), r_0b (3), v_b (3), ω_b (3)]``: rotations
        (row-major) body → fuselage and body → parent, the body origin in K_0,
        and the body's spatial velocity in its own frame.
    """
    nb = parent.shape[0]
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
def motion_transforms(parent, geom, W, X):
    """Fill X (nb, 6, 6) with the motion transforms parent → child, ``[linear; angular]`` order.

    ``X[b] = [[E, −E S(o)], [0, E]]`` with ``E = R_abᵀ`` from the filled ``W``
    and ``o`` the joint origin; ``X[0]`` is the identity.
    """
    nb = parent.shape[0]
    for i in range(6):
        for j in range(6):
            X[0, i, j] = 1.0 if i == j else 0.0
    for b in range(1, nb):
        ox = geom[b, 9]
        oy = geom[b, 10]
        oz = geom[b, 11]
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


@njit(cache=True, inline="always")
def quat_rotation(p):
    """Rotation K_0 → K_I of the quaternion ``p[3:7]`` (normalised here) as 9 scalars, row-major."""
    w = p[3]
    x = p[4]
    y = p[5]
    z = p[6]
    nrm = math.sqrt(w * w + x * x + y * y + z * z)
    w /= nrm
    x /= nrm
    y /= nrm
    z /= nrm
    return (1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
            2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
            2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y))


@njit(cache=True)
def quat_to_matrix(p, R):
    """Fill R (3, 3) with the rotation K_0 → K_I of the quaternion ``p[3:7]`` (:func:`quat_rotation`)."""
    r = quat_rotation(p)
    for i in range(3):
        for j in range(3):
            R[i, j] = r[3 * i + j]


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
    r = quat_rotation(p)
    out[0] = g * r[6]
    out[1] = g * r[7]
    out[2] = g * r[8]
    out[3] = 0.0
    out[4] = 0.0
    out[5] = 0.0


@njit(cache=True)
def _motion_to_child(R, o, a, out):
    """out = X a: [Rᵀ (a_lin + a_ang × o); Rᵀ a_ang]."""
    l0 = a[0] + a[4] * o[2] - a[5] * o[1]
    l1 = a[1] + a[5] * o[0] - a[3] * o[2]
    l2 = a[2] + a[3] * o[1] - a[4] * o[0]
    out[0] = R[0] * l0 + R[3] * l1 + R[6] * l2
    out[1] = R[1] * l0 + R[4] * l1 + R[7] * l2
    out[2] = R[2] * l0 + R[5] * l1 + R[8] * l2
    out[3] = R[0] * a[3] + R[3] * a[4] + R[6] * a[5]
    out[4] = R[1] * a[3] + R[4] * a[4] + R[7] * a[5]
    out[5] = R[2] * a[3] + R[5] * a[4] + R[8] * a[5]


@njit(cache=True)
def _force_to_parent_add(R, o, f, out):
    """out += Xᵀ f: [R f_lin; R f_ang + o × R f_lin]."""
    gx = R[0] * f[0] + R[1] * f[1] + R[2] * f[2]
    gy = R[3] * f[0] + R[4] * f[1] + R[5] * f[2]
    gz = R[6] * f[0] + R[7] * f[1] + R[8] * f[2]
    out[0] += gx
    out[1] += gy
    out[2] += gz
    out[3] += R[0] * f[3] + R[1] * f[4] + R[2] * f[5] + o[1] * gz - o[2] * gy
    out[4] += R[3] * f[3] + R[4] * f[4] + R[5] * f[5] + o[2] * gx - o[0] * gz
    out[5] += R[6] * f[3] + R[7] * f[4] + R[8] * f[5] + o[0] * gy - o[1] * gx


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
def crba_ws(parent, geom, inertia, W, M, Ic):
    """Mass matrix into ``M`` (nv, nv) by the composite-rigid-body algorithm, from the filled ``W``.

    Composite inertias are carried as ``[m, h (3), Ī (9)]`` (mass, first moment
    and rotational inertia about the body origin) and moved to the parent by
    rotation and the parallel-axis shift; ``Ic`` (nb, 13) is scratch.
    """
    nb = parent.shape[0]
    for b in range(nb):
        I6 = inertia[b]
        Ic[b, 0] = I6[0, 0]
        Ic[b, 1] = I6[5, 1]
        Ic[b, 2] = I6[3, 2]
        Ic[b, 3] = I6[4, 0]
        for i in range(3):
            for j in range(3):
                Ic[b, 4 + 3 * i + j] = I6[3 + i, 3 + j]
    nv = nb + 5
    for i in range(nv):
        for j in range(nv):
            M[i, j] = 0.0
    T = np.empty(9)
    for b in range(nb - 1, -1, -1):
        m = Ic[b, 0]
        hx = Ic[b, 1]
        hy = Ic[b, 2]
        hz = Ic[b, 3]
        if b > 0:
            col = 5 + b
            zx, zy, zz = geom[b, 12], geom[b, 13], geom[b, 14]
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
                R = W[j, 9:18]
                ox, oy, oz = geom[j, 9], geom[j, 10], geom[j, 11]
                gx = R[0] * fx + R[1] * fy + R[2] * fz
                gy = R[3] * fx + R[4] * fy + R[5] * fz
                gz = R[6] * fx + R[7] * fy + R[8] * fz
                mx = R[0] * nx + R[1] * ny + R[2] * nz + oy * gz - oz * gy
                my = R[3] * nx + R[4] * ny + R[5] * nz + oz * gx - ox * gz
                mz = R[6] * nx + R[7] * ny + R[8] * nz + ox * gy - oy * gx
                fx, fy, fz, nx, ny, nz = gx, gy, gz, mx, my, mz
                j = parent[j]
                if j > 0:
                    val = nx * geom[j, 12] + ny * geom[j, 13] + nz * geom[j, 14]
                    M[5 + j, col] = val
                    M[col, 5 + j] = val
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
            R = W[b, 9:18]
            ox, oy, oz = geom[b, 9], geom[b, 10], geom[b, 11]
            px = R[0] * hx + R[1] * hy + R[2] * hz
            py = R[3] * hx + R[4] * hy + R[5] * hz
            pz = R[6] * hx + R[7] * hy + R[8] * hz
            for i in range(3):
                for k in range(3):
                    T[3 * i + k] = (Ic[b, 4 + 3 * i] * R[3 * k] + Ic[b, 5 + 3 * i] * R[3 * k + 1]
                                    + Ic[b, 6 + 3 * i] * R[3 * k + 2])  # (Ī Rᵀ)[i, k]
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


@njit(cache=True)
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
            qd = v[5 + b]
            qdd = a[5 + b]
            zx, zy, zz = geom[b, 12], geom[b, 13], geom[b, 14]
            _motion_to_child(W[b, 9:18], geom[b, 9:12], A[pb], A[b])  # X a_p
            # + S qdd + V_b × (S qd)
            vx, vy, vz, wx, wy, wz = W[b, 21], W[b, 22], W[b, 23], W[b, 24], W[b, 25], W[b, 26]
            sx = zx * qd
            sy = zy * qd
            sz = zz * qd
            A[b, 0] += vy * sz - vz * sy
            A[b, 1] += vz * sx - vx * sz
            A[b, 2] += vx * sy - vy * sx
            A[b, 3] += zx * qdd + wy * sz - wz * sy
            A[b, 4] += zy * qdd + wz * sx - wx * sz
            A[b, 5] += zz * qdd + wx * sy - wy * sx
        I6 = inertia[b]
        m = I6[0, 0]
        hx = I6[5, 1]
        hy = I6[3, 2]
        hz = I6[4, 0]
        vx, vy, vz, wx, wy, wz = W[b, 21], W[b, 22], W[b, 23], W[b, 24], W[b, 25], W[b, 26]
        ax, ay, az, bx, by, bz = A[b, 0], A[b, 1], A[b, 2], A[b, 3], A[b, 4], A[b, 5]
        # I a = [m a_lin + a_ang × h; h × a_lin + Ī a_ang]; momentum I V likewise
        f0 = m * ax + by * hz - bz * hy
        f1 = m * ay + bz * hx - bx * hz
        f2 = m * az + bx * hy - by * hx
        n0 = hy * az - hz * ay + I6[3, 3] * bx + I6[3, 4] * by + I6[3, 5] * bz
        n1 = hz * ax - hx * az + I6[4, 3] * bx + I6[4, 4] * by + I6[4, 5] * bz
        n2 = hx * ay - hy * ax + I6[5, 3] * bx + I6[5, 4] * by + I6[5, 5] * bz
        k0 = m * vx + wy * hz - wz * hy
        k1 = m * vy + wz * hx - wx * hz
        k2 = m * vz + wx * hy - wy * hx
        j0 = hy * vz - hz * vy + I6[3, 3] * wx + I6[3, 4] * wy + I6[3, 5] * wz
        j1 = hz * vx - hx * vz + I6[4, 3] * wx + I6[4, 4] * wy + I6[4, 5] * wz
        j2 = hx * vy - hy * vx + I6[5, 3] * wx + I6[5, 4] * wy + I6[5, 5] * wz
        # + V ×* (I V) = [ω × k; v × k + ω × j]
        F[b, 0] = f0 + wy * k2 - wz * k1
        F[b, 1] = f1 + wz * k0 - wx * k2
        F[b, 2] = f2 + wx * k1 - wy * k0
        F[b, 3] = n0 + vy * k2 - vz * k1 + wy * j2 - wz * j1
        F[b, 4] = n1 + vz * k0 - vx * k2 + wz * j0 - wx * j2
        F[b, 5] = n2 + vx * k1 - vy * k0 + wx * j1 - wy * j0
    for b in range(nb - 1, 0, -1):
        tau[5 + b] = F[b, 3] * geom[b, 12] + F[b, 4] * geom[b, 13] + F[b, 5] * geom[b, 14]
        _force_to_parent_add(W[b, 9:18], geom[b, 9:12], F[b], F[parent[b]])
    for i in range(6):
        tau[i] = F[0, i]


@njit(cache=True)
def _rotate_block(R, Ia, r0, c0, out, T):
    """out (3, 3) = R Ia[r0:r0+3, c0:c0+3] Rᵀ (R row-major in a flat 9-vector); T (3, 3) is scratch."""
    for i in range(3):
        for k in range(3):
            T[i, k] = Ia[r0 + i, c0] * R[3 * k] + Ia[r0 + i, c0 + 1] * R[3 * k + 1] + Ia[r0 + i, c0 + 2] * R[3 * k + 2]
    for i in range(3):
        for k in range(3):
            out[i, k] = R[3 * i] * T[0, k] + R[3 * i + 1] * T[1, k] + R[3 * i + 2] * T[2, k]


@njit(cache=True)
def _inertia_to_parent(R, o, Ia, out, S33):
    """out (6, 6) += Xᵀ Ia X for the motion transform X of rotation R (child → parent) and origin o.

    With Ia = [[A, B], [Bᵀ, C]] rotated to A', B', C' and S = S(o):
    [[A', B' − A' S], [sym, C' + S B' − B'ᵀ S − S A' S]]. ``S33`` (6, 3, 3) is scratch.
    """
    A = S33[0]
    B = S33[1]
    C = S33[2]
    AS = S33[3]
    BB = S33[4]
    T = S33[5]
    _rotate_block(R, Ia, 0, 0, A, T)
    _rotate_block(R, Ia, 0, 3, B, T)
    _rotate_block(R, Ia, 3, 3, C, T)
    ox, oy, oz = o[0], o[1], o[2]
    # AS = A' S(o): (A S)[i, :] = A[i, :] x-products; S(o) u = o × u
    for i in range(3):
        a0, a1, a2 = A[i, 0], A[i, 1], A[i, 2]
        # row of A times S(o) = [[0, -oz, oy], [oz, 0, -ox], [-oy, ox, 0]]
        AS[i, 0] = a1 * oz - a2 * oy
        AS[i, 1] = a2 * ox - a0 * oz
        AS[i, 2] = a0 * oy - a1 * ox
    for i in range(3):
        for j in range(3):
            BB[i, j] = B[i, j] - AS[i, j]  # B' − A' S
    # C'' = C' + S B' − B'ᵀ S − S A' S = C' + S (B' − A' S) − B'ᵀ S
    for j in range(3):
        b0, b1, b2 = BB[0, j], BB[1, j], BB[2, j]
        # (S BB)[:, j] = o × BB[:, j]
        C[0, j] += oy * b2 - oz * b1
        C[1, j] += oz * b0 - ox * b2
        C[2, j] += ox * b1 - oy * b0
    for i in range(3):
        b0, b1, b2 = B[0, i], B[1, i], B[2, i]  # row i of B'ᵀ
        C[i, 0] -= b1 * oz - b2 * oy
        C[i, 1] -= b2 * ox - b0 * oz
        C[i, 2] -= b0 * oy - b1 * ox
    for i in range(3):
        for j in range(3):
            out[i, j] += A[i, j]
            out[i, 3 + j] += BB[i, j]
            out[3 + j, i] += BB[i, j]
            out[3 + i, 3 + j] += C[i, j]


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
            Vb[i] = W[b, 21 + i]
            for j in range(6):
                IA[b, i, j] = inertia[b, i, j]
        if b > 0:
            qd = v[5 + b]
            Sq[3] = geom[b, 12] * qd
            Sq[4] = geom[b, 13] * qd
            Sq[5] = geom[b, 14] * qd
            _crm(Vb, Sq, c[b])
        _mv(inertia[b], Vb, h)
        _crf(Vb, h, pA[b])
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
        R = W[b, 9:18]
        o = geom[b, 9:12]
        _inertia_to_parent(R, o, Ia, IA[pb], S33)
        _force_to_parent_add(R, o, pa, pA[pb])
    # root: IA0 a0' = tau0 - pA0, with a0' = a0 - a_g
    for i in range(6):
        pa[i] = tau[i] - pA[0, i]
        for j in range(6):
            Ia[i, j] = IA[0, i, j]
    cholesky_solve(Ia, pa, 6)
    _root_gravity(p, g, ag)
    for i in range(6):
        Acc[0, i] = pa[i]
        qdd[i] = pa[i] + ag[i]
    for b in range(1, nb):
        ax, ay, az = geom[b, 12], geom[b, 13], geom[b, 14]
        _motion_to_child(W[b, 9:18], geom[b, 9:12], Acc[parent[b]], tmp)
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
    return np.empty((4, nb, 6)), np.empty((2, nb)), np.empty((nb + 1, 6, 6)), np.empty((6, 3, 3)), np.empty((6, 6))


@njit(cache=True)
def crba(parent, geom, inertia, theta):
    """Mass matrix M(θ), (nv, nv), by the composite-rigid-body algorithm."""
    nb = parent.shape[0]
    W = np.empty((nb, NWORK))
    forward_kinematics(parent, geom, theta, np.zeros(nb + 5), W)
    M = np.empty((nb + 5, nb + 5))
    crba_ws(parent, geom, inertia, W, M, np.empty((nb, 13)))
    return M


@njit(cache=True)
def rnea(parent, geom, inertia, p, v, a, g):
    """τ = M(θ) a + C(p, v) v + E(p), (nv,), by recursive Newton–Euler."""
    nb = parent.shape[0]
    W = np.empty((nb, NWORK))
    forward_kinematics(parent, geom, p[7:], v, W)
    tau = np.empty(nb + 5)
    rnea_ws(parent, geom, inertia, W, p, v, a, g, tau, np.empty((nb, 6)), np.empty((nb, 6)))
    return tau


@njit(cache=True)
def aba(parent, geom, inertia, p, v, tau, g):
    """v̇ solving M v̇ + C v + E = τ, (nv,), by the articulated-body algorithm."""
    nb = parent.shape[0]
    W = np.empty((nb, NWORK))
    forward_kinematics(parent, geom, p[7:], v, W)
    qdd = np.empty(nb + 5)
    aba_ws(parent, geom, inertia, W, p, v, tau, g, qdd, *aba_workspace(nb))
    return qdd


@njit(cache=True)
def aba_batch(parent, geom, inertia, P, Vs, TAU, g):
    """Forward dynamics of many states: row k of the result solves state k, (N, nv)."""
    nb = parent.shape[0]
    N = P.shape[0]
    out = np.empty((N, nb + 5))
    W = np.empty((nb, NWORK))
    work = aba_workspace(nb)
    for k in range(N):
        forward_kinematics(parent, geom, P[k, 7:], Vs[k], W)
        aba_ws(parent, geom, inertia, W, P[k], Vs[k], TAU[k], g, out[k], *work)
    return out


@njit(cache=True)
def crba_rnea_solve(parent, geom, inertia, p, v, tau, g):
    """v̇ by CRBA + RNEA + Cholesky (the alternative to :func:`aba`) on one kinematics pass, (nv,)."""
    nb = parent.shape[0]
    nv = nb + 5
    W = np.empty((nb, NWORK))
    forward_kinematics(parent, geom, p[7:], v, W)
    M = np.empty((nv, nv))
    crba_ws(parent, geom, inertia, W, M, np.empty((nb, 13)))
    b = np.empty(nv)
    rnea_ws(parent, geom, inertia, W, p, v, np.zeros(nv), g, b, np.empty((nb, 6)), np.empty((nb, 6)))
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
        self._tree3 = tuple(self.packed)
        self._zeros = np.zeros(tree.nv)
        self._zeros.setflags(write=False)

    def mass_matrix(self, p) -> np.ndarray:
        """(nv, nv) ndarray [kg, kg m, kg m^2]: mass matrix M(θ) (CRBA)."""
        return crba(*self._tree3, p[7:])

    def coriolis_matrix(self, p, v) -> np.ndarray:
        """(nv, nv) ndarray: Coriolis matrix C(p, v) with Ṁ − 2C skew-symmetric."""
        return coriolis(*self._tree3, p[7:], v)

    def coriolis_vector(self, p, v) -> np.ndarray:
        """(nv,) ndarray [N, N m]: C(p, v) v (RNEA without gravity)."""
        return rnea(*self._tree3, p, v, self._zeros, 0.0)

    def generalized_gravity(self, p) -> np.ndarray:
        """(nv,) ndarray [N, N m]: gravity term E(p) of the left-hand side."""
        return rnea(*self._tree3, p, self._zeros, self._zeros, self.gravity)

    def nonlinear_effects(self, p, v) -> np.ndarray:
        """(nv,) ndarray [N, N m]: C v + E."""
        return rnea(*self._tree3, p, v, self._zeros, self.gravity)

    def inverse_dynamics(self, p, v, vdot) -> np.ndarray:
        """(nv,) ndarray [N, N m]: τ = M v̇ + C v + E (RNEA)."""
        return rnea(*self._tree3, p, v,
                    vdot, self.gravity)

    def forward_dynamics(self, p, v, tau) -> np.ndarray:
        """(nv,) ndarray [m/s^2, rad/s^2]: v̇ solving M v̇ = τ − C v − E (ABA)."""
        parent, geom, inertia = self._tree3
        return aba(parent, geom, inertia, p, v, tau, self.gravity)

    def forward_dynamics_crba(self, p, v, tau) -> np.ndarray:
        """(nv,) ndarray: the same v̇ by CRBA + RNEA + Cholesky (for cross-checks and timing)."""
        return crba_rnea_solve(*self._tree3, p, v,
                               tau, self.gravity)

    def forward_dynamics_batch(self, P, V, TAU) -> np.ndarray:
        """(N, nv) ndarray: forward dynamics of N states, rows of P (N, nq), V and TAU (N, nv)."""
        return aba_batch(*self._tree3, P, V,
                         TAU, self.gravity)
