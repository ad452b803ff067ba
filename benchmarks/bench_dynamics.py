"""Time the dynamics of the default vehicle: ours (both engines) side by side with Pinocchio.

Run: ``python benchmarks/bench_dynamics.py [--repeat 7] [--number 20000]``.
Each figure is the median over ``--repeat`` runs of ``timeit`` with
``--number`` calls, in microseconds per call, from Python.
"""

from __future__ import annotations

import argparse
import platform

import numpy as np
from _timing import per_call_us, random_state

from ornithopter.dynamics import Model
from ornithopter.vehicle import slow_hawk


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--number", type=int, default=20000)
    args = ap.parse_args(argv)
    N, R = args.number, args.repeat

    veh = slow_hawk()
    p, rng = random_state(veh, 0)
    v = rng.normal(size=6 + veh.n_joints)
    tau = rng.normal(size=6 + veh.n_joints)

    rows: list[tuple[str, str, float | None]] = []
    num = Model(veh)
    eng = num.engine
    rows += [
        ("numeric", "mass_matrix (CRBA)", per_call_us(lambda: num.mass_matrix(p), N, R)),
        ("numeric", "coriolis_vector C v (RNEA)", per_call_us(lambda: num.coriolis_vector(p, v), N, R)),
        ("numeric", "nonlinear_effects C v + E", per_call_us(lambda: num.nonlinear_effects(p, v), N, R)),
        ("numeric", "coriolis_matrix C", per_call_us(lambda: num.coriolis_matrix(p, v), N, R)),
        ("numeric", "forward_dynamics (Model, ABA)", per_call_us(lambda: num.forward_dynamics(p, v, tau), N, R)),
        ("numeric", "forward_dynamics (engine, ABA)", per_call_us(lambda: eng.forward_dynamics(p, v, tau), N, R)),
        ("numeric", "forward_dynamics (engine, CRBA+RNEA+Cholesky)",
         per_call_us(lambda: eng.forward_dynamics_crba(p, v, tau), N, R)),
    ]
    P = np.tile(p, (1000, 1))
    V = np.tile(v, (1000, 1))
    T = np.tile(tau, (1000, 1))
    rows.append(("numeric", "forward_dynamics_batch, per state (1000)",
                 per_call_us(lambda: num.forward_dynamics_batch(P, V, T), max(N // 1000, 5), R) / 1000))

    try:
        sym = Model(veh, engine="symbolic")
    except ImportError as exc:
        sym = None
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
        ref = {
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
          f"median of {R} x {N} calls")
    print(f"{'engine':<10} {'quantity':<48} {'us/call':>9} {'ours/pin':>9}  vs")
    for engine, what, t in rows:
        if t is None:
            print(f"{engine:<10} {what:<48} {'-':>9}")
            continue
        k = peer(what) if engine != "pinocchio" else None
        ratio = f"{t / ref[k]:9.2f}  {k}" if (k and k in ref) else ""
        print(f"{engine:<10} {what:<48} {t:9.3f} {ratio}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
