"""The ``ornithopter`` command line: a thin layer over the Python API.

Each subcommand lives in its own module of this package and exposes
``register(subparsers)``, which adds its parser and sets ``func`` (a callable
taking the parsed arguments and returning an exit code).
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

from ..errors import DiskFullError, InputError

__all__ = ["main"]

#: Subcommand modules, in the order ``--help`` lists them.
COMMAND_MODULES = ("simulate", "trim", "orbits", "continue_", "linearize", "scenario", "validate", "mass_properties", "eom",
                   "derive", "aero", "animate", "export", "sweep", "verify", "identify", "compare", "evaluate")


def build_parser() -> argparse.ArgumentParser:
    """The top-level argument parser with every subcommand registered."""
    from .._version import __version__

    from ._common import OneLineParser

    parser = OneLineParser(
        prog="ornithopter",
        description="Nonlinear multibody flight dynamics of flapping-wing aircraft.",
    )
    parser.add_argument("--version", action="version", version=f"ornithopter {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name in COMMAND_MODULES:
        importlib.import_module(f".{name}", __name__).register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit code (0 success, 1 failure, 2 bad input, 3 run stopped early).

    Never raises for bad input: a bad flag, file or value gives one line on
    stderr and 2 (``--help`` and ``--version`` print and give 0). A disk (or
    quota) that fills up while results are written gives one line naming the
    file and what is left of the folder, and 1 (:class:`~ornithopter.errors.DiskFullError`).
    """
    from ..results import discarding_empty_outputs

    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:   # --help, --version (0) or a bad flag (2, one line on stderr)
        return exc.code if isinstance(exc.code, int) else 2
    try:
        with discarding_empty_outputs():
            return int(args.func(args) or 0)
    except InputError as exc:
        print(f"ornithopter {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except Exception as exc:   # a full disk (or quota) while writing: one line, exit 1; anything else propagates
        full = exc if isinstance(exc, DiskFullError) else DiskFullError.cause(exc)
        if full is None:
            raise
        if not isinstance(full, DiskFullError):   # a single file, written atomically: it is as it was
            full = DiskFullError(full.errno, os.fsdecode(full.filename) if full.filename else "the output",
                                 "the file being written is as it was")
        print(f"ornithopter {args.command}: error: {full}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"ornithopter {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # output piped into a reader that closed early (e.g. `| head`)
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
