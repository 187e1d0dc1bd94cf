"""``ehadata report FILE -o REPORT.html``: one self-contained page comparing the applicable diagnosers.

The default set is :data:`ehadata.diagnosers.DEFAULT_REPORT`: every registered diagnoser except
``stored`` (needs ``signal=``) and ``ukf`` (the EKF's model and test at about twice the EKF's
cost). Measured on the quickstart file (160 runs x 10 s at 1 kHz, 2 cores): about a minute,
of which the EKF is roughly 35 s of CPU; the UKF would add about 80 s.
"""

from __future__ import annotations

import argparse

from ehadata.commands import help_layout
from ehadata.commands.diagnoser_args import add_param_option


def add_parser(subparsers) -> None:
    """Register ``report``."""
    from ehadata.commands.diagnoser_names import DEFAULT_REPORT_NAMES

    p = subparsers.add_parser("report", help="HTML report comparing every applicable diagnoser",
                              description="Evaluate the diagnosers that apply to the file and write one "
                                          "self-contained HTML page (plots embedded). Default diagnosers: "
                                          f"{', '.join(DEFAULT_REPORT_NAMES)}; 'stored' needs a signal name and 'ukf' "
                                          "is left out for time (the same model and test as 'ekf' at about "
                                          "twice its cost), so that the report on the quickstart file takes "
                                          "about a minute. Add them with --diagnosers. Progress goes to stderr.",
                              **help_layout("ehadata report datasets/quickstart.h5 -o datasets/quickstart_report.html",
                                            "ehadata report datasets/quickstart.h5 -o quick.html "
                                            "--diagnosers fdtde-stored,pca,random-forest"))
    p.add_argument("file", metavar="FILE", help="dataset file (.h5)")
    p.add_argument("-o", "--output", required=True, metavar="REPORT.html")
    p.add_argument("--diagnosers", metavar="A,B,...",
                   help="evaluate these diagnosers instead of the default set (e.g. add ukf)")
    add_param_option(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Write the report; return 0."""
    from ehadata.analysis.report import write_report
    from ehadata.commands.diagnoser_args import diagnoser_params, stderr_progress
    from ehadata.diagnosers import DEFAULT_REPORT, make_diagnoser

    names = list(DEFAULT_REPORT)
    if args.diagnosers:
        names = [n.strip() for n in args.diagnosers.split(",") if n.strip()]
        for n in names:
            make_diagnoser(n)
    params = diagnoser_params(names, args.param)
    out = write_report(args.file, args.output, names=names, params=params, progress=stderr_progress("report"))
    print(f"wrote {out}")
    return 0
