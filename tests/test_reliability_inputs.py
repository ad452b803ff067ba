"""Reliability of the input readers: sizes bounded before work, physical ranges, degenerate and mis-scaled logs.

Every class here is refused through the command line with exit status 2 and one
line naming the file, the key (or column), the value and the rule, before any
work (docs/inputs.md); the largest allowed inputs are accepted.
"""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import tomli_w

from ornithopter.cli import main
from ornithopter.cli.validate import summary
from ornithopter.errors import InputError
from ornithopter.limits import LIMITS, Limit
from ornithopter.scenario import default_scenario
from ornithopter.studies import loads_study, run_study
from ornithopter.studies.runner import failure_counts, failure_summary
from ornithopter.sysid import read_log
from ornithopter.sysid import log as log_module
from ornithopter.sysid.log import check_log_information
from ornithopter.vehicle import load_vehicle, slow_hawk
from ornithopter.vehicle.exchange import loads_mjcf, loads_urdf, to_mjcf, to_urdf
from ornithopter.vehicle.io import loads_vehicle

MAX_BODIES = int(LIMITS["bodies"].high)
MAX_DEPTH = int(LIMITS["tree_depth"].high)
INERTIA = [[0.001, 0.0, 0.0], [0.0, 0.001, 0.0], [0.0, 0.0, 0.001]]


def _refused(capsys, argv, *words) -> str:
    """Run the CLI; assert exit 2 and one line on stderr holding ``words``; return the line."""
    rc = main([str(a) for a in argv])
    err = capsys.readouterr().err.strip()
    assert rc == 2, err
    lines = err.splitlines()
    assert len(lines) == 1, err
    for w in words:
        assert w in lines[0], lines[0]
    return lines[0]


# ------------------------------------------------------------------ trees of any size
def tree_doc(n: int, depth: int = 1) -> dict:
    """A vehicle of ``n`` bodies: a chain of ``depth`` joints from the root, the other bodies on the root."""
    bodies = {"b0": {"mass": 1.0, "com": [0.0, 0.0, 0.0], "inertia": [[0.01, 0, 0], [0, 0.01, 0], [0, 0, 0.01]]}}
    for i in range(1, n):
        bodies[f"b{i}"] = {"parent": f"b{i - 1}" if 1 < i <= depth else "b0", "mass": 0.1, "com": [0.05, 0, 0],
                           "inertia": INERTIA, "joint": {"name": f"q{i}", "axis": [0, 1, 0] if i % 2 else [0, 0, 1],
                                                         "origin": [0.1, 0.0, 0.0]}}
    return {"vehicle": {"name": "tree"}, "bodies": bodies}


def mjcf_star(n: int) -> str:
    """MJCF of a root with ``n - 1`` hinged children (no vehicle is built to write it)."""
    inertial = '<inertial pos="0 0 0" mass="0.1" diaginertia="0.001 0.001 0.001"/>'
    kids = "".join(f'<body name="b{i}" pos="0.1 0 0"><joint name="q{i}" type="hinge"/>{inertial}</body>'
                   for i in range(1, n))
    return f'<mujoco><worldbody><body name="b0"><freejoint/>{inertial}{kids}</body></worldbody></mujoco>'


def mjcf_chain(n: int) -> str:
    inertial = '<inertial pos="0 0 0" mass="0.1" diaginertia="0.001 0.001 0.001"/>'
    opening = "".join(f'<body name="b{i}" pos="0.1 0 0">' + (f'<joint name="q{i}" type="hinge"/>' if i else "")
                      + inertial for i in range(n))
    return f"<mujoco><worldbody>{opening}{'</body>' * n}</worldbody></mujoco>"


def urdf_chain(n: int, star: bool = False) -> str:
    inertial = ('<inertial><mass value="0.1"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" '
                'izz="0.001"/></inertial>')
    links = "".join(f'<link name="b{i}">{inertial}</link>' for i in range(n))
    joints = "".join(f'<joint name="q{i}" type="continuous"><parent link="b{0 if star else i - 1}"/>'
                     f'<child link="b{i}"/><origin xyz="0.1 0 0"/></joint>' for i in range(1, n))
    return f'<robot name="t">{links}{joints}</robot>'


@pytest.mark.parametrize("fmt", ["toml", "mjcf", "urdf"])
def test_more_bodies_than_the_limit_are_refused_before_any_body_is_checked(tmp_path, capsys, fmt):
    n = 10 * MAX_BODIES  # 2560 bodies: checking them would take minutes; the count alone is refused at once
    path = tmp_path / {"toml": "big.toml", "mjcf": "big.xml", "urdf": "big.urdf"}[fmt]
    text = {"toml": lambda: tomli_w.dumps(tree_doc(n)), "mjcf": lambda: mjcf_star(n),
            "urdf": lambda: urdf_chain(n, star=True)}[fmt]()
    path.write_text(text, encoding="utf-8")
    line = _refused(capsys, ["validate", path], str(path), f"more than {MAX_BODIES} bodies", "limit 'bodies'",
                    "merge rigidly connected bodies")
    assert str(n) in line


@pytest.mark.parametrize("fmt", ["toml", "mjcf", "urdf"])
def test_a_chain_deeper_than_the_limit_is_refused_naming_the_body(tmp_path, capsys, fmt):
    n = MAX_DEPTH + 2  # the last body is MAX_DEPTH + 1 joints below the root
    path = tmp_path / {"toml": "deep.toml", "mjcf": "deep.xml", "urdf": "deep.urdf"}[fmt]
    text = {"toml": lambda: tomli_w.dumps(tree_doc(n, depth=n - 1)), "mjcf": lambda: mjcf_chain(n),
            "urdf": lambda: urdf_chain(n)}[fmt]()
    path.write_text(text, encoding="utf-8")
    _refused(capsys, ["validate", path], str(path), f"b{n - 1}", f"{MAX_DEPTH + 1} joints below the root",
             "limit 'tree_depth'")


def test_a_thousand_deep_xml_chain_is_an_input_error_not_a_recursion_error():
    for text, loader in ((mjcf_chain(1000), loads_mjcf), (urdf_chain(1000), loads_urdf)):
        with pytest.raises(InputError, match="limit 'bodies'"):
            loader(text)


def _with_stack_room(frames: int, fn):
    """Call ``fn`` with the recursion limit only ``frames`` above the current depth."""
    depth = 0
    f = sys._getframe()
    while f is not None:
        depth, f = depth + 1, f.f_back
    old = sys.getrecursionlimit()
    sys.setrecursionlimit(depth + frames)
    try:
        return fn()
    finally:
        sys.setrecursionlimit(old)


def test_tree_walks_are_iterative():
    """The deepest allowed chain is read and printed with fewer free stack frames than it has bodies."""
    v = loads_vehicle(tomli_w.dumps(tree_doc(MAX_DEPTH + 1, depth=MAX_DEPTH)))
    text_mjcf, text_urdf = to_mjcf(v), to_urdf(v)
    room = MAX_DEPTH // 2  # a recursive walk needs one frame per body
    lines = _with_stack_room(room, lambda: summary(v)).splitlines()
    assert lines[-1].strip().startswith(f"- b{MAX_DEPTH}:") and lines[-1].startswith("  " * (MAX_DEPTH + 1))
    assert _with_stack_room(room + 40, lambda: loads_urdf(text_urdf)) == v
    assert _with_stack_room(room + 40, lambda: loads_mjcf(text_mjcf)) == v


@pytest.mark.slow
@pytest.mark.parametrize("fmt", ["toml", "mjcf", "urdf"])
def test_the_largest_allowed_tree_validates(tmp_path, capsys, fmt):
    """256 bodies, a chain 64 deep among them: accepted in every format.

    benchmarks/bench_inputs.py times it, and its growth with the body count.
    """
    v = loads_vehicle(tomli_w.dumps(tree_doc(MAX_BODIES, depth=MAX_DEPTH)))
    path = tmp_path / {"toml": "v.toml", "mjcf": "v.xml", "urdf": "v.urdf"}[fmt]
    path.write_text({"toml": lambda: tomli_w.dumps(tree_doc(MAX_BODIES, depth=MAX_DEPTH)),
                     "mjcf": lambda: to_mjcf(v), "urdf": lambda: to_urdf(v)}[fmt](), encoding="utf-8")
    assert main(["validate", str(path)]) == 0
    out = capsys.readouterr().out
    assert f"{MAX_BODIES} bodies, {MAX_BODIES - 1} revolute joints" in out
    assert load_vehicle(path) == v


def test_the_mass_matrix_check_agrees_with_the_dense_assembly():
    """The whole-vehicle check assembles M from each body's ancestor columns: equal to the dense sum J^T I J."""
    from ornithopter.dynamics import Model

    v = loads_vehicle(tomli_w.dumps(tree_doc(12, depth=5)))
    from ornithopter.vehicle.description import mass_matrix_at

    theta = np.linspace(-1.0, 1.3, v.n_joints)
    q = np.concatenate([[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0], theta])
    np.testing.assert_allclose(mass_matrix_at(v.bodies, theta), Model(v).mass_matrix(q), rtol=1e-10, atol=1e-12)


# ------------------------------------------------------------------ file sizes
@pytest.mark.parametrize("argv, limit", [
    (["validate", "{f}"], "vehicle_file_bytes"),
    (["simulate", "--scenario", "{f}", "--output", "{out}"], "scenario_file_bytes"),
    (["sweep", "{f}", "--output", "{out}"], "study_file_bytes"),
])
def test_oversized_input_files_are_refused_before_they_are_read(tmp_path, capsys, argv, limit):
    f = tmp_path / "huge.toml"
    f.write_bytes(b"#" * (int(LIMITS[limit].high) + 1))
    out = tmp_path / "out"
    _refused(capsys, [a.format(f=f, out=out) for a in argv], str(f), "size =", f"limit '{limit}'")
    assert not out.exists()


# ------------------------------------------------------------------ physical floors, metadata types
@pytest.mark.parametrize("edit, words", [
    (lambda d: d["bodies"]["fuselage"].__setitem__("mass", 1e-320), ["bodies.fuselage.mass", "[1e-12, 1e4] kg"]),
    (lambda d: d["bodies"]["fuselage"].__setitem__("inertia", [[1e-30, 0, 0], [0, 1e-30, 0], [0, 0, 1e-30]]),
     ["bodies.fuselage.inertia", "principal moments must be at least 1e-24 kg m^2"]),
])
def test_masses_and_inertias_below_the_floor_are_refused(tmp_path, capsys, edit, words):
    from ornithopter.vehicle import vehicle_to_dict

    doc = vehicle_to_dict(slow_hawk())
    edit(doc)
    path = tmp_path / "tiny.toml"
    path.write_text(tomli_w.dumps(doc), encoding="utf-8")
    _refused(capsys, ["validate", path], str(path), *words)


@pytest.mark.parametrize("fmt", ["mjcf", "urdf"])
@pytest.mark.parametrize("key, value, rule", [
    ("body_order", 3, "must be a list of body names"), ("body_order", True, "must be a list of body names"),
    ("body_order", [1, 2], "must be a body name"), ("name", 7, "must be a string"),
    ("surfaces", [], "must be a table of surface tables"), ("stroke", 1.5, "must be a stroke table or null"),
    ("format", True, "unknown ornithopter metadata format"), ("bodyorder", [], "did you mean 'body_order'"),
])
def test_embedded_metadata_of_the_wrong_type_is_an_input_error(tmp_path, capsys, fmt, key, value, rule):
    text = to_mjcf(slow_hawk()) if fmt == "mjcf" else to_urdf(slow_hawk())
    pattern = r'data="([^"]*)"' if fmt == "mjcf" else r"<ornithopter_vehicle[^>]*>(.*)</ornithopter_vehicle>"
    raw = re.search(pattern, text, re.S).group(1)
    meta = json.loads(raw.replace("&quot;", '"'))
    meta[key] = value
    body = json.dumps(meta)
    new = text.replace(raw, body.replace('"', "&quot;") if fmt == "mjcf" else body)
    path = tmp_path / ("v.xml" if fmt == "mjcf" else "v.urdf")
    path.write_text(new, encoding="utf-8")
    _refused(capsys, ["validate", path], str(path), "ornithopter_vehicle", key, rule)


# ------------------------------------------------------------------ studies
STUDY = '[study]\nname = "s"\ndesign = "{design}"\n{extra}\n[run]\nanalysis = "trim"\nfloquet = false\n'
PAR = '[[parameters]]\nname = "{name}"\n{spec}\n'


def _values(n, start):
    return "values = [" + ", ".join(f"{start + 1e-4 * i:.6f}" for i in range(n)) + "]"


@pytest.mark.parametrize("text, words", [
    (STUDY.format(design="monte_carlo", extra="cases = 10000000")
     + PAR.format(name="flight.airspeed", spec='distribution = "uniform"\nlow = 4.0\nhigh = 6.0'),
     ["study.cases = 10000000", "more than 1000000 cases (limit 'cases'", "use fewer cases"]),
    (STUDY.format(design="full_factorial", extra="")
     + PAR.format(name="flight.airspeed", spec="start = 4.0\nstop = 6.0\nnum = 10000000"),
     ["parameters[0].num = 10000000", "limit 'cases'"]),
    (STUDY.format(design="full_factorial", extra="")
     + PAR.format(name="flight.airspeed", spec="start = 4.0\nstop = 6.0\nnum = 4000")
     + PAR.format(name="stroke.frequency", spec="start = 4.0\nstop = 5.0\nnum = 4000"),
     ["study.design = 'full_factorial'", "4000 x 4000 = 16000000 cases", "limit 'cases'"]),
    (STUDY.format(design="full_factorial", extra="")
     + "".join(PAR.format(name=n, spec=_values(1000, s)) for n, s in
               (("flight.airspeed", 4.0), ("stroke.frequency", 4.0), ("stroke.amplitude", 0.5))),
     ["1000 x 1000 x 1000 = 1000000000 cases", "limit 'cases'"]),
    (STUDY.format(design="one_at_a_time", extra="")
     + PAR.format(name="flight.airspeed", spec="start = 4.0\nstop = 6.0\nnum = 1000000")
     + PAR.format(name="stroke.frequency", spec="start = 4.0\nstop = 5.0\nnum = 1000000"),
     ["one_at_a_time", "about 2000001 cases", "limit 'cases'"]),
    (STUDY.format(design="one_at_a_time", extra="")   # counted exactly once laid out: the nominal case and 2 x 500000
     + PAR.format(name="flight.airspeed", spec="start = 4.0\nstop = 6.0\nnum = 500000")
     + PAR.format(name="stroke.frequency", spec="start = 4.0\nstop = 5.0\nnum = 500000"),
     ["one_at_a_time", "the grids make 1000001 cases", "limit 'cases'"]),
    (STUDY.format(design="monte_carlo", extra="cases = 2")
     + PAR.format(name="bodies.fuselage.mass", spec='distribution = "lognormal"\nmedian = 0.3\nsigma = 1e9'),
     ["parameters[0].sigma = 1000000000.0", "outside the physical range of bodies.fuselage.mass", "1e-06"]),
    (STUDY.format(design="monte_carlo", extra="cases = 2")
     + PAR.format(name="bodies.fuselage.mass", spec='distribution = "normal"\nmean = 0.3\nstd = 0.2'),
     ["parameters[0].std = 0.2", "probability 0.0668 outside", "limit 'mass'"]),
    (STUDY.format(design="monte_carlo", extra="cases = 2")
     + PAR.format(name="bodies.fuselage.mass", spec='mode = "scale"\ndistribution = "uniform"\nlow = -0.5\n'
                                                   'high = 1.5'),
     ["parameters[0].low = -0.5", "scale factors"]),
    (STUDY.format(design="one_at_a_time", extra="")
     + PAR.format(name="bodies.tail_pitch.mass", spec="values = [-0.01]"),
     ["parameters[0].values = [-0.01]", "-0.01 is outside the physical range of bodies.tail_pitch.mass"]),
    (STUDY.format(design="one_at_a_time", extra="")
     + PAR.format(name="flight.airspeed", spec="start = -4.0\nstop = 6.0\nnum = 3"),
     ["parameters[0].start = -4.0", "limit 'airspeed'"]),
    (STUDY.format(design="monte_carlo", extra="cases = 2").replace("design", "desing")
     + PAR.format(name="flight.airspeed", spec='distribution = "uniform"\nlow = 4.0\nhigh = 6.0'),
     ["study.desing = 'monte_carlo'", "unknown key (did you mean 'design'?"]),
])
def test_studies_too_large_or_outside_the_physical_ranges_are_refused_at_load(tmp_path, capsys, text, words):
    path = tmp_path / "study.toml"
    path.write_text(text, encoding="utf-8")
    out = tmp_path / "out"
    _refused(capsys, ["sweep", path, "--output", out, "--serial"], str(path), *words)
    assert not out.exists()


def test_a_grid_at_the_case_limit_is_laid_out_with_progress():
    n = int(LIMITS["cases"].high) // 1000
    text = (STUDY.format(design="full_factorial", extra="")
            + PAR.format(name="flight.airspeed", spec=f"start = 4.0\nstop = 6.0\nnum = {n}")
            + PAR.format(name="stroke.frequency", spec="start = 4.0\nstop = 5.0\nnum = 1000"))
    seen = []
    from ornithopter.studies.study import study_from_dict
    from ornithopter.validation import parse_toml

    study = study_from_dict(parse_toml(text, "s.toml"), progress=seen.append)
    assert study.n_cases == int(LIMITS["cases"].high) == sum(seen)
    np.testing.assert_array_equal(study.values[0], [4.0, 4.0])
    np.testing.assert_array_equal(study.values[1], [4.0, 4.0 + 1.0 / 999])  # the last parameter varies fastest
    np.testing.assert_array_equal(study.values[-1], [6.0, 5.0])


def test_monte_carlo_draws_are_those_of_each_case_seed():
    """The vectorised layout draws what case k's own generator gives (docs/sweeps.md: per-case seeds)."""
    from ornithopter.studies.study import case_seed

    text = (STUDY.format(design="monte_carlo", extra="cases = 50\nseed = 7")
            + PAR.format(name="flight.airspeed", spec='distribution = "normal"\nmean = 5.0\nstd = 0.1')
            + PAR.format(name="bodies.fuselage.mass", spec='mode = "scale"\ndistribution = "lognormal"\n'
                                                         'median = 1.0\nsigma = 0.05'))
    study = loads_study(text)
    from scipy import stats

    for k in (0, 17, 49):
        u = np.random.default_rng(case_seed(7, k)).random(2)
        assert study.values[k, 0] == stats.norm(5.0, 0.1).ppf(u[0])
        assert study.values[k, 1] == stats.lognorm(s=0.05, scale=1.0).ppf(u[1])


def test_a_study_whose_cases_all_fail_counts_the_reasons(tmp_path):
    text = (STUDY.format(design="full_factorial", extra="")
            + PAR.format(name="bodies.tail_pitch.inertia[0][0]", spec="values = [1.0, 2.0]"))
    study = loads_study(text)
    table = run_study(study, serial=True)
    # both cases break the triangle inequality of the tail's inertia (inside the range of an inertia entry)
    assert failure_counts(table) == {"invalid": 2} == table.attrs["failures"]
    assert failure_summary(table).startswith("invalid 2 (case 0: ") and "triangle inequality" in failure_summary(table)
    assert failure_counts(table[table["status"] == "completed"]) == {}


# ------------------------------------------------------------------ flight logs
SC = default_scenario()


def log_frame(n: int = 500, dt: float = 0.002) -> pd.DataFrame:
    """A synthetic flapping-flight log: pitch and q kinematically consistent, in SI units."""
    t = np.arange(n) * dt
    w = 2 * np.pi * SC.frequency
    return pd.DataFrame({"t_s": t, "u_m_s": 5.0 + 0.2 * np.cos(w * t), "w_m_s": 0.3 * np.sin(w * t + 0.4),
                         "q_rad_s": 0.05 * w * np.cos(w * t), "pitch_rad": 0.1 + 0.05 * np.sin(w * t),
                         "altitude_m": 50.0 + 0.01 * np.sin(w * t), "theta11_rad": 0.3 + 0.6 * np.sin(w * t),
                         "theta12_rad": 0.3 + 0.6 * np.sin(w * t)})


def _edit(name):
    def ms(d):
        d["t_s"] *= 1000.0

    def spacing(d):
        d["t_s"] *= 1e300

    def zero(d):
        d["w_m_s"] = 0.0

    def cell(d):
        d.loc[10, "u_m_s"] = 1e308

    def degrees(d):
        d["pitch_rad"] = np.degrees(d["pitch_rad"])
        d["q_rad_s"] = np.degrees(d["q_rad_s"])

    def q_degrees(d):
        d["q_rad_s"] = np.degrees(d["q_rad_s"])

    def pitch_degrees_small(d):   # a small pitch motion in degrees: inside the pitch range, 57.3 times what q says
        w = 2 * np.pi * SC.frequency
        d["pitch_rad"] = np.degrees(0.01 + 0.005 * np.sin(w * d["t_s"]))
        d["q_rad_s"] = 0.005 * w * np.cos(w * d["t_s"])

    return {"ms": ms, "spacing": spacing, "zero": zero, "cell": cell, "degrees": degrees, "q_degrees": q_degrees,
            "pitch_degrees_small": pitch_degrees_small}[name]


@pytest.mark.parametrize("method", ["output_error", "periodic", "equation_error"])
def test_the_clean_synthetic_log_passes_the_information_check(tmp_path, method):
    path = tmp_path / "log.csv"
    log_frame().to_csv(path, index=False)
    check_log_information(read_log(path, vehicle=SC.vehicle), SC, ["aero.wing_lift_scale"], method=method)


@pytest.mark.parametrize("case, column, words", [
    ("ms", "t_s", ["samples per flap period", "t_s must be in seconds", "limit 'log_samples_per_period'"]),
    ("spacing", "t_s", ["sampling step must be a number in [1e-6, 10] s", "limit 'log_step'"]),
    ("zero", "w_m_s", ["all 500 samples 0", "a fitted channel must vary"]),
    ("cell", "u_m_s", ["= 1e+308", "[-1000, 1000] m/s", "row 12"]),
    ("degrees", "pitch_rad", ["[-1.570796, 1.570796] rad", "most likely in degrees"]),
    ("q_degrees", "q_rad_s", ["q_rad_s is in degrees per second"]),
    ("pitch_degrees_small", "pitch_rad", ["pitch_rad is in degrees"]),
])
def test_degenerate_and_mis_scaled_logs_are_refused_before_the_fit(tmp_path, capsys, case, column, words):
    frame = log_frame()
    _edit(case)(frame)
    path = tmp_path / "log.csv"
    frame.to_csv(path, index=False)
    out = tmp_path / "out"
    with pytest.raises(InputError) as info:
        check_log_information(read_log(path, vehicle=SC.vehicle), SC, ["aero.wing_lift_scale"])
    assert info.value.file == str(path) and info.value.key == column
    for w in words:
        assert w in str(info.value), str(info.value)
    _refused(capsys, ["identify", "--log", path, "--free", "aero.wing_lift_scale", "--output", out, "--quiet"],
             str(path), f"{column} ", *words)
    assert not out.exists()


def test_fewer_informative_residuals_than_unknowns_is_refused_naming_the_rule(tmp_path, capsys):
    frame = log_frame()
    frame.loc[3:, "pitch_rad"] = np.nan   # 3 samples of pitch left: 1 parameter + 4 initial states per segment
    path = tmp_path / "log.csv"
    frame.to_csv(path, index=False)
    words = ["pitch_rad = '3 informative residuals'", "needs at least as many as its", "unknowns"]
    with pytest.raises(InputError) as info:
        check_log_information(read_log(path), SC, ["aero.wing_lift_scale"], channels=["pitch_rad"])
    assert all(w in str(info.value) for w in words), str(info.value)
    _refused(capsys, ["identify", "--log", path, "--free", "aero.wing_lift_scale", "--channels", "pitch_rad",
                      "--output", tmp_path / "out", "--quiet"], str(path), *words)


@pytest.mark.parametrize("limit, value, words", [
    ("log_rows", 100, ["rows = 500", "more than 100 samples (rows)", "limit 'log_rows'"]),
    ("log_cells", 1000, ["rows x columns = 4000", "limit 'log_cells'", "keep only the channels"]),
    ("log_file_bytes", 1000, ["size =", "limit 'log_file_bytes'", "cut the log"]),
])
def test_log_sizes_are_refused_before_the_log_is_parsed(tmp_path, capsys, monkeypatch, limit, value, words):
    path = tmp_path / "log.csv"
    log_frame().to_csv(path, index=False)
    monkeypatch.setitem(LIMITS, limit, Limit(LIMITS[limit].low, value, "-", LIMITS[limit].what, "", integer=True,
                                             fix=LIMITS[limit].fix))
    parsed = []
    monkeypatch.setattr(pd, "read_csv", lambda *a, **k: parsed.append(a) or pytest.fail("parsed"))
    _refused(capsys, ["identify", "--log", path, "--free", "aero.wing_lift_scale", "--output", tmp_path / "out",
                      "--quiet"], str(path), *words)
    assert not parsed


def test_logs_are_read_in_chunks_into_the_same_numbers(tmp_path, monkeypatch):
    frame = log_frame(503)
    frame.loc[7, "w_m_s"] = np.nan
    path = tmp_path / "log.csv"
    frame.to_csv(path, index=False, na_rep="")
    whole = read_log(path)
    monkeypatch.setattr(log_module, "_CHUNK_ROWS", 7)
    chunked = read_log(path)
    np.testing.assert_array_equal(whole.t, chunked.t)
    assert whole.names == chunked.names
    for c in whole.names:
        np.testing.assert_array_equal(whole[c], chunked[c])
    assert np.isnan(chunked["w_m_s"][7]) and len(chunked) == 503
    bad = path.read_text().splitlines()
    bad[300] = bad[300].replace(bad[300].split(",")[2], "x", 1)
    path.write_text("\n".join(bad) + "\n")
    with pytest.raises(InputError, match=r"not a number \(row 301\)"):
        read_log(path)
