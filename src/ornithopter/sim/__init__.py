"""Simulation: the protocols it fuses, compiled and SciPy integration, events, results, batch flights."""

from ..protocols import (FORCE_SIGNATURE, LAW_SIGNATURE, REFERENCE_SIGNATURE, CompiledKernel, ControlLaw, Dynamics,
                         ForceModel, Reference)
from .result import SimResult
from .simulator import BACKENDS, Envelope, Simulator, level_flight_state, simulate, simulate_many

__all__ = ["Envelope", "SimResult", "Simulator", "level_flight_state", "simulate", "simulate_many",
           "CompiledKernel", "ControlLaw", "Dynamics", "ForceModel", "Reference", "FORCE_SIGNATURE",
           "LAW_SIGNATURE", "REFERENCE_SIGNATURE"]
