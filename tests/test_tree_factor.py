"""The tree solve in two halves: the factorization before the right-hand side is known, then the substitutions."""

from __future__ import annotations

import numpy as np
import pytest

from ornithopter.dynamics import Model
from ornithopter.dynamics.recursive import crba, tree_factor, tree_solve, tree_substitute
from ornithopter.vehicle import slow_hawk
from ornithopter.vehicle.random import random_vehicle


@pytest.mark.parametrize("seed, nb", [(0, 5), (3, 9), (11, 12), (5, 2)])
def test_one_factor_serves_several_right_hand_sides_as_tree_solve_does(seed, nb):
    """A factor taken once solves M x = b for several b, each x bit for bit the one-call ``tree_solve``'s, and
    reads only the lower triangle."""
    pk = (Model(slow_hawk()) if seed == 0 else Model(random_vehicle(seed, nb))).packed
    nv = 5 + pk.parent.size
    rng = np.random.default_rng(seed)
    M = crba(pk.parent, pk.geom, pk.inertia, rng.uniform(-1.5, 1.5, pk.parent.size - 1))
    H = M.copy()
    H[np.triu_indices(nv, 1)] = np.nan
    tree_factor(pk.parent, H, nv)
    for _ in range(4):
        b = rng.normal(size=nv)
        x = b.copy()
        tree_substitute(pk.parent, H, x, nv)
        ref = b.copy()
        H1 = M.copy()
        tree_solve(pk.parent, H1, ref, nv)
        np.testing.assert_array_equal(x, ref)
        np.testing.assert_allclose(x, np.linalg.solve(M, b), rtol=1e-11, atol=1e-12 * np.abs(x).max())
