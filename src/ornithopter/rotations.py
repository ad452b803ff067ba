"""Quaternions (scalar first), rotation matrices and 3-2-1 Euler angles.

Conventions (docs/conventions.md): the unit quaternion η = [η0, η1, η2, η3] rotates
fuselage-frame vectors into the inertial (NED) frame, x_I = R(η) x_0, and
evolves as η̇ = ½ η ⊗ [0, ω] = ½ Q(η) ω with ω the body-frame angular
velocity. Euler angles are yaw ψ, pitch Θ, roll Φ in the 3-2-1 sequence,
R = Rz(ψ) Ry(Θ) Rx(Φ).

The conversions between quaternions, matrices and axis–angle pairs, and
matrix to Euler angles, are :class:`scipy.spatial.transform.Rotation` behind
this convention (``scalar_first=True``; the intrinsic sequence ``"ZYX"`` is
3-2-1), and take one rotation or a stack of them (leading axes). Non-finite or
zero quaternions and non-finite matrices or angles give NaN. Quaternion ⇄
Euler angles are written out in closed form (vectorised too): they are on the
trim's chart path, one call per residual evaluation, where a
``Rotation`` costs about 20× the closed form per call and its different
rounding moves the trim's Newton iterates. The algebraic helpers (``skew``,
``quat_multiply``, ``quat_rate_matrix``) are written out as well. Compiled code
(:mod:`ornithopter.dynamics.recursive`) has its own Numba rotation.
"""

from __future__ import annotations

import warnings

import numpy as np
from scipy.spatial.transform import Rotation

__all__ = ["quat_to_matrix", "quat_from_euler", "euler_from_quat", "matrix_to_quat"]

#: SciPy's name of the 3-2-1 (yaw, pitch, roll) sequence: intrinsic z, y', x''.
_EULER_321 = "ZYX"


def _convert(x, item: int, rotation, convert, out_shape) -> np.ndarray:
    """``convert(rotation(rows))`` of the valid rows of ``x``, leading axes kept; NaN for the others.

    ``item`` is the number of trailing axes of one input: 1 for a quaternion (valid: finite and
    not zero), 2 for a matrix (valid: finite); ``out_shape`` is the shape of one output.
    """
    x = np.asarray(x, dtype=float)
    lead = x.shape[:x.ndim - item]
    rows = x.reshape((-1,) + x.shape[x.ndim - item:])
    ok = np.isfinite(rows).all(axis=tuple(range(1, rows.ndim)))
    if item == 1:
        ok &= np.any(rows != 0.0, axis=1)
    out = np.full((rows.shape[0],) + out_shape, np.nan)
    if ok.all():
        out = convert(rotation(rows))
    elif ok.any():
        out[ok] = convert(rotation(rows[ok]))
    return out.reshape(lead + out_shape)


def _from_quat(q):
    return Rotation.from_quat(q, scalar_first=True)


def _euler(r):
    with warnings.catch_warnings():  # gimbal lock (|Θ| = 90°): SciPy sets roll to zero and says so
        warnings.filterwarnings("ignore", message="Gimbal lock detected", category=UserWarning)
        return r.as_euler(_EULER_321)


def skew(a) -> np.ndarray:
    """(3, 3) ndarray: cross-product matrix S(a), S(a) b = a × b."""
    x, y, z = a
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def quat_to_matrix(eta) -> np.ndarray:
    """Rotation matrix R(η) (body to inertial) of quaternion(s), normalised first.

    Parameters
    ----------
    eta : (4,) or (..., 4) array_like
        Quaternion [η0, η1, η2, η3], scalar first.

    Returns
    -------
    R : (3, 3) or (..., 3, 3) ndarray
    """
    return _convert(eta, 1, _from_quat, lambda r: r.as_matrix(), (3, 3))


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


def quat_from_euler(yaw, pitch, roll) -> np.ndarray:
    """Quaternion of the 3-2-1 Euler angles (ψ, Θ, Φ): qz(ψ) ⊗ qy(Θ) ⊗ qx(Φ), written out.

    Parameters
    ----------
    yaw, pitch, roll : float or array_like [rad]
        Broadcast together.

    Returns
    -------
    (4,) or (..., 4) ndarray
        Scalar first; the sign of the product of the three elementary
        quaternions [cos(a/2), sin(a/2) axis] (η0 > 0 for |ψ|, |Θ|, |Φ| < π/2).
    """
    yaw, pitch, roll = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (yaw, pitch, roll)))
    cy, sy = np.cos(yaw / 2), np.sin(yaw / 2)
    cp, sp = np.cos(pitch / 2), np.sin(pitch / 2)
    cr, sr = np.cos(roll / 2), np.sin(roll / 2)
    return np.stack(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ],
        axis=-1,
    )

def euler_from_matrix(R) -> np.ndarray:
    """3-2-1 Euler angles [yaw ψ, pitch Θ, roll Φ] of body-to-inertial matrices, in rad.

    Parameters
    ----------
    R : (3, 3) or (..., 3, 3) array_like
        Rotation matrices (a matrix that is not quite orthogonal is replaced by its nearest rotation).

    Returns
    -------
    (3,) or (..., 3) ndarray
        ψ, Φ in (−π, π], Θ in [−π/2, π/2]; at |Θ| = π/2 the roll is 0.
    """
    return _convert(R, 2, Rotation.from_matrix, _euler, (3,))


def euler_from_quat(eta) -> np.ndarray:
    """3-2-1 Euler angles [ψ, Θ, Φ] of quaternion(s), in rad, written out.

    Parameters
    ----------
    eta : (4,) or (..., 4) array_like
        Scalar first; normalised first.

    Returns
    -------
    (3,) or (..., 3) ndarray
        ψ, Φ in (−π, π], Θ in [−π/2, π/2] (at |Θ| = π/2 only ψ − Φ or ψ + Φ is defined;
        :func:`euler_from_matrix` then sets Φ = 0). NaN for a zero or non-finite quaternion.
    """
    q = np.asarray(eta, dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = np.moveaxis(q, -1, 0)
    yaw = np.arctan2(2 * (x * y + w * z), 1 - 2 * (y * y + z * z))
    pitch = -np.arcsin(np.clip(2 * (x * z - w * y), -1.0, 1.0))
    roll = np.arctan2(2 * (y * z + w * x), 1 - 2 * (x * x + y * y))
    return np.stack([yaw, pitch, roll], axis=-1)

def matrix_to_quat(R) -> np.ndarray:
    """Unit quaternion(s) (scalar first, η0 >= 0) of rotation matrices.

    Parameters
    ----------
    R : (3, 3) or (..., 3, 3) array_like

    Returns
    -------
    (4,) or (..., 4) ndarray
        The canonical sign: η0 > 0, or the first non-zero component positive when η0 = 0.
    """
    return _convert(R, 2, Rotation.from_matrix, lambda r: r.as_quat(canonical=True, scalar_first=True), (4,))


def axis_angle_matrix(axis, angle) -> np.ndarray:
    """Rotation matrices by ``angle`` about ``axis`` (right hand), broadcast together.

    Parameters
    ----------
    axis : (3,) or (..., 3) array_like
        Rotation axes (normalised here).
    angle : float or array_like [rad]

    Returns
    -------
    (3, 3) or (..., 3, 3) ndarray
    """
    k = np.asarray(axis, dtype=float)
    k = k / np.linalg.norm(k, axis=-1, keepdims=True)
    vec = np.asarray(angle, dtype=float)[..., None] * k
    return Rotation.from_rotvec(vec.reshape(-1, 3)).as_matrix().reshape(vec.shape[:-1] + (3, 3))
