"""A scenario's flight, built: model, aerodynamics, reference and control law, with trim parameters applied."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from ..errors import InputError
from ..vehicle import Vehicle
from .parameters import Changes, trim_parameter

__all__ = ["FlightSetup"]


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

    scenario: Any
    parameters: dict
    vehicle: Vehicle
    model: Any
    aero: Any
    reference: Any
    controller: Any
    method: str

    @classmethod
    def build(cls, scenario, parameters: dict) -> "FlightSetup":
        """Build the flight of ``scenario`` with the trim ``parameters`` (name -> value) applied."""
        from ..control import flapping_reference, make_controller
        from ..dynamics import Model

        changes = Changes(amplitude=scenario.amplitude, bias=scenario.bias, hold=dict(scenario.hold),
                          aero_params=dict(scenario.aero_params))
        for name, value in parameters.items():
            try:
                entry = trim_parameter(name)
            except KeyError:
                raise KeyError(f"unknown trim parameter {name!r}") from None
            entry.apply(changes, name[len(entry.prefix):], float(value))
        vehicle = scenario.vehicle
        if changes.incidence != 0.0 or changes.twist_gain is not None:
            vehicle = _wing_surfaces_changed(vehicle, changes.incidence, changes.twist_gain)
        model = Model(vehicle)
        reference = flapping_reference(vehicle, frequency=scenario.frequency, amplitude=changes.amplitude,
                                       bias=changes.bias, phase=scenario.phase, hold=changes.hold)
        if scenario.law == "prescribed":
            controller = make_controller("prescribed")
        else:
            kp, kd = scenario.gains
            controller = make_controller(scenario.law, kp=kp, kd=kd)
        aero = None
        if scenario.aero_model != "none":
            from .. import aero as aero_pkg

            model_cls = aero_pkg.MODELS[scenario.aero_model]
            params = model_cls.params_type(**changes.aero_params)
            env = aero_pkg.Environment(density=scenario.density, wind_i=scenario.wind)
            aero = model_cls(vehicle, params=params, environment=env, n_strips=scenario.strips)
        method = scenario.method
        if method == "auto":
            method = "LSODA" if scenario.law == "computed_torque" else "DOP853"
        return cls(scenario, dict(parameters), vehicle, model, aero, reference, controller, method)

    def simulator(self):
        """A :class:`~ornithopter.sim.Simulator` of this setup."""
        from ..sim import Simulator

        return Simulator(self.model, self.reference, self.controller, forces=self.aero)

    def wind_field(self):
        """The scenario's frozen gust and turbulence field (:class:`~ornithopter.aero.gusts.WindField`), or None.

        Its origin is the start of the flight, (0, 0, −altitude), and its axis the
        initial heading (north); a gust is placed by time at the scenario's airspeed;
        turbulence covers the flight (MIL-F-8785C low-altitude intensities and scales).
        """
        from ..aero.gusts import WindField, low_altitude_turbulence, one_minus_cosine, turbulence

        sc = self.scenario
        gusts = ()
        if sc.gust.get("start_time") is not None:
            gusts = (one_minus_cosine(start_time=sc.gust["start_time"], duration=sc.gust["duration"],
                                      velocity=sc.gust["velocity"], airspeed=sc.airspeed),)
        tb = None
        if sc.turbulence.get("model", "none") != "none":
            sigma, length = low_altitude_turbulence(sc.altitude, sc.turbulence["wind_6m"])
            tb = turbulence(sigma=sigma, length=length, seed=sc.turbulence["seed"], model=sc.turbulence["model"],
                            extent=2.0 * sc.airspeed * sc.duration + 100.0)
        if not gusts and tb is None:
            return None
        return WindField(gusts=gusts, turbulence=tb, origin=(0.0, 0.0, -sc.altitude), direction=(1.0, 0.0, 0.0))

    def disturbed_aero(self):
        """The aerodynamic model flying in the scenario's gusts and turbulence (``aero`` itself when there are none)."""
        field = self.wind_field()
        if field is None or self.aero is None:
            return self.aero
        from ..aero import Environment

        env = self.aero.environment
        return self.aero.with_environment(Environment(density=env.density, wind_i=env.wind_i, field=field))

    def envelope(self):
        """The scenario's :class:`~ornithopter.sim.Envelope`."""
        from ..sim import Envelope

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
