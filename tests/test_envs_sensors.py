"""Sensor observations of the learning environments: the IMU and motion-capture channels of ornithopter.sensors."""

from __future__ import annotations

import math

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

from ornithopter.envs import OrnithopterEnv, OrnithopterVectorEnv  # noqa: E402
from ornithopter.envs.core import DEFAULT_SENSORS  # noqa: E402
from ornithopter.errors import InputError  # noqa: E402


@pytest.mark.parametrize("observation", ["sensors", "state+sensors"])
def test_sensor_observations_pass_the_env_checker(observation):
    from gymnasium.utils.env_checker import check_env

    env = OrnithopterEnv("altitude_hold", observation=observation, episode_time=0.2)
    check_env(env, skip_render_check=True)
    n = env.n
    channels = len(DEFAULT_SENSORS.channels)
    assert env.observation_space.shape == ((channels + 2 * n + 2,) if observation == "sensors"
                                           else (13 + 2 * n + channels,))
    obs, info = env.reset(seed=1)
    assert env.observation_space.contains(obs)
    obs, _, _, _, info = env.step(np.zeros(4, np.float32))
    table = info["sensors"]
    # the step's samples at the fastest sensor's rate (200 Hz: 4 in a 20 ms step), the last at the step's end
    assert np.allclose(table["t_s"], [0.005, 0.01, 0.015, 0.02])
    assert obs[0] == np.float32(table["imu_acc_x_m_s2"][-1]) or observation != "sensors"


def test_sensor_observation_is_seeded_bit_for_bit_and_its_noise_changes_with_the_seed():
    def episode(seed, steps=12):
        env = OrnithopterEnv("altitude_hold", observation="sensors")  # Dryden turbulence and sensor noise
        out = [env.reset(seed=seed)[0]]
        for k in range(steps):
            out.append(env.step(np.full(4, 0.1 * math.sin(k), np.float32))[0])
        return np.array(out)

    a, b, c = episode(7), episode(7), episode(8)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)


def test_accelerometer_mean_is_the_flights_mean_specific_force():
    """Over any window, mean f = [Δv + Δω × r_s] / Δt + mean(ω × v + ω × (ω × r_s) − R(η)ᵀ g_I): from the states alone."""
    from ornithopter.rotations import quat_to_matrix
    from ornithopter.scenario import default_scenario

    r_s = np.array([0.05, 0.0, 0.02])
    imu = {"rate": 200.0, "position": r_s.tolist(), "accel_noise_density": 0.003, "gyro_noise_density": 0.0009}
    env = OrnithopterEnv("level_flight", scenario=default_scenario().replace(sensors={"seed": 0, "imu": imu}),
                         observation="sensors", record=True)
    env.reset(seed=0)
    t, acc, gyro = [np.zeros(0)], [np.zeros((0, 3))], [np.zeros((0, 3))]
    for _ in range(25):  # 0.5 s of open loop, two flap periods and more
        _, _, terminated, _, info = env.step(np.zeros(4, np.float32))
        assert not terminated
        s = info["sensors"]
        t.append(s["t_s"])
        acc.append(np.column_stack([s[f"imu_acc_{k}_m_s2"] for k in "xyz"]))
        gyro.append(np.column_stack([s[f"imu_gyro_{k}_rad_s"] for k in "pqr"]))
    t, acc, gyro = np.concatenate(t), np.concatenate(acc), np.concatenate(gyro)
    a, b = 0.1, 0.5
    w_s = (t >= a - 1e-9) & (t <= b + 1e-9)
    f_read = np.trapezoid(acc[w_s], t[w_s], axis=0) / (b - a)

    res = env.episode_result()  # the truth on the 2 ms grid the sensors read
    w_t = (res.t >= a - 1e-9) & (res.t <= b + 1e-9)
    tt, v, w = res.t[w_t], res.v[w_t, 0:3], res.v[w_t, 3:6]
    R = quat_to_matrix(res.p[w_t, 3:7] / np.linalg.norm(res.p[w_t, 3:7], axis=1, keepdims=True))
    g_b = np.einsum("nji,j->ni", R, [0.0, 0.0, env.flight.setup.model.gravity])
    rest = np.cross(w, v) + np.cross(w, np.cross(w, r_s)) - g_b
    f_true = (v[-1] - v[0] + np.cross(w[-1] - w[0], r_s)) / (b - a) + np.trapezoid(rest, tt, axis=0) / (b - a)
    assert f_true[2] < -5.0  # "g up", and more: the wings carry the weight
    # the noise (0.042 m/s² a sample) averages to ~0.005 m/s² over 81 samples
    assert np.abs(f_read - f_true).max() < 0.03, (f_read, f_true)
    assert np.abs(np.trapezoid(gyro[w_s], t[w_s], axis=0) / (b - a)
                  - np.trapezoid(w, tt, axis=0) / (b - a)).max() < 0.01
    # the flapping shows in the readings: their spread is that of the body's acceleration (tens of m/s²)
    assert acc[w_s, 2].std() > 2.0


def test_motion_capture_channels_read_the_state_within_latency_and_noise():
    env = OrnithopterEnv("heading_hold", observation="state+sensors")
    n = env.n
    base = 13 + 2 * n + 6  # the motion-capture channels after the state and the IMU's six
    env.reset(seed=2)
    worst = np.zeros(3)
    for k in range(40):
        obs, *_ = env.step(np.zeros(4, np.float32))
        state = np.array([obs[9], obs[6], obs[7], obs[8]])  # altitude error, roll, pitch, heading error
        mocap = obs[[base + 2, base + 3, base + 4, base + 5]]
        worst = np.maximum(worst, np.abs(mocap - state)[[0, 1, 3]])
        assert abs(mocap[2] - state[2]) < 0.2  # pitch: the flapping pitch oscillation over the 10 ms latency
    # 10 ms of latency: the altitude moves ≲ 2 cm in it, the roll and heading a few mrad
    assert worst[0] < 0.03 and worst[1] < 0.05 and worst[2] < 0.05, worst


def test_scenario_sensors_table_configures_the_observation():
    from ornithopter.scenario import default_scenario

    sc = default_scenario()
    sc = sc.replace(sensors={"seed": 0, "imu": {"rate": 100.0}})
    env = OrnithopterEnv("level_flight", scenario=sc, observation="sensors")
    assert env.sensors.mocap is None and env.sensors.imu.rate == 100.0
    assert env.observation_space.shape == (6 + 2 * env.n + 2,)
    obs, _ = env.reset(seed=0)
    _, _, _, _, info = env.step(np.zeros(4, np.float32))
    assert np.allclose(info["sensors"]["t_s"], [0.01, 0.02])
    with pytest.raises(InputError, match="observation"):
        OrnithopterEnv("level_flight", observation="pixels")


def test_vector_env_with_sensor_observations_matches_the_single_env():
    vec = OrnithopterVectorEnv(2, "level_flight", observation="sensors", workers=2)
    obs, _ = vec.reset(seed=4)
    single = OrnithopterEnv("level_flight", observation="sensors")
    o1, _ = single.reset(seed=5)
    assert np.array_equal(obs[1], o1)
    for _ in range(3):
        obs, *_ = vec.step(np.zeros((2, 4), np.float32))
        o1, *_ = single.step(np.zeros(4, np.float32))
    assert np.array_equal(obs[1], o1)
    vec.close()


def test_the_outermost_compiled_call_of_a_step_releases_the_gil_and_writes_no_samples_unasked():
    env = OrnithopterEnv("level_flight")
    env.reset(seed=0)
    st = env._stepper
    # the one compiled call of a step (Stepper.advance → the bound integrator) is compiled nogil, so the
    # vector environment's threads integrate their flights in parallel
    assert st._integrate.targetoptions.get("nogil") is True
    t = st.t
    assert st.advance(t + 0.2) == "running"  # ten control periods: dozens of integrator steps
    T, Y = st.samples
    assert T.size == 0 and Y.shape == (0, st.y.size)
    assert st.t == pytest.approx(t + 0.2, abs=1e-12)
