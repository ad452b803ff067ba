"""Periodic trim by shooting: periodicity, requested means, Floquet multipliers, failure messages."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
from scipy.integrate import trapezoid

from ornithopter.rotations import euler_from_quat
from ornithopter.trim import TrimError, floquet_multipliers, trim


def _one_period(scenario, setup, p0, v0, *, periods=1, output_dt=None):
    sim = setup.simulator()
    T = scenario.period
    return sim.run(sim.initial_state(p0, v0), (0.0, periods * T), rtol=scenario.rtol, atol=scenario.atol,
                   method=setup.method, output_dt=output_dt or T / 400, envelope=None)


def _longitudinal(p, v):
    """(u, w, q, Θ, θ, θ̇) of one state."""
    return np.concatenate([[v[0], v[2], v[4], euler_from_quat(p[3:7])[1]], p[7:], v[6:]])


def test_trimmed_orbit_is_periodic_with_the_requested_means(paper_scenario, paper_setup, paper_trim):
    sc, tr = paper_scenario, paper_trim
    assert tr.residual < sc.trim_tolerance
    assert set(tr.parameters) == set(sc.trim_free)
    res = _one_period(sc, paper_setup, tr.p0, tr.v0)
    assert res.completed
    T = sc.period
    assert res.t[-1] == pytest.approx(T, abs=1e-12)
    x0, x1 = _longitudinal(res.p[0], res.v[0]), _longitudinal(res.p[-1], res.v[-1])
    np.testing.assert_allclose(x1, x0, atol=1e-6)
    # the orbit is not trivial: the states move a lot within the period
    assert np.ptp(res.v[:, 4]) > 0.1 and np.ptp(res.theta[:, 0]) > 1.0
    # mean airspeed (trapezoid on a fine grid, independent of the solver's own) and mean climb rate
    speed = np.linalg.norm(res.v[:, :3], axis=1)  # no wind
    assert sc.wind == (0.0, 0.0, 0.0)
    assert trapezoid(speed, res.t) / T == pytest.approx(sc.airspeed, abs=1e-6)
    climb = (res.altitude[-1] - res.altitude[0]) / T
    assert abs(climb - sc.climb_rate) < 1e-6
    assert tr.mean_airspeed == pytest.approx(sc.airspeed, abs=1e-6)
    assert abs(tr.mean_climb_rate - sc.climb_rate) < 1e-6
    assert abs(tr.airspeed_error) < 1e-6 and abs(tr.climb_rate_error) < 1e-6
    # lateral states start at zero: a symmetric orbit
    np.testing.assert_array_equal(tr.v0[[1, 3, 5]], 0.0)
    np.testing.assert_allclose(euler_from_quat(tr.p0[3:7])[[0, 2]], 0.0, atol=1e-15)


def test_floquet_multipliers_basic_facts(paper_scenario, paper_trim):
    sc, tr = paper_scenario, paper_trim
    mu = tr.floquet_multipliers
    n = sc.vehicle.n_joints
    assert mu is not None
    assert len(tr.floquet_states) == 8 + 2 * n
    assert mu.shape == (len(tr.floquet_states),)
    assert np.all(np.isfinite(mu))
    mod = np.abs(mu)
    assert np.all(np.diff(mod) <= 1e-12)  # sorted by decreasing modulus
    # the monodromy matrix is real: complex multipliers come in conjugate pairs
    np.testing.assert_allclose(np.sort_complex(mu), np.sort_complex(np.conj(mu)), atol=1e-8)
    assert tr.stable == bool(np.all(mod < 1.0))
    d = json.loads(json.dumps(tr.to_dict()))
    np.testing.assert_allclose(d["floquet_moduli"], mod)
    assert d["parameters"] == tr.parameters


def test_floquet_joint_modes_match_the_tracking_dynamics(paper_scenario, paper_trim):
    """The joint-error modes of the tracking law give 2n multipliers set by the gains alone.

    With exact partial feedback linearization the joint errors obey ë + k_D ė + k_P e = 0 whatever
    the base does, so the monodromy has the 2n multipliers exp(λ T), λ the roots of
    λ² + k_D λ + k_P = 0. With computed torque at high gains these modes are very fast and their
    multipliers tiny.
    """
    sc, tr = paper_scenario, paper_trim
    n = sc.vehicle.n_joints
    mu = tr.floquet_multipliers
    T = sc.period
    if sc.law == "partial_feedback_linearization":
        kp_, kd_ = sc.gains
        kp = np.broadcast_to(np.asarray(kp_, dtype=float), (n,))
        kd = np.broadcast_to(np.asarray(kd_, dtype=float), (n,))
        lam = np.concatenate([np.roots([1.0, kd[k], kp[k]]) for k in range(n)])
        expected = np.exp(lam * T)
        remaining = list(mu)
        for e in expected:
            i = int(np.argmin([abs(m - e) for m in remaining]))
            # a double root (critical damping) splits by ~sqrt(noise) under finite differences
            assert abs(remaining[i] - e) < 5e-3 * abs(e), (e, remaining[i])
            remaining.pop(i)
    else:
        assert np.sum(np.abs(mu) < 1e-3) >= 2 * n


def test_dominant_longitudinal_multiplier_matches_perturbation_growth(paper_scenario, paper_setup, paper_trim):
    """A small u perturbation grows each period by the dominant longitudinal Floquet multiplier."""
    sc, tr = paper_scenario, paper_trim
    base = _one_period(sc, paper_setup, tr.p0, tr.v0, periods=10, output_dt=sc.period / 4)
    v1 = tr.v0.copy()
    v1[0] += 1e-6
    pert = _one_period(sc, paper_setup, tr.p0, v1, periods=10, output_dt=sc.period / 4)
    assert base.completed and pert.completed
    ends = slice(0, None, 4)  # samples at whole periods
    d = np.array([_longitudinal(a, b)[:4] for a, b in zip(pert.p[ends], pert.v[ends])])
    d -= np.array([_longitudinal(a, b)[:4] for a, b in zip(base.p[ends], base.v[ends])])
    ratio = [(d[k] @ d[k - 1]) / (d[k - 1] @ d[k - 1]) for k in range(6, 11)]
    assert np.ptp(ratio) < 0.02 * abs(np.mean(ratio))  # a single mode dominates
    mu = tr.floquet_multipliers
    nearest = mu[np.argmin(np.abs(mu - np.mean(ratio)))]
    assert abs(nearest - np.mean(ratio)) < 0.01 * abs(nearest), (ratio, mu)
    # symmetry: a longitudinal perturbation leaves the lateral states at zero
    assert np.abs(pert.v[:, [1, 3, 5]]).max() < 1e-10


def test_prescribed_and_exact_tracking_trims_agree(paper_scenario, paper_trim):
    """Stage one (joints imposed) and exact tracking (partial feedback linearization) trim to the same orbit."""
    sc, tr = paper_scenario, paper_trim
    pfl_name = "partial_feedback_linearization"
    pfl = tr if sc.law == pfl_name else trim(sc.replace(law=pfl_name, kp=1e2, kd=2e1), guess=tr.guess, floquet=False)
    tp = trim(sc.replace(law="prescribed"), guess=tr.guess, floquet=False)
    assert tp.floquet_multipliers is None and tp.stable is None
    for k in sc.trim_free:
        assert tp.parameters[k] == pytest.approx(pfl.parameters[k], abs=1e-6)
    np.testing.assert_allclose(tp.v0[:6], pfl.v0[:6], atol=1e-6)
    assert tp.pitch == pytest.approx(pfl.pitch, abs=1e-6)


def test_guess_is_the_cycle_averaged_trim(paper_scenario, paper_trim):
    g = paper_trim.guess
    assert set(g) >= {"pitch", *paper_scenario.trim_free}
    assert abs(g["pitch"]) < 1.0
    # a guess, not the answer: the body oscillation moves the trim away from it
    assert any(abs(g[k] - paper_trim.parameters[k]) > 1e-4 for k in paper_scenario.trim_free)


@pytest.mark.parametrize("change", [dict(climb_rate=20.0), dict(airspeed=0.5)], ids=["climb_20", "airspeed_0.5"])
def test_untrimmable_request_raises_with_best_residual(paper_scenario, paper_trim, change):
    sc = paper_scenario.replace(law="prescribed", trim_max_iterations=1, **change)
    with pytest.raises(TrimError) as info:
        trim(sc, guess=paper_trim.guess, floquet=False)
    exc = info.value
    msg = str(exc)
    assert "no trim found" in msg and sc.name in msg
    m = re.search(r"best residual ([0-9.eE+-]+)", msg)
    assert m is not None, msg
    best = float(m.group(1))
    assert best > sc.trim_tolerance
    assert exc.best["residual"] == pytest.approx(best, rel=1e-3)
    assert set(exc.best["parameters"]) == set(sc.trim_free)
    for k in sc.trim_free:
        assert k in msg


def test_untrimmable_request_with_the_default_law_fails_fast_with_the_best_residual(paper_scenario, paper_trim):
    """Stage 1 failing ends the trim: the scenario's own law is not tried on a hopeless start."""
    sc = paper_scenario.replace(climb_rate=20.0, trim_max_iterations=1)
    assert sc.law != "prescribed"
    with pytest.raises(TrimError) as info:
        trim(sc, guess=paper_trim.guess, floquet=False)
    msg = str(info.value)
    assert "with the joints on their reference" in msg
    best = float(re.search(r"best residual ([0-9.eE+-]+)", msg).group(1))
    # the residual reported is the best one reached, never a diverged last iterate
    assert sc.trim_tolerance < best < 1e3
    assert info.value.best["residual"] == pytest.approx(best, rel=1e-3)


def test_prescribed_law_floquet_states_match_the_monodromy(paper_scenario, paper_trim):
    sc = paper_scenario.replace(law="prescribed")
    tr = trim(sc, guess=paper_trim.guess)
    assert tr.monodromy.shape == (len(tr.floquet_states),) * 2 == (8, 8)
    assert len(tr.floquet_multipliers) == 8
    assert len(tr.dominant_states()) == 8 and set(tr.dominant_states()) <= set(tr.floquet_states)


def test_parallel_stencils_give_the_sequential_trim(paper_scenario, paper_trim):
    """Stencil flights on threads change nothing: the same flows, the same numbers."""
    sc = paper_scenario.replace(law="prescribed")
    one = trim(sc, guess=paper_trim.guess, floquet=False, workers=1)
    two = trim(sc, guess=paper_trim.guess, floquet=False, workers=2)
    assert one.parameters == two.parameters and one.n_evaluations == two.n_evaluations
    np.testing.assert_array_equal(one.v0, two.v0)
    mu1, phi1 = floquet_multipliers(sc, one.parameters, one.p0, one.v0, workers=1)
    mu2, phi2 = floquet_multipliers(sc, one.parameters, one.p0, one.v0, workers=2)
    np.testing.assert_array_equal(phi1, phi2)


def test_trim_result_carries_the_floquet_analysis(paper_scenario, paper_trim):
    tr = paper_trim
    fq = tr.floquet
    np.testing.assert_array_equal(fq.multipliers, tr.floquet_multipliers)
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(tr.monodromy)), np.sort_complex(fq.multipliers),
                               atol=1e-12)
    np.testing.assert_allclose(np.exp(fq.exponents * paper_scenario.period), fq.multipliers, rtol=1e-12)
    assert tr.stable == fq.stable
    # every one-period flight counted: the trim's plus the 2 x 16 of the central-difference monodromy
    assert tr.n_evaluations > 2 * len(tr.floquet_states)


def test_two_line_scenario_trims_the_papers_case(tmp_path, paper_trim):
    from ornithopter.cli import main

    two = tmp_path / "paper.toml"
    two.write_text('[scenario]\nname = "paper"\n', encoding="utf-8")
    assert main(["trim", "--scenario", str(two), "--output", str(tmp_path), "--quiet", "--no-floquet"]) == 0
    d = json.loads((tmp_path / "trim.json").read_text())
    for k, v in paper_trim.parameters.items():
        assert d["parameters"][k] == pytest.approx(v, abs=1e-9)
    assert d["initial_state"]["pitch"] == pytest.approx(paper_trim.pitch, abs=1e-9)
