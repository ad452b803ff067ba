"""Figures of the aerodynamic wind-tunnel case."""

from __future__ import annotations

import numpy as np

__all__: list[str] = []


def _figure(nrows=1, ncols=1, **kw):
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt.subplots(nrows, ncols, **kw)


def plot_stroke_loads(result, path=None):
    """Lift, thrust and pitching moment over one stroke, with the stroke angle.

    Parameters
    ----------
    result : TunnelResult
    path : path-like, optional
        Where to save the figure (format from the suffix).

    Returns
    -------
    matplotlib Figure
    """
    fig, axes = _figure(4, 1, figsize=(7.0, 8.0), sharex=True, constrained_layout=True)
    ph = result.phase
    j0 = result.stroke["joints"][0]
    th = result.theta[:, 0] if result.theta.shape[1] else np.zeros_like(ph)
    axes[0].plot(ph, np.degrees(th), color="0.3")
    axes[0].set_ylabel(f"stroke {j0} [deg]")
    for ax, y, label, mean in (
        (axes[1], result.lift, "lift −Z₀ [N]", result.lift.mean()),
        (axes[2], result.thrust, "thrust +X₀ [N]", result.thrust.mean()),
        (axes[3], result.pitch_moment, "pitch moment about CG [N m]", result.pitch_moment.mean()),
    ):
        ax.plot(ph, y, color="C0")
        ax.axhline(mean, color="C1", ls="--", lw=1.0, label=f"cycle mean {mean:.4g}")
        ax.axhline(0.0, color="0.7", lw=0.6)
        ax.set_ylabel(label)
        ax.legend(loc="best", fontsize=8)
    axes[-1].set_xlabel("stroke phase [-]")
    axes[0].set_title(f"{result.model}: U = {result.airspeed:g} m/s, f = {result.frequency:g} Hz")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    if path is not None:
        fig.savefig(path, dpi=150)
    return fig


def plot_spanwise_lift(result, path=None, phases=(0.0, 0.25, 0.5, 0.75)):
    """Spanwise lift per unit span at a few stroke phases, one panel per surface.

    Parameters
    ----------
    result : TunnelResult
    path : path-like, optional
    phases : sequence of float
        Stroke phases in [0, 1) (0 and 0.5: mid stroke; 0.25: top; 0.75: bottom
        for a sine stroke).

    Returns
    -------
    matplotlib Figure
    """
    names = result.surface_names
    fig, axes = _figure(1, len(names), figsize=(4.0 * len(names), 3.8), constrained_layout=True, squeeze=False)
    N = result.phase.size
    for si, (ax, name) in enumerate(zip(axes[0], names)):
        mask = result.strip_surface == si
        y = result.strip_span[mask]
        order = np.argsort(y)
        for ph in phases:
            k = int(round(ph * N)) % N
            ax.plot(y[order], (result.strip_lift[k, mask] / result.strip_width[mask])[order], marker=".",
                    label=f"phase {result.phase[k]:.2f}")
        ax.axhline(0.0, color="0.7", lw=0.6)
        ax.set_title(name)
        ax.set_xlabel("y₀ at zero stroke [m]")
        ax.grid(True, alpha=0.3)
    axes[0, 0].set_ylabel("lift per unit span [N/m]")
    axes[0, -1].legend(fontsize=8)
    if path is not None:
        fig.savefig(path, dpi=150)
    return fig
