"""Figures of an identification: measured against modelled per channel, and residuals."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["plot_identification", "plot_metrics_fit"]


def _figure(*args, **kwargs):
    from matplotlib.figure import Figure

    return Figure(*args, **kwargs)


def plot_identification(ident, *, kind: str = "fit"):
    """Figure of an :class:`~ornithopter.sysid.common.Identification`.

    Parameters
    ----------
    ident : Identification
    kind : {"fit", "residuals"}
        Measured and modelled histories per channel, or their difference.

    Returns
    -------
    matplotlib.figure.Figure
    """
    if kind not in ("fit", "residuals"):
        raise ValueError(f"kind must be 'fit' or 'residuals', got {kind!r}")
    names = list(ident.measured)
    n = max(len(names), 1)
    cols = 2 if n > 3 else 1
    rows = math.ceil(n / cols)
    fig = _figure(figsize=(6 * cols, 1.9 * rows + 0.8), constrained_layout=True)
    axes = np.atleast_1d(fig.subplots(rows, cols, sharex=True, squeeze=False)).ravel()
    for ax, name in zip(axes, names):
        t = ident.time[name]
        z, y = ident.measured[name], ident.predicted[name]
        if kind == "fit":
            ax.plot(t, z, ".", ms=2, color="0.45", label="measured")
            ax.plot(t, y, "-", lw=1.2, color="C0", label="model")
        else:
            ax.plot(t, z - y, ".", ms=2, color="C3")
            ax.axhline(0.0, color="0.3", lw=0.6)
        q = ident.fit.get(name, {})
        ax.set_ylabel(name, fontsize=8)
        ax.set_title(f"rms {q.get('rms', float('nan')):.3g}, r² {q.get('r2', float('nan')):.3f}", fontsize=8)
    for ax in axes[len(names):]:
        ax.set_visible(False)
    axes[0].legend(fontsize=7, loc="best") if kind == "fit" and names else None
    for ax in axes[-cols:]:
        ax.set_xlabel("t [s]" if ident.method != "periodic" else "time in the flap cycle [s]")
    fig.suptitle(f"{ident.method}: {'measured vs model' if kind == 'fit' else 'residuals'}", fontsize=10)
    return fig


def plot_comparison(rows):
    """Bar chart of run metrics over reference metrics (ratio; 1 = agreement).

    Parameters
    ----------
    rows : list of dict
        ``{"metric", "run", "reference", "unit"}`` per metric.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig = _figure(figsize=(7, 0.5 * len(rows) + 1.5), constrained_layout=True)
    ax = fig.subplots()
    names = [r["metric"] for r in rows]
    ratio = [r["run"] / r["reference"] if r["reference"] else np.nan for r in rows]
    ax.barh(names, ratio, color=["C0" if 0.8 <= x <= 1.25 else "C3" for x in ratio])
    ax.axvline(1.0, color="0.2", lw=1)
    ax.set_xlabel("run / reference")
    ax.invert_yaxis()
    for k, r in enumerate(rows):
        ax.text(ratio[k], k, f"  {r['run']:.3g} / {r['reference']:.3g} {r['unit']}", va="center", fontsize=8)
    return fig


def plot_metrics_fit(fit):
    """The metrics fit: model over reference per metric, at the start and at the estimate, with the ±σ band.

    Parameters
    ----------
    fit : MetricsFit
        :func:`ornithopter.sysid.metrics_fit.fit_metrics` result.

    Returns
    -------
    matplotlib.figure.Figure
    """
    m = len(fit.metrics)
    fig = _figure(figsize=(7.5, 0.6 * m + 1.8), constrained_layout=True)
    ax = fig.subplots()
    y = np.arange(m)
    ref = np.asarray(fit.reference, dtype=float)
    rel = np.asarray(fit.sigma, dtype=float) / np.abs(ref)
    for k in range(m):
        ax.fill_betweenx([k - 0.4, k + 0.4], 1 - rel[k], 1 + rel[k], color="0.85", lw=0)
    ax.barh(y - 0.2, np.asarray(fit.initial_model) / ref, height=0.35, color="0.6", label="start")
    ax.barh(y + 0.2, np.asarray(fit.model) / ref, height=0.35, color="C0", label="fit")
    ax.axvline(1.0, color="0.2", lw=1)
    ax.set_yticks(y, fit.metrics)
    ax.invert_yaxis()
    ax.set_xlabel("model / reference (grey band: ±1 σ of the reference)")
    for k in range(m):
        ax.text(fit.model[k] / ref[k], k + 0.2, f"  {fit.model[k]:.3g} / {ref[k]:.3g} {fit.units[k]}", va="center",
                fontsize=8)
    parts = [f"{n} = {e:.3g} ± {s:.2g}" for n, e, s in zip(fit.names, fit.estimate, fit.std)]
    est = "\n".join(", ".join(parts[i:i + 2]) for i in range(0, len(parts), 2))
    ax.set_title(est, fontsize=8)
    top = max(1.0 + float(rel.max()), float(np.nanmax(np.asarray(fit.model) / ref)),
              float(np.nanmax(np.asarray(fit.initial_model) / ref)))
    ax.set_xlim(0.0, 1.5 * top)
    ax.legend(loc="center right", fontsize=8)
    return fig
