"""The kinematic equation ṗ = J(p) v of a floating-base tree (paper eq 6).

``p = [r (3, K_I), η (4, scalar first), θ (n)]`` and ``v = [v (3, K_0), ω (3, K_0),
θ̇ (n)]``. ``J(p)`` is block diagonal: the rotation R(η) for the position, the
quaternion rate matrix ½ Q(η) for the attitude (η̇ = ½ η ⊗ [0, ω]), the
identity for the joints. Its left inverse ``J⁺`` maps ṗ back to v.

Quaternion normalisation
------------------------
``R(η)`` is always evaluated from the normalised quaternion. The quaternion
block of ``J⁺`` is ``2 Q(η)ᵀ / |η|²``, which is the textbook ``2 Q(η)ᵀ`` for
a unit quaternion and keeps ``J⁺ J = 1`` exactly for any non-zero η.
Integrating ``η̇ = ½ Q(η) ω`` with a general-purpose ODE solver lets |η| drift
slowly (the unit sphere is invariant under the exact flow, not under the
discrete one): call :func:`normalize` on states you keep (e.g. at the end of
each integration step or segment), or use :func:`integrate_position`, which
moves along the group exponential and renormalises.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..layout import (ETA, P_ETA, P_THETA, P_X, P_Y, P_Z, POSITION, THETA, THETA_DOT, V_B, V_P, V_Q, V_R,
                      V_THETA, V_U, V_V, V_W, W_B)
from ..rotations import quat_multiply, quat_rate_matrix, quat_to_matrix, skew
from .recursive import quat_rotation

__all__: list[str] = []


def kinematic_matrix(p) -> np.ndarray:
    """J(p), (7 + n, 6 + n): ṗ = J(p) v.

    Parameters
    ----------
    p : (7 + n,) array_like
        Position state [r, η, θ].

    Returns
    -------
    J : (7 + n, 6 + n) ndarray
        ``blockdiag(R(η), ½ Q(η), 1_n)``.
    """
    p = np.asarray(p, dtype=float)
    n = p.shape[0] - P_THETA
    J = np.zeros((P_THETA + n, V_THETA + n))
    J[POSITION, V_B] = quat_to_matrix(p[ETA])
    J[ETA, W_B] = 0.5 * quat_rate_matrix(p[ETA])
    J[THETA, THETA_DOT] = np.eye(n)
    return J


def kinematic_inverse(p) -> np.ndarray:
    """J⁺(p), (6 + n, 7 + n): the left inverse of J, v = J⁺ ṗ.

    Returns
    -------
    Jplus : (6 + n, 7 + n) ndarray
        ``blockdiag(R(η)ᵀ, 2 Q(η)ᵀ / |η|², 1_n)``; ``J⁺ J = 1``.
    """
    p = np.asarray(p, dtype=float)
    n = p.shape[0] - P_THETA
    eta = p[ETA]
    Jp = np.zeros((V_THETA + n, P_THETA + n))
    Jp[V_B, POSITION] = quat_to_matrix(eta).T
    Jp[W_B, ETA] = 2.0 * quat_rate_matrix(eta).T / float(eta @ eta)
    Jp[THETA_DOT, THETA] = np.eye(n)
    return Jp


def position_derivative(p, v) -> np.ndarray:
    """ṗ = J(p) v, (7 + n,) [m/s, 1/s, rad/s] (compiled; R(η) uses the normalised quaternion)."""
    return position_derivative_stabilized(np.asarray(p, dtype=float), np.asarray(v, dtype=float), 0.0)


@njit(cache=True)
def position_derivative_stabilized(p, v, gain):
    """ṗ = J(p) v with the quaternion's constraint-stabilising term −gain (|η|² − 1) η.

    The rotation uses the normalised quaternion.
    """
    out = np.empty(p.size)
    position_derivative_into(p, v, gain, out)
    return out


@njit(cache=True, _nrt=False)
def position_derivative_into(p, v, gain, out):
    """:func:`position_derivative_stabilized` written into ``out`` (nq,)."""
    nq = p.size
    w, x, y, z = p[P_ETA], p[P_ETA + 1], p[P_ETA + 2], p[P_ETA + 3]
    n2 = w * w + x * x + y * y + z * z
    R00, R01, R02, R10, R11, R12, R20, R21, R22 = quat_rotation(p)
    vu, vv, vw = v[V_U], v[V_V], v[V_W]
    out[P_X] = R00 * vu + R01 * vv + R02 * vw
    out[P_Y] = R10 * vu + R11 * vv + R12 * vw
    out[P_Z] = R20 * vu + R21 * vv + R22 * vw
    p_, q_, r_ = v[V_P], v[V_Q], v[V_R]
    c = gain * (n2 - 1.0)
    out[P_ETA] = 0.5 * (-x * p_ - y * q_ - z * r_) - c * w
    out[P_ETA + 1] = 0.5 * (w * p_ - z * q_ + y * r_) - c * x
    out[P_ETA + 2] = 0.5 * (z * p_ + w * q_ - x * r_) - c * y
    out[P_ETA + 3] = 0.5 * (-y * p_ + x * q_ + w * r_) - c * z
    for k in range(P_THETA, nq):
        out[k] = v[V_THETA + k - P_THETA]


def normalize(p) -> np.ndarray:
    """Copy of ``p`` with its quaternion scaled to unit length (sign kept).

    Parameters
    ----------
    p : (7 + n,) array_like

    Returns
    -------
    (7 + n,) ndarray
    """
    q = np.array(p, dtype=float)
    nrm = np.linalg.norm(q[ETA])
    if not nrm > 0.0:
        raise ValueError(f"quaternion {q[ETA].tolist()} has zero length")
    q[ETA] /= nrm
    return q


def integrate_position(p, v, dt: float) -> np.ndarray:
    """Move ``p`` for ``dt`` seconds at constant velocity ``v`` (group exponential).

    The root moves along the screw of its constant body twist ``[v; ω]``
    (the SE(3) exponential, as Pinocchio's ``integrate``), the joints move
    linearly, and the result's quaternion is renormalised.

    Parameters
    ----------
    p : (7 + n,) array_like
    v : (6 + n,) array_like
    dt : float [s]

    Returns
    -------
    (7 + n,) ndarray
    """
    p = np.asarray(p, dtype=float)
    v = np.asarray(v, dtype=float)
    eta = p[ETA] / np.linalg.norm(p[ETA])
    phi = v[W_B] * dt
    a = float(np.linalg.norm(phi))
    K = skew(phi)
    if a < 1e-6:
        Vm = np.eye(3) + 0.5 * K + K @ K / 6.0
        dq = np.concatenate([[1.0 - a * a / 8.0], 0.5 * phi * (1.0 - a * a / 24.0)])
    else:
        Vm = np.eye(3) + (1.0 - np.cos(a)) / a**2 * K + (a - np.sin(a)) / a**3 * (K @ K)
        dq = np.concatenate([[np.cos(a / 2)], np.sin(a / 2) / a * phi])
    out = np.empty_like(p)
    out[POSITION] = p[POSITION] + quat_to_matrix(eta) @ (Vm @ (v[V_B] * dt))
    q = quat_multiply(eta, dq)
    out[ETA] = q / np.linalg.norm(q)
    out[THETA] = p[THETA] + v[THETA_DOT] * dt
    return out
