"""Equation-error estimation: the canonical form inverted on the measured states.

With the measured states (p, v) smoothed and v̇ from their smoothed derivative
(Savitzky–Golay), the measured generalized aerodynamic force is

    Q_meas = M(p) v̇ + C(p, v) v + E(p) − τ,

τ the applied generalized force (zero base rows, the measured joint torques;
without torque channels only the six base rows are used). The model's force
Q(θ; p, v) at the same states is fitted to it by least squares over the free
parameters θ. For parameters that enter Q linearly (the quasi-steady lift and
drag scales in attached flow) one Gauss–Newton step is the ordinary
least-squares solution; others (an incidence, the induced drag's square of the
lift scale) take a few. Each row of Q is weighted by its residual standard
deviation, re-estimated to convergence (relaxation); standard errors are
corrected for the coloured residuals (:func:`.common.coloured_covariance`).

Equation error is biased by noise in the regressors (the states) and by the
smoothing; it is fast and gives starting values for output error.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import least_squares
from scipy.signal import savgol_filter

from ..errors import InputError
from ..layout import ETA, P_THETA, TWIST, V_THETA
from .common import (Identification, base_parameters, check_free, coloured_covariance, correlation_from_covariance,
                     fit_quality)
from .log import check_log_information

__all__ = ["equation_error"]

def _aero_models():
    from .. import aero

    return aero.MODELS


#: Velocity channels of the base, in state order.
STATE_CHANNELS = ("u_m_s", "v_m_s", "w_m_s", "p_rad_s", "q_rad_s", "r_rad_s")


def _fill(y):
    """Linear interpolation over NaN samples (ends held)."""
    ok = np.isfinite(y)
    if ok.all():
        return y
    x = np.arange(y.size)
    return np.interp(x, x[ok], y[ok])


def _smooth(y, window: int, deriv: int, dt: float):
    return savgol_filter(_fill(np.asarray(y, dtype=float)), window, 3, deriv=deriv, delta=dt, mode="interp")


def measured_generalized_force(log, model, *, window: float | None = None, period: float | None = None):
    """Smoothed states and the measured generalized aerodynamic force of a log.

    Parameters
    ----------
    log : FlightLog
        Needs the attitude (``eta0..3`` or ``yaw/pitch/roll_rad``), the base
        velocities ``u_m_s … r_rad_s`` and every joint's ``<joint>_rad`` and
        ``<joint>_rate_rad_s``; ``<joint>_torque_Nm`` for the joint rows.
    model : Model
    window : float [s], optional
        Savitzky–Golay window (cubic); default a twentieth of ``period`` (at least 5 samples).
    period : float [s], optional
        Flap period (sets the default window).

    Returns
    -------
    P : (N, nq) ndarray
    V, VDOT : (N, nv) ndarray
    Q : (N, nv) ndarray [N, N m]
        Measured generalized aerodynamic force.
    rows : (nv,) bool ndarray
        Rows of Q that are measured (joint rows need the torque channels).
    valid : (N,) bool ndarray
        Samples with every needed channel finite.
    """
    names = model.vehicle.joint_names
    att = [f"eta{i}" for i in range(4)]
    if not all(a in log for a in att):
        att = ["yaw_rad", "pitch_rad", "roll_rad"]
    need = list(att) + list(STATE_CHANNELS) + [f"{n}_rad" for n in names] + [f"{n}_rate_rad_s" for n in names]
    log.require(channels=need, min_samples=9, what="equation-error estimation")
    dt = log.dt
    if window is None:
        window = period / 20 if period else 5 * dt
    w = int(round(window / dt)) | 1
    w = max(w, 5)
    log.require(min_samples=w + 2, what=f"equation-error estimation with a {w}-sample smoothing window")
    N = len(log)
    valid = np.ones(N, dtype=bool)
    for n in need:
        valid &= np.isfinite(log[n])
    P = np.zeros((N, model.nq))
    V = np.zeros((N, model.nv))
    VD = np.zeros((N, model.nv))
    if att[0] == "eta0":
        eta = np.column_stack([_smooth(log[a], w, 0, dt) for a in att])
    else:
        from ..rotations import quat_from_euler

        e = np.column_stack([_smooth(log[a], w, 0, dt) for a in att])
        eta = quat_from_euler(*e.T)
    P[:, ETA] = eta / np.linalg.norm(eta, axis=1, keepdims=True)
    for j, n in enumerate(names):
        P[:, P_THETA + j] = _smooth(log[f"{n}_rad"], w, 0, dt)
    vel = list(STATE_CHANNELS) + [f"{n}_rate_rad_s" for n in names]
    for i, n in enumerate(vel):
        V[:, i] = _smooth(log[n], w, 0, dt)
        VD[:, i] = _smooth(log[n], w, 1, dt)
    rows = np.zeros(model.nv, dtype=bool)
    rows[TWIST] = True
    tau = np.zeros((N, model.nv))
    for j, n in enumerate(names):
        col = f"{n}_torque_Nm"
        if col in log:
            rows[V_THETA + j] = True
            tau[:, V_THETA + j] = _smooth(log[col], w, 0, dt)
            valid &= np.isfinite(log[col])
    Q = np.array([model.inverse_dynamics(p, v, a) for p, v, a in zip(P, V, VD)]) - tau
    # the ends of a Savitzky-Golay fit are extrapolations: drop half a window at each end
    valid[: w // 2] = False
    valid[N - w // 2:] = False
    return P, V, VD, Q, rows, valid


def _q_labels(names):
    return [f"Q_{k}" for k in ("X", "Y", "Z", "L", "M", "N")] + [f"Q_{n}" for n in names]


def equation_error(scenario, log, free, *, window: float | None = None, trim_result=None, start: dict | None = None,
                   max_relaxations: int = 4, step: float = 1e-6) -> Identification:
    """Equation-error estimate of the free parameters from a log (see the module documentation).

    Parameters
    ----------
    scenario : Scenario
        The model (vehicle, aerodynamics, stroke); starting values come from it.
    log : FlightLog
    free : sequence of str
        Parameters in the trim vocabulary (``aero.*``, ``wing.incidence``, ...).
    window : float [s], optional
        Smoothing window (default: a twentieth of the flap period, at least 5 samples).
    trim_result : TrimResult, optional
        The scenario's trim, if already computed (held trim-parameter values).
    start : dict, optional
        Starting values overriding the scenario's.
    max_relaxations : int
        Rounds of re-estimating the row weights.
    step : float
        Relative finite-difference step of the force sensitivities.

    Returns
    -------
    Identification
        ``fit`` per generalized-force row (``Q_X`` …), ``time``/``measured``/``predicted``
        the same rows on the valid samples.
    """
    free = check_free(scenario, free)
    check_log_information(log, scenario, free, method="equation_error")
    src = scenario.file
    if scenario.aero_model == "none":
        raise InputError("aero.model", "none", "equation error fits the aerodynamic force: the scenario has none",
                         file=src)
    if getattr(_aero_models().get(scenario.aero_model), "states_per_strip", 0):
        raise InputError("aero.model", scenario.aero_model, "equation error needs a force model without lag "
                         "states (quasi_steady); use --method output_error or periodic", file=src)
    held, start0 = base_parameters(scenario, free, trim_result=trim_result)
    if start:
        start0.update({k: float(v) for k, v in start.items() if k in start0})
    base_setup = scenario.setup({**held, **start0})
    model = base_setup.model
    P, V, _, Qm, rows, valid = measured_generalized_force(log, model, window=window, period=scenario.period)
    if base_setup.aero is not None and getattr(base_setup.aero, "n_states", 0):
        raise InputError("aero.model", scenario.aero_model, "equation error needs a force model without lag "
                         "states (quasi_steady); use --method output_error or periodic", file=src)
    if valid.sum() < max(10, 2 * len(free)):
        raise InputError("t_s", int(valid.sum()), "too few samples with every needed channel for equation error",
                         file=log.source)
    t = log.t[valid]
    rms = np.sqrt(np.mean(Qm[valid] ** 2, axis=0))
    rows &= rms > 1e-9 * rms.max()  # rows without signal (lateral rows of a symmetric flight) carry no information
    Pv, Vv, Qv = P[valid], V[valid], Qm[valid][:, rows]
    Y = np.column_stack([Pv, Vv])
    setups = {}

    def q_model(theta):
        key = tuple(float(x) for x in theta)
        if key not in setups:
            st = scenario.setup({**held, **dict(zip(free, key))})
            setups.clear()
            setups[key] = st.simulator()
        sim = setups[key]
        return sim.record(t, Y, full=True)["Q"][:, rows]

    x0 = np.array([start0[n] for n in free])
    # rows without signal (the lateral ones of a symmetric flight) must not get round-off weights
    floor = np.maximum(1e-3 * np.sqrt(np.mean(Qv**2, axis=0)), 1e-9 * np.sqrt(np.mean(Qv**2)))
    sigma = np.maximum(np.std(Qv - q_model(x0), axis=0), floor)
    n_eval = 0
    converged = False
    res = None
    for _ in range(max_relaxations):
        def fun(x, _s=sigma):
            return ((Qv - q_model(x)) / _s).ravel()

        def jac(x, _s=sigma):
            base = q_model(x)
            cols = []
            for i in range(x.size):
                h = step * max(1.0, abs(x[i]))
                xp = x.copy()
                xp[i] += h
                cols.append(-((q_model(xp) - base) / h / _s).ravel())
            return np.column_stack(cols)

        res = least_squares(fun, x0 if res is None else res.x, jac=jac, method="lm", x_scale="jac",
                            xtol=1e-12, ftol=1e-12, max_nfev=200)
        n_eval += res.nfev
        new_sigma = np.maximum(np.std((Qv - q_model(res.x)), axis=0), floor)
        done = np.all(np.abs(new_sigma / sigma - 1) < 1e-3)
        sigma = new_sigma
        if done:
            converged = res.status > 0
            break
    else:
        converged = res.status > 0
    x = res.x
    pred = q_model(x)
    e = (Qv - pred) / sigma
    J = jac(x, sigma)  # (N*c, p) of the residual: minus the weighted sensitivity
    G = -J.reshape(e.shape[0], e.shape[1], x.size)
    cov_w, cov = coloured_covariance([G], [e])
    std = np.sqrt(np.clip(np.diag(cov), 0, None))
    labels = [lab for lab, r in zip(_q_labels(model.vehicle.joint_names), rows) if r]
    fit = {lab: fit_quality(Qv[:, c], pred[:, c]) for c, lab in enumerate(labels)}
    return Identification(
        method="equation_error", converged=bool(converged), names=list(free), estimate=x, std=std,
        initial=x0, correlation=correlation_from_covariance(cov), fit=fit,
        parameters={**held, **dict(zip(free, map(float, x)))}, std_white=np.sqrt(np.clip(np.diag(cov_w), 0, None)),
        cost=float(0.5 * e.ravel() @ e.ravel()), iterations=n_eval, message=str(res.message),
        time={lab: t for lab in labels}, measured={lab: Qv[:, c] for c, lab in enumerate(labels)},
        predicted={lab: pred[:, c] for c, lab in enumerate(labels)},
        extra={"row_sigma": dict(zip(labels, map(float, sigma))), "samples": int(valid.sum()),
               "window_s": float(window if window is not None else scenario.period / 20)})

