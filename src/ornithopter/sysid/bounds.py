"""Physical bounds of identified parameters, so that a fit the data cannot determine stays physical.

Every estimator that takes bounds (:func:`~ornithopter.sysid.output_error.output_error`,
:func:`~ornithopter.sysid.metrics_fit.fit_metrics`) starts from
:func:`default_bounds` and lets the caller override them per parameter. The
defaults (:data:`PHYSICAL_BOUNDS`) are wide physical ranges, not prior
knowledge: a lift or drag scale stays in (0, 5], an incidence within ±0.5 rad, a
Wagner indicial coefficient in [0, 1], a suction efficiency in [0, 1].
Parameters without a stated range are unbounded.

>>> default_bounds(["aero.wing_lift_scale", "wing.incidence"])
{'aero.wing_lift_scale': (0.001, 5.0), 'wing.incidence': (-0.5, 0.5)}
>>> at_bound([5.0, 0.1], [0.001, -0.5], [5.0, 0.5])
['upper', None]
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import InputError

__all__: list[str] = []

#: Default (lower, upper) bounds by parameter name (trim vocabulary), in the parameter's unit.
PHYSICAL_BOUNDS = {
    "wing.incidence": (-0.5, 0.5),
    "wing.twist_gain": (-0.5, 0.5),
    "stroke.amplitude": (0.0, math.pi / 2),
    "stroke.bias": (-0.5, 0.5),
    "joint.*": (-math.pi / 2, math.pi / 2),
    "aero.wing_lift_scale": (1e-3, 5.0),
    "aero.tail_lift_scale": (1e-3, 5.0),
    "aero.wing_drag_scale": (1e-3, 5.0),
    "aero.tail_drag_scale": (1e-3, 5.0),
    "aero.lift_slope": (0.1, 4 * math.pi),
    "aero.cd0": (0.0, 0.5),
    "aero.oswald": (0.05, 1.0),
    "aero.stall_angle": (0.05, 1.2),
    "aero.blend_rate": (1.0, 500.0),
    "aero.cd90": (0.0, 3.0),
    "aero.cm0": (-0.5, 0.5),
    "aero.post_stall_cp": (0.0, 1.0),
    # Wagner indicial function φ(s) = 1 − a1 e^(−b1 s) − a2 e^(−b2 s)
    "aero.a1": (0.0, 1.0),
    "aero.a2": (0.0, 1.0),
    "aero.b1": (1e-3, 5.0),
    "aero.b2": (1e-3, 5.0),
    # DeLaurier
    "aero.suction_efficiency": (0.0, 1.0),
    "aero.friction_cd": (0.0, 0.2),
    "aero.crossflow_cd": (0.0, 3.0),
    "aero.added_mass_time_constant": (1e-4, 0.02),
    "aero.jones_c1": (0.0, 1.0),
    "aero.jones_c2": (0.01, 2.0),
}


def _lookup(name: str):
    if name in PHYSICAL_BOUNDS:
        return PHYSICAL_BOUNDS[name]
    if name.startswith("joint."):
        return PHYSICAL_BOUNDS["joint.*"]
    return (-math.inf, math.inf)


def default_bounds(names) -> dict:
    """The default physical (lower, upper) bounds of each named parameter ((−inf, inf) where none is stated)."""
    return {n: tuple(float(b) for b in _lookup(n)) for n in names}


def resolve_bounds(names, start, bounds=None, *, source: str = "bounds") -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper bound arrays: the defaults, overridden by ``bounds``, checked against the start.

    Parameters
    ----------
    names : sequence of str
    start : (p,) array_like
        Starting values (must lie within the bounds).
    bounds : dict of str to (float, float), optional
        Overrides; ``None`` as a bound means unbounded on that side.
    source : str
        Named in error messages (``--bounds``).

    Returns
    -------
    lower, upper : (p,) ndarray

    Raises
    ------
    InputError
        A bound for a parameter that is not free, lower not below upper, or a
        starting value outside its bounds.
    """
    names = list(names)
    b = default_bounds(names)
    for k, v in dict(bounds or {}).items():
        if k not in b:
            raise InputError(f"{source}.{k}", v, f"bounds given for a parameter that is not free (free: {names})")
        try:
            lo, hi = v
            lo = -math.inf if lo is None else float(lo)
            hi = math.inf if hi is None else float(hi)
        except (TypeError, ValueError):
            raise InputError(f"{source}.{k}", v, "bounds are a pair (lower, upper) of numbers") from None
        if not lo < hi:
            raise InputError(f"{source}.{k}", v, "the lower bound must be below the upper bound")
        b[k] = (lo, hi)
    lower = np.array([b[n][0] for n in names], dtype=float)
    upper = np.array([b[n][1] for n in names], dtype=float)
    for n, x, lo, hi in zip(names, np.asarray(start, dtype=float), lower, upper):
        if not lo <= x <= hi:
            raise InputError(f"{source}.{n}", [lo, hi], f"the starting value {x:.6g} lies outside the bounds "
                             "(change the scenario's value or the bounds)")
    return lower, upper


def at_bound(x, lower, upper, *, rtol: float = 1e-6) -> list:
    """Per parameter ``"lower"``, ``"upper"`` or None: whether the value ended on a bound.

    Parameters
    ----------
    x, lower, upper : (p,) array_like
    rtol : float
        Closeness, relative to max(1, |bound|).
    """
    out = []
    for xi, lo, hi in zip(np.asarray(x, float), np.asarray(lower, float), np.asarray(upper, float)):
        if math.isfinite(lo) and xi <= lo + rtol * max(1.0, abs(lo)):
            out.append("lower")
        elif math.isfinite(hi) and xi >= hi - rtol * max(1.0, abs(hi)):
            out.append("upper")
        else:
            out.append(None)
    return out


def parse_bounds(text: str | None, *, source: str = "--bounds") -> dict:
    """``NAME=LO:HI[,NAME=LO:HI...]`` (an empty side is unbounded) as a bounds dict.

    >>> parse_bounds("aero.a2=0:0.6,wing.incidence=:0.4")
    {'aero.a2': (0.0, 0.6), 'wing.incidence': (None, 0.4)}
    """
    out = {}
    if not text:
        return out
    for item in text.split(","):
        name, sep, rng = item.partition("=")
        lo, sep2, hi = rng.partition(":")
        try:
            pair = (float(lo) if lo.strip() else None, float(hi) if hi.strip() else None)
        except ValueError:
            pair = None
        if not sep or not sep2 or not name.strip() or pair is None:
            raise InputError(source, item, "must be NAME=LOWER:UPPER (an empty side is unbounded)")
        out[name.strip()] = pair
    return out
