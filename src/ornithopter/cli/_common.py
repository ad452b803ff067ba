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


def bounded(lo: float, hi: float, unit: str = "", *, integer: bool = False, lo_open: bool = False):
    """An argparse ``type=`` for a number flag: finite, within [lo, hi] (or (lo, hi] with ``lo_open``).

    Integers are parsed as integers (``1e3`` refused), so ``10**400``-sized text
    is refused by the range check, never overflowing later.
    """
    import math

    rule = (f"must be {'an integer' if integer else 'a number'} in {'(' if lo_open else '['}{lo:g}, {hi:g}]"
            f"{' ' + unit if unit else ''}")

    def parse(text: str):
        try:
            value = int(text) if integer else float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r}: {rule}") from None
        if not integer and not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"{text!r}: must be finite; {rule}")
        if value < lo or (lo_open and value == lo) or value > hi:
            raise argparse.ArgumentTypeError(f"{text}: {rule}")
        return value

    return parse


def limited(name: str):
    """An argparse ``type=`` for a number flag checked against :data:`ornithopter.limits.LIMITS` ``[name]``."""
    def parse(text: str):
        from ..limits import LIMITS

        lim = LIMITS[name]
        try:
            value = int(text) if lim.integer else float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r}: {lim.rule}") from None
        broken = lim.violation(value)
        if broken is not None:
            raise argparse.ArgumentTypeError(f"{text}: {broken}")
        return value

    return parse


class OneLineParser(argparse.ArgumentParser):
    """An argument parser whose errors are one line (``ornithopter CMD: error: ...``), exit status 2."""

    def error(self, message: str):  # noqa: D102 - argparse's hook
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")
