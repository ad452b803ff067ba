"""Immutable, validated description of a floating-base tree of rigid bodies.

A vehicle is a *root* body (the fuselage, frame K_0) and any number of child
bodies, each hanging from its parent on a revolute joint. Frames:

* The root frame K_0 has its origin at the point whose velocity is the state's
  ``v`` (for the Slow Hawk: the fuselage centre of mass), x forward, y right,
  z down.
* A child body's frame has its origin **on its joint axis, at the joint
  location** ``joint.origin`` (given in the parent frame). At zero joint angle
  its axes are the parent's axes turned by the fixed rotation ``joint.rpy``
  (URDF convention, R = Rz(yaw) Ry(pitch) Rx(roll)); the joint then rotates the
  child frame about ``joint.axis`` (a direction in the child frame, equal in the
  parent frame at zero angle) by the joint angle, right-handed.
* Every body's centre of mass ``com`` is given in its own frame and its inertia
  tensor ``inertia`` is about its centre of mass, in its own frame.

All values are SI (m, kg, kg m^2, rad, s). Instances validate themselves on
construction and raise :class:`~ornithopter.errors.InputError` naming
the key path, value and rule. Every number is checked finite and within its
range in :data:`ornithopter.limits.LIMITS`; after the per-body rules, a
:class:`Vehicle` checks that its mass matrix (:func:`mass_matrix_at`) is
finite, symmetric and safely positive definite at zero and at three fixed
spreads of joint angles (docs/inputs.md).
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import math
from dataclasses import dataclass, field
from typing import Iterable

import numpy as np

from ..errors import InputError
from ..layout import BASE_STATE_NAMES, TWIST, V_THETA
from ..limits import LIMITS, check_size
from ..validation import bounded, checked, matrix3_of, vector_of

__all__ = ["RevoluteJoint", "Body", "Station", "LiftingSurface", "Stroke", "ParasiteDrag", "Vehicle"]

Vec3 = tuple[float, float, float]
Mat3 = tuple[Vec3, Vec3, Vec3]

_REL_TOL = 1e-9


def _finite_vector(key: str, value, n: int = 3, limit: str = "length") -> tuple[float, ...]:
    """``value`` as ``n`` floats within ``LIMITS[limit]`` (the vehicle file's check: :func:`~ornithopter.validation.vector_of`)."""
    return checked(key, value, vector_of, limit, n)


def _finite_number(key: str, value, limit: str, sign: str | None = None) -> float:
    """``value`` as a float within ``LIMITS[limit]`` (the vehicle file's check: :func:`~ornithopter.validation.bounded`).

    ``sign`` ("positive" or "non-negative") gives a broken sign its own
    message naming the key (e.g. "mass must be positive") before the range is checked.
    """
    return checked(key, value, bounded, limit, sign, label=key.rpartition(".")[2])


def _direction(key: str, value) -> tuple[float, float, float]:
    """A non-zero direction (components within the ``direction`` limit); its length is computed scaled."""
    vec = _finite_vector(key, value, limit="direction")
    if _norm(vec) < 1e-12:
        raise InputError(key, list(vec), "direction must have non-zero length")
    return vec


def _norm(vec) -> float:
    """Euclidean length, scaled first so that no square overflows or underflows to zero."""
    big = max(abs(x) for x in vec)
    if big == 0.0:
        return 0.0
    return big * math.sqrt(sum((x / big) ** 2 for x in vec))


def _matrix3(key: str, value) -> Mat3:
    """``value`` as a 3x3 matrix of inertia entries (the vehicle file's check: :func:`~ornithopter.validation.matrix3_of`)."""
    return checked(key, value, matrix3_of, "inertia")


def _check_inertia(key: str, inertia: Mat3) -> None:
    J = np.array(inertia, dtype=float)
    scale = float(np.abs(J).max())
    if scale == 0.0:
        raise InputError(key, inertia, "inertia tensor must be positive definite (principal moments [0, 0, 0])")
    Js = J / scale  # entries in [-1, 1]: nothing below can overflow
    if not np.isfinite(Js).all() or np.abs(Js - Js.T).max() > _REL_TOL:
        raise InputError(key, inertia, "inertia tensor must be symmetric")
    eig_s = np.linalg.eigvalsh(0.5 * (Js + Js.T))
    eig = eig_s * scale
    if not np.isfinite(eig_s).all() or eig_s.min() <= _REL_TOL:
        raise InputError(
            key, inertia,
            f"inertia tensor must be positive definite (principal moments {eig.tolist()})",
        )
    a, b, c = eig
    if eig_s[2] > eig_s[0] + eig_s[1] + _REL_TOL:
        raise InputError(
            key, inertia,
            "principal moments violate the triangle inequality "
            f"(largest {c:.6g} > sum of the other two {a + b:.6g})",
        )
    floor = LIMITS["principal_moment"]
    if eig[0] < floor.low:
        raise InputError(key, inertia, f"principal moments must be at least {floor.low:g} kg m^2 (the floor of "
                         f"limit 'principal_moment'; principal moments {eig.tolist()})")


def _name(key: str, value) -> str:
    if not isinstance(value, str) or not value:
        raise InputError(key, value, "must be a non-empty string")
    if not all(ch.isalnum() or ch in "_-" for ch in value):
        raise InputError(key, value, "may contain only letters, digits, '_' and '-'")
    return value


def rpy_matrix(rpy: Iterable[float]) -> np.ndarray:
    """Rotation matrix R = Rz(yaw) Ry(pitch) Rx(roll) (URDF convention).

    Parameters
    ----------
    rpy : (3,) array_like [rad]
        Roll, pitch, yaw.

    Returns
    -------
    R : (3, 3) ndarray
        Maps vectors in the rotated frame into the reference frame.
    """
    r, p, y = (float(x) for x in rpy)
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


@dataclass(frozen=True)
class RevoluteJoint:
    """Revolute joint connecting a body to its parent.

    Attributes
    ----------
    name : str
        Name of the joint angle (e.g. ``theta11``); unique in the vehicle.
    axis : (3,) tuple [-]
        Rotation axis in the child frame (need not be unit length; it is
        normalised when used). Positive angle is right-handed about it.
    origin : (3,) tuple [m]
        Joint location (child frame origin) in the parent frame.
    rpy : (3,) tuple [rad]
        Fixed orientation of the child frame relative to the parent at zero
        angle, R = Rz(yaw) Ry(pitch) Rx(roll).
    """

    name: str
    axis: Vec3
    origin: Vec3
    rpy: Vec3 = (0.0, 0.0, 0.0)
    _key: str = field(default="joint", repr=False, compare=False)

    def __post_init__(self):
        k = self._key
        object.__setattr__(self, "name", _name(f"{k}.name", self.name))
        axis = _finite_vector(f"{k}.axis", self.axis, limit="direction")
        if _norm(axis) < 1e-12:
            raise InputError(f"{k}.axis", list(axis), "joint axis must have non-zero length")
        object.__setattr__(self, "axis", axis)
        object.__setattr__(self, "origin", _finite_vector(f"{k}.origin", self.origin))
        object.__setattr__(self, "rpy", _finite_vector(f"{k}.rpy", self.rpy, limit="angle"))

    @property
    def unit_axis(self) -> np.ndarray:
        """(3,) ndarray: the joint axis normalised to unit length."""
        a = np.array(self.axis)
        a = a / np.abs(a).max()
        return a / np.linalg.norm(a)

    @property
    def rotation(self) -> np.ndarray:
        """(3, 3) ndarray: fixed rotation of the child frame at zero angle."""
        return rpy_matrix(self.rpy)


@dataclass(frozen=True)
class Body:
    """A rigid body of the tree.

    Attributes
    ----------
    name : str
        Unique body name.
    mass : float [kg]
        Must be positive.
    com : (3,) tuple [m]
        Centre of mass in the body frame.
    inertia : (3, 3) tuple [kg m^2]
        Inertia tensor about the centre of mass, in the body frame: symmetric,
        positive definite, principal moments obeying the triangle inequality.
    parent : str or None
        Name of the parent body; ``None`` for the root.
    joint : RevoluteJoint or None
        The joint to the parent; ``None`` exactly when ``parent`` is ``None``.
    """

    name: str
    mass: float
    com: Vec3
    inertia: Mat3
    parent: str | None = None
    joint: RevoluteJoint | None = None
    _key: str = field(default="", repr=False, compare=False)

    def __post_init__(self):
        k = self._key or f"bodies.{self.name}"
        object.__setattr__(self, "name", _name(k, self.name))
        m = _finite_number(f"{k}.mass", self.mass, "mass", sign="positive")
        object.__setattr__(self, "mass", m)
        object.__setattr__(self, "com", _finite_vector(f"{k}.com", self.com))
        inertia = _matrix3(f"{k}.inertia", self.inertia)
        _check_inertia(f"{k}.inertia", inertia)
        object.__setattr__(self, "inertia", inertia)
        if self.parent is not None:
            _name(f"{k}.parent", self.parent)
        if self.parent is not None and self.joint is None:
            raise InputError(f"{k}.joint", self.parent, "a body has a joint exactly when it has a parent")
        if self.parent is None and self.joint is not None:
            raise InputError.rule_only(f"{k}.parent", "a body has a joint exactly when it has a parent")
        if self.joint is not None and not isinstance(self.joint, RevoluteJoint):
            raise InputError(f"{k}.joint", self.joint, "must be a RevoluteJoint")


@dataclass(frozen=True)
class Station:
    """A spanwise station of a lifting surface.

    Attributes
    ----------
    position : (3,) tuple [m]
        Quarter-chord point in the frame of the surface's body.
    chord : float [m]
        Local chord, >= 0 (zero allowed at a pointed tip).
    incidence : float [rad]
        Local section pitch relative to the surface's chord direction,
        positive leading edge up (toward the normal).
    """

    position: Vec3
    chord: float
    incidence: float = 0.0
    _key: str = field(default="station", repr=False, compare=False)

    def __post_init__(self):
        k = self._key
        object.__setattr__(self, "position", _finite_vector(f"{k}.position", self.position))
        c = _finite_number(f"{k}.chord", self.chord, "chord", sign="non-negative")
        object.__setattr__(self, "chord", c)
        object.__setattr__(self, "incidence", _finite_number(f"{k}.incidence", self.incidence, "angle"))


@dataclass(frozen=True)
class LiftingSurface:
    """A lifting surface (wing or tail panel) fixed to a body.

    The surface is the ruled sheet through its stations' quarter-chord points;
    strips for the aerodynamics are cut between consecutive stations.

    Attributes
    ----------
    name : str
        Unique surface name.
    body : str
        Name of the body carrying it.
    stations : tuple of Station
        At least two, ordered from root to tip.
    chord_direction : (3,) tuple [-]
        Leading edge to trailing edge direction at zero incidence, body frame.
    normal : (3,) tuple [-]
        Lift-positive normal at zero incidence (perpendicular to
        ``chord_direction``), body frame.
    zero_lift_angle : float [rad]
        Section zero-lift angle of attack (negative for positive camber).
    twist_gain : float [s]
        Passive twist: section pitch changes by ``twist_gain * (s / b) *
        joint_rate`` with s the distance from the root station along the
        span, b the surface span, and joint_rate the rate of the body's joint.
    """

    name: str
    body: str
    stations: tuple[Station, ...]
    chord_direction: Vec3 = (-1.0, 0.0, 0.0)
    normal: Vec3 = (0.0, 0.0, -1.0)
    zero_lift_angle: float = 0.0
    twist_gain: float = 0.0
    _key: str = field(default="", repr=False, compare=False)

    def __post_init__(self):
        k = self._key or f"surfaces.{self.name}"
        object.__setattr__(self, "name", _name(k, self.name))
        _name(f"{k}.body", self.body)
        stations = tuple(self.stations)
        if len(stations) < 2:
            raise InputError(f"{k}.stations", len(stations), "a surface needs at least two stations")
        if not all(isinstance(s, Station) for s in stations):
            raise InputError(f"{k}.stations", stations, "stations must be Station objects")
        object.__setattr__(self, "stations", stations)
        if max(s.chord for s in stations) <= 0.0:
            raise InputError(f"{k}.stations", [s.chord for s in stations], "at least one chord must be positive")
        pts = np.array([s.position for s in stations])
        gaps = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        if gaps.min() <= 1e-9:
            i = int(np.argmin(gaps))
            raise InputError(f"{k}.stations[{i + 1}].position", list(stations[i + 1].position),
                             "consecutive stations must not coincide")
        cd = _direction(f"{k}.chord_direction", self.chord_direction)
        nr = _direction(f"{k}.normal", self.normal)
        c_hat = np.array(cd) / _norm(cd)
        n_hat = np.array(nr) / _norm(nr)
        if abs(c_hat @ n_hat) > 1e-6:
            raise InputError(f"{k}.normal", list(nr), "normal must be perpendicular to chord_direction")
        span = pts[-1] - pts[0]
        if _norm(span) <= 1e-9:
            raise InputError(f"{k}.stations[{len(stations) - 1}].position", list(stations[-1].position),
                             "the last station must not coincide with the first (the span has no length)")
        s_hat = span / _norm(span)
        if abs(s_hat @ c_hat) > 0.99 or abs(s_hat @ n_hat) > 0.99:
            raise InputError(f"{k}.stations", pts.tolist(),
                             "the span (first to last station) must not run along the chord or the normal")
        object.__setattr__(self, "chord_direction", cd)
        object.__setattr__(self, "normal", nr)
        object.__setattr__(self, "zero_lift_angle", _finite_number(f"{k}.zero_lift_angle", self.zero_lift_angle,
                                                                   "angle"))
        object.__setattr__(self, "twist_gain", _finite_number(f"{k}.twist_gain", self.twist_gain, "twist_gain"))

    def pitched(self, d_incidence: float, twist_gain: float | None = None) -> "LiftingSurface":
        """The surface with every station's incidence changed by ``d_incidence`` and optionally a new twist gain.

        Equal to ``dataclasses.replace`` of the stations' ``incidence`` and the surface's
        ``twist_gain`` (the same values, the same checks of the changed values), without checking
        the parts that stay as they are again (names, positions, chords, directions).

        Parameters
        ----------
        d_incidence : float [rad]
            Added to each station's incidence.
        twist_gain : float [s], optional
            The new twist gain (default: this surface's).

        Returns
        -------
        LiftingSurface

        Raises
        ------
        InputError
            A changed incidence or twist gain outside its range (the key of the station or surface).
        """
        k = self._key or f"surfaces.{self.name}"
        stations = []
        for st in self.stations:
            new = copy.copy(st)
            object.__setattr__(new, "incidence", _finite_number(f"{st._key}.incidence", st.incidence + d_incidence,
                                                               "angle"))
            stations.append(new)
        out = copy.copy(self)
        object.__setattr__(out, "stations", tuple(stations))
        if twist_gain is not None:
            object.__setattr__(out, "twist_gain", _finite_number(f"{k}.twist_gain", twist_gain, "twist_gain"))
        return out


@dataclass(frozen=True)
class Stroke:
    """The vehicle's default flapping stroke.

    The driven joints follow ``bias + amplitude * sin(2 pi frequency t)``.

    Attributes
    ----------
    joints : tuple of str
        Names of the flapping joint angles (moved in unison).
    amplitude : float [rad]
        Half the peak-to-peak stroke, >= 0.
    bias : float [rad]
        Mean stroke angle.
    frequency : float [Hz]
        Nominal flapping frequency, > 0.
    """

    joints: tuple[str, ...]
    amplitude: float
    bias: float = 0.0
    frequency: float = 1.0
    _key: str = field(default="stroke", repr=False, compare=False)

    def __post_init__(self):
        k = self._key
        joints = tuple(self.joints) if not isinstance(self.joints, str) else (self.joints,)
        if not joints:
            raise InputError(f"{k}.joints", list(joints), "name at least one joint")
        for i, j in enumerate(joints):
            _name(f"{k}.joints[{i}]", j)
        object.__setattr__(self, "joints", joints)
        a = _finite_number(f"{k}.amplitude", self.amplitude, "stroke_amplitude", sign="non-negative")
        object.__setattr__(self, "amplitude", a)
        object.__setattr__(self, "bias", _finite_number(f"{k}.bias", self.bias, "angle"))
        f = _finite_number(f"{k}.frequency", self.frequency, "frequency", sign="positive")
        object.__setattr__(self, "frequency", f)

    def angles(self, n: int = 181) -> np.ndarray:
        """(n,) ndarray [rad]: evenly spaced angles from the bottom to the top of the stroke."""
        return np.linspace(self.bias - self.amplitude, self.bias + self.amplitude, n)


@dataclass(frozen=True)
class ParasiteDrag:
    """Parasite drag of the root body (fuselage): D = ½ ρ |u|² S_f C_D,f along the relative air velocity u.

    Attributes
    ----------
    frontal_area : float [m^2]
        Reference (frontal) area S_f, >= 0.
    drag_coefficient : float [-]
        Drag coefficient C_D,f on that area, >= 0.
    point : (3,) tuple [m]
        Where the drag acts, in the root body's frame (its moment about the origin follows).
    """

    frontal_area: float
    drag_coefficient: float
    point: Vec3 = (0.0, 0.0, 0.0)
    _key: str = field(default="parasite_drag", repr=False, compare=False)

    def __post_init__(self):
        k = self._key
        object.__setattr__(self, "frontal_area", _finite_number(f"{k}.frontal_area", self.frontal_area, "parameter",
                                                                sign="non-negative"))
        object.__setattr__(self, "drag_coefficient", _finite_number(
            f"{k}.drag_coefficient", self.drag_coefficient, "parameter", sign="non-negative"))
        object.__setattr__(self, "point", _finite_vector(f"{k}.point", self.point))

    @property
    def drag_area(self) -> float:
        """float [m^2]: S_f C_D,f."""
        return self.frontal_area * self.drag_coefficient


@dataclass(frozen=True)
class Vehicle:
    """A floating-base tree of rigid bodies on revolute joints.

    Attributes
    ----------
    name : str
        Vehicle name.
    bodies : tuple of Body
        Exactly one root (no parent) listed first; every other body after its
        parent. The order of the child bodies is the order of the joint
        angles in the state.
    surfaces : tuple of LiftingSurface
        Lifting surfaces for the aerodynamics (may be empty).
    stroke : Stroke or None
        Default flapping stroke.
    description : str
        Free text.
    parasite_drag : ParasiteDrag or None
        Fuselage parasite drag (None: none modelled).
    """

    name: str
    bodies: tuple[Body, ...]
    surfaces: tuple[LiftingSurface, ...] = ()
    stroke: Stroke | None = None
    description: str = ""
    parasite_drag: ParasiteDrag | None = None

    def __post_init__(self):
        _name("vehicle.name", self.name)
        if not isinstance(self.description, str):
            raise InputError("vehicle.description", self.description, "must be a string")
        bodies = tuple(self.bodies)
        object.__setattr__(self, "bodies", bodies)
        object.__setattr__(self, "surfaces", tuple(self.surfaces))
        if not bodies:
            raise InputError("bodies", [], "a vehicle needs at least one body")
        check_size("bodies", len(bodies), "bodies", what="bodies per vehicle")
        for i, b in enumerate(bodies):
            if not isinstance(b, Body):
                raise InputError(f"bodies[{i}]", b, "must be a Body")
        names: dict[str, int] = {}
        for b in bodies:
            if b.name in names:
                raise InputError(f"bodies.{b.name}", b.name, "duplicate body name")
            names[b.name] = len(names)
        roots = [b.name for b in bodies if b.parent is None]
        if len(roots) != 1:
            raise InputError("bodies", roots, "exactly one body (the root) must have no parent")
        by_name = {b.name: b for b in bodies}
        for b in bodies:
            if b.parent is not None and b.parent not in by_name:
                raise InputError(f"bodies.{b.name}.parent", b.parent,
                                 f"parent does not exist (bodies are {sorted(by_name)})")
        for b in bodies:  # cycles: walking up from any body must reach the root
            seen = {b.name: None}
            cur = b
            while cur.parent is not None:
                cur = by_name[cur.parent]
                if cur.name in seen:
                    raise InputError(f"bodies.{b.name}.parent", b.parent,
                                     "the parent links form a cycle: " + " -> ".join([*seen, cur.name]))
                seen[cur.name] = None
        if bodies[0].parent is not None:
            raise InputError(f"bodies.{bodies[0].name}", bodies[0].name, "the root body must be listed first")
        for b in bodies[1:]:
            if names[b.parent] > names[b.name]:
                raise InputError(f"bodies.{b.name}.parent", b.parent,
                                 "a body must be listed after its parent (the list order is the joint order)")
        depth = {bodies[0].name: 0}
        for b in bodies[1:]:  # parents come first: one pass gives every depth
            depth[b.name] = depth[b.parent] + 1
            if depth[b.name] > LIMITS["tree_depth"].high:
                lim = LIMITS["tree_depth"]
                raise InputError(f"bodies.{b.name}.parent", b.parent,
                                 f"the body is {depth[b.name]} joints below the root: more than {int(lim.high)} "
                                 f"(limit 'tree_depth', docs/inputs.md); {lim.fix}")
        jnames: set[str] = set()
        for b in bodies[1:]:
            if b.joint.name in jnames:
                raise InputError(f"bodies.{b.name}.joint.name", b.joint.name, "duplicate joint name")
            jnames.add(b.joint.name)
        snames: set[str] = set()
        for s in self.surfaces:
            if not isinstance(s, LiftingSurface):
                raise InputError("surfaces", s, "must be LiftingSurface objects")
            if s.name in snames:
                raise InputError(f"surfaces.{s.name}", s.name, "duplicate surface name")
            snames.add(s.name)
            if s.body not in by_name:
                raise InputError(f"surfaces.{s.name}.body", s.body,
                                 f"body does not exist (bodies are {sorted(by_name)})")
        if self.stroke is not None:
            if not isinstance(self.stroke, Stroke):
                raise InputError("stroke", self.stroke, "must be a Stroke")
            for i, j in enumerate(self.stroke.joints):
                if j not in jnames:
                    raise InputError(f"stroke.joints[{i}]", j, f"joint does not exist (joints are {self.joint_names})")
        if self.parasite_drag is not None and not isinstance(self.parasite_drag, ParasiteDrag):
            raise InputError("parasite_drag", self.parasite_drag, "must be a ParasiteDrag")
        problem = _mass_matrix_problem(bodies)
        if problem is not None:
            raise InputError("bodies", list(self.body_names), problem)

    def same_surface_layout(self, surfaces) -> bool:
        """Whether ``surfaces`` are lifting surfaces of the same names on the same bodies, in the same order, as
        this vehicle's (their stations, chords, incidences and twist gains may differ).

        Parameters
        ----------
        surfaces : sequence of LiftingSurface

        Returns
        -------
        bool
        """
        surfaces = tuple(surfaces)
        return len(surfaces) == len(self.surfaces) and all(
            isinstance(s, LiftingSurface) and (s.name, s.body) == (o.name, o.body)
            for s, o in zip(surfaces, self.surfaces))

    def with_surfaces(self, surfaces) -> "Vehicle":
        """The vehicle with other lifting surfaces: equal to ``dataclasses.replace(vehicle, surfaces=...)``.

        Surfaces of the same names on the same bodies, in the same order (e.g. from
        :meth:`LiftingSurface.pitched`), replace the old ones without the whole-vehicle check again
        (the bodies, joints and stroke are shared, and nothing it checks can differ); any other
        change is checked in full.

        Parameters
        ----------
        surfaces : sequence of LiftingSurface

        Returns
        -------
        Vehicle

        Raises
        ------
        InputError
            As the constructor, for surfaces that change names or bodies.
        """
        surfaces = tuple(surfaces)
        if not self.same_surface_layout(surfaces):
            return dataclasses.replace(self, surfaces=surfaces)
        out = copy.copy(self)
        object.__setattr__(out, "surfaces", surfaces)
        return out

    # ------------------------------------------------------------------ views
    @property
    def root(self) -> Body:
        """Body: the root (floating-base) body."""
        return self.bodies[0]

    @property
    def body_names(self) -> tuple[str, ...]:
        """tuple of str: body names in tree order (root first)."""
        return tuple(b.name for b in self.bodies)

    @property
    def joint_names(self) -> tuple[str, ...]:
        """tuple of str: joint-angle names in state order."""
        return tuple(b.joint.name for b in self.bodies[1:])

    @property
    def n_joints(self) -> int:
        """int: number of revolute joints n (the state has 7 + n positions, 6 + n velocities)."""
        return len(self.bodies) - 1

    @property
    def total_mass(self) -> float:
        """float [kg]: sum of the body masses."""
        return float(sum(b.mass for b in self.bodies))

    @property
    def parent_indices(self) -> tuple[int, ...]:
        """tuple of int: parent index of each body (-1 for the root)."""
        idx = {b.name: i for i, b in enumerate(self.bodies)}
        return tuple(-1 if b.parent is None else idx[b.parent] for b in self.bodies)

    def body(self, name: str) -> Body:
        """Return the body called ``name``."""
        for b in self.bodies:
            if b.name == name:
                return b
        raise KeyError(f"no body named {name!r} (bodies are {list(self.body_names)})")

    def joint_index(self, name: str) -> int:
        """Index of joint angle ``name`` within θ (0-based)."""
        try:
            return self.joint_names.index(name)
        except ValueError:
            raise KeyError(f"no joint named {name!r} (joints are {list(self.joint_names)})") from None

    def surface(self, name: str) -> LiftingSurface:
        """Return the lifting surface called ``name``."""
        for s in self.surfaces:
            if s.name == name:
                return s
        raise KeyError(f"no surface named {name!r}")

    def joint_angles(self, **angles: float) -> np.ndarray:
        """(n,) ndarray [rad]: joint angle vector with the named angles set, others zero."""
        th = np.zeros(self.n_joints)
        for k, val in angles.items():
            th[self.joint_index(k)] = val
        return th


# ------------------------------------------------------------------ whole-vehicle check
#: Smallest eigenvalue allowed for the mass matrix scaled to a unit diagonal: the matrix stays
#: positive definite under any rounding of a correct algorithm (relative errors ~1e-16 per entry).
MASS_MATRIX_MIN_SCALED_EIGENVALUE = 1e-10


def _rodrigues(axis: np.ndarray, angle: float) -> np.ndarray:
    k = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    return np.eye(3) + math.sin(angle) * k + (1.0 - math.cos(angle)) * (k @ k)


def _skew(x) -> np.ndarray:
    return np.array([[0.0, -x[2], x[1]], [x[2], 0.0, -x[0]], [-x[1], x[0], 0.0]])


def mass_matrix_at(bodies: tuple[Body, ...], theta) -> np.ndarray:
    """Mass matrix of a tree at joint angles ``theta``, from the bodies alone (independent of the dynamics).

    Body-frame velocity coordinates v = [v (K_0), ω (K_0), θ̇]; M = Σ_b J_bᵀ I_b J_b with
    J_b the Jacobian of body b's (origin velocity, angular velocity) in its own frame
    and I_b its spatial inertia about its frame origin. ``bodies`` is in tree order.

    Parameters
    ----------
    bodies : tuple of Body
        Root first, every body after its parent.
    theta : (n,) array_like [rad]
        Joint angles, n = len(bodies) - 1.

    Returns
    -------
    M : (6 + n, 6 + n) ndarray [kg, kg m, kg m^2]
    """
    n = len(bodies) - 1
    index = {b.name: i for i, b in enumerate(bodies)}
    nv = V_THETA + n
    # Body b's Jacobian is zero outside the base twist and its ancestors' joint columns: each is kept as
    # (columns, 6 x len(columns) block), so the cost is the sum over bodies of (6 + depth)^2, not n nv^2.
    cols: list[np.ndarray] = []
    jac: list[np.ndarray] = []
    M = np.zeros((nv, nv))
    for i, b in enumerate(bodies):
        if b.parent is None:
            c_b = np.arange(V_THETA)
            J = np.eye(V_THETA)
        else:
            jt = b.joint
            R = rpy_matrix(jt.rpy) @ _rodrigues(jt.unit_axis, float(theta[i - 1]))
            X = np.zeros((6, 6))
            X[:3, :3] = R.T
            X[:3, 3:] = -R.T @ _skew(jt.origin)
            X[3:, 3:] = R.T
            p = index[b.parent]
            own = np.zeros((6, 1))
            own[3:, 0] = jt.unit_axis
            c_b = np.append(cols[p], V_THETA + i - 1)
            J = np.hstack([X @ jac[p], own])
        cols.append(c_b)
        jac.append(J)
        c = np.array(b.com)
        cx = _skew(c)
        inertia = np.zeros((6, 6))
        inertia[:3, :3] = b.mass * np.eye(3)
        inertia[:3, 3:] = -b.mass * cx
        inertia[3:, :3] = b.mass * cx
        inertia[3:, 3:] = np.array(b.inertia) - b.mass * cx @ cx
        M[np.ix_(c_b, c_b)] += J.T @ inertia @ J
    return M


def _test_angles(n: int) -> list[np.ndarray]:
    """Joint configurations of the whole-vehicle check: zero, and three fixed spreads of angles."""
    k = np.arange(n)
    return [np.zeros(n), 1.0 + 0.37 * k, -0.9 + 1.71 * k, np.pi * np.cos(2.3 * k + 0.4)]


@functools.lru_cache(maxsize=256)
def _mass_matrix_problem(bodies: tuple[Body, ...]) -> str | None:
    """Why the tree's mass matrix is not finite, symmetric and positive definite, or None."""
    for theta in _test_angles(len(bodies) - 1):
        with np.errstate(all="ignore"):
            M = mass_matrix_at(bodies, theta)
        where = "at zero joint angles" if not theta.any() else f"at joint angles {np.round(theta, 3).tolist()}"
        if not np.isfinite(M).all():
            return f"the mass matrix is not finite {where}"
        d = np.sqrt(np.diag(M))
        if not (d > 0).all():
            return f"the mass matrix has a zero diagonal entry {where}"
        Ms = M / d[:, None] / d[None, :]
        if np.abs(Ms - Ms.T).max() > 1e-9:
            return f"the mass matrix is not symmetric {where}"
        Ms = 0.5 * (Ms + Ms.T)
        try:  # Cholesky of Ms - eps I succeeds exactly when the smallest eigenvalue is above eps: the fast path
            np.linalg.cholesky(Ms - MASS_MATRIX_MIN_SCALED_EIGENVALUE * np.eye(len(Ms)))
            continue
        except np.linalg.LinAlgError:
            pass
        eig, vec = np.linalg.eigh(Ms)
        low = float(eig[0])
        if not low > MASS_MATRIX_MIN_SCALED_EIGENVALUE:
            names = list(BASE_STATE_NAMES[:V_THETA]) + [b.joint.name for b in bodies[1:]]
            mode = [nm for nm, x in zip(names, vec[:, 0]) if abs(x) > 0.3]
            return (f"the mass matrix is not safely positive definite {where} (smallest eigenvalue of the "
                    f"unit-diagonal matrix {low:.3g}, needs > {MASS_MATRIX_MIN_SCALED_EIGENVALUE:g}; nearly "
                    f"dependent velocities: {', '.join(mode)}): masses, inertias and lengths too far apart "
                    "in scale, or joints that move the same bodies the same way")
    return None
