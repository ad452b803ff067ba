"""``ornithopter animate RUN_DIR``: the 3-D browser view (and a GIF/MP4) of a run written by ``simulate``."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..errors import DiskFullError, InputError
from ._common import bounded

#: This module's face is its command (``ornithopter --help``); it exports no Python API.
__all__: list[str] = []


def register(sub) -> None:
    p = sub.add_parser(
        "animate", help="write the 3-D browser view (flight.html) of a run folder, optionally a GIF/MP4",
        description="Read RUN_DIR/trajectory.nc (written by `ornithopter simulate`) and write flight.html: one "
                    "self-contained page (three.js inlined, no network request) with the vehicle drawn from its "
                    "description, the path as a trail, per-surface force arrows, play/pause, speed, time slider, "
                    "camera follow or free orbit and a readout of time, altitude, airspeed and pitch. --video "
                    "also renders a short GIF or MP4 for slides. Exit status: 0 written, 2 bad input.")
    p.add_argument("run_dir", metavar="RUN_DIR", help="folder written by `ornithopter simulate` (or a trajectory.nc)")
    p.add_argument("--output", metavar="FILE", default=None, help="page to write (default: RUN_DIR/flight.html)")
    p.add_argument("--vehicle", metavar="FILE", default=None,
                   help="vehicle file (TOML, MJCF or URDF) replacing the one stored in trajectory.nc")
    p.add_argument("--no-forces", action="store_true", help="leave out the force arrows")
    p.add_argument("--max-frames", metavar="N", type=bounded(2, 100000, integer=True), default=None,
                   help="thin longer runs evenly to N frames (default 3000)")
    p.add_argument("--video", metavar="FILE", default=None,
                   help="also render FILE (.gif, or .mp4 with the 'video' extra)")
    p.add_argument("--fps", metavar="F", type=bounded(0, 240, "frames/s", lo_open=True), default=25.0, help="video frame rate (default 25)")
    p.add_argument("--speed", metavar="X", type=bounded(0, 1000, lo_open=True), default=0.25,
                   help="video: simulated seconds per second of video (default 0.25, four times slower)")
    p.add_argument("--duration", metavar="S", type=bounded(0, 3600, "s", lo_open=True), default=None,
                   help="video: simulated seconds to render (default: the first second)")
    p.add_argument("--no-html", action="store_true", help="write only the --video")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from .. import viewer
    from ..results import check_inputs, prepare_output_file, record_file
    from ..vehicle import load_vehicle

    run_dir = Path(args.run_dir)
    if not run_dir.exists():
        raise InputError("RUN_DIR", str(run_dir), "does not exist")
    if args.no_html and args.video is None:
        raise InputError("--no-html", True, "nothing to write: give --video FILE too")
    if args.video is not None:
        from ..viewer.video import VIDEO_SUFFIXES

        if Path(args.video).suffix.lower() not in VIDEO_SUFFIXES:
            raise InputError("--video", args.video, f"the file name must end in {' or '.join(VIDEO_SUFFIXES)}")
        if Path(args.video).suffix.lower() == ".mp4":
            from ._extras import require_extra

            require_extra("video", ("imageio_ffmpeg",), "--video", args.video, "MP4 (or write a .gif)")
    out = Path(args.output) if args.output else (run_dir if run_dir.is_dir() else run_dir.parent) / "flight.html"
    source = None
    if run_dir.is_dir() and (run_dir / "trajectory.nc").is_file():
        source = check_inputs(run_dir, ["trajectory.nc"])
    if not args.no_html:
        prepare_output_file(out, "--output")
    if args.video is not None:
        prepare_output_file(args.video, "--video")
    ds = viewer.open_run(run_dir)
    vehicle = None if args.vehicle is None else load_vehicle(Path(args.vehicle))
    ds, vehicle = viewer.flight_dataset(ds, vehicle)
    written = []
    if not args.no_html:
        opts = {"show_forces": not args.no_forces}
        if args.max_frames:
            opts["max_frames"] = args.max_frames
        viewer.save_html(out, ds, vehicle, **opts)
        written.append(str(out))
        if source is not None and out.parent.resolve() == run_dir.resolve():
            try:
                record_file(run_dir, out.name, source.name)   # the run folder stays verifiable
            except OSError as exc:
                full = DiskFullError.cause(exc)
                if full is None:
                    raise
                raise DiskFullError(full.errno, str(run_dir / "manifest.json"),
                                    f"{out} is new but its manifest entry is the old one (`ornithopter verify` "
                                    "reports it changed); rerun animate") from exc
    if args.video is not None:
        viewer.save_video(args.video, ds, vehicle, fps=args.fps, speed=args.speed, duration=args.duration,
                          forces=not args.no_forces)
        written.append(args.video)
    print("wrote " + ", ".join(written))
    return 0
