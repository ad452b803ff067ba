"""``ornithopter orbits`` and ``ornithopter continue``: file contracts, exit codes, bad input before any work."""

from __future__ import annotations

import json

import pandas as pd
import pytest

from ornithopter.cli import main
from ornithopter.results import check_results


@pytest.fixture
def no_work(monkeypatch):
    """Any search or continuation fails loudly: a command refused up front never gets there."""
    import ornithopter.families as fam

    def boom(*a, **k):
        raise AssertionError("work started before the input was checked")
    monkeypatch.setattr(fam, "find_orbits", boom)
    monkeypatch.setattr(fam, "continue_orbit", boom)
    monkeypatch.setattr(fam, "trim", boom)


@pytest.mark.parametrize("argv, key", [
    (["continue", "--parameter", "flight.airsped", "--range", "3:8"], "--parameter"),
    (["continue", "--parameter", "bodies.fuselage.masss", "--range", "0:1"], "--parameter"),
    (["continue", "--parameter", "flight.airspeed", "--range", "8:3"], "--range"),
    (["continue", "--parameter", "flight.airspeed", "--range", "4:4"], "--range"),
    (["continue", "--parameter", "flight.airspeed", "--range", "6:8"], "--range"),
    (["continue", "--parameter", "flight.airspeed", "--range", "3"], "--range"),
    (["continue", "--parameter", "flight.airspeed", "--range", "3:8", "--metric", "nope"], "--metric"),
    (["continue", "--parameter", "wing.incidence", "--range", "0:1"], "--parameter"),
    (["orbits", "--starts", "0"], "--starts"),
])
def test_bad_input_exits_2_with_one_line_before_any_work(tmp_path, capsys, no_work, argv, key):
    out = tmp_path / "out"
    rc = main([*argv, "--output", str(out)])
    err = capsys.readouterr().err
    assert rc == 2, err
    assert err.count("\n") == 1 and "Traceback" not in err and key in err, err
    assert not out.exists()


def test_the_commands_are_registered(capsys):
    for cmd in ("orbits", "continue"):
        assert main([cmd, "--help"]) == 0
        assert "Exit status" in capsys.readouterr().out


@pytest.mark.slow
def test_orbits_writes_the_sorted_orbit_list_and_figure(tmp_path, capsys):
    out = tmp_path / "orbits"
    rc = main(["orbits", "--starts", "2", "--seed", "1", "--output", str(out), "--quiet"])
    assert rc == 0, capsys.readouterr().err
    assert check_results(out).complete
    assert {p.name for p in out.iterdir()} >= {"orbits.json", "orbits.png", "orbits.svg", "manifest.json"}
    doc = json.loads((out / "orbits.json").read_text())
    assert doc and [d["orbit"] for d in doc] == list(range(len(doc)))
    powers = [d["mean_joint_power_W"] for d in doc]
    assert powers == sorted(powers)
    for d in doc:
        assert set(d) >= {"parameters", "initial_state", "residual", "floquet_multipliers", "stable",
                          "mean_joint_power_W", "metrics", "hits", "basin_share"}
        assert set(d["initial_state"]) >= {"u", "w", "q", "pitch", "lag_states"}
        assert d["stable"] == all(abs(complex(*z)) < 1 for z in d["floquet_multipliers"])
        assert len(d["metrics"]) == 5 and 0 <= d["basin_share"] <= 1
        assert d["residual"] <= 1e-8


@pytest.mark.slow
def test_continue_writes_the_branch_tables_and_diagram(tmp_path, capsys):
    out = tmp_path / "branch"
    rc = main(["continue", "--parameter", "flight.airspeed", "--range", "4.995:5.004", "--max-points", "10",
               "--output", str(out), "--quiet"])
    assert rc == 0, capsys.readouterr().err
    assert check_results(out).complete
    assert {p.name for p in out.iterdir()} >= {"branch.parquet", "branch.csv", "bifurcations.json",
                                               "bifurcation.png", "bifurcation.svg"}
    table = pd.read_parquet(out / "branch.parquet")
    csv = pd.read_csv(out / "branch.csv")
    assert list(table.columns) == list(csv.columns) and len(table) == len(csv) >= 3
    assert {"flight.airspeed", "u", "w", "q", "pitch", "wing.incidence", "wing.twist_gain", "mu0_re", "mu0_im",
            "stable", "mean_joint_power_W", "pitch_amplitude_rad", "point_type", "branch"} <= set(table.columns)
    assert table["flight.airspeed"].min() == pytest.approx(4.995) and table["flight.airspeed"].max() == pytest.approx(5.004)
    doc = json.loads((out / "bifurcations.json").read_text())
    assert doc["complete"] is True and doc["parameter"] == "flight.airspeed" and isinstance(doc["bifurcations"], list)


@pytest.mark.slow
def test_continue_exits_1_when_the_branch_stops_early(tmp_path, capsys):
    out = tmp_path / "short"
    rc = main(["continue", "--parameter", "flight.airspeed", "--range", "3:8", "--max-points", "2",
               "--output", str(out), "--quiet", "--no-figures"])
    err = capsys.readouterr().err
    assert rc == 1 and "stopped early" in err, err
    doc = json.loads((out / "bifurcations.json").read_text())
    assert doc["complete"] is False and doc["stop_reason"]


@pytest.mark.slow
def test_trim_follows_the_scenario_select_rule_and_records_it(tmp_path, capsys):
    scenario = tmp_path / "low_power.toml"
    scenario.write_text('[scenario]\nname = "low_power"\n[trim]\nselect = "min_power"\nstarts = 4\n')
    out = tmp_path / "trim"
    rc = main(["trim", "--scenario", str(scenario), "--output", str(out), "--quiet"])
    assert rc == 0, capsys.readouterr().err
    doc = json.loads((out / "trim.json").read_text())
    sel = doc["selection"]
    assert sel["rule"] == "min_power" and sel["orbits_found"] >= 1 and sel["index"] == 0
    assert doc["scenario"]["trim"]["select"] == "min_power"


@pytest.mark.slow
def test_the_flight_summary_records_the_rule():
    from ornithopter.flight import fly
    from ornithopter.scenario import default_scenario

    s = fly(default_scenario(), duration=0.3, floquet=False).summary()
    assert s["trim_select"] == "first" and s["trim_orbits_found"] is None
    assert s["trim"]["selection"]["rule"] == "first"
