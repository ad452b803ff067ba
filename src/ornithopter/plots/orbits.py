"""Figures of a scenario's orbit family: the orbits compared, and the bifurcation diagram of a branch."""

from __future__ import annotations

import numpy as np

from ..layout import V_Q

__all__ = ["plot_orbits", "plot_branch"]


def plot_orbits(search):
    """The orbits of a search side by side: pitch and heave phase portraits over one period, multipliers.

    Parameters
    ----------
    search : TrimSearch
        :func:`ornithopter.families.find_trims`'s result.

    Returns
    -------
    matplotlib.figure.Figure
        Three panels: pitch attitude Θ [rad] against pitch rate q [rad/s]; altitude about its
        mean h − h̄ [m] against the climb rate ḣ [m/s]; the Floquet multipliers on the unit
        circle. Stable orbits solid (filled markers), unstable dashed (open markers).
    """
    from matplotlib.figure import Figure

    fig = Figure(figsize=(13.0, 4.2))
    ax_p, ax_h, ax_m = fig.subplots(1, 3)
    th = np.linspace(0.0, 2.0 * np.pi, 361)
    ax_m.plot(np.cos(th), np.sin(th), color="0.5", lw=0.8)
    for k, orbit in enumerate(search.orbits):
        color = f"C{k % 10}"
        ls = "-" if orbit.stable else "--"
        label = f"orbit {k}: {orbit.power:.3g} W, {'stable' if orbit.stable else 'unstable'}"
        res = orbit.flight
        if res is not None:
            t = np.asarray(res.t)
            pitch = np.asarray(res.euler)[:, 1]
            q = np.asarray(res.v)[:, V_Q]
            h = np.asarray(res.altitude)
            hdot = np.gradient(h, t)
            ax_p.plot(pitch, q, color=color, ls=ls, label=label)
            ax_p.plot(pitch[:1], q[:1], "o", color=color, ms=4)
            ax_h.plot(h - h.mean(), hdot, color=color, ls=ls)
            ax_h.plot(h[:1] - h.mean(), hdot[:1], "o", color=color, ms=4)
        mu = np.asarray(orbit.multipliers, dtype=complex)
        ax_m.scatter(mu.real, mu.imag, s=28, edgecolors=color, facecolors=color if orbit.stable else "none",
                     label=f"orbit {k}")
    ax_p.set_xlabel("pitch Θ [rad]")
    ax_p.set_ylabel("pitch rate q [rad/s]")
    ax_p.set_title("pitch over one period (dot: t = 0)")
    ax_h.set_xlabel("altitude about its mean h − h̄ [m]")
    ax_h.set_ylabel("climb rate ḣ [m/s]")
    ax_h.set_title("heave over one period")
    ax_m.set_aspect("equal")
    ax_m.axhline(0.0, color="0.85", lw=0.5)
    ax_m.axvline(0.0, color="0.85", lw=0.5)
    ax_m.set_xlabel("Re μ")
    ax_m.set_ylabel("Im μ")
    ax_m.set_title("Floquet multipliers")
    if search.orbits:
        ax_p.legend(fontsize="small")
        ax_m.legend(fontsize="small", loc="lower left")
    fig.tight_layout()
    return fig


def plot_branch(branch, y: str = "mean_joint_power_W"):
    """Bifurcation diagram of a branch: the parameter against a column, and the largest multiplier modulus.

    Parameters
    ----------
    branch : TrimBranch
        :func:`ornithopter.families.continue_trim`'s result.
    y : str
        A column of ``branch.to_pandas()`` (default: the mean joint power [W]).

    Returns
    -------
    matplotlib.figure.Figure
        Two panels sharing the parameter axis: ``y``, and the largest longitudinal multiplier
        modulus with the unit line; stable runs solid, unstable dashed, folds (squares), period
        doublings (diamonds), Neimark–Sacker points (circles) and the start (star) marked.
    """
    from matplotlib.figure import Figure

    from ..errors import InputError
    from ..families import MARKERS

    frame = branch.to_pandas()
    if y not in frame.columns:
        raise InputError("--metric", y, f"must be a column of the branch table ({', '.join(frame.columns)})")
    fig = Figure(figsize=(7.0, 6.0))
    ax, ax_m = fig.subplots(2, 1, sharex=True, gridspec_kw={"height_ratios": (2, 1)})
    for col, axis in ((y, ax), ("max_abs_multiplier", ax_m)):
        for b, part in frame.groupby("branch", sort=True):
            lam = part[branch.parameter].to_numpy(float)
            val = part[col].to_numpy(float)
            stable = part["stable"].to_numpy(bool)
            color = f"C{int(b) % 10}"
            start = 0
            for k in range(1, lam.size + 1):
                if k == lam.size or stable[k] != stable[start]:
                    stop = min(k + 1, lam.size)
                    axis.plot(lam[start:stop], val[start:stop], color=color, ls="-" if stable[start] else "--",
                              lw=1.6 if stable[start] else 1.0,
                              label=(f"branch {int(b)}" + (" (period 2)" if b else "")) if start == 0 else None)
                    start = k
        for kind, (marker, color) in MARKERS.items():
            chosen = frame["point_type"].to_numpy() == kind
            if chosen.any():
                axis.scatter(frame[branch.parameter].to_numpy(float)[chosen], frame[col].to_numpy(float)[chosen],
                             marker=marker, color=color, zorder=3, label=kind.replace("_", " "))
    ax_m.axhline(1.0, color="0.5", lw=0.8)
    ax.set_ylabel(y)
    ax_m.set_ylabel("largest |μ| (longitudinal)")
    ax_m.set_xlabel(f"{branch.parameter} [{branch.unit}]")
    ax.set_title(f"orbit family in {branch.parameter}: stable solid, unstable dashed")
    ax.legend(fontsize="small")
    fig.tight_layout()
    return fig
