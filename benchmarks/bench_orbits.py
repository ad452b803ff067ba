"""Orbit families of the paper scenario: a continuation step against a cold trim per point, and the orbit search.

    python benchmarks/bench_orbits.py                      # a 12-point airspeed branch, 32-start search
    python benchmarks/bench_orbits.py --points 6 --starts 8 --json out.json

Timed in one warm process (the compiled kernels loaded by an untimed trim first):

* **cold trims**: ``trim(scenario at V)`` from the cycle-averaged guess, no Floquet
  multipliers, at each airspeed the branch visits (every other point, at most 6);
* **continuation**: ``continue_trim`` of the paper orbit in ``flight.airspeed`` upwards from
  5 m/s, ``--points`` points, no branch switching, no full multipliers; its wall time and
  one-period flights per point, minus the start's trim;
* **search**: ``find_trims`` with ``--starts`` starts (its orbits each trimmed with their full
  Floquet multipliers).

Printed and written (``--json``): wall times, one-period flights, and the ratio
continuation step / cold trim (the target is at most 1/3) together with the date, the
package's source folder, the branch's special points, the machine's core count and its
load average at the start and the end (other jobs slow every number alike, ratios less).
Flights counted are one-period integrations; their cost, not the wall time, is the
machine-independent figure.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=12, help="regular points of the branch (default 12)")
    ap.add_argument("--starts", type=int, default=32, help="starts of the search (default 32; 0 skips it)")
    ap.add_argument("--json", metavar="FILE", default=None, help="also write the numbers as JSON")
    args = ap.parse_args(argv)

    import ornithopter
    from ornithopter.families import continue_trim, find_trims
    from ornithopter.scenario import default_scenario
    from ornithopter.trim import trim

    load0 = os.getloadavg()[0]
    print(f"ornithopter from {os.path.dirname(ornithopter.__file__)}; {os.cpu_count()} cores, load {load0:.1f}",
          flush=True)
    sc = default_scenario()
    t = time.perf_counter()
    start = trim(sc, floquet=False)
    print(f"warm-up trim {time.perf_counter() - t:.1f} s", flush=True)

    t = time.perf_counter()
    branch = continue_trim(sc, "flight.airspeed", 3.0, 8.0, orbit=start, max_points=args.points, switch=False,
                           floquet=False)
    cont_wall = time.perf_counter() - t
    rows = [r for r in branch.rows if r["branch"] == 0]
    n_points = max(1, len(rows) - 1)
    cont_flights = branch.n_evaluations - start.n_evaluations
    speeds = sorted({round(r["flight.airspeed"], 6) for r in rows})[::2][:6]
    cold_wall, cold_flights, failed = [], [], 0
    for V in speeds:
        t = time.perf_counter()
        try:
            tr = trim(sc.replace(airspeed=V), floquet=False)
            cold_flights.append(tr.n_evaluations)
        except Exception:  # noqa: BLE001 - a cold start that finds no trim is counted, not fatal
            failed += 1
        cold_wall.append(time.perf_counter() - t)
    out = {
        "date_utc": time.strftime("%Y-%m-%d %H:%M", time.gmtime()), "source": os.path.dirname(ornithopter.__file__),
        "cores": os.cpu_count(), "load_average": load0, "points_each_way": args.points,
        "branch_points": len(rows), "branch_range": [rows[0]["flight.airspeed"], rows[-1]["flight.airspeed"]],
        "branch_stop_reason": branch.stop_reason,
        "special_points": [[b["type"], b["parameter_value"]] for b in branch.bifurcations],
        "continuation_wall_s": cont_wall, "continuation_s_per_point": cont_wall / n_points,
        "continuation_flights_per_point": cont_flights / n_points,
        "cold_trim_airspeeds": speeds, "cold_trim_failed": failed,
        "cold_trim_s_mean": sum(cold_wall) / len(cold_wall),
        "cold_trim_flights_mean": sum(cold_flights) / max(1, len(cold_flights)),
    }
    out["step_over_cold_trim_wall"] = out["continuation_s_per_point"] / out["cold_trim_s_mean"]
    out["step_over_cold_trim_flights"] = out["continuation_flights_per_point"] / max(1e-9, out["cold_trim_flights_mean"])
    print(f"continuation: {len(rows)} points to {out['branch_range'][1]:.3f} m/s, {out['continuation_s_per_point']:.2f} s "
          f"and {out['continuation_flights_per_point']:.1f} flights per point", flush=True)
    print(f"cold trim: {out['cold_trim_s_mean']:.2f} s and {out['cold_trim_flights_mean']:.1f} flights per point "
          f"({failed} failed); step / cold trim = {out['step_over_cold_trim_wall']:.2f} (wall), "
          f"{out['step_over_cold_trim_flights']:.2f} (flights)", flush=True)
    if args.starts:
        t = time.perf_counter()
        search = find_trims(sc, starts=args.starts)
        out.update(search_starts=args.starts, search_wall_s=time.perf_counter() - t, search_flights=search.n_evaluations,
                   search_orbits=len(search.orbits))
        print(f"search: {args.starts} starts, {len(search.orbits)} orbits, {out['search_wall_s']:.1f} s, "
              f"{search.n_evaluations} flights", flush=True)
    out["load_average_end"] = os.getloadavg()[0]
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
