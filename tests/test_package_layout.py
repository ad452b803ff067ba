"""The package's shape: a curated root, one error type, imports that flow one way and use public names."""

from __future__ import annotations

import ast
import importlib
import importlib.util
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
    ("rotations", "orbits", "continuation", "protocols", "layout", "metrics"),  # generic numerics, contracts
    ("vehicle",),
    ("kinematics", "mass_properties"),
    ("dynamics",),
    ("aero", "control"),
    ("sim", "sensors"),
    ("scenario",),
    ("trim", "linear", "families"),
    ("flight", "plausibility"),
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


def _public_names_tool():
    spec = importlib.util.spec_from_file_location("public_names", SRC.parents[1] / "tools" / "public_names.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _api_directives():
    """``[(object path, options)]`` of every ``:::`` directive of the API pages (docs/api/*.md)."""
    import yaml

    out = []
    for page in sorted((SRC.parents[1] / "docs" / "api").glob("*.md")):
        lines = page.read_text(encoding="utf-8").splitlines()
        for k, line in enumerate(lines):
            if line.startswith("::: "):
                block = []
                for follow in lines[k + 1:]:
                    if not follow.startswith("    "):
                        break
                    block.append(follow[4:])
                options = (yaml.safe_load("\n".join(block)) or {}).get("options", {}) if block else {}
                out.append((line[4:].strip(), options))
    return out


def _documented_names(directives):
    """The names the API pages render, as mkdocstrings does with ``filters: public`` (mkdocs.yml).

    A module directive renders its public members (those in its ``__all__``) that have a docstring,
    or the ``members`` it lists; ``members: false`` renders the module's docstring alone. Returns
    (names, rendered modules that have no ``__all__`` and so would render their internals).
    """
    import griffe

    extensions = griffe.load_extensions(str(SRC.parents[1] / "tools" / "griffe_comment_docstrings.py"))
    package = griffe.load("ornithopter", search_paths=[str(SRC.parent)], extensions=extensions)
    names, unfiltered = set(), []
    for path, options in directives:
        obj = package if path == "ornithopter" else package[path.removeprefix("ornithopter.")]
        if not obj.is_module:
            names.add(obj.name)
            continue
        members = options.get("members")
        if members is False:
            continue
        if isinstance(members, list):
            names.update(members)
            continue
        if not obj.exports:
            unfiltered.append(path)
        names.update(name for name, member in obj.members.items() if member.is_public and member.has_docstrings)
    return names, unfiltered


def test_public_surface_is_curated_and_documented():
    tool = _public_names_tool()
    surface = tool.public_surface(SRC.parent)
    names = tool.distinct_names(surface)
    # the face: what a user calls, not the machinery behind it
    assert len(names) <= 200, f"{len(names)} public names (python tools/public_names.py --verbose lists them)"
    for internal in ("FlightFlow", "PeriodicShooting", "ResultStore", "RESULT_SET", "bounded_rule", "aba_ws",
                     "computed_torque", "FloquetChart", "generate_source"):
        assert internal not in names, internal
    for face in ("trim", "TrimResult", "simulate", "linearize", "fly", "run_study", "output_error", "save_flight",
                 "InputError", "Scenario", "Vehicle", "Model", "plot"):
        assert face in names, face
    # every counted module's __all__ names exist, and nothing starting with _ is advertised
    for module, exported in surface.items():
        mod = importlib.import_module(module)
        for name in exported:
            assert hasattr(mod, name) and not name.startswith("_"), f"{module}.{name}"
    documented, unfiltered = _documented_names(_api_directives())
    assert not unfiltered, f"API pages render modules without an __all__ (their internals): {unfiltered}"
    undocumented = sorted(names - documented)
    assert not undocumented, f"public names no API page (docs/api/*.md) documents: {undocumented}"


def test_the_public_surface_counter_reads_all_and_star_imports(tmp_path):
    tool = _public_names_tool()
    pkg = tmp_path / "ornithopter"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text('__all__ = ["a", "__version__"]\na = b = 1\n')
    (pkg / "sub" / "__init__.py").write_text("import os\nfrom math import pi\ndef f(): pass\n_g = 2\nclass C: pass\n")
    (pkg / "sub" / "_hidden.py").write_text("__all__ = ['secret']\nsecret = 1\n")
    (pkg / "_private").mkdir()
    (pkg / "_private" / "open.py").write_text("x = 1\n")
    surface = tool.public_surface(tmp_path)
    assert surface == {"ornithopter": ["a"], "ornithopter.sub": ["C", "f", "os", "pi"]}
    assert tool.distinct_names(surface) == {"a", "C", "f", "os", "pi"}
