"""Figures and statistics of a study's results table.

* :func:`sensitivity`: the effect of a one-standard-deviation change of each
  input on a metric, from a linear regression of the metric on all inputs
  (ordinary least squares), with confidence intervals from the regression's
  standard errors (Student t) — the numbers behind the tornado;
* :func:`success_rate`: the fraction of completed cases with its Wilson interval;
* :func:`save_report`: the standard figures of a study folder — metric vs
  parameter (grids), histograms and success rate (Monte Carlo), the sensitivity
  tornado with its intervals.

>>> import numpy as np, pandas as pd
>>> rng = np.random.default_rng(0)
>>> df = pd.DataFrame({"a": rng.normal(size=400), "b": rng.normal(size=400)})
>>> df["y"] = 2.0 * df["a"] + 0.5 * df["b"] + 0.1 * rng.normal(size=400)
>>> s = sensitivity(df, "y", ["a", "b"])
>>> list(s.index), bool(abs(s.loc["a", "effect"] / df["a"].std() - 2.0) < 0.02)
(['a', 'b'], True)
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import stats

from ..errors import InputError

__all__ = ["sensitivity", "success_rate", "save_report", "DEFAULT_METRICS"]

#: Metrics drawn when none are asked for (those present in the table).
DEFAULT_METRICS = ("trim.wing.incidence", "trim.wing.twist_gain", "trim.pitch", "floquet_modulus_max",
                   "joint_mean_power_W.theta11", "pitch_amplitude_rad", "mean_airspeed_m_s")


def sensitivity(table: pd.DataFrame, metric: str, parameters, *, confidence: float = 0.95) -> pd.DataFrame:
    """Effect of each input on a metric: regression slope times the input's standard deviation.

    Parameters
    ----------
    table : DataFrame
        Rows with finite metric values are used.
    metric : str
    parameters : sequence of str
        Input columns.
    confidence : float
        Level of the intervals.

    Returns
    -------
    DataFrame
        Indexed by parameter, sorted by decreasing \\|effect\\|: ``effect`` (the change of the
        metric for a one-standard-deviation increase of the input, the others held; metric
        units), ``low``, ``high`` (its interval), ``slope``, ``std_error``, ``n``.
    """
    cols = list(parameters)
    data = table[cols + [metric]].apply(pd.to_numeric, errors="coerce").dropna()
    n, k = len(data), len(cols)
    x = data[cols].to_numpy(float)
    y = data[metric].to_numpy(float)
    sd = x.std(axis=0, ddof=1) if n > 1 else np.zeros(k)
    keep = sd > 0
    if n <= int(keep.sum()) + 1:
        raise ValueError(f"{n} usable rows: too few to regress {metric} on {int(keep.sum())} inputs")
    a = np.column_stack([np.ones(n), x[:, keep]])
    beta, *_ = np.linalg.lstsq(a, y, rcond=None)
    resid = y - a @ beta
    dof = n - a.shape[1]
    s2 = float(resid @ resid) / dof
    cov = s2 * np.linalg.inv(a.T @ a)
    se = np.sqrt(np.diag(cov))[1:]
    t = stats.t.ppf(0.5 + confidence / 2.0, dof)
    slope = np.full(k, np.nan)
    err = np.full(k, np.nan)
    slope[keep], err[keep] = beta[1:], se
    effect = slope * sd
    out = pd.DataFrame({"effect": effect, "low": effect - t * err * sd, "high": effect + t * err * sd,
                        "slope": slope, "std_error": err, "n": n}, index=pd.Index(cols, name="parameter"))
    return out.reindex(out["effect"].abs().sort_values(ascending=False).index)


def success_rate(table: pd.DataFrame, *, confidence: float = 0.95) -> tuple[float, float, float]:
    """(rate, low, high): fraction of ``completed`` cases and its Wilson score interval.

    >>> success_rate(pd.DataFrame({"status": ["completed"] * 9 + ["envelope"]}))
    (0.9, 0.59..., 0.98...)
    """
    k = int((table["status"] == "completed").sum())
    n = len(table)
    ci = stats.binomtest(k, n).proportion_ci(confidence_level=confidence, method="wilson")
    return k / n, float(ci.low), float(ci.high)


def save_report(folder, *, metrics=None) -> list[Path]:
    """Draw the standard figures of a study folder into ``folder/figures`` (PNG); return their paths.

    ``folder/figures`` is checked before anything is drawn (InputError when it
    cannot be written). A study that is not complete (:func:`load_results`)
    is drawn from the cases it has, with a :class:`UserWarning`.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    from ..plots import save_figure
    from ..results import prepare_output
    from .runner import load_results

    folder = Path(folder)
    meta_path = folder / "study.json"
    if not meta_path.exists():
        raise InputError("--report", str(folder), "holds no study (no study.json): give a folder written by "
                                                  "ornithopter sweep --output")
    meta = json.loads(meta_path.read_text(encoding="utf-8"))
    prepare_output(folder / "figures", option="--report")
    table = load_results(folder)
    params = [p["name"] for p in meta["parameters"]]
    chosen = list(metrics) if metrics else [m for m in DEFAULT_METRICS if m in table.columns]
    for m in chosen:
        if m not in table.columns:
            raise InputError("--metric", m, f"not a column of the results table (columns: {', '.join(table.columns)})")
    ok = table[table["status"] == "completed"]
    out: list[Path] = []
    figs = {}
    if meta["design"] in ("full_factorial", "one_at_a_time"):
        for p in params:
            fig, axes = plt.subplots(len(chosen), 1, figsize=(6, 2.2 * len(chosen) + 0.6), sharex=True, squeeze=False)
            rows = ok
            if meta["design"] == "one_at_a_time":
                others = [q for q in params if q != p]
                nominal = {q["name"]: q["nominal"] for q in meta["parameters"]}
                rows = ok[np.all([np.isclose(ok[q], nominal[q]) for q in others], axis=0)] if others else ok
            for ax, m in zip(axes[:, 0], chosen):
                g = rows.groupby(p)[m]
                ax.plot(g.mean().index, g.mean().values, "o-", label="mean over the other parameters")
                if g.size().max() > 1:
                    ax.fill_between(g.min().index, g.min().values, g.max().values, alpha=0.25, label="range")
                    ax.legend(fontsize=7)
                ax.set_ylabel(m, fontsize=8)
                ax.grid(alpha=0.3)
            axes[-1, 0].set_xlabel(p)
            fig.suptitle(f"{meta['name']}: metrics vs {p} ({len(rows)} completed cases)", fontsize=9)
            figs[f"vs_{p}"] = fig
    else:
        n = len(chosen)
        fig, axes = plt.subplots((n + 1) // 2, 2, figsize=(9, 2.6 * ((n + 1) // 2)), squeeze=False)
        for ax, m in zip(axes.flat, chosen):
            v = pd.to_numeric(ok[m], errors="coerce").dropna()
            ax.hist(v, bins=max(5, min(40, int(np.sqrt(len(v))) + 1)), color="C0", alpha=0.8)
            ax.set_xlabel(m, fontsize=8)
            ax.set_title(f"mean {v.mean():.4g}, std {v.std():.2g}", fontsize=8)
        for ax in list(axes.flat)[n:]:
            ax.axis("off")
        fig.suptitle(f"{meta['name']}: {len(ok)} completed cases of {len(table)}", fontsize=9)
        fig.tight_layout()
        figs["histograms"] = fig
        rate, lo, hi = success_rate(table)
        counts = table["status"].value_counts()
        fig, ax = plt.subplots(figsize=(6, 3))
        ax.bar(counts.index.astype(str), counts.values, color=["C2" if s == "completed" else "C3" for s in counts.index])
        ax.set_ylabel("cases")
        ax.set_title(f"success rate {rate:.1%} (95 % Wilson interval {lo:.1%} to {hi:.1%}), n = {len(table)}",
                     fontsize=9)
        figs["success_rate"] = fig
    # sensitivity tornado (needs more cases than inputs)
    varied = [p for p in params if ok[p].nunique() > 1] if len(ok) else []
    if varied and len(ok) > len(varied) + 2:
        fig, axes = plt.subplots(len(chosen), 1, figsize=(7, 1.0 + 0.45 * len(varied) * len(chosen) + 0.6 * len(chosen)),
                                 squeeze=False)
        for ax, m in zip(axes[:, 0], chosen):
            try:
                s = sensitivity(ok, m, varied)
            except ValueError:
                ax.axis("off")
                continue
            y = np.arange(len(s))[::-1]
            ax.barh(y, s["effect"], color=["C0" if e >= 0 else "C1" for e in s["effect"]])
            ax.errorbar(s["effect"], y, xerr=[s["effect"] - s["low"], s["high"] - s["effect"]], fmt="none",
                        ecolor="k", capsize=3)
            ax.set_yticks(y, s.index, fontsize=7)
            ax.axvline(0.0, color="k", lw=0.6)
            ax.set_xlabel(f"change of {m} per 1 std of the input (95 % CI)", fontsize=8)
        fig.suptitle(f"{meta['name']}: sensitivity ranking (linear regression on {len(ok)} cases)", fontsize=9)
        fig.tight_layout()
        figs["tornado"] = fig
    for name, fig in figs.items():
        path = folder / "figures" / f"{name}.png"
        save_figure(fig, path)
        plt.close(fig)
        out.append(path)
    return out
