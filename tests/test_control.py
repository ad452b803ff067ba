"""Joint references and control laws: derivatives, stroke, compiled kernels, exact law identities."""

from __future__ import annotations

import numpy as np
import pytest

from ornithopter.control import (
    CONTROLLERS,
    ComputedTorque,
    JointReference,
    PartialFeedbackLinearization,
    PrescribedMotion,
    flapping_reference,
    make_controller,
)
from ornithopter.dynamics import Model
from ornithopter.dynamics.kinematic_equation import position_derivative_stabilized
from ornithopter.rotations import quat_from_euler
from ornithopter.vehicle import slow_hawk
from ornithopter.errors import InputError


def _central(f, t, h):
    return (f(t + h) - f(t - h)) / (2.0 * h)


def _user_reference():
    """Sinusoids on three joints plus a user polynomial-times-exponential term on joints 1 and 3."""

    def poly(t):  # 0.1 t^3 e^{-t}
        e = np.exp(-t)
        return (0.1 * t**3 * e, 0.1 * (3 * t**2 - t**3) * e, 0.1 * (6 * t - 6 * t**2 + t**3) * e)

    def chirp(t):  # 0.2 sin(t^2)
        return (0.2 * np.sin(t * t), 0.4 * t * np.cos(t * t), 0.4 * np.cos(t * t) - 0.8 * t * t * np.sin(t * t))

    return JointReference(amplitude=[0.5, 0.0, 0.2, 0.3], frequency=[4.7, 0.0, 2.0, 3.1], bias=[0.1, -0.3, 0.0, 0.2],
                          phase=[0.0, 0.0, 1.0, -0.4], functions={1: poly, 3: chirp})


# ---------------------------------------------------------------- references


@pytest.mark.parametrize("t", [0.0, 0.0371, 0.4, 1.23])
def test_reference_derivatives_match_finite_differences(t):
    ref = _user_reference()
    h = 1e-5
    th, thd, thdd = ref(t)
    fd1 = _central(lambda s: ref(s)[0], t, h)
    fd2 = _central(lambda s: ref(s)[1], t, h)
    np.testing.assert_allclose(thd, fd1, rtol=1e-7, atol=1e-8)
    np.testing.assert_allclose(thdd, fd2, rtol=1e-7, atol=1e-7)
    # the user terms really contribute (joint 1 has no sinusoid, only the user function)
    if t > 0:
        assert th[1] != -0.3 and abs(thdd[1]) > 1e-3


def test_reference_closed_form_points_and_period():
    f, A, b = 4.7, 0.6, 0.3
    ref = JointReference([A, 0.0], [f, 0.0], [b, -0.35], [0.0, 0.0])
    th, thd, thdd = ref(0.0)
    np.testing.assert_allclose(th, [b, -0.35], atol=1e-15)
    np.testing.assert_allclose(thd, [2 * np.pi * f * A, 0.0], rtol=1e-14)
    th, thd, thdd = ref(0.25 / f)  # top of the stroke
    np.testing.assert_allclose(th[0], b + A, rtol=1e-14)
    np.testing.assert_allclose(thdd[0], -(2 * np.pi * f) ** 2 * A, rtol=1e-12)
    assert abs(thd[0]) < 1e-12
    assert ref.period() == pytest.approx(1.0 / f, rel=1e-15)
    for t in (0.013, 0.31):
        for a, c in zip(ref(t), ref(t + ref.period())):
            np.testing.assert_allclose(a, c, atol=1e-12)
    assert JointReference.constant([0.1, 0.2]).period() is None
    assert JointReference([0.1, 0.2], [1.0, 2.0], [0, 0], [0, 0]).period() is None


def test_reference_constant_holds():
    ref = JointReference.constant([0.1, -0.2, 0.3])
    for t in (0.0, 0.7, 12.0):
        th, thd, thdd = ref(t)
        np.testing.assert_array_equal(th, [0.1, -0.2, 0.3])
        np.testing.assert_array_equal(thd, 0.0)
        np.testing.assert_array_equal(thdd, 0.0)


@pytest.mark.parametrize(
    "kwargs",
    [
        dict(amplitude=[1.0, 2.0], frequency=[1.0], bias=[0.0, 0.0], phase=[0.0, 0.0]),
        dict(amplitude=[np.nan, 2.0], frequency=[1.0, 1.0], bias=[0.0, 0.0], phase=[0.0, 0.0]),
        dict(amplitude=[1.0, 2.0], frequency=[1.0, np.inf], bias=[0.0, 0.0], phase=[0.0, 0.0]),
        dict(amplitude=[1.0, 2.0], frequency=[1.0, 1.0], bias=[0.0, 0.0], phase=[0.0, 0.0],
             functions={2: lambda t: (0.0, 0.0, 0.0)}),
        dict(amplitude=[1.0, 2.0], frequency=[1.0, 1.0], bias=[0.0, 0.0], phase=[0.0, 0.0], functions={0: 3.0}),
    ],
)
def test_reference_rejects_bad_arrays(kwargs):
    with pytest.raises(ValueError):
        JointReference(**kwargs)


def test_compiled_reference_kernel_equals_python():
    rng = np.random.default_rng(7)
    for _ in range(5):
        n = int(rng.integers(1, 7))
        amp, freq = rng.uniform(0, 1, n), rng.uniform(0.1, 10, n)
        bias, phase = rng.uniform(-1, 1, n), rng.uniform(-np.pi, np.pi, n)
        ref = JointReference(amp, freq, bias, phase)
        for t in rng.uniform(-2, 5, 4):
            py = ref(float(t))
            ck = ref.compiled_kernel()
            nb = np.empty((3, n))
            ck.kernel(float(t), ck.params.copy(), nb)
            for a, b in zip(py, nb):
                np.testing.assert_allclose(a, b, rtol=1e-14, atol=1e-14)


def test_flapping_reference_uses_vehicle_stroke_and_holds():
    veh = slow_hawk()
    st = veh.stroke
    ref = flapping_reference(veh, hold={"theta13": -0.3491})
    iw = [veh.joint_index(j) for j in st.joints]
    i13, i23 = veh.joint_index("theta13"), veh.joint_index("theta23")
    w = 2 * np.pi * st.frequency
    for t in np.linspace(0.0, 0.3, 7):
        th, thd, thdd = ref(t)
        np.testing.assert_allclose(th[iw], st.bias + st.amplitude * np.sin(w * t), rtol=1e-14, atol=1e-15)
        np.testing.assert_allclose(thd[iw], st.amplitude * w * np.cos(w * t), rtol=1e-14, atol=1e-13)
        assert th[i13] == -0.3491 and thd[i13] == 0.0 and thdd[i13] == 0.0
        assert th[i23] == 0.0 and thd[i23] == 0.0
    assert ref.period() == pytest.approx(1.0 / st.frequency)
    assert ref.joint_names == veh.joint_names
    # overrides
    ref2 = flapping_reference(veh, frequency=2.0, amplitude=0.1, bias=-0.05, phase=0.5)
    th, _, _ = ref2(0.0)
    np.testing.assert_allclose(th[iw], -0.05 + 0.1 * np.sin(0.5), rtol=1e-14)
    assert ref2.period() == pytest.approx(0.5)


@pytest.mark.parametrize("hold, words", [({"theta99": 0.1}, "unknown joint"),
                                         ({"theta11": 0.1}, "flapping joint")])
def test_flapping_reference_rejects_bad_holds(hold, words):
    with pytest.raises(InputError) as info:
        flapping_reference(slow_hawk(), hold=hold)
    msg = str(info.value)
    assert words in msg
    assert list(hold)[0] in msg


# ---------------------------------------------------------------- control laws


def _random_problem(rng, source):
    n = 4
    nv = 6 + n
    if source == "random":
        A = rng.normal(size=(nv, nv))
        M = A @ A.T + 0.5 * np.eye(nv)
    else:  # the Slow Hawk's mass matrix at a random joint configuration
        model = Model(slow_hawk())
        p = np.concatenate([[0, 0, -10], quat_from_euler(0.3, 0.2, -0.1), rng.uniform(-0.6, 0.6, n)])
        M = model.mass_matrix(p)
    h = rng.normal(size=nv) * np.r_[np.full(6, 3.0), np.full(n, 0.5)]
    theta, theta_dot = rng.uniform(-0.5, 0.5, n), rng.uniform(-5, 5, n)
    ref = (theta + rng.normal(scale=1e-3, size=n), theta_dot + rng.normal(scale=1e-2, size=n), rng.normal(size=n) * 50)
    return M, h, theta, theta_dot, ref


LAWS = [ComputedTorque(), ComputedTorque(kp=[1e4, 2e4, 3e4, 4e4], kd=[10.0, 20.0, 30.0, 40.0]),
        PartialFeedbackLinearization(), PartialFeedbackLinearization(kp=[5.0, 6.0, 7.0, 8.0], kd=3.0),
        PrescribedMotion()]


@pytest.mark.parametrize("source", ["random", "slow_hawk"])
@pytest.mark.parametrize("law", LAWS, ids=lambda x: type(x).__name__)
def test_law_satisfies_equations_of_motion_with_unactuated_base(law, source):
    rng = np.random.default_rng(11)
    for _ in range(5):
        M, h, theta, theta_dot, ref = _random_problem(rng, source)
        tau, vdot = law.solve(M, h, theta, theta_dot, ref)
        assert tau.shape == vdot.shape == h.shape
        np.testing.assert_array_equal(tau[:6], 0.0)
        scale = np.abs(M).max() * np.abs(vdot).max() + np.abs(h).max()
        np.testing.assert_allclose(M @ vdot + h, tau, atol=1e-12 * scale)
        n = theta.size
        if isinstance(law, PrescribedMotion):
            a = ref[2]
        else:
            kp, kd = law.gains(n)
            a = ref[2] + kd * (ref[1] - theta_dot) + kp * (ref[0] - theta)
            np.testing.assert_allclose(law.commanded_acceleration(theta, theta_dot, ref), a, rtol=1e-15)
        if isinstance(law, (PartialFeedbackLinearization, PrescribedMotion)):
            # the joints accelerate exactly as commanded
            np.testing.assert_allclose(vdot[6:], a, rtol=1e-11, atol=1e-11 * np.abs(a).max())
            # independent solution of the base rows
            ab = np.linalg.solve(M[:6, :6], -(M[:6, 6:] @ a + h[:6]))
            np.testing.assert_allclose(vdot[:6], ab, rtol=1e-9, atol=1e-10 * np.abs(ab).max())
        else:
            # computed torque: tau_j = M_jj a + h_j, so the joints miss a by the base coupling
            np.testing.assert_allclose(tau[6:], M[6:, 6:] @ a + h[6:], rtol=1e-13, atol=1e-13 * scale)
            np.testing.assert_allclose(M[6:, 6:] @ (vdot[6:] - a), -M[6:, :6] @ vdot[:6], atol=1e-10 * scale)
            assert np.abs(vdot[6:] - a).max() > 1e-6 * np.abs(a).max()  # the coupling error is real


def test_per_joint_gains_act_per_joint():
    law = ComputedTorque(kp=[1.0, 2.0, 3.0, 4.0], kd=[10.0, 20.0, 30.0, 40.0])
    kp, kd = law.gains(4)
    np.testing.assert_array_equal(kp, [1, 2, 3, 4])
    np.testing.assert_array_equal(kd, [10, 20, 30, 40])
    # a unit position error on each joint alone gives a commanded acceleration equal to that joint's kp
    zero = np.zeros(4)
    for k in range(4):
        th_d = np.zeros(4)
        th_d[k] = 1.0
        a = law.commanded_acceleration(zero, zero, (th_d, zero, zero))
        expected = np.zeros(4)
        expected[k] = kp[k]
        np.testing.assert_array_equal(a, expected)
        a = law.commanded_acceleration(zero, -th_d, (zero, zero, zero))
        expected[k] = kd[k]
        np.testing.assert_array_equal(a, expected)
    scalar = ComputedTorque(kp=7.0, kd=3.0)
    np.testing.assert_array_equal(scalar.gains(3)[0], [7.0, 7.0, 7.0])
    with pytest.raises(ValueError, match="one per joint"):
        law.gains(3)


@pytest.mark.parametrize("cls", [ComputedTorque, PartialFeedbackLinearization])
@pytest.mark.parametrize("gains", [dict(kp=0.0), dict(kp=-1.0), dict(kd=np.nan), dict(kd=np.inf),
                                   dict(kp=[1.0, -2.0, 3.0, 4.0])])
def test_bad_gains_rejected(cls, gains):
    with pytest.raises(ValueError):
        cls(**gains)


def test_make_controller_by_name():
    assert set(CONTROLLERS) == {"computed_torque", "partial_feedback_linearization", "prescribed"}
    law = make_controller("computed_torque", kp=5.0, kd=2.0)
    assert isinstance(law, ComputedTorque) and law.kp == 5.0 and law.kd == 2.0
    assert isinstance(make_controller("partial_feedback_linearization"), PartialFeedbackLinearization)
    assert make_controller("prescribed").prescribed is True
    with pytest.raises(ValueError, match="unknown controller"):
        make_controller("pid")


def test_position_derivative_pulls_the_quaternion_back_to_unit_norm():
    """ṗ = J(p) v plus −λ(|η|² − 1)η: d|η|²/dt = −2λ(|η|² − 1)|η|², and r, θ rates as for a unit quaternion."""
    rng = np.random.default_rng(5)
    model = Model(slow_hawk())
    gain = 10.0
    for scale in (1.0, 1.1, 0.9):
        eta = quat_from_euler(0.3, -0.2, 0.5) * scale
        p = np.concatenate([[1.0, 2.0, -3.0], eta, rng.uniform(-0.5, 0.5, model.n)])
        v = rng.normal(size=model.nv)
        pdot = position_derivative_stabilized(p, v, gain)
        n2 = eta @ eta
        assert 2 * eta @ pdot[3:7] == pytest.approx(-2 * gain * (n2 - 1) * n2, abs=1e-12)
        unit = p.copy()
        unit[3:7] = eta / np.sqrt(n2)
        ref = model.position_derivative(unit, v)
        np.testing.assert_allclose(pdot[:3], ref[:3], rtol=1e-13, atol=1e-13)
        np.testing.assert_array_equal(pdot[7:], v[6:])
        if scale == 1.0:
            np.testing.assert_allclose(pdot, ref, rtol=1e-13, atol=1e-13)
