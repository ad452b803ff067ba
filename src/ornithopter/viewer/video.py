"""A short GIF or MP4 of the flight, for slides: the 3-D view's bodies drawn by Matplotlib.

Frames are drawn with Matplotlib's 3-D axes (Agg, no display needed) in the axes

    X = north, Y = west, Z = up          (``NED_TO_PLOT``, a proper rotation of NED)

with the camera following the fuselage from behind and to the left, the path
as a trail and the same readout as the page (time, altitude, airspeed,
pitch). A GIF is written with Pillow; an MP4 (H.264) with the ffmpeg binary
that the ``imageio-ffmpeg`` wheel carries (``pip install "ornithopter[video]"``):
nothing is downloaded at run time.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import InputError
from ..kinematics import body_poses, tree_arrays
from .shapes import vehicle_shapes

__all__ = ["save_video"]

#: (3, 3) ndarray: NED components to the plot's (north, west, up) components.
NED_TO_PLOT = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]])
NED_TO_PLOT.setflags(write=False)

#: File suffixes :func:`save_video` writes.
VIDEO_SUFFIXES = (".gif", ".mp4")

_WIDTH, _HEIGHT, _DPI = 800, 448, 100   # pixels (multiples of 16 for H.264)


def _ellipsoid_points(radii, axes, center, n: int = 14) -> np.ndarray:
    u = np.linspace(0.0, 2.0 * np.pi, n)
    w = np.linspace(0.0, np.pi, n // 2 + 1)
    unit = np.stack([np.outer(np.cos(u), np.sin(w)), np.outer(np.sin(u), np.sin(w)),
                     np.outer(np.ones_like(u), np.cos(w))], axis=-1)
    return np.asarray(center) + (unit * np.asarray(radii)) @ np.asarray(axes).T


def render_frames(ds, vehicle, *, fps: float = 25.0, speed: float = 0.25, duration: float | None = None,
                  start: float | None = None, forces: bool = True):
    """Yield RGB frames ``(448, 800, 3) uint8`` of the flight.

    Parameters
    ----------
    ds : xarray.Dataset or TrajectoryData
        A trajectory dataset (``SimResult.to_xarray`` layout, or its
        :class:`~ornithopter.sim.dataset.TrajectoryData`).
    vehicle : Vehicle
    fps : float [1/s]
        Frames per second of the video.
    speed : float [-]
        Simulated seconds per video second (0.25: four times slower than real time).
    duration : float [s], optional
        Simulated time to render (default: up to 1 s, from ``start``).
    start : float [s], optional
        First simulated instant (default: the start of the run).
    forces : bool
        Draw the per-surface force arrows when the dataset has them.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    t_all = np.asarray(ds["time"].values, dtype=float)
    t0 = t_all[0] if start is None else float(start)
    t_end = t_all[-1] if duration is None else min(t_all[-1], t0 + float(duration))
    if duration is None:
        t_end = min(t_end, t0 + 1.0)
    n = max(1, int(np.floor((t_end - t0) / speed * fps + 1e-9)) + 1)
    times = t0 + np.arange(n) * speed / fps
    r = np.asarray(ds["position"].values, dtype=float)
    q = np.asarray(ds["attitude_quaternion"].values, dtype=float)
    th = np.asarray(ds["joint_angle"].values, dtype=float)
    alt = np.asarray(ds["altitude"].values, dtype=float)
    pitch = np.asarray(ds["pitch"].values, dtype=float)
    airspeed = np.asarray(ds["airspeed"].values, dtype=float) if "airspeed" in ds else None
    has_forces = forces and "surface_force" in ds and ds.sizes.get("surface", 0) > 0
    tree = tree_arrays(vehicle)
    shapes = vehicle_shapes(vehicle)
    span = max((np.ptp(np.asarray(s["vertices"])[:, 1]) for sh in shapes for s in sh["surfaces"]), default=0.5)
    span = max(span * 1.7, 0.3)
    weight = vehicle.total_mass * 9.80665
    path_plot = r @ NED_TO_PLOT.T
    colors = ["#59636e"] + ["#e07b28" if "tail" in sh["name"].lower() else "#2f78c4" for sh in shapes[1:]]

    fig = Figure(figsize=(_WIDTH / _DPI, _HEIGHT / _DPI), dpi=_DPI)
    canvas = FigureCanvasAgg(fig)
    for t in times:
        k = int(np.clip(np.searchsorted(t_all, t, side="right") - 1, 0, t_all.size - 1))
        k1 = min(k + 1, t_all.size - 1)
        a = 0.0 if k1 == k else (t - t_all[k]) / (t_all[k1] - t_all[k])
        qk = q[k] + a * (q[k1] - q[k])
        p = np.concatenate([r[k] + a * (r[k1] - r[k]), qk / np.linalg.norm(qk), th[k] + a * (th[k1] - th[k])])
        R_ib, r_ib = body_poses(tree, p)
        R_pb = NED_TO_PLOT @ R_ib
        x_pb = r_ib @ NED_TO_PLOT.T
        fig.clear()
        ax = fig.add_axes((0.0, 0.0, 1.0, 1.0), projection="3d")
        for b, sh in enumerate(shapes):
            for s in sh["surfaces"]:
                V = x_pb[b] + np.asarray(s["vertices"]) @ R_pb[b].T
                tris = [V[f] for f in s["faces"]]
                ax.add_collection3d(Poly3DCollection(tris, facecolor=colors[b], edgecolor="none", alpha=0.9))
            if sh["ellipsoid"]:
                e = sh["ellipsoid"]
                qx, qy, qz, qw = e["quaternion"]
                from ..rotations import quat_to_matrix

                pts = _ellipsoid_points(e["radii"], quat_to_matrix([qw, qx, qy, qz]), e["center"])
                P = x_pb[b] + pts @ R_pb[b].T
                ax.plot_surface(P[..., 0], P[..., 1], P[..., 2], color=colors[b], linewidth=0, shade=True)
            if sh["link"]:
                par = sh["parent"]
                L = x_pb[par] + np.asarray(sh["link"]) @ R_pb[par].T
                ax.plot(L[:, 0], L[:, 1], L[:, 2], color="#3b4350", lw=1.5)
        ax.plot(path_plot[:k + 1, 0], path_plot[:k + 1, 1], path_plot[:k + 1, 2], color="#b0306a", lw=1.2)
        if has_forces:
            F0 = np.asarray(ds["surface_force"].values[k], dtype=float)
            P0 = np.asarray(ds["surface_force_point"].values[k], dtype=float)
            R0 = R_ib[0]
            o = (r_ib[0] + P0 @ R0.T) @ NED_TO_PLOT.T
            d = (F0 @ R0.T) @ NED_TO_PLOT.T * (0.25 * span / weight)
            ax.quiver(o[:, 0], o[:, 1], o[:, 2], d[:, 0], d[:, 1], d[:, 2], color="#c62828", lw=1.5,
                      arrow_length_ratio=0.15)
        c = x_pb[0]
        h = span / 2
        ax.set_xlim(c[0] - h, c[0] + h)
        ax.set_ylim(c[1] - h, c[1] + h)
        ax.set_zlim(c[2] - h * 0.56, c[2] + h * 0.56)
        ax.set_box_aspect((1.0, 1.0, 0.56), zoom=1.25)
        ax.view_init(elev=25, azim=-125)
        ax.set_axis_off()
        V = "n/a" if airspeed is None else f"{airspeed[k] + a * (airspeed[k1] - airspeed[k]):.2f} m/s"
        fig.text(0.02, 0.95, f"t = {t:.3f} s   h = {alt[k]:.2f} m   airspeed {V}   pitch "
                 f"{np.degrees(pitch[k]):.1f}°   ({speed:g}× real time)", fontsize=10, family="monospace")
        fig.text(0.98, 0.03, f"{vehicle.name} - ornithopter", ha="right", fontsize=8, color="#555555")
        canvas.draw()
        yield np.asarray(canvas.buffer_rgba())[..., :3].copy()


def save_video(path, source, vehicle=None, *, fps: float = 25.0, speed: float = 0.25,
               duration: float | None = None, start: float | None = None, forces: bool = True) -> Path:
    """Render the flight to ``path``: a GIF (``.gif``, Pillow) or an MP4 (``.mp4``, H.264 via imageio-ffmpeg).

    Parameters
    ----------
    path : str or PathLike
        Output file; the suffix picks the format.
    source, vehicle
        As :func:`ornithopter.viewer.sources.flight_dataset` (a FlightRun, a SimResult
        with its vehicle, a dataset or a run folder).
    fps, speed, duration, start, forces
        As :func:`render_frames`.

    Returns
    -------
    Path
        The written file (written atomically).

    Raises
    ------
    InputError
        For an unknown suffix or non-positive ``fps``, ``speed`` or ``duration``.
    ImportError
        For ``.mp4`` without the ``imageio-ffmpeg`` package.
    """
    from .._files import atomic_path
    from .sources import flight_dataset

    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in VIDEO_SUFFIXES:
        raise InputError("video", str(path), f"the file name must end in one of {', '.join(VIDEO_SUFFIXES)}")
    for key, val in (("fps", fps), ("speed", speed), ("duration", duration)):
        if val is not None and not (np.isfinite(val) and val > 0):
            raise InputError(key, val, "must be a positive number")
    writer = None
    if suffix == ".mp4":
        try:
            import imageio_ffmpeg
        except ImportError as exc:
            raise ImportError('MP4 output needs imageio-ffmpeg: pip install "ornithopter[video]" '
                              "(or write a .gif)") from exc
        writer = imageio_ffmpeg
    ds, vehicle = flight_dataset(source, vehicle)
    frames = render_frames(ds, vehicle, fps=fps, speed=speed, duration=duration, start=start, forces=forces)
    with atomic_path(path) as tmp:
        if writer is None:
            from PIL import Image

            images = [Image.fromarray(f).quantize(colors=128, method=Image.Quantize.MEDIANCUT) for f in frames]
            images[0].save(tmp, save_all=True, append_images=images[1:], duration=int(round(1000 / fps)),
                           loop=0, optimize=True)
        else:
            gen = writer.write_frames(str(tmp), (_WIDTH, _HEIGHT), fps=float(fps), codec="libx264",
                                      pix_fmt_out="yuv420p", quality=7, macro_block_size=16,
                                      output_params=["-movflags", "+faststart"])
            gen.send(None)
            for f in frames:
                gen.send(np.ascontiguousarray(f))
            gen.close()
    return path
