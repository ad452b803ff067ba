"""Fuselage parasite drag: a body in the relative flow, fused with the strips' force kernel.

The vehicle file's ``[parasite_drag]`` (:class:`~ornithopter.vehicle.ParasiteDrag`)
gives a frontal area S_f, a drag coefficient C_D,f and a point r_p of the root body
(fuselage). With u the air velocity relative to that point in K_0,

    u = R_0Iᵀ w_I − (v_0 + ω_0 × r_p),      F = ½ ρ S_f C_D,f |u| u,

the force acts along the relative air velocity (it opposes the body's motion
through the air) and its moment about the K_0 origin is r_p × F; both enter the
root rows of the generalized force. The fuselage sees the scenario's constant
wind (not the gust and turbulence field, which is sampled at the strips).

Reference: S. F. Hoerner, *Fluid-Dynamic Drag* (1965), ch. 3 and 6 (streamlined
bodies of fineness ratio 3–6: C_D ≈ 0.05–0.1 on the frontal area at Re ~ 1e5;
blunt bodies up to ≈ 1).

The strip models (:class:`~ornithopter.aero.AeroModel`) add it when their vehicle
has a ``parasite_drag``: in :meth:`generalized_force`, :meth:`evaluate` and the
compiled kernel (:func:`with_parasite_drag`, which calls the strips' kernel and
then :func:`parasite_drag_force`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..dynamics.recursive import quat_rotation
from ..layout import V_P, V_U
from ._kernel import aero_force, aero_force_field, force_kernel

__all__: list[str] = []

#: Packed parameters of :func:`parasite_drag_force`: ½ ρ S_f C_D,f [kg/m], the point r_p (3) [m] in K_0,
#: the constant wind w_I (3) [m/s]; ``N_PARASITE`` floats.
PD_HALF_RHO_CDA, PD_POINT, PD_WIND, N_PARASITE = 0, 1, 4, 7


def parasite_params(drag, density: float, wind_i) -> np.ndarray:
    """Packed parameters (N_PARASITE,) of :func:`parasite_drag_force` for a :class:`ParasiteDrag`."""
    out = np.zeros(N_PARASITE)
    out[PD_HALF_RHO_CDA] = 0.5 * float(density) * drag.frontal_area * drag.drag_coefficient
    out[PD_POINT:PD_POINT + 3] = drag.point
    out[PD_WIND:PD_WIND + 3] = np.ravel(np.asarray(wind_i, dtype=float))[:3]
    return out


@njit(cache=True, error_model="numpy")
def parasite_drag_force(p, v, pd, Q):
    """Add the fuselage parasite drag to the root rows of ``Q`` and return the force.

    Parameters
    ----------
    p : (7 + n,) ndarray
    v : (6 + n,) ndarray
    pd : (N_PARASITE,) ndarray
        :func:`parasite_params`.
    Q : (6 + n,) ndarray
        Added to: force (K_0) in ``Q[0:3]`` [N], its moment about the K_0 origin in ``Q[3:6]`` [N m].

    Returns
    -------
    (3,) ndarray [N]
        The force in K_0.
    """
    I00, I01, I02, I10, I11, I12, I20, I21, I22 = quat_rotation(p)
    wx, wy, wz = pd[PD_WIND], pd[PD_WIND + 1], pd[PD_WIND + 2]
    rx, ry, rz = pd[PD_POINT], pd[PD_POINT + 1], pd[PD_POINT + 2]
    ox, oy, oz = v[V_P], v[V_P + 1], v[V_P + 2]
    ux = I00 * wx + I10 * wy + I20 * wz - (v[V_U] + oy * rz - oz * ry)
    uy = I01 * wx + I11 * wy + I21 * wz - (v[V_U + 1] + oz * rx - ox * rz)
    uz = I02 * wx + I12 * wy + I22 * wz - (v[V_U + 2] + ox * ry - oy * rx)
    k = pd[PD_HALF_RHO_CDA] * math.sqrt(ux * ux + uy * uy + uz * uz)
    F = np.empty(3)
    F[0] = k * ux
    F[1] = k * uy
    F[2] = k * uz
    Q[V_U] += F[0]
    Q[V_U + 1] += F[1]
    Q[V_U + 2] += F[2]
    Q[V_P] += ry * F[2] - rz * F[1]
    Q[V_P + 1] += rz * F[0] - rx * F[2]
    Q[V_P + 2] += rx * F[1] - ry * F[0]
    return F


@njit(cache=True, error_model="numpy")  # compiled by force_kernel when handed out
def aero_force_parasite(t, p, v, x, data, W, Q, xdot):
    """Force kernel: the strips (:func:`~ornithopter.aero._kernel.aero_force`) plus the parasite drag.

    ``data`` = ``[n, strips' data (n), parasite parameters (N_PARASITE)]``.
    """
    n = int(data[0])
    aero_force(t, p, v, x, data[1:1 + n], W, Q, xdot)
    parasite_drag_force(p, v, data[1 + n:1 + n + N_PARASITE], Q)


@njit(cache=True, error_model="numpy")  # compiled by force_kernel when handed out
def aero_force_field_parasite(t, p, v, x, data, W, Q, xdot):
    """:func:`aero_force_parasite` with the strips in a frozen wind field (:func:`~ornithopter.aero._kernel.aero_force_field`)."""
    n = int(data[0])
    aero_force_field(t, p, v, x, data[1:1 + n], W, Q, xdot)
    parasite_drag_force(p, v, data[1 + n:1 + n + N_PARASITE], Q)


def with_parasite_drag(kernel, data: np.ndarray, pd: np.ndarray):
    """The compiled kernel and packed data of the strips' ``kernel`` (``aero_force`` or ``aero_force_field``) plus drag."""
    fused = aero_force_parasite if kernel is aero_force else aero_force_field_parasite
    return force_kernel(fused), np.ascontiguousarray(np.concatenate([[float(data.size)], data, pd]))
