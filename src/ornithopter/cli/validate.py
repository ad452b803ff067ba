"""``ornithopter validate FILE``: check a vehicle file and summarise its tree."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from ..vehicle import Vehicle

#: This module's face is its command (``ornithopter --help``); it exports no Python API.
__all__: list[str] = []


def register(sub) -> None:
    p = sub.add_parser("validate", help="check a vehicle file and print a summary of its tree",
                       description="Check a vehicle description (TOML, MJCF or URDF) and print its bodies, "
                                   "joints and masses. Exit status: 0 valid, 2 bad input (one line naming the "
                                   "file, the key, the value and the rule).")
    p.add_argument("file", metavar="FILE", help="vehicle description (TOML, MJCF or URDF)")
    p.set_defaults(func=run)


def summary(vehicle: Vehicle) -> str:
    """A short text summary of the vehicle's tree (bodies, joints, masses)."""
    total = vehicle.total_mass
    lines = [f"vehicle {vehicle.name}: {len(vehicle.bodies)} bodies, {vehicle.n_joints} revolute joints, "
             f"total mass {total:.6g} kg"]
    children: dict[str | None, list] = {}
    for b in vehicle.bodies:
        children.setdefault(b.parent, []).append(b)

    stack = [(vehicle.root, 1)]  # depth first, children in order (an explicit stack: no recursion)
    while stack:
        body, depth = stack.pop()
        share = 100.0 * body.mass / total
        if body.joint is None:
            how = "floating base"
        else:
            ax = ", ".join(f"{a:g}" for a in body.joint.unit_axis)
            how = f"joint {body.joint.name} about [{ax}]"
        lines.append(f"{'  ' * depth}- {body.name}: {body.mass:.6g} kg ({share:.1f} %), {how}")
        stack.extend((c, depth + 1) for c in reversed(children.get(body.name, [])))
    if vehicle.surfaces:
        lines.append("lifting surfaces: " + ", ".join(f"{s.name} (on {s.body})" for s in vehicle.surfaces))
    if vehicle.stroke is not None:
        s = vehicle.stroke
        lines.append(f"stroke: {', '.join(s.joints)} at {s.frequency:g} Hz, "
                     f"amplitude {s.amplitude:g} rad, bias {s.bias:g} rad")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    from ..vehicle import load_vehicle

    vehicle = load_vehicle(Path(args.file))
    print(f"{args.file}: OK")
    print(summary(vehicle))
    return 0
