"""One Model object over both dynamics engines.

The equations of motion of a floating-base tree in canonical form (paper eq 11),

    M(p) v̇ + C(p, v) v + E(p) = τ + f_ext,

with p = [r, η, θ] (7 + n), v = [v, ω, θ̇] (6 + n), E the generalized gravity
(left-hand side) and f_ext any generalized external force (right-hand side,
e.g. aerodynamics from :meth:`Model.generalized_force`). The kinematic
equation is ṗ = J(p) v (:mod:`.kinematic_equation`).

Two engines give the same answers: ``"numeric"`` (recursive spatial algebra
compiled with Numba, :mod:`.recursive`) and ``"symbolic"`` (the paper's
Boltzmann–Hamel derivation with SymPy and generated code, :mod:`.symbolic`).
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import cho_factor, cho_solve

from .. import kinematics
from ..errors import InputError
from ..kinematics import TreeArrays, tree_arrays
from ..layout import ETA, POSITION, THETA, TWIST
from ..rotations import quat_to_matrix
from ..vehicle.description import Vehicle
from . import kinematic_equation as _km
from ._layout import updated_tree
from .algorithms import Data

__all__ = ["Model"]

_ND, _F8, _empty = np.ndarray, np.dtype(np.float64), np.empty

#: Names accepted by ``Model(..., engine=...)``.
ENGINES = ("numeric", "symbolic")


def _make_engine(vehicle: Vehicle, name: str, gravity: float):
    if name == "numeric":
        from .recursive import RecursiveEngine

        return RecursiveEngine(vehicle, gravity=gravity)
    if name == "symbolic":
        from .codegen import SymbolicEngine  # imported lazily: SymPy work happens only when asked for

        return SymbolicEngine(vehicle, gravity=gravity)
    raise ValueError(f"engine must be one of {ENGINES}, got {name!r}")


class Model:
    """Equations of motion of a vehicle (immutable; every method is a pure function of its arguments).

    Parameters
    ----------
    vehicle : Vehicle
        The tree of rigid bodies.
    engine : {"numeric", "symbolic"}, optional
        Which engine evaluates M, C and E (default ``"numeric"``).
    gravity : float, optional [m/s^2]
        Gravitational acceleration along +z_I (NED); 0 switches gravity off.

    Attributes
    ----------
    vehicle : Vehicle
    tree : TreeArrays
    n : int
        Number of joints.
    nq, nv : int
        Lengths of p (7 + n) and v (6 + n).
    engine_name : str
    engine : object
        The engine instance (``RecursiveEngine`` or ``SymbolicEngine``).
    gravity : float [m/s^2]

    Examples
    --------
    >>> import numpy as np, ornithopter as orn
    >>> model = Model(orn.slow_hawk())
    >>> p = np.r_[0, 0, 0, 1, 0, 0, 0, np.zeros(model.n)]
    >>> v = np.zeros(model.nv)
    >>> M, C, E = model.mass_matrix(p), model.coriolis_matrix(p, v), model.generalized_gravity(p)
    """

    __slots__ = ("vehicle", "tree", "n", "nq", "nv", "engine_name", "engine", "gravity", "_zeros", "_fd", "_ctx",
                 "_fdk")

    def __init__(self, vehicle: Vehicle, *, engine: str = "numeric", gravity: float = 9.80665):
        if not isinstance(vehicle, Vehicle):
            raise TypeError(f"vehicle must be a Vehicle, got {type(vehicle).__name__}")
        gravity = float(gravity)
        if not np.isfinite(gravity):
            raise ValueError(f"gravity must be finite, got {gravity}")
        eng = _make_engine(vehicle, engine, gravity)
        self._set(vehicle, tree_arrays(vehicle), engine, eng, gravity)

    def _set(self, vehicle: Vehicle, tree: TreeArrays, engine_name: str, eng, gravity: float) -> None:
        zeros = np.zeros(tree.nv)
        zeros.setflags(write=False)
        for k, val in (("vehicle", vehicle), ("tree", tree), ("n", tree.n), ("nq", tree.nq), ("nv", tree.nv),
                       ("engine_name", engine_name), ("engine", eng), ("gravity", gravity), ("_zeros", zeros),
                       ("_fd", getattr(eng, "forward_dynamics", None)), ("_ctx", getattr(eng, "context", None)),
                       ("_fdk", None)):
            object.__setattr__(self, k, val)

    def with_vehicle(self, vehicle: Vehicle) -> "Model":
        """The model of a vehicle of the same tree topology, reusing this model's packed structure.

        Made for parameter changes that keep the tree (new masses, centres of
        mass, inertias, joint placements or axes, surfaces, stroke): no engine
        is rebuilt from scratch and nothing already packed is packed again.

        Parameters
        ----------
        vehicle : Vehicle
            The changed vehicle. Its ``parent_indices`` must equal this model's
            (same number of bodies, each body on the same parent); names,
            parameters, surfaces and stroke may differ.

        Returns
        -------
        Model
            The same engine kind and gravity. ``self`` when ``vehicle`` is this
            model's vehicle. With the numeric engine its packed tree shares
            ``parent`` with this one always, ``geom`` when the joint placements
            are equal and ``inertia`` when the inertial parameters are equal;
            when they differ only the changed arrays (the spatial inertias of
            the changed bodies) are recomputed. The result equals
            ``Model(vehicle, engine=..., gravity=...)`` to the last bit. The
            symbolic engine is made for the new vehicle (its derivation is
            cached per structure).

        Raises
        ------
        InputError
            When the tree topology differs (key ``vehicle``, the new parent
            indices as the value): build ``Model(vehicle)`` instead.
        TypeError
            When ``vehicle`` is not a Vehicle.

        Notes
        -----
        Only the topology is checked here: the vehicle itself was validated
        when it was constructed.

        Examples
        --------
        >>> import dataclasses, ornithopter as orn
        >>> model = Model(orn.slow_hawk())
        >>> tail = dataclasses.replace(model.vehicle.bodies[4], mass=0.05)
        >>> heavier = dataclasses.replace(model.vehicle, bodies=model.vehicle.bodies[:4] + (tail,))
        >>> new = model.with_vehicle(heavier)
        >>> new.packed.geom is model.packed.geom, new.packed.inertia is model.packed.inertia
        (True, False)
        """
        if not isinstance(vehicle, Vehicle):
            raise TypeError(f"vehicle must be a Vehicle, got {type(vehicle).__name__}")
        if vehicle is self.vehicle:
            return self
        if vehicle.parent_indices != self.vehicle.parent_indices:
            raise InputError("vehicle", list(vehicle.parent_indices),
                             f"with_vehicle needs the same tree topology (parent indices "
                             f"{list(self.vehicle.parent_indices)}); a different tree needs Model(vehicle)")
        tree = updated_tree(self.tree, self.vehicle.bodies, vehicle.bodies)
        if tree is self.tree:
            eng = self.engine
        elif self.engine_name == "numeric":
            eng = self.engine.repacked(tree)
        else:
            eng = _make_engine(vehicle, self.engine_name, self.gravity)
        new = object.__new__(Model)
        new._set(vehicle, tree, self.engine_name, eng, self.gravity)
        return new

    def create_data(self):
        """A fresh workspace of this model (Pinocchio's ``createData``).

        Returns
        -------
        ornithopter.dynamics.algorithms.Data
            Preallocated kinematics workspace and algorithm outputs, filled by
            :func:`~ornithopter.dynamics.algorithms.compute_kinematics`,
            :func:`~ornithopter.dynamics.algorithms.crba`,
            :func:`~ornithopter.dynamics.algorithms.rnea`,
            :func:`~ornithopter.dynamics.algorithms.aba` and
            :func:`~ornithopter.dynamics.algorithms.coriolis_matrix`.

        Raises
        ------
        InputError
            With the symbolic engine (the workspace is the numeric engine's).
        """
        if self.packed is None:
            raise InputError("engine", self.engine_name, "create_data needs the numeric engine (a packed tree)")
        return Data(self.tree.nb)

    def __setattr__(self, key, value):
        raise AttributeError(f"Model is immutable (cannot set {key!r})")

    def __repr__(self) -> str:
        return (f"Model({self.vehicle.name!r}, engine={self.engine_name!r}, gravity={self.gravity:g}, "
                f"n={self.n})")

    @property
    def packed(self):
        """PackedTree or None: the packed tree the compiled kernels read (numeric engine only)."""
        return getattr(self.engine, "packed", None)

    # ------------------------------------------------------------ helpers
    def _p(self, p) -> np.ndarray:
        p = np.asarray(p, dtype=np.float64)
        if p.shape != (self.nq,):
            raise ValueError(f"p must have shape ({self.nq},) = 7 + n, got {p.shape}")
        return p

    def _v(self, v, name: str = "v") -> np.ndarray:
        v = np.asarray(v, dtype=np.float64)
        if v.shape != (self.nv,):
            raise ValueError(f"{name} must have shape ({self.nv},) = 6 + n, got {v.shape}")
        return v

    def body_index(self, body) -> int:
        """Index of a body given by index or name (0 = root)."""
        if isinstance(body, str):
            try:
                return self.vehicle.body_names.index(body)
            except ValueError:
                raise KeyError(f"no body named {body!r} (bodies are {list(self.vehicle.body_names)})") from None
        b = int(body)
        if not 0 <= b < self.tree.nb:
            raise IndexError(f"body index {body} out of range 0..{self.tree.nb - 1}")
        return b

    # ------------------------------------------------------------ canonical form
    def mass_matrix(self, p) -> np.ndarray:
        """Mass matrix M(θ).

        Parameters
        ----------
        p : (nq,) array_like

        Returns
        -------
        M : (nv, nv) ndarray [kg, kg m, kg m^2]
            Symmetric positive definite; depends on θ only.
        """
        return self.engine.mass_matrix(self._p(p))

    def coriolis_matrix(self, p, v) -> np.ndarray:
        """Coriolis matrix C(p, v) of the paper's eq (12) factorization.

        ``Ṁ − 2C`` is skew-symmetric (Ṁ the derivative along the motion), i.e.
        ``Ṁ = C + Cᵀ``.

        Returns
        -------
        C : (nv, nv) ndarray [kg/s, kg m/s, kg m^2/s]
        """
        return self.engine.coriolis_matrix(self._p(p), self._v(v))

    def coriolis_vector(self, p, v) -> np.ndarray:
        """(nv,) ndarray [N, N m]: the velocity product C(p, v) v."""
        return self.engine.coriolis_vector(self._p(p), self._v(v))

    def generalized_gravity(self, p) -> np.ndarray:
        """(nv,) ndarray [N, N m]: gravity term E(p) (left-hand side).

        ``E = J(p)ᵀ (∂V/∂p)ᵀ`` with V the potential energy (the gradient of V
        mapped into the velocity coordinates); a level rigid body at rest has
        ``E = [0, 0, −m g, 0, 0, 0]`` (gravity pulls along +z, and E sits on the
        left-hand side).
        """
        return self.engine.generalized_gravity(self._p(p))

    def nonlinear_effects(self, p, v) -> np.ndarray:
        """(nv,) ndarray [N, N m]: C(p, v) v + E(p)."""
        p, v = self._p(p), self._v(v)
        f = getattr(self.engine, "nonlinear_effects", None)
        if f is not None:
            return f(p, v)
        return self.engine.coriolis_vector(p, v) + self.engine.generalized_gravity(p)

    def forward_dynamics(self, p, v, tau=None, f_ext=None, *, out=None) -> np.ndarray:
        """Accelerations v̇ solving M v̇ = τ + f_ext − C v − E.

        Parameters
        ----------
        p : (nq,) array_like
        v : (nv,) array_like
        tau : (nv,) array_like, optional [N, N m]
            Generalized actuation (zero if omitted); for a vehicle only the
            joint entries are physically actuated.
        f_ext : (nv,) array_like, optional [N, N m]
            Generalized external force (right-hand side), e.g. aerodynamics.
        out : (nv,) ndarray of float64, optional
            C-contiguous and writable: receives v̇ instead of a new array
            (for repeated calls; the result is the same to the last bit).

        Returns
        -------
        vdot : (nv,) ndarray [m/s^2, rad/s^2]
            ``out`` when given.

        Notes
        -----
        With the numeric engine the compiled kernel is
        ``ornithopter.dynamics._algorithms.forward_dynamics_packed`` on the
        tree packed into one array: CRBA + RNEA + a Cholesky solve for a tree
        of at most ``FD_CRBA_MAX_BODIES`` (12) bodies, the articulated-body
        algorithm above (both exact; they agree to rounding, about 1e-15
        relative for the Slow Hawk). A 1-d float64 ``ndarray`` goes to the
        kernel's one overload directly (no dispatch; the kernel checks the
        lengths and contiguity, nothing else is checked twice); other
        array-likes are converted first. The kernel's scratch is preallocated
        with the model (the tail of the packed array): the compiled call holds
        the GIL from start to end, so threads calling one model take turns and
        never share the scratch mid-call.
        """
        if f_ext is not None:
            rhs = self._v(f_ext, "f_ext") if tau is None else self._v(tau, "tau") + self._v(f_ext, "f_ext")
        else:
            rhs = self._zeros if tau is None else tau
        k = self._fdk
        if k is None:
            if self._ctx is None:
                return self._forward_dynamics_other(p, v, rhs, out)
            from .recursive import fd_entry

            k = fd_entry()
            object.__setattr__(self, "_fdk", k)
        if (p.__class__ is v.__class__ is rhs.__class__ is _ND and p.dtype is v.dtype is rhs.dtype is _F8
                and p.ndim == v.ndim == rhs.ndim == 1):
            if out is None:
                res = _empty(self.nv)
                if not k(self._ctx, p, v, rhs, res):
                    return res
            elif out.__class__ is _ND and out.dtype is _F8 and out.ndim == 1 and out.flags.writeable:
                if not k(self._ctx, p, v, rhs, out):
                    return out
        return self._fd(p, v, rhs, out)  # converts, or names the argument of a wrong shape

    def _forward_dynamics_other(self, p, v, rhs, out):
        p, v, rhs = self._p(p), self._v(v), self._v(rhs, "tau")
        if self._fd is not None:
            vdot = self._fd(p, v, rhs)
        else:
            M = self.engine.mass_matrix(p)
            b = rhs - self.engine.coriolis_vector(p, v) - self.engine.generalized_gravity(p)
            vdot = cho_solve(cho_factor(M), b)
        if out is None:
            return vdot
        if not (isinstance(out, np.ndarray) and out.dtype == np.float64 and out.shape == (self.nv,)
                and out.flags.writeable):
            raise ValueError(f"out must be a writable float64 array of shape ({self.nv},)")
        out[...] = vdot
        return out

    def forward_dynamics_batch(self, P, V, TAU=None) -> np.ndarray:
        """Forward dynamics of many states at once.

        Parameters
        ----------
        P : (N, nq) array_like
        V : (N, nv) array_like
        TAU : (N, nv) array_like, optional
            Total generalized force (τ + f_ext) per state; zero if omitted.

        Returns
        -------
        VDOT : (N, nv) ndarray
        """
        P = np.ascontiguousarray(P, dtype=np.float64)
        V = np.ascontiguousarray(V, dtype=np.float64)
        if P.ndim != 2 or P.shape[1] != self.nq or V.shape != (P.shape[0], self.nv):
            raise ValueError(f"P must be (N, {self.nq}) and V (N, {self.nv}); got {P.shape} and {V.shape}")
        TAU = np.zeros_like(V) if TAU is None else np.ascontiguousarray(TAU, dtype=np.float64)
        if TAU.shape != V.shape:
            raise ValueError(f"TAU must have shape {V.shape}, got {TAU.shape}")
        f = getattr(self.engine, "forward_dynamics_batch", None)
        if f is not None:
            return f(P, V, TAU)
        return np.array([self.forward_dynamics(p, v, t) for p, v, t in zip(P, V, TAU)])

    def inverse_dynamics(self, p, v, vdot, f_ext=None) -> np.ndarray:
        """Generalized force τ = M v̇ + C v + E − f_ext needed for the accelerations v̇.

        Returns
        -------
        tau : (nv,) ndarray [N, N m]
            The base entries are the wrench the base would need (zero for a
            free-flying vehicle's consistent accelerations).
        """
        p, v, vdot = self._p(p), self._v(v), self._v(vdot, "vdot")
        f = getattr(self.engine, "inverse_dynamics", None)
        if f is not None:
            tau = f(p, v, vdot)
        else:
            tau = self.engine.mass_matrix(p) @ vdot + self.nonlinear_effects(p, v)
        if f_ext is not None:
            tau = tau - self._v(f_ext, "f_ext")
        return tau

    def state_derivative(self, x, tau=None, f_ext=None) -> np.ndarray:
        """First-order form: ẋ = [J(p) v, v̇] for x = [p, v], (nq + nv,)."""
        x = np.asarray(x, dtype=np.float64)
        if x.shape != (self.nq + self.nv,):
            raise ValueError(f"x must have shape ({self.nq + self.nv},), got {x.shape}")
        p, v = x[: self.nq], x[self.nq:]
        return np.concatenate([_km.position_derivative(p, v), self.forward_dynamics(p, v, tau, f_ext)])

    # ------------------------------------------------------------ energy and momentum
    def kinetic_energy(self, p, v) -> float:
        """float [J]: T = ½ vᵀ M(θ) v."""
        v = self._v(v)
        return 0.5 * float(v @ self.mass_matrix(p) @ v)

    def center_of_mass(self, p) -> np.ndarray:
        """(3,) ndarray [m]: centre of mass of the whole vehicle in K_I."""
        p = self._p(p)
        M = self.engine.mass_matrix(p)
        m = M[0, 0]
        c0 = np.array([M[5, 1], M[3, 2], M[4, 0]]) / m  # M[3:6, 0:3] = m S(c)
        return p[POSITION] + quat_to_matrix(p[ETA]) @ c0

    def potential_energy(self, p) -> float:
        """float [J]: V = −Σ m_b g·r_b = −m g z_com (NED: V = m g h, h the altitude)."""
        p = self._p(p)
        m = self.engine.mass_matrix(p)[0, 0]
        return -float(m * self.gravity * self.center_of_mass(p)[2])

    def total_energy(self, p, v) -> float:
        """float [J]: T + V."""
        return self.kinetic_energy(p, v) + self.potential_energy(p)

    def _momentum(self, p, v):
        p, v = self._p(p), self._v(v)
        h0 = self.engine.mass_matrix(p)[TWIST] @ v  # [linear; angular about the root origin], K_0
        R = quat_to_matrix(p[ETA])
        P = R @ h0[:3]
        return P, R @ h0[3:] + np.cross(p[POSITION], P)

    def linear_momentum(self, p, v) -> np.ndarray:
        """(3,) ndarray [kg m/s]: linear momentum of the vehicle in K_I."""
        return self._momentum(p, v)[0]

    def angular_momentum(self, p, v) -> np.ndarray:
        """(3,) ndarray [kg m^2/s]: angular momentum of the vehicle about the inertial origin, in K_I."""
        return self._momentum(p, v)[1]

    # ------------------------------------------------------------ kinematics
    def kinematic_matrix(self, p) -> np.ndarray:
        """(nq, nv) ndarray: J(p) with ṗ = J v (see :mod:`.kinematic_equation`)."""
        return _km.kinematic_matrix(self._p(p))

    def kinematic_inverse(self, p) -> np.ndarray:
        """(nv, nq) ndarray: J⁺(p), the left inverse of J (2 Q(η)ᵀ block for unit η)."""
        return _km.kinematic_inverse(self._p(p))

    def position_derivative(self, p, v) -> np.ndarray:
        """(nq,) ndarray: ṗ = J(p) v."""
        return _km.position_derivative(self._p(p), self._v(v))

    def integrate_position(self, p, v, dt: float) -> np.ndarray:
        """(nq,) ndarray: p moved for ``dt`` [s] at constant v (group exponential, η renormalised)."""
        return _km.integrate_position(self._p(p), self._v(v), float(dt))

    def normalize(self, p) -> np.ndarray:
        """(nq,) ndarray: copy of p with a unit quaternion."""
        return _km.normalize(self._p(p))

    def point_jacobian(self, p, body, point) -> np.ndarray:
        """Jacobian of the velocity of a body-fixed point, in that body's frame.

        Parameters
        ----------
        p : (nq,) array_like
        body : int or str
            Body index or name.
        point : (3,) or (m, 3) array_like [m]
            Point(s) in the body frame.

        Returns
        -------
        (3, nv) or (m, 3, nv) ndarray [-, m]
        """
        return kinematics.point_jacobian(self.tree, self._p(p)[THETA], self.body_index(body), point)

    def generalized_force(self, p, body, point, force, moment=None, *, frame: str = "body") -> np.ndarray:
        """Generalized force of forces (and moments) applied to a body: Q = Σ J_ptᵀ F + J_ωᵀ M.

        The result goes on the right-hand side (``f_ext``); its power is
        ``Q·v = Σ F·(point velocity) + M·ω_body``.

        Parameters
        ----------
        p : (nq,) array_like
        body : int or str
        point : (3,) or (m, 3) array_like [m]
            Application points in the body frame.
        force : (3,) or (m, 3) array_like [N]
            Force at each point, in ``frame``.
        moment : (3,) or (m, 3) array_like, optional [N m]
            Pure moments on the body, in ``frame``.
        frame : {"body", "inertial"}
            Frame of ``force`` and ``moment``.

        Returns
        -------
        Q : (nv,) ndarray [N, N m]
        """
        p = self._p(p)
        b = self.body_index(body)
        if frame not in ("body", "inertial"):
            raise ValueError(f"frame must be 'body' or 'inertial', got {frame!r}")
        Jb = kinematics.body_jacobians(self.tree, p[THETA])[b]
        pts = np.asarray(point, dtype=float)
        F = np.asarray(force, dtype=float)
        if F.shape != pts.shape or pts.shape[-1] != 3 or pts.ndim > 2:
            raise ValueError(f"point and force must both be (3,) or (m, 3); got {pts.shape} and {F.shape}")
        pts2, F2 = pts.reshape(-1, 3), F.reshape(-1, 3)
        Mo = None if moment is None else np.asarray(moment, dtype=float).reshape(-1, 3)
        if frame == "inertial":
            R_ib = kinematics.body_poses(self.tree, p)[0][b]
            F2 = F2 @ R_ib  # rows R_ibᵀ f
            if Mo is not None:
                Mo = Mo @ R_ib
        # v_pt = Jv - ρ × Jω  =>  Jv_ptᵀ F = Jvᵀ F + Jωᵀ (ρ × F)
        f_sum = F2.sum(axis=0)
        n_sum = np.cross(pts2, F2).sum(axis=0)
        if Mo is not None:
            n_sum = n_sum + Mo.sum(axis=0)
        return Jb[:3].T @ f_sum + Jb[3:].T @ n_sum
