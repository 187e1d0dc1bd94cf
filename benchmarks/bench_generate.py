"""Benchmark (not a test): runs/s of ``generate`` against the bare simulator, same runs.

    python benchmarks/bench_generate.py [--campaign generators/mixed.toml] [--runs 96]

Both sides simulate the same tasks (batches of ``runs_per_task``) in this process, after one
warm-up call that compiles the simulator; the generator adds planning, shard encoding,
atomic publishing, the merge and the final checks. The overhead should stay under 20 %.
"""

from __future__ import annotations

import argparse
import io
import re
import tempfile
import time
from pathlib import Path

from ehadata.campaign import campaign_from_text, plan_runs
from ehadata.dataset import generate
from ehadata.dataset.tasks import make_tasks
from ehadata.scenario import scenario_from_dict
from ehadata.simulation import simulate


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--campaign", default=str(Path(__file__).parents[1] / "generators" / "mixed.toml"))
    parser.add_argument("--runs", type=int, default=96, help="override campaign.runs")
    args = parser.parse_args()
    text = Path(args.campaign).read_text()
    text = re.sub(r"(?m)^runs = \d+$", f"runs = {args.runs}", text, count=1)
    campaign = campaign_from_text(text)
    tasks = make_tasks(campaign, plan_runs(campaign), simulate)
    planned = [task.plans for task in tasks]
    first = planned[0][0]
    simulate([scenario_from_dict(first.scenario)], record_interval_s=campaign.record_interval_s,
             groups=campaign.groups)  # compile

    t0 = time.perf_counter()
    for plans in planned:
        scenarios = [scenario_from_dict(p.scenario) for p in plans]
        simulate(scenarios, seeds=[p.noise_seed for p in plans],
                 record_interval_s=campaign.record_interval_s, groups=campaign.groups)
    bare_s = time.perf_counter() - t0

    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "bench.h5"
        t0 = time.perf_counter()
        generate(campaign, out, workers=1, stream=io.StringIO())
        gen_s = time.perf_counter() - t0
        size = out.stat().st_size
    n = campaign.n_runs
    print(f"{campaign.name}: {n} runs of {first.scenario['duration_s']} s, {len(tasks)} tasks")
    print(f"bare simulate : {n / bare_s:7.2f} runs/s ({bare_s:.2f} s)")
    print(f"generate -w 1 : {n / gen_s:7.2f} runs/s ({gen_s:.2f} s), {size / n / 1e3:.0f} kB/run")
    print(f"overhead      : {100 * (gen_s / bare_s - 1):.1f} %")


if __name__ == "__main__":
    main()
