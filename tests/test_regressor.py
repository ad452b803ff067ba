"""Inertial-parameter regressor: Y(p, v, v̇) π = M v̇ + C v + E, against Model and Pinocchio."""

from __future__ import annotations

import numpy as np
import pytest

from ornithopter.dynamics import Model
from ornithopter.dynamics.interop import depth_first, to_pinocchio, to_pinocchio_configuration
from ornithopter.dynamics.regressor import (
    PARAMETER_NAMES,
    body_inertia_from_parameters,
    inertial_parameters,
    inertial_regressor,
    inertial_regressor_batch,
    parameter_labels,
)
from ornithopter.vehicle import slow_hawk
from ornithopter.vehicle.random import random_vehicle

VEHICLES = {"slow_hawk": slow_hawk(), "random6": depth_first(random_vehicle(31, 6))}


def states(model, seed, count=4):
    rng = np.random.default_rng(seed)
    for _ in range(count):
        eta = rng.normal(size=4)
        eta /= np.linalg.norm(eta)
        p = np.concatenate([rng.normal(size=3), eta, rng.uniform(-1.5, 1.5, model.n)])
        yield p, rng.normal(size=model.nv), rng.normal(size=model.nv)


@pytest.fixture(scope="module", params=list(VEHICLES))
def model(request):
    return Model(VEHICLES[request.param])


def test_regressor_reproduces_inverse_dynamics(model):
    pi = inertial_parameters(model.vehicle)
    assert pi.shape == (10 * model.tree.nb,)
    for p, v, a in states(model, 1):
        Y = inertial_regressor(model, p, v, a)
        assert Y.shape == (model.nv, 10 * model.tree.nb)
        lhs = model.mass_matrix(p) @ a + model.coriolis_vector(p, v) + model.generalized_gravity(p)
        np.testing.assert_allclose(Y @ pi, lhs, rtol=0, atol=1e-11 * np.abs(lhs).max())


def test_each_term_separately(model):
    """v = 0, g = 0 isolates M; v̇ = 0 isolates C v + E; with gravity off E drops out."""
    pi = inertial_parameters(model.vehicle)
    free = Model(model.vehicle, gravity=0.0)
    for p, v, a in states(model, 2, 2):
        zero = np.zeros(model.nv)
        np.testing.assert_allclose(inertial_regressor(free, p, zero, a) @ pi, free.mass_matrix(p) @ a, atol=1e-12)
        np.testing.assert_allclose(inertial_regressor(free, p, v, zero) @ pi, free.coriolis_vector(p, v), atol=1e-12)
        np.testing.assert_allclose(inertial_regressor(model, p, zero, zero) @ pi, model.generalized_gravity(p),
                                   atol=1e-12)


def test_linear_in_parameters(model):
    """Y does not depend on π: a vehicle with other masses gives the same Y and its own τ."""
    p, v, a = next(states(model, 3, 1))
    rng = np.random.default_rng(3)
    from dataclasses import replace
    bodies = tuple(replace(b, mass=b.mass * rng.uniform(0.5, 2.0), com=tuple(np.asarray(b.com) + rng.normal(0, 0.01, 3)))
                   for b in model.vehicle.bodies)
    other = Model(replace(model.vehicle, bodies=bodies))
    Y = inertial_regressor(model, p, v, a)
    np.testing.assert_allclose(inertial_regressor(other, p, v, a), Y, atol=1e-13)
    tau = other.inverse_dynamics(p, v, a)
    np.testing.assert_allclose(Y @ inertial_parameters(other.vehicle), tau, atol=1e-11 * np.abs(tau).max())


def test_matches_pinocchio_joint_torque_regressor(model):
    pin = pytest.importorskip("pinocchio")
    pm = to_pinocchio(model.vehicle)
    pd = pm.createData()
    # Pinocchio orders a body's parameters [m, mc, Ixx, Ixy, Iyy, Ixz, Iyz, Izz]; ours [.., Ixx, Ixy, Ixz, Iyy, Iyz, Izz]
    order = [0, 1, 2, 3, 4, 5, 7, 6, 8, 9]
    cols = np.concatenate([10 * b + np.array(order) for b in range(model.tree.nb)])
    for p, v, a in states(model, 4):
        Y_pin = pin.computeJointTorqueRegressor(pm, pd, to_pinocchio_configuration(p), v, a).copy()
        Y = inertial_regressor(model, p, v, a)
        np.testing.assert_allclose(Y, Y_pin[:, cols], atol=1e-10 * np.abs(Y_pin).max())
        # and Pinocchio's own parameters agree with ours
        pi_pin = np.concatenate([pm.inertias[j].toDynamicParameters() for j in range(1, pm.njoints)])
        np.testing.assert_allclose(pi_pin[cols], inertial_parameters(model.vehicle), atol=1e-14)


def test_parameter_round_trip_and_labels():
    veh = slow_hawk()
    pi = inertial_parameters(veh)
    for b, body in enumerate(veh.bodies):
        m, c, Ic = body_inertia_from_parameters(pi[10 * b:10 * b + 10])
        assert m == pytest.approx(body.mass)
        np.testing.assert_allclose(c, body.com, atol=1e-15)
        np.testing.assert_allclose(Ic, body.inertia, atol=1e-15)
    labels = parameter_labels(veh)
    assert labels[:2] == ["fuselage.m", "fuselage.mcx"] and len(labels) == pi.size and len(PARAMETER_NAMES) == 10
    with pytest.raises(ValueError, match="shape"):
        inertial_regressor(Model(veh), np.zeros(3), np.zeros(10), np.zeros(10))


def test_ground_test_recovers_wing_inertia():
    """Vehicle clamped, right wing flapped through a multi-sine: its torque identifies I_xx, m c_y, m c_z."""
    model = Model(slow_hawk())
    true = inertial_parameters(model.vehicle)
    rng = np.random.default_rng(7)
    t = np.linspace(0.0, 2.0, 400)
    w = 2 * np.pi * np.array([2.0, 4.7, 7.3])
    amp = np.array([0.5, 0.3, 0.1])
    th = (amp * np.sin(np.outer(t, w))).sum(1) + 0.1
    thd = (amp * w * np.cos(np.outer(t, w))).sum(1)
    thdd = -(amp * w**2 * np.sin(np.outer(t, w))).sum(1)
    n = model.n
    P = np.zeros((t.size, model.nq))
    P[:, 3] = 1.0
    P[:, 7] = th
    V = np.zeros((t.size, model.nv))
    V[:, 6] = thd
    A = np.zeros((t.size, model.nv))
    A[:, 6] = thdd
    tau = np.array([model.inverse_dynamics(p, v, a)[6] for p, v, a in zip(P, V, A)])
    sigma = 0.02 * np.abs(tau).std()
    z = tau + rng.normal(0, sigma, tau.size)
    Y = inertial_regressor_batch(model, P, V, A)[6::model.nv]  # the right-wing joint row of every sample
    wing = slice(10, 20)
    Yw = Y[:, wing]
    keep = np.flatnonzero(np.abs(Yw).max(0) > 1e-9)  # the parameters this test excites
    names = [PARAMETER_NAMES[k] for k in keep]
    assert names == ["mcy", "mcz", "Ixx"], names
    est, *_ = np.linalg.lstsq(Yw[:, keep], z, rcond=None)
    cov = sigma**2 * np.linalg.inv(Yw[:, keep].T @ Yw[:, keep])
    err = (est - true[wing][keep]) / np.sqrt(np.diag(cov))
    assert np.all(np.abs(err) < 4.0), err
    # the wing's moment of inertia about its flap axis within 2 %
    assert est[2] == pytest.approx(true[10 + 4], rel=0.02)
    assert n == 4
