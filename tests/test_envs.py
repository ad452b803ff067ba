"""The learning environments: Gymnasium's checker, seeding, the resumable stepper, baselines, the evaluate CLI."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

from ornithopter.envs import ENV_IDS, OrnithopterEnv, OrnithopterVectorEnv, make_policy  # noqa: E402
from ornithopter.envs.evaluation import run_episode  # noqa: E402
from ornithopter.errors import InputError  # noqa: E402
from ornithopter.layout import P_THETA  # noqa: E402


@pytest.mark.parametrize("env_id", list(ENV_IDS))
def test_every_registered_id_passes_the_env_checker(env_id):
    from gymnasium.utils.env_checker import check_env

    env = gym.make(env_id, episode_time=0.2)
    check_env(env.unwrapped, skip_render_check=True)
    obs, info = env.reset(seed=3)
    assert env.observation_space.contains(obs)
    assert env.unwrapped.task == ENV_IDS[env_id]


@pytest.mark.slow   # compiles the torque law's integrator (about 20 s on 2 shared cores)
def test_torque_mode_passes_the_checker_and_zero_torque_stops_the_stroke():
    from gymnasium.utils.env_checker import check_env

    env = OrnithopterEnv("level_flight", action_mode="torque", episode_time=0.4)
    check_env(env, skip_render_check=True)
    assert env.action_space.shape == (env.n,)
    n = env.n
    stroke = env.flight.stroke
    bias, amp = env.flight.reference_params[2 * n], env.flight.reference_params[0]

    def stroke_error(e, action):
        obs, _ = e.reset(seed=0)
        worst = 0.0
        for _ in range(15):
            obs, *_ = e.step(action)
            wing = obs[10:10 + n][stroke]
            worst = max(worst, float(np.abs(wing - (bias + amp * math.sin(e.stroke_phase))).max()))
        return worst

    # with zero joint torques nothing drives the wings: they leave the stroke the joint law tracks
    assert stroke_error(env, np.zeros(n, np.float32)) > 0.2
    assert stroke_error(OrnithopterEnv("level_flight"), np.zeros(4, np.float32)) < 0.05
    with pytest.raises(InputError):
        make_policy("lqr", env)


def test_reset_with_a_seed_repeats_an_episode_bit_for_bit_turbulence_included():
    def episode(seed, steps=15):
        env = gym.make("Ornithopter/AltitudeHold-v0")
        obs, _ = env.reset(seed=seed)
        out = [obs]
        rng = np.random.default_rng(5)
        for _ in range(steps):
            obs, r, *_ = env.step(rng.uniform(-0.3, 0.3, 4).astype(np.float32))
            out.append(obs)
        return np.array(out), env.unwrapped.episode

    a, ep_a = episode(11)
    b, ep_b = episode(11)
    c, ep_c = episode(12)
    assert np.array_equal(a, b)
    assert ep_a["turbulence_seed"] == ep_b["turbulence_seed"] != ep_c["turbulence_seed"]
    assert not np.array_equal(a, c)


def test_the_same_env_reset_again_with_the_seed_repeats_itself():
    env = gym.make("Ornithopter/GustRejection-v0")
    runs = []
    for seed in (4, 9, 4):
        obs, _ = env.reset(seed=seed)
        for _ in range(5):
            obs, *_ = env.step(np.zeros(4, np.float32))
        runs.append(obs)
    assert np.array_equal(runs[0], runs[2]) and not np.array_equal(runs[0], runs[1])


def test_stepper_pieces_agree_with_one_run_and_parameter_writes_take_effect():
    env = OrnithopterEnv("level_flight")
    setup, tr = env.flight.setup, env.flight.trim
    sim = setup.simulator()
    y0 = tr.initial_state(sim)
    res = sim.run(y0, (0.0, 0.5), output_dt=0.05, rtol=1e-11, atol=1e-12, record=False)
    st = sim.stepper(y0, 0.0, rtol=1e-11, atol=1e-12)
    for k in range(1, 11):
        assert st.advance(0.05 * k) == "running"
        assert st.t == pytest.approx(0.05 * k, abs=1e-15)
    assert np.allclose(st.y[:sim.nq + sim.nv], np.r_[res.p[-1], res.v[-1]], atol=1e-7)
    # move the tail-pitch command through the reference's packed parameters: the tail follows
    n = sim.n
    ref = st.parameters("reference")
    j = env.flight.tail_pitch
    ref[2 * n + j] += 0.2
    st.refresh()
    st.advance(1.5)
    assert st.y[P_THETA + j] == pytest.approx(tr.p0[P_THETA + j] + 0.2, abs=0.02)
    with pytest.raises(ValueError):
        st.advance(1.0)


def test_frequency_action_keeps_the_stroke_phase_continuous():
    env = OrnithopterEnv("level_flight")
    env.reset(seed=0)
    f0 = env.scenario.frequency
    a = np.array([0, 0, 0, 1.0], np.float32)   # +0.5 Hz
    phases = [env.stroke_phase]
    for _ in range(3):
        env.step(a)
        phases.append(env.stroke_phase)
    steps = np.diff(np.unwrap(phases))
    assert np.allclose(steps, 2 * math.pi * (f0 + 0.5) * env.dt, rtol=1e-12)
    # the reference the joint law tracks is bias + A sin(ω t + φ₀) with the phase continued
    n = env.n
    ref = env._stepper.parameters("reference")
    k = int(np.flatnonzero(env.flight.stroke)[0])
    t = env._stepper.t
    assert ref[n + k] == pytest.approx(2 * math.pi * (f0 + 0.5), rel=1e-12)
    assert math.sin(ref[n + k] * t + ref[3 * n + k]) == pytest.approx(math.sin(env.stroke_phase), abs=1e-9)


@pytest.mark.slow   # designs the periodic LQR (a few seconds) and flies four 10 s episodes
def test_lqr_expert_holds_level_flight_and_the_open_loop_does_not():
    env = gym.make("Ornithopter/LevelFlight-v0")
    lqr = make_policy("lqr", env)
    for seed in (0, 1, 2):
        rec = run_episode(env, lqr, seed)
        assert rec["success"], rec
        assert rec["reason"] == "time_limit" and rec["length"] == 500
        assert rec["altitude_error_max_m"] < 0.2 and rec["heading_error_max_deg"] < 2.0
    # the trimmed orbit is unstable: holding the trim (zero action) drifts away
    hold = run_episode(env, lambda obs: np.zeros(4, np.float32), 0)
    assert not hold["success"]
    assert hold["altitude_error_max_m"] > 2 * rec["altitude_error_max_m"]


def test_shipped_learned_policy_runs_with_numpy_only():
    code = r"""
import importlib.abc, sys

class Block(importlib.abc.MetaPathFinder):   # any import of PyTorch or SB3 fails
    def find_spec(self, name, path, target=None):
        if name.split(".")[0] in ("torch", "stable_baselines3"):
            raise ImportError(f"{name} is blocked")

sys.meta_path.insert(0, Block())
import numpy as np, gymnasium as gym
import ornithopter.envs as envs
from ornithopter.envs.evaluation import run_episode
env = gym.make("Ornithopter/LevelFlight-v0", episode_time=2.0)
pol = envs.make_policy("learned", env)
lqr = envs.make_policy("lqr", env)
recs = [run_episode(env, pol, s) for s in (0, 1)]
obs, _ = env.reset(seed=0)
diff = float(np.abs(pol(obs) - lqr(obs)).max())
assert "torch" not in sys.modules and "stable_baselines3" not in sys.modules
print(recs[0]["success"], recs[1]["success"], recs[0]["length"], diff, pol.base_name)
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    ok0, ok1, length, diff, base = out.stdout.split()
    assert ok0 == ok1 == "True" and length == "100"
    assert base == "lqr"
    # a residual: not the expert, but within the residual's scale of it (the expert's action is in [-1, 1])
    from ornithopter.envs.policies import SHIPPED_POLICY

    with np.load(SHIPPED_POLICY) as f:
        scale = float(f["residual_scale"])
    assert 0.0 < float(diff) <= scale + 1e-6


def test_a_residual_policy_of_scale_zero_is_the_expert(tmp_path):
    from ornithopter.envs.policies import SHIPPED_POLICY

    env = gym.make("Ornithopter/HeadingHold-v0")
    with np.load(SHIPPED_POLICY) as f:
        data = {k: f[k] for k in f.files}
    data["residual_scale"] = np.array(0.0)
    path = tmp_path / "zero.npz"
    np.savez(path, **data)
    pol, lqr = make_policy(path, env), make_policy("lqr", env)
    obs, _ = env.reset(seed=2)
    for _ in range(5):
        assert np.array_equal(pol(obs), lqr(obs))
        obs, *_ = env.step(pol(obs))
    bad = tmp_path / "bad.npz"
    np.savez(bad, format="something-else")
    with pytest.raises(InputError, match="format"):
        make_policy(bad, env)
    with pytest.raises(InputError, match="no such policy file"):
        make_policy(tmp_path / "missing.npz", env)


def test_vector_env_steps_the_flights_of_the_single_env():
    vec = OrnithopterVectorEnv(3, "gust_rejection", episode_time=0.1, workers=2)
    single = OrnithopterEnv("gust_rejection", episode_time=0.1)
    obs, infos = vec.reset(seed=20)
    assert obs.shape == (3, single.n_obs) and vec.action_space.shape == (3, 4)
    for i in range(3):
        o, _ = single.reset(seed=20 + i)
        assert np.array_equal(obs[i], o)
    a = np.full((3, 4), 0.1, np.float32)
    for k in range(5):
        obs, rew, term, trunc, infos = vec.step(a)
    assert trunc.all() and not term.any()           # 0.1 s = 5 steps at 50 Hz
    obs, rew, term, trunc, _ = vec.step(a)          # next-step autoreset: fresh episodes, reward 0
    assert (rew == 0).all() and not trunc.any()
    vec.close()


def test_vector_env_threads_step_each_flight_bit_for_bit_as_its_own_env():
    # two threads (the calling one and a worker), three flights: each flight as a single env of its seed
    vec = OrnithopterVectorEnv(3, "altitude_hold", episode_time=0.3, workers=2)
    singles = [OrnithopterEnv("altitude_hold", episode_time=0.3) for _ in range(3)]
    obs, infos = vec.reset(seed=[7, 8, 9])
    for i, e in enumerate(singles):
        o, info = e.reset(seed=7 + i)
        assert np.array_equal(obs[i], o) and infos["altitude_error"][i] == info["altitude_error"]
    rng = np.random.default_rng(0)
    for _ in range(4):
        a = rng.uniform(-0.4, 0.4, (3, 4)).astype(np.float32)
        obs, rew, term, trunc, infos = vec.step(a)
        for i, e in enumerate(singles):
            o, r, te, tr, info = e.step(a[i])
            assert np.array_equal(obs[i], o) and rew[i] == r and (term[i], trunc[i]) == (te, tr)
            for key in ("t", "altitude_error", "heading_error", "airspeed_error", "reason"):
                assert infos[key][i] == info[key] and infos["_" + key][i]
    assert infos["t"].dtype == float and infos["reason"].dtype == object
    workers = list(vec._threads)
    vec.close()
    assert workers and not any(w._thread.is_alive() for w in workers)


def test_step_observation_reward_and_info_follow_the_flight_state():
    from ornithopter.envs.core import ACTION_SCALE, REWARD_TERMS
    from ornithopter.layout import P_ETA, P_Z, V_THETA
    from ornithopter.rotations import euler_from_quat

    env = OrnithopterEnv("heading_hold")
    env.reset(seed=5)
    n, nq = env.n, env.nq
    for _ in range(59):                                       # past t = 1 s: the heading command ramps
        env.step(np.zeros(4, np.float32))
    a = np.array([0.3, -1.7, 0.2, -0.4], np.float32)       # the second entry is clipped to -1
    obs, r, term, trunc, info = env.step(a)
    assert not (term or trunc)
    y, t = np.array(env._stepper.y), env._stepper.t
    psi, theta, phi = euler_from_quat(y[P_ETA:P_ETA + 4])
    h_c, psi_c = env.commands(t, y[0], y[1])
    assert psi_c != 0.0
    e_psi = (psi - psi_c + math.pi) % (2 * math.pi) - math.pi
    e_h = -y[P_Z] - h_c
    e_u = y[nq] - env.flight.mean_airspeed
    expect = np.r_[y[nq:nq + 6], phi, theta, e_psi, e_h, y[P_THETA:P_THETA + n], y[nq + V_THETA:nq + V_THETA + n],
                   math.sin(env.stroke_phase), math.cos(env.stroke_phase), e_u]
    assert obs.dtype == np.float32 and obs.shape == (13 + 2 * n,)
    assert np.allclose(obs, expect.astype(np.float32), rtol=1e-6, atol=1e-6)
    assert info["t"] == pytest.approx(60 * env.dt, abs=1e-12)
    assert (info["altitude_error"], info["heading_error"]) == pytest.approx((e_h, e_psi), abs=1e-12)
    clipped = np.clip(a.astype(float), -1, 1)
    pen = [w * min(1.0, e * e / (sc * sc)) for (w, sc), e in
           zip((REWARD_TERMS[k] for k in ("altitude", "heading", "airspeed")), (e_h, e_psi, e_u))]
    w, sc = REWARD_TERMS["action"]
    assert r == pytest.approx(1.0 - sum(pen) - w * min(1.0, float(clipped @ clipped) / 4 / sc ** 2), abs=1e-12)
    # the action is on the joint reference: tail biases and the stroke's amplitude, as offsets from the trim
    ref, base = env._stepper.parameters("reference"), env.flight.reference_params
    tp, tr = env.flight.tail_pitch, env.flight.tail_roll
    assert ref[2 * n + tp] - base[2 * n + tp] == pytest.approx(clipped[0] * ACTION_SCALE[0], abs=1e-15)
    assert ref[2 * n + tr] - base[2 * n + tr] == pytest.approx(-ACTION_SCALE[1], abs=1e-15)
    k = int(np.flatnonzero(env.flight.stroke)[0])
    assert ref[k] - base[k] == pytest.approx(clipped[2] * ACTION_SCALE[2], abs=1e-15)


def test_stepper_stops_at_an_envelope_event_and_stays_stopped():
    from ornithopter.rotations import euler_from_quat
    from ornithopter.layout import P_ETA
    from ornithopter.sim import Envelope
    from ornithopter.sim.stepper import STATUS_NAMES

    env = OrnithopterEnv("level_flight")
    sim = env.flight.setup.simulator()
    y0 = env.flight.trim.initial_state(sim)
    # a pitch limit halfway between the start's |Θ| and the largest of the first stroke period
    period = 1.0 / env.scenario.frequency
    pitch = np.abs(sim.run(y0, (0.0, period), output_dt=period / 64, rtol=1e-8, atol=1e-10,
                           record=False).euler[:, 1])
    assert pitch.max() > pitch[0] + 1e-3
    limit = 0.5 * (pitch[0] + pitch.max())
    st = sim.stepper(y0, 0.0, rtol=1e-8, atol=1e-10, envelope=Envelope(max_pitch=limit))
    t_end = 0.0
    for k in range(1, 60):
        t_end = 0.02 * k
        code = st.advance_code(t_end)
        if code > 1:
            break
    assert STATUS_NAMES[code] == "left_envelope_pitch" == st.status
    # the state is the one at the event: |Θ| on the limit, before the piece's end
    assert st.t < t_end
    assert abs(euler_from_quat(np.array(st.y[P_ETA:P_ETA + 4]))[1]) == pytest.approx(limit, abs=1e-6)
    y_stop, t_stop = np.array(st.y), st.t
    assert st.advance(t_end + 1.0) == "left_envelope_pitch" and st.t == t_stop and np.array_equal(st.y, y_stop)
    T, Y = st.samples
    assert T[-1] == t_stop and np.array_equal(Y[-1], y_stop)


def test_make_policy_rejects_unknown_names():
    env = gym.make("Ornithopter/LevelFlight-v0")
    with pytest.raises(InputError):
        make_policy(42, env)
    with pytest.raises(InputError):
        OrnithopterEnv("aerobatics")


def test_pid_baseline_flies_level_flight():
    env = gym.make("Ornithopter/LevelFlight-v0", episode_time=4.0)
    pid = make_policy("pid", env)
    rec = run_episode(env, pid, 1)
    assert rec["reason"] == "time_limit"
    assert rec["altitude_error_max_m"] < 2.0 and rec["heading_error_max_deg"] < 10.0
    # the tuning knobs scale the gains' groups, the integral terms with them
    from ornithopter.envs.policies import PIDPolicy

    tuned = PIDPolicy(env, inner=2.0, altitude=3.0, heading=0.5, integral_time=0.5, scheduled=True)
    assert np.array_equal(tuned.K[:, :-2], 2.0 * pid.K[:, :-2])
    assert np.allclose(tuned.K[:, -2:], pid.K[:, -2:] * [0.5, 3.0], rtol=1e-15, atol=0)
    assert np.allclose(tuned.Ki[:, -2:], tuned.K[:, -2:] / 0.5, rtol=1e-15) and not tuned.Ki[:, :-2].any()


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "ornithopter.cli", "evaluate", *args], capture_output=True, text=True,
                          timeout=900)


@pytest.mark.slow   # a command-line run in its own process: trim, compile, two episodes, figures, flight.html
def test_evaluate_cli_writes_the_contract(tmp_path):
    out = tmp_path / "ev"
    r = _cli("--env", "Ornithopter/LevelFlight-v0", "--policy", "lqr", "--episodes", "2", "--seed", "5",
             "--output", str(out), "--quiet")
    assert r.returncode == 0, r.stderr[-2000:]
    doc = json.loads((out / "evaluation.json").read_text())
    assert [e["seed"] for e in doc["episodes"]] == [5, 6]
    for e in doc["episodes"]:
        for key in ("return", "length", "reason", "altitude_error_rms_m", "altitude_error_max_m",
                    "heading_error_rms_deg", "heading_error_max_deg"):
            assert key in e
        assert e["altitude_error_rms_m"] <= e["altitude_error_max_m"]
    agg = doc["aggregate"]
    assert agg["success_rate"] == 1.0 and agg["episodes"] == 2
    lo, hi = agg["success_rate_ci95"]
    assert 0 < lo < 1.0 <= hi + 1e-12
    rlo, rhi = agg["mean_return_ci95"]
    assert rlo <= agg["mean_return"] <= rhi
    csv = (out / "episodes.csv").read_text().splitlines()
    assert len(csv) == 3 and csv[0].startswith("episode,seed,return")
    for name in ("return_distribution.png", "tracking_errors.png", "episode_flight.png", "flight.html",
                 "manifest.json"):
        assert (out / name).is_file(), name


@pytest.mark.parametrize("args, field", [
    (("--env", "Ornithopter/Nope-v0", "--policy", "lqr", "--episodes", "1"), "--env"),
    (("--env", "Ornithopter/LevelFlight-v0", "--policy", "missing.npz", "--episodes", "1"), "--policy"),
    (("--env", "Ornithopter/LevelFlight-v0", "--policy", "lqr", "--episodes", "0"), "--episodes"),
])
def test_evaluate_cli_refuses_bad_input_in_one_line_before_work(tmp_path, capsys, args, field):
    from ornithopter.cli import main

    out = tmp_path / "never"
    assert main(["evaluate", *args, "--output", str(out)]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and field in lines[0]
    assert not out.exists()
