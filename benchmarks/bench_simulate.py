"""Benchmark: chapter-4 closed loop, runs per second, against a naive solve_ivp baseline.

The compiled simulator runs batches of ``--runs`` scenarios (30 s runs, light disturbances,
realistic sensor noise, every other run with a leakage fault of random onset and size) and reports
the median over ``--repeats`` of the CPU time per run (user + system; the system part, the
page faults of the recorded output's first touch, is printed apart), runs/s per core and on every
core of the machine (process pool). Numba compilation is done (and cached) before timing.

The same timing is repeated on the thesis's two chapter-4 scenarios (C4-S1 healthy and C4-S2,
the leakage fault from 6 s; ideal sensors), batches of ``--runs`` copies of each, for
orientation: over 80 % of C4-S2 the leakage fault makes the plant evaluate the orifice flow and
the fault's time course at every step, and take finer steps near P_L = 0 (docs/model.md §11).

The naive baseline is the same loop as the thesis's Simulink model is usually rebuilt in
Python: the controller stepped in Python and the plant integrated by scipy ``solve_ivp``
(Radau, rtol 1e-6) restarted at every control sample (zero-order hold). It is timed on a
short run (``--baseline-duration``) and scaled per simulated second; the ratio is printed.

Every figure is also printed as a multiple of the speed anchor (``benchmarks/anchoring.py``),
sampled before each timed repeat and after the last: that ratio, not the milliseconds, is what
compares across machines and hours. The process pool's figure is wall time x workers per run,
which includes whatever else the machine runs.

    python benchmarks/bench_simulate.py [--runs 256] [--repeats 3] [--controller ch4-proposed]
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace

import numpy as np
from scipy.integrate import solve_ivp

from anchoring import Anchor, interleaved, print_summary

from ehadata.faults import fault_table
from ehadata.plant import plant_derivatives
from ehadata.reproduce.ch4 import scenario as ch4_scenario
from ehadata.references import reference_derivatives
from ehadata.scenario import scenario_from_dict
from ehadata.simulation import simulate


def scenarios(n: int, controller: str, duration_s: float, seed: int = 0):
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        d = {"duration_s": duration_s, "controller": controller, "disturbance": "light", "sensors": "realistic",
             "reference": "ch4", "seed": i}
        if i % 2:
            d["faults"] = [{"kind": "leakage", "ct0": float(10 ** rng.uniform(-8.5, -7.5)),
                            "alpha_per_s": float(10 ** rng.uniform(-1, 2)),
                            "onset_s": float(rng.uniform(0.2, 0.8) * duration_s)}]
        out.append(scenario_from_dict(d))
    return out


def time_batch(scs, record_interval_s) -> tuple[float, float]:
    """(user, system) CPU seconds of one simulate call."""
    r0 = resource.getrusage(resource.RUSAGE_SELF)
    simulate(scs, record_interval_s=record_interval_s)
    r1 = resource.getrusage(resource.RUSAGE_SELF)
    return r1.ru_utime - r0.ru_utime, r1.ru_stime - r0.ru_stime


def _pool_task(args):
    n, controller, duration_s, seed, rec = args
    simulate(scenarios(n, controller, duration_s, seed), record_interval_s=rec)
    return n


def naive_scenario(controller: str, duration_s: float):
    """The baseline's run: light disturbance, ch4 reference, a leakage fault from mid-run."""
    return scenario_from_dict({"duration_s": duration_s, "controller": controller, "disturbance": "light",
                               "reference": "ch4", "faults": [{"kind": "leakage", "ct0": 2.5e-8,
                                                               "alpha_per_s": 10.0, "onset_s": duration_s / 2}]})


def naive_baseline(sc) -> float:
    """CPU seconds for scenario ``sc`` (one fault, or none) run the naive way: the controller
    stepped from Python, the plant integrated by solve_ivp restarted at every sample."""
    ctrl, ts = sc.controller, sc.sample_time_s
    params = ctrl.parameters(sc.plant, ts)
    ref = np.empty(4)
    reference_derivatives(0.0, sc.reference.vector(), ref)
    state = ctrl.initial_state(sc.initial_measurement(), ref.copy(), params)
    pp, dp = sc.true_plant.vector(), sc.disturbance.vector()
    ft = fault_table(sc.faults, 1)
    onset = sc.faults[0].onset_s if sc.faults else np.inf
    x = sc.initial_state()
    u_prev = 0.0
    t0 = time.process_time()
    for k in range(sc.n_samples):
        a, b = k * ts, (k + 1) * ts
        reference_derivatives(a, sc.reference.vector(), ref)
        u, _, state = ctrl.step(a, x, ref, np.zeros(4), u_prev, params, state)
        u_prev = u = float(np.clip(u[0], -sc.u_max_v, sc.u_max_v))
        tm = onset + 1e-9 if a >= onset else onset - 1e-9
        sol = solve_ivp(lambda t, z: plant_derivatives(t, z, u, pp, dp, ft, tm), (a, b), x, method="Radau",
                        rtol=1e-6, atol=[1e-9, 1e-7, 1.0])
        x = sol.y[:, -1]
    return time.process_time() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=256, help="runs per batch (>= 256 for the figures of docs/performance.md)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--duration", type=float, default=30.0, help="simulated seconds per run")
    ap.add_argument("--controller", default="ch4-proposed")
    ap.add_argument("--record-interval", type=float, default=1e-3,
                    help="recording interval [s] (default 1e-3, the datasets' default; 0 = every sample)")
    ap.add_argument("--baseline-duration", type=float, default=0.2)
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    args = ap.parse_args()
    if args.record_interval == 0:
        args.record_interval = None
    scale = 30.0 / args.duration  # every figure per 30 s run

    simulate(scenarios(2, args.controller, 0.01), record_interval_s=None)  # compile / load the cache
    anchor = Anchor.load()
    system_ms = []

    def mix(r):
        user, system = time_batch(scenarios(args.runs, args.controller, args.duration, seed=r), args.record_interval)
        system_ms.append(1e3 * system / args.runs * scale)
        print(f"repeat {r}: {user + system:.2f} s CPU ({system:.2f} s system) for {args.runs} runs", flush=True)
        return 1e3 * (user + system) / args.runs * scale

    figures = [interleaved("realistic mix (CPU, user + system)", anchor, mix, args.repeats)]
    if args.controller.startswith("ch4-"):
        for name, fault in (("C4-S1", False), ("C4-S2", True)):
            base = ch4_scenario(args.controller, fault=fault)
            scs = [replace(base, duration_s=args.duration) if args.duration != base.duration_s else base] * args.runs
            figures.append(interleaved(f"thesis {name}, ideal sensors (CPU)", anchor,
                                       lambda r, scs=scs: 1e3 * sum(time_batch(scs, args.record_interval))
                                       / args.runs * scale, args.repeats))

    with ProcessPoolExecutor(args.workers) as pool:
        list(pool.map(_pool_task, [(2, args.controller, 0.01, 0, None)] * args.workers))  # warm the workers
        chunk = max(1, args.runs // (4 * args.workers))
        tasks = [(chunk, args.controller, args.duration, 100 + i, args.record_interval)
                 for i in range(args.runs // chunk)]

        def pooled(r):
            t0 = time.perf_counter()
            done = sum(pool.map(_pool_task, tasks))
            return 1e3 * (time.perf_counter() - t0) * args.workers / done * scale

        figures.append(interleaved(f"realistic mix, {args.workers} workers (wall x workers)", anchor, pooled, 1))

    naive_baseline(naive_scenario(args.controller, 0.002))  # compile the batched step outside the timing
    base = naive_baseline(naive_scenario(args.controller, args.baseline_duration))
    base_per_run = base / args.baseline_duration * args.duration * scale
    med = figures[0].median_ms
    print()
    print(f"controller {args.controller}, {args.duration:g} s per run (figures scaled to 30 s), batches of "
          f"{args.runs}, recorded every {args.record_interval or 'controller sample'} s")
    print(f"system time of the mix (page faults on the recorded output): median "
          f"{statistics.median(system_ms):.1f} ms per run")
    print(f"process pool, {args.workers} workers: {1e3 * args.workers / figures[-1].median_ms:.1f} runs/s wall")
    print(f"naive baseline (Python controller + solve_ivp Radau restarted every sample): "
          f"{base_per_run:.1f} s CPU per run (measured on {args.baseline_duration:g} s, scaled)")
    print(f"speed-up over the naive baseline: {1e3 * base_per_run / med:.0f}x")
    print_summary(figures, anchor)


if __name__ == "__main__":
    main()
