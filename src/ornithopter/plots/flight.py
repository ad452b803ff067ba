"""Figures of a flight: side-view path with silhouettes, longitudinal and lateral histories."""

from __future__ import annotations

import numpy as np

from ..kinematics import body_poses
from ..layout import POSITION, V_P, V_Q, V_R, V_U, V_V, V_W

__all__: list[str] = []


def _figure(*args, **kwargs):
    from matplotlib.figure import Figure

    return Figure(*args, **kwargs)


def vehicle_outline(vehicle, p) -> list[np.ndarray]:
    """Outline of the vehicle at state ``p``: list of (k, 3) inertial point chains [m].

    Each lifting surface gives its planform polygon (leading edge out, trailing
    edge back); the tree gives lines from each body's frame origin to its
    children's joints (the fuselage keel and the links).
    """
    R, r = body_poses(vehicle, p)
    chains = []
    names = vehicle.body_names
    for s in vehicle.surfaces:
        b = names.index(s.body)
        c_hat = np.array(s.chord_direction) / np.linalg.norm(s.chord_direction)
        le, te = [], []
        for st in s.stations:
            q = np.array(st.position)
            le.append(q - 0.25 * st.chord * c_hat)
            te.append(q + 0.75 * st.chord * c_hat)
        poly = np.array(le + te[::-1] + [le[0]])
        chains.append(r[b] + poly @ R[b].T)
    for k, body in enumerate(vehicle.bodies[1:], start=1):
        a = vehicle.parent_indices[k]
        chains.append(np.array([r[a], r[k]]))
    # fuselage keel from the foremost to the rearmost joint through the origin
    kids = [k for k in range(1, len(vehicle.bodies)) if vehicle.parent_indices[k] == 0]
    if kids:
        xs = np.array([vehicle.bodies[k].joint.origin for k in kids])
        nose = np.array([max(xs[:, 0].max(), 0.0) + 0.08, 0.0, 0.0])
        tail = np.array([min(xs[:, 0].min(), 0.0), 0.0, 0.0])
        chains.append(r[0] + np.array([nose, tail]) @ R[0].T)
    return chains


def plot_flight_path(result, vehicle=None, *, n_silhouettes: int = 6, silhouette_inches: float = 0.9):
    """Side view of the fuselage-CG path (north vs altitude) with vehicle silhouettes.

    The path axes are not to scale (altitude changes are centimetres over
    metres of flight); each silhouette is drawn to its own true proportions,
    ``silhouette_inches`` long on the page, centred on the path.

    Parameters
    ----------
    result : SimResult
    vehicle : Vehicle, optional
        Draws silhouettes when given.
    n_silhouettes : int
    silhouette_inches : float

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig = _figure(figsize=(9.0, 3.6), constrained_layout=True)
    ax = fig.add_subplot(1, 1, 1)
    x = result.position[:, 0]
    h = result.altitude
    ax.plot(x, h, color="C0", lw=1.5, label="fuselage CG")
    ax.set_xlabel("north x [m]")
    ax.set_ylabel("altitude h [m]")
    ax.set_title("Flight path (side view)")
    ax.grid(True, alpha=0.3)
    xr = max(np.ptp(x), 1e-3)
    hr = max(np.ptp(h), 0.05 * xr / 10.0, 0.02)
    ax.set_xlim(x.min() - 0.05 * xr, x.max() + 0.05 * xr)
    ax.set_ylim(h.min() - 1.2 * hr, h.max() + 1.2 * hr)
    if vehicle is not None and n_silhouettes > 0:
        fig.draw_without_rendering()
        bbox = ax.get_position()
        w_in = fig.get_figwidth() * bbox.width
        h_in = fig.get_figheight() * bbox.height
        dx_per_in = np.ptp(ax.get_xlim()) / w_in
        dh_per_in = np.ptp(ax.get_ylim()) / h_in
        length = 0.6
        idx = np.linspace(0, len(result.t) - 1, n_silhouettes).round().astype(int)
        for k in idx:
            p = result.p[k]
            origin = p[POSITION]
            for chain in vehicle_outline(vehicle, p):
                d = chain - origin
                sx = silhouette_inches * dx_per_in / length
                sh = silhouette_inches * dh_per_in / length
                ax.plot(origin[0] + d[:, 0] * sx, -origin[2] - d[:, 2] * sh, color="0.25", lw=0.8)
            ax.annotate(f"{result.t[k]:.2f} s", (x[k], h[k]), textcoords="offset points", xytext=(0, -28),
                        ha="center", fontsize=7, color="0.3")
    ax.legend(loc="upper left", fontsize=8)
    return fig


def _stack(fig, series, t, title):
    axes = fig.subplots(len(series), 1, sharex=True)
    for ax, (label, y) in zip(np.atleast_1d(axes), series):
        ax.plot(t, y, lw=1.0)
        ax.set_ylabel(label, fontsize=8)
        ax.grid(True, alpha=0.3)
        ax.tick_params(labelsize=7)
    np.atleast_1d(axes)[-1].set_xlabel("time [s]")
    np.atleast_1d(axes)[0].set_title(title)
    return axes


def plot_longitudinal(result, *, wing_joint: int = 0):
    """Longitudinal histories x, h, u, w, Θ, q and the wing angle (the paper's Fig. 5).

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig = _figure(figsize=(7.5, 10.0), constrained_layout=True)
    eul = result.euler
    name = result.joint_names[wing_joint] if result.joint_names else "wing"
    series = [
        ("x [m]", result.position[:, 0]),
        ("h [m]", result.altitude),
        ("u [m/s]", result.v[:, V_U]),
        ("w [m/s]", result.v[:, V_W]),
        ("Θ [rad]", eul[:, 1]),
        ("q [rad/s]", result.v[:, V_Q]),
        (f"{name} [rad]", result.theta[:, wing_joint]),
    ]
    _stack(fig, series, result.t, "Longitudinal states")
    return fig


def plot_lateral(result):
    """Lateral-directional histories y, v, p, r, Φ, Ψ.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig = _figure(figsize=(7.5, 8.5), constrained_layout=True)
    eul = result.euler
    series = [
        ("y [m]", result.position[:, 1]),
        ("v [m/s]", result.v[:, V_V]),
        ("p [rad/s]", result.v[:, V_P]),
        ("r [rad/s]", result.v[:, V_R]),
        ("Φ [rad]", eul[:, 2]),
        ("Ψ [rad]", eul[:, 0]),
    ]
    _stack(fig, series, result.t, "Lateral-directional states")
    return fig


def plot_joints(result):
    """Joint angles with their references, tracking errors, torques and mechanical power.

    Returns
    -------
    matplotlib.figure.Figure
    """
    fig = _figure(figsize=(9.0, 8.0), constrained_layout=True)
    axes = fig.subplots(4, 1, sharex=True)
    t = result.t
    for j, name in enumerate(result.joint_names):
        c = f"C{j}"
        axes[0].plot(t, result.theta[:, j], color=c, lw=1.0, label=name)
        axes[0].plot(t, result.theta_ref[:, j], color=c, lw=0.8, ls="--")
        axes[1].plot(t, result.tracking_error[:, j], color=c, lw=0.8)
        axes[2].plot(t, result.joint_torques[:, j], color=c, lw=0.8)
        axes[3].plot(t, result.joint_power[:, j], color=c, lw=0.8)
    for ax, lab in zip(axes, ("angle [rad]\n(-- reference)", "error θ − θ_d [rad]", "torque [N m]", "power [W]")):
        ax.set_ylabel(lab, fontsize=8)
        ax.grid(True, alpha=0.3)
        ax.tick_params(labelsize=7)
    axes[0].legend(fontsize=7, ncol=len(result.joint_names), loc="upper right")
    axes[0].set_title("Joints: tracking, torque and power")
    axes[-1].set_xlabel("time [s]")
    return fig
