"""Progress report of a generation on stderr: runs done, runs/s and ETA.

On a terminal the line is redrawn in place (``\\r``); otherwise (a log file, CI) a plain
line is printed at most every ``interval_s`` seconds, and at the end. Used as a context
manager, a report ends its line however the phase ends (an error message then starts a
line of its own).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from typing import TextIO

BAR_WIDTH = 24


def _duration(seconds: float) -> str:
    seconds = int(round(seconds))
    h, rest = divmod(seconds, 3600)
    m, s = divmod(rest, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m:02d}:{s:02d}"


class Progress:
    """Counts finished runs and reports them.

    Parameters
    ----------
    total : int
        Runs to do in this phase.
    label : str
        Phase name shown first (``simulate``, ``merge``).
    done : int
        Runs already done before this phase started (resumed runs); not counted in runs/s.
    stream : file, optional
        Default ``sys.stderr``.
    interval_s : float
        Minimum time between plain (non-terminal) lines.
    clock : callable
        Monotonic clock in seconds (injectable for tests).
    """

    def __init__(self, total: int, *, label: str, done: int = 0, stream: TextIO | None = None,
                 interval_s: float = 5.0, clock: Callable[[], float] = time.monotonic) -> None:
        self.total = total
        self.label = label
        self.done = done
        self._start_done = done
        self._stream = sys.stderr if stream is None else stream
        self._tty = bool(getattr(self._stream, "isatty", lambda: False)())
        self._interval_s = interval_s
        self._clock = clock
        self._t0 = clock()
        self._last = -float("inf")

    def line(self, now: float | None = None) -> str:
        """The report at clock time ``now`` (default: the clock's), e.g.
        ``simulate [#####...] 120/600 runs  9.8 runs/s  ETA 00:49  elapsed 00:12``."""
        elapsed = (self._clock() if now is None else now) - self._t0
        new = self.done - self._start_done
        rate = new / elapsed if elapsed > 0 else 0.0
        left = self.total - self.done
        eta = _duration(left / rate) if rate > 0 else "--:--"
        filled = BAR_WIDTH * self.done // self.total if self.total else BAR_WIDTH
        bar = "#" * filled + "." * (BAR_WIDTH - filled)
        return (f"{self.label} [{bar}] {self.done}/{self.total} runs  {rate:.1f} runs/s  "
                f"ETA {eta}  elapsed {_duration(elapsed)}")

    def update(self, runs: int) -> None:
        """Count ``runs`` more finished runs and report if it is time to."""
        self.done += runs
        now = self._clock()
        if self._tty:
            self._stream.write("\r" + self.line(now))
            self._stream.flush()
        elif now - self._last >= self._interval_s or self.done >= self.total:
            self._last = now
            self._stream.write(self.line(now) + "\n")
            self._stream.flush()

    def close(self) -> None:
        """End the report (a newline after a terminal bar)."""
        if self._tty:
            self._stream.write("\n")
            self._stream.flush()

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
