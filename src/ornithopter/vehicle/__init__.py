"""Vehicle descriptions: immutable dataclasses, TOML input/output, presets."""

from .description import Body, LiftingSurface, ParasiteDrag, RevoluteJoint, Station, Stroke, Vehicle
from ..errors import InputError
from .io import dumps_vehicle, load_vehicle, loads_vehicle, save_vehicle, vehicle_from_dict, vehicle_to_dict
from .presets import DEFAULT_VEHICLE_FILE, slow_hawk

__all__ = ["Body", "LiftingSurface", "ParasiteDrag", "RevoluteJoint", "Station", "Stroke", "Vehicle", "load_vehicle",
           "loads_vehicle", "save_vehicle", "dumps_vehicle", "vehicle_from_dict", "vehicle_to_dict", "slow_hawk"]
