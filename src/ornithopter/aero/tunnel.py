"""Wind-tunnel driver: the fuselage held at constant velocity, the wings flapping.

The fuselage moves level at the airspeed U along x_0 (r = [U t, 0, 0],
η = [1, 0, 0, 0], v = [U, 0, 0, 0, 0, 0]); the stroke joints follow
θ(t) = bias + A sin(2π f t) with θ̇ = 2π f A cos(2π f t) exactly; the other
joints are held (by default the paper's trim tail setting θ13 = −0.3491 rad).
Models with states start on their periodic orbit (a Newton step of the
one-cycle shooting problem), are integrated for a few more cycles and the last
cycle is reported.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Mapping, Optional

import numpy as np
from scipy.integrate import solve_ivp
from tqdm import tqdm

from ..errors import InputError
from ..layout import P_ETA, P_THETA, P_X, THETA, V_THETA, V_U

__all__ = ["TunnelResult", "wind_tunnel"]

#: The paper's trim tail pitch θ13 [rad] (trailing edge up 20°).
PAPER_TAIL_PITCH = -0.3491


@dataclass(frozen=True, eq=False)
class TunnelResult:
    """Loads over one stroke in the wind tunnel.

    Attributes
    ----------
    model : str
    airspeed : float [m/s]
    frequency : float [Hz]
    stroke : dict
        ``joints``, ``amplitude`` [rad], ``bias`` [rad], ``frequency`` [Hz].
    joint_angles : dict
        Joints held fixed and their angles [rad].
    t : (N,) ndarray [s]
        Sample times within the reported cycle.
    phase : (N,) ndarray [-]
        Stroke phase in [0, 1): θ = bias + A sin(2π phase).
    theta : (N, n) ndarray [rad]
    force_0 : (N, 3) ndarray [N]
        Resultant aerodynamic force in the fuselage frame.
    moment_cg : (N, 3) ndarray [N m]
        Resultant moment about the fuselage centre of mass, fuselage frame.
    strip_lift : (N, ns) ndarray [N]
        Strip lift (⟂ local flow) per sample.
    strip_span : (ns,) ndarray [m]
        Fuselage-frame y of each strip at zero joint angles (spanwise axis of the plots).
    strip_surface : (ns,) int ndarray
    strip_width : (ns,) ndarray [m]
    surface_names : tuple of str
    """

    model: str
    airspeed: float
    frequency: float
    stroke: dict
    joint_angles: dict
    t: np.ndarray
    phase: np.ndarray
    theta: np.ndarray
    force_0: np.ndarray
    moment_cg: np.ndarray
    strip_lift: np.ndarray
    strip_span: np.ndarray
    strip_surface: np.ndarray
    strip_width: np.ndarray
    surface_names: tuple = field(default=())

    @property
    def lift(self) -> np.ndarray:
        """(N,) ndarray [N]: lift = −Z_0 force."""
        return -self.force_0[:, 2]

    @property
    def thrust(self) -> np.ndarray:
        """(N,) ndarray [N]: thrust = +X_0 force."""
        return self.force_0[:, 0]

    @property
    def pitch_moment(self) -> np.ndarray:
        """(N,) ndarray [N m]: pitching moment about the fuselage CG (nose up positive)."""
        return self.moment_cg[:, 1]

    def summary(self) -> dict:
        """Cycle means in the fuselage frame plus the case description (JSON-ready)."""
        F = self.force_0.mean(axis=0)
        M = self.moment_cg.mean(axis=0)
        return {
            "model": self.model,
            "airspeed_m_s": self.airspeed,
            "frequency_Hz": self.frequency,
            "stroke": self.stroke,
            "joint_angles_rad": self.joint_angles,
            "mean_lift_N": float(-F[2]),
            "mean_thrust_N": float(F[0]),
            "mean_side_force_N": float(F[1]),
            "mean_roll_moment_Nm": float(M[0]),
            "mean_pitch_moment_Nm": float(M[1]),
            "mean_yaw_moment_Nm": float(M[2]),
            "samples": int(self.t.size),
        }

    def to_pandas(self):
        """Time series as a pandas DataFrame (one row per sample)."""
        import pandas as pd

        data = {"t_s": self.t, "phase": self.phase}
        for k in range(self.theta.shape[1]):
            data[f"theta{k}_rad"] = self.theta[:, k]
        for k, n in enumerate("xyz"):
            data[f"F_{n}_N"] = self.force_0[:, k]
        for k, n in enumerate(("roll", "pitch", "yaw")):
            data[f"M_{n}_Nm"] = self.moment_cg[:, k]
        data["lift_N"] = self.lift
        data["thrust_N"] = self.thrust
        return pd.DataFrame(data)


def wind_tunnel(model, *, airspeed: float = 5.0, frequency: Optional[float] = None,
                joint_angles: Optional[Mapping[str, float]] = None, cycles: int = 3,
                samples: int = 200, progress: bool = False) -> TunnelResult:
    """Run the wind-tunnel case for an aerodynamic model.

    Parameters
    ----------
    model : AeroModel
        Its vehicle must have a stroke.
    airspeed : float [m/s]
        Fuselage speed along x_0 (> 0).
    frequency : float [Hz], optional
        Flapping frequency (default: the vehicle's stroke frequency).
    joint_angles : mapping of joint name to angle [rad], optional
        Angles of the joints held fixed; default ``{"theta13": -0.3491}`` when
        the vehicle has that joint (the paper's trim tail), else none.
    cycles : int
        Cycles run for models with states (the last is reported; >= 1).
    samples : int
        Samples over the reported cycle (>= 8).
    progress : bool
        Show a progress bar (it appears only if the run takes over 2 s).

    Returns
    -------
    TunnelResult
    """
    veh = model.vehicle
    if veh.stroke is None:
        raise InputError("stroke", None, "the wind tunnel needs a vehicle with a [stroke] table")
    if isinstance(airspeed, bool) or not isinstance(airspeed, (int, float)) or not math.isfinite(airspeed) \
            or airspeed <= 0:
        raise InputError("aero.airspeed", airspeed, "airspeed must be a positive number [m/s]")
    stroke = veh.stroke
    f = stroke.frequency if frequency is None else frequency
    if isinstance(f, bool) or not isinstance(f, (int, float)) or not math.isfinite(f) or f <= 0:
        raise InputError("aero.frequency", frequency, "frequency must be a positive number [Hz]")
    if isinstance(cycles, bool) or not isinstance(cycles, int) or cycles < 1:
        raise InputError("aero.cycles", cycles, "cycles must be a positive integer")
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 8:
        raise InputError("aero.samples", samples, "samples must be an integer >= 8")
    if joint_angles is None:
        joint_angles = {"theta13": PAPER_TAIL_PITCH} if "theta13" in veh.joint_names else {}
    joint_angles = dict(joint_angles)
    for name, val in joint_angles.items():
        if name not in veh.joint_names:
            raise InputError(f"aero.joint_angles.{name}", val, f"no such joint (joints are {list(veh.joint_names)})")
        if name in stroke.joints:
            raise InputError(f"aero.joint_angles.{name}", val, "a stroke joint cannot be held fixed")
    U = float(airspeed)
    f = float(f)
    T = 1.0 / f
    w = 2.0 * math.pi * f
    n = veh.n_joints
    idx = np.array([veh.joint_index(j) for j in stroke.joints], dtype=int)
    fixed = veh.joint_angles(**joint_angles)
    nq, nv = P_THETA + n, V_THETA + n

    def state(t):
        p = np.zeros(nq)
        p[P_X] = U * t
        p[P_ETA] = 1.0
        p[THETA] = fixed
        p[P_THETA + idx] = stroke.bias + stroke.amplitude * math.sin(w * t)
        v = np.zeros(nv)
        v[V_U] = U
        v[V_THETA + idx] = stroke.amplitude * w * math.cos(w * t)
        return p, v

    t_last = (cycles - 1) * T + np.arange(samples) * T / samples if model.n_states else \
        np.arange(samples) * T / samples
    bar = tqdm(total=(cycles + 1 if model.n_states else 0) + 1, desc=f"aero {model.name}", unit="step",
               delay=2.0, disable=not progress, leave=False)
    try:
        if model.n_states:
            p0, v0 = state(0.0)
            x = model.initial_state(0.0, p0, v0)

            def rhs(t, xs):
                p, v = state(t)
                return model.generalized_force(t, p, v, xs)[1]

            def cycle(x_start, t0, t_eval=None):
                sol = solve_ivp(rhs, (t0, t0 + T), x_start, method="RK45", rtol=1e-7, atol=1e-9, t_eval=t_eval)
                if not sol.success:  # pragma: no cover - integrator failure
                    raise RuntimeError(f"lag-state integration failed: {sol.message}")
                return sol
            # Start on the periodic orbit: one Newton step of x(T) = x(0) with the
            # diagonal of the monodromy matrix from one perturbed cycle (exact when
            # each state obeys a linear scalar equation in itself, as in the
            # built-in models; the cycles that follow wash out any remainder).
            xT = cycle(x, 0.0).y[:, -1]
            delta = 1e-3 * (1.0 + np.abs(x))
            phi = (cycle(x + delta, 0.0).y[:, -1] - xT) / delta
            x = x + (xT - x) / np.where(np.abs(1.0 - phi) > 1e-9, 1.0 - phi, 1.0)
            bar.update(1)
            for c in range(cycles):
                last = c == cycles - 1
                sol = cycle(x, c * T, t_last if last else None)
                x = sol.y[:, -1]
                X = sol.y.T
                bar.update(1)
        ns = model.strips.n
        F = np.empty((samples, 3))
        M = np.empty((samples, 3))
        L = np.empty((samples, ns))
        TH = np.empty((samples, n))
        com0 = np.asarray(veh.root.com, dtype=float)
        for k, t in enumerate(t_last):
            p, v = state(float(t))
            res = model.evaluate(float(t), p, v, X[k] if model.n_states else None)
            F[k] = res.total_force_0
            M[k] = res.total_moment_0 - np.cross(com0, F[k])
            L[k] = res.lift
            TH[k] = p[THETA]
        bar.update(1)
    finally:
        bar.close()
    s = model.strips
    from ..kinematics import relative_poses

    R_rel, r_rel = relative_poses(veh, np.zeros(n))
    span = np.array([(r_rel[b] + R_rel[b] @ pt)[1] for b, pt in zip(s.body, s.point)])
    return TunnelResult(
        model=model.name, airspeed=U, frequency=f,
        stroke={"joints": list(stroke.joints), "amplitude_rad": stroke.amplitude, "bias_rad": stroke.bias,
                "frequency_Hz": f},
        joint_angles={k: float(v) for k, v in joint_angles.items()},
        t=t_last - t_last[0], phase=np.arange(samples) / samples, theta=TH, force_0=F, moment_cg=M,
        strip_lift=L, strip_span=span, strip_surface=np.asarray(s.surface), strip_width=np.asarray(s.width),
        surface_names=s.surface_names,
    )
