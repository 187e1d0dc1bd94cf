"""Plant steps of a sample: the events a step must end on, the number and length of the
steps, the one-run integration of a sample that an event splits, and divergence.

The plant is integrated over each controller sample ``[t_k, t_k + T_s)`` with the command held,
in ``n`` RK4 steps of ``T_s / n``: ``n = n_substeps`` normally and, over a sample in which a
leakage (fault or disturbance) is present, ``n_substeps 2^j`` with ``j`` chosen from the run's
load pressure, fine only where the orifice law is steep (:func:`leak_level`), up to
``n_leak_substeps`` (:func:`plan_steps`). A fault onset or
end or a disturbance switch (:func:`events`) that falls inside a sample splits the step that
contains it, so that no RK4 step straddles a discontinuity; such a sample is integrated for
its run alone (:func:`split_sample`), the others in lock-step (:mod:`ehadata.simulation.lanes`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba as nb
import numpy as np

from ehadata import compilation  # noqa: F401  (interleaves the loops compiled below; see ehadata.compilation)
from ehadata.faults import FT_END, FT_KIND, FT_ONSET, FT_P0, KIND_LEAKAGE
from ehadata.plant import DP_F0, DP_FA, DP_LEAK, DP_LEAK_START, DP_QA, PP_K4, PP_PS, PP_PTR, forcing, rk4_step
from ehadata.simulation.lanes import (BLOCK, L_CT, L_HK, L_N, L_PPREV, L_RCL, L_RCQ, L_RSL, L_RSQ, L_X1, L_X2, L_X3,
                                      flat_view, rotate)
from ehadata.simulation.sensor_faults import sensor_fault_step

#: Divergence codes of :func:`divergence`, as the result's ``divergence_reason`` strings.
REASONS = ("", "nan", "pressure", "position")


@dataclass(frozen=True, kw_only=True)
class Limits:
    """Divergence limits.

    Attributes
    ----------
    pressure_factor : float
        A run diverges when ``|P_L| > pressure_factor * P_s``.
    position_m : float
        A run diverges when ``|y| > position_m`` (the stroke is +-12.5 mm, Table 3.1).
    """

    pressure_factor: float = 1.2
    position_m: float = 0.25


#: Samples between re-anchorings of the sinusoidal forcing, which is advanced by exact
#: rotations in between (the rounding drift over this many rotations is ~1e-13).
ANCHOR_EVERY = 1000


def events(sc) -> np.ndarray:
    """The instants in ``(0, duration_s)`` at which a plant step of the scenario must end:
    every fault onset and end and the disturbance switches, sorted."""
    times = set()
    for f in sc.faults:
        times.add(f.onset_s)
        if f.end_s is not None:
            times.add(f.end_s)
    d = sc.disturbance
    times.add(d.start_s)
    if d.leak_coefficient:
        times.add(d.leak_start_s)
    return np.array(sorted(t for t in times if 0.0 < t < sc.duration_s))


#: The leakage step's bound on ``h |d q'/d P_L|``, the step times the pressure equation's local
#: rate through the orifice flow (3.8) at the sample's smallest expected |P_L| (:func:`leak_level`).
LEAK_RATE_STEP = 2.0


@nb.njit(cache=True, inline="always", error_model="numpy")
def leak_level(p, p_prev, ct, k4, p_tr, h, j_max):
    """The leakage step's level ``j`` (the sample in ``2^j`` steps of the regular step ``h``):
    the smallest ``j <= j_max`` at which ``(h / 2^j) k4 dq/dP`` stays within
    :data:`LEAK_RATE_STEP`, ``q = ct P (P^2 + p_tr^2)^(-1/4)`` (3.8) taken at the sample's smallest
    expected |P_L|, ``|p|`` less twice the last sample's change ``|p - p_prev|``.

    The orifice law is steep only near P_L = 0 (its slope ``ct / sqrt(p_tr)`` there, unbounded
    for the exact square root, ``p_tr = 0``), so the step is fine only where |P_L| is small; a
    non-finite rate (``P = p_tr = 0``) takes ``j_max``."""
    pe = max(abs(p) - 2.0 * abs(p - p_prev), 0.0)
    d = pe * pe + p_tr * p_tr
    rate = h * k4 * ct * (0.5 * pe * pe + p_tr * p_tr) / (d * math.sqrt(math.sqrt(d)))
    j = 0
    while j < j_max and not rate <= LEAK_RATE_STEP:
        rate *= 0.5
        j += 1
    return j


@nb.njit(cache=True, error_model="numpy")
def plan_steps(ls, fts, dp, pp, rot, t, t_end, ts, n_sub, j_max):
    """Every run's number and length of plant steps over [t, t_end): ``n_sub`` steps, or
    ``n_sub 2^j`` (:func:`leak_level`, at most ``2^j_max``) where a leakage (fault or disturbance)
    is present anywhere in the sample, and the forcing's rotations for that step (rows ``4 j`` to
    ``4 j + 3`` of ``rot``). Returns the maximum number of steps."""
    f = flat_view(ls)
    nl = dp.shape[1]
    for l in range(nl):
        f[L_CT * BLOCK + l] = dp[DP_LEAK, l] if t_end > dp[DP_LEAK_START, l] else 0.0
    for i in range(fts.shape[0]):
        for l in range(nl):
            leak = fts[i, FT_KIND, l] == KIND_LEAKAGE and t_end > fts[i, FT_ONSET, l] and t < fts[i, FT_END, l]
            f[L_CT * BLOCK + l] += fts[i, FT_P0, l] if leak else 0.0
    n_max = 0.0
    h = ts / n_sub
    for l in range(nl):
        p, ct = f[L_X3 * BLOCK + l], f[L_CT * BLOCK + l]
        j = leak_level(p, f[L_PPREV * BLOCK + l], ct, pp[PP_K4, l], pp[PP_PTR, l], h, j_max) if ct != 0.0 else 0
        f[L_PPREV * BLOCK + l] = p
        n = float(n_sub * 2 ** j)
        f[L_N * BLOCK + l] = n
        f[L_HK * BLOCK + l] = ts / n
        f[L_RSL * BLOCK + l] = rot[4 * j, l]
        f[L_RCL * BLOCK + l] = rot[4 * j + 1, l]
        f[L_RSQ * BLOCK + l] = rot[4 * j + 2, l]
        f[L_RCQ * BLOCK + l] = rot[4 * j + 3, l]
        n_max = max(n_max, n)
    return int(n_max)


@nb.njit(cache=True, error_model="numpy")
def divergence(ls, pp, u_prev, active, p_limit_factor, y_limit, reason):
    """Every active run's divergence code after a sample: 1 non-finite, 2 pressure, 3 position,
    0 none (and 0 for runs already stopped, whose state is no longer looked at)."""
    f = flat_view(ls)
    nl = pp.shape[1]
    any_ = 0
    for l in range(nl):
        x1, x2, x3 = f[L_X1 * BLOCK + l], f[L_X2 * BLOCK + l], f[L_X3 * BLOCK + l]
        finite = math.isfinite(x1) and math.isfinite(x2) and math.isfinite(x3) and u_prev[l] == u_prev[l]
        code = 0 if finite else 1
        code = 2 if code == 0 and abs(x3) > p_limit_factor * pp[PP_PS, l] else code
        code = 3 if code == 0 and abs(x1) > y_limit else code
        code = code if active[l] else 0
        reason[l] = code
        any_ = max(any_, code)
    return any_


@nb.njit(cache=True, error_model="numpy")
def split_sample(t, t_end, n_step, h_k, x1, x2, x3, u, pv, dv, faults, r, nf, events, q, sf_all, lane, rs_l, rc_l,
                 rs_q, rc_q, sw_l, cw_l, sw_q, cw_q):
    """One run's plant over a sample with an event inside it: a step that contains an event is
    split there, with the forcing evaluated directly; the others are the regular steps. The run
    is row ``r`` of the batch's ``faults`` and ``events`` and row ``lane`` of the block's sensor
    fault states ``sf_all``.

    Called once per run and event, so compiled as a function of its own rather than inlined in
    the loop over samples (it holds a whole scalar RK4, :func:`ehadata.plant.rk4_step`). It
    takes the run's rows itself: a row view costs two reference counts, which in the caller
    would be paid on every sample (:func:`ehadata.simulation.batch.sensor_fault_steps`)."""
    ft, ev, sf = faults[r], events[r], sf_all[lane]
    n_ev = ev.shape[0]
    f0, fa_, qa_ = dv[DP_F0], dv[DP_FA], dv[DP_QA]
    for s_i in range(1, n_step + 1):
        sm_l, cm_l, s1_l, c1_l = rotate(sw_l, cw_l, rs_l, rc_l)
        sm_q, cm_q, s1_q, c1_q = rotate(sw_q, cw_q, rs_q, rc_q)
        tc = t + (s_i - 1) * h_k
        target = t_end if s_i == n_step else t + s_i * h_k
        while q < n_ev and ev[q] <= tc:
            q += 1
        if q < n_ev and ev[q] < target:
            while tc < target:
                while q < n_ev and ev[q] <= tc:
                    q += 1
                stop = ev[q] if q < n_ev and ev[q] < target else target
                hh = stop - tc
                fa, qa = forcing(tc, dv)
                fm, qm = forcing(tc + 0.5 * hh, dv)
                fb, qb = forcing(stop, dv)
                if nf > 0:
                    sensor_fault_step(tc, hh, tc + 0.5 * hh, sf, ft, nf)
                x1, x2, x3 = rk4_step(tc, hh, x1, x2, x3, u, pv, dv, ft, nf, fa, qa, fm, qm, fb, qb)
                tc = stop
        else:
            hh = target - tc
            if nf > 0:
                sensor_fault_step(tc, hh, tc + 0.5 * hh, sf, ft, nf)
            x1, x2, x3 = rk4_step(tc, hh, x1, x2, x3, u, pv, dv, ft, nf, f0 + fa_ * sw_l, qa_ * sw_q,
                                  f0 + fa_ * sm_l, qa_ * sm_q, f0 + fa_ * s1_l, qa_ * s1_q)
        sw_l, cw_l, sw_q, cw_q = s1_l, c1_l, s1_q, c1_q
    return x1, x2, x3, q, sw_l, cw_l, sw_q, cw_q
