"""Fuzzed loaders: mutated vehicle, scenario, state, study, log and MJCF/URDF files give a result or an InputError.

Each test mutates a real input file, structurally (keys deleted or added, values
replaced by huge, tiny, negative, non-finite, ``10**400``, string, list or table
values, numbers scaled, tables swapped or wrapped) or textually (bytes flipped,
deleted or inserted, the file truncated, a line duplicated, a byte-order mark
added), loads it, and asserts that

- only :class:`~ornithopter.errors.InputError` escapes the loader, its message
  one line that names the file;
- an accepted study has at most ``LIMITS["cases"]`` cases, every value finite and
  inside its parameter's physical range; an accepted flight log holds finite
  channels inside their ranges and its information check
  (:func:`~ornithopter.sysid.log.check_log_information`) refuses or accepts it
  cleanly for every method; type-confused MJCF/URDF metadata is refused cleanly;
- an accepted vehicle builds a :class:`~ornithopter.dynamics.Model` whose mass
  matrix is finite, symmetric and positive definite at zero and at random joint
  angles; an accepted scenario builds its flight setup; an accepted state gives
  finite equations of motion, written as strict JSON.

Runs are derandomized (the same examples on every run; ``tools/fuzz.py --seed N``
draws others). The number of examples
per test comes from ``ORNITHOPTER_FUZZ_EXAMPLES`` (default 250, about 15 s for the
whole file on one core); the release run is ``python tools/fuzz.py`` (10 000
mutations in all, docs/inputs.md records the last one).
"""

from __future__ import annotations

import copy
import json
import math
import os
import re
import tomllib
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
import tomli_w
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ornithopter.cli.eom import evaluate, read_state, read_tau, strict_json
from ornithopter.dynamics import Model
from ornithopter.errors import InputError
from ornithopter.scenario import DEFAULT_SCENARIO_FILE, load_scenario
from ornithopter.vehicle import DEFAULT_VEHICLE_FILE, load_vehicle, slow_hawk
from ornithopter.vehicle.exchange import to_mjcf, to_urdf

EXAMPLES = int(os.environ.get("ORNITHOPTER_FUZZ_EXAMPLES", "250"))
#: Set (by ``tools/fuzz.py --seed``, with pytest's ``--hypothesis-seed``): draw other examples than the CI run's.
SEEDED = bool(os.environ.get("ORNITHOPTER_FUZZ_SEEDED"))
FUZZ = settings(max_examples=EXAMPLES, derandomize=not SEEDED, deadline=None, database=None, print_blob=True,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much,
                                       HealthCheck.function_scoped_fixture, HealthCheck.data_too_large])

#: Outcome counts by test (written as JSON to ORNITHOPTER_FUZZ_REPORT, when set, at the end of the session).
OUTCOMES: dict[str, Counter] = {}

VEHICLE_BYTES = DEFAULT_VEHICLE_FILE.read_bytes()
SCENARIO_BYTES = DEFAULT_SCENARIO_FILE.read_bytes()
STATE_BYTES = json.dumps({"p": [0.1, -0.2, 50.0, 0.99, 0.01, 0.1, 0.0, 0.3, 0.3, -0.3491, 0.0],
                          "v": [5.0, 0.0, 0.1, 0.0, 0.2, 0.0, 1.0, 1.0, 0.0, 0.0]}, indent=1).encode("utf-8")
TAU_BYTES = json.dumps({"tau": [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.01, 0.01, 0.0, 0.0]}).encode("utf-8")

# ------------------------------------------------------------------ mutation strategies
NASTY = [1e308, -1e308, 1e-308, 5e-324, -5e-324, 0, 0.0, -0.0, -1, -1.0, 1, 10 ** 400, -(10 ** 400), 2 ** 63,
         2 ** 64, float("nan"), float("inf"), -float("inf"), 1e6, 1e3, 1e-12, 1e200, "1.0", "", "nan", "slow_hawk",
         "theta11", "fuselage", "../", [], [0.0], [1e308] * 3, [10 ** 400] * 3, [1e200] * 3, [0.0, 0.0, 0.0],
         [[1e308, 0, 0], [0, 1e308, 0], [0, 0, 1e308]], [[0, 0, 0]] * 3, {}, {"x": 1.0}, True, False]
values = st.one_of(
    st.sampled_from(NASTY).map(copy.deepcopy),  # a fresh copy: later mutations must not edit NASTY
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-(10 ** 500), max_value=10 ** 500),
    st.text(max_size=6),
    st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=4),
)
keys = st.one_of(st.sampled_from(["mass", "com", "inertia", "joint", "parent", "axis", "name", "x", "stations",
                                  "duration", "strips", "frequency", "p", "v", "tau"]), st.text(min_size=1, max_size=6))
SCALES = [1e3, 1e-3, -1.0, 1e100, 1e-100, 0.0, 1e300]


def _nodes(doc, out=None, path=()):
    """Every (container, key) pair of a nested document."""
    out = [] if out is None else out
    items = doc.items() if isinstance(doc, dict) else enumerate(doc) if isinstance(doc, list) else ()
    for k, v in items:
        out.append((doc, k))
        _nodes(v, out, path + (k,))
    return out


@st.composite
def structural(draw, doc):
    """1 to 3 structural mutations of ``doc`` (a copy)."""
    doc = copy.deepcopy(doc)
    for _ in range(draw(st.integers(1, 3))):
        nodes = _nodes(doc)
        if not nodes:
            break
        container, key = draw(st.sampled_from(nodes))
        op = draw(st.sampled_from(["replace", "replace", "delete", "add", "scale", "swap", "wrap"]))
        if op == "replace":
            container[key] = draw(values)
        elif op == "delete":
            del container[key]
        elif op == "add":
            if isinstance(container, dict):
                container[draw(keys)] = draw(values)
            else:
                container.append(draw(values))
        elif op == "scale":
            x = container[key]
            if isinstance(x, (int, float)) and not isinstance(x, bool):
                f = draw(st.sampled_from(SCALES))
                try:
                    container[key] = x * (10 ** 400 if f == 1e300 and isinstance(x, int) else f)
                except OverflowError:  # a huge integer times a float
                    container[key] = x * 10 ** 400
        elif op == "swap":
            other, okey = draw(st.sampled_from(nodes))
            container[key], other[okey] = copy.deepcopy(other[okey]), copy.deepcopy(container[key])
        elif op == "wrap":
            container[key] = draw(st.sampled_from([[container[key]], {"x": container[key]}]))
    return doc


TOKENS = [b"\xef\xbb\xbf", b"=", b"[", b"]", b"[[", b"{", b"}", b'"', b"'", b"\n", b",", b".", b"1e400", b"nan",
          b"inf", b"-", b"9" * 400, b"\x00", b"\xff", b"\xc3", b"#", b"true", b"0x", b"1_0", b"\\u"]


@st.composite
def textual(draw, data: bytes):
    """1 to 3 textual mutations of ``data``."""
    data = bytearray(data)
    for _ in range(draw(st.integers(1, 3))):
        op = draw(st.sampled_from(["flip", "delete", "insert", "insert", "truncate", "bom", "duplicate"]))
        n = len(data)
        if op == "bom":
            data[:0] = b"\xef\xbb\xbf"
            continue
        if n == 0:
            data += draw(st.binary(max_size=8))
            continue
        i = draw(st.integers(0, n - 1))
        if op == "flip":
            data[i] ^= 1 << draw(st.integers(0, 7))
        elif op == "delete":
            del data[i:i + draw(st.integers(1, 16))]
        elif op == "insert":
            data[i:i] = draw(st.one_of(st.sampled_from(TOKENS), st.binary(min_size=1, max_size=8),
                                       st.text(min_size=1, max_size=4).map(lambda s: s.encode("utf-8"))))
        elif op == "truncate":
            del data[i:]
        elif op == "duplicate":
            start = data.rfind(b"\n", 0, i) + 1
            end = data.find(b"\n", i)
            end = n if end < 0 else end + 1
            data[end:end] = data[start:end]
    return bytes(data)


# ------------------------------------------------------------------ what must hold
def _dump_toml(doc) -> bytes | None:
    try:
        return tomli_w.dumps(doc).encode("utf-8")
    except (TypeError, ValueError):  # a mutation TOML cannot hold (e.g. a non-table at the top)
        return None


def _outcome(test: str, fn, path: Path):
    """Run a loader; return its result or None when it refused with a proper InputError."""
    counts = OUTCOMES.setdefault(test, Counter())
    try:
        result = fn(path)
    except InputError as exc:
        msg = str(exc)
        assert str(path) in msg, f"the message does not name the file: {msg}"
        assert "\n" not in msg, f"the message is not one line: {msg!r}"
        counts["refused"] += 1
        return None
    except Exception as exc:
        counts["escaped"] += 1
        raise AssertionError(f"{type(exc).__name__} escaped the loader: {exc}") from exc
    counts["accepted"] += 1
    return result


def _assert_spd_mass_matrices(vehicle, seed: int) -> None:
    model = Model(vehicle)
    rng = np.random.default_rng(seed)
    for k in range(3):
        theta = np.zeros(vehicle.n_joints) if k == 0 else rng.uniform(-np.pi, np.pi, vehicle.n_joints)
        M = model.mass_matrix(np.concatenate([[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0], theta]))
        assert np.isfinite(M).all(), "non-finite mass matrix"
        assert np.allclose(M, M.T, rtol=1e-10, atol=0.0), "asymmetric mass matrix"
        np.linalg.cholesky(M)  # raises LinAlgError when not positive definite


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return tmp_path_factory.mktemp("fuzz")


def _vehicle_case(folder: Path, test: str, data: bytes | None) -> None:
    if data is None:
        return
    path = folder / "vehicle.toml"
    path.write_bytes(data)
    vehicle = _outcome(test, load_vehicle, path)
    if vehicle is not None:
        _assert_spd_mass_matrices(vehicle, len(data))


def _scenario_case(folder: Path, test: str, data: bytes | None) -> None:
    if data is None:
        return
    (folder / "scenario").mkdir(exist_ok=True)  # alone in its folder: a vehicle path it names is no other file
    path = folder / "scenario" / "scenario.toml"
    path.write_bytes(data)
    scenario = _outcome(test, load_scenario, path)
    if scenario is not None:
        try:
            setup = scenario.setup()
        except InputError as exc:  # a rule that needs the built aerodynamics: still a clean refusal
            assert "\n" not in str(exc)
            return
        _assert_spd_mass_matrices(setup.vehicle, len(data))


MODEL = Model(slow_hawk())


def _state_case(folder: Path, test: str, data: bytes, tau: bytes = TAU_BYTES) -> None:
    path, tpath = folder / "state.json", folder / "tau.json"
    path.write_bytes(data)
    tpath.write_bytes(tau)
    n = MODEL.vehicle.n_joints
    state = _outcome(test, lambda p: read_state(str(p), n), path)
    if state is None:
        return
    tau_vec = read_tau(str(tpath), n)
    out = evaluate(MODEL, *state, tau_vec)
    text = json.dumps(strict_json(out), allow_nan=False)
    assert "NaN" not in text and "Infinity" not in text
    assert all(math.isfinite(x) for x in out["vdot"]), "non-finite accelerations from an accepted state"


# ------------------------------------------------------------------ the tests
@pytest.mark.slow
@FUZZ
@given(doc=structural(tomllib.loads(VEHICLE_BYTES.decode("utf-8"))))
def test_structural_mutations_of_the_vehicle_file(folder, doc):
    _vehicle_case(folder, "vehicle structural", _dump_toml(doc))


@FUZZ
@given(data=textual(VEHICLE_BYTES))
def test_textual_mutations_of_the_vehicle_file(folder, data):
    _vehicle_case(folder, "vehicle textual", data)


@FUZZ
@given(doc=structural(tomllib.loads(SCENARIO_BYTES.decode("utf-8"))))
def test_structural_mutations_of_the_scenario_file(folder, doc):
    _scenario_case(folder, "scenario structural", _dump_toml(doc))


@FUZZ
@given(data=textual(SCENARIO_BYTES))
def test_textual_mutations_of_the_scenario_file(folder, data):
    _scenario_case(folder, "scenario textual", data)


@FUZZ
@given(doc=structural(json.loads(STATE_BYTES)))
def test_structural_mutations_of_the_state_file(folder, doc):
    _state_case(folder, "state structural", json.dumps(doc).encode("utf-8"))


@FUZZ
@given(data=textual(STATE_BYTES))
def test_textual_mutations_of_the_state_file(folder, data):
    _state_case(folder, "state textual", data)


@FUZZ
@given(doc=structural(json.loads(TAU_BYTES)))
def test_structural_mutations_of_the_torque_file(folder, doc):
    path = folder / "tau_only.json"
    path.write_bytes(json.dumps(doc).encode("utf-8"))
    tau = _outcome("torque structural", lambda p: read_tau(str(p), MODEL.vehicle.n_joints), path)
    if tau is not None:
        assert np.isfinite(tau).all()


MJCF_BYTES = to_mjcf(slow_hawk()).encode("utf-8")
URDF_BYTES = to_urdf(slow_hawk()).encode("utf-8")
_NUMBER = re.compile(rb"-?\d+(\.\d+)?(e-?\d+)?")
_ODD_NUMBERS = [b"1e308", b"-1e308", b"1e400", b"nan", b"inf", b"-0", b"0", b"1" + b"0" * 400, b"1e-320", b"x"]


@st.composite
def numeric(draw, data: bytes):
    """1 to 3 numbers of an XML text replaced by huge, tiny, zero, non-finite or non-numeric tokens."""
    spans = [m.span() for m in _NUMBER.finditer(data)]
    out = bytearray(data)
    for _ in range(draw(st.integers(1, 3))):
        a, b = draw(st.sampled_from(spans))
        token = draw(st.sampled_from(_ODD_NUMBERS))
        out = out[:a] + token + out[b:]
        spans = [m.span() for m in _NUMBER.finditer(bytes(out))] or [(0, 0)]
    return bytes(out)


def _xml_vehicle_case(folder: Path, test: str, data: bytes, suffix: str) -> None:
    path = folder / f"vehicle{suffix}"
    path.write_bytes(data)
    vehicle = _outcome(test, load_vehicle, path)
    if vehicle is not None:
        _assert_spd_mass_matrices(vehicle, len(data))


@FUZZ
@given(data=st.one_of(textual(MJCF_BYTES), numeric(MJCF_BYTES)))
def test_mutations_of_an_mjcf_vehicle(folder, data):
    _xml_vehicle_case(folder, "mjcf", data, ".xml")


@FUZZ
@given(data=st.one_of(textual(URDF_BYTES), numeric(URDF_BYTES)))
def test_mutations_of_a_urdf_vehicle(folder, data):
    _xml_vehicle_case(folder, "urdf", data, ".urdf")


# ------------------------------------------------------------------ studies, flight logs, MJCF/URDF metadata
from ornithopter.limits import LIMITS  # noqa: E402
from ornithopter.scenario import default_scenario  # noqa: E402
from ornithopter.studies import load_study  # noqa: E402
from ornithopter.studies.paths import physical_range  # noqa: E402
from ornithopter.studies.study import STUDY_FOLDER  # noqa: E402
from ornithopter.sysid import read_log  # noqa: E402
from ornithopter.sysid.log import check_log_information  # noqa: E402

MC_STUDY_BYTES = (STUDY_FOLDER / "paper_monte_carlo_small.toml").read_bytes()
GRID_STUDY_BYTES = b"""[study]
name = "grid"
design = "full_factorial"
[run]
analysis = "trim"
[[parameters]]
name = "flight.airspeed"
start = 4.5
stop = 5.5
num = 3
[[parameters]]
name = "bodies.fuselage.mass"
mode = "scale"
values = [0.95, 1.0, 1.05]
[[parameters]]
name = "stroke.amplitude"
values = [0.55, 0.6]
"""
SCENARIO = default_scenario()


def _log_bytes() -> bytes:
    """A synthetic flapping-flight log (500 samples at 500 Hz; pitch and q kinematically consistent)."""
    t = np.arange(500) * 0.002
    w = 2 * np.pi * SCENARIO.frequency
    pitch = 0.1 + 0.05 * np.sin(w * t)
    cols = {"t_s": t, "u_m_s": 5.0 + 0.2 * np.cos(w * t), "w_m_s": 0.3 * np.sin(w * t + 0.4),
            "q_rad_s": 0.05 * w * np.cos(w * t), "pitch_rad": pitch, "altitude_m": 50.0 + 0.01 * np.sin(w * t),
            "theta11_rad": 0.3 + 0.6 * np.sin(w * t), "theta12_rad": 0.3 + 0.6 * np.sin(w * t)}
    lines = [",".join(cols)] + [",".join(f"{cols[c][k]:.10g}" for c in cols) for k in range(t.size)]
    return ("\n".join(lines) + "\n").encode("utf-8")


LOG_BYTES = _log_bytes()


def _log_table(data: bytes) -> list[list[str]]:
    return [line.split(",") for line in data.decode("utf-8").splitlines()]


CELLS = ["1e308", "-1e308", "1e400", "nan", "inf", "-inf", "", "0", "-0", "1" + "0" * 400, "1e-320", "x", "57.3",
         "1000", "1e300", "0.001", '"1"', "1,2", "\x00"]


@st.composite
def log_mutations(draw, data: bytes):
    """1 to 3 mutations of a CSV log: cells replaced, columns renamed, dropped or made constant, time rescaled."""
    table = _log_table(data)
    for _ in range(draw(st.integers(1, 3))):
        op = draw(st.sampled_from(["cell", "cell", "column", "rename", "drop", "constant", "time", "rows"]))
        ncol = len(table[0])
        j = draw(st.integers(0, ncol - 1)) if ncol else 0
        if op == "cell" and len(table) > 1:
            i = draw(st.integers(1, len(table) - 1))
            if j < len(table[i]):
                table[i][j] = draw(st.one_of(st.sampled_from(CELLS), st.floats().map(repr)))
        elif op == "column" and ncol:
            factor = draw(st.sampled_from([1e3, 180 / np.pi, 1e-3, -1.0, 0.0, 1e300]))
            for row in table[1:]:
                if j < len(row):
                    try:
                        row[j] = repr(float(row[j]) * factor)
                    except ValueError:
                        pass
        elif op == "rename" and ncol:
            table[0][j] = draw(st.sampled_from(["t_ms", "pitch_deg", "q_rad_s", "t_s", "x", "eta0", "u_m_s",
                                                "force_state_0", "theta99_rad", ""]))
        elif op == "drop" and ncol:
            for row in table:
                if j < len(row):
                    del row[j]
        elif op == "constant" and ncol:
            value = draw(st.sampled_from(["0", "1", "nan", ""]))
            for row in table[1:]:
                if j < len(row):
                    row[j] = value
        elif op == "time":
            factor = draw(st.sampled_from([1e3, 1e-3, 1e300, 1e-300, -1.0, 10.0]))
            for row in table[1:]:
                try:
                    row[0] = repr(float(row[0]) * factor)
                except (ValueError, IndexError):
                    pass
        elif op == "rows" and len(table) > 2:
            keep = draw(st.integers(1, len(table) - 1))
            table = table[:keep]
    return ("\n".join(",".join(r) for r in table) + "\n").encode("utf-8")


def _study_case(folder: Path, test: str, data: bytes | None) -> None:
    if data is None:
        return
    path = folder / "study.toml"
    path.write_bytes(data)
    study = _outcome(test, load_study, path)
    if study is None:
        return
    assert 1 <= study.n_cases <= LIMITS["cases"].high
    assert np.isfinite(study.values).all(), "non-finite case values from an accepted study"
    for j, p in enumerate(study.parameters):  # every laid-out value is inside its parameter's physical range
        low, high, _ = physical_range(study.scenario, p.name, p.mode)
        assert (study.values[:, j] >= low).all() and (study.values[:, j] <= high).all(), p.name


def _log_case(folder: Path, test: str, data: bytes) -> None:
    path = folder / "log.csv"
    path.write_bytes(data)
    log = _outcome(test, lambda p: read_log(p, vehicle=SCENARIO.vehicle, n_force_states=0), path)
    if log is None:
        return
    for name, y in log.channels.items():  # an accepted log holds finite numbers in range (NaN: missing)
        assert not np.isinf(y).any() and (np.abs(y[np.isfinite(y)]) <= 1e12).all(), name
    assert LIMITS["log_step"].violation(log.dt) is None
    for method in ("output_error", "periodic", "equation_error"):
        try:
            check_log_information(log, SCENARIO, ["aero.wing_lift_scale"], method=method)
        except InputError as exc:
            assert str(path) in str(exc) and "\n" not in str(exc), str(exc)
        except Exception as exc:
            OUTCOMES[test]["escaped"] += 1
            raise AssertionError(f"{type(exc).__name__} escaped the log check: {exc}") from exc


def _meta_of(text: str, fmt: str) -> dict:
    if fmt == "mjcf":
        return json.loads(re.search(r'data="([^"]*)"', text).group(1).replace("&quot;", '"').replace("&amp;", "&")
                          .replace("&lt;", "<").replace("&gt;", ">"))
    return json.loads(re.search(r"<ornithopter_vehicle[^>]*>(.*)</ornithopter_vehicle>", text, re.S).group(1)
                      .replace("&lt;", "<").replace("&gt;", ">").replace("&amp;", "&"))


def _with_meta(text: str, fmt: str, meta) -> bytes | None:
    from xml.sax.saxutils import escape, quoteattr

    try:
        body = json.dumps(meta)
    except (TypeError, ValueError):
        return None
    if fmt == "mjcf":
        out = re.sub(r'data="[^"]*"', lambda m: "data=" + quoteattr(body), text, count=1)
    else:
        out = re.sub(r"(<ornithopter_vehicle[^>]*>).*(</ornithopter_vehicle>)",
                     lambda m: m.group(1) + escape(body) + m.group(2), text, count=1, flags=re.S)
    return out.encode("utf-8")


MJCF_TEXT, URDF_TEXT = MJCF_BYTES.decode("utf-8"), URDF_BYTES.decode("utf-8")


@pytest.mark.slow
@FUZZ
@given(data=st.one_of(structural(tomllib.loads(MC_STUDY_BYTES.decode("utf-8"))),
                      structural(tomllib.loads(GRID_STUDY_BYTES.decode("utf-8")))).map(_dump_toml))
def test_structural_mutations_of_the_study_file(folder, data):
    _study_case(folder, "study structural", data)


@pytest.mark.slow
@FUZZ
@given(data=st.one_of(textual(MC_STUDY_BYTES), textual(GRID_STUDY_BYTES)))
def test_textual_mutations_of_the_study_file(folder, data):
    _study_case(folder, "study textual", data)


@pytest.mark.slow
@FUZZ
@given(data=st.one_of(log_mutations(LOG_BYTES), textual(LOG_BYTES)))
def test_mutations_of_a_flight_log(folder, data):
    _log_case(folder, "log", data)


@pytest.mark.slow
@FUZZ
@given(fmt=st.sampled_from(["mjcf", "urdf"]), data=st.data())
def test_type_confused_metadata_of_mjcf_and_urdf(folder, fmt, data):
    text = MJCF_TEXT if fmt == "mjcf" else URDF_TEXT
    meta = data.draw(structural(_meta_of(text, fmt)))
    mutated = _with_meta(text, fmt, meta)
    if mutated is not None:
        _xml_vehicle_case(folder, "metadata", mutated, ".xml" if fmt == "mjcf" else ".urdf")


def test_the_mutations_reach_both_outcomes():
    """The fuzzing is not vacuous: the unmutated files load, and a plain mutation is refused."""
    assert slow_hawk() == load_vehicle(DEFAULT_VEHICLE_FILE)
    assert load_scenario(DEFAULT_SCENARIO_FILE).name == "paper_level_flight"
    doc = tomllib.loads(VEHICLE_BYTES.decode("utf-8"))
    doc["bodies"]["fuselage"]["mass"] = 10 ** 400
    with pytest.raises(InputError):
        from ornithopter.vehicle import vehicle_from_dict

        vehicle_from_dict(doc)
    assert load_study(STUDY_FOLDER / "paper_monte_carlo_small.toml").n_cases == 24
    log_path = Path(os.environ.get("TMPDIR", "/tmp")) / f"fuzz_log_{os.getpid()}.csv"
    log_path.write_bytes(LOG_BYTES)
    try:
        log = read_log(log_path, vehicle=SCENARIO.vehicle)
        for method in ("output_error", "periodic", "equation_error"):
            check_log_information(log, SCENARIO, ["aero.wing_lift_scale"], method=method)
    finally:
        log_path.unlink()
    assert _meta_of(MJCF_TEXT, "mjcf") == _meta_of(URDF_TEXT, "urdf")
    from ornithopter.vehicle.exchange import loads_mjcf

    assert loads_mjcf(_with_meta(MJCF_TEXT, "mjcf", _meta_of(MJCF_TEXT, "mjcf")).decode("utf-8")) == slow_hawk()


def pytest_sessionfinish_report() -> None:  # called by the session fixture below
    target = os.environ.get("ORNITHOPTER_FUZZ_REPORT")
    if target:
        Path(target).write_text(json.dumps({k: dict(v) for k, v in OUTCOMES.items()}, indent=1), encoding="utf-8")


@pytest.fixture(scope="module", autouse=True)
def _report():
    yield
    pytest_sessionfinish_report()
