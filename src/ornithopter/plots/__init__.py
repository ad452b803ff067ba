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
    memo = _TicksOnce(fig)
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
        memo.close()
        if engine is not None and fig.get_layout_engine() is not engine:
            fig.set_layout_engine(engine)
    return written


class _TicksOnce:
    """While a figure is saved, each axis computes its ticks once per state instead of at every query.

    Matplotlib computes an axis's tick positions and labels again whenever the
    layout or the drawing asks for them (the constrained layout's two passes
    query every axis, its spines and its aligned siblings: a dozen times per
    axis and file). Between two queries with the same view interval, the same
    axes box in pixels, the same figure resolution, scale, locators and
    formatters, and the same offset text of the (possibly shared) formatter,
    the answer cannot differ: those queries get the ticks of the previous one,
    and the files are byte for byte those computed without this. Applied to
    plain 2-D axes only, and only where Matplotlib computes ticks through
    ``Axis._update_ticks`` (every release since 3.0; otherwise nothing is
    changed); :meth:`close` restores the axes' own method.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    """

    def __init__(self, fig):
        self._axes = []
        for ax in fig.get_axes():
            if getattr(ax, "name", None) != "rectilinear":
                continue
            for axis in (ax.xaxis, ax.yaxis):
                if "_update_ticks" in vars(axis):   # already wrapped (a nested save)
                    continue
                if not callable(getattr(axis, "_update_ticks", None)):  # a Matplotlib without it: no memo
                    continue
                axis._update_ticks = self._wrap(fig, axis)
                self._axes.append(axis)

    @staticmethod
    def _wrap(fig, axis):
        compute = axis._update_ticks
        last: dict = {}

        def state():
            return (tuple(axis.get_view_interval()), tuple(axis.axes.bbox.bounds), fig.dpi,
                    axis.get_scale(), id(axis.major.locator), id(axis.major.formatter), id(axis.minor.locator),
                    id(axis.minor.formatter))

        def update_ticks():
            key = state()
            if last.get("key") == key and axis.major.formatter.get_offset() == last["offset"]:
                return list(last["ticks"])
            ticks = compute()
            last.update(key=key, ticks=list(ticks), offset=axis.major.formatter.get_offset())
            return ticks

        return update_ticks

    def close(self) -> None:
        for axis in self._axes:
            vars(axis).pop("_update_ticks", None)
        self._axes = []
