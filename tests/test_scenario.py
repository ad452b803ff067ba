"""Scenario files: the paper's default, setups with trim parameters applied, and precise errors on bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ornithopter.control import ComputedTorque, PartialFeedbackLinearization, PrescribedMotion
from ornithopter.scenario import (
    DEFAULT_SCENARIO_FILE,
    default_scenario,
    load_scenario,
    loads_scenario,
)
from ornithopter.vehicle import save_vehicle, slow_hawk
from ornithopter.vehicle.errors import InputError

MINIMAL = '[scenario]\nname = "t"\n'


def test_default_scenario_is_the_papers_case():
    sc = default_scenario()
    assert sc.name == "paper_level_flight"
    assert sc.source == str(DEFAULT_SCENARIO_FILE)
    assert sc.vehicle_source == "slow_hawk"
    assert sc.vehicle == slow_hawk()
    assert sc.airspeed == 5.0  # m/s (published initial airspeed)
    assert sc.climb_rate == 0.0  # straight and level
    assert sc.frequency == 4.7  # Hz (published)
    assert sc.period == pytest.approx(1 / 4.7)
    assert sc.hold == {"theta13": -0.3491, "theta23": 0.0}  # published tail setting
    assert sc.aero_model == "quasi_steady"  # the paper's thin-airfoil model
    assert sc.law in ("computed_torque", "partial_feedback_linearization")
    assert sc.trim_enabled and len(sc.trim_free) == 2
    assert sc.duration > 1.0
    stroke = sc.vehicle.stroke
    assert (sc.amplitude, sc.bias) == (stroke.amplitude, stroke.bias)


def test_minimal_scenario_takes_the_documented_defaults():
    sc = loads_scenario(MINIMAL)
    d = default_scenario()
    for k in ("airspeed", "altitude", "climb_rate", "frequency", "amplitude", "bias", "phase", "aero_model",
              "strips", "density", "law", "kp", "kd", "trim_free", "method", "rtol", "atol", "output_dt"):
        assert getattr(sc, k) == getattr(d, k), k
    assert sc.hold == {}
    assert sc.envelope["min_altitude"] == 0.0


def test_setup_builds_the_flight_and_resolves_the_method():
    sc = default_scenario()
    st = sc.setup({})
    veh = sc.vehicle
    th, _, _ = st.reference(0.25 / sc.frequency)  # top of the stroke
    for j in veh.stroke.joints:
        assert th[veh.joint_index(j)] == pytest.approx(sc.bias + sc.amplitude)
    assert th[veh.joint_index("theta13")] == -0.3491
    assert st.reference.period() == pytest.approx(sc.period)
    assert st.aero is not None and st.model.n == veh.n_joints
    laws = {"computed_torque": (ComputedTorque, "LSODA"),
            "partial_feedback_linearization": (PartialFeedbackLinearization, "DOP853"),
            "prescribed": (PrescribedMotion, "DOP853")}
    for law, (cls, method) in laws.items():
        st = sc.replace(law=law, kp=3.0e6, kd=4.0e3).setup()
        assert type(st.controller) is cls
        assert st.method == method
        if cls is not PrescribedMotion:
            assert st.controller.kp == 3.0e6 and st.controller.kd == 4.0e3
    assert sc.replace(method="Radau").setup().method == "Radau"
    assert sc.replace(aero_model="none").setup().aero is None


def test_setup_applies_trim_parameters():
    sc = default_scenario()
    veh = sc.vehicle
    base = sc.setup({})
    st = sc.setup({"wing.incidence": 0.1, "wing.twist_gain": 0.02, "joint.theta13": -0.2, "stroke.amplitude": 0.4,
                   "stroke.bias": 0.1, "aero.wing_lift_scale": 0.9})
    wing_bodies = {b.name for b in veh.bodies[1:] if b.joint.name in veh.stroke.joints}
    changed = 0
    for s0, s1 in zip(base.vehicle.surfaces, st.vehicle.surfaces):
        inc0 = np.array([x.incidence for x in s0.stations])
        inc1 = np.array([x.incidence for x in s1.stations])
        if s0.body in wing_bodies:
            np.testing.assert_allclose(inc1 - inc0, 0.1, atol=1e-15)
            assert s1.twist_gain == 0.02
            changed += 1
        else:
            np.testing.assert_array_equal(inc1, inc0)
            assert s1.twist_gain == s0.twist_gain
    assert changed >= 2
    th, _, _ = st.reference(0.25 / sc.frequency)
    assert th[veh.joint_index("theta13")] == -0.2
    assert th[veh.joint_index("theta11")] == pytest.approx(0.1 + 0.4)
    assert st.aero.params.wing_lift_scale == 0.9
    assert sc.vehicle == slow_hawk()  # the scenario itself is untouched


def test_scenario_file_with_a_relative_vehicle_path(tmp_path):
    save_vehicle(slow_hawk(), tmp_path / "hawk.toml")
    (tmp_path / "s.toml").write_text('[scenario]\nname = "rel"\nvehicle = "hawk.toml"\n', encoding="utf-8")
    sc = load_scenario(tmp_path / "s.toml")
    assert sc.vehicle == slow_hawk()
    assert sc.source == str(tmp_path / "s.toml")


# ---------------------------------------------------------------- bad input

BAD = [
    # (id, TOML appended after the [scenario] name line, key path, value shown, words of the rule)
    ("unknown top table", "[bogus]\na = 1\n", "bogus", "{'a': 1}", "unknown key"),
    ("unknown key", "[flight]\nspeed = 5.0\n", "flight.speed", "5.0", "unknown key"),
    ("bad law", '[control]\nlaw = "pid"\n', "control.law", "'pid'", "unknown control law"),
    ("bad model", '[aero]\nmodel = "vortex_lattice"\n', "aero.model", "'vortex_lattice'", "unknown model"),
    ("bad method", '[integration]\nmethod = "euler"\n', "integration.method", "'euler'", "unknown method"),
    ("negative duration", "duration = -1.0\n", "scenario.duration", "-1.0", "positive"),
    ("NaN airspeed", "[flight]\nairspeed = nan\n", "flight.airspeed", "nan", "finite"),
    ("inf frequency", "[stroke]\nfrequency = inf\n", "stroke.frequency", "inf", "finite"),
    ("string number", '[flight]\naltitude = "high"\n', "flight.altitude", "'high'", "must be a number"),
    ("negative amplitude", "[stroke]\namplitude = -0.1\n", "stroke.amplitude", "-0.1", "non-negative"),
    ("wrong gain count", "[control]\nkp = [1.0, 2.0]\n", "control.kp", "[1.0, 2.0]", "one per joint"),
    ("negative gain", "[control]\nkd = -3.0\n", "control.kd", "-3.0", "positive"),
    ("unknown trim parameter", '[trim]\nfree = ["wing.incidence", "tail.size"]\n', "trim.free[1]", "'tail.size'",
     "unknown trim parameter"),
    ("unknown trim joint", '[trim]\nfree = ["joint.theta99", "wing.incidence"]\n', "trim.free[0]",
     "'joint.theta99'", "unknown joint"),
    ("unknown trim aero parameter", '[trim]\nfree = ["aero.nonsense", "wing.incidence"]\n', "trim.free[0]",
     "'aero.nonsense'", "not a parameter"),
    ("one free parameter", '[trim]\nfree = ["wing.incidence"]\n', "trim.free", "['wing.incidence']",
     "exactly two"),
    ("three free parameters", '[trim]\nfree = ["wing.incidence", "wing.twist_gain", "stroke.bias"]\n', "trim.free",
     "'stroke.bias'", "exactly two"),
    ("repeated free parameter", '[trim]\nfree = ["wing.incidence", "wing.incidence"]\n', "trim.free",
     "'wing.incidence'", "repeat"),
    ("unknown initial parameter", '[trim]\ninitial = { "foo.bar" = 1.0 }\n', "trim.initial.foo.bar", "'foo.bar'",
     "unknown trim parameter"),
    ("zero max_iterations", "[trim]\nmax_iterations = 0\n", "trim.max_iterations", "0", "positive integer"),
    ("unknown held joint", "[joints]\ntheta99 = 0.1\n", "joints.theta99", "0.1", "unknown joint"),
    ("flapping joint held", "[joints]\ntheta11 = 0.1\n", "joints.theta11", "0.1", "flapping joint"),
    ("unknown aero parameter", "[aero.params]\nfoo = 1.0\n", "aero.params.foo", "1.0", "unknown parameter"),
    ("params without model", '[aero]\nmodel = "none"\n[aero.params]\ncd0 = 0.1\n', "aero.params", "{'cd0': 0.1}",
     "no aerodynamic model"),
    ("zero strips", "[aero]\nstrips = 0\n", "aero.strips", "0", "positive integer"),
    ("short wind", "[aero]\nwind = [1.0, 2.0]\n", "aero.wind", "[1.0, 2.0]", "3 finite numbers"),
    ("density and altitude", "[aero]\ndensity = 1.2\naltitude_isa = 100.0\n", "aero.altitude_isa", "100.0",
     "not both"),
    ("output_dt above duration", "duration = 0.5\n[integration]\noutput_dt = 1.0\n", "integration.output_dt", "1.0",
     "must not exceed the duration"),
    ("altitude below ground", "[flight]\naltitude = -5.0\n", "flight.altitude", "-5.0", "min_altitude"),
    ("missing vehicle file", 'vehicle = "no_such_vehicle.toml"\n', "scenario.vehicle", "'no_such_vehicle.toml'",
     "neither a preset"),
]


@pytest.mark.parametrize("extra, key, shown, words", [b[1:] for b in BAD], ids=[b[0] for b in BAD])
def test_bad_scenario_names_file_key_value_and_rule(extra, key, shown, words):
    with pytest.raises(InputError) as info:
        loads_scenario(MINIMAL + extra, file="bad_scenario.toml")
    exc = info.value
    msg = str(exc)
    assert exc.file == "bad_scenario.toml"
    assert exc.key == key
    assert msg.startswith(f"bad_scenario.toml: {key}")
    assert shown in msg, msg
    assert words in msg, msg


def test_missing_name_and_malformed_toml():
    with pytest.raises(InputError) as info:
        loads_scenario("[scenario]\nduration = 1.0\n", file="noname.toml")
    assert info.value.key == "scenario.name" and "required key is missing" in str(info.value)
    assert str(info.value).startswith("noname.toml: scenario.name")
    with pytest.raises(InputError) as info:
        loads_scenario('[scenario\nname = "x"\n', file="broken.toml")
    msg = str(info.value)
    assert info.value.file == "broken.toml" and msg.startswith("broken.toml") and "malformed TOML" in msg
    with pytest.raises(InputError) as info:
        loads_scenario('[flight]\nairspeed = 5.0\n', file="empty.toml")
    assert info.value.key == "scenario"


def test_file_errors_name_the_right_file(tmp_path):
    missing = tmp_path / "nope.toml"
    with pytest.raises(InputError) as info:
        load_scenario(missing)
    assert info.value.file == str(missing) and "cannot read" in str(info.value)
    # a scenario naming a missing vehicle file: the scenario file is named
    sc_file = tmp_path / "s.toml"
    sc_file.write_text('[scenario]\nname = "x"\nvehicle = "ghost.toml"\n', encoding="utf-8")
    with pytest.raises(InputError) as info:
        load_scenario(sc_file)
    assert info.value.file == str(sc_file) and info.value.key == "scenario.vehicle"
    assert "'ghost.toml'" in str(info.value)
    # a scenario naming a broken vehicle file: the vehicle file is named
    (tmp_path / "ghost.toml").write_text("[vehicle]\nname = 'g'\n", encoding="utf-8")
    with pytest.raises(InputError) as info:
        load_scenario(sc_file)
    assert info.value.file is not None and info.value.file.endswith("ghost.toml")


def test_cli_reports_a_bad_scenario_in_one_paragraph(tmp_path, capsys):
    from ornithopter.cli import main

    bad = tmp_path / "bad.toml"
    bad.write_text(MINIMAL + '[control]\nlaw = "pid"\n', encoding="utf-8")
    code = main(["simulate", "--scenario", str(bad), "--output", str(tmp_path / "out"), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2
    assert str(bad) in err and "control.law" in err and "'pid'" in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()


def test_scenario_to_dict_round_trips_the_values():
    sc = default_scenario()
    d = sc.to_dict()
    assert d["name"] == sc.name and d["airspeed"] == sc.airspeed and d["hold"] == dict(sc.hold)
    assert d["trim"]["free"] == list(sc.trim_free)
    assert all(math.isfinite(x) for x in d["wind"])


# ------------------------------------------------------------ vehicle-dependent defaults and checks


def _other_stroke_vehicle():
    import dataclasses

    veh = slow_hawk()
    return dataclasses.replace(veh, name="small_stroke",
                               stroke=dataclasses.replace(veh.stroke, amplitude=0.35, bias=0.05))


def test_replacing_the_vehicle_takes_its_stroke(tmp_path):
    veh = _other_stroke_vehicle()
    sc = default_scenario(vehicle=veh, vehicle_source="small.toml")
    assert (sc.amplitude, sc.bias) == (0.35, 0.05) and sc.vehicle_source == "small.toml"
    ref = sc.setup().reference
    assert ref.amplitude[0] == 0.35 and ref.bias[0] == 0.05
    # the CLI's --vehicle goes the same way
    path = tmp_path / "small.toml"
    save_vehicle(veh, path)
    sc2 = load_scenario(DEFAULT_SCENARIO_FILE, vehicle=veh, vehicle_source=str(path))
    assert (sc2.amplitude, sc2.bias) == (0.35, 0.05)


def test_a_vehicle_without_stroke_is_rejected(tmp_path):
    import dataclasses

    from ornithopter.control import flapping_reference

    veh = dataclasses.replace(slow_hawk(), name="no_stroke", stroke=None)
    with pytest.raises(InputError, match="no \\[stroke\\] table"):
        flapping_reference(veh, frequency=4.7, amplitude=0.5)
    path = tmp_path / "v.toml"
    save_vehicle(veh, path)
    text = f'[scenario]\nname = "t"\nvehicle = "{path}"\n[stroke]\nfrequency = 4.7\namplitude = 0.5\n'
    with pytest.raises(InputError) as info:
        loads_scenario(text, file="s.toml")
    assert "scenario.vehicle" in str(info.value) and "no [stroke] table" in str(info.value)


def test_gains_follow_the_law_unless_given():
    sc = default_scenario()
    assert sc.gains == (PartialFeedbackLinearization.kp, PartialFeedbackLinearization.kd)
    ct = sc.replace(law="computed_torque")
    assert ct.gains == (ComputedTorque.kp, ComputedTorque.kd) == (2.5e6, 3.2e3)
    law = ct.setup().controller
    assert isinstance(law, ComputedTorque) and (law.kp, law.kd) == (2.5e6, 3.2e3)
    assert sc.replace(law="prescribed").gains == (None, None)
    sc3 = loads_scenario(MINIMAL + '[control]\nlaw = "computed_torque"\nkp = 1.0e5\n')
    assert sc3.gains == (1.0e5, ComputedTorque.kd)


@pytest.mark.parametrize("extra, key, words", [
    ('[trim]\nenabled = false\nfree = ["wing.incidence", "wing.twist_gain", "stroke.bias"]\n', "trim.free",
     "at most two"),
    ('[trim]\nfree = ["joint.theta11", "wing.incidence"]\n', "trim.free[0]", "flapping joint"),
    ('[control]\nlaw = "prescribed"\nkp = 5.0\n', "control.kp", "no gains"),
])
def test_more_bad_trim_and_control_settings(extra, key, words):
    with pytest.raises(InputError) as info:
        loads_scenario(MINIMAL + extra, file="bad.toml")
    msg = str(info.value)
    assert msg.startswith("bad.toml: ") and key in msg and words in msg
