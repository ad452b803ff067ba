"""Time the main job's first run (empty Numba cache) and second run, in this tree and another, alternately.

Run: ``python benchmarks/bench_first_run.py [--other SRC] [--rounds 2] [--json FILE]``.
Each round runs, for the other tree (``--other``, a ``src`` folder imported
with ``PYTHONPATH``) and then this one, ``ornithopter simulate --output DIR``
twice with a fresh empty ``NUMBA_CACHE_DIR`` (``--keep DIR`` keeps the outputs): the first run compiles every
kernel it uses, the second loads them from the cache the first wrote. The
wall times (seconds, with the load average at the start) go to ``--json FILE``
as ``{"runs": [{"tree", "round", "run", "rc", "wall_s", "load"}, ...]}``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parents[1] / "src"


def one(src: Path, cache: str, out: str) -> tuple[int, float]:
    env = dict(os.environ, PYTHONPATH=str(src), NUMBA_CACHE_DIR=cache)
    t0 = time.perf_counter()
    rc = subprocess.run([sys.executable, "-m", "ornithopter.cli", "simulate", "--output", out], env=env,
                        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL).returncode
    return rc, time.perf_counter() - t0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--other", type=Path, help="src folder of the tree to compare with (e.g. a 9c28693 worktree)")
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--json", metavar="FILE")
    ap.add_argument("--keep", type=Path, help="write each run's outputs under this folder (TREE_rR_runK)")
    args = ap.parse_args(argv)
    trees = ([("other", args.other)] if args.other else []) + [("this", HERE)]
    runs = []
    for r in range(1, args.rounds + 1):
        for name, src in trees:
            with tempfile.TemporaryDirectory() as cache, tempfile.TemporaryDirectory() as tmp:
                out = str(args.keep) if args.keep else tmp
                for k in (1, 2):
                    load = " ".join(f"{x:.2f}" for x in os.getloadavg())
                    rc, wall = one(src, cache, os.path.join(out, f"{name}_r{r}_run{k}"))
                    runs.append({"tree": name, "round": r, "run": k, "rc": rc, "wall_s": round(wall, 2), "load": load})
                    print(f"{name:6} round {r} run {k}: rc {rc}, {wall:6.1f} s (load {load})", flush=True)
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump({"command": "NUMBA_CACHE_DIR=EMPTY ornithopter simulate --output DIR (twice)", "runs": runs},
                      fh, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
