"""``ornithopter mass-properties``: files written and the published facts in the JSON."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
import tomli_w

from ornithopter.cli import main
from ornithopter.mass_properties import stroke_sweep
from ornithopter.vehicle import slow_hawk, vehicle_to_dict


def test_default_vehicle(tmp_path, capsys):
    out = tmp_path / "mp"
    rc = main(["mass-properties", "--output", str(out), "--points", "61"])
    assert rc == 0
    for name in ("mass_properties.png", "mass_properties.svg", "mass_properties.csv", "mass_properties.json"):
        assert (out / name).stat().st_size > 0, name
    assert (out / "mass_properties.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert b"<svg" in (out / "mass_properties.svg").read_bytes()[:2000]
    data = json.loads((out / "mass_properties.json").read_text())
    assert data["vehicle"] == "slow_hawk"
    assert data["total_mass_kg"] == pytest.approx(0.4460, abs=1e-9)
    assert 0.025 <= data["cg_shift_m"] <= 0.035
    ch = data["moi_change_percent"]
    assert set(ch) == {"Ixx", "Iyy", "Izz"}
    assert 45.0 <= max(ch.values()) <= 65.0 and ch["Ixx"] < 10.0
    assert data["stroke"]["joints"] == ["theta11", "theta12"] and data["stroke"]["points"] == 61
    assert "vehicle centre of mass" in data["reading"]
    # the JSON agrees with the library and with the CSV
    ref = stroke_sweep(slow_hawk(), points=61)
    assert data["cg_shift_m"] == pytest.approx(ref.cg_shift_m, rel=1e-12)
    df = pd.read_csv(out / "mass_properties.csv")
    assert len(df) == 61
    np.testing.assert_allclose(df["stroke_angle_rad"], ref.angle, rtol=1e-9)
    assert df["cg_z_m"].max() - df["cg_z_m"].min() == pytest.approx(data["cg_shift_m"], rel=1e-8)
    Iyy = df["Iyy_kg_m2"]
    assert (Iyy.max() - Iyy.min()) / Iyy.min() * 100 == pytest.approx(ch["Iyy"], rel=1e-8)
    assert not [p for p in out.iterdir() if p.name.startswith(".")]  # no temporaries left behind
    printed = capsys.readouterr().out
    assert "CG shift" in printed and "0.4460 kg" in printed


def test_user_vehicle_file_and_about_origin(tmp_path):
    doc = vehicle_to_dict(slow_hawk())
    doc["vehicle"]["name"] = "heavier_wings"
    doc["bodies"]["right_wing"]["mass"] = 0.06
    doc["bodies"]["left_wing"]["mass"] = 0.06
    path = tmp_path / "v.toml"
    path.write_text(tomli_w.dumps(doc))
    out = tmp_path / "o"
    assert main(["mass-properties", "--vehicle", str(path), "--output", str(out), "--points", "11",
                 "--about", "origin"]) == 0
    data = json.loads((out / "mass_properties.json").read_text())
    assert data["vehicle"] == "heavier_wings"
    assert data["total_mass_kg"] == pytest.approx(0.4460 - 2 * 0.04237 + 0.12)
    assert "origin" in data["reading"]


def test_bad_vehicle_file_exits_2(tmp_path, capsys):
    doc = vehicle_to_dict(slow_hawk())
    doc["bodies"]["tail_roll"]["mass"] = 0.0
    path = tmp_path / "bad.toml"
    path.write_text(tomli_w.dumps(doc))
    rc = main(["mass-properties", "--vehicle", str(path), "--output", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert rc == 2 and "Traceback" not in err
    assert str(path) in err and "bodies.tail_roll.mass" in err
    assert not (tmp_path / "o").exists()


def test_vehicle_without_stroke_exits_2(tmp_path, capsys):
    doc = vehicle_to_dict(slow_hawk())
    del doc["stroke"]
    path = tmp_path / "nostroke.toml"
    path.write_text(tomli_w.dumps(doc))
    rc = main(["mass-properties", "--vehicle", str(path), "--output", str(tmp_path / "o")])
    assert rc == 2 and "stroke" in capsys.readouterr().err


def test_points_must_be_at_least_two(tmp_path, capsys):
    assert main(["mass-properties", "--points", "1", "--output", str(tmp_path)]) == 2
    assert "--points" in capsys.readouterr().err
