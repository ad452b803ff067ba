"""``ornithopter trim``: trim a scenario's periodic flight and report its Floquet stability."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from .._files import atomic_write_text
from ._common import add_scenario_argument, scenario_from_args

#: This module's face is its command (``ornithopter --help``); it exports no Python API.
__all__: list[str] = []


def register(sub) -> None:
    p = sub.add_parser(
        "trim", help="trim a scenario's periodic flight and report its Floquet multipliers",
        description="Find the periodic orbit of a scenario by shooting over one flap period (the free trim "
                    "parameters, the initial u, w, q and pitch) and compute its Floquet multipliers. Prints a "
                    "report and writes trim.json. Exit status: 0 trimmed, 1 no trim found, 2 bad input.")
    add_scenario_argument(p)
    p.add_argument("--vehicle", metavar="FILE", default=None, help="vehicle TOML replacing the scenario's vehicle")
    p.add_argument("--output", metavar="DIR", default="out/trim", help="output folder (default: out/trim)")
    p.add_argument("--no-floquet", action="store_true", help="skip the Floquet multipliers")
    p.add_argument("--quiet", action="store_true", help="no progress bar or report")
    p.set_defaults(func=run)


def report(result) -> str:
    """Readable summary of a :class:`~ornithopter.trim.TrimResult`."""
    d = result.to_dict()
    lines = ["trimmed parameters:"]
    lines += [f"  {k} = {v:.8g}" for k, v in result.parameters.items()]
    s = d["initial_state"]
    lines.append(f"orbit start: u = {s['u']:.6f} m/s, w = {s['w']:.6f} m/s, q = {s['q']:.6f} rad/s, "
                 f"pitch = {s['pitch']:.6f} rad")
    lines.append(f"periodicity residual {result.residual:.2e}; mean airspeed {result.mean_airspeed:.8f} m/s, "
                 f"mean climb rate {result.mean_climb_rate:.2e} m/s")
    if result.xf0 is not None:
        xf = np.asarray(result.xf0, dtype=float)
        lines.append(f"aerodynamic lag states: {xf.size}, periodic too (rms {np.sqrt(np.mean(xf ** 2)):.4g}, "
                     f"largest |x| {np.max(np.abs(xf)):.4g}; all in trim.json lag_states)")
    if result.floquet_multipliers is not None:
        lines.append("Floquet multipliers (largest first; dominant state of the mode):")
        for z, name in zip(result.floquet_multipliers, result.dominant_states()):
            lines.append(f"  {z.real:+.6f} {z.imag:+.6f}i   |mu| = {abs(z):.6f}   {name}")
        lines.append("orbit is " + ("stable" if result.stable else "unstable (a multiplier outside the unit circle)"))
    lines.append(f"{result.n_evaluations} one-period integrations, {result.wall_time:.1f} s")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    from ..results import prepare_output, result_set, to_json
    from ..families import trim_selected
    from ..trim import TrimError, trim
    from ..vehicle import load_vehicle

    vehicle = None if args.vehicle is None else load_vehicle(Path(args.vehicle))
    over = {"vehicle": vehicle, "vehicle_source": args.vehicle}
    sc = scenario_from_args(args, **over)
    folder = prepare_output(args.output)
    try:
        # [trim] select other than first: the orbit that rule chooses among every orbit a search finds
        result = (trim(sc, floquet=not args.no_floquet, progress=not args.quiet) if sc.trim_select == "first" else
                  trim_selected(sc, floquet=not args.no_floquet, progress=not args.quiet))
    except TrimError as exc:
        print(f"ornithopter trim: {exc} (nothing written to {folder})", file=sys.stderr)
        return 1
    doc = result.to_dict()
    doc["floquet_states"] = list(result.floquet_states)
    doc["scenario"] = sc.to_dict()
    out = folder / "trim.json"
    with result_set(folder, "trim", inputs={"scenario": sc.source, "vehicle": args.vehicle}) as stage:
        atomic_write_text(stage / "trim.json", to_json(doc, indent=2) + "\n")
    if not args.quiet:
        print(report(result))
        print(f"wrote {out}")
    return 0
