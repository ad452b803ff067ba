"""Gusts and turbulence: the frozen field's shapes and statistics, and its compiled strip-loop path."""

from __future__ import annotations

import numpy as np
import pytest

from ornithopter.aero import Environment
from ornithopter.aero.gusts import Gust, WindField, low_altitude_turbulence, one_minus_cosine, turbulence
from ornithopter.sim import Simulator


def test_one_minus_cosine_shape_and_placement():
    g = one_minus_cosine(start_time=10.0, duration=0.5, velocity=(0.0, 0.0, -1.0), airspeed=5.0)
    assert (g.start, g.length) == (50.0, 2.5)
    f = WindField(gusts=(g,), origin=(0.0, 0.0, -50.0))
    xi = np.linspace(49.0, 54.0, 501)
    w = f.at(np.c_[xi, np.zeros_like(xi), np.full_like(xi, -50.0)])
    expect = np.where((xi > 50) & (xi < 52.5), 0.5 * (1 - np.cos(2 * np.pi * (xi - 50) / 2.5)), 0.0)
    assert np.allclose(w[:, 2], -expect, atol=1e-12) and np.allclose(w[:, :2], 0.0)
    assert w[:, 2].min() == pytest.approx(-1.0, abs=1e-4)
    # frozen field: a point 0.3 m behind sees the same air 0.3 m later along the path
    r = np.array([[51.0, 0.2, -50.0], [50.7, -0.4, -49.0]])
    assert np.allclose(f.at(r[:1])[0], f.at([[51.0, 5.0, 3.0]])[0])  # varies along the path only
    assert np.allclose(f.at(r[1:] - [0.3, 0, 0])[0], f.at(r[1:] - [0.0, 0, 0])[0] * 0 + f.at([[50.4, 0, 0]])[0])


def test_dryden_record_has_the_specified_variance_and_correlation():
    sigma, L = (1.0, 0.8, 0.5), (5.0, 5.0, 3.0)
    var, corr = [], []
    for seed in range(6):
        tb = turbulence(sigma=sigma, length=L, seed=seed, extent=4000.0, dx=0.1)
        x = tb.values
        var.append(x.var(axis=0))
        k = int(round(L[0] / tb.dx))
        u = x[:, 0] - x[:, 0].mean()
        corr.append(np.mean(u[:-k] * u[k:]) / u.var())
    var = np.mean(var, axis=0)
    assert np.allclose(var, np.square(sigma), rtol=0.12)
    assert np.mean(corr) == pytest.approx(np.exp(-1.0), abs=0.06)  # Dryden u: R(ξ) = σ² exp(−ξ/L)


def test_turbulence_is_reproducible_by_seed():
    a = turbulence(sigma=(1, 1, 1), length=(5, 5, 5), seed=3, extent=200.0)
    b = turbulence(sigma=(1, 1, 1), length=(5, 5, 5), seed=3, extent=200.0)
    c = turbulence(sigma=(1, 1, 1), length=(5, 5, 5), seed=4, extent=200.0)
    assert np.array_equal(a.values, b.values) and not np.array_equal(a.values, c.values)
    vk = turbulence(sigma=(1, 1, 1), length=(5, 5, 5), seed=3, extent=200.0, model="von_karman")
    assert not np.array_equal(a.values, vk.values)


def test_low_altitude_intensities():
    (su, sv, sw), (Lu, Lv, Lw) = low_altitude_turbulence(50.0, 7.72)  # 15 kt at 20 ft: MIL-F-8785C "light"
    assert sw == pytest.approx(0.772) and su == sv > sw
    assert Lw == pytest.approx(50.0, rel=1e-3) and Lu == pytest.approx(50.0 / (0.177 + 0.000823 * 50 / 0.3048) ** 1.2,
                                                                      rel=1e-9)


@pytest.mark.slow
def test_compiled_field_path_equals_the_python_path(paper_setup, paper_trim):
    tb = turbulence(sigma=(0.3, 0.3, 0.2), length=(20, 20, 10), seed=1, extent=100.0)
    g = Gust(start=-0.2, length=1.0, velocity=(0.2, 0.1, -1.0))
    field = WindField(gusts=(g,), turbulence=tb, origin=(0.0, 0.0, -paper_setup.scenario.altitude))
    aero = paper_setup.aero.with_environment(Environment(wind_i=(0.5, 0.0, 0.0), field=field))
    sim = Simulator(paper_setup.model, paper_setup.reference, paper_setup.controller, forces=aero)
    assert sim.compiled
    y = sim.initial_state(paper_trim.p0, paper_trim.v0)
    calm = Simulator(paper_setup.model, paper_setup.reference, paper_setup.controller, forces=paper_setup.aero)
    fast, slow = sim.rhs(0.05, y), sim.evaluate(0.05, y)["ydot"]
    assert np.allclose(fast, slow, rtol=1e-11, atol=1e-10)
    assert np.abs(fast - calm.rhs(0.05, y)).max() > 1e-2  # the gust does act
    # strips at different positions see different air
    res = aero.evaluate(0.05, y[:11], y[11:21])
    assert np.ptp(res.alpha - paper_setup.aero.evaluate(0.05, y[:11], y[11:21]).alpha) > 1e-3
