"""The 3-D flight page in a real headless Chromium (Debian's chromium + chromium-driver, driven by Selenium).

The page of a trimmed flight of the paper's case is loaded from disk; the test
checks that it draws, that the picture changes as time advances, that the
wings turn relative to the fuselage by the simulated joint angles, that every
body sits where the NED-to-scene conversion puts it, and that the page made no
network request and logged no error. It also takes the README's screenshot:

    ORNITHOPTER_WRITE_SCREENSHOT=1 .venv/bin/python -m pytest tests/test_viewer_browser.py
"""

from __future__ import annotations

import io
import json
import os
import re
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest

CHROMIUM = shutil.which("chromium")
CHROMEDRIVER = shutil.which("chromedriver")
pytestmark = [pytest.mark.browser, pytest.mark.skipif(
    CHROMIUM is None or CHROMEDRIVER is None,
    reason="needs Debian's chromium and chromium-driver packages "
           "(apt-get install chromium chromium-driver; .ci/run installs them)")]

SCREENSHOT = Path(__file__).resolve().parents[1] / "docs" / "images" / "flight-view.png"
BACKGROUND = np.array([0xDD, 0xE7, 0xF0])   # scene.background of the page
WINDOW = (1280, 760)


def _png(data: bytes) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(data)).convert("RGB")).astype(int)


@pytest.fixture(scope="module")
def page(tmp_path_factory, paper_run, paper_setup):
    from ornithopter import viewer

    path = tmp_path_factory.mktemp("view") / "flight.html"
    viewer.save_html(path, paper_run, paper_setup.vehicle, forces=paper_setup.aero,
                     title="ornithopter - the paper's trimmed level flight (Slow Hawk, 5 m/s, 4.7 Hz)")
    return path


@pytest.fixture(scope="module")
def browser():
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for flag in ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync",
                 "--enable-unsafe-swiftshader", "--hide-scrollbars", f"--window-size={WINDOW[0]},{WINDOW[1]}"):
        opts.add_argument(flag)
    profile = tempfile.mkdtemp(prefix="ornithopter-chromium-")
    opts.add_argument(f"--user-data-dir={profile}")
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL", "performance": "ALL"})
    driver = webdriver.Chrome(service=Service(CHROMEDRIVER), options=opts)
    driver.set_page_load_timeout(60)
    try:
        yield driver
    finally:
        driver.quit()
        shutil.rmtree(profile, ignore_errors=True)


@pytest.fixture(scope="module")
def loaded(browser, page):
    """The page loaded; returns (requests made while loading, browser log entries)."""
    browser.get_log("performance")  # drop what the browser did before our page
    browser.get_log("browser")
    browser.get(page.as_uri())
    deadline = time.monotonic() + 30
    while not browser.execute_script("return !!(window.ornithopterView && window.ornithopterView.ready)"):
        assert time.monotonic() < deadline, "the page did not become ready in 30 s"
        time.sleep(0.05)
    time.sleep(0.3)  # let the animation loop run a few frames
    events = [json.loads(e["message"])["message"] for e in browser.get_log("performance")]
    requests = [ev["params"]["request"]["url"] for ev in events if ev["method"] == "Network.requestWillBeSent"]
    return requests, browser.get_log("browser")


def _shot(browser, t: float) -> np.ndarray:
    browser.execute_script("window.ornithopterView.setTime(arguments[0]);", float(t))
    img = _png(browser.get_screenshot_as_png())
    rect = browser.execute_script("var r = document.querySelector('#view canvas').getBoundingClientRect();"
                                  "return [r.left, r.top, r.width, r.height];")
    dpr = img.shape[1] / browser.execute_script("return window.innerWidth")
    x0, y0, w, h = (int(round(v * dpr)) for v in rect)
    return img[y0:y0 + h, x0:x0 + w]


def _matrix(browser, i: int) -> np.ndarray:
    e = browser.execute_script("return window.ornithopterView.bodyMatrix(arguments[0]);", i)
    return np.array(e).reshape(4, 4).T  # three.js stores column-major


def test_page_makes_no_request_and_logs_no_error(loaded, browser, page):
    requests, log = loaded
    assert requests == [page.as_uri()], requests              # the page itself, nothing else
    severe = [e for e in log if e["level"] == "SEVERE"]
    assert not severe, severe
    assert browser.execute_script("return window.ornithopterView.errors") == []


def test_page_draws_the_flight(loaded, browser, paper_run):
    img = _shot(browser, 0.25)
    assert img.shape[0] > 400 and img.shape[1] > 800
    drawn = np.abs(img - BACKGROUND).sum(axis=2) > 30
    assert 0.01 < drawn.mean() < 0.9, drawn.mean()             # something is drawn, not a blank or solid canvas
    colours = np.unique(img.reshape(-1, 3), axis=0).shape[0]
    assert colours > 200, colours                               # shaded meshes, lines, antialiasing
    text = browser.execute_script("return document.getElementById('readout').textContent")
    k = int(np.argmin(np.abs(paper_run.t - 0.25)))
    shown = dict(re.findall(r"^(\w+)\s+(-?[\d.]+)", text, flags=re.M))
    assert set(shown) == {"t", "altitude", "airspeed", "pitch"}, text
    assert float(shown["t"]) == pytest.approx(0.25, abs=1e-3)
    assert float(shown["altitude"]) == pytest.approx(paper_run.altitude[k], abs=1.5e-3)
    airspeed = np.linalg.norm(paper_run.velocity_body[k])        # still air in the paper's case
    assert float(shown["airspeed"]) == pytest.approx(airspeed, abs=1.5e-3)
    assert float(shown["pitch"]) == pytest.approx(np.degrees(paper_run.euler[k, 1]), abs=0.02)   # shown in degrees
    assert browser.execute_script("return window.ornithopterView.arrowCount") == 3   # wings and tail
    if os.environ.get("ORNITHOPTER_WRITE_SCREENSHOT"):
        from PIL import Image

        SCREENSHOT.parent.mkdir(parents=True, exist_ok=True)
        browser.execute_script("window.ornithopterView.setTime(0.3);")
        Image.open(io.BytesIO(browser.get_screenshot_as_png())).convert("RGB").save(SCREENSHOT, optimize=True)


def test_frames_differ_as_time_advances(loaded, browser):
    a = _shot(browser, 0.30)
    b = _shot(browser, 0.30 + 0.25 / 4.7)      # a quarter flap period later
    changed = np.abs(a - b).sum(axis=2) > 30
    assert changed.mean() > 0.005, changed.mean()
    again = _shot(browser, 0.30)
    assert np.abs(a - again).max() <= 2                         # the same instant draws the same picture
    t0 = browser.execute_script("var v = window.ornithopterView; v.setTime(0.1); v.play(); return v.time;")
    time.sleep(0.5)
    t1, renders = browser.execute_script("var v = window.ornithopterView; return [v.time, v.renders];")
    assert t1 > t0 + 0.05 and renders > 5                        # playing advances time and keeps drawing


def test_wings_turn_relative_to_the_fuselage_by_the_joint_angles(loaded, browser, paper_run, paper_setup):
    from ornithopter.kinematics import body_poses
    from ornithopter.viewer import NED_TO_SCENE

    vehicle = paper_setup.vehicle
    names = browser.execute_script("return window.ornithopterView.bodyNames")
    assert names == list(vehicle.body_names)
    wing = names.index("right_wing")
    rel = {}
    th = paper_run.theta[:, 0]
    for k in (int(np.argmin(th)), int(np.argmax(th))):    # bottom and top of the stroke
        t = float(paper_run.t[k])            # a stored sample: no interpolation in the comparison
        browser.execute_script("window.ornithopterView.setTime(arguments[0]);", t)
        M0, Mw = _matrix(browser, 0), _matrix(browser, wing)
        R_ib, r_ib = body_poses(vehicle, paper_run.p[k])
        # the page poses every body at C R_Ib, C r_Ib (NED -> scene axes)
        for b, M in ((0, M0), (wing, Mw)):
            np.testing.assert_allclose(M[:3, :3], NED_TO_SCENE @ R_ib[b], atol=2e-5)
            np.testing.assert_allclose(M[:3, 3], NED_TO_SCENE @ r_ib[b], atol=2e-5)
        rel[t] = (M0[:3, :3].T @ Mw[:3, :3], paper_run.theta[k, 0])
    (Ra, tha), (Rb, thb) = rel.values()
    turn = np.degrees(np.arccos(np.clip((np.trace(Ra.T @ Rb) - 1) / 2, -1, 1)))
    assert abs(thb - tha) > 1.0                                    # the wing really flapped between the instants
    assert turn == pytest.approx(np.degrees(abs(thb - tha)), abs=5e-3)
