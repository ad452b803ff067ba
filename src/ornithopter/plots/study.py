"""Figures of a study folder: metric vs parameter (grids), histograms and success rate (Monte Carlo), the sensitivity tornado.

The statistics behind them are :mod:`ornithopter.studies.report`'s.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

from ..errors import InputError
from ..results import prepare_output
from ..studies import load_results
from ..studies.report import DEFAULT_METRICS, sensitivity, success_rate
from . import save_figure

__all__: list[str] = []


def save_report(folder, *, metrics=None) -> list[Path]:
    """Draw the standard figures of a study folder into ``folder/figures`` (PNG); return their paths.

    ``folder/figures`` is checked before anything is drawn (InputError when it
    cannot be written). A study that is not complete (:func:`load_results`)
    is drawn from the cases it has, with a :class:`UserWarning`.
    """
    from matplotlib.figure import Figure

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
            fig = Figure(figsize=(6, 2.2 * len(chosen) + 0.6))
            axes = fig.subplots(len(chosen), 1, sharex=True, squeeze=False)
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
        fig = Figure(figsize=(9, 2.6 * ((n + 1) // 2)))
        axes = fig.subplots((n + 1) // 2, 2, squeeze=False)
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
        fig = Figure(figsize=(6, 3))
        ax = fig.subplots()
        ax.bar(counts.index.astype(str), counts.values, color=["C2" if s == "completed" else "C3" for s in counts.index])
        ax.set_ylabel("cases")
        ax.set_title(f"success rate {rate:.1%} (95 % Wilson interval {lo:.1%} to {hi:.1%}), n = {len(table)}",
                     fontsize=9)
        figs["success_rate"] = fig
    # sensitivity tornado (needs more cases than inputs)
    varied = [p for p in params if ok[p].nunique() > 1] if len(ok) else []
    if varied and len(ok) > len(varied) + 2:
        fig = Figure(figsize=(7, 1.0 + 0.45 * len(varied) * len(chosen) + 0.6 * len(chosen)))
        axes = fig.subplots(len(chosen), 1, squeeze=False)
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
        out.append(path)
    return out
