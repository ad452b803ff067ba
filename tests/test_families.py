"""The trim layer of the orbit families: selection rules, the scenario's shooting problem, search and branch."""

from __future__ import annotations

import numpy as np
import pytest

from ornithopter.errors import InputError
from ornithopter.families import (STATE_NAMES, _Problem, check_continuation, continue_trim, default_bounds,
                                  find_trims, trim_selected)
from ornithopter.scenario import default_scenario, loads_scenario
from ornithopter.trim import select_orbit, trim

ORBITS = [{"power": 2.0, "max_modulus": 1.6, "values": {"pitch": 0.1, "u": 5.0}},
          {"power": 3.0, "max_modulus": 0.9, "values": {"pitch": 0.5, "u": 4.0}},
          {"power": 1.0, "max_modulus": 1.2, "values": {"pitch": 0.3, "u": 4.5}},
          {"power": 2.5, "max_modulus": 0.95, "values": {"pitch": -0.2, "u": 5.5}}]


# ------------------------------------------------------------------------------------------- selection rules

def test_selection_rules_choose_by_their_criterion():
    assert select_orbit(ORBITS, "first") == 0
    assert select_orbit(ORBITS, "min_power") == 2
    # the stable orbits are 1 and 3: the one of less power
    assert select_orbit(ORBITS, "stable") == 3
    assert select_orbit(ORBITS, "nearest", nearest={"pitch": 0.28}) == 2
    # two keys, scaled: u's difference counts per 10 m/s, pitch's per 0.01 rad
    assert select_orbit(ORBITS, "nearest", nearest={"pitch": 0.45, "u": 5.5}, scale={"u": 10.0, "pitch": 0.01}) == 1
    assert select_orbit(ORBITS, "nearest", nearest={"pitch": 0.45, "u": 5.5}, scale={"u": 0.01, "pitch": 10.0}) == 3


def test_stable_rule_without_a_stable_orbit_takes_the_least_unstable():
    unstable = [dict(o, max_modulus=m) for o, m in zip(ORBITS, (1.6, 3.0, 1.2, 1.05))]
    assert select_orbit(unstable, "stable") == 3


@pytest.mark.parametrize("args, match", [(([], "first"), "no orbits"), ((ORBITS, "best"), "unknown selection rule"),
                                         ((ORBITS, "nearest"), "needs values")])
def test_selection_refuses_what_it_cannot_choose_from(args, match):
    with pytest.raises(ValueError, match=match):
        select_orbit(*args)


def test_scenario_select_defaults_to_first_and_checks_its_keys():
    sc = default_scenario()
    assert (sc.trim_select, sc.trim_nearest, sc.trim_starts) == ("first", {}, 32)
    text = '[scenario]\nname = "x"\n[trim]\nselect = "nearest"\nnearest = { pitch = 0.1, "wing.incidence" = 0.2 }\n'
    s = loads_scenario(text)
    assert s.trim_select == "nearest" and s.trim_nearest == {"pitch": 0.1, "wing.incidence": 0.2}
    assert s.to_dict()["trim"]["select"] == "nearest"
    for body, key in (('select = "best"', "trim.select"), ('select = "nearest"', "trim.nearest"),
                      ("nearest = { foo = 1.0 }", "trim.nearest.foo"), ("starts = 0", "trim.starts")):
        with pytest.raises(InputError) as err:
            loads_scenario(f'[scenario]\nname = "x"\n[trim]\n{body}\n')
        assert err.value.key == key


# -------------------------------------------------------------------------------------------- input checks

@pytest.mark.parametrize("parameter, lo, hi, key, rule", [
    ("flight.airsped", 3.0, 8.0, "parameter", "unknown"),
    ("wing.incidence", 0.0, 1.0, "parameter", "free trim parameter"),
    ("flight.airspeed", 8.0, 3.0, "range", "LO < HI"),
    ("flight.airspeed", 5.0, 5.0, "range", "LO < HI"),
    ("flight.airspeed", 6.0, 8.0, "range", "must contain"),
    ("stroke.frequency", 1.0, 4.0, "range", "must contain"),
])
def test_continuation_input_is_checked_before_any_flight(parameter, lo, hi, key, rule):
    with pytest.raises(InputError) as err:
        check_continuation(default_scenario(), parameter, lo, hi)
    assert err.value.key == key and rule in str(err.value)


def test_continuation_refuses_laws_it_does_not_follow():
    sc = default_scenario().replace(law="computed_torque")
    with pytest.raises(InputError) as err:
        check_continuation(sc, "flight.airspeed", 3.0, 8.0)
    assert err.value.key == "control.law"


def test_search_bounds_are_checked():
    sc = default_scenario()
    for bounds, key in (({"v": (0, 1)}, "bounds.v"), ({"q": (1.0, -1.0)}, "bounds.q"), ({"u": "x"}, "bounds.u")):
        with pytest.raises(InputError) as err:
            find_trims(sc, bounds=bounds)
        assert err.value.key == key


# --------------------------------------------------------------------------------- the shooting problem

def test_the_continuation_parameter_reaches_the_flow_map():
    """Airspeed only moves the mean-airspeed target: the same flight, its error shifted by exactly the change."""
    sc = default_scenario()
    prob = _Problem(sc, parameter="flight.airspeed", workers=1)
    x = np.array([5.0, 0.9, 0.6, 0.1])
    p5 = {"wing.incidence": 0.28, "wing.twist_gain": 0.035, "flight.airspeed": 5.0}
    p6 = dict(p5, **{"flight.airspeed": 6.0})
    (x5, r5), (x6, r6) = prob.batch([(x, p5), (x, p6)])
    np.testing.assert_array_equal(x5, x6)
    e5, e6 = prob.extra(x, x5, p5, r5), prob.extra(x, x6, p6, r6)
    assert e5[0] - e6[0] == pytest.approx(1.0, abs=1e-12) and e5[1] == e6[1]
    # a frequency changes the period: another flight
    pf = _Problem(sc, parameter="stroke.frequency", workers=1)
    xa, _ = pf(x, {**p5, "stroke.frequency": 4.7})
    xb, _ = pf(x, {**p5, "stroke.frequency": 5.0})
    assert np.max(np.abs(xa - xb)) > 1e-3
    np.testing.assert_allclose(xa, x5, rtol=0, atol=1e-12)


def test_flights_across_parameter_values_equal_fresh_ones_and_a_repeat_is_not_flown():
    """Setups derived across continuation values fly the same flight as a fresh scenario's; a repeat is kept."""
    from ornithopter.scenario.parameters import with_values
    from ornithopter.trim import FlightFlow, PeriodicShooting, joints_on_reference

    sc = default_scenario()
    prob = _Problem(sc, parameter="stroke.frequency", workers=1)
    x = np.array([5.0, 0.9, 0.6, 0.1])
    p = {"wing.incidence": 0.28, "wing.twist_gain": 0.035}
    outs = prob.batch([(x, {**p, "stroke.frequency": f}) for f in (4.7, 5.0)])   # 5.0's setup derived from 4.7's
    assert prob.n_evaluations == 2
    fresh = PeriodicShooting(FlightFlow(joints_on_reference(with_values(sc, {"stroke.frequency": 5.0})), workers=1),
                             joints=False)
    xf, _ = fresh(x, p)
    np.testing.assert_array_equal(outs[1][0], xf)
    again = prob.batch([(x.copy(), {**p, "stroke.frequency": 5.0}), (x + 1e-9, {**p, "stroke.frequency": 5.0})])
    assert prob.n_evaluations == 3 and again[0][0] is outs[1][0]
    assert np.max(np.abs(again[1][0] - xf)) > 0


def test_default_bounds_hold_the_paper_trim():
    sc = default_scenario()
    box = default_bounds(sc)
    assert set(box) == {*STATE_NAMES, *sc.trim_free}
    # the paper orbit (docs/flight.md): u 5.015, w 0.947, q 0.610, pitch 0.097, incidence 0.2835, gain 0.0353
    for k, v in {"u": 5.015, "w": 0.947, "q": 0.610, "pitch": 0.097, "wing.incidence": 0.2835,
                 "wing.twist_gain": 0.0353}.items():
        assert box[k][0] < v < box[k][1], k


# ------------------------------------------------------------------------------------- search and branch

@pytest.fixture(scope="module")
def paper_search():
    """A search of the paper scenario in a box around its two orbits (deflation finds the second)."""
    sc = default_scenario()
    return find_trims(sc, starts=2, seed=1, bounds={"u": (4.5, 5.3), "w": (0.0, 1.5), "q": (-1.0, 4.5),
                                                    "pitch": (-0.2, 0.3), "wing.incidence": (0.1, 0.4),
                                                    "wing.twist_gain": (0.0, 0.09)})


@pytest.mark.slow
def test_search_finds_the_cold_trim_and_another_orbit(paper_search):
    sc = paper_search.scenario
    cold = trim(sc, floquet=False)
    orbits = paper_search.orbits
    assert len(orbits) >= 2
    powers = [o.power for o in orbits]
    assert powers == sorted(powers)
    # one of them is the cold trim
    d = [max(abs(o.trim.parameters[k] - cold.parameters[k]) for k in sc.trim_free) + abs(o.trim.pitch - cold.pitch)
         for o in orbits]
    assert min(d) < 1e-6
    # distinct, periodic, and each a trim of its own (full multipliers, residual within the tolerance)
    zs = np.array([[*o.state.values(), *o.trim.parameters.values()] for o in orbits])
    assert np.min(np.abs(zs[0] - zs[1])) >= 0 and np.max(np.abs(zs[0] - zs[1])) > 1e-2
    for o in orbits:
        assert o.trim.residual <= sc.trim_tolerance
        assert o.trim.floquet_multipliers is not None and len(o.trim.floquet_multipliers) == 16
        assert abs(o.trim.mean_airspeed - sc.airspeed) < 1e-7
        # the longitudinal multipliers of the shooting Jacobian are among the full ones
        full = o.trim.floquet_multipliers
        for mu in o.longitudinal_multipliers:
            assert np.min(np.abs(full - mu)) < 2e-2 * max(1.0, abs(mu))
        assert set(o.metrics) == {"altitude_amplitude_m", "heave_velocity_amplitude_m_s",
                                  "heave_acceleration_max_m_s2", "pitch_amplitude_rad", "pitch_rate_max_rad_s"}
    assert sum(o.hits for o in orbits) <= paper_search.n_starts
    frame = paper_search.to_pandas()
    assert list(frame["mean_joint_power_W"]) == powers


@pytest.mark.slow
def test_selection_on_the_search(paper_search):
    low = paper_search.select("min_power")
    assert low.selection == {"rule": "min_power", "orbits_found": len(paper_search), "index": 0}
    assert low.parameters == paper_search.orbits[0].trim.parameters
    far = paper_search.orbits[-1]
    near = paper_search.select("nearest", nearest={"pitch": far.state["pitch"], "q": far.state["q"]})
    assert near.parameters == far.trim.parameters


def test_trim_selected_first_is_the_plain_trim(monkeypatch):
    import ornithopter.families as fam

    calls = []
    monkeypatch.setattr(fam, "trim", lambda sc, **kw: calls.append(kw) or "plain")
    monkeypatch.setattr(fam, "find_trims", lambda *a, **k: pytest.fail("no search for first"))
    assert trim_selected(default_scenario()) == "plain" and len(calls) == 1


@pytest.mark.slow
def test_a_short_airspeed_branch_ends_on_the_cold_trims():
    """The branch's end points are the orbits a cold trim finds at those airspeeds."""
    sc = default_scenario()
    branch = continue_trim(sc, "flight.airspeed", 4.9, 5.004, max_points=8, step=1.0, switch=False, floquet=False)
    frame = branch.to_pandas()
    assert branch.complete, branch.stop_reason
    lam = frame["flight.airspeed"].to_numpy()
    assert lam[0] == pytest.approx(4.9, abs=1e-9) and lam[-1] == pytest.approx(5.004, abs=1e-9)
    assert np.all(np.diff(lam) > 0)
    assert list(frame["point_type"]).count("start") == 1
    for end in (0, -1):
        cold = trim(sc.replace(airspeed=float(lam[end])), floquet=False)
        for k in sc.trim_free:
            assert frame[k].iloc[end] == pytest.approx(cold.parameters[k], abs=1e-6)
        assert frame["pitch"].iloc[end] == pytest.approx(cold.pitch, abs=1e-6)
    assert np.all(np.isfinite(frame["mean_joint_power_W"]))


@pytest.mark.slow
def test_a_located_period_doubling_has_a_full_multiplier_at_minus_one():
    """The shooting Jacobian's (longitudinal) multiplier at -1 is one of the orbit's full Floquet multipliers."""
    sc = default_scenario()
    branch = continue_trim(sc, "flight.airspeed", 4.95, 5.0, max_points=8, switch=False)
    pd = [b for b in branch.bifurcations if b["type"] == "period_doubling"]
    assert len(pd) == 1, branch.bifurcations
    assert pd[0]["parameter_value"] == pytest.approx(4.98855, abs=1e-4)
    assert abs(complex(*pd[0]["multiplier"]) + 1.0) < 1e-2
    full = np.array([complex(re, im) for re, im in pd[0]["floquet_multipliers"]])
    assert full.size == 16 and np.min(np.abs(full + 1.0)) < 2e-2
    # stability changes there: the multiplier's modulus passes 1 between the points either side
    frame = branch.to_pandas()
    k = int(np.flatnonzero(frame["point_type"].to_numpy() == "period_doubling")[0])
    assert frame["leg"].iloc[k] == "down" and branch.stop_reason.startswith("down: max_points")
    assert (frame["max_abs_multiplier"].iloc[k - 1] - 1.0) * (frame["max_abs_multiplier"].iloc[k + 1] - 1.0) < 0
