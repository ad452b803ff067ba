"""The main job: trim a scenario's periodic flight, simulate it, summarise it.

.. code-block:: python

    from ornithopter.flight import fly
    run = fly()                  # the paper's case: trim, then 5 s of flight
    run.summary()["mean_airspeed_m_s"]          # 5.0000...
    run.plot("longitudinal").savefig("states.png")

Summary metrics (:meth:`FlightRun.summary`) are computed over the last two
complete flap cycles of the run (cycles counted from t = 0); an amplitude is
(max − min)/2. The output grid is t0 + k·dt (and the final instant, also when
off the grid) with dt = T / round(T / output_dt),
the spacing nearest the scenario's ``output_dt`` that divides the flap period T
(2.0072 ms for 0.002 s at 4.7 Hz), so the cycle windows' ends are samples;
``summary.json`` records it as ``output_dt_s``.

Before any work :func:`fly` estimates the memory the output will take
(:func:`estimate_output`) and refuses, with the estimate and the fix, a run that
would not fit.
"""

from __future__ import annotations

import math
import os
import time as _time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ._files import atomic_write_text
from .results import jsonable, to_json
from .scenario import Scenario, default_scenario
from .trim import TrimResult, cycle_average_trim, orbit_state, start_parameters, trim

__all__ = ["FlightRun", "fly", "jsonable", "SUMMARY_KEYS", "output_spacing", "estimate_output",
           "check_resources"]

#: Keys every summary holds (see docs/flight.md for their definitions).
SUMMARY_KEYS = (
    "altitude_amplitude_m", "heave_velocity_amplitude_m_s", "heave_acceleration_max_m_s2", "pitch_amplitude_rad",
    "pitch_rate_max_rad_s", "mean_airspeed_m_s", "mean_climb_rate_m_s", "wing_tracking_error_max_rad",
    "wing_rate_tracking_error_max_rad_s", "lateral_state_max", "trim_residual", "floquet_multipliers",
    "wall_time_s",
)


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

    def summary(self) -> dict:
        """Named metrics of the flight (over the last two flap cycles) plus what was flown."""
        res = self.result
        sc = self.scenario
        m = self.window(2)
        eul = res.euler
        amp = lambda x: float((np.max(x) - np.min(x)) / 2.0)  # noqa: E731
        acc = res.acceleration_body
        stroke_idx = [sc.vehicle.joint_index(j) for j in (sc.vehicle.stroke.joints if sc.vehicle.stroke else ())]
        from .rotations import quat_to_matrix

        wind = np.array(sc.wind, dtype=float)
        airspeed = np.array([np.linalg.norm(res.v[k, :3] - quat_to_matrix(res.p[k, 3:7]).T @ wind)
                             for k in np.flatnonzero(m)])
        tw = res.t[m]
        dt = tw[-1] - tw[0] if tw.size > 1 else np.nan
        climb = float((res.altitude[m][-1] - res.altitude[m][0]) / dt) if tw.size > 1 else float("nan")
        err = np.abs(res.tracking_error[m][:, stroke_idx]) if stroke_idx else np.zeros((1, 1))
        rerr = np.abs(res.rate_tracking_error[m][:, stroke_idx]) if stroke_idx else np.zeros((1, 1))
        lateral = np.concatenate([np.abs(res.v[m, 1]), np.abs(res.v[m, 3]), np.abs(res.v[m, 5]),
                                  np.abs(eul[m, 2]), np.abs(eul[m, 0])])
        torques = res.joint_torques[m]
        power = res.joint_power[m]
        out_hold = self._hold_metrics()
        tr = self.trim
        fm = None if tr is None or tr.floquet_multipliers is None else tr.floquet_multipliers
        out = {
            "altitude_amplitude_m": amp(res.altitude[m]),
            "heave_velocity_amplitude_m_s": amp(res.v[m, 2]),
            "heave_acceleration_max_m_s2": float(np.max(np.abs(acc[m, 2]))),
            "pitch_amplitude_rad": amp(eul[m, 1]),
            "pitch_rate_max_rad_s": float(np.max(np.abs(res.v[m, 4]))),
            "mean_airspeed_m_s": float(np.trapezoid(airspeed, tw) / dt) if tw.size > 1 else float("nan"),
            "mean_climb_rate_m_s": climb,
            "wing_tracking_error_max_rad": float(err.max()),
            "wing_rate_tracking_error_max_rad_s": float(rerr.max()),
            "lateral_state_max": float(lateral.max()),
            "trim_residual": None if tr is None else float(tr.residual),
            "floquet_multipliers": None if fm is None else [[float(z.real), float(z.imag)] for z in fm],
            "floquet_moduli": None if fm is None else [float(abs(z)) for z in fm],
            "wall_time_s": float(self.wall_time),
            "simulation_wall_time_s": float(res.wall_time),
            "real_time_factor": float((res.t[-1] - res.t[0]) / res.wall_time) if res.wall_time > 0 else None,
            "mean_pitch_rad": float(np.mean(eul[m, 1])),
            "mean_altitude_m": float(np.mean(res.altitude[m])),
            "joint_torque_max_Nm": {name: float(np.max(np.abs(torques[:, j])))
                                    for j, name in enumerate(res.joint_names)},
            "joint_mean_power_W": {name: float(np.mean(power[:, j])) for j, name in enumerate(res.joint_names)},
            **out_hold,
            "status": res.status,
            "reason": res.reason,
            "duration_s": float(res.t[-1] - res.t[0]),
            "output_dt_s": float(res.t[1] - res.t[0]) if res.t.size > 1 else None,
            "window_s": [float(tw[0]), float(tw[-1])] if tw.size else None,
            "trim": None if tr is None else tr.to_dict(),
            "scenario": sc.to_dict(),
            "vehicle": {"name": sc.vehicle.name, "source": sc.vehicle_source,
                        "total_mass_kg": sc.vehicle.total_mass, "joints": list(sc.vehicle.joint_names)},
        }
        return out

    def _hold_metrics(self) -> dict:
        """Deviations from the commanded altitude, airspeed and heading, and the largest roll, after the first 2 s.

        Commands: the scenario's altitude and airspeed and the initial heading, plus the
        autopilot's commanded offsets. The airspeed is the mean over one flap period
        (centred moving mean of |v − Rᵀ w| with the steady wind w), so the stroke's own
        oscillation is not counted.
        """
        from .rotations import quat_to_matrix

        res = self.result
        sc = self.scenario
        keys = ("altitude_deviation_max_m", "airspeed_deviation_max_m_s", "roll_max_rad", "heading_deviation_max_rad")
        m = res.t >= res.t[0] + 2.0
        if not np.any(m):
            return dict.fromkeys(keys)
        cmds = self.autopilot.commands if self.autopilot is not None else None
        off = np.array([cmds.at(t) for t in res.t]) if cmds is not None else np.zeros((res.t.size, 3))
        wind = np.array(sc.wind, dtype=float)
        speed = np.array([np.linalg.norm(res.v[k, :3] - quat_to_matrix(res.p[k, 3:7]).T @ wind)
                          for k in range(res.t.size)])
        dt = res.t[1] - res.t[0] if res.t.size > 1 else sc.period
        w = max(1, int(round(sc.period / dt)))
        mean_speed = np.convolve(speed, np.ones(w) / w, mode="same")
        valid = m & (np.arange(res.t.size) >= w // 2) & (np.arange(res.t.size) < res.t.size - w // 2)
        eul = res.euler
        dpsi = eul[:, 0] - eul[0, 0] - off[:, 1]
        dpsi = (dpsi + np.pi) % (2 * np.pi) - np.pi
        return {
            "altitude_deviation_max_m": float(np.max(np.abs(res.altitude - sc.altitude - off[:, 2])[m])),
            "airspeed_deviation_max_m_s": float(np.max(np.abs(mean_speed - sc.airspeed - off[:, 0])[valid]))
            if np.any(valid) else None,
            "roll_max_rad": float(np.max(np.abs(eul[m, 2]))),
            "heading_deviation_max_rad": float(np.max(np.abs(dpsi[m]))),
        }

    def plot(self, kind: str = "longitudinal"):
        """Figure of the flight: ``kind`` is ``longitudinal``, ``lateral``, ``joints`` or ``path``.

        Returns
        -------
        matplotlib.figure.Figure
        """
        from .plots import plot

        return plot(self.result, kind, **({"vehicle": self.setup.vehicle} if kind == "path" else {}))

    def to_xarray(self):
        """The trajectory as an :class:`xarray.Dataset` with the vehicle, scenario and per-surface loads.

        See :meth:`ornithopter.sim.SimResult.to_xarray`; this is what ``trajectory.nc`` holds.
        """
        return self.result.to_xarray(vehicle=self.setup.vehicle, forces=self.setup.aero, scenario=self.scenario,
                                     wind_i=self.scenario.wind)

    def save(self, folder, *, figures: bool = True) -> dict[str, Path]:
        """Write trajectory (CSV + NPZ + netCDF), ``summary.json``, the figures and the 3-D view into ``folder``.

        The files form one result set (:mod:`ornithopter.results`): written into a
        staging folder, moved into place, and sealed by ``manifest.json``; the
        previous flight's set in ``folder`` is replaced as a whole.

        Returns
        -------
        dict of str to Path
            The files written, by kind (``trajectory``, ``summary``, ``netcdf``, figures, ``view``).

        Raises
        ------
        InputError
            ``folder`` is a file, passes through one, or cannot be created or written.
        """
        from .results import prepare_output, result_set

        folder = prepare_output(folder, option="folder")
        with result_set(folder, "simulate", inputs={"scenario": self.scenario.source,
                                                    "vehicle": self.scenario.vehicle_source}) as stage:
            staged = self._write(stage, figures)
        return {k: folder / Path(p).relative_to(stage) for k, p in staged.items()}

    def _write(self, folder: Path, figures: bool) -> dict[str, Path]:
        from .sim.dataset import write_netcdf

        paths = dict(self.result.save(folder))
        dataset = self.to_xarray()
        paths["netcdf"] = write_netcdf(dataset, folder / "trajectory.nc")
        summary = self.summary()
        spath = folder / "summary.json"
        atomic_write_text(spath, to_json(summary, indent=2) + "\n")
        paths["summary"] = spath
        if figures:
            from .plots import save_figure
            from .plots.flight import plot_flight_path, plot_joints, plot_lateral, plot_longitudinal

            figs = {
                "flight_path": plot_flight_path(self.result, self.setup.vehicle),
                "longitudinal": plot_longitudinal(self.result),
                "lateral": plot_lateral(self.result),
                "joints": plot_joints(self.result),
            }
            for name, fig in figs.items():
                p = folder / f"{name}.png"
                save_figure(fig, p)
                paths[name] = p
            from .viewer import save_html

            paths["view"] = save_html(folder / "flight.html", dataset, self.setup.vehicle)
        return paths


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
        ``memory_bytes`` (held while the run is summarised and saved) and
        ``disk_bytes`` (CSV + NPZ + netCDF).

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
    nv = 6 + nj
    columns = 1 + (7 + nj) + nv + 3 * nv + 3 + 8   # t, p, v, tau/Q/v-dot, Euler angles, energies and flight
    return {"samples": samples, "columns": columns,
            "memory_bytes": samples * columns * BYTES_PER_VALUE_IN_MEMORY,
            "disk_bytes": samples * columns * BYTES_PER_VALUE_ON_DISK}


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
        ``integration.output_dt`` or a shorter duration).
    """
    from .errors import InputError

    est = estimate_output(scenario)
    fix = ("use a coarser [integration] output_dt or a shorter duration (the output is held in memory "
           "while the run is summarised and saved)")
    def error(rule):
        exc = InputError(key, scenario.duration, rule)
        src = getattr(scenario, "source", None)
        return exc.with_file(src) if key.startswith("simulation.") and src and not src.startswith("<") else exc

    avail = _available_memory()
    if avail is not None and est["memory_bytes"] > memory_fraction * avail:
        raise error(f"the output ({est['samples']:.6g} samples x {est['columns']} columns at output_dt "
                         f"{output_spacing(scenario):.6g} s) would take about {_size(est['memory_bytes'])} of memory, "
                         f"more than {memory_fraction:.0%} of the {_size(avail)} available; {fix}")
    if folder is not None:
        import shutil

        free = shutil.disk_usage(folder).free
        if est["disk_bytes"] > free:
            raise error(f"the output files would take about {_size(est['disk_bytes'])} and {folder} has "
                             f"{_size(free)} free; {fix}")
    return est


def fly(scenario: Scenario | None = None, *, duration: float | None = None, do_trim: bool | None = None,
        floquet: bool = True, progress: bool = False) -> FlightRun:
    """Trim (if the scenario asks) and simulate a scenario; the paper's case by default.

    Parameters
    ----------
    scenario : Scenario, optional
        Default: :func:`~ornithopter.scenario.default_scenario`.
    duration : float [s], optional
        Override the scenario's duration.
    do_trim : bool, optional
        Override ``scenario.trim_enabled``. Without trim the run starts from
        the cycle-averaged trim (body held fixed), which is only a guess.
    floquet : bool
        Compute the Floquet multipliers of the trimmed orbit.
    progress : bool
        Progress bars while trimming and integrating.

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
    if sc.autopilot.get("enabled") and sc.law != "partial_feedback_linearization":
        from .errors import InputError

        raise InputError("control.law", sc.law, "the autopilot needs partial_feedback_linearization",
                         ) if not sc.source or sc.source.startswith("<") else InputError(
            "control.law", sc.law, "the autopilot needs partial_feedback_linearization").with_file(sc.source)
    wall0 = _time.perf_counter()
    use_trim = sc.trim_enabled if do_trim is None else bool(do_trim)
    tr = None
    if use_trim:
        tr = trim(sc, floquet=floquet, progress=progress)
        params = tr.parameters
        setup = sc.setup(params)
        p0, v0 = tr.p0, tr.v0
    else:
        guess = cycle_average_trim(sc) if sc.trim_free else {"pitch": sc.pitch}
        params = start_parameters(sc, guess)
        setup = sc.setup(params)
        p0, v0 = orbit_state(setup, airspeed=sc.airspeed, pitch=guess["pitch"])
    controller = setup.controller
    autopilot = None
    if sc.autopilot.get("enabled") and tr is not None:
        from .control.autopilot import Commands
        from .linear import design_autopilot

        steps = []
        for step in sc.autopilot["steps"]:
            steps += [(step["time"], q, step[q]) for q in ("airspeed", "heading", "altitude") if q in step]
        commands = Commands.steps(steps, ramp=sc.autopilot["ramp"])
        autopilot, _, _ = design_autopilot(setup, tr, inputs=tuple(sc.autopilot["inputs"]), commands=commands)
        controller = autopilot
    from .sim import Simulator

    sim = Simulator(setup.model, setup.reference, controller, forces=setup.disturbed_aero())
    output_dt = output_spacing(sc)
    y0 = sim.initial_state(p0, v0, 0.0) if tr is None else tr.initial_state(sim)  # the trim's lag states too
    res = sim.run(y0, (0.0, sc.duration), output_dt=output_dt, rtol=sc.rtol,
                  atol=sc.atol, method=setup.method, envelope=setup.envelope(), progress=progress)
    return FlightRun(scenario=sc, setup=setup, trim=tr, result=res, wall_time=_time.perf_counter() - wall0,
                     autopilot=autopilot)
