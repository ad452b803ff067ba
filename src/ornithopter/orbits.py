"""Periodic orbits of a flow map by shooting, their monodromy and Floquet multipliers.

The module works with any *flow map* ``flow_map(x, params)``: a function that
takes the state ``x`` (n,) at the start of a period and a dict of named
parameters, and returns the state after one period (for instance by
integrating an ODE over ``[0, T]``). It knows nothing about what the states
mean.

Shooting formulation
--------------------
A periodic orbit is a fixed point of the flow map, ``F(x, p) = x``. The
unknowns are

    z = (x_i for i in ``free``, p_k for k in ``free_params``),

the other states and parameters keeping their given values. A state held
fixed is a phase condition: an autonomous system has a one-parameter family
of initial points on the same orbit, and fixing one coordinate (e.g. a
velocity that is zero at a turning point) selects one of them, while the
period itself becomes a free parameter. The residuals are

    r(z) = ((F(x, p) - x)_i for i in ``periodic``, e(x, F(x, p), p, aux)) / scale,

where ``e`` are optional extra conditions (a mean speed, an amplitude, ...).
The system may be square, over- or under-determined; it is solved in the
least-squares sense by the trust-region reflective method of
``scipy.optimize.least_squares`` (a Gauss-Newton iteration globalised by a
trust region, with optional bounds on the unknowns), and the iteration stops
as soon as ``max|r| <= tol``.

Finite-difference Jacobian
--------------------------
The Jacobian of ``r`` with respect to the ``N`` unknowns is built column by
column with the step ``h_j = step * max(1, |z_j|)``:

forward
    ``(r(z + h_j e_j) - r(z)) / h_j``, truncation error O(h). The base value
    ``r(z)`` is the current iterate, already evaluated, so a Jacobian costs
    ``N`` flow evaluations and an iteration ``N + 1``.
central
    ``(r(z + h_j e_j) - r(z - h_j e_j)) / (2 h_j)``, truncation error O(h²);
    ``2 N`` flow evaluations per Jacobian, ``2 N + 1`` per iteration.
broyden
    a forward-difference Jacobian at the start, then Broyden's rank-one
    update ``J + ((Δr - J Δz) Δzᵀ) / (Δzᵀ Δz)`` from each accepted step, so
    an iteration costs one flow, as long as the max-norm of the residual at
    least halves from one accepted point to the next; otherwise a fresh
    forward-difference Jacobian. Superlinear instead of quadratic
    convergence, for flow maps whose Jacobian is expensive.

The ``N`` stencil flows of a Jacobian are independent; with ``batch`` they
are computed by one call, e.g. in parallel.

Noise ``ε`` in the flow map (integration tolerances) adds an error O(ε/h), so
the best step is about ``ε**(1/2)`` for forward and ``ε**(1/3)`` for central
differences. A stencil point that falls outside the bounds, or where the flow
map fails, is replaced by the one-sided difference on the other side. The
last evaluated point is cached, so no flow is computed twice for the same
unknowns; a point that already meets the tolerance gets no Jacobian.

Monodromy and Floquet multipliers
---------------------------------
Linearised about a periodic orbit, a perturbation grows over one period as
``δx(T) = Φ(T) δx(0)`` with the monodromy matrix ``Φ(T) = ∂x(T)/∂x(0)``.
Its eigenvalues are the Floquet multipliers μ; the orbit is asymptotically
stable when all ``|μ| < 1``. The Floquet exponents are ``log(μ) / T``. An
autonomous system always has a multiplier equal to 1 (a shift along the
orbit), which :func:`floquet` can leave out of the stability test.
:func:`monodromy` computes ``Φ`` by finite differences of the flow map.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.optimize import least_squares

__all__ = ["OrbitResult", "periodic_orbit", "monodromy"]

_EPS = float(np.finfo(float).eps)

#: Failed trial points get this many times the starting residual, so the trust region rejects them.
_PENALTY_FACTOR = 1e6

#: Relative distance from a bound at which a starting guess lying on it is placed.
_BOUND_MARGIN = 1e-8

_LSQ_STOP_REASONS = {
    1: "the gradient of the residual norm vanished (a local minimum of the residual norm or a "
       "singular Jacobian, not a periodic orbit)",
    2: "the residual norm stopped decreasing",
    3: "the trust-region step became negligible",
    4: "the residual norm stopped decreasing and the step became negligible",
}


@dataclass(frozen=True, eq=False)
class OrbitResult:
    """Outcome of :func:`periodic_orbit`.

    Unpacks as ``x0, params = result``.

    Attributes
    ----------
    x0 : ndarray, shape (n,)
        Initial state of the orbit (the best point reached when not converged).
    params : dict of str to float
        All parameters, the free ones at their solved values.
    converged : bool
        True when ``residual <= tol``.
    residual : float
        Max-norm of ``residuals``.
    residuals : ndarray, shape (m,)
        Scaled residuals at ``x0``: the periodicity residuals ``xT[i] - x0[i]``
        for ``i`` in ``periodic``, then the extra residuals, each divided by
        its ``scale``. Empty when the first evaluation failed.
    n_evaluations : int
        Number of calls of the flow map.
    n_iterations : int
        Number of trust-region steps tried (accepted or rejected).
    message : str
        What happened: the residual reached, the iterations and flow
        evaluations used and, when not converged, why the solver stopped.
    jacobian : ndarray, shape (m, N), or None
        The last Jacobian of ``residuals`` with respect to the unknowns, taken
        at the iterate from which the final step was made (None when the
        starting point already met the tolerance or could not be evaluated).
    aux : object
        The auxiliary output of the flow map at ``x0`` (None when it returns
        no auxiliary output).
    xT : ndarray, shape (n,), or None
        State after one period from ``x0`` (None when the first evaluation
        failed).
    """

    x0: np.ndarray
    params: dict[str, float]
    converged: bool
    residual: float
    residuals: np.ndarray
    n_evaluations: int
    n_iterations: int
    message: str
    jacobian: np.ndarray | None
    aux: Any
    xT: np.ndarray | None

    def __iter__(self):
        yield self.x0
        yield self.params


@dataclass(frozen=True, eq=False)
class FloquetResult:
    """Floquet multipliers of a periodic orbit.

    Attributes
    ----------
    multipliers : ndarray of complex, shape (m,)
        Eigenvalues of the monodromy matrix, sorted by decreasing modulus.
    exponents : ndarray of complex, shape (m,), or None
        ``log(multipliers) / period`` (principal branch of the logarithm);
        None when no period was given.
    stable : bool
        True when every multiplier considered lies strictly inside the unit
        circle (multipliers within ``unit_tol`` of 1 are left out when
        ``ignore_unit`` was set).
    eigenvectors : ndarray of complex, shape (m, m)
        Unit eigenvectors; column ``k`` belongs to ``multipliers[k]``.
    """

    multipliers: np.ndarray
    exponents: np.ndarray | None
    stable: bool
    eigenvectors: np.ndarray

    def dominant(self, names: Sequence[str]) -> list[str]:
        """Name of the state with the largest eigenvector component, for each multiplier.

        Parameters
        ----------
        names : sequence of str, length m
            Names of the states, in the order of the monodromy matrix's rows.

        Returns
        -------
        list of str, length m
            ``names[argmax |eigenvectors[:, k]|]`` for each multiplier ``k``.
        """
        names = list(names)
        if len(names) != self.eigenvectors.shape[0]:
            raise ValueError(f"dominant() needs {self.eigenvectors.shape[0]} state names, got {len(names)}")
        return [names[int(np.argmax(np.abs(vector)))] for vector in self.eigenvectors.T]


def periodic_orbit(
    flow_map: Callable[[np.ndarray, dict[str, float]], Any],
    x0,
    *,
    free=None,
    periodic=None,
    params: Mapping[str, float] | None = None,
    free_params: Sequence[str] | str | None = None,
    extra: Callable[[np.ndarray, np.ndarray, dict[str, float], Any], Any] | None = None,
    scale=None,
    jacobian: str | Callable[[np.ndarray], Any] = "central",
    step: float = 1e-7,
    tol: float = 1e-10,
    max_iter: int = 50,
    bounds=None,
    callback: Callable[[int, np.ndarray, dict[str, float], float], Any] | None = None,
    batch: Callable[[list[tuple[np.ndarray, dict[str, float]]]], Sequence[Any]] | None = None,
) -> OrbitResult:
    """Find a periodic orbit of a flow map by shooting.

    Parameters
    ----------
    flow_map : callable
        ``flow_map(x, params)`` with ``x`` of shape (n,) and ``params`` a dict,
        returning the state after one period, shape (n,), or a tuple
        ``(xT, aux)`` whose ``aux`` (anything, e.g. a trajectory) is passed to
        ``extra`` and returned in the result. A flow map that raises or
        returns non-finite values marks a failed trial point.
    x0 : array_like, shape (n,)
        Starting guess of the initial state.
    free : sequence of int, optional
        Indices of the states that are unknowns (default: all). The others
        keep their ``x0`` value, e.g. as a phase condition.
    periodic : sequence of int, optional
        Indices of the states whose periodicity ``xT[i] - x0[i] = 0`` is
        imposed (default: all).
    params : mapping of str to float, optional
        Parameters passed to ``flow_map`` (default: none).
    free_params : str or sequence of str, optional
        Names among ``params`` that are unknowns too (e.g. the period of an
        autonomous orbit, or trim parameters); their ``params`` value is the
        starting guess.
    extra : callable, optional
        ``extra(x0, xT, params, aux)`` returning additional residuals, shape
        (k,), e.g. a mean speed minus its target.
    scale : float or array_like, shape (m,), optional
        Positive size of each residual (periodicity residuals first, then the
        extra ones); the solver drives ``residual / scale`` to zero and
        ``tol`` applies to the scaled residuals. Default 1.
    jacobian : {"central", "forward", "broyden"} or callable, optional
        Finite-difference scheme for the Jacobian of the residuals (see the
        module documentation: ``2 N`` or ``N`` flows per Jacobian for ``N``
        unknowns; ``broyden``: rank-one updates between forward-difference
        Jacobians), or ``jacobian(z)`` returning the Jacobian, shape (m, N), of
        the unscaled residuals with respect to the unknowns
        ``z = (x0[free], params[free_params])``.
    step : float, optional
        Finite-difference step, relative to ``max(1, |z_j|)``.
    tol : float, optional
        Convergence tolerance on the max-norm of the scaled residuals.
    max_iter : int, optional
        Maximum number of trust-region steps tried.
    bounds : tuple (lower, upper), optional
        Bounds on the unknowns ``z``, each a scalar or an array of shape (N,);
        the starting guess must lie within them (one lying on a bound starts
        a relative 1e-8 inside it).
    callback : callable, optional
        ``callback(iteration, x0, params, residual)``, called at the starting
        point and after each accepted step, with the number of steps tried so
        far and the max-norm of the scaled residuals.
    batch : callable, optional
        ``batch(points)``, with ``points`` a list of ``(x, params)``, returning
        the list of what ``flow_map`` returns for each (an exception instance
        in place of an output marks a failed point). The stencil points of a
        finite-difference Jacobian are independent of each other and are
        evaluated through one call, so ``batch`` may compute them in
        parallel (e.g. with :func:`ornithopter.sim.simulate_many`). Default:
        ``flow_map`` on each point in turn.

    Returns
    -------
    OrbitResult
        Never raises on non-convergence: ``converged`` is False and
        ``message`` says why.

    Raises
    ------
    ValueError
        On invalid input (indices, shapes, non-finite guesses, unknown
        parameter names, bounds), or when ``flow_map``, ``extra`` or
        ``jacobian`` return arrays of the wrong shape.

    Examples
    --------
    The forced damped oscillator ``x'' + 2 ζ ω x' + ω² x = F cos(Ω t)``,
    whose exact flow over ``T = 2π/Ω`` is a matrix exponential (the forcing
    ``(cos Ω t, sin Ω t)`` is appended to the state as a rotation):

    >>> import numpy as np
    >>> from scipy.linalg import expm
    >>> zeta, omega, Omega, F = 0.1, 1.0, 2.0, 1.0
    >>> A = np.array([[0.0, 1.0, 0.0, 0.0], [-omega**2, -2 * zeta * omega, F, 0.0],
    ...               [0.0, 0.0, 0.0, -Omega], [0.0, 0.0, Omega, 0.0]])
    >>> E = expm(A * 2 * np.pi / Omega)[:2]
    >>> def flow(x, params):
    ...     return E @ np.array([x[0], x[1], 1.0, 0.0])
    >>> result = periodic_orbit(flow, [0.0, 0.0])
    >>> result.converged
    True
    >>> x, v = result.x0
    >>> print(round(float(np.hypot(x, v / Omega)), 6))
    0.330409
    >>> print(round(F / np.hypot(omega**2 - Omega**2, 2 * zeta * omega * Omega), 6))
    0.330409
    """
    if not callable(flow_map):
        raise ValueError(f"flow_map must be callable, got {flow_map!r}")
    x_start = _state(x0, "x0")
    n = x_start.size
    free_idx = _indices(free, n, "free")
    periodic_idx = _indices(periodic, n, "periodic")
    params = _params(params)
    free_names = _free_names(free_params, params)
    if free_idx.size + len(free_names) == 0:
        raise ValueError("periodic_orbit needs at least one unknown: give free state indices or free_params")
    if periodic_idx.size == 0 and extra is None:
        raise ValueError("periodic_orbit needs at least one residual: give periodic state indices or extra")
    if extra is not None and not callable(extra):
        raise ValueError(f"extra must be callable, got {extra!r}")
    if callback is not None and not callable(callback):
        raise ValueError(f"callback must be callable, got {callback!r}")
    if batch is not None and not callable(batch):
        raise ValueError(f"batch must be callable, got {batch!r}")
    if not callable(jacobian) and jacobian not in ("central", "forward", "broyden"):
        raise ValueError(f"jacobian must be 'central', 'forward', 'broyden' or a callable, got {jacobian!r}")
    step = _positive(step, "step")
    tol = _positive(tol, "tol")
    if isinstance(max_iter, bool) or not isinstance(max_iter, (int, np.integer)) or max_iter < 1:
        raise ValueError(f"max_iter must be a positive integer, got {max_iter!r}")

    names = [f"x0[{i}]" for i in free_idx] + [f"params[{name!r}]" for name in free_names]
    z0, lower, upper = _bounds(bounds, np.concatenate([x_start[free_idx], [params[k] for k in free_names]]), names)
    shooting = _Shooting(flow_map, x_start, free_idx, periodic_idx, params, free_names, extra, jacobian, step,
                         tol, callback, lower, upper, batch)
    first = shooting.start(z0, scale)
    if first.raw is None:
        return OrbitResult(x0=x_start, params=dict(params), converged=False, residual=float("inf"),
                           residuals=np.empty(0), n_evaluations=shooting.n_evaluations, n_iterations=0,
                           message=f"not converged: the flow map could not be evaluated at the starting point "
                                   f"({first.error})",
                           jacobian=None, aux=None, xT=None)

    stop_reason = None
    if np.max(np.abs(shooting.residual(z0))) <= tol:
        shooting.report(z0)
    else:
        solution = least_squares(shooting.residual, z0, jac=shooting.jacobian, bounds=(lower, upper),
                                 method="trf", x_scale="jac", ftol=_EPS, xtol=_EPS, gtol=_EPS,
                                 max_nfev=int(max_iter) + 1)
        if shooting.best_norm > tol:
            stop_reason = (f"the iteration limit max_iter={max_iter} was reached" if solution.status == 0
                           else _LSQ_STOP_REASONS.get(solution.status, solution.message))
    return shooting.result(stop_reason)


def monodromy(flow_map, x0, *, params=None, indices=None, step: float = 1e-6, scheme: str = "central",
              batch=None) -> np.ndarray:
    """Monodromy matrix ``Φ(T) = ∂x(T)/∂x(0)`` by finite differences of a flow map.

    Parameters
    ----------
    flow_map : callable
        ``flow_map(x, params)`` returning the state after one period, shape
        (n,), or a tuple ``(xT, aux)``.
    x0 : array_like, shape (n,)
        Initial state of the orbit.
    params : mapping of str to float, optional
        Parameters passed to ``flow_map``.
    indices : sequence of int, optional
        States of the matrix, for both the perturbed initial states (columns)
        and the final states (rows); default all. The other states are held
        at their ``x0`` value.
    step : float, optional
        Step ``h_j = step * max(1, |x0_j|)``.
    scheme : {"central", "forward"}, optional
        ``"central"``: ``(F(x + h e_j) - F(x - h e_j)) / (2 h)``, truncation
        error O(h²), ``2 m`` flow evaluations. ``"forward"``:
        ``(F(x + h e_j) - F(x)) / h``, truncation error O(h), ``m + 1`` flow
        evaluations. Noise ``ε`` in the flow map adds O(ε/h).
    batch : callable, optional
        ``batch(points)``, with ``points`` a list of ``(x, params)``, returning
        the list of ``flow_map`` outputs; all the perturbed flows go through
        one call, so it may compute them in parallel. Default: ``flow_map``
        on each point in turn.

    Returns
    -------
    ndarray, shape (m, m)
        ``Φ[a, b] = ∂xT[indices[a]] / ∂x0[indices[b]]``.

    Raises
    ------
    ValueError
        On invalid input, or when the flow map returns a wrong shape or
        non-finite values. Exceptions raised by the flow map propagate.
    """
    if not callable(flow_map):
        raise ValueError(f"flow_map must be callable, got {flow_map!r}")
    x = _state(x0, "x0")
    idx = _indices(indices, x.size, "indices")
    if idx.size == 0:
        raise ValueError("monodromy needs at least one state index")
    params = _params(params)
    step = _positive(step, "step")
    if scheme not in ("central", "forward"):
        raise ValueError(f"scheme must be 'central' or 'forward', got {scheme!r}")

    if batch is not None and not callable(batch):
        raise ValueError(f"batch must be callable, got {batch!r}")

    h = step * np.maximum(1.0, np.abs(x[idx]))
    points = [x.copy()] if scheme == "forward" else []
    for column, i in enumerate(idx):
        plus = x.copy()
        plus[i] += h[column]
        points.append(plus)
        if scheme == "central":
            minus = x.copy()
            minus[i] -= h[column]
            points.append(minus)
    if batch is None:
        outputs = [flow_map(state.copy(), dict(params)) for state in points]
    else:
        outputs = list(batch([(state.copy(), dict(params)) for state in points]))
        if len(outputs) != len(points):
            raise ValueError(f"batch must return one output per point: {len(points)} points, {len(outputs)} outputs")
    finals = []
    for state, output in zip(points, outputs):
        if isinstance(output, Exception):
            raise output
        xT, _ = _flow_output(output, x.shape)
        if not np.all(np.isfinite(xT)):
            raise ValueError(f"flow_map returned non-finite values from x0 = {state}")
        finals.append(xT[idx])
    phi = np.empty((idx.size, idx.size))
    for column, i in enumerate(idx):
        if scheme == "central":
            plus, minus = points[2 * column], points[2 * column + 1]
            phi[:, column] = (finals[2 * column] - finals[2 * column + 1]) / (plus[i] - minus[i])
        else:
            phi[:, column] = (finals[1 + column] - finals[0]) / (points[1 + column][i] - x[i])
    return phi


def floquet(monodromy_matrix, *, period: float | None = None, ignore_unit: bool = False,
            unit_tol: float = 1e-6) -> FloquetResult:
    """Floquet multipliers and exponents from a monodromy matrix.

    Parameters
    ----------
    monodromy_matrix : array_like, shape (m, m)
        ``Φ(T) = ∂x(T)/∂x(0)``.
    period : float, optional
        Period ``T``; when given, the exponents ``log(μ) / T`` are computed.
    ignore_unit : bool, optional
        Leave multipliers with ``|μ - 1| <= unit_tol`` out of the stability
        test (the trivial multiplier of an autonomous orbit).
    unit_tol : float, optional
        Distance from 1 within which a multiplier counts as the trivial one.

    Returns
    -------
    FloquetResult
    """
    matrix = np.asarray(monodromy_matrix)
    if matrix.ndim != 2 or matrix.shape[0] != matrix.shape[1] or matrix.size == 0:
        raise ValueError(f"the monodromy matrix must be square and non-empty, got shape {matrix.shape}")
    if not np.all(np.isfinite(matrix)):
        raise ValueError("the monodromy matrix has non-finite entries")
    if period is not None:
        period = _positive(period, "period")
    unit_tol = _positive(unit_tol, "unit_tol")
    values, vectors = np.linalg.eig(matrix)
    order = np.argsort(-np.abs(values), kind="stable")
    multipliers = values[order].astype(complex)
    vectors = vectors[:, order].astype(complex)
    exponents = None
    if period is not None:
        with np.errstate(divide="ignore"):
            exponents = np.log(multipliers) / period
    considered = np.abs(multipliers - 1.0) > unit_tol if ignore_unit else np.ones(multipliers.size, dtype=bool)
    stable = bool(np.all(np.abs(multipliers[considered]) < 1.0))
    return FloquetResult(multipliers=multipliers, exponents=exponents, stable=stable, eigenvectors=vectors)


def floquet_multipliers(flow_map, x0, *, params=None, indices=None, step: float = 1e-6, scheme: str = "central",
                        period: float | None = None, ignore_unit: bool = False,
                        unit_tol: float = 1e-6, batch=None) -> FloquetResult:
    """Floquet multipliers of the orbit through ``x0``: ``floquet(monodromy(...))``.

    Parameters are those of :func:`monodromy` and :func:`floquet`.

    Returns
    -------
    FloquetResult
    """
    phi = monodromy(flow_map, x0, params=params, indices=indices, step=step, scheme=scheme, batch=batch)
    return floquet(phi, period=period, ignore_unit=ignore_unit, unit_tol=unit_tol)


@dataclass(frozen=True, eq=False)
class _Evaluation:
    """One flow-map evaluation: unscaled residuals (None when it failed), final state, aux, failure text."""

    raw: np.ndarray | None
    xT: np.ndarray | None = None
    aux: Any = None
    error: str | None = None


class _Shooting:
    """Residuals and Jacobian of the shooting problem in the unknowns z, with counts and the best point."""

    def __init__(self, flow_map, x_start, free_idx, periodic_idx, params, free_names, extra, jacobian, step, tol,
                 callback, lower, upper, batch=None):
        self.flow_map = flow_map
        self.batch = batch
        self.x_start = x_start
        self.free_idx = free_idx
        self.periodic_idx = periodic_idx
        self.params = params
        self.free_names = free_names
        self.extra = extra
        self.user_jacobian = jacobian if callable(jacobian) else None
        self.central = jacobian == "central"
        self.broyden = jacobian == "broyden"
        self.last_z = self.last_r = None
        self.step = step
        self.tol = tol
        self.callback = callback
        self.lower = lower
        self.upper = upper
        self.scale = None
        self.penalty = None
        self.n_extra = None
        self.n_evaluations = 0
        self.n_points = 0
        self.failures = 0
        self.last_error = None
        self.last_key = None
        self.last = None
        self.best_z = None
        self.best = None
        self.best_residuals = None
        self.best_norm = float("inf")
        self.last_jacobian = None

    def point(self, z):
        """Initial state and parameters of the unknowns z."""
        x = self.x_start.copy()
        x[self.free_idx] = z[:self.free_idx.size]
        params = dict(self.params)
        params.update(zip(self.free_names, (float(v) for v in z[self.free_idx.size:])))
        return x, params

    def evaluate(self, z) -> _Evaluation:
        """One flow of the unknowns z and its unscaled residuals."""
        return self.evaluate_many([z])[0]

    def evaluate_many(self, zs) -> list[_Evaluation]:
        """Flows of several unknowns (together through ``batch`` when given) and their unscaled residuals."""
        points = [self.point(z) for z in zs]
        self.n_evaluations += len(points)
        if self.batch is None or len(points) == 1:
            outputs = []
            for x, params in points:
                try:
                    outputs.append(self.flow_map(x.copy(), dict(params)))
                except Exception as exc:
                    outputs.append(exc)
        else:
            outputs = list(self.batch([(x.copy(), dict(params)) for x, params in points]))
            if len(outputs) != len(points):
                raise ValueError(f"batch must return one output per point: {len(points)} points, "
                                 f"{len(outputs)} outputs")
        return [self._finish(x, params, output) for (x, params), output in zip(points, outputs)]

    def _finish(self, x, params, output) -> _Evaluation:
        if isinstance(output, Exception):
            return self._failed(f"flow_map raised {type(output).__name__}: {output}")
        xT, aux = _flow_output(output, x.shape)
        if not np.all(np.isfinite(xT)):
            return self._failed("flow_map returned non-finite values")
        raw = xT[self.periodic_idx] - x[self.periodic_idx]
        if self.extra is not None:
            try:
                more = np.asarray(self.extra(x.copy(), xT.copy(), dict(params), aux), dtype=float)
            except Exception as exc:
                return self._failed(f"extra raised {type(exc).__name__}: {exc}")
            more = np.atleast_1d(more)
            if more.ndim != 1 or (self.n_extra is not None and more.size != self.n_extra):
                expected = "a 1-D array" if self.n_extra is None else f"{self.n_extra} values"
                raise ValueError(f"extra must return {expected}, got shape {more.shape}")
            self.n_extra = more.size
            if not np.all(np.isfinite(more)):
                return self._failed("extra returned non-finite values")
            raw = np.concatenate([raw, more])
        return _Evaluation(raw=raw, xT=xT, aux=aux)

    def start(self, z0, scale) -> _Evaluation:
        """Evaluate the starting point; when it succeeds, fix the residual scale and the failure penalty."""
        first = self.evaluate(z0)
        if first.raw is not None:
            self.scale = _scale(scale, first.raw.size)
            self.penalty = _PENALTY_FACTOR * max(1.0, float(np.max(np.abs(first.raw / self.scale))))
            self.cache(z0, first)
        return first

    def _failed(self, error: str) -> _Evaluation:
        self.failures += 1
        self.last_error = error
        return _Evaluation(raw=None, error=error)

    def cache(self, z, evaluation):
        self.last_key, self.last = z.tobytes(), evaluation

    def residual(self, z):
        """Scaled residuals at a trial point (the penalty vector where the flow failed); tracks the best point."""
        if z.tobytes() != self.last_key:
            self.cache(z, self.evaluate(z))
            self.n_points += 1
        evaluation = self.last
        if evaluation.raw is None:
            return np.full(self.scale.size, self.penalty)
        r = evaluation.raw / self.scale
        norm = float(np.max(np.abs(r)))
        if norm < self.best_norm:
            self.best_z, self.best, self.best_residuals, self.best_norm = z.copy(), evaluation, r, norm
        return r

    def report(self, z):
        if self.callback is not None:
            x, params = self.point(z)
            self.callback(self.n_points, x, params, float(np.max(np.abs(self.residual(z)))))

    def jacobian(self, z):
        """Jacobian at an accepted point; zero where the tolerance is met, which ends the trust-region iteration."""
        r = self.residual(z)
        self.report(z)
        if np.max(np.abs(r)) <= self.tol:
            return np.zeros((r.size, z.size))
        if self.user_jacobian is not None:
            J = np.asarray(self.user_jacobian(z.copy()), dtype=float)
            if J.shape != (r.size, z.size):
                raise ValueError(f"jacobian must return shape {(r.size, z.size)}, got {J.shape}")
            if not np.all(np.isfinite(J)):
                raise ValueError(f"jacobian returned non-finite values at z = {z}")
            J = J / self.scale[:, None]
        elif self.broyden and self.last_jacobian is not None and self._broyden_ok(r):
            dz = z - self.last_z
            J = self.last_jacobian + np.outer(r - self.last_r - self.last_jacobian @ dz, dz) / (dz @ dz)
        else:
            J = self._differences(z, r)
        self.last_jacobian, self.last_z, self.last_r = J, z.copy(), r.copy()
        return J

    def _broyden_ok(self, r) -> bool:
        """A rank-one update will do: the residual fell by at least half since the previous accepted point."""
        return float(np.max(np.abs(r))) <= 0.5 * float(np.max(np.abs(self.last_r)))

    def _stencil(self, zs):
        """Scaled residuals at stencil points (None where the flow fails), evaluated together."""
        return [None if e.raw is None else e.raw / self.scale for e in self.evaluate_many(zs)]

    def _differences(self, z, r0):
        J = np.empty((r0.size, z.size))
        h = self.step * np.maximum(1.0, np.abs(z))
        plus = z + np.diag(h)
        minus = z - np.diag(h)
        # first pass: every + point inside the bounds, and every - point a central scheme needs
        wanted = [("+", j) for j in range(z.size) if plus[j, j] <= self.upper[j]]
        wanted += [("-", j) for j in range(z.size) if self.central and minus[j, j] >= self.lower[j]]
        values = dict(zip(wanted, self._stencil([(plus if s == "+" else minus)[j] for s, j in wanted])))
        # second pass: the - points of columns whose + point failed or lay outside the bounds
        late = [("-", j) for j in range(z.size)
                if values.get(("+", j)) is None and ("-", j) not in values and minus[j, j] >= self.lower[j]]
        if late:
            values.update(zip(late, self._stencil([minus[j] for _, j in late])))
        for j in range(z.size):
            r_plus, r_minus = values.get(("+", j)), values.get(("-", j))
            if r_plus is not None and r_minus is not None:
                J[:, j] = (r_plus - r_minus) / (plus[j, j] - minus[j, j])
            elif r_plus is not None:
                J[:, j] = (r_plus - r0) / (plus[j, j] - z[j])
            elif r_minus is not None:
                J[:, j] = (r0 - r_minus) / (z[j] - minus[j, j])
            else:
                J[:, j] = 0.0
        return J

    def result(self, stop_reason: str | None) -> OrbitResult:
        x, params = self.point(self.best_z)
        iterations = self.n_points
        converged = self.best_norm <= self.tol
        counts = f"after {iterations} iterations and {self.n_evaluations} flow evaluations"
        if converged:
            message = f"converged: max|residual| = {self.best_norm:.3e} <= tol = {self.tol:.1e} {counts}"
        else:
            message = (f"not converged: best max|residual| = {self.best_norm:.3e} > tol = {self.tol:.1e} "
                       f"{counts}; stopped because {stop_reason}")
        if self.failures:
            message += f"; {self.failures} flow evaluations failed, the last with: {self.last_error}"
        return OrbitResult(x0=x, params=params, converged=converged, residual=self.best_norm,
                           residuals=self.best_residuals, n_evaluations=self.n_evaluations,
                           n_iterations=iterations, message=message, jacobian=self.last_jacobian,
                           aux=self.best.aux, xT=self.best.xT)


def _flow_output(output, shape):
    """(xT, aux) of a flow map's return value, xT checked against the state's shape."""
    if isinstance(output, tuple):
        if len(output) != 2:
            raise ValueError(f"flow_map must return xT or a tuple (xT, aux), got a tuple of length {len(output)}")
        xT, aux = output
    else:
        xT, aux = output, None
    xT = np.asarray(xT, dtype=float)
    if xT.shape != shape:
        raise ValueError(f"flow_map returned a state of shape {xT.shape}, expected {shape}")
    return xT, aux


def _state(x0, what: str) -> np.ndarray:
    x = np.array(x0, dtype=float)
    if x.ndim != 1 or x.size == 0:
        raise ValueError(f"{what} must be a non-empty 1-D array, got shape {x.shape}")
    if not np.all(np.isfinite(x)):
        raise ValueError(f"{what} must be finite, got {x}")
    return x


def _indices(value, n: int, what: str) -> np.ndarray:
    if value is None:
        return np.arange(n)
    idx = np.asarray(value)
    if idx.ndim != 1:
        raise ValueError(f"{what} must be a sequence of state indices, got {value!r}")
    if idx.size == 0:
        return np.empty(0, dtype=int)
    if not np.issubdtype(idx.dtype, np.integer):
        raise ValueError(f"{what} must contain integer state indices, got {value!r}")
    out_of_range = idx[(idx < 0) | (idx >= n)]
    if out_of_range.size:
        raise ValueError(f"{what} index {out_of_range[0]} is out of range for a state of size {n} "
                         f"(valid indices 0..{n - 1})")
    if np.unique(idx).size != idx.size:
        raise ValueError(f"{what} repeats indices: {value!r}")
    return idx.astype(int)


def _params(params) -> dict[str, float]:
    if params is None:
        return {}
    if not isinstance(params, Mapping):
        raise ValueError(f"params must be a mapping of names to numbers, got {type(params).__name__}")
    out = {}
    for name, value in params.items():
        try:
            number = float(value)
        except (TypeError, ValueError):
            raise ValueError(f"parameter {name!r} must be a number, got {value!r}") from None
        if not np.isfinite(number):
            raise ValueError(f"parameter {name!r} must be finite, got {value!r}")
        out[name] = number
    return out


def _free_names(free_params, params: dict[str, float]) -> list[str]:
    if free_params is None:
        return []
    names = [free_params] if isinstance(free_params, str) else list(free_params)
    unknown = [name for name in names if name not in params]
    if unknown:
        raise ValueError(f"free_params {unknown} are not in params (known: {sorted(params)})")
    if len(set(names)) != len(names):
        raise ValueError(f"free_params repeats names: {names}")
    return names


def _positive(value, what: str) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{what} must be a positive number, got {value!r}") from None
    if not (np.isfinite(number) and number > 0.0):
        raise ValueError(f"{what} must be a positive finite number, got {value!r}")
    return number


def _scale(scale, m: int) -> np.ndarray:
    if scale is None:
        return np.ones(m)
    s = np.asarray(scale, dtype=float)
    if s.ndim == 0:
        s = np.full(m, float(s))
    if s.shape != (m,):
        raise ValueError(f"scale must be a number or have one entry per residual ({m}), got shape {s.shape}")
    if not np.all(np.isfinite(s) & (s > 0.0)):
        raise ValueError(f"scale must be positive and finite, got {s}")
    return s


def _bounds(bounds, z0: np.ndarray, names: list[str]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Start, lower and upper bounds of the unknowns; a start on a bound moves inside by a relative 1e-8.

    The trust-region reflective iteration needs a strictly feasible start.
    """
    size = z0.size
    if bounds is None:
        return z0, np.full(size, -np.inf), np.full(size, np.inf)
    try:
        lower, upper = bounds
    except (TypeError, ValueError):
        raise ValueError("bounds must be a pair (lower, upper)") from None
    arrays = []
    for what, value in (("lower", lower), ("upper", upper)):
        a = np.asarray(value, dtype=float)
        if a.ndim == 0:
            a = np.full(size, float(a))
        if a.shape != (size,):
            raise ValueError(f"{what} bounds must be a number or have one entry per unknown ({size}: "
                             f"{', '.join(names)}), got shape {a.shape}")
        arrays.append(a)
    lower, upper = arrays
    start = z0.copy()
    for j, name in enumerate(names):
        lo, hi = lower[j], upper[j]
        if not lo < hi:
            raise ValueError(f"the lower bound of {name} must be below its upper bound, got {lo}, {hi}")
        if not lo <= z0[j] <= hi:
            raise ValueError(f"the starting guess of {name}, {z0[j]}, is outside its bounds [{lo}, {hi}]")
        inner_lo = lo + _BOUND_MARGIN * max(1.0, abs(lo)) if np.isfinite(lo) else lo
        inner_hi = hi - _BOUND_MARGIN * max(1.0, abs(hi)) if np.isfinite(hi) else hi
        start[j] = 0.5 * (lo + hi) if inner_lo >= inner_hi else min(max(z0[j], inner_lo), inner_hi)
    return start, lower, upper
