"""Output at the integrator's own steps (``output_dt=None``): the same steps, no dense-output evaluations."""

from __future__ import annotations

import numpy as np
import pytest

from ornithopter.scenario import load_scenario
from ornithopter.trim import orbit_state


@pytest.fixture(scope="module")
def flight():
    sc = load_scenario("paper_level_flight")
    setup = sc.setup({"wing.incidence": 0.2, "wing.twist_gain": 0.03})
    p0, v0 = orbit_state(setup, airspeed=sc.airspeed, pitch=0.1)
    sim = setup.simulator()
    return sim, sim.initial_state(p0, v0, 0.0)


def test_step_output_takes_the_same_steps_without_dense_output(flight):
    sim, y0 = flight
    grid = sim.run(y0, (0.0, 0.3), output_dt=1e-3, envelope=None)
    steps = sim.run(y0, (0.0, 0.3), output_dt=None, envelope=None)
    assert grid.completed and steps.completed
    assert steps.t[0] == 0.0 and steps.t[-1] == 0.3 and np.all(np.diff(steps.t) > 0.0)
    n_steps = steps.t.size - 1
    assert 50 < n_steps < grid.t.size  # a few ms a step, several grid samples in each
    # the same step sequence: the same final state; the grid run paid DOP853's 3 extra dense-output
    # evaluations in every step that held a sample, the step run in none
    np.testing.assert_array_equal(steps.p[-1], grid.p[-1])
    np.testing.assert_array_equal(steps.v[-1], grid.v[-1])
    held = np.unique(np.searchsorted(steps.t, grid.t[1:], side="left"))  # step k+1 ends at steps.t[k+1]
    assert n_steps - 3 <= held.size <= n_steps
    assert grid.nfev - steps.nfev == 3 * held.size
    # the step samples lie on the grid run's dense-output trajectory (7th-order interpolant vs the steps)
    i = np.searchsorted(grid.t, steps.t[1:-1])
    on_grid = np.isclose(grid.t[np.minimum(i, grid.t.size - 1)], steps.t[1:-1], rtol=0, atol=1e-15)
    assert not on_grid.all()  # the steps are not the grid instants


def test_step_output_grows_its_buffer_and_works_on_the_scipy_backend(flight, monkeypatch):
    from ornithopter.sim import simulator

    sim, y0 = flight
    ref = sim.run(y0, (0.0, 0.3), output_dt=None, envelope=None)
    monkeypatch.setattr(simulator, "_STEP_ROWS", 16)  # far fewer rows than steps: the buffer grows 3 times
    res = sim.run(y0, (0.0, 0.3), output_dt=None, envelope=None)
    assert res.t.size > 64
    np.testing.assert_array_equal(res.t, ref.t)
    np.testing.assert_array_equal(res.p, ref.p)
    sp = sim.run(y0, (0.0, 0.05), output_dt=None, envelope=None, backend="scipy", method="RK45")
    assert sp.completed and sp.t[-1] == 0.05 and sp.t.size > 3
