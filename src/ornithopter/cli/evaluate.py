"""``ornithopter evaluate``: a policy's episodes in a learning environment, with tracking errors and success rate."""

from __future__ import annotations

import argparse
import csv
import io
import sys
from pathlib import Path

import numpy as np

from .._files import atomic_write_text
from ._common import bounded

#: This module's face is its command (``ornithopter --help``); it exports no Python API.
__all__: list[str] = []

#: Figures written, by file stem.
FIGURES = ("return_distribution", "tracking_errors", "episode_flight")


def register(sub) -> None:
    p = sub.add_parser(
        "evaluate", help="evaluate a policy (lqr, pid or a policy file) in an Ornithopter/... environment",
        description="Fly N episodes of a policy in a registered learning environment (seeds S, S+1, ...) and write "
                    "evaluation.json (per episode: return, length, termination reason, altitude and heading error "
                    "RMS and max, success; aggregate: mean return and success rate with 95%% confidence intervals), "
                    "episodes.csv, figures (return distribution, tracking errors, one episode's flight) and "
                    "flight.html (the 3-D view of the first episode). An episode succeeds when it reaches its time "
                    "limit within 0.5 m of its altitude command and 10 deg of its heading command throughout. "
                    "Needs the 'rl' extra (gymnasium). Exit status: 0 done, 2 bad input.")
    p.add_argument("--env", required=True, metavar="ID", help="environment id, e.g. Ornithopter/LevelFlight-v0")
    p.add_argument("--policy", required=True, metavar="lqr|pid|learned|FILE",
                   help="lqr (periodic-LQR expert), pid, learned (the shipped policy) or a policy .npz file")
    p.add_argument("--episodes", type=bounded(1, 1_000_000, integer=True), required=True, metavar="N",
                   help="number of episodes (>= 1)")
    p.add_argument("--seed", type=bounded(0, 2 ** 31 - 1, integer=True), default=0, metavar="S",
                   help="seed of the first episode (default 0)")
    p.add_argument("--output", metavar="DIR", default="out/evaluate", help="output folder (default: out/evaluate)")
    p.add_argument("--no-figures", action="store_true", help="write data only (no figures, no flight.html)")
    p.add_argument("--quiet", action="store_true", help="no progress or report")
    p.set_defaults(func=run)


def _check_inputs(args):
    """Every check that needs no flight: the id, the policy name or file, the output folder."""
    from ..errors import InputError

    try:
        import gymnasium  # noqa: F401
    except ImportError:
        raise InputError("--env", args.env, "the learning environments need Gymnasium: pip install "
                         "'ornithopter[rl]'") from None
    from ..envs import ENV_IDS

    if args.env not in ENV_IDS:
        raise InputError("--env", args.env, f"unknown environment id (registered: {', '.join(ENV_IDS)})")
    if args.policy not in ("lqr", "pid", "learned"):
        path = Path(args.policy)
        if not path.is_file():
            raise InputError("--policy", args.policy, "is neither lqr, pid, learned nor an existing policy file")
        try:
            with np.load(path, allow_pickle=False) as f:
                fmt = str(f["format"]) if "format" in f.files else ""
        except (OSError, ValueError) as exc:
            raise InputError("--policy", args.policy, f"cannot be read as a policy .npz file ({exc})") from None
        from ..envs.policies import POLICY_FORMAT

        if fmt != POLICY_FORMAT:
            raise InputError("--policy", args.policy, f"is not a policy file (format {fmt!r}, expected "
                             f"{POLICY_FORMAT!r})")
    from ..results import prepare_output

    return prepare_output(args.output)


def _csv_text(records) -> str:
    keys = list(records[0])
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(keys)
    for r in records:
        w.writerow([f"{r[k]:.10g}" if isinstance(r[k], float) else r[k] for k in keys])
    return buf.getvalue()


def _figures(doc, trace, folder: Path) -> dict:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..plots import save_figure

    eps = doc["episodes"]
    title = f"{doc['env_id']}, policy {doc['policy']}"
    paths = {}
    fig, ax = plt.subplots(figsize=(6, 4), constrained_layout=True)
    returns = [e["return"] for e in eps]
    ax.hist(returns, bins=min(30, max(5, len(returns) // 3)), color="C0", alpha=0.8)
    agg = doc["aggregate"]
    ax.axvline(agg["mean_return"], color="k", lw=1.5, label=f"mean {agg['mean_return']:.1f}")
    ax.axvspan(*agg["mean_return_ci95"], color="k", alpha=0.15, label="95 % interval of the mean")
    ax.set_xlabel("episode return")
    ax.set_ylabel("episodes")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=8)
    save_figure(fig, folder / "return_distribution.png")
    plt.close(fig)
    paths["return_distribution"] = folder / "return_distribution.png"

    fig, axes = plt.subplots(1, 2, figsize=(9, 4), constrained_layout=True)
    for ax, key, unit, bound in ((axes[0], "altitude_error", "m", 0.5), (axes[1], "heading_error", "deg", 10.0)):
        rms = [e[f"{key}_rms_{unit}"] for e in eps]
        mx = [e[f"{key}_max_{unit}"] for e in eps]
        ax.scatter(rms, mx, s=12, c=["C2" if e["success"] else "C3" for e in eps])
        ax.axhline(bound, color="k", ls="--", lw=1, label=f"success bound {bound:g} {unit}")
        ax.set_xlabel(f"{key.replace('_', ' ')} RMS [{unit}]")
        ax.set_ylabel(f"{key.replace('_', ' ')} max [{unit}]")
        ax.legend(fontsize=8)
    fig.suptitle(f"{title}: per episode (green: success)", fontsize=9)
    save_figure(fig, folder / "tracking_errors.png")
    plt.close(fig)
    paths["tracking_errors"] = folder / "tracking_errors.png"

    fig, axes = plt.subplots(3, 1, figsize=(7, 6), sharex=True, constrained_layout=True)
    t = trace["t"]
    axes[0].plot(t, trace["altitude_error"], color="C0")
    axes[0].axhspan(-0.5, 0.5, color="C2", alpha=0.12)
    axes[0].set_ylabel("h − h_c [m]")
    axes[1].plot(t, np.degrees(trace["heading_error"]), color="C1")
    axes[1].axhspan(-10, 10, color="C2", alpha=0.12)
    axes[1].set_ylabel("Ψ − Ψ_c [deg]")
    axes[2].plot(t, trace["reward"], color="C4")
    axes[2].set_ylabel("reward")
    axes[2].set_xlabel("t [s]")
    axes[0].set_title(f"{title}: episode 0 (seed {eps[0]['seed']})", fontsize=9)
    save_figure(fig, folder / "episode_flight.png")
    plt.close(fig)
    paths["episode_flight"] = folder / "episode_flight.png"
    return paths


def run(args: argparse.Namespace) -> int:
    from ..results import result_set, to_json

    folder = _check_inputs(args)
    import gymnasium as gym

    from ..envs import evaluate_policy, make_policy
    from ..envs.evaluation import run_episode

    env = gym.make(args.env)
    policy = make_policy(args.policy, env)

    def progress(rec):
        if not args.quiet:
            print(f"episode {rec['episode']:4d} (seed {rec['seed']}): return {rec['return']:8.2f}, "
                  f"{rec['length']} steps, {rec['reason']}, {'success' if rec['success'] else 'no success'}",
                  file=sys.stderr, flush=True)

    ev = evaluate_policy(env, policy, args.episodes, seed=args.seed, progress=progress)
    doc = {
        "env_id": args.env,
        "policy": args.policy,
        "seed": args.seed,
        "control_rate_hz": 1.0 / env.unwrapped.dt,
        "episode_time_s": env.unwrapped.episode_time,
        "success_criterion": ev["success_criterion"],
        "episodes": ev["episodes"],
        "aggregate": ev["aggregate"],
        "wall_time_s": ev["wall_time_s"],
    }
    with result_set(folder, "evaluate", inputs={"env": args.env, "policy": args.policy}) as stage:
        atomic_write_text(stage / "evaluation.json", to_json(doc, indent=2) + "\n")
        atomic_write_text(stage / "episodes.csv", _csv_text(ev["episodes"]))
        if not args.no_figures:
            rec_env = gym.make(args.env, record=True)
            rec_policy = make_policy(args.policy, rec_env)
            first = run_episode(rec_env, rec_policy, args.seed, trace=True)
            _figures(doc, first["trace"], stage)
            base = rec_env.unwrapped
            result = base.episode_result()
            from ..viewer import save_html

            setup = base.flight.setup
            dataset = result.to_xarray(vehicle=setup.vehicle, scenario=base.scenario)
            save_html(stage / "flight.html", dataset, setup.vehicle)
    if not args.quiet:
        a = ev["aggregate"]
        lo, hi = a["success_rate_ci95"]
        print(f"{args.env}, policy {args.policy}: {a['episodes']} episodes, mean return {a['mean_return']:.2f} "
              f"(95% CI {a['mean_return_ci95'][0]:.2f}..{a['mean_return_ci95'][1]:.2f}), success rate "
              f"{a['success_rate']:.2f} ({lo:.2f}..{hi:.2f}); wrote evaluation.json, episodes.csv"
              + ("" if args.no_figures else ", figures and flight.html") + f" to {folder}/")
    return 0
