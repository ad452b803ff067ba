"""The 3-D view without a browser: frame conversions, body shapes, the scene data and the page file."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from ornithopter import viewer
from ornithopter.errors import InputError
from ornithopter.kinematics import body_poses
from ornithopter.rotations import quat_from_euler, quat_to_matrix
from ornithopter.vehicle import slow_hawk
from ornithopter.vehicle.geometry import equivalent_ellipsoid, surface_outline
from ornithopter.vehicle.random import random_inertia
from ornithopter.viewer.frames import NED_TO_SCENE, ned_to_scene, rotation_to_scene, scene_quaternion

ROOT = Path(__file__).resolve().parents[1]


def _three_matrix(q):
    """three.js Matrix4.makeRotationFromQuaternion (scalar-last quaternion), written out independently."""
    x, y, z, w = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


# ----------------------------------------------------------------------------- frames
def test_ned_axes_map_to_north_up_east():
    assert np.linalg.det(NED_TO_SCENE) == pytest.approx(1.0)       # a rotation: nothing mirrored
    np.testing.assert_array_equal(ned_to_scene([1.0, 0, 0]), [1, 0, 0])   # north -> scene x
    np.testing.assert_array_equal(ned_to_scene([0, 1.0, 0]), [0, 0, 1])   # east  -> scene z
    np.testing.assert_array_equal(ned_to_scene([0, 0, 1.0]), [0, -1, 0])  # down  -> scene -y (y is up)
    pts = np.random.default_rng(0).normal(size=(5, 7, 3))
    np.testing.assert_allclose(ned_to_scene(pts), pts @ NED_TO_SCENE.T)
    with pytest.raises(ValueError):
        ned_to_scene([1.0, 2.0])


def test_level_vehicle_nose_points_north_and_belly_down_in_the_scene():
    R_sb = rotation_to_scene(np.eye(3))
    np.testing.assert_array_equal(R_sb @ [1, 0, 0], [1, 0, 0])   # nose (x_0) along north
    np.testing.assert_array_equal(R_sb @ [0, 1, 0], [0, 0, 1])   # right wing (y_0) to the east
    np.testing.assert_array_equal(R_sb @ [0, 0, 1], [0, -1, 0])  # belly (z_0) down
    # 90 deg yaw to the east: the nose points east
    R = quat_to_matrix(quat_from_euler(np.pi / 2, 0.0, 0.0))
    np.testing.assert_allclose(rotation_to_scene(R) @ [1, 0, 0], [0, 0, 1], atol=1e-15)
    # positive pitch raises the nose: scene y of the nose grows
    R = quat_to_matrix(quat_from_euler(0.0, 0.3, 0.0))
    assert (rotation_to_scene(R) @ [1, 0, 0])[1] == pytest.approx(np.sin(0.3))


def test_scene_quaternions_are_what_three_js_turns_back_into_the_rotation():
    rng = np.random.default_rng(1)
    for _ in range(50):
        eta = rng.normal(size=4)
        R = quat_to_matrix(eta)
        q = scene_quaternion(R)
        assert q.shape == (4,) and np.linalg.norm(q) == pytest.approx(1.0) and q[3] >= 0
        np.testing.assert_allclose(_three_matrix(q), NED_TO_SCENE @ R, atol=1e-14)
    Rs = np.array([quat_to_matrix(rng.normal(size=4)) for _ in range(6)]).reshape(2, 3, 3, 3)
    assert scene_quaternion(Rs).shape == (2, 3, 4)


# ----------------------------------------------------------------------------- shapes
@pytest.mark.parametrize("seed", range(5))
def test_equivalent_ellipsoid_has_the_body_inertia(seed):
    rng = np.random.default_rng(seed)
    m = float(rng.uniform(0.01, 2.0))
    J = np.array(random_inertia(rng, m))
    radii, axes = equivalent_ellipsoid(m, J)
    assert np.linalg.det(axes) == pytest.approx(1.0)
    a2 = radii ** 2
    principal = m / 5 * np.array([a2[1] + a2[2], a2[0] + a2[2], a2[0] + a2[1]])
    np.testing.assert_allclose(axes @ np.diag(principal) @ axes.T, J, rtol=1e-10, atol=1e-14 * np.abs(J).max())


def test_slow_hawk_fuselage_ellipsoid_is_a_long_slender_body():
    fus = slow_hawk().root
    radii, axes = equivalent_ellipsoid(fus.mass, fus.inertia)
    long_axis = axes[:, int(np.argmax(radii))]
    assert abs(long_axis[0]) == pytest.approx(1.0)       # along x_0 (nose to tail)
    assert 0.08 < radii.max() < 0.12 and radii.min() < 0.4 * radii.max()


def test_surface_outline_puts_leading_edge_a_quarter_chord_ahead():
    wing = slow_hawk().surface("right_wing")
    le, te = surface_outline(wing)
    for st, a, b in zip(wing.stations, le, te):
        q = np.array(st.position)
        assert np.linalg.norm(b - a) == pytest.approx(st.chord)
        np.testing.assert_allclose(a + 0.25 * (b - a), q, atol=1e-15)       # quarter-chord point
        assert a[0] > b[0]                                                   # leading edge forward (+x_0)
    from dataclasses import replace

    tilted = replace(wing, stations=tuple(replace(s, incidence=0.2) for s in wing.stations))
    le2, te2 = surface_outline(tilted)
    # positive incidence raises the leading edge toward the normal (-z_0, up)
    assert np.all(le2[:, 2] < le[:, 2]) and np.all(te2[:, 2] > te[:, 2])


# ----------------------------------------------------------------------------- scene and page
@pytest.fixture(scope="module")
def short_flight():
    """A short prescribed-stroke flight with quasi-steady aerodynamics (no trim)."""
    import ornithopter as orn
    from ornithopter.aero import QuasiSteady, Environment
    from ornithopter.control import flapping_reference, make_controller

    vehicle = slow_hawk()
    model = orn.Model(vehicle)
    aero = QuasiSteady(vehicle, environment=Environment(wind_i=(-1.0, 0.5, 0.0)))
    ref = flapping_reference(vehicle, frequency=4.7, amplitude=0.6, bias=0.3, hold={"theta13": -0.35, "theta23": 0.0})
    sim = orn.Simulator(model, ref, make_controller("prescribed"), forces=aero)
    p0 = np.r_[0, 0, -10.0, quat_from_euler(0.0, 0.1, 0.0), ref(0.0)[0]]
    v0 = np.r_[5.0, 0, 0, 0, 0, 0, ref(0.0)[1]]
    res = sim.run(sim.initial_state(p0, v0, 0.0), (0.0, 0.3), output_dt=0.005)
    return res, vehicle, aero


def test_scene_poses_are_the_body_poses_in_scene_axes(short_flight):
    res, vehicle, aero = short_flight
    ds = res.to_xarray(vehicle=vehicle, forces=aero)
    scene = viewer.scene_data(ds, vehicle, max_frames=25)
    F = len(scene["t"])
    assert F <= 25 and scene["t"][0] == res.t[0] and scene["t"][-1] == pytest.approx(res.t[-1])
    for f in (0, F // 2, F - 1):
        k = int(np.argmin(np.abs(res.t - scene["t"][f])))
        R_ib, r_ib = body_poses(vehicle, res.p[k])
        for b in range(len(vehicle.bodies)):
            pose = np.array(scene["poses"][b]).reshape(F, 7)[f]
            np.testing.assert_allclose(pose[:3], NED_TO_SCENE @ r_ib[b], atol=1e-6)
            np.testing.assert_allclose(_three_matrix(pose[3:]), NED_TO_SCENE @ R_ib[b], atol=2e-6)
    fo = scene["forces"]
    assert fo["names"] == ["right_wing", "left_wing", "tail"]
    # arrows: the surface forces turned into the scene and scaled [m/N]
    k = int(np.argmin(np.abs(res.t - scene["t"][3])))
    S = len(fo["names"])
    vec = np.array(fo["vector"]).reshape(F, S, 3)[3] / fo["scale"]
    F_i = (quat_to_matrix(res.p[k, 3:7]) @ ds["surface_force"].values[k].T).T
    np.testing.assert_allclose(vec, F_i @ NED_TO_SCENE.T, atol=1e-3 / fo["scale"])
    assert scene["readout"]["has_airspeed"]


def test_page_is_self_contained_and_carries_the_data(short_flight, tmp_path):
    res, vehicle, aero = short_flight
    path = viewer.save_html(tmp_path / "flight.html", res, vehicle, forces=aero,
                            title="a </script><b>title</b> & more")
    text = path.read_text(encoding="utf-8")
    # no external resource of any kind, and a policy forbidding fetches
    assert not re.search(r"""(src|href)\s*=\s*["']?(https?:)?//""", text)
    assert "default-src 'none'" in text
    assert "THREE" in text and viewer.three_js_source()[:200] in text
    assert text.count("</script>") == 3                           # three.js, the data, the app: nothing breaks out
    assert "<title>a &lt;/script&gt;&lt;b&gt;title&lt;/b&gt; &amp; more</title>" in text
    data = json.loads(re.search(r'<script id="flight-data" type="application/json">(.*?)</script>', text,
                                re.S).group(1))
    assert data["title"] == "a </script><b>title</b> & more"
    assert data["vehicle"] == "slow_hawk" and len(data["poses"]) == len(vehicle.bodies)
    assert len(data["t"]) == res.t.size


def test_bundled_three_js_is_the_pinned_build_with_its_licence():
    pkg = json.loads((ROOT / "tools" / "threejs" / "package.json").read_text())
    static = Path(viewer.__file__).parent / "static"
    assert viewer.THREE_VERSION == pkg["devDependencies"]["three"]
    lic = (static / "three.LICENSE.txt").read_text()
    assert "MIT License" in lic and f"three.js {viewer.THREE_VERSION}" in lic
    src = viewer.three_js_source()
    assert src.startswith("/* three.js") and "var THREE=" in src and "OrbitControls" in src


def test_dataset_without_vehicle_or_with_other_joints_is_rejected(short_flight, tmp_path):
    res, vehicle, _ = short_flight
    ds = res.to_xarray()                    # no vehicle stored
    with pytest.raises(InputError, match="holds no vehicle"):
        viewer.flight_html(ds)
    from ornithopter.vehicle.random import random_vehicle

    with pytest.raises(InputError, match="joints differ"):
        viewer.flight_html(ds, random_vehicle(0, 5))
    with pytest.raises(InputError, match="no trajectory.nc"):
        viewer.open_run(tmp_path)


def test_gif_and_mp4_renders(short_flight, tmp_path):
    from PIL import Image

    res, vehicle, aero = short_flight
    gif = viewer.save_video(tmp_path / "f.gif", res, vehicle, fps=10, speed=0.5, duration=0.25)
    im = Image.open(gif)
    assert im.format == "GIF" and im.size == (800, 448)
    assert im.n_frames == 6                                     # 0.25 s at 0.5x and 10 frames/s, both ends
    frames = []
    for i in (0, 3):
        im.seek(i)
        frames.append(np.asarray(im.convert("RGB"), dtype=int))
    assert (np.abs(frames[0] - frames[1]).sum(axis=2) > 30).mean() > 0.002     # the picture moves
    assert (np.abs(frames[0] - 255).sum(axis=2) > 30).mean() > 0.01           # and is not blank
    imageio_ffmpeg = pytest.importorskip("imageio_ffmpeg", reason="MP4 needs the 'video' extra")
    mp4 = viewer.save_video(tmp_path / "f.mp4", res, vehicle, fps=10, speed=0.5, duration=0.25)
    n, _ = imageio_ffmpeg.count_frames_and_secs(str(mp4))
    assert n == 6
    with pytest.raises(InputError, match="must end in"):
        viewer.save_video(tmp_path / "f.avi", res, vehicle)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f.gif", "f.mp4"]  # nothing half-written
