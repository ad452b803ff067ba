"""Simulator: tracking, symmetry, power balance, momentum conservation, events and results.

The flight tests use one trimmed second of the paper's case (``paper_run`` in
conftest.py); the others use short runs without aerodynamics.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import cumulative_trapezoid

from ornithopter.control import (
    ComputedTorque,
    JointReference,
    PartialFeedbackLinearization,
    PrescribedMotion,
    flapping_reference,
)
from ornithopter.dynamics import Model
from ornithopter.rotations import quat_to_matrix
from ornithopter.sim import Envelope, SimResult, Simulator, level_flight_state
from ornithopter.vehicle import slow_hawk

HOLD = {"theta13": -0.3491, "theta23": 0.0}


def _on_reference(ref, p, v, t0=0.0):
    p, v = p.copy(), v.copy()
    th, thd, _ = ref(t0)
    p[7:], v[6:] = th, thd
    return p, v


def _wing_columns(res):
    return [res.joint_names.index(j) for j in ("theta11", "theta12")]


# ---------------------------------------------------------------- right-hand side


@pytest.mark.parametrize("law", [ComputedTorque(), PartialFeedbackLinearization(), PrescribedMotion()],
                         ids=lambda x: type(x).__name__)
def test_compiled_rhs_equals_python_evaluation(paper_setup, paper_trim, law):
    """The fused kernel and the step-by-step Python path compute the same ẏ (with aerodynamics)."""
    st = paper_setup
    sim = Simulator(st.model, st.reference, law, forces=st.aero)
    assert sim.compiled
    rng = np.random.default_rng(3)
    y0 = sim.initial_state(paper_trim.p0, paper_trim.v0)
    for t in (0.0, 0.037, 0.151):
        y = y0.copy()
        y[: sim.nq + sim.nv] += rng.normal(scale=1e-2, size=sim.nq + sim.nv)
        fast = sim.rhs(t, y)
        slow = sim.evaluate(t, y)["ydot"]
        np.testing.assert_allclose(fast, slow, rtol=1e-10, atol=1e-10 * np.abs(slow).max())


def test_user_function_reference_runs_like_the_sinusoid():
    """A reference given as a user function (Python path) flies the same trajectory as the compiled sinusoid."""
    veh = slow_hawk()
    model = Model(veh)
    sine = flapping_reference(veh, hold=HOLD)
    st = veh.stroke
    w = 2 * np.pi * st.frequency

    def stroke(t):
        return st.amplitude * np.sin(w * t), st.amplitude * w * np.cos(w * t), -st.amplitude * w * w * np.sin(w * t)

    bias = np.array([st.bias, st.bias, HOLD["theta13"], 0.0])
    user = JointReference(np.zeros(4), np.full(4, st.frequency), bias, np.zeros(4), functions={0: stroke, 1: stroke})
    p0, v0 = level_flight_state(model, airspeed=5.0, pitch=0.1, altitude=50.0)
    out = []
    for ref in (sine, user):
        sim = Simulator(model, ref, PartialFeedbackLinearization())
        assert sim.compiled == (ref is not user)
        p, v = _on_reference(ref, p0, v0)
        out.append(sim.run(sim.initial_state(p, v), (0.0, 0.1), output_dt=0.01, envelope=None))
    a, b = out
    assert a.completed and b.completed
    np.testing.assert_allclose(a.p, b.p, atol=1e-8)
    np.testing.assert_allclose(a.v, b.v, atol=1e-7)
    np.testing.assert_allclose(a.joint_torques, b.joint_torques, rtol=1e-6, atol=1e-6)


def test_simulator_rejects_mismatched_reference_and_bad_method():
    model = Model(slow_hawk())
    with pytest.raises(ValueError, match="joints"):
        Simulator(model, JointReference.constant([0.0, 0.0]), ComputedTorque())
    sim = Simulator(model, JointReference.constant(np.zeros(4)), PrescribedMotion())
    p0, v0 = level_flight_state(model, airspeed=5.0)
    with pytest.raises(ValueError, match="method"):
        sim.run(sim.initial_state(p0, v0), (0.0, 0.01), method="Euler")


# ---------------------------------------------------------------- tracking (paper case)


@pytest.fixture(scope="module")
def computed_torque_run(paper_scenario, paper_setup, paper_trim):
    """One second of the trimmed paper case flown by the paper's law (13), computed torque, default gains."""
    st, sc = paper_setup, paper_scenario
    sim = Simulator(st.model, st.reference, ComputedTorque(), forces=st.aero)
    p, v = _on_reference(st.reference, paper_trim.p0, paper_trim.v0)
    return sim.run(sim.initial_state(p, v), (0.0, 1.0), rtol=sc.rtol, atol=sc.atol, method="LSODA",
                   output_dt=5e-4, envelope=st.envelope())


def test_paper_law_tracks_the_wing_stroke(computed_torque_run):
    """Computed torque with default gains: |θ − θ_d| < 1e-4 rad, |θ̇ − θ̇_d| < 1e-2 rad/s on the wings."""
    res = computed_torque_run
    assert res.completed and res.t[-1] == pytest.approx(1.0)
    iw = _wing_columns(res)
    late = res.t >= 0.005  # the run starts on the reference; the coupling error builds up within ~2 ms
    err = np.abs(res.tracking_error[late][:, iw]).max()
    rate_err = np.abs(res.rate_tracking_error[late][:, iw]).max()
    assert err < 1e-4, err
    assert rate_err < 1e-2, rate_err
    # the law is the approximate one: the base coupling leaves a real, non-zero error
    assert err > 1e-7


def test_partial_feedback_linearization_tracks_to_integrator_tolerance(paper_scenario, paper_run):
    """The paper scenario's law (exact partial feedback linearization) tracks to integrator accuracy."""
    assert paper_scenario.law == "partial_feedback_linearization"
    res = paper_run
    assert res.completed
    assert np.abs(res.tracking_error).max() < 1e-7
    assert np.abs(res.rate_tracking_error).max() < 1e-6


def test_prescribed_motion_is_exact_and_flies_like_pfl(paper_scenario, paper_setup, paper_trim, paper_run):
    st, sc = paper_setup, paper_scenario
    sim = Simulator(st.model, st.reference, PrescribedMotion(), forces=st.aero)
    pm = sim.run(sim.initial_state(paper_trim.p0, paper_trim.v0), (0.0, 0.5), rtol=sc.rtol, atol=sc.atol,
                 method="DOP853", output_dt=1e-3, envelope=st.envelope())
    assert pm.completed
    assert np.abs(pm.tracking_error).max() == 0.0
    assert np.abs(pm.rate_tracking_error).max() == 0.0
    # the same flight and joint torques as the exact tracking law
    pfl = paper_run
    k = np.searchsorted(pfl.t, pm.t)
    np.testing.assert_allclose(pfl.t[k], pm.t, atol=1e-12)
    np.testing.assert_allclose(pfl.p[k, :7], pm.p[:, :7], atol=1e-6)
    np.testing.assert_allclose(pfl.v[k, :6], pm.v[:, :6], atol=1e-5)
    tq = np.abs(pm.joint_torques).max()
    assert tq > 1e-2
    np.testing.assert_allclose(pfl.joint_torques[k], pm.joint_torques, atol=1e-4 * tq)


# ---------------------------------------------------------------- symmetry and power balance (paper case)


def test_symmetric_flight_keeps_lateral_states_zero(paper_run):
    res = paper_run
    eul = res.euler
    lateral = {"v": res.v[:, 1], "p": res.v[:, 3], "r": res.v[:, 5], "roll": eul[:, 2], "yaw": eul[:, 0],
               "y": res.p[:, 1]}
    for name, x in lateral.items():
        assert np.abs(x).max() < 1e-6, (name, np.abs(x).max())
    # while the longitudinal states do move
    assert np.ptp(res.v[:, 4]) > 0.1 and np.ptp(res.v[:, 2]) > 0.01 and np.ptp(res.altitude) > 1e-3


def test_power_balance_with_aerodynamics(paper_run):
    """Δ(T + V) = W_joint + W_ext, the work integrals being quadratures carried in the state."""
    res = paper_run
    dE = res.total_energy - res.total_energy[0]
    W = res.work_joint + res.work_external
    assert np.ptp(res.total_energy) > 0.1
    scale = max(np.abs(res.work_joint).max(), np.abs(res.work_external).max())
    assert scale > 1.0
    assert np.abs(dE - W).max() < 1e-6 * np.ptp(res.total_energy)
    assert np.abs(dE - W).max() < 1e-6 * scale


def test_work_integrals_match_trapezoids_of_power(paper_run):
    """W_ext and W_joint agree with independent trapezoids of Q·v and τ·v on the fine output grid."""
    res = paper_run
    p_ext = np.einsum("ni,ni->n", res.Q, res.v)
    p_joint = res.joint_power.sum(axis=1)
    np.testing.assert_allclose(p_joint, np.einsum("ni,ni->n", res.tau, res.v), rtol=1e-12, atol=1e-12)
    for power, work in ((p_ext, res.work_external), (p_joint, res.work_joint)):
        trap = cumulative_trapezoid(power, res.t, initial=0.0)
        assert np.abs(work).max() > 1.0
        assert np.abs(trap - work).max() < 2e-6 * np.abs(work).max()


# ---------------------------------------------------------------- momentum conservation


@pytest.mark.parametrize("law", [PrescribedMotion(), PartialFeedbackLinearization()], ids=lambda x: type(x).__name__)
@pytest.mark.parametrize("v_com", [(0.0, 0.0, 0.0), (4.0, 0.0, -0.5)], ids=["hover", "drift"])
def test_flapping_without_aero_or_gravity_conserves_momentum(law, v_com):
    """No external force: the vehicle CoM moves uniformly while the fuselage oscillates."""
    veh = slow_hawk()
    model = Model(veh, gravity=0.0)
    ref = flapping_reference(veh, hold=HOLD)
    sim = Simulator(model, ref, law)
    p0, v0 = level_flight_state(model, airspeed=0.0, pitch=0.1, altitude=50.0)
    p0, v0 = _on_reference(ref, p0, v0)
    M = model.mass_matrix(p0)
    m = M[0, 0]
    v_com = np.asarray(v_com)
    v0[:3] = (m * quat_to_matrix(p0[3:7]).T @ v_com - M[:3, 3:] @ v0[3:]) / m
    np.testing.assert_allclose(model.linear_momentum(p0, v0) / m, v_com, atol=1e-14)
    res = sim.run(sim.initial_state(p0, v0), (0.0, 1.0), output_dt=0.01, envelope=None)
    assert res.completed
    com = np.array([model.center_of_mass(p) for p in res.p])
    vel = np.array([model.linear_momentum(p, v) for p, v in zip(res.p, res.v)]) / m
    L = np.array([model.angular_momentum(p, v) for p, v in zip(res.p, res.v)])
    np.testing.assert_allclose(vel, np.broadcast_to(v_com, vel.shape), atol=1e-9)
    np.testing.assert_allclose(com, com[0] + np.outer(res.t, v_com), atol=1e-9)
    assert np.abs(L - L[0]).max() < 1e-8
    # nothing external does work: the kinetic energy changes by the joint work only
    assert np.all(res.work_external == 0.0)
    np.testing.assert_allclose(res.kinetic_energy - res.kinetic_energy[0], res.work_joint, atol=1e-8)
    # the fuselage itself heaves and pitches with the stroke
    body = res.position - np.outer(res.t, v_com)
    assert np.ptp(body[:, 2]) > 0.01
    assert np.ptp(res.euler[:, 1]) > 0.01
    assert np.ptp(res.theta[:, 0]) > 1.0


# ---------------------------------------------------------------- events


def test_ground_contact_stops_the_run_at_zero_altitude():
    veh = slow_hawk()
    model = Model(veh)
    ref = flapping_reference(veh, hold=HOLD)
    sim = Simulator(model, ref, PrescribedMotion())
    p0, v0 = level_flight_state(model, airspeed=2.0, pitch=0.0, altitude=0.3)
    res = sim.run(sim.initial_state(p0, v0), (0.0, 2.0), output_dt=0.01)
    assert res.status == "ground_contact" and not res.completed
    assert "ground" in res.reason
    assert abs(res.altitude[-1]) < 1e-9
    assert np.all(res.altitude[:-1] > 0)
    assert 0.1 < res.t[-1] < 0.6
    np.testing.assert_allclose(np.diff(res.t[:-1]), 0.01, rtol=1e-9)
    # with no aerodynamics the vehicle CoM falls freely: z = z0 + w0 t + g t^2 / 2
    m = model.mass_matrix(res.p[0])[0, 0]
    com = np.array([model.center_of_mass(p) for p in res.p])
    vc = model.linear_momentum(res.p[0], res.v[0]) / m
    pred = com[0] + np.outer(res.t, vc) + np.outer(0.5 * res.t**2, [0.0, 0.0, model.gravity])
    np.testing.assert_allclose(com, pred, atol=1e-8)


def test_envelope_limits_stop_the_run():
    veh = slow_hawk()
    model = Model(veh, gravity=0.0)
    ref = JointReference.constant(np.zeros(4))
    sim = Simulator(model, ref, PrescribedMotion())
    # pitching up at 2.3 rad/s with no forces: Θ = 2.3 t leaves a 0.1 rad pitch envelope at t = 0.1 / 2.3
    p0, v0 = level_flight_state(model, airspeed=5.0, pitch=0.0, altitude=50.0, pitch_rate=2.3)
    res = sim.run(sim.initial_state(p0, v0), (0.0, 1.0), output_dt=0.01, envelope=Envelope(max_pitch=0.1))
    assert res.status == "left_envelope_pitch", res.reason
    assert abs(res.euler[-1, 1]) == pytest.approx(0.1, abs=1e-9)
    assert res.t[-1] == pytest.approx(0.1 / 2.3, rel=1e-8)
    # falling under gravity, the speed passes 6 m/s where |(5, 0, g t)| = 6
    model_g = Model(veh)
    sim = Simulator(model_g, ref, PrescribedMotion())
    p0, v0 = level_flight_state(model_g, airspeed=5.0, altitude=50.0)
    res = sim.run(sim.initial_state(p0, v0), (0.0, 2.0), output_dt=0.01, envelope=Envelope(max_speed=6.0))
    assert res.status == "left_envelope_speed", res.reason
    assert np.linalg.norm(res.velocity_body[-1]) == pytest.approx(6.0, abs=1e-9)
    assert res.t[-1] == pytest.approx(np.sqrt(11.0) / 9.80665, rel=1e-8)
    # rolling at 3 rad/s leaves a 0.5 rad roll envelope
    p0, v0 = level_flight_state(model, airspeed=5.0, altitude=50.0)
    v0[3] = 3.0
    sim = Simulator(model, ref, PrescribedMotion())
    res = sim.run(sim.initial_state(p0, v0), (0.0, 1.0), output_dt=0.01, envelope=Envelope(max_roll=0.5))
    assert res.status == "left_envelope_roll", res.reason
    assert abs(res.euler[-1, 2]) == pytest.approx(0.5, abs=1e-9)
    # no envelope: the pitching run completes
    p0, v0 = level_flight_state(model, airspeed=5.0, pitch=0.0, altitude=50.0, pitch_rate=2.3)
    res = sim.run(sim.initial_state(p0, v0), (0.0, 0.5), output_dt=0.01, envelope=None)
    assert res.completed


def test_envelope_crossing_at_a_step_end_is_not_missed():
    """Θ = 2 t reaches 0.1 rad at t = 0.05 s, exactly where a step of the 0.01 s step limit ends."""
    model = Model(slow_hawk(), gravity=0.0)
    sim = Simulator(model, JointReference.constant(np.zeros(4)), PrescribedMotion())
    p0, v0 = level_flight_state(model, airspeed=5.0, pitch=0.0, altitude=50.0, pitch_rate=2.0)
    res = sim.run(sim.initial_state(p0, v0), (0.0, 0.2), output_dt=0.01, max_step=0.01,
                  envelope=Envelope(max_pitch=0.1))
    assert res.status == "left_envelope_pitch", res.reason
    assert res.t[-1] == pytest.approx(0.05, abs=1e-9)


class _NaNAfter:
    """A force model that returns NaN after a given time."""

    n_states = 0

    def __init__(self, t_bad, nv):
        self.t_bad, self.nv = t_bad, nv

    def initial_state(self, t, p, v):
        return np.zeros(0)

    def generalized_force(self, t, p, v, x=None):
        q = np.zeros(self.nv)
        if t > self.t_bad:
            q[2] = np.nan
        return q, np.zeros(0)


def test_non_finite_state_stops_with_partial_result():
    veh = slow_hawk()
    model = Model(veh)
    ref = flapping_reference(veh, hold=HOLD)
    sim = Simulator(model, ref, PrescribedMotion(), forces=_NaNAfter(0.1, model.nv))
    p0, v0 = level_flight_state(model, airspeed=5.0, altitude=50.0)
    res = sim.run(sim.initial_state(p0, v0), (0.0, 1.0), output_dt=0.01)
    assert res.status == "non_finite"
    assert "non-finite" in res.reason
    assert 0.05 < res.t[-1] <= 0.1 + 1e-12
    assert res.t.size > 5
    assert np.all(np.isfinite(res.p)) and np.all(np.isfinite(res.v))
    assert np.all(np.isfinite(res.joint_torques))


def test_non_finite_derivative_at_the_start_stops_at_once():
    """A derivative that is non-finite from the first evaluation ends the run with the start only."""
    veh = slow_hawk()
    model = Model(veh)
    sim = Simulator(model, flapping_reference(veh, hold=HOLD), PrescribedMotion(), forces=_NaNAfter(-1.0, model.nv))
    p0, v0 = level_flight_state(model, airspeed=5.0, altitude=50.0)
    res = sim.run(sim.initial_state(p0, v0), (0.0, 1.0), output_dt=0.01)
    assert res.status == "non_finite" and "derivative at t = 0 s" in res.reason
    assert res.t.tolist() == [0.0]


# ---------------------------------------------------------------- SimResult


@pytest.fixture(scope="module")
def short_run(paper_setup, paper_trim):
    st = paper_setup
    sim = Simulator(st.model, st.reference, PrescribedMotion(), forces=st.aero)
    return sim.run(sim.initial_state(paper_trim.p0, paper_trim.v0), (0.0, 0.05), output_dt=0.005)


def test_to_pandas_columns_and_index(short_run):
    res = short_run
    df = res.to_pandas()
    assert df.index.name == "t_s"
    np.testing.assert_array_equal(df.index.to_numpy(), res.t)
    assert len(df) == res.t.size == 11
    for col in ("x_m", "y_m", "z_m", "altitude_m", "eta0", "yaw_rad", "pitch_rad", "roll_rad", "u_m_s", "w_m_s",
                "q_rad_s", "az_b_m_s2", "theta11_rad", "theta11_rate_rad_s", "theta11_ref_rad", "theta11_torque_Nm",
                "theta11_power_W", "theta23_torque_Nm", "Q_X", "Q_M", "Q_theta13", "kinetic_energy_J",
                "potential_energy_J", "work_joint_J", "work_external_J"):
        assert col in df.columns, col
    assert not df.columns.duplicated().any()
    np.testing.assert_array_equal(df["altitude_m"], -res.p[:, 2])
    np.testing.assert_array_equal(df["pitch_rad"], res.euler[:, 1])
    np.testing.assert_array_equal(df["theta12_torque_Nm"], res.tau[:, 7])
    np.testing.assert_allclose(df["theta11_power_W"], res.tau[:, 6] * res.v[:, 6], rtol=1e-15)
    # body acceleration: inertial acceleration of the fuselage origin in K_0
    acc = res.vdot[:, :3] + np.cross(res.v[:, 3:6], res.v[:, :3])
    np.testing.assert_allclose(df[["ax_b_m_s2", "ay_b_m_s2", "az_b_m_s2"]].to_numpy(), acc, rtol=1e-14)


def test_save_writes_csv_and_npz_that_load_back(short_run, tmp_path):
    res = short_run
    out = tmp_path / "run"
    out.mkdir()
    paths = res.save(out)
    assert sorted(p.name for p in out.iterdir()) == ["trajectory.csv", "trajectory.npz"]
    assert paths["csv"] == out / "trajectory.csv" and paths["npz"] == out / "trajectory.npz"
    cols = res.columns()
    with open(paths["csv"]) as fh:
        header = fh.readline().strip().split(",")
    assert header == list(cols)
    data = np.loadtxt(paths["csv"], delimiter=",", skiprows=1)
    assert data.shape == (res.t.size, len(cols))
    for j, name in enumerate(header):
        np.testing.assert_allclose(data[:, j], cols[name], rtol=1e-9, atol=1e-300, err_msg=name)
    with np.load(paths["npz"]) as z:
        for name in ("t", "p", "v", "xf", "vdot", "tau", "Q", "theta_ref", "theta_dot_ref", "work_joint",
                     "work_external", "kinetic_energy", "potential_energy"):
            np.testing.assert_array_equal(z[name], getattr(res, name), err_msg=name)
        assert tuple(z["joint_names"]) == res.joint_names
        assert str(z["status"]) == res.status
    # saving again replaces the files, still without leftovers
    res.save(out)
    assert sorted(p.name for p in out.iterdir()) == ["trajectory.csv", "trajectory.npz"]


def test_plot_rejects_unknown_kind(short_run):
    from ornithopter.plots import plot

    with pytest.raises(ValueError, match="kind"):
        plot(short_run, "bode")


def test_result_is_a_simresult(short_run):
    assert isinstance(short_run, SimResult)
    assert short_run.completed
    np.testing.assert_allclose(np.linalg.norm(short_run.quaternion, axis=1), 1.0, atol=1e-14)


def test_a_start_outside_the_envelope_stops_at_once():
    veh = slow_hawk()
    model = Model(veh)
    sim = Simulator(model, flapping_reference(veh, hold=HOLD), PrescribedMotion())
    p0, v0 = level_flight_state(model, airspeed=5.0, altitude=50.0)
    res = sim.run(sim.initial_state(p0, v0), (0.0, 1.0), envelope=Envelope(max_speed=3.0))
    assert res.status == "left_envelope_speed" and "start" in res.reason
    assert res.t.tolist() == [0.0] and not res.completed
