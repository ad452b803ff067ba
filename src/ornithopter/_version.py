"""The installed package's version, read from its metadata (a leaf: imports nothing of the package)."""

from importlib.metadata import PackageNotFoundError, version

__all__ = ["__version__"]

try:
    __version__ = version("ornithopter")
except PackageNotFoundError:  # running from a source tree that was never installed
    __version__ = "0+unknown"
