"""Benchmark: two source trees of ehadata against each other, alternating, on the same machine.

The shared machines drift by up to 2x within an hour, so a version is only compared with
another one measured in the same minutes. This script runs, ``--rounds`` times in turn, a child
process per tree (the tree first on ``sys.path``; each tree compiles into its own numba cache folder, keyed
by its sources), each timing ``--reps`` batches of 256 chapter-4 proposed runs of
``--duration`` seconds (``healthy``: C4-S1 copies; ``mix``: the realistic mix of
``bench_simulate.py``), recorded at 1 kHz. It prints, per tree, the median and minimum user
CPU time and the median system time per run, scaled to 30 s, and the ratio of the medians.
Compile both trees first (one short run each) to keep compilation out of the figures.

    python benchmarks/compare_trees.py OLD_TREE NEW_TREE [--kind healthy|mix] [--duration 6]
                                       [--rounds 3] [--reps 3]

An old tree is, for example, ``git worktree add /tmp/old v0.2.0-commit``.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
from pathlib import Path

CHILD = """
import dataclasses, sys
sys.path[:0] = [{tree!r}, {bench!r}]  # before the working directory and any installed ehadata
import ehadata
assert ehadata.__file__.startswith({tree!r}), ehadata.__file__
from bench_simulate import scenarios, time_batch
from ehadata.reproduce.ch4 import scenario as ch4_scenario
kind, dur, reps, n = {kind!r}, {dur!r}, {reps!r}, 256
if kind == "mix":
    sc = scenarios(n, "ch4-proposed", dur)
else:
    sc = [dataclasses.replace(ch4_scenario("ch4-proposed", fault=False), duration_s=dur)] * n
scale = 1e3 / n * 30.0 / dur
for _ in range(reps):
    user, system = time_batch(sc, 1e-3)
    print(user * scale, system * scale, flush=True)
"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("old", type=Path, help="source tree holding the old ehadata/ package")
    ap.add_argument("new", type=Path, help="source tree holding the new ehadata/ package")
    ap.add_argument("--kind", choices=("healthy", "mix"), default="healthy")
    ap.add_argument("--duration", type=float, default=6.0, help="simulated seconds per run (default 6)")
    ap.add_argument("--rounds", type=int, default=3, help="alternations of the two trees (default 3)")
    ap.add_argument("--reps", type=int, default=3, help="timed batches per child process (default 3)")
    args = ap.parse_args()
    for tree in (args.old, args.new):
        if not (tree / "ehadata" / "__init__.py").is_file():
            sys.exit(f"error: {tree} holds no ehadata/ package")
    if not 0.0 < args.duration <= 60.0 or args.rounds < 1 or args.reps < 1:
        sys.exit("error: --duration must be in (0, 60] s, --rounds and --reps at least 1")
    user = {"old": [], "new": []}
    system = {"old": [], "new": []}
    for _ in range(args.rounds):
        for name, tree in (("old", args.old), ("new", args.new)):
            code = CHILD.format(tree=str(tree.resolve()), bench=str(Path(__file__).resolve().parent),
                                kind=args.kind, dur=args.duration, reps=args.reps)
            out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True)
            for line in out.stdout.split("\n"):
                if line.strip():
                    u, s = map(float, line.split())
                    user[name].append(u)
                    system[name].append(s)
            print(f"{name}: {user[name][-1]:.1f} ms user", flush=True)
    print(f"\n{args.kind}, 256 runs x {args.duration} s per batch, {args.rounds} x {args.reps} batches per tree "
          f"(CPU per run scaled to 30 s)")
    for name in ("old", "new"):
        print(f"{name}: user median {statistics.median(user[name]):.1f} ms (min {min(user[name]):.1f}), "
              f"system median {statistics.median(system[name]):.1f} ms")
    print(f"new / old, user medians: {statistics.median(user['new']) / statistics.median(user['old']):.3f}")


if __name__ == "__main__":
    main()
