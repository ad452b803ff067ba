"""Where the view's flight comes from: a run folder, a trajectory dataset, a simulation result or a
flight run, turned into one ``(dataset, vehicle)`` pair (:func:`flight_dataset`) for the page and the render."""

from __future__ import annotations

from pathlib import Path

from ..errors import InputError
from .scene import vehicle_from_dataset

__all__ = ["open_run"]


def open_run(path):
    """The trajectory dataset of a run folder (or of a ``trajectory.nc`` file).

    Raises
    ------
    InputError
        When the folder has no ``trajectory.nc`` or the file is not a trajectory.
    """
    from ..sim.dataset import read_netcdf

    path = Path(path)
    nc = path / "trajectory.nc" if path.is_dir() else path
    if not nc.is_file():
        where = f"folder {path}" if path.is_dir() else str(path)
        raise InputError.rule_only("", f"no trajectory.nc in {where} (write one with `ornithopter simulate` or "
                         "SimResult.to_netcdf)", file=str(path))
    try:
        ds = read_netcdf(nc)
    except (OSError, ValueError) as exc:
        raise InputError.rule_only("", f"cannot read the netCDF file ({exc})", file=str(nc)) from None
    missing = [k for k in ("position", "attitude_quaternion", "joint_angle", "altitude", "pitch") if k not in ds]
    if missing:
        raise InputError.rule_only(missing[0], "not an ornithopter trajectory (variable missing)", file=str(nc))
    ds.attrs["_file"] = str(nc)
    return ds


def flight_dataset(source, vehicle=None, *, forces=None, wind_i=None):
    """``(dataset, vehicle)`` of a flight given in any of the accepted forms.

    Parameters
    ----------
    source : FlightRun, SimResult, xarray.Dataset, TrajectoryData, or path
        A flight run (its vehicle, aerodynamics and wind are used), a
        simulation result (give ``vehicle``; ``forces`` adds the force
        arrows), a trajectory dataset (an :class:`xarray.Dataset` or a
        :class:`~ornithopter.sim.dataset.TrajectoryData`), or a run folder /
        ``trajectory.nc``.
    vehicle : Vehicle, optional
        Needed for a SimResult; for a dataset it replaces the stored one.
    forces : aerodynamic model, optional
        For a SimResult: the force model, for the per-surface arrows.
    wind_i : (3,) array_like [m/s], optional
        For a SimResult without force model: the wind, for the airspeed.

    Returns
    -------
    dataset : xarray.Dataset or TrajectoryData
        The dataset given or read; for a flight run or a simulation result, its
        :func:`~ornithopter.sim.dataset.trajectory_data` (the same variables;
        the page and the render read either).
    vehicle : Vehicle
    """
    from ..sim.dataset import TrajectoryData, trajectory_data

    if isinstance(source, (str, Path)):
        source = open_run(source)
    if isinstance(source, TrajectoryData) or _is_xarray_dataset(source):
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
        ds = trajectory_data(run.result, vehicle=vehicle, forces=run.setup.aero if forces is None else forces,
                             scenario=run.scenario, wind_i=run.scenario.wind)
        return ds, vehicle
    if hasattr(source, "p") and hasattr(source, "t"):  # a SimResult
        if vehicle is None:
            raise TypeError("a SimResult needs its vehicle: flight_html(result, vehicle)")
        return trajectory_data(source, vehicle=vehicle, forces=forces, wind_i=wind_i), vehicle
    raise TypeError(f"cannot draw a {type(source).__name__}: give a FlightRun, SimResult, Dataset or run folder")


def _is_xarray_dataset(obj) -> bool:
    """Whether ``obj`` is an :class:`xarray.Dataset` (without importing xarray when it was never imported)."""
    import sys

    xr = sys.modules.get("xarray")
    return xr is not None and isinstance(obj, xr.Dataset)
