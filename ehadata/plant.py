"""Third-order EHA plant (3.6) with disturbances and faults, as pure compiled functions.

State ``x = [y, y', P_L]`` (position [m], velocity [m/s], load pressure [Pa]):

* ``x1' = x2``
* ``x2' = -(B/m) x2 + (A/m) x3 - (F_fric(x2) + F_ext(t))/m``                     (3.4), (3.7)
* ``x3' = (4 beta_e/V_c) (-A x2 - C_0 x3 - q_f(t, x3) + Q_L + Q_Li(t))``          (3.1), RES-1
* ``Q_L = k_t u_f sqrt(max(P_s - sgn(u_f) x3, 0))``, ``u_f = nu(t) u + zeta_u(t)``  (3.2), (3.10)
* ``q_f = C_t(t) x3 (x3^2 + p_tr^2)^(-1/4)`` (-> ``C_t sqrt|x3| sgn x3`` for p_tr = 0)  (3.8), docs/model.md §11

The functions take the packed vectors of :meth:`PlantParameters.vector` and
:meth:`Disturbance.vector` as tuples (one run's column of the simulator's (field, run) arrays,
:func:`plant_column`), and the run's table of :func:`ehadata.faults.fault_table`; time comes
first and parameters last. :func:`plant_derivatives` is the same right-hand side
as an array function, used by the reference integrator in the tests.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from ehadata import compilation  # noqa: F401  (interleaves the loops compiled below; see ehadata.compilation)
from ehadata import vecmath as vm
from ehadata.rk4 import rk4_update
from ehadata.faults import (FT_END, FT_KIND, FT_ONSET, FT_P0, KIND_LEAKAGE, KIND_LOE, KIND_VBIAS)

# PlantParameters.vector() layout
PP_BM, PP_WA, PP_PA, PP_PB, PP_PC, PP_PS, PP_K4, PP_INVM, PP_PTR, PP_A = range(10)
# Disturbance.vector() layout
(DP_KV, DP_FC, DP_INVVS, DP_F0, DP_FA, DP_FW, DP_QA, DP_QW, DP_START, DP_LEAK,
 DP_LEAK_START) = range(11)


@nb.njit(cache=True, inline="always", error_model="numpy")
def fault_row(t, t_active, kind, onset, end, a, b):
    """One fault-table row's share of (C_t, nu, zeta_u) at ``t``: ``(C_t term, nu factor, zeta term)``.

    Which faults are present is decided at ``t_active`` (the midpoint of the current
    integration segment, which never straddles an onset or end), so that an RK stage placed
    exactly on an onset sees the fault state of its own segment. ``a, b`` are the row's first
    two kind-specific parameters. An absent row returns the identities ``(0, 1, 0)``, so that
    summing every row of a padded table gives the same bits as summing the present ones.
    Branch-free (every candidate is computed, then selected), so that loops over runs vectorise.
    """
    present = onset <= t_active < end
    age = max(t - onset, 0.0)
    ct = a if math.isinf(b) else a * (1.0 - vm.exp(-b * age))
    nu = 1.0 - (1.0 - a) * age / b if b > 0.0 and age < b else a
    return (ct if present and kind == KIND_LEAKAGE else 0.0, nu if present and kind == KIND_LOE else 1.0,
            a if present and kind == KIND_VBIAS else 0.0)


@nb.njit(cache=True, error_model="numpy")
def actuator_faults(t, t_active, ft, n_faults):
    """Leakage coefficient C_t(t) (3.9), effectiveness nu(t) and valve bias zeta_u(t) [V].

    The sum over the first ``n_faults`` rows of the fault table ``ft`` of :func:`fault_row`.
    For one run at a time (the lane loops sum :func:`fault_row` themselves), so compiled as a
    function of its own rather than inlined into each caller.
    """
    ct = 0.0
    nu = 1.0
    zeta = 0.0
    for i in range(n_faults):
        c, n, z = fault_row(t, t_active, ft[i, FT_KIND], ft[i, FT_ONSET], ft[i, FT_END], ft[i, FT_P0],
                            ft[i, FT_P0 + 1])
        ct += c
        nu *= n
        zeta += z
    return ct, nu, zeta


@nb.njit(cache=True, inline="always", error_model="numpy")
def orifice_flow(ct, p, p_tr):
    """Leakage-fault flow ``C_t p (p^2 + p_tr^2)^(-1/4)`` (3.8), docs/model.md §11 [m^3/s]."""
    if ct == 0.0:
        return 0.0
    if p_tr == 0.0:
        return ct * math.copysign(math.sqrt(abs(p)), p)
    return ct * p / math.sqrt(math.sqrt(p * p + p_tr * p_tr))


@nb.njit(cache=True, inline="always", error_model="numpy")
def plant_column(pp, lane):
    """Column ``lane`` of the (field, run) plant-parameter array as a tuple (a value: the inlined
    helpers below take tuples, not arrays, so they add no reference counting to the loops)."""
    return (pp[0, lane], pp[1, lane], pp[2, lane], pp[3, lane], pp[4, lane], pp[5, lane], pp[6, lane],
            pp[7, lane], pp[8, lane], pp[9, lane])


@nb.njit(cache=True, inline="always", error_model="numpy")
def disturbance_column(dp, lane):
    """Column ``lane`` of the (field, run) disturbance array as a tuple (see :func:`plant_column`)."""
    return (dp[0, lane], dp[1, lane], dp[2, lane], dp[3, lane], dp[4, lane], dp[5, lane], dp[6, lane],
            dp[7, lane], dp[8, lane], dp[9, lane], dp[10, lane])


@nb.njit(cache=True, error_model="numpy")
def plant_rhs(x1, x2, x3, u, pv, dv, ct, nu, zeta, dist_on, f_ext, q_li):
    """Right-hand side of (3.6) for a held valve command ``u`` [V].

    ``pv``, ``dv`` are the run's plant and disturbance vectors as tuples
    (:func:`plant_column`, :func:`disturbance_column`); ``ct, nu, zeta`` are the
    actuator-fault values (from :func:`actuator_faults`, with any disturbance leakage already
    added), ``dist_on`` says whether the disturbances are on in the current segment, and
    ``f_ext`` [N], ``q_li`` [m^3/s] are the time-varying load and flow disturbance at the
    evaluation time (:func:`forcing`). Returns ``(x1', x2', x3')``.
    """
    return plant_rhs_given_tanh(x1, x2, x3, u, pv, dv, ct, nu, zeta, dist_on, f_ext, q_li,
                                vm.tanh(x2 * dv[DP_INVVS]))


@nb.njit(cache=True, inline="always", error_model="numpy")
def plant_rhs_given_tanh(x1, x2, x3, u, pv, dv, ct, nu, zeta, dist_on, f_ext, q_li, tanh_v):
    """:func:`plant_rhs` with the friction's ``tanh(x2 / v_s)`` (Remark 3.2, docs/model.md §8) given:
    the simulator's lane loops evaluate it in a loop of its own (see
    :func:`ehadata.simulation.lanes.rk4_lanes`)."""
    dx2 = -pv[PP_BM] * x2 + pv[PP_WA] * x3
    dx3 = -pv[PP_PC] * x3 - pv[PP_PB] * x2
    if dist_on:
        force = dv[DP_KV] * x2 + f_ext
        if dv[DP_FC] != 0.0:
            force += dv[DP_FC] * tanh_v
        dx2 -= force * pv[PP_INVM]
        dx3 += pv[PP_K4] * q_li
    uf = nu * u + zeta
    arg = pv[PP_PS] - x3 if uf >= 0.0 else pv[PP_PS] + x3
    if arg > 0.0:
        dx3 += pv[PP_PA] * uf * math.sqrt(arg)  # k_t folded into p_a
    if ct != 0.0:
        dx3 -= pv[PP_K4] * orifice_flow(ct, x3, pv[PP_PTR])
    return x2, dx2, dx3


@nb.njit(cache=True, inline="always", error_model="numpy")
def forcing(t, dv):
    """External load F_ext(t) [N] and matched flow disturbance Q_Li(t) [m^3/s] (docs/model.md §2.2)."""
    return dv[DP_F0] + dv[DP_FA] * math.sin(dv[DP_FW] * t), dv[DP_QA] * math.sin(dv[DP_QW] * t)


@nb.njit(cache=True, inline="always", error_model="numpy")
def segment_switches(t_active, dv):
    """Disturbances on? and the extra disturbance leakage coefficient, in a segment."""
    dist_on = t_active >= dv[DP_START]
    leak = dv[DP_LEAK] if t_active >= dv[DP_LEAK_START] else 0.0
    return dist_on, leak


@nb.njit(cache=True, error_model="numpy")
def plant_derivatives(t, x, u, pp, dp, ft, t_active):
    """Array form of the plant right-hand side (for scipy integrators).

    ``pp``, ``dp`` and ``ft`` are one run's vectors and fault table; ``t_active`` is any time
    inside the current segment between two fault events (see :func:`actuator_faults`).
    """
    ct, nu, zeta = actuator_faults(t, t_active, ft, ft.shape[0])
    pv = plant_column(pp.reshape((pp.size, 1)), 0)
    dv = disturbance_column(dp.reshape((dp.size, 1)), 0)
    dist_on, leak = segment_switches(t_active, dv)
    f_ext, q_li = forcing(t, dv)
    d1, d2, d3 = plant_rhs(x[0], x[1], x[2], u, pv, dv, ct + leak, nu, zeta, dist_on, f_ext, q_li)
    out = np.empty(3)
    out[0] = d1
    out[1] = d2
    out[2] = d3
    return out


@nb.njit(cache=True, error_model="numpy")
def rk4_core(h, x1, x2, x3, u, pv, dv, dist_on, c0, n0, z0, cm, nm, zm, c1, n1, z1,
             fe0, ql0, fem, qlm, fe1, ql1):
    """One classical Runge-Kutta step (:mod:`ehadata.rk4`) of length ``h`` with the command held.

    ``c*, n*, z*`` are the leakage coefficient (disturbance leakage included), effectiveness
    and valve bias at the step's start, midpoint and end; ``fe*, ql*`` the :func:`forcing`
    there. The step must not straddle a fault or disturbance event (the caller splits there).

    One run's step (the simulator's steps split by an event); the steps of a block of runs are
    :func:`ehadata.simulation.lanes.rk4_lanes`. Compiled as a function of its own, not inlined.
    """
    a1, a2, a3 = plant_rhs(x1, x2, x3, u, pv, dv, c0, n0, z0, dist_on, fe0, ql0)
    b1, b2, b3 = plant_rhs(x1 + 0.5 * h * a1, x2 + 0.5 * h * a2, x3 + 0.5 * h * a3,
                           u, pv, dv, cm, nm, zm, dist_on, fem, qlm)
    k1, k2, k3 = plant_rhs(x1 + 0.5 * h * b1, x2 + 0.5 * h * b2, x3 + 0.5 * h * b3,
                           u, pv, dv, cm, nm, zm, dist_on, fem, qlm)
    d1, d2, d3 = plant_rhs(x1 + h * k1, x2 + h * k2, x3 + h * k3, u, pv, dv,
                           c1, n1, z1, dist_on, fe1, ql1)
    return rk4_update(x1, h, a1, b1, k1, d1), rk4_update(x2, h, a2, b2, k2, d2), rk4_update(x3, h, a3, b3, k3, d3)


@nb.njit(cache=True, error_model="numpy")
def rk4_step(t, h, x1, x2, x3, u, pv, dv, ft, n_faults, fe0, ql0, fem, qlm, fe1, ql1):
    """:func:`rk4_core` with the fault values evaluated from the run's fault table ``ft``."""
    tm = t + 0.5 * h
    dist_on, leak = segment_switches(tm, dv)
    c0, n0, z0 = actuator_faults(t, tm, ft, n_faults)
    cm, nm, zm = actuator_faults(tm, tm, ft, n_faults)
    c1, n1, z1 = actuator_faults(t + h, tm, ft, n_faults)
    return rk4_core(h, x1, x2, x3, u, pv, dv, dist_on, c0 + leak, n0, z0, cm + leak, nm, zm,
                    c1 + leak, n1, z1, fe0, ql0, fem, qlm, fe1, ql1)
