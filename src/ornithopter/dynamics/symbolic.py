"""Symbolic equations of motion by the Boltzmann–Hamel method (paper eqs 6–12).

The kinetic energy (7) of a vehicle's tree is formed with SymPy, the
Boltzmann–Hamel equations (8)–(10) are applied with the kinematic matrix J of
eq (6) (quaternion block included), its left inverse J⁺ and the Hamel
matrices A_k, and the result is partitioned into the canonical form

    M(θ) v̇ + C(p, v) v + E(p) = τ

with C the factorisation of eq (12) (Ṁ − 2C skew-symmetric) and E the
generalized gravity, J ᵀ (∂V/∂p)ᵀ with V the potential energy.

One derivation serves every vehicle of the same **structure**; all mass
properties and geometry stay symbolic and are substituted at run time. The
structure (:class:`TreeStructure`) is

* the parent index of every body;
* for every joint, whether its axis lies along a coordinate axis of the child
  frame (``"x"``, ``"y"`` or ``"z"``, the sign being a parameter σ = ±1) or is
  a general unit vector (``"general"``);
* for every joint, whether its fixed rotation is the identity (no parameters)
  or general (nine parameters ``W_b..``, its entries).

A general axis u is handled by turning the child body's frame by a fixed
rotation Q with third column u (its *joint frame*), so that every joint turns
about a coordinate axis; that body's mass properties and its children's joint
data are then expressed in the joint frame, and its fixed rotation becomes
R0 Q (always general). :func:`parameter_vector` does this conversion.

Parameters (in :attr:`SymbolicEquations.parameters` order): per body ``b``
its mass ``m_b``, its first moment ``h_b = m_b c_b`` about its frame origin
(3) and its inertia tensor ``K_b`` about its frame origin (6: xx, yy, zz, xy,
xz, yz), in its joint frame — the "barycentric" parameters in which M, C and
E are linear; then per joint its origin ``o_b`` in the parent's joint frame
(3), its axis sign ``sigma_b`` (coordinate axes only) and its fixed rotation
``W_b`` (when general). The gravity ``g`` is a separate symbol.

Everything is assembled in the root frame K_0 about its origin: a body's
spatial inertia is moved there by the parallel-axis theorem, so composite
inertias of subtrees are plain sums and the vehicle's total mass appears
exactly on the translational block of M. Quaternion-dependent terms are
reduced modulo the unit-norm constraint η·η = 1 (the generated numeric code
normalises η on entry).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
import sympy as sp

from ..kinematics import TreeArrays, tree_arrays
from ..layout import ETA, P_THETA, POSITION, THETA, THETA_DOT, TWIST, V_B, V_THETA, W_B
from ._layout import BODY_RATE

__all__ = ["SymbolicEquations"]

_AXES = ("x", "y", "z")

#: Kinematic entries with more operations than this become named intermediate
#: symbols (evaluated once in the generated code), which keeps deep or general
#: trees from growing exponentially; small entries stay explicit.
_ATOM_OPS = 6


# ---------------------------------------------------------------- structure
@dataclass(frozen=True)
class TreeStructure:
    """What a symbolic derivation depends on (everything else is a parameter).

    Attributes
    ----------
    parent : tuple of int
        Parent index of every body, -1 for the root (``parent[b] < b``).
    axis : tuple of str
        Per joint (body 1 … nb-1): ``"x"``, ``"y"``, ``"z"`` when the joint axis
        is ±e_x, ±e_y or ±e_z of the child frame, ``"general"`` otherwise.
    fixed_rotation : tuple of bool
        Per joint: True when the fixed rotation R0 is not the identity.
    """

    parent: tuple[int, ...]
    axis: tuple[str, ...]
    fixed_rotation: tuple[bool, ...]

    @property
    def nb(self) -> int:
        """int: number of bodies."""
        return len(self.parent)

    @property
    def n(self) -> int:
        """int: number of joints."""
        return len(self.parent) - 1

    def describe(self) -> str:
        """A one-line text description, used in cache keys and reports."""
        joints = []
        for b in range(1, self.nb):
            joints.append(f"{b}<-{self.parent[b]}:{self.axis[b - 1]}:{'R0' if self.fixed_rotation[b - 1] else 'I'}")
        return f"nb={self.nb};" + ",".join(joints)


def _axis_kind(axis) -> str:
    a = np.asarray(axis, dtype=float)
    k = int(np.argmax(np.abs(a)))
    return _AXES[k] if np.all(np.delete(a, k) == 0.0) and abs(a[k]) == 1.0 else "general"


def tree_structure(vehicle) -> TreeStructure:
    """The :class:`TreeStructure` of a vehicle (or of its :class:`TreeArrays`)."""
    t = vehicle if isinstance(vehicle, TreeArrays) else tree_arrays(vehicle)
    axis = [_axis_kind(t.axis[b]) for b in range(1, t.nb)]
    rot = []
    for b in range(1, t.nb):
        a = int(t.parent[b])
        parent_general = a > 0 and axis[a - 1] == "general"
        rot.append(axis[b - 1] == "general" or parent_general or not np.array_equal(t.R0[b], np.eye(3)))
    return TreeStructure(tuple(int(x) for x in t.parent), tuple(axis), tuple(rot))


def _axis_frame(u) -> np.ndarray:
    """A rotation Q whose third column is the unit vector u (the joint frame of a general axis)."""
    u = np.asarray(u, dtype=float)
    u = u / np.linalg.norm(u)
    helper = np.eye(3)[int(np.argmin(np.abs(u)))]
    x = np.cross(helper, u)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(u, x), u])


def parameter_vector(vehicle, structure: TreeStructure | None = None) -> np.ndarray:
    """Numeric values of the parameters of a vehicle, in :attr:`SymbolicEquations.parameters` order.

    Body quantities are expressed in the body's *joint frame*: the body frame
    itself for a root or a coordinate-axis joint, and for a general axis u the
    body frame turned by a fixed rotation Q (third column u) so that the joint
    turns about its z axis. A joint's origin is in its parent's joint frame and
    its fixed rotation maps its joint frame into the parent's.

    Parameters
    ----------
    vehicle : Vehicle or TreeArrays
    structure : TreeStructure, optional
        Defaults to the vehicle's own structure; must match it.

    Returns
    -------
    (n_par,) ndarray
        Masses [kg], first moments [kg m], inertias about the frame origins
        [kg m^2], joint origins [m], axis signs [-], fixed-rotation entries [-].
    """
    t = vehicle if isinstance(vehicle, TreeArrays) else tree_arrays(vehicle)
    own = tree_structure(t)
    structure = own if structure is None else structure
    if structure != own:
        raise ValueError(f"vehicle structure {own.describe()} does not match {structure.describe()}")
    Q = [np.eye(3)]
    for b in range(1, t.nb):
        Q.append(_axis_frame(t.axis[b]) if structure.axis[b - 1] == "general" else np.eye(3))
    out: list[float] = []
    for b in range(t.nb):
        m = float(t.mass[b])
        c = np.asarray(t.com[b], dtype=float)
        K = np.asarray(t.inertia[b], dtype=float) + m * (c @ c * np.eye(3) - np.outer(c, c))
        K = Q[b].T @ K @ Q[b]
        out += [m, *(Q[b].T @ (m * c))]
        out += [K[0, 0], K[1, 1], K[2, 2], K[0, 1], K[0, 2], K[1, 2]]
    for b in range(1, t.nb):
        a = int(t.parent[b])
        out += list(Q[a].T @ np.asarray(t.origin[b], dtype=float))
        kind = structure.axis[b - 1]
        if kind != "general":
            out.append(float(np.sign(t.axis[b][_AXES.index(kind)])))
        if structure.fixed_rotation[b - 1]:
            out += list((Q[a].T @ np.asarray(t.R0[b], dtype=float) @ Q[b]).ravel())
    return np.array(out, dtype=float)


# ---------------------------------------------------------------- helpers
def _skew(a) -> sp.Matrix:
    return sp.Matrix([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])


def quaternion_matrices(eta):
    """R(η) (homogeneous quadratic form, body→inertial) and Q(η) (η̇ = ½ Q ω), symbolic."""
    e0, e1, e2, e3 = eta
    e = sp.Matrix([e1, e2, e3])
    R = (e0**2 - e1**2 - e2**2 - e3**2) * sp.eye(3) + 2 * e * e.T + 2 * e0 * _skew(e)
    Q = sp.Matrix([[-e1, -e2, -e3], [e0, -e3, e2], [e3, e0, -e1], [-e2, e1, e0]])
    return R, Q


def _reduce_unit(expr, eta):
    """Remainder of a polynomial in η modulo η·η − 1 (lex order, η0 first)."""
    expr = sp.expand(expr)
    if expr == 0 or not expr.has(*eta):
        return expr
    constraint = sum(e**2 for e in eta) - 1
    _, rem = sp.reduced(expr, [constraint], *eta, order="lex")
    return sp.expand(rem)


def _collect(expr, syms):
    """Write a polynomial linear in ``syms`` as Σ factor(coefficient) · symbol."""
    poly = sp.Poly(expr, *syms)
    out = 0
    for monom, coeff in poly.terms():
        term = sp.factor(coeff)
        for s, k in zip(syms, monom):
            term *= s**k
        out += term
    return out


@lru_cache(maxsize=8)
def _hamel_base(n: int):
    """J, J⁺ and Γ_k = Jᵀ A_k J (reduced with |η| = 1) of a floating base with n joints."""
    r = sp.Matrix(sp.symbols("r_x r_y r_z", real=True))
    eta = sp.Matrix(sp.symbols("eta_0:4", real=True))
    theta = sp.Matrix(sp.symbols(f"theta_1:{n + 1}", real=True)) if n else sp.zeros(0, 1)
    p = sp.Matrix.vstack(r, eta, theta)
    R, Q = quaternion_matrices(eta)
    nq, nv = P_THETA + n, V_THETA + n
    J = sp.zeros(nq, nv)
    J[POSITION, V_B] = R
    J[ETA, W_B] = Q / 2
    Jp = sp.zeros(nv, nq)
    Jp[V_B, POSITION] = R.T
    Jp[W_B, ETA] = 2 * Q.T
    for j in range(n):
        J[P_THETA + j, V_THETA + j] = 1
        Jp[V_THETA + j, P_THETA + j] = 1
    dJp = [Jp.diff(p[j]) for j in range(nq)]  # dJp[j][k, i] = ∂J⁺_ki / ∂p_j
    Gammas = []
    for k in range(nv):
        A = sp.zeros(nq, nq)
        for i in range(nq):
            for j in range(nq):
                A[i, j] = dJp[j][k, i] - dJp[i][k, j]
        if A.is_zero_matrix:
            Gammas.append(sp.zeros(nv, nv))
            continue
        G = J.T * A * J
        Gammas.append(G.applyfunc(lambda x: _reduce_unit(x, list(eta))))
    return p, J, Jp, tuple(Gammas)


# ---------------------------------------------------------------- equations
@dataclass(eq=False)
class SymbolicEquations:
    """The symbolic canonical-form equations M(θ) v̇ + C(p, v) v + E(p) = τ of a tree structure.

    Attributes
    ----------
    structure : TreeStructure
    p : sympy Matrix (7 + n, 1)
        Position symbols [r_x, r_y, r_z, η0…η3, θ_1…θ_n].
    v : sympy Matrix (6 + n, 1)
        Velocity symbols [v_x, v_y, v_z, ω_x, ω_y, ω_z, θ̇_1…θ̇_n].
    parameters : tuple of sympy Symbol
        Mass-property and geometry symbols (see the module docstring), the
        order of :func:`parameter_vector`.
    g : sympy Symbol
        Gravitational acceleration [m/s^2].
    M : sympy Matrix (nv, nv)
        Mass matrix, the Hessian of T in v; depends on θ only.
    C : sympy Matrix (nv, nv)
        Coriolis/centrifugal matrix of eq (12); Ṁ − 2C is skew-symmetric.
    E : sympy Matrix (nv, 1)
        Generalized gravity (left-hand side), valid for |η| = 1.
    T : sympy Expr
        Kinetic energy (7) [J].
    V : sympy Expr
        Potential energy [J] (NED: V = −Σ m_b g e_z·r_b).
    J, J_pinv : sympy Matrix
        Kinematic matrix of eq (6) (ṗ = J v) and its left inverse.
    Gamma : tuple of sympy Matrix
        The Hamel matrices Γ_k = Jᵀ A_k J of eq (9), reduced with |η| = 1.
    timings : dict
        Seconds spent in each derivation stage.
    atoms : tuple of (Symbol, Expr)
        Named intermediate kinematic quantities (entries ``A_b_i`` of body b's
        rotation into K_0, entries ``P_b_i`` of its origin in K_0) that M, C
        and E may contain, in evaluation order; :meth:`explicit` substitutes
        them. Empty for shallow trees of coordinate-axis joints (the Slow Hawk).
    dM : tuple of sympy Matrix
        ∂M/∂θ_j for every joint j (total derivatives), (nv, nv) each.
    """

    structure: TreeStructure
    p: sp.Matrix
    v: sp.Matrix
    parameters: tuple
    g: sp.Symbol
    M: sp.Matrix
    C: sp.Matrix
    E: sp.Matrix
    T: sp.Expr
    V: sp.Expr
    J: sp.Matrix
    J_pinv: sp.Matrix
    Gamma: tuple
    timings: dict = field(default_factory=dict)
    atoms: tuple = ()
    dM: tuple = ()

    @property
    def theta(self) -> sp.Matrix:
        """sympy Matrix (n, 1): joint-angle symbols."""
        return self.p[THETA, 0]

    @property
    def theta_dot(self) -> sp.Matrix:
        """sympy Matrix (n, 1): joint-rate symbols."""
        return self.v[THETA_DOT, 0]

    @property
    def coriolis_vector(self) -> sp.Matrix:
        """sympy Matrix (nv, 1): C v."""
        return self.C * self.v

    def explicit(self) -> "SymbolicEquations":
        """The same equations with the intermediate symbols (:attr:`atoms`) substituted."""
        if not self.atoms:
            return self
        defs: dict = {}
        for sym, e in self.atoms:
            defs[sym] = e.xreplace(defs)
        sub = lambda x: x.xreplace(defs)  # noqa: E731
        return SymbolicEquations(
            self.structure, self.p, self.v, self.parameters, self.g,
            self.M.applyfunc(sub), self.C.applyfunc(sub), self.E.applyfunc(sub), sub(self.T), sub(self.V),
            self.J, self.J_pinv, self.Gamma, dict(self.timings), (),
            tuple(d.applyfunc(sub) for d in self.dM),
        )

    def parameter_values(self, vehicle, *, gravity: float | None = None) -> dict:
        """Map every parameter symbol (and ``g`` if ``gravity`` is given) to a vehicle's number."""
        vals = dict(zip(self.parameters, (sp.Float(x) for x in parameter_vector(vehicle, self.structure))))
        if gravity is not None:
            vals[self.g] = sp.Float(gravity)
        return vals

    def substitute(self, vehicle, *, gravity: float | None = 9.80665) -> "SymbolicEquations":
        """The same equations with a vehicle's numbers (and ``gravity`` unless None) substituted.

        The returned M, C, E, T, V depend only on the state symbols ``p`` and ``v``.
        """
        vals = self.parameter_values(vehicle, gravity=gravity)
        sub = lambda x: x.xreplace(vals)  # noqa: E731
        return SymbolicEquations(
            self.structure, self.p, self.v, (), self.g if gravity is None else sp.Float(gravity),
            self.M.applyfunc(sub), self.C.applyfunc(sub), self.E.applyfunc(sub), sub(self.T), sub(self.V),
            self.J, self.J_pinv, self.Gamma, dict(self.timings),
            tuple((a, sub(e)) for a, e in self.atoms),
            tuple(d.applyfunc(sub) for d in self.dM),
        )

    def latex(self, *, which: str = "MCE") -> str:
        """LaTeX (``align*`` environment) of the matrices named in ``which`` (letters of "MCE").

        Intermediate symbols are substituted first (:meth:`explicit`), so the
        result can be long for general trees.
        """
        names = _latex_names(self)
        parts = []
        eqs = self.explicit()
        for w in which:
            mat = {"M": eqs.M, "C": eqs.C, "E": eqs.E}[w]
            parts.append(f"{w} &= {sp.latex(mat, symbol_names=names, mat_delim='(')}")
        return "\\begin{align*}\n" + " \\\\\n".join(parts) + "\n\\end{align*}\n"

    def count_ops(self) -> int:
        """int: operation count of M, C and E together (before common-subexpression elimination)."""
        return int(sum(sp.count_ops(x) for m in (self.M, self.C, self.E) for x in m))


def _latex_names(eqs: SymbolicEquations) -> dict:
    names = {}
    n = eqs.structure.n
    for s in eqs.p[POSITION]:
        names[s] = f"r_{{{s.name[-1]}}}"
    for i, s in enumerate(eqs.p[ETA]):
        names[s] = f"\\eta_{{{i}}}"
    for i in range(n):
        names[eqs.p[P_THETA + i]] = f"\\theta_{{{i + 1}}}"
        names[eqs.v[V_THETA + i]] = f"\\dot{{\\theta}}_{{{i + 1}}}"
    for s, c in zip(eqs.v[V_B], "xyz"):
        names[s] = f"v_{{{c}}}"
    for s, c in zip(eqs.v[W_B], "xyz"):
        names[s] = f"\\omega_{{{c}}}"
    for s in eqs.parameters:
        head, _, tail = s.name.partition("_")
        head = {"sigma": "\\sigma"}.get(head, head)
        names[s] = f"{head}_{{{tail}}}"
    return names


def _body_parameters(b: int):
    m = sp.Symbol(f"m_{b}", positive=True)
    h = sp.Matrix(sp.symbols(f"h_{b}x h_{b}y h_{b}z", real=True))
    kxx, kyy, kzz, kxy, kxz, kyz = sp.symbols(f"K_{b}xx K_{b}yy K_{b}zz K_{b}xy K_{b}xz K_{b}yz", real=True)
    K = sp.Matrix([[kxx, kxy, kxz], [kxy, kyy, kyz], [kxz, kyz, kzz]])
    return m, h, K, [m, *h, kxx, kyy, kzz, kxy, kxz, kyz]


def derive_structure(structure: TreeStructure) -> SymbolicEquations:
    """Derive the symbolic equations of motion of a tree structure (no cache; see :func:`ornithopter.dynamics.codegen.derive_equations`).

    Parameters
    ----------
    structure : TreeStructure

    Returns
    -------
    SymbolicEquations
    """
    t0 = time.perf_counter()
    nb, n = structure.nb, structure.n
    nv = V_THETA + n
    p, J, Jp, Gammas = _hamel_base(n)
    eta = list(p[ETA])
    theta = list(p[THETA])
    v = sp.Matrix(
        list(sp.symbols("v_x v_y v_z omega_x omega_y omega_z", real=True))
        + list(sp.symbols(f"thetadot_1:{n + 1}", real=True))
    )
    g = sp.Symbol("g", positive=True)
    t_hamel = time.perf_counter()

    # --- kinematics in the root frame: rotation, origin, joint twist of every body
    params: list = []
    mass, first, inertia = [], [], []
    for b in range(nb):
        m, h, K, syms = _body_parameters(b)
        mass.append(m)
        first.append(h)
        inertia.append(K)
        params += syms
    atoms: list = []  # (symbol, definition) in evaluation order
    datoms: dict = {}  # symbol -> {joint index: ∂symbol/∂θ_j}

    def atomize(mat, name):
        """Replace the larger entries of a kinematic matrix by named intermediate symbols."""
        out = sp.Matrix(mat)
        for idx in range(len(out)):
            e = out[idx]
            if sp.count_ops(e) > _ATOM_OPS:
                sym = sp.Symbol(f"{name}{idx}", real=True)
                atoms.append((sym, e))
                out[idx] = sym
        return out

    R = [sp.eye(3)]
    pos = [sp.zeros(3, 1)]
    axis0 = [None]
    path = [[]]  # joints (body indices) between the root and body b, b included
    for b in range(1, nb):
        a = structure.parent[b]
        path.append(path[a] + [b])
        o = sp.Matrix(sp.symbols(f"o_{b}x o_{b}y o_{b}z", real=True))
        params += list(o)
        th = theta[b - 1]
        kind = structure.axis[b - 1]
        c, s_ = sp.cos(th), sp.sin(th)
        u = sp.zeros(3, 1)
        if kind == "general":  # rotation about z of the joint frame (see parameter_vector)
            k = 2
        else:
            k = _AXES.index(kind)
            sig = sp.Symbol(f"sigma_{b}", real=True)
            params.append(sig)
            s_ = sig * s_
        u[k] = 1 if kind == "general" else sig
        i, j = (k + 1) % 3, (k + 2) % 3
        Rj = sp.eye(3)
        Rj[i, i], Rj[i, j], Rj[j, i], Rj[j, j] = c, -s_, s_, c
        if structure.fixed_rotation[b - 1]:
            W = sp.Matrix(3, 3, sp.symbols(" ".join(f"W_{b}{x}{y}" for x in "xyz" for y in "xyz"), real=True))
            params += list(W)
            Rpa = R[a] * W
        else:
            Rpa = R[a]
        ax = Rpa * u  # joint axis in K_0 (independent of its own angle)
        Rb = atomize(Rpa * Rj, f"A_{b}_")
        pb = atomize(pos[a] + R[a] * o, f"P_{b}_")
        for idx in range(9):
            if isinstance(Rb[idx], sp.Symbol) and Rb[idx].name.startswith(f"A_{b}_"):
                datoms[Rb[idx]] = {}
        for jb in path[b]:
            dR = _skew(axis0[jb] if jb != b else ax) * Rb
            for idx in range(9):
                if Rb[idx] in datoms:
                    datoms[Rb[idx]][jb - 1] = dR[idx]
        for idx in range(3):
            if isinstance(pb[idx], sp.Symbol) and pb[idx].name.startswith(f"P_{b}_"):
                datoms[pb[idx]] = {jb - 1: (_skew(axis0[jb]) * (pb - pos[jb]))[idx] for jb in path[a]}
        R.append(Rb)
        pos.append(pb)
        axis0.append(ax)
    twist = [None] + [sp.Matrix.vstack(_skew(pos[b]) * axis0[b], axis0[b]) for b in range(1, nb)]
    atom_set = set(datoms)

    def dtheta(expr, j):
        """Total derivative ∂expr/∂θ_j (explicit θ_j and through the intermediate symbols)."""
        expr = sp.sympify(expr)
        out = expr.diff(theta[j])
        for sym in expr.free_symbols & atom_set:
            d = datoms[sym].get(j, 0)
            if d != 0:
                out += expr.diff(sym) * d
        return out

    # --- spatial inertia of every body about the root origin, in K_0
    def spatial(b):
        m, hb = mass[b], R[b] * first[b]
        rb = pos[b]
        h = m * rb + hb
        Sr, Sh = _skew(rb), _skew(hb)
        K = R[b] * inertia[b] * R[b].T - m * Sr * Sr - Sr * Sh - Sh * Sr
        Phi = sp.zeros(6, 6)
        Phi[0:3, 0:3] = m * sp.eye(3)
        Phi[0:3, 3:6] = -_skew(h)
        Phi[3:6, 0:3] = _skew(h)
        Phi[3:6, 3:6] = K
        return Phi

    Phi = [spatial(b) for b in range(nb)]
    children = [[c for c in range(nb) if structure.parent[c] == b] for b in range(nb)]
    comp = [None] * nb
    for b in reversed(range(nb)):
        comp[b] = Phi[b] + sum((comp[c] for c in children[b]), sp.zeros(6, 6))

    def ancestors(b):
        out = []
        while b > 0:
            out.append(b)
            b = structure.parent[b]
        return out

    # --- kinetic energy (7): T = ½ Σ_b V_bᵀ Φ_b V_b with V_b the body's twist at the root origin
    vb = v[TWIST, 0]
    T = 0
    for b in range(nb):
        Vb = vb + sum((twist[a] * v[BODY_RATE + a] for a in ancestors(b)), sp.zeros(6, 1))
        T += (Vb.T * Phi[b] * Vb)[0, 0] / 2

    # --- M = ∂²T/∂v², assembled from composite inertias (exact Hessian of the quadratic form)
    M = sp.zeros(nv, nv)
    M[TWIST, TWIST] = comp[0]
    for b in range(1, nb):
        col = comp[b] * twist[b]
        M[TWIST, BODY_RATE + b] = col
        M[BODY_RATE + b, TWIST] = col.T
        anc = ancestors(b)
        for a in anc:  # a is b or an ancestor of b: the composite of the deeper one (b) couples them
            val = (twist[a].T * comp[b] * twist[b])[0, 0]
            M[BODY_RATE + a, BODY_RATE + b] = val
            M[BODY_RATE + b, BODY_RATE + a] = val
    t_mass = time.perf_counter()

    # --- Boltzmann–Hamel (8)–(10) and the factorisation (12)
    nq = 7 + n
    # M depends on p through θ only: ∂M/∂p_j is zero for r and η
    dM = [None] * 7 + [M.applyfunc(lambda x, j=j: dtheta(x, j)) for j in range(n)]
    Jv = J * v
    Mdot = sp.zeros(nv, nv)
    for j in range(7, nq):
        Mdot += dM[j] * Jv[j]
    Mv = M * v
    X = sp.zeros(nv, nq)  # X = ∂(M v)/∂p
    for j in range(7, nq):
        X[:, j] = dM[j] * v
    B = sp.zeros(nv, nv)  # Σ_k [∂T/∂v_k] Γ_k
    for k in range(nv):
        if not Gammas[k].is_zero_matrix:
            B += Mv[k] * Gammas[k]
    XJ = X * J
    C = Mdot / 2 + B + (XJ - XJ.T) / 2
    t_coriolis = time.perf_counter()

    # --- gravity from the potential energy V = −g e_zᵀ Σ_b m_b r_b (NED, z down)
    Hs = sp.Matrix(sp.symbols("H_x H_y H_z", real=True))
    mt = sp.Symbol("m_total", positive=True)
    Rq, _ = quaternion_matrices(eta)
    ez = sp.Matrix([0, 0, 1])
    r = p[POSITION, 0]
    Vgen = -g * (ez.T * (mt * r + Rq * Hs))[0, 0]
    dV = sp.Matrix([[Vgen.diff(p[j]) for j in range(P_THETA)]])  # base part: H held fixed
    Ebase = (J[:P_THETA, TWIST].T * dV.T).applyfunc(lambda x: _collect(_reduce_unit(x, eta), [mt, *Hs]))
    # first moment of the whole vehicle about the root origin, in K_0
    Hvec = sum((mass[b] * pos[b] + R[b] * first[b] for b in range(nb)), sp.zeros(3, 1))
    mtot = sum(mass)
    subsH = {Hs[0]: Hvec[0], Hs[1]: Hvec[1], Hs[2]: Hvec[2], mt: mtot}
    E = sp.zeros(nv, 1)
    E[0:6, 0] = Ebase.xreplace(subsH)
    V = Vgen.xreplace(subsH)
    for j in range(n):
        E[6 + j, 0] = dtheta(V, j)  # J's joint block is the identity
    t_gravity = time.perf_counter()

    timings = {
        "hamel": t_hamel - t0,
        "mass_matrix": t_mass - t_hamel,
        "coriolis": t_coriolis - t_mass,
        "gravity": t_gravity - t_coriolis,
        "total": t_gravity - t0,
    }
    return SymbolicEquations(structure, p, v, tuple(params), g, M, C, E, T, V, J, Jp, Gammas, timings,
                             tuple(atoms), tuple(dM[7:]))
