"""The state layout: named slices of p, v, y and the analyses' reduced charts, against the slicing they replace."""

from __future__ import annotations

import numpy as np
import pytest

from ornithopter import layout as L
from ornithopter.errors import InputError
from ornithopter.rotations import euler_from_quat, quat_from_euler

PAPER_JOINTS = ("theta11", "theta12", "theta13", "theta23")


def _random_state(rng, n, n_lag=0):
    p = rng.normal(size=7 + n)
    p[3:7] = quat_from_euler(*rng.uniform(-1.2, 1.2, 3))
    v = rng.normal(size=6 + n)
    return p, v, rng.normal(size=n_lag)


# ------------------------------------------------------------------ the old code, verbatim in its slicing
def _old_orbit_state(p, v, xf, joints, lag):
    base = [v[0], v[2], v[4], euler_from_quat(p[3:7])[1]]
    out = np.concatenate([base, p[7:], v[6:]]) if joints else np.array(base)
    return np.concatenate([out, xf]) if lag else out


def _old_floquet(p0, v0, xf0, joints):
    n = p0.size - 7
    nb = 8 + (2 * n if joints else 0)
    yaw = euler_from_quat(p0[3:7])[0]

    def to_vec(p, v, xf=None):
        e = euler_from_quat(p[3:7])
        s = list(v[:6]) + [e[2], e[1]]
        if joints:
            s += list(p[7:]) + list(v[6:])
        if xf0 is not None:
            s += list(xf)
        return np.array(s)

    def from_vec(x):
        p, v = p0.copy(), v0.copy()
        v[:6] = x[:6]
        p[3:7] = quat_from_euler(yaw, x[7], x[6])
        if joints:
            p[7:] = x[8:8 + n]
            v[6:] = x[8 + n:8 + 2 * n]
        return (p, v) if xf0 is None else (p, v, x[nb:])

    return to_vec, from_vec


def _old_flight_y(x, n):
    p = np.empty(7 + n)
    p[0] = 0.0
    p[1] = 0.0
    p[2] = -x[9 + 2 * n]
    p[3:7] = quat_from_euler(x[8 + 2 * n], x[7], x[6])
    p[7:] = x[8:8 + n]
    v = np.concatenate([x[:6], x[8 + n:8 + 2 * n]])
    return p, v


def _old_ic_of(p, v, names):
    _, pitch, _ = euler_from_quat(p[3:7])
    vals = {"u": v[0], "w": v[2], "q": v[4], "pitch": pitch, "z": p[2]}
    return np.array([vals[n] for n in names])


def _old_set_ic(p, v, ic, names):
    p, v = p.copy(), v.copy()
    yaw, pitch, roll = euler_from_quat(p[3:7])
    for n, x in zip(names, ic):
        if n == "u":
            v[0] = x
        elif n == "w":
            v[2] = x
        elif n == "q":
            v[4] = x
        elif n == "pitch":
            pitch = x
        elif n == "z":
            p[2] = x
    p[3:7] = quat_from_euler(yaw, pitch, roll)
    return p, v


# ------------------------------------------------------------------ the full state
@pytest.mark.parametrize("n, nf, nl", [(4, 0, 0), (4, 6, 0), (0, 0, 0), (1, 3, 0), (7, 2, 0), (4, 0, 40), (2, 3, 5)])
def test_layout_slices_match_the_simulator_packing(n, nf, nl):
    lay = L.StateLayout(n, n_force=nf, n_law=nl)
    assert (lay.nq, lay.nv, lay.n_states) == (7 + n, 6 + n, 13 + 2 * n + nf + nl + 2)
    rng = np.random.default_rng(n + 10 * nf + 100 * nl)
    p, v, xf = _random_state(rng, n, nf)
    xc = rng.normal(size=nl)
    work = rng.normal(size=2)
    y = lay.pack(p, v, xf, work, xc=xc)
    # Simulator.pack / unpack: y = [p, v, x_f, x_c, W_joint, W_ext]
    np.testing.assert_array_equal(y, np.concatenate([p, v, xf, xc, work]))
    ps, vs, xs, cs, ws = lay.split(y)
    np.testing.assert_array_equal(ps, p)
    np.testing.assert_array_equal(vs, v)
    np.testing.assert_array_equal(xs, xf)
    np.testing.assert_array_equal(cs, xc)
    np.testing.assert_array_equal(ws, work)
    assert y[lay.work_joint] == work[0] and y[lay.work_external] == work[1]
    np.testing.assert_array_equal(p[lay.r], p[:3])
    np.testing.assert_array_equal(p[lay.eta], p[3:7])
    np.testing.assert_array_equal(p[lay.theta], p[7:])
    np.testing.assert_array_equal(v[lay.v_b], v[:3])
    np.testing.assert_array_equal(v[lay.w_b], v[3:6])
    np.testing.assert_array_equal(v[lay.theta_dot], v[6:])
    np.testing.assert_array_equal(v[lay.twist], v[:6])
    # the open-ended module slices agree with the bounded ones on p and v
    np.testing.assert_array_equal(p[L.THETA], p[lay.theta])
    np.testing.assert_array_equal(v[L.THETA_DOT], v[lay.theta_dot])
    np.testing.assert_array_equal(p[L.ETA], p[lay.eta])
    # stacks of states split along the last axis
    Y = np.stack([y, 2 * y])
    assert lay.split(Y)[1].shape == (2, 6 + n)
    np.testing.assert_array_equal(lay.split(Y)[2][1], 2 * xf)


def test_layout_refuses_a_wrong_state_and_bad_counts():
    lay = L.StateLayout(4)
    with pytest.raises(InputError, match="23 states"):
        lay.split(np.zeros(22))
    with pytest.raises(InputError, match="n_force"):
        L.StateLayout(4, n_force=-1)
    with pytest.raises(InputError, match="n_law"):
        L.StateLayout(4, n_law=1.5)
    with pytest.raises(InputError, match="n_joints"):
        L.StateLayout(-2)


def test_integer_constants_are_the_slices_offsets():
    lay = L.StateLayout(3)
    assert (L.P_ETA, L.P_THETA, L.V_THETA) == (lay.eta.start, lay.theta.start, lay.theta_dot.start)
    assert (L.P_Z, L.V_U, L.V_W, L.V_Q) == (2, 0, 2, 4)
    assert all(isinstance(k, int) for k in (L.P_ETA, L.P_THETA, L.V_THETA, L.X_THETA, L.X_ROLL, L.X_PITCH))


# ------------------------------------------------------------------ charts
@pytest.mark.parametrize("joints", [PAPER_JOINTS, ("a",), (), 6])
def test_flight_chart_names_and_round_trip(joints):
    chart = L.FlightChart(joints)
    n = chart.n
    assert chart.size == len(chart.names) == 2 * n + 10
    assert chart.names[:8] == ("u", "v", "w", "p", "q", "r", "roll", "pitch")
    assert chart.names[-2:] == ("yaw", "altitude")
    if joints == PAPER_JOINTS:
        assert chart.names[8:16] == PAPER_JOINTS + tuple(f"{j}_rate" for j in PAPER_JOINTS)
        assert chart.names[chart.theta_dot][0] == "theta11_rate"
    rng = np.random.default_rng(n)
    for _ in range(5):
        p, v, _ = _random_state(rng, n)
        p[:2] = 0.0
        x = chart.from_full(p, v)
        # the compiled autopilot's flight state is the same chart
        from ornithopter.control.autopilot import flight_state

        np.testing.assert_allclose(x, flight_state(p, v), atol=1e-12)
        assert x[chart.altitude] == -p[2]
        np.testing.assert_allclose(x[chart.yaw], euler_from_quat(p[3:7])[0])
        p2, v2 = chart.to_full(x)
        po, vo = _old_flight_y(x, n)
        np.testing.assert_array_equal(p2, po)
        np.testing.assert_array_equal(v2, vo)
        np.testing.assert_allclose(p2, p, atol=1e-12)
        np.testing.assert_array_equal(v2, v)


@pytest.mark.parametrize("n, joints, n_lag", [(4, True, 0), (4, False, 0), (4, True, 6), (4, False, 3), (2, True, 1),
                                               (0, True, 0)])
def test_floquet_chart_agrees_with_the_old_to_vec_from_vec(n, joints, n_lag):
    rng = np.random.default_rng(7 * n + n_lag)
    p0, v0, xf0 = _random_state(rng, n, n_lag)
    xf0 = xf0 if n_lag else None
    chart = L.FloquetChart(PAPER_JOINTS[:n] if n <= 4 else n, joints=joints, n_lag=n_lag)
    old_to, old_from = _old_floquet(p0, v0, xf0, joints)
    assert chart.size == len(chart.names) == 8 + (2 * n if joints else 0) + n_lag
    for _ in range(4):
        p, v, xf = _random_state(rng, n, n_lag)
        xf = xf if n_lag else None
        x = chart.from_full(p, v, xf)
        np.testing.assert_array_equal(x, old_to(p, v, xf))
        dx = rng.normal(scale=0.1, size=x.size)
        new = chart.to_full(x + dx, p0, v0)
        old = old_from(x + dx)
        for a, b in zip(new, old):
            np.testing.assert_array_equal(a, b)
        if n_lag == 0:
            assert new[2] is None
    # round trip from the chart's own coordinates
    x0 = chart.from_full(p0, v0, xf0)
    np.testing.assert_allclose(chart.from_full(*chart.to_full(x0, p0, v0)), x0, atol=1e-12)


def test_floquet_chart_names_are_the_trims():
    from ornithopter.trim import FLOQUET_STATES

    chart = L.StateLayout(PAPER_JOINTS, n_force=2).floquet_chart(lag=True)
    assert chart.names == FLOQUET_STATES + PAPER_JOINTS + tuple(f"{j}_rate" for j in PAPER_JOINTS) + ("lag_0", "lag_1")
    assert L.FloquetChart(PAPER_JOINTS, joints=False, n_lag=1).names == FLOQUET_STATES + ("lag_0",)
    assert chart.names[chart.lag] == ("lag_0", "lag_1")


@pytest.mark.parametrize("n, joints, n_lag", [(4, False, 0), (4, True, 0), (4, True, 6), (4, False, 2), (1, True, 0),
                                               (5, True, 3)])
def test_orbit_chart_agrees_with_the_old_shooting_state(n, joints, n_lag):
    rng = np.random.default_rng(3 * n + n_lag + joints)
    chart = L.OrbitChart(n, joints=joints, n_lag=n_lag)
    assert chart.size == len(chart.names) == 4 + (2 * n if joints else 0) + n_lag
    assert chart.names[:4] == ("u", "w", "q", "pitch")
    for _ in range(4):
        p, v, xf = _random_state(rng, n, n_lag)
        x = chart.from_full(p, v, xf if n_lag else None)
        np.testing.assert_array_equal(x, _old_orbit_state(p, v, xf, joints, n_lag > 0))
    # to_full on a wings-level reference is the state the trim builds from its unknowns (orbit_state)
    p_ref = np.zeros(7 + n)
    p_ref[2] = -30.0
    p_ref[3:7] = quat_from_euler(0.0, 0.1, 0.0)
    p_ref[7:] = rng.normal(size=n)
    v_ref = np.zeros(6 + n)
    v_ref[6:] = rng.normal(size=n)
    x = rng.normal(scale=0.3, size=chart.size)
    p, v, xf = chart.to_full(x, p_ref, v_ref)
    expect_p = p_ref.copy()
    expect_p[3:7] = quat_from_euler(0.0, x[3], 0.0)
    expect_v = v_ref.copy()
    expect_v[[0, 2, 4]] = x[:3]
    if joints:
        expect_p[7:] = x[4:4 + n]
        expect_v[6:] = x[4 + n:4 + 2 * n]
    np.testing.assert_allclose(p, expect_p, atol=1e-15)
    np.testing.assert_array_equal(v, expect_v)
    if n_lag:
        np.testing.assert_array_equal(xf, x[-n_lag:])
    else:
        assert xf is None
    np.testing.assert_allclose(chart.from_full(p, v, xf), x, atol=1e-12)


@pytest.mark.parametrize("names", [("u", "w", "q", "pitch", "z"), ("u", "w", "q", "pitch"), ("z", "q"), ("pitch",)])
def test_initial_condition_chart_agrees_with_the_old_ic_helpers(names):
    chart = L.InitialConditionChart(names)
    rng = np.random.default_rng(len(names))
    for _ in range(4):
        p, v, _ = _random_state(rng, 4)
        np.testing.assert_array_equal(chart.from_full(p, v), _old_ic_of(p, v, names))
        x = rng.normal(scale=0.2, size=len(names))
        for a, b in zip(chart.to_full(x, p, v), _old_set_ic(p, v, x, names)):
            np.testing.assert_array_equal(a, b)
        np.testing.assert_allclose(chart.from_full(*chart.to_full(x, p, v)), x, atol=1e-12)


def test_initial_condition_chart_refuses_unknown_names():
    with pytest.raises(InputError, match=r"initial_states.*'v'.*must be one of"):
        L.InitialConditionChart(("u", "v"))


def test_layout_charts_carry_its_joint_names_and_lag_count():
    lay = L.StateLayout(PAPER_JOINTS, n_force=3)
    assert lay.flight_chart().names[8] == "theta11"
    assert lay.orbit_chart(joints=True, lag=True).size == 4 + 8 + 3
    assert lay.orbit_chart().size == 4
    assert lay.floquet_chart(joints=False).size == 8
    assert L.StateLayout(2).joint_names == ("joint_0", "joint_1")
    assert L.StateLayout(2) == L.StateLayout(("joint_0", "joint_1")) != L.StateLayout(2, n_force=1)
    assert L.StateLayout(2, n_force=1) != L.StateLayout(2, n_law=1)
