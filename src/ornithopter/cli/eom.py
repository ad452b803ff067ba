"""``ornithopter eom``: evaluate the canonical form M v̇ + C v + E = τ at one state.

State file (JSON): ``{"p": [7 + n numbers], "v": [6 + n numbers]}`` in the
layout p = [r (K_I), η (scalar first), θ], v = [v (K_0), ω (K_0), θ̇].
Torque file (JSON): ``{"tau": [6 + n numbers]}`` (zero if omitted).
Default state: the vehicle level at the inertial origin, at rest, with all
joint angles zero (p = [0, 0, 0, 1, 0, 0, 0, 0…], v = 0).

Every entry is checked finite and within its range in
:data:`ornithopter.limits.LIMITS` (``position``, ``quaternion``, ``angle``,
``velocity``, ``angular_rate``, ``force``) before anything is computed; the
files are UTF-8 (a leading byte-order mark is accepted). ``--json`` prints
strict JSON (RFC 8259): a non-finite number in the results would be written as
``null``, never as ``NaN`` or ``Infinity``.
"""

from __future__ import annotations

import argparse
import json
import math

import numpy as np

from ..errors import InputError
from ._common import add_vehicle_argument, vehicle_from_args

#: This module's face is its command (``ornithopter --help``); it exports no Python API.
__all__: list[str] = []


def register(sub) -> None:
    p = sub.add_parser(
        "eom", help="evaluate M, C, E and the accelerations at a state",
        description=(
            "Evaluate the equations of motion M(p) vdot + C(p, v) v + E(p) = tau at one state. "
            "STATE.json holds {\"p\": [7+n numbers], \"v\": [6+n numbers]} (p = [r, quaternion scalar "
            "first, joint angles], v = [body velocity, body angular velocity, joint rates]); TAU.json holds "
            "{\"tau\": [6+n numbers]}. Default state: level at the origin, at rest, zero joint angles; "
            "default tau: zero."),
    )
    add_vehicle_argument(p)
    p.add_argument("--state", metavar="STATE.json", default=None, help="state file (default: level, at rest)")
    p.add_argument("--tau", metavar="TAU.json", default=None, help="generalized force file (default: zero)")
    p.add_argument("--engine", choices=("numeric", "symbolic"), default="numeric",
                   help="dynamics engine (default: numeric)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of tables")
    p.set_defaults(func=run)


def _read_json(path: str) -> dict:
    from ..validation import read_text

    text = read_text(path, "JSON file")
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError("", f"line {exc.lineno} column {exc.colno}", f"not valid JSON ({exc.msg})",
                         file=path) from None
    except (ValueError, RecursionError) as exc:  # an integer of thousands of digits, nesting too deep
        raise InputError.rule_only("", f"not valid JSON ({exc.__class__.__name__}: {exc})",
                         file=path) from None
    if not isinstance(doc, dict):
        raise InputError("", type(doc).__name__, "the document must be a JSON object", file=path)
    return doc


def _vector(doc: dict, key: str, segments: list[tuple[int, str]], path: str, what: str) -> np.ndarray:
    """The list ``doc[key]``: ``segments`` gives (count, limit name, label) of consecutive entries."""
    from ..limits import LIMITS

    length = sum(count for count, _, _ in segments)
    if key not in doc:
        raise InputError.rule_only(key, f"missing key {key!r} ({what}, {length} numbers)", file=path)
    val = doc[key]
    if not isinstance(val, list):
        raise InputError(key, val, f"must be a list of {length} numbers ({what})", file=path)
    if len(val) != length:
        raise InputError(key, val, f"must have {length} numbers ({what}), got {len(val)}", file=path)
    limits = [(name, label) for count, name, label in segments for _ in range(count)]
    out = np.empty(length)
    for i, (x, (name, label)) in enumerate(zip(val, limits)):
        if isinstance(x, bool) or not isinstance(x, (int, float)):
            raise InputError(f"{key}[{i}]", x, "must be a number", file=path)
        if isinstance(x, float) and not math.isfinite(x):
            raise InputError(f"{key}[{i}]", x, "must be finite (no NaN or inf)", file=path)
        broken = LIMITS[name].violation(x)
        if broken is not None:
            raise InputError(f"{key}[{i}]", x, f"{broken} ({label})", file=path)
        out[i] = float(x)
    return out


def read_state(path: str, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Read a state file for a vehicle with ``n`` joints; returns (p, v) with η normalised."""
    from ..layout import ETA

    doc = _read_json(path)
    p = _vector(doc, "p", [(3, "position", "inertial position r"), (4, "quaternion", "quaternion η"),
                           (n, "angle", "joint angle")], path,
                "r (3), quaternion scalar first (4), joint angles")
    v = _vector(doc, "v", [(3, "velocity", "body velocity"), (3, "angular_rate", "body angular velocity"),
                           (n, "angular_rate", "joint rate")], path,
                "body velocity (3), body angular velocity (3), joint rates")
    eta = p[ETA]
    big = float(np.abs(eta).max())
    scaled = eta / big if big > 0 else eta
    nrm = big * float(np.linalg.norm(scaled))
    if not nrm >= 1e-12:
        raise InputError("p[3:7]", eta.tolist(), "the quaternion must have non-zero length", file=path)
    p[ETA] = scaled / np.linalg.norm(scaled)
    return p, v


def read_tau(path: str, n: int) -> np.ndarray:
    """Read a generalized-force file ``{"tau": [6 + n numbers]}``."""
    return _vector(_read_json(path), "tau", [(6 + n, "force", "generalised force")], path,
                   "base force (3), base moment (3), joint torques")


def strict_json(value):
    """``value`` with every non-finite float replaced by None, so that it dumps as strict JSON.

    >>> strict_json({"a": [1.0, float("nan")], "b": float("inf")})
    {'a': [1.0, None], 'b': None}
    """
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: strict_json(x) for k, x in value.items()}
    if isinstance(value, (list, tuple)):
        return [strict_json(x) for x in value]
    return value


def evaluate(model, p, v, tau) -> dict:
    """All outputs of ``eom`` as a JSON-ready dict."""
    M = model.mass_matrix(p)
    C = model.coriolis_matrix(p, v)
    E = model.generalized_gravity(p)
    vdot = model.forward_dynamics(p, v, tau)
    veh = model.vehicle
    return {
        "vehicle": veh.name,
        "engine": model.engine_name,
        "gravity": model.gravity,
        "joint_names": list(veh.joint_names),
        "velocity_names": ["u", "v", "w", "p", "q", "r"] + [f"{j}_dot" for j in veh.joint_names],
        "state": {"p": p.tolist(), "v": v.tolist()},
        "tau": tau.tolist(),
        "M": M.tolist(),
        "C": C.tolist(),
        "Cv": (C @ v).tolist(),
        "E": E.tolist(),
        "vdot": vdot.tolist(),
        "kinetic_energy": model.kinetic_energy(p, v),
        "potential_energy": model.potential_energy(p),
    }


def _table(title: str, names: list[str], rows) -> list[str]:
    rows = np.atleast_2d(np.asarray(rows))
    w = max(12, max(len(s) for s in names) + 1)
    out = [title, " " * w + "".join(f"{s:>{w}}" for s in names)] if rows.shape[0] > 1 else [title]
    if rows.shape[0] == 1:
        out += [f"  {s:<{w}}{x: .6e}" for s, x in zip(names, rows[0])]
    else:
        out += [f"{s:<{w}}" + "".join(f"{x:>{w}.4e}" for x in r) for s, r in zip(names, rows)]
    return out


def run(args: argparse.Namespace) -> int:
    from ..dynamics import Model

    vehicle = vehicle_from_args(args)
    n = vehicle.n_joints
    if args.state is None:
        p = np.concatenate([[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0], np.zeros(n)])
        v = np.zeros(6 + n)
    else:
        p, v = read_state(args.state, n)
    tau = np.zeros(6 + n) if args.tau is None else read_tau(args.tau, n)
    model = Model(vehicle, engine=args.engine)
    out = evaluate(model, p, v, tau)
    if args.json:
        print(json.dumps(strict_json(out), allow_nan=False))
        return 0
    names = out["velocity_names"]
    lines = [f"vehicle {vehicle.name}, engine {model.engine_name}, gravity {model.gravity:g} m/s^2",
             "canonical form: M(p) vdot + C(p, v) v + E(p) = tau", ""]
    lines += _table("state p:", ["x", "y", "z", "eta0", "eta1", "eta2", "eta3"] + list(vehicle.joint_names), p)
    lines += _table("state v:", names, v)
    lines += [""] + _table("M [kg, kg m, kg m^2]:", names, out["M"])
    lines += [""] + _table("C [kg/s, kg m/s, kg m^2/s]:", names, out["C"])
    lines += [""] + _table("C v [N, N m]:", names, out["Cv"])
    lines += _table("E (gravity) [N, N m]:", names, out["E"])
    lines += _table("tau [N, N m]:", names, tau)
    lines += _table("vdot [m/s^2, rad/s^2]:", names, out["vdot"])
    lines += ["", f"kinetic energy   {out['kinetic_energy']:.6e} J",
              f"potential energy {out['potential_energy']:.6e} J"]
    print("\n".join(lines))
    return 0
