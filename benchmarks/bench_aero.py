"""Time the aerodynamic models on the default vehicle, alone and inside the full right-hand side.

Run: ``python benchmarks/bench_aero.py [--repeat 7] [--number 20000] [--strips 20] [--other SRC] [--rounds 2]
[--paper] [--json FILE]``.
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

With ``--paper`` a last row ("paper_qs") times the paper scenario's model
(trimmed incidence and twist gain, thin-airfoil slope, stall at 0.5 rad) and
its own simulator at the trimmed orbit's initial state (trimmed once, in this
tree, for every round).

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

if "--compile" in sys.argv:  # record Numba's compilations from the first import on
    from numba.core import event as _event

    _COMPILE_CPU: dict = {}

    class _CompileCPU(_event.Listener):
        """CPU seconds of each compilation (inclusive of the functions it compiles on the way)."""

        def __init__(self):
            self.start = {}

        def on_start(self, ev):
            self.start[id(ev.data["dispatcher"]), str(ev.data["args"])] = time.process_time()

        def on_end(self, ev):
            d = ev.data["dispatcher"]
            name = f"{d.py_func.__module__}.{d.py_func.__qualname__}"
            dt = time.process_time() - self.start.pop((id(d), str(ev.data["args"])))
            _COMPILE_CPU[name] = _COMPILE_CPU.get(name, 0.0) + dt

    _event.register("numba:compile", _CompileCPU())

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
    ap.add_argument("--paper", action="store_true",
                    help="add a row for the paper scenario's model (trimmed twist and incidence) at its trimmed state")
    ap.add_argument("--paper-state", type=Path, help=argparse.SUPPRESS)
    ap.add_argument("--compile", action="store_true",
                    help="instead: the compilation of the paper scenario's aerodynamics and right-hand side, in a "
                         "fresh process with an empty Numba cache (CPU seconds)")
    args = ap.parse_args(argv)
    if args.compile and os.environ.get("_BENCH_AERO_CHILD") is None:
        return compile_rounds(args)
    if args.compile:
        return compile_child(args)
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
    cases = [(name, cls(veh, n_strips=args.strips), p, v, veh, None) for name, cls in MODELS.items()]
    if args.paper or args.paper_state is not None:
        cases.append(_paper_case(args.paper_state))
    for name, m, p, v, veh, own_sim in cases:
        if dyn is not None and m.vehicle is not veh:
            dyn = Model(m.vehicle)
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

            sim = own_sim or Simulator(dyn, flapping_reference(veh, hold={"theta13": -0.3491}),
                                       PartialFeedbackLinearization(), forces=m)
            y = sim.pack(p, v, x) if own_sim is None else sim.initial_state(p, v, 0.0)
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


def _paper_state() -> dict:
    """The paper scenario's trim: parameters and the orbit's initial state."""
    from ornithopter.scenario import default_scenario
    from ornithopter.trim import trim

    tr = trim(default_scenario(), floquet=False)
    return {"parameters": {k: float(x) for k, x in tr.parameters.items()}, "p0": [float(x) for x in tr.p0],
            "v0": [float(x) for x in tr.v0]}


def _paper_case(path):
    """(name, model, p, v, vehicle, simulator) of the paper scenario's model and flight at its trimmed state."""
    from ornithopter.scenario import default_scenario

    st = json.loads(path.read_text()) if path is not None else _paper_state()
    setup = default_scenario().setup(st["parameters"])
    return "paper_qs", setup.aero, np.array(st["p0"]), np.array(st["v0"]), setup.vehicle, setup.simulator()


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


def compile_child(args) -> int:
    """In a fresh process with an empty cache: CPU time to the paper model's first force, to its first right-hand
    side, and Numba's compile CPU per function of the aerodynamics."""
    from ornithopter.scenario import default_scenario

    st = json.loads(args.paper_state.read_text())
    setup = default_scenario().setup(st["parameters"])
    p, v = np.array(st["p0"]), np.array(st["v0"])
    cpu_setup = time.process_time()
    setup.aero.generalized_force(0.0, p, v)
    setup.aero.evaluate(0.0, p, v)
    cpu_force = time.process_time()
    sim = setup.simulator()
    sim.time_rhs(0.0, sim.initial_state(p, v, 0.0), number=10)
    cpu_rhs = time.process_time()
    aero = {k: c for k, c in _COMPILE_CPU.items() if ".aero." in k}
    out = {"cpu_import_and_setup_s": cpu_setup, "cpu_to_first_force_and_evaluate_s": cpu_force,
           "cpu_to_first_rhs_s": cpu_rhs, "aero_compile_cpu_s": aero,
           "compile_cpu_s": _COMPILE_CPU, "load_average": list(os.getloadavg())}
    args.json.write_text(json.dumps(out, indent=1))
    return 0


def compile_rounds(args) -> int:
    """:func:`compile_child` for this tree and ``--other`` (if given), alternately, ``--rounds`` times."""
    here = Path(__file__).resolve().parent.parent / "src"
    trees = ([("other", args.other.resolve())] if args.other is not None else []) + [("this", here)]
    state = Path(tempfile.mkdtemp()) / "paper_state.json"
    state.write_text(json.dumps(_paper_state()))
    rounds = {label: [] for label, _ in trees}
    for r in range(args.rounds):
        for label, src in trees:
            with tempfile.TemporaryDirectory() as tmp:
                out = Path(tmp) / "compile.json"
                env = dict(os.environ, PYTHONPATH=str(src), NUMBA_CACHE_DIR=str(Path(tmp) / "cache"),
                           _BENCH_AERO_CHILD="1")
                subprocess.run([sys.executable, __file__, "--compile", "--paper-state", str(state), "--json", str(out)],
                               env=env, check=True, stdout=subprocess.DEVNULL)
                res = json.loads(out.read_text())
            rounds[label].append(res)
            top = {k.rsplit(".", 1)[-1]: round(c, 1) for k, c in res["aero_compile_cpu_s"].items()}
            print(f"# round {r + 1}, {label}: CPU to the first right-hand side {res['cpu_to_first_rhs_s']:.1f} s; "
                  f"aerodynamics compile CPU (inclusive) {top}")
    if args.json is not None:
        args.json.write_text(json.dumps({"other": str(args.other), "rounds": rounds}, indent=1))
    return 0


def compare(args) -> int:
    """Run this script on the other tree and on this one, alternately, and print the ratios."""
    here = Path(__file__).resolve().parent.parent / "src"
    trees = [("other", args.other.resolve()), ("this", here)]
    rounds = {"other": [], "this": []}
    extra = []
    if args.paper:
        state = Path(tempfile.mkdtemp()) / "paper_state.json"
        state.write_text(json.dumps(_paper_state()))
        extra = ["--paper-state", str(state)]
    for r in range(args.rounds):
        for label, src in trees:
            with tempfile.TemporaryDirectory() as tmp:
                out = Path(tmp) / "rows.json"
                env = dict(os.environ, PYTHONPATH=str(src))
                cmd = [sys.executable, __file__, "--repeat", str(args.repeat), "--number", str(args.number),
                       "--strips", str(args.strips), "--json", str(out)] + extra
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
