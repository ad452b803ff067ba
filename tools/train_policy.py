"""Train the shipped learned policy: PPO (Stable-Baselines3) as a residual on the periodic-LQR expert.

    pip install "ornithopter[rl-train]"          # gymnasium, stable-baselines3, torch
    python tools/train_policy.py --minutes 25 --output src/ornithopter/envs/data/residual_ppo.npz

The action the environment receives is ``clip(lqr(obs) + scale · clip(π(obs), −1, 1), −1, 1)``
(``scale`` = ``--residual-scale``); π is a tanh MLP trained by PPO on several tasks at once
(one environment per task in a ``DummyVecEnv``), observations normalised by SB3's
``VecNormalize`` (its running mean and variance are exported). Training stops after
``--timesteps`` or ``--minutes`` of wall time, whichever comes first. The network's mean action
(deterministic) is exported to ``.npz`` with the normalisation, the base policy's name and the
residual scale, so :func:`ornithopter.envs.make_policy` runs it with NumPy alone; next to it,
``<output stem>.training.json`` records the configuration, seeds, the learning curve
(episode returns against steps) and the wall time.

PyTorch is set to one thread.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import numpy as np

TASK_IDS = ("Ornithopter/AltitudeHold-v0", "Ornithopter/HeadingHold-v0", "Ornithopter/GustRejection-v0",
            "Ornithopter/Waypoints-v0")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--output", default="src/ornithopter/envs/data/residual_ppo.npz")
    ap.add_argument("--timesteps", type=int, default=2_000_000)
    ap.add_argument("--minutes", type=float, default=25.0, help="wall-time budget")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--residual-scale", type=float, default=0.2)
    ap.add_argument("--envs", nargs="+", default=list(TASK_IDS))
    ap.add_argument("--n-steps", type=int, default=512)
    args = ap.parse_args(argv)

    import gymnasium as gym
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    import ornithopter.envs as envs
    from ornithopter.envs.policies import POLICY_FORMAT

    torch.set_num_threads(1)
    scale = float(args.residual_scale)

    class Residual(gym.ActionWrapper):
        """The environment seen by PPO: its action corrects the LQR expert's."""

        def __init__(self, env):
            super().__init__(env)
            self.expert = envs.make_policy("lqr", env)
            self._obs = None

        def reset(self, **kwargs):
            obs, info = self.env.reset(**kwargs)
            self._obs = obs
            return obs, info

        def step(self, action):
            obs, r, term, trunc, info = self.env.step(self.action(action))
            self._obs = obs
            return obs, r, term, trunc, info

        def action(self, action):
            base = self.expert(self._obs)
            return np.clip(base + scale * np.clip(action, -1.0, 1.0), -1.0, 1.0).astype(np.float32)

    def make(i, env_id):
        def thunk():
            env = Monitor(Residual(gym.make(env_id)))
            env.reset(seed=args.seed * 1000 + i)
            env.action_space.seed(args.seed * 1000 + i)
            return env
        return thunk

    venv = VecNormalize(DummyVecEnv([make(i, e) for i, e in enumerate(args.envs)]), norm_obs=True,
                        norm_reward=True, clip_obs=10.0, gamma=0.99)
    config = dict(policy="MlpPolicy", n_steps=args.n_steps, batch_size=256, n_epochs=10, learning_rate=3e-4,
                  gamma=0.99, gae_lambda=0.95, clip_range=0.2, ent_coef=0.0, vf_coef=0.5, max_grad_norm=0.5,
                  policy_kwargs=dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), activation_fn="tanh",
                                     log_std_init=-1.0))
    kwargs = dict(config)
    kwargs["policy_kwargs"] = dict(config["policy_kwargs"], activation_fn=torch.nn.Tanh)
    model = PPO(env=venv, seed=args.seed, verbose=0, device="cpu", **kwargs)

    curve = []
    wall0 = time.perf_counter()
    budget = 60.0 * args.minutes

    class Log(BaseCallback):
        def _on_step(self) -> bool:
            for info in self.locals.get("infos", []):
                ep = info.get("episode")
                if ep is not None:
                    curve.append({"timesteps": int(self.num_timesteps), "return": float(ep["r"]),
                                  "length": int(ep["l"]), "wall_s": round(time.perf_counter() - wall0, 2)})
            return time.perf_counter() - wall0 < budget

        def _on_rollout_end(self) -> None:
            recent = [c["return"] for c in curve[-20:]]
            if recent:
                print(f"{self.num_timesteps:8d} steps  {time.perf_counter() - wall0:7.1f} s  "
                      f"mean return (last {len(recent)}) {np.mean(recent):8.2f}", flush=True)

    model.learn(total_timesteps=args.timesteps, callback=Log())
    wall = time.perf_counter() - wall0

    # export: the actor's layers (mlp_extractor.policy_net, then action_net) and the observation statistics
    pol = model.policy
    layers = [m for m in pol.mlp_extractor.policy_net if isinstance(m, torch.nn.Linear)] + [pol.action_net]
    out = Path(args.output)
    out.parent.mkdir(parents=True, exist_ok=True)
    arrays = {}
    for k, lin in enumerate(layers):
        arrays[f"W{k}"] = lin.weight.detach().cpu().numpy().astype(np.float64)
        arrays[f"b{k}"] = lin.bias.detach().cpu().numpy().astype(np.float64)
    rms = venv.obs_rms
    np.savez(out, format=POLICY_FORMAT, n_layers=len(layers), activation="tanh", base="lqr",
             residual_scale=scale, obs_mean=rms.mean.astype(np.float64), obs_var=rms.var.astype(np.float64),
             obs_epsilon=float(venv.epsilon), clip_obs=float(venv.clip_obs), env_id=",".join(args.envs),
             algorithm="PPO (stable-baselines3), residual on the periodic-LQR expert",
             trained=time.strftime("%Y-%m-%d", time.gmtime()), **arrays)
    import stable_baselines3

    record = {
        "policy_file": out.name,
        "algorithm": "PPO",
        "residual_on": "lqr",
        "residual_scale": scale,
        "environments": list(args.envs),
        "seed": args.seed,
        "environment_seeds": [args.seed * 1000 + i for i in range(len(args.envs))],
        "config": config,
        "vec_normalize": {"norm_obs": True, "norm_reward": True, "clip_obs": 10.0},
        "timesteps": int(model.num_timesteps),
        "wall_time_s": round(wall, 1),
        "budget_minutes": args.minutes,
        "torch_threads": torch.get_num_threads(),
        "versions": {"stable_baselines3": stable_baselines3.__version__, "torch": torch.__version__,
                     "gymnasium": gym.__version__, "python": platform.python_version()},
        "machine": {"platform": platform.platform(), "processor": platform.processor() or platform.machine()},
        "learning_curve": curve,
    }
    rec_path = out.with_name(out.stem + ".training.json")
    rec_path.write_text(json.dumps(record, indent=1) + "\n")
    print(f"trained {model.num_timesteps} steps in {wall:.0f} s; wrote {out} and {rec_path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
