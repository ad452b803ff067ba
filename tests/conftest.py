"""Shared, session-scoped fixtures: the paper's scenario, its trim and one trimmed flight.

Trimming the paper's case costs seconds, so it is done once per test session
and shared by every test that needs the trimmed orbit.
"""

from __future__ import annotations

import pytest


@pytest.fixture(scope="session")
def paper_scenario():
    """The packaged default scenario (the paper's trimmed level flight)."""
    from ornithopter.scenario import default_scenario

    return default_scenario()


@pytest.fixture(scope="session")
def paper_trim(paper_scenario):
    """TrimResult of the paper's scenario (computed-torque law, Floquet multipliers included)."""
    from ornithopter.trim import trim

    return trim(paper_scenario)


@pytest.fixture(scope="session")
def paper_setup(paper_scenario, paper_trim):
    """FlightSetup of the paper's scenario with the trimmed parameters applied."""
    return paper_scenario.setup(paper_trim.parameters)


#: Length [s] and output spacing [s] of the shared trimmed flight.
PAPER_RUN_DURATION = 1.0
PAPER_RUN_OUTPUT_DT = 2.5e-4


@pytest.fixture(scope="session")
def paper_run(paper_scenario, paper_trim, paper_setup):
    """One second of the trimmed paper case (computed torque), on a fine output grid."""
    sc = paper_scenario
    sim = paper_setup.simulator()
    y0 = sim.initial_state(paper_trim.p0, paper_trim.v0)
    return sim.run(y0, (0.0, PAPER_RUN_DURATION), rtol=sc.rtol, atol=sc.atol, method=paper_setup.method,
                   output_dt=PAPER_RUN_OUTPUT_DT, envelope=paper_setup.envelope())


def _one_period_flight(setup, record=True):
    """One flap period of ``setup`` from wings-level flight at the scenario's airspeed and altitude (20
    samples, no envelope): the SimResult."""
    import numpy as np

    sim = setup.simulator()
    p0 = np.zeros(setup.model.nq)
    p0[3] = 1.0
    p0[2] = -setup.scenario.altitude
    v0 = np.zeros(setup.model.nv)
    v0[0] = setup.scenario.airspeed
    y0 = sim.initial_state(p0, v0, 0.0)
    T = setup.scenario.period
    return sim.run(y0, (0.0, T), output_dt=T / 20, method=setup.method, record=record, envelope=None)


@pytest.fixture(scope="session")
def one_period_flight():
    """The function ``(setup, record=True) -> SimResult`` flying one flap period of a FlightSetup."""
    return _one_period_flight
