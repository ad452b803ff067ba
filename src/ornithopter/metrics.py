"""The summary metrics of a flight: one definition of every name, used everywhere.

``summary.json`` (:meth:`ornithopter.flight.FlightRun.summary`), the study
table, ``ornithopter compare`` and the metrics fit
(:func:`ornithopter.sysid.fit_metrics`) all compute their metrics with
:func:`flight_metrics`, so one name means one number. A metric is computed over
a *window* of a flight's output samples: the last two complete flap cycles of a
flight, or one period of a periodic orbit.

Definitions (the window's samples t_k, values y_k):

amplitude
    (max − min)/2, each extremum refined by the parabola through the extreme
    sample and its two neighbours (wrapping around for one exact period of a
    periodic orbit, whose last sample repeats the first): the metric is then a
    smooth function of the flight's parameters and its sampling error is
    O(Δt³) or smaller instead of O(Δt²).
maximum of |y|
    the larger of the refined max of y and of −y.
mean
    the time mean, ∫ y dt / (t_end − t_start) by the trapezoidal rule.

=====================================  ============================================================
name                                   definition
=====================================  ============================================================
``altitude_amplitude_m``               amplitude of the altitude h = −z [m]
``heave_velocity_amplitude_m_s``       amplitude of the body-axis heave velocity w [m/s]
``heave_acceleration_max_m_s2``        maximum of the body-axis heave acceleration |a_z| of the
                                       fuselage origin [m/s²]
``pitch_amplitude_rad``                amplitude of the pitch attitude Θ [rad]
``pitch_rate_max_rad_s``               maximum of the pitch rate |q| [rad/s]
``mean_airspeed_m_s``                  mean of |v − Rᵀ w_i| (airspeed in the steady wind) [m/s]
``mean_climb_rate_m_s``                (h_end − h_start)/(t_end − t_start) [m/s]
``mean_pitch_rad``                     mean of Θ [rad]
``mean_altitude_m``                    mean of h [m]
``wing_tracking_error_max_rad``        maximum |θ − θ_ref| over the stroke joints [rad]
``wing_rate_tracking_error_max_rad_s`` maximum |θ̇ − θ̇_ref| over the stroke joints [rad/s]
``lateral_state_max``                  maximum of |v|, |p|, |r| [SI] and |Φ|, |ψ| [rad]
``joint_torque_max_Nm``                per joint, maximum of |τ| [N m]
``joint_mean_power_W``                 per joint, mean of τ θ̇ [W]
=====================================  ============================================================

Departure from the trimmed orbit (:func:`orbit_departure`, ``summary.json``
``orbit_departure_time_s`` and ``orbit_distance_max``): at every sample the
distance of the flight's state from the trimmed periodic orbit at the same
phase t mod T,

    d(t) = max( |Δu|/V, |Δv|/V, |Δw|/V,  |Δp|/ω, |Δq|/ω, |Δr|/ω,  |ΔΦ|, |ΔΘ| )

(body velocities over the trim airspeed V, floored at 1 m/s; body rates over the
flapping frequency ω = 2π/T; roll and pitch in radians). Heading and position
are left out: the dynamics do not depend on them, so the orbit flown on another
heading, or lower, is the same orbit. The flight *left its orbit* at the first
sample where d exceeds :data:`ORBIT_DEPARTURE_THRESHOLD` = 0.2 (a fifth of the
airspeed, 11.5° of roll or pitch); a flight that never does gives ``null``.

:data:`ORBIT_METRICS` are the five a flight test reports (Grauer & Hubbard
2009, §V), matched by the metrics fit. :data:`HOLD_METRICS` (deviations from
the commands after the first 2 s) come from :func:`hold_metrics`.

>>> set(ORBIT_METRICS) <= set(METRICS), METRICS["pitch_rate_max_rad_s"]
(True, 'rad/s')
"""

from __future__ import annotations

import numpy as np

from .layout import ETA, V_B, V_P, V_Q, V_R, V_V, V_W, W_B
from .rotations import quat_to_matrix

__all__ = ["flight_metrics", "orbit_departure"]

#: Window metrics: name -> unit (definitions in the module documentation).
METRICS = {
    "altitude_amplitude_m": "m", "heave_velocity_amplitude_m_s": "m/s", "heave_acceleration_max_m_s2": "m/s^2",
    "pitch_amplitude_rad": "rad", "pitch_rate_max_rad_s": "rad/s", "mean_airspeed_m_s": "m/s",
    "mean_climb_rate_m_s": "m/s", "wing_tracking_error_max_rad": "rad",
    "wing_rate_tracking_error_max_rad_s": "rad/s", "lateral_state_max": "SI", "mean_pitch_rad": "rad",
    "mean_altitude_m": "m", "joint_torque_max_Nm": "N m", "joint_mean_power_W": "W",
}

#: The trimmed-flight metrics a flight test reports, matched by the metrics fit.
ORBIT_METRICS = ("altitude_amplitude_m", "heave_velocity_amplitude_m_s", "heave_acceleration_max_m_s2",
                 "pitch_amplitude_rad", "pitch_rate_max_rad_s")

#: Distance from the trimmed orbit (scaled units, :func:`orbit_departure`) beyond which a flight has left it.
ORBIT_DEPARTURE_THRESHOLD = 0.2

#: Keys of :func:`orbit_departure`.
DEPARTURE_METRICS = ("orbit_departure_time_s", "orbit_distance_max")

#: Command-holding metrics (:func:`hold_metrics`).
HOLD_METRICS = ("altitude_deviation_max_m", "airspeed_deviation_max_m_s", "roll_max_rad",
                "heading_deviation_max_rad")

#: Metrics of a trim on its own (a study's ``analysis = "trim"``).
TRIM_METRICS = ("trim_residual", "floquet_moduli", "wall_time_s")


def extremum(y, sign: float = 1.0, *, periodic: bool = False) -> float:
    """Largest value of ``sign·y`` over a sample, refined by the parabola through its extreme sample and neighbours.

    Parameters
    ----------
    y : (n,) array_like
    sign : {1, -1}
        1 for the maximum of y, −1 for the maximum of −y.
    periodic : bool
        ``y`` is one exact period whose last sample repeats the first: neighbours wrap around.

    Returns
    -------
    float
        The refined maximum of ``sign·y`` (the sample's maximum where the parabola does not
        open downwards, or at an end of a non-periodic sample).

    Examples
    --------
    >>> t = np.linspace(0.0, 1.0, 33)
    >>> y = np.cos(2 * np.pi * (t - 0.01))          # the true maximum is 1
    >>> round(float(y.max()), 5), round(extremum(y, periodic=True), 5)
    (0.99803, 0.99998)
    """
    z = sign * np.asarray(y, dtype=float)
    if periodic:
        z = z[:-1]
    n = z.size
    k = int(np.argmax(z))
    if n < 3 or (not periodic and k in (0, n - 1)):
        return float(z[k])
    a, b, c = z[(k - 1) % n], z[k], z[(k + 1) % n]
    den = a - 2 * b + c
    if den < 0:
        d = 0.5 * (a - c) / den
        return float(b - 0.25 * (a - c) * d)
    return float(b)


def _amplitude(y, periodic):
    return 0.5 * (extremum(y, 1.0, periodic=periodic) + extremum(y, -1.0, periodic=periodic))


def _absmax(y, periodic):
    return max(extremum(y, 1.0, periodic=periodic), extremum(y, -1.0, periodic=periodic))


def airspeed(result, wind_i=(0.0, 0.0, 0.0)) -> np.ndarray:
    """(n,) ndarray [m/s]: |v − Rᵀ w_i| at every sample, the airspeed in a steady wind ``wind_i`` (inertial, m/s)."""
    v = np.asarray(result.v)[:, V_B]
    wind = np.asarray(wind_i, dtype=float)
    if np.any(wind):
        R = quat_to_matrix(np.asarray(result.p)[:, ETA])
        v = v - np.einsum("kji,j->ki", R, wind)
    return np.linalg.norm(v, axis=1)


def _mean(y, t):
    return float(np.trapezoid(y, t) / (t[-1] - t[0])) if t.size > 1 else float("nan")


def flight_metrics(result, window=None, *, periodic: bool = False, wind_i=(0.0, 0.0, 0.0),
                   stroke_joints=(), names=None) -> dict:
    """The summary metrics (:data:`METRICS`) of a flight over a window of its samples.

    Parameters
    ----------
    result : SimResult
    window : (n,) bool ndarray, optional
        The samples the metrics are computed over (default: all).
    periodic : bool
        The window is one exact period of a periodic orbit (its last sample repeats the first):
        extrema are refined across the period's ends.
    wind_i : (3,) array_like [m/s]
        Steady wind in the inertial frame (for the airspeed).
    stroke_joints : sequence of int
        Indices of the stroke joints (for the tracking errors; none gives 0).
    names : sequence of str, optional
        Compute only these metrics (default: all of :data:`METRICS`).

    Returns
    -------
    dict
        Metric name -> float (per-joint metrics: dict of joint name -> float).
    """
    t_all = np.asarray(result.t)
    m = np.ones(t_all.size, dtype=bool) if window is None else np.asarray(window, dtype=bool)
    want = set(METRICS if names is None else names)
    t = t_all[m]
    v = np.asarray(result.v)[m]
    eul = np.asarray(result.euler)[m]
    h = np.asarray(result.altitude)[m]
    out: dict = {}
    if "altitude_amplitude_m" in want:
        out["altitude_amplitude_m"] = _amplitude(h, periodic)
    if "heave_velocity_amplitude_m_s" in want:
        out["heave_velocity_amplitude_m_s"] = _amplitude(v[:, V_W], periodic)
    if "heave_acceleration_max_m_s2" in want:
        out["heave_acceleration_max_m_s2"] = _absmax(np.asarray(result.acceleration_body)[m, 2], periodic)
    if "pitch_amplitude_rad" in want:
        out["pitch_amplitude_rad"] = _amplitude(eul[:, 1], periodic)
    if "pitch_rate_max_rad_s" in want:
        out["pitch_rate_max_rad_s"] = _absmax(v[:, V_Q], periodic)
    if "mean_airspeed_m_s" in want:
        speed = airspeed(result, wind_i)[m]
        out["mean_airspeed_m_s"] = _mean(speed, t)
    if "mean_climb_rate_m_s" in want:
        out["mean_climb_rate_m_s"] = float((h[-1] - h[0]) / (t[-1] - t[0])) if t.size > 1 else float("nan")
    stroke = list(stroke_joints)
    if "wing_tracking_error_max_rad" in want:
        err = np.abs(np.asarray(result.tracking_error)[m][:, stroke]) if stroke else np.zeros((1, 1))
        out["wing_tracking_error_max_rad"] = float(err.max())
    if "wing_rate_tracking_error_max_rad_s" in want:
        err = np.abs(np.asarray(result.rate_tracking_error)[m][:, stroke]) if stroke else np.zeros((1, 1))
        out["wing_rate_tracking_error_max_rad_s"] = float(err.max())
    if "lateral_state_max" in want:
        lateral = np.concatenate([np.abs(v[:, V_V]), np.abs(v[:, V_P]), np.abs(v[:, V_R]), np.abs(eul[:, 2]),
                                  np.abs(eul[:, 0])])
        out["lateral_state_max"] = float(lateral.max())
    if "mean_pitch_rad" in want:
        out["mean_pitch_rad"] = _mean(eul[:, 1], t)
    if "mean_altitude_m" in want:
        out["mean_altitude_m"] = _mean(h, t)
    if "joint_torque_max_Nm" in want:
        torques = np.asarray(result.joint_torques)[m]
        out["joint_torque_max_Nm"] = {name: float(np.max(np.abs(torques[:, j])))
                                      for j, name in enumerate(result.joint_names)}
    if "joint_mean_power_W" in want:
        power = np.asarray(result.joint_power)[m]
        out["joint_mean_power_W"] = {name: _mean(power[:, j], t) for j, name in enumerate(result.joint_names)}
    return {k: out[k] for k in METRICS if k in out}


def hold_metrics(result, *, altitude: float, airspeed_command: float, period: float, wind_i=(0.0, 0.0, 0.0),
                 commands=None, settle: float = 2.0) -> dict:
    """Deviations from the commanded altitude, airspeed and heading, and the largest roll, after ``settle`` seconds.

    Parameters
    ----------
    result : SimResult
    altitude, airspeed_command : float [m, m/s]
        The commanded altitude and airspeed (the scenario's), before the command offsets.
    period : float [s]
        Flap period: the airspeed is its mean over one period (centred moving mean), so the
        stroke's own oscillation is not counted.
    wind_i : (3,) array_like [m/s]
    commands : Commands, optional
        The autopilot's command offsets (airspeed, heading, altitude) over time; the heading
        command is relative to the initial heading.
    settle : float [s]
        Samples before ``t0 + settle`` are left out.

    Returns
    -------
    dict
        :data:`HOLD_METRICS` -> float (all None when the flight is shorter than ``settle``).
    """
    t = np.asarray(result.t)
    m = t >= t[0] + settle
    if not np.any(m):
        return dict.fromkeys(HOLD_METRICS)
    off = np.array([commands.at(x) for x in t]) if commands is not None else np.zeros((t.size, 3))
    speed = airspeed(result, wind_i)
    dt = t[1] - t[0] if t.size > 1 else period
    w = max(1, int(round(period / dt)))
    mean_speed = np.convolve(speed, np.ones(w) / w, mode="same")
    valid = m & (np.arange(t.size) >= w // 2) & (np.arange(t.size) < t.size - w // 2)
    eul = np.asarray(result.euler)
    dpsi = eul[:, 0] - eul[0, 0] - off[:, 1]
    dpsi = (dpsi + np.pi) % (2 * np.pi) - np.pi
    alt = np.asarray(result.altitude)
    return {
        "altitude_deviation_max_m": float(np.max(np.abs(alt - altitude - off[:, 2])[m])),
        "airspeed_deviation_max_m_s": float(np.max(np.abs(mean_speed - airspeed_command - off[:, 0])[valid]))
        if np.any(valid) else None,
        "roll_max_rad": float(np.max(np.abs(eul[m, 2]))),
        "heading_deviation_max_rad": float(np.max(np.abs(dpsi[m]))),
    }


def _orbit_coordinates(result, airspeed: float, period: float) -> np.ndarray:
    """(N, 8) scaled [u, v, w, p, q, r, Φ, Θ] of a result (see :func:`orbit_departure`)."""
    v = np.asarray(result.v)
    eul = np.asarray(result.euler)
    return np.column_stack([v[:, V_B] / max(abs(float(airspeed)), 1.0), v[:, W_B] * (period / (2.0 * np.pi)),
                            eul[:, 2], eul[:, 1]])


def orbit_departure(result, orbit, *, period: float, airspeed: float, until: float | None = None,
                    threshold: float = ORBIT_DEPARTURE_THRESHOLD) -> dict:
    """When a flight left its trimmed periodic orbit, and how far from it it went.

    The distance d(t) from the orbit at the same phase is defined in the module
    documentation (scaled body velocities, body rates, roll and pitch; heading and
    position left out).

    Parameters
    ----------
    result : SimResult
        The flight, started on the orbit at t = 0 (phase t mod ``period``).
    orbit : SimResult
        One period of the orbit in calm air, samples over [0, ``period``] (the flight's
        output grid divides the period, so its samples fall on the orbit's; others, such
        as a final off-grid instant, are read from the periodic cubic spline through them).
    period : float [s]
        Flap period T.
    airspeed : float [m/s]
        Trim airspeed V, the velocity scale.
    until : float [s], optional
        Only samples up to this time count (a flight commanded off the orbit from then on).
    threshold : float
        Distance (scaled units) beyond which the flight has left the orbit.

    Returns
    -------
    dict
        ``orbit_departure_time_s`` (float [s] or None: the first sample beyond ``threshold``)
        and ``orbit_distance_max`` (float: the largest d(t) over the samples counted).

    Examples
    --------
    A flight that is the orbit itself never leaves it:

    >>> from types import SimpleNamespace
    >>> t = np.linspace(0.0, 1.0, 11)
    >>> v = np.zeros((t.size, 6)); v[:, 0] = 5.0 + 0.1 * np.sin(2 * np.pi * t)
    >>> orbit = SimpleNamespace(t=t, v=v, euler=np.zeros((t.size, 3)))
    >>> orbit_departure(orbit, orbit, period=1.0, airspeed=5.0)
    {'orbit_departure_time_s': None, 'orbit_distance_max': 0.0}
    >>> fast = SimpleNamespace(t=t, v=v + [[1.5, 0, 0, 0, 0, 0]], euler=np.zeros((t.size, 3)))
    >>> out = orbit_departure(fast, orbit, period=1.0, airspeed=5.0)   # 1.5 m/s off at 5 m/s: 0.3 > 0.2
    >>> out["orbit_departure_time_s"], round(out["orbit_distance_max"], 12)
    (0.0, 0.3)
    """
    t = np.asarray(result.t, dtype=float)
    keep = np.ones(t.size, dtype=bool) if until is None else t <= until
    if not np.any(keep):
        return {"orbit_departure_time_s": None, "orbit_distance_max": None}
    t = t[keep]
    x = _orbit_coordinates(result, airspeed, period)[keep]
    t_ref = np.asarray(orbit.t, dtype=float)
    x_ref = _orbit_coordinates(orbit, airspeed, period)
    from scipy.interpolate import CubicSpline

    one = t_ref < t_ref[0] + period * (1.0 - 1e-9)        # one period, its repeated end left out
    closed = np.vstack([x_ref[one], x_ref[one][:1]])      # ... and closed exactly, for the periodic spline
    spline = CubicSpline(np.r_[t_ref[one] - t_ref[0], period], closed, bc_type="periodic")
    ref = spline(np.mod(t - t_ref[0], period))            # the orbit at the flight's phases (off-grid ones too)
    dx = x - ref
    dx[:, 6] = (dx[:, 6] + np.pi) % (2.0 * np.pi) - np.pi   # roll difference wrapped
    d = np.max(np.abs(dx), axis=1)
    d = np.where(np.isfinite(d), d, np.inf)
    out = np.flatnonzero(d > threshold)
    return {"orbit_departure_time_s": float(t[out[0]]) if out.size else None,
            "orbit_distance_max": float(np.max(d)) if np.all(np.isfinite(d)) else None}
