"""Output-error maximum likelihood: the model simulated against the log.

The cost is J(θ) = ½ Σ_k rₖᵀ R⁻¹ rₖ with rₖ = zₖ − ŷₖ(θ) over the chosen
channels, R = diag(σ²) the measurement-noise covariance: the given noise levels,
otherwise re-estimated from the residuals after each convergence (relaxation,
Morelli & Klein §6.3). It is minimised by Levenberg–Marquardt
(:func:`scipy.optimize.least_squares`) with output sensitivities from forward
differences of flights run in parallel (:func:`~ornithopter.sim.simulate_many`).

**Multiple shooting** (``method="output_error"``). The vehicle is unstable (a
Floquet multiplier of about −1.6 per flap), so one long simulation diverges
from the log for any parameter error. The log is split into segments of a few
flap periods, each simulated from its own initial state; the longitudinal
initial states (u, w, q, Θ, and z when altitude is logged) of every segment are
estimated with the parameters, the others are taken from the log (smoothed).

**Periodic mode** (``method="periodic"``). The log of trimmed flapping flight
is phase-averaged over its complete strokes (:func:`phase_average`) and the
model's periodic orbit is fitted to the averaged cycle: the unknowns are the
parameters and the orbit's initial state (u, w, q, Θ); the periodicity
conditions x(T) = x(0) enter as heavily weighted residuals, and the bounds use
the sensitivities along the orbit (the initial state eliminated by the implicit
function theorem). Cumulative channels (position, altitude, yaw) are compared
with their linear trend and mean removed.

**Sensor channels.** A log of ``sensors.csv`` channels (``imu_acc_z_m_s2``,
``imu_gyro_q_rad_s``, ``mocap_pitch_rad`` …) is fitted through the scenario's
``[sensors]``: the model's prediction of a channel is
:meth:`ornithopter.sensors.Sensors.measure` of the simulated segment without
noise (mount, filter, latency, sampling and hold, bias and scale included), so
the fit compares like with like. The segments are then flown on an output grid
finer than the log's by the factor nearest ``log step / [integration] output_dt``
(the sensor model's truth grid), and the first samples of each segment are left
out of the IMU channels' residuals — those within the latency plus five time
constants of the filter (5 √2 / (2π f_c) for a Butterworth's slowest pole), where
the model's filter, started at its steady state, has not yet forgotten the start.
Multiple shooting only: the periodic mode refuses sensor channels.

Cramér–Rao bounds: :func:`.common.coloured_covariance`.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import least_squares

from ..errors import InputError
from ..layout import InitialConditionChart
from ..sim import simulate_many
from .bounds import at_bound, resolve_bounds
from .common import (Identification, base_parameters, check_free, coloured_covariance, correlation_from_covariance,
                     fit_quality, log_state)
from .log import DEFAULT_CHANNELS, check_log_information  # channels fitted by default

__all__ = ["output_error"]


#: Sensor channels fitted by default when the log has none of :data:`DEFAULT_CHANNELS` (those it has).
DEFAULT_SENSOR_CHANNELS = ("imu_acc_x_m_s2", "imu_acc_z_m_s2", "imu_gyro_q_rad_s", "mocap_pitch_rad", "mocap_z_m")

#: Channels that accumulate (compared without trend and mean in the periodic mode).
CUMULATIVE = ("x_m", "y_m", "z_m", "altitude_m", "yaw_rad", "work_joint_J", "work_external_J")

#: Convergence: the cost decrease a Gauss–Newton step would still bring, ½ gᵀF⁻¹g in units of the weighted
#: cost (a remaining step of √(2 × 1e-3) ≈ 0.045 standard deviations along the worst direction).
DECREMENT_TOLERANCE = 1e-3


def gauss_newton_decrement(G_blocks, e_blocks, *, free=None) -> float:
    """½ gᵀ F⁻¹ g: the weighted-cost decrease of the Gauss–Newton step from the current estimate.

    Parameters
    ----------
    G_blocks : list of (N, c, p) ndarray
        Weighted output sensitivities ∂(ŷ/σ)/∂x.
    e_blocks : list of (N, c) ndarray
        Weighted residuals (z − ŷ)/σ.
    free : (p,) sequence of bool, optional
        Unknowns that may move (those on a bound excluded).

    Returns
    -------
    float
        Zero at a stationary point of the cost; Morelli & Klein's small cost
        change between iterations, measured without another iteration.
    """
    p = G_blocks[0].shape[2]
    keep = np.ones(p, bool) if free is None else np.asarray(free, bool)
    F = np.zeros((p, p))
    g = np.zeros(p)
    for G, e in zip(G_blocks, e_blocks):
        ok = np.isfinite(e)
        e = np.where(ok, e, 0.0)
        G = np.nan_to_num(np.where(ok[:, :, None], G, 0.0))
        F += np.einsum("kcp,kcq->pq", G, G)
        g += np.einsum("kcp,kc->p", G, e)
    if not keep.any():
        return 0.0
    Fk, gk = F[np.ix_(keep, keep)], g[keep]
    step = np.linalg.lstsq(Fk, gk, rcond=1e-12)[0]
    return float(0.5 * gk @ step)


def _channels(log, channels):
    if channels is None:
        channels = [c for c in DEFAULT_CHANNELS if c in log] or [c for c in DEFAULT_SENSOR_CHANNELS if c in log]
        if not channels:
            raise InputError("columns", log.names, f"none of the default output-error channels {list(DEFAULT_CHANNELS)}"
                             " is in the log; name channels explicitly", file=log.source)
    for c in channels:
        if c not in log:
            raise InputError.rule_only(c, f"channel to fit is not in the log (it has {log.names})",
                             file=log.source)
    return list(channels)


def _sigma(log, channels, floor_rel=1e-4):
    s = []
    for c in channels:
        y = log[c]
        scale = np.nanstd(y) if np.isfinite(y).sum() > 1 else 1.0
        s.append(max(float(log.noise.get(c, 0.0)), floor_rel * max(scale, 1e-12)))
    return np.array(s)


class _Flights:
    """Setups per parameter vector, and flights of segments in parallel."""

    def __init__(self, scenario, held, free, workers):
        self.scenario, self.held, self.free, self.workers = scenario, held, free, workers
        self.cache = {}
        self.count = 0

    def sim(self, theta):
        key = tuple(float(x) for x in theta)
        if key not in self.cache:
            if len(self.cache) > 64:
                self.cache.clear()
            st = self.scenario.setup({**self.held, **dict(zip(self.free, key))})
            self.cache[key] = (st, st.simulator())
        return self.cache[key]

    def run(self, jobs, dt):
        """jobs: list of (theta, p0, v0, t0, t1) -> list of SimResult or None (failed)."""
        flights, where = [], []
        for k, (theta, p0, v0, t0, t1) in enumerate(jobs):
            try:
                st, sim = self.sim(theta)
            except InputError:  # a step left the parameter's domain: no flight, a large residual
                continue
            where.append(k)
            flights.append((sim, sim.initial_state(p0, v0, t0), (t0, t1), {"method": st.method}))
        sc = self.scenario
        res = simulate_many(flights, workers=self.workers, output_dt=dt, rtol=sc.rtol, atol=sc.atol,
                            envelope=None)
        self.count += len(flights)
        out = [None] * len(jobs)
        for k, r in zip(where, res):
            out[k] = r
        return out


def check_channels(scenario, log, channels=None, *, periodic: bool = False) -> list[str]:
    """The channels a log-based fit will use, checked against the log and the scenario, before any work.

    Parameters
    ----------
    scenario : Scenario
    log : FlightLog
    channels : sequence of str, optional
        Default: those of :data:`DEFAULT_CHANNELS` the log has, else those of
        :data:`DEFAULT_SENSOR_CHANNELS`.
    periodic : bool
        For the periodic mode, which fits no sensor channels.

    Returns
    -------
    list of str

    Raises
    ------
    InputError
        A channel the log lacks; sensor channels without the scenario's ``[sensors]`` (or its
        ``imu``/``mocap`` table) to model them; sensor channels in the periodic mode.
    """
    from ..sensors import SENSOR_CHANNELS

    channels = _channels(log, channels)
    sensor_channels = [c for c in channels if c in SENSOR_CHANNELS]
    if periodic and sensor_channels:
        raise InputError.rule_only(sensor_channels[0], "the periodic mode fits phase-averaged states; fit sensor "
                                   "channels by output error (method output_error)", file=log.source)
    _SensorModel(scenario, channels, log)
    return channels


class _SensorModel:
    """The measurement model of sensor channels: the scenario's [sensors] without noise."""

    def __init__(self, scenario, channels, log):
        from ..sensors import IMU_CHANNELS, MOCAP_CHANNELS, SENSOR_CHANNELS, Sensors

        self.channels = [c for c in channels if c in SENSOR_CHANNELS]
        self.sensors = None
        self.fine = 1
        self.settle = 0
        if not self.channels:
            return
        if scenario.sensors is None:
            raise InputError.rule_only("sensors", f"the log's sensor channels ({', '.join(self.channels)}) need "
                                       "the [sensors] table that produced them in the scenario (their "
                                       "measurement model; docs/sensors.md)", file=scenario.file)
        self.sensors = Sensors.from_dict(scenario.sensors)
        for group, sensor, table in ((IMU_CHANNELS, self.sensors.imu, "imu"),
                                     (MOCAP_CHANNELS, self.sensors.mocap, "mocap")):
            used = [c for c in self.channels if c in group]
            if used and sensor is None:
                raise InputError.rule_only(f"sensors.{table}", f"the log's channel {used[0]} needs a "
                                           f"[sensors.{table}] table in the scenario", file=scenario.file)
        self.fine = max(1, int(round(log.dt / scenario.output_dt)))
        imu = self.sensors.imu
        if imu is not None and any(c in IMU_CHANNELS for c in self.channels):
            settle = imu.latency + (5 * math.sqrt(2) / (2 * math.pi * imu.filter_cutoff) if imu.filter_cutoff else 0.0)
            self.settle = int(math.ceil(settle / log.dt - 1e-9))
        self.imu_channels = [c for c in self.channels if c in IMU_CHANNELS]

    def mask_start(self, Z, channels):
        """Z (n, c) with the IMU channels' first samples (the filter's start) set to NaN: left out of the fit."""
        if self.settle:
            Z = Z.copy()
            for j, c in enumerate(channels):
                if c in self.imu_channels:
                    Z[:self.settle, j] = np.nan
        return Z

    def outputs(self, res, m, gravity):
        times = np.asarray(res.t)[::self.fine][:m]
        return self.sensors.measure(res, gravity=gravity, noise=False, times=times)


def _outputs(res, channels, n, detrend=False, sensor_model=None, gravity=None):
    """(n, c) model outputs on the first n output samples (NaN past a stop, all NaN without a flight)."""
    out = np.full((n, len(channels)), np.nan)
    if res is None:
        return out
    cols = res.columns()
    fine = 1 if sensor_model is None else sensor_model.fine
    m = min(n, (res.t.size - 1) // fine + 1)
    readings = sensor_model.outputs(res, m, gravity) if sensor_model is not None and sensor_model.channels else {}
    for j, c in enumerate(channels):
        y = np.asarray(readings[c] if c in readings else cols[c][::fine][:m], dtype=float)
        out[:m, j] = y
    if detrend:
        tt = res.t[:m] - res.t[0]
        for j, c in enumerate(channels):
            if c in CUMULATIVE and m > 1:
                y = out[:m, j]
                slope = (y[-1] - y[0]) / (tt[-1] if tt[-1] > 0 else 1.0)
                y = y - slope * tt
                out[:m, j] = y - y[:-1].mean()
    return out


def _remember_last(f):
    """``f(x)`` of a parameter vector, the last result kept (the optimiser asks for the same point twice)."""
    last = {}

    def g(x):
        key = x.tobytes()
        if key not in last:
            last.clear()
            last[key] = f(x)
        return last[key]

    return g


def output_error(scenario, log, free, *, channels=None, segment_periods: float = 2.0, segments: int | None = None,
                 initial_states=None, trim_result=None, start: dict | None = None, workers: int | None = None,
                 max_relaxations: int = 3, step: float = 1e-6, max_nfev: int = 60, bounds: dict | None = None,
                 progress=None) -> Identification:
    """Output-error (maximum-likelihood) estimate with multiple shooting (see the module documentation).

    Parameters
    ----------
    scenario : Scenario
        The model; starting values come from it (its trimmed flight).
    log : FlightLog
    free : sequence of str
        Parameters in the trim vocabulary.
    channels : sequence of str, optional
        Log channels fitted (default: those of :data:`DEFAULT_CHANNELS` the log has).
    segment_periods : float
        Segment length in flap periods (default 2: short against the divergence
        time of the unstable orbit).
    segments : int, optional
        Number of segments (default: as many as fit in the log).
    initial_states : sequence of str, optional
        Estimated initial states per segment, from ``u, w, q, pitch, z``
        (default: u, w, q, pitch, and z when an altitude channel is fitted).
    trim_result, start, workers
        The scenario's trim if computed; starting values overriding the
        scenario's; threads of the parallel flights.
    max_relaxations : int
        Noise re-estimation rounds (for channels without given noise).
    step : float
        Relative finite-difference step.
    max_nfev : int
        Residual evaluations per round.
    bounds : dict of str to (float, float), optional
        Bounds of the parameters overriding the physical defaults
        (:func:`~ornithopter.sysid.bounds.default_bounds`: lift scales in (0, 5],
        incidence within ±0.5 rad, ...); the initial states are unbounded. A
        parameter that ends on a bound is reported (``extra["at_bound"]``) and
        flagged not identifiable.
    progress : callable, optional
        ``progress(n_flights)`` after every batch of flights.

    Returns
    -------
    Identification
        ``converged`` is true when the optimiser met its tolerances or when the
        Gauss–Newton step left at the estimate would lower the cost by less
        than :data:`DECREMENT_TOLERANCE` (its size is then below a few percent
        of a standard deviation: the optimum is reached even if the optimiser
        ran out of evaluations).
    """
    free = check_free(scenario, free)
    channels = _channels(log, channels)
    sensor_model = _SensorModel(scenario, channels, log)  # sensor channels the scenario cannot model: refused first
    check_log_information(log, scenario, free, method="output_error", channels=channels,
                          segment_periods=segment_periods)
    T = scenario.period
    seg_len = segment_periods * T
    dt = log.dt
    n_per = int(round(seg_len / dt))
    log.require(min_duration=seg_len, min_samples=n_per + 1, what=f"output error with {segment_periods:g}-period "
                f"segments")
    n_avail = (len(log) - 1) // n_per
    n_seg = n_avail if segments is None else min(int(segments), n_avail)
    if initial_states is None:
        initial_states = ["u", "w", "q", "pitch"] + (["z"] if {"altitude_m", "z_m"} & set(channels) else [])
    ic_chart = InitialConditionChart(initial_states)  # refuses names outside layout.INITIAL_CONDITION_NAMES
    ic_names = list(ic_chart.names)
    held, start0 = base_parameters(scenario, free, trim_result=trim_result)
    if start:
        start0.update({k: float(v) for k, v in start.items() if k in start0})
    flights = _Flights(scenario, held, free, workers)
    theta0 = np.array([start0[n] for n in free])
    lower, upper = resolve_bounds(free, theta0, bounds)
    st0, _ = flights.sim(theta0)
    seg_idx = [(s * n_per, s * n_per + n_per) for s in range(n_seg)]
    base_states = [log_state(log, i0, st0.model, st0.reference, airspeed=scenario.airspeed) for i0, _ in seg_idx]
    ic0 = np.concatenate([ic_chart.from_full(p, v) for p, v in base_states])
    Z = [sensor_model.mask_start(np.column_stack([log[c][i0:i1 + 1] for c in channels]), channels)
         for i0, i1 in seg_idx]
    gravity = float(st0.model.gravity)
    npar, nic = len(free), len(ic_names)
    x0 = np.concatenate([theta0, ic0])
    sigma = _sigma(log, channels)

    def simulate(x_list, segs_list):
        jobs = []
        for x, segs in zip(x_list, segs_list):
            th = x[:npar]
            for s in segs:
                p, v = ic_chart.to_full(x[npar + s * nic:npar + (s + 1) * nic], *base_states[s])
                i0, i1 = seg_idx[s]
                jobs.append((th, p, v, float(log.t[i0]), float(log.t[i1])))
        res = flights.run(jobs, dt / sensor_model.fine)
        if progress is not None:
            progress(len(jobs))
        out, k = [], 0
        for segs in segs_list:
            d = {}
            for s in segs:
                d[s] = _outputs(res[k], channels, n_per + 1, sensor_model=sensor_model, gravity=gravity)
                k += 1
            out.append(d)
        return out

    predict = _remember_last(lambda x: simulate([x], [range(n_seg)])[0])

    def fun(x, sig):
        pred = predict(x)
        r = []
        for s in range(n_seg):
            e = (Z[s] - pred[s]) / sig
            miss = np.isnan(pred[s]) & np.isfinite(Z[s])
            e = np.where(miss, 1e3, e)  # a flight that stopped early: a large residual
            r.append(np.where(np.isfinite(e), e, 0.0).ravel())
        return np.concatenate(r)

    def sensitivities(x, sig):
        """(n_seg list of (N, c, npar + nic)) weighted output sensitivities ∂(ŷ/σ)/∂x_local."""
        base = predict(x)
        xs, segs = [], []
        hs = step * np.maximum(1.0, np.abs(x))
        for i in range(npar):
            xp = x.copy()
            xp[i] += hs[i]
            xs.append(xp)
            segs.append(range(n_seg))
        for s in range(n_seg):
            for j in range(nic):
                xp = x.copy()
                xp[npar + s * nic + j] += hs[npar + s * nic + j]
                xs.append(xp)
                segs.append([s])
        outs = simulate(xs, segs)
        G = [np.zeros((n_per + 1, len(channels), npar + nic)) for _ in range(n_seg)]
        for i in range(npar):
            for s in range(n_seg):
                G[s][:, :, i] = (outs[i][s] - base[s]) / hs[i] / sig
        k = npar
        for s in range(n_seg):
            for j in range(nic):
                G[s][:, :, npar + j] = (outs[k][s] - base[s]) / hs[npar + s * nic + j] / sig
                k += 1
        return [np.nan_to_num(g) for g in G]

    def jac(x, sig):
        G = sensitivities(x, sig)
        rows = []
        for s in range(n_seg):
            Js = np.zeros((G[s].shape[0] * G[s].shape[1], x.size))
            g = np.where(np.isfinite(Z[s])[:, :, None], G[s], 0.0).reshape(-1, npar + nic)  # left-out samples
            Js[:, :npar] = -g[:, :npar]
            Js[:, npar + s * nic:npar + (s + 1) * nic] = -g[:, npar:]
            rows.append(Js)
        return np.concatenate(rows)

    given = np.array([c in log.noise_given for c in channels])
    # stage 0: the segments' initial states alone, the parameters at their starting values (keeps the
    # first Gauss-Newton steps from trading parameter errors against poor initial states)
    def fun_ic(ic, sig):
        return fun(np.r_[theta0, ic], sig)

    def jac_ic(ic, sig):
        return jac(np.r_[theta0, ic], sig)[:, npar:]

    if nic:
        r0 = least_squares(fun_ic, ic0, jac=jac_ic, args=(sigma,), method="lm", x_scale="jac", max_nfev=10)
        x0 = np.r_[theta0, r0.x]
    res = None
    n_eval = 0
    converged = False
    lo_all = np.r_[lower, np.full(x0.size - npar, -np.inf)]
    hi_all = np.r_[upper, np.full(x0.size - npar, np.inf)]
    bounded = bool(np.isfinite(lo_all).any() or np.isfinite(hi_all).any())
    x0 = np.clip(x0, lo_all, hi_all)
    for _ in range(max(1, max_relaxations)):
        res = least_squares(fun, x0 if res is None else res.x, jac=jac, args=(sigma,),
                            method="trf" if bounded else "lm", x_scale="jac", xtol=1e-8, ftol=1e-8,
                            max_nfev=max_nfev, **({"bounds": (lo_all, hi_all)} if bounded else {}))
        n_eval += res.nfev
        pred = predict(res.x)
        r = np.concatenate([Z[s] - pred[s] for s in range(n_seg)])
        new = np.sqrt(np.nanmean(r**2, axis=0))
        new = np.where(given, sigma, np.maximum(new, 1e-6 * sigma))
        done = np.all(np.abs(new / sigma - 1) < 0.02)
        sigma = new
        converged = res.status > 0
        if done or given.all():
            break
    x = res.x
    pred = predict(x)
    G = sensitivities(x, sigma)
    E = [(Z[s] - pred[s]) / sigma for s in range(n_seg)]
    # covariance of all unknowns: assemble the block structure into one information problem
    Gfull = []
    for s in range(n_seg):
        g = np.zeros(G[s].shape[:2] + (x.size,))
        g[:, :, :npar] = G[s][:, :, :npar]
        g[:, :, npar + s * nic:npar + (s + 1) * nic] = G[s][:, :, npar:]
        Gfull.append(g)
    cov_w, cov = coloured_covariance(Gfull, E)
    cov_p, cov_wp = cov[:npar, :npar], cov_w[:npar, :npar]
    on_bound = at_bound(x[:npar], lower, upper)
    decrement = gauss_newton_decrement(Gfull, E, free=[b is None for b in on_bound] + [True] * (x.size - npar))
    converged = bool(converged or decrement < DECREMENT_TOLERANCE)
    tt = np.concatenate([log.t[i0:i1 + 1] for i0, i1 in seg_idx])
    Zc = np.concatenate(Z)
    Pc = np.concatenate([pred[s] for s in range(n_seg)])
    fit = {c: fit_quality(Zc[:, j], Pc[:, j]) for j, c in enumerate(channels)}
    ics = x[npar:].reshape(n_seg, nic)
    return Identification(
        method="output_error", converged=bool(converged), names=list(free), estimate=x[:npar],
        std=np.sqrt(np.clip(np.diag(cov_p), 0, None)), initial=theta0, correlation=correlation_from_covariance(cov_p),
        fit=fit, parameters={**held, **dict(zip(free, map(float, x[:npar])))},
        std_white=np.sqrt(np.clip(np.diag(cov_wp), 0, None)), cost=float(res.cost), iterations=n_eval,
        message=f"{res.message} (Gauss-Newton decrement {decrement:.2e})",
        time={c: tt for c in channels}, measured={c: Zc[:, j] for j, c in enumerate(channels)},
        predicted={c: Pc[:, j] for j, c in enumerate(channels)},
        extra={"segments": [[float(log.t[i0]), float(log.t[i1])] for i0, i1 in seg_idx],
               "initial_state_names": ic_names, "initial_states": ics.tolist(),
               "noise_sigma": dict(zip(channels, map(float, sigma))), "flights": flights.count,
               "bounds": {n: [float(a), float(b)] for n, a, b in zip(free, lower, upper)},
               "at_bound": dict(zip(free, on_bound)), "decrement": decrement})


def phase_average(log, period: float, *, channels=None, bins: int | None = None, phase_channel: str | None = None,
                  stroke_phase: float = 0.0):
    """Ensemble average of a log over its complete flap periods.

    Parameters
    ----------
    log : FlightLog
    period : float [s]
    channels : sequence of str, optional
        Default: all of the log's.
    bins : int, optional
        Samples per averaged cycle (default: period / log step, rounded).
    phase_channel : str, optional
        A wing-angle channel (e.g. ``theta11_rad``) to align on: the time offset
        of the log against the model's stroke b + A sin(ω t + φ) is found by a
        least-squares fit of c + a cos ωt + b sin ωt to the channel (exact for a
        sinusoidal stroke over any length of log, whole strokes or not), in
        (−T/2, T/2]. Default: the log's time is the model's.
    stroke_phase : float [rad]
        The model's stroke phase φ at t = 0 (the scenario's ``stroke.phase``).

    Returns
    -------
    t : (bins + 1,) ndarray [s]
        Phase times 0 … T (the last sample repeats the first, closing the cycle).
    mean : dict of str to (bins + 1,) ndarray
        The log interpolated (linearly) at model times k T + t over its complete cycles k, averaged.
    sem : dict of str to (bins + 1,) ndarray
        Standard error of each bin's mean.
    cycles : int
        Complete cycles averaged.
    offset : float [s]
        Model time = log time − offset.

    Examples
    --------
    A log of a sinusoidal stroke 0.3 periods late, 4.7 periods long, is aligned exactly:

    >>> from ornithopter.sysid import FlightLog
    >>> t = np.arange(0.0, 4.7, 0.01)
    >>> log = FlightLog.from_columns({"t_s": t, "theta11_rad": 0.6 * np.sin(2 * np.pi * (t - 0.3))})
    >>> tt, mean, sem, cycles, offset = phase_average(log, 1.0, phase_channel="theta11_rad")
    >>> round(offset, 9), cycles, round(float(np.max(np.abs(mean["theta11_rad"] - 0.6 * np.sin(2 * np.pi * tt)))), 3)
    (0.3, 4, 0.0)
    """
    channels = list(log.names if channels is None else channels)
    dt = log.dt
    if bins is None:
        bins = int(round(period / dt))
    offset = 0.0
    w = 2 * np.pi / period
    if phase_channel is not None:
        y = log[phase_channel]
        ok = np.isfinite(y)
        basis = np.column_stack([np.ones(ok.sum()), np.cos(w * log.t[ok]), np.sin(w * log.t[ok])])
        _, ca, cb = np.linalg.lstsq(basis, y[ok], rcond=None)[0]
        # y ≈ c + R sin(ω t + φ_log) with R sin φ_log = ca, R cos φ_log = cb; the model's is sin(ω (t − offset) + φ)
        phi_log = math.atan2(ca, cb)
        offset = float((stroke_phase - phi_log) / w)
        offset = offset - period * math.floor(offset / period + 0.5)   # in [−T/2, T/2)
    tm = log.t - offset
    tol = 0.5 * dt   # a cycle may start up to half a sample before the first logged instant
    k0 = math.ceil((tm[0] - tol) / period)
    k1 = math.floor((tm[-1] + tol) / period)
    cycles = k1 - k0
    if cycles < 1:
        raise InputError("t_s", f"{tm[-1] - tm[0]:.6g} s", f"too short for phase averaging (needs at least one "
                         f"complete flap period of {period:.6g} s)", file=log.source)
    tt = np.arange(bins + 1) * period / bins
    # model times of the averaged samples, cycle by cycle, clipped into the log (the half-sample tolerance)
    target = np.clip(((k0 + np.arange(cycles))[:, None] * period + tt[None, :-1]).ravel(), tm[0], tm[-1])
    i = np.clip(np.searchsorted(tm, target, side="right") - 1, 0, tm.size - 2)
    frac = np.clip((target - tm[i]) / (tm[i + 1] - tm[i]), 0.0, 1.0)
    mean, sem = {}, {}
    for ch in channels:
        y = np.asarray(log[ch], dtype=float)
        if ch in CUMULATIVE:
            ok = np.isfinite(y)
            if ok.sum() > 1:
                cf = np.polyfit(tm[ok], y[ok], 1)
                y = y - np.polyval(cf, tm)
        y0, y1 = y[i], y[i + 1]
        yi = np.where(frac == 0.0, y0, np.where(frac == 1.0, y1, (1.0 - frac) * y0 + frac * y1))
        yi = yi.reshape(cycles, bins)
        n = np.sum(np.isfinite(yi), axis=0)
        with np.errstate(invalid="ignore", divide="ignore"):
            m = np.where(n > 0, np.nansum(yi, axis=0) / np.maximum(n, 1), np.nan)
            dev = np.where(np.isfinite(yi), yi - m, 0.0)
            sd = np.sqrt(np.sum(dev**2, axis=0) / np.maximum(n - 1, 1))
            s = np.where(n > 1, sd / np.sqrt(np.maximum(n, 1)), np.nan)
        if ch in CUMULATIVE:
            m = m - np.nanmean(m)
        mean[ch] = np.r_[m, m[:1]]
        sem[ch] = np.r_[s, s[:1]]
    return tt, mean, sem, int(cycles), offset


def periodic_fit(scenario, log, free, *, channels=None, trim_result=None, start: dict | None = None,
                 workers: int | None = None, phase_channel: str | None = "auto", step: float = 1e-6,
                 max_nfev: int = 60, periodicity_weight: float = 1e4, progress=None) -> Identification:
    """Fit the model's periodic orbit to the phase-averaged log (see the module documentation).

    Parameters
    ----------
    scenario : Scenario
    log : FlightLog
        Trimmed flapping flight, at least one complete period.
    free : sequence of str
    channels : sequence of str, optional
        Default: those of :data:`DEFAULT_CHANNELS` the log has.
    phase_channel : str or None
        Wing-angle channel to align the log on the model's stroke; ``"auto"``:
        the first stroke joint's angle when logged, else none.
    periodicity_weight : float
        Weight of the periodicity residuals (u, w, q, Θ after one period minus
        at its start, relative to 1 m/s, 1 rad/s, 1 rad).

    Returns
    -------
    Identification
        ``extra`` holds the orbit's initial state, the cycles averaged and the offset.
    """
    free = check_free(scenario, free)
    channels = check_channels(scenario, log, channels, periodic=True)
    check_log_information(log, scenario, free, method="periodic", channels=channels)
    T = scenario.period
    vehicle = scenario.vehicle
    if phase_channel == "auto":
        phase_channel = None
        if vehicle.stroke is not None and f"{vehicle.stroke.joints[0]}_rad" in log:
            phase_channel = f"{vehicle.stroke.joints[0]}_rad"
    tt, mean, sem, cycles, offset = phase_average(log, T, channels=channels, phase_channel=phase_channel,
                                                  stroke_phase=scenario.phase)
    # the orbit's initial state starts from the scenario's trim
    from ..trim import trim

    tr = trim_result if trim_result is not None else trim(scenario, floquet=False)
    held, start0 = base_parameters(scenario, free, trim_result=tr)
    if start:
        start0.update({k: float(v) for k, v in start.items() if k in start0})
    flights = _Flights(scenario, held, free, workers)
    theta0 = np.array([start0[n] for n in free])
    npar = len(free)
    ic_chart = InitialConditionChart(("u", "w", "q", "pitch"))
    ic_names = list(ic_chart.names)
    p_base, v_base = tr.p0.copy(), tr.v0.copy()
    ic0 = ic_chart.from_full(p_base, v_base)
    Zm = np.column_stack([mean[c] for c in channels])
    n = Zm.shape[0]
    dt = T / (n - 1)
    # noise of a bin mean: the given (or estimated) sample noise over √cycles, floored by the bin scatter
    sig_sample = _sigma(log, channels)
    sem_med = np.array([np.nanmedian(sem[c]) if np.isfinite(sem[c]).any() else 0.0 for c in channels])
    sigma = np.maximum(sig_sample / math.sqrt(cycles), np.nan_to_num(sem_med))
    scale_pw = np.array([1.0, 1.0, 1.0, 1.0]) / periodicity_weight

    def run(xs):
        jobs = []
        for x in xs:
            p, v = ic_chart.to_full(x[npar:], p_base, v_base)
            jobs.append((x[:npar], p, v, 0.0, T))
        res = flights.run(jobs, dt)
        if progress is not None:
            progress(len(jobs))
        out = []
        for r in res:
            y = _outputs(r, channels, n, detrend=True)
            if r is not None and r.t.size >= n and r.completed:
                xT = ic_chart.from_full(r.p[n - 1], r.v[n - 1])
                x0_ = ic_chart.from_full(r.p[0], r.v[0])
                g = xT - x0_
            else:
                g = np.full(ic_chart.size, np.nan)
            out.append((y, g))
        return out

    predict = _remember_last(lambda x: run([x])[0])

    def fun(x):
        y, g = predict(x)
        e = np.where(np.isnan(y), 1e3, (Zm - y) / sigma)
        pg = np.where(np.isnan(g), 1e3, g / scale_pw)
        return np.r_[e.ravel(), pg]

    def partials(x):
        y0, g0 = predict(x)
        hs = step * np.maximum(1.0, np.abs(x))
        xs = []
        for i in range(x.size):
            xp = x.copy()
            xp[i] += hs[i]
            xs.append(xp)
        outs = run(xs)
        Gy = np.stack([(o[0] - y0) / h for o, h in zip(outs, hs)], axis=-1)  # (n, c, nx)
        Gg = np.stack([(o[1] - g0) / h for o, h in zip(outs, hs)], axis=-1)  # (4, nx)
        return np.nan_to_num(Gy), np.nan_to_num(Gg)

    def jac(x):
        Gy, Gg = partials(x)
        return np.concatenate([-(Gy / sigma[None, :, None]).reshape(-1, x.size), Gg / scale_pw[:, None]])

    x0 = np.r_[theta0, ic0]
    res = least_squares(fun, x0, jac=jac, method="lm", x_scale="jac", xtol=1e-8, ftol=1e-8, max_nfev=max_nfev)
    x = res.x
    y, g = predict(x)
    Gy, Gg = partials(x)
    # sensitivities along the periodic orbit: dx0/dθ = −(∂g/∂x0)⁻¹ ∂g/∂θ
    dx0 = -np.linalg.lstsq(Gg[:, npar:], Gg[:, :npar], rcond=None)[0]
    Gorb = (Gy[:, :, :npar] + np.einsum("kcj,jp->kcp", Gy[:, :, npar:], dx0)) / sigma[None, :, None]
    E = (Zm - y) / sigma
    cov_w, cov = coloured_covariance([Gorb[:-1]], [E[:-1]])  # the closing sample repeats the first
    fit = {c: fit_quality(Zm[:-1, j], y[:-1, j]) for j, c in enumerate(channels)}
    finite_g = np.abs(np.asarray(g, dtype=float)[np.isfinite(g)])
    periodicity = float(finite_g.max()) if finite_g.size else math.nan
    converged = bool(res.status > 0 and periodicity < 1e-3)
    return Identification(
        method="periodic", converged=converged, names=list(free), estimate=x[:npar],
        std=np.sqrt(np.clip(np.diag(cov), 0, None)), initial=theta0, correlation=correlation_from_covariance(cov),
        fit=fit, parameters={**held, **dict(zip(free, map(float, x[:npar])))},
        std_white=np.sqrt(np.clip(np.diag(cov_w), 0, None)), cost=float(res.cost), iterations=int(res.nfev),
        message=f"{res.message} (periodicity residual {periodicity:.2e})",
        time={c: tt for c in channels}, measured={c: Zm[:, j] for j, c in enumerate(channels)},
        predicted={c: y[:, j] for j, c in enumerate(channels)},
        extra={"cycles": cycles, "offset_s": offset, "orbit_initial_state": dict(zip(ic_names, map(float, x[npar:]))),
               "bin_sigma": dict(zip(channels, map(float, sigma))), "periodicity_residual": periodicity,
               "flights": flights.count, "start_trim": tr.parameters})
