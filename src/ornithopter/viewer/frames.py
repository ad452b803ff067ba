"""Frame conversion from the flight-dynamics axes (NED, FRD bodies) to the renderer's axes.

The 3-D view is drawn by three.js, whose world is right-handed with **y up**.
The view's world axes ("scene axes", K_S) are

======  ===========================  ===================
scene   meaning                      in K_I (NED)
======  ===========================  ===================
x_S     north                        +x_I
y_S     up                           −z_I
z_S     east                         +y_I
======  ===========================  ===================

so a point r_I of the inertial frame is drawn at ``r_S = C r_I`` with the
proper rotation

    C = [[1, 0, 0],
         [0, 0, −1],
         [0, 1, 0]]          (det C = +1: handedness is kept, nothing is mirrored)

Every body is drawn in its **own** axes (x forward, y right, z down for the
fuselage): its meshes' vertices are body-frame coordinates, and its pose in the
scene is the rotation ``C R_Ib`` (body to scene) and the position
``C r_Ib``. three.js quaternions are written scalar **last**
(``[x, y, z, w]``), ours scalar first.
"""

from __future__ import annotations

import numpy as np

from ..rotations import matrix_to_quat

__all__ = ["ned_to_scene", "threejs_quaternion"]

#: (3, 3) ndarray: rotation taking K_I (NED) components to scene components (x north, y up, z east).
NED_TO_SCENE = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
NED_TO_SCENE.setflags(write=False)


def ned_to_scene(r_i) -> np.ndarray:
    """Scene coordinates of inertial (NED) points or vectors.

    Parameters
    ----------
    r_i : (..., 3) array_like [m]
        Components in K_I (north, east, down).

    Returns
    -------
    r_s : (..., 3) ndarray [m]
        Components in the scene axes (north, up, east).

    Examples
    --------
    >>> ned_to_scene([0.0, 0.0, 1.0])          # one metre down is one metre below (scene y is up)
    array([ 0., -1.,  0.])
    >>> ned_to_scene([[2.0, 3.0, 0.0]])        # north stays x, east becomes z
    array([[2., 0., 3.]])
    """
    r = np.asarray(r_i, dtype=float)
    if r.shape[-1:] != (3,):
        raise ValueError(f"expected (..., 3) components, got shape {r.shape}")
    return r @ NED_TO_SCENE.T


def rotation_to_scene(R_ib) -> np.ndarray:
    """Body-to-scene rotations ``C R_Ib`` of body-to-inertial rotations.

    Parameters
    ----------
    R_ib : (..., 3, 3) array_like
        Rotations taking body-frame components to K_I.

    Returns
    -------
    R_sb : (..., 3, 3) ndarray
        Rotations taking body-frame components to scene components.
    """
    R = np.asarray(R_ib, dtype=float)
    if R.shape[-2:] != (3, 3):
        raise ValueError(f"expected (..., 3, 3) rotations, got shape {R.shape}")
    return NED_TO_SCENE @ R


def threejs_quaternion(R) -> np.ndarray:
    """three.js quaternion(s) ``[x, y, z, w]`` (scalar last) of rotation matrices.

    Parameters
    ----------
    R : (3, 3) or (..., 3, 3) array_like
        Proper rotation matrices (in whatever pair of frames three.js uses them for).

    Returns
    -------
    q : (4,) or (..., 4) ndarray
        Unit quaternions, scalar last, w >= 0.
    """
    q = matrix_to_quat(R)  # scalar first, q0 >= 0
    return q[..., [1, 2, 3, 0]]


def scene_quaternion(R_ib) -> np.ndarray:
    """three.js quaternions of the body-to-scene rotations of body-to-inertial rotations.

    Parameters
    ----------
    R_ib : (..., 3, 3) array_like
        Body-to-inertial (NED) rotations.

    Returns
    -------
    q : (..., 4) ndarray
        ``[x, y, z, w]`` of ``C R_Ib`` (scalar last).
    """
    R = rotation_to_scene(R_ib)
    flat = R.reshape(-1, 3, 3)
    out = threejs_quaternion(flat)
    return out.reshape(R.shape[:-2] + (4,))
