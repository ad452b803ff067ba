"""Linear time-periodic models about the trimmed orbit, and their python-control export."""

from __future__ import annotations

import numpy as np
import pytest

from ornithopter import linear
from ornithopter.control.autopilot import flight_state


@pytest.fixture(scope="module")
def ltp(paper_setup, paper_trim):
    return linear.linearize(paper_setup, paper_trim, n_phases=512)


@pytest.fixture(scope="module")
def tight_monodromy(paper_scenario, paper_trim):
    """The trim's central-difference monodromy with tight tolerances (rtol 1e-12) and a step of 2.5e-5.

    Its truncation error sets the comparison: with steps 2e-4, 1e-4, 5e-5, 2.5e-5 the largest distance to the
    LTP multipliers was 5.1e-6, 1.4e-6, 5.1e-7, 3.9e-7 (the LTP model unchanged).
    """
    from ornithopter.trim import floquet_multipliers

    return floquet_multipliers(paper_scenario.replace(rtol=1e-12, atol=1e-13), paper_trim.parameters,
                               paper_trim.p0, paper_trim.v0, step=2.5e-5)


def test_ltp_monodromy_reproduces_the_trims_floquet_multipliers(ltp, tight_monodromy, paper_trim):
    mult, phi = tight_monodromy
    # the trim's 16 states are the first 16 of the flight state; heading and altitude are neutral
    assert ltp.states[:16] == paper_trim.floquet_states
    assert np.max(np.abs(ltp.monodromy[:16, :16] - phi)) < 2e-5
    assert np.max(np.abs(ltp.monodromy[:16, 16:])) < 1e-9  # nothing depends on heading or altitude
    mu = ltp.multipliers
    distinct = [z for z in mult if abs(abs(z) - 0.1191) > 1e-3 and abs(z) > 1e-3]  # the joint cluster aside
    for z in distinct:
        assert np.min(np.abs(mu - z)) < 1e-6, z
    assert np.sum(np.abs(mu - 1.0) < 1e-8) == 2  # heading and altitude
    assert mu[0].real == pytest.approx(-1.6217, abs=1e-3) and abs(mu[0].imag) < 1e-12


def test_eigenstructure_names_the_modes(ltp):
    modes = ltp.eigenstructure()
    assert modes[0]["dominant_state"] == "w" and modes[0]["modulus"] > 1.6
    assert {m["dominant_state"] for m in modes[2:4]} == {"yaw", "altitude"}
    assert all(m["modulus"] == pytest.approx(np.hypot(*m["multiplier"])) for m in modes)


def test_python_control_state_space_objects(ltp):
    import control

    sys = ltp.lti()
    assert isinstance(sys, control.StateSpace)
    assert sys.state_labels == list(ltp.states) and sys.input_labels == list(ltp.inputs)
    A, B = ltp.lti_matrices()
    assert np.allclose(sys.A, A) and np.allclose(sys.B, B)
    s0, s1 = ltp.sampled([0.0, 0.25])
    assert np.allclose(s0.A, ltp.A[0]) and np.allclose(s1.B, ltp.B[len(ltp.phases) // 4])
    # python-control's step response of the averaged model equals the product's own integration of it
    t = np.linspace(0.0, 0.5, 51)
    u = np.zeros((len(ltp.inputs), t.size))
    u[0] = 0.01
    resp = control.forced_response(sys, T=t, U=u)
    from scipy.integrate import solve_ivp

    own = solve_ivp(lambda tt, x: A @ x + B @ u[:, 0], (0.0, 0.5), np.zeros(A.shape[0]), t_eval=t, rtol=1e-10,
                    atol=1e-12).y
    assert np.allclose(resp.states, own, atol=1e-7 * max(1.0, np.abs(own).max()))


def test_nonlinear_io_system_linearizes_to_the_ltp_model(ltp, paper_setup, paper_trim):
    import control

    inputs = ("tail_pitch", "tail_roll", "stroke_amplitude", "stroke_bias", "stroke_frequency")
    nl = linear.nonlinear_system(paper_setup, paper_trim, inputs=inputs)
    x0 = flight_state(paper_trim.p0, paper_trim.v0)
    assert np.allclose(nl.params["x0"], x0)
    lin = control.linearize(nl, x0, np.zeros(len(inputs)), t=0.0, eps=1e-6)
    scale = np.abs(ltp.A[0]).max()
    assert np.max(np.abs(lin.A - ltp.A[0])) < 1e-6 * scale
    assert np.max(np.abs(lin.B - ltp.B[0])) < 1e-6 * max(1.0, np.abs(ltp.B[0]).max())


def test_ltp_response_to_a_tail_input_matches_the_nonlinear_flight(ltp, paper_setup, paper_trim):
    """A 0.002 rad tail-pitch step over half a period: LTP prediction vs nonlinear flight minus the orbit."""
    from ornithopter.sim import Simulator

    T = ltp.period
    t = np.linspace(0.0, 0.5 * T, 11)
    i = ltp.inputs.index("tail_pitch")
    du = np.zeros(len(ltp.inputs))
    du[i] = 2e-3
    lin = ltp.response(lambda tt: du, t)
    law0 = linear.make_autopilot(paper_setup, ltp.input_spec, T)
    out = []
    for law in (law0, law0.replace(u0=du)):
        sim = Simulator(paper_setup.model, paper_setup.reference, law, forces=paper_setup.aero)
        r = sim.run(sim.initial_state(paper_trim.p0, paper_trim.v0), (0.0, t[-1]), output_dt=t[1] - t[0],
                    rtol=1e-11, atol=1e-12, record=False)
        out.append(np.array([flight_state(p, v) for p, v in zip(r.p, r.v)]))
    nonlinear = out[1] - out[0]
    peak = np.abs(nonlinear).max(axis=0)
    assert np.max(np.abs(nonlinear - lin)) < 0.02 * peak.max()


def test_cli_linearize_contract(tmp_path):
    import json

    from ornithopter.cli import main

    assert main(["linearize", "--output", str(tmp_path), "--phases", "256", "--quiet"]) == 0
    doc = json.loads((tmp_path / "linearization.json").read_text())
    for key in ("states", "inputs", "floquet_open", "floquet_closed"):
        assert key in doc
    assert max(np.hypot(*z) for z in doc["floquet_open"]) > 1.6
    assert max(np.hypot(*z) for z in doc["floquet_closed"]) <= 0.9
    with np.load(tmp_path / "ltp.npz") as f:
        assert f["A"].shape == (256, 18, 18) and f["B"].shape == (256, 18, 5)
    with np.load(tmp_path / "lti.npz") as f:
        assert f["A"].shape == (18, 18)
    assert (tmp_path / "multipliers.png").exists()


def test_cli_linearize_bad_input(tmp_path, capsys):
    from ornithopter.cli import main

    assert main(["linearize", "--output", str(tmp_path), "--phases", "3"]) == 2
    assert "--phases" in capsys.readouterr().err
    assert not (tmp_path / "linearization.json").exists()


def test_gust_autopilot_is_packaged():
    from ornithopter.scenario import load_scenario, packaged_scenarios

    assert "gust_autopilot" in packaged_scenarios()
    sc = load_scenario("gust_autopilot")
    assert sc.duration == 60.0 and sc.autopilot["enabled"] and sc.gust["start_time"] == 10.0
    assert sc.turbulence["model"] == "dryden"
