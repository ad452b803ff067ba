"""The polynomial transcendentals of the vectorised quasi-steady strip loop, against NumPy over their whole domains,
and that loop against the scalar loop over the C library's functions."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from numba import njit
from scipy.special import expit

from ornithopter.aero import QuasiSteady, QuasiSteadyParams
from ornithopter.aero._kernel import H_FAST, N_DETAIL, aero_kernel
from ornithopter.aero.coefficients import (EXP_BOUND, SINCOS_BOUND, exp_abs, fast_atan2, fast_sincos,
                                           logistic_parts)
from ornithopter.vehicle import slow_hawk

#: The stated bound of every approximation (relative error).
BOUND = 1e-13


def _loops(fastmath):
    """Array loops over the approximations, compiled as the strip loop is (with FMA contraction) or without."""
    jit = njit(error_model="numpy", fastmath={"contract"} if fastmath else False)

    @jit
    def atan2(y, x):
        out = np.empty(y.size)
        for i in range(y.size):
            out[i] = fast_atan2(y[i], x[i])
        return out

    @jit
    def exp(x):
        out = np.empty(x.size)
        for i in range(x.size):
            out[i] = exp_abs(x[i])
        return out

    @jit
    def logistic(x):
        out = np.empty(x.size)
        for i in range(x.size):
            n, d = logistic_parts(x[i])
            out[i] = n / d
        return out

    @jit
    def sincos(x):
        s = np.empty(x.size)
        c = np.empty(x.size)
        for i in range(x.size):
            s[i], c[i] = fast_sincos(x[i])
        return s, c

    return atan2, exp, logistic, sincos


LOOPS = {False: _loops(False), True: _loops(True)}
RNG = np.random.default_rng(20261220)


def _rel(got, ref):
    ref = np.asarray(ref)
    nz = ref != 0.0
    assert np.all(got[~nz] == 0.0)
    return np.max(np.abs(got[nz] - ref[nz]) / np.abs(ref[nz]))


@pytest.mark.parametrize("contract", [False, True])
def test_atan2_over_all_angles_and_magnitudes(contract):
    atan2 = LOOPS[contract][0]
    n = 400_000
    angle = RNG.uniform(-np.pi, np.pi, n)
    r = 10.0 ** RNG.uniform(-300, 300, n)
    y, x = r * np.sin(angle), r * np.cos(angle)
    assert _rel(atan2(y, x), np.arctan2(y, x)) <= BOUND
    # independent magnitudes of the two arguments, and the octant boundaries tan(k π/8)
    y, x = RNG.normal(size=n) * 10.0 ** RNG.uniform(-8, 8, n), RNG.normal(size=n) * 10.0 ** RNG.uniform(-8, 8, n)
    assert _rel(atan2(y, x), np.arctan2(y, x)) <= BOUND
    k = np.tan(np.arange(-8, 9) * np.pi / 8)[1:-1]
    edge = np.concatenate([k, np.nextafter(k, np.inf), np.nextafter(k, -np.inf)])
    for sx in (1.0, -1.0):
        assert _rel(atan2(edge, sx * np.ones_like(edge)), np.arctan2(edge, sx)) <= BOUND
        assert _rel(atan2(sx * np.ones_like(edge), edge), np.arctan2(sx, edge)) <= BOUND
    # signed zeros and axes exactly as the C library
    v = np.array([0.0, -0.0, 1.0, -1.0, 1e-310, -1e-310, 1e308])
    yy, xx = (a.ravel() for a in np.meshgrid(v, v))
    np.testing.assert_array_equal(np.signbit(atan2(yy, xx)), np.signbit(np.arctan2(yy, xx)))
    assert _rel(atan2(yy, xx), np.arctan2(yy, xx)) <= BOUND


@pytest.mark.parametrize("contract", [False, True])
def test_exp_over_its_clamped_range(contract):
    exp = LOOPS[contract][1]
    x = np.concatenate([np.linspace(-EXP_BOUND, EXP_BOUND, 1_000_001), RNG.uniform(-1e-6, 1e-6, 1000), [0.0]])
    assert np.max(np.abs(exp(x) / np.exp(np.abs(x)) - 1.0)) <= BOUND
    assert exp(np.array([0.0]))[0] == 1.0
    # beyond the bound the value is that at the bound
    np.testing.assert_array_equal(exp(np.array([41.0, -1e300, np.inf])), exp(np.array([EXP_BOUND] * 3)))


@pytest.mark.parametrize("contract", [False, True])
def test_logistic_relative_within_the_bound_absolute_beyond(contract):
    logistic = LOOPS[contract][2]
    x = np.linspace(-EXP_BOUND, EXP_BOUND, 400_001)
    ref = expit(-x)  # 1/(1 + e^x)
    assert np.max(np.abs(logistic(x) / ref - 1.0)) <= BOUND
    far = np.concatenate([np.linspace(-745.0, -EXP_BOUND, 1001), np.linspace(EXP_BOUND, 745.0, 1001)])
    assert np.max(np.abs(logistic(far) - expit(-far))) <= 4.3e-18
    assert np.all(logistic(np.linspace(-745.0, -EXP_BOUND, 101)) == 1.0)  # 1 to double precision


@pytest.mark.parametrize("contract", [False, True])
def test_sincos_over_its_range(contract):
    sincos = LOOPS[contract][3]
    n = 400_000
    x = np.concatenate([RNG.uniform(-4.0, 4.0, n), RNG.uniform(-SINCOS_BOUND, SINCOS_BOUND, n),
                        10.0 ** RNG.uniform(-300, 0, 1000), [0.0, -0.0, SINCOS_BOUND, -SINCOS_BOUND],
                        np.arange(-20000, 20001) * (np.pi / 2), np.arange(-20000, 20001) * (np.pi / 4),
                        np.arange(1, 1000) * 2.0 ** 20 * (np.pi / 2) / 1000])
    s, c = sincos(x)
    assert _rel(s, np.sin(x)) <= BOUND
    assert _rel(c, np.cos(x)) <= BOUND
    assert np.all(s[x == 0.0] == 0.0) and np.all(c[x == 0.0] == 1.0)  # no twist: the strip axes exactly
    np.testing.assert_allclose(s * s + c * c, 1.0, rtol=0, atol=1e-15)


def _twisted(vehicle, gain):
    """The vehicle with a passive twist gain [s] on its wings."""
    return dataclasses.replace(vehicle, surfaces=tuple(
        dataclasses.replace(s, twist_gain=gain if "wing" in s.name else 0.0) for s in vehicle.surfaces))


def _states(model, n, rng):
    """Flight states from calm cruise to tumbling at high rates (full-circle angles of attack, reversed flow)."""
    tree = model.tree
    for k in range(n):
        q = rng.normal(size=4)
        p = np.concatenate([rng.normal(size=3), q / np.linalg.norm(q), rng.uniform(-1.0, 1.0, tree.nv - 6)])
        scale = [5.0, 5.0, 5.0, 3.0, 3.0, 3.0] + [30.0] * (tree.nv - 6)
        v = rng.normal(size=tree.nv) * scale
        v[0] += 6.0 if k % 2 else -2.0
        yield p, v


@pytest.mark.parametrize("params, wind", [
    (QuasiSteadyParams(), (0.0, 0.0, 0.0)),
    (QuasiSteadyParams(lift_slope="thin_airfoil", stall_angle=0.5, blend_rate=200.0, cm0=-0.02, post_stall_cp=0.4,
                       wing_drag_scale=1.3), (1.5, -0.5, 0.8)),
])
def test_vectorised_loop_agrees_with_the_scalar_loop(params, wind):
    from ornithopter.aero import Environment

    veh = _twisted(slow_hawk(), 0.04)
    model = QuasiSteady(veh, params=params, environment=Environment(wind_i=wind), n_strips=13)
    data = model._data
    assert data[H_FAST] == 1.0
    scalar = data.copy()
    scalar[H_FAST] = 0.0  # the same constants through the scalar loop and the C library's functions
    w = np.ascontiguousarray(np.reshape(wind, (1, 3)), dtype=float)
    x = np.zeros(0)
    d = np.zeros((1, N_DETAIL))
    rng = np.random.default_rng(7)
    for p, v in _states(model, 60, rng):
        fast = aero_kernel(data, p, v, x, w, False, d)
        ref = aero_kernel(scalar, p, v, x, w, False, d)
        np.testing.assert_allclose(fast, ref, rtol=0, atol=1e-13 * np.max(np.abs(ref)))
        # the inspection path (per-strip outputs) takes the scalar loop: its force is the reference's
        np.testing.assert_array_equal(model.evaluate(0.0, p, v).Q, ref)
        np.testing.assert_allclose(model.generalized_force(0.0, p, v)[0], ref, rtol=0,
                                   atol=1e-13 * np.max(np.abs(ref)))


def test_vortex_lift_and_huge_twist_angles_take_the_scalar_loop():
    veh = slow_hawk()
    assert QuasiSteady(veh, params=QuasiSteadyParams(vortex_lift=math.pi))._data[H_FAST] == 0.0
    veh = _twisted(veh, 0.05)
    model = QuasiSteady(veh, n_strips=5)
    scalar = model._data.copy()
    scalar[H_FAST] = 0.0
    p = np.concatenate([[0, 0, 0, 1, 0, 0, 0], np.zeros(model.tree.nv - 6)])
    v = np.zeros(model.tree.nv)
    v[0] = 5.0
    v[6:] = 1e9  # twist angles beyond the range of the polynomial sine and cosine
    w = np.zeros((1, 3))
    d = np.zeros((1, N_DETAIL))
    np.testing.assert_array_equal(aero_kernel(model._data, p, v, np.zeros(0), w, False, d),
                                  aero_kernel(scalar, p, v, np.zeros(0), w, False, d))


@pytest.mark.parametrize("n_strips, wind", [(7, (0.0, 0.0, 0.0)), (13, (1.5, -0.5, 0.8)), (20, (-2.0, 0.3, 1.1))])
def test_force_kernel_reads_the_packed_wind_and_equals_the_vectorised_inspection_call(n_strips, wind):
    """The force kernel passes no wind row (the loop reads the packed constant wind): bit for bit the result of
    the same loop given that wind as a (1, 3) row, for segment lengths with and without a remainder of 4."""
    from ornithopter.aero import Environment
    from ornithopter.aero._kernel import kernels
    from ornithopter.dynamics.recursive import NWORK, forward_kinematics
    from ornithopter.layout import P_THETA

    veh = _twisted(slow_hawk(), 0.04)
    model = QuasiSteady(veh, environment=Environment(wind_i=wind), n_strips=n_strips)
    data = model._data
    assert data[H_FAST] == 1.0
    force, _, inspect = kernels(model._kind)
    w = np.ascontiguousarray(np.reshape(wind, (1, 3)), dtype=float)
    x = np.zeros(0)
    d = np.zeros((1, N_DETAIL))
    nb = int(model._parent.shape[0])
    parent = np.ascontiguousarray(model._parent, dtype=np.int64)
    for p, v in _states(model, 20, np.random.default_rng(11)):
        ref = inspect(data, p, v, x, w, False, d)
        W = np.empty((nb, NWORK))
        forward_kinematics(parent, np.ascontiguousarray(model._tree_f), p[P_THETA:], v, W)
        Q = np.zeros(v.size)
        force(0.0, p, v, x, data, W, Q, np.zeros(0))
        np.testing.assert_array_equal(Q, ref[:v.size])
        # and a wind row of zeros is calm air, not the packed wind
        calm = inspect(data, p, v, x, np.zeros((1, 3)), False, d)
        if any(wind):
            assert not np.array_equal(calm, ref)


def test_matrix_view_is_the_reshape():
    from ornithopter.aero._kernel import _matrix

    @njit
    def views(a, o, r, c):
        m = _matrix(a, o, r, c)
        m[0, 0] += 0.0  # a writable view of the same memory
        return m, a[o:o + r * c].reshape((r, c))

    a = np.arange(40.0)
    for o, r, c in [(0, 1, 1), (3, 4, 5), (10, 6, 5), (0, 0, 3)]:
        m, ref = views(a, o, r, c)
        assert m.shape == ref.shape and m.flags.c_contiguous
        np.testing.assert_array_equal(m, ref)
        if r:
            assert m.strides == ref.strides and np.shares_memory(m, a)


def test_vectorised_loop_with_a_scratch_table_beyond_the_stack_buffer():
    """Many strips: the loop's scratch table is allocated instead of kept on the stack; the same loads as the
    scalar loop to rounding, as with few strips."""
    from ornithopter.aero._kernel import N_PASS, STACK_SCRATCH

    veh = _twisted(slow_hawk(), 0.04)
    model = QuasiSteady(veh, n_strips=70)
    ns = model.strips.n
    assert (model.tree.nb + N_PASS) * ns > STACK_SCRATCH
    data = model._data
    assert data[H_FAST] == 1.0
    scalar = data.copy()
    scalar[H_FAST] = 0.0
    w = np.zeros((1, 3))
    x = np.zeros(0)
    d = np.zeros((1, N_DETAIL))
    for p, v in _states(model, 10, np.random.default_rng(12)):
        ref = aero_kernel(scalar, p, v, x, w, False, d)
        np.testing.assert_allclose(aero_kernel(data, p, v, x, w, False, d), ref, rtol=0,
                                   atol=1e-13 * np.max(np.abs(ref)))
