"""Tight-tolerance reference for the plant: scipy ``solve_ivp`` (Radau) restarted at every
controller sample and at every fault event, with the recorded command held over the sample."""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from ehadata.faults import fault_table
from ehadata.plant import plant_derivatives
from ehadata.simulation.steps import events as event_times

#: Absolute tolerances on position [m], velocity [m/s], pressure [Pa].
ATOL = [1e-13, 1e-11, 1e-4]


def radau_open_loop(scenario, u_samples, *, rtol=1e-10):
    """States at every sample instant for the given held commands ``u_samples`` (length n)."""
    pp = scenario.true_plant.vector()
    dp = scenario.disturbance.vector()
    ft = fault_table(scenario.faults, max(1, len(scenario.faults)))
    events = event_times(scenario)
    ts = scenario.sample_time_s
    x = scenario.initial_state()
    out = np.empty((len(u_samples), 3))
    for k, u in enumerate(u_samples):
        out[k] = x
        x = _hold(x, u, k * ts, (k + 1) * ts, events, pp, dp, ft, rtol)
    return out


def _hold(x, u, a, b, events, pp, dp, ft, rtol):
    """The plant over one sample [a, b] with ``u`` held, restarted at every event inside it."""
    cuts = [a] + [e for e in events if a < e < b] + [b]
    for lo, hi in zip(cuts[:-1], cuts[1:]):
        tm = 0.5 * (lo + hi)
        sol = solve_ivp(lambda t, z: plant_derivatives(t, z, u, pp, dp, ft, tm), (lo, hi), x,
                        method="Radau", rtol=rtol, atol=ATOL)
        x = sol.y[:, -1]
    return x


def radau_closed_loop(scenario, *, rtol=1e-10):
    """Closed loop with the plant integrated by Radau and the controller stepped in Python.

    Ideal sensors only (no noise, quantisation or sensor faults). Returns the states at every
    sample instant and the commands applied.
    """
    from ehadata.references import reference_derivatives

    ctrl = scenario.controller
    ts = scenario.sample_time_s
    params = ctrl.parameters(scenario.plant, ts)
    ref = np.empty(4)
    reference_derivatives(0.0, scenario.reference.vector(), ref)
    state = ctrl.initial_state(scenario.initial_measurement(), ref.copy(), params)
    pp = scenario.true_plant.vector()
    dp = scenario.disturbance.vector()
    ft = fault_table(scenario.faults, max(1, len(scenario.faults)))
    events = event_times(scenario)
    x = scenario.initial_state()
    n = scenario.n_samples
    out = np.empty((n, 3))
    u_out = np.empty(n)
    u_prev = 0.0
    for k in range(n):
        out[k] = x
        a, b = k * ts, (k + 1) * ts
        reference_derivatives(a, scenario.reference.vector(), ref)
        u, _, state = ctrl.step(a, x, ref, np.zeros(4), u_prev, params, state)
        u = float(np.clip(u[0], -scenario.u_max_v, scenario.u_max_v))
        u_out[k] = u_prev = u
        x = _hold(x, u, a, b, events, pp, dp, ft, rtol)
    return out, u_out
