"""Vehicles as MJCF (MuJoCo) and URDF (ROS, Pinocchio, Drake) files, written and read.

Writing
-------
:func:`to_mjcf` writes the tree as one MuJoCo body per vehicle body: a free
joint (``<freejoint name="root"/>``) on the root, one ``hinge`` per child body
at the child's frame origin, full inertias (``fullinertia`` at the centre of
mass), the lifting surfaces as flat visual meshes and every other body as its
equivalent-inertia ellipsoid (visual geoms: no contact, no mass). The world is
NED like ours (``<option gravity="0 0 9.80665"/>``), so MuJoCo's ``qpos`` is
our ``p`` unchanged; only the free joint's linear velocity differs
(world frame in MuJoCo, body frame here; see ``docs/conventions.md``).

:func:`to_urdf` writes one link per body and one ``continuous`` joint per
child body (joint frame = child link frame, as ours). URDF has no floating
joint: **the root link is the floating base**, to which the reading program
attaches a free flyer (Pinocchio:
``pin.buildModelFromXML(text, pin.JointModelFreeFlyer())``; Drake: a floating
root body is the default). Surfaces are drawn as thin boxes, one per panel
between stations, the other bodies as the boxes around their ellipsoids.

Both files carry what MJCF and URDF cannot say (the lifting surfaces, the
stroke, the description and the body order) as JSON, in
``<custom><text name="ornithopter_vehicle" data="..."/></custom>`` (MJCF) or an
``<ornithopter_vehicle>`` element (URDF, ignored by other readers), so a round
trip gives an equal vehicle. Numbers are written with full precision.

Reading
-------
:func:`loads_mjcf` and :func:`loads_urdf` read revolute trees: a root body
(MJCF: the one body under ``<worldbody>``, with a free joint or none; URDF:
the link that is no joint's child, optionally below a massless ``world`` link
on a ``floating`` joint) and child bodies on one hinge each (MJCF ``hinge``,
URDF ``revolute`` or ``continuous``; limits, damping and friction are not part
of the model and are ignored). Anything else - slide, ball, fixed, planar or
prismatic joints, welded bodies, several joints on one body, armature, a
non-zero joint reference, a body without inertia, ``<frame>``, ``<include>``,
default classes - is rejected with an :class:`~ornithopter.errors.InputError`
naming the file and the element. An MJCF ``hinge`` away from its body's origin
is handled by moving the child frame onto the joint. MJCF angles follow
``<compiler angle=... eulerseq=...>`` (MuJoCo's default unit is the degree).
The ``<body>`` (``<link>``) elements are counted against the ``bodies`` limit of
:data:`ornithopter.limits.LIMITS` before any is read, the tree is walked with an
explicit stack (no recursion) and refused deeper than ``tree_depth``, and the
embedded metadata's keys and JSON types are checked (``body_order`` a list of
names, ``surfaces`` a table, ...) before it is used.
"""

from __future__ import annotations

import json
import math
import os
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import numpy as np
from defusedxml import DefusedXmlException
from defusedxml.ElementTree import fromstring as _safe_fromstring

from .._files import atomic_write_text
from ..errors import InputError, unknown_key_rule
from ..limits import LIMITS
from ..validation import read_text
from .description import Body, RevoluteJoint, Vehicle, rpy_matrix
from .geometry import equivalent_ellipsoid, surface_mesh, surface_outline
from ._schema import vehicle_from_dict, vehicle_to_dict

__all__ = ["save_mjcf", "save_urdf", "load_mjcf", "load_urdf"]

#: Formats accepted by ``ornithopter export --format``.
EXPORT_FORMATS = ("mjcf", "urdf")

_META_NAME = "ornithopter_vehicle"
_META_FORMAT = 1
#: The keys of the metadata, their JSON types and the rule a wrong type breaks.
_META_TYPES = {
    "format": ((int,), f"must be {_META_FORMAT}"),
    "name": ((str,), "must be a string (the vehicle name)"),
    "description": ((str,), "must be a string"),
    "body_order": ((list,), "must be a list of body names"),
    "surfaces": ((dict,), "must be a table of surface tables"),
    "stroke": ((dict, type(None)), "must be a stroke table or null"),
}
_G = 9.80665
_SURFACE_THICKNESS = 0.002  # m, of the URDF panel boxes


# --------------------------------------------------------------------------- helpers
def _num(x: float) -> str:
    """Shortest text that reads back as exactly the same float."""
    x = float(x)
    return "0" if x == 0 else repr(x)


def _vec(v) -> str:
    return " ".join(_num(x) for x in v)


def _quat_wxyz(R) -> np.ndarray:
    from ..rotations import matrix_to_quat

    return matrix_to_quat(R)


def _meta(vehicle: Vehicle) -> str:
    doc = vehicle_to_dict(vehicle)
    meta = {"format": _META_FORMAT, "name": vehicle.name, "description": vehicle.description,
            "body_order": list(vehicle.body_names), "surfaces": doc.get("surfaces", {}),
            "stroke": doc.get("stroke")}
    return json.dumps(meta, separators=(",", ":"))


def _indent(elem: ET.Element) -> None:
    ET.indent(elem, space="  ")


def _header(vehicle: Vehicle, fmt: str) -> str:
    from .._version import __version__

    lines = [
        f"{fmt} description of the vehicle {vehicle.name!r}, written by ornithopter {__version__}.",
        "Frames: world North-East-Down (z down, gravity +z); body frames x forward, y right, z down;",
        "a child body's frame sits on its joint axis at the joint (docs/conventions.md). SI units.",
    ]
    if fmt == "URDF":
        lines.append("Floating base: the root link is the floating base; attach a free flyer when loading "
                     "(Pinocchio: buildModelFromXML(text, JointModelFreeFlyer())).")
    return "\n".join(f"  {line}" for line in lines)


# --------------------------------------------------------------------------- MJCF out
def to_mjcf(vehicle: Vehicle) -> str:
    """The vehicle as an MJCF document (MuJoCo's XML), see the module docstring.

    Parameters
    ----------
    vehicle : Vehicle

    Returns
    -------
    str
        XML text; ``mujoco.MjModel.from_xml_string`` loads it.

    Examples
    --------
    >>> from ornithopter.vehicle import slow_hawk
    >>> text = to_mjcf(slow_hawk())
    >>> '<freejoint name="root" />' in text, '<joint name="theta11" type="hinge"' in text
    (True, True)
    >>> loads_mjcf(text) == slow_hawk()                  # an equal vehicle comes back
    True
    """
    root = ET.Element("mujoco", model=vehicle.name)
    ET.SubElement(root, "compiler", angle="radian", eulerseq="XYZ", autolimits="true")
    ET.SubElement(root, "option", gravity=f"0 0 {_num(_G)}")
    asset = ET.SubElement(root, "asset")
    world = ET.SubElement(root, "worldbody")
    surfaces_of: dict[str, list] = {}
    for s in vehicle.surfaces:
        surfaces_of.setdefault(s.body, []).append(s)
        verts, faces = surface_mesh(s)
        ET.SubElement(asset, "mesh", name=f"surface_{s.name}", vertex=_vec(verts.ravel()),
                      face=" ".join(str(int(i)) for i in faces.ravel()), inertia="shell")
    elems: dict[str, ET.Element] = {}
    for b in vehicle.bodies:
        parent_el = world if b.parent is None else elems[b.parent]
        attrs = {"name": b.name}
        if b.joint is not None:
            attrs["pos"] = _vec(b.joint.origin)
            if any(b.joint.rpy):
                attrs["euler"] = _vec(b.joint.rpy)  # eulerseq XYZ (fixed axes) = URDF rpy
        else:
            attrs["pos"] = "0 0 0"
        el = ET.SubElement(parent_el, "body", attrs)
        elems[b.name] = el
        if b.joint is None:
            ET.SubElement(el, "freejoint", name="root")
        else:
            ET.SubElement(el, "joint", name=b.joint.name, type="hinge", pos="0 0 0", axis=_vec(b.joint.axis))
        J = b.inertia
        ET.SubElement(el, "inertial", pos=_vec(b.com), mass=_num(b.mass),
                      fullinertia=_vec([J[0][0], J[1][1], J[2][2], J[0][1], J[0][2], J[1][2]]))
        visual = {"contype": "0", "conaffinity": "0", "mass": "0", "group": "1"}
        if b.name in surfaces_of:
            for s in surfaces_of[b.name]:
                ET.SubElement(el, "geom", name=f"surface_{s.name}", type="mesh", mesh=f"surface_{s.name}",
                              rgba="0.18 0.47 0.77 0.85", **visual)
        else:
            radii, axes = equivalent_ellipsoid(b.mass, b.inertia)
            ET.SubElement(el, "geom", name=f"shape_{b.name}", type="ellipsoid", size=_vec(radii),
                          pos=_vec(b.com), quat=_vec(_quat_wxyz(axes)), rgba="0.35 0.39 0.43 1", **visual)
    custom = ET.SubElement(root, "custom")
    ET.SubElement(custom, "text", name=_META_NAME, data=_meta(vehicle))
    _indent(root)
    body = ET.tostring(root, encoding="unicode")
    return f"<!--\n{_header(vehicle, 'MJCF')}\n-->\n{body}\n"


# --------------------------------------------------------------------------- URDF out
def _rpy_of(R) -> tuple[float, float, float]:
    """URDF roll-pitch-yaw (R = Rz(y) Ry(p) Rx(r)) of a rotation matrix."""
    R = np.asarray(R, dtype=float)
    sp = -R[2, 0]
    if abs(sp) < 1.0 - 1e-12:
        pitch = math.asin(sp)
        roll = math.atan2(R[2, 1], R[2, 2])
        yaw = math.atan2(R[1, 0], R[0, 0])
    else:  # gimbal lock: put everything in yaw
        pitch = math.copysign(math.pi / 2, sp)
        roll = 0.0
        yaw = math.atan2(-R[0, 1], R[1, 1])
    return roll, pitch, yaw


def to_urdf(vehicle: Vehicle) -> str:
    """The vehicle as a URDF document; the root link is the floating base (see the module docstring).

    Parameters
    ----------
    vehicle : Vehicle

    Returns
    -------
    str
        XML text; Pinocchio loads it with ``buildModelFromXML(text, JointModelFreeFlyer())``.
    """
    robot = ET.Element("robot", name=vehicle.name)
    surfaces_of: dict[str, list] = {}
    for s in vehicle.surfaces:
        surfaces_of.setdefault(s.body, []).append(s)
    for b in vehicle.bodies:
        link = ET.SubElement(robot, "link", name=b.name)
        inertial = ET.SubElement(link, "inertial")
        ET.SubElement(inertial, "origin", xyz=_vec(b.com), rpy="0 0 0")
        ET.SubElement(inertial, "mass", value=_num(b.mass))
        J = b.inertia
        ET.SubElement(inertial, "inertia", ixx=_num(J[0][0]), ixy=_num(J[0][1]), ixz=_num(J[0][2]),
                      iyy=_num(J[1][1]), iyz=_num(J[1][2]), izz=_num(J[2][2]))
        if b.name in surfaces_of:
            for s in surfaces_of[b.name]:
                le, te = surface_outline(s)
                n_hat = np.asarray(s.normal, dtype=float) / np.linalg.norm(s.normal)
                for k in range(le.shape[0] - 1):
                    mid_le, mid_te = 0.5 * (le[k] + le[k + 1]), 0.5 * (te[k] + te[k + 1])
                    ex = mid_te - mid_le                                   # chordwise
                    ey = 0.5 * (le[k + 1] + te[k + 1]) - 0.5 * (le[k] + te[k])   # spanwise
                    chord, width = np.linalg.norm(ex), np.linalg.norm(ey)
                    if chord < 1e-9 or width < 1e-9:
                        continue
                    ex = ex / chord
                    ez = np.cross(ex, ey)
                    ez = ez / np.linalg.norm(ez) if np.linalg.norm(ez) > 0 else n_hat
                    ey = np.cross(ez, ex)
                    R = np.column_stack([ex, ey, ez])
                    centre = 0.25 * (le[k] + le[k + 1] + te[k] + te[k + 1])
                    vis = ET.SubElement(link, "visual", name=f"surface_{s.name}_{k}")
                    ET.SubElement(vis, "origin", xyz=_vec(centre), rpy=_vec(_rpy_of(R)))
                    geo = ET.SubElement(vis, "geometry")
                    ET.SubElement(geo, "box", size=_vec([chord, width, _SURFACE_THICKNESS]))
        else:
            radii, axes = equivalent_ellipsoid(b.mass, b.inertia)
            vis = ET.SubElement(link, "visual", name=f"shape_{b.name}")
            ET.SubElement(vis, "origin", xyz=_vec(b.com), rpy=_vec(_rpy_of(axes)))
            geo = ET.SubElement(vis, "geometry")
            ET.SubElement(geo, "box", size=_vec(2.0 * radii))
    for b in vehicle.bodies[1:]:
        j = ET.SubElement(robot, "joint", name=b.joint.name, type="continuous")
        ET.SubElement(j, "parent", link=b.parent)
        ET.SubElement(j, "child", link=b.name)
        ET.SubElement(j, "origin", xyz=_vec(b.joint.origin), rpy=_vec(b.joint.rpy))
        ET.SubElement(j, "axis", xyz=_vec(b.joint.axis))
    meta = ET.SubElement(robot, _META_NAME, format=str(_META_FORMAT))
    meta.text = _meta(vehicle)
    _indent(robot)
    body = ET.tostring(robot, encoding="unicode")
    return f'<?xml version="1.0"?>\n<!--\n{_header(vehicle, "URDF")}\n-->\n{body}\n'


def save_mjcf(vehicle: Vehicle, path: str | os.PathLike) -> Path:
    """Write :func:`to_mjcf` to ``path`` (atomically); returns the path."""
    path = Path(path)
    atomic_write_text(path, to_mjcf(vehicle))
    return path


def save_urdf(vehicle: Vehicle, path: str | os.PathLike) -> Path:
    """Write :func:`to_urdf` to ``path`` (atomically); returns the path."""
    path = Path(path)
    atomic_write_text(path, to_urdf(vehicle))
    return path


# --------------------------------------------------------------------------- reading: shared
class _Reader:
    """Numbers and names from XML attributes, with errors naming the file and the element."""

    def __init__(self, file: str):
        self.file = file

    def error(self, where: str, value, rule: str) -> InputError:
        return InputError(where, value, rule, file=self.file)

    def numbers(self, el: ET.Element, attr: str, n: int, where: str, default=None) -> tuple[float, ...]:
        text = el.get(attr)
        if text is None:
            if default is None:
                raise self.error(f"{where}", InputError._NO_VALUE, f"attribute {attr!r} is required")
            return tuple(float(x) for x in default)
        parts = text.split()
        try:
            vals = tuple(float(x) for x in parts)
        except ValueError:
            raise self.error(f"{where} {attr}", text, f"must be {n} number(s)") from None
        if len(vals) != n:
            raise self.error(f"{where} {attr}", text, f"must be {n} number(s), got {len(vals)}")
        if not all(math.isfinite(v) for v in vals):
            raise self.error(f"{where} {attr}", text, "must be finite (no NaN or inf)")
        return vals

    def meta(self, text: str | None, where: str) -> dict | None:
        if not text:
            return None
        try:
            meta = json.loads(text)
        except json.JSONDecodeError as exc:
            raise self.error(where, text[:60], f"is not valid JSON ({exc})") from None
        if not isinstance(meta, dict) or meta.get("format") != _META_FORMAT or isinstance(meta.get("format"), bool):
            raise self.error(where, meta.get("format") if isinstance(meta, dict) else meta,
                             f"unknown ornithopter metadata format (this version reads format {_META_FORMAT})")
        for key, value in meta.items():
            if key not in _META_TYPES:
                raise self.error(f"{where}: {key}", value, unknown_key_rule(key, dict.fromkeys(_META_TYPES)))
            types, rule = _META_TYPES[key]
            if not isinstance(value, types) or isinstance(value, bool) and bool not in types:
                raise self.error(f"{where}: {key}", value, rule)
        order = meta.get("body_order")
        if order is not None:
            bad = next((i for i, n in enumerate(order) if not isinstance(n, str)), None)
            if bad is not None:
                raise self.error(f"{where}: body_order[{bad}]", order[bad], "must be a body name (a string)")
        return meta


def _assemble(reader: _Reader, name: str, bodies: list[Body], meta: dict | None) -> Vehicle:
    """Order the bodies (stored order when given and valid), add the metadata, validate."""
    by_name = {b.name: b for b in bodies}
    if meta and meta.get("body_order") and sorted(meta["body_order"]) == sorted(by_name):
        ordered = [by_name[n] for n in meta["body_order"]]
        pos = {b.name: i for i, b in enumerate(ordered)}
        if ordered[0].parent is None and all(b.parent is None or pos[b.parent] < pos[b.name] for b in ordered):
            bodies = ordered
    doc: dict[str, Any] = {"vehicle": {"name": (meta or {}).get("name", name)}}
    if meta and meta.get("description"):
        doc["vehicle"]["description"] = meta["description"]
    try:
        vehicle = Vehicle(name=doc["vehicle"]["name"], bodies=tuple(bodies),
                          description=doc["vehicle"].get("description", ""))
    except InputError as exc:
        raise exc.with_file(reader.file) from None
    if meta and (meta.get("surfaces") or meta.get("stroke")):
        full = vehicle_to_dict(vehicle)
        if meta.get("surfaces"):
            full["surfaces"] = meta["surfaces"]
        if meta.get("stroke"):
            full["stroke"] = meta["stroke"]
        try:
            vehicle = vehicle_from_dict(full)
        except InputError as exc:
            raise exc.with_key(f"{_META_NAME}: {exc.key}", file=reader.file) from None
    return vehicle


def _check_tree_size(reader: _Reader, element: str, count: int) -> None:
    """Refuse more bodies than the ``bodies`` limit, before any is read."""
    lim = LIMITS["bodies"]
    if count > lim.high:
        raise reader.error(element, count, f"more than {int(lim.high)} bodies (limit 'bodies', docs/inputs.md); "
                           f"{lim.fix}")


def _check_depth(reader: _Reader, where: str, depth: int) -> None:
    """Refuse a body deeper below the root than the ``tree_depth`` limit."""
    lim = LIMITS["tree_depth"]
    if depth > lim.high:
        raise reader.error(where, depth, f"the body is {depth} joints below the root: more than {int(lim.high)} "
                           f"(limit 'tree_depth', docs/inputs.md); {lim.fix}")


def _make_body(reader: _Reader, where: str, name: str, mass: float, com, inertia, parent=None, joint=None) -> Body:
    try:
        return Body(name=name, mass=mass, com=tuple(com), inertia=tuple(tuple(r) for r in inertia),
                    parent=parent, joint=joint, _key=where)
    except InputError as exc:
        raise exc.with_file(reader.file) from None


def _make_joint(reader: _Reader, where: str, name, axis, origin, rpy) -> RevoluteJoint:
    try:
        return RevoluteJoint(name=name, axis=tuple(axis), origin=tuple(origin), rpy=tuple(rpy), _key=where)
    except InputError as exc:
        raise exc.with_file(reader.file) from None


def _parse(text: str, file: str) -> ET.Element:
    """The XML element tree of ``text``, read by defusedxml: no DTD entities, no external references."""
    try:
        return _safe_fromstring(text)
    except ET.ParseError as exc:
        raise InputError.rule_only("", f"malformed XML: {exc}", file=file) from None
    except DefusedXmlException as exc:
        raise InputError.rule_only("", f"refused XML: {exc} (entity declarations and external references "
                                   "are not read)", file=file) from None


# --------------------------------------------------------------------------- reading: MJCF
def _axis_angle_R(axis, angle) -> np.ndarray:
    from ..rotations import axis_angle_matrix

    a = np.asarray(axis, dtype=float)
    return axis_angle_matrix(a / np.linalg.norm(a), angle)


def _quat_R(q) -> np.ndarray:
    from ..rotations import quat_to_matrix

    return quat_to_matrix(q)


class _MJCF(_Reader):
    def __init__(self, file: str, root: ET.Element):
        super().__init__(file)
        comp = root.find("compiler")
        angle = "degree" if comp is None else comp.get("angle", "degree")
        if angle not in ("degree", "radian"):
            raise self.error("<compiler> angle", angle, "must be 'degree' or 'radian'")
        self.scale = math.pi / 180.0 if angle == "degree" else 1.0
        self.eulerseq = "xyz" if comp is None else comp.get("eulerseq", "xyz")
        if len(self.eulerseq) != 3 or any(c not in "xyzXYZ" for c in self.eulerseq):
            raise self.error("<compiler> eulerseq", self.eulerseq, "must be three of x, y, z, X, Y, Z")
        if comp is not None and comp.get("coordinate", "local") != "local":
            raise self.error("<compiler> coordinate", comp.get("coordinate"), "only local coordinates are read")
        self.joint_defaults: dict[str, str] = {}
        for d in root.iter("default"):
            for j in d.findall("joint"):
                if d.get("class") not in (None, "main"):
                    continue  # only used through class attributes, which are rejected
                self.joint_defaults.update(j.attrib)

    def orientation(self, el: ET.Element, where: str) -> tuple[np.ndarray, tuple[float, float, float] | None]:
        """Rotation of an element's frame (and its URDF rpy when given exactly as fixed-axes XYZ euler)."""
        given = [k for k in ("quat", "axisangle", "euler", "xyaxes", "zaxis") if k in el.attrib]
        if len(given) > 1:
            raise self.error(f"{where}", given, "give at most one of quat, axisangle, euler, xyaxes, zaxis")
        if not given:
            return np.eye(3), (0.0, 0.0, 0.0)
        k = given[0]
        if k == "quat":
            q = self.numbers(el, "quat", 4, where)
            if np.linalg.norm(q) == 0:
                raise self.error(f"{where} quat", el.get("quat"), "quaternion must be non-zero")
            return _quat_R(q), None
        if k == "axisangle":
            a = self.numbers(el, "axisangle", 4, where)
            if np.linalg.norm(a[:3]) == 0:
                raise self.error(f"{where} axisangle", el.get("axisangle"), "axis must be non-zero")
            return _axis_angle_R(a[:3], a[3] * self.scale), None
        if k == "euler":
            e = [x * self.scale for x in self.numbers(el, "euler", 3, where)]
            R = np.eye(3)
            for ch, ang in zip(self.eulerseq, e):
                Ri = _axis_angle_R(np.eye(3)["xyz".index(ch.lower())], ang)
                R = R @ Ri if ch.islower() else Ri @ R
            exact = tuple(e) if self.eulerseq == "XYZ" else None
            return R, exact
        if k == "xyaxes":
            v = np.array(self.numbers(el, "xyaxes", 6, where))
            x, y = v[:3], v[3:]
            if np.linalg.norm(x) == 0:
                raise self.error(f"{where} xyaxes", el.get("xyaxes"), "x axis must be non-zero")
            x = x / np.linalg.norm(x)
            y = y - (y @ x) * x
            if np.linalg.norm(y) < 1e-12:
                raise self.error(f"{where} xyaxes", el.get("xyaxes"), "y axis must not be parallel to x")
            y = y / np.linalg.norm(y)
            return np.column_stack([x, y, np.cross(x, y)]), None
        z = np.array(self.numbers(el, "zaxis", 3, where))
        if np.linalg.norm(z) == 0:
            raise self.error(f"{where} zaxis", el.get("zaxis"), "axis must be non-zero")
        z = z / np.linalg.norm(z)
        e3 = np.array([0.0, 0.0, 1.0])
        c = float(e3 @ z)
        axis = np.cross(e3, z)
        if np.linalg.norm(axis) < 1e-12:
            return (np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])), None
        return _axis_angle_R(axis, math.atan2(np.linalg.norm(axis), c)), None

    def inertial(self, body: ET.Element, where: str):
        inert = body.findall("inertial")
        if not inert:
            raise self.error(where, InputError._NO_VALUE,
                             "has no <inertial> element (inertia computed from geoms is not read; give "
                             "<inertial pos=... mass=... fullinertia=...>)")
        el = inert[0]
        w = f"{where}/<inertial>"
        self.no_class(el, w)
        com = self.numbers(el, "pos", 3, w)
        mass = self.numbers(el, "mass", 1, w)[0]
        R, _ = self.orientation(el, w)
        if "fullinertia" in el.attrib and "diaginertia" in el.attrib:
            raise self.error(w, ["diaginertia", "fullinertia"], "give one of diaginertia and fullinertia")
        if "fullinertia" in el.attrib:
            a = self.numbers(el, "fullinertia", 6, w)
            J = np.array([[a[0], a[3], a[4]], [a[3], a[1], a[5]], [a[4], a[5], a[2]]])
        elif "diaginertia" in el.attrib:
            J = np.diag(self.numbers(el, "diaginertia", 3, w))
        else:
            raise self.error(w, InputError._NO_VALUE, "needs diaginertia or fullinertia")
        if not np.array_equal(R, np.eye(3)):
            J = R @ J @ R.T
            J = 0.5 * (J + J.T)
        return mass, np.asarray(com), J

    def no_class(self, el: ET.Element, where: str) -> None:
        for attr in ("class", "childclass"):
            if attr in el.attrib:
                raise self.error(f"{where} {attr}", el.get(attr),
                                 "default classes are not read; write the attributes out on the element")


def loads_mjcf(text: str, *, file: str = "<mjcf>") -> Vehicle:
    """Read a vehicle from MJCF text (a revolute tree; see the module docstring for what is accepted).

    Raises
    ------
    InputError
        Naming the file and the element, for anything that is not a hinge tree
        with explicit inertias.
    """
    root = _parse(text, file)
    if root.tag != "mujoco":
        raise InputError("", root.tag, "an MJCF file's root element must be <mujoco>", file=file)
    rd = _MJCF(file, root)
    for tag in ("include", "frame", "replicate", "attach"):
        el = next(root.iter(tag), None)
        if el is not None:
            raise rd.error(f"<{tag}>", el.attrib.get("name", el.attrib.get("file", "")),
                           f"<{tag}> is not read; expand it into plain bodies")
    worlds = root.findall("worldbody")
    tops = [b for w in worlds for b in w.findall("body")]
    if len(tops) != 1:
        raise rd.error("<worldbody>", [b.get("name") for b in tops],
                       "must hold exactly one body, the root of the tree (the floating base)")
    meta = None
    for c in root.findall("custom"):
        for t in c.findall("text"):
            if t.get("name") == _META_NAME:
                meta = rd.meta(t.get("data"), f'<text name="{_META_NAME}">')
    _check_tree_size(rd, "<body>", sum(1 for _ in root.iter("body")))
    bodies: list[Body] = []

    def visit(el: ET.Element, parent: str | None, parent_shift: np.ndarray) -> np.ndarray:
        """Read one body; returns the shift of its children's frames."""
        name = el.get("name")
        if not name:
            raise rd.error("<body>", InputError._NO_VALUE, "every body needs a name")
        where = f'<body name="{name}">'
        rd.no_class(el, where)
        pos = np.array(rd.numbers(el, "pos", 3, where, default=(0.0, 0.0, 0.0)))
        R, exact_rpy = rd.orientation(el, where)
        joints = el.findall("joint") + el.findall("freejoint")
        mass, com, J = rd.inertial(el, where)
        if parent is None:
            for j in joints:
                jt = "free" if j.tag == "freejoint" else j.get("type", rd.joint_defaults.get("type", "hinge"))
                if jt != "free":
                    raise rd.error(f'{where}/<joint name="{j.get("name", "")}">', jt,
                                   "the root body may carry only a free joint (it is the floating base)")
            if len(joints) > 1:
                raise rd.error(where, [j.get("name") for j in joints], "the root body may carry one free joint")
            # the root's placement in the world (pos, orientation) is an initial state, not part of the vehicle
            bodies.append(_make_body(rd, where, name, mass, com, J))
            shift = np.zeros(3)
        else:
            if len(joints) != 1:
                rule = ("has no joint (welded bodies are not read; merge it into its parent)" if not joints
                        else "has several joints (one hinge per body is read)")
                raise rd.error(where, [j.get("name") for j in joints] or InputError._NO_VALUE, rule)
            j = joints[0]
            jname = j.get("name")
            jwhere = f'{where}/<joint name="{jname or ""}">'
            rd.no_class(j, jwhere)
            attrs = dict(rd.joint_defaults)
            attrs.update(j.attrib)
            jt = "free" if j.tag == "freejoint" else attrs.get("type", "hinge")
            if jt != "hinge":
                raise rd.error(f"{jwhere} type", jt, "only hinge joints are read (a revolute tree)")
            if not jname:
                raise rd.error(jwhere, InputError._NO_VALUE, "every hinge needs a name (the joint-angle name)")
            jel = ET.Element("joint", attrs)
            for attr in ("ref", "armature"):
                if attr in attrs and float(attrs[attr]) != 0.0:
                    rule = ("a non-zero reference angle is not read (the file's pose must be the zero angle)"
                            if attr == "ref" else "armature (rotor inertia) is not part of this model")
                    raise rd.error(f"{jwhere} {attr}", attrs[attr], rule)
            axis = rd.numbers(jel, "axis", 3, jwhere, default=(0.0, 0.0, 1.0))
            jpos = np.array(rd.numbers(jel, "pos", 3, jwhere, default=(0.0, 0.0, 0.0)))
            # our child frame sits on the joint: move it by jpos (body axes) and shift what is given in it
            origin = pos + R @ jpos - parent_shift
            rpy = exact_rpy if exact_rpy is not None else _rpy_of(R)
            joint = _make_joint(rd, jwhere, jname, axis, origin, rpy)
            bodies.append(_make_body(rd, where, name, mass, com - jpos, J, parent=parent, joint=joint))
            shift = jpos
        return shift

    # depth first, parents before children, in file order (an explicit stack: no recursion)
    stack: list[tuple[ET.Element, str | None, np.ndarray, int]] = [(tops[0], None, np.zeros(3), 0)]
    while stack:
        el, parent, parent_shift, depth = stack.pop()
        _check_depth(rd, f'<body name="{el.get("name", "")}">', depth)
        shift = visit(el, parent, parent_shift)
        stack.extend((c, el.get("name"), shift, depth + 1) for c in reversed(el.findall("body")))
    return _assemble(rd, root.get("model", "mjcf_vehicle"), bodies, meta)


# --------------------------------------------------------------------------- reading: URDF
def loads_urdf(text: str, *, file: str = "<urdf>") -> Vehicle:
    """Read a vehicle from URDF text (a revolute tree; the root link is the floating base).

    Raises
    ------
    InputError
        Naming the file and the element, for anything that is not a tree of
        ``revolute`` / ``continuous`` joints with inertial links.
    """
    root = _parse(text, file)
    if root.tag != "robot":
        raise InputError("", root.tag, "a URDF file's root element must be <robot>", file=file)
    rd = _Reader(file)
    _check_tree_size(rd, "<link>", len(root.findall("link")))
    links = {}
    for el in root.findall("link"):
        name = el.get("name")
        if not name:
            raise rd.error("<link>", InputError._NO_VALUE, "every link needs a name")
        if name in links:
            raise rd.error(f'<link name="{name}">', name, "duplicate link name")
        links[name] = el
    joints = root.findall("joint")
    child_of: dict[str, ET.Element] = {}
    children: dict[str, list[ET.Element]] = {}
    for j in joints:
        jn = j.get("name", "")
        where = f'<joint name="{jn}">'
        p, c = j.find("parent"), j.find("child")
        if p is None or c is None or not p.get("link") or not c.get("link"):
            raise rd.error(where, InputError._NO_VALUE, "needs <parent link=...> and <child link=...>")
        for el, role in ((p, "parent"), (c, "child")):
            if el.get("link") not in links:
                raise rd.error(f"{where}/<{role}> link", el.get("link"), f"no such link (links are {sorted(links)})")
        if c.get("link") in child_of:
            raise rd.error(f"{where}/<child> link", c.get("link"), "a link can be the child of only one joint")
        child_of[c.get("link")] = j
        children.setdefault(p.get("link"), []).append(j)
    roots = [n for n in links if n not in child_of]
    if len(roots) != 1:
        raise rd.error("<robot>", roots, "exactly one link must be no joint's child (the floating base)")
    base = roots[0]
    # a massless 'world' link on a floating joint: the floating base is its child
    if links[base].find("inertial") is None and len(children.get(base, [])) == 1 \
            and children[base][0].get("type") == "floating":
        base = children[base][0].find("child").get("link")

    def inertial(name: str):
        el = links[name]
        where = f'<link name="{name}">'
        inert = el.find("inertial")
        if inert is None:
            raise rd.error(where, InputError._NO_VALUE,
                           "has no <inertial> (massless links are not read; merge them into their parent)")
        w = f"{where}/<inertial>"
        org = inert.find("origin")
        xyz = rd.numbers(org, "xyz", 3, f"{w}/<origin>", (0, 0, 0)) if org is not None else (0.0, 0.0, 0.0)
        rpy = rd.numbers(org, "rpy", 3, f"{w}/<origin>", (0, 0, 0)) if org is not None else (0.0, 0.0, 0.0)
        m_el = inert.find("mass")
        if m_el is None:
            raise rd.error(w, InputError._NO_VALUE, "needs <mass value=...>")
        mass = rd.numbers(m_el, "value", 1, f"{w}/<mass>")[0]
        i_el = inert.find("inertia")
        if i_el is None:
            raise rd.error(w, InputError._NO_VALUE, "needs <inertia ixx=... ixy=... ixz=... iyy=... iyz=... izz=...>")
        g = {k: rd.numbers(i_el, k, 1, f"{w}/<inertia>")[0] for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")}
        J = np.array([[g["ixx"], g["ixy"], g["ixz"]], [g["ixy"], g["iyy"], g["iyz"]], [g["ixz"], g["iyz"], g["izz"]]])
        if any(rpy):
            R = rpy_matrix(rpy)
            J = R @ J @ R.T
            J = 0.5 * (J + J.T)
        return where, mass, xyz, J

    meta_el = root.find(_META_NAME)
    meta = rd.meta(meta_el.text if meta_el is not None else None, f"<{_META_NAME}>")
    bodies: list[Body] = []
    order: list[str] = []

    stack = [(base, 0)]  # depth first from the base (an explicit stack: no recursion)
    while stack:
        name, depth = stack.pop()
        _check_depth(rd, f'<link name="{name}">', depth)
        order.append(name)
        stack.extend((j.find("child").get("link"), depth + 1) for j in reversed(children.get(name, [])))
    # the file's link order when it lists every parent before its children, else depth first
    file_order = [n for n in links if n in set(order)]
    pos = {n: i for i, n in enumerate(file_order)}
    if file_order and file_order[0] == base and all(
            n == base or pos[child_of[n].find("parent").get("link")] < pos[n] for n in file_order):
        order = file_order
    for name in order:
        where, mass, com, J = inertial(name)
        if name == base:
            bodies.append(_make_body(rd, where, name, mass, com, J))
            continue
        j = child_of[name]
        jn = j.get("name")
        jwhere = f'<joint name="{jn or ""}">'
        jt = j.get("type")
        if jt not in ("revolute", "continuous"):
            hint = " (merge fixed links into their parent)" if jt == "fixed" else ""
            raise rd.error(f"{jwhere} type", jt, f"only revolute and continuous joints are read{hint}")
        if not jn:
            raise rd.error(jwhere, InputError._NO_VALUE, "every joint needs a name (the joint-angle name)")
        org = j.find("origin")
        xyz = rd.numbers(org, "xyz", 3, f"{jwhere}/<origin>", (0, 0, 0)) if org is not None else (0.0, 0.0, 0.0)
        rpy = rd.numbers(org, "rpy", 3, f"{jwhere}/<origin>", (0, 0, 0)) if org is not None else (0.0, 0.0, 0.0)
        ax = j.find("axis")
        axis = rd.numbers(ax, "xyz", 3, f"{jwhere}/<axis>", (1, 0, 0)) if ax is not None else (1.0, 0.0, 0.0)
        joint = _make_joint(rd, jwhere, jn, axis, xyz, rpy)
        parent = j.find("parent").get("link")
        bodies.append(_make_body(rd, where, name, mass, com, J, parent=parent, joint=joint))
    return _assemble(rd, root.get("name", "urdf_vehicle"), bodies, meta)


# --------------------------------------------------------------------------- files
def loads_xml_vehicle(text: str, *, file: str = "<xml>") -> Vehicle:
    """Read MJCF or URDF text, telling them apart by the root element (``<mujoco>`` or ``<robot>``)."""
    root = _parse(text, file)
    if root.tag == "mujoco":
        return loads_mjcf(text, file=file)
    if root.tag == "robot":
        return loads_urdf(text, file=file)
    raise InputError("", f"<{root.tag}>", "the root element must be <mujoco> (MJCF) or <robot> (URDF)", file=file)


def _read(path) -> tuple[str, str]:
    path = Path(path)
    return read_text(path, "vehicle file"), str(path)


def load_mjcf(path: str | os.PathLike) -> Vehicle:
    """Read a vehicle from an MJCF file (see :func:`loads_mjcf`)."""
    text, file = _read(path)
    return loads_mjcf(text, file=file)


def load_urdf(path: str | os.PathLike) -> Vehicle:
    """Read a vehicle from a URDF file (see :func:`loads_urdf`)."""
    text, file = _read(path)
    return loads_urdf(text, file=file)
