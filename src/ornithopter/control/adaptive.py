"""Passivity-based adaptive joint control (Slotine & Li 1987) for the floating-base vehicle (docs/control.md §7).

The joints track θ_d(t) with the sliding variable and reference rates

    s = θ̇ − θ̇_r,   θ̇_r = θ̇_d − Λ (θ − θ_d),   θ̈_r = θ̈_d − Λ (θ̇ − θ̇_d),

the torque and the update law

    τ_j = Y_j(p, v, v_r, v̇_r) â − Q_j − K s,     â̇ = −Γ Y_jᵀ s,

with v_r = [v_b; θ̇_r] and v̇_r = [v̇_b; θ̈_r] (``b`` the six base rows, ``j``
the joint rows) and Y the Slotine–Li regressor, linear in the inertial
parameters π (:func:`slotine_li_regressor`):

    Y(p, v, v_r, v̇_r) π = M(p) v̇_r + C(p, v) v_r + E(p),

where C is the factorization with Ṁ − 2C skew-symmetric.

**The unactuated base is a measured disturbance.** The base reference
velocity is the base velocity itself, so the full sliding vector is
[0; s] and the base rows carry no error. The base acceleration v̇_b is
measured (an IMU on the fuselage) and the external joint moments Q_j (the
aerodynamic hinge moments) are known; in simulation the measurement is the
base acceleration consistent with the applied torque (the algebraic loop
τ_j(v̇_b), v̇_b(τ_j) is solved exactly from the plant's base rows) and the
external forces are those of the simulator's force models. The joint
rows of the canonical form then read M_jj ṡ + C_jj s = Y_j ã − K s with
ã = â − π, and since (Ṁ − 2C)_jj is a principal block of a skew matrix it
is skew, so

    V = ½ sᵀ M_jj s + ½ ãᵀ Γ⁻¹ ã,    V̇ = −sᵀ K s ≤ 0.

Only the parameters of the bodies that the joints carry enter the joint
rows (the fuselage's do not), so those are adapted: by default every body
but the root (the two wings and both tail links, 40 parameters for the
Slow Hawk).

**States.** The estimates â are the control law's own states
(:attr:`AdaptiveJointControl.law`, a
:class:`~ornithopter.protocols.StatefulControlLaw`): the simulator
integrates them in their slice ``x_c`` of the flight state (after the force
models' states, :class:`ornithopter.layout.StateLayout`), and in each
evaluation of the right-hand side the law returns the torque and â̇ from the
state, M and h = C v + E − Q. The external joint moments Q_j are recovered
from h with the model's C v + E, so the flight's force models (the
aerodynamics) are the simulator's own:
``Simulator(model, ctl.reference, ctl.law, forces=aero)``. The law runs
through the Python protocol (it has no compiled kernel).

Examples
--------
>>> import numpy as np, ornithopter as orn
>>> from ornithopter.dynamics import Model
>>> from ornithopter.dynamics.regressor import inertial_parameters, inertial_regressor
>>> from ornithopter.control.adaptive import slotine_li_regressor
>>> model = Model(orn.slow_hawk())
>>> rng = np.random.default_rng(1)
>>> p = np.r_[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, rng.normal(size=4)]
>>> v, vdot = rng.normal(size=10), rng.normal(size=10)
>>> bool(np.allclose(slotine_li_regressor(model, p, v, v, vdot), inertial_regressor(model, p, v, vdot)))
True
"""

from __future__ import annotations

import numpy as np

from ..dynamics.regressor import inertia_map, inertial_parameters, inertial_regressor, regressor_blocks
from ..kinematics import body_jacobians
from ..layout import ETA, THETA, THETA_DOT, TWIST
from ..rotations import skew

__all__ = ["scaled_estimate", "AdaptiveJointControl"]

#: Joint rows (and columns) of v-space quantities: θ̇, the joint rows of M, h, τ, Q, Y.
_J = THETA_DOT
#: Base rows of v-space quantities (v_b, ω_b).
_B = TWIST


def _check_state(model, p, v):
    t = model.tree
    p = np.asarray(p, dtype=float)
    v = np.asarray(v, dtype=float)
    if p.shape != (t.nq,) or v.shape != (t.nv,):
        raise ValueError(f"p, v must have shapes ({t.nq},), ({t.nv},); got {p.shape}, {v.shape}")
    return t, p, v


def _regressor_parts(model, p, v, v_r, a_r):
    """Body Jacobians J (nb, 6, nv) and the per-body Slotine–Li blocks A (nb, 6, 10)."""
    t, p, v = _check_state(model, p, v)
    v_r = np.asarray(v_r, dtype=float)
    a_r = np.asarray(a_r, dtype=float)
    if v_r.shape != (t.nv,) or a_r.shape != (t.nv,):
        raise ValueError(f"v_r, a_r must have shape ({t.nv},); got {v_r.shape}, {a_r.shape}")
    return regressor_blocks(model, p, v, v_r, a_r)


def slotine_li_regressor(model, p, v, v_r, a_r) -> np.ndarray:
    """Regressor Y with ``Y @ π = M(p) a_r + C(p, v) v_r + E(p)``, C the skew-consistent factorization.

    Each body contributes the wrench ``F_b = M_b (A_r,b − [g_b; 0]) + ad*_{V_r,b} (M_b V_b)``
    with V_b = J_b v, V_r,b = J_b v_r and A_r,b = J_b a_r + J̇_b v_r (J̇ along the
    actual motion); per body ``C_b(V) W = ad*_W (M_b V)`` is skew in W, so
    ``C = Σ J_bᵀ (M_b J̇_b + C_b J_b)`` makes Ṁ − 2C skew-symmetric. For
    ``v_r = v`` it is :func:`ornithopter.dynamics.regressor.inertial_regressor`.

    Parameters
    ----------
    model : Model
        Supplies the tree (kinematics) and the gravity.
    p : (nq,) array_like
        Position state [r, η, θ].
    v : (nv,) array_like [m/s, rad/s]
        Velocity state.
    v_r : (nv,) array_like [m/s, rad/s]
        Reference velocity.
    a_r : (nv,) array_like [m/s², rad/s²]
        Reference acceleration.

    Returns
    -------
    Y : (nv, 10 nb) ndarray
        Column block b multiplies π_b (see :func:`~ornithopter.dynamics.regressor.inertial_parameters`).
    """
    J, A = _regressor_parts(model, p, v, v_r, a_r)
    return np.concatenate([J[b].T @ A[b] for b in range(J.shape[0])], axis=1)


def _spatial_inertia(pi_b) -> np.ndarray:
    m, h = pi_b[0], pi_b[1:4]
    xx, xy, xz, yy, yz, zz = pi_b[4:]
    Mb = np.zeros((6, 6))
    Mb[:3, :3] = m * np.eye(3)
    Mb[:3, 3:] = -skew(h)
    Mb[3:, :3] = skew(h)
    Mb[3:, 3:] = [[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]]
    return Mb


def _mass_matrix_from(J, pi) -> np.ndarray:
    return sum(J[b].T @ _spatial_inertia(pi[10 * b:10 * b + 10]) @ J[b] for b in range(J.shape[0]))


def parameter_mass_matrix(model, p, pi) -> np.ndarray:
    """Mass matrix M(p; π) = Σ_b J_bᵀ M_b(π_b) J_b of the tree with inertial parameters π.

    Parameters
    ----------
    model : Model
    p : (nq,) array_like
    pi : (10 nb,) array_like [kg, kg m, kg m²]

    Returns
    -------
    M : (nv, nv) ndarray [kg, kg m, kg m²]
    """
    t = model.tree
    pi = np.asarray(pi, dtype=float)
    if pi.shape != (10 * t.nb,):
        raise ValueError(f"pi must have shape ({10 * t.nb},), got {pi.shape}")
    return _mass_matrix_from(body_jacobians(t, np.asarray(p, dtype=float)[THETA]), pi)


def scaled_estimate(vehicle, bodies=("right_wing", "left_wing"), factor: float = 1.5) -> np.ndarray:
    """Inertial parameters π with the named bodies' π_b scaled by ``factor`` (a heavier or lighter body).

    Scaling the whole π_b (mass, first moment and inertia together) keeps the
    body physically consistent: the same shape and centre of mass, ``factor``
    times the mass. ``factor = 1.5`` is the wing inertia wrong by 50 %.

    Parameters
    ----------
    vehicle : Vehicle or Model
    bodies : sequence of str
        Body names.
    factor : float

    Returns
    -------
    pi : (10 nb,) ndarray
    """
    veh = getattr(vehicle, "vehicle", vehicle)
    pi = inertial_parameters(veh)
    for name in bodies:
        if name not in veh.body_names:
            raise ValueError(f"unknown body {name!r} (bodies: {list(veh.body_names)})")
        b = veh.body_names.index(name)
        pi[10 * b:10 * b + 10] *= float(factor)
    return pi


class AdaptiveLaw:
    """The control law of :class:`AdaptiveJointControl`: the estimates â as its own states, â̇ the update law.

    A :class:`~ornithopter.protocols.StatefulControlLaw` (``prescribed``
    False): ``n_states`` adapted parameters, started at the control's initial
    estimate; ``torque_and_rates`` returns τ and â̇ = −Γ Y_jᵀ s.
    """

    prescribed = False

    def __init__(self, control: "AdaptiveJointControl"):
        self._control = control

    @property
    def n_states(self) -> int:
        """int: the adapted parameters (:attr:`AdaptiveJointControl.n_adapted`)."""
        return self._control.n_adapted

    def initial_state(self, t, p, v) -> np.ndarray:
        """(n_states,) ndarray: the initial estimates of the adapted parameters."""
        ctl = self._control
        return ctl.initial_estimate[ctl.adapted].copy()

    def torque_and_rates(self, t, p, v, ref, M, h, x):
        """Applied generalized force τ (nv,), base rows zero [N, N m], and the estimates' rate â̇ (n_states,).

        Parameters
        ----------
        t : float [s]
        p : (nq,) ndarray, v : (nv,) ndarray
            The state as the simulator uses it (normalised quaternion).
        ref : (3, n) array_like
            Rows θ_d, θ̇_d, θ̈_d (the control's own reference is used; they must agree).
        M : (nv, nv) ndarray
            The plant's mass matrix (the emulated base-acceleration measurement).
        h : (nv,) ndarray
            C v + E − Q as the simulator computed it (Q: the flight's external forces).
        x : (n_states,) ndarray
            The adapted entries of â.
        """
        ctl = self._control
        p = np.asarray(p, dtype=float)
        v = np.asarray(v, dtype=float)
        h = np.asarray(h, dtype=float)
        x = np.asarray(x, dtype=float)
        if x.shape != (ctl.n_adapted,):
            raise ValueError(f"x must have shape ({ctl.n_adapted},), got {x.shape}")
        a_hat = ctl.initial_estimate.copy()
        a_hat[ctl.adapted] = x
        Q_j = (np.asarray(ctl.model.nonlinear_effects(p, v), dtype=float) - h)[_J]
        out = ctl._solve(t, p, v, a_hat, np.asarray(M, dtype=float), h, Q_j)
        return out["tau"], out["a_hat_dot"]


class AdaptiveJointControl:
    """Slotine–Li adaptive tracking of the joints, base motion measured (module docstring).

    Parameters
    ----------
    model : Model
        The vehicle's model: its kinematics and gravity form the regressor;
        its inertia stands for the plant only where a measurement is emulated
        (the base acceleration) and in :meth:`analyse`.
    reference : Reference
        Joint reference θ_d(t) (the simulator's).
    estimate : (10 nb,) array_like, optional
        Initial parameter estimate π̂(0) (default: the model's own, exact).
    lam : float or (n,) array_like [1/s]
        Λ = diag(lam).
    k : float or (n,) array_like [N m s/rad], optional
        K = diag(k); default ``2 lam`` times the diagonal of the estimated
        joint inertia M̂_jj at the reference's start (the sliding variable's
        pole near 2 lam on every joint, light tail links included).
    gamma : float or (n_adapted,) array_like
        Adaptation gain. A float γ gives Γ = γ diag(σ²), σ_i the scale of
        parameter i from the initial estimate of its body (m, m ℓ, m ℓ² for
        mass, first moment and inertia entries, ℓ the body's radius of
        gyration), so γ is in 1/J; an array gives Γ's diagonal itself.
    bodies : sequence of str, optional
        Bodies whose parameters are adapted (default: all but the root).

    Notes
    -----
    The simulator that flies the control is the caller's: it takes the law
    (which carries â as its states) and the flight's force models,
    ``Simulator(model, ctl.reference, ctl.law, forces=aero)``.

    Attributes
    ----------
    law : AdaptiveLaw
        The control law to give the simulator (its states are the adapted estimates).
    adapted : (n_adapted,) ndarray of int
        Indices of the adapted entries of π.
    gamma : (n_adapted,) ndarray
        Diagonal of Γ.
    """

    def __init__(self, model, reference, estimate=None, *, lam=20.0, k=None, gamma=5.0e3, bodies=None):
        self.model = model
        self.reference = reference
        t = model.tree
        n = model.n
        self.truth = inertial_parameters(model.vehicle)
        est = self.truth.copy() if estimate is None else np.array(estimate, dtype=float).reshape(-1)
        if est.shape != (10 * t.nb,) or not np.all(np.isfinite(est)):
            raise ValueError(f"estimate must be {10 * t.nb} finite numbers, got shape {est.shape}")
        self.initial_estimate = est
        names = list(model.vehicle.body_names)
        bodies = names[1:] if bodies is None else list(bodies)
        for name in bodies:
            if name not in names:
                raise ValueError(f"unknown body {name!r} (bodies: {names})")
        idx = sorted(names.index(b) for b in bodies)
        self.adapted = np.concatenate([np.arange(10 * b, 10 * b + 10) for b in idx]).astype(int)
        self.lam = self._per_joint("lam", lam, n)
        if k is None:
            th0 = np.asarray(reference(0.0)[0], dtype=float)
            p0 = np.zeros(model.nq)
            p0[ETA] = 1.0, 0.0, 0.0, 0.0
            p0[THETA] = th0
            Mhat = parameter_mass_matrix(model, p0, est)
            k = 2.0 * self.lam * np.diag(Mhat)[_J]
        self.k = self._per_joint("k", k, n)
        if np.ndim(gamma) == 0:
            g = float(gamma)
            if not (np.isfinite(g) and g > 0):
                raise ValueError(f"gamma must be positive and finite, got {gamma}")
            self.gamma = g * self._scales(est)[self.adapted] ** 2
        else:
            self.gamma = np.array(gamma, dtype=float).reshape(-1)
            if self.gamma.shape != (self.adapted.size,) or not np.all(self.gamma > 0):
                raise ValueError(f"gamma must be a positive number or {self.adapted.size} positive numbers")
        self.law = AdaptiveLaw(self)

    @staticmethod
    def _per_joint(name, value, n):
        g = np.array(value, dtype=float).reshape(-1)
        if g.size == 1:
            g = np.full(n, g[0])
        if g.size != n or not np.all(np.isfinite(g)) or not np.all(g > 0):
            raise ValueError(f"{name} must be a positive number or {n} positive numbers, got {np.ravel(value)}")
        return g

    @staticmethod
    def _scales(pi) -> np.ndarray:
        out = np.empty_like(pi)
        for b in range(pi.size // 10):
            m = abs(pi[10 * b])
            tr = abs(pi[10 * b + 4] + pi[10 * b + 7] + pi[10 * b + 9])
            ell = np.sqrt(tr / (2.0 * m)) if m > 0 else 1.0
            out[10 * b] = m
            out[10 * b + 1:10 * b + 4] = m * ell
            out[10 * b + 4:10 * b + 10] = m * ell ** 2
        return out

    @property
    def n_adapted(self) -> int:
        """int: number of adapted parameters."""
        return int(self.adapted.size)

    # ------------------------------------------------------------------ the law
    def _errors(self, t, p, v):
        th_d, thd_d, thdd_d = (np.asarray(r, dtype=float) for r in self.reference(t))
        th, thd = p[THETA], v[THETA_DOT]
        e = th - th_d
        thd_r = thd_d - self.lam * e
        thdd_r = thdd_d - self.lam * (thd - thd_d)
        return e, thd - thd_r, thd_r, thdd_r

    def solve(self, t, p, v, a_hat, Q) -> dict:
        """The control at one state: torque, measured base acceleration and estimate rate.

        Parameters
        ----------
        t : float [s]
        p : (nq,) ndarray
            Position state (normalised quaternion).
        v : (nv,) ndarray
        a_hat : (10 nb,) ndarray
            Current estimate π̂ (non-adapted entries at their initial value).
        Q : (nv,) ndarray [N, N m]
            External generalized force (known to the law on the joint rows).

        Returns
        -------
        dict with ``tau`` (nv,) applied generalized force (base rows zero),
        ``vdot`` (nv,) the plant's acceleration under it, ``h`` (nv,) the
        plant's C v + E − Q, ``s``, ``e`` (n,), ``a_hat_dot`` (n_adapted,).
        """
        model = self.model
        Q = np.asarray(Q, dtype=float)
        M = model.mass_matrix(p)
        h = np.asarray(model.nonlinear_effects(p, v), dtype=float) - Q
        return self._solve(t, p, v, a_hat, M, h, Q[_J])

    def _solve(self, t, p, v, a_hat, M, h, Q_j) -> dict:
        """:meth:`solve` with the plant's M, h = C v + E − Q and the joint rows Q_j of Q given."""
        model = self.model
        e, s, thd_r, thdd_r = self._errors(t, p, v)
        v_r = np.r_[v[_B], thd_r]
        J, A0 = _regressor_parts(model, p, v, v_r, np.r_[np.zeros(6), thdd_r])
        nb = J.shape[0]
        Y0j = np.concatenate([J[b, :, _J].T @ A0[b] for b in range(nb)], axis=1)
        b_j = Y0j @ a_hat - Q_j - self.k * s
        Mhat = _mass_matrix_from(J, a_hat)
        # algebraic loop: M v̇ = τ − h with τ_j = M̂_jb v̇_b + b_j (the base acceleration is measured)
        Aloop = np.array(M, dtype=float)
        Aloop[_J, _B] -= Mhat[_J, _B]
        rhs = -h
        rhs[_J] += b_j
        vdot = np.linalg.solve(Aloop, rhs)
        tau = np.zeros(model.nv)
        tau[_J] = Mhat[_J, _B] @ vdot[_B] + b_j
        Yj = Y0j + self._acceleration_part(J, np.r_[vdot[_B], np.zeros(model.n)])
        a_dot = -self.gamma * (Yj[:, self.adapted].T @ s)
        return {"tau": tau, "vdot": vdot, "h": h, "s": s, "e": e, "a_hat_dot": a_dot, "Y_j": Yj}

    @staticmethod
    def _acceleration_part(J, a) -> np.ndarray:
        """Joint rows of Σ_b J_bᵀ M_b(π_b) J_b a as a regressor (n, 10 nb)."""
        blocks = []
        for b in range(J.shape[0]):
            Ab = J[b] @ a
            al, alpha = Ab[:3], Ab[3:]
            B = np.zeros((6, 10))
            B[:3, 0] = al
            B[:3, 1:4] = skew(alpha)
            B[3:, 1:4] = -skew(al)
            B[3:, 4:] = inertia_map(alpha)
            blocks.append(J[b, :, _J].T @ B)
        return np.concatenate(blocks, axis=1)

    # ------------------------------------------------------------------ analysis
    def estimates(self, result) -> np.ndarray:
        """(N, 10 nb) ndarray: π̂ along a run flown with :attr:`law` (its control-law states ``result.xc``)."""
        xc = np.asarray(result.xc, dtype=float)
        if xc.ndim != 2 or xc.shape[1] != self.n_adapted:
            raise ValueError(f"the run's control-law states have shape {xc.shape}, not (N, {self.n_adapted}): "
                             "was it flown with this control's law?")
        out = np.tile(self.initial_estimate, (xc.shape[0], 1))
        out[:, self.adapted] = xc
        return out

    def lyapunov(self, t, p, v, a_hat) -> float:
        """V = ½ sᵀ M_jj s + ½ ãᵀ Γ⁻¹ ã [J] at one state, ã = â − π (true π of the model)."""
        p = np.asarray(p, dtype=float)
        v = np.asarray(v, dtype=float)
        _, s, _, _ = self._errors(t, p, v)
        Mjj = self.model.mass_matrix(p)[_J, _J]
        at = (np.asarray(a_hat, dtype=float) - self.truth)[self.adapted]
        return 0.5 * s @ Mjj @ s + 0.5 * at @ (at / self.gamma)

    def analyse(self, result, *, step: float = 1e-6) -> dict:
        """Tracking error, sliding variable, Lyapunov function and its rate along a run.

        The rate is computed two ways: the law's ``Vdot_law = −sᵀ K s`` and
        ``Vdot`` from the plant's recorded accelerations,
        ``sᵀ M_jj ṡ + ½ sᵀ Ṁ_jj s + ãᵀ Γ⁻¹ â̇`` with ṡ = θ̈ − θ̈_r from the
        simulator's v̇, Ṁ_jj by central differences along θ̇ (``step`` [s])
        and â̇ the update law at the recorded v̇_b: an independent check of
        the passivity argument.

        Parameters
        ----------
        result : SimResult
            A run flown with :attr:`law` (recorded, ``record=True``).

        Returns
        -------
        dict of ndarrays: ``t`` (N,), ``e``, ``s`` (N, n) [rad, rad/s],
        ``a_hat`` (N, 10 nb), ``V``, ``Vdot``, ``Vdot_law`` (N,) [J, W],
        ``tau`` (N, n) [N m], ``joint_power`` (N,) [W].
        """
        model = self.model
        t_all = np.asarray(result.t, dtype=float)
        P = np.asarray(result.p, dtype=float)
        Vv = np.asarray(result.v, dtype=float)
        VD = np.asarray(result.vdot, dtype=float)
        A = self.estimates(result)
        N, n = t_all.size, model.n
        out = {"t": t_all, "e": np.empty((N, n)), "s": np.empty((N, n)), "a_hat": A, "V": np.empty(N),
               "Vdot": np.empty(N), "Vdot_law": np.empty(N)}
        for i in range(N):
            t, p, v, vd = t_all[i], P[i], Vv[i], VD[i]
            e, s, thd_r, thdd_r = self._errors(t, p, v)
            M = model.mass_matrix(p)
            Mjj = M[_J, _J]
            pp, pm = p.copy(), p.copy()
            pp[THETA] += step * v[THETA_DOT]
            pm[THETA] -= step * v[THETA_DOT]
            Mdot = (model.mass_matrix(pp)[_J, _J] - model.mass_matrix(pm)[_J, _J]) / (2.0 * step)
            sdot = vd[THETA_DOT] - thdd_r
            Yj = slotine_li_regressor(model, p, v, np.r_[v[_B], thd_r], np.r_[vd[_B], thdd_r])[_J]
            a_dot = -self.gamma * (Yj[:, self.adapted].T @ s)
            at = (A[i] - self.truth)[self.adapted]
            out["e"][i], out["s"][i] = e, s
            out["V"][i] = 0.5 * s @ Mjj @ s + 0.5 * at @ (at / self.gamma)
            out["Vdot"][i] = s @ Mjj @ sdot + 0.5 * s @ Mdot @ s + at @ (a_dot / self.gamma)
            out["Vdot_law"][i] = -s @ (self.k * s)
        tau = np.asarray(result.tau, dtype=float)[:, _J]
        out["tau"] = tau
        out["joint_power"] = np.einsum("ij,ij->i", tau, Vv[:, _J])
        return out


class FixedEstimateLaw:
    """A joint law (computed torque, PFL) that sees the inertia of a fixed parameter estimate π̂.

    The wrapped law is given M(p; π̂) and C v + E (π̂) − Q in place of the
    plant's, with the external force Q known exactly (as for
    :class:`AdaptiveJointControl`): the fixed-parameter counterpart of the
    adaptive law, for side-by-side comparisons with a wrong inertia.

    Parameters
    ----------
    law : ControlLaw
        E.g. :class:`~ornithopter.control.ComputedTorque`.
    model : Model
        The plant (its inertia only recovers Q from the simulator's h).
    estimate : (10 nb,) array_like
        π̂ the law believes.
    """

    prescribed = False

    def __init__(self, law, model, estimate):
        self.inner = law
        self.model = model
        self.estimate = np.array(estimate, dtype=float).reshape(-1)
        if self.estimate.shape != (10 * model.tree.nb,):
            raise ValueError(f"estimate must have {10 * model.tree.nb} entries, got {self.estimate.size}")

    def torque(self, t, p, v, ref, M, h) -> np.ndarray:
        """(nv,) ndarray: the wrapped law's τ computed with the estimate's M̂ and ĥ."""
        p = np.asarray(p, dtype=float)
        v = np.asarray(v, dtype=float)
        Q = np.asarray(self.model.nonlinear_effects(p, v), dtype=float) - np.asarray(h, dtype=float)
        M_hat = parameter_mass_matrix(self.model, p, self.estimate)
        h_hat = inertial_regressor(self.model, p, v, np.zeros(self.model.nv)) @ self.estimate - Q
        return np.asarray(self.inner.torque(t, p, v, ref, M_hat, h_hat), dtype=float)
