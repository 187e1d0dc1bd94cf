"""``ehadata simulate``: run one scenario file and write its signals.

Prints a one-line summary (status, RMS tracking error for closed-loop schemes, CPU time);
``--csv FILE`` writes one row per recorded sample with ``time_s``, the true states
``position_m, velocity_m_s, load_pressure_pa``, the command ``valve_voltage_v``, then the
measurements, reference, ground truth and the controller's signals.

Before simulating, the output path is checked and the run's memory (and the CSV's size) is
estimated (:mod:`ehadata.budget`): a run that needs more than the machine's memory, or a
CSV larger than the free disk, is refused unless ``--force`` is given.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

from ehadata import budget
from ehadata.commands import help_layout
from ehadata.errors import ConfigError, ResourceError, bad_value


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """Register the ``simulate`` sub-command."""
    parser = subparsers.add_parser(
        "simulate", help="simulate one scenario file (TOML)",
        description="Run one scenario file and print a one-line summary (status, RMS tracking error of a "
                    "closed-loop scheme, CPU time); --csv writes one row per recorded sample: time_s, the true "
                    "states, the valve command, the measurements, the reference, the ground truth and the "
                    "controller's signals, each column named with its unit.",
        **help_layout("ehadata simulate generators/examples/ch4_leakage.toml --csv ch4_leakage.csv"))
    parser.add_argument("scenario", type=Path, metavar="SCENARIO.toml")
    parser.add_argument("--csv", type=Path, default=None, metavar="FILE", help="write the run as CSV")
    parser.add_argument("--record-interval", type=float, default=None, metavar="SECONDS",
                        help="recording interval, a multiple of the sample time (default: every sample)")
    parser.add_argument("--force", action="store_true",
                        help="simulate even when the estimated memory or CSV size exceeds the machine's")
    parser.set_defaults(func=run)


def _check_csv(csv: Path) -> None:
    if csv.is_dir():
        raise ConfigError(f"--csv must be a file path; got the directory {str(csv)!r}")
    if not csv.parent.is_dir():
        raise ConfigError(f"--csv must be in an existing directory; {str(csv.parent)!r} does not exist")


def run(args: argparse.Namespace) -> int:
    """Simulate, summarise, optionally write the CSV; exit status 0, or 1 if the run diverged."""
    from ehadata.scenario import load_scenario      # here, not at import: --help compiles nothing
    from ehadata.simulation import simulate

    if args.csv is not None:
        _check_csv(args.csv)
    sc = load_scenario(args.scenario)
    interval = args.record_interval
    if interval is not None and not (math.isfinite(interval) and 0 < interval <= sc.duration_s):
        raise bad_value("--record-interval", f"a float in (0, duration_s = {sc.duration_s:g}] [s]", interval)
    size = budget.run_size(sc, record_interval_s=interval, groups=())
    refusal = budget.simulation_refusal(
        size, csv=args.csv, memory=budget.machine_memory_bytes(),
        free_disk=budget.free_disk_bytes(args.csv.parent) if args.csv is not None else None)
    if refusal is not None:
        if not args.force:
            raise ResourceError(refusal)
        print(f"ehadata simulate: warning: {refusal.replace(' or pass --force', '')} (--force given: going on)",
              file=sys.stderr)
    t0 = time.process_time()
    res = simulate(sc, record_interval_s=interval)
    cpu = time.process_time() - t0
    parts = [f"{args.scenario}: {sc.controller.name}, {sc.duration_s:g} s, {len(sc.faults)} fault(s)"]
    if res.status[0]:
        parts.append(f"DIVERGED at {res.diverged_at_s[0]:.4f} s ({res.divergence_reason[0]})")
    else:
        parts.append("ok")
    if sc.controller.name != "open-loop":
        e = res["reference_position_m"][0] - res["position_m"][0]
        parts.append(f"RMS error {np.sqrt(np.nanmean(e ** 2)) * 1e3:.4f} mm")
    parts.append(f"CPU {cpu:.2f} s (compilation included on a cold cache)")
    print(", ".join(parts))
    if args.csv is not None:
        res.to_csv(args.csv)
        print(f"wrote {args.csv} ({res.time_s.size} rows)")
    return 1 if res.status[0] else 0
