"""Compute the orbit family of the paper's scenario for docs/orbits.md: its figures and its tables.

Usage (from the repository root)::

    .venv/bin/python tools/orbit_docs.py                   # the search (32 starts) and the 3-8 m/s branch
    .venv/bin/python tools/orbit_docs.py --starts 8 --max-points 40 --output /tmp/orbit-docs

Writes ``figures/orbits.png``, ``figures/airspeed_branch.png``, ``figures/orbits.json`` and
``figures/airspeed_branch.json`` under the output folder (default docs/), and, with the
default folder, replaces the tables between the ``<!-- orbit-tables -->`` markers of
docs/orbits.md. The figures are those of ``ornithopter orbits`` and ``ornithopter continue``
(:mod:`ornithopter.plots.orbits`). About 5-15 minutes on a 2-core machine.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
START, END = "<!-- orbit-tables:start -->", "<!-- orbit-tables:end -->"


def _mu(z) -> str:
    z = complex(*z) if isinstance(z, (list, tuple)) else complex(z)
    return f"{z.real:+.3f}{z.imag:+.3f}i" if abs(z.imag) > 5e-4 else f"{z.real:+.3f}"


def orbit_table(orbits: list) -> str:
    """Markdown table of the orbits (orbits.json records)."""
    lines = ["| orbit | wing.incidence [rad] | wing.twist_gain [s] | u, w [m/s] | q [rad/s] | Θ [rad] | power [W] | "
             "altitude amp. [m] | heave vel. amp. [m/s] | heave acc. max [m/s²] | pitch amp. [rad] | "
             "pitch rate max [rad/s] | largest multipliers | stable | basin share |",
             "|" + "---|" * 15]
    for d in orbits:
        s, m, p = d["initial_state"], d["metrics"], d["parameters"]
        mus = sorted(d["floquet_multipliers"], key=lambda z: -abs(complex(*z)))[:4]
        lines.append(f"| {d['orbit']} | {p['wing.incidence']:.4f} | {p['wing.twist_gain']:.4f} | {s['u']:.3f}, "
                     f"{s['w']:.3f} | {s['q']:.3f} | {s['pitch']:.4f} | {d['mean_joint_power_W']:.3f} | "
                     f"{m['altitude_amplitude_m']:.4f} | {m['heave_velocity_amplitude_m_s']:.3f} | "
                     f"{m['heave_acceleration_max_m_s2']:.2f} | {m['pitch_amplitude_rad']:.4f} | "
                     f"{m['pitch_rate_max_rad_s']:.3f} | {', '.join(_mu(z) for z in mus)} | "
                     f"{'yes' if d['stable'] else 'no'} | {d['basin_share']:.2f} |")
    return "\n".join(lines)


def bifurcation_table(doc: dict) -> str:
    """Markdown table of a branch's special points (bifurcations.json)."""
    if not doc["bifurcations"]:
        return "No special point along the branch."
    lines = ["| type | airspeed [m/s] | branch, leg | critical multiplier | wing.incidence [rad] | wing.twist_gain [s] | "
             "Θ [rad] | largest full multipliers |", "|---|---|---|---|---|---|---|---|"]
    for b in doc["bifurcations"]:
        full = b["floquet_multipliers"]
        full = "—" if full is None else ", ".join(_mu(z) for z in sorted(full, key=lambda z: -abs(complex(*z)))[:3])
        lines.append(f"| {b['type'].replace('_', ' ')} | {b['parameter_value']:.4f} | {b['branch']}, {b['leg']} | "
                     f"{_mu(b['multiplier'])} | {b['parameters']['wing.incidence']:.4f} | "
                     f"{b['parameters']['wing.twist_gain']:.4f} | {b['state']['pitch']:.4f} | {full} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--starts", type=int, default=32)
    ap.add_argument("--max-points", type=int, default=100)
    ap.add_argument("--output", type=Path, default=DOCS)
    args = ap.parse_args(argv)
    sys.path.insert(0, str(ROOT / "src"))
    from ornithopter.families import continue_trim, find_trims
    from ornithopter.plots import save_figure
    from ornithopter.plots.orbits import plot_branch, plot_orbits
    from ornithopter.results import to_json
    from ornithopter.scenario import default_scenario

    sc = default_scenario()
    fig_dir = args.output / "figures"
    fig_dir.mkdir(parents=True, exist_ok=True)
    search = find_trims(sc, starts=args.starts, progress=True)
    orbits = [{"orbit": k, **d} for k, d in enumerate(search.to_dicts())]
    (fig_dir / "orbits.json").write_text(to_json({"starts": search.n_starts, "wall_time_s": search.wall_time,
                                                  "flights": search.n_evaluations, "orbits": orbits}, indent=1) + "\n")
    save_figure(plot_orbits(search), fig_dir / "orbits.png", formats=("png",))
    branch = continue_trim(sc, "flight.airspeed", 3.0, 8.0, progress=True, max_points=args.max_points)
    doc = {"complete": branch.complete, "stop_reason": branch.stop_reason, "bifurcations": branch.bifurcations,
           "points": len(branch.rows), "flights": branch.n_evaluations, "wall_time_s": branch.wall_time}
    (fig_dir / "airspeed_branch.json").write_text(to_json(doc, indent=1) + "\n")
    save_figure(plot_branch(branch, "pitch_amplitude_rad"), fig_dir / "airspeed_branch.png", formats=("png",))
    tables = (f"{START}\n\n{len(orbits)} orbits from {search.n_starts} starts ({search.n_evaluations} one-period "
              f"flights, {search.wall_time:.0f} s), sorted by mean joint power:\n\n{orbit_table(orbits)}\n\n"
              f"Special points of the airspeed branch from 3 to 8 m/s ({len(branch.rows)} points, "
              f"{'complete' if branch.complete else 'stopped early: ' + str(branch.stop_reason)}):\n\n"
              f"{bifurcation_table(doc)}\n\n{END}")
    print(tables)
    if args.output == DOCS:
        page = DOCS / "orbits.md"
        text = page.read_text()
        text = re.sub(re.escape(START) + ".*?" + re.escape(END), lambda _: tables, text, flags=re.S)
        page.write_text(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
