"""Sensor models read from a flight: an IMU (accelerometer and gyro) and motion capture.

A flight test does not log the states of the model: it logs what its sensors
read. This module turns a simulated flight (:class:`~ornithopter.sim.SimResult`)
into those readings, so that a simulation can be compared with a flight log
channel for channel (``sensors.csv`` of ``ornithopter simulate``, the sensor
channels of ``ornithopter identify`` and ``ornithopter compare``).

.. code-block:: python

    from ornithopter.flight import fly
    from ornithopter.sensors import IMU, Sensors
    run = fly()
    table = Sensors(imu=IMU(position=(0.05, 0.0, 0.0)), seed=1).measure(run.result)
    table["imu_acc_z_m_s2"]          # specific force along the sensor's z axis [m/s²]

**Accelerometer.** An accelerometer reads the *specific force*, the non-gravitational
acceleration of its proof mass, not the acceleration. At a mount point r_s
(fuselage frame K_0, from the fuselage origin) of a vehicle whose origin has the
inertial acceleration a_I and whose fuselage turns at ω,

    f = R(η)ᵀ (a_I − g_I) + ω̇ × r_s + ω × (ω × r_s),       g_I = (0, 0, +g)  (NED)

so a vehicle at rest and level reads f = (0, 0, −g): "g up" along −z_0, and a body
in free fall reads zero. R(η)ᵀ a_I = v̇ + ω × v is the fuselage origin's
inertial acceleration in K_0. **The accelerations v̇ and ω̇ are the model's own**:
the simulator evaluates its right-hand side (the forward dynamics with the
flight's aerodynamic, joint and gravity forces) at every output sample and stores
them in ``SimResult.vdot``; nothing is differentiated numerically.

**Gyro.** ω, the fuselage's angular velocity in K_0.

**IMU signal chain** (each of the six channels, in this order):

1. the mount rotation: components in the sensor axes, C_sb = R(φ, θ, ψ)ᵀ of the
   mount's roll, pitch and yaw (3-2-1, sensor axes relative to K_0);
2. the anti-alias filter: a continuous-time Butterworth low-pass of order n and
   cutoff f_c, H(s) = 1/B_n(s/ω_c) (:func:`scipy.signal.butter` with
   ``analog=True``), run over the flight's output grid refined
   :data:`FILTER_UPSAMPLING` times, its input a cubic spline through the output
   samples (linear between the refined points, where the first-order-hold
   discretisation of the filter is exact), from its steady state at the first sample;
3. the latency τ: the sample taken at t reads the filtered signal at t − τ
   (cubic interpolation between output samples; held at its first value before
   the flight starts), a delay e^{−sτ};
4. sampling at the sensor rate r, at the instants k / r (k integer, anchored at
   t = 0, so pieces of one flight sample on the same instants);
5. on each sample: scale-factor error s and bias b, y = (1 + s) y_true + b, and
   white noise of standard deviation σ = N √r from the noise density N
   (units/√Hz) — the discrete equivalent of white noise of density N sampled at r;
6. sample-and-hold: between samples the last sample is read.

**Motion capture** reads the position in K_I (north, east, down) of a marker at
a rigid offset r_m from the fuselage origin, r + R(η) r_m, and the fuselage's
3-2-1 Euler angles, at its rate, with its latency, plus white noise (a standard
deviation per position axis [m] and per angle [rad]); it has no filter.

The noise is drawn from :func:`numpy.random.default_rng` with the table's
``seed``: the same seed gives the same readings, bit for bit.

The readings of all sensors form one table on the sample instants of the
fastest sensor (``t_s``, then ``imu_acc_x_m_s2`` … ``imu_gyro_r_rad_s``,
``mocap_x_m`` … ``mocap_yaw_rad``); a slower sensor's channels hold their last
sample. Columns carry their units in their names. See docs/sensors.md.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from .errors import InputError
from .layout import ETA, POSITION, V_B, W_B
from .rotations import euler_from_quat, quat_from_euler, quat_to_matrix

__all__ = ["IMU", "MotionCapture", "Sensors", "specific_force"]

#: Standard gravity [m/s²] (the model's default, used when no gravity is given).
STANDARD_GRAVITY = 9.80665

#: IMU channels: name, unit suffix.
IMU_CHANNELS = ("imu_acc_x_m_s2", "imu_acc_y_m_s2", "imu_acc_z_m_s2",
                "imu_gyro_p_rad_s", "imu_gyro_q_rad_s", "imu_gyro_r_rad_s")
#: Motion-capture channels.
MOCAP_CHANNELS = ("mocap_x_m", "mocap_y_m", "mocap_z_m", "mocap_roll_rad", "mocap_pitch_rad", "mocap_yaw_rad")
#: Every sensor channel a table may hold.
SENSOR_CHANNELS = IMU_CHANNELS + MOCAP_CHANNELS


def _vec3(value, key):
    a = np.asarray(value, dtype=float).reshape(-1)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise InputError(key, value, "must be 3 finite numbers")
    return tuple(float(x) for x in a)


def _nonneg(value, key, what="must be a finite number >= 0"):
    x = float(value)
    if not (math.isfinite(x) and x >= 0):
        raise InputError(key, value, what)
    return x


@dataclass(frozen=True)
class IMU:
    """An inertial measurement unit: a three-axis accelerometer and gyro on one mount.

    Parameters
    ----------
    position : (3,) tuple [m]
        Mount point in the fuselage frame K_0 (x forward, y right, z down), from the fuselage origin.
    orientation : (3,) tuple [rad]
        Roll, pitch and yaw (3-2-1) of the sensor axes relative to K_0 (zero: aligned).
    rate : float [Hz]
        Sample rate.
    latency : float [s]
        Delay between the motion and its sample.
    filter_cutoff : float or None [Hz]
        Cutoff of the Butterworth anti-alias filter (None: no filter).
    filter_order : int
        Its order.
    accel_noise_density : float [m/s²/√Hz]
    accel_bias : (3,) tuple [m/s²]
    accel_scale : (3,) tuple [-]
        Scale-factor errors (0.01: reads 1 % high).
    gyro_noise_density : float [rad/s/√Hz]
    gyro_bias : (3,) tuple [rad/s]
    gyro_scale : (3,) tuple [-]
    """

    position: tuple = (0.0, 0.0, 0.0)
    orientation: tuple = (0.0, 0.0, 0.0)
    rate: float = 500.0
    latency: float = 0.0
    filter_cutoff: float | None = None
    filter_order: int = 2
    accel_noise_density: float = 0.0
    accel_bias: tuple = (0.0, 0.0, 0.0)
    accel_scale: tuple = (0.0, 0.0, 0.0)
    gyro_noise_density: float = 0.0
    gyro_bias: tuple = (0.0, 0.0, 0.0)
    gyro_scale: tuple = (0.0, 0.0, 0.0)

    def __post_init__(self):
        for k in ("position", "orientation", "accel_bias", "accel_scale", "gyro_bias", "gyro_scale"):
            object.__setattr__(self, k, _vec3(getattr(self, k), f"sensors.imu.{k}"))
        if not (math.isfinite(float(self.rate)) and self.rate > 0):
            raise InputError("sensors.imu.rate", self.rate, "must be a positive sample rate [Hz]")
        for k in ("latency", "accel_noise_density", "gyro_noise_density"):
            object.__setattr__(self, k, _nonneg(getattr(self, k), f"sensors.imu.{k}"))
        if self.filter_cutoff is not None:
            fc = float(self.filter_cutoff)
            if not (math.isfinite(fc) and fc > 0):
                raise InputError("sensors.imu.filter_cutoff", self.filter_cutoff, "must be a positive frequency [Hz]")
        if isinstance(self.filter_order, bool) or int(self.filter_order) != self.filter_order or not (
                1 <= self.filter_order <= 8):
            raise InputError("sensors.imu.filter_order", self.filter_order, "must be an integer in [1, 8]")

    @property
    def mount_matrix(self) -> np.ndarray:
        """(3, 3) ndarray: C_sb, fuselage-frame components to sensor-axis components."""
        roll, pitch, yaw = self.orientation
        return quat_to_matrix(quat_from_euler(yaw, pitch, roll)).T

    def transfer_function(self, frequency) -> np.ndarray:
        """Complex gain of the filter and latency at ``frequency`` [Hz]: H(i2πf) e^{−i2πfτ}.

        Sampling and hold are not included (the samples read the delayed, filtered signal at
        their instants).
        """
        w = 2 * np.pi * np.asarray(frequency, dtype=float)
        h = np.ones_like(w, dtype=complex)
        if self.filter_cutoff is not None:
            from scipy.signal import butter, freqs

            b, a = butter(int(self.filter_order), 2 * np.pi * float(self.filter_cutoff), analog=True)
            h = freqs(b, a, worN=np.atleast_1d(w))[1].reshape(w.shape)
        return h * np.exp(-1j * w * self.latency)


@dataclass(frozen=True)
class MotionCapture:
    """A motion-capture system tracking a rigid marker set on the fuselage.

    Parameters
    ----------
    marker : (3,) tuple [m]
        Marker (rigid-body origin) in K_0 from the fuselage origin.
    rate : float [Hz]
    latency : float [s]
    position_noise : float [m]
        Standard deviation per axis of a sample.
    attitude_noise : float [rad]
        Standard deviation per Euler angle of a sample.
    """

    marker: tuple = (0.0, 0.0, 0.0)
    rate: float = 100.0
    latency: float = 0.0
    position_noise: float = 0.0
    attitude_noise: float = 0.0

    def __post_init__(self):
        object.__setattr__(self, "marker", _vec3(self.marker, "sensors.mocap.marker"))
        if not (math.isfinite(float(self.rate)) and self.rate > 0):
            raise InputError("sensors.mocap.rate", self.rate, "must be a positive sample rate [Hz]")
        for k in ("latency", "position_noise", "attitude_noise"):
            object.__setattr__(self, k, _nonneg(getattr(self, k), f"sensors.mocap.{k}"))


def specific_force(result, position=(0.0, 0.0, 0.0), *, gravity: float = STANDARD_GRAVITY) -> np.ndarray:
    """Specific force at a point of the fuselage, in K_0: what an ideal accelerometer there reads.

    f = R(η)ᵀ (a_I − g_I) + ω̇ × r_s + ω × (ω × r_s), with R(η)ᵀ a_I = v̇ + ω × v (the
    fuselage origin's inertial acceleration in K_0) and g_I = (0, 0, g) in NED.

    Parameters
    ----------
    result : SimResult
        Or any object with ``p`` (N, nq), ``v`` (N, nv) and ``vdot`` (N, nv) in the state layout.
    position : (3,) array_like [m]
        The point r_s in K_0, from the fuselage origin.
    gravity : float [m/s²]

    Returns
    -------
    (N, 3) ndarray [m/s²]

    Examples
    --------
    >>> from types import SimpleNamespace
    >>> p = np.zeros((1, 7)); p[0, 3] = 1.0           # level, at rest
    >>> rest = SimpleNamespace(p=p, v=np.zeros((1, 6)), vdot=np.zeros((1, 6)))
    >>> specific_force(rest, gravity=9.81).round(6).tolist()
    [[0.0, 0.0, -9.81]]
    """
    p = np.asarray(result.p, dtype=float)
    v = np.asarray(result.v, dtype=float)
    vdot = np.asarray(result.vdot, dtype=float)
    R = quat_to_matrix(p[:, ETA] / np.linalg.norm(p[:, ETA], axis=1, keepdims=True))
    w, wdot = v[:, W_B], vdot[:, W_B]
    r = np.broadcast_to(np.asarray(position, dtype=float), w.shape)
    a0 = vdot[:, V_B] + np.cross(w, v[:, V_B])
    g_b = np.einsum("nji,j->ni", R, np.array([0.0, 0.0, float(gravity)]))
    return a0 - g_b + np.cross(wdot, r) + np.cross(w, np.cross(w, r))


def _uniform(t):
    """The output grid without a final instant off it (its last step shorter than the others)."""
    t = np.asarray(t, dtype=float)
    n = t.size
    if n > 2 and (t[-1] - t[-2]) < 0.999 * (t[-2] - t[-3]):
        n -= 1
    return n


#: The filter runs on the output grid refined by this factor, the input a cubic spline through the output
#: samples (its error falls as the fourth power of the step, where a linear input's falls as the square).
FILTER_UPSAMPLING = 4


@functools.lru_cache(maxsize=64)
def _foh_filter(order, cutoff, dt):
    """(num, den) of the Butterworth low-pass discretised with a first-order hold at step dt (kept: the
    discretisation costs far more than filtering a short record, and a flight measured in pieces repeats it)."""
    from scipy.signal import butter, cont2discrete

    b, a = butter(order, 2 * np.pi * cutoff, analog=True)
    num, den, _ = cont2discrete((b, a), dt, method="foh")
    return np.atleast_2d(num)[0], np.asarray(den)


def _lowpass(t, y, order, cutoff):
    """Continuous Butterworth low-pass of the columns of y (N, c), from steady state at the first sample.

    The input is a cubic spline through the samples, evaluated on a grid refined
    :data:`FILTER_UPSAMPLING` times and taken linear between its points; on that uniform grid
    the continuous filter is exactly its first-order-hold discretisation
    (:func:`scipy.signal.cont2discrete`, ``method="foh"``), run by :func:`scipy.signal.lfilter`.
    Returns the refined grid and the filtered signal on it.
    """
    from scipy.interpolate import CubicSpline
    from scipy.signal import lfilter, lfilter_zi

    if t.size >= 4:
        tf = np.linspace(t[0], t[-1], (t.size - 1) * FILTER_UPSAMPLING + 1)
        yf = CubicSpline(t, y, axis=0)(tf)
    else:
        tf, yf = t, y
    if tf.size < 2:
        return tf, yf.copy()
    num, den = _foh_filter(int(order), float(cutoff), float(tf[1] - tf[0]))
    zi = lfilter_zi(num, den)[:, None] * yf[0][None, :]  # steady state at the first sample
    out, _ = lfilter(num, den, yf, axis=0, zi=zi)
    return tf, out


def _delayed(t, y, ts):
    """y (N, c) given at t, read at the instants ts (cubic between samples, held outside)."""
    from scipy.interpolate import CubicSpline

    tq = np.clip(ts, t[0], t[-1])
    if t.size < 4:
        return np.column_stack([np.interp(tq, t, y[:, j]) for j in range(y.shape[1])])
    return CubicSpline(t, y, axis=0)(tq)


def _sample_instants(t0, t1, rate):
    """Instants k / rate (integer k) inside [t0, t1]."""
    k0 = math.ceil(t0 * rate - 1e-6)
    k1 = math.floor(t1 * rate + 1e-6)
    return np.arange(k0, k1 + 1) / rate


def _held(ts, samples, times):
    """The sample-and-hold of ``samples`` (taken at ts) read at ``times`` (the last sample at or before)."""
    idx = np.searchsorted(ts, times + 1e-9 * max(1.0, float(np.abs(times).max(initial=0.0))), side="right") - 1
    return samples[np.clip(idx, 0, ts.size - 1)]


@dataclass(frozen=True)
class Sensors:
    """The sensors of a flight: an IMU, a motion-capture system, or both, and the noise seed.

    Parameters
    ----------
    imu : IMU or None
    mocap : MotionCapture or None
    seed : int
        Seed of the noise (:func:`numpy.random.default_rng`).

    Examples
    --------
    >>> from types import SimpleNamespace
    >>> t = np.linspace(0.0, 0.1, 51)
    >>> p = np.zeros((t.size, 7)); p[:, 3] = 1.0
    >>> rest = SimpleNamespace(t=t, p=p, v=np.zeros((t.size, 6)), vdot=np.zeros((t.size, 6)))
    >>> table = Sensors(imu=IMU(rate=100.0)).measure(rest, gravity=9.81)
    >>> table["t_s"].size, float(table["imu_acc_z_m_s2"][0])
    (11, -9.81)
    """

    imu: IMU | None = None
    mocap: MotionCapture | None = None
    seed: int = 0

    @classmethod
    def from_dict(cls, table) -> "Sensors":
        """Sensors of a scenario's ``[sensors]`` table (``seed``, ``[sensors.imu]``, ``[sensors.mocap]``)."""
        imu = table.get("imu")
        mocap = table.get("mocap")
        return cls(imu=None if imu is None else IMU(**imu), mocap=None if mocap is None else MotionCapture(**mocap),
                   seed=int(table.get("seed", 0)))

    @property
    def channels(self) -> tuple[str, ...]:
        """tuple of str: the channels this set of sensors writes (after ``t_s``)."""
        return (IMU_CHANNELS if self.imu else ()) + (MOCAP_CHANNELS if self.mocap else ())

    @property
    def rate(self) -> float:
        """float [Hz]: the table's rate, that of the fastest sensor."""
        rates = [s.rate for s in (self.imu, self.mocap) if s is not None]
        if not rates:
            raise InputError.rule_only("sensors", "no sensor: give [sensors.imu] or [sensors.mocap]")
        return max(rates)

    def noise_sigma(self) -> dict:
        """Standard deviation of one sample's noise per channel (channel units): N √r, or the mocap's σ."""
        out = {}
        if self.imu is not None:
            sa = self.imu.accel_noise_density * math.sqrt(self.imu.rate)
            sg = self.imu.gyro_noise_density * math.sqrt(self.imu.rate)
            out.update({c: (sa if "_acc_" in c else sg) for c in IMU_CHANNELS})
        if self.mocap is not None:
            out.update({c: (self.mocap.position_noise if c.endswith("_m") else self.mocap.attitude_noise)
                        for c in MOCAP_CHANNELS})
        return out

    def measure(self, result, *, gravity: float = STANDARD_GRAVITY, noise: bool = True, times=None) -> dict:
        """The sensors' readings of a flight, as named columns (see the module documentation).

        Parameters
        ----------
        result : SimResult
            Or any object with ``t`` (N,), ``p``, ``v`` and ``vdot`` in the state layout.
        gravity : float [m/s²]
            The model's gravity (``Model.gravity``).
        noise : bool
            Draw the white noise (False: the deterministic part, bias and scale included —
            the measurement model of an identification).
        times : (M,) array_like [s], optional
            The table's instants (default: the samples of the fastest sensor within the flight).

        Returns
        -------
        dict of str to ndarray
            ``t_s`` and :attr:`channels`, each (M,).
        """
        t_all = np.asarray(result.t, dtype=float)
        n = _uniform(t_all)
        t = t_all[:n]
        if times is None:
            times = _sample_instants(t[0], t[-1], self.rate)
        times = np.asarray(times, dtype=float)
        cols = {"t_s": times}
        rng = np.random.default_rng(int(self.seed))
        sub = _Rows(result, n)
        if self.imu is not None:
            if not np.all(np.isfinite(np.asarray(sub.vdot)[:, :6])):
                raise ValueError("the flight's accelerations were not recorded (NaN in vdot): an IMU needs a "
                                 "run with record=True")
            imu = self.imu
            C = imu.mount_matrix
            f = specific_force(sub, imu.position, gravity=gravity) @ C.T
            w = np.asarray(sub.v)[:, W_B] @ C.T
            y = np.column_stack([f, w])
            tf = t
            if imu.filter_cutoff is not None:
                tf, y = _lowpass(t, y, imu.filter_order, imu.filter_cutoff)
            ts = _sample_instants(t[0], t[-1], imu.rate)
            s = _delayed(tf, y, ts - imu.latency)
            scale = np.r_[imu.accel_scale, imu.gyro_scale]
            bias = np.r_[imu.accel_bias, imu.gyro_bias]
            s = s * (1.0 + scale) + bias
            if noise:
                sig = np.r_[[imu.accel_noise_density] * 3, [imu.gyro_noise_density] * 3] * math.sqrt(imu.rate)
                s = s + rng.standard_normal(s.shape) * sig
            held = _held(ts, s, times)
            for j, c in enumerate(IMU_CHANNELS):
                cols[c] = held[:, j]
        if self.mocap is not None:
            mc = self.mocap
            p = np.asarray(sub.p)
            R = quat_to_matrix(p[:, ETA] / np.linalg.norm(p[:, ETA], axis=1, keepdims=True))
            pos = p[:, POSITION] + R @ np.asarray(mc.marker)
            eul = euler_from_quat(p[:, ETA])  # yaw, pitch, roll
            ang = np.unwrap(eul[:, ::-1], axis=0)  # roll, pitch, yaw, continuous
            ts = _sample_instants(t[0], t[-1], mc.rate)
            s = _delayed(t, np.column_stack([pos, ang]), ts - mc.latency)
            if noise:
                sig = np.r_[[mc.position_noise] * 3, [mc.attitude_noise] * 3]
                s = s + rng.standard_normal(s.shape) * sig
            s[:, 3:] = (s[:, 3:] + np.pi) % (2 * np.pi) - np.pi
            held = _held(ts, s, times)
            for j, c in enumerate(MOCAP_CHANNELS):
                cols[c] = held[:, j]
        return cols


class _Rows:
    """The first n rows of a result's arrays (the uniform output grid)."""

    def __init__(self, result, n):
        self.t = np.asarray(result.t)[:n]
        self.p = np.asarray(result.p)[:n]
        self.v = np.asarray(result.v)[:n]
        self.vdot = np.asarray(result.vdot)[:n]
