"""The model/data split: a workspace per model, and the recursive algorithms that fill it.

As in Pinocchio, the *model* (:class:`~ornithopter.dynamics.Model`, whose
packed tree is built once and read-only) is kept apart from the *data*
(:class:`Data`, made by :meth:`Model.create_data
<ornithopter.dynamics.Model.create_data>`): the kinematics workspace and the
outputs of the algorithms, preallocated and overwritten by every call. The
functions here take ``(model, data, ...)``, write into ``data`` and return
the array they filled (a view into ``data``, overwritten by the next call):

* :func:`compute_kinematics` — every body's pose and twist, into ``data.work``;
* :func:`crba` — M(θ), into ``data.M``;
* :func:`rnea` — τ = M a + C v + E, into ``data.tau``;
* :func:`aba` — v̇ solving M v̇ + C v + E = τ, into ``data.vdot``;
* :func:`coriolis_matrix` — C(p, v) of the paper's eq (12), into ``data.C``.

Each algorithm runs its own kinematics pass first (``data.work`` then holds
the kinematics of its ``p`` and ``v``; :func:`crba` uses zero velocity). The
results equal the :class:`~ornithopter.dynamics.Model` methods' to the last
bit (:func:`aba`: to rounding, for a tree that ``Model.forward_dynamics``
solves by CRBA + Cholesky). Every call overwrites the whole workspace, so one data serves any
model with the same number of bodies (e.g. the models of
:meth:`Model.with_vehicle <ornithopter.dynamics.Model.with_vehicle>`); it
must not be shared between threads.

Examples
--------
>>> import numpy as np, ornithopter as orn
>>> from ornithopter.dynamics import Model, algorithms as alg
>>> model = Model(orn.slow_hawk())
>>> data = model.create_data()
>>> p = np.r_[0, 0, 0, 1, 0, 0, 0, np.zeros(model.n)]
>>> bool(np.array_equal(alg.crba(model, data, p), model.mass_matrix(p)))
True
>>> alg.compute_kinematics(model, data, p).r_0b.shape
(5, 3)
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from ..layout import THETA
from ._algorithms import aba_workspace, aba_ws, coriolis, crba_ws, rnea_ws
from ._layout import BODY_RATE, NWORK, W_OMEGA, W_POS, W_REL, W_ROT, W_VEL, forward_kinematics

__all__ = ["Data", "compute_kinematics", "crba", "rnea", "aba", "coriolis_matrix"]


class Data:
    """Workspace of one model: the kinematics of a state and the algorithms' outputs.

    Made by :meth:`Model.create_data <ornithopter.dynamics.Model.create_data>`;
    filled by the functions of :mod:`ornithopter.dynamics.algorithms`.

    Parameters
    ----------
    nb : int
        Number of bodies (root included).

    Attributes
    ----------
    nb, nv : int
        Bodies and velocity coordinates (``nv = nb + 5``).
    work : (nb, NWORK) ndarray
        The kinematics workspace the compiled kernels read (column layout in
        :mod:`ornithopter.dynamics._layout`); the named views below are views
        into it.
    M : (nv, nv) ndarray [kg, kg m, kg m^2]
        Mass matrix of the last :func:`crba`.
    tau : (nv,) ndarray [N, N m]
        Generalized force of the last :func:`rnea`.
    vdot : (nv,) ndarray [m/s^2, rad/s^2]
        Accelerations of the last :func:`aba`.
    C : (nv, nv) ndarray
        Coriolis matrix of the last :func:`coriolis_matrix`.
    """

    __slots__ = ("nb", "nv", "work", "M", "tau", "vdot", "C", "_zero", "_ic", "_acc", "_force", "_aba")

    def __init__(self, nb: int):
        nb = int(nb)
        if nb < 1:
            raise InputError("nb", nb, "a tree has at least one body")
        nv = BODY_RATE + nb
        self.nb, self.nv = nb, nv
        self.work = np.zeros((nb, NWORK))
        self.M = np.zeros((nv, nv))
        self.tau = np.zeros(nv)
        self.vdot = np.zeros(nv)
        self.C = np.zeros((nv, nv))
        self._zero = np.zeros(nv)
        self._zero.setflags(write=False)
        self._ic = np.empty((nb, 13))
        self._acc = np.empty((nb, 6))
        self._force = np.empty((nb, 6))
        self._aba = aba_workspace(nb)

    def __repr__(self) -> str:
        return f"Data(nb={self.nb}, nv={self.nv})"

    @property
    def R_0b(self) -> np.ndarray:
        """(nb, 3, 3) ndarray: rotation body → fuselage of every body (a view of :attr:`work`)."""
        return self.work[:, W_ROT:W_ROT + 9].reshape(self.nb, 3, 3)

    @property
    def R_ab(self) -> np.ndarray:
        """(nb, 3, 3) ndarray: rotation body → parent of every body (identity for the root)."""
        return self.work[:, W_REL:W_REL + 9].reshape(self.nb, 3, 3)

    @property
    def r_0b(self) -> np.ndarray:
        """(nb, 3) ndarray [m]: body origins in K_0."""
        return self.work[:, W_POS:W_POS + 3]

    @property
    def v_b(self) -> np.ndarray:
        """(nb, 3) ndarray [m/s]: velocity of each body origin, in the body frame."""
        return self.work[:, W_VEL:W_VEL + 3]

    @property
    def omega_b(self) -> np.ndarray:
        """(nb, 3) ndarray [rad/s]: angular velocity of each body, in the body frame."""
        return self.work[:, W_OMEGA:W_OMEGA + 3]

    @property
    def twist(self) -> np.ndarray:
        """(nb, 6) ndarray: spatial velocity ``[v_b; ω_b]`` of each body in its own frame."""
        return self.work[:, W_VEL:W_VEL + 6]


def _packed(model, data: Data):
    packed = getattr(model, "packed", None)
    if packed is None:
        raise InputError("model.engine", getattr(model, "engine_name", None),
                         "the data workspace needs the numeric engine (a packed tree)")
    if not isinstance(data, Data):
        raise InputError("data", type(data).__name__, "must be a Data from model.create_data()")
    if data.nb != packed.parent.shape[0]:
        raise InputError("data.nb", data.nb, f"must match the model's {packed.parent.shape[0]} bodies")
    return packed


def _vec(name: str, x, n: int) -> np.ndarray:
    if not (type(x) is np.ndarray and x.dtype == np.float64 and x.flags.c_contiguous):
        x = np.ascontiguousarray(x, dtype=np.float64)
    if x.shape != (n,):
        raise InputError(name, x.shape, f"must have shape ({n},)")
    return x


def compute_kinematics(model, data: Data, p, v=None) -> Data:
    """Fill ``data.work`` with every body's pose and spatial velocity (one pass down the tree).

    Parameters
    ----------
    model : Model
        A model with the numeric engine.
    data : Data
        ``model.create_data()``.
    p : (nq,) array_like
        Positions (only the joint angles ``p[THETA]`` are read).
    v : (nv,) array_like, optional
        Velocities (zero if omitted).

    Returns
    -------
    Data
        ``data``, with :attr:`Data.R_0b`, :attr:`Data.R_ab`, :attr:`Data.r_0b`,
        :attr:`Data.v_b`, :attr:`Data.omega_b` of this state.
    """
    packed = _packed(model, data)
    p = _vec("p", p, data.nv + 1)
    v = data._zero if v is None else _vec("v", v, data.nv)
    forward_kinematics(packed.parent, packed.geom, p[THETA], v, data.work)
    return data


def crba(model, data: Data, p) -> np.ndarray:
    """Mass matrix M(θ) into ``data.M`` (composite-rigid-body algorithm).

    Parameters
    ----------
    model : Model
    data : Data
    p : (nq,) array_like

    Returns
    -------
    M : (nv, nv) ndarray [kg, kg m, kg m^2]
        ``data.M``; ``data.work`` holds the kinematics of ``p`` at zero velocity.
    """
    packed = _packed(model, data)
    p = _vec("p", p, data.nv + 1)
    forward_kinematics(packed.parent, packed.geom, p[THETA], data._zero, data.work)
    crba_ws(packed.parent, packed.geom, packed.inertia, data.work, data.M, data._ic)
    return data.M


def rnea(model, data: Data, p, v, a) -> np.ndarray:
    """Generalized force τ = M a + C v + E into ``data.tau`` (recursive Newton–Euler).

    Parameters
    ----------
    model : Model
    data : Data
    p : (nq,) array_like
    v, a : (nv,) array_like
        Velocities and accelerations (``a = 0`` gives C v + E; with
        ``v = a = 0`` the gravity term E).

    Returns
    -------
    tau : (nv,) ndarray [N, N m]
        ``data.tau``.
    """
    packed = _packed(model, data)
    p = _vec("p", p, data.nv + 1)
    v, a = _vec("v", v, data.nv), _vec("a", a, data.nv)
    forward_kinematics(packed.parent, packed.geom, p[THETA], v, data.work)
    rnea_ws(packed.parent, packed.geom, packed.inertia, data.work, p, v, a, model.gravity, data.tau, data._acc,
            data._force)
    return data.tau


def aba(model, data: Data, p, v, tau) -> np.ndarray:
    """Accelerations v̇ solving M v̇ + C v + E = τ into ``data.vdot`` (articulated-body algorithm).

    Parameters
    ----------
    model : Model
    data : Data
    p : (nq,) array_like
    v : (nv,) array_like
    tau : (nv,) array_like [N, N m]
        Total generalized force (actuation plus external forces).

    Returns
    -------
    vdot : (nv,) ndarray [m/s^2, rad/s^2]
        ``data.vdot``.

    Notes
    -----
    ABA for every tree size; ``Model.forward_dynamics`` solves a tree of
    at most 12 bodies by CRBA + RNEA + Cholesky instead, so the two agree to
    rounding (≈ 1e-14 relative), not to the bit, there.
    """
    packed = _packed(model, data)
    p = _vec("p", p, data.nv + 1)
    v, tau = _vec("v", v, data.nv), _vec("tau", tau, data.nv)
    forward_kinematics(packed.parent, packed.geom, p[THETA], v, data.work)
    aba_ws(packed.parent, packed.geom, packed.inertia, data.work, p, v, tau, model.gravity, data.vdot, *data._aba)
    return data.vdot


def coriolis_matrix(model, data: Data, p, v) -> np.ndarray:
    """Coriolis matrix C(p, v) of the paper's eq (12) into ``data.C`` (Ṁ − 2C skew-symmetric).

    Parameters
    ----------
    model : Model
    data : Data
    p : (nq,) array_like
    v : (nv,) array_like

    Returns
    -------
    C : (nv, nv) ndarray [kg/s, kg m/s, kg m^2/s]
        ``data.C``; ``data.work`` holds the kinematics of ``p`` and ``v``.
    """
    packed = _packed(model, data)
    p = _vec("p", p, data.nv + 1)
    v = _vec("v", v, data.nv)
    forward_kinematics(packed.parent, packed.geom, p[THETA], v, data.work)
    data.C[...] = coriolis(packed.parent, packed.geom, packed.inertia, p[THETA], v)
    return data.C

