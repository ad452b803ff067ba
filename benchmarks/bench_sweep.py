"""Monte Carlo throughput: the paper_monte_carlo study on a local Dask cluster vs the same cases serially.

    python benchmarks/bench_sweep.py                 # the first 40 cases (a representative subset)
    python benchmarks/bench_sweep.py --cases 1000    # the whole 1000-case study

Both runs fly the same cases (trim with Floquet multipliers + 5 s flight each):
serially in this process (``run_study(serial=True)``, one thread) and on a
local cluster of ``--workers`` single-threaded processes (cluster start-up
included). Prints wall times, the ratio and flights per second, and the
1000-case wall time extrapolated from the subset when a subset is run.
"""

from __future__ import annotations

import argparse
import dataclasses
import platform
import tempfile
import time
from datetime import date

from ornithopter.studies import load_study, run_study


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--cases", type=int, default=40)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    full = load_study("paper_monte_carlo")
    n = min(args.cases, full.n_cases)
    study = dataclasses.replace(full, values=full.values[:n], seeds=full.seeds[:n])
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        serial = run_study(study, f"{tmp}/serial", serial=True)
        t_serial = time.perf_counter() - t0
        t0 = time.perf_counter()
        dask = run_study(study, f"{tmp}/dask", workers=args.workers)
        t_dask = time.perf_counter() - t0
    same = serial.drop(columns=[c for c in serial.columns if "wall_time" in c or c == "real_time_factor"]).equals(
        dask.drop(columns=[c for c in dask.columns if "wall_time" in c or c == "real_time_factor"]))
    print(f"{date.today()} {platform.node()} ({platform.processor() or platform.machine()}), {n} cases of "
          f"paper_monte_carlo, {args.workers} workers")
    print(f"serial, one process: {t_serial:8.1f} s  {n / t_serial:6.3f} flights/s")
    print(f"local Dask cluster:  {t_dask:8.1f} s  {n / t_dask:6.3f} flights/s  (ratio {t_serial / t_dask:.2f}x)")
    print(f"completed {int((dask['status'] == 'completed').sum())}/{n}; tables identical: {same}")
    if n < full.n_cases:
        print(f"extrapolated to {full.n_cases} cases (linear in cases, start-up counted once): serial "
              f"{t_serial / n * full.n_cases:.0f} s, Dask {t_dask / n * full.n_cases:.0f} s")


if __name__ == "__main__":
    main()
