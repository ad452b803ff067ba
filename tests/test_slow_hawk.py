"""The default vehicle reproduces the published facts of the modified Slow Hawk (docs/mass-properties.md)."""

from __future__ import annotations

import numpy as np
import pytest

from ornithopter.kinematics import relative_poses
from ornithopter.mass_properties import mass_properties, stroke_sweep
from ornithopter.vehicle import DEFAULT_VEHICLE_FILE, slow_hawk


@pytest.fixture(scope="module")
def hawk():
    return slow_hawk()


@pytest.fixture(scope="module")
def sweep(hawk):
    return stroke_sweep(hawk, points=361)


def test_structure(hawk):
    assert hawk.body_names == ("fuselage", "right_wing", "left_wing", "tail_pitch", "tail_roll")
    assert hawk.joint_names == ("theta11", "theta12", "theta13", "theta23")
    assert hawk.body("tail_roll").parent == "tail_pitch"
    assert hawk.root.com == (0.0, 0.0, 0.0)  # K_0 origin at the fuselage CG


def test_total_mass(hawk):
    assert hawk.total_mass == pytest.approx(0.4460, abs=1e-9)


def test_mass_split(hawk):
    M = hawk.total_mass
    fus = hawk.body("fuselage").mass / M
    wings = (hawk.body("right_wing").mass + hawk.body("left_wing").mass) / M
    tail = (hawk.body("tail_pitch").mass + hawk.body("tail_roll").mass) / M
    assert (fus, wings, tail) == pytest.approx((0.76, 0.19, 0.05), abs=1e-4)
    assert hawk.body("right_wing").mass == hawk.body("left_wing").mass


def test_span(hawk):
    """Tip to tip of the wing surfaces at zero wing angle is the published 1.2192 m."""
    R, r = relative_poses(hawk, np.zeros(4))
    names = hawk.body_names
    ys = []
    for s in ("right_wing", "left_wing"):
        surf = hawk.surface(s)
        b = names.index(surf.body)
        ys += [(r[b] + R[b] @ np.array(st.position))[1] for st in surf.stations]
    assert max(ys) - min(ys) == pytest.approx(1.2192, abs=1e-6)


def test_mirror_symmetry(hawk):
    rw, lw = hawk.body("right_wing"), hawk.body("left_wing")
    assert rw.com == (lw.com[0], -lw.com[1], lw.com[2])
    assert rw.joint.origin == (lw.joint.origin[0], -lw.joint.origin[1], lw.joint.origin[2])
    assert rw.inertia == lw.inertia
    np.testing.assert_allclose(rw.joint.unit_axis, -lw.joint.unit_axis)


def test_geometry_assumptions(hawk):
    """Wings hinge on top of the fuselage near the front; the tail hinge about 0.3 m aft."""
    for w in ("right_wing", "left_wing"):
        o = hawk.body(w).joint.origin
        assert o[0] > 0 and o[2] < 0
    assert hawk.body("tail_pitch").joint.origin[0] == pytest.approx(-0.30, abs=0.05)
    np.testing.assert_allclose(hawk.body("right_wing").joint.unit_axis, [-1, 0, 0])
    np.testing.assert_allclose(hawk.body("left_wing").joint.unit_axis, [1, 0, 0])
    np.testing.assert_allclose(hawk.body("tail_pitch").joint.unit_axis, [0, 1, 0])


def test_stroke(hawk):
    s = hawk.stroke
    assert s.joints == ("theta11", "theta12")
    assert s.frequency == pytest.approx(4.7)
    assert np.radians(25) <= s.amplitude <= np.radians(40)
    assert s.bias >= 0.0  # more up than down


def test_cg_shift_over_the_stroke(sweep):
    """Published: the vehicle CG moves about 0.03 m vertically over the stroke."""
    assert 0.025 <= sweep.cg_shift_m <= 0.035
    # it moves up (toward −z_0) when the wings go up
    assert sweep.com[-1, 2] < sweep.com[0, 2]


def test_moi_change_over_the_stroke(sweep):
    """Published: the moments of inertia change by up to 53.6 %; pitch and yaw strongly, roll hardly."""
    ch = sweep.moi_change_percent
    assert 45.0 <= max(ch.values()) <= 65.0
    assert ch["Iyy"] > 25.0 and ch["Izz"] > 25.0
    assert ch["Ixx"] < 10.0
    assert ch["Ixx"] < 0.25 * min(ch["Iyy"], ch["Izz"])


def test_inertia_reading_is_about_vehicle_cg(sweep, hawk):
    assert sweep.about == "com" and "vehicle centre of mass" in sweep.reading
    mp = mass_properties(hawk, sweep.theta[0])
    np.testing.assert_allclose(sweep.inertia[0], mp.inertia)


def test_file_documents_assumptions():
    """Every assumed numeric entry carries a reason: the file says 'assumed' or 'published' often."""
    text = DEFAULT_VEHICLE_FILE.read_text(encoding="utf-8")
    assert "READING" in text and "about the vehicle CG" in text
    assert text.count("assumed") >= 10 and text.count("published") >= 5


def test_conventions_figure_script_runs(tmp_path, hawk):
    """docs/figures/make_conventions_figure.py draws the committed diagram from the vehicle file."""
    import importlib.util
    from pathlib import Path

    script = Path(__file__).resolve().parents[1] / "docs" / "figures" / "make_conventions_figure.py"
    spec = importlib.util.spec_from_file_location("make_conventions_figure", script)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    out = tmp_path / "conventions.png"
    module.draw(hawk, out)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
