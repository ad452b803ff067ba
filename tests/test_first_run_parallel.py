"""The first run's parallel compile (:mod:`ornithopter.sim.precompile`): the same outputs with a compiling child
or without one, no child on a warm cache or where it is switched off, a failing child only costs time, and no
child outlives its run."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from ornithopter.sim import precompile

SRC = Path(__file__).resolve().parents[1] / "src"

#: The main job (``ornithopter simulate``) with the child's start recorded, and, with ``FAIL_CHILD`` set, a child
#: that fails at once; prints the record as JSON. One second of flight: the compiled set is the full job's.
_MAIN = """
import json, os, sys
from ornithopter.cli import main
from ornithopter.sim import precompile as pc
seen = []
start = pc.start
def recording_start():
    warm = start()
    seen.append(warm)
    return warm
pc.start = recording_start
if os.environ.get("FAIL_CHILD"):
    pc.CHILD_CODE = "import sys; sys.exit(7)"
rc = main(["simulate", "--output", sys.argv[1], "--duration", "1", "--quiet"])
print(json.dumps({"rc": rc, "started": [w.started for w in seen], "returncode": [w.returncode for w in seen],
                  "alive": [w.process is not None and w.process.poll() is None for w in seen]}))
"""

#: Files of the run that hold no time stamp or run identifier: byte for byte the same in every run.
_STABLE = ("trajectory.csv", "trajectory.npz", "flight_path.png", "joints.png", "longitudinal.png", "lateral.png",
           "plausibility.png", "flight.html")


def _env(cache, **extra):
    env = {k: v for k, v in os.environ.items() if k not in (precompile.ENV_VAR, "FAIL_CHILD", "NUMBA_DISABLE_JIT")}
    env.update(NUMBA_CACHE_DIR=str(cache), PYTHONPATH=str(SRC), **extra)
    return env


def _main_job(out, cache, **extra):
    proc = subprocess.run([sys.executable, "-c", _MAIN, str(out)], env=_env(cache, **extra), capture_output=True,
                          text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    got = json.loads(proc.stdout.strip().splitlines()[-1])
    assert got["rc"] == 0
    assert len(got["started"]) == 1
    return got


def _same_outputs(a, b):
    for name in _STABLE:
        assert (a / name).read_bytes() == (b / name).read_bytes(), name
    sa, sb = (json.loads((d / "summary.json").read_text()) for d in (a, b))
    timing = {"wall_time_s", "simulation_wall_time_s", "real_time_factor"}
    for key in sa:
        if key in timing:
            continue
        if key == "trim":
            sa[key].pop("wall_time_s", None)
            sb[key].pop("wall_time_s", None)
        assert sa[key] == sb[key], key


def test_parallel_compile_gives_the_outputs_of_a_run_without_it(tmp_path):
    """Empty cache: a compiling child (cache A) and a child that fails at once (cache B, so the run compiles
    everything itself, as without the parallel compile) give the same files byte for byte; a second run on
    cache A starts no child and gives them too."""
    par = _main_job(tmp_path / "par", tmp_path / "cache_a")
    assert par["started"] == [True] and par["returncode"] == [0] and par["alive"] == [False]
    failed = _main_job(tmp_path / "failed", tmp_path / "cache_b", FAIL_CHILD="1")
    assert failed["started"] == [True] and failed["returncode"] == [7] and failed["alive"] == [False]
    _same_outputs(tmp_path / "par", tmp_path / "failed")
    warm = _main_job(tmp_path / "warm", tmp_path / "cache_a")
    assert warm["started"] == [False]
    _same_outputs(tmp_path / "par", tmp_path / "warm")
    # the child wrote the integrator's and the recorder's cache entries (their index files)
    names = {p.name.split("-")[0] for p in (tmp_path / "cache_a").rglob("*.nbi")}
    assert {"_kernels.integrate", "_kernels.record_outputs"} <= names


_START = """
import json, os
from ornithopter.sim import precompile as pc
got = {}
with pc.start() as warm:
    got["cold"] = warm.started
os.environ[pc.ENV_VAR] = "off"
with pc.start() as warm:
    got["off"] = warm.started
del os.environ[pc.ENV_VAR]
os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
with pc.start() as warm:
    got["one_core"] = warm.started
print(json.dumps(got))
"""


def _starts(cache, **extra):
    proc = subprocess.run([sys.executable, "-c", _START], env=_env(cache, **extra), capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


def test_the_child_starts_on_a_cold_writable_cache_only(tmp_path):
    """A child on an empty writable cache (given two cores); none where switched off, on one core or with the JIT
    disabled (nothing is compiled: the probe reads the cache index only)."""
    two_cores = len(os.sched_getaffinity(0)) >= 2
    assert _starts(tmp_path / "cold") == {"cold": two_cores, "off": False, "one_core": False}
    assert _starts(tmp_path / "nojit", NUMBA_DISABLE_JIT="1") == {"cold": False, "off": False, "one_core": False}


def test_no_child_where_the_cache_cannot_be_written(monkeypatch):
    """An unwritable cache (Numba's test of its folder fails): no child, whatever is compiled already."""
    from ornithopter.sim import _kernels

    def unwritable():
        raise PermissionError(13, "Permission denied")

    monkeypatch.delenv(precompile.ENV_VAR, raising=False)
    monkeypatch.setattr(_kernels.record_outputs._cache._impl.locator, "ensure_cache_path", unwritable)
    assert precompile.cold_kernels() is None
    assert precompile.start().started is False


def test_no_child_outlives_an_interrupted_run():
    """An exception or interrupt inside the ``with`` block kills and reaps the child at once."""
    proc = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"], stdin=subprocess.PIPE)
    t0 = time.perf_counter()
    with pytest.raises(KeyboardInterrupt):
        with precompile.ParallelCompile(proc) as warm:
            warm.release()
            raise KeyboardInterrupt
    assert proc.poll() is not None and warm.returncode is not None
    assert time.perf_counter() - t0 < 30


def test_a_child_that_dies_is_joined_as_failed():
    """join() reports a failed child (the run then compiles what is missing itself) and closes its pipe."""
    proc = subprocess.Popen([sys.executable, "-c", "import sys; sys.exit(5)"], stdin=subprocess.PIPE)
    with precompile.ParallelCompile(proc) as warm:
        warm.release()
        assert warm.join() is False
    assert warm.returncode == 5 and proc.stdin.closed


def test_without_a_child_every_step_is_a_no_op():
    warm = precompile.ParallelCompile()
    with warm:
        warm.release()
        assert warm.join() is False
        warm.stop()
    assert not warm.started and warm.returncode is None


def test_the_switch_is_read_from_the_environment(monkeypatch):
    monkeypatch.setenv(precompile.ENV_VAR, "0")
    assert precompile.enabled() is False
    assert precompile.start().started is False
