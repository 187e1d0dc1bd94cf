"""LLVM loop interleaving for ehadata's compiled functions, and only for them.

Why: the simulator's lane loops (the SOED sub-steps, the observers) are vectorised across
runs, and each vector iteration is one long dependency chain (the ``|x|^(2/3)`` and ``sqrt``
of ten SOED sub-steps). The CPU's reorder window holds only two or three such iterations, so
the loops are bound by latency, not by arithmetic. Interleaving two vector iterations in the
same loop body (LLVM's ``-force-vector-interleave=2``; its cost model picks 1 for these loops)
gives the core two independent chains to overlap. Measured on the 2-core benchmark machine:
the SOED sub-step loop 8.0-8.7 to 5.3-6.3 ns per run and sub-step, the ch4 closed loop 41.0
to 38.7 ms per 30 s run (medians).

The simulator's RK4 lane loops (``ehadata.simulation._rk4_lanes``) are *not* interleaved: LLVM
ignores a forced count in a loop with a dependence of known distance, and those loops read and
write one flat state array whose rows are a block apart (LLVM's remark: "Ignoring
user-specified interleave count due to possibly unsafe dependencies"). Forcing it on the single
RK4 loop of 0.4.0 anyway (a constant trip count lifts the objection) measured no gain, 43.7
against 45.6 ns per run and step. For the same reason the SOED sub-steps stay on the kernel's
own (row, lane) arrays, whose row stride is a run-time value: on a workspace with rows a
constant distance apart they are not interleaved, 4.5 against 6.3 ns per run and sub-step.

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

import llvmlite.binding as llvm
from numba.core import event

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
