"""Time the main job's first run (empty Numba cache) and second run, in this tree and another, alternately.

Run: ``python benchmarks/bench_first_run.py [--other SRC] [--python NAME=EXE ...] [--rounds 2] [--json FILE]``.
Each round runs, for every tree in turn, ``ornithopter simulate --output DIR``
twice with a fresh empty ``NUMBA_CACHE_DIR`` (``--keep DIR`` keeps the outputs):
the first run compiles every kernel it uses, the second loads them from the
cache the first wrote. A tree is either a ``src`` folder imported with
``PYTHONPATH`` by this interpreter (``--other SRC``, and this tree's own
``src``), or an interpreter with ornithopter installed in its environment
(``--python NAME=EXE``, e.g. the ``bin/python`` of a fresh virtual
environment; then this tree's ``src`` is not run unless ``--this`` is given).
The wall time and the CPU time (user + system of the process) [s], with the
load average at the start, go to ``--json FILE`` as ``{"runs": [{"tree",
"round", "run", "rc", "wall_s", "cpu_s", "load"}, ...], "ratios": {...}}``;
``ratios`` holds, for each tree but the first and each of runs 1 and 2, the
medians over rounds of its wall and CPU times over the first tree's.
On a machine shared with other jobs the CPU time moves much less than the
wall time (which grows with the load), so both are kept. ``--compile`` also
records, for each run, the CPU seconds Numba spent compiling (or loading)
each function (a ``numba:compile`` event listener in the process; exclusive
of the functions it compiled in turn) as ``compile_s`` (total) and
``compile`` (each function of 0.05 s or more, by qualified name).
The CPU time is the process's and its reaped children's: on a first run it
includes the child that compiles the integrator in parallel
(:mod:`ornithopter.sim.precompile`); the compile listener sees the main
process only. ``--serial`` adds this tree run with
``ORNITHOPTER_PARALLEL_COMPILE=0`` (tree ``serial``): the same compile in
one process.
``--warm-rounds N`` adds N rounds of the second run alone (the trees
alternating, each on the cache its last round compiled), recorded as run 2 of
rounds ``rounds + 1 ...``: the second run's ratio is then a median over more
rounds without compiling again.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parents[1] / "src"

#: The main job run with a Numba compile-event listener: exclusive CPU seconds per compiled function, as
#: JSON into the file named by ``$BENCH_COMPILE_JSON`` at exit.
_LISTENER = """
import atexit, collections, json, os, sys, time
from numba.core import event
stack, spent = [], collections.defaultdict(float)
class Listener(event.Listener):
    def on_start(self, ev):
        f = ev.data["dispatcher"].py_func
        stack.append([f.__module__ + "." + f.__qualname__, time.process_time(), 0.0])
    def on_end(self, ev):
        name, t0, inner = stack.pop()
        dt = time.process_time() - t0
        spent[name] += dt - inner
        if stack:
            stack[-1][2] += dt
event.register("numba:compile", Listener())
atexit.register(lambda: json.dump(dict(spent), open(os.environ["BENCH_COMPILE_JSON"], "w")))
from ornithopter.cli import main
sys.exit(main(sys.argv[1:]))
"""


def one(python: str, src: Path | None, cache: str, out: str, listen: str | None = None,
        extra: dict | None = None) -> tuple[int, float, float]:
    """Run the main job once; (exit status, wall time [s], CPU time of the process and its children [s]).

    With ``listen`` (a file name) the compile listener writes its figures there; ``extra``: more
    environment variables.
    """
    env = dict(os.environ, NUMBA_CACHE_DIR=cache, **(extra or {}))
    if listen:
        env["BENCH_COMPILE_JSON"] = listen
    if src is not None:
        env["PYTHONPATH"] = str(src)
    else:
        env.pop("PYTHONPATH", None)
    t0 = time.perf_counter()
    head = [python, "-c", _LISTENER] if listen else [python, "-m", "ornithopter.cli"]
    proc = subprocess.Popen([*head, "simulate", "--output", out], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    proc.returncode = os.waitstatus_to_exitcode(status)
    return proc.returncode, wall, usage.ru_utime + usage.ru_stime


def ratios(runs: list[dict], trees: list[str]) -> dict:
    """Median over rounds of each tree's wall and CPU time over the first tree's, per run."""
    out = {}
    for name in trees[1:]:
        for k in (1, 2):
            for key in ("wall_s", "cpu_s"):
                base = {r["round"]: r[key] for r in runs if r["tree"] == trees[0] and r["run"] == k}
                rs = [r[key] / base[r["round"]] for r in runs
                      if r["tree"] == name and r["run"] == k and base.get(r["round"])]
                if rs:
                    out[f"{name}/{trees[0]} run{k} {key}"] = round(statistics.median(rs), 3)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--other", type=Path, help="src folder of the tree to compare with (e.g. a 9c28693 worktree)")
    ap.add_argument("--python", action="append", default=[], metavar="NAME=EXE",
                    help="a tree installed in the environment of interpreter EXE (repeatable; run in this order)")
    ap.add_argument("--this", action="store_true", help="also run this tree's src when --python is given")
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--json", metavar="FILE")
    ap.add_argument("--compile", action="store_true", help="record the compile time per function (a listener)")
    ap.add_argument("--warm-rounds", type=int, default=0, metavar="N",
                    help="then N more rounds of the second run only, each tree on its last round's cache")
    ap.add_argument("--serial", action="store_true",
                    help="also run this tree with ORNITHOPTER_PARALLEL_COMPILE=0 (tree 'serial')")
    ap.add_argument("--keep", type=Path, help="write each run's outputs under this folder (TREE_rR_runK)")
    args = ap.parse_args(argv)
    trees = [("other", sys.executable, args.other)] if args.other else []
    tree_env = {"serial": {"ORNITHOPTER_PARALLEL_COMPILE": "0"}}
    for spec in args.python:
        name, _, exe = spec.partition("=")
        if not exe:
            ap.error(f"--python {spec!r}: expected NAME=EXE")
        trees.append((name, exe, None))
    if not args.python or args.this:
        trees.append(("this", sys.executable, HERE))
    if args.serial:
        trees.append(("serial", sys.executable, HERE))
    runs = []

    def record(name, python, src, cache, out, r, k):
        load = " ".join(f"{x:.2f}" for x in os.getloadavg())
        listen = os.path.join(cache, "compile.json") if args.compile else None
        rc, wall, cpu = one(python, src, cache, os.path.join(out, f"{name}_r{r}_run{k}"), listen, tree_env.get(name))
        row = {"tree": name, "round": r, "run": k, "rc": rc, "wall_s": round(wall, 2),
               "cpu_s": round(cpu, 2), "load": load}
        if listen and os.path.exists(listen):
            with open(listen, encoding="utf-8") as fh:
                spent = json.load(fh)
            os.remove(listen)
            row["compile_s"] = round(sum(spent.values()), 2)
            row["compile"] = {f: round(v, 2) for f, v in sorted(spent.items(), key=lambda kv: -kv[1])
                              if v >= 0.05}
        runs.append(row)
        extra = f", compile {row['compile_s']:6.1f} s" if "compile_s" in row else ""
        print(f"{name:6} round {r} run {k}: rc {rc}, wall {wall:6.1f} s, cpu {cpu:6.1f} s{extra} "
              f"(load {load})", flush=True)

    with contextlib.ExitStack() as keep:
        last = {}   # each tree's cache of its last round (for --warm-rounds)
        for r in range(1, args.rounds + 1):
            for name, python, src in trees:
                cache = keep.enter_context(tempfile.TemporaryDirectory())
                last[name] = cache
                with tempfile.TemporaryDirectory() as tmp:
                    out = str(args.keep) if args.keep else tmp
                    for k in (1, 2):
                        record(name, python, src, cache, out, r, k)
        for r in range(args.rounds + 1, args.rounds + args.warm_rounds + 1):
            for name, python, src in trees:
                with tempfile.TemporaryDirectory() as tmp:
                    record(name, python, src, last[name], str(args.keep) if args.keep else tmp, r, 2)
    summary = ratios(runs, [t[0] for t in trees])
    for key, value in summary.items():
        print(f"{key}: {value}")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump({"command": "NUMBA_CACHE_DIR=EMPTY ornithopter simulate --output DIR (twice)",
                       "trees": {name: (str(src) if src is not None else python) for name, python, src in trees},
                       "runs": runs, "ratios": summary}, fh, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
