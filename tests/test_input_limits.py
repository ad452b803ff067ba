"""Bounded, finite inputs: the limits table, the vehicle, scenario and state loaders, BOM and encodings, the CLI."""

from __future__ import annotations

import copy
import json
import math
import re
import tomllib
from pathlib import Path

import numpy as np
import pytest
import tomli_w

from ornithopter.cli import main
from ornithopter.dynamics import Model
from ornithopter.errors import InputError
from ornithopter.limits import LIMITS, check, markdown_table
from ornithopter.scenario import load_scenario, loads_scenario
from ornithopter.scenario.schema import validate_document
from ornithopter.validation import parse_toml, read_text
from ornithopter.vehicle import DEFAULT_VEHICLE_FILE, load_vehicle, slow_hawk, vehicle_from_dict
from ornithopter.vehicle.description import mass_matrix_at
from ornithopter.vehicle.random import random_vehicle

DOCS = Path(__file__).resolve().parents[1] / "docs"
VEHICLE_TEXT = DEFAULT_VEHICLE_FILE.read_text(encoding="utf-8")
HUGE = 10 ** 400


def vehicle_doc() -> dict:
    return tomllib.loads(VEHICLE_TEXT)


# ------------------------------------------------------------------ the limits table
@pytest.mark.parametrize("name", sorted(LIMITS))
def test_each_limit_accepts_its_range_and_refuses_what_lies_outside(name):
    lim = LIMITS[name]
    inside = [lim.low, lim.high, 0.5 * (lim.low + lim.high)]
    if lim.integer:
        inside = [int(lim.low), int(lim.high), (int(lim.low) + int(lim.high)) // 2]
    for x in inside:
        expected_ok = not ((lim.low_open and x == lim.low) or (lim.high_open and x == lim.high))
        assert (lim.violation(x) is None) == expected_ok, (name, x)
    span = lim.high - lim.low
    outside = [lim.high + max(1.0, 1e-6 * span), lim.low - max(1.0, 1e-6 * span), HUGE, -HUGE,
               float("nan"), float("inf"), -float("inf"), "1.0", [1.0], None, True]
    for x in outside:
        broken = lim.violation(x)
        assert broken is not None and lim.interval in broken, (name, x)
        with pytest.raises(InputError) as info:
            check(name, x, "some.key")
        assert info.value.key == "some.key" and "some.key" in str(info.value)
    if lim.integer:
        assert lim.violation(float(lim.low)) is not None  # a float is not an integer


def test_limits_rule_out_overflow_of_squares_and_products():
    # Every bound squared (and times another bound) is far inside the float range: the
    # combined checks (norms, eigenvalues, mass matrices) cannot overflow.
    biggest = max(max(abs(l.low), abs(l.high)) for n, l in LIMITS.items() if n != "seed")
    assert math.isfinite(biggest ** 3) and biggest ** 3 < 1e100


def test_a_huge_integer_is_shown_by_its_size():
    err = InputError("bodies.fuselage.mass", HUGE, "must be small")
    assert "1.000e400 (an integer of 401 digits)" in str(err)
    err = InputError("k", -(10 ** 5000), "rule")  # str() of such an int fails: the message must not
    assert "-1e5000" in str(err)


def test_the_docs_page_holds_the_limits_table():
    page = (DOCS / "inputs.md").read_text(encoding="utf-8")
    assert markdown_table() in page
    for name in LIMITS:
        assert f"`{name}`" in page


# ------------------------------------------------------------------ vehicles
def _refused(doc, key_start, *words):
    with pytest.raises(InputError) as info:
        vehicle_from_dict(doc)
    msg = str(info.value)
    assert info.value.key.startswith(key_start), msg
    for w in words:
        assert w in msg, msg
    return msg


@pytest.mark.parametrize("edit, key, words", [
    (lambda d: d["bodies"]["fuselage"].__setitem__("mass", 1e308), "bodies.fuselage.mass", ["[1e-12, 1e4] kg"]),
    (lambda d: d["bodies"]["fuselage"].__setitem__("mass", HUGE), "bodies.fuselage.mass", ["[1e-12, 1e4] kg"]),
    (lambda d: d["bodies"]["right_wing"]["inertia"][2].__setitem__(2, 1e308), "bodies.right_wing.inertia[2][2]",
     ["[-1e6, 1e6] kg m^2"]),
    (lambda d: d["bodies"]["right_wing"].__setitem__("com", [0.0, HUGE, 0.0]), "bodies.right_wing.com[1]",
     ["[-1000, 1000] m"]),
    (lambda d: d["bodies"]["right_wing"]["joint"].__setitem__("axis", [1e200] * 3),
     "bodies.right_wing.joint.axis[0]", ["[-1e6, 1e6]"]),
    (lambda d: d["bodies"]["right_wing"]["joint"].__setitem__("axis", [1e-200] * 3),
     "bodies.right_wing.joint.axis", ["non-zero length"]),
    (lambda d: d["bodies"]["right_wing"]["joint"].__setitem__("rpy", [0.0, HUGE, 0.0]),
     "bodies.right_wing.joint.rpy[1]", ["rad"]),
    (lambda d: d["stroke"].__setitem__("frequency", 1e308), "stroke.frequency", ["(0, 1000] Hz"]),
    (lambda d: d["stroke"].__setitem__("amplitude", 7.0), "stroke.amplitude", ["[0, 3.141593] rad"]),
    (lambda d: d["surfaces"]["right_wing"]["stations"][0].__setitem__("chord", HUGE),
     "surfaces.right_wing.stations[0].chord", ["[0, 1000] m"]),
    (lambda d: d["surfaces"]["right_wing"].__setitem__("normal", [0.0, 0.0, -1e300]),
     "surfaces.right_wing.normal[2]", ["[-1e6, 1e6]"]),
    (lambda d: d["surfaces"]["right_wing"].__setitem__("twist_gain", -1e9), "surfaces.right_wing.twist_gain",
     ["[-1000, 1000] s"]),
])
def test_the_issue_cases_of_huge_numbers_are_refused_with_the_limit(edit, key, words):
    doc = vehicle_doc()
    edit(doc)
    _refused(doc, key, *words)


def test_inertia_checks_are_computed_scaled_and_cannot_be_fooled_by_size():
    doc = vehicle_doc()
    doc["bodies"]["fuselage"]["mass"] = 1e4
    doc["bodies"]["fuselage"]["inertia"] = [[1e6, 0.0, 0.0], [0.0, 1e6, 0.0], [0.0, 0.0, 1e6]]
    vehicle_from_dict(doc)  # at the limits: valid
    doc["bodies"]["fuselage"]["inertia"] = [[1e6, 0.0, 0.0], [0.0, 1e6, 0.0], [0.0, 0.0, -1e6]]
    _refused(doc, "bodies.fuselage.inertia", "positive definite")
    doc["bodies"]["fuselage"]["inertia"] = [[1e-300, 0.0, 0.0], [0.0, 1e-300, 0.0], [0.0, 0.0, 3e-300]]
    _refused(doc, "bodies.fuselage.inertia", "triangle inequality")
    doc["bodies"]["fuselage"]["inertia"] = [[1e6, 2e5, 0.0], [0.0, 1e6, 0.0], [0.0, 0.0, 1e6]]
    _refused(doc, "bodies.fuselage.inertia", "symmetric")
    # a per-body-valid but absurd wing (roll inertia 1e6 on a 0.04 kg wing beside a 1.5e-4 fuselage)
    # makes roll and the stroke the same motion: the whole-vehicle check names them
    doc = vehicle_doc()
    doc["bodies"]["right_wing"]["inertia"] = [[1e6, 0.0, 0.0], [0.0, 1e6, 0.0], [0.0, 0.0, 1e6]]
    _refused(doc, "bodies", "not safely positive definite", "p, theta11")


def test_a_span_whose_ends_coincide_is_refused():
    doc = vehicle_doc()
    st = doc["surfaces"]["right_wing"]["stations"]
    st.append({"position": list(st[0]["position"]), "chord": 0.1})
    _refused(doc, "surfaces.right_wing.stations", "span has no length")


def _coaxial_chain(link_mass: float, link_inertia: float) -> dict:
    inertia = [[1e-3, 0.0, 0.0], [0.0, 1e-3, 0.0], [0.0, 0.0, 1e-3]]
    return {"vehicle": {"name": "coax"}, "bodies": {
        "base": {"mass": 1.0, "com": [0.0, 0.0, 0.0], "inertia": inertia},
        "link": {"parent": "base", "mass": link_mass, "com": [0.0, 0.0, 0.0],
                 "inertia": (np.eye(3) * link_inertia).tolist(),
                 "joint": {"name": "q1", "axis": [0.0, 0.0, 1.0], "origin": [0.1, 0.0, 0.0]}},
        "hand": {"parent": "link", "mass": 1.0, "com": [0.0, 0.0, 0.0], "inertia": inertia,
                 "joint": {"name": "q2", "axis": [0.0, 0.0, 1.0], "origin": [0.0, 0.0, 0.0]}}}}


def test_a_vehicle_whose_mass_matrix_is_numerically_singular_is_refused_naming_the_joints(tmp_path):
    # Two coaxial joints separated by a near-massless link: every body rule holds, yet the two
    # joint rates are nearly the same motion and the mass matrix is singular to rounding.
    vehicle_from_dict(_coaxial_chain(1e-3, 1e-6))
    msg = _refused(_coaxial_chain(1e-9, 1e-15), "bodies", "not safely positive definite", "q1, q2")
    assert "q1, q2" in msg
    path = tmp_path / "coax.toml"
    path.write_text(tomli_w.dumps(_coaxial_chain(1e-9, 1e-15)), encoding="utf-8")
    with pytest.raises(InputError) as info:
        load_vehicle(path)
    assert str(info.value).startswith(str(path))


def test_the_independent_mass_matrix_matches_the_model():
    for vehicle in [slow_hawk(), random_vehicle(3, n_bodies=6)]:
        model = Model(vehicle)
        rng = np.random.default_rng(0)
        for _ in range(3):
            theta = rng.uniform(-np.pi, np.pi, vehicle.n_joints)
            p = np.concatenate([[0.1, -0.2, 0.3], [1.0, 0.0, 0.0, 0.0], theta])
            M = model.mass_matrix(p)
            assert np.allclose(mass_matrix_at(vehicle.bodies, theta), M, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("seed", range(6))
def test_accepted_vehicles_have_finite_spd_mass_matrices_at_random_angles(seed):
    rng = np.random.default_rng(seed)
    vehicle = slow_hawk() if seed == 0 else random_vehicle(rng, n_bodies=int(rng.integers(2, 8)))
    model = Model(vehicle)
    for k in range(5):
        theta = np.zeros(vehicle.n_joints) if k == 0 else rng.uniform(-10, 10, vehicle.n_joints)
        M = model.mass_matrix(np.concatenate([[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0], theta]))
        assert np.isfinite(M).all()
        assert np.allclose(M, M.T, rtol=1e-12, atol=0.0)
        np.linalg.cholesky(M)  # positive definite


# ------------------------------------------------------------------ scenarios
@pytest.mark.parametrize("table, key, value, words", [
    ("scenario", "duration", HUGE, "(0, 1e5] s"),
    ("scenario", "duration", 1e308, "(0, 1e5] s"),
    ("aero", "strips", 1_000_000_000, "[1, 5000]"),
    ("aero", "density", 1e308, "kg/m^3"),
    ("aero", "altitude_isa", 1e6, "[-500, 2e4] m"),
    ("aero", "wind", [0.0, HUGE, 0.0], "m/s"),
    ("flight", "airspeed", 1e308, "(0, 1000] m/s"),
    ("flight", "altitude", -HUGE, "m"),
    ("stroke", "frequency", 1e4, "(0, 1000] Hz"),
    ("control", "kp", [1e300, 1.0], "1/s^2"),
    ("control", "kd", 1e300, "1/s"),
    ("integration", "output_dt", 1e-300, "[1e-6, 1000] s"),
    ("integration", "rtol", 10.0, "(0, 1]"),
    ("trim", "max_iterations", HUGE, "[1, 1e4]"),
    ("trim", "initial", {"wing.incidence": 1e300}, "[-1e9, 1e9]"),
    ("envelope", "max_speed", HUGE, "m/s"),
    ("gust", "velocity", [0.0, 0.0, 1e300], "m/s"),
    ("turbulence", "seed", HUGE, "integer"),
])
def test_scenario_numbers_are_bounded(table, key, value, words):
    doc = {"scenario": {"name": "x"}}
    doc.setdefault(table, {})[key] = value
    with pytest.raises(InputError) as info:
        validate_document(doc)
    msg = str(info.value)
    assert info.value.key.startswith(f"{table}.{key}") and words in msg, msg


def test_scenario_huge_numbers_from_a_file_name_the_file(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(f"[scenario]\nname = 'x'\n[aero.params]\nstall_angle = {HUGE}\n", encoding="utf-8")
    with pytest.raises(InputError) as info:
        load_scenario(path)
    msg = str(info.value)
    assert msg.startswith(str(path)) and "aero.params.stall_angle" in msg and "[-1e9, 1e9]" in msg


def test_scenario_file_is_the_path_of_its_file_or_none(tmp_path):
    from ornithopter.scenario import DEFAULT_SCENARIO_FILE, Scenario, default_scenario

    path = tmp_path / "s.toml"
    path.write_text("[scenario]\nname = 'x'\nduration = 1.0\n", encoding="utf-8")
    sc = load_scenario(path)
    assert sc.file == str(path) == sc.source
    assert ("scenario.duration", 1.0, str(path)) in sc.provenance()
    assert default_scenario().file == str(DEFAULT_SCENARIO_FILE)
    for built in (Scenario("x", duration=1.0), loads_scenario("[scenario]\nname = 'x'\nduration = 1.0\n")):
        assert built.file is None and built.source.startswith("<")
        assert ("scenario.duration", 1.0, "python") in built.provenance()
    # an error found while resolving a file's scenario names the file; one of a Python scenario names none
    path.write_text("[scenario]\nname = 'x'\n[joints]\nnot_a_joint = 0.1\n", encoding="utf-8")
    with pytest.raises(InputError) as info:
        load_scenario(path)
    assert info.value.file == str(path) and info.value.key.startswith("joints")
    with pytest.raises(InputError) as info:
        Scenario("x", hold={"not_a_joint": 0.1})
    assert info.value.file is None and info.value.key.startswith("joints")


def test_cli_linearize_refusal_names_the_scenario_file(tmp_path, capsys):
    path = tmp_path / "ct.toml"
    path.write_text("[scenario]\nname = 'ct'\n[control]\nlaw = 'computed_torque'\n", encoding="utf-8")
    assert main(["linearize", "--scenario", str(path), "--output", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.endswith(f"{path}: control.law = 'computed_torque': linearize needs partial_feedback_linearization")
    assert not (tmp_path / "out").exists()


def test_numpy_numbers_are_numbers_for_every_schema():
    """One number check: a NumPy scalar is a number for a scenario as for a vehicle (bool is not)."""
    from ornithopter.scenario import Scenario
    from ornithopter.vehicle import Stroke

    assert Scenario("x", airspeed=np.float32(6.0), strips=np.int64(12)).airspeed == 6.0
    assert Stroke(joints=("q",), amplitude=np.float32(0.5)).amplitude == 0.5
    with pytest.raises(InputError) as info:
        Scenario("x", airspeed=np.bool_(True))
    assert info.value.key == "flight.airspeed" and info.value.rule == "must be a number"


def test_a_number_too_long_for_python_is_a_toml_error_naming_the_file():
    with pytest.raises(InputError) as info:
        parse_toml("x = " + "9" * 5000 + "\n", "long.toml")
    assert str(info.value).startswith("long.toml: malformed TOML")


# ------------------------------------------------------------------ BOM and encodings
BOM = "\ufeff"


def test_bom_prefixed_files_are_read_like_plain_ones(tmp_path):
    plain, bom = tmp_path / "v.toml", tmp_path / "v_bom.toml"
    plain.write_text(VEHICLE_TEXT, encoding="utf-8")
    bom.write_bytes(b"\xef\xbb\xbf" + VEHICLE_TEXT.encode("utf-8"))
    assert load_vehicle(bom) == load_vehicle(plain)
    sc = tmp_path / "s.toml"
    sc.write_bytes(b"\xef\xbb\xbf[scenario]\nname = 'bom'\nduration = 1.5\n")
    assert load_scenario(sc).duration == 1.5
    assert loads_scenario(BOM + "[scenario]\nname = 'x'\n").name == "x"


def test_bom_in_study_and_reference_files(tmp_path):
    from ornithopter.studies import load_study
    from ornithopter.sysid.compare import load_reference

    study = tmp_path / "st.toml"
    study.write_bytes(b"\xef\xbb\xbf" + b"[study]\nname = 's'\nscenario = 'paper_level_flight'\n"
                      b"design = 'one_at_a_time'\n[[parameters]]\nname = 'stroke.amplitude'\nvalues = [0.5, 0.6]\n")
    assert load_study(study).name == "s"
    ref = tmp_path / "ref.toml"
    ref.write_bytes(b"\xef\xbb\xbf[pitch_amplitude_rad]\nvalue = 0.1\nunit = 'rad'\nsource = 'test'\n")
    assert load_reference(str(ref))["pitch_amplitude_rad"]["value"] == 0.1


@pytest.mark.parametrize("loader, what", [
    (load_vehicle, "vehicle file"), (load_scenario, "scenario file"),
])
def test_non_utf8_files_are_input_errors_naming_the_file(tmp_path, loader, what):
    path = tmp_path / "bin.toml"
    path.write_bytes(b"[vehicle]\nname = '\xff\xfe'\n")
    with pytest.raises(InputError) as info:
        loader(path)
    msg = str(info.value)
    assert msg.startswith(str(path)) and f"{what} is not UTF-8 text (byte 0xff at offset 18)" in msg


def test_read_text_of_a_missing_file():
    with pytest.raises(InputError) as info:
        read_text("/no/such/file.toml", "scenario file")
    assert "/no/such/file.toml" in str(info.value) and "cannot read scenario file" in str(info.value)


# ------------------------------------------------------------------ the CLI: exit 2, one line
def _one_line_error(capsys, argv) -> str:
    rc = main(argv)
    err = capsys.readouterr().err.strip()
    assert rc == 2, err
    assert "\n" not in err and "Traceback" not in err, err
    return err


def _bad_vehicle(tmp_path, old, new, name="bad.toml") -> Path:
    assert old in VEHICLE_TEXT
    path = tmp_path / name
    path.write_text(VEHICLE_TEXT.replace(old, new, 1), encoding="utf-8")
    return path


@pytest.mark.parametrize("old, new, key, value", [
    ("mass = 0.33896", "mass = 1e308", "bodies.fuselage.mass", "1e+308"),
    ("mass = 0.33896", f"mass = {HUGE}", "bodies.fuselage.mass", "1.000e400"),
    ("[0.0, 0.0, 1.10e-3]]", "[0.0, 0.0, 1e308]]", "bodies.right_wing.inertia[2][2]", "1e+308"),
    ("com = [0.0, 0.0, 0.0]", f"com = [0.0, {HUGE}, 0.0]", "bodies.fuselage.com[1]", "1.000e400"),
    ('axis = [-1.0, 0.0, 0.0]', "axis = [1e200, 1e200, 1e200]", "bodies.right_wing.joint.axis[0]", "1e+200"),
])
def test_cli_validate_and_simulate_refuse_huge_vehicle_numbers(tmp_path, capsys, old, new, key, value):
    path = _bad_vehicle(tmp_path, old, new)
    err = _one_line_error(capsys, ["validate", str(path)])
    assert f"{path}: {key} = {value}" in err and ": must be a number in" in err
    out = tmp_path / "run"
    err = _one_line_error(capsys, ["simulate", "--vehicle", str(path), "--no-figures", "--duration", "0.1",
                                   "--output", str(out), "--quiet"])
    assert f"{path}: {key} = {value}" in err
    assert not out.exists() or not any(out.iterdir())  # nothing written: refused before any work


def test_cli_simulate_refuses_a_billion_strips_before_any_work(tmp_path, capsys):
    sc = tmp_path / "strips.toml"
    sc.write_text("[scenario]\nname = 'x'\n[aero]\nstrips = 1000000000\n", encoding="utf-8")
    err = _one_line_error(capsys, ["simulate", "--scenario", str(sc), "--no-figures", "--duration", "0.1",
                                   "--output", str(tmp_path / "run"), "--quiet"])
    assert f"{sc}: aero.strips = 1000000000: must be an integer in [1, 5000]" in err


def _state(tmp_path, text: str | bytes, name="state.json") -> Path:
    path = tmp_path / name
    path.write_bytes(text if isinstance(text, bytes) else text.encode("utf-8"))
    return path


P0 = [0, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0]
V0 = [0] * 10


@pytest.mark.parametrize("content, words", [
    (b"\x89PNG\r\n\x1a\n\x00\x00\xff", ["JSON file is not UTF-8 text (byte 0x89 at offset 0)"]),
    (json.dumps({"p": P0[:7] + [HUGE] + P0[8:], "v": V0}), ["p[7] = 1.000e400", "rad (joint angle)"]),
    (json.dumps({"p": P0, "v": [1e300] + V0[1:]}), ["v[0] = 1e+300", "m/s (body velocity)"]),
    (json.dumps({"p": P0, "v": V0[:3] + [1e5] + V0[4:]}), ["v[3] = 100000.0", "rad/s (body angular velocity)"]),
    (json.dumps({"p": [1e300] + P0[1:], "v": V0}), ["p[0] = 1e+300", "m (inertial position r)"]),
    (json.dumps({"p": P0[:3] + [1e200] * 4 + P0[7:], "v": V0}), ["p[3] = 1e+200", "quaternion"]),
    ('{"p": [NaN, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0], "v": [0,0,0,0,0,0,0,0,0,0]}', ["p[0] = nan", "finite"]),
    ('{"p": [1e999, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0], "v": [0,0,0,0,0,0,0,0,0,0]}', ["p[0] = inf", "finite"]),
    ('{"p": [' + "9" * 5000 + "]}", ["not valid JSON"]),
    ("[" * 100000 + "]" * 100000, ["not valid JSON"]),
])
def test_cli_eom_refuses_bad_state_files(tmp_path, capsys, content, words):
    path = _state(tmp_path, content)
    err = _one_line_error(capsys, ["eom", "--state", str(path)])
    assert str(path) in err
    for w in words:
        assert w in err, err


def test_cli_eom_quaternion_is_normalised(tmp_path, capsys):
    path = _state(tmp_path, json.dumps({"p": P0[:3] + [3e5, 0, 0, -4e5] + P0[7:], "v": V0}))
    assert main(["eom", "--state", str(path), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert np.allclose(out["state"]["p"][3:7], [0.6, 0.0, 0.0, -0.8], rtol=0, atol=1e-15)
    tiny = _state(tmp_path, json.dumps({"p": P0[:3] + [1e-200, 0, 0, 0] + P0[7:], "v": V0}), name="tiny.json")
    assert "the quaternion must have non-zero length" in _one_line_error(capsys, ["eom", "--state", str(tiny)])


def _strict_loads(text: str):
    def refuse(name):
        raise AssertionError(f"not strict JSON: {name}")

    return json.loads(text, parse_constant=refuse)


def test_cli_eom_json_is_strict_at_the_largest_allowed_state(tmp_path, capsys):
    lim_v, lim_w = LIMITS["velocity"].high, LIMITS["angular_rate"].high
    path = _state(tmp_path, json.dumps({"p": P0[:7] + [1000.0, -1000.0, 3.0, -3.0],
                                        "v": [lim_v, -lim_v, lim_v, lim_w, -lim_w, lim_w] + [lim_w] * 4}))
    bom = _state(tmp_path, b"\xef\xbb\xbf" + path.read_bytes(), name="bom.json")
    assert main(["eom", "--state", str(path), "--json"]) == 0
    out = _strict_loads(capsys.readouterr().out)
    assert all(math.isfinite(x) for row in out["M"] for x in row)
    assert all(x is not None and math.isfinite(x) for x in out["vdot"])
    assert main(["eom", "--state", str(bom), "--json"]) == 0  # a BOM is accepted
    assert _strict_loads(capsys.readouterr().out)["vdot"] == out["vdot"]


def test_strict_json_writes_null_for_non_finite_numbers():
    from ornithopter.cli.eom import strict_json

    doc = strict_json({"a": [1.0, float("nan"), [float("-inf")]], "b": float("inf"), "c": "x", "d": 2})
    assert json.dumps(doc, allow_nan=False) == '{"a": [1.0, null, [null]], "b": null, "c": "x", "d": 2}'


def test_every_cli_error_line_has_the_documented_form(tmp_path, capsys):
    path = _bad_vehicle(tmp_path, "mass = 0.33896", "mass = -1e308")
    err = _one_line_error(capsys, ["validate", str(path)])
    assert re.fullmatch(r"ornithopter validate: error: .+bad\.toml: bodies\.fuselage\.mass = -1e\+308: .+", err), err
    assert copy.deepcopy(vehicle_doc())  # the packaged file itself stays valid


def test_a_key_with_a_newline_gives_a_one_line_message(tmp_path, capsys):
    doc = vehicle_doc()
    doc["\n"] = 1e308
    path = tmp_path / "nl.toml"
    path.write_text(tomli_w.dumps(doc), encoding="utf-8")
    err = _one_line_error(capsys, ["validate", str(path)])
    assert f"{path}: \\n = 1e+308: unknown key" in err
    with pytest.raises(InputError) as info:
        load_vehicle(path)
    assert info.value.key == "\n"  # the attribute keeps the key itself
