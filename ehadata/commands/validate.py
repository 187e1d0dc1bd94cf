"""``ehadata validate FILE``: exit 0 when the dataset is complete and sound, 1 otherwise."""

from __future__ import annotations

import argparse
import sys

from ehadata.commands import help_layout

def add_parser(subparsers) -> None:
    """Register ``validate``."""
    p = subparsers.add_parser(
        "validate", help="check a dataset: schema, checksums, statuses, completeness",
        description="Check a dataset file: schema and attributes, dimensions, every chunk's "
                    "Fletcher-32 checksum, run statuses, and the runs against the campaign stored "
                    "in the file. Exit status 0 when sound, 1 when a problem is found.",
        **help_layout("ehadata validate datasets/quickstart.h5"))
    p.add_argument("file", metavar="FILE", help="dataset file (.h5)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Print the verdict; return 0 (sound) or 1 (problems)."""
    from ehadata.dataset import validate_dataset

    problems = validate_dataset(args.file)
    if problems:
        for problem in problems:
            print(f"{args.file}: {problem}", file=sys.stderr)
        return 1
    print(f"{args.file}: OK")
    return 0
