"""Monte Carlo throughput: the paper_monte_carlo study on a local Dask cluster vs the same cases serially.

    python benchmarks/bench_sweep.py                                  # paired subset: the first 60 cases
    python benchmarks/bench_sweep.py --cases 1000 --serial-cases 100  # the whole study, a serial sample
    python benchmarks/bench_sweep.py --cases 1000 --serial-cases 1000 # the whole study both ways (~25 min)
    python benchmarks/bench_sweep.py --cases 60 --dask-defaults       # also a cluster with Dask's defaults
    python benchmarks/bench_sweep.py --cases 6 --serial-only --warm-up --pieces 3   # a case's cost and its parts
    python benchmarks/bench_sweep.py --study paper_monte_carlo_small --cases 24 --serial-cases 0 --json out.json
                                                                      # the 24-case study on the cluster only
    python benchmarks/bench_sweep.py --serial-only --cases 1 --breakdown 0 --floquet-check 8 --json out.json
                                                                      # the multipliers' finite-difference error

The same cases (trim with Floquet multipliers + 5 s flight each) run in one
command: serially in this process (``run_study(serial=True)``, one thread,
its first case loading the compiled kernels like any fresh process) and on a
local cluster of ``--workers`` single-threaded processes started by
``run_study(workers=N)`` (cluster start-up and each worker's first case
included). ``--dask-defaults`` adds a third run on a cluster with Dask's
default settings (profiler, monitors, work stealing), the A/B of
:data:`ornithopter.studies.runner.LOCAL_CLUSTER_CONFIG`.

Printed: wall times, flights per second, the ratio; the CPU seconds of each
run (this process, and the worker processes from ``RUSAGE_CHILDREN``), which
do not depend on what else runs on the machine; ``cores * serial CPU /
parallel CPU``, the ratio the run would reach on otherwise idle cores; and the load
average before and after each run (other jobs on the machine slow the
parallel run more than the serial one).

With ``--serial-cases K`` below ``--cases``, only the first K cases run
serially, and the serial time of all the cases is estimated by scaling with
the cases' relative costs (their wall times on the workers).

``--serial-only`` skips the cluster (a case's own cost, serially);
``--warm-up`` runs the first case once, untimed, before (its compiled kernels
loaded, so the timed cases are warm); ``--pieces K`` also times, in the same
warm process, the parts of a case: K cold trims of the study's scenario (a new
trim each time, no Floquet multipliers; wall time and one-period flights) and
the trim's setup for a new parameter value (``FlightFlow.setup``: model,
aerodynamics, reference, law and simulator for new ``wing.incidence`` and
``wing.twist_gain`` values). The source tree imported is printed first, so
that two trees can be timed side by side with ``PYTHONPATH``.

``--serial-cases 0`` runs the cluster only. ``--breakdown K`` (default 6)
times, after the runs, the trim and the Floquet multipliers of the first K
cases apart, each as a study case computes them in the tree imported (this
tree: continuation from the nominal orbit, multipliers by blocks; the
previous release: a cold trim, the full monodromy), and the rest of the case
(``rest_s_mean``: the whole case, ``run_case``, minus its trim with the
multipliers — the 5 s flight and the setups). ``--json FILE`` writes
``cases``, ``workers``, ``wall_s``, ``per_case_s``, ``trim_s_mean``,
``floquet_s_mean`` (null with ``--breakdown 0``) and ``cold_trims`` (cases trimmed from a cold start: every
trimmed case in a tree without continuation), ``homotopy_cases`` (cases the
continuation's homotopy trimmed; null in a tree without it), ``flights_per_case`` (the mean
one-period flights of a case's trim and Floquet multipliers), with the load
average, the serial figures when run, and the tree's path.
``--floquet-check K`` (this tree only) compares, on the first K cases, the
Floquet multipliers the study computes (forward differences of the
monodromy's blocks) with central differences of the whole matrix and with a
converged reference (rtol 1e-12): JSON ``floquet_check`` and the largest
differences of the moduli.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import inspect
import logging
import os
import platform
import resource
import tempfile
import time
from datetime import date

import numpy as np

import ornithopter
from ornithopter.studies import load_study, run_case, run_study

TIMING = ("wall_time_s", "simulation_wall_time_s", "real_time_factor", "case_wall_time_s")


def _cpu(who) -> float:
    r = resource.getrusage(who)
    return r.ru_utime + r.ru_stime


def _load() -> str:
    return "/".join(f"{x:.2f}" for x in os.getloadavg())


def _timed(label, fn):
    load0 = _load()
    self0, kids0 = _cpu(resource.RUSAGE_SELF), _cpu(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    table = fn()
    wall = time.perf_counter() - t0
    own, kids = _cpu(resource.RUSAGE_SELF) - self0, _cpu(resource.RUSAGE_CHILDREN) - kids0
    print(f"  {label:<34s} wall {wall:8.1f} s  cpu {own + kids:8.1f} s (client {own:.1f}, workers {kids:.1f})  "
          f"load {load0} -> {_load()}", flush=True)
    return table, wall, own + kids


def _dask_defaults(study, folder, workers):
    from dask.distributed import Client, LocalCluster

    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=":0",
                      silence_logs=logging.ERROR) as cluster, Client(cluster) as client:
        return run_study(study, folder, client=client)


def _pieces(study, k: int) -> None:
    """Time k cold trims of the study's scenario and the trim's setup for a new parameter value."""
    from ornithopter.trim import FlightFlow, trim

    sc = study.scenario
    walls, cpus, flows = [], [], []
    for _ in range(k):
        t0, c0 = time.perf_counter(), time.process_time()
        tr = trim(sc, floquet=False, workers=1)
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
        flows.append(tr.n_evaluations)
    print(f"  cold trim of {sc.name} (no Floquet): median wall {np.median(walls):.3f} s, CPU {np.median(cpus):.3f} s "
          f"(walls {', '.join(f'{w:.3f}' for w in walls)}), {flows[0]} one-period flights; "
          f"parameters {', '.join(f'{k} = {v!r}' for k, v in tr.parameters.items())}", flush=True)
    free = tuple(sc.trim_free)
    start = {name: float(sc.trim_initial.get(name, 0.0)) for name in free}
    flow = FlightFlow(sc, workers=1)
    flow.setup(start)
    n = 200
    t0, c0 = time.perf_counter(), time.process_time()
    for i in range(1, n + 1):
        flow.setup({name: value + 1e-6 * i for name, value in start.items()})
    print(f"  trim setup for a new parameter value (FlightFlow.setup): wall {(time.perf_counter() - t0) / n * 1e3:.3f} ms, "
          f"CPU {(time.process_time() - c0) / n * 1e3:.3f} ms (mean of {n})", flush=True)


def _serial_only(sample, k: int) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        table, wall, cpu = _timed(f"serial, one process ({k} cases)", lambda: run_study(sample, f"{tmp}/serial",
                                                                                        serial=True))
    cost = table["case_wall_time_s"].to_numpy()
    ev = table["trim.n_evaluations"].to_numpy(dtype=float) if "trim.n_evaluations" in table else np.full(k, np.nan)
    print(f"mean case: {wall / k:.3f} s wall, {cpu / k:.3f} s CPU; case wall times: median {np.median(cost):.3f} s, "
          f"{', '.join(f'{c:.3f}' for c in cost)}; trim flights per case: mean {np.nanmean(ev):.1f}")
    print(f"completed {int((table['status'] == 'completed').sum())}/{k}")
    return table, wall


def _breakdown(study, k: int) -> dict:
    """Mean trim and Floquet seconds of the first k cases, each the way a study case computes them.

    This tree's way where it has one (continuation from the nominal orbit, multipliers by blocks), else
    the previous release's (cold trim, full monodromy); the nominal orbit is computed before, untimed.
    """
    import ornithopter.trim as trim_module
    from ornithopter.trim import trim

    warm = hasattr(trim_module, "continuation_start")
    extra, floquet = {}, True
    if warm:
        from ornithopter.studies.runner import _nominal_orbit

        extra, floquet = {"start": _nominal_orbit(study)}, "blocks"
    trims, floquets, rests, cold = [], [], [], 0
    homotopy = warm and "path" in inspect.signature(trim).parameters
    for case in range(k):
        sc = study.case_scenario(case)
        if homotopy:
            extra["path"] = functools.partial(study.case_scenario_at, case)
        try:
            t0 = time.perf_counter()
            tr = trim(sc, floquet=False, workers=1, **extra)
            t1 = time.perf_counter()
            trim(sc, floquet=floquet, workers=1, **extra)
            t2 = time.perf_counter()
            run_case(study, case)
            t3 = time.perf_counter()
        except Exception as exc:  # a case without trim: left out of the means
            print(f"  case {case}: {type(exc).__name__}: {exc}", flush=True)
            continue
        trims.append(t1 - t0)
        floquets.append(max(0.0, (t2 - t1) - (t1 - t0)))
        rests.append(max(0.0, (t3 - t2) - (t2 - t1)))
        cold += not getattr(tr, "continued", False)
    out = {"breakdown_cases": len(trims), "trim_s_mean": float(np.mean(trims)),
           "floquet_s_mean": float(np.mean(floquets)), "rest_s_mean": float(np.mean(rests)),
           "breakdown_cold_trims": cold}
    print(f"  breakdown of {len(trims)} cases: trim {out['trim_s_mean']:.3f} s, Floquet {out['floquet_s_mean']:.3f} s "
          f"(trim with Floquet minus trim without), the rest of the case {out['rest_s_mean']:.3f} s (the case, "
          f"run_case, minus its trim with Floquet: the 5 s flight and the setups), {cold} cold trims", flush=True)
    return out


def _floquet_check(study, k: int) -> dict:
    """The study's Floquet multipliers against central differences and a converged reference, on the first k cases.

    For each case trimmed as the study trims it (continuation from the nominal orbit), the multipliers
    three ways at that orbit: as the study computes them (``trim(..., floquet="blocks")``: forward
    differences of the monodromy's blocks), by central differences of the whole matrix (step
    ``FLOQUET_STEP``, the previous release's way), and a reference (the same central differences at
    rtol 1e-12, atol 1e-13, step 2.5e-5). Compared: the moduli, sorted, by their largest absolute
    difference, and the sets of multipliers inside the unit circle.
    """
    import ornithopter.trim as trim_module
    from ornithopter.studies.runner import _nominal_orbit
    from ornithopter.trim import FlightFlow, trim

    nominal = _nominal_orbit(study)
    rows = []
    for case in range(k):
        sc = study.case_scenario(case)
        tr = trim(sc, floquet="blocks", workers=1, start=nominal)
        ref_sc = sc.replace(rtol=1e-12, atol=1e-13)
        moduli = {"blocks": np.sort(np.abs(tr.floquet_multipliers))[::-1]}
        for name, scenario, step in (("central", sc, trim_module.FLOQUET_STEP), ("reference", ref_sc, 2.5e-5)):
            fq, _, _ = trim_module._floquet(FlightFlow(scenario, workers=1), tr.parameters, tr.p0, tr.v0, step=step)
            moduli[name] = np.sort(np.abs(fq.multipliers))[::-1]
        row = {"case": case,
               "blocks_vs_central": float(np.abs(moduli["blocks"] - moduli["central"]).max()),
               "blocks_vs_reference": float(np.abs(moduli["blocks"] - moduli["reference"]).max()),
               "central_vs_reference": float(np.abs(moduli["central"] - moduli["reference"]).max()),
               "largest_modulus": float(moduli["reference"][0]),
               "same_stability": bool(np.array_equal(moduli["blocks"] < 1.0, moduli["central"] < 1.0))}
        rows.append(row)
        print(f"  Floquet check, case {case}: largest |modulus difference| blocks-central {row['blocks_vs_central']:.2e}, "
              f"blocks-reference {row['blocks_vs_reference']:.2e}, central-reference "
              f"{row['central_vs_reference']:.2e}; same stability {row['same_stability']}", flush=True)
    keys = ("blocks_vs_central", "blocks_vs_reference", "central_vs_reference")
    return {"floquet_check": rows, **{f"floquet_{k}_max": max(r[k] for r in rows) for k in keys}}


def _cold_trims(table) -> int:
    """Cases trimmed from a cold start: the column where the tree has it, else every trimmed case."""
    if "trim.cold_start" in table:
        return int(table["trim.cold_start"].fillna(False).astype(bool).sum())
    return int(table["trim.n_evaluations"].notna().sum())


def _homotopies(table) -> int | None:
    """Cases trimmed by the continuation's homotopy from the nominal values (``trim.homotopy_steps`` > 0), None
    in a tree without it."""
    if "trim.homotopy_steps" not in table:
        return None
    return int((table["trim.homotopy_steps"].fillna(0).astype(int) > 0).sum())


def _flights(table) -> float | None:
    """Mean one-period flights of a case's trim and Floquet multipliers (``trim.n_evaluations``), None without."""
    if "trim.n_evaluations" not in table:
        return None
    ev = table["trim.n_evaluations"].to_numpy(dtype=float, na_value=np.nan)
    return float(np.nanmean(ev)) if np.isfinite(ev).any() else None


def _write_json(path, record: dict) -> None:
    import json

    with open(path, "w", encoding="utf-8") as fh:
        json.dump(record, fh, indent=2)
        fh.write("\n")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=60, help="first N cases of paper_monte_carlo (1000: all)")
    ap.add_argument("--serial-cases", type=int, default=None, help="first K cases run serially (default: N)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--dask-defaults", action="store_true", help="also run on a cluster with Dask's defaults")
    ap.add_argument("--serial-only", action="store_true", help="only the serial run (no cluster)")
    ap.add_argument("--warm-up", action="store_true", help="run the first case once, untimed, before")
    ap.add_argument("--pieces", type=int, default=0, metavar="K",
                    help="also time K cold trims and the trim's setup for a new parameter value")
    ap.add_argument("--study", default="paper_monte_carlo", help="packaged study (paper_monte_carlo_small: 24 cases)")
    ap.add_argument("--breakdown", type=int, default=6, metavar="K",
                    help="time the trim and the Floquet multipliers of the first K cases apart (JSON trim_s_mean, "
                         "floquet_s_mean)")
    ap.add_argument("--floquet-check", type=int, default=0, metavar="K",
                    help="compare the study's Floquet multipliers of the first K cases with central differences and "
                         "a converged reference (this tree only)")
    ap.add_argument("--json", metavar="FILE", help="write cases, workers, wall_s, per_case_s, trim_s_mean, "
                                                   "floquet_s_mean, cold_trims (and more) to FILE")
    args = ap.parse_args()
    full = load_study(args.study)
    n = min(args.cases, full.n_cases)
    k = n if args.serial_cases is None else min(args.serial_cases, n)
    study = dataclasses.replace(full, values=full.values[:n], seeds=full.seeds[:n])
    sample = dataclasses.replace(full, values=full.values[:k], seeds=full.seeds[:k])
    print(f"{date.today()} {platform.node()} ({platform.machine()}, {os.cpu_count()} CPUs): {n} cases of "
          f"{full.name}, {args.workers} workers, {k} serial; ornithopter {ornithopter.__version__} from "
          f"{os.path.dirname(ornithopter.__file__)}", flush=True)
    if args.warm_up:
        t0 = time.perf_counter()
        run_case(full, 0)
        print(f"  warm-up: first case {time.perf_counter() - t0:.1f} s (untimed)", flush=True)
    if args.pieces:
        _pieces(full, args.pieces)
    record = {"date": str(date.today()), "machine": f"{platform.node()} ({platform.machine()}, {os.cpu_count()} CPUs)",
              "tree": os.path.dirname(ornithopter.__file__), "study": full.name, "cases": n,
              "workers": 1 if args.serial_only else args.workers, "load_before": _load()}
    if args.serial_only:
        table, wall = _serial_only(sample, k)
        record.update(cases=k, wall_s=wall, per_case_s=wall / k, cold_trims=_cold_trims(table))
    else:
        record.update(_both(args, study, sample, n, k))
    if args.breakdown:
        record.update(_breakdown(full, min(args.breakdown, full.n_cases)))
    else:  # the keys of the JSON contract are always there: null when not measured
        record.update(trim_s_mean=None, floquet_s_mean=None)
    if args.floquet_check:
        record.update(_floquet_check(full, min(args.floquet_check, full.n_cases)))
    record["load_after"] = _load()
    if args.json:
        _write_json(args.json, record)


def _both(args, study, sample, n: int, k: int) -> dict:
    if k == 0:  # --serial-cases 0: the cluster only
        with tempfile.TemporaryDirectory() as tmp:
            dask, t_dask, c_dask = _timed("local Dask cluster (run_study)",
                                          lambda: run_study(study, f"{tmp}/dask", workers=args.workers))
        done = int((dask["status"] == "completed").sum())
        print(f"local Dask cluster:  {t_dask:8.1f} s  {n / t_dask:6.3f} flights/s; mean case on a worker "
              f"{np.mean(dask['case_wall_time_s']):.3f} s; completed {done}/{n}")
        return {"wall_s": t_dask, "per_case_s": t_dask / n, "cpu_s": c_dask, "completed": done,
                "case_wall_s_mean": float(np.mean(dask["case_wall_time_s"])), "cold_trims": _cold_trims(dask),
                "homotopy_cases": _homotopies(dask), "flights_per_case": _flights(dask)}
    with tempfile.TemporaryDirectory() as tmp:
        serial, t_serial, c_serial = _timed(f"serial, one process ({k} cases)",
                                            lambda: run_study(sample, f"{tmp}/serial", serial=True))
        dask, t_dask, c_dask = _timed("local Dask cluster (run_study)",
                                      lambda: run_study(study, f"{tmp}/dask", workers=args.workers))
        if args.dask_defaults:
            _, t_def, c_def = _timed("local Dask cluster, Dask defaults",
                                     lambda: _dask_defaults(study, f"{tmp}/defaults", args.workers))

    def strip(t):
        return t.drop(columns=[c for c in TIMING if c in t.columns]).reset_index(drop=True)

    same = strip(serial).equals(strip(dask.iloc[:k]))
    cost = dask["case_wall_time_s"].to_numpy()
    scale = float(np.sum(cost) / np.sum(cost[:k]))
    t_ser_all, c_ser_all = t_serial * scale, c_serial * scale
    est = "" if k == n else f" (estimated from {k} cases x {scale:.3f}, the cases' relative costs on the workers)"
    print(f"serial, one process: {t_ser_all:8.1f} s  {n / t_ser_all:6.3f} flights/s{est}")
    cores = min(args.workers, len(os.sched_getaffinity(0)))
    print(f"local Dask cluster:  {t_dask:8.1f} s  {n / t_dask:6.3f} flights/s  ratio {t_ser_all / t_dask:.2f}x; "
          f"CPU-bound ratio {cores} x serial CPU / parallel CPU = {cores * c_ser_all / c_dask:.2f}x")
    print(f"mean case: serial {t_serial / k:.3f} s, on a worker {np.mean(cost):.3f} s")
    if args.dask_defaults:
        print(f"Dask defaults:       {t_def:8.1f} s  {n / t_def:6.3f} flights/s  ratio {t_ser_all / t_def:.2f}x; "
              f"CPU-bound ratio {cores * c_ser_all / c_def:.2f}x")
    print(f"completed {int((dask['status'] == 'completed').sum())}/{n}; serial and Dask tables identical "
          f"(first {k} cases, timing columns aside): {same}")
    return {"wall_s": t_dask, "per_case_s": t_dask / n, "case_wall_s_mean": float(np.mean(cost)),
            "serial_wall_s": t_ser_all, "serial_cases": k,
            "serial_per_case_s": t_serial / k, "cpu_s": c_dask, "completed": int((dask["status"] == "completed").sum()),
            "tables_identical": bool(same), "cold_trims": _cold_trims(dask), "homotopy_cases": _homotopies(dask),
            "flights_per_case": _flights(dask)}


if __name__ == "__main__":
    main()
