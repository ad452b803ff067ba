"""Figures of the linear analysis: Floquet multipliers against the unit circle."""

from __future__ import annotations

import numpy as np

__all__: list[str] = []


def plot_multipliers(sets: dict, *, title: str = "Floquet multipliers"):
    """Multipliers in the complex plane with the unit circle.

    Parameters
    ----------
    sets : dict of str to (m,) complex array_like
        Label -> multipliers.

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.5, 5.0))
    th = np.linspace(0, 2 * np.pi, 361)
    ax.plot(np.cos(th), np.sin(th), "k-", lw=0.8, label="unit circle")
    markers = "ox^sd"
    for k, (label, z) in enumerate(sets.items()):
        z = np.asarray(z, complex)
        ax.plot(z.real, z.imag, markers[k % len(markers)], mfc="none", ms=7, label=label)
    ax.axhline(0, color="0.8", lw=0.5)
    ax.axvline(0, color="0.8", lw=0.5)
    ax.set_aspect("equal")
    ax.set_xlabel("Re μ")
    ax.set_ylabel("Im μ")
    ax.set_title(title)
    ax.legend(loc="lower left", fontsize=8)
    fig.tight_layout()
    return fig
