"""The optional extras of the command line, checked before a command does any work.

A command that needs a package outside the core dependencies (``pyproject.toml``
``[project.optional-dependencies]``) calls :func:`require_extra` first, so that a
missing package is one line naming the extra to install (exit 2) instead of a
traceback after the work.
"""

from __future__ import annotations

import importlib

from ..errors import InputError

__all__: list[str] = []

#: Extra name -> the modules it provides (import names), as ``pyproject.toml`` declares them.
EXTRAS = {
    "sweep": ("dask", "distributed", "pyarrow"),
    "video": ("imageio_ffmpeg",),
}


def _missing(modules) -> list[str]:
    missing = []
    for name in modules:
        try:
            importlib.import_module(name)
        except ImportError:
            missing.append(name)
    return missing


def require_extra(extra: str, modules, option: str, value: object, purpose: str) -> None:
    """Refuse, before any work, a command whose optional extra is not installed.

    Parameters
    ----------
    extra : str
        The extra of ``pyproject.toml`` that provides the modules (``"sweep"``, ``"video"``).
    modules : sequence of str
        The import names needed by this use (a subset of :data:`EXTRAS` ``[extra]``).
    option, value : str, object
        The argument that asks for the work (``"STUDY"`` and its value, ``"--video"`` and the file).
    purpose : str
        What the modules are for, in words (``"the results table results.parquet"``).

    Raises
    ------
    InputError
        ``OPTION = VALUE: needs the `EXTRA` extra (MODULES not installed) for PURPOSE: pip install 'ornithopter[EXTRA]'``.
    """
    missing = _missing(modules)
    if missing:
        raise InputError(option, value, f"needs the `{extra}` extra ({', '.join(missing)} not installed) for "
                                        f"{purpose}: pip install 'ornithopter[{extra}]'")
