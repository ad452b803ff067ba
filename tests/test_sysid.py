"""System identification: flight logs, equation error, output error, periodic fit, bounds, CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ornithopter.cli import main
from ornithopter.errors import InputError
from ornithopter.outputs import save_flight
from ornithopter.sysid import FlightLog, log_columns, read_log
from ornithopter.sysid.common import coloured_covariance
from ornithopter.sysid.equation_error import equation_error
from ornithopter.sysid.output_error import output_error, periodic_fit

TRUTH = {"aero.wing_lift_scale": 1.2, "aero.tail_lift_scale": 0.8}
FREE = list(TRUTH)
CH = ["u_m_s", "w_m_s", "q_rad_s", "pitch_rad", "altitude_m", "ax_b_m_s2", "az_b_m_s2"]
SIG = {"u_m_s": 0.02, "w_m_s": 0.02, "q_rad_s": 0.05, "pitch_rad": 0.005, "altitude_m": 0.005,
       "ax_b_m_s2": 0.3, "az_b_m_s2": 0.3}


@pytest.fixture(scope="module")
def base():
    from ornithopter.scenario import default_scenario

    return default_scenario().replace(strips=6, duration=1.0)


@pytest.fixture(scope="module")
def truth_run(base):
    """The scenario with lift scales off by +20 % and −20 %, re-trimmed and flown for 1 s."""
    from ornithopter.flight import fly

    sc = base.replace(aero_params={**base.aero_params, "wing_lift_scale": 1.2, "tail_lift_scale": 0.8})
    return fly(sc, floquet=False)


@pytest.fixture(scope="module")
def identification_scenario(base, truth_run):
    """The default model, with the trim parameters held at the values the truth was flown with."""
    return base.replace(trim_enabled=False, trim_initial=truth_run.trim.parameters)


@pytest.fixture(scope="module")
def clean_log(truth_run):
    return FlightLog.from_result(truth_run.result)


# ----------------------------------------------------------------------------- logs
def test_simulated_trajectory_is_a_valid_log(tmp_path, truth_run, base):
    assert list(truth_run.result.columns()) == log_columns(base.vehicle.joint_names)
    path = tmp_path / "trajectory.csv"
    truth_run.result.save(tmp_path)
    log = read_log(path, vehicle=base.vehicle, n_force_states=0)
    assert "pitch_rad" in log and len(log) >= 490
    np.testing.assert_allclose(log["pitch_rad"], truth_run.result.euler[: len(log), 1], atol=1e-9)
    # the noise estimate of a clean log is tiny; of a noisy one, close to the truth
    noisy = FlightLog.from_columns({"t_s": log.t, "q_rad_s": log["q_rad_s"]
                                    + np.random.default_rng(0).normal(0, 0.05, len(log))})
    assert noisy.noise["q_rad_s"] == pytest.approx(0.05, rel=0.2)


def _write(path, header, rows):
    path.write_text(",".join(header) + "\n" + "\n".join(",".join(map(str, r)) for r in rows) + "\n")
    return path


@pytest.mark.parametrize("header, rows, column, rule", [
    (["t_s", "pitch_deg"], [[0, 1], [0.1, 2], [0.2, 3]], "pitch_deg", "wrong units suffix"),
    (["t_s", "wobble_m"], [[0, 1], [0.1, 2], [0.2, 3]], "wobble_m", "unknown column"),
    (["t_s", "q_rad_s"], [[0, 1], [0.2, 2], [0.1, 3]], "t_s", "strictly increasing"),
    (["t_s", "q_rad_s"], [[0, 1], [0.1, 2], [0.35, 3], [0.4, 1]], "t_s", "uniform"),
    (["t_s", "q_rad_s", "u_m_s"], [[0, 1, ""], [0.1, 2, ""], [0.2, 3, ""]], "u_m_s", "at least one finite"),
    (["q_rad_s"], [[1], [2]], "t_s", "time column"),
])
def test_bad_logs_are_rejected_naming_file_column_rule(tmp_path, header, rows, column, rule):
    path = _write(tmp_path / "bad.csv", header, rows)
    with pytest.raises(InputError) as err:
        read_log(path)
    msg = str(err.value)
    assert str(path) in msg and column in msg and rule in msg, msg


def test_too_short_log_and_missing_samples(tmp_path, clean_log, identification_scenario):
    short = clean_log.window(0.0, 0.1)
    with pytest.raises(InputError, match="too short"):
        output_error(identification_scenario, short.select(CH), FREE)
    # missing samples (NaN) are accepted and skipped
    cols = {"t_s": clean_log.t, **{c: clean_log[c].copy() for c in CH}}
    cols["q_rad_s"][10:20] = np.nan
    log = FlightLog.from_columns(cols)
    assert np.isnan(log["q_rad_s"][15]) and np.isfinite(log.noise["q_rad_s"])


def test_identify_cli_rejects_bad_input(tmp_path, capsys):
    path = _write(tmp_path / "log.csv", ["t_s", "pitch_deg"], [[0, 1], [0.1, 2], [0.2, 3]])
    assert main(["identify", "--log", str(path), "--free", "aero.wing_lift_scale", "--output",
                 str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "log.csv" in err and "pitch_deg" in err and "Traceback" not in err
    good = _write(tmp_path / "good.csv", ["t_s", "q_rad_s"], [[0, 1], [0.1, 2], [0.2, 3]])
    assert main(["identify", "--log", str(good), "--free", "aero.nonsense", "--output", str(tmp_path / "o")]) == 2
    assert "aero.nonsense" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


# ----------------------------------------------------------------------------- bounds
def test_coloured_residual_bounds_match_the_scatter():
    """Linear regression with AR(1) noise: the corrected bound matches the Monte Carlo scatter, the white one does not."""
    rng = np.random.default_rng(3)
    N, rho = 400, 0.9
    t = np.linspace(0, 1, N)
    X = np.column_stack([np.ones(N), np.sin(3 * t)])
    est, ratio_w, ratio_c = [], [], []
    for _ in range(200):
        w = rng.normal(size=N)
        e = np.empty(N)
        e[0] = w[0]
        for k in range(1, N):
            e[k] = rho * e[k - 1] + np.sqrt(1 - rho**2) * w[k]
        z = X @ [1.0, 2.0] + 0.1 * e
        th, *_ = np.linalg.lstsq(X, z, rcond=None)
        r = (z - X @ th) / 0.1
        cw, cc = coloured_covariance([X[:, None, :] / 0.1], [r[:, None]])
        est.append(th)
        ratio_w.append(np.sqrt(np.diag(cw)))
        ratio_c.append(np.sqrt(np.diag(cc)))
    scatter = np.std(est, axis=0)
    white, coloured = np.mean(ratio_w, axis=0), np.mean(ratio_c, axis=0)
    assert np.all(scatter / white > 2.5)  # the white-residual bound is optimistic by a factor of several
    assert np.all(np.abs(coloured / scatter - 1) < 0.35), coloured / scatter


# ----------------------------------------------------------------------------- estimators
def test_equation_error_recovers_lift_scales(identification_scenario, clean_log):
    ident = equation_error(identification_scenario, clean_log, FREE)
    assert ident.converged
    np.testing.assert_allclose(ident.estimate, [1.2, 0.8], rtol=2e-3)
    assert np.all(ident.std < 0.01)
    assert ident.to_dict()["parameters"]["aero.wing_lift_scale"]["initial"] == 1.0


@pytest.mark.slow
def test_periodic_fit_recovers_truth_within_bounds_over_seeds(identification_scenario, clean_log):
    z = []
    for seed in range(3):
        ident = periodic_fit(identification_scenario, clean_log.select(CH).with_noise(SIG, seed=seed), FREE)
        assert ident.converged and ident.extra["cycles"] == 4
        z.append((ident.estimate - [1.2, 0.8]) / ident.std)
        assert np.all(ident.std / ident.estimate < 0.02)  # small against the values
    z = np.abs(np.array(z))
    assert np.all(z < 3.5), z
    assert all(v["r2"] > 0.98 for v in ident.fit.values())


@pytest.mark.slow
def test_output_error_multiple_shooting_and_agreement_with_equation_error(identification_scenario, clean_log):
    noisy = clean_log.select(CH).with_noise(SIG, seed=5)
    ident = output_error(identification_scenario, noisy, FREE, segments=2, max_relaxations=1)
    assert len(ident.extra["segments"]) == 2
    assert np.all(np.abs(ident.estimate - [1.2, 0.8]) < 3.5 * ident.std), (ident.estimate, ident.std)
    assert np.all(ident.std >= ident.std_white * 0.5)
    # noise-free: output error and equation error agree
    oe = output_error(identification_scenario, clean_log.select(CH), FREE, segments=1, max_relaxations=1)
    ee = equation_error(identification_scenario, clean_log, FREE)
    np.testing.assert_allclose(oe.estimate, ee.estimate, rtol=3e-3)


def test_unidentifiable_parameters_are_reported(identification_scenario, clean_log):
    """Four aerodynamic scales from the pitch-rate channel alone: never reported as a confident success."""
    free = ["aero.wing_lift_scale", "aero.wing_drag_scale", "aero.tail_lift_scale", "aero.tail_drag_scale"]
    ident = periodic_fit(identification_scenario, clean_log.select(["q_rad_s"]).with_noise({"q_rad_s": 0.05}, seed=0),
                         free)
    flags = ident.identifiability()
    assert not ident.converged or not all(f["identifiable"] for f in flags.values()), (ident.message, flags)


# ----------------------------------------------------------------------------- CLI
@pytest.mark.slow
def test_identify_and_compare_cli(tmp_path, truth_run, identification_scenario, capsys):
    save_flight(truth_run, tmp_path / "run")
    sc_file = tmp_path / "sc.toml"
    sc_file.write_text('[scenario]\nname = "t"\nduration = 1.0\n[aero]\nstrips = 6\n[trim]\nenabled = false\n'
                       f'initial = {{ "wing.incidence" = {truth_run.trim.parameters["wing.incidence"]}, '
                       f'"wing.twist_gain" = {truth_run.trim.parameters["wing.twist_gain"]} }}\n')
    out = tmp_path / "id"
    rc = main(["identify", "--scenario", str(sc_file), "--log", str(tmp_path / "run" / "trajectory.csv"),
               "--free", ",".join(FREE), "--method", "equation_error", "--output", str(out), "--quiet"])
    assert rc == 0
    doc = json.loads((out / "identification.json").read_text())
    assert set(doc) >= {"method", "converged", "parameters", "correlation", "fit"}
    assert set(doc["parameters"]["aero.wing_lift_scale"]) == {"estimate", "std", "initial"}
    assert doc["parameters"]["aero.wing_lift_scale"]["estimate"] == pytest.approx(1.2, rel=3e-3)
    assert all(set(v) == {"rms", "r2"} for v in doc["fit"].values())
    assert (out / "identification_fit.png").exists() and (out / "identification_residuals.png").exists()
    from ornithopter.scenario import load_scenario

    sc = load_scenario(out / "identified_scenario.toml")
    assert sc.aero_params["wing_lift_scale"] == pytest.approx(1.2, rel=3e-3)
    assert main(["compare", str(tmp_path / "run")]) == 0
    table = capsys.readouterr().out
    assert "pitch_amplitude_rad" in table and "0.1571" in table
    cmp = json.loads((tmp_path / "run" / "comparison.json").read_text())
    assert {r["metric"] for r in cmp["metrics"]} == {"altitude_amplitude_m", "heave_velocity_amplitude_m_s",
                                                     "heave_acceleration_max_m_s2", "pitch_amplitude_rad",
                                                     "pitch_rate_max_rad_s"}
    bad = tmp_path / "ref.toml"
    bad.write_text('[pitch_amplitude_rad]\nvalue = 9.0\nunit = "deg"\nsource = "x"\n')
    assert main(["compare", str(tmp_path / "run"), "--reference", str(bad)]) == 2
    assert "pitch_amplitude_rad.unit" in capsys.readouterr().err


# ----------------------------------------------------------------------------- convergence, bounds, lag models
def test_output_error_converged_at_the_optimum_even_when_the_optimiser_runs_out(identification_scenario, clean_log):
    """Started at the truth with 2 evaluations allowed: the optimiser stops on its limit, the fit is converged."""
    noisy = clean_log.select(CH).with_noise(SIG, seed=1)
    ident = output_error(identification_scenario, noisy, FREE, segments=1, max_relaxations=1, max_nfev=2,
                         start=TRUTH)
    assert "maximum number of function evaluations" in ident.message
    assert ident.converged and ident.extra["decrement"] < 1e-3, ident.message
    assert np.all(np.abs(ident.estimate - [1.2, 0.8]) < 3.5 * ident.std)
    # far from the optimum after one evaluation: not converged
    far = output_error(identification_scenario, noisy, FREE, segments=1, max_relaxations=1, max_nfev=1)
    assert not far.converged and far.extra["decrement"] > 1.0


@pytest.mark.slow
def test_output_error_respects_bounds_and_reports_them(identification_scenario, clean_log):
    noisy = clean_log.select(CH).with_noise(SIG, seed=2)
    ident = output_error(identification_scenario, noisy, FREE, segments=1, max_relaxations=1, max_nfev=20,
                         bounds={"aero.wing_lift_scale": (0.5, 1.1)})
    assert ident.estimate[0] <= 1.1 + 1e-12 and ident.estimate[0] == pytest.approx(1.1, abs=1e-6)
    assert ident.extra["at_bound"] == {"aero.wing_lift_scale": "upper", "aero.tail_lift_scale": None}
    doc = ident.to_dict()
    assert doc["identifiability"]["aero.wing_lift_scale"] == {**doc["identifiability"]["aero.wing_lift_scale"],
                                                              "identifiable": False, "at_bound": "upper"}
    assert doc["bounds"]["aero.tail_lift_scale"] == [1e-3, 5.0]
    with pytest.raises(InputError, match="outside the bounds"):
        output_error(identification_scenario, noisy, FREE, bounds={"aero.wing_lift_scale": (2.0, 3.0)})


def test_equation_error_lag_model_message_names_the_file(tmp_path, clean_log, capsys):
    path = tmp_path / "lag.toml"
    path.write_text('[scenario]\nname = "lag"\n[aero]\nmodel = "wagner"\nstrips = 4\n')
    from ornithopter.scenario import load_scenario

    with pytest.raises(InputError) as err:
        equation_error(load_scenario(path), clean_log, FREE)
    assert str(path) in str(err.value) and "lag states" in str(err.value)
    log = tmp_path / "log.csv"
    clean_log.select(CH).save(log)
    assert main(["identify", "--scenario", str(path), "--log", str(log), "--free", "aero.wing_lift_scale",
                 "--method", "equation_error", "--output", str(tmp_path / "o")]) == 2
    msg = capsys.readouterr().err
    assert str(path) in msg and "lag states" in msg and not (tmp_path / "o").exists()


# ----------------------------------------------------------------------------- coverage of the bounds
def _coverage_band(n, claim=0.9545, alpha=1e-3):
    """Two-sided binomial (1 − alpha) band of the number of intervals covering the truth out of n."""
    from scipy.stats import binom

    return int(binom.ppf(alpha / 2, n, claim)), int(binom.isf(alpha / 2, n, claim))


@pytest.mark.slow
def test_equation_error_bounds_cover_the_truth_as_often_as_they_claim(identification_scenario, clean_log):
    """30 noise seeds (noise on u, w, q, Θ): the ±2σ intervals cover the truth within the binomial band of 95.4 %."""
    sig = {"u_m_s": 0.02, "w_m_s": 0.02, "q_rad_s": 0.05, "pitch_rad": 0.005}
    z = []
    for seed in range(30):
        ident = equation_error(identification_scenario, clean_log.with_noise(sig, seed=100 + seed), FREE)
        z.append((ident.estimate - [1.2, 0.8]) / ident.std)
    z = np.array(z)
    lo, hi = _coverage_band(z.shape[0])
    covered = (np.abs(z) < 2).sum(axis=0)
    assert np.all((covered >= lo) & (covered <= hi)), (covered, lo, hi)
    # and the bounds are not vacuous: the normalized errors scatter on the scale of one bound
    assert np.all((z.std(axis=0) > 0.3) & (z.std(axis=0) < 1.5)), z.std(axis=0)


@pytest.mark.slow
def test_output_error_bounds_cover_the_truth(identification_scenario, clean_log):
    """6 seeds × 2 parameters of output error: ±2σ coverage within the binomial band."""
    z = []
    for seed in range(6):
        noisy = clean_log.select(CH).with_noise(SIG, seed=200 + seed)
        ident = output_error(identification_scenario, noisy, FREE, segments=1, max_relaxations=1, max_nfev=4,
                             start=TRUTH)
        assert ident.converged, ident.message
        z.append((ident.estimate - [1.2, 0.8]) / ident.std)
    z = np.abs(np.array(z)).ravel()
    lo, hi = _coverage_band(z.size)
    assert lo <= (z < 2).sum() <= hi, (z, lo, hi)
