"""The input ranges: every number read from a vehicle file, a scenario file or a state file, bounded.

Each number a user gives is converted once, checked finite and checked
against one :class:`Limit` of :data:`LIMITS` (the only place the ranges are
written; the schemas and loaders name a limit, never a bound). The ranges
are generous for any flapping vehicle, from an insect to a ten-tonne
machine, and they rule out overflow: squares and products of the bounded
values stay far inside the range of a float, so every later check (symmetry,
positive definiteness, triangle inequality, vector norms) is computed on
finite numbers. Integers are compared exactly before they are converted, so
``10**400`` breaks the rule instead of overflowing.

>>> LIMITS["mass"].rule
'must be a number in [1e-12, 1e4] kg'
>>> check("mass", 0.34, "bodies.fuselage.mass")
0.34
>>> check("mass", 10**400, "bodies.fuselage.mass")
Traceback (most recent call last):
...
ornithopter.errors.InputError: bodies.fuselage.mass = 1.000e400 (an integer of 401 digits): must be a number in [1e-12, 1e4] kg
>>> check("strips", 20, "aero.strips")
20
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

from .errors import InputError

__all__ = ["LIMITS", "check_size"]


def _fmt(x: float) -> str:
    """A bound in short form: 0, 1000, 1e4, 1e-6, 3.14159."""
    if x == 0:
        return "0"
    if isinstance(x, int) and str(abs(x)).rstrip("0") != "1":
        return str(x)
    if float(x).is_integer() and abs(x) < 1e4:
        return str(int(x))
    mant, _, exp = f"{x:.6e}".partition("e")
    mant = mant.rstrip("0").rstrip(".")
    return mant if int(exp) == 0 else f"{mant}e{int(exp)}"


@dataclass(frozen=True)
class Limit:
    """The range of one kind of input number.

    Attributes
    ----------
    low, high : float
        The bounds.
    unit : str
        SI unit of the value (``"-"`` when dimensionless).
    what : str
        The kind of value, in words.
    reason : str
        Why the range is what it is (for the documentation).
    low_open, high_open : bool
        Whether ``low`` (``high``) itself is excluded.
    integer : bool
        Whether the value must be an integer.
    fix : str
        What to do when a size limit is passed (said in the refusal).
    """

    low: float
    high: float
    unit: str
    what: str
    reason: str
    low_open: bool = False
    high_open: bool = False
    integer: bool = False
    fix: str = ""

    @property
    def interval(self) -> str:
        """str: the range in interval notation, e.g. ``(0, 1e4]``."""
        return (("(" if self.low_open else "[") + f"{_fmt(self.low)}, {_fmt(self.high)}"
                + (")" if self.high_open else "]"))

    @property
    def rule(self) -> str:
        """str: the rule in words, as error messages give it."""
        kind = "an integer" if self.integer else "a number"
        unit = "" if self.unit == "-" else f" {self.unit}"
        return f"must be {kind} in {self.interval}{unit}"

    def violation(self, value) -> str | None:
        """The rule ``value`` breaks, or None when it is a valid value."""
        if isinstance(value, bool) or not isinstance(value, numbers.Real):
            return self.rule
        if self.integer and not isinstance(value, numbers.Integral):
            return self.rule
        if not isinstance(value, numbers.Integral) and not math.isfinite(value):
            return "must be finite (no NaN or inf); " + self.rule
        # Python compares ints with floats exactly: no overflow for huge integers.
        if value < self.low or value > self.high:
            return self.rule
        if (self.low_open and value == self.low) or (self.high_open and value == self.high):
            return self.rule
        return None

    def convert(self, value, key: str):
        """``value`` as a float (an int for an integer limit); raises :class:`InputError` naming ``key``."""
        broken = self.violation(value)
        if broken is not None:
            raise InputError(key, value, broken)
        return int(value) if self.integer else float(value)


_PI = math.pi

#: Every input range, by name. Bounds are inclusive unless the interval says otherwise.
LIMITS: dict[str, Limit] = {
    # vehicle files
    "mass": Limit(1e-12, 1e4, "kg", "body mass", "a nanogram (below the wing of the smallest flying insect; a "
                  "fruit fly's wing weighs about 2e-9 kg) to a ten-tonne machine"),
    "length": Limit(-1e3, 1e3, "m", "position in a body frame (centre of mass, joint origin, station)",
                    "a kilometre either way of the body's origin"),
    "chord": Limit(0.0, 1e3, "m", "section chord", "zero at a pointed tip, at most a kilometre"),
    "inertia": Limit(-1e6, 1e6, "kg m^2", "inertia tensor entry",
                     "a 10 t body of 10 m has about 1e5 kg m^2"),
    "principal_moment": Limit(1e-24, 3e6, "kg m^2", "principal moment of inertia of a body",
                              "a nanogram at a micrometre radius of gyration has 1e-24 kg m^2; a thin insect "
                              "wing's smallest moment is about 1e-16 kg m^2"),
    "angle": Limit(-1e3, 1e3, "rad", "angle (joint rpy, incidence, zero-lift angle, stroke bias and phase, "
                   "held joints, pitch guess, heading step)", "about 160 turns: any angle written in radians"),
    "stroke_amplitude": Limit(0.0, _PI, "rad", "stroke amplitude",
                              "half the peak-to-peak stroke: at most half a turn"),
    "direction": Limit(-1e6, 1e6, "-", "component of a joint axis, chord direction or normal",
                       "directions are normalised (after scaling by the largest component); "
                       "the vector must not be zero"),
    "frequency": Limit(0.0, 1e3, "Hz", "flapping frequency", "hummingbirds about 80 Hz, insects up to 1 kHz",
                       low_open=True),
    "twist_gain": Limit(-1e3, 1e3, "s", "passive twist gain", "twist = gain (s/b) joint rate"),
    # scenario files
    "duration": Limit(0.0, 1e5, "s", "simulated duration", "more than a day of flight", low_open=True),
    "time": Limit(0.0, 1e5, "s", "event time (gust start, autopilot step)", "within the longest duration"),
    "time_span": Limit(0.0, 1e5, "s", "time constant (gust duration, autopilot ramp)",
                       "within the longest duration", low_open=True),
    "output_dt": Limit(1e-6, 1e3, "s", "output spacing", "a microsecond to 1000 s"),
    "airspeed": Limit(0.0, 1e3, "m/s", "airspeed or speed limit", "beyond any flapping flight", low_open=True),
    "velocity": Limit(-1e3, 1e3, "m/s", "velocity component (wind, climb rate, gust, step offsets)",
                      "beyond any flapping flight"),
    "altitude": Limit(-1e5, 1e5, "m", "altitude or ground level", "100 km either way"),
    "isa_altitude": Limit(-500.0, 2e4, "m", "ISA altitude", "the range of the ISA model used"),
    "density": Limit(0.0, 1e4, "kg/m^3", "fluid density", "air 1.2, water 1000", low_open=True),
    "attitude_limit": Limit(0.0, 2 * _PI, "rad", "envelope pitch or roll limit", "at most a full turn",
                            low_open=True),
    "kp": Limit(0.0, 1e10, "1/s^2", "joint stiffness gain", "natural frequencies up to 1e5 rad/s", low_open=True),
    "kd": Limit(0.0, 1e6, "1/s", "joint damping gain", "damping rates up to 1e6 1/s", low_open=True),
    "tolerance": Limit(0.0, 1.0, "-", "tolerance (rtol, atol, trim tolerance)", "at most 1", low_open=True),
    "strips": Limit(1, 5000, "-", "blade-element strips per surface",
                    "memory and time grow linearly with strips; 5000 resolves any wing", integer=True),
    "iterations": Limit(1, 10000, "-", "iteration limit", "trim stages converge in tens", integer=True),
    "seed": Limit(0, 2 ** 63 - 1, "-", "random seed", "a signed 64-bit integer", integer=True),
    "cases": Limit(1, 10 ** 6, "-", "cases of a study (monte_carlo cases; grid points, counted from the design "
                   "before it is laid out)", "a million flights of seconds each is weeks of CPU time; the cases "
                   "are laid out in under a minute", integer=True,
                   fix="use fewer cases or fewer grid values (a monte_carlo design covers many parameters with "
                       "fewer cases than a grid)"),
    "wind_speed": Limit(0.0, 1e3, "m/s", "turbulence reference wind", "beyond any flapping flight"),
    "parameter": Limit(-1e9, 1e9, "-", "value without a fixed unit (trim parameter start, aerodynamic "
                       "parameter)", "rules out overflow; each parameter's own rule applies after"),
    # sensors ([sensors] of a scenario)
    "sample_rate": Limit(0.0, 1e5, "Hz", "sensor sample rate or filter cutoff",
                         "MEMS IMUs sample up to about 32 kHz", low_open=True),
    "latency": Limit(0.0, 10.0, "s", "sensor latency", "a telemetry link adds at most seconds"),
    "noise_density": Limit(0.0, 1e3, "SI/sqrt(Hz)", "sensor white-noise density (m/s^2 or rad/s per root Hz)",
                           "consumer MEMS parts about 1e-3; 1e3 is no sensor"),
    "sensor_noise": Limit(0.0, 1e3, "m or rad", "motion-capture noise standard deviation", "a few mm at worst"),
    "sensor_bias": Limit(-1e4, 1e4, "m/s^2 or rad/s", "sensor bias", "beyond any sensor's range"),
    "scale_factor": Limit(-1.0, 10.0, "-", "sensor scale-factor error (0.01 reads 1 % high)",
                          "-1 would read zero", low_open=True),
    # state and force files (eom)
    "position": Limit(-1e7, 1e7, "m", "inertial position", "10 000 km, beyond any flight"),
    "quaternion": Limit(-1e6, 1e6, "-", "attitude quaternion component",
                        "normalised after scaling by the largest component"),
    "angular_rate": Limit(-1e4, 1e4, "rad/s", "angular velocity or joint rate", "1600 turns a second"),
    "force": Limit(-1e9, 1e9, "N or N m", "generalised force", "rules out overflow"),
    # sizes: checked before the work (or the memory) they would cost
    "bodies": Limit(1, 256, "-", "bodies per vehicle", "a vehicle has a handful (the Slow Hawk 5); a bird with "
                    "articulated feathers or wings cut into tens of flexible segments stays near 100; the state has "
                    "13 + 2 n entries and the mass matrix n^2, so beyond 256 every step is slow", integer=True,
                    fix="merge rigidly connected bodies into one"),
    "tree_depth": Limit(0, 64, "-", "joints between the root and the deepest body",
                        "a flexible spar cut into segments is a few tens of links deep", integer=True,
                        fix="merge rigidly connected bodies, or attach long chains nearer the root"),
    "vehicle_file_bytes": Limit(0, 4 * 2 ** 20, "bytes", "size of a vehicle file (TOML, MJCF, URDF)",
                                "a body takes about 1 KiB of MJCF or URDF: 256 bodies take well under 1 MiB",
                                integer=True,
                                fix="a vehicle file this large is not a vehicle description; check the path"),
    "scenario_file_bytes": Limit(0, 2 ** 20, "bytes", "size of a scenario file",
                                 "the packaged scenarios take about 2 KiB", integer=True,
                                 fix="a scenario file this large is not a scenario; check the path"),
    "study_file_bytes": Limit(0, 2 ** 20, "bytes", "size of a study file",
                              "a study with grids of thousands of values takes tens of KiB", integer=True,
                              fix="give long grids as start, stop and num instead of values"),
    "input_file_bytes": Limit(0, 16 * 2 ** 20, "bytes", "size of another input file (state, force, "
                              "reference metrics)", "these hold tens of numbers", integer=True,
                              fix="check the path"),
    "log_file_bytes": Limit(0, 2 ** 30, "bytes", "size of a flight log (CSV)",
                            "an hour at 200 Hz with 60 channels takes about 500 MiB", integer=True,
                            fix="cut the log to the flight segment to identify (or decimate it)"),
    "log_rows": Limit(2, 2_000_000, "-", "samples (rows) of a flight log",
                      "an hour at 500 Hz; the fits use seconds to minutes", integer=True,
                      fix="cut the log to the flight segment to identify (or decimate it)"),
    "log_cells": Limit(2, 50_000_000, "-", "rows times columns of a flight log",
                       "400 MB as 64-bit floats, read in bounded memory", integer=True,
                       fix="keep only the channels the fit uses, or cut the log"),
    "log_step": Limit(1e-6, 10.0, "s", "sampling step of a flight log (t_s)",
                      "a MHz logger to 0.1 Hz; a larger step is most likely time in ms"),
    "log_duration": Limit(0.0, 1e5, "s", "duration of a flight log", "more than a day of flight", low_open=True),
    "log_pitch": Limit(-_PI / 2, _PI / 2, "rad", "pitch angle of a flight log (pitch_rad)",
                       "an Euler pitch angle; a larger value is most likely in degrees"),
    "log_angle": Limit(-2 * _PI, 2 * _PI, "rad", "roll angle and joint angles of a flight log (roll_rad, "
                       "<joint>_rad)", "within a turn either way; a larger value is most likely in degrees"),
    "log_quaternion": Limit(-1.0 - 1e-6, 1.0 + 1e-6, "-", "attitude quaternion components of a flight log "
                            "(eta0..eta3)", "a unit quaternion, rounded"),
    "acceleration": Limit(-1e4, 1e4, "m/s^2", "acceleration channel of a flight log (_m_s2)", "about 1000 g"),
    "log_value": Limit(-1e12, 1e12, "-", "other channel of a flight log (power, energy, lag states)",
                       "rules out overflow in the fits' sums of squares"),
    "log_samples_per_period": Limit(8, 1e12, "-", "samples per flap period of a flight log",
                                    "fewer than 8 samples per stroke cannot resolve the flapping (Nyquist needs "
                                    "more than 2; the fits need its shape)"),
}


def violation(name: str, value) -> str | None:
    """The rule of limit ``name`` that ``value`` breaks, or None."""
    return LIMITS[name].violation(value)


def check(name: str, value, key: str):
    """``value`` checked against limit ``name`` and converted; raises :class:`InputError` naming ``key``."""
    return LIMITS[name].convert(value, key)


def check_size(name: str, value: int, key: str, *, what: str | None = None, file: str | None = None) -> int:
    """Refuse a size above limit ``name`` (before the work it would cost), naming the limit and the fix.

    Parameters
    ----------
    name : str
        A size limit of :data:`LIMITS` (``bodies``, ``log_rows``, ...).
    value : int
        The size found.
    key : str
        The key path (or column) named in the message.
    what : str, optional
        The unit of the count in words (default: the limit's ``what``).
    file : str, optional
        The file named in the message.

    Returns
    -------
    int
        ``value``, when it is within the limit.

    Examples
    --------
    >>> check_size("bodies", 300, "bodies")
    Traceback (most recent call last):
    ...
    ornithopter.errors.InputError: bodies = 300: more than 256 bodies per vehicle (limit 'bodies', docs/inputs.md); merge rigidly connected bodies into one
    """
    lim = LIMITS[name]
    if lim.low <= value <= lim.high:
        return value
    side = f"more than {_fmt(lim.high)}" if value > lim.high else f"fewer than {_fmt(lim.low)}"
    rule = f"{side} {what or lim.what} (limit {name!r}, docs/inputs.md)"
    if lim.fix:
        rule += f"; {lim.fix}"
    raise InputError(key, value, rule, file=file)


def markdown_table() -> str:
    """The table of :data:`LIMITS` as Markdown (``docs/inputs.md`` holds it)."""
    rows = ["| limit | range | unit | what | why |", "|---|---|---|---|---|"]
    for name, lim in LIMITS.items():
        rows.append(f"| `{name}` | {lim.interval}{' integer' if lim.integer else ''} | {lim.unit} | "
                    f"{lim.what} | {lim.reason} |")
    return "\n".join(rows)
