"""Preset vehicles, as factory functions (reused by tests, docs and the CLI)."""

from __future__ import annotations

from functools import lru_cache
from importlib import resources
from pathlib import Path

from .description import Vehicle
from .io import loads_vehicle

__all__ = ["slow_hawk"]

#: Path of the packaged default vehicle description (the modified Slow Hawk).
DEFAULT_VEHICLE_FILE = Path(str(resources.files("ornithopter.vehicle") / "data" / "slow_hawk.toml"))


@lru_cache(maxsize=1)
def slow_hawk() -> Vehicle:
    """The modified Slow Hawk ornithopter of Grauer & Hubbard (five bodies, four joints).

    Joint order θ = [θ11, θ12, θ13, θ23] = [right wing, left wing, tail pitch,
    tail roll]. The published aggregate facts (mass 0.446 kg, span 1.2192 m,
    76/19/5 % mass split) are reproduced; the unpublished values are documented
    assumptions in ``data/slow_hawk.toml``.
    """
    text = DEFAULT_VEHICLE_FILE.read_text(encoding="utf-8")
    return loads_vehicle(text, file=str(DEFAULT_VEHICLE_FILE))
