"""Flight scenarios: what to fly, described in a TOML file.

A scenario names the vehicle, the flight condition, the stroke, the held
joints, the aerodynamic model, the control law, the trim problem and the
integration settings. The paper's case ships as the default scenario
(``scenarios/paper_level_flight.toml`` in the package); every key is
optional except ``[scenario].name``, and omitted keys take the paper's values.

Layout::

    [scenario]
    name = "paper_level_flight"
    vehicle = "slow_hawk"       # preset name, or a vehicle TOML path (relative to this file)
    duration = 5.0              # s, simulated after trim

    [flight]
    airspeed = 5.0              # m/s: initial guess, and the trimmed mean airspeed
    altitude = 50.0             # m
    climb_rate = 0.0            # m/s: requested mean climb rate
    pitch = 0.2                 # rad: initial guess of the pitch attitude

    [stroke]                    # default: the vehicle's [stroke]
    frequency = 4.7             # Hz
    amplitude = 0.6             # rad
    bias = 0.3                  # rad
    phase = 0.0                 # rad

    [joints]                    # joints held at constant angles [rad]
    theta13 = -0.3491
    theta23 = 0.0

    [aero]
    model = "quasi_steady"      # quasi_steady | wagner | delaurier | none
    strips = 20                 # per surface
    density = 1.225             # kg/m^3 (or altitude_isa = ...)
    wind = [0.0, 0.0, 0.0]      # m/s, inertial frame
    [aero.params]               # the model's parameters (see docs/aerodynamics.md)
    wing_lift_scale = 1.0

    [control]
    law = "partial_feedback_linearization"   # | computed_torque | prescribed
    kp = 1.0e2                  # 1/s^2 (number, or one per joint); computed_torque default 2.5e6
    kd = 2.0e1                  # 1/s; computed_torque default 3.2e3

    [trim]
    enabled = true
    free = ["wing.incidence", "wing.twist_gain"]
    initial = { "wing.incidence" = 0.2, "wing.twist_gain" = 0.03 }
    tolerance = 1e-9
    max_iterations = 40

    [integration]
    method = "auto"             # auto | DOP853 | LSODA | Radau | BDF | RK45
    rtol = 1e-9
    atol = 1e-10
    output_dt = 0.002           # s

    [envelope]
    max_speed = 30.0         # m/s
    max_pitch = 1.4835          # rad
    max_roll = 1.5708           # rad
    min_altitude = 0.0          # m

Trim parameter names (``[trim].free``): ``wing.incidence`` (added to the
incidence of every station of the surfaces carried by the stroke bodies
[rad]), ``wing.twist_gain`` (passive twist of those surfaces [s]),
``stroke.amplitude``, ``stroke.bias`` [rad], ``joint.<name>`` (a held
joint's angle [rad], e.g. ``joint.theta13`` for the tail pitch) and
``aero.<parameter>`` (a numeric aerodynamic parameter, e.g.
``aero.wing_lift_scale``).
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, Mapping

from .vehicle import Vehicle, load_vehicle, slow_hawk
from .vehicle.errors import InputError
from .vehicle.io import _Table

__all__ = ["Scenario", "load_scenario", "loads_scenario", "default_scenario", "DEFAULT_SCENARIO_FILE",
           "FlightSetup", "TRIM_PARAMETER_KINDS"]

#: Path of the packaged default scenario (the paper's trimmed level flight).
DEFAULT_SCENARIO_FILE = Path(str(resources.files("ornithopter") / "scenarios" / "paper_level_flight.toml"))

PRESETS = {"slow_hawk": slow_hawk}
AERO_MODELS = ("quasi_steady", "wagner", "delaurier", "none")
LAWS = ("computed_torque", "partial_feedback_linearization", "prescribed")
METHODS = ("auto", "DOP853", "LSODA", "Radau", "BDF", "RK45")
TRIM_PARAMETER_KINDS = ("wing.incidence", "wing.twist_gain", "stroke.amplitude", "stroke.bias", "joint.<name>",
                        "aero.<parameter>")


def _num(t: _Table, key: str, default: float, *, positive: bool = False, nonneg: bool = False) -> float:
    val = t.get(key, default)
    if isinstance(val, bool) or not isinstance(val, (int, float)):
        raise InputError(t.path(key), val, "must be a number")
    val = float(val)
    if not math.isfinite(val):
        raise InputError(t.path(key), val, "must be finite (no NaN or inf)")
    if positive and val <= 0:
        raise InputError(t.path(key), val, "must be positive")
    if nonneg and val < 0:
        raise InputError(t.path(key), val, "must be non-negative")
    return val


def _gain(t: _Table, key: str, default):
    val = t.get(key, default)
    vals = val if isinstance(val, list) else [val]
    out = []
    for i, x in enumerate(vals):
        if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x) or x <= 0:
            raise InputError(t.path(key) + (f"[{i}]" if isinstance(val, list) else ""), x,
                             "gains must be positive finite numbers")
        out.append(float(x))
    return out[0] if not isinstance(val, list) else tuple(out)


@dataclass(frozen=True)
class Scenario:
    """A flight scenario (see the module docstring for the file layout).

    Attributes
    ----------
    name : str
    vehicle : Vehicle
    vehicle_source : str
        Preset name or file the vehicle came from.
    duration : float [s]
    airspeed, altitude, climb_rate, pitch : float [m/s, m, m/s, rad]
    frequency, amplitude, bias, phase : float [Hz, rad, rad, rad]
    hold : dict of joint name -> angle [rad]
    aero_model : str
    strips : int
    density : float [kg/m^3]
    wind : (3,) tuple [m/s]
    aero_params : dict
    law : str
    kp, kd : float, tuple or None
        Gains; None takes the law's defaults (:attr:`gains`).
    trim_enabled : bool
    trim_free : tuple of str
    trim_initial : dict
    trim_tolerance : float
    trim_max_iterations : int
    method : str
    rtol, atol, output_dt : float
    envelope : dict
    source : str
        File the scenario came from.
    """

    name: str
    vehicle: Vehicle
    vehicle_source: str = "slow_hawk"
    duration: float = 5.0
    airspeed: float = 5.0
    altitude: float = 50.0
    climb_rate: float = 0.0
    pitch: float = 0.2
    frequency: float = 4.7
    amplitude: float = 0.5
    bias: float = 0.0
    phase: float = 0.0
    hold: Mapping[str, float] = field(default_factory=dict)
    aero_model: str = "quasi_steady"
    strips: int = 20
    density: float = 1.225
    wind: tuple = (0.0, 0.0, 0.0)
    aero_params: Mapping[str, Any] = field(default_factory=dict)
    law: str = "partial_feedback_linearization"
    kp: Any = None
    kd: Any = None
    trim_enabled: bool = True
    trim_free: tuple = ("wing.incidence", "wing.twist_gain")
    trim_initial: Mapping[str, float] = field(default_factory=dict)
    trim_tolerance: float = 1e-9
    trim_max_iterations: int = 40
    method: str = "auto"
    rtol: float = 1e-9
    atol: float = 1e-10
    output_dt: float = 0.002
    envelope: Mapping[str, float] = field(default_factory=dict)
    source: str = "<scenario>"

    @property
    def gains(self) -> tuple:
        """(kp, kd) of the control law, the law's defaults where unset (prescribed motion has none)."""
        from .control import CONTROLLERS

        if self.law == "prescribed":
            return (None, None)
        cls = CONTROLLERS[self.law]
        return (cls.kp if self.kp is None else self.kp, cls.kd if self.kd is None else self.kd)

    @property
    def period(self) -> float:
        """float [s]: flap period 1/f."""
        return 1.0 / self.frequency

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
                     "tolerance": self.trim_tolerance, "max_iterations": self.trim_max_iterations}
        d["envelope"] = dict(self.envelope)
        d["source"] = self.source
        return d

    def replace(self, **changes) -> "Scenario":
        """A copy with some fields changed."""
        return dataclasses.replace(self, **changes)

    def setup(self, parameters: Mapping[str, float] | None = None) -> "FlightSetup":
        """Build the model, aerodynamics, reference and controller, with trim parameters applied."""
        return FlightSetup.build(self, dict(parameters or {}))


def _check_trim_name(key: str, name, vehicle: Vehicle, aero_params_type) -> None:
    if not isinstance(name, str):
        raise InputError(key, name, "must be a string")
    if name in ("wing.incidence", "wing.twist_gain", "stroke.amplitude", "stroke.bias"):
        return
    if name.startswith("joint."):
        j = name[6:]
        if j not in vehicle.joint_names:
            raise InputError(key, name, f"unknown joint (joints are {list(vehicle.joint_names)})")
        if vehicle.stroke is not None and j in vehicle.stroke.joints:
            raise InputError(key, name, "a flapping joint follows the stroke and cannot be a trim parameter "
                                        "(use stroke.amplitude or stroke.bias)")
        return
    if name.startswith("aero."):
        field_names = {f.name for f in dataclasses.fields(aero_params_type)} if aero_params_type else set()
        if name[5:] not in field_names:
            raise InputError(key, name, f"not a parameter of this aerodynamic model (parameters: {sorted(field_names)})")
        return
    raise InputError(key, name, f"unknown trim parameter (use one of {', '.join(TRIM_PARAMETER_KINDS)})")


def _aero_params_type(model: str):
    if model == "none":
        return None
    from . import aero

    return aero.MODELS[model].params_type


def scenario_from_dict(doc: Mapping[str, Any], *, base_dir: Path | None = None, source: str = "<scenario>",
                       vehicle: Vehicle | None = None, vehicle_source: str | None = None) -> Scenario:
    """Build a :class:`Scenario` from a parsed TOML document (strict: unknown keys are errors).

    ``vehicle`` (with ``vehicle_source`` naming it) replaces the vehicle the
    document names; every vehicle-dependent default (stroke amplitude and
    bias) and check (held joints, gains per joint) then uses it.
    """
    _Table("", doc, {"scenario": True, "flight": False, "stroke": False, "joints": False, "aero": False,
                     "control": False, "trim": False, "integration": False, "envelope": False})
    sc = _Table("scenario", doc["scenario"], {"name": True, "vehicle": False, "duration": False, "description": False})
    name = sc.string("name")
    vsrc = sc.string("vehicle", "slow_hawk")
    override = vehicle is not None
    if vehicle is not None:
        vsrc = vehicle_source or vehicle.name
    elif vsrc in PRESETS:
        vehicle = PRESETS[vsrc]()
    else:
        path = Path(vsrc)
        if not path.is_absolute() and base_dir is not None:
            path = base_dir / path
        if not path.exists():
            raise InputError("scenario.vehicle", vsrc, f"neither a preset ({sorted(PRESETS)}) nor an existing file")
        vehicle = load_vehicle(path)
    duration = _num(sc, "duration", 5.0, positive=True)
    fl = _Table("flight", doc.get("flight", {}), {"airspeed": False, "altitude": False, "climb_rate": False,
                                                  "pitch": False})
    airspeed = _num(fl, "airspeed", 5.0, positive=True)
    altitude = _num(fl, "altitude", 50.0)
    climb = _num(fl, "climb_rate", 0.0)
    pitch = _num(fl, "pitch", 0.2)
    stroke = vehicle.stroke
    st = _Table("stroke", doc.get("stroke", {}), {"frequency": False, "amplitude": False, "bias": False, "phase": False})
    if stroke is None:
        raise InputError("scenario.vehicle", vsrc, f"vehicle {vehicle.name!r} has no [stroke] table naming its "
                                                   "flapping joints")
    frequency = _num(st, "frequency", stroke.frequency, positive=True)
    amplitude = _num(st, "amplitude", stroke.amplitude, nonneg=True)
    bias = _num(st, "bias", stroke.bias)
    phase = _num(st, "phase", 0.0)
    jt = doc.get("joints", {})
    if not isinstance(jt, Mapping):
        raise InputError("joints", jt, "must be a table of joint name = angle")
    hold = {}
    stroke_joints = stroke.joints if stroke else ()
    for k, val in jt.items():
        if k not in vehicle.joint_names:
            hint = (f"; this scenario holds joints of another vehicle: give one written for {vehicle.name!r} "
                    "with --scenario (see docs/flight.md)") if override else ""
            raise InputError(f"joints.{k}", val, f"unknown joint (joints are {list(vehicle.joint_names)}){hint}")
        if k in stroke_joints:
            raise InputError(f"joints.{k}", val, "a flapping joint cannot also be held")
        hold[k] = _num(_Table("joints", jt, {kk: False for kk in jt}), k, 0.0)
    ae = _Table("aero", doc.get("aero", {}), {"model": False, "strips": False, "density": False, "altitude_isa": False,
                                              "wind": False, "params": False})
    aero_model = ae.string("model", "quasi_steady")
    if aero_model not in AERO_MODELS:
        raise InputError("aero.model", aero_model, f"unknown model (choose from {list(AERO_MODELS)})")
    strips = ae.get("strips", 20)
    if isinstance(strips, bool) or not isinstance(strips, int) or strips < 1:
        raise InputError("aero.strips", strips, "must be a positive integer")
    if "density" in ae.data and "altitude_isa" in ae.data:
        raise InputError("aero.altitude_isa", ae.get("altitude_isa"), "give density or altitude_isa, not both")
    if "altitude_isa" in ae.data:
        from .aero import isa_density

        density = isa_density(_num(ae, "altitude_isa", 0.0))
    else:
        density = _num(ae, "density", 1.225, positive=True)
    wind = ae.get("wind", [0.0, 0.0, 0.0])
    if (not isinstance(wind, list) or len(wind) != 3
            or not all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in wind)):
        raise InputError("aero.wind", wind, "must be a list of 3 finite numbers [m/s]")
    params_type = _aero_params_type(aero_model)
    raw_params = ae.get("params", {})
    if not isinstance(raw_params, Mapping):
        raise InputError("aero.params", raw_params, "must be a table")
    if params_type is None and raw_params:
        raise InputError("aero.params", dict(raw_params), "no aerodynamic model: no parameters allowed")
    if params_type is not None:
        allowed = {f.name for f in dataclasses.fields(params_type)}
        for k in raw_params:
            if k not in allowed:
                raise InputError(f"aero.params.{k}", raw_params[k], f"unknown parameter (allowed: {sorted(allowed)})")
        try:
            params_type(**raw_params)
        except InputError as exc:
            raise InputError(exc.key.replace("aero.params", "aero.params", 1), exc.value, exc.rule) from None
        except (TypeError, ValueError) as exc:
            raise InputError("aero.params", dict(raw_params), str(exc)) from None
    ct = _Table("control", doc.get("control", {}), {"law": False, "kp": False, "kd": False})
    law = ct.string("law", "partial_feedback_linearization")
    if law not in LAWS:
        raise InputError("control.law", law, f"unknown control law (choose from {list(LAWS)})")
    kp = _gain(ct, "kp", None) if "kp" in ct.data else None
    kd = _gain(ct, "kd", None) if "kd" in ct.data else None
    if law == "prescribed" and (kp is not None or kd is not None):
        raise InputError("control.kp" if kp is not None else "control.kd", kp if kp is not None else kd,
                         "prescribed motion has no gains")
    for key, g in (("kp", kp), ("kd", kd)):
        if isinstance(g, tuple) and len(g) != vehicle.n_joints:
            raise InputError(f"control.{key}", list(g), f"give one number or {vehicle.n_joints} (one per joint)")
    tr = _Table("trim", doc.get("trim", {}), {"enabled": False, "free": False, "initial": False, "tolerance": False,
                                              "max_iterations": False})
    enabled = tr.get("enabled", True)
    if not isinstance(enabled, bool):
        raise InputError("trim.enabled", enabled, "must be true or false")
    free = tr.get("free", ["wing.incidence", "wing.twist_gain"])
    if not isinstance(free, list):
        raise InputError("trim.free", free, "must be a list of trim parameter names")
    for i, f in enumerate(free):
        _check_trim_name(f"trim.free[{i}]", f, vehicle, params_type)
    if len(set(free)) != len(free):
        raise InputError("trim.free", free, "names must not repeat")
    if (enabled and len(free) != 2) or len(free) > 2:
        raise InputError("trim.free", free, "level-flight trim needs exactly two free parameters "
                                            "(mean airspeed and mean climb rate are the two extra conditions)"
                         + ("" if enabled else "; with trim disabled at most two start the cycle-averaged guess"))
    initial = tr.get("initial", {})
    if not isinstance(initial, Mapping):
        raise InputError("trim.initial", initial, "must be a table of parameter = value")
    init = {}
    for k, val in initial.items():
        _check_trim_name(f"trim.initial.{k}", k, vehicle, params_type)
        init[k] = _num(_Table("trim.initial", initial, {kk: False for kk in initial}), k, 0.0)
    tol = _num(tr, "tolerance", 1e-9, positive=True)
    maxit = tr.get("max_iterations", 40)
    if isinstance(maxit, bool) or not isinstance(maxit, int) or maxit < 1:
        raise InputError("trim.max_iterations", maxit, "must be a positive integer")
    it = _Table("integration", doc.get("integration", {}), {"method": False, "rtol": False, "atol": False,
                                                            "output_dt": False})
    method = it.string("method", "auto")
    if method not in METHODS:
        raise InputError("integration.method", method, f"unknown method (choose from {list(METHODS)})")
    rtol = _num(it, "rtol", 1e-9, positive=True)
    atol = _num(it, "atol", 1e-10, positive=True)
    output_dt = _num(it, "output_dt", 0.002, positive=True)
    if output_dt > duration:
        raise InputError("integration.output_dt", output_dt, f"must not exceed the duration ({duration} s)")
    en = _Table("envelope", doc.get("envelope", {}), {"max_speed": False, "max_pitch": False, "max_roll": False,
                                                      "min_altitude": False})
    envelope = {k: _num(en, k, d, positive=(k != "min_altitude")) for k, d in
                (("max_speed", 30.0), ("max_pitch", math.radians(85.0)), ("max_roll", math.radians(90.0)),
                 ("min_altitude", 0.0))}
    if altitude <= envelope["min_altitude"]:
        raise InputError("flight.altitude", altitude, f"must be above envelope.min_altitude ({envelope['min_altitude']} m)")
    return Scenario(name=name, vehicle=vehicle, vehicle_source=vsrc, duration=duration, airspeed=airspeed,
                    altitude=altitude, climb_rate=climb, pitch=pitch, frequency=frequency, amplitude=amplitude,
                    bias=bias, phase=phase, hold=hold, aero_model=aero_model, strips=strips, density=density,
                    wind=tuple(float(x) for x in wind), aero_params=dict(raw_params), law=law, kp=kp, kd=kd,
                    trim_enabled=enabled, trim_free=tuple(free), trim_initial=init, trim_tolerance=tol,
                    trim_max_iterations=maxit, method=method, rtol=rtol, atol=atol, output_dt=output_dt,
                    envelope=envelope, source=source)


def loads_scenario(text: str, *, file: str = "<string>", base_dir: Path | None = None,
                   vehicle: Vehicle | None = None, vehicle_source: str | None = None) -> Scenario:
    """Parse a scenario from TOML text; errors name ``file``; ``vehicle`` replaces the one it names."""
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError("", InputError._NO_VALUE, f"malformed TOML: {exc}", file=file) from None
    try:
        return scenario_from_dict(doc, base_dir=base_dir, source=file, vehicle=vehicle,
                                  vehicle_source=vehicle_source)
    except InputError as exc:
        if exc.file:  # from a vehicle file named by the scenario
            raise
        raise exc.with_file(file) from None


def load_scenario(path, *, vehicle: Vehicle | None = None, vehicle_source: str | None = None) -> Scenario:
    """Load a scenario TOML file (vehicle paths inside are relative to the file).

    ``vehicle`` replaces the vehicle the file names (as ``--vehicle`` does).
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError("", InputError._NO_VALUE, f"cannot read scenario file ({exc.__class__.__name__}: {exc})",
                         file=str(path)) from None
    return loads_scenario(text, file=str(path), base_dir=path.parent, vehicle=vehicle, vehicle_source=vehicle_source)


def default_scenario(*, vehicle: Vehicle | None = None, vehicle_source: str | None = None) -> Scenario:
    """The paper's case: trimmed straight-and-level flight of the modified Slow Hawk (or of ``vehicle``)."""
    return load_scenario(DEFAULT_SCENARIO_FILE, vehicle=vehicle, vehicle_source=vehicle_source)


# ---------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class FlightSetup:
    """Everything a simulation of a scenario needs, with trim parameters applied.

    Attributes
    ----------
    scenario : Scenario
    parameters : dict
        Trim parameter values applied.
    vehicle : Vehicle
        The scenario's vehicle with surface changes applied.
    model : ornithopter.dynamics.Model
    aero : aerodynamic model or None
    reference : JointReference
    controller : control law
    method : str
        Integration method resolved from ``auto``.
    """

    scenario: Scenario
    parameters: dict
    vehicle: Vehicle
    model: Any
    aero: Any
    reference: Any
    controller: Any
    method: str

    @classmethod
    def build(cls, scenario: Scenario, parameters: dict) -> "FlightSetup":
        from .control import flapping_reference, make_controller
        from .dynamics import Model

        vehicle = scenario.vehicle
        amplitude, bias = scenario.amplitude, scenario.bias
        hold = dict(scenario.hold)
        aero_params = dict(scenario.aero_params)
        d_inc = 0.0
        twist = None
        for name, val in parameters.items():
            val = float(val)
            if name == "wing.incidence":
                d_inc = val
            elif name == "wing.twist_gain":
                twist = val
            elif name == "stroke.amplitude":
                amplitude = val
            elif name == "stroke.bias":
                bias = val
            elif name.startswith("joint."):
                hold[name[6:]] = val
            elif name.startswith("aero."):
                aero_params[name[5:]] = val
            else:
                raise KeyError(f"unknown trim parameter {name!r}")
        if d_inc != 0.0 or twist is not None:
            vehicle = _wing_surfaces_changed(vehicle, d_inc, twist)
        model = Model(vehicle)
        reference = flapping_reference(vehicle, frequency=scenario.frequency, amplitude=amplitude, bias=bias,
                                       phase=scenario.phase, hold=hold)
        if scenario.law == "prescribed":
            controller = make_controller("prescribed")
        else:
            kp, kd = scenario.gains
            controller = make_controller(scenario.law, kp=kp, kd=kd)
        aero = None
        if scenario.aero_model != "none":
            from . import aero as aero_pkg

            cls_ = aero_pkg.MODELS[scenario.aero_model]
            params = cls_.params_type(**aero_params)
            env = aero_pkg.Environment(density=scenario.density, wind_i=scenario.wind)
            aero = cls_(vehicle, params=params, environment=env, n_strips=scenario.strips)
        method = scenario.method
        if method == "auto":
            method = "LSODA" if scenario.law == "computed_torque" else "DOP853"
        return cls(scenario, dict(parameters), vehicle, model, aero, reference, controller, method)

    def simulator(self):
        """A :class:`~ornithopter.sim.Simulator` of this setup."""
        from .sim import Simulator

        return Simulator(self.model, self.reference, self.controller, forces=self.aero)

    def envelope(self):
        """The scenario's :class:`~ornithopter.sim.Envelope`."""
        from .sim import Envelope

        return Envelope(**self.scenario.envelope)


def _wing_surfaces_changed(vehicle: Vehicle, d_incidence: float, twist_gain: float | None) -> Vehicle:
    """Vehicle with the surfaces of the stroke bodies pitched by ``d_incidence`` and/or given a twist gain."""
    stroke = vehicle.stroke
    if stroke is None:
        raise InputError("trim.free", "wing.*", "the vehicle has no [stroke]: no wing surfaces to change")
    bodies = {b.name for b in vehicle.bodies[1:] if b.joint.name in stroke.joints}
    surfaces = []
    for s in vehicle.surfaces:
        if s.body in bodies:
            stations = tuple(dataclasses.replace(st, incidence=st.incidence + d_incidence) for st in s.stations)
            s = dataclasses.replace(s, stations=stations,
                                    twist_gain=s.twist_gain if twist_gain is None else twist_gain)
        surfaces.append(s)
    return dataclasses.replace(vehicle, surfaces=tuple(surfaces))
