"""The paper's trimmed straight-and-level flight through the Python API.

Trims the default scenario (modified Slow Hawk, quasi-steady aerodynamics,
4.7 Hz, 5 m/s, tail at -0.3491 rad), flies it, prints the trim and a few
summary metrics, and writes the figures, the trajectory and summary.json.

Run: ``python examples/paper_flight.py [OUTPUT_DIR] [--duration S]``
(default output: a new temporary folder, printed at the end).
"""

import argparse
import tempfile
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from ornithopter.flight import fly  # noqa: E402
from ornithopter.outputs import save_flight  # noqa: E402
from ornithopter.scenario import default_scenario  # noqa: E402

ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("output", nargs="?", help="output folder (default: a new temporary folder)")
ap.add_argument("--duration", type=float, default=5.0, help="simulated time after trim [s]")
args = ap.parse_args()
out = Path(args.output) if args.output else Path(tempfile.mkdtemp(prefix="paper_flight_"))
out.mkdir(parents=True, exist_ok=True)

scenario = default_scenario()                      # the packaged paper_level_flight.toml
run = fly(scenario, duration=args.duration)        # trim (with Floquet multipliers), then simulate

tr = run.trim
print(f"trim: {tr.parameters}, pitch {tr.pitch:.4f} rad, residual {tr.residual:.1e}, stable: {tr.stable}")
print(f"largest Floquet multiplier modulus: {abs(tr.floquet_multipliers[0]):.3f}")
s = run.summary()
for key in ("mean_airspeed_m_s", "mean_climb_rate_m_s", "altitude_amplitude_m", "pitch_amplitude_rad",
            "wing_tracking_error_max_rad", "lateral_state_max"):
    print(f"{key:32s} {s[key]: .4g}")

paths = save_flight(run, out)  # trajectory.csv/.npz, summary.json, flight path and state-history figures

res = run.result               # a SimResult: arrays (res.t, res.p, res.v, res.euler, ...), .to_pandas(), .save()
df = res.to_pandas()           # one column per named quantity, indexed by time [s]
last = df.index >= df.index[-1] - 2 / scenario.frequency
print(f"{len(df)} samples; over the last two flap cycles the right wing needs "
      f"{df['theta11_torque_Nm'][last].abs().max():.2f} N m peak and {df['theta11_power_W'][last].mean():.2f} W mean")

fig, (ax1, ax2) = plt.subplots(2, 1, sharex=True, figsize=(7, 4.5))
ax1.plot(df.index, df["theta11_torque_Nm"])
ax1.set_ylabel("wing torque [N m]")
ax2.plot(df.index, df["theta11_power_W"])
ax2.set_ylabel("wing power [W]")
ax2.set_xlabel("time [s]")
fig.savefig(out / "wing_motor.png", dpi=120)
plt.close("all")
print(f"wrote {', '.join(sorted(p.name for p in paths.values()))} and wing_motor.png to {out}")
