"""The simulator, one second later per task: a generation with workers that lasts long enough
to be interrupted while they are busy (``python -c`` entry point :func:`main`)."""

from __future__ import annotations

import time

from ehadata.simulation import simulate as _simulate

DELAY_S = 1.0


def slow_simulate(*args, **kwargs):
    """:func:`ehadata.simulation.simulate` after :data:`DELAY_S`."""
    time.sleep(DELAY_S)
    return _simulate(*args, **kwargs)


def main(argv: list[str]) -> int:
    """``ehadata`` with the slow simulator (the workers import this module to unpickle it)."""
    import ehadata.simulation
    from ehadata.cli import main as cli

    ehadata.simulation.simulate = slow_simulate
    return cli(argv)
