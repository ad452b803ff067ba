"""The published metrics computed from sensor channels, side by side with the state-based ones."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from ornithopter.errors import InputError
from ornithopter.sysid.compare import (SENSOR_DEFINITIONS, compare_metrics, format_table, load_reference,
                                       sensor_metrics)

F = 4.7


def _table(t, *, acc=20.0, q=3.0, pitch=0.1, h=0.03, w=0.8, theta0=0.05):
    """A sensor table of a vehicle in a known periodic motion (pitch small: w ≈ −ż cosΘ + ẋ sinΘ)."""
    wt = 2 * np.pi * F * t
    theta = theta0 + pitch * np.sin(wt)
    x = 5.0 * t
    # choose z so that the body-axis heave velocity is w·cos(ωt): ẋ sinΘ + ż cosΘ = w cos(ωt)
    zdot = (w * np.cos(wt) - 5.0 * np.sin(theta)) / np.cos(theta)
    z = -50.0 + np.concatenate([[0.0], np.cumsum(0.5 * (zdot[1:] + zdot[:-1]) * np.diff(t))])
    return {"t_s": t, "imu_acc_z_m_s2": -9.81 + acc * np.sin(wt), "imu_gyro_q_rad_s": q * np.cos(wt),
            "mocap_x_m": x, "mocap_y_m": 0 * t, "mocap_z_m": z, "mocap_roll_rad": 0 * t, "mocap_pitch_rad": theta,
            "mocap_yaw_rad": 0 * t, "altitude_only": -z}


def test_sensor_metrics_of_a_known_motion():
    t = np.arange(0.0, 2.0, 0.001)
    tab = _table(t)
    m = sensor_metrics(tab, (1.0, 1.0 + 2 / F))
    assert m["heave_acceleration_max_m_s2"] == pytest.approx(9.81 + 20.0, rel=1e-4)   # gravity is in the reading
    assert m["pitch_rate_max_rad_s"] == pytest.approx(3.0, rel=1e-4)
    assert m["pitch_amplitude_rad"] == pytest.approx(0.1, rel=1e-4)
    assert m["heave_velocity_amplitude_m_s"] == pytest.approx(0.8, rel=2e-3)
    h = -tab["mocap_z_m"]
    assert m["altitude_amplitude_m"] > 0
    # the height's oscillation, trend removed, against a direct computation on the same window
    sel = (t >= 1.0) & (t <= 1.0 + 2 / F)
    hs = h[sel] - np.polyval(np.polyfit(t[sel], h[sel], 1), t[sel])
    assert m["altitude_amplitude_m"] == pytest.approx(0.5 * (hs.max() - hs.min()), rel=1e-12)
    assert set(m) == set(SENSOR_DEFINITIONS)


def test_held_motion_capture_rows_are_skipped():
    """In a table at the IMU's rate the motion-capture channels repeat; its own samples give the velocity."""
    t = np.arange(0.0, 2.0, 0.002)                 # 500 Hz table
    tab = _table(t)
    own = np.floor(t * 100 + 1e-6) / 100           # the 100 Hz mocap, held
    idx = np.round(own / 0.002).astype(int)
    for c in ("mocap_x_m", "mocap_z_m", "mocap_pitch_rad"):
        tab[c] = tab[c][idx]
    good = sensor_metrics(tab, (1.0, 1.0 + 2 / F), mocap_rate=100.0)
    assert good["heave_velocity_amplitude_m_s"] == pytest.approx(0.8, rel=0.02)
    bad = sensor_metrics(tab, (1.0, 1.0 + 2 / F))  # differentiating held rows: the staircase's steps
    assert abs(bad["heave_velocity_amplitude_m_s"] - 0.8) > 0.05


def test_compare_rows_carry_both_definitions_and_the_reference_notes():
    ref = load_reference("slow_hawk_flight_test")
    for k, entry in ref.items():
        assert entry["measured"] and entry["assumed"], k
    rows = compare_metrics({"heave_acceleration_max_m_s2": 23.05}, ref, {"heave_acceleration_max_m_s2": 46.1})
    row = next(r for r in rows if r["metric"] == "heave_acceleration_max_m_s2")
    assert row["ratio"] == pytest.approx(0.5) and row["sensor_ratio"] == pytest.approx(1.0)
    assert "specific force" in row["sensor_definition"] and "assumed" in row
    other = next(r for r in rows if r["metric"] == "pitch_rate_max_rad_s")
    assert other["run"] is None and other["sensor"] is None
    assert "sensors" in format_table(rows).splitlines()[0]
    assert "sensors" not in format_table(compare_metrics({}, ref)).splitlines()[0]


def test_a_reference_note_must_be_text(tmp_path):
    path = tmp_path / "ref.toml"
    path.write_text('[pitch_amplitude_rad]\nvalue = 0.15\nunit = "rad"\nsource = "x"\nassumed = 3\n')
    with pytest.raises(InputError) as err:
        load_reference(path)
    assert "pitch_amplitude_rad.assumed" in str(err.value) and "ref.toml" in str(err.value)


@pytest.mark.slow
def test_compare_from_a_run_with_sensors(tmp_path, capsys):
    """simulate's sensors.csv → compare: both definitions, the heave acceleration larger by about g."""
    from ornithopter.cli import main
    from ornithopter.flight import fly
    from ornithopter.outputs import save_flight
    from ornithopter.scenario import load_scenario

    sc = load_scenario("paper_flight_test").replace(duration=1.0)
    run = fly(sc, floquet=False)
    save_flight(run, tmp_path / "run", figures=False)
    assert main(["compare", str(tmp_path / "run"), "--quiet"]) == 0
    doc = json.loads((tmp_path / "run" / "comparison.json").read_text())
    rows = {r["metric"]: r for r in doc["metrics"]}
    acc = rows["heave_acceleration_max_m_s2"]
    assert acc["sensor"] > acc["run"] + 0.5 * run.setup.model.gravity
    q = rows["pitch_rate_max_rad_s"]
    assert q["sensor"] == pytest.approx(q["run"], rel=0.05)   # the gyro at 50 Hz: nearly the state's q
    assert doc["sensors"]["setup"]["imu"]["filter_cutoff"] == 50.0
    assert doc["sensors"]["window_s"] == json.loads((tmp_path / "run" / "summary.json").read_text())["window_s"]
    assert math.isfinite(rows["heave_velocity_amplitude_m_s"]["sensor"])
