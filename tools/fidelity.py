"""The fidelity table of docs/fidelity.md: the paper setting, the physical scenario and a fit, against the flight test.

For each case: the five flight-test metrics (Grauer & Hubbard 2009; the packaged
reference ``slow_hawk_flight_test``) computed the way the flight test measured them
(from the scenario's sensors, ``ornithopter.sysid.compare.sensor_metrics``) and
from the states (``summary.json``), their ratios to the flight test, and the
flight's plausibility diagnostics (``ornithopter.plausibility``).

Cases:

- ``paper``: the paper setting (``paper_flight_test``: the paper's case with the
  assumed flight-test sensors);
- ``physical``: ``slow_hawk_physical`` trimmed from several starting guesses of its
  trim parameters; every distinct orbit reached is a row;
- ``fitted``: ``slow_hawk_physical`` with at most three parameters fitted to the
  four metrics whose state and sensor definitions agree (``FIT_METRICS``) within
  physical bounds (``FIT_BOUNDS``, with their sources) by
  ``ornithopter.sysid.metrics_fit.fit_metrics``; the heave acceleration is left out
  of the fit because the model's state metric (max |a_z| without gravity) is not
  what the flight test's accelerometer read, and is reported from the sensors.

Usage::

    python tools/fidelity.py                   # run everything, rewrite the table in docs/fidelity.md
    python tools/fidelity.py --json out.json   # also the numbers as JSON
    python tools/fidelity.py --no-fit          # the paper and physical rows only (minutes less)
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "fidelity.md"
START, END = "<!-- fidelity-table:start -->", "<!-- fidelity-table:end -->"

METRICS = ("altitude_amplitude_m", "heave_velocity_amplitude_m_s", "heave_acceleration_max_m_s2",
           "pitch_amplitude_rad", "pitch_rate_max_rad_s")
SHORT = {"altitude_amplitude_m": "Δh [m]", "heave_velocity_amplitude_m_s": "w [m/s]",
         "heave_acceleration_max_m_s2": "a_z [m/s²]", "pitch_amplitude_rad": "Θ [rad]",
         "pitch_rate_max_rad_s": "q [rad/s]"}
#: Starting guesses of the physical scenario's trim parameters (incidence [rad], twist gain [s]).
GUESSES = ({"wing.incidence": 0.2, "wing.twist_gain": 0.05}, {"wing.incidence": 0.1, "wing.twist_gain": 0.08},
           {"wing.incidence": 0.3, "wing.twist_gain": 0.03}, {"wing.incidence": 0.15, "wing.twist_gain": 0.02},
           {"wing.incidence": 0.25, "wing.twist_gain": 0.1})
#: Metrics the fit matches: those whose state-based and flight-test definitions agree.
FIT_METRICS = ("altitude_amplitude_m", "heave_velocity_amplitude_m_s", "pitch_amplitude_rad", "pitch_rate_max_rad_s")
#: Fitted parameters and their physical bounds, with the reason for each range.
FIT_BOUNDS = {
    "stroke.amplitude": ((0.44, 0.70), "rad: the vehicle file's assumed +-34.4 deg lies in the +-25..40 deg range of "
                                       "four-bar flapping drives of this class (slow_hawk.toml)"),
    "aero.stall_angle": ((0.26, 0.61), "rad: from the static stall of thin cambered plates at Re 1e5, 15 deg "
                                       "(Mueller 2001), to 35 deg, the dynamic-stall angle of airfoils pitching at "
                                       "k > 0.1 (McCroskey 1981)"),
    "aero.wing_lift_scale": ((0.9, 1.25), "of Helmbold's slope: a rigid wing's 0.9-1 (Helmbold 1942 vs lifting "
                                          "line) to the 10-25 % higher slope of compliant membrane wings "
                                          "(Song et al., AIAA J. 46(8), 2008)"),
}
#: The goal: unfitted within 25 %, fitted within 15 %, of the flight test.
TOLERANCE = {"paper": 0.25, "physical": 0.25, "fitted": 0.15}


def _sensor_metrics(run, window):
    from ornithopter.sensors import Sensors
    from ornithopter.sysid.compare import sensor_metrics

    sc = run.scenario
    if sc.sensors is None:
        return {}
    table = Sensors.from_dict(sc.sensors).measure(run.result, gravity=run.setup.model.gravity)
    return sensor_metrics(table, window, mocap_rate=(sc.sensors.get("mocap") or {}).get("rate"))


def _row(case, label, run, reference):
    s = run.summary()
    sensors = _sensor_metrics(run, s["window_s"])
    pl = s["plausibility"]
    out = {"case": case, "label": label,
           "trim": None if run.trim is None else dict(run.trim.parameters),
           "pitch_rad": None if run.trim is None else float(run.trim.pitch),
           "state": {m: s[m] for m in METRICS}, "sensors": sensors, "reference": {m: reference[m]["value"]
                                                                                 for m in METRICS}}
    used = {m: sensors.get(m, s[m]) for m in METRICS}
    out["flight_test_definition"] = used
    out["ratio"] = {m: used[m] / reference[m]["value"] for m in METRICS}
    out["within"] = all(abs(r - 1.0) <= TOLERANCE[case] for r in out["ratio"].values())
    out["plausibility"] = {"warnings": pl["warnings"],
                           "checks": {k: c["value"] for k, c in pl["checks"].items()},
                           "power": pl["power"], "balance": pl["balance"],
                           "tail_cl_mean": pl["surfaces"].get("tail", {}).get("cl_mean")}
    return out


def _fly_orbit(scenario, tr):
    from ornithopter.flight import FlightRun, prepare, simulate_flight

    t0 = time.perf_counter()
    setup = prepare(scenario, tr.parameters)
    res, autopilot = simulate_flight(setup, tr, duration=2.0)
    return FlightRun(scenario=scenario, setup=setup, trim=tr, result=res, wall_time=time.perf_counter() - t0,
                     autopilot=autopilot)


def physical_orbits(scenario, log):
    """Distinct trimmed orbits of the scenario from :data:`GUESSES` (trim parameters within 1e-4 are one orbit)."""
    from ornithopter.trim import TrimError, trim

    orbits = []
    for g in GUESSES:
        try:
            tr = trim(scenario.replace(trim_initial=g), floquet=True)
        except TrimError as exc:
            log(f"  guess {g}: no trim ({str(exc)[:80]}...)")
            continue
        key = tuple(tr.parameters[k] for k in sorted(tr.parameters))
        same = [o for o in orbits if max(abs(a - b) for a, b in zip(o[0], key)) < 1e-4]
        log(f"  guess {g}: {tr.parameters}, pitch {tr.pitch:.4f}" + (" (already found)" if same else ""))
        if same:
            same[0][2].append(g)
        else:
            orbits.append((key, tr, [g]))
    return [(tr, guesses) for _, tr, guesses in orbits]


def fit(scenario, log, max_nfev):
    from ornithopter.sysid.metrics_fit import fit_metrics

    bounds = {k: v[0] for k, v in FIT_BOUNDS.items()}
    return fit_metrics(scenario, "slow_hawk_flight_test", list(FIT_BOUNDS), bounds=bounds, metrics=list(FIT_METRICS),
                       max_nfev=max_nfev, workers=2, progress=lambda n: log(f"  fit: {n} trims"))


def _near_bound(res, at_bound, share=1e-3):
    """Per parameter "lower"/"upper" when on a bound or within ``share`` of its range from it, else None."""
    out = list(at_bound(res.estimate, res.lower, res.upper))
    for i, (x, lo, hi) in enumerate(zip(res.estimate, res.lower, res.upper)):
        if out[i] is None and math.isfinite(hi - lo):
            if x - lo <= share * (hi - lo):
                out[i] = "lower (within 0.1 % of the range)"
            elif hi - x <= share * (hi - lo):
                out[i] = "upper (within 0.1 % of the range)"
    return out


def _fmt(x, n=3):
    return "—" if x is None or (isinstance(x, float) and not math.isfinite(x)) else f"{x:.{n}g}"


def table(rows, fitted=None) -> str:
    """The markdown of the fidelity table and the plausibility rows."""
    ref = rows[0]["reference"]
    head = "| case | " + " | ".join(SHORT[m] for m in METRICS) + " | within goal | plausibility warnings |"
    lines = [head, "|---" * (len(METRICS) + 3) + "|",
             "| flight test | " + " | ".join(_fmt(ref[m]) for m in METRICS) + " | | |"]
    for r in rows:
        cells = [f"{_fmt(r['flight_test_definition'][m])} ({r['ratio'][m]:.2f})" for m in METRICS]
        goal = f"±{TOLERANCE[r['case']]:.0%}: " + ("yes" if r["within"] else "no")
        warn = ", ".join(f"`{w}`" for w in r["plausibility"]["warnings"]) or "none"
        lines.append(f"| {r['label']} | " + " | ".join(cells) + f" | {goal} | {warn} |")
    lines += ["", "Values as the flight test measured them (sensor channels; ratio to the flight test in "
              "parentheses). The state-based metrics (`summary.json`):", "",
              "| case | " + " | ".join(SHORT[m] for m in METRICS) + " |", "|---" * (len(METRICS) + 1) + "|"]
    for r in rows:
        lines.append(f"| {r['label']} | " + " | ".join(_fmt(r["state"][m]) for m in METRICS) + " |")
    lines += ["", "Plausibility diagnostics:", "",
              "| case | wing C_L max | tail C_L max | tail C̄_L | wing stalled | k (mean chord) | joint power [W] | "
              "W U / P | tail lift / W |", "|---" * 9 + "|"]
    for r in rows:
        c = r["plausibility"]["checks"]
        lines.append(f"| {r['label']} | {_fmt(c.get('wing_cl'))} | {_fmt(c.get('tail_cl'))} | "
                     f"{_fmt(r['plausibility']['tail_cl_mean'])} | {_fmt(c.get('wing_stall'))} | "
                     f"{_fmt(c.get('reduced_frequency'))} | {_fmt(r['plausibility']['power']['joint_w'])} | "
                     f"{_fmt(c.get('weight_speed_power'))} | {_fmt(c.get('tail_load'))} |")
    if fitted is not None:
        lines += ["", "Fitted parameters (Cramér–Rao standard deviations for a 10 % uncertainty of each "
                  "flight-test number, scaled by √(χ²/dof) when the residuals exceed it):", "",
                  "| parameter | start | estimate | std | bounds | at a bound | why these bounds |", "|---" * 7 + "|"]
        for i, name in enumerate(fitted["names"]):
            lines.append(f"| `{name}` | {_fmt(fitted['initial'][i], 4)} | {_fmt(fitted['estimate'][i], 4)} | "
                         f"{_fmt(fitted['std_scaled'][i], 2)} | [{fitted['lower'][i]:g}, {fitted['upper'][i]:g}] | "
                         f"{fitted['at_bound'][i] or 'no'} | {FIT_BOUNDS[name][1]} |")
        lines.append(f"\nFit: {fitted['message']}; χ² = {fitted['chi2']:.3g} over {len(FIT_METRICS)} metrics, "
                     f"{fitted['evaluations']} trims, {fitted['wall_time']:.0f} s.")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", help="also write the numbers to this JSON file")
    ap.add_argument("--no-fit", action="store_true", help="skip the fit")
    ap.add_argument("--max-nfev", type=int, default=12, help="residual evaluations of the fit (default 12)")
    ap.add_argument("--no-doc", action="store_true", help="print the table instead of rewriting docs/fidelity.md")
    args = ap.parse_args(argv)

    from ornithopter.scenario import load_scenario
    from ornithopter.sysid.compare import load_reference
    from ornithopter.sysid.bounds import at_bound
    from ornithopter.trim import trim

    def log(msg):
        print(msg, file=sys.stderr, flush=True)

    data = ROOT / "src" / "ornithopter" / "scenario" / "data"
    reference = load_reference("slow_hawk_flight_test")
    rows = []
    log("paper setting (paper_flight_test)")
    paper = load_scenario(data / "paper_flight_test.toml")
    rows.append(_row("paper", "paper setting", _fly_orbit(paper, trim(paper, floquet=True)), reference))
    log("physical scenario (slow_hawk_physical), orbits from several guesses")
    phys = load_scenario(data / "slow_hawk_physical.toml")
    orbits = physical_orbits(phys, log)
    for i, (tr, guesses) in enumerate(orbits):
        label = f"physical, orbit {i + 1} (incidence {tr.parameters['wing.incidence']:.3f} rad, twist gain " \
                f"{tr.parameters['wing.twist_gain']:.4f} s; from {len(guesses)} of {len(GUESSES)} guesses)"
        row = _row("physical", label, _fly_orbit(phys, tr), reference)
        row["guesses"] = guesses
        row["floquet_moduli_max"] = max(abs(z) for z in tr.floquet_multipliers) if tr.floquet_multipliers is not None \
            else None
        rows.append(row)
    fitted = None
    if not args.no_fit:
        log("fit of " + ", ".join(FIT_BOUNDS))
        res = fit(phys, log, args.max_nfev)
        est = dict(zip(res.names, (float(x) for x in res.estimate)))
        fitted = {"names": list(res.names), "estimate": [float(x) for x in res.estimate],
                  "std": [float(x) for x in res.std], "std_scaled": [float(x) for x in res.std_scaled],
                  "initial": [float(x) for x in res.initial], "lower": [float(x) for x in res.lower],
                  "upper": [float(x) for x in res.upper], "at_bound": _near_bound(res, at_bound),
                  "chi2": float(res.chi2), "message": res.message, "evaluations": int(res.evaluations),
                  "wall_time": float(res.wall_time), "converged": bool(res.converged),
                  "correlation": [[float(x) for x in r] for r in res.correlation]}
        from ornithopter.scenario.parameters import with_values

        sc_fit = with_values(phys, est, source=phys.file)
        tr = trim(sc_fit.replace(trim_initial=dict(res.trim_parameters)), floquet=True)
        rows.append(_row("fitted", "fitted: " + ", ".join(f"{k} = {v:.4g}" for k, v in est.items()),
                         _fly_orbit(sc_fit, tr), reference))
        rows[-1]["fit"] = fitted
    text = table(rows, fitted)
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=1, default=float) + "\n")
    if args.no_doc:
        print(text)
    else:
        doc = DOC.read_text(encoding="utf-8")
        i, j = doc.index(START), doc.index(END)
        DOC.write_text(doc[:i + len(START)] + "\n" + text + "\n" + doc[j:], encoding="utf-8")
        log(f"wrote the table into {DOC}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
