"""The periodic-LQR autopilot: design, compiled kernel, closed-loop stability on the nonlinear simulator."""

from __future__ import annotations

import numpy as np
import pytest

from ornithopter import linear
from ornithopter.control.autopilot import Commands, flight_state
from ornithopter.sim import Simulator


@pytest.fixture(scope="module")
def design(paper_setup, paper_trim):
    return linear.design_autopilot(paper_setup, paper_trim, n_phases=256)


@pytest.mark.slow
def test_closed_loop_multipliers_inside_0_9_on_the_nonlinear_simulator(design, paper_setup, paper_trim):
    ap, model, info = design
    assert np.max(np.abs(model.multipliers)) > 1.6  # open loop: unstable
    assert np.max(np.abs(info["closed_loop_multipliers"])) <= 0.9
    mu, _ = linear.closed_loop_monodromy(paper_setup, paper_trim, ap)
    assert np.max(np.abs(mu)) <= 0.9
    assert np.max(np.abs(mu)) == pytest.approx(np.max(np.abs(info["closed_loop_multipliers"])), abs=0.01)


@pytest.mark.slow
def test_the_autopilot_runs_compiled_and_matches_its_python_twin(design, paper_setup, paper_trim):
    ap = design[0]
    sim = Simulator(paper_setup.model, paper_setup.reference, ap, forces=paper_setup.aero)
    assert sim.compiled
    p, v = paper_trim.p0.copy(), paper_trim.v0.copy()
    v[2] += 0.05
    v[3] += 0.1
    y = sim.initial_state(p, v)
    assert np.allclose(sim.rhs(0.037, y), sim.evaluate(0.037, y)["ydot"], rtol=1e-12, atol=1e-10)
    assert np.any(np.abs(ap.inputs_at(0.037, p, v)) > 1e-4)  # it does act off the orbit


@pytest.mark.slow
def test_without_feedback_the_law_is_partial_feedback_linearization(design, paper_setup, paper_trim):
    ap = design[0].replace(feedback=False)
    pfl = paper_setup.controller
    sim_a = Simulator(paper_setup.model, paper_setup.reference, ap, forces=paper_setup.aero)
    sim_p = Simulator(paper_setup.model, paper_setup.reference, pfl, forces=paper_setup.aero)
    p, v = paper_trim.p0.copy(), paper_trim.v0.copy()
    v[6:] += 0.3
    y = sim_a.initial_state(p, v)
    assert np.array_equal(sim_a.rhs(0.1, y), sim_p.rhs(0.1, y))


@pytest.mark.slow
def test_a_pitch_upset_decays_with_the_autopilot_and_grows_without(design, paper_setup, paper_trim):
    ap = design[0]
    T = paper_setup.scenario.period
    x0 = flight_state(paper_trim.p0, paper_trim.v0)
    dev = {}
    for name, law in (("on", ap), ("off", ap.replace(feedback=False))):
        sim = Simulator(paper_setup.model, paper_setup.reference, law, forces=paper_setup.aero)
        v = paper_trim.v0.copy()
        v[2] += 0.05  # heave velocity upset [m/s]
        r = sim.run(sim.initial_state(paper_trim.p0, v), (0.0, 8 * T), output_dt=T, record=False, envelope=None)
        dev[name] = [abs(flight_state(r.p[k], r.v[k])[2] - x0[2]) for k in range(r.t.size)]
    assert dev["on"][-1] < 0.05 * 0.05
    assert dev["off"][-1] > 2 * 0.05 and dev["off"][-1] > 50 * dev["on"][-1]


@pytest.mark.slow
def test_commanded_climb_is_followed(design, paper_setup, paper_trim):
    ap = design[0].replace(commands=Commands.steps([(0.2, "altitude", 0.3)], ramp=1.0))
    sim = Simulator(paper_setup.model, paper_setup.reference, ap, forces=paper_setup.aero)
    r = sim.run(sim.initial_state(paper_trim.p0, paper_trim.v0), (0.0, 4.0), output_dt=0.01, record=False)
    assert r.completed
    h0 = paper_setup.scenario.altitude
    assert r.altitude[-1] - h0 == pytest.approx(0.3, abs=0.06)


@pytest.mark.slow
def test_discrete_design_on_the_once_per_flap_map_also_stabilises(design):
    d = linear.discrete_design(design[1])
    assert np.max(np.abs(d["multipliers"])) < 1.0


def test_commands_validate():
    with pytest.raises(ValueError):
        Commands(time=(1.0, 0.5), altitude=(0.0, 1.0))
    with pytest.raises(ValueError):
        Commands.steps([(1.0, "pitch", 0.1)])
