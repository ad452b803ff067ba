"""``ornithopter continue``: a trimmed orbit followed along one scenario parameter, with its bifurcations."""

from __future__ import annotations

import argparse
import sys

from ._common import add_scenario_argument, scenario_from_args, bounded

#: This module's face is its command (``ornithopter --help``); it exports no Python API.
__all__: list[str] = []


def _range(text: str):
    """``LO:HI`` as two floats (argparse type; an empty or reversed range is refused later, naming --range)."""
    parts = text.split(":")
    if len(parts) != 2:
        raise argparse.ArgumentTypeError(f"{text!r}: must be LO:HI, two numbers")
    try:
        return float(parts[0]), float(parts[1])
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: must be LO:HI, two numbers") from None


def register(sub) -> None:
    p = sub.add_parser(
        "continue", help="follow a trimmed orbit along a scenario parameter; folds, period doublings, "
                         "Neimark-Sacker points",
        description="Pseudo-arclength continuation of a scenario's trimmed orbit in one registry parameter "
                    "(flight.airspeed, stroke.frequency, stroke.amplitude, joint.theta13, bodies.<body>.com[k], "
                    "...), from the scenario's value to both ends of --range, with the bifurcations located and "
                    "the period-2 family followed from a period doubling. Writes branch.parquet and branch.csv "
                    "(one row per point), bifurcations.json and bifurcation.png/.svg. Exit status: 0 complete, "
                    "1 a branch stopped early (the reason is printed), 2 bad input.")
    add_scenario_argument(p)
    p.add_argument("--parameter", metavar="NAME", required=True,
                   help="registry name of the continuation parameter (docs/scenarios.md, e.g. flight.airspeed)")
    p.add_argument("--range", metavar="LO:HI", type=_range, required=True, dest="span",
                   help="range of the parameter, in its unit; it must contain the scenario's value")
    p.add_argument("--orbit", metavar="K", type=bounded(0, 1000, integer=True), default=None,
                   help="continue the K-th orbit of `ornithopter orbits` (by power; default: the scenario's trim)")
    p.add_argument("--starts", metavar="N", type=bounded(1, 4096, integer=True), default=None,
                   help="starts of the orbit search for --orbit (default: [trim] starts)")
    p.add_argument("--max-points", metavar="N", type=bounded(2, 10000, integer=True), default=100,
                   help="most regular points each way (default 100)")
    p.add_argument("--metric", metavar="COLUMN", default="mean_joint_power_W",
                   help="branch-table column of the diagram (default mean_joint_power_W; e.g. pitch, "
                        "pitch_amplitude_rad, wing.incidence)")
    p.add_argument("--output", metavar="DIR", default="out/continue", help="output folder (default: out/continue)")
    p.add_argument("--no-figures", action="store_true", help="write the tables only")
    p.add_argument("--quiet", action="store_true", help="no progress bar or report")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from .._files import atomic_write_text
    from ..errors import InputError
    from ..families import STATE_NAMES, check_continuation, continue_trim
    from ..metrics import ORBIT_METRICS
    from ..results import prepare_output, result_set, to_json
    from ..trim import TrimError

    sc = scenario_from_args(args)
    lo, hi = args.span
    try:
        check_continuation(sc, args.parameter, lo, hi)
    except InputError as exc:
        raise exc.with_key({"parameter": "--parameter", "range": "--range"}.get(exc.key, exc.key)) from None
    columns = {args.parameter, *STATE_NAMES, *sc.trim_free, "mean_joint_power_W", "max_abs_multiplier", *ORBIT_METRICS}
    if args.metric not in columns:
        raise InputError("--metric", args.metric, f"must be a column of the branch table ({', '.join(sorted(columns))})")
    folder = prepare_output(args.output)
    try:
        branch = continue_trim(sc, args.parameter, lo, hi, orbit=args.orbit, starts=args.starts,
                               progress=not args.quiet, max_points=args.max_points)
    except TrimError as exc:
        print(f"ornithopter continue: {exc} (nothing written to {folder})", file=sys.stderr)
        return 1
    except InputError as exc:
        if exc.key == "orbit":
            raise exc.with_key("--orbit") from None
        raise
    frame = branch.to_pandas()
    doc = {"parameter": args.parameter, "unit": branch.unit, "range": [lo, hi], "complete": branch.complete,
           "stop_reason": branch.stop_reason, "start": branch.start.to_dict(), "bifurcations": branch.bifurcations}
    with result_set(folder, "continue", inputs={"scenario": sc.source}) as stage:
        frame.to_parquet(stage / "branch.parquet", index=False)
        atomic_write_text(stage / "branch.csv", frame.to_csv(index=False))
        atomic_write_text(stage / "bifurcations.json", to_json(doc, indent=2) + "\n")
        if not args.no_figures:
            from ..plots import save_figure
            from ..plots.orbits import plot_branch

            save_figure(plot_branch(branch, args.metric), stage / "bifurcation.png")
    if not args.quiet:
        print(f"{len(frame)} points in {args.parameter} over [{lo:g}, {hi:g}] {branch.unit}, "
              f"{branch.n_evaluations} one-period flights, {branch.wall_time:.1f} s")
        for b in branch.bifurcations:
            mu = complex(*b["multiplier"])
            print(f"  {b['type']} at {args.parameter} = {b['parameter_value']:.6g} (branch {b['branch']}), "
                  f"multiplier {mu.real:+.4f}{mu.imag:+.4f}i")
        print(f"wrote branch.parquet, branch.csv, bifurcations.json"
              f"{'' if args.no_figures else ', bifurcation.png, bifurcation.svg'} to {folder}")
    if not branch.complete:
        print(f"ornithopter continue: the branch stopped early: {branch.stop_reason}", file=sys.stderr)
        return 1
    return 0
