"""Reading and writing vehicle descriptions as TOML.

File layout (SI units; see ``data/slow_hawk.toml`` for a commented example)::

    [vehicle]
    name = "my_vehicle"
    description = "..."            # optional

    [bodies.fuselage]              # the root: no parent, no joint; listed first
    mass = 0.34
    com = [0.0, 0.0, 0.0]
    inertia = [[Ixx, Ixy, Ixz], [Ixy, Iyy, Iyz], [Ixz, Iyz, Izz]]

    [bodies.right_wing]
    parent = "fuselage"
    mass = 0.042
    com = [...]
    inertia = [...]
    joint = { name = "theta11", axis = [-1, 0, 0], origin = [...], rpy = [0, 0, 0] }

    [surfaces.right_wing]          # optional lifting surfaces
    body = "right_wing"
    chord_direction = [-1, 0, 0]
    normal = [0, 0, -1]
    zero_lift_angle = 0.0
    twist_gain = 0.0
    stations = [ { position = [...], chord = 0.3, incidence = 0.0 }, ... ]

    [stroke]                       # optional default flapping stroke
    joints = ["theta11", "theta12"]
    amplitude = 0.5
    bias = 0.1
    frequency = 4.7

Every problem raises :class:`~ornithopter.errors.InputError` naming the
file, the key path, the value and the rule broken: the keys, types and ranges
are checked by the vehicle-file schema (pydantic models built from the same
building blocks and range table as the scenario and study schemas), the
physics by the :mod:`~ornithopter.vehicle.description` dataclasses. This
module picks the format of a file (TOML here, MJCF and URDF through
:mod:`~ornithopter.vehicle.exchange`).
"""

from __future__ import annotations

import os
from pathlib import Path

import tomli_w

from .._files import atomic_write_text
from ..errors import InputError
from ..limits import check_size
from ..validation import parse_toml, read_text
from ._schema import vehicle_from_dict, vehicle_to_dict
from .description import Vehicle
from .exchange import loads_xml_vehicle

__all__ = ["load_vehicle", "loads_vehicle", "save_vehicle", "dumps_vehicle", "vehicle_from_dict", "vehicle_to_dict"]


def loads_vehicle(text: str, *, file: str = "<string>") -> Vehicle:
    """Parse a vehicle from TOML text.

    Parameters
    ----------
    text : str
        TOML document.
    file : str
        Name used in error messages.
    """
    doc = parse_toml(text, file)
    bodies = doc.get("bodies")
    if isinstance(bodies, dict):  # the size, before any body is checked
        check_size("bodies", len(bodies), "bodies", what="bodies per vehicle", file=file)
    try:
        return vehicle_from_dict(doc)
    except InputError as exc:
        raise exc.with_file(file) from None


def load_vehicle(path: str | os.PathLike) -> Vehicle:
    """Load a vehicle description from a TOML, MJCF or URDF file.

    ``.xml``, ``.mjcf`` and ``.urdf`` files are read as MJCF or URDF (told
    apart by their root element) by :mod:`ornithopter.vehicle.exchange`,
    which reads revolute trees; every other file as TOML.

    Raises
    ------
    InputError
        If the file cannot be read or describes an invalid vehicle; the message
        names the file, key path (or XML element), value and rule.
    """
    path = Path(path)
    text = read_text(path, "vehicle file")
    if path.suffix.lower() in (".xml", ".mjcf", ".urdf"):
        return loads_xml_vehicle(text, file=str(path))
    return loads_vehicle(text, file=str(path))


def dumps_vehicle(vehicle: Vehicle) -> str:
    """TOML text for ``vehicle`` (values written with full precision)."""
    return tomli_w.dumps(vehicle_to_dict(vehicle))


def save_vehicle(vehicle: Vehicle, path: str | os.PathLike) -> None:
    """Save ``vehicle`` as TOML at ``path`` (atomically; lossless round trip with :func:`load_vehicle`)."""
    atomic_write_text(path, dumps_vehicle(vehicle))
