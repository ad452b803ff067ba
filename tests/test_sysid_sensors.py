"""Identification through the sensors: a log of sensor channels, fitted with the sensor model as measurement model."""

from __future__ import annotations

import numpy as np
import pytest

from ornithopter.errors import InputError
from ornithopter.sensors import Sensors
from ornithopter.sysid import FlightLog, read_log
from ornithopter.sysid.common import log_state
from ornithopter.sysid.output_error import output_error, periodic_fit

TRUTH = {"aero.wing_lift_scale": 1.2, "aero.tail_lift_scale": 0.8}
FREE = list(TRUTH)
CH = ["imu_acc_x_m_s2", "imu_acc_z_m_s2", "imu_gyro_q_rad_s", "mocap_pitch_rad", "mocap_z_m"]


@pytest.fixture(scope="module")
def base():
    from ornithopter.scenario import load_scenario

    return load_scenario("paper_flight_test").replace(strips=6, duration=1.0)


@pytest.fixture(scope="module")
def truth_run(base):
    from ornithopter.flight import fly

    return fly(base.replace(aero_params={**base.aero_params, "wing_lift_scale": 1.2, "tail_lift_scale": 0.8}),
               floquet=False)


@pytest.fixture(scope="module")
def model(base, truth_run):
    """The default lift scales, the trim parameters held at the truth's, the same sensors."""
    return base.replace(trim_enabled=False, trim_initial=truth_run.trim.parameters)


def _sensor_log(base, run, seed, channels=CH):
    sens = Sensors.from_dict(base.sensors)
    tab = Sensors(imu=sens.imu, mocap=sens.mocap, seed=seed).measure(run.result, gravity=run.setup.model.gravity)
    sigma = sens.noise_sigma()
    return FlightLog.from_columns({"t_s": tab["t_s"], **{c: tab[c] for c in channels}},
                                  noise={c: sigma[c] for c in channels}, source="sensors.csv")


def test_a_sensor_table_is_a_log_and_wrong_units_are_named(tmp_path):
    path = tmp_path / "sensors.csv"
    path.write_text("t_s,imu_acc_z_m_s2,imu_gyro_q_rad_s,mocap_pitch_rad\n0,-9.8,0.1,0.2\n0.005,-9.7,0.2,0.2\n"
                    "0.01,-9.6,0.3,0.21\n")
    log = read_log(path)
    assert log.names == ["imu_acc_z_m_s2", "imu_gyro_q_rad_s", "mocap_pitch_rad"]
    path.write_text("t_s,imu_acc_z_g\n0,1\n0.005,1\n0.01,1\n")
    with pytest.raises(InputError) as err:
        read_log(path)
    msg = str(err.value)
    assert "imu_acc_z_g" in msg and "imu_acc_z_m_s2" in msg and "sensors.csv" in msg


def test_sensor_channels_need_the_sensor_model(base, truth_run, model):
    log = _sensor_log(base, truth_run, 0)
    with pytest.raises(InputError) as err:
        output_error(model.replace(sensors=None), log, FREE)
    assert err.value.key == "sensors" and "[sensors]" in str(err.value)
    imu_only = model.replace(sensors={"seed": 0, "imu": dict(base.sensors["imu"])})
    with pytest.raises(InputError) as err:
        output_error(imu_only, log, FREE)
    assert err.value.key == "sensors.mocap"
    with pytest.raises(InputError, match="output_error"):
        periodic_fit(model, log, FREE)


def test_initial_states_from_a_sensor_log(base, truth_run, model):
    """Motion capture and gyro stand in for the state channels: the segments start near the truth."""
    log = _sensor_log(base, truth_run, 0, channels=CH + ["mocap_x_m", "mocap_y_m", "mocap_roll_rad",
                                                         "mocap_yaw_rad"])
    st = model.setup()
    k = 40
    p, v = log_state(log, k, st.model, st.reference, airspeed=5.0)
    i = int(np.argmin(np.abs(truth_run.result.t - log.t[k])))
    assert p[2] == pytest.approx(truth_run.result.p[i, 2], abs=2e-3)
    from ornithopter.rotations import euler_from_quat

    # within the hold of the 100 Hz motion capture in the 200 Hz table (q × 2.5 ms) and its noise
    assert euler_from_quat(p[3:7])[1] == pytest.approx(truth_run.result.euler[i, 1], abs=0.012)
    # u, v, w from the marker's motion (a starting value: the held samples and noise blur the derivative)
    np.testing.assert_allclose(v[:3], truth_run.result.v[i, :3], atol=0.25)
    # q from the gyro, which lags by the 50 Hz Butterworth's group delay √2/(2π f_c) = 4.5 ms
    lag = np.sqrt(2) / (2 * np.pi * 50.0)
    j = int(np.argmin(np.abs(truth_run.result.t - (log.t[k] - lag))))
    assert v[4] == pytest.approx(truth_run.result.v[j, 4], abs=0.15)
    assert abs(v[4] - truth_run.result.v[i, 4]) > 0.3                          # the lag is there


@pytest.mark.slow
def test_output_error_on_noisy_sensor_logs_recovers_the_truth_within_its_bounds_over_seeds(base, truth_run, model):
    """Cramér–Rao coverage: over seeds, the estimates scatter about the truth as their bounds say."""
    z = []
    for seed in range(3):
        ident = output_error(model, _sensor_log(base, truth_run, seed), FREE, segments=1, max_relaxations=1)
        assert ident.converged
        assert np.all(np.abs(ident.estimate - [1.2, 0.8]) < 0.005)
        z.append((ident.estimate - [1.2, 0.8]) / ident.std)
        assert all(v["r2"] > 0.99 for v in ident.fit.values())
    z = np.array(z)
    assert np.all(np.abs(z) < 3.5), z
    assert 0.2 < np.sqrt(np.mean(z ** 2)) < 2.0, z      # neither optimistic nor far too cautious bounds


def test_identify_cli_refuses_sensor_channels_it_cannot_model(tmp_path, capsys):
    from ornithopter.cli import main

    path = tmp_path / "sensors.csv"
    rows = "\n".join(f"{0.005 * k:.3f},{-9.8 + 0.1 * k},{0.01 * k}" for k in range(200))
    path.write_text("t_s,imu_acc_z_m_s2,imu_gyro_q_rad_s\n" + rows + "\n")
    out = tmp_path / "o"
    for extra, words in (([], ("[sensors]", "paper_level_flight.toml")),
                         (["--scenario", "paper_flight_test", "--method", "periodic"], ("output_error",))):
        code = main(["identify", "--log", str(path), "--free", "aero.wing_lift_scale", "--output", str(out),
                     "--quiet", *extra])
        err = capsys.readouterr().err
        assert code == 2 and "Traceback" not in err and len(err.strip().splitlines()) == 1, err
        assert all(w in err for w in words), err
    assert not out.exists()
