"""Joint reference trajectories θ_d(t) with their first two time derivatives.

A reference maps time to ``(theta_d, theta_dot_d, theta_ddot_d)``, each of
shape ``(n,)`` [rad, rad/s, rad/s²], one entry per joint of the vehicle.

* :class:`JointReference` — sinusoids and constants per joint, evaluated in
  closed form (vectorised), optionally plus user-supplied smooth functions.
* :func:`flapping_reference` — the paper's case: the vehicle's stroke joints
  move in unison, ``θ = bias + A sin(2π f t + φ)``, the other joints
  (the tail) held at constants.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Mapping

import numpy as np

from ..protocols import CompiledKernel
from ..vehicle.description import Vehicle
from ..errors import InputError
from .kernels import sinusoid_reference

__all__ = ["JointReference", "flapping_reference"]

#: A user trajectory: t -> (angle, rate, acceleration) as floats.
TrajectoryFunction = Callable[[float], tuple[float, float, float]]


@dataclass(frozen=True, eq=False)
class JointReference:
    """Per-joint reference ``θ_k(t) = bias_k + amplitude_k sin(2π frequency_k t + phase_k) + f_k(t)``.

    Parameters
    ----------
    amplitude, frequency, bias, phase : (n,) array_like [rad, Hz, rad, rad]
        Sinusoid parameters per joint; a constant joint has zero amplitude.
    functions : mapping of int to callable, optional
        Extra smooth terms ``f_k(t) -> (value, first derivative, second
        derivative)`` added to joint ``k`` (user-supplied trajectories).
    joint_names : tuple of str, optional
        For display and error messages.
    """

    amplitude: np.ndarray
    frequency: np.ndarray
    bias: np.ndarray
    phase: np.ndarray
    functions: Mapping[int, TrajectoryFunction] = field(default_factory=dict)
    joint_names: tuple[str, ...] = ()

    def __post_init__(self):
        arrays = [np.array(getattr(self, k), dtype=float).reshape(-1) for k in ("amplitude", "frequency", "bias", "phase")]
        n = arrays[0].size
        for name, a in zip(("amplitude", "frequency", "bias", "phase"), arrays):
            if a.size != n:
                raise ValueError(f"{name} must have {n} entries, got {a.size}")
            if not np.all(np.isfinite(a)):
                raise ValueError(f"{name} must be finite, got {a.tolist()}")
            a.setflags(write=False)
            object.__setattr__(self, name, a)
        object.__setattr__(self, "_omega", 2.0 * np.pi * self.frequency)
        for k, f in dict(self.functions).items():
            if not (0 <= int(k) < n) or not callable(f):
                raise ValueError(f"functions must map joint indices 0..{n - 1} to callables, got {k!r}: {f!r}")
        object.__setattr__(self, "functions", dict(self.functions))

    @property
    def n(self) -> int:
        """int: number of joints."""
        return self.amplitude.size

    @classmethod
    def constant(cls, theta) -> "JointReference":
        """Hold every joint at ``theta`` (n,) [rad]."""
        th = np.asarray(theta, dtype=float).reshape(-1)
        z = np.zeros_like(th)
        return cls(z, z, th, z)

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Evaluate at time ``t`` [s]: ``(theta_d, theta_dot_d, theta_ddot_d)``, each (n,)."""
        w = self._omega
        arg = w * t + self.phase
        s, c = np.sin(arg), np.cos(arg)
        th = self.bias + self.amplitude * s
        thd = self.amplitude * w * c
        thdd = -self.amplitude * w * w * s
        if self.functions:
            for k, f in self.functions.items():
                a, b, d = f(t)
                th[k] += a
                thd[k] += b
                thdd[k] += d
        return th, thd, thdd

    def compiled_kernel(self):
        """The compiled sinusoid kernel with packed ``[amp, ω, bias, phase]``, or None with user functions.

        Returns
        -------
        ornithopter.kernels.CompiledKernel or None
            None when ``functions`` holds Python trajectories (the simulator
            then evaluates the reference from Python).
        """
        if self.functions:
            return None
        return CompiledKernel(sinusoid_reference, np.concatenate([self.amplitude, self._omega, self.bias, self.phase]))

    def period(self) -> float | None:
        """float [s]: common period of the sinusoidal joints, or None if they have different frequencies."""
        f = self.frequency[(self.amplitude != 0.0) & (self.frequency != 0.0)]
        if f.size == 0 or not np.allclose(f, f[0]):
            return None
        return 1.0 / float(f[0])


def flapping_reference(vehicle: Vehicle, *, frequency: float | None = None, amplitude: float | None = None,
                       bias: float | None = None, phase: float = 0.0,
                       hold: Mapping[str, float] | None = None) -> JointReference:
    """The paper's joint reference: sinusoidal wing stroke in unison, other joints held.

    Parameters
    ----------
    vehicle : Vehicle
        Its ``stroke`` gives the flapping joints and the default amplitude,
        bias and frequency.
    frequency, amplitude, bias : float, optional [Hz, rad, rad]
        Override the vehicle's stroke.
    phase : float [rad]
        Stroke phase at t = 0 (0: mid-stroke moving up).
    hold : mapping of joint name to angle [rad], optional
        Constant angles of the other joints (default 0), e.g.
        ``{"theta13": -0.3491}`` for the paper's tail setting.
    """
    stroke = vehicle.stroke
    if stroke is None:
        raise InputError("stroke", None, f"vehicle {vehicle.name!r} has no [stroke] table naming its flapping joints")
    f = stroke.frequency if frequency is None else float(frequency)
    A = stroke.amplitude if amplitude is None else float(amplitude)
    b = stroke.bias if bias is None else float(bias)
    joints = stroke.joints
    n = vehicle.n_joints
    amp, freq, bia, ph = np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n)
    for name in joints:
        k = vehicle.joint_index(name)
        amp[k], freq[k], bia[k], ph[k] = A, f, b, phase
    for name, angle in (hold or {}).items():
        try:
            k = vehicle.joint_index(name)
        except KeyError:
            raise InputError("hold", name, f"unknown joint (joints are {list(vehicle.joint_names)})") from None
        if name in joints:
            raise InputError("hold", name, "a flapping joint cannot also be held")
        bia[k] = float(angle)
    return JointReference(amp, freq, bia, ph, joint_names=vehicle.joint_names)
