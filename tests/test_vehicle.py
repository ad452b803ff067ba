"""Vehicle descriptions: validation of bad input, TOML round trips, constructors, CLI validate."""

from __future__ import annotations

import copy
import math
import subprocess
import sys
import tomllib

import numpy as np
import pytest
import tomli_w

from ornithopter.cli import main
from ornithopter.vehicle import (
    DEFAULT_VEHICLE_FILE,
    Body,
    InputError,
    LiftingSurface,
    RevoluteJoint,
    Station,
    Stroke,
    Vehicle,
    dumps_vehicle,
    load_vehicle,
    loads_vehicle,
    save_vehicle,
    slow_hawk,
    vehicle_from_dict,
    vehicle_to_dict,
)
from ornithopter.vehicle.random import random_vehicle

I_OK = [[1e-3, 0.0, 0.0], [0.0, 2e-3, 0.0], [0.0, 0.0, 2.5e-3]]


def base_doc() -> dict:
    """The parsed TOML document of the packaged Slow Hawk (a fresh copy)."""
    return tomllib.loads(DEFAULT_VEHICLE_FILE.read_text(encoding="utf-8"))


def small_doc() -> dict:
    """A small three-body vehicle document (root + two children in a chain)."""
    return {
        "vehicle": {"name": "chain"},
        "bodies": {
            "base": {"mass": 1.0, "com": [0.0, 0.0, 0.0], "inertia": copy.deepcopy(I_OK)},
            "arm": {"parent": "base", "mass": 0.2, "com": [0.1, 0.0, 0.0], "inertia": copy.deepcopy(I_OK),
                    "joint": {"name": "q1", "axis": [0.0, 0.0, 1.0], "origin": [0.1, 0.0, 0.0]}},
            "hand": {"parent": "arm", "mass": 0.1, "com": [0.05, 0.0, 0.0], "inertia": copy.deepcopy(I_OK),
                     "joint": {"name": "q2", "axis": [0.0, 1.0, 0.0], "origin": [0.2, 0.0, 0.0]}},
        },
    }


def load_bad(tmp_path, doc, name="bad.toml") -> InputError:
    """Write ``doc`` as TOML, load it, and return the InputError raised."""
    path = tmp_path / name
    path.write_text(tomli_w.dumps(doc) if isinstance(doc, dict) else doc, encoding="utf-8")
    with pytest.raises(InputError) as info:
        load_vehicle(path)
    err = info.value
    assert str(path) in str(err), "the message must name the file"
    assert err.file == str(path)
    return err


def check(err: InputError, key: str, value_text: str | None, *rule_words: str) -> None:
    msg = str(err)
    assert err.key == key, msg
    assert key in msg, msg
    if value_text is not None:
        assert value_text in msg, f"value {value_text!r} not shown in: {msg}"
    for w in rule_words:
        assert w.lower() in msg.lower(), f"rule word {w!r} not in: {msg}"


# --------------------------------------------------------------- the good case
def test_packaged_file_loads_and_matches_preset():
    v = load_vehicle(DEFAULT_VEHICLE_FILE)
    assert v == slow_hawk()
    assert v.body_names == ("fuselage", "right_wing", "left_wing", "tail_pitch", "tail_roll")
    assert v.joint_names == ("theta11", "theta12", "theta13", "theta23")
    assert v.parent_indices == (-1, 0, 0, 0, 3)


def test_small_document_loads():
    v = vehicle_from_dict(small_doc())
    assert v.n_joints == 2 and v.parent_indices == (-1, 0, 1)
    assert v.total_mass == pytest.approx(1.3)


# ------------------------------------------------------------ unknown / missing
def test_unknown_key_in_body(tmp_path):
    doc = base_doc()
    doc["bodies"]["right_wing"]["colour"] = "red"
    err = load_bad(tmp_path, doc)
    check(err, "bodies.right_wing.colour", "'red'", "unknown key", "allowed keys")


def test_unknown_top_level_key(tmp_path):
    doc = base_doc()
    doc["engine"] = {"power": 3.0}
    check(load_bad(tmp_path, doc), "engine", "power", "unknown key")


def test_unknown_key_in_joint(tmp_path):
    doc = base_doc()
    doc["bodies"]["tail_pitch"]["joint"]["limit"] = 1.0
    check(load_bad(tmp_path, doc), "bodies.tail_pitch.joint.limit", "1.0", "unknown key")


def test_missing_mass(tmp_path):
    doc = base_doc()
    del doc["bodies"]["left_wing"]["mass"]
    check(load_bad(tmp_path, doc), "bodies.left_wing.mass", None, "required key is missing")


def test_missing_joint_axis(tmp_path):
    doc = base_doc()
    del doc["bodies"]["right_wing"]["joint"]["axis"]
    check(load_bad(tmp_path, doc), "bodies.right_wing.joint.axis", None, "missing")


def test_missing_joint_table_for_child(tmp_path):
    doc = base_doc()
    del doc["bodies"]["tail_roll"]["joint"]
    check(load_bad(tmp_path, doc), "bodies.tail_roll.joint", None, "needs a joint")


def test_missing_vehicle_name(tmp_path):
    doc = base_doc()
    del doc["vehicle"]["name"]
    check(load_bad(tmp_path, doc), "vehicle.name", None, "missing")


def test_missing_bodies_table(tmp_path):
    doc = base_doc()
    del doc["bodies"]
    check(load_bad(tmp_path, doc), "bodies", None, "missing")


# ---------------------------------------------------------------- wrong types
def test_mass_wrong_type(tmp_path):
    doc = base_doc()
    doc["bodies"]["fuselage"]["mass"] = "heavy"
    check(load_bad(tmp_path, doc), "bodies.fuselage.mass", "'heavy'", "must be a number")


def test_mass_boolean_is_not_a_number(tmp_path):
    doc = base_doc()
    doc["bodies"]["fuselage"]["mass"] = True
    check(load_bad(tmp_path, doc), "bodies.fuselage.mass", "True", "must be a number")


def test_com_wrong_length(tmp_path):
    doc = base_doc()
    doc["bodies"]["right_wing"]["com"] = [0.1, 0.2]
    check(load_bad(tmp_path, doc), "bodies.right_wing.com", "[0.1, 0.2]", "3 numbers")


def test_com_string_rejected_whole(tmp_path):
    doc = base_doc()
    doc["bodies"]["right_wing"]["com"] = "abc"
    check(load_bad(tmp_path, doc), "bodies.right_wing.com", "'abc'", "list of 3 numbers")


def test_inertia_element_wrong_type(tmp_path):
    doc = base_doc()
    doc["bodies"]["right_wing"]["inertia"][1][1] = "big"
    check(load_bad(tmp_path, doc), "bodies.right_wing.inertia[1][1]", "'big'", "must be a number")


def test_inertia_table_instead_of_matrix(tmp_path):
    doc = base_doc()
    doc["bodies"]["right_wing"]["inertia"] = {"Ixx": 1e-3}
    check(load_bad(tmp_path, doc), "bodies.right_wing.inertia", "Ixx", "3x3")


def test_parent_wrong_type(tmp_path):
    doc = base_doc()
    doc["bodies"]["right_wing"]["parent"] = 0
    check(load_bad(tmp_path, doc), "bodies.right_wing.parent", "0", "must be a string")


def test_joint_not_a_table(tmp_path):
    doc = base_doc()
    doc["bodies"]["right_wing"]["joint"] = 5
    check(load_bad(tmp_path, doc), "bodies.right_wing.joint", "5", "must be a table")


def test_stroke_joints_not_a_list(tmp_path):
    doc = base_doc()
    doc["stroke"]["joints"] = 3
    check(load_bad(tmp_path, doc), "stroke.joints", "3", "must be a list")


def test_station_chord_wrong_type(tmp_path):
    doc = base_doc()
    doc["surfaces"]["right_wing"]["stations"][1]["chord"] = [0.2]
    check(load_bad(tmp_path, doc), "surfaces.right_wing.stations[1].chord", "[0.2]", "must be a number")


# ------------------------------------------------------------------ NaN / inf
NAN_TOML_LINE = 'mass = 0.33896                          # published: 76 % of 0.4460 kg'


def _replace_line(old: str, new: str) -> str:
    text = DEFAULT_VEHICLE_FILE.read_text(encoding="utf-8")
    assert old in text
    return text.replace(old, new, 1)


def test_mass_nan(tmp_path):
    err = load_bad(tmp_path, _replace_line(NAN_TOML_LINE, "mass = nan"))
    check(err, "bodies.fuselage.mass", "nan", "finite")


def test_mass_inf(tmp_path):
    err = load_bad(tmp_path, _replace_line(NAN_TOML_LINE, "mass = inf"))
    check(err, "bodies.fuselage.mass", "inf", "finite")


def test_com_nan(tmp_path):
    doc = base_doc()
    doc["bodies"]["tail_roll"]["com"] = [math.nan, 0.0, 0.0]
    check(load_bad(tmp_path, doc), "bodies.tail_roll.com[0]", "nan", "finite")


def test_inertia_inf(tmp_path):
    doc = base_doc()
    doc["bodies"]["tail_roll"]["inertia"][2][2] = -math.inf
    check(load_bad(tmp_path, doc), "bodies.tail_roll.inertia[2][2]", "-inf", "finite")


def test_joint_origin_nan(tmp_path):
    doc = base_doc()
    doc["bodies"]["tail_pitch"]["joint"]["origin"][2] = math.nan
    check(load_bad(tmp_path, doc), "bodies.tail_pitch.joint.origin[2]", "nan", "finite")


# --------------------------------------------------------------------- masses
def test_negative_mass(tmp_path):
    doc = base_doc()
    doc["bodies"]["left_wing"]["mass"] = -0.04
    check(load_bad(tmp_path, doc), "bodies.left_wing.mass", "-0.04", "mass must be positive")


def test_zero_mass(tmp_path):
    doc = base_doc()
    doc["bodies"]["left_wing"]["mass"] = 0.0
    check(load_bad(tmp_path, doc), "bodies.left_wing.mass", "0.0", "mass must be positive")


# -------------------------------------------------------------------- inertia
def test_inertia_not_symmetric(tmp_path):
    doc = base_doc()
    doc["bodies"]["right_wing"]["inertia"][0][1] = 1e-4
    err = load_bad(tmp_path, doc)
    check(err, "bodies.right_wing.inertia", "0.0001", "symmetric")


def test_inertia_not_positive_definite(tmp_path):
    doc = base_doc()
    doc["bodies"]["right_wing"]["inertia"] = [[1e-3, 0.0, 0.0], [0.0, -2e-4, 0.0], [0.0, 0.0, 1e-3]]
    check(load_bad(tmp_path, doc), "bodies.right_wing.inertia", "-0.0002", "positive definite")


def test_inertia_singular_is_not_positive_definite(tmp_path):
    doc = base_doc()
    doc["bodies"]["right_wing"]["inertia"] = [[1e-3, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 1e-3]]
    check(load_bad(tmp_path, doc), "bodies.right_wing.inertia", "0.001", "positive definite")


def test_inertia_triangle_inequality(tmp_path):
    doc = base_doc()
    # principal moments 1e-3, 1e-3, 3e-3: the largest exceeds the sum of the other two
    doc["bodies"]["right_wing"]["inertia"] = [[1e-3, 0.0, 0.0], [0.0, 1e-3, 0.0], [0.0, 0.0, 3e-3]]
    check(load_bad(tmp_path, doc), "bodies.right_wing.inertia", "0.003", "triangle inequality")


def test_inertia_triangle_inequality_in_rotated_axes(tmp_path):
    # the same bad principal moments hidden behind a rotation (full tensor)
    c, s = math.cos(0.7), math.sin(0.7)
    Rm = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    J = Rm @ np.diag([1e-3, 3e-3, 1e-3]) @ Rm.T
    J = 0.5 * (J + J.T)
    doc = base_doc()
    doc["bodies"]["tail_roll"]["inertia"] = J.tolist()
    check(load_bad(tmp_path, doc), "bodies.tail_roll.inertia", None, "triangle inequality")


def test_thin_plate_inertia_on_the_triangle_bound_is_accepted():
    # a flat plate has Izz = Ixx + Iyy exactly: physically valid
    Body(name="plate", mass=1.0, com=(0, 0, 0), inertia=((1e-3, 0, 0), (0, 2e-3, 0), (0, 0, 3e-3)))


# ---------------------------------------------------------------------- axes
def test_zero_length_axis(tmp_path):
    doc = base_doc()
    doc["bodies"]["right_wing"]["joint"]["axis"] = [0.0, 0.0, 0.0]
    check(load_bad(tmp_path, doc), "bodies.right_wing.joint.axis", "[0.0, 0.0, 0.0]", "non-zero length")


def test_non_finite_axis(tmp_path):
    doc = base_doc()
    doc["bodies"]["right_wing"]["joint"]["axis"] = [math.inf, 0.0, 0.0]
    check(load_bad(tmp_path, doc), "bodies.right_wing.joint.axis[0]", "inf", "finite")


def test_nan_axis(tmp_path):
    doc = base_doc()
    doc["bodies"]["left_wing"]["joint"]["axis"] = [1.0, math.nan, 0.0]
    check(load_bad(tmp_path, doc), "bodies.left_wing.joint.axis[1]", "nan", "finite")


# ---------------------------------------------------------------- tree shape
def test_missing_parent(tmp_path):
    doc = base_doc()
    doc["bodies"]["tail_roll"]["parent"] = "tail_yaw"
    check(load_bad(tmp_path, doc), "bodies.tail_roll.parent", "'tail_yaw'", "parent does not exist")


def test_cycle(tmp_path):
    doc = small_doc()
    doc["bodies"]["arm"]["parent"] = "hand"  # arm <- hand <- arm
    err = load_bad(tmp_path, doc)
    assert err.key in ("bodies.arm.parent", "bodies.hand.parent")
    check(err, err.key, None, "cycle")
    assert "arm" in str(err) and "hand" in str(err)


def test_self_parent_is_a_cycle(tmp_path):
    doc = small_doc()
    doc["bodies"]["hand"]["parent"] = "hand"
    check(load_bad(tmp_path, doc), "bodies.hand.parent", "'hand'", "cycle")


def test_two_roots(tmp_path):
    doc = small_doc()
    del doc["bodies"]["hand"]["parent"]
    del doc["bodies"]["hand"]["joint"]
    check(load_bad(tmp_path, doc), "bodies", "'hand'", "exactly one body")


def test_child_listed_before_parent(tmp_path):
    doc = small_doc()
    b = doc["bodies"]
    doc["bodies"] = {"base": b["base"], "hand": b["hand"], "arm": b["arm"]}
    check(load_bad(tmp_path, doc), "bodies.hand.parent", "'arm'", "listed after its parent")


def test_duplicate_body_names_in_toml_is_malformed(tmp_path):
    text = DEFAULT_VEHICLE_FILE.read_text(encoding="utf-8")
    text += '\n[bodies.tail_roll]\nmass = 0.01\n'
    err = load_bad(tmp_path, text)
    check(err, "", None, "malformed TOML")


def test_duplicate_body_names_constructor():
    v = slow_hawk()
    with pytest.raises(InputError) as info:
        Vehicle(name="dup", bodies=v.bodies + (v.bodies[-1],))
    check(info.value, "bodies.tail_roll", "'tail_roll'", "duplicate body name")


def test_duplicate_joint_names(tmp_path):
    doc = base_doc()
    doc["bodies"]["left_wing"]["joint"]["name"] = "theta11"
    check(load_bad(tmp_path, doc), "bodies.left_wing.joint.name", "'theta11'", "duplicate joint name")


def test_duplicate_surface_names_constructor():
    v = slow_hawk()
    with pytest.raises(InputError) as info:
        Vehicle(name="dup", bodies=v.bodies, surfaces=v.surfaces + (v.surfaces[0],))
    check(info.value, "surfaces.right_wing", "'right_wing'", "duplicate surface name")


def test_surface_on_missing_body(tmp_path):
    doc = base_doc()
    doc["surfaces"]["tail"]["body"] = "rudder"
    check(load_bad(tmp_path, doc), "surfaces.tail.body", "'rudder'", "body does not exist")


def test_stroke_on_missing_joint(tmp_path):
    doc = base_doc()
    doc["stroke"]["joints"] = ["theta11", "theta99"]
    check(load_bad(tmp_path, doc), "stroke.joints[1]", "'theta99'", "joint does not exist")


def test_negative_stroke_amplitude(tmp_path):
    doc = base_doc()
    doc["stroke"]["amplitude"] = -0.1
    check(load_bad(tmp_path, doc), "stroke.amplitude", "-0.1", "non-negative")


def test_bad_body_name(tmp_path):
    doc = small_doc()
    doc["bodies"]["hand"]["joint"]["name"] = "q 2"
    check(load_bad(tmp_path, doc), "bodies.hand.joint.name", "'q 2'", "letters, digits")


def test_surface_with_one_station(tmp_path):
    doc = base_doc()
    doc["surfaces"]["tail"]["stations"] = doc["surfaces"]["tail"]["stations"][:1]
    check(load_bad(tmp_path, doc), "surfaces.tail.stations", "1", "at least two stations")


def test_negative_chord(tmp_path):
    doc = base_doc()
    doc["surfaces"]["tail"]["stations"][0]["chord"] = -0.2
    check(load_bad(tmp_path, doc), "surfaces.tail.stations[0].chord", "-0.2", "non-negative")


def test_normal_not_perpendicular(tmp_path):
    doc = base_doc()
    doc["surfaces"]["tail"]["normal"] = [-0.5, 0.0, -1.0]
    check(load_bad(tmp_path, doc), "surfaces.tail.normal", "-0.5", "perpendicular")


# -------------------------------------------------------------- malformed TOML
def test_malformed_toml(tmp_path):
    err = load_bad(tmp_path, "[vehicle]\nname = \"x\"\n[bodies.a\nmass = 1\n")
    check(err, "", None, "malformed TOML")
    assert "line" in str(err)  # the parser's position is passed on


def test_unreadable_file(tmp_path):
    path = tmp_path / "missing.toml"
    with pytest.raises(InputError) as info:
        load_vehicle(path)
    assert str(path) in str(info.value) and "cannot read" in str(info.value)


def test_loads_names_the_given_file():
    with pytest.raises(InputError) as info:
        loads_vehicle("not toml ===", file="my_vehicle.toml")
    assert str(info.value).startswith("my_vehicle.toml")


def test_error_is_a_value_error_and_pickles():
    import pickle

    err = InputError("bodies.x.mass", -1.0, "mass must be positive", file="f.toml")
    assert isinstance(err, ValueError)
    again = pickle.loads(pickle.dumps(err))
    assert str(again) == str(err) == "f.toml: bodies.x.mass = -1.0: mass must be positive"


# ------------------------------------------------------- Python constructors
def test_constructor_negative_mass():
    with pytest.raises(InputError) as info:
        Body(name="b", mass=-1.0, com=(0, 0, 0), inertia=I_OK)
    check(info.value, "bodies.b.mass", "-1.0", "mass must be positive")


def test_constructor_nonsymmetric_inertia():
    with pytest.raises(InputError) as info:
        Body(name="b", mass=1.0, com=(0, 0, 0), inertia=((1e-3, 1e-4, 0), (0, 2e-3, 0), (0, 0, 2e-3)))
    check(info.value, "bodies.b.inertia", None, "symmetric")


def test_constructor_zero_axis():
    with pytest.raises(InputError) as info:
        RevoluteJoint(name="q", axis=(0, 0, 0), origin=(0, 0, 0))
    check(info.value, "joint.axis", None, "non-zero length")


def test_constructor_parent_without_joint():
    with pytest.raises(InputError) as info:
        Body(name="b", mass=1.0, com=(0, 0, 0), inertia=I_OK, parent="root")
    check(info.value, "bodies.b.joint", None, "joint exactly when it has a parent")


def test_constructor_accepts_numpy_values():
    b = Body(name="b", mass=np.float32(0.5), com=np.array([0.0, 0.1, 0.0]), inertia=np.diag([1e-3, 2e-3, 2e-3]))
    assert isinstance(b.mass, float) and b.com == (0.0, 0.1, 0.0)
    assert b.inertia[1][1] == 2e-3


def test_constructor_nan_station():
    with pytest.raises(InputError) as info:
        Station(position=(0.0, math.nan, 0.0), chord=0.1)
    check(info.value, "station.position[1]", "nan", "finite")


def test_constructor_stroke_frequency():
    with pytest.raises(InputError) as info:
        Stroke(joints=("q1",), amplitude=0.5, frequency=0.0)
    check(info.value, "stroke.frequency", "0.0", "positive")


def test_constructor_surface_needs_stations():
    st = Station(position=(0.0, 0.0, 0.0), chord=0.1)
    with pytest.raises(InputError) as info:
        LiftingSurface(name="w", body="b", stations=(st,))
    check(info.value, "surfaces.w.stations", None, "at least two")


def test_constructor_vehicle_rejects_non_bodies():
    with pytest.raises(InputError) as info:
        Vehicle(name="v", bodies=("fuselage",))
    check(info.value, "bodies[0]", "'fuselage'", "must be a Body")


def test_dataclasses_are_immutable():
    v = slow_hawk()
    with pytest.raises(AttributeError):
        v.name = "other"  # type: ignore[misc]
    with pytest.raises(AttributeError):
        v.bodies[0].mass = 1.0  # type: ignore[misc]


# ------------------------------------------------------------------ round trips
def test_round_trip_preset(tmp_path):
    v = slow_hawk()
    path = tmp_path / "hawk.toml"
    save_vehicle(v, path)
    w = load_vehicle(path)
    assert w == v
    save_vehicle(w, tmp_path / "again.toml")
    assert (tmp_path / "again.toml").read_text() == path.read_text()
    assert vehicle_to_dict(w) == vehicle_to_dict(v)


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_round_trip_random_tree(seed):
    v = random_vehicle(seed, n_bodies=7)
    w = loads_vehicle(dumps_vehicle(v))
    assert w == v
    # bit-exact floats
    for a, b in zip(v.bodies, w.bodies):
        assert np.array_equal(np.array(a.inertia), np.array(b.inertia))
        if a.joint is not None:
            assert a.joint.rpy == b.joint.rpy and a.joint.axis == b.joint.axis


def test_round_trip_of_awkward_floats():
    doc = small_doc()
    doc["bodies"]["arm"]["mass"] = 0.1 + 0.2  # 0.30000000000000004
    doc["bodies"]["hand"]["com"] = [1e-300, -5e-324, 987.654321123456789]  # within the 1 km length limit
    v = vehicle_from_dict(doc)
    assert loads_vehicle(dumps_vehicle(v)) == v


def test_save_is_atomic_on_error(tmp_path):
    path = tmp_path / "v.toml"
    path.write_text("original")
    with pytest.raises(Exception):
        save_vehicle("not a vehicle", path)  # type: ignore[arg-type]
    assert path.read_text() == "original"
    assert [p.name for p in tmp_path.iterdir()] == ["v.toml"]


# ---------------------------------------------------------------------- CLI
def test_cli_validate_good_file(capsys):
    rc = main(["validate", str(DEFAULT_VEHICLE_FILE)])
    out = capsys.readouterr().out
    assert rc == 0
    assert "OK" in out and "5 bodies" in out and "4 revolute joints" in out
    assert "right_wing" in out and "theta23" in out


def test_cli_validate_bad_file(tmp_path, capsys):
    doc = base_doc()
    doc["bodies"]["right_wing"]["inertia"][0][1] = 1e-4
    path = tmp_path / "bad.toml"
    path.write_text(tomli_w.dumps(doc))
    rc = main(["validate", str(path)])
    cap = capsys.readouterr()
    assert rc == 2
    assert "Traceback" not in cap.err and "Traceback" not in cap.out
    assert str(path) in cap.err and "bodies.right_wing.inertia" in cap.err and "symmetric" in cap.err
    assert len(cap.err.strip().splitlines()) == 1


def test_cli_validate_bad_file_subprocess(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text("[vehicle\nname = 3\n")
    proc = subprocess.run([sys.executable, "-m", "ornithopter.cli", "validate", str(path)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode != 0
    assert "Traceback" not in proc.stderr
    assert str(path) in proc.stderr and "malformed TOML" in proc.stderr


# ------------------------------------------------------------- documentation
def test_docs_example_vehicle_loads(tmp_path, capsys):
    """The three-body example of docs/vehicle-files.md is a valid vehicle and validates as shown."""
    import re
    from pathlib import Path

    doc = Path(__file__).resolve().parents[1] / "docs" / "vehicle-files.md"
    text = doc.read_text(encoding="utf-8")
    block = re.search(r"```toml\n(.*?)```", text, re.S).group(1)
    path = tmp_path / "simple_flapper.toml"
    path.write_text(block, encoding="utf-8")
    v = load_vehicle(path)
    assert v.body_names == ("fuselage", "right_wing", "left_wing") and v.n_joints == 2
    assert main(["validate", str(path)]) == 0
    shown = re.search(r"```text\nsimple_flapper.toml: OK\n(.*?)```", text, re.S).group(1)
    assert capsys.readouterr().out.splitlines()[1:] == shown.rstrip("\n").splitlines()


# ------------------------------------------------------- one validation system
def _scenario_error(doc: dict) -> InputError:
    from ornithopter.scenario.schema import validate_document

    with pytest.raises(InputError) as info:
        validate_document({"scenario": {"name": "x"}, **doc})
    return info.value


@pytest.mark.parametrize("value, rule", [
    (2000.0, "must be a number in (0, 1000] Hz"),
    (10 ** 400, "must be a number in (0, 1000] Hz"),
    (math.nan, "must be finite (no NaN or inf)"),
    ("fast", "must be a number"),
    (True, "must be a number"),
])
def test_a_vehicle_key_and_a_scenario_key_of_one_limit_break_the_same_rule(tmp_path, value, rule):
    """stroke.frequency of a vehicle file and of a scenario file: one limit, one check, one message."""
    doc = base_doc()
    doc["stroke"]["frequency"] = value
    path = tmp_path / "bad.toml"
    path.write_text(tomli_w.dumps(doc), encoding="utf-8")
    with pytest.raises(InputError) as info:
        load_vehicle(path)
    vehicle_err = info.value
    scenario_err = _scenario_error({"stroke": {"frequency": value}})
    assert vehicle_err.key == scenario_err.key == "stroke.frequency"
    assert vehicle_err.rule == scenario_err.rule == rule
    assert str(vehicle_err) == f"{path}: {scenario_err}"


def test_the_file_schema_and_the_constructors_give_one_message_for_one_value():
    """A value refused in a file is refused with the same words by the dataclass (Python API)."""
    cases = [  # (document edit, constructor call, key of the constructor's error)
        (("bodies", "left_wing", "mass", -0.04), lambda: Body(name="b", mass=-0.04, com=(0, 0, 0), inertia=I_OK),
         "bodies.b.mass"),
        (("bodies", "left_wing", "com", [0.1, 0.2]), lambda: Body(name="b", mass=1.0, com=[0.1, 0.2], inertia=I_OK),
         "bodies.b.com"),
        (("bodies", "left_wing", "inertia", [[1e-3, 0, 0], [0, "big", 0], [0, 0, 1e-3]]),
         lambda: Body(name="b", mass=1.0, com=(0, 0, 0), inertia=[[1e-3, 0, 0], [0, "big", 0], [0, 0, 1e-3]]),
         "bodies.b.inertia[1][1]"),
        (("stroke", "amplitude", 4.0), lambda: Stroke(joints=("q",), amplitude=4.0), "stroke.amplitude"),
    ]
    for (*where, value), build, key in cases:
        doc = base_doc()
        table = doc
        for k in where[:-1]:
            table = table[k]
        table[where[-1]] = value
        with pytest.raises(InputError) as from_file:
            vehicle_from_dict(doc)
        with pytest.raises(InputError) as from_python:
            build()
        assert from_python.value.key == key
        assert from_file.value.rule == from_python.value.rule, (from_file.value, from_python.value)
        assert from_file.value.value == from_python.value.value


def test_a_misspelt_required_key_is_reported_as_unknown_with_the_right_spelling(tmp_path):
    doc = base_doc()
    doc["bodies"]["left_wing"]["mas"] = doc["bodies"]["left_wing"].pop("mass")
    err = load_bad(tmp_path, doc)
    check(err, "bodies.left_wing.mas", None, "unknown key", "did you mean 'mass'")
    # the scenario and study schemas follow the same rule (before: "scenario.name: required key is missing")
    from ornithopter.scenario import loads_scenario
    from ornithopter.studies.schema import validate_study

    with pytest.raises(InputError) as info:
        loads_scenario("[scenario]\nnme = 'x'\n", file="s.toml")
    assert str(info.value) == ("s.toml: scenario.nme = 'x': unknown key (did you mean 'name'? allowed keys: "
                               "description, duration, name, vehicle)")
    with pytest.raises(InputError) as info:
        validate_study({"study": {"nam": "s", "design": "one_at_a_time"},
                        "parameters": [{"name": "stroke.amplitude", "values": [0.5]}]})
    assert info.value.key == "study.nam" and "did you mean 'name'" in str(info.value)


def test_a_missing_key_is_an_error_without_a_value_in_every_schema(tmp_path):
    doc = base_doc()
    del doc["surfaces"]["tail"]["stations"][1]["chord"]
    err = load_bad(tmp_path, doc)
    check(err, "surfaces.tail.stations[1].chord", None, "required key is missing")
    assert err.has_value is False and err.value is None
    assert str(err) == f"{tmp_path / 'bad.toml'}: surfaces.tail.stations[1].chord: required key is missing"


def test_rule_only_errors_keep_no_value_through_pickling_with_file_and_with_key():
    import pickle

    err = InputError.rule_only("bodies.x.mass", "required key is missing")
    assert (err.has_value, err.value, str(err)) == (False, None, "bodies.x.mass: required key is missing")
    named = err.with_file("v.toml")
    assert str(named) == "v.toml: bodies.x.mass: required key is missing" and not named.has_value
    again = pickle.loads(pickle.dumps(named))
    assert str(again) == str(named) and again.has_value is False and again.file == "v.toml"
    moved = named.with_key("vehicle.bodies.x.mass")
    assert str(moved) == "v.toml: vehicle.bodies.x.mass: required key is missing"
    # None is a value like any other
    assert str(InputError("k", None, "must be a number")) == "k = None: must be a number"


def test_a_missing_key_in_mjcf_metadata_is_named_without_a_value(tmp_path):
    import re

    from ornithopter.vehicle.exchange import to_mjcf

    text = to_mjcf(slow_hawk())
    text, n = re.subn(r"&quot;amplitude&quot;:[^,}]*,", "", text)
    assert n == 1
    path = tmp_path / "hawk.xml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(InputError) as info:
        load_vehicle(path)
    assert str(info.value) == f"{path}: ornithopter_vehicle: stroke.amplitude: required key is missing"


def test_vehicle_io_and_exchange_import_no_cycle():
    """exchange (MJCF/URDF) and io (format dispatch) both take the dict converters from the schema module."""
    import ast
    from pathlib import Path

    import ornithopter.vehicle.exchange as exchange

    tree = ast.parse(Path(exchange.__file__).read_text(encoding="utf-8"))
    imported = {node.module for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)}
    assert "io" not in imported and "_schema" in imported


def test_constructor_joint_without_parent_names_the_missing_parent():
    joint = RevoluteJoint(name="q", axis=(0, 0, 1), origin=(0, 0, 0))
    with pytest.raises(InputError) as info:
        Body(name="b", mass=1.0, com=(0, 0, 0), inertia=I_OK, joint=joint)
    assert str(info.value) == "bodies.b.parent: a body has a joint exactly when it has a parent"
    assert not info.value.has_value
