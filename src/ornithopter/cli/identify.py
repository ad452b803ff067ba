"""``ornithopter identify``: estimate scenario parameters from a flight log, with error bounds."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from .._files import atomic_write_text
from ._common import add_scenario_argument, scenario_from_args, bounded
from ..errors import InputError

#: This module's face is its command (``ornithopter --help``); it exports no Python API.
__all__: list[str] = []

METHODS = ("equation_error", "output_error", "periodic", "metrics")


def register(sub) -> None:
    p = sub.add_parser(
        "identify", help="estimate scenario parameters from a flight log (equation error, output error, periodic)",
        description="Fit the free parameters (trim vocabulary: aero.*, wing.incidence, wing.twist_gain, stroke.*, "
                    "joint.*) of a scenario's model to a flight log whose columns are those of trajectory.csv, "
                    "or the sensor channels of sensors.csv (imu_*, mocap_*; output_error fits them through the "
                    "scenario's [sensors], the measurement model: docs/sensors.md). "
                    "Starting values come from the scenario (its trimmed flight). Writes identification.json, "
                    "identified_scenario.toml and figures. --method metrics fits the re-trimmed orbit's summary metrics to "
                    "reference metrics (--reference, e.g. the Slow Hawk flight test) instead of a log. "
                    "Exit status: 0 converged, 1 not converged, 2 bad input.")
    add_scenario_argument(p)
    p.add_argument("--log", metavar="LOG.csv", default=None,
                   help="flight log (CSV, trajectory.csv columns); required except for --method metrics")
    p.add_argument("--reference", metavar="FILE", default=None,
                   help="--method metrics: reference metrics (TOML of value, unit, source[, uncertainty]) or a "
                        "packaged name (default: slow_hawk_flight_test)")
    p.add_argument("--free", metavar="NAME[,NAME...]", required=True, help="parameters to estimate")
    p.add_argument("--method", choices=METHODS, default="output_error",
                   help="equation_error (fast, biased by noise), output_error (maximum likelihood, multiple "
                        "shooting; default), periodic (fit the periodic orbit to the phase-averaged stroke) or "
                        "metrics (fit the re-trimmed orbit's summary metrics to --reference)")
    p.add_argument("--channels", metavar="NAME[,NAME...]", default=None,
                   help="log channels fitted by output_error/periodic (default: u, w, q, pitch, altitude, "
                        "ax, az where logged; else imu_acc_x, imu_acc_z, imu_gyro_q, mocap_pitch, mocap_z)")
    p.add_argument("--noise", metavar="CHANNEL=SIGMA[,...]", default=None,
                   help="known noise standard deviations per channel (default: estimated)")
    p.add_argument("--bounds", metavar="NAME=LO:HI[,...]", default=None,
                   help="output_error/metrics: parameter bounds overriding the physical defaults (an empty side is "
                        "unbounded)")
    p.add_argument("--uncertainty", type=bounded(0.0, 10.0, lo_open=True), default=None, metavar="REL",
                   help="--method metrics: relative uncertainty of reference values that state none (default 0.1)")
    p.add_argument("--segment-periods", type=bounded(0.25, 1000.0, "flap periods"), default=None,
                   help="output_error segment length in flap periods (default 2)")
    p.add_argument("--output", metavar="DIR", default="out/identify", help="output folder (default: out/identify)")
    p.add_argument("--no-figures", action="store_true", help="skip the figures")
    p.add_argument("--quiet", action="store_true", help="no progress or report")
    p.set_defaults(func=run)


def _parse_noise(text):
    out = {}
    if not text:
        return out
    for item in text.split(","):
        name, sep, val = item.partition("=")
        try:
            value = float(val)
        except ValueError:
            value = math.nan
        if not sep or not math.isfinite(value) or value < 0:
            raise InputError("--noise", item, "must be CHANNEL=SIGMA with SIGMA a number >= 0")
        out[name.strip()] = value
    return out


def identified_toml(scenario, ident) -> str:
    """TOML text of the scenario with the identified values written in (loadable by ``simulate --scenario``)."""
    import tomli_w

    from ..validation import read_toml

    doc = {}
    src = scenario.file
    if src and Path(src).is_file():
        doc = read_toml(src, "scenario file")
        veh = doc.get("scenario", {}).get("vehicle")
        if isinstance(veh, str) and (veh.endswith(".toml")) and not Path(veh).is_absolute():
            doc["scenario"]["vehicle"] = str((Path(src).parent / veh).resolve())
    doc.setdefault("scenario", {})
    doc["scenario"]["name"] = f"{scenario.name}_identified"
    doc["scenario"]["description"] = (f"{scenario.name} with parameters identified from a flight log by "
                                      f"{ident.method} ({', '.join(ident.names)})")
    notes = []
    for name, value in zip(ident.names, ident.estimate):
        value = float(value)
        if name.startswith("aero."):
            doc.setdefault("aero", {}).setdefault("params", {})[name.removeprefix("aero.")] = value
        elif name.startswith("joint."):
            doc.setdefault("joints", {})[name.removeprefix("joint.")] = value
        elif name.startswith("stroke."):
            doc.setdefault("stroke", {})[name.removeprefix("stroke.")] = value
        elif name in scenario.trim_free:
            doc.setdefault("trim", {}).setdefault("initial", {})[name] = value
            notes.append(f"# {name} = {value:.10g} identified; `simulate` re-trims it (it is a [trim] free parameter)")
        else:
            notes.append(f"# {name} = {value:.10g} identified (no scenario key holds it; free it in [trim] to use it)")
    header = ["# identified by `ornithopter identify`", *notes, ""]
    return "\n".join(header) + tomli_w.dumps(doc)


def run(args: argparse.Namespace) -> int:
    from ..results import prepare_output
    from ..sysid import read_log
    from ..sysid.bounds import parse_bounds
    from ..sysid.common import check_free
    from ..sysid.equation_error import equation_error
    from ..sysid.output_error import output_error, periodic_fit

    sc = scenario_from_args(args)
    free = check_free(sc, [n for n in args.free.split(",") if n.strip()], source="--free")
    bounds = parse_bounds(args.bounds)
    if args.method == "metrics":
        return _run_metrics(args, sc, free, bounds)
    if args.log is None:
        raise InputError.rule_only("--log", f"--method {args.method} needs a flight log (--log LOG.csv)")
    if args.reference is not None or args.uncertainty is not None:
        raise InputError.rule_only("--reference" if args.reference is not None else "--uncertainty", "only --method metrics takes reference metrics")
    if bounds and args.method != "output_error":
        raise InputError("--bounds", args.bounds, "bounds are taken by --method output_error and metrics")
    if bounds:
        from ..sysid.bounds import resolve_bounds
        from ..sysid.common import base_parameters

        resolve_bounds(free, [base_parameters(sc, free)[1][n] for n in free], bounds, source="--bounds")
    if args.segment_periods is not None and args.method != "output_error":
        raise InputError("--segment-periods", args.segment_periods, "is for --method output_error")
    args.segment_periods = 2.0 if args.segment_periods is None else args.segment_periods
    noise = _parse_noise(args.noise)
    aero = sc.setup({}).aero if sc.aero_model != "none" else None
    nf = int(getattr(aero, "n_states", 0) or 0) if aero is not None else 0
    log = read_log(Path(args.log), vehicle=sc.vehicle, n_force_states=nf, noise=noise)
    channels = None if args.channels is None else [c.strip() for c in args.channels.split(",") if c.strip()]
    from ..sysid.log import check_log_information
    from ..sysid.output_error import check_channels

    # channels the scenario can model, information and units, then length, before any work
    if args.method in ("output_error", "periodic"):
        check_channels(sc, log, channels, periodic=args.method == "periodic")
    check_log_information(log, sc, free, method=args.method, channels=channels,
                          segment_periods=args.segment_periods)
    if args.method == "output_error":
        log.require(min_duration=args.segment_periods * sc.period, what="output error")
    elif args.method == "periodic":
        log.require(min_duration=sc.period, what="the periodic fit (one flap period)")
    if args.method == "equation_error" and nf:
        raise InputError("aero.model", sc.aero_model, "equation error needs a force model without lag states "
                         "(quasi_steady); use --method output_error or periodic",
                         file=sc.file)
    folder = prepare_output(args.output)
    bar = None
    progress = None
    if not args.quiet:
        from tqdm.auto import tqdm

        bar = tqdm(desc=f"identify ({args.method})", unit=" flights", leave=False, disable=None)
        progress = bar.update
    try:
        if args.method == "equation_error":
            ident = equation_error(sc, log, free)
        elif args.method == "output_error":
            ident = output_error(sc, log, free, channels=channels, segment_periods=args.segment_periods,
                                 bounds=bounds, progress=progress)
        else:
            ident = periodic_fit(sc, log, free, channels=channels, progress=progress)
    finally:
        if bar is not None:
            bar.close()
    _write(folder, args, sc, ident, {"log": str(args.log)})
    return 0 if ident.converged else 1


def _run_metrics(args, sc, free, bounds) -> int:
    from ..results import prepare_output
    from ..sysid.compare import load_reference
    from ..sysid.metrics_fit import RELATIVE_UNCERTAINTY, fit_metrics

    if args.log is not None:
        raise InputError("--log", args.log, "--method metrics fits reference metrics (--reference), not a log")
    for flag, value in (("--channels", args.channels), ("--noise", args.noise),
                        ("--segment-periods", args.segment_periods)):
        if value is not None:
            raise InputError(flag, value, "is for the log-based methods; --method metrics fits --reference metrics")
    ref_name = args.reference or "slow_hawk_flight_test"
    reference = load_reference(ref_name)
    rel = RELATIVE_UNCERTAINTY if args.uncertainty is None else args.uncertainty
    if not (math.isfinite(rel) and rel > 0):
        raise InputError("--uncertainty", rel, "must be a positive relative uncertainty (e.g. 0.1)")
    folder = prepare_output(args.output)
    bar = None
    progress = None
    if not args.quiet:
        from tqdm.auto import tqdm

        bar = tqdm(desc="identify (metrics)", unit=" trims", leave=False, disable=None)
        progress = bar.update
    try:
        fit = fit_metrics(sc, reference, free, bounds=bounds, relative_uncertainty=rel, progress=progress)
    finally:
        if bar is not None:
            bar.close()
    _write(folder, args, sc, fit, {"reference": str(ref_name)})
    return 0 if fit.converged else 1


def _write(folder: Path, args, sc, ident, source: dict) -> None:
    """Write the result set: identification.json, identified_scenario.toml and the figures."""
    from ..results import MANIFEST, result_set, to_json
    from ..scenario import loads_scenario

    doc = ident.to_dict()
    doc.update(source)
    doc["scenario"] = sc.name
    text = identified_toml(sc, ident)
    loads_scenario(text)  # the file must load as a scenario
    with result_set(folder, "identify", inputs={"scenario": sc.source, **source}) as out:
        atomic_write_text(out / "identification.json", to_json(doc, indent=2) + "\n")
        atomic_write_text(out / "identified_scenario.toml", text)
        if not args.no_figures:
            from ..plots import save_figure
            from ..plots.identification import plot_identification, plot_metrics_fit

            if ident.method == "metrics":
                save_figure(plot_metrics_fit(ident), out / "metrics_fit", formats=("png",), dpi=120)
            else:
                for kind in ("fit", "residuals"):
                    save_figure(plot_identification(ident, kind=kind), out / f"identification_{kind}",
                                formats=("png",), dpi=120)
    if not args.quiet:
        print(ident.summary())
        print(f"wrote {folder / 'identification.json'}, {folder / 'identified_scenario.toml'} and {MANIFEST}")
