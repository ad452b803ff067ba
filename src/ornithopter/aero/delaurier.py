"""DeLaurier's modified strip theory for flapping wings (DeLaurier 1993), in state form.

Per strip (see :func:`~ornithopter.aero.coefficients.delaurier_section` for
the exact expressions): an attached branch with the circulatory normal force
½ρU²c a (α_lag − α0), leading-edge suction η_s 2π (α_c − (α_¾ − α_½))² with
efficiency η_s ≈ 0.98, the camber thrust −a α0 α_c, chordwise friction drag
(turbulent flat plate 0.89/(log10 Re)^2.58 by default) and the added-mass
normal force ρπc²/4 v̇₂ at mid chord; a separated branch with the cross-flow
normal force C_dcf ½ρ V̂ v₂ c (C_dcf = 1.98), half the added mass and no
chordwise force. DeLaurier switches branches at the stall angle; here they are
blended smoothly (the separation blend of the quasi-steady model, on the
mid-chord angle) so that integrators see a smooth right-hand side.

Unsteady terms. DeLaurier writes the lift deficiency for harmonic motion,
α = AR/(2 + AR) [F'(k) α' + (c/2U)(G'(k)/k) α̇'], with Jones' modified
Theodorsen function F' + iG' = 1 − C1 ik/(ik + C2), C1 = 0.5AR/(2.32 + AR),
C2 = 0.181 + 0.772/AR. That function is the frequency response of a
first-order lag, so it is realised exactly by one state per strip,

    ż = (2U/c) C2 (w_¾ − z),   w_lag = (1 − C1) w_¾ + C1 z,   α_lag = atan2(w_lag, u_c),

which needs no reduced frequency and holds for arbitrary motion. The AR/(2+AR)
factor is the lift slope a = 2π AR/(2 + AR) (``lift_slope="jones"``, the
default); unlike DeLaurier, who separates the mean pitch angle from the motion,
the factor and the lag act on the whole three-quarter-chord angle (the mean is
not known from the instantaneous state). The added mass needs the rate of the
mid-chord normal velocity v̇₂, which depends on accelerations; a second state
per strip, a first-order filter ẏ = (v₂ − y)/τ, gives v̇₂ ≈ (v₂ − y)/τ with a
short time constant τ (default 2 ms, phase error ωτ ≈ 3° at 4.7 Hz).
States: ``x[2s]`` = z [m/s], ``x[2s + 1]`` = y [m/s] of strip s.

Validity: attached-flow thin-airfoil theory with Jones' aspect-ratio
corrections, k up to about 1, moderate amplitudes, forward flight (u_c > 0);
the separated branch is a crude cross-flow model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Optional, Union

import numpy as np

from ._kernel import D_W2, D_W34, KIND_DELAURIER
from .base import AeroModel, _check_number, _check_positive, _check_slope
from .coefficients import jones_coefficients
from .quasi_steady import _check_options, _inflow_offsets, _zero_lift_angles, surface_slope_and_stall

__all__ = ["DeLaurierParams", "DeLaurier"]


@dataclass(frozen=True)
class DeLaurierParams:
    """Coefficients of the DeLaurier model.

    Attributes
    ----------
    lift_slope : {"jones", "helmbold", "thin_airfoil"} or float
        Normal-force slope; DeLaurier's is Jones' 2π AR/(2 + AR) (default).
    suction_efficiency : float
        Leading-edge suction efficiency η_s (default 0.98).
    friction_cd : float or None
        Chordwise friction drag coefficient; None: DeLaurier's turbulent flat
        plate 0.89/(log10 Re)^2.58 with Re = U c / ν.
    kinematic_viscosity : float [m^2/s]
        ν for the Reynolds number (default 1.46e-5, sea level).
    crossflow_cd : float
        Separated-flow normal-force (cross-flow drag) coefficient C_dcf (1.98).
    stall_angle : float [rad]
        Centre of the attached/separated blend on the mid-chord angle (15°).
    blend_rate : float [1/rad]
        Steepness of the blend (50/rad).
    cm0 : float
        Attached-flow section moment about the quarter chord.
    added_mass_time_constant : float [s]
        τ of the filter giving v̇₂ (default 2e-3 s).
    jones_c1, jones_c2 : float or None
        Override C1, C2 of Jones' function (None: from the aspect ratio).
    wing_lift_scale, tail_lift_scale : float
        Multipliers of the slope per group.
    wing_drag_scale, tail_drag_scale : float
        Multipliers of the friction drag per group.
    tail_lift_slope, tail_stall_angle, inflow_factor, inflow_airspeed, tail_downwash_ratio
        The tail group's own slope and stall angle and the uniform inflow, as in
        :class:`~ornithopter.aero.QuasiSteadyParams` (off by default).
    """

    lift_slope: Union[str, float] = "jones"
    suction_efficiency: float = 0.98
    friction_cd: Optional[float] = None
    kinematic_viscosity: float = 1.46e-5
    crossflow_cd: float = 1.98
    stall_angle: float = math.radians(15.0)
    blend_rate: float = 50.0
    cm0: float = 0.0
    added_mass_time_constant: float = 2e-3
    jones_c1: Optional[float] = None
    jones_c2: Optional[float] = None
    wing_lift_scale: float = 1.0
    tail_lift_scale: float = 1.0
    wing_drag_scale: float = 1.0
    tail_drag_scale: float = 1.0
    tail_lift_slope: Union[str, float, None] = None
    tail_stall_angle: Optional[float] = None
    inflow_factor: float = 0.0
    inflow_airspeed: Optional[float] = None
    tail_downwash_ratio: float = 2.0

    def __post_init__(self):
        k = "aero.params"
        _check_slope(f"{k}.lift_slope", self.lift_slope)
        _check_positive(f"{k}.suction_efficiency", self.suction_efficiency, allow_zero=True)
        if self.friction_cd is not None:
            _check_positive(f"{k}.friction_cd", self.friction_cd, allow_zero=True)
        _check_positive(f"{k}.kinematic_viscosity", self.kinematic_viscosity)
        _check_positive(f"{k}.crossflow_cd", self.crossflow_cd, allow_zero=True)
        _check_positive(f"{k}.stall_angle", self.stall_angle)
        if _check_positive(f"{k}.blend_rate", self.blend_rate) > 200.0:
            from ..errors import InputError
            raise InputError(f"{k}.blend_rate", self.blend_rate, "blend rate must be at most 200 [1/rad]")
        _check_number(f"{k}.cm0", self.cm0)
        _check_positive(f"{k}.added_mass_time_constant", self.added_mass_time_constant)
        if self.jones_c1 is not None:
            _check_positive(f"{k}.jones_c1", self.jones_c1, allow_zero=True)
        if self.jones_c2 is not None:
            _check_positive(f"{k}.jones_c2", self.jones_c2)
        for name in ("wing_lift_scale", "tail_lift_scale", "wing_drag_scale", "tail_drag_scale", "inflow_factor",
                     "tail_downwash_ratio"):
            _check_positive(f"{k}.{name}", getattr(self, name), allow_zero=True)
        _check_options(k, self)


class DeLaurier(AeroModel):
    """DeLaurier's modified strip theory with two states per strip (see the module docstring)."""

    name = "delaurier"
    params_type = DeLaurierParams
    states_per_strip = 2
    _kind = KIND_DELAURIER

    def _parameter_rows(self):
        s = self.strips
        P = self.params
        rows = np.zeros((s.n, 14))
        rows[:, 1] = _zero_lift_angles(self.vehicle, s) + _inflow_offsets(self)
        rows[:, 4] = P.stall_angle
        for si, sl in enumerate(s.slices):
            AR = float(s.aspect_ratio[si])
            wing = s.surface_groups[si] == "wing"
            c1, c2 = jones_coefficients(AR)
            slope, rows[sl, 4] = surface_slope_and_stall(P, s.surface_groups[si], AR)
            rows[sl, 0] = (P.wing_lift_scale if wing else P.tail_lift_scale) * slope
            rows[sl, 9] = P.wing_drag_scale if wing else P.tail_drag_scale
            rows[sl, 10] = c1 if P.jones_c1 is None else P.jones_c1
            rows[sl, 11] = c2 if P.jones_c2 is None else P.jones_c2
        rows[:, 2] = P.suction_efficiency
        rows[:, 3] = -1.0 if P.friction_cd is None else P.friction_cd
        rows[:, 5] = P.blend_rate
        rows[:, 6] = P.crossflow_cd
        rows[:, 7] = P.cm0
        rows[:, 8] = P.kinematic_viscosity
        rows[:, 12] = P.added_mass_time_constant
        for sl in s.slices:
            rows[sl, 13] = math.exp(P.blend_rate * float(rows[sl.start, 4]))
        return rows

    def _steady_state(self, detail):
        x = np.empty(self.n_states)
        x[0::2] = detail[:, D_W34]
        x[1::2] = detail[:, D_W2]
        return x
