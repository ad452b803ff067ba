"""Model.forward_dynamics through the compiled kernel's entry point: the same bits as the ABA kernel."""

import dataclasses

import numpy as np
import pytest

from ornithopter.dynamics import Model
from ornithopter.dynamics._algorithms import aba
from ornithopter.vehicle import slow_hawk


@pytest.fixture(scope="module")
def case():
    veh = slow_hawk()
    rng = np.random.default_rng(3)
    eta = rng.normal(size=4)
    p = np.concatenate([rng.normal(size=3), eta / np.linalg.norm(eta), rng.uniform(-0.5, 0.5, veh.n_joints)])
    v = rng.normal(size=6 + veh.n_joints)
    tau = rng.normal(size=6 + veh.n_joints)
    return Model(veh), p, v, tau


def _ref(model, p, v, tau):
    return aba(*model.packed, p, v, tau, model.gravity)


def test_bits_equal_the_kernel_with_and_without_out(case):
    model, p, v, tau = case
    ref = _ref(model, p, v, tau)
    assert np.array_equal(model.forward_dynamics(p, v, tau), ref)
    out = np.full(model.nv, np.nan)
    got = model.forward_dynamics(p, v, tau, out=out)
    assert got is out and np.array_equal(out, ref)
    f_ext = np.linspace(-1.0, 1.0, model.nv)
    assert np.array_equal(model.forward_dynamics(p, v, tau, f_ext), _ref(model, p, v, tau + f_ext))
    assert np.array_equal(model.forward_dynamics(p, v), _ref(model, p, v, np.zeros(model.nv)))


def test_converted_inputs_and_repacked_models(case):
    model, p, v, tau = case
    ref = _ref(model, p, v, tau)
    strided = np.empty(2 * model.nv)
    strided[::2] = v
    assert np.array_equal(model.forward_dynamics(list(p), strided[::2], tau.astype(np.float32).astype(object)),
                          _ref(model, p, v, tau.astype(np.float32).astype(np.float64)))
    assert np.array_equal(model.forward_dynamics(p.copy(), v, tau), ref)
    body = model.vehicle.bodies[2]
    heavier = dataclasses.replace(model.vehicle, bodies=model.vehicle.bodies[:2]
                                  + (dataclasses.replace(body, mass=2 * body.mass),) + model.vehicle.bodies[3:])
    new = model.with_vehicle(heavier)
    got = new.forward_dynamics(p, v, tau)
    assert np.array_equal(got, _ref(Model(heavier), p, v, tau)) and not np.array_equal(got, ref)


def test_bad_shapes_and_outputs_are_refused(case):
    model, p, v, tau = case
    with pytest.raises(ValueError, match="p must have shape"):
        model.forward_dynamics(p[:-1], v, tau)
    with pytest.raises(ValueError, match="v must have shape"):
        model.forward_dynamics(p, v[:-1], tau)
    with pytest.raises(ValueError, match="tau must have shape"):
        model.forward_dynamics(p, v, tau[:-1])
    for bad in (np.empty(model.nv, dtype=np.float32), np.empty(model.nv + 1), np.empty(2 * model.nv)[::2]):
        with pytest.raises(ValueError, match="out must be"):
            model.forward_dynamics(p, v, tau, out=bad)
    frozen = np.empty(model.nv)
    frozen.setflags(write=False)
    with pytest.raises(ValueError, match="out must be"):
        model.forward_dynamics(p, v, tau, out=frozen)
