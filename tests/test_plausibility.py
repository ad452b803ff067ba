"""Plausibility diagnostics of a flight, against numbers computed independently from its trajectory and vehicle."""

import json
import math

import numpy as np
import pytest

from ornithopter.flight import fly
from ornithopter.plausibility import CHECKS, INDUCED_FACTOR, diagnose, warning_lines

RHO = 1.225
G = 9.80665


@pytest.fixture(scope="module")
def run():
    return fly(duration=1.0, floquet=False)


@pytest.fixture(scope="module")
def diag(run):
    return run.plausibility


def _wing_geometry(vehicle):
    st = vehicle.surface("right_wing").stations
    pos = np.array([s.position for s in st])
    chord = np.array([s.chord for s in st])
    seg = np.linalg.norm(np.diff(pos, axis=0), axis=1)
    area = float(np.sum(0.5 * (chord[1:] + chord[:-1]) * seg))
    return area, float(seg.sum())


def test_joint_power_is_the_work_of_the_joint_torques(run, diag):
    m = run.window(2)
    t = run.result.t[m]
    w = run.result.work_joint[m]
    assert diag["power"]["joint_w"] == pytest.approx((w[-1] - w[0]) / (t[-1] - t[0]), rel=2e-3)
    # the paper's orbit: about 24.7 W for both wings, W U / P about 0.9
    assert diag["power"]["joint_w"] == pytest.approx(24.7, rel=0.02)
    assert diag["power"]["weight_speed_over_power"] == pytest.approx(0.88, abs=0.02)


def test_induced_power_and_reduced_frequency_from_the_geometry(run, diag):
    veh = run.setup.vehicle
    S, half = _wing_geometry(veh)
    U = diag["airspeed_m_s"]
    assert U == pytest.approx(5.0, rel=1e-4)
    b = 2 * half
    W = veh.total_mass * G
    assert diag["power"]["induced_w"] == pytest.approx(INDUCED_FACTOR * W * W / (2 * RHO * math.pi * b * b / 4 * U),
                                                       rel=1e-9)
    k = diag["surfaces"]["right_wing"]["reduced_frequency"]
    assert k["mean"] == pytest.approx(math.pi * 4.7 * (S / half) / U, rel=5e-3)   # strips vs stations: 0.4 %
    assert k["tip"] < k["mean"] < k["root"]
    assert (k["tip"], k["mean"], k["root"]) == pytest.approx((0.38, 0.72, 0.99), abs=0.01)
    assert diag["checks"]["reduced_frequency"]["high"] == 0.1       # the quasi-steady model's range


def test_cycle_mean_forces_balance_weight_on_a_trimmed_orbit(diag):
    bal = diag["balance"]
    assert bal["lift_over_weight"] == pytest.approx(1.0, abs=1e-3)
    assert abs(bal["thrust_minus_drag_over_weight"]) < 1e-3
    assert bal["wing_lift_n"] + bal["tail_lift_n"] == pytest.approx(bal["lift_n"], rel=1e-9)
    # the paper's orbit: wings 5.27 N, the tail a 0.90 N download at a mean C_L of about -1.42
    assert bal["wing_lift_n"] == pytest.approx(5.27, abs=0.02)
    assert bal["tail_lift_n"] == pytest.approx(-0.90, abs=0.01)
    assert diag["surfaces"]["tail"]["cl_mean"] == pytest.approx(-1.43, abs=0.02)


def test_stalled_fraction_from_the_strip_table(run, diag):
    aero = run.setup.aero
    res = run.result
    idx = np.flatnonzero(run.window(2))
    t = res.t[idx]
    frac = []
    for k in idx:
        df = aero.evaluate(float(res.t[k]), res.p[k], res.v[k]).to_pandas()
        w = df[df.surface.isin(["right_wing", "left_wing"])]
        a = w.chord * w.width
        frac.append(float((a * (w.alpha.abs() > 0.5)).sum() / a.sum()))
    expect = np.trapezoid(frac, t) / (t[-1] - t[0])
    assert diag["checks"]["wing_stall"]["value"] == pytest.approx(expect, rel=1e-9)
    assert expect == pytest.approx(0.28, abs=0.01)


def test_warnings_are_the_checks_outside_their_range(diag):
    assert set(diag["checks"]) == set(CHECKS)
    outside = [n for n, c in diag["checks"].items() if not (c["low"] <= c["value"] <= c["high"])]
    assert diag["warnings"] == outside
    # the paper's physics fails what the issue measured; the orbit's own balance passes
    for name in ("tail_cl", "wing_stall", "weight_speed_power", "power_budget", "reduced_frequency"):
        assert name in diag["warnings"]
    assert "lift_weight" not in diag["warnings"] and "thrust_drag" not in diag["warnings"]
    lines = warning_lines(diag)
    assert len(lines) == len(diag["warnings"])
    assert lines[0].startswith(f"plausibility: {diag['warnings'][0]} = ")


def test_summary_holds_the_diagnostics_as_json(run):
    s = run.summary()
    assert s["plausibility"] is run.plausibility
    back = json.loads(json.dumps(s["plausibility"]))
    assert back["warnings"] == s["plausibility"]["warnings"]


def test_figure(diag):
    from ornithopter.plots.plausibility import plot_plausibility

    fig = plot_plausibility(diag)
    assert len(fig.axes) == 3
    assert len(fig.axes[0].patches) == len(diag["checks"])


def test_no_aerodynamics_no_checks(run):
    class Bare:
        scenario = run.scenario
        result = run.result

        class setup:
            aero = None
            vehicle = run.setup.vehicle

    d = diagnose(Bare())
    assert d["warnings"] == [] and d["checks"] == {}


@pytest.mark.slow
def test_simulate_prints_one_line_per_warning_and_saves_the_figure(tmp_path, capsys):
    from ornithopter.cli import main

    rc = main(["simulate", "--duration", "0.5", "--output", str(tmp_path), "--quiet", "--no-floquet"])
    assert rc == 0
    s = json.loads((tmp_path / "summary.json").read_text())
    warnings = s["plausibility"]["warnings"]
    prefix = "ornithopter simulate: warning: plausibility: "
    err = [line[len(prefix):] for line in capsys.readouterr().err.splitlines() if line.startswith(prefix)]
    assert [line.split(" ")[0] for line in err] == warnings and "tail_cl" in warnings
    assert (tmp_path / "plausibility.png").stat().st_size > 10_000
