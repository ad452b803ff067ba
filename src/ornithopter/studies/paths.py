"""What a study may vary: a parameter of the scenario registry, held at the case's value.

A varied parameter is any name of :mod:`ornithopter.scenario.parameters` — a
trim parameter (``wing.incidence``, ``wing.twist_gain``, ``stroke.amplitude``,
``stroke.bias``, ``joint.<name>``, ``aero.<parameter>``), a flight condition
(``flight.airspeed``, ``flight.climb_rate``, ``flight.altitude``,
``stroke.frequency``, ``stroke.phase``) or a vehicle field
(``bodies.<body>.<field>``, ``surfaces.<surface>.<field>``) — applied with
``mode = "set"`` (the field becomes the value) or ``mode = "scale"`` (the
value multiplies the base value of every element the name covers: ``scale``
1.03 on ``bodies.fuselage.inertia`` scales the whole tensor by 3 %, which keeps
it physical). The registry's rules decide every edge case; the one rule of a
study's own is that a free trim parameter of the base scenario cannot be varied
(the trim solves for it).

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

import math
from dataclasses import dataclass

from ..errors import InputError
from ..limits import LIMITS
from ..scenario.parameters import CONDITIONS, MODES, resolve, with_values

__all__: list[str] = []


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


def parse_parameter(name: str, mode: str, scenario, *, key: str = "name") -> Parameter:
    """Resolve a parameter name against the base scenario (checks it; finds its nominal value).

    Parameters
    ----------
    name : str
        A name of the scenario parameter registry (module documentation).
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
    p = resolve(scenario, name, key=key)
    if p.kind == "trim" and name in scenario.trim_free and scenario.trim_enabled:
        raise InputError(key, name, f"a free trim parameter of the base scenario is solved for, not varied (free: "
                         f"{list(scenario.trim_free)}; free others in its [trim].free)")
    p.check_mode(mode, key)
    return Parameter(name=name, mode=mode, kind=p.kind, nominal=1.0 if mode == "scale" else p.value)


#: The limit (:data:`ornithopter.limits.LIMITS`) bounding each vehicle field a study may vary.
_FIELD_LIMITS = {"mass": "mass", "com": "length", "inertia": "inertia", "origin": "length", "rpy": "angle",
                 "chord": "chord", "incidence": "angle", "position": "length", "twist_gain": "twist_gain",
                 "zero_lift_angle": "angle"}
#: The limit bounding each named trim parameter and flight condition (``joint.*``: ``angle``; ``aero.*``:
#: ``parameter``).
_NAME_LIMITS = {"flight.airspeed": "airspeed", "flight.climb_rate": "velocity", "flight.altitude": "altitude",
                "stroke.frequency": "frequency", "stroke.phase": "angle", "stroke.amplitude": "stroke_amplitude",
                "stroke.bias": "angle", "wing.incidence": "angle", "wing.twist_gain": "twist_gain"}


def physical_range(scenario, name: str, mode: str) -> tuple[float, float, str]:
    """The values a study may give a parameter: its field's range in :data:`~ornithopter.limits.LIMITS`.

    Parameters
    ----------
    scenario : Scenario
        The study's base scenario.
    name : str
        A parameter name (module documentation).
    mode : {"set", "scale"}
        ``scale``: the range of the factor, such that every value the name covers stays in its
        field's range (a diagonal inertia entry or a whole inertia tensor also needs a positive factor).

    Returns
    -------
    low, high : float
        The range (in the field's units for ``set``, as factors for ``scale``).
    limit : str
        The name of the limit.

    Examples
    --------
    >>> from ornithopter.scenario import default_scenario
    >>> physical_range(default_scenario(), "stroke.amplitude", "set")
    (0.0, 3.141592653589793, 'stroke_amplitude')
    >>> low, high, limit = physical_range(default_scenario(), "bodies.fuselage.mass", "scale")
    >>> f"{low:.3g} {high:.3g} {limit}"
    '2.95e-12 2.95e+04 mass'
    """
    p = resolve(scenario, name)
    positive = False
    if p.kind == "vehicle":
        field, index = p.steps[-3], p.steps[-2]
        limit = _FIELD_LIMITS[field]
        positive = field == "inertia" and (not index or (len(index) == 2 and index[0] == index[1]))
    elif name.startswith("joint."):
        limit = "angle"
    elif name.startswith("aero."):
        limit = "parameter"
    else:
        limit = _NAME_LIMITS[name]
    lim = LIMITS[limit]
    low, high = float(lim.low), float(lim.high)
    if mode == "set":
        return (max(low, 0.0) if positive else low), high, limit
    f_low, f_high = -math.inf, math.inf
    for v in p.values:
        if v != 0.0:
            a, b = sorted((low / v, high / v))
            f_low, f_high = max(f_low, a), min(f_high, b)
    if positive:
        f_low = max(f_low, 0.0)
    return f_low, f_high, limit


def apply_values(scenario, parameters, values):
    """The base scenario with each parameter at its value (:func:`ornithopter.scenario.parameters.with_values`).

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
    return with_values(scenario, {p.name: float(v) for p, v in zip(parameters, values)},
                       mode={p.name: p.mode for p in parameters})
