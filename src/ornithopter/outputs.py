"""The files of a run: trajectory (CSV, NPZ, netCDF), ``summary.json``, figures and the 3-D view.

This layer sits above the flight, the plots and the viewer: results and flights
never write figures or pages themselves.

.. code-block:: python

    from ornithopter.flight import fly
    from ornithopter.outputs import save_flight
    paths = save_flight(fly(), "out")       # trajectory.*, summary.json, figures, flight.html, manifest.json
                                            # (and sensors.csv for a scenario with [sensors])
"""

from __future__ import annotations

from pathlib import Path

from ._files import atomic_write_text
from .results import prepare_output, result_set, to_json

__all__ = ["save_flight"]

#: The figures of a flight, by file stem.
FIGURES = ("flight_path", "longitudinal", "lateral", "joints")


def save_flight(run, folder, *, figures: bool = True) -> dict[str, Path]:
    """Write a flight's trajectory (CSV + NPZ + netCDF), ``summary.json``, figures and 3-D view into ``folder``.

    The files form one result set (:mod:`ornithopter.results`): written into a
    staging folder, moved into place, and sealed by ``manifest.json``; the
    previous flight's set in ``folder`` is replaced as a whole.

    Parameters
    ----------
    run : FlightRun
    folder : path-like
    figures : bool
        Also the figures (PNG + SVG) and ``flight.html``.

    Returns
    -------
    dict of str to Path
        The files written, by kind (``trajectory``, ``summary``, ``netcdf``, figures, ``view``, and
        ``sensors`` — ``sensors.csv``, the readings of the scenario's ``[sensors]`` — when it has any).

    Raises
    ------
    InputError
        ``folder`` is a file, passes through one, or cannot be created or written.
    """
    folder = prepare_output(folder, option="folder")
    with result_set(folder, "simulate", inputs={"scenario": run.scenario.source,
                                                "vehicle": run.scenario.vehicle_source}) as stage:
        staged = _write(run, stage, figures)
    return {k: folder / Path(p).relative_to(stage) for k, p in staged.items()}


def _sensor_table(run) -> dict:
    """The readings of a flight's ``[sensors]`` (:meth:`ornithopter.sensors.Sensors.measure`), seeded by the scenario."""
    from .sensors import Sensors

    return Sensors.from_dict(run.scenario.sensors).measure(run.result, gravity=run.setup.model.gravity)


def _write_sensors(run, path: Path) -> Path:
    import io

    import numpy as np

    cols = _sensor_table(run)
    buf = io.StringIO()
    np.savetxt(buf, np.column_stack(list(cols.values())), delimiter=",", header=",".join(cols), comments="",
               fmt="%.10g")
    atomic_write_text(path, buf.getvalue())
    return path


def _write(run, folder: Path, figures: bool) -> dict[str, Path]:
    from .sim.dataset import write_netcdf

    paths = dict(run.result.save(folder))
    dataset = run.to_xarray()
    paths["netcdf"] = write_netcdf(dataset, folder / "trajectory.nc")
    if run.scenario.sensors is not None:
        paths["sensors"] = _write_sensors(run, folder / "sensors.csv")
    spath = folder / "summary.json"
    atomic_write_text(spath, to_json(run.summary(), indent=2) + "\n")
    paths["summary"] = spath
    if figures:
        from .plots import save_figure
        from .plots.flight import plot_flight_path, plot_joints, plot_lateral, plot_longitudinal
        from .plots.plausibility import plot_plausibility
        from .viewer import save_html

        figs = {
            "flight_path": plot_flight_path(run.result, run.setup.vehicle),
            "longitudinal": plot_longitudinal(run.result),
            "lateral": plot_lateral(run.result),
            "joints": plot_joints(run.result),
            "plausibility": plot_plausibility(run.plausibility),
        }
        for name, fig in figs.items():
            p = folder / f"{name}.png"
            save_figure(fig, p)
            paths[name] = p
        paths["view"] = save_html(folder / "flight.html", dataset, run.setup.vehicle)
    return paths
