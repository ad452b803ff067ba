"""Trim-parameter values applied without checking the unchanged scenario and vehicle again.

``with_values`` of ``wing.incidence`` and ``wing.twist_gain`` alone (every flight of a trim) derives
the vehicle with :meth:`LiftingSurface.pitched` and :meth:`Vehicle.with_surfaces` and the scenario
with :meth:`Scenario.with_pitched_wings`. These tests pin that the result equals the fully checked
construction (``dataclasses.replace`` of stations, surfaces and vehicle, then ``Scenario.replace``),
that a changed value out of range is still refused with the same key, that any other change still
goes through the full check, and that a one-period flight and a trim are the same bit for bit.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ornithopter.errors import InputError
from ornithopter.scenario import FlightSetup, load_scenario
from ornithopter.scenario.parameters import stroke_surfaces, with_values

TRIM = {"wing.incidence": 0.0123, "wing.twist_gain": 0.0456}


@pytest.fixture(scope="module")
def scenario():
    return load_scenario("paper_level_flight")


def _checked(scenario, d_incidence, twist_gain, source):
    """The construction of the previous implementation: every part through its constructor's checks."""
    v = scenario.vehicle
    names = {s.name for s in stroke_surfaces(v)}
    surfaces = tuple(
        dataclasses.replace(s, stations=tuple(dataclasses.replace(st, incidence=st.incidence + d_incidence)
                                              for st in s.stations),
                            twist_gain=s.twist_gain if twist_gain is None else twist_gain)
        if s.name in names else s for s in v.surfaces)
    return scenario.replace(vehicle=dataclasses.replace(v, surfaces=surfaces), vehicle_source=source)


@pytest.mark.parametrize("values", [TRIM, {"wing.incidence": -0.05}, {"wing.twist_gain": 0.01}])
def test_trim_values_equal_the_checked_construction(scenario, values):
    fast = with_values(scenario, values, source="v")
    slow = _checked(scenario, values.get("wing.incidence", 0.0), values.get("wing.twist_gain"), "v")
    assert fast == slow
    assert fast.vehicle == slow.vehicle
    assert fast.vehicle_source == slow.vehicle_source == "v"
    assert fast._given.keys() == slow._given.keys()
    assert all(fast._given[k] == slow._given[k] for k in slow._given)
    # the changed stroke surfaces, and only they
    names = {s.name for s in stroke_surfaces(scenario.vehicle)}
    for new, old in zip(fast.vehicle.surfaces, scenario.vehicle.surfaces):
        if new.name in names:
            d = values.get("wing.incidence", 0.0)
            assert [st.incidence for st in new.stations] == [st.incidence + d for st in old.stations]
            assert new.twist_gain == values.get("wing.twist_gain", old.twist_gain)
        else:
            assert new is old
    # the scenario itself is untouched, and a later change of the derived one is checked as before
    assert scenario.vehicle.surfaces == load_scenario("paper_level_flight").vehicle.surfaces
    assert fast.replace(airspeed=5.5) == slow.replace(airspeed=5.5)
    with pytest.raises(InputError) as a:
        fast.replace(airspeed=-1.0)
    with pytest.raises(InputError) as b:
        slow.replace(airspeed=-1.0)
    assert str(a.value) == str(b.value)


@pytest.mark.parametrize("values", [{"wing.incidence": 5e3}, {"wing.twist_gain": 1e9}])
def test_out_of_range_values_refused_with_the_same_key(scenario, values):
    with pytest.raises(InputError) as fast:
        with_values(scenario, values, source="v")
    with pytest.raises(InputError) as slow:
        _checked(scenario, values.get("wing.incidence", 0.0), values.get("wing.twist_gain"), "v")
    assert fast.value.key == slow.value.key
    assert str(fast.value) == str(slow.value)


def test_other_changes_are_checked_in_full(scenario):
    v = scenario.vehicle
    # surfaces renamed: the whole-vehicle check runs (here: duplicate names)
    dup = (v.surfaces[0], dataclasses.replace(v.surfaces[1], name=v.surfaces[0].name), *v.surfaces[2:])
    with pytest.raises(InputError, match="duplicate surface name"):
        v.with_surfaces(dup)
    # another vehicle than a pitched one: the scenario is resolved again (its joints checked)
    renamed = dataclasses.replace(v, name="other")
    assert scenario.with_pitched_wings(renamed, "o") == scenario.replace(vehicle=renamed, vehicle_source="o")
    # trim values with a flight condition: the full replace
    both = with_values(scenario, {**TRIM, "flight.airspeed": 5.5}, source="v")
    assert both == _checked(scenario, TRIM["wing.incidence"], TRIM["wing.twist_gain"], "v").replace(airspeed=5.5)


def test_same_surface_layout(scenario):
    """Names and bodies in order decide; stations and twist gains may differ."""
    v = scenario.vehicle
    pitched = tuple(s.pitched(0.01, 0.05) for s in v.surfaces)
    assert v.same_surface_layout(pitched) and v.same_surface_layout(list(v.surfaces))
    assert not v.same_surface_layout(v.surfaces[:-1])                       # one fewer
    assert not v.same_surface_layout(v.surfaces[::-1])                      # another order
    assert not v.same_surface_layout((dataclasses.replace(v.surfaces[0], name="x"), *v.surfaces[1:]))
    other_body = next(b for b in v.body_names if b != v.surfaces[0].body)
    assert not v.same_surface_layout((dataclasses.replace(v.surfaces[0], body=other_body), *v.surfaces[1:]))
    assert not v.same_surface_layout((None, *v.surfaces[1:]))


def test_flight_and_trim_bit_for_bit(scenario, one_period_flight):
    fast = FlightSetup.build(scenario, TRIM, reuse=False)
    slow_sc = _checked(scenario, TRIM["wing.incidence"], TRIM["wing.twist_gain"], scenario.vehicle_source)
    slow = FlightSetup.build(slow_sc, {}, reuse=False)
    a, b = one_period_flight(fast), one_period_flight(slow)
    np.testing.assert_array_equal(a.p, b.p)
    np.testing.assert_array_equal(a.v, b.v)
    np.testing.assert_array_equal(a.work_external, b.work_external)
