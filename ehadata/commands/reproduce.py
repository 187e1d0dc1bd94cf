"""``ehadata reproduce``: rerun the thesis's experiments and print our numbers beside its.

``ehadata reproduce ch4|ch5|ch6|all [--json FILE] [--plots DIR]``. The JSON holds one key per
chapter when ``all`` is given, else the chapter's results (see ``ehadata.reproduce.chN``);
values of diverged runs (NaN) are written as ``null``.
"""

from __future__ import annotations

import argparse
import importlib
import json
import math
import os
import sys
from pathlib import Path

from ehadata.commands import help_layout
from ehadata.errors import ConfigError
from ehadata.reproduce import CHAPTERS


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """Register the ``reproduce`` sub-command."""
    parser = subparsers.add_parser(
        "reproduce", help="reproduce the thesis's chapter results",
        description="Rerun the thesis's experiments of one chapter (or all) and print our numbers beside "
                    "the thesis's, with a verdict per item (docs/reproduction.md).",
        **help_layout("ehadata reproduce ch4 --json datasets/ch4.json --plots datasets/plots"))
    parser.add_argument("chapter", metavar="{" + ",".join(CHAPTERS + ("all",)) + "}")
    parser.add_argument("--json", type=Path, default=None, metavar="FILE", help="write the results as JSON")
    parser.add_argument("--plots", type=Path, default=None, metavar="DIR", help="write figures (PNG) here")
    parser.set_defaults(func=run)


def _module(chapter: str):
    try:
        return importlib.import_module(f"ehadata.reproduce.{chapter}")
    except ModuleNotFoundError as exc:
        if exc.name == f"ehadata.reproduce.{chapter}":
            raise ConfigError(f"chapter {chapter} has no reproduction in this build") from None
        raise


def _json_safe(value):
    """NaN and inf (diverged runs) become null: strict JSON has no NaN."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {str(k): _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    if hasattr(value, "item") and callable(value.item):  # numpy scalars
        return _json_safe(value.item())
    return value


def run(args: argparse.Namespace) -> int:
    """Run the requested chapters; print each table; write JSON and plots on request."""
    if args.chapter not in CHAPTERS + ("all",):
        raise ConfigError(f"chapter must be one of {', '.join(CHAPTERS + ('all',))}; got {args.chapter!r}")
    chapters = CHAPTERS if args.chapter == "all" else (args.chapter,)
    if args.json is not None and not args.json.parent.is_dir():
        raise ConfigError(f"--json: directory {args.json.parent} does not exist")
    results = {}
    for chapter in chapters:
        module = _module(chapter)
        res = module.reproduce(plots_dir=args.plots, progress=lambda msg: print(msg, file=sys.stderr))
        results[chapter] = res
        print(module.format_table(res))
        print()
    if args.json is not None:
        payload = results if args.chapter == "all" else results[args.chapter]
        partial = args.json.with_name(args.json.name + ".partial")
        partial.write_text(json.dumps(_json_safe(payload), indent=2, allow_nan=False))
        os.replace(partial, args.json)
        print(f"wrote {args.json}")
    return 0
