"""Result folders: checked before work, whole or marked incomplete, strict JSON, resource estimates."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from ornithopter.cli import main
from ornithopter.errors import InputError
from ornithopter.flight import check_resources, estimate_output, output_spacing
from ornithopter.results import (MANIFEST, check_inputs, check_results, prepare_output, prepare_output_file,
                                 result_set, to_json)
from ornithopter.scenario import default_scenario


def _strict(text: str):
    """json.loads that refuses NaN/Infinity (RFC 8259)."""
    def bad(name):
        raise ValueError(f"non-standard JSON constant {name}")
    return json.loads(text, parse_constant=bad)


# ----------------------------------------------------------------------------- folder checks before work
@pytest.fixture
def no_work(monkeypatch):
    """Make any trim fail loudly: a command refused up front never gets there."""
    import ornithopter.trim as trim_mod
    import ornithopter.flight as flight_mod

    def boom(*a, **k):
        raise AssertionError("work started before the output folder was checked")
    monkeypatch.setattr(trim_mod, "trim", boom)
    monkeypatch.setattr(flight_mod, "trim", boom)


@pytest.mark.parametrize("command", [["simulate", "--no-floquet"], ["trim"], ["aero", "--strips", "3"],
                                     ["mass-properties"], ["linearize"],
                                     ["identify", "--method", "metrics", "--free", "aero.wing_lift_scale"]])
@pytest.mark.parametrize("case", ["file", "under_file", "uncreatable", "unwritable"])
def test_bad_output_folder_exits_2_before_work(tmp_path, capsys, no_work, command, case):
    afile = tmp_path / "afile"
    afile.write_text("x")
    target = {"file": afile, "under_file": afile / "sub" / "dir", "uncreatable": Path("/proc/no/such/dir"),
              "unwritable": Path("/proc/self")}[case]
    rule = {"file": "is a file", "under_file": "passes through", "uncreatable": "cannot be created",
            "unwritable": "not writable"}[case]
    rc = main([*command, "--output", str(target)])
    err = capsys.readouterr().err
    assert rc == 2, err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert "--output" in err and str(target) in err and rule in err, err
    assert afile.read_text() == "x" and sorted(p.name for p in tmp_path.iterdir()) == ["afile"]


@pytest.mark.parametrize("argv, rule", [
    (["export", "--output", "{d}/afile/x.xml"], "passes through"),
    (["derive", "--latex", "--output", "{d}/afile/m.tex"], "passes through"),
    (["animate", "{d}/run", "--output", "{d}/afile/x.html"], "passes through"),
    (["animate", "{d}/run", "--video", "{d}/afile/x.gif", "--no-html"], "passes through"),
])
def test_bad_output_file_exits_2(tmp_path, capsys, argv, rule):
    (tmp_path / "afile").write_text("x")
    (tmp_path / "run").mkdir()
    rc = main([a.format(d=tmp_path) for a in argv])
    err = capsys.readouterr().err
    assert rc == 2 and rule in err and "Traceback" not in err, err


def test_refused_run_leaves_no_empty_folder(tmp_path, capsys):
    out = tmp_path / "a" / "b"
    sc = tmp_path / "long.toml"
    sc.write_text('[scenario]\nname = "long"\nduration = 1e5\n[integration]\noutput_dt = 1e-4\n')
    assert main(["simulate", "--scenario", str(sc), "--output", str(out)]) == 2
    err = capsys.readouterr().err
    assert "output_dt" in err and "memory" in err and str(sc) in err and "simulation.duration" in err, err
    assert not (tmp_path / "a").exists()


# ----------------------------------------------------------------------------- the result-set protocol
def test_result_set_replaces_the_previous_set_and_its_derived_sets(tmp_path):
    out = prepare_output(tmp_path / "run")
    with result_set(out, "simulate") as st:
        (st / "a.txt").write_text("1")
        (st / "old_only.txt").write_text("1")
    first = check_results(out).sets["simulate"]
    with result_set(out, "compare", depends_on={"set": "simulate", "run_id": first.run_id}) as st:
        (st / "c.json").write_text("{}")
    (out / "user_notes.txt").write_text("mine")
    status = check_results(out)
    assert status.complete and set(status.sets) == {"simulate", "compare"} and status.extra == ["user_notes.txt"]
    with result_set(out, "simulate") as st:
        (st / "a.txt").write_text("2")
    status = check_results(out)
    assert status.complete and set(status.sets) == {"simulate"}
    assert not (out / "old_only.txt").exists() and not (out / "c.json").exists()   # nothing of the old run left
    assert (out / "a.txt").read_text() == "2" and (out / "user_notes.txt").read_text() == "mine"
    assert [p.name for p in out.iterdir() if p.name.startswith(".staging")] == []


def test_failed_block_leaves_the_previous_set_untouched(tmp_path):
    out = prepare_output(tmp_path / "run")
    with result_set(out, "simulate") as st:
        (st / "a.txt").write_text("1")
    before = (out / MANIFEST).read_text()
    with pytest.raises(RuntimeError):
        with result_set(out, "simulate") as st:
            (st / "a.txt").write_text("2")
            raise RuntimeError("the run failed")
    assert (out / "a.txt").read_text() == "1" and (out / MANIFEST).read_text() == before
    assert check_results(out).complete
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith(".")) == ["a.txt", MANIFEST]


def test_commit_cut_short_is_detected_and_healed(tmp_path, monkeypatch):
    out = prepare_output(tmp_path / "run")
    with result_set(out, "simulate") as st:
        for name in ("a", "b", "c"):
            (st / f"{name}.txt").write_text("old")
    real = os.replace
    calls = []

    def dies_on_second(src, dst):
        if str(dst).endswith(".txt"):
            calls.append(dst)
        if len(calls) == 2:
            raise KeyboardInterrupt   # the process stopped while moving files into place
        return real(src, dst)
    monkeypatch.setattr(os, "replace", dies_on_second)
    with pytest.raises(KeyboardInterrupt):
        with result_set(out, "simulate") as st:
            for name in ("a", "b", "c"):
                (st / f"{name}.txt").write_text("new")
    monkeypatch.setattr(os, "replace", real)
    status = check_results(out)
    assert not status.complete and not status.manifest            # a mixed folder says so
    assert {(out / f"{n}.txt").read_text() for n in "abc"} == {"old", "new"}
    with result_set(prepare_output(out), "simulate") as st:
        for name in ("a", "b", "c"):
            (st / f"{name}.txt").write_text("newer")
    assert check_results(out).complete and {(out / f"{n}.txt").read_text() for n in "abc"} == {"newer"}


def test_check_inputs_refuses_changed_or_foreign_files(tmp_path):
    out = prepare_output(tmp_path / "run")
    with result_set(out, "simulate") as st:
        (st / "summary.json").write_text("{}")
    assert check_inputs(out, ["summary.json"]).name == "simulate"
    (out / "summary.json").write_text('{"x": 1}')
    with pytest.raises(InputError, match="summary.json changed"):
        check_inputs(out, ["summary.json"])
    (out / "other.csv").write_text("t\n")
    with pytest.raises(InputError, match="not part of the results"):
        check_inputs(out, ["other.csv"])
    with pytest.raises(InputError, match="has no missing.nc"):
        check_inputs(out, ["missing.nc"])


def test_prepare_output_file_checks(tmp_path):
    (tmp_path / "d").mkdir()
    with pytest.raises(InputError, match="is a folder"):
        prepare_output_file(tmp_path / "d")
    assert prepare_output_file(tmp_path / "new" / "x.xml") == tmp_path / "new" / "x.xml"
    assert (tmp_path / "new").is_dir()


# ----------------------------------------------------------------------------- real SIGKILLs
def _ornithopter(*args):
    return [sys.executable, "-m", "ornithopter.cli", *args]


def _kill_when(proc, predicate, timeout=120.0):
    t0 = time.monotonic()
    while not predicate():
        if proc.poll() is not None:
            raise AssertionError(f"the run ended (rc {proc.returncode}) before the kill point")
        if time.monotonic() - t0 > timeout:
            proc.kill()
            raise AssertionError("kill point not reached")
        time.sleep(0.005)
    proc.send_signal(signal.SIGKILL)
    proc.wait()


def _staged(out: Path, name: str) -> bool:
    return any((d / name).exists() for d in out.glob(".staging-*"))


@pytest.mark.slow
def test_sigkill_while_overwriting_keeps_the_old_set_and_a_rerun_cleans_up(tmp_path):
    out = tmp_path / "run"
    args = ("simulate", "--duration", "0.3", "--no-floquet", "--quiet", "--output", str(out))
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).parents[1] / "src"))
    assert subprocess.run(_ornithopter(*args), env=env, capture_output=True).returncode == 0
    assert check_results(out).complete
    old = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    proc = subprocess.Popen(_ornithopter(*args[:-2], "--output", str(out)), env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    _kill_when(proc, lambda: _staged(out, "trajectory.csv"))   # killed while writing the new set
    assert proc.returncode == -signal.SIGKILL
    assert {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()} == old   # the old set, whole
    assert check_results(out).complete
    assert list(out.glob(".staging-*"))                                             # the killed run's leftover
    rc = subprocess.run(_ornithopter("verify", str(out)), env=env, capture_output=True).returncode
    assert rc == 0
    assert subprocess.run(_ornithopter(*args), env=env, capture_output=True).returncode == 0
    assert check_results(out).complete and not list(out.glob(".staging-*"))         # leftovers gone
    assert _strict((out / "summary.json").read_text())["status"] == "completed"


@pytest.mark.slow
def test_sigkill_of_a_first_run_leaves_nothing_that_looks_complete(tmp_path):
    out = tmp_path / "fresh"
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).parents[1] / "src"))
    proc = subprocess.Popen(_ornithopter("simulate", "--duration", "0.3", "--no-floquet", "--quiet", "--output",
                                         str(out)), env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    _kill_when(proc, lambda: _staged(out, "trajectory.npz"))
    assert [p.name for p in out.iterdir() if not p.name.startswith(".")] == []
    res = subprocess.run(_ornithopter("verify", str(out)), env=env, capture_output=True, text=True)
    assert res.returncode == 1 and "incomplete" in res.stderr
    res = subprocess.run(_ornithopter("compare", str(out)), env=env, capture_output=True, text=True)
    assert res.returncode == 2 and "summary.json" in res.stderr


# ----------------------------------------------------------------------------- strict JSON, output grid, resources
def test_strict_json_writes_null_for_non_finite():
    text = to_json({"a": float("nan"), "b": [np.inf, -np.inf, 1.0], "c": np.float32(2.5), "d": np.bool_(True)})
    assert _strict(text) == {"a": None, "b": [None, None, 1.0], "c": 2.5, "d": True}


def test_run_folder_is_strict_json_and_the_grid_is_the_documented_one(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["simulate", "--duration", "0.5", "--no-floquet", "--no-figures", "--quiet",
                 "--output", str(out)]) == 0
    summary = _strict((out / "summary.json").read_text())
    _strict((out / MANIFEST).read_text())
    sc = default_scenario()
    dt = output_spacing(sc)
    assert dt == pytest.approx(sc.period / round(sc.period / sc.output_dt), rel=1e-15)
    assert summary["output_dt_s"] == pytest.approx(dt, rel=1e-12)
    t = np.load(out / "trajectory.npz")["t"]
    np.testing.assert_allclose(t[:-1], dt * np.arange(t.size - 1), rtol=0, atol=1e-12)   # t0 + k dt ...
    assert t[-1] == 0.5 and t[-2] < 0.5 < t[-2] + dt                                  # ... and the final instant
    assert t.size == estimate_output(sc.replace(duration=0.5))["samples"]
    assert main(["trim", "--no-floquet", "--quiet", "--output", str(tmp_path / "t")]) == 0
    _strict((tmp_path / "t" / "trim.json").read_text())


def test_resource_estimate_refuses_outputs_that_cannot_fit(tmp_path):
    sc = default_scenario()
    small = check_resources(sc, tmp_path)
    assert small["samples"] == 2492 and small["memory_bytes"] < 1e8
    with pytest.raises(InputError, match="output_dt") as info:
        check_resources(sc.replace(duration=1e5, output_dt=1e-4))
    assert "simulation.duration" in str(info.value) and "memory" in str(info.value)
    import shutil

    per_second = estimate_output(sc)["disk_bytes"] / sc.duration
    long = sc.replace(duration=min(1e5, 2 * shutil.disk_usage(tmp_path).free / per_second))
    with pytest.raises(InputError, match="free"):
        check_resources(long, tmp_path, memory_fraction=1e12)


def test_resource_estimate_counts_the_sensor_table(tmp_path):
    """A fast sensor over a long flight is refused by its rate, before any work, though the trajectory is small."""
    from ornithopter.scenario import load_scenario

    sc = load_scenario("paper_flight_test")
    rate = sc.sensors["imu"]["rate"]
    est = estimate_output(sc)
    assert abs(est["sensor_samples"] - sc.duration * rate) <= 1 and est["sensor_columns"] > 6
    bare = estimate_output(sc.replace(sensors=None))
    assert bare["sensor_samples"] == 0 and est["memory_bytes"] > bare["memory_bytes"]
    fast = sc.replace(duration=1e4, output_dt=10.0, sensors={**sc.sensors, "imu": {**sc.sensors["imu"], "rate": 1e5}})
    assert estimate_output(fast.replace(sensors=None))["memory_bytes"] < 2e8     # the trajectory alone fits
    with pytest.raises(InputError, match="sensor") as info:
        check_resources(fast)
    msg = str(info.value)
    assert "sensors.imu.rate" in msg and "100000" in msg and "lower sensor rate" in msg


def test_cli_flags_are_bounded(capsys):
    for argv, flag in ((["simulate", "--duration", "1e308"], "--duration"),
                       (["simulate", "--duration", "nan"], "--duration"),
                       (["aero", "--strips", "1000000000"], "--strips"),
                       (["aero", "--airspeed", "inf"], "--airspeed"),
                       (["linearize", "--phases", str(10 ** 400)], "--phases"),
                       (["mass-properties", "--points", "1000000000"], "--points"),
                       (["animate", "run", "--fps", "1e308"], "--fps"),
                       (["animate", "run", "--max-frames", "1e3"], "--max-frames"),
                       (["sweep", "paper_monte_carlo_small", "--workers", "1000000"], "--workers"),
                       (["identify", "--method", "metrics", "--free", "x", "--uncertainty", "nan"], "--uncertainty")):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and flag in err and "must" in err, err
