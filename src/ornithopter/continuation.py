"""Every periodic orbit of a flow map: deflated multi-start search, pseudo-arclength continuation, bifurcations.

The module works on the flow maps of :mod:`ornithopter.orbits`:
``flow_map(x, params)`` returns the state after one period, shape (n,), or a
tuple ``(xT, aux)``. The shooting problem is the one of
:func:`ornithopter.orbits.periodic_orbit`: the unknowns are

    z = (x_i for i in ``free``, p_k for k in ``free_params``),  shape (N,),

and the scaled residuals are

    r(z) = ((F(x, p) - x)_i for i in ``periodic``, e(x, F(x, p), p, aux)) / scale,  shape (m,).

Search (:func:`find_orbits`)
----------------------------
Starts are drawn over the box ``lower <= z <= upper`` (a scrambled Sobol or a
Latin-hypercube design of :mod:`scipy.stats.qmc`, seeded). From every start
the residual is driven to zero by damped Newton (Gauss-Newton steps from
forward-difference Jacobians, a backtracking line search) or, when that
fails, inside the box by the trust-region reflective method of
``scipy.optimize.least_squares``, then polished by Newton; the orbit it reaches
counts one *hit*, and its *basin share* is hits / starts. Then, from the same
start, the *deflated* residual (Farrell, Birkisson & Funke, SIAM J. Sci.
Comput. 37, 2015)

    G(z) = M(z) r(z),   M(z) = prod_i (1 / ||u(z) - u(z_i)||^p + shift),

is solved, with ``u = (z - lower) / (upper - lower)`` the unknowns in units of
the box and ``z_i`` every orbit found so far, so the iteration cannot return
to one of them (its Jacobian is ``M (r_z + r ∇log Mᵀ)``). A deflated solve
that ends with ``max|r| <= 1e-2`` is polished by Newton on the undeflated
residual; a new solution is deflated in turn and the deflated solve repeated
from the same start until it fails. Last, every solution seeds deflated solves
from its ``neighbours`` (a step of 0.15 box widths along each axis, both
ways), since a deflated iteration may stall in a local minimum of ``|G|``
that a start elsewhere avoids. Two solutions are the same orbit when
``distance(z_a, z_b) <= dedup_tol`` (default: the max-norm of ``u_a - u_b``).

Continuation (:func:`continue_orbit`)
-------------------------------------
One parameter ``λ`` is added to the unknowns, ``y = (z, λ)``, and the branch
``r(y) = 0`` is followed by Keller's pseudo-arclength method. The tangent
``t`` is the unit null vector of ``A = [r_z r_λ]`` (N × (N + 1)), oriented by
``tᵀ t_prev > 0``. From a point ``y_k`` the predictor is ``y_k + h t_k + (h²/2) κ`` (the curvature
``κ`` from the previous tangent) and the corrector solves
``r(y) = 0, t_kᵀ (y - y_pred) = 0`` by a chord iteration that starts from the
Jacobian of ``y_k`` extrapolated from that of ``y_{k-1}`` and is updated by
Broyden's rank-one formula; a fresh finite-difference Jacobian is taken when
the residual falls by less than half in an iteration, and one at every point
(its multipliers, the next tangent). The step ``h`` is scaled after each point
by ``0.1 rad / turn`` of the tangent (between 1/2 and 2), and a step whose
corrector fails or whose tangent turns by more than ``max_turn`` is retried
at half length. The branch passes folds, since ``λ`` is an unknown. With
``unit`` (typical sizes of ``z`` and ``λ``) all of this happens in
``y / unit``.

Floquet multipliers and bifurcations
------------------------------------
At every point the monodromy matrix ``Φ = ∂F/∂x`` on the ``periodic`` states
is read from the shooting Jacobian (``Φ = scale · r_x + I`` when ``periodic``
and ``free`` are the same states) or taken by finite differences
(:func:`ornithopter.orbits.monodromy`) otherwise; its eigenvalues are the
multipliers ``μ``, sorted by decreasing modulus, and an orbit is stable when
every ``|μ| < 1``. Between consecutive points the test functions of
Kuznetsov (Elements of Applied Bifurcation Theory, ch. 10) are watched:

fold
    ``t_λ``, the λ-component of the tangent, changes sign (a multiplier goes
    through +1 and the branch turns back);
period doubling
    ``det(Φ + I)`` changes sign (a real multiplier through -1);
Neimark-Sacker
    ``prod (|μ|² - 1)`` over the complex pairs changes sign, with the same
    number of complex pairs at both ends (a pair through the unit circle).

Each sign change is located on its step: trial points between the two points
(from their Hermite interpolant, corrected onto the branch) at zeros of the
test function of the Jacobians interpolated between the points computed so far
(no flow), else of the interpolated test-function values, each trial's test
functions from a fresh (central, or forward with ``locate_tol``) difference
Jacobian, until the next estimate moves by at most ``locate_tol`` (default
``1e-8 (1 + ||y||)``) along the step (at most 16 trial points, and no more once
|test function| has not halved in 3 of them: its noise floor).
:func:`switch_branch` starts the period-2 family at a period
doubling: the flow map is composed with itself, the branch of ``F∘F`` has two
tangents there (a two-dimensional null space of its ``[r_z r_λ]``), and the
predictor follows the one along which ``λ`` is stationary, the period-2
family being a parabola in ``λ`` about the bifurcation.

Two parameters (:func:`continue_bifurcation`)
---------------------------------------------
A fold or a period doubling is followed in a second parameter by the
minimally augmented system: the orbit's residuals plus the bordered test
function ``g`` of the matrix that is singular there (``r_z``, or ``Φ + I``),
with the unknowns ``(z, λ₁)`` continued in ``λ₂``.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.optimize import least_squares
from scipy.stats import qmc

from ornithopter.errors import InputError
from ornithopter.orbits import monodromy

__all__ = ["find_orbits", "continue_orbit", "switch_branch", "continue_bifurcation", "OrbitSearch", "FoundOrbit",
           "Branch", "BranchPoint", "Bifurcation"]

#: Largest step of a polishing Newton iteration, in units of the box (the max-norm of Δu).
_MAX_MOVE = 0.25

#: A search iterate with this max|r| (scaled) is polished by Newton on the undeflated residual.
_POLISH = 1e-2

#: Cap of log M, the deflation factor's logarithm (M = e^600 already divides out any root).
_LOG_M_MAX = 600.0

#: A search solve gives up when |G| has not halved over this many accepted iterations.
_STALL = 6

#: Distance (box units, max-norm) from a solution of the start of the deflated solve it seeds.
_SEED_OFFSET = 0.15

#: A polishing iterate may leave the box by this much (in box units).
_ESCAPE = 1.0

#: Backtracking halvings tried before a search iteration is given up.
_HALVINGS = 8

#: Angle [rad] between consecutive tangents the step control aims at.
_TARGET_TURN = 0.1

#: Most trial points of the location of one special point.
_LOCATE_ITER = 16

#: Corrector iterations before a continuation step is declared failed.
_CORRECTOR_ITER = 12


# ----------------------------------------------------------------------------------------------------------
# results
# ----------------------------------------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class FoundOrbit:
    """One periodic orbit found by :func:`find_orbits`.

    Attributes
    ----------
    x0 : ndarray, shape (n,)
        Initial state of the orbit.
    params : dict of str to float
        All parameters, the free ones at their solved values.
    z : ndarray, shape (N,)
        The unknowns ``(x0[free], params[free_params])``.
    residual : float
        Max-norm of the scaled residuals at ``z``.
    multipliers : ndarray of complex, shape (p,)
        Floquet multipliers on the ``periodic`` states, by decreasing modulus
        (NaN when the monodromy could not be computed).
    stable : bool
        True when every ``|multiplier| < 1``.
    jacobian : ndarray, shape (m, N)
        Forward-difference Jacobian of the scaled residuals at ``z``.
    hits : int
        Number of starts whose undeflated iteration reached this orbit.
    basin_share : float
        ``hits / n_starts``.
    found_by : str
        ``"start"`` (an undeflated iteration reached it) or ``"deflation"``.
    aux : object
        The flow map's auxiliary output at ``x0`` (None when it has none).
    """

    x0: np.ndarray
    params: dict[str, float]
    z: np.ndarray
    residual: float
    multipliers: np.ndarray
    stable: bool
    jacobian: np.ndarray
    hits: int
    basin_share: float
    found_by: str
    aux: Any = None


@dataclass(frozen=True, eq=False)
class OrbitSearch:
    """Outcome of :func:`find_orbits`.

    Attributes
    ----------
    orbits : list of FoundOrbit
        The distinct orbits found inside the bounds, in the order found.
    n_starts : int
        Number of starts.
    starts : ndarray, shape (n_starts, N)
        The starting unknowns.
    names : list of str
        Labels of the unknowns: ``"x[i]"`` for a free state, the name of a
        free parameter.
    n_evaluations : int
        Flow-map evaluations spent.
    n_outside : int
        Solutions found outside the bounds (deflated, not reported).
    """

    orbits: list[FoundOrbit]
    n_starts: int
    starts: np.ndarray
    names: list[str]
    n_evaluations: int
    n_outside: int = 0

    def __len__(self) -> int:
        return len(self.orbits)

    def to_pandas(self):
        """One row per orbit.

        Returns
        -------
        pandas.DataFrame
            Columns: the unknowns (:attr:`names`), ``residual``, ``stable``,
            ``hits``, ``basin_share``, ``found_by``, ``max_abs_multiplier``
            and ``multipliers`` (an array per row).
        """
        import pandas as pd

        rows = []
        for orbit in self.orbits:
            row = dict(zip(self.names, (float(v) for v in orbit.z)))
            row.update(residual=orbit.residual, stable=orbit.stable, hits=orbit.hits,
                       basin_share=orbit.basin_share, found_by=orbit.found_by,
                       max_abs_multiplier=_max_abs(orbit.multipliers), multipliers=orbit.multipliers)
            rows.append(row)
        columns = [*self.names, "residual", "stable", "hits", "basin_share", "found_by", "max_abs_multiplier",
                   "multipliers"]
        return pd.DataFrame(rows, columns=columns)

    def plot(self, ax=None):
        """Multipliers of every orbit on the unit circle, stable orbits filled.

        Parameters
        ----------
        ax : matplotlib.axes.Axes, optional
            Axes to draw on (default: a new figure).

        Returns
        -------
        matplotlib.figure.Figure
        """
        import matplotlib.pyplot as plt

        if ax is None:
            fig, ax = plt.subplots(figsize=(4.5, 4.5))
        else:
            fig = ax.figure
        angle = np.linspace(0.0, 2.0 * np.pi, 361)
        ax.plot(np.cos(angle), np.sin(angle), color="0.6", lw=0.8)
        for k, orbit in enumerate(self.orbits):
            mu = orbit.multipliers
            ax.scatter(mu.real, mu.imag, s=30, label=f"orbit {k} ({'stable' if orbit.stable else 'unstable'})",
                       facecolors=f"C{k % 10}" if orbit.stable else "none", edgecolors=f"C{k % 10}")
        ax.set_aspect("equal")
        ax.set_xlabel("Re μ")
        ax.set_ylabel("Im μ")
        if self.orbits:
            ax.legend(fontsize="small")
        return fig


@dataclass(frozen=True, eq=False)
class BranchPoint:
    """One point of a branch.

    Attributes
    ----------
    parameter_value : float
        The continuation parameter ``λ``.
    x0 : ndarray, shape (n,)
        Initial state of the orbit.
    params : dict of str to float
        All parameters (``λ`` and the free ones included).
    z : ndarray, shape (N,)
        The unknowns ``(x0[free], params[free_params])`` (``λ`` excluded).
    multipliers : ndarray of complex, shape (p,)
        Floquet multipliers, by decreasing modulus.
    stable : bool
        True when every ``|multiplier| < 1``.
    kind : str
        ``"start"``, ``"regular"``, ``"fold"``, ``"period_doubling"``,
        ``"neimark_sacker"`` or ``"end"``.
    residual : float
        Max-norm of the scaled residuals.
    tangent : ndarray, shape (N + 1,)
        Unit tangent of the branch in the scaled unknowns ``(z, λ) / unit``,
        oriented along the branch.
    aux : object
        The flow map's auxiliary output at ``x0``.
    """

    parameter_value: float
    x0: np.ndarray
    params: dict[str, float]
    z: np.ndarray
    multipliers: np.ndarray
    stable: bool
    kind: str
    residual: float
    tangent: np.ndarray
    aux: Any = None


@dataclass(frozen=True, eq=False)
class Bifurcation:
    """A special point located on a branch.

    Attributes
    ----------
    kind : str
        ``"fold"``, ``"period_doubling"`` or ``"neimark_sacker"``.
    parameter_value : float
        ``λ`` at the point.
    multiplier : complex
        The critical multiplier (closest to +1, to -1, or the complex one
        closest to the unit circle with positive imaginary part).
    index : int
        Index of the point in :attr:`Branch.points`.
    x0 : ndarray, shape (n,)
        Initial state of the orbit there.
    params : dict of str to float
        All parameters there.
    eigenvector : ndarray of complex, shape (p,)
        Unit eigenvector of the monodromy matrix for ``multiplier``, on the
        ``periodic`` states.
    test_value : float
        The test function at the located point (near zero).
    """

    kind: str
    parameter_value: float
    multiplier: complex
    index: int
    x0: np.ndarray
    params: dict[str, float]
    eigenvector: np.ndarray
    test_value: float = 0.0


@dataclass(frozen=True, eq=False)
class Branch:
    """Outcome of :func:`continue_orbit` or :func:`switch_branch`.

    Attributes
    ----------
    parameter : str
        Name of the continuation parameter.
    points : list of BranchPoint
        The points in the order of the branch, located special points
        included.
    bifurcations : list of Bifurcation
        The located special points, in the order of the branch.
    stop_reason : str or None
        Why the branch ended early; None when it left the range ``stop``.
    names : list of str
        Labels of the unknowns ``z``: ``"x[i]"`` for a free state, the name
        of a free parameter.
    period : int
        1, or 2 for a branch of the flow map composed with itself.
    n_evaluations : int
        Flow-map evaluations spent (a period-2 flow counts two).
    """

    parameter: str
    points: list[BranchPoint]
    bifurcations: list[Bifurcation]
    stop_reason: str | None
    names: list[str]
    period: int = 1
    n_evaluations: int = 0
    _setup: dict = field(default_factory=dict, repr=False)

    @property
    def complete(self) -> bool:
        """True when the branch reached an end of its range."""
        return self.stop_reason is None

    def to_pandas(self):
        """One row per point.

        Returns
        -------
        pandas.DataFrame
            Columns: the parameter's name, the unknowns (:attr:`names`),
            ``stable``, ``kind``, ``residual``, ``max_abs_multiplier`` and
            ``multipliers`` (an array per row).
        """
        import pandas as pd

        rows = []
        for point in self.points:
            row = {self.parameter: point.parameter_value}
            row.update(zip(self.names, (float(v) for v in point.z)))
            row.update(stable=point.stable, kind=point.kind, residual=point.residual,
                       max_abs_multiplier=_max_abs(point.multipliers), multipliers=point.multipliers)
            rows.append(row)
        columns = [self.parameter, *[n for n in self.names if n != self.parameter], "stable", "kind", "residual",
                   "max_abs_multiplier", "multipliers"]
        return pd.DataFrame(rows, columns=columns)

    def plot(self, y=None, ax=None):
        """Bifurcation diagram: ``λ`` against one column, stable solid, unstable dashed, special points marked.

        Parameters
        ----------
        y : str or int, optional
            A column of :meth:`to_pandas` or the index of an unknown
            (default: the first unknown).
        ax : matplotlib.axes.Axes, optional
            Axes to draw on (default: a new figure).

        Returns
        -------
        matplotlib.figure.Figure
        """
        import matplotlib.pyplot as plt

        frame = self.to_pandas()
        column = self.names[0 if y is None else y] if y is None or isinstance(y, (int, np.integer)) else y
        if column not in frame.columns:
            raise InputError("y", y, f"must be a column of the branch table: {list(frame.columns)[:-1]}")
        if ax is None:
            fig, ax = plt.subplots(figsize=(6.0, 4.0))
        else:
            fig = ax.figure
        lam = frame[self.parameter].to_numpy(float)
        val = frame[column].to_numpy(float)
        stable = frame["stable"].to_numpy(bool)
        start = 0
        for k in range(1, len(lam) + 1):
            if k == len(lam) or stable[k] != stable[start]:
                stop = min(k + 1, len(lam))
                ax.plot(lam[start:stop], val[start:stop], color="C0", ls="-" if stable[start] else "--",
                        lw=1.5 if stable[start] else 1.0)
                start = k
        markers = {"fold": ("s", "C3"), "period_doubling": ("D", "C2"), "neimark_sacker": ("o", "C1")}
        for kind, (marker, color) in markers.items():
            chosen = frame["kind"].to_numpy() == kind
            if chosen.any():
                ax.scatter(lam[chosen], val[chosen], marker=marker, color=color, zorder=3,
                           label=kind.replace("_", " "))
        ax.set_xlabel(self.parameter)
        ax.set_ylabel(column)
        if any(frame["kind"].isin(markers)):
            ax.legend(fontsize="small")
        return fig


# ----------------------------------------------------------------------------------------------------------
# the shooting system
# ----------------------------------------------------------------------------------------------------------

@dataclass
class _Eval:
    r: np.ndarray | None
    xT: np.ndarray | None = None
    aux: Any = None


class _System:
    """Scaled residuals ``r(y)`` of the unknowns ``y = z`` or ``y = (z, λ)``, with batch flows and FD Jacobians."""

    def __init__(self, flow_map, x_start, free_idx, periodic_idx, params, free_names, extra, scale, batch,
                 step, parameter=None, period=1, unit=None):
        self.flow_map, self.x_start, self.free_idx, self.periodic_idx = flow_map, x_start, free_idx, periodic_idx
        self.params, self.free_names, self.extra, self.batch = params, free_names, extra, batch
        self.step, self.parameter, self.period = step, parameter, period
        self.scale_given = scale
        self.scale = None
        self.n_evaluations = 0
        self.names = [f"x[{i}]" for i in free_idx] + list(free_names)
        # the unknowns the iteration sees are y / unit (continuation in scaled units); 1 when not given
        self.unit = None if unit is None else np.asarray(unit, dtype=float)
        self.trivial = False

    def raw(self, y):
        """The unknowns in their own units."""
        return y if self.unit is None else y * self.unit

    def scaled(self, y):
        """The unknowns in the units of the iteration."""
        return y if self.unit is None else y / self.unit

    def lam(self, y) -> float:
        """The continuation parameter of the iteration's unknowns."""
        return float(self.raw(y)[-1])

    def point(self, y):
        y = self.raw(y)
        nf = self.free_idx.size
        x = self.x_start.copy()
        x[self.free_idx] = y[:nf]
        params = dict(self.params)
        params.update(zip(self.free_names, (float(v) for v in y[nf:nf + len(self.free_names)])))
        if self.parameter is not None:
            params[self.parameter] = float(y[-1])
        return x, params

    def _flows(self, points):
        self.n_evaluations += len(points) * self.period
        if self.batch is None or len(points) == 1:
            out = []
            for x, p in points:
                try:
                    out.append(self.flow_map(x.copy(), dict(p)))
                except Exception as exc:  # a failed flow marks a failed trial point
                    out.append(exc)
            return out
        out = list(self.batch([(x.copy(), dict(p)) for x, p in points]))
        if len(out) != len(points):
            raise ValueError(f"batch must return one output per point: {len(points)} points, {len(out)} outputs")
        return out

    def evaluate(self, ys) -> list[_Eval]:
        points = [self.point(np.asarray(y, float)) for y in ys]
        return [self._finish(x, p, out) for (x, p), out in zip(points, self._flows(points))]

    def _finish(self, x, params, output) -> _Eval:
        if isinstance(output, Exception):
            return _Eval(None)
        if isinstance(output, tuple):
            xT, aux = output
        else:
            xT, aux = output, None
        xT = np.asarray(xT, dtype=float)
        if xT.shape != x.shape:
            raise ValueError(f"flow_map returned a state of shape {xT.shape}, expected {x.shape}")
        if not np.all(np.isfinite(xT)):
            return _Eval(None)
        raw = xT[self.periodic_idx] - x[self.periodic_idx]
        if self.extra is not None:
            try:
                more = np.atleast_1d(np.asarray(self.extra(x.copy(), xT.copy(), dict(params), aux), dtype=float))
            except Exception:  # a failed extra condition marks a failed trial point
                return _Eval(None)
            if not np.all(np.isfinite(more)):
                return _Eval(None)
            raw = np.concatenate([raw, more.ravel()])
        if self.scale is None:
            self.scale = _scale(self.scale_given, raw.size)
        if raw.size != self.scale.size:
            raise ValueError(f"the residual has {raw.size} entries here and {self.scale.size} elsewhere")
        return _Eval(raw / self.scale, xT, aux)

    def residual(self, y) -> _Eval:
        return self.evaluate([y])[0]

    def accept(self, y):
        """A point of the branch was accepted at y (nothing to update here)."""

    def fd_steps(self, y):
        """The finite-difference steps of the Jacobian at y, shape (N,) (N + 1 with λ)."""
        return self.step * np.maximum(1.0, np.abs(y))

    def jacobian(self, y, r0, central=False):
        """Forward- (or central-) difference Jacobian of r at y; one-sided where a flow fails."""
        h = self.fd_steps(y)
        plus = y + np.diag(h)
        if central:
            both = self.evaluate(list(plus) + list(y - np.diag(h)))
            J = np.empty((r0.size, y.size))
            for j in range(y.size):
                a, b = both[j].r, both[y.size + j].r
                if a is not None and b is not None:
                    J[:, j] = (a - b) / (2.0 * h[j])
                elif a is not None:
                    J[:, j] = (a - r0) / h[j]
                elif b is not None:
                    J[:, j] = (r0 - b) / h[j]
                else:
                    return None
            return J
        values = self.evaluate(list(plus))
        J = np.empty((r0.size, y.size))
        bad = [j for j, e in enumerate(values) if e.r is None]
        back = dict(zip(bad, self.evaluate([y - h[j] * np.eye(y.size)[j] for j in bad]))) if bad else {}
        for j in range(y.size):
            if values[j].r is not None:
                J[:, j] = (values[j].r - r0) / h[j]
            elif back[j].r is not None:
                J[:, j] = (r0 - back[j].r) / h[j]
            else:
                return None
        return J

    def phi(self, y, J):
        """Monodromy matrix on the periodic states (None when it cannot be computed)."""
        npd = self.periodic_idx.size
        if set(self.free_idx.tolist()) == set(self.periodic_idx.tolist()):
            where = {int(i): k for k, i in enumerate(self.free_idx)}
            cols = [where[int(i)] for i in self.periodic_idx]
            J = J[:npd][:, cols]
            if self.unit is not None:
                J = J / self.unit[cols]
            return self.scale[:npd, None] * J + np.eye(npd)
        x, params = self.point(y)
        try:
            return monodromy(self.flow_map, x, params=params, indices=self.periodic_idx, step=max(self.step, 1e-7),
                             scheme="forward", batch=self.batch)
        except Exception:  # a monodromy that cannot be taken leaves NaN multipliers
            return None


def _eig(phi, p):
    if phi is None:
        return np.full(p, np.nan + 0j), np.full((p, p), np.nan + 0j)
    values, vectors = np.linalg.eig(phi)
    order = np.argsort(-np.abs(values), kind="stable")
    return values[order].astype(complex), vectors[:, order].astype(complex)


def _stable(mu, trivial=False) -> bool:
    """Every multiplier inside the unit circle (with ``trivial``, all but the one closest to +1)."""
    mu = np.asarray(mu)
    if trivial and mu.size:
        mu = np.delete(mu, int(np.argmin(np.abs(mu - 1.0))))
    return bool(np.all(np.isfinite(mu)) and np.all(np.abs(mu) < 1.0))


def _max_abs(mu) -> float:
    return float(np.max(np.abs(mu))) if np.size(mu) else float("nan")


def _norm(r) -> float:
    return float(np.max(np.abs(r))) if r.size else 0.0


# ----------------------------------------------------------------------------------------------------------
# input checks
# ----------------------------------------------------------------------------------------------------------

def _scale(scale, m):
    if scale is None:
        return np.ones(m)
    s = np.asarray(scale, dtype=float)
    if s.ndim == 0:
        s = np.full(m, float(s))
    if s.shape != (m,) or not np.all(np.isfinite(s) & (s > 0)):
        raise InputError("scale", scale, f"must be a positive number or {m} positive numbers (one per residual)")
    return s


def _setup(flow_map, x0, free, periodic, params, free_params, extra, batch, step, tol, max_iter):
    if not callable(flow_map):
        raise InputError("flow_map", flow_map, "must be callable")
    try:
        x = np.array(x0, dtype=float)
    except (TypeError, ValueError):
        raise InputError("x0", x0, "must be a 1-D array of numbers") from None
    if x.ndim != 1 or x.size == 0 or not np.all(np.isfinite(x)):
        raise InputError("x0", x0, "must be a non-empty 1-D array of finite numbers")
    free_idx = _indices(free, x.size, "free")
    periodic_idx = _indices(periodic, x.size, "periodic")
    if params is None:
        params = {}
    if not isinstance(params, Mapping):
        raise InputError("params", params, "must be a mapping of names to numbers")
    clean = {}
    for name, value in params.items():
        try:
            clean[name] = float(value)
        except (TypeError, ValueError):
            raise InputError(f"params.{name}", value, "must be a number") from None
        if not math.isfinite(clean[name]):
            raise InputError(f"params.{name}", value, "must be finite")
    names = [free_params] if isinstance(free_params, str) else list(free_params or ())
    for name in names:
        if name not in clean:
            raise InputError("free_params", name, f"must be one of params: {sorted(clean)}")
    if len(set(names)) != len(names):
        raise InputError("free_params", names, "must not repeat a name")
    if free_idx.size + len(names) == 0:
        raise InputError("free", free, "there must be at least one unknown: free states or free_params")
    if periodic_idx.size == 0 and extra is None:
        raise InputError("periodic", periodic, "there must be at least one residual: periodic states or extra")
    for what, value in (("extra", extra), ("batch", batch)):
        if value is not None and not callable(value):
            raise InputError(what, value, "must be callable")
    for what, value in (("step", step), ("tol", tol)):
        if not (isinstance(value, (int, float, np.floating, np.integer)) and math.isfinite(value) and value > 0):
            raise InputError(what, value, "must be a positive finite number")
    if isinstance(max_iter, bool) or not isinstance(max_iter, (int, np.integer)) or max_iter < 1:
        raise InputError("max_iter", max_iter, "must be a positive integer")
    return x, free_idx, periodic_idx, clean, names


def _indices(value, n, what):
    if value is None:
        return np.arange(n)
    idx = np.asarray(value)
    if idx.size == 0:
        return np.empty(0, dtype=int)
    if idx.ndim != 1 or not np.issubdtype(idx.dtype, np.integer):
        raise InputError(what, value, "must be a sequence of integer state indices")
    if np.any((idx < 0) | (idx >= n)):
        raise InputError(what, value, f"state indices must lie in 0..{n - 1}")
    if np.unique(idx).size != idx.size:
        raise InputError(what, value, "must not repeat an index")
    return idx.astype(int)


def _count(value, what, minimum=1):
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise InputError(what, value, f"must be an integer >= {minimum}")
    return int(value)


# ----------------------------------------------------------------------------------------------------------
# the search
# ----------------------------------------------------------------------------------------------------------

def find_orbits(
    flow_map: Callable[[np.ndarray, dict[str, float]], Any],
    x0,
    *,
    lower,
    upper,
    free=None,
    periodic=None,
    params: Mapping[str, float] | None = None,
    free_params: Sequence[str] | str = (),
    extra: Callable[[np.ndarray, np.ndarray, dict[str, float], Any], Any] | None = None,
    scale=None,
    starts: int = 32,
    design="sobol",
    seed: int | None = 0,
    deflation: bool | str = True,
    power: float = 2.0,
    shift: float = 1.0,
    tol: float = 1e-10,
    max_iter: int = 50,
    step: float = 1e-7,
    jacobian: str = "forward",
    batch: Callable[[list[tuple[np.ndarray, dict[str, float]]]], Sequence[Any]] | None = None,
    neighbours: int | None = None,
    trivial: bool = False,
    distance: Callable[[np.ndarray, np.ndarray], float] | None = None,
    dedup_tol: float = 1e-6,
    progress: Callable[[int, int], Any] | None = None,
) -> OrbitSearch:
    """Search for every periodic orbit of a flow map: many starts plus deflation.

    Parameters
    ----------
    flow_map : callable
        ``flow_map(x, params)`` returning the state after one period, shape
        (n,), or a tuple ``(xT, aux)``. One that raises or returns non-finite
        values marks a failed trial point.
    x0 : array_like, shape (n,)
        A state: its entries not in ``free`` are held (phase conditions).
    lower, upper : array_like, shape (N,)
        Bounds of the unknowns ``z = (x0[free], params[free_params])``: the
        box the starts are drawn from and the one a reported orbit lies in.
        The iterations may leave it (up to one box width), and orbits found
        outside are deflated but not reported.
    free, periodic, params, free_params, extra, scale
        As in :func:`ornithopter.orbits.periodic_orbit`.
    starts : int, optional
        Number of starts.
    design : {"sobol", "lhs", "random"} or array_like, shape (starts, N), optional
        How the starts are drawn over the box (scrambled Sobol sequence,
        Latin hypercube, uniform), or the starting unknowns themselves.
    seed : int or None, optional
        Seed of the design.
    deflation : bool or "new", optional
        After the undeflated iteration from a start, solve the deflated
        residual from the same start until it fails, then from the
        neighbours of every orbit found (default True); ``"new"``: the
        deflated solves from a start only when its undeflated one failed or
        found a new orbit; False: plain multi-start.
    neighbours : int, optional
        Deflated solves started next to each orbit found, a step of 0.15 box
        widths along one axis, both ways, axis after axis (default ``2 N``;
        0: none).
    trivial : bool, optional
        Leave the multiplier closest to +1 out of the stability test: the
        trivial multiplier of an autonomous system's orbit.
    power, shift : float, optional
        Deflation exponent ``p`` and shift ``σ``.
    tol : float, optional
        Convergence tolerance on the max-norm of the scaled residuals.
    max_iter : int, optional
        Iterations (Jacobians) per solve, and per polishing Newton.
    step : float, optional
        Relative finite-difference step, ``h_j = step * max(1, |z_j|)``.
    jacobian : {"forward", "broyden"}, optional
        A forward-difference Jacobian (``N`` flows) at every accepted
        iterate, or Broyden's rank-one update of the previous one (no flow)
        where the residual fell by half or more since it.
    batch : callable, optional
        ``batch(points)`` with ``points`` a list of ``(x, params)``, returning
        one flow-map output per point (an exception instance marks a failure);
        the ``N`` stencil flows of a Jacobian go through one call.
    distance : callable, optional
        ``distance(z_a, z_b)``, shape (N,) each; default the max-norm of their
        difference in box units.
    dedup_tol : float, optional
        Two solutions closer than this are one orbit.
    progress : callable, optional
        ``progress(done, n_starts)``, called after each start.

    Returns
    -------
    OrbitSearch

    Raises
    ------
    ornithopter.errors.InputError
        On bad input (bounds with ``lower >= upper``, shapes, unknown
        parameter names, a design of the wrong shape), before any flow.

    Examples
    --------
    The fixed points of ``x ↦ x + (x - 1)(x - 2)(x - 3)``, from starts that
    all lie next to 1:

    >>> import numpy as np
    >>> def flow(x, params):
    ...     return x + (x - 1) * (x - 2) * (x - 3)
    >>> search = find_orbits(flow, [0.0], lower=[0.0], upper=[4.0], design=np.full((4, 1), 0.9))
    >>> sorted(round(float(o.z[0]), 9) for o in search.orbits)
    [1.0, 2.0, 3.0]
    >>> [o.hits for o in sorted(search.orbits, key=lambda o: o.z[0])]
    [4, 0, 0]
    """
    x_start, free_idx, periodic_idx, params, free_names = _setup(
        flow_map, x0, free, periodic, params, free_params, extra, batch, step, tol, max_iter)
    n_unknowns = free_idx.size + len(free_names)
    names = [f"x[{i}]" for i in free_idx] + list(free_names)
    lo = _bound_array(lower, n_unknowns, "lower", names)
    hi = _bound_array(upper, n_unknowns, "upper", names)
    for j, name in enumerate(names):
        if not lo[j] < hi[j]:
            raise InputError(f"lower[{j}]", float(lo[j]),
                             f"the lower bound of {name} must be below its upper bound {hi[j]}")
    for what, value in (("power", power), ("dedup_tol", dedup_tol)):
        if not (isinstance(value, (int, float, np.floating)) and math.isfinite(value) and value > 0):
            raise InputError(what, value, "must be a positive finite number")
    if not (isinstance(shift, (int, float, np.floating)) and math.isfinite(shift) and shift >= 0):
        raise InputError("shift", shift, "must be a finite number >= 0")
    if isinstance(deflation, str) and deflation != "new" or not isinstance(deflation, (bool, np.bool_, str)):
        raise InputError("deflation", deflation, "must be True, False or 'new'")
    deflation = deflation if deflation == "new" else bool(deflation)
    if jacobian not in ("forward", "broyden"):
        raise InputError("jacobian", jacobian, "must be 'forward' or 'broyden'")
    if distance is not None and not callable(distance):
        raise InputError("distance", distance, "must be callable")
    if progress is not None and not callable(progress):
        raise InputError("progress", progress, "must be callable")
    z_starts = _design(design, _count(starts, "starts"), seed, lo, hi)
    n_neighbours = 2 * n_unknowns if neighbours is None else _count(neighbours, "neighbours", 0)

    width = hi - lo
    system = _System(flow_map, x_start, free_idx, periodic_idx, params, free_names, extra, scale, batch, step)
    trivial = bool(trivial)
    if distance is None:
        def distance(a, b):
            return float(np.max(np.abs((a - b) / width)))

    roots: list[np.ndarray] = []       # every solution (inside or outside the box), deflated
    found: list[dict] = []             # the solutions inside the box
    n_outside = 0

    def register(z, ev, J, how):
        nonlocal n_outside
        for k, root in enumerate(roots):
            if distance(z, root) <= dedup_tol:
                return k
        roots.append(z.copy())
        inside = bool(np.all(z >= lo - 1e-12 * np.maximum(1, np.abs(lo)))
                      and np.all(z <= hi + 1e-12 * np.maximum(1, np.abs(hi))))
        if inside:
            found.append(dict(z=z.copy(), ev=ev, J=J, hits=0, how=how, root=len(roots) - 1))
        else:
            n_outside += 1
        return len(roots) - 1

    def solve(z0, deflate):
        return _solve(system, z0, roots if deflate else [], lo, width, tol, max_iter, power, shift,
                      broyden=jacobian == "broyden")

    for k, z0 in enumerate(z_starts):
        n_before = len(roots)
        outcome = solve(z0, False)
        if outcome is not None:
            index = register(*outcome, "start")
            for orbit in found:
                if orbit["root"] == index:
                    orbit["hits"] += 1
        fresh = outcome is None or len(roots) > n_before
        while deflation is True or (deflation == "new" and fresh):
            outcome = solve(z0, True)
            if outcome is None:
                break
            before = len(roots)
            register(*outcome, "deflation")
            if len(roots) == before:  # the deflated iteration came back to a known orbit: nothing new here
                break
        if progress is not None:
            progress(k + 1, len(z_starts))
    # every solution seeds one more deflated solve, from a point next to it (the deflation pushes away from it)
    seeded = 0
    while deflation and seeded < len(roots):  # True or "new"
        root = roots[seeded]
        seeded += 1
        for j in range(n_neighbours):   # a step along each axis, both ways, in turn
            start = root.copy()
            axis = (j // 2) % n_unknowns
            start[axis] += (1 if j % 2 == 0 else -1) * _SEED_OFFSET * width[axis] * (1 + j // (2 * n_unknowns))
            while True:
                outcome = solve(start, True)
                if outcome is None:
                    break
                before = len(roots)
                register(*outcome, "deflation")
                if len(roots) == before:
                    break

    orbits = []
    for item in found:
        z, ev = item["z"], item["ev"]
        x, p = system.point(z)
        mu, _ = _eig(system.phi(z, item["J"]), periodic_idx.size)
        orbits.append(FoundOrbit(x0=x, params=p, z=z, residual=_norm(ev.r), multipliers=mu,
                                 stable=_stable(mu, trivial),
                                 jacobian=item["J"], hits=item["hits"], basin_share=item["hits"] / len(z_starts),
                                 found_by=item["how"], aux=ev.aux))
    return OrbitSearch(orbits=orbits, n_starts=len(z_starts), starts=z_starts, names=names,
                       n_evaluations=system.n_evaluations, n_outside=n_outside)


def _bound_array(value, size, what, names):
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(what, value, "must be numbers") from None
    if a.ndim == 0:
        a = np.full(size, float(a))
    if a.shape != (size,):
        raise InputError(what, value, f"must have one entry per unknown ({size}: {', '.join(names)})")
    if not np.all(np.isfinite(a)):
        raise InputError(what, value, "must be finite")
    return a


def _design(design, n, seed, lo, hi):
    d = lo.size
    if isinstance(design, str):
        if design == "sobol":
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # Sobol balance warning for a count that is not a power of 2
                unit = qmc.Sobol(d, scramble=True, seed=seed).random(n)
        elif design == "lhs":
            unit = qmc.LatinHypercube(d, seed=seed).random(n)
        elif design == "random":
            unit = np.random.default_rng(seed).random((n, d))
        else:
            raise InputError("design", design, "must be 'sobol', 'lhs', 'random' or an array of starts")
        return qmc.scale(unit, lo, hi)
    try:
        z = np.array(design, dtype=float)
    except (TypeError, ValueError):
        raise InputError("design", design, "must be 'sobol', 'lhs', 'random' or an array of starts") from None
    if z.ndim != 2 or z.shape[1] != d or z.shape[0] == 0 or not np.all(np.isfinite(z)):
        raise InputError("design", design, f"an array of starts must have shape (starts, {d}) and be finite")
    return z


def _deflation(u, roots_u, power, shift):
    """log M(u) (at most _LOG_M_MAX) and its gradient in u, in a form that cannot overflow.

    ``log(d^-p + σ) = -p log d + log1p(σ d^p)`` and its gradient ``-p (u - u_i) / (d² (1 + σ d^p))``.
    """
    log_m, grad = 0.0, np.zeros_like(u)
    for root in roots_u:
        diff = u - root
        dist = max(float(np.linalg.norm(diff)), 1e-150)
        dp = math.exp(min(power * math.log(dist), 700.0))
        log_m += -power * math.log(dist) + math.log1p(shift * dp)
        grad += -power * diff / (dist * dist * (1.0 + shift * dp))
    return min(log_m, _LOG_M_MAX), grad


def _solve(system, z0, roots, lo, width, tol, max_iter, power, shift, broyden=False):
    """Solve r(z) = 0 from z0 inside the box, deflated by ``roots``; then polish undeflated.

    An undeflated solve tries damped Newton first. The (deflated) residual is minimised by the trust-region
    reflective method of
    ``scipy.optimize.least_squares`` within the box; a point it leaves with ``max|r| <= _POLISH`` is
    polished by Newton on the undeflated residual. Returns (z, evaluation, Jacobian at z) or None.
    With ``broyden``, the Jacobian of an accepted iterate where |G| fell by half or more since the
    previous one is the previous one's with Broyden's rank-one update (no flows).
    """
    roots_u = [(root - lo) / width for root in roots]
    first = system.residual(np.asarray(z0, float))
    if first.r is None:
        return None
    if not roots_u:
        # an undeflated solve: damped Newton first (it may leave the box by a box width on its way), the
        # trust region inside the box when that fails
        newton = _newton(system, np.asarray(z0, float), first, lo, width, tol, max_iter)
        if newton is not None:
            return newton
    penalty = np.full(first.r.size, 1e6 * max(1.0, _norm(first.r)))
    cache: dict[bytes, _Eval] = {z0.tobytes(): first}

    def evaluate(z):
        key = z.tobytes()
        if key not in cache:
            cache.clear()
            cache[key] = system.residual(z)
        return cache[key]

    def deflated(z):
        ev = evaluate(z)
        if ev.r is None:
            return penalty
        if not roots_u:
            return ev.r
        return math.exp(_deflation((z - lo) / width, roots_u, power, shift)[0]) * ev.r

    merits: list[float] = []
    last: list = []
    best: list = []   # [|G|, z] of the best accepted iterate

    def jacobian(z):
        ev = evaluate(z)
        if ev.r is None or _norm(ev.r) <= tol:
            return np.zeros((penalty.size, z.size))  # met (or failed): ends the iteration
        # called at each accepted iterate: give up after max_iter of them, or when |G| has not halved over the
        # last _STALL
        g = deflated(z)
        merits.append(float(np.linalg.norm(g)))
        if not best or merits[-1] < best[0]:
            best[:] = [merits[-1], z.copy()]
        if len(merits) > max_iter or (len(merits) > _STALL and merits[-1] > 0.5 * merits[-1 - _STALL]):
            raise _Stalled
        if broyden and last and merits[-1] <= 0.5 * merits[-2]:
            z_prev, g_prev, jg_prev = last
            dz = z - z_prev
            jg = jg_prev + np.outer(g - g_prev - jg_prev @ dz, dz) / (dz @ dz)
            last[:] = [z.copy(), g.copy(), jg]
            return jg
        jg = fresh_jacobian(z, ev)
        if broyden:
            last[:] = [z.copy(), g.copy(), jg]
        return jg

    def fresh_jacobian(z, ev):
        J = system.jacobian(z, ev.r)
        if J is None:
            return np.zeros((penalty.size, z.size))
        if not roots_u:
            return J
        log_m, grad_u = _deflation((z - lo) / width, roots_u, power, shift)
        m = math.exp(log_m)
        return m * J + np.outer(m * ev.r, grad_u / width)

    inner = 1e-9 * width
    start = np.clip(np.asarray(z0, float), lo + inner, lo + width - inner)
    try:
        z_end = least_squares(deflated, start, jac=jacobian, bounds=(lo, lo + width), method="trf",
                              x_scale="jac", max_nfev=4 * max_iter + 4, ftol=1e-8, xtol=1e-10, gtol=1e-15).x
    except _Stalled:
        z_end = best[1]
    ev = evaluate(z_end)
    if ev.r is None or _norm(ev.r) > _POLISH:
        return None
    return _newton(system, z_end, ev, lo, width, tol, max_iter)


class _Stalled(Exception):
    """A search iteration that stopped making progress."""


def _newton(system, z, ev, lo, width, tol, max_iter):
    """Damped Newton (Gauss-Newton) polish of r(z) = 0: (z, evaluation, Jacobian at z) on success, else None."""
    for _ in range(max_iter):
        norm = _norm(ev.r)
        J = system.jacobian(z, ev.r)
        if J is None:
            return None
        if norm <= tol:
            return z, ev, J
        delta = np.linalg.lstsq(J, -ev.r, rcond=None)[0]
        if not np.all(np.isfinite(delta)):
            return None
        move = float(np.max(np.abs(delta / width)))
        if move > _MAX_MOVE:
            delta *= _MAX_MOVE / move
        merit = float(np.linalg.norm(ev.r))
        alpha = 1.0
        for _ in range(_HALVINGS):
            trial = z + alpha * delta
            u_trial = (trial - lo) / width
            if np.all(u_trial >= -_ESCAPE) and np.all(u_trial <= 1.0 + _ESCAPE):
                ev_trial = system.residual(trial)
                if ev_trial.r is not None and float(np.linalg.norm(ev_trial.r)) < (1.0 - 1e-4 * alpha) * merit:
                    z, ev = trial, ev_trial
                    break
            alpha *= 0.5
        else:
            return None
    return None


# ----------------------------------------------------------------------------------------------------------
# continuation
# ----------------------------------------------------------------------------------------------------------

def continue_orbit(
    flow_map: Callable[[np.ndarray, dict[str, float]], Any],
    x0,
    parameter: str,
    stop: tuple[float, float],
    *,
    params: Mapping[str, float],
    free=None,
    periodic=None,
    free_params: Sequence[str] | str = (),
    extra: Callable[[np.ndarray, np.ndarray, dict[str, float], Any], Any] | None = None,
    scale=None,
    step: float | None = None,
    min_step: float | None = None,
    max_step: float | None = None,
    max_points: int = 200,
    tol: float = 1e-10,
    step_fd: float = 1e-7,
    batch: Callable[[list[tuple[np.ndarray, dict[str, float]]]], Sequence[Any]] | None = None,
    direction: int = +1,
    locate: bool = True,
    locate_tol: float | None = None,
    unit=None,
    trivial: bool = False,
    max_turn: float = 0.5,
    progress: Callable[[int, int], Any] | None = None,
    callback: Callable[[BranchPoint], Any] | None = None,
) -> Branch:
    """Follow a family of periodic orbits in one parameter by pseudo-arclength continuation.

    Parameters
    ----------
    flow_map : callable
        ``flow_map(x, params)`` returning the state after one period, shape
        (n,), or a tuple ``(xT, aux)``.
    x0 : array_like, shape (n,)
        Initial state of an orbit at ``params`` (it is corrected first, at
        the given parameter value).
    parameter : str
        The continuation parameter ``λ``, a key of ``params`` not in
        ``free_params``; its ``params`` value starts the branch.
    stop : tuple (lo, hi)
        The range of ``λ``: the branch ends when it leaves it, with a point
        exactly at the end it crossed.
    params : mapping of str to float
        All parameters.
    free, periodic, free_params, extra, scale
        As in :func:`ornithopter.orbits.periodic_orbit`; the residuals must
        be as many as the unknowns ``z`` (a square system).
    step : float, optional
        First arclength step in the scaled unknowns ``(z, λ) / unit``
        (default ``(hi - lo) / 50`` in units of λ).
    min_step, max_step : float, optional
        Smallest and largest step (default ``step / 1e4`` and ``4 * step``).
    max_points : int, optional
        Most regular points (special points come in addition).
    tol : float, optional
        Corrector tolerance on the max-norm of the scaled residuals.
    step_fd : float, optional
        Relative finite-difference step of the Jacobians.
    batch : callable, optional
        As in :func:`find_orbits`; the ``N + 1`` stencil flows of a Jacobian
        go through one call.
    direction : {+1, -1}, optional
        Start towards increasing or decreasing ``λ``.
    locate : bool, optional
        Detect and locate folds, period doublings and Neimark-Sacker points.
    locate_tol : float, optional
        Accuracy of a located special point, as a distance along the branch
        in the scaled unknowns ``(z, λ) / unit``. Default ``1e-8 (1 + ||y||)``,
        with the test functions of every trial point from central
        differences (``2 N + 2`` flows); a given tolerance takes forward ones
        (``N + 1`` flows), whose error it must exceed.
    unit : array_like, shape (N + 1,), optional
        Typical size of each unknown ``z`` and of ``λ`` (last), positive: the
        continuation works in ``(z, λ) / unit``, so arclength, tangents and
        steps weigh the unknowns alike; the finite-difference steps apply to
        the scaled unknowns too. Default 1.
    trivial : bool, optional
        Leave the multiplier closest to +1 out of the stability test (an
        autonomous system's orbit, whose period is then a free parameter
        and one state a phase condition).
    max_turn : float, optional
        Largest angle [rad] between consecutive tangents before a step is
        retried shorter.
    progress : callable, optional
        ``progress(points, max_points)``, called after each point.
    callback : callable, optional
        ``callback(point)`` after each point; returning False stops the
        branch.

    Returns
    -------
    Branch
        ``stop_reason`` says why a branch ended before leaving the range
        (the start not converging, the step falling below ``min_step``,
        ``max_points``, a callback).

    Raises
    ------
    ornithopter.errors.InputError
        On bad input: ``parameter`` not in ``params`` or in ``free_params``,
        an empty range, a start outside it, a system that is not square.

    Examples
    --------
    The fixed points of ``x ↦ x + x² - λ`` form the parabola ``x = ±√λ``,
    with a fold at ``λ = 0``:

    >>> def flow(x, params):
    ...     return x + x**2 - params["lam"]
    >>> branch = continue_orbit(flow, [-1.0], "lam", (-0.5, 1.0), params={"lam": 1.0}, direction=-1)
    >>> [b.kind for b in branch.bifurcations]
    ['fold']
    >>> abs(branch.bifurcations[0].parameter_value) < 1e-8
    True
    >>> round(branch.points[-1].parameter_value, 12), round(float(branch.points[-1].x0[0]), 9)
    (1.0, 1.0)
    """
    x_start, free_idx, periodic_idx, params, free_names = _setup(
        flow_map, x0, free, periodic, params, free_params, extra, batch, step_fd, tol, 1)
    lo, hi = _range(stop, params, parameter, free_names)
    units = _units(unit, free_idx.size + len(free_names) + 1)
    if step is None:
        step = (hi - lo) / 50.0 / (1.0 if units is None else units[-1])
    opts = _options(step, min_step, max_step, max_points, direction, max_turn, progress, callback, lo, hi,
                    locate_tol=locate_tol)
    system = _System(flow_map, x_start, free_idx, periodic_idx, params, free_names, extra, scale, batch, step_fd,
                     parameter=parameter, unit=units)
    system.trivial = bool(trivial)
    setup = dict(flow_map=flow_map, x0=x_start, parameter=parameter, stop=(lo, hi), params=params, free=free_idx,
                 periodic=periodic_idx, free_params=free_names, extra=extra, scale=scale, batch=batch,
                 step_fd=step_fd, tol=tol, locate=locate, unit=units, trivial=bool(trivial), **opts)

    z0 = np.concatenate([x_start[free_idx], [params[k] for k in free_names]])
    y0 = system.scaled(np.concatenate([z0, [params[parameter]]]))
    first = system.residual(y0)
    if first.r is None:
        return _failed_start(system, parameter, setup, "the flow map could not be evaluated at the start")
    if first.r.size != z0.size:
        raise InputError("periodic", periodic_idx.tolist(),
                         f"continuation needs as many residuals as unknowns: {first.r.size} residuals "
                         f"(periodic states and extra conditions), {z0.size} unknowns (free states and free_params)")
    start = _correct_fixed(system, y0, first, tol)
    if start is None:
        return _failed_start(system, parameter, setup,
                             f"the start did not converge at {parameter} = {params[parameter]:g} "
                             f"(max|residual| above {tol:g})")
    y, ev, A = start
    t = _null(A)
    if t[-1] * direction < 0 or (t[-1] == 0 and t[0] < 0):
        t = -t
    return _march(system, y, ev, A, t, parameter, lo, hi, tol, locate, opts, setup, period=1)


def switch_branch(
    branch: Branch,
    bifurcation: Bifurcation,
    flow_map: Callable[[np.ndarray, dict[str, float]], Any],
    *,
    amplitude: float | None = None,
    stop: tuple[float, float] | None = None,
    step: float | None = None,
    max_points: int | None = None,
    batch: Callable[[list[tuple[np.ndarray, dict[str, float]]]], Sequence[Any]] | None = None,
    locate: bool | None = None,
    progress: Callable[[int, int], Any] | None = None,
    callback: Callable[[BranchPoint], Any] | None = None,
) -> Branch:
    """Continue the period-2 family that starts at a period doubling of a branch.

    Parameters
    ----------
    branch : Branch
        A branch from :func:`continue_orbit`.
    bifurcation : Bifurcation
        One of ``branch.bifurcations``, of kind ``"period_doubling"``.
    flow_map : callable
        The flow map of ``branch``; the new branch follows the fixed points of
        ``flow_map`` composed with itself (``extra`` sees the state after two
        periods and the ``aux`` of the second).
    amplitude : float, optional
        Length of the first step along the period-2 tangent (default a
        quarter of the first step of ``branch``), halved until the corrector
        lands on a period-2 orbit.
    stop, step, max_points, locate, progress, callback
        As in :func:`continue_orbit` (default: those of ``branch``).
    batch : callable, optional
        ``batch`` of the one-period flow map (default that of ``branch``);
        each batch of period-2 flows makes two calls.

    Returns
    -------
    Branch
        ``period == 2``; its first point is the period doubling, the others'
        ``x0`` start period-2 orbits, and the multipliers are those of the
        composed map.

    Raises
    ------
    ornithopter.errors.InputError
        When ``bifurcation`` is not a period doubling of ``branch``.
    """
    if not isinstance(branch, Branch) or not branch._setup:
        raise InputError("branch", branch, "must be a Branch returned by continue_orbit")
    if not isinstance(bifurcation, Bifurcation) or bifurcation not in branch.bifurcations:
        raise InputError("bifurcation", bifurcation, "must be one of branch.bifurcations")
    if bifurcation.kind != "period_doubling":
        raise InputError("bifurcation.kind", bifurcation.kind, "branch switching needs a 'period_doubling'")
    if branch.period != 1:
        raise InputError("branch.period", branch.period, "branch switching starts from a period-1 branch")
    if not callable(flow_map):
        raise InputError("flow_map", flow_map, "must be callable")
    s = dict(branch._setup)
    if stop is not None:
        s["stop"] = _range(stop, s["params"], s["parameter"], s["free_params"], start=bifurcation.parameter_value)
    lo, hi = s["stop"]
    base_batch = batch if batch is not None else s["batch"]
    opts = _options(step if step is not None else s["step"], s["min_step"], s["max_step"],
                    max_points if max_points is not None else s["max_points"], s["direction"], s["max_turn"],
                    progress, callback, lo, hi, locate_tol=s.get("locate_tol"))
    locate = s["locate"] if locate is None else locate

    def twice(x, params):
        first = flow_map(x, params)
        x1 = first[0] if isinstance(first, tuple) else first
        return flow_map(np.asarray(x1, float).copy(), params)

    twice_batch = None
    if base_batch is not None:
        def twice_batch(points):
            outs = list(base_batch(points))
            again, where, result = [], [], list(outs)
            for k, ((x, p), out) in enumerate(zip(points, outs)):
                if not isinstance(out, Exception):
                    x1 = out[0] if isinstance(out, tuple) else out
                    again.append((np.asarray(x1, float).copy(), p))
                    where.append(k)
            for k, out in zip(where, base_batch(again) if again else []):
                result[k] = out
            return result

    point = branch.points[bifurcation.index]
    system = _System(twice, s["x0"], s["free"], s["periodic"], s["params"], s["free_params"], s["extra"],
                     s["scale"], twice_batch, s["step_fd"], parameter=s["parameter"], period=2, unit=s["unit"])
    system.trivial = s["trivial"]
    tol = s["tol"]
    y_pd = system.scaled(np.concatenate([point.z, [point.parameter_value]]))
    ev = system.residual(y_pd)
    setup = dict(s, flow_map=twice, batch=twice_batch, stop=(lo, hi), locate=locate, **opts)
    if ev.r is None:
        return _failed_start(system, s["parameter"], setup, "the period-2 flow failed at the period doubling", 2)
    A = system.jacobian(y_pd, ev.r)
    if A is None:
        return _failed_start(system, s["parameter"], setup, "the period-2 Jacobian failed at the period doubling", 2)
    ev_pd, A_pd = ev, A
    # two tangents at the branch point of F∘F: the period-1 one, and the period-2 one, along which λ is
    # stationary (the period-2 orbits x and F(x) are the same orbit, so λ is even along that tangent)
    _, _, vt = np.linalg.svd(A)
    basis = vt[-2:].T
    t1 = point.tangent / np.linalg.norm(point.tangent)
    lam = basis[-1]
    if np.linalg.norm(lam) > 1e-6:
        w2 = basis @ np.array([lam[1], -lam[0]])
    else:  # a period doubling at a fold: take the null direction orthogonal to the period-1 tangent
        c = basis.T @ t1
        w2 = basis @ np.array([-c[1], c[0]])
    w2 /= np.linalg.norm(w2)
    h = opts["step"] / 4.0 if amplitude is None else float(amplitude)
    if not (math.isfinite(h) and h > 0):
        raise InputError("amplitude", amplitude, "must be a positive finite number")
    single = _System(flow_map, s["x0"], s["free"], s["periodic"], s["params"], s["free_params"], None, None,
                     base_batch, s["step_fd"], parameter=s["parameter"], unit=s["unit"])
    w_x = np.zeros(s["x0"].size)
    w_x[s["free"]] = system.raw(w2)[:s["free"].size]
    first = None
    for _ in range(10):
        # the period-1 branch crosses the predictor's hyperplane nearby: a solution counts when x and F(x)
        # lie apart, as the two points of a period-2 orbit do (about 2 h |w_x| for a small h)
        pred = y_pd + h * w2
        ev_pred = system.residual(pred)
        J_pred = None if ev_pred.r is None else system.jacobian(pred, ev_pred.r)
        first = None if J_pred is None else _corrector(system, pred, w2, J_pred, tol, ev=ev_pred)
        if first is not None:
            x_first, _ = system.point(first[0])
            one = single.residual(first[0])
            if one.xT is not None and (np.max(np.abs((one.xT - x_first)[s["periodic"]]))
                                       >= 0.5 * h * np.max(np.abs(w_x[s["periodic"]]))):
                break
        first = None
        h *= 0.5
    if first is None:
        return _failed_start(system, s["parameter"], setup,
                             "the corrector did not reach the period-2 branch from the period doubling", 2)
    y, ev, A = first
    t = _null(A)
    if t @ w2 < 0:
        t = -t
    branch2 = _march(system, y, ev, A, t, s["parameter"], lo, hi, tol, locate, opts, setup, period=2)
    # the family starts at the period doubling itself (there the period-2 orbit is the period-1 one)
    start = _make_point(system, y_pd, ev_pd, w2, _tests(system, y_pd, A_pd, w2), "start")
    rest = [BranchPoint(**{**p.__dict__, "kind": "regular"}) if k == 0 and p.kind == "start" else p
            for k, p in enumerate(branch2.points)]
    bifurcations = [Bifurcation(**{**b.__dict__, "index": b.index + 1}) for b in branch2.bifurcations]
    return Branch(parameter=branch2.parameter, points=[start, *rest], bifurcations=bifurcations,
                  stop_reason=branch2.stop_reason, names=branch2.names, period=2,
                  n_evaluations=system.n_evaluations, _setup=setup)


def continue_bifurcation(
    branch: Branch,
    bifurcation: Bifurcation,
    flow_map: Callable[[np.ndarray, dict[str, float]], Any],
    parameter: str,
    stop: tuple[float, float],
    *,
    step: float | None = None,
    min_step: float | None = None,
    max_step: float | None = None,
    max_points: int = 200,
    tol: float | None = None,
    step_inner: float = 1e-5,
    direction: int = +1,
    unit=None,
    max_turn: float = 0.5,
    progress: Callable[[int, int], Any] | None = None,
    callback: Callable[[BranchPoint], Any] | None = None,
) -> Branch:
    """Follow a fold or a period doubling in a second parameter (a two-parameter continuation).

    The unknowns are the branch's ``z`` and its parameter ``λ₁``, continued in
    ``parameter`` (``λ₂``); the residuals are the orbit's and one test
    function ``g`` of the minimally augmented system (Govaerts, *Numerical
    Methods for Bifurcations of Dynamical Equilibria*, 2000): with ``B`` the
    matrix that is singular at the bifurcation (``r_z`` at a fold, ``Φ + I``
    at a period doubling) and ``b``, ``c`` its right and left singular
    vectors at the start, ``g`` solves ``[[B, b], [cᵀ, 0]] [v; g] = [0; 1]``
    and vanishes exactly where ``B`` is singular. ``B`` comes from central
    differences (step ``step_inner``), so a residual costs ``2 N + 1``
    flows.

    Parameters
    ----------
    branch : Branch
        A period-1 branch from :func:`continue_orbit`.
    bifurcation : Bifurcation
        One of ``branch.bifurcations``, a ``"fold"`` or a
        ``"period_doubling"`` (the latter when the periodic and free states
        are the same).
    flow_map : callable
        The flow map of ``branch``.
    parameter : str
        The second parameter, a key of the branch's ``params``, neither its
        continuation parameter nor a free one; its value there starts the
        curve.
    stop : tuple (lo, hi)
        The range of the second parameter.
    step, min_step, max_step, max_points, direction, max_turn, progress, callback
        As in :func:`continue_orbit` (``step`` default ``(hi - lo) / 50``).
    tol : float, optional
        Corrector tolerance (default that of ``branch``).
    step_inner : float, optional
        Relative step of the central differences of ``B``.
    unit : array_like, shape (N + 2,), optional
        Typical sizes of ``z``, ``λ₁`` and ``λ₂``.

    Returns
    -------
    Branch
        ``parameter`` is the second parameter; ``names`` are the branch's
        unknowns then its parameter; the points' multipliers are those of
        the orbits along the curve (one of them at +1 or -1). No special
        points are located.

    Raises
    ------
    ornithopter.errors.InputError
        On a bifurcation of another kind or branch, an unknown or repeated
        parameter, an empty range or one without the start.
    """
    if not isinstance(branch, Branch) or not branch._setup or branch.period != 1:
        raise InputError("branch", branch, "must be a period-1 Branch returned by continue_orbit")
    if not isinstance(bifurcation, Bifurcation) or bifurcation not in branch.bifurcations:
        raise InputError("bifurcation", bifurcation, "must be one of branch.bifurcations")
    if bifurcation.kind not in ("fold", "period_doubling"):
        raise InputError("bifurcation.kind", bifurcation.kind, "two-parameter continuation follows a 'fold' or a "
                                                              "'period_doubling'")
    if not callable(flow_map):
        raise InputError("flow_map", flow_map, "must be callable")
    s = branch._setup
    first = s["parameter"]
    if parameter == first:
        raise InputError("parameter", parameter, f"must differ from the branch's parameter {first!r}")
    free_names = [*s["free_params"], first]
    lo, hi = _range(stop, s["params"], parameter, free_names)
    if bifurcation.kind == "period_doubling" and set(s["free"].tolist()) != set(s["periodic"].tolist()):
        raise InputError("bifurcation.kind", bifurcation.kind, "a period doubling is followed when the periodic "
                                                              "and free states are the same")
    n = s["free"].size + len(free_names)
    units = _units(unit, n + 1)
    if step is None:
        step = (hi - lo) / 50.0 / (1.0 if units is None else units[-1])
    opts = _options(step, min_step, max_step, max_points, direction, max_turn, progress, callback, lo, hi)
    step_inner = _positive_number(step_inner, "step_inner")
    tol = s["tol"] if tol is None else _positive_number(tol, "tol")
    point = branch.points[bifurcation.index]
    params = dict(point.params)
    params[parameter] = s["params"][parameter]
    system = _Augmented(bifurcation.kind, flow_map, s["x0"], s["free"], s["periodic"], params, free_names,
                        s["extra"], s["scale"], s["batch"], s["step_fd"], step_inner, parameter=parameter, unit=units)
    system.trivial = s["trivial"]
    setup = dict(s, flow_map=flow_map, parameter=parameter, stop=(lo, hi), params=params, free_params=free_names,
                 unit=units, tol=tol, locate=False, **opts)
    y0 = system.scaled(np.concatenate([point.z, [point.parameter_value, params[parameter]]]))
    if not system.border(y0):
        return _failed_start(system, parameter, setup, "the bifurcation's matrix could not be evaluated")
    ev = system.residual(y0)
    if ev.r is None:
        return _failed_start(system, parameter, setup, "the flow map could not be evaluated at the start")
    start = _correct_fixed(system, y0, ev, tol)
    if start is None:
        return _failed_start(system, parameter, setup, f"the {bifurcation.kind} did not converge at {parameter} = "
                                                       f"{params[parameter]:g}")
    y, ev, A = start
    t = _null(A)
    if t[-1] * direction < 0 or (t[-1] == 0 and t[0] < 0):
        t = -t
    return _march(system, y, ev, A, t, parameter, lo, hi, tol, False, opts, setup, period=1)


def _positive_number(value, what):
    if not (isinstance(value, (int, float, np.floating, np.integer)) and math.isfinite(value) and value > 0):
        raise InputError(what, value, "must be a positive finite number")
    return float(value)


class _Augmented(_System):
    """The orbit's residuals plus the bordered test function g of a fold (of r_z) or a period doubling (of Φ + I)."""

    def __init__(self, kind, flow_map, x_start, free_idx, periodic_idx, params, free_names, extra, scale, batch,
                 step, step_inner, parameter, unit):
        super().__init__(flow_map, x_start, free_idx, periodic_idx, params, free_names, extra, scale, batch, step,
                         parameter=parameter, unit=unit)
        self.kind, self.step_inner = kind, step_inner
        self.n = free_idx.size + len(free_names) - 1          # the orbit's unknowns z
        self.names = self.names[:]                            # z's names, then the first parameter
        self.b = self.c = None
        self.rz: dict[bytes, np.ndarray] = {}
        self.matrices: dict[bytes, np.ndarray] = {}

    def _matrix(self, y, r0, plus, minus):
        """(B, r_z) at y from the orbit residuals there and at y ± h e_j (j < n); (None, None) on a failure."""
        if r0 is None or any(e.r is None for e in plus + minus):
            return None, None
        h = self.step_inner * np.maximum(1.0, np.abs(y[:self.n]))
        rz = np.column_stack([(p.r - m.r) / (2.0 * hj) for p, m, hj in zip(plus, minus, h)])
        if self.kind == "fold":
            return rz, rz
        phi = _System.phi(self, y, rz)
        return phi + np.eye(phi.shape[0]), rz

    def _orbit(self, ys):
        """Orbit residuals at each y and at its ± stencil in z, all flows through one batch call."""
        stencil = []
        for y in ys:
            h = self.step_inner * np.maximum(1.0, np.abs(y[:self.n]))
            stencil.append(np.asarray(y, float))
            for j in range(self.n):
                e = np.zeros(y.size)
                e[j] = h[j]
                stencil.extend([y + e, y - e])
        evals = _System.evaluate(self, stencil)
        out, k = [], 0
        for y in ys:
            base = evals[k]
            plus = evals[k + 1:k + 1 + 2 * self.n:2]
            minus = evals[k + 2:k + 2 + 2 * self.n:2]
            k += 1 + 2 * self.n
            out.append((base, *self._matrix(np.asarray(y, float), base.r, plus, minus)))
        return out

    def border(self, y, B=None) -> bool:
        """Set the bordering vectors b, c to the singular vectors of B's smallest singular value at y."""
        if B is None:
            (_, B, _), = self._orbit([np.asarray(y, float)])
        if B is None:
            return False
        u, _, vt = np.linalg.svd(B)
        b, c = u[:, -1], vt[-1]
        if self.b is not None:  # keep the sign of g along the curve
            b, c = (b if b @ self.b >= 0 else -b), (c if c @ self.c >= 0 else -c)
        self.b, self.c = b, c
        return True

    def accept(self, y):
        """Re-border at each accepted point, so the bordered matrix stays well conditioned along the curve."""
        B = self.matrices.get(np.asarray(y, float).tobytes())
        if B is not None:
            self.border(y, B)

    def evaluate(self, ys) -> list[_Eval]:
        out = []
        ys = [np.asarray(y, float) for y in ys]
        for y, (base, B, rz) in zip(ys, self._orbit(ys)):
            if base.r is None or B is None:
                out.append(_Eval(None))
                continue
            m = B.shape[0]
            bordered = np.zeros((m + 1, m + 1))
            bordered[:m, :m], bordered[:m, m], bordered[m, :m] = B, self.b, self.c
            try:
                g = np.linalg.solve(bordered, np.concatenate([np.zeros(m), [1.0]]))[-1]
            except np.linalg.LinAlgError:
                out.append(_Eval(None))
                continue
            if len(self.rz) > 256:
                self.rz.clear()
                self.matrices.clear()
            self.rz[y.tobytes()] = rz
            self.matrices[y.tobytes()] = B
            out.append(_Eval(np.concatenate([base.r, [g]]), base.xT, base.aux))
        return out

    def phi(self, y, J):
        """Monodromy matrix of the orbit at y, from the central differences of its residuals."""
        rz = self.rz.get(np.asarray(y, float).tobytes())
        if rz is None:
            self.residual(y)
            rz = self.rz.get(np.asarray(y, float).tobytes())
        return None if rz is None else _System.phi(self, y, rz)


def _range(stop, params, parameter, free_names, start=None):
    if not isinstance(parameter, str) or parameter not in params:
        raise InputError("parameter", parameter, f"must be one of params: {sorted(params)}")
    if parameter in free_names:
        raise InputError("parameter", parameter, "must not be one of free_params")
    try:
        lo, hi = (float(v) for v in stop)
    except (TypeError, ValueError):
        raise InputError("stop", stop, "must be a pair (lo, hi) of numbers") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise InputError("stop", stop, "must be a non-empty range lo < hi of finite numbers")
    if start is None:
        if not lo <= params[parameter] <= hi:
            raise InputError(f"params.{parameter}", params[parameter],
                             f"the start must lie in the range [{lo}, {hi}]")
    elif not lo <= start <= hi:
        raise InputError("stop", stop, f"must contain the bifurcation's {parameter} = {start}")
    return lo, hi


def _units(unit, size):
    if unit is None:
        return None
    try:
        u = np.asarray(unit, dtype=float)
    except (TypeError, ValueError):
        raise InputError("unit", unit, "must be numbers") from None
    if u.shape != (size,) or not np.all(np.isfinite(u) & (u > 0)):
        raise InputError("unit", unit, f"must be {size} positive numbers: one per unknown, then the parameter's")
    return u


def _options(step, min_step, max_step, max_points, direction, max_turn, progress, callback, lo, hi, locate_tol=None):
    step = (hi - lo) / 50.0 if step is None else step
    for what, value in (("step", step), ("min_step", min_step), ("max_step", max_step), ("max_turn", max_turn),
                        ("locate_tol", locate_tol)):
        if value is not None and not (isinstance(value, (int, float, np.floating, np.integer))
                                      and math.isfinite(value) and value > 0):
            raise InputError(what, value, "must be a positive finite number")
    min_step = step * 1e-4 if min_step is None else min_step
    max_step = 4.0 * step if max_step is None else max_step
    if not min_step <= step <= max_step:
        raise InputError("step", step, f"must lie between min_step = {min_step} and max_step = {max_step}")
    if direction not in (1, -1):
        raise InputError("direction", direction, "must be +1 or -1")
    for what, value in (("progress", progress), ("callback", callback)):
        if value is not None and not callable(value):
            raise InputError(what, value, "must be callable")
    return dict(step=float(step), min_step=float(min_step), max_step=float(max_step),
                max_points=_count(max_points, "max_points", 2), direction=int(direction), max_turn=float(max_turn),
                progress=progress, callback=callback, locate_tol=None if locate_tol is None else float(locate_tol))


def _failed_start(system, parameter, setup, reason, period=1):
    return Branch(parameter=parameter, points=[], bifurcations=[], stop_reason=reason, names=system.names,
                  period=period, n_evaluations=system.n_evaluations, _setup=setup)


def _null(A):
    """Unit null vector of an N × (N + 1) matrix."""
    t = np.linalg.svd(A)[2][-1]
    return t / np.linalg.norm(t)


def _correct_fixed(system, y, ev, tol):
    """Newton at fixed λ from y: (y, evaluation, Jacobian [r_z r_λ]) or None."""
    e = np.zeros(y.size)
    e[-1] = 1.0
    A = system.jacobian(y, ev.r)
    if A is None:
        return None
    if _norm(ev.r) <= tol:
        return y, ev, A
    return _corrector(system, y, e, A, tol, ev=ev, fresh_at=y)


def _corrector(system, pred, t, A, tol, ev=None, central=False, fresh_at=None):
    """Chord/Broyden corrector on r(y) = 0, tᵀ(y - pred) = 0: (y, evaluation, fresh Jacobian at y) or None.

    The Jacobian returned is a forward- (or, with ``central``, a central-) difference one at the solution,
    or, without ``central``, the forward-difference one taken at an iterate (``fresh_at``: ``A`` is one at
    that point) from which the solution lies within the difference steps: its error from that offset is
    below the one of the differences themselves.
    """
    y = pred.copy()
    if ev is None:
        ev = system.residual(y)
    if ev.r is None:
        return None
    A = A.copy()
    fresh = fresh_at is not None
    J_at = (np.array(fresh_at, float), A.copy()) if fresh else None   # a forward-difference Jacobian and its point
    for _ in range(_CORRECTOR_ITER):
        norm = _norm(ev.r)
        if norm <= tol:
            if not central and J_at is not None and np.all(np.abs(y - J_at[0]) <= system.fd_steps(J_at[0])):
                return y, ev, J_at[1]
            J = system.jacobian(y, ev.r, central=central)
            return None if J is None else (y, ev, J)
        F = np.concatenate([ev.r, [t @ (y - pred)]])
        try:
            d = np.linalg.solve(np.vstack([A, t]), -F)
        except np.linalg.LinAlgError:
            return None
        y_new = y + d
        ev_new = system.residual(y_new)
        if ev_new.r is None:
            return None
        norm_new = _norm(ev_new.r)
        if norm_new > 0.5 * norm:
            if norm_new > 4.0 * norm and fresh:
                return None
            J = system.jacobian(y_new, ev_new.r)
            if J is None:
                return None
            A, fresh = J, True
            J_at = (y_new.copy(), J.copy())
        else:
            A = A + np.outer(ev_new.r - ev.r - A @ d, d) / (d @ d)
            fresh = False
        y, ev = y_new, ev_new
    return None


def _tests(system, y, A, t):
    """Test functions (fold, period doubling, Neimark-Sacker), multipliers, eigenvectors and complex-pair count."""
    phi = system.phi(y, A[:, :-1])
    p = system.periodic_idx.size
    mu, vectors = _eig(phi, p)
    if phi is None:
        return dict(fold=t[-1], pd=np.nan, ns=np.nan, pairs=-1, mu=mu, vectors=vectors)
    pd_value = float(np.real(np.prod(mu + 1.0)))
    pairs = mu[mu.imag > 1e-9 * np.maximum(1.0, np.abs(mu))]
    ns_value = float(np.prod(np.abs(pairs) ** 2 - 1.0)) if pairs.size else 1.0
    return dict(fold=float(t[-1]), pd=pd_value, ns=ns_value, pairs=int(pairs.size), mu=mu, vectors=vectors)


def _make_point(system, y, ev, t, info, kind):
    x, params = system.point(y)
    return BranchPoint(parameter_value=system.lam(y), x0=x, params=params, z=system.raw(y)[:-1].copy(),
                       multipliers=info["mu"],
                       stable=_stable(info["mu"], system.trivial), kind=kind, residual=_norm(ev.r), tangent=t.copy(), aux=ev.aux)


def _critical(kind, info):
    mu = info["mu"]
    if kind == "fold":
        k = int(np.argmin(np.abs(mu - 1.0)))
    elif kind == "period_doubling":
        k = int(np.argmin(np.abs(mu + 1.0)))
    else:
        candidates = np.where(mu.imag > 0)[0]
        k = int(candidates[np.argmin(np.abs(np.abs(mu[candidates]) - 1.0))]) if candidates.size else 0
    return complex(mu[k]), info["vectors"][:, k]


def _march(system, y, ev, A, t, parameter, lo, hi, tol, locate, opts, setup, period):
    info = _tests(system, y, A, t)
    points = [_make_point(system, y, ev, t, info, "start")]
    bifurcations: list[Bifurcation] = []
    h, stop_reason = opts["step"], None
    n_regular = 1
    prev = info_prev = None   # (y, t, A) of the point before y (the predictor's curvature, the Jacobian's drift)
    cos_turn = math.cos(opts["max_turn"])

    def finish(reason):
        if points[-1].kind == "regular":
            points[-1] = BranchPoint(**{**points[-1].__dict__, "kind": "end"})
        return Branch(parameter=parameter, points=points, bifurcations=bifurcations, stop_reason=reason,
                      names=system.names, period=period, n_evaluations=system.n_evaluations, _setup=setup)

    if opts["callback"] is not None and opts["callback"](points[0]) is False:
        return finish("stopped by the callback")
    while True:
        if n_regular >= opts["max_points"]:
            stop_reason = f"max_points = {opts['max_points']} points reached at {parameter} = {system.lam(y):.6g}"
            break
        step_ok = None
        while h >= opts["min_step"]:
            pred, A_pred = _predict(y, t, A, prev, h)
            new = _corrector(system, pred, t, A_pred, tol)
            if new is not None:
                t_new = _null(new[2])
                if t_new @ t < 0:
                    t_new = -t_new
                if t_new @ t >= cos_turn or h <= opts["min_step"] * 2:
                    step_ok = (*new, t_new)
                    break
            h *= 0.5
        if step_ok is None:
            stop_reason = (f"the corrector failed down to the smallest step min_step = {opts['min_step']:.3g} "
                           f"at {parameter} = {system.lam(y):.6g}")
            break
        y_new, ev_new, A_new, t_new = step_ok
        leaving = not lo <= system.lam(y_new) <= hi
        if leaving:
            edge = hi if system.lam(y_new) > hi else lo
            end = _to_edge(system, y, y_new, A, edge, tol)
            if end is not None:
                y_new, ev_new, A_new = end
                t_new = _null(A_new)
                if t_new @ t < 0:
                    t_new = -t_new
        info_new = _tests(system, y_new, A_new, t_new)
        if locate:
            for kind, key in (("fold", "fold"), ("period_doubling", "pd"), ("neimark_sacker", "ns")):
                a, b = info[key], info_new[key]
                if not (np.isfinite(a) and np.isfinite(b)) or a * b >= 0 or a == 0:
                    continue
                if kind == "neimark_sacker" and (info["pairs"] != info_new["pairs"] or info["pairs"] <= 0):
                    continue
                found = _locate(system, (y, t, A), (y_new, t_new, A_new), key, a, b, tol, opts["locate_tol"],
                                before=None if prev is None else (prev[0], info_prev[key], prev[2]))
                if found is None:
                    continue
                yb, evb, Ab, tb, infob = found
                points.append(_make_point(system, yb, evb, tb, infob, kind))
                mult, vec = _critical(kind, infob)
                xb, pb = system.point(yb)
                bifurcations.append(Bifurcation(kind=kind, parameter_value=system.lam(yb), multiplier=mult,
                                                index=len(points) - 1, x0=xb, params=pb, eigenvector=vec,
                                                test_value=float(infob[key])))
        # keep special points in branch order (by arclength from y) when several were found in one step
        _sort_tail(points, bifurcations, system, y, t)
        kind = "end" if leaving else "regular"
        points.append(_make_point(system, y_new, ev_new, t_new, info_new, kind))
        n_regular += 1
        if opts["progress"] is not None:
            opts["progress"](n_regular, opts["max_points"])
        if opts["callback"] is not None and opts["callback"](points[-1]) is False:
            stop_reason = f"stopped by the callback at {parameter} = {system.lam(y_new):.6g}"
            break
        if leaving:
            break
        system.accept(y_new)
        # step control from the turn of the tangent: aim at _TARGET_TURN per step
        turn = math.acos(min(1.0, max(-1.0, float(t_new @ t))))
        prev, info_prev = (y, t, A), info
        y, ev, A, t, info = y_new, ev_new, A_new, t_new, info_new
        h = min(max(h * min(2.0, max(0.5, _TARGET_TURN / max(turn, 1e-12))), opts["min_step"]), opts["max_step"])
    return finish(stop_reason)


def _sort_tail(points, bifurcations, system, y, t):
    """Order the special points appended after the last regular point by their arclength from it."""
    k = len(points)
    while k > 0 and points[k - 1].kind in ("fold", "period_doubling", "neimark_sacker"):
        k -= 1
    tail = points[k:]
    if len(tail) < 2:
        return
    key = [float(np.dot(t, system.scaled(np.concatenate([p.z, [p.parameter_value]])) - y)) for p in tail]
    order = np.argsort(key, kind="stable")
    new_tail = [tail[i] for i in order]
    old_index = {id(p): k + i for i, p in enumerate(tail)}
    new_index = {id(p): k + i for i, p in enumerate(new_tail)}
    points[k:] = new_tail
    by_old = {old_index[id(p)]: new_index[id(p)] for p in tail}
    for j, bif in enumerate(bifurcations):
        if bif.index in by_old:
            bifurcations[j] = Bifurcation(**{**bif.__dict__, "index": by_old[bif.index]})
    bifurcations.sort(key=lambda b: b.index)


def _to_edge(system, y, y_new, A, edge, tol):
    """The branch point at λ = edge, between y (inside) and y_new (outside)."""
    frac = (edge - system.lam(y)) / (system.lam(y_new) - system.lam(y))
    guess = y + frac * (y_new - y)
    guess[-1] = system.scaled(np.concatenate([np.zeros(y.size - 1), [edge]]))[-1]
    e = np.zeros(y.size)
    e[-1] = 1.0
    return _corrector(system, guess, e, A, tol)


def _predict(y, t, A, prev, h):
    """Predictor of the step h from y and the chord Jacobian of its corrector.

    Without a previous point: ``y + h t`` and ``A``. With one, ``(y_p, t_p, A_p)`` at the chord
    length ``d = ||y - y_p||``: the second-order term ``h² κ / 2`` of the curvature
    ``κ ≈ (t - t_p) / d`` (nearly orthogonal to ``t``, so the corrector's hyperplane still lies at
    arclength h), and the Jacobian extrapolated along the branch, ``A + (h / d) (A - A_p)``;
    both errors fall from O(h²) and O(h) to O(h³) and O(h²).
    """
    if prev is None:
        return y + h * t, A
    y_p, t_p, A_p = prev
    d = float(np.linalg.norm(y - y_p))
    if not d > 0 or A_p.shape != A.shape:
        return y + h * t, A
    return y + h * t + 0.5 * h * h * (t - t_p) / d, A + (h / d) * (A - A_p)


def _locate(system, left, right, key, f_a, f_b, tol, locate_tol=None, before=None):
    """A zero of the test function ``key`` between two consecutive points, by safeguarded interpolation.

    ``left`` and ``right`` are ``(y, t, A)`` of the points, ``f_a`` and ``f_b`` the test function there
    (of opposite signs), ``before`` optionally ``(y, f, A)`` of the point before ``left``. The unknown
    is σ ∈ (0, 1) along the step's chord. A trial point starts from the cubic Hermite interpolant of the
    two points and their tangents (scaled by the chord length), moved into the hyperplane normal to the
    chord at σ, is corrected onto the branch in that hyperplane with the two Jacobians interpolated as
    the chord, and its test function is taken from a fresh difference Jacobian (central without
    ``locate_tol``). Each next σ is, where the monodromy is read from the Jacobian, a zero (Brent) of
    the test function of the Jacobian interpolated by quadratic Lagrange through the three nearest of
    the points so far (``before``, the ends, the trial points): no flow; else the inverse quadratic
    interpolant of the latest test-function values (of trial points only, from two on, when they are
    central and the ends' forward); else regula falsi on the bracket (Illinois). The iteration stops
    when the next σ moves from the last trial point by at most ``locate_tol`` (default
    ``1e-8 (1 + ||y||)``, then after two trial points at least) along the chord, the iteration
    converging superlinearly; when the bracket is that small; after :data:`_LOCATE_ITER` trial points;
    or once |test function| has not halved in 3 of them (its noise floor). Returns the trial point of
    least |test function|, ``(y, evaluation, Jacobian, tangent, tests)``, or None.
    """
    from scipy.optimize import brentq

    y0, t0, A0 = left
    y1, t1, A1 = right
    length = float(np.linalg.norm(y1 - y0))
    if not length > 0:
        return None
    chord = (y1 - y0) / length
    central = locate_tol is None
    xtol = (1e-8 * (1.0 + float(np.linalg.norm(y0))) if central else locate_tol) / length
    known = [(0.0, f_a), (1.0, f_b)]
    nodes = [(0.0, A0), (1.0, A1)]
    if before is not None:
        d = -float(np.linalg.norm(y0 - before[0])) / length
        if d < 0 and np.isfinite(before[1]):
            known.insert(0, (d, float(before[1])))
            if np.shape(before[2]) == np.shape(A0):
                nodes.insert(0, (d, before[2]))
    bracket = [[0.0, f_a], [1.0, f_b]]   # (σ, f) at its lower and upper end
    last, kept = -1, 0   # the end the last trial points replaced, how many in a row (Illinois: halve the other's f)
    trials: list = []
    since = 0     # trial points since |f| last halved

    # with the monodromy read from the Jacobian, the test functions of the Jacobian interpolated (quadratic
    # Lagrange through the three nearest of the points so far) between the points model f at no flow
    square = set(system.free_idx.tolist()) == set(system.periodic_idx.tolist()) and type(system) is _System

    def model(sigma):
        near = sorted(nodes, key=lambda node: abs(node[0] - sigma))[:3]
        A = np.zeros_like(A0)
        for i, (si, Ai) in enumerate(near):
            weight = 1.0
            for j, (sj, _) in enumerate(near):
                if j != i:
                    weight *= (sigma - sj) / (si - sj)
            A = A + weight * Ai
        t_model = _null(A)
        if t_model @ ((1.0 - sigma) * t0 + sigma * t1) < 0:
            t_model = -t_model
        return float(_tests(system, y0, A, t_model)[key])

    def estimate():
        (a, fa), (b, fb) = bracket
        if square:
            try:
                sigma = brentq(model, a, b, xtol=1e-3 * xtol)
                if a < sigma < b:
                    return sigma
            except (ValueError, RuntimeError, np.linalg.LinAlgError):  # no sign change of the model: interpolate f
                pass
        # central trial values are more accurate than the forward-difference ones of the ends: from two trial
        # points on, they interpolate among themselves
        pool = known[len(known) - min(3, len(trials)):] if central and len(trials) >= 2 else known[-3:]
        if len(pool) == 3 and len({g for _, g in pool}) == 3:
            (s1, g1), (s2, g2), (s3, g3) = pool
            sigma = (s1 * g2 * g3 / ((g1 - g2) * (g1 - g3)) + s2 * g1 * g3 / ((g2 - g1) * (g2 - g3))
                     + s3 * g1 * g2 / ((g3 - g1) * (g3 - g2)))
            if a < sigma < b:
                return sigma
        elif len(pool) == 2 and pool[0][1] != pool[1][1]:
            (s1, g1), (s2, g2) = pool
            sigma = s2 - g2 * (s2 - s1) / (g2 - g1)
            if a < sigma < b:
                return sigma
        sigma = b - fb * (b - a) / (fb - fa)
        return sigma if a < sigma < b else 0.5 * (a + b)

    sigma = estimate()
    for _ in range(_LOCATE_ITER):
        s2, s3 = sigma * sigma, sigma ** 3
        pred = ((2 * s3 - 3 * s2 + 1) * y0 + (s3 - 2 * s2 + sigma) * length * t0 + (3 * s2 - 2 * s3) * y1
                + (s3 - s2) * length * t1)
        pred += (y0 + sigma * chord * length - pred) @ chord * chord   # into the hyperplane of σ
        new = _corrector(system, pred, chord, (1.0 - sigma) * A0 + sigma * A1, tol, central=central)
        if new is None:
            break
        yc, evc, Ac = new
        tc = _null(Ac)
        if tc @ ((1.0 - sigma) * t0 + sigma * t1) < 0:
            tc = -tc
        info = _tests(system, yc, Ac, tc)
        f = float(info[key])
        if not np.isfinite(f):
            break
        since = 0 if not trials or abs(f) <= 0.5 * min(abs(item[4][key]) for item in trials) else since + 1
        trials.append((yc, evc, Ac, tc, info))
        nodes.append((sigma, Ac))
        if f == 0.0 or since >= 3:
            break
        (a, fa), (b, fb) = bracket
        replaced = 0 if f * fa > 0 else 1          # the end on f's side of the zero
        bracket[replaced] = [sigma, f]
        kept = kept + 1 if replaced == last else 1
        last = replaced
        if kept >= 2:
            bracket[1 - replaced][1] *= 0.5
        known.append((sigma, f))
        nxt = estimate()
        if (abs(nxt - sigma) <= xtol and (not central or len(trials) >= 2)) or bracket[1][0] - bracket[0][0] <= xtol:
            break
        sigma = nxt
    if not trials:
        return None
    return min(trials, key=lambda item: abs(item[4][key]))
