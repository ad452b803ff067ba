"""Kinematics of a floating-base tree (paper eqs 1–3), for any vehicle.

State layout (docs/conventions.md), for a vehicle with n joints:

* positions ``p = [r (3, K_I), η (4, scalar first), θ (n)]`` — ``nq = 7 + n``;
* velocities ``v = [v (3, K_0), ω (3, K_0), θ̇ (n)]`` — ``nv = 6 + n``.

``v`` is the inertial velocity of the root-frame origin expressed in the root
frame and ω the root's angular velocity in the root frame. Body ``b`` (index
0 is the root) has frame K_b; the functions here return, for every body, its
rotation, origin position, and the velocity of its origin and angular velocity
in its own frame, plus the Jacobians that map ``v`` to those velocities.

Recursion for a child b of parent a on a joint at ``o`` (in K_a), fixed
rotation ``R0`` and unit axis ``z`` (in K_b), angle θ_b::

    R_ab = R0 Rot(z, θ_b)
    ω_b  = R_abᵀ ω_a + z θ̇_b
    v_b  = R_abᵀ (v_a + ω_a × o)

which is the paper's eqs 1–3 written with joint-located frames.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from .layout import ETA, POSITION, THETA
from .rotations import axis_angle_matrix, quat_to_matrix, skew
from .vehicle.description import Vehicle

__all__ = ["TreeArrays", "tree_arrays", "relative_poses", "body_poses", "body_velocities", "point_jacobian"]


@dataclass(frozen=True, eq=False)
class TreeArrays:
    """Flat, read-only arrays of a vehicle's tree (built once per vehicle).

    Attributes
    ----------
    nb : int
        Number of bodies (root included).
    n : int
        Number of joints (``nb - 1``); joint ``k`` moves body ``k + 1``.
    parent : (nb,) int ndarray
        Parent index, -1 for the root; ``parent[b] < b``.
    R0 : (nb, 3, 3) ndarray
        Fixed rotation parent→child at zero angle (identity for the root).
    origin : (nb, 3) ndarray [m]
        Joint location in the parent frame (zero for the root).
    axis : (nb, 3) ndarray
        Unit joint axis in the child frame (zero for the root).
    mass : (nb,) ndarray [kg]
    com : (nb, 3) ndarray [m]
        Centre of mass in the body frame.
    inertia : (nb, 3, 3) ndarray [kg m^2]
        Inertia about the centre of mass, body frame.
    """

    nb: int
    n: int
    parent: np.ndarray
    R0: np.ndarray
    origin: np.ndarray
    axis: np.ndarray
    mass: np.ndarray
    com: np.ndarray
    inertia: np.ndarray

    @property
    def nq(self) -> int:
        """int: length of the position vector p (7 + n)."""
        return 7 + self.n

    @property
    def nv(self) -> int:
        """int: length of the velocity vector v (6 + n)."""
        return 6 + self.n


@lru_cache(maxsize=64)
def tree_arrays(vehicle: Vehicle) -> TreeArrays:
    """Build (and cache) the :class:`TreeArrays` of a vehicle."""
    nb = len(vehicle.bodies)
    parent = np.array(vehicle.parent_indices, dtype=np.int64)
    R0 = np.tile(np.eye(3), (nb, 1, 1))
    origin = np.zeros((nb, 3))
    axis = np.zeros((nb, 3))
    for b, body in enumerate(vehicle.bodies):
        if body.joint is not None:
            R0[b] = body.joint.rotation
            origin[b] = body.joint.origin
            axis[b] = body.joint.unit_axis
    mass = np.array([b.mass for b in vehicle.bodies])
    com = np.array([b.com for b in vehicle.bodies], dtype=float)
    inertia = np.array([b.inertia for b in vehicle.bodies], dtype=float)
    for arr in (parent, R0, origin, axis, mass, com, inertia):
        arr.setflags(write=False)
    return TreeArrays(nb, nb - 1, parent, R0, origin, axis, mass, com, inertia)


def _tree(model) -> TreeArrays:
    if isinstance(model, TreeArrays):
        return model
    if isinstance(model, Vehicle):
        return tree_arrays(model)
    tree = getattr(model, "tree", None)
    if isinstance(tree, TreeArrays):
        return tree
    raise TypeError(f"expected a Vehicle, TreeArrays or Model, got {type(model).__name__}")


def split_state(p, n: int | None = None):
    """Split ``p`` into ``(r, η, θ)`` views.

    Parameters
    ----------
    p : (7 + n,) array_like
    """
    p = np.asarray(p, dtype=float)
    return p[POSITION], p[ETA], p[THETA]


def relative_poses(model, theta) -> tuple[np.ndarray, np.ndarray]:
    """Pose of every body relative to the root frame K_0.

    Parameters
    ----------
    model : Vehicle, TreeArrays or Model
    theta : (n,) or (..., n) array_like [rad]
        Joint angles; leading axes (e.g. the frames of a flight) are kept.

    Returns
    -------
    R_0b : (..., nb, 3, 3) ndarray
        Body-to-root rotations.
    r_0b : (..., nb, 3) ndarray [m]
        Body frame origins in K_0.
    """
    t = _tree(model)
    theta = np.asarray(theta, dtype=float)
    if theta.shape[-1:] != (t.n,):
        raise ValueError(f"theta must have shape ({t.n},) or (..., {t.n}), got {theta.shape}")
    lead = theta.shape[:-1]
    R = np.empty(lead + (t.nb, 3, 3))
    r = np.empty(lead + (t.nb, 3))
    R[..., 0, :, :] = np.eye(3)
    r[..., 0, :] = 0.0
    R_joint = axis_angle_matrix(t.axis[1:], theta)
    for b in range(1, t.nb):
        a = t.parent[b]
        R[..., b, :, :] = R[..., a, :, :] @ t.R0[b] @ R_joint[..., b - 1, :, :]
        r[..., b, :] = r[..., a, :] + R[..., a, :, :] @ t.origin[b]
    return R, r


def body_poses(model, p) -> tuple[np.ndarray, np.ndarray]:
    """Inertial pose of every body frame.

    Parameters
    ----------
    model : Vehicle, TreeArrays or Model
    p : (7 + n,) or (..., 7 + n) array_like
        Position state [r, η, θ]; leading axes (e.g. the frames of a flight) are kept.

    Returns
    -------
    R_ib : (..., nb, 3, 3) ndarray
        Body-to-inertial rotations.
    r_ib : (..., nb, 3) ndarray [m]
        Body frame origins in K_I.
    """
    p = np.asarray(p, dtype=float)
    r, eta, theta = p[..., POSITION], p[..., ETA], p[..., THETA]
    R_rel, r_rel = relative_poses(model, theta)
    R_i0 = quat_to_matrix(eta)
    return R_i0[..., None, :, :] @ R_rel, r[..., None, :] + r_rel @ np.swapaxes(R_i0, -1, -2)


def com_positions(model, p) -> np.ndarray:
    """(nb, 3) ndarray [m]: every body's centre of mass in K_I."""
    t = _tree(model)
    R, r = body_poses(t, p)
    return r + np.einsum("bij,bj->bi", R, t.com)


def body_jacobians(model, theta) -> np.ndarray:
    """Body-frame Jacobians of every body: ``[v_b; ω_b] = J[b] @ v``.

    ``v_b`` is the inertial velocity of body b's frame origin and ``ω_b`` its
    angular velocity, both expressed in K_b. They depend on the joint angles
    only (body-frame velocities are invariant to r and η).

    Parameters
    ----------
    model : Vehicle, TreeArrays or Model
    theta : (n,) array_like [rad]

    Returns
    -------
    J : (nb, 6, 6 + n) ndarray [-, m]
    """
    t = _tree(model)
    theta = np.asarray(theta, dtype=float)
    J = np.zeros((t.nb, 6, t.nv))
    J[0, :3, :3] = np.eye(3)
    J[0, 3:, 3:6] = np.eye(3)
    for b in range(1, t.nb):
        a = t.parent[b]
        R_ab = t.R0[b] @ axis_angle_matrix(t.axis[b], theta[b - 1])
        Jv_a, Jw_a = J[a, :3], J[a, 3:]
        J[b, :3] = R_ab.T @ (Jv_a - skew(t.origin[b]) @ Jw_a)
        J[b, 3:] = R_ab.T @ Jw_a
        J[b, 3:, 6 + b - 1] += t.axis[b]
    return J


def body_velocities(model, p, v) -> tuple[np.ndarray, np.ndarray]:
    """Velocity of every body frame origin and angular velocity, in the body frame.

    Parameters
    ----------
    model : Vehicle, TreeArrays or Model
    p : (7 + n,) array_like
    v : (6 + n,) array_like

    Returns
    -------
    v_b : (nb, 3) ndarray [m/s]
    w_b : (nb, 3) ndarray [rad/s]
    """
    J = body_jacobians(model, np.asarray(p, dtype=float)[THETA])
    V = J @ np.asarray(v, dtype=float)
    return V[:, :3], V[:, 3:]


def point_jacobian(model, theta, body: int, point) -> np.ndarray:
    """Jacobian of the velocity of a point fixed on a body, in that body's frame.

    Parameters
    ----------
    model : Vehicle, TreeArrays or Model
    theta : (n,) array_like [rad]
    body : int
        Body index (0 = root).
    point : (3,) or (m, 3) array_like [m]
        Point(s) in the body frame.

    Returns
    -------
    J : (3, 6 + n) or (m, 3, 6 + n) ndarray
        ``velocity_b = J @ v``.
    """
    Jb = body_jacobians(model, theta)[body]
    pt = np.asarray(point, dtype=float)
    if pt.ndim == 1:
        return Jb[:3] - skew(pt) @ Jb[3:]
    # v_point = v_b + ω_b × ρ = v_b - ρ × ω_b
    cross = np.cross(pt[:, None, :], np.moveaxis(Jb[3:], 0, -1)[None, :, :])  # (m, nv, 3) = ρ × column
    return Jb[None, :3, :] - np.moveaxis(cross, -1, 1)


def point_velocity(model, p, v, body: int, point) -> np.ndarray:
    """(3,) ndarray [m/s]: inertial velocity of a body-fixed point, in the body frame."""
    return point_jacobian(model, np.asarray(p, dtype=float)[THETA], body, point) @ np.asarray(v, dtype=float)
