"""The trimmed flight an environment flies about, built once per scenario and kept for the process.

Trimming costs about a second and designing the periodic-LQR expert a few more; an
environment asks for them here, and every environment of the same scenario (the
copies a vector environment makes, ``gymnasium.make`` called again) shares them.
"""

from __future__ import annotations

import json
import threading
from dataclasses import dataclass

import numpy as np

from ..layout import V_THETA

__all__: list[str] = []

_LOCK = threading.Lock()
_TRIMS: dict = {}
_DESIGNS: dict = {}


@dataclass(frozen=True, eq=False)
class TrimmedFlight:
    """A scenario's trimmed orbit and what an environment derives from it.

    Attributes
    ----------
    scenario : Scenario
    setup : FlightSetup
        With the trim's parameters applied.
    trim : TrimResult
    stroke : (n,) bool ndarray
        The stroke joints.
    tail_pitch, tail_roll : int
        Joint indices of the tail's pitch and roll (−1 when the vehicle has none).
    reference_params : (4 n,) ndarray
        The trimmed joint reference's packed ``[amp, ω, bias, phase]``.
    mean_airspeed : float [m/s]
        Cycle mean of body u on the orbit.
    torque_limits : (n,) ndarray [N·m]
        1.5 × the largest |joint torque| over one trimmed period (the torque actions' scale).
    """

    scenario: object
    setup: object
    trim: object
    stroke: np.ndarray
    tail_pitch: int
    tail_roll: int
    reference_params: np.ndarray
    mean_airspeed: float
    torque_limits: np.ndarray


def _key(scenario) -> str:
    return json.dumps(scenario.to_dict(), sort_keys=True, default=str)


def trimmed_flight(scenario) -> TrimmedFlight:
    """The scenario's trimmed flight (computed on first request, then shared)."""
    key = _key(scenario)
    with _LOCK:
        hit = _TRIMS.get(key)
        if hit is not None:
            return hit
        from ..flight import prepare
        from ..trim import trim

        tr = trim(scenario, floquet=False)
        setup = prepare(scenario, tr.parameters)
        vehicle = setup.vehicle
        joints = vehicle.stroke.joints if vehicle.stroke else ()
        stroke = np.array([j in joints for j in vehicle.joint_names])

        def index(name):
            return vehicle.joint_names.index(name) if name in vehicle.joint_names else -1

        from ..control.inputs import INPUTS

        tail_pitch = index(INPUTS["tail_pitch"][1])
        tail_roll = index(INPUTS["tail_roll"][1])
        sim = setup.simulator()
        T = scenario.period
        res = sim.run(tr.initial_state(sim), (0.0, T), output_dt=T / 64, rtol=scenario.rtol, atol=scenario.atol,
                      record=True)
        n = setup.model.n
        tau = np.abs(res.tau[:, V_THETA:V_THETA + n]).max(axis=0)
        flight = TrimmedFlight(scenario=scenario, setup=setup, trim=tr, stroke=stroke, tail_pitch=tail_pitch,
                               tail_roll=tail_roll,
                               reference_params=np.array(setup.reference.compiled_kernel().params, dtype=float),
                               mean_airspeed=float(np.mean(res.v[:-1, 0])),
                               torque_limits=np.maximum(1.5 * tau, 1e-3))
        _TRIMS[key] = flight
        return flight


def expert_design(flight: TrimmedFlight):
    """The periodic-LQR autopilot designed on the flight's orbit (tail pitch, tail roll, stroke amplitude).

    Returns
    -------
    Autopilot
        Its ``orbit`` (N, nx) and ``gains`` (N, nu, nx) tables, ``inputs`` and ``period``.
    """
    key = _key(flight.scenario)
    with _LOCK:
        hit = _DESIGNS.get(key)
        if hit is not None:
            return hit
        from ..linear import design_autopilot

        ap, _, _ = design_autopilot(flight.setup, flight.trim, inputs=("tail_pitch", "tail_roll", "stroke_amplitude"))
        _DESIGNS[key] = ap
        return ap
