"""``ehadata benchmark SUITE -o DIR``: every diagnoser on every campaign of a suite, one table."""

from __future__ import annotations

import argparse

from ehadata.commands import help_layout

#: :data:`ehadata.analysis.benchmark.RUNS_PER_CLASS_RANGE`, for the help text: ``--help`` must not
#: import the analysis (it imports the diagnosers); a test keeps the two equal.
RUNS_PER_CLASS_RANGE = (2, 1000)


def add_parser(subparsers) -> None:
    """Register ``benchmark``."""
    from ehadata.execution import available_cpus

    low, high = RUNS_PER_CLASS_RANGE
    p = subparsers.add_parser(
        "benchmark", help="generate a suite's campaigns and evaluate every diagnoser on each (a table each)",
        description="Generate every campaign of a suite file (generators/suite.toml) into DIR/datasets/ "
                    "(seeded, resumable, identical whatever the workers), evaluate every diagnoser on each "
                    "(fitted and calibrated on the train split, rates on the validation and test runs, as "
                    "'ehadata evaluate'), and write DIR/benchmark.json (every number and its provenance), "
                    "DIR/benchmark.md (one table per campaign: every diagnoser's detected / false-alarm / "
                    "missed fractions with 95 % intervals, median and 90th-percentile delay, false alarms "
                    "per hour, isolation accuracy, AUC) and DIR/benchmark.html (the tables, ROC, delay "
                    "distributions, detection probability against each fault class's magnitude and alpha "
                    "in the fault's own unit, confusion matrices). A diagnoser that does not "
                    "apply to a campaign or fails on it is in the table with the reason. Progress goes to "
                    "stderr; an interrupted benchmark is finished with --resume, which reuses finished "
                    "datasets and evaluations and writes the same files.",
        **help_layout("ehadata benchmark generators/suite.toml -o results --runs-per-class 8 --workers 2",
                      "ehadata benchmark generators/suite.toml -o results --resume"))
    p.add_argument("suite", metavar="SUITE", help="suite file (e.g. generators/suite.toml)")
    p.add_argument("-o", "--output", metavar="DIR", required=True, help="output directory")
    p.add_argument("--runs-per-class", type=int, metavar="N", default=None,
                   help=f"give every class of every campaign N runs instead of the suite's sizes, in [{low}, {high}] "
                        f"(quick runs)")
    p.add_argument("--workers", type=int, metavar="N", default=None,
                   help=f"processes for generation and evaluation (default: the CPUs, here {available_cpus()})")
    p.add_argument("--resume", action="store_true", help="finish or reuse an earlier benchmark in DIR")
    p.add_argument("--diagnosers", metavar="A,B", default=None,
                   help="comma-separated diagnosers (default: every registered one but 'stored', which needs a "
                        "signal name, and 'ukf', the EKF's model and test at twice its cost)")
    p.set_defaults(func=run, interrupted_hint="finished datasets and evaluations are kept: run the same command "
                                              "with --resume to finish")


def run(args: argparse.Namespace) -> int:
    """Run the benchmark; print where the files are; return 0."""
    from ehadata.analysis.benchmark import run_benchmark
    from ehadata.commands.diagnoser_args import stderr_progress
    from ehadata.execution import available_cpus

    names = None if args.diagnosers is None else [n.strip() for n in args.diagnosers.split(",") if n.strip()]
    run_benchmark(args.suite, args.output, runs_per_class=args.runs_per_class,
                  workers=available_cpus() if args.workers is None else args.workers, resume=args.resume,
                  diagnosers=names, progress=stderr_progress("benchmark"))
    print(f"{args.output}/benchmark.md")
    return 0
