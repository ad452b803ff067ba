"""Run metrics side by side with reference metrics (flight-test data).

A reference file is TOML with one table per metric of ``summary.json``::

    [pitch_amplitude_rad]
    value = 0.1571
    unit = "rad"
    source = "Grauer & Hubbard 2009, sec. V"
    uncertainty = 0.02     # optional: one standard deviation, in the metric's unit

The packaged ``slow_hawk_flight_test`` reference holds the published
flight-test measurements of the modified Slow Hawk in trimmed level flight.

Examples
--------
>>> ref = load_reference("slow_hawk_flight_test")
>>> ref["pitch_amplitude_rad"]["value"]
0.1571
"""

from __future__ import annotations

import math
from importlib import resources
from pathlib import Path

from ..errors import InputError
from ..limits import LIMITS, violation
from ..validation import parse_toml, read_text

__all__ = ["compare_metrics"]

#: Packaged reference files, by name.
PACKAGED_REFERENCES = ("slow_hawk_flight_test",)

_UNITS = {"_m_s2": ("m/s^2", "m/s2"), "_m_s": ("m/s",), "_rad_s": ("rad/s",), "_rad": ("rad",), "_m": ("m",)}


def load_reference(path_or_name) -> dict:
    """Read a reference-metrics file (or a packaged one by name).

    Returns
    -------
    dict of str to dict
        Metric → ``{"value": float, "unit": str, "source": str}``, plus
        ``"uncertainty": float`` (one standard deviation, in the metric's unit) where the file states one.

    Raises
    ------
    InputError
        Naming the file, the metric key and the rule (a missing or non-numeric
        value, a unit that does not match the metric's suffix, a missing source).
    """
    name = str(path_or_name)
    if name in PACKAGED_REFERENCES:
        text = resources.files(__package__).joinpath("data", f"{name}.toml").read_text(encoding="utf-8")
        src = f"{name}.toml (packaged)"
    else:
        p = Path(name)
        if not p.is_file():
            raise InputError("file", name, f"no such reference file (packaged references: {list(PACKAGED_REFERENCES)})")
        text, src = read_text(p, "reference file"), str(p)
    doc = parse_toml(text, src)
    out = {}
    for metric, entry in doc.items():
        if not isinstance(entry, dict):
            raise InputError(metric, entry, "each metric is a table with value, unit and source", file=src)
        extra = set(entry) - {"value", "unit", "source", "uncertainty"}
        if extra:
            raise InputError(f"{metric}.{sorted(extra)[0]}", entry[sorted(extra)[0]],
                             "unknown key (allowed keys: source, uncertainty, unit, value)", file=src)
        v = entry.get("value")
        if isinstance(v, bool) or not isinstance(v, (int, float)) or violation("parameter", v) is not None:
            raise InputError(f"{metric}.value", v, f"must be a finite number; {LIMITS['parameter'].rule}", file=src)
        unit = entry.get("unit")
        if not isinstance(unit, str):
            raise InputError(f"{metric}.unit", unit, "must be a string such as \"m/s\"", file=src)
        for suffix, units in _UNITS.items():
            if metric.endswith(suffix):
                if unit not in units:
                    raise InputError(f"{metric}.unit", unit, f"does not match the metric's suffix {suffix} "
                                     f"(expected {units[0]!r}; values are in SI units)", file=src)
                break
        source = entry.get("source")
        if not isinstance(source, str) or not source.strip():
            raise InputError(f"{metric}.source", source, "say where the value comes from", file=src)
        out[metric] = {"value": float(v), "unit": unit, "source": source}
        if "uncertainty" in entry:
            u = entry["uncertainty"]
            if isinstance(u, bool) or not isinstance(u, (int, float)) or violation("parameter", u) is not None or u <= 0:
                raise InputError(f"{metric}.uncertainty", u, "must be a positive number (one standard deviation, "
                                 "in the metric's unit)", file=src)
            out[metric]["uncertainty"] = float(u)
    if not out:
        raise InputError.rule_only("", "the reference file has no metrics", file=src)
    return out


def compare_metrics(summary: dict, reference: dict) -> list[dict]:
    """Rows of run metric against reference metric.

    Parameters
    ----------
    summary : dict
        A run's ``summary.json`` (metric → value).
    reference : dict
        :func:`load_reference` output.

    Returns
    -------
    list of dict
        Per reference metric: ``metric``, ``unit``, ``run``, ``reference``,
        ``ratio`` (run / reference), ``relative_error`` ((run − reference) / |reference|), ``source``;
        ``run`` is None where the run's summary lacks the metric.
    """
    rows = []
    for metric, ref in reference.items():
        val = summary.get(metric)
        ok = isinstance(val, (int, float)) and not isinstance(val, bool) and math.isfinite(val)
        r = ref["value"]
        rows.append({"metric": metric, "unit": ref["unit"], "run": float(val) if ok else None, "reference": r,
                     "ratio": (val / r) if ok and r else None,
                     "relative_error": ((val - r) / abs(r)) if ok and r else None, "source": ref["source"]})
    return rows


def format_table(rows) -> str:
    """Printable table of :func:`compare_metrics` rows."""
    lines = [f"{'metric':<32}{'unit':>8}{'run':>12}{'reference':>12}{'ratio':>8}"]
    for r in rows:
        run = "—" if r["run"] is None else f"{r['run']:.4g}"
        ratio = "—" if r["ratio"] is None else f"{r['ratio']:.2f}"
        lines.append(f"{r['metric']:<32}{r['unit']:>8}{run:>12}{r['reference']:>12.4g}{ratio:>8}")
    return "\n".join(lines)
