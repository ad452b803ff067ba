"""A flight setup derived from another one (parameters changed) equals the setup built afresh.

``FlightSetup.build(scenario, parameters, base=...)`` reuses the model, the strips, the
reference and the law where the parameters leave them unchanged; these tests pin that the
reuse is invisible (aerodynamic forces, mass matrix, reference and a one-period flight
agree with a fresh build to 1e-14), that a changed chord or station position reaches the
strips, and that another tree topology is built afresh.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ornithopter.aero import QuasiSteady
from ornithopter.aero.geometry import strip_geometry
from ornithopter.errors import InputError
from ornithopter.scenario import FlightSetup, load_scenario
from ornithopter.trim import FlightFlow

TRIM = {"wing.incidence": 0.2, "wing.twist_gain": 0.03}


@pytest.fixture(scope="module")
def scenario():
    return load_scenario("paper_level_flight")


@pytest.fixture(scope="module")
def base(scenario):
    return scenario.setup(TRIM)


def _states(setup, k=4, seed=1):
    rng = np.random.default_rng(seed)
    nq, nv = setup.model.nq, setup.model.nv
    out = []
    for _ in range(k):
        p = rng.normal(size=nq) * 0.3
        p[3:7] /= np.linalg.norm(p[3:7])
        v = rng.normal(size=nv)
        v[0] += 5.0
        out.append((p, v))
    return out


def _close(a, b, rel=1e-14):
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    assert a.shape == b.shape
    scale = max(np.abs(b).max(), 1e-300)
    assert np.abs(a - b).max() <= rel * scale, np.abs(a - b).max() / scale


def _assert_same(derived, fresh, *, flight=None):
    assert derived.method == fresh.method
    assert type(derived.aero) is type(fresh.aero)
    np.testing.assert_array_equal(derived.aero.strips.e_c, fresh.aero.strips.e_c)
    np.testing.assert_array_equal(derived.aero.strips.chord, fresh.aero.strips.chord)
    np.testing.assert_array_equal(derived.aero.parameter_rows, fresh.aero.parameter_rows)
    for p, v in _states(fresh):
        x = np.zeros(fresh.aero.n_states) if fresh.aero.n_states else None
        _close(derived.aero.generalized_force(0.1, p, v, x)[0], fresh.aero.generalized_force(0.1, p, v, x)[0])
        _close(derived.model.mass_matrix(p), fresh.model.mass_matrix(p))
        _close(derived.model.nonlinear_effects(p, v), fresh.model.nonlinear_effects(p, v))
    for t in (0.0, 0.037, 0.11):
        for a, b in zip(derived.reference(t), fresh.reference(t)):
            _close(a, b)
    if flight:
        ra, rb = flight(derived, record=False), flight(fresh, record=False)
        assert ra.completed and rb.completed
        _close(ra.p, rb.p)
        _close(ra.v, rb.v)


@pytest.mark.parametrize("values", [
    {"wing.incidence": 0.23, "wing.twist_gain": 0.05},
    {"wing.incidence": 0.2, "wing.twist_gain": 0.03, "stroke.amplitude": 0.55, "joint.theta13": -0.3},
    {"wing.incidence": 0.18, "wing.twist_gain": 0.04, "aero.wing_lift_scale": 0.97},
    {"wing.incidence": 0.21, "wing.twist_gain": 0.03, "bodies.fuselage.mass": 0.36, "bodies.right_wing.mass": 0.045},
])
def test_derived_setup_equals_fresh_build(scenario, base, values, one_period_flight):
    derived = FlightSetup.build(scenario, values, base=base)
    fresh = FlightSetup.build(scenario, values, reuse=False)
    _assert_same(derived, fresh, flight=one_period_flight)


def test_trim_parameter_change_reuses_the_tree_strips_and_law(scenario, base):
    derived = FlightSetup.build(scenario, {"wing.incidence": 0.25, "wing.twist_gain": 0.02}, base=base)
    assert derived.model.packed.geom is base.model.packed.geom
    assert derived.model.packed.inertia is base.model.packed.inertia
    assert derived.reference is base.reference and derived.controller is base.controller
    # the un-pitched layout is kept; only the pitched frames and the twist change
    assert derived.aero.strips.point is base.aero.strips.point
    assert not np.array_equal(derived.aero.strips.e_c, base.aero.strips.e_c)
    assert not np.array_equal(derived.aero.strips.twist_coefficient, base.aero.strips.twist_coefficient)
    # a different reference input gives a new reference
    other = FlightSetup.build(scenario, {**TRIM, "stroke.amplitude": 0.5}, base=base)
    assert other.reference is not base.reference
    assert other.reference.amplitude.max() == pytest.approx(0.5)


@pytest.mark.parametrize("values", [
    {**TRIM, "surfaces.right_wing.stations[1].chord": 0.3},
    {**TRIM, "surfaces.right_wing.stations[2].position[1]": 0.62},
])
def test_changed_chord_or_position_is_not_stale(scenario, base, values):
    derived = FlightSetup.build(scenario, values, base=base)
    fresh = FlightSetup.build(scenario, values, reuse=False)
    assert not np.array_equal(derived.aero.strips.point, base.aero.strips.point) or \
        not np.array_equal(derived.aero.strips.chord, base.aero.strips.chord)
    np.testing.assert_array_equal(derived.aero.strips.point, fresh.aero.strips.point)
    np.testing.assert_array_equal(derived.aero.strips.width, fresh.aero.strips.width)
    np.testing.assert_array_equal(derived.aero.strips.aspect_ratio, fresh.aero.strips.aspect_ratio)
    _assert_same(derived, fresh)


def test_unsteady_model_and_another_density(scenario):
    sc = scenario.replace(aero_model="wagner")
    base = sc.setup(TRIM)
    thinner = sc.replace(density=1.1)  # another scenario: the base's environment differs
    values = {"wing.incidence": 0.22, "wing.twist_gain": 0.01, "flight.airspeed": 5.5}
    derived = FlightSetup.build(thinner, values, base=base)
    fresh = FlightSetup.build(thinner, values, reuse=False)
    assert derived.aero.environment.density == 1.1
    _assert_same(derived, fresh)


def _three_body_tail(vehicle):
    """The vehicle with the tail's two bodies merged into one (another tree topology)."""
    bodies = vehicle.bodies[:4]
    surfaces = tuple(dataclasses.replace(s, body="tail_pitch") if s.body == "tail_roll" else s
                     for s in vehicle.surfaces)
    return dataclasses.replace(vehicle, bodies=bodies, surfaces=surfaces)


def test_another_topology_is_built_afresh(scenario, base):
    sc = scenario.replace(vehicle=_three_body_tail(scenario.vehicle), hold={"theta13": -0.3491})
    derived = FlightSetup.build(sc, TRIM, base=base)
    fresh = FlightSetup.build(sc, TRIM, reuse=False)
    assert derived.model.n == 3 and derived.aero.nv == fresh.aero.nv == 9
    _assert_same(derived, fresh)
    with pytest.raises(InputError, match="same tree topology"):
        base.aero.with_vehicle(sc.vehicle)


def test_strip_geometry_with_vehicle(scenario, base):
    strips = strip_geometry(base.vehicle, 12, strips_per_surface={"tail": 5})
    heavier = dataclasses.replace(base.vehicle, bodies=(dataclasses.replace(base.vehicle.bodies[0], mass=0.4),)
                                  + base.vehicle.bodies[1:])
    assert strips.with_vehicle(heavier) is strips
    pitched = scenario.setup({"wing.incidence": 0.05, "wing.twist_gain": 0.07}).vehicle
    new = strips.with_vehicle(pitched)
    ref = strip_geometry(pitched, 12, strips_per_surface={"tail": 5})
    assert new.n == ref.n == 29
    for name in ("point", "e_c", "e_s", "e_n", "chord", "width", "span_fraction", "twist_coefficient"):
        np.testing.assert_array_equal(getattr(new, name), getattr(ref, name))
    # the incidence turns the section about e_s, leading edge up
    assert np.all(new.e_c[:24, 2] != strips.e_c[:24, 2])
    np.testing.assert_allclose(new.twist_coefficient[:24], 0.07 * new.span_fraction[:24], rtol=0, atol=0)
    with pytest.raises(ValueError, match="not cut by strip_geometry"):
        dataclasses.replace(strips, _layout=None).with_vehicle(pitched)


def test_aero_model_with_vehicle_and_params(base):
    model = QuasiSteady(base.vehicle)
    assert model.with_vehicle(base.vehicle) is model
    params = dataclasses.replace(model.params, wing_drag_scale=1.2)
    derived = model.with_vehicle(base.vehicle, params=params)
    fresh = QuasiSteady(base.vehicle, params=params)
    np.testing.assert_array_equal(derived.compiled_kernel().params, fresh.compiled_kernel().params)
    with pytest.raises(TypeError, match="QuasiSteadyParams"):
        model.with_vehicle(base.vehicle, params=object())


def test_trim_flow_setups_equal_fresh_builds(scenario, one_period_flight):
    flow = FlightFlow(scenario)
    first, _ = flow.setup(TRIM)
    values = {"wing.incidence": 0.19, "wing.twist_gain": 0.035}
    st, sim = flow.setup(values)
    assert st.model.packed.geom is first.model.packed.geom
    assert flow.setup(values)[0] is st
    _assert_same(st, FlightSetup.build(scenario, values, reuse=False), flight=one_period_flight)
