"""The ornithopter flight environment (Gymnasium): a trimmed flapping flight to hold, steer and recover.

One class, :class:`OrnithopterEnv`, flies every task (``task=``); the registered ids of
:mod:`ornithopter.envs` are its tasks with their defaults. docs/learning.md tables the
observations, actions, rewards and terminations.

**Physics.** The environment trims its scenario once (:func:`ornithopter.trim.trim`, shared by
every environment of the same scenario in the process), flies the scenario's model and
aerodynamics with the compiled simulator from the trimmed orbit, and advances the flight
by one control period per :meth:`~OrnithopterEnv.step` with a resumable compiled
integration (:class:`ornithopter.sim.stepper.Stepper`: DOP853, rtol 1e-6, atol 1e-8 by
default; no Python per integrator step). Gusts and Dryden turbulence are the
compiled wind field of :mod:`ornithopter.aero.gusts`, drawn anew for each episode from
the episode's seed.

**Actions** (``action_mode="commands"``, the default): four numbers in [−1, 1], offsets from
the trim held over the control period — tail pitch, tail roll, stroke amplitude and stroke
frequency, scaled by :data:`ACTION_SCALE` — applied to the joint reference that the
scenario's joint law (partial feedback linearization) tracks; a frequency change keeps the
stroke phase continuous. ``action_mode="torque"``: one number per joint in [−1, 1], the
joint torques scaled by 1.5 × the largest torque of the trimmed period (the joint law is then
replaced by these torques; the wings flap only if the policy flaps them).

**Observations** (float32): ``[u, v, w, p, q, r, Φ, Θ, Ψ − Ψ_c, h − h_c, θ (n), θ̇ (n), sin φ,
cos φ, u − ū]`` — body-axis velocity [m/s] and rates [rad/s], roll and pitch [rad], the heading
and altitude errors from the task's commands [rad, m], the joint angles and rates, the stroke
phase φ (0 at mid-stroke moving up) and the airspeed error from the trim's mean body u.
``observation="sensors"`` gives instead what the vehicle's sensors read (:mod:`ornithopter.sensors`:
IMU and motion capture with their rate, latency, filter and noise; the scenario's ``[sensors]``
table, or :data:`DEFAULT_SENSORS`), with the joint encoders and the stroke phase;
``observation="state+sensors"`` appends those sensor channels to the state.
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from numba import njit

from ..layout import ETA, P_Z, V_Q, V_THETA, V_U, V_W
from ..protocols import LAW_SIGNATURE, CompiledKernel
from ..sensors import IMU, MotionCapture, Sensors
from . import _step
from ._flight import trimmed_flight

__all__ = ["OrnithopterEnv", "TASKS", "ACTION_SCALE", "DEFAULT_SENSORS"]

#: Observation options: the flight state, the sensors' readings, or both.
OBSERVATIONS = ("state", "sensors", "state+sensors")

#: The sensor suite of ``observation="sensors"`` when the scenario has no ``[sensors]`` table: the
#: assumed flight-test suite of the packaged ``paper_flight_test`` scenario (an IMU at the fuselage
#: origin, 200 Hz, 50 Hz second-order anti-alias filter; motion capture at 100 Hz) with latencies of
#: 2 ms (IMU) and 10 ms (motion capture).
DEFAULT_SENSORS = Sensors(
    imu=IMU(rate=200.0, latency=0.002, filter_cutoff=50.0, filter_order=2, accel_noise_density=0.003,
            gyro_noise_density=0.0009),
    mocap=MotionCapture(rate=100.0, latency=0.01, position_noise=0.0005, attitude_noise=0.002))

#: The sensors' filter runs over this much of the latest flight [s] (plus the latency) at each step:
#: the transient of its start (from steady state) has decayed by then (below 1e-9 for the default 50 Hz
#: filter, whose envelope decays at 222 /s).
SENSOR_HISTORY = 0.1

#: Tasks and their defaults: episode length [s], Dryden turbulence (wind at 6 m [m/s], 0: none),
#: and what is commanded.
TASKS = {
    "level_flight": {"episode_time": 10.0, "wind_6m": 0.0},
    "altitude_hold": {"episode_time": 15.0, "wind_6m": 0.5},
    "heading_hold": {"episode_time": 15.0, "wind_6m": 0.5},
    "gust_rejection": {"episode_time": 10.0, "wind_6m": 0.0},
    "waypoints": {"episode_time": 20.0, "wind_6m": 0.25},
}

#: Scale of the command actions: an action of 1 is this offset from the trim
#: (tail pitch [rad], tail roll [rad], stroke amplitude [rad], stroke frequency [Hz]).
ACTION_SCALE = np.array([0.35, 0.35, 0.15, 0.5])
#: Names of the command actions.
ACTION_NAMES = ("tail_pitch", "tail_roll", "stroke_amplitude", "stroke_frequency")

#: An episode ends (terminated) when |h − h_c| or |Ψ − Ψ_c| exceed these [m, rad].
MAX_ALTITUDE_ERROR = 5.0
MAX_HEADING_ERROR = math.radians(60.0)

#: Reward weights and error scales: r = 1 − Σ w min(1, (e / scale)²) (+ the waypoint bonus).
REWARD_TERMS = {"altitude": (0.4, 1.0), "heading": (0.3, math.radians(17.0)), "airspeed": (0.2, 1.0),
                "action": (0.1, 1.0)}
#: Termination reasons of the checks after the integration (envs._step codes).
_REASONS = {_step.NON_FINITE: "non_finite", _step.ALTITUDE: "altitude_error", _step.HEADING: "heading_error"}

#: Bonus for passing a waypoint, times exp(−(miss / 2 m)²).
WAYPOINT_BONUS = 5.0
#: Look-ahead distance along the waypoint path [m]: the heading command points at the path this far ahead.
WAYPOINT_LOOKAHEAD = 10.0


@njit(LAW_SIGNATURE, cache=True)
def _joint_torque_law(t, p, v, ref, params, M, h, tau):
    """τ: zero base rows, the joint rows from ``params`` (n) [N·m]."""
    n = h.size - V_THETA
    for i in range(V_THETA):
        tau[i] = 0.0
    for k in range(n):
        tau[V_THETA + k] = params[k]


class _JointTorques:
    """A control law that applies given joint torques (its packed parameters), base rows zero."""

    prescribed = False

    def __init__(self, n: int):
        self.n = n

    def torque(self, t, p, v, ref, M, h):
        return np.zeros(np.asarray(h).size)

    def compiled_kernel(self, n: int) -> CompiledKernel:
        return CompiledKernel(_joint_torque_law, np.zeros(n))


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


class OrnithopterEnv(gym.Env):
    """A flapping-wing flight task as a Gymnasium environment (module documentation).

    Parameters
    ----------
    task : str
        One of :data:`TASKS`.
    scenario : Scenario or path-like, optional
        The vehicle and flight condition (default: the paper's trimmed level flight,
        :func:`~ornithopter.scenario.default_scenario`); any vehicle file works through its scenario.
    control_rate : float [Hz]
        Actions per second (held over each period).
    episode_time : float [s], optional
        Truncation time (default: the task's).
    action_mode : {"commands", "torque"}
    wind_6m : float [m/s], optional
        Dryden turbulence intensity (MIL-F-8785C low altitude, wind at 6 m); default the task's.
    rtol, atol : float
        Integrator tolerances.
    record : bool
        Keep each step's flight samples (four per control period) for :meth:`episode_result`.
    observation : {"state", "sensors", "state+sensors"}
        What a step observes: the flight state (module documentation), the sensors' readings, or the
        state followed by the sensors' channels (docs/learning.md tables both).
    render_mode : None
        No rendering (a recorded episode is viewed with ``ornithopter evaluate``'s ``flight.html``).

    Attributes
    ----------
    flight : TrimmedFlight
        The trimmed orbit the environment flies about (shared).
    dt : float [s]
        Control period.
    """

    metadata = {"render_modes": [], "render_fps": 50}

    def __init__(self, task: str = "level_flight", *, scenario=None, control_rate: float = 50.0,
                 episode_time: float | None = None, action_mode: str = "commands", wind_6m: float | None = None,
                 rtol: float = 1e-6, atol: float = 1e-8, record: bool = False, observation: str = "state",
                 render_mode=None):
        from ..errors import InputError

        if task not in TASKS:
            raise InputError("task", task, f"unknown task (choose from {sorted(TASKS)})")
        if action_mode not in ("commands", "torque"):
            raise InputError("action_mode", action_mode, "must be 'commands' or 'torque'")
        if observation not in OBSERVATIONS:
            raise InputError("observation", observation, f"must be one of {', '.join(OBSERVATIONS)}")
        if not control_rate > 0:
            raise InputError("control_rate", control_rate, "must be positive")
        if render_mode is not None:
            raise InputError("render_mode", render_mode, "this environment does not render (use None)")
        self.render_mode = None
        if scenario is None:
            from ..scenario import default_scenario

            scenario = default_scenario()
        elif not hasattr(scenario, "to_dict"):
            from pathlib import Path

            from ..scenario import load_scenario

            scenario = load_scenario(Path(scenario))
        self.task = task
        defaults = TASKS[task]
        self.episode_time = float(defaults["episode_time"] if episode_time is None else episode_time)
        self.wind_6m = float(defaults["wind_6m"] if wind_6m is None else wind_6m)
        self.dt = 1.0 / float(control_rate)
        self.max_steps = int(round(self.episode_time / self.dt))
        self.action_mode = action_mode
        self.rtol, self.atol = float(rtol), float(atol)
        self.record = bool(record)
        self.flight = fl = trimmed_flight(scenario)
        setup = fl.setup
        self.scenario = setup.scenario
        self.n = n = setup.model.n
        self.nq = setup.model.nq
        self._omega0 = 2.0 * math.pi * float(self.scenario.frequency)
        self._phase0 = float(self.scenario.phase)
        if action_mode == "commands":
            self.action_space = spaces.Box(-1.0, 1.0, (len(ACTION_SCALE),), dtype=np.float32)
            self._law = setup.controller
        else:
            self.action_space = spaces.Box(-1.0, 1.0, (n,), dtype=np.float32)
            self._law = _JointTorques(n)
        self.observation = observation
        self.sensors = None
        self.n_obs = 13 + 2 * n
        if observation != "state":
            sensors = self.scenario.sensors
            self.sensors = DEFAULT_SENSORS if sensors is None else Sensors.from_dict(sensors)
            self._n_channels = len(self.sensors.channels)
            self.n_obs = {"sensors": self._n_channels + 2 * n + 2,
                          "state+sensors": 13 + 2 * n + self._n_channels}[observation]
            # the flight's truth on a uniform grid anchored at t = 0, at least as fine as the scenario's output
            # step and twice the fastest sensor's rate
            finest = min(float(self.scenario.output_dt or 0.002), 0.5 / self.sensors.rate)
            self._truth_per_step = max(1, math.ceil(self.dt / finest - 1e-9))
            self._history_time = SENSOR_HISTORY + max(s.latency for s in (self.sensors.imu, self.sensors.mocap)
                                                      if s is not None)
        self.observation_space = spaces.Box(-np.inf, np.inf, (self.n_obs,), dtype=np.float32)
        # what the compiled step numerics read (envs._step): packed indices of the tail biases, the stroke
        # joints, the action's scale, the penalties, the episode's numbers, and the step's buffers
        self._tail = np.array([2 * n + fl.tail_pitch if fl.tail_pitch >= 0 else -1,
                               2 * n + fl.tail_roll if fl.tail_roll >= 0 else -1], dtype=np.int64)
        self._stroke = np.flatnonzero(fl.stroke).astype(np.int64)
        self._scale = np.array(ACTION_SCALE if action_mode == "commands" else fl.torque_limits, dtype=float)
        self._weights = np.array([REWARD_TERMS[k] for k in ("altitude", "heading", "airspeed", "action")], float)
        self._num = np.zeros(_step.N_SIZE)
        self._num[_step.N_OMEGA0] = self._omega0
        self._num[_step.N_MEAN_U] = fl.mean_airspeed
        self._path = np.zeros((3, 1))
        self._a = np.zeros(self.action_space.shape[0])
        self._ashape = self.action_space.shape
        self._out = np.zeros(4)
        self._cmd = np.zeros(2)
        self._state_obs = np.zeros(13 + 2 * n, dtype=np.float32)
        self._calm_sim = None
        self._stepper = None
        self._episode = None

    # ------------------------------------------------------------------ episode set-up
    def _simulator(self, field):
        from ..sim import Simulator

        setup = self.flight.setup
        aero = setup.aero
        if field is not None and aero is not None:
            from ..aero import Environment

            env = aero.environment
            aero = aero.with_environment(Environment(density=env.density, wind_i=env.wind_i, field=field))
        elif self._calm_sim is not None:
            return self._calm_sim
        sim = Simulator(setup.model, setup.reference, self._law, forces=aero)
        if field is None:
            self._calm_sim = sim
        return sim

    def _draw_episode(self, rng):
        """The episode's disturbances and commands, drawn from ``rng`` in a fixed order."""
        from ..aero.gusts import WindField, low_altitude_turbulence, one_minus_cosine, turbulence

        sc = self.scenario
        ep = {"altitude_command": 0.0, "heading_command": 0.0, "waypoints": None, "gust": None}
        perturb = rng.uniform(-1.0, 1.0, 5) * np.array([0.2, 0.1, 0.05, 0.02, 0.02])  # du, dw, dq, dpitch, droll
        ep["perturbation"] = perturb
        gusts = ()
        if self.task == "altitude_hold":
            ep["altitude_command"] = float(rng.choice([-1.0, 1.0]) * rng.uniform(0.5, 1.5))
        elif self.task == "heading_hold":
            ep["heading_command"] = float(rng.choice([-1.0, 1.0]) * math.radians(rng.uniform(10.0, 30.0)))
        elif self.task == "gust_rejection":
            start = float(rng.uniform(2.0, 4.0))
            duration = float(rng.uniform(0.3, 1.0))
            up = float(rng.choice([-1.0, 1.0]) * rng.uniform(0.5, 1.5))
            side = float(rng.uniform(-0.5, 0.5))
            ep["gust"] = {"start_time": start, "duration": duration, "velocity": [0.0, side, up]}
            gusts = (one_minus_cosine(start_time=start, duration=duration, velocity=(0.0, side, up),
                                      airspeed=sc.airspeed),)
        elif self.task == "waypoints":
            k = np.arange(1, 5)
            north = 25.0 * k
            east = rng.uniform(-3.0, 3.0, 4)
            alt = rng.uniform(-1.0, 1.0, 4)
            ep["waypoints"] = np.column_stack([north, east, alt])
        tb = None
        seed = int(rng.integers(0, 2 ** 31 - 1))
        if self.wind_6m > 0.0:
            sigma, length = low_altitude_turbulence(sc.altitude, self.wind_6m)
            tb = turbulence(sigma=sigma, length=length, seed=seed, model="dryden",
                            extent=2.0 * sc.airspeed * self.episode_time + 100.0)
        ep["turbulence_seed"] = seed if tb is not None else None
        field = None
        if gusts or tb is not None:
            field = WindField(gusts=gusts, turbulence=tb, origin=(0.0, 0.0, -sc.altitude), direction=(1.0, 0.0, 0.0))
        return ep, field

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start an episode on the trimmed orbit, slightly perturbed, in freshly drawn disturbances.

        The same ``seed`` gives the same episode bit for bit (perturbation, commands, gust,
        turbulence record).
        """
        super().reset(seed=seed)
        ep, field = self._draw_episode(self.np_random)
        sim = self._simulator(field)
        fl = self.flight
        y0 = np.array(fl.trim.initial_state(sim), dtype=float)
        du, dw, dq, dpitch, droll = ep["perturbation"]
        nq = self.nq
        y0[nq + V_U] += du
        y0[nq + V_W] += dw
        y0[nq + V_Q] += dq
        from ..rotations import euler_from_quat, quat_from_euler

        yaw, pitch, roll = euler_from_quat(y0[ETA])
        y0[ETA] = quat_from_euler(yaw, pitch + dpitch, roll + droll)
        if self._stepper is None or self._stepper.simulator is not sim:
            self._stepper = sim.stepper(y0, 0.0, rtol=self.rtol, atol=self.atol, envelope=self.flight.setup.envelope())
        else:
            self._stepper.reset(y0, 0.0)
        st = self._stepper
        ref = st.parameters("reference")
        ref[:] = fl.reference_params
        # what an action writes: the joint reference's packed parameters, or the torque law's
        self._target = ref
        if self.action_mode == "torque":
            self._target = st.parameters("law")
            self._target[:] = 0.0
        num = self._num
        num[_step.N_OMEGA] = self._omega0
        num[_step.N_PHASE] = self._phase0
        num[_step.N_H0] = -float(y0[P_Z])
        num[_step.N_ALT] = ep["altitude_command"]
        num[_step.N_HEADING] = ep["heading_command"]
        wps = ep["waypoints"]
        num[_step.N_PATH] = 0.0 if wps is None else 1.0
        if wps is not None:
            # the path through the start and the waypoints (north, east, altitude)
            self._path = np.ascontiguousarray(np.concatenate([np.zeros((3, 1)), wps.T], axis=1))
        self._steps = 0
        self._wp_index = 0
        ep["waypoint_misses"] = []
        self._episode = ep
        self._sim = sim
        if self.record:
            self._trace_t, self._trace_y = [0.0], [y0.copy()]
        if self.sensors is not None:
            # drawn after the episode's draws: the same seed flies the same episode in every observation mode
            self._sensor_rng = np.random.default_rng(int(self.np_random.integers(0, 2 ** 63 - 1)))
            self._history = None
            self._record_truth(np.array([0.0]), y0[None, :])
        return self._observe(), self._info(None)

    # ------------------------------------------------------------------ commands and observations
    def commands(self, t: float, north: float, east: float) -> tuple:
        """(altitude command h_c [m], heading command Ψ_c [rad]) of the episode at time t and position.

        The waypoint path (Waypoints-v0) is followed with a look-ahead of :data:`WAYPOINT_LOOKAHEAD`
        along the path through the start and the waypoints: continuous commands.
        """
        cmd = np.empty(2)
        _step.commands(float(t), float(north), float(east), self._num, self._path, WAYPOINT_LOOKAHEAD, cmd)
        return float(cmd[0]), float(cmd[1])

    def _observe(self):
        """The observation after a reset (the steps' own come from :func:`_step.finish_step`)."""
        st = self._stepper
        obs = self._state_obs
        _step.observe(st.y, self.nq, self.n, st.t, self._num, self._path, WAYPOINT_LOOKAHEAD, obs, self._out)
        return self._with_sensors(obs, st.t)

    def _with_sensors(self, obs, t):
        """The step's observation (a new array) from the state observation ``obs``, the sensors' channels added."""
        if self.sensors is None:
            return obs.copy()
        cmd = self._cmd
        y = self._stepper.y
        _step.commands(t, float(y[0]), float(y[1]), self._num, self._path, WAYPOINT_LOOKAHEAD, cmd)
        reading = self._read_sensors(t, cmd[0], cmd[1]).astype(np.float32)
        n = self.n
        if self.observation == "sensors":
            return np.concatenate([reading, obs[10:12 + 2 * n]])
        return np.concatenate([obs, reading])

    # ------------------------------------------------------------------ sensors
    def _record_truth(self, T, Y):
        """Append the flight's samples (with the accelerations of the right-hand side) to the sensors' history."""
        rec = self._sim.record(T, Y, full=True)
        new = {"t": np.asarray(T, dtype=float), "p": rec["p"], "v": rec["v"], "vdot": rec["vdot"]}
        h = self._history
        if h is not None:
            keep = h["t"] >= new["t"][-1] - self._history_time - 1e-12
            new = {k: np.concatenate([h[k][keep], new[k]]) for k in new}
        self._history = new

    def _read_sensors(self, t1, h_c, psi_c):
        """The sensors' readings of this step: table in ``_sensor_table``, the channels at ``t1`` returned.

        The readings are those of :meth:`Sensors.measure` over the recent flight (its filter, latency,
        sampling, scale, bias and hold), at the fastest sensor's instants in the step and at its end,
        with noise drawn for this step from the episode's sensor generator.
        """
        from dataclasses import replace
        from types import SimpleNamespace

        t0 = t1 - self.dt if self._steps > 0 else t1
        r = self.sensors.rate
        k = np.arange(math.floor(t0 * r + 1e-6) + 1, math.floor(t1 * r + 1e-6) + 1)
        times = k / r
        if times.size == 0 or times[-1] < t1:
            times = np.append(times, t1)
        sensors = replace(self.sensors, seed=int(self._sensor_rng.integers(0, 2 ** 63 - 1)))
        table = sensors.measure(SimpleNamespace(**self._history), gravity=self.flight.setup.model.gravity,
                                times=times)
        self._sensor_table = table
        out = np.array([table[c][-1] for c in sensors.channels])
        if sensors.mocap is not None:
            j = 6 if sensors.imu is not None else 0  # mocap x, y, z, roll, pitch, yaw
            out[j + 2] = -out[j + 2] - h_c
            out[j + 5] = _wrap(out[j + 5] - psi_c)
        return out

    def _info(self, reason, t=None):
        out = self._out
        info = {"t": self._stepper.t if t is None else t, "altitude_error": float(out[_step.O_ALT]),
                "heading_error": float(out[_step.O_HEADING]), "airspeed_error": float(out[_step.O_AIRSPEED]),
                "reason": reason}
        if self.sensors is not None:
            info["sensors"] = self._sensor_table
        return info

    @property
    def stroke_phase(self) -> float:
        """float [rad]: the stroke phase φ now (wrapped to [0, 2π))."""
        num = self._num
        return (num[_step.N_OMEGA] * self._stepper.t + num[_step.N_PHASE]) % (2.0 * math.pi)

    # ------------------------------------------------------------------ step
    def step(self, action):
        """Hold ``action`` over one control period; returns (obs, reward, terminated, truncated, info)."""
        if self._episode is None:
            raise RuntimeError("call reset() before step()")
        if type(action) is not np.ndarray or action.shape != self._ashape:
            action = np.asarray(action, dtype=float).reshape(self._ashape)
        st = self._stepper
        a = self._a
        if _step.apply_action(action, a, self.action_mode == "torque", self._scale, self.flight.reference_params,
                              self._target, self._tail, self._stroke, self.n, self._num, st.t):
            st.refresh()
        self._steps += 1
        t1 = self._steps * self.dt
        if self.sensors is not None:
            m = self._truth_per_step
            code = st.advance_code(t1, ((self._steps - 1) * m + np.arange(1, m + 1)) * (self.dt / m))
            T, Y = st.samples
            if T.size:
                self._record_truth(T, Y)
            if self.record:
                self._trace_t.extend(T.tolist())
                self._trace_y.extend(Y)
        elif self.record:
            t0 = st.t
            code = st.advance_code(t1, t0 + (t1 - t0) * np.arange(1, 5) / 4.0)
            T, Y = st.samples
            self._trace_t.extend(T.tolist())
            self._trace_y.extend(Y)
        else:
            code = st.advance_code(t1)
        y = st.y
        t = st.t
        obs = self._state_obs
        sensors = self.sensors is not None
        stop = _step.finish_step(code, y, self.nq, self.n, t, self._num, self._path, WAYPOINT_LOOKAHEAD, a,
                                 self._weights, MAX_ALTITUDE_ERROR, MAX_HEADING_ERROR, obs, self._out, sensors)
        obs = self._with_sensors(obs, t)
        reward = float(self._out[_step.O_REWARD])
        if self.task == "waypoints":
            reward += self._waypoint_bonus(y)
        if sensors and stop != _step.STOPPED and not np.isfinite(obs).all():
            stop = _step.NON_FINITE
        reason = None
        if stop:
            reason = st.status if stop == _step.STOPPED else _REASONS[stop]
            if sensors:
                _step.zero_non_finite(obs)
        terminated = stop != 0
        truncated = not terminated and self._steps >= self.max_steps
        if truncated:
            reason = "time_limit"
        return obs, reward, terminated, truncated, self._info(reason, t)

    def _waypoint_bonus(self, y) -> float:
        """The bonus of passing the next waypoint at this step (0 when none is passed)."""
        wps = self._episode["waypoints"]
        if wps is None or self._wp_index >= len(wps) or y[0] < wps[self._wp_index][0]:
            return 0.0
        wp = wps[self._wp_index]
        miss = math.hypot(y[1] - wp[1], (-y[P_Z] - self._num[_step.N_H0]) - wp[2])
        self._episode["waypoint_misses"].append(miss)
        self._wp_index += 1
        return WAYPOINT_BONUS * math.exp(-(miss / 2.0) ** 2)

    # ------------------------------------------------------------------ outputs
    @property
    def episode(self) -> dict:
        """The current episode's draws: initial perturbation, commands, gust, turbulence seed, waypoints."""
        return self._episode

    def episode_result(self):
        """The recorded episode as a :class:`~ornithopter.sim.SimResult` (needs ``record=True``)."""
        if not self.record or self._episode is None:
            raise RuntimeError("episode_result needs an environment made with record=True and reset()")
        from ..sim import SimResult

        t = np.array(self._trace_t)
        Y = np.array(self._trace_y)
        keep = np.concatenate([[True], np.diff(t) > 0])
        st = self._stepper
        return SimResult.from_states(self._sim, t[keep], Y[keep], status="completed" if st.status == "running"
                                     else st.status, reason=st.status, wall_time=0.0, record=False)
