"""Metrics fit: scenario parameters chosen so that the re-trimmed orbit matches reference summary metrics.

Flight-test data often survive only as a few numbers of the trimmed flight
(Grauer & Hubbard 2009, §V: altitude and heave-velocity amplitudes, maximum
heave acceleration, pitch amplitude, maximum pitch rate). :func:`fit_metrics`
estimates a handful of model parameters θ (trim vocabulary, e.g. the lift
scales or the Wagner coefficients of an unsteady model) so that the metrics of
the model's *trimmed periodic orbit* match them:

    min_θ ½ Σ_i r_i²,   r_i = (m_i(θ) − z_i) / σ_i,   lower ≤ θ ≤ upper,

with z_i the reference values, σ_i their stated uncertainty (the reference
file's ``uncertainty``, else ``relative_uncertainty`` × |z_i|, 10 % by
default), and m_i(θ) the metrics of the orbit trimmed anew for every θ (the
scenario's trim parameters, e.g. incidence and twist gain, are re-solved so the
vehicle stays in trimmed level flight). The bounded problem is solved by
:func:`scipy.optimize.least_squares` (trust-region reflective) with a
forward-difference Jacobian whose trims run in parallel threads.

What is reported, honestly:

- per metric the model value, the reference, the residual and r_i;
- the Cramér–Rao bounds of θ for the stated uncertainties, Cov = (JᵀJ)⁻¹ (J the
  weighted Jacobian), and the correlation matrix; when the fit leaves
  residuals larger than the uncertainties (χ² per degree of freedom above 1) the
  bounds scaled by √(χ²/dof) are given too (``std_scaled``);
- the singular values of the Jacobian with columns scaled to relative changes
  (∂r/∂ln θ) and its condition number, the weakest parameter direction;
- parameters that end on a bound, and per parameter whether it is identifiable
  (relative bound ≤ 0.5, no correlation above 0.98, not on a bound).

Orbit metrics (:func:`orbit_metrics`) are :func:`ornithopter.metrics.flight_metrics`
— the same definitions as ``summary.json`` — evaluated on one period of the
trimmed orbit sampled 256 times per period (each extremum refined by a parabola,
wrapping around the period, so the metrics are smooth functions of θ, as finite
differences need). Every orbit is :func:`ornithopter.trim.trim` of the scenario
with θ applied through the parameter registry
(:func:`ornithopter.scenario.parameters.with_values`), continued from the nearest
orbit already solved (``trim(..., start=...)``; bisecting the way when that fails).
"""

from __future__ import annotations

import math
import os
import time as _time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import least_squares

from ..errors import InputError
from ..metrics import ORBIT_METRICS, flight_metrics
from ..scenario import parameters as registry
from .bounds import at_bound, resolve_bounds
from .common import check_free, correlation_from_covariance, identifiability

__all__ = ["MetricsFit", "fit_metrics"]

#: The five summary metrics of a trimmed flight that the metrics fit matches by default
#: (:data:`ornithopter.metrics.ORBIT_METRICS`).
METRICS = ORBIT_METRICS

#: Convergence: largest ½ gᵀ(JᵀJ)⁻¹g (the decrease of ½χ² a Gauss–Newton step would still bring) at the estimate.
DECREMENT_TOLERANCE = 1e-3

#: Default relative uncertainty of a reference value without a stated ``uncertainty``.
RELATIVE_UNCERTAINTY = 0.1


def orbit_metrics(setup, p0, v0, xf0=None, *, samples: int = 256) -> dict:
    """The five orbit metrics (:data:`METRICS`) of a periodic orbit, from one period of flight.

    Parameters
    ----------
    setup : FlightSetup
        The scenario's setup with the trim parameters applied (``scenario.setup(trim.parameters)``).
    p0, v0 : (nq,), (nv,) ndarray
        Initial state of the orbit.
    xf0 : (nf,) ndarray, optional
        Initial aerodynamic lag states (default: their quasi-steady equilibrium).
    samples : int
        Output samples per period.

    Returns
    -------
    dict of str to float
        :data:`METRICS` in SI units ([m], [m/s], [m/s²], [rad], [rad/s]), by
        :func:`ornithopter.metrics.flight_metrics` over the period.

    Examples
    --------
    >>> from ornithopter.scenario import default_scenario
    >>> from ornithopter.trim import trim
    >>> sc = default_scenario().replace(strips=6)
    >>> tr = trim(sc, floquet=False)
    >>> m = orbit_metrics(sc.setup(tr.parameters), tr.p0, tr.v0)
    >>> round(m["pitch_amplitude_rad"], 3)
    0.046
    """
    sc = setup.scenario
    T = sc.period
    sim = setup.simulator()
    res = sim.run(sim.initial_state(p0, v0, 0.0, xf0=xf0), (0.0, T), output_dt=T / samples,
                  rtol=sc.rtol, atol=sc.atol, method=setup.method)
    window = np.arange(res.t.size) <= samples
    return flight_metrics(res, window, periodic=True, wind_i=sc.wind, names=METRICS)


@dataclass
class MetricsFit:
    """Result of :func:`fit_metrics` (what ``metrics_fit.json`` holds).

    Attributes
    ----------
    converged : bool
    names : list of str
        Free parameters.
    estimate, std, initial, lower, upper : (p,) ndarray
        Estimates, Cramér–Rao bounds for the stated reference uncertainty,
        starting values and bounds.
    std_scaled : (p,) ndarray
        ``std`` × max(1, √(χ²/dof)) (equal to ``std`` when dof = 0).
    correlation : (p, p) ndarray
    metrics : list of str
    reference, sigma, model, initial_model : (m,) ndarray
        Reference values, their uncertainties, the model's metrics at the estimate and at the start.
    units, sources : list of str
    jacobian : (m, p) ndarray
        ∂r/∂θ at the estimate (r weighted by 1/σ).
    singular_values : (min(m, p),) ndarray
        Of the Jacobian with columns scaled by max(|θ|, 1e-3) (relative sensitivities).
    weakest_direction : (p,) ndarray
        The right singular vector of the smallest singular value (in relative changes).
    trim_parameters : dict
        The scenario's trim parameters at the estimate.
    cost, chi2 : float
        ½ Σ r² and Σ r².
    evaluations : int
        Trims run.
    message : str
    wall_time : float [s]
    """

    converged: bool
    names: list
    estimate: np.ndarray
    std: np.ndarray
    std_scaled: np.ndarray
    initial: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    correlation: np.ndarray
    metrics: list
    reference: np.ndarray
    sigma: np.ndarray
    model: np.ndarray
    initial_model: np.ndarray
    units: list
    sources: list
    jacobian: np.ndarray
    singular_values: np.ndarray
    weakest_direction: np.ndarray
    trim_parameters: dict
    cost: float
    chi2: float
    evaluations: int
    message: str
    wall_time: float = 0.0
    uncertainty_source: list = field(default_factory=list)

    method = "metrics"

    @property
    def residuals(self) -> np.ndarray:
        """(m,) ndarray: weighted residuals (model − reference)/σ at the estimate."""
        return (self.model - self.reference) / self.sigma

    @property
    def condition_number(self) -> float:
        """Largest over smallest singular value of the scaled Jacobian (inf when one is zero)."""
        s = self.singular_values
        return float(s[0] / s[-1]) if s.size and s[-1] > 0 else math.inf

    @property
    def at_bound(self) -> list:
        """Per parameter ``"lower"``, ``"upper"`` or None."""
        return at_bound(self.estimate, self.lower, self.upper)

    def identifiability(self, *, max_relative_std: float = 0.5, max_correlation: float = 0.98) -> dict:
        """Per parameter: ``identifiable``, ``relative_std``, ``max_abs_correlation``, ``at_bound``.

        The rule of :func:`ornithopter.sysid.common.identifiability` (the bound exceeds
        ``max_relative_std`` of max(|estimate|, 1e-3), a correlation exceeds ``max_correlation``
        or is undefined, or the estimate sits on a bound: the data push it out of the physical range).
        """
        return identifiability(self.names, self.estimate, self.std, self.correlation, at_bound=self.at_bound,
                               max_relative_std=max_relative_std, max_correlation=max_correlation)

    def to_dict(self) -> dict:
        """The ``metrics_fit.json`` document (the keys of ``identification.json``, then the details)."""
        def num(x):
            x = float(x)
            return x if math.isfinite(x) else None

        bound = self.at_bound
        r = self.residuals
        return {
            "method": "metrics",
            "converged": bool(self.converged),
            "parameters": {n: {"estimate": num(e), "std": num(s), "initial": num(i), "std_scaled": num(ss),
                               "lower": num(lo), "upper": num(hi), "at_bound": b}
                           for n, e, s, i, ss, lo, hi, b in zip(self.names, self.estimate, self.std, self.initial,
                                                                 self.std_scaled, self.lower, self.upper, bound)},
            "correlation": [[num(c) for c in row] for row in np.asarray(self.correlation)],
            "fit": {m: {"model": num(y), "reference": num(z), "sigma": num(s), "unit": u,
                        "residual": num(y - z), "relative_error": num((y - z) / abs(z)) if z else None,
                        "normalized_residual": num(ri), "initial_model": num(y0), "source": src,
                        "uncertainty_source": us}
                    for m, y, z, s, u, ri, y0, src, us in zip(self.metrics, self.model, self.reference, self.sigma,
                                                              self.units, r, self.initial_model, self.sources,
                                                              self.uncertainty_source)},
            "identifiability": {**self.identifiability(),
                                "singular_values": [num(s) for s in self.singular_values],
                                "condition_number": num(self.condition_number),
                                "weakest_direction": dict(zip(self.names, map(num, self.weakest_direction)))},
            "trim_parameters": {k: float(v) for k, v in self.trim_parameters.items()},
            "cost": num(self.cost),
            "chi2": num(self.chi2),
            "dof": len(self.metrics) - len(self.names),
            "evaluations": int(self.evaluations),
            "message": self.message,
            "wall_time_s": num(self.wall_time),
        }

    def summary(self) -> str:
        """A printable report: parameters, then metrics."""
        ident = self.identifiability()
        lines = [f"metrics fit: {'converged' if self.converged else 'NOT converged'} ({self.message}); "
                 f"chi2 {self.chi2:.4g} for {len(self.metrics) - len(self.names)} dof, "
                 f"condition number {self.condition_number:.3g}",
                 f"{'parameter':<26}{'initial':>10}{'estimate':>12}{'std':>11}{'bounds':>18}  identifiable"]
        for k, n in enumerate(self.names):
            b = ident[n]["at_bound"]
            flag = "yes" if ident[n]["identifiable"] else ("NO (at " + b + " bound)" if b else "NO")
            lines.append(f"{n:<26}{self.initial[k]:>10.4g}{self.estimate[k]:>12.5g}{self.std[k]:>11.3g}"
                         f"{f'[{self.lower[k]:.3g}, {self.upper[k]:.3g}]':>18}  {flag}")
        lines.append(f"{'metric':<32}{'reference':>11}{'sigma':>9}{'start':>10}{'fit':>10}{'r/sigma':>9}")
        for m, z, s, y0, y, ri in zip(self.metrics, self.reference, self.sigma, self.initial_model, self.model,
                                      self.residuals):
            lines.append(f"{m:<32}{z:>11.4g}{s:>9.3g}{y0:>10.4g}{y:>10.4g}{ri:>9.2f}")
        return "\n".join(lines)


def _uncertainties(reference, metrics, relative, source):
    sig, where = [], []
    for m in metrics:
        entry = reference[m]
        u = entry.get("uncertainty")
        if u is not None:
            sig.append(float(u))
            where.append("reference file")
        else:
            sig.append(relative * abs(entry["value"]))
            where.append(f"assumed {relative:g} of the value")
        if not sig[-1] > 0:
            raise InputError(f"{m}.uncertainty", sig[-1], "a reference metric needs a positive uncertainty (state "
                             "`uncertainty` in the reference file for a zero value)", file=source)
    return np.array(sig), where


def fit_metrics(scenario, reference, free, *, bounds: dict | None = None, metrics=None,
                relative_uncertainty: float = RELATIVE_UNCERTAINTY, start: dict | None = None,
                workers: int | None = None, step: float = 1e-3, max_nfev: int = 40, tol: float = 1e-6,
                progress=None) -> MetricsFit:
    """Fit parameters so that the re-trimmed orbit's summary metrics match reference metrics.

    Parameters
    ----------
    scenario : Scenario
        The model; its ``[trim] free`` parameters are re-trimmed for every value
        tried (the scenario is trimmed even when ``[trim] enabled = false``).
    reference : dict or str or Path
        :func:`~ornithopter.sysid.compare.load_reference` output, or a file or packaged name for it.
    free : sequence of str
        At most as many parameters as metrics: names of the parameter registry holding one
        number (:func:`ornithopter.sysid.common.check_free`: ``aero.*``, ``joint.*``,
        ``stroke.*``, ``wing.*``, vehicle fields), not the scenario's trim parameters.
    bounds : dict of str to (float, float), optional
        Overrides of the physical defaults (:func:`~ornithopter.sysid.bounds.default_bounds`).
    metrics : sequence of str, optional
        The reference metrics matched (default: those of :data:`METRICS` the reference has).
    relative_uncertainty : float
        σ of a reference value without a stated ``uncertainty``, relative to |value|.
    start : dict, optional
        Starting values overriding the scenario's.
    workers : int, optional
        Threads for the trims of the finite-difference Jacobian (default: the machine's cores).
    step : float
        Forward-difference step, relative to max(|θ|, 0.1) (taken backwards at an upper bound).
    max_nfev : int
        Residual evaluations (trims) of the optimiser, Jacobians not counted.
    tol : float
        ``ftol``, ``xtol`` and ``gtol`` of the optimiser.
    progress : callable, optional
        ``progress(n_trims)`` after each batch of trims.

    Returns
    -------
    MetricsFit

    Raises
    ------
    InputError
        Bad free names or bounds, more free parameters than metrics, a metric the
        reference lacks or a starting value outside its bounds (before any trim).
    """
    from ..trim import TrimError, trim
    from .compare import load_reference

    wall0 = _time.perf_counter()
    src = scenario.file
    ref_src = None
    if not isinstance(reference, dict):
        ref_src = str(reference)
        reference = load_reference(reference)
    if metrics is None:
        metrics = [m for m in METRICS if m in reference]
        if not metrics:
            raise InputError("reference", sorted(reference), f"the reference has none of the metrics {list(METRICS)}",
                             file=ref_src)
    metrics = list(metrics)
    for m in metrics:
        if m not in METRICS:
            raise InputError("metrics", m, f"the metrics fit matches orbit metrics {list(METRICS)}")
        if m not in reference:
            raise InputError.rule_only(m, "metric not in the reference", file=ref_src)
    free = check_free(scenario, free)
    if len(free) > len(metrics):
        raise InputError("--free", free, f"{len(free)} free parameters cannot be determined by {len(metrics)} "
                         "metrics (free at most as many as there are metrics)")
    if not scenario.trim_free:
        raise InputError("trim.free", [], "the metrics fit re-trims the scenario for every value: it needs trim "
                         "parameters ([trim] free)", file=src)
    trimmed = [n for n in free if n in scenario.trim_free]
    if trimmed:
        raise InputError("--free", trimmed[0], "is a trim parameter of the scenario: the trim solves it for every "
                         "fitted value (free other parameters, or change [trim] free)", file=src)
    start0 = {n: registry.get(scenario, n) for n in free}
    if start:
        start0.update({k: float(v) for k, v in start.items() if k in start0})
    theta0 = np.array([start0[n] for n in free])
    lower, upper = resolve_bounds(free, theta0, bounds, source="bounds")
    z = np.array([reference[m]["value"] for m in metrics])
    sigma, sig_src = _uncertainties(reference, metrics, relative_uncertainty, ref_src)
    sc_trim = scenario.replace(trim_enabled=True)

    def with_theta(theta):
        return registry.with_values(sc_trim, dict(zip(free, map(float, theta))))

    nthreads = max(1, int(workers or os.cpu_count() or 1))
    scale = np.maximum(np.abs(theta0), 0.1)
    solved = [(theta0.copy(), trim(with_theta(theta0), floquet=False, workers=workers))]  # orbits met so far
    count = [1]
    cache: dict = {}

    def solve(theta, depth=0):
        """The orbit at theta, continued from the nearest solved one (bisecting the way when a solve fails)."""
        d = [float(np.max(np.abs((theta - th) / scale))) for th, _ in solved]
        th_near, near = solved[int(np.argmin(d))]
        try:
            orbit = trim(with_theta(theta), floquet=False, workers=1, start=near, fallback=False)
        except (TrimError, InputError):
            if depth >= 4 or min(d) < 1e-9:
                raise
            solve(0.5 * (th_near + theta), depth + 1)
            return solve(theta, depth + 1)
        count[0] += 1
        solved.append((np.array(theta, dtype=float), orbit))
        return orbit

    def evaluate(theta):
        key = tuple(float(x) for x in theta)
        if key in cache:
            return cache[key]
        try:
            orbit = solve(np.array(key))
        except (TrimError, InputError):
            out = (None, None)
        else:
            m = orbit_metrics(with_theta(key).setup(orbit.parameters), orbit.p0, orbit.v0, orbit.xf0)
            out = (np.array([m[k] for k in metrics]), dict(orbit.parameters))
        cache[key] = out
        return out

    def run_many(thetas):
        if nthreads == 1:
            out = [evaluate(t) for t in thetas]
        else:
            with ThreadPoolExecutor(max_workers=min(nthreads, len(thetas))) as ex:
                out = list(ex.map(evaluate, thetas))
        if progress is not None:
            progress(len(thetas))
        return out

    def fun(theta):
        y, _ = evaluate(theta)
        if progress is not None:
            progress(1)
        if y is None:  # no trim there: a large residual keeps the optimiser away
            return np.full(len(metrics), 1e3)
        return (y - z) / sigma

    def steps(theta):
        h = step * np.maximum(np.abs(theta), 0.1)
        back = theta + h > upper
        return np.where(back, -h, h)

    def jac(theta):
        base = fun(theta)
        h = steps(theta)
        xs = []
        for i in range(theta.size):
            xp = theta.copy()
            xp[i] += h[i]
            xs.append(xp)
        outs = run_many(xs)
        J = np.zeros((len(metrics), theta.size))
        for i, (y, _) in enumerate(outs):
            J[:, i] = ((y - z) / sigma - base) / h[i] if y is not None else 0.0
        return J

    y_start, _ = evaluate(theta0)
    if y_start is None:
        raise InputError("--free", dict(zip(free, theta0)), "the scenario does not trim at the starting values",
                         file=src)
    res = least_squares(fun, theta0, jac=jac, bounds=(lower, upper), method="trf", x_scale="jac", ftol=tol,
                        xtol=tol, gtol=tol, max_nfev=max_nfev)
    x = res.x
    y, trim_params = evaluate(x)
    J = jac(x)
    r = (y - z) / sigma
    # convergence: the Gauss-Newton step left at the estimate (free directions) would lower ½χ² by less than
    # DECREMENT_TOLERANCE, i.e. it is below ~0.045 σ; the optimiser's own step-size test alone is not enough
    free_dir = np.array([b is None for b in at_bound(x, lower, upper)])
    g = J.T @ r
    decrement = 0.0
    if free_dir.any():
        Jf = J[:, free_dir]
        dx = np.linalg.lstsq(Jf, -r, rcond=None)[0]
        decrement = float(-(g[free_dir] @ dx) / 2)
    chi2 = float(r @ r)
    converged = bool(decrement <= DECREMENT_TOLERANCE)
    F = J.T @ J
    lam, vec = np.linalg.eigh(0.5 * (F + F.T))
    lam = np.maximum(lam, max(float(lam.max()) * 1e-14, 1e-300))
    cov = (vec / lam) @ vec.T
    std = np.sqrt(np.clip(np.diag(cov), 0, None))
    dof = len(metrics) - len(free)
    scale = math.sqrt(max(1.0, chi2 / dof)) if dof > 0 else 1.0
    Js = J * np.maximum(np.abs(x), 1e-3)[None, :]
    _, sv, vt = np.linalg.svd(Js, full_matrices=False)
    weakest = vt[-1] * (1 if vt[-1][np.argmax(np.abs(vt[-1]))] > 0 else -1)
    return MetricsFit(
        converged=converged, names=list(free), estimate=x, std=std, std_scaled=std * scale, initial=theta0,
        lower=lower, upper=upper, correlation=correlation_from_covariance(cov), metrics=metrics, reference=z,
        sigma=sigma, model=y, initial_model=y_start, units=[reference[m]["unit"] for m in metrics],
        sources=[reference[m]["source"] for m in metrics], jacobian=J, singular_values=sv,
        weakest_direction=weakest, trim_parameters=trim_params, cost=0.5 * chi2, chi2=chi2, evaluations=count[0],
        message=f"{res.message} (Gauss-Newton decrement {decrement:.2e})", wall_time=_time.perf_counter() - wall0,
        uncertainty_source=sig_src)
