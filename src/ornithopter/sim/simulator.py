"""Flight simulation: mechanical state, force-model states and controller as one ODE.

The integrated state is ``y = [p (nq), v (nv), x_f (force-model states), W_joint, W_ext]``:
positions and velocities in the layout of docs/conventions.md, the states of the force
model (aerodynamic lag states, for instance), and two work integrals — the
work done by the joint torques and by the external (aerodynamic) forces —
carried as quadratures so that the power balance can be checked to integrator
accuracy.

Integration uses SciPy's adaptive Dormand–Prince 8(5,3) solver over the whole
span (one solver, never restarted), with its dense output sampled on a uniform
output grid. The quaternion is integrated as four free numbers; the right-hand
side always uses the normalised quaternion and adds the constraint-stabilising
term ``−λ (|η|² − 1) η`` (λ = ``quaternion_gain``) to η̇, which leaves unit
quaternions on the exact solution and pulls drift back to the unit sphere;
outputs are normalised.

A run stops early, with ``SimResult.status`` and ``SimResult.reason`` saying
why, when the state becomes non-finite, the fuselage reaches the ground
(altitude zero), or the state leaves the :class:`Envelope`.
"""

from __future__ import annotations

import math
import time as _time
from dataclasses import dataclass
from typing import Callable

import numpy as np
from scipy.integrate import DOP853, LSODA, Radau, RK45, BDF

_METHODS = {"DOP853": DOP853, "RK45": RK45, "LSODA": LSODA, "Radau": Radau, "BDF": BDF}
from scipy.optimize import brentq

from ..control import _kernels
from ..aero.base import AeroModel
from ..control.references import JointReference
from ..dynamics.kinematic_equation import position_derivative_stabilized
from ..dynamics.recursive import RecursiveEngine
from . import _kernels as _sim_kernels
from .result import SimResult

__all__ = ["Envelope", "Simulator", "simulate"]


@dataclass(frozen=True)
class Envelope:
    """Limits that stop a simulation when left.

    Attributes
    ----------
    max_speed : float [m/s]
        Largest inertial speed of the fuselage origin.
    max_pitch : float [rad]
        Largest |Θ|.
    max_roll : float [rad]
        Largest |Φ|.
    min_altitude : float [m]
        Ground level: altitude h = −z of the fuselage origin must stay above it.
    """

    max_speed: float = 50.0
    max_pitch: float = np.deg2rad(85.0)
    max_roll: float = np.deg2rad(90.0)
    min_altitude: float = 0.0


class _NonFinite(ArithmeticError):
    pass


class Simulator:
    """One flight simulation setup: model, controller, joint reference and force model.

    Parameters
    ----------
    model : ornithopter.dynamics.Model
        Equations of motion (gravity is part of the model).
    reference : JointReference
        Joint trajectories θ_d(t).
    controller : ComputedTorque, PartialFeedbackLinearization or PrescribedMotion
        Joint control law (see :mod:`ornithopter.control.laws`).
    forces : force model, optional
        Object with ``n_states``, ``initial_state(t, p, v)`` and
        ``generalized_force(t, p, v, x) -> (Q, xdot)`` (Q on the right-hand
        side), e.g. an aerodynamic model of :mod:`ornithopter.aero`.
    quaternion_gain : float [1/s]
        Constraint-stabilisation gain λ for the quaternion.
    """

    def __init__(self, model, reference: JointReference, controller, *, forces=None,
                 quaternion_gain: float = 10.0):
        if reference.n != model.n:
            raise ValueError(f"reference has {reference.n} joints, the model {model.n}")
        self.model = model
        self.reference = reference
        self.controller = controller
        self.forces = forces
        self.quaternion_gain = float(quaternion_gain)
        self.nq, self.nv, self.n = model.nq, model.nv, model.n
        self.nf = 0 if forces is None else int(forces.n_states)
        self.prescribed = bool(getattr(controller, "prescribed", False))
        self._law = int(controller._law)
        self._kp, self._kd = controller.gains(self.n)
        ref = reference
        self._ref_arrays = None if ref.functions else (ref.amplitude, 2.0 * np.pi * ref.frequency, ref.bias, ref.phase)
        self._zero_q = np.zeros(self.nv)
        self._zero_xf = np.zeros(self.nf)
        self._fast = None
        engine = getattr(model, "engine", None)
        if isinstance(engine, RecursiveEngine) and self._ref_arrays is not None:
            self._fast = (engine._parent, engine._geom, float(model.gravity), *self._ref_arrays, self._law,
                          self._kp, self._kd, self.quaternion_gain, self.prescribed)
        # blade-element models without a gust function run inside the same compiled kernel
        self._aero_data = None
        if self._fast is not None and isinstance(forces, AeroModel) and forces.environment.gust is None:
            self._aero_data = forces._data

    def _reference(self, t):
        if self._ref_arrays is None:
            return self.reference(t)
        return _kernels.reference_eval(t, *self._ref_arrays)

    # ------------------------------------------------------------ state tools
    @property
    def n_states(self) -> int:
        """int: length of the integrated state y."""
        return self.nq + self.nv + self.nf + 2

    def pack(self, p, v, xf=None) -> np.ndarray:
        """Integrated state y from (p, v, force-model states); work integrals start at zero."""
        xf = np.zeros(self.nf) if xf is None else np.asarray(xf, dtype=float)
        return np.concatenate([np.asarray(p, float), np.asarray(v, float), xf, [0.0, 0.0]])

    def unpack(self, y):
        """Split y into (p, v, x_f, W_joint, W_ext)."""
        nq, nv, nf = self.nq, self.nv, self.nf
        return y[:nq], y[nq:nq + nv], y[nq + nv:nq + nv + nf], y[-2], y[-1]

    def initial_state(self, p0, v0, t0: float = 0.0, xf0=None) -> np.ndarray:
        """Integrated state at t0: joints put on the reference for prescribed motion, force states initialised."""
        p0 = np.array(p0, dtype=float)
        v0 = np.array(v0, dtype=float)
        if self.prescribed:
            th, thd, _ = self.reference(t0)
            p0[7:] = th
            v0[6:] = thd
        if xf0 is None and self.forces is not None:
            xf0 = self.forces.initial_state(t0, p0, v0)
        return self.pack(p0, v0, xf0)

    # ------------------------------------------------------------ dynamics
    def evaluate(self, t: float, y) -> dict:
        """Everything the right-hand side computes at (t, y), for outputs.

        Returns
        -------
        dict with ``ydot`` (n_states,), ``vdot`` (nv,), ``tau`` (nv,) applied
        generalized force (base rows zero), ``Q`` (nv,) external generalized
        force, ``p`` and ``v`` (as used: normalised quaternion, prescribed
        joints substituted) and ``ref`` (θ_d, θ̇_d, θ̈_d).
        """
        y = np.asarray(y, dtype=float)
        nq, nv = self.nq, self.nv
        p = y[:nq].copy()
        v = y[nq:nq + nv].copy()
        xf = y[nq + nv:nq + nv + self.nf]
        pdot = position_derivative_stabilized(p, v, self.quaternion_gain)
        p[3:7] /= np.sqrt(p[3:7] @ p[3:7])
        ref = self._reference(t)
        if self.prescribed:
            p[7:] = ref[0]
            v[6:] = ref[1]
            pdot[7:] = ref[1]
        model = self.model
        M = model.mass_matrix(p)
        h = model.nonlinear_effects(p, v)
        if self.forces is not None:
            Q, xfdot = self.forces.generalized_force(t, p, v, xf)
            h = h - Q
        else:
            Q = np.zeros(nv)
            xfdot = np.zeros(0)
        tau, vdot = _kernels.control_solve(self._law, M, h, p[7:], v[6:], ref[0], ref[1], ref[2],
                                           self._kp, self._kd)
        ydot = np.concatenate([pdot, vdot, xfdot, [tau[6:] @ v[6:], Q @ v]])
        return {"ydot": ydot, "vdot": vdot, "tau": tau, "Q": Q, "p": p, "v": v, "xf": xf, "ref": ref}

    def rhs(self, t: float, y) -> np.ndarray:
        """Right-hand side ẏ = f(t, y) of the integrated state.

        With the numeric engine and a sinusoidal reference this is one compiled
        kernel (plus the force model's own kernel); otherwise it is
        :meth:`evaluate`. Both compute the same thing.
        """
        fast = self._fast
        if fast is None:
            return self.evaluate(t, y)["ydot"]
        y = np.asarray(y, dtype=float)
        if self._aero_data is not None:
            return _sim_kernels.flight_rhs(t, y, self.nq, self.nv, self.nf, *fast, self._aero_data)
        if self.forces is not None:
            nq, nv = self.nq, self.nv
            p = y[:nq].copy()
            p[3:7] /= np.sqrt(p[3:7] @ p[3:7])
            v = y[nq:nq + nv]
            if self.prescribed:
                th, thd, _ = _kernels.reference_eval(t, *self._ref_arrays)
                p[7:] = th
                v = v.copy()
                v[6:] = thd
            Q, xfdot = self.forces.generalized_force(t, p, v, y[nq + nv:nq + nv + self.nf])
        else:
            Q, xfdot = self._zero_q, self._zero_xf
        return _sim_kernels.mechanics_rhs(t, y, self.nq, self.nv, self.nf, *fast, Q, xfdot)

    # ------------------------------------------------------------ integration
    def run(self, y0, t_span, *, output_dt: float = 1e-3, rtol: float = 1e-9, atol: float = 1e-10,
            max_step: float | None = None, method: str = "DOP853", envelope: Envelope | None = Envelope(), progress: bool = False,
            record: bool = True, stop: Callable[[float, np.ndarray], float] | None = None) -> SimResult:
        """Integrate from ``y0`` over ``t_span``.

        Parameters
        ----------
        y0 : (n_states,) array_like
            Initial integrated state (see :meth:`initial_state`).
        t_span : (float, float) [s]
        output_dt : float [s]
            Spacing of the uniform output grid (dense output is sampled there); the
            final instant is always a sample, also when it is off the grid.
        rtol, atol : float
            Integrator tolerances.
        max_step : float [s], optional
            Largest step (default: a twentieth of the shortest reference period, or 0.01 s).
        envelope : Envelope or None
            Stop conditions; None disables them (non-finite states always stop).
        progress : bool
            Show a tqdm progress bar.
        record : bool
            Recompute torques, forces and accelerations at the output times.
        stop : callable, optional
            Extra terminal event g(t, y), positive while the run may go on; the
            run stops where it becomes zero or negative (located by root finding
            on the dense output). The envelope events work the same way.

        Returns
        -------
        SimResult
        """
        t0, tf = float(t_span[0]), float(t_span[1])
        if max_step is None:
            per = self.reference.period()
            max_step = 0.05 * per if per else 0.01
        y0 = np.asarray(y0, dtype=float)
        wall0 = _time.perf_counter()
        status, reason = "completed", f"reached t = {tf:g} s"

        rhs = self.rhs

        def fun(t, y):
            out = rhs(t, y)
            if not math.isfinite(out.sum()):  # one reduction: NaN or inf anywhere
                raise _NonFinite(f"non-finite state derivative at t = {t:.6g} s")
            return out

        events = self._events(envelope, stop)
        try:
            solver_cls = _METHODS[method]
        except KeyError:
            raise ValueError(f"method must be one of {sorted(_METHODS)}, got {method!r}") from None
        solver = solver_cls(fun, t0, y0, tf, rtol=rtol, atol=atol, max_step=max_step)
        n_out = int(np.floor((tf - t0) / output_dt + 1e-9)) + 1
        t_grid = t0 + output_dt * np.arange(n_out)
        ts = [t0]
        ys = [y0.copy()]
        k_next = 1
        bar = None
        if progress:
            from tqdm.auto import tqdm

            bar = tqdm(total=tf - t0, unit="s sim", desc="simulating", leave=False, disable=None,
                       bar_format="{l_bar}{bar}| {n:.2f}/{total:.2f} s [{elapsed}<{remaining}]")
        ev_prev = [g(t0, y0) for _, g in events]
        outside = [name for (name, _), a in zip(events, ev_prev) if a < 0.0]
        if outside:  # already outside the envelope: nothing to integrate
            status, reason = outside[0], f"{outside[0].replace('_', ' ')} at the start (t = {t0:.6g} s)"
            solver.status = "finished"
        try:
            while solver.status == "running":
                t_old = solver.t
                try:
                    msg = solver.step()
                except _NonFinite as exc:
                    status, reason = "non_finite", str(exc)
                    break
                if solver.status == "failed":
                    status, reason = "failed", f"integrator failed at t = {solver.t:.6g} s: {msg}"
                    break
                t_new = solver.t
                y_new = solver.y
                if not np.all(np.isfinite(y_new)):
                    status, reason = "non_finite", f"non-finite state at t = {t_new:.6g} s"
                    break
                sol = None
                t_end = t_new
                ev_now = [g(t_new, y_new) for _, g in events]
                hit = None
                for (name, g), a, b in zip(events, ev_prev, ev_now):
                    # an event fires where its function leaves the positive side
                    if (b < 0.0 and a >= 0.0) or (b == 0.0 and a > 0.0):
                        sol = sol or solver.dense_output()
                        if b == 0.0:
                            tc = t_new
                        elif a == 0.0:
                            tc = t_old
                        else:
                            tc = brentq(lambda s: g(s, sol(s)), t_old, t_new, xtol=1e-12)
                        if hit is None or tc < hit[0]:
                            hit = (tc, name)
                ev_prev = ev_now
                if hit is not None:
                    t_end, status = hit
                    reason = f"{status.replace('_', ' ')} at t = {t_end:.6g} s"
                if k_next < n_out and t_grid[k_next] <= t_end:
                    sol = sol or solver.dense_output()
                    k_stop = int(np.searchsorted(t_grid, t_end, side="right"))
                    for k in range(k_next, k_stop):
                        ts.append(t_grid[k])
                        ys.append(sol(t_grid[k]))
                    k_next = k_stop
                if hit is not None:
                    if ts[-1] < t_end:
                        ts.append(t_end)
                        ys.append(sol(t_end) if t_end < t_new else y_new.copy())
                    break
                if bar is not None:
                    bar.update(t_new - t_old)
        finally:
            if bar is not None:
                bar.close()
        if status == "completed" and ts[-1] < tf:  # the final instant, when it is off the output grid
            ts.append(tf)
            ys.append(solver.y.copy())
        wall = _time.perf_counter() - wall0
        t = np.array(ts)
        Y = np.array(ys)
        return SimResult.from_states(self, t, Y, status=status, reason=reason, wall_time=wall, record=record,
                                     nfev=solver.nfev)

    def _events(self, envelope, stop):
        events = []
        if envelope is not None:
            env = envelope
            nq = self.nq

            def altitude(t, y):
                return -y[2] - env.min_altitude

            def speed(t, y):
                return env.max_speed - math.sqrt(y[nq] ** 2 + y[nq + 1] ** 2 + y[nq + 2] ** 2)

            def pitch(t, y):
                w, x, yy, z = y[3], y[4], y[5], y[6]
                s = 2.0 * (x * z - w * yy) / (w * w + x * x + yy * yy + z * z)
                return env.max_pitch - abs(math.asin(min(1.0, max(-1.0, s))))

            def roll(t, y):
                w, x, yy, z = y[3], y[4], y[5], y[6]
                return env.max_roll - abs(math.atan2(2.0 * (yy * z + w * x), w * w - x * x - yy * yy + z * z))

            events += [("ground_contact", altitude), ("left_envelope_speed", speed),
                       ("left_envelope_pitch", pitch), ("left_envelope_roll", roll)]
        if stop is not None:
            events.append(("stop_condition", stop))
        return events


def simulate(model, reference: JointReference, controller, p0, v0, t_span, *, forces=None, **options) -> SimResult:
    """Build a :class:`Simulator` and run it from (p0, v0); ``options`` go to :meth:`Simulator.run`."""
    sim = Simulator(model, reference, controller, forces=forces)
    return sim.run(sim.initial_state(p0, v0, t_span[0]), t_span, **options)


def level_flight_state(model, *, airspeed: float, pitch: float = 0.0, altitude: float = 100.0,
                       heave: float = 0.0, pitch_rate: float = 0.0, theta=None, theta_dot=None):
    """Position and velocity states for wings-level flight along +x_I (north).

    Parameters
    ----------
    model : Model
    airspeed : float [m/s]
        Forward speed u (body x) if ``heave`` is 0; (u, w) body components otherwise.
    pitch : float [rad]
        Euler pitch Θ.
    altitude : float [m]
        h = −z.
    heave : float [m/s]
        Body-axis w.
    pitch_rate : float [rad/s]
        Body-axis q.
    theta, theta_dot : (n,) array_like, optional
        Joint angles and rates.

    Returns
    -------
    p : (nq,) ndarray
    v : (nv,) ndarray
    """
    from ..rotations import quat_from_euler

    p = np.zeros(model.nq)
    v = np.zeros(model.nv)
    p[2] = -altitude
    p[3:7] = quat_from_euler(0.0, pitch, 0.0)
    if theta is not None:
        p[7:] = theta
    v[0] = airspeed
    v[2] = heave
    v[4] = pitch_rate
    if theta_dot is not None:
        v[6:] = theta_dot
    return p, v
