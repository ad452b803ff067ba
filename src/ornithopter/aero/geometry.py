"""Blade-element strips cut from a vehicle's lifting surfaces.

Each :class:`~ornithopter.vehicle.LiftingSurface` is a ruled sheet through its
stations' quarter-chord points. Its span (the polyline through the stations)
is divided into strips, apportioned to the segments between consecutive
stations by length (at least one per segment) and of equal length within a
segment, so that the midpoint rule is exact for the linearly tapered chord of
each segment. A strip carries, in the frame of the surface's body:

* ``point``: the quarter-chord point at mid strip [m];
* ``chord`` [m] and ``width`` [m] (the strip's extent perpendicular to the
  chord: its area is ``chord * width``);
* orthonormal unit vectors ``e_c`` (chordwise, leading edge to trailing edge),
  ``e_s`` (spanwise, root to tip, perpendicular to the chord) and ``e_n``
  (normal, lift-positive side), with the local incidence applied: a positive
  incidence turns the section about ``e_s`` leading edge up (toward the
  normal), ``e_c = cos i e_c0 − sin i e_n0``, ``e_n = cos i e_n0 + sin i e_c0``;
* ``span_fraction`` s/b: distance of the strip centre from the root station
  along the span over the surface span, used by the passive twist
  ``Δi = twist_gain · (s/b) · θ̇`` (the rate of the joint of the surface's
  body; zero for a surface on the root body).

Surfaces are grouped as ``"wing"`` (its body is moved by one of the stroke
joints, directly or through an ancestor) or ``"tail"`` (all others), for the
per-group trim scale factors. The aspect ratio of a surface is b²/S, or 2b²/S
(that of the whole wing) when another surface is its mirror image across the
fuselage x–z plane at zero joint angles.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, Mapping, Optional

import numpy as np

from ..kinematics import relative_poses
from ..vehicle.description import Vehicle
from ..errors import InputError

__all__: list[str] = []

#: Default number of strips per lifting surface.
DEFAULT_STRIPS = 20


@dataclass(frozen=True, eq=False)
class StripGeometry:
    """The strips of every lifting surface of a vehicle (read-only arrays).

    Attributes
    ----------
    n : int
        Number of strips ``ns``.
    body : (ns,) int ndarray
        Index of the body carrying each strip (0 = root).
    surface : (ns,) int ndarray
        Index of each strip's surface in ``surface_names``.
    point : (ns, 3) ndarray [m]
        Quarter-chord point at mid strip, body frame.
    e_c, e_s, e_n : (ns, 3) ndarray [-]
        Chordwise, spanwise and normal unit vectors, body frame, incidence applied.
    chord, width : (ns,) ndarray [m]
    span_fraction : (ns,) ndarray [-]
        s/b of the strip centre.
    twist_coefficient : (ns,) ndarray [s]
        ``twist_gain * span_fraction``: section pitch change per unit joint rate.
    twist_index : (ns,) int ndarray
        Index in ``v`` of the rate driving the twist (``6 + joint``), or -1.
    surface_names : tuple of str
    surface_groups : tuple of str
        ``"wing"`` or ``"tail"`` per surface.
    aspect_ratio, area, span : (n_surfaces,) ndarray [-, m^2, m]
    slices : tuple of slice
        The strips of each surface.

    Notes
    -----
    Strips cut by :func:`strip_geometry` also keep what :meth:`with_vehicle`
    needs to follow incidence and twist-gain changes without cutting them again.
    """

    n: int
    body: np.ndarray
    surface: np.ndarray
    point: np.ndarray
    e_c: np.ndarray
    e_s: np.ndarray
    e_n: np.ndarray
    chord: np.ndarray
    width: np.ndarray
    span_fraction: np.ndarray
    twist_coefficient: np.ndarray
    twist_index: np.ndarray
    surface_names: tuple
    surface_groups: tuple
    aspect_ratio: np.ndarray
    area: np.ndarray
    span: np.ndarray
    slices: tuple
    _layout: Any = field(default=None, repr=False)

    @property
    def point_34(self) -> np.ndarray:
        """(ns, 3) ndarray [m]: three-quarter-chord points (at zero twist), body frame."""
        return self.point + 0.5 * self.chord[:, None] * self.e_c

    @property
    def strip_area(self) -> np.ndarray:
        """(ns,) ndarray [m^2]: chord × width."""
        return self.chord * self.width

    def surface_strips(self, name: str) -> slice:
        """The slice of the strips of surface ``name``."""
        return self.slices[self.surface_names.index(name)]

    def packed(self) -> tuple[np.ndarray, np.ndarray]:
        """Strip data packed for the compiled kernel.

        Returns
        -------
        strip_f : (ns, 15) ndarray
            ``[point(3), e_c(3), e_s(3), e_n(3), chord, width, twist_coefficient]`` (the kernel's
            column names ``S_POINT`` ... ``S_TWIST``, :mod:`ornithopter.aero._kernel`).
        strip_i : (ns, 2) int64 ndarray
            ``[body, twist_index]`` (``S_BODY``, ``S_RATE``).
        """
        f = np.column_stack([self.point, self.e_c, self.e_s, self.e_n, self.chord, self.width,
                             self.twist_coefficient])
        i = np.column_stack([self.body, self.twist_index]).astype(np.int64)
        return np.ascontiguousarray(f, dtype=float), np.ascontiguousarray(i)

    def with_vehicle(self, vehicle: Vehicle) -> "StripGeometry":
        """The strips of ``vehicle``, reusing these where its surfaces are cut the same way.

        Parameters
        ----------
        vehicle : Vehicle
            A vehicle whose surfaces may differ from the ones these strips were
            cut from.

        Returns
        -------
        StripGeometry
            ``self`` when the surfaces give the same strips (only masses,
            inertias or other non-surface fields changed). When only station
            incidences and twist gains changed, a copy sharing every array but
            ``e_c``, ``e_n`` and ``twist_coefficient``, which are recomputed
            from the kept un-pitched strip frames. Otherwise (any change of a
            station's position or chord, a surface's body, directions, the
            surfaces themselves, the joints or the stroke joints)
            :func:`strip_geometry` of ``vehicle`` with the options these strips
            were cut with. Equal to ``strip_geometry(vehicle, ...)`` in every
            case, to the last bit.

        Raises
        ------
        ValueError
            When these strips were not cut by :func:`strip_geometry` (they keep no layout).
        """
        lay = self._layout
        if lay is None:
            raise ValueError("these strips were not cut by strip_geometry: build strip_geometry(vehicle) instead")
        if _layout_key(vehicle) != lay.key:
            return strip_geometry(vehicle, lay.n_strips, strips_per_surface=lay.strips_per_surface,
                                  groups=lay.groups, aspect_ratios=lay.aspect_ratios)
        pitch = _pitch_inputs(vehicle)
        if pitch == lay.pitch:
            return self
        e_c, e_n, twist = _pitched(lay, *pitch, self.span_fraction, self.surface)
        return dataclasses.replace(self, e_c=e_c, e_n=e_n, twist_coefficient=twist,
                                   _layout=dataclasses.replace(lay, pitch=pitch))


@dataclass(frozen=True, eq=False)
class _Layout:
    """What strips need to follow incidence and twist changes: see :meth:`StripGeometry.with_vehicle`."""

    key: tuple
    pitch: tuple
    n_strips: int
    strips_per_surface: dict
    groups: dict
    aspect_ratios: dict
    e_c0: np.ndarray
    e_n0: np.ndarray
    station: np.ndarray
    fraction: np.ndarray


def _layout_key(vehicle: Vehicle) -> tuple:
    """Everything of a vehicle the strips depend on except station incidences and twist gains."""
    surfaces = tuple((s.name, s.body, s.chord_direction, s.normal,
                      tuple((st.position, st.chord) for st in s.stations)) for s in vehicle.surfaces)
    bodies = tuple((b.name, b.parent, b.joint) for b in vehicle.bodies)
    stroke = None if vehicle.stroke is None else tuple(vehicle.stroke.joints)
    return surfaces, bodies, stroke


def _pitch_inputs(vehicle: Vehicle) -> tuple:
    """(station incidences of all surfaces in order, twist gain of each surface)."""
    return (tuple(float(st.incidence) for s in vehicle.surfaces for st in s.stations),
            tuple(float(s.twist_gain) for s in vehicle.surfaces))


def _pitched(lay: _Layout, incidences: tuple, gains: tuple, span_fraction, surface):
    """(e_c, e_n, twist_coefficient) of the strips for station incidences and surface twist gains.

    The incidence of a strip is interpolated linearly between the stations of
    its segment at the strip centre; the un-pitched frames are turned by it.
    """
    incs = np.array(incidences, dtype=float)
    k = lay.station
    inc = incs[k] + lay.fraction * (incs[k + 1] - incs[k]) if len(k) else np.zeros(0)
    ci, sn = np.cos(inc)[:, None], np.sin(inc)[:, None]
    e_c = ci * lay.e_c0 - sn * lay.e_n0
    e_n = ci * lay.e_n0 + sn * lay.e_c0
    twist = np.array(gains, dtype=float)[surface] * span_fraction if len(k) else np.zeros(0)
    for a in (e_c, e_n, twist):
        a.setflags(write=False)
    return e_c, e_n, twist


def _unit(v):
    return v / np.linalg.norm(v)


def _wing_bodies(vehicle: Vehicle) -> set[int]:
    """Bodies moved by a stroke joint (directly or through an ancestor)."""
    if vehicle.stroke is None:
        return set()
    stroke = set(vehicle.stroke.joints)
    parents = vehicle.parent_indices
    out = set()
    for b, body in enumerate(vehicle.bodies):
        cur = b
        while cur > 0:
            if vehicle.bodies[cur].joint.name in stroke:
                out.add(b)
                break
            cur = parents[cur]
    return out


def strip_geometry(vehicle: Vehicle, n_strips: int = DEFAULT_STRIPS, *,
                   strips_per_surface: Optional[Mapping[str, int]] = None,
                   groups: Optional[Mapping[str, str]] = None,
                   aspect_ratios: Optional[Mapping[str, float]] = None) -> StripGeometry:
    """Cut the vehicle's lifting surfaces into strips.

    Parameters
    ----------
    vehicle : Vehicle
    n_strips : int
        Strips per surface (default 20), at least the number of station segments.
    strips_per_surface : mapping of surface name to int, optional
        Per-surface override of ``n_strips``.
    groups : mapping of surface name to {"wing", "tail"}, optional
        Override of the automatic wing/tail grouping.
    aspect_ratios : mapping of surface name to float, optional
        Override of the automatic aspect ratio.

    Returns
    -------
    StripGeometry
    """
    strips_per_surface = dict(strips_per_surface or {})
    groups = dict(groups or {})
    aspect_ratios = dict(aspect_ratios or {})
    names = [s.name for s in vehicle.surfaces]
    for key, mapping in (("strips_per_surface", strips_per_surface), ("groups", groups),
                         ("aspect_ratios", aspect_ratios)):
        for k in mapping:
            if k not in names:
                raise InputError(f"aero.{key}.{k}", k, f"no such surface (surfaces are {names})")
    for k, g in groups.items():
        if g not in ("wing", "tail"):
            raise InputError(f"aero.groups.{k}", g, "group must be 'wing' or 'tail'")
    for k, ar in aspect_ratios.items():
        if not (isinstance(ar, (int, float)) and np.isfinite(ar) and ar > 0):
            raise InputError(f"aero.aspect_ratios.{k}", ar, "aspect ratio must be a positive number")

    body_index = {b.name: i for i, b in enumerate(vehicle.bodies)}
    wing_bodies = _wing_bodies(vehicle)
    R_rel, r_rel = relative_poses(vehicle, np.zeros(vehicle.n_joints))
    mirror = np.diag([1.0, -1.0, 1.0])
    pts0 = []
    for surf in vehicle.surfaces:
        b = body_index[surf.body]
        P = np.array([st.position for st in surf.stations])
        pts0.append(r_rel[b] + P @ R_rel[b].T)

    cols = {k: [] for k in ("body", "surface", "point", "e_c0", "e_s", "e_n0", "chord", "width",
                            "span_fraction", "twist_index", "station", "segment_fraction")}
    ars, areas, spans, slices, group_names = [], [], [], [], []
    start = 0
    first_station = 0
    for si, surf in enumerate(vehicle.surfaces):
        n = strips_per_surface.get(surf.name, n_strips)
        key = f"aero.strips_per_surface.{surf.name}" if surf.name in strips_per_surface else "aero.n_strips"
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise InputError(key, n, "number of strips must be a positive integer")
        P = np.array([st.position for st in surf.stations])
        chords = np.array([st.chord for st in surf.stations])
        seg = np.linalg.norm(np.diff(P, axis=0), axis=1)
        nseg = len(seg)
        if n < nseg:
            raise InputError(key, n, f"surface {surf.name} has {nseg} segments and needs at least that many strips")
        span = float(seg.sum())
        # apportion strips to segments by length (largest remainder), at least one each
        raw = n * seg / span
        counts = np.maximum(1, np.floor(raw).astype(int))
        while counts.sum() < n:
            counts[np.argmax(raw - counts)] += 1
        while counts.sum() > n:
            j = np.argmax(np.where(counts > 1, counts - raw, -np.inf))
            counts[j] -= 1
        c0 = _unit(np.array(surf.chord_direction))
        n0 = _unit(np.array(surf.normal))
        b = body_index[surf.body]
        tw_index = 6 + b - 1 if b > 0 else -1
        s_before = 0.0
        area = 0.0
        for j in range(nseg):
            edges = np.linspace(0.0, 1.0, counts[j] + 1)
            for e0, e1 in zip(edges[:-1], edges[1:]):
                A = P[j] + e0 * (P[j + 1] - P[j])
                B = P[j] + e1 * (P[j + 1] - P[j])
                em = 0.5 * (e0 + e1)
                chord = chords[j] + em * (chords[j + 1] - chords[j])
                d = B - A
                d_perp = d - (d @ c0) * c0
                width = float(np.linalg.norm(d_perp))
                es = d_perp / width
                nn = n0 - (n0 @ es) * es
                nn = _unit(nn - (nn @ c0) * c0)
                ec = np.cross(es, nn)  # right-handed (e_s, e_n, e_c); fix the sign to match the surface
                if ec @ c0 < 0:
                    ec = -ec
                cols["e_c0"].append(ec)
                cols["e_n0"].append(nn)
                cols["e_s"].append(es)
                cols["station"].append(first_station + j)
                cols["segment_fraction"].append(em)
                cols["point"].append(0.5 * (A + B))
                cols["chord"].append(chord)
                cols["width"].append(width)
                frac = (s_before + em * seg[j]) / span
                cols["span_fraction"].append(frac)
                cols["twist_index"].append(tw_index)
                cols["body"].append(b)
                cols["surface"].append(si)
                area += chord * width
            s_before += seg[j]
        first_station += len(P)
        mirrored = any(
            k != si and len(pts0[k]) == len(pts0[si]) and
            np.abs(pts0[k] @ mirror - pts0[si]).max() <= 1e-6 * max(1.0, np.abs(pts0[si]).max())
            for k in range(len(vehicle.surfaces)))
        ar = (2.0 if mirrored else 1.0) * span * span / area
        ars.append(float(aspect_ratios.get(surf.name, ar)))
        areas.append(area)
        spans.append(span)
        slices.append(slice(start, start + n))
        start += n
        group_names.append(groups.get(surf.name, "wing" if b in wing_bodies else "tail"))

    def arr(k, dtype=float, shape=(0,)):
        a = np.array(cols[k], dtype=dtype) if cols[k] else np.zeros(shape, dtype=dtype)
        a.setflags(write=False)
        return a

    layout = _Layout(key=_layout_key(vehicle), pitch=_pitch_inputs(vehicle), n_strips=n_strips,
                     strips_per_surface=strips_per_surface, groups=groups, aspect_ratios=aspect_ratios,
                     e_c0=arr("e_c0", shape=(0, 3)), e_n0=arr("e_n0", shape=(0, 3)),
                     station=arr("station", np.int64), fraction=arr("segment_fraction"))
    surface_index, span_fraction = arr("surface", np.int64), arr("span_fraction")
    e_c, e_n, twist = _pitched(layout, *layout.pitch, span_fraction, surface_index)
    out = dict(
        n=start,
        body=arr("body", np.int64), surface=surface_index,
        point=arr("point", shape=(0, 3)), e_c=e_c, e_s=arr("e_s", shape=(0, 3)),
        e_n=e_n, chord=arr("chord"), width=arr("width"),
        span_fraction=span_fraction, twist_coefficient=twist,
        twist_index=arr("twist_index", np.int64),
        surface_names=tuple(names), surface_groups=tuple(group_names),
        aspect_ratio=np.array(ars), area=np.array(areas), span=np.array(spans), slices=tuple(slices),
    )
    for k in ("aspect_ratio", "area", "span"):
        out[k].setflags(write=False)
    return StripGeometry(**out, _layout=layout)
