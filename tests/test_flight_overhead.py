"""Per-flight overhead cut without changing a flight: remembered kernel addresses, one aerodynamic parameter object.

A flight of a setup derived from another one (``FlightSetup.build(..., base=)``) equals, bit for bit,
the flight of the setup built afresh, for changes of the aerodynamics, the mass properties and the
control gains, and each such change really changes the flight (nothing stale is reused). The
kernels' compiled addresses are looked up once per (dispatcher, signature): later flights ask
Numba for no compile result, and fly exactly as with Numba's own lookup on every call.
"""

from __future__ import annotations

import numpy as np
import pytest
from numba.core.dispatcher import Dispatcher
from numba.experimental import function_type

from ornithopter.scenario import FlightSetup, load_scenario
from ornithopter.sim import _kernels
from ornithopter.sim._context import remember_kernel_addresses

BASE = {"wing.incidence": 0.2, "wing.twist_gain": 0.03}
CHANGES = {
    "aerodynamics": ({"wing.incidence": 0.23, "wing.twist_gain": 0.03, "aero.wing_lift_scale": 0.97}, None),
    "mass": ({"wing.incidence": 0.2, "wing.twist_gain": 0.03, "bodies.fuselage.mass": 0.36}, None),
    "gains": (BASE, (140.0, 25.0)),
}


@pytest.fixture(scope="module")
def scenario():
    return load_scenario("paper_level_flight")


def _scenario_with(scenario, gains):
    return scenario if gains is None else scenario.replace(kp=gains[0], kd=gains[1])


def _same_flight(a, b):
    assert a.completed and b.completed
    np.testing.assert_array_equal(a.t, b.t)
    np.testing.assert_array_equal(a.p, b.p)
    np.testing.assert_array_equal(a.v, b.v)
    np.testing.assert_array_equal(a.xf, b.xf)
    np.testing.assert_array_equal(a.work_external, b.work_external)
    np.testing.assert_array_equal(a.tau, b.tau)
    np.testing.assert_array_equal(a.Q, b.Q)


@pytest.mark.parametrize("what", sorted(CHANGES))
def test_derived_setup_flies_bit_for_bit_as_a_fresh_build(scenario, what, one_period_flight):
    values, gains = CHANGES[what]
    base = scenario.setup(BASE)
    changed = _scenario_with(scenario, gains)
    derived = FlightSetup.build(changed, values, base=base)
    fresh = FlightSetup.build(changed, values, reuse=False)
    _same_flight(one_period_flight(derived), one_period_flight(fresh))


@pytest.mark.parametrize("what", sorted(CHANGES))
def test_a_changed_parameter_changes_the_flight(scenario, what, one_period_flight):
    values, gains = CHANGES[what]
    base = scenario.setup(BASE)
    derived = FlightSetup.build(_scenario_with(scenario, gains), values, base=base)
    a, b = one_period_flight(base), one_period_flight(derived)
    assert a.completed and b.completed
    assert not np.array_equal(a.v[-1], b.v[-1])
    if what == "gains":
        assert derived.controller is not base.controller
    if what == "mass":
        assert not np.array_equal(derived.model.packed.inertia, base.model.packed.inertia)


def _count_compile_results(monkeypatch) -> list:
    """From here on, each dispatcher Numba is asked for a compile result is appended to the returned list."""
    calls = []
    original = Dispatcher.get_compile_result

    def counted(self, sig):
        calls.append(self)
        return original(self, sig)

    monkeypatch.setattr(Dispatcher, "get_compile_result", counted)
    return calls


def test_kernel_addresses_are_looked_up_once(scenario, monkeypatch, one_period_flight):
    assert remember_kernel_addresses()
    setup = scenario.setup(BASE)
    first = one_period_flight(setup)  # compiles or loads, and remembers the addresses
    calls = _count_compile_results(monkeypatch)
    again = one_period_flight(scenario.setup(BASE))
    assert calls == []
    _same_flight(first, again)
    # Numba's own lookups, asked on every call, give the same flight
    monkeypatch.setattr(function_type, "_get_wrapper_address", function_type._get_wrapper_address.__wrapped__)
    monkeypatch.setattr(function_type, "_get_jit_address", function_type._get_jit_address.__wrapped__)
    plain = one_period_flight(scenario.setup(BASE))
    assert calls  # the lookups really went to Numba this time
    _same_flight(first, plain)


def test_remembered_address_is_numbas(scenario):
    remember_kernel_addresses()
    sig = _kernels.RHS_FUNCTION.signature
    for lookup in (function_type._get_wrapper_address, function_type._get_jit_address):
        assert lookup.remembers
        assert lookup(_kernels._rhs, sig) == lookup.__wrapped__(_kernels._rhs, sig) > 0
        assert lookup(_kernels._rhs, sig) == lookup(_kernels._rhs, sig)


def test_other_codes_kernels_keep_numbas_lookups(monkeypatch):
    """Only this package's dispatchers are remembered: another module's kernel is asked for its compile
    result on every lookup (so its recompilation in place is seen), the package's right-hand side once."""
    from numba import njit, types
    from numba.core.typing import signature

    remember_kernel_addresses()

    @njit("float64(float64)")
    def twice(x):
        return 2.0 * x

    own = signature(types.float64, types.float64)
    rhs = _kernels.RHS_FUNCTION.signature
    function_type._get_jit_address(_kernels._rhs, rhs)  # remembered from here on
    calls = _count_compile_results(monkeypatch)
    for _ in range(3):
        assert function_type._get_jit_address(twice, own) > 0
        assert function_type._get_jit_address(_kernels._rhs, rhs) > 0
    assert calls and all(d is twice for d in calls)
    assert len(calls) >= 3


def test_aero_parameters_built_once_and_follow_an_edit(scenario):
    sc = scenario.replace(aero_params={"wing_lift_scale": 0.9})
    first = sc.aero_parameters
    assert sc.aero_parameters is first
    assert first.wing_lift_scale == 0.9
    sc.aero_params["wing_lift_scale"] = 0.8  # an edit in place is not hidden by the kept object
    assert sc.aero_parameters.wing_lift_scale == 0.8
    faster = scenario.replace(aero_params={"wing_lift_scale": 0.9, "inflow_factor": 0.5})
    assert faster.aero_parameters.inflow_airspeed == faster.airspeed
    assert faster.replace(airspeed=faster.airspeed + 1.0).aero_parameters.inflow_airspeed == faster.airspeed + 1.0


def test_a_build_without_base_derives_from_the_last_one_and_equals_a_fresh_build(scenario, one_period_flight):
    first = scenario.setup(BASE)
    values = {"wing.incidence": 0.23, "wing.twist_gain": 0.04, "bodies.fuselage.mass": 0.36,
              "aero.wing_drag_scale": 1.05}
    derived = FlightSetup.build(scenario, values)  # the default base: ``first``
    assert derived.reference is first.reference and derived.controller is first.controller
    assert derived.model.packed.geom is first.model.packed.geom
    fresh = FlightSetup.build(scenario, values, reuse=False)
    assert fresh.reference is not derived.reference and fresh.model.packed.geom is not derived.model.packed.geom
    _same_flight(one_period_flight(derived), one_period_flight(fresh))
    # another aerodynamic model and strip count: built afresh, as without a base
    other = scenario.replace(aero_model="wagner", strips=8)
    _same_flight(one_period_flight(FlightSetup.build(other, BASE)),
                 one_period_flight(FlightSetup.build(other, BASE, reuse=False)))
