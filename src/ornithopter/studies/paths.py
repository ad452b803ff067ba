"""What a study may vary: parameter names and how a value changes a scenario.

A varied parameter is named in one of three vocabularies:

* the **trim vocabulary** of :data:`ornithopter.scenario.TRIM_PARAMETERS`
  (``wing.incidence``, ``wing.twist_gain``, ``stroke.amplitude``,
  ``stroke.bias``, ``joint.<name>``, ``aero.<parameter>``), held at the
  case's value instead of being solved for (a free trim parameter of the base
  scenario cannot be varied: the trim solves for it);
* **flight-condition keys** of the scenario: ``flight.airspeed``,
  ``flight.climb_rate``, ``flight.altitude``, ``stroke.frequency``,
  ``stroke.phase`` (:data:`CONDITIONS`);
* **vehicle fields**, a path into the vehicle file (``docs/vehicle-files.md``)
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

A value is applied with ``mode = "set"`` (the field becomes the value; a
vector or matrix field needs a component) or ``mode = "scale"`` (the value
multiplies the base value of every element the path names: ``scale`` 1.03 on
``bodies.fuselage.inertia`` scales the whole tensor by 3 %, which keeps it
physical).

>>> from ornithopter.scenario import default_scenario
>>> sc = default_scenario()
>>> p = parse_parameter("bodies.fuselage.mass", "scale", sc)
>>> p.kind, p.nominal
('vehicle', 1.0)
>>> round(apply_values(sc, [p], [1.1]).vehicle.body("fuselage").mass, 6)
0.372856
>>> parse_parameter("bodies.fuselage.masss", "set", sc)
Traceback (most recent call last):
...
ornithopter.errors.InputError: name = 'bodies.fuselage.masss': unknown body field (fields: com, inertia, joint, mass)
"""

from __future__ import annotations

import copy
import dataclasses
import re
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import InputError
from ..scenario import TRIM_PARAMETERS, trim_parameter
from ..scenario.parameters import Changes
from ..vehicle import vehicle_from_dict, vehicle_to_dict

__all__ = ["Parameter", "parse_parameter", "apply_values", "CONDITIONS", "MODES"]

#: Flight-condition names a study may vary: name -> Scenario argument.
CONDITIONS = {"flight.airspeed": "airspeed", "flight.climb_rate": "climb_rate", "flight.altitude": "altitude",
              "stroke.frequency": "frequency", "stroke.phase": "phase"}

#: How a value is applied.
MODES = ("set", "scale")

_TOKEN = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)((?:\[\d+\])*)$")
_BODY_FIELDS = ("com", "inertia", "joint", "mass")
_JOINT_FIELDS = ("origin", "rpy")
_SURFACE_FIELDS = ("chord", "incidence", "position", "stations", "twist_gain", "zero_lift_angle")
_STATION_FIELDS = ("chord", "incidence", "position")


@dataclass(frozen=True)
class Parameter:
    """One varied parameter, resolved against the base scenario.

    Attributes
    ----------
    name : str
        As written in the study (also its column in the results table).
    mode : {"set", "scale"}
    kind : {"trim", "condition", "vehicle"}
    nominal : float
        The base scenario's value (1 for ``scale``).
    """

    name: str
    mode: str
    kind: str
    nominal: float
    steps: tuple = ()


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
    for node_parent_key in _with_parent(doc, path):
        container, key = node_parent_key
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


def parse_parameter(name: str, mode: str, scenario, *, key: str = "name") -> Parameter:
    """Resolve a parameter name against the base scenario (checks it; finds its nominal value).

    Parameters
    ----------
    name : str
        Trim-vocabulary name, flight condition or vehicle path (module documentation).
    mode : {"set", "scale"}
    scenario : Scenario
        The study's base scenario.
    key : str
        Key path named in errors.

    Raises
    ------
    InputError
        Unknown or malformed name, a free trim parameter, ``set`` on a vector field, ``scale`` of a zero.
    """
    err = lambda rule: InputError(key, name, rule)  # noqa: E731
    if not isinstance(name, str) or not name:
        raise InputError(key, name, "must be a parameter name")
    if name in CONDITIONS:
        nominal = float(getattr(scenario, CONDITIONS[name]))
        return _finish(name, mode, "condition", nominal, (), err)
    head = name.split(".")[0]
    if head in ("bodies", "surfaces"):
        steps = _vehicle_steps(name, key, scenario.vehicle)
        values = [c[k] for c, k in _leaves(vehicle_to_dict(scenario.vehicle), steps)]
        if not steps[-1] and mode == "set":
            raise err("a vector or matrix field takes mode = 'scale', or give a component [k] to set")
        if mode == "set" and len(set(values)) > 1:
            raise err("the path names several different values (every station): use mode = 'scale', "
                      "or name one station with stations[n]")
        return _finish(name, mode, "vehicle", float(max(values, key=abs)), steps, err)
    try:
        entry = trim_parameter(name)
    except KeyError:
        raise InputError(key, name, _unknown_rule()) from None
    suffix = name[len(entry.prefix):]
    params_type = type(scenario.aero_parameters) if scenario.aero_parameters is not None else None
    rule = entry.check(scenario.vehicle, suffix, params_type)
    if rule is not None:
        raise err(rule)
    if name in scenario.trim_free and scenario.trim_enabled:
        raise err(f"a free trim parameter of the base scenario is solved for, not varied (free: "
                  f"{list(scenario.trim_free)}; free others in its [trim].free)")
    if name == "wing.incidence":
        nominal = 0.0
    elif name == "wing.twist_gain":
        nominal = float(_stroke_surfaces(scenario.vehicle)[0].twist_gain)
    else:
        nominal = entry.start(scenario, suffix)
    if not isinstance(nominal, (int, float)) or isinstance(nominal, bool):
        raise err(f"not a numeric parameter (its value is {nominal!r})")
    return _finish(name, mode, "trim", float(nominal), (), err)


def _finish(name, mode, kind, base, steps, err) -> Parameter:
    if mode not in MODES:
        raise err(f"unknown mode {mode!r} (choose from {list(MODES)})")
    if mode == "scale" and base == 0.0:
        raise err("its base value is 0: scaling changes nothing (use mode = 'set')")
    return Parameter(name=name, mode=mode, kind=kind, nominal=1.0 if mode == "scale" else base,
                     steps=steps)


def _stroke_surfaces(vehicle):
    stroke = vehicle.stroke
    bodies = {b.name for b in vehicle.bodies[1:] if stroke is not None and b.joint.name in stroke.joints}
    return [s for s in vehicle.surfaces if s.body in bodies] or list(vehicle.surfaces)


def apply_values(scenario, parameters, values):
    """The base scenario with each parameter at its value.

    Parameters
    ----------
    scenario : Scenario
    parameters : sequence of Parameter
    values : sequence of float
        One per parameter, in the parameters' units (``set``) or as factors (``scale``).

    Returns
    -------
    Scenario

    Raises
    ------
    InputError
        When the changed vehicle or scenario breaks a rule (e.g. a negative mass).
    """
    changes = Changes(amplitude=scenario.amplitude, bias=scenario.bias, hold=dict(scenario.hold),
                      aero_params=dict(scenario.aero_params))
    args: dict[str, Any] = {}
    vehicle_doc = None
    changed_trim = set()
    for p, value in zip(parameters, values):
        value = float(value)
        if p.kind == "vehicle":
            if vehicle_doc is None:
                vehicle_doc = copy.deepcopy(vehicle_to_dict(scenario.vehicle))
            for container, k in _leaves(vehicle_doc, p.steps):
                container[k] = value if p.mode == "set" else container[k] * value
        elif p.kind == "condition":
            base = getattr(scenario, CONDITIONS[p.name])
            args[CONDITIONS[p.name]] = value if p.mode == "set" else base * value
        else:
            entry = trim_parameter(p.name)
            suffix = p.name[len(entry.prefix):]
            if p.name == "wing.incidence":
                base = changes.incidence
            elif p.name == "wing.twist_gain":
                base = p.nominal if p.mode == "set" else _stroke_surfaces(scenario.vehicle)[0].twist_gain
            else:
                base = entry.start(scenario, suffix)
            entry.apply(changes, suffix, value if p.mode == "set" else base * value)
            changed_trim.add(p.name)
    vehicle = scenario.vehicle
    if vehicle_doc is not None:
        try:
            vehicle = vehicle_from_dict(vehicle_doc)
        except InputError as exc:
            raise InputError(f"vehicle.{exc.key}", exc.value, exc.rule) from None
    if changes.incidence != 0.0 or changes.twist_gain is not None:
        vehicle = _wing_changed(vehicle, changes.incidence, changes.twist_gain)
    if vehicle is not scenario.vehicle:
        args["vehicle"], args["vehicle_source"] = vehicle, f"{scenario.vehicle_source} (varied)"
    if changed_trim:
        args.update(amplitude=changes.amplitude, bias=changes.bias, hold=changes.hold,
                    aero_params=changes.aero_params)
    return scenario.replace(**args) if args else scenario


def _wing_changed(vehicle, d_incidence: float, twist_gain):
    targets = {s.name for s in _stroke_surfaces(vehicle)}
    surfaces = []
    for s in vehicle.surfaces:
        if s.name in targets:
            stations = tuple(dataclasses.replace(st, incidence=st.incidence + d_incidence) for st in s.stations)
            s = dataclasses.replace(s, stations=stations, twist_gain=s.twist_gain if twist_gain is None else twist_gain)
        surfaces.append(s)
    return dataclasses.replace(vehicle, surfaces=tuple(surfaces))


def nominal_array(parameters) -> np.ndarray:
    """(n,) ndarray: the nominal value of each parameter."""
    return np.array([p.nominal for p in parameters], dtype=float)
