"""Flight autopilot about a trimmed flapping orbit: a periodic state-feedback law on the tail and the stroke.

The autopilot is a joint control law (:class:`ornithopter.protocols.ControlLaw`)
with a compiled kernel, so the simulator fuses it into its compiled right-hand
side. At time t, with phase s = (t mod T)/T along the trimmed orbit of period T,

    x   = [u, v, w, p, q, r, Φ, Θ, θ (n), θ̇ (n), Ψ, h]       (the flight state, 2n + 10)
    δx  = x − x*(s) − c(t)                                  (c: commanded offsets of u, Ψ, h)
    δu  = sat(u0 − K(s) δx)                                 (inputs, each clipped to ±limit)

where x*(s) and K(s) are tables over phase (linear interpolation, periodic),
and the inputs act on the joint reference before collocated partial feedback
linearization tracks it:

``joint``      (kind 0)  θ_d,j += δu: a held joint's command (tail pitch, tail roll) — the
                         joint servo is the law's own tracking loop ë + K_D ė + K_P e = 0;
``amplitude``  (kind 1)  the stroke joints' reference scaled by (A + δu)/A about the bias;
``bias``       (kind 2)  the stroke joints' θ_d += δu;
``frequency``  (kind 3)  the stroke joints' θ̇_d, θ̈_d scaled by (1 + δu/f), (1 + δu/f)² at the
                         current phase (the stroke clock itself is unchanged).

With K = 0 and u0 = 0 the law is :class:`~ornithopter.control.PartialFeedbackLinearization`
exactly, so the trimmed orbit of that law is an orbit of the autopilot with
δx = 0. The gain tables are designed on the linear time-periodic model of the
orbit by :func:`periodic_lqr` (see :mod:`ornithopter.linear` and docs/control.md).

Commands are piecewise-linear schedules of the offsets of airspeed (as body u),
heading Ψ and altitude h from the trimmed orbit: a climb of 2 m is the altitude
offset ramping from 0 to 2 m, a turn a heading ramp.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numba import njit
from scipy.linalg import solve_continuous_are, solve_discrete_are

from ..layout import P_ETA, P_THETA, P_Z, V_THETA, X_PITCH, X_ROLL, X_THETA, FlightChart
from ..protocols import LAW_SIGNATURE, CompiledKernel
from .kernels import partial_feedback_linearization

__all__ = ["Autopilot"]

#: Input kinds understood by the kernel.
INPUT_KINDS = {"joint": 0, "amplitude": 1, "bias": 2, "frequency": 3}

_HEAD = 8


def flight_state_names(joint_names) -> tuple:
    """Names of the flight state x = [u, v, w, p, q, r, roll, pitch, θ, θ̇, yaw, altitude] (the flight chart)."""
    return FlightChart(joint_names).names


@njit(cache=True)
def _flight_state(p, v, x):
    """Fill x (2n + 10, :class:`~ornithopter.layout.FlightChart`) from p (normalised quaternion) and v."""
    n = p.size - P_THETA
    w, a, b, c = p[P_ETA], p[P_ETA + 1], p[P_ETA + 2], p[P_ETA + 3]
    nrm = math.sqrt(w * w + a * a + b * b + c * c)
    w /= nrm
    a /= nrm
    b /= nrm
    c /= nrm
    for i in range(V_THETA):
        x[i] = v[i]
    x[X_ROLL] = math.atan2(2 * (b * c + w * a), 1 - 2 * (a * a + b * b))
    s = 2 * (a * c - w * b)
    s = min(1.0, max(-1.0, s))
    x[X_PITCH] = -math.asin(s)
    for k in range(n):
        x[X_THETA + k] = p[P_THETA + k]
        x[X_THETA + n + k] = v[V_THETA + k]
    x[X_THETA + 2 * n] = math.atan2(2 * (a * b + w * c), 1 - 2 * (b * b + c * c))
    x[X_THETA + 2 * n + 1] = -p[P_Z]


def flight_state(p, v) -> np.ndarray:
    """(2n + 10,) ndarray: the flight state x of (p, v) (:func:`flight_state_names`)."""
    p = np.ascontiguousarray(p, dtype=float)
    x = np.empty(X_THETA + 2 * (p.size - P_THETA) + 2)
    _flight_state(p, np.ascontiguousarray(v, dtype=float), x)
    return x


@njit(cache=True)
def _interp(tt, yy, t):
    m = tt.size
    if m == 0:
        return 0.0
    if t <= tt[0]:
        return yy[0]
    if t >= tt[m - 1]:
        return yy[m - 1]
    k = 0
    while tt[k + 1] < t:
        k += 1
    f = (t - tt[k]) / (tt[k + 1] - tt[k])
    return yy[k] + f * (yy[k + 1] - yy[k])


@njit(cache=True)
def _inputs(t, p, v, params, u):
    """Fill u (nu) with the autopilot inputs at (t, p, v)."""
    n = int(params[0])
    nu = int(params[1])
    nx = int(params[2])
    N = int(params[3])
    T = params[4]
    nc = int(params[6])
    o = _HEAD + 2 * n + 2 * nu + n + 3
    u0 = params[o:o + nu]
    lim = params[o + nu:o + 2 * nu]
    o += 2 * nu
    xs = params[o:o + N * nx].reshape((N, nx))
    o += N * nx
    K = params[o:o + N * nu * nx].reshape((N, nu, nx))
    o += N * nu * nx
    ct = params[o:o + nc]
    cu = params[o + nc:o + 2 * nc]
    cpsi = params[o + 2 * nc:o + 3 * nc]
    ch = params[o + 3 * nc:o + 4 * nc]
    for i in range(nu):
        u[i] = u0[i]
    if params[5] != 0.0:
        x = np.empty(nx)
        _flight_state(p, v, x)
        s = (t / T - math.floor(t / T)) * N
        k0 = int(math.floor(s))
        f = s - k0
        if k0 >= N:
            k0 = N - 1
            f = 1.0
        k1 = (k0 + 1) % N
        dx = np.empty(nx)
        for j in range(nx):
            dx[j] = x[j] - ((1.0 - f) * xs[k0, j] + f * xs[k1, j])
        dx[0] -= _interp(ct, cu, t)
        dx[nx - 1] -= _interp(ct, ch, t)
        e = dx[nx - 2] - _interp(ct, cpsi, t)
        dx[nx - 2] = e - 2.0 * math.pi * math.floor((e + math.pi) / (2.0 * math.pi))
        for i in range(nu):
            acc = 0.0
            for j in range(nx):
                acc += ((1.0 - f) * K[k0, i, j] + f * K[k1, i, j]) * dx[j]
            u[i] -= acc
    for i in range(nu):
        if lim[i] > 0.0:
            u[i] = min(lim[i], max(-lim[i], u[i]))


@njit(LAW_SIGNATURE, cache=True)
def autopilot_law(t, p, v, ref, params, M, h, tau):
    """The autopilot (module documentation): inputs on the reference, then partial feedback linearization."""
    n = int(params[0])
    nu = int(params[1])
    u = np.empty(nu)
    _inputs(t, p, v, params, u)
    kinds = params[_HEAD + 2 * n:_HEAD + 2 * n + nu]
    joints = params[_HEAD + 2 * n + nu:_HEAD + 2 * n + 2 * nu]
    o = _HEAD + 2 * n + 2 * nu
    stroke = params[o:o + n]
    amp = params[o + n]
    bias = params[o + n + 1]
    freq = params[o + n + 2]
    r = ref.copy()
    scale = 1.0
    for i in range(nu):
        kind = int(kinds[i])
        if kind == 0:
            r[0, int(joints[i])] += u[i]
        elif kind == 1:
            for k in range(n):
                if stroke[k] != 0.0:
                    r[0, k] += u[i] * (ref[0, k] - bias) / amp
                    r[1, k] += u[i] * ref[1, k] / amp
                    r[2, k] += u[i] * ref[2, k] / amp
        elif kind == 2:
            for k in range(n):
                if stroke[k] != 0.0:
                    r[0, k] += u[i]
        else:
            scale *= 1.0 + u[i] / freq
    if scale != 1.0:
        for k in range(n):
            if stroke[k] != 0.0:
                r[1, k] *= scale
                r[2, k] *= scale * scale
    partial_feedback_linearization(t, p, v, r, params[_HEAD:_HEAD + 2 * n], M, h, tau)


@dataclass(frozen=True)
class Commands:
    """Piecewise-linear command schedules: offsets from the trimmed orbit.

    Attributes
    ----------
    time : tuple of float [s]
        Breakpoints, increasing (empty: no commands).
    airspeed, heading, altitude : tuple of float [m/s, rad, m]
        Offsets at the breakpoints (body u, yaw Ψ, altitude h), held before
        the first and after the last breakpoint.
    """

    time: tuple = ()
    airspeed: tuple = ()
    heading: tuple = ()
    altitude: tuple = ()

    def __post_init__(self):
        m = len(self.time)
        for name in ("airspeed", "heading", "altitude"):
            val = tuple(float(x) for x in getattr(self, name)) or (0.0,) * m
            if len(val) != m:
                raise ValueError(f"commands.{name} needs {m} values (one per breakpoint), got {len(val)}")
            object.__setattr__(self, name, val)
        object.__setattr__(self, "time", tuple(float(x) for x in self.time))
        if any(b <= a for a, b in zip(self.time, self.time[1:])):
            raise ValueError(f"commands.time must increase, got {list(self.time)}")

    @classmethod
    def steps(cls, steps, *, ramp: float = 1.0) -> "Commands":
        """Schedules from step commands ``[(time, quantity, offset), ...]``, each ramped over ``ramp`` s.

        ``quantity`` is ``"airspeed"``, ``"heading"`` or ``"altitude"``; offsets add up.

        Examples
        --------
        >>> c = Commands.steps([(5.0, "altitude", 1.0), (10.0, "heading", 0.2)], ramp=2.0)
        >>> c.at(6.0), c.at(20.0)
        ((0.0, 0.0, 0.5), (0.0, 0.2, 1.0))
        """
        times = sorted({float(t) for t, _, _ in steps} | {float(t) + ramp for t, _, _ in steps})
        values = {q: np.zeros(len(times)) for q in ("airspeed", "heading", "altitude")}
        for t0, q, dv in steps:
            if q not in values:
                raise ValueError(f"unknown commanded quantity {q!r} (airspeed, heading or altitude)")
            values[q] += float(dv) * np.clip((np.array(times) - t0) / ramp, 0.0, 1.0)
        return cls(tuple(times), *(tuple(values[q]) for q in ("airspeed", "heading", "altitude")))

    def at(self, t: float) -> tuple:
        """(airspeed, heading, altitude) offsets at time t [m/s, rad, m]."""
        if not self.time:
            return (0.0, 0.0, 0.0)
        return tuple(float(np.interp(t, self.time, getattr(self, q))) for q in ("airspeed", "heading", "altitude"))


@dataclass(frozen=True, eq=False)
class Autopilot:
    """The autopilot control law (module documentation), usable by :class:`~ornithopter.sim.Simulator`.

    Parameters
    ----------
    inputs : tuple of (kind, joint) pairs
        ``kind`` in :data:`INPUT_KINDS`; ``joint`` the joint index for ``"joint"`` (else ignored).
    period : float [s]
        Orbit period T.
    orbit : (N, nx) ndarray
        Flight state x*(s) at the phases s_k = k/N of the trimmed orbit.
    gains : (N, nu, nx) ndarray
        Feedback gains K(s_k) (zeros: no feedback).
    kp, kd : (n,) array_like [1/s², 1/s]
        Joint tracking gains of the partial feedback linearization.
    stroke : (n,) bool array_like
        Stroke joints (those the amplitude, bias and frequency inputs act on).
    amplitude, bias, frequency : float [rad, rad, Hz]
        The stroke's nominal values.
    u0 : (nu,) array_like, optional
        Constant input offsets (default 0).
    limits : (nu,) array_like, optional
        Input saturation |δu| ≤ limit (0: none; default none).
    commands : Commands, optional
    feedback : bool
        False: the inputs are u0 only (open loop).
    input_names, state_names : tuple of str
    """

    inputs: tuple
    period: float
    orbit: np.ndarray
    gains: np.ndarray
    kp: np.ndarray
    kd: np.ndarray
    stroke: np.ndarray
    amplitude: float
    bias: float
    frequency: float
    u0: np.ndarray | None = None
    limits: np.ndarray | None = None
    commands: Commands = field(default_factory=Commands)
    feedback: bool = True
    input_names: tuple = ()
    state_names: tuple = ()
    prescribed = False

    def __post_init__(self):
        nu = len(self.inputs)
        orbit = np.ascontiguousarray(self.orbit, dtype=float)
        N, nx = orbit.shape
        gains = np.ascontiguousarray(self.gains, dtype=float)
        if gains.shape != (N, nu, nx):
            raise ValueError(f"gains must have shape {(N, nu, nx)}, got {gains.shape}")
        n = (nx - 10) // 2
        u0 = np.zeros(nu) if self.u0 is None else np.asarray(self.u0, dtype=float).reshape(nu)
        lim = np.zeros(nu) if self.limits is None else np.asarray(self.limits, dtype=float).reshape(nu)
        for name, val in (("orbit", orbit), ("gains", gains), ("u0", u0), ("limits", lim)):
            object.__setattr__(self, name, val)
        for name in ("kp", "kd"):
            g = np.asarray(getattr(self, name), dtype=float).reshape(-1)
            object.__setattr__(self, name, np.full(n, g[0]) if g.size == 1 else g)
        object.__setattr__(self, "stroke", np.asarray(self.stroke, dtype=bool).reshape(n))
        kinds = []
        for kind, joint in self.inputs:
            if kind not in INPUT_KINDS:
                raise ValueError(f"unknown input kind {kind!r} (choose from {sorted(INPUT_KINDS)})")
            kinds.append((kind, int(joint)))
        object.__setattr__(self, "inputs", tuple(kinds))
        c = self.commands
        head = [n, nu, nx, N, float(self.period), 1.0 if self.feedback else 0.0, len(c.time), 0.0]
        self_params = np.concatenate([
            head, self.kp, self.kd, [INPUT_KINDS[k] for k, _ in kinds], [j for _, j in kinds],
            self.stroke.astype(float), [self.amplitude if self.amplitude else 1.0, self.bias, self.frequency],
            u0, lim, orbit.ravel(), gains.ravel(), c.time, c.airspeed, c.heading, c.altitude])
        object.__setattr__(self, "_params", np.ascontiguousarray(self_params, dtype=float))

    @property
    def n_inputs(self) -> int:
        """int: number of inputs."""
        return len(self.inputs)

    def replace(self, **changes) -> "Autopilot":
        """A copy with some fields changed (e.g. ``feedback=False``, ``u0=...``, ``commands=...``)."""
        import dataclasses

        return dataclasses.replace(self, **changes)

    def compiled_kernel(self, n: int) -> CompiledKernel:
        """:func:`autopilot_law` with the packed gains, tables and schedules."""
        if n != self.kp.size:
            raise ValueError(f"the autopilot was built for {self.kp.size} joints, the model has {n}")
        return CompiledKernel(autopilot_law, self._params)

    def inputs_at(self, t: float, p, v) -> np.ndarray:
        """(nu,) ndarray: the inputs δu the law applies at (t, p, v)."""
        u = np.empty(self.n_inputs)
        _inputs(float(t), np.ascontiguousarray(p, dtype=float), np.ascontiguousarray(v, dtype=float),
                self._params, u)
        return u

    def torque(self, t, p, v, ref, M, h) -> np.ndarray:
        """Applied generalized force τ (nv,), base rows zero (the kernel, called from Python)."""
        p = np.ascontiguousarray(p, dtype=float)
        tau = np.empty(p.size - 1)
        autopilot_law(float(t), p, np.ascontiguousarray(v, dtype=float), np.ascontiguousarray(ref, dtype=float),
                      self._params.copy(), np.ascontiguousarray(M, dtype=float), np.ascontiguousarray(h, dtype=float),
                      tau)
        return tau


def periodic_lqr(A, B, period: float, Q, R, *, max_periods: int = 200, tol: float = 1e-9):
    """Periodic LQR: the periodic solution of the Riccati equation and its gains at the table's phases.

    Solves −Ṗ = AᵀP + PA − P B R⁻¹ Bᵀ P + Q backward in time by classical
    Runge–Kutta on the table's grid (midpoints by linear interpolation), from
    the Riccati solution of the cycle-averaged model, one period at a time,
    until P(0) repeats (to ``tol``, relative), and
    returns K(t_k) = R⁻¹ Bᵀ(t_k) P(t_k) (Bittanti & Colaneri, *Periodic Systems*, 2009).

    Parameters
    ----------
    A : (N, nx, nx) ndarray, B : (N, nx, nu) ndarray
        The linear time-periodic model at t_k = k T/N.
    period : float [s]
    Q : (nx, nx) ndarray, R : (nu, nu) ndarray
        State and input weights (Q ⪰ 0, R ≻ 0).

    Returns
    -------
    K : (N, nu, nx) ndarray
    P : (N, nx, nx) ndarray
    """
    A = np.asarray(A, float)
    B = np.asarray(B, float)
    N, nx, _ = A.shape
    Q = np.asarray(Q, float)
    R = np.asarray(R, float)
    Ri = np.linalg.inv(R)
    T = float(period)
    try:
        P = solve_continuous_are(A.mean(0), B.mean(0), Q, R)
    except (np.linalg.LinAlgError, ValueError):
        P = np.eye(nx)
    S = np.einsum("kxi,ij,kyj->kxy", B, Ri, B)  # B R⁻¹ Bᵀ at the phases
    h = T / N

    def f(k, Pm, half):
        a = A[k] if not half else 0.5 * (A[k] + A[(k + 1) % N])
        sb = S[k] if not half else 0.5 * (S[k] + S[(k + 1) % N])
        return a.T @ Pm + Pm @ a - Pm @ sb @ Pm + Q

    Ps = np.empty((N, nx, nx))
    for _ in range(max_periods):
        P_start = P
        # backward in time: dP/d(−t) = AᵀP + PA − P S P + Q, classical Runge-Kutta from t_{k+1} to t_k
        for k in range(N - 1, -1, -1):
            k1 = f((k + 1) % N, P, False)
            k2 = f(k, P + 0.5 * h * k1, True)
            k3 = f(k, P + 0.5 * h * k2, True)
            k4 = f(k, P + h * k3, False)
            P = P + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
            P = 0.5 * (P + P.T)
            Ps[k] = P
        if np.max(np.abs(P - P_start)) <= tol * max(1.0, np.max(np.abs(P))):
            break
    K = np.einsum("ij,kxj,kxy->kiy", Ri, B, Ps)
    return K, Ps


def discrete_lqr(Phi, Gamma, Q, R):
    """Discrete LQR on the once-per-flap map x_{k+1} = Φ x_k + Γ u_k: gain K (u_k = −K x_k) and the DARE solution.

    Parameters
    ----------
    Phi : (nx, nx) ndarray, Gamma : (nx, nu) ndarray, Q : (nx, nx) ndarray, R : (nu, nu) ndarray

    Returns
    -------
    K : (nu, nx) ndarray
    P : (nx, nx) ndarray
    """
    P = solve_discrete_are(Phi, Gamma, Q, R)
    K = np.linalg.solve(R + Gamma.T @ P @ Gamma, Gamma.T @ P @ Phi)
    return K, P
