"""Shapes of the bodies drawn by the 3-D view, from the vehicle description alone.

* A body carrying lifting surfaces is drawn as those surfaces: for every
  station the leading edge sits a quarter chord ahead of the quarter-chord
  point and the trailing edge three quarters behind, along the chord direction
  turned by the station's incidence (leading edge toward the normal); the
  planform is the ruled sheet between consecutive stations. The dynamic
  passive twist is not drawn.
* Every other body is drawn as the **uniform solid ellipsoid with its mass and
  inertia** (its equivalent ellipsoid): with principal moments I₁, I₂, I₃
  about the centre of mass, the semi-axes are
  aₖ = √(5 (I₁ + I₂ + I₃ − 2 Iₖ) / (2 m)), along the principal axes, centred
  at the centre of mass. A degenerate axis (a flat or slender body) is drawn
  at 2 % of the longest one.
* A child body's structure is drawn as a line from its parent's centre of
  mass to the joint (in the parent's frame).

All coordinates are in the body's own frame [m].
"""

from __future__ import annotations

import numpy as np

from ..vehicle.description import LiftingSurface, Vehicle

__all__ = ["equivalent_ellipsoid", "surface_outline", "surface_mesh", "vehicle_shapes"]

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


def vehicle_shapes(vehicle: Vehicle) -> list[dict]:
    """What to draw for every body, in the body's own frame (JSON-ready lists).

    Returns
    -------
    list of dict, one per body in tree order, with keys ``name``, ``parent``
    (index or -1), ``surfaces`` (list of ``{name, vertices, faces}``),
    ``ellipsoid`` (``{center, radii, quaternion}`` with a three.js
    quaternion ``[x, y, z, w]`` of the principal axes, or None when the body
    carries surfaces) and ``link`` (two points in the parent's frame, or None).
    """
    from .frames import threejs_quaternion

    by_body: dict[str, list[LiftingSurface]] = {}
    for s in vehicle.surfaces:
        by_body.setdefault(s.body, []).append(s)
    parents = vehicle.parent_indices
    out = []
    for b, body in enumerate(vehicle.bodies):
        surfs = []
        for s in by_body.get(body.name, []):
            verts, faces = surface_mesh(s)
            surfs.append({"name": s.name, "vertices": verts.round(6).tolist(), "faces": faces.tolist()})
        ell = None
        if not surfs:
            radii, axes = equivalent_ellipsoid(body.mass, body.inertia)
            ell = {"center": list(body.com), "radii": radii.round(6).tolist(),
                   "quaternion": threejs_quaternion(axes).round(8).tolist()}
        link = None
        if body.parent is not None:
            parent = vehicle.bodies[parents[b]]
            link = [list(parent.com), list(body.joint.origin)]
        out.append({"name": body.name, "parent": int(parents[b]), "surfaces": surfs, "ellipsoid": ell,
                    "link": link})
    return out
