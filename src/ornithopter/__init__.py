"""ornithopter — nonlinear multibody flight dynamics of flapping-wing aircraft.

The five-body modified Slow Hawk of Grauer & Hubbard ("Multibody Model of an
Ornithopter", JGCD) and any tree of rigid bodies on revolute joints, in the
canonical form M(p) v̇ + C(p, v) v + E(p, v) = τ.

>>> import ornithopter as orn
>>> vehicle = orn.slow_hawk()                 # or orn.load_vehicle("my.toml")
>>> model = orn.Model(vehicle)                # engine="symbolic" for the Boltzmann–Hamel one
>>> run = orn.fly()                           # doctest: +SKIP  (trim + 5 s of the paper's flight)

Sub-packages: :mod:`ornithopter.vehicle`, :mod:`ornithopter.kinematics`,
:mod:`ornithopter.mass_properties`, :mod:`ornithopter.dynamics`,
:mod:`ornithopter.aero`, :mod:`ornithopter.control`, :mod:`ornithopter.sim`,
:mod:`ornithopter.scenario`, :mod:`ornithopter.trim`, :mod:`ornithopter.flight`.
The symbolic names (``derive_equations``, ``SymbolicEngine``,
``SymbolicEquations``) load SymPy on first use.
"""

from .aero import (
    DeLaurier,
    DeLaurierParams,
    Environment,
    QuasiSteady,
    QuasiSteadyParams,
    Wagner,
    WagnerParams,
    make_model,
    wind_tunnel,
)
from .control import ComputedTorque, JointReference, PartialFeedbackLinearization, PrescribedMotion, flapping_reference
from .dynamics import Model, RecursiveEngine
from .flight import FlightRun, fly
from .mass_properties import MassProperties, StrokeMassProperties, mass_properties, stroke_sweep
from .scenario import Scenario, default_scenario, load_scenario, loads_scenario
from .sim import Envelope, SimResult, Simulator, level_flight_state, simulate
from .trim import TrimError, TrimResult, cycle_average_trim, floquet_multipliers, trim
from .vehicle import (
    Body,
    InputError,
    LiftingSurface,
    RevoluteJoint,
    Station,
    Stroke,
    Vehicle,
    dumps_vehicle,
    load_vehicle,
    loads_vehicle,
    save_vehicle,
    slow_hawk,
)
from .vehicle.random import random_vehicle

__version__ = "0.1.0"

_LAZY = {
    "derive_equations": ("ornithopter.dynamics.symbolic", "derive_equations"),
    "SymbolicEquations": ("ornithopter.dynamics.symbolic", "SymbolicEquations"),
    "SymbolicEngine": ("ornithopter.dynamics.codegen", "SymbolicEngine"),
}


def __getattr__(name):
    if name in _LAZY:
        import importlib

        mod, attr = _LAZY[name]
        value = getattr(importlib.import_module(mod), attr)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'ornithopter' has no attribute {name!r}")


__all__ = [
    "__version__",
    # vehicles
    "Body", "RevoluteJoint", "Station", "LiftingSurface", "Stroke", "Vehicle", "InputError",
    "load_vehicle", "loads_vehicle", "save_vehicle", "dumps_vehicle", "slow_hawk", "random_vehicle",
    # mass properties
    "mass_properties", "stroke_sweep", "MassProperties", "StrokeMassProperties",
    # equations of motion
    "Model", "RecursiveEngine", "SymbolicEngine", "SymbolicEquations", "derive_equations",
    # aerodynamics
    "QuasiSteady", "QuasiSteadyParams", "Wagner", "WagnerParams", "DeLaurier", "DeLaurierParams",
    "Environment", "make_model", "wind_tunnel",
    # control
    "JointReference", "flapping_reference", "ComputedTorque", "PartialFeedbackLinearization", "PrescribedMotion",
    # simulation, trim, the main job
    "Simulator", "SimResult", "Envelope", "simulate", "level_flight_state",
    "Scenario", "load_scenario", "loads_scenario", "default_scenario",
    "trim", "TrimResult", "TrimError", "cycle_average_trim", "floquet_multipliers",
    "fly", "FlightRun",
]
