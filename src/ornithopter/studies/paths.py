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

from dataclasses import dataclass

from ..errors import InputError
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
