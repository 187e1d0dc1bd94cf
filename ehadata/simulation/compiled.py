"""What a simulation compiles, and when.

Nothing of ehadata is compiled at import: ``import ehadata``, ``ehadata --help`` and every
``ehadata COMMAND --help`` compile nothing. The first :func:`~ehadata.simulation.simulate` of
a controller in a process compiles (or, on a warm cache, loads from numba's disk cache) what
its runs need, and nothing else (:func:`loop_kernels`):

* the controller's lane kernel, when it has one and the runs do not read the true state (the
  chapter-4 and chapter-6 families), else its scalar kernel; the other is a stub;
* the simulator loop (:func:`~ehadata.simulation.batch.simulate_batch`), one compiled loop for
  every controller (the kernels are passed to it as function pointers), compiled once.

So a chapter-4 run compiles the chapter-4 law it runs and the loop, never the chapter-5 or
chapter-6 kernels. Before numba starts compiling, one line on stderr says what and for how
long (:func:`ehadata.compilation.compile_notice`): the family's simulator when the loop is
compiled, the controller when only its kernel is; a process that finds another one compiling waits
for it and then loads from the cache (:func:`ehadata.compilation.compile_lock`). numba's cache
folder is keyed by the sources compiled code depends on (:func:`ehadata.numba_cache_dir`), so the next run,
in any process, starts at once. ``docs/performance.md`` lists the measured times.
"""

from __future__ import annotations

from ehadata.compilation import compile_lock, compile_notice
from ehadata.controllers.base import (KERNEL_SIGNATURE, LANE_KERNEL_SIGNATURE, compiled, compiled_kernel,
                                      compiled_lane_kernel, no_kernel, no_lane_kernel)

#: What the notice calls each family's compiled code.
FAMILY_NAMES = {"ch4": "the chapter-4 simulator", "ch5": "the chapter-5 simulator",
                "ch6": "the chapter-6 simulator", "open-loop": "the open-loop simulator"}
#: The cold-cache compile time of the simulator loop and a family's first kernel [s of CPU time,
#: which is the wall time on a quiet machine: numba compiles on one core], for the notice
#: (docs/performance.md, "Cold start").
COMPILE_SECONDS = {"ch4": 55.0, "ch5": 50.0, "ch6": 130.0, "open-loop": 50.0}
#: The cold-cache compile time of one more kernel once the loop is there [s], for the notice.
KERNEL_SECONDS = {"ch4": 5.0, "ch5": 3.0, "ch6": 85.0, "open-loop": 1.0}

_ready: dict[tuple[type, bool], tuple] = {}


def loop_kernels(controller_type: type, *, use_lanes: bool):
    """The scalar and lane kernels to pass to :func:`~ehadata.simulation.batch.simulate_batch`
    for runs of ``controller_type``, compiled, and the loop compiled (module docstring).

    The loop is compiled (or loaded) first: when that compiles, the notice names the family's
    simulator; when it only loads, a compilation of the kernel alone names the controller.

    Parameters
    ----------
    controller_type : type
        A :class:`~ehadata.controllers.base.Controller` subclass.
    use_lanes : bool
        The loop calls the lane kernel (the class has one and no run reads the true state).

    Returns
    -------
    (kernel, lane_kernel) : numba dispatchers
    """
    key = (controller_type, use_lanes)
    if key not in _ready:
        from ehadata.simulation.batch import SIMULATE_BATCH_SIGNATURE, simulation_loop

        family = controller_type.family
        label = controller_type.name or controller_type.__name__
        what = FAMILY_NAMES.get(family, f"the simulator for {label}")
        with compile_lock(what), compile_notice(what, COMPILE_SECONDS.get(family)) as notice:
            compiled(simulation_loop, SIMULATE_BATCH_SIGNATURE, only=True)
            if not notice.printed:
                notice.announce(f"the {label} controller", KERNEL_SECONDS.get(family))
            if use_lanes:
                kernels = (compiled(no_kernel, KERNEL_SIGNATURE), compiled_lane_kernel(controller_type))
            else:
                kernels = (compiled_kernel(controller_type), compiled(no_lane_kernel, LANE_KERNEL_SIGNATURE))
        _ready[key] = kernels
    return _ready[key]
