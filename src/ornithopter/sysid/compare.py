"""Run metrics side by side with reference metrics (flight-test data).

A reference file is TOML with one table per metric of ``summary.json``::

    [pitch_amplitude_rad]
    value = 0.1571
    unit = "rad"
    source = "Grauer & Hubbard 2009, sec. V"
    uncertainty = 0.02     # optional: one standard deviation, in the metric's unit

Two optional text keys record how the number was obtained: ``measured``
(what the source says about the measurement) and ``assumed`` (what is taken
for granted where it says nothing). The packaged ``slow_hawk_flight_test``
reference holds the published flight-test measurements of the modified Slow
Hawk in trimmed level flight.

**Sensor-based metrics.** A flight test does not see the model's states. For a
run whose scenario has ``[sensors]`` (``sensors.csv``, :mod:`ornithopter.sensors`)
:func:`sensor_metrics` computes each published metric the way a flight test
would, from the sensor channels over the same window as the summary (the last
two complete flap cycles), each as the extremes of the samples themselves (no
refinement between samples; :data:`SENSOR_DEFINITIONS`):

- ``heave_acceleration_max_m_s2``: max |f_z|, the accelerometer's z channel —
  specific force at its mount, gravity included, through its filter;
- ``pitch_rate_max_rad_s``: max |q_gyro|, the gyro's pitch channel;
- ``pitch_amplitude_rad``: (max − min)/2 of the motion-capture pitch;
- ``altitude_amplitude_m``: (max − min)/2 of the motion-capture height −z, its
  linear trend over the window removed;
- ``heave_velocity_amplitude_m_s``: (max − min)/2 of the body-axis heave
  velocity w = [R(ψ, Θ, Φ)ᵀ ṙ]_z, ṙ the motion-capture marker velocity (cubic
  Savitzky–Golay derivative over 7 of the system's own samples), R from its
  Euler angles.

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

import numpy as np

from ..errors import InputError
from ..limits import LIMITS, violation
from ..validation import parse_toml, read_text

__all__ = ["compare_metrics", "sensor_metrics"]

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
        extra = set(entry) - {"value", "unit", "source", "uncertainty", "measured", "assumed"}
        if extra:
            raise InputError(f"{metric}.{sorted(extra)[0]}", entry[sorted(extra)[0]],
                             "unknown key (allowed keys: assumed, measured, source, uncertainty, unit, value)",
                             file=src)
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
        for key in ("measured", "assumed"):
            if key in entry:
                if not isinstance(entry[key], str):
                    raise InputError(f"{metric}.{key}", entry[key], "must be text", file=src)
                out[metric][key] = entry[key]
        if "uncertainty" in entry:
            u = entry["uncertainty"]
            if isinstance(u, bool) or not isinstance(u, (int, float)) or violation("parameter", u) is not None or u <= 0:
                raise InputError(f"{metric}.uncertainty", u, "must be a positive number (one standard deviation, "
                                 "in the metric's unit)", file=src)
            out[metric]["uncertainty"] = float(u)
    if not out:
        raise InputError.rule_only("", "the reference file has no metrics", file=src)
    return out


#: How each published metric is computed from sensor channels (:func:`sensor_metrics`).
SENSOR_DEFINITIONS = {
    "altitude_amplitude_m": "(max - min)/2 of -mocap_z_m over the window, linear trend removed",
    "heave_velocity_amplitude_m_s": "(max - min)/2 of w = [R(mocap angles)^T d/dt(mocap position)]_z "
                                    "(Savitzky-Golay cubic derivative over 7 motion-capture samples)",
    "heave_acceleration_max_m_s2": "max |imu_acc_z_m_s2|: accelerometer z, specific force at the mount, gravity "
                                   "included, through the IMU's filter",
    "pitch_amplitude_rad": "(max - min)/2 of mocap_pitch_rad over the window",
    "pitch_rate_max_rad_s": "max |imu_gyro_q_rad_s|: gyro pitch channel through the IMU's filter",
}


def _own_samples(t, rate):
    """Rows of a sensor table that are the sensor's own samples (instants k / rate) rather than held ones."""
    if rate is None:
        return np.ones(t.size, bool)
    k = t * float(rate)
    return np.abs(k - np.round(k)) < 1e-6 * max(1.0, float(np.abs(k).max(initial=1.0)))


def sensor_metrics(table, window=None, *, mocap_rate: float | None = None) -> dict:
    """The published metrics computed from sensor channels, the way a flight test measures them.

    Parameters
    ----------
    table : mapping of str to (N,) array_like
        ``t_s`` and sensor channels (``sensors.csv``; :meth:`ornithopter.sensors.Sensors.measure`).
    window : (float, float) [s], optional
        First and last instant used (default: the whole table); ``summary.json``'s ``window_s``.
    mocap_rate : float [Hz], optional
        The motion-capture rate, to use its own samples rather than the held rows of a table
        written at a faster sensor's rate (default: every row).

    Returns
    -------
    dict of str to float
        Those of :data:`SENSOR_DEFINITIONS` the channels allow.

    Examples
    --------
    >>> t = np.arange(0.0, 1.0, 0.005)
    >>> table = {"t_s": t, "imu_acc_z_m_s2": -9.81 + 20 * np.sin(2 * np.pi * 4.7 * t)}
    >>> round(sensor_metrics(table)["heave_acceleration_max_m_s2"], 1)   # g plus the swing
    29.8
    """
    t = np.asarray(table["t_s"], dtype=float)
    m = np.ones(t.size, bool)
    if window is not None:
        eps = 1e-9 * max(1.0, abs(float(window[1])))
        m = (t >= window[0] - eps) & (t <= window[1] + eps)
    out = {}

    def col(name, rows):
        return np.asarray(table[name], dtype=float)[rows]

    if "imu_acc_z_m_s2" in table:
        out["heave_acceleration_max_m_s2"] = float(np.nanmax(np.abs(col("imu_acc_z_m_s2", m))))
    if "imu_gyro_q_rad_s" in table:
        out["pitch_rate_max_rad_s"] = float(np.nanmax(np.abs(col("imu_gyro_q_rad_s", m))))
    own = m & _own_samples(t, mocap_rate)
    if "mocap_pitch_rad" in table:
        y = col("mocap_pitch_rad", own)
        out["pitch_amplitude_rad"] = float(0.5 * (np.nanmax(y) - np.nanmin(y)))
    if "mocap_z_m" in table and own.sum() > 2:
        h = -col("mocap_z_m", own)
        tt = t[own]
        h = h - np.polyval(np.polyfit(tt, h, 1), tt)
        out["altitude_amplitude_m"] = float(0.5 * (h.max() - h.min()))
    need = ("mocap_x_m", "mocap_y_m", "mocap_z_m", "mocap_roll_rad", "mocap_pitch_rad", "mocap_yaw_rad")
    if all(c in table for c in need):
        from scipy.signal import savgol_filter

        from ..rotations import quat_from_euler, quat_to_matrix

        rows = _own_samples(t, mocap_rate)
        tt = t[rows]
        if tt.size >= 7:
            dt = float(np.median(np.diff(tt)))
            pos = np.column_stack([np.asarray(table[c], dtype=float)[rows] for c in need[:3]])
            vel = savgol_filter(pos, 7, 3, deriv=1, delta=dt, axis=0)
            ang = {c: np.asarray(table[c], dtype=float)[rows] for c in need[3:]}
            R = quat_to_matrix(quat_from_euler(ang["mocap_yaw_rad"], ang["mocap_pitch_rad"], ang["mocap_roll_rad"]))
            w = np.einsum("nji,nj->ni", R, vel)[:, 2]
            inside = m[rows]
            out["heave_velocity_amplitude_m_s"] = float(0.5 * (w[inside].max() - w[inside].min()))
    return out


def compare_metrics(summary: dict, reference: dict, sensor: dict | None = None) -> list[dict]:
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
        ``run`` is None where the run's summary lacks the metric. With ``sensor`` (:func:`sensor_metrics`)
        also ``sensor`` (the metric from the sensor channels, None where they do not give it),
        ``sensor_ratio`` and ``sensor_definition``; the reference's ``measured`` and ``assumed`` notes
        are passed on where it has them.
    """
    rows = []
    for metric, ref in reference.items():
        val = summary.get(metric)
        ok = isinstance(val, (int, float)) and not isinstance(val, bool) and math.isfinite(val)
        r = ref["value"]
        rows.append({"metric": metric, "unit": ref["unit"], "run": float(val) if ok else None, "reference": r,
                     "ratio": (val / r) if ok and r else None,
                     "relative_error": ((val - r) / abs(r)) if ok and r else None, "source": ref["source"]})
        for key in ("measured", "assumed"):
            if key in ref:
                rows[-1][key] = ref[key]
        if sensor is not None:
            sv = sensor.get(metric)
            rows[-1].update({"sensor": sv, "sensor_ratio": (sv / r) if sv is not None and r else None,
                             "sensor_definition": SENSOR_DEFINITIONS.get(metric)})
    return rows


def format_table(rows) -> str:
    """Printable table of :func:`compare_metrics` rows."""
    sensors = any("sensor" in r for r in rows)
    head = f"{'metric':<32}{'unit':>8}{'run':>12}{'reference':>12}{'ratio':>8}"
    lines = [head + (f"{'sensors':>12}{'ratio':>8}" if sensors else "")]
    for r in rows:
        run = "—" if r["run"] is None else f"{r['run']:.4g}"
        ratio = "—" if r["ratio"] is None else f"{r['ratio']:.2f}"
        line = f"{r['metric']:<32}{r['unit']:>8}{run:>12}{r['reference']:>12.4g}{ratio:>8}"
        if sensors:
            sv = "—" if r.get("sensor") is None else f"{r['sensor']:.4g}"
            sr = "—" if r.get("sensor_ratio") is None else f"{r['sensor_ratio']:.2f}"
            line += f"{sv:>12}{sr:>8}"
        lines.append(line)
    return "\n".join(lines)
