"""One flight assembled in one place: one parameter path, one pipeline, one set of metrics, one rule per edge case."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from ornithopter.errors import InputError
from ornithopter.flight import fly, prepare
from ornithopter.metrics import ORBIT_METRICS, extremum, flight_metrics
from ornithopter.scenario import Scenario, default_scenario, load_scenario
from ornithopter.scenario import parameters as registry
from ornithopter.studies import loads_study, run_case, table_columns
from ornithopter.studies.paths import parse_parameter
from ornithopter.sysid.common import check_free, identifiability
from ornithopter.trim import floquet_state_names


# ----------------------------------------------------------------------------- one pipeline
@pytest.mark.slow
def test_a_gust_autopilot_study_flies_what_fly_flies(tmp_path):
    """Case by case, a study of the gust_autopilot scenario gives the summary numbers of fly() on the case."""
    base = load_scenario("gust_autopilot")
    sc_file = tmp_path / "gusty.toml"
    sc_file.write_text('[scenario]\nname = "gusty"\nduration = 2.5\n[autopilot]\nenabled = true\n'
                       '[gust]\nstart_time = 1.0\nduration = 0.5\nvelocity = [0.0, 0.0, -1.0]\n'
                       '[turbulence]\nmodel = "dryden"\nseed = 1\nwind_6m = 0.5\n'
                       '[integration]\noutput_dt = 0.01\n', encoding="utf-8")
    study = loads_study('[study]\nname = "g"\nscenario = "gusty.toml"\ndesign = "full_factorial"\n'
                        '[run]\nanalysis = "flight"\nfloquet = false\n'
                        '[[parameters]]\nname = "aero.wing_drag_scale"\nmode = "scale"\nvalues = [1.0, 1.05]\n',
                        base_dir=tmp_path)
    assert base.autopilot["enabled"] and study.scenario.autopilot["enabled"]
    for case in range(study.n_cases):
        row, _ = run_case(study, case, threads=1)
        assert row["status"] == "completed", row["reason"]
        run = fly(study.case_scenario(case), floquet=False, workers=1)
        assert run.autopilot is not None  # the autopilot flew, in the gusts and turbulence
        s = run.summary()
        for key in ("pitch_amplitude_rad", "altitude_amplitude_m", "heave_acceleration_max_m_s2",
                    "mean_airspeed_m_s", "altitude_deviation_max_m", "airspeed_deviation_max_m_s", "roll_max_rad",
                    "heading_deviation_max_rad", "lateral_state_max"):
            # the study trims each case by continuation from the nominal orbit, fly() from a cold start: the
            # same orbit to the trim's tolerance (1e-8 in the residuals); the two solvers stop at different
            # points within it, which moves these gust-response metrics by up to 2e-6 relative
            assert row[key] == pytest.approx(s[key], rel=1e-5, abs=1e-9), key
    # calm air without the autopilot is another flight: the comparison above can tell them apart
    calm = fly(study.case_scenario(0).replace(autopilot={"enabled": False}, gust={"start_time": None},
                                              turbulence={"model": "none"}), floquet=False, workers=1)
    assert calm.summary()["roll_max_rad"] != pytest.approx(s["roll_max_rad"], rel=1e-3)


def test_a_summary_without_diagnostics_is_the_summary_less_their_keys():
    """What a study row reads: the same metrics, without the plausibility and departure diagnostics."""
    from ornithopter.metrics import DEPARTURE_METRICS

    run = fly(default_scenario().replace(duration=0.5), floquet=False, workers=1)
    lean = run.summary(diagnostics=False)
    assert "plausibility" not in run.__dict__ and "_departure" not in run.__dict__  # neither was computed
    full = run.summary()
    dropped = {"plausibility", *DEPARTURE_METRICS}
    assert set(full) - set(lean) == dropped and dropped <= set(full)
    skip = dropped | {"wall_time_s", "simulation_wall_time_s", "real_time_factor"}
    assert {k: v for k, v in lean.items() if k not in skip} == {k: v for k, v in full.items() if k not in skip}


def test_the_autopilot_needs_partial_feedback_linearization_by_one_rule():
    for law in ("prescribed", "computed_torque"):
        with pytest.raises(InputError, match="the autopilot needs partial_feedback_linearization"):
            Scenario("x", law=law, autopilot={"enabled": True})
    assert Scenario("x", autopilot={"enabled": True}).law == "partial_feedback_linearization"


def test_prepare_applies_parameters_through_the_registry():
    sc = default_scenario().replace(strips=4)
    st = prepare(sc, {"wing.incidence": 0.1, "joint.theta13": -0.3, "aero.wing_lift_scale": 1.2})
    assert st.scenario.hold["theta13"] == -0.3 and st.scenario.aero_params["wing_lift_scale"] == 1.2
    wing = registry.stroke_surfaces(sc.vehicle)[0]
    changed = st.vehicle.surface(wing.name)
    assert changed.stations[0].incidence == pytest.approx(wing.stations[0].incidence + 0.1)
    assert st.reference(0.0)[0][sc.vehicle.joint_index("theta13")] == pytest.approx(-0.3)


# ----------------------------------------------------------------------------- one parameter path
def test_get_and_with_values_agree_for_every_vocabulary():
    sc = default_scenario()
    for name, value in [("flight.airspeed", 5.5), ("stroke.amplitude", 0.6), ("joint.theta13", -0.2),
                        ("aero.wing_lift_scale", 1.3), ("wing.twist_gain", 0.05), ("bodies.fuselage.mass", 0.3),
                        ("surfaces.right_wing.twist_gain", 0.02), ("bodies.fuselage.com[0]", 0.01)]:
        assert registry.get(registry.with_values(sc, {name: value}), name) == pytest.approx(value), name
    # scale multiplies every element the name covers; the tensor stays symmetric
    I0 = np.array(sc.vehicle.body("fuselage").inertia)
    I1 = np.array(registry.with_values(sc, {"bodies.fuselage.inertia": 1.1}, mode="scale")
                  .vehicle.body("fuselage").inertia)
    np.testing.assert_allclose(I1, 1.1 * I0, rtol=1e-15)
    # wing.incidence is an offset: 0 in any scenario, so it is set, never scaled; applying it twice accumulates
    once = registry.with_values(sc, {"wing.incidence": 0.1})
    assert registry.get(once, "wing.incidence") == 0.0
    with pytest.raises(InputError, match="scaling changes nothing"):
        registry.with_values(sc, {"wing.incidence": 2.0}, mode="scale")
    twice = registry.with_values(once, {"wing.incidence": 0.1})
    w = registry.stroke_surfaces(sc.vehicle)[0].name
    assert twice.vehicle.surface(w).stations[0].incidence == pytest.approx(
        sc.vehicle.surface(w).stations[0].incidence + 0.2)
    # wing.twist_gain sets every stroke surface, and nothing else
    tg = registry.with_values(sc, {"wing.twist_gain": 0.07}).vehicle
    strokes = {s.name for s in registry.stroke_surfaces(sc.vehicle)}
    for s0, s1 in zip(sc.vehicle.surfaces, tg.surfaces):
        assert s1.twist_gain == (0.07 if s0.name in strokes else s0.twist_gain)


def test_a_wing_parameter_without_stroke_surfaces_is_refused_by_every_consumer():
    """One rule: no surface on a stroke body -> wing.* refused (it used to change all surfaces in one place)."""
    sc = default_scenario()
    v = sc.vehicle
    wings = {s.name for s in registry.stroke_surfaces(v)}
    tailless = dataclasses.replace(v, surfaces=tuple(s for s in v.surfaces if s.name not in wings))
    rule = "no lifting surface is carried by the stroke bodies"
    with pytest.raises(InputError, match=rule):
        Scenario("x", vehicle=tailless)  # its default trim frees wing.incidence and wing.twist_gain
    sc2 = Scenario("x", vehicle=tailless, trim_free=["aero.wing_lift_scale", "aero.tail_lift_scale"])
    for attempt in (lambda: registry.with_values(sc2, {"wing.incidence": 0.1}),
                    lambda: registry.get(sc2, "wing.twist_gain"),
                    lambda: parse_parameter("wing.twist_gain", "set", sc2),
                    lambda: check_free(sc2, ["wing.incidence"]),
                    lambda: prepare(sc2, {"wing.incidence": 0.1})):
        with pytest.raises(InputError, match=rule):
            attempt()


def test_parameter_rules_are_the_registry_s():
    sc = default_scenario()
    with pytest.raises(InputError, match="flapping joint"):
        registry.with_values(sc, {"joint.theta11": 0.1})
    with pytest.raises(InputError, match="not a parameter of this aerodynamic model"):
        check_free(sc, ["aero.nonexistent"])
    with pytest.raises(InputError, match="mode = 'scale'"):
        parse_parameter("bodies.fuselage.inertia", "set", sc)
    with pytest.raises(InputError, match="free trim parameter"):
        parse_parameter("wing.incidence", "set", sc)
    with pytest.raises(InputError, match=r"vehicle\.bodies\.fuselage\.mass"):
        registry.with_values(sc, {"bodies.fuselage.mass": -1.0})


# ----------------------------------------------------------------------------- one set of metrics
def test_floquet_columns_of_a_study_include_the_lag_states(tmp_path):
    (tmp_path / "w.toml").write_text('[scenario]\nname = "w"\n[aero]\nmodel = "wagner"\nstrips = 4\n',
                                     encoding="utf-8")
    study = loads_study('[study]\nname = "s"\nscenario = "w.toml"\ndesign = "full_factorial"\n'
                        '[run]\nanalysis = "trim"\n'
                        '[[parameters]]\nname = "aero.wing_drag_scale"\nvalues = [1.0, 1.1]\n', base_dir=tmp_path)
    names = floquet_state_names(study.scenario)
    n_lag = sum(n.startswith("lag_") for n in names)
    assert n_lag == prepare(study.scenario, {"wing.incidence": 0.2, "wing.twist_gain": 0.03}).aero.n_states > 0
    cols = [c for c in table_columns(study) if c.startswith("floquet_moduli[")]
    assert len(cols) == len(names) == 16 + n_lag


def test_one_metric_definition_for_a_window_and_for_one_period():
    """A periodic signal sampled over two periods (non-periodic window) and over one (periodic) gives one number."""

    class Result:
        pass

    T, n = 0.2, 50
    tf = np.linspace(0.0, T, 200001)
    exact_speed = np.mean(np.hypot(5.0, 0.9 * np.cos(2 * np.pi * (tf / T - 0.013))))
    for t, periodic in [(np.linspace(0.0, 2 * T, 2 * n + 1), False), (np.linspace(0.0, T, n + 1), True)]:
        r = Result()
        r.t = t
        w = np.cos(2 * np.pi * (t / T - 0.013))
        r.v = np.zeros((t.size, 10))
        r.v[:, 0] = 5.0
        r.v[:, 2] = 0.9 * w
        r.v[:, 4] = 5.6 * np.sin(2 * np.pi * t / T)
        r.p = np.zeros((t.size, 11))
        r.p[:, 3] = 1.0
        r.euler = np.zeros((t.size, 3))
        r.euler[:, 1] = 0.15 * w
        r.altitude = 50.0 + 0.03 * w
        r.acceleration_body = np.zeros((t.size, 3))
        m = flight_metrics(r, periodic=periodic, names=ORBIT_METRICS[:2] + ("pitch_amplitude_rad",
                                                                         "mean_airspeed_m_s"))
        assert m["altitude_amplitude_m"] == pytest.approx(0.03, rel=1e-5)
        assert m["heave_velocity_amplitude_m_s"] == pytest.approx(0.9, rel=1e-5)
        assert m["pitch_amplitude_rad"] == pytest.approx(0.15, rel=1e-5)
        assert m["mean_airspeed_m_s"] == pytest.approx(exact_speed, rel=1e-6)
    # the plain sampled extremum misses by O(dt^2); the refined one by a higher order
    y = np.cos(2 * np.pi * (np.linspace(0.0, 1.0, 21) - 0.02))
    assert abs(y.max() - 1.0) > 5e-3 and abs(extremum(y, periodic=True) - 1.0) < 0.05 * abs(y.max() - 1.0)


def test_one_identifiability_rule_for_an_undefined_correlation():
    out = identifiability(["a", "b"], [1.0, 1.0], [0.01, 0.01], [[1.0, math.nan], [math.nan, 1.0]],
                          at_bound=[None, None])
    assert not out["a"]["identifiable"] and out["a"]["max_abs_correlation"] is None
    ok = identifiability(["a", "b"], [1.0, 1.0], [0.01, 0.01], [[1.0, 0.5], [0.5, 1.0]], at_bound=[None, "upper"])
    assert ok["a"]["identifiable"] and not ok["b"]["identifiable"]
