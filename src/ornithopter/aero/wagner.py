"""Quasi-steady coefficients with Wagner indicial lag: two states per strip.

R. T. Jones' approximation of Wagner's function, φ(s) = 1 − A1 e^(−b1 s) −
A2 e^(−b2 s) (A1 = 0.165, b1 = 0.0455, A2 = 0.335, b2 = 0.3), s = 2Ut/c the
distance travelled in semichords, is realised by two states per strip driven by
the normal velocity of the relative flow at the three-quarter chord, w_¾:

    ẋ_i = (2U/c) b_i (A_i w_¾ − x_i),   w_e = (1 − A1 − A2) w_¾ + x_1 + x_2,

and the quasi-steady coefficients (:mod:`ornithopter.aero.quasi_steady`) are
evaluated at α_e = atan2(w_e, u_c). For small harmonic motion at reduced
frequency k = ωc/(2U) this gives the lift deficiency
C_J(k) = 1 − A1 ik/(ik + b1) − A2 ik/(ik + b2), within about 1 % of
Theodorsen's C(k). Valid for arbitrary motion (Duhamel superposition in state
form), with U varying slowly; the non-circulatory (added-mass) lift is not
included. States: ``x[2s], x[2s + 1]`` belong to strip s, units m/s.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._kernel import D_W34, KIND_WAGNER
from .base import AeroModel, _check_positive
from .coefficients import WAGNER_JONES
from .quasi_steady import QuasiSteadyParams, _inflow_offsets, _zero_lift_angles, quasi_steady_rows

__all__ = ["WagnerParams", "Wagner"]


@dataclass(frozen=True)
class WagnerParams(QuasiSteadyParams):
    """Quasi-steady coefficients plus the indicial-function constants.

    Attributes
    ----------
    a1, b1, a2, b2 : float
        φ(s) = 1 − a1 e^(−b1 s) − a2 e^(−b2 s) (defaults: R. T. Jones 1940).
    """

    a1: float = WAGNER_JONES[0]
    b1: float = WAGNER_JONES[1]
    a2: float = WAGNER_JONES[2]
    b2: float = WAGNER_JONES[3]

    def __post_init__(self):
        super().__post_init__()
        for name in ("a1", "b1", "a2", "b2"):
            _check_positive(f"aero.params.{name}", getattr(self, name), allow_zero=name.startswith("a"))


class Wagner(AeroModel):
    """Quasi-steady strip model with two Wagner lag states per strip (see the module docstring)."""

    name = "wagner"
    params_type = WagnerParams
    states_per_strip = 2
    _kind = KIND_WAGNER

    def _parameter_rows(self):
        rows = quasi_steady_rows(self.strips, self.params)
        rows[:, 1] = _zero_lift_angles(self.vehicle, self.strips) + _inflow_offsets(self)
        P = self.params
        rows[:, 10:14] = (P.a1, P.b1, P.a2, P.b2)
        return rows

    def _steady_state(self, detail):
        w34 = detail[:, D_W34]
        x = np.empty(self.n_states)
        x[0::2] = self.params.a1 * w34
        x[1::2] = self.params.a2 * w34
        return x
