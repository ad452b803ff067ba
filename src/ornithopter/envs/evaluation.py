"""Episodes of a policy in an environment, their tracking errors, and aggregates with confidence intervals.

An episode **succeeds** when it runs to its time limit with the altitude within
:data:`SUCCESS_ALTITUDE_M` of its command and the heading within :data:`SUCCESS_HEADING_DEG`
of its command at every control step. Aggregates give 95 % intervals: Student's t for
means, Wilson's score interval for the success rate.
"""

from __future__ import annotations

import time as _time

import numpy as np

__all__ = ["evaluate_policy", "run_episode"]

#: Success bounds on |h − h_c| [m] and |Ψ − Ψ_c| [deg], held over the whole episode.
SUCCESS_ALTITUDE_M = 0.5
SUCCESS_HEADING_DEG = 10.0

#: Keys of one episode's record (:func:`run_episode`), in the episode CSV's column order.
EPISODE_KEYS = ("episode", "seed", "return", "length", "duration_s", "reason", "terminated", "success",
                "altitude_error_rms_m", "altitude_error_max_m", "heading_error_rms_deg", "heading_error_max_deg",
                "airspeed_error_rms_m_s")


def run_episode(env, policy, seed: int, *, episode: int = 0, trace: bool = False) -> dict:
    """Fly one episode of ``policy`` in ``env`` from ``reset(seed=seed)``.

    Parameters
    ----------
    env : gymnasium.Env
        An ornithopter environment.
    policy : callable
        ``policy(obs) -> action``; its ``reset()`` is called first when it has one.
    seed : int
    episode : int
        The episode's number (recorded).
    trace : bool
        Also return the per-step time, errors and rewards (key ``trace``).

    Returns
    -------
    dict
        :data:`EPISODE_KEYS`, and ``trace`` (dict of (m,) arrays ``t``, ``altitude_error``,
        ``heading_error``, ``reward``) when asked.
    """
    if hasattr(policy, "reset"):
        policy.reset()
    obs, info = env.reset(seed=int(seed))
    ts, eh, epsi, eu, rewards = [], [], [], [], []
    total = 0.0
    steps = 0
    while True:
        obs, r, terminated, truncated, info = env.step(policy(obs))
        steps += 1
        total += r
        ts.append(info["t"])
        eh.append(info["altitude_error"])
        epsi.append(info["heading_error"])
        eu.append(info["airspeed_error"])
        rewards.append(r)
        if terminated or truncated:
            break
    eh_a = np.abs(np.array(eh))
    ep_a = np.degrees(np.abs(np.array(epsi)))
    eu_a = np.array(eu)
    ok = bool(truncated and not terminated and eh_a.max() <= SUCCESS_ALTITUDE_M and ep_a.max() <= SUCCESS_HEADING_DEG)
    out = {
        "episode": int(episode), "seed": int(seed), "return": float(total), "length": int(steps),
        "duration_s": float(ts[-1]), "reason": str(info["reason"]), "terminated": bool(terminated),
        "success": ok,
        "altitude_error_rms_m": float(np.sqrt(np.mean(eh_a ** 2))), "altitude_error_max_m": float(eh_a.max()),
        "heading_error_rms_deg": float(np.sqrt(np.mean(ep_a ** 2))), "heading_error_max_deg": float(ep_a.max()),
        "airspeed_error_rms_m_s": float(np.sqrt(np.mean(eu_a ** 2))),
    }
    if trace:
        out["trace"] = {"t": np.array(ts), "altitude_error": np.array(eh), "heading_error": np.array(epsi),
                        "reward": np.array(rewards)}
    return out


def _mean_ci(x, level=0.95):
    from scipy import stats

    x = np.asarray(x, float)
    m = float(x.mean())
    if x.size < 2 or float(x.std(ddof=1)) == 0.0:
        return m, [m, m]
    lo, hi = stats.t.interval(level, x.size - 1, loc=m, scale=float(stats.sem(x)))
    return m, [float(lo), float(hi)]


def _wilson(k: int, n: int, level=0.95):
    from scipy import stats

    ci = stats.binomtest(int(k), int(n)).proportion_ci(confidence_level=level, method="wilson")
    return [float(ci.low), float(ci.high)]


def aggregate(episodes) -> dict:
    """Aggregates of episode records: means with 95 % t intervals, the success rate with its Wilson interval."""
    n = len(episodes)
    ret, ret_ci = _mean_ci([e["return"] for e in episodes])
    k = sum(bool(e["success"]) for e in episodes)
    reasons: dict = {}
    for e in episodes:
        reasons[e["reason"]] = reasons.get(e["reason"], 0) + 1
    out = {"episodes": n, "mean_return": ret, "mean_return_ci95": ret_ci,
           "success_rate": k / n, "success_rate_ci95": _wilson(k, n), "successes": k,
           "mean_length": float(np.mean([e["length"] for e in episodes])), "reasons": reasons}
    for key in ("altitude_error_rms_m", "altitude_error_max_m", "heading_error_rms_deg", "heading_error_max_deg"):
        m, ci = _mean_ci([e[key] for e in episodes])
        out[f"mean_{key}"] = m
        out[f"mean_{key}_ci95"] = ci
    return out


def evaluate_policy(env, policy, episodes: int, *, seed: int = 0, progress=None) -> dict:
    """Evaluate ``policy`` over ``episodes`` episodes of seeds ``seed, seed + 1, …``.

    Parameters
    ----------
    env : gymnasium.Env
    policy : callable
    episodes : int
    seed : int
    progress : callable, optional
        Called with each finished episode's record.

    Returns
    -------
    dict
        ``episodes`` (list of :func:`run_episode` records), ``aggregate`` (:func:`aggregate`),
        ``success_criterion`` and ``wall_time_s``.
    """
    wall0 = _time.perf_counter()
    records = []
    for k in range(int(episodes)):
        rec = run_episode(env, policy, seed + k, episode=k)
        records.append(rec)
        if progress is not None:
            progress(rec)
    return {"episodes": records, "aggregate": aggregate(records), "wall_time_s": _time.perf_counter() - wall0,
            "success_criterion": {"altitude_error_max_m": SUCCESS_ALTITUDE_M,
                                  "heading_error_max_deg": SUCCESS_HEADING_DEG, "whole_episode": True}}

