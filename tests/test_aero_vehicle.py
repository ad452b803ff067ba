"""Aerodynamics on whole vehicles: projection, power balance, symmetry, thrust, environment, geometry."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ornithopter.aero import (DeLaurier, Environment, QuasiSteady, QuasiSteadyParams, Wagner, isa_density,
                              make_model, strip_geometry, wind_tunnel)
from ornithopter.aero.reference import reference_loads
from ornithopter.kinematics import body_velocities, point_velocity
from ornithopter.rotations import quat_to_matrix
from ornithopter.vehicle import InputError, LiftingSurface, Station, slow_hawk
from ornithopter.vehicle.random import random_vehicle

MODELS = (QuasiSteady, Wagner, DeLaurier)


def random_surface_vehicle(seed, n_bodies=5):
    """A random tree with a random lifting surface on every body (twist, incidence, camber included)."""
    rng = np.random.default_rng(seed)
    veh = random_vehicle(rng, n_bodies)
    surfaces = []
    for b in veh.bodies:
        c = rng.normal(size=3)
        c /= np.linalg.norm(c)
        n = rng.normal(size=3)
        n -= (n @ c) * c
        n /= np.linalg.norm(n)
        span = np.cross(c, n) + 0.3 * rng.normal(size=3) * np.array([1, 0, 0])
        base = rng.uniform(-0.2, 0.2, 3)
        stations = tuple(
            Station(tuple(float(q) for q in base + f * 0.4 * span + 0.02 * rng.normal(size=3)),
                    float(rng.uniform(0.05, 0.2)), float(rng.uniform(-0.2, 0.2)))
            for f in (0.0, 0.5, 1.0))
        surfaces.append(LiftingSurface(f"s_{b.name}", b.name, stations, chord_direction=tuple(c), normal=tuple(n),
                                       zero_lift_angle=float(rng.uniform(-0.05, 0.0)),
                                       twist_gain=float(rng.uniform(-0.05, 0.05))))
    return dataclasses.replace(veh, surfaces=tuple(surfaces)), rng


def random_state(rng, veh, U=5.0):
    n = veh.n_joints
    p = np.zeros(7 + n)
    p[:3] = rng.normal(size=3)
    p[3:7] = rng.normal(size=4)
    p[3:7] /= np.linalg.norm(p[3:7])
    p[7:] = rng.uniform(-1, 1, n)
    v = np.r_[U, rng.normal(size=2), rng.normal(size=3), 3.0 * rng.normal(size=n)]
    return p, v


def gust(t, r):
    return np.column_stack([0.5 * np.sin(3 * r[:, 1] + t), 0.3 * np.cos(2 * r[:, 0]), 0.2 * r[:, 2]])


@pytest.mark.parametrize("cls", MODELS)
@pytest.mark.parametrize("seed", [0, 1])
def test_fast_path_matches_reference_and_power_balance(cls, seed):
    veh, rng = random_surface_vehicle(seed)
    for env in (Environment(wind_i=tuple(rng.normal(size=3))), Environment(density=1.0, gust=gust)):
        m = cls(veh, environment=env, n_strips=6)
        p, v = random_state(rng, veh)
        x = m.initial_state(0.3, p, v) + 0.2 * rng.normal(size=m.n_states) if m.n_states else None
        Q, xdot = m.generalized_force(0.3, p, v, x)
        Qr, xdr, Fr, Mr = reference_loads(m, 0.3, p, v, x)
        scale = np.abs(Qr).max()
        assert scale > 1e-3
        np.testing.assert_allclose(Q, Qr, rtol=0, atol=1e-12 * max(scale, 1.0))
        if m.n_states:
            np.testing.assert_allclose(xdot, xdr, rtol=0, atol=1e-9 * max(np.abs(xdr).max(), 1.0))
        res = m.evaluate(0.3, p, v, x)
        np.testing.assert_allclose(res.force_b, Fr, atol=1e-12)
        np.testing.assert_allclose(res.moment_b, Mr, atol=1e-12)
        np.testing.assert_allclose(res.Q, Q, atol=1e-13 * max(scale, 1.0))
        # virtual work: sum of strip force . strip point velocity (+ moment . body rate) = Q^T v
        vb, wb = body_velocities(veh, p, v)
        s = m.strips
        power = 0.0
        for i in range(s.n):
            vp = point_velocity(veh, p, v, int(s.body[i]), s.point[i])
            power += res.force_b[i] @ vp + res.moment_b[i] @ wb[s.body[i]]
        np.testing.assert_allclose(power, Q @ v, rtol=1e-11, atol=1e-12)


@pytest.mark.parametrize("cls", MODELS)
def test_per_strip_and_per_surface_outputs_add_up(cls):
    veh = slow_hawk()
    rng = np.random.default_rng(5)
    m = cls(veh, environment=Environment(wind_i=(0.4, 0.2, -0.1)))
    p, v = random_state(rng, veh)
    x = m.initial_state(0.0, p, v) if m.n_states else None
    res = m.evaluate(0.0, p, v, x)
    np.testing.assert_allclose(res.total_force_0, res.Q[:3], atol=1e-12)
    np.testing.assert_allclose(res.total_moment_0, res.Q[3:6], atol=1e-12)
    F = sum(sl.force_0 for sl in res.surfaces.values())
    M = sum(sl.moment_0 for sl in res.surfaces.values())
    np.testing.assert_allclose(F, res.Q[:3], atol=1e-12)
    np.testing.assert_allclose(M, res.Q[3:6], atol=1e-12)
    np.testing.assert_allclose(sum(sl.lift for sl in res.surfaces.values()), res.lift.sum(), atol=1e-12)
    # each strip: lift and drag rebuild its force in the flow plane, moments about K_0 from the strip forces
    np.testing.assert_allclose(np.hypot(res.lift, res.drag), np.linalg.norm(res.force_b, axis=1), rtol=1e-9)
    df = res.to_pandas()
    assert len(df) == m.strips.n and np.isclose(df["lift"].sum(), res.lift.sum())


@pytest.mark.parametrize("cls", MODELS)
def test_mirror_symmetry_no_lateral_loads(cls):
    base = slow_hawk()
    surfaces = tuple(dataclasses.replace(s, twist_gain=0.04) if s.name != "tail" else s for s in base.surfaces)
    veh = dataclasses.replace(base, surfaces=surfaces)
    m = cls(veh)
    for th, rate, w, q in ((0.3, 2.0, 0.4, 0.5), (-0.2, -3.0, -0.3, -1.0)):
        p = np.zeros(11)
        p[3] = 1.0
        p[7:] = [th, th, -0.35, 0.0]
        v = np.array([5.0, 0.0, w, 0.0, q, 0.0, rate, rate, 0.3, 0.0])
        x = m.initial_state(0.0, p, v) if m.n_states else None
        Q, _ = m.generalized_force(0.0, p, v, x)
        scale = np.abs(Q).max()
        assert scale > 0.1
        for i in (1, 3, 5):  # side force, roll and yaw moment
            assert abs(Q[i]) < 1e-13 * scale, (i, Q)
        assert abs(Q[6] - Q[7]) < 1e-13 * scale  # equal wing hinge torques
        assert abs(Q[9]) < 1e-13 * scale  # no tail roll torque


@pytest.mark.parametrize("name", ["quasi_steady", "wagner", "delaurier"])
def test_knoller_betz_rigid_flapping_wing_makes_thrust_not_lift(name):
    base = slow_hawk()
    veh = dataclasses.replace(base, stroke=dataclasses.replace(base.stroke, bias=0.0, amplitude=0.4))
    opts = {}
    if name == "quasi_steady":  # the classical (attached-flow) setting of Knoller and Betz
        opts["params"] = QuasiSteadyParams(stall_angle=1.5)
    m = make_model(name, veh, n_strips=10, **opts)
    res = wind_tunnel(m, airspeed=5.0, joint_angles={}, cycles=1, samples=48)
    s = res.summary()
    amplitude = np.abs(res.lift).max()
    # attached flow makes much thrust; with stall (and DeLaurier's friction drag) less, but still positive
    assert s["mean_thrust_N"] > (0.05 if name == "quasi_steady" else 0.002) * amplitude
    assert abs(s["mean_lift_N"]) < 1e-6 * amplitude
    # the thrust is made on both strokes: positive in each half cycle
    half = res.phase.size // 2
    assert res.thrust[:half].mean() > 0 and res.thrust[half:].mean() > 0


def test_wind_tunnel_defaults_and_input_errors():
    veh = slow_hawk()
    m = QuasiSteady(veh, n_strips=4)
    res = wind_tunnel(m, samples=16)
    s = res.summary()
    assert s["joint_angles_rad"] == {"theta13": -0.3491}
    assert s["frequency_Hz"] == veh.stroke.frequency
    for key in ("mean_lift_N", "mean_thrust_N", "mean_side_force_N", "mean_roll_moment_Nm",
                "mean_pitch_moment_Nm", "mean_yaw_moment_Nm"):
        assert np.isfinite(s[key])
    assert abs(s["mean_side_force_N"]) < 1e-12 and abs(s["mean_roll_moment_Nm"]) < 1e-12
    np.testing.assert_allclose(res.lift, -res.force_0[:, 2])
    for kwargs in ({"airspeed": 0.0}, {"frequency": -1.0}, {"cycles": 0}, {"samples": 2},
                   {"joint_angles": {"nope": 0.1}}, {"joint_angles": {"theta11": 0.1}}):
        with pytest.raises(InputError):
            wind_tunnel(m, **kwargs)
    with pytest.raises(InputError):
        make_model("vortex_lattice", veh)


# ---------------------------------------------------------------- environment
def test_isa_density_textbook_values():
    # ICAO standard-atmosphere table, by geopotential altitude
    for h, rho in ((0.0, 1.2250), (1000.0, 1.1117), (5000.0, 0.73612), (11000.0, 0.36392), (15000.0, 0.19367)):
        np.testing.assert_allclose(isa_density(h), rho, rtol=2e-4)
    assert Environment.isa(2000.0).density == pytest.approx(1.0066, rel=2e-4)
    with pytest.raises(InputError):
        isa_density(30000.0)
    with pytest.raises(InputError):
        Environment(density=-1.0)
    with pytest.raises(InputError):
        Environment(wind_i=(1.0, 2.0))


@pytest.mark.parametrize("cls", MODELS)
def test_wind_in_inertial_frame_equals_opposite_body_motion(cls):
    """Hovering in a wind W (K_I) at any attitude = flying at v = -R(eta)^T W in still air."""
    veh = slow_hawk()
    rng = np.random.default_rng(7)
    W = np.array([-4.0, 1.5, 0.7])
    p, v = random_state(rng, veh)
    R = quat_to_matrix(p[3:7])
    v_still = v.copy()
    v_wind = v.copy()
    v_wind[:3] = v[:3] + R.T @ W  # ground speed, so that the airspeed is v[:3]
    windy = cls(veh, environment=Environment(wind_i=tuple(W)))
    still = cls(veh)
    x = still.initial_state(0.0, p, v_still) if still.n_states else None
    if x is not None:
        np.testing.assert_allclose(windy.initial_state(0.0, p, v_wind), x, atol=1e-12)
    Q1, xd1 = windy.generalized_force(0.0, p, v_wind, x)
    Q0, xd0 = still.generalized_force(0.0, p, v_still, x)
    np.testing.assert_allclose(Q1, Q0, atol=1e-12 * np.abs(Q0).max())
    # a gust that is the same constant everywhere is the same wind
    gusty = cls(veh, environment=Environment(gust=lambda t, r: W))
    Q2, _ = gusty.generalized_force(0.0, p, v_wind, x)
    np.testing.assert_allclose(Q2, Q1, atol=1e-12 * np.abs(Q0).max())


def test_density_scales_loads_linearly():
    veh = slow_hawk()
    rng = np.random.default_rng(3)
    p, v = random_state(rng, veh)
    Q0, _ = QuasiSteady(veh).generalized_force(0.0, p, v)
    Q1, _ = QuasiSteady(veh, environment=Environment.isa(3000.0)).generalized_force(0.0, p, v)
    np.testing.assert_allclose(Q1, Q0 * isa_density(3000.0) / 1.225, rtol=1e-12, atol=1e-14)


# ------------------------------------------------------------------- geometry
def test_strip_geometry_of_the_default_vehicle():
    veh = slow_hawk()
    s = strip_geometry(veh)
    assert s.n == 60 and s.surface_names == ("right_wing", "left_wing", "tail")
    assert s.surface_groups == ("wing", "wing", "tail")
    for si, surf in enumerate(veh.surfaces):
        P = np.array([st.position for st in surf.stations])
        c = np.array([st.chord for st in surf.stations])
        # trapezoid area of each segment, measured perpendicular to the chord (x)
        seg_w = np.abs(np.diff(P[:, 1]))
        np.testing.assert_allclose(s.area[si], np.sum(seg_w * 0.5 * (c[1:] + c[:-1])), rtol=1e-12)
        np.testing.assert_allclose(s.strip_area[s.slices[si]].sum(), s.area[si], rtol=1e-12)
    E = np.stack([s.e_c, s.e_s, s.e_n], axis=1)
    np.testing.assert_allclose(np.einsum("sij,skj->sik", E, E), np.broadcast_to(np.eye(3), E.shape), atol=1e-12)
    # the wings are a mirrored pair: aspect ratio of the whole wing 2 b^2 / S
    AR = 2 * s.span[0] ** 2 / s.area[0]
    np.testing.assert_allclose(s.aspect_ratio[:2], AR)
    np.testing.assert_allclose(s.aspect_ratio[2], s.span[2] ** 2 / s.area[2])
    assert 0 < s.span_fraction.min() and s.span_fraction.max() < 1
    assert set(s.twist_index[s.slices[0]]) == {6} and set(s.twist_index[s.slices[2]]) == {9}


def test_incidence_turns_the_leading_edge_toward_the_normal():
    base = slow_hawk()
    inc = 0.1
    surf = base.surfaces[0]
    stations = tuple(dataclasses.replace(st, incidence=inc) for st in surf.stations)
    veh = dataclasses.replace(base, surfaces=(dataclasses.replace(surf, stations=stations),) + base.surfaces[1:])
    s = strip_geometry(veh)
    sl = s.slices[0]
    n0 = np.array([0.0, 0.0, -1.0])
    # leading edge (-e_c) rises toward the zero-incidence normal
    np.testing.assert_allclose(-s.e_c[sl] @ n0, np.sin(inc), rtol=1e-12)
    np.testing.assert_allclose(s.e_n[sl] @ n0, np.cos(inc), rtol=1e-12)
    # and a wing at incidence in level flight makes positive lift
    m = QuasiSteady(veh)
    p = np.zeros(11)
    p[3] = 1.0
    v = np.zeros(10)
    v[0] = 5.0
    res = m.evaluate(0.0, p, v)
    assert res.surfaces["right_wing"].lift > 0 and abs(res.surfaces["left_wing"].lift) < 1e-6


def test_passive_twist_lowers_the_nose_on_the_downstroke():
    base = slow_hawk()
    surfaces = tuple(dataclasses.replace(s, twist_gain=0.05) if s.name != "tail" else s for s in base.surfaces)
    veh = dataclasses.replace(base, surfaces=surfaces)
    p = np.zeros(11)
    p[3] = 1.0
    v = np.zeros(10)
    v[0] = 5.0
    v[6:8] = -3.0  # downstroke
    rigid = QuasiSteady(base).evaluate(0.0, p, v)
    twisted = QuasiSteady(veh).evaluate(0.0, p, v)
    sl = rigid.strips.slices[0]
    # on the downstroke the air meets the wing from below; twist reduces that angle, more toward the tip
    d = rigid.alpha[sl] - twisted.alpha[sl]
    np.testing.assert_allclose(d, 0.05 * twisted.strips.span_fraction[sl] * 3.0, rtol=1e-12)


def test_strip_options_and_errors():
    veh = slow_hawk()
    s = strip_geometry(veh, 8, strips_per_surface={"tail": 3}, groups={"tail": "wing"},
                       aspect_ratios={"tail": 2.5})
    assert s.n == 19 and s.surface_groups[2] == "wing" and s.aspect_ratio[2] == 2.5
    for kwargs in ({"strips_per_surface": {"fin": 3}}, {"strips_per_surface": {"tail": 0}},
                   {"groups": {"tail": "canard"}}, {"aspect_ratios": {"tail": -1.0}}):
        with pytest.raises(InputError):
            strip_geometry(veh, **kwargs)
    with pytest.raises(InputError):
        strip_geometry(veh, 1)  # the wings have two segments
    with pytest.raises(InputError):
        QuasiSteadyParams(oswald=1.5)
