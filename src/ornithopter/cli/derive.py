"""``ornithopter derive``: run (or load) and cache the symbolic derivation, report its size and timing."""

from __future__ import annotations

import argparse
import time

from ._common import add_vehicle_argument, vehicle_from_args

#: This module's face is its command (``ornithopter --help``); it exports no Python API.
__all__: list[str] = []


def register(sub) -> None:
    p = sub.add_parser(
        "derive", help="derive the symbolic equations of motion and cache the generated code",
        description="Derive M, C and E of the vehicle's tree structure by the Boltzmann-Hamel method "
                    "(SymPy), generate and compile numeric code, cache both on disk, and report the "
                    "size of the equations and the time each stage took. A second run loads the cache.",
    )
    add_vehicle_argument(p)
    p.add_argument("--latex", action="store_true", help="print M, C and E in LaTeX (or write them to --output)")
    p.add_argument("--output", metavar="FILE", default=None, help="file for the LaTeX (with --latex)")
    p.add_argument("--matrices", metavar="LETTERS", default="MCE",
                   help="which matrices --latex shows, any of M, C, E (default: MCE)")
    p.add_argument("--cache-dir", metavar="DIR", default=None,
                   help="cache folder (default: $ORNITHOPTER_CACHE_DIR, else $XDG_CACHE_HOME/ornithopter, "
                        "else ~/.cache/ornithopter)")
    p.add_argument("--force", action="store_true", help="derive and generate again, replacing the cache")
    p.add_argument("--no-compile", action="store_true", help="generate the code but do not compile it")
    p.set_defaults(func=run)


def _progress(text: str) -> None:
    print(f"  ... {text}", flush=True)


def run(args: argparse.Namespace) -> int:
    from .._files import atomic_write_text
    from ..dynamics.codegen import STATS, cache_key, load_equations, load_generated
    from ..dynamics.symbolic import tree_structure
    from ..errors import InputError
    from ..results import prepare_output_file

    which = args.matrices.upper()
    if not which or set(which) - set("MCE"):
        raise InputError("--matrices", args.matrices, "must be letters among M, C and E (e.g. MCE or M)")
    if args.output and not args.latex:
        raise InputError("--output", args.output, "is the file for the LaTeX: give --latex with it")
    vehicle = vehicle_from_args(args)
    if args.latex and args.output:
        prepare_output_file(args.output, "--output")
    structure = tree_structure(vehicle)
    key = cache_key(structure)
    print(f"vehicle {vehicle.name}: {len(vehicle.bodies)} bodies, {vehicle.n_joints} joints")
    print(f"structure {structure.describe()}  (cache key {key})")
    before = dict(STATS)
    t0 = time.perf_counter()
    gm = load_generated(structure, cache_dir=args.cache_dir, force=args.force, progress=_progress,
                        jit=not args.no_compile)
    elapsed = time.perf_counter() - t0
    fresh = STATS["generations"] > before["generations"]
    print(f"{'derived and generated' if fresh else 'loaded from the cache'} in {elapsed:.2f} s: {gm.path}")
    info = gm.info or {}
    tm = info.get("timings", {})
    if tm:
        parts = [f"derivation {tm.get('derivation', float('nan')):.2f} s",
                 f"code generation {tm.get('codegen', float('nan')):.2f} s"]
        if "compile" in tm:
            parts.append(f"compilation {tm['compile']:.2f} s")
        print("first run: " + ", ".join(parts))
    sizes = info.get("sizes", {})
    if sizes:
        print(f"{'expression':<30} {'entries':>8} {'terms':>8} {'ops':>9} {'ops after CSE':>14} {'subexprs':>9}")
        for name, st in sizes.items():
            after = st.get("ops_after_cse")
            print(f"{name:<30} {st.get('nonzero_entries', 0):>8} {st.get('terms', 0):>8} "
                  f"{st.get('ops_before_cse', 0):>9} {'-' if after is None else after:>14} "
                  f"{st.get('subexpressions', '-'):>9}")
    if args.latex:
        eqs = load_equations(structure, cache_dir=args.cache_dir)
        text = eqs.latex(which=which)
        if args.output:
            atomic_write_text(args.output, text)
            print(f"LaTeX of M, C, E written to {args.output}")
        else:
            print(text)
    return 0
