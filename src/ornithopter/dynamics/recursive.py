"""Numeric engine: recursive spatial-algebra dynamics of a floating-base tree.

The engine works for trees of any size without symbolic work. All kernels are
compiled with Numba and operate on body-frame quantities:

* spatial motion vectors are ``[linear; angular]`` (Pinocchio's order), force
  vectors ``[force; moment]``; every body quantity is expressed in the body's
  own frame, at the body frame origin;
* the root's spatial velocity is ``v[0:6]`` (velocity of the root origin and
  angular velocity, both in K_0), and joint ``k`` moves body ``k + 1`` with
  motion subspace ``S = [0; z]`` (``z`` the unit axis in the child frame);
* gravity enters as a fictitious upward acceleration of the root (the usual
  recursive Newton–Euler trick), ``a_0 = -[R(η)ᵀ g_I; 0]`` with
  ``g_I = [0, 0, g]`` (NED).

The code is split by job, this module being the engine and the face of the
compiled kernels that other packages call:

* tree layout — :mod:`ornithopter.dynamics._layout`: the packed tree
  (:class:`PackedTree`, :func:`pack_tree`, :func:`repack_tree`), the named
  columns of its tables and of the kinematics workspace ``W`` (``G_*``,
  ``W_*``, :data:`NWORK`), and the one kinematics pass
  :func:`forward_kinematics` that fills ``W``;
* spatial helpers — :mod:`ornithopter.dynamics._spatial`: motion and force
  transforms as rotations and cross products with the joint origins (not as
  6 × 6 matrices), cross products, :func:`spatial_inertia`,
  :func:`cholesky_solve`, :func:`ldlt_solve6`;
* algorithms — :mod:`ornithopter.dynamics._algorithms`: CRBA, RNEA, ABA and
  the Coriolis matrix, each as a ``*_ws`` kernel reading a filled ``W``
  (what the simulator's fused right-hand side calls) and as an allocating
  kernel (what :class:`RecursiveEngine` calls).

Model/data split (as Pinocchio's): the packed tree is the model, ``W`` (with
the algorithms' outputs) the data — :meth:`ornithopter.dynamics.Model.create_data`
and :mod:`ornithopter.dynamics.algorithms` for the Python face.

Algorithms (R. Featherstone, *Rigid Body Dynamics Algorithms*, 2008):

* ``mass_matrix`` — composite-rigid-body algorithm (CRBA);
* ``coriolis_vector``, ``generalized_gravity``, ``inverse_dynamics`` —
  recursive Newton–Euler (RNEA);
* ``forward_dynamics`` — articulated-body algorithm (ABA) for a floating
  base;
* ``coriolis_matrix`` — the factorization of the paper's eq (12) (a
  Christoffel-type form completed with the Boltzmann–Hamel term of the
  floating base), built from body Jacobians: with ``J_b`` the body-frame
  Jacobian of body ``b``, ``I_b`` its spatial inertia, ``V_b = J_b v`` and
  ``h_b = I_b V_b``,

  .. math::

      C = \\sum_b J_b^T \\left[ I_b \\dot J_b + \\tfrac12 \\left( V_b\\times^* I_b
          + I_b V_b\\times + \\bar{h}_b \\right) J_b \\right]
          + \\tfrac12 \\left( P^T \\bar{h}_0 P - P^T V_0\\times^* H + H^T (V_0\\times^*)^T P \\right)

  where ``P = [I_6, 0]`` selects the base, ``H = P M`` is the base row of the
  mass matrix, ``h_0 = H v`` the vehicle's spatial momentum in K_0 and
  ``\\bar{h} V = V \\times^* h``. The first sum is the body-level Christoffel
  construction (Echeandia & Wensing 2021, the one Pinocchio's
  ``computeCoriolisMatrix`` uses); the last bracket is skew-symmetric with
  zero product with ``v`` and turns it into eq (12). ``Ṁ − 2C`` is
  skew-symmetric and ``C v`` equals the RNEA's velocity term.
"""

from __future__ import annotations

import numpy as np

from ..kinematics import TreeArrays, tree_arrays
from ..layout import THETA
from ..vehicle.description import Vehicle
from ._algorithms import (aba_batch, aba_into, aba_workspace, aba_ws, coriolis, crba, crba_rnea_solve,
                          crba_ws, forward_dynamics_packed, forward_dynamics_packed_batch, pack_context, rnea, rnea_ws, tree_factor,
                          tree_solve, tree_substitute)
from ._layout import (BODY_RATE, G_AXIS, G_ORIGIN, G_R0, NGEOM, NWORK, W_OMEGA, W_POS, W_REL, W_ROT, W_VEL, PackedTree,
                      forward_kinematics, motion_transforms, pack_tree, repack_tree, workspace)
from ._spatial import cholesky_solve, ldlt_solve6, quat_rotation, quat_to_matrix, spatial_inertia

__all__: list[str] = []


_FD_ENTRY: list = []


def _vector(x, n: int, name: str, rule: str) -> np.ndarray:
    """``x`` as a C-contiguous float64 array of shape (n,), else ValueError naming it."""
    x = np.ascontiguousarray(x, dtype=np.float64)
    if x.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},) = {rule}, got {x.shape}")
    return x


def fd_entry():
    """The compiled :func:`~ornithopter.dynamics._algorithms.forward_dynamics_packed`, called without Numba's dispatch.

    Compiled (or loaded from the cache) on the first call of the process; its
    entry point unboxes its five arguments by the one signature of 1-d
    float64 arrays, which the caller guarantees (``ndarray`` of dtype float64,
    ``ndim == 1``: the kernel itself checks the lengths and strides and
    returns a nonzero status for a wrong one).

    Returns
    -------
    callable
        ``entry(ctx, p, v, tau, out) -> int``.
    """
    if not _FD_ENTRY:
        from numba import typeof

        vec = typeof(np.empty(1))
        sig = (vec,) * 5
        forward_dynamics_packed.compile(sig)
        _FD_ENTRY.append(forward_dynamics_packed.overloads[sig].entry_point)
    return _FD_ENTRY[0]


class RecursiveEngine:
    """Numeric dynamics engine (spatial algebra, compiled with Numba).

    Parameters
    ----------
    vehicle : Vehicle or TreeArrays
        The tree to model.
    gravity : float, optional [m/s^2]
        Gravitational acceleration along +z_I (NED down); 0 switches it off.

    Attributes
    ----------
    tree : TreeArrays
    gravity : float
    packed : PackedTree
        The packed arrays every compiled kernel reads (also those the
        simulator fuses).
    context : ndarray of float64
        The packed tree, gravity and the forward-dynamics kernel's scratch in
        one array (:func:`~ornithopter.dynamics._algorithms.pack_context`),
        what that kernel reads; its scratch tail is overwritten by each call.
    """

    name = "numeric"

    def __init__(self, vehicle: Vehicle | TreeArrays, *, gravity: float = 9.80665):
        tree = vehicle if isinstance(vehicle, TreeArrays) else tree_arrays(vehicle)
        self._set(tree, pack_tree(tree), float(gravity))

    def _set(self, tree: TreeArrays, packed: PackedTree, gravity: float) -> None:
        self.tree = tree
        self.gravity = gravity
        self.packed = packed
        # writable copies for the compiled kernels: the same argument types as the simulator's
        # context (flight_context copies the packed arrays), so one specialisation of each kernel
        # serves both and a first run compiles it once
        self._tree3 = tuple(np.array(a) for a in packed)
        self._zero_v = np.zeros(tree.nv)  # writable like the context's arrays; never written
        self._zeros = np.zeros(tree.nv)
        self._zeros.setflags(write=False)
        #: the tree, gravity and scratch in the one array the forward-dynamics kernel reads (pack_context)
        self.context = pack_context(*packed, gravity)

    def repacked(self, tree: TreeArrays) -> "RecursiveEngine":
        """An engine of ``tree`` (same topology) that shares this engine's unchanged packed arrays.

        Parameters
        ----------
        tree : TreeArrays
            A tree with the same parents as :attr:`tree` (new masses, centres of
            mass, inertias or joint placements).

        Returns
        -------
        RecursiveEngine
            Its :attr:`packed` is :func:`repack_tree` of this one's: ``parent``
            always shared, ``geom`` shared when the joint placements are equal,
            ``inertia`` shared when the inertial parameters are equal.

        Raises
        ------
        ValueError
            When the parents differ.
        """
        new = object.__new__(RecursiveEngine)
        new._set(tree, repack_tree(self.packed, self.tree, tree), self.gravity)
        return new

    def mass_matrix(self, p) -> np.ndarray:
        """(nv, nv) ndarray [kg, kg m, kg m^2]: mass matrix M(θ) (CRBA)."""
        return crba(*self._tree3, p[THETA])

    def coriolis_matrix(self, p, v) -> np.ndarray:
        """(nv, nv) ndarray: Coriolis matrix C(p, v) with Ṁ − 2C skew-symmetric."""
        return coriolis(*self._tree3, p[THETA], v)

    def coriolis_vector(self, p, v) -> np.ndarray:
        """(nv,) ndarray [N, N m]: C(p, v) v (RNEA without gravity)."""
        return rnea(*self._tree3, p, v, self._zero_v, 0.0)

    def generalized_gravity(self, p) -> np.ndarray:
        """(nv,) ndarray [N, N m]: gravity term E(p) of the left-hand side."""
        return rnea(*self._tree3, p, self._zero_v, self._zero_v, self.gravity)

    def nonlinear_effects(self, p, v) -> np.ndarray:
        """(nv,) ndarray [N, N m]: C v + E."""
        return rnea(*self._tree3, p, v, self._zero_v, self.gravity)

    def inverse_dynamics(self, p, v, vdot) -> np.ndarray:
        """(nv,) ndarray [N, N m]: τ = M v̇ + C v + E (RNEA)."""
        return rnea(*self._tree3, p, v, vdot, self.gravity)

    def forward_dynamics(self, p, v, tau, out=None) -> np.ndarray:
        """v̇ solving M v̇ = τ − C v − E (CRBA + RNEA + Cholesky for a small tree, ABA for a large one).

        Parameters
        ----------
        p : (nq,) array_like
        v, tau : (nv,) array_like
        out : (nv,) ndarray of float64, optional
            C-contiguous and writable: receives v̇ (a new array if omitted).

        Returns
        -------
        vdot : (nv,) ndarray [m/s^2, rad/s^2]
            ``out`` when given.

        Notes
        -----
        Bit for bit the result of
        :func:`~ornithopter.dynamics._algorithms.forward_dynamics_packed` on
        :attr:`context`: :func:`~ornithopter.dynamics._algorithms.crba_rnea_solve`
        for a tree of at most ``FD_CRBA_MAX_BODIES`` bodies, ABA above (the two
        agree to rounding). Arguments other than C-contiguous float64 arrays
        are converted first.
        """
        nv = self.tree.nv
        p = _vector(p, nv + 1, "p", "7 + n")
        v = _vector(v, nv, "v", "6 + n")
        tau = _vector(tau, nv, "tau", "6 + n")
        if out is None:
            res = np.empty(nv)
        elif (isinstance(out, np.ndarray) and out.dtype == np.float64 and out.ndim == 1 and out.flags.writeable
              and out.flags.c_contiguous):
            res = out
        else:
            res = None
        if res is None or (_FD_ENTRY[0] if _FD_ENTRY else fd_entry())(self.context, p, v, tau, res):
            raise ValueError(f"out must be a writable C-contiguous float64 array of shape ({nv},), "
                             f"got {type(out).__name__} {getattr(out, 'dtype', '')} {getattr(out, 'shape', '')}")
        return res

    def forward_dynamics_crba(self, p, v, tau) -> np.ndarray:
        """(nv,) ndarray: the same v̇ by CRBA + RNEA + Cholesky (for cross-checks and timing)."""
        return crba_rnea_solve(*self._tree3, p, v, tau, self.gravity)

    def forward_dynamics_batch(self, P, V, TAU) -> np.ndarray:
        """(N, nv) ndarray: forward dynamics of N states, rows of P (N, nq), V and TAU (N, nv)."""
        return forward_dynamics_packed_batch(self.context, P, V, TAU)
