"""Numeric code generated from the symbolic equations, compiled, and cached on disk.

:func:`derive_structure` gives SymPy matrices; this module turns them into
straight-line Python source after common-subexpression elimination
(``sympy.cse``), compiles it with Numba (``njit(cache=True)``) and stores
both the source and the pickled symbolic equations in a cache folder, keyed by
a hash of the tree structure, the package version and the generator version:

* ``$ORNITHOPTER_CACHE_DIR`` if set, else ``$XDG_CACHE_HOME/ornithopter``,
  else ``~/.cache/ornithopter``; an explicit ``cache_dir`` wins over both;
* files ``symbolic/eom_<key>.py`` (generated kernels; Numba keeps its
  compiled machine code in ``symbolic/__pycache__``), ``eom_<key>.pkl``
  (the :class:`SymbolicEquations`) and ``eom_<key>.json`` (sizes and timings).

Files are written to a temporary name and renamed, so processes racing on the
same key each see either no file or a complete one. A second construction of
the same structure, in the same process or a new one, does no symbolic work.

:class:`SymbolicEngine` is the runtime object: the vehicle's numbers go in as
a parameter vector, so one compiled module serves every vehicle of a structure.
"""

from __future__ import annotations

import hashlib
import importlib.util
import json
import os
import pickle
import re
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import sympy as sp

from .._files import atomic_write_bytes, atomic_write_text
from ..kinematics import tree_arrays
from ..layout import P_ETA, P_THETA, V_THETA
from ..vehicle import Vehicle
from .symbolic import SymbolicEquations, TreeStructure, derive_structure, parameter_vector, tree_structure

__all__ = ["derive_equations"]

#: Bumped whenever the generated code or the derivation changes meaning.
GENERATOR_VERSION = "3"

#: Counters of what the cache did in this process (for tests and the CLI):
#: ``derivations`` (symbolic derivations run), ``generations`` (sources
#: written), ``disk_hits`` (modules or equations loaded from disk) and
#: ``memory_hits`` (reused from this process).
STATS = {"derivations": 0, "generations": 0, "disk_hits": 0, "memory_hits": 0}

_MEMO: dict[tuple[str, str], "GeneratedModel"] = {}
_LOCK = threading.Lock()


def default_cache_dir() -> Path:
    """Path: the user cache folder (``$ORNITHOPTER_CACHE_DIR``, ``$XDG_CACHE_HOME/ornithopter`` or ``~/.cache/ornithopter``)."""
    env = os.environ.get("ORNITHOPTER_CACHE_DIR")
    if env:
        return Path(env).expanduser()
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg).expanduser() if xdg else Path.home() / ".cache"
    return base / "ornithopter"


def _cache_root(cache_dir) -> Path:
    return (Path(cache_dir).expanduser() if cache_dir is not None else default_cache_dir()) / "symbolic"


def cache_key(structure: TreeStructure) -> str:
    """str: 16-hex-digit hash of a structure, the package version and :data:`GENERATOR_VERSION`."""
    from .._version import __version__

    text = f"ornithopter={__version__};generator={GENERATOR_VERSION};{structure.describe()}"
    return hashlib.sha256(text.encode()).hexdigest()[:16]


# ---------------------------------------------------------------- equations cache
def derive_equations(vehicle: Vehicle, *, cache_dir=None, force: bool = False) -> SymbolicEquations:
    """Symbolic equations of motion of a vehicle's tree structure (cached on disk).

    Parameters
    ----------
    vehicle : Vehicle
        Only its structure matters; use :meth:`SymbolicEquations.substitute`
        or :meth:`SymbolicEquations.parameter_values` for its numbers.
    cache_dir : path-like, optional
        Cache folder (default: ``$ORNITHOPTER_CACHE_DIR`` or ``~/.cache/ornithopter``).
    force : bool
        Derive again even if a cached derivation exists.

    Returns
    -------
    SymbolicEquations
        Symbolic M, C, E with every mass property and geometry value a symbol.

    Examples
    --------
    >>> from ornithopter import slow_hawk
    >>> from ornithopter.dynamics.codegen import derive_equations
    >>> eqs = derive_equations(slow_hawk())            # doctest: +SKIP
    >>> eqs.M[0, 0], eqs.E[2]                           # doctest: +SKIP
    >>> print(eqs.latex(which="E"))                     # doctest: +SKIP
    """
    return load_equations(tree_structure(vehicle), cache_dir=cache_dir, force=force)


def load_equations(structure: TreeStructure, *, cache_dir=None, force: bool = False) -> SymbolicEquations:
    """The :class:`SymbolicEquations` of a structure, from the cache or derived (and then cached).

    Parameters
    ----------
    structure : TreeStructure
    cache_dir : path-like, optional
        Cache folder (see the module docstring).
    force : bool
        Derive again and overwrite the cached pickle.
    """
    path = _cache_root(cache_dir) / f"eom_{cache_key(structure)}.pkl"
    if not force and path.exists():
        try:
            eqs = pickle.loads(path.read_bytes())
            if isinstance(eqs, SymbolicEquations) and eqs.structure == structure:
                STATS["disk_hits"] += 1
                return eqs
        except Exception:  # a corrupt or foreign file: derive again and replace it
            pass
    eqs = derive_structure(structure)
    STATS["derivations"] += 1
    atomic_write_bytes(path, pickle.dumps(eqs, protocol=pickle.HIGHEST_PROTOCOL))
    return eqs


# ---------------------------------------------------------------- code generation
def _state_symbols(eqs: SymbolicEquations):
    """Trig replacements sin θ_j → S_j, cos θ_j → C_j (so CSE and the printer see plain symbols)."""
    repl = {}
    for j, th in enumerate(eqs.theta):
        repl[sp.sin(th)] = sp.Symbol(f"S_{j + 1}")
        repl[sp.cos(th)] = sp.Symbol(f"C_{j + 1}")
    return repl


def _cse_block(exprs, repl):
    """CSE of a list of expressions; returns (lines, outputs, ops_before, ops_after)."""
    exprs = [sp.sympify(e).xreplace(repl) for e in exprs]
    before = int(sum(sp.count_ops(e) for e in exprs))
    subs, reduced = sp.cse(exprs, symbols=sp.numbered_symbols("x"), order="none")
    after = int(sum(sp.count_ops(e) for _, e in subs) + sum(sp.count_ops(e) for e in reduced))
    lines = [f"    {s} = {sp.pycode(e)}" for s, e in subs]
    return lines, [sp.pycode(e) for e in reduced], before, after, len(subs)


def _prologue(eqs: SymbolicEquations, body: str, *, with_v: bool, with_eta: bool) -> list[str]:
    """Unpack only the inputs the kernel body uses."""
    names = set(re.findall(r"[A-Za-z_][A-Za-z_0-9]*", body))
    repl = _state_symbols(eqs)
    atom_lines = []
    for sym, e in reversed(eqs.atoms):  # intermediate symbols the body needs, transitively
        if sym.name in names:
            code = sp.pycode(e.xreplace(repl))
            atom_lines.append(f"    {sym.name} = {code}")
            names |= set(re.findall(r"[A-Za-z_][A-Za-z_0-9]*", code))
    atom_lines.reverse()
    lines = [f"    {s.name} = par[{i}]" for i, s in enumerate(eqs.parameters) if s.name in names]
    if with_eta:
        lines.append("    nrm = math.sqrt(" + " + ".join(f"p[{P_ETA + i}] * p[{P_ETA + i}]" for i in range(4)) + ")")
        lines += [f"    eta_{i} = p[{P_ETA + i}] / nrm" for i in range(4) if f"eta_{i}" in names]
    for j in range(eqs.structure.n):
        for name, fn in ((f"S_{j + 1}", "sin"), (f"C_{j + 1}", "cos")):
            if name in names:
                lines.append(f"    {name} = math.{fn}(p[{P_THETA + j}])")
    if with_v:
        lines += [f"    {s.name} = v[{i}]" for i, s in enumerate(eqs.v) if s.name in names]
    return lines + atom_lines


def _function(eqs, name, args, doc, entries, shape, repl, *, with_v, with_eta, symmetric=False):
    """Source of one kernel assigning ``entries`` ({index: expr}) into a zero array of ``shape``."""
    keys = [k for k, e in entries.items() if e != 0]
    lines, outs, before, after, nsub = _cse_block([entries[k] for k in keys], repl)
    assign = []
    for k, o in zip(keys, outs):
        idx = ", ".join(str(i) for i in k) if isinstance(k, tuple) else str(k)
        assign.append(f"    out[{idx}] = {o}")
        if symmetric and k[-2] != k[-1]:
            mirror = ", ".join(str(i) for i in (*k[:-2], k[-1], k[-2]))
            assign.append(f"    out[{mirror}] = out[{idx}]")
    body = "\n".join(lines + assign)
    src = ["@njit(cache=True, nogil=True)", f"def {name}({args}):", f'    """{doc}"""']
    src += _prologue(eqs, body, with_v=with_v, with_eta=with_eta)
    src.append(f"    out = np.zeros({shape})")
    if body:
        src.append(body)
    src.append("    return out")
    stats = {"ops_before_cse": before, "ops_after_cse": after, "subexpressions": nsub,
             "nonzero_entries": len(keys),
             "terms": int(sum(len(sp.Add.make_args(entries[k])) for k in keys))}
    return "\n".join(src) + "\n", stats


def generate_source(eqs: SymbolicEquations) -> tuple[str, dict]:
    """Python/Numba source of the kernels of a derivation, and its size statistics.

    Two kernels are generated from CSE-reduced expressions: M together with
    its derivatives ∂M/∂θ_j (which share most subexpressions), and E. The
    Coriolis matrix is then assembled by eq (12) in compiled loops,
    C = ½ Σ_j ∂M/∂θ_j θ̇_j + Σ_k (M v)_k Γ_k + ½ (X J − Jᵀ Xᵀ) with
    X J = [0 | ∂M/∂θ_j v] and the constant Hamel matrices Γ_k, which needs far
    fewer operations (and much less compile time) than expanding every entry
    of the symbolic C. The module defines ``mass_matrix(p, par)``,
    ``mass_matrix_and_derivatives(p, par)``, ``coriolis_matrix(p, v, par)``,
    ``coriolis_vector(p, v, par)``, ``generalized_gravity(p, par, g)`` and
    ``forward_dynamics(p, v, tau, par, g)``; ``par`` is :func:`parameter_vector`.

    Returns
    -------
    source : str
    stats : dict
        Per kernel: operation counts before and after CSE, number of
        subexpressions, non-zero entries and additive terms.
    """
    n = eqs.structure.n
    nv = 6 + n
    repl = _state_symbols(eqs)
    MD = {(0, i, j): eqs.M[i, j] for i in range(nv) for j in range(i, nv)}
    for d in range(n):
        MD.update({(1 + d, i, j): eqs.dM[d][i, j] for i in range(nv) for j in range(i, nv)})
    E = {i: eqs.E[i] for i in range(nv)}
    gamma = np.zeros((6, 6, 6))
    for k, G in enumerate(eqs.Gamma):
        base_only = all(G[i, j] == 0 for i in range(nv) for j in range(nv) if i >= 6 or j >= 6)
        if not all(x.is_number for x in G) or not base_only or (k >= 6 and not G.is_zero_matrix):
            raise ValueError("the Hamel matrices of a floating base must be constants acting on its six velocities")
        if k < 6:
            gamma[k] = np.array(G[:6, :6].tolist(), dtype=float)
    parts, stats = [], {}
    for name, args, doc, entries, shape, kw in (
        ("mass_matrix_and_derivatives", "p, par",
         "M (index 0) and ∂M/∂θ_j (index 1 + j), (n + 1, nv, nv).", MD, f"({n + 1}, {nv}, {nv})",
         dict(with_v=False, with_eta=False, symmetric=True)),
        ("generalized_gravity", "p, par, g", "Generalized gravity E, (nv,).", E, f"{nv}",
         dict(with_v=False, with_eta=True)),
    ):
        src, st = _function(eqs, name, args, doc, entries, shape, repl, **kw)
        parts.append(src)
        stats[name] = st
    stats["coriolis_matrix (symbolic)"] = {
        "ops_before_cse": int(sum(sp.count_ops(x) for x in eqs.C)),
        "nonzero_entries": int(sum(1 for x in eqs.C if x != 0)),
        "terms": int(sum(len(sp.Add.make_args(x)) for x in eqs.C if x != 0)),
    }
    header = (
        f'"""Generated by ornithopter.dynamics.codegen (generator {GENERATOR_VERSION}) for the tree\n'
        f"structure {eqs.structure.describe()}. Do not edit: delete the file to regenerate.\n"
        '"""\n\nimport math\n\nimport numpy as np\nfrom numba import njit\n\n'
        f"NV = {nv}\nNQ = {nv + 1}\nN_PARAMETERS = {len(eqs.parameters)}\n"
        f"#: Hamel matrices Γ_k (k < 6) of the floating base, eq (9)\nGAMMA = np.array({gamma.tolist()!r})\n\n\n"
    )
    tail = _ASSEMBLY
    return header + "\n\n".join(parts) + "\n\n" + tail, stats


_ASSEMBLY = '''
@njit(cache=True, nogil=True)
def mass_matrix(p, par):
    """M, (nv, nv)."""
    return mass_matrix_and_derivatives(p, par)[0].copy()


@njit(cache=True, nogil=True)
def _coriolis(MD, v):
    """C of eq (12) from M, ∂M/∂θ and Γ_k: ½ Ṁ + Σ_k (M v)_k Γ_k + ½ (X J − Jᵀ Xᵀ)."""
    nv = v.shape[0]
    n = nv - 6
    C = np.zeros((nv, nv))
    Mv = np.zeros(nv)
    for a in range(nv):
        s = 0.0
        for b in range(nv):
            s += MD[0, a, b] * v[b]
        Mv[a] = s
    for j in range(n):
        w = 0.5 * v[6 + j]
        for a in range(nv):
            dv = 0.0
            for b in range(nv):
                d = MD[1 + j, a, b]
                C[a, b] += w * d
                dv += d * v[b]
            C[a, 6 + j] += 0.5 * dv
            C[6 + j, a] -= 0.5 * dv
    for k in range(6):
        for a in range(6):
            for b in range(6):
                C[a, b] += Mv[k] * GAMMA[k, a, b]
    return C


@njit(cache=True, nogil=True)
def coriolis_matrix(p, v, par):
    """C(p, v) of eq (12), (nv, nv)."""
    return _coriolis(mass_matrix_and_derivatives(p, par), v)


@njit(cache=True, nogil=True)
def _matvec(A, x):
    n = x.shape[0]
    y = np.zeros(n)
    for i in range(n):
        s = 0.0
        for j in range(n):
            s += A[i, j] * x[j]
        y[i] = s
    return y


@njit(cache=True, nogil=True)
def coriolis_vector(p, v, par):
    """C v, (nv,)."""
    return _matvec(_coriolis(mass_matrix_and_derivatives(p, par), v), v)


@njit(cache=True, nogil=True)
def forward_dynamics(p, v, tau, par, g):
    """v̇ = M⁻¹ (τ − C v − E) by a Cholesky factorisation of M, (nv,)."""
    MD = mass_matrix_and_derivatives(p, par)
    x = tau - _matvec(_coriolis(MD, v), v) - generalized_gravity(p, par, g)
    L = MD[0].copy()
    n = x.shape[0]
    for j in range(n):
        d = L[j, j]
        for k in range(j):
            d -= L[j, k] * L[j, k]
        d = math.sqrt(d)
        L[j, j] = d
        for i in range(j + 1, n):
            s = L[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            L[i, j] = s / d
    for i in range(n):
        s = x[i]
        for k in range(i):
            s -= L[i, k] * x[k]
        x[i] = s / L[i, i]
    for i in range(n - 1, -1, -1):
        s = x[i]
        for k in range(i + 1, n):
            s -= L[k, i] * x[k]
        x[i] = s / L[i, i]
    return x
'''


# ---------------------------------------------------------------- loading
@dataclass(frozen=True)
class GeneratedModel:
    """A loaded generated module for one structure.

    Attributes
    ----------
    key : str
        Cache key.
    path : Path
        The generated source file.
    module : module
        The imported module (its functions are Numba dispatchers).
    info : dict
        Sizes (per kernel) and timings (seconds) recorded when it was generated.
    """

    key: str
    path: Path
    module: object
    info: dict


def _import(path: Path, key: str, jit: bool = True):
    name = f"ornithopter_eom_{key}"
    if not jit:  # the same source as plain Python functions (no compilation)
        import types

        mod = types.ModuleType(name + "_py")
        mod.__file__ = str(path)
        text = path.read_text(encoding="utf-8").replace("from numba import njit", "")
        mod.__dict__["njit"] = lambda *a, **k: (lambda f: f)
        exec(compile(text, str(path), "exec"), mod.__dict__)
        return mod
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod


def load_generated(structure: TreeStructure, *, cache_dir=None, force: bool = False,
                   progress=None, jit: bool = True) -> GeneratedModel:
    """The compiled kernels of a structure: from this process, from disk, or derived and generated.

    Parameters
    ----------
    structure : TreeStructure
    cache_dir : path-like, optional
    force : bool
        Derive and generate again, overwriting the cache.
    progress : callable, optional
        Called with a short text at each stage (for the CLI).
    jit : bool
        Compile with Numba (default). False loads the generated source as plain
        Python (slow, but no compile time: for debugging and quick checks).
    """
    root = _cache_root(cache_dir)
    key = cache_key(structure)
    memo_key = (str(root.resolve()), key, jit)
    with _LOCK:
        if not force and memo_key in _MEMO:
            STATS["memory_hits"] += 1
            return _MEMO[memo_key]
        src_path = root / f"eom_{key}.py"
        info_path = root / f"eom_{key}.json"
        if force or not src_path.exists():
            say = progress or (lambda s: None)
            say("deriving the equations of motion (SymPy)")
            t0 = time.perf_counter()
            eqs = load_equations(structure, cache_dir=cache_dir, force=force)
            t1 = time.perf_counter()
            say("generating code (common-subexpression elimination)")
            source, sizes = generate_source(eqs)
            t2 = time.perf_counter()
            info = {"structure": structure.describe(), "key": key, "sizes": sizes,
                    "ops_symbolic": int(sum(s["ops_before_cse"] for s in sizes.values())),
                    "timings": {"derivation": eqs.timings.get("total", t1 - t0),
                                "load_or_derive": t1 - t0, "codegen": t2 - t1}}
            atomic_write_text(info_path, json.dumps(info, indent=2))
            # a process racing on the same key may have finished first: keep its (identical)
            # file, so that modules already imported from it keep their Numba cache valid
            if force or not src_path.exists():
                atomic_write_text(src_path, source)
            STATS["generations"] += 1
            mod = _import(src_path, key, jit)
            if jit:
                say("compiling (Numba)")
                t3 = time.perf_counter()
                _warm(mod, structure)
                info["timings"]["compile"] = time.perf_counter() - t3
                atomic_write_text(info_path, json.dumps(info, indent=2))
        else:
            STATS["disk_hits"] += 1
            mod = _import(src_path, key, jit)
            try:
                info = json.loads(info_path.read_text(encoding="utf-8"))
            except (OSError, ValueError):
                info = {}
        gm = GeneratedModel(key, src_path, mod, info)
        _MEMO[memo_key] = gm
        return gm


def _warm(mod, structure: TreeStructure) -> None:
    """Compile every kernel once (Numba then stores the machine code in the cache)."""
    n = structure.n
    p = np.zeros(P_THETA + n)
    p[P_ETA] = 1.0
    v = np.zeros(V_THETA + n)
    par = np.zeros(mod.N_PARAMETERS)
    mod.mass_matrix(p, par)
    mod.coriolis_matrix(p, v, par)
    mod.coriolis_vector(p, v, par)
    mod.generalized_gravity(p, par, 1.0)
    par_unit = np.ones(mod.N_PARAMETERS)  # any SPD-making numbers; only the types matter
    try:
        mod.forward_dynamics(p, v, v, par_unit, 1.0)
    except Exception:  # noqa: BLE001 - compiling is the point, not the value
        pass


def clear_memory_cache() -> None:
    """Forget the modules loaded in this process (the disk cache is kept)."""
    with _LOCK:
        _MEMO.clear()


# ---------------------------------------------------------------- engine
def _vec(x, n: int, name: str) -> np.ndarray:
    a = np.ascontiguousarray(x, dtype=np.float64)
    if a.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},), got {a.shape}")
    return a


class SymbolicEngine:
    """Equations of motion from the symbolic Boltzmann–Hamel derivation, as compiled kernels.

    ``M(θ) v̇ + C(p, v) v + E(p) = τ`` for the state layout of docs/conventions.md.

    Parameters
    ----------
    vehicle : Vehicle
    gravity : float [m/s^2]
        Gravitational acceleration along +z of the NED frame.
    cache_dir : path-like, optional
        Cache folder for the derivation and generated code (default:
        ``$ORNITHOPTER_CACHE_DIR`` or ``~/.cache/ornithopter``).
    jit : bool
        Compile the generated kernels with Numba (default; about 15 s the
        first time for the Slow Hawk, then loaded from the cache). False runs
        the same generated source as plain Python (milliseconds per call).

    Attributes
    ----------
    tree : TreeArrays
    gravity : float
    structure : TreeStructure
    parameters : (n_par,) ndarray
        The vehicle's numbers, in :attr:`SymbolicEquations.parameters` order.
    generated : GeneratedModel
    """

    def __init__(self, vehicle, *, gravity: float = 9.80665, cache_dir=None, jit: bool = True):
        self.tree = tree_arrays(vehicle)
        self.gravity = float(gravity)
        self.structure = tree_structure(self.tree)
        # kept writeable: Numba compiles read-only arrays as a separate type signature
        self.parameters = parameter_vector(self.tree, self.structure)
        self.cache_dir = cache_dir
        self.generated = load_generated(self.structure, cache_dir=cache_dir, jit=jit)
        mod = self.generated.module
        self._M, self._C, self._Cv = mod.mass_matrix, mod.coriolis_matrix, mod.coriolis_vector
        self._E, self._fd = mod.generalized_gravity, mod.forward_dynamics
        self._nq, self._nv = self.tree.nq, self.tree.nv

    def mass_matrix(self, p) -> np.ndarray:
        """(nv, nv) ndarray [kg, kg m, kg m^2]: M(θ), symmetric positive definite."""
        return self._M(_vec(p, self._nq, "p"), self.parameters)

    def coriolis_matrix(self, p, v) -> np.ndarray:
        """(nv, nv) ndarray: C(p, v) of eq (12); Ṁ − 2C is skew-symmetric."""
        return self._C(_vec(p, self._nq, "p"), _vec(v, self._nv, "v"), self.parameters)

    def coriolis_vector(self, p, v) -> np.ndarray:
        """(nv,) ndarray [N, N m]: C(p, v) v."""
        return self._Cv(_vec(p, self._nq, "p"), _vec(v, self._nv, "v"), self.parameters)

    def generalized_gravity(self, p) -> np.ndarray:
        """(nv,) ndarray [N, N m]: E, the gravity term on the left-hand side (η normalised first)."""
        return self._E(_vec(p, self._nq, "p"), self.parameters, self.gravity)

    def forward_dynamics(self, p, v, tau) -> np.ndarray:
        """(nv,) ndarray: v̇ = M⁻¹ (τ − C v − E) for generalized forces τ (nv,)."""
        return self._fd(_vec(p, self._nq, "p"), _vec(v, self._nv, "v"), _vec(tau, self._nv, "tau"),
                        self.parameters, self.gravity)

    def nonlinear_effects(self, p, v) -> np.ndarray:
        """(nv,) ndarray [N, N m]: C(p, v) v + E(p)."""
        return self.coriolis_vector(p, v) + self.generalized_gravity(p)

    def inverse_dynamics(self, p, v, vdot) -> np.ndarray:
        """(nv,) ndarray [N, N m]: τ = M v̇ + C v + E."""
        return self.mass_matrix(p) @ _vec(vdot, self._nv, "vdot") + self.nonlinear_effects(p, v)

    def kinetic_energy(self, p, v) -> float:
        """float [J]: T = ½ vᵀ M v."""
        v = _vec(v, self._nv, "v")
        return float(0.5 * v @ self.mass_matrix(p) @ v)

    def equations(self) -> SymbolicEquations:
        """SymbolicEquations: the symbolic matrices behind this engine (from the cache)."""
        return load_equations(self.structure, cache_dir=self.cache_dir)
