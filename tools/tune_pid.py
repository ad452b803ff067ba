"""A random search over the PID baseline's knobs, and a check of its best settings on other seeds and tasks.

    python tools/tune_pid.py --ranges wide --configs 40 --seed 1 --output pid_wide.json
    python tools/tune_pid.py --ranges focused --configs 40 --seed 2 --output pid_focused.json

Each configuration draws whether the errors are taken from the orbit at the stroke phase
(``scheduled``) of :class:`ornithopter.envs.policies.PIDPolicy`, then, log-uniformly in the
ranges of :data:`RANGES`, its integral time and the scales of the cycle-averaged LQR gains
(``inner``, ``altitude``, ``heading``), and flies ``--tune-seeds`` episodes of
``--tune-env``. The configurations are ranked by success rate, then mean return; the best
``--check`` are flown again on ``--check-seeds`` of the tuning task (seeds it was not tuned on)
and on ``--check-envs``. The JSON holds every configuration's scores. docs/learning.md
("Baselines") reports the search of 2026-12-20.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

#: Log-uniform ranges of the knobs: a wide first search, and one focused on where its best lay.
RANGES = {
    "wide": {"integral_time": (0.5, 20.0), "inner": (0.25, 4.0), "altitude": (0.5, 10.0), "heading": (0.5, 4.0)},
    "focused": {"integral_time": (0.25, 2.5), "inner": (1.5, 8.0), "altitude": (3.0, 25.0), "heading": (0.5, 4.0)},
}


def _score(env, params, seeds):
    from ornithopter.envs.evaluation import run_episode
    from ornithopter.envs.policies import PIDPolicy

    policy = PIDPolicy(env, **params)
    recs = [run_episode(env, policy, s) for s in seeds]
    return {"success_rate": float(np.mean([r["success"] for r in recs])),
            "time_limit_rate": float(np.mean([r["reason"] == "time_limit" for r in recs])),
            "mean_return": float(np.mean([r["return"] for r in recs])),
            "mean_altitude_error_max_m": float(np.mean([r["altitude_error_max_m"] for r in recs])),
            "mean_heading_error_max_deg": float(np.mean([r["heading_error_max_deg"] for r in recs]))}


def main(argv=None) -> int:
    import gymnasium as gym

    import ornithopter.envs  # noqa: F401  (registers the ids)

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--configs", type=int, default=40)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--ranges", choices=sorted(RANGES), default="wide")
    ap.add_argument("--tune-env", default="Ornithopter/LevelFlight-v0")
    ap.add_argument("--tune-seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--check", type=int, default=2)
    ap.add_argument("--check-seeds", type=int, nargs="+", default=[10, 11, 12, 13, 14, 15])
    ap.add_argument("--check-envs", nargs="+", default=["Ornithopter/AltitudeHold-v0", "Ornithopter/HeadingHold-v0"])
    ap.add_argument("--output", default="docs/data/pid_search.json")
    args = ap.parse_args(argv)
    rng = np.random.default_rng(args.seed)

    def loguniform(lo, hi):
        return float(np.exp(rng.uniform(np.log(lo), np.log(hi))))

    env = gym.make(args.tune_env)
    rows = []
    t0 = time.perf_counter()
    for _ in range(args.configs):
        params = {"scheduled": bool(rng.integers(0, 2))}
        for key in ("integral_time", "inner", "altitude", "heading"):   # in this order
            params[key] = loguniform(*RANGES[args.ranges][key])
        rows.append({"params": params, "tune": _score(env, params, args.tune_seeds)})
        print(json.dumps(rows[-1]), flush=True)
    rows.sort(key=lambda r: (-r["tune"]["success_rate"], -r["tune"]["mean_return"]))
    for row in rows[:args.check]:
        row["check"] = {args.tune_env: _score(env, row["params"], args.check_seeds)}
        for env_id in args.check_envs:
            row["check"][env_id] = _score(gym.make(env_id), row["params"], args.tune_seeds)
        print(json.dumps(row), flush=True)
    doc = {"ranges": RANGES[args.ranges], "tune_env": args.tune_env, "tune_seeds": args.tune_seeds, "check_seeds": args.check_seeds,
           "check_envs": args.check_envs, "search_seed": args.seed, "configs": rows,
           "wall_time_s": round(time.perf_counter() - t0, 1), "date": time.strftime("%Y-%m-%d", time.gmtime())}
    out = Path(args.output)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(doc, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
