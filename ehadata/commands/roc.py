"""``ehadata roc FILE --diagnosers A,B``: held-out per-run and per-sample ROC curves."""

from __future__ import annotations

import argparse

from ehadata.commands import help_layout
from ehadata.commands.diagnoser_args import add_param_option


def add_parser(subparsers) -> None:
    """Register ``roc``."""
    from ehadata.commands.diagnoser_names import DIAGNOSER_NAMES

    p = subparsers.add_parser("roc", help="ROC curves and AUCs of several diagnosers on held-out runs",
                              description="Fit each diagnoser on the training split and compute per-run and "
                                          "per-sample ROC curves on the validation and test splits (both of "
                                          "the dwell-applied score the alarm logic compares with the "
                                          "threshold). Progress goes to stderr.",
                              **help_layout("ehadata roc datasets/quickstart.h5 --diagnosers "
                                            "fdtde-stored,pca,random-forest --plot roc.png --csv roc.csv"))
    p.add_argument("file", metavar="FILE", help="dataset file (.h5)")
    p.add_argument("--diagnosers", required=True, metavar="A,B,...", help=f"comma-separated, from {', '.join(DIAGNOSER_NAMES)}")
    add_param_option(p)
    p.add_argument("--plot", metavar="PNG", help="write the per-run ROC plot")
    p.add_argument("--csv", metavar="FILE", help="write the curves as CSV")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Compute, print the AUCs; return 0."""
    from ehadata.analysis.comparison import compare_roc
    from ehadata.analysis.evaluation import open_runs, split_runs
    from ehadata.commands.diagnoser_args import diagnoser_params, stderr_progress
    from ehadata.diagnosers import make_diagnoser

    names = [n.strip() for n in args.diagnosers.split(",") if n.strip()]
    for n in names:
        make_diagnoser(n)  # unknown names fail before the file is read
    params = diagnoser_params(names, args.param)
    diagnosers = [make_diagnoser(n, **params[n]) for n in names]
    ds, runs = open_runs(args.file)
    try:
        split_runs(runs)
        cmp = compare_roc(runs, diagnosers, progress=stderr_progress("roc"))
    finally:
        ds.close()
    for n in names:
        r = cmp.run.get(n)
        s = cmp.sample.get(n)
        print(f"{n}: run AUC {'n/a' if r is None else f'{r.auc:.4f}'} "
              f"({'' if r is None else f'{r.n_positive} faulty / {r.n_negative} healthy runs'}), "
              f"sample AUC {'n/a' if s is None else f'{s.auc:.4f}'}")
    if args.csv:
        cmp.write_csv(args.csv)
    if args.plot:
        from ehadata.analysis.plots import plot_roc, save

        save(plot_roc(cmp.run, title="per-run ROC, held-out runs"), args.plot)
    return 0
