"""``ornithopter scenario``: the packaged list, the fully resolved view with provenance, and bad input."""

from __future__ import annotations

import json

import pytest

from ornithopter.cli import main
from ornithopter.scenario import Scenario, default_scenario, load_scenario, packaged_scenarios


def test_list_names_every_packaged_scenario(capsys):
    assert main(["scenario", "--list"]) == 0
    out = capsys.readouterr().out
    assert "paper_level_flight" in out and "Slow Hawk" in out
    assert main(["scenario", "--list", "--json"]) == 0
    assert json.loads(capsys.readouterr().out) == packaged_scenarios()


def test_show_gives_every_value_and_its_source(tmp_path, capsys):
    f = tmp_path / "two.toml"
    f.write_text('[scenario]\nname = "x"\nduration = 1\n[flight]\nairspeed = 6.0\n')
    assert main(["scenario", "--show", str(f), "--json"]) == 0
    rows = {r["key"]: (r["value"], r["source"]) for r in json.loads(capsys.readouterr().out)}
    assert rows["scenario.duration"] == (1.0, str(f))
    assert rows["flight.airspeed"] == (6.0, str(f))
    assert rows["flight.altitude"] == (50.0, "default")
    assert rows["stroke.frequency"] == (4.7, "vehicle")
    kp, src = rows["control.kp"]
    assert src == "default (of the law)" and kp == pytest.approx(1e2)
    # every value shown is the resolved scenario's
    sc = load_scenario(f)
    assert rows["aero.strips"][0] == sc.strips and rows["trim.free"][0] == list(sc.trim_free)
    # the same keys as the default scenario, which is shown when no file is named
    assert main(["scenario", "--show", "--json"]) == 0
    default_rows = {r["key"] for r in json.loads(capsys.readouterr().out)}
    assert default_rows == set(rows)


def test_show_text(capsys):
    assert main(["scenario", "--show"]) == 0
    out = capsys.readouterr().out
    assert "flight.airspeed" in out and "[" in out and "default" in out


def test_provenance_of_a_python_scenario():
    sc = Scenario("x", duration=2.0, law="computed_torque")
    rows = {k: (v, s) for k, v, s in sc.provenance()}
    assert rows["scenario.duration"] == (2.0, "python")
    assert rows["control.law"] == ("computed_torque", "python")
    assert rows["control.kp"][1] == "default (of the law)"
    assert {k for k, _, _ in default_scenario().provenance()} == set(rows)


def test_unknown_key_suggests_the_closest(tmp_path, capsys):
    f = tmp_path / "typo.toml"
    f.write_text('[scenario]\nname = "x"\n[flight]\nairsped = 5\n')
    assert main(["scenario", "--show", str(f)]) == 2
    err = capsys.readouterr().err
    assert f"{f}: flight.airsped = 5: unknown key (did you mean 'airspeed'?" in err
    assert "Traceback" not in err


def test_missing_file_is_bad_input(tmp_path, capsys):
    assert main(["scenario", "--show", str(tmp_path / "nope.toml")]) == 2
    assert "cannot read scenario file" in capsys.readouterr().err
