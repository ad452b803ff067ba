"""``ornithopter mass-properties``: mass properties over the wing stroke (figure, CSV, JSON)."""

from __future__ import annotations

import argparse

from .._files import atomic_write_text
from ._common import add_output_argument, add_vehicle_argument, bounded, vehicle_from_args

#: This module's face is its command (``ornithopter --help``); it exports no Python API.
__all__: list[str] = []

DEFAULT_OUTPUT = "out/mass_properties"


def register(sub) -> None:
    p = sub.add_parser(
        "mass-properties", help="sweep the wing stroke and report the vehicle's mass properties",
        description=(
            "Sweep the vehicle's default wing stroke (the stroke joints moved together over bias +- amplitude, "
            "the other joints at zero) and write: a figure of the centre of mass and the moments of inertia "
            "against the wing angle (PNG and SVG), a CSV of the numbers and mass_properties.json with the "
            "summary figures (total mass, vertical CG shift, moment-of-inertia changes). The inertia is about "
            "the vehicle centre of mass in fuselage-frame axes unless --about origin is given."),
    )
    add_vehicle_argument(p)
    add_output_argument(p, DEFAULT_OUTPUT)
    p.add_argument("--points", metavar="N", type=bounded(2, 100000, integer=True), default=181,
                   help="number of wing angles in the sweep (default: 181)")
    p.add_argument("--about", choices=("com", "origin"), default="com",
                   help="reference point of the inertia: the vehicle centre of mass (default) or the fuselage "
                        "frame origin")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..mass_properties import stroke_sweep
    from ..plots import save_figure
    from ..results import prepare_output, result_set, to_json
    from ..plots.mass_properties import mass_properties_figure

    vehicle = vehicle_from_args(args)
    folder = prepare_output(args.output)
    sweep = stroke_sweep(vehicle, points=args.points, about=args.about)
    summary = sweep.summary()
    summary["vehicle_file"] = str(args.vehicle) if args.vehicle else "built-in slow_hawk"
    summary["files"] = {"figure": ["mass_properties.png", "mass_properties.svg"], "table": "mass_properties.csv"}
    with result_set(folder, "mass-properties", inputs={"vehicle": args.vehicle}) as out:
        atomic_write_text(out / "mass_properties.csv", sweep.to_pandas().to_csv(index=False, float_format="%.10g"))
        save_figure(mass_properties_figure(sweep), out / "mass_properties.png")
        atomic_write_text(out / "mass_properties.json", to_json(summary, indent=2) + "\n")
    out = folder
    ch = summary["moi_change_percent"]
    st = summary["stroke"]
    print(f"{vehicle.name}: total mass {summary['total_mass_kg']:.4f} kg; stroke {', '.join(st['joints'])} "
          f"from {st['min_angle_rad']:.3f} to {st['max_angle_rad']:.3f} rad")
    print(f"vertical CG shift {summary['cg_shift_m']:.4f} m; moment-of-inertia change "
          f"Ixx {ch['Ixx']:.1f} %, Iyy {ch['Iyy']:.1f} %, Izz {ch['Izz']:.1f} % ({summary['reading']})")
    print(f"wrote {out / 'mass_properties.png'}, .svg, .csv, .json")
    return 0
