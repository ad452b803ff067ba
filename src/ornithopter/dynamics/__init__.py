"""Equations of motion M(p) v̇ + C(p, v) v + E(p) = τ of a floating-base tree.

:class:`Model` is the entry point; it evaluates the canonical form with the
numeric engine (:class:`~ornithopter.dynamics.recursive.RecursiveEngine`,
recursive spatial algebra compiled with Numba) or the symbolic one
(Boltzmann–Hamel derivation, ``engine="symbolic"``).
"""

from .kinematic_equation import integrate_position, kinematic_inverse, kinematic_matrix, normalize, position_derivative
from .model import ENGINES, Model
from .recursive import RecursiveEngine, spatial_inertia

__all__ = ["Model"]
