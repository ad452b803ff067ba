"""``ornithopter linearize``: linear models about the trimmed orbit, and the autopilot's closed-loop multipliers."""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np

from .._files import atomic_path, atomic_write_text
from ._common import add_scenario_argument, scenario_from_args, bounded

#: This module's face is its command (``ornithopter --help``); it exports no Python API.
__all__: list[str] = []


def register(sub) -> None:
    p = sub.add_parser(
        "linearize", help="linear time-periodic and cycle-averaged models about the trimmed orbit",
        description="Trim a scenario, build the linear time-periodic model about its orbit (inputs: tail pitch and "
                    "roll commands, stroke amplitude, bias and frequency), design the periodic-LQR autopilot and "
                    "verify its closed-loop Floquet multipliers on the nonlinear simulator. Writes "
                    "linearization.json, ltp.npz, lti.npz and multipliers.png/.svg. Exit status: 0 done, 1 no trim "
                    "found, 2 bad input.")
    add_scenario_argument(p)
    p.add_argument("--output", metavar="DIR", default="out/linearize", help="output folder (default: out/linearize)")
    p.add_argument("--phases", type=bounded(16, 8192, integer=True), default=512, metavar="N",
                   help="phases per period of the tabulated model and Runge-Kutta steps (default 512)")
    p.add_argument("--quiet", action="store_true", help="no report")
    p.set_defaults(func=run)


def _pairs(z):
    return [[float(c.real), float(c.imag)] for c in z]


def run(args: argparse.Namespace) -> int:
    import sys

    from ..errors import InputError
    from ..results import prepare_output, result_set, to_json
    from ..linear import closed_loop_monodromy, design_autopilot, linearize
    from ..trim import TrimError, trim

    if args.phases < 16:
        raise InputError("--phases", args.phases, "must be an integer >= 16")
    sc = scenario_from_args(args)
    if sc.law != "partial_feedback_linearization":
        raise InputError("control.law", sc.law, "linearize needs partial_feedback_linearization", file=sc.file)
    if sc.aero_model in ("wagner", "delaurier"):
        raise InputError("aero.model", sc.aero_model, "linearize needs aerodynamics without lag states "
                         "(quasi_steady)", file=sc.file)
    if sc.aero_model == "none":
        raise InputError("aero.model", sc.aero_model, "linearize needs aerodynamics (quasi_steady): without them "
                         "no trimmed flight exists to linearize about", file=sc.file)
    if not sc.autopilot["inputs"]:
        raise InputError("autopilot.inputs", list(sc.autopilot["inputs"]), "linearize designs the autopilot on "
                         "these inputs: give at least one (e.g. tail_pitch, tail_roll, stroke_amplitude)",
                         file=sc.file)
    folder = prepare_output(args.output)
    try:
        tr = trim(sc, floquet=False)
    except TrimError as exc:
        print(f"ornithopter linearize: {exc} (nothing written to {folder})", file=sys.stderr)
        return 1
    setup = sc.setup(tr.parameters)
    model = linearize(setup, tr, n_phases=args.phases)
    ap_inputs = tuple(sc.autopilot["inputs"])
    idx = [model.inputs.index(u) for u in ap_inputs]
    sub = dataclasses.replace(model, B=model.B[:, :, idx], gamma=model.gamma[:, idx], inputs=ap_inputs,
                              input_spec=tuple(model.input_spec[i] for i in idx))
    autopilot, _, info = design_autopilot(setup, tr, inputs=ap_inputs, model=sub)
    closed, _ = closed_loop_monodromy(setup, tr, autopilot)
    with result_set(folder, "linearize", inputs={"scenario": sc.source}) as out:
        with atomic_path(out / "ltp.npz") as tmp:
            with open(tmp, "wb") as fh:
                model.to_npz(fh)
        A, B = model.lti_matrices()
        with atomic_path(out / "lti.npz") as tmp:
            with open(tmp, "wb") as fh:
                np.savez(fh, A=A, B=B, C=model.C, D=np.zeros((model.C.shape[0], B.shape[1])),
                         states=np.array(model.states), inputs=np.array(model.inputs), outputs=np.array(model.outputs))
        doc = {
            "scenario": sc.name,
            "states": list(model.states),
            "inputs": list(model.inputs),
            "outputs": list(model.outputs),
            "period_s": model.period,
            "phases": args.phases,
            "floquet_open": _pairs(model.multipliers),
            "floquet_open_modes": model.eigenstructure(),
            "floquet_closed": _pairs(closed),
            "floquet_closed_linear": _pairs(info["closed_loop_multipliers"]),
            "autopilot": {"design": "periodic LQR", "inputs": list(ap_inputs),
                          "max_closed_loop_modulus": float(np.max(np.abs(closed)))},
            "lti_eigenvalues": _pairs(np.linalg.eigvals(A)),
            "trim": tr.to_dict(),
        }
        atomic_write_text(out / "linearization.json", to_json(doc, indent=2) + "\n")
        from ..plots import save_figure
        from ..plots.control import plot_multipliers

        save_figure(plot_multipliers({"open loop": model.multipliers, "autopilot (nonlinear)": closed}),
                    out / "multipliers.png")
    out = folder
    if not args.quiet:
        print("Floquet multipliers, open loop (largest first; dominant state):")
        for mode in model.eigenstructure()[:8]:
            re, im = mode["multiplier"]
            print(f"  {re:+.6f} {im:+.6f}i   |mu| = {mode['modulus']:.6f}   {mode['dominant_state']}")
        print(f"with the autopilot (nonlinear simulator): largest |mu| = {np.max(np.abs(closed)):.4f}")
        print(f"wrote {out / 'linearization.json'}, ltp.npz, lti.npz, multipliers.png")
    return 0
