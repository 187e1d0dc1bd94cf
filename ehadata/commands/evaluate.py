"""``ehadata evaluate FILE --diagnoser NAME``: fit on training runs, outcomes on held-out runs."""

from __future__ import annotations

import argparse
import math

from ehadata.commands import help_layout
from ehadata.commands.diagnoser_args import add_param_option


def add_parser(subparsers) -> None:
    """Register ``evaluate``."""
    from ehadata.commands.diagnoser_names import DIAGNOSER_NAMES

    p = subparsers.add_parser(
        "evaluate", help="evaluate one diagnoser on a dataset (held-out detection, false alarms, isolation)",
        description="Fit a diagnoser on the training split, choose its threshold on healthy training runs, "
                    "and decide every validation and test run by its first alarm: detected (at or after the "
                    "onset, with its delay), false alarm (before the onset), missed (none) or clean (healthy, "
                    "none). Reports the three fractions of faulty runs, false alarms per hour, delays, ROC "
                    "AUCs and isolation. Without --far or --threshold the rule is the false-alarm quantile "
                    "at 0.01 per run, or at 1/(n+1) when the n calibration runs cannot certify 0.01; the "
                    "rule applied is printed and written to the JSON. Progress goes to stderr.",
        **help_layout("ehadata evaluate datasets/quickstart.h5 --diagnoser fdtde-replay --far 0.05 "
                      "--json evaluate.json --per-run runs.csv --plots plots"))
    p.add_argument("file", metavar="FILE", help="dataset file (.h5)")
    p.add_argument("--diagnoser", required=True, metavar="NAME", help=f"one of {', '.join(DIAGNOSER_NAMES)}")
    add_param_option(p)
    g = p.add_mutually_exclusive_group()
    g.add_argument("--threshold", type=float, metavar="X", help="fixed alarm threshold")
    g.add_argument("--far", type=float, metavar="F",
                   help="target false-alarm rate on calibration runs, in [1/(n+1), 1) for n calibration runs")
    p.add_argument("--far-per", choices=("run", "sample"), default=None, help="unit of --far (default run)")
    p.add_argument("--size-fraction", type=float, default=0.5, metavar="F",
                   help="incipient faults: also report the delay after the true fault size reaches this "
                        "fraction of its final size, in (0, 1] (default 0.5)")
    p.add_argument("--json", metavar="FILE", help="write the summary as JSON")
    p.add_argument("--per-run", metavar="CSV", help="write one row per held-out run")
    p.add_argument("--plots", metavar="DIR", help="write score and ROC plots (PNG) into DIR")
    p.set_defaults(func=run)


def _plots(ev, directory) -> None:
    from pathlib import Path

    from ehadata.analysis.plots import plot_roc, plot_scores, runs_per_class, save

    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    h = ev.heldout
    pick = runs_per_class(h.labels["fault_class"], n_healthy=3)
    save(plot_scores(h.time_s, ev.scores[pick], ev.threshold, h.onset_s[pick], h.labels["fault_class"][pick],
                     run_index=h.index[pick], score_kind=ev.diagnoser.score_kind, title=ev.name),
         out / f"{ev.name}_scores.png")
    if ev.roc is not None:
        save(plot_roc({ev.name: ev.roc}, title=f"{ev.name}: per-run ROC, held-out runs"), out / f"{ev.name}_roc.png")


def _print(ev, s) -> None:
    def f(x):
        return "n/a" if x is None or (isinstance(x, float) and not math.isfinite(x)) else f"{x:.4g}"

    print(f"{ev.name}: threshold {f(ev.threshold)} ({ev.rule}; calibration FAR {f(ev.calibration_far)}, "
          f"smallest certifiable {f(ev.smallest_certifiable_far)})")
    counts = ", ".join(f"{v} {k}" for k, v in s["outcome_counts"].items() if v)
    print(f"held-out: {s['n_heldout_runs']} runs ({counts}; {s['n_diverged']} diverged)")
    print(f"faulty runs: detected {f(s['detected'])}, false alarm {f(s['false_alarm'])}, missed {f(s['missed'])} "
          f"of {s['n_faulty']}; delay of the detected: median {f(s['delay_median_s'])} s, "
          f"p90 {f(s['delay_p90_s'])} s")
    print(f"false alarms: {f(s['healthy_false_alarm_rate'])} of {s['n_healthy']} healthy runs, "
          f"{f(s['false_alarms_per_hour'])} per hour over {f(s['exposure_h'])} h; run AUC {f(s['run_auc'])}, "
          f"sample AUC {f(s['sample_auc'])}")
    for c in s["per_class"]:
        print(f"  {c['fault_class']}: detected {c['n_detected']}, false alarm {c['n_false_alarm']}, missed "
              f"{c['n_missed']} of {c['n_runs']}; median delay {f(c['delay_median_s'])} s")
    print(f"delay after the true size reaches {f(s['size_fraction'])} of its final value: mean "
          f"{f(s['mean_fraction_delay_s'])} s over {s['n_fraction_delay_runs']} detected faulty runs")
    for q, e in s["size_estimation"].items():
        print(f"size estimate of {q}: {e['n_assessed']} runs assessed, median |final relative error| "
              f"{f(e['median_abs_final_relative_error'])}, median RMS error {f(e['median_rms_error'])} "
              f"({f(e['median_normalised_rms_error'])} of the final size)")
    if "isolation_accuracy" in s:
        print(f"isolation accuracy {f(s['isolation_accuracy'])} of the faulty runs "
              f"({f(s['isolation_accuracy_given_detected'])} of the detected), isolation rate {f(s['isolation_rate'])}")


def run(args: argparse.Namespace) -> int:
    """Evaluate; print a summary; return 0."""
    from ehadata.analysis.evaluation import evaluate, open_runs
    from ehadata.commands.diagnoser_args import diagnoser_params, stderr_progress
    from ehadata.diagnosers import make_diagnoser
    from ehadata.errors import ConfigError

    make_diagnoser(args.diagnoser)  # an unknown name fails first
    params = diagnoser_params([args.diagnoser], args.param)[args.diagnoser]
    diag = make_diagnoser(args.diagnoser, **params)
    if not 0.0 < args.size_fraction <= 1.0:
        raise ConfigError(f"--size-fraction must be a float in (0, 1]; got {args.size_fraction!r}")
    ds, runs = open_runs(args.file)
    try:
        ev = evaluate(runs, diag, threshold=args.threshold, far=args.far, far_per=args.far_per,
                      size_fraction=args.size_fraction, progress=stderr_progress("evaluate"))
        s = ev.summary()
        if args.json:
            ev.write_json(args.json)
        if args.per_run:
            ev.write_per_run_csv(args.per_run)
        if args.plots:
            _plots(ev, args.plots)
    finally:
        ds.close()
    _print(ev, s)
    return 0
