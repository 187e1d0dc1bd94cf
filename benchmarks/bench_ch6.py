"""CPU time per run of the chapter-6 proposed loop (all three NUIOs, both ESOs, DSC).

25 s simulated at the controller's default steps (T_s = 1e-4 s, plant RK4 h = 1e-4 s), the
C6-C1 scenario (ch6 disturbance, three sensor faults at 5 s), recorded every 10 ms. The
numba compile is done by a warm-up run outside the timing. The naive baseline (the
controller stepped from Python, the plant by solve_ivp Radau restarted at every sample, as
in ``bench_simulate.py``) runs ``--baseline-duration`` seconds of the fault-free scenario and
is scaled; the ratio is printed. The CPU time per run is also printed scaled to 30 s and as a
multiple of the speed anchor sampled between the repeats (``benchmarks/anchoring.py``).

Usage::

    python benchmarks/bench_ch6.py [--batch 256] [--repeats 3] [--duration 25] [--baseline-duration 0.05]
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace

from anchoring import Anchor, interleaved, print_summary
from bench_simulate import naive_baseline
from ehadata.reproduce.ch6 import SENSORS, scenario
from ehadata.simulation import simulate


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batch", type=int, default=256, help="runs per simulate() call (default 256)")
    ap.add_argument("--repeats", type=int, default=3, help="timed batches (median reported)")
    ap.add_argument("--duration", type=float, default=25.0, help="simulated seconds per run")
    ap.add_argument("--controller", default="ch6-proposed")
    ap.add_argument("--baseline-duration", type=float, default=0.05, help="simulated seconds of the naive loop")
    args = ap.parse_args(argv)
    base = scenario(args.controller, faults=SENSORS, disturbance="ch6")
    sc = replace(base, duration_s=args.duration)
    simulate([replace(sc, duration_s=0.01)], record_interval_s=0.01)        # compile
    anchor = Anchor.load()
    wall, diverged = [], []

    def batch(r):
        c0, w0 = time.process_time(), time.perf_counter()
        res = simulate([sc] * args.batch, record_interval_s=0.01)
        cpu = time.process_time() - c0
        wall.append(time.perf_counter() - w0)
        diverged.append(int((res.status != 0).sum()))
        return 1e3 * cpu / args.batch * 30.0 / args.duration

    figure = interleaved(f"{args.controller} C6-C1 (CPU, per 30 s)", anchor, batch, args.repeats)
    med_wall = sorted(wall)[len(wall) // 2]
    print(f"{args.controller}: batch {args.batch}, {args.duration:g} s simulated, T_s = {sc.sample_time_s:g} s, "
          f"h = {sc.plant_step_s:g} s, {max(diverged)} of {args.batch} runs diverged")
    per_run_s = figure.median_ms * 1e-3 * args.duration / 30.0
    print(f"median CPU {1e3 * per_run_s:.1f} ms per {args.duration:g} s run, {args.batch / med_wall:.1f} runs/s (wall)")
    # the naive loop on the fault-free scenario (its cost is the per-sample solve_ivp, faults or not)
    healthy = replace(sc, faults=())
    naive_baseline(replace(healthy, duration_s=0.002))                    # compile the controller step
    naive_s = naive_baseline(replace(healthy, duration_s=args.baseline_duration)) / args.baseline_duration
    print(f"naive baseline (Python controller step + solve_ivp Radau restarted every sample): "
          f"{naive_s * args.duration:.0f} s CPU per run (measured on {args.baseline_duration:g} s, scaled); "
          f"speed-up {naive_s * args.duration / per_run_s:.0f}x")
    print_summary([figure], anchor)


if __name__ == "__main__":
    main()
