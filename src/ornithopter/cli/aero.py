"""``ornithopter aero``: wind-tunnel run of an aerodynamic model over one stroke."""

from __future__ import annotations

import argparse

from .._files import atomic_path, atomic_write_text
from ._common import add_output_argument, add_vehicle_argument, bounded, limited, vehicle_from_args

#: This module's face is its command (``ornithopter --help``); it exports no Python API.
__all__: list[str] = []


#: Model names offered by ``--model`` (the keys of :data:`ornithopter.aero.MODELS`; kept here so that
#: building the parser does not import the compiled kernels).
MODEL_NAMES = ("quasi_steady", "wagner", "delaurier")


def register(sub) -> None:
    p = sub.add_parser(
        "aero", help="wind-tunnel run of an aerodynamic model over one stroke",
        description="Hold the fuselage at constant level velocity, flap the wings with the vehicle's stroke "
                    "(tail at the paper's trim theta13 = -0.3491 rad) and write the lift, thrust and pitching "
                    "moment over one stroke (CSV + PNG), the spanwise lift at a few stroke phases (PNG + CSV) and "
                    "aero_summary.json with the cycle means in the fuselage frame.")
    add_vehicle_argument(p)
    p.add_argument("--model", choices=MODEL_NAMES, default="quasi_steady",
                   help="aerodynamic model (default: quasi_steady)")
    p.add_argument("--airspeed", type=limited("velocity"), default=5.0, metavar="U", help="airspeed [m/s] (default 5)")
    p.add_argument("--frequency", type=limited("frequency"), default=None, metavar="F",
                   help="flapping frequency [Hz] (default: the vehicle's stroke frequency)")
    p.add_argument("--strips", type=limited("strips"), default=20, metavar="N", help="strips per surface (default 20)")
    p.add_argument("--cycles", type=bounded(1, 1000, integer=True), default=3, metavar="N",
                   help="cycles run for models with states; the last is reported (default 3)")
    p.add_argument("--samples", type=bounded(2, 100000, integer=True), default=200, metavar="N", help="samples over the stroke (default 200)")
    add_output_argument(p, "out/aero")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from ..aero import make_model, wind_tunnel
    from ..plots.aero import plot_spanwise_lift, plot_stroke_loads

    from ..errors import InputError
    from ..results import prepare_output, result_set, to_json

    vehicle = vehicle_from_args(args)
    folder = prepare_output(args.output)
    try:
        model = make_model(args.model, vehicle, n_strips=args.strips)
        result = wind_tunnel(model, airspeed=args.airspeed, frequency=args.frequency, cycles=args.cycles,
                             samples=args.samples, progress=True)
    except InputError as exc:
        if exc.file is None:
            raise exc.with_file(args.vehicle or "command line") from None
        raise
    with result_set(folder, "aero", inputs={"vehicle": args.vehicle, "model": args.model}) as out:
        with atomic_path(out / "stroke_loads.csv") as tmp:
            result.to_pandas().to_csv(tmp, index=False, float_format="%.9g")
        import pandas as pd

        spans = {"phase": np.repeat(result.phase, result.strip_span.size),
                 "surface": np.tile([result.surface_names[i] for i in result.strip_surface], result.phase.size),
                 "y0_m": np.tile(result.strip_span, result.phase.size),
                 "lift_per_span_N_m": (result.strip_lift / result.strip_width).ravel()}
        with atomic_path(out / "spanwise_lift.csv") as tmp:
            pd.DataFrame(spans).to_csv(tmp, index=False, float_format="%.9g")
        import matplotlib.pyplot as plt

        for name, fn in (("stroke_loads.png", plot_stroke_loads), ("spanwise_lift.png", plot_spanwise_lift)):
            with atomic_path(out / name) as tmp:
                fig = fn(result, tmp)
                plt.close(fig)
        summary = result.summary()
        summary["vehicle"] = vehicle.name
        summary["strips_per_surface"] = args.strips
        atomic_write_text(out / "aero_summary.json", to_json(summary, indent=2) + "\n")
    out = folder
    print(f"{args.model}: mean lift {summary['mean_lift_N']:.4g} N, mean thrust {summary['mean_thrust_N']:.4g} N, "
          f"mean pitch moment {summary['mean_pitch_moment_Nm']:.4g} N m; wrote {out}/")
    return 0
