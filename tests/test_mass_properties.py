"""Mass properties against a brute-force point-mass model, the parallel-axis theorem and textbook cases."""

from __future__ import annotations

import numpy as np
import pytest

from ornithopter.kinematics import relative_poses
from ornithopter.mass_properties import MassProperties, mass_properties, stroke_sweep
from ornithopter.vehicle import Body, InputError, RevoluteJoint, Stroke, Vehicle, slow_hawk
from ornithopter.vehicle.random import random_vehicle


def point_cloud(vehicle, theta):
    """Every body as six point masses on its principal axes with the same mass, CoM and inertia.

    Points at c ± a_k e_k, each of mass m/6, give inertia about c with principal moments
    I_1 = (m/3)(a_2² + a_3²) etc., so a_1² = 3 (I_2 + I_3 − I_1) / (2 m) (non-negative by the
    triangle inequality). Returns masses (6 nb,) and positions in K_0 (6 nb, 3).
    """
    R, r = relative_poses(vehicle, theta)
    masses, points = [], []
    for b, body in enumerate(vehicle.bodies):
        I = np.array(body.inertia)
        moments, axes = np.linalg.eigh(I)
        s = moments.sum()
        a = np.sqrt(np.maximum(3.0 * (s - 2.0 * moments) / (2.0 * body.mass), 0.0))
        c = np.array(body.com)
        for k in range(3):
            for sign in (1.0, -1.0):
                local = c + sign * a[k] * axes[:, k]
                points.append(r[b] + R[b] @ local)
                masses.append(body.mass / 6.0)
    return np.array(masses), np.array(points)


def brute_force(vehicle, theta, about="com"):
    m, x = point_cloud(vehicle, theta)
    M = m.sum()
    c = (m[:, None] * x).sum(0) / M
    d = x - (c if about == "com" else 0.0)
    I = np.zeros((3, 3))
    for mi, di in zip(m, d):
        I += mi * (di @ di * np.eye(3) - np.outer(di, di))
    return M, c, I


def test_point_cloud_reproduces_each_body():
    """The oracle itself: one body alone, at its own frame, gives back its mass, CoM and inertia."""
    for body in random_vehicle(4, n_bodies=4).bodies:
        v = Vehicle(name="one", bodies=(Body(name="b", mass=body.mass, com=body.com, inertia=body.inertia),))
        M, c, I = brute_force(v, np.zeros(0))
        assert M == pytest.approx(body.mass)
        np.testing.assert_allclose(c, body.com, atol=1e-15)
        np.testing.assert_allclose(I, body.inertia, atol=1e-15)


CASES = [("slow_hawk", slow_hawk(), np.array(t)) for t in
         ([0.0, 0.0, 0.0, 0.0], [0.6, 0.6, -0.35, 0.0], [-0.3, 0.5, 0.2, -0.4])]
for seed in (1, 8, 21):
    v = random_vehicle(seed, n_bodies=7)
    CASES.append((f"random{seed}", v, np.random.default_rng(seed).uniform(-2, 2, v.n_joints)))


@pytest.mark.parametrize("about", ["com", "origin"])
@pytest.mark.parametrize("name,vehicle,theta", CASES, ids=[f"{c[0]}-{i}" for i, c in enumerate(CASES)])
def test_against_brute_force(name, vehicle, theta, about):
    mp = mass_properties(vehicle, theta, about=about)
    M, c, I = brute_force(vehicle, theta, about=about)
    assert mp.mass == pytest.approx(M, rel=1e-14)
    np.testing.assert_allclose(mp.com, c, atol=1e-14)
    np.testing.assert_allclose(mp.inertia, I, rtol=1e-12, atol=1e-14 * np.abs(I).max())


@pytest.mark.parametrize("name,vehicle,theta", CASES, ids=[f"{c[0]}-{i}" for i, c in enumerate(CASES)])
def test_parallel_axis_theorem(name, vehicle, theta):
    cg = mass_properties(vehicle, theta)
    o = mass_properties(vehicle, theta, about="origin")
    c = cg.com
    np.testing.assert_allclose(o.inertia, cg.inertia + cg.mass * (c @ c * np.eye(3) - np.outer(c, c)),
                               rtol=1e-12, atol=1e-15)
    # the CG is the point of least polar moment: any other point has a larger trace
    assert np.trace(o.inertia) >= np.trace(cg.inertia)


def test_composite_mass_and_result_unpacks():
    v = random_vehicle(30, n_bodies=5)
    for th in np.random.default_rng(0).normal(size=(3, v.n_joints)):
        mp = mass_properties(v, th)
        assert isinstance(mp, MassProperties)
        M, c, I = mp
        assert M == pytest.approx(sum(b.mass for b in v.bodies), rel=1e-15)
        np.testing.assert_allclose(I, I.T, atol=0)
        assert np.linalg.eigvalsh(I).min() > 0


def test_dumbbell_textbook():
    """Two equal point-like masses m a distance L apart: I = m L² / 2 about the perpendicular axes
    through the CG, ~0 about the line joining them; the CG lies half way."""
    m, L, tiny = 0.3, 0.8, 1e-12
    It = ((tiny, 0, 0), (0, tiny, 0), (0, 0, tiny))
    a = Body(name="a", mass=m, com=(0.0, 0.0, 0.0), inertia=It)
    b = Body(name="b", mass=m, com=(0.0, 0.0, 0.0), inertia=It, parent="a",
             joint=RevoluteJoint(name="q", axis=(0.0, 0.0, 1.0), origin=(L, 0.0, 0.0)))
    v = Vehicle(name="dumbbell", bodies=(a, b))
    mp = mass_properties(v, [1.234])  # the joint turns b about its own position: nothing moves
    np.testing.assert_allclose(mp.com, [L / 2, 0, 0], atol=1e-15)
    np.testing.assert_allclose(np.diag(mp.inertia), [2 * tiny, m * L**2 / 2 + 2 * tiny, m * L**2 / 2 + 2 * tiny],
                               rtol=1e-12)
    o = mass_properties(v, [0.0], about="origin")
    assert o.inertia[1, 1] == pytest.approx(m * L**2 + 2 * tiny, rel=1e-12)


def test_swinging_arm_textbook():
    """A point-like mass m on a rigid arm of length l about a hinge at the root origin, angle φ
    about x: its position is (0, l cos φ, l sin φ); check CoM and inertia in closed form."""
    M0, m, l, tiny = 1.0, 0.25, 0.5, 1e-12
    I0 = ((0.01, 0, 0), (0, 0.02, 0), (0, 0, 0.025))
    root = Body(name="root", mass=M0, com=(0.0, 0.0, 0.0), inertia=I0)
    arm = Body(name="arm", mass=m, com=(0.0, l, 0.0), inertia=((tiny, 0, 0), (0, tiny, 0), (0, 0, tiny)),
               parent="root", joint=RevoluteJoint(name="phi", axis=(1.0, 0.0, 0.0), origin=(0.0, 0.0, 0.0)))
    v = Vehicle(name="arm", bodies=(root, arm))
    mu = M0 * m / (M0 + m)
    for phi in (0.0, 0.4, -1.1):
        mp = mass_properties(v, [phi])
        y, z = l * np.cos(phi), l * np.sin(phi)
        np.testing.assert_allclose(mp.com, [0.0, m * y / (M0 + m), m * z / (M0 + m)], atol=1e-15)
        expected = np.array(I0) + mu * np.array([[y * y + z * z, 0, 0], [0, z * z, -y * z], [0, -y * z, y * y]])
        np.testing.assert_allclose(mp.inertia, expected, atol=1e-11)


def test_invariance_axisymmetric_body_spinning_on_its_axis():
    """Turning a body whose CoM is on its joint axis and whose inertia is axisymmetric about that axis
    changes nothing; a wrong frame transformation of the inertia would."""
    v = random_vehicle(12, n_bodies=4)
    axis = np.array([1.0, 2.0, -0.5]) / np.linalg.norm([1.0, 2.0, -0.5])
    # inertia diag(1, 3, 3) e-3 in a basis whose first vector is the axis
    basis = np.linalg.qr(np.column_stack([axis, [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]))[0]
    I_sym = basis @ np.diag([1e-3, 3e-3, 3e-3]) @ basis.T
    I_sym = 0.5 * (I_sym + I_sym.T)
    last = v.bodies[-1]
    spinner = Body(name=last.name, mass=last.mass, com=tuple(0.07 * axis), inertia=I_sym.tolist(),
                   parent=last.parent, joint=RevoluteJoint(name=last.joint.name, axis=tuple(axis),
                                                           origin=last.joint.origin, rpy=last.joint.rpy))
    v2 = Vehicle(name="spin", bodies=v.bodies[:-1] + (spinner,))
    th = np.random.default_rng(1).normal(size=v2.n_joints)
    ref = mass_properties(v2, th)
    for angle in (0.3, 1.7, -2.5):
        th2 = th.copy()
        th2[-1] = angle
        mp = mass_properties(v2, th2)
        np.testing.assert_allclose(mp.com, ref.com, atol=1e-15)
        np.testing.assert_allclose(mp.inertia, ref.inertia, atol=1e-15)


def test_slow_hawk_symmetry():
    """Equal wing angles keep the vehicle mirror-symmetric: CoM on the centreline, Ixy = Iyz = 0."""
    v = slow_hawk()
    for a in (-0.3, 0.2, 0.9):
        mp = mass_properties(v, [a, a, 0.0, 0.0])
        assert abs(mp.com[1]) < 1e-15
        assert abs(mp.inertia[0, 1]) < 1e-15 and abs(mp.inertia[1, 2]) < 1e-15
        assert mp.inertia[0, 2] != 0.0  # the tail and wings are not in one plane: Ixz survives


def test_about_must_be_known():
    with pytest.raises(ValueError):
        mass_properties(slow_hawk(), np.zeros(4), about="tip")


# -------------------------------------------------------------------- stroke
def test_stroke_sweep_arrays_and_summary():
    v = slow_hawk()
    s = stroke_sweep(v, points=41)
    st = v.stroke
    assert s.angle.shape == (41,) and s.theta.shape == (41, 4)
    assert s.angle[0] == pytest.approx(st.bias - st.amplitude) and s.angle[-1] == pytest.approx(st.bias + st.amplitude)
    np.testing.assert_array_equal(s.theta[:, 0], s.angle)
    np.testing.assert_array_equal(s.theta[:, 1], s.angle)
    assert not s.theta[:, 2:].any()
    for k, th in enumerate(s.theta[::10]):
        mp = mass_properties(v, th)
        np.testing.assert_allclose(s.com[10 * k], mp.com)
        np.testing.assert_allclose(s.inertia[10 * k], mp.inertia)
    z = s.com[:, 2]
    assert s.cg_shift_m == pytest.approx(z.max() - z.min())
    Iyy = s.inertia[:, 1, 1]
    assert s.moi_change_percent["Iyy"] == pytest.approx((Iyy.max() - Iyy.min()) / Iyy.min() * 100)
    summ = s.summary()
    assert summ["total_mass_kg"] == pytest.approx(v.total_mass)
    assert summ["stroke"]["joints"] == ["theta11", "theta12"]
    assert "vehicle centre of mass" in summ["reading"]
    df = s.to_pandas()
    assert len(df) == 41 and {"cg_x_m", "cg_z_m", "Ixx_kg_m2", "Iyy_kg_m2", "Izz_kg_m2"} <= set(df.columns)


def test_stroke_cg_travel_closed_form():
    """With the wings rotating about x_0, the CG moves only in y-z; with equal wings, along z by
    (2 m_w / m) ρ (sin θ_max − sin θ_min) for a wing CoM at distance ρ from the hinge line in y."""
    v = slow_hawk()
    s = stroke_sweep(v, points=201)
    w = v.body("right_wing")
    rho = w.com[1]
    M = v.total_mass
    lo, hi = v.stroke.bias - v.stroke.amplitude, v.stroke.bias + v.stroke.amplitude
    assert s.cg_shift_x_m == pytest.approx(0.0, abs=1e-15)
    assert s.cg_shift_m == pytest.approx(2 * w.mass / M * rho * (np.sin(hi) - np.sin(lo)), rel=1e-12)


def test_stroke_overrides_and_other_angles():
    v = slow_hawk()
    s = stroke_sweep(v, points=5, amplitude=0.2, bias=0.0, other_angles={"theta13": -0.3491})
    np.testing.assert_allclose(s.angle, np.linspace(-0.2, 0.2, 5))
    np.testing.assert_allclose(s.theta[:, 2], -0.3491)
    s1 = stroke_sweep(v, points=5, joints=["theta11"], amplitude=0.2, bias=0.0)
    assert not s1.theta[:, 1].any()
    assert abs(s1.com[:, 1]).max() > 0  # one wing only: the CG leaves the centreline


def test_stroke_errors():
    v = slow_hawk()
    with pytest.raises(InputError, match="points"):
        stroke_sweep(v, points=1)
    with pytest.raises(InputError, match="theta99"):
        stroke_sweep(v, joints=["theta99"])
    with pytest.raises(InputError, match="theta77"):
        stroke_sweep(v, other_angles={"theta77": 0.1})
    nostroke = random_vehicle(0, n_bodies=3)
    with pytest.raises(InputError, match="stroke"):
        stroke_sweep(nostroke)
    s = stroke_sweep(nostroke, joints=["q1"], amplitude=0.5)
    assert s.angle.size == 181


def test_stroke_from_vehicle_with_stroke():
    v = random_vehicle(6, n_bodies=4)
    v = Vehicle(name="r", bodies=v.bodies, stroke=Stroke(joints=("q1", "q2"), amplitude=0.4, bias=-0.1))
    s = stroke_sweep(v, points=9)
    np.testing.assert_allclose(s.angle, np.linspace(-0.5, 0.3, 9))
    M, c, I = brute_force(v, s.theta[3])
    np.testing.assert_allclose(s.inertia[3], I, rtol=1e-12)
