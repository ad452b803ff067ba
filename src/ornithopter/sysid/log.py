"""Flight logs: measured channels named and unit-suffixed as ``trajectory.csv`` of ``ornithopter simulate``.

A log is a CSV file whose first column is ``t_s`` and whose other columns are
any subset of the trajectory columns (:func:`log_columns`): ``x_m``, ``z_m``,
``altitude_m``, ``eta0``…``eta3``, ``yaw_rad``, ``pitch_rad``, ``roll_rad``,
``u_m_s``, ``v_m_s``, ``w_m_s``, ``p_rad_s``, ``q_rad_s``, ``r_rad_s``,
``ax_b_m_s2``…, per joint ``<joint>_rad``, ``<joint>_rate_rad_s``,
``<joint>_torque_Nm`` …, ``Q_X``…, ``force_state_<i>``. A simulated flight is
therefore a valid log. So are the sensor channels of ``sensors.csv``
(``imu_acc_x_m_s2`` … ``imu_gyro_r_rad_s``, ``mocap_x_m`` … ``mocap_yaw_rad``,
:mod:`ornithopter.sensors`): fitted by output error, their measurement model is
the scenario's ``[sensors]``. Missing samples are empty cells or ``nan``. Sampling must
be uniform (a relative jitter up to 1e-3 of the step is accepted; missing
samples are NaN rows, not gaps in time). A last row closer to the one before
than the step (a simulation's final instant, off its output grid) is dropped.

Checks (each raises :class:`~ornithopter.errors.InputError` naming the file, the
column and the rule): a file, a number of rows or of numbers above the limits
``log_file_bytes``, ``log_rows``, ``log_cells`` of :data:`ornithopter.limits.LIMITS`
(counted before the file is parsed; it is then parsed in chunks into arrays of
that size); an unknown column; a known quantity with another units suffix
(``pitch_deg``); no ``t_s`` column; time not strictly increasing or not
uniformly sampled, its step or duration out of range (``log_step``,
``log_duration``); a channel with no finite sample, or a sample outside the
physical range of its kind (``pitch_rad`` within ±π/2, rates, speeds, ...; an
angle in degrees is caught so); a log shorter than the fit needs
(:meth:`FlightLog.require`). Before a fit, :func:`check_log_information` checks
that the log can inform it (the flapping resolved, fitted channels that vary,
pitch and q in the same units, at least as many informative residuals as
unknowns). docs/inputs.md lists the ranges.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..limits import LIMITS, check_size

__all__ = ["FlightLog", "read_log", "check_log_information"]

#: Unit suffixes of the trajectory columns, longest first (``_m_s2`` before ``_m_s`` before ``_m``).
UNIT_SUFFIXES = ("_rad_s", "_m_s2", "_m_s", "_rad", "_Nm", "_m", "_W", "_J", "_s", "_deg", "_deg_s", "_ft",
                 "_kts", "_g", "_mm", "_cm", "_km", "_km_h", "_ft_s", "_mph", "_rpm", "_Hz", "_N", "_kg")

_BASE_RE = re.compile(r"^(?P<base>.+?)(?P<suffix>_(?:rad_s|m_s2|m_s|rad|Nm|m|W|J|s|deg_s|deg|ft_s|ft|kts|g|mm|cm|"
                      r"km_h|km|mph|rpm|Hz|N|kg))$")


def _err(source, key, value, rule) -> InputError:
    """InputError naming the log file, the column, the value (left out when None) and the rule."""
    return InputError.rule_only(key, rule, file=source) if value is None else InputError(key, value, rule, file=source)


def log_columns(joint_names, n_force_states: int = 0) -> list[str]:
    """Column names of a trajectory (and so of a complete flight log), in file order.

    Parameters
    ----------
    joint_names : sequence of str
    n_force_states : int
        Aerodynamic lag states of the force model (``force_state_<i>`` columns).

    Returns
    -------
    list of str
        The same layout as :meth:`ornithopter.sim.SimResult.columns`.
    """
    cols = ["t_s", "x_m", "y_m", "z_m", "altitude_m", "eta0", "eta1", "eta2", "eta3", "yaw_rad", "pitch_rad",
            "roll_rad", "u_m_s", "v_m_s", "w_m_s", "p_rad_s", "q_rad_s", "r_rad_s", "ax_b_m_s2", "ay_b_m_s2",
            "az_b_m_s2"]
    for name in joint_names:
        cols += [f"{name}_rad", f"{name}_rate_rad_s", f"{name}_ref_rad", f"{name}_torque_Nm", f"{name}_power_W"]
    cols += [f"Q_{k}" for k in ("X", "Y", "Z", "L", "M", "N")] + [f"Q_{name}" for name in joint_names]
    cols += ["kinetic_energy_J", "potential_energy_J", "work_joint_J", "work_external_J"]
    cols += [f"force_state_{i}" for i in range(n_force_states)]
    return cols


def _split_units(name: str) -> tuple[str, str]:
    m = _BASE_RE.match(name)
    return (m.group("base"), m.group("suffix")) if m else (name, "")


def noise_estimate(y, dt: float | None = None) -> float:
    """Standard deviation of white measurement noise on a smooth signal, from its fourth differences.

    The fourth difference of a smooth, finely sampled signal is small while
    that of white noise of variance σ² has variance 70 σ²; a median-based
    (robust) scale is used, so occasional large model features do not bias it.

    Parameters
    ----------
    y : (N,) array_like
        Samples (NaN allowed: differences across them are dropped).
    dt : float, optional
        Unused (kept for a uniform signature with rate-dependent estimators).

    Returns
    -------
    sigma : float
        In the units of ``y``; 0 when fewer than 6 finite samples.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> t = np.linspace(0, 2, 2001)
    >>> round(noise_estimate(np.sin(2 * np.pi * t) + rng.normal(0, 0.01, t.size)), 3)
    0.01
    """
    y = np.asarray(y, dtype=float)
    d = np.diff(y, 4)
    d = d[np.isfinite(d)]
    if d.size < 2:
        return 0.0
    return float(1.4826 * np.median(np.abs(d - np.median(d))) / np.sqrt(70.0))


@dataclass(frozen=True, eq=False)
class FlightLog:
    """A measured (or simulated) flight: uniformly sampled named channels.

    Attributes
    ----------
    t : (N,) ndarray [s]
        Sample times, strictly increasing, uniform.
    channels : dict of str to (N,) ndarray
        Column name → samples (NaN where missing), units as the name's suffix.
    source : str
        File name (or a description) used in messages.
    noise : dict of str to float
        Per-channel measurement-noise standard deviation [channel units]:
        given, else estimated (:func:`noise_estimate`).
    noise_given : frozenset of str
        Channels whose noise level was given rather than estimated.
    """

    t: np.ndarray
    channels: dict
    source: str = "<log>"
    noise: dict = field(default_factory=dict)
    noise_given: frozenset = frozenset()

    # ----------------------------------------------------------------- basics
    @property
    def dt(self) -> float:
        """float [s]: sampling interval."""
        return float((self.t[-1] - self.t[0]) / (self.t.size - 1))

    @property
    def names(self) -> list[str]:
        """list of str: channel names, in file order."""
        return list(self.channels)

    def __len__(self) -> int:
        return int(self.t.size)

    def __contains__(self, name) -> bool:
        return name in self.channels

    def __getitem__(self, name) -> np.ndarray:
        return self.channels[name]

    def to_pandas(self):
        """pandas.DataFrame of the channels indexed by ``t_s``."""
        import pandas as pd

        return pd.DataFrame(self.channels, index=pd.Index(self.t, name="t_s"))

    # ----------------------------------------------------------------- constructors
    @classmethod
    def from_columns(cls, columns: dict, *, source: str = "<log>", noise: dict | None = None,
                     joint_names=None, n_force_states: int | None = None) -> "FlightLog":
        """Build and check a log from named columns (``t_s`` required).

        Parameters
        ----------
        columns : dict of str to (N,) array_like
        source : str
            Named in error messages.
        noise : dict of str to float, optional
            Known noise standard deviations; others are estimated.
        joint_names : sequence of str, optional
            The vehicle's joints (default: any ``<name>_rad`` joint-like column is accepted).
        n_force_states : int, optional
            How many ``force_state_<i>`` columns are allowed (default: any).

        Raises
        ------
        InputError
            Naming ``source``, the column and the rule (see the module documentation).
        """
        if "t_s" not in columns:
            raise _err(source, "t_s", None, "a flight log needs a time column named t_s (seconds)")
        t = np.asarray(columns["t_s"], dtype=float)
        if t.ndim != 1 or t.size < 2:
            raise _err(source, "t_s", t.size, "a flight log needs at least 2 samples")
        if not np.all(np.isfinite(t)):
            raise _err(source, "t_s", "nan", "every sample needs a finite time (mark missing data in the "
                             "channels, not in t_s)")
        dts = np.diff(t)
        if np.any(dts <= 0):
            k = int(np.argmax(dts <= 0)) + 1
            raise _err(source, "t_s", float(t[k]), f"time must be strictly increasing (row {k + 1} is not "
                             "after the one before)")
        check_size("log_rows", int(t.size), "t_s", what="samples (rows) of a flight log", file=source)
        dt = float(np.median(dts))
        step = LIMITS["log_step"]
        if step.violation(dt) is not None:
            raise _err(source, "t_s", f"step {dt:.6g} s", f"the sampling step {step.rule} (limit 'log_step'); time "
                       "must be in seconds (a log in milliseconds has steps 1000 times too large)")
        span = LIMITS["log_duration"]
        if span.violation(float(t[-1] - t[0])) is not None:
            raise _err(source, "t_s", f"duration {float(t[-1] - t[0]):.6g} s", f"the duration {span.rule} "
                       "(limit 'log_duration'); time must be in seconds")
        keep = t.size
        if t.size > 2 and dts[-1] < dt * (1 - 1e-3):
            keep = t.size - 1  # a simulation's final instant, off the output grid: dropped
            t, dts = t[:-1], dts[:-1]
        jitter = np.abs(dts - dt).max() / dt
        if jitter > 1e-3:
            k = int(np.argmax(np.abs(dts - dt))) + 1
            raise _err(source, "t_s", float(t[k]),
                             f"sampling must be uniform (step {dts[k - 1]:.6g} s at row {k + 1} against the mean "
                             f"{dt:.6g} s); resample the log, and mark missing samples as empty cells instead of "
                             "dropping rows")
        known = None
        if joint_names is not None:
            known = set(log_columns(joint_names, 0 if n_force_states is None else n_force_states))
        joint_like = {"_rad", "_rate_rad_s", "_ref_rad", "_torque_Nm", "_power_W"}
        by_base = {}
        if known is not None:
            for k in known:
                by_base.setdefault(_split_units(k)[0], k)
        chans: dict[str, np.ndarray] = {}
        for name, col in columns.items():
            if name == "t_s":
                continue
            rule = _check_name(name, known, by_base, joint_like, n_force_states)
            if rule is not None:
                raise _err(source, name, None, rule)
            y = np.asarray(col, dtype=float)
            if y.shape == (keep + 1,) and keep < y.size:
                y = y[:keep]
            if y.shape != t.shape:
                raise _err(source, name, y.shape, f"must have one sample per time ({t.size})")
            if not np.any(np.isfinite(y)):
                raise _err(source, name, "all NaN", "a channel needs at least one finite sample "
                                 "(drop the column if it was not measured)")
            _check_range(source, name, y)
            chans[name] = y
        if not chans:
            raise _err(source, "columns", list(columns), "a flight log needs at least one channel besides t_s")
        noise = dict(noise or {})
        for name, s in noise.items():
            if name not in chans:
                raise _err(source, f"noise.{name}", s, "noise given for a channel the log does not have")
            if not (np.isfinite(s) and s >= 0):
                raise _err(source, f"noise.{name}", s, "a noise standard deviation must be finite and >= 0")
        given = frozenset(noise)
        for name, y in chans.items():
            if name not in noise:
                noise[name] = noise_estimate(y)
        return cls(t=t, channels=chans, source=source, noise=noise, noise_given=given)

    @classmethod
    def from_result(cls, result, *, source: str = "<simulation>", channels=None, noise: dict | None = None):
        """A log of a :class:`~ornithopter.sim.SimResult` (all its columns, or those named in ``channels``)."""
        cols = result.columns()
        if channels is not None:
            cols = {"t_s": cols["t_s"], **{k: cols[k] for k in channels}}
        return cls.from_columns(cols, source=source, noise=noise)

    # ----------------------------------------------------------------- use
    def select(self, names) -> "FlightLog":
        """The log restricted to the channels ``names`` (errors name any missing one)."""
        missing = [n for n in names if n not in self.channels]
        if missing:
            raise _err(self.source, missing[0], None, f"channel not in the log (it has {self.names})")
        return FlightLog(self.t, {n: self.channels[n] for n in names}, self.source,
                         {n: self.noise[n] for n in names}, frozenset(n for n in self.noise_given if n in names))

    def window(self, t0: float, t1: float) -> "FlightLog":
        """The samples with ``t0 <= t <= t1`` (inclusive, with a tolerance of a thousandth of a step)."""
        eps = 1e-3 * self.dt
        mask = (self.t >= t0 - eps) & (self.t <= t1 + eps)
        return FlightLog(self.t[mask], {k: v[mask] for k, v in self.channels.items()}, self.source,
                         dict(self.noise), self.noise_given)

    def require(self, *, channels=(), min_duration: float = 0.0, min_samples: int = 2, what: str = "the fit"):
        """Check that the log can serve a fit: named channels present, long enough.

        Raises
        ------
        InputError
            Naming the file, the column (``t_s`` for length) and the rule.
        """
        for name in channels:
            if name not in self.channels:
                raise _err(self.source, name, None, f"{what} needs this channel (the log has {self.names})")
        duration = float(self.t[-1] - self.t[0])
        if duration < min_duration * (1 - 1e-9) or self.t.size < min_samples:
            raise _err(self.source, "t_s", f"{duration:.6g} s, {self.t.size} samples",
                             f"too short for {what} (needs at least {min_duration:.6g} s and {min_samples} samples)")

    def with_noise(self, sigma: dict, *, seed: int = 0) -> "FlightLog":
        """A copy with Gaussian noise of the given standard deviations added (noise levels set to them)."""
        rng = np.random.default_rng(seed)
        chans = dict(self.channels)
        for name, s in sigma.items():
            chans[name] = chans[name] + rng.normal(0.0, s, self.t.size)
        noise = dict(self.noise)
        noise.update(sigma)
        return FlightLog(self.t, chans, self.source, noise, self.noise_given | frozenset(sigma))

    def save(self, path) -> Path:
        """Write the log as CSV (``t_s`` first, NaN as empty cells)."""
        path = Path(path)
        self.to_pandas().to_csv(path, float_format="%.10g", na_rep="")
        return path


#: Channels fitted by default by output error and the periodic fit (those of them the log has).
DEFAULT_CHANNELS = ("u_m_s", "w_m_s", "q_rad_s", "pitch_rad", "altitude_m", "ax_b_m_s2", "az_b_m_s2")

#: Channels that must vary in an equation-error fit (the lateral ones may be constant in a symmetric flight).
_EQUATION_ERROR_CHANNELS = ("u_m_s", "w_m_s", "q_rad_s")


def check_log_information(log: "FlightLog", scenario, free, *, method: str = "output_error", channels=None,
                          segment_periods: float = 2.0) -> None:
    """Check, before any fit, that a log can inform it: time in seconds, channels that vary, enough residuals.

    Cheap (no flight is simulated); the fits call it first and ``ornithopter identify`` calls it
    before it writes anything.

    Parameters
    ----------
    log : FlightLog
    scenario : Scenario
        The model (its flapping frequency and period).
    free : sequence of str
        The parameters to estimate.
    method : {"output_error", "periodic", "equation_error"}
    channels : sequence of str, optional
        The fitted channels (default: those of :data:`DEFAULT_CHANNELS` the log has; equation
        error: ``u``, ``w``, ``q``).
    segment_periods : float
        Output-error segment length in flap periods.

    Raises
    ------
    InputError
        Naming the log file, the channel and the rule: a sampling step that does not resolve the
        flapping (fewer than ``log_samples_per_period`` samples per period: most often time in
        milliseconds), a fitted channel without variation (all samples equal, e.g. all zero), a
        pitch and pitch rate that disagree by the factor of degrees, or fewer informative residuals
        (finite samples of the fitted channels) than unknowns.
    """
    src = log.source
    period = float(scenario.period)
    dt = log.dt
    per = period / dt
    lim = LIMITS["log_samples_per_period"]
    if per < lim.low:
        raise _err(src, "t_s", f"step {dt:.6g} s",
                   f"{per:.3g} samples per flap period ({period:.6g} s at {scenario.frequency:g} Hz): at least "
                   f"{int(lim.low)} are needed to resolve the flapping (limit 'log_samples_per_period'); t_s must be "
                   "in seconds (a log in milliseconds has steps 1000 times too large), or log faster")
    if method == "equation_error":
        fit = [c for c in _EQUATION_ERROR_CHANNELS if c in log]
    elif channels is not None:
        fit = [c for c in channels if c in log]
    else:
        fit = [c for c in DEFAULT_CHANNELS if c in log]
    for c in fit:
        y = log[c]
        ok = np.isfinite(y)
        lo, hi = (float(np.min(y[ok])), float(np.max(y[ok]))) if ok.any() else (math.nan, math.nan)
        if ok.sum() < 2 or not hi - lo > 1e-12 * max(1.0, abs(lo), abs(hi)):
            raise _err(src, c, f"all {int(ok.sum())} samples {lo:g}", "a fitted channel must vary: a constant "
                       "channel carries no information about the parameters (drop the column if it was not "
                       "measured, or leave it out of --channels)")
    _check_rate_units(log)
    n_free = len(list(free))
    if method == "output_error":
        n_per = int(round(segment_periods * period / dt))
        n_seg = (len(log) - 1) // max(n_per, 1)
        if n_seg < 1:
            return  # too short: FlightLog.require names the length needed
        n_ic = 4 + bool({"altitude_m", "z_m"} & set(fit))
        unknowns = n_free + n_seg * n_ic
        what = f"{n_free} parameters and {n_ic} initial states in each of {n_seg} segments"
        end = n_seg * n_per + 1
        residuals = sum(int(np.isfinite(log[c][:end]).sum()) for c in fit)
    elif method == "periodic":
        bins = int(round(period / dt)) + 1
        unknowns = n_free + 4
        what = f"{n_free} parameters and the orbit's 4 initial states"
        residuals = 4 + bins * sum(1 for c in fit if np.isfinite(log[c]).sum() >= 2)
    else:
        unknowns = max(n_free, 1)
        what = f"{n_free} parameters"
        valid = np.ones(len(log), dtype=bool)
        for c in fit:
            valid &= np.isfinite(log[c])
        residuals = int(valid.sum())
    if residuals < unknowns:
        raise _err(src, ", ".join(fit) or "columns", f"{residuals} informative residuals",
                   f"{method.replace('_', ' ')} needs at least as many as its {unknowns} unknowns ({what}): log "
                   "longer, fit more channels (--channels) or free fewer parameters")


def _check_rate_units(log: "FlightLog") -> None:
    """Refuse a pitch and pitch rate whose kinematics disagree by the factor of degrees (180/pi)."""
    if not {"pitch_rad", "q_rad_s"} <= set(log.channels):
        return
    theta, q = log["pitch_rad"], log["q_rad_s"]
    phi = log["roll_rad"] if "roll_rad" in log else np.zeros_like(theta)
    r = log["r_rad_s"] if "r_rad_s" in log else np.zeros_like(theta)
    with np.errstate(all="ignore"):
        rate = q * np.cos(phi) - r * np.sin(phi)    # Euler kinematics: dθ/dt = q cos φ − r sin φ
        dtheta = np.gradient(theta, log.t)
    ok = np.isfinite(rate) & np.isfinite(dtheta)
    if ok.sum() < 8:
        return
    a, b = dtheta[ok], rate[ok]
    if not (np.ptp(a) > 0 and np.ptp(b) > 0):
        return
    corr = float(np.corrcoef(a, b)[0, 1])
    k = float(a @ b / (b @ b))
    if corr < 0.9:
        return  # too noisy to tell
    deg = 180.0 / math.pi
    if abs(k / deg - 1.0) < 0.2:
        raise _err(log.source, "pitch_rad", f"{k:.3g} times the rate of q_rad_s",
                   "the pitch changes 57.3 times faster than q says: pitch_rad is in degrees (log angles in radians)")
    if abs(k * deg - 1.0) < 0.2:
        raise _err(log.source, "q_rad_s", f"{1 / k:.3g} times the rate of pitch_rad",
                   "q is 57.3 times the pitch rate: q_rad_s is in degrees per second (log rates in rad/s)")


def _channel_limit(name: str) -> str:
    """The limit of :data:`ornithopter.limits.LIMITS` bounding the values of log channel ``name``.

    >>> _channel_limit("pitch_rad"), _channel_limit("q_rad_s"), _channel_limit("theta11_rad"), _channel_limit("u_m_s")
    ('log_pitch', 'angular_rate', 'log_angle', 'velocity')
    """
    if name == "pitch_rad":
        return "log_pitch"
    if name == "yaw_rad":
        return "angle"  # a heading may be unwrapped over many turns
    if re.fullmatch(r"eta[0-3]", name):
        return "log_quaternion"
    if name.startswith("Q_") or name.endswith("_Nm"):
        return "force"
    for suffix, limit in (("_rad_s", "angular_rate"), ("_rad", "log_angle"), ("_m_s2", "acceleration"),
                          ("_m_s", "velocity"), ("_m", "position")):
        if name.endswith(suffix):
            return limit
    return "log_value"


def _check_range(source: str, name: str, y: np.ndarray) -> None:
    """Refuse a channel with a non-finite sample or one outside its physical range (naming the row)."""
    limit_name = _channel_limit(name)
    limit = LIMITS[limit_name]
    ok = np.isnan(y)
    with np.errstate(invalid="ignore"):
        ok |= (y >= limit.low) & (y <= limit.high)
    if ok.all():
        return
    k = int(np.flatnonzero(~ok)[0])
    hint = ""
    if limit.unit == "rad" and math.isfinite(y[k]):
        hint = "; a value this large is most likely in degrees: log angles in radians"
    elif limit.unit == "rad/s" and math.isfinite(y[k]):
        hint = "; log angular rates in rad/s"
    rule = LIMITS[_channel_limit(name)].rule if math.isfinite(y[k]) else "must be finite (no inf)"
    raise _err(source, name, float(y[k]), f"{rule} (limit {limit_name!r}; row {k + 2} of the file){hint}")


def _check_name(name, known, by_base, joint_like, n_force_states) -> str | None:
    from ..sensors import SENSOR_CHANNELS

    if name in SENSOR_CHANNELS:
        return None
    base, suffix = _split_units(name)
    sensor_base = {_split_units(k)[0]: k for k in SENSOR_CHANNELS}
    if base in sensor_base:
        return (f"wrong units suffix {suffix or '(none)'!r}: this sensor channel is logged as "
                f"{sensor_base[base]!r} (SI units)")
    if known is not None:
        if name in known:
            return None
        base, suffix = _split_units(name)
        if base in by_base and by_base[base] != name:
            return f"wrong units suffix {suffix or '(none)'!r}: this quantity is logged as {by_base[base]!r} (SI units)"
        m = re.fullmatch(r"force_state_(\d+)", name)
        if m and n_force_states is not None:
            return f"the force model has {n_force_states} lag states (force_state_0..{n_force_states - 1})"
        return "unknown column (use the names of trajectory.csv written by `ornithopter simulate`)"
    # no vehicle given: accept the fixed names, joint-like names and force states
    fixed = set(log_columns((), 0))
    if name in fixed or name.startswith("Q_") or re.fullmatch(r"force_state_\d+", name):
        return None
    if any(name.endswith(s) for s in joint_like) and len(name) > 4:
        return None
    base, suffix = _split_units(name)
    fixed_base = {_split_units(k)[0]: k for k in fixed}
    if base in fixed_base:
        return f"wrong units suffix {suffix or '(none)'!r}: this quantity is logged as {fixed_base[base]!r} (SI units)"
    return "unknown column (use the names of trajectory.csv written by `ornithopter simulate`)"


def read_log(path, *, vehicle=None, n_force_states: int | None = None, noise: dict | None = None) -> FlightLog:
    """Read a flight log from CSV.

    Parameters
    ----------
    path : str or Path
    vehicle : Vehicle, optional
        Checks joint columns against its joints.
    n_force_states : int, optional
        Lag states of the force model (``force_state_<i>`` columns allowed).
    noise : dict of str to float, optional
        Known per-channel noise standard deviations.

    Returns
    -------
    FlightLog

    Raises
    ------
    InputError
        A missing or unreadable file, a non-numeric cell, or any rule of :class:`FlightLog`.
    """
    import pandas as pd

    path = Path(path)
    src = str(path)
    if not path.is_file():
        raise _err(src, "file", None, "no such flight log")
    names, rows = _log_size(path)
    try:
        reader = pd.read_csv(path, skipinitialspace=True, chunksize=_CHUNK_ROWS)
        cols: dict[str, np.ndarray] = {}
        n = 0
        for chunk in reader:
            if not cols:
                chunk.columns = [str(c).strip() for c in chunk.columns]
                dup = [c for c in chunk.columns if re.search(r"\.\d+$", c) and c.rsplit(".", 1)[0] in chunk.columns]
                if dup:
                    raise _err(src, dup[0].rsplit(".", 1)[0], None, "a column appears more than once")
                cols = {c: np.empty(rows) for c in chunk.columns}
            chunk.columns = list(cols)
            for c in cols:
                col = pd.to_numeric(chunk[c], errors="coerce")
                bad = col.isna() & chunk[c].notna()
                if bad.any():
                    k = n + int(np.flatnonzero(bad.to_numpy())[0])
                    raise _err(src, c, chunk[c].iloc[k - n], f"not a number (row {k + 2}); leave a missing sample "
                               "empty")
                cols[c][n:n + len(chunk)] = col.to_numpy(dtype=float)
            n += len(chunk)
    except InputError:
        raise
    except Exception as exc:  # pandas raises several types for malformed CSV
        raise _err(src, "file", None, f"not a readable CSV file ({exc})") from None
    if not cols:  # a header and no sample
        cols = {c: np.empty(0) for c in names}
    cols = {c: v[:n] for c, v in cols.items()}
    joint_names = None if vehicle is None else vehicle.joint_names
    return FlightLog.from_columns(cols, source=src, noise=noise, joint_names=joint_names,
                                  n_force_states=n_force_states)


#: Rows parsed at a time: a log is read in bounded memory (its numbers, plus one chunk of text).
_CHUNK_ROWS = 100_000


def _log_size(path: Path) -> tuple[list[str], int]:
    """The header's column names and the number of data rows (an upper bound), checked against the limits.

    Read in blocks of 1 MiB, before the file is parsed: ``log_file_bytes``, ``log_rows`` and
    ``log_cells`` of :data:`ornithopter.limits.LIMITS`.
    """
    src = str(path)
    size = path.stat().st_size
    high = int(LIMITS["log_file_bytes"].high)
    if size > high:
        raise _err(src, "size", size, f"a flight log is at most {high // 2 ** 20} MiB ({high} bytes; limit "
                   f"'log_file_bytes', docs/inputs.md): {LIMITS['log_file_bytes'].fix}")
    with open(path, "rb") as fh:
        header = piece = fh.readline(1 << 20)
        n_cols = piece.count(b",") + 1
        while piece and not piece.endswith(b"\n"):  # a header longer than a block: its commas counted on
            piece = fh.readline(1 << 20)
            n_cols += piece.count(b",")
        lines, last = 0, b"\n"
        for block in iter(lambda: fh.read(1 << 20), b""):
            lines += block.count(b"\n")
            last = block[-1:]
    rows = lines + (last != b"\n")
    names = [c.strip() for c in header.decode("utf-8", "replace").strip().split(",")]
    check_size("log_rows", rows, "rows", what="samples (rows) of a flight log", file=src)
    check_size("log_cells", rows * n_cols, "rows x columns", what="numbers (rows x columns) in a flight log",
               file=src)
    return names, rows
