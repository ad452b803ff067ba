"""Periodic trim of flapping flight, and Floquet stability of the orbit: a scenario put onto :mod:`ornithopter.orbits`.

Flapping flight has no equilibrium, only a periodic orbit (docs/flight.md §4).
This module turns a scenario into the one-period flow maps of
:mod:`ornithopter.orbits` and reads the answer back; the shooting, the
finite differences and the Floquet analysis are that module's. For a scenario
with flap period T = 1/f:

unknowns
    the initial longitudinal state — body-axis u, w [m/s], pitch rate q
    [rad/s] and pitch attitude Θ [rad] — the initial joint angles and rates
    (for laws with tracking dynamics), and the scenario's two free trim
    parameters (``Scenario.trim_free``, e.g. wing incidence and twist gain);
residuals
    the state after one period minus the initial state (u, w, q, Θ, joint
    angles and rates), the mean airspeed over the period minus the requested
    one, and the mean climb rate (h(T) − h(0))/T minus the requested one.

Position and heading are cyclic and excluded; the lateral states start at
zero (symmetric vehicle and stroke). The solve runs in two stages:

1. the joints imposed exactly on their reference (prescribed motion): four
   state unknowns and the parameters, solved by
   :func:`~ornithopter.orbits.periodic_orbit` with a forward-difference
   Jacobian (relative step 1e-6) whose stencil flows run in parallel
   (:func:`~ornithopter.sim.simulate_many`), to a tenth of the tolerance;
2. for a law with tracking dynamics, the scenario's law, with the joint
   angles and rates as further unknowns, from the stage-1 orbit with the
   joints on their reference. Its Jacobian is the chord one: the stage-1
   Jacobian for the base and the parameters, −I for the joint periodicity
   (joint tracking errors decay within a small fraction of a period). With
   exact tracking (partial feedback linearization) the stage-1 orbit is the
   answer and stage 2 costs one flow.

The starting guess comes from a cycle-averaged trim with the body held fixed
(mean aerodynamic force and moment balancing gravity while the wings flap).

Stability: the Floquet multipliers are the eigenvalues of the monodromy matrix
Φ(T) = ∂x(T)/∂x(0), by central finite differences (step :data:`FLOQUET_STEP` in every state) of
the flow map in the non-cyclic states [u, v, w, p, q, r, Φ, Θ, θ, θ̇] and the lag states
(Dietl & Garcia 2008), every perturbed flow in parallel (:func:`~ornithopter.orbits.monodromy`,
:func:`~ornithopter.orbits.floquet`); ``trim(..., floquet="blocks")`` forms only the blocks that
hold the multipliers under partial feedback linearization, by forward differences from the trim's
own last flight. A multiplier outside the unit circle marks an unstable orbit.

Aerodynamic lag states (Wagner, DeLaurier models: ``setup.aero.n_states > 0``)
are states of the periodic system too. Stage 1 starts them from their
quasi-steady equilibrium at t = 0 (a guess: over one period they then change
by about their own size); the final stage (stage 2, or a stage "1b" with the
joints on their reference for the prescribed law) adds every lag state to the
unknowns and its periodicity to the residuals, solved by Broyden's method
from one forward-difference Jacobian (N + 6 flows for N lag states, in
parallel; a chord Jacobian — stage 1 for the body, −I for the lag states —
converges only linearly for Wagner and stalls for DeLaurier, whose lag states
couple strongly to the body). The orbit returned (``TrimResult.xf0``) is then
periodic in every integrated state, and its monodromy matrix includes the lag
states.
Quasi-steady scenarios have no lag states and take exactly the path above.
"""

from __future__ import annotations

import math
import time as _time
from collections import OrderedDict
import dataclasses
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import least_squares

from .errors import InputError
from .metrics import airspeed
from .layout import BASE_STATE_NAMES, ETA, P_THETA, P_X, V_Q, V_U, V_W, FloquetChart, OrbitChart
from .orbits import FloquetResult, OrbitResult, floquet, monodromy, periodic_orbit
from .rotations import euler_from_quat
from .sim import level_flight_state, simulate_many

__all__ = ["TrimResult", "TrimError", "trim", "floquet_multipliers", "continuation_start", "select_orbit"]

#: Names of the base states of the monodromy matrix (joint angles and rates follow for laws with tracking dynamics).
FLOQUET_STATES = BASE_STATE_NAMES

#: Finite-difference step of the shooting Jacobian, relative to max(1, |z|).
STEP = 1e-6

#: Central-difference step of the monodromy matrix (absolute, in the perturbation coordinates). With the
#: flights' rtol 1e-9 the error of the paper case's multipliers against a converged reference (rtol 1e-12,
#: step 2.5e-5) was 1.2e-3 at 1e-6, 5e-4 at 1e-5, 6e-5 at 1e-4, 2.7e-5 at 3e-4 and 1.1e-4 at 1e-3: integration
#: noise / step below, truncation above.
FLOQUET_STEP = 3e-4

#: Forward-difference step of the monodromy's body columns (``trim(..., floquet="blocks")``), absolute in
#: the perturbation coordinates. Against a converged reference (rtol 1e-12, central step 2.5e-5) the moduli
#: of the paper's Monte Carlo cases were off by up to 7e-4 at 3e-6 (integration noise), 1.6e-4 at 1e-5, 2.2e-4
#: at 3e-5 and 2.2e-3 at 3e-4 (truncation: the flow map is strongly nonlinear), against 5e-5 for the full
#: matrix's central differences of step :data:`FLOQUET_STEP` (benchmarks/README.md, Sweeps).
FLOQUET_FORWARD_STEP = 1e-5

#: Output samples per period of the shooting flows (the mean airspeed is their average).
N_OUT = 64


class TrimError(RuntimeError):
    """No trim was found; the message gives the best residual reached (``best``: residual and parameters)."""

    def __init__(self, message: str, best=None):
        super().__init__(message)
        self.best = best


@dataclass(frozen=True, eq=False)
class TrimResult:
    """A trimmed periodic orbit.

    Attributes
    ----------
    parameters : dict
        Trimmed values of the free parameters.
    p0, v0 : (nq,), (nv,) ndarray
        Initial state of the orbit (t = 0).
    residual : float
        Largest |x(T) − x(0)| over the periodicity conditions [m/s, rad, rad/s]: u, w, q, Θ, the joints
        when the law leaves them free, and the lag states.
    airspeed_error, climb_rate_error : float [m/s]
        Mean airspeed and climb-rate errors of the orbit.
    mean_airspeed, mean_climb_rate : float [m/s]
    floquet_multipliers : (m,) complex ndarray or None
        Eigenvalues of the monodromy matrix, sorted by decreasing modulus.
    floquet_states : tuple of str
        Names of the states of the monodromy matrix (the lag states last, ``lag_0``, ``lag_1``, ...).
    monodromy : (m, m) ndarray or None
        Φ(T) in those states.
    n_evaluations : int
        One-period integrations used (trim and Floquet multipliers).
    wall_time : float [s]
    guess : dict
        The cycle-averaged starting guess (``pitch`` and parameters).
    floquet : FloquetResult or None
        Multipliers, exponents and eigenvectors of the monodromy matrix.
    xf0 : (nf,) ndarray or None
        Aerodynamic lag states of the orbit at t = 0 (the force model's own
        units and order, :meth:`~ornithopter.protocols.ForceModel.initial_state`);
        None for a model without states.
    jacobian : (N, N) ndarray or None
        The final shooting stage's Jacobian with respect to its unknowns (the orbit state in the
        shooting chart, then the free parameters): a continuation from this orbit
        (``trim(..., start=this)``) uses it as its chord Jacobian.
    continued : bool
        The orbit was found by continuation from a given one (``start``), not from a cold start.
    homotopy_steps : int
        Steps of the continuation in the scenario's own perturbation (``trim(..., path=...)``) that found
        it; 0 when the continuation went straight from ``start`` (or none was made).
    selection : dict or None
        How the orbit was chosen: ``rule`` (``[trim] select``), ``orbits_found`` (orbits the search
        found, None when no search was made) and ``index`` (the chosen one's rank by power).
    joint_blocks_key : tuple or None
        ``(law, gains, period, joint names)`` when the monodromy's joint blocks were formed by
        ``trim(..., floquet="blocks")`` (the joints' tracking errors evolving on their own: the blocks
        depend on nothing else); a continuation from this orbit with the same key takes them over
        (:func:`trim`'s ``start``). None otherwise.
    """

    parameters: dict
    p0: np.ndarray
    v0: np.ndarray
    residual: float
    airspeed_error: float
    climb_rate_error: float
    mean_airspeed: float
    mean_climb_rate: float
    floquet_multipliers: np.ndarray | None
    floquet_states: tuple
    monodromy: np.ndarray | None
    n_evaluations: int
    wall_time: float
    guess: dict = field(default_factory=dict)
    floquet: FloquetResult | None = None
    xf0: np.ndarray | None = None
    jacobian: np.ndarray | None = None
    continued: bool = False
    selection: dict | None = None
    homotopy_steps: int = 0
    joint_blocks_key: tuple | None = None

    def initial_state(self, sim) -> np.ndarray:
        """Integrated state of ``sim`` at t = 0 on the trimmed orbit, lag states included.

        Parameters
        ----------
        sim : Simulator
            A simulator of the trimmed scenario (``scenario.setup(trim.parameters).simulator()``).

        Returns
        -------
        (n_states,) ndarray
            ``sim.initial_state(p0, v0, 0.0, xf0=xf0)``.

        Raises
        ------
        ValueError
            When ``sim`` has another number of force-model states than the trim.
        """
        if self.xf0 is not None and sim.nf != self.xf0.size:
            raise ValueError(f"the simulator has {sim.nf} force-model states, the trimmed orbit {self.xf0.size} "
                             "(a simulator of another scenario or strip count)")
        return sim.initial_state(self.p0, self.v0, 0.0, xf0=self.xf0)

    @property
    def pitch(self) -> float:
        """float [rad]: initial pitch attitude Θ."""
        return float(euler_from_quat(self.p0[ETA])[1])

    @property
    def stable(self) -> bool | None:
        """bool: all Floquet multipliers inside the unit circle (None if not computed)."""
        return None if self.floquet is None else self.floquet.stable

    def dominant_states(self) -> list[str]:
        """For each Floquet multiplier, the state with the largest eigenvector component (states in SI units)."""
        return [] if self.floquet is None else self.floquet.dominant(self.floquet_states)

    def to_dict(self) -> dict:
        """JSON-friendly summary."""
        fm = self.floquet_multipliers
        return {
            "parameters": dict(self.parameters),
            "initial_state": {"u": float(self.v0[V_U]), "w": float(self.v0[V_W]), "q": float(self.v0[V_Q]),
                              "pitch": self.pitch},
            "residual": self.residual,
            "airspeed_error": self.airspeed_error,
            "climb_rate_error": self.climb_rate_error,
            "mean_airspeed": self.mean_airspeed,
            "mean_climb_rate": self.mean_climb_rate,
            "floquet_multipliers": None if fm is None else [[float(z.real), float(z.imag)] for z in fm],
            "floquet_moduli": None if fm is None else [float(abs(z)) for z in fm],
            "floquet_dominant_states": None if fm is None else self.dominant_states(),
            "stable": self.stable,
            "n_evaluations": self.n_evaluations,
            "wall_time_s": self.wall_time,
            "guess": self.guess,
            "selection": None if self.selection is None else dict(self.selection),
            "lag_states": None if self.xf0 is None else {
                "count": int(self.xf0.size), "rms": float(np.sqrt(np.mean(self.xf0 ** 2))),
                "max_abs": float(np.abs(self.xf0).max()), "values": [float(x) for x in self.xf0]},
        }


def orbit_state(setup, *, airspeed: float, pitch: float, u=None, w=None, q: float = 0.0, t0: float = 0.0,
                theta=None, theta_dot=None):
    """Initial state of a symmetric orbit: level wings, no sideslip, joints on their reference unless given.

    Parameters
    ----------
    setup : FlightSetup
    airspeed : float [m/s]
        Sets u = V cos Θ and w = V sin Θ (horizontal flight) unless ``u``, ``w`` are given.
    pitch : float [rad]
        Pitch attitude Θ.
    u, w, q : float [m/s, m/s, rad/s], optional
    t0 : float [s]
        Time at which the joint reference is read.
    theta, theta_dot : (n,) array_like, optional
        Joint angles [rad] and rates [rad/s] (default: the reference at ``t0``).

    Returns
    -------
    p : (nq,) ndarray
    v : (nv,) ndarray
    """
    th, thd, _ = setup.reference(t0)
    return level_flight_state(setup.model, airspeed=airspeed * math.cos(pitch) if u is None else u, pitch=pitch,
                              altitude=setup.scenario.altitude, heave=airspeed * math.sin(pitch) if w is None else w,
                              pitch_rate=q, theta=th if theta is None else theta,
                              theta_dot=thd if theta_dot is None else theta_dot)


def start_parameters(scenario, guess: dict | None = None) -> dict:
    """Starting values of the free trim parameters: ``guess`` where it has them, else ``[trim].initial``."""
    guess = guess or {}
    return {name: float(guess.get(name, scenario.trim_initial[name])) for name in scenario.trim_free}


def joints_on_reference(scenario):
    """The scenario of the trim's stage 1: the joints imposed exactly on their reference (prescribed law).

    No autopilot; the integration method ``auto`` becomes DOP853. With a law of exact tracking
    (partial feedback linearization) and no aerodynamic lag states, this scenario's orbits are
    the scenario's own.
    """
    return scenario.replace(law="prescribed", kp=None, kd=None, autopilot={**scenario.autopilot, "enabled": False},
                            method="DOP853" if scenario.method == "auto" else scenario.method)


class FlightFlow:
    """One-period flights of a scenario for trim parameter values: one at a time, or many in parallel.

    Parameters
    ----------
    scenario : Scenario
    workers : int, optional
        Threads of :func:`~ornithopter.sim.simulate_many` (default: the machine's cores).
    on_flow : callable, optional
        ``on_flow(n)`` after every ``n`` flights (e.g. a progress bar's update).
    """

    def __init__(self, scenario, *, workers: int | None = None, on_flow=None):
        self.scenario = scenario
        self.period = scenario.period
        self.free = tuple(scenario.trim_free)
        self.workers = workers
        self.n_evaluations = 0
        self.on_flow = on_flow
        self._setups: OrderedDict = OrderedDict()
        self._last = None
        self._seed = None  # another flow whose last setup may start this one's first (FlightSetup.build's base)

    def setup(self, params: dict):
        """(FlightSetup, Simulator) for trim parameter values (a few recent ones are kept).

        Each new setup is derived from the previous one (``FlightSetup.build(..., base=...)``):
        a trim parameter changes the strips' incidences and twist, the section parameters or
        the reference, and the model, tree and everything else are shared.
        """
        from .scenario import FlightSetup

        key = tuple(float(params[k]) for k in self.free)
        if key not in self._setups:
            base = self._last if self._last is not None else getattr(self._seed, "_last", None)
            st = FlightSetup.build(self.scenario, dict(zip(self.free, key)), base=base)
            self._last = st
            self._setups[key] = (st, st.simulator())
            if len(self._setups) > 8:
                self._setups.popitem(last=False)
        else:
            self._setups.move_to_end(key)
        return self._setups[key]

    def run_many(self, flights, *, n_out: int = N_OUT, rtol: float | None = None) -> list:
        """SimResults of one period from each ``(params, p0, v0[, xf0])``; an exception instance where one fails.

        ``xf0`` (the force-model states at t = 0) defaults to their quasi-steady equilibrium. ``rtol``:
        another relative tolerance than the scenario's (its absolute tolerance scaled alike).
        """
        jobs, out = [], []
        for params, p0, v0, *rest in flights:
            xf0 = rest[0] if rest else None
            try:
                st, sim = self.setup(params)
            except InputError as exc:  # a parameter left its domain
                out.append(exc)
                continue
            out.append(None)
            jobs.append((len(out) - 1, (sim, sim.initial_state(p0, v0, 0.0, xf0=xf0), (0.0, self.period),
                                        {"method": st.method, "envelope": st.envelope()})))
        sc = self.scenario
        results = simulate_many([job for _, job in jobs], workers=self.workers, output_dt=self.period / n_out,
                                rtol=sc.rtol if rtol is None else float(rtol),
                                atol=sc.atol if rtol is None else sc.atol * float(rtol) / sc.rtol, record=False)
        for (k, _), res in zip(jobs, results):
            out[k] = res if res.completed else RuntimeError(f"the one-period flight stopped: {res.reason}")
        self.n_evaluations += len(jobs)
        if self.on_flow is not None:
            self.on_flow(len(jobs))
        return out

    def lag_equilibrium(self, params: dict, p0, v0) -> np.ndarray:
        """(nf,) force-model states in their quasi-steady equilibrium at t = 0 for the state (p0, v0)."""
        _, sim = self.setup(params)
        y0 = sim.initial_state(p0, v0, 0.0)
        return y0[sim.nq + sim.nv:sim.nq + sim.nv + sim.nf].copy()


def _airspeed_mean(res, wind_i) -> float:
    """Mean airspeed [m/s] over the samples of a one-period run (its last sample, the period's end, left out)."""
    return float(np.mean(airspeed(res, wind_i)[:-1]))


class PeriodicShooting:
    """The shooting problem of a trim as flow maps for :func:`ornithopter.orbits.periodic_orbit`.

    The unknowns are x = [u, w, q, Θ] (+ θ, θ̇ of the joints when ``joints``, + the
    force model's lag states when ``lag``); calling it with ``(x, params)`` flies
    one flap period and returns (x(T), the SimResult); :meth:`extra` gives the mean
    airspeed and climb-rate errors. :func:`trim` solves it in stages; a caller may
    solve it from its own start (e.g. continuing from a nearby orbit with its
    Jacobian).

    Parameters
    ----------
    flow : FlightFlow
        The one-period flights of the scenario (its law: ``prescribed`` keeps the
        joints on their reference).
    joints : bool
        Joint angles and rates are unknowns too (laws that leave the joints free).
    lag : bool
        The force model's states (Wagner, DeLaurier) are unknowns too.
    """

    def __init__(self, flow: FlightFlow, *, joints: bool, lag: bool = False):
        self.flow = flow
        self.joints = joints
        self.lag = lag
        sc = flow.scenario
        self.wind = np.array(sc.wind, dtype=float)
        self.target = np.array([sc.airspeed, sc.climb_rate])
        self.homotopy_steps = 0  # steps of the homotopy (_homotopy) that solved this problem; 0: none

    def chart(self, n_joints: int, n_lag: int = 0) -> OrbitChart:
        """The unknowns' chart (:class:`~ornithopter.layout.OrbitChart`) for ``n_joints`` joints and ``n_lag`` lag
        states (counted only with ``lag``)."""
        return OrbitChart(n_joints, joints=self.joints, n_lag=n_lag if self.lag else 0)

    def initial(self, x, params):
        st, _ = self.flow.setup(params)
        c = self.chart(st.model.n)
        th, thd = (x[c.theta], x[c.theta_dot]) if self.joints else (None, None)
        return orbit_state(st, airspeed=self.flow.scenario.airspeed, pitch=x[c.pitch], u=x[c.u], w=x[c.w], q=x[c.q],
                           theta=th, theta_dot=thd)

    def n_body(self, params) -> int:
        """Unknowns before the lag states: 4, or 4 + 2 n with the joints."""
        return self.chart(self.flow.setup(params)[0].model.n).n_body

    def lag_start(self, x, params):
        """(nf,) lag states at t = 0 of the unknowns ``x`` (None without ``lag``)."""
        return np.asarray(x[self.n_body(params):], dtype=float) if self.lag else None

    def state(self, p, v, xf=None):
        """The unknowns' chart of a state: (p (nq,), v (nv,)[, lag states xf])."""
        return self.chart(p.size - P_THETA, 0 if xf is None else np.size(xf)).from_full(p, v, xf)

    def batch(self, points, *, rtol: float | None = None):
        """``[(x(T), SimResult) or an exception instance]`` of the flights from each ``(x, params)``.

        ``rtol``: another relative tolerance than the scenario's (:meth:`FlightFlow.run_many`).
        """
        starts = []
        for x, params in points:
            try:
                start = (params, *self.initial(x, params))
                starts.append(start + (self.lag_start(x, params),) if self.lag else start)
            except InputError as exc:
                starts.append(exc)
        good = [s for s in starts if not isinstance(s, Exception)]
        results = iter(self.flow.run_many(good, rtol=rtol))
        out = []
        for start in starts:
            res = start if isinstance(start, Exception) else next(results)
            out.append(res if isinstance(res, Exception) else
                       (self.state(res.p[-1], res.v[-1], res.xf[-1] if self.lag else None), res))
        return out

    def __call__(self, x, params):
        out = self.batch([(x, params)])[0]
        if isinstance(out, Exception):
            raise out
        return out

    def extra(self, x0, xT, params, res):
        speed = _airspeed_mean(res, self.wind)
        climb = (res.altitude[-1] - res.altitude[0]) / self.flow.period
        return np.array([speed, climb]) - self.target


def cycle_average_trim(scenario, *, n_phase: int = 48, guess=None) -> dict:
    """Cycle-averaged trim with the body held fixed (the starting guess of :func:`trim`).

    The fuselage flies level at the scenario's airspeed with pitch Θ while the
    joints follow the reference; the unknowns Θ and the two free parameters
    make the cycle-mean generalized base force (aerodynamics minus gravity) zero
    in x, z and pitch.

    Parameters
    ----------
    scenario : Scenario
    n_phase : int
        Phases of the stroke averaged over.
    guess : (1 + k,) array_like, optional
        Start [Θ, parameters...] (default: the scenario's pitch and :func:`start_parameters`).

    Returns
    -------
    dict with ``pitch`` [rad], the free parameters and ``residual`` (largest
    mean force [N], 10 × moment [N m]).
    """
    free = list(scenario.trim_free)
    start = start_parameters(scenario)
    x0 = np.array([scenario.pitch] + [start[k] for k in free]) if guess is None else np.asarray(guess, dtype=float)
    flow = FlightFlow(scenario)
    ts = np.arange(n_phase) * scenario.period / n_phase
    V = scenario.airspeed

    def residual(x):
        try:
            st, _ = flow.setup(dict(zip(free, x[1:])))
        except InputError:  # a parameter left its domain: steer the solver back
            return np.full(3, 1e3)
        acc = np.zeros(st.model.nv)
        for t in ts:
            p, v = orbit_state(st, airspeed=V, pitch=x[0], t0=t)
            p[P_X] = V * t
            Q = np.zeros(st.model.nv)
            if st.aero is not None:
                xa = st.aero.initial_state(t, p, v) if st.aero.n_states else None
                Q = st.aero.generalized_force(t, p, v, xa)[0]
            acc += Q - st.model.generalized_gravity(p)
        acc /= n_phase
        return np.array([acc[0], acc[2], acc[4] * 10.0])

    sol = least_squares(residual, x0, method="lm", xtol=1e-8, ftol=1e-8, max_nfev=400)
    out = {"pitch": float(sol.x[0])}
    out.update({k: float(v) for k, v in zip(free, sol.x[1:])})
    out["residual"] = float(np.abs(sol.fun).max())
    return out


def _raise_no_trim(scenario, x, params, norm: float, stage: str):
    params = {k: float(params[k]) for k in scenario.trim_free}
    raise TrimError(
        f"no trim found for scenario {scenario.name!r} {stage} within tolerance {scenario.trim_tolerance:g}: "
        f"best residual {norm:.3e} at parameters {params}, pitch {x[3]:.4f} rad, u {x[0]:.4f} m/s, "
        f"w {x[1]:.4f} m/s (free parameters {list(scenario.trim_free)}; try other free parameters or initial values)",
        best={"residual": norm, "parameters": params},
    )


#: Newton iterations of a continuation with the nearby orbit's (chord) Jacobian before a fresh one is taken.
CHORD_ITERATIONS = 6


def _has_lag(flow, params) -> bool:
    st, _ = flow.setup(params)
    return st.aero is not None and bool(getattr(st.aero, "n_states", 0))


def _solve(shoot, x0, params, free, tol, max_iter, J=None):
    """periodic_orbit from (x0, params): the chord Jacobian ``J`` for :data:`CHORD_ITERATIONS`, then Broyden."""
    n = np.size(x0) + len(free)
    common = dict(params=params, free_params=free, extra=shoot.extra, step=STEP, tol=tol, batch=shoot.batch)
    if J is not None and np.shape(J) == (n, n):
        orbit = periodic_orbit(shoot, x0, jacobian=lambda z, _J=np.array(J): _J, max_iter=CHORD_ITERATIONS, **common)
        if orbit.residual <= tol:
            return orbit
        x0, common["params"] = orbit.x0, orbit.params  # the nearby Jacobian is stale here: Broyden from a fresh one
    return periodic_orbit(shoot, x0, jacobian="broyden", max_iter=max_iter, **common)


#: Steps of the continuation's Newton–Broyden iteration (:func:`_continue`) before it gives up.
CONTINUATION_ITERATIONS = 20

#: A continuation step whose residual grows more than this many times ends the continuation (the start was not
#: near enough): the case is trimmed by the homotopy from the start's scenario (``trim(..., path=...)``), else
#: from a cold start (``TrimResult.continued`` False), not from the point reached, which may lie near another
#: orbit where the family folds.
CONTINUATION_DIVERGED = 10.0

#: Steps of one continuation whose residual does not fall (but grows less than :data:`CONTINUATION_DIVERGED`
#: times) that are rejected: the point stays, the step's residual corrects the Broyden Jacobian, and the next
#: step is solved from it. Over cases 0-71 of ``paper_monte_carlo`` 3 rejections took 20.9 trim flights a case
#: against 24.1 with none (the homotopy included; the same orbit in every case, 3 cold fallbacks both ways).
CONTINUATION_REJECTIONS = 3

#: While the continuation's residual (max-norm) is above :data:`LOOSE_UNTIL`, its flights run at the relative
#: tolerance :data:`LOOSE_RTOL` (when looser than the scenario's; the absolute tolerance scaled alike): their
#: error, ~1e-6 in the final state, is a thousandth of the residual, and a flight costs ~0.6 of one at rtol 1e-9.
LOOSE_RTOL = 1e-7
LOOSE_UNTIL = 1e-3

def _continue(shoot, x0, params, free, J, tol, max_iter=CONTINUATION_ITERATIONS, *, final: bool = True):
    """Newton's method from a nearby orbit's Jacobian ``J``, updated by Broyden's rank-one rule: one flow a step.

    Every step is the full Newton step of the current Jacobian, which Broyden's
    ("good") update corrects by the residual change it measured; no Jacobian is
    formed by finite differences. A step whose residual does not fall is
    rejected (at most :data:`CONTINUATION_REJECTIONS` times): the point stays
    and the corrected Jacobian gives the next step. Broyden's method converges superlinearly
    once near the orbit; from a nearby scenario's orbit the first steps gain
    less where the residual is strongly nonlinear in the parameters (the
    paper's Monte Carlo cases, a few per cent from the nominal one, take 8–33
    flights where it converges). It
    stops when the residual's max-norm is at most ``tol``, when a flight fails
    or the residual grows more than :data:`CONTINUATION_DIVERGED` times (the
    start was not near enough), or after ``max_iter`` steps. While the
    residual is above :data:`LOOSE_UNTIL` the flights run at the looser
    tolerance :data:`LOOSE_RTOL`; ``tol`` is met only by a flight at the
    scenario's own.

    Parameters
    ----------
    shoot : PeriodicShooting
    x0 : (n,) ndarray
        Starting unknowns in the shooting chart.
    params : dict
        Scenario trim parameters; the ``free`` ones are unknowns too.
    free : list of str
    J : (n + k, n + k) ndarray
        Jacobian of the residuals (periodicity, then the two means) in the
        unknowns (state, then the free parameters).
    tol : float
    max_iter : int
    final : bool
        False for an intermediate point of a homotopy (:func:`_homotopy`): every flight at the loose
        tolerance, which then decides convergence too (``tol`` well above the loose flights' error).

    Returns
    -------
    OrbitResult
        ``converged`` says whether ``tol`` was met; ``x0`` and ``params`` are the
        last point reached, ``jacobian`` the last Broyden Jacobian.
    """
    n = np.size(x0)
    params = dict(params)
    loose = LOOSE_RTOL if LOOSE_RTOL > shoot.flow.scenario.rtol else None
    until = LOOSE_UNTIL if final else -1.0  # the loose flights' residual decides only an intermediate point

    def residual(z, rtol=None):
        point = dict(params, **dict(zip(free, z[n:])))
        try:
            out = shoot.batch([(z[:n], point)], rtol=rtol)[0]
        except (InputError, RuntimeError, ValueError) as exc:  # pragma: no cover - batch returns exceptions
            out = exc
        if isinstance(out, Exception):
            return None, None
        xT, res = out
        r = np.concatenate([xT - z[:n], shoot.extra(z[:n], xT, point, res)])
        return (r, res) if np.all(np.isfinite(r)) else (None, None)

    z = np.concatenate([np.asarray(x0, dtype=float), [float(params[k]) for k in free]])
    J = np.array(J, dtype=float)
    r, aux = residual(z, loose)
    evaluations, iterations = 1, 0
    rejected = 0
    norm = np.inf if r is None else float(np.abs(r).max())
    use_loose = loose is not None  # the next flight at the loose tolerance
    tight = not use_loose or not final  # r is the residual of a flight at the tolerance that decides convergence
    if final and use_loose and (r is None or norm <= until):  # near already, or the loose flight failed: the real one
        r, aux = residual(z)
        evaluations += 1
        norm = np.inf if r is None else float(np.abs(r).max())
        use_loose, tight = False, True
    while r is not None and not (tight and norm <= tol) and iterations < max_iter:
        try:
            dz = -np.linalg.solve(J, r)
        except np.linalg.LinAlgError:
            break
        r1, aux1 = residual(z + dz, loose if use_loose else None)
        evaluations += 1
        iterations += 1
        norm1 = np.inf if r1 is None else float(np.abs(r1).max())
        if r1 is not None and norm <= norm1 < CONTINUATION_DIVERGED * norm and rejected < CONTINUATION_REJECTIONS:
            # no gain: the step is rejected, its residual still corrects the Jacobian for the next from the same point
            J += np.outer(r1 - r - J @ dz, dz) / float(dz @ dz)
            rejected += 1
            continue
        if not norm1 < CONTINUATION_DIVERGED * norm:
            break
        J += np.outer(r1 - r - J @ dz, dz) / float(dz @ dz)
        z, r, aux, norm, tight = z + dz, r1, aux1, norm1, not use_loose or not final
        use_loose = use_loose and norm > until
    converged = tight and norm <= tol
    return OrbitResult(x0=z[:n].copy(), params=dict(params, **dict(zip(free, z[n:]))), converged=converged,
                       residual=norm, residuals=np.empty(0) if r is None else r, n_evaluations=evaluations,
                       n_iterations=iterations,
                       message=f"{'converged' if converged else 'not converged'}: max|residual| = {norm:.3e} "
                               f"(tol {tol:.1e}) after {iterations} Newton-Broyden steps from a nearby Jacobian",
                       jacobian=J, aux=aux, xT=None if r is None else z[:n] + r[:n])


#: First step of the homotopy in the scenario's own perturbation (:func:`_homotopy`), a fraction of the way from
#: the start's scenario to the scenario trimmed.
HOMOTOPY_STEP = 0.25

#: A homotopy step smaller than this ends the homotopy (the scenario is then trimmed from a cold start).
HOMOTOPY_MIN_STEP = 1.0 / 16.0

#: Residual (max-norm, flights at :data:`LOOSE_RTOL`) to which the homotopy's intermediate orbits are converged:
#: they only start the next step (on the five diverging cases of the first 24 of ``paper_monte_carlo``, 1e-3 took
#: 44-75 flights a case where 1e-5 took 75-87, the step 0.5 for both, and 1e-4 with 6 steps a point lost two).
HOMOTOPY_TOL = 1e-3

#: Newton–Broyden steps of one intermediate point of the homotopy before its step is halved.
HOMOTOPY_ITERATIONS = 10


def _homotopy(path, base, x1, params0, free, J, tol, *, min_step: float = HOMOTOPY_MIN_STEP):
    """Stage 1 by continuation in the fraction λ of the way from the start's scenario (λ = 0) to the trimmed one.

    ``path(λ)`` is the scenario at λ (``path(1)`` the scenario ``base`` flies);
    the start's orbit ``(x1, params0)`` with its Jacobian ``J`` is the orbit at
    λ = 0. Each step continues (:func:`_continue`, the Jacobian carried from the
    previous point and updated by Broyden's rule) from a predictor: the last
    point itself after the first step, then the secant through the last two
    points, extrapolated in λ. Intermediate points are converged to
    :data:`HOMOTOPY_TOL` with flights at :data:`LOOSE_RTOL`, the last (λ = 1) to
    ``tol`` at the scenario's own tolerance. A step that diverges, fails a
    flight or does not converge is halved; one that converged in at most 4
    Newton steps is doubled for the next (at most to the end). Because every
    point lies near the previous one, the path stays on the branch of orbits
    through the start (where the family folds, a cold start may reach another
    orbit).

    Parameters
    ----------
    path : callable
        ``path(λ)`` -> Scenario for λ in (0, 1]; an InputError marks a failed step.
    base : PeriodicShooting
        Stage 1 of the scenario trimmed (joints on their reference).
    x1 : (4,) array_like
        u, w, q, Θ of the start's orbit.
    params0 : dict
        The start's trim parameters.
    free : list of str
    J : (6, 6) ndarray
        The start's stage-1 Jacobian.
    tol : float
        Residual of the last point.
    min_step : float
        The smallest step tried.

    Returns
    -------
    OrbitResult
        The converged stage-1 orbit of the scenario (``n_evaluations``: every flight of the homotopy; the
        intermediate ones are also added to ``base.flow.n_evaluations``, the trim's count).

    Raises
    ------
    TrimError
        When a step below ``min_step`` fails.
    """
    n = np.size(x1)
    z = np.concatenate([np.asarray(x1, dtype=float), [float(params0[k]) for k in free]])
    J = np.array(J, dtype=float)
    lam, lam_prev, z_prev = 0.0, None, None
    h = HOMOTOPY_STEP
    flights = steps = 0
    while True:
        lam1 = min(1.0, lam + h)
        final = lam1 >= 1.0
        z_pred = z if z_prev is None else z + (lam1 - lam) / (lam - lam_prev) * (z - z_prev)
        point = dict(params0, **dict(zip(free, z_pred[n:])))
        orbit = None
        if final:
            shoot = base
        else:
            try:
                flow = FlightFlow(joints_on_reference(path(lam1)), workers=base.flow.workers)
            except InputError:
                flow = None
            if flow is not None:
                flow._seed = base.flow
                shoot = PeriodicShooting(flow, joints=False)
        if final or flow is not None:
            orbit = _continue(shoot, z_pred[:n], point, free, J, tol if final else HOMOTOPY_TOL,
                              CONTINUATION_ITERATIONS if final else HOMOTOPY_ITERATIONS, final=final)
            flights += orbit.n_evaluations
            steps += 1
            if not final:
                base.flow.n_evaluations += flow.n_evaluations
            if final and not orbit.converged and orbit.n_iterations >= CONTINUATION_ITERATIONS:
                # still converging after its steps: the usual stage 1 from where it got
                orbit = _solve(base, orbit.x0, orbit.params, free, tol, base.flow.scenario.trim_max_iterations)
                flights += orbit.n_evaluations
                if orbit.residual <= tol:
                    base.homotopy_steps = steps
                    return dataclasses.replace(orbit, n_evaluations=flights)
        if orbit is not None and orbit.converged:
            if final:
                base.homotopy_steps = steps
                return dataclasses.replace(orbit, n_evaluations=flights,
                                           message=f"{orbit.message}; homotopy of {steps} steps")
            lam_prev, z_prev = lam, z
            lam, z, J = lam1, np.concatenate([orbit.x0, [float(orbit.params[k]) for k in free]]), orbit.jacobian
            if orbit.n_iterations <= 4:
                h = 2.0 * h
            continue
        h = 0.5 * (lam1 - lam)
        if h < min_step:
            raise TrimError(f"the homotopy from the nearby orbit's scenario stopped at λ = {lam:.4g} of the way "
                            f"(a step of {2.0 * h:.3g} failed: {'a scenario broke a rule' if orbit is None else orbit.message})")


#: Central-difference step of :func:`continuation_start`'s Jacobian, relative to max(1, |z|): the flights'
#: rtol 1e-9 over this step leaves 1e-5 of integration noise in the columns, the truncation error is 1e-10.
CONTINUATION_STEP = 1e-4


def continuation_start(scenario, result: TrimResult, *, workers: int | None = None) -> TrimResult:
    """A trimmed orbit ready to start continuations: its final Jacobian replaced by a central-difference one.

    The Jacobian a trim ends with is a secant (Broyden) or chord approximation
    made along the way; a continuation (``trim(..., start=...)``) that starts
    from an accurate Jacobian at the orbit itself needs a few Newton–Broyden
    steps of one flight each. This Jacobian is that of the orbit with the
    joints on their reference (stage 1: u, w, q, Θ and the free parameters;
    the scenario's law changes nothing for laws with exact tracking), by
    central differences of step :data:`CONTINUATION_STEP` (12 one-period
    flights, in parallel on ``workers`` threads).

    Parameters
    ----------
    scenario : Scenario
        The scenario ``result`` trims.
    result : TrimResult
        Without lag states (a quasi-steady force model); an orbit with lag
        states is returned as it is (its continuation starts from its own final
        Jacobian).
    workers : int, optional

    Returns
    -------
    TrimResult
        ``result`` with ``jacobian`` (6, 6): rows the periodicity of u, w, q, Θ
        then the mean airspeed and climb-rate errors, columns u, w, q, Θ then
        the free parameters.
    """
    if result.xf0 is not None:
        return result
    sc1 = scenario.replace(law="prescribed", kp=None, kd=None, autopilot={**scenario.autopilot, "enabled": False},
                           method="DOP853" if scenario.method == "auto" else scenario.method)
    base = PeriodicShooting(FlightFlow(sc1, workers=workers), joints=False)
    free = list(scenario.trim_free)
    z0 = np.array([result.v0[V_U], result.v0[V_W], result.v0[V_Q], result.pitch]
                  + [float(result.parameters[k]) for k in free])
    points = []
    for j in range(z0.size):
        h = CONTINUATION_STEP * max(1.0, abs(z0[j]))
        for sign in (1.0, -1.0):
            z = z0.copy()
            z[j] += sign * h
            points.append((z[:4], dict(result.parameters, **dict(zip(free, z[4:])))))
    outputs = base.batch(points)
    J = np.empty((6, z0.size))
    for j in range(z0.size):
        h = CONTINUATION_STEP * max(1.0, abs(z0[j]))
        r = []
        for (x, point), out in zip(points[2 * j:2 * j + 2], outputs[2 * j:2 * j + 2]):
            if isinstance(out, Exception):
                return result
            xT, res = out
            r.append(np.concatenate([xT - x, base.extra(x, xT, point, res)]))
        J[:, j] = (r[0] - r[1]) / (2.0 * h)
    return dataclasses.replace(result, jacobian=J)


def _stage1_jacobian(start, n2: int):
    """The stage-1 block (u, w, q, Θ and the free parameters) of an orbit's final Jacobian, or None."""
    J = getattr(start, "jacobian", None)
    if J is None:
        return None
    J = np.asarray(J, dtype=float)
    if J.shape == (6, 6):
        return J.copy()
    if J.shape == (n2 + 6, n2 + 6):
        rows = np.r_[0:4, 4 + n2:6 + n2]
        return J[np.ix_(rows, rows)].copy()
    return None


def _stages(scenario, flow1, base, flow, joints, guess, tol, start=None, path=None):
    """(orbit, shooting problem, stage-1 Jacobian) of the final stage, through stage 1.

    Stage 1 starts from ``guess`` (pitch and parameters; those of ``start`` when it is given),
    the final stage from stage 1's orbit. An orbit ``start`` with lag states starts the final
    stage itself (its state, lag states and final Jacobian as a chord), without stage 1.
    """
    free = list(scenario.trim_free)
    if start is not None:
        guess = {"pitch": start.pitch, **start.parameters}
    params0 = start_parameters(scenario, guess)
    if start is not None and start.xf0 is not None and _has_lag(flow1, params0):
        # an orbit periodic in its lag states: the final stage straight from it (stage 1 restarts the lag states
        # every period, a problem whose solution lies elsewhere)
        shoot = PeriodicShooting(flow, joints=joints, lag=True)
        if start.xf0.size != flow.setup(params0)[1].nf:
            raise TrimError("the orbit to continue from has another number of lag states")
        x2 = shoot.state(start.p0, start.v0, start.xf0)
        orbit = _solve(shoot, x2, params0, free, tol, 4 * scenario.trim_max_iterations, start.jacobian)
        if not orbit.residual <= tol:
            _raise_no_trim(scenario, orbit.x0, orbit.params, orbit.residual,
                           f"with the {scenario.law} law and periodic lag states")
        return orbit, shoot, None
    st0, _ = flow1.setup(params0)
    orbit1 = None
    J_start = None if start is None else _stage1_jacobian(start, 2 * st0.model.n)
    if J_start is not None and start.xf0 is None:
        # continuation without lag states: stage 1 from the orbit's own state, parameters and Jacobian
        x1 = [start.v0[V_U], start.v0[V_W], start.v0[V_Q], start.pitch]
        orbit1 = _continue(base, x1, params0, free, J_start, 0.1 * tol)
        if not orbit1.converged and orbit1.n_iterations < CONTINUATION_ITERATIONS and path is not None:
            # diverged or a flight failed: the start was not near enough; the way from the start's scenario in
            # steps (on the start's branch of orbits), else the caller trims from a cold start
            homotopy = _homotopy(path, base, x1, params0, free, J_start, 0.1 * tol)
            orbit1 = dataclasses.replace(homotopy, n_iterations=orbit1.n_iterations + homotopy.n_iterations)
        if not orbit1.converged and orbit1.n_iterations < CONTINUATION_ITERATIONS:
            # diverged or a flight failed: the start was not near enough, and where the path got to may lie near
            # another orbit of a family that folds close by; the caller trims from a cold start instead
            raise TrimError(f"the continuation from the nearby orbit stopped after {orbit1.n_iterations} steps "
                            f"(max|residual| = {orbit1.residual:.3e}): {orbit1.message}")
        if not orbit1.converged:  # still converging after its steps: the usual stage 1 from where it got
            orbit1 = _solve(base, orbit1.x0, orbit1.params, free, 0.1 * tol, scenario.trim_max_iterations)
    if orbit1 is None:
        _, v_ref = orbit_state(st0, airspeed=scenario.airspeed, pitch=guess["pitch"])
        x1 = [guess.get("u", v_ref[V_U]), guess.get("w", v_ref[V_W]), guess.get("q", 0.0), guess["pitch"]]
        orbit1 = _solve(base, x1, params0, free, 0.1 * tol, scenario.trim_max_iterations)
    if not orbit1.residual <= tol:
        _raise_no_trim(scenario, orbit1.x0, orbit1.params, orbit1.residual, "with the joints on their reference")
    J1 = orbit1.jacobian
    lag = _has_lag(flow1, params0)
    if not joints and not lag:
        return orbit1, base, J1
    # stage 2: the scenario's law, joints free (stage 1b: joints still on their reference), and the lag
    # states as unknowns
    shoot = PeriodicShooting(flow, joints=joints, lag=lag)
    p1, v1 = base.initial(orbit1.x0, orbit1.params)
    xf = None
    if lag:
        nf = flow.setup(orbit1.params)[1].nf
        near = start is not None and start.xf0 is not None and start.xf0.size == nf
        xf = start.xf0 if near else flow.lag_equilibrium(orbit1.params, p1, v1)
    x2 = shoot.state(p1, v1, xf)
    n2 = x2.size - 4
    if lag:
        # Broyden from one forward-difference Jacobian (or a nearby orbit's as a chord): a chord Jacobian made
        # of stage 1 for the body and -I for the lag states converges only linearly for Wagner (~50 flows at
        # 6 strips) and stalls for DeLaurier, whose lag states couple strongly to the body and to each other
        orbit = _solve(shoot, x2, orbit1.params, free, tol, 4 * scenario.trim_max_iterations,
                       None if start is None else start.jacobian)
    else:
        if J1 is None:  # stage 1 started on the orbit and made no Jacobian
            jacobian = "forward"
        else:  # chord Jacobian from stage 1
            base_rows = np.r_[0:4, 4 + n2:6 + n2]  # (u, w, q, Θ) periodicity, then the two means
            chord = np.zeros((n2 + 6, n2 + 6))
            chord[np.ix_(base_rows, base_rows)] = J1  # unknowns (u, w, q, Θ, θ, θ̇, parameters)
            chord[4:4 + n2, 4:4 + n2] = -np.eye(n2)
            jacobian = lambda z, _chord=chord: _chord  # noqa: E731
        orbit = periodic_orbit(shoot, x2, params=orbit1.params, free_params=free,
                               extra=shoot.extra, jacobian=jacobian, step=STEP, tol=tol,
                               max_iter=4 * scenario.trim_max_iterations, batch=shoot.batch)
    if not orbit.residual <= tol:
        _raise_no_trim(scenario, orbit.x0, orbit.params, orbit.residual,
                       f"with the {scenario.law} law" + (" and periodic lag states" if lag else ""))
    return orbit, shoot, J1


def trim(scenario, *, floquet: bool = True, progress: bool = False, guess: dict | None = None,
         workers: int | None = None, start: "TrimResult | None" = None, fallback: bool = True,
         path=None) -> TrimResult:
    """Trim a scenario's periodic level flight by shooting over one flap period (see the module documentation).

    Parameters
    ----------
    scenario : Scenario
        Its ``trim_free`` names the two free parameters; ``airspeed`` and
        ``climb_rate`` are the requested mean values; ``trim_tolerance`` the
        required residual.
    floquet : bool or "blocks"
        Also compute the Floquet multipliers of the trimmed orbit. ``"blocks"``: the multipliers
        from 8 + 2 perturbed flights instead of 2 (8 + 2n) for n joints (10 instead of 32 for the
        Slow Hawk) where the law's joint errors evolve on their own
        (partial feedback linearization, no lag states; otherwise the full matrix): the monodromy's
        body columns and each joint's own 2 × 2 block, by forward differences from the trim's own
        last flight (body step :data:`FLOQUET_FORWARD_STEP`; the moduli within 1.6e-4 of a converged
        reference on the paper's Monte Carlo cases, against 5e-5 for the full matrix's central
        differences); ``TrimResult.monodromy`` then has its joint-to-body block NaN (not formed) and
        the joint modes' eigenvectors lack their body parts. A continuation from a ``start`` whose
        blocks were formed so under the same law, gains and period (``TrimResult.joint_blocks_key``)
        takes its joints' blocks over: 8 perturbed flights.
    progress : bool
        Show a progress bar.
    guess : dict, optional
        Starting guess (``pitch`` [rad] and parameter values, and optionally the initial
        body-axis ``u``, ``w`` [m/s] and pitch rate ``q`` [rad/s], default V cos Θ, V sin Θ
        and 0); default: the cycle-averaged trim. A guess on a stage-1 orbit (e.g. one
        found by :func:`ornithopter.families.find_trims`) is taken as it is.
    workers : int, optional
        Threads for the flights of a finite-difference stencil (default: the machine's cores).
    start : TrimResult, optional
        A trimmed orbit of a nearby scenario (the same free parameters; e.g. the nominal case of
        a study, or the previous point of a fit): continuation from it. Its pitch and parameters
        start stage 1 (no cycle-averaged guess); its lag states start the final stage, whose
        Jacobian is its final Jacobian as a chord for :data:`CHORD_ITERATIONS` iterations, then
        Broyden updates from a fresh one. ``TrimResult.continued`` says whether it succeeded.
    fallback : bool
        When the continuation from ``start`` fails, trim from a cold start (the cycle-averaged
        guess); with False, raise :class:`TrimError` instead (a caller that must stay on one
        branch of orbits, e.g. by bisecting its way).
    path : callable, optional
        ``path(λ)`` -> Scenario for λ in [0, 1]: the way from ``start``'s scenario (λ = 0) to
        ``scenario`` (λ = 1), e.g. :meth:`ornithopter.studies.Study.case_scenario_at` of a study case.
        When the continuation from ``start`` diverges (a start without lag states), the stage-1 orbit is
        followed along it in steps (:data:`HOMOTOPY_STEP`, halved on failure down to
        :data:`HOMOTOPY_MIN_STEP`, each step from the secant predictor of the last two) before
        ``fallback``; ``TrimResult.homotopy_steps`` counts the steps.

    Returns
    -------
    TrimResult

    Raises
    ------
    TrimError
        If the residual does not fall below the tolerance (the message gives
        the best residual and parameters reached).
    """
    wall0 = _time.perf_counter()
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(desc="trimming", unit=" periods", leave=False, disable=None)

    def progressed(n, _bar=bar):
        if _bar is not None:
            _bar.update(n)

    tol = scenario.trim_tolerance
    free = list(scenario.trim_free)
    continued = False
    if path is not None and not callable(path):
        raise InputError("path", path, "must be a callable giving the scenario at a fraction of the way")
    try:
        # stage 1: joints imposed exactly
        sc1 = joints_on_reference(scenario)
        flow1 = FlightFlow(sc1, workers=workers, on_flow=progressed)
        base = PeriodicShooting(flow1, joints=False)
        joints = scenario.law != "prescribed"
        flow = FlightFlow(scenario, workers=workers, on_flow=progressed) if joints else flow1
        if flow is not flow1:  # the law's flights share stage 1's model and strips (equal to a fresh build)
            flow._seed = flow1
        orbit = None
        if start is not None:
            try:
                if sorted(start.parameters) != sorted(free):
                    raise TrimError("the orbit to continue from has other free parameters")
                orbit, shoot, J1 = _stages(scenario, flow1, base, flow, joints, None, tol, start=start, path=path)
                continued = True
            except (TrimError, InputError, RuntimeError, np.linalg.LinAlgError) as exc:
                if not fallback:
                    raise TrimError(f"no trim found for scenario {scenario.name!r} by continuation from the given "
                                    f"orbit: {exc}", best=getattr(exc, "best", None)) from None
        if orbit is None:
            if guess is None:
                guess = cycle_average_trim(scenario)
            orbit, shoot, J1 = _stages(scenario, flow1, base, flow, joints, guess, tol)
        n_eval = flow1.n_evaluations + (flow.n_evaluations if flow is not flow1 else 0)
    finally:
        if bar is not None:
            bar.close()
    params = {k: float(orbit.params[k]) for k in scenario.trim_free}
    p0, v0 = shoot.initial(orbit.x0, params)
    xf0 = shoot.lag_start(orbit.x0, params) if shoot.lag else None
    n_per = orbit.residuals.size - 2
    fq = phi = None
    if floquet:
        # the orbit's own last flight, when it is one of the flow the multipliers perturb, is the base of the
        # blocks' forward differences
        own = orbit.aux if shoot.flow is flow and xf0 is None and orbit.aux is not None else None
        blocks = floquet == "blocks"
        key = _joint_blocks_key(scenario) if blocks and xf0 is None else None
        fq, phi, n_floquet = _floquet(flow, params, p0, v0, xf0=xf0, blocks=blocks, orbit_flight=own,
                                      joint_block=_joint_block_of(start, key) if continued else None)
        n_eval += n_floquet
        if key is not None and not (phi.shape[0] > len(FLOQUET_STATES) and np.isnan(phi).any()):
            key = None  # the full matrix, not its blocks
    names = scenario.vehicle.joint_names
    V = scenario.airspeed
    return TrimResult(parameters=params, p0=p0, v0=v0, residual=float(np.abs(orbit.residuals[:n_per]).max()),
                      airspeed_error=float(orbit.residuals[n_per]), climb_rate_error=float(orbit.residuals[n_per + 1]),
                      mean_airspeed=float(orbit.residuals[n_per] + V),
                      mean_climb_rate=float(orbit.residuals[n_per + 1] + scenario.climb_rate),
                      floquet_multipliers=None if fq is None else fq.multipliers,
                      monodromy=phi,
                      floquet_states=_floquet_names(scenario.law, names, 0 if xf0 is None else xf0.size),
                      n_evaluations=n_eval, wall_time=_time.perf_counter() - wall0, guess=dict(guess or {}),
                      floquet=fq, xf0=None if xf0 is None else np.array(xf0), jacobian=orbit.jacobian,
                      continued=continued, selection={"rule": "first", "orbits_found": None, "index": None},
                      homotopy_steps=base.homotopy_steps if continued else 0,
                      joint_blocks_key=key if floquet else None)


def select_orbit(candidates, rule: str, *, nearest=None, scale=None) -> int:
    """The orbit a selection rule (``[trim] select``) chooses among several trims of one scenario.

    Parameters
    ----------
    candidates : sequence of mapping
        One per orbit, in the order the search found them, each with ``power`` (mean joint
        power [W]), ``max_modulus`` (largest Floquet multiplier modulus, None when unknown)
        and ``values`` (a mapping of ``u``, ``w`` [m/s], ``q`` [rad/s], ``pitch`` [rad] and
        the free parameters to the orbit's values).
    rule : {"first", "stable", "min_power", "nearest"}
        ``first``: the first one; ``min_power``: the least power; ``stable``: the stable one
        (every multiplier inside the unit circle) of least power, else the least unstable
        one (smallest largest modulus); ``nearest``: the nearest to ``nearest``.
    nearest : mapping of str to float, optional
        For ``nearest``: values of some keys of ``values``.
    scale : mapping of str to float, optional
        For ``nearest``: the size each key's difference is divided by (default 1): the
        distance is the Euclidean norm of the scaled differences.

    Returns
    -------
    int
        Index into ``candidates``.

    Raises
    ------
    ValueError
        No candidates, an unknown rule, or ``nearest`` without values.

    Examples
    --------
    >>> orbits = [{"power": 2.0, "max_modulus": 1.6, "values": {"pitch": 0.1}},
    ...           {"power": 3.0, "max_modulus": 0.9, "values": {"pitch": 0.5}},
    ...           {"power": 1.0, "max_modulus": 1.2, "values": {"pitch": 0.3}}]
    >>> [select_orbit(orbits, r, nearest={"pitch": 0.45}) for r in ("first", "stable", "min_power", "nearest")]
    [0, 1, 2, 1]
    """
    cands = list(candidates)
    if not cands:
        raise ValueError("no orbits to select from")
    if rule == "first":
        return 0
    power = np.array([float(c["power"]) for c in cands])
    if rule == "min_power":
        return int(np.argmin(power))
    if rule == "stable":
        mod = np.array([np.inf if c.get("max_modulus") is None else float(c["max_modulus"]) for c in cands])
        stable = np.flatnonzero(mod < 1.0)
        if stable.size:
            return int(stable[np.argmin(power[stable])])
        return int(np.argmin(mod))
    if rule == "nearest":
        if not nearest:
            raise ValueError("the nearest rule needs values to measure from")
        scale = scale or {}
        dist = [math.sqrt(sum(((float(c["values"][k]) - float(v)) / float(scale.get(k, 1.0))) ** 2
                              for k, v in nearest.items())) for c in cands]
        return int(np.argmin(dist))
    raise ValueError(f"unknown selection rule {rule!r} (choose from first, stable, min_power, nearest)")


def _joint_blocks_key(scenario) -> tuple | None:
    """What the joints' blocks of a scenario's monodromy depend on when its law lets them evolve on their own.

    Under partial feedback linearization every joint's tracking error follows
    ë = −K_D ė − K_P e whatever the body does (the premise that
    :func:`_block_monodromy` checks on the body columns), so its 2 × 2 block of
    the monodromy matrix is that linear system's flow over one period: the law,
    its gains and the period decide it. None for other laws (the joints are
    not states, or their errors see the body).
    """
    if scenario.law != "partial_feedback_linearization":
        return None
    return (scenario.law, tuple(float(g) for g in (scenario.gains or ())), float(scenario.period),
            tuple(scenario.vehicle.joint_names))


def _joint_block_of(start, key):
    """(2n, 2n) joint rows and columns of ``start``'s monodromy when its blocks were formed under ``key``, else None."""
    if key is None or start is None or getattr(start, "joint_blocks_key", None) != key or start.monodromy is None:
        return None
    nb = len(FLOQUET_STATES)
    block = np.asarray(start.monodromy, dtype=float)[nb:, nb:]
    return block.copy() if block.size and np.all(np.isfinite(block)) else None


def _floquet_chart(law: str, joint_names, n_lag: int = 0) -> FloquetChart:
    """The monodromy matrix's chart: joint states unless the law is prescribed, then the lag states."""
    return FloquetChart(joint_names, joints=law != "prescribed", n_lag=n_lag)


def floquet_state_names(scenario) -> tuple:
    """Names of the states of a scenario's monodromy matrix, as :attr:`TrimResult.floquet_states` gives them.

    The base states (:data:`FLOQUET_STATES`), the joint angles and rates for a law that
    leaves the joints free, and the aerodynamic lag states (``lag_0``, ``lag_1``, ...) of an
    unsteady model.

    >>> from ornithopter.scenario import default_scenario
    >>> len(floquet_state_names(default_scenario()))          # 8 + 2 x 4 joints, no lag states
    16
    """
    setup = scenario.setup(start_parameters(scenario))
    n_lag = int(getattr(setup.aero, "n_states", 0) or 0) if setup.aero is not None else 0
    return _floquet_names(scenario.law, scenario.vehicle.joint_names, n_lag)


def _floquet_names(law: str, joint_names, n_lag: int = 0) -> tuple:
    return _floquet_chart(law, joint_names, n_lag).names


def _floquet(flow: FlightFlow, params: dict, p0, v0, step: float = FLOQUET_STEP, xf0=None, blocks: bool = False,
             orbit_flight=None, joint_block=None):
    """(FloquetResult, monodromy matrix, flows used) of the orbit through (p0, v0[, lag states xf0]).

    ``blocks``: by :func:`_block_monodromy` where its condition holds (joint states, no lag states, the
    body columns leave the joints alone), by forward differences of step :data:`FLOQUET_FORWARD_STEP`
    from the unperturbed flight ``orbit_flight`` (a SimResult of ``flow`` from (p0, v0), e.g. the trim's
    last flight; flown with the perturbed ones when None); else the full matrix by central differences.
    ``joint_block`` ((2n, 2n), with ``blocks``): the joints' blocks of another orbit under the same law,
    gains and period (:func:`_joint_block_of`), taken over instead of flying the 2 joint directions.
    """
    p0 = np.asarray(p0, dtype=float)
    v0 = np.asarray(v0, dtype=float)
    chart = _floquet_chart(flow.scenario.law, p0.size - P_THETA, 0 if xf0 is None else np.size(xf0))

    def to_vec(p, v, xf=None):
        return chart.from_full(p, v, xf)

    def from_vec(x):
        p, v, xf = chart.to_full(x, p0, v0)
        return (p, v) if xf0 is None else (p, v, np.zeros(0) if xf is None else xf)

    # the map of perturbations δx = x − x0, so that every state is perturbed by the same absolute step
    x0 = to_vec(p0, v0, xf0)

    def final(r):
        return r if isinstance(r, Exception) else to_vec(r.p[-1], r.v[-1], None if xf0 is None else r.xf[-1]) - x0

    def batch(points):
        return [final(r) for r in flow.run_many([(params, *from_vec(x0 + dx)) for dx, _ in points], n_out=4)]

    def flow_map(dx, _params):
        return batch([(dx, _params)])[0]

    before = flow.n_evaluations
    if blocks and chart.joints and chart.n and xf0 is None:
        base = None if orbit_flight is None else final(orbit_flight)
        out = _block_monodromy(batch, chart, FLOQUET_FORWARD_STEP, base=base, scheme="forward", joint_step=step,
                               joint_block=joint_block)
        if out is not None:
            phi, known = out
            return floquet(known, period=flow.period), phi, flow.n_evaluations - before
    phi = monodromy(flow_map, np.zeros(x0.size), step=step, scheme="central", batch=batch)
    return floquet(phi, period=flow.period), phi, flow.n_evaluations - before


#: Largest joint-row response to a body-state perturbation, relative to the largest entry of the body columns,
#: for which :func:`_block_monodromy` takes the joints' error dynamics to be independent of the body.
JOINT_DECOUPLING = 1e-6


def _block_monodromy(batch, chart: FloquetChart, step: float, *, scheme: str = "central", base=None,
                     joint_step: float | None = None, joint_block=None):
    """The monodromy's blocks when the joints' tracking errors evolve on their own: 8 + 2 directions, not 8 + 2n.

    Under a law whose joint accelerations follow each joint's own tracking
    error (partial feedback linearization: θ̈ = θ̈_d + K_D ė + K_P e, joint by
    joint), a perturbation of the body states leaves the joints on their
    reference: Φ is block upper-triangular, [[Φ_bb, Φ_bj], [0, Φ_jj]], with
    Φ_jj block-diagonal in 2 × 2 blocks (θ_k, θ̇_k), so its eigenvalues are
    those of Φ_bb and of each joint's block. The 8 body columns come from
    finite differences as in the full matrix (their joint rows must be zero:
    :data:`JOINT_DECOUPLING`, checked, else None and the caller forms the full
    matrix); every joint's block from two more differences that perturb all
    joint angles, then all joint rates, at once.

    Parameters
    ----------
    batch : callable
        ``batch([(dx, None), ...])`` -> the perturbations δx(T) = x(T) − x0 after one period
        ((m,) each, or an exception instance).
    chart : FloquetChart
    step : float
        Perturbation of every body state (absolute, in the chart's units).
    scheme : {"central", "forward"}
        Central differences: 2 (8 + 2) flows. Forward differences: 8 + 2 flows from ``base``.
    joint_step : float, optional
        Perturbation of the joint angles and rates (default ``step``). The joints' error dynamics are
        linear under the law this applies to, so their differences have no truncation error and a
        larger step only lowers the integration noise in them.
    base : (m,) ndarray, optional
        For ``forward``: δx(T) of the unperturbed flow (flown in the same batch when None: one more flow).
    joint_block : (2n, 2n) ndarray, optional
        The joints' rows and columns of the matrix, known already (the joints' error dynamics under
        the law, e.g. from another orbit with the same law, gains and period): the 2 joint directions
        are not flown, and only the body columns are formed (8 flows, forward from ``base``).

    Returns
    -------
    phi : (m, m) ndarray
        The monodromy matrix with its joint-to-body block Φ_bj NaN (not formed).
    known : (m, m) ndarray
        The same with Φ_bj zero: its eigenvalues are the multipliers; the
        eigenvectors of the joint modes lack their body components.
    None when the body columns move the joints.
    """
    m, nb = chart.size, chart.n_base
    th, thd = chart.theta, chart.theta_dot
    dirs = []
    for i in range(nb):
        d = np.zeros(m)
        d[i] = 1.0
        dirs.append(d)
    if joint_block is not None:
        joint_block = np.asarray(joint_block, dtype=float)
        if joint_block.shape != (m - nb, m - nb) or not np.all(np.isfinite(joint_block)):
            raise ValueError(f"the joints' block must be a finite ({m - nb}, {m - nb}) matrix")
    for sl in (th, thd) if joint_block is None else ():
        d = np.zeros(m)
        d[sl] = 1.0
        dirs.append(d)
    hs = [step] * nb + [step if joint_step is None else joint_step] * (len(dirs) - nb)
    if scheme == "central":
        points = [(sign * h * d, None) for h, d in zip(hs, dirs) for sign in (1.0, -1.0)]
    elif scheme == "forward":
        points = [(h * d, None) for h, d in zip(hs, dirs)] + ([(np.zeros(m), None)] if base is None else [])
    else:
        raise ValueError(f"unknown finite-difference scheme {scheme!r} (central or forward)")
    finals = batch(points)
    for out in finals:
        if isinstance(out, Exception):
            raise out
        if not np.all(np.isfinite(out)):
            raise ValueError("a perturbed flight of the monodromy returned non-finite states")
    if scheme == "central":
        cols = [(finals[2 * k] - finals[2 * k + 1]) / (2.0 * h) for k, h in enumerate(hs)]
    else:
        x_base = finals[len(dirs)] if base is None else np.asarray(base, dtype=float)
        cols = [(finals[k] - x_base) / h for k, h in enumerate(hs)]
    body = np.column_stack(cols[:nb])
    if np.abs(body[nb:]).max() > JOINT_DECOUPLING * max(1.0, np.abs(body[:nb]).max()):
        return None
    known = np.zeros((m, m))
    known[:, :nb] = body
    if joint_block is not None:
        known[nb:, nb:] = joint_block
    else:
        angle, rate = cols[nb], cols[nb + 1]
        for k in range(chart.n):
            a, r = th.start + k, thd.start + k
            known[a, a], known[r, a] = angle[a], angle[r]
            known[a, r], known[r, r] = rate[a], rate[r]
    phi = known.copy()
    phi[:nb, nb:] = np.nan
    return phi, known


def floquet_multipliers(scenario, parameters: dict, p0, v0, *, step: float = FLOQUET_STEP,
                        workers: int | None = None, xf0=None):
    """Floquet multipliers of the orbit through (p0, v0): eigenvalues of the monodromy matrix.

    The monodromy matrix is formed by central finite differences of the
    one-period flow map in the states [u, v, w, p, q, r, Φ, Θ, θ, θ̇] with
    the step ``step`` (default :data:`FLOQUET_STEP`, chosen for the flights'
    default tolerances); for the prescribed-motion law the joint states are
    not free and are left out. With ``xf0`` (the aerodynamic lag states of the
    orbit at t = 0, e.g. ``TrimResult.xf0``) the lag states are states of the
    monodromy matrix too, after the others; without it they start every
    flight from their quasi-steady equilibrium. The perturbed flights run in
    parallel on ``workers`` threads.

    Returns
    -------
    multipliers : (m,) complex ndarray
        Sorted by decreasing modulus.
    monodromy : (m, m) ndarray
    """
    result, phi, _ = _floquet(FlightFlow(scenario, workers=workers), parameters, p0, v0, step=step,
                              xf0=None if xf0 is None else np.asarray(xf0, dtype=float))
    return result.multipliers, phi
