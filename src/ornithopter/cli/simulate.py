"""``ornithopter simulate``: the main job — trim, simulate and plot a scenario (the paper's case by default)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ._common import add_scenario_argument, scenario_from_args, limited

#: This module's face is its command (``ornithopter --help``); it exports no Python API.
__all__: list[str] = []


def register(sub) -> None:
    p = sub.add_parser(
        "simulate", help="trim and simulate a flight scenario (default: the paper's trimmed level flight)",
        description="Trim the periodic flapping flight of a scenario by shooting, simulate it, and write the "
                    "flight path and state-history figures, the 3-D browser view (flight.html), the trajectory (CSV + NPZ + "
                    "netCDF trajectory.nc) and summary.json, and sensors.csv when the scenario has [sensors] "
                    "(docs/sensors.md). With no "
                    "arguments: the paper's case (built-in Slow Hawk, quasi-steady aerodynamics, 4.7 Hz, "
                    "5 m/s, tail -0.3491 rad). Exit status: 0 completed, 1 no trim found, 2 bad input, "
                    "3 the run stopped early (ground contact, envelope, non-finite state).")
    add_scenario_argument(p)
    p.add_argument("--vehicle", metavar="FILE", default=None,
                   help="vehicle TOML replacing the scenario's vehicle")
    p.add_argument("--duration", metavar="S", type=limited("duration"), default=None,
                   help="simulated time after trim [s] (default: the scenario's, 5 s for the paper's case)")
    p.add_argument("--output", metavar="DIR", default="out/simulate", help="output folder (default: out/simulate)")
    p.add_argument("--no-trim", action="store_true",
                   help="skip the periodic trim: start from the cycle-averaged guess")
    p.add_argument("--no-floquet", action="store_true", help="skip the Floquet multipliers of the trimmed orbit")
    p.add_argument("--no-figures", action="store_true", help="write data only (no figures, no flight.html)")
    p.add_argument("--quiet", action="store_true", help="no progress bars or report")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..sim.precompile import start

    # on a cold Numba cache a second process compiles the integrator meanwhile (ornithopter.sim.precompile)
    with start() as warm:
        return _run(args, warm)


def _run(args: argparse.Namespace, warm) -> int:
    from ..flight import check_resources, fly, prepare
    from ..metrics import ORBIT_DEPARTURE_THRESHOLD
    from ..outputs import preload, save_flight
    from ..plausibility import warning_lines
    from ..results import prepare_output
    from ..trim import TrimError
    from ..vehicle import load_vehicle

    vehicle = None if args.vehicle is None else load_vehicle(Path(args.vehicle))
    over = {"vehicle": vehicle, "vehicle_source": args.vehicle}
    sc = scenario_from_args(args, **over)   # imports the control laws: their kernels compile here
    if args.duration is not None:
        sc = sc.replace(duration=float(args.duration))
    out = prepare_output(args.output)
    check_resources(sc, out, key="simulation.duration" if args.duration is None else "--duration")
    if warm.started:
        warm.release()   # the child compiles the integrator while this process compiles the force kernels
        if prepare(sc).simulator().compiled:
            preload(figures=not args.no_figures)   # imports the outputs need, while the child may still compile
            warm.join()
        else:            # the flight runs through SciPy: the compiled integrator is not needed
            warm.stop()
    try:
        flight = fly(sc, do_trim=False if args.no_trim else None, floquet=not args.no_floquet,
                     progress=not args.quiet)
    except TrimError as exc:
        print(f"ornithopter simulate: {exc} (nothing written to {out})", file=sys.stderr)
        return 1
    paths = save_flight(flight, out, figures=not args.no_figures)
    s = flight.summary()
    for line in warning_lines(s["plausibility"]):
        print(f"ornithopter simulate: warning: {line}", file=sys.stderr)
    if s["orbit_departure_time_s"] is not None:
        print(f"ornithopter simulate: warning: the flight left its trimmed orbit at t = "
              f"{s['orbit_departure_time_s']:.3f} s (distance from the orbit {s['orbit_distance_max']:.3g} at most, "
              f"beyond {ORBIT_DEPARTURE_THRESHOLD:g}; summary.json orbit_departure_time_s, docs/flight.md)",
              file=sys.stderr)
    if not args.quiet:
        tr = flight.trim
        if tr is not None:
            pars = ", ".join(f"{k} = {v:.6g}" for k, v in tr.parameters.items())
            floq = (f", largest Floquet multiplier modulus {max(s['floquet_moduli']):.4f}"
                    if s["floquet_moduli"] else "")
            print(f"trimmed: {pars}; pitch {tr.pitch:.4f} rad, residual {tr.residual:.2e}{floq}")
        print(f"simulated {s['duration_s']:.3g} s ({flight.result.reason}); mean airspeed "
              f"{s['mean_airspeed_m_s']:.4f} m/s, mean climb {s['mean_climb_rate_m_s']:.2e} m/s, pitch amplitude "
              f"{s['pitch_amplitude_rad']:.4f} rad, wing tracking error {s['wing_tracking_error_max_rad']:.2e} rad")
        print(f"wall time {s['wall_time_s']:.1f} s (simulation {s['real_time_factor']:.1f}x real time)")
        print(f"wrote {len(paths)} outputs and manifest.json to {args.output}/: "
              + ", ".join(sorted(p.name for p in paths.values())))
    return 0 if flight.result.completed else 3

