"""The vehicle-file schema: every table, key, type, rule and default of a vehicle TOML file, in one place.

The tables are pydantic models built from the same building blocks as the
scenario and study schemas (:mod:`ornithopter.validation`), every number
bounded by its range in :data:`ornithopter.limits.LIMITS`; a broken rule is
an :class:`~ornithopter.errors.InputError` naming the key path, the value and
the rule, worded as for a scenario key. The checked document then builds the
:mod:`~ornithopter.vehicle.description` dataclasses, which add the physical
checks (inertia tensors symmetric, positive definite, obeying the triangle
inequality; surfaces with a span; the tree and its mass matrix).

>>> from ornithopter.vehicle import DEFAULT_VEHICLE_FILE
>>> import tomllib
>>> doc = tomllib.loads(DEFAULT_VEHICLE_FILE.read_text(encoding="utf-8"))
>>> vehicle_from_dict(doc).joint_names
('theta11', 'theta12', 'theta13', 'theta23')
>>> doc["bodies"]["left_wing"]["mass"] = -0.04
>>> vehicle_from_dict(doc)
Traceback (most recent call last):
...
ornithopter.errors.InputError: bodies.left_wing.mass = -0.04: mass must be positive
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Annotated, Any

from pydantic import BeforeValidator, Field, ValidationError, model_validator

from ..errors import InputError
from ..validation import Bounded, Matrix3, StrictTable, Text, Vector, first_error, input_error
from ..validation import rule as _rule
from .description import Body, LiftingSurface, ParasiteDrag, RevoluteJoint, Station, Stroke, Vehicle

__all__ = ["VehicleDocument", "validate_vehicle_document", "vehicle_from_dict", "vehicle_to_dict"]

# Every number of a vehicle file, with its range from ornithopter.limits.LIMITS.
Mass = Bounded("mass", "positive", label="mass")
Chord = Bounded("chord", "non-negative", label="chord")
Angle = Bounded("angle")
TwistGain = Bounded("twist_gain")
Amplitude = Bounded("stroke_amplitude", "non-negative", label="amplitude")
Frequency = Bounded("frequency", "positive", label="frequency")
Position = Vector("length")
Direction = Vector("direction")
Angles = Vector("angle")
Inertia = Matrix3("inertia")
NonNegative = Bounded("parameter", "non-negative")


def _list(value):
    if not isinstance(value, list):
        raise _rule("must be a list")
    return value


def _joint_names(value):
    _list(value)
    for i, name in enumerate(value):
        if not isinstance(name, str):
            raise _rule("must be a string", index=i)
    return tuple(value)


def _tables(what: str, non_empty: bool):
    def check(value):
        if not isinstance(value, dict) or (non_empty and not value):
            raise _rule(f"must be a {'non-empty ' if non_empty else ''}table of {what} tables")
        return value

    return BeforeValidator(check)


class _Table(StrictTable):
    """A strict vehicle-file table."""


class VehicleTable(_Table):
    """``[vehicle]``: name and description."""

    name: Text = Field(description="vehicle name (required): letters, digits, '_' and '-'")
    description: Text = Field("", description="free text")


class JointTable(_Table):
    """``joint = {...}`` of a child body: the revolute joint to its parent."""

    name: Text = Field(description="name of the joint angle, unique in the vehicle (required)")
    axis: Direction = Field(description="rotation axis in the child frame [-] (required, non-zero)")
    origin: Position = Field(description="joint location in the parent frame [m] (required)")
    rpy: Angles = Field((0.0, 0.0, 0.0), description="child frame orientation at zero angle [rad]")


class BodyTable(_Table):
    """``[bodies.NAME]``: one rigid body (the first listed is the root)."""

    mass: Mass = Field(description="mass [kg] (required)")
    com: Position = Field(description="centre of mass in the body frame [m] (required)")
    inertia: Inertia = Field(description="inertia tensor about the centre of mass, body frame [kg m^2] (required)")
    parent: Text | None = Field(None, description="parent body (absent for the root)")
    joint: JointTable | None = Field(None, description="joint to the parent (exactly when there is a parent)")

    @model_validator(mode="after")
    def _joint_with_parent(self):
        if self.parent is not None and self.joint is None:
            raise _rule("a body with a parent needs a joint table", index="joint", no_value=True)
        return self


class StationTable(_Table):
    """``stations = [{...}, ...]`` of a surface: one spanwise station, root to tip."""

    position: Position = Field(description="quarter-chord point in the body frame [m] (required)")
    chord: Chord = Field(description="local chord [m] (required; zero allowed at a pointed tip)")
    incidence: Angle = Field(0.0, description="local section pitch, leading edge up [rad]")


class SurfaceTable(_Table):
    """``[surfaces.NAME]``: a lifting surface fixed to a body."""

    body: Text = Field(description="the body carrying it (required)")
    stations: Annotated[list[StationTable], BeforeValidator(_list)] = Field(
        description="at least two stations, root to tip (required)")
    chord_direction: Direction = Field((-1.0, 0.0, 0.0), description="leading to trailing edge, body frame [-]")
    normal: Direction = Field((0.0, 0.0, -1.0), description="lift-positive normal, body frame [-]")
    zero_lift_angle: Angle = Field(0.0, description="section zero-lift angle of attack [rad]")
    twist_gain: TwistGain = Field(0.0, description="passive twist gain [s]")


class StrokeTable(_Table):
    """``[stroke]``: the vehicle's default flapping stroke."""

    joints: Annotated[tuple[str, ...], BeforeValidator(_joint_names)] = Field(
        description="the flapping joint angles (required)")
    amplitude: Amplitude = Field(description="half the peak-to-peak stroke [rad] (required)")
    bias: Angle = Field(0.0, description="mean stroke angle [rad]")
    frequency: Frequency = Field(1.0, description="nominal flapping frequency [Hz]")


class ParasiteDragTable(_Table):
    """``[parasite_drag]``: the fuselage's parasite drag, ½ ρ |u|² S_f C_D,f along the relative air velocity."""

    frontal_area: NonNegative = Field(description="frontal (reference) area S_f [m^2] (required)")
    drag_coefficient: NonNegative = Field(description="drag coefficient C_D,f on that area [-] (required)")
    point: Position = Field((0.0, 0.0, 0.0), description="where the drag acts, root body frame [m]")


class VehicleDocument(_Table):
    """A whole vehicle document: ``[vehicle]``, ``[bodies.*]``, optional ``[surfaces.*]`` and ``[stroke]``."""

    vehicle: VehicleTable
    bodies: Annotated[dict[str, BodyTable], _tables("body", non_empty=True)]
    surfaces: Annotated[dict[str, SurfaceTable], _tables("surface", non_empty=False)] = Field(default_factory=dict)
    stroke: StrokeTable | None = None
    parasite_drag: ParasiteDragTable | None = None


def _plain(value):
    """Mappings as dicts, all the way down (pydantic's strict tables take dicts)."""
    if isinstance(value, Mapping):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_plain(v) for v in value]
    return value


def validate_vehicle_document(doc: Mapping[str, Any]) -> VehicleDocument:
    """Check a parsed vehicle document (nested dicts, as TOML gives) against the schema.

    Returns
    -------
    VehicleDocument
        With every default filled in.

    Raises
    ------
    InputError
        For the first problem found (no file named: the caller adds it).
    """
    if not isinstance(doc, Mapping):
        raise InputError("", doc, "must be a table")
    doc = _plain(doc)
    try:
        return VehicleDocument.model_validate(doc)
    except ValidationError as exc:
        raise input_error(first_error(exc.errors()), doc, VehicleDocument) from None


def vehicle_from_dict(doc: Mapping[str, Any]) -> Vehicle:
    """Build a :class:`Vehicle` from a parsed TOML document (nested dicts).

    The document is checked against :class:`VehicleDocument`, then the
    dataclasses check the physics (inertia tensors, surfaces, the tree, the
    mass matrix).

    Raises
    ------
    InputError
        For any unknown or missing key, wrong type, or value breaking a rule.
    """
    d = validate_vehicle_document(doc)
    bodies = []
    for name, b in d.bodies.items():
        key = f"bodies.{name}"
        joint = None
        if b.joint is not None:
            j = b.joint
            joint = RevoluteJoint(name=j.name, axis=j.axis, origin=j.origin, rpy=j.rpy, _key=f"{key}.joint")
        bodies.append(Body(name=name, mass=b.mass, com=b.com, inertia=b.inertia, parent=b.parent, joint=joint,
                           _key=key))
    surfaces = []
    for name, s in d.surfaces.items():
        key = f"surfaces.{name}"
        stations = tuple(Station(position=st.position, chord=st.chord, incidence=st.incidence,
                                 _key=f"{key}.stations[{i}]") for i, st in enumerate(s.stations))
        surfaces.append(LiftingSurface(name=name, body=s.body, stations=stations, chord_direction=s.chord_direction,
                                       normal=s.normal, zero_lift_angle=s.zero_lift_angle, twist_gain=s.twist_gain,
                                       _key=key))
    stroke = None
    if d.stroke is not None:
        st = d.stroke
        stroke = Stroke(joints=st.joints, amplitude=st.amplitude, bias=st.bias, frequency=st.frequency)
    drag = None
    if d.parasite_drag is not None:
        pd = d.parasite_drag
        drag = ParasiteDrag(frontal_area=pd.frontal_area, drag_coefficient=pd.drag_coefficient, point=pd.point)
    return Vehicle(name=d.vehicle.name, description=d.vehicle.description, bodies=tuple(bodies),
                   surfaces=tuple(surfaces), stroke=stroke, parasite_drag=drag)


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
    if vehicle.parasite_drag is not None:
        pd = vehicle.parasite_drag
        doc["parasite_drag"] = {"frontal_area": pd.frontal_area, "drag_coefficient": pd.drag_coefficient,
                                "point": list(pd.point)}
    return doc
