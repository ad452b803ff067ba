"""The scripts in examples/ run as a user runs them and print physically right results."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def run_example(name: str, *args: str, cwd: Path) -> str:
    proc = subprocess.run([sys.executable, str(EXAMPLES / name), *args], cwd=cwd, capture_output=True, text=True,
                          timeout=300, env={**os.environ, "MPLBACKEND": "Agg"})
    assert proc.returncode == 0, f"{name} failed:\n{proc.stdout}\n{proc.stderr}"
    return proc.stdout


def number_after(text: str, label: str) -> float:
    m = re.search(re.escape(label) + r"\s*([-+0-9.eE]+)", text)
    assert m, f"{label!r} not in output:\n{text}"
    return float(m.group(1))


def test_examples_folder_lists_the_three_scripts():
    assert {p.name for p in EXAMPLES.glob("*.py")} >= {"paper_flight.py", "own_vehicle_eom.py", "custom_stroke.py"}


def test_own_vehicle_eom(tmp_path):
    out = run_example("own_vehicle_eom.py", cwd=tmp_path)
    assert "8 velocity states" in out  # 3 bodies: 6 base + 2 joints
    assert "M symmetric: True" in out
    assert number_after(out, "smallest eigenvalue") > 0.0
    assert number_after(out, "|M_dot - 2C + (M_dot - 2C)^T| / |M_dot| =") < 1e-6
    # gravity on the left-hand side: E_z = -m g for the 0.4 kg level vehicle
    e = [float(x) for x in re.search(r"E = \[([^\]]*)\]", out).group(1).split()]
    assert e[2] == pytest.approx(-0.4 * 9.80665, rel=1e-3)


@pytest.mark.slow
def test_custom_stroke(tmp_path):
    out = run_example("custom_stroke.py", cwd=tmp_path)
    # no external force: the centre of mass stays put while the fuselage moves
    assert number_after(out, "centre of mass moved at most") < 1e-8
    assert number_after(out, "fuselage moved") > 1e-3
    # partial feedback linearization follows the user stroke exactly
    assert number_after(out, "wing tracking error") < 1e-6
    # with aerodynamics: energy change = joint work + aerodynamic work
    bal = number_after(out, "|dE - joint work - aero work| =")
    scale = number_after(out, "J (of")
    assert bal < 1e-6 * scale
    assert "reached t = 1 s" in out


@pytest.mark.slow
def test_paper_flight(tmp_path):
    folder = tmp_path / "out"
    out = run_example("paper_flight.py", str(folder), "--duration", "1", cwd=tmp_path)
    for name in ("summary.json", "trajectory.csv", "trajectory.npz", "flight_path.png", "longitudinal.png",
                 "lateral.png", "wing_motor.png"):
        assert (folder / name).is_file(), name
    s = json.loads((folder / "summary.json").read_text())
    assert s["trim_residual"] < 1e-6
    assert s["mean_airspeed_m_s"] == pytest.approx(5.0, abs=1e-2)
    assert abs(s["mean_climb_rate_m_s"]) < 1e-2
    assert s["lateral_state_max"] < 1e-6
    assert number_after(out, "wing_tracking_error_max_rad") < 1e-6
    assert number_after(out, "largest Floquet multiplier modulus:") > 0.0


@pytest.mark.slow
def test_own_kernels(tmp_path):
    out = run_example("own_kernels.py", cwd=tmp_path)
    assert "compiled law: right-hand side compiled = True" in out
    assert "python law: right-hand side compiled = False (the control law NumpyPFL has no compiled kernel)" in out
    assert out.count("reached t = 0.5 s") == 2
    assert number_after(out, "difference between the two flights:") < 1e-7
