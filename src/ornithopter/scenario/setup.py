"""A scenario's flight, built: model, aerodynamics, reference and control law, with trim parameters applied."""

from __future__ import annotations

import threading
from dataclasses import dataclass
from typing import Any

from ..vehicle import Vehicle
from .parameters import with_values

__all__ = ["FlightSetup"]

#: The setup most recently built in each thread: the default base of the next build in that thread.
_RECENT = threading.local()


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
    def build(cls, scenario, parameters: dict, *, base: "FlightSetup | None" = None,
              reuse: bool = True) -> "FlightSetup":
        """Build the flight of ``scenario`` with the named ``parameters`` (name -> value) applied.

        The values are applied by :func:`ornithopter.scenario.parameters.with_values` (any name of the
        registry: trim parameters, flight conditions, vehicle fields); the setup's ``scenario`` is the
        scenario with them applied.

        Parameters
        ----------
        scenario : Scenario
        parameters : dict of str to float
        base : FlightSetup, optional
            A setup built before (typically of the same scenario with other parameter values)
            whose parts are reused where the applied scenario leaves them unchanged: the
            model is derived with :meth:`Model.with_vehicle <ornithopter.dynamics.Model.with_vehicle>`
            when the tree topology is the same, the aerodynamic model with
            :meth:`AeroModel.with_vehicle <ornithopter.aero.AeroModel.with_vehicle>` (incidence and
            twist-gain changes update the strips in place of cutting them again), and the
            reference and control law are shared when their inputs are equal. Anything else
            (another topology, aerodynamic model or strip count) is built afresh. The result
            equals the setup built without ``base``, to the last bit. Default: the setup built
            last in this thread (of any scenario), so that the setups of a trim, of its final
            flight and of the next case of a study are derived from one another.
        reuse : bool
            False: build every part afresh (no ``base``, not even the default one).

        Returns
        -------
        FlightSetup
        """
        if not reuse:
            base = None
        elif base is None:
            base = getattr(_RECENT, "setup", None)
        setup = cls._build(scenario, parameters, base)
        if reuse:
            _RECENT.setup = setup
        return setup

    @classmethod
    def _build(cls, scenario, parameters: dict, base: "FlightSetup | None") -> "FlightSetup":
        """:meth:`build` with ``base`` decided (None: every part afresh)."""
        from ..control import flapping_reference, make_controller
        from ..dynamics import Model

        applied = with_values(scenario, parameters, source=scenario.vehicle_source)
        vehicle = applied.vehicle
        same_tree = base is not None and base.vehicle.parent_indices == vehicle.parent_indices
        model = base.model.with_vehicle(vehicle) if same_tree else Model(vehicle)
        if base is not None and _reference_inputs(base.scenario) == _reference_inputs(applied):
            reference = base.reference
        else:
            reference = flapping_reference(vehicle, frequency=applied.frequency, amplitude=applied.amplitude,
                                           bias=applied.bias, phase=applied.phase, hold=applied.hold)
        if base is not None and (base.scenario.law, base.scenario.gains) == (applied.law, applied.gains):
            controller = base.controller
        elif applied.law == "prescribed":
            controller = make_controller("prescribed")
        else:
            kp, kd = applied.gains
            controller = make_controller(applied.law, kp=kp, kd=kd)
        aero = None
        if applied.aero_model != "none":
            from .. import aero as aero_pkg

            params = applied.aero_parameters
            env = aero_pkg.Environment(density=applied.density, wind_i=applied.wind)
            if same_tree and base.aero is not None and (base.scenario.aero_model, base.scenario.strips) \
                    == (applied.aero_model, applied.strips):
                prior = base.aero
                if prior.environment != env:
                    prior = prior.with_environment(env)
                aero = prior.with_vehicle(vehicle, params=params)
            else:
                model_cls = aero_pkg.MODELS[applied.aero_model]
                aero = model_cls(vehicle, params=params, environment=env, n_strips=applied.strips)
        method = applied.method
        if method == "auto":
            method = "LSODA" if applied.law == "computed_torque" else "DOP853"
        return cls(applied, dict(parameters), vehicle, model, aero, reference, controller, method)

    def simulator(self, controller=None, *, disturbed: bool = False):
        """A :class:`~ornithopter.sim.Simulator` of this setup.

        Parameters
        ----------
        controller : control law, optional
            Default: the setup's law (a flight's autopilot replaces it).
        disturbed : bool
            Fly in the scenario's gusts and turbulence (:meth:`disturbed_aero`) instead of
            calm air (the trim's orbit is calm air's).
        """
        from ..sim import Simulator

        forces = self.disturbed_aero() if disturbed else self.aero
        return Simulator(self.model, self.reference, self.controller if controller is None else controller,
                         forces=forces)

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


def _reference_inputs(scenario) -> tuple:
    """What :func:`~ornithopter.control.flapping_reference` reads from a scenario."""
    v = scenario.vehicle
    return (v.stroke, v.joint_names, scenario.frequency, scenario.amplitude, scenario.bias, scenario.phase,
            tuple(sorted(dict(scenario.hold).items())))
