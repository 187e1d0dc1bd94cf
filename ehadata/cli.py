"""Command-line entry point ``ehadata``.

Each sub-command lives in its own module of :mod:`ehadata.commands` and exposes
``add_parser(subparsers)``, which registers the sub-command and sets ``func`` (a callable
``func(args) -> int``) as the parser default. Errors raised on purpose by the package
(:class:`ehadata.errors.EhadataError`, bad values) become one line on stderr and exit
status 2, never a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from ehadata.errors import EhadataError

#: Sub-command modules, in the order ``ehadata --help`` lists them.
COMMAND_MODULES = (
    "simulate",
    "reproduce",
    "design_nuio",
    "generate",
    "validate",
    "info",
    "windows",
    "evaluate",
    "roc",
    "report",
)


class _Parser(argparse.ArgumentParser):
    """An argument parser whose usage errors are one line and exit with status 2."""

    def error(self, message: str) -> None:  # noqa: D401 - argparse API
        self.exit(2, f"ehadata {self.prog.split(' ', 1)[-1]}: error: {message}\n"
                  if " " in self.prog else f"ehadata: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    """Build the ``ehadata`` parser with every available sub-command."""
    parser = _Parser(prog="ehadata", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in COMMAND_MODULES:
        try:
            module = importlib.import_module(f"ehadata.commands.{name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"ehadata.commands.{name}":
                continue  # sub-command not part of this build
            raise
        module.add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the CLI; return the process exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except (EhadataError, ValueError, OSError) as exc:
        message = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        print(f"ehadata {args.command}: error: {message}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"ehadata {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
