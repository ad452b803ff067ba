"""Finite-aspect-ratio slopes, a low-aspect-ratio tail, Polhamus vortex lift, fuselage parasite drag and the
uniform inflow of the strip models, against textbook results; the paper setting unchanged."""

import dataclasses
import math

import numpy as np
import pytest

from ornithopter.aero import QuasiSteady, QuasiSteadyParams, Wagner
from ornithopter.aero.coefficients import lift_slope, quasi_steady_coefficients
from ornithopter.aero.quasi_steady import inflow_angle, quasi_steady_rows
from ornithopter.dynamics.recursive import NWORK, forward_kinematics
from ornithopter.errors import InputError
from ornithopter.layout import P_THETA
from ornithopter.scenario import default_scenario
from ornithopter.vehicle import ParasiteDrag, loads_vehicle, dumps_vehicle

RHO = 1.225


@pytest.fixture(scope="module")
def vehicle():
    return default_scenario().vehicle


def _state(vehicle, alpha, U=5.0):
    """Fuselage level, moving at U with the air coming at angle of attack alpha on an untwisted surface."""
    nj = vehicle.n_joints
    p = np.zeros(P_THETA + nj)
    p[3] = 1.0
    v = np.zeros(6 + nj)
    v[0] = U
    v[2] = U * math.tan(alpha)
    return p, v


def _surface_cl(model, name, alpha):
    s = model.strips
    sl = s.slices[s.surface_names.index(name)]
    r = model.evaluate(0.0, *_state(model.vehicle, alpha))
    q = 0.5 * RHO * np.sum(r.airspeed[sl] ** 2 * s.chord[sl] * s.width[sl])
    return r.lift[sl].sum() / q


def _slope(model, name, d=1e-3):
    return (_surface_cl(model, name, d) - _surface_cl(model, name, -d)) / (2 * d)


def test_helmbold_limits_and_the_elliptic_wing():
    # slender-wing theory (R. T. Jones 1946): a -> pi AR / 2 as AR -> 0
    assert lift_slope("helmbold", 0.02) == pytest.approx(math.pi * 0.02 / 2, rel=1e-4)
    # two-dimensional limit
    assert lift_slope("helmbold", 1e4) == pytest.approx(2 * math.pi, rel=1e-3)
    # an aspect-ratio-1 plate: about 0.24 of 2 pi (Helmbold), 1.48 /rad
    assert lift_slope("helmbold", 1.0) / (2 * math.pi) == pytest.approx(0.236, abs=1e-3)
    # elliptic wing, Prandtl's lifting line: a = 2 pi / (1 + 2 / AR) (Jones' edge factor is that formula);
    # Helmbold lies below it by 4 % at AR 6, the gap closing like 2/AR^2 (lifting line overstates low-AR slopes)
    gaps = []
    for AR in (6.0, 12.0, 24.0):
        ll = 2 * math.pi / (1 + 2 / AR)
        assert lift_slope("jones", AR) == pytest.approx(ll, rel=1e-12)
        gaps.append(1 - lift_slope("helmbold", AR) / ll)
    for AR, gap in zip((6.0, 12.0, 24.0), gaps):
        assert 1 / AR ** 2 < gap < 2 / AR ** 2


def test_tail_has_its_own_slope_and_stall(vehicle):
    paper = QuasiSteady(vehicle, params=QuasiSteadyParams(lift_slope="thin_airfoil", stall_angle=0.5))
    low_ar = QuasiSteady(vehicle, params=QuasiSteadyParams(lift_slope="thin_airfoil", stall_angle=0.5,
                                                           tail_lift_slope="helmbold", tail_stall_angle=0.7))
    assert _slope(paper, "tail") == pytest.approx(2 * math.pi, rel=1e-4)
    assert _slope(low_ar, "tail") == pytest.approx(2 * math.pi / (2 + math.sqrt(5)), rel=1e-4)   # AR = 1
    # the wings keep the thin-airfoil slope (incidence and twist do not change a slope at zero rates)
    assert _slope(low_ar, "right_wing") == pytest.approx(_slope(paper, "right_wing"), rel=1e-12)
    rows = low_ar.parameter_rows
    tail = low_ar.strips.slices[low_ar.strips.surface_names.index("tail")]
    assert np.all(rows[tail, 4] == 0.7) and np.all(rows[tail, 14] == pytest.approx(math.exp(50 * 0.7)))
    wing = low_ar.strips.slices[0]
    assert np.all(rows[wing, 4] == 0.5)
    with pytest.raises(InputError, match="tail_lift_slope"):
        QuasiSteadyParams(tail_lift_slope="elliptic")


def test_polhamus_vortex_lift():
    a = lift_slope("helmbold", 1.0)
    row = np.zeros(16)
    row[0], row[4], row[5], row[15] = a, 1.2, 50.0, math.pi      # stall far away: attached branch only
    row[14] = math.exp(50.0 * 1.2)
    # small angles: C_L -> K_p alpha (the vortex term is second order)
    for alpha in (1e-4, -1e-4):
        assert quasi_steady_coefficients(alpha, row)[0] == pytest.approx(a * alpha, rel=1e-3)
    # Polhamus (1966) at 20 deg: K_p sin cos^2 + K_v sin^2 cos, above the linear value
    al = math.radians(20.0)
    cl = quasi_steady_coefficients(al, row)[0]
    expect = a * math.sin(al) * math.cos(al) ** 2 + math.pi * math.sin(al) ** 2 * math.cos(al)
    assert cl == pytest.approx(expect, rel=1e-9)
    assert quasi_steady_coefficients(-al, row)[0] == pytest.approx(-expect, rel=1e-9)   # odd in alpha
    assert cl > a * al
    # off: the paper's linear attached lift, bit for bit
    row[15] = 0.0
    assert quasi_steady_coefficients(al, row)[0] == a * al


def test_vortex_lift_in_the_model(vehicle):
    P = QuasiSteadyParams(lift_slope="thin_airfoil", tail_lift_slope="helmbold", tail_stall_angle=0.7,
                          vortex_lift=math.pi)
    m = QuasiSteady(vehicle, params=P)
    a = lift_slope("helmbold", 1.0)
    assert _slope(m, "tail", 1e-4) == pytest.approx(a, rel=1e-3)
    al = math.radians(25.0)
    polhamus = a * math.sin(al) * math.cos(al) ** 2 + math.pi * math.sin(al) ** 2 * math.cos(al)
    assert _surface_cl(m, "tail", al) == pytest.approx(polhamus, rel=2e-3)


def _with_drag(vehicle, area=0.01, cd=0.4, point=(0.1, 0.0, 0.05)):
    return dataclasses.replace(vehicle, parasite_drag=ParasiteDrag(area, cd, point))


def test_parasite_drag_on_a_body_in_uniform_flow(vehicle):
    U = 5.0
    bare = QuasiSteady(vehicle)
    dragged = QuasiSteady(_with_drag(vehicle))
    p, v = _state(vehicle, 0.0, U)
    dQ = dragged.generalized_force(0.0, p, v)[0] - bare.generalized_force(0.0, p, v)[0]
    D = 0.5 * RHO * U ** 2 * 0.01 * 0.4
    np.testing.assert_allclose(dQ[:3], [-D, 0.0, 0.0], rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(dQ[3:6], np.cross([0.1, 0.0, 0.05], [-D, 0.0, 0.0]), rtol=1e-12, atol=1e-15)
    assert np.all(dQ[6:] == 0.0)
    # along the relative flow whatever its direction, and with the wind: a head wind W adds (U + W)^2
    v2 = v.copy()
    v2[2] = 2.0
    F = dragged.evaluate(0.0, p, v2).parasite_force_0
    u = -v2[:3] - np.cross(v2[3:6], [0.1, 0.0, 0.05])
    np.testing.assert_allclose(F, 0.5 * RHO * 0.004 * np.linalg.norm(u) * u, rtol=1e-12)
    from ornithopter.aero import Environment

    windy = dragged.with_environment(Environment(wind_i=(-2.0, 0.0, 0.0)))
    assert windy.evaluate(0.0, p, v).parasite_force_0[0] == pytest.approx(-0.5 * RHO * 49.0 * 0.004, rel=1e-12)
    r = dragged.evaluate(0.0, p, v)
    np.testing.assert_allclose(r.total_force_0, r.Q[:3], rtol=1e-12, atol=1e-14)


def test_parasite_drag_compiled_kernel_matches(vehicle):
    m = QuasiSteady(_with_drag(vehicle))
    p, v = _state(vehicle, 0.05)
    v[6] = 3.0
    k = m.compiled_kernel()
    W = np.empty((len(vehicle.bodies), NWORK))
    forward_kinematics(m._parent, m._tree_f, p[P_THETA:], v, W)
    Q = np.zeros(v.size)
    k.kernel(0.0, p, v, np.zeros(0), k.params.copy(), W, Q, np.zeros(0))
    np.testing.assert_allclose(Q, m.generalized_force(0.0, p, v)[0], rtol=1e-12, atol=1e-13)


def test_parasite_drag_in_the_vehicle_file(vehicle):
    text = dumps_vehicle(_with_drag(vehicle, 0.0025, 0.1))
    assert "[parasite_drag]" in text
    back = loads_vehicle(text)
    assert back.parasite_drag == ParasiteDrag(0.0025, 0.1, (0.1, 0.0, 0.05))
    with pytest.raises(InputError, match="parasite_drag.drag_coefficient"):
        loads_vehicle(text.replace("drag_coefficient = 0.1", "drag_coefficient = -0.1"))


def test_inflow_reduces_the_angle_of_attack_by_w_over_u(vehicle):
    U = 5.0
    base = QuasiSteadyParams(lift_slope="thin_airfoil", stall_angle=0.5)
    m0 = QuasiSteady(vehicle, params=base)
    m1 = QuasiSteady(vehicle, params=dataclasses.replace(base, inflow_factor=1.15, inflow_airspeed=U))
    pts = np.array([st.position for st in vehicle.surface("right_wing").stations])
    b = 2 * np.linalg.norm(np.diff(pts, axis=0), axis=1).sum()   # two wing half-spans along their stations [m]
    eps = 1.15 * vehicle.total_mass * 9.80665 / (2 * RHO * math.pi * b * b / 4 * U) / U
    assert inflow_angle(vehicle, m1.strips, RHO, 1.15, U) == pytest.approx(eps, rel=1e-6)
    alpha = 0.08
    wing = m0.strips.slices[0]
    tail = m0.strips.slices[2]
    c1 = m1.evaluate(0.0, *_state(vehicle, alpha)).cl
    c0 = m0.evaluate(0.0, *_state(vehicle, alpha - eps)).cl
    np.testing.assert_allclose(c1[wing], c0[wing], rtol=1e-7)   # up to the stall blend (e^-21)
    c0t = m0.evaluate(0.0, *_state(vehicle, alpha - 2 * eps)).cl
    np.testing.assert_allclose(c1[tail], c0t[tail], rtol=1e-7)   # the tail in the far wake: 2 epsilon
    # the Wagner model shares the rows
    w1 = Wagner(vehicle, params=Wagner.params_type(inflow_factor=1.15, inflow_airspeed=U))
    assert w1.parameter_rows[0, 1] == pytest.approx(m1.parameter_rows[0, 1])
    with pytest.raises(InputError, match="inflow_airspeed"):
        QuasiSteadyParams(inflow_factor=1.1)


def test_scenario_gives_the_inflow_its_airspeed():
    sc = default_scenario()
    sc2 = sc.replace(aero_params={**sc.aero_params, "inflow_factor": 1.1})
    assert sc2.aero_parameters.inflow_airspeed == sc.airspeed


def test_paper_setting_rows_unchanged(vehicle):
    """The paper's parameters give the previous section rows: 2 pi, stall 0.5 rad, no vortex lift, no inflow."""
    m = QuasiSteady(vehicle, params=default_scenario().aero_parameters)
    rows = m.parameter_rows
    assert rows.shape == (60, 16)
    assert np.all(rows[:, 0] == 2 * math.pi) and np.all(rows[:, 4] == 0.5) and np.all(rows[:, 15] == 0.0)
    np.testing.assert_array_equal(rows[:, 1], [vehicle.surfaces[i].zero_lift_angle for i in m.strips.surface])
    assert m.compiled_kernel().params.size == m._data.size        # no parasite drag: the strips' kernel as it was


#: The paper case's summary before the options above existed (commit 4aecd8d, 5 s after trim, DOP853 at
#: rtol 1e-9): the paper setting must still give it to integration tolerance. That tolerance is
#: PAPER_RTOL: the same code's summary moves by up to 5.6e-4 relative between rtol 1e-9 and 1e-10, and by
#: 1e-4 for a 1e-14 relative change of the initial state (the adaptive steps differ), so a change of the
#: strips' arithmetic at the level of rounding (the vectorised quasi-steady loop, 1e-15 relative in the
#: forces) moves it by up to 2.5e-4; the trim parameters stay to 1e-7.
PAPER_SUMMARY = {
    "altitude_amplitude_m": 0.022242012081619578,
    "heave_velocity_amplitude_m_s": 0.8068130014901969,
    "heave_acceleration_max_m_s2": 21.313286029225505,
    "pitch_amplitude_rad": 0.044263077262104794,
    "pitch_rate_max_rad_s": 2.315960714377506,
    "mean_pitch_rad": 0.05362654207393378,
    "mean_altitude_m": 49.98394296186195,
}
PAPER_TRIM = {"wing.incidence": 0.2835143434039281, "wing.twist_gain": 0.03531028662338902}
PAPER_RTOL = 1e-3


@pytest.mark.slow
def test_paper_case_reproduces_its_summary():
    from ornithopter.flight import fly

    run = fly(floquet=False)
    s = run.summary()
    for k, ref in PAPER_SUMMARY.items():
        assert s[k] == pytest.approx(ref, rel=PAPER_RTOL), k
    for k, ref in PAPER_TRIM.items():
        assert run.trim.parameters[k] == pytest.approx(ref, rel=1e-7, abs=1e-9), k


def test_delaurier_has_the_tail_and_inflow_options(vehicle):
    from ornithopter.aero import DeLaurier

    plain = DeLaurier(vehicle)
    opts = DeLaurier(vehicle, params=DeLaurier.params_type(tail_lift_slope="helmbold", tail_stall_angle=0.7,
                                                           inflow_factor=1.15, inflow_airspeed=5.0))
    s = opts.strips
    tail = s.slices[s.surface_names.index("tail")]
    wing = s.slices[0]
    r0, r1 = plain.parameter_rows, opts.parameter_rows
    assert np.all(r1[tail, 0] == pytest.approx(lift_slope("helmbold", 1.0)))
    assert np.all(r1[wing, 0] == r0[wing, 0])                           # the wings keep Jones' slope
    assert np.all(r1[tail, 4] == 0.7) and np.all(r1[wing, 4] == r0[wing, 4])
    assert np.all(r1[tail, 13] == pytest.approx(math.exp(50 * 0.7)))
    eps = inflow_angle(vehicle, s, RHO, 1.15, 5.0)
    np.testing.assert_allclose(r1[wing, 1] - r0[wing, 1], eps, rtol=1e-12)
    np.testing.assert_allclose(r1[tail, 1] - r0[tail, 1], 2 * eps, rtol=1e-12)
