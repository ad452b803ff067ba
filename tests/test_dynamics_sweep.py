"""The fused CRBA + RNEA sweep of the flight's right-hand side against the two algorithms one after the other."""

from __future__ import annotations

import numpy as np
import pytest

from ornithopter.dynamics import Model
from ornithopter.dynamics.recursive import NWORK, crba_rnea_ws, crba_ws, forward_kinematics, rnea_ws
from ornithopter.layout import P_THETA
from ornithopter.vehicle import slow_hawk
from ornithopter.vehicle.random import random_vehicle


@pytest.mark.parametrize("seed, nb", [(0, 5), (1, 5), (3, 9), (11, 12), (5, 2)])
def test_crba_rnea_ws_is_crba_ws_then_rnea_ws_bit_for_bit(seed, nb):
    """Same mass matrix and same τ = M a + C v + E, every bit, on the paper's tree and on random trees (chains and
    branches, a quaternion off unit norm as the integrator hands it over), the mass matrix symmetric to rounding."""
    pk = (Model(slow_hawk()) if seed == 0 else Model(random_vehicle(seed, nb))).packed
    nb = pk.parent.size
    nv = 5 + nb
    rng = np.random.default_rng(seed)
    for _ in range(5):
        q = rng.normal(size=4)
        q *= (1.0 + 1e-9 * rng.normal()) / np.linalg.norm(q)
        p = np.concatenate([rng.normal(size=3), q, rng.uniform(-1.5, 1.5, nb - 1)])
        v = rng.normal(size=nv) * 3.0
        a = rng.normal(size=nv) * 10.0
        g = 9.80665
        W = np.full((nb, NWORK), np.nan)
        forward_kinematics(pk.parent, pk.geom, p[P_THETA:], v, W)
        M1, Ic1, tau1, A1, F1 = np.full((nv, nv), np.nan), np.full((nb, 13), np.nan), np.full(nv, np.nan), \
            np.full((nb, 6), np.nan), np.full((nb, 6), np.nan)
        crba_ws(pk.parent, pk.geom, pk.inertia, W, M1, Ic1)
        rnea_ws(pk.parent, pk.geom, pk.inertia, W, p, v, a, g, tau1, A1, F1)
        M2, Ic2, tau2, A2, F2 = (np.full_like(x, np.nan) for x in (M1, Ic1, tau1, A1, F1))
        crba_rnea_ws(pk.parent, pk.geom, pk.inertia, W, p, v, a, g, M2, Ic2, tau2, A2, F2)
        np.testing.assert_array_equal(M2, M1)
        np.testing.assert_array_equal(tau2, tau1)
        np.testing.assert_allclose(M2, M2.T, rtol=0, atol=1e-14 * np.abs(M2).max())
        assert np.isfinite(M2).all() and np.isfinite(tau2).all()
        # and the physics: τ − τ(a = 0) = M a
        tau0 = np.full(nv, np.nan)
        crba_rnea_ws(pk.parent, pk.geom, pk.inertia, W, p, v, np.zeros(nv), g, M2, Ic2, tau0, A2, F2)
        np.testing.assert_allclose(tau2 - tau0, M2 @ a, rtol=0, atol=1e-11 * np.abs(M2).max() * np.abs(a).max())
