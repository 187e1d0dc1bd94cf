"""Command-line entry point ``ehadata``.

Each sub-command lives in its own module of :mod:`ehadata.commands` and exposes
``add_parser(subparsers)``, which registers the sub-command and sets ``func`` (a callable
``func(args) -> int``) as the parser default. Errors raised on purpose by the package
(:class:`ehadata.errors.EhadataError`, bad values) become one line on stderr and exit
status 2, never a traceback. ``ehadata --version`` prints ``ehadata X.Y.Z`` without
importing any sub-command (so nothing is compiled or even imported from numba).

SIGTERM (and SIGHUP, unless it is ignored, as under ``nohup``) stops a command the way
Ctrl-C does: one line on stderr and exit status 128 + the signal number (130 for SIGINT,
143 for SIGTERM). A command may set ``interrupted_hint`` as a parser default, a sentence
added to that line (``generate``: how to resume). Further signals during the clean-up are
ignored.
"""

from __future__ import annotations

import argparse
import importlib
import itertools
import signal
import sys
import threading

from ehadata import __version__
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
    "benchmark",
)


DESCRIPTION = """\
Simulate a valve-controlled electro-hydraulic actuator with the fault-tolerant controllers
of chapters 4-6 of the thesis, write labelled fault-diagnosis datasets (HDF5) and evaluate
fault diagnosers on them offline."""

EPILOG = """\
Every command has its own help with an example: ehadata COMMAND --help.
examples:
  ehadata generate generators/quickstart.toml -o datasets/quickstart.h5
  ehadata report datasets/quickstart.h5 -o datasets/quickstart_report.html"""


class _Parser(argparse.ArgumentParser):
    """An argument parser whose usage errors are one line and exit with status 2."""

    def error(self, message: str) -> None:  # noqa: D401 - argparse API
        self.exit(2, f"ehadata {self.prog.split(' ', 1)[-1]}: error: {message}\n"
                  if " " in self.prog else f"ehadata: error: {message}\n")


def _root_parser() -> argparse.ArgumentParser:
    """The top-level parser and its own options, without any sub-command."""
    parser = _Parser(prog="ehadata", description=DESCRIPTION, epilog=EPILOG,
                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="version", version=f"ehadata {__version__}",
                        help="print the package version and exit")
    return parser


def build_parser() -> argparse.ArgumentParser:
    """Build the ``ehadata`` parser with every available sub-command."""
    parser = _root_parser()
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


class Interrupted(KeyboardInterrupt):
    """A stopping signal, raised where the main thread is (like Ctrl-C's KeyboardInterrupt)."""

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum


#: Signals that stop a command like Ctrl-C.
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


def _stop(signum: int, frame) -> None:  # noqa: ARG001 - signal handler API
    for s in STOP_SIGNALS:  # one clean stop: the clean-up is not interrupted again
        if signal.getsignal(s) is _stop:
            signal.signal(s, signal.SIG_IGN)
    raise Interrupted(signum)


def _install_stop_handlers() -> dict:
    """Route the stop signals to :func:`_stop`; return the handlers they had."""
    if threading.current_thread() is not threading.main_thread():
        return {}
    previous = {}
    for s in STOP_SIGNALS:
        handler = signal.getsignal(s)
        if handler is signal.SIG_IGN or handler is None:
            continue  # ignored on purpose (nohup, a shell's background job) or set outside Python
        previous[s] = handler
        signal.signal(s, _stop)
    return previous


def main(argv: list[str] | None = None) -> int:
    """Run the CLI; return the process exit status."""
    argv = sys.argv[1:] if argv is None else list(argv)
    if "--version" in itertools.takewhile(lambda arg: arg.startswith("-"), argv):
        _root_parser().parse_args(["--version"])  # prints the version, exits: nothing imported
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    previous = _install_stop_handlers()
    try:
        return int(args.func(args) or 0)
    except (EhadataError, ValueError, OSError) as exc:
        message = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        print(f"ehadata {args.command}: error: {message}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:
        signum = getattr(exc, "signum", signal.SIGINT)
        hint = getattr(args, "interrupted_hint", None)
        print(f"ehadata {args.command}: interrupted by {signal.Signals(signum).name}"
              + (f"; {hint}" if hint else ""), file=sys.stderr)
        return 128 + signum
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
