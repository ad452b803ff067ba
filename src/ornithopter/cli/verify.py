"""``ornithopter verify DIR``: tell a complete result folder from a partial or mixed one."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..errors import InputError

#: This module's face is its command (``ornithopter --help``); it exports no Python API.
__all__: list[str] = []


def register(sub) -> None:
    p = sub.add_parser(
        "verify", help="check that a result folder is complete (every file of its manifest there, unchanged)",
        description="Read DIR/manifest.json, written last by every command that writes a folder, and check each "
                    "listed file's presence, size and SHA-256. A folder without a manifest was never completed "
                    "(the run was killed or failed) or was not written by ornithopter. Exit status: 0 complete, "
                    "1 incomplete or changed, 2 bad input.")
    p.add_argument("folder", metavar="DIR", help="a folder written by simulate, trim, linearize, identify, ...")
    p.add_argument("--quick", action="store_true", help="check presence and sizes only (no hashes)")
    p.add_argument("--quiet", action="store_true", help="print nothing; the exit status says it")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..results import check_results

    folder = Path(args.folder)
    if not folder.is_dir():
        raise InputError("DIR", str(folder), "is not a folder" if folder.exists() else "does not exist")
    status = check_results(folder, hashes=not args.quick)
    if not args.quiet:
        print(status.describe(), file=sys.stdout if status.complete else sys.stderr)
    return 0 if status.complete else 1
