"""``ehadata info FILE``: runs per class and split, signals, sizes, campaign summary."""

from __future__ import annotations

import argparse

from ehadata.commands import help_layout

def add_parser(subparsers) -> None:
    """Register ``info``."""
    p = subparsers.add_parser(
        "info", help="summarise a dataset (runs per class and split, signals, sizes)",
        description="Summarise a complete dataset: campaign, runs per class and split, statuses, "
                    "stored signals with their units, shapes and sizes, library versions.",
        **help_layout("ehadata info datasets/quickstart.h5"))
    p.add_argument("file", metavar="FILE", help="dataset file (.h5)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Print the summary; return 0."""
    from ehadata.dataset import dataset_info

    print(dataset_info(args.file).format())
    return 0
