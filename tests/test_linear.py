"""Linear time-periodic models about the trimmed orbit, and their python-control export."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ornithopter import linear
from ornithopter.control.autopilot import flight_state


@pytest.fixture(scope="module")
def ltp(paper_setup, paper_trim):
    # 15 s (trim and linearization): the tests that use it are marked slow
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


@pytest.mark.slow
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


@pytest.mark.slow
def test_eigenstructure_names_the_modes(ltp):
    modes = ltp.eigenstructure()
    assert modes[0]["dominant_state"] == "w" and modes[0]["modulus"] > 1.6
    assert {m["dominant_state"] for m in modes[2:4]} == {"yaw", "altitude"}
    assert all(m["modulus"] == pytest.approx(np.hypot(*m["multiplier"])) for m in modes)


@pytest.mark.slow
def test_python_control_state_space_objects(ltp):
    import control

    with pytest.warns(linear.StabilityMismatchWarning):        # the paper's orbit: see the test below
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


@pytest.mark.slow
def test_the_cycle_average_hides_the_orbits_instability_and_lti_says_so(ltp):
    from scipy.linalg import solve_continuous_are

    A, B = ltp.lti_matrices()
    assert np.max(np.linalg.eigvals(A).real) <= 1e-9              # the average looks (marginally) stable
    assert np.max(np.abs(ltp.multipliers)) == pytest.approx(1.6217, abs=1e-3)     # the orbit is not
    with pytest.warns(linear.StabilityMismatchWarning, match=r"orbit is unstable \(largest Floquet multiplier "
                                                             r"modulus 1\.62"):
        ltp.lti()
    # an LQR designed on the average destabilises the orbit (the autopilot's periodic design stabilises it:
    # tests/test_autopilot.py, closed-loop multipliers inside 0.9 on the nonlinear flight)
    inputs = tuple(linear.DEFAULT_AUTOPILOT_INPUTS)
    idx = [ltp.inputs.index(u) for u in inputs]
    sub = dataclasses.replace(ltp, B=ltp.B[:, :, idx], gamma=ltp.gamma[:, idx], inputs=inputs,
                              input_spec=tuple(ltp.input_spec[i] for i in idx))
    Q, R = linear.default_weights(ltp.states, inputs)
    Bs = B[:, idx]
    K_avg = np.linalg.solve(R, Bs.T @ solve_continuous_are(A, Bs, Q, R))
    assert np.max(np.linalg.eigvals(A - Bs @ K_avg).real) < 0                    # stable on the average ...
    mu_avg = np.linalg.eigvals(sub.transition(np.broadcast_to(K_avg, (ltp.phases.size,) + K_avg.shape)))
    assert np.max(np.abs(mu_avg)) == pytest.approx(2.03, abs=0.01)              # ... unstable on the orbit


def _model(A_of_t, period, n=256):
    """A hand-built PeriodicModel of δẋ = A(t) δx (one input that does nothing), its multipliers from its own Φ(T)."""
    from ornithopter.orbits import floquet

    phases = np.arange(n) * period / n
    A = np.array([A_of_t(t) for t in phases])
    nx = A.shape[1]
    names = tuple(f"x{i}" for i in range(nx))
    model = linear.PeriodicModel(period=period, phases=phases, A=A, B=np.zeros((n, nx, 1)), orbit=np.zeros((n, nx)),
                                 monodromy=np.eye(nx), gamma=np.zeros((nx, 1)), states=names, inputs=("u",),
                                 outputs=names, C=np.eye(nx))
    phi = model.transition()
    return dataclasses.replace(model, monodromy=phi, floquet=floquet(phi, period=period))


def test_lti_warns_only_when_its_stability_disagrees_with_the_multipliers():
    import warnings

    # Markus-Yamabe: every frozen A(t) and the average have eigenvalues -1/4 ± ..., yet x = e^(t/2) (cos t, -sin t)
    def markus_yamabe(t):
        c, s = np.cos(t), np.sin(t)
        return np.array([[-1 + 1.5 * c * c, 1 - 1.5 * c * s], [-1 - 1.5 * s * c, -1 + 1.5 * s * s]])

    hidden = _model(markus_yamabe, np.pi, n=512)
    assert np.max(np.abs(hidden.multipliers)) == pytest.approx(np.exp(np.pi / 2), rel=1e-4)   # Φ(T) to O(h²)
    with pytest.warns(linear.StabilityMismatchWarning, match="cycle-averaged model is not unstable"):
        hidden.lti()
    # the reverse: the inverted damped Mathieu oscillator x'' + 0.1 x' + (-0.1 + 0.6 cos t) x = 0 is stabilised by
    # the oscillation (multipliers 0.73) while its average is an unstable saddle (eigenvalue 0.27)
    kapitza = _model(lambda t: np.array([[0.0, 1.0], [0.1 - 0.6 * np.cos(t), -0.1]]), 2 * np.pi, n=512)
    assert np.max(np.abs(kapitza.multipliers)) == pytest.approx(0.7304, abs=1e-3)
    with pytest.warns(linear.StabilityMismatchWarning, match="model is unstable .* orbit is not unstable"):
        kapitza.lti()
    # agreements: constant stable, constant unstable, and neutral modes (the heading's λ = 0, μ = 1)
    agree = [_model(lambda t: np.array([[-1.0, 2.0], [0.0, -0.5]]), 1.0),
             _model(lambda t: np.array([[0.3, 0.0], [1.0, -2.0]]), 1.0),
             _model(lambda t: np.array([[0.0, 0.0], [0.0, -1.0]]) + 0.5 * np.sin(2 * np.pi * t) * np.eye(2), 1.0)]
    for model in agree:
        with warnings.catch_warnings():
            warnings.simplefilter("error", linear.StabilityMismatchWarning)
            sys = model.lti()
        assert np.allclose(sys.A, model.A.mean(axis=0))
    # a model without multipliers is not checked
    with warnings.catch_warnings():
        warnings.simplefilter("error", linear.StabilityMismatchWarning)
        dataclasses.replace(hidden, floquet=None).lti()


@pytest.mark.slow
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


@pytest.mark.slow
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


@pytest.mark.slow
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
