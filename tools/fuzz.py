"""The release fuzz run: many mutations of every input reader (tests/test_fuzz.py).

The readers: vehicle files (TOML, MJCF, URDF, and the metadata they embed),
scenario files, ``eom`` state and torque files, study files and flight logs.

Usage::

    python tools/fuzz.py                 # 10 000 mutations in all
    python tools/fuzz.py --total 50000
    python tools/fuzz.py --seed 7        # other examples than the CI run's

It runs the fuzz tests with ``ORNITHOPTER_FUZZ_EXAMPLES`` set so that the
tests together make ``--total`` mutations, then prints one record: the
mutations made, how many the loaders accepted and refused, the escapes (any
exception other than InputError: must be 0), the wall time, the machine and
the date, for docs/inputs.md. The exit status is pytest's (0: no escape).
"""

from __future__ import annotations

import argparse
import ast
import datetime
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TESTS = ROOT / "tests" / "test_fuzz.py"


def _n_fuzz_tests() -> int:
    tree = ast.parse(TESTS.read_text(encoding="utf-8"))
    return sum(1 for node in tree.body if isinstance(node, ast.FunctionDef) and node.name.startswith("test_")
               and any(getattr(d, "id", None) == "FUZZ" for d in node.decorator_list))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--total", type=int, default=10_000, help="mutations in all (default 10000)")
    parser.add_argument("--seed", type=int, default=None,
                        help="draw the examples from this seed (default: the derandomized examples of the CI run)")
    args = parser.parse_args(argv)
    n_tests = _n_fuzz_tests()
    per_test = -(-args.total // n_tests)
    with tempfile.TemporaryDirectory() as tmp:
        report = Path(tmp) / "report.json"
        env = dict(os.environ, ORNITHOPTER_FUZZ_EXAMPLES=str(per_test), ORNITHOPTER_FUZZ_REPORT=str(report))
        seed = []
        if args.seed is not None:
            env["ORNITHOPTER_FUZZ_SEEDED"] = "1"
            seed = [f"--hypothesis-seed={args.seed}"]
        start = time.perf_counter()
        rc = subprocess.call([sys.executable, "-m", "pytest", "-q", "-p", "no:randomly", "-p", "no:xdist",
                              "-p", "no:cacheprovider", *seed, str(TESTS)], cwd=ROOT, env=env)
        wall = time.perf_counter() - start
        counts = json.loads(report.read_text(encoding="utf-8")) if report.exists() else {}
    total = {k: sum(c.get(k, 0) for c in counts.values()) for k in ("accepted", "refused", "escaped")}
    record = {
        "mutations": sum(total.values()), "accepted": total["accepted"], "refused": total["refused"],
        "escapes": total["escaped"], "per_test": counts, "examples_per_test": per_test, "seed": args.seed,
        "wall_s": round(wall, 1), "machine": f"{platform.machine()}, {os.cpu_count()} CPUs, {platform.platform()}",
        "python": platform.python_version(), "date": datetime.datetime.now(datetime.timezone.utc).isoformat(
            timespec="seconds"), "pytest_exit": rc,
    }
    print(json.dumps(record, indent=1))
    return rc


if __name__ == "__main__":
    sys.exit(main())
