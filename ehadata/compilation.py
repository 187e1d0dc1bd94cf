"""How ehadata's functions are compiled: LLVM loop interleaving, the compile notice and lock.

Three things, all about numba compiling ehadata's own functions (numba's ``numba:compile``
event fires only when numba really compiles, never when it loads from its disk cache):

* loop interleaving (below), set around every compilation of an ehadata function;
* :func:`compile_notice`, which prints one line on stderr before the first compilation
  inside it, so that a first run says why it waits;
* :func:`compile_lock`, which lets one process compile while the other processes that need
  the same code wait for it and then load it from the cache (the workers of ``ehadata
  generate`` on a cold cache).

Loop interleaving
-----------------

Why: the simulator's lane loops (the SOED sub-steps, the observers) are vectorised across
runs, and each vector iteration is one long dependency chain (the ``|x|^(2/3)`` and ``sqrt``
of ten SOED sub-steps). The CPU's reorder window holds only two or three such iterations, so
the loops are bound by latency, not by arithmetic. Interleaving two vector iterations in the
same loop body (LLVM's ``-force-vector-interleave=2``; its cost model picks 1 for these loops)
gives the core two independent chains to overlap.

The simulator's RK4 lane loops (``ehadata.simulation.lanes.rk4_lanes``) are *not* interleaved:
LLVM ignores a forced count in a loop with a dependence of known distance, and those loops read
and write one flat state array whose rows are a block apart (LLVM's remark: "Ignoring
user-specified interleave count due to possibly unsafe dependencies"); forcing it there gains
nothing. For the same reason the SOED sub-steps stay on the kernel's own (row, lane) arrays,
whose row stride is a run-time value. docs/performance.md gives the measured figures.

Bits: interleaving reorders independent iterations only. Without ``fastmath`` (ehadata uses
none) LLVM neither vectorises nor interleaves floating-point reductions, so every run's
arithmetic, and so every simulated bit, is the same with and without it.

Scope: the option is an LLVM-wide setting. A numba event listener sets it when numba starts
compiling a function defined in an ``ehadata`` module and restores the default (0: LLVM's cost
model decides) when the outermost such compilation ends, so the user's own numba functions
are compiled as they would be without ehadata. A user who sets ``-force-vector-interleave``
themselves through llvmlite finds it reset to 0 after ehadata compiles. Loading from numba's
cache compiles nothing and triggers nothing.

Every ehadata module that defines compiled functions imports this module first (a test checks
it), so that the listener is installed before any of them is compiled.
"""

from __future__ import annotations

import os
import sys
from contextlib import contextmanager
from pathlib import Path

import llvmlite.binding as llvm
from numba.core import config, event

try:
    import fcntl
except ImportError:  # pragma: no cover - Windows: no lock, every process compiles for itself
    fcntl = None

#: LLVM's loop interleave count for ehadata's loops
INTERLEAVE = 2


def _is_ours(ev) -> bool:
    dispatcher = (ev.data or {}).get("dispatcher")
    module = getattr(getattr(dispatcher, "py_func", None), "__module__", None) or ""
    return module == "ehadata" or module.startswith("ehadata.")


class _Interleave(event.Listener):
    """Sets the interleave count around the outermost compilation of an ehadata function
    (numba compiles under its global compiler lock, so the depth count needs no lock)."""

    def __init__(self):
        self.depth = 0

    def on_start(self, ev):
        if _is_ours(ev):
            self.depth += 1
            if self.depth == 1:
                llvm.set_option("", f"-force-vector-interleave={INTERLEAVE}")

    def on_end(self, ev):
        if _is_ours(ev):
            self.depth -= 1
            if self.depth == 0:
                llvm.set_option("", "-force-vector-interleave=0")


LISTENER = _Interleave()
event.register("numba:compile", LISTENER)


def notice_line(what: str, about_s: float | None = None) -> str:
    """The compile notice: ``ehadata: compiling WHAT for this machine (once, about N s on 2
    cores; later runs load it from the cache) ...``."""
    about = f"about {about_s:.0f} s on 2 cores; " if about_s else ""
    return f"ehadata: compiling {what} for this machine (once, {about}later runs load it from the cache) ..."


class _Notice(event.Listener):
    """Prints :attr:`line` before the first compilation of an ehadata function, once."""

    def __init__(self, line: str, stream):
        self.line = line
        self.stream = stream
        self.printed = False

    def announce(self, what: str, about_s: float | None = None) -> None:
        """Name ``what`` in the line, if it has not been printed yet."""
        self.line = notice_line(what, about_s)

    def on_start(self, ev):
        if not self.printed and _is_ours(ev):
            self.printed = True
            print(self.line, file=self.stream or sys.stderr, flush=True)

    def on_end(self, ev):
        pass


@contextmanager
def compile_notice(what: str, about_s: float | None = None, *, stream=None):
    """Announce, on stderr, a compilation that happens inside the block; stay silent otherwise.

    The line (:func:`notice_line`) is printed when numba starts compiling the first ehadata
    function in the block (a miss in numba's disk cache); the block may rename what it
    compiles until then (``notice.announce``).

    Parameters
    ----------
    what : str
        What is compiled, e.g. ``"the chapter-4 simulator"``.
    about_s : float, optional
        The measured compile time, for the line.
    stream : file, optional
        Where the line goes (default ``sys.stderr``).
    """
    notice = _Notice(notice_line(what, about_s), stream)
    with event.install_listener("numba:compile", notice):
        yield notice


def _lock_path() -> Path | None:
    folder = config.CACHE_DIR
    if not folder or fcntl is None:
        return None
    try:
        Path(folder).mkdir(parents=True, exist_ok=True)
    except OSError:
        return None
    return Path(folder) / ".ehadata-compile.lock"


@contextmanager
def compile_lock(what: str, *, stream=None):
    """Hold the compile lock of numba's cache folder for the block.

    A process that finds the lock held waits for it. If the holder is not a sibling (a process
    with the same parent, as the workers of one ``ehadata generate`` are), it says so on
    stderr first, naming the holder. Without ``fcntl`` (Windows) or a writable cache folder,
    there is no lock and the block runs at once.
    """
    path = _lock_path()
    if path is None:
        yield
        return
    try:
        handle = open(path, "a+")
    except OSError:
        yield
        return
    with handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.seek(0)
            holder = handle.read().split()
            if len(holder) != 2 or holder[1] != str(os.getppid()):
                who = f"process {holder[0]}" if holder else "another process"
                print(f"ehadata: waiting for {who}, which is compiling {what}", file=stream or sys.stderr,
                      flush=True)
            fcntl.flock(handle, fcntl.LOCK_EX)
        handle.seek(0)
        handle.truncate()
        handle.write(f"{os.getpid()} {os.getppid()}")
        handle.flush()
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)
