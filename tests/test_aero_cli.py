"""``ornithopter aero``: files written, summary content, bad input."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from ornithopter.cli import main


@pytest.mark.parametrize("model", ["quasi_steady", "delaurier"])
def test_aero_cli_writes_outputs(tmp_path, model, capsys):
    out = tmp_path / "aero"
    rc = main(["aero", "--model", model, "--strips", "4", "--samples", "24", "--cycles", "1",
               "--airspeed", "6", "--frequency", "4", "--output", str(out)])
    assert rc == 0
    names = {p.name for p in out.iterdir()}
    assert {"aero_summary.json", "stroke_loads.csv", "stroke_loads.png", "spanwise_lift.png",
            "spanwise_lift.csv"} <= names
    assert not any(n.startswith(".") for n in names)  # no temporaries left behind
    s = json.loads((out / "aero_summary.json").read_text())
    assert s["model"] == model and s["airspeed_m_s"] == 6.0 and s["frequency_Hz"] == 4.0
    assert s["stroke"]["joints"] == ["theta11", "theta12"]
    df = pd.read_csv(out / "stroke_loads.csv")
    assert len(df) == 24
    # the summary is the cycle mean of the written series; lift = -Z, thrust = +X
    np.testing.assert_allclose(s["mean_lift_N"], df["lift_N"].mean(), rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(df["lift_N"], -df["F_z_N"], rtol=1e-9)
    np.testing.assert_allclose(s["mean_thrust_N"], df["F_x_N"].mean(), rtol=1e-6, atol=1e-9)
    assert abs(s["mean_side_force_N"]) < 1e-9 and abs(s["mean_yaw_moment_Nm"]) < 1e-9
    span = pd.read_csv(out / "spanwise_lift.csv")
    assert len(span) == 24 * 12
    assert "mean lift" in capsys.readouterr().out


def test_cli_offers_every_model():
    from ornithopter.aero import MODELS
    from ornithopter.cli.aero import MODEL_NAMES

    assert sorted(MODEL_NAMES) == sorted(MODELS)


@pytest.mark.parametrize("args", [["--airspeed", "-2"], ["--strips", "0"], ["--frequency", "0"],
                                  ["--samples", "3"]])
def test_aero_cli_bad_input_exits_2(tmp_path, args, capsys):
    rc = main(["aero", "--output", str(tmp_path / "x"), *args])
    assert rc == 2
    err = capsys.readouterr().err
    assert "error" in err and "Traceback" not in err
    assert not (tmp_path / "x").exists()
