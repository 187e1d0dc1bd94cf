"""The classical fourth-order Runge-Kutta step, written once for every RK4 of ehadata.

For ``x' = f(t, x)`` and a step ``h``::

    k1 = f(t, x)                    k2 = f(t + h/2, x + h/2 k1)
    k3 = f(t + h/2, x + h/2 k2)     k4 = f(t + h, x + h k3)
    x(t + h) = x + h/6 (k1 + 2 k2 + 2 k3 + k4)                      (rk4_update)

Where it is used, and why two forms are written out:

* :func:`ehadata.plant.rk4_core`, the plant (3.6) of one run over one step, and
  :func:`ehadata.simulation.sensor_faults.sensor_fault_step`, the sensor faults (6.2), call
  :func:`rk4_update` on the slopes of their own right-hand sides.
* :func:`ehadata.simulation.lanes.rk4_lanes`, the plant of a block of runs, evaluates the four
  stages as four loops over the runs (so that they vectorise) and keeps the weighted sum of
  the slopes between them: ``k1``, then ``+ 2 k2``, then ``+ 2 k3``, then ``h/6 (sum + k4)``,
  the operations of :func:`rk4_update` in its order, so a run in a block has the bits of
  :func:`ehadata.plant.rk4_core`.
* :func:`ehadata.observers.nuio.nuio_bank_lanes` integrates the NUIO bank, a linear system
  over a step (its valve term linearised at the step's start), and sums the two middle
  slopes first, ``k1 + 2 (k2 + k3) + k4``: a different rounding, kept so that the chapter-6
  results keep their bits.
"""

from __future__ import annotations

import numba as nb

from ehadata import compilation  # noqa: F401  (interleaves the loops compiled below; see ehadata.compilation)


@nb.njit(cache=True, inline="always", error_model="numpy")
def rk4_update(x, h, k1, k2, k3, k4):
    """``x + h/6 (k1 + 2 k2 + 2 k3 + k4)`` for a scalar component (module docstring)."""
    return x + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
