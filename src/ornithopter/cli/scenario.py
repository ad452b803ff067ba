"""``ornithopter scenario``: list the packaged scenarios, or show a scenario fully resolved."""

from __future__ import annotations

import argparse
from pathlib import Path

#: This module's face is its command (``ornithopter --help``); it exports no Python API.
__all__: list[str] = []


def register(sub) -> None:
    p = sub.add_parser(
        "scenario", help="list the packaged scenarios, or print a scenario fully resolved",
        description="With --list: the packaged scenarios (each can be named wherever a scenario file is taken). "
                    "With --show [FILE]: every value of the scenario FILE (a file or a packaged name; default: "
                    "the paper's case) after defaults are applied, with where it came from: the file, the "
                    "vehicle's [stroke] table, or the schema's default. Exit status: 0 done, 2 bad input.")
    what = p.add_mutually_exclusive_group(required=True)
    what.add_argument("--list", action="store_true", help="list the packaged scenarios")
    what.add_argument("--show", nargs="?", const="paper_level_flight", metavar="FILE",
                      help="the scenario to show (file or packaged name; default: paper_level_flight)")
    p.add_argument("--vehicle", metavar="FILE", default=None, help="vehicle TOML replacing the scenario's vehicle")
    p.add_argument("--json", action="store_true", help="print JSON ([{key, value, source}, ...]) instead of text")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..results import to_json
    from ..scenario import load_scenario, packaged_scenarios
    from ..vehicle import load_vehicle

    if args.list:
        names = packaged_scenarios()
        if args.json:
            print(to_json(names))
        else:
            for name in names:
                print(f"{name}  ({load_scenario(name).description or 'no description'})")
        return 0
    vehicle = None if args.vehicle is None else load_vehicle(Path(args.vehicle))
    sc = load_scenario(args.show, vehicle=vehicle, vehicle_source=args.vehicle)
    rows = sc.provenance()
    if args.json:
        print(to_json([{"key": k, "value": v, "source": s} for k, v, s in rows], indent=2))
        return 0
    width = max(len(k) for k, _, _ in rows)
    print(f"# scenario {sc.name!r} from {sc.source}")
    for key, value, source in rows:
        print(f"{key:<{width}}  = {to_json(value)}   [{source}]")
    return 0
