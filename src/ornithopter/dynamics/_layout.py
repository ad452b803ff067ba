"""Tree layout: the packed arrays every compiled kernel reads, and their named columns.

The packed tree is the *model* half of the model/data split (as in
Pinocchio): built once per tree by :func:`pack_tree`, read-only, shared by the
dynamics kernels, the aerodynamic strips and the simulator's fused right-hand
side. The kinematics workspace ``W`` is the *data* half: one row per body,
filled by :func:`forward_kinematics` in one pass down the tree.

Column layout (the one place it is defined; compiled kernels read these
names as compile-time constants)::

    geom (nb, NGEOM = 15), per body
        G_R0     : G_R0 + 9       fixed rotation parent → child at zero angle, R0 (row-major)
        G_ORIGIN : G_ORIGIN + 3   joint origin in the parent frame [m]
        G_AXIS   : G_AXIS + 3     unit joint axis in the child frame

    W (nb, NWORK = 27), per body
        W_ROT    : W_ROT + 9      R_0b, body → fuselage (row-major)
        W_REL    : W_REL + 9      R_ab, body → parent (row-major)
        W_POS    : W_POS + 3      r_0b, body origin in K_0 [m]
        W_VEL    : W_VEL + 3      v_b, velocity of the body origin, body frame [m/s]
        W_OMEGA  : W_OMEGA + 3    ω_b, angular velocity, body frame [rad/s]

    v, M, C, τ (the velocity coordinates, :mod:`ornithopter.layout`)
        V_U : V_U + 3             velocity of the root origin, K_0 [m/s]
        V_P : V_P + 3             angular velocity of the root, K_0 [rad/s]
        BODY_RATE + b             rate of joint b − 1, the joint that moves body b ≥ 1 [rad/s]

The root (body 0) has ``R0 = 1``, zero origin and zero axis. A compiled kernel
caches the values of these constants with its machine code, so a change of
the layout needs the Numba cache (``__pycache__/*.nbi``, ``*.nbc``) cleared.
"""

from __future__ import annotations

from typing import NamedTuple

import math

import numpy as np
from numba import njit

from ..kinematics import TreeArrays
from ..layout import V_P, V_THETA, V_U
from ._spatial import spatial_inertia

__all__ = ["G_R0", "G_ORIGIN", "G_AXIS", "NGEOM", "W_ROT", "W_REL", "W_POS", "W_VEL", "W_OMEGA", "NWORK", "BODY_RATE",
           "PackedTree", "pack_tree", "repack_tree", "updated_tree", "workspace", "forward_kinematics",
           "motion_transforms"]

#: First column of R0 (9, row-major) in ``geom``.
G_R0 = 0
#: First column of the joint origin (3) [m] in ``geom``.
G_ORIGIN = 9
#: First column of the unit joint axis (3) in ``geom``.
G_AXIS = 12
#: Floats per body in ``geom``.
NGEOM = 15

#: First column of R_0b (9, row-major, body → fuselage) in the workspace ``W``.
W_ROT = 0
#: First column of R_ab (9, row-major, body → parent) in ``W``.
W_REL = 9
#: First column of r_0b (3, body origin in K_0) [m] in ``W``.
W_POS = 18
#: First column of v_b (3, body-origin velocity in the body frame) [m/s] in ``W``.
W_VEL = 21
#: First column of ω_b (3, body frame) [rad/s] in ``W``; ``W[b, W_VEL:W_VEL + 6]`` is the spatial velocity.
W_OMEGA = 24
#: Columns per body of ``W``.
NWORK = 27

#: ``v[BODY_RATE + b]`` is the rate of the joint that moves body b ≥ 1 (joint b − 1); the same offset
#: gives its row and column in M, C and τ (nv = BODY_RATE + nb).
BODY_RATE = V_THETA - 1


class PackedTree(NamedTuple):
    """The packed tree every compiled kernel reads (one layout for dynamics and aerodynamics).

    Attributes
    ----------
    parent : (nb,) int64 ndarray
        Parent index per body (-1 for the root, ``parent[b] < b``).
    geom : (nb, NGEOM) float64 ndarray
        Per body: R0 (``G_R0``, 9), joint origin in the parent frame (``G_ORIGIN``, 3) [m],
        unit joint axis in the child frame (``G_AXIS``, 3).
    inertia : (nb, 6, 6) float64 ndarray [kg, kg m, kg m^2]
        Spatial inertia of each body about its frame origin (:func:`spatial_inertia`).
    """

    parent: np.ndarray
    geom: np.ndarray
    inertia: np.ndarray


def _geom(tree: TreeArrays) -> np.ndarray:
    geom = np.empty((tree.nb, NGEOM))
    geom[:, G_R0:G_R0 + 9] = np.asarray(tree.R0).reshape(tree.nb, 9)
    geom[:, G_ORIGIN:G_ORIGIN + 3] = tree.origin
    geom[:, G_AXIS:G_AXIS + 3] = tree.axis
    return geom


def _inertia(tree: TreeArrays, bodies=None, out=None) -> np.ndarray:
    out = np.zeros((tree.nb, 6, 6)) if out is None else out
    for b in range(tree.nb) if bodies is None else bodies:
        out[b] = spatial_inertia(tree.mass[b], tree.com[b], tree.inertia[b])
    return out


def _frozen(*arrays):
    for a in arrays:
        a.setflags(write=False)
    return arrays


def pack_tree(tree: TreeArrays) -> PackedTree:
    """Pack a tree into the read-only arrays of :class:`PackedTree`."""
    parent = np.ascontiguousarray(tree.parent, dtype=np.int64)
    return PackedTree(*_frozen(parent, _geom(tree), _inertia(tree)))


def repack_tree(packed: PackedTree, old: TreeArrays, new: TreeArrays) -> PackedTree:
    """The packed tree of ``new``, reusing the arrays of ``packed`` (the packing of ``old``) that do not change.

    Parameters
    ----------
    packed : PackedTree
        ``pack_tree(old)``.
    old, new : TreeArrays
        Trees of the same topology (same ``parent``).

    Returns
    -------
    PackedTree
        ``parent`` is always ``packed.parent``; ``geom`` is ``packed.geom`` when the
        joint placements (R0, origin, axis) are equal, and ``inertia`` is
        ``packed.inertia`` when every body's mass, centre of mass and inertia are
        equal; otherwise only the spatial inertias of the bodies that changed
        are recomputed. Equal to ``pack_tree(new)`` element for element.

    Raises
    ------
    ValueError
        When the parents differ (a different topology needs :func:`pack_tree`).
    """
    if old.nb != new.nb or not np.array_equal(old.parent, new.parent):
        raise ValueError(f"repack_tree needs the same tree topology: parents {list(old.parent)} -> {list(new.parent)}")
    same_geom = all(a is b or np.array_equal(a, b)
                    for a, b in ((old.R0, new.R0), (old.origin, new.origin), (old.axis, new.axis)))
    geom = packed.geom if same_geom else _frozen(_geom(new))[0]
    if old.mass is new.mass and old.com is new.com and old.inertia is new.inertia:
        changed = ()
    else:
        changed = np.flatnonzero((old.mass != new.mass) | (old.com != new.com).any(axis=1)
                                 | (old.inertia != new.inertia).any(axis=(1, 2)))
    if len(changed) == 0:
        inertia = packed.inertia
    else:
        inertia = _frozen(_inertia(new, changed, packed.inertia.copy()))[0]
    return PackedTree(packed.parent, geom, inertia)


def updated_tree(tree: TreeArrays, old_bodies, new_bodies) -> TreeArrays:
    """The :class:`~ornithopter.kinematics.TreeArrays` of ``new_bodies``, recomputing only the rows that change.

    Parameters
    ----------
    tree : TreeArrays
        The tree of ``old_bodies``.
    old_bodies, new_bodies : tuple of Body
        Bodies in tree order, with the same parents.

    Returns
    -------
    TreeArrays
        ``tree`` itself when the bodies are equal; otherwise a tree sharing
        the joint arrays (R0, origin, axis) when no joint changed and the
        inertial arrays (mass, com, inertia) when no mass property changed.
        Equal to :func:`~ornithopter.kinematics.tree_arrays` of the new vehicle.
    """
    if len(old_bodies) != len(new_bodies):
        raise ValueError(f"updated_tree needs the same number of bodies: {len(old_bodies)} -> {len(new_bodies)}")
    changed = [b for b, (x, y) in enumerate(zip(old_bodies, new_bodies)) if x is not y and x != y]
    if not changed:
        return tree
    joints = [b for b in changed if new_bodies[b].joint != old_bodies[b].joint]
    masses = [b for b in changed if (new_bodies[b].mass, new_bodies[b].com, new_bodies[b].inertia)
              != (old_bodies[b].mass, old_bodies[b].com, old_bodies[b].inertia)]
    R0, origin, axis = tree.R0, tree.origin, tree.axis
    if joints:
        R0, origin, axis = R0.copy(), origin.copy(), axis.copy()
        for b in joints:
            jt = new_bodies[b].joint
            R0[b] = jt.rotation
            origin[b] = jt.origin
            axis[b] = jt.unit_axis
        _frozen(R0, origin, axis)
    mass, com, inertia = tree.mass, tree.com, tree.inertia
    if masses:
        mass, com, inertia = mass.copy(), com.copy(), inertia.copy()
        for b in masses:
            body = new_bodies[b]
            mass[b] = body.mass
            com[b] = body.com
            inertia[b] = body.inertia
        _frozen(mass, com, inertia)
    return TreeArrays(tree.nb, tree.n, tree.parent, R0, origin, axis, mass, com, inertia)


def workspace(nb: int) -> np.ndarray:
    """(nb, NWORK) ndarray: a zeroed kinematics workspace ``W`` of a tree of ``nb`` bodies."""
    return np.zeros((nb, NWORK))


@njit(cache=True, _nrt=False)
def forward_kinematics(parent, geom, theta, v, W):
    """Fill the kinematics workspace in one pass down the tree.

    Parameters
    ----------
    parent, geom : packed tree (:class:`PackedTree`).
    theta : (n,) ndarray [rad]
        Joint angles.
    v : (6 + n,) ndarray
        Velocities ``[v_0, ω_0 (K_0), θ̇]``.
    W : (nb, NWORK) ndarray, out
        Per body (columns in the module docstring): R_0b and R_ab (row-major)
        body → fuselage and body → parent, the body origin r_0b in K_0, and the
        body's spatial velocity ``[v_b; ω_b]`` in its own frame.
    """
    nb = parent.shape[0]
    for i in range(3):
        for j in range(3):
            W[0, W_ROT + 3 * i + j] = 1.0 if i == j else 0.0
            W[0, W_REL + 3 * i + j] = 1.0 if i == j else 0.0
        W[0, W_POS + i] = 0.0
        W[0, W_VEL + i] = v[V_U + i]
        W[0, W_OMEGA + i] = v[V_P + i]
    for b in range(1, nb):
        a = parent[b]
        kx = geom[b, G_AXIS]
        ky = geom[b, G_AXIS + 1]
        kz = geom[b, G_AXIS + 2]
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
            r0 = geom[b, G_R0 + 3 * i]
            r1 = geom[b, G_R0 + 3 * i + 1]
            r2 = geom[b, G_R0 + 3 * i + 2]
            W[b, W_REL + 3 * i] = r0 * A00 + r1 * A10 + r2 * A20
            W[b, W_REL + 3 * i + 1] = r0 * A01 + r1 * A11 + r2 * A21
            W[b, W_REL + 3 * i + 2] = r0 * A02 + r1 * A12 + r2 * A22
        for i in range(3):
            for j in range(3):
                W[b, W_ROT + 3 * i + j] = (W[a, W_ROT + 3 * i] * W[b, W_REL + j]
                                           + W[a, W_ROT + 3 * i + 1] * W[b, W_REL + 3 + j]
                                           + W[a, W_ROT + 3 * i + 2] * W[b, W_REL + 6 + j])
        ox = geom[b, G_ORIGIN]
        oy = geom[b, G_ORIGIN + 1]
        oz = geom[b, G_ORIGIN + 2]
        for i in range(3):
            W[b, W_POS + i] = (W[a, W_POS + i] + W[a, W_ROT + 3 * i] * ox + W[a, W_ROT + 3 * i + 1] * oy
                               + W[a, W_ROT + 3 * i + 2] * oz)
        wa0 = W[a, W_OMEGA]
        wa1 = W[a, W_OMEGA + 1]
        wa2 = W[a, W_OMEGA + 2]
        va0 = W[a, W_VEL] + wa1 * oz - wa2 * oy
        va1 = W[a, W_VEL + 1] + wa2 * ox - wa0 * oz
        va2 = W[a, W_VEL + 2] + wa0 * oy - wa1 * ox
        rate = v[BODY_RATE + b]
        for j in range(3):
            W[b, W_OMEGA + j] = W[b, W_REL + j] * wa0 + W[b, W_REL + 3 + j] * wa1 + W[b, W_REL + 6 + j] * wa2
            W[b, W_VEL + j] = W[b, W_REL + j] * va0 + W[b, W_REL + 3 + j] * va1 + W[b, W_REL + 6 + j] * va2
        W[b, W_OMEGA] += kx * rate
        W[b, W_OMEGA + 1] += ky * rate
        W[b, W_OMEGA + 2] += kz * rate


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
        ox = geom[b, G_ORIGIN]
        oy = geom[b, G_ORIGIN + 1]
        oz = geom[b, G_ORIGIN + 2]
        for i in range(3):
            e0 = W[b, W_REL + i]
            e1 = W[b, W_REL + 3 + i]
            e2 = W[b, W_REL + 6 + i]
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
