"""The simulation core: compiled backend against SciPy, fused user kernels against their Python
protocol path, a user's Python controller, batch flights, kernel validation, the DOP853 table."""

from __future__ import annotations

import math

import numba
import numpy as np
import pytest
from numba import njit

from ornithopter.control import PartialFeedbackLinearization
from ornithopter.protocols import FORCE_SIGNATURE, LAW_SIGNATURE, CompiledKernel, ControlLaw, ForceModel
from ornithopter.sim import Envelope, Simulator, simulate_many
from ornithopter.sim import _dop853 as _dop

# ---------------------------------------------------------------- user kernels used below


@njit(FORCE_SIGNATURE, cache=True)
def joint_damper_and_push(t, p, v, x, params, W, Q, xdot):
    """Joint dampers (params[0]), a body-x push on body 1 at a point (params[1:4]) and one decaying state."""
    n = p.size - 7
    for k in range(n):
        Q[6 + k] -= params[0] * v[6 + k]
    # force 0.05 N along body 1's own x axis, applied at point r_b of body 1, mapped to K_0 by R_01
    fb = 0.05
    R = W[1, 0:9]
    f0 = R[0] * fb
    f1 = R[3] * fb
    f2 = R[6] * fb
    # lever arm of the point in K_0: r_01 + R_01 r_b
    rx = W[1, 18] + R[0] * params[1] + R[1] * params[2] + R[2] * params[3]
    ry = W[1, 19] + R[3] * params[1] + R[4] * params[2] + R[5] * params[3]
    rz = W[1, 20] + R[6] * params[1] + R[7] * params[2] + R[8] * params[3]
    Q[0] += f0
    Q[1] += f1
    Q[2] += f2
    Q[3] += ry * f2 - rz * f1
    Q[4] += rz * f0 - rx * f2
    Q[5] += rx * f1 - ry * f0
    # the same point force on joint 0 (body 1's joint, axis params[4:7]): z · (r_b × f_b) in body 1's frame
    Q[6] += params[5] * params[3] * fb - params[6] * params[2] * fb
    xdot[0] = -params[7] * x[0]


class PythonDamperAndPush:
    """The same force model as :func:`joint_damper_and_push`, through the Python protocol only."""

    def __init__(self, model, params):
        self.model = model
        self.params = np.asarray(params, dtype=float)

    @property
    def n_states(self):
        return 1

    def initial_state(self, t, p, v):
        return np.array([1.0])

    def generalized_force(self, t, p, v, x=None):
        from ornithopter.kinematics import relative_poses

        par = self.params
        Q = np.zeros(self.model.nv)
        Q[6:] -= par[0] * v[6:]
        R_0b, r_0b = relative_poses(self.model.vehicle, p[7:])
        f = R_0b[1] @ np.array([0.05, 0.0, 0.0])
        r = r_0b[1] + R_0b[1] @ par[1:4]
        Q[0:3] += f
        Q[3:6] += np.cross(r, f)
        z = par[4:7]
        Q[6] += z @ np.cross(par[1:4], [0.05, 0.0, 0.0])
        return Q, np.array([-par[7] * x[0]])


class CompiledDamperAndPush(PythonDamperAndPush):
    """:class:`PythonDamperAndPush` that also offers its compiled kernel."""

    def compiled_kernel(self):
        return CompiledKernel(joint_damper_and_push, self.params)


class NumpyPFL:
    """A user's Python control law: collocated partial feedback linearization written with NumPy."""

    prescribed = False

    def __init__(self, kp=1e2, kd=2e1):
        self.kp, self.kd = kp, kd

    def torque(self, t, p, v, ref, M, h):
        a = ref[2] + self.kd * (ref[1] - v[6:]) + self.kp * (ref[0] - p[7:])
        ab = -np.linalg.solve(M[:6, :6], M[:6, 6:] @ a + h[:6])
        tau = np.zeros(v.size)
        tau[6:] = M[6:, :6] @ ab + M[6:, 6:] @ a + h[6:]
        return tau


# ---------------------------------------------------------------- fixtures


@pytest.fixture(scope="module")
def paper_sim(paper_setup):
    return paper_setup.simulator()


@pytest.fixture(scope="module")
def paper_y0(paper_sim, paper_trim):
    return paper_sim.initial_state(paper_trim.p0, paper_trim.v0)


def _push_params(model):
    axis = model.tree.axis[1]
    return [0.02, 0.05, 0.1, -0.02, *axis, 3.0]


# ---------------------------------------------------------------- compiled backend vs SciPy


def test_paper_setup_runs_compiled_by_default(paper_sim):
    assert paper_sim.compiled and paper_sim.why_not_compiled is None


@pytest.mark.parametrize("rtol", [1e-9, 1e-6])
def test_compiled_backend_agrees_with_scipy_to_the_tolerance(paper_sim, paper_y0, rtol):
    """Same method, same tolerance: the trajectories agree to the tolerance over a second of flight."""
    runs = [paper_sim.run(paper_y0, (0.0, 1.0), output_dt=0.01, rtol=rtol, atol=rtol / 10, record=False,
                          backend=b) for b in ("compiled", "scipy")]
    fast, ref = runs
    assert fast.completed and ref.completed
    np.testing.assert_array_equal(fast.t, ref.t)
    scale = np.abs(ref.v).max()
    err = max(np.abs(fast.p - ref.p).max(), np.abs(fast.v - ref.v).max() / scale)
    assert err < 200 * rtol
    # both take the same steps: evaluation counts within a few steps of each other
    assert abs(fast.nfev - ref.nfev) <= 0.05 * ref.nfev


def test_compiled_backend_converges_to_the_tight_solution(paper_sim, paper_y0):
    """Loosening the tolerance moves the compiled solution away from the tight one by about the tolerance."""
    tight = paper_sim.run(paper_y0, (0.0, 0.5), output_dt=0.01, rtol=1e-12, atol=1e-13, record=False)
    errs = []
    for rtol in (1e-6, 1e-8, 1e-10):
        r = paper_sim.run(paper_y0, (0.0, 0.5), output_dt=0.01, rtol=rtol, atol=rtol / 10, record=False)
        errs.append(np.abs(r.p[:, :3] - tight.p[:, :3]).max())
    assert errs[0] > errs[1] > errs[2]
    assert errs[2] < 1e-8


def test_output_grid_does_not_change_the_solution(paper_sim, paper_y0):
    """Sampling the dense output on another grid leaves the steps alone: common instants agree to rounding."""
    a = paper_sim.run(paper_y0, (0.0, 0.3), output_dt=0.001, record=False)
    b = paper_sim.run(paper_y0, (0.0, 0.3), output_dt=0.05, record=False)
    idx = np.abs(a.t[:, None] - b.t[None, :]).argmin(axis=0)
    np.testing.assert_allclose(a.t[idx], b.t, atol=1e-12)
    np.testing.assert_allclose(a.p[idx], b.p, rtol=0, atol=1e-12)


@pytest.mark.parametrize("status", ["left_envelope_pitch", "left_envelope_speed"])
def test_events_stop_both_backends_at_the_same_instant(paper_sim, paper_y0, status):
    free = paper_sim.run(paper_y0, (0.0, 0.5), output_dt=0.001, envelope=None, record=False)
    if status == "left_envelope_pitch":
        pitch = np.abs(free.euler[:, 1])
        envelope = Envelope(max_pitch=0.5 * (pitch.min() + pitch.max()))
    else:
        speed = np.linalg.norm(free.v[:, :3], axis=1)
        envelope = Envelope(max_speed=0.5 * (speed[0] + speed.max()))
    runs = [paper_sim.run(paper_y0, (0.0, 0.5), output_dt=0.01, envelope=envelope, record=False, backend=b)
            for b in ("compiled", "scipy")]
    fast, ref = runs
    assert fast.status == ref.status == status
    assert fast.t[-1] < 0.5
    assert abs(fast.t[-1] - ref.t[-1]) < 1e-8
    assert status.replace("_", " ") in fast.reason


def test_ground_contact_event(paper_sim, paper_trim):
    p0 = paper_trim.p0.copy()
    p0[2] = -0.02  # 2 cm above the ground, sinking
    v0 = paper_trim.v0.copy()
    v0[2] += 1.0
    y0 = paper_sim.initial_state(p0, v0)
    res = paper_sim.run(y0, (0.0, 1.0), output_dt=0.01, record=False)
    assert res.status == "ground_contact"
    assert abs(res.p[-1, 2]) < 1e-9  # stopped on the ground, located on the dense output


def test_start_outside_the_envelope_integrates_nothing(paper_sim, paper_y0):
    res = paper_sim.run(paper_y0, (0.0, 1.0), envelope=Envelope(min_altitude=1e4), record=False)
    assert res.status == "ground_contact" and res.t.size == 1 and "at the start" in res.reason


@pytest.mark.filterwarnings("ignore:invalid value:RuntimeWarning")
def test_non_finite_state_stops_the_compiled_run(paper_sim, paper_y0):
    y = paper_y0.copy()
    y[paper_sim.nq] = np.inf
    res = paper_sim.run(y, (0.0, 0.1), envelope=None, record=False)
    assert res.status == "non_finite"


def test_progress_bar_does_not_change_the_steps(paper_sim, paper_y0):
    """The compiled integrator resumes between progress updates without changing its step sequence."""
    a = paper_sim.run(paper_y0, (0.0, 0.4), output_dt=0.01, record=False)
    b = paper_sim.run(paper_y0, (0.0, 0.4), output_dt=0.01, record=False, progress=True)
    np.testing.assert_array_equal(a.p, b.p)
    assert a.nfev == b.nfev


def test_backend_choice_is_checked(paper_sim, paper_y0):
    with pytest.raises(ValueError, match="DOP853"):
        paper_sim.run(paper_y0, (0.0, 0.01), method="LSODA", backend="compiled")
    with pytest.raises(ValueError, match="stop"):
        paper_sim.run(paper_y0, (0.0, 0.01), backend="compiled", stop=lambda t, y: 1.0)
    with pytest.raises(ValueError, match="backend"):
        paper_sim.run(paper_y0, (0.0, 0.01), backend="cvode")


def test_scipy_methods_still_run(paper_setup, paper_trim):
    """The SciPy backend keeps every SciPy method (computed torque needs LSODA)."""
    sim = paper_setup.simulator()
    y0 = sim.initial_state(paper_trim.p0, paper_trim.v0)
    a = sim.run(y0, (0.0, 0.1), output_dt=0.01, record=False, method="LSODA")
    b = sim.run(y0, (0.0, 0.1), output_dt=0.01, record=False)
    assert a.completed
    np.testing.assert_allclose(a.p, b.p, atol=1e-6)


@pytest.mark.parametrize("method", ["DOP853", "RK45", "LSODA", "Radau", "BDF"])
def test_every_scipy_method_converges_to_the_compiled_solution(paper_sim, paper_y0, method):
    """solve_ivp with each SciPy method lands on the tight compiled solution to its own tolerance."""
    tight = paper_sim.run(paper_y0, (0.0, 0.1), output_dt=0.01, rtol=1e-11, atol=1e-12, record=False)
    res = paper_sim.run(paper_y0, (0.0, 0.1), output_dt=0.01, rtol=1e-8, atol=1e-9, record=False, method=method,
                        backend="scipy")
    assert res.completed and res.reason == "reached t = 0.1 s"
    np.testing.assert_array_equal(res.t, tight.t)
    assert np.abs(res.p - tight.p).max() < 1e-7
    assert np.abs(res.v - tight.v).max() < 1e-5


def test_scipy_backend_samples_the_final_instant_off_the_grid(paper_sim, paper_y0):
    """An end off the output grid is the last sample on both backends, with the same state."""
    runs = [paper_sim.run(paper_y0, (0.0, 0.105), output_dt=0.01, record=False, backend=b)
            for b in ("compiled", "scipy")]
    for r in runs:
        assert r.completed and r.t.size == 12 and r.t[-1] == 0.105
        np.testing.assert_allclose(np.diff(r.t[:-1]), 0.01, rtol=1e-12)
    np.testing.assert_array_equal(runs[0].t, runs[1].t)
    np.testing.assert_allclose(runs[0].p, runs[1].p, rtol=0, atol=1e-9)


def test_stop_condition_ends_the_scipy_run_where_it_reaches_zero(paper_sim, paper_y0):
    """A user's stop event g(t, y) ends the run at its root (on the dense output), sampled there last."""
    x0 = paper_y0[0]
    free = paper_sim.run(paper_y0, (0.0, 0.3), output_dt=0.01, record=False)
    x_stop = x0 + 0.5 * (free.p[-1, 0] - x0)  # halfway along the flight path
    res = paper_sim.run(paper_y0, (0.0, 0.3), output_dt=0.01, record=False, stop=lambda t, y: x_stop - y[0])
    assert res.status == "stop_condition" and "stop condition at t = " in res.reason
    assert res.p[-1, 0] == pytest.approx(x_stop, abs=1e-9)
    assert 0.1 < res.t[-1] < 0.2
    np.testing.assert_allclose(np.diff(res.t[:-1]), 0.01, rtol=1e-9)  # the grid up to the stop
    k = res.t.size - 1
    np.testing.assert_allclose(res.p[:k], free.p[:k], rtol=0, atol=1e-8)
    timed = paper_sim.run(paper_y0, (0.0, 0.3), output_dt=0.01, record=False, stop=lambda t, y: 0.1234 - t)
    assert timed.status == "stop_condition" and timed.t[-1] == pytest.approx(0.1234, abs=1e-12)


def test_scipy_progress_bar_does_not_change_the_steps(paper_sim, paper_y0):
    a = paper_sim.run(paper_y0, (0.0, 0.2), output_dt=0.01, record=False, backend="scipy")
    b = paper_sim.run(paper_y0, (0.0, 0.2), output_dt=0.01, record=False, backend="scipy", progress=True)
    np.testing.assert_array_equal(a.p, b.p)
    assert a.nfev == b.nfev


@pytest.mark.filterwarnings("ignore:invalid value:RuntimeWarning")
def test_non_finite_start_stops_the_scipy_run(paper_sim, paper_y0):
    y = paper_y0.copy()
    y[paper_sim.nq] = np.inf
    res = paper_sim.run(y, (0.0, 0.1), envelope=None, record=False, backend="scipy")
    assert res.status == "non_finite" and "t = 0 s" in res.reason and res.t.size == 1


# ---------------------------------------------------------------- fused user kernels


def test_user_force_kernel_fused_equals_its_python_protocol_path(paper_setup, paper_trim):
    """A compiled user force beside the aerodynamics gives the same ẏ and flight as its Python twin."""
    st = paper_setup
    par = _push_params(st.model)
    fused = Simulator(st.model, st.reference, PartialFeedbackLinearization(),
                      forces=[st.aero, CompiledDamperAndPush(st.model, par)])
    python = Simulator(st.model, st.reference, PartialFeedbackLinearization(),
                       forces=[st.aero, PythonDamperAndPush(st.model, par)])
    assert fused.compiled and not python.compiled
    assert "PythonDamperAndPush" in python.why_not_compiled
    assert isinstance(python.force_models[1], ForceModel)
    y0 = fused.initial_state(paper_trim.p0, paper_trim.v0)
    assert y0[fused.nq + fused.nv + fused.nf - 1] == 1.0  # the user's state follows the aero states
    rng = np.random.default_rng(5)
    for t in (0.0, 0.05, 0.13):
        y = y0.copy()
        y[:fused.nq + fused.nv] += rng.normal(scale=1e-2, size=fused.nq + fused.nv)
        a, b = fused.rhs(t, y), python.rhs(t, y)
        np.testing.assert_allclose(a, b, rtol=1e-10, atol=1e-10 * np.abs(b).max())
        # and the compiled right-hand side equals the step-by-step evaluation of the protocols
        np.testing.assert_allclose(a, fused.evaluate(t, y)["ydot"], rtol=1e-10, atol=1e-10 * np.abs(b).max())
    ra = fused.run(y0, (0.0, 0.3), output_dt=0.01, record=False)
    rb = python.run(y0, (0.0, 0.3), output_dt=0.01, record=False)
    assert ra.completed and rb.completed
    np.testing.assert_allclose(ra.p, rb.p, atol=1e-7)
    np.testing.assert_allclose(ra.xf[:, -1], np.exp(-par[7] * ra.t), rtol=1e-6)
    # the push does work: the external-work integral differs from the aerodynamics alone
    alone = paper_setup.simulator().run(paper_setup.simulator().initial_state(paper_trim.p0, paper_trim.v0),
                                        (0.0, 0.3), output_dt=0.01, record=False)
    assert abs(ra.work_external[-1] - alone.work_external[-1]) > 1e-6


def test_compiled_user_law_equals_builtin(paper_setup, paper_trim):
    """A user law given as a compiled kernel (here the built-in PFL kernel under a new class) is fused."""
    from ornithopter.control.kernels import partial_feedback_linearization

    class MyLaw:
        prescribed = False

        def torque(self, t, p, v, ref, M, h):
            raise AssertionError("the fused path must not call Python")

        def compiled_kernel(self, n):
            return CompiledKernel(partial_feedback_linearization, np.r_[np.full(n, 1e2), np.full(n, 2e1)])

    st = paper_setup
    mine = Simulator(st.model, st.reference, MyLaw(), forces=st.aero)
    assert mine.compiled and isinstance(MyLaw(), ControlLaw)
    ref = st.simulator()
    y0 = ref.initial_state(paper_trim.p0, paper_trim.v0)
    a = mine.run(y0, (0.0, 0.2), output_dt=0.01, record=False)
    b = ref.run(y0, (0.0, 0.2), output_dt=0.01, record=False)
    np.testing.assert_array_equal(a.p, b.p)


def test_user_python_controller_flies_the_paper_case(paper_setup, paper_trim):
    """A NumPy controller flies the trimmed paper case like the built-in law (SciPy backend)."""
    st = paper_setup
    sim = Simulator(st.model, st.reference, NumpyPFL(), forces=st.aero)
    assert not sim.compiled and "NumpyPFL" in sim.why_not_compiled
    y0 = sim.initial_state(paper_trim.p0, paper_trim.v0)
    res = sim.run(y0, (0.0, 0.5), output_dt=0.01, envelope=st.envelope())
    ref = st.simulator().run(y0, (0.0, 0.5), output_dt=0.01, envelope=st.envelope())
    assert res.completed
    np.testing.assert_allclose(res.p, ref.p, atol=1e-7)
    np.testing.assert_allclose(res.tau[:, 6:], ref.tau[:, 6:], rtol=1e-5, atol=1e-6)
    wing = list(res.joint_names).index("theta11")
    assert np.abs(res.p[:, 7 + wing] - res.theta_ref[:, wing]).max() < 1e-6


class IntegratingPFL:
    """PFL with two states of its own: x_c = [∫(θ_1 − θ_d,1) dt, t], rates [θ_1 − θ_d,1, 1] (a stateful law)."""

    prescribed = False
    n_states = 2

    def __init__(self):
        self.inner = PartialFeedbackLinearization()

    def initial_state(self, t, p, v):
        return np.array([0.0, t])

    def torque_and_rates(self, t, p, v, ref, M, h, x):
        tau = self.inner.torque(t, p, v, ref, M, h)
        return tau, np.array([p[7] - ref[0][0], 1.0])


def test_a_law_with_states_integrates_them_in_their_own_slice(paper_scenario, paper_trim):
    """The law's states x_c follow the lag states in y, start at its initial_state and are integrated with it."""
    from ornithopter.protocols import StatefulControlLaw

    st = paper_scenario.replace(aero_model="wagner").setup(paper_trim.parameters)
    law = IntegratingPFL()
    sim = Simulator(st.model, st.reference, law, forces=st.aero)
    ref = Simulator(st.model, st.reference, PartialFeedbackLinearization(), forces=st.aero)
    lay = sim.layout
    assert isinstance(law, StatefulControlLaw) and sim.n_law == 2 and sim.nf == st.aero.n_states > 0
    assert lay.law == slice(lay.force.stop, lay.force.stop + 2) and sim.n_states == ref.n_states + 2
    assert not sim.compiled and "states of its own" in sim.why_not_compiled
    y0 = sim.initial_state(paper_trim.p0, paper_trim.v0, 0.1)
    np.testing.assert_array_equal(y0[lay.law], [0.0, 0.1])
    y0[7] += 1e-3  # the first joint off its reference: the integral moves
    p, v, xf, xc, wj, we = sim.unpack(y0)
    np.testing.assert_array_equal(sim.pack(p, v, xf, xc), y0)
    r0 = ref.pack(p, v, xf)
    ev, ev0 = sim.evaluate(0.1, y0), ref.evaluate(0.1, r0)
    np.testing.assert_array_equal(ev["ydot"][lay.law], [1e-3 + paper_trim.p0[7] - st.reference(0.1)[0][0], 1.0])
    np.testing.assert_array_equal(np.delete(ev["ydot"], np.r_[lay.law]), ev0["ydot"])  # the rest is the law's
    res = sim.run(y0, (0.1, 0.2), output_dt=5e-4, rtol=1e-9, atol=1e-11)
    assert res.completed and res.xc.shape == (res.t.size, 2) and res.xf.shape[1] == sim.nf
    np.testing.assert_allclose(res.xc[:, 1], res.t, rtol=0, atol=1e-12)
    err = res.p[:, 7] - res.theta_ref[:, 0]
    np.testing.assert_allclose(res.xc[-1, 0], np.trapezoid(err, res.t), rtol=1e-4, atol=1e-8)


def test_a_law_with_states_must_offer_their_protocol(paper_setup):
    class NoRates:
        prescribed = False
        n_states = 3

        def torque(self, t, p, v, ref, M, h):
            return np.zeros(v.size)

    with pytest.raises(TypeError, match="torque_and_rates"):
        Simulator(paper_setup.model, paper_setup.reference, NoRates())
    NoRates.n_states = -1
    with pytest.raises(TypeError, match="n_states"):
        Simulator(paper_setup.model, paper_setup.reference, NoRates())


def test_compiled_context_is_filled_by_name(paper_sim):
    """The context the simulator hands the kernels reads back by field name: sizes, slots and workspace shapes."""
    from ornithopter.sim._context import FIELDS, FlightContext

    c = FlightContext(*paper_sim._context())
    assert len(c) == len(FIELDS)
    assert (c.nq, c.nv, c.nf, c.prescribed) == (paper_sim.nq, paper_sim.nv, paper_sim.nf, paper_sim.prescribed)
    assert c.gravity == paper_sim.model.gravity and c.quaternion_gain == paper_sim.quaternion_gain
    assert (c.force_offset_0, c.force_size_0) == paper_sim._force_slices[0] and c.force_size_1 == c.force_size_2 == 0
    assert c.M.shape == (paper_sim.nv, paper_sim.nv) and c.ref.shape == (3, paper_sim.n)
    assert c.p.shape == (paper_sim.nq,) and c.W.shape[0] == c.nb == paper_sim.n + 1


def test_the_context_type_names_its_fields_so_a_reordered_table_recompiles():
    """Numba's cache keys on types: the context's last field carries the field names in its dtype."""
    from ornithopter.sim._context import FIELDS, LAYOUT_DTYPE

    names = [name for name, _ in FIELDS]
    assert names[-1] == "layout" and list(LAYOUT_DTYPE.names) == names[:-1]
    swapped = np.dtype([(n, np.uint8) for n in (names[1], names[0], *names[2:-1])])
    assert numba.typeof(np.zeros(0, swapped)) != FIELDS[-1][1]  # another order is another type


def test_more_force_models_than_slots_fall_back_to_python(paper_setup):
    st = paper_setup
    par = _push_params(st.model)
    forces = [CompiledDamperAndPush(st.model, par) for _ in range(4)]
    sim = Simulator(st.model, st.reference, PartialFeedbackLinearization(), forces=forces)
    assert not sim.compiled and "more than 3" in sim.why_not_compiled
    assert sim.nf == 4


def test_compiled_kernel_is_validated():
    with pytest.raises(TypeError, match="Numba"):
        CompiledKernel(lambda *a: None, [1.0])

    class Bad:
        prescribed = False

        def torque(self, *a):
            return None

        def compiled_kernel(self, n):
            return (None, None)

    from ornithopter import Model, slow_hawk
    from ornithopter.control import flapping_reference

    veh = slow_hawk()
    with pytest.raises(TypeError, match="CompiledKernel"):
        Simulator(Model(veh), flapping_reference(veh), Bad())


def test_a_kernel_compiled_lazily_is_accepted(paper_setup, paper_trim):
    """A user kernel decorated without a signature is compiled for the law signature when fused."""
    from ornithopter.control.kernels import prescribed_motion

    @njit
    def lazy(t, p, v, ref, params, M, h, tau):
        prescribed_motion(t, p, v, ref, params, M, h, tau)

    class Lazy:
        prescribed = True

        def compiled_kernel(self, n):
            return CompiledKernel(lazy, np.zeros(1))

    from ornithopter.control import PrescribedMotion

    st = paper_setup
    sim = Simulator(st.model, st.reference, Lazy(), forces=st.aero)
    ref = Simulator(st.model, st.reference, PrescribedMotion(), forces=st.aero)
    assert sim.compiled
    y0 = sim.initial_state(paper_trim.p0, paper_trim.v0)
    a = sim.run(y0, (0.0, 0.1), output_dt=0.01, record=False)
    b = ref.run(y0, (0.0, 0.1), output_dt=0.01, record=False)
    assert a.completed
    np.testing.assert_array_equal(a.p, b.p)
    assert tuple(LAW_SIGNATURE.args) in [tuple(sig) for sig in lazy.signatures]


# ---------------------------------------------------------------- batch flights


def test_simulate_many_equals_single_runs_in_input_order(paper_sim, paper_y0):
    rng = np.random.default_rng(11)
    flights = []
    for k in range(5):
        y = paper_y0.copy()
        y[paper_sim.nq + 2] += 0.05 * rng.normal()  # heave
        flights.append((paper_sim, y, (0.0, 0.2 + 0.05 * k)))
    flights.append((paper_sim, paper_y0, (0.0, 0.1), {"output_dt": 0.02}))
    batch = simulate_many(flights, workers=2, output_dt=0.01, record=False)
    assert len(batch) == len(flights)
    for job, res in zip(flights, batch):
        opts = {"output_dt": 0.01, "record": False, **(job[3] if len(job) == 4 else {})}
        single = job[0].run(job[1], job[2], **opts)
        np.testing.assert_array_equal(res.t, single.t)
        np.testing.assert_array_equal(res.p, single.p)
        np.testing.assert_array_equal(res.v, single.v)
        assert res.t[-1] == pytest.approx(job[2][1])


def test_simulate_many_checks_its_input(paper_sim, paper_y0):
    with pytest.raises(ValueError, match="flight 1"):
        simulate_many([(paper_sim, paper_y0, (0, 0.1)), ("not a simulator", paper_y0, (0, 0.1))])
    with pytest.raises(ValueError, match="progress"):
        simulate_many([(paper_sim, paper_y0, (0, 0.1))], progress=True)
    assert simulate_many([]) == []


def test_recorded_outputs_equal_the_python_evaluation(paper_setup, paper_trim):
    """The compiled recording of torques, forces and accelerations equals Simulator.evaluate sample by sample."""
    from ornithopter.control import PrescribedMotion

    st = paper_setup
    for law in (st.controller, PrescribedMotion()):
        sim = Simulator(st.model, st.reference, law, forces=st.aero)
        y0 = sim.initial_state(paper_trim.p0, paper_trim.v0)
        res = sim.run(y0, (0.0, 0.05), output_dt=0.01)
        Y = np.column_stack([res.p, res.v, res.xf, res.work_joint, res.work_external])
        rec = sim.record(res.t, Y)
        for k in range(res.t.size):
            ev = sim.evaluate(res.t[k], Y[k])
            for key in ("vdot", "tau", "Q", "p", "v"):
                np.testing.assert_allclose(rec[key][k], ev[key], rtol=1e-10, atol=1e-10)
            np.testing.assert_allclose(rec["ref"][k], np.array(ev["ref"]), rtol=1e-12, atol=1e-12)
            assert rec["kinetic_energy"][k] == pytest.approx(st.model.kinetic_energy(ev["p"], ev["v"]), rel=1e-12)
            assert rec["potential_energy"][k] == pytest.approx(st.model.potential_energy(ev["p"]), rel=1e-12)
        np.testing.assert_allclose(res.tau, rec["tau"], rtol=1e-10, atol=1e-12)
        light = sim.record(res.t, Y, full=False)
        assert np.isnan(light["tau"]).all()
        for key in ("p", "v", "ref", "kinetic_energy", "potential_energy"):
            np.testing.assert_array_equal(light[key], rec[key])  # the same right-hand side evaluation


# ---------------------------------------------------------------- the DOP853 coefficient table


def _rooted_trees(order):
    """Rooted trees with at most ``order`` nodes, by order: each a sorted tuple of its subtrees."""
    by_order = {1: [()]}
    for n in range(2, order + 1):
        found = set()

        def children(rest, smallest, acc):
            if rest == 0:
                found.add(tuple(sorted(acc)))
                return
            for m in range(1, rest + 1):
                for t in by_order[m]:
                    if smallest is None or (m, t) >= smallest:
                        children(rest - m, (m, t), acc + [t])

        children(n - 1, None, [])
        by_order[n] = sorted(found)
    return by_order


def _tree_order(t):
    return 1 + sum(_tree_order(c) for c in t)


def _tree_gamma(t):
    """Density γ(t): the exact solution's Taylor coefficient of the tree is 1/γ(t)."""
    return _tree_order(t) * math.prod(_tree_gamma(c) for c in t)


def _elementary_weights(t, A):
    """Φ(t) of every stage: 1 for the single node, Π_children (A Φ(child)) otherwise."""
    phi = np.ones(A.shape[0])
    for c in t:
        phi = phi * (A @ _elementary_weights(c, A))
    return phi


def _dense_weights(theta):
    """Weights b(θ) of the 7th-order dense output over the 16 stages, from its polynomial form (as integrated)."""
    n = _dop.N_STAGES_EXTENDED
    b = np.zeros(n)
    b[:_dop.N_STAGES] = _dop.B
    e0, e12 = np.eye(n)[0], np.eye(n)[_dop.N_STAGES]
    rows = [b, e0 - b, 2.0 * b - (e12 + e0), *_dop.D]
    w = np.zeros(n)
    for i, r in enumerate(reversed(rows)):
        w = (w + r) * (theta if i % 2 == 0 else 1.0 - theta)
    return w


def _dop853_step(f, t, y, h):
    """One DOP853 step from the table in Python: new state and all 16 stages (for the dense output)."""
    K = np.zeros((_dop.N_STAGES_EXTENDED, y.size))
    for i in range(_dop.N_STAGES_EXTENDED):
        if i == _dop.N_STAGES:
            continue
        K[i] = f(t + _dop.C[i] * h, y + h * (_dop.A[i, :i] @ K[:i]))
        if i == _dop.N_STAGES - 1:
            y_new = y + h * (_dop.B @ K[:_dop.N_STAGES])
            K[_dop.N_STAGES] = f(t + h, y_new)
    return y_new, K


TREES = _rooted_trees(8)


def test_rooted_tree_counts():
    """The tree enumeration behind the order conditions: 1, 1, 2, 4, 9, 20, 48, 115 trees of orders 1–8."""
    assert [len(TREES[n]) for n in range(1, 9)] == [1, 1, 2, 4, 9, 20, 48, 115]
    assert _tree_gamma(((),)) == 2 and _tree_gamma(((), ())) == 3 and _tree_gamma((((),),)) == 6


def test_dop853_table_shapes_and_row_sums():
    assert (_dop.N_STAGES, _dop.N_STAGES_EXTENDED, _dop.INTERPOLATOR_POWER) == (12, 16, 7)
    assert _dop.A.shape == (16, 16) and _dop.C.shape == (16,) and _dop.D.shape == (4, 16)
    assert np.all(np.triu(_dop.A) == 0.0)  # explicit
    np.testing.assert_allclose(_dop.A.sum(axis=1), _dop.C, rtol=0, atol=1e-15)  # c_i = Σ_j a_ij
    np.testing.assert_array_equal(_dop.B, _dop.A[12, :12])
    assert not _dop.A.flags.writeable


@pytest.mark.parametrize("order", range(1, 9))
def test_dop853_weights_satisfy_the_order_conditions(order):
    """b·Φ(t) = 1/γ(t) for every rooted tree t up to order 8 (b·1 = 1, b·c = 1/2, b·c² = 1/3, b·Ac = 1/6, …);
    the error estimates vanish on the trees of their orders (E5 through 5, E3 through 3) and not above."""
    A12, A13 = _dop.A[:12, :12], _dop.A[:13, :13]
    for t in TREES[order]:
        g = _tree_gamma(t)
        assert abs(_dop.B @ _elementary_weights(t, A12) - 1.0 / g) * g < 1e-13
    e5 = max(abs(_dop.E5 @ _elementary_weights(t, A13)) for t in TREES[order])
    e3 = max(abs(_dop.E3 @ _elementary_weights(t, A13)) for t in TREES[order])
    assert (e5 < 1e-14) == (order <= 5)
    assert (e3 < 1e-14) == (order <= 3)


@pytest.mark.parametrize("theta", [0.3, 0.5, 0.9, 1.0])
def test_dop853_dense_output_has_order_7(theta):
    """b(θ)·Φ(t) = θ^|t| / γ(t) for every tree up to order 7, and not for all of order 8 inside the step."""
    worst = {}
    for n in range(1, 9):
        worst[n] = max(abs(_dense_weights(theta) @ _elementary_weights(t, _dop.A) - theta ** n / _tree_gamma(t))
                       * _tree_gamma(t) for t in TREES[n])
    assert max(worst[n] for n in range(1, 8)) < 1e-12
    assert (worst[8] > 1e-4) == (theta < 1.0)  # at θ = 1 the dense output is the 8th-order step


def test_dop853_converges_with_order_8():
    """Fixed steps on y' = y cos t (y = exp(sin t)): halving h divides the error by about 2⁸, and the dense
    output's error inside a step by about 2⁸ (local error of a 7th-order interpolant)."""
    def f(t, y):
        return y * np.cos(t)

    errs, dense_errs = [], []
    for n in (8, 16):
        h = 3.0 / n
        y, t = np.array([1.0]), 0.0
        for k in range(n):
            y_new, K = _dop853_step(f, t, y, h)
            if k == 0:
                dense = y + h * (_dense_weights(0.4) @ K)
                dense_errs.append(abs(dense[0] - np.exp(np.sin(0.4 * h))))
            y, t = y_new, t + h
        errs.append(abs(y[0] - np.exp(np.sin(3.0))))
    assert 7.5 < math.log2(errs[0] / errs[1]) < 8.5
    assert 7.5 < math.log2(dense_errs[0] / dense_errs[1]) < 9.0


def test_dop853_table_rounds_to_scipys():
    """The package's own table gives the same float64 numbers as SciPy's (so both backends take the same steps)."""
    scipy_table = pytest.importorskip("scipy.integrate._ivp.dop853_coefficients",
                                      reason="SciPy's private DOP853 table is not importable in this version")
    assert (scipy_table.N_STAGES, scipy_table.N_STAGES_EXTENDED, scipy_table.INTERPOLATOR_POWER) == (
        _dop.N_STAGES, _dop.N_STAGES_EXTENDED, _dop.INTERPOLATOR_POWER)
    for name in ("C", "A", "B", "E3", "E5", "D"):
        np.testing.assert_array_equal(getattr(_dop, name), getattr(scipy_table, name), err_msg=name)
