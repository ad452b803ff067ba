"""Mass properties over the wing stroke, in the spirit of Grauer & Hubbard's Fig. 2."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from ..mass_properties import StrokeMassProperties

__all__: list[str] = []


def mass_properties_figure(sweep: StrokeMassProperties) -> Figure:
    """Centre-of-mass position and moments of inertia against the stroke angle.

    Left: vehicle centre of mass x_0 and z_0 relative to the fuselage frame
    origin [cm] (z drawn downward-positive as in K_0). Right: Ixx, Iyy, Izz
    [kg m^2 x 1e-3] about the vehicle centre of mass (or the reference point
    of ``sweep``).

    Parameters
    ----------
    sweep : StrokeMassProperties
        Result of :func:`ornithopter.mass_properties.stroke_sweep`.

    Returns
    -------
    matplotlib.figure.Figure
    """
    deg = np.degrees(sweep.angle)
    fig = Figure(figsize=(9.0, 3.6), layout="constrained")
    ax_c, ax_i = fig.subplots(1, 2)
    ax_c.plot(deg, 100 * sweep.com[:, 0], label="$x_{cm}$", color="C0")
    ax_c.plot(deg, 100 * sweep.com[:, 2], label="$z_{cm}$ (positive down)", color="C3", linestyle="--")
    ax_c.set_xlabel("wing angle [deg]")
    ax_c.set_ylabel("centre of mass in $K_0$ [cm]")
    ax_c.set_title(f"CG travel: {100 * sweep.cg_shift_m:.2f} cm vertical", fontsize=10)
    ax_c.grid(True, alpha=0.3)
    ax_c.legend(loc="best", fontsize=9)
    mo = sweep.moments * 1e3
    ch = sweep.moi_change_percent
    for i, (k, style) in enumerate(zip(("Ixx", "Iyy", "Izz"), ("-", "--", "-."))):
        ax_i.plot(deg, mo[:, i], linestyle=style, color=f"C{i}",
                  label=f"$I_{{{k[1:]}}}$ ({ch[k]:.1f} %)")
    ax_i.set_xlabel("wing angle [deg]")
    ax_i.set_ylabel(r"moment of inertia [kg m$^2$ $\times 10^{-3}$]")
    where = "vehicle CG" if sweep.about == "com" else "fuselage frame origin"
    ax_i.set_title(f"about the {where}, $K_0$ axes", fontsize=10)
    ax_i.grid(True, alpha=0.3)
    ax_i.legend(loc="best", fontsize=9)
    fig.suptitle(f"{sweep.vehicle_name}: mass properties over the stroke "
                 f"({np.degrees(sweep.angle.min()):.0f}° to {np.degrees(sweep.angle.max()):.0f}°)", fontsize=11)
    return fig
