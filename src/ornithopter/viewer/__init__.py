"""The flight in 3-D: a self-contained offline HTML page (three.js) and a short GIF/MP4 render.

.. code-block:: python

    import ornithopter as orn
    from ornithopter import viewer

    run = orn.fly(duration=2.0)
    viewer.save_html("flight.html", run)                  # open it in any browser, offline
    viewer.save_video("flight.gif", run, duration=1.0)    # or .mp4 (needs the 'video' extra)

Both read a trajectory dataset (:meth:`ornithopter.sim.SimResult.to_xarray`,
the content of ``trajectory.nc``); they accept a :class:`~ornithopter.flight.FlightRun`,
a :class:`~ornithopter.sim.SimResult` with its vehicle, a dataset, or the path
of a run folder or of its ``trajectory.nc`` (:mod:`.sources`). Frames: see
:mod:`.frames`; shapes: see :mod:`.shapes`.
"""

from __future__ import annotations

from pathlib import Path

from .frames import NED_TO_SCENE, ned_to_scene, rotation_to_scene, scene_quaternion, threejs_quaternion
from .html import THREE_VERSION, render_page, three_js_source, write_page
from .scene import DEFAULT_MAX_FRAMES, scene_data, vehicle_from_dataset
from .sources import flight_dataset, open_run

__all__ = ["flight_html", "save_html", "save_video", "open_run"]


def flight_html(source, vehicle=None, *, forces=None, wind_i=None, title: str | None = None,
                show_forces: bool = True, max_frames: int = DEFAULT_MAX_FRAMES) -> str:
    """The self-contained HTML page of the 3-D flight view.

    Parameters
    ----------
    source, vehicle, forces, wind_i
        As :func:`flight_dataset`.
    title : str, optional
        Page title (default: the dataset's).
    show_forces : bool
        Draw the per-surface aerodynamic force arrows (when the data has them).
    max_frames : int
        Longer runs are thinned evenly to this many frames.

    Returns
    -------
    str
        The page: three.js, the data and the app inlined; no network request.
    """
    ds, vehicle = flight_dataset(source, vehicle, forces=forces, wind_i=wind_i)
    return render_page(scene_data(ds, vehicle, title=title, forces=show_forces, max_frames=max_frames))


def save_html(path, source, vehicle=None, **options) -> Path:
    """Write :func:`flight_html` to ``path`` (atomically); returns the path. Options as :func:`flight_html`."""
    from .._files import atomic_write_text

    path = Path(path)
    atomic_write_text(path, flight_html(source, vehicle, **options))
    return path


def save_video(path, source, vehicle=None, **options) -> Path:
    """Render the flight to a GIF or MP4 (by the suffix of ``path``); see :func:`ornithopter.viewer.video.save_video`."""
    from .video import save_video as _save

    return _save(path, source, vehicle, **options)
