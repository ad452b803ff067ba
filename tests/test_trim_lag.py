"""Trim of unsteady-aerodynamics scenarios: the orbit is periodic in every state, the lag states included."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ornithopter.flight import fly
from ornithopter.rotations import euler_from_quat
from ornithopter.scenario import default_scenario
from ornithopter.trim import floquet_multipliers, trim

STRIPS = 6  # DeLaurier at 4 strips has no stage-1 trim from the default guess


@pytest.fixture(scope="module", params=["wagner", "delaurier"])
def lag_trim(request):
    sc = default_scenario().replace(aero_model=request.param, strips=STRIPS)
    return sc, trim(sc, floquet=False, workers=2)


def _states(res, k):
    """Every non-cyclic integrated state at output k: u, v, w, p, q, r, roll, pitch, θ, θ̇ and the lag states."""
    e = euler_from_quat(res.p[k, 3:7])
    return np.concatenate([res.v[k, :6], [e[2], e[1]], res.p[k, 7:], res.v[k, 6:], res.xf[k]])


def _fly(sc, tr, y0, periods):
    st = sc.setup(tr.parameters)
    sim = st.simulator()
    return sim.run(y0(sim), (0.0, periods * sc.period), output_dt=sc.period, rtol=sc.rtol, atol=sc.atol,
                   method=st.method, envelope=None)


@pytest.mark.slow
def test_one_period_returns_to_the_start_in_every_state(lag_trim):
    sc, tr = lag_trim
    st = sc.setup(tr.parameters)
    assert tr.xf0 is not None and tr.xf0.shape == (st.aero.n_states,)
    assert tr.residual <= sc.trim_tolerance
    res = _fly(sc, tr, tr.initial_state, 1)
    x0, x1 = _states(res, 0), _states(res, -1)
    np.testing.assert_array_equal(res.xf[0], tr.xf0)
    # the residual covers body, joints and lag states: one period returns within a few trim tolerances
    np.testing.assert_allclose(x1, x0, rtol=0, atol=10 * sc.trim_tolerance)
    # and the lag states are far from their quasi-steady equilibrium, which the old trim restarted from
    y_qs = st.simulator().initial_state(tr.p0, tr.v0, 0.0)
    xf_qs = y_qs[-2 - tr.xf0.size:-2]
    assert np.abs(xf_qs - tr.xf0).max() > 0.05 * np.abs(tr.xf0).max()


def test_five_periods_stay_on_the_orbit_where_the_quasi_steady_restart_drifts(lag_trim):
    sc, tr = lag_trim
    res = _fly(sc, tr, tr.initial_state, 5)
    assert res.t.size == 6
    drift = max(np.abs(_states(res, k) - _states(res, 0)).max() for k in range(6))
    # the old start (lag states in quasi-steady equilibrium) from the same body state leaves the orbit
    old = _fly(sc, tr, lambda sim: sim.initial_state(tr.p0, tr.v0, 0.0), 5)
    old_q_drift = np.abs(old.v[:, 4] - old.v[0, 4]).max()
    assert old_q_drift > 0.1  # rad/s: the lag states' restart shows in the pitch rate
    assert drift < 1e-5
    assert np.abs(res.v[:, 4] - res.v[0, 4]).max() < 1e-4 * old_q_drift


def test_trim_json_holds_the_lag_states_and_restarts_the_orbit(lag_trim):
    sc, tr = lag_trim
    d = json.loads(json.dumps(tr.to_dict()))
    lag = d["lag_states"]
    assert lag["count"] == tr.xf0.size
    np.testing.assert_array_equal(np.array(lag["values"]), tr.xf0)
    assert lag["max_abs"] == pytest.approx(np.abs(tr.xf0).max())
    assert lag["rms"] == pytest.approx(np.sqrt(np.mean(tr.xf0 ** 2)))
    other = sc.replace(strips=STRIPS + 1).setup(tr.parameters).simulator()
    with pytest.raises(ValueError, match="force-model states"):
        tr.initial_state(other)


def test_fly_starts_from_the_trimmed_lag_states():
    sc = default_scenario().replace(aero_model="wagner", strips=STRIPS, duration=0.5)
    run = fly(sc, floquet=False)
    np.testing.assert_array_equal(run.result.xf[0], run.trim.xf0)
    T = sc.period
    k = int(round(2 * T / (run.result.t[1] - run.result.t[0])))
    assert run.result.t[k] == pytest.approx(2 * T, abs=1e-9)
    assert abs(run.result.v[k, 4] - run.result.v[0, 4]) < 1e-5  # periodic after two periods, not drifting


def test_monodromy_includes_the_lag_states():
    sc = default_scenario().replace(aero_model="wagner", strips=2)
    tr = trim(sc, floquet=True, workers=2)
    nf, n = tr.xf0.size, sc.setup(tr.parameters).model.n
    assert len(tr.floquet_states) == 8 + 2 * n + nf and tr.floquet_states[-1] == f"lag_{nf - 1}"
    assert tr.monodromy.shape == (8 + 2 * n + nf,) * 2
    # the lag states feel the body: their rows of Φ are not those of states frozen at equilibrium
    assert np.abs(tr.monodromy[8 + 2 * n:, :8]).max() > 1e-3
    # the public function gives the same matrix from the same orbit
    mult, phi = floquet_multipliers(sc, tr.parameters, tr.p0, tr.v0, xf0=tr.xf0, workers=2)
    np.testing.assert_allclose(phi, tr.monodromy, rtol=0, atol=1e-9)
    np.testing.assert_allclose(np.abs(mult), np.abs(tr.floquet_multipliers), atol=1e-9)
    # without the lag states only body and joints are perturbed
    _, phi_body = floquet_multipliers(sc, tr.parameters, tr.p0, tr.v0, workers=2)
    assert phi_body.shape == (8 + 2 * n,) * 2


def test_quasi_steady_trim_is_unchanged():
    """The quasi-steady path takes no lag stage: the values of the previous implementation, to rounding.

    "To rounding" of the strips' arithmetic: the vectorised quasi-steady loop (its forces within 1e-15 of
    the scalar loop's) moves the trimmed state by up to 1.4e-12 relative; the trim's tolerance is 1e-8.
    """
    sc = default_scenario().replace(strips=6)
    tr = trim(sc, floquet=False, workers=2)
    assert tr.xf0 is None and tr.to_dict()["lag_states"] is None
    assert tr.parameters["wing.incidence"] == pytest.approx(0.2820107538343888, rel=1e-10)
    assert tr.parameters["wing.twist_gain"] == pytest.approx(0.03450372437873803, rel=1e-10)
    np.testing.assert_allclose(tr.v0[[0, 2, 4]], [5.0103325446452835, 0.9869514427685293, 0.5505719854283601],
                               rtol=1e-10)
    assert tr.pitch == pytest.approx(0.10542078231353677, rel=1e-10)
    assert tr.n_evaluations == 119 - 2 * (8 + 8)  # the previous count with the Floquet multipliers, less those
