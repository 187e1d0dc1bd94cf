"""``ehadata simulate``: run one scenario file and write its signals.

Prints a one-line summary (status, RMS tracking error for closed-loop schemes, CPU time);
``--csv FILE`` writes one row per recorded sample with ``time_s``, the true states
``position_m, velocity_m_s, load_pressure_pa``, the command ``valve_voltage_v``, then the
measurements, reference, ground truth and the controller's signals.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """Register the ``simulate`` sub-command."""
    parser = subparsers.add_parser("simulate", help="simulate one scenario file (TOML)",
                                   description=__doc__.splitlines()[0])
    parser.add_argument("scenario", type=Path, metavar="SCENARIO.toml")
    parser.add_argument("--csv", type=Path, default=None, metavar="FILE", help="write the run as CSV")
    parser.add_argument("--record-interval", type=float, default=None, metavar="SECONDS",
                        help="recording interval, a multiple of the sample time (default: every sample)")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Simulate, summarise, optionally write the CSV; exit status 0, or 1 if the run diverged."""
    from ehadata.scenario import load_scenario      # here, not at import: --help compiles nothing
    from ehadata.simulation import simulate

    sc = load_scenario(args.scenario)
    t0 = time.process_time()
    res = simulate(sc, record_interval_s=args.record_interval)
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
