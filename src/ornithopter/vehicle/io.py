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
file, the key path, the value and the rule broken.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Mapping

import tomli_w

from .._files import atomic_write_text

from .description import Body, LiftingSurface, RevoluteJoint, Station, Stroke, Vehicle
from ..errors import InputError, unknown_key_rule
from ..validation import parse_toml, read_text

__all__ = ["load_vehicle", "loads_vehicle", "save_vehicle", "dumps_vehicle", "vehicle_from_dict", "vehicle_to_dict"]

_MISSING = object()


class _Table:
    """Strict access to one TOML table: unknown keys and missing keys are errors."""

    def __init__(self, key: str, data: Any, allowed: dict[str, bool]):
        if not isinstance(data, Mapping):
            raise InputError(key, data, "must be a table")
        self.key = key
        self.data = data
        for k in data:
            if k not in allowed:
                raise InputError(self.path(k), data[k], unknown_key_rule(k, allowed))
        for k, required in allowed.items():
            if required and k not in data:
                raise InputError(self.path(k), InputError._NO_VALUE, "required key is missing")

    def path(self, k: str) -> str:
        return f"{self.key}.{k}" if self.key else k

    def get(self, k: str, default=_MISSING):
        return self.data.get(k, default)

    def string(self, k: str, default=_MISSING) -> str:
        v = self.data.get(k, default)
        if v is _MISSING:
            raise InputError(self.path(k), InputError._NO_VALUE, "required key is missing")
        if not isinstance(v, str):
            raise InputError(self.path(k), v, "must be a string")
        return v

    def list(self, k: str) -> list:
        v = self.data[k]
        if not isinstance(v, list):
            raise InputError(self.path(k), v, "must be a list")
        return v


def vehicle_from_dict(doc: Mapping[str, Any]) -> Vehicle:
    """Build a :class:`Vehicle` from a parsed TOML document (nested dicts).

    Raises
    ------
    InputError
        For any unknown or missing key, wrong type, or value breaking a rule.
    """
    _Table("", doc, {"vehicle": True, "bodies": True, "surfaces": False, "stroke": False})
    meta = _Table("vehicle", doc["vehicle"], {"name": True, "description": False})
    bodies_tab = doc["bodies"]
    if not isinstance(bodies_tab, Mapping) or not bodies_tab:
        raise InputError("bodies", bodies_tab, "must be a non-empty table of body tables")
    bodies = []
    for bname, bdata in bodies_tab.items():
        key = f"bodies.{bname}"
        t = _Table(key, bdata, {"mass": True, "com": True, "inertia": True, "parent": False, "joint": False})
        parent = t.string("parent") if "parent" in bdata else None
        joint = None
        if "joint" in bdata:
            jt = _Table(f"{key}.joint", bdata["joint"], {"name": True, "axis": True, "origin": True, "rpy": False})
            joint = RevoluteJoint(
                name=jt.string("name"), axis=jt.get("axis"), origin=jt.get("origin"),
                rpy=jt.get("rpy", (0.0, 0.0, 0.0)), _key=f"{key}.joint",
            )
        elif parent is not None:
            raise InputError(f"{key}.joint", InputError._NO_VALUE, "a body with a parent needs a joint table")
        bodies.append(Body(name=bname, mass=t.get("mass"), com=t.get("com"), inertia=t.get("inertia"),
                           parent=parent, joint=joint, _key=key))
    surfaces = []
    surf_tab = doc.get("surfaces", {})
    if not isinstance(surf_tab, Mapping):
        raise InputError("surfaces", surf_tab, "must be a table of surface tables")
    for sname, sdata in surf_tab.items():
        key = f"surfaces.{sname}"
        t = _Table(key, sdata, {"body": True, "stations": True, "chord_direction": False, "normal": False,
                                "zero_lift_angle": False, "twist_gain": False})
        stations = []
        for i, st in enumerate(t.list("stations")):
            skey = f"{key}.stations[{i}]"
            stt = _Table(skey, st, {"position": True, "chord": True, "incidence": False})
            stations.append(Station(position=stt.get("position"), chord=stt.get("chord"),
                                    incidence=stt.get("incidence", 0.0), _key=skey))
        surfaces.append(LiftingSurface(
            name=sname, body=t.string("body"), stations=tuple(stations),
            chord_direction=t.get("chord_direction", (-1.0, 0.0, 0.0)),
            normal=t.get("normal", (0.0, 0.0, -1.0)),
            zero_lift_angle=t.get("zero_lift_angle", 0.0), twist_gain=t.get("twist_gain", 0.0), _key=key,
        ))
    stroke = None
    if "stroke" in doc:
        st = _Table("stroke", doc["stroke"], {"joints": True, "amplitude": True, "bias": False, "frequency": False})
        joints = st.list("joints")
        for i, j in enumerate(joints):
            if not isinstance(j, str):
                raise InputError(f"stroke.joints[{i}]", j, "must be a string")
        stroke = Stroke(joints=tuple(joints), amplitude=st.get("amplitude"), bias=st.get("bias", 0.0),
                        frequency=st.get("frequency", 1.0))
    return Vehicle(name=meta.string("name"), description=meta.string("description", ""),
                   bodies=tuple(bodies), surfaces=tuple(surfaces), stroke=stroke)


def vehicle_to_dict(vehicle: Vehicle) -> dict[str, Any]:
    """The TOML document (nested dicts) describing ``vehicle``; inverse of :func:`vehicle_from_dict`."""
    doc: dict[str, Any] = {"vehicle": {"name": vehicle.name}}
    if vehicle.description:
        doc["vehicle"]["description"] = vehicle.description
    bodies: dict[str, Any] = {}
    for b in vehicle.bodies:
        d: dict[str, Any] = {"mass": b.mass, "com": list(b.com), "inertia": [list(r) for r in b.inertia]}
        if b.parent is not None:
            d["parent"] = b.parent
            d["joint"] = {"name": b.joint.name, "axis": list(b.joint.axis),
                          "origin": list(b.joint.origin), "rpy": list(b.joint.rpy)}
        bodies[b.name] = d
    doc["bodies"] = bodies
    if vehicle.surfaces:
        doc["surfaces"] = {
            s.name: {
                "body": s.body,
                "chord_direction": list(s.chord_direction),
                "normal": list(s.normal),
                "zero_lift_angle": s.zero_lift_angle,
                "twist_gain": s.twist_gain,
                "stations": [{"position": list(st.position), "chord": st.chord, "incidence": st.incidence}
                             for st in s.stations],
            }
            for s in vehicle.surfaces
        }
    if vehicle.stroke is not None:
        s = vehicle.stroke
        doc["stroke"] = {"joints": list(s.joints), "amplitude": s.amplitude, "bias": s.bias, "frequency": s.frequency}
    return doc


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
        from .exchange import loads_xml_vehicle

        return loads_xml_vehicle(text, file=str(path))
    return loads_vehicle(text, file=str(path))


def dumps_vehicle(vehicle: Vehicle) -> str:
    """TOML text for ``vehicle`` (values written with full precision)."""
    return tomli_w.dumps(vehicle_to_dict(vehicle))


def save_vehicle(vehicle: Vehicle, path: str | os.PathLike) -> None:
    """Save ``vehicle`` as TOML at ``path`` (atomically; lossless round trip with :func:`load_vehicle`)."""
    atomic_write_text(path, dumps_vehicle(vehicle))
