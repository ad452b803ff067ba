"""Rotations: quaternion (scalar first, body to inertial), matrices, 3-2-1 Euler angles, axis–angle."""

from __future__ import annotations

import numpy as np
import pytest

from ornithopter.rotations import (
    axis_angle_matrix,
    euler_from_matrix,
    euler_from_quat,
    matrix_to_quat,
    quat_from_euler,
    quat_multiply,
    quat_rate_matrix,
    quat_to_matrix,
    skew,
)

S = np.sqrt(0.5)
RZ90 = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # x_I = R x_0: body x points east
RY90 = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])
RX90 = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])


def _random_quats(n, seed=3):
    q = np.random.default_rng(seed).normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


@pytest.mark.parametrize("q, R", [([S, 0, 0, S], RZ90), ([S, 0, S, 0], RY90), ([S, S, 0, 0], RX90),
                                  ([1, 0, 0, 0], np.eye(3)), ([0, 0, 0, 1], np.diag([-1.0, -1.0, 1.0]))])
def test_quaternions_of_quarter_turns(q, R):
    """Scalar first, active: η = [cos 45°, sin 45° z] turns body x onto inertial y (x_I = R x_0)."""
    np.testing.assert_allclose(quat_to_matrix(q), R, atol=1e-15)
    np.testing.assert_allclose(matrix_to_quat(R), q, atol=1e-15)
    np.testing.assert_allclose(quat_to_matrix(2.5 * np.asarray(q, float)), R, atol=1e-15)  # normalised first


def test_euler_321_of_quarter_turns():
    """Yaw about z_I, then pitch about the new y, then roll: ψ, Θ, Φ of single-axis turns, signs included."""
    np.testing.assert_allclose(quat_from_euler(np.pi / 2, 0, 0), [S, 0, 0, S], atol=1e-15)
    np.testing.assert_allclose(quat_from_euler(0, 0.3, 0), [np.cos(0.15), 0, np.sin(0.15), 0], atol=1e-16)
    np.testing.assert_allclose(quat_from_euler(0, 0, -0.4), [np.cos(0.2), -np.sin(0.2), 0, 0], atol=1e-16)
    # nose up: body x has a negative (upward, NED) z component
    assert (quat_to_matrix(quat_from_euler(0, 0.3, 0)) @ [1, 0, 0])[2] == pytest.approx(-np.sin(0.3))
    # R = Rz(ψ) Ry(Θ) Rx(Φ)
    psi, th, phi = 0.7, -0.4, 1.1
    R = axis_angle_matrix([0, 0, 1], psi) @ axis_angle_matrix([0, 1, 0], th) @ axis_angle_matrix([1, 0, 0], phi)
    np.testing.assert_allclose(quat_to_matrix(quat_from_euler(psi, th, phi)), R, atol=1e-15)
    np.testing.assert_allclose(euler_from_matrix(R), [psi, th, phi], atol=1e-15)


def test_euler_round_trip_at_random_angles():
    rng = np.random.default_rng(5)
    e = np.column_stack([rng.uniform(-np.pi, np.pi, 300), rng.uniform(-1.5, 1.5, 300), rng.uniform(-np.pi, np.pi, 300)])
    q = quat_from_euler(e[:, 0], e[:, 1], e[:, 2])
    assert q.shape == (300, 4)
    np.testing.assert_allclose(euler_from_quat(q), e, atol=1e-12)
    np.testing.assert_allclose(euler_from_matrix(quat_to_matrix(q)), e, atol=1e-12)
    for k in range(0, 300, 37):  # one at a time equals the stack
        np.testing.assert_allclose(quat_from_euler(*e[k]), q[k], rtol=0, atol=1e-16)
        np.testing.assert_allclose(euler_from_quat(q[k]), e[k], atol=1e-12)


def test_quaternion_matrix_round_trip_at_random_rotations():
    q = _random_quats(200)
    R = quat_to_matrix(q)
    assert R.shape == (200, 3, 3)
    np.testing.assert_allclose(R @ R.transpose(0, 2, 1), np.broadcast_to(np.eye(3), R.shape), atol=1e-14)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-14)
    back = matrix_to_quat(R)
    assert np.all(back[:, 0] >= 0)
    np.testing.assert_allclose(back, np.sign(q[:, :1]) * q, atol=1e-14)  # q and −q are the same rotation
    # the matrix is the one of the Hamilton product's action on a pure quaternion: R v = η ⊗ [0, v] ⊗ η*
    v = np.array([0.3, -1.2, 0.5])
    for k in range(0, 200, 41):
        conj = q[k] * [1, -1, -1, -1]
        np.testing.assert_allclose(quat_multiply(quat_multiply(q[k], np.r_[0.0, v]), conj)[1:], R[k] @ v, atol=1e-14)
        np.testing.assert_allclose(quat_to_matrix(q[k]), R[k], rtol=0, atol=1e-16)
    assert quat_to_matrix(q.reshape(10, 20, 4)).shape == (10, 20, 3, 3)


def test_composition_and_rate_matrix():
    a, b = _random_quats(2, seed=9)
    np.testing.assert_allclose(quat_to_matrix(quat_multiply(a, b)), quat_to_matrix(a) @ quat_to_matrix(b), atol=1e-14)
    Q = quat_rate_matrix(a)
    np.testing.assert_allclose(Q.T @ Q, np.eye(3), atol=1e-14)
    w = np.array([0.2, -0.5, 0.9])
    np.testing.assert_allclose(Q @ w, quat_multiply(a, np.r_[0.0, w]), atol=1e-15)
    np.testing.assert_array_equal(skew([1.0, 2.0, 3.0]) @ [4.0, 5.0, 6.0], np.cross([1, 2, 3], [4, 5, 6]))


def test_axis_angle():
    np.testing.assert_allclose(axis_angle_matrix([0, 0, 1], np.pi / 2), RZ90, atol=1e-15)
    np.testing.assert_allclose(axis_angle_matrix([0, 0, 3.0], np.pi / 2), RZ90, atol=1e-15)  # axis normalised
    axes = np.eye(3)
    R = axis_angle_matrix(axes, [np.pi / 2] * 3)
    np.testing.assert_allclose(R, [RX90, RY90, RZ90], atol=1e-15)
    k = np.array([1.0, 2.0, -2.0]) / 3.0
    np.testing.assert_allclose(axis_angle_matrix(k, 0.8) @ k, k, atol=1e-15)  # the axis stays
    np.testing.assert_allclose(axis_angle_matrix(k, 0.0), np.eye(3), atol=0)
    K = skew(k)
    np.testing.assert_allclose(axis_angle_matrix(k, 0.8), np.eye(3) + np.sin(0.8) * K + (1 - np.cos(0.8)) * K @ K,
                               atol=1e-15)  # Rodrigues


def test_gimbal_lock_keeps_the_rotation_and_warns_nothing():
    import warnings

    R = quat_to_matrix(quat_from_euler(0.3, np.pi / 2, 0.2))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        e = euler_from_matrix(R)
    assert e[1] == pytest.approx(np.pi / 2) and e[2] == 0.0 and e[0] == pytest.approx(0.1)
    np.testing.assert_allclose(quat_to_matrix(quat_from_euler(*e)), R, atol=1e-7)


def test_invalid_quaternions_give_nan_rows():
    q = np.array([[1.0, 0, 0, 0], [0.0, 0, 0, 0], [np.nan, 0, 0, 1], [0, 1.0, 0, 0]])
    R = quat_to_matrix(q)
    assert np.isnan(R[1]).all() and np.isnan(R[2]).all()
    np.testing.assert_allclose(R[0], np.eye(3))
    np.testing.assert_allclose(R[3], np.diag([1.0, -1.0, -1.0]))
    assert np.isnan(euler_from_quat([0.0, 0.0, 0.0, 0.0])).all()
