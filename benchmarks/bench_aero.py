"""Time the aerodynamic models on the default vehicle, alone and inside the full right-hand side.

Run: ``python benchmarks/bench_aero.py [--repeat 7] [--number 20000] [--strips 20]``.
Each figure is the median over ``--repeat`` runs of ``timeit`` with
``--number`` calls, in microseconds per call, from Python. The state is a
random flight state of the modified Slow Hawk (5 bodies, nv = 10) with
``--strips`` strips on each wing and on the tail; for the models with states
the lag states are in equilibrium with it.

Columns: ``generalized_force`` (the fast path a simulator calls), ``evaluate``
(the inspection path, with per-strip outputs), the right-hand side composed
from Python calls ``aero + Model.forward_dynamics(p, v, f_ext=Q) +
Model.position_derivative`` ("composed RHS"), and the simulator's fused
right-hand side with the paper's default control law (partial feedback
linearization) — one compiled function for dynamics, aerodynamics, reference
and control — timed in a compiled loop by ``Simulator.time_rhs`` ("simulator
RHS", what the integrator pays per evaluation).
"""

from __future__ import annotations

import argparse
import platform

import numpy as np
from _timing import per_call_us, random_state

from ornithopter.aero import MODELS
from ornithopter.vehicle import slow_hawk


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--number", type=int, default=20000)
    ap.add_argument("--strips", type=int, default=20)
    args = ap.parse_args(argv)
    N, R = args.number, args.repeat

    veh = slow_hawk()
    p, rng = random_state(veh, 0)
    v = np.concatenate([[5.0, 0.2, 0.3], 0.5 * rng.normal(size=3), 3.0 * rng.normal(size=veh.n_joints)])

    try:
        from ornithopter.dynamics import Model

        dyn = Model(veh)
    except Exception as exc:  # pragma: no cover - the dynamics may be missing in a partial install
        dyn = None
        print(f"dynamics Model not available ({exc}); timing the aerodynamics alone")

    print(f"# {platform.platform()}, Python {platform.python_version()}, {platform.processor() or 'cpu'}")
    print(f"# slow_hawk, {args.strips} strips per surface, median of {R} x {N} calls, us per call")
    print(f"{'model':<14} {'strips':>6} {'states':>6} {'generalized_force':>18} {'evaluate':>9} "
          f"{'composed RHS':>13} {'simulator RHS':>14}")
    for name, cls in MODELS.items():
        m = cls(veh, n_strips=args.strips)
        x = m.initial_state(0.0, p, v) if m.n_states else None
        gf = per_call_us(lambda: m.generalized_force(0.0, p, v, x), N, R)
        ev = per_call_us(lambda: m.evaluate(0.0, p, v, x), max(N // 10, 1), R)
        if dyn is not None:
            def rhs():
                Q, xdot = m.generalized_force(0.0, p, v, x)
                return dyn.position_derivative(p, v), dyn.forward_dynamics(p, v, f_ext=Q), xdot

            full = f"{per_call_us(rhs, N, R):13.2f}"
            from ornithopter.control import PartialFeedbackLinearization, flapping_reference
            from ornithopter.sim import Simulator

            sim = Simulator(dyn, flapping_reference(veh, hold={"theta13": -0.3491}), PartialFeedbackLinearization(),
                            forces=m)
            y = sim.pack(p, v, x)
            simrhs = f"{min(sim.time_rhs(0.1, y, number=N) for _ in range(R)) * 1e6:14.2f}"
        else:
            full = f"{'n/a':>13}"
            simrhs = f"{'n/a':>14}"
        print(f"{name:<14} {m.strips.n:>6} {m.n_states:>6} {gf:>18.2f} {ev:>9.2f} {full} {simrhs}")
    if dyn is not None:
        Q = np.zeros(dyn.nv)
        fd = per_call_us(lambda: dyn.forward_dynamics(p, v, f_ext=Q), N, R)
        pd_ = per_call_us(lambda: dyn.position_derivative(p, v), N, R)
        print(f"# for reference: forward_dynamics {fd:.2f} us, position_derivative {pd_:.2f} us")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
