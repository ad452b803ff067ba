"""Studies: file checks, parameter paths, case layout and seeds, serial vs Dask, killed workers and clients."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from ornithopter.cli import main
from ornithopter.errors import InputError
from ornithopter.scenario import default_scenario
from ornithopter.studies import (apply_values, case_seed, load_results, load_study, loads_study, parse_parameter,
                                 run_study)
from ornithopter.plots.study import save_report
from ornithopter.studies.report import sensitivity, success_rate

N_CASES = 8
SCENARIO = '[scenario]\nname = "quick"\nduration = 0.2\n[aero]\nstrips = 6\n'
STUDY = f"""
[study]
name = "quick_mc"
scenario = "quick.toml"
design = "monte_carlo"
cases = {N_CASES}
seed = 7

[run]
analysis = "flight"
floquet = false

[[parameters]]
name = "bodies.fuselage.mass"
mode = "scale"
distribution = "normal"
mean = 1.0
std = 0.01

[[parameters]]
name = "aero.wing_lift_scale"
mode = "scale"
distribution = "uniform"
low = 0.97
high = 1.03
"""
TIMING = ["wall_time_s", "simulation_wall_time_s", "real_time_factor", "case_wall_time_s"]


@pytest.fixture(scope="module")
def study_file(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("study")
    (folder / "quick.toml").write_text(SCENARIO)
    (folder / "quick_mc.toml").write_text(STUDY)
    return folder / "quick_mc.toml"


@pytest.fixture(scope="module")
def serial_table(study_file) -> pd.DataFrame:
    return run_study(study_file, serial=True)


@pytest.fixture(scope="module")
def client():
    import logging

    from dask.distributed import Client, LocalCluster

    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0",
                           silence_logs=logging.CRITICAL)
    c = Client(cluster)
    yield c
    c.close()
    cluster.close()


def _same(a: pd.DataFrame, b: pd.DataFrame) -> None:
    pd.testing.assert_frame_equal(a.drop(columns=TIMING).reset_index(drop=True),
                                  b.drop(columns=TIMING).reset_index(drop=True), check_exact=True)


# ----------------------------------------------------------------- execution

@pytest.mark.slow
def test_serial_table_has_the_contract_columns(serial_table, study_file):
    t = serial_table
    assert list(t["case"]) == list(range(N_CASES))
    for col in ("case", "status", "reason", "bodies.fuselage.mass", "aero.wing_lift_scale", "mean_airspeed_m_s",
                "pitch_amplitude_rad", "trim_residual", "trim.wing.incidence", "joint_mean_power_W.theta11",
                "wall_time_s"):
        assert col in t.columns, col
    ok = t[t["status"] == "completed"]
    assert len(ok) >= N_CASES // 2
    # each completed case trimmed and flew its requested airspeed
    assert (ok["trim_residual"] < 1e-8).all()
    assert np.allclose(ok["mean_airspeed_m_s"], 5.0, atol=5e-3)  # 0.2 s: within a flap cycle of the trim
    # a heavier vehicle needs more lift: the trimmed incidence rises with the mass (regression interval above 0)
    s = sensitivity(ok, "trim.wing.incidence", ["bodies.fuselage.mass", "aero.wing_lift_scale"])
    assert s.loc["bodies.fuselage.mass", "low"] > 0
    # every failure is a row with a reason, not a crash
    assert t["reason"].notna().all()


@pytest.mark.cluster
def test_local_cluster_gives_the_serial_table(serial_table, study_file, client, tmp_path):
    table = run_study(study_file, tmp_path / "out", client=client)
    _same(table, serial_table)
    on_disk = pd.read_parquet(tmp_path / "out" / "results.parquet")
    _same(on_disk, serial_table)
    csv = pd.read_csv(tmp_path / "out" / "results.csv")
    assert list(csv.columns) == list(serial_table.columns) and len(csv) == N_CASES
    assert np.allclose(csv["trim.wing.incidence"], serial_table["trim.wing.incidence"], equal_nan=True)
    # a second run into the folder computes nothing and returns the same table
    again = run_study(study_file, tmp_path / "out", client=client)
    pd.testing.assert_frame_equal(again, table)


@pytest.mark.cluster
def test_the_local_cluster_run_study_starts_gives_the_serial_table(serial_table, study_file):
    """run_study's own cluster: on Linux its workers are forked from this process (LOCAL_START_METHOD)."""
    from ornithopter.studies.runner import LOCAL_START_METHOD, _local_cluster_config

    config = _local_cluster_config()
    if sys.platform.startswith("linux"):
        assert config["distributed.worker.multiprocessing-method"] == LOCAL_START_METHOD == "fork"
    assert config["distributed.nanny.pre-spawn-environ"]["NUMBA_NUM_THREADS"] == 1
    _same(run_study(study_file, workers=2), serial_table)


@pytest.mark.cluster
def test_killing_a_worker_loses_no_finished_case(serial_table, study_file, client, tmp_path):
    out = tmp_path / "out"
    result = {}
    thread = threading.Thread(target=lambda: result.setdefault("t", run_study(study_file, out, client=client,
                                                                               chunk_size=1)))
    pids = client.run(os.getpid)
    thread.start()
    cases = out / "cases"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not (cases.is_dir() and len(list(cases.glob("case_*.json"))) >= 2):
        time.sleep(0.05)
    before = {p.name: p.read_bytes() for p in cases.glob("case_*.json")}
    assert 2 <= len(before) < N_CASES, "the study must still be running when the worker is killed"
    os.kill(next(iter(pids.values())), signal.SIGKILL)
    thread.join(timeout=300)
    assert not thread.is_alive()
    table = result["t"]
    assert set(client.run(os.getpid).values()) != set(pids.values())  # a worker did die (and was restarted)
    for name, content in before.items():
        assert (cases / name).read_bytes() == content  # finished cases untouched
    assert len(list(cases.glob("case_*.json"))) == N_CASES
    _same(table, serial_table)


@pytest.mark.cluster
def test_killed_client_then_rerun_completes_without_recomputing(serial_table, study_file, tmp_path):
    out = tmp_path / "out"
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen([sys.executable, "-m", "ornithopter.cli", "sweep", str(study_file), "--output", str(out),
                             "--workers", "2", "--chunk-size", "1", "--quiet"], start_new_session=True, env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    cases = out / "cases"
    try:
        deadline = time.monotonic() + 180
        while time.monotonic() < deadline and not (cases.is_dir() and len(list(cases.glob("case_*.json"))) >= 2):
            time.sleep(0.05)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the client and its local cluster, as a reboot would
        proc.wait(timeout=30)
    done = {p.name: (p.stat().st_mtime_ns, p.read_bytes()) for p in cases.glob("case_*.json")}
    assert 2 <= len(done) < N_CASES
    assert not (out / "results.parquet").exists()
    # the killed run is marked incomplete, and reading it says so
    meta = json.loads((out / "study.json").read_text())
    assert meta["complete"] is False and meta["n_cases"] == N_CASES
    with pytest.warns(UserWarning, match="partial study results"):
        partial = load_results(out)
    assert partial.attrs["complete"] is False and partial.attrs["source"] == "cases" and len(partial) == len(done)
    # what a kill in the middle of a write leaves: temporaries of a case row and of the table
    (cases / ".case_000007.k1ll3d_x.tmp.json").write_text('{"case": 7, "sta')
    (out / ".results.k1ll3d_x.tmp.parquet").write_bytes(b"PAR1")
    lines = []
    table = run_study(study_file, out, serial=True, log=lines.append)
    assert f"{len(done)} already done, {N_CASES - len(done)} to run" in lines[0]
    for name, (mtime, content) in done.items():
        assert (cases / name).stat().st_mtime_ns == mtime and (cases / name).read_bytes() == content
    _same(table, serial_table)
    # no leftovers: only the rows, the tables, the manifest and the study's files
    assert sorted(p.name for p in cases.iterdir()) == [f"case_{k:06d}.json" for k in range(N_CASES)]
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith(".")) == [
        "cases", "manifest.json", "results.csv", "results.parquet", "study.json", "study.toml"]
    assert not [p for p in out.rglob("*") if ".tmp" in p.name or p.name.startswith(".staging-")]
    meta = json.loads((out / "study.json").read_text())
    assert meta["complete"] is True and meta["n_done"] == N_CASES
    assert sum(meta["counts"].values()) == N_CASES
    assert meta["counts"] == table["status"].value_counts().to_dict()
    loaded = load_results(out)
    assert loaded.attrs["complete"] is True and loaded.attrs["problem"] == ""
    _same(loaded, serial_table)


def _cannot_write_into() -> Path:
    """An existing folder nobody may create entries in, root included."""
    return Path("/proc/sys")


@pytest.mark.parametrize("kind", ["file", "under_file", "cannot_create", "not_writable"])
def test_sweep_checks_the_output_folder_before_any_work(study_file, tmp_path, capsys, monkeypatch, kind):
    from ornithopter.studies import runner

    def no_work(*args, **kwargs):
        raise AssertionError("a case ran before the output folder was checked")

    monkeypatch.setattr(runner, "_run_dask", no_work)
    monkeypatch.setattr(runner, "run_case", no_work)
    (tmp_path / "a_file").write_text("x")
    out = {"file": tmp_path / "a_file", "under_file": tmp_path / "a_file" / "out",
           "cannot_create": _cannot_write_into() / "ornithopter_out", "not_writable": _cannot_write_into()}[kind]
    rule = {"file": "is a file, not a folder", "under_file": f"passes through {tmp_path / 'a_file'}, which is a file",
            "cannot_create": "cannot be created", "not_writable": "is not writable"}[kind]
    assert main(["sweep", str(study_file), "--output", str(out), "--workers", "2"]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert f"--output = '{out}'" in err and rule in err
    assert (tmp_path / "a_file").read_text() == "x"


def test_a_changed_or_unfinished_table_is_reported(study_file, tmp_path):
    from ornithopter.results import check_results
    from ornithopter.studies import ResultStore, table_columns

    study = load_study(study_file)
    out = tmp_path / "out"
    store = ResultStore(out)
    store.open(study)
    rows = {}
    for k in range(N_CASES):  # rows as a run would leave them; case 3's worker died too often
        row = {c: None for c in table_columns(study)}
        row.update(case=k, seed=int(study.seeds[k]), status="lost" if k == 3 else "completed", reason="r")
        rows[k] = row
        store.write(row)
    from ornithopter.studies.runner import _table

    assert store.write_table(_table(study, rows), study.n_cases) is False  # a lost case: not complete
    meta = json.loads((out / "study.json").read_text())
    assert meta["complete"] is False and meta["counts"] == {"completed": N_CASES - 1, "lost": 1}
    assert check_results(out).sets["sweep"].complete  # the table itself is whole
    with pytest.warns(UserWarning, match="complete = false"):
        assert load_results(out).attrs["complete"] is False
    # a lost case is computed again by a rerun, which completes the study
    assert set(store.done()) == set(range(N_CASES)) - {3}
    rows[3]["status"] = "completed"
    assert store.write_table(_table(study, rows), study.n_cases) is True
    assert load_results(out).attrs["complete"] is True
    # a table changed after it was written is not the study's table any more
    (out / "results.csv").write_text((out / "results.csv").read_text().replace(",r,", ",edited,"))
    with pytest.warns(UserWarning, match="results.csv changed"):
        assert load_results(out).attrs["complete"] is False
    (out / "results.parquet").write_bytes(b"PAR1 cut short")
    with pytest.warns(UserWarning, match="results.parquet cannot be read"):
        t = load_results(out)
    assert t.attrs["source"] == "cases" and len(t) == N_CASES and not t.attrs["complete"]
    # and a new run into the folder marks it incomplete until it has written its table
    ResultStore(out).open(study)
    assert json.loads((out / "study.json").read_text())["complete"] is False


@pytest.mark.slow
def test_cli_runs_a_study_and_draws_its_report(study_file, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["sweep", str(study_file), "--output", str(out), "--serial", "--quiet"]) == 0
    assert (out / "results.parquet").exists() and (out / "study.json").exists()
    assert main(["sweep", "--report", str(out), "--quiet"]) == 0
    names = {p.name for p in (out / "figures").glob("*.png")}
    assert {"histograms.png", "success_rate.png", "tornado.png"} <= names
    # the figures folder is checked before anything is drawn
    for p in (out / "figures").iterdir():
        p.unlink()
    (out / "figures").rmdir()
    (out / "figures").write_text("not a folder")
    capsys.readouterr()
    assert main(["sweep", "--report", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert f"--report = '{out / 'figures'}': is a file, not a folder" in err and len(err.strip().splitlines()) == 1


@pytest.mark.slow
def test_grid_study_report(tmp_path):
    (tmp_path / "quick.toml").write_text(SCENARIO)
    (tmp_path / "grid.toml").write_text('[study]\nname = "g"\nscenario = "quick.toml"\ndesign = "one_at_a_time"\n'
                                        '[run]\nanalysis = "trim"\nfloquet = false\n'
                                        '[[parameters]]\nname = "joint.theta13"\nvalues = [-0.36, -0.34]\n'
                                        '[[parameters]]\nname = "flight.airspeed"\nstart = 4.9\nstop = 5.1\nnum = 2\n')
    study = load_study(tmp_path / "grid.toml")
    assert study.n_cases == 5  # nominal case + 2 + 2
    table = run_study(study, tmp_path / "out", serial=True)
    ok = table[table["status"] == "completed"]
    assert len(ok) >= 3
    paths = save_report(tmp_path / "out", metrics=["trim.wing.incidence"])
    assert {p.name for p in paths} >= {"vs_joint.theta13.png", "vs_flight.airspeed.png"}


# ----------------------------------------------------------------- layout and seeds

def test_small_packaged_study_is_the_start_of_the_big_one():
    big, small = load_study("paper_monte_carlo"), load_study("paper_monte_carlo_small")
    assert big.n_cases == 1000 and small.n_cases == 24
    np.testing.assert_array_equal(big.values[:24], small.values)
    np.testing.assert_array_equal(big.seeds[:24], small.seeds)
    assert big.analysis == "flight" and big.scenario.duration == 5.0


@pytest.mark.slow
def test_draws_follow_their_distributions():
    text = '[study]\nname = "d"\ndesign = "monte_carlo"\ncases = 4000\nseed = 11\n[run]\nanalysis = "trim"\n'
    for name, spec in [("bodies.fuselage.mass", 'distribution = "normal"\nmean = 1.0\nstd = 0.02'),
                       ("bodies.fuselage.inertia", 'distribution = "truncated_normal"\nmean = 1.0\nstd = 0.05\n'
                                                   'low = 0.95\nhigh = 1.10'),
                       ("aero.wing_lift_scale", 'distribution = "lognormal"\nmedian = 1.0\nsigma = 0.1'),
                       ("aero.tail_lift_scale", 'distribution = "uniform"\nlow = 0.9\nhigh = 1.2')]:
        text += f'[[parameters]]\nname = "{name}"\nmode = "scale"\n{spec}\n'
    v = loads_study(text).values
    n = len(v)
    assert abs(v[:, 0].mean() - 1.0) < 4 * 0.02 / np.sqrt(n) and abs(v[:, 0].std() / 0.02 - 1) < 0.05
    assert v[:, 1].min() >= 0.95 and v[:, 1].max() <= 1.10
    assert abs(np.median(np.log(v[:, 2]))) < 0.01 and abs(np.log(v[:, 2]).std() / 0.1 - 1) < 0.05
    assert 0.9 <= v[:, 3].min() and v[:, 3].max() <= 1.2 and abs(v[:, 3].mean() - 1.05) < 0.005
    # per-case seeds: case k's draws depend only on the study seed and k
    rng = np.random.default_rng(case_seed(11, 17))
    u = rng.random(4)
    assert np.isclose(v[17, 3], 0.9 + 0.3 * u[3])


def test_full_factorial_layout():
    text = ('[study]\nname = "ff"\ndesign = "full_factorial"\n[run]\nanalysis = "trim"\n'
            '[[parameters]]\nname = "stroke.amplitude"\nvalues = [0.5, 0.6, 0.7]\n'
            '[[parameters]]\nname = "surfaces.tail.chord"\nmode = "scale"\nstart = 0.9\nstop = 1.1\nnum = 2\n')
    s = loads_study(text)
    assert s.values.tolist() == [[0.5, 0.9], [0.5, 1.1], [0.6, 0.9], [0.6, 1.1], [0.7, 0.9], [0.7, 1.1]]


# ----------------------------------------------------------------- parameter paths

def test_vehicle_paths_change_the_named_field_only():
    sc = default_scenario()
    v0 = sc.vehicle
    names = [("bodies.fuselage.inertia", "scale", 1.1), ("bodies.right_wing.inertia[0][1]", "set", 1e-5),
             ("surfaces.right_wing.position[1]", "scale", 1.2), ("surfaces.tail.stations[0].chord", "set", 0.25),
             ("bodies.tail_pitch.joint.origin[0]", "set", -0.35)]
    params = [parse_parameter(n, m, sc) for n, m, _ in names]
    v = apply_values(sc, params, [x for *_, x in names]).vehicle
    np.testing.assert_allclose(v.body("fuselage").inertia, 1.1 * np.array(v0.body("fuselage").inertia))
    iw = np.array(v.body("right_wing").inertia)
    assert iw[0, 1] == iw[1, 0] == 1e-5 and iw[2, 2] == v0.body("right_wing").inertia[2][2]
    np.testing.assert_allclose([st.position[1] for st in v.surface("right_wing").stations],
                               [1.2 * st.position[1] for st in v0.surface("right_wing").stations])
    assert [st.chord for st in v.surface("tail").stations] == [0.25, 0.20]
    assert v.body("tail_pitch").joint.origin == (-0.35, 0.0, 0.0)
    assert v.body("left_wing") == v0.body("left_wing") and v.total_mass == v0.total_mass


def test_trim_vocabulary_and_conditions_apply_to_the_scenario():
    sc = default_scenario()
    params = [parse_parameter(n, m, sc) for n, m in [("joint.theta13", "set"), ("stroke.amplitude", "scale"),
                                                    ("aero.wing_lift_scale", "set"), ("flight.airspeed", "set")]]
    assert [p.nominal for p in params] == [-0.3491, 1.0, 1.0, 5.0]
    out = apply_values(sc, params, [-0.30, 1.1, 0.97, 5.5])
    assert out.hold["theta13"] == -0.30 and np.isclose(out.amplitude, 0.66)
    assert out.aero_params["wing_lift_scale"] == 0.97 and out.airspeed == 5.5
    assert out.aero_params["stall_angle"] == 0.5  # the rest of the table kept


def test_an_impossible_case_is_an_invalid_row():
    # inside its physical range (a moment of inertia of 1 kg m^2), but the tail's principal moments then break the
    # triangle inequality: a rule of the whole tensor, found when the case is built (a negative mass is refused
    # when the study is loaded: tests/test_reliability_inputs.py)
    text = ('[study]\nname = "neg"\ndesign = "one_at_a_time"\n[run]\nanalysis = "trim"\nfloquet = false\n'
            '[[parameters]]\nname = "bodies.tail_pitch.inertia[0][0]"\nvalues = [1.0]\n')
    s = loads_study(text)
    from ornithopter.studies import run_case

    row, _ = run_case(s, 1)
    assert row["status"] == "invalid" and "triangle inequality" in row["reason"]


# ----------------------------------------------------------------- bad input

BASE = '[study]\nname = "bad"\ndesign = "monte_carlo"\ncases = 4\n'
PARAM = '[[parameters]]\nname = "bodies.fuselage.mass"\nmode = "scale"\ndistribution = "normal"\nmean = 1.0\nstd = 0.02\n'


@pytest.mark.parametrize("text, message", [
    (BASE + PARAM.replace("std = 0.02", "sd = 0.02"),
     "bad.toml: parameters[0].sd = 0.02: unknown key (did you mean 'std'?"),
    (BASE + PARAM.replace("std = 0.02\n", ""), "bad.toml: parameters[0].std: required key is missing"),
    (BASE + PARAM.replace("std = 0.02", "std = -0.02"), "bad.toml: parameters[0].std = -0.02: must be positive"),
    (BASE + PARAM.replace('"normal"', '"gaussian"'), "parameters[0].distribution = 'gaussian': unknown distribution"),
    (BASE + PARAM.replace("fuselage.mass", "fuselage.mas"), "parameters[0].name = 'bodies.fuselage.mas': unknown body field"),
    (BASE + PARAM.replace("fuselage.mass", "fusilage.mass"), "unknown body (bodies: fuselage, right_wing"),
    (BASE + PARAM.replace("bodies.fuselage.mass", "wing.incidence").replace('"scale"', '"set"'),
     "a free trim parameter of the base scenario is solved for, not varied"),
    (BASE + PARAM.replace('"scale"', '"set"').replace("fuselage.mass", "fuselage.com"),
     "a vector or matrix field takes mode = 'scale'"),
    (BASE + PARAM.replace("bodies.fuselage.mass", "tail.size"), "unknown parameter (use a trim parameter"),
    (BASE.replace("cases = 4\n", "") + PARAM, "study.cases: required key is missing"),
    (BASE + PARAM + "low = 0.9\n", "parameters[0].low = 0.9: not a parameter of the normal distribution"),
    (BASE.replace("monte_carlo", "one_at_a_time").replace("cases = 4\n", "") + PARAM,
     "parameters[0].distribution = 'normal': a one_at_a_time design takes grid values"),
    (BASE + '[run]\nanalysis = "trim"\noutputs = ["mean_airspeed_m_s"]\n' + PARAM,
     "run.outputs[0] = 'mean_airspeed_m_s': unknown metric"),
    (BASE.replace('"monte_carlo"', '"monte_carlo"\nscenario = "nowhere.toml"') + PARAM,
     "study.scenario = 'nowhere.toml': neither a packaged scenario"),
    (BASE + "[[parameters]]\nname = 3\n", "parameters[0].name = 3: must be a string"),
    ("[study\nname = 'x'", "bad.toml: malformed TOML"),
])
def test_bad_study_files_get_clear_errors(tmp_path, capsys, text, message):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(InputError) as info:
        load_study(path)
    assert message in str(info.value)
    assert main(["sweep", str(path), "--output", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()  # nothing written before the checks pass


def test_a_folder_of_another_study_is_refused(study_file, tmp_path, capsys):
    out = tmp_path / "out"
    text = study_file.read_text().replace("seed = 7", "seed = 8").replace("cases = 8", "cases = 1")
    other = study_file.parent / "other.toml"
    other.write_text(text)
    assert main(["sweep", str(other), "--output", str(out), "--serial", "--quiet"]) == 0
    assert main(["sweep", str(study_file), "--output", str(out), "--serial"]) == 2
    assert "holds the results of another study" in capsys.readouterr().err
    assert main(["sweep", "no_such_study", "--output", str(out)]) == 2
    assert "packaged studies: ['paper_monte_carlo', 'paper_monte_carlo_small']" in capsys.readouterr().err


# ----------------------------------------------------------------- statistics

def test_sensitivity_intervals_cover_the_truth_at_their_level():
    rng = np.random.default_rng(5)
    truth = np.array([0.3, -0.1, 0.0])
    covered = np.zeros(3)
    trials = 300
    for _ in range(trials):
        x = rng.normal(size=(60, 3))
        df = pd.DataFrame(x, columns=["a", "b", "c"])
        df["y"] = x @ truth + 0.2 * rng.normal(size=60)
        s = sensitivity(df, "y", ["a", "b", "c"]).loc[["a", "b", "c"]]
        slope_lo, slope_hi = s["low"] / df[["a", "b", "c"]].std().values, s["high"] / df[["a", "b", "c"]].std().values
        covered += (slope_lo.values <= truth) & (truth <= slope_hi.values)
    rate = covered / trials
    assert np.all(np.abs(rate - 0.95) < 0.04), rate  # 95 % intervals: coverage within sampling error


def test_success_rate_interval():
    df = pd.DataFrame({"status": ["completed"] * 45 + ["envelope"] * 5})
    rate, lo, hi = success_rate(df)
    assert rate == 0.9 and lo < 0.9 < hi
    assert np.isclose(lo, 0.7864, atol=1e-3) and np.isclose(hi, 0.9565, atol=1e-3)  # Wilson interval, k=45, n=50
