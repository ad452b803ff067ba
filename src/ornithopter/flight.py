"""The main job: trim a scenario's periodic flight, simulate it, summarise it.

.. code-block:: python

    from ornithopter.flight import fly
    run = fly()                  # the paper's case: trim, then 5 s of flight
    run.summary()["mean_airspeed_m_s"]          # 5.0000...
    run.plot("longitudinal").savefig("states.png")

Summary metrics (:meth:`FlightRun.summary`) are computed over the last two
complete flap cycles of the run (cycles counted from t = 0; the output spacing
is adjusted to divide the flap period, so the window's ends are samples); an
amplitude is (max − min)/2.
"""

from __future__ import annotations

import json
import time as _time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ._files import atomic_write_text
from .scenario import Scenario, default_scenario
from .trim import TrimResult, cycle_average_trim, orbit_state, start_parameters, trim

__all__ = ["FlightRun", "fly", "jsonable", "SUMMARY_KEYS"]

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
        """Write trajectory (CSV + NPZ + netCDF), ``summary.json``, the figures and the 3-D view into ``folder``."""
        from .sim.dataset import write_netcdf

        folder = Path(folder)
        paths = dict(self.result.save(folder))
        dataset = self.to_xarray()
        paths["netcdf"] = write_netcdf(dataset, folder / "trajectory.nc")
        summary = self.summary()
        spath = folder / "summary.json"
        atomic_write_text(spath, json.dumps(jsonable(summary), indent=2) + "\n")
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


def jsonable(x):
    """``x`` with NumPy scalars and arrays as Python numbers and lists, non-finite numbers as None (for JSON)."""
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if isinstance(x, (np.floating, float)):
        return float(x) if np.isfinite(x) else None
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.ndarray):
        return jsonable(x.tolist())
    return x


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
    # an output spacing that divides the flap period puts the cycle windows on samples
    output_dt = sc.period / max(1, round(sc.period / sc.output_dt))
    res = sim.run(sim.initial_state(p0, v0, 0.0), (0.0, sc.duration), output_dt=output_dt, rtol=sc.rtol,
                  atol=sc.atol, method=setup.method, envelope=setup.envelope(), progress=progress)
    return FlightRun(scenario=sc, setup=setup, trim=tr, result=res, wall_time=_time.perf_counter() - wall0,
                     autopilot=autopilot)
