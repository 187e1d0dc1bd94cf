"""Sensor-fault dynamics ``f' = d_s f + theta(t)`` (6.2), integrated alongside the plant.

Each sensor fault is one row of the run's fault table (:func:`ehadata.faults.fault_table`):
``FT_P0`` the channel, ``FT_P0 + 1`` the pole ``d_s`` [1/s], ``FT_P0 + 2`` the kind of
``theta`` (:data:`THETA_CONSTANT` ...), then its offset, amplitude, angular frequency and
phase (the slope for a ramp). The state ``f`` of every fault of a run is a row ``sf`` that
the simulator adds to the measured channel (:mod:`ehadata.simulation.batch`).
"""

from __future__ import annotations

import math

import numba as nb

from ehadata import compilation  # noqa: F401  (interleaves the loops compiled below; see ehadata.compilation)
from ehadata.faults import FT_END, FT_KIND, FT_ONSET, FT_P0, KIND_SENSOR
from ehadata.rk4 import rk4_update

#: Codes of ``theta``'s kind in the fault table (the order of :data:`ehadata.faults.THETA_KINDS`)
THETA_CONSTANT, THETA_SINE, THETA_SAWTOOTH, THETA_RAMP, THETA_STEP = range(5)


@nb.njit(cache=True, inline="always")
def theta(t, h, row):
    """theta of a sensor-fault row (6.2) at ``t``, ``t + h/2`` and ``t + h`` (the RK4 stage
    times of a step ``h``)."""
    kind = int(row[FT_P0 + 2])
    off = row[FT_P0 + 3]
    amp = row[FT_P0 + 4]
    w = row[FT_P0 + 5]
    ph = row[FT_P0 + 6]
    t0, tm, t1 = t, t + 0.5 * h, t + h
    if kind == THETA_SINE:
        return (off + amp * math.sin(w * t0 + ph), off + amp * math.sin(w * tm + ph),
                off + amp * math.sin(w * t1 + ph))
    if kind == THETA_SAWTOOTH:
        x0, xm, x1 = (w * t0 + ph) / (2.0 * math.pi), (w * tm + ph) / (2.0 * math.pi), (w * t1 + ph) / (2.0 * math.pi)
        return (off + amp * (2.0 * (x0 - math.floor(x0)) - 1.0), off + amp * (2.0 * (xm - math.floor(xm)) - 1.0),
                off + amp * (2.0 * (x1 - math.floor(x1)) - 1.0))
    if kind == THETA_RAMP:  # ph holds the slope for ramps
        return off + ph * (t0 - row[FT_ONSET]), off + ph * (tm - row[FT_ONSET]), off + ph * (t1 - row[FT_ONSET])
    return off, off, off


@nb.njit(cache=True, inline="always")
def sensor_fault_step(t, h, tm, sf, ft, n_faults):
    """Advance every dynamic sensor-fault state ``sf[i]`` over one plant step ``[t, t + h]``
    whose midpoint is ``tm`` (classical RK4 on the linear ODE (6.2); a step bias has no
    dynamics and takes its value at the step's end).

    The step is :mod:`ehadata.rk4`'s, on the scalar ODE of each fault.
    """
    for i in range(n_faults):
        if ft[i, FT_KIND] != KIND_SENSOR:
            continue
        if int(ft[i, FT_P0 + 2]) == THETA_STEP:  # no dynamics: the bias as it is at the step's end
            t1 = t + h
            sf[i] = ft[i, FT_P0 + 3] if ft[i, FT_ONSET] <= t1 < ft[i, FT_END] else 0.0
            continue
        if tm < ft[i, FT_ONSET] or tm >= ft[i, FT_END]:
            sf[i] = 0.0
            continue
        d = ft[i, FT_P0 + 1]
        f = sf[i]
        th0, thm, th1 = theta(t, h, ft[i])
        k1 = d * f + th0
        k2 = d * (f + 0.5 * h * k1) + thm
        k3 = d * (f + 0.5 * h * k2) + thm
        k4 = d * (f + h * k3) + th1
        sf[i] = rk4_update(f, h, k1, k2, k3, k4)
