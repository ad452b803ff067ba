"""CPU time of the paper's 5 s flight and of the bare right-hand side, this tree against another, in turns.

    python benchmarks/bench_flight_cpu.py --other /tmp/base/src [--rounds 2] [--repeat 6] [--json FILE]

Each round runs, for each tree in turn (``--other`` first, a ``src`` folder
put first on ``PYTHONPATH`` of a fresh interpreter, then this tree), the
paper case exactly as ``ornithopter simulate`` integrates it: the default
scenario trimmed without Floquet multipliers, then the 5 s flight from the
trimmed state on the scenario's 2 ms output grid without recording (DOP853 at
rtol 1e-9, atol 1e-10, and at rtol 1e-7, atol 1e-9), timed by
``time.process_time`` (the minimum of ``--repeat`` flights), and the bare
compiled right-hand side at the trimmed state (``Simulator.time_rhs``,
30 000 evaluations, the minimum of 7, as CPU time). CPU time and minima make
the figures robust to other jobs on a shared machine; what counts is the
ratio of the two trees in the same round. ``--json FILE`` writes
``{"rounds": [{"tree", "round", "flight_cpu_s_rtol_1e-09", "real_time_factor_cpu_rtol_1e-09",
"nfev_rtol_1e-09", ... 1e-07 ..., "rhs_cpu_us", "load_average_start", "load_average_end"}],
"ratios": {...}}``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parents[1] / "src"

_CHILD = r"""
import json, os, sys, time
from ornithopter.scenario import default_scenario
from ornithopter.trim import trim

repeat = int(sys.argv[1])
sc = default_scenario()
tr = trim(sc, floquet=False)
setup = sc.setup(tr.parameters)
sim = setup.simulator()
y0 = sim.initial_state(tr.p0, tr.v0, 0.0)
out = {"load_average_start": list(os.getloadavg())}
for rtol, atol in ((1e-9, 1e-10), (1e-7, 1e-9)):
    best = float("inf")
    for _ in range(repeat):
        t0 = time.process_time()
        res = sim.run(y0, (0.0, 5.0), output_dt=sc.output_dt, rtol=rtol, atol=atol, method=setup.method,
                      envelope=setup.envelope(), record=False)
        best = min(best, time.process_time() - t0)
    out[f"flight_cpu_s_rtol_{rtol:g}"] = best
    out[f"real_time_factor_cpu_rtol_{rtol:g}"] = 5.0 / best
    out[f"nfev_rtol_{rtol:g}"] = int(res.nfev)
sim.time_rhs(0.01, y0, number=100)
best = float("inf")
for _ in range(7):
    t0 = time.process_time()
    sim.time_rhs(0.01, y0, number=30000)
    best = min(best, (time.process_time() - t0) / 30001 * 1e6)
out["rhs_cpu_us"] = best
out["load_average_end"] = list(os.getloadavg())
print(json.dumps(out))
"""


def one(src: Path, repeat: int) -> dict:
    """The figures of one tree (``src`` first on ``PYTHONPATH``), measured in a fresh interpreter."""
    env = dict(os.environ, PYTHONPATH=str(src))
    done = subprocess.run([sys.executable, "-c", _CHILD, str(repeat)], env=env, capture_output=True, text=True,
                          check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--other", type=Path, required=True, help="the other tree's src folder")
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--repeat", type=int, default=6, help="flights timed per tolerance (the minimum counts)")
    ap.add_argument("--json", metavar="FILE")
    args = ap.parse_args(argv)
    rows = []
    for r in range(1, args.rounds + 1):
        for name, src in (("other", args.other), ("this", HERE)):
            row = {"tree": name, "round": r, **one(src, args.repeat)}
            rows.append(row)
            print(f"{name:5} round {r}: rhs {row['rhs_cpu_us']:5.2f} us, flight rtol 1e-9 "
                  f"{row['real_time_factor_cpu_rtol_1e-09']:6.1f}x real time ({row['nfev_rtol_1e-09']} evaluations), "
                  f"rtol 1e-7 {row['real_time_factor_cpu_rtol_1e-07']:6.1f}x ({row['nfev_rtol_1e-07']})", flush=True)
    ratios = {}
    for r in range(1, args.rounds + 1):
        other, this = (next(x for x in rows if x["tree"] == t and x["round"] == r) for t in ("other", "this"))
        ratios[f"round {r} rhs this/other"] = round(this["rhs_cpu_us"] / other["rhs_cpu_us"], 3)
        for tol in ("1e-09", "1e-07"):
            ratios[f"round {r} flight speed-up rtol {tol}"] = round(
                other[f"flight_cpu_s_rtol_{tol}"] / this[f"flight_cpu_s_rtol_{tol}"], 3)
    for k, v in ratios.items():
        print(f"{k}: {v}")
    if args.json:
        Path(args.json).write_text(json.dumps({"rounds": rows, "ratios": ratios}, indent=1) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
