"""Discrete gusts and continuous turbulence as a frozen wind field, evaluated in the compiled strip loop.

The field is frozen (Taylor's hypothesis) and convected past the vehicle: it
is a function of the distance ξ = (r − r₀) · d̂ of an inertial point r along
the mean flight direction d̂ (horizontal unit vector) from an origin r₀, so
each strip sees the air at its own position — the tail meets a gust later
than the wing, by its distance behind it. Two parts add up:

**Discrete 1-cosine gusts** (MIL-F-8785C §3.7.4): over the gust length
2 d_m starting at ξ_s, w = (w_m / 2)(1 − cos(π (ξ − ξ_s) / d_m)), a vector w_m
in K_I (NED; a vertical up-gust has w_m = [0, 0, −w]), zero outside.
:func:`one_minus_cosine` places one by time at the nominal airspeed: a gust
"of 0.5 s at t = 10 s" starts where the vehicle's origin is at 10 s and is
2 d_m = 0.5 V long.

**Turbulence**: Dryden or von Kármán velocity spectra (MIL-F-8785C,
spatial frequency Ω [rad/m], one-sided, ∫₀^∞ Φ dΩ = σ²),

    Dryden      Φ_u = σ_u² (2 L_u/π) / (1 + (L_u Ω)²)
                Φ_v,w = σ² (L/π) (1 + 3 (L Ω)²) / (1 + (L Ω)²)²
    von Kármán  Φ_u = σ_u² (2 L_u/π) / (1 + (1.339 L_u Ω)²)^(5/6)
                Φ_v,w = σ² (L/π) (1 + 8/3 (1.339 L Ω)²) / (1 + (1.339 L Ω)²)^(11/6)

in path axes (u along d̂, v to the right, w down), synthesised from seeded
random phases (a sum of cosines on the Fourier grid of the table length, by
inverse FFT), tabulated every ``dx`` metres and interpolated with cubic
Catmull–Rom splines (continuous slope, so an adaptive integrator is not
troubled). Low-altitude scales and intensities (h < 1000 ft, h in feet):
L_w = h, L_u = L_v = h / (0.177 + 0.000823 h)^1.2, σ_w = 0.1 W₆ (W₆ the mean
wind at 6 m, 20 ft), σ_u = σ_v = σ_w / (0.177 + 0.000823 h)^0.4
(:func:`low_altitude_turbulence`). The field varies along ξ only (no
spanwise gradient).

Examples
--------
>>> import numpy as np
>>> from ornithopter.aero.gusts import WindField, one_minus_cosine
>>> g = one_minus_cosine(start_time=10.0, duration=0.5, velocity=(0.0, 0.0, -1.0), airspeed=5.0)
>>> field = WindField(gusts=(g,))
>>> field.at(np.array([[51.25, 0.0, 0.0], [0.0, 0.0, 0.0]])).round(6).tolist()   # mid-gust, and before it
[[0.0, 0.0, -1.0], [0.0, 0.0, 0.0]]
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

__all__ = ["WindField"]

_FT = 0.3048


@dataclass(frozen=True)
class Gust:
    """A discrete 1-cosine gust in the frozen field.

    Attributes
    ----------
    start : float [m]
        ξ where it begins.
    length : float [m]
        Its full length 2 d_m (> 0).
    velocity : (3,) tuple [m/s]
        Peak wind w_m in K_I (NED).
    """

    start: float
    length: float
    velocity: tuple

    def __post_init__(self):
        if not (self.length > 0 and math.isfinite(self.length)):
            raise ValueError(f"gust length must be positive, got {self.length}")
        object.__setattr__(self, "velocity", tuple(float(c) for c in np.asarray(self.velocity, float).reshape(3)))


def one_minus_cosine(*, start_time: float, duration: float, velocity, airspeed: float) -> Gust:
    """A 1-cosine gust met at ``start_time`` [s], lasting ``duration`` [s] at the nominal ``airspeed`` [m/s]."""
    return Gust(start=float(start_time) * float(airspeed), length=float(duration) * float(airspeed),
                velocity=velocity)


def dryden_spectrum(omega, sigma: float, length: float, component: str) -> np.ndarray:
    """One-sided Dryden spectrum Φ(Ω) [(m/s)² / (rad/m)] of component ``"u"``, ``"v"`` or ``"w"``."""
    lo = length * np.asarray(omega, float)
    if component == "u":
        return sigma ** 2 * 2 * length / np.pi / (1 + lo ** 2)
    return sigma ** 2 * length / np.pi * (1 + 3 * lo ** 2) / (1 + lo ** 2) ** 2


def von_karman_spectrum(omega, sigma: float, length: float, component: str) -> np.ndarray:
    """One-sided von Kármán spectrum Φ(Ω) [(m/s)² / (rad/m)] of component ``"u"``, ``"v"`` or ``"w"``."""
    lo = 1.339 * length * np.asarray(omega, float)
    if component == "u":
        return sigma ** 2 * 2 * length / np.pi / (1 + lo ** 2) ** (5 / 6)
    return sigma ** 2 * length / np.pi * (1 + 8 / 3 * lo ** 2) / (1 + lo ** 2) ** (11 / 6)


def low_altitude_turbulence(altitude: float, wind_6m: float) -> tuple:
    """(σ_u, σ_v, σ_w) [m/s] and (L_u, L_v, L_w) [m] of MIL-F-8785C below 1000 ft (altitude ≥ 10 ft used)."""
    h = max(float(altitude) / _FT, 10.0)
    h = min(h, 1000.0)
    f = 0.177 + 0.000823 * h
    sw = 0.1 * float(wind_6m)
    su = sw / f ** 0.4
    Lu = h / f ** 1.2 * _FT
    return (su, su, sw), (Lu, Lu, h * _FT)


@dataclass(frozen=True, eq=False)
class Turbulence:
    """A tabulated turbulence record along ξ.

    Attributes
    ----------
    start : float [m]
        ξ of the first sample.
    dx : float [m]
        Sample spacing.
    values : (M, 3) ndarray [m/s]
        Wind in K_I at the samples.
    sigma, length : (3,) tuple
        The intensities [m/s] and scales [m] it was synthesised with (path axes u, v, w).
    model : str
    seed : int
    """

    start: float
    dx: float
    values: np.ndarray
    sigma: tuple = (0.0, 0.0, 0.0)
    length: tuple = (1.0, 1.0, 1.0)
    model: str = "dryden"
    seed: int = 0


def turbulence(*, sigma, length, seed: int, extent: float, start: float = -20.0, dx: float = 0.05,
               model: str = "dryden", direction=(1.0, 0.0, 0.0)) -> Turbulence:
    """Synthesise a turbulence record (module documentation).

    Parameters
    ----------
    sigma : (3,) [m/s], length : (3,) [m]
        Intensities and scales of the path-axis components u, v, w.
    seed : int
        Seed of NumPy's ``default_rng``: the same seed gives the same record.
    extent : float [m]
        Distance to cover from ``start``; the record is at least 20 L_u long so
        that its lowest frequencies are resolved, and periodic over its length.
    dx : float [m]
    model : {"dryden", "von_karman"}
    direction : (3,)
        Flight direction d̂ in K_I (horizontal), to rotate path axes to NED.
    """
    spectrum = {"dryden": dryden_spectrum, "von_karman": von_karman_spectrum}[model]
    sigma = tuple(float(s) for s in sigma)
    length = tuple(float(s) for s in length)
    L = max(float(extent), 20.0 * max(length))
    M = int(2 ** math.ceil(math.log2(L / dx)))
    L = M * dx
    rng = np.random.default_rng(int(seed))
    k = np.arange(M // 2 + 1)
    om = 2 * np.pi * k / L
    path = np.empty((M, 3))
    for c, comp in enumerate("uvw"):
        amp = np.zeros(k.size)
        amp[1:] = np.sqrt(2.0 * spectrum(om[1:], sigma[c], length[c], comp) * (2 * np.pi / L))
        amp[-1] = 0.0
        phase = rng.uniform(0.0, 2 * np.pi, k.size)
        path[:, c] = np.fft.irfft(amp * M / 2 * np.exp(1j * phase), n=M)
    d = np.asarray(direction, float)
    d = d / np.linalg.norm(d)
    down = np.array([0.0, 0.0, 1.0])
    right = np.cross(down, d)
    values = path[:, :1] * d + path[:, 1:2] * right + path[:, 2:3] * down
    return Turbulence(start=float(start), dx=float(dx), values=np.ascontiguousarray(values), sigma=sigma,
                      length=length, model=model, seed=int(seed))


@njit(cache=True)
def field_wind(fp, r, out):
    """Add the frozen field's wind at the inertial point ``r`` (3,) [m] to ``out`` (3,) [m/s].

    ``fp`` is :attr:`WindField.packed`: ``[ng, nt, dx, ξ₀, r₀ (3), d̂ (3), gusts (ng × 5), table (nt × 3)]``.
    """
    ng = int(fp[0])
    nt = int(fp[1])
    xi = (r[0] - fp[4]) * fp[7] + (r[1] - fp[5]) * fp[8] + (r[2] - fp[6]) * fp[9]
    o = 10
    for g in range(ng):
        s = xi - fp[o]
        ln = fp[o + 1]
        if s > 0.0 and s < ln:
            f = 0.5 * (1.0 - math.cos(2.0 * math.pi * s / ln))
            out[0] += f * fp[o + 2]
            out[1] += f * fp[o + 3]
            out[2] += f * fp[o + 4]
        o += 5
    if nt >= 4:
        dx = fp[2]
        z = (xi - fp[3]) / dx
        if z < 1.0:
            z = 1.0
        if z > nt - 2.0 - 1e-9:
            z = nt - 2.0 - 1e-9
        k = int(math.floor(z))
        f = z - k
        f2 = f * f
        f3 = f2 * f
        c0 = -0.5 * f3 + f2 - 0.5 * f
        c1 = 1.5 * f3 - 2.5 * f2 + 1.0
        c2 = -1.5 * f3 + 2.0 * f2 + 0.5 * f
        c3 = 0.5 * f3 - 0.5 * f2
        for i in range(3):
            out[i] += (c0 * fp[o + 3 * (k - 1) + i] + c1 * fp[o + 3 * k + i] + c2 * fp[o + 3 * (k + 1) + i]
                       + c3 * fp[o + 3 * (k + 2) + i])


@njit(cache=True)
def _field_many(fp, r):
    out = np.zeros((r.shape[0], 3))
    w = np.empty(3)
    for k in range(r.shape[0]):
        w[:] = 0.0
        field_wind(fp, r[k], w)
        out[k] = w
    return out


@dataclass(frozen=True, eq=False)
class WindField:
    """A frozen wind field of 1-cosine gusts and turbulence (module documentation).

    Attributes
    ----------
    gusts : tuple of Gust
    turbulence : Turbulence or None
    origin : (3,) tuple [m]
        r₀ in K_I.
    direction : (3,) tuple
        d̂ in K_I (normalised here).
    """

    gusts: tuple = ()
    turbulence: Turbulence | None = None
    origin: tuple = (0.0, 0.0, 0.0)
    direction: tuple = (1.0, 0.0, 0.0)

    def __post_init__(self):
        d = np.asarray(self.direction, float).reshape(3)
        d = d / np.linalg.norm(d)
        object.__setattr__(self, "direction", tuple(float(c) for c in d))
        object.__setattr__(self, "origin", tuple(float(c) for c in np.asarray(self.origin, float).reshape(3)))
        object.__setattr__(self, "gusts", tuple(self.gusts))
        tb = self.turbulence
        head = [len(self.gusts), 0 if tb is None else tb.values.shape[0], 1.0 if tb is None else tb.dx,
                0.0 if tb is None else tb.start, *self.origin, *self.direction]
        gusts = [[g.start, g.length, *g.velocity] for g in self.gusts]
        packed = np.concatenate([np.array(head, float), np.array(gusts, float).reshape(-1),
                                 np.zeros(0) if tb is None else tb.values.reshape(-1)])
        object.__setattr__(self, "packed", np.ascontiguousarray(packed))

    def at(self, r_i) -> np.ndarray:
        """(m, 3) ndarray [m/s]: the field's wind in K_I at inertial points ``r_i`` (m, 3) [m]."""
        return _field_many(self.packed, np.ascontiguousarray(np.atleast_2d(r_i), dtype=float))

    def __call__(self, t, r_i) -> np.ndarray:
        """The field as a gust function ``gust(t, r_i)`` of :class:`~ornithopter.aero.Environment` (frozen: t unused)."""
        return self.at(r_i)
