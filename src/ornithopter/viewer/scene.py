"""The data the 3-D page animates: body poses in scene axes, readouts, force arrows.

Everything is computed here, in Python, from a trajectory dataset (the layout
of :meth:`ornithopter.sim.SimResult.to_xarray`, i.e. of ``trajectory.nc``) and
a vehicle; the page only interpolates between frames and draws.
"""

from __future__ import annotations

import math

import numpy as np

from ..kinematics import body_poses, tree_arrays
from ..vehicle.description import Vehicle
from ..errors import InputError
from .frames import ned_to_scene, scene_quaternion
from .shapes import vehicle_shapes

__all__: list[str] = []

#: Most frames put into one page (longer runs are thinned evenly).
DEFAULT_MAX_FRAMES = 3000

_G = 9.80665


def vehicle_from_dataset(ds, *, file: str = "<dataset>") -> Vehicle:
    """The vehicle stored in a trajectory dataset's ``vehicle_toml`` attribute.

    Raises
    ------
    InputError
        When the dataset holds no vehicle or its joints differ from the trajectory's.
    """
    from ..vehicle.io import loads_vehicle

    text = ds.attrs.get("vehicle_toml")
    if not text:
        raise InputError.rule_only("vehicle_toml", "the trajectory holds no vehicle description (attribute missing); give the vehicle",
                         file=file)
    vehicle = loads_vehicle(str(text), file=f"{file} (attribute vehicle_toml)")
    check_joints(ds, vehicle, file=file)
    return vehicle


def check_joints(ds, vehicle: Vehicle, *, file: str = "<dataset>") -> None:
    """Raise :class:`InputError` unless the vehicle's joints are the trajectory's, in order."""
    joints = [str(j) for j in ds["joint"].values]
    if joints != list(vehicle.joint_names):
        raise InputError("joint", joints,
                         f"the trajectory's joints differ from those of vehicle {vehicle.name!r} "
                         f"({list(vehicle.joint_names)})", file=file)


def _frames(n: int, max_frames: int) -> np.ndarray:
    if n <= max_frames:
        return np.arange(n)
    return np.unique(np.round(np.linspace(0, n - 1, max_frames)).astype(int))


def _round(a, digits: int) -> list:
    a = np.asarray(a, dtype=float)
    return np.where(np.isfinite(a), np.round(a, digits), 0.0).ravel().tolist()


def scene_data(ds, vehicle: Vehicle, *, title: str | None = None, forces: bool = True,
               max_frames: int = DEFAULT_MAX_FRAMES) -> dict:
    """Everything the page draws, as JSON-ready values.

    Parameters
    ----------
    ds : xarray.Dataset or TrajectoryData
        A trajectory dataset (``SimResult.to_xarray`` layout, or its
        :class:`~ornithopter.sim.dataset.TrajectoryData`).
    vehicle : Vehicle
        The vehicle flown (its joints must be the dataset's).
    title : str, optional
        Page title (default: the dataset's ``title`` attribute).
    forces : bool
        Include the per-surface force arrows when the dataset has them.
    max_frames : int
        At most this many frames (evenly thinned).

    Returns
    -------
    dict
        ``t`` (F,) [s]; ``poses`` (nb lists of F × [x, y, z, qx, qy, qz, qw],
        scene axes, three.js quaternion order); ``bodies`` (shapes, see
        :func:`~ornithopter.viewer.shapes.vehicle_shapes`); ``readout`` with
        ``altitude`` [m], ``airspeed`` [m/s], ``pitch`` [rad]; ``forces`` (or
        None) with ``names``, ``origin`` and ``vector`` (F × S × 3, scene
        axes, metres) and ``scale`` [m/N]; plus ``title``, ``vehicle``,
        ``span`` [m], ``ground`` (scene y of the reference grid).
    """
    check_joints(ds, vehicle)
    if max_frames < 2:
        raise ValueError(f"max_frames must be at least 2, got {max_frames}")
    t_all = np.asarray(ds["time"].values, dtype=float)
    if t_all.size == 0:
        raise InputError("time", [], "the trajectory has no samples", file="<dataset>")
    idx = _frames(t_all.size, max_frames)
    t = t_all[idx]
    r = np.asarray(ds["position"].values, dtype=float)[idx]
    q = np.asarray(ds["attitude_quaternion"].values, dtype=float)[idx]
    th = np.asarray(ds["joint_angle"].values, dtype=float)[idx]
    tree = tree_arrays(vehicle)
    F = t.size
    poses = np.empty((tree.nb, F, 7))
    R_all, r_all = body_poses(tree, np.concatenate([r, q, th], axis=1))
    R0 = R_all[:, 0]
    poses[:, :, :3] = ned_to_scene(r_all).transpose(1, 0, 2)
    poses[:, :, 3:] = scene_quaternion(R_all).transpose(1, 0, 2)    # one call for every frame and body
    shapes = vehicle_shapes(vehicle)
    # span: extent of everything drawn across the vehicle's y axis at zero angles
    pts = [np.zeros(3)]
    R_rel, r_rel = body_poses(tree, np.r_[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, np.zeros(tree.n)])
    for b, sh in enumerate(shapes):
        for s in sh["surfaces"]:
            pts.extend(r_rel[b] + np.asarray(s["vertices"]) @ R_rel[b].T)
        if sh["ellipsoid"]:
            c = np.asarray(sh["ellipsoid"]["center"])
            pts.append(r_rel[b] + R_rel[b] @ c + max(sh["ellipsoid"]["radii"]))
    pts = np.array(pts)
    span = float(max(np.ptp(pts[:, 1]), np.ptp(pts[:, 0]), 0.1))
    alt = np.asarray(ds["altitude"].values, dtype=float)[idx]
    airspeed = np.asarray(ds["airspeed"].values, dtype=float)[idx] if "airspeed" in ds else np.full(F, np.nan)
    pitch = np.asarray(ds["pitch"].values, dtype=float)[idx]
    out_forces = None
    if forces and "surface_force" in ds and ds.sizes.get("surface", 0) > 0:
        F0 = np.asarray(ds["surface_force"].values, dtype=float)[idx]       # (F, S, 3) in K_0
        P0 = np.asarray(ds["surface_force_point"].values, dtype=float)[idx]
        Fi = np.einsum("kij,ksj->ksi", R0, F0)
        Pi = r[:, None, :] + np.einsum("kij,ksj->ksi", R0, P0)
        weight = vehicle.total_mass * _G
        scale = 0.3 * span / weight  # an arrow of the vehicle's weight is 0.3 span long
        out_forces = {"names": [str(s) for s in ds["surface"].values], "origin": _round(ned_to_scene(Pi), 4),
                      "vector": _round(ned_to_scene(Fi) * scale, 4), "scale": scale,
                      "weight": weight}
    low = float(np.min(alt))
    return {
        "title": title or str(ds.attrs.get("title", f"ornithopter flight - {vehicle.name}")),
        "vehicle": vehicle.name,
        "t": _round(t, 6),
        "poses": [_round(poses[b], 6) for b in range(tree.nb)],
        "bodies": shapes,
        "readout": {"altitude": _round(alt, 4), "airspeed": _round(airspeed, 4), "pitch": _round(pitch, 6),
                    "has_airspeed": bool(np.all(np.isfinite(airspeed)))},
        "forces": out_forces,
        "span": span,
        # the ground (h = 0) when the flight is near it, else a reference grid a metre below the path
        "ground": 0.0 if 0.0 <= low < 3.0 else float(math.floor(low - 1.0)),
        "status": str(ds.attrs.get("status", "")),
    }
