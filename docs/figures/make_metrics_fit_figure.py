"""Draw docs/figures/metrics_fit.png: the Wagner model's metrics fit to the Slow Hawk flight test.

Run from anywhere: ``python docs/figures/make_metrics_fit_figure.py`` (about 2
minutes on 2 cores). The paper's scenario with the Wagner model (20 strips);
free: the wing and tail lift scales (bounded to [0.5, 1.5], a physical range for
a lift-slope scale of a thin-airfoil model), Wagner's fast indicial coefficient
a2 (in [0, 1 − a1]) and its exponent b2 (default bounds); the reference is the
packaged ``slow_hawk_flight_test`` with the default 10 % uncertainty. Also writes
``metrics_fit.json`` beside the figure and prints the report.
"""

from __future__ import annotations

import json
from pathlib import Path

from ornithopter.plots import save_figure
from ornithopter.plots.identification import plot_metrics_fit
from ornithopter.scenario import default_scenario
from ornithopter.sysid.metrics_fit import fit_metrics

FREE = ["aero.wing_lift_scale", "aero.tail_lift_scale", "aero.a2", "aero.b2"]
BOUNDS = {"aero.wing_lift_scale": (0.5, 1.5), "aero.tail_lift_scale": (0.5, 1.5), "aero.a2": (0.0, 0.835)}


def main(out: Path = Path(__file__).resolve().parent) -> None:
    sc = default_scenario().replace(aero_model="wagner")
    fit = fit_metrics(sc, "slow_hawk_flight_test", FREE, bounds=BOUNDS, max_nfev=40)
    print(fit.summary())
    save_figure(plot_metrics_fit(fit), out / "metrics_fit", formats=("png",), dpi=110)
    (out / "metrics_fit.json").write_text(json.dumps(fit.to_dict(), indent=2) + "\n", encoding="utf-8")


if __name__ == "__main__":
    main()
