"""Monte Carlo cases trimmed by continuation from the nominal orbit, and the Floquet multipliers by blocks."""

from __future__ import annotations

import dataclasses
import functools

import numpy as np
import pytest

from ornithopter.studies import load_study, run_case
from ornithopter.trim import (LOOSE_RTOL, N_OUT, FlightFlow, TrimError, _block_monodromy, _floquet,
                             continuation_start, floquet_multipliers, trim)
from ornithopter.layout import FloquetChart


@pytest.fixture(scope="module")
def study():
    return load_study("paper_monte_carlo")


@pytest.fixture(scope="module")
def nominal(study):
    """The nominal orbit as a study's cases start from it: its multipliers by blocks, a central Jacobian."""
    sc = study.scenario
    return continuation_start(sc, trim(sc, floquet="blocks", workers=2), workers=2)


@pytest.fixture(scope="module")
def case_trims(study, nominal):
    """Case 1 (fuselage mass +1.5 %, inertia +3.4 %, right wing inertia +2.4 %, wing lift +1.1 %, drag -4.7 %):
    by continuation from the nominal orbit (Floquet multipliers by blocks) and from a cold start (full matrix)."""
    sc = study.case_scenario(1)
    warm = trim(sc, floquet="blocks", start=nominal, fallback=False, workers=2)
    cold = trim(sc, floquet=True, workers=2)
    return sc, warm, cold


def test_continuation_start_gives_the_shooting_jacobian_at_the_orbit(study, nominal):
    J = nominal.jacobian
    assert J.shape == (6, 6) and np.all(np.isfinite(J))
    # periodicity rows: ∂(x(T) − x(0))/∂x0 = Φ_long − I, whose eigenvalues + 1 are the longitudinal multipliers
    # of the orbit (the cold trim's full monodromy of the same orbit, in its u, w, q, Θ rows and columns)
    sc = study.scenario
    mult, phi = floquet_multipliers(sc, nominal.parameters, nominal.p0, nominal.v0, workers=2)
    lon = [0, 2, 4, 7]  # u, w, q, pitch in the monodromy's chart
    np.testing.assert_allclose(J[:4, :4] + np.eye(4), phi[np.ix_(lon, lon)], atol=2e-4)


def test_warm_started_case_is_the_cold_trimmed_orbit(case_trims):
    sc, warm, cold = case_trims
    assert warm.continued and not cold.continued
    assert warm.residual < sc.trim_tolerance and cold.residual < sc.trim_tolerance
    for name in sc.trim_free:  # the same orbit to the trim's tolerance (residual 1e-8, condition number ~1e4)
        assert warm.parameters[name] == pytest.approx(cold.parameters[name], abs=1e-6)
    np.testing.assert_allclose(warm.v0, cold.v0, atol=1e-6)
    np.testing.assert_allclose(warm.p0, cold.p0, atol=1e-6)
    assert warm.n_evaluations < cold.n_evaluations


def test_block_floquet_multipliers_equal_the_full_finite_difference_ones(case_trims):
    sc, warm, cold = case_trims
    names = cold.floquet_states
    assert warm.floquet_states == names
    nb = 8
    # the premise: perturbed body states leave the joints on their reference (partial feedback linearization)
    assert np.abs(cold.monodromy[nb:, :nb]).max() < 1e-8
    known = ~np.isnan(warm.monodromy)
    assert np.isnan(warm.monodromy[:nb, nb:]).all() and known[:, :nb].all()
    # the joints' blocks are linear in their perturbation (no truncation error): the full matrix's entries
    joints = known.copy()
    joints[:, :nb] = False
    np.testing.assert_allclose(warm.monodromy[joints], cold.monodromy[joints], atol=1e-6)
    # the body columns by forward differences of step 1e-5: their truncation error (≈ 1e-3 in the entries of
    # the case's strongly nonlinear flow map, against 2e-4 for the full matrix's central differences)
    np.testing.assert_allclose(warm.monodromy[:, :nb], cold.monodromy[:, :nb], atol=3e-3)
    # the multipliers: the forward differences' error in the moduli is at most 1.6e-4 over the first 8 cases of
    # the study (benchmarks/results/floquet_check_i22m.json), that of the central ones 5e-5
    a = np.sort(np.abs(warm.floquet_multipliers))
    b = np.sort(np.abs(cold.floquet_multipliers))
    np.testing.assert_allclose(a, b, atol=3e-4)
    assert warm.stable == cold.stable
    assert not np.allclose(a, b, atol=1e-9, rtol=0.0)  # not the same computation


def test_a_case_takes_the_nominal_orbits_joint_blocks_over(study, nominal, case_trims):
    """The joints' 2 x 2 blocks depend only on the law, its gains and the period (each joint's tracking error
    follows e'' = -K_D e' - K_P e): the case's own differences of them equal the nominal orbit's to noise, and
    the warm case, which took the nominal's over, flew 2 flights fewer for its multipliers."""
    sc, warm, cold = case_trims
    nb = 8
    assert nominal.joint_blocks_key is not None and warm.joint_blocks_key == nominal.joint_blocks_key
    np.testing.assert_array_equal(warm.monodromy[nb:, nb:], nominal.monodromy[nb:, nb:])
    flow = FlightFlow(sc, workers=2)
    _, own, flights = _floquet(flow, warm.parameters, warm.p0, warm.v0, blocks=True)
    assert flights == 11
    np.testing.assert_allclose(own[nb:, nb:], nominal.monodromy[nb:, nb:], atol=1e-8)
    np.testing.assert_allclose(own[:, :nb], warm.monodromy[:, :nb], atol=1e-5)
    # and the linear system's own flow over one period, expm([[0, 1], [-K_P, -K_D]] T), for every joint
    from scipy.linalg import expm

    kp, kd = sc.gains
    n = len(sc.vehicle.joint_names)
    block = expm(np.array([[0.0, 1.0], [-kp, -kd]]) * sc.period)
    for k in range(n):
        idx = [nb + k, nb + n + k]
        np.testing.assert_allclose(nominal.monodromy[np.ix_(idx, idx)], block, atol=1e-8)
    _, _, flights = _floquet(flow, warm.parameters, warm.p0, warm.v0, blocks=True,
                             joint_block=nominal.monodromy[nb:, nb:])
    assert flights == 9  # 8 body states and the base flight


def test_joint_blocks_are_not_taken_from_another_law_or_gains(study, nominal):
    sc = study.case_scenario(1)
    other = sc.replace(kp=2.0 * sc.gains[0])
    tr = trim(other, floquet="blocks", start=nominal, fallback=False, workers=2)
    nb = 8
    assert tr.joint_blocks_key != nominal.joint_blocks_key and tr.joint_blocks_key is not None
    assert np.abs(tr.monodromy[nb:, nb:] - nominal.monodromy[nb:, nb:]).max() > 1e-2
    assert trim(sc, floquet=True, start=nominal, fallback=False, workers=2).joint_blocks_key is None  # full matrix


def test_block_multipliers_start_from_the_trims_own_last_flight(study, case_trims):
    """The forward differences' base is the final stage's flight of the trim: the same as flying it again.

    To integration noise: the flight flown again starts from the state through the chart (its last bits
    may differ, and the step-size control then takes other steps), ~1e-11 in the final state, 1e-6 in
    the entries after division by the step 1e-5.
    """
    sc, warm, _ = case_trims
    flow = FlightFlow(sc, workers=2)
    fq, phi, flights = _floquet(flow, warm.parameters, warm.p0, warm.v0, blocks=True)
    assert flights == 11  # 8 body states, all joint angles, all joint rates, and the base flight
    known = ~np.isnan(warm.monodromy)
    np.testing.assert_array_equal(known, ~np.isnan(phi))
    np.testing.assert_allclose(phi[known], warm.monodromy[known], atol=1e-5)
    # the moduli to 2e-5: the pairs of nearly double multipliers at 0.1191 split by the square root of the noise
    a, b = np.sort(np.abs(fq.multipliers)), np.sort(np.abs(warm.floquet_multipliers))
    np.testing.assert_allclose(a, b, atol=2e-5)
    far = np.abs(b - 0.1191) > 1e-3
    np.testing.assert_allclose(a[far], b[far], atol=3e-6)


def test_forward_blocks_of_a_linear_map_are_exact():
    chart = FloquetChart(2, joints=True)
    m = chart.size
    rng = np.random.default_rng(3)
    phi = rng.normal(size=(m, m)) * 0.3
    phi[8:, :8] = 0.0
    th, thd = chart.theta, chart.theta_dot
    for a in range(chart.n):
        for b in range(chart.n):
            if a != b:
                for i in (th.start + a, thd.start + a):
                    for j in (th.start + b, thd.start + b):
                        phi[i, j] = 0.0
    offset = rng.normal(size=m)
    flown = []

    def batch(points):
        flown.append(len(points))
        return [offset + phi @ dx for dx, _ in points]

    for base in (None, offset):
        flown.clear()
        full, known = _block_monodromy(batch, chart, 1e-5, scheme="forward", base=base, joint_step=3e-4)
        assert flown == [10 if base is not None else 11]
        np.testing.assert_allclose(known[:, :8], phi[:, :8], atol=1e-9)
        np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(known)), np.sort_complex(np.linalg.eigvals(phi)),
                                   atol=1e-8)
    with pytest.raises(ValueError, match="scheme"):
        _block_monodromy(batch, chart, 1e-5, scheme="backward")


def test_block_monodromy_declines_when_the_joints_see_the_body():
    chart = FloquetChart(2, joints=True)
    m = chart.size
    rng = np.random.default_rng(1)
    for coupled in (False, True):
        phi = rng.normal(size=(m, m)) * 0.3
        phi[8:, :8] = 0.0
        th, thd = chart.theta, chart.theta_dot
        for a in range(chart.n):  # each joint's own 2 x 2 block, nothing between joints
            for b in range(chart.n):
                if a != b:
                    for i in (th.start + a, thd.start + a):
                        for j in (th.start + b, thd.start + b):
                            phi[i, j] = 0.0
        if coupled:
            phi[8, 0] = 0.1

        def batch(points, _phi=phi):
            return [_phi @ dx for dx, _ in points]

        out = _block_monodromy(batch, chart, 1e-3)
        if coupled:
            assert out is None
        else:
            full, known = out
            np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(known)),
                                       np.sort_complex(np.linalg.eigvals(phi)), atol=1e-10)
            assert np.isnan(full[:8, 8:]).all()


def test_a_study_case_records_its_continuation(study):
    small = dataclasses.replace(study, values=study.values[:2], seeds=study.seeds[:2], analysis="trim")
    row, _ = run_case(small, 1)
    assert row["status"] == "completed"
    assert row["trim.cold_start"] is False
    assert row["trim.n_evaluations"] < 40  # a cold trim and the full monodromy take about 57


def test_continuation_flies_its_far_steps_at_the_loose_tolerance(study, nominal, monkeypatch):
    """Far from the orbit the flights run at LOOSE_RTOL; once near, at the scenario's tolerance, which alone
    decides convergence (the orbit itself is the cold trim's: test_warm_started_case_is_the_cold_trimmed_orbit)."""
    calls = []
    run_many = FlightFlow.run_many

    def spy(self, flights, *, n_out=N_OUT, rtol=None):
        calls.append(rtol)
        return run_many(self, flights, n_out=n_out, rtol=rtol)

    monkeypatch.setattr(FlightFlow, "run_many", spy)
    sc = study.case_scenario(1)
    tr = trim(sc, floquet=False, start=nominal, fallback=False, workers=2)
    assert tr.continued and tr.residual < sc.trim_tolerance
    assert calls[0] == LOOSE_RTOL and calls[-1] is None
    first_tight = calls.index(None)
    assert first_tight >= 2 and all(c is None for c in calls[first_tight:])


@pytest.mark.slow
def test_a_case_where_the_continuation_and_the_homotopy_fail_falls_back_to_the_cold_trim(study, nominal):
    """Case 23: the continuation's residual grows more than tenfold on a step, and the homotopy from the nominal
    values stops a quarter of the way (the branch through the nominal orbit turns back there): the case is
    trimmed from a cold start, and the row records the cold start."""
    sc = study.case_scenario(23)
    path = functools.partial(study.case_scenario_at, 23)
    warm = trim(sc, floquet=False, start=nominal, path=path, workers=2)
    cold = trim(sc, floquet=False, workers=2)
    assert not warm.continued and not cold.continued and warm.homotopy_steps == 0
    with pytest.raises(TrimError, match="homotopy from the nearby orbit's scenario stopped"):
        trim(sc, floquet=False, start=nominal, path=path, fallback=False, workers=2)
    for name in sc.trim_free:
        assert warm.parameters[name] == pytest.approx(cold.parameters[name], abs=1e-9)
    np.testing.assert_allclose(warm.v0, cold.v0, atol=1e-8)


def test_case_scenario_at_runs_from_the_nominal_scenario_to_the_case(study):
    case = study.case_scenario(14)
    assert repr(study.case_scenario_at(14, 1.0).vehicle) == repr(case.vehicle)
    assert study.case_scenario_at(14, 1.0).to_dict() == case.to_dict()
    assert repr(study.case_scenario_at(14, 0.0).vehicle) == repr(study.scenario.vehicle)
    mass = study.scenario.vehicle.body("fuselage").mass
    quarter = study.case_scenario_at(14, 0.25).vehicle.body("fuselage").mass
    assert quarter == pytest.approx(mass * (1.0 + 0.25 * (study.values[14, 0] - 1.0)), rel=1e-14)


@pytest.fixture(scope="module")
def homotopy_case(study, nominal):
    """Case 14, where the continuation straight from the nominal orbit diverges: by the homotopy and cold."""
    sc = study.case_scenario(14)
    path = functools.partial(study.case_scenario_at, 14)
    warm = trim(sc, floquet=False, start=nominal, fallback=False, path=path, workers=2)
    cold = trim(sc, floquet=False, workers=2)
    return sc, warm, cold


def test_a_diverging_continuation_is_finished_by_the_homotopy_on_the_cold_trims_orbit(study, nominal,
                                                                                      homotopy_case):
    sc, warm, cold = homotopy_case
    with pytest.raises(TrimError, match="continuation from the nearby orbit stopped"):
        trim(sc, floquet=False, start=nominal, fallback=False, workers=2)  # without the homotopy
    assert warm.continued and warm.homotopy_steps >= 2 and not cold.continued and cold.homotopy_steps == 0
    assert warm.residual < sc.trim_tolerance
    for name in sc.trim_free:  # the same orbit to the trim's tolerance (residual 1e-8, condition number ~1e4)
        assert warm.parameters[name] == pytest.approx(cold.parameters[name], abs=1e-6)
    np.testing.assert_allclose(warm.v0, cold.v0, atol=1e-6)
    np.testing.assert_allclose(warm.p0, cold.p0, atol=1e-6)
    assert warm.n_evaluations < cold.n_evaluations


def test_case_18_stays_on_the_nominal_orbits_branch(study, nominal):
    """Case 18: the orbit family folds near this case (orbits of twist gains 0.0441, 0.0500 and 0.0528 lie close
    by). The cold trim reaches 0.0500; the continuation from the nominal orbit (its rejected steps keep it from
    diverging) and the homotopy from the nominal values (the way it took before the rejections) both reach 0.0441,
    on the branch through the nominal orbit."""
    sc = study.case_scenario(18)
    tr = trim(sc, floquet=False, start=nominal, fallback=False, path=functools.partial(study.case_scenario_at, 18),
              workers=2)
    assert tr.continued and tr.residual < sc.trim_tolerance
    assert tr.parameters["wing.twist_gain"] == pytest.approx(0.0441, abs=2e-4)
    cold = trim(sc, floquet=False, workers=2)
    assert cold.parameters["wing.twist_gain"] == pytest.approx(0.0500, abs=2e-4)


def test_a_study_case_records_its_homotopy(study):
    small = dataclasses.replace(study, values=study.values[:15], seeds=study.seeds[:15], analysis="trim")
    row, _ = run_case(small, 14)
    assert row["status"] == "completed"
    assert row["trim.cold_start"] is False and row["trim.homotopy_steps"] >= 2
    assert row["trim.wing.twist_gain"] == pytest.approx(0.030333, abs=1e-5)  # the cold trim's orbit
    row, _ = run_case(small, 1)
    assert row["trim.cold_start"] is False and row["trim.homotopy_steps"] == 0

