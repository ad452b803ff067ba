"""Random trees of rigid bodies, for tests, benchmarks and stress cases."""

from __future__ import annotations

import numpy as np

from ..rotations import axis_angle_matrix
from .description import Body, RevoluteJoint, Vehicle

__all__ = ["random_vehicle"]


def random_inertia(rng: np.random.Generator, mass: float, size: float = 0.2) -> tuple:
    """A random physically valid inertia tensor [kg m^2] of a box-like body.

    Principal moments come from random box half-sizes (so they obey the
    triangle inequality), turned by a random rotation (so products of inertia
    are non-zero).
    """
    a, b, c = rng.uniform(0.2, 1.0, size=3) * size
    principal = mass / 3.0 * np.array([b * b + c * c, a * a + c * c, a * a + b * b])
    axis = rng.normal(size=3)
    Rm = axis_angle_matrix(axis / np.linalg.norm(axis), rng.uniform(0, np.pi))
    J = Rm @ np.diag(principal) @ Rm.T
    J = 0.5 * (J + J.T)
    return tuple(tuple(float(x) for x in row) for row in J)


def random_vehicle(rng: np.random.Generator | int | None = None, n_bodies: int = 6, *,
                   root_com_zero: bool = False) -> Vehicle:
    """A random floating-base tree with ``n_bodies`` bodies (root included).

    Parents are drawn at random among earlier bodies, joint axes, origins and
    fixed joint rotations are random, centres of mass are off the joint
    axes and inertia tensors are full (non-diagonal).

    Parameters
    ----------
    rng : numpy Generator, int seed or None
    n_bodies : int
        Number of bodies, >= 1.
    root_com_zero : bool
        Put the root's centre of mass at its frame origin (as the Slow Hawk).
    """
    rng = np.random.default_rng(rng)
    bodies = []
    for i in range(n_bodies):
        mass = float(rng.uniform(0.05, 1.0))
        com = (0.0, 0.0, 0.0) if (i == 0 and root_com_zero) else tuple(float(x) for x in rng.uniform(-0.2, 0.2, 3))
        inertia = random_inertia(rng, mass)
        if i == 0:
            bodies.append(Body(name="b0", mass=mass, com=com, inertia=inertia))
            continue
        parent = int(rng.integers(0, i))
        axis = rng.normal(size=3)
        joint = RevoluteJoint(
            name=f"q{i}",
            axis=tuple(float(x) for x in axis / np.linalg.norm(axis)),
            origin=tuple(float(x) for x in rng.uniform(-0.3, 0.3, 3)),
            rpy=tuple(float(x) for x in rng.uniform(-np.pi, np.pi, 3)),
        )
        bodies.append(Body(name=f"b{i}", mass=mass, com=com, inertia=inertia, parent=f"b{parent}", joint=joint))
    return Vehicle(name="random_tree", bodies=tuple(bodies))
