"""``ehadata generate CAMPAIGN.toml -o FILE.h5 [--workers N] [--resume] [--dask ADDRESS] [--force]``."""

from __future__ import annotations

import argparse
import sys

from ehadata.commands import help_layout
from ehadata.errors import ConfigError


def add_parser(subparsers) -> None:
    """Register ``generate``."""
    from ehadata.budget import PLANNING_LIMIT_S
    from ehadata.execution import available_cpus

    p = subparsers.add_parser(
        "generate", help="simulate a Monte-Carlo campaign into a labelled HDF5 dataset",
        description="Simulate every run of a campaign (generators/*.toml) and write the dataset. "
                    "Progress goes to stderr. An interrupted generation (Ctrl-C, SIGTERM, a kill, a full "
                    "disk) is finished with --resume; the result is the same file, byte for byte, as an "
                    "uninterrupted one. One generation writes an output at a time (lock FILE.h5.lock). "
                    "Before anything is written, the disk space, memory and planning time are estimated; "
                    "a job that exceeds the free disk, the machine's memory or "
                    f"{PLANNING_LIMIT_S:.0f} s of planning is refused unless --force is given.",
        **help_layout("ehadata generate generators/quickstart.toml -o datasets/quickstart.h5 --workers 2",
                      "ehadata generate generators/quickstart.toml -o datasets/quickstart.h5 --resume"))
    p.add_argument("campaign", metavar="CAMPAIGN.toml", help="campaign file")
    p.add_argument("-o", "--output", metavar="FILE.h5", required=True, help="dataset file to write")
    p.add_argument("--workers", type=int, metavar="N", default=None,
                   help=f"local worker processes, at most one a task (default: as many as the CPUs, here "
                        f"{available_cpus()}, and the memory allow; 1 = in this process)")
    p.add_argument("--resume", action="store_true",
                   help="finish an interrupted generation of the same campaign into FILE.h5")
    p.add_argument("--dask", metavar="ADDRESS", default=None,
                   help="run the tasks on the Dask scheduler at ADDRESS (e.g. tcp://host:8786)")
    p.add_argument("--force", action="store_true",
                   help="start even when the estimated disk space, memory or planning time exceeds the limits")
    p.set_defaults(func=run, interrupted_hint="the published shards are kept: run the same command with "
                                              "--resume to finish")


def run(args: argparse.Namespace) -> int:
    """Generate the dataset; return 0."""
    from ehadata.campaign import load_campaign
    from ehadata.dataset import generate
    from ehadata.execution import available_cpus, check_workers

    if args.dask is not None and args.workers is not None:
        raise ConfigError("--workers cannot be combined with --dask: the cluster's workers run the tasks")
    if args.workers is not None:
        check_workers(args.workers)
    campaign = load_campaign(args.campaign)
    if args.workers is not None and args.workers > available_cpus():
        print(f"ehadata generate: warning: --workers {args.workers} is more than the {available_cpus()} CPUs "
              f"available; the workers will share them", file=sys.stderr)
    summary = generate(campaign, args.output, workers=args.workers, resume=args.resume,
                       dask_address=args.dask, force=args.force)
    rate = summary.simulated / summary.elapsed_s if summary.elapsed_s > 0 else 0.0
    print(f"wrote {summary.output}: {summary.n_runs} runs ({summary.simulated} simulated by this call, "
          f"{rate:.1f} runs/s) in {summary.elapsed_s:.1f} s", file=sys.stderr)
    return 0
