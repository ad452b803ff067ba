"""Figure of a flight's plausibility diagnostics (:mod:`ornithopter.plausibility`)."""

from __future__ import annotations

import math

import numpy as np

__all__: list[str] = []


def plot_plausibility(diagnostics: dict):
    """Checks against their ranges, the power budget and the surfaces' lift coefficients.

    Parameters
    ----------
    diagnostics : dict
        :func:`ornithopter.plausibility.diagnose` of a flight (``summary["plausibility"]``).

    Returns
    -------
    matplotlib.figure.Figure
        Left: each check's value placed in its range (0 at the low end, 1 at the high
        end; green inside, red outside). Middle: mean joint power beside the induced,
        profile and parasite estimates [W]. Right: per surface, the C_L range over
        the window and the attainable maximum.
    """
    from matplotlib.figure import Figure

    fig = Figure(figsize=(13, 4.2), layout="constrained")
    ax1, ax2, ax3 = fig.subplots(1, 3, gridspec_kw={"width_ratios": [1.4, 1, 1]})
    checks = diagnostics.get("checks", {})
    names = list(checks)
    pos = []
    for n in names:
        c = checks[n]
        lo, hi = c["low"], c["high"]
        span = hi - lo if math.isfinite(hi - lo) and hi > lo else 1.0
        pos.append((c["value"] - lo) / span)
    y = np.arange(len(names))
    colours = ["tab:green" if checks[n]["ok"] else "tab:red" for n in names]
    ax1.barh(y, np.clip(pos, -0.5, 3.0), color=colours)
    ax1.axvline(0.0, color="k", lw=0.8)
    ax1.axvline(1.0, color="k", lw=0.8, ls="--")
    ax1.set_yticks(y, [f"{n} = {checks[n]['value']:.3g}" for n in names])
    ax1.invert_yaxis()
    ax1.set_xlabel("position in the range (0 low end, 1 high end; clipped at 3)")
    ax1.set_title("plausibility checks")
    pw = diagnostics.get("power", {})
    if pw:
        ax2.bar([0], [pw["joint_w"]], color="tab:blue", label="joint power")
        bottom = 0.0
        for key, label, col in (("induced_w", "induced", "tab:orange"), ("profile_w", "profile", "tab:olive"),
                                ("parasite_w", "parasite", "tab:gray")):
            ax2.bar([1], [pw[key]], bottom=bottom, color=col, label=label)
            bottom += pw[key]
        ax2.set_xticks([0, 1], ["flown", "estimate"])
        ax2.set_ylabel("mean power [W]")
        ratio = pw.get("weight_speed_over_power")
        ax2.set_title("power budget" + (f" (W U / P = {ratio:.2f})" if ratio else ""))
        ax2.legend(fontsize=8)
    surf = diagnostics.get("surfaces", {})
    for i, (name, s) in enumerate(surf.items()):
        ax3.plot([i, i], [s["cl_min"], s["cl_max"]], color="tab:blue", lw=6, solid_capstyle="butt")
        ax3.plot([i], [s["cl_mean"]], "ko", ms=4)
        ax3.plot([i - 0.3, i + 0.3], [s["cl_max_attainable"]] * 2, color="tab:red", lw=1)
        ax3.plot([i - 0.3, i + 0.3], [-s["cl_max_attainable"]] * 2, color="tab:red", lw=1)
    ax3.set_xticks(range(len(surf)), list(surf))
    ax3.set_ylabel("C_L (range; dot: mean on the flight speed)")
    ax3.set_title("C_L vs attainable maximum")
    return fig
