"""Options shared by ``evaluate``, ``roc`` and ``report``: ``--param`` and progress on stderr.

``--param NAME=VALUE`` (repeatable) sets a diagnoser hyperparameter, typed by the
parameter's annotation or default (:func:`ehadata.diagnosers.params.parse_param`). With
several diagnosers (``roc``, ``report``), ``NAME=VALUE`` applies to every listed diagnoser
that has the parameter and ``DIAGNOSER:NAME=VALUE`` to that one only; a name no listed
diagnoser has is refused with the list of their parameters.
"""

from __future__ import annotations

import sys
import time

PARAM_HELP = ("set a diagnoser hyperparameter, typed by its default (repeatable; e.g. dwell_s=0.05, latch=false, "
              "signal=tde_residual_m_s3, measurements=position,velocity; with several diagnosers "
              "DIAGNOSER:NAME=VALUE sets one of them)")


def add_param_option(parser) -> None:
    """Register ``--param NAME=VALUE`` (repeatable)."""
    parser.add_argument("--param", action="append", default=[], metavar="NAME=VALUE", help=PARAM_HELP)


def diagnoser_params(names, items) -> dict[str, dict]:
    """``{diagnoser name: {parameter: value}}`` from the ``--param`` strings.

    Raises
    ------
    ConfigError
        A malformed item, an unknown diagnoser prefix, a parameter none of ``names`` has
        (the message lists their parameters), or a value of the wrong type.
    """
    from ehadata.diagnosers import DIAGNOSERS
    from ehadata.diagnosers.params import parse_param
    from ehadata.errors import ConfigError

    out: dict[str, dict] = {n: {} for n in names}
    for item in items or ():
        assignment, sep, text = str(item).partition("=")
        if not sep or not assignment.strip():
            raise ConfigError(f"--param must be NAME=VALUE or DIAGNOSER:NAME=VALUE; got {item!r}")
        target, colon, name = assignment.rpartition(":")
        name = name.strip()
        if colon and target not in out:
            raise ConfigError(f"--param {item}: {target!r} is not one of the diagnosers given ({', '.join(names)})")
        targets = [target] if colon else [n for n in names if name in DIAGNOSERS[n].param_signature()]
        if not targets:
            allowed = sorted({p for n in names for p in DIAGNOSERS[n].param_signature()})
            raise ConfigError(f"--param {name}: not a parameter of {', '.join(names)}; allowed: {', '.join(allowed)}")
        for n in targets:
            out[n][name] = parse_param(DIAGNOSERS[n], name, text)
    return out


def stderr_progress(command: str):
    """A progress callback printing ``ehadata COMMAND [elapsed]: message`` lines on stderr."""
    start = time.monotonic()

    def say(message: str) -> None:
        print(f"ehadata {command} [{time.monotonic() - start:6.1f} s]: {message}", file=sys.stderr, flush=True)

    return say


__all__ = ["PARAM_HELP", "add_param_option", "diagnoser_params", "stderr_progress"]
