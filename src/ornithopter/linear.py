"""Linear models about the trimmed flapping orbit, their python-control export, and the autopilot's design.

About the trimmed orbit x*(t) (period T = 1/f) of a scenario flown with
partial feedback linearization, in the flight state

    x = [u, v, w, p, q, r, Φ, Θ, θ (n), θ̇ (n), Ψ, h]          (2n + 10; 18 for the Slow Hawk)

(body velocities [m/s, rad/s], 3-2-1 Euler roll and pitch [rad], joint angles
and rates, heading [rad], altitude [m]; north and east positions are cyclic
and left out) and inputs δu (tail pitch and roll commands [rad], stroke
amplitude and bias [rad], stroke frequency [Hz]; see
:mod:`ornithopter.control.autopilot` for how each acts), the linear
time-periodic (LTP) model is

    δẋ = A(t) δx + B(t) δu,        A = ∂f/∂x,  B = ∂f/∂u along x*(t).

:func:`linearize` flies the orbit once (compiled DOP853, rtol 1e-12), takes
A and B by central differences of the compiled right-hand side (step 1e-6) on
a grid of 2N points per period, and integrates the variational equations
Φ̇ = A Φ, Γ̇ = A Γ + B by classical Runge–Kutta with N steps (midpoints on the
half grid; N = 512 by default), so Φ(T) is the
monodromy matrix — its first 16 rows and columns are the trim's Floquet
states [u, v, w, p, q, r, Φ, Θ, θ, θ̇] and its eigenvalues the trim's
Floquet multipliers, plus 1 twice for the neutral heading and altitude — and
Γ(T) the once-per-flap input map of inputs held over a flap. A and B are also
tabulated at N phases; :meth:`PeriodicModel.lti` is the cycle average
(Ā, B̄), :meth:`PeriodicModel.sampled` the model frozen at chosen phases,
both as ``control.StateSpace`` with named states, inputs and outputs, and
:func:`nonlinear_system` wraps the full nonlinear flight as a
``control.NonlinearIOSystem``.

The cycle average is not a stability model of the orbit: on the paper's orbit
every eigenvalue of Ā has real part ≤ 0 while the Floquet multipliers are
−1.62 and 1.18, and an LQR designed on (Ā, B̄) destabilises the orbit (largest
closed-loop multiplier of the LTP model 2.03). :meth:`PeriodicModel.lti` warns
(:class:`StabilityMismatchWarning`) when its stability disagrees with the
multipliers. :func:`design_autopilot` designs the periodic LQR autopilot on the
LTP model and :func:`closed_loop_monodromy` checks it on the nonlinear
simulator.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import solve_ivp

from .control.inputs import DEFAULT_AUTOPILOT_INPUTS, INPUTS
from .control.autopilot import Autopilot, Commands, discrete_lqr, flight_state, flight_state_names, periodic_lqr
from .errors import InputError
from .scenario import parameters as registry
from .layout import P_Z, THETA, THETA_DOT, TWIST, V_P, V_Q, V_R, V_THETA, X_PITCH, X_ROLL, FlightChart
from .orbits import FloquetResult, floquet
from .sim import Simulator, simulate_many

__all__ = ["PeriodicModel", "linearize", "design_autopilot"]

#: Finite-difference step of A and B.
STEP = 1e-6

#: Growth per period below which a mode counts as neutral when stability verdicts are compared (|μ| ≤ 1 + tol).
STABILITY_TOL = 1e-6


class StabilityMismatchWarning(UserWarning):
    """The cycle-averaged (LTI) model's stability disagrees with the Floquet multipliers of its orbit.

    Averaging A(t) over a flap keeps the mean coupling and drops the
    parametric (periodic) part, which is what destabilises the paper's orbit;
    design on the periodic model (:func:`design_autopilot`) instead.
    """


def _stability_mismatch(eigenvalues, multipliers, period: float, tol: float = STABILITY_TOL) -> str | None:
    """Why the averaged model's stability disagrees with the orbit's multipliers, or None when they agree.

    A mode is unstable when it grows by more than ``tol`` per period: an
    eigenvalue λ of Ā when Re λ > log(1 + tol) / T, a multiplier μ when |μ| > 1 + tol
    (so the neutral heading and altitude, λ = 0 and μ = 1, are neutral in both).
    """
    lam = np.asarray(eigenvalues, dtype=complex)
    mu = np.asarray(multipliers, dtype=complex)
    rate, growth = float(np.max(lam.real)), float(np.max(np.abs(mu)))
    lti_unstable = rate > math.log1p(tol) / period
    orbit_unstable = growth > 1.0 + tol
    if lti_unstable == orbit_unstable:
        return None
    say = lambda bad: "unstable" if bad else "not unstable"  # noqa: E731
    return (f"the cycle-averaged model is {say(lti_unstable)} (largest eigenvalue real part {rate:.4g} 1/s) but "
            f"the orbit is {say(orbit_unstable)} (largest Floquet multiplier modulus {growth:.4g}): its "
            "stability is not the orbit's; design on the periodic model (linear.design_autopilot)")


def _resolve_inputs(setup, names):
    vehicle = setup.vehicle
    joints = list(vehicle.joint_names)
    stroke = set(vehicle.stroke.joints) if vehicle.stroke is not None else set()
    out = []
    for name in names:
        if name.startswith("joint:"):
            kind, joint = "joint", name[len("joint:"):]
        elif name in INPUTS:
            kind, joint = INPUTS[name]
        else:
            raise InputError("linear.inputs", name, f"unknown input (use one of {', '.join(INPUTS)} or joint:<name>)")
        if kind == "joint":
            if joint not in joints:
                raise InputError("linear.inputs", name, f"the vehicle has no joint {joint!r}")
            if joint in stroke:
                raise InputError("linear.inputs", name, "a stroke joint is commanded through the stroke inputs")
            out.append((kind, joints.index(joint)))
        else:
            if not stroke:
                raise InputError("linear.inputs", name, "the vehicle has no [stroke]")
            out.append((kind, 0))
    return tuple(out)


def _check_setup(setup):
    sc = setup.scenario
    if sc.law != "partial_feedback_linearization":
        raise InputError("control.law", sc.law, "the linear models and the autopilot are built on "
                         "partial_feedback_linearization (the exact joint-tracking law)")
    if setup.aero is not None and setup.aero.n_states:
        raise InputError("aero.model", sc.aero_model, "the linear models need a force model without lag states "
                         "(quasi_steady or none)")


def make_autopilot(setup, inputs, period, *, orbit=None, gains=None, u0=None, feedback=False, limits=None,
         commands=None, input_names=()):
    """An :class:`~ornithopter.control.autopilot.Autopilot` of the setup: open loop (the orbit's inputs ``u0``
    held, no feedback) unless gains are given.

    Parameters
    ----------
    setup : FlightSetup
    inputs : sequence
        The input specification (as ``PeriodicModel.input_spec``).
    period : float [s]
        Flap period.
    """
    n = setup.model.n
    nx = FlightChart(n).size
    nu = len(inputs)
    kp, kd = setup.scenario.gains
    vehicle = setup.vehicle
    stroke = np.array([j in (vehicle.stroke.joints if vehicle.stroke else ()) for j in vehicle.joint_names])
    sc = setup.scenario
    amp = registry.get(sc, "stroke.amplitude")  # the setup's scenario holds its parameter values
    bias = registry.get(sc, "stroke.bias")
    orbit = np.zeros((1, nx)) if orbit is None else orbit
    gains = np.zeros((orbit.shape[0], nu, nx)) if gains is None else gains
    return Autopilot(inputs=inputs, period=period, orbit=orbit, gains=gains, kp=kp, kd=kd, stroke=stroke,
                     amplitude=amp, bias=bias, frequency=float(sc.frequency), u0=u0, limits=limits,
                     commands=commands or Commands(), feedback=feedback, input_names=tuple(input_names),
                     state_names=flight_state_names(vehicle.joint_names))


class _Chart:
    """The flight dynamics in the flight chart x (:class:`~ornithopter.layout.FlightChart`): ẋ = f(t, x) from ẏ."""

    def __init__(self, sim: Simulator, n: int):
        self.sim = sim
        self.n = n
        self.rhs = sim.rhs_function()
        self.chart = FlightChart(n)
        self.layout = sim.layout
        c = self.chart
        self._theta, self._theta_dot, self._yaw, self._alt = c.theta, c.theta_dot, c.yaw, c.altitude

    def full(self, x):
        """(p (nq,), v (nv,)) of x."""
        return self.chart.to_full(x)

    def y(self, x):
        return self.sim.pack(*self.chart.to_full(x))

    def f(self, t, x):
        lay = self.layout
        dy = self.rhs(t, self.y(x))
        pd, vd = dy[lay.p], dy[lay.v]
        ph, th = x[X_ROLL], x[X_PITCH]
        p_, q_, r_ = x[V_P], x[V_Q], x[V_R]
        sp, cp = math.sin(ph), math.cos(ph)
        qr = q_ * sp + r_ * cp
        out = np.empty_like(x)
        out[:V_THETA] = vd[TWIST]
        out[X_ROLL] = p_ + math.tan(th) * qr
        out[X_PITCH] = q_ * cp - r_ * sp
        out[self._theta] = pd[THETA]
        out[self._theta_dot] = vd[THETA_DOT]
        out[self._yaw] = qr / math.cos(th)
        out[self._alt] = -pd[P_Z]
        return out


def _jacobian(fun, x, step):
    nx = x.size
    J = np.empty((nx, nx))
    for j in range(nx):
        e = np.zeros(nx)
        e[j] = step
        J[:, j] = (fun(x + e) - fun(x - e)) / (2 * step)
    return J


@dataclass(frozen=True, eq=False)
class PeriodicModel:
    """The linear time-periodic model of a trimmed orbit (module documentation).

    Attributes
    ----------
    period : float [s]
    phases : (N,) ndarray [s]
        t_k = k T / N.
    A : (N, nx, nx) ndarray, B : (N, nx, nu) ndarray
        The model at the phases.
    orbit : (N, nx) ndarray
        x*(t_k).
    monodromy : (nx, nx) ndarray
        Φ(T) = ∂x(T)/∂x(0).
    gamma : (nx, nu) ndarray
        Γ(T) = ∫₀ᵀ Φ(T, s) B(s) ds, the once-per-flap map of inputs held over a flap.
    states, inputs, outputs : tuple of str
    C : (ny, nx) ndarray
        Output matrix (the outputs are states).
    input_spec : tuple
        (kind, joint) of each input (:class:`~ornithopter.control.Autopilot`).
    """

    period: float
    phases: np.ndarray
    A: np.ndarray
    B: np.ndarray
    orbit: np.ndarray
    monodromy: np.ndarray
    gamma: np.ndarray
    states: tuple
    inputs: tuple
    outputs: tuple
    C: np.ndarray
    input_spec: tuple = ()
    wall_time: float = 0.0
    floquet: FloquetResult = field(default=None)

    @property
    def multipliers(self) -> np.ndarray:
        """(nx,) complex ndarray: eigenvalues of the monodromy, by decreasing modulus."""
        return self.floquet.multipliers

    def eigenstructure(self) -> list[dict]:
        """Floquet modes: multiplier, modulus, exponent [1/s] and dominant state (largest eigenvector entry)."""
        fq = self.floquet
        names = fq.dominant(self.states)
        return [{"multiplier": [float(m.real), float(m.imag)], "modulus": float(abs(m)),
                 "exponent": [float(e.real), float(e.imag)], "dominant_state": s}
                for m, e, s in zip(fq.multipliers, fq.exponents, names)]

    def lti_matrices(self) -> tuple:
        """(Ā, B̄): the cycle averages of A(t) and B(t) over the phases (not a stability model: see :meth:`lti`)."""
        return self.A.mean(axis=0), self.B.mean(axis=0)

    def _ss(self, A, B, name):
        import control

        ny = self.C.shape[0]
        return control.ss(A, B, self.C, np.zeros((ny, B.shape[1])), states=list(self.states),
                          inputs=list(self.inputs), outputs=list(self.outputs), name=name)

    def lti(self):
        """``control.StateSpace`` of the cycle-averaged model (Ā, B̄, C, 0), named states, inputs and outputs.

        The average drops the periodic part of A(t), and with it what makes a
        flapping orbit unstable: on the paper's orbit every eigenvalue of Ā has
        real part ≤ 0 while the Floquet multipliers are −1.62 and 1.18, and an
        LQR designed on (Ā, B̄) destabilises the orbit (largest multiplier of the
        LTP model with that gain: 2.03). Use it for frequency-domain intuition,
        not for stability or design (:func:`design_autopilot` works on the
        periodic model).

        Warns
        -----
        StabilityMismatchWarning
            When the model's stability (an eigenvalue of Ā with Re λ > 0)
            disagrees with the Floquet multipliers of the orbit (a multiplier
            outside the unit circle), neutral modes aside (tolerance
            :data:`STABILITY_TOL` of growth per period); nothing is checked
            when the model carries no multipliers.
        """
        import warnings

        A, B = self.lti_matrices()
        if self.floquet is not None:
            why = _stability_mismatch(np.linalg.eigvals(A), self.floquet.multipliers, self.period)
            if why is not None:
                warnings.warn(why, StabilityMismatchWarning, stacklevel=2)
        return self._ss(A, B, "cycle_average")

    def at_phase(self, phase: float) -> tuple:
        """(A, B) at phase ∈ [0, 1) of the period (linear interpolation between the tabulated phases)."""
        N = self.phases.size
        z = (phase % 1.0) * N
        k0 = int(math.floor(z)) % N
        f = z - math.floor(z)
        k1 = (k0 + 1) % N
        return (1 - f) * self.A[k0] + f * self.A[k1], (1 - f) * self.B[k0] + f * self.B[k1]

    def sampled(self, phases) -> list:
        """``control.StateSpace`` models frozen at the given phases (fractions of the period)."""
        return [self._ss(*self.at_phase(ph), f"phase_{round(ph * 1e4):04d}e-4") for ph in np.atleast_1d(phases)]

    def transition(self, K=None):
        """State transition Φ(T, 0) of δẋ = (A − B K(t)) δx over one period (K: (N, nu, nx) gain table or None).

        Classical Runge–Kutta on the table's grid, midpoints by linear interpolation.
        """
        nx = self.A.shape[1]
        N = self.phases.size
        h = self.period / N
        if K is None:
            Acl = self.A
        else:
            Acl = self.A - np.einsum("kxi,kiy->kxy", self.B, K)
        Phi = np.eye(nx)
        for k in range(N):
            a0, a2 = Acl[k], Acl[(k + 1) % N]
            a1 = 0.5 * (a0 + a2)
            k1 = a0 @ Phi
            k2 = a1 @ (Phi + 0.5 * h * k1)
            k3 = a1 @ (Phi + 0.5 * h * k2)
            k4 = a2 @ (Phi + h * k3)
            Phi = Phi + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        return Phi

    def response(self, u, t, x0=None):
        """Response of the LTP model to an input history: (N_t, nx) states at times ``t``.

        ``u(t) -> (nu,)``; integrates δẋ = A(t) δx + B(t) u(t) with the tabulated model.
        """
        nx = self.A.shape[1]
        T = self.period
        t = np.asarray(t, float)
        x0 = np.zeros(nx) if x0 is None else np.asarray(x0, float)

        def rhs(tt, y):
            a, b = self.at_phase(tt / T)
            return a @ y + b @ np.asarray(u(tt), float)

        sol = solve_ivp(rhs, (t[0], t[-1]), x0, t_eval=t, method="DOP853", rtol=1e-10, atol=1e-12,
                        max_step=T / self.phases.size)
        return sol.y.T

    def to_npz(self, path):
        """Write A, B (at the phases), the phases, the orbit, the monodromy and Γ to an NPZ file."""
        np.savez(path, A=self.A, B=self.B, phases=self.phases, orbit=self.orbit, monodromy=self.monodromy,
                 gamma=self.gamma, C=self.C, states=np.array(self.states), inputs=np.array(self.inputs),
                 outputs=np.array(self.outputs), period=self.period)


def linearize(setup, trim, *, inputs=("tail_pitch", "tail_roll", "stroke_amplitude", "stroke_bias",
                                      "stroke_frequency"), outputs=None, n_phases: int = 512,
              rtol: float = 1e-12, atol: float = 1e-13) -> PeriodicModel:
    """The linear time-periodic model about a trimmed orbit (module documentation).

    Parameters
    ----------
    setup : FlightSetup
        The scenario's flight with the trimmed parameters (``scenario.setup(trim.parameters)``);
        its law must be partial feedback linearization and its aerodynamics without lag states.
    trim : TrimResult
        The trimmed orbit (``p0``, ``v0`` at t = 0).
    inputs : sequence of str
        Names from :data:`INPUTS` or ``joint:<name>``.
    outputs : sequence of str, optional
        State names observed (default: all states).
    n_phases : int
        Phases at which A and B are tabulated, and Runge–Kutta steps of the
        transition matrix over the period (A and B are also evaluated at the
        midpoints).
    rtol, atol : float
        Tolerances of the orbit's flight (compiled DOP853).

    Returns
    -------
    PeriodicModel
    """
    import time as _time

    _check_setup(setup)
    wall0 = _time.perf_counter()
    n = setup.model.n
    nx = FlightChart(n).size
    spec = _resolve_inputs(setup, inputs)
    nu = len(spec)
    T = setup.scenario.period
    names = flight_state_names(setup.vehicle.joint_names)
    outputs = tuple(names) if outputs is None else tuple(outputs)
    for o in outputs:
        if o not in names:
            raise InputError("linear.outputs", o, f"unknown output (use state names: {', '.join(names)})")
    C = np.zeros((len(outputs), nx))
    for i, o in enumerate(outputs):
        C[i, names.index(o)] = 1.0
    forces = setup.aero

    def chart(u0):
        law = make_autopilot(setup, spec, T, u0=u0)
        return _Chart(Simulator(setup.model, setup.reference, law, forces=forces), n)

    base = chart(np.zeros(nu))
    plus = [chart(STEP * np.eye(nu)[i]) for i in range(nu)]
    minus = [chart(-STEP * np.eye(nu)[i]) for i in range(nu)]

    def AB(t, x):
        A = _jacobian(lambda z: base.f(t, z), x, STEP)
        B = np.empty((nx, nu))
        for i in range(nu):
            B[:, i] = (plus[i].f(t, x) - minus[i].f(t, x)) / (2 * STEP)
        return A, B

    # the orbit on a grid of 2N points per period, from the compiled simulator at tight tolerances
    sim = base.sim
    M2 = 2 * n_phases
    res = sim.run(sim.initial_state(trim.p0, trim.v0, 0.0), (0.0, T), output_dt=T / M2, rtol=rtol, atol=atol,
                  record=False, envelope=None)
    if res.t.size < M2 + 1:
        raise RuntimeError(f"the orbit's one-period flight stopped: {res.reason}")
    grid = [AB(res.t[k], flight_state(res.p[k], res.v[k])) for k in range(M2 + 1)]
    # Φ and Γ by classical Runge-Kutta on the grid (steps T/N, midpoints on the half grid)
    Phi = np.eye(nx)
    Gam = np.zeros((nx, nu))
    h = T / n_phases
    for k in range(n_phases):
        (A0, B0), (A1, B1), (A2, B2) = grid[2 * k], grid[2 * k + 1], grid[2 * k + 2]
        Z = np.hstack([Phi, Gam])
        Bz0 = np.hstack([np.zeros((nx, nx)), B0])
        Bz1 = np.hstack([np.zeros((nx, nx)), B1])
        Bz2 = np.hstack([np.zeros((nx, nx)), B2])
        k1 = A0 @ Z + Bz0
        k2 = A1 @ (Z + 0.5 * h * k1) + Bz1
        k3 = A1 @ (Z + 0.5 * h * k2) + Bz1
        k4 = A2 @ (Z + h * k3) + Bz2
        Z = Z + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        Phi, Gam = Z[:, :nx], Z[:, nx:]
    phases = res.t[0:M2:2].copy()
    orbit = np.array([flight_state(res.p[k], res.v[k]) for k in range(0, M2, 2)])
    A = np.array([grid[k][0] for k in range(0, M2, 2)])
    B = np.array([grid[k][1] for k in range(0, M2, 2)])
    return PeriodicModel(period=T, phases=phases, A=A, B=B, orbit=orbit, monodromy=Phi, gamma=Gam, states=names,
                         inputs=tuple(inputs), outputs=outputs, C=C, input_spec=spec,
                         wall_time=_time.perf_counter() - wall0, floquet=floquet(Phi, period=T))


def nonlinear_system(setup, trim=None, *, inputs=DEFAULT_AUTOPILOT_INPUTS, outputs=None, name="ornithopter"):
    """The nonlinear flight as a python-control ``NonlinearIOSystem`` in the flight state.

    States x (:func:`~ornithopter.control.autopilot.flight_state_names`), inputs δu
    (the named inputs, acting as in :mod:`ornithopter.control.autopilot`),
    outputs the chosen states (default: all). The update function is the
    simulator's right-hand side in those coordinates (evaluated from Python:
    the inputs change at every call), with north and east positions at zero.
    ``trim``, when given, sets ``sys.params["x0"]``, the orbit's state at t = 0.

    Returns
    -------
    control.NonlinearIOSystem
    """
    import control

    _check_setup(setup)
    n = setup.model.n
    spec = _resolve_inputs(setup, inputs)
    T = setup.scenario.period
    names = flight_state_names(setup.vehicle.joint_names)
    outputs = tuple(names) if outputs is None else tuple(outputs)
    idx = [names.index(o) for o in outputs]
    law = _VariableInputLaw(make_autopilot(setup, spec, T))
    chart = _Chart(Simulator(setup.model, setup.reference, law, forces=setup.aero), n)

    def updfcn(t, x, u, params):
        law.u = np.asarray(u, float).reshape(len(spec))
        return chart.f(t, np.asarray(x, float))

    def outfcn(t, x, u, params):
        return np.asarray(x, float)[idx]

    params = {} if trim is None else {"x0": flight_state(trim.p0, trim.v0)}
    return control.nlsys(updfcn, outfcn, inputs=list(inputs), outputs=list(outputs), states=list(names),
                         name=name, params=params)


class _VariableInputLaw:
    """An open-loop autopilot whose inputs are set from Python before each call (no compiled kernel)."""

    prescribed = False

    def __init__(self, law: Autopilot):
        self.law = law
        self.u = np.zeros(law.n_inputs)
        self._cache = {}

    def torque(self, t, p, v, ref, M, h):
        key = tuple(self.u)
        law = self._cache.get(key)
        if law is None:
            law = self.law.replace(u0=np.array(key))
            self._cache = {key: law}
        return law.torque(t, p, v, ref, M, h)


def default_weights(states, inputs) -> tuple:
    """State and input weights of the autopilot's LQR (Bryson's rule: 1 / (acceptable deviation)²).

    Acceptable deviations: 0.1 m/s on u, v, w; 0.3 rad/s on p, q, r; 0.05 rad on roll and pitch;
    0.1 rad on heading; 0.05 m on altitude; joints unweighted (their tracking loop is stable);
    0.15 rad on the tail commands, 0.05 rad on stroke amplitude and bias, 0.2 Hz on frequency.
    """
    dev = {"u": 0.1, "v": 0.1, "w": 0.1, "p": 0.3, "q": 0.3, "r": 0.3, "roll": 0.05, "pitch": 0.05,
           "yaw": 0.1, "altitude": 0.05}
    q = np.array([1.0 / dev[s] ** 2 if s in dev else 0.0 for s in states])
    udev = {"tail_pitch": 0.15, "tail_roll": 0.15, "stroke_amplitude": 0.05, "stroke_bias": 0.05,
            "stroke_frequency": 0.2}
    r = np.array([1.0 / udev.get(u, 0.15) ** 2 for u in inputs])
    return np.diag(q), np.diag(r)


def design_autopilot(setup, trim, *, inputs=DEFAULT_AUTOPILOT_INPUTS, Q=None, R=None, limits=None,
                     commands=None, n_phases: int = 64, model: PeriodicModel | None = None):
    """The periodic-LQR autopilot of a trimmed scenario (docs/control.md).

    Linearizes the orbit (:func:`linearize`, unless ``model`` is given), solves
    the periodic Riccati equation (:func:`~ornithopter.control.autopilot.periodic_lqr`)
    with the weights Q, R (default :func:`default_weights`), and packs the
    orbit and the gain tables into an :class:`~ornithopter.control.autopilot.Autopilot`.

    Returns
    -------
    autopilot : Autopilot
    model : PeriodicModel
    info : dict
        ``closed_loop_multipliers`` (of the LTP model with the gains), the
        Riccati solution ``P`` and the gains ``K``.
    """
    if model is None:
        model = linearize(setup, trim, inputs=inputs, n_phases=n_phases)
    spec = model.input_spec
    Qd, Rd = default_weights(model.states, model.inputs)
    Q = Qd if Q is None else np.asarray(Q, float)
    R = Rd if R is None else np.asarray(R, float)
    K, P = periodic_lqr(model.A, model.B, model.period, Q, R)
    Phi_cl = model.transition(K)
    mult = np.linalg.eigvals(Phi_cl)
    mult = mult[np.argsort(-np.abs(mult))]
    if limits is None:
        limits = [0.6 if kind == "joint" else 0.2 for kind, _ in spec]
    ap = make_autopilot(setup, spec, model.period, orbit=model.orbit, gains=K, feedback=True, limits=limits,
              commands=commands, input_names=model.inputs)
    return ap, model, {"closed_loop_multipliers": mult, "P": P, "K": K, "Q": Q, "R": R,
                       "closed_loop_monodromy": Phi_cl}


def discrete_design(model: PeriodicModel, Q=None, R=None) -> dict:
    """The alternative design: discrete LQR on the once-per-flap map (Φ, Γ), inputs held over each flap.

    Weights are those of the periodic design multiplied by T (the same cost per second).

    Returns
    -------
    dict with ``K`` (nu, nx), ``multipliers`` (eigenvalues of Φ − Γ K, by decreasing modulus)
    """
    Qd, Rd = default_weights(model.states, model.inputs)
    Q = (Qd if Q is None else np.asarray(Q, float)) * model.period
    R = (Rd if R is None else np.asarray(R, float)) * model.period
    K, _ = discrete_lqr(model.monodromy, model.gamma, Q, R)
    mult = np.linalg.eigvals(model.monodromy - model.gamma @ K)
    return {"K": K, "multipliers": mult[np.argsort(-np.abs(mult))]}


def closed_loop_monodromy(setup, trim, autopilot: Autopilot, *, step: float = 1e-6, workers=None):
    """Monodromy of the nonlinear flight with the autopilot, by central differences (all flights in parallel).

    Perturbs the flight state at t = 0 by ±``step`` in every state, flies one
    period with the autopilot on the compiled simulator and differences the
    flight states at T.

    Returns
    -------
    multipliers : (nx,) complex ndarray
        By decreasing modulus.
    monodromy : (nx, nx) ndarray
    """
    sc = setup.scenario
    n = setup.model.n
    nx = FlightChart(n).size
    sim = Simulator(setup.model, setup.reference, autopilot, forces=setup.aero)
    chart = _Chart(sim, n)
    x0 = flight_state(trim.p0, trim.v0)
    T = sc.period
    flights = []
    for j in range(nx):
        for sgn in (1.0, -1.0):
            x = x0.copy()
            x[j] += sgn * step
            flights.append((sim, sim.initial_state(*chart.full(x)), (0.0, T)))
    res = simulate_many(flights, workers=workers, output_dt=T / 4, rtol=sc.rtol, atol=sc.atol, record=False,
                        envelope=None)
    end = [flight_state(r.p[-1], r.v[-1]) for r in res]
    Phi = np.empty((nx, nx))
    for j in range(nx):
        d = end[2 * j] - end[2 * j + 1]
        d[chart.chart.yaw] = (d[chart.chart.yaw] + math.pi) % (2 * math.pi) - math.pi
        Phi[:, j] = d / (2 * step)
    mult = np.linalg.eigvals(Phi)
    return mult[np.argsort(-np.abs(mult))], Phi
