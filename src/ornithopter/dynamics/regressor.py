"""Inertial-parameter regressor of the canonical form.

Every body's kinetic and potential energy are linear in its ten inertial
parameters, and so is the left-hand side of the canonical form:

    M(p) v̇ + C(p, v) v + E(p) = Y(p, v, v̇) π,

with π the stacked per-body vectors

    π_b = [m, m c_x, m c_y, m c_z, I_xx, I_xy, I_xz, I_yy, I_yz, I_zz]   (10,)

in the body frame K_b, ``c`` the centre of mass and ``I`` the inertia matrix
about the **body-frame origin** (the joint; the fuselage origin for the root),
its entries as they stand in the matrix (``I_xy = I[0, 1]``, the negative of the
product-of-inertia integral). Gravity is included, as in :meth:`Model.inverse_dynamics`
(Atkeson, An & Hollerbach 1986; Pinocchio's ``computeJointTorqueRegressor`` is
the same map with its parameters ordered ``[m, mc, Ixx, Ixy, Iyy, Ixz, Iyz, Izz]``).

Derivation (body b, body-frame components, ``v``/``ω`` the velocity of the
frame origin and the angular velocity, dots the derivatives of components,
``g_b`` gravity in K_b, ``a = v̇ + ω × v − g_b``, ``h = m c``):

    f = m a + (ω̇× + ω×ω×) h
    n = h × a + I ω̇ + ω × (I ω)

and the generalized force is ``τ = Σ_b J_bᵀ [f; n]`` with ``J_b`` the body
Jacobian (:func:`ornithopter.kinematics.body_jacobians`).

Examples
--------
>>> import numpy as np, ornithopter as orn
>>> from ornithopter.dynamics import Model
>>> from ornithopter.dynamics.regressor import inertial_parameters, inertial_regressor
>>> model = Model(orn.slow_hawk())
>>> rng = np.random.default_rng(0)
>>> eta = rng.normal(size=4); eta /= np.linalg.norm(eta)
>>> p = np.r_[rng.normal(size=3), eta, rng.normal(size=model.n)]
>>> v, vdot = rng.normal(size=model.nv), rng.normal(size=model.nv)
>>> Y = inertial_regressor(model, p, v, vdot)
>>> Y.shape
(10, 50)
>>> bool(np.allclose(Y @ inertial_parameters(model.vehicle), model.inverse_dynamics(p, v, vdot)))
True
"""

from __future__ import annotations

import numpy as np

from ..kinematics import body_jacobians, body_poses, tree_arrays
from ..layout import ETA, THETA, THETA_DOT, V_B, W_B
from ..rotations import axis_angle_matrix
from ..vehicle.description import Vehicle
from ._layout import BODY_RATE

__all__ = ["inertial_parameters", "inertial_regressor"]

#: Names of the ten parameters of one body, in the order of π_b.
PARAMETER_NAMES = ("m", "mcx", "mcy", "mcz", "Ixx", "Ixy", "Ixz", "Iyy", "Iyz", "Izz")


def _skew(a) -> np.ndarray:
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def inertia_map(w) -> np.ndarray:
    """(3, 6) L(w) with I w = L(w) [Ixx, Ixy, Ixz, Iyy, Iyz, Izz]."""
    x, y, z = w
    return np.array([[x, y, z, 0.0, 0.0, 0.0],
                     [0.0, x, 0.0, y, z, 0.0],
                     [0.0, 0.0, x, 0.0, y, z]])


def inertial_parameters(vehicle) -> np.ndarray:
    """Stacked inertial parameters π of every body.

    Parameters
    ----------
    vehicle : Vehicle or Model
        (a Model's vehicle is used).

    Returns
    -------
    pi : (10 nb,) ndarray [kg, kg m, kg m^2]
        Body by body, ``[m, m c (3), I_O (xx, xy, xz, yy, yz, zz)]`` in the body
        frame, ``I_O = I_c + m (|c|² 1 − c cᵀ)`` the inertia about the body origin.
    """
    veh = getattr(vehicle, "vehicle", vehicle)
    if not isinstance(veh, Vehicle):
        raise TypeError(f"expected a Vehicle or Model, got {type(vehicle).__name__}")
    t = tree_arrays(veh)
    out = np.empty(10 * t.nb)
    for b in range(t.nb):
        m, c, Ic = float(t.mass[b]), np.asarray(t.com[b]), np.asarray(t.inertia[b])
        IO = Ic + m * (c @ c * np.eye(3) - np.outer(c, c))
        out[10 * b:10 * b + 10] = [m, *(m * c), IO[0, 0], IO[0, 1], IO[0, 2], IO[1, 1], IO[1, 2], IO[2, 2]]
    return out


def body_inertia_from_parameters(pi_b) -> tuple[float, np.ndarray, np.ndarray]:
    """Mass, centre of mass and inertia about the centre of mass of one body's π_b.

    Parameters
    ----------
    pi_b : (10,) array_like

    Returns
    -------
    mass : float [kg]
    com : (3,) ndarray [m]
    inertia_c : (3, 3) ndarray [kg m^2]
        About the centre of mass (``I_O − m (|c|² 1 − c cᵀ)``).
    """
    pi_b = np.asarray(pi_b, dtype=float)
    if pi_b.shape != (10,):
        raise ValueError(f"pi_b must have shape (10,), got {pi_b.shape}")
    m = float(pi_b[0])
    c = pi_b[1:4] / m
    xx, xy, xz, yy, yz, zz = pi_b[4:]
    IO = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
    return m, c, IO - m * (c @ c * np.eye(3) - np.outer(c, c))


def parameter_labels(vehicle) -> list[str]:
    """list of str: ``"<body>.<parameter>"`` for every entry of π."""
    veh = getattr(vehicle, "vehicle", vehicle)
    return [f"{name}.{k}" for name in veh.body_names for k in PARAMETER_NAMES]


def inertial_regressor(model, p, v, vdot) -> np.ndarray:
    """Regressor Y with ``Y @ π = M(p) v̇ + C(p, v) v + E(p)`` (gravity included).

    Parameters
    ----------
    model : Model
        Supplies the tree and the gravity (``model.gravity``, along +z_I).
    p : (nq,) array_like
        Position state [r, η, θ].
    v : (nv,) array_like [m/s, rad/s]
    vdot : (nv,) array_like [m/s^2, rad/s^2]

    Returns
    -------
    Y : (nv, 10 nb) ndarray [m/s^2, ...]
        Column block b multiplies π_b (see :func:`inertial_parameters`).
    """
    t = model.tree
    p = np.asarray(p, dtype=float)
    v = np.asarray(v, dtype=float)
    vdot = np.asarray(vdot, dtype=float)
    if p.shape != (t.nq,) or v.shape != (t.nv,) or vdot.shape != (t.nv,):
        raise ValueError(f"p, v, vdot must have shapes ({t.nq},), ({t.nv},), ({t.nv},); "
                         f"got {p.shape}, {v.shape}, {vdot.shape}")
    J, A = regressor_blocks(model, p, v, v, vdot)
    return np.concatenate([J[b].T @ A[b] for b in range(t.nb)], axis=1)


def regressor_blocks(model, p, v, v_r, a_r) -> tuple[np.ndarray, np.ndarray]:
    """Body Jacobians and per-body blocks of the regressor of ``M(p) a_r + C(p, v) v_r + E(p)``.

    Each body contributes the wrench ``F_b = M_b (A_r,b − [g_b; 0]) + ad*_{V_r,b} (M_b V_b)``
    with ``V_b = J_b v``, ``V_r,b = J_b v_r`` and ``A_r,b = J_b a_r + J̇_b v_r`` (J̇ along the
    actual motion), linear in the body's parameters: ``F_b = A_b π_b``. Per body
    ``C_b(V) W = ad*_W (M_b V)`` is skew in W, so ``C = Σ J_bᵀ (M_b J̇_b + C_b J_b)``
    makes Ṁ − 2C skew-symmetric. With ``v_r = v`` and ``a_r = v̇`` this is
    :func:`inertial_regressor`; other references give the Slotine–Li regressor of
    adaptive control.

    Parameters
    ----------
    model : Model
    p : (nq,) ndarray
    v, v_r, a_r : (nv,) ndarray [m/s, rad/s; m/s^2, rad/s^2]

    Returns
    -------
    J : (nb, 6, nv) ndarray
        Body Jacobians (body-frame twists ``[v_b; ω_b] = J_b v``).
    A : (nb, 6, 10) ndarray
        Per-body blocks; the regressor is ``[J_0ᵀ A_0, ..., J_nbᵀ A_nb]``.
    """
    t = model.tree
    theta, thd = p[THETA], v[THETA_DOT]
    J = body_jacobians(t, theta)
    pn = p.copy()
    pn[ETA] /= np.linalg.norm(pn[ETA])
    R_ib, _ = body_poses(t, pn)
    V = J @ v
    Vr = J @ v_r
    lin = np.empty((t.nb, 3))
    ang = np.empty((t.nb, 3))
    lin[0], ang[0] = a_r[V_B], a_r[W_B]
    for b in range(1, t.nb):
        a = t.parent[b]
        R = t.R0[b] @ axis_angle_matrix(t.axis[b], theta[b - 1])  # child -> parent
        s = np.asarray(t.axis[b])
        sw = s * thd[b - 1]  # the actual joint rate moves the frames
        lin[b] = -np.cross(sw, Vr[b, :3]) + R.T @ (lin[a] + np.cross(ang[a], t.origin[b]))
        ang[b] = np.cross(Vr[b, 3:], sw) + R.T @ ang[a] + s * a_r[BODY_RATE + b]
    gz = np.array([0.0, 0.0, float(model.gravity)])
    A = np.zeros((t.nb, 6, 10))
    for b in range(t.nb):
        vb, wb = V[b, :3], V[b, 3:]
        vr, wr = Vr[b, :3], Vr[b, 3:]
        acc = lin[b] - R_ib[b].T @ gz
        Wr = _skew(wr)
        A[b, :3, 0] = acc + np.cross(wr, vb)
        A[b, :3, 1:4] = _skew(ang[b]) + Wr @ _skew(wb)
        A[b, 3:, 0] = np.cross(vr, vb)
        A[b, 3:, 1:4] = -_skew(acc) - Wr @ _skew(vb) + _skew(vr) @ _skew(wb)
        A[b, 3:, 4:] = inertia_map(ang[b]) + Wr @ inertia_map(wb)
    return J, A


def inertial_regressor_batch(model, P, V, VDOT) -> np.ndarray:
    """Regressors of many samples stacked row-wise.

    Parameters
    ----------
    model : Model
    P : (N, nq) array_like
    V, VDOT : (N, nv) array_like

    Returns
    -------
    Y : (N nv, 10 nb) ndarray
        Rows ``k nv … (k + 1) nv − 1`` are :func:`inertial_regressor` of sample k.
    """
    P, V, VDOT = (np.atleast_2d(np.asarray(a, dtype=float)) for a in (P, V, VDOT))
    if not (P.shape[0] == V.shape[0] == VDOT.shape[0]):
        raise ValueError(f"P, V, VDOT must have the same number of rows, got {P.shape}, {V.shape}, {VDOT.shape}")
    return np.concatenate([inertial_regressor(model, p, v, a) for p, v, a in zip(P, V, VDOT)], axis=0)
