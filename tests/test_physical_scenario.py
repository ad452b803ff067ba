"""The packaged physically argued scenario: its choices are the physical options, nothing is fitted, it flies."""

import math

import pytest

from ornithopter.aero.coefficients import lift_slope
from ornithopter.cli import main
from ornithopter.scenario import load_scenario, packaged_scenarios


@pytest.fixture(scope="module")
def scenario():
    return load_scenario("slow_hawk_physical")


def test_listed_by_the_scenario_command(capsys):
    assert "slow_hawk_physical" in packaged_scenarios()
    assert main(["scenario", "--list"]) == 0
    assert "slow_hawk_physical" in capsys.readouterr().out


def test_uses_the_physical_options_and_fits_nothing(scenario):
    P = scenario.aero_parameters
    assert scenario.aero_model == "wagner"
    assert (P.lift_slope, P.tail_lift_slope) == ("helmbold", "helmbold")
    assert P.tail_stall_angle > P.stall_angle                   # the low-aspect-ratio tail stalls later
    assert P.vortex_lift == pytest.approx(math.pi, rel=1e-5)
    assert 1.1 <= P.inflow_factor <= 1.2 and P.inflow_airspeed == scenario.airspeed
    # no scale factor tuned: the slopes are the finite-aspect-ratio ones
    assert (P.wing_lift_scale, P.tail_lift_scale, P.wing_drag_scale, P.tail_drag_scale) == (1.0, 1.0, 1.0, 1.0)
    veh = scenario.vehicle
    assert veh.parasite_drag is not None and veh.parasite_drag.drag_area > 0
    assert scenario.sensors is not None and "imu" in scenario.sensors and "mocap" in scenario.sensors
    # every stroke and tail setting is the published or the vehicle's own
    assert scenario.frequency == 4.7 and scenario.hold["theta13"] == pytest.approx(-0.3491)


def test_tail_slope_is_a_third_of_the_paper_tail(scenario):
    from ornithopter.aero import make_model

    m = make_model(scenario.aero_model, scenario.vehicle, params=scenario.aero_parameters)
    s = m.strips
    tail = s.slices[s.surface_names.index("tail")]
    assert m.parameter_rows[tail, 0] == pytest.approx(lift_slope("helmbold", 1.0))
    assert lift_slope("helmbold", 1.0) / (2 * math.pi) < 0.25


@pytest.mark.slow
def test_trims_and_its_orbit_is_plausible_in_power_and_tail_load(scenario):
    from ornithopter.flight import fly

    run = fly(scenario, duration=1.0, floquet=False)
    pl = run.plausibility
    assert run.trim.residual < 1e-8
    for name in ("power_budget", "weight_speed_power", "tail_load", "wing_stall", "lift_weight", "thrust_drag"):
        assert pl["checks"][name]["ok"], (name, pl["checks"][name]["value"])
    assert pl["power"]["parasite_w"] > 0
