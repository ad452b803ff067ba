"""Plausibility diagnostics of a flight: is the aerodynamics it flew on physically believable?

Over the summary's window (the last two complete flap cycles) of a flight, from
its own trajectory and aerodynamic model (every sample's loads by
:meth:`~ornithopter.aero.AeroModel.evaluate`):

- **per surface**: the lift coefficient C_L(t) = Σ L_s / Σ ½ ρ U_s² c_s Δy_s
  (local dynamic pressure), its range and its cycle mean on the flight speed,
  C̄_L = L̄ / (½ ρ Ū² S), against the attainable maximum; the stalled fraction
  of area-time (strips beyond the stall angle the model uses); the reduced
  frequency k = π f c / Ū at the root, mean (S / span) and tip chord;
- **power budget**: the mean joint power P = ⟨Σ τ_j θ̇_j⟩ against momentum
  theory over the stroke disk P_i = k_i W² / (2 ρ S_d Ū) (S_d = π b²/4,
  k_i = 1.2), the profile power P_pro = ⟨½ ρ C_D,pro Σ_wing strips c Δy U_s³⟩
  (C_D,pro = 0.02) and the parasite power ½ ρ Ū³ S_f C_D,f of the vehicle's
  ``parasite_drag``; and W Ū / P;
- **balance**: the cycle-mean aerodynamic force in the inertial frame: lift
  (up) over weight, the wings' thrust along the mean flight direction and the
  drag of the rest, the tail's share of the lift.

Each check compares one number with a documented range (:data:`CHECKS`,
docs/fidelity.md); :func:`diagnose` returns everything as a JSON-ready dict whose
``warnings`` lists the checks outside their range. :meth:`ornithopter.flight.FlightRun.summary`
stores it under ``plausibility``.

This module takes a flight duck-typed (``scenario``, ``setup``, ``result``) and
does not import :mod:`ornithopter.flight`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .layout import ETA, THETA_DOT, V_THETA
from .metrics import airspeed
from .rotations import quat_to_matrix

__all__ = ["CHECKS", "Check", "diagnose"]

#: Standard gravity [m/s^2].
_G = 9.80665
#: Induced-power factor of the budget's momentum estimate (Pennycuick 2008: 1.1–1.2).
INDUCED_FACTOR = 1.2
#: Profile drag coefficient of the budget's profile-power estimate (thin cambered plates and membranes at
#: Re ≈ 1e5: 0.015–0.03, Pennycuick 2008; Mueller 2001).
PROFILE_CD = 0.02


@dataclass(frozen=True)
class Check:
    """One plausibility check: a diagnostic number and the range in which it is physically believable.

    Attributes
    ----------
    name : str
        Key in ``plausibility.checks`` and ``plausibility.warnings``.
    low, high : float
        The range (inclusive; ``-inf`` / ``inf`` for one-sided checks).
    what : str
        The number checked, in words.
    why : str
        The reason for the range, with its source.
    """

    name: str
    low: float
    high: float
    what: str
    why: str


#: The checks, by name (docs/fidelity.md lists them with their sources).
CHECKS = {c.name: c for c in (
    Check("wing_cl", -2.0, 2.0, "largest |C_L(t)| of a wing surface (local dynamic pressure)",
          "static C_L,max of thin cambered plates at Re ~ 1e5 is 1.0-1.2 (Mueller 2001); dynamic stall "
          "at k > 0.1 raises it transiently to 1.5-2 (McCroskey 1981)"),
    Check("tail_cl", -1.2, 1.2, "largest |C_L(t)| of the tail (local dynamic pressure)",
          "an aspect-ratio-1 flat plate reaches C_L,max 1.1-1.2 near 40 deg at Re 1e5 (Torres & Mueller 2004); "
          "the check holds the tail to its static maximum: a trim that relies on the tail's dynamic overshoot "
          "(it pitches and plunges with the fuselage at k = 0.5-0.6) is not a robust trim"),
    Check("wing_stall", 0.0, 0.15, "stalled fraction of the wings' area-time (|alpha| beyond the model's stall angle)",
          "beyond it the strip model flies on its flat-plate branch, which represents separated flapping flow "
          "crudely; a design with more than 15 % of its area-time stalled is not what the model describes"),
    Check("tail_stall", 0.0, 0.05, "stalled fraction of the tail's area-time",
          "a trimmed tail works in attached flow; a stalled tail has no pitch stiffness to offer"),
    Check("reduced_frequency", 0.0, math.inf, "reduced frequency k = pi f c / U at the wings' mean chord",
          "quasi-steady holds for k <~ 0.1; a lag model (wagner) covers k <~ 0.3; added mass and a "
          "lag (delaurier) to about 1 (Theodorsen 1935; DeLaurier 1993; Leishman 2006)"),
    Check("power_budget", 0.5, 3.0, "mean joint power over the induced + profile + parasite estimate",
          "a flapping wing's propulsive efficiency is 0.3-0.8 of the momentum-theory ideal (Pennycuick 2008; "
          "Ellington 1984); more than 3x the estimate is a wing doing work on nothing"),
    Check("weight_speed_power", 2.0, 25.0, "weight x speed / mean joint power",
          "5-10 for birds and good ornithopters; below 2 is suspect (Pennycuick 2008; physics notes 11)"),
    Check("lift_weight", 0.95, 1.05, "cycle-mean aerodynamic lift (up, inertial) over weight",
          "a periodic level orbit carries its weight on the cycle mean; outside 5 % the run is not a level orbit"),
    Check("thrust_drag", -0.05, 0.05, "cycle-mean (wing thrust - drag of the rest) over weight",
          "a periodic orbit at constant mean speed balances thrust and drag on the cycle mean"),
    Check("tail_load", -0.2, 0.2, "cycle-mean tail lift over weight",
          "trim tail loads of conventional and flapping aircraft are a few to 15 % of the weight; a tail "
          "carrying more is fighting the wing"),
)}

#: Mean-chord reduced-frequency limit of each aerodynamic model (``reduced_frequency``'s high end).
REDUCED_FREQUENCY_LIMIT = {"quasi_steady": 0.1, "wagner": 0.3, "delaurier": 1.0}


def _window(result, period, cycles):
    return result.cycle_window(period, cycles)


def _mean(y, t):
    return float(np.trapezoid(y, t, axis=0) / (t[-1] - t[0])) if t.size > 1 else float(np.mean(y))


def diagnose(run, *, cycles: int = 2) -> dict:
    """The plausibility diagnostics of a flight (see the module docstring).

    Parameters
    ----------
    run : FlightRun or any object with ``scenario``, ``setup`` and ``result``
        The flight (:class:`~ornithopter.flight.FlightRun`).
    cycles : int
        Complete flap cycles at the end of the run to average over (the summary's 2).

    Returns
    -------
    dict
        ``surfaces`` (per surface: ``group``, ``aspect_ratio``, ``area_m2``, ``cl_min``, ``cl_max``,
        ``cl_mean``, ``cl_max_attainable``, ``stall_angle_rad``, ``stalled_fraction``, ``lift_mean_n``,
        ``reduced_frequency`` {root, mean, tip}); ``power`` (``joint_w``, ``induced_w``, ``profile_w``,
        ``parasite_w``, ``estimate_w``, ``joint_over_estimate``, ``weight_speed_over_power``); ``balance``
        (``weight_n``, ``lift_n``, ``lift_over_weight``, ``wing_lift_n``, ``tail_lift_n``, ``thrust_n``,
        ``drag_n``, ``thrust_minus_drag_over_weight``); ``checks`` (per check: ``value``, ``low``, ``high``,
        ``ok``, ``what``, ``why``); ``warnings`` (names of the checks outside their range) and
        ``window_s``. Without aerodynamics: ``{"warnings": [], "checks": {}}`` and a ``note``.
    """
    sc = run.scenario
    setup = run.setup
    res = run.result
    aero = setup.disturbed_aero() if hasattr(setup, "disturbed_aero") else setup.aero
    if aero is None or not hasattr(aero, "evaluate"):
        return {"warnings": [], "checks": {}, "note": "no aerodynamic model"}
    vehicle = setup.vehicle
    m = _window(res, sc.period, cycles)
    t = res.t[m]
    idx = np.flatnonzero(m)
    strips = aero.strips
    rho = aero.environment.density
    weight = vehicle.total_mass * _G
    area = strips.strip_area
    groups = strips.surface_groups
    stall = aero.parameter_rows[:, 4]
    ns_surf = len(strips.slices)
    N = idx.size
    cl_t = np.zeros((N, ns_surf))
    lift_t = np.zeros((N, ns_surf))
    stalled = np.zeros((N, ns_surf))
    force_i = np.zeros((N, ns_surf, 3))
    parasite_i = np.zeros((N, 3))
    profile = np.zeros(N)
    wing = np.array([groups[i] == "wing" for i in strips.surface])
    for n, k in enumerate(idx):
        xk = res.xf[k] if res.xf.shape[1] else None
        out = aero.evaluate(float(res.t[k]), res.p[k], res.v[k], xk)
        R = quat_to_matrix(res.p[k, ETA])
        U2 = out.airspeed ** 2
        for s, sl in enumerate(strips.slices):
            q = 0.5 * rho * np.sum(U2[sl] * area[sl])
            lift_t[n, s] = out.lift[sl].sum()
            cl_t[n, s] = lift_t[n, s] / q if q > 0 else 0.0
            stalled[n, s] = np.sum(area[sl] * (np.abs(out.alpha[sl]) > stall[sl])) / np.sum(area[sl])
            force_i[n, s] = R @ out.force_0[sl].sum(axis=0)
        parasite_i[n] = R @ out.parasite_force_0
        profile[n] = 0.5 * rho * PROFILE_CD * np.sum(area[wing] * out.airspeed[wing] ** 3)
    # mean flight: direction of the mean air-relative velocity, and the mean airspeed
    vel_i = np.einsum("kij,kj->ki", quat_to_matrix(res.p[idx][:, ETA]), res.v[idx, 0:3]) - np.asarray(sc.wind)
    v_mean = np.array([_mean(vel_i[:, j], t) for j in range(3)])
    e_v = v_mean / np.linalg.norm(v_mean) if np.any(v_mean) else np.array([1.0, 0.0, 0.0])
    U = _mean(airspeed(res, sc.wind)[idx], t)      # the mean airspeed, as the trim defines it
    q_inf = 0.5 * rho * U * U
    f = sc.frequency
    surfaces = {}
    for s, sl in enumerate(strips.slices):
        name = strips.surface_names[s]
        S = float(strips.area[s])
        c = strips.chord[sl]
        AR = float(strips.aspect_ratio[s])
        group = groups[s]
        surfaces[name] = {
            "group": group, "aspect_ratio": AR, "area_m2": S,
            "cl_min": float(cl_t[:, s].min()), "cl_max": float(cl_t[:, s].max()),
            "cl_mean": _mean(lift_t[:, s], t) / (q_inf * S) if q_inf > 0 else None,
            "cl_max_attainable": CHECKS["wing_cl" if group == "wing" else "tail_cl"].high,
            "stall_angle_rad": float(np.median(stall[sl])),
            "stalled_fraction": _mean(stalled[:, s], t),
            "lift_mean_n": _mean(lift_t[:, s], t),
            "reduced_frequency": {"root": math.pi * f * float(c[0]) / U, "tip": math.pi * f * float(c[-1]) / U,
                                  "mean": math.pi * f * (S / float(strips.span[s])) / U} if U > 0 else None,
        }
    # power: joints, and the estimates
    tau_dot = np.sum(res.tau[idx][:, V_THETA:] * res.v[idx][:, THETA_DOT], axis=1)
    p_joint = _mean(tau_dot, t)
    span = 2.0 * max(float(strips.span[s]) for s in range(ns_surf) if groups[s] == "wing") if any(
        g == "wing" for g in groups) else 0.0
    disk = math.pi * span * span / 4.0
    p_ind = INDUCED_FACTOR * weight * weight / (2.0 * rho * disk * U) if disk > 0 and U > 0 else float("nan")
    p_pro = _mean(profile, t)
    drag = getattr(vehicle, "parasite_drag", None)
    p_par = 0.5 * rho * U ** 3 * drag.drag_area if drag is not None else 0.0
    p_est = p_ind + p_pro + p_par
    power = {"joint_w": p_joint, "induced_w": p_ind, "profile_w": p_pro, "parasite_w": p_par, "estimate_w": p_est,
             "joint_over_estimate": p_joint / p_est if p_est > 0 else None,
             "weight_speed_over_power": weight * U / p_joint if p_joint > 0 else None}
    # balance, inertial frame: up is -z (NED)
    mean_f = np.array([[_mean(force_i[:, s, j], t) for j in range(3)] for s in range(ns_surf)])
    mean_par = np.array([_mean(parasite_i[:, j], t) for j in range(3)])
    total = mean_f.sum(axis=0) + mean_par
    is_wing = np.array([g == "wing" for g in groups])
    wing_f = mean_f[is_wing].sum(axis=0)
    rest_f = mean_f[~is_wing].sum(axis=0) + mean_par
    tail_lift = float(-mean_f[~is_wing].sum(axis=0)[2]) if (~is_wing).any() else 0.0
    thrust = float(wing_f @ e_v)
    drag_rest = float(-(rest_f @ e_v))
    balance = {"weight_n": weight, "lift_n": float(-total[2]), "lift_over_weight": float(-total[2] / weight),
               "wing_lift_n": float(-wing_f[2]), "tail_lift_n": tail_lift, "thrust_n": thrust, "drag_n": drag_rest,
               "thrust_minus_drag_over_weight": (thrust - drag_rest) / weight}
    # checks
    wing_cl = [max(abs(v["cl_min"]), abs(v["cl_max"])) for v in surfaces.values() if v["group"] == "wing"]
    tail_cl = [max(abs(v["cl_min"]), abs(v["cl_max"])) for v in surfaces.values() if v["group"] != "wing"]
    wing_area = [(v["stalled_fraction"], v["area_m2"]) for v in surfaces.values() if v["group"] == "wing"]
    tail_area = [(v["stalled_fraction"], v["area_m2"]) for v in surfaces.values() if v["group"] != "wing"]
    wing_k = [v["reduced_frequency"]["mean"] for v in surfaces.values()
              if v["group"] == "wing" and v["reduced_frequency"] is not None]
    values = {
        "wing_cl": max(wing_cl) if wing_cl else None,
        "tail_cl": max(tail_cl) if tail_cl else None,
        "wing_stall": sum(a * b for a, b in wing_area) / sum(b for _, b in wing_area) if wing_area else None,
        "tail_stall": sum(a * b for a, b in tail_area) / sum(b for _, b in tail_area) if tail_area else None,
        "reduced_frequency": max(wing_k) if wing_k else None,
        "power_budget": power["joint_over_estimate"],
        "weight_speed_power": power["weight_speed_over_power"],
        "lift_weight": balance["lift_over_weight"],
        "thrust_drag": balance["thrust_minus_drag_over_weight"],
        "tail_load": tail_lift / weight if tail_area else None,
    }
    model_name = getattr(aero, "name", "")
    checks = {}
    for name, c in CHECKS.items():
        value = values[name]
        if value is None:
            continue
        high = REDUCED_FREQUENCY_LIMIT.get(model_name, 0.1) if name == "reduced_frequency" else c.high
        low = 0.0 if name in ("wing_cl", "tail_cl") else c.low   # the largest |C_L|: from 0 to C_L,max
        ok = bool(math.isfinite(value) and low <= value <= high)
        checks[name] = {"value": float(value), "low": low, "high": high, "ok": ok, "what": c.what, "why": c.why}
    return {
        "window_s": [float(t[0]), float(t[-1])] if t.size else None,
        "airspeed_m_s": U,
        "surfaces": surfaces, "power": power, "balance": balance, "checks": checks,
        "warnings": [name for name, c in checks.items() if not c["ok"]],
    }


def warning_lines(diagnostics: dict) -> list[str]:
    """One line per check outside its range, e.g. ``tail_cl = 1.45 outside [0, 1.2]: ...`` (what, not why)."""
    out = []
    for name in diagnostics.get("warnings", []):
        c = diagnostics["checks"][name]
        out.append(f"plausibility: {name} = {c['value']:.3g} outside [{c['low']:.3g}, {c['high']:.3g}] ({c['what']})")
    return out
