"""Time the paper's trimmed flight: trim, the 5 s simulation, the right-hand side, and a MuJoCo peer.

Run: ``python benchmarks/bench_simulation.py [--duration 5] [--mujoco-dt 1e-3 1e-4] [--no-mujoco] [--json FILE]``.

Rows, all measured in one run on one core:

* **trim** of the paper scenario (``ornithopter.trim.trim``, Floquet
  multipliers off and, separately, their cost), for the default law
  (partial feedback linearization, DOP853) and for ``law = "computed_torque"``
  (the paper's eq 13 with its default gains kp = 2.5e6, kd = 3.2e3, LSODA);
* **simulation** of ``--duration`` seconds from the trimmed orbit, exactly
  as ``ornithopter simulate`` integrates it: wall time of the integration,
  real-time factor (simulated time / wall time), right-hand-side evaluations,
  microseconds per evaluation inside the integrator (wall / evaluations,
  solver overhead included), per bare call of ``Simulator.rhs``, and their
  ratio (the share of the integration spent in the right-hand side);
* **tolerance**: the default law at looser tolerances, with the largest
  fuselage-position and pitch deviation from the default (rtol 1e-9) run;
* **batch**: ``--batch`` flights of ``--batch-duration`` s from perturbed
  trimmed states by :func:`ornithopter.sim.simulate_many` on all cores, and
  the same flights one after the other on one core;
* **peer**: the same five-body tree as a MuJoCo model (free joint, four
  hinges, inertias from ``ornithopter.kinematics.tree_arrays``; its mass
  matrix is checked against ours), without aerodynamics, flapping by
  position servos (natural frequency 1000 rad/s on the joint inertia felt with
  the base free) with rate and acceleration feed-forward, integrated
  with RK4 at each ``--mujoco-dt`` (a divisor of 0.01 s, the comparison grid) by ``mujoco.rollout`` (in C, no Python per
  step); beside it our simulator on the same tree without aerodynamics
  (joints exactly on the reference, DOP853, rtol 1e-9), with the largest
  difference between the two trajectories.

No figure is asserted anywhere; the results go to stdout (and to
``--json FILE`` when given).
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import time

import numpy as np
from _timing import per_call_us

from ornithopter.control import PartialFeedbackLinearization
from ornithopter.flight import fly
from ornithopter.kinematics import tree_arrays
from ornithopter.rotations import euler_from_quat, matrix_to_quat, quat_to_matrix
from ornithopter.scenario import default_scenario
from ornithopter.sim import Simulator, simulate_many
from ornithopter.trim import floquet_multipliers, trim


def rhs_us(sim, y, number: int = 20000, repeat: int = 5) -> float:
    """Median microseconds per evaluation of the right-hand side at state ``y``.

    The compiled right-hand side is timed in a compiled loop (what the
    integrator pays per evaluation); a Python one by calls of ``sim.rhs``.
    """
    if sim.compiled:
        return float(np.median([sim.time_rhs(0.01, y, number=number) for _ in range(repeat)])) * 1e6
    return per_call_us(lambda: sim.rhs(0.01, y), number, repeat)


def simulate_trimmed(scenario, tr, duration, *, rtol=None, atol=None):
    """Integrate ``duration`` s from a trim exactly as :func:`ornithopter.flight.fly` does."""
    setup = scenario.setup(tr.parameters)
    sim = setup.simulator()
    y0 = sim.initial_state(tr.p0, tr.v0, 0.0)
    res = sim.run(y0, (0.0, duration), output_dt=scenario.output_dt, rtol=rtol or scenario.rtol,
                  atol=atol or scenario.atol, method=setup.method, envelope=setup.envelope(), record=False)
    return sim, y0, res


def law_rows(scenario, duration, label):
    t0 = time.perf_counter()
    tr = trim(scenario, floquet=False)
    t_trim = time.perf_counter() - t0
    t0 = time.perf_counter()
    floquet_multipliers(scenario, tr.parameters, tr.p0, tr.v0)
    t_floquet = time.perf_counter() - t0
    sim, y0, res = simulate_trimmed(scenario, tr, duration)
    row = {
        "law": label, "method": scenario.setup(tr.parameters).method, "trim_s": t_trim,
        "trim_periods": tr.n_evaluations, "trim_residual": tr.residual, "floquet_s": t_floquet,
        "sim_wall_s": res.wall_time, "real_time_factor": duration / res.wall_time, "rhs_evaluations": res.nfev,
        "us_per_rhs_in_solver": res.wall_time / res.nfev * 1e6, "us_per_rhs_bare": rhs_us(sim, y0),
        "status": res.status,
    }
    row["rhs_share"] = row["us_per_rhs_bare"] / row["us_per_rhs_in_solver"]
    return row, tr, res


def batch_row(scenario, tr, flights: int, duration: float) -> dict:
    """``flights`` flights from perturbed trimmed states: simulate_many on all cores vs one core."""
    setup = scenario.setup(tr.parameters)
    sim = setup.simulator()
    rng = np.random.default_rng(0)
    jobs = []
    for _ in range(flights):
        p0, v0 = tr.p0.copy(), tr.v0.copy()
        v0[:3] += rng.normal(scale=0.05, size=3)  # gust-like velocity perturbation
        jobs.append((sim, sim.initial_state(p0, v0, 0.0), (0.0, duration)))
    opts = dict(output_dt=scenario.output_dt, rtol=scenario.rtol, atol=scenario.atol, envelope=setup.envelope(),
                record=False)
    simulate_many(jobs[:2], **opts)  # warm-up
    t0 = time.perf_counter()
    res = simulate_many(jobs, **opts)
    wall = time.perf_counter() - t0
    t0 = time.perf_counter()
    simulate_many(jobs, workers=1, **opts)
    single = time.perf_counter() - t0
    return {"flights": flights, "cores": os.cpu_count(), "wall_s": wall, "single_core_wall_s": single,
            "duration_s": duration, "completed": sum(r.completed for r in res)}


def mujoco_model(vehicle, *, dt: float, omega_n: float, m_joint):
    """MJCF of the vehicle's tree with position servos on the joints (gains from ``m_joint`` [kg m^2])."""
    import mujoco

    t = tree_arrays(vehicle)
    g = 9.80665

    def f(*xs):
        return " ".join(repr(float(x)) for x in xs)

    def inertial(b):
        I = t.inertia[b]
        return (f'<inertial pos="{f(*t.com[b])}" mass="{f(t.mass[b])}" '
                f'fullinertia="{f(I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2])}"/>')

    children = {b: [c for c in range(t.nb) if t.parent[c] == b] for b in range(t.nb)}

    def body(b):
        q = matrix_to_quat(t.R0[b])
        inner = inertial(b) + (f'<joint name="j{b}" type="hinge" axis="{f(*t.axis[b])}" '
                               f'limited="false"/>')
        inner += "".join(body(c) for c in children[b])
        return f'<body name="b{b}" pos="{f(*t.origin[b])}" quat="{f(*q)}">{inner}</body>'

    root = f'<body name="b0"><freejoint name="root"/>{inertial(0)}{"".join(body(c) for c in children[0])}</body>'
    acts = "".join(f'<position joint="j{b}" kp="{f(m_joint[b - 1] * omega_n ** 2)}" '
                   f'kv="{f(2.0 * m_joint[b - 1] * omega_n)}" ctrllimited="false"/>' for b in range(1, t.nb))
    xml = (f'<mujoco><option timestep="{f(dt)}" integrator="RK4" gravity="0 0 {f(g)}">'
           f'<flag contact="disable" constraint="disable"/></option>'
           f'<worldbody>{root}</worldbody><actuator>{acts}</actuator></mujoco>')
    return mujoco.MjModel.from_xml_string(xml)


def peer_rows(scenario, tr, duration, dts, omega_n=1000.0):
    """Our flapping tree without aerodynamics vs the same tree in MuJoCo at time steps ``dts``."""
    import mujoco
    import mujoco.rollout

    setup = scenario.setup(tr.parameters)
    model, ref, veh = setup.model, setup.reference, setup.vehicle
    # the trimmed state is symmetric up to rounding (left and right wing angles differ by ~1e-14): the joints
    # are put exactly on the reference and lateral entries below 1e-12 set to zero, since the MuJoCo model's
    # stiff tail-roll servo grows such a lateral seed into a divergence at these steps
    p0, v0 = np.where(np.abs(tr.p0) < 1e-12, 0.0, tr.p0), np.where(np.abs(tr.v0) < 1e-12, 0.0, tr.v0)
    th, thd, _ = ref(0.0)
    p0[7:], v0[6:] = th, thd
    ours = Simulator(model, ref, PartialFeedbackLinearization())
    y0 = ours.initial_state(p0, v0, 0.0)
    ours.run(y0, (0.0, 0.05), envelope=None, record=False)  # warm-up
    res = ours.run(y0, (0.0, duration), output_dt=0.01, rtol=1e-9, atol=1e-10, envelope=None, record=False)
    out = {"ours_sim_wall_s": res.wall_time, "ours_real_time_factor": duration / res.wall_time,
           "ours_rhs_evaluations": res.nfev, "ours_us_per_rhs_in_solver": res.wall_time / res.nfev * 1e6,
           "ours_us_per_rhs_bare": rhs_us(ours, y0), "mujoco_version": mujoco.__version__,
           "servo_omega_n_rad_s": omega_n, "mujoco": []}

    # servo gains on the joint inertia felt with the base free: the Schur complement M_jj - M_jb M_bb^-1 M_bj
    M0 = model.mass_matrix(p0)
    m_joint = np.diag(M0[6:, 6:] - M0[6:, :6] @ np.linalg.solve(M0[:6, :6], M0[:6, 6:]))
    kp, kv = m_joint * omega_n ** 2, 2 * m_joint * omega_n
    amp, w, bias, ph = ref.amplitude, 2 * np.pi * ref.frequency, ref.bias, ref.phase
    wing = veh.joint_index(veh.stroke.joints[0])
    qvel0 = v0.copy()
    qvel0[:3] = quat_to_matrix(p0[3:7]) @ v0[:3]
    for dt in dts:
        mjm = mujoco_model(veh, dt=dt, omega_n=omega_n, m_joint=m_joint)
        d = mujoco.MjData(mjm)
        if "mass_matrix_rel_diff" not in out:
            # the same tree: M_ours = T^T M_mj T with T = diag(R, 1, 1), at a random state
            rng = np.random.default_rng(1)
            eta = rng.normal(size=4)
            eta /= np.linalg.norm(eta)
            p = np.concatenate([rng.normal(size=3), eta, rng.uniform(-0.6, 0.6, model.n)])
            d.qpos[:] = p
            mujoco.mj_forward(mjm, d)
            Mmj = np.zeros((mjm.nv, mjm.nv))
            mujoco.mj_fullM(mjm, d, Mmj)
            T = np.eye(mjm.nv)
            T[:3, :3] = quat_to_matrix(eta)
            Mo = model.mass_matrix(p)
            out["mass_matrix_rel_diff"] = float(np.abs(T.T @ Mmj @ T - Mo).max() / np.abs(Mo).max())
        nstep = int(round(duration / dt))
        arg = np.outer(dt * (np.arange(nstep) + 0.5), w) + ph  # set point held over a step: its mid-point value
        ctrl = bias + amp * np.sin(arg) + (kv * amp * w * np.cos(arg) - m_joint * amp * w * w * np.sin(arg)) / kp
        d.qpos[:], d.qvel[:] = p0, qvel0
        d.time = 0.0
        spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
        state0 = np.empty(mujoco.mj_stateSize(mjm, spec))
        mujoco.mj_getState(mjm, d, state0, spec)
        mujoco.rollout.rollout(mjm, d, state0[None, :], ctrl[None, :100])  # warm-up
        t0 = time.perf_counter()
        states, _ = mujoco.rollout.rollout(mjm, d, state0[None, :], ctrl[None])
        mj_wall = time.perf_counter() - t0
        states = np.array(states[0])  # (a copy) FULLPHYSICS = [time, qpos, qvel, ...]; row k is the state after step k
        t_mj = states[:, 0]
        qpos = states[:, 1:1 + mjm.nq]
        d.qpos[:], d.qvel[:] = p0, qvel0
        n_fwd = 20000
        t0 = time.perf_counter()
        for _ in range(n_fwd):
            mujoco.mj_forward(mjm, d)
        fwd_us = (time.perf_counter() - t0) / n_fwd * 1e6
        k_mj = np.rint(res.t / dt).astype(int) - 1  # MuJoCo rows at our output times
        ok = k_mj >= 0
        assert np.allclose(t_mj[k_mj[ok]], res.t[ok])
        dpos = np.abs(qpos[k_mj[ok], :3] - res.p[ok, :3]).max()
        pitch_mj = np.array([euler_from_quat(q)[1] for q in qpos[k_mj[ok], 3:7]])
        dpitch = np.abs(pitch_mj - res.euler[ok, 1]).max()
        th_ref = bias[wing] + amp[wing] * np.sin(w[wing] * t_mj + ph[wing])
        out["mujoco"].append({
            "dt_s": dt, "steps": nstep, "wall_s": mj_wall, "real_time_factor": duration / mj_wall,
            "us_per_step": mj_wall / nstep * 1e6, "us_per_forward_in_rollout": mj_wall / (4 * nstep) * 1e6,
            "us_per_mj_forward_python": fwd_us, "wing_tracking_error_rad": float(np.abs(qpos[:, 7 + wing] - th_ref).max()),
            "max_position_diff_m": float(dpos), "max_pitch_diff_rad": float(dpitch),
        })
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=5.0, help="simulated time after trim [s]")
    ap.add_argument("--mujoco-dt", type=float, nargs="+", default=[1e-3, 2.5e-4, 1e-4], help="MuJoCo RK4 time steps [s]")
    ap.add_argument("--no-mujoco", action="store_true", help="skip the MuJoCo peer")
    ap.add_argument("--json", metavar="FILE", help="also write the figures as JSON")
    ap.add_argument("--batch", type=int, default=200, help="flights of the batch row (0 skips it)")
    ap.add_argument("--batch-duration", type=float, default=5.0, help="simulated time of each batch flight [s]")
    args = ap.parse_args(argv)
    D = args.duration
    print(f"# {datetime.date.today()}, {platform.platform()}, Python {platform.python_version()}, "
          f"{os.cpu_count()} cpus, {platform.processor() or platform.machine()}")
    sc = default_scenario()
    fly(sc.replace(duration=0.05), do_trim=False)  # warm-up: load compiled kernels
    out = {"date": str(datetime.date.today()), "platform": platform.platform(), "duration_s": D, "laws": []}

    print(f"# paper scenario, {D:g} s after trim, integration as `ornithopter simulate` (rtol {sc.rtol:g}, "
          f"atol {sc.atol:g}, output every {sc.output_dt:g} s)")
    hdr = (f"{'law':<32} {'method':<7} {'trim s':>7} {'periods':>7} {'Floquet s':>9} {'sim s':>6} {'x real':>7} "
           f"{'RHS calls':>9} {'us/RHS solver':>13} {'us/RHS bare':>11} {'RHS share':>9}")
    print(hdr)
    ct = sc.replace(law="computed_torque", kp=2.5e6, kd=3.2e3)
    tr_pfl = res_pfl = None
    for label, scen in (("partial_feedback_linearization", sc), ("computed_torque", ct)):
        row, tr, res = law_rows(scen, D, label)
        if tr_pfl is None:
            tr_pfl, res_pfl = tr, res
        out["laws"].append(row)
        print(f"{label:<32} {row['method']:<7} {row['trim_s']:7.2f} {row['trim_periods']:7d} {row['floquet_s']:9.2f} "
              f"{row['sim_wall_s']:6.2f} {row['real_time_factor']:7.2f} {row['rhs_evaluations']:9d} "
              f"{row['us_per_rhs_in_solver']:13.1f} {row['us_per_rhs_bare']:11.1f} {row['rhs_share']:9.2f}")

    print("# default law at looser tolerances (deviation from the rtol 1e-9 run over the whole flight)")
    print(f"{'rtol':>6} {'atol':>6} {'sim s':>6} {'x real':>7} {'RHS calls':>9} {'max |dr| m':>11} {'max |dTheta| rad':>16}")
    out["tolerances"] = []
    for rtol, atol in ((1e-7, 1e-9), (1e-6, 1e-8)):
        _, _, r = simulate_trimmed(sc, tr_pfl, D, rtol=rtol, atol=atol)
        n = min(r.t.size, res_pfl.t.size)
        dr = float(np.abs(r.p[:n, :3] - res_pfl.p[:n, :3]).max())
        dth = float(np.abs(r.euler[:n, 1] - res_pfl.euler[:n, 1]).max())
        out["tolerances"].append({"rtol": rtol, "atol": atol, "sim_wall_s": r.wall_time,
                                  "real_time_factor": D / r.wall_time, "rhs_evaluations": r.nfev,
                                  "max_position_dev_m": dr, "max_pitch_dev_rad": dth})
        print(f"{rtol:6.0e} {atol:6.0e} {r.wall_time:6.2f} {D / r.wall_time:7.2f} {r.nfev:9d} {dr:11.2e} {dth:16.2e}")

    if args.batch:
        out["batch"] = batch_row(sc, tr_pfl, args.batch, args.batch_duration)
        b = out["batch"]
        print(f"# batch: {b['flights']} flights of {args.batch_duration:g} s, simulate_many on {b['cores']} cores "
              f"{b['wall_s']:.2f} s, one after the other on one core {b['single_core_wall_s']:.2f} s "
              f"(throughput x{b['single_core_wall_s'] / b['wall_s']:.2f}); {b['completed']} completed")

    if not args.no_mujoco:
        try:
            import mujoco  # noqa: F401
        except ImportError:
            print("# MuJoCo peer skipped: pip install mujoco")
        else:
            pr = peer_rows(sc, tr_pfl, D, args.mujoco_dt)
            out["peer"] = pr
            print(f"# peer: the same tree without aerodynamics, {D:g} s flapping from the trimmed state "
                  f"(MuJoCo {pr['mujoco_version']}; mass matrices agree to {pr['mass_matrix_rel_diff']:.1e} relative)")
            print(f"{'':<34} {'wall s':>7} {'x real':>7} {'dyn. evals':>10} {'us/eval':>8} {'wing err rad':>12} "
                  f"{'max |dr| m':>10} {'max |dTheta|':>12} {'wall ours/peer':>14}")
            print(f"{'ours (PFL, DOP853, rtol 1e-9)':<34} {pr['ours_sim_wall_s']:7.3f} {pr['ours_real_time_factor']:7.2f} "
                  f"{pr['ours_rhs_evaluations']:10d} {pr['ours_us_per_rhs_in_solver']:8.2f} {'0 (exact)':>12}"
                  f"   (bare rhs call {pr['ours_us_per_rhs_bare']:.2f} us)")
            for m in pr["mujoco"]:
                print(f"{'MuJoCo (servos, RK4, dt ' + format(m['dt_s'], 'g') + ' s)':<34} {m['wall_s']:7.3f} "
                      f"{m['real_time_factor']:7.2f} {4 * m['steps']:10d} {m['us_per_forward_in_rollout']:8.2f} "
                      f"{m['wing_tracking_error_rad']:12.1e} {m['max_position_diff_m']:10.1e} "
                      f"{m['max_pitch_diff_rad']:12.1e} {pr['ours_sim_wall_s'] / m['wall_s']:14.2f}")
            print(f"# mj_forward called from Python: {pr['mujoco'][0]['us_per_mj_forward_python']:.2f} us; "
                  f"per evaluation ours (in solver) / MuJoCo (in rollout): "
                  f"{pr['ours_us_per_rhs_in_solver'] / pr['mujoco'][0]['us_per_forward_in_rollout']:.1f}")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(out, fh, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
