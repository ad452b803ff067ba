"""The main job, as one pipeline: prepare a scenario's flight, trim it, simulate it, summarise it.

.. code-block:: python

    from ornithopter.flight import fly
    run = fly()                  # the paper's case: trim, then 5 s of flight
    run.summary()["mean_airspeed_m_s"]          # 5.0000...

Every flight of the product is assembled here, in one order:

1. :func:`prepare` — the scenario's model, aerodynamics, reference and law
   (:class:`~ornithopter.scenario.FlightSetup`), with named parameter values applied
   through the one parameter path (:mod:`ornithopter.scenario.parameters`);
2. :func:`~ornithopter.trim.trim` — the periodic orbit in calm air (lag states included); with
   ``[trim] select`` other than ``first``, the orbit that rule chooses among all an orbit search
   finds (:func:`~ornithopter.families.trim_selected`; ``summary.json`` ``trim_select``,
   ``trim_orbits_found``);
3. :func:`simulate_flight` — the flight from the orbit, in the scenario's gusts and
   turbulence, under its law or (``[autopilot] enabled``) the periodic-LQR autopilot
   designed on that orbit (:func:`flight_controller` decides which, in one place);
4. :meth:`FlightRun.summary` — the metrics of :mod:`ornithopter.metrics` over the
   last two complete flap cycles (cycles counted from t = 0).

:func:`fly` runs the four; a study case (:func:`ornithopter.studies.run_case`) is
``fly`` and a row. Files of a run (figures, CSV/NPZ/netCDF, the 3-D view) are
written by :func:`ornithopter.outputs.save_flight`, above this module.

The output grid is t0 + k·dt (and the final instant, also when off the grid) with
dt = T / round(T / output_dt), the spacing nearest the scenario's ``output_dt``
that divides the flap period T (2.0072 ms for 0.002 s at 4.7 Hz), so the cycle
windows' ends are samples; ``summary.json`` records it as ``output_dt_s``.

Before any work :func:`fly` estimates the memory the output will take
(:func:`estimate_output`) and refuses, with the estimate and the fix, a run that
would not fit.
"""

from __future__ import annotations

import math
import os
import time as _time
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .layout import P_THETA, V_THETA
from .metrics import DEPARTURE_METRICS, HOLD_METRICS, METRICS, flight_metrics, hold_metrics, orbit_departure
from .plausibility import diagnose
from .results import jsonable
from .scenario import FlightSetup, Scenario, default_scenario
from .trim import TrimResult, cycle_average_trim, orbit_state, start_parameters, trim

__all__ = ["FlightRun", "fly", "prepare", "simulate_flight"]

#: Keys every summary holds (see docs/flight.md and :mod:`ornithopter.metrics` for their definitions).
SUMMARY_KEYS = (*METRICS, *HOLD_METRICS, *DEPARTURE_METRICS, "trim_residual", "floquet_multipliers", "floquet_moduli",
                "wall_time_s", "simulation_wall_time_s", "real_time_factor", "plausibility")


@dataclass(frozen=True, eq=False)
class FlightRun:
    """A trimmed and simulated scenario.

    Attributes
    ----------
    scenario : Scenario
    setup : FlightSetup
        Model, aerodynamics, reference and controller with the trim applied.
    trim : TrimResult or None
        None when the scenario disables trim.
    result : SimResult
    wall_time : float [s]
        Trim plus simulation wall time.
    """

    scenario: Scenario
    setup: object
    trim: TrimResult | None
    result: object
    wall_time: float
    autopilot: object = None

    def window(self, cycles: int = 2) -> np.ndarray:
        """Boolean mask of the output samples in the last ``cycles`` full flap periods."""
        return self.result.cycle_window(self.scenario.period, cycles)

    @cached_property
    def plausibility(self) -> dict:
        """The flight's plausibility diagnostics over the summary's window (:func:`ornithopter.plausibility.diagnose`)."""
        return diagnose(self)

    def summary(self, *, diagnostics: bool = True) -> dict:
        """Named metrics of the flight (over the last two flap cycles) plus what was flown.

        The window metrics are :func:`ornithopter.metrics.flight_metrics`, the command-holding
        ones :func:`ornithopter.metrics.hold_metrics` (the autopilot's command offsets included).

        Parameters
        ----------
        diagnostics : bool
            Include the plausibility diagnostics (``plausibility``) and the departure from the
            trimmed orbit (:data:`~ornithopter.metrics.DEPARTURE_METRICS`); False leaves out
            those keys and their cost (a one-period flight and the strip loads over the window),
            for callers that keep only the metrics, such as a study's rows.
        """
        res = self.result
        sc = self.scenario
        vehicle = sc.vehicle
        stroke = [vehicle.joint_index(j) for j in (vehicle.stroke.joints if vehicle.stroke else ())]
        m = self.window(2)
        tw = res.t[m]
        tr = self.trim
        fm = None if tr is None or tr.floquet_multipliers is None else tr.floquet_multipliers
        commands = self.autopilot.commands if self.autopilot is not None else None
        return {
            **flight_metrics(res, m, wind_i=sc.wind, stroke_joints=stroke),
            **hold_metrics(res, altitude=sc.altitude, airspeed_command=sc.airspeed, period=sc.period,
                           wind_i=sc.wind, commands=commands),
            **(self.orbit_departure() if diagnostics else {}),
            "trim_residual": None if tr is None else float(tr.residual),
            "trim_select": sc.trim_select if tr is None or tr.selection is None else tr.selection["rule"],
            "trim_orbits_found": None if tr is None or tr.selection is None else tr.selection["orbits_found"],
            "floquet_multipliers": None if fm is None else [[float(z.real), float(z.imag)] for z in fm],
            "floquet_moduli": None if fm is None else [float(abs(z)) for z in fm],
            "wall_time_s": float(self.wall_time),
            "simulation_wall_time_s": float(res.wall_time),
            "real_time_factor": float((res.t[-1] - res.t[0]) / res.wall_time) if res.wall_time > 0 else None,
            "status": res.status,
            "reason": res.reason,
            "duration_s": float(res.t[-1] - res.t[0]),
            "output_dt_s": float(res.t[1] - res.t[0]) if res.t.size > 1 else None,
            "window_s": [float(tw[0]), float(tw[-1])] if tw.size else None,
            **({"plausibility": self.plausibility} if diagnostics else {}),
            "trim": None if tr is None else tr.to_dict(),
            "scenario": sc.to_dict(),
            "vehicle": {"name": vehicle.name, "source": sc.vehicle_source,
                        "total_mass_kg": vehicle.total_mass, "joints": list(vehicle.joint_names)},
        }

    def orbit_departure(self) -> dict:
        """When the flight left its trimmed orbit (:func:`ornithopter.metrics.orbit_departure`), or None.

        The orbit is one period flown in calm air from the trim under the scenario's law;
        with autopilot command steps only the flight before the first step counts. Without
        a trim there is no orbit: both keys are None.

        Returns
        -------
        dict
            ``orbit_departure_time_s`` [s] or None, ``orbit_distance_max`` (scaled units) or None.
        """
        cached = self.__dict__.get("_departure")
        if cached is None:
            cached = self.__dict__["_departure"] = self._orbit_departure()
        return dict(cached)

    def _orbit_departure(self) -> dict:
        sc = self.scenario
        if self.trim is None or self.result.t.size == 0:
            return dict.fromkeys(DEPARTURE_METRICS)
        sim = self.setup.simulator()
        orbit = sim.run(self.trim.initial_state(sim), (0.0, sc.period), output_dt=output_spacing(sc), rtol=sc.rtol,
                        atol=sc.atol, method=self.setup.method, record=False)
        steps = [s["time"] for s in sc.autopilot.get("steps", ())] if self.autopilot is not None else []
        return orbit_departure(self.result, orbit, period=sc.period, airspeed=sc.airspeed,
                               until=min(steps) if steps else None)

    def to_xarray(self):
        """The trajectory as an :class:`xarray.Dataset` with the vehicle, scenario and per-surface loads.

        See :meth:`ornithopter.sim.SimResult.to_xarray`; this is what ``trajectory.nc`` holds.
        """
        return self.result.to_xarray(vehicle=self.setup.vehicle, forces=self.setup.aero, scenario=self.scenario,
                                     wind_i=self.scenario.wind)


def output_spacing(scenario: Scenario) -> float:
    """The output spacing a flight uses [s]: T / round(T / output_dt), nearest ``output_dt`` dividing the period T.

    Examples
    --------
    >>> from ornithopter.scenario import default_scenario
    >>> round(output_spacing(default_scenario()) * 1e3, 4)   # 0.002 s at 4.7 Hz
    2.0072
    """
    return scenario.period / max(1, round(scenario.period / scenario.output_dt))


#: Bytes held in memory per output sample and per trajectory column, all copies counted
#: (result arrays, recorded loads, the table and the netCDF dataset written from them);
#: measured 2.3 kB per sample for the paper's vehicle (55 columns), rounded up.
BYTES_PER_VALUE_IN_MEMORY = 48
#: Bytes on disk per output sample and column (CSV text, NPZ and netCDF together), measured 29, rounded up.
BYTES_PER_VALUE_ON_DISK = 40
#: Bytes per output sample of the IMU's anti-alias filter: six channels on the output grid refined
#: :data:`ornithopter.sensors.FILTER_UPSAMPLING` (4) times, as the cubic spline's coefficients, its values and
#: the filtered signal (about 5 copies of 8-byte floats).
SENSOR_FILTER_BYTES_PER_SAMPLE = 4 * 6 * 8 * 5


def _available_memory() -> int | None:
    try:
        with open("/proc/meminfo", encoding="ascii") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def estimate_output(scenario: Scenario) -> dict:
    """Size of a flight's output before running it.

    Returns
    -------
    dict
        ``samples`` (output grid points), ``columns`` (trajectory columns),
        ``sensor_samples`` and ``sensor_columns`` (the ``sensors.csv`` table of a
        scenario with ``[sensors]``, at the fastest sensor's rate; 0 without),
        ``memory_bytes`` (held while the run is summarised and saved, the
        sensors' table and the accelerometer's anti-alias filter on the refined
        output grid included) and ``disk_bytes`` (CSV + NPZ + netCDF, and the
        sensors' CSV).

    Examples
    --------
    >>> from ornithopter.scenario import default_scenario
    >>> est = estimate_output(default_scenario())        # 5 s of the paper's case
    >>> est["samples"], est["memory_bytes"] < 50e6          # 5 s = 2491 dt: the final instant on the grid
    (2492, True)
    """
    dt = output_spacing(scenario)
    grid = math.floor(scenario.duration / dt + 1e-9) + 1           # t0 + k dt, as the simulator samples it
    samples = grid + (1 if (grid - 1) * dt < scenario.duration * (1 - 1e-12) else 0)   # and the final instant
    nj = scenario.vehicle.n_joints
    nv = V_THETA + nj
    columns = 1 + (P_THETA + nj) + nv + 3 * nv + 3 + 8   # t, p, v, tau/Q/v-dot, Euler angles, energies and flight
    memory = samples * columns * BYTES_PER_VALUE_IN_MEMORY
    disk = samples * columns * BYTES_PER_VALUE_ON_DISK
    sensor_samples = sensor_columns = 0
    if scenario.sensors is not None:
        from .sensors import Sensors

        sensors = Sensors.from_dict(scenario.sensors)
        sensor_samples = math.floor((grid - 1) * dt * sensors.rate + 1e-6) + 1   # k / rate on the uniform grid
        sensor_columns = 1 + len(sensors.channels)
        memory += sensor_samples * sensor_columns * BYTES_PER_VALUE_IN_MEMORY
        disk += sensor_samples * sensor_columns * BYTES_PER_VALUE_ON_DISK
        if sensors.imu is not None and sensors.imu.filter_cutoff is not None:
            memory += samples * SENSOR_FILTER_BYTES_PER_SAMPLE
    return {"samples": samples, "columns": columns, "sensor_samples": sensor_samples,
            "sensor_columns": sensor_columns, "memory_bytes": memory, "disk_bytes": disk}


def _size(n: float) -> str:
    if not math.isfinite(n):
        return "an unbounded amount"
    for unit, f in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6)):
        if n >= f:
            return f"{n / f:.3g} {unit}"
    return f"{n / 1e3:.3g} kB"


def check_resources(scenario: Scenario, folder=None, *, memory_fraction: float = 0.5,
                    key: str = "simulation.duration") -> dict:
    """Refuse, before any work, a flight whose output would not fit in memory (or on disk in ``folder``).

    Parameters
    ----------
    scenario : Scenario
    folder : path-like, optional
        The output folder: its free disk space is checked too.
    memory_fraction : float
        Share of the memory available now that the output may take.
    key : str
        How the duration was given, for the message (a flag such as ``--duration``,
        or the scenario key, then with the scenario's file).

    Returns
    -------
    dict
        :func:`estimate_output`'s estimate.

    Raises
    ------
    InputError
        On ``key`` with the estimate and the fix (a coarser
        ``integration.output_dt`` or a shorter duration), or on the fastest
        sensor's ``sensors.<imu|mocap>.rate`` when the sensors' table is most
        of the output.
    """
    from .errors import InputError

    est = estimate_output(scenario)
    fix = ("use a coarser [integration] output_dt or a shorter duration (the output is held in memory "
           "while the run is summarised and saved)")
    sensor_bytes = est["sensor_samples"] * est["sensor_columns"] * BYTES_PER_VALUE_IN_MEMORY
    if sensor_bytes > est["memory_bytes"] / 2:    # the sensors' table is most of it: name the rate that sets it
        from .sensors import Sensors

        sensors = Sensors.from_dict(scenario.sensors)
        which = "imu" if sensors.imu is not None and sensors.imu.rate == sensors.rate else "mocap"
        key, value = f"sensors.{which}.rate", sensors.rate
        fix = (f"use a lower sensor rate or a shorter duration (the sensors' table, {est['sensor_samples']:.6g} "
               f"rows x {est['sensor_columns']} columns, is held in memory while it is written)")
    else:
        value = scenario.duration

    def error(rule):
        exc = InputError(key, value, rule)
        named_in_file = key.startswith("simulation.") or key.startswith("sensors.")
        return exc.with_file(scenario.file) if named_in_file and scenario.file else exc

    avail = _available_memory()
    if avail is not None and est["memory_bytes"] > memory_fraction * avail:
        table = (f"{est['samples']:.6g} samples x {est['columns']} columns at output_dt "
                 f"{output_spacing(scenario):.6g} s")
        if est["sensor_samples"]:
            table += f", and {est['sensor_samples']:.6g} sensor samples x {est['sensor_columns']} columns"
        raise error(f"the output ({table}) would take about {_size(est['memory_bytes'])} of memory, "
                    f"more than {memory_fraction:.0%} of the {_size(avail)} available; {fix}")
    if folder is not None:
        import shutil

        free = shutil.disk_usage(folder).free
        if est["disk_bytes"] > free:
            raise error(f"the output files would take about {_size(est['disk_bytes'])} and {folder} has "
                             f"{_size(free)} free; {fix}")
    return est


def prepare(scenario: Scenario | None = None, parameters: dict | None = None) -> FlightSetup:
    """The flight of a scenario, built: model, aerodynamics, reference and law, named parameter values applied.

    Parameters
    ----------
    scenario : Scenario, optional
        Default: :func:`~ornithopter.scenario.default_scenario`.
    parameters : dict of str to float, optional
        Values of registry parameters (:mod:`ornithopter.scenario.parameters`), e.g. a trim's.

    Returns
    -------
    FlightSetup
    """
    sc = default_scenario() if scenario is None else scenario
    return sc.setup(parameters)


def flight_controller(setup: FlightSetup, trim_result: TrimResult | None):
    """The law a flight flies under, decided in one place: the scenario's, or the autopilot designed on the orbit.

    With ``[autopilot] enabled`` and a trimmed orbit, the periodic-LQR autopilot
    (:func:`ornithopter.linear.design_autopilot`) on the scenario's ``[autopilot] inputs``,
    with the command steps of ``[autopilot] steps`` (ramped over ``ramp`` seconds). Without a
    trim (``--no-trim``) there is no orbit to design on, and the scenario's law flies.

    Returns
    -------
    controller : control law
    autopilot : Autopilot or None
    """
    sc = setup.scenario
    if not (sc.autopilot.get("enabled") and trim_result is not None):
        return setup.controller, None
    from .control.autopilot import Commands
    from .linear import design_autopilot

    steps = []
    for step in sc.autopilot["steps"]:
        steps += [(step["time"], q, step[q]) for q in ("airspeed", "heading", "altitude") if q in step]
    commands = Commands.steps(steps, ramp=sc.autopilot["ramp"])
    autopilot, _, _ = design_autopilot(setup, trim_result, inputs=tuple(sc.autopilot["inputs"]), commands=commands)
    return autopilot, autopilot


def simulate_flight(setup: FlightSetup, trim_result: TrimResult | None = None, *, start=None,
                    duration: float | None = None, progress: bool = False):
    """Fly a prepared scenario from its trimmed orbit (or a given start) in its gusts and turbulence.

    Parameters
    ----------
    setup : FlightSetup
        :func:`prepare` of the scenario with the trim's parameters.
    trim_result : TrimResult, optional
        The orbit the flight starts on (lag states included); its autopilot is designed on it.
    start : (p0, v0), optional
        Start without a trim (lag states from their quasi-steady equilibrium).
    duration : float [s], optional
        Default: the scenario's.
    progress : bool

    Returns
    -------
    result : SimResult
    autopilot : Autopilot or None
    """
    sc = setup.scenario
    controller, autopilot = flight_controller(setup, trim_result)
    sim = setup.simulator(controller, disturbed=True)
    if trim_result is not None:
        y0 = trim_result.initial_state(sim)
    else:
        p0, v0 = start
        y0 = sim.initial_state(p0, v0, 0.0)
    tf = sc.duration if duration is None else float(duration)
    res = sim.run(y0, (0.0, tf), output_dt=output_spacing(sc), rtol=sc.rtol, atol=sc.atol, method=setup.method,
                  envelope=setup.envelope(), progress=progress)
    return res, autopilot


def fly(scenario: Scenario | None = None, *, duration: float | None = None, do_trim: bool | None = None,
        floquet: bool | str = True, progress: bool = False, workers: int | None = None,
        trim_start: TrimResult | None = None, trim_path=None) -> FlightRun:
    """Prepare, trim (if the scenario asks) and simulate a scenario; the paper's case by default.

    Parameters
    ----------
    scenario : Scenario, optional
        Default: :func:`~ornithopter.scenario.default_scenario`.
    duration : float [s], optional
        Override the scenario's duration.
    do_trim : bool, optional
        Override ``scenario.trim_enabled``. Without trim the run starts from
        the cycle-averaged trim (body held fixed), which is only a guess.
    floquet : bool or "blocks"
        Compute the Floquet multipliers of the trimmed orbit (``trim``'s ``floquet``).
    progress : bool
        Progress bars while trimming and integrating.
    workers : int, optional
        Threads for the trim's parallel flights (default: the machine's cores).
    trim_start : TrimResult, optional
        Trim by continuation from this orbit of a nearby scenario (``trim(..., start=trim_start)``).
    trim_path : callable, optional
        ``trim_path(λ)`` -> the scenario a fraction λ of the way from ``trim_start``'s scenario to
        this one: the continuation's homotopy where it diverges (``trim(..., path=trim_path)``).

    Returns
    -------
    FlightRun

    Raises
    ------
    ornithopter.trim.TrimError
        When no trim is found.
    """
    sc = default_scenario() if scenario is None else scenario
    if duration is not None:
        sc = sc.replace(duration=float(duration))
    check_resources(sc)
    wall0 = _time.perf_counter()
    use_trim = sc.trim_enabled if do_trim is None else bool(do_trim)
    tr = start = None
    if use_trim:
        # [trim] select: first (the default) is the trim from the cycle-averaged guess (or by continuation from
        # trim_start), the others choose among every orbit an orbit search finds (imported only then: the orbit
        # search's modules, with scipy.stats, cost the default run a second of imports)
        if sc.trim_select == "first":
            tr = trim(sc, floquet=floquet, progress=progress, workers=workers, start=trim_start, path=trim_path)
        else:
            from .families import trim_selected

            tr = trim_selected(sc, floquet=floquet, progress=progress, workers=workers)
        setup = prepare(sc, tr.parameters)
    else:
        guess = cycle_average_trim(sc) if sc.trim_free else {"pitch": sc.pitch}
        setup = prepare(sc, start_parameters(sc, guess))
        start = orbit_state(setup, airspeed=sc.airspeed, pitch=guess["pitch"])
    res, autopilot = simulate_flight(setup, tr, start=start, progress=progress)
    return FlightRun(scenario=sc, setup=setup, trim=tr, result=res, wall_time=_time.perf_counter() - wall0,
                     autopilot=autopilot)
