"""``ornithopter orbits``: every periodic orbit of a scenario's trim problem, compared."""

from __future__ import annotations

import argparse

from ._common import add_scenario_argument, scenario_from_args, bounded

#: This module's face is its command (``ornithopter --help``); it exports no Python API.
__all__: list[str] = []


def register(sub) -> None:
    p = sub.add_parser(
        "orbits", help="find every trimmed orbit of a scenario (multi-start search with deflation)",
        description="Search for every periodic orbit of a scenario's trim problem: Sobol starts over a box of the "
                    "unknowns (u, w, q, pitch and the free trim parameters) plus deflation, each orbit trimmed with "
                    "the scenario's law, its Floquet multipliers, mean joint power and orbit metrics. Writes "
                    "orbits.json (sorted by power) and orbits.png/.svg (pitch and heave phase portraits, "
                    "multipliers). Exit status: 0 done (orbits found), 1 no orbit found, 2 bad input.")
    add_scenario_argument(p)
    p.add_argument("--starts", metavar="N", type=bounded(1, 4096, integer=True), default=None,
                   help="starting points of the search (default: the scenario's [trim] starts, 32)")
    p.add_argument("--seed", metavar="N", type=bounded(0, 2**31, integer=True), default=0,
                   help="seed of the Sobol design (default 0)")
    p.add_argument("--output", metavar="DIR", default="out/orbits", help="output folder (default: out/orbits)")
    p.add_argument("--no-figures", action="store_true", help="write orbits.json only")
    p.add_argument("--quiet", action="store_true", help="no progress bar or report")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import sys

    from .._files import atomic_write_text
    from ..families import find_trims
    from ..results import prepare_output, result_set, to_json

    sc = scenario_from_args(args)
    folder = prepare_output(args.output)
    search = find_trims(sc, starts=args.starts, seed=args.seed, progress=not args.quiet)
    if not search.orbits:
        print(f"ornithopter orbits: no orbit found from {search.n_starts} starts (nothing written to {folder})",
              file=sys.stderr)
        return 1
    doc = [{"orbit": k, **o} for k, o in enumerate(search.to_dicts())]
    with result_set(folder, "orbits", inputs={"scenario": sc.source}) as stage:
        atomic_write_text(stage / "orbits.json", to_json(doc, indent=2) + "\n")
        if not args.no_figures:
            from ..plots import save_figure
            from ..plots.orbits import plot_orbits

            save_figure(plot_orbits(search), stage / "orbits.png")
    if not args.quiet:
        print(f"{len(search.orbits)} orbit(s) from {search.n_starts} starts, {search.n_evaluations} one-period "
              f"flights, {search.wall_time:.1f} s (sorted by mean joint power):")
        for k, o in enumerate(search.orbits):
            pars = ", ".join(f"{n} = {v:.5g}" for n, v in o.trim.parameters.items())
            st = o.state
            print(f"  {k}: {pars}; pitch {st['pitch']:.4f} rad, q {st['q']:.4f} rad/s; power {o.power:.4f} W; "
                  f"largest |mu| {max(abs(complex(z)) for z in o.multipliers):.4f} "
                  f"({'stable' if o.stable else 'unstable'}); basin share {o.basin_share:.2f}")
        for msg in search.failed:
            print(f"  (not trimmed with the scenario's law: {msg})")
        print(f"wrote orbits.json{'' if args.no_figures else ', orbits.png, orbits.svg'} to {folder}")
    return 0
