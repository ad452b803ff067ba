"""The main job, `ornithopter simulate`, end to end."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ornithopter.cli import main
from ornithopter.flight import SUMMARY_KEYS
from ornithopter.scenario import DEFAULT_SCENARIO_FILE


@pytest.fixture(scope="module")
def paper_outputs(tmp_path_factory):
    out = tmp_path_factory.mktemp("simulate")
    rc = main(["simulate", "--duration", "1.0", "--output", str(out), "--quiet"])
    return rc, out


@pytest.mark.slow
def test_writes_figures_trajectory_and_summary(paper_outputs):
    rc, out = paper_outputs
    assert rc == 0
    names = {p.name for p in out.iterdir()}
    for stem in ("flight_path", "longitudinal", "lateral", "joints"):
        assert f"{stem}.png" in names and f"{stem}.svg" in names
    assert {"trajectory.csv", "trajectory.npz", "summary.json"} <= names
    assert not [n for n in names if ".tmp" in n], names  # atomic writes leave no temporaries
    assert (out / "flight_path.png").stat().st_size > 10_000


def test_summary_shows_the_trimmed_paper_case(paper_outputs):
    _, out = paper_outputs
    s = json.loads((out / "summary.json").read_text())
    assert set(SUMMARY_KEYS) <= set(s)
    assert s["status"] == "completed"
    assert s["trim_residual"] < 1e-6
    assert s["mean_airspeed_m_s"] == pytest.approx(5.0, abs=1e-3)
    assert abs(s["mean_climb_rate_m_s"]) < 1e-3
    assert s["lateral_state_max"] < 1e-6                      # symmetric vehicle and stroke
    assert s["wing_tracking_error_max_rad"] < 1e-8           # exact partial feedback linearization
    # the fuselage heaves and pitches with the stroke: clearly non-zero, physically small
    assert 1e-3 < s["altitude_amplitude_m"] < 0.2
    assert 1e-3 < s["pitch_amplitude_rad"] < 0.5
    assert s["heave_acceleration_max_m_s2"] > 1.0
    moduli = s["floquet_moduli"]
    assert len(moduli) == len(s["floquet_multipliers"]) == 16 and moduli == sorted(moduli, reverse=True)
    assert s["scenario"]["hold"]["theta13"] == pytest.approx(-0.3491)
    assert s["scenario"]["frequency"] == pytest.approx(4.7)
    assert s["vehicle"]["total_mass_kg"] == pytest.approx(0.446)
    # window: the last two complete flap cycles, ends on output samples
    t0, t1 = s["window_s"]
    assert t1 - t0 == pytest.approx(2 / 4.7, rel=1e-9)


def test_trajectory_files_agree(paper_outputs):
    _, out = paper_outputs
    data = np.load(out / "trajectory.npz")
    csv = np.genfromtxt(out / "trajectory.csv", delimiter=",", names=True)
    np.testing.assert_allclose(csv["t_s"], data["t"], rtol=1e-9)
    np.testing.assert_allclose(csv["altitude_m"], -data["p"][:, 2], rtol=1e-9)
    assert data["t"][-1] == pytest.approx(1.0)
    np.testing.assert_allclose(np.linalg.norm(data["p"][:, 3:7], axis=1), 1.0, atol=1e-12)


def test_bad_scenario_exits_2_without_traceback(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text('[scenario]\nname = "x"\nduration = -1.0\n')
    rc = main(["simulate", "--scenario", str(bad), "--output", str(tmp_path / "o"), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2
    assert str(bad) in err and "scenario.duration" in err and "-1.0" in err and "positive" in err
    assert "Traceback" not in err
    assert not (tmp_path / "o").exists()


def test_untrimmable_scenario_exits_1_with_best_residual(tmp_path, capsys):
    text = DEFAULT_SCENARIO_FILE.read_text().replace("climb_rate = 0.0", "climb_rate = 20.0")
    text = text.replace("tolerance = 1e-8", "tolerance = 1e-8\nmax_iterations = 1")
    sc = tmp_path / "climb.toml"
    sc.write_text(text)
    rc = main(["simulate", "--scenario", str(sc), "--output", str(tmp_path / "o"), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 1
    assert "no trim found" in err and "best residual" in err
    assert not (tmp_path / "o").exists()


def test_vehicle_without_the_scenarios_joints_gets_a_hint(tmp_path, capsys):
    import re
    from pathlib import Path

    doc = (Path(__file__).resolve().parents[1] / "docs" / "vehicle-files.md").read_text()
    veh = tmp_path / "flapper.toml"
    veh.write_text(max(re.findall(r"```toml\n(.*?)```", doc, flags=re.S), key=len))
    rc = main(["simulate", "--vehicle", str(veh), "--output", str(tmp_path / "o"), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2
    assert "joints.theta13" in err and "unknown joint" in err and "--scenario" in err
    assert not (tmp_path / "o").exists()
