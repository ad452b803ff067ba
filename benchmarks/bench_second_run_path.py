"""Where the main job's second run spends its CPU, by thread and process, and its wall time on two idle cores.

Run: ``python benchmarks/bench_second_run_path.py [--other SRC] [--rounds 3] [--json FILE]``.
Each round runs ``ornithopter simulate --output DIR --quiet`` once per tree (this
tree's ``src`` and, with ``--other``, another ``src``, e.g. 9c28693's), in turns,
on a warm Numba cache (``NUMBA_CACHE_DIR``, one per tree, filled by a first run
that is not recorded), in a process that times its phases with
``time.thread_time`` (the main thread), ``time.process_time`` (all threads) and
``getrusage(RUSAGE_CHILDREN)`` (the process that draws the figures, where there
is one):

``main_before_fly`` (imports, arguments, scenario), ``fly_main_thread_cpu`` and
``fly_process_cpu`` (the trim and the flight: the main thread, and all threads,
with the trim's parallel flights), ``preload_cpu`` (a thread named
``ornithopter-preload``, where a tree runs one), ``parent_pre_fork_after_fly``,
``parent_post_fork`` and ``child_cpu`` (the files after the flight: this
process and the process drawing the figures), ``after_fly_main_thread``,
``total_cpu`` [s].

On a machine whose cores are taken by other jobs the wall time says how busy
the machine was more than what the run needs; ``idle_2core_estimate_s`` is the
wall time on two idle cores that these CPU figures imply (GIL-bound work in one
process runs one thread at a time; compiled flights and the two processes run
side by side): the main thread's CPU before the flight; then the flight phase:
at least the main thread's and any preloading thread's CPU (both Python, one
at a time), at least the main thread's CPU plus half of the trim's flights on
worker threads (``fly_workers_cpu``, measured as ``fly_process_cpu -
fly_main_thread_cpu`` in the runs without a preloading thread), and at least
half of all of it; then, with a figures process,
the longer of the two processes after the fork, else the main thread's CPU
after the flight. The JSON holds every round and the medians.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parents[1] / "src"

#: The main job with phase timers around ``fly``, a preloading thread (where one runs) and the figures' fork.
_PROBE = r"""
import functools, json, resource, sys, threading, time
P, TT = time.process_time, time.thread_time
marks, pre = {}, {}
def mark(k):
    marks[k] = (P(), TT())
import ornithopter.flight as F
from ornithopter.cli import main
try:
    import ornithopter.outputs as O
except ImportError:
    O = None
def wrap(mod, name, key):
    f = getattr(mod, name)
    @functools.wraps(f)
    def g(*a, **k):
        mark(key + "0"); r = f(*a, **k); mark(key + "1"); return r
    setattr(mod, name, g)
wrap(F, "fly", "fly")
_run = threading.Thread.run
def run(self):
    t0 = TT(); _run(self)
    if self.name == "ornithopter-preload":
        pre["cpu"] = TT() - t0
threading.Thread.run = run
FW = getattr(O, "_FigureWriter", None)
if FW is not None:
    _enter = FW.__enter__
    def enter(self):
        r = _enter(self); mark("fork"); return r
    FW.__enter__ = enter
rc = main(["simulate", "--output", sys.argv[1], "--quiet"])
mark("end")
ch = resource.getrusage(resource.RUSAGE_CHILDREN)
res = {"rc": rc, "main_before_fly": marks["fly0"][1], "fly_process_cpu": marks["fly1"][0] - marks["fly0"][0],
       "fly_main_thread_cpu": marks["fly1"][1] - marks["fly0"][1], "preload_cpu": pre.get("cpu", 0.0),
       "child_cpu": ch.ru_utime + ch.ru_stime, "after_fly_main_thread": marks["end"][1] - marks["fly1"][1],
       "total_cpu": marks["end"][0] + ch.ru_utime + ch.ru_stime}
if "fork" in marks:
    res["parent_post_fork"] = marks["end"][1] - marks["fork"][1]
    res["parent_pre_fork_after_fly"] = marks["fork"][1] - marks["fly1"][1]
print("PROBE " + json.dumps(res))
"""


def probe(src: Path, cache: str, out: str) -> dict:
    """One run of the main job with the phase timers; the figures it printed."""
    env = dict(os.environ, NUMBA_CACHE_DIR=cache, PYTHONPATH=str(src))
    text = subprocess.run([sys.executable, "-c", _PROBE, out], env=env, capture_output=True, text=True,
                          check=True).stdout
    line = [ln for ln in text.splitlines() if ln.startswith("PROBE ")][-1]
    return json.loads(line[6:])


def estimate(r: dict, workers: float) -> float:
    """Wall time [s] on two idle cores implied by one run's CPU figures (see the module docstring)."""
    gil = r["fly_main_thread_cpu"] + r["preload_cpu"]     # Python in one process: one thread at a time
    fly = max(gil, r["fly_main_thread_cpu"] + workers / 2.0, (gil + workers) / 2.0)
    if "parent_post_fork" in r:
        return r["main_before_fly"] + fly + r["parent_pre_fork_after_fly"] + max(r["parent_post_fork"],
                                                                                 r["child_cpu"])
    return r["main_before_fly"] + fly + r["after_fly_main_thread"]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--other", type=Path, help="src folder of the tree to compare with (e.g. a 9c28693 worktree)")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--json", metavar="FILE")
    args = ap.parse_args(argv)
    trees = ([("other", args.other)] if args.other else []) + [("this", HERE)]
    runs = []
    with tempfile.TemporaryDirectory() as tmp:
        caches = {name: os.path.join(tmp, f"cache_{name}") for name, _ in trees}
        for name, src in trees:   # fill each tree's cache (not recorded)
            probe(src, caches[name], os.path.join(tmp, f"{name}_warm"))
        for r in range(1, args.rounds + 1):
            for name, src in trees:
                row = probe(src, caches[name], os.path.join(tmp, f"{name}_r{r}"))
                row.update(tree=name, round=r, load=" ".join(f"{x:.2f}" for x in os.getloadavg()))
                runs.append(row)
                print(name, r, {k: round(v, 3) if isinstance(v, float) else v for k, v in row.items()}, flush=True)
    # the trim's flights on worker threads: measured where no preloading thread runs beside them
    plain = [r["fly_process_cpu"] - r["fly_main_thread_cpu"] for r in runs if r["preload_cpu"] == 0.0]
    workers = statistics.median(plain) if plain else 0.0
    summary = {"fly_workers_cpu": round(workers, 3)}
    for name, _ in trees:
        rows = [r for r in runs if r["tree"] == name]
        for key in ("total_cpu", "main_before_fly", "fly_process_cpu", "preload_cpu", "child_cpu",
                    "after_fly_main_thread", "parent_post_fork"):
            vals = [r[key] for r in rows if key in r]
            if vals:
                summary[f"{name} {key}"] = round(statistics.median(vals), 3)
        summary[f"{name} idle_2core_estimate_s"] = round(statistics.median(estimate(r, workers) for r in rows), 3)
    if args.other:
        summary["this/other idle_2core_estimate"] = round(
            summary["this idle_2core_estimate_s"] / summary["other idle_2core_estimate_s"], 3)
        summary["this/other total_cpu"] = round(summary["this total_cpu"] / summary["other total_cpu"], 3)
    for key, value in summary.items():
        print(f"{key}: {value}")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump({"command": "ornithopter simulate --output DIR --quiet (warm Numba cache)",
                       "trees": {name: str(src) for name, src in trees}, "runs": runs, "summary": summary},
                      fh, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
