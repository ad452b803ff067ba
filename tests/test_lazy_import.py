"""``import ornithopter`` is light: the root's names and subpackages are imported on first access (PEP 562)."""

from __future__ import annotations

import importlib
import json
import subprocess
import sys

import ornithopter

#: Modules a bare ``import ornithopter`` must not load (the library's heavy parts and their dependencies).
HEAVY = ("ornithopter.dynamics", "ornithopter.sim", "ornithopter.flight", "ornithopter.trim", "ornithopter.scenario",
         "ornithopter.vehicle", "ornithopter.aero", "ornithopter.control", "numba", "scipy", "pydantic", "xarray",
         "matplotlib")


def _modules_after(code: str) -> set[str]:
    out = subprocess.run([sys.executable, "-c", code + "\nimport json, sys; print(json.dumps(sorted(sys.modules)))"],
                         capture_output=True, text=True, check=True)
    return set(json.loads(out.stdout.splitlines()[-1]))


def test_import_ornithopter_loads_none_of_the_heavy_modules():
    loaded = _modules_after("import ornithopter")
    assert not [m for m in HEAVY if m in loaded]
    assert "ornithopter._version" in loaded


def test_every_public_name_resolves_to_its_module_s_object():
    names = {
        "Model": "dynamics", "InputError": "errors", "FlightRun": "flight", "fly": "flight", "Scenario": "scenario",
        "default_scenario": "scenario", "load_scenario": "scenario", "Envelope": "sim", "SimResult": "sim",
        "Simulator": "sim", "simulate": "sim", "simulate_many": "sim", "TrimError": "trim", "TrimResult": "trim",
        "Vehicle": "vehicle", "load_vehicle": "vehicle", "loads_vehicle": "vehicle", "save_vehicle": "vehicle",
        "slow_hawk": "vehicle",
    }
    assert set(ornithopter.__all__) == set(names) | {"__version__"}
    for name, module in names.items():
        assert getattr(ornithopter, name) is getattr(importlib.import_module(f"ornithopter.{module}"), name), name
    assert set(ornithopter.__all__) <= set(dir(ornithopter))
    # in a fresh interpreter too, and `from ornithopter import *` gives every name
    loaded = _modules_after("from ornithopter import *\nassert Model and fly and slow_hawk and __version__")
    assert "ornithopter.flight" in loaded


def test_an_unknown_name_is_an_attribute_error():
    import pytest

    with pytest.raises(AttributeError, match="no attribute 'no_such_name'"):
        ornithopter.no_such_name


def test_the_command_line_parses_its_arguments_before_importing_the_simulation():
    loaded = _modules_after("from ornithopter.cli import build_parser\nbuild_parser().parse_args(['simulate'])")
    assert not [m for m in ("ornithopter.sim", "ornithopter.flight", "ornithopter.trim", "ornithopter.vehicle", "numba",
                            "scipy", "pydantic", "matplotlib", "xarray") if m in loaded]
