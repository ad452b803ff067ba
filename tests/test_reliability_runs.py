"""Reliability of runs: missing extras, a full disk, flights that leave their orbit, and the small holes.

Every refusal is checked through the command line, in process: exit 2, one line
on stderr naming the file, key, value and rule, and nothing written (no folder
made). A full disk is injected by making a write fail with ``ENOSPC``/``EDQUOT``.
"""

from __future__ import annotations

import errno
import json
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from ornithopter.cli import main
from ornithopter.errors import DiskFullError
from ornithopter.results import check_results, result_set

SRC = Path(__file__).resolve().parents[1] / "src"


def _one_line_error(capsys, command: str) -> str:
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f"ornithopter {command}: error: "), err
    return lines[0]


def _block(monkeypatch, *names):
    """Make ``import NAME`` fail in this process, as in an environment without the package."""
    for name in names:
        monkeypatch.setitem(sys.modules, name, None)


# ------------------------------------------------------------------ optional extras, checked before work
def test_sweep_without_its_extra_names_it_before_any_folder_is_made(tmp_path, monkeypatch, capsys):
    _block(monkeypatch, "dask", "distributed", "pyarrow")
    out = tmp_path / "deep" / "study"
    assert main(["sweep", "paper_monte_carlo_small", "--output", str(out)]) == 2
    line = _one_line_error(capsys, "sweep")
    assert "needs the `sweep` extra (dask, distributed, pyarrow not installed)" in line
    assert line.endswith("pip install 'ornithopter[sweep]'")
    assert "STUDY = 'paper_monte_carlo_small'" in line
    assert not (tmp_path / "deep").exists()


def test_serial_sweep_needs_only_pyarrow_and_says_so_before_the_first_case(tmp_path, monkeypatch, capsys):
    _block(monkeypatch, "pyarrow")
    out = tmp_path / "study"
    assert main(["sweep", "paper_monte_carlo_small", "--serial", "--output", str(out)]) == 2
    line = _one_line_error(capsys, "sweep")
    assert "(pyarrow not installed)" in line and "dask" not in line and "results.parquet" in line
    assert not out.exists()


def test_sweep_report_of_a_parquet_table_needs_pyarrow(tmp_path, monkeypatch, capsys):
    (tmp_path / "results.parquet").write_bytes(b"PAR1")
    _block(monkeypatch, "pyarrow")
    assert main(["sweep", "--report", str(tmp_path)]) == 2
    assert "--report" in _one_line_error(capsys, "sweep")
    assert not (tmp_path / "figures").exists()


def test_mp4_without_the_video_extra_is_refused_before_reading_the_run(tmp_path, monkeypatch, capsys):
    _block(monkeypatch, "imageio_ffmpeg")
    assert main(["animate", str(tmp_path), "--video", str(tmp_path / "clip.mp4")]) == 2
    line = _one_line_error(capsys, "animate")
    assert "needs the `video` extra (imageio_ffmpeg not installed)" in line and "ornithopter[video]" in line
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_a_fresh_interpreter_without_dask_gets_the_same_line(tmp_path):
    """As the README's first command leaves it: dask and pyarrow never importable (a meta-path blocker)."""
    script = textwrap.dedent(f"""
        import sys
        class Blocker:
            def find_spec(self, name, path=None, target=None):
                if name.split(".")[0] in ("dask", "distributed", "pyarrow"):
                    raise ModuleNotFoundError(f"No module named {{name!r}}", name=name)
                return None
        sys.meta_path.insert(0, Blocker())
        from ornithopter.cli import main
        sys.exit(main(["sweep", "paper_monte_carlo_small", "--output", {str(tmp_path / "out")!r}]))
    """)
    env = {**os.environ, "PYTHONPATH": str(SRC)}
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=env, timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.count("\n") == 1 and "pip install 'ornithopter[sweep]'" in proc.stderr
    assert "Traceback" not in proc.stderr and not (tmp_path / "out").exists()


# ------------------------------------------------------------------ a full disk: one line, exit 1, previous set intact
def _full(code=errno.ENOSPC):
    def fail(path):
        return OSError(code, os.strerror(code), str(path))
    return fail


def test_result_set_turns_a_full_disk_into_one_line_and_keeps_the_previous_set(tmp_path):
    with result_set(tmp_path, "simulate") as stage:
        (stage / "summary.json").write_text("{}")
    before = check_results(tmp_path)
    with pytest.raises(DiskFullError) as info:
        with result_set(tmp_path, "simulate") as stage:
            (stage / "figures").mkdir()
            raise _full()(stage / "figures" / ".flight_path.a1B2c3D4.tmp.png")
    exc = info.value
    assert exc.errno == errno.ENOSPC and isinstance(exc, OSError)
    assert exc.filename == str(tmp_path / "figures" / "flight_path.png")   # the final name, not the staging one
    assert "\n" not in str(exc) and "as they were" in str(exc)
    after = check_results(tmp_path)
    assert after.complete and after.sets["simulate"].run_id == before.sets["simulate"].run_id
    assert sorted(p.name for p in tmp_path.iterdir()) == ["manifest.json", "summary.json"]


def test_a_writer_that_hides_the_error_number_on_a_full_disk_is_still_one_line(tmp_path, monkeypatch):
    """netCDF (HDF5) reports ENOSPC as a RuntimeError without errno: a full disk is then read from the free space."""
    import ornithopter.results as results

    with result_set(tmp_path, "simulate") as stage:
        (stage / "summary.json").write_text("{}")
    monkeypatch.setattr(results.shutil, "disk_usage", lambda p: SimpleNamespace(total=1 << 30, used=1 << 30, free=4096))
    with pytest.raises(DiskFullError, match="no space left on device"):
        with result_set(tmp_path, "simulate"):
            raise RuntimeError("NetCDF: HDF error")
    monkeypatch.undo()
    with pytest.raises(RuntimeError, match="HDF error"):      # with space left, the writer's error is the error
        with result_set(tmp_path, "simulate"):
            raise RuntimeError("NetCDF: HDF error")
    assert check_results(tmp_path).complete


def test_a_full_disk_while_sealing_says_the_folder_is_marked_incomplete(tmp_path, monkeypatch):
    import ornithopter.results as results

    real = results.atomic_write_text

    def write(path, text):
        if Path(path).name == results.MANIFEST:
            raise _full(errno.EDQUOT)(path)
        real(path, text)

    monkeypatch.setattr(results, "atomic_write_text", write)
    with pytest.raises(DiskFullError, match=r"disk quota exceeded \(EDQUOT\).*marked incomplete"):
        with result_set(tmp_path, "simulate") as stage:
            (stage / "a.txt").write_text("a")
    assert not check_results(tmp_path).complete


@pytest.fixture(scope="module")
def calm_run(tmp_path_factory):
    """One second of the paper's case through `simulate --no-figures`: a previous result set, calm air."""
    out = tmp_path_factory.mktemp("calm") / "run"
    code = main(["simulate", "--duration", "1", "--no-figures", "--no-floquet", "--quiet", "--output", str(out)])
    return out, code


def _copy(folder, tmp_path) -> Path:
    dst = tmp_path / "run"
    shutil.copytree(folder, dst)
    return dst


def _snapshot(folder):
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.mark.slow
def test_simulate_out_of_space_for_its_figures_is_one_line_exit_1_and_the_old_run_stays(
        calm_run, tmp_path, monkeypatch, capsys):
    from matplotlib.figure import Figure

    out = _copy(calm_run[0], tmp_path)
    before = _snapshot(out)

    def savefig(self, fname, *args, **kwargs):
        Path(fname).write_bytes(b"\x89PNG partial")       # part of the file, then the disk is full
        raise _full()(fname)

    monkeypatch.setattr(Figure, "savefig", savefig)
    capsys.readouterr()
    assert main(["simulate", "--duration", "0.5", "--quiet", "--output", str(out)]) == 1
    line = _one_line_error(capsys, "simulate")
    assert f"{out / 'flight_path.png'}: no space left on device (ENOSPC) while writing" in line
    assert "results already in" in line and "Traceback" not in line
    assert _snapshot(out) == before                         # byte for byte, no staging folder or temporary left
    assert check_results(out).complete


@pytest.mark.parametrize("code, words", [(errno.ENOSPC, "no space left on device"),
                                         (errno.EDQUOT, "disk quota exceeded")])
def test_animate_out_of_space_for_the_page_leaves_the_run_folder_as_it_was(
        calm_run, tmp_path, monkeypatch, capsys, code, words):
    out = _copy(calm_run[0], tmp_path)
    before = _snapshot(out)
    real = Path.write_text

    def write_text(self, text, *args, **kwargs):
        if self.suffix == ".html":
            real(self, text[: len(text) // 2], *args, **kwargs)
            raise _full(code)(self)
        return real(self, text, *args, **kwargs)

    monkeypatch.setattr(Path, "write_text", write_text)
    capsys.readouterr()
    assert main(["animate", str(out)]) == 1
    line = _one_line_error(capsys, "animate")
    assert words in line and "flight.html" in line
    assert _snapshot(out) == before and check_results(out).complete


# ------------------------------------------------------------------ departure from the trimmed orbit
def test_a_calm_short_flight_stays_on_its_orbit_and_says_nothing(calm_run, capsys):
    out, code = calm_run
    assert code == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["orbit_departure_time_s"] is None
    assert 0.0 <= s["orbit_distance_max"] < 1e-5   # the flight is the orbit it started on, to integration accuracy


def test_the_distance_ignores_heading_and_position_and_counts_roll(paper_run, paper_scenario):
    """The dynamics do not depend on heading or position: the same orbit turned and shifted is at distance 0."""
    from ornithopter.metrics import ORBIT_DEPARTURE_THRESHOLD, orbit_departure

    res = paper_run
    T, V = paper_scenario.period, paper_scenario.airspeed
    orbit = SimpleNamespace(t=res.t[res.t <= T + 1e-9], v=res.v[res.t <= T + 1e-9],
                            euler=res.euler[res.t <= T + 1e-9])
    same = orbit_departure(res, orbit, period=T, airspeed=V)
    assert same["orbit_departure_time_s"] is None and same["orbit_distance_max"] < 1e-6
    turned = res.euler.copy()
    turned[:, 0] += 2.5                                    # heading
    moved = SimpleNamespace(t=res.t, v=res.v, euler=turned)
    assert orbit_departure(moved, orbit, period=T, airspeed=V)["orbit_distance_max"] < 1e-6
    rolled = res.euler.copy()
    rolled[:, 2] += np.where(res.t > 0.5, 0.3, 0.0)        # rolled 0.3 rad from t = 0.5 s
    out = orbit_departure(SimpleNamespace(t=res.t, v=res.v, euler=rolled), orbit, period=T, airspeed=V)
    assert out["orbit_departure_time_s"] == pytest.approx(res.t[res.t > 0.5][0])
    assert out["orbit_distance_max"] == pytest.approx(0.3, abs=1e-6) and 0.3 > ORBIT_DEPARTURE_THRESHOLD
    v = res.v.copy()
    v[:, 0] -= 0.9 * V * ORBIT_DEPARTURE_THRESHOLD         # 0.18 V slower: close, not departed
    slow = SimpleNamespace(t=res.t, v=v, euler=res.euler)
    assert orbit_departure(slow, orbit, period=T, airspeed=V)["orbit_departure_time_s"] is None
    # only the flight before `until` counts (autopilot command steps)
    assert orbit_departure(SimpleNamespace(t=res.t, v=res.v, euler=rolled), orbit, period=T, airspeed=V,
                           until=0.4)["orbit_departure_time_s"] is None


@pytest.mark.slow
def test_open_loop_turbulence_takes_the_flight_off_its_orbit_and_simulate_warns(tmp_path, capsys):
    """gust_autopilot's turbulence with the autopilot off: the unstable orbit is left after about 6 s (measured 5.93)."""
    sc = tmp_path / "open_loop.toml"
    sc.write_text('[scenario]\nname = "open_loop_turbulence"\nduration = 7.0\n\n'
                  '[turbulence]\nmodel = "dryden"\nseed = 1\nwind_6m = 0.5\n\n[integration]\noutput_dt = 0.01\n')
    out = tmp_path / "run"
    assert main(["simulate", "--scenario", str(sc), "--no-figures", "--quiet", "--output", str(out)]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert 4.0 < s["orbit_departure_time_s"] < 7.0
    assert s["orbit_distance_max"] > 0.2
    err = [line for line in capsys.readouterr().err.strip().splitlines()
           if "warning: plausibility:" not in line]  # the plausibility checks have their own lines
    assert len(err) == 1 and err[0].startswith("ornithopter simulate: warning: the flight left its trimmed orbit at "
                                                f"t = {s['orbit_departure_time_s']:.3f} s")


# ------------------------------------------------------------------ small holes: exit 2, one line, before work
def test_enabled_autopilot_without_inputs_is_refused_before_the_trim(tmp_path, capsys):
    sc = tmp_path / "ap.toml"
    sc.write_text('[scenario]\nname = "x"\n\n[autopilot]\nenabled = true\ninputs = []\n')
    out = tmp_path / "out"
    assert main(["simulate", "--scenario", str(sc), "--output", str(out)]) == 2
    line = _one_line_error(capsys, "simulate")
    assert f"{sc}: autopilot.inputs = []: the enabled autopilot needs at least one input" in line
    assert not out.exists()
    sc.write_text('[scenario]\nname = "x"\n\n[autopilot]\ninputs = ["tail_pitch", "tail_pitch"]\n')
    assert main(["simulate", "--scenario", str(sc), "--output", str(out)]) == 2
    assert "names must not repeat" in _one_line_error(capsys, "simulate")


@pytest.mark.parametrize("extra", [[], ["--latex"]])
def test_derive_refuses_unknown_matrices_before_the_derivation(tmp_path, capsys, extra):
    assert main(["derive", "--matrices", "XYZ", "--cache-dir", str(tmp_path / "cache"), *extra]) == 2
    cap = capsys.readouterr()
    assert cap.out == ""                                   # not even the vehicle line: nothing was done
    assert cap.err.strip() == ("ornithopter derive: error: --matrices = 'XYZ': must be letters among M, C and E "
                               "(e.g. MCE or M)")
    assert not (tmp_path / "cache").exists()


def test_derive_output_without_latex_is_refused(tmp_path, capsys):
    assert main(["derive", "--output", str(tmp_path / "eqs.tex")]) == 2
    assert "give --latex with it" in _one_line_error(capsys, "derive")


@pytest.mark.parametrize("content, shown", [("[]", "summary.json = []"), ('{"note": 1}', "summary.json = ['note']"),
                                            ("3", "summary.json = 3")])
def test_compare_refuses_a_summary_that_is_not_a_runs(tmp_path, capsys, content, shown):
    (tmp_path / "summary.json").write_text(content)
    assert main(["compare", str(tmp_path)]) == 2
    line = _one_line_error(capsys, "compare")          # one line: the note about the missing manifest is not printed
    assert shown in line and "must be the JSON object of metrics" in line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["summary.json"]


def test_linearize_without_aerodynamics_is_refused_before_the_trim(tmp_path, capsys):
    sc = tmp_path / "bare.toml"
    sc.write_text('[scenario]\nname = "bare"\n\n[aero]\nmodel = "none"\n')
    out = tmp_path / "out"
    assert main(["linearize", "--scenario", str(sc), "--output", str(out)]) == 2
    line = _one_line_error(capsys, "linearize")
    assert f"{sc}: aero.model = 'none': linearize needs aerodynamics" in line
    assert not out.exists()


# ------------------------------------------------------------------ the periodic fit's stroke alignment
@pytest.mark.parametrize("shift, periods, phase, whole", [(0.0, 4.7, 0.0, 4), (0.0013, 3.3, 0.0, 3),
                                                          (-0.07, 5.0, 0.8, 4)])
def test_phase_average_aligns_on_the_stroke_over_any_length_of_log(shift, periods, phase, whole):
    """A sinusoidal stroke logged over a non-whole number of periods: the offset is exact, the average the stroke."""
    from ornithopter.sysid import FlightLog
    from ornithopter.sysid.output_error import phase_average

    T, dt = 0.2127659574468085, 0.2127659574468085 / 106
    t = np.arange(0.0, periods * T, dt)
    wing = 0.1 + 0.7 * np.sin(2 * np.pi / T * (t - shift) + phase)
    q = np.cos(2 * np.pi / T * (t - shift))
    log = FlightLog.from_columns({"t_s": t, "theta11_rad": wing, "q_rad_s": q})
    tt, mean, _, cycles, offset = phase_average(log, T, phase_channel="theta11_rad", stroke_phase=phase)
    assert offset == pytest.approx(shift, abs=1e-12)
    assert cycles == whole
    np.testing.assert_allclose(mean["q_rad_s"], np.cos(2 * np.pi / T * tt), atol=2e-3)  # linear interpolation error


@pytest.mark.slow
def test_the_documented_periodic_example_converges_on_its_noise_free_log(tmp_path):
    """docs/identification.md: the truth's lift scales and re-trimmed incidence and twist gain come back."""
    truth = tmp_path / "truth.toml"
    truth.write_text('[scenario]\nname = "truth"\n\n[aero.params]\nwing_lift_scale = 1.2\ntail_lift_scale = 0.8\n')
    run, ident = tmp_path / "run", tmp_path / "id"
    assert main(["simulate", "--scenario", str(truth), "--duration", "1", "--no-figures", "--quiet",
                 "--output", str(run)]) == 0
    trimmed = json.loads((run / "summary.json").read_text())["trim"]["parameters"]
    assert main(["identify", "--scenario", "paper_level_flight", "--log", str(run / "trajectory.csv"), "--free",
                 "aero.wing_lift_scale,aero.tail_lift_scale,wing.incidence,wing.twist_gain", "--method", "periodic",
                 "--output", str(ident)]) == 0
    doc = json.loads((ident / "identification.json").read_text())
    est = {k: v["estimate"] for k, v in doc["parameters"].items()}
    assert doc["converged"]
    assert est["aero.wing_lift_scale"] == pytest.approx(1.2, abs=1e-4)
    assert est["aero.tail_lift_scale"] == pytest.approx(0.8, abs=1e-4)
    assert est["wing.incidence"] == pytest.approx(trimmed["wing.incidence"], abs=1e-5)
    assert est["wing.twist_gain"] == pytest.approx(trimmed["wing.twist_gain"], abs=1e-6)


def test_run_study_from_python_names_the_extra_before_making_its_folder(tmp_path, monkeypatch):
    from ornithopter.studies import run_study

    _block(monkeypatch, "pyarrow")
    with pytest.raises(ImportError, match=r"`sweep` extra \(pyarrow not installed\).*ornithopter\[sweep\]"):
        run_study("paper_monte_carlo_small", tmp_path / "study", serial=True)
    assert not (tmp_path / "study").exists()


@pytest.mark.slow
def test_a_study_whose_cases_all_fail_exits_1_counting_them(tmp_path, capsys):
    """Every case meets the ground in its first stroke: the table is written, the command says 0 completed, exit 1."""
    (tmp_path / "low.toml").write_text('[scenario]\nname = "low"\nduration = 0.3\n\n[flight]\naltitude = 0.501\n\n'
                                       '[envelope]\nmin_altitude = 0.5\n\n[aero]\nstrips = 6\n')
    (tmp_path / "low_grid.toml").write_text(
        '[study]\nname = "low_grid"\nscenario = "low.toml"\ndesign = "full_factorial"\n\n[run]\nanalysis = "flight"\n'
        'floquet = false\n\n[[parameters]]\nname = "aero.wing_lift_scale"\nmode = "scale"\nvalues = [0.98, 1.02]\n')
    out = tmp_path / "out"
    assert main(["sweep", str(tmp_path / "low_grid.toml"), "--output", str(out), "--serial", "--quiet"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"ornithopter sweep: error: {tmp_path / 'low_grid.toml'}: 0 of 2 cases "
                                               "completed (")
    assert (out / "results.csv").exists()
