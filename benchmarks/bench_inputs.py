"""Input readers at their size limits: vehicle validation against the body count, study layout, flight-log reading.

    python benchmarks/bench_inputs.py                # trees up to the limit, a 1e5-case study, a 2e5-row log
    python benchmarks/bench_inputs.py --cases 1000000 --rows 2000000   # the study and log limits themselves
    python benchmarks/bench_inputs.py --json         # one JSON record

Vehicle validation (load + every check, the whole-vehicle mass matrix
included) is timed for trees of 16 to 256 bodies (``LIMITS["bodies"]``), as a
star (every body on the root) and with a chain as deep as ``LIMITS["tree_depth"]``
allows, written as TOML, MJCF and URDF; the growth exponent is the slope of
log(time) against log(bodies) between the two largest sizes (2: quadratic).
The study layout is a ``monte_carlo`` design of ``--cases`` cases of two
parameters (``loads_study``: per-case seeds, draws, checks). The log is a
``--rows`` by 8 CSV file read by ``read_log``; the peak of Python allocations
while it is read (``tracemalloc``; NumPy's and pandas' buffers included) is
printed beside its size. Wall and CPU seconds of this process; the source tree
imported is printed first, so that two trees can be compared with ``PYTHONPATH``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import tempfile
import time
import tracemalloc
from datetime import date
from pathlib import Path

import numpy as np
import tomli_w

import ornithopter
from ornithopter.limits import LIMITS
from ornithopter.studies import loads_study
from ornithopter.sysid import read_log
from ornithopter.vehicle import load_vehicle
from ornithopter.vehicle.exchange import to_mjcf, to_urdf
from ornithopter.vehicle.io import loads_vehicle


def tree_doc(n: int, depth: int = 1) -> dict:
    """``n`` bodies: a chain ``depth`` joints deep from the root, the other bodies on the root."""
    inertia = [[0.001, 0.0, 0.0], [0.0, 0.001, 0.0], [0.0, 0.0, 0.001]]
    bodies = {"b0": {"mass": 1.0, "com": [0.0, 0.0, 0.0], "inertia": [[0.01, 0, 0], [0, 0.01, 0], [0, 0, 0.01]]}}
    for i in range(1, n):
        bodies[f"b{i}"] = {"parent": f"b{i - 1}" if 1 < i <= depth else "b0", "mass": 0.1, "com": [0.05, 0, 0],
                           "inertia": inertia, "joint": {"name": f"q{i}", "axis": [0, 1, 0] if i % 2 else [0, 0, 1],
                                                         "origin": [0.1, 0.0, 0.0]}}
    return {"vehicle": {"name": "tree"}, "bodies": bodies}


def _cold_load(path: Path):
    """Load and validate a vehicle file, its whole-vehicle check not cached from an earlier run."""
    from ornithopter.vehicle import description

    description._mass_matrix_problem.cache_clear()
    return load_vehicle(path)


def _timed(fn):
    w, c = time.perf_counter(), time.process_time()
    out = fn()
    return out, time.perf_counter() - w, time.process_time() - c


def bench_trees(folder: Path, sizes) -> dict:
    out = {}
    depth_limit = int(LIMITS["tree_depth"].high) if "tree_depth" in LIMITS else 64  # (older trees: no limit)
    for shape in ("star", "chain"):
        for fmt in ("toml", "mjcf", "urdf"):
            rows = []
            for n in sizes:
                text = tomli_w.dumps(tree_doc(n, 1 if shape == "star" else min(n - 1, depth_limit)))
                if fmt != "toml":
                    v = loads_vehicle(text)
                    text = to_mjcf(v) if fmt == "mjcf" else to_urdf(v)
                path = folder / f"v.{ {'toml': 'toml', 'mjcf': 'xml', 'urdf': 'urdf'}[fmt] }"
                path.write_text(text, encoding="utf-8")
                best = min((_timed(lambda: _cold_load(path))[1:] for _ in range(3)), key=lambda t: t[0])
                rows.append({"bodies": n, "wall_s": round(best[0], 4), "cpu_s": round(best[1], 4)})
            a, b = rows[-2], rows[-1]
            slope = math.log(b["cpu_s"] / a["cpu_s"]) / math.log(b["bodies"] / a["bodies"])
            out[f"{shape}/{fmt}"] = {"runs": rows, "growth_exponent": round(slope, 2)}
    return out


def bench_study(cases: int) -> dict:
    text = (f'[study]\nname = "b"\ndesign = "monte_carlo"\ncases = {cases}\n[run]\nanalysis = "trim"\n'
            '[[parameters]]\nname = "bodies.fuselage.mass"\nmode = "scale"\ndistribution = "normal"\nmean = 1.0\n'
            'std = 0.02\n[[parameters]]\nname = "flight.airspeed"\ndistribution = "uniform"\nlow = 4.0\nhigh = 6.0\n')
    study, wall, cpu = _timed(lambda: loads_study(text))
    return {"cases": study.n_cases, "wall_s": round(wall, 2), "cpu_s": round(cpu, 2),
            "cpu_us_per_case": round(1e6 * cpu / study.n_cases, 1)}


def bench_log(folder: Path, rows: int) -> dict:
    path = folder / "log.csv"
    t = np.arange(rows) * 0.002
    w = 2 * np.pi * 4.7
    cols = {"t_s": t, "u_m_s": 5 + 0.2 * np.cos(w * t), "w_m_s": 0.3 * np.sin(w * t), "q_rad_s": np.cos(w * t),
            "pitch_rad": 0.1 + 0.05 * np.sin(w * t), "altitude_m": 50 + 0.01 * np.sin(w * t),
            "theta11_rad": 0.3 + 0.6 * np.sin(w * t), "theta12_rad": 0.3 + 0.6 * np.sin(w * t)}
    np.savetxt(path, np.column_stack(list(cols.values())), delimiter=",", header=",".join(cols), comments="",
               fmt="%.10g")
    tracemalloc.start()
    log, wall, cpu = _timed(lambda: read_log(path))
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    size = path.stat().st_size
    return {"rows": len(log), "file_MiB": round(size / 2 ** 20, 1), "peak_MiB": round(peak / 2 ** 20, 1),
            "numbers_MiB": round(8 * rows * len(cols) / 2 ** 20, 1), "wall_s": round(wall, 2), "cpu_s": round(cpu, 2)}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="16,32,64,128,256", help="body counts of the trees")
    parser.add_argument("--cases", type=int, default=100_000, help="cases of the monte_carlo study laid out")
    parser.add_argument("--rows", type=int, default=200_000, help="rows of the log read")
    parser.add_argument("--json", action="store_true", help="print one JSON record")
    args = parser.parse_args(argv)
    sizes = [int(x) for x in args.sizes.split(",")]
    if not args.json:
        print(f"ornithopter {ornithopter.__version__} from {Path(ornithopter.__file__).parent}")
    with tempfile.TemporaryDirectory() as tmp:
        record = {"trees": bench_trees(Path(tmp), sizes), "study": bench_study(args.cases),
                  "log": bench_log(Path(tmp), args.rows)}
    record.update(date=str(date.today()), machine=f"{platform.processor() or platform.machine()}, "
                  f"{os.cpu_count()} CPUs, load {os.getloadavg()[0]:.1f}", python=platform.python_version(),
                  source=str(Path(ornithopter.__file__).parent))
    if args.json:
        print(json.dumps(record, indent=1))
        return 0
    for key, r in record["trees"].items():
        runs = ", ".join(f"{x['bodies']}: {x['cpu_s']:.3f}" for x in r["runs"])
        print(f"validate {key:11s} CPU s by bodies {runs}; growth exponent {r['growth_exponent']}")
    s, lg = record["study"], record["log"]
    print(f"study layout: {s['cases']} cases in {s['wall_s']} s ({s['cpu_us_per_case']} us CPU per case)")
    print(f"log read: {lg['rows']} rows, {lg['file_MiB']} MiB file, peak {lg['peak_MiB']} MiB allocated "
          f"({lg['numbers_MiB']} MiB of numbers) in {lg['wall_s']} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
