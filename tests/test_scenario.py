"""Scenario files: the paper's default, setups with trim parameters applied, and precise errors on bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ornithopter.control import ComputedTorque, PartialFeedbackLinearization, PrescribedMotion
from ornithopter.scenario import (
    DEFAULT_SCENARIO_FILE,
    TRIM_PARAMETERS,
    Scenario,
    default_scenario,
    load_scenario,
    loads_scenario,
    packaged_scenarios,
    trim_parameter,
)
from ornithopter.vehicle import save_vehicle, slow_hawk
from ornithopter.errors import InputError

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


def test_two_line_scenario_flies_the_papers_case():
    """Defaults live in the schema alone: a file naming only the scenario, and Python, fly the paper's case."""
    paper = default_scenario()
    two_lines = loads_scenario('[scenario]\nname = "paper_level_flight"\n')
    assert two_lines == paper
    assert Scenario("paper_level_flight") == paper
    assert loads_scenario(MINIMAL) == paper.replace(name="t")
    # the values that used to differ between the file and the code's defaults
    assert two_lines.hold == {"theta13": -0.3491, "theta23": 0.0}
    assert two_lines.aero_params == {"lift_slope": "thin_airfoil", "stall_angle": 0.5}
    assert two_lines.trim_tolerance == 1e-8
    assert (two_lines.amplitude, two_lines.bias) == (0.6, 0.3)  # the vehicle's stroke
    assert two_lines.envelope == {"max_speed": 30.0, "max_pitch": math.radians(85.0), "max_roll": math.radians(90.0),
                                  "min_altitude": 0.0}
    # and they build the same flight
    a, b = two_lines.setup({"wing.incidence": 0.28}), paper.setup({"wing.incidence": 0.28})
    assert a.aero.params == b.aero.params and a.vehicle == b.vehicle and a.method == b.method
    for t in (0.0, 0.05, 0.13):
        np.testing.assert_array_equal(a.reference(t)[0], b.reference(t)[0])


def test_python_and_file_scenarios_agree_key_by_key():
    text = MINIMAL + ("[flight]\nairspeed = 6.0\nclimb_rate = 0.5\n[stroke]\namplitude = 0.5\n"
                      "[joints]\ntheta23 = 0.1\n[aero]\nmodel = \"wagner\"\n[aero.params]\ncd0 = 0.03\n"
                      "[control]\nlaw = \"computed_torque\"\nkp = [1.0, 2.0, 3.0, 4.0]\n[envelope]\nmax_speed = 20.0\n")
    from_file = loads_scenario(text)
    from_python = Scenario("t", airspeed=6.0, climb_rate=0.5, amplitude=0.5, hold={"theta23": 0.1}, aero_model="wagner",
                           aero_params={"cd0": 0.03}, law="computed_torque", kp=(1.0, 2.0, 3.0, 4.0),
                           envelope={"max_speed": 20.0})
    assert from_file == from_python
    # tables add to the defaults key by key
    assert from_file.hold == {"theta13": -0.3491, "theta23": 0.1}
    assert from_file.aero_params == {"lift_slope": "thin_airfoil", "stall_angle": 0.5, "cd0": 0.03}
    assert from_file.envelope["max_speed"] == 20.0 and from_file.envelope["min_altitude"] == 0.0
    assert from_file.kp == (1.0, 2.0, 3.0, 4.0) and from_file.gains[1] == ComputedTorque.kd
    # another model takes the paper's parameters it has, its own defaults for the rest
    dl = Scenario("d", aero_model="delaurier")
    assert dl.aero_params == {"lift_slope": "thin_airfoil", "stall_angle": 0.5}
    assert dl.aero_parameters.suction_efficiency == 0.98
    assert Scenario("n", aero_model="none").aero_params == {}


def test_replace_checks_again_and_follows_a_new_vehicle():
    import dataclasses

    sc = default_scenario()
    with pytest.raises(InputError) as info:
        sc.replace(airspeed=-2.0)
    assert info.value.key == "flight.airspeed" and "positive" in str(info.value)
    with pytest.raises(InputError, match="prescribed motion has no gains"):
        sc.replace(law="computed_torque", kp=5.0).replace(law="prescribed")
    assert sc.replace(law="computed_torque", kp=5.0).replace(law="prescribed", kp=None).gains == (None, None)
    veh = slow_hawk()
    small = dataclasses.replace(veh, name="small", stroke=dataclasses.replace(veh.stroke, amplitude=0.35, bias=0.05))
    other = sc.replace(vehicle=small)
    assert (other.amplitude, other.bias) == (0.35, 0.05) and other.vehicle_source == "small"
    # an explicit value stays explicit
    assert sc.replace(amplitude=0.4).replace(vehicle=small).amplitude == 0.4
    with pytest.raises(TypeError, match="no argument"):
        sc.replace(speed=3.0)


@pytest.mark.parametrize("kwargs, key, words", [
    (dict(airspeed=float("nan")), "flight.airspeed", "finite"),
    (dict(law="pid"), "control.law", "unknown control law"),
    (dict(strips=2.5), "aero.strips", "positive integer"),
    (dict(trim_enabled=1), "trim.enabled", "true or false"),
    (dict(duration="long"), "scenario.duration", "must be a number"),
    (dict(kp=(1.0, 2.0)), "control.kp", "one per joint"),
    (dict(kd=(1.0, -2.0, 3.0, 4.0)), "control.kd[1]", "positive"),
    (dict(hold={"theta11": 0.2}), "joints.theta11", "flapping joint"),
    (dict(trim_free=("wing.incidence", "tail.size")), "trim.free[1]", "unknown trim parameter"),
])
def test_python_scenarios_break_the_same_rules_as_files(kwargs, key, words):
    with pytest.raises(InputError) as info:
        Scenario("bad", **kwargs)
    assert info.value.key == key and info.value.file is None
    assert words in str(info.value) and str(info.value).startswith(key)


def test_the_schema_is_strict_about_types():
    for extra, key, words in [("[flight]\nairspeed = true\n", "flight.airspeed", "must be a number"),
                              ('[aero]\nwind = "north"\n', "aero.wind", "3 finite numbers"),
                              ("flight = 3\n", "flight", "must be a table"),
                              ("[trim]\nfree = \"wing.incidence\"\n", "trim.free", "list of trim parameter names"),
                              ("[joints]\ntheta13 = \"up\"\n", "joints.theta13", "must be a number")]:
        with pytest.raises(InputError) as info:
            loads_scenario(MINIMAL + extra if not extra.startswith("flight") else extra + MINIMAL, file="s.toml")
        assert info.value.key == key, (extra, info.value)
        assert words in str(info.value)
    # integers are numbers
    assert loads_scenario(MINIMAL + "[flight]\nairspeed = 6\n").airspeed == 6.0


def test_packaged_scenarios_load_by_name():
    assert "paper_level_flight" in packaged_scenarios()
    assert load_scenario("paper_level_flight") == default_scenario()
    with pytest.raises(InputError, match="packaged scenarios"):
        load_scenario("no_such_scenario")


def test_trim_parameter_registry():
    assert [p.pattern for p in TRIM_PARAMETERS][:2] == ["wing.incidence", "wing.twist_gain"]
    assert trim_parameter("joint.theta13").pattern == "joint.<name>"
    assert trim_parameter("aero.cd0").pattern == "aero.<parameter>"
    for bad in ("joint.", "wing", "tail.size"):
        with pytest.raises(KeyError):
            trim_parameter(bad)
    from ornithopter.trim import start_parameters

    sc = default_scenario().replace(trim_free=("joint.theta13", "aero.cd0"), trim_initial={})
    assert start_parameters(sc) == {"joint.theta13": -0.3491, "aero.cd0": 0.02} == sc.trim_initial
    assert start_parameters(default_scenario()) == {"wing.incidence": 0.2, "wing.twist_gain": 0.03}
    assert start_parameters(sc, {"aero.cd0": 0.05})["aero.cd0"] == 0.05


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
        gains = {} if law == "prescribed" else dict(kp=3.0e6, kd=4.0e3)
        st = sc.replace(law=law, **gains).setup()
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
