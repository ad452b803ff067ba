"""Periodic orbits by shooting, monodromy and Floquet multipliers of generic flow maps, against known answers."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad, solve_ivp
from scipy.linalg import expm

from ornithopter.orbits import FloquetResult, OrbitResult, floquet, floquet_multipliers, monodromy, periodic_orbit

# Forced damped oscillator x'' + 2 ζ ω x' + ω² x = F cos(Ω t), state (x, x').
ZETA, OMEGA, FORCING_FREQUENCY = 0.05, 1.3, 2.0
OSCILLATOR_PERIOD = 2 * np.pi / FORCING_FREQUENCY


def _oscillator_matrix():
    return np.array([[0.0, 1.0], [-OMEGA**2, -2 * ZETA * OMEGA]])


def _oscillator_flow():
    """Exact flow over one forcing period, x(T) = E x(0) + F e, with F from params (default 1)."""
    augmented = np.zeros((4, 4))
    augmented[:2, :2] = _oscillator_matrix()
    augmented[1, 2] = 1.0
    augmented[2, 3], augmented[3, 2] = -FORCING_FREQUENCY, FORCING_FREQUENCY
    E = expm(augmented * OSCILLATOR_PERIOD)
    transition, forced = E[:2, :2], E[:2, 2]

    def flow(x, params):
        return transition @ x + params.get("F", 1.0) * forced

    return flow, transition


def _steady_state(F):
    """Analytic steady response x = X cos(Ω t − φ): amplitude X and phase φ."""
    detuning, damping = OMEGA**2 - FORCING_FREQUENCY**2, 2 * ZETA * OMEGA * FORCING_FREQUENCY
    return F / np.hypot(detuning, damping), np.arctan2(damping, detuning)


def _amplitude_phase(x0):
    x, v = x0
    return np.hypot(x, v / FORCING_FREQUENCY), np.arctan2(v / FORCING_FREQUENCY, x)


def _mathieu_flow(a, q, c):
    """Flow of x'' + c x' + (a − 2 q cos 2t) x = 0 over its period π."""
    def rhs(t, s):
        return [s[1], -c * s[1] - (a - 2 * q * np.cos(2 * t)) * s[0]]

    def flow(x, params):
        return solve_ivp(rhs, (0.0, np.pi), x, method="DOP853", rtol=1e-11, atol=1e-13).y[:, -1]

    return flow


def _van_der_pol_flow(mu):
    """Flow of x'' − μ (1 − x²) x' + x = 0 over params["T"], with the dense solution as aux."""
    def rhs(t, s):
        return [s[1], mu * (1 - s[0] ** 2) * s[1] - s[0]]

    def flow(x, params):
        sol = solve_ivp(rhs, (0.0, params["T"]), x, method="DOP853", rtol=1e-11, atol=1e-12, dense_output=True)
        return sol.y[:, -1], sol

    return flow


def _atan_flow(calls, fails_below=None):
    """A map with the fixed point 2 whose Newton iteration overshoots; raises below ``fails_below``."""
    def flow(x, params):
        calls.append(float(x[0]))
        if fails_below is not None and x[0] < fails_below:
            raise RuntimeError("integration diverged")
        return x - np.arctan(x - 2.0)

    return flow


def test_forced_oscillator_orbit_is_the_analytic_steady_state():
    flow, _ = _oscillator_flow()
    result = periodic_orbit(flow, [3.0, -2.0], params={"F": 0.7})
    assert isinstance(result, OrbitResult)
    assert result.converged, result.message
    assert result.residual <= 1e-10
    assert result.message.startswith("converged")
    amplitude, phase = _amplitude_phase(result.x0)
    expected_amplitude, expected_phase = _steady_state(0.7)
    assert amplitude == pytest.approx(expected_amplitude, abs=1e-8)
    assert phase == pytest.approx(expected_phase, abs=1e-8)
    np.testing.assert_allclose(result.xT, result.x0, atol=1e-10)
    np.testing.assert_allclose(result.residuals, result.xT - result.x0, atol=1e-15)
    assert result.params == {"F": 0.7}


def test_forced_oscillator_multipliers_are_exponentials_of_the_eigenvalues():
    flow, _ = _oscillator_flow()
    orbit = periodic_orbit(flow, [0.0, 0.0])
    fq = floquet_multipliers(flow, orbit.x0, params=orbit.params, period=OSCILLATOR_PERIOD)
    assert isinstance(fq, FloquetResult)
    eigenvalues = np.linalg.eigvals(_oscillator_matrix())
    expected = np.exp(eigenvalues * OSCILLATOR_PERIOD)
    np.testing.assert_allclose(np.sort_complex(fq.multipliers), np.sort_complex(expected), atol=1e-7)
    np.testing.assert_allclose(fq.exponents.real, -ZETA * OMEGA, atol=1e-7)
    np.testing.assert_allclose(np.exp(fq.exponents * OSCILLATOR_PERIOD), fq.multipliers, atol=1e-12)
    assert fq.stable
    assert np.all(np.diff(np.abs(fq.multipliers)) <= 0)


@pytest.mark.parametrize("a, q, c", [(1.0, 0.2, 0.1), (2.0, 0.5, 0.3), (3.0, 1.0, 0.5)])
def test_mathieu_multipliers_multiply_to_the_liouville_value(a, q, c):
    fq = floquet_multipliers(_mathieu_flow(a, q, c), [0.0, 0.0], step=1e-4, period=np.pi)
    assert np.prod(fq.multipliers) == pytest.approx(np.exp(-c * np.pi), abs=1e-7)
    np.testing.assert_allclose(fq.exponents.real.sum(), -c, atol=1e-7)


def test_mathieu_monodromy_matches_the_fundamental_matrix():
    a, q, c = 1.0, 0.2, 0.1
    flow = _mathieu_flow(a, q, c)
    fundamental = np.column_stack([flow(np.array(e), {}) for e in ([1.0, 0.0], [0.0, 1.0])])
    np.testing.assert_allclose(monodromy(flow, [0.3, -0.2], step=1e-4), fundamental, atol=1e-8)


def test_mathieu_first_tongue_is_unstable_and_a_point_below_it_is_neutral():
    unstable = floquet_multipliers(_mathieu_flow(1.0, 0.2, 0.0), [0.0, 0.0], step=1e-4)
    assert np.all(np.abs(unstable.multipliers.imag) < 1e-8)
    assert abs(unstable.multipliers[0]) > 1.2
    assert abs(unstable.multipliers[1]) == pytest.approx(1 / abs(unstable.multipliers[0]), rel=1e-7)
    assert not unstable.stable

    neutral = floquet_multipliers(_mathieu_flow(0.5, 0.1, 0.0), [0.0, 0.0], step=1e-4)
    np.testing.assert_allclose(np.abs(neutral.multipliers), 1.0, atol=1e-7)
    assert abs(neutral.multipliers[0].imag) > 0.5
    assert neutral.multipliers[0] == pytest.approx(np.conj(neutral.multipliers[1]), abs=1e-8)


def test_van_der_pol_limit_cycle_at_small_mu_matches_averaging():
    mu = 0.1
    flow = _van_der_pol_flow(mu)
    result = periodic_orbit(flow, [1.5, 0.0], free=[0], params={"T": 6.0}, free_params=["T"])
    assert result.converged, result.message
    amplitude, T = result.x0[0], result.params["T"]
    assert result.x0[1] == 0.0
    # Lindstedt–Poincaré: amplitude 2 + μ²/96 + O(μ⁴), period 2π (1 + μ²/16) + O(μ⁴)
    assert abs(amplitude - 2.0) < mu**2
    assert amplitude == pytest.approx(2.0 + mu**2 / 96, abs=1e-2 * mu**4)
    assert T == pytest.approx(2 * np.pi * (1 + mu**2 / 16), abs=2e-2 * 2 * np.pi * mu**4)
    assert result.aux.t[-1] == pytest.approx(T, abs=1e-12)
    np.testing.assert_allclose(result.xT, result.x0, atol=1e-9)

    fq = floquet_multipliers(flow, result.x0, params=result.params, period=T, ignore_unit=True)
    assert fq.multipliers[0] == pytest.approx(1.0, abs=1e-6)
    assert fq.multipliers[1].real == pytest.approx(np.exp(-mu * T), rel=1e-2)
    # Liouville: the product of the multipliers is exp(∫ div f dt) along the orbit
    divergence, _ = quad(lambda t: mu * (1 - result.aux.sol(t)[0] ** 2), 0.0, T, limit=200, epsabs=1e-12)
    assert fq.multipliers[1].real == pytest.approx(np.exp(divergence), rel=1e-6)
    assert fq.stable
    assert fq.dominant(["x", "v"])[1] in ("x", "v")


def test_van_der_pol_period_at_mu_one_matches_the_literature():
    result = periodic_orbit(_van_der_pol_flow(1.0), [2.0, 0.0], free=[0], params={"T": 2 * np.pi},
                            free_params="T")
    assert result.converged, result.message
    assert result.params["T"] == pytest.approx(6.663286859323, abs=1e-6)
    assert result.x0[0] == pytest.approx(2.00861986, abs=1e-6)


def test_map_without_periodic_orbit_returns_a_failure_naming_the_best_residual():
    result = periodic_orbit(lambda x, params: x + 1.0, [0.0, 0.0])
    assert result.converged is False
    assert result.residual == pytest.approx(1.0)
    assert "not converged" in result.message
    assert "best max|residual| = 1.000e+00" in result.message
    assert "gradient" in result.message
    np.testing.assert_allclose(result.xT, result.x0 + 1.0)


def test_iteration_limit_is_reported():
    result = periodic_orbit(_atan_flow([]), [3.5], max_iter=1)
    assert not result.converged
    assert result.n_iterations == 1
    assert "max_iter=1" in result.message


def test_flow_raising_at_a_trial_point_is_a_rejected_step():
    calls = []
    result = periodic_orbit(_atan_flow(calls, fails_below=1.0), [3.5])
    assert result.converged, result.message
    assert result.x0[0] == pytest.approx(2.0, abs=1e-10)
    assert min(calls) < 1.0
    assert "1 flow evaluations failed" in result.message and "RuntimeError: integration diverged" in result.message


def test_flow_returning_nan_at_a_trial_point_is_a_rejected_step():
    def flow(x, params):
        return np.full(1, np.nan) if x[0] < 1.0 else x - np.arctan(x - 2.0)

    result = periodic_orbit(flow, [3.5], jacobian="forward")
    assert result.converged, result.message
    assert "non-finite" in result.message


def test_flow_failing_at_the_start_returns_a_failure():
    def flow(x, params):
        raise FloatingPointError("step size underflow")

    result = periodic_orbit(flow, [1.0, 2.0])
    assert not result.converged
    assert "starting point" in result.message and "step size underflow" in result.message
    assert result.n_evaluations == 1 and result.n_iterations == 0
    assert result.xT is None and result.residual == np.inf
    np.testing.assert_array_equal(result.x0, [1.0, 2.0])


def test_finite_differences_stay_within_the_bounds():
    calls = []
    result = periodic_orbit(_atan_flow(calls), [3.5], bounds=(1.0, 3.5))
    assert result.converged, result.message
    assert 1.0 <= min(calls) and max(calls) <= 3.5
    assert calls[0] == pytest.approx(3.5, abs=1e-7)
    assert len(set(calls)) == len(calls) == result.n_evaluations
    assert result.x0[0] == pytest.approx(2.0, abs=1e-10)


def test_monodromy_of_a_linear_map_is_its_matrix():
    rng = np.random.default_rng(7)
    A, b = rng.normal(size=(4, 4)), rng.normal(size=4)
    x0 = rng.normal(size=4) * 3

    def flow(x, params):
        return A @ x + b

    for scheme in ("central", "forward"):
        np.testing.assert_allclose(monodromy(flow, x0, scheme=scheme), A, atol=1e-8)
    np.testing.assert_allclose(monodromy(flow, x0, indices=[3, 1]), A[np.ix_([3, 1], [3, 1])], atol=1e-8)


def test_forward_and_central_monodromy_have_first_and_second_order_errors():
    x0 = np.array([0.3, -0.4])

    def flow(x, params):
        return np.array([np.sin(x[0]) + x[1] ** 2, x[0] * x[1] + np.exp(0.5 * x[1])]), "aux is ignored"

    exact = np.array([[np.cos(x0[0]), 2 * x0[1]], [x0[1], x0[0] + 0.5 * np.exp(0.5 * x0[1])]])

    def error(scheme, step):
        return np.max(np.abs(monodromy(flow, x0, step=step, scheme=scheme) - exact))

    assert 7 < error("forward", 1e-3) / error("forward", 1e-4) < 13
    assert 70 < error("central", 1e-2) / error("central", 1e-3) < 130
    assert error("central", 1e-3) < 1e-2 * error("forward", 1e-3)
    np.testing.assert_allclose(monodromy(flow, x0, scheme="forward"), monodromy(flow, x0), atol=1e-5)


@pytest.mark.parametrize("scheme, per_jacobian", [("forward", 2), ("central", 4)])
def test_flow_evaluations_are_counted_and_never_repeated(scheme, per_jacobian):
    flow, _ = _oscillator_flow()
    points = []

    def counted(x, params):
        points.append(tuple(x))
        return flow(x, params)

    result = periodic_orbit(counted, [3.0, -2.0], jacobian=scheme)
    assert result.converged, result.message
    assert result.n_evaluations == len(points)
    assert len(set(points)) == len(points)
    # the iteration stops at the first point meeting the tolerance, spending no Jacobian there
    assert points[-1] == tuple(result.x0)
    # each trial point costs one flow; each non-final accepted point a Jacobian of `per_jacobian` flows
    trial_flows = result.n_iterations + 1
    assert (result.n_evaluations - trial_flows) % per_jacobian == 0
    assert result.jacobian.shape == (2, 2)


def test_forward_and_central_jacobians_find_the_same_orbit():
    flow, _ = _oscillator_flow()
    central = periodic_orbit(flow, [3.0, -2.0])
    forward = periodic_orbit(flow, [3.0, -2.0], jacobian="forward")
    assert central.converged and forward.converged
    np.testing.assert_allclose(forward.x0, central.x0, atol=1e-9)


def test_user_jacobian_needs_no_stencil_flows():
    flow, transition = _oscillator_flow()
    result = periodic_orbit(flow, [3.0, -2.0], jacobian=lambda z: transition - np.eye(2))
    assert result.converged, result.message
    assert result.n_evaluations == result.n_iterations + 1
    assert _amplitude_phase(result.x0)[0] == pytest.approx(_steady_state(1.0)[0], abs=1e-9)


def test_extra_residual_chooses_the_forcing_for_a_target_amplitude():
    flow, _ = _oscillator_flow()
    target = 0.25

    def amplitude_error(x0, xT, params, aux):
        return [_amplitude_phase(x0)[0] - target]

    # a negative forcing gives the same amplitude half a period later: the bounds pick F > 0
    result = periodic_orbit(flow, [0.1, 0.0], params={"F": 0.3}, free_params=["F"], extra=amplitude_error,
                            bounds=([-np.inf, -np.inf, 0.0], np.inf))
    assert result.converged, result.message
    assert result.residuals.shape == (3,)
    amplitude_per_unit_forcing = _steady_state(1.0)[0]
    assert result.params["F"] == pytest.approx(target / amplitude_per_unit_forcing, rel=1e-9)
    assert _amplitude_phase(result.x0)[0] == pytest.approx(target, abs=1e-10)


def test_scale_divides_the_residuals():
    result = periodic_orbit(lambda x, params: x + np.array([1.0, 1.0]), [0.0, 0.0], scale=[2.0, 4.0])
    np.testing.assert_allclose(result.residuals, [0.5, 0.25])
    assert result.residual == pytest.approx(0.5)


def test_callback_sees_the_start_and_every_accepted_step():
    seen = []
    flow, _ = _oscillator_flow()
    result = periodic_orbit(flow, [3.0, -2.0], callback=lambda it, x, p, r: seen.append((it, x.copy(), r)))
    assert result.converged
    assert seen[0][0] == 0
    np.testing.assert_array_equal(seen[0][1], [3.0, -2.0])
    assert seen[-1][2] <= 1e-10
    np.testing.assert_array_equal(seen[-1][1], result.x0)
    assert [it for it, _, _ in seen] == sorted(it for it, _, _ in seen)


def test_result_unpacks_into_initial_state_and_parameters():
    flow, _ = _oscillator_flow()
    result = periodic_orbit(flow, [0.0, 0.0], params={"F": 2.0})
    x0, params = result
    np.testing.assert_array_equal(x0, result.x0)
    assert params == {"F": 2.0}


def test_floquet_sorts_multipliers_and_names_their_dominant_states():
    fq = floquet(np.diag([0.5, 1.0, -2.0]), period=2.0)
    np.testing.assert_allclose(fq.multipliers, [-2.0, 1.0, 0.5])
    assert fq.dominant(["a", "b", "c"]) == ["c", "b", "a"]
    np.testing.assert_allclose(fq.exponents, [(np.log(2) + 1j * np.pi) / 2, 0.0, np.log(0.5) / 2])
    assert not fq.stable
    assert floquet(np.diag([0.5, 1.0]), period=None).exponents is None
    assert not floquet(np.diag([0.5, 1.0 + 1e-8])).stable
    assert floquet(np.diag([0.5, 1.0 + 1e-8]), ignore_unit=True).stable
    assert not floquet(np.diag([0.5, 1.0 + 1e-3]), ignore_unit=True).stable


def _linear_flow(x, params):
    return 0.5 * x


@pytest.mark.parametrize("kwargs, match", [
    ({"x0": [[0.0, 0.0]]}, "1-D"),
    ({"x0": [np.nan, 0.0]}, "finite"),
    ({"free": [0, 2]}, "free index 2 is out of range"),
    ({"free": [1, 1]}, "repeats"),
    ({"free": [0.5]}, "integer"),
    ({"periodic": [-1]}, "periodic index -1"),
    ({"params": {"F": 1.0}, "free_params": ["Omega"]}, r"\['Omega'\] are not in params"),
    ({"params": {"F": "big"}}, "parameter 'F' must be a number"),
    ({"free": [], "free_params": None}, "at least one unknown"),
    ({"periodic": []}, "at least one residual"),
    ({"jacobian": "backward"}, "jacobian must be"),
    ({"step": 0.0}, "step must be"),
    ({"tol": -1.0}, "tol must be"),
    ({"max_iter": 0}, "max_iter"),
    ({"scale": [1.0, 2.0, 3.0]}, "one entry per residual"),
    ({"bounds": ([0.0, 0.0], [1.0, 1.0]), "x0": [5.0, 0.5]}, r"starting guess of x0\[0\], 5.0, is outside"),
    ({"bounds": (0.0,)}, "pair"),
])
def test_bad_input_raises_a_helpful_value_error(kwargs, match):
    arguments = {"x0": [1.0, 0.5], **kwargs}
    x0 = arguments.pop("x0")
    with pytest.raises(ValueError, match=match):
        periodic_orbit(_linear_flow, x0, **arguments)


def test_flow_map_of_the_wrong_shape_raises():
    with pytest.raises(ValueError, match=r"shape \(3,\), expected \(2,\)"):
        periodic_orbit(lambda x, params: np.zeros(3), [1.0, 0.5])
    with pytest.raises(ValueError, match="tuple"):
        periodic_orbit(lambda x, params: (x, None, None), [1.0, 0.5])


def test_bad_monodromy_and_floquet_input_raises():
    with pytest.raises(ValueError, match="scheme"):
        monodromy(_linear_flow, [1.0, 0.5], scheme="backward")
    with pytest.raises(ValueError, match="indices index 3"):
        monodromy(_linear_flow, [1.0, 0.5], indices=[3])
    with pytest.raises(ValueError, match="non-finite"):
        monodromy(lambda x, params: np.full(2, np.nan), [1.0, 0.5])
    with pytest.raises(ValueError, match="square"):
        floquet(np.ones((2, 3)))
    with pytest.raises(ValueError, match="period"):
        floquet(np.eye(2), period=0.0)
    with pytest.raises(ValueError, match="2 state names"):
        floquet(np.eye(2)).dominant(["x"])


def test_batch_evaluates_each_jacobians_stencil_together_with_the_same_answer():
    flow, transition = _oscillator_flow()
    batches = []

    def batch(points):
        batches.append(len(points))
        return [flow(x, params) for x, params in points]

    one = periodic_orbit(flow, [3.0, -2.0], jacobian="central")
    many = periodic_orbit(flow, [3.0, -2.0], jacobian="central", batch=batch)
    assert many.converged and many.n_evaluations == one.n_evaluations
    np.testing.assert_array_equal(many.x0, one.x0)
    assert batches and all(n == 4 for n in batches)  # 2 unknowns x (+, -): one call per Jacobian
    # the monodromy's perturbed flows go through one call too
    batches.clear()
    phi = monodromy(flow, many.x0, batch=batch)
    assert batches == [4]
    np.testing.assert_allclose(phi, transition, atol=1e-8)
    assert floquet_multipliers(flow, many.x0, batch=batch).multipliers.shape == (2,)


def test_batch_may_mark_single_points_failed():
    calls = []
    flow = _atan_flow(calls, fails_below=-5.0)

    def batch(points):
        return [RuntimeError("diverged") if x[0] > 10.0 else flow(x, params) for x, params in points]

    # the + stencil point beyond 10 fails: the column falls back to the - side
    result = periodic_orbit(flow, [10.0 - 1e-7], jacobian="forward", batch=batch)
    assert result.converged, result.message
    assert result.x0[0] == pytest.approx(2.0, abs=1e-9)
    with pytest.raises(ValueError, match="one output per point"):
        periodic_orbit(flow, [3.0], batch=lambda points: [])


def test_broyden_updates_reach_the_orbit_with_fewer_flows():
    """Van der Pol at mu = 1 (period and amplitude from the literature): the same orbit, fewer flows."""
    vdp = _van_der_pol_flow(1.0)
    kwargs = dict(free=[0], params={"T": 2 * np.pi}, free_params="T")
    forward = periodic_orbit(vdp, [2.0, 0.0], jacobian="forward", **kwargs)
    broyden = periodic_orbit(vdp, [2.0, 0.0], jacobian="broyden", **kwargs)
    assert forward.converged and broyden.converged, broyden.message
    assert broyden.params["T"] == pytest.approx(6.663286859323, abs=1e-6)
    assert broyden.x0[0] == pytest.approx(2.00861986, abs=1e-6)
    assert broyden.n_evaluations < forward.n_evaluations
    # on a linear map the first Jacobian is exact, and the update keeps it
    flow, transition = _oscillator_flow()
    linear = periodic_orbit(flow, [3.0, -2.0], jacobian="broyden")
    assert linear.converged and _amplitude_phase(linear.x0)[0] == pytest.approx(_steady_state(1.0)[0], abs=1e-9)
