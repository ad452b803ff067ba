"""Spatial algebra helpers of the recursive algorithms, compiled with Numba and allocation-free.

Spatial motion vectors are ``[linear; angular]`` (Pinocchio's order), force
vectors ``[force; moment]``. A rotation passed as ``R`` is a flat 9-vector,
row-major, child → parent (``R_ab`` of the kinematics workspace); ``o`` is the
joint origin in the parent frame. Transforms are applied as rotations and
cross products with ``o``, never as 6 × 6 matrices:

* motion parent → child: ``X a = [Rᵀ (a_lin + a_ang × o); Rᵀ a_ang]``
  (:func:`motion_to_child`);
* force child → parent: ``Xᵀ f = [R f_lin; R f_ang + o × R f_lin]``
  (:func:`force_to_parent_add`);
* inertia child → parent: ``Xᵀ I X`` (:func:`inertia_to_parent`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..layout import P_ETA

__all__ = ["spatial_inertia", "quat_rotation", "quat_to_matrix", "mv6", "cross_motion", "cross_force",
           "cross_motion_matrix", "cross_force_bar_matrix", "root_gravity", "motion_to_child",
           "force_to_parent_add", "rotate_block", "inertia_to_parent", "cholesky_solve", "ldlt_solve6",
           "ldlt_factor6", "ldlt_substitute6"]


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


@njit(cache=True, inline="always")
def quat_rotation(p):
    """Rotation K_0 → K_I of the quaternion ``p[ETA]`` (normalised here) as 9 scalars, row-major."""
    w = p[P_ETA]
    x = p[P_ETA + 1]
    y = p[P_ETA + 2]
    z = p[P_ETA + 3]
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
    """Fill R (3, 3) with the rotation K_0 → K_I of the quaternion ``p[ETA]`` (:func:`quat_rotation`)."""
    r = quat_rotation(p)
    for i in range(3):
        for j in range(3):
            R[i, j] = r[3 * i + j]



@njit(cache=True)
def mv6(A, x, out):
    """out (6,) = A (6, 6) @ x (6,)."""
    for i in range(6):
        s = 0.0
        for j in range(6):
            s += A[i, j] * x[j]
        out[i] = s


@njit(cache=True)
def cross_motion(V, u, out):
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
def cross_force(V, f, out):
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
def cross_motion_matrix(V, out):
    """out (6, 6) = V× (out @ u = V × u, :func:`cross_motion`)."""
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
def cross_force_bar_matrix(h, out):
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
def root_gravity(p, g, out):
    """out (6,) = [R(η)^T [0, 0, g]; 0] (gravity acceleration in K_0), η normalised."""
    r = quat_rotation(p)
    out[0] = g * r[6]
    out[1] = g * r[7]
    out[2] = g * r[8]
    out[3] = 0.0
    out[4] = 0.0
    out[5] = 0.0


@njit(cache=True)
def motion_to_child(R, o, a, out):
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
def force_to_parent_add(R, o, f, out):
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


@njit(cache=True, _nrt=False)
def ldlt_factor6(M):
    """M[:6, :6] = L D Lᵀ for SPD M[:6, :6], on scalars; M is read (its lower triangle only), not written.

    Returns
    -------
    tuple of 21 float
        The factor's lower triangle column by column, the reciprocal pivot in place of each unit diagonal:
        ``(1/d0, l10, l20, l30, l40, l50, 1/d1, l21, l31, l41, l51, 1/d2, l32, l42, l52, 1/d3, l43, l53,
        1/d4, l54, 1/d5)``, what :func:`ldlt_substitute6` takes.
    """
    u00 = M[0, 0]
    u10 = M[1, 0]
    u20 = M[2, 0]
    u30 = M[3, 0]
    u40 = M[4, 0]
    u50 = M[5, 0]
    r0 = 1.0 / u00
    l10 = u10 * r0
    l20 = u20 * r0
    l30 = u30 * r0
    l40 = u40 * r0
    l50 = u50 * r0
    u11 = M[1, 1] - l10 * u10
    u21 = M[2, 1] - l20 * u10
    u31 = M[3, 1] - l30 * u10
    u41 = M[4, 1] - l40 * u10
    u51 = M[5, 1] - l50 * u10
    r1 = 1.0 / u11
    l21 = u21 * r1
    l31 = u31 * r1
    l41 = u41 * r1
    l51 = u51 * r1
    u22 = M[2, 2] - l20 * u20 - l21 * u21
    u32 = M[3, 2] - l30 * u20 - l31 * u21
    u42 = M[4, 2] - l40 * u20 - l41 * u21
    u52 = M[5, 2] - l50 * u20 - l51 * u21
    r2 = 1.0 / u22
    l32 = u32 * r2
    l42 = u42 * r2
    l52 = u52 * r2
    u33 = M[3, 3] - l30 * u30 - l31 * u31 - l32 * u32
    u43 = M[4, 3] - l40 * u30 - l41 * u31 - l42 * u32
    u53 = M[5, 3] - l50 * u30 - l51 * u31 - l52 * u32
    r3 = 1.0 / u33
    l43 = u43 * r3
    l53 = u53 * r3
    u44 = M[4, 4] - l40 * u40 - l41 * u41 - l42 * u42 - l43 * u43
    u54 = M[5, 4] - l50 * u40 - l51 * u41 - l52 * u42 - l53 * u43
    r4 = 1.0 / u44
    l54 = u54 * r4
    u55 = M[5, 5] - l50 * u50 - l51 * u51 - l52 * u52 - l53 * u53 - l54 * u54
    r5 = 1.0 / u55
    return (r0, l10, l20, l30, l40, l50, r1, l21, l31, l41, l51, r2, l32, l42, l52, r3, l43, l53, r4, l54, r5)


@njit(cache=True, _nrt=False)
def ldlt_substitute6(f, b0, b1, b2, b3, b4, b5):
    """x (6-tuple) solving L D Lᵀ x = b on the factor ``f`` of :func:`ldlt_factor6` (unit-diagonal substitutions)."""
    (r0, l10, l20, l30, l40, l50, r1, l21, l31, l41, l51, r2, l32, l42, l52, r3, l43, l53, r4, l54, r5) = f
    y0 = b0
    y1 = b1 - l10 * y0
    y2 = b2 - l20 * y0 - l21 * y1
    y3 = b3 - l30 * y0 - l31 * y1 - l32 * y2
    y4 = b4 - l40 * y0 - l41 * y1 - l42 * y2 - l43 * y3
    y5 = b5 - l50 * y0 - l51 * y1 - l52 * y2 - l53 * y3 - l54 * y4
    x5 = y5 * r5
    x4 = y4 * r4 - l54 * x5
    x3 = y3 * r3 - l43 * x4 - l53 * x5
    x2 = y2 * r2 - l32 * x3 - l42 * x4 - l52 * x5
    x1 = y1 * r1 - l21 * x2 - l31 * x3 - l41 * x4 - l51 * x5
    x0 = y0 * r0 - l10 * x1 - l20 * x2 - l30 * x3 - l40 * x4 - l50 * x5
    return x0, x1, x2, x3, x4, x5


@njit(cache=True, _nrt=False)
def ldlt_solve6(M, b0, b1, b2, b3, b4, b5):
    """x (6-tuple) solving M[:6, :6] x = b for SPD M[:6, :6] by M = L D Lᵀ, on scalars; M is read, not written.

    Unrolled: the factor lives in registers, nothing is allocated. No square root, one division per pivot
    (its reciprocal multiplies), unit-diagonal substitutions: a shorter chain of dependent operations than
    :func:`cholesky_solve`, whose result it gives to rounding. Only the lower triangle of M[:6, :6] is read.
    :func:`ldlt_factor6` then :func:`ldlt_substitute6`.
    """
    return ldlt_substitute6(ldlt_factor6(M), b0, b1, b2, b3, b4, b5)


@njit(cache=True)
def rotate_block(R, Ia, r0, c0, out, T):
    """out (3, 3) = R Ia[r0:r0+3, c0:c0+3] Rᵀ (R row-major in a flat 9-vector); T (3, 3) is scratch."""
    for i in range(3):
        for k in range(3):
            T[i, k] = Ia[r0 + i, c0] * R[3 * k] + Ia[r0 + i, c0 + 1] * R[3 * k + 1] + Ia[r0 + i, c0 + 2] * R[3 * k + 2]
    for i in range(3):
        for k in range(3):
            out[i, k] = R[3 * i] * T[0, k] + R[3 * i + 1] * T[1, k] + R[3 * i + 2] * T[2, k]


@njit(cache=True)
def inertia_to_parent(R, o, Ia, out, S33):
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
    rotate_block(R, Ia, 0, 0, A, T)
    rotate_block(R, Ia, 0, 3, B, T)
    rotate_block(R, Ia, 3, 3, C, T)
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

