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

Options beyond the paper's model (all off by default, docs/aerodynamics.md):

- per surface group: the tail's own lift slope and stall angle
  (``tail_lift_slope``, ``tail_stall_angle``; a low-aspect-ratio tail);
- Polhamus vortex lift (``vortex_lift`` = K_v > 0): the attached branch becomes
  C_L = a sin ε cos² ε + K_v |sin ε| sin ε cos ε, ε = α − α0 (K_p = a);
- a uniform induced inflow (``inflow_factor`` = k > 0): momentum theory over the
  stroke disk S_d = π b²/4 gives the downwash w_i = k W / (2 ρ S_d U) at the
  flight speed U (``inflow_airspeed``); the wing strips' angle of attack is
  reduced by ε = w_i / U (an added zero-lift angle), the tail's by
  ``tail_downwash_ratio`` · ε (2: the far wake of an elliptic load).
Lift is ⟂ to the local flow toward the strip normal, drag ∥ to it:
dF = ½ ρ U² c Δy (C_L ê_L + C_D ê_D), at the quarter chord.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional, Union

import numpy as np

from ._kernel import KIND_QUASI_STEADY
from .base import AeroModel, _check_number, _check_positive, _check_slope
from .coefficients import lift_slope

__all__ = ["QuasiSteadyParams", "QuasiSteady"]

#: Standard gravity [m/s^2] of the inflow's weight.
STANDARD_GRAVITY = 9.80665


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
    tail_lift_slope : {"helmbold", "thin_airfoil", "jones"}, float or None
        Lift slope of the tail group (None: ``lift_slope``), from the tail's own aspect ratio.
    tail_stall_angle : float or None [rad]
        Stall angle of the tail group (None: ``stall_angle``).
    vortex_lift : float
        Polhamus vortex-lift constant K_v (0: off; about π for aspect ratio 1).
    inflow_factor : float
        Induced-power factor k of the uniform inflow (0: off; 1.1–1.2 usual).
    inflow_airspeed : float or None [m/s]
        Flight speed U of the inflow (a scenario sets its airspeed; needed when ``inflow_factor > 0``).
    tail_downwash_ratio : float
        Downwash angle at the tail over the wing's inflow angle (default 2).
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
    tail_lift_slope: Union[str, float, None] = None
    tail_stall_angle: Optional[float] = None
    vortex_lift: float = 0.0
    inflow_factor: float = 0.0
    inflow_airspeed: Optional[float] = None
    tail_downwash_ratio: float = 2.0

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
        for name in ("wing_lift_scale", "tail_lift_scale", "wing_drag_scale", "tail_drag_scale", "vortex_lift",
                     "inflow_factor", "tail_downwash_ratio"):
            _check_positive(f"{k}.{name}", getattr(self, name), allow_zero=True)
        _check_options(k, self)


def _check_options(k, params) -> None:
    """Check the per-group slope and stall and the inflow options of a parameter object (key prefix ``k``)."""
    if params.tail_lift_slope is not None:
        _check_slope(f"{k}.tail_lift_slope", params.tail_lift_slope)
    if params.tail_stall_angle is not None:
        _check_positive(f"{k}.tail_stall_angle", params.tail_stall_angle)
    if params.inflow_airspeed is not None:
        _check_positive(f"{k}.inflow_airspeed", params.inflow_airspeed)
    elif params.inflow_factor > 0.0:
        from ..errors import InputError
        raise InputError(f"{k}.inflow_airspeed", None, "an inflow (inflow_factor > 0) needs the flight speed "
                         "inflow_airspeed [m/s] (a scenario sets it to its airspeed)")


def surface_slope_and_stall(params, group: str, aspect_ratio: float) -> tuple[float, float]:
    """Lift slope [1/rad] (before the group's scale) and stall angle [rad] of a surface group's strips."""
    slope, stall = params.lift_slope, params.stall_angle
    if group != "wing":
        if getattr(params, "tail_lift_slope", None) is not None:
            slope = params.tail_lift_slope
        if getattr(params, "tail_stall_angle", None) is not None:
            stall = params.tail_stall_angle
    return lift_slope(slope, aspect_ratio), float(stall)


def quasi_steady_rows(strips, params) -> np.ndarray:
    """Section parameter rows (ns, 16) of the quasi-steady coefficients (columns 10–13 left zero)."""
    rows = np.zeros((strips.n, 16))
    for si, sl in enumerate(strips.slices):
        AR = float(strips.aspect_ratio[si])
        group = strips.surface_groups[si]
        wing = group == "wing"
        ls = params.wing_lift_scale if wing else params.tail_lift_scale
        ds = params.wing_drag_scale if wing else params.tail_drag_scale
        slope, stall = surface_slope_and_stall(params, group, AR)
        rows[sl, 0] = ls * slope
        rows[sl, 2] = params.cd0
        rows[sl, 3] = 1.0 / (math.pi * params.oswald * AR)
        rows[sl, 4] = stall
        rows[sl, 5] = params.blend_rate
        rows[sl, 6] = params.cd90
        rows[sl, 7] = params.cm0
        rows[sl, 8] = params.post_stall_cp
        rows[sl, 9] = ds
        rows[sl, 14] = math.exp(params.blend_rate * stall)
        rows[sl, 15] = params.vortex_lift
    return rows


def inflow_angle(vehicle, strips, density: float, factor: float, airspeed: float) -> float:
    """Uniform momentum-theory inflow angle ε = w_i / U [rad] of the wings.

    w_i = k W / (2 ρ S_d U) with W = m g the weight, S_d = π b² / 4 the disk of the
    wing span b (the spanwise extent of the wing strips), k the induced-power factor.

    Parameters
    ----------
    vehicle : Vehicle
    strips : StripGeometry
    density : float [kg/m^3]
    factor : float
        k (0 gives 0).
    airspeed : float [m/s]
    """
    if factor <= 0.0:
        return 0.0
    span = wing_span(strips)
    disk = math.pi * span * span / 4.0
    w_i = factor * vehicle.total_mass * STANDARD_GRAVITY / (2.0 * density * disk * airspeed)
    return w_i / airspeed


def wing_span(strips) -> float:
    """Tip-to-tip span of the wing group [m]: twice the largest spanwise extent of a wing surface's strips."""
    span = 0.0
    for si in range(len(strips.slices)):
        if strips.surface_groups[si] == "wing":
            span = max(span, 2.0 * float(strips.span[si]))
    return span


def _zero_lift_angles(vehicle, strips) -> np.ndarray:
    return np.array([vehicle.surfaces[i].zero_lift_angle for i in strips.surface], dtype=float)


def _inflow_offsets(model) -> np.ndarray:
    """(ns,) added zero-lift angle of the inflow [rad]: ε on the wings, ``tail_downwash_ratio`` ε elsewhere."""
    P = model.params
    s = model.strips
    eps = inflow_angle(model.vehicle, s, model.environment.density, P.inflow_factor,
                       P.inflow_airspeed or 1.0)
    out = np.zeros(s.n)
    if eps == 0.0:
        return out
    for si, sl in enumerate(s.slices):
        out[sl] = eps if s.surface_groups[si] == "wing" else P.tail_downwash_ratio * eps
    return out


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
        rows[:, 1] = _zero_lift_angles(self.vehicle, self.strips) + _inflow_offsets(self)
        return rows
