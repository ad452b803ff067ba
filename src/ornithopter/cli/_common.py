"""Helpers shared by the subcommands."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..vehicle import Vehicle, load_vehicle, slow_hawk


def add_vehicle_argument(parser: argparse.ArgumentParser) -> None:
    """Add ``--vehicle FILE`` (default: the packaged modified Slow Hawk)."""
    parser.add_argument(
        "--vehicle", metavar="FILE", default=None,
        help="vehicle description (TOML); default: the built-in modified Slow Hawk",
    )


def vehicle_from_args(args: argparse.Namespace) -> Vehicle:
    """The vehicle named by ``--vehicle``, or the default preset."""
    return slow_hawk() if args.vehicle is None else load_vehicle(Path(args.vehicle))


def add_output_argument(parser: argparse.ArgumentParser, default: str) -> None:
    """Add ``--output DIR``."""
    parser.add_argument("--output", metavar="DIR", default=default,
                        help=f"folder for the outputs (default: {default})")
