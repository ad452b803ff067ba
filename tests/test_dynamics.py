"""Numeric engine and Model: physics identities, textbook limits and independent oracles."""

from __future__ import annotations

import numpy as np
import pytest

from ornithopter import kinematics
from ornithopter.dynamics import Model, RecursiveEngine, spatial_inertia
from ornithopter.rotations import quat_multiply, quat_to_matrix, skew
from ornithopter.vehicle import Body, Vehicle, slow_hawk
from ornithopter.vehicle.random import random_inertia, random_vehicle

G = 9.80665


def _vehicles():
    return {
        "slow_hawk": slow_hawk(),
        "random6": random_vehicle(11, 6),
        "random4_chain_like": random_vehicle(5, 4),
    }


VEHICLES = _vehicles()


@pytest.fixture(scope="module", params=list(VEHICLES))
def model(request):
    return Model(VEHICLES[request.param])


def random_state(model, rng, *, speed=1.0):
    eta = rng.normal(size=4)
    eta /= np.linalg.norm(eta)
    p = np.concatenate([rng.normal(size=3), eta, rng.uniform(-1.0, 1.0, model.n)])
    v = speed * rng.normal(size=model.nv)
    return p, v


def rel(a, b):
    return np.abs(np.asarray(a) - np.asarray(b)).max() / max(np.abs(np.asarray(b)).max(), 1e-300)


def single_body(com=(0.0, 0.0, 0.0), seed=0):
    rng = np.random.default_rng(seed)
    body = Body(name="b", mass=0.7, com=tuple(com), inertia=random_inertia(rng, 0.7))
    return Vehicle(name="rigid", bodies=(body,))


# --------------------------------------------------------------------- mass matrix


def test_mass_matrix_spd_at_random_states(model):
    rng = np.random.default_rng(1)
    for _ in range(5):
        p, _ = random_state(model, rng)
        M = model.mass_matrix(p)
        assert M.shape == (model.nv, model.nv)
        assert rel(M, M.T) < 1e-14
        assert np.linalg.eigvalsh(M).min() > 0.0
        np.linalg.cholesky(M)


def test_mass_matrix_independent_of_r_and_eta(model):
    rng = np.random.default_rng(2)
    p, _ = random_state(model, rng)
    M = model.mass_matrix(p)
    for _ in range(3):
        q, _ = random_state(model, rng)
        q[7:] = p[7:]
        np.testing.assert_array_equal(model.mass_matrix(q), M)
    q = p.copy()
    q[7:] += 0.3
    assert rel(model.mass_matrix(q), M) > 1e-6  # but it does depend on θ


def test_kinetic_energy_equals_sum_over_bodies(model):
    """½ vᵀ M v = Σ ½ (m v_c·v_c + ω·I_c ω), each body's velocities from kinematics."""
    rng = np.random.default_rng(3)
    t = model.tree
    for _ in range(3):
        p, v = random_state(model, rng)
        vb, wb = kinematics.body_velocities(t, p, v)
        T = 0.0
        for b in range(t.nb):
            vc = vb[b] + np.cross(wb[b], t.com[b])
            T += 0.5 * (t.mass[b] * vc @ vc + wb[b] @ t.inertia[b] @ wb[b])
        assert model.kinetic_energy(p, v) == pytest.approx(T, rel=1e-12)


def test_mass_matrix_root_block_is_vehicle_rigid_inertia():
    """The 6x6 base block is the spatial inertia of the vehicle frozen at θ."""
    veh = slow_hawk()
    m = Model(veh)
    p = np.r_[0, 0, 0, 1, 0, 0, 0, 0.2, 0.2, -0.35, 0.0]
    M = m.mass_matrix(p)
    R, r = kinematics.relative_poses(veh, p[7:])
    t = m.tree
    I0 = np.zeros((6, 6))
    for b in range(t.nb):
        c = r[b] + R[b] @ t.com[b]
        I0 += spatial_inertia(t.mass[b], c, R[b] @ t.inertia[b] @ R[b].T)
    assert rel(M[:6, :6], I0) < 1e-13
    assert M[0, 0] == pytest.approx(veh.total_mass, rel=1e-14)


# --------------------------------------------------------------------- Coriolis


def _mdot_along_motion(model, p, v, h=1e-6):
    pd = model.position_derivative(p, v)
    return (model.mass_matrix(p + h * pd) - model.mass_matrix(p - h * pd)) / (2 * h)


def test_mdot_minus_2c_is_skew(model):
    rng = np.random.default_rng(4)
    for _ in range(3):
        p, v = random_state(model, rng, speed=2.0)
        C = model.coriolis_matrix(p, v)
        N = _mdot_along_motion(model, p, v) - 2 * C
        assert np.abs(N + N.T).max() < 1e-8 * np.abs(C).max()
        # and the property is not trivial: N itself is far from zero
        assert np.abs(N).max() > 1e-3 * np.abs(C).max()


def test_coriolis_matrix_times_v_is_coriolis_vector(model):
    rng = np.random.default_rng(5)
    for _ in range(3):
        p, v = random_state(model, rng)
        Cv = model.coriolis_vector(p, v)
        assert rel(model.coriolis_matrix(p, v) @ v, Cv) < 1e-12
        # quadratic in v, zero at rest
        assert rel(model.coriolis_vector(p, 2.5 * v), 6.25 * Cv) < 1e-12


def test_coriolis_matrix_is_paper_eq12(model):
    """C = ½Ṁ + Σ_k [∂T/∂v_k] Γ_k + ½(X J − Jᵀ Xᵀ), every term by finite differences.

    Γ_k = Jᵀ A_k J with {A_k}_ij = ∂{J⁺}_ki/∂p_j − ∂{J⁺}_kj/∂p_i (paper eqs 9–10)
    and X = ∂(M v)/∂p at fixed v.
    """
    rng = np.random.default_rng(6)
    p, v = random_state(model, rng)
    h = 1e-6
    nq, nv = model.nq, model.nv
    J = model.kinematic_matrix(p)
    dJp = np.empty((nv, nq, nq))  # dJp[k, i, j] = ∂{J⁺}_ki / ∂p_j
    X = np.empty((nv, nq))
    for j in range(nq):
        e = np.zeros(nq)
        e[j] = h
        dJp[:, :, j] = (model.kinematic_inverse(p + e) - model.kinematic_inverse(p - e)) / (2 * h)
        X[:, j] = (model.mass_matrix(p + e) @ v - model.mass_matrix(p - e) @ v) / (2 * h)
    A = dJp - np.transpose(dJp, (0, 2, 1))
    mom = model.mass_matrix(p) @ v  # ∂T/∂v
    BH = sum(mom[k] * (J.T @ A[k] @ J) for k in range(nv))
    C12 = 0.5 * _mdot_along_motion(model, p, v) + BH + 0.5 * (X @ J - J.T @ X.T)
    C = model.coriolis_matrix(p, v)
    assert np.abs(C - C12).max() < 1e-7 * np.abs(C).max()


# --------------------------------------------------------------------- single rigid body


@pytest.mark.parametrize("com", [(0.0, 0.0, 0.0), (0.05, -0.03, 0.08)])
def test_single_rigid_body_is_newton_euler(com):
    veh = single_body(com)
    model = Model(veh, gravity=0.0)
    b = veh.bodies[0]
    m, c, Ic = b.mass, np.array(b.com), np.array(b.inertia)
    Io = Ic - m * skew(c) @ skew(c)  # inertia about the frame origin
    rng = np.random.default_rng(7)
    for _ in range(4):
        p, v = random_state(model, rng, speed=3.0)
        F, Mo = rng.normal(size=3), rng.normal(size=3)  # force, moment about the origin (body frame)
        a = model.forward_dynamics(p, v, np.r_[F, Mo])
        vel, w, vd, wd = v[:3], v[3:], a[:3], a[3:]
        # m (v̇ + ω × v + ω̇ × c + ω × (ω × c)) = F
        np.testing.assert_allclose(m * (vd + np.cross(w, vel) + np.cross(wd, c) + np.cross(w, np.cross(w, c))),
                                   F, rtol=1e-11, atol=1e-12)
        # I_o ω̇ + ω × I_o ω + m c × (v̇ + ω × v) = M_o
        np.testing.assert_allclose(Io @ wd + np.cross(w, Io @ w) + m * np.cross(c, vd + np.cross(w, vel)),
                                   Mo, rtol=1e-11, atol=1e-12)
        if not any(com):
            np.testing.assert_allclose(m * (vd + np.cross(w, vel)), F, rtol=1e-11, atol=1e-12)
            np.testing.assert_allclose(Ic @ wd + np.cross(w, Ic @ w), Mo, rtol=1e-11, atol=1e-12)


def test_single_level_body_at_rest_gravity():
    veh = single_body()
    model = Model(veh)
    p = np.r_[1.0, 2.0, -3.0, 1.0, 0.0, 0.0, 0.0]
    E = model.generalized_gravity(p)
    np.testing.assert_allclose(E, [0, 0, -0.7 * G, 0, 0, 0], atol=1e-14)
    # falls at g, does not rotate
    np.testing.assert_allclose(model.forward_dynamics(p, np.zeros(6)), [0, 0, G, 0, 0, 0], atol=1e-12)
    # 90 deg pitch up (nose up): gravity along -x_0
    s = np.sqrt(0.5)
    p2 = np.r_[0, 0, 0, s, 0, s, 0]
    np.testing.assert_allclose(model.forward_dynamics(p2, np.zeros(6))[:3], [-G, 0, 0], atol=1e-12)


# --------------------------------------------------------------------- gravity and energy


def _potential_from_kinematics(model, p):
    """V = −g Σ m_b z_b with the bodies' centres of mass from kinematics."""
    z = kinematics.com_positions(model.tree, p)[:, 2]
    return -model.gravity * float(model.tree.mass @ z)


def test_potential_energy(model):
    rng = np.random.default_rng(8)
    p, _ = random_state(model, rng)
    assert model.potential_energy(p) == pytest.approx(_potential_from_kinematics(model, p), rel=1e-12)
    up = p.copy()
    up[2] -= 1.0  # one metre higher (NED)
    dV = model.potential_energy(up) - model.potential_energy(p)
    assert dV == pytest.approx(model.vehicle.total_mass * G * 1.0, rel=1e-12)


def test_gravity_is_minus_gradient_of_potential_mapped_by_J(model):
    """E_k = ∂V/∂p · J e_k (directional derivative of V along the k-th column of J)."""
    rng = np.random.default_rng(9)
    p, _ = random_state(model, rng)
    J = model.kinematic_matrix(p)
    h = 1e-6
    E_fd = np.array([(_potential_from_kinematics(model, p + h * J[:, k])
                      - _potential_from_kinematics(model, p - h * J[:, k])) / (2 * h) for k in range(model.nv)])
    E = model.generalized_gravity(p)
    assert np.abs(E - E_fd).max() < 1e-7 * np.abs(E).max()


def test_zero_gravity_switch(model):
    rng = np.random.default_rng(10)
    p, _ = random_state(model, rng)
    m0 = Model(model.vehicle, gravity=0.0)
    assert np.abs(m0.generalized_gravity(p)).max() == 0.0
    assert m0.potential_energy(p) == 0.0


# --------------------------------------------------------------------- forward / inverse


def test_inverse_of_forward_dynamics(model):
    rng = np.random.default_rng(11)
    for _ in range(3):
        p, v = random_state(model, rng)
        tau, fext = rng.normal(size=model.nv), rng.normal(size=model.nv)
        a = model.forward_dynamics(p, v, tau, fext)
        assert rel(model.inverse_dynamics(p, v, a, fext), tau) < 1e-11
        # canonical form holds with the separately computed terms
        res = model.mass_matrix(p) @ a + model.coriolis_vector(p, v) + model.generalized_gravity(p)
        assert rel(res, tau + fext) < 1e-11
        assert rel(model.engine.forward_dynamics_crba(p, v, tau + fext), a) < 1e-9


def test_forward_dynamics_batch_matches_single(model):
    rng = np.random.default_rng(12)
    states = [random_state(model, rng) for _ in range(4)]
    P = np.array([s[0] for s in states])
    V = np.array([s[1] for s in states])
    TAU = rng.normal(size=V.shape)
    out = model.forward_dynamics_batch(P, V, TAU)
    for k in range(4):
        np.testing.assert_allclose(out[k], model.forward_dynamics(P[k], V[k], TAU[k]), rtol=1e-13, atol=1e-13)


def test_large_tree():
    """A 40-body tree (segmented-wing scale): M SPD, ABA consistent with CRBA + RNEA."""
    model = Model(random_vehicle(21, 40))
    rng = np.random.default_rng(13)
    p, v = random_state(model, rng)
    M = model.mass_matrix(p)
    assert np.linalg.eigvalsh(M).min() > 0
    tau = rng.normal(size=model.nv)
    a = model.forward_dynamics(p, v, tau)
    assert rel(M @ a + model.nonlinear_effects(p, v), tau) < 1e-9
    C = model.coriolis_matrix(p, v)
    N = _mdot_along_motion(model, p, v) - 2 * C
    assert np.abs(N + N.T).max() < 1e-7 * np.abs(C).max()


# --------------------------------------------------------------------- momentum


def test_momentum_against_body_sums(model):
    rng = np.random.default_rng(14)
    t = model.tree
    p, v = random_state(model, rng)
    R, r = kinematics.body_poses(t, p)
    vb, wb = kinematics.body_velocities(t, p, v)
    P = np.zeros(3)
    L = np.zeros(3)
    for b in range(t.nb):
        rc = r[b] + R[b] @ t.com[b]
        vc = R[b] @ (vb[b] + np.cross(wb[b], t.com[b]))
        P += t.mass[b] * vc
        L += t.mass[b] * np.cross(rc, vc) + R[b] @ t.inertia[b] @ wb[b]
    assert rel(model.linear_momentum(p, v), P) < 1e-12
    assert rel(model.angular_momentum(p, v), L) < 1e-12
    # linear momentum = total mass × rate of the centre of mass
    h = 1e-6
    pd = model.position_derivative(p, v)
    com_rate = (model.center_of_mass(p + h * pd) - model.center_of_mass(p - h * pd)) / (2 * h)
    assert rel(model.linear_momentum(p, v), model.vehicle.total_mass * com_rate) < 1e-8


# --------------------------------------------------------------------- generalized force


def test_generalized_force_power(model):
    rng = np.random.default_rng(15)
    t = model.tree
    for b in range(t.nb):
        p, v = random_state(model, rng)
        pts = rng.normal(size=(3, 3)) * 0.2
        F = rng.normal(size=(3, 3))
        Mo = rng.normal(size=3)
        Q = model.generalized_force(p, b, pts, F, Mo)
        vel = np.array([kinematics.point_velocity(t, p, v, b, x) for x in pts])
        w = kinematics.body_velocities(t, p, v)[1][b]
        assert Q @ v == pytest.approx(float(np.sum(F * vel) + Mo @ w), rel=1e-12)
        # inertial-frame input: the same physical forces
        R_ib = kinematics.body_poses(t, p)[0][b]
        Qi = model.generalized_force(p, b, pts, F @ R_ib.T, Mo @ R_ib.T, frame="inertial")
        assert rel(Qi, Q) < 1e-12
        # a single point: (3,) inputs, and the point Jacobian transpose
        Q1 = model.generalized_force(p, b, pts[0], F[0])
        assert rel(Q1, model.point_jacobian(p, b, pts[0]).T @ F[0]) < 1e-12


def test_generalized_force_on_root_origin_and_by_name():
    model = Model(slow_hawk())
    p = np.r_[0, 0, 0, 1, 0, 0, 0, 0.3, 0.3, -0.35, 0.1]
    F = np.array([1.0, -2.0, 3.0])
    np.testing.assert_allclose(model.generalized_force(p, "fuselage", np.zeros(3), F),
                               np.r_[F, np.zeros(3 + model.n)], atol=1e-15)
    wing = model.vehicle.body_names[1]
    np.testing.assert_allclose(model.generalized_force(p, wing, [0.1, 0.2, 0.0], F),
                               model.generalized_force(p, 1, [0.1, 0.2, 0.0], F))
    with pytest.raises(KeyError):
        model.generalized_force(p, "no_such_body", np.zeros(3), F)
    with pytest.raises(ValueError):
        model.generalized_force(p, 0, np.zeros(3), F, frame="wind")


# --------------------------------------------------------------------- kinematic matrix


def test_kinematic_matrix_and_inverse(model):
    rng = np.random.default_rng(16)
    p, v = random_state(model, rng)
    J, Jp = model.kinematic_matrix(p), model.kinematic_inverse(p)
    assert J.shape == (model.nq, model.nv) and Jp.shape == (model.nv, model.nq)
    np.testing.assert_allclose(Jp @ J, np.eye(model.nv), atol=1e-14)
    pd = model.position_derivative(p, v)
    np.testing.assert_allclose(pd, J @ v, atol=1e-14)
    np.testing.assert_allclose(Jp @ pd, v, atol=1e-13)
    # η̇ = ½ η ⊗ [0, ω], ṙ = R(η) v
    np.testing.assert_allclose(pd[3:7], 0.5 * quat_multiply(p[3:7], np.r_[0.0, v[3:6]]), atol=1e-15)
    np.testing.assert_allclose(pd[:3], quat_to_matrix(p[3:7]) @ v[:3], atol=1e-15)
    # unit-quaternion block of J⁺ is 2 Qᵀ
    w, x, y, z = p[3:7]
    Q = np.array([[-x, -y, -z], [w, -z, y], [z, w, -x], [-y, x, w]])
    np.testing.assert_allclose(Jp[3:6, 3:7], 2 * Q.T, atol=1e-14)


def test_integrate_position_and_normalize(model):
    rng = np.random.default_rng(17)
    p, v = random_state(model, rng)
    h = 1e-5
    fd = (model.integrate_position(p, v, h) - model.integrate_position(p, v, -h)) / (2 * h)
    np.testing.assert_allclose(fd, model.position_derivative(p, v), atol=1e-8)
    q = model.integrate_position(p, v, 0.7)
    assert np.linalg.norm(q[3:7]) == pytest.approx(1.0, abs=1e-15)
    # constant body rate: two half steps equal one full step (group property)
    half = model.integrate_position(model.integrate_position(p, v, 0.35), v, 0.35)
    np.testing.assert_allclose(half, q, atol=1e-13)
    big = p.copy()
    big[3:7] *= 3.0
    np.testing.assert_allclose(model.normalize(big), p, atol=1e-15)


# --------------------------------------------------------------------- API


def test_model_api():
    veh = slow_hawk()
    model = Model(veh)
    assert (model.n, model.nq, model.nv, model.engine_name) == (4, 11, 10, "numeric")
    assert isinstance(model.engine, RecursiveEngine)
    with pytest.raises(AttributeError):
        model.gravity = 1.0
    with pytest.raises(ValueError):
        Model(veh, engine="magic")
    with pytest.raises(ValueError):
        model.mass_matrix(np.zeros(10))
    with pytest.raises(ValueError):
        model.forward_dynamics(np.r_[0, 0, 0, 1, 0, 0, 0, np.zeros(4)], np.zeros(9))
    p = np.r_[0, 0, 0, 1, 0, 0, 0, np.zeros(4)]
    a0 = model.forward_dynamics(p, np.zeros(10))
    # released at rest, the vehicle's linear momentum grows at m g (down): d/dt P = R (M v̇)[:3] at v = 0
    np.testing.assert_allclose(model.linear_momentum(p, a0), [0, 0, veh.total_mass * G], rtol=1e-12, atol=1e-14)


def test_joint_torque_only_moves_when_applied():
    """A joint torque produces opposite base reaction: total momentum stays zero without gravity."""
    model = Model(slow_hawk(), gravity=0.0)
    p = np.r_[0, 0, 0, 1, 0, 0, 0, 0.2, 0.2, -0.35, 0.0]
    tau = np.zeros(model.nv)
    tau[6] = 0.01
    a = model.forward_dynamics(p, np.zeros(model.nv), tau)
    # d/dt (M v) at v = 0 is M a = tau, whose base part is zero: base momentum does not change
    np.testing.assert_allclose((model.mass_matrix(p) @ a)[:6], 0.0, atol=1e-15)
    assert a[6] > 0  # the driven joint accelerates in the torque's direction


# ---------------------------------------------------------------------------
# model/data split: create_data() and the (model, data) algorithms


def test_data_workspace_gives_the_model_methods_results(model):
    from ornithopter.dynamics import algorithms as alg

    data = model.create_data()
    rng = np.random.default_rng(41)
    for _ in range(3):
        p, v = random_state(model, rng)
        a = rng.normal(size=model.nv)
        tau = rng.normal(size=model.nv)
        np.testing.assert_array_equal(alg.crba(model, data, p), model.mass_matrix(p))
        np.testing.assert_array_equal(alg.rnea(model, data, p, v, a), model.inverse_dynamics(p, v, a))
        np.testing.assert_array_equal(alg.rnea(model, data, p, v, np.zeros(model.nv)), model.nonlinear_effects(p, v))
        np.testing.assert_array_equal(alg.rnea(model, data, p, np.zeros(model.nv), np.zeros(model.nv)),
                                      model.generalized_gravity(p))
        assert rel(alg.aba(model, data, p, v, tau), model.forward_dynamics(p, v, tau)) < 1e-13
        np.testing.assert_array_equal(alg.coriolis_matrix(model, data, p, v), model.coriolis_matrix(p, v))
        # the outputs live in the workspace and are overwritten by the next call
        assert alg.aba(model, data, p, v, tau) is data.vdot


def test_data_named_views_match_the_kinematics_module(model):
    from ornithopter.dynamics import algorithms as alg

    data = model.create_data()
    p, v = random_state(model, np.random.default_rng(42))
    assert alg.compute_kinematics(model, data, p, v) is data
    R_0b, r_0b = kinematics.relative_poses(model, p[7:])
    v_b, w_b = kinematics.body_velocities(model, p, v)
    np.testing.assert_allclose(data.R_0b, R_0b, atol=1e-13)
    np.testing.assert_allclose(data.r_0b, r_0b, atol=1e-13)
    np.testing.assert_allclose(data.v_b, v_b, atol=1e-12)
    np.testing.assert_allclose(data.omega_b, w_b, atol=1e-12)
    np.testing.assert_array_equal(data.twist, np.hstack([data.v_b, data.omega_b]))
    for b in range(1, model.tree.nb):  # R_0b = R_0a R_ab down the tree
        a = model.tree.parent[b]
        np.testing.assert_allclose(data.R_0b[b], data.R_0b[a] @ data.R_ab[b], atol=1e-13)
    assert np.shares_memory(data.r_0b, data.work)


def test_data_refuses_a_foreign_workspace_and_bad_shapes():
    from ornithopter.dynamics import algorithms as alg
    from ornithopter.errors import InputError

    small, big = Model(random_vehicle(5, 2)), Model(random_vehicle(6, 4))
    p = np.r_[0, 0, 0, 1, 0, 0, 0, np.zeros(big.n)]
    with pytest.raises(InputError, match=r"data.nb = 2: must match the model's 4 bodies"):
        alg.crba(big, small.create_data(), p)
    with pytest.raises(InputError, match=r"p = \(3,\): must have shape \(10,\)"):
        alg.crba(big, big.create_data(), p[:3])
    with pytest.raises(InputError, match="data = 'ndarray': must be a Data"):
        alg.crba(big, np.zeros((5, 27)), p)


def test_create_data_needs_the_numeric_engine():
    from ornithopter.errors import InputError

    class Symbolic:  # what create_data reads of a symbolic model: no packed tree
        packed = None
        engine_name = "symbolic"

    with pytest.raises(InputError, match="engine = 'symbolic': create_data needs the numeric engine"):
        Model.create_data(Symbolic())


# ---------------------------------------------------------------------------
# Model.with_vehicle: a changed vehicle of the same tree reuses the packed structure


def _replace_body(vehicle, index, **changes):
    import dataclasses

    body = dataclasses.replace(vehicle.bodies[index], **changes)
    return dataclasses.replace(vehicle, bodies=vehicle.bodies[:index] + (body,) + vehicle.bodies[index + 1:])


def _same_dynamics(a, b, seed=43):
    rng = np.random.default_rng(seed)
    for _ in range(3):
        p, v = random_state(a, rng)
        tau = rng.normal(size=a.nv)
        np.testing.assert_array_equal(a.mass_matrix(p), b.mass_matrix(p))
        np.testing.assert_array_equal(a.nonlinear_effects(p, v), b.nonlinear_effects(p, v))
        np.testing.assert_array_equal(a.inverse_dynamics(p, v, tau), b.inverse_dynamics(p, v, tau))
        np.testing.assert_array_equal(a.forward_dynamics(p, v, tau), b.forward_dynamics(p, v, tau))
    for x, y in zip(a.packed, b.packed):
        np.testing.assert_array_equal(x, y)
    for f in ("R0", "origin", "axis", "mass", "com", "inertia"):
        np.testing.assert_array_equal(getattr(a.tree, f), getattr(b.tree, f))


def test_with_vehicle_new_inertial_parameters_equal_a_fresh_model():
    import dataclasses

    base = Model(slow_hawk())
    b = base.vehicle.bodies[2]
    changed = _replace_body(base.vehicle, 2, mass=1.3 * b.mass, com=(0.01, 0.2, -0.003),
                            inertia=tuple(tuple(1.1 * x for x in row) for row in b.inertia))
    new = base.with_vehicle(changed)
    _same_dynamics(new, Model(changed))
    assert new.vehicle is changed and new.engine is not base.engine
    assert new.packed.parent is base.packed.parent and new.packed.geom is base.packed.geom
    assert new.packed.inertia is not base.packed.inertia
    np.testing.assert_array_equal(new.packed.inertia[[0, 1, 3, 4]], base.packed.inertia[[0, 1, 3, 4]])
    p = np.r_[0, 0, 0, 1, 0, 0, 0, 0.3 * np.ones(base.n)]
    assert not np.allclose(new.mass_matrix(p), base.mass_matrix(p))  # the change is seen
    # a joint placement changes geom only
    jt = changed.bodies[4].joint
    moved = _replace_body(changed, 4, joint=dataclasses.replace(jt, origin=(jt.origin[0] - 0.05, 0.0, 0.01),
                                                                rpy=(0.0, 0.1, 0.0)))
    newer = new.with_vehicle(moved)
    _same_dynamics(newer, Model(moved))
    assert newer.packed.inertia is new.packed.inertia and newer.packed.geom is not new.packed.geom
    assert newer.tree.mass is new.tree.mass


def test_with_vehicle_of_equal_bodies_shares_the_engine_and_keeps_gravity():
    import dataclasses

    base = Model(slow_hawk(), gravity=3.7)
    renamed = dataclasses.replace(base.vehicle, description="same tree, other text", surfaces=())
    new = base.with_vehicle(renamed)
    assert new.vehicle is renamed and new.engine is base.engine and new.tree is base.tree
    assert new.gravity == 3.7 and base.with_vehicle(base.vehicle) is base


def test_with_vehicle_of_a_random_tree_matches_a_fresh_model():
    veh = random_vehicle(7, 5)
    changed = _replace_body(veh, 3, mass=2.0 * veh.bodies[3].mass)
    _same_dynamics(Model(veh).with_vehicle(changed), Model(changed))


def test_with_vehicle_refuses_another_topology():
    from ornithopter.errors import InputError

    base = Model(slow_hawk())
    other = random_vehicle(1, 5)  # five bodies, another tree
    assert other.parent_indices != base.vehicle.parent_indices and len(other.bodies) == len(base.vehicle.bodies)
    with pytest.raises(InputError, match=r"vehicle = \[-1, 0, 0, 1, 3\]: with_vehicle needs the same tree topology "
                                         r"\(parent indices \[-1, 0, 0, 0, 3\]\); a different tree needs Model"):
        base.with_vehicle(other)
    with pytest.raises(InputError, match="same tree topology"):
        base.with_vehicle(random_vehicle(5, 2))
    with pytest.raises(TypeError, match="must be a Vehicle"):
        base.with_vehicle(base.tree)


@pytest.mark.parametrize("seed, nb", [(0, 5), (1, 5), (7, 5), (3, 9), (11, 12)])
def test_tree_solve_agrees_with_a_dense_solve(seed, nb):
    """The sparse LTDL solve of the mass matrix (leaves first, then the root's 6 x 6 block) solves M x = b."""
    from ornithopter.dynamics.recursive import cholesky_solve, crba, tree_solve

    model = Model(random_vehicle(seed, nb)) if nb != 5 or seed else Model(slow_hawk())
    pk = model.packed
    rng = np.random.default_rng(seed)
    nv = 5 + pk.parent.size
    for _ in range(5):
        M = crba(pk.parent, pk.geom, pk.inertia, rng.uniform(-1.5, 1.5, pk.parent.size - 1))
        b = rng.normal(size=nv)
        x = b.copy()
        H = M.copy()
        H[np.triu_indices(nv, 1)] = np.nan  # only the lower triangle may be read
        tree_solve(pk.parent, H, x, nv)
        xd = b.copy()
        cholesky_solve(M.copy(), xd, nv)
        np.testing.assert_allclose(M @ x, b, rtol=0, atol=1e-12 * np.abs(b).max() * np.linalg.cond(M) ** 0.5)
        np.testing.assert_allclose(x, xd, rtol=1e-11, atol=1e-12 * np.abs(xd).max())
        np.testing.assert_allclose(x, np.linalg.solve(M, b), rtol=1e-11, atol=1e-12 * np.abs(xd).max())


def test_ldlt_solve6_solves_the_base_block():
    """The unrolled 6 x 6 L D Lᵀ solve on scalars agrees with the array Cholesky solve, reading the lower triangle."""
    from ornithopter.dynamics.recursive import cholesky_solve, ldlt_solve6

    rng = np.random.default_rng(4)
    for scale in (1.0, 1e-3, 1e3):
        for _ in range(20):
            A = rng.normal(size=(8, 8))
            D = np.diag(np.r_[np.ones(3), np.full(5, scale)])  # a mass's rows beside an inertia's
            M = D @ (A @ A.T + np.eye(8)) @ D
            b = rng.normal(size=6)
            ref = b.copy()
            cholesky_solve(M[:6, :6].copy(), ref, 6)
            L = M.copy()
            L[np.triu_indices(8, 1)] = np.nan
            x = np.array(ldlt_solve6(L, *b))
            np.testing.assert_allclose(M[:6, :6] @ x, b, rtol=0, atol=1e-13 * np.abs(M).max() * np.abs(x).max())
            np.testing.assert_allclose(x, ref, rtol=1e-10 * np.linalg.cond(M[:6, :6]) ** 0.5, atol=0)
