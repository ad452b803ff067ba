"""The evaluation table of docs/learning.md: every registered environment × the LQR, PID and learned policies.

    python tools/evaluate_baselines.py --seeds 100 --output docs/data/baselines.json

Each (environment, policy) pair flies the episodes of seeds 0 … N−1
(:func:`ornithopter.envs.evaluate_policy`); the JSON holds the aggregates, and ``--markdown``
prints the table docs/learning.md shows. ``--policies`` and ``--envs`` pick a subset; results
already in the output file for other pairs are kept, so the table can be filled in pieces.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path


def table(doc) -> str:
    """The Markdown table of a results document."""
    lines = ["| environment | policy | episodes | success rate (95 % CI) | mean return (95 % CI) | "
             "altitude error RMS [m] | heading error RMS [deg] | terminated early |",
             "|---|---|---|---|---|---|---|---|"]
    for key in sorted(doc["results"], key=lambda k: (doc["results"][k]["env_id"], doc["results"][k]["order"])):
        r = doc["results"][key]
        a = r["aggregate"]
        lo, hi = a["success_rate_ci95"]
        rlo, rhi = a["mean_return_ci95"]
        early = a["episodes"] - a["reasons"].get("time_limit", 0)
        lines.append(f"| `{r['env_id'].split('/')[1]}` | {r['policy']} | {a['episodes']} | "
                     f"{a['success_rate']:.2f} ({lo:.2f}–{hi:.2f}) | {a['mean_return']:.1f} ({rlo:.1f}–{rhi:.1f}) | "
                     f"{a['mean_altitude_error_rms_m']:.3f} | {a['mean_heading_error_rms_deg']:.2f} | {early} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    import gymnasium as gym

    from ornithopter.envs import ENV_IDS, evaluate_policy, make_policy

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, default=100)
    ap.add_argument("--envs", nargs="+", default=list(ENV_IDS))
    ap.add_argument("--policies", nargs="+", default=["lqr", "pid", "learned"])
    ap.add_argument("--output", default="docs/data/baselines.json")
    ap.add_argument("--markdown", action="store_true", help="print the table of the output file and stop")
    ap.add_argument("--merge", nargs="+", default=[], metavar="FILE",
                    help="add the results of other output files (pieces run in parallel) and stop")
    args = ap.parse_args(argv)
    out = Path(args.output)
    doc = json.loads(out.read_text()) if out.exists() else {"results": {}}
    if args.merge:
        for other in args.merge:
            piece = json.loads(Path(other).read_text())
            doc["results"].update(piece["results"])
            doc.setdefault("machine", piece.get("machine"))
        out.write_text(json.dumps(doc, indent=1) + "\n")
        print(table(doc))
        return 0
    if args.markdown:
        print(table(doc))
        return 0
    order = {"lqr": 0, "pid": 1, "learned": 2}
    for env_id in args.envs:
        env = gym.make(env_id)
        for name in args.policies:
            t0 = time.perf_counter()
            ev = evaluate_policy(env, make_policy(name, env), args.seeds, seed=0)
            a = ev["aggregate"]
            doc["results"][f"{env_id}|{name}"] = {"env_id": env_id, "policy": name, "order": order.get(name, 9),
                                                 "seeds": [0, args.seeds - 1], "aggregate": a,
                                                 "wall_time_s": round(time.perf_counter() - t0, 1)}
            doc["machine"] = {"platform": platform.platform(), "python": platform.python_version(),
                              "date": time.strftime("%Y-%m-%d", time.gmtime())}
            out.parent.mkdir(parents=True, exist_ok=True)
            out.write_text(json.dumps(doc, indent=1) + "\n")
            print(f"{env_id} {name}: success {a['success_rate']:.2f}, return {a['mean_return']:.1f} "
                  f"({time.perf_counter() - t0:.0f} s)", flush=True)
    print(table(doc))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
