"""The air a vehicle flies in: density, constant wind and gusts (inertial frame)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Optional

import numpy as np

from ..errors import InputError

__all__ = ["Environment", "isa_density"]

#: ISA sea-level density [kg/m^3].
SEA_LEVEL_DENSITY = 1.225

_G0 = 9.80665
_R_AIR = 287.05287
_T0 = 288.15
_P0 = 101325.0
_LAPSE = 0.0065
_H_TROPOPAUSE = 11000.0
_H_TOP = 20000.0


def isa_density(altitude: float) -> float:
    """Density of the International Standard Atmosphere [kg/m^3].

    Troposphere (0–11 km): T = 288.15 K − 0.0065 K/m · h, p = p0 (T/T0)^(g0/(R L));
    lower stratosphere (11–20 km): isothermal at 216.65 K.

    Parameters
    ----------
    altitude : float [m]
        Geopotential altitude, −500 m to 20 000 m.
    """
    h = float(altitude)
    if not math.isfinite(h) or h < -500.0 or h > _H_TOP:
        raise InputError("environment.altitude", altitude, "altitude must be between -500 m and 20000 m (ISA model)")
    expo = _G0 / (_R_AIR * _LAPSE)
    if h <= _H_TROPOPAUSE:
        T = _T0 - _LAPSE * h
        p = _P0 * (T / _T0) ** expo
    else:
        T = _T0 - _LAPSE * _H_TROPOPAUSE
        p11 = _P0 * (T / _T0) ** expo
        p = p11 * math.exp(-_G0 * (h - _H_TROPOPAUSE) / (_R_AIR * T))
    return p / (_R_AIR * T)


GustFunction = Callable[[float, np.ndarray], np.ndarray]


@dataclass(frozen=True)
class Environment:
    """Atmosphere and wind seen by the aerodynamic models.

    Attributes
    ----------
    density : float [kg/m^3]
        Air density (default ISA sea level, 1.225).
    wind_i : (3,) tuple [m/s]
        Constant wind velocity in the inertial NED frame K_I (the velocity of
        the air, e.g. ``(-3, 0, 0)`` is a 3 m/s wind blowing toward the south).
    gust : callable or None
        Extra wind ``gust(t, r_i) -> (m, 3)`` [m/s] in K_I at time ``t`` [s]
        and inertial points ``r_i`` (m, 3) [m]; it must accept a batch of
        points (a (3,) return is broadcast to all of them). Evaluated from
        Python: the aerodynamic models then have no compiled kernel.
    field : ornithopter.aero.gusts.WindField or None
        A frozen field of 1-cosine gusts and turbulence, added to the wind at
        every strip's position; evaluated inside the compiled strip loop.
    """

    density: float = SEA_LEVEL_DENSITY
    wind_i: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gust: Optional[GustFunction] = None
    field: Optional[object] = None

    def __post_init__(self):
        rho = self.density
        if isinstance(rho, bool) or not isinstance(rho, (int, float, np.floating)) or not math.isfinite(rho) or rho <= 0:
            raise InputError("environment.density", rho, "density must be a positive finite number [kg/m^3]")
        object.__setattr__(self, "density", float(rho))
        w = np.asarray(self.wind_i, dtype=float)
        if w.shape != (3,) or not np.all(np.isfinite(w)):
            raise InputError("environment.wind_i", self.wind_i, "wind must be 3 finite numbers [m/s]")
        object.__setattr__(self, "wind_i", tuple(float(c) for c in w))
        if self.gust is not None and not callable(self.gust):
            raise InputError("environment.gust", self.gust, "gust must be a callable gust(t, r_i) or None")
        if self.field is not None and not hasattr(self.field, "packed"):
            raise InputError("environment.field", self.field, "field must be an ornithopter.aero.gusts.WindField")

    @classmethod
    def isa(cls, altitude: float, *, wind_i=(0.0, 0.0, 0.0), gust: Optional[GustFunction] = None,
            field=None) -> "Environment":
        """Environment with the ISA density at ``altitude`` [m] (see :func:`isa_density`)."""
        return cls(density=isa_density(altitude), wind_i=wind_i, gust=gust, field=field)

    @property
    def has_gust(self) -> bool:
        """bool: whether a position- and time-dependent gust function or wind field is set."""
        return self.gust is not None or self.field is not None

    def wind_at(self, t: float, r_i) -> np.ndarray:
        """Wind velocity in K_I at inertial points.

        Parameters
        ----------
        t : float [s]
        r_i : (m, 3) array_like [m]

        Returns
        -------
        (m, 3) ndarray [m/s]
        """
        r = np.atleast_2d(np.asarray(r_i, dtype=float))
        w = np.broadcast_to(np.asarray(self.wind_i), r.shape).copy()
        if self.field is not None:
            w += self.field.at(r)
        if self.gust is not None:
            g = np.asarray(self.gust(float(t), r), dtype=float)
            try:
                w += np.broadcast_to(g, r.shape)
            except ValueError:
                raise InputError("environment.gust", f"returned shape {g.shape}",
                                 f"gust(t, r_i) must return an array of shape {r.shape} or (3,)") from None
        return w
