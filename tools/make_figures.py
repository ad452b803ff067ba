"""Regenerate the figures under docs/ (docs/figures/*.png and docs/images/flight-view.png).

Usage (from the repository root, with the test extras installed)::

    .venv/bin/python tools/make_figures.py                 # every figure, written into docs/
    .venv/bin/python tools/make_figures.py conventions gust_autopilot --output /tmp/figs
    .venv/bin/python tools/make_figures.py --list          # names, files and rough cost
    .venv/bin/python tools/make_figures.py paper_monte_carlo --study runs/mc   # from a finished sweep

``--output DIR`` writes ``DIR/figures/...`` and ``DIR/images/...`` instead of
docs/ (to compare before replacing). Each figure is drawn by the same code
that the documentation describes: the package's own commands and plots where a
command draws it (``ornithopter linearize``, ``ornithopter sweep --report``,
the browser test's screenshot), the scripts beside the figures otherwise.
Costs are for a 2-core machine.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"


def _load(path: Path):
    """Import a figure script beside the figures (docs/figures/make_*.py) as a module."""
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def conventions(out: Path, args) -> list[Path]:
    """docs/figures/conventions.png: frames, joint axes and positive rotations (docs/conventions.md)."""
    from ornithopter.vehicle import slow_hawk

    path = out / "figures" / "conventions.png"
    _load(DOCS / "figures" / "make_conventions_figure.py").draw(slow_hawk(), path)
    return [path]


def metrics_fit(out: Path, args) -> list[Path]:
    """docs/figures/metrics_fit.png (+ metrics_fit.json): the Wagner model's metrics fit (docs/identification.md)."""
    folder = out / "figures"
    _load(DOCS / "figures" / "make_metrics_fit_figure.py").main(folder)
    return [folder / "metrics_fit.png", folder / "metrics_fit.json"]


def floquet_multipliers(out: Path, args) -> list[Path]:
    """docs/figures/floquet_multipliers.png: ``ornithopter linearize``'s multipliers.png (docs/control.md)."""
    from ornithopter.cli import main

    with tempfile.TemporaryDirectory() as tmp:
        if main(["linearize", "--output", tmp, "--quiet"]) != 0:
            raise RuntimeError("ornithopter linearize failed")
        path = out / "figures" / "floquet_multipliers.png"
        shutil.copyfile(Path(tmp) / "multipliers.png", path)
    return [path]


def gust_autopilot(out: Path, args) -> list[Path]:
    """docs/figures/gust_autopilot.png: the gust_autopilot scenario, autopilot on (60 s) and off (20 s)."""
    from matplotlib.figure import Figure

    from ornithopter.flight import fly
    from ornithopter.plots import save_figure
    from ornithopter.scenario import load_scenario

    sc = load_scenario("gust_autopilot")
    runs = {"autopilot on": fly(sc, floquet=False).result,
            "autopilot off": fly(sc.replace(autopilot={**sc.autopilot, "enabled": False}), duration=20.0,
                                 floquet=False).result}
    fig = Figure(figsize=(7.7, 7.7))
    axes = fig.subplots(3, 1, sharex=True)
    gust_time = float(sc.to_dict()["gust"]["start_time"])
    for label, res in runs.items():
        axes[0].plot(res.t, res.altitude - res.altitude[0], label=label)   # no commands: h_cmd is the start
        axes[1].plot(res.t, res.euler[:, 1], label=label)
        axes[2].plot(res.t, res.euler[:, 2], label=label)
    axes[0].axvline(gust_time, color="0.6", ls=":")
    axes[0].set(ylabel="h − h_cmd [m]", ylim=(-3, 3))
    axes[0].legend(loc="upper right")
    axes[1].set(ylabel="pitch Θ [rad]", ylim=(-1, 1))
    axes[2].set(ylabel="roll Φ [rad]", xlabel="t [s]")
    fig.suptitle("gust_autopilot: 1 m/s 1-cosine up-gust at 10 s, light Dryden turbulence")
    fig.tight_layout()
    path = out / "figures" / "gust_autopilot.png"
    save_figure(fig, path, formats=("png",), dpi=100)
    return [path]


def paper_monte_carlo(out: Path, args) -> list[Path]:
    """docs/figures/paper_monte_carlo_{tornado,success_rate}.png: ``ornithopter sweep --report`` (docs/sweeps.md).

    Runs the 1000-case ``paper_monte_carlo`` study (about 10 min on 2 workers)
    unless ``--study`` names the folder of a finished run.
    """
    from ornithopter.cli import main

    with tempfile.TemporaryDirectory() as tmp:
        study = Path(args.study) if args.study else Path(tmp) / "mc"
        if not args.study and main(["sweep", "paper_monte_carlo", "--output", str(study), "--workers",
                                    str(args.workers), "--quiet"]) != 0:
            raise RuntimeError("ornithopter sweep paper_monte_carlo failed")
        report = Path(tmp) / "report"
        shutil.copytree(study, report, ignore=shutil.ignore_patterns("figures"))
        if main(["sweep", "--report", str(report), "--quiet"]) != 0:
            raise RuntimeError("ornithopter sweep --report failed")
        paths = []
        for name in ("tornado", "success_rate"):
            path = out / "figures" / f"paper_monte_carlo_{name}.png"
            shutil.copyfile(report / "figures" / f"{name}.png", path)
            paths.append(path)
    return paths


def flight_view(out: Path, args) -> list[Path]:
    """docs/images/flight-view.png: the browser test's screenshot of flight.html (docs/viewer.md).

    Needs Debian's chromium and chromium-driver (the test is skipped without them).
    """
    target = DOCS / "images" / "flight-view.png"
    path = out / "images" / "flight-view.png"
    keep = target.read_bytes() if target.exists() and path != target else None
    env = dict(os.environ, ORNITHOPTER_WRITE_SCREENSHOT="1")
    before = target.stat().st_mtime_ns if target.exists() else None
    try:
        subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-n", "0",
                        str(ROOT / "tests" / "test_viewer_browser.py")], cwd=ROOT, env=env, check=True)
        if not target.exists() or target.stat().st_mtime_ns == before:
            raise RuntimeError("the browser test wrote no screenshot (is chromium installed?)")
        if path != target:
            shutil.copyfile(target, path)
    finally:
        if keep is not None:
            target.write_bytes(keep)
    return [path]


#: name: (function, rough cost on 2 cores)
FIGURES = {
    "conventions": (conventions, "2 s"),
    "floquet_multipliers": (floquet_multipliers, "1 min"),
    "gust_autopilot": (gust_autopilot, "1 min"),
    "metrics_fit": (metrics_fit, "2-3 min"),
    "paper_monte_carlo": (paper_monte_carlo, "10 min (seconds with --study)"),
    "flight_view": (flight_view, "30 s, needs chromium"),
}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("names", nargs="*", metavar="NAME", help=f"figures to draw (default all: {', '.join(FIGURES)})")
    parser.add_argument("--output", type=Path, default=DOCS, help="folder holding figures/ and images/ (default docs/)")
    parser.add_argument("--study", help="paper_monte_carlo: the folder of a finished `ornithopter sweep` run")
    parser.add_argument("--workers", type=int, default=2, help="paper_monte_carlo: sweep workers (default 2)")
    parser.add_argument("--list", action="store_true", help="list the figures and exit")
    args = parser.parse_args(argv)
    if args.list:
        for name, (fun, cost) in FIGURES.items():
            print(f"{name:20s} {cost:32s} {fun.__doc__.splitlines()[0]}")
        return 0
    unknown = [n for n in args.names if n not in FIGURES]
    if unknown:
        parser.error(f"unknown figure {unknown[0]!r} (choose from {', '.join(FIGURES)})")
    os.environ.setdefault("MPLBACKEND", "Agg")
    out = args.output.resolve()
    for sub in ("figures", "images"):
        (out / sub).mkdir(parents=True, exist_ok=True)
    for name in args.names or list(FIGURES):
        for path in FIGURES[name][0](out, args):
            print(f"{name}: wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
