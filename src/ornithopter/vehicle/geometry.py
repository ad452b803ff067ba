"""Geometry of a vehicle's bodies from its description alone: the inertia-equivalent ellipsoid and the
planform of a lifting surface.

* The **equivalent ellipsoid** of a body is the uniform solid ellipsoid with
  its mass and inertia: with principal moments I₁, I₂, I₃ about the centre of
  mass, the semi-axes are aₖ = √(5 (I₁ + I₂ + I₃ − 2 Iₖ) / (2 m)), along the
  principal axes, centred at the centre of mass. A degenerate axis (a flat or
  slender body) is given 2 % of the longest one.
* The **planform** of a lifting surface: for every station the leading edge
  sits a quarter chord ahead of the quarter-chord point and the trailing edge
  three quarters behind, along the chord direction turned by the station's
  incidence (leading edge toward the normal); the surface is the ruled sheet
  between consecutive stations. The dynamic passive twist is not included.

All coordinates are in the body's own frame [m]. The 3-D view draws these
shapes (:mod:`ornithopter.viewer.shapes`); the MJCF and URDF exports write them
as visual geometry (:mod:`ornithopter.vehicle.exchange`).

Examples
--------
>>> import numpy as np
>>> from ornithopter.vehicle import slow_hawk
>>> from ornithopter.vehicle.geometry import equivalent_ellipsoid, surface_mesh
>>> radii, axes = equivalent_ellipsoid(2.0, np.diag([0.02, 0.05, 0.05]))
>>> radii.round(4).tolist()                      # the long axis along x
[0.3162, 0.1581, 0.1581]
>>> wing = slow_hawk().surfaces[0]
>>> vertices, faces = surface_mesh(wing)
>>> vertices.shape == (2 * len(wing.stations), 3), faces.shape == (2 * (len(wing.stations) - 1), 3)
(True, True)
"""

from __future__ import annotations

import numpy as np

from .description import LiftingSurface

__all__: list[str] = []

_MIN_AXIS_FRACTION = 0.02


def equivalent_ellipsoid(mass: float, inertia) -> tuple[np.ndarray, np.ndarray]:
    """The uniform solid ellipsoid with a body's mass and inertia.

    Parameters
    ----------
    mass : float [kg]
    inertia : (3, 3) array_like [kg m^2]
        Inertia tensor about the centre of mass, in the body frame.

    Returns
    -------
    radii : (3,) ndarray [m]
        Semi-axes, along the columns of ``axes``.
    axes : (3, 3) ndarray
        Proper rotation (det +1) whose columns are the principal axes in the body frame.
    """
    J = np.asarray(inertia, dtype=float)
    w, V = np.linalg.eigh(0.5 * (J + J.T))
    if np.linalg.det(V) < 0:
        V[:, 2] = -V[:, 2]
    sq = 5.0 * (w.sum() - 2.0 * w) / (2.0 * float(mass))
    radii = np.sqrt(np.clip(sq, 0.0, None))
    radii = np.maximum(radii, _MIN_AXIS_FRACTION * radii.max())
    return radii, V


def _unit(a) -> np.ndarray:
    a = np.asarray(a, dtype=float)
    return a / np.linalg.norm(a)


def surface_outline(surface: LiftingSurface) -> tuple[np.ndarray, np.ndarray]:
    """Leading- and trailing-edge points of every station of a surface.

    Parameters
    ----------
    surface : LiftingSurface

    Returns
    -------
    leading, trailing : (n_stations, 3) ndarray [m]
        In the frame of the surface's body.
    """
    c_hat = _unit(surface.chord_direction)
    n_hat = _unit(surface.normal)
    le, te = [], []
    for st in surface.stations:
        i = st.incidence
        c = np.cos(i) * c_hat - np.sin(i) * n_hat  # leading edge up (toward the normal) for i > 0
        q = np.asarray(st.position, dtype=float)
        le.append(q - 0.25 * st.chord * c)
        te.append(q + 0.75 * st.chord * c)
    return np.array(le), np.array(te)


def surface_mesh(surface: LiftingSurface) -> tuple[np.ndarray, np.ndarray]:
    """Triangle mesh of a surface's planform.

    Parameters
    ----------
    surface : LiftingSurface

    Returns
    -------
    vertices : (2 n_stations, 3) ndarray [m]
        Leading-edge points then trailing-edge points, body frame.
    faces : (2 (n_stations − 1), 3) int ndarray
        Vertex indices of the triangles, two per panel between stations.
    """
    le, te = surface_outline(surface)
    n = le.shape[0]
    faces = []
    for k in range(n - 1):
        a, b, c, d = k, k + 1, n + k + 1, n + k
        faces += [(a, b, c), (a, c, d)]
    return np.vstack([le, te]), np.array(faces, dtype=np.int64)
