"""``ornithopter export``: write a vehicle as MJCF (MuJoCo) or URDF (ROS, Pinocchio, Drake)."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..errors import InputError
from ._common import add_vehicle_argument, vehicle_from_args

#: This module's face is its command (``ornithopter --help``); it exports no Python API.
__all__: list[str] = []

#: what an output suffix says about the format (.xml is MuJoCo's usual suffix, and also allowed for URDF)
_SUFFIX_FORMAT = {".urdf": "urdf", ".mjcf": "mjcf", ".xml": "mjcf"}


def register(sub) -> None:
    p = sub.add_parser(
        "export", help="write a vehicle as MJCF (MuJoCo) or URDF (Pinocchio, ROS, Drake)",
        description="Write the vehicle as MJCF (a free joint and one hinge per child body, full inertias, the "
                    "lifting surfaces as visual meshes) or URDF (one continuous joint per child body; the root "
                    "link is the floating base: attach a free flyer when loading). Both keep the surfaces and "
                    "stroke as metadata, so `ornithopter validate FILE` and --vehicle FILE read them back into "
                    "the same vehicle. The world is NED (gravity +z). Exit status: 0 written, 2 bad input.")
    p.add_argument("--format", choices=("mjcf", "urdf"), default=None,
                   help="file format (default: from the --output suffix: .urdf URDF, .xml or .mjcf MJCF)")
    add_vehicle_argument(p)
    p.add_argument("--output", metavar="FILE", default=None,
                   help="output file (default: out/<vehicle name>.xml for MJCF, out/<vehicle name>.urdf for URDF)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..results import prepare_output_file
    from ..vehicle.exchange import save_mjcf, save_urdf

    fmt = args.format
    out = None if args.output is None else Path(args.output)
    if out is not None:
        if out.is_dir():
            raise InputError("--output", str(out), "is a folder; give a file name")
        suffix = out.suffix.lower()
        implied = _SUFFIX_FORMAT.get(suffix)
        if fmt is None:
            if implied is None:
                raise InputError("--output", str(out), "give --format mjcf or --format urdf (the suffix does not "
                                 "say which; .xml or .mjcf means MJCF, .urdf URDF)")
            fmt = implied
        elif implied is not None and implied != fmt and suffix != ".xml":
            raise InputError("--output", str(out), f"the suffix {out.suffix} says {implied}, but --format is {fmt}")
    elif fmt is None:
        fmt = "mjcf"
    vehicle = vehicle_from_args(args)
    if out is None:
        out = Path("out") / f"{vehicle.name}.{'xml' if fmt == 'mjcf' else 'urdf'}"
    prepare_output_file(out, "--output")
    (save_mjcf if fmt == "mjcf" else save_urdf)(vehicle, out)
    print(f"wrote {out} ({fmt.upper()}: {len(vehicle.bodies)} bodies, {vehicle.n_joints} revolute joints, "
          f"{len(vehicle.surfaces)} lifting surfaces)")
    return 0
