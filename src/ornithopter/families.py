"""Every trimmed flight of a scenario: the orbit search, continuation in a scenario parameter, the trim's choice.

A scenario can have several periodic level-flight orbits (docs/orbits.md). This module hands the
trim's shooting problem (:mod:`ornithopter.trim`, stage 1: the joints on their reference, unknowns
the initial body-axis u, w [m/s], pitch rate q [rad/s], pitch attitude Θ [rad] and the two free
trim parameters; residuals the periodicity of u, w, q, Θ and the mean airspeed and climb-rate
errors) to the generic functions of :mod:`ornithopter.continuation`:

:func:`find_trims`
    many starts over a box of the unknowns plus deflation
    (:func:`~ornithopter.continuation.find_orbits`); every orbit found is then trimmed from
    itself with the scenario's own law (:func:`~ornithopter.trim.trim` with the orbit as its
    guess: the final stage and the full Floquet multipliers, lateral and lag states included),
    and flown for one recorded period for its mean joint power and the five orbit metrics
    (:data:`ornithopter.metrics.ORBIT_METRICS`). The orbits are sorted by power.
:func:`continue_trim`
    pseudo-arclength continuation (:func:`~ornithopter.continuation.continue_orbit`) of one
    orbit in a registry parameter (:mod:`ornithopter.scenario.parameters`: airspeed,
    frequency, stroke amplitude, tail incidence, CG, ...), both ways from the scenario's value
    to the ends of the range, with folds, period doublings and Neimark–Sacker points located
    and, at a period doubling, the period-2 family followed
    (:func:`~ornithopter.continuation.switch_branch`).
:func:`trim_selected`
    the trim the scenario's ``[trim] select`` rule chooses (:func:`ornithopter.trim.select_orbit`).

Multipliers along a branch are those of the shooting Jacobian: the longitudinal monodromy
matrix in (u, w, q, Θ) with the joints on their reference, four per point, free with the
corrector. They detect the bifurcations of the longitudinal orbit. The full multipliers
(lateral states, joints) cost a monodromy matrix each (2 × 16 flights for the paper's vehicle)
and are computed at the branch's start and at its special points only.

Continuation follows the stage-1 orbit, which is the scenario's own for the laws of exact
tracking (``prescribed``, ``partial_feedback_linearization``) with a quasi-steady model; other
scenarios are refused (``control.law``, ``aero.model``). The orbit search takes any scenario.
"""

from __future__ import annotations

import math
import time as _time
from collections import OrderedDict
from dataclasses import dataclass, field

import numpy as np

from .continuation import continue_orbit, find_orbits, switch_branch
from .errors import InputError
from .layout import V_Q, V_U, V_W
from .metrics import ORBIT_METRICS, flight_metrics
from .scenario import FlightSetup
from .scenario.parameters import resolve, with_values
from .sim import simulate_many
from .trim import (N_OUT, STEP, FlightFlow, PeriodicShooting, TrimError, TrimResult, floquet_multipliers, joints_on_reference,
                   select_orbit, start_parameters, trim)

__all__ = ["find_trims", "continue_trim", "trim_selected", "TrimSearch", "TrimOrbit", "TrimBranch"]

#: The orbit state unknowns of the search, in the shooting chart's order.
STATE_NAMES = ("u", "w", "q", "pitch")

#: Output samples per period of the flights the metrics and the figures are computed from.
SAMPLES = 128

#: Newton iterations of each solve of the search (a start that has not converged by then is given up).
SEARCH_ITERATIONS = 10

#: Deflated solves of the search seeded next to each orbit found (besides those from a start that found a new
#: orbit or failed): none. On the paper scenario (32 starts) two per orbit and 15 iterations cost 4647 flights,
#: none and 10 iterations 3639, both finding the same two orbits.
NEIGHBOURS = 0

#: Typical sizes of the continuation's unknowns u, w [m/s], q [rad/s], Θ [rad] (the parameters': see
#: :func:`_unit`): the arclength weighs them alike.
STATE_UNIT = (1.0, 1.0, 1.0, 0.1)

#: One-period flights a shooting problem keeps (the recent ones: asked for again, they are not flown again).
FLIGHT_CACHE = 64

#: Accuracy of a located special point of a branch without branch switching, along the branch in the unknowns
#: divided by their typical sizes (:func:`_unit`: 1 m/s in airspeed over a 5 m/s range; 1e-3 m/s at most):
#: above the forward-difference noise of the test functions, which the location then uses. With switching,
#: the points are located to the continuation's tight default (central differences): a period-2 family starts
#: well only from an accurate doubling (1.6e-5 m/s off, the period-2 steps of the paper branch at 5.975 m/s
#: came out five times shorter).
LOCATE_TOL = 1e-3

#: Point types of a branch table (the generic ones; ``start`` the orbit continued from).
POINT_TYPES = ("start", "regular", "fold", "period_doubling", "neimark_sacker", "end")


# ------------------------------------------------------------------------------------------- shooting problem

class _SharedFlow(FlightFlow):
    """The one-period flights of one parameter value, their setups built by the problem (derived across values)."""

    def __init__(self, scenario, problem, value, **kw):
        super().__init__(scenario, **kw)
        self._problem, self._value = problem, value

    def setup(self, params: dict):
        return self._problem.setup(self.scenario, self._value, params)


class _Problem:
    """The stage-1 shooting problem of a scenario as a flow map, with an optional scenario parameter in ``params``.

    ``params`` holds the free trim parameters and, with ``parameter``, that registry parameter's value:
    each value gets its own scenario (``with_values``) and flows (a few recent ones are kept). Every flight
    setup is derived from the previous one (``FlightSetup.build(..., base=)``, equal to a fresh build), across
    parameter values too, and the last :data:`FLIGHT_CACHE` flights are kept: a flight asked for again (the
    start of the second run of a continuation, its Jacobian's stencil) is not flown again.
    """

    def __init__(self, scenario, *, parameter: str | None = None, workers=None, on_flow=None):
        self.scenario = scenario
        self.parameter = parameter
        self.free = tuple(scenario.trim_free)
        self.workers = workers
        self.on_flow = on_flow
        self.n_evaluations = 0
        self._shoots: OrderedDict = OrderedDict()
        self._setups: OrderedDict = OrderedDict()
        self._base = None
        self._flights: OrderedDict = OrderedDict()

    def _counted(self, n):
        self.n_evaluations += n
        if self.on_flow is not None:
            self.on_flow(n)

    def scenario_at(self, value=None):
        """The scenario with the continuation parameter at ``value`` (the scenario itself without one)."""
        if self.parameter is None or value is None:
            return self.scenario
        return with_values(self.scenario, {self.parameter: float(value)}, key="parameter")

    def setup(self, scenario, value, params):
        """(FlightSetup, Simulator) of the flights at the parameter ``value`` (``scenario``) and trim parameters."""
        key = (value, *(float(params[k]) for k in self.free))
        if key not in self._setups:
            st = FlightSetup.build(scenario, {k: float(params[k]) for k in self.free}, base=self._base)
            self._base = st
            self._setups[key] = (st, st.simulator())
            if len(self._setups) > 16:
                self._setups.popitem(last=False)
        else:
            self._setups.move_to_end(key)
        return self._setups[key]

    def shooting(self, params) -> PeriodicShooting:
        value = None if self.parameter is None else float(params[self.parameter])
        if value not in self._shoots:
            flow = _SharedFlow(joints_on_reference(self.scenario_at(value)), self, value, workers=self.workers,
                               on_flow=self._counted)
            self._shoots[value] = PeriodicShooting(flow, joints=False)
            if len(self._shoots) > 6:
                self._shoots.popitem(last=False)
        else:
            self._shoots.move_to_end(value)
        return self._shoots[value]

    def trim_params(self, params) -> dict:
        return {k: float(params[k]) for k in self.free}

    def __call__(self, x, params):
        out = self.batch([(x, params)])[0]
        if isinstance(out, Exception):
            raise out
        return out

    def extra(self, x0, xT, params, aux):
        return self.shooting(params).extra(x0, xT, params, aux)

    def batch(self, points):
        """Flights of many (x, params), every parameter value in one parallel batch (as ``FlightFlow.run_many``)."""
        out: list = [None] * len(points)
        jobs, owners = [], []
        for k, (x, params) in enumerate(points):
            key = (np.asarray(x, dtype=float).tobytes(), tuple(sorted((n, float(v)) for n, v in params.items())))
            if key in self._flights:
                self._flights.move_to_end(key)
                out[k] = self._flights[key]
                continue
            try:
                shoot = self.shooting(params)
                tp = self.trim_params(params)
                p0, v0 = shoot.initial(np.asarray(x, dtype=float), tp)
                st, sim = shoot.flow.setup(tp)
            except InputError as exc:  # the parameter or a trim parameter left its domain
                out[k] = exc
                continue
            sc = shoot.flow.scenario
            jobs.append((sim, sim.initial_state(p0, v0, 0.0), (0.0, sc.period),
                         {"method": st.method, "envelope": st.envelope(), "output_dt": sc.period / N_OUT,
                          "rtol": sc.rtol, "atol": sc.atol}))
            owners.append((k, shoot, key))
        if jobs:
            for (k, shoot, key), res in zip(owners, simulate_many(jobs, workers=self.workers, record=False)):
                out[k] = ((shoot.state(res.p[-1], res.v[-1]), res) if res.completed else
                          RuntimeError(f"the one-period flight stopped: {res.reason}"))
                self._flights[key] = out[k]
                if len(self._flights) > FLIGHT_CACHE:
                    self._flights.popitem(last=False)
            self._counted(len(jobs))
        return out

    def initial(self, x, params):
        """(p0, v0) of the unknowns x (joints on their reference)."""
        return self.shooting(params).initial(np.asarray(x, dtype=float), self.trim_params(params))


def _state_of(tr: TrimResult) -> np.ndarray:
    return np.array([tr.v0[V_U], tr.v0[V_W], tr.v0[V_Q], tr.pitch])


def _orbit_flights(cases, *, workers=None, samples: int = SAMPLES):
    """Recorded flights of each ``(scenario, parameters, p0, v0, xf0[, periods])`` over its periods (default one).

    Returns SimResults (an exception instance where one fails), ``samples`` per period.
    """
    jobs, index, out = [], [], []
    for sc, params, p0, v0, xf0, *rest in cases:
        periods = int(rest[0]) if rest else 1
        try:
            st = sc.setup(params)
            sim = st.simulator()
            y0 = sim.initial_state(p0, v0, 0.0, xf0=xf0)
        except (InputError, ValueError) as exc:
            out.append(exc)
            continue
        out.append(None)
        index.append(len(out) - 1)
        jobs.append(((sim, y0, (0.0, periods * sc.period), {"method": st.method, "envelope": st.envelope(),
                                                    "output_dt": sc.period / samples, "rtol": sc.rtol,
                                                    "atol": sc.atol}), st))
    if jobs:
        results = simulate_many([job for job, _ in jobs], workers=workers, record=True)
        for k, res in zip(index, results):
            out[k] = res if res.completed else RuntimeError(f"the one-period flight stopped: {res.reason}")
    return out


def _metrics(sc, res, samples: int = SAMPLES, periods: int = 1) -> tuple[float, dict]:
    """(mean joint power [W], the five orbit metrics) of a recorded orbit of ``periods`` flap periods."""
    if isinstance(res, Exception):
        return float("nan"), {k: float("nan") for k in ORBIT_METRICS}
    vehicle = sc.vehicle
    stroke = [vehicle.joint_index(j) for j in (vehicle.stroke.joints if vehicle.stroke else ())]
    window = np.arange(res.t.size) <= samples * periods
    m = flight_metrics(res, window, periodic=True, wind_i=sc.wind, stroke_joints=stroke,
                       names=(*ORBIT_METRICS, "joint_mean_power_W"))
    power = float(sum(m.pop("joint_mean_power_W").values()))
    return power, m


def _bar(progress: bool, total: int, desc: str, unit: str):
    if not progress:
        return None
    from tqdm.auto import tqdm

    return tqdm(total=total, desc=desc, unit=unit, leave=False, disable=None)


# ------------------------------------------------------------------------------------------------ the search

def default_bounds(scenario) -> dict:
    """The box the orbit search draws its starts from: name -> (low, high).

    u ∈ [0.6 V, 1.1 V], w ∈ [−0.3 V, 0.5 V] [m/s], q ∈ [−4, 4] rad/s, Θ ∈ [−0.3, 0.6] rad
    for the scenario's airspeed V; an angle parameter [rad] from 0.3 rad below to 0.4 rad above
    its starting value s, any other from s − |s| to s + 2.5 |s| (±1 when s is 0).
    """
    from .scenario.parameters import trim_parameter

    V = float(scenario.airspeed)
    out = {"u": (0.6 * V, 1.1 * V), "w": (-0.3 * V, 0.5 * V), "q": (-4.0, 4.0), "pitch": (-0.3, 0.6)}
    for name, start in start_parameters(scenario).items():
        if trim_parameter(name).unit == "rad":
            out[name] = (start - 0.3, start + 0.4)
        elif start == 0.0:
            out[name] = (-1.0, 1.0)
        else:
            out[name] = (start - abs(start), start + 2.5 * abs(start))
    return out


def _bounds(scenario, bounds) -> dict:
    if len(scenario.trim_free) != 2:
        raise InputError("trim.free", list(scenario.trim_free), "the orbit search needs exactly two free trim "
                                                                "parameters (for the mean airspeed and climb rate)")
    names = (*STATE_NAMES, *scenario.trim_free)
    box = default_bounds(scenario)
    for key, pair in dict(bounds or {}).items():
        if key not in names:
            raise InputError(f"bounds.{key}", pair, f"unknown unknown of the search (use {', '.join(names)})")
        try:
            lo, hi = (float(v) for v in pair)
        except (TypeError, ValueError):
            raise InputError(f"bounds.{key}", pair, "must be a pair (low, high) of numbers") from None
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise InputError(f"bounds.{key}", pair, "must be finite with low < high")
        box[key] = (lo, hi)
    return box


@dataclass(frozen=True, eq=False)
class TrimOrbit:
    """One trimmed orbit of a search.

    Attributes
    ----------
    trim : TrimResult
        The orbit trimmed with the scenario's law (full Floquet multipliers when computed).
    power : float [W]
        Mean joint power over a period, summed over the joints.
    metrics : dict of str to float
        The five orbit metrics (:data:`ornithopter.metrics.ORBIT_METRICS`, SI units).
    hits : int
        Starts whose undeflated iteration reached the orbit.
    basin_share : float
        hits / starts.
    found_by : str
        ``"start"`` or ``"deflation"``.
    longitudinal_multipliers : (4,) complex ndarray
        Multipliers of the shooting Jacobian (u, w, q, Θ with the joints on their reference).
    flight : SimResult or None
        The recorded period (``SAMPLES`` samples) the power and metrics come from.
    """

    trim: TrimResult
    power: float
    metrics: dict
    hits: int
    basin_share: float
    found_by: str
    longitudinal_multipliers: np.ndarray
    flight: object = None

    @property
    def state(self) -> dict:
        """dict: the initial u, w [m/s], q [rad/s] and pitch [rad]."""
        return dict(zip(STATE_NAMES, (float(v) for v in _state_of(self.trim))))

    @property
    def stable(self) -> bool:
        """bool: every Floquet multiplier (the full set when computed) inside the unit circle."""
        mu = self.multipliers
        return bool(np.all(np.abs(mu) < 1.0))

    @property
    def multipliers(self) -> np.ndarray:
        """(m,) complex ndarray: the full Floquet multipliers when computed, else the longitudinal ones."""
        fm = self.trim.floquet_multipliers
        return self.longitudinal_multipliers if fm is None else fm

    def to_dict(self) -> dict:
        """JSON-friendly record (what ``orbits.json`` lists)."""
        tr = self.trim
        mu = self.multipliers
        return {
            "parameters": dict(tr.parameters),
            "initial_state": {**self.state,
                              "p0": [float(v) for v in tr.p0], "v0": [float(v) for v in tr.v0],
                              "lag_states": None if tr.xf0 is None else [float(v) for v in tr.xf0]},
            "residual": float(tr.residual),
            "floquet_multipliers": [[float(z.real), float(z.imag)] for z in mu],
            "floquet_moduli": [float(abs(z)) for z in mu],
            "floquet_states": list(tr.floquet_states) if tr.floquet_multipliers is not None else list(STATE_NAMES),
            "longitudinal_multipliers": [[float(z.real), float(z.imag)] for z in self.longitudinal_multipliers],
            "stable": self.stable,
            "mean_joint_power_W": self.power,
            "metrics": dict(self.metrics),
            "hits": int(self.hits),
            "basin_share": float(self.basin_share),
            "found_by": self.found_by,
        }


@dataclass(frozen=True, eq=False)
class TrimSearch:
    """Every orbit :func:`find_trims` found, sorted by mean joint power.

    Attributes
    ----------
    scenario : Scenario
    orbits : list of TrimOrbit
    n_starts : int
    bounds : dict
        name -> (low, high), the search box.
    n_evaluations : int
        One-period flights used.
    wall_time : float [s]
    failed : list of str
        Why an orbit of the shooting problem could not be trimmed with the scenario's law (rare).
    """

    scenario: object
    orbits: list
    n_starts: int
    bounds: dict
    n_evaluations: int
    wall_time: float
    failed: list = field(default_factory=list)

    def __len__(self) -> int:
        return len(self.orbits)

    def to_dicts(self) -> list:
        """The orbits as JSON-friendly records (``orbits.json``)."""
        return [o.to_dict() for o in self.orbits]

    def to_pandas(self):
        """One row per orbit: state, parameters, power, metrics, stability, largest modulus, hits, basin share."""
        import pandas as pd

        rows = []
        for k, o in enumerate(self.orbits):
            rows.append({"orbit": k, **o.state, **o.trim.parameters, "mean_joint_power_W": o.power, **o.metrics,
                         "stable": o.stable, "max_abs_multiplier": float(np.max(np.abs(o.multipliers))),
                         "hits": o.hits, "basin_share": o.basin_share, "residual": o.trim.residual})
        return pd.DataFrame(rows)

    def select(self, rule: str, nearest=None) -> TrimResult:
        """The trim the rule chooses (:func:`ornithopter.trim.select_orbit`), its ``selection`` filled in.

        ``first`` is the orbit of the largest basin (the one most starts reach).
        """
        if not self.orbits:
            raise TrimError(f"the orbit search of scenario {self.scenario.name!r} found no orbit "
                            f"({self.n_starts} starts)")
        cands = [{"power": o.power, "max_modulus": float(np.max(np.abs(o.multipliers))),
                  "values": {**o.state, **o.trim.parameters}} for o in self.orbits]
        if rule == "first":
            k = int(np.argmax([o.hits for o in self.orbits]))
        else:
            scale = {k: hi - lo for k, (lo, hi) in self.bounds.items()}
            k = select_orbit(cands, rule, nearest=nearest, scale=scale)
        import dataclasses

        return dataclasses.replace(self.orbits[k].trim, selection={"rule": rule, "orbits_found": len(self.orbits),
                                                                   "index": k})

    def plot(self, ax=None):
        """Pitch phase portraits (Θ against q over one period) of every orbit; returns the Figure."""
        from matplotlib.figure import Figure

        if ax is None:
            fig = Figure(figsize=(5.0, 4.0))
            ax = fig.add_subplot()
        else:
            fig = ax.figure
        for k, o in enumerate(self.orbits):
            if o.flight is None or isinstance(o.flight, Exception):
                continue
            eul = np.asarray(o.flight.euler)
            v = np.asarray(o.flight.v)
            ax.plot(eul[:, 1], v[:, V_Q], color=f"C{k % 10}", ls="-" if o.stable else "--",
                    label=f"orbit {k}: {o.power:.2f} W")
        ax.set_xlabel("pitch Θ [rad]")
        ax.set_ylabel("pitch rate q [rad/s]")
        if self.orbits:
            ax.legend(fontsize="small")
        return fig


def find_trims(scenario, *, starts: int | None = None, seed: int = 0, bounds=None, workers: int | None = None,
               progress: bool = False, floquet: bool = True) -> TrimSearch:
    """Every periodic orbit of a scenario's trim problem in a box of its unknowns.

    Parameters
    ----------
    scenario : Scenario
    starts : int, optional
        Starting points (a scrambled Sobol design over the box; default ``[trim] starts``, 32).
    seed : int
        Seed of the design.
    bounds : mapping of str to (float, float), optional
        Bounds of some unknowns, replacing :func:`default_bounds`: ``u``, ``w`` [m/s], ``q``
        [rad/s], ``pitch`` [rad] and the free trim parameters.
    workers : int, optional
        Threads of the parallel flights (default: the machine's cores).
    progress : bool
        Progress bar (one step per start).
    floquet : bool
        Full Floquet multipliers of each orbit.

    Returns
    -------
    TrimSearch

    Raises
    ------
    InputError
        Bad bounds or starts, before any flight.
    """
    wall0 = _time.perf_counter()
    n_starts = scenario.trim_starts if starts is None else starts
    if isinstance(n_starts, bool) or not isinstance(n_starts, (int, np.integer)) or n_starts < 1:
        raise InputError("starts", n_starts, "must be a positive integer")
    box = _bounds(scenario, bounds)
    names = (*STATE_NAMES, *scenario.trim_free)
    lower = np.array([box[k][0] for k in names])
    upper = np.array([box[k][1] for k in names])
    problem = _Problem(scenario, workers=workers)
    params = start_parameters(scenario)
    x0 = 0.5 * (lower[:4] + upper[:4])
    bar = _bar(progress, int(n_starts), "orbit search", " starts")
    done = [0]

    def step(k, n, _bar=bar):
        if _bar is not None:
            _bar.update(k - done[0])
        done[0] = k

    try:
        search = find_orbits(problem, x0, lower=lower, upper=upper, params=params, free_params=list(scenario.trim_free),
                             extra=problem.extra, starts=int(n_starts), seed=seed, tol=0.1 * scenario.trim_tolerance,
                             max_iter=SEARCH_ITERATIONS, step=STEP, batch=problem.batch, progress=step,
                             jacobian="broyden", deflation="new", neighbours=NEIGHBOURS)
    finally:
        if bar is not None:
            bar.close()
    trims, failed, found = [], [], []
    n_eval = problem.n_evaluations
    for orbit in search.orbits:
        x = np.asarray(orbit.x0, dtype=float)
        guess = {**dict(zip(STATE_NAMES, (float(v) for v in x))), **problem.trim_params(orbit.params)}
        try:
            tr = trim(scenario, guess=guess, floquet=floquet, workers=workers)
        except TrimError as exc:
            failed.append(str(exc))
            continue
        n_eval += tr.n_evaluations
        trims.append(tr)
        found.append(orbit)
    flights = _orbit_flights([(scenario, tr.parameters, tr.p0, tr.v0, tr.xf0) for tr in trims], workers=workers)
    n_eval += len(trims)
    orbits = []
    for tr, orbit, res in zip(trims, found, flights):
        power, metrics = _metrics(scenario, res)
        orbits.append(TrimOrbit(trim=tr, power=power, metrics=metrics, hits=int(orbit.hits),
                                basin_share=float(orbit.basin_share), found_by=orbit.found_by,
                                longitudinal_multipliers=np.asarray(orbit.multipliers),
                                flight=None if isinstance(res, Exception) else res))
    orbits.sort(key=lambda o: (math.inf if math.isnan(o.power) else o.power))
    return TrimSearch(scenario=scenario, orbits=orbits, n_starts=int(n_starts), bounds=box, n_evaluations=n_eval,
                      wall_time=_time.perf_counter() - wall0, failed=failed)


def trim_selected(scenario, *, floquet: bool = True, progress: bool = False, workers: int | None = None,
                  rule: str | None = None) -> TrimResult:
    """The trim the scenario's ``[trim] select`` rule (or ``rule``) chooses.

    ``first`` is :func:`ornithopter.trim.trim` as it always was (the orbit reached from the
    cycle-averaged guess, no search); ``stable``, ``min_power`` and ``nearest`` search for every
    orbit (:func:`find_trims`, ``[trim] starts``) and choose one (:func:`ornithopter.trim.select_orbit`:
    the stable one of least power, else the least unstable; the least power; the nearest to
    ``[trim] nearest``, each difference in units of the search box). ``TrimResult.selection``
    records the rule and the number of orbits found.

    Raises
    ------
    TrimError
        No trim (no orbit found).
    """
    rule = scenario.trim_select if rule is None else rule
    if rule == "first":
        return trim(scenario, floquet=floquet, progress=progress, workers=workers)
    search = find_trims(scenario, workers=workers, progress=progress, floquet=True)
    return search.select(rule, nearest=scenario.trim_nearest)


# ------------------------------------------------------------------------------------------------ the branch

@dataclass(frozen=True, eq=False)
class TrimBranch:
    """A family of trimmed orbits along one scenario parameter (:func:`continue_trim`).

    Attributes
    ----------
    parameter : str
        The registry name of the continuation parameter.
    unit : str
    rows : list of dict
        One per point, in branch order (both directions joined at the start; a period-2 branch
        after): the parameter, the unknowns, the longitudinal multipliers, stability, mean joint
        power [W], the five orbit metrics (over the orbit's period: two flap periods on a period-2
        family), the point type, the branch (0 the orbit's family, 1, 2, ... period-2 families
        switched onto) and the leg (``down``, ``up``: the run that left the start towards lower or
        higher values, which may turn at a fold; ``period_2``).
    bifurcations : list of dict
        ``type``, ``parameter_value``, ``leg``, ``multiplier`` [re, im], ``branch``, ``state``,
        ``parameters`` and ``floquet_multipliers`` (the full set at the point).
    stop_reason : str or None
        Why a branch ended before its range's end; None when every one reached it.
    start : TrimResult
        The orbit continued.
    n_evaluations : int
    wall_time : float [s]
    branches : list
        The :class:`ornithopter.continuation.Branch` objects (down, up, period-2 ...).
    """

    parameter: str
    unit: str
    rows: list
    bifurcations: list
    stop_reason: str | None
    start: TrimResult
    n_evaluations: int
    wall_time: float
    branches: list = field(default_factory=list)

    @property
    def complete(self) -> bool:
        """bool: every branch reached an end of the range."""
        return self.stop_reason is None

    def to_pandas(self):
        """The branch table (``branch.csv``): one row per point."""
        import pandas as pd

        return pd.DataFrame(self.rows)

    def plot(self, y: str = "mean_joint_power_W", ax=None):
        """Bifurcation diagram: the parameter against a column, stable solid, unstable dashed, special points marked."""
        from matplotlib.figure import Figure

        frame = self.to_pandas()
        if y not in frame.columns:
            raise InputError("y", y, f"must be a column of the branch table ({', '.join(frame.columns)})")
        if ax is None:
            fig = Figure(figsize=(6.0, 4.0))
            ax = fig.add_subplot()
        else:
            fig = ax.figure
        _draw_branch(ax, frame, self.parameter, y)
        ax.set_xlabel(f"{self.parameter} [{self.unit}]")
        ax.set_ylabel(y)
        return fig


#: Markers of the special points in a bifurcation diagram.
MARKERS = {"fold": ("s", "C3"), "period_doubling": ("D", "C2"), "neimark_sacker": ("o", "C1"), "start": ("*", "k")}


def _draw_branch(ax, frame, parameter: str, y: str) -> None:
    """Draw a branch table on axes: each branch's stable runs solid, unstable dashed, special points marked."""
    for b, part in frame.groupby("branch", sort=True):
        lam = part[parameter].to_numpy(float)
        val = part[y].to_numpy(float)
        stable = part["stable"].to_numpy(bool)
        color = f"C{int(b) % 10}" if b else "C0"
        start = 0
        for k in range(1, lam.size + 1):
            if k == lam.size or stable[k] != stable[start]:
                stop = min(k + 1, lam.size)
                ax.plot(lam[start:stop], val[start:stop], color=color, ls="-" if stable[start] else "--",
                        lw=1.6 if stable[start] else 1.0)
                start = k
    for kind, (marker, color) in MARKERS.items():
        chosen = frame["point_type"].to_numpy() == kind
        if chosen.any():
            ax.scatter(frame[parameter].to_numpy(float)[chosen], frame[y].to_numpy(float)[chosen], marker=marker,
                       color=color, zorder=3, label=kind.replace("_", " "))
    ax.legend(fontsize="small")


def _unit(scenario, lo: float, hi: float) -> np.ndarray:
    """Typical sizes of (u, w, q, Θ, the free parameters, λ): an angle parameter 0.05 rad, another a third of its
    starting value (0.1 when 0), λ a fifth of the range."""
    from .scenario.parameters import trim_parameter

    sizes = list(STATE_UNIT)
    for name, start in start_parameters(scenario).items():
        sizes.append(0.05 if trim_parameter(name).unit == "rad" else (abs(start) / 3.0 if start else 0.1))
    return np.array([*sizes, (hi - lo) / 5.0])


def check_continuation(scenario, parameter: str, lo: float, hi: float):
    """Check a continuation's input before any work: (Parameter, start value).

    Raises
    ------
    InputError
        ``parameter`` not in the registry or a free trim parameter (key ``parameter``); an empty
        or non-finite range, or one that excludes the scenario's value (key ``range``); a law or
        model continuation does not follow (``control.law``, ``aero.model``).
    """
    p = resolve(scenario, parameter, key="parameter")
    if len(scenario.trim_free) != 2:
        raise InputError("trim.free", list(scenario.trim_free), "continuation needs exactly two free trim parameters")
    if parameter in scenario.trim_free:
        raise InputError("parameter", parameter, "is a free trim parameter of the scenario (the trim solves for it); "
                                                 "continue in another one")
    if not p.settable:
        raise InputError("parameter", parameter, "names several values; continuation needs one scalar value")
    lo, hi = float(lo), float(hi)
    if not (math.isfinite(lo) and math.isfinite(hi)) or not lo < hi:
        raise InputError("range", f"{lo:g}:{hi:g}", "must be finite with LO < HI (an empty range has no branch)")
    value = p.value
    if not lo <= value <= hi:
        raise InputError("range", f"{lo:g}:{hi:g}", f"must contain the scenario's {parameter} = {value:g} "
                                                    f"{p.unit} (the branch starts there)")
    if scenario.law not in ("prescribed", "partial_feedback_linearization"):
        raise InputError("control.law", scenario.law, "continuation follows orbits with the joints on their "
                                                      "reference: use prescribed or partial_feedback_linearization")
    if scenario.aero_model not in ("quasi_steady", "none"):
        raise InputError("aero.model", scenario.aero_model, "continuation needs a model without lag states "
                                                            "(quasi_steady)")
    return p, value


def continue_trim(scenario, parameter: str, lo: float, hi: float, *, orbit=None, starts: int | None = None,
                  workers: int | None = None, progress: bool = False, step: float | None = None,
                  max_points: int = 100, switch: bool = True, floquet: bool = True) -> TrimBranch:
    """Follow a trimmed orbit of a scenario along a registry parameter from its value to both ends of [lo, hi].

    Parameters
    ----------
    scenario : Scenario
    parameter : str
        A registry name (:mod:`ornithopter.scenario.parameters`), e.g. ``flight.airspeed``,
        ``stroke.frequency``, ``stroke.amplitude``, ``joint.theta13``, ``bodies.fuselage.com[0]``.
    lo, hi : float
        The range, in the parameter's unit; it must contain the scenario's value.
    orbit : int or TrimResult, optional
        The orbit continued: the scenario's trim (default, :func:`trim_selected`), the k-th of
        :func:`find_trims` by power, or a trimmed orbit of the scenario.
    starts : int, optional
        Starts of that search.
    workers : int, optional
    progress : bool
        Progress bar (one step per point).
    step : float, optional
        First arclength step in (u, w, q, Θ, parameters, λ) divided by their typical sizes (1 m/s,
        1 m/s, 1 rad/s, 0.1 rad, 0.05 rad for an angle parameter, a third of another's starting
        value, a fifth of the range for λ); default 0.2, a fiftieth of the range in λ alone.
    max_points : int
        Most regular points each way.
    switch : bool
        Follow the period-2 family from every period doubling. The special points are then located to
        the continuation's tight default (central differences); without, to :data:`LOCATE_TOL` (forward
        differences, fewer flights).
    floquet : bool
        Full Floquet multipliers at the start and the special points.

    Returns
    -------
    TrimBranch

    Raises
    ------
    InputError
        As :func:`check_continuation`, before any flight; an ``orbit`` index beyond the orbits found.
    TrimError
        No trim to start from.
    """
    wall0 = _time.perf_counter()
    info, value0 = check_continuation(scenario, parameter, lo, hi)
    lo, hi = float(lo), float(hi)
    if orbit is None:
        start = trim_selected(scenario, floquet=False, workers=workers)
    elif isinstance(orbit, TrimResult):
        start = orbit
    else:
        k = int(orbit)
        search = find_trims(scenario, starts=starts, workers=workers, floquet=False)
        if not 0 <= k < len(search.orbits):
            raise InputError("orbit", k, f"the orbit search found {len(search.orbits)} orbit(s) (0 to "
                                         f"{len(search.orbits) - 1}, by power)")
        start = search.orbits[k].trim
    n_eval = start.n_evaluations
    bar = _bar(progress, 2 * max_points, f"continuing in {parameter}", " points")
    problem = _Problem(scenario, parameter=parameter, workers=workers)
    free = list(scenario.trim_free)
    params = {**start.parameters, parameter: value0}
    x0 = _state_of(start)
    tol = 0.1 * scenario.trim_tolerance
    common = dict(params=params, free_params=free, extra=problem.extra, tol=tol, step_fd=STEP, batch=problem.batch,
                  step=step, max_points=max_points, unit=_unit(scenario, lo, hi),
                  locate_tol=None if switch else LOCATE_TOL)
    done = [0]

    def tick(*_):
        if bar is not None:
            bar.update(1)
        done[0] += 1

    branches, labels, switch_failed, directions = [], [], [], []
    try:
        for direction in (-1, +1):
            edge = lo if direction < 0 else hi
            if value0 == edge:
                continue
            branches.append(continue_orbit(problem, x0, parameter, (lo, hi), direction=direction,
                                           callback=lambda p: (tick(), True)[1], **common))
            labels.append(0)
            directions.append(direction)
        if switch:
            for b in list(branches):
                for bif in b.bifurcations:
                    if bif.kind != "period_doubling":
                        continue
                    try:
                        branches.append(switch_branch(b, bif, problem, stop=(lo, hi), max_points=max_points // 2,
                                                      batch=problem.batch, callback=lambda p: (tick(), True)[1]))
                        labels.append(len(set(labels)))
                    except (InputError, RuntimeError, ValueError, np.linalg.LinAlgError) as exc:
                        switch_failed.append(f"no period-2 branch from the period doubling at {parameter} = "
                                             f"{bif.parameter_value:.6g}: {exc}")
    finally:
        if bar is not None:
            bar.close()
    # the branch table: the down-run reversed, then the up-run, then any period-2 family
    legs = [("down" if d < 0 else "up") for d in directions] + ["period_2"] * (len(branches) - len(directions))
    points, owners, leg_of = [], [], []
    period1 = [(b, leg) for b, lab, leg in zip(branches, labels, legs) if lab == 0]
    for k, (b, leg) in enumerate(period1):
        seq = list(b.points)
        if len(period1) == 2 and k == 0:
            seq = seq[::-1]
        elif len(period1) == 2 and k == 1:
            seq = seq[1:]  # the start, already in the down-run
        points += seq
        owners += [0] * len(seq)
        leg_of += [leg] * len(seq)
    for b, lab in zip(branches, labels):
        if lab:
            points += list(b.points)
            owners += [lab] * len(b.points)
            leg_of += ["period_2"] * len(b.points)
    # power and metrics of every point from one recorded period each (the scenario's own law)
    period_of = {lab: b.period for b, lab in zip(branches, labels)}
    cases, scen = [], []
    for pt, owner in zip(points, owners):
        sc = problem.scenario_at(pt.parameter_value)
        tp = problem.trim_params(pt.params)
        p0, v0 = problem.initial(pt.x0, pt.params)
        cases.append((sc, tp, p0, v0, None, period_of.get(owner, 1)))
        scen.append(sc)
    flights = _orbit_flights(cases, workers=workers)
    n_eval += len(cases) + problem.n_evaluations
    names = (*STATE_NAMES, *free)
    rows = []
    for pt, owner, leg, sc, res in zip(points, owners, leg_of, scen, flights):
        power, metrics = _metrics(sc, res, periods=period_of.get(owner, 1))
        mu = np.asarray(pt.multipliers)
        row = {parameter: float(pt.parameter_value), **dict(zip(names, (float(v) for v in pt.z)))}
        for j, z in enumerate(mu):
            row[f"mu{j}_re"], row[f"mu{j}_im"], row[f"mu{j}_abs"] = float(z.real), float(z.imag), float(abs(z))
        row.update(max_abs_multiplier=float(np.max(np.abs(mu))) if mu.size else float("nan"), stable=bool(pt.stable),
                   mean_joint_power_W=power, **metrics, residual=float(pt.residual),
                   point_type=("regular" if owner and pt.kind == "start" else pt.kind), branch=int(owner), leg=leg)
        rows.append(row)
    # the special points, with the full multipliers there
    bifs = []
    for b, lab, leg in zip(branches, labels, legs):
        for bif in b.bifurcations:
            rec = {"type": bif.kind, "parameter": parameter, "parameter_value": float(bif.parameter_value),
                   "leg": leg,
                   "multiplier": [float(np.real(bif.multiplier)), float(np.imag(bif.multiplier))],
                   "multiplier_modulus": float(abs(bif.multiplier)), "branch": int(lab),
                   "period": int(b.period),
                   "state": dict(zip(STATE_NAMES, (float(v) for v in np.asarray(bif.x0)[:4]))),
                   "parameters": problem.trim_params(bif.params), "floquet_multipliers": None}
            if floquet and b.period == 1:
                try:
                    sc = problem.scenario_at(bif.parameter_value)
                    p0, v0 = problem.initial(bif.x0, bif.params)
                    fm, _ = floquet_multipliers(sc, problem.trim_params(bif.params), p0, v0, workers=workers)
                    rec["floquet_multipliers"] = [[float(z.real), float(z.imag)] for z in fm]
                    n_eval += 2 * fm.size
                except (InputError, RuntimeError, ValueError):
                    pass
            bifs.append(rec)
    bifs.sort(key=lambda r: (r["branch"], r["leg"] != "down", r["parameter_value"]))
    reasons = [f"{leg}: {b.stop_reason}" if lab == 0 else f"period-2 branch {lab}: {b.stop_reason}"
               for b, lab, leg in zip(branches, labels, legs) if b.stop_reason is not None] + switch_failed
    if floquet and start.floquet_multipliers is None:
        try:
            start = trim(scenario, guess={**dict(zip(STATE_NAMES, (float(v) for v in x0))),
                                                    **start.parameters}, workers=workers)
            n_eval += start.n_evaluations
        except TrimError:
            pass
    return TrimBranch(parameter=parameter, unit=info.unit, rows=rows, bifurcations=bifs,
                      stop_reason="; ".join(reasons) if reasons else None, start=start, n_evaluations=n_eval,
                      wall_time=_time.perf_counter() - wall0, branches=branches)
