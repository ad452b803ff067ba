"""Periodic trim of flapping flight by shooting, and Floquet stability of the orbit.

Flapping flight has no equilibrium, only a periodic orbit (docs/flight.md §4). The
trim problem, for a scenario with flap period T = 1/f:

unknowns
    the initial longitudinal state — body-axis u, w [m/s], pitch rate q
    [rad/s] and pitch attitude Θ [rad] — the initial joint angles and rates
    (for laws with tracking dynamics), and the scenario's free trim parameters
    (``Scenario.trim_free``, e.g. wing incidence and a lift scale);
residuals
    the state after one period minus the initial state (u, w, q, Θ, joint
    angles and rates), the mean airspeed over the period minus the requested
    one, and the mean climb rate (h(T) − h(0))/T minus the requested one.

Position and heading are cyclic and excluded; the lateral states start at
zero (symmetric vehicle and stroke). The system is solved by
``scipy.optimize.least_squares`` (Levenberg–Marquardt, finite-difference
Jacobian of the one-period flow map). The starting guess comes from a
cycle-averaged trim with the body held fixed (mean aerodynamic force and
moment balancing gravity while the wings flap).

Stability: the Floquet multipliers are the eigenvalues of the monodromy matrix
Φ(T) = ∂x(T)/∂x(0), here by central finite differences of the flow map in the
non-cyclic states [u, v, w, p, q, r, Φ, Θ, θ, θ̇] (Dietl & Garcia 2008).
A multiplier outside the unit circle marks an unstable orbit.

Aerodynamic lag states (Wagner, DeLaurier models) start each period from
their quasi-steady equilibrium and are not part of the periodicity conditions.
"""

from __future__ import annotations

import math
import time as _time
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import least_squares

from .rotations import euler_from_quat, quat_from_euler
from .vehicle.errors import InputError

__all__ = ["TrimResult", "TrimError", "trim", "cycle_average_trim", "floquet_multipliers", "FLOQUET_STATES"]

#: Names of the states whose monodromy is computed (joints appended).
FLOQUET_STATES = ("u", "v", "w", "p", "q", "r", "roll", "pitch")


class TrimError(RuntimeError):
    """No trim was found; the message gives the best residual reached."""

    def __init__(self, message: str, best=None):
        super().__init__(message)
        self.best = best


@dataclass(frozen=True, eq=False)
class TrimResult:
    """A trimmed periodic orbit.

    Attributes
    ----------
    parameters : dict
        Trimmed values of the free parameters.
    p0, v0 : ndarray
        Initial state of the orbit (t = 0).
    residual : float
        Largest |x(T) − x(0)| over the periodicity conditions [m/s, rad, rad/s].
    airspeed_error, climb_rate_error : float [m/s]
        Mean airspeed and climb-rate errors of the orbit.
    mean_airspeed, mean_climb_rate : float [m/s]
    floquet_multipliers : (m,) complex ndarray or None
        Eigenvalues of the monodromy matrix, sorted by decreasing modulus.
    floquet_states : tuple of str
        Names of the states of the monodromy matrix.
    monodromy : (m, m) ndarray or None
        Φ(T) in those states.
    n_evaluations : int
        One-period integrations used by the solver.
    wall_time : float [s]
    guess : dict
        The cycle-averaged starting guess (``pitch`` and parameters).
    """

    parameters: dict
    p0: np.ndarray
    v0: np.ndarray
    residual: float
    airspeed_error: float
    climb_rate_error: float
    mean_airspeed: float
    mean_climb_rate: float
    floquet_multipliers: np.ndarray | None
    floquet_states: tuple
    monodromy: np.ndarray | None
    n_evaluations: int
    wall_time: float
    guess: dict = field(default_factory=dict)

    @property
    def pitch(self) -> float:
        """float [rad]: initial pitch attitude Θ."""
        return float(euler_from_quat(self.p0[3:7])[1])

    @property
    def stable(self) -> bool | None:
        """bool: all Floquet multipliers inside the unit circle (None if not computed)."""
        if self.floquet_multipliers is None:
            return None
        return bool(np.all(np.abs(self.floquet_multipliers) < 1.0))

    def dominant_states(self) -> list[str]:
        """For each Floquet multiplier, the state with the largest eigenvector component (states in SI units)."""
        if self.monodromy is None:
            return []
        w, V = np.linalg.eig(self.monodromy)
        out = []
        for z in self.floquet_multipliers:
            k = int(np.argmin(np.abs(w - z)))
            out.append(self.floquet_states[int(np.argmax(np.abs(V[:, k])))])
        return out

    def to_dict(self) -> dict:
        """JSON-friendly summary."""
        fm = self.floquet_multipliers
        return {
            "parameters": dict(self.parameters),
            "initial_state": {"u": float(self.v0[0]), "w": float(self.v0[2]), "q": float(self.v0[4]),
                              "pitch": self.pitch},
            "residual": self.residual,
            "airspeed_error": self.airspeed_error,
            "climb_rate_error": self.climb_rate_error,
            "mean_airspeed": self.mean_airspeed,
            "mean_climb_rate": self.mean_climb_rate,
            "floquet_multipliers": None if fm is None else [[float(z.real), float(z.imag)] for z in fm],
            "floquet_moduli": None if fm is None else [float(abs(z)) for z in fm],
            "floquet_dominant_states": None if fm is None else self.dominant_states(),
            "stable": self.stable,
            "n_evaluations": self.n_evaluations,
            "wall_time_s": self.wall_time,
            "guess": self.guess,
        }


def _level_state(setup, *, airspeed, pitch, u=None, w=None, q=0.0, t0=0.0, theta=None, theta_dot=None):
    model = setup.model
    p = np.zeros(model.nq)
    v = np.zeros(model.nv)
    p[2] = -setup.scenario.altitude
    p[3:7] = quat_from_euler(0.0, pitch, 0.0)
    th, thd, _ = setup.reference(t0)
    p[7:] = th if theta is None else theta
    v[6:] = thd if theta_dot is None else theta_dot
    v[0] = airspeed * math.cos(pitch) if u is None else u
    v[2] = airspeed * math.sin(pitch) if w is None else w
    v[4] = q
    return p, v


def cycle_average_trim(scenario, *, n_phase: int = 48, guess=None) -> dict:
    """Cycle-averaged trim with the body held fixed (the starting guess of :func:`trim`).

    The fuselage flies level at the scenario's airspeed with pitch Θ while the
    joints follow the reference; the unknowns Θ and the two free parameters
    make the cycle-mean generalized base force (aerodynamics minus gravity) zero
    in x, z and pitch.

    Returns
    -------
    dict with ``pitch`` [rad] and the free parameters.
    """
    free = list(scenario.trim_free)
    x0 = np.array([scenario.pitch] + [scenario.trim_initial.get(k, _default_value(scenario, k)) for k in free])
    if guess is not None:
        x0 = np.asarray(guess, dtype=float)
    T = scenario.period
    ts = np.arange(n_phase) * T / n_phase
    V = scenario.airspeed

    def residual(x):
        try:
            setup = scenario.setup(dict(zip(free, x[1:])))
        except InputError:  # a parameter left its domain: steer the solver back
            return np.full(3, 1e3)
        acc = np.zeros(setup.model.nv)
        for t in ts:
            p, v = _level_state(setup, airspeed=V, pitch=x[0], t0=t)
            p[0] = V * t
            Q = np.zeros(setup.model.nv)
            if setup.aero is not None:
                xa = setup.aero.initial_state(t, p, v) if setup.aero.n_states else None
                Q = setup.aero.generalized_force(t, p, v, xa)[0]
            acc += Q - setup.model.generalized_gravity(p)
        acc /= n_phase
        return np.array([acc[0], acc[2], acc[4] * 10.0])

    sol = least_squares(residual, x0, method="lm", xtol=1e-12, ftol=1e-12, max_nfev=400)
    out = {"pitch": float(sol.x[0])}
    out.update({k: float(v) for k, v in zip(free, sol.x[1:])})
    out["residual"] = float(np.abs(sol.fun).max())
    return out


def _default_value(scenario, name: str) -> float:
    if name == "wing.incidence":
        return 0.0
    if name == "wing.twist_gain":
        return 0.0
    if name == "stroke.amplitude":
        return scenario.amplitude
    if name == "stroke.bias":
        return scenario.bias
    if name.startswith("joint."):
        return float(scenario.hold.get(name[6:], 0.0))
    if name.startswith("aero."):
        from . import aero

        params = aero.MODELS[scenario.aero_model].params_type(**scenario.aero_params)
        return float(getattr(params, name[5:]))
    raise KeyError(name)


class _Shooting:
    """One-period flow map of a scenario for given trim parameters."""

    def __init__(self, scenario):
        self.scenario = scenario
        self.T = scenario.period
        self.free = list(scenario.trim_free)
        self.n_eval = 0
        self._cache = {}

    def setup(self, params: tuple):
        key = tuple(float(x) for x in params)
        if key not in self._cache:
            self._cache.clear()
            st = self.scenario.setup(dict(zip(self.free, key)))
            self._cache[key] = (st, st.simulator())
        return self._cache[key]

    def run(self, params, p0, v0, *, n_out: int = 64):
        st, sim = self.setup(params)
        sc = self.scenario
        y0 = sim.initial_state(p0, v0, 0.0)
        self.n_eval += 1
        res = sim.run(y0, (0.0, self.T), output_dt=self.T / n_out, rtol=sc.rtol, atol=sc.atol, method=st.method,
                      envelope=st.envelope(), record=False)
        return st, sim, res


def _airspeed(res, wind_i) -> np.ndarray:
    from .rotations import quat_to_matrix

    out = np.empty(res.t.size)
    for k in range(res.t.size):
        R = quat_to_matrix(res.p[k, 3:7])
        out[k] = np.linalg.norm(res.v[k, :3] - R.T @ wind_i)
    return out


def _unpacker(sh, airspeed, nz, n, joints_free, joints=None):
    """Map shooting unknowns z to the initial state (p0, v0)."""

    def unpack(z):
        st, _ = sh.setup(tuple(z[nz:]))
        th = z[4:4 + n] if joints_free else None
        thd = z[4 + n:4 + 2 * n] if joints_free else None
        if joints is not None:
            th, thd = joints[:n], joints[n:]
        return _level_state(st, airspeed=airspeed, pitch=z[3], u=z[0], w=z[1], q=z[2], theta=th, theta_dot=thd)

    return unpack


class _Converged(Exception):
    pass


def _shoot(scenario, sh: _Shooting, z0: np.ndarray, *, joints_free: bool, bar=None, max_nfev: int,
           joints=None, target: float = 0.0):
    """Solve the periodicity conditions from z0; returns (best z, its residual vector, unpack, residual function)."""
    free = sh.free
    st0, _ = sh.setup(tuple(z0[-len(free):]))
    n = st0.model.n
    nz = 4 + (2 * n if joints_free else 0)
    V = scenario.airspeed
    best = {"norm": np.inf, "z": z0.copy()}

    unpack = _unpacker(sh, V, nz, n, joints_free, joints)

    def residual(z):
        try:
            p0, v0 = unpack(z)
        except InputError:  # a parameter left its domain: steer the solver back
            return np.full(nz + 2, 1e3)
        _, _, res = sh.run(z[nz:], p0, v0)
        if bar is not None:
            bar.update(1)
        if not res.completed:
            return np.full(nz + 2, 1e3)
        r = _base_residual(scenario, res, p0, v0, sh.T)
        if joints_free:
            joint_per = np.concatenate([res.p[-1, 7:] - p0[7:], res.v[-1, 6:] - v0[6:]])
            r = np.concatenate([r[:4], joint_per, r[4:]])
        nrm = np.abs(r).max()
        if nrm < best["norm"]:
            best.update(norm=nrm, z=z.copy(), r=r)
            if bar is not None:
                bar.set_postfix(residual=f"{nrm:.2e}")
            if nrm <= target and solving["on"]:
                raise _Converged
        return r

    solving = {"on": True}
    try:
        least_squares(residual, z0, method="lm", diff_step=1e-6, xtol=1e-15, ftol=1e-15, gtol=1e-15,
                      max_nfev=max_nfev)
    except _Converged:
        pass
    solving["on"] = False
    return best["z"], best.get("r", np.full(nz + 2, np.inf)), unpack, residual


def _raise_no_trim(scenario, z, norm: float, nz: int, stage: str):
    free = list(scenario.trim_free)
    params = dict(zip(free, (float(x) for x in z[nz:])))
    raise TrimError(
        f"no trim found for scenario {scenario.name!r} {stage} within tolerance {scenario.trim_tolerance:g}: "
        f"best residual {norm:.3e} at parameters {params}, pitch {z[3]:.4f} rad, u {z[0]:.4f} m/s, "
        f"w {z[1]:.4f} m/s (free parameters {free}; try other free parameters or initial values)",
        best={"residual": norm, "parameters": params},
    )


def _base_residual(scenario, res, p0, v0, T) -> np.ndarray:
    """Periodicity of (u, w, q, Θ), mean airspeed and climb-rate errors of a one-period run."""
    e0 = euler_from_quat(p0[3:7])[1]
    e1 = euler_from_quat(res.p[-1, 3:7])[1]
    per = np.array([res.v[-1, 0] - v0[0], res.v[-1, 2] - v0[2], res.v[-1, 4] - v0[4], e1 - e0])
    speed = _airspeed(res, np.array(scenario.wind, dtype=float))[:-1].mean()
    climb = (res.altitude[-1] - res.altitude[0]) / T
    return np.concatenate([per, [speed - scenario.airspeed, climb - scenario.climb_rate]])


def trim(scenario, *, floquet: bool = True, progress: bool = False, guess: dict | None = None) -> TrimResult:
    """Trim a scenario's periodic level flight by shooting over one flap period.

    The solve runs in two stages: first with the joints imposed exactly on
    their reference (prescribed motion: four state unknowns, cheap), then, for
    a law with tracking dynamics, with the scenario's own law and the joint
    angles and rates as further unknowns, starting from the first solution.

    Parameters
    ----------
    scenario : Scenario
        Its ``trim_free`` names the two free parameters; ``airspeed`` and
        ``climb_rate`` are the requested mean values; ``trim_tolerance`` the
        required residual.
    floquet : bool
        Also compute the Floquet multipliers of the trimmed orbit.
    progress : bool
        Show a progress bar.
    guess : dict, optional
        Starting guess (``pitch`` and parameter values); default: the
        cycle-averaged trim.

    Returns
    -------
    TrimResult

    Raises
    ------
    TrimError
        If the residual does not fall below the tolerance (the message gives
        the best residual and parameters reached).
    """
    wall0 = _time.perf_counter()
    free = list(scenario.trim_free)
    if guess is None:
        guess = cycle_average_trim(scenario)
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(desc="trimming", unit=" periods", leave=False, disable=None)
    try:
        # stage 1: joints imposed exactly
        sc1 = scenario.replace(law="prescribed", method="DOP853" if scenario.method == "auto" else scenario.method)
        sh1 = _Shooting(sc1)
        pars = [guess.get(k, _default_value(scenario, k)) for k in free]
        st0, _ = sh1.setup(tuple(pars))
        p_ref, v_ref = _level_state(st0, airspeed=scenario.airspeed, pitch=guess["pitch"])
        z0 = np.array([v_ref[0], v_ref[2], 0.0, guess["pitch"]] + pars, dtype=float)
        maxn = scenario.trim_max_iterations * (len(z0) + 1)
        target = 0.1 * scenario.trim_tolerance
        z1, r1, unpack1, res1 = _shoot(sc1, sh1, z0, joints_free=False, bar=bar, max_nfev=maxn,
                                              target=target)
        if not np.abs(r1).max() <= scenario.trim_tolerance:
            _raise_no_trim(scenario, z1, float(np.abs(r1).max()), 4, "with the joints on their reference")
        joints_free = scenario.law != "prescribed"
        if not joints_free:
            sh, z, r, unpack = sh1, z1, r1, unpack1
            nz = 4
        else:
            # stage 2: the scenario's law. Its joint tracking errors decay within a
            # small fraction of a period, so the joints' initial state is found by
            # fixed-point iteration (restart from the joints' state after a
            # period), together with chord-Newton steps of the base unknowns that
            # reuse the stage-1 Jacobian (the two flows differ only by the small
            # tracking errors).
            sh = _Shooting(scenario)
            st, _ = sh.setup(tuple(z1[4:]))
            n = st.model.n
            J1 = np.empty((z1.size, z1.size))
            r1 = res1(z1)
            for i in range(z1.size):
                dz = 1e-6 * max(1.0, abs(z1[i]))
                zp = z1.copy()
                zp[i] += dz
                J1[:, i] = (res1(zp) - r1) / dz
            p1, v1 = unpack1(z1)
            joints = np.concatenate([p1[7:], v1[6:]])
            z_b = z1.copy()
            unpack_b = _unpacker(sh, scenario.airspeed, 4, n, False, joints)
            best2 = None
            previous, growing = np.inf, 0
            for _ in range(4 * scenario.trim_max_iterations):
                p0_, v0_ = unpack_b(z_b)
                _, _, res = sh.run(tuple(z_b[4:]), p0_, v0_)
                if bar is not None:
                    bar.update(1)
                if not res.completed:
                    break
                end = np.concatenate([res.p[-1, 7:], res.v[-1, 6:]])
                r_j = end - joints
                r_b = _base_residual(scenario, res, p0_, v0_, sh.T)
                nrm = max(np.abs(r_j).max(), np.abs(r_b).max())
                if best2 is None or nrm < best2[0]:
                    best2 = (nrm, z_b.copy(), joints.copy(), r_b, r_j)
                if bar is not None:
                    bar.set_postfix(residual=f"{nrm:.2e}")
                if nrm <= scenario.trim_tolerance:
                    break
                growing = growing + 1 if nrm > previous else 0
                previous = nrm
                if growing >= 3:  # the chord iteration diverges
                    break
                joints = end
                z_b = z_b - np.linalg.solve(J1, r_b)
                unpack_b = _unpacker(sh, scenario.airspeed, 4, n, False, joints)
            if best2 is None:
                z = np.concatenate([z1[:4], joints, z1[4:]])
                r = np.full(z.size, np.inf)
            else:
                _, z_b, joints, r_b, r_j = best2
                z = np.concatenate([z_b[:4], joints, z_b[4:]])
                r = np.concatenate([r_b[:4], r_j, r_b[4:]])
            nz = 4 + 2 * n

            def unpack(zz, _n=n, _st=st):
                return _level_state(_st, airspeed=scenario.airspeed, pitch=zz[3], u=zz[0], w=zz[1], q=zz[2],
                                    theta=zz[4:4 + _n], theta_dot=zz[4 + _n:4 + 2 * _n])
    finally:
        if bar is not None:
            bar.close()
    norm = float(np.abs(r).max())
    if not norm <= scenario.trim_tolerance:
        _raise_no_trim(scenario, z, norm, nz, f"with the {scenario.law} law")
    p0, v0 = unpack(z)
    params = dict(zip(free, (float(x) for x in z[nz:])))
    V = scenario.airspeed
    fm = Phi = None
    if floquet:
        fm, Phi = floquet_multipliers(scenario, params, p0, v0, _shooting=sh)
    n_eval = sh1.n_eval + (sh.n_eval if sh is not sh1 else 0)
    names = scenario.vehicle.joint_names
    return TrimResult(parameters=params, p0=p0, v0=v0, residual=float(np.abs(r[:nz]).max()),
                      airspeed_error=float(r[nz]), climb_rate_error=float(r[nz + 1]),
                      mean_airspeed=float(r[nz] + V), mean_climb_rate=float(r[nz + 1] + scenario.climb_rate),
                      floquet_multipliers=fm, monodromy=Phi,
                      floquet_states=FLOQUET_STATES + ((tuple(names) + tuple(f"{j}_rate" for j in names))
                                                       if scenario.law != "prescribed" else ()),
                      n_evaluations=n_eval, wall_time=_time.perf_counter() - wall0, guess=dict(guess))


def floquet_multipliers(scenario, parameters: dict, p0, v0, *, step: float = 1e-6, _shooting=None):
    """Floquet multipliers of the orbit through (p0, v0): eigenvalues of the monodromy matrix.

    The monodromy matrix is formed by central finite differences of the
    one-period flow map in the states [u, v, w, p, q, r, Φ, Θ, θ, θ̇]; for
    the prescribed-motion law the joint states are not free and are left out.

    Returns
    -------
    multipliers : (m,) complex ndarray
        Sorted by decreasing modulus.
    monodromy : (m, m) ndarray
    """
    sh = _shooting or _Shooting(scenario)
    free = list(scenario.trim_free)
    params = tuple(parameters[k] for k in free)
    st, _ = sh.setup(params)
    n = st.model.n
    joints_free = scenario.law != "prescribed"

    def to_vec(p, v):
        e = euler_from_quat(p[3:7])
        s = list(v[:6]) + [e[2], e[1]]
        if joints_free:
            s += list(p[7:]) + list(v[6:])
        return np.array(s)

    def from_vec(x):
        p = np.array(p0, dtype=float)
        v = np.array(v0, dtype=float)
        e = euler_from_quat(p[3:7])
        v[:6] = x[:6]
        p[3:7] = quat_from_euler(e[0], x[7], x[6])
        if joints_free:
            p[7:] = x[8:8 + n]
            v[6:] = x[8 + n:8 + 2 * n]
        return p, v

    x0 = to_vec(np.asarray(p0, float), np.asarray(v0, float))
    m = x0.size
    Phi = np.empty((m, m))
    for i in range(m):
        cols = []
        for s in (+1.0, -1.0):
            x = x0.copy()
            x[i] += s * step
            p, v = from_vec(x)
            _, _, res = sh.run(params, p, v, n_out=4)
            cols.append(to_vec(res.p[-1], res.v[-1]))
        Phi[:, i] = (cols[0] - cols[1]) / (2.0 * step)
    mult = np.linalg.eigvals(Phi)
    return mult[np.argsort(-np.abs(mult))], Phi
