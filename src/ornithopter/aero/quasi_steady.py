"""The paper's quasi-steady thin-airfoil strip model, with a smooth flat-plate post-stall branch.

Per strip, with U the local airspeed at the quarter chord (spanwise component
dropped) and α the angle of attack of the flow at the three-quarter chord
(Pistolesi; equal to the quarter-chord angle without rotation), over the full
circle α ∈ (−π, π]:

    C_L = (1 − σ) a (α − α0)              + σ C_D90 sin α cos α
    C_D = s_D [(1 − σ)(C_D0 + C_L,att² / (π e AR)) + σ (C_D0 cos² α + C_D90 sin² α)]
    C_m = (1 − σ) C_m0 − σ (x_cp − ¼) C_D90 sin α       (about the quarter chord)

σ(α) is the smooth separation blend (:func:`~ornithopter.aero.coefficients.separation_blend`),
a = s_L · slope(AR) with slope 2π, Helmbold's or Jones' finite-aspect-ratio
slope, and s_L, s_D the trim scale factors of the strip's group (wing or tail).
Lift is ⟂ to the local flow toward the strip normal, drag ∥ to it:
dF = ½ ρ U² c Δy (C_L ê_L + C_D ê_D), at the quarter chord.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Union

import numpy as np

from ._kernel import KIND_QUASI_STEADY
from .base import AeroModel, _check_number, _check_positive, _check_slope
from .coefficients import lift_slope

__all__ = ["QuasiSteadyParams", "QuasiSteady"]


@dataclass(frozen=True)
class QuasiSteadyParams:
    """Coefficients of the quasi-steady model (all tunable by trim).

    Attributes
    ----------
    lift_slope : {"helmbold", "thin_airfoil", "jones"} or float
        Lift-curve slope: Helmbold's finite-aspect-ratio slope (default), 2π,
        Jones' 2π AR/(2 + AR), or a number [1/rad].
    cd0 : float
        Zero-lift (profile) drag coefficient.
    oswald : float
        Span efficiency e of the induced-drag term C_L²/(π e AR); 0 < e <= 1.
    stall_angle : float [rad]
        Centre of the attached-to-separated blend (default 15°).
    blend_rate : float [1/rad]
        Steepness of the blend (default 50/rad: ~±3° wide).
    cd90 : float
        Flat-plate drag at 90° (C_L = C_D90 sin α cos α, C_D = C_D90 sin² α post stall).
    cm0 : float
        Attached-flow pitching moment about the quarter chord (nose up positive).
    post_stall_cp : float
        Chordwise centre of pressure of the separated normal force, fraction of chord.
    wing_lift_scale, tail_lift_scale : float
        Multipliers of the lift slope of the wing and tail groups.
    wing_drag_scale, tail_drag_scale : float
        Multipliers of C_D of the wing and tail groups.
    """

    lift_slope: Union[str, float] = "helmbold"
    cd0: float = 0.02
    oswald: float = 0.9
    stall_angle: float = math.radians(15.0)
    blend_rate: float = 50.0
    cd90: float = 2.0
    cm0: float = 0.0
    post_stall_cp: float = 0.5
    wing_lift_scale: float = 1.0
    tail_lift_scale: float = 1.0
    wing_drag_scale: float = 1.0
    tail_drag_scale: float = 1.0

    def __post_init__(self):
        k = "aero.params"
        _check_slope(f"{k}.lift_slope", self.lift_slope)
        _check_positive(f"{k}.cd0", self.cd0, allow_zero=True)
        e = _check_positive(f"{k}.oswald", self.oswald)
        if e > 1.0:
            from ..errors import InputError
            raise InputError(f"{k}.oswald", self.oswald, "span efficiency must be in (0, 1]")
        _check_positive(f"{k}.stall_angle", self.stall_angle)
        if _check_positive(f"{k}.blend_rate", self.blend_rate) > 200.0:
            from ..errors import InputError
            raise InputError(f"{k}.blend_rate", self.blend_rate, "blend rate must be at most 200 [1/rad]")
        _check_positive(f"{k}.cd90", self.cd90, allow_zero=True)
        _check_number(f"{k}.cm0", self.cm0)
        _check_number(f"{k}.post_stall_cp", self.post_stall_cp)
        for name in ("wing_lift_scale", "tail_lift_scale", "wing_drag_scale", "tail_drag_scale"):
            _check_positive(f"{k}.{name}", getattr(self, name), allow_zero=True)


def quasi_steady_rows(strips, params) -> np.ndarray:
    """Section parameter rows (ns, 15) of the quasi-steady coefficients (columns 10–13 left zero)."""
    rows = np.zeros((strips.n, 15))
    for si, sl in enumerate(strips.slices):
        AR = float(strips.aspect_ratio[si])
        wing = strips.surface_groups[si] == "wing"
        ls = params.wing_lift_scale if wing else params.tail_lift_scale
        ds = params.wing_drag_scale if wing else params.tail_drag_scale
        rows[sl, 0] = ls * lift_slope(params.lift_slope, AR)
        rows[sl, 2] = params.cd0
        rows[sl, 3] = 1.0 / (math.pi * params.oswald * AR)
        rows[sl, 4] = params.stall_angle
        rows[sl, 5] = params.blend_rate
        rows[sl, 6] = params.cd90
        rows[sl, 7] = params.cm0
        rows[sl, 8] = params.post_stall_cp
        rows[sl, 9] = ds
        rows[sl, 14] = math.exp(params.blend_rate * params.stall_angle)
    return rows


def _zero_lift_angles(vehicle, strips) -> np.ndarray:
    return np.array([vehicle.surfaces[i].zero_lift_angle for i in strips.surface], dtype=float)


class QuasiSteady(AeroModel):
    """Quasi-steady thin-airfoil strip model (the paper's); no states.

    See the module docstring for the equations and :class:`QuasiSteadyParams`
    for the coefficients. Construct with ``QuasiSteady(vehicle, params=...,
    environment=..., n_strips=20)``.
    """

    name = "quasi_steady"
    params_type = QuasiSteadyParams
    states_per_strip = 0
    _kind = KIND_QUASI_STEADY

    def _parameter_rows(self):
        rows = quasi_steady_rows(self.strips, self.params)
        rows[:, 1] = _zero_lift_angles(self.vehicle, self.strips)
        return rows
