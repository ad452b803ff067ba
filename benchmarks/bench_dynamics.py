"""Time the dynamics of the default vehicle: ours (both engines) side by side with Pinocchio.

Run: ``python benchmarks/bench_dynamics.py [--repeat 7] [--number 20000] [--json FILE] [--stat min] [--quick]``.
Each figure is the median over ``--repeat`` runs of ``timeit`` with
``--number`` calls, in microseconds per call, from Python — except the row
"forward_dynamics (kernel in a compiled loop, ABA)", which times the ABA kernel
called from compiled code on a preallocated workspace (what the simulator's
right-hand side pays), and "forward_dynamics (kernel in a compiled loop,
Model's)", the kernel behind ``Model.forward_dynamics`` (CRBA + RNEA +
Cholesky on the packed tree for this vehicle; left out for a release without
it), both set beside Pinocchio's ``aba`` from Python.
The rows "(data, ...)" call ``ornithopter.dynamics.algorithms`` on a
workspace from ``Model.create_data()`` (Pinocchio's calling pattern); the last
two rows time building a model of a vehicle whose one body has a new mass:
``Model(vehicle)`` from scratch against ``Model.with_vehicle`` (which repacks
only the changed arrays), ``--number`` / 100 calls each.
``--stat min`` takes the minimum over the repeats instead of the median (for
a loaded machine); ``--quick`` times only ``forward_dynamics`` (Model, engine,
compiled loop, ``out=``) and Pinocchio's ``aba``; ``--alternate`` (with
``--quick``) times the calls from Python and Pinocchio's ``aba`` in turns,
``--repeat`` rounds of one ``--number``-call block each, so that a burst of
load from other jobs falls on all of them alike. The row
"forward_dynamics (Model, ABA, out=)" is left out for a release without ``out=``.
``--json FILE`` writes one entry per row: ``{"engine", "quantity",
"us_per_call", "pinocchio_us", "ratio"}``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import platform
import time
import timeit

import numpy as np
from _timing import per_call_us, random_state

from numba import njit

from ornithopter.dynamics import Model
from ornithopter.dynamics.recursive import aba_workspace, aba_ws, forward_kinematics, workspace
from ornithopter.vehicle import slow_hawk


@njit  # not cached: the same script times other releases, whose kernels live in other modules
def _aba_loop(n, parent, geom, inertia, p, v, tau, g, W, qdd, work):
    for _ in range(n):
        forward_kinematics(parent, geom, p[7:], v, W)
        aba_ws(parent, geom, inertia, W, p, v, tau, g, qdd, *work)


try:  # a release whose Model.forward_dynamics reads one packed array
    from ornithopter.dynamics._algorithms import forward_dynamics_packed
except ImportError:
    forward_dynamics_packed = None
else:
    @njit
    def _packed_loop(n, ctx, p, v, tau, out):
        for _ in range(n):
            forward_dynamics_packed(ctx, p, v, tau, out)


def _alternating_us(fns: dict, number: int, repeat: int, stat: str) -> dict:
    """µs per call of each function, timed in turns: ``repeat`` rounds of one ``number``-call block each."""
    times: dict = {k: [] for k in fns}
    for fn in fns.values():
        fn()
    for _ in range(repeat):
        for k, fn in fns.items():
            times[k].append(timeit.timeit(fn, number=number) / number * 1e6)
    return {k: float(min(t) if stat == "min" else np.median(t)) for k, t in times.items()}


def _min_per_call_us(fn, number: int, repeat: int) -> float:
    """Minimum over ``repeat`` runs of ``timeit`` with ``number`` calls, µs per call (after a warm-up)."""
    fn()
    return min(timeit.repeat(fn, number=number, repeat=repeat)) / number * 1e6


def aba_kernel_us(model, p, v, tau, number: int, repeat: int) -> float:
    """Median µs per ABA evaluation (kinematics pass + ABA) called from compiled code."""
    parent, geom, inertia = model.packed
    W, qdd = workspace(parent.size), np.empty(model.nv)
    work = aba_workspace(parent.size)
    args = (parent, geom, inertia, p, v, tau, model.gravity, W, qdd, work)
    _aba_loop(1, *args)
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        _aba_loop(number, *args)
        times.append((time.perf_counter() - t0) / number * 1e6)
    return float(min(times) if per_call_us is _min_per_call_us else np.median(times))


def packed_kernel_us(model, p, v, tau, number: int, repeat: int) -> float:
    """µs per call of the kernel behind ``Model.forward_dynamics`` (packed tree) from compiled code."""
    ctx, out = model.engine.context, np.empty(model.nv)
    _packed_loop(1, ctx, p, v, tau, out)
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        _packed_loop(number, ctx, p, v, tau, out)
        times.append((time.perf_counter() - t0) / number * 1e6)
    return float(min(times) if per_call_us is _min_per_call_us else np.median(times))


def rebuild_rows(veh, number: int, repeat: int) -> list[tuple[str, str, float]]:
    """µs to build the model of a vehicle with one body's mass changed: from scratch, and by repacking."""
    base = Model(veh)
    body = veh.bodies[2]
    count = number * (repeat + 1) + 2
    bodies = [dataclasses.replace(body, mass=body.mass * (1 + 1e-9 * k)) for k in range(2 * count)]
    changed = [dataclasses.replace(veh, bodies=veh.bodies[:2] + (b,) + veh.bodies[3:])
               for b in bodies]  # distinct vehicles: no cache hit
    fresh, repack = iter(changed[:count]), iter(changed[count:])
    return [("numeric", "Model(vehicle) rebuild, one body's mass changed",
             per_call_us(lambda: Model(next(fresh)), number, repeat)),
            ("numeric", "Model.with_vehicle repack, one body's mass changed",
             per_call_us(lambda: base.with_vehicle(next(repack)), number, repeat))]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--number", type=int, default=20000)
    ap.add_argument("--json", metavar="FILE", help="also write the rows as JSON")
    ap.add_argument("--stat", choices=("median", "min"), default="median",
                    help="statistic over the repeats (min on a loaded machine)")
    ap.add_argument("--quick", action="store_true",
                    help="only the forward_dynamics rows and Pinocchio's aba")
    ap.add_argument("--alternate", action="store_true",
                    help="with --quick: time the calls from Python and Pinocchio's aba in turns, "
                         "--repeat rounds of --number calls each")
    args = ap.parse_args(argv)
    if args.alternate and not args.quick:
        ap.error("--alternate needs --quick")
    N, R = args.number, args.repeat
    if args.stat == "min":
        global per_call_us
        per_call_us = _min_per_call_us

    veh = slow_hawk()
    p, rng = random_state(veh, 0)
    v = rng.normal(size=6 + veh.n_joints)
    tau = rng.normal(size=6 + veh.n_joints)

    rows: list[tuple[str, str, float | None]] = []
    num = Model(veh)
    eng = num.engine
    out = np.empty(num.nv)
    try:
        num.forward_dynamics(p, v, tau, out=out)
    except TypeError:  # a release without out=
        out = None
    alt: dict[str, float] = {}
    if args.alternate:
        fns = {"forward_dynamics (Model, ABA)": lambda: num.forward_dynamics(p, v, tau),
               "forward_dynamics (engine, ABA)": lambda: eng.forward_dynamics(p, v, tau)}
        if out is not None:
            fns["forward_dynamics (Model, ABA, out=)"] = lambda: num.forward_dynamics(p, v, tau, out=out)
        try:
            import pinocchio as pin

            from ornithopter.dynamics.interop import to_pinocchio, to_pinocchio_configuration

            pm = to_pinocchio(veh)
            pd = pm.createData()
            q = to_pinocchio_configuration(p)
            fns["aba"] = lambda: pin.aba(pm, pd, q, v, tau)
        except ImportError:
            pass
        alt = _alternating_us(fns, N, R, args.stat)

    def timed(name, fn):
        return alt[name] if name in alt else per_call_us(fn, N, R)

    if args.quick:
        rows += [
            ("numeric", "forward_dynamics (Model, ABA)", timed("forward_dynamics (Model, ABA)",
                                                               lambda: num.forward_dynamics(p, v, tau))),
            ("numeric", "forward_dynamics (engine, ABA)", timed("forward_dynamics (engine, ABA)",
                                                                lambda: eng.forward_dynamics(p, v, tau))),
            ("numeric", "forward_dynamics (kernel in a compiled loop, ABA)", aba_kernel_us(num, p, v, tau, N, R)),
        ]
    if forward_dynamics_packed is not None:
        rows.append(("numeric", "forward_dynamics (kernel in a compiled loop, Model's)",
                     packed_kernel_us(num, p, v, tau, N, R)))
    if out is not None:
        rows.append(("numeric", "forward_dynamics (Model, ABA, out=)",
                     timed("forward_dynamics (Model, ABA, out=)", lambda: num.forward_dynamics(p, v, tau, out=out))))
    rows += [] if args.quick else [
        ("numeric", "mass_matrix (CRBA)", per_call_us(lambda: num.mass_matrix(p), N, R)),
        ("numeric", "coriolis_vector C v (RNEA)", per_call_us(lambda: num.coriolis_vector(p, v), N, R)),
        ("numeric", "nonlinear_effects C v + E", per_call_us(lambda: num.nonlinear_effects(p, v), N, R)),
        ("numeric", "coriolis_matrix C", per_call_us(lambda: num.coriolis_matrix(p, v), N, R)),
        ("numeric", "forward_dynamics (Model, ABA)", per_call_us(lambda: num.forward_dynamics(p, v, tau), N, R)),
        ("numeric", "forward_dynamics (engine, ABA)", per_call_us(lambda: eng.forward_dynamics(p, v, tau), N, R)),
        ("numeric", "forward_dynamics (engine, CRBA+RNEA+Cholesky)",
         per_call_us(lambda: eng.forward_dynamics_crba(p, v, tau), N, R)),
        ("numeric", "forward_dynamics (kernel in a compiled loop, ABA)", aba_kernel_us(num, p, v, tau, N, R)),
    ]
    if not args.quick:
        from ornithopter.dynamics import algorithms as alg

        data = num.create_data()
        zero = np.zeros(num.nv)
    rows += [] if args.quick else [
        ("numeric", "mass_matrix (data, CRBA)", per_call_us(lambda: alg.crba(num, data, p), N, R)),
        ("numeric", "nonlinear_effects (data, RNEA)", per_call_us(lambda: alg.rnea(num, data, p, v, zero), N, R)),
        ("numeric", "forward_dynamics (data, ABA)", per_call_us(lambda: alg.aba(num, data, p, v, tau), N, R)),
    ]
    sym = None
    if not args.quick:
        rows += rebuild_rows(veh, max(N // 100, 5), R)
        P = np.tile(p, (1000, 1))
        V = np.tile(v, (1000, 1))
        T = np.tile(tau, (1000, 1))
        rows.append(("numeric", "forward_dynamics_batch, per state (1000)",
                     per_call_us(lambda: num.forward_dynamics_batch(P, V, T), max(N // 1000, 5), R) / 1000))
        try:
            sym = Model(veh, engine="symbolic")
        except ImportError as exc:
            rows.append(("symbolic", f"not available ({exc})", None))
    if sym is not None:
        rows += [
            ("symbolic", "mass_matrix", per_call_us(lambda: sym.mass_matrix(p), N, R)),
            ("symbolic", "coriolis_vector C v", per_call_us(lambda: sym.coriolis_vector(p, v), N, R)),
            ("symbolic", "coriolis_matrix C", per_call_us(lambda: sym.coriolis_matrix(p, v), N, R)),
            ("symbolic", "forward_dynamics (Model)", per_call_us(lambda: sym.forward_dynamics(p, v, tau), N, R)),
        ]

    ref: dict[str, float] = {}
    try:
        import pinocchio as pin

        from ornithopter.dynamics.interop import to_pinocchio, to_pinocchio_configuration

        pm = to_pinocchio(veh)
        pd = pm.createData()
        q = to_pinocchio_configuration(p)
        ref = {"aba": timed("aba", lambda: pin.aba(pm, pd, q, v, tau))} if args.quick else {
            "crba": per_call_us(lambda: pin.crba(pm, pd, q), N, R),
            "nonLinearEffects": per_call_us(lambda: pin.nonLinearEffects(pm, pd, q, v), N, R),
            "computeCoriolisMatrix": per_call_us(lambda: pin.computeCoriolisMatrix(pm, pd, q, v), N, R),
            "aba": per_call_us(lambda: pin.aba(pm, pd, q, v, tau), N, R),
        }
        for k, t in ref.items():
            rows.append(("pinocchio", k, t))
    except ImportError:
        rows.append(("pinocchio", "not available", None))

    def peer(name: str) -> str | None:
        if "mass_matrix" in name:
            return "crba"
        if "coriolis_matrix" in name:
            return "computeCoriolisMatrix"
        if "coriolis_vector" in name or "nonlinear" in name:
            return "nonLinearEffects"
        if "forward_dynamics" in name:
            return "aba"
        return None

    print(f"ornithopter dynamics benchmark — vehicle {veh.name} ({len(veh.bodies)} bodies, nv = {6 + veh.n_joints})")
    print(f"machine: {platform.processor() or platform.machine()}, Python {platform.python_version()}, "
          f"{args.stat} of {R} x {N} calls" + (", in turns" if args.alternate else ""))
    print(f"{'engine':<10} {'quantity':<50} {'us/call':>9} {'ours/pin':>9}  vs")
    entries = []
    for engine, what, t in rows:
        if t is None:
            print(f"{engine:<10} {what:<50} {'-':>9}")
            continue
        k = peer(what) if engine != "pinocchio" else None
        pin_us = ref.get(k) if k else None
        ratio = f"{t / pin_us:9.2f}  {k}" if pin_us else ""
        print(f"{engine:<10} {what:<50} {t:9.3f} {ratio}")
        entries.append({"engine": engine, "quantity": what, "us_per_call": t, "pinocchio_us": pin_us,
                        "ratio": t / pin_us if pin_us else None})
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(entries, fh, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
