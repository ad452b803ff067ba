"""What every estimator shares: the identification result, parameter bookkeeping, states from a log, bounds.

Cramér–Rao bounds corrected for coloured residuals (Morelli & Klein 2016, §6.4):
with weighted residuals e_k (c,) and weighted output sensitivities G_k (c, p)
at the estimate, the information matrix is F = Σ_k G_kᵀ G_k and

    Cov(θ̂) = F⁻¹ [ Σ_i Σ_j G_iᵀ R(i − j) G_j ] F⁻¹,   R(τ) = (1/N) Σ_k e_k e_{k+τ}ᵀ,

which reduces to F⁻¹ when the residuals are white with unit variance. The
double sum is taken up to the lag where the residual autocorrelation has died
out (:func:`coloured_covariance`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from ..layout import ETA, P_THETA, P_X, P_Y, P_Z, V_B, V_THETA
from ..rotations import quat_from_euler, quat_to_matrix
from ..scenario import parameters as registry

__all__ = ["Identification"]


def identifiability(names, estimate, std, correlation, *, at_bound=None, max_relative_std: float = 0.5,
                    max_correlation: float = 0.98) -> dict:
    """Whether each estimated parameter is identifiable: the one rule every estimator reports by.

    A parameter is not identifiable when its bound is larger than ``max_relative_std`` of
    max(|estimate|, 1e-3) or undefined, a correlation with another free parameter exceeds
    ``max_correlation`` or is undefined (NaN: a singular information matrix), or the estimate
    ended on a bound of the optimiser.

    Parameters
    ----------
    names : sequence of str
    estimate, std : (p,) array_like
    correlation : (p, p) array_like
    at_bound : sequence of {"lower", "upper", None}, optional
        Per parameter (the key ``at_bound`` of the output is present only when given).

    Returns
    -------
    dict of str to dict
        Per parameter: ``identifiable`` (bool), ``relative_std`` (float or None when
        undefined), ``max_abs_correlation`` (float, or None when undefined) and ``at_bound``.

    Examples
    --------
    >>> out = identifiability(["a", "b"], [1.0, 2.0], [0.1, 0.1], [[1.0, np.nan], [np.nan, 1.0]])
    >>> out["a"]
    {'identifiable': False, 'relative_std': 0.1, 'max_abs_correlation': None}
    """
    C = np.asarray(correlation, dtype=float).reshape(len(names), len(names))
    out = {}
    for k, name in enumerate(names):
        s = float(std[k])
        rel = s / max(abs(float(estimate[k])), 1e-3) if math.isfinite(s) else math.inf
        others = np.abs(np.delete(C[k], k))
        defined = bool(np.all(np.isfinite(others)))
        cmax = float(others.max()) if others.size and defined else (0.0 if not others.size else math.nan)
        bound = None if at_bound is None else at_bound[k]
        ok = bool(math.isfinite(rel) and rel <= max_relative_std and math.isfinite(cmax) and cmax <= max_correlation
                  and bound is None)
        out[name] = {"identifiable": ok, "relative_std": rel if math.isfinite(rel) else None,
                     "max_abs_correlation": cmax if math.isfinite(cmax) else None}
        if at_bound is not None:
            out[name]["at_bound"] = bound
    return out


@dataclass
class Identification:
    """Result of an identification (what ``identification.json`` holds, and more).

    Attributes
    ----------
    method : str
        ``equation_error``, ``output_error`` or ``periodic``.
    converged : bool
    names : list of str
        Free parameters, trim vocabulary.
    estimate, std, initial : (p,) ndarray
        Estimates, their standard deviations (Cramér–Rao bounds corrected for
        coloured residuals) and the starting values.
    correlation : (p, p) ndarray
    fit : dict of str to dict
        Per channel ``{"rms": float, "r2": float}`` (rms in channel units).
    parameters : dict
        All parameter values of the identified flight (the free ones and those
        held, e.g. trim parameters), as :meth:`Scenario.setup` takes them.
    std_white : (p,) ndarray
        The bounds before the coloured-residual correction.
    cost : float
        Final weighted cost ½ Σ eᵀe.
    iterations : int
        Residual evaluations.
    message : str
    time, measured, predicted : dict
        Per channel (or per segment) arrays for the figures: time samples [s],
        measured and modelled values.
    extra : dict
        Method-specific details (segments, initial states, noise levels, ...).
    """

    method: str
    converged: bool
    names: list
    estimate: np.ndarray
    std: np.ndarray
    initial: np.ndarray
    correlation: np.ndarray
    fit: dict
    parameters: dict
    std_white: np.ndarray
    cost: float = math.nan
    iterations: int = 0
    message: str = ""
    time: dict = field(default_factory=dict)
    measured: dict = field(default_factory=dict)
    predicted: dict = field(default_factory=dict)
    extra: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        """The ``identification.json`` document (keys of the command-line contract, then details)."""
        def num(x):
            x = float(x)
            return x if math.isfinite(x) else None

        out = {
            "method": self.method,
            "converged": bool(self.converged),
            "parameters": {n: {"estimate": num(e), "std": num(s), "initial": num(i)}
                           for n, e, s, i in zip(self.names, self.estimate, self.std, self.initial)},
            "correlation": [[num(c) for c in row] for row in np.asarray(self.correlation)],
            "fit": {k: {"rms": num(v["rms"]), "r2": num(v["r2"])} for k, v in self.fit.items()},
        }
        out["std_white_residuals"] = {n: num(s) for n, s in zip(self.names, self.std_white)}
        out["held_parameters"] = {k: float(v) for k, v in self.parameters.items() if k not in self.names}
        out["cost"] = num(self.cost)
        out["evaluations"] = int(self.iterations)
        out["message"] = self.message
        if "bounds" in self.extra:
            out["bounds"] = self.extra["bounds"]
        ident = self.identifiability()
        out["identifiability"] = ident
        return out

    def identifiability(self, *, max_relative_std: float = 0.5, max_correlation: float = 0.98) -> dict:
        """Per parameter: ``identifiable`` (bool), relative bound and the largest |correlation| with another.

        The rule of :func:`identifiability`, with the optimiser's bounds (``extra["at_bound"]``)
        where the estimator had them.
        """
        bounds = self.extra.get("at_bound")
        return identifiability(self.names, self.estimate, self.std, self.correlation,
                               at_bound=None if bounds is None else [dict(bounds).get(n) for n in self.names],
                               max_relative_std=max_relative_std, max_correlation=max_correlation)

    def summary(self) -> str:
        """A printable table of the estimates."""
        lines = [f"{self.method}: {'converged' if self.converged else 'NOT converged'} ({self.message})",
                 f"{'parameter':<26}{'initial':>12}{'estimate':>14}{'std':>12}  identifiable"]
        ident = self.identifiability()
        for n, i, e, s in zip(self.names, self.initial, self.estimate, self.std):
            lines.append(f"{n:<26}{i:>12.5g}{e:>14.6g}{s:>12.3g}  {'yes' if ident[n]['identifiable'] else 'NO'}")
        lines.append(f"{'channel':<26}{'rms':>12}{'r2':>14}")
        for k, v in self.fit.items():
            lines.append(f"{k:<26}{v['rms']:>12.4g}{v['r2']:>14.4f}")
        return "\n".join(lines)


def check_free(scenario, free, *, source: str = "--free") -> list[str]:
    """The free parameter names, checked by the scenario's parameter registry.

    Any name of :mod:`ornithopter.scenario.parameters` that holds one number may be
    identified: trim parameters (``aero.*``, ``joint.*``, ``stroke.*``, ``wing.*``), vehicle
    fields (``bodies.<body>.mass``, ...) and flight conditions; the registry's rules decide
    (a joint the vehicle lacks or a flapping joint, an aerodynamic parameter the model lacks
    or one that is not numeric, ``wing.*`` without stroke surfaces).

    Raises
    ------
    InputError
        Naming ``source``, the name and the rule (also for a repeated name, or a vector field
        without a component).
    """
    names = [str(n).strip() for n in free]
    if not names:
        raise InputError(source, free, "name at least one free parameter")
    if len(set(names)) != len(names):
        raise InputError(source, names, "a free parameter is named twice")
    for n in names:
        p = registry.resolve(scenario, n, key=source)
        if not p.settable:
            raise InputError(source, n, "names several values: identify one component ([k]) or one station")
    return names


def base_parameters(scenario, free, *, trim_result=None) -> tuple[dict, dict]:
    """Parameter values of the scenario's flight and the starting values of the free parameters.

    The scenario's flight is what ``ornithopter simulate`` flies: its trim
    parameters at their trimmed values (when ``[trim] enabled``), every other
    registry parameter at the scenario's value (:func:`ornithopter.scenario.parameters.get`).
    Starting values of free parameters are taken from it.

    Parameters
    ----------
    scenario : Scenario
    free : sequence of str
    trim_result : TrimResult, optional
        An existing trim of ``scenario`` (else it is trimmed when enabled).

    Returns
    -------
    held : dict
        Values of the trim parameters of the scenario (trimmed or starting).
    start : dict
        Starting value of each free parameter.
    """
    held = {}
    if scenario.trim_enabled and scenario.trim_free:
        if trim_result is None:
            from ..trim import trim

            trim_result = trim(scenario, floquet=False)
        held = dict(trim_result.parameters)
    elif scenario.trim_free:
        held = {k: float(scenario.trim_initial[k]) for k in scenario.trim_free}
    start = {n: float(held[n]) if n in held else registry.get(scenario, n) for n in free}
    return held, start


def log_state(log, k: int, model, reference, *, airspeed: float = 5.0):
    """Full (p, v) at sample ``k`` of a log, from whatever channels it has.

    Position from ``x_m, y_m, z_m`` (or ``altitude_m``), attitude from
    ``eta0..3`` (else the Euler angles), body velocities and rates from
    ``u_m_s … r_rad_s``, joints from their angle and rate channels (else the
    joint reference at that time). A log of sensor channels (``sensors.csv``)
    stands in where the state channels are missing: the motion capture's
    position and Euler angles, the gyro's rates, and body velocities from the
    motion-capture position's derivative rotated into the body axes (the
    marker offset and the IMU's mount rotation are neglected: these are the
    starting values of estimated initial states). A missing channel or sample
    is 0, except u (``airspeed``). Values are local quadratic fits over ±3
    samples, which smooths measurement noise.

    Returns
    -------
    p : (nq,) ndarray
    v : (nv,) ndarray
    """
    t = log.t

    stand_in = {"x_m": "mocap_x_m", "y_m": "mocap_y_m", "z_m": "mocap_z_m", "yaw_rad": "mocap_yaw_rad",
                "pitch_rad": "mocap_pitch_rad", "roll_rad": "mocap_roll_rad", "p_rad_s": "imu_gyro_p_rad_s",
                "q_rad_s": "imu_gyro_q_rad_s", "r_rad_s": "imu_gyro_r_rad_s"}

    def val(name, default, deriv=0):
        if name not in log:
            if name in stand_in and stand_in[name] in log:
                return val(stand_in[name], default, deriv)
            return default
        lo, hi = max(0, k - 3), min(t.size, k + 4)
        y = log[name][lo:hi]
        tt = t[lo:hi] - t[k]
        ok = np.isfinite(y)
        if ok.sum() >= 4:
            c = np.polyfit(tt[ok], y[ok], 2)
            return float(c[1]) if deriv else float(np.polyval(c, 0.0))
        if ok.any() and not deriv:
            return float(np.mean(y[ok]))
        return default

    th_ref, thd_ref, _ = reference(float(t[k]))
    names = model.vehicle.joint_names
    p = np.zeros(model.nq)
    v = np.zeros(model.nv)
    p[P_X] = val("x_m", 0.0)
    p[P_Y] = val("y_m", 0.0)
    p[P_Z] = val("z_m", -val("altitude_m", 0.0))
    if all(f"eta{i}" in log for i in range(4)):
        eta = np.array([val(f"eta{i}", 0.0) for i in range(4)])
        if eta @ eta < 1e-12:
            eta = np.array([1.0, 0, 0, 0])
    else:
        eta = quat_from_euler(val("yaw_rad", 0.0), val("pitch_rad", 0.0), val("roll_rad", 0.0))
    p[ETA] = eta / np.linalg.norm(eta)
    for j, name in enumerate(names):
        p[P_THETA + j] = val(f"{name}_rad", float(th_ref[j]))
        v[V_THETA + j] = val(f"{name}_rate_rad_s", float(thd_ref[j]))
    for i, name in enumerate(("u_m_s", "v_m_s", "w_m_s", "p_rad_s", "q_rad_s", "r_rad_s")):
        v[i] = val(name, airspeed if name == "u_m_s" else 0.0)
    if not any(c in log for c in ("u_m_s", "v_m_s", "w_m_s")) and all(
            f"mocap_{a}_m" in log for a in "xyz"):
        rdot = np.array([val(f"mocap_{a}_m", 0.0, deriv=1) for a in "xyz"])
        v[V_B] = quat_to_matrix(p[ETA]).T @ rdot
    return p, v


def correlation_from_covariance(cov) -> np.ndarray:
    """(p, p) ndarray: the correlation matrix of a covariance (NaN rows where a variance is not positive)."""
    cov = np.asarray(cov, dtype=float)
    d = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    with np.errstate(invalid="ignore", divide="ignore"):
        C = cov / np.outer(d, d)
    np.fill_diagonal(C, 1.0)
    return np.clip(C, -1.0, 1.0)


def coloured_covariance(G_blocks, e_blocks, *, max_lag: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Parameter covariance from weighted sensitivities and residuals, white and coloured-residual corrected.

    Parameters
    ----------
    G_blocks : list of (N_s, c, p) ndarray
        Weighted output sensitivities ∂(ŷ/σ)/∂θ of each independent record
        (a segment, or the averaged cycle).
    e_blocks : list of (N_s, c) ndarray
        Weighted residuals (z − ŷ)/σ of the same records.
    max_lag : int, optional
        Largest lag of the residual autocorrelation used (default: where the
        mean autocorrelation of the channels first falls below 0.05, at most N/4).

    Returns
    -------
    cov_white : (p, p) ndarray
        s² F⁻¹ with s² the mean squared weighted residual (per channel).
    cov : (p, p) ndarray
        The coloured-residual (Morelli–Klein) covariance: above ``cov_white``
        for positively correlated residuals (the usual case of model error),
        below it for negatively correlated ones (e.g. the residuals of a
        smoothed differentiation, as in equation error).
    """
    p = G_blocks[0].shape[2]
    F = np.zeros((p, p))
    Mid = np.zeros((p, p))
    Fw = np.zeros((p, p))
    for G, e in zip(G_blocks, e_blocks):
        N = e.shape[0]
        ok = np.isfinite(e)
        e = np.where(ok, e, 0.0)
        G = np.nan_to_num(np.where(ok[:, :, None], G, 0.0))
        s2 = (e**2).sum(0) / np.maximum(ok.sum(0), 1)  # per channel
        F += np.einsum("kcp,kcq->pq", G, G)
        Fw += np.einsum("kcp,c,kcq->pq", G, s2, G)
        if max_lag is None:
            ac = []
            for c in range(e.shape[1]):
                x = e[:, c]
                den = x @ x
                if den <= 0:
                    continue
                f = np.fft.rfft(x, 2 * N)
                r = np.fft.irfft(f * np.conj(f))[:N] / den
                ac.append(r)
            L = 1
            if ac:
                r = np.mean(ac, axis=0)
                below = np.flatnonzero(np.abs(r) < 0.05)
                L = int(below[0]) if below.size else N
                L = int(min(max(2 * L, 1), max(N // 4, 1)))
        else:
            L = int(min(max_lag, N - 1))
        for tau in range(0, L + 1):
            R = e[:N - tau].T @ e[tau:] / N
            w = 1.0 - tau / (L + 1)  # Bartlett taper keeps the estimate positive semi-definite
            term = np.einsum("kcp,cd,kdq->pq", G[:N - tau], R, G[tau:]) * w
            Mid += term if tau == 0 else term + term.T
    # directions the record does not inform get a huge variance, not the pseudo-inverse's zero
    lam, vec = np.linalg.eigh(0.5 * (F + F.T))
    lam = np.maximum(lam, max(float(lam.max()) * 1e-14, 1e-100))
    Finv = (vec / lam) @ vec.T
    cov_white = Finv @ Fw @ Finv
    cov = Finv @ Mid @ Finv
    return cov_white, 0.5 * (cov + cov.T)


def fit_quality(measured, predicted) -> dict:
    """``{"rms": float, "r2": float}`` of one channel (NaN samples ignored)."""
    z = np.asarray(measured, dtype=float)
    y = np.asarray(predicted, dtype=float)
    ok = np.isfinite(z) & np.isfinite(y)
    if not ok.any():
        return {"rms": math.nan, "r2": math.nan}
    r = z[ok] - y[ok]
    ss = float(((z[ok] - z[ok].mean()) ** 2).sum())
    return {"rms": float(np.sqrt(np.mean(r**2))), "r2": float(1.0 - (r @ r) / ss) if ss > 0 else math.nan}
