"""A flight's files: the figures drawn by two processes, the batched per-frame work of the page and the loads."""

from __future__ import annotations

import errno
import os
import sys
from pathlib import Path

import numpy as np
import pytest

from ornithopter import outputs
from ornithopter.kinematics import body_poses, tree_arrays
from ornithopter.rotations import quat_from_euler
from ornithopter.vehicle import slow_hawk


def _fig(label):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(2.0, 1.5), layout="constrained")
    ax = fig.add_subplot()
    ax.plot([0, 1, 2], [0, 1, 0])
    ax.set_title(label)
    return fig


def _jobs(folder, fail=()):
    """Five small figures; those in ``fail`` raise a disk-full error naming their file (after a partial write)."""
    def build(name):
        def make():
            if name in fail:
                (folder / f"{name}.png").write_bytes(b"partial")
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(folder / f"{name}.png"))
            return _fig(name)
        return make
    names = ["a", "b", "c", "d", "e"]
    return [(n, folder / f"{n}.png", build(n)) for n in names]


def test_the_figures_are_written_once_each_whether_drawn_by_two_processes_or_one(tmp_path, monkeypatch):
    par, ser = tmp_path / "par", tmp_path / "ser"
    par.mkdir(), ser.mkdir()
    can = outputs._can_fork()
    assert can == (sys.platform.startswith("linux") and len(os.sched_getaffinity(0)) > 1)
    with outputs._FigureWriter(_jobs(par)) as w:
        assert (w._proc is not None) == can
        w.finish()
    monkeypatch.setattr(outputs, "_can_fork", lambda: False)
    with outputs._FigureWriter(_jobs(ser)) as w:
        assert w._proc is None
        w.finish()
    for folder in (par, ser):
        assert sorted(p.name for p in folder.iterdir()) == sorted(f"{n}.{x}" for n in "abcde" for x in ("png", "svg"))
    for n in "abcde":   # the same pictures: PNG bytes equal (the SVG carries a date)
        assert (par / f"{n}.png").read_bytes() == (ser / f"{n}.png").read_bytes()


@pytest.mark.parametrize("fail", [("a",), ("d",), ("b", "e")])
def test_an_error_in_either_process_is_raised_as_the_first_figure_s_error(tmp_path, fail):
    with pytest.raises(OSError) as info:
        with outputs._FigureWriter(_jobs(tmp_path, fail)) as w:
            w.finish()
    first = min(fail)
    assert info.value.errno == errno.ENOSPC and info.value.filename == str(tmp_path / f"{first}.png")
    # no process is left behind and no temporary file either
    assert w._proc is None
    assert not [p for p in tmp_path.iterdir() if ".tmp" in p.name]


def test_an_error_in_the_block_ends_the_figures_process(tmp_path):
    with pytest.raises(RuntimeError, match="netCDF"):
        with outputs._FigureWriter(_jobs(tmp_path)) as w:
            proc = w._proc
            raise RuntimeError("netCDF failed")
    if proc is not None:
        assert not proc.is_alive() and w._proc is None


def test_the_figures_modules_are_imported_before_the_fork(tmp_path):
    with outputs._FigureWriter(_jobs(tmp_path)) as w:
        assert (w._proc is not None) == outputs._can_fork()
        if w._proc is not None:   # imported once, in this process, before it forked
            assert all(name in sys.modules for name in outputs._FIGURE_MODULES)
        w.finish()


def test_the_page_s_poses_of_all_frames_are_body_poses_frame_by_frame():
    veh = slow_hawk()
    tree = tree_arrays(veh)
    rng = np.random.default_rng(3)
    F = 40
    r = rng.normal(size=(F, 3))
    q = np.array([quat_from_euler(*e) for e in rng.uniform(-1.0, 1.0, size=(F, 3))])
    th = rng.uniform(-0.8, 0.8, size=(F, tree.n))
    R_all, r_all = body_poses(tree, np.concatenate([r, q, th], axis=1))   # as viewer.scene_data calls it
    for k in range(F):
        R_k, r_k = body_poses(tree, np.concatenate([r[k], q[k], th[k]]))
        np.testing.assert_allclose(R_all[k], R_k, rtol=0, atol=1e-15)
        np.testing.assert_allclose(r_all[k], r_k, rtol=0, atol=1e-15)


def test_surface_loads_are_the_strip_sums_sample_by_sample(paper_setup, paper_run):
    from ornithopter.sim.dataset import surface_load_history

    res = paper_run
    forces = paper_setup.aero
    names, F, M, P = surface_load_history(res, forces)
    assert F.shape == M.shape == P.shape == (res.t.size, len(names), 3)
    for k in (0, res.t.size // 3, res.t.size - 1):
        xk = res.xf[k] if res.xf.shape[1] else None
        out = forces.evaluate(float(res.t[k]), res.p[k], res.v[k], xk)
        for s, sl in enumerate(out.strips.slices):
            np.testing.assert_allclose(F[k, s], out.force_0[sl].sum(axis=0), rtol=1e-14, atol=1e-15)
            np.testing.assert_allclose(M[k, s], out.moment_0[sl].sum(axis=0), rtol=1e-14, atol=1e-15)
            w = np.linalg.norm(out.force_0[sl], axis=1)
            np.testing.assert_allclose(P[k, s], (w @ out.position_0[sl]) / w.sum(), rtol=1e-14, atol=1e-15)


@pytest.fixture(scope="module")
def short_flight():
    """0.3 s of the paper's case from the cycle-averaged guess (no trim)."""
    from ornithopter.flight import fly

    return fly(duration=0.3, do_trim=False, floquet=False, workers=1)


def test_a_flight_s_files_need_neither_xarray_nor_dask_and_hold_what_xarray_writes(short_flight, tmp_path, monkeypatch):
    import xarray as xr

    from ornithopter import viewer
    from ornithopter.sim.dataset import read_netcdf, write_netcdf

    run = short_flight
    with monkeypatch.context() as m:   # an import of either fails here
        for name in ("xarray", "dask", "dask.array", "dask.distributed"):
            m.setitem(sys.modules, name, None)
        paths = outputs.save_flight(run, tmp_path / "run")
    # the netCDF file: what the xarray dataset of the flight gives, written by xarray
    ref = write_netcdf(run.to_xarray(), tmp_path / "xarray.nc")
    xr.testing.assert_identical(read_netcdf(paths["netcdf"]).drop_attrs(deep=False),
                                read_netcdf(ref).drop_attrs(deep=False))
    got, want = read_netcdf(paths["netcdf"]).attrs, read_netcdf(ref).attrs
    for key in ("history", "wall_time_s"):
        assert key in got
        got.pop(key), want.pop(key)
    assert got == want
    # the 3-D view: the page drawn from the xarray dataset, byte for byte
    page = viewer.save_html(tmp_path / "page.html", run.to_xarray(), run.setup.vehicle)
    assert paths["view"].read_bytes() == page.read_bytes()


def test_save_figure_draws_each_axis_s_ticks_once_per_state_and_the_files_are_unchanged(short_flight, tmp_path):
    """The figures of a flight saved by save_figure (ticks computed once per axis state) are those Matplotlib
    draws by itself: the PNG byte for byte, the SVG apart from its date and random ids."""
    import re

    import matplotlib.axis

    from ornithopter.plots import save_figure
    from ornithopter.plots.flight import plot_flight_path, plot_joints, plot_longitudinal
    from ornithopter.plots.plausibility import plot_plausibility

    run = short_flight
    builders = {"path": lambda: plot_flight_path(run.result, run.setup.vehicle),
                "longitudinal": lambda: plot_longitudinal(run.result), "joints": lambda: plot_joints(run.result),
                "plausibility": lambda: plot_plausibility(run.plausibility)}

    def strip(svg: bytes) -> bytes:
        return re.sub(rb'<dc:date>.*?</dc:date>|id="[^"]*"|url\(#[^)]*\)|xlink:href="#[^"]*"', b"", svg)

    computed = []
    original = matplotlib.axis.Axis._update_ticks

    def counting(self):
        computed.append(self)
        return original(self)

    for name, build in builders.items():
        fig = build()
        n_axes = 2 * len(fig.get_axes())
        computed.clear()
        matplotlib.axis.Axis._update_ticks = counting
        try:
            png, svg = save_figure(fig, tmp_path / f"{name}.png")
        finally:
            matplotlib.axis.Axis._update_ticks = original
        assert not [a for ax in fig.get_axes() for a in (ax.xaxis, ax.yaxis) if "_update_ticks" in vars(a)]
        if name != "path":   # stacked axes: two layout passes and two drawings, not a dozen queries an axis
            assert len(computed) <= 4 * n_axes, (name, len(computed), n_axes)
        ref = build()   # Matplotlib by itself: PNG, then the SVG on the PNG's layout, as save_figure does
        ref.savefig(tmp_path / f"{name}_ref.png", dpi=150)
        ref.set_layout_engine("none")
        ref.savefig(tmp_path / f"{name}_ref.svg")
        assert png.read_bytes() == (tmp_path / f"{name}_ref.png").read_bytes(), name
        assert strip(svg.read_bytes()) == strip((tmp_path / f"{name}_ref.svg").read_bytes()), name
