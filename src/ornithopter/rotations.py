"""Quaternions (scalar first), rotation matrices and 3-2-1 Euler angles.

Conventions (docs/conventions.md): the unit quaternion η = [η0, η1, η2, η3] rotates
fuselage-frame vectors into the inertial (NED) frame, x_I = R(η) x_0, and
evolves as η̇ = ½ η ⊗ [0, ω] = ½ Q(η) ω with ω the body-frame angular
velocity. Euler angles are yaw ψ, pitch Θ, roll Φ in the 3-2-1 sequence,
R = Rz(ψ) Ry(Θ) Rx(Φ).
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "skew",
    "quat_to_matrix",
    "quat_multiply",
    "quat_rate_matrix",
    "quat_from_euler",
    "euler_from_quat",
    "euler_from_matrix",
    "matrix_to_quat",
    "axis_angle_matrix",
]


def skew(a) -> np.ndarray:
    """(3, 3) ndarray: cross-product matrix S(a), S(a) b = a × b."""
    x, y, z = a
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def quat_to_matrix(eta) -> np.ndarray:
    """Rotation matrix R(η) (body to inertial) of a quaternion, normalised first.

    Parameters
    ----------
    eta : (4,) array_like
        Quaternion [η0, η1, η2, η3], scalar first.

    Returns
    -------
    R : (3, 3) ndarray
    """
    q = np.asarray(eta, dtype=float)
    q = q / np.linalg.norm(q)
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def quat_multiply(a, b) -> np.ndarray:
    """(4,) ndarray: Hamilton product a ⊗ b (scalar first)."""
    a0, a1, a2, a3 = a
    b0, b1, b2, b3 = b
    return np.array(
        [
            a0 * b0 - a1 * b1 - a2 * b2 - a3 * b3,
            a0 * b1 + a1 * b0 + a2 * b3 - a3 * b2,
            a0 * b2 - a1 * b3 + a2 * b0 + a3 * b1,
            a0 * b3 + a1 * b2 - a2 * b1 + a3 * b0,
        ]
    )


def quat_rate_matrix(eta) -> np.ndarray:
    """Q(η), (4, 3): η̇ = ½ Q(η) ω for body-frame ω; Q(η)ᵀ Q(η) = |η|² I."""
    w, x, y, z = eta
    return np.array([[-x, -y, -z], [w, -z, y], [z, w, -x], [-y, x, w]], dtype=float)


def quat_from_euler(yaw: float, pitch: float, roll: float) -> np.ndarray:
    """(4,) ndarray: quaternion of the 3-2-1 Euler angles (ψ, Θ, Φ) [rad]."""
    cy, sy = np.cos(yaw / 2), np.sin(yaw / 2)
    cp, sp = np.cos(pitch / 2), np.sin(pitch / 2)
    cr, sr = np.cos(roll / 2), np.sin(roll / 2)
    return np.array(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ]
    )


def euler_from_matrix(R) -> np.ndarray:
    """(3,) ndarray [rad]: 3-2-1 Euler angles [yaw ψ, pitch Θ, roll Φ] of a body-to-inertial matrix."""
    R = np.asarray(R)
    yaw = np.arctan2(R[1, 0], R[0, 0])
    pitch = -np.arcsin(np.clip(R[2, 0], -1.0, 1.0))
    roll = np.arctan2(R[2, 1], R[2, 2])
    return np.array([yaw, pitch, roll])


def euler_from_quat(eta) -> np.ndarray:
    """3-2-1 Euler angles [ψ, Θ, Φ] of quaternion(s), in rad.

    Parameters
    ----------
    eta : (4,) or (N, 4) array_like

    Returns
    -------
    (3,) or (N, 3) ndarray
    """
    q = np.asarray(eta, dtype=float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = np.moveaxis(q, -1, 0)
    yaw = np.arctan2(2 * (x * y + w * z), 1 - 2 * (y * y + z * z))
    pitch = -np.arcsin(np.clip(2 * (x * z - w * y), -1.0, 1.0))
    roll = np.arctan2(2 * (y * z + w * x), 1 - 2 * (x * x + y * y))
    return np.stack([yaw, pitch, roll], axis=-1)


def matrix_to_quat(R) -> np.ndarray:
    """(4,) ndarray: unit quaternion (scalar first, η0 >= 0) of a rotation matrix."""
    R = np.asarray(R, dtype=float)
    tr = np.trace(R)
    if tr > 0:
        s = 2.0 * np.sqrt(tr + 1.0)
        q = np.array([0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s])
    else:
        i = int(np.argmax(np.diag(R)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + R[i, i] - R[j, j] - R[k, k])
        q = np.empty(4)
        q[0] = (R[k, j] - R[j, k]) / s
        q[1 + i] = 0.25 * s
        q[1 + j] = (R[j, i] + R[i, j]) / s
        q[1 + k] = (R[k, i] + R[i, k]) / s
    q /= np.linalg.norm(q)
    return q if q[0] >= 0 else -q


def axis_angle_matrix(axis, angle: float) -> np.ndarray:
    """(3, 3) ndarray: rotation by ``angle`` [rad] about unit ``axis`` (Rodrigues)."""
    k = np.asarray(axis, dtype=float)
    K = skew(k)
    return np.eye(3) + np.sin(angle) * K + (1.0 - np.cos(angle)) * (K @ K)
