"""``ehadata evaluate FILE --diagnoser NAME``: fit on training runs, rates on held-out runs."""

from __future__ import annotations

import argparse
import math


def add_parser(subparsers) -> None:
    """Register ``evaluate``."""
    from ehadata.commands.diagnoser_names import DIAGNOSER_NAMES

    p = subparsers.add_parser(
        "evaluate", help="evaluate one diagnoser on a dataset (held-out detection, false alarms, isolation)",
        description="Fit a diagnoser on the training split, choose its threshold on healthy training runs, "
                    "and report detection delay, false alarms, missed detections and isolation on the "
                    "validation and test splits.")
    p.add_argument("file", metavar="FILE", help="dataset file (.h5)")
    p.add_argument("--diagnoser", required=True, metavar="NAME", help=f"one of {', '.join(DIAGNOSER_NAMES)}")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--threshold", type=float, metavar="X", help="fixed alarm threshold")
    g.add_argument("--far", type=float, metavar="F", help="target false-alarm rate on calibration runs (0, 1)")
    p.add_argument("--far-per", choices=("run", "sample"), default=None, help="unit of --far (default run)")
    p.add_argument("--size-fraction", type=float, default=0.5, metavar="F",
                   help="incipient faults: also report the delay after the true fault size reaches this "
                        "fraction of its final size, in (0, 1] (default 0.5)")
    p.add_argument("--json", metavar="FILE", help="write the summary as JSON")
    p.add_argument("--per-run", metavar="CSV", help="write one row per held-out run")
    p.add_argument("--plots", metavar="DIR", help="write score and ROC plots (PNG) into DIR")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Evaluate; print a summary; return 0."""
    from pathlib import Path

    from ehadata.analysis.evaluation import evaluate, open_runs
    from ehadata.diagnosers import make_diagnoser

    diag = make_diagnoser(args.diagnoser)
    ds, runs = open_runs(args.file)
    try:
        if not 0.0 < args.size_fraction <= 1.0:
            from ehadata.errors import ConfigError

            raise ConfigError(f"--size-fraction must be a float in (0, 1]; got {args.size_fraction!r}")
        ev = evaluate(runs, diag, threshold=args.threshold, far=args.far, far_per=args.far_per,
                      size_fraction=args.size_fraction)
        s = ev.summary()
        if args.json:
            ev.write_json(args.json)
        if args.per_run:
            ev.write_per_run_csv(args.per_run)
        if args.plots:
            from ehadata.analysis.plots import plot_roc, plot_scores, save
            import numpy as np

            out = Path(args.plots)
            out.mkdir(parents=True, exist_ok=True)
            h = ev.heldout
            pick = np.r_[np.flatnonzero(h.healthy)[:3], np.flatnonzero(~h.healthy)[:5]]
            save(plot_scores(h.time_s, ev.scores[pick], ev.threshold, h.onset_s[pick], h.labels["fault_class"][pick],
                             title=ev.name), out / f"{ev.name}_scores.png")
            if ev.roc is not None:
                save(plot_roc({ev.name: ev.roc}, title=f"{ev.name}: per-run ROC"), out / f"{ev.name}_roc.png")
    finally:
        ds.close()

    def f(x):
        return "n/a" if x is None or (isinstance(x, float) and not math.isfinite(x)) else f"{x:.4g}"

    print(f"{ev.name}: threshold {f(ev.threshold)} ({ev.rule}; {ev.n_calibration_runs} calibration runs, "
          f"calibration FAR {f(ev.calibration_far)})")
    print(f"held-out: {s['n_heldout_runs']} runs ({s['n_healthy']} healthy, {s['n_faulty']} faulty, "
          f"{s['n_diverged']} diverged, {s['n_never_reached_onset']} never reached onset, {s['n_excluded']} excluded)")
    print(f"false alarms: {f(s['false_alarm_rate_per_run'])} per healthy run, {f(s['false_alarms_per_hour'])} per hour; "
          f"missed: {f(s['missed_detection_rate'])}; mean delay {f(s['mean_detection_delay_s'])} s; "
          f"run AUC {f(s['run_auc'])}")
    for c in s["per_class"]:
        print(f"  {c['fault_class']}: detected {c['detected']}/{c['n_runs']}, mean delay {f(c['mean_delay_s'])} s")
    print(f"delay after the true size reaches {f(s['size_fraction'])} of its final value: mean "
          f"{f(s['mean_fraction_delay_s'])} s over {s['n_fraction_delay_runs']} detected faulty runs")
    for q, e in s["size_estimation"].items():
        print(f"size estimate of {q}: {e['n_assessed']} runs assessed, median |final relative error| "
              f"{f(e['median_abs_final_relative_error'])}, median RMS error {f(e['median_rms_error'])} "
              f"({f(e['median_normalised_rms_error'])} of the final size)")
    if "confusion" in s:
        print(f"isolation accuracy {f(ev.confusion.accuracy)}, isolation rate {f(s['isolation_rate'])}")
    return 0
