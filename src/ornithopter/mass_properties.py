"""Mass properties of a vehicle as functions of its joint angles.

For a configuration θ, the vehicle's composite mass, its centre of mass
relative to the root frame K_0 origin (for the Slow Hawk: the fuselage centre
of mass) and its inertia tensor about the vehicle centre of mass, all
expressed in K_0. Body b with mass m_b, centre of mass c_b (in K_0) and
inertia I_b about its own centre of mass (in its own frame, turned into K_0 by
R_0b) contributes, by the parallel-axis theorem,

    I = Σ_b [ R_0b I_b R_0bᵀ + m_b ( |d_b|² 𝕀 − d_b d_bᵀ ) ],   d_b = c_b − c,

with c = Σ m_b c_b / m the vehicle centre of mass.

:func:`stroke_sweep` evaluates these over the vehicle's default stroke (the
stroke joints moved together from ``bias − amplitude`` to ``bias +
amplitude``; the other joints held at zero or at given angles) and reports the
summary figures of the paper's Fig. 2: the peak-to-peak vertical travel of the
centre of mass and the relative change of the principal-axis moments.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

import numpy as np

from .kinematics import TreeArrays, relative_poses, tree_arrays
from .vehicle.description import Vehicle
from .errors import InputError

__all__ = ["MassProperties", "StrokeMassProperties", "mass_properties", "stroke_sweep"]

#: How the inertia figures are to be read (recorded in outputs).
READING = "inertia about the vehicle centre of mass, axes of the fuselage frame K_0"

_AXES = ("Ixx", "Iyy", "Izz")


@dataclass(frozen=True)
class MassProperties:
    """Mass properties of the whole vehicle at one configuration.

    Attributes
    ----------
    mass : float [kg]
        Composite (total) mass.
    com : (3,) ndarray [m]
        Vehicle centre of mass relative to the root frame origin, in K_0.
    inertia : (3, 3) ndarray [kg m^2]
        Inertia tensor about the vehicle centre of mass, in K_0 axes.
    """

    mass: float
    com: np.ndarray
    inertia: np.ndarray

    def __iter__(self):
        yield self.mass
        yield self.com
        yield self.inertia


def _body_terms(model, theta):
    t = model if isinstance(model, TreeArrays) else tree_arrays(getattr(model, "vehicle", model))
    R, r = relative_poses(t, theta)
    c = r + np.einsum("bij,bj->bi", R, t.com)
    I_b = np.einsum("bij,bjk,blk->bil", R, t.inertia, R)
    return t.mass, c, I_b


def mass_properties(model, theta, *, about: str = "com") -> MassProperties:
    """Composite mass, centre of mass and inertia tensor at joint angles ``theta``.

    Parameters
    ----------
    model : Vehicle, TreeArrays or Model
    theta : (n,) array_like [rad]
        Joint angles in state order.
    about : {"com", "origin"}
        Reference point of the inertia tensor: the vehicle centre of mass
        (default) or the root frame origin (the fuselage centre of mass for
        the Slow Hawk).

    Returns
    -------
    MassProperties
        ``mass`` [kg], ``com`` (3,) [m] in K_0, ``inertia`` (3, 3) [kg m^2] in K_0 axes.
    """
    if about not in ("com", "origin"):
        raise ValueError(f"about must be 'com' or 'origin', got {about!r}")
    m, c, I_b = _body_terms(model, theta)
    M = float(m.sum())
    cg = (m[:, None] * c).sum(axis=0) / M
    ref = cg if about == "com" else np.zeros(3)
    d = c - ref
    d2 = np.einsum("bi,bi->b", d, d)
    I = I_b.sum(axis=0) + np.einsum("b,bij->ij", m, d2[:, None, None] * np.eye(3) - d[:, :, None] * d[:, None, :])
    I = 0.5 * (I + I.T)
    return MassProperties(M, cg, I)


@dataclass(frozen=True)
class StrokeMassProperties:
    """Mass properties over a sweep of the stroke angle.

    Attributes
    ----------
    vehicle_name : str
    stroke_joints : tuple of str
        Joints moved together by the stroke angle.
    amplitude, bias : float [rad]
        The stroke swept: ``bias ± amplitude``.
    angle : (N,) ndarray [rad]
        Stroke angle (value of every stroke joint).
    theta : (N, n) ndarray [rad]
        Full joint-angle vectors.
    total_mass : float [kg]
    com : (N, 3) ndarray [m]
        Vehicle centre of mass relative to the root frame origin, in K_0.
    inertia : (N, 3, 3) ndarray [kg m^2]
        Inertia about the vehicle centre of mass (or about the root origin if
        ``about == "origin"``), in K_0 axes.
    about : str
        ``"com"`` or ``"origin"``.
    """

    vehicle_name: str
    stroke_joints: tuple[str, ...]
    amplitude: float
    bias: float
    angle: np.ndarray
    theta: np.ndarray
    total_mass: float
    com: np.ndarray
    inertia: np.ndarray
    about: str = "com"

    @property
    def moments(self) -> np.ndarray:
        """(N, 3) ndarray [kg m^2]: diagonal entries Ixx, Iyy, Izz along the sweep."""
        return np.einsum("nii->ni", self.inertia).copy()

    @property
    def cg_shift_m(self) -> float:
        """float [m]: peak-to-peak travel of the centre of mass along z_0 over the sweep."""
        z = self.com[:, 2]
        return float(z.max() - z.min())

    @property
    def cg_shift_x_m(self) -> float:
        """float [m]: peak-to-peak travel of the centre of mass along x_0 over the sweep."""
        x = self.com[:, 0]
        return float(x.max() - x.min())

    @property
    def moi_change_percent(self) -> dict[str, float]:
        """dict: ``{"Ixx", "Iyy", "Izz"} -> (max - min) / min * 100`` over the sweep."""
        mo = self.moments
        return {k: float((mo[:, i].max() - mo[:, i].min()) / mo[:, i].min() * 100.0) for i, k in enumerate(_AXES)}

    @property
    def reading(self) -> str:
        """str: what the inertia figures are about."""
        if self.about == "com":
            return READING
        return "inertia about the root frame origin (fuselage centre of mass), axes of K_0"

    def summary(self) -> dict:
        """Summary figures as a JSON-ready dict."""
        return {
            "vehicle": self.vehicle_name,
            "total_mass_kg": self.total_mass,
            "cg_shift_m": self.cg_shift_m,
            "cg_shift_x_m": self.cg_shift_x_m,
            "moi_change_percent": self.moi_change_percent,
            "moi_range_kg_m2": {
                k: [float(self.moments[:, i].min()), float(self.moments[:, i].max())] for i, k in enumerate(_AXES)
            },
            "stroke": {
                "joints": list(self.stroke_joints),
                "amplitude_rad": self.amplitude,
                "bias_rad": self.bias,
                "min_angle_rad": float(self.angle.min()),
                "max_angle_rad": float(self.angle.max()),
                "points": int(self.angle.size),
            },
            "reading": self.reading,
        }

    def to_pandas(self):
        """The sweep as a :class:`pandas.DataFrame` (one row per stroke angle, SI units)."""
        import pandas as pd

        mo = self.moments
        I = self.inertia
        return pd.DataFrame({
            "stroke_angle_rad": self.angle,
            "stroke_angle_deg": np.degrees(self.angle),
            "cg_x_m": self.com[:, 0],
            "cg_y_m": self.com[:, 1],
            "cg_z_m": self.com[:, 2],
            "Ixx_kg_m2": mo[:, 0],
            "Iyy_kg_m2": mo[:, 1],
            "Izz_kg_m2": mo[:, 2],
            "Ixy_kg_m2": I[:, 0, 1],
            "Ixz_kg_m2": I[:, 0, 2],
            "Iyz_kg_m2": I[:, 1, 2],
        })


def stroke_sweep(vehicle: Vehicle, *, points: int = 181, amplitude: float | None = None,
                 bias: float | None = None, joints=None,
                 other_angles: Mapping[str, float] | None = None, about: str = "com") -> StrokeMassProperties:
    """Mass properties over the vehicle's stroke.

    Parameters
    ----------
    vehicle : Vehicle
    points : int
        Number of evenly spaced stroke angles from ``bias - amplitude`` to
        ``bias + amplitude`` (>= 2).
    amplitude, bias : float, optional [rad]
        Override the vehicle's stroke amplitude and mean angle.
    joints : sequence of str, optional
        Joints moved by the stroke angle (default: ``vehicle.stroke.joints``).
    other_angles : mapping of str to float, optional [rad]
        Angles of the other joints (default 0).
    about : {"com", "origin"}
        Reference point of the inertia tensor (see :func:`mass_properties`).

    Returns
    -------
    StrokeMassProperties

    Raises
    ------
    InputError
        If the vehicle has no stroke and none is given, if a joint name is
        unknown, or ``points`` < 2.
    """
    stroke = vehicle.stroke
    if joints is None:
        if stroke is None:
            raise InputError.rule_only("stroke", "the vehicle has no [stroke] table; give the stroke joints explicitly")
        joints = stroke.joints
    joints = tuple(joints)
    if amplitude is None:
        amplitude = stroke.amplitude if stroke is not None else None
    if bias is None:
        bias = stroke.bias if stroke is not None else 0.0
    if amplitude is None:
        raise InputError.rule_only("stroke.amplitude", "no stroke amplitude given")
    if isinstance(points, bool) or not isinstance(points, (int, np.integer)) or points < 2:
        raise InputError("points", points, "the sweep needs an integer number of points >= 2")
    base = np.zeros(vehicle.n_joints)
    for name, val in (other_angles or {}).items():
        if name not in vehicle.joint_names:
            raise InputError(f"other_angles.{name}", val, f"joint does not exist (joints are {vehicle.joint_names})")
        base[vehicle.joint_index(name)] = float(val)
    idx = []
    for i, name in enumerate(joints):
        if name not in vehicle.joint_names:
            raise InputError(f"stroke.joints[{i}]", name, f"joint does not exist (joints are {vehicle.joint_names})")
        idx.append(vehicle.joint_index(name))
    angle = np.linspace(bias - amplitude, bias + amplitude, int(points))
    theta = np.tile(base, (angle.size, 1))
    theta[:, idx] = angle[:, None]
    com = np.empty((angle.size, 3))
    inertia = np.empty((angle.size, 3, 3))
    total = 0.0
    for k, th in enumerate(theta):
        mp = mass_properties(vehicle, th, about=about)
        total, com[k], inertia[k] = mp.mass, mp.com, mp.inertia
    return StrokeMassProperties(vehicle.name, joints, float(amplitude), float(bias), angle, theta, total, com,
                                inertia, about)
