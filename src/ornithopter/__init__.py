"""ornithopter — nonlinear multibody flight dynamics of flapping-wing aircraft.

The five-body modified Slow Hawk of Grauer & Hubbard ("Multibody Model of an
Ornithopter", JGCD) and any tree of rigid bodies on revolute joints, in the
canonical form M(p) v̇ + C(p, v) v + E(p, v) = τ.

>>> import ornithopter as orn
>>> vehicle = orn.slow_hawk()                 # or orn.load_vehicle("my.toml")
>>> model = orn.Model(vehicle)                # engine="symbolic" for the Boltzmann–Hamel one
>>> model.nq, model.nv
(11, 10)
>>> run = orn.fly()                           # doctest: +SKIP  (trim + 5 s of the paper's flight)

The root holds the names of the main job; the rest lives in named subpackages:
:mod:`ornithopter.vehicle` (descriptions, TOML, presets),
:mod:`ornithopter.kinematics`, :mod:`ornithopter.mass_properties`,
:mod:`ornithopter.dynamics` (engines, symbolic derivation),
:mod:`ornithopter.aero`, :mod:`ornithopter.control`, :mod:`ornithopter.sim`,
:mod:`ornithopter.scenario` (schema, trim-parameter registry, packaged
scenarios), :mod:`ornithopter.orbits`, :mod:`ornithopter.trim` (``trim``,
``floquet_multipliers``), :mod:`ornithopter.flight`, :mod:`ornithopter.plots`
and :mod:`ornithopter.errors`.
"""

from ._version import __version__

__all__ = [
    "__version__",
    "InputError",
    # vehicles and their equations of motion
    "Vehicle", "load_vehicle", "loads_vehicle", "save_vehicle", "slow_hawk", "Model",
    # simulation
    "Simulator", "SimResult", "Envelope", "simulate", "simulate_many",
    # scenarios, trim and the main job
    "Scenario", "load_scenario", "default_scenario", "TrimResult", "TrimError", "fly", "FlightRun",
]

#: Where each name of :data:`__all__` lives: imported on first access (PEP 562), so that ``import ornithopter``
#: (and the command line, before it knows its command) loads none of the library's heavy modules.
_NAMES = {
    "Model": "dynamics",
    "InputError": "errors",
    "FlightRun": "flight", "fly": "flight",
    "Scenario": "scenario", "default_scenario": "scenario", "load_scenario": "scenario",
    "Envelope": "sim", "SimResult": "sim", "Simulator": "sim", "simulate": "sim", "simulate_many": "sim",
    "TrimError": "trim", "TrimResult": "trim",
    "Vehicle": "vehicle", "load_vehicle": "vehicle", "loads_vehicle": "vehicle", "save_vehicle": "vehicle",
    "slow_hawk": "vehicle",
}

#: Subpackages and modules reachable as attributes of the package (``orn.plots``, ``orn.studies``, ...),
#: imported on first access: ``import ornithopter`` stays light, and a user who wrote
#: ``import ornithopter as orn`` does not need a second import line to reach them.
_SUBMODULES = frozenset({
    "aero", "continuation", "control", "dynamics", "envs", "errors", "families", "flight", "kinematics", "layout",
    "limits", "linear", "mass_properties", "metrics", "orbits", "outputs", "plausibility", "plots", "results",
    "rotations", "scenario", "sensors", "sim", "studies", "sysid", "trim", "validation", "vehicle", "viewer",
})


def __getattr__(name: str):
    import importlib

    module = _NAMES.get(name)
    if module is not None:
        value = getattr(importlib.import_module(f"{__name__}.{module}"), name)
        globals()[name] = value   # later lookups find it directly
        return value
    if name in _SUBMODULES:
        return importlib.import_module(f"{__name__}.{name}")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__) | _SUBMODULES)
