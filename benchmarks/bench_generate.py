"""Benchmark (not a test): ``generate --workers N`` against N bare-simulator processes, same tasks.

    python benchmarks/bench_generate.py [--campaign generators/mixed.toml] [--runs 256] [--workers 2]
                                        [--repeats 2] [--breakdown]

Both sides run the campaign's tasks (batches of ``runs_per_task`` runs, the same seeds,
recording interval and signal groups) on a fresh pool of ``--workers`` spawned processes
(:class:`ehadata.execution.ProcessExecutor`, the generator's own, with its scheduling), and
both are timed from before the pool starts to after it is shut down, so both pay the workers'
start-up (interpreter, imports, loading the compiled simulator from numba's cache), in wall
time and in CPU time of all processes (this one and its finished children; what the other load
of a shared machine does not distort):

* **bare**: each task is ``simulate(...)`` with the generator's arguments on fresh record
  arrays (as a user calls it), and nothing else;
* **generate**: :func:`ehadata.dataset.generate`, which adds planning, shard encoding and
  publishing (write, fsync, rename) in the workers, the merge and its fsyncs, and the check of
  the merged file; its workers reuse their record arrays
  from task to task (:class:`ehadata.simulation.records.RecordPool`), which saves the page
  faults of fresh ones.

The sides alternate (bare, generate, bare, generate, ...) with the speed anchor sampled
between them (``benchmarks/anchoring.py``); each figure is printed per 30 s run, as wall x
workers (core-milliseconds) and as CPU milliseconds, and as a multiple of the anchor, and the
overhead is the ratio of the medians. One warm-up call compiles the simulator (or loads it) first.

``--breakdown`` then runs the generator's task function (:func:`ehadata.dataset.tasks.run_task`)
part by part, task by task, in one fresh process and prints the CPU time of each part (imports,
planning, loading the compiled code, scenario parsing, simulation on the reused record arrays,
shard encoding, publishing it), of the merge and of the
merged file's check, and prints that process's peak RSS after the first two tasks and after all of them (memory per worker
must not grow with the number of runs).
"""

from __future__ import annotations

import argparse
import io
import multiprocessing
import re
import resource
import statistics
import tempfile
import time
from pathlib import Path

from anchoring import Anchor, Figure, print_summary
from ehadata.campaign import campaign_from_text, plan_runs
from ehadata.dataset import generate, validate_dataset
from ehadata.dataset.generate import file_attributes
from ehadata.dataset.merge import merge_shards
from ehadata.dataset.shards import build_shard, publish_shard
from ehadata.dataset.tasks import make_tasks, records
from ehadata.execution import ProcessExecutor
from ehadata.scenario import scenario_from_dict
from ehadata.simulation import simulate


def simulate_task(task) -> int:
    """The bare side: a task's simulation as :func:`ehadata.dataset.tasks.run_task` makes it."""
    plans = task.plans
    scenarios = [scenario_from_dict(p.scenario) for p in plans]
    task.simulate(scenarios, seeds=[p.noise_seed for p in plans],
                  record_interval_s=task.campaign.record_interval_s, groups=task.campaign.groups)
    return len(plans)


def _cpu_s() -> float:
    """User + system CPU seconds of this process and of its finished (waited-for) children."""
    me, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + children.ru_utime + children.ru_stime


def bare(tasks, workers: int) -> tuple[float, float]:
    """Wall and CPU seconds (all processes) of a fresh pool simulating every task."""
    c0, t0 = _cpu_s(), time.perf_counter()
    with ProcessExecutor(workers) as pool:
        done = sum(pool.map_unordered(simulate_task, tasks))
    assert done == sum(len(t.runs) for t in tasks)
    return time.perf_counter() - t0, _cpu_s() - c0


def generated(campaign, workers: int, tmp: Path) -> tuple[float, float, int]:
    """Wall and CPU seconds of ``generate(campaign, workers=workers)``, and the file size."""
    out = tmp / "bench.h5"
    out.unlink(missing_ok=True)
    c0, t0 = _cpu_s(), time.perf_counter()
    generate(campaign, out, workers=workers, stream=io.StringIO())
    wall, cpu = time.perf_counter() - t0, _cpu_s() - c0
    size = out.stat().st_size
    out.unlink()
    return wall, cpu, size


def _max_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def breakdown(text: str, tmp: str) -> dict:
    """CPU times of the generator's parts, task by task in this process (run in a fresh one)."""
    campaign = campaign_from_text(text)
    parts = Path(tmp) / "parts"
    parts.mkdir()
    clock = time.process_time
    times = {"start-up (imports)": clock()}
    t0 = clock()
    plans = plan_runs(campaign)
    tasks = make_tasks(campaign, plans, simulate)
    times["planning"] = clock() - t0
    t0 = clock()
    simulate([scenario_from_dict(tasks[0].plans[0].scenario)], record_interval_s=campaign.record_interval_s,
             groups=campaign.groups)
    times["start-up (first simulate call: loading the compiled code)"] = clock() - t0
    rss = {"after start-up": _max_rss_mb()}
    for key in ("scenarios", "simulate", "build_shard", "publish_shard"):
        times[key] = 0.0
    for i, task in enumerate(tasks):
        t0 = clock()
        task_plans = task.plans
        scenarios = [scenario_from_dict(p.scenario) for p in task_plans]
        t1 = clock()
        result = task.simulate(scenarios, seeds=[p.noise_seed for p in task_plans],
                               record_interval_s=campaign.record_interval_s, groups=campaign.groups, pool=records())
        t2 = clock()
        image = build_shard(result, task_plans, fingerprint=campaign.fingerprint, dtype=campaign.dtype,
                            groups=campaign.groups)
        del result
        t3 = clock()
        publish_shard(parts, task.shard, image)
        t4 = clock()
        del image
        for key, dt in zip(("scenarios", "simulate", "build_shard", "publish_shard"),
                           (t1 - t0, t2 - t1, t3 - t2, t4 - t3)):
            times[key] += dt
        if i == 1:
            rss["after 2 tasks"] = _max_rss_mb()
    rss[f"after {len(tasks)} tasks"] = _max_rss_mb()
    t0, w0 = clock(), time.perf_counter()
    merge_shards([parts / t.shard for t in tasks], Path(tmp) / "merged.h5", n_runs=len(plans),
                 attributes=file_attributes(campaign, plans[0]))
    times["merge"] = clock() - t0
    times["merge (wall: with its fsyncs)"] = time.perf_counter() - w0
    t0 = clock()
    assert validate_dataset(Path(tmp) / "merged.h5", decode=False) == []
    times["validate the merged file (its checksums, as generate does)"] = clock() - t0
    return {"times": times, "rss_mb": rss, "n_runs": len(plans), "n_tasks": len(tasks),
            "bytes": (Path(tmp) / "merged.h5").stat().st_size}


def print_breakdown(text: str) -> None:
    with tempfile.TemporaryDirectory() as tmp, \
            multiprocessing.get_context("spawn").Pool(1) as pool:
        b = pool.apply(breakdown, (text, tmp))
    n, times = b["n_runs"], b["times"]
    print(f"\nbreakdown, CPU of one fresh process, {b['n_tasks']} tasks, {n} runs "
          f"({b['bytes'] / n / 1e3:.0f} kB per run in the merged file):")
    for key, value in times.items():
        share = f" {100 * value / times['simulate']:5.1f} % of simulate"
        print(f"  {key:<58s} {value:7.2f} s  {1e3 * value / n:7.2f} ms/run{share}")
    print("  peak RSS of the process: " + ", ".join(f"{k} {v:.0f} MB" for k, v in b["rss_mb"].items()))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--campaign", default=str(Path(__file__).parents[1] / "generators" / "mixed.toml"))
    parser.add_argument("--runs", type=int, default=256, help="override campaign.runs (default 256)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=2, help="alternations of the two sides (default 2)")
    parser.add_argument("--breakdown", action="store_true", help="also time the generator's parts")
    args = parser.parse_args()
    text = Path(args.campaign).read_text()
    text = re.sub(r"(?m)^runs = \d+$", f"runs = {args.runs}", text, count=1)
    campaign = campaign_from_text(text)
    tasks = make_tasks(campaign, plan_runs(campaign), simulate)
    first = tasks[0].plans[0]
    simulate([scenario_from_dict(first.scenario)], record_interval_s=campaign.record_interval_s,
             groups=campaign.groups)  # compile or load the cache
    n = campaign.n_runs
    per_run = 1e3 * args.workers / n * 30.0 / first.scenario["duration_s"]  # wall s -> core-ms per 30 s run

    anchor = Anchor.load()
    cpu_per_run = 1e3 / n * 30.0 / first.scenario["duration_s"]  # CPU s -> ms per 30 s run
    wall_ms = {"bare": [], "generate": []}
    cpu_ms = {"bare": [], "generate": []}
    size = 0
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(args.repeats):
            anchor.sample()
            wall, cpu = bare(tasks, args.workers)
            wall_ms["bare"].append(wall * per_run)
            cpu_ms["bare"].append(cpu * cpu_per_run)
            anchor.sample()
            wall, cpu, size = generated(campaign, args.workers, Path(tmp))
            wall_ms["generate"].append(wall * per_run)
            cpu_ms["generate"].append(cpu * cpu_per_run)
            print(f"round {r}: wall x workers per run: bare {wall_ms['bare'][-1]:.1f} ms, generate "
                  f"{wall_ms['generate'][-1]:.1f} ms ({100 * (wall_ms['generate'][-1] / wall_ms['bare'][-1] - 1):+.1f} %); "
                  f"CPU per run: bare {cpu_ms['bare'][-1]:.1f} ms, generate {cpu_ms['generate'][-1]:.1f} ms "
                  f"({100 * (cpu_ms['generate'][-1] / cpu_ms['bare'][-1] - 1):+.1f} %)", flush=True)
        anchor.sample()
    print(f"\n{campaign.name}: {n} runs of {first.scenario['duration_s']} s, {len(tasks)} tasks of "
          f"<= {campaign.runs_per_task} runs, {args.workers} workers, {size / n / 1e3:.0f} kB per run stored")
    figures = [Figure(f"bare simulate, {args.workers} processes, wall x {args.workers}", wall_ms["bare"],
                      anchor.samples_ms),
               Figure(f"generate --workers {args.workers}, wall x {args.workers}", wall_ms["generate"],
                      anchor.samples_ms),
               Figure("bare simulate, CPU of all processes", cpu_ms["bare"], anchor.samples_ms),
               Figure(f"generate --workers {args.workers}, CPU of all processes", cpu_ms["generate"],
                      anchor.samples_ms)]
    print_summary(figures, anchor, unit="ms/run")
    for what, ms in (("wall", wall_ms), ("CPU", cpu_ms)):
        overhead = statistics.median(ms["generate"]) / statistics.median(ms["bare"]) - 1
        pairs = ", ".join(f"{100 * (g / b - 1):+.1f} %" for b, g in zip(ms["bare"], ms["generate"]))
        print(f"overhead of generate over the bare simulator, {what}: {100 * overhead:+.1f} % "
              f"(medians; per round {pairs})")
    if args.breakdown:
        print_breakdown(text)


if __name__ == "__main__":
    main()
