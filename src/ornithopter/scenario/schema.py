"""The scenario schema: every table, key, type, rule and default of a scenario, in one place.

A scenario file is TOML; a scenario built in Python (:class:`~ornithopter.scenario.Scenario`)
goes through the same schema, so both fly the same case from the same defaults.
The defaults are the paper's case (Grauer & Hubbard, section V): trimmed
straight-and-level flight at 5 m/s, wings flapped at 4.7 Hz, tail pitched
−0.3491 rad. A file holding only ``[scenario]`` and ``name = "..."`` flies it.

Three kinds of default depend on the vehicle, and are resolved against it
(:func:`~ornithopter.scenario.Scenario`):

- ``[stroke]`` frequency, amplitude and bias: the vehicle's own ``[stroke]``;
- ``[joints]``: :data:`PAPER_TAIL` (θ13 = −0.3491 rad, θ23 = 0) for the joints
  of that name the vehicle has outside its stroke; its other non-flapping
  joints sit at 0;
- ``[aero.params]``: :data:`PAPER_AERO_PARAMS` for the keys the chosen model
  has, the model's own defaults for the rest.

A table given in a file adds to these defaults key by key (``[joints]`` with
only ``theta23 = 0.1`` keeps θ13 at −0.3491).

Validation is strict: unknown tables and keys, wrong types (a string for a
number, ``1`` for ``true``), NaN and infinities and out-of-range values are
errors, reported as :class:`~ornithopter.errors.InputError` naming the file,
the key path, the value and the rule (:func:`validate_document`).
"""

from __future__ import annotations


import math
import numbers
from typing import Annotated, Any

from pydantic import BeforeValidator, Field, ValidationError

from ..errors import InputError
from ..limits import LIMITS
from ..validation import (Bounded, Flag, Number, RuleBroken, StrictTable, Text, bounded, bounded_rule, first_error,
                          input_error, vector_of)
from ..validation import choice as _choice
from ..validation import rule as _rule

__all__ = ["ScenarioDocument"]

AERO_MODELS = ("quasi_steady", "wagner", "delaurier", "none")
LAWS = ("computed_torque", "partial_feedback_linearization", "prescribed")
#: Rules choosing which periodic orbit the trim returns (docs/orbits.md): the one the solver reaches from the
#: cycle-averaged guess, or, after a search for every orbit, the first stable one, the one needing the least mean
#: joint power, the one nearest ``[trim] nearest``.
SELECT_RULES = ("first", "stable", "min_power", "nearest")
#: Keys of ``[trim] nearest`` besides the free parameters: the orbit's initial body state.
NEAREST_STATE_KEYS = ("u", "w", "q", "pitch")
METHODS = ("auto", "DOP853", "LSODA", "Radau", "BDF", "RK45")

#: Held joints of the paper's trim [rad]: tail pitch trailing edge up 20°, tail not rolled.
PAPER_TAIL = {"theta13": -0.3491, "theta23": 0.0}

#: Aerodynamic parameters of the paper's case: the thin-airfoil lift slope 2π, and a stall
#: blend centred at 0.5 rad (attached flow up to about 29° before the flat-plate blend).
PAPER_AERO_PARAMS = {"lift_slope": "thin_airfoil", "stall_angle": 0.5}

#: Air density at sea level, ISA [kg/m³].
SEA_LEVEL_DENSITY = 1.225


# ------------------------------------------------------------------ value rules


def _positive_int(limit):
    def check(value):
        if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 1:
            raise _rule("must be a positive integer")
        return bounded(value, limit)

    return BeforeValidator(check)


def _gain(limit):
    def check(value):
        values = value if isinstance(value, list) else [value]
        for i, x in enumerate(values):
            if bounded_rule(x, limit, "positive") is not None:
                raise _rule(f"gains must be positive finite numbers; {LIMITS[limit].rule}",
                            index=i if isinstance(value, list) else None)
        return tuple(float(x) for x in values) if isinstance(value, list) else float(value)

    return BeforeValidator(check)


def _vector3(value):
    try:
        return vector_of(value, "velocity")
    except RuleBroken:
        raise _rule(f"must be a list of 3 finite numbers; each {LIMITS['velocity'].rule}") from None


def _names(value):
    if not isinstance(value, list) or not all(isinstance(x, str) for x in value):
        raise _rule("must be a list of trim parameter names")
    if len(set(value)) != len(value):
        raise _rule("names must not repeat")
    return tuple(value)


def _table_of_numbers(what):
    def check(value):
        if not isinstance(value, dict):
            raise _rule(f"must be a table of {what}")
        return {k: value[k] for k in value}

    return BeforeValidator(check)


def _table(value):
    if not isinstance(value, dict):
        raise _rule("must be a table")
    return value


# Every number of a scenario, with its range from ornithopter.limits.LIMITS.
Strips = Annotated[int, _positive_int("strips")]
Iterations = Annotated[int, _positive_int("iterations")]
KpGain = Annotated[Any, _gain("kp")]
KdGain = Annotated[Any, _gain("kd")]
Duration = Bounded("duration", "positive")
EventTime = Bounded("time", "non-negative")
TimeSpan = Bounded("time_span", "positive")
OutputStep = Bounded("output_dt", "positive")
Airspeed = Bounded("airspeed", "positive")
Velocity = Bounded("velocity")
Altitude = Bounded("altitude")
IsaAltitude = Bounded("isa_altitude")
Angle = Bounded("angle")
Frequency = Bounded("frequency", "positive")
Amplitude = Bounded("stroke_amplitude", "non-negative")
Density = Bounded("density", "positive")
AttitudeLimit = Bounded("attitude_limit", "positive")
Tolerance = Bounded("tolerance", "positive")
WindSpeed = Bounded("wind_speed", "non-negative")
Seed = Bounded("seed", "non-negative")


class _Table(StrictTable):
    """A strict scenario table."""


class ScenarioTable(_Table):
    """``[scenario]``: what is flown, and for how long."""

    name: Text = Field(description="name of the scenario (required)")
    vehicle: Text = Field("slow_hawk", description="preset name, or a vehicle TOML path relative to this file")
    description: Text = Field("", description="free text")
    duration: Duration = Field(5.0, description="simulated time after trim [s]")


class FlightTable(_Table):
    """``[flight]``: the flight condition."""

    airspeed: Airspeed = Field(5.0, description="requested mean airspeed, and the initial guess [m/s]")
    altitude: Altitude = Field(50.0, description="initial altitude [m]")
    climb_rate: Velocity = Field(0.0, description="requested mean climb rate [m/s]")
    pitch: Angle = Field(0.2, description="first guess of the pitch attitude [rad]")


class StrokeTable(_Table):
    """``[stroke]``: the wing stroke (unset keys: the vehicle's ``[stroke]``)."""

    frequency: Frequency | None = Field(None, description="flapping frequency [Hz]")
    amplitude: Amplitude | None = Field(None, description="stroke amplitude [rad]")
    bias: Angle | None = Field(None, description="mean stroke angle [rad]")
    phase: Angle = Field(0.0, description="stroke phase at t = 0 [rad] (0: mid-stroke moving up)")


class AeroTable(_Table):
    """``[aero]``: the aerodynamic model and the air."""

    model: Annotated[str, _choice(AERO_MODELS, "model")] = Field("quasi_steady", description="aerodynamic model")
    strips: Strips = Field(20, description="blade-element strips per surface")
    density: Density | None = Field(None, description=f"air density [kg/m^3] (default {SEA_LEVEL_DENSITY})")
    altitude_isa: IsaAltitude | None = Field(None, description="ISA altitude giving the density [m] (instead of density)")
    wind: Annotated[tuple[float, float, float], BeforeValidator(_vector3)] = Field(
        (0.0, 0.0, 0.0), description="steady wind, inertial frame [m/s]")
    params: Annotated[dict[str, Any], BeforeValidator(_table)] = Field(
        default_factory=dict, description="the model's parameters (docs/aerodynamics.md)")


class ControlTable(_Table):
    """``[control]``: the joint control law."""

    law: Annotated[str, _choice(LAWS, "control law")] = Field("partial_feedback_linearization",
                                                              description="control law")
    kp: KpGain | None = Field(None, description="stiffness gain [1/s^2], one number or one per joint "
                                              "(default: the law's)")
    kd: KdGain | None = Field(None, description="damping gain [1/s], one number or one per joint (default: the law's)")


class TrimTable(_Table):
    """``[trim]``: the periodic trim problem."""

    enabled: Flag = Field(True, description="trim before simulating")
    free: Annotated[tuple[str, ...], BeforeValidator(_names)] = Field(
        ("wing.incidence", "wing.twist_gain"), description="the two free trim parameters")
    initial: Annotated[dict[str, Number], _table_of_numbers("parameter = value")] = Field(
        default_factory=dict, description="starting values of trim parameters")
    tolerance: Tolerance = Field(1e-8, description="required max-norm of the trim residuals")
    max_iterations: Iterations = Field(40, description="iteration limit of each trim stage")
    select: Annotated[str, _choice(SELECT_RULES, "trim selection rule")] = Field(
        "first", description="which orbit the trim returns: first (from the cycle-averaged guess), stable, "
                             "min_power or nearest (after a search for every orbit)")
    nearest: Annotated[dict[str, Number], _table_of_numbers("name = value")] = Field(
        default_factory=dict, description="initial values the nearest orbit is chosen by: u, w [m/s], q [rad/s], "
                                          "pitch [rad] and free trim parameters")
    starts: Iterations = Field(32, description="starting points of the orbit search (select other than first)")


class IntegrationTable(_Table):
    """``[integration]``: the ODE solver."""

    method: Annotated[str, _choice(METHODS, "method")] = Field(
        "auto", description="auto (LSODA for computed torque, else DOP853) or a method name")
    rtol: Tolerance = Field(1e-9, description="relative tolerance")
    atol: Tolerance = Field(1e-10, description="absolute tolerance")
    output_dt: OutputStep = Field(0.002, description="output spacing [s]")


class EnvelopeTable(_Table):
    """``[envelope]``: where a run stops."""

    max_speed: Airspeed = Field(30.0, description="largest ground speed [m/s]")
    max_pitch: AttitudeLimit = Field(math.radians(85.0), description="largest |pitch| [rad]")
    max_roll: AttitudeLimit = Field(math.radians(90.0), description="largest |roll| [rad]")
    min_altitude: Altitude = Field(0.0, description="ground level [m]")


_STEP_LIMITS = {"time": "time", "airspeed": "velocity", "heading": "angle", "altitude": "altitude"}


def _steps(value):
    if not isinstance(value, list) or not all(isinstance(x, dict) for x in value):
        raise _rule("must be a list of tables like { time = 20.0, altitude = 1.0 }")
    out = []
    for i, step in enumerate(value):
        for k, x in step.items():
            if k not in ("time", "airspeed", "heading", "altitude"):
                raise _rule("step keys are time, airspeed, heading and altitude", index=i)
            limit = _STEP_LIMITS[k]
            if bounded_rule(x, limit) is not None:
                raise _rule(f"step values must be finite numbers; {k} {LIMITS[limit].rule}", index=i)
        if "time" not in step:
            raise _rule("every step needs a time [s]", index=i)
        out.append({k: float(x) for k, x in step.items()})
    return tuple(out)


class AutopilotTable(_Table):
    """[autopilot]: the periodic-LQR autopilot designed on the trimmed orbit (docs/control.md)."""

    enabled: Flag = Field(False, description="fly with the autopilot")
    inputs: Annotated[tuple[str, ...], BeforeValidator(_names)] = Field(
        ("tail_pitch", "tail_roll", "stroke_amplitude"), description="inputs the autopilot uses")
    steps: Annotated[tuple, BeforeValidator(_steps)] = Field(
        (), description="commanded steps: offsets of airspeed [m/s], heading [rad], altitude [m] from a time [s]")
    ramp: TimeSpan = Field(2.0, description="each commanded step ramps in over this time [s]")


class GustTable(_Table):
    """[gust]: one discrete 1-cosine gust in the frozen field (none unless start_time is given)."""

    start_time: EventTime | None = Field(None, description="time the vehicle meets the gust at the nominal airspeed [s]")
    duration: TimeSpan = Field(0.5, description="gust duration at the nominal airspeed [s] (its length 2 d_m / V)")
    velocity: Annotated[tuple[float, float, float], BeforeValidator(_vector3)] = Field(
        (0.0, 0.0, -1.0), description="peak gust velocity in K_I (NED) [m/s]; [0, 0, -1] is a 1 m/s up-gust")


class TurbulenceTable(_Table):
    """[turbulence]: Dryden or von Karman turbulence, frozen field, MIL-F-8785C low-altitude scales."""

    model: Annotated[str, _choice(("none", "dryden", "von_karman"), "turbulence model")] = Field(
        "none", description="turbulence model")
    seed: Seed = Field(
        0, description="seed of the random phases")
    wind_6m: WindSpeed = Field(1.0, description="mean wind at 6 m (20 ft) setting the intensity: sigma_w = 0.1 W6 [m/s]")


def _vector_in(limit):
    def check(value):
        try:
            return vector_of(value, limit)
        except RuleBroken:
            raise _rule(f"must be a list of 3 finite numbers; each {LIMITS[limit].rule}") from None

    return BeforeValidator(check)


def _filter_order(value):
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or not 1 <= value <= 8:
        raise _rule("must be an integer in [1, 8]")
    return int(value)


MountPosition = Annotated[tuple[float, float, float], _vector_in("length")]
MountAngles = Annotated[tuple[float, float, float], _vector_in("angle")]
SensorBias = Annotated[tuple[float, float, float], _vector_in("sensor_bias")]
ScaleFactor = Annotated[tuple[float, float, float], _vector_in("scale_factor")]
SampleRate = Bounded("sample_rate", "positive")
Latency = Bounded("latency", "non-negative")
NoiseDensity = Bounded("noise_density", "non-negative")
SensorNoise = Bounded("sensor_noise", "non-negative")


class ImuTable(_Table):
    """``[sensors.imu]``: an accelerometer and gyro on one mount (docs/sensors.md)."""

    position: MountPosition = Field((0.0, 0.0, 0.0), description="mount point in the fuselage frame from its origin [m]")
    orientation: MountAngles = Field((0.0, 0.0, 0.0), description="roll, pitch, yaw of the sensor axes in the "
                                                                  "fuselage frame [rad]")
    rate: SampleRate = Field(500.0, description="sample rate [Hz]")
    latency: Latency = Field(0.0, description="delay of a sample [s]")
    filter_cutoff: SampleRate | None = Field(None, description="anti-alias Butterworth cutoff [Hz] (none: no filter)")
    filter_order: Annotated[int, BeforeValidator(_filter_order)] = Field(2, description="its order")
    accel_noise_density: NoiseDensity = Field(0.0, description="accelerometer white noise [m/s^2/sqrt(Hz)]")
    accel_bias: SensorBias = Field((0.0, 0.0, 0.0), description="accelerometer bias [m/s^2]")
    accel_scale: ScaleFactor = Field((0.0, 0.0, 0.0), description="accelerometer scale-factor error [-]")
    gyro_noise_density: NoiseDensity = Field(0.0, description="gyro white noise [rad/s/sqrt(Hz)]")
    gyro_bias: SensorBias = Field((0.0, 0.0, 0.0), description="gyro bias [rad/s]")
    gyro_scale: ScaleFactor = Field((0.0, 0.0, 0.0), description="gyro scale-factor error [-]")


class MocapTable(_Table):
    """``[sensors.mocap]``: motion capture of a rigid marker set (docs/sensors.md)."""

    marker: MountPosition = Field((0.0, 0.0, 0.0), description="marker origin in the fuselage frame [m]")
    rate: SampleRate = Field(100.0, description="sample rate [Hz]")
    latency: Latency = Field(0.0, description="delay of a sample [s]")
    position_noise: SensorNoise = Field(0.0, description="standard deviation per axis [m]")
    attitude_noise: SensorNoise = Field(0.0, description="standard deviation per Euler angle [rad]")


class SensorsTable(_Table):
    """``[sensors]``: the sensors whose readings ``simulate`` writes to sensors.csv (docs/sensors.md)."""

    seed: Seed = Field(0, description="seed of the sensor noise")
    imu: ImuTable | None = Field(None, description="the IMU (none unless given)")
    mocap: MocapTable | None = Field(None, description="the motion-capture system (none unless given)")


class ScenarioDocument(_Table):
    """A whole scenario document: the tables of a scenario file, each optional but ``[scenario]``."""

    scenario: ScenarioTable
    flight: FlightTable = FlightTable()
    stroke: StrokeTable = StrokeTable()
    joints: Annotated[dict[str, Angle], _table_of_numbers("joint name = angle")] = Field(
        default_factory=dict, description="angles of held joints [rad]")
    aero: AeroTable = AeroTable()
    control: ControlTable = ControlTable()
    trim: TrimTable = TrimTable()
    integration: IntegrationTable = IntegrationTable()
    envelope: EnvelopeTable = EnvelopeTable()
    autopilot: AutopilotTable = AutopilotTable()
    gust: GustTable = GustTable()
    turbulence: TurbulenceTable = TurbulenceTable()
    sensors: SensorsTable | None = None


def validate_document(doc: Any) -> ScenarioDocument:
    """Check a parsed scenario document (nested dicts, as TOML gives) against the schema.

    Parameters
    ----------
    doc : mapping
        The document.

    Returns
    -------
    ScenarioDocument
        With every default filled in.

    Raises
    ------
    InputError
        For the first problem found (no file named: the caller adds it).

    Examples
    --------
    >>> validate_document({"scenario": {"name": "paper"}}).flight.airspeed
    5.0
    >>> validate_document({"scenario": {"name": "x"}, "flight": {"speed": 5.0}})
    Traceback (most recent call last):
    ...
    ornithopter.errors.InputError: flight.speed = 5.0: unknown key (did you mean 'airspeed'? allowed keys: airspeed, altitude, climb_rate, pitch)
    """
    if not isinstance(doc, dict):
        raise InputError("", doc, "a scenario must be a table")
    try:
        return ScenarioDocument.model_validate(doc)
    except ValidationError as exc:
        raise input_error(first_error(exc.errors()), doc, ScenarioDocument) from None
