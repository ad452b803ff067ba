"""The :class:`Scenario`: a validated flight scenario, from a file or from Python."""

from __future__ import annotations

import copy
import dataclasses
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from types import SimpleNamespace
from typing import Any

from ..errors import InputError
from ..validation import parse_toml, read_text
from ..vehicle import Vehicle, load_vehicle, slow_hawk
from . import schema
from .parameters import TRIM_PARAMETERS, trim_parameter

__all__ = ["Scenario", "load_scenario", "loads_scenario", "scenario_from_dict", "default_scenario",
           "packaged_scenarios"]

#: Folder of the packaged scenarios.
SCENARIO_FOLDER = Path(str(resources.files("ornithopter.scenario") / "data"))

#: Path of the packaged default scenario (the paper's trimmed level flight).
DEFAULT_SCENARIO_FILE = SCENARIO_FOLDER / "paper_level_flight.toml"

#: Vehicle presets a scenario may name in ``[scenario].vehicle``.
PRESETS = {"slow_hawk": slow_hawk}

#: Scenario attribute -> (table, key) of the scenario document; key None: the whole table.
_KEYS = {
    "name": ("scenario", "name"), "vehicle": ("scenario", "vehicle"), "description": ("scenario", "description"),
    "duration": ("scenario", "duration"),
    "airspeed": ("flight", "airspeed"), "altitude": ("flight", "altitude"), "climb_rate": ("flight", "climb_rate"),
    "pitch": ("flight", "pitch"),
    "frequency": ("stroke", "frequency"), "amplitude": ("stroke", "amplitude"), "bias": ("stroke", "bias"),
    "phase": ("stroke", "phase"),
    "hold": ("joints", None),
    "aero_model": ("aero", "model"), "strips": ("aero", "strips"), "density": ("aero", "density"),
    "altitude_isa": ("aero", "altitude_isa"), "wind": ("aero", "wind"), "aero_params": ("aero", "params"),
    "law": ("control", "law"), "kp": ("control", "kp"), "kd": ("control", "kd"),
    "trim_enabled": ("trim", "enabled"), "trim_free": ("trim", "free"), "trim_initial": ("trim", "initial"),
    "trim_tolerance": ("trim", "tolerance"), "trim_max_iterations": ("trim", "max_iterations"),
    "trim_select": ("trim", "select"), "trim_nearest": ("trim", "nearest"), "trim_starts": ("trim", "starts"),
    "method": ("integration", "method"), "rtol": ("integration", "rtol"), "atol": ("integration", "atol"),
    "output_dt": ("integration", "output_dt"),
    "envelope": ("envelope", None),
    "autopilot": ("autopilot", None), "gust": ("gust", None), "turbulence": ("turbulence", None),
    "sensors": ("sensors", None),
}


@dataclass(frozen=True, eq=False)
class Scenario:
    """A flight scenario: vehicle, flight condition, stroke, aerodynamics, control, trim, integration.

    Every argument but ``name`` is optional: an argument left at None takes
    the default of the scenario schema (:mod:`ornithopter.scenario.schema`),
    the same default a scenario file takes for a key it leaves out. So
    ``Scenario("paper")`` and a file holding only ``[scenario]`` and
    ``name = "paper"`` both fly the paper's case. Each argument is checked by
    the same rules as the file key it stands for (given in brackets).

    Parameters
    ----------
    name : str
        [scenario] name.
    vehicle : Vehicle, str or path, optional
        [scenario] vehicle: a :class:`~ornithopter.vehicle.Vehicle`, a preset
        name (``"slow_hawk"``, the default) or a vehicle TOML file (relative
        to ``base_dir``).
    description : str, optional
    duration : float [s], optional
        [scenario] duration simulated after trim (5).
    airspeed, altitude, climb_rate, pitch : float [m/s, m, m/s, rad], optional
        [flight]: requested mean airspeed (5), initial altitude (50),
        requested mean climb rate (0), first guess of the pitch (0.2).
    frequency, amplitude, bias, phase : float [Hz, rad, rad, rad], optional
        [stroke] (the vehicle's stroke; phase 0).
    hold : mapping of joint name to angle [rad], optional
        [joints]: held joint angles, added to the defaults
        (:data:`~ornithopter.scenario.schema.PAPER_TAIL` for the joints of
        that name outside the stroke).
    aero_model : str, optional
        [aero] model: ``quasi_steady`` (default), ``wagner``, ``delaurier`` or ``none``.
    strips : int, optional
        [aero] strips per surface (20).
    density : float [kg/m³], optional
        [aero] density (1.225), or ``altitude_isa`` [m] for the ISA density there.
    wind : (3,) sequence [m/s], optional
        [aero] wind in the inertial frame (zero).
    aero_params : mapping, optional
        [aero.params], added to the defaults
        (:data:`~ornithopter.scenario.schema.PAPER_AERO_PARAMS` where the model has them).
    law : str, optional
        [control] law: ``partial_feedback_linearization`` (default),
        ``computed_torque`` or ``prescribed``.
    kp, kd : float or sequence, optional
        [control] gains [1/s², 1/s], one number or one per joint (the law's defaults).
    trim_enabled, trim_free, trim_initial, trim_tolerance, trim_max_iterations : optional
        [trim] enabled (true), free (``["wing.incidence", "wing.twist_gain"]``),
        initial (given values, the registry's starting values for the other
        free parameters), tolerance (1e-8), max_iterations (40).
    trim_select, trim_nearest, trim_starts : optional
        [trim] select (``first``: the orbit reached from the cycle-averaged
        guess; ``stable``, ``min_power``, ``nearest``: chosen among every orbit an
        orbit search finds, docs/orbits.md), nearest (``u``, ``w``, ``q``,
        ``pitch`` and free parameter values the ``nearest`` rule measures from),
        starts (32, starting points of that search).
    method, rtol, atol, output_dt : optional
        [integration] method (``auto``), rtol (1e-9), atol (1e-10), output_dt (0.002 s).
    envelope : mapping, optional
        [envelope] max_speed (30 m/s), max_pitch (85°), max_roll (90°),
        min_altitude (0 m), added to the defaults.
    sensors : mapping, optional
        [sensors]: ``seed`` and the ``imu`` and ``mocap`` tables
        (:mod:`ornithopter.sensors`, docs/sensors.md); none by default.
    vehicle_source : str, optional
        How the vehicle is named in outputs (default: the preset name, the
        file, or the vehicle's name).
    source : str, optional
        The file the scenario came from (errors name it).
    base_dir : path, optional
        Folder relative vehicle paths start from.

    Raises
    ------
    InputError
        On any value breaking the schema's rules, naming the key path.

    Examples
    --------
    >>> from ornithopter.scenario import Scenario, loads_scenario
    >>> sc = Scenario("fast", airspeed=6.0)
    >>> sc.airspeed, sc.frequency, dict(sc.hold)
    (6.0, 4.7, {'theta13': -0.3491, 'theta23': 0.0})
    >>> sc == loads_scenario('[scenario]\\nname = "fast"\\n[flight]\\nairspeed = 6.0\\n')
    True
    >>> Scenario("slow", airspeed=-1.0)
    Traceback (most recent call last):
    ...
    ornithopter.errors.InputError: flight.airspeed = -1.0: must be positive
    """

    name: str
    vehicle: Any = None
    description: str | None = None
    duration: float | None = None
    airspeed: float | None = None
    altitude: float | None = None
    climb_rate: float | None = None
    pitch: float | None = None
    frequency: float | None = None
    amplitude: float | None = None
    bias: float | None = None
    phase: float | None = None
    hold: Mapping[str, float] | None = None
    aero_model: str | None = None
    strips: int | None = None
    density: float | None = None
    altitude_isa: float | None = None
    wind: tuple | None = None
    aero_params: Mapping[str, Any] | None = None
    law: str | None = None
    kp: Any = None
    kd: Any = None
    trim_enabled: bool | None = None
    trim_free: tuple | None = None
    trim_initial: Mapping[str, float] | None = None
    trim_tolerance: float | None = None
    trim_max_iterations: int | None = None
    trim_select: str | None = None
    trim_nearest: Mapping[str, float] | None = None
    trim_starts: int | None = None
    method: str | None = None
    rtol: float | None = None
    atol: float | None = None
    output_dt: float | None = None
    envelope: Mapping[str, float] | None = None
    autopilot: Mapping[str, Any] | None = None
    gust: Mapping[str, Any] | None = None
    turbulence: Mapping[str, Any] | None = None
    sensors: Mapping[str, Any] | None = None
    vehicle_source: str | None = None
    source: str | None = None
    base_dir: Any = None
    _given: dict = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        given = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)
                 if f.init and getattr(self, f.name) is not None}
        object.__setattr__(self, "_given", given)
        file = self.file
        try:
            resolved = _resolve(given)
        except InputError as exc:
            if exc.file or file is None:
                raise
            raise exc.with_file(file) from None
        for k, v in resolved.items():
            object.__setattr__(self, k, v)

    @property
    def file(self) -> str | None:
        """str or None: the path of the file the scenario was read from; None for one not from a file.

        ``source`` is the file's path, or a name in angle brackets
        (``"<scenario>"``, ``"<string>"``) for a scenario built in Python or
        parsed from text.

        >>> Scenario("x").file is None
        True
        """
        src = self.source
        return src if src and not src.startswith("<") else None

    def __eq__(self, other):
        """Same case flown: every resolved value equal (``description``, ``source`` and ``base_dir`` aside)."""
        if not isinstance(other, Scenario):
            return NotImplemented
        skip = {"description", "source", "base_dir", "_given"}
        return all(getattr(self, f.name) == getattr(other, f.name) for f in dataclasses.fields(self)
                   if f.name not in skip)

    __hash__ = None

    @property
    def gains(self) -> tuple:
        """(kp, kd) of the control law, the law's defaults where unset (prescribed motion has none)."""
        from ..control import CONTROLLERS

        if self.law == "prescribed":
            return (None, None)
        cls = CONTROLLERS[self.law]
        return (cls.kp if self.kp is None else self.kp, cls.kd if self.kd is None else self.kd)

    @property
    def period(self) -> float:
        """float [s]: flap period 1/f."""
        return 1.0 / self.frequency

    @property
    def aero_parameters(self):
        """The aerodynamic model's parameter object (None without aerodynamics).

        Built and checked once per scenario and kept (the object is frozen) while the scenario's
        aerodynamic model, airspeed and ``aero_params`` stay as they are.
        """
        inputs = (self.aero_model, self.airspeed, self.aero_params)
        memo = self.__dict__.get("_aero_parameters_memo")
        if memo is not None and memo[0] == inputs:  # the same inputs (also after an edit of aero_params in place)
            return memo[1]
        params_type = _params_type(self.aero_model)
        params = None if params_type is None else params_type(**_with_inflow_speed(self.aero_params, self.airspeed))
        object.__setattr__(self, "_aero_parameters_memo", ((self.aero_model, self.airspeed, dict(self.aero_params)),
                                                           params))
        return params

    def to_dict(self) -> dict:
        """A JSON-friendly summary of the scenario (for summary files)."""
        d = {k: getattr(self, k) for k in ("name", "vehicle_source", "duration", "airspeed", "altitude", "climb_rate",
                                           "frequency", "amplitude", "bias", "phase", "aero_model", "strips",
                                           "density", "law", "method", "rtol", "atol", "output_dt")}
        d["hold"] = dict(self.hold)
        d["wind"] = list(self.wind)
        d["aero_params"] = dict(self.aero_params)
        kp, kd = self.gains
        d["kp"] = list(kp) if isinstance(kp, tuple) else kp
        d["kd"] = list(kd) if isinstance(kd, tuple) else kd
        d["trim"] = {"enabled": self.trim_enabled, "free": list(self.trim_free), "initial": dict(self.trim_initial),
                     "tolerance": self.trim_tolerance, "max_iterations": self.trim_max_iterations,
                     "select": self.trim_select, "nearest": dict(self.trim_nearest), "starts": self.trim_starts}
        d["envelope"] = dict(self.envelope)
        d["autopilot"] = dict(self.autopilot)
        d["gust"] = dict(self.gust)
        d["turbulence"] = dict(self.turbulence)
        if self.sensors is not None:
            d["sensors"] = _plain(self.sensors)
        d["source"] = self.source
        return d

    def provenance(self) -> list[tuple[str, Any, str]]:
        """Every resolved value with its key path and where it came from.

        Returns
        -------
        list of (key, value, source)
            ``key`` the file key path (``"flight.airspeed"``; the whole table for
            ``joints`` and ``envelope``), ``value`` the resolved value, and
            ``source`` one of: the scenario file (or ``"python"`` for a
            scenario built in Python) when it was given, ``"vehicle"`` for the
            stroke taken from the vehicle's ``[stroke]`` table, ``"default (of
            the law)"`` for the control law's own gains, ``"default"`` for the
            schema's default.

        Examples
        --------
        >>> sc = Scenario("x", duration=1.0)
        >>> [row for row in sc.provenance() if row[0] in ("scenario.duration", "flight.airspeed")]
        [('scenario.duration', 1.0, 'python'), ('flight.airspeed', 5.0, 'default')]
        """
        given_by = self.file or "python"
        rows = []
        for attr, (table, key) in _KEYS.items():
            value = self.vehicle_source if attr == "vehicle" else getattr(self, attr)
            if attr in self._given:
                src = given_by
            elif attr in ("frequency", "amplitude", "bias"):
                src = "vehicle"
            elif attr in ("kp", "kd"):
                value, src = self.gains[0 if attr == "kp" else 1], "default (of the law)"
            else:
                src = "default"
            rows.append((table if key is None else f"{table}.{key}", _plain(value), src))
        return rows

    def replace(self, **changes) -> "Scenario":
        """A copy with some arguments changed (None: back to the default), checked again.

        Defaults that depend on the vehicle follow a new ``vehicle``.
        """
        unknown = sorted(set(changes) - {f.name for f in dataclasses.fields(self) if f.init})
        if unknown:
            raise TypeError(f"Scenario has no argument(s) {unknown}")
        args = {**self._given, "vehicle": self.vehicle, "vehicle_source": self.vehicle_source}  # not loaded again
        if "vehicle" in changes and "vehicle_source" not in changes:
            args.pop("vehicle_source")
        args.update(changes)
        return Scenario(**args)

    def with_pitched_wings(self, vehicle, vehicle_source: str) -> "Scenario":
        """A copy flying ``vehicle``, a variant of this scenario's with only its lifting surfaces' numbers changed.

        Equal to ``replace(vehicle=vehicle, vehicle_source=vehicle_source)`` (every resolved
        value the same) without resolving and checking the scenario again: nothing a scenario
        resolves or checks reads the surfaces' incidences and twist gains (the trim parameters
        ``wing.incidence`` and ``wing.twist_gain`` change only those). A vehicle that differs in
        anything else (bodies, stroke, parasite drag, name, the surfaces' names and bodies) is
        resolved in full by :meth:`replace`. The copy shares this scenario's resolved mappings (``hold``,
        ``aero_params``, ``envelope``, ...), which are not to be edited in place.

        Parameters
        ----------
        vehicle : Vehicle
        vehicle_source : str
            How the vehicle is named in outputs.

        Returns
        -------
        Scenario
        """
        old = self.vehicle
        same = (isinstance(vehicle, Vehicle) and vehicle.bodies is old.bodies and vehicle.stroke is old.stroke
                and vehicle.parasite_drag is old.parasite_drag and vehicle.name == old.name
                and vehicle.description == old.description and old.same_surface_layout(vehicle.surfaces))
        if not same:
            return self.replace(vehicle=vehicle, vehicle_source=vehicle_source)
        out = copy.copy(self)
        object.__setattr__(out, "_given", {**self._given, "vehicle": vehicle, "vehicle_source": vehicle_source})
        object.__setattr__(out, "vehicle", vehicle)
        object.__setattr__(out, "vehicle_source", vehicle_source)
        return out

    def setup(self, parameters: Mapping[str, float] | None = None):
        """Build the model, aerodynamics, reference and controller, with trim parameters applied.

        Returns
        -------
        FlightSetup
        """
        from .setup import FlightSetup

        return FlightSetup.build(self, dict(parameters or {}))


def _with_inflow_speed(params: dict, airspeed: float) -> dict:
    """The aerodynamic parameters with an inflow's flight speed defaulting to the scenario's airspeed."""
    if params.get("inflow_factor", 0.0) > 0.0 and params.get("inflow_airspeed") is None:
        return {**params, "inflow_airspeed": float(airspeed)}
    return params


def _params_type(model: str):
    if model == "none":
        return None
    from .. import aero

    return aero.MODELS[model].params_type


def _plain(value):
    """Python containers as a TOML parser gives them (lists and dicts), so one schema reads both."""
    if isinstance(value, Mapping):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


def _document(given: dict) -> dict:
    doc: dict = {}
    for attr, (table, key) in _KEYS.items():
        if attr not in given or (attr == "vehicle" and not isinstance(given[attr], (str, os.PathLike))):
            continue
        value = _plain(given[attr])
        if isinstance(value, os.PathLike):
            value = os.fspath(value)
        if key is None:
            doc[table] = value
        else:
            doc.setdefault(table, {})[key] = value
    doc.setdefault("scenario", {})
    return doc


def _resolve(given: dict) -> dict:
    """Every attribute of a scenario from the arguments given: schema defaults, vehicle defaults, checks."""
    doc = schema.validate_document(_document(given))
    sc, fl, st, ae, ct, tr, it, en = (doc.scenario, doc.flight, doc.stroke, doc.aero, doc.control, doc.trim,
                                      doc.integration, doc.envelope)
    out: dict[str, Any] = {"name": sc.name, "description": sc.description, "duration": sc.duration,
                           "airspeed": fl.airspeed, "altitude": fl.altitude, "climb_rate": fl.climb_rate,
                           "pitch": fl.pitch, "phase": st.phase}
    # vehicle
    replaced = isinstance(given.get("vehicle"), Vehicle)
    if replaced:
        vehicle = given["vehicle"]
        source = given.get("vehicle_source") or vehicle.name
    elif sc.vehicle in PRESETS:
        vehicle, source = PRESETS[sc.vehicle](), sc.vehicle
    else:
        path = Path(sc.vehicle)
        if not path.is_absolute() and given.get("base_dir") is not None:
            path = Path(given["base_dir"]) / path
        if not path.is_file():
            raise InputError("scenario.vehicle", sc.vehicle, f"neither a preset ({sorted(PRESETS)}) nor an existing file")
        vehicle, source = load_vehicle(path), sc.vehicle
    out["vehicle"], out["vehicle_source"] = vehicle, given.get("vehicle_source") or source
    stroke = vehicle.stroke
    if stroke is None:
        raise InputError("scenario.vehicle", out["vehicle_source"],
                         f"vehicle {vehicle.name!r} has no [stroke] table naming its flapping joints")
    out["frequency"] = stroke.frequency if st.frequency is None else st.frequency
    out["amplitude"] = stroke.amplitude if st.amplitude is None else st.amplitude
    out["bias"] = stroke.bias if st.bias is None else st.bias
    # held joints: the paper's tail where the vehicle has such joints, then the given ones
    hold = {j: a for j, a in schema.PAPER_TAIL.items() if j in vehicle.joint_names and j not in stroke.joints}
    for j, angle in doc.joints.items():
        if j not in vehicle.joint_names:
            hint = (f"; this scenario holds joints of another vehicle: give one written for {vehicle.name!r} "
                    "with --scenario (see docs/scenarios.md)") if replaced else ""
            raise InputError(f"joints.{j}", angle, f"unknown joint (joints are {list(vehicle.joint_names)}){hint}")
        if j in stroke.joints:
            raise InputError(f"joints.{j}", angle, "a flapping joint cannot also be held")
        hold[j] = angle
    out["hold"] = hold
    # aerodynamics
    out.update(aero_model=ae.model, strips=ae.strips, wind=ae.wind, altitude_isa=ae.altitude_isa)
    if ae.density is not None and ae.altitude_isa is not None:
        raise InputError("aero.altitude_isa", ae.altitude_isa, "give density or altitude_isa, not both")
    if ae.altitude_isa is not None:
        from ..aero import isa_density

        out["density"] = isa_density(ae.altitude_isa)
    else:
        out["density"] = schema.SEA_LEVEL_DENSITY if ae.density is None else ae.density
    params_type = _params_type(ae.model)
    if params_type is None:
        if ae.params:
            raise InputError("aero.params", dict(ae.params), "no aerodynamic model: no parameters allowed")
        out["aero_params"] = {}
    else:
        allowed = {f.name for f in dataclasses.fields(params_type)}
        for k, v in ae.params.items():
            if k not in allowed:
                raise InputError(f"aero.params.{k}", v, f"unknown parameter (allowed: {sorted(allowed)})")
        params = {k: v for k, v in schema.PAPER_AERO_PARAMS.items() if k in allowed}
        params.update(ae.params)
        try:
            params_type(**_with_inflow_speed(params, fl.airspeed))
        except InputError as exc:
            raise exc.with_key(exc.key) from None
        except (TypeError, ValueError) as exc:
            raise InputError("aero.params", params, str(exc)) from None
        out["aero_params"] = params
    # control
    if ct.law == "prescribed" and (ct.kp is not None or ct.kd is not None):
        key = "kp" if ct.kp is not None else "kd"
        raise InputError(f"control.{key}", _plain(getattr(ct, key)), "prescribed motion has no gains")
    for key in ("kp", "kd"):
        g = getattr(ct, key)
        if isinstance(g, tuple) and len(g) != vehicle.n_joints:
            raise InputError(f"control.{key}", list(g), f"give one number or {vehicle.n_joints} (one per joint)")
    out.update(law=ct.law, kp=ct.kp, kd=ct.kd)
    # trim
    for i, name in enumerate(tr.free):
        _check_trim_name(f"trim.free[{i}]", name, vehicle, params_type)
    if (tr.enabled and len(tr.free) != 2) or len(tr.free) > 2:
        raise InputError("trim.free", list(tr.free), "level-flight trim needs exactly two free parameters "
                                                     "(mean airspeed and mean climb rate are the two extra conditions)"
                         + ("" if tr.enabled else "; with trim disabled at most two start the cycle-averaged guess"))
    for k in tr.initial:
        _check_trim_name(f"trim.initial.{k}", k, vehicle, params_type)
    # starting values: the given ones, the registry's for the other free parameters
    known = SimpleNamespace(amplitude=out["amplitude"], bias=out["bias"], hold=hold,
                            aero_parameters=None if params_type is None else params_type(
                                **_with_inflow_speed(out["aero_params"], fl.airspeed)))
    initial = {}
    for name in tr.free:
        entry = trim_parameter(name)
        initial[name] = float(entry.start(known, name[len(entry.prefix):]))
    initial.update(tr.initial)
    nearest_keys = (*schema.NEAREST_STATE_KEYS, *tr.free)
    for k in tr.nearest:
        if k not in nearest_keys:
            raise InputError(f"trim.nearest.{k}", tr.nearest[k], f"unknown key (use {', '.join(nearest_keys)})")
    if tr.select == "nearest" and not tr.nearest:
        raise InputError("trim.nearest", {}, "select = 'nearest' needs values to measure from "
                                             f"(some of {', '.join(nearest_keys)})")
    out.update(trim_enabled=tr.enabled, trim_free=tr.free, trim_initial=initial,
               trim_tolerance=tr.tolerance, trim_max_iterations=tr.max_iterations,
               trim_select=tr.select, trim_nearest=dict(tr.nearest), trim_starts=tr.starts)
    # integration and envelope
    if it.output_dt > sc.duration:
        raise InputError("integration.output_dt", it.output_dt, f"must not exceed the duration ({sc.duration} s)")
    out.update(method=it.method, rtol=it.rtol, atol=it.atol, output_dt=it.output_dt)
    out["envelope"] = en.model_dump()
    ap = doc.autopilot.model_dump()
    ap["steps"] = [dict(x) for x in ap["steps"]]
    ap["inputs"] = list(ap["inputs"])
    from ..control.inputs import INPUTS

    for i, name in enumerate(ap["inputs"]):
        if name not in INPUTS and not name.startswith("joint:"):
            raise InputError(f"autopilot.inputs[{i}]", name, f"unknown input (use one of {', '.join(INPUTS)})")
    if ap["enabled"] and not ap["inputs"]:
        raise InputError("autopilot.inputs", ap["inputs"], "the enabled autopilot needs at least one input (e.g. "
                         "tail_pitch, tail_roll, stroke_amplitude)")
    if ap["enabled"] and ct.law != "partial_feedback_linearization":
        raise InputError("control.law", ct.law, "the autopilot needs partial_feedback_linearization")
    out["autopilot"] = ap
    gu = doc.gust.model_dump()
    gu["velocity"] = list(gu["velocity"])
    out["gust"] = gu
    out["turbulence"] = doc.turbulence.model_dump()
    if doc.sensors is not None and doc.sensors.imu is None and doc.sensors.mocap is None:
        raise InputError("sensors", _plain(given.get("sensors")), "no sensor: give a [sensors.imu] or "
                         "[sensors.mocap] table (or leave [sensors] out)")
    out["sensors"] = None if doc.sensors is None else _sensor_table(doc.sensors)
    if fl.altitude <= en.min_altitude:
        raise InputError("flight.altitude", fl.altitude, f"must be above envelope.min_altitude ({en.min_altitude} m)")
    out["source"] = given.get("source", "<scenario>")
    return out


def _sensor_table(table) -> dict:
    """The ``[sensors]`` table as plain values (tuples as lists), the unset sensors left out."""
    d = table.model_dump(exclude_none=False)
    out = {"seed": d["seed"]}
    for k in ("imu", "mocap"):
        if d[k] is not None:
            out[k] = _plain(d[k])
    return out


def _check_trim_name(key: str, name: str, vehicle: Vehicle, params_type) -> None:
    try:
        entry = trim_parameter(name)
    except KeyError:
        kinds = ", ".join(p.pattern for p in TRIM_PARAMETERS)
        raise InputError(key, name, f"unknown trim parameter (use one of {kinds})") from None
    rule = entry.check(vehicle, name[len(entry.prefix):], params_type)
    if rule is not None:
        raise InputError(key, name, rule)


def _flatten(doc: Mapping[str, Any]) -> dict:
    """Scenario arguments of the keys a (validated) document gives."""
    out = {}
    for attr, (table, key) in _KEYS.items():
        section = doc.get(table)
        if section is None:
            continue
        if key is None:
            out[attr] = section
        elif key in section:
            out[attr] = section[key]
    return out


def scenario_from_dict(doc: Mapping[str, Any], *, base_dir=None, source: str = "<scenario>",
                       vehicle: Vehicle | None = None, vehicle_source: str | None = None) -> Scenario:
    """Build a :class:`Scenario` from a parsed TOML document (strict: unknown keys are errors).

    ``vehicle`` (with ``vehicle_source`` naming it) replaces the vehicle the
    document names; every vehicle-dependent default (stroke, held joints) and
    check then uses it.
    """
    schema.validate_document(dict(doc))  # the file's own key paths in errors, before anything is built
    args = _flatten(doc)
    if vehicle is not None:
        args["vehicle"], args["vehicle_source"] = vehicle, vehicle_source or vehicle.name
    return Scenario(**args, source=source, base_dir=base_dir)


def loads_scenario(text: str, *, file: str = "<string>", base_dir=None, vehicle: Vehicle | None = None,
                   vehicle_source: str | None = None) -> Scenario:
    """Parse a scenario from TOML text; errors name ``file``; ``vehicle`` replaces the one it names."""
    doc = parse_toml(text, file)
    try:
        return scenario_from_dict(doc, base_dir=base_dir, source=file, vehicle=vehicle,
                                  vehicle_source=vehicle_source)
    except InputError as exc:
        if exc.file:  # from a vehicle file named by the scenario, or already named
            raise
        raise exc.with_file(file) from None


def packaged_scenarios() -> list[str]:
    """Names of the scenarios shipped with the package (``load_scenario`` takes them)."""
    return sorted(p.stem for p in SCENARIO_FOLDER.glob("*.toml"))


def load_scenario(path, *, vehicle: Vehicle | None = None, vehicle_source: str | None = None) -> Scenario:
    """Load a scenario TOML file, or a packaged scenario by name.

    Vehicle paths inside are relative to the file; ``vehicle`` replaces the
    vehicle the file names (as ``--vehicle`` does).
    """
    path = Path(path)
    if not path.exists() and path.suffix == "" and str(path) in packaged_scenarios():
        path = SCENARIO_FOLDER / f"{path}.toml"
    try:
        text = read_text(path, "scenario file")
    except InputError as exc:
        if path.suffix != "" or path.exists():
            raise
        raise InputError.rule_only("", f"{exc.rule}; packaged scenarios: {packaged_scenarios()}",
                         file=str(path)) from None
    return loads_scenario(text, file=str(path), base_dir=path.parent, vehicle=vehicle, vehicle_source=vehicle_source)


def default_scenario(*, vehicle: Vehicle | None = None, vehicle_source: str | None = None) -> Scenario:
    """The paper's case: trimmed straight-and-level flight of the modified Slow Hawk (or of ``vehicle``)."""
    return load_scenario(DEFAULT_SCENARIO_FILE, vehicle=vehicle, vehicle_source=vehicle_source)
