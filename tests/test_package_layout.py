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


#: The package's layers, lowest first (docs/conventions.md, "Package layers"). A module imports
#: from its own layer or a lower one, never from a higher one, function-level imports included;
#: within a layer the imports form no cycle. A module belongs to the layer of the longest dotted
#: prefix listed here ("sim" places ornithopter.sim and every module in it).
LAYERS = (
    ("errors", "limits", "_version", "_files", "validation", "results"),  # foundations
    ("rotations", "orbits", "protocols", "layout", "metrics"),             # generic numerics, contracts
    ("vehicle",),
    ("kinematics", "mass_properties"),
    ("dynamics",),
    ("aero", "control"),
    ("sim",),
    ("scenario",),
    ("trim", "linear"),
    ("flight",),
    ("sysid", "studies", "envs"),
    ("outputs", "plots", "viewer"),
    ("cli",),
)
#: The package root (the curated face) sits above every layer: nothing inside imports it.
ROOT_RANK = len(LAYERS)
_RANK = {name: rank for rank, names in enumerate(LAYERS) for name in names}


def _modules() -> set[str]:
    return {_module_name(p) for p in SRC.rglob("*.py")}


def _rank(module: str) -> int | None:
    """The layer of a module (None when no layer lists it)."""
    parts = module.split(".")[1:]
    if not parts:
        return ROOT_RANK
    for k in range(len(parts), 0, -1):
        rank = _RANK.get(".".join(parts[:k]))
        if rank is not None:
            return rank
    return None


def _edges() -> set[tuple[str, str]]:
    """(importer, imported module) for every import, lazy ones included.

    ``from pkg import name`` goes to the module ``pkg.name`` when there is one, else to ``pkg``.
    """
    modules = _modules()
    out = set()
    for importer, target, names in _imports():
        targets = {f"{target}.{n}" for n in names if f"{target}.{n}" in modules}
        if len(targets) < len(names) or not names:
            targets.add(target)
        out.update((importer, t) for t in targets if t != importer)
    return out


def _cycles(edges) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan, iterative)."""
    graph: dict[str, list[str]] = {}
    for a, b in edges:
        graph.setdefault(a, []).append(b)
        graph.setdefault(b, [])
    index, low, on, stack, out = {}, {}, set(), [], []
    for root in graph:
        if root in index:
            continue
        work = [(root, iter(graph[root]))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on.add(root)
        while work:
            v, it = work[-1]
            w = next(it, None)
            if w is not None:
                if w not in index:
                    index[w] = low[w] = len(index)
                    stack.append(w)
                    on.add(w)
                    work.append((w, iter(graph[w])))
                elif w in on:
                    low[v] = min(low[v], index[w])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                comp = []
                while True:
                    w = stack.pop()
                    on.discard(w)
                    comp.append(w)
                    if w == v:
                        break
                if len(comp) > 1:
                    out.append(sorted(comp))
    return out


def _upward(edges) -> list[str]:
    """Every import that goes to a higher layer, as ``importer -> imported (rank a < rank b)``."""
    ranked = [(a, b, _rank(a), _rank(b)) for a, b in edges]
    return sorted(f"{a} -> {b} (rank {ra} < rank {rb})" for a, b, ra, rb in ranked
                  if ra is not None and rb is not None and ra < rb)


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


def test_every_module_has_a_layer():
    unplaced = sorted(m for m in _modules() if _rank(m) is None)
    assert not unplaced, f"modules no layer lists (add them to LAYERS and docs/conventions.md): {unplaced}"


def test_imports_flow_one_way():
    upward = _upward(_edges())
    assert not upward, f"{len(upward)} import(s) run up the layers:\n" + "\n".join(upward)


def test_the_helpers_see_what_they_check():
    # a lazy upward import and a two-module cycle, as the checks above would meet them
    assert _upward({("ornithopter.sim.x", "ornithopter.flight")}) == [
        f"ornithopter.sim.x -> ornithopter.flight (rank {_RANK['sim']} < rank {_RANK['flight']})"]
    assert not _upward({("ornithopter.flight", "ornithopter.sim"), ("ornithopter.aero.a", "ornithopter.control")})
    assert _cycles({("a", "b"), ("b", "c"), ("c", "a"), ("c", "d")}) == [["a", "b", "c"]]
    assert _cycles({("a", "b"), ("b", "c")}) == []
    assert _rank("ornithopter") == ROOT_RANK and _rank("ornithopter.cli.trim") == _RANK["cli"]
    # the package's own lazy imports are in the graph (the command line imports the viewer inside a function)
    assert ("ornithopter.cli.animate", "ornithopter.viewer") in _edges()


def test_no_import_cycles():
    cycles = _cycles(_edges())
    assert not cycles, f"{len(cycles)} import cycle(s), function-level imports counted: {cycles}"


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
    allowed_files = {"ornithopter._files", "ornithopter._version"}  # shared atomic-write helper, the version
    offending = [o for o in offending if o[1] not in allowed_files]
    assert not offending, offending
