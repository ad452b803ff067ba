"""What the simulator fuses: the protocols of dynamics, force models, control laws and joint references,
the signatures of their compiled kernels, and the container that carries a kernel with its parameters.

Protocols
---------
:class:`Dynamics`
    ``nq``, ``nv``, ``n``, ``mass_matrix(p)``, ``nonlinear_effects(p, v)`` (and the
    energies for outputs). :class:`ornithopter.Model` implements it; with the
    numeric engine its ``packed`` tree and ``gravity`` are compiled.
:class:`ForceModel`
    ``n_states``, ``initial_state(t, p, v)``, ``generalized_force(t, p, v, x) ->
    (Q, xdot)``; optionally ``compiled_kernel() -> CompiledKernel | None``.
:class:`ControlLaw`
    ``prescribed`` (joints imposed on the reference) and ``torque(t, p, v, ref,
    M, h) -> tau``; optionally ``compiled_kernel(n) -> CompiledKernel``. A law
    with states of its own (an adaptive law's estimates) declares ``n_states``
    > 0, ``initial_state(t, p, v)`` and ``torque_and_rates(t, p, v, ref, M, h,
    x) -> (tau, xdot)`` (:class:`StatefulControlLaw`), as a force model does;
    the simulator integrates them in their own slice ``x_c`` of the state
    (:class:`ornithopter.layout.StateLayout`), through the Python protocol (the
    compiled law signature carries no states).
:class:`Reference`
    ``n``, ``__call__(t) -> (θ_d, θ̇_d, θ̈_d)``, ``period()``; optionally
    ``compiled_kernel() -> CompiledKernel | None``.

An object without ``compiled_kernel`` (or returning None) still works: the
simulator then evaluates the right-hand side from Python through the protocol
(about ten times slower) with SciPy's integrator.

Kernels
-------
A force model, a control law or a joint reference may offer a compiled kernel
(a Numba ``@njit`` function with the signature below) together with its packed
parameters; :class:`~ornithopter.sim.Simulator` fuses whatever kernels it is
given into one compiled right-hand side and integrates it without Python work
per step. The signatures are the contract (arrays are C-contiguous float64):

``force(t, p, v, x, params, W, Q, xdot)`` — :data:`FORCE_SIGNATURE`
    ``t`` [s]; ``p`` (7 + n,) positions with the quaternion normalised (and the
    joints on their reference for prescribed motion); ``v`` (6 + n,);
    ``x`` (n_states,) this model's own states; ``params`` (k,) its packed
    parameters; ``W`` (nb, 27) the kinematics workspace of the tree, filled
    once per evaluation (per body ``[R_0b (9), R_ab (9), r_0b (3), v_b (3),
    ω_b (3)]``, see :func:`ornithopter.dynamics.recursive.forward_kinematics`).
    The kernel **adds** its generalized force (right-hand side, conjugate to
    v) to ``Q`` (6 + n,) and **writes** its state rates into ``xdot``
    (n_states,).

``law(t, p, v, ref, params, M, h, tau)`` — :data:`LAW_SIGNATURE`
    ``ref`` (3, n) rows θ_d, θ̇_d, θ̈_d [rad, rad/s, rad/s²]; ``M`` (6 + n, 6 + n)
    the mass matrix; ``h`` (6 + n,) = C v + E − Q (gravity and external
    forces on the left-hand side). The kernel **writes** the applied
    generalized force ``tau`` (6 + n,), base rows zero; the simulator then
    solves M v̇ = τ − h. ``M`` and ``h`` must not be modified.

``reference(t, params, out)`` — :data:`REFERENCE_SIGNATURE`
    **Writes** θ_d, θ̇_d, θ̈_d into the rows of ``out`` (3, n).

Examples
--------
A compiled linear spring-damper on every joint, usable as a force model:

>>> import numpy as np
>>> from numba import njit
>>> from ornithopter.layout import P_THETA, V_THETA
>>> from ornithopter.protocols import FORCE_SIGNATURE, CompiledKernel
>>> @njit(FORCE_SIGNATURE, cache=False)
... def joint_spring(t, p, v, x, params, W, Q, xdot):
...     n = p.size - P_THETA
...     for k in range(n):
...         Q[V_THETA + k] -= params[0] * p[P_THETA + k] + params[1] * v[V_THETA + k]
>>> kernel = CompiledKernel(joint_spring, np.array([0.5, 0.01]))
>>> kernel.params.tolist()
[0.5, 0.01]
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np
from numba import types

__all__ = ["FORCE_SIGNATURE", "LAW_SIGNATURE", "REFERENCE_SIGNATURE", "CompiledKernel", "Dynamics", "ForceModel",
           "ControlLaw", "StatefulControlLaw", "Reference"]

_f8 = types.float64
_A1 = types.float64[::1]
_A2 = types.float64[:, ::1]

#: ``void(t, p, v, x, params, W, Q, xdot)`` of a force kernel.
FORCE_SIGNATURE = types.void(_f8, _A1, _A1, _A1, _A1, _A2, _A1, _A1)
#: ``void(t, p, v, ref, params, M, h, tau)`` of a control-law kernel.
LAW_SIGNATURE = types.void(_f8, _A1, _A1, _A2, _A1, _A2, _A1, _A1)
#: ``void(t, params, out)`` of a joint-reference kernel.
REFERENCE_SIGNATURE = types.void(_f8, _A1, _A2)


@dataclass(frozen=True, eq=False)
class CompiledKernel:
    """A compiled kernel and the packed parameters it is called with.

    Parameters
    ----------
    kernel : numba dispatcher
        An ``@njit`` function with one of the signatures of this module (it is
        compiled for that signature when first fused, if it was not already).
    params : (k,) array_like
        Packed parameters, passed as the kernel's ``params`` argument (copied,
        float64, C-contiguous, read-only).
    """

    kernel: object
    params: np.ndarray

    def __post_init__(self):
        if not hasattr(self.kernel, "py_func"):
            raise TypeError(f"kernel must be a Numba @njit function, got {type(self.kernel).__name__}")
        par = np.ascontiguousarray(np.array(self.params, dtype=float).reshape(-1))
        par.setflags(write=False)
        object.__setattr__(self, "params", par)


@runtime_checkable
class Dynamics(Protocol):
    """Equations of motion M(p) v̇ + h(p, v) = τ + Q the simulator integrates."""

    nq: int
    nv: int
    n: int

    def mass_matrix(self, p) -> np.ndarray:
        """(nv, nv) ndarray: M(p)."""

    def nonlinear_effects(self, p, v) -> np.ndarray:
        """(nv,) ndarray: C(p, v) v + E(p) (gravity included)."""


@runtime_checkable
class ForceModel(Protocol):
    """External forces with optional states of their own (aerodynamics, user forces).

    ``n_states`` extra states ``x`` are integrated with the mechanical state;
    ``generalized_force`` is the right-hand-side call. A model may add
    ``compiled_kernel()`` returning a :class:`CompiledKernel` of
    :data:`FORCE_SIGNATURE` (or None) to run inside the fused right-hand side.
    """

    @property
    def n_states(self) -> int:
        """int: number of states of the model."""

    def initial_state(self, t: float, p, v) -> np.ndarray:
        """(n_states,) ndarray: states at the start of a run."""

    def generalized_force(self, t: float, p, v, x=None) -> tuple[np.ndarray, np.ndarray]:
        """(Q (nv,), xdot (n_states,)): generalized force on the right-hand side and state rates."""


@runtime_checkable
class ControlLaw(Protocol):
    """Joint control law: the applied generalized force τ (base rows zero).

    ``prescribed`` True makes the simulator hold the joints exactly on the
    reference (the law then returns the torques that keep them there). A law
    may add ``compiled_kernel(n)`` returning a :class:`CompiledKernel` of
    :data:`LAW_SIGNATURE`.
    """

    prescribed: bool

    def torque(self, t: float, p, v, ref, M, h) -> np.ndarray:
        """(nv,) ndarray: τ from the state, the reference rows ``ref`` (3, n), M and h = C v + E − Q."""


@runtime_checkable
class StatefulControlLaw(Protocol):
    """A joint control law with ``n_states`` > 0 states of its own (the adaptive law's parameter estimates).

    Mirrors :class:`ForceModel`: the states ``x`` are integrated with the
    flight in the slice ``x_c`` of y (after the force-model states), started
    at ``initial_state``; ``torque_and_rates`` is the right-hand-side call in
    place of ``torque`` and returns the torque with the states' rates. Such a
    law runs through the Python protocol only.
    """

    prescribed: bool

    @property
    def n_states(self) -> int:
        """int: number of states of the law."""

    def initial_state(self, t: float, p, v) -> np.ndarray:
        """(n_states,) ndarray: states at the start of a run."""

    def torque_and_rates(self, t: float, p, v, ref, M, h, x) -> tuple[np.ndarray, np.ndarray]:
        """(tau (nv,), xdot (n_states,)): τ (base rows zero) as :meth:`ControlLaw.torque`, and the state rates."""


def law_state_count(law) -> int:
    """int: the control law's own states (``law.n_states``; 0 for a law without the attribute).

    Raises
    ------
    TypeError
        A law with states but without ``initial_state`` and ``torque_and_rates``.
    """
    k = getattr(law, "n_states", 0)
    if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 0:
        raise TypeError(f"{type(law).__name__}.n_states must be an integer >= 0, got {k!r}")
    if k and not (callable(getattr(law, "initial_state", None)) and callable(getattr(law, "torque_and_rates", None))):
        raise TypeError(f"{type(law).__name__} has {k} states but no initial_state() and torque_and_rates() "
                        "(ornithopter.protocols.StatefulControlLaw)")
    return int(k)


@runtime_checkable
class Reference(Protocol):
    """Joint reference θ_d(t) with two derivatives."""

    @property
    def n(self) -> int:
        """int: number of joints."""

    def __call__(self, t: float):
        """(θ_d, θ̇_d, θ̈_d), each (n,) [rad, rad/s, rad/s²]."""

    def period(self) -> float | None:
        """float [s] or None: period of the reference, if periodic."""


def compiled_kernel_of(obj, *args) -> CompiledKernel | None:
    """``obj.compiled_kernel(*args)`` if the object offers one (else None), checked to be a :class:`CompiledKernel`."""
    fn = getattr(obj, "compiled_kernel", None)
    if fn is None:
        return None
    ck = fn(*args)
    if ck is not None and not isinstance(ck, CompiledKernel):
        raise TypeError(f"{type(obj).__name__}.compiled_kernel() must return a CompiledKernel or None, "
                        f"got {type(ck).__name__}")
    return ck
