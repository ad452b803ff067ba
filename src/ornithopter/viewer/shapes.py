"""Shapes of the bodies drawn by the 3-D view, from the vehicle description alone.

The geometry itself is the vehicle's (:mod:`ornithopter.vehicle.geometry`):

* A body carrying lifting surfaces is drawn as those surfaces, each as the
  triangle mesh of its planform (:func:`~ornithopter.vehicle.geometry.surface_mesh`;
  the dynamic passive twist is not drawn).
* Every other body is drawn as its inertia-equivalent ellipsoid, the uniform
  solid ellipsoid with its mass and inertia
  (:func:`~ornithopter.vehicle.geometry.equivalent_ellipsoid`).
* A child body's structure is drawn as a line from its parent's centre of
  mass to the joint (in the parent's frame).

All coordinates are in the body's own frame [m].
"""

from __future__ import annotations

from ..vehicle.description import LiftingSurface, Vehicle
from ..vehicle.geometry import equivalent_ellipsoid, surface_mesh
from .frames import threejs_quaternion

__all__: list[str] = []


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
