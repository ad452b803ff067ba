"""``ornithopter compare``: a run's summary metrics side by side with reference (flight-test) metrics."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from .._files import atomic_write_text
from ..errors import InputError

#: This module's face is its command (``ornithopter --help``); it exports no Python API.
__all__: list[str] = []


def register(sub) -> None:
    p = sub.add_parser(
        "compare", help="compare a run's summary metrics with reference metrics (flight-test data)",
        description="Set the metrics of RUN_DIR/summary.json (written by `ornithopter simulate`) side by side with "
                    "reference metrics (a TOML file of value, unit and source per metric; default: the packaged "
                    "Slow Hawk flight test, Grauer & Hubbard 2009 sec. V). When the run has sensors.csv (a scenario "
                    "with [sensors]), each metric is also computed the way a flight test measures it, from the "
                    "sensor channels over the same window (docs/identification.md), side by side with the "
                    "state-based summary. Prints the table, writes comparison.json and comparison.png.")
    p.add_argument("run_dir", metavar="RUN_DIR", help="folder of a run (holds summary.json)")
    p.add_argument("--reference", metavar="FILE", default="slow_hawk_flight_test",
                   help="reference TOML file or packaged name (default: slow_hawk_flight_test)")
    p.add_argument("--output", metavar="DIR", default=None, help="output folder (default: RUN_DIR)")
    p.add_argument("--quiet", action="store_true", help="print nothing")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..metrics import METRICS
    from ..results import MANIFEST, check_inputs, prepare_output, result_set, to_json
    from ..sysid.compare import compare_metrics, format_table, load_reference

    run_dir = Path(args.run_dir)
    summary_path = run_dir / "summary.json"
    if not summary_path.is_file():
        raise InputError("RUN_DIR", str(run_dir), "has no summary.json (run `ornithopter simulate --output DIR`)")
    has_sensors = (run_dir / "sensors.csv").is_file()
    source = check_inputs(run_dir, ["summary.json"] + (["sensors.csv"] if has_sensors else []))
    try:
        summary = json.loads(summary_path.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise InputError.rule_only("", f"not valid UTF-8 JSON ({exc})", file=str(summary_path)) from None
    metrics = summary.get("metrics", summary) if isinstance(summary, dict) else None
    if not isinstance(metrics, dict) or not any(k in metrics for k in METRICS):
        kind = type(summary).__name__ if not isinstance(summary, dict) else "an object without flight metrics"
        raise InputError("", summary if not isinstance(summary, dict) else sorted(summary)[:8],
                         f"must be the JSON object of metrics `ornithopter simulate` writes (e.g. "
                         f"mean_airspeed_m_s), not {kind}", file=str(summary_path))
    reference = load_reference(args.reference)
    if source is None and not args.quiet:
        print(f"ornithopter compare: note: {run_dir} has no {MANIFEST}; its files may not come from one "
              "complete run", file=sys.stderr)
    sensors = _sensor_side(run_dir, summary) if has_sensors else None
    if sensors is None and not args.quiet:
        print(f"ornithopter compare: note: {run_dir} has no sensors.csv: the metrics are the model's state-based "
              "ones; a scenario with [sensors] (e.g. paper_flight_test) adds them as a flight test measures them",
              file=sys.stderr)
    rows = compare_metrics(metrics, reference, None if sensors is None else sensors["metrics"])
    out = prepare_output(args.output if args.output else run_dir)
    doc = {"run": str(run_dir), "reference": str(args.reference), "metrics": rows}
    if sensors is not None:
        doc["sensors"] = {k: v for k, v in sensors.items() if k != "metrics"}
    same = out.resolve() == run_dir.resolve()
    depends = {"set": source.name, "run_id": source.run_id} if source is not None and same else None
    with result_set(out, "compare", depends_on=depends,
                    inputs={"run": str(run_dir), "run_id": None if source is None else source.run_id,
                            "reference": str(args.reference)}) as stage:
        atomic_write_text(stage / "comparison.json", to_json(doc, indent=2) + "\n")
        shown = [r for r in rows if r["run"] is not None]
        if shown:
            from ..plots import save_figure
            from ..plots.identification import plot_comparison

            save_figure(plot_comparison(shown), stage / "comparison", formats=("png",), dpi=120)
    if not args.quiet:
        print(format_table(rows))
        print(f"wrote {out / 'comparison.json'}")
    return 0


def _sensor_side(run_dir: Path, summary: dict) -> dict:
    """The metrics of RUN_DIR/sensors.csv over the summary's window, and how they were obtained."""
    import numpy as np
    import pandas as pd

    from ..sysid.compare import SENSOR_DEFINITIONS, sensor_metrics

    path = run_dir / "sensors.csv"
    try:
        df = pd.read_csv(path)
    except Exception as exc:  # pandas raises several types for malformed CSV
        raise InputError.rule_only("", f"not a readable CSV file ({exc})", file=str(path)) from None
    if "t_s" not in df:
        raise InputError.rule_only("t_s", "a sensor table needs a time column named t_s", file=str(path))
    table = {c: df[c].to_numpy(dtype=float) for c in df.columns}
    setup = ((summary.get("scenario") or {}).get("sensors") or {}) if isinstance(summary, dict) else {}
    mocap_rate = (setup.get("mocap") or {}).get("rate")
    window = summary.get("window_s") if isinstance(summary, dict) else None
    values = sensor_metrics(table, window, mocap_rate=mocap_rate)
    return {"metrics": values, "file": str(path), "window_s": window, "setup": setup,
            "definitions": {k: SENSOR_DEFINITIONS[k] for k in values},
            "samples": int(np.count_nonzero(np.isfinite(table["t_s"])))}
