"""The parameter registry: every named parameter of a scenario, read and changed by one set of rules.

A parameter is named in one of three vocabularies:

* **trim parameters** (:data:`TRIM_PARAMETERS`): ``wing.incidence``,
  ``wing.twist_gain``, ``stroke.amplitude``, ``stroke.bias``, ``joint.<name>``,
  ``aero.<parameter>`` — what a scenario's ``[trim].free`` may name;
* **flight conditions** (:data:`CONDITIONS`): ``flight.airspeed``,
  ``flight.climb_rate``, ``flight.altitude``, ``stroke.frequency``, ``stroke.phase``;
* **vehicle fields**: a path into the vehicle file (``docs/vehicle-files.md``)
  with ``[k]`` for a component:

  ==========================================  =========================================================
  path                                        field
  ==========================================  =========================================================
  ``bodies.<body>.mass``                      mass [kg]
  ``bodies.<body>.com``, ``.com[k]``          centre of mass (body frame) [m]
  ``bodies.<body>.inertia``, ``[i][j]``       inertia about the CG [kg m²] (``[i][j]`` sets ij and ji)
  ``bodies.<body>.joint.origin[k]``           joint origin in the parent frame [m] (also ``origin``)
  ``bodies.<body>.joint.rpy[k]``              joint frame roll-pitch-yaw [rad]
  ``surfaces.<surface>.chord``                chord of every station [m]
  ``surfaces.<surface>.incidence``            incidence of every station [rad]
  ``surfaces.<surface>.position[k]``          component k of every station position [m] (span: ``[1]``)
  ``surfaces.<surface>.stations[n].<field>``  one station's ``chord``, ``incidence`` or ``position[k]``
  ``surfaces.<surface>.twist_gain``           passive twist gain [s]
  ``surfaces.<surface>.zero_lift_angle``      zero-lift angle [rad]
  ==========================================  =========================================================

Every consumer — the flight setup (trim parameter values), the trim, studies,
identification and linearization — goes through the same two verbs:

* :func:`get` reads a parameter's value in a scenario;
* :func:`with_values` returns the scenario with new values, ``set`` (the value
  replaces the field) or ``scale`` (the value multiplies every element the name
  covers).

One rule for each edge case:

* ``wing.incidence`` is an *offset* added to the incidence of every station of
  the stroke surfaces (the lifting surfaces carried by the bodies of the stroke
  joints): its value in any scenario is 0 (the scenario's vehicle already holds
  any earlier change), so it can be set but not scaled.
* ``wing.twist_gain`` is the twist gain of the stroke surfaces: its value is
  theirs (they must agree), and setting it sets all of them.
* ``wing.*`` on a vehicle with no lifting surface on its stroke bodies, or
  without a ``[stroke]``, is refused (no surface is changed in its place).
* ``joint.<name>`` is a held joint's angle (0 for a joint the scenario does not
  hold); a flapping joint follows the stroke and is refused.
* ``aero.<parameter>`` is a numeric parameter of the scenario's aerodynamic model.
* A vector or matrix vehicle field takes ``scale``, or a component to ``set``;
  a path naming several different values (every station) takes ``scale``; the
  value 0 cannot be scaled.

>>> from ornithopter.scenario import default_scenario
>>> sc = default_scenario()
>>> get(sc, "joint.theta13"), get(sc, "flight.airspeed")
(-0.3491, 5.0)
>>> round(with_values(sc, {"bodies.fuselage.mass": 1.1}, mode="scale").vehicle.body("fuselage").mass, 6)
0.372856
>>> with_values(sc, {"stroke.amplitude": 0.6}).amplitude
0.6
>>> [p.pattern for p in TRIM_PARAMETERS]
['wing.incidence', 'wing.twist_gain', 'stroke.amplitude', 'stroke.bias', 'joint.<name>', 'aero.<parameter>']
>>> resolve(sc, "bodies.fuselage.masss")
Traceback (most recent call last):
...
ornithopter.errors.InputError: name = 'bodies.fuselage.masss': unknown body field (fields: com, inertia, joint, mass)
"""

from __future__ import annotations

import copy
import dataclasses
import math
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from ..errors import InputError
from ..vehicle import vehicle_from_dict, vehicle_to_dict

__all__ = ["TrimParameter", "TRIM_PARAMETERS"]

#: Flight-condition names: name -> Scenario argument.
CONDITIONS = {"flight.airspeed": "airspeed", "flight.climb_rate": "climb_rate", "flight.altitude": "altitude",
              "stroke.frequency": "frequency", "stroke.phase": "phase"}

#: How a value is applied: it replaces the field (``set``) or multiplies it (``scale``).
MODES = ("set", "scale")


@dataclass(frozen=True)
class TrimParameter:
    """One kind of trim parameter.

    Attributes
    ----------
    pattern : str
        The name, or its form with a placeholder (``joint.<name>``).
    unit : str
    description : str
    start : callable
        ``start(scenario, suffix)``: the trim's starting value when ``[trim].initial`` gives none
        (``scenario`` needs ``amplitude``, ``bias``, ``hold`` and ``aero_parameters``).
    check : callable
        ``check(vehicle, suffix, params_type)``: None when the name is valid, else the rule it breaks.
    """

    pattern: str
    unit: str
    description: str
    start: Callable[[Any, str], float]
    check: Callable[[Any, str, Any], str | None] = dataclasses.field(
        default=lambda vehicle, suffix, params_type: None)

    @property
    def prefix(self) -> str:
        """The part of the name before any placeholder (``joint.`` for ``joint.<name>``)."""
        return self.pattern.split("<")[0]


def stroke_surfaces(vehicle) -> list:
    """The lifting surfaces carried by the bodies of the stroke joints (empty without a ``[stroke]``)."""
    stroke = vehicle.stroke
    if stroke is None:
        return []
    bodies = {b.name for b in vehicle.bodies[1:] if b.joint.name in stroke.joints}
    return [s for s in vehicle.surfaces if s.body in bodies]


def _check_wing(vehicle, suffix: str, params_type) -> str | None:
    if vehicle.stroke is None:
        return "the vehicle has no [stroke]: no wing surfaces to change"
    if not stroke_surfaces(vehicle):
        return (f"no lifting surface is carried by the stroke bodies (joints {list(vehicle.stroke.joints)}): "
                "no wing surfaces to change")
    return None


def _check_joint(vehicle, joint: str, params_type) -> str | None:
    if joint not in vehicle.joint_names:
        return f"unknown joint (joints are {list(vehicle.joint_names)})"
    if vehicle.stroke is not None and joint in vehicle.stroke.joints:
        return "a flapping joint follows the stroke and cannot be a trim parameter (use stroke.amplitude or stroke.bias)"
    return None


def _check_aero(vehicle, name: str, params_type) -> str | None:
    names = {f.name for f in dataclasses.fields(params_type)} if params_type is not None else set()
    if name not in names:
        return f"not a parameter of this aerodynamic model (parameters: {sorted(names)})"
    return None


#: Every kind of trim parameter, in the order the documentation lists them.
TRIM_PARAMETERS = (
    TrimParameter("wing.incidence", "rad", "added to the incidence of every station of the surfaces carried by the "
                  "stroke bodies (starting value 0.2)", start=lambda sc, _: 0.2, check=_check_wing),
    TrimParameter("wing.twist_gain", "s", "passive twist gain of those surfaces (starting value 0.03)",
                  start=lambda sc, _: 0.03, check=_check_wing),
    TrimParameter("stroke.amplitude", "rad", "stroke amplitude (starting value: the scenario's)",
                  start=lambda sc, _: sc.amplitude),
    TrimParameter("stroke.bias", "rad", "stroke bias (starting value: the scenario's)",
                  start=lambda sc, _: sc.bias),
    TrimParameter("joint.<name>", "rad", "angle of a held joint, e.g. joint.theta13 for the tail pitch "
                  "(starting value: the held angle)",
                  start=lambda sc, joint: float(sc.hold.get(joint, 0.0)), check=_check_joint),
    TrimParameter("aero.<parameter>", "model's", "a numeric parameter of the aerodynamic model, e.g. "
                  "aero.wing_lift_scale (starting value: the scenario's)",
                  start=lambda sc, name: float(getattr(sc.aero_parameters, name)), check=_check_aero),
)


def trim_parameter(name: str) -> TrimParameter:
    """The registry entry a trim-parameter name belongs to.

    Raises
    ------
    KeyError
        When no entry matches.
    """
    for entry in TRIM_PARAMETERS:
        if "<" in entry.pattern:
            if name.startswith(entry.prefix) and len(name) > len(entry.prefix):
                return entry
        elif name == entry.pattern:
            return entry
    raise KeyError(name)


def _suffix(entry: TrimParameter, name: str) -> str:
    return name[len(entry.prefix):] if "<" in entry.pattern else ""


# ---------------------------------------------------------------------------------------------------------------
# vehicle paths

_TOKEN = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)((?:\[\d+\])*)$")
_BODY_FIELDS = ("com", "inertia", "joint", "mass")
_JOINT_FIELDS = ("origin", "rpy")
_SURFACE_FIELDS = ("chord", "incidence", "position", "stations", "twist_gain", "zero_lift_angle")
_STATION_FIELDS = ("chord", "incidence", "position")
_UNITS = {"mass": "kg", "com": "m", "inertia": "kg m2", "origin": "m", "rpy": "rad", "chord": "m", "incidence": "rad",
          "position": "m", "twist_gain": "s", "zero_lift_angle": "rad"}


def _split(name: str, key: str) -> list[tuple[str, tuple[int, ...]]]:
    parts = []
    for part in name.split("."):
        m = _TOKEN.match(part)
        if not m:
            raise InputError(key, name, "malformed parameter path (names joined by '.', components as [k])")
        parts.append((m.group(1), tuple(int(i) for i in re.findall(r"\[(\d+)\]", m.group(2)))))
    return parts


def _fields_rule(what: str, fields) -> str:
    return f"unknown {what} field (fields: {', '.join(fields)})"


def _vehicle_steps(name: str, key: str, vehicle) -> tuple:
    """Check a vehicle path; return the steps into ``vehicle_to_dict`` (``"*"`` for every station)."""
    parts = _split(name, key)
    head, _ = parts[0]
    err = lambda rule: InputError(key, name, rule)  # noqa: E731
    if head == "bodies":
        if len(parts) < 3:
            raise err("give a body and a field, e.g. bodies.fuselage.mass")
        body, field_ = parts[1][0], parts[2]
        if body not in vehicle.body_names:
            raise err(f"unknown body (bodies: {', '.join(vehicle.body_names)})")
        if field_[0] not in _BODY_FIELDS:
            raise err(_fields_rule("body", _BODY_FIELDS))
        if field_[0] == "joint":
            if vehicle.body(body).joint is None:
                raise err("the root body has no joint")
            if len(parts) != 4 or parts[3][0] not in _JOINT_FIELDS:
                raise err(_fields_rule("joint", _JOINT_FIELDS))
            leaf = parts[3]
            steps = ("bodies", body, "joint", leaf[0])
        else:
            if len(parts) != 3:
                raise err(f"{field_[0]} has no sub-fields")
            leaf = field_
            steps = ("bodies", body, leaf[0])
        shape = {"mass": (), "com": (3,), "inertia": (3, 3), "origin": (3,), "rpy": (3,)}[leaf[0]]
    elif head == "surfaces":
        names = [s.name for s in vehicle.surfaces]
        if len(parts) < 3:
            raise err("give a surface and a field, e.g. surfaces.right_wing.chord")
        surface = parts[1][0]
        if surface not in names:
            raise err(f"unknown surface (surfaces: {', '.join(names) or 'none'})")
        leaf = parts[2]
        if leaf[0] not in _SURFACE_FIELDS:
            raise err(_fields_rule("surface", _SURFACE_FIELDS))
        if leaf[0] == "stations":
            n = len(vehicle.surface(surface).stations)
            if len(leaf[1]) != 1 or not 0 <= leaf[1][0] < n:
                raise err(f"give one station index stations[n], 0 <= n < {n}")
            if len(parts) != 4 or parts[3][0] not in _STATION_FIELDS:
                raise err(_fields_rule("station", _STATION_FIELDS))
            station, leaf = leaf[1][0], parts[3]
            steps = ("surfaces", surface, "stations", station, leaf[0])
        else:
            if len(parts) != 3:
                raise err(f"{leaf[0]} has no sub-fields")
            steps = (("surfaces", surface, "stations", "*", leaf[0]) if leaf[0] in _STATION_FIELDS
                     else ("surfaces", surface, leaf[0]))
        shape = (3,) if leaf[0] == "position" else ()
    else:
        raise InputError(key, name, _unknown_rule())
    index = leaf[1]
    if len(index) > len(shape) or any(not 0 <= i < n for i, n in zip(index, shape)):
        raise err(f"component index out of range (the field has shape {shape or 'scalar'})")
    return steps + ((index,) if index else ((),)) + (len(index) == len(shape),)


def _unknown_rule() -> str:
    kinds = ", ".join(p.pattern for p in TRIM_PARAMETERS)
    return (f"unknown parameter (use a trim parameter ({kinds}), a flight condition ({', '.join(CONDITIONS)}) "
            "or a vehicle field bodies.<body>.<field> / surfaces.<surface>.<field>; docs/sweeps.md)")


def _leaves(doc: dict, steps: tuple) -> list[tuple[Any, Any]]:
    """(container, key) pairs of the numbers a resolved path names."""
    *path, index, _scalar = steps
    out = []
    for container, key in _with_parent(doc, path):
        value = container[key]
        if index:
            for i in index[:-1]:
                value = value[i]
            out.append((value, index[-1]))
            if len(index) == 2 and path[-1] == "inertia":  # keep the tensor symmetric
                out.append((container[key][index[1]], index[0]))
        elif isinstance(value, list):
            for row in (value if isinstance(value[0], list) else [value]):
                out.extend((row, i) for i in range(len(row)))
        else:
            out.append((container, key))
    return out


def _with_parent(doc, path):
    nodes = [(None, None, doc)]
    for s in path:
        nxt = []
        for _, _, node in nodes:
            keys = range(len(node)) if s == "*" else [s]
            nxt.extend((node, k, node[k]) for k in keys)
        nodes = nxt
    return [(c, k) for c, k, _ in nodes]


# ---------------------------------------------------------------------------------------------------------------
# the verbs


@dataclass(frozen=True)
class Parameter:
    """A parameter name resolved against a scenario.

    Attributes
    ----------
    name : str
    kind : {"trim", "condition", "vehicle"}
    unit : str
    values : tuple of float
        The values the name covers in the scenario (one for a scalar field, several for a
        vector, a matrix or every station).
    settable : bool
        ``mode = "set"`` is allowed (one scalar value).
    steps : tuple
        For a vehicle field, the path into the vehicle document.
    """

    name: str
    kind: str
    unit: str
    values: tuple
    settable: bool = True
    steps: tuple = ()

    @property
    def value(self) -> float:
        """float: the scenario's value (the largest in magnitude when the name covers several)."""
        return float(max(self.values, key=abs))

    def check_mode(self, mode: str, key: str = "name") -> None:
        """Raise :class:`InputError` when ``mode`` cannot apply a value to this parameter."""
        err = lambda rule: InputError(key, self.name, rule)  # noqa: E731
        if mode not in MODES:
            raise err(f"unknown mode {mode!r} (choose from {list(MODES)})")
        if mode == "set" and not self.settable:
            if self.kind == "vehicle" and len(set(self.values)) > 1 and self.steps[-1]:
                raise err("the path names several different values (every station): use mode = 'scale', "
                          "or name one station with stations[n]")
            raise err("a vector or matrix field takes mode = 'scale', or give a component [k] to set")
        if mode == "scale" and self.value == 0.0:
            raise err("its base value is 0: scaling changes nothing (use mode = 'set')")


def resolve(scenario, name: str, *, key: str = "name") -> Parameter:
    """Check a parameter name against a scenario and read its value(s).

    Parameters
    ----------
    scenario : Scenario
    name : str
        Trim parameter, flight condition or vehicle path (module documentation).
    key : str
        Key path named in errors.

    Returns
    -------
    Parameter

    Raises
    ------
    InputError
        Unknown or malformed name, a joint or aerodynamic parameter the scenario lacks,
        a non-numeric aerodynamic parameter, ``wing.*`` without stroke surfaces.
    """
    if not isinstance(name, str) or not name:
        raise InputError(key, name, "must be a parameter name")
    err = lambda rule: InputError(key, name, rule)  # noqa: E731
    if name in CONDITIONS:
        unit = {"flight.airspeed": "m/s", "flight.climb_rate": "m/s", "flight.altitude": "m",
                "stroke.frequency": "Hz", "stroke.phase": "rad"}[name]
        return Parameter(name, "condition", unit, (float(getattr(scenario, CONDITIONS[name])),))
    head = name.split(".")[0]
    vehicle = scenario.vehicle
    if head in ("bodies", "surfaces"):
        steps = _vehicle_steps(name, key, vehicle)
        values = tuple(float(c[k]) for c, k in _leaves(vehicle_to_dict(vehicle), steps))
        scalar = steps[-1] and len(set(values)) == 1
        return Parameter(name, "vehicle", _UNITS[steps[-3]], values, settable=bool(scalar), steps=steps)
    try:
        entry = trim_parameter(name)
    except KeyError:
        raise InputError(key, name, _unknown_rule()) from None
    suffix = _suffix(entry, name)
    aero_parameters = scenario.aero_parameters
    params_type = type(aero_parameters) if aero_parameters is not None else None
    rule = entry.check(vehicle, suffix, params_type)
    if rule is not None:
        raise err(rule)
    if name == "wing.incidence":
        value = 0.0
    elif name == "wing.twist_gain":
        gains = {float(s.twist_gain) for s in stroke_surfaces(vehicle)}
        if len(gains) > 1:
            raise err(f"the stroke surfaces have different twist gains ({sorted(gains)}): name one surface "
                      "with surfaces.<surface>.twist_gain")
        value = gains.pop()
    elif entry.prefix == "joint.":
        value = float(scenario.hold.get(suffix, 0.0))
    elif entry.prefix == "aero.":
        value = getattr(aero_parameters, suffix)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise err(f"is {value!r} in this scenario; only numeric parameters can be varied, fitted or "
                      "trimmed (give a number in [aero.params])")
    else:
        value = float(getattr(scenario, name[len("stroke."):]))
    return Parameter(name, "trim", entry.unit, (float(value),))


def get(scenario, name: str) -> float:
    """The value of a named parameter in a scenario (the largest in magnitude when the name covers several).

    Raises
    ------
    InputError
        As :func:`resolve`.
    """
    return resolve(scenario, name).value


def with_values(scenario, values: Mapping[str, float], *, mode: str | Mapping[str, str] = "set",
                key: str = "name", source: str | None = None):
    """The scenario with named parameters at new values.

    Parameters
    ----------
    scenario : Scenario
    values : mapping of str to float
        Parameter name -> value, in the parameter's unit (``set``) or as a factor (``scale``).
    mode : {"set", "scale"} or mapping of str to it
        One mode for every value, or one per name (default ``set``).
    key : str
        Key path named in errors about a name.
    source : str, optional
        How the changed vehicle is named in outputs (default: the scenario's, with `` (varied)``).

    Returns
    -------
    Scenario
        ``scenario`` itself when ``values`` is empty.

    Raises
    ------
    InputError
        A bad name or mode (:func:`resolve`, :meth:`Parameter.check_mode`), or a changed vehicle
        or scenario that breaks a rule (e.g. a negative mass: the key is the vehicle field,
        ``vehicle.bodies.<body>.mass``).
    """
    if not values:
        return scenario
    args: dict[str, Any] = {}
    hold = dict(scenario.hold)
    aero = dict(scenario.aero_params)
    vehicle_doc = None
    incidence, twist = 0.0, None
    for name, value in values.items():
        m = mode if isinstance(mode, str) else mode.get(name, "set")
        p = resolve(scenario, name, key=key)
        p.check_mode(m, key)
        value = float(value)
        if not math.isfinite(value):
            raise InputError(name, value, "must be a finite number")
        if p.kind == "vehicle":
            if vehicle_doc is None:
                vehicle_doc = copy.deepcopy(vehicle_to_dict(scenario.vehicle))
            for container, k in _leaves(vehicle_doc, p.steps):
                container[k] = value if m == "set" else container[k] * value
            continue
        new = value if m == "set" else p.value * value
        if p.kind == "condition":
            args[CONDITIONS[name]] = new
        elif name == "wing.incidence":
            incidence = new
        elif name == "wing.twist_gain":
            twist = new
        elif name.startswith("joint."):
            hold[name[len("joint."):]] = new
        elif name.startswith("aero."):
            aero[name[len("aero."):]] = new
        else:
            args[name[len("stroke."):]] = new
    if hold != dict(scenario.hold):
        args["hold"] = hold
    if aero != dict(scenario.aero_params):
        args["aero_params"] = aero
    vehicle = scenario.vehicle
    if vehicle_doc is not None:
        try:
            vehicle = vehicle_from_dict(vehicle_doc)
        except InputError as exc:
            raise exc.with_key(f"vehicle.{exc.key}") from None
    if incidence != 0.0 or twist is not None:
        vehicle = _stroke_surfaces_changed(vehicle, incidence, twist)
    if vehicle is not scenario.vehicle:
        args["vehicle"] = vehicle
        args["vehicle_source"] = source or f"{scenario.vehicle_source} (varied)"
        if vehicle_doc is None and len(args) == 2:
            # only the stroke surfaces' incidences and twist gains changed (the trim parameters of a trim's
            # flights): nothing of the scenario to resolve again
            return scenario.with_pitched_wings(vehicle, args["vehicle_source"])
    return scenario.replace(**args) if args else scenario


def _stroke_surfaces_changed(vehicle, d_incidence: float, twist_gain: float | None):
    """The vehicle with its stroke surfaces pitched by ``d_incidence`` [rad] and/or given a twist gain [s]."""
    targets = {s.name for s in stroke_surfaces(vehicle)}
    surfaces = [s.pitched(d_incidence, s.twist_gain if twist_gain is None else twist_gain) if s.name in targets
                else s for s in vehicle.surfaces]
    return vehicle.with_surfaces(surfaces)
