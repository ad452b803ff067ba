"""Draw docs/figures/conventions.png: frames, joint axes and positive rotations of the Slow Hawk.

Run from anywhere: ``python docs/figures/make_conventions_figure.py``. Three
views of the default vehicle (all lengths from the packaged vehicle file):
top view (from above, x_0 right, y_0 down the page), side view (from
starboard, x_0 right, z_0 down the page) and rear view (looking forward, y_0
right, z_0 down the page), with the fuselage frame K_0, each joint's axis and
the sense of a positive joint angle.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import FancyArrowPatch, Polygon

from ornithopter.kinematics import relative_poses
from ornithopter.plots import save_figure
from ornithopter.vehicle import slow_hawk

HERE = Path(__file__).resolve().parent
VIEWS = {  # name: (index of page-x coordinate, index of page-y coordinate, title)
    "top": (0, 1, "top view (from above): x$_0$ forward, y$_0$ right"),
    "side": (0, 2, "side view (from starboard): x$_0$ forward, z$_0$ down"),
    "rear": (1, 2, "rear view (looking forward): y$_0$ right, z$_0$ down"),
}
AXIS_COLOURS = ("tab:red", "tab:green", "tab:blue")


def planforms(vehicle, theta):
    """Outline (leading edge out, trailing edge back) of each lifting surface in K_0."""
    R, r = relative_poses(vehicle, theta)
    out = {}
    for s in vehicle.surfaces:
        b = vehicle.body_names.index(s.body)
        cd = np.array(s.chord_direction) / np.linalg.norm(s.chord_direction)
        le = [np.array(st.position) - 0.25 * st.chord * cd for st in s.stations]
        te = [np.array(st.position) + 0.75 * st.chord * cd for st in s.stations]
        pts = np.array(le + te[::-1])
        out[s.name] = r[b] + pts @ R[b].T
    return out, R, r


def arrow(ax, p, q, colour, lw=1.6, style="-|>", ms=10, **kw):
    ax.add_patch(FancyArrowPatch(p, q, arrowstyle=style, mutation_scale=ms, color=colour, lw=lw, **kw))


def arc_arrow(ax, centre, radius, start, stop, colour, label, label_at, *, flip_x=1.0):
    """An arc on the page (data coordinates) from angle ``start`` to ``stop`` [rad] around ``centre``,
    as (flip_x cos a, sin a) * radius, ending in an arrow head."""
    a = np.linspace(start, stop, 40)
    pts = centre + radius * np.column_stack([flip_x * np.cos(a), np.sin(a)])
    ax.plot(pts[:-2, 0], pts[:-2, 1], color=colour, lw=1.4)
    arrow(ax, pts[-4], pts[-1], colour, lw=1.4, ms=12)
    ax.annotate(label, label_at, color=colour, fontsize=8, ha="center")


def frame_axes(ax, i, j, L, labels):
    """K_0 axes in the page plane, labels at given data positions."""
    for k in (i, j):
        e = np.eye(3)[k] * L
        arrow(ax, (0.0, 0.0), (e[i], e[j]), AXIS_COLOURS[k], lw=2.0, zorder=8)
        ax.annotate(f"{'xyz'[k]}$_0$", labels[k], color=AXIS_COLOURS[k], fontsize=9, ha="center", va="center")


def draw(vehicle, path):
    theta0 = np.zeros(vehicle.n_joints)
    shapes, R, r = planforms(vehicle, theta0)
    wings_up, _, _ = planforms(vehicle, vehicle.joint_angles(theta11=0.5, theta12=0.5))
    tail_down, _, _ = planforms(vehicle, vehicle.joint_angles(theta13=0.35))
    idx = {n: k for k, n in enumerate(vehicle.body_names)}
    hinge = {b.joint.name: r[idx[b.name]] for b in vehicle.bodies[1:]}
    axis = {b.joint.name: R[idx[b.name]] @ b.joint.unit_axis for b in vehicle.bodies[1:]}
    J = "tab:purple"
    fig = Figure(figsize=(14.0, 5.2), layout="constrained")
    axes = fig.subplots(1, 3, gridspec_kw={"width_ratios": [0.75, 1.0, 1.5]})
    for ax, (view, (i, j, title)) in zip(axes, VIEWS.items()):
        ax.set_title(title, fontsize=9)
        ax.set_aspect("equal")
        ax.invert_yaxis()  # y_0 (top view) or z_0 (side, rear) down the page
        for name, pts in shapes.items():
            ax.add_patch(Polygon(pts[:, [i, j]], closed=True, fc="0.9", ec="0.35", lw=1.0))
        if view == "rear":
            for name in ("right_wing", "left_wing"):
                pts = wings_up[name]
                ax.add_patch(Polygon(pts[:, [i, j]], closed=True, fill=False, ls=":", ec="0.4", lw=1.2))
        if view == "side":
            pts = tail_down["tail"]
            ax.add_patch(Polygon(pts[:, [i, j]], closed=True, fill=False, ls=":", ec="0.4", lw=1.2))
        # fuselage: payload block and tail boom
        boom = np.array([[0.09, 0.0, 0.0], hinge["theta13"]])
        ax.plot(boom[:, i], boom[:, j], color="0.2", lw=2.5, solid_capstyle="round")
        block = np.array([[0.09, 0.02, 0.02], [0.09, -0.02, -0.02], [-0.08, -0.02, -0.02], [-0.08, 0.02, 0.02]])
        ax.add_patch(Polygon(block[:, [i, j]], closed=True, fc="0.6", ec="0.2", lw=1.0, alpha=0.8))
        for b, body in enumerate(vehicle.bodies):  # centres of mass
            c = r[b] + R[b] @ np.array(body.com)
            ax.plot(c[i], c[j], marker="o", ms=7, mfc="white", mec="k", zorder=5)
            ax.plot(c[i], c[j], marker="+", ms=7, color="k", zorder=6)
        for h in hinge.values():
            ax.plot(h[i], h[j], marker="s", ms=4, color=J, zorder=9)
        ax.tick_params(labelsize=7)
        ax.set_xlabel(f"{'xyz'[i]}$_0$ [m]", fontsize=8)
        ax.set_ylabel(f"{'xyz'[j]}$_0$ [m]", fontsize=8)

        def axis_arrow(name, length, label_at):
            h, a = hinge[name], axis[name]
            arrow(ax, (h[i], h[j]), (h[i] + length * a[i], h[j] + length * a[j]), J, lw=1.5, zorder=9)
            ax.annotate(f"$z$ of {name}", label_at, color=J, fontsize=8, ha="center", va="center",
                        xytext=label_at, textcoords="data")

        if view == "top":
            frame_axes(ax, i, j, 0.12, {0: (0.16, -0.03), 1: (0.035, 0.14)})
            ax.annotate("z$_0$ into the page", (0.2, 0.66), fontsize=8, color=AXIS_COLOURS[2], ha="right")
            axis_arrow("theta11", 0.16, (-0.10, 0.09))
            axis_arrow("theta12", 0.16, (0.12, -0.09))
            axis_arrow("theta13", 0.14, (-0.22, 0.2))
            axis_arrow("theta23", 0.12, (-0.38, -0.16))
            ax.set_xlim(-0.6, 0.25)
        elif view == "side":
            frame_axes(ax, i, j, 0.08, {0: (0.13, 0.0), 2: (0.0, 0.12)})
            ax.annotate("y$_0$ toward you", (0.16, 0.2), fontsize=8, color=AXIS_COLOURS[1], ha="right")
            axis_arrow("theta11", 0.12, (-0.05, -0.06))
            axis_arrow("theta12", 0.08, (0.11, -0.06))
            axis_arrow("theta23", 0.12, (-0.25, 0.06))
            arc_arrow(ax, hinge["theta13"][[i, j]], 0.17, 0.0, 0.38, J,
                      "+theta13: trailing edge down\n(axis y$_0$ toward you)", (-0.37, 0.17), flip_x=-1.0)
            ax.set_xlim(-0.6, 0.22)
            ax.set_ylim(0.25, -0.2)
        else:
            frame_axes(ax, i, j, 0.08, {1: (0.12, 0.0), 2: (0.0, 0.12)})
            ax.annotate("x$_0$ away from you", (0.6, 0.2), fontsize=8, color=AXIS_COLOURS[0], ha="right")
            arc_arrow(ax, hinge["theta11"][[i, j]], 0.42, 0.0, -0.46, J,
                      "+theta11: right tip up\n(axis -x$_0$, toward you)", (0.46, -0.33))
            arc_arrow(ax, hinge["theta12"][[i, j]], 0.42, 0.0, -0.46, J,
                      "+theta12: left tip up\n(axis +x$_0$, away)", (-0.46, -0.33), flip_x=-1.0)
            arc_arrow(ax, np.zeros(2), 0.13, 0.0, 0.45, J,
                      "+theta23: tail right side down\n(axis x of the tail pitch link)", (0.3, 0.17))
            ax.set_ylim(0.25, -0.42)
    fig.suptitle("Modified Slow Hawk at zero joint angles (grey; frames of the bodies at their joints); dotted: "
                 "wings at +0.5 rad, tail pitch at +0.35 rad.  ⊕ centres of mass, ■ joints, purple: joint axes "
                 "and positive rotations", fontsize=9)
    save_figure(fig, path, formats=("png",), dpi=130)


if __name__ == "__main__":
    draw(slow_hawk(), HERE / "conventions.png")
    print(f"wrote {HERE / 'conventions.png'}")
