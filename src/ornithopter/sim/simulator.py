"""Flight simulation: mechanical state, force-model states and controller as one ODE.

The integrated state is ``y = [p (nq), v (nv), x_f (force-model states), x_c (control-law states),
W_joint, W_ext]`` (:class:`ornithopter.layout.StateLayout`, :attr:`Simulator.layout`):
positions and velocities in the layout of docs/conventions.md, the states of the force
models (aerodynamic lag states, for instance), the control law's own states
(the adaptive law's parameter estimates; most laws have none), and two work
integrals — the work done by the joint torques and by the external
(aerodynamic) forces — carried as quadratures so that the power balance can be
checked to integrator accuracy.

Integration uses the adaptive Dormand–Prince 8(5,3) method over the whole span
(one solver, never restarted), with its dense output sampled on a uniform output
grid. Two backends compute it: ``"compiled"`` — the default whenever the
dynamics, the reference, the control law and every force model offer a compiled
kernel (:mod:`ornithopter.protocols`) — fuses them into one compiled
right-hand side driven by a compiled DOP853 (no Python per step or
evaluation); ``"scipy"`` runs :func:`scipy.integrate.solve_ivp` (any of its
methods; the envelope and any Python ``stop`` condition as terminal events,
the output grid as ``t_eval``) on that right-hand side called from Python, or
on the Python protocols when a part has no kernel. With DOP853 both take the
same steps to rounding. The quaternion is integrated as four free numbers; the
right-hand side always uses the normalised quaternion and adds the constraint-stabilising
term ``−λ (|η|² − 1) η`` (λ = ``quaternion_gain``) to η̇, which leaves unit
quaternions on the exact solution and pulls drift back to the unit sphere;
outputs are normalised.

A run stops early, with ``SimResult.status`` and ``SimResult.reason`` saying
why, when the state becomes non-finite, the fuselage reaches the ground
(altitude zero), or the state leaves the :class:`Envelope`.
"""

from __future__ import annotations

import math
import os
import time as _time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Callable, Iterable

import numpy as np
from scipy.integrate import BDF, DOP853, LSODA, RK45, Radau, solve_ivp

from ..dynamics.kinematic_equation import position_derivative_stabilized
from ..layout import ETA, P_ETA, P_Z, THETA, THETA_DOT, V_Q, V_THETA, V_U, V_V, V_W, StateLayout
from ..protocols import compiled_kernel_of, law_state_count
from . import _kernels as _fused
from ._context import FORCE_SLOTS, flight_context, remember_kernel_addresses
from .result import SimResult

# the kernels' compiled addresses, looked up once per kernel rather than on each call of the integrator
remember_kernel_addresses()

__all__ = ["Envelope", "Simulator", "simulate", "simulate_many", "level_flight_state"]

_METHODS = {"DOP853": DOP853, "RK45": RK45, "LSODA": LSODA, "Radau": Radau, "BDF": BDF}
#: Integration backends accepted by :meth:`Simulator.run`.
BACKENDS = ("compiled", "scipy")
#: Accepted steps per call of the compiled integrator between progress-bar updates.
_CHUNK_STEPS = 256
#: Output rows first allocated for a run sampled at the integrator's steps (``output_dt=None``; doubled as needed).
_STEP_ROWS = 1024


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


def _guarded_solver(base, bar):
    """``base`` (a SciPy ``OdeSolver``) whose step fails on a non-finite derivative and moves ``bar``.

    A non-finite derivative ends the step as a solver failure whose message
    says where, so :func:`scipy.integrate.solve_ivp` returns what it has
    integrated so far; any failure message starts with its instant.
    """

    class Guarded(base):
        def _step_impl(self):
            t_old = self.t
            try:
                ok, message = super()._step_impl()
            except _NonFinite as exc:
                return False, str(exc)
            if not ok:
                return False, f"integrator failed at t = {self.t:.6g} s: {message}"
            if bar is not None:
                bar.update(self.t - t_old)
            return ok, message

    Guarded.__name__ = base.__name__
    return Guarded


def _terminal_event(name, g):
    """``g`` as a terminal :func:`~scipy.integrate.solve_ivp` event named ``name``: fires where g leaves g > 0."""

    def event(t, y):
        return g(t, y)

    event.terminal, event.direction, event.__name__ = True, -1.0, name
    return event


class Simulator:
    """One flight simulation setup: model, joint reference, control law and force models.

    Parameters
    ----------
    model : Dynamics
        Equations of motion (gravity is part of the model), e.g. :class:`ornithopter.Model`.
    reference : Reference
        Joint trajectories θ_d(t), e.g. :class:`~ornithopter.control.JointReference`.
    controller : ControlLaw
        Joint control law (see :mod:`ornithopter.control.laws`, or your own
        object with ``prescribed`` and ``torque``); a law with states of its own
        (``n_states`` > 0, :class:`~ornithopter.protocols.ControlLaw`) has them
        integrated in ``x_c``.
    forces : ForceModel or sequence of ForceModel, optional
        External force models (aerodynamics, user forces); their states are
        stacked in order in ``x_f`` and their generalized forces summed.
    quaternion_gain : float [1/s]
        Constraint-stabilisation gain λ for the quaternion.

    Attributes
    ----------
    layout : StateLayout
        The layout of y: ``n_force`` = :attr:`nf` force-model states, ``n_law`` control-law states.
    nq, nv, n, nf, n_law : int
        Lengths of p and v, joints, force-model states, control-law states.

    Notes
    -----
    When the model has a packed tree (numeric engine), the reference, the
    law and every force model offer compiled kernels and there are at most
    three force models (and the law has no states of its own: the compiled
    law signature carries none), the right-hand side is one compiled function
    (:attr:`compiled` is True); otherwise it is evaluated from Python
    through the protocols of :mod:`ornithopter.protocols`, and
    :attr:`why_not_compiled` says why.
    """

    def __init__(self, model, reference, controller, *, forces=None, quaternion_gain: float = 10.0):
        if reference.n != model.n:
            raise ValueError(f"reference has {reference.n} joints, the model {model.n}")
        self.model = model
        self.reference = reference
        self.controller = controller
        if forces is None:
            force_list = ()
        elif isinstance(forces, (list, tuple)):
            force_list = tuple(forces)
        else:
            force_list = (forces,)
        self.force_models = force_list
        self.quaternion_gain = float(quaternion_gain)
        self.nq, self.nv, self.n = model.nq, model.nv, model.n
        sizes = [int(f.n_states) for f in force_list]
        self._force_slices = []
        o = 0
        for k in sizes:
            self._force_slices.append((o, k))
            o += k
        self.nf = o
        self.n_law = law_state_count(controller)
        vehicle = getattr(model, "vehicle", None)
        joints = tuple(vehicle.joint_names) if vehicle is not None else model.n
        self.layout = StateLayout(joints, n_force=self.nf, n_law=self.n_law)
        self.prescribed = bool(getattr(controller, "prescribed", False))
        self._kernels, self.why_not_compiled = self._collect_kernels()
        self._rhs = None

    def _collect_kernels(self):
        packed = getattr(self.model, "packed", None)
        if packed is None:
            return None, "the model has no packed tree (symbolic engine)"
        ref = compiled_kernel_of(self.reference)
        if ref is None:
            return None, "the joint reference has no compiled kernel (Python trajectory functions)"
        if self.n_law:
            return None, (f"the control law {type(self.controller).__name__} has states of its own "
                          "(the compiled law signature carries none)")
        law = compiled_kernel_of(self.controller, self.n)
        if law is None:
            return None, f"the control law {type(self.controller).__name__} has no compiled kernel"
        forces = []
        for f in self.force_models:
            ck = compiled_kernel_of(f)
            if ck is None:
                return None, f"the force model {type(f).__name__} has no compiled kernel"
            forces.append(ck)
        if len(forces) > FORCE_SLOTS:
            return None, f"more than {FORCE_SLOTS} force models"
        return (packed, ref, law, forces), None

    @property
    def compiled(self) -> bool:
        """bool: the right-hand side is one compiled function (the ``"compiled"`` backend is available)."""
        return self._kernels is not None

    def _reference_rows(self, t) -> np.ndarray:
        th, thd, thdd = self.reference(t)
        return np.array([th, thd, thdd], dtype=float).reshape(3, self.n)

    # ------------------------------------------------------------ state tools
    @property
    def n_states(self) -> int:
        """int: length of the integrated state y (:attr:`layout`)."""
        return self.layout.n_states

    def pack(self, p, v, xf=None, xc=None) -> np.ndarray:
        """Integrated state y (n_states,) from p (nq,), v (nv,), force-model states ``xf`` (nf,) and
        control-law states ``xc`` (n_law,); missing states and the work integrals start at zero."""
        return self.layout.pack(np.asarray(p, float), np.asarray(v, float),
                                None if xf is None else np.asarray(xf, dtype=float),
                                xc=None if xc is None else np.asarray(xc, dtype=float))

    def unpack(self, y):
        """Split y into (p, v, x_f, x_c, W_joint, W_ext) (views of y; the works are floats for one state)."""
        p, v, xf, xc, _ = self.layout.split(y)
        lay = self.layout
        return p, v, xf, xc, y[..., lay.work_joint], y[..., lay.work_external]

    def initial_state(self, p0, v0, t0: float = 0.0, xf0=None, xc0=None) -> np.ndarray:
        """Integrated state at t0: joints put on the reference for prescribed motion, force-model and
        control-law states initialised (their ``initial_state``) unless given."""
        p0 = np.array(p0, dtype=float)
        v0 = np.array(v0, dtype=float)
        if self.prescribed:
            th, thd, _ = self.reference(t0)
            p0[THETA] = th
            v0[THETA_DOT] = thd
        if xf0 is None and self.force_models:
            xf0 = np.concatenate([np.asarray(f.initial_state(t0, p0, v0), dtype=float).reshape(-1)
                                  for f in self.force_models])
        if xc0 is None and self.n_law:
            xc0 = np.asarray(self.controller.initial_state(t0, p0, v0), dtype=float).reshape(-1)
        return self.pack(p0, v0, xf0, xc0)

    # ------------------------------------------------------------ dynamics
    def evaluate(self, t: float, y) -> dict:
        """Everything the right-hand side computes at (t, y), through the Python protocols.

        Returns
        -------
        dict with ``ydot`` (n_states,), ``vdot`` (nv,), ``tau`` (nv,) applied
        generalized force (base rows zero), ``Q`` (nv,) external generalized
        force, ``p`` and ``v`` (as used: normalised quaternion, prescribed
        joints substituted), ``xf``, ``xc`` (the force-model and control-law
        states) and ``ref`` (θ_d, θ̇_d, θ̈_d).
        """
        y = np.asarray(y, dtype=float)
        lay = self.layout
        p = y[lay.p].copy()
        v = y[lay.v].copy()
        xf = y[lay.force]
        xc = y[lay.law]
        pdot = position_derivative_stabilized(p, v, self.quaternion_gain)
        p[ETA] /= np.sqrt(p[ETA] @ p[ETA])
        ref = self._reference_rows(t)
        if self.prescribed:
            p[THETA] = ref[0]
            v[THETA_DOT] = ref[1]
            pdot[THETA] = ref[1]
        model = self.model
        M = model.mass_matrix(p)
        h = np.array(model.nonlinear_effects(p, v), dtype=float)
        Q = np.zeros(self.nv)
        xfdot = np.zeros(self.nf)
        for f, (o, k) in zip(self.force_models, self._force_slices):
            Qf, xd = f.generalized_force(t, p, v, np.ascontiguousarray(xf[o:o + k]))
            Q += Qf
            xfdot[o:o + k] = xd
        h -= Q
        if self.n_law:
            tau, xcdot = self.controller.torque_and_rates(t, p, v, ref, M, h, np.ascontiguousarray(xc))
            tau = np.asarray(tau, dtype=float)
            xcdot = np.asarray(xcdot, dtype=float).reshape(-1)
        else:
            tau = np.asarray(self.controller.torque(t, p, v, ref, M, h), dtype=float)
            xcdot = np.zeros(0)
        vdot = np.linalg.solve(M, tau - h)
        ydot = np.concatenate([pdot, vdot, xfdot, xcdot, [tau[V_THETA:] @ v[V_THETA:], Q @ v]])
        return {"ydot": ydot, "vdot": vdot, "tau": tau, "Q": Q, "p": p, "v": v, "xf": xf, "xc": xc,
                "ref": (ref[0], ref[1], ref[2])}

    def record(self, t, Y, *, full: bool = True) -> dict:
        """What the right-hand side computes at many samples, as arrays (the outputs of a run).

        Parameters
        ----------
        t : (N,) array_like [s]
        Y : (N, n_states) array_like
            Integrated states.
        full : bool
            Also evaluate accelerations, applied and external forces (False:
            only states, reference and energies; ``vdot``, ``tau``, ``Q`` NaN).

        Returns
        -------
        dict with ``vdot``, ``tau``, ``Q`` (N, nv), ``p`` (N, nq) and ``v`` (N, nv) as used
        (normalised quaternion, prescribed joints substituted), ``ref`` (N, 3, n), and
        ``kinetic_energy``, ``potential_energy`` (N,) [J].
        """
        t = np.ascontiguousarray(t, dtype=float)
        Y = np.ascontiguousarray(Y, dtype=float)
        N = t.size
        out = {k: np.full((N, self.nv), np.nan) for k in ("vdot", "tau", "Q")}
        out["v"] = np.empty((N, self.nv))
        out["p"] = np.empty((N, self.nq))
        out["ref"] = np.empty((N, 3, self.n))
        out["kinetic_energy"] = np.empty(N)
        out["potential_energy"] = np.empty(N)
        if self._kernels is not None:
            _fused.record(t, Y, self._context(), bool(full), out["vdot"], out["tau"], out["Q"], out["p"], out["v"],
                          out["ref"], out["kinetic_energy"], out["potential_energy"])
            return out
        model = self.model
        for k in range(N):
            if full:
                ev = self.evaluate(t[k], Y[k])
                for key in ("vdot", "tau", "Q", "p", "v"):
                    out[key][k] = ev[key]
                out["ref"][k] = ev["ref"]
            else:
                p = Y[k, self.layout.p].copy()
                p[ETA] /= np.linalg.norm(p[ETA])
                v = Y[k, self.layout.v].copy()
                ref = self._reference_rows(t[k])
                if self.prescribed:
                    p[THETA], v[THETA_DOT] = ref[0], ref[1]
                out["p"][k], out["v"][k], out["ref"][k] = p, v, ref
            out["kinetic_energy"][k] = model.kinetic_energy(out["p"][k], out["v"][k])
            out["potential_energy"][k] = model.potential_energy(out["p"][k])
        return out

    def _context(self) -> tuple:
        """The compiled right-hand side's context (:func:`~ornithopter.sim._context.flight_context`, fresh
        workspace) as the plain tuple the compiled functions take."""
        packed, ref, law, forces = self._kernels
        return tuple(flight_context(self.layout, packed, gravity=float(self.model.gravity),
                                    quaternion_gain=self.quaternion_gain, prescribed=self.prescribed, reference=ref,
                                    law=law, forces=forces, force_slices=self._force_slices,
                                    no_force=_fused.no_force))

    def rhs(self, t: float, y) -> np.ndarray:
        """Right-hand side ẏ = f(t, y) of the integrated state.

        The compiled right-hand side when :attr:`compiled`, otherwise
        :meth:`evaluate`; both compute the same thing.
        """
        if self._kernels is None:
            return self.evaluate(t, y)["ydot"]
        if self._rhs is None:  # bound once: its workspace serves the calls of this method
            self._rhs = self._python_rhs()
        return self._rhs(t, y)

    def rhs_function(self):
        """A callable ``f(t, y) -> ẏ`` bound once, for many evaluations (linearization, users' own solvers).

        The same function as :meth:`rhs` without its per-call binding cost
        (about 10 µs per call for the paper's case when :attr:`compiled`).
        """
        return self._python_rhs()

    def _python_rhs(self):
        """ẏ(t, y) from Python: the compiled right-hand side bound to a fresh context, or :meth:`evaluate`."""
        if self._kernels is None:
            evaluate = self.evaluate
            return lambda t, y: evaluate(t, y)["ydot"]
        bound, arrays = _fused.bind_rhs(self._context())
        ny = self.n_states

        def rhs(t, y):
            dy = np.empty(ny)
            bound(float(t), np.ascontiguousarray(y, dtype=float), dy, *arrays)
            return dy

        return rhs

    def time_rhs(self, t: float, y, *, number: int = 20000) -> float:
        """Seconds per evaluation of the compiled right-hand side, timed in a compiled loop.

        Parameters
        ----------
        t : float [s]
        y : (n_states,) array_like
        number : int
            Evaluations timed (after one warm-up call).
        """
        if self._kernels is None:
            raise ValueError(f"no compiled right-hand side: {self.why_not_compiled}")
        y = np.ascontiguousarray(y, dtype=float)
        dy = np.empty(y.size)
        ctx = self._context()
        repeat = _fused.entry_point(_fused.repeat_rhs)
        repeat(float(t), y, dy, ctx, 1)
        t0 = _time.perf_counter()
        repeat(float(t), y, dy, ctx, int(number))
        return (_time.perf_counter() - t0) / int(number)

    def stepper(self, y0, t0: float = 0.0, *, rtol: float = 1e-9, atol: float = 1e-10, max_step: float | None = None,
                envelope: Envelope | None = Envelope()):
        """A compiled integration from ``y0`` at ``t0`` that advances in pieces (:class:`~ornithopter.sim.stepper.Stepper`).

        Options as :meth:`run` (``max_step`` default the same); needs :attr:`compiled`.
        """
        if self._kernels is None:
            raise ValueError(f"no compiled right-hand side: {self.why_not_compiled}")
        from .stepper import Stepper

        if max_step is None:
            per = self.reference.period()
            max_step = 0.05 * per if per else 0.01
        return Stepper(self, self._context(), y0, t0, rtol=rtol, atol=atol, max_step=max_step, envelope=envelope)

    # ------------------------------------------------------------ integration
    def run(self, y0, t_span, *, output_dt: float | None = 1e-3, rtol: float = 1e-9, atol: float = 1e-10,
            max_step: float | None = None, method: str = "DOP853", envelope: Envelope | None = Envelope(),
            progress: bool = False, record: bool = True, stop: Callable[[float, np.ndarray], float] | None = None,
            backend: str | None = None) -> SimResult:
        """Integrate from ``y0`` over ``t_span``.

        Parameters
        ----------
        y0 : (n_states,) array_like
            Initial integrated state (see :meth:`initial_state`).
        t_span : (float, float) [s]
        output_dt : float [s] or None
            Spacing of the output grid ``t0 + k output_dt`` (dense output is sampled there); the
            final instant is always a sample, also when it is off the grid. None: a sample at the
            start and at the end of every step the integrator takes, and no dense output (3 of
            DOP853's 15 evaluations a step saved where every step holds a grid instant; the same
            steps and final state as with a grid).
        rtol, atol : float
            Integrator tolerances.
        max_step : float [s], optional
            Largest step (default: a twentieth of the shortest reference period, or 0.01 s).
        method : str
            ``DOP853`` (both backends) or, with the SciPy backend, ``RK45``,
            ``LSODA``, ``Radau``, ``BDF``.
        envelope : Envelope or None
            Stop conditions; None disables them (non-finite states always stop).
        progress : bool
            Show a tqdm progress bar.
        record : bool
            Recompute torques, forces and accelerations at the output times.
        stop : callable, optional
            Extra terminal event g(t, y), positive while the run may go on; the
            run stops where it becomes zero or negative (located by root finding
            on the dense output). A Python event needs the SciPy backend.
        backend : {"compiled", "scipy"}, optional
            Default: ``"compiled"`` when :attr:`compiled`, the method is DOP853
            and there is no ``stop``; otherwise ``"scipy"``.

        Returns
        -------
        SimResult
        """
        if method not in _METHODS:
            raise ValueError(f"method must be one of {sorted(_METHODS)}, got {method!r}")
        if backend is None:
            backend = "compiled" if (self.compiled and method == "DOP853" and stop is None) else "scipy"
        elif backend not in BACKENDS:
            raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
        elif backend == "compiled":
            if not self.compiled:
                raise ValueError(f"the compiled backend is not available: {self.why_not_compiled}")
            if method != "DOP853":
                raise ValueError(f"the compiled backend integrates with DOP853 only, got method {method!r}")
            if stop is not None:
                raise ValueError("the compiled backend takes no Python stop event: use backend='scipy'")
        t0, tf = float(t_span[0]), float(t_span[1])
        if max_step is None:
            per = self.reference.period()
            max_step = 0.05 * per if per else 0.01
        y0 = np.array(y0, dtype=float)
        if output_dt is None:  # at the integrator's own steps
            t_grid = np.empty(0)
        else:
            n_out = int(np.floor((tf - t0) / output_dt + 1e-9)) + 1
            t_grid = t0 + output_dt * np.arange(n_out)
        bar = None
        if progress:
            from tqdm.auto import tqdm

            bar = tqdm(total=tf - t0, unit="s sim", desc="simulating", leave=False, disable=None,
                       bar_format="{l_bar}{bar}| {n:.2f}/{total:.2f} s [{elapsed}<{remaining}]")
        try:
            runner = self._run_compiled if backend == "compiled" else self._run_scipy
            t, Y, status, reason, wall, nfev = runner(y0, t0, tf, t_grid, rtol, atol, max_step, method, envelope,
                                                     stop, bar)
        finally:
            if bar is not None:
                bar.close()
        return SimResult.from_states(self, t, Y, status=status, reason=reason, wall_time=wall, record=record,
                                     nfev=nfev)

    def _run_compiled(self, y0, t0, tf, t_grid, rtol, atol, max_step, method, envelope, stop, bar):
        ny = y0.size
        ctx = self._context()
        n_grid = t_grid.size
        rows = n_grid if n_grid else _STEP_ROWS
        Yout = np.empty((rows + 2, ny))
        Tout = np.empty(rows + 2)
        Tout[0], Yout[0] = t0, y0
        env = _fused.envelope_array(envelope)
        wall0 = _time.perf_counter()
        outside = self._outside_at_start(envelope, t0, y0)
        if outside is not None:
            return Tout[:1].copy(), Yout[:1].copy(), *outside, _time.perf_counter() - wall0, 0
        y = y0.copy()
        f = np.empty(ny)
        st = np.zeros(8)  # integrator state (slots _fused.ST_*): one sample (t0) written, the next is the grid's second
        st[_fused.ST_T] = t0
        st[_fused.ST_NEXT] = 1.0
        st[_fused.ST_WRITTEN] = 1.0
        st[_fused.ST_STATUS] = _fused.RUNNING
        scratch = (np.zeros((16, ny)), np.zeros((7, ny)), np.zeros(ny), np.zeros(ny), np.zeros(ny), np.zeros(4),
                   np.zeros(4))
        chunk = _CHUNK_STEPS if bar is not None else 1 << 62
        t_last = t0
        integrate = _fused.entry_point(_fused.integrate)
        while st[_fused.ST_STATUS] == _fused.RUNNING:
            if not n_grid:  # a row a step: room for the chunk's steps, an event's row and the final one
                k = int(st[_fused.ST_WRITTEN])
                if Tout.size - k < 64:
                    Yout = np.concatenate([Yout, np.empty((Tout.size, ny))])
                    Tout = np.concatenate([Tout, np.empty(Tout.size)])
                chunk = min(_CHUNK_STEPS if bar is not None else 1 << 62, Tout.size - k - 2)
            integrate(ctx, tf, y, f, st, float(rtol), float(atol), float(max_step), t_grid, Yout, Tout, env, chunk,
                      *scratch)
            if bar is not None:
                bar.update(st[_fused.ST_T] - t_last)
                t_last = st[_fused.ST_T]
        wall = _time.perf_counter() - wall0
        code = int(st[_fused.ST_STATUS])
        k = int(st[_fused.ST_WRITTEN])
        t_now = st[_fused.ST_T]
        name = _fused.STATUS_NAMES[code]
        if code == _fused.COMPLETED:
            if Tout[k - 1] < tf:
                Tout[k], Yout[k] = tf, y
                k += 1
            reason = f"reached t = {tf:g} s"
        elif code == _fused.NON_FINITE:
            reason = f"non-finite state derivative at t = {t_now:.6g} s"
        elif code == _fused.FAILED:
            reason = f"integrator failed at t = {t_now:.6g} s: required step size is less than spacing between numbers."
        else:
            reason = f"{name.replace('_', ' ')} at t = {Tout[k - 1]:.6g} s"
        return Tout[:k].copy(), Yout[:k].copy(), name, reason, wall, int(st[_fused.ST_NFEV])

    def _outside_at_start(self, envelope, t0, y0):
        events = self._events(envelope, None)
        outside = [name for name, g in events if g(t0, y0) < 0.0]
        if outside:
            return outside[0], f"{outside[0].replace('_', ' ')} at the start (t = {t0:.6g} s)"
        return None

    def _run_scipy(self, y0, t0, tf, t_grid, rtol, atol, max_step, method, envelope, stop, bar):
        wall0 = _time.perf_counter()
        outside = self._outside_at_start(envelope, t0, y0)
        if outside is not None:  # already outside the envelope: nothing to integrate
            return np.array([t0]), y0[None].copy(), *outside, _time.perf_counter() - wall0, 0
        if not np.isfinite(y0).all():
            return (np.array([t0]), y0[None].copy(), "non_finite", f"non-finite state at t = {t0:.6g} s",
                    _time.perf_counter() - wall0, 0)
        rhs = self._python_rhs()
        nfev = [0]

        def fun(t, y):
            nfev[0] += 1
            out = rhs(t, y)
            if not math.isfinite(out.sum()):  # one reduction: NaN or inf anywhere
                raise _NonFinite(f"non-finite state derivative at t = {t:.6g} s")
            return out

        events = [_terminal_event(name, g) for name, g in self._events(envelope, stop)]
        if t_grid.size:
            t_eval = t_grid[t_grid <= tf]
            if t_eval[-1] < tf:  # the final instant, when it is off the output grid
                t_eval = np.append(t_eval, tf)
        else:  # at the solver's own steps
            t_eval = None
        try:
            sol = solve_ivp(fun, (t0, tf), y0, method=_guarded_solver(_METHODS[method], bar), t_eval=t_eval,
                            events=events or None, rtol=rtol, atol=atol, max_step=max_step)
        except _NonFinite as exc:  # before the first step (its initial derivative or step size)
            return np.array([t0]), y0[None].copy(), "non_finite", str(exc), _time.perf_counter() - wall0, nfev[0]
        if np.size(sol.t) == 0:  # failed in the first step
            t, Y = np.array([t0]), y0[None].copy()
        else:
            t, Y = sol.t, sol.y.T
        if sol.status == 1:  # a terminal event: the earliest one stops the run
            k = min((k for k, te in enumerate(sol.t_events) if te.size), key=lambda k: sol.t_events[k][0])
            status = events[k].__name__
            t_end = sol.t_events[k][0]
            reason = f"{status.replace('_', ' ')} at t = {t_end:.6g} s"
            if t[-1] < t_end:
                t, Y = np.append(t, t_end), np.vstack([Y, sol.y_events[k][:1]])
        elif sol.status == -1:
            status = "non_finite" if sol.message.startswith("non-finite") else "failed"
            reason = sol.message
        else:
            status, reason = "completed", f"reached t = {tf:g} s"
        return t, Y, status, reason, _time.perf_counter() - wall0, nfev[0]

    def _events(self, envelope, stop):
        events = []
        if envelope is not None:
            env = envelope
            nq = self.nq
            iu, iv, iw = nq + V_U, nq + V_V, nq + V_W

            def altitude(t, y):
                return -y[P_Z] - env.min_altitude

            def speed(t, y):
                return env.max_speed - math.sqrt(y[iu] ** 2 + y[iv] ** 2 + y[iw] ** 2)

            def pitch(t, y):
                w, x, yy, z = y[P_ETA], y[P_ETA + 1], y[P_ETA + 2], y[P_ETA + 3]
                s = 2.0 * (x * z - w * yy) / (w * w + x * x + yy * yy + z * z)
                return env.max_pitch - abs(math.asin(min(1.0, max(-1.0, s))))

            def roll(t, y):
                w, x, yy, z = y[P_ETA], y[P_ETA + 1], y[P_ETA + 2], y[P_ETA + 3]
                return env.max_roll - abs(math.atan2(2.0 * (yy * z + w * x), w * w - x * x - yy * yy + z * z))

            events += [("ground_contact", altitude), ("left_envelope_speed", speed),
                       ("left_envelope_pitch", pitch), ("left_envelope_roll", roll)]
        if stop is not None:
            events.append(("stop_condition", stop))
        return events


def simulate(model, reference, controller, p0, v0, t_span, *, forces=None, **options) -> SimResult:
    """Build a :class:`Simulator` and run it from (p0, v0); ``options`` go to :meth:`Simulator.run`."""
    sim = Simulator(model, reference, controller, forces=forces)
    return sim.run(sim.initial_state(p0, v0, t_span[0]), t_span, **options)


def simulate_many(flights: Iterable[tuple], *, workers: int | None = None, **options) -> list[SimResult]:
    """Run many flights on all cores; results in input order, each equal to its single run.

    Parameters
    ----------
    flights : iterable of (Simulator, y0, t_span) or (Simulator, y0, t_span, dict)
        One entry per flight: the simulator, its initial integrated state
        (:meth:`Simulator.initial_state`), the time span, and optionally
        options of :meth:`Simulator.run` for that flight alone (they update
        ``options``).
    workers : int, optional
        Threads (default: the machine's cores, ``os.cpu_count()``). The
        compiled integrator releases the GIL, so flights on the compiled
        backend run truly in parallel; flights on the SciPy backend run, but
        share the interpreter.
    **options
        Options of :meth:`Simulator.run` common to all flights (``progress``
        is not allowed).

    Returns
    -------
    list of SimResult
        ``results[k]`` is the flight ``flights[k]``.
    """
    if options.get("progress"):
        raise ValueError("simulate_many shows no progress bars; leave progress unset")
    jobs = []
    for k, job in enumerate(flights):
        if not isinstance(job, (tuple, list)) or len(job) not in (3, 4) or not isinstance(job[0], Simulator):
            raise ValueError(f"flight {k} must be (Simulator, y0, t_span) or (Simulator, y0, t_span, options)")
        extra = dict(job[3]) if len(job) == 4 else {}
        jobs.append((job[0], job[1], job[2], {**options, **extra}))
    if workers is None:
        workers = os.cpu_count() or 1
    workers = max(1, min(int(workers), len(jobs) or 1))
    if workers == 1:
        return [sim.run(y0, span, **opts) for sim, y0, span, opts in jobs]
    with ThreadPoolExecutor(max_workers=workers) as pool:
        return list(pool.map(lambda job: job[0].run(job[1], job[2], **job[3]), jobs))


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
    p = np.zeros(model.nq)
    v = np.zeros(model.nv)
    p[P_Z] = -altitude
    # the pitch-only quaternion qy(Θ) of rotations.quat_from_euler(0, Θ, 0), written out: the trim
    # builds its states here once per residual, and it is exact
    p[ETA] = math.cos(0.5 * pitch), 0.0, math.sin(0.5 * pitch), 0.0
    if theta is not None:
        p[THETA] = theta
    v[V_U] = airspeed
    v[V_W] = heave
    v[V_Q] = pitch_rate
    if theta_dot is not None:
        v[THETA_DOT] = theta_dot
    return p, v
