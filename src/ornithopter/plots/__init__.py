"""Figures (PNG and SVG) of the library's results.

Every plotting function builds a :class:`matplotlib.figure.Figure` directly,
without :mod:`matplotlib.pyplot`, so figures render on machines with no
display (the Agg canvas) and never open windows. Results never import this
package: it reads them (``plot(result, "longitudinal")``, ``plot(run, "path")``
for a :class:`~ornithopter.flight.FlightRun`).
"""

from __future__ import annotations

from pathlib import Path

from .._files import atomic_path

__all__ = ["save_figure", "plot"]

#: Kinds of :func:`plot`.
PLOT_KINDS = ("longitudinal", "lateral", "joints", "path")


def plot(result, kind: str = "longitudinal", **kwargs):
    """Figure of a simulation's histories.

    Parameters
    ----------
    result : SimResult or FlightRun
        A flight's result; a FlightRun also gives its vehicle to the ``path`` figure.
    kind : {"longitudinal", "lateral", "joints", "path"}
        State histories (longitudinal or lateral), joint tracking, torque and
        power, or the side-view flight path (``vehicle=`` adds silhouettes).
    **kwargs
        Options of the plotting function of that kind (:mod:`ornithopter.plots.flight`).

    Returns
    -------
    matplotlib.figure.Figure
    """
    from . import flight

    funcs = {"longitudinal": flight.plot_longitudinal, "lateral": flight.plot_lateral,
             "joints": flight.plot_joints, "path": flight.plot_flight_path}
    if kind not in funcs:
        raise ValueError(f"kind must be one of {list(PLOT_KINDS)}, got {kind!r}")
    if hasattr(result, "result") and hasattr(result, "setup"):  # a FlightRun
        if kind == "path":
            kwargs.setdefault("vehicle", result.setup.vehicle)
        result = result.result
    return funcs[kind](result, **kwargs)


def save_figure(fig, path, *, formats=("png", "svg"), dpi: int = 150) -> list[Path]:
    """Save ``fig`` atomically as ``path`` with each suffix in ``formats``.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    path : str or os.PathLike
        Output path; its suffix (if any) is replaced by each format.
    formats : sequence of str
        File formats, e.g. ``("png", "svg")``.
    dpi : int
        Resolution of raster formats [dots per inch].

    Returns
    -------
    list of Path
        The files written.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    if fig.canvas is None or type(fig.canvas).__name__ == "FigureCanvasBase":
        FigureCanvasAgg(fig)
    base = Path(path).with_suffix("")
    written = []
    engine = fig.get_layout_engine()
    try:
        for i, fmt in enumerate(formats):
            out = base.with_suffix(f".{fmt}")
            with atomic_path(out) as tmp:
                fig.savefig(tmp, format=fmt, dpi=dpi)
            written.append(out)
            if i == 0 and engine is not None:
                # the layout the first format computed serves the others (it is in figure coordinates): the
                # constrained layout is not solved again for every file
                fig.set_layout_engine("none")
    finally:
        if engine is not None and fig.get_layout_engine() is not engine:
            fig.set_layout_engine(engine)
    return written
