"""Pinocchio as an independent oracle for the numeric engine (same tree, same state)."""

from __future__ import annotations

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio")

from ornithopter.dynamics import Model  # noqa: E402
from ornithopter.dynamics.interop import (  # noqa: E402
    depth_first,
    from_pinocchio_configuration,
    is_depth_first,
    to_pinocchio,
    to_pinocchio_configuration,
)
from ornithopter.vehicle import slow_hawk  # noqa: E402
from ornithopter.vehicle.random import random_vehicle  # noqa: E402

VEHICLES = {"slow_hawk": slow_hawk(), "random6": depth_first(random_vehicle(31, 6)),
            "random9": depth_first(random_vehicle(32, 9))}


@pytest.fixture(scope="module", params=list(VEHICLES))
def pair(request):
    veh = VEHICLES[request.param]
    pm = to_pinocchio(veh)
    return Model(veh), pm, pm.createData()


def states(model, seed, count=3):
    rng = np.random.default_rng(seed)
    for _ in range(count):
        eta = rng.normal(size=4)
        eta /= np.linalg.norm(eta)
        p = np.concatenate([rng.normal(size=3), eta, rng.uniform(-1, 1, model.n)])
        yield p, rng.normal(size=model.nv)


def rel(a, b):
    return np.abs(a - b).max() / np.abs(b).max()


def pin_mass_matrix(pm, pd, q):
    M = pin.crba(pm, pd, q).copy()
    return np.triu(M) + np.triu(M, 1).T  # Pinocchio fills the upper triangle


def test_same_tree(pair):
    model, pm, pd = pair
    assert (pm.nq, pm.nv) == (model.nq, model.nv)
    for p, _ in states(model, 0, 1):
        np.testing.assert_allclose(from_pinocchio_configuration(to_pinocchio_configuration(p)), p, atol=1e-15)


def test_depth_first_order():
    veh = random_vehicle(31, 6)
    assert not is_depth_first(veh)  # this random tree interleaves two subtrees
    with pytest.raises(ValueError, match="depth first"):
        to_pinocchio(veh)
    dfs = depth_first(veh)
    assert is_depth_first(dfs) and is_depth_first(slow_hawk())
    assert sorted(dfs.body_names) == sorted(veh.body_names)
    # same physics, permuted joints: equal total mass and equal base block of M at zero angles
    p = np.r_[0, 0, 0, 1, 0, 0, 0, np.zeros(5)]
    np.testing.assert_allclose(Model(dfs).mass_matrix(p)[:6, :6], Model(veh).mass_matrix(p)[:6, :6], atol=1e-14)


def test_mass_matrix(pair):
    model, pm, pd = pair
    for p, _ in states(model, 1):
        assert rel(model.mass_matrix(p), pin_mass_matrix(pm, pd, to_pinocchio_configuration(p))) < 1e-10


def test_coriolis_vector_and_gravity(pair):
    model, pm, pd = pair
    for p, v in states(model, 2):
        q = to_pinocchio_configuration(p)
        g = pin.computeGeneralizedGravity(pm, pd, q).copy()
        nle = pin.nonLinearEffects(pm, pd, q, v).copy()
        assert rel(model.generalized_gravity(p), g) < 1e-10
        assert rel(model.coriolis_vector(p, v), nle - g) < 1e-10
        assert rel(model.nonlinear_effects(p, v), nle) < 1e-10


def test_forward_and_inverse_dynamics(pair):
    model, pm, pd = pair
    rng = np.random.default_rng(3)
    for p, v in states(model, 4):
        q = to_pinocchio_configuration(p)
        tau = rng.normal(size=model.nv)
        a_pin = pin.aba(pm, pd, q, v, tau).copy()
        assert rel(model.forward_dynamics(p, v, tau), a_pin) < 1e-10
        assert rel(model.inverse_dynamics(p, v, a_pin), pin.rnea(pm, pd, q, v, a_pin).copy()) < 1e-10


def test_integrate_matches_pinocchio(pair):
    model, pm, _ = pair
    for p, v in states(model, 5, 2):
        q1 = pin.integrate(pm, to_pinocchio_configuration(p), 0.3 * v)
        assert np.abs(model.integrate_position(p, v, 0.3) - from_pinocchio_configuration(q1)).max() < 1e-12


def test_mdot_equals_c_plus_ct_for_both(pair):
    """Ṁ (central differences along the motion) = C + Cᵀ for our C and for Pinocchio's."""
    model, pm, pd = pair
    h = 1e-6
    for p, v in states(model, 6, 2):
        q = to_pinocchio_configuration(p)
        Mdot_pin = (pin_mass_matrix(pm, pd, pin.integrate(pm, q, h * v))
                    - pin_mass_matrix(pm, pd, pin.integrate(pm, q, -h * v))) / (2 * h)
        pdot = model.position_derivative(p, v)
        Mdot = (model.mass_matrix(p + h * pdot) - model.mass_matrix(p - h * pdot)) / (2 * h)
        assert np.abs(Mdot - Mdot_pin).max() < 1e-7 * np.abs(Mdot).max()
        C = model.coriolis_matrix(p, v)
        C_pin = pin.computeCoriolisMatrix(pm, pd, q, v).copy()
        scale = np.abs(C).max()
        assert np.abs(Mdot - C - C.T).max() < 1e-7 * scale
        assert np.abs(Mdot_pin - C_pin - C_pin.T).max() < 1e-7 * scale
        # both are valid factorizations of the same velocity term
        assert rel(C @ v, C_pin @ v) < 1e-10


def test_data_path_and_repacked_model_against_pinocchio():
    """The (model, data) algorithms of a model repacked for a heavier wing equal Pinocchio's of that vehicle."""
    import dataclasses

    from ornithopter.dynamics import algorithms as alg

    veh = slow_hawk()
    wing = veh.bodies[1]
    heavier = dataclasses.replace(veh, bodies=(veh.bodies[0], dataclasses.replace(wing, mass=2.0 * wing.mass,
                                                                                  com=(0.02, 0.3, 0.01)))
                                  + veh.bodies[2:])
    model = Model(veh).with_vehicle(heavier)
    data = model.create_data()
    pm = to_pinocchio(heavier)
    pd = pm.createData()
    rng = np.random.default_rng(6)
    for p, v in states(model, 7):
        q = to_pinocchio_configuration(p)
        tau = rng.normal(size=model.nv)
        assert rel(alg.crba(model, data, p), pin_mass_matrix(pm, pd, q)) < 1e-10
        assert rel(alg.rnea(model, data, p, v, np.zeros(model.nv)), pin.nonLinearEffects(pm, pd, q, v).copy()) < 1e-10
        assert rel(alg.aba(model, data, p, v, tau), pin.aba(pm, pd, q, v, tau).copy()) < 1e-10
    # and the vehicle before the change is not what Pinocchio sees
    assert rel(Model(veh).mass_matrix(p), pin_mass_matrix(pm, pd, q)) > 1e-3
