"""The state layout: named slices of the flight state and the reduced charts the analyses use.

The full state of a vehicle with n joints (docs/conventions.md) is

    p = [r (3), η (4), θ (n)]              generalized coordinates (nq = 7 + n)
    v = [v_b (3), ω_b (3), θ̇ (n)]          generalized velocities  (nv = 6 + n)

with r [m] the fuselage origin in the inertial NED frame K_I, η the unit
attitude quaternion (scalar first), θ [rad] the joint angles, v_b = (u, v, w)
[m/s] and ω_b = (p, q, r) [rad/s] the fuselage velocity and angular velocity
in the body frame K_0 and θ̇ [rad/s] the joint rates. The simulator integrates

    y = [p (nq), v (nv), x_f (n_force), x_c (n_law), W_joint, W_ext]
                                        (n_states = nq + nv + n_force + n_law + n_work)

with x_f the force models' states (aerodynamic lag states, stacked in the
order of the force models), x_c the control law's own states (the adaptive
law's parameter estimates; none for the other laws) and the work integrals [J]
of the joints and of the external forces. :class:`StateLayout` names these slices; code indexes with
them (``p[layout.eta]``, ``P[:, layout.theta]``, ``y[..., layout.v]``), never
with bare numbers.

The analyses work in reduced charts — coordinates that drop the cyclic states
(north, east position; heading where it is neutral) and replace the quaternion
by 3-2-1 Euler angles. Each is named once here:

:class:`FlightChart`
    x = [u, v, w, p, q, r, roll Φ, pitch Θ, θ, θ̇, yaw Ψ, altitude h] (2n + 10): the
    linear models' and the autopilot's state.
:class:`FloquetChart`
    x = [u, v, w, p, q, r, Φ, Θ, (θ, θ̇), (lag states)]: the states of the trim's
    monodromy matrix (joints for laws that leave them free, lag states where the
    force models have them).
:class:`OrbitChart`
    x = [u, w, q, Θ, (θ, θ̇), (lag states)]: the periodic trim's unknown initial
    state (the symmetric, longitudinal part of the orbit).
:class:`InitialConditionChart`
    a chosen subset of [u, w, q, Θ, z]: the initial conditions estimated by
    output-error identification.

Every chart has ``names`` and a ``from_full`` / ``to_full`` pair; ``to_full``
fills the coordinates the chart leaves out from a reference state. Units are
SI throughout (m, m/s, rad, rad/s; lag states in the force model's units).

The module-level integer constants (:data:`P_ETA`, :data:`P_THETA`,
:data:`V_THETA`, :data:`X_THETA`, ...) are the same offsets as plain ints, for
compiled (Numba) kernels, which cannot hold a layout object.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import InputError
from .rotations import euler_from_quat, quat_from_euler

__all__ = ["StateLayout"]

#: Index of the north, east and down position of the fuselage origin in p [m].
P_X, P_Y, P_Z = 0, 1, 2
#: First slot of the quaternion η in p (η = p[ETA]).
P_ETA = 3
#: First joint angle in p; also the number of base coordinates (r, η).
P_THETA = 7
#: Index of the body velocities u, v, w [m/s] and rates p, q, r [rad/s] in v.
V_U, V_V, V_W, V_P, V_Q, V_R = 0, 1, 2, 3, 4, 5
#: First joint rate in v; also the number of base velocities (v_b, ω_b).
V_THETA = 6
#: Slices of p and v that hold for every joint count (the joint slices run to the end of p, v):
#: position r [m], quaternion η, joint angles θ [rad]; body velocity v_b [m/s], angular velocity ω_b
#: [rad/s], both (the twist), joint rates θ̇ [rad/s]. For y, or bounded slices, use a :class:`StateLayout`.
POSITION = slice(P_X, P_Z + 1)
ETA = slice(P_ETA, P_ETA + 4)
THETA = slice(P_THETA, None)
V_B = slice(V_U, V_W + 1)
W_B = slice(V_P, V_R + 1)
TWIST = slice(0, V_THETA)
THETA_DOT = slice(V_THETA, None)
#: Index of roll Φ and pitch Θ [rad] in the flight and Floquet charts (after u, v, w, p, q, r).
X_ROLL, X_PITCH = 6, 7
#: First joint angle in the flight and Floquet charts; also the number of their base states.
X_THETA = 8

#: Names of the base states of the flight and Floquet charts.
BASE_STATE_NAMES = ("u", "v", "w", "p", "q", "r", "roll", "pitch")

#: Names an :class:`InitialConditionChart` may hold.
INITIAL_CONDITION_NAMES = ("u", "w", "q", "pitch", "z")


def joint_state_names(joint_names) -> tuple:
    """Names of the joint angles then the joint rates: ``(j, ..., j_rate, ...)``.

    Parameters
    ----------
    joint_names : sequence of str
        (n,) joint names.

    Returns
    -------
    tuple of str
        (2n,) names.
    """
    j = tuple(joint_names)
    return j + tuple(f"{k}_rate" for k in j)


def lag_state_names(n_lag: int) -> tuple:
    """Names of ``n_lag`` force-model (lag) states: ``lag_0, lag_1, ...``."""
    return tuple(f"lag_{k}" for k in range(int(n_lag)))


def _joint_names(joints) -> tuple:
    if isinstance(joints, (int, np.integer)):
        if joints < 0:
            raise InputError("n_joints", joints, "must be >= 0")
        return tuple(f"joint_{k}" for k in range(int(joints)))
    return tuple(str(j) for j in joints)


def _count(name, value) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
        raise InputError(name, value, "must be an integer >= 0")
    return int(value)


class StateLayout:
    """Named slices of p, v and the simulator's integrated state y (module documentation).

    Parameters
    ----------
    joints : int or sequence of str
        The number of joints n, or their names (the charts' state names use them;
        from a count they are ``joint_0, ...``).
    n_force : int
        Number of force-model (lag) states in y.
    n_law : int
        Number of the control law's states in y (after the force-model states).
    n_work : int
        Number of work integrals at the end of y (the simulator keeps two: joints, external).

    Attributes
    ----------
    n, n_force, n_law, n_work : int
    joint_names : tuple of str
    nq, nv, n_states : int
        Lengths of p (7 + n), v (6 + n) and y (nq + nv + n_force + n_law + n_work).
    r, eta, theta : slice
        In p: position [m] (3), quaternion (4, scalar first), joint angles [rad] (n).
    base_q : slice
        In p: r and η (7).
    v_b, w_b, theta_dot : slice
        In v: body velocity [m/s] (3), body angular velocity [rad/s] (3), joint rates [rad/s] (n).
    twist : slice
        In v: v_b and ω_b (6).
    p, v, force, law, work : slice
        In y: coordinates, velocities, force-model states, control-law states, work integrals [J].
    work_joint, work_external : int
        In y: the joints' and the external forces' work (the last two slots).

    Examples
    --------
    >>> lay = StateLayout(4, n_force=2)
    >>> lay.nq, lay.nv, lay.n_states
    (11, 10, 25)
    >>> lay.eta, lay.theta_dot, lay.force
    (slice(3, 7, None), slice(6, 10, None), slice(21, 23, None))
    >>> StateLayout(4, n_force=2, n_law=40).law
    slice(23, 63, None)
    """

    __slots__ = ("n", "n_force", "n_law", "n_work", "joint_names", "nq", "nv", "n_states", "r", "eta", "theta",
                 "base_q", "v_b", "w_b", "theta_dot", "twist", "p", "v", "force", "law", "work", "work_joint",
                 "work_external")

    def __init__(self, joints, n_force: int = 0, n_work: int = 2, *, n_law: int = 0):
        names = _joint_names(joints)
        n = len(names)
        self.n = n
        self.n_force = _count("n_force", n_force)
        self.n_law = _count("n_law", n_law)
        self.n_work = _count("n_work", n_work)
        self.joint_names = names
        self.nq = P_THETA + n
        self.nv = V_THETA + n
        self.n_states = self.nq + self.nv + self.n_force + self.n_law + self.n_work
        self.r = slice(P_X, P_Z + 1)
        self.eta = slice(P_ETA, P_ETA + 4)
        self.theta = slice(P_THETA, P_THETA + n)
        self.base_q = slice(0, P_THETA)
        self.v_b = slice(V_U, V_W + 1)
        self.w_b = slice(V_P, V_R + 1)
        self.theta_dot = slice(V_THETA, V_THETA + n)
        self.twist = slice(0, V_THETA)
        o = self.nq + self.nv
        self.p = slice(0, self.nq)
        self.v = slice(self.nq, o)
        self.force = slice(o, o + self.n_force)
        self.law = slice(self.force.stop, self.force.stop + self.n_law)
        self.work = slice(self.law.stop, self.n_states)
        self.work_joint = self.n_states - 2 if self.n_work >= 2 else None
        self.work_external = self.n_states - 1 if self.n_work >= 1 else None

    def __repr__(self):
        return f"StateLayout({self.n} joints, n_force={self.n_force}, n_law={self.n_law}, n_work={self.n_work})"

    def _key(self):
        return self.joint_names, self.n_force, self.n_law, self.n_work

    def __eq__(self, other):
        return isinstance(other, StateLayout) and self._key() == other._key()

    def __hash__(self):
        return hash(self._key())

    # ------------------------------------------------------------ y
    def split(self, y):
        """Views of y: (p, v, x_f, x_c, work).

        Parameters
        ----------
        y : (..., n_states) ndarray
            One state or a stack of states (last axis the state).

        Returns
        -------
        p : (..., nq) ndarray
        v : (..., nv) ndarray
        xf : (..., n_force) ndarray
        xc : (..., n_law) ndarray
        work : (..., n_work) ndarray [J]
        """
        y = np.asarray(y)
        if y.shape[-1] != self.n_states:
            raise InputError("y", f"shape {y.shape}", f"the last axis must have {self.n_states} states")
        return y[..., self.p], y[..., self.v], y[..., self.force], y[..., self.law], y[..., self.work]

    def pack(self, p, v, xf=None, work=None, *, xc=None) -> np.ndarray:
        """(n_states,) ndarray: y from p (nq,), v (nv,), force-model states (n_force,), work [J] (n_work,)
        and control-law states ``xc`` (n_law,).

        Missing states and work integrals are zero.
        """
        y = np.zeros(self.n_states)
        y[self.p] = p
        y[self.v] = v
        if xf is not None:
            y[self.force] = xf
        if xc is not None:
            y[self.law] = xc
        if work is not None:
            y[self.work] = work
        return y

    # ------------------------------------------------------------ charts
    def flight_chart(self) -> "FlightChart":
        """The linear models' and the autopilot's chart of this layout (:class:`FlightChart`)."""
        return FlightChart(self.joint_names)

    def floquet_chart(self, *, joints: bool = True, lag: bool = False) -> "FloquetChart":
        """The Floquet chart (:class:`FloquetChart`): joint states if ``joints``, the n_force lag states if ``lag``."""
        return FloquetChart(self.joint_names, joints=joints, n_lag=self.n_force if lag else 0)

    def orbit_chart(self, *, joints: bool = False, lag: bool = False) -> "OrbitChart":
        """The trim's orbit chart (:class:`OrbitChart`): joint states if ``joints``, n_force lag states if ``lag``."""
        return OrbitChart(self.joint_names, joints=joints, n_lag=self.n_force if lag else 0)


def _pitch(p) -> float:
    return euler_from_quat(p[ETA])[1]


@dataclass(frozen=True)
class FlightChart:
    """x = [u, v, w, p, q, r, Φ, Θ, θ (n), θ̇ (n), Ψ, h]: the linear models' and the autopilot's state (2n + 10).

    Body velocities [m/s] and rates [rad/s], 3-2-1 Euler roll Φ and pitch Θ
    [rad], joint angles [rad] and rates [rad/s], heading Ψ [rad] and altitude
    h = −z [m]; north and east positions are cyclic and left out.

    Parameters
    ----------
    joint_names : sequence of str
        (n,) joint names (a count gives ``joint_0, ...``).

    Attributes
    ----------
    n, size : int
        Joints; length of x (2n + 10).
    names : tuple of str
        ``u, v, w, p, q, r, roll, pitch, <joints>, <joint>_rate..., yaw, altitude``.
    twist : slice
        u … r (6) in x.
    roll, pitch, yaw, altitude : int
        Indices in x.
    theta, theta_dot : slice
        Joint angles and rates in x.
    """

    joint_names: tuple

    def __init__(self, joint_names):
        object.__setattr__(self, "joint_names", _joint_names(joint_names))

    @property
    def n(self) -> int:
        return len(self.joint_names)

    @property
    def size(self) -> int:
        return X_THETA + 2 * self.n + 2

    @property
    def names(self) -> tuple:
        return BASE_STATE_NAMES + joint_state_names(self.joint_names) + ("yaw", "altitude")

    twist = slice(0, V_THETA)
    roll = X_ROLL
    pitch = X_PITCH

    @property
    def theta(self) -> slice:
        return slice(X_THETA, X_THETA + self.n)

    @property
    def theta_dot(self) -> slice:
        return slice(X_THETA + self.n, X_THETA + 2 * self.n)

    @property
    def yaw(self) -> int:
        return X_THETA + 2 * self.n

    @property
    def altitude(self) -> int:
        return X_THETA + 2 * self.n + 1

    def from_full(self, p, v) -> np.ndarray:
        """(2n + 10,) ndarray: x of p (nq,) and v (nv,) (the quaternion need not be normalised)."""
        n = self.n
        x = np.empty(self.size)
        yaw, pitch, roll = euler_from_quat(p[ETA])
        x[:V_THETA] = v[TWIST]
        x[X_ROLL] = roll
        x[X_PITCH] = pitch
        x[X_THETA:X_THETA + n] = p[THETA]
        x[X_THETA + n:X_THETA + 2 * n] = v[THETA_DOT]
        x[X_THETA + 2 * n] = yaw
        x[X_THETA + 2 * n + 1] = -p[P_Z]
        return x

    def to_full(self, x):
        """(p (nq,), v (nv,)) of x, with the fuselage origin over the inertial origin (north = east = 0)."""
        n = self.n
        p = np.empty(P_THETA + n)
        p[P_X] = 0.0
        p[P_Y] = 0.0
        p[P_Z] = -x[X_THETA + 2 * n + 1]
        p[ETA] = quat_from_euler(x[X_THETA + 2 * n], x[X_PITCH], x[X_ROLL])
        p[THETA] = x[X_THETA:X_THETA + n]
        v = np.concatenate([x[:V_THETA], x[X_THETA + n:X_THETA + 2 * n]])
        return p, v


class _JointLagChart:
    """What the Floquet and orbit charts share: ``n_base`` body coordinates, then the joint angles and
    rates (when ``joints``), then the lag states (``n_lag``); subclasses name the body coordinates."""

    n_base: int = 0
    base_names: tuple = ()

    def _init(self, joint_names, joints: bool, n_lag: int) -> None:
        object.__setattr__(self, "joint_names", _joint_names(joint_names))
        object.__setattr__(self, "joints", bool(joints))
        object.__setattr__(self, "n_lag", _count("n_lag", n_lag))

    @property
    def n(self) -> int:
        return len(self.joint_names)

    @property
    def n_body(self) -> int:
        """int: coordinates before the lag states (``n_base``, or ``n_base`` + 2n with the joints)."""
        return self.n_base + (2 * self.n if self.joints else 0)

    @property
    def size(self) -> int:
        return self.n_body + self.n_lag

    @property
    def names(self) -> tuple:
        j = joint_state_names(self.joint_names) if self.joints else ()
        return self.base_names + j + lag_state_names(self.n_lag)

    @property
    def theta(self) -> slice:
        return slice(self.n_base, self.n_base + (self.n if self.joints else 0))

    @property
    def theta_dot(self) -> slice:
        return slice(self.theta.stop, self.n_body)

    @property
    def lag(self) -> slice:
        return slice(self.n_body, self.size)

    def _joints_and_lag_into(self, x, p, v, xf) -> np.ndarray:
        if self.joints:
            x[self.theta] = p[THETA]
            x[self.theta_dot] = v[THETA_DOT]
        if self.n_lag:
            x[self.lag] = xf
        return x

    def _joints_and_lag_from(self, x, p, v):
        """(p, v, xf) with the joints of x written into p, v (when they are coordinates) and the lag states of x."""
        if self.joints:
            p[THETA] = x[self.theta]
            v[THETA_DOT] = x[self.theta_dot]
        return p, v, (np.asarray(x[self.lag]) if self.n_lag else None)


@dataclass(frozen=True)
class FloquetChart(_JointLagChart):
    """x = [u, v, w, p, q, r, Φ, Θ, (θ, θ̇), (lag states)]: the states of the trim's monodromy matrix.

    The flight chart without the neutral heading and altitude; the joint
    angles [rad] and rates [rad/s] are states for laws that leave the joints
    free (``joints``), and the force models' lag states follow where the orbit
    has them (``n_lag``).

    Parameters
    ----------
    joint_names : sequence of str
        (n,) joint names (a count gives ``joint_0, ...``).
    joints : bool
        The joint angles and rates are states.
    n_lag : int
        Number of lag states.

    Attributes
    ----------
    n, size : int
        Joints; length of x (8 [+ 2n] + n_lag).
    names : tuple of str
        ``u, v, w, p, q, r, roll, pitch[, <joints>, <joint>_rate...][, lag_0, ...]``.
    theta, theta_dot, lag : slice
        In x (empty slices where absent).
    """

    joint_names: tuple
    joints: bool = True
    n_lag: int = 0

    n_base = X_THETA
    base_names = BASE_STATE_NAMES

    def __init__(self, joint_names, *, joints: bool = True, n_lag: int = 0):
        self._init(joint_names, joints, n_lag)

    def from_full(self, p, v, xf=None) -> np.ndarray:
        """(size,) ndarray: x of p (nq,), v (nv,) and, with lag states, the force-model states xf (n_lag,)."""
        e = euler_from_quat(p[ETA])
        x = np.empty(self.size)
        x[:V_THETA] = v[TWIST]
        x[X_ROLL] = e[2]
        x[X_PITCH] = e[1]
        return self._joints_and_lag_into(x, p, v, xf)

    def to_full(self, x, p_ref, v_ref):
        """The full state of x: heading and position from the reference (p_ref (nq,), v_ref (nv,)).

        Returns
        -------
        p : (nq,) ndarray
        v : (nv,) ndarray
        xf : (n_lag,) ndarray or None
            The lag states (None without them); the joints are the reference's
            when they are not states.
        """
        p = np.array(p_ref, dtype=float)
        v = np.array(v_ref, dtype=float)
        v[TWIST] = x[:V_THETA]
        p[ETA] = quat_from_euler(euler_from_quat(p[ETA])[0], x[X_PITCH], x[X_ROLL])
        return self._joints_and_lag_from(x, p, v)


@dataclass(frozen=True)
class OrbitChart(_JointLagChart):
    """x = [u, w, q, Θ, (θ, θ̇), (lag states)]: the periodic trim's unknown initial state.

    The symmetric, longitudinal part of the orbit's state — body-axis u, w
    [m/s], pitch rate q [rad/s], pitch attitude Θ [rad] — then the joint
    angles [rad] and rates [rad/s] for laws that leave the joints free
    (``joints``), then the force models' lag states (``n_lag``). Position,
    heading and the lateral states are not unknowns of the trim: they start at
    the reference's (a wings-level flight with no sideslip).

    Parameters
    ----------
    joint_names : sequence of str
        (n,) joint names (a count gives ``joint_0, ...``).
    joints : bool
        The joint angles and rates are coordinates.
    n_lag : int
        Number of lag states.

    Attributes
    ----------
    n, size, n_body : int
        Joints; length of x (4 [+ 2n] + n_lag); coordinates before the lag states.
    names : tuple of str
        ``u, w, q, pitch[, <joints>, <joint>_rate...][, lag_0, ...]``.
    u, w, q, pitch : int
        Indices in x (0 … 3).
    theta, theta_dot, lag : slice
        In x (empty slices where absent).
    """

    joint_names: tuple
    joints: bool = False
    n_lag: int = 0

    u, w, q, pitch = 0, 1, 2, 3
    n_base = 4
    base_names = ("u", "w", "q", "pitch")

    def __init__(self, joint_names, *, joints: bool = False, n_lag: int = 0):
        self._init(joint_names, joints, n_lag)

    def from_full(self, p, v, xf=None) -> np.ndarray:
        """(size,) ndarray: x of p (nq,), v (nv,) and, with lag states, the force-model states xf (n_lag,)."""
        x = np.empty(self.size)
        x[self.u] = v[V_U]
        x[self.w] = v[V_W]
        x[self.q] = v[V_Q]
        x[self.pitch] = _pitch(p)
        return self._joints_and_lag_into(x, p, v, xf)

    def to_full(self, x, p_ref, v_ref):
        """The full state of x, the other coordinates from the reference (p_ref (nq,), v_ref (nv,)).

        Returns
        -------
        p : (nq,) ndarray
        v : (nv,) ndarray
        xf : (n_lag,) ndarray or None
            The lag states (None without them).
        """
        p = np.array(p_ref, dtype=float)
        v = np.array(v_ref, dtype=float)
        v[V_U], v[V_W], v[V_Q] = x[self.u], x[self.w], x[self.q]
        yaw, _, roll = euler_from_quat(p[ETA])
        p[ETA] = quat_from_euler(yaw, x[self.pitch], roll)
        return self._joints_and_lag_from(x, p, v)


@dataclass(frozen=True)
class InitialConditionChart:
    """A chosen subset of [u, w, q, Θ, z]: the initial conditions output-error identification estimates.

    Body-axis u, w [m/s], pitch rate q [rad/s], pitch attitude Θ [rad] and
    down position z [m], in the order given.

    Parameters
    ----------
    names : sequence of str
        Each one of :data:`INITIAL_CONDITION_NAMES`.

    Attributes
    ----------
    names : tuple of str
    size : int
    """

    names: tuple

    def __init__(self, names):
        names = tuple(names)
        for n in names:
            if n not in INITIAL_CONDITION_NAMES:
                raise InputError("initial_states", n, f"must be one of {list(INITIAL_CONDITION_NAMES)}")
        object.__setattr__(self, "names", names)

    @property
    def size(self) -> int:
        return len(self.names)

    def from_full(self, p, v) -> np.ndarray:
        """(size,) ndarray: the chart's values of p (nq,) and v (nv,)."""
        vals = {"u": v[V_U], "w": v[V_W], "q": v[V_Q], "z": p[P_Z]}
        if "pitch" in self.names:
            vals["pitch"] = _pitch(p)
        return np.array([vals[n] for n in self.names])

    def to_full(self, x, p_ref, v_ref):
        """(p (nq,), v (nv,)): the reference with the chart's coordinates set to x (heading and roll kept)."""
        p = np.array(p_ref, dtype=float)
        v = np.array(v_ref, dtype=float)
        yaw, pitch, roll = euler_from_quat(p[ETA])
        for n, value in zip(self.names, x):
            if n == "u":
                v[V_U] = value
            elif n == "w":
                v[V_W] = value
            elif n == "q":
                v[V_Q] = value
            elif n == "pitch":
                pitch = value
            elif n == "z":
                p[P_Z] = value
        p[ETA] = quat_from_euler(yaw, pitch, roll)
        return p, v
