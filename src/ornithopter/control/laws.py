"""Joint control laws for the underactuated floating-base vehicle (docs/flight.md §2).

Only the n joints are driven; the six base rows of τ are zero. Every law here
takes the mass matrix ``M`` (nv, nv) and the bias ``h = C v + E`` (nv,) at the
current state, where E holds gravity **and** the external generalized forces
moved to the left-hand side (E = E_gravity − Q_aero), and returns the applied
generalized force τ (base rows zero) together with the resulting acceleration
v̇, so that ``M v̇ + h = τ`` holds exactly.

Laws
----
:class:`ComputedTorque`
    The paper's eq (13) in its computed-torque reading,
    τ = G [M v̇_d + C v + E] with v̇_d = [0; θ̈_d + K_D (θ̇_d − θ̇) + K_P (θ_d − θ)].
    The base part of v̇_d is taken as zero although the fuselage does
    accelerate, which leaves a small coupling error that high gains keep
    small.
:class:`PartialFeedbackLinearization`
    Spong's collocated partial feedback linearization (1994): the base rows
    are solved for the base acceleration, so the joints follow the commanded
    acceleration exactly.
:class:`PrescribedMotion`
    The joint trajectories are imposed exactly (the simulator overrides the
    joint states with the reference); the joint torques are recovered by
    inverse dynamics. Equivalent to partial feedback linearization with the
    reference acceleration and the state on the reference.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..protocols import CompiledKernel
from . import kernels as _law_kernels

__all__ = ["ComputedTorque", "PartialFeedbackLinearization", "PrescribedMotion", "make_controller"]


def _gain_array(name, value, n: int | None = None) -> np.ndarray:
    g = np.array(value, dtype=float).reshape(-1)
    if not (np.all(np.isfinite(g)) and np.all(g > 0)):
        raise ValueError(f"{name} must be positive and finite, got {g.tolist()}")
    if n is not None:
        if g.size == 1:
            g = np.full(n, g[0])
        elif g.size != n:
            raise ValueError(f"{name} must be a number or {n} numbers (one per joint), got {g.size}")
    return g


def _freeze(value):
    g = np.array(value, dtype=float).reshape(-1)
    return float(g[0]) if g.size == 1 and np.ndim(value) == 0 else tuple(float(x) for x in g)


class _KernelLaw:
    """Shared evaluation of the built-in laws through their compiled kernels.

    A control law (built-in or a user's) implements the protocol
    :class:`ornithopter.sim.ControlLaw`: a ``prescribed`` flag and
    ``torque(t, p, v, ref, M, h) -> tau``; it may also offer
    ``compiled_kernel(n)``, which the simulator fuses.
    """

    prescribed = False

    def gains(self, n: int) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover - overridden
        raise NotImplementedError

    def compiled_kernel(self, n: int) -> CompiledKernel:
        """The law's kernel (:data:`~ornithopter.protocols.LAW_SIGNATURE`) with packed ``[kp (n), kd (n)]``."""
        kp, kd = self.gains(n)
        return CompiledKernel(self._kernel, np.concatenate([kp, kd]))

    def torque(self, t, p, v, ref, M, h) -> np.ndarray:
        """Applied generalized force τ (nv,), base rows zero.

        Parameters
        ----------
        t : float [s]
        p : (nq,) ndarray, v : (nv,) ndarray
            State (normalised quaternion).
        ref : (3, n) array_like
            Rows θ_d, θ̇_d, θ̈_d [rad, rad/s, rad/s²].
        M : (nv, nv) ndarray
            Mass matrix.
        h : (nv,) ndarray
            C v + E (gravity and external forces on the left-hand side).
        """
        p = np.ascontiguousarray(p, dtype=float)
        ck = self.compiled_kernel(p.size - 7)
        tau = np.empty(p.size - 1)
        ck.kernel(float(t), p, np.ascontiguousarray(v, dtype=float), np.ascontiguousarray(ref, dtype=float),
                  ck.params.copy(), np.ascontiguousarray(M, dtype=float), np.ascontiguousarray(h, dtype=float), tau)
        return tau

    def solve(self, M, h, theta, theta_dot, ref) -> tuple[np.ndarray, np.ndarray]:
        """Applied generalized force and resulting acceleration.

        Parameters
        ----------
        M : (nv, nv) ndarray
            Mass matrix.
        h : (nv,) ndarray
            C v + E (gravity and external forces on the left-hand side).
        theta, theta_dot : (n,) ndarray [rad, rad/s]
        ref : tuple of three (n,) ndarrays
            (θ_d, θ̇_d, θ̈_d).

        Returns
        -------
        tau : (nv,) ndarray
            Applied generalized force; base rows zero.
        vdot : (nv,) ndarray
            Solution of M v̇ = τ − h.
        """
        theta = np.asarray(theta, dtype=float)
        n = theta.size
        p = np.concatenate([np.zeros(3), [1.0, 0.0, 0.0, 0.0], theta])
        v = np.concatenate([np.zeros(6), np.asarray(theta_dot, dtype=float)])
        M = np.asarray(M, dtype=float)
        h = np.asarray(h, dtype=float)
        tau = self.torque(0.0, p, v, np.array([np.asarray(r, dtype=float).reshape(n) for r in ref]), M, h)
        return tau, np.linalg.solve(M, tau - h)


@dataclass(frozen=True)
class ComputedTorque(_KernelLaw):
    """The paper's feedback-linearization law (13), computed-torque reading.

    Parameters
    ----------
    kp : float or sequence of float [1/s²]
        Position gain, one value for all joints or one per joint (K_P = diag(kp)).
    kd : float or sequence of float [1/s]
        Rate gain (K_D = diag(kd)). The defaults (natural frequency about
        1600 rad/s, critically damped) keep the Slow Hawk's wing tracking
        error near 5e-5 rad in the paper's flight.

    Notes
    -----
    The base part of the commanded acceleration is zero while the fuselage
    does accelerate, so the joint error obeys
    M_jj (ë + K_D ė + K_P e) = −M_jb a_b: the error is of order
    |M_jj⁻¹ M_jb a_b| / K_P and high gains keep it small. Because the joint
    really moves the free fuselage, the closed-loop poles are those of
    K_P, K_D scaled by the eigenvalues of (M_jj − M_jb M_bb⁻¹ M_bj)⁻¹ M_jj
    (for the Slow Hawk's light tail up to about 20), which makes very high
    gains stiff: the simulator then needs an implicit method.
    """

    kp: float | tuple = 2.5e6
    kd: float | tuple = 3.2e3
    prescribed = False
    _kernel = staticmethod(_law_kernels.computed_torque)

    def __post_init__(self):
        _gain_array("kp", self.kp)
        _gain_array("kd", self.kd)
        object.__setattr__(self, "kp", _freeze(self.kp))
        object.__setattr__(self, "kd", _freeze(self.kd))

    def gains(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """(kp, kd) as (n,) arrays."""
        return _gain_array("kp", self.kp, n), _gain_array("kd", self.kd, n)

    def commanded_acceleration(self, theta, theta_dot, ref) -> np.ndarray:
        """(n,) ndarray [rad/s²]: θ̈_d + K_D (θ̇_d − θ̇) + K_P (θ_d − θ)."""
        kp, kd = self.gains(np.size(theta))
        th_d, thd_d, thdd_d = ref
        return thdd_d + kd * (thd_d - theta_dot) + kp * (th_d - theta)

@dataclass(frozen=True)
class PartialFeedbackLinearization(ComputedTorque):
    """Collocated partial feedback linearization (Spong 1994): exact joint tracking.

    With M partitioned into base (b, 6 rows) and joint (j) blocks and the
    commanded joint acceleration a_j, the base rows give
    a_b = −M_bb⁻¹ (M_bj a_j + h_b), and the joint torques
    τ_j = M_jb a_b + M_jj a_j + h_j make the joints accelerate exactly as
    commanded. The gains only correct integration drift, so the defaults are
    low (natural frequency 10 rad/s) and the closed loop is not stiff.
    """

    kp: float | tuple = 1.0e2
    kd: float | tuple = 2.0e1
    _kernel = staticmethod(_law_kernels.partial_feedback_linearization)


@dataclass(frozen=True)
class PrescribedMotion(_KernelLaw):
    """Joint trajectories imposed exactly; joint torques recovered by inverse dynamics.

    The simulator replaces the joint angles and rates of the state by the
    reference, so tracking is exact by construction; the base responds to the
    prescribed motion through the base rows of the equations of motion.
    """

    prescribed = True
    _kernel = staticmethod(_law_kernels.prescribed_motion)

    def gains(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """Unused by the law (no feedback): (n,) ones, packed for the kernel's uniform layout."""
        return np.ones(n), np.ones(n)


#: Controllers by the names scenarios use.
CONTROLLERS = {
    "computed_torque": ComputedTorque,
    "partial_feedback_linearization": PartialFeedbackLinearization,
    "prescribed": PrescribedMotion,
}


def make_controller(name: str, **gains):
    """Build a controller by name (``computed_torque``, ``partial_feedback_linearization``, ``prescribed``)."""
    try:
        cls = CONTROLLERS[name]
    except KeyError:
        raise ValueError(f"unknown controller {name!r} (choose from {sorted(CONTROLLERS)})") from None
    return cls(**gains)
