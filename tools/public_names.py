"""Count the package's public surface: the names reachable without an underscore.

For every module of the package whose dotted path has no part starting with ``_``
(``ornithopter.sim.simulator`` counts, ``ornithopter.sim._kernels`` and
``ornithopter.cli.__main__`` do not), the module's public names are what
``from module import *`` gives:

- its ``__all__`` when it has one (read from the source with :mod:`ast`, nothing
  is imported), minus dunder names such as ``__version__``;
- without one, every top-level name it binds that does not start with ``_``:
  functions, classes, assignments *and imported names* (``import *`` hands
  those out too when there is no ``__all__``).

The surface is the set of distinct names over all counted modules (a name that
two modules export counts once). Usage::

    python tools/public_names.py [SRC] [--verbose]

``SRC`` is the folder that holds the ``ornithopter`` package (default: ``src``
next to this file's folder). ``--verbose`` lists each module's names.
"""

from __future__ import annotations

import argparse
import ast
import sys
from pathlib import Path

PACKAGE = "ornithopter"


def module_name(path: Path, src: Path) -> str:
    """The dotted name of the module at ``path`` inside ``src``."""
    parts = list(path.relative_to(src).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def is_public_module(name: str) -> bool:
    """True when no part of the dotted module name starts with ``_``."""
    return not any(part.startswith("_") for part in name.split("."))


def _literal_all(tree: ast.Module) -> list[str] | None:
    """The module's ``__all__`` (assignments and ``+=`` of string lists), or None without one."""
    names: list[str] | None = None
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(isinstance(t, ast.Name) and t.id == "__all__"
                                                for t in node.targets):
            names = list(ast.literal_eval(node.value))
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name) \
                and node.target.id == "__all__" and node.value is not None:
            names = list(ast.literal_eval(node.value))
        elif isinstance(node, ast.AugAssign) and isinstance(node.target, ast.Name) \
                and node.target.id == "__all__":
            names = (names or []) + list(ast.literal_eval(node.value))
    return names


def _bound_names(tree: ast.Module) -> list[str]:
    """Every name a module's top level binds (defs, classes, assignments, imports)."""
    out: list[str] = []

    def targets(node):
        if isinstance(node, ast.Name):
            out.append(node.id)
        elif isinstance(node, (ast.Tuple, ast.List)):
            for elt in node.elts:
                targets(elt)
        elif isinstance(node, ast.Starred):
            targets(node.value)

    def visit(body):
        for node in body:
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                out.append(node.name)
            elif isinstance(node, ast.Assign):
                for t in node.targets:
                    targets(t)
            elif isinstance(node, (ast.AnnAssign, ast.AugAssign)):
                targets(node.target)
            elif isinstance(node, ast.Import):
                out.extend((a.asname or a.name.split(".")[0]) for a in node.names)
            elif isinstance(node, ast.ImportFrom):
                out.extend((a.asname or a.name) for a in node.names if a.name != "*")
            elif isinstance(node, (ast.If, ast.Try)):  # guarded definitions (optional imports)
                visit(node.body)
                visit(node.orelse)
                for handler in getattr(node, "handlers", []):
                    visit(handler.body)
                visit(getattr(node, "finalbody", []))
    visit(tree.body)
    return out


def module_public_names(path: Path) -> tuple[list[str], bool]:
    """(the names ``from module import *`` gives, dunders left out; whether ``__all__`` gave them)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    names = _literal_all(tree)
    has_all = names is not None
    if names is None:
        names = [n for n in _bound_names(tree) if not n.startswith("_")]
    names = [n for n in names if not (n.startswith("__") and n.endswith("__"))]
    return sorted(set(names)), has_all


def public_modules(src: Path) -> dict[str, Path]:
    """``{module: its source file}`` for every public module of the package under ``src``."""
    out = {}
    for path in sorted((src / PACKAGE).rglob("*.py")):
        name = module_name(path, src)
        if is_public_module(name):
            out[name] = path
    return out


def public_surface(src: Path) -> dict[str, list[str]]:
    """``{module: its public names}`` for every public module of the package under ``src``."""
    return {name: module_public_names(path)[0] for name, path in public_modules(src).items()}


def distinct_names(surface: dict[str, list[str]]) -> set[str]:
    """The distinct names over all modules."""
    return {n for names in surface.values() for n in names}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("src", nargs="?", default=str(Path(__file__).resolve().parents[1] / "src"))
    parser.add_argument("--verbose", "-v", action="store_true", help="list each module's names")
    args = parser.parse_args(argv)
    src = Path(args.src)
    surface = public_surface(src)
    if args.verbose:
        for module, path in public_modules(src).items():
            names, has_all = module_public_names(path)
            if names:
                tag = "__all__" if has_all else "no __all__"
                print(f"{module} ({len(names)}, {tag}): {', '.join(names)}")
        print()
    names = distinct_names(surface)
    print(f"{len(names)} distinct public names in {len(surface)} public modules")
    return 0


if __name__ == "__main__":
    sys.exit(main())
