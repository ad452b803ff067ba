"""Blade-element aerodynamics of flapping wings and tails.

Models
------
``quasi_steady`` (:class:`QuasiSteady`)
    The paper's thin-airfoil strip model with drag polar and a smooth flat-plate
    post-stall branch over ±180°; no states.
``wagner`` (:class:`Wagner`)
    The same coefficients at an angle of attack lagged by R. T. Jones'
    two-exponential Wagner function; two states per strip.
``delaurier`` (:class:`DeLaurier`)
    DeLaurier's (1993) modified strip theory (attached and separated branches,
    added mass, leading-edge suction, camber and friction drag) with Jones'
    modified Theodorsen function realised as a lag state; two states per strip.

Force-model interface (what a simulator uses)
---------------------------------------------
Every model ``m`` is built from a vehicle (or an equations-of-motion model
with a ``vehicle`` attribute), never modifies it, and offers::

    m.n_states                       # int, extra states integrated with (p, v)
    x0 = m.initial_state(t, p, v)    # (n_states,), lag states in equilibrium
    Q, xdot = m.generalized_force(t, p, v, x)   # fast path (compiled kernel)
    res = m.evaluate(t, p, v, x)     # AeroResult: per strip / per surface

``p = [r (K_I), η (scalar first), θ]`` and ``v = [v (K_0), ω (K_0), θ̇]`` are
the mechanical state (docs/conventions.md), ``t`` [s] the time (for gusts). ``Q``
(nv,) is the generalized aerodynamic force conjugate to ``v``, to be added on
the right-hand side: ``M v̇ + C v + g = τ + Q`` (force in K_0, moment about the
K_0 origin, then joint torques); ``xdot`` are the rates of ``x``. For a
stateless model pass ``x=None`` or an empty array. ``generalized_force`` takes
float64 ndarrays as they are, without checks, to stay fast; ``evaluate`` and
``initial_state`` validate shapes.

Strip kinematics: the air velocity relative to a strip's quarter-chord point
is u = w_wind − (v_b + ω_b × ρ) in the strip's body frame (wind given in K_I
by the :class:`Environment`, rotated with R(η) and the joint rotations); its
spanwise part is dropped. The angle of attack is α = atan2(u·e_n, u·e_c), so a
positive α gives lift toward the normal ``e_n``; lift is ⟂ to the local flow,
drag ∥ to it. ``Q = Σ_s J_sᵀ F_s + J_ω,sᵀ M_s`` is formed by a recursive pass
over the tree, and the power balance ``Σ F_s · v_s + M_s · ω_s = Qᵀ v`` holds
to round-off. A slow reference implementation using
:func:`ornithopter.kinematics.point_jacobian` is in
:mod:`ornithopter.aero.reference`.

Parameters are frozen dataclasses (:class:`QuasiSteadyParams`,
:class:`WagnerParams`, :class:`DeLaurierParams`); ``m.with_params(...)``
returns a copy with some changed (e.g. the trim scale factors
``wing_lift_scale``, ``tail_drag_scale``) and ``m.with_environment(env)`` one
flying in other air. Any object with ``n_states``, ``initial_state`` and
``generalized_force`` (:class:`ForceModel`) can stand in for these models.
"""

from .base import AeroModel, AeroResult, ForceModel, SurfaceLoads
from .coefficients import theodorsen, wagner_jones_transfer
from .delaurier import DeLaurier, DeLaurierParams
from .environment import Environment, isa_density
from .geometry import StripGeometry, strip_geometry
from .quasi_steady import QuasiSteady, QuasiSteadyParams
from .wagner import Wagner, WagnerParams

__all__ = ["AeroModel", "AeroResult", "ForceModel", "SurfaceLoads", "QuasiSteady", "QuasiSteadyParams", "Wagner",
           "WagnerParams", "DeLaurier", "DeLaurierParams", "Environment", "isa_density", "make_model",
           "wind_tunnel", "TunnelResult"]

#: Model classes by name.
MODELS = {"quasi_steady": QuasiSteady, "wagner": Wagner, "delaurier": DeLaurier}


def make_model(name: str, vehicle, **options) -> AeroModel:
    """Build an aerodynamic model by name (``"quasi_steady"``, ``"wagner"``, ``"delaurier"``).

    ``options`` are passed to the model's constructor (``params``,
    ``environment``, ``n_strips``, ...).
    """
    from ..errors import InputError

    try:
        cls = MODELS[name]
    except KeyError:
        raise InputError("aero.model", name, f"unknown model (choose from {sorted(MODELS)})") from None
    return cls(vehicle, **options)


from .tunnel import TunnelResult, wind_tunnel  # noqa: E402
