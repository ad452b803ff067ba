"""``ornithopter sweep``: run a parameter sweep or Monte Carlo study (local Dask cluster or a scheduler)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..errors import InputError
from ._common import bounded
from ._extras import EXTRAS, require_extra

#: This module's face is its command (``ornithopter --help``); it exports no Python API.
__all__: list[str] = []


def register(sub) -> None:
    p = sub.add_parser(
        "sweep", help="run a parameter sweep or Monte Carlo study on a local Dask cluster or a scheduler",
        description="Run every case of a study (a study TOML file or a packaged study: paper_monte_carlo, "
                    "paper_monte_carlo_small) and write one row per case to DIR/results.parquet and "
                    "DIR/results.csv. Each finished case is written at once to DIR/cases/, so rerunning the same "
                    "command resumes and skips what is done. Without --scheduler a local Dask cluster runs on "
                    "this machine's cores. With --report DIR, draw the figures of a finished study instead. "
                    "DIR is checked before any work; DIR/study.json says whether the results are complete "
                    "(key complete) and DIR/manifest.json lists the tables with their hashes. "
                    "Exit status: 0 every case ran and at least one completed (failed cases are rows with their "
                    "status), 1 no case completed (one line counts them by status) or some cases were lost to "
                    "dying workers (rerun to retry them), 2 bad input.")
    p.add_argument("study", metavar="STUDY", nargs="?", default=None,
                   help="study TOML file or packaged study name (docs/sweeps.md)")
    p.add_argument("--output", metavar="DIR", default=None, help="results folder (required to run a study)")
    p.add_argument("--scheduler", metavar="ADDRESS", default=None,
                   help="address of a running Dask scheduler (e.g. tcp://10.0.0.5:8786); default: start a local "
                        "cluster")
    p.add_argument("--workers", metavar="N", type=bounded(1, 1024, integer=True), default=None,
                   help="worker processes of the local cluster (default: this machine's cores)")
    p.add_argument("--serial", action="store_true", help="run the cases one after another in this process")
    p.add_argument("--chunk-size", metavar="N", type=bounded(1, 1000000, integer=True), default=None,
                   help="cases per Dask task (default: sized from the measured case time)")
    p.add_argument("--report", metavar="DIR", default=None,
                   help="draw the figures of the study in DIR (metric vs parameter, histograms, success rate, "
                        "sensitivity tornado) into DIR/figures/")
    p.add_argument("--metric", metavar="NAME", action="append", default=None,
                   help="metric drawn by --report (repeatable; default: a standard set)")
    p.add_argument("--quiet", action="store_true", help="no progress bar or report lines")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.report is not None:
        if args.study is not None or args.output is not None:
            raise InputError("--report", args.report, "draws the figures of a finished study folder: give no "
                                                      "STUDY or --output with it")
        import warnings

        from ..plots.study import save_report

        if (Path(args.report) / "results.parquet").is_file():
            require_extra("sweep", ("pyarrow",), "--report", args.report, "reading results.parquet")

        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", UserWarning)
            paths = save_report(Path(args.report), metrics=args.metric)
        for w in caught:
            print(f"ornithopter sweep: note: {w.message}", file=sys.stderr)
        if not args.quiet:
            print(f"wrote {len(paths)} figures to {Path(args.report) / 'figures'}/: "
                  + ", ".join(sorted(p.name for p in paths)))
        return 0
    if args.study is None:
        raise InputError("STUDY", None, "give a study file or packaged study name (or --report DIR)")
    if args.output is None:
        raise InputError("--output", None, "required: the folder the results go to (rerun into it to resume)")
    if args.workers is not None and args.workers < 1:
        raise InputError("--workers", args.workers, "must be a positive integer")
    if args.chunk_size is not None and args.chunk_size < 1:
        raise InputError("--chunk-size", args.chunk_size, "must be a positive integer")
    if args.serial and (args.scheduler or args.workers):
        raise InputError("--serial", True, "runs in this process: give no --scheduler or --workers with it")
    require_extra("sweep", ("pyarrow",) if args.serial else EXTRAS["sweep"], "STUDY", args.study,
                  "the results table results.parquet" if args.serial
                  else "running the cases on Dask and the results table results.parquet")
    from ..studies import load_study, run_study

    study = load_study(Path(args.study))
    log = None if args.quiet else (lambda text: print(text, file=sys.stderr, flush=True))
    table = run_study(study, Path(args.output), scheduler=args.scheduler, workers=args.workers, serial=args.serial,
                      chunk_size=args.chunk_size, progress=not args.quiet, log=log)
    complete = bool(table.attrs.get("complete", True))
    if not args.quiet:
        counts = table["status"].value_counts().to_dict()
        print(f"{len(table)} cases: " + ", ".join(f"{v} {k}" for k, v in counts.items())
              + f"; table {Path(args.output) / 'results.parquet'} (and results.csv), "
              + ("complete" if complete else "NOT complete: rerun the same command to retry the lost cases"))
    if len(table) and not (table["status"] == "completed").any():
        from ..studies.runner import failure_summary

        print(f"ornithopter sweep: error: {args.study}: 0 of {len(table)} cases completed ({failure_summary(table)}); "
              f"the rows are in {Path(args.output) / 'results.csv'}", file=sys.stderr)
        return 1
    return 0 if complete else 1
