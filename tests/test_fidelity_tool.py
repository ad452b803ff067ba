"""tools/fidelity.py, the script behind docs/fidelity.md: its fit is small and physically bounded, its table reads."""

import importlib.util
from pathlib import Path

import pytest

from ornithopter.sysid.bounds import default_bounds
from ornithopter.sysid.common import check_free

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def tool():
    spec = importlib.util.spec_from_file_location("fidelity_tool", ROOT / "tools" / "fidelity.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_fit_has_at_most_three_parameters_inside_the_physical_defaults(tool):
    from ornithopter.scenario import load_scenario

    names = list(tool.FIT_BOUNDS)
    assert 1 <= len(names) <= 3
    check_free(load_scenario("slow_hawk_physical"), names)
    wide = default_bounds(names)
    for name, ((lo, hi), why) in tool.FIT_BOUNDS.items():
        assert wide[name][0] <= lo < hi <= wide[name][1], name
        assert len(why) > 40                                  # each range carries its reason
    assert set(tool.FIT_METRICS) < set(tool.METRICS) and "heave_acceleration_max_m_s2" not in tool.FIT_METRICS


def test_table_gives_values_ratios_and_the_goal(tool):
    ref = {"altitude_amplitude_m": 0.03, "heave_velocity_amplitude_m_s": 0.9, "heave_acceleration_max_m_s2": 46.1,
           "pitch_amplitude_rad": 0.1571, "pitch_rate_max_rad_s": 5.62}
    used = {k: 1.1 * v for k, v in ref.items()}
    row = {"case": "physical", "label": "x", "reference": ref, "flight_test_definition": used, "state": used,
           "ratio": {k: 1.1 for k in ref}, "within": True,
           "plausibility": {"warnings": ["tail_cl"], "checks": {"tail_cl": 1.3}, "power": {"joint_w": 6.0},
                            "tail_cl_mean": -0.8}}
    text = tool.table([row])
    assert "| x | 0.033 (1.10) | 0.99 (1.10) |" in text and "±25%: yes" in text and "`tail_cl`" in text
    doc = (ROOT / "docs" / "fidelity.md").read_text(encoding="utf-8")
    assert doc.index(tool.START) < doc.index(tool.END)
