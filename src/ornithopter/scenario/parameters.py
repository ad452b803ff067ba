"""The trim-parameter registry: what a scenario's ``[trim].free`` may name.

Each :class:`TrimParameter` says how its names look, what they mean (unit and
words), how a name is checked against a vehicle and an aerodynamic model,
where its starting value comes from, and how a value changes the flight being
built (:class:`Changes`). Validation, the trim's starting guess, the flight
setup and the documentation all read this one table, :data:`TRIM_PARAMETERS`.

>>> [p.pattern for p in TRIM_PARAMETERS]
['wing.incidence', 'wing.twist_gain', 'stroke.amplitude', 'stroke.bias', 'joint.<name>', 'aero.<parameter>']
>>> trim_parameter("joint.theta13").unit
'rad'
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

__all__ = ["TrimParameter", "TRIM_PARAMETERS", "trim_parameter", "Changes"]


@dataclass
class Changes:
    """What trim parameters change in a flight, collected before it is built.

    Attributes
    ----------
    amplitude, bias : float [rad]
        Stroke amplitude and bias.
    hold : dict of str to float [rad]
        Held joint angles.
    aero_params : dict
        Aerodynamic parameters.
    incidence : float [rad]
        Added to the incidence of every station of the stroke bodies' surfaces.
    twist_gain : float or None [s]
        Passive twist gain of those surfaces (None: the vehicle's).
    """

    amplitude: float
    bias: float
    hold: dict
    aero_params: dict
    incidence: float = 0.0
    twist_gain: float | None = None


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
        ``start(scenario, suffix)``: the starting value when ``[trim].initial`` gives none
        (``scenario`` needs ``amplitude``, ``bias``, ``hold`` and ``aero_parameters``).
    apply : callable
        ``apply(changes, suffix, value)``: put the value into a :class:`Changes`.
    check : callable
        ``check(vehicle, suffix, params_type)``: None when the name is valid, else the rule it breaks.
    """

    pattern: str
    unit: str
    description: str
    start: Callable[[Any, str], float]
    apply: Callable[[Changes, str, float], None]
    check: Callable[[Any, str, Any], str | None] = field(default=lambda vehicle, suffix, params_type: None)

    @property
    def prefix(self) -> str:
        """The part of the name before any placeholder (``joint.`` for ``joint.<name>``)."""
        return self.pattern.split("<")[0]


def _set(attr):
    def apply(changes: Changes, suffix: str, value: float) -> None:
        setattr(changes, attr, value)

    return apply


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


def _aero_start(scenario, name: str) -> float:
    return float(getattr(scenario.aero_parameters, name))


#: Every kind of trim parameter, in the order the documentation lists them.
TRIM_PARAMETERS = (
    TrimParameter("wing.incidence", "rad", "added to the incidence of every station of the surfaces carried by the "
                  "stroke bodies (starting value 0.2)",
                  start=lambda sc, _: 0.2, apply=_set("incidence")),
    TrimParameter("wing.twist_gain", "s", "passive twist gain of those surfaces (starting value 0.03)",
                  start=lambda sc, _: 0.03, apply=_set("twist_gain")),
    TrimParameter("stroke.amplitude", "rad", "stroke amplitude (starting value: the scenario's)",
                  start=lambda sc, _: sc.amplitude, apply=_set("amplitude")),
    TrimParameter("stroke.bias", "rad", "stroke bias (starting value: the scenario's)",
                  start=lambda sc, _: sc.bias, apply=_set("bias")),
    TrimParameter("joint.<name>", "rad", "angle of a held joint, e.g. joint.theta13 for the tail pitch "
                  "(starting value: the held angle)",
                  start=lambda sc, joint: float(sc.hold.get(joint, 0.0)),
                  apply=lambda ch, joint, value: ch.hold.__setitem__(joint, value), check=_check_joint),
    TrimParameter("aero.<parameter>", "model's", "a numeric parameter of the aerodynamic model, e.g. "
                  "aero.wing_lift_scale (starting value: the scenario's)",
                  start=_aero_start, apply=lambda ch, name, value: ch.aero_params.__setitem__(name, value),
                  check=_check_aero),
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


def suffix(entry: TrimParameter, name: str) -> str:
    """The placeholder's value in ``name`` (the joint or parameter name; empty for fixed names)."""
    return name[len(entry.prefix):] if "<" in entry.pattern else ""
