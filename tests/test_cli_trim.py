"""`ornithopter trim`: the report and trim.json."""

from __future__ import annotations

import json

import pytest

from ornithopter.cli import main


def test_trim_writes_json_and_reports_stability(tmp_path, capsys):
    rc = main(["trim", "--output", str(tmp_path)])
    out = capsys.readouterr().out
    assert rc == 0
    d = json.loads((tmp_path / "trim.json").read_text())
    assert d["residual"] < 1e-6
    assert d["mean_airspeed"] == pytest.approx(5.0, abs=1e-6)
    assert abs(d["mean_climb_rate"]) < 1e-6
    assert set(d["parameters"]) == {"wing.incidence", "wing.twist_gain"}
    n = len(d["floquet_states"])
    assert len(d["floquet_multipliers"]) == len(d["floquet_moduli"]) == len(d["floquet_dominant_states"]) == n
    assert d["stable"] == (max(d["floquet_moduli"]) < 1.0)
    assert "Floquet multipliers" in out and ("unstable" in out) == (not d["stable"])
    for k, v in d["parameters"].items():
        assert k in out


def test_trim_bad_vehicle_file_exits_2(tmp_path, capsys):
    bad = tmp_path / "v.toml"
    bad.write_text("not = [toml")
    rc = main(["trim", "--vehicle", str(bad), "--output", str(tmp_path / "o"), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and str(bad) in err and "malformed TOML" in err and "Traceback" not in err
