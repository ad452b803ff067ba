"""State and model mappings to Pinocchio and MuJoCo.

==================  =====================================  ===========================================
quantity            ornithopter                            peer
==================  =====================================  ===========================================
position            ``[r, η0, η1, η2, η3, θ]``             Pinocchio ``q = [r, η1, η2, η3, η0, θ]``
                                                           (scalar last); MuJoCo ``qpos = [r, η, θ]``
                                                           (scalar first, as ours)
velocity            ``[v (K_0), ω (K_0), θ̇]``              Pinocchio: identical (free-flyer velocity is
                                                           local); MuJoCo ``qvel = [R(η) v, ω, θ̇]``
                                                           (linear velocity in the world frame)
mass matrix         ``M``                                  Pinocchio: identical; MuJoCo ``M_mj`` with
                                                           ``M = Tᵀ M_mj T``, ``T = diag(R(η), 1, 1)``
gravity             +g along z_I (NED)                     set Pinocchio's ``model.gravity`` linear part
                                                           to ``[0, 0, +g]`` (or rotate the world)
==================  =====================================  ===========================================

Pinocchio is optional: :func:`to_pinocchio` imports it when called.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..kinematics import tree_arrays
from ..layout import ETA, POSITION, THETA, V_B
from ..rotations import quat_to_matrix
from ..vehicle.description import Vehicle

__all__ = ["to_pinocchio", "to_pinocchio_configuration"]


def is_depth_first(vehicle: Vehicle) -> bool:
    """True when every subtree of the vehicle occupies consecutive body indices.

    Pinocchio's composite-rigid-body algorithm (``crba``) assumes this order;
    :func:`depth_first` produces it.
    """
    parent = vehicle.parent_indices
    nb = len(parent)
    for b in range(nb):
        # the subtree of b must be b, b+1, ..., b+size-1
        members = {b}
        for c in range(b + 1, nb):
            if parent[c] in members:
                members.add(c)
        if max(members) - b + 1 != len(members):
            return False
    return True


def depth_first(vehicle: Vehicle) -> Vehicle:
    """The same vehicle with its bodies (and so its joints) listed in depth-first order.

    Children keep their relative order. The joint order of the state changes
    accordingly (use ``vehicle.joint_names`` to map).
    """
    children: dict[str, list] = {}
    for b in vehicle.bodies[1:]:
        children.setdefault(b.parent, []).append(b)
    order = []

    def walk(body):
        order.append(body)
        for c in children.get(body.name, []):
            walk(c)

    walk(vehicle.root)
    return replace(vehicle, bodies=tuple(order))


def to_pinocchio(vehicle: Vehicle, *, gravity: float = 9.80665):
    """Build the same tree as a Pinocchio model (free-flyer root, unaligned revolute joints).

    Each joint is placed at ``SE3(R0, origin)`` in its parent's joint frame and
    turns about its unit axis (``JointModelRevoluteUnaligned``); each body's
    inertia is given at its centre of mass. ``model.gravity`` is set to
    ``[0, 0, +g]`` (NED). Joint ``k`` of the result is Pinocchio joint ``k + 2``
    (``0`` is the universe, ``1`` the free flyer) and carries the joint name.

    Parameters
    ----------
    vehicle : Vehicle
        Its bodies must be listed depth first (every subtree contiguous), as
        Pinocchio's ``crba`` requires; :func:`depth_first` reorders a vehicle.
    gravity : float, optional [m/s^2]

    Returns
    -------
    pinocchio.Model

    Raises
    ------
    ValueError
        If the body order is not depth first.
    """
    try:
        import pinocchio as pin
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError("to_pinocchio needs Pinocchio: pip install pin") from exc
    if not is_depth_first(vehicle):
        raise ValueError(f"vehicle {vehicle.name!r}: Pinocchio needs the bodies listed depth first "
                         "(each subtree contiguous); use ornithopter.dynamics.interop.depth_first(vehicle)")
    t = tree_arrays(vehicle)
    model = pin.Model()
    ids = [model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "root_joint")]
    for b in range(t.nb):
        if b > 0:
            jm = pin.JointModelRevoluteUnaligned(*[float(a) for a in t.axis[b]])
            placement = pin.SE3(np.array(t.R0[b]), np.array(t.origin[b]))
            ids.append(model.addJoint(ids[t.parent[b]], jm, placement, vehicle.joint_names[b - 1]))
        inertia = pin.Inertia(float(t.mass[b]), np.array(t.com[b]), np.array(t.inertia[b]))
        model.appendBodyToJoint(ids[b], inertia, pin.SE3.Identity())
    model.gravity = pin.Motion(np.array([0.0, 0.0, float(gravity)]), np.zeros(3))
    return model


def to_pinocchio_configuration(p) -> np.ndarray:
    """(7 + n,) ndarray: Pinocchio ``q`` of our ``p`` (quaternion reordered to scalar last, normalised)."""
    p = np.asarray(p, dtype=float)
    eta = p[ETA] / np.linalg.norm(p[ETA])
    return np.concatenate([p[POSITION], eta[1:], eta[:1], p[THETA]])


def from_pinocchio_configuration(q) -> np.ndarray:
    """(7 + n,) ndarray: our ``p`` of a Pinocchio ``q`` (quaternion reordered to scalar first)."""
    q = np.asarray(q, dtype=float)
    return np.concatenate([q[:3], q[6:7], q[3:6], q[7:]])


def to_mujoco_state(p, v) -> tuple[np.ndarray, np.ndarray]:
    """MuJoCo ``(qpos, qvel)`` of our ``(p, v)`` for a model whose root is a free joint.

    ``qpos = p`` (MuJoCo quaternions are scalar first too); ``qvel = [R(η) v,
    ω, θ̇]`` since MuJoCo's free-joint linear velocity is in the world frame
    and its angular velocity in the body frame.

    Returns
    -------
    qpos : (7 + n,) ndarray
    qvel : (6 + n,) ndarray
    """
    p = np.asarray(p, dtype=float)
    v = np.asarray(v, dtype=float)
    qvel = v.copy()
    qvel[V_B] = quat_to_matrix(p[ETA]) @ v[V_B]
    return p.copy(), qvel
