"""Helpers shared by the subcommands."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:   # the vehicle package (and SciPy, pydantic) is imported by the commands that need it
    from ..vehicle import Vehicle


def add_vehicle_argument(parser: argparse.ArgumentParser) -> None:
    """Add ``--vehicle FILE`` (default: the packaged modified Slow Hawk)."""
    parser.add_argument(
        "--vehicle", metavar="FILE", default=None,
        help="vehicle description (TOML); default: the built-in modified Slow Hawk",
    )


def vehicle_from_args(args: argparse.Namespace) -> Vehicle:
    """The vehicle named by ``--vehicle``, or the default preset."""
    from ..vehicle import load_vehicle, slow_hawk

    return slow_hawk() if args.vehicle is None else load_vehicle(Path(args.vehicle))


def add_scenario_argument(parser: argparse.ArgumentParser) -> None:
    """Add ``--scenario FILE`` (a scenario TOML file or a packaged scenario's name; default: the paper's case)."""
    parser.add_argument("--scenario", metavar="FILE", default=None,
                        help="scenario TOML file, or the name of a packaged scenario (default: paper_level_flight, "
                             "the paper's case; docs/scenarios.md)")


def scenario_from_args(args: argparse.Namespace, **overrides):
    """The scenario named by ``--scenario`` (a file or a packaged name), or the paper's case; ``overrides`` as
    :func:`ornithopter.scenario.load_scenario` takes them."""
    from ..scenario import default_scenario, load_scenario

    if args.scenario is None:
        return default_scenario(**overrides)
    return load_scenario(Path(args.scenario), **overrides)


def add_output_argument(parser: argparse.ArgumentParser, default: str) -> None:
    """Add ``--output DIR``."""
    parser.add_argument("--output", metavar="DIR", default=default,
                        help=f"folder for the outputs (default: {default})")


def bounded(lo: float, hi: float, unit: str = "", *, integer: bool = False, lo_open: bool = False):
    """An argparse ``type=`` for a number flag: finite, within [lo, hi] (or (lo, hi] with ``lo_open``).

    The range is a :class:`~ornithopter.limits.Limit` of its own (for flags that no
    entry of :data:`~ornithopter.limits.LIMITS` describes), checked like one.
    """
    from ..limits import Limit

    return _limit_type(Limit(lo, hi, unit or "-", "command-line flag", "", low_open=lo_open, integer=integer))


def limited(name: str):
    """An argparse ``type=`` for a number flag checked against :data:`ornithopter.limits.LIMITS` ``[name]``."""
    from ..limits import LIMITS

    return _limit_type(LIMITS[name])


def _limit_type(lim):
    """Parse a flag's text as the limit's kind of number (integers exactly: ``10**400`` is refused, not
    overflowed) and check it against the limit."""
    def parse(text: str):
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
