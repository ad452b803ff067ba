"""Slotine–Li adaptive joint control (control/adaptive.py): regressor identities, the passivity argument along a
flight, tracking and parameter convergence with the wing inertia 50 % wrong, and the comparison with fixed laws."""

from __future__ import annotations

import numpy as np
import pytest

import ornithopter as orn
from ornithopter.control import PartialFeedbackLinearization
from ornithopter.control.adaptive import (AdaptiveJointControl, FixedEstimateLaw, parameter_mass_matrix,
                                          scaled_estimate, slotine_li_regressor)
from ornithopter.dynamics import Model
from ornithopter.dynamics.regressor import inertial_parameters, inertial_regressor
from ornithopter.sim import Simulator

PERIOD = 1.0 / 4.7
DURATION = 3 * PERIOD
OFFSET = 5e-3  # initial wing-angle error [rad]


@pytest.fixture(scope="module")
def model():
    return Model(orn.slow_hawk())


def _random_state(model, rng):
    eta = rng.normal(size=4)
    eta /= np.linalg.norm(eta)
    return np.r_[rng.normal(size=3), eta, rng.normal(size=model.n)]


def test_regressor_identities(model):
    """Y(v, v) is the inertial regressor; Y is affine in a_r with slope M; C v_r from Y has Ṁ − 2C skew."""
    rng = np.random.default_rng(7)
    pi = inertial_parameters(model.vehicle)
    for _ in range(3):
        p = _random_state(model, rng)
        v, vd, w = rng.normal(size=(3, model.nv))
        assert np.allclose(slotine_li_regressor(model, p, v, v, vd), inertial_regressor(model, p, v, vd), atol=1e-12)
        assert np.allclose(parameter_mass_matrix(model, p, pi), model.mass_matrix(p), atol=1e-14)
        zero = np.zeros(model.nv)
        slope = (slotine_li_regressor(model, p, v, w, vd) - slotine_li_regressor(model, p, v, w, zero)) @ pi
        assert np.allclose(slope, model.mass_matrix(p) @ vd, atol=1e-12)
        E = slotine_li_regressor(model, p, v, zero, zero) @ pi
        C = np.column_stack([slotine_li_regressor(model, p, v, e, zero) @ pi - E for e in np.eye(model.nv)])
        assert np.allclose(C @ v + E, model.nonlinear_effects(p, v), atol=1e-12)
        h = 1e-6
        pp, pm = p.copy(), p.copy()
        pp[7:] += h * v[6:]
        pm[7:] -= h * v[6:]
        Mdot = (model.mass_matrix(pp) - model.mass_matrix(pm)) / (2 * h)
        S = Mdot - 2 * C
        assert np.abs(S + S.T).max() < 1e-8 * np.abs(S).max()
        assert np.abs(S).max() > 1e-3  # C is not trivially symmetric-free: the test has teeth


def test_scaled_estimate_and_bad_input(model, paper_setup):
    pi = inertial_parameters(model.vehicle)
    est = scaled_estimate(model.vehicle)
    assert np.allclose(est[10:30], 1.5 * pi[10:30]) and np.allclose(est[:10], pi[:10]) and np.allclose(est[30:], pi[30:])
    with pytest.raises(ValueError, match="unknown body"):
        scaled_estimate(model.vehicle, bodies=("rudder",))
    with pytest.raises(ValueError, match="estimate"):
        AdaptiveJointControl(paper_setup.model, paper_setup.reference, np.ones(7))
    with pytest.raises(ValueError, match="lam"):
        AdaptiveJointControl(paper_setup.model, paper_setup.reference, lam=-1.0)


@pytest.fixture(scope="module")
def adaptive_flight(paper_setup, paper_trim):
    """Three flaps of the trimmed paper case, wing inertia 50 % wrong, wings 5 mrad off the reference."""
    ctl = AdaptiveJointControl(paper_setup.model, paper_setup.reference, scaled_estimate(paper_setup.vehicle))
    sim = Simulator(paper_setup.model, ctl.reference, ctl.law, forces=paper_setup.aero)
    y0 = sim.initial_state(paper_trim.p0, paper_trim.v0)
    y0[7:9] += OFFSET
    res = sim.run(y0, (0.0, DURATION), rtol=1e-7, atol=1e-9, output_dt=2e-3)
    assert res.status == "completed"
    return ctl, sim, res, ctl.analyse(res)


def _flap_rms(t, e, k):
    m = (t >= k * PERIOD - 1e-9) & (t < (k + 1) * PERIOD - 1e-9)
    return float(np.sqrt(np.mean(e[m] ** 2)))


@pytest.mark.slow
def test_law_inside_simulator_is_consistent(adaptive_flight):
    """The simulator's acceleration is the loop's, and τ_j = Y_j(v̇_b) â − Q_j − K s at the simulator's v̇_b."""
    ctl, sim, res, _ = adaptive_flight
    y = sim.pack(res.p[40], res.v[40], res.xf[40], res.xc[40])
    ev = sim.evaluate(float(res.t[40]), y)
    a_hat = ctl.estimates(res)[40]
    out = ctl.solve(float(res.t[40]), ev["p"], ev["v"], a_hat, ev["Q"])
    assert np.allclose(out["vdot"], ev["vdot"], rtol=1e-10, atol=1e-10)
    e, s, thd_r, thdd_r = ctl._errors(float(res.t[40]), ev["p"], ev["v"])
    Y = slotine_li_regressor(ctl.model, ev["p"], ev["v"], np.r_[ev["v"][:6], thd_r], np.r_[ev["vdot"][:6], thdd_r])
    assert np.allclose(ev["tau"][6:], Y[6:] @ a_hat - ev["Q"][6:] - ctl.k * s, rtol=1e-9, atol=1e-12)
    assert np.all(ev["tau"][:6] == 0.0)


def test_estimates_are_the_law_states(paper_scenario, paper_trim):
    """â is the law's own slice x_c of y, after the lag states; the simulator's rates there are the update law."""
    setup = paper_scenario.replace(aero_model="wagner").setup(paper_trim.parameters)
    ctl = AdaptiveJointControl(setup.model, setup.reference, scaled_estimate(setup.vehicle))
    sim = Simulator(setup.model, ctl.reference, ctl.law, forces=setup.aero)
    lay = sim.layout
    assert sim.nf == setup.aero.n_states > 0 and sim.n_law == ctl.n_adapted == 40
    assert lay.law == slice(lay.force.stop, lay.force.stop + 40) and lay.work.start == lay.law.stop
    assert not sim.compiled and "states of its own" in sim.why_not_compiled
    y0 = sim.initial_state(paper_trim.p0, paper_trim.v0)
    np.testing.assert_array_equal(y0[lay.law], ctl.initial_estimate[ctl.adapted])
    y0[lay.theta.start] += OFFSET  # off the reference: the estimates move
    t = 0.01
    ev = sim.evaluate(t, y0)
    Q_aero, xf_dot = setup.aero.generalized_force(t, ev["p"], ev["v"], y0[lay.force])
    a_hat = ctl.initial_estimate.copy()
    a_hat[ctl.adapted] = y0[lay.law]
    out = ctl.solve(t, ev["p"], ev["v"], a_hat, Q_aero)
    np.testing.assert_allclose(ev["ydot"][lay.force], xf_dot, rtol=1e-12, atol=1e-12)
    scale = np.abs(out["a_hat_dot"]).max()
    assert scale > 0
    np.testing.assert_allclose(ev["ydot"][lay.law], out["a_hat_dot"], rtol=1e-8, atol=1e-10 * scale)
    np.testing.assert_allclose(ev["tau"], out["tau"], rtol=1e-9, atol=1e-12)
    res = sim.run(y0, (0.0, 2e-3), output_dt=1e-3, rtol=1e-7, atol=1e-9)
    assert res.xc.shape == (res.t.size, 40) and res.xf.shape == (res.t.size, sim.nf)
    np.testing.assert_array_equal(ctl.estimates(res)[:, ctl.adapted], res.xc)
    assert np.abs(res.xc[-1] - res.xc[0]).max() > 0


def test_estimates_refuse_a_run_without_the_law_states(paper_setup):
    ctl = AdaptiveJointControl(paper_setup.model, paper_setup.reference)

    class Run:
        xc = np.zeros((3, 0))

    with pytest.raises(ValueError, match="control-law states"):
        ctl.estimates(Run())
    with pytest.raises(ValueError, match="shape"):
        ctl.law.torque_and_rates(0.0, np.zeros(11), np.zeros(10), np.zeros((3, 4)), np.eye(10), np.zeros(10),
                                 np.zeros(3))


@pytest.mark.slow
def test_lyapunov_never_increases(adaptive_flight):
    """V̇ from the plant's accelerations equals −sᵀKs ≤ 0 at every sample, and V(t) is non-increasing."""
    _, _, _, an = adaptive_flight
    scale = np.abs(an["Vdot_law"]).max()
    assert scale > 0
    assert np.all(an["Vdot"] <= 1e-9 * scale)
    assert np.allclose(an["Vdot"], an["Vdot_law"], rtol=1e-5, atol=1e-9 * scale)
    V = an["V"]
    assert np.all(np.diff(V) <= 1e-7 * V[0])
    assert V[-1] < V[0]


@pytest.mark.slow
def test_tracking_converges(adaptive_flight):
    _, _, _, an = adaptive_flight
    t, e = an["t"], an["e"][:, :2]
    first, last = _flap_rms(t, e, 0), _flap_rms(t, e, 2)
    assert last < 0.2 * first
    assert np.abs(e[-1]).max() < 0.1 * OFFSET


@pytest.mark.slow
def test_estimates_converge_in_the_excited_directions(adaptive_flight):
    """The wing's flap-axis inertia error shrinks, and so does the torque error Y_j ã over the last flap."""
    ctl, _, res, an = adaptive_flight
    A = an["a_hat"]
    ixx = [10 + 4, 20 + 4]  # Ixx of both wings: the flap axis is the wing's x axis
    err0 = np.abs(A[0, ixx] - ctl.truth[ixx])
    err1 = np.abs(A[-1, ixx] - ctl.truth[ixx])
    assert np.all(err0 == pytest.approx(0.5 * ctl.truth[ixx]))
    assert np.all(err1 < 0.6 * err0)
    t = an["t"]
    rows = []
    for i in np.flatnonzero(t >= DURATION - PERIOD)[::4]:
        p, v, vd = res.p[i], res.v[i], res.vdot[i]
        _, _, thd_r, thdd_r = ctl._errors(t[i], p, v)
        rows.append(slotine_li_regressor(ctl.model, p, v, np.r_[v[:6], thd_r], np.r_[vd[:6], thdd_r])[6:8])
    Phi = np.concatenate(rows)
    before = np.linalg.norm(Phi @ (A[0] - ctl.truth))
    after = np.linalg.norm(Phi @ (A[-1] - ctl.truth))
    assert after < 0.5 * before


@pytest.mark.slow
def test_side_by_side_with_fixed_laws(adaptive_flight, paper_setup, paper_trim):
    """Exact-model PFL tracks exactly (the floor); PFL with the same wrong inertia keeps a large error."""
    _, _, _, an = adaptive_flight
    t_ad, e_ad = an["t"], an["e"][:, :2]
    results = {}
    for name, law in (("exact", PartialFeedbackLinearization()),
                      ("wrong", FixedEstimateLaw(PartialFeedbackLinearization(), paper_setup.model,
                                                 scaled_estimate(paper_setup.vehicle)))):
        sim = Simulator(paper_setup.model, paper_setup.reference, law, forces=paper_setup.aero)
        y0 = sim.initial_state(paper_trim.p0, paper_trim.v0)
        res = sim.run(y0, (0.0, DURATION), rtol=1e-8, atol=1e-10, output_dt=2e-3)
        e = res.p[:, 7:9] - np.array([paper_setup.reference(x)[0][:2] for x in res.t])
        results[name] = _flap_rms(res.t, e, 2)
    assert results["exact"] < 1e-8 < _flap_rms(t_ad, e_ad, 2)
    assert results["wrong"] > 10 * _flap_rms(t_ad, e_ad, 2)
