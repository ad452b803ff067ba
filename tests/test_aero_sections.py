"""Aerodynamics in textbook cases: flat strips, signs, unsteady responses, k -> 0 limits."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from ornithopter.aero import (DeLaurier, DeLaurierParams, Environment, QuasiSteady, QuasiSteadyParams, Wagner,
                              WagnerParams, theodorsen, wagner_jones_transfer)
from ornithopter.aero.coefficients import jones_coefficients, jones_modified_theodorsen, quasi_steady_coefficients
from ornithopter.aero.quasi_steady import quasi_steady_rows
from ornithopter.vehicle import Body, LiftingSurface, Station, Vehicle

RHO = 1.225


def plate(chord=0.2, span=1.0, normal=(0.0, 0.0, -1.0), chord_direction=(-1.0, 0.0, 0.0), zero_lift=0.0,
          span_axis=(0.0, 1.0, 0.0)):
    """A single rigid body carrying one rectangular surface centred on its origin."""
    body = Body("plate", 1.0, (0.0, 0.0, 0.0), ((1e-2, 0, 0), (0, 1e-2, 0), (0, 0, 1e-2)))
    a = np.asarray(span_axis) * span / 2
    surf = LiftingSurface("plate", "plate", (Station(tuple(-a), chord), Station(tuple(a), chord)),
                          chord_direction=chord_direction, normal=normal, zero_lift_angle=zero_lift)
    return Vehicle("plate", (body,), (surf,))


def plate_state(U, alpha):
    """p, v of the plate moving at U with the air meeting it at angle alpha (from below)."""
    p = np.zeros(7)
    p[3] = 1.0
    v = np.zeros(6)
    v[0] = U * math.cos(alpha)
    v[2] = U * math.sin(alpha)
    return p, v


@pytest.mark.parametrize("alpha_deg", [-3.0, 2.0, 4.0])
def test_flat_strip_small_alpha_thin_airfoil_lift_and_polar_drag(alpha_deg):
    veh = plate(chord=0.2, span=1.0)
    params = QuasiSteadyParams(lift_slope="thin_airfoil", cd0=0.015, oswald=0.8)
    m = QuasiSteady(veh, params=params, n_strips=7)
    U, a = 6.0, math.radians(alpha_deg)
    res = m.evaluate(0.0, *plate_state(U, a))
    S, AR = 0.2, 1.0 / 0.2
    q = 0.5 * RHO * U * U
    e_L = np.array([math.sin(a), 0.0, -math.cos(a)])
    e_D = -np.array([math.cos(a), 0.0, math.sin(a)])
    F = res.total_force_0
    cl = 2 * math.pi * a
    np.testing.assert_allclose(F @ e_L, q * S * cl, rtol=1e-4)
    np.testing.assert_allclose(F @ e_D, q * S * (0.015 + cl * cl / (math.pi * 0.8 * AR)), rtol=1e-4)
    assert abs(F[1]) < 1e-12
    np.testing.assert_allclose(res.alpha, a, rtol=1e-12)
    np.testing.assert_allclose(res.airspeed, U, rtol=1e-12)


def test_finite_aspect_ratio_slopes():
    veh = plate(chord=0.2, span=1.0)  # AR 5
    U, a = 5.0, math.radians(2.0)
    q, S = 0.5 * RHO * U * U, 0.2
    for kind, slope in (("helmbold", 2 * math.pi * 5 / (2 + math.sqrt(29))), ("jones", 2 * math.pi * 5 / 7)):
        res = QuasiSteady(veh, params=QuasiSteadyParams(lift_slope=kind)).evaluate(0.0, *plate_state(U, a))
        np.testing.assert_allclose(res.lift.sum(), q * S * slope * a, rtol=1e-4)


def test_flat_plate_normal_force_at_90_degrees():
    veh = plate(chord=0.25, span=0.8)
    m = QuasiSteady(veh, params=QuasiSteadyParams(cd90=1.98))
    U = 4.0
    res = m.evaluate(0.0, *plate_state(U, math.pi / 2))
    F = res.total_force_0
    q, S = 0.5 * RHO * U * U, 0.25 * 0.8
    # all of it along the normal (-z), none along the chord
    np.testing.assert_allclose(-F[2], q * S * 1.98, rtol=1e-6)
    assert abs(F[0]) < 1e-6 * abs(F[2])


def test_lift_follows_the_normal():
    """Air arriving from the side opposite the normal gives lift toward the normal, whichever way it points."""
    U, a = 5.0, math.radians(5.0)
    cases = [((0, 0, -1), (0, 1, 0)), ((0, 0, 1), (0, 1, 0)), ((0, 1, 0), (0, 0, 1)), ((0, -1, 0), (0, 0, 1))]
    for normal, span_axis in cases:
        n = np.array(normal, dtype=float)
        veh = plate(normal=normal, span_axis=span_axis)
        for cls in (QuasiSteady, Wagner, DeLaurier):
            m = cls(veh)
            p = np.zeros(7)
            p[3] = 1.0
            v = np.zeros(6)
            v[0] = U * math.cos(a)
            v[:3] -= U * math.sin(a) * n  # moving away from the normal side: air comes from -n
            x = m.initial_state(0.0, p, v) if m.n_states else None
            res = m.evaluate(0.0, p, v, x)
            assert res.total_force_0 @ n > 0.0, (normal, cls.__name__)
            assert np.all(res.alpha > 0.0)
            assert np.all(res.lift > 0.0)


def test_coefficients_full_circle_continuity_and_symmetry():
    veh = plate()
    m = QuasiSteady(veh)
    par = m.parameter_rows[0]
    al = np.linspace(-math.pi, math.pi, 2001)
    C = np.array([quasi_steady_coefficients.py_func(a, par) for a in al])
    # odd lift, even drag for a symmetric section; no jumps anywhere (incl. across +-180 deg)
    np.testing.assert_allclose(C[:, 0], -C[::-1, 0], atol=1e-12)
    np.testing.assert_allclose(C[:, 1], C[::-1, 1], atol=1e-12)
    assert np.abs(np.diff(C[:, 0])).max() < 0.05 and np.abs(np.diff(C[:, 1])).max() < 0.05
    np.testing.assert_allclose(C[0, :2], [0.0, par[2]], atol=1e-9)
    # beyond stall it is the flat plate
    for a in (math.radians(40), math.radians(120)):
        cl, cd, _ = quasi_steady_coefficients.py_func(a, par)
        np.testing.assert_allclose(cl, 2 * math.sin(a) * math.cos(a), atol=1e-6)
        np.testing.assert_allclose(cd, 0.02 * math.cos(a) ** 2 + 2 * math.sin(a) ** 2, atol=1e-6)


def test_zero_lift_angle_and_scales():
    veh = plate(zero_lift=math.radians(-3.0))
    U = 5.0
    p, v = plate_state(U, math.radians(-3.0))
    res = QuasiSteady(veh).evaluate(0.0, p, v)
    qS = 0.5 * RHO * U * U * 0.2
    assert abs(res.lift.sum()) < 1e-5 * qS  # only the far tail of the separation blend remains
    p, v = plate_state(U, math.radians(2.0))
    base = QuasiSteady(veh).evaluate(0.0, p, v)
    veh_w = plate()
    # the plate's body has no stroke joint, so it is in the tail group
    scaled = QuasiSteady(veh, params=QuasiSteadyParams(tail_lift_scale=1.5, tail_drag_scale=2.0)).evaluate(0.0, p, v)
    np.testing.assert_allclose(scaled.cl, 1.5 * base.cl, rtol=1e-6)
    np.testing.assert_allclose(scaled.cd, 2.0 * QuasiSteady(veh, params=QuasiSteadyParams(tail_lift_scale=1.5))
                               .evaluate(0.0, p, v).cd, rtol=1e-9)
    rows = quasi_steady_rows(QuasiSteady(veh_w).strips, QuasiSteadyParams(wing_lift_scale=3.0))
    np.testing.assert_allclose(rows[:, 0], QuasiSteady(veh_w).parameter_rows[:, 0])  # tail unaffected by wing scale


# ------------------------------------------------------------ k -> 0 limits
def _random_plate_state(rng, U=5.0):
    p = np.zeros(7)
    p[3:7] = rng.normal(size=4)
    p[3:7] /= np.linalg.norm(p[3:7])
    v = np.r_[U, 0.3 * rng.normal(size=2), 0.5 * rng.normal(size=3)]
    return p, v


def test_wagner_in_equilibrium_equals_quasi_steady():
    """k = 0: with the lag states in equilibrium the Wagner loads are the quasi-steady ones, exactly."""
    rng = np.random.default_rng(1)
    from ornithopter.vehicle import slow_hawk

    veh = slow_hawk()
    env = Environment(wind_i=(1.0, -0.5, 0.3))
    qs = QuasiSteady(veh, environment=env)
    wg = Wagner(veh, environment=env)
    for _ in range(3):
        p = np.zeros(11)
        p[3:7] = rng.normal(size=4)
        p[3:7] /= np.linalg.norm(p[3:7])
        p[7:] = 0.4 * rng.normal(size=4)
        v = np.r_[5.0, 0.5 * rng.normal(size=5), 3.0 * rng.normal(size=4)]
        x = wg.initial_state(0.0, p, v)
        Qw, xdot = wg.generalized_force(0.0, p, v, x)
        Qq, _ = qs.generalized_force(0.0, p, v)
        np.testing.assert_allclose(Qw, Qq, rtol=1e-12, atol=1e-12)
        assert np.abs(xdot).max() < 1e-9


def test_delaurier_in_equilibrium_collapses_to_quasi_steady():
    """k = 0, attached flow: DeLaurier's normal force, suction and friction give the thin-airfoil lift and the
    induced-drag polar (e = 1) of the quasi-steady model with Jones' slope."""
    veh = plate(chord=0.2, span=1.2)  # AR 6
    cdf = 0.012
    qs = QuasiSteady(veh, params=QuasiSteadyParams(lift_slope="jones", cd0=cdf, oswald=1.0))
    dl = DeLaurier(veh, params=DeLaurierParams(lift_slope="jones", suction_efficiency=1.0, friction_cd=cdf))
    for alpha_deg in (1.0, 3.0, 5.0):
        p, v = plate_state(6.0, math.radians(alpha_deg))
        x = dl.initial_state(0.0, p, v)
        rd = dl.evaluate(0.0, p, v, x)
        rq = qs.evaluate(0.0, p, v)
        assert np.abs(rd.xdot).max() < 1e-9
        np.testing.assert_allclose(rd.lift.sum(), rq.lift.sum(), rtol=3e-3)
        np.testing.assert_allclose(rd.drag.sum(), rq.drag.sum(), rtol=2e-2)


# ------------------------------------------------------ harmonic plunging
def _plunge_response(model, k, *, U=5.0, chord=0.2, dh=0.01, n_samples=64, slowest_rate=0.0455):
    """First-harmonic complex amplitudes of (alpha, cl, normal force) per unit (hdot/U) amplitude."""
    omega = 2.0 * U * k / chord
    T = 2 * math.pi / omega
    p = np.zeros(7)
    p[3] = 1.0

    def vel(t):
        v = np.zeros(6)
        v[0] = U
        v[2] = dh * U * math.cos(omega * t)  # plunging down at hdot = dh U cos(wt)
        return v

    def rhs(t, x):
        return model.generalized_force(t, p, vel(t), x)[1]

    # lag time constants are c/(2U b); integrate long enough to forget the start
    t_settle = max(12 * chord / (2 * U * slowest_rate), T)
    n_cyc = math.ceil(t_settle / T)
    x0 = model.initial_state(0.0, p, vel(0.0))
    t_eval = n_cyc * T + np.arange(n_samples) * T / n_samples
    sol = solve_ivp(rhs, (0.0, t_eval[-1]), x0, method="LSODA", rtol=1e-9, atol=1e-12, t_eval=t_eval)
    assert sol.success
    e = np.exp(-1j * omega * t_eval) * 2.0 / n_samples
    A = np.zeros(3, dtype=complex)
    for k_, t in enumerate(t_eval):
        r = model.evaluate(t, p, vel(t), sol.y[:, k_])
        A += e[k_] * np.array([r.alpha[0], r.cl[0], -r.total_force_0[2]])
    return A / dh  # input hdot/U = dh cos(wt) has complex amplitude dh


@pytest.mark.parametrize("k", [0.01, 0.3, 0.86])
def test_wagner_plunge_reproduces_lift_deficiency(k):
    veh = plate(chord=0.2, span=1.0)
    m = Wagner(veh, params=WagnerParams(lift_slope="thin_airfoil", cd0=0.0), n_strips=1)
    A = _plunge_response(m, k)
    C_model = A[1] / (2 * math.pi)
    # exact response of the Jones approximation, and Theodorsen's function itself
    np.testing.assert_allclose(C_model, wagner_jones_transfer(k), atol=2e-3)
    C_th = complex(theodorsen(k))
    assert abs(abs(C_model) - abs(C_th)) < 0.015
    assert abs(math.degrees(np.angle(C_model) - np.angle(C_th))) < 2.0
    # the quoted magnitudes |C(0.3)| ~ 0.69 and |C(0.86)| ~ 0.56 (Jones' approximation: 0.698, 0.549)
    expected = {0.01: 0.99, 0.3: 0.69, 0.86: 0.56}[k]
    assert abs(abs(C_model) - expected) < 0.015


def test_quasi_steady_plunge_has_no_lag():
    veh = plate(chord=0.2, span=1.0)
    m = QuasiSteady(veh, params=QuasiSteadyParams(lift_slope="thin_airfoil", cd0=0.0), n_strips=1)
    A = _plunge_response(m, 0.86)
    np.testing.assert_allclose(A[1] / (2 * math.pi), 1.0, atol=2e-3)


@pytest.mark.parametrize("k", [0.01, 0.3, 0.86])
def test_delaurier_plunge_jones_modified_theodorsen_and_added_mass(k):
    """DeLaurier's lag state reproduces F'(k) + iG'(k) exactly; the normal force adds the apparent mass."""
    chord, span, U = 0.2, 1.2, 5.0
    veh = plate(chord=chord, span=span)
    tau = 1e-3
    m = DeLaurier(veh, params=DeLaurierParams(lift_slope="jones", added_mass_time_constant=tau,
                                              suction_efficiency=0.0, friction_cd=0.0), n_strips=1)
    AR = span / chord
    A = _plunge_response(m, k, slowest_rate=jones_coefficients(AR)[1])
    Cp = complex(jones_modified_theodorsen(k, AR))
    np.testing.assert_allclose(A[0], Cp, atol=2e-3)
    omega = 2 * U * k / chord
    a = 2 * math.pi * AR / (2 + AR)
    S = chord * span
    circ = 0.5 * RHO * U * U * S * a * Cp
    added = RHO * math.pi * chord * chord / 4 * span * (1j * omega * U) / (1 + 1j * omega * tau)
    np.testing.assert_allclose(A[2], circ + added, rtol=5e-3)
    if k == 0.01:
        assert abs(A[0] - 1.0) < 0.02  # the k -> 0 limit
    C1, C2 = jones_coefficients(AR)
    assert 0 < C1 < 0.5 and C2 > 0.181
