"""Step rate of the learning environments, single and vectorised, beside one uninterrupted run of the same flight.

    python benchmarks/bench_envs.py [--json] [--steps 2000] [--repeats 3]

Measures on ``Ornithopter/LevelFlight-v0`` (50 Hz control, the paper's trimmed flight):

* ``single``: ``env.step`` calls per second under the LQR expert (the policy's time excluded,
  and included), and the real-time factor (steps/s × control period); also per second of the
  thread's own CPU time (``steps_per_cpu_s``: the rate per core, which other jobs on a shared
  machine disturb less than the wall-clock rate);
* ``one_run``: :meth:`ornithopter.sim.Simulator.run` over the same flight time with the env's
  tolerances (the integration alone, no control steps) — the ratio says what stepping costs
  (also in CPU time);
* ``vector``: :class:`ornithopter.envs.OrnithopterVectorEnv` steps per second (all flights
  together, the LQR expert's actions, the policy's time excluded) with 1 thread and with one
  thread per core, and their ratio.

* ``single.python_us_per_step``: the environment's own Python per step (the steps of
  ``gym.make``'s wrapped env with the compiled integration replaced by a no-op that moves the
  clock; thread CPU time, µs);
* ``gil_check``: the speed of a pure-Python counting thread while the main thread integrates,
  over its speed alone (about the Python share of a step, ~0.1, if the compiled call held the GIL);
* ``vector.stepper_only``: the same flights' compiled integrations alone (``Stepper.advance``
  in a pool of threads, no environment Python): the ceiling of the threads' speedup on this
  machine at this moment. The vector and bare figures of 1 thread and of one thread per core
  are taken in turns, repeat after repeat, so that they see the same moments of a shared
  machine's load; ``speedup_per_repeat`` holds each repeat's own ratio.

Each figure is the best of ``--repeats`` (the machine may be shared: the best is the least
disturbed); the vector figures also give the median and the minimum of the repeats, and the
JSON records the machine's load average at the start and at the end.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time

import numpy as np


def _best(fn, repeats):
    return max(fn() for _ in range(repeats))


def _spread(fn, repeats):
    """best, median and minimum of ``repeats`` runs of ``fn`` (rates: higher is better)."""
    rates = [fn() for _ in range(repeats)]
    return {"best": max(rates), "median": float(np.median(rates)), "min": min(rates), "all": rates}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--json", action="store_true", help="print one JSON document")
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--num-envs", type=int, default=4)
    args = ap.parse_args(argv)

    import gymnasium as gym

    from ornithopter.envs import OrnithopterVectorEnv, make_policy

    load = os.getloadavg() if hasattr(os, "getloadavg") else None
    env = gym.make("Ornithopter/LevelFlight-v0", episode_time=1e6)
    base = env.unwrapped
    zero = np.zeros(env.action_space.shape, np.float32)
    lqr = make_policy("lqr", env)
    env.reset(seed=0)
    for _ in range(20):
        env.step(zero)   # compile and warm up

    def single(policy, include_policy, clock=time.perf_counter):
        def run():
            obs, _ = env.reset(seed=1)
            spent = 0.0
            t_all = clock()
            for _ in range(args.steps):
                a = policy(obs) if policy is not None else zero
                t0 = clock()
                obs, r, term, trunc, _ = env.step(a)
                spent += clock() - t0
                if term or trunc:
                    obs, _ = env.reset()
            return args.steps / ((clock() - t_all) if include_policy else spent)
        return run

    single_spread = _spread(single(lqr, False), args.repeats)
    env_only = single_spread["best"]
    with_lqr = _best(single(lqr, True), args.repeats)
    env_cpu = _spread(single(lqr, False, time.thread_time), args.repeats)

    # the environment's own Python per step: the same steps with the compiled integration replaced by a
    # no-op that only moves the clock (thread CPU time, so other jobs on the machine hardly disturb it)
    def python_per_step():
        st = base._stepper
        real = st._integrate

        def noop(refresh, t_end, *rest):
            st._st[0] = t_end
            return 0

        env.reset(seed=1)
        a = lqr(env.reset(seed=1)[0])
        st._integrate = noop
        try:
            t0 = time.thread_time()
            for _ in range(args.steps):
                env.step(a)
            return (time.thread_time() - t0) / args.steps * 1e6
        finally:
            st._integrate = real
            env.reset(seed=1)

    py_us = sorted(python_per_step() for _ in range(args.repeats))

    sim = base._sim
    y0 = base.flight.trim.initial_state(sim)
    span = args.steps * base.dt

    def one_run(clock=time.perf_counter):
        t0 = clock()
        sim.run(y0, (0.0, span), output_dt=base.dt, rtol=base.rtol, atol=base.atol, record=False, envelope=None)
        return args.steps / (clock() - t0)

    run_rate = _best(one_run, args.repeats)
    run_cpu = _best(lambda: one_run(time.thread_time), args.repeats)

    # does the compiled call release the GIL? A pure-Python counter thread's speed while this thread
    # integrates, over its speed alone: about the Python share of a step (~0.1) if the GIL were held
    import threading

    def counter_rate(work):
        stop, out = threading.Event(), []

        def count():
            n = 0
            while not stop.is_set():
                n += 1
            out.append(n)

        th = threading.Thread(target=count)
        th.start()
        t0 = time.perf_counter()
        if work:
            st = base._stepper
            t = st.t
            for k in range(1, 201):
                st.advance(t + k * base.dt)
        else:
            time.sleep(0.2)
        elapsed = time.perf_counter() - t0
        stop.set()
        th.join()
        return out[0] / elapsed

    env.reset(seed=2)
    gil = [counter_rate(True) / counter_rate(False) for _ in range(args.repeats)]

    cores = os.cpu_count() or 1
    from concurrent.futures import ThreadPoolExecutor

    # the 1-thread and all-core figures are taken in turns, repeat by repeat, so that both see the same
    # moments of a shared machine's load; each repeat's ratios are recorded too
    runners, closers = {}, []
    for workers in sorted({1, cores}):
        vec = OrnithopterVectorEnv(args.num_envs, "level_flight", episode_time=1e6, workers=workers)
        experts = [make_policy("lqr", e) for e in vec.envs]
        state = {"obs": vec.reset(seed=0)[0]}
        per = max(1, args.steps // args.num_envs)

        def vrun(vec=vec, experts=experts, state=state, per=per):
            spent = 0.0
            obs = state["obs"]
            for _ in range(per):
                a = np.stack([p(o) for p, o in zip(experts, obs)])
                t0 = time.perf_counter()
                obs, *_ = vec.step(a)
                spent += time.perf_counter() - t0
            state["obs"] = obs
            return per * args.num_envs / spent

        # the compiled integrations alone, the flights split between the threads as the vector env splits them
        # (steppers of their own, from the flights' states: the vector env's flights keep their time)
        steppers = [e._sim.stepper(np.array(e._stepper.y), e._stepper.t, rtol=e.rtol, atol=e.atol,
                                   envelope=e.flight.setup.envelope()) for e in vec.envs]
        slices = [steppers[k::workers] for k in range(workers)]
        pool = ThreadPoolExecutor(workers) if workers > 1 else None

        def advance(group, steps):
            for st in group:
                t = st.t
                for k in range(1, steps + 1):
                    st.advance(t + k * base.dt)

        def srun(pool=pool, steppers=steppers, slices=slices, per=per):
            t0 = time.perf_counter()
            if pool is None:
                advance(steppers, per)
            else:
                list(pool.map(lambda g: advance(g, per), slices))
            return per * args.num_envs / (time.perf_counter() - t0)

        runners[workers] = (vrun, srun)
        closers.append((vec, pool))
    vec_all = {w: [] for w in runners}
    st_all = {w: [] for w in runners}
    for _ in range(args.repeats):
        for w, (vrun, srun) in runners.items():
            vec_all[w].append(vrun())
            st_all[w].append(srun())
    for vec, pool in closers:
        if pool is not None:
            pool.shutdown()
        vec.close()

    def spread(rates):
        return {"best": max(rates), "median": float(np.median(rates)), "min": min(rates), "all": rates}

    vec_spread = {w: spread(r) for w, r in vec_all.items()}
    stepper_spread = {w: spread(r) for w, r in st_all.items()}
    vec_rates = {w: v["best"] for w, v in vec_spread.items()}
    hi = max(runners)
    paired_vec = [a / b for a, b in zip(vec_all[hi], vec_all[1])]
    paired_st = [a / b for a, b in zip(st_all[hi], st_all[1])]

    doc = {
        "benchmark": "envs",
        "env_id": "Ornithopter/LevelFlight-v0",
        "control_rate_hz": 1.0 / base.dt,
        "rtol": base.rtol, "atol": base.atol,
        "steps": args.steps, "repeats": args.repeats,
        "single": {"steps_per_s": env_only, "steps_per_s_with_lqr_policy": with_lqr,
                   "real_time_factor": env_only * base.dt, "real_time_factor_with_lqr_policy": with_lqr * base.dt,
                   "repeats": single_spread, "steps_per_cpu_s": env_cpu,
                   "python_us_per_step": {"min": py_us[0], "median": float(np.median(py_us)), "all": py_us}},
        "gil_check": {"python_thread_speed_while_integrating": gil, "median": float(np.median(gil))},
        "one_run": {"steps_per_s_equivalent": run_rate, "stepping_over_one_run": env_only / run_rate,
                    "steps_per_cpu_s_equivalent": run_cpu,
                    "stepping_over_one_run_cpu": env_cpu["best"] / run_cpu},
        "vector": {"num_envs": args.num_envs,
                   "steps_per_s": {str(k): v for k, v in vec_rates.items()},
                   "speedup_all_cores_over_one": vec_rates[max(vec_rates)] / vec_rates[1], "cores": cores,
                   "repeats": {str(k): v for k, v in vec_spread.items()},
                   "speedup_median": vec_spread[max(vec_spread)]["median"] / vec_spread[1]["median"],
                   "speedup_per_repeat": paired_vec, "speedup_per_repeat_median": float(np.median(paired_vec)),
                   "stepper_only": {"steps_per_s": {str(k): v for k, v in stepper_spread.items()},
                                    "speedup_best": stepper_spread[max(stepper_spread)]["best"]
                                    / stepper_spread[1]["best"],
                                    "speedup_median": stepper_spread[max(stepper_spread)]["median"]
                                    / stepper_spread[1]["median"],
                                    "speedup_per_repeat": paired_st,
                                    "speedup_per_repeat_median": float(np.median(paired_st))}},
        "machine": {"platform": platform.platform(), "processor": platform.processor() or platform.machine(),
                    "cores": cores, "load_average_at_start": load,
                    "load_average_at_end": os.getloadavg() if hasattr(os, "getloadavg") else None,
                    "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())},
    }
    if args.json:
        print(json.dumps(doc, indent=1))
    else:
        s, v = doc["single"], doc["vector"]
        print(f"LevelFlight-v0 at {doc['control_rate_hz']:g} Hz under the LQR expert: {s['steps_per_s']:.0f} env steps/s "
              f"({s['real_time_factor']:.1f}x real time), {s['steps_per_s_with_lqr_policy']:.0f} steps/s with the "
              f"policy's time; {s['steps_per_cpu_s']['best']:.0f} steps per CPU second (median "
              f"{s['steps_per_cpu_s']['median']:.0f})")
        print(f"the environment's own Python: {s['python_us_per_step']['min']:.1f} us per step (min; median "
              f"{s['python_us_per_step']['median']:.1f})")
        print(f"one uninterrupted run of the same flight: {run_rate:.0f} steps/s equivalent "
              f"(stepping/one run = {doc['one_run']['stepping_over_one_run']:.2f})")
        print(f"vector env, {v['num_envs']} flights: " + ", ".join(f"{k} thread(s) {r:.0f} steps/s"
                                                              for k, r in v["steps_per_s"].items())
              + f"; speedup {v['speedup_all_cores_over_one']:.2f}x (best), {v['speedup_median']:.2f}x (median), "
              f"{v['speedup_per_repeat_median']:.2f}x (median of the repeats' own ratios) on {cores} cores")
        so = v["stepper_only"]
        print("compiled integrations alone: " + ", ".join(f"{k} thread(s) {r['best']:.0f} steps/s"
                                                       for k, r in so["steps_per_s"].items())
              + f"; speedup {so['speedup_best']:.2f}x (best), {so['speedup_median']:.2f}x (median), "
              f"{so['speedup_per_repeat_median']:.2f}x (median of the repeats' own ratios)")
        print(f"a Python thread's speed while another integrates, over its speed alone: "
              f"{doc['gil_check']['median']:.2f} (median; ~0.1 if the GIL were held)")
        print(f"load average at start: {load}, at end: {doc['machine']['load_average_at_end']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
