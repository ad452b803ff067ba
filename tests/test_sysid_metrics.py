"""Metrics fit (re-trimmed orbit against reference summary metrics), periodic orbits with lag states, bounds."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ornithopter.errors import InputError
from ornithopter.sysid.bounds import at_bound, default_bounds, parse_bounds, resolve_bounds
from ornithopter.sysid.compare import load_reference
from ornithopter.scenario.parameters import with_values
from ornithopter.sysid.metrics_fit import METRICS, fit_metrics, orbit_metrics
from ornithopter.trim import trim

TRUTH = {"aero.wing_lift_scale": 1.15, "aero.tail_lift_scale": 0.85}


@pytest.fixture(scope="module")
def wagner():
    from ornithopter.scenario import default_scenario

    return default_scenario().replace(aero_model="wagner", strips=4)


@pytest.fixture(scope="module")
def synthetic_reference(wagner):
    """The five metrics of the Wagner model's lag-periodic orbit with lift scales 1.15 and 0.85, σ = 1 %."""
    sc = with_values(wagner, TRUTH)
    orbit = trim(sc, floquet=False)
    m = orbit_metrics(sc.setup(orbit.parameters), orbit.p0, orbit.v0, orbit.xf0)
    return {k: {"value": m[k], "unit": "x", "source": "model", "uncertainty": 0.01 * m[k]} for k in METRICS}


@pytest.mark.slow
def test_lag_orbit_is_periodic_in_every_state(wagner):
    """The trimmed orbit is periodic in the lag states too, under the scenario's law; restarting them is not."""
    orbit = trim(wagner, floquet=False)
    assert orbit.xf0 is not None and orbit.residual <= wagner.trim_tolerance
    st = wagner.setup(orbit.parameters)
    sim = st.simulator()
    T = wagner.period
    res = sim.run(sim.initial_state(orbit.p0, orbit.v0, 0.0, xf0=orbit.xf0), (0.0, 2 * T), output_dt=T / 32,
                  rtol=wagner.rtol, atol=wagner.atol, method=st.method)
    assert np.abs(res.xf[32] - res.xf[0]).max() < 1e-6
    assert np.abs(res.v[64, :6] - res.v[0, :6]).max() < 1e-6
    # restarting the lag states from their quasi-steady equilibrium leaves the orbit: they change by their own
    # size over a period
    tr = orbit
    r2 = sim.run(sim.initial_state(tr.p0, tr.v0, 0.0), (0.0, T), output_dt=T / 32, rtol=wagner.rtol,
                 atol=wagner.atol, method=st.method)
    assert np.abs(r2.xf[-1] - r2.xf[0]).max() > 0.1 * np.abs(r2.xf[0]).max()


@pytest.mark.slow
def test_orbit_metrics_match_the_flight_summary(paper_scenario):
    """Quasi-steady model (its trim is periodic): orbit metrics = the summary of a trimmed flight's last cycles."""
    from ornithopter.flight import fly

    sc = paper_scenario.replace(strips=6, duration=0.5)
    run = fly(sc, floquet=False)
    m = orbit_metrics(run.setup, run.trim.p0, run.trim.v0)
    s = run.summary()
    for k in METRICS:
        assert m[k] == pytest.approx(s[k], rel=2e-3), k  # one definition: refined extrema of one period or two


@pytest.mark.slow
def test_metrics_fit_recovers_known_parameters_and_flags_an_undetermined_one(wagner, synthetic_reference):
    """From the default values: lift scales recovered; Wagner's slow pole b1 reported as not identifiable."""
    free = ["aero.wing_lift_scale", "aero.tail_lift_scale", "aero.b1"]
    fit = fit_metrics(wagner, synthetic_reference, free, workers=2)
    assert fit.converged, fit.message
    np.testing.assert_allclose(fit.estimate[:2], [1.15, 0.85], rtol=2e-3)
    assert np.all(np.abs(fit.estimate[:2] - [1.15, 0.85]) < 3 * fit.std[:2] + 1e-4)
    assert np.all(fit.std[:2] / fit.estimate[:2] < 0.1)
    assert np.all(np.abs(fit.residuals) < 0.05)
    ident = fit.identifiability()
    assert ident["aero.wing_lift_scale"]["identifiable"] and ident["aero.tail_lift_scale"]["identifiable"]
    assert not ident["aero.b1"]["identifiable"] and ident["aero.b1"]["relative_std"] > 1.0
    assert fit.condition_number > 30
    # the weakest direction is (mostly) b1
    assert abs(fit.weakest_direction[2]) > 0.9
    doc = fit.to_dict()
    assert set(doc) >= {"method", "converged", "parameters", "correlation", "fit", "identifiability"}
    assert set(doc["parameters"]["aero.b1"]) >= {"estimate", "std", "initial", "lower", "upper", "at_bound"}
    json.dumps(doc)


@pytest.mark.slow
def test_metrics_fit_respects_bounds(wagner, synthetic_reference):
    """With the wing lift scale bounded below its truth the estimate stops on the bound and says so."""
    free = ["aero.wing_lift_scale", "aero.tail_lift_scale"]
    fit = fit_metrics(wagner, synthetic_reference, free, bounds={"aero.wing_lift_scale": (0.5, 1.1)}, workers=2,
                      max_nfev=15)
    assert fit.estimate[0] <= 1.1 + 1e-12 and fit.estimate[0] == pytest.approx(1.1, abs=1e-6)
    assert fit.at_bound == ["upper", None]
    assert not fit.identifiability()["aero.wing_lift_scale"]["identifiable"]
    assert fit.chi2 > 1.0  # the bound keeps it from matching


def test_metrics_fit_rejects_bad_requests_before_work(wagner, synthetic_reference):
    with pytest.raises(InputError, match="trim parameter"):
        fit_metrics(wagner, synthetic_reference, ["wing.incidence"])
    with pytest.raises(InputError, match="outside the bounds"):
        fit_metrics(wagner, synthetic_reference, ["aero.wing_lift_scale"], bounds={"aero.wing_lift_scale": (2, 3)})
    with pytest.raises(InputError, match="cannot be determined"):
        fit_metrics(wagner, {k: synthetic_reference[k] for k in METRICS[:1]},
                    ["aero.wing_lift_scale", "aero.tail_lift_scale"])


def test_bounds_defaults_overrides_and_parsing():
    b = default_bounds(["aero.wing_lift_scale", "wing.incidence", "joint.theta13", "aero.something"])
    assert b["aero.wing_lift_scale"] == (1e-3, 5.0) and b["wing.incidence"] == (-0.5, 0.5)
    assert b["aero.something"] == (-np.inf, np.inf)
    lo, hi = resolve_bounds(["aero.a2"], [0.3], parse_bounds("aero.a2=0:0.6"))
    assert lo[0] == 0.0 and hi[0] == 0.6
    with pytest.raises(InputError, match="not free"):
        resolve_bounds(["aero.a2"], [0.3], {"aero.a1": (0, 1)})
    with pytest.raises(InputError, match="NAME=LOWER:UPPER"):
        parse_bounds("aero.a2=0")
    assert at_bound([0.0, 0.5], [0.0, 0.0], [1.0, 1.0]) == ["lower", None]


def test_reference_uncertainty_key(tmp_path):
    path = tmp_path / "ref.toml"
    path.write_text('[pitch_amplitude_rad]\nvalue = 0.15\nunit = "rad"\nsource = "x"\nuncertainty = 0.01\n')
    assert load_reference(path)["pitch_amplitude_rad"]["uncertainty"] == 0.01
    path.write_text('[pitch_amplitude_rad]\nvalue = 0.15\nunit = "rad"\nsource = "x"\nuncertainty = -1\n')
    with pytest.raises(InputError) as err:
        load_reference(path)
    assert "ref.toml" in str(err.value) and "pitch_amplitude_rad.uncertainty" in str(err.value)


@pytest.mark.slow
def test_identify_metrics_cli(tmp_path, synthetic_reference, capsys):
    from ornithopter.cli import main
    from ornithopter.scenario import load_scenario

    sc_file = tmp_path / "w.toml"
    sc_file.write_text('[scenario]\nname = "w"\n[aero]\nmodel = "wagner"\nstrips = 4\n')
    ref = tmp_path / "ref.toml"
    ref.write_text("".join(f'[{k}]\nvalue = {v["value"]!r}\nunit = "{u}"\nsource = "model"\n'
                           f'uncertainty = {v["uncertainty"]!r}\n'
                           for (k, v), u in zip(synthetic_reference.items(), ["m", "m/s", "m/s^2", "rad", "rad/s"])))
    out = tmp_path / "fit"
    rc = main(["identify", "--method", "metrics", "--scenario", str(sc_file), "--reference", str(ref), "--free",
               "aero.wing_lift_scale,aero.tail_lift_scale", "--output", str(out), "--quiet"])
    assert rc == 0
    doc = json.loads((out / "identification.json").read_text())
    assert doc["method"] == "metrics" and doc["converged"] is True
    assert doc["parameters"]["aero.wing_lift_scale"]["estimate"] == pytest.approx(1.15, rel=2e-3)
    assert set(doc["fit"]) == set(METRICS) and doc["reference"] == str(ref)
    assert (out / "metrics_fit.png").exists()
    sc = load_scenario(out / "identified_scenario.toml")
    assert sc.aero_params["tail_lift_scale"] == pytest.approx(0.85, rel=2e-3) and sc.aero_model == "wagner"
    # bad requests: exit 2, one message, nothing written
    bad = tmp_path / "bad"
    for argv, words in [(["--free", "wing.incidence"], ["wing.incidence", "trim parameter"]),
                        (["--free", "aero.a2", "--bounds", "aero.a2=0.5:0.9"], ["aero.a2", "outside the bounds"]),
                        (["--free", "aero.a2", "--bounds", "aero.a2"], ["--bounds", "NAME=LOWER:UPPER"]),
                        (["--free", "aero.a2", "--log", "x.csv"], ["--log", "not a log"])]:
        assert main(["identify", "--method", "metrics", "--scenario", str(sc_file), "--output", str(bad), *argv]) == 2
        err = capsys.readouterr().err
        assert all(w in err for w in words) and "Traceback" not in err, err
    assert main(["identify", "--free", "aero.wing_lift_scale", "--output", str(bad)]) == 2
    assert "--log" in capsys.readouterr().err
    assert not bad.exists()


@pytest.mark.parametrize("extra, flag", [(["--noise", "u=0.01"], "--noise"), (["--channels", "u,w"], "--channels"),
                                         (["--segment-periods", "3"], "--segment-periods")])
def test_identify_metrics_refuses_log_options(tmp_path, capsys, extra, flag):
    from ornithopter.cli import main

    rc = main(["identify", "--method", "metrics", "--free", "aero.wing_lift_scale", "--output",
               str(tmp_path / "o"), *extra])
    err = capsys.readouterr().err
    assert rc == 2 and flag in err and "log-based" in err, err
    assert not (tmp_path / "o").exists()
