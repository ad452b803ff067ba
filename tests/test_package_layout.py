"""The package's shape: a curated root, one error type, imports that flow one way and use public names."""

from __future__ import annotations

import ast
import importlib
from pathlib import Path

import pytest

import ornithopter

SRC = Path(ornithopter.__file__).resolve().parent


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(SRC.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _imports():
    """(importer, imported module, imported names) for every import in the package, lazy ones included."""
    out = []
    for path in sorted(SRC.rglob("*.py")):
        name = _module_name(path)
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package.split(".")
                    base = base[:len(base) - node.level + 1]
                    target = ".".join(base + ([node.module] if node.module else []))
                else:
                    target = node.module or ""
                out.append((name, target, [a.name for a in node.names]))
            elif isinstance(node, ast.Import):
                out.extend((name, a.name, []) for a in node.names)
    return [(a, b, names) for a, b, names in out if b.split(".")[0] == "ornithopter"]


def _layer(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def test_the_root_is_curated_and_shadows_no_submodule():
    assert 15 <= len(ornithopter.__all__) <= 25
    for name in ornithopter.__all__:
        assert hasattr(ornithopter, name), name
    for sub in ("trim", "mass_properties", "scenario", "orbits", "flight", "plots", "errors"):
        module = importlib.import_module(f"ornithopter.{sub}")
        assert getattr(ornithopter, sub) is module, f"ornithopter.{sub} is not the module"
    assert ornithopter.__version__[0].isdigit()


def test_one_input_error_type():
    from ornithopter.errors import InputError

    assert ornithopter.InputError is InputError
    assert not (SRC / "vehicle" / "errors.py").exists()
    for importer, target, names in _imports():
        if "InputError" in names:
            assert target == "ornithopter.errors", f"{importer} imports InputError from {target}"


@pytest.mark.parametrize("lower, upper", [
    ("sim", "plots"), ("sim", "flight"), ("sim", "trim"), ("sim", "scenario"),
    ("dynamics", "sim"), ("vehicle", "dynamics"), ("orbits", "sim"), ("orbits", "trim"),
    ("scenario", "trim"), ("scenario", "flight"), ("trim", "flight"), ("plots", "flight"),
])
def test_imports_flow_one_way(lower, upper):
    offending = [(a, b) for a, b, _ in _imports() if _layer(a) == lower and _layer(b) == upper]
    assert not offending, f"{lower} must not import {upper}: {offending}"


def test_the_derivation_never_imports_the_generator():
    offending = [(a, b) for a, b, _ in _imports() if a == "ornithopter.dynamics.symbolic"
                 and b.startswith("ornithopter.dynamics.codegen")]
    assert not offending


def test_modules_import_only_public_names_of_other_packages():
    offending = []
    for importer, target, names in _imports():
        if _layer(importer) == _layer(target) and _layer(importer):
            continue  # inside one subpackage
        private = [n for n in names if n.startswith("_") and not n.startswith("__")]
        if private or any(part.startswith("_") and part != "__init__" for part in target.split(".")[1:]):
            offending.append((importer, target, private))
    allowed_files = {"ornithopter._files"}  # the package's shared atomic-write helper
    offending = [o for o in offending if o[1] not in allowed_files]
    assert not offending, offending
