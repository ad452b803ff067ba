"""ornithopter — nonlinear multibody flight dynamics of flapping-wing aircraft."""

from .vehicle import (
    Body,
    InputError,
    LiftingSurface,
    RevoluteJoint,
    Station,
    Stroke,
    Vehicle,
    load_vehicle,
    loads_vehicle,
    save_vehicle,
    slow_hawk,
)

__version__ = "0.1.0"

__all__ = [
    "__version__",
    "Body",
    "InputError",
    "LiftingSurface",
    "RevoluteJoint",
    "Station",
    "Stroke",
    "Vehicle",
    "load_vehicle",
    "loads_vehicle",
    "save_vehicle",
    "slow_hawk",
]
