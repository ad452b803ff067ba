"""Sensor models: specific force, gyro, motion capture, the filter and latency, noise, the [sensors] table."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from ornithopter.errors import InputError
from ornithopter.rotations import quat_from_euler, quat_to_matrix
from ornithopter.scenario import Scenario, loads_scenario
from ornithopter.sensors import IMU, MotionCapture, Sensors, specific_force

G = 9.81


def _result(t, *, eta=(1.0, 0.0, 0.0, 0.0), r=(0.0, 0.0, -50.0), v=None, vdot=None):
    """A duck-typed flight of a lone fuselage: t (N,), p (N, 7), v and vdot (N, 6)."""
    t = np.asarray(t, dtype=float)
    n = t.size
    p = np.zeros((n, 7))
    p[:, :3] = r
    p[:, 3:7] = eta
    vv = np.zeros((n, 6)) if v is None else np.broadcast_to(v, (n, 6)).copy()
    vd = np.zeros((n, 6)) if vdot is None else np.broadcast_to(vdot, (n, 6)).copy()
    return SimpleNamespace(t=t, p=p, v=vv, vdot=vd)


def test_a_stationary_imu_reads_g_up():
    # level: -g along body z (z down in NED), whatever the mount point
    rest = _result(np.linspace(0, 0.1, 11))
    for r in ((0.0, 0.0, 0.0), (0.1, -0.05, 0.02)):
        f = specific_force(rest, r, gravity=G)
        np.testing.assert_allclose(f, np.tile([0.0, 0.0, -G], (11, 1)), atol=1e-12)
    # pitched up by 0.3 rad and rolled by 0.2: the reading is R^T (0, 0, -g), still g in magnitude and pointing up
    eta = quat_from_euler(0.4, 0.3, 0.2)
    f = specific_force(_result([0.0], eta=eta), gravity=G)[0]
    np.testing.assert_allclose(f, quat_to_matrix(eta).T @ [0.0, 0.0, -G], atol=1e-12)
    np.testing.assert_allclose(f, [G * math.sin(0.3), -G * math.cos(0.3) * math.sin(0.2),
                                   -G * math.cos(0.3) * math.cos(0.2)], atol=1e-12)


def test_a_body_rotating_at_constant_rate_reads_the_centripetal_acceleration_at_the_mount():
    w = np.array([0.3, -1.2, 2.0])
    r = np.array([0.12, -0.04, 0.03])
    spin = _result(np.linspace(0, 0.2, 21), v=np.r_[0, 0, 0, w])
    f = specific_force(spin, r, gravity=0.0)
    np.testing.assert_allclose(f, np.tile(np.cross(w, np.cross(w, r)), (21, 1)), atol=1e-12)
    # about z only: −Ω² r toward the axis
    f = specific_force(_result([0.0], v=[0, 0, 0, 0, 0, 3.0]), (0.2, 0.0, 0.0), gravity=0.0)[0]
    np.testing.assert_allclose(f, [-9.0 * 0.2, 0.0, 0.0], atol=1e-12)
    # through the whole chain: the gyro reads ω, a mount yawed by 90° swaps the axes (sensor x = body y)
    table = Sensors(imu=IMU(position=tuple(r), orientation=(0.0, 0.0, math.pi / 2), rate=100.0)).measure(
        spin, gravity=0.0)
    fc = np.cross(w, np.cross(w, r))
    np.testing.assert_allclose(table["imu_acc_x_m_s2"], fc[1], atol=1e-12)
    np.testing.assert_allclose(table["imu_acc_y_m_s2"], -fc[0], atol=1e-12)
    np.testing.assert_allclose(table["imu_gyro_p_rad_s"], w[1], atol=1e-12)
    np.testing.assert_allclose(table["imu_gyro_r_rad_s"], w[2], atol=1e-12)


def test_angular_acceleration_and_transport_terms():
    # ω̇ × r with ω = 0; and a moving origin: v̇ + ω × v is the origin's acceleration
    wdot = np.array([0.0, 4.0, 0.0])
    r = np.array([0.1, 0.0, 0.0])
    f = specific_force(_result([0.0], vdot=np.r_[0, 0, 0, wdot]), r, gravity=0.0)[0]
    np.testing.assert_allclose(f, np.cross(wdot, r), atol=1e-12)   # (0, 0, -0.4): nose-up spin-up pushes the nose up
    f = specific_force(_result([0.0], v=[5.0, 0, 0, 0, 0.5, 0]), gravity=0.0)[0]
    np.testing.assert_allclose(f, np.cross([0, 0.5, 0], [5.0, 0, 0]), atol=1e-12)  # −2.5 along z: the pull-up


def test_a_vehicle_in_free_fall_reads_zero():
    """The model's own accelerations (forward dynamics at each sample): a rigid vehicle falling in vacuum reads 0."""
    from ornithopter.sim import level_flight_state

    sc = Scenario("free_fall", aero_model="none", amplitude=0.0, trim_enabled=False, duration=0.2)
    setup = sc.setup()
    sim = setup.simulator()
    theta = np.array([sc.bias, sc.bias, sc.hold["theta13"], sc.hold["theta23"]])
    p0, v0 = level_flight_state(setup.model, airspeed=5.0, pitch=0.2, theta=theta)
    res = sim.run(sim.initial_state(p0, v0, 0.0), (0.0, 0.2), output_dt=0.002)
    g = setup.model.gravity
    assert np.linalg.norm(res.acceleration_body, axis=1) == pytest.approx(g, rel=1e-6)   # it does fall, at g
    for mount in ((0.0, 0.0, 0.0), (0.08, 0.02, -0.03)):
        f = specific_force(res, mount, gravity=g)
        assert np.abs(f).max() < 1e-6 * g
    table = Sensors(imu=IMU(position=(0.08, 0.02, -0.03), filter_cutoff=40.0, rate=250.0)).measure(res, gravity=g)
    for c in ("imu_acc_x_m_s2", "imu_acc_y_m_s2", "imu_acc_z_m_s2"):
        assert np.abs(table[c]).max() < 1e-5 * g


def test_an_imu_needs_the_recorded_accelerations():
    flight = _result(np.linspace(0, 0.1, 11))
    flight.vdot[:] = np.nan                                      # a run with record=False
    with pytest.raises(ValueError, match="record=True"):
        Sensors(imu=IMU(rate=100.0)).measure(flight)
    assert "mocap_x_m" in Sensors(mocap=MotionCapture()).measure(flight)   # motion capture needs no accelerations


def _fit_sine(t, y, f):
    """Gain and phase of y ≈ a sin(2πft) + b cos(2πft) + c against sin(2πft)."""
    X = np.column_stack([np.sin(2 * np.pi * f * t), np.cos(2 * np.pi * f * t), np.ones_like(t)])
    a, b, _ = np.linalg.lstsq(X, y, rcond=None)[0]
    return math.hypot(a, b), math.atan2(b, a)


@pytest.mark.parametrize("order, cutoff, latency", [(2, 25.0, 0.0), (2, 25.0, 0.004), (4, 40.0, 0.0025),
                                                    (None, None, 0.006)])
def test_the_filter_and_latency_follow_their_transfer_function(order, cutoff, latency):
    f, amp = 12.0, 2.0
    t = np.arange(0, 1.5 + 1e-12, 1e-4)
    q = amp * np.sin(2 * np.pi * f * t)
    flight = _result(t, v=np.zeros(6))
    flight.v[:, 4] = q
    imu = IMU(rate=1000.0, latency=latency, filter_cutoff=cutoff, filter_order=order or 2)
    table = Sensors(imu=imu).measure(flight, gravity=0.0)
    keep = table["t_s"] > 0.5                                   # the filter's start-up transient gone
    gain, phase = _fit_sine(table["t_s"][keep], table["imu_gyro_q_rad_s"][keep], f)
    # the closed forms: Butterworth |H| = 1/√(1 + (f/fc)^2n); order 2 phase −atan2(√2 x, 1 − x²); delay −2πfτ
    if cutoff is None:
        h_gain, h_phase = 1.0, 0.0
    else:
        x = f / cutoff
        h_gain = 1 / math.sqrt(1 + x ** (2 * order))
        h_phase = -math.atan2(math.sqrt(2) * x, 1 - x * x) if order == 2 else float(np.angle(
            imu.transfer_function(f) * np.exp(2j * np.pi * f * latency)))
    h_phase -= 2 * np.pi * f * latency
    assert gain / amp == pytest.approx(h_gain, rel=2e-3)
    assert (phase - h_phase + np.pi) % (2 * np.pi) - np.pi == pytest.approx(0.0, abs=2e-3)
    H = imu.transfer_function(f)
    assert abs(H) == pytest.approx(h_gain, rel=1e-9)
    assert (np.angle(H) - h_phase + np.pi) % (2 * np.pi) - np.pi == pytest.approx(0.0, abs=1e-9)


def test_sample_and_hold_at_the_sensor_rate():
    t = np.arange(0, 0.1 + 1e-12, 1e-3)
    flight = _result(t)
    flight.v[:, 3] = t                                           # p = t: a ramp
    s = Sensors(imu=IMU(rate=100.0), mocap=MotionCapture(rate=50.0))
    table = s.measure(flight, gravity=0.0)
    np.testing.assert_allclose(table["t_s"], np.arange(11) * 0.01, atol=1e-12)  # the fastest sensor's instants
    np.testing.assert_allclose(table["imu_gyro_p_rad_s"], table["t_s"], atol=1e-12)
    held = s.measure(flight, gravity=0.0, times=t)["imu_gyro_p_rad_s"]
    np.testing.assert_allclose(held, np.floor(t * 100 + 1e-6) / 100, atol=1e-12)   # the last sample, held
    mz = s.measure(flight, gravity=0.0, times=t)["mocap_x_m"]
    assert np.all(mz == 0.0)


def test_motion_capture_reads_the_marker_and_the_attitude():
    eta = quat_from_euler(0.5, 0.2, -0.1)
    marker = (0.1, 0.05, -0.02)
    flight = _result(np.linspace(0, 0.1, 101), eta=eta, r=(3.0, -2.0, -40.0))
    table = Sensors(mocap=MotionCapture(marker=marker, rate=100.0)).measure(flight)
    pos = np.array([3.0, -2.0, -40.0]) + quat_to_matrix(eta) @ marker
    for c, x in zip(("mocap_x_m", "mocap_y_m", "mocap_z_m"), pos):
        np.testing.assert_allclose(table[c], x, atol=1e-12)
    for c, x in zip(("mocap_roll_rad", "mocap_pitch_rad", "mocap_yaw_rad"), (-0.1, 0.2, 0.5)):
        np.testing.assert_allclose(table[c], x, atol=1e-12)


def test_bias_scale_and_noise_are_as_specified_and_seeded():
    t = np.arange(0, 20.0 + 1e-9, 2e-3)
    rest = _result(t)
    imu = IMU(rate=500.0, accel_noise_density=0.004, gyro_noise_density=0.001, accel_bias=(0.1, -0.2, 0.3),
              accel_scale=(0.0, 0.0, 0.02), gyro_bias=(0.01, 0.0, 0.0))
    a = Sensors(imu=imu, mocap=MotionCapture(position_noise=1e-3, attitude_noise=2e-3), seed=7).measure(rest, gravity=G)
    b = Sensors(imu=imu, mocap=MotionCapture(position_noise=1e-3, attitude_noise=2e-3), seed=7).measure(rest, gravity=G)
    c = Sensors(imu=imu, mocap=MotionCapture(position_noise=1e-3, attitude_noise=2e-3), seed=8).measure(rest, gravity=G)
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])                # the same seed: the same readings, bit for bit
    assert not np.array_equal(a["imu_acc_z_m_s2"], c["imu_acc_z_m_s2"])
    sa = 0.004 * math.sqrt(500.0)
    z = a["imu_acc_z_m_s2"]
    assert z.mean() == pytest.approx(-G * 1.02 + 0.3, abs=4 * sa / math.sqrt(z.size))
    assert z.std() == pytest.approx(sa, rel=0.03)
    assert a["imu_acc_x_m_s2"].mean() == pytest.approx(0.1, abs=4 * sa / math.sqrt(z.size))
    assert a["imu_gyro_p_rad_s"].std() == pytest.approx(0.001 * math.sqrt(500.0), rel=0.03)
    mocap = a["mocap_x_m"][::5]                                 # the mocap's own samples (100 Hz in a 500 Hz table)
    assert mocap.std() == pytest.approx(1e-3, rel=0.05)
    noise = Sensors(imu=imu).noise_sigma()
    assert noise["imu_acc_y_m_s2"] == pytest.approx(sa) and noise["imu_gyro_q_rad_s"] == pytest.approx(0.001 * 500 ** 0.5)
    clean = Sensors(imu=imu).measure(rest, gravity=G, noise=False)
    np.testing.assert_allclose(clean["imu_acc_z_m_s2"], -G * 1.02 + 0.3, atol=1e-12)


def test_the_sensors_table_of_a_scenario():
    text = ('[scenario]\nname = "s"\n[sensors]\nseed = 4\n[sensors.imu]\nposition = [0.05, 0.0, -0.01]\n'
            'rate = 400.0\nfilter_cutoff = 60.0\n[sensors.mocap]\nrate = 120.0\nposition_noise = 0.001\n')
    sc = loads_scenario(text)
    s = Sensors.from_dict(sc.sensors)
    assert s.seed == 4 and s.imu.position == (0.05, 0.0, -0.01) and s.imu.filter_cutoff == 60.0
    assert s.mocap.rate == 120.0 and s.rate == 400.0
    assert sc.to_dict()["sensors"]["imu"]["rate"] == 400.0
    assert Scenario("plain").sensors is None and "sensors" not in Scenario("plain").to_dict()
    assert sc.replace(duration=1.0).sensors == sc.sensors
    for bad, key in (("[sensors.imu]\nrate = 0.0\n", "sensors.imu.rate"),
                     ("[sensors.imu]\nfilter_order = 9\n", "sensors.imu.filter_order"),
                     ("[sensors.imu]\nposition = [0.0, 0.0]\n", "sensors.imu.position"),
                     ("[sensors.imu]\nlatency = -0.1\n", "sensors.imu.latency"),
                     ("[sensors.mocap]\nnoise = 0.1\n", "sensors.mocap.noise"),
                     ("[sensors]\nseed = -1\n", "sensors.seed"),
                     ("[sensors]\nseed = 2\n", "sensors"),
                     ("[sensors.imu]\nrate = 1e6\n", "sensors.imu.rate")):
        with pytest.raises(InputError) as info:
            loads_scenario('[scenario]\nname = "s"\n' + bad, file="s.toml")
        assert info.value.key == key and "s.toml" in str(info.value)
    with pytest.raises(InputError, match="no sensor"):
        Sensors().rate


def test_simulate_writes_the_sensor_readings(tmp_path):
    """A packaged scenario with [sensors]: sensors.csv in the result set, reproducible, units in the names."""
    import pandas as pd

    from ornithopter.flight import fly
    from ornithopter.outputs import save_flight
    from ornithopter.scenario import load_scenario

    sc = load_scenario("paper_flight_test").replace(duration=0.5)
    run = fly(sc, floquet=False)
    paths = save_flight(run, tmp_path / "a", figures=False)
    table = pd.read_csv(paths["sensors"])
    assert list(table.columns)[:4] == ["t_s", "imu_acc_x_m_s2", "imu_acc_y_m_s2", "imu_acc_z_m_s2"]
    assert "mocap_pitch_rad" in table and "imu_gyro_q_rad_s" in table
    assert np.diff(table["t_s"]).max() == pytest.approx(1 / 200.0)
    from ornithopter.flight import estimate_output

    est = estimate_output(sc)      # the pre-run estimate counts the table actually written
    assert table.shape == (est["sensor_samples"], est["sensor_columns"])
    # the mean specific force over whole strokes carries the weight: about -g along z
    assert table["imu_acc_z_m_s2"].mean() == pytest.approx(-run.setup.model.gravity, rel=0.1)
    import json

    assert "sensors.csv" in json.loads((tmp_path / "a" / "manifest.json").read_text())["sets"]["simulate"]["files"]
    again = save_flight(run, tmp_path / "b", figures=False)
    assert again["sensors"].read_text() == paths["sensors"].read_text()
