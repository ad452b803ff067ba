"""Simulation: ODE assembly, adaptive integration, events, results."""

from .result import SimResult
from .simulator import Envelope, Simulator, level_flight_state, simulate

__all__ = ["Envelope", "SimResult", "Simulator", "level_flight_state", "simulate"]
