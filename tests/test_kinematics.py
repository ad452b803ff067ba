"""Kinematics (paper eqs 1–3) and rotations, against finite differences and textbook identities."""

from __future__ import annotations

import zlib

import numpy as np
import pytest

from ornithopter.kinematics import (
    body_jacobians,
    body_poses,
    body_velocities,
    com_positions,
    point_jacobian,
    point_velocity,
    relative_poses,
    tree_arrays,
)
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
from ornithopter.vehicle import slow_hawk
from ornithopter.vehicle.random import random_vehicle

H = 1e-5          # central-difference step [s]
FD_TOL = 1e-7     # central differences with H = 1e-5 on O(1) motions are good to ~1e-9


def vee(S):
    """Vector of a (nearly) skew-symmetric matrix."""
    A = 0.5 * (S - S.T)
    return np.array([A[2, 1], A[0, 2], A[1, 0]])


def quat_exp(phi):
    """Unit quaternion (scalar first) of the rotation vector ``phi``."""
    a = np.linalg.norm(phi)
    if a < 1e-15:
        return np.array([1.0, 0.0, 0.0, 0.0])
    return np.concatenate([[np.cos(a / 2)], np.sin(a / 2) * phi / a])


class Motion:
    """A smooth random motion p(t) (polynomial position, rotation vector and joint angles)."""

    def __init__(self, rng, n):
        self.n = n
        self.c_r = rng.normal(size=(3, 3))
        self.c_phi = rng.normal(size=(3, 3)) * 0.8
        self.c_th = rng.normal(size=(3, n)) * 0.9

    @staticmethod
    def _poly(c, t):
        return c[0] + c[1] * t + c[2] * t * t

    def p(self, t):
        return np.concatenate([self._poly(self.c_r, t), quat_exp(self._poly(self.c_phi, t)),
                               self._poly(self.c_th, t)])

    def v(self, t):
        """Velocity state from finite differences of the motion's own r(t), R(t), θ(t)."""
        pp, pm = self.p(t + H), self.p(t - H)
        R = quat_to_matrix(self.p(t)[3:7])
        r_dot = (pp[:3] - pm[:3]) / (2 * H)
        R_dot = (quat_to_matrix(pp[3:7]) - quat_to_matrix(pm[3:7])) / (2 * H)
        w = vee(R.T @ R_dot)
        return np.concatenate([R.T @ r_dot, w, (pp[7:] - pm[7:]) / (2 * H)])


def vehicles():
    return [("slow_hawk", slow_hawk()), ("random3", random_vehicle(3, n_bodies=6)),
            ("random11", random_vehicle(11, n_bodies=8)), ("random_chain", _chain_vehicle())]


def _chain_vehicle():
    """A random tree forced into a long chain (every body the child of the previous one)."""
    from ornithopter.vehicle import Body, Vehicle

    v = random_vehicle(7, n_bodies=6)
    bodies = [v.bodies[0]]
    for i, b in enumerate(v.bodies[1:], start=1):
        bodies.append(Body(name=b.name, mass=b.mass, com=b.com, inertia=b.inertia,
                           parent=v.bodies[i - 1].name, joint=b.joint))
    return Vehicle(name="chain", bodies=tuple(bodies))


VEHICLES = vehicles()
IDS = [name for name, _ in VEHICLES]


@pytest.mark.parametrize("name,vehicle", VEHICLES, ids=IDS)
def test_body_velocities_match_finite_differences_of_poses(name, vehicle):
    rng = np.random.default_rng(zlib.crc32(name.encode()))
    motion = Motion(rng, vehicle.n_joints)
    for t in (0.0, 0.37, -0.8):
        p, v = motion.p(t), motion.v(t)
        v_b, w_b = body_velocities(vehicle, p, v)
        Rp, rp = body_poses(vehicle, motion.p(t + H))
        Rm, rm = body_poses(vehicle, motion.p(t - H))
        R, r = body_poses(vehicle, p)
        for b in range(len(vehicle.bodies)):
            v_fd = R[b].T @ (rp[b] - rm[b]) / (2 * H)
            w_fd = vee(R[b].T @ (Rp[b] - Rm[b]) / (2 * H))
            np.testing.assert_allclose(v_b[b], v_fd, atol=FD_TOL * (1 + np.abs(v_fd).max()))
            np.testing.assert_allclose(w_b[b], w_fd, atol=FD_TOL * (1 + np.abs(w_fd).max()))


@pytest.mark.parametrize("name,vehicle", VEHICLES, ids=IDS)
def test_point_jacobians_match_finite_differences(name, vehicle):
    rng = np.random.default_rng(12345)
    motion = Motion(rng, vehicle.n_joints)
    t = 0.21
    p, v = motion.p(t), motion.v(t)
    R, r = body_poses(vehicle, p)
    Rp, rp = body_poses(vehicle, motion.p(t + H))
    Rm, rm = body_poses(vehicle, motion.p(t - H))
    for b in range(len(vehicle.bodies)):
        pts = rng.uniform(-0.5, 0.5, size=(4, 3))
        J_many = point_jacobian(vehicle, p[7:], b, pts)
        assert J_many.shape == (4, 3, 6 + vehicle.n_joints)
        for k, rho in enumerate(pts):
            x_fd = ((rp[b] + Rp[b] @ rho) - (rm[b] + Rm[b] @ rho)) / (2 * H)
            vel_fd_b = R[b].T @ x_fd
            J = point_jacobian(vehicle, p[7:], b, rho)
            np.testing.assert_allclose(J @ v, vel_fd_b, atol=FD_TOL * (1 + np.abs(vel_fd_b).max()))
            np.testing.assert_allclose(J_many[k], J, rtol=0, atol=1e-14)
            np.testing.assert_allclose(point_velocity(vehicle, p, v, b, rho), J @ v, atol=1e-13)


@pytest.mark.parametrize("name,vehicle", VEHICLES, ids=IDS)
def test_integrating_pdot_equals_J_v_reproduces_the_poses(name, vehicle):
    """Integrate ṗ = J(p) v for a given v(t) with the quaternion exponential; the poses must match
    those of a second integration with a finer step (consistency of the kinematic map with the
    body-frame velocities: a wrong frame for ω or v diverges at first order)."""
    from scipy.integrate import solve_ivp

    rng = np.random.default_rng(99)
    n = vehicle.n_joints
    c = rng.normal(size=(2, 6 + n))

    def vel(t):
        return c[0] + c[1] * np.sin(3 * t)

    def pdot(t, p):
        eta = p[3:7]
        vv = vel(t)
        return np.concatenate([quat_to_matrix(eta) @ vv[:3], 0.5 * quat_rate_matrix(eta) @ vv[3:6], vv[6:]])

    p0 = np.concatenate([rng.normal(size=3), quat_exp(rng.normal(size=3)), rng.normal(size=n)])
    sol = solve_ivp(pdot, (0.0, 0.6), p0, rtol=1e-11, atol=1e-12, dense_output=True)
    # along the integrated path, the finite-difference velocity of every body must equal J(θ) v(t)
    for t in (0.15, 0.45):
        p = sol.sol(t)
        p[3:7] /= np.linalg.norm(p[3:7])
        h = 1e-4
        Rp, rp = body_poses(vehicle, sol.sol(t + h))
        Rm, rm = body_poses(vehicle, sol.sol(t - h))
        R, _ = body_poses(vehicle, p)
        V = body_jacobians(vehicle, p[7:]) @ vel(t)
        for b in range(len(vehicle.bodies)):
            np.testing.assert_allclose(V[b, :3], R[b].T @ (rp[b] - rm[b]) / (2 * h), atol=1e-6)
            np.testing.assert_allclose(V[b, 3:], vee(R[b].T @ (Rp[b] - Rm[b]) / (2 * h)), atol=1e-6)


def test_body_velocities_do_not_depend_on_r_and_eta():
    v = random_vehicle(5, n_bodies=5)
    rng = np.random.default_rng(0)
    th = rng.normal(size=v.n_joints)
    vel = rng.normal(size=6 + v.n_joints)
    p1 = np.concatenate([rng.normal(size=3), quat_exp(rng.normal(size=3)), th])
    p2 = np.concatenate([rng.normal(size=3), quat_exp(rng.normal(size=3)), th])
    for a, b in zip(body_velocities(v, p1, vel), body_velocities(v, p2, vel)):
        np.testing.assert_allclose(a, b, atol=1e-14)


def test_root_jacobian_is_identity_and_joint_columns_are_local():
    vehicle = slow_hawk()
    J = body_jacobians(vehicle, np.array([0.3, 0.3, -0.2, 0.1]))
    np.testing.assert_allclose(J[0, :, :6], np.eye(6))
    assert not J[0, :, 6:].any()
    # the right wing does not move with the left wing, tail pitch or tail roll joints
    assert not J[1, :, [7, 8, 9]].any()
    # the tail roll link moves with both tail joints
    assert J[4, 3:, 8].any() and J[4, 3:, 9].any()


def test_com_positions_consistent_with_poses():
    vehicle = random_vehicle(2, n_bodies=5)
    rng = np.random.default_rng(3)
    p = np.concatenate([rng.normal(size=3), quat_exp(rng.normal(size=3)), rng.normal(size=vehicle.n_joints)])
    R, r = body_poses(vehicle, p)
    t = tree_arrays(vehicle)
    np.testing.assert_allclose(com_positions(vehicle, p), r + np.einsum("bij,bj->bi", R, t.com), atol=1e-14)
    R_rel, r_rel = relative_poses(vehicle, p[7:])
    R_i0 = quat_to_matrix(p[3:7])
    np.testing.assert_allclose(R, R_i0 @ R_rel, atol=1e-14)
    np.testing.assert_allclose(r, p[:3] + r_rel @ R_i0.T, atol=1e-14)


# ----------------------------------------------- sign and frame conventions
def test_slow_hawk_joint_signs():
    """Conventions: positive wing angle = tip up for both wings; positive tail pitch = trailing edge down."""
    vehicle = slow_hawk()
    R, r = relative_poses(vehicle, np.zeros(4))
    tip_r = np.array([0.0, 0.6, 0.0])   # along +y of the right wing frame
    tip_l = np.array([0.0, -0.6, 0.0])  # along -y of the left wing frame
    R1, r1 = relative_poses(vehicle, np.array([0.3, 0.3, 0.3, 0.0]))
    z_r0, z_r1 = (r[1] + R[1] @ tip_r)[2], (r1[1] + R1[1] @ tip_r)[2]
    z_l0, z_l1 = (r[2] + R[2] @ tip_l)[2], (r1[2] + R1[2] @ tip_l)[2]
    assert z_r1 < z_r0 - 0.1 and z_l1 < z_l0 - 0.1       # both tips up (z down is positive)
    assert abs(z_r1 - z_l1) < 1e-12                      # symmetric flapping stays symmetric
    te = np.array([-0.2, 0.0, 0.0])                      # a point behind the tail pitch hinge
    assert (r1[3] + R1[3] @ te)[2] > (r[3] + R[3] @ te)[2] + 0.03   # trailing edge down
    # the tail roll axis is the x axis of the tail pitch link
    np.testing.assert_allclose(R1[4] @ tree_arrays(vehicle).axis[4], R1[3] @ [1.0, 0.0, 0.0], atol=1e-14)
    # positive tail roll turns the tail's right side (+y) down
    R2, r2 = relative_poses(vehicle, np.array([0.0, 0.0, 0.0, 0.3]))
    right = np.array([0.0, 0.1, 0.0])
    assert (r2[4] + R2[4] @ right)[2] > 0.02


def test_slow_hawk_wing_velocity_signs():
    """A positive wing rate moves the right tip up (−z in the wing frame at zero angle) and a positive
    pitch rate (q > 0) moves the nose up (−z) and the tail down (+z)."""
    vehicle = slow_hawk()
    th = np.zeros(4)
    v = np.zeros(10)
    v[6] = 1.0
    tip = point_jacobian(vehicle, th, 1, [0.0, 0.6, 0.0]) @ v
    assert tip[2] < -0.5
    v = np.zeros(10)
    v[4] = 1.0
    nose = point_jacobian(vehicle, th, 0, [0.3, 0.0, 0.0]) @ v
    tail = point_jacobian(vehicle, th, 3, [0.0, 0.0, 0.0]) @ v
    assert nose[2] < -0.2 and tail[2] > 0.2


def test_attitude_convention_nose_up_and_ned():
    """η rotates K_0 into NED: pitching up by Θ points the nose toward −z_I (up)."""
    eta = quat_from_euler(0.0, np.radians(10.0), 0.0)
    nose_i = quat_to_matrix(eta) @ np.array([1.0, 0.0, 0.0])
    assert nose_i[2] == pytest.approx(-np.sin(np.radians(10.0)))
    eta = quat_from_euler(np.radians(90.0), 0.0, 0.0)          # yaw 90°: nose east (+y_I)
    np.testing.assert_allclose(quat_to_matrix(eta) @ [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], atol=1e-15)
    eta = quat_from_euler(0.0, 0.0, np.radians(30.0))          # roll right: right wing (+y_0) down (+z_I)
    assert (quat_to_matrix(eta) @ [0.0, 1.0, 0.0])[2] > 0.4


# --------------------------------------------------------------- rotations
RNG = np.random.default_rng(2024)
QUATS = [q / np.linalg.norm(q) for q in RNG.normal(size=(25, 4))]


def test_quaternion_matrix_round_trip():
    for q in QUATS:
        R = quat_to_matrix(q)
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-14)
        assert np.linalg.det(R) == pytest.approx(1.0)
        q2 = matrix_to_quat(R)
        np.testing.assert_allclose(q2, q if q[0] >= 0 else -q, atol=1e-12)
    # near-π rotations (the trace < 0 branches of matrix_to_quat)
    for axis in np.eye(3):
        q = np.concatenate([[1e-3], axis])
        q /= np.linalg.norm(q)
        np.testing.assert_allclose(matrix_to_quat(quat_to_matrix(q)), q, atol=1e-12)


def test_quaternion_matches_axis_angle():
    for q in QUATS:
        q = q if q[0] >= 0 else -q
        angle = 2 * np.arccos(np.clip(q[0], -1, 1))
        axis = q[1:] / np.linalg.norm(q[1:])
        np.testing.assert_allclose(quat_to_matrix(q), axis_angle_matrix(axis, angle), atol=1e-12)


def test_axis_angle_is_right_handed():
    np.testing.assert_allclose(axis_angle_matrix([0, 0, 1], np.pi / 2) @ [1, 0, 0], [0, 1, 0], atol=1e-15)
    np.testing.assert_allclose(axis_angle_matrix([1, 0, 0], np.pi / 2) @ [0, 1, 0], [0, 0, 1], atol=1e-15)


def test_hamilton_product_composes_rotations():
    for a, b in zip(QUATS[:-1], QUATS[1:]):
        np.testing.assert_allclose(quat_to_matrix(quat_multiply(a, b)), quat_to_matrix(a) @ quat_to_matrix(b),
                                   atol=1e-13)


def test_euler_321_round_trips():
    rng = np.random.default_rng(5)
    for _ in range(25):
        yaw, pitch, roll = rng.uniform(-np.pi, np.pi), rng.uniform(-1.5, 1.5), rng.uniform(-np.pi, np.pi)
        q = quat_from_euler(yaw, pitch, roll)
        assert np.linalg.norm(q) == pytest.approx(1.0)
        R = quat_to_matrix(q)
        Rz, Ry, Rx = (axis_angle_matrix(ax, ang) for ax, ang in
                      (([0, 0, 1], yaw), ([0, 1, 0], pitch), ([1, 0, 0], roll)))
        np.testing.assert_allclose(R, Rz @ Ry @ Rx, atol=1e-13)
        np.testing.assert_allclose(euler_from_quat(q), [yaw, pitch, roll], atol=1e-10)
        np.testing.assert_allclose(euler_from_matrix(R), [yaw, pitch, roll], atol=1e-10)
    batch = np.array(QUATS)
    eul = euler_from_quat(batch)
    assert eul.shape == (len(QUATS), 3)
    for q, e in zip(QUATS, eul):
        np.testing.assert_allclose(quat_to_matrix(quat_from_euler(*e)), quat_to_matrix(q), atol=1e-12)


def test_quat_rate_matrix_identities():
    for q in QUATS:
        Q = quat_rate_matrix(q)
        np.testing.assert_allclose(Q.T @ Q, np.eye(3), atol=1e-14)
        np.testing.assert_allclose(Q.T @ q, np.zeros(3), atol=1e-14)   # η̇ ⟂ η keeps |η| = 1
        w = RNG.normal(size=3)
        np.testing.assert_allclose(Q @ w, quat_multiply(q, np.concatenate([[0.0], w])), atol=1e-14)


def test_quaternion_rate_is_body_frame():
    """η̇ = ½ Q(η) ω with ω in the body frame: Ṙ = R S(ω)."""
    for q in QUATS[:8]:
        w = RNG.normal(size=3)
        q_dot = 0.5 * quat_rate_matrix(q) @ w
        h = 1e-6
        R_dot = (quat_to_matrix(q + h * q_dot) - quat_to_matrix(q - h * q_dot)) / (2 * h)
        np.testing.assert_allclose(R_dot, quat_to_matrix(q) @ skew(w), atol=1e-8)


def test_skew_is_cross_product():
    a, b = RNG.normal(size=3), RNG.normal(size=3)
    np.testing.assert_allclose(skew(a) @ b, np.cross(a, b), atol=1e-15)


# ----------------------------------------------- Pinocchio as an independent oracle
def pinocchio_model(vehicle):
    """The same tree in Pinocchio: free-flyer root, revolute joints placed at the joint origins."""
    import pinocchio as pin

    t = tree_arrays(vehicle)
    model = pin.Model()
    ids = [model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "root")]
    for b in range(1, t.nb):
        placement = pin.SE3(t.R0[b].copy(), t.origin[b].copy())
        ids.append(model.addJoint(ids[t.parent[b]], pin.JointModelRevoluteUnaligned(t.axis[b].copy()),
                                  placement, f"j{b}"))
    return pin, model, ids


@pytest.mark.parametrize("name,vehicle", VEHICLES, ids=IDS)
def test_poses_and_velocities_match_pinocchio(name, vehicle):
    """The documented state mapping (quaternion scalar last, same body-frame velocities) gives
    Pinocchio's frame placements and spatial velocities."""
    pin, model, ids = pinocchio_model(vehicle)
    data = model.createData()
    rng = np.random.default_rng(7)
    for _ in range(3):
        p = np.concatenate([rng.normal(size=3), quat_exp(rng.normal(size=3)), rng.normal(size=vehicle.n_joints)])
        v = rng.normal(size=6 + vehicle.n_joints)
        q_pin = np.concatenate([p[:3], p[4:7], p[3:4], p[7:]])
        pin.forwardKinematics(model, data, q_pin, v)
        R, r = body_poses(vehicle, p)
        v_b, w_b = body_velocities(vehicle, p, v)
        for b, jid in enumerate(ids):
            np.testing.assert_allclose(data.oMi[jid].rotation, R[b], atol=1e-12)
            np.testing.assert_allclose(data.oMi[jid].translation, r[b], atol=1e-12)
            np.testing.assert_allclose(data.v[jid].linear, v_b[b], atol=1e-12)
            np.testing.assert_allclose(data.v[jid].angular, w_b[b], atol=1e-12)


def test_body_poses_of_many_states_are_those_of_each_state():
    """A (F, 7 + n) stack of states gives, frame by frame, the poses of each state alone, bit for bit."""
    vehicle = random_vehicle(np.random.default_rng(7))
    n = tree_arrays(vehicle).n
    rng = np.random.default_rng(3)
    P = rng.normal(size=(4, 3, 7 + n))
    R, r = body_poses(vehicle, P)
    nb = R.shape[-3]
    assert R.shape == (4, 3, nb, 3, 3) and r.shape == (4, 3, nb, 3)
    for i in range(4):
        for k in range(3):
            Rk, rk = body_poses(vehicle, P[i, k])
            assert np.array_equal(R[i, k], Rk) and np.array_equal(r[i, k], rk)
    with pytest.raises(ValueError, match="theta must have shape"):
        body_poses(vehicle, P[..., :-1])
