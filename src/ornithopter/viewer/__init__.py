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
of a run folder or of its ``trajectory.nc``. Frames: see :mod:`.frames`;
shapes: see :mod:`.shapes`.
"""

from __future__ import annotations

from pathlib import Path

from ..errors import InputError
from .frames import NED_TO_SCENE, ned_to_scene, rotation_to_scene, scene_quaternion, threejs_quaternion
from .html import THREE_VERSION, render_page, three_js_source, write_page
from .scene import DEFAULT_MAX_FRAMES, scene_data, vehicle_from_dataset

__all__ = [
    "flight_dataset",
    "flight_html",
    "save_html",
    "save_video",
    "open_run",
    "scene_data",
    "vehicle_from_dataset",
    "NED_TO_SCENE",
    "ned_to_scene",
    "rotation_to_scene",
    "scene_quaternion",
    "threejs_quaternion",
    "render_page",
    "three_js_source",
    "THREE_VERSION",
    "DEFAULT_MAX_FRAMES",
]


def open_run(path):
    """The trajectory dataset of a run folder (or of a ``trajectory.nc`` file).

    Raises
    ------
    InputError
        When the folder has no ``trajectory.nc`` or the file is not a trajectory.
    """
    import xarray as xr

    path = Path(path)
    nc = path / "trajectory.nc" if path.is_dir() else path
    if not nc.is_file():
        where = f"folder {path}" if path.is_dir() else str(path)
        raise InputError("", InputError._NO_VALUE,
                         f"no trajectory.nc in {where} (write one with `ornithopter simulate` or "
                         "SimResult.to_netcdf)", file=str(path))
    try:
        with xr.open_dataset(nc, engine="netcdf4") as ds:
            ds = ds.load()
    except (OSError, ValueError) as exc:
        raise InputError("", InputError._NO_VALUE, f"cannot read the netCDF file ({exc})", file=str(nc)) from None
    missing = [k for k in ("position", "attitude_quaternion", "joint_angle", "altitude", "pitch") if k not in ds]
    if missing:
        raise InputError(missing[0], InputError._NO_VALUE,
                         "not an ornithopter trajectory (variable missing)", file=str(nc))
    ds.attrs["_file"] = str(nc)
    return ds


def flight_dataset(source, vehicle=None, *, forces=None, wind_i=None):
    """``(dataset, vehicle)`` of a flight given in any of the accepted forms.

    Parameters
    ----------
    source : FlightRun, SimResult, xarray.Dataset, or path
        A flight run (its vehicle, aerodynamics and wind are used), a
        simulation result (give ``vehicle``; ``forces`` adds the force
        arrows), a trajectory dataset, or a run folder / ``trajectory.nc``.
    vehicle : Vehicle, optional
        Needed for a SimResult; for a dataset it replaces the stored one.
    forces : aerodynamic model, optional
        For a SimResult: the force model, for the per-surface arrows.
    wind_i : (3,) array_like [m/s], optional
        For a SimResult without force model: the wind, for the airspeed.
    """
    import xarray as xr

    from ..sim.dataset import result_to_dataset

    if isinstance(source, (str, Path)):
        source = open_run(source)
    if isinstance(source, xr.Dataset):
        file = source.attrs.get("_file", "<dataset>")
        if vehicle is None:
            vehicle = vehicle_from_dataset(source, file=file)
        else:
            from .scene import check_joints

            check_joints(source, vehicle, file=file)
        return source, vehicle
    if hasattr(source, "result") and hasattr(source, "setup"):  # a FlightRun
        run = source
        vehicle = run.setup.vehicle if vehicle is None else vehicle
        ds = result_to_dataset(run.result, vehicle=vehicle, forces=run.setup.aero if forces is None else forces,
                               scenario=run.scenario, wind_i=run.scenario.wind)
        return ds, vehicle
    if hasattr(source, "p") and hasattr(source, "t"):  # a SimResult
        if vehicle is None:
            raise TypeError("a SimResult needs its vehicle: flight_html(result, vehicle)")
        return result_to_dataset(source, vehicle=vehicle, forces=forces, wind_i=wind_i), vehicle
    raise TypeError(f"cannot draw a {type(source).__name__}: give a FlightRun, SimResult, Dataset or run folder")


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
