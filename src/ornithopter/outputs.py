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

import os
import sys
from pathlib import Path

from ._files import atomic_write_text
from .results import prepare_output, result_set, to_json

__all__ = ["preload", "save_flight"]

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


#: The modules both processes draw the figures with: imported before the figures' process is forked.
_FIGURE_MODULES = ("matplotlib.figure", "matplotlib.backends.backend_agg", "matplotlib.backends.backend_svg",
                   "ornithopter.plots", "ornithopter.plots.flight", "ornithopter.plots.plausibility")


def preload(*, figures: bool = True) -> None:
    """Import the modules :func:`save_flight` writes with (netCDF, the 3-D view and, with ``figures``, Matplotlib's).

    :func:`save_flight` imports them itself; a caller that waits anyway (for the parallel compile of a first
    run, :mod:`ornithopter.sim.precompile`) imports them meanwhile. The files written are the same.
    """
    import importlib

    names = ("netCDF4", "ornithopter.sim.dataset", "ornithopter.viewer", "multiprocessing")
    for name in (*names, *(_FIGURE_MODULES if figures else ())):
        importlib.import_module(name)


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


def _figure_jobs(run, folder: Path) -> list[tuple[str, Path, object]]:
    """The figures of a flight: (stem, PNG path, function building the figure), in the order they are listed."""
    from .plots.flight import plot_flight_path, plot_joints, plot_lateral, plot_longitudinal
    from .plots.plausibility import plot_plausibility

    builders = {
        "flight_path": lambda: plot_flight_path(run.result, run.setup.vehicle),
        "longitudinal": lambda: plot_longitudinal(run.result),
        "lateral": lambda: plot_lateral(run.result),
        "joints": lambda: plot_joints(run.result),
        "plausibility": lambda: plot_plausibility(run.plausibility),
    }
    return [(name, folder / f"{name}.png", build) for name, build in builders.items()]


def _write(run, folder: Path, figures: bool) -> dict[str, Path]:
    from .sim.dataset import trajectory_data, write_netcdf

    jobs = _figure_jobs(run, folder) if figures else []
    if figures:
        run.plausibility   # computed once, here, before the figures' process is forked (it draws them)
    # the figures (most of the run's output time) are drawn by a second process while this one writes the data
    # files and the 3-D view, then both take the figures that are left
    with _FigureWriter(jobs) as writer:
        paths = dict(run.result.save(folder))
        # the variables of run.to_xarray(), written by netCDF4 itself: no xarray (nor dask) import on this path
        dataset = trajectory_data(run.result, vehicle=run.setup.vehicle, forces=run.setup.aero, scenario=run.scenario,
                                  wind_i=run.scenario.wind)
        paths["netcdf"] = write_netcdf(dataset, folder / "trajectory.nc")
        if run.scenario.sensors is not None:
            paths["sensors"] = _write_sensors(run, folder / "sensors.csv")
        spath = folder / "summary.json"
        atomic_write_text(spath, to_json(run.summary(), indent=2) + "\n")
        paths["summary"] = spath
        if figures:
            from .viewer import save_html

            view = save_html(folder / "flight.html", dataset, run.setup.vehicle)
        writer.finish()
    paths.update({name: png for name, png, _ in jobs})
    if figures:
        paths["view"] = view
    return paths


def _can_fork() -> bool:
    """Whether a second process may be forked here: Linux, two cores or more, the main thread of a non-daemon process."""
    import multiprocessing
    import threading

    if not sys.platform.startswith("linux") or "fork" not in multiprocessing.get_all_start_methods():
        return False
    try:
        cores = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        cores = os.cpu_count() or 1
    return (cores > 1 and threading.current_thread() is threading.main_thread()
            and not multiprocessing.current_process().daemon)


class _FigureWriter:
    """Draw and save figures (PNG + SVG, :func:`ornithopter.plots.save_figure`) in this process and a forked one.

    Entering the block forks a process that draws the figures one after the other
    while the block's own work runs in this one; :meth:`finish` then draws, here,
    the figures that no process has taken yet and waits for the other. Each figure
    is taken by exactly one process (a shared counter), so each file is written
    once, atomically (a temporary name, then renamed). An error in either process
    is raised by :meth:`finish` (the one of the first figure in ``jobs`` order
    when both failed; an error of the other process carries a note naming the
    figure, or becomes a RuntimeError with its traceback when it cannot be
    pickled). Leaving
    the block with an exception ends the other process. Where no process can be
    forked (one core, not Linux, a thread other than the main one, a daemonic
    process) the figures are all drawn here by :meth:`finish`.

    Parameters
    ----------
    jobs : list of (str, Path, callable)
        Each figure's name, PNG path (the SVG beside it) and a function returning the figure.
    """

    def __init__(self, jobs):
        self.jobs = list(jobs)
        self._proc = None
        self._next = None   # the figure counter shared with the other process, when one was forked
        self._k = 0         # the counter when none was
        self._reader = None

    def __enter__(self):
        if len(self.jobs) > 1 and _can_fork():
            import importlib
            import multiprocessing

            for name in _FIGURE_MODULES:   # once, here, rather than in both processes
                importlib.import_module(name)

            ctx = multiprocessing.get_context("fork")
            self._next = ctx.Value("i", 0)
            self._reader, writer = ctx.Pipe(duplex=False)
            sys.stdout.flush()   # the forked process must not write this one's buffered output again
            sys.stderr.flush()
            self._proc = ctx.Process(target=self._child, args=(writer,), name="ornithopter-figures", daemon=True)
            self._proc.start()
            writer.close()
        return self

    def __exit__(self, kind, exc, tb):
        if self._proc is not None and kind is not None:
            self._stop()
        return False

    def _take(self) -> int:
        if self._next is None:
            k = self._k
            self._k = k + 1
            return k
        with self._next.get_lock():
            k = self._next.value
            self._next.value = k + 1
        return k

    def _work(self) -> tuple[int, BaseException] | None:
        """Draw figures until none is left; (index, error) of the first that failed, or None."""
        from .plots import save_figure

        while (k := self._take()) < len(self.jobs):
            name, png, build = self.jobs[k]
            try:
                save_figure(build(), png)
            except BaseException as exc:
                if self._next is not None:
                    with self._next.get_lock():
                        self._next.value = len(self.jobs)   # the other process takes no more
                return k, exc
        return None

    def _child(self, conn) -> None:
        import pickle
        import traceback

        failed = self._work()
        if failed is not None:
            k, exc = failed
            text = "".join(traceback.format_exception(exc))
            try:
                exc.add_note(f"(raised while writing {self.jobs[k][0]} in a second process)")
                data = pickle.dumps((k, exc))
                pickle.loads(data)
            except Exception:
                data = pickle.dumps((k, RuntimeError(f"writing {self.jobs[k][0]} failed in a second process:\n{text}")))
            conn.send_bytes(data)
        else:
            conn.send_bytes(b"")
        conn.close()

    def _stop(self) -> None:
        proc, self._proc = self._proc, None
        if proc.is_alive():
            proc.terminate()
        proc.join()
        self._reader.close()

    def finish(self) -> None:
        """Draw the figures not taken yet, wait for the other process, and raise the first error of either.

        Raises
        ------
        Exception
            The error of the first figure (in ``jobs`` order) that failed, in whichever process drew it.
        """
        import pickle

        failed = [f for f in (self._work(),) if f is not None]
        if self._proc is not None:
            try:
                data = self._reader.recv_bytes()
            except EOFError:   # it died without a word (killed)
                code = self._proc.exitcode
                data = pickle.dumps((len(self.jobs), RuntimeError(
                    f"the process drawing the figures ended unexpectedly (exit status {code})")))
            finally:
                self._stop()
            if data:
                failed.append(pickle.loads(data))
        if failed:
            raise min(failed, key=lambda f: f[0])[1]
