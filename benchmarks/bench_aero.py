"""Time the aerodynamic models on the default vehicle, alone and inside the full right-hand side.

Run: ``python benchmarks/bench_aero.py [--repeat 7] [--number 20000] [--strips 20] [--other SRC] [--rounds 2]
[--json FILE]``.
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
RHS", what the integrator pays per evaluation). Two more columns are CPU
time (``time.process_time``, less disturbed by other jobs on a shared machine
than wall time), minimum over ``--repeat``: the model's compiled force kernel
(``compiled_kernel()``, the strips alone, after the kinematics) called in a
compiled loop ("kernel CPU"), and the simulator's right-hand side ("RHS CPU").

With ``--other SRC`` (the ``src`` folder of another tree, e.g. the previous
release) the script runs itself ``--rounds`` times on each tree alternately,
the other first, each in a fresh process importing that tree, and prints the
minimum of each figure over the rounds with the ratio this / other; ``--json``
writes every round's rows.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from _timing import per_call_us, random_state

from ornithopter.aero import MODELS
from ornithopter.vehicle import slow_hawk


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--number", type=int, default=20000)
    ap.add_argument("--strips", type=int, default=20)
    ap.add_argument("--other", type=Path, help="src folder of a tree to compare with (e.g. the previous release)")
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--json", type=Path, help="write the rows (and, with --other, every round's) to this file")
    args = ap.parse_args(argv)
    if args.other is not None:
        return compare(args)
    N, R = args.number, args.repeat
    rows = []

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
          f"{'composed RHS':>13} {'simulator RHS':>14} {'kernel CPU':>11} {'RHS CPU':>8}")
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
            rhs_wall = min(sim.time_rhs(0.1, y, number=N) for _ in range(R)) * 1e6
            rhs_cpu = min(_cpu(lambda: sim.time_rhs(0.1, y, number=N)) / (N + 1) for _ in range(R)) * 1e6
            simrhs = f"{rhs_wall:14.2f}"
        else:
            full = f"{'n/a':>13}"
            simrhs = f"{'n/a':>14}"
            rhs_wall = rhs_cpu = None
        kern = _kernel_cpu_us(m, p, v, x, N, R)
        print(f"{name:<14} {m.strips.n:>6} {m.n_states:>6} {gf:>18.2f} {ev:>9.2f} {full} {simrhs} "
              f"{kern:11.2f} {rhs_cpu if rhs_cpu is not None else float('nan'):8.2f}")
        rows.append({"model": name, "strips": int(m.strips.n), "states": int(m.n_states), "generalized_force_us": gf,
                     "evaluate_us": ev, "composed_rhs_us": float(full) if dyn is not None else None,
                     "simulator_rhs_us": rhs_wall, "kernel_cpu_us": kern, "simulator_rhs_cpu_us": rhs_cpu})
    if dyn is not None:
        Q = np.zeros(dyn.nv)
        fd = per_call_us(lambda: dyn.forward_dynamics(p, v, f_ext=Q), N, R)
        pd_ = per_call_us(lambda: dyn.position_derivative(p, v), N, R)
        print(f"# for reference: forward_dynamics {fd:.2f} us, position_derivative {pd_:.2f} us")
    if args.json is not None:
        args.json.write_text(json.dumps({"platform": platform.platform(), "python": platform.python_version(),
                                         "number": N, "repeat": R, "strips_per_surface": args.strips,
                                         "load_average": list(os.getloadavg()), "rows": rows}, indent=1))
    return 0


def _cpu(fn) -> float:
    """CPU seconds of this process spent in ``fn()``."""
    t0 = time.process_time()
    fn()
    return time.process_time() - t0


def _kernel_cpu_us(model, p, v, x, number: int, repeat: int) -> float:
    """CPU microseconds per call of the model's compiled force kernel in a compiled loop (kinematics done once)."""
    from numba import njit

    from ornithopter.dynamics.recursive import NWORK, forward_kinematics

    ck = model.compiled_kernel()
    fn, data = ck.kernel, np.array(ck.params)
    W = np.empty((model.tree.nb, NWORK))
    forward_kinematics(model._parent, model._tree_f, p[7:], v, W)
    xs = np.zeros(model.n_states) if x is None else np.ascontiguousarray(x)
    Q = np.zeros(v.size)
    xdot = np.zeros(model.n_states)

    @njit
    def loop(n, p, v, x, data, W, Q, xdot):
        for _ in range(n):
            fn(0.0, p, v, x, data, W, Q, xdot)

    loop(1, p, v, xs, data, W, Q, xdot)
    return min(_cpu(lambda: loop(number, p, v, xs, data, W, Q, xdot)) for _ in range(repeat)) / number * 1e6


def compare(args) -> int:
    """Run this script on the other tree and on this one, alternately, and print the ratios."""
    here = Path(__file__).resolve().parent.parent / "src"
    trees = [("other", args.other.resolve()), ("this", here)]
    rounds = {"other": [], "this": []}
    for r in range(args.rounds):
        for label, src in trees:
            with tempfile.TemporaryDirectory() as tmp:
                out = Path(tmp) / "rows.json"
                env = dict(os.environ, PYTHONPATH=str(src))
                cmd = [sys.executable, __file__, "--repeat", str(args.repeat), "--number", str(args.number),
                       "--strips", str(args.strips), "--json", str(out)]
                subprocess.run(cmd, env=env, check=True, stdout=subprocess.DEVNULL)
                rounds[label].append(json.loads(out.read_text()))
            print(f"# round {r + 1}, {label} ({src}): load average {rounds[label][-1]['load_average'][0]:.1f}")
    keys = ("generalized_force_us", "evaluate_us", "simulator_rhs_us", "kernel_cpu_us", "simulator_rhs_cpu_us")
    summary = []
    print(f"{'model':<14} " + " ".join(f"{k:>22}" for k in keys))
    for i, row in enumerate(rounds["this"][0]["rows"]):
        line = {"model": row["model"]}
        for k in keys:
            a = min(rr["rows"][i][k] for rr in rounds["other"])
            b = min(rr["rows"][i][k] for rr in rounds["this"])
            line[k] = {"other": a, "this": b, "ratio": b / a}
        summary.append(line)
        print(f"{row['model']:<14} " + " ".join(
            f"{line[k]['other']:7.2f} {line[k]['this']:6.2f} {line[k]['ratio']:5.2f}" for k in keys))
    print("# each column: other tree, this tree (minimum over the rounds, us), ratio this / other")
    if args.json is not None:
        args.json.write_text(json.dumps({"other": str(args.other), "rounds": rounds, "summary": summary}, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
