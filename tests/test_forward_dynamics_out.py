"""Model.forward_dynamics through the compiled kernel's entry point.

For a small tree the kernel is CRBA + RNEA + Cholesky (the bits of ``crba_rnea_solve``), for a large one
ABA (the bits of ``aba``); the two agree to rounding, so the result stays that of the ABA kernel to 1e-13.
"""

import dataclasses

import numpy as np
import pytest

from ornithopter.dynamics import Model
from concurrent.futures import ThreadPoolExecutor

from ornithopter.dynamics._algorithms import FD_CRBA_MAX_BODIES, aba, crba_rnea_solve
from ornithopter.vehicle import slow_hawk
from ornithopter.vehicle.random import random_vehicle


@pytest.fixture(scope="module")
def case():
    veh = slow_hawk()
    rng = np.random.default_rng(3)
    eta = rng.normal(size=4)
    p = np.concatenate([rng.normal(size=3), eta / np.linalg.norm(eta), rng.uniform(-0.5, 0.5, veh.n_joints)])
    v = rng.normal(size=6 + veh.n_joints)
    tau = rng.normal(size=6 + veh.n_joints)
    return Model(veh), p, v, tau


def _aba(model, p, v, tau):
    return aba(*model.packed, p, v, tau, model.gravity)


def _ref(model, p, v, tau):
    """The kernel the model uses for its tree size, from its own packed arrays."""
    if model.tree.nb <= FD_CRBA_MAX_BODIES:
        return crba_rnea_solve(*(np.array(a) for a in model.packed), p, v, tau, model.gravity)
    return _aba(model, p, v, tau)


def _rel(a, b):
    return np.abs(a - b).max() / np.abs(b).max()


def test_small_tree_agrees_with_aba_to_rounding_and_large_tree_is_aba():
    """Over many random states the Slow Hawk's result stays within 1e-13 (normwise) of ABA's; a 40-body tree is ABA."""
    model = Model(slow_hawk())
    assert model.tree.nb <= FD_CRBA_MAX_BODIES
    rng = np.random.default_rng(7)
    worst = 0.0
    for _ in range(100):
        eta = rng.normal(size=4)
        p = np.concatenate([rng.normal(size=3), eta / np.linalg.norm(eta), rng.uniform(-1.0, 1.0, model.n)])
        v, tau = 3.0 * rng.normal(size=model.nv), rng.normal(size=model.nv)
        got = model.forward_dynamics(p, v, tau)
        assert np.array_equal(got, _ref(model, p, v, tau))
        worst = max(worst, _rel(got, _aba(model, p, v, tau)))
    assert 0.0 < worst < 1e-13  # two different algorithms: equal to rounding, not to the bit
    big = Model(random_vehicle(21, FD_CRBA_MAX_BODIES + 1))
    p = np.r_[0.1, 0.2, 0.3, 1.0, 0.0, 0.0, 0.0, rng.uniform(-1.0, 1.0, big.n)]
    v, tau = rng.normal(size=big.nv), rng.normal(size=big.nv)
    assert np.array_equal(big.forward_dynamics(p, v, tau), _aba(big, p, v, tau))
    np.testing.assert_array_equal(big.forward_dynamics_batch(p[None], v[None], tau[None])[0],
                                  big.forward_dynamics(p, v, tau))


def test_out_may_be_an_input_and_threads_share_a_model(case):
    model, p, v, tau = case
    ref = _ref(model, p, v, tau)
    t = tau.copy()
    assert model.forward_dynamics(p, v, t, out=t) is t and np.array_equal(t, ref)
    states = [(p, v * s, tau) for s in np.linspace(0.5, 2.0, 16)]
    with ThreadPoolExecutor(4) as pool:
        got = list(pool.map(lambda s: [model.forward_dynamics(*s) for _ in range(50)][-1], states))
    for s, g in zip(states, got):
        assert np.array_equal(g, _ref(model, *s))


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
    with pytest.raises(ValueError, match="p must have shape"):
        model.forward_dynamics(p[None], v, tau)  # 2-d: converted, then refused
    assert np.array_equal(model.forward_dynamics(p, v[::-1].copy()[::-1], tau), _ref(model, p, v, tau))
    assert np.array_equal(model.forward_dynamics(p.astype(">f8"), v, tau.astype(np.int64)),
                          _ref(model, p, v, tau.astype(np.int64).astype(float)))
    for bad in (np.empty(model.nv, dtype=np.float32), np.empty(model.nv + 1), np.empty(2 * model.nv)[::2],
                np.empty((1, model.nv)), np.empty(model.nv, dtype=np.int64)):
        with pytest.raises(ValueError, match="out must be"):
            model.forward_dynamics(p, v, tau, out=bad)
    frozen = np.empty(model.nv)
    frozen.setflags(write=False)
    with pytest.raises(ValueError, match="out must be"):
        model.forward_dynamics(p, v, tau, out=frozen)


def test_packed_context_holds_the_tree_and_the_kernel_names_the_first_bad_argument(case):
    from ornithopter.dynamics._algorithms import CTX_HEAD
    from ornithopter.dynamics._layout import NGEOM
    from ornithopter.dynamics.recursive import fd_entry

    model, p, v, tau = case
    ctx, nb = model.engine.context, model.tree.nb
    assert ctx[0] == nb and ctx[1] == model.gravity
    assert np.array_equal(ctx[CTX_HEAD:CTX_HEAD + nb].view(np.int64), model.packed.parent)
    o = CTX_HEAD + nb
    assert np.array_equal(ctx[o:o + nb * NGEOM].reshape(nb, NGEOM), model.packed.geom)
    o += nb * NGEOM
    assert np.array_equal(ctx[o:o + 36 * nb].reshape(nb, 6, 6), model.packed.inertia)
    entry, nv = fd_entry(), model.nv
    out = np.full(nv, np.nan)
    assert entry(ctx, p, v, tau, out) == 0 and np.array_equal(out, _ref(model, p, v, tau))
    strided = np.empty(2 * nv)[::2]
    for status, args in [(1, (p[:-1], v, tau)), (2, (p, v[:-1], tau)), (3, (p, v, strided)), (3, (p, v, tau[::-1])),
                         (1, (np.empty(2 * nv + 2)[::2], v, tau))]:
        out = np.full(nv, np.nan)
        assert entry(ctx, *args, out) == status and np.isnan(out).all()  # nothing written
    assert entry(ctx, p, v, tau, np.empty(nv + 1)) == 4
    assert entry(ctx, p, v, tau, strided) == 4
