"""Orbit search and continuation against systems with known answers.

Flow maps: the forced Duffing and Helmholtz oscillators (a fixed-step RK4 over
one forcing period, 300 steps), and maps whose fixed points, period-2 orbits
and bifurcations are known in closed form. The ODE references solve the
bifurcation's extended system (orbit + test function = 0) with the variational
equations integrated by DOP853 at tolerance 1e-12, independently of the code
under test.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import fsolve

from ornithopter.continuation import (Bifurcation, Branch, continue_bifurcation, continue_orbit, find_orbits,
                                      switch_branch)
from ornithopter.errors import InputError

# ------------------------------------------------------------------------------------------------
# test systems
# ------------------------------------------------------------------------------------------------

DUFFING = dict(c=0.2, k=1.0, beta=1.0)   # x'' + c x' + k x + beta x^3 = F cos(omega t), hardening
HELMHOLTZ = dict(c=0.1, omega=0.8)        # x'' + c x' + x - x^2 = F cos(omega t)
DUFFING_F = 0.5                           # its forcing amplitude: folds at ω ≈ 1.423 and 1.658
STEPS = 300
#: A frequency between the folds, where three orbits coexist, and a box that holds them.
OMEGA_3, LOWER_3, UPPER_3 = 1.5, [-2.5, -2.5], [2.5, 2.5]


def _rk4_forced(accel, x, omega, forcing):
    """State after one forcing period 2π/ω of x'' = accel(x, v) + forcing cos(ω t) (classical RK4)."""
    h = 2.0 * math.pi / omega / STEPS
    X, V = float(x[0]), float(x[1])
    for i in range(STEPS):
        t = i * h
        f0, f1, f2 = forcing * math.cos(omega * t), forcing * math.cos(omega * (t + 0.5 * h)), \
            forcing * math.cos(omega * (t + h))
        k1x, k1v = V, f0 + accel(X, V)
        x2, v2 = X + 0.5 * h * k1x, V + 0.5 * h * k1v
        k2x, k2v = v2, f1 + accel(x2, v2)
        x3, v3 = X + 0.5 * h * k2x, V + 0.5 * h * k2v
        k3x, k3v = v3, f1 + accel(x3, v3)
        x4, v4 = X + h * k3x, V + h * k3v
        k4x, k4v = v4, f2 + accel(x4, v4)
        X += h / 6.0 * (k1x + 2 * k2x + 2 * k3x + k4x)
        V += h / 6.0 * (k1v + 2 * k2v + 2 * k3v + k4v)
    if not (abs(X) < 1e3 and abs(V) < 1e3):
        raise FloatingPointError("the orbit escaped")
    return np.array([X, V])


def duffing(x, params):
    c, k, beta = DUFFING["c"], DUFFING["k"], DUFFING["beta"]
    return _rk4_forced(lambda X, V: -c * V - k * X - beta * X ** 3, x, params["omega"], params["F"])


def helmholtz(x, params):
    c = HELMHOLTZ["c"]
    return _rk4_forced(lambda X, V: -c * V - X + X * X, x, HELMHOLTZ["omega"], params["F"])


def _variational(accel, jac, x0, omega, forcing):
    """(x(T), Φ(T)) of x'' = accel + forcing cos(ω t) by DOP853 at tolerance 1e-12."""
    def rhs(t, y):
        P = y[2:].reshape(2, 2)
        return np.concatenate([[y[1], forcing * np.cos(omega * t) + accel(y[0], y[1])],
                               (jac(y[0]) @ P).ravel()])
    sol = solve_ivp(rhs, (0.0, 2 * np.pi / omega), np.concatenate([x0, np.eye(2).ravel()]), method="DOP853",
                    rtol=1e-12, atol=1e-12)
    return sol.y[:2, -1], sol.y[2:, -1].reshape(2, 2)


def _duffing_fold_references(F):
    """Both folds (x0, v0, ω) of the Duffing resonance curve: x(T) = x0, det(Φ - I) = 0.

    Starting guesses from the harmonic-balance curve a²[(k - ω² + 3βa²/4)² + (cω)²] = F².
    """
    c, k, beta = DUFFING["c"], DUFFING["k"], DUFFING["beta"]

    def system(u):
        xT, P = _variational(lambda X, V: -c * V - k * X - beta * X ** 3, lambda X: np.array(
            [[0.0, 1.0], [-k - 3 * beta * X * X, -c]]), u[:2], u[2], F)
        return np.concatenate([xT - u[:2], [np.linalg.det(P - np.eye(2))]])

    a = np.linspace(0.05, 4.0, 4000)
    K = k + 0.75 * beta * a * a
    disc = (2 * K - c * c) ** 2 - 4 * (K * K - F * F / (a * a))
    folds = []
    for sign in (1.0, -1.0):
        s = ((2 * K - c * c) + sign * np.sqrt(np.where(disc >= 0, disc, np.nan))) / 2
        w = np.sqrt(np.where(s > 0, s, np.nan))
        d = np.diff(w)
        for i in np.where(np.isfinite(d[:-1]) & np.isfinite(d[1:]) & (np.sign(d[:-1]) != np.sign(d[1:])))[0] + 1:
            phase = math.atan2(c * w[i], K[i] - w[i] ** 2)
            guess = [a[i] * math.cos(phase), a[i] * w[i] * math.sin(phase), w[i]]
            root, info, ier, _ = fsolve(system, guess, full_output=True, xtol=1e-13)
            assert ier == 1 and np.max(np.abs(info["fvec"])) < 1e-10
            folds.append(root)
    return sorted(folds, key=lambda u: u[2])


@pytest.fixture(scope="module")
def duffing_branch():
    return continue_orbit(duffing, [0.0, 0.0], "omega", (0.5, 3.0), params={"F": DUFFING_F, "omega": 0.5}, step=0.05)


@pytest.fixture(scope="module")
def helmholtz_branch():
    return continue_orbit(helmholtz, [0.0, 0.0], "F", (0.0, 0.2), params={"F": 0.0}, step=0.005)


def _liouville(omega):
    """det Φ of the damped oscillators: exp(-c T)."""
    return math.exp(-DUFFING["c"] * 2 * math.pi / omega)


# ------------------------------------------------------------------------------------------------
# folds and the three coexisting Duffing orbits
# ------------------------------------------------------------------------------------------------

def test_both_duffing_folds_are_located_against_the_extended_system(duffing_branch):
    branch = duffing_branch
    assert branch.complete and branch.stop_reason is None
    folds = [b for b in branch.bifurcations if b.kind == "fold"]
    assert len(folds) == 2 and not any(b.kind != "fold" for b in branch.bifurcations)
    reference = _duffing_fold_references(DUFFING_F)
    assert len(reference) == 2
    for fold, ref in zip(sorted(folds, key=lambda b: b.parameter_value), reference):
        assert abs(fold.parameter_value - ref[2]) < 1e-4
        assert np.max(np.abs(fold.x0 - ref[:2])) < 1e-3
        assert abs(fold.multiplier - 1.0) < 1e-4
        assert branch.points[fold.index].kind == "fold"
    # the branch turns at the folds: the upper fold comes first, the curve going back in ω to the lower one
    assert folds[0].parameter_value > folds[1].parameter_value
    omega = np.array([p.parameter_value for p in branch.points])
    i, j = folds[0].index, folds[1].index
    assert np.all(np.diff(omega[:i + 1]) > 0) and np.all(np.diff(omega[i:j + 1]) < 0)
    assert np.all(np.diff(omega[j:]) > 0)
    # the middle part (between the folds) is unstable, the outer parts stable
    stable = np.array([p.stable for p in branch.points])
    assert stable[:i - 1].all() and not stable[i + 1:j - 1].any() and stable[j + 1:].all()
    # Liouville: det Φ = exp(-c T) at every point; every point a periodic orbit
    for p in branch.points[::7]:
        assert abs(np.prod(p.multipliers).real - _liouville(p.parameter_value)) < 1e-6
        assert np.max(np.abs(duffing(p.x0, p.params) - p.x0)) < 1e-9
    assert branch.points[0].kind == "start" and branch.points[-1].kind == "end"
    assert branch.points[-1].parameter_value == 3.0


def _amplitude(orbit):
    return float(np.hypot(orbit.x0[0], orbit.x0[1] / orbit.params["omega"]))


@pytest.fixture(scope="module")
def three_orbits():
    return find_orbits(duffing, [0.0, 0.0], lower=LOWER_3, upper=UPPER_3, params={"F": DUFFING_F, "omega": OMEGA_3},
                       starts=8, seed=1)


def test_search_finds_the_three_coexisting_duffing_orbits(duffing_branch, three_orbits):
    folds = sorted(b.parameter_value for b in duffing_branch.bifurcations)
    omega = OMEGA_3
    assert folds[0] < omega < folds[1]
    search = three_orbits
    assert len(search.orbits) == 3 and search.n_starts == 8
    orbits = sorted(search.orbits, key=_amplitude)
    assert [o.stable for o in orbits] == [True, False, True]
    # the middle one is a saddle: one real multiplier outside the unit circle, one inside
    assert abs(orbits[1].multipliers[0].imag) < 1e-12 and orbits[1].multipliers[0].real > 1.0
    assert abs(orbits[1].multipliers[1]) < 1.0
    for orbit in orbits:
        assert orbit.residual <= 1e-10
        assert np.max(np.abs(duffing(orbit.x0, orbit.params) - orbit.x0)) <= 1e-9
        assert abs(np.prod(orbit.multipliers).real - _liouville(omega)) < 1e-6
    # each orbit is a point of the continued branch at this ω
    for orbit in orbits:
        pts = duffing_branch.points
        near = min(np.max(np.abs(_interp(pts, k, omega) - orbit.x0)) for k in range(len(pts) - 1)
                   if (pts[k].parameter_value - omega) * (pts[k + 1].parameter_value - omega) <= 0)
        assert near < 0.05
    assert sum(o.hits for o in orbits) <= search.n_starts
    assert all(o.basin_share == o.hits / search.n_starts for o in orbits)
    frame = search.to_pandas()
    assert list(frame.columns[:2]) == ["x[0]", "x[1]"] and len(frame) == 3
    # the leaner search (Broyden updates, deflation after a new orbit only) finds the same three
    lean = find_orbits(duffing, [0.0, 0.0], lower=LOWER_3, upper=UPPER_3, params={"F": DUFFING_F, "omega": omega},
                       starts=8, seed=1, jacobian="broyden", deflation="new")
    assert len(lean.orbits) == 3
    for orbit in orbits:
        assert min(np.max(np.abs(orbit.z - o.z)) for o in lean.orbits) < 1e-7


def _interp(points, k, omega):
    a, b = points[k], points[k + 1]
    w = (omega - a.parameter_value) / (b.parameter_value - a.parameter_value)
    return (1 - w) * a.x0 + w * b.x0


def test_deflation_finds_every_duffing_orbit_from_one_basin(three_orbits):
    kwargs = dict(lower=LOWER_3, upper=UPPER_3, params={"F": DUFFING_F, "omega": OMEGA_3})
    known = three_orbits.orbits
    assert len(known) == 3
    rng = np.random.default_rng(3)
    for target in [max(known, key=_amplitude)]:   # starts in the basin of the large orbit
        design = target.z + 0.01 * rng.uniform(-1.0, 1.0, (4, 2))
        plain = find_orbits(duffing, [0.0, 0.0], deflation=False, design=design, **kwargs)
        assert len(plain.orbits) == 1 and plain.orbits[0].hits == 4   # every start lies in one basin
        search = find_orbits(duffing, [0.0, 0.0], design=design, **kwargs)
        assert len(search.orbits) == 3
        assert sorted(o.found_by for o in search.orbits) == ["deflation", "deflation", "start"]
        assert [o.hits for o in search.orbits if o.found_by == "deflation"] == [0, 0]
        for orbit in known:
            assert min(np.max(np.abs(orbit.z - o.z)) for o in search.orbits) < 1e-7


def test_deflation_finds_all_five_roots_of_a_polynomial_family():
    roots = np.array([-2.0, -0.5, 0.3, 1.1, 2.5])

    def flow(x, params):
        return x + np.prod(x[0] - params["s"] * roots) * np.ones(1)

    for s in (1.0, 1.7):
        design = np.linspace(0.28, 0.32, 6)[:, None] * s   # all in the basin of the root 0.3 s
        plain = find_orbits(flow, [0.0], lower=[-5.0], upper=[5.0], params={"s": s}, design=design,
                            deflation=False)
        assert [round(float(o.z[0]) / s, 9) for o in plain.orbits] == [0.3]
        search = find_orbits(flow, [0.0], lower=[-5.0], upper=[5.0], params={"s": s}, design=design)
        found = np.sort([o.z[0] for o in search.orbits])
        np.testing.assert_allclose(found, s * roots, atol=1e-9)
        # deflating only after a start that found something new: the first start, from which all are found
        lean = find_orbits(flow, [0.0], lower=[-5.0], upper=[5.0], params={"s": s}, design=design, deflation="new")
        np.testing.assert_allclose(np.sort([o.z[0] for o in lean.orbits]), s * roots, atol=1e-9)
        assert lean.n_evaluations < search.n_evaluations
        # the fixed point x* of x + p(x) has the multiplier 1 + p'(x*)
        for orbit in search.orbits:
            slope = np.prod([orbit.z[0] - s * r for r in roots if abs(orbit.z[0] - s * r) > 1e-6])
            assert abs(orbit.multipliers[0].real - (1.0 + slope)) < 1e-5 * max(1.0, abs(slope))


def test_search_reports_orbits_inside_the_bounds_only():
    def flow(x, params):
        return x + (x - 1.0) * (x - 2.0) * (x - 3.0)

    search = find_orbits(flow, [0.0], lower=[0.5], upper=[2.5], design=[[0.9], [2.2]])
    assert sorted(round(float(o.z[0]), 9) for o in search.orbits) == [1.0, 2.0]
    assert search.n_outside <= 1


# ------------------------------------------------------------------------------------------------
# period doubling and branch switching
# ------------------------------------------------------------------------------------------------

def test_helmholtz_period_doubling_and_its_period_two_branch(helmholtz_branch):
    branch = helmholtz_branch
    doublings = [b for b in branch.bifurcations if b.kind == "period_doubling"]
    assert len(doublings) == 1 and [b.kind for b in branch.bifurcations].count("fold") == 2
    pd = doublings[0]
    c, omega = HELMHOLTZ["c"], HELMHOLTZ["omega"]

    def system(u):
        xT, P = _variational(lambda X, V: -c * V - X + X * X, lambda X: np.array([[0.0, 1.0], [-1.0 + 2 * X, -c]]),
                             u[:2], omega, u[2])
        return np.concatenate([xT - u[:2], [np.linalg.det(P + np.eye(2))]])

    guess = np.concatenate([pd.x0, [pd.parameter_value]]) * (1 + 1e-3)
    ref, info, ier, _ = fsolve(system, guess, full_output=True, xtol=1e-13)
    assert ier == 1 and np.max(np.abs(info["fvec"])) < 1e-10
    assert abs(pd.parameter_value - ref[2]) < 1e-4
    assert abs(pd.multiplier + 1.0) < 1e-4
    assert not branch.points[pd.index + 1].stable and branch.points[pd.index - 1].stable

    period2 = switch_branch(branch, pd, helmholtz, stop=(0.07, 0.09), max_points=40)
    assert period2.period == 2 and period2.complete
    first = period2.points[0]   # the family starts at the doubling, where its multiplier (-1)² = 1
    assert first.kind == "start" and first.parameter_value == pd.parameter_value
    assert np.min(np.abs(first.multipliers - 1.0)) < 1e-3   # a forward-difference Jacobian of F∘F
    assert [p.kind for p in period2.points[1:]].count("start") == 0
    for point in period2.points[1:]:
        x1 = helmholtz(point.x0, point.params)
        x2 = helmholtz(x1, point.params)
        assert np.max(np.abs(x2 - point.x0)) < 1e-9            # Φ²(x) = x
        assert np.max(np.abs(x1 - point.x0)) > 1e-3            # Φ(x) ≠ x
        assert point.parameter_value > pd.parameter_value - 1e-9
    # supercritical: the period-2 orbits born there are stable, and double again further on
    assert period2.points[2].stable
    assert [b.kind for b in period2.bifurcations] == ["period_doubling"]
    assert period2.bifurcations[0].parameter_value > pd.parameter_value + 1e-3


def test_logistic_map_doubles_at_three_and_its_period_two_orbit_is_exact():
    def logistic(x, params):
        return params["r"] * x * (1.0 - x)

    branch = continue_orbit(logistic, [0.6], "r", (2.5, 3.3), params={"r": 2.5}, step=0.05)
    assert [b.kind for b in branch.bifurcations] == ["period_doubling"]
    pd = branch.bifurcations[0]
    assert abs(pd.parameter_value - 3.0) < 1e-8 and abs(pd.multiplier + 1.0) < 1e-6
    for p in branch.points:   # x* = 1 - 1/r, multiplier 2 - r
        assert abs(p.x0[0] - (1 - 1 / p.parameter_value)) < 1e-10
        assert abs(p.multipliers[0].real - (2 - p.parameter_value)) < 1e-5
    period2 = switch_branch(branch, pd, logistic, stop=(2.9, 3.6), max_points=100)
    assert period2.complete and period2.period == 2
    assert period2.points[0].kind == "start" and abs(period2.points[0].x0[0] - 2 / 3) < 1e-8
    for p in period2.points[1:]:
        r = p.parameter_value
        assert r >= 3.0 - 1e-9
        pair = (r + 1 + np.array([-1.0, 1.0]) * math.sqrt(max((r - 3) * (r + 1), 0.0))) / (2 * r)
        assert np.min(np.abs(pair - p.x0[0])) < 1e-7
    # the period-2 orbit doubles at r = 1 + √6 (its multiplier -r² + 2r + 4 through -1)
    second = [b for b in period2.bifurcations if b.kind == "period_doubling"]
    assert len(second) == 1 and abs(second[0].parameter_value - (1 + math.sqrt(6))) < 1e-7


def test_a_coarser_location_tolerance_takes_forward_differences_and_fewer_flows():
    """locate_tol: the special points within it (forward-difference test functions), for fewer flows."""
    def logistic(x, params):
        return params["r"] * x * (1.0 - x)

    tight = continue_orbit(logistic, [0.6], "r", (2.5, 3.3), params={"r": 2.5}, step=0.05)
    coarse = continue_orbit(logistic, [0.6], "r", (2.5, 3.3), params={"r": 2.5}, step=0.05, locate_tol=1e-4)
    assert [b.kind for b in coarse.bifurcations] == ["period_doubling"]
    pd = coarse.bifurcations[0]
    # the forward differences' error (step 1e-7 on a map of curvature 2r) and the tolerance bound the location
    assert abs(pd.parameter_value - 3.0) < 1e-4 and abs(pd.multiplier + 1.0) < 1e-4
    assert coarse.n_evaluations < tight.n_evaluations
    with pytest.raises(InputError) as err:
        continue_orbit(logistic, [0.6], "r", (2.5, 3.3), params={"r": 2.5}, locate_tol=0.0)
    assert err.value.key == "locate_tol"


def test_a_fold_is_located_to_the_default_tolerance_and_every_flow_is_counted():
    """The fold of x + x² - λ (at λ = 0, multiplier +1), located by the interpolated Jacobians' model."""
    calls = []

    def flow(x, params):
        calls.append(1)
        return x + x ** 2 - params["lam"]

    branch = continue_orbit(flow, [-1.0], "lam", (-0.5, 1.0), params={"lam": 1.0}, direction=-1)
    fold, = branch.bifurcations
    assert fold.kind == "fold" and abs(fold.parameter_value) < 1e-10 and abs(fold.multiplier - 1.0) < 1e-6
    assert branch.n_evaluations == len(calls)


def test_switch_branch_needs_a_period_doubling(duffing_branch):
    fold = duffing_branch.bifurcations[0]
    with pytest.raises(InputError, match="period_doubling"):
        switch_branch(duffing_branch, fold, duffing)
    other = Bifurcation("period_doubling", 1.0, -1 + 0j, 0, np.zeros(2), {}, np.zeros(2))
    with pytest.raises(InputError, match="bifurcation"):
        switch_branch(duffing_branch, other, duffing)


# ------------------------------------------------------------------------------------------------
# Neimark–Sacker
# ------------------------------------------------------------------------------------------------

THETA = 1.0


def _ns_map(x, params):
    """Fixed point c(μ) = (μ, μ²), linear part ρ(μ) R(θ) with ρ = 0.6 + μ², a cubic term."""
    mu = params["mu"]
    centre = np.array([mu, mu * mu])
    d = x - centre
    rot = np.array([[math.cos(THETA), -math.sin(THETA)], [math.sin(THETA), math.cos(THETA)]])
    return centre + (0.6 + mu * mu) * rot @ d - 0.3 * (d @ d) * d


def test_neimark_sacker_point_of_a_map_with_a_closed_form():
    branch = continue_orbit(_ns_map, [0.0, 0.0], "mu", (0.0, 1.0), params={"mu": 0.0}, step=0.05)
    assert branch.complete
    assert [b.kind for b in branch.bifurcations] == ["neimark_sacker"]
    ns = branch.bifurcations[0]
    assert abs(ns.parameter_value - math.sqrt(0.4)) < 1e-8         # ρ(μ) = 1
    assert abs(abs(ns.multiplier) - 1.0) < 1e-7
    assert abs(np.angle(ns.multiplier) - THETA) < 1e-7
    # the same point when the continuation works in scaled unknowns
    scaled = continue_orbit(_ns_map, [0.0, 0.0], "mu", (0.0, 1.0), params={"mu": 0.0}, unit=[0.5, 0.25, 2.0])
    assert [b.kind for b in scaled.bifurcations] == ["neimark_sacker"]
    assert abs(scaled.bifurcations[0].parameter_value - math.sqrt(0.4)) < 1e-8
    assert scaled.points[-1].parameter_value == 1.0
    for p in branch.points + scaled.points:
        mu = p.parameter_value
        np.testing.assert_allclose(p.x0, [mu, mu * mu], atol=1e-10)
        np.testing.assert_allclose(np.abs(p.multipliers), 0.6 + mu * mu, rtol=1e-6)
        assert p.stable == (0.6 + mu * mu < 1.0) or abs(0.6 + mu * mu - 1.0) < 1e-6


# ------------------------------------------------------------------------------------------------
# an autonomous orbit: the period free, a phase condition, the trivial multiplier
# ------------------------------------------------------------------------------------------------

def _hopf(x, params):
    """Exact flow over T of the Hopf normal form z' = (α + i) z - |z|² z (r' = αr - r³, θ' = 1)."""
    alpha, T = params["alpha"], params["T"]
    r0, theta = math.hypot(x[0], x[1]), math.atan2(x[1], x[0])
    growth = math.exp(2 * alpha * T)
    r = r0 * math.sqrt(growth) / math.sqrt(1.0 + r0 * r0 * (growth - 1.0) / alpha)
    return np.array([r * math.cos(theta + T), r * math.sin(theta + T)])


def test_the_limit_cycles_of_the_hopf_normal_form():
    # unknowns x0 and the period T; y0 = 0 is held as the phase condition
    branch = continue_orbit(_hopf, [0.5, 0.0], "alpha", (0.2, 1.0), params={"alpha": 0.2, "T": 6.0}, free=[0],
                            free_params=["T"], trivial=True)
    assert branch.complete and branch.names == ["x[0]", "T"] and not branch.bifurcations
    for p in branch.points:   # r = √α, T = 2π, multipliers 1 and exp(-2α T)
        alpha = p.parameter_value
        assert abs(p.x0[0] - math.sqrt(alpha)) < 1e-9 and p.x0[1] == 0.0
        assert abs(p.params["T"] - 2 * math.pi) < 1e-9
        mu = np.sort(np.abs(p.multipliers))
        assert abs(mu[1] - 1.0) < 1e-6 and abs(mu[0] - math.exp(-4 * math.pi * alpha)) < 1e-6
        assert p.stable
    search = find_orbits(_hopf, [0.5, 0.0], lower=[0.1, 5.0], upper=[1.0, 7.0], free=[0], free_params=["T"],
                         params={"alpha": 0.5, "T": 6.0}, starts=4, trivial=True)
    assert len(search.orbits) == 1 and search.orbits[0].stable
    assert abs(search.orbits[0].z[0] - math.sqrt(0.5)) < 1e-9


# ------------------------------------------------------------------------------------------------
# two-parameter continuation
# ------------------------------------------------------------------------------------------------

def _cusp(x, params):
    """Fixed points a + b x - x³ = 0; folds on b = 3x², a = -2x³ (the cusp 4b³ = 27a²), doublings on b - 3x² = -4."""
    return x + 0.5 * (params["a"] + params["b"] * x - x ** 3)


@pytest.fixture(scope="module")
def cusp_branch():
    return continue_orbit(_cusp, [-1.2], "a", (-1.0, 1.0), params={"a": -1.0, "b": 1.0})


def test_the_fold_curve_of_the_cusp_map(cusp_branch):
    assert [b.kind for b in cusp_branch.bifurcations] == ["period_doubling", "fold", "fold", "period_doubling"]
    fold = cusp_branch.bifurcations[1]
    curve = continue_bifurcation(cusp_branch, fold, _cusp, "b", (-0.5, 1.0), direction=-1)
    assert curve.complete and curve.names == ["x[0]", "a"] and curve.parameter == "b"
    for p in curve.points:
        x, a, b = p.z[0], p.z[1], p.parameter_value
        assert abs(b - 3 * x * x) < 1e-8 and abs(a + 2 * x ** 3) < 1e-8
        assert abs(p.multipliers[0] - 1.0) < 1e-6
    # down to the cusp at b = 0, where the two folds meet, and back up along the other fold
    assert 0.0 <= min(p.parameter_value for p in curve.points) < 1e-3
    end = curve.points[-1]
    assert end.parameter_value == 1.0 and abs(end.z[1] + 2 / (3 * math.sqrt(3))) < 1e-8
    assert abs(end.z[1] + fold.parameter_value) < 1e-7   # the branch's other fold


def test_the_period_doubling_curve_of_the_cusp_map(cusp_branch):
    pd = cusp_branch.bifurcations[0]
    curve = continue_bifurcation(cusp_branch, pd, _cusp, "b", (-0.5, 1.0), direction=-1)
    assert curve.complete and curve.points[-1].parameter_value == -0.5
    for p in curve.points:
        x, a, b = p.z[0], p.z[1], p.parameter_value
        assert abs(b - 3 * x * x + 4) < 1e-8 and abs(a + b * x - x ** 3) < 1e-10
        assert abs(p.multipliers[0] + 1.0) < 1e-6


@pytest.mark.slow
def test_the_duffing_fold_curve_runs_through_its_cusp_to_the_other_fold(duffing_branch):
    upper, lower = sorted((b for b in duffing_branch.bifurcations if b.kind == "fold"),
                          key=lambda b: -b.parameter_value)
    curve = continue_bifurcation(duffing_branch, upper, duffing, "F", (0.05, DUFFING_F), direction=-1, step=0.05)
    assert curve.complete and curve.names == ["x[0]", "x[1]", "omega"]
    cusp = min(p.parameter_value for p in curve.points)
    assert 0.1 < cusp < 0.3            # the hysteresis closes at a cusp above F = 0.05
    end = curve.points[-1]
    assert end.parameter_value == DUFFING_F and abs(end.z[2] - lower.parameter_value) < 1e-6
    c, k, beta = DUFFING["c"], DUFFING["k"], DUFFING["beta"]
    for p in curve.points[::6]:        # every point a fold of the ODE: x(T) = x0 and det(Φ - I) = 0
        xT, P = _variational(lambda X, V: -c * V - k * X - beta * X ** 3, lambda X: np.array(
            [[0.0, 1.0], [-k - 3 * beta * X * X, -c]]), p.x0, p.params["omega"], p.params["F"])
        assert np.max(np.abs(xT - p.x0)) < 1e-6 and abs(np.linalg.det(P - np.eye(2))) < 1e-4


def test_two_parameter_continuation_refuses_bad_input(cusp_branch, helmholtz_branch):
    fold = cusp_branch.bifurcations[1]
    with pytest.raises(InputError, match="must differ"):
        continue_bifurcation(cusp_branch, fold, _cusp, "a", (-1.0, 1.0))
    with pytest.raises(InputError) as err:
        continue_bifurcation(cusp_branch, fold, _cusp, "c", (-1.0, 1.0))
    assert err.value.key == "parameter"
    with pytest.raises(InputError) as err:
        continue_bifurcation(cusp_branch, fold, _cusp, "b", (2.0, 3.0))
    assert err.value.key == "params.b"
    with pytest.raises(InputError, match="bifurcation"):
        continue_bifurcation(cusp_branch, helmholtz_branch.bifurcations[0], _cusp, "b", (-1.0, 1.0))


# ------------------------------------------------------------------------------------------------
# free parameters, a monodromy by differences, batch flows, tables and figures
# ------------------------------------------------------------------------------------------------

def test_continuation_with_a_free_parameter_and_a_held_state():
    # x0 held at 0.4 (not free), v0 and the forcing amplitude F solved: the forcing that keeps x0 = 0.4
    calls = []

    def batch(points):
        calls.append(len(points))
        return [duffing(x, p) for x, p in points]

    branch = continue_orbit(duffing, [0.4, 0.0], "omega", (0.6, 1.0), params={"F": 0.2, "omega": 0.6}, free=[1],
                            free_params=["F"], step=0.05, batch=batch)
    assert branch.complete and branch.names == ["x[1]", "F"]
    assert max(calls) == 3   # the N + 1 = 3 stencil flows of a Jacobian in one call
    for p in branch.points:
        assert p.x0[0] == 0.4
        assert np.max(np.abs(duffing(p.x0, p.params) - p.x0)) < 1e-9
        # multipliers from a monodromy by differences (periodic states differ from the free ones)
        assert abs(np.prod(p.multipliers).real - _liouville(p.parameter_value)) < 1e-5
    frame = branch.to_pandas()
    assert list(frame.columns[:3]) == ["omega", "x[1]", "F"]
    assert frame["F"].iloc[0] != frame["F"].iloc[-1]


def test_tables_and_figures(duffing_branch):
    import matplotlib

    matplotlib.use("Agg")
    frame = duffing_branch.to_pandas()
    assert len(frame) == len(duffing_branch.points)
    assert set(frame["kind"]) == {"start", "regular", "fold", "end"}
    assert frame["stable"].dtype == bool
    fig = duffing_branch.plot(y="x[0]")
    assert fig.axes[0].get_xlabel() == "omega"
    with pytest.raises(InputError, match="y"):
        duffing_branch.plot(y="power")
    search = find_orbits(duffing, [0.0, 0.0], lower=[-1.0, -1.0], upper=[1.0, 1.0],
                         params={"F": 0.3, "omega": 0.6}, starts=2, deflation=False)
    assert search.plot().axes[0].get_xlabel() == "Re μ"


def test_max_points_and_callback_stop_early_with_a_reason():
    def flow(x, params):
        return x + x ** 2 - params["lam"]

    short = continue_orbit(flow, [-1.0], "lam", (-0.5, 1.0), params={"lam": 1.0}, direction=-1, max_points=3)
    assert not short.complete and "max_points" in short.stop_reason and len(short.points) == 3
    stopped = continue_orbit(flow, [-1.0], "lam", (-0.5, 1.0), params={"lam": 1.0}, direction=-1,
                             callback=lambda point: point.parameter_value > 0.5)
    assert not stopped.complete and "callback" in stopped.stop_reason
    failed = continue_orbit(flow, [5.0], "lam", (-0.5, 1.0), params={"lam": 1.0},
                            free=[0], tol=1e-10, step=0.1)
    assert isinstance(failed, Branch)


# ------------------------------------------------------------------------------------------------
# bad input
# ------------------------------------------------------------------------------------------------

def _never(x, params):
    raise AssertionError("no flow may run on bad input")


@pytest.mark.parametrize("stop", [(1.0, 1.0), (2.0, 1.0), (0.0, math.inf)])
def test_an_empty_range_is_refused(stop):
    with pytest.raises(InputError) as err:
        continue_orbit(_never, [0.0, 0.0], "omega", stop, params={"omega": 1.0})
    assert err.value.key == "stop"


def test_a_parameter_not_in_params_is_refused_by_name():
    with pytest.raises(InputError, match="airspeed") as err:
        continue_orbit(_never, [0.0, 0.0], "airspeed", (0.0, 1.0), params={"omega": 1.0})
    assert err.value.key == "parameter"
    with pytest.raises(InputError, match="free_params"):
        continue_orbit(_never, [0.0, 0.0], "omega", (0.0, 2.0), params={"omega": 1.0}, free_params=["omega"])
    with pytest.raises(InputError, match="tail"):
        find_orbits(_never, [0.0], lower=[0.0, 0.0], upper=[1.0, 1.0], free_params=["tail"], params={"F": 1.0})


def test_a_start_outside_the_range_is_refused():
    with pytest.raises(InputError) as err:
        continue_orbit(_never, [0.0, 0.0], "omega", (2.0, 3.0), params={"omega": 1.0})
    assert err.value.key == "params.omega"


@pytest.mark.parametrize("lower, upper, key", [([0.0, 1.0], [1.0, 1.0], "lower[1]"),
                                               ([2.0, 0.0], [1.0, 1.0], "lower[0]"),
                                               ([0.0], [1.0], "lower"),
                                               ([0.0, math.nan], [1.0, 1.0], "lower")])
def test_bounds_must_enclose_a_box(lower, upper, key):
    with pytest.raises(InputError) as err:
        find_orbits(_never, [0.0, 0.0], lower=lower, upper=upper)
    assert err.value.key == key


def test_other_bad_search_input():
    with pytest.raises(InputError, match="design"):
        find_orbits(_never, [0.0, 0.0], lower=[0, 0], upper=[1, 1], design="grid")
    with pytest.raises(InputError, match="design"):
        find_orbits(_never, [0.0, 0.0], lower=[0, 0], upper=[1, 1], design=np.zeros((3, 3)))
    with pytest.raises(InputError, match="unit"):
        continue_orbit(_never, [0.0, 0.0], "omega", (0.0, 2.0), params={"omega": 1.0}, unit=[1.0, 0.0, 1.0])
    with pytest.raises(InputError, match="jacobian"):
        find_orbits(_never, [0.0, 0.0], lower=[0, 0], upper=[1, 1], jacobian="central")
    with pytest.raises(InputError, match="deflation"):
        find_orbits(_never, [0.0, 0.0], lower=[0, 0], upper=[1, 1], deflation="always")
    with pytest.raises(InputError, match="starts"):
        find_orbits(_never, [0.0, 0.0], lower=[0, 0], upper=[1, 1], starts=0)


def test_a_system_that_is_not_square_cannot_be_continued():
    def flow(x, params):
        return x * 0.5

    with pytest.raises(InputError, match="as many residuals as unknowns"):
        continue_orbit(flow, [0.0, 0.0], "a", (0.0, 1.0), params={"a": 0.5}, free=[0])
