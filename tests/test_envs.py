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


def test_make_policy_rejects_unknown_names():
    env = gym.make("Ornithopter/LevelFlight-v0")
    with pytest.raises(InputError):
        make_policy(42, env)
    with pytest.raises(InputError):
        OrnithopterEnv("aerobatics")


def test_pid_baseline_flies_level_flight():
    env = gym.make("Ornithopter/LevelFlight-v0", episode_time=4.0)
    rec = run_episode(env, make_policy("pid", env), 1)
    assert rec["reason"] == "time_limit"
    assert rec["altitude_error_max_m"] < 2.0 and rec["heading_error_max_deg"] < 10.0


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
