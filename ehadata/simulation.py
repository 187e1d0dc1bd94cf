"""Closed-loop simulation engine: a batch of runs through one compiled loop.

For every run and every controller sample ``t_k = k T_s``:

1. the sensors return ``y_k = Q(x(t_k) + f_s(t_k) + n_k)`` (:mod:`ehadata.sensors`);
2. the controller kernel computes ``u_k`` from ``y_k`` and the reference (its state is
   passed in and returned); the command is saturated at ``+-u_max``;
3. the plant (3.6) is integrated over ``[t_k, t_k + T_s)`` with ``u_k`` held (zero-order hold)
   by fixed-step RK4 at the plant step ``h``, stepping exactly to every fault onset or end
   and disturbance switch inside the interval; the sensor-fault states ``f' = d_s f + theta``
   (6.2) are integrated alongside.

A run is stopped as *diverged* when its state is not finite, ``|P_L|`` exceeds the
pressure limit or ``|y|`` the position limit; its remaining samples are NaN and the other
runs of the batch are unaffected. Each run's noise comes only from its own seed, so a batch
equals the same runs simulated one by one, bit for bit.

How it is fast: the runs advance in lock-step in blocks of :data:`BLOCK`, every per-run
quantity stored as a row with one column per run, and each step of the sample (measurement,
noise, step planning, fault values, RK4, divergence) is a loop over the block's runs that
LLVM vectorises (AVX2/AVX-512; ``exp``, ``tanh``, ``log``, ``cos`` and the SOED's ``|x|^(2/3)``
come from :mod:`ehadata.vecmath`, since this numba has no vector math library). Controllers with a lane
kernel (the chapter-4 family) are called once per block and sample; the others run by run.
A sample in which an event (fault onset or end, disturbance switch) falls is integrated for
that run alone, split at the event. None of this changes a run's arithmetic: the lock-step
loop gives the bits of the run-by-run loop it replaced (checked on a fixed set of batches
when it was written; ``tests/test_lanes.py`` keeps lane kernel = scalar kernel and
block = single run).
"""

from __future__ import annotations

import math
import mmap
from collections.abc import Collection, Sequence
from dataclasses import dataclass

import numba as nb
from numba.core import types
from numba.core.extending import intrinsic
from numba.np.arrayobj import populate_array
import numpy as np

from ehadata import _jit  # noqa: F401  (interleaves the loops compiled below; see ehadata._jit)
from ehadata import vecmath as vm
from ehadata.controllers.base import (KERNEL_TYPE, LANE_KERNEL_TYPE, compiled_kernel, compiled_lane_kernel,
                                      no_lane_kernel)
from ehadata.errors import ConfigError
from ehadata.faults import (FT_END, FT_KIND, FT_ONSET, FT_P0, FT_STEADY, KIND_LEAKAGE, KIND_LOE,
                            KIND_SENSOR, ACTIVE_FRACTION, SENSOR_CHANNELS, TRUTH_CHANNELS,
                            fault_table)
from ehadata.plant import (DP_F0, DP_FA, DP_FW, DP_INVVS, DP_LEAK, DP_LEAK_START, DP_QA, DP_QW, PP_PS,
                           actuator_faults, disturbance_column, fault_row, forcing, plant_column, plant_rhs,
                           plant_rhs_given_tanh, rk4_step, segment_switches)
from ehadata.references import reference_derivatives
from ehadata.result import STATUS_DIVERGED, STATUS_OK, SignalSpec, SimulationResult

REASONS = ("", "nan", "pressure", "position")
THETA_CONSTANT, THETA_SINE, THETA_SAWTOOTH, THETA_RAMP, THETA_STEP = range(5)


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


@nb.njit(cache=True, inline="always")
def _theta(t, row):
    """theta(t) of a sensor-fault row (6.2)."""
    kind = int(row[FT_P0 + 2])
    off = row[FT_P0 + 3]
    if kind == THETA_CONSTANT:
        return off
    amp = row[FT_P0 + 4]
    w = row[FT_P0 + 5]
    ph = row[FT_P0 + 6]
    if kind == THETA_SINE:
        return off + amp * math.sin(w * t + ph)
    if kind == THETA_SAWTOOTH:
        x = (w * t + ph) / (2.0 * math.pi)
        return off + amp * (2.0 * (x - math.floor(x)) - 1.0)
    if kind == THETA_RAMP:
        return off + ph * (t - row[FT_ONSET])  # ph holds the slope for ramps
    return off


@nb.njit(cache=True, inline="always")
def _sensor_fault_step(t, h, tm, sf, ft, n_faults):
    """Advance every dynamic sensor-fault state over one plant step (RK4, linear ODE)."""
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
        th0 = _theta(t, ft[i])
        thm = _theta(t + 0.5 * h, ft[i])
        th1 = _theta(t + h, ft[i])
        k1 = d * f + th0
        k2 = d * (f + 0.5 * h * k1) + thm
        k3 = d * (f + 0.5 * h * k2) + thm
        k4 = d * (f + h * k3) + th1
        sf[i] = f + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


@nb.njit(cache=True, inline="always")
def _splitmix64(state):
    """Advance a splitmix64 state; return (new state, uniform in (0, 1))."""
    state = (state + np.uint64(0x9E3779B97F4A7C15)) & np.uint64(0xFFFFFFFFFFFFFFFF)
    z = state
    z = ((z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)) & np.uint64(0xFFFFFFFFFFFFFFFF)
    z = ((z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)) & np.uint64(0xFFFFFFFFFFFFFFFF)
    z = z ^ (z >> np.uint64(31))
    return state, ((z >> np.uint64(11)) + np.uint64(1)) * (1.0 / 9007199254740993.0)


@nb.njit(cache=True, inline="always")
def _normal_pair(state):
    """Two independent standard normal draws: Box-Muller on two splitmix64 uniforms, both
    outputs (``rho cos(2 pi u2)``, then ``rho sin(2 pi u2)``)."""
    state, u1 = _splitmix64(state)
    state, u2 = _splitmix64(state)
    rho = math.sqrt(-2.0 * vm.log(u1))
    return state, rho * vm.cos_2pi(u2), rho * vm.sin_2pi(u2)


@nb.njit(cache=True, inline="always")
def _record_truth(t, ft_all, r, nf, sf, lane, buf, jj):
    """Ground truth of run ``r`` at ``t`` (SPEC §3.4): per-component magnitude and active flag,
    written to rows ``R_MAG`` and ``R_ACT`` of the record buffer at record ``jj``, column ``lane``."""
    for c in range(6):
        buf[R_MAG + c, jj, lane] = 0.0
        buf[R_ACT + c, jj, lane] = 0.0
    nu_t = 1.0
    for i in range(nf):
        kind = ft_all[r, i, FT_KIND]
        present = t >= ft_all[r, i, FT_ONSET] and t < ft_all[r, i, FT_END]
        if kind == KIND_SENSOR:
            c = 3 + int(ft_all[r, i, FT_P0])
            m = sf[lane, i]
            buf[R_MAG + c, jj, lane] += m
        elif kind == KIND_LEAKAGE or kind == KIND_LOE:
            ct_i, nu_i, _ = fault_row(t, t, kind, ft_all[r, i, FT_ONSET], ft_all[r, i, FT_END], ft_all[r, i, FT_P0],
                                      ft_all[r, i, FT_P0 + 1])
            if kind == KIND_LEAKAGE:
                c = 0
                m = ct_i
                buf[R_MAG + c, jj, lane] += m
            else:
                c = 1
                nu_t *= nu_i
                m = 1.0 - nu_i
        else:
            c = 2
            m = ft_all[r, i, FT_P0] if present else 0.0
            buf[R_MAG + c, jj, lane] += m
        steady = ft_all[r, i, FT_STEADY]
        if present and steady != 0.0 and abs(m) > ACTIVE_FRACTION * abs(steady):
            buf[R_ACT + c, jj, lane] = 1.0
    buf[R_MAG + 1, jj, lane] = 1.0 - nu_t


#: Records buffered per block before they are copied out run by run (rows: x, y, u, reference,
#: truth magnitudes, truth active flags, then the controller's log).
CHUNK = 64
R_X, R_Y, R_U, R_REF, R_MAG, R_ACT, R_LOG = 0, 3, 6, 7, 8, 14, 20


@nb.njit(cache=True)
def _flush_records(buf, count, j0, b0, out_row, last_rec, nf_all, x_rec_all, y_rec_all, u_rec_all, r_rec_all,
                   mag_rec_all, act_rec_all, log_rec_all):
    """Copy the block's ``count`` buffered records (records ``j0...``) to the outputs, each run
    to its output row ``out_row`` and up to its last recorded sample ``last_rec`` (a diverged
    run's later records stay NaN). The ground truth of a run without faults is zero throughout:
    it is neither buffered nor copied, as the outputs are zero-filled (:func:`_record_array`)."""
    n_log = log_rec_all.shape[2]
    for l in range(buf.shape[2]):
        r = out_row[b0 + l]
        n = min(count, last_rec[l] - j0 + 1)
        faulty = nf_all[b0 + l] > 0
        for jj in range(n):
            j = j0 + jj
            for c in range(3):
                x_rec_all[r, j, c] = buf[R_X + c, jj, l]
                y_rec_all[r, j, c] = buf[R_Y + c, jj, l]
            u_rec_all[r, j] = buf[R_U, jj, l]
            r_rec_all[r, j] = buf[R_REF, jj, l]
            if faulty:
                for c in range(6):
                    mag_rec_all[r, j, c] = buf[R_MAG + c, jj, l]
                    act_rec_all[r, j, c] = np.int8(buf[R_ACT + c, jj, l])
            for c in range(n_log):
                log_rec_all[r, j, c] = buf[R_LOG + c, jj, l]


#: Samples between re-anchorings of the sinusoidal forcing, which is advanced by exact
#: rotations in between (the rounding drift over this many rotations is ~1e-13).
ANCHOR_EVERY = 1000


@nb.njit(cache=True, inline="always")
def _rotate(s0, c0, rs, rc):
    """sin and cos of a forcing sinusoid at a step's midpoint and end from their values at its
    start and the half-step rotation ``(sin, cos)(w h / 2)``: exact rotations (SPEC §2.2)."""
    sm = s0 * rc + c0 * rs
    cm = c0 * rc - s0 * rs
    return sm, cm, sm * rc + cm * rs, cm * rc - sm * rs


@nb.njit(cache=True, inline="always")
def _split_sample(t, t_end, n_step, h_k, x1, x2, x3, u, pv, dv, ft, nf, ev, q, sf, rs_l, rc_l, rs_q, rc_q,
                  sw_l, cw_l, sw_q, cw_q):
    """One run's plant over a sample with an event inside it: a step that contains an event is
    split there, with the forcing evaluated directly; the others are the regular steps."""
    n_ev = ev.shape[0]
    f0, fa_, qa_ = dv[DP_F0], dv[DP_FA], dv[DP_QA]
    for s_i in range(1, n_step + 1):
        sm_l, cm_l, s1_l, c1_l = _rotate(sw_l, cw_l, rs_l, rc_l)
        sm_q, cm_q, s1_q, c1_q = _rotate(sw_q, cw_q, rs_q, rc_q)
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
                    _sensor_fault_step(tc, hh, tc + 0.5 * hh, sf, ft, nf)
                x1, x2, x3 = rk4_step(tc, hh, x1, x2, x3, u, pv, dv, ft, nf, fa, qa, fm, qm, fb, qb)
                tc = stop
        else:
            hh = target - tc
            if nf > 0:
                _sensor_fault_step(tc, hh, tc + 0.5 * hh, sf, ft, nf)
            x1, x2, x3 = rk4_step(tc, hh, x1, x2, x3, u, pv, dv, ft, nf, f0 + fa_ * sw_l, qa_ * sw_q,
                                  f0 + fa_ * sm_l, qa_ * sm_q, f0 + fa_ * s1_l, qa_ * s1_q)
        sw_l, cw_l, sw_q, cw_q = s1_l, c1_l, s1_q, c1_q
    return x1, x2, x3, q, sw_l, cw_l, sw_q, cw_q


#: Runs simulated in lock-step: the plant is integrated for a block of runs at once, with the
#: loop over the block's runs innermost so that the compiler vectorises it.
BLOCK = 32

#: Rows of the plant's packed per-run state in the lock-step loop: the states, the held command,
#: the forcing sinusoids and their half-step rotations, the sample's step count and length,
#: whether an event splits the sample, the current step's start, length, midpoint and whether
#: it is taken, the fault values C_t, nu, zeta at the step's start, midpoint and end, and the
#: RK4 stages' scratch: the stage point (3 rows), the weighted sum of the slopes (3), the forcing
#: at the midpoint (2) and the friction's tanh at the stage point.
(L_X1, L_X2, L_X3, L_U, L_SWL, L_CWL, L_SWQ, L_CWQ, L_RSL, L_RCL, L_RSQ, L_RCQ, L_N, L_HK, L_SPLIT,
 L_TC, L_H, L_TM, L_GO, L_F) = range(20)
L_XS, L_ACC, L_FEM, L_TANH = L_F + 9, L_F + 12, L_F + 15, L_F + 17
N_LANE = L_TANH + 1


@intrinsic
def _flat_view(typingctx, a):
    """``a.reshape(a.size)`` for a C-contiguous array, without the call to numba's reshape
    helper that ``reshape`` makes every time (the lane loops below flatten the block's state at
    every plant step and sample)."""
    if not isinstance(a, types.Array) or a.layout != "C":
        return None

    def codegen(context, builder, signature, args):
        src = context.make_array(signature.args[0])(context, builder, args[0])
        out = context.make_array(signature.return_type)(context, builder)
        populate_array(out, data=src.data, shape=[src.nitems], strides=[src.itemsize], itemsize=src.itemsize,
                       meminfo=src.meminfo, parent=src.parent)
        result = out._getvalue()
        context.nrt.incref(builder, signature.return_type, result)
        return result

    return types.Array(a.dtype, 1, "C")(a), codegen


@nb.njit(cache=True, error_model="numpy")
def _step_spans(ls, nl, s_i, t, t_end):
    """Span of every run's ``s_i``-th plant step of the sample, and whether the run takes it."""
    f = _flat_view(ls)  # flat, so that rows are a constant BLOCK apart and the loops vectorise
    for l in range(nl):
        n = f[(L_N) * BLOCK + l]
        tc = t + (s_i - 1) * f[(L_HK) * BLOCK + l]
        f[(L_TC) * BLOCK + l] = tc
        f[(L_H) * BLOCK + l] = (t_end if s_i == n else t + s_i * f[(L_HK) * BLOCK + l]) - tc
        f[(L_TM) * BLOCK + l] = tc + 0.5 * f[(L_H) * BLOCK + l]
        f[(L_GO) * BLOCK + l] = 1.0 if s_i <= n and f[(L_SPLIT) * BLOCK + l] == 0.0 else 0.0


@nb.njit(cache=True, error_model="numpy")
def _fault_values(ls, fts):
    """C_t, nu and zeta_u at every run's step start, midpoint and end (:func:`actuator_faults`
    over the (row, field, run) fault table, the same sums in the same order)."""
    f = _flat_view(ls)
    nl = fts.shape[2]
    for l in range(nl):
        for c in range(3):
            f[(L_F + 3 * c) * BLOCK + l] = 0.0
            f[(L_F + 3 * c + 1) * BLOCK + l] = 1.0
            f[(L_F + 3 * c + 2) * BLOCK + l] = 0.0
    for i in range(fts.shape[0]):
        for l in range(nl):
            tc = f[L_TC * BLOCK + l]
            tm = f[L_TM * BLOCK + l]
            kind, onset, end, a, b = (fts[i, FT_KIND, l], fts[i, FT_ONSET, l], fts[i, FT_END, l], fts[i, FT_P0, l],
                                      fts[i, FT_P0 + 1, l])
            c0, n0, z0 = fault_row(tc, tm, kind, onset, end, a, b)
            cm, nm, zm = fault_row(tm, tm, kind, onset, end, a, b)
            c1, n1, z1 = fault_row(tc + f[L_H * BLOCK + l], tm, kind, onset, end, a, b)
            f[L_F * BLOCK + l] += c0
            f[(L_F + 1) * BLOCK + l] *= n0
            f[(L_F + 2) * BLOCK + l] += z0
            f[(L_F + 3) * BLOCK + l] += cm
            f[(L_F + 4) * BLOCK + l] *= nm
            f[(L_F + 5) * BLOCK + l] += zm
            f[(L_F + 6) * BLOCK + l] += c1
            f[(L_F + 7) * BLOCK + l] *= n1
            f[(L_F + 8) * BLOCK + l] += z1


@nb.njit(cache=True, inline="always", error_model="numpy")
def _friction_lanes(f, dp, stage):
    """The friction's ``tanh(x2 / v_s)`` at RK4 stage ``stage``'s point for every run (row
    ``L_TANH``); ``stage`` is a constant where this is inlined."""
    nl = dp.shape[1]
    for l in range(nl):
        x2 = f[L_X2 * BLOCK + l] if stage == 0 else f[(L_XS + 1) * BLOCK + l]
        f[L_TANH * BLOCK + l] = vm.tanh(x2 * dp[DP_INVVS, l])


@nb.njit(cache=True, inline="always", error_model="numpy")
def _rk4_stage_lanes(f, pp, dp, stage, leaky):
    """Stage ``stage`` (0-3) of :func:`rk4_core` for every run of the block: the right-hand
    side at the stage's point (rows ``L_XS``), added to the weighted sum (rows ``L_ACC``), and
    the next stage's point; stage 3 writes the step's end state and the forcing sinusoids.
    ``stage`` and ``leaky`` are constants where this is inlined; ``leaky`` False drops the
    orifice flow (3.8). The same operations in the same order as :func:`rk4_core`."""
    nl = pp.shape[1]
    for l in range(nl):
        pv = plant_column(pp, l)
        dv = disturbance_column(dp, l)
        f0, fa, qa = dv[DP_F0], dv[DP_FA], dv[DP_QA]
        dist_on, leak = segment_switches(f[L_TM * BLOCK + l], dv)
        h = f[L_H * BLOCK + l]
        u = f[L_U * BLOCK + l]
        x1, x2, x3 = f[L_X1 * BLOCK + l], f[L_X2 * BLOCK + l], f[L_X3 * BLOCK + l]
        th = f[L_TANH * BLOCK + l]
        if stage == 0:
            c = f[L_F * BLOCK + l] + leak if leaky else 0.0
            a1, a2, a3 = plant_rhs_given_tanh(x1, x2, x3, u, pv, dv, c, f[(L_F + 1) * BLOCK + l],
                                              f[(L_F + 2) * BLOCK + l], dist_on, f0 + fa * f[L_SWL * BLOCK + l],
                                              qa * f[L_SWQ * BLOCK + l], th)
            f[L_ACC * BLOCK + l], f[(L_ACC + 1) * BLOCK + l], f[(L_ACC + 2) * BLOCK + l] = a1, a2, a3
            f[L_XS * BLOCK + l] = x1 + 0.5 * h * a1
            f[(L_XS + 1) * BLOCK + l] = x2 + 0.5 * h * a2
            f[(L_XS + 2) * BLOCK + l] = x3 + 0.5 * h * a3
            sm_l = _rotate(f[L_SWL * BLOCK + l], f[L_CWL * BLOCK + l], f[L_RSL * BLOCK + l], f[L_RCL * BLOCK + l])[0]
            sm_q = _rotate(f[L_SWQ * BLOCK + l], f[L_CWQ * BLOCK + l], f[L_RSQ * BLOCK + l], f[L_RCQ * BLOCK + l])[0]
            f[L_FEM * BLOCK + l] = f0 + fa * sm_l
            f[(L_FEM + 1) * BLOCK + l] = qa * sm_q
        elif stage == 1 or stage == 2:
            c = f[(L_F + 3) * BLOCK + l] + leak if leaky else 0.0
            b1, b2, b3 = plant_rhs_given_tanh(f[L_XS * BLOCK + l], f[(L_XS + 1) * BLOCK + l],
                                              f[(L_XS + 2) * BLOCK + l], u, pv, dv, c, f[(L_F + 4) * BLOCK + l],
                                              f[(L_F + 5) * BLOCK + l], dist_on, f[L_FEM * BLOCK + l],
                                              f[(L_FEM + 1) * BLOCK + l], th)
            f[L_ACC * BLOCK + l] = f[L_ACC * BLOCK + l] + 2.0 * b1
            f[(L_ACC + 1) * BLOCK + l] = f[(L_ACC + 1) * BLOCK + l] + 2.0 * b2
            f[(L_ACC + 2) * BLOCK + l] = f[(L_ACC + 2) * BLOCK + l] + 2.0 * b3
            f[L_XS * BLOCK + l] = x1 + 0.5 * h * b1 if stage == 1 else x1 + h * b1
            f[(L_XS + 1) * BLOCK + l] = x2 + 0.5 * h * b2 if stage == 1 else x2 + h * b2
            f[(L_XS + 2) * BLOCK + l] = x3 + 0.5 * h * b3 if stage == 1 else x3 + h * b3
        else:
            sw_l, cw_l, sw_q, cw_q = f[L_SWL * BLOCK + l], f[L_CWL * BLOCK + l], f[L_SWQ * BLOCK + l], f[L_CWQ * BLOCK + l]
            _, _, s1_l, c1_l = _rotate(sw_l, cw_l, f[L_RSL * BLOCK + l], f[L_RCL * BLOCK + l])
            _, _, s1_q, c1_q = _rotate(sw_q, cw_q, f[L_RSQ * BLOCK + l], f[L_RCQ * BLOCK + l])
            c = f[(L_F + 6) * BLOCK + l] + leak if leaky else 0.0
            d1, d2, d3 = plant_rhs_given_tanh(f[L_XS * BLOCK + l], f[(L_XS + 1) * BLOCK + l],
                                              f[(L_XS + 2) * BLOCK + l], u, pv, dv, c, f[(L_F + 7) * BLOCK + l],
                                              f[(L_F + 8) * BLOCK + l], dist_on, f0 + fa * s1_l, qa * s1_q, th)
            h6 = h / 6.0
            go = f[L_GO * BLOCK + l] != 0.0
            f[L_X1 * BLOCK + l] = x1 + h6 * (f[L_ACC * BLOCK + l] + d1) if go else x1
            f[L_X2 * BLOCK + l] = x2 + h6 * (f[(L_ACC + 1) * BLOCK + l] + d2) if go else x2
            f[L_X3 * BLOCK + l] = x3 + h6 * (f[(L_ACC + 2) * BLOCK + l] + d3) if go else x3
            f[L_SWL * BLOCK + l] = s1_l if go else sw_l
            f[L_CWL * BLOCK + l] = c1_l if go else cw_l
            f[L_SWQ * BLOCK + l] = s1_q if go else sw_q
            f[L_CWQ * BLOCK + l] = c1_q if go else cw_q


@nb.njit(cache=True, inline="always", error_model="numpy")
def _rk4_stages(f, pp, dp, leaky):
    """The four stages of :func:`_rk4_lanes`, each preceded by its friction loop."""
    _friction_lanes(f, dp, 0)
    _rk4_stage_lanes(f, pp, dp, 0, leaky)
    _friction_lanes(f, dp, 1)
    _rk4_stage_lanes(f, pp, dp, 1, leaky)
    _friction_lanes(f, dp, 2)
    _rk4_stage_lanes(f, pp, dp, 2, leaky)
    _friction_lanes(f, dp, 3)
    _rk4_stage_lanes(f, pp, dp, 3, leaky)


@nb.njit(cache=True, error_model="numpy")
def _rk4_lanes(ls, pp, dp):
    """One RK4 plant step of every run of the block that takes it (:func:`rk4_core`), the
    forcing sinusoids advanced to the step's midpoint and end by exact rotation (SPEC §2.2).

    The step is split into loops over the block's runs, one per stage and, before each, one for
    the friction's ``tanh`` (the same arithmetic in the same order as the single loop over the
    whole step that they replace, so the same bits). Each vector
    iteration of one loop over a whole step was one dependency chain of ~450 cycles (the
    ``tanh`` of four stages, one after the other) in a body of ~1000 instructions, so the core
    could not overlap two iterations; the short loops' iterations overlap. Measured in a lane
    loop: 39.8-41.3 to 30.0-30.9 ns per run and step (one loop per stage alone: 32.6-34.2).

    A block without a leakage in any run takes a copy of the stages without the orifice flow
    (3.8): LLVM does not unswitch the loops on ``leaky`` by itself, and the vector loops then
    compute the flow's two square roots and division in every stage and discard them
    (measured: 44.3 to 41.0 ns per run and step for healthy runs). Both copies do the same
    arithmetic on every run whose leakage is zero (the flow is skipped there either way).
    """
    f = _flat_view(ls)  # flat, so that rows are a constant BLOCK apart and the loops vectorise
    nl = pp.shape[1]
    leaky = False
    for l in range(nl):
        leaky = leaky or dp[DP_LEAK, l] != 0.0 or f[L_F * BLOCK + l] != 0.0 or f[(L_F + 3) * BLOCK + l] != 0.0 \
            or f[(L_F + 6) * BLOCK + l] != 0.0
    if leaky:
        _rk4_stages(f, pp, dp, True)
    else:
        _rk4_stages(f, pp, dp, False)


_T = nb.types
_SIMULATE_SIGNATURE = _T.void(
    KERNEL_TYPE, LANE_KERNEL_TYPE, _T.boolean, _T.float64[:, ::1], _T.float64[:, ::1], _T.float64[:, :, ::1],
    _T.int64[::1], _T.float64[:, ::1],
    _T.float64[:, ::1], _T.float64[:, ::1], _T.float64[:, ::1], _T.float64[:, ::1], _T.float64[:, ::1],
    _T.uint64[::1], _T.int64, _T.float64, _T.int64, _T.int64, _T.int64, _T.float64, _T.float64, _T.float64,
    _T.boolean, _T.float64[:, :, ::1], _T.float64[:, :, ::1], _T.float64[:, ::1], _T.float64[:, ::1],
    _T.float64[:, :, ::1], _T.int8[:, :, ::1], _T.float64[:, :, ::1], _T.int8[::1], _T.float64[::1], _T.int8[::1],
    _T.int64[::1])


@nb.njit(cache=True)
def _columns(a, b0, b1):
    """Rows ``b0:b1`` of a (run, field) array as a C-contiguous (field, run) array."""
    out = np.empty((a.shape[1], b1 - b0))
    for j in range(a.shape[1]):
        for l in range(b1 - b0):
            out[j, l] = a[b0 + l, j]
    return out


@nb.njit(cache=True, error_model="numpy")
def _measure(ls, y):
    """The true states of every run of a block into ``y`` (3, run); the simulator then adds the
    sensor faults and :func:`_noise_and_quantise` (6.2)."""
    f = _flat_view(ls)
    nl = y.shape[1]
    for c in range(3):
        for l in range(nl):
            y[c, l] = f[(L_X1 + c) * BLOCK + l]


@nb.njit(cache=True, inline="always", error_model="numpy")
def _noise_lanes(y, rng, sp, three):
    """:func:`_noise_and_quantise`'s draws; ``three`` (a constant where this is inlined) says
    whether any run has noise on all three channels and so needs a second pair."""
    for l in range(y.shape[1]):
        n0, n1, n2 = sp[0, l] > 0.0, sp[1, l] > 0.0, sp[2, l] > 0.0
        s1, za, zb = _normal_pair(rng[l])
        s2, zc, _ = _normal_pair(s1) if three else (s1, 0.0, 0.0)
        z1 = zb if n0 else za
        z2 = (zc if n1 else zb) if n0 else (zb if n1 else za)
        rng[l] = (s2 if n0 and n1 and n2 else s1) if n0 or n1 or n2 else rng[l]
        y[0, l] = y[0, l] + sp[0, l] * za if n0 else y[0, l]
        y[1, l] = y[1, l] + sp[1, l] * z1 if n1 else y[1, l]
        y[2, l] = y[2, l] + sp[2, l] * z2 if n2 else y[2, l]


@nb.njit(cache=True, error_model="numpy")
def _noise_and_quantise(y, rng, sp, draws, three):
    """Add each channel's seeded Gaussian noise and quantise, every run of a block at once;
    ``sp`` is the (field, run) sensor array. Per sample, a run with noise on k channels draws
    ceil(k/2) Box-Muller pairs from its own stream, and its noisy channels take the pairs'
    outputs in channel order (cos, sin, then the next pair's cos; an unused sin is dropped):
    the realistic preset's two noisy channels cost one logarithm and one square root, not two
    (since 0.4.0; before, every noisy channel drew a pair and used its cos). ``draws`` says
    whether any run of the block has noise on a channel, ``three`` whether one has it on all
    three (both fixed for the block)."""
    nl = y.shape[1]
    if three:
        _noise_lanes(y, rng, sp, True)
    elif draws:
        _noise_lanes(y, rng, sp, False)
    for c in range(3):
        for l in range(nl):
            qz = sp[3 + c, l]
            y[c, l] = qz * math.floor(y[c, l] / qz + 0.5) if qz > 0.0 else y[c, l]


@nb.njit(cache=True, error_model="numpy")
def _plan_steps(ls, fts, dp, rot, t, t_end, ts, n_sub, n_sub_leak):
    """Every run's number and length of plant steps over [t, t_end): finer steps where a
    leakage (fault or disturbance) is present anywhere in the sample. Returns the maximum."""
    f = _flat_view(ls)
    nl = dp.shape[1]
    for l in range(nl):
        f[L_N * BLOCK + l] = 1.0 if dp[DP_LEAK, l] != 0.0 and t_end > dp[DP_LEAK_START, l] else 0.0
    for i in range(fts.shape[0]):
        for l in range(nl):
            leak = fts[i, FT_KIND, l] == KIND_LEAKAGE and t_end > fts[i, FT_ONSET, l] and t < fts[i, FT_END, l]
            f[L_N * BLOCK + l] = 1.0 if leak else f[L_N * BLOCK + l]
    n_max = 0.0
    for l in range(nl):
        fine = f[L_N * BLOCK + l] != 0.0
        n = float(n_sub_leak) if fine else float(n_sub)
        regular = n == n_sub
        f[L_N * BLOCK + l] = n
        f[L_HK * BLOCK + l] = ts / n
        f[L_RSL * BLOCK + l] = rot[0, l] if regular else rot[4, l]
        f[L_RCL * BLOCK + l] = rot[1, l] if regular else rot[5, l]
        f[L_RSQ * BLOCK + l] = rot[2, l] if regular else rot[6, l]
        f[L_RCQ * BLOCK + l] = rot[3, l] if regular else rot[7, l]
        n_max = max(n_max, n)
    return int(n_max)


@nb.njit(cache=True, error_model="numpy")
def _divergence(ls, pp, u_prev, active, p_limit_factor, y_limit, reason):
    """Every active run's divergence code after a sample: 1 non-finite, 2 pressure, 3 position,
    0 none (and 0 for runs already stopped, whose state is no longer looked at)."""
    f = _flat_view(ls)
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


@nb.njit(_SIMULATE_SIGNATURE, cache=True, error_model="numpy")
def _simulate_batch(kernel, lane_kernel, use_lanes, pp_all, dp_all, ft_all, nf_all, ev_all, sp_all, rp_all, cp_all,
                    cs_all, x0_all, seeds, n_samples, ts, n_sub, n_sub_leak, rec_every, u_max, p_limit_factor,
                    y_limit, need_truth, x_rec_all, y_rec_all, u_rec_all, r_rec_all, mag_rec_all, act_rec_all,
                    log_rec_all, status, div_t, div_reason, out_row):
    """Simulate every run of the batch, in blocks of :data:`BLOCK` runs advanced in lock-step:
    measurement, control (the lane kernel on the whole block when ``use_lanes``, else the
    scalar kernel run by run) and the held-command plant integration, sample by sample. Each
    run's arithmetic is the same whatever block it is in, so a batch equals its runs one by one.
    Run ``r`` of the inputs is recorded in row ``out_row[r]`` of the record arrays."""
    n_runs = x0_all.shape[0]
    n_ft = ft_all.shape[1]
    n_log = log_rec_all.shape[2]
    n_sub_max = max(n_sub, n_sub_leak)
    n_ev = ev_all.shape[1]
    for b0 in range(0, n_runs, BLOCK):
        b1 = min(b0 + BLOCK, n_runs)
        nl = b1 - b0
        pp = _columns(pp_all, b0, b1)
        dp = _columns(dp_all, b0, b1)
        sp = _columns(sp_all, b0, b1)
        # the fault tables as (row, field, run) for the vectorised fault evaluation
        fts = np.empty((n_ft, 5, nl))
        for i in range(n_ft):
            for l in range(nl):
                for c in range(5):
                    fts[i, c, l] = ft_all[b0 + l, i, c]
        # the lane kernel's (field, run) parameters and state; the scalar kernel's rows
        cp_l = _columns(cp_all, b0, b1) if use_lanes else np.empty((0, 0))
        cs_l = _columns(cs_all, b0, b1) if use_lanes else np.empty((0, 0))
        cs = np.empty((0, 0)) if use_lanes else cs_all[b0:b1].copy()
        log_l = np.zeros((max(n_log, 1), nl))
        y_l = np.empty((3, nl))
        ref_l = np.empty((4, nl))
        u_l = np.empty(nl)
        y = np.empty((nl, 3))
        ref = np.empty((nl, 4))
        xt = np.zeros((nl, 4))
        log = np.zeros((nl, max(n_log, 1)))
        sf = np.zeros((nl, max(1, n_ft)))
        ls = np.zeros((N_LANE, BLOCK))   # the plant's per-run state, one row per quantity (L_*)
        rng = seeds[b0:b1].copy()
        q = np.zeros(nl, dtype=np.int64)
        active = np.ones(nl, dtype=np.bool_)
        reason = np.zeros(nl, dtype=np.int64)
        next_ev = np.empty(nl)           # each run's first event after the current sample's start
        buf = np.empty((R_LOG + n_log, CHUNK, nl))
        last_rec = np.full(nl, -1, dtype=np.int64)
        j0 = 0                           # the first buffered record
        has_sensor = np.zeros(nl, dtype=np.bool_)
        draws = False                    # any run of the block with noise on a channel
        three = False                    # any run with noise on all three channels
        rot = np.empty((8, nl))          # half-step rotations of the forcing, regular and leakage step
        u_prev = np.zeros(nl)
        shared_ref = True
        noisy = False
        any_sensor = False
        any_actuator = False
        for l in range(nl):
            r = b0 + l
            ls[L_X1, l], ls[L_X2, l], ls[L_X3, l] = x0_all[r, 0], x0_all[r, 1], x0_all[r, 2]
            while q[l] < n_ev and ev_all[r, q[l]] <= 0.0:
                q[l] += 1
            next_ev[l] = ev_all[r, q[l]] if q[l] < n_ev else np.inf
            status[r] = 0
            div_t[r] = np.nan
            div_reason[r] = 0
            for c in range(6):
                noisy = noisy or sp[c, l] > 0.0
            draws = draws or sp[0, l] > 0.0 or sp[1, l] > 0.0 or sp[2, l] > 0.0
            three = three or (sp[0, l] > 0.0 and sp[1, l] > 0.0 and sp[2, l] > 0.0)
            for i in range(nf_all[r]):
                if ft_all[r, i, FT_KIND] == KIND_SENSOR:
                    has_sensor[l] = True
                    any_sensor = True
                else:
                    any_actuator = True
            for j in range(2):
                hj = ts / (n_sub if j == 0 else n_sub_leak)
                rot[4 * j, l] = math.sin(0.5 * dp[DP_FW, l] * hj)
                rot[4 * j + 1, l] = math.cos(0.5 * dp[DP_FW, l] * hj)
                rot[4 * j + 2, l] = math.sin(0.5 * dp[DP_QW, l] * hj)
                rot[4 * j + 3, l] = math.cos(0.5 * dp[DP_QW, l] * hj)
            for c in range(rp_all.shape[1]):
                if rp_all[r, c] != rp_all[b0, c]:
                    shared_ref = False
        if not any_actuator:
            _fault_values(ls, fts[:0])   # the fault-free values, once
        n_active = nl
        for k in range(n_samples):
            if n_active == 0:
                break
            t = k * ts
            t_end = (k + 1) * ts
            recording = k % rec_every == 0
            jrec = k // rec_every
            # -- 1. measurement (6.2): y = Q(x + f_s + noise)
            _measure(ls, y_l)
            if any_sensor:
                for l in range(nl):
                    if has_sensor[l]:
                        r = b0 + l
                        for i in range(nf_all[r]):
                            if ft_all[r, i, FT_KIND] == KIND_SENSOR:
                                y_l[int(ft_all[r, i, FT_P0]), l] += sf[l, i]
            if noisy:
                _noise_and_quantise(y_l, rng, sp, draws, three)
            # -- 2. control
            if shared_ref:
                reference_derivatives(t, rp_all[b0], ref[0])
                for c in range(4):
                    for l in range(nl):
                        ref_l[c, l] = ref[0, c]
            else:
                for l in range(nl):
                    reference_derivatives(t, rp_all[b0 + l], ref[l])
                    for c in range(4):
                        ref_l[c, l] = ref[l, c]
            if use_lanes:
                lane_kernel(t, y_l, ref_l, u_prev, cp_l, cs_l, log_l, u_l)
            else:
                for l in range(nl):
                    if not active[l]:
                        continue
                    r = b0 + l
                    for c in range(3):
                        y[l, c] = y_l[c, l]
                        xt[l, c] = ls[L_X1 + c, l]
                    if need_truth:
                        tm0 = t + 0.25 * ts / n_sub_max
                        ct0, nu0, z0 = actuator_faults(t, tm0, ft_all[r], nf_all[r])
                        dv = disturbance_column(dp, l)
                        on0, lk0 = segment_switches(tm0, dv)
                        fe, ql = forcing(t, dv) if on0 else (0.0, 0.0)
                        xt[l, 3] = plant_rhs(ls[L_X1, l], ls[L_X2, l], ls[L_X3, l], u_prev[l], plant_column(pp, l),
                                             dv, ct0 + lk0, nu0, z0, on0, fe, ql)[1]
                    u_l[l] = kernel(t, y[l], ref[0 if shared_ref else l], xt[l], u_prev[l], cp_all[r], cs[l], log[l])
                    for c in range(n_log):
                        log_l[c, l] = log[l, c]
            for l in range(nl):
                u = u_l[l]
                u = u if u != u else min(max(u, -u_max), u_max)
                u_prev[l] = u if active[l] else u_prev[l]
                ls[L_U, l] = u_prev[l]
            if recording:
                jj = jrec - j0
                for c in range(3):
                    for l in range(nl):
                        buf[R_X + c, jj, l] = ls[L_X1 + c, l]
                        buf[R_Y + c, jj, l] = y_l[c, l]
                for l in range(nl):
                    buf[R_U, jj, l] = u_prev[l]
                    buf[R_REF, jj, l] = ref_l[0, l]
                    last_rec[l] = jrec if active[l] else last_rec[l]
                for c in range(n_log):
                    for l in range(nl):
                        buf[R_LOG + c, jj, l] = log_l[c, l]
                for l in range(nl):
                    if active[l] and nf_all[b0 + l] > 0:    # no faults: zero truth, never copied
                        _record_truth(t, ft_all, b0 + l, nf_all[b0 + l], sf, l, buf, jj)
                if jj == CHUNK - 1:
                    _flush_records(buf, CHUNK, j0, b0, out_row, last_rec, nf_all, x_rec_all, y_rec_all, u_rec_all,
                                   r_rec_all, mag_rec_all, act_rec_all, log_rec_all)
                    j0 += CHUNK
            # -- 3. plant over [t, t + ts) with the command held; finer steps under leakage
            n_max = _plan_steps(ls, fts, dp, rot, t, t_end, ts, n_sub, n_sub_leak)
            if k % ANCHOR_EVERY == 0:
                for l in range(nl):
                    ls[L_SWL, l], ls[L_CWL, l] = math.sin(dp[DP_FW, l] * t), math.cos(dp[DP_FW, l] * t)
                    ls[L_SWQ, l], ls[L_CWQ, l] = math.sin(dp[DP_QW, l] * t), math.cos(dp[DP_QW, l] * t)
            for l in range(nl):
                split = next_ev[l] < t_end
                ls[L_SPLIT, l] = 1.0 if split else 0.0
                if split and active[l]:
                    r = b0 + l
                    (ls[L_X1, l], ls[L_X2, l], ls[L_X3, l], q[l], ls[L_SWL, l], ls[L_CWL, l], ls[L_SWQ, l],
                     ls[L_CWQ, l]) = _split_sample(
                        t, t_end, int(ls[L_N, l]), ls[L_HK, l], ls[L_X1, l], ls[L_X2, l], ls[L_X3, l], u_prev[l],
                        plant_column(pp, l), disturbance_column(dp, l), ft_all[r], nf_all[r], ev_all[r], q[l],
                        sf[l], ls[L_RSL, l], ls[L_RCL, l], ls[L_RSQ, l], ls[L_RCQ, l], ls[L_SWL, l], ls[L_CWL, l],
                        ls[L_SWQ, l], ls[L_CWQ, l])
                if next_ev[l] <= t_end:          # the next event after this sample
                    r = b0 + l
                    while q[l] < n_ev and ev_all[r, q[l]] <= t_end:
                        q[l] += 1
                    next_ev[l] = ev_all[r, q[l]] if q[l] < n_ev else np.inf
            for s_i in range(1, n_max + 1):
                _step_spans(ls, nl, s_i, t, t_end)
                if any_actuator:
                    _fault_values(ls, fts)
                if any_sensor:
                    for l in range(nl):
                        if has_sensor[l] and ls[L_GO, l] != 0.0:
                            _sensor_fault_step(ls[L_TC, l], ls[L_H, l], ls[L_TM, l], sf[l], ft_all[b0 + l],
                                               nf_all[b0 + l])
                _rk4_lanes(ls, pp, dp)
            # -- divergence: stop the run, NaN its remaining record
            if _divergence(ls, pp, u_prev, active, p_limit_factor, y_limit, reason) == 0:
                continue
            for l in range(nl):
                if reason[l] == 0:
                    continue
                r = b0 + l
                active[l] = False
                n_active -= 1
                status[r] = 1
                div_t[r] = t_end
                div_reason[r] = reason[l]
                r = out_row[r]
                for jj in range(jrec + 1, x_rec_all.shape[1]):
                    for c in range(3):
                        x_rec_all[r, jj, c] = np.nan
                        y_rec_all[r, jj, c] = np.nan
                    u_rec_all[r, jj] = np.nan
                    r_rec_all[r, jj] = np.nan
                    for c in range(n_log):
                        log_rec_all[r, jj, c] = np.nan
                    for c in range(6):
                        mag_rec_all[r, jj, c] = np.nan
        _flush_records(buf, (n_samples - 1) // rec_every + 1 - j0, j0, b0, out_row, last_rec, nf_all, x_rec_all,
                       y_rec_all, u_rec_all, r_rec_all, mag_rec_all, act_rec_all, log_rec_all)


def _truth_specs() -> tuple[SignalSpec, ...]:
    return (
        SignalSpec(name="truth_leakage_coefficient", unit="m^3/(s*Pa^0.5)", group="truth",
                   description="internal-leakage coefficient C_t(t) (3.9)"),
        SignalSpec(name="truth_loss_of_effectiveness", unit="1", group="truth",
                   description="loss of effectiveness 1 - nu(t) (2.1)"),
        SignalSpec(name="truth_valve_bias_v", unit="V", group="truth", description="valve bias zeta_u(t)"),
        SignalSpec(name="truth_position_sensor_fault_m", unit="m", group="truth",
                   description="position sensor fault f_s1(t) (6.2)"),
        SignalSpec(name="truth_velocity_sensor_fault_m_s", unit="m/s", group="truth",
                   description="velocity sensor fault f_s2(t) (6.2)"),
        SignalSpec(name="truth_pressure_sensor_fault_pa", unit="Pa", group="truth",
                   description="pressure sensor fault f_s3(t) (6.2)"),
        SignalSpec(name="fault_active", unit="1", group="truth", channels=TRUTH_CHANNELS,
                   description="1 where a fault component is present and above 1 % of its size"),
    )


BASE_SPECS = (
    SignalSpec(name="position_m", unit="m", group="state", description="piston position x1 = y"),
    SignalSpec(name="velocity_m_s", unit="m/s", group="state", description="piston velocity x2"),
    SignalSpec(name="load_pressure_pa", unit="Pa", group="state", description="load pressure x3 = P_L"),
    SignalSpec(name="valve_voltage_v", unit="V", group="command",
               description="valve command u after saturation, held over the sample"),
    SignalSpec(name="measured_position_m", unit="m", group="measurement", description="y1 = x1 + f_s1 (+ noise)"),
    SignalSpec(name="measured_velocity_m_s", unit="m/s", group="measurement",
               description="y2 = x2 + f_s2 (+ noise)"),
    SignalSpec(name="measured_load_pressure_pa", unit="Pa", group="measurement",
               description="y3 = x3 + f_s3 (+ noise)"),
    SignalSpec(name="reference_position_m", unit="m", group="reference", description="desired position"),
)


def noise_seed(seed) -> int:
    """The 64-bit state of a run's in-loop noise stream, derived from an int or SeedSequence."""
    ss = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(int(seed))
    return int(ss.generate_state(1, dtype=np.uint64)[0])


def _events(sc) -> np.ndarray:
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


def _schedule(scenarios) -> np.ndarray:
    """The order in which the runs are simulated: runs that cost alike share blocks.

    A block takes the finer leakage plant step in a sample when any of its runs needs it, and
    evaluates the fault values and the orifice flow when any run has them, so runs are
    ordered by their first leakage (fault or disturbance, never = last), then by whether they
    have actuator faults, sensor faults and sensor noise, then by batch position. Each run's
    arithmetic is independent of its block, so the order changes the speed, never the data.
    """
    def cost(i):
        sc = scenarios[i]
        leaks = [f.onset_s for f in sc.faults if f.kind == "leakage"]
        if sc.disturbance.leak_coefficient:
            leaks.append(sc.disturbance.leak_start_s)
        return (min(leaks, default=math.inf), any(not f.kind.startswith("sensor_") for f in sc.faults),
                any(f.kind.startswith("sensor_") for f in sc.faults), not sc.sensors.is_ideal, i)

    return np.array(sorted(range(len(scenarios)), key=cost), dtype=np.int64)


#: Linux's madvise advice that write-faults a range in (not in Python's mmap module)
_MADV_POPULATE_WRITE = 23


def _record_array(shape, dtype=np.float64, populate=True) -> np.ndarray:
    """A zero-filled record array on pages the kernel will not back by transparent huge pages,
    faulted in by the kernel in one pass if ``populate``.

    NumPy asks for huge pages on large arrays; on a kernel whose THP defragmentation is set to
    ``madvise`` (a common default) each first touch may then stall on memory compaction, which
    measured 12-15 ms of system time per 30 s run (nine tenths of the page cost) on the
    benchmark machine. An anonymous mapping with ``MADV_NOHUGEPAGE`` costs the plain page
    faults, and as every page of a record array is written, ``MADV_POPULATE_WRITE`` (Linux
    5.14) faults them all in at once: 0.75-0.85 s instead of 1.0-1.1 s of system time for
    1.5 GB (a batch of 256 runs recorded at 1 kHz) on a KVM guest. Older kernels refuse the
    advice and fault the pages in on first touch. The ground-truth arrays of a batch with
    fault-free runs are not populated: those runs' rows are never written (their truth is
    zero), so their pages are never allocated, and the faulty runs' rows fault in as written.
    """
    size = int(np.prod(shape)) * np.dtype(dtype).itemsize
    if size < 1 << 22 or not hasattr(mmap, "MADV_NOHUGEPAGE"):
        return np.zeros(shape, dtype)
    buf = mmap.mmap(-1, size)
    buf.madvise(mmap.MADV_NOHUGEPAGE)
    try:
        if populate:
            buf.madvise(_MADV_POPULATE_WRITE)
    except OSError:
        pass
    return np.frombuffer(buf, dtype).reshape(shape)


def simulate(scenarios, *, seeds: Sequence[int] | None = None, record_interval_s: float | None = None,
             groups: Collection[str] | None = None, limits: Limits = Limits()) -> SimulationResult:
    """Simulate a batch of scenarios through the compiled closed loop.

    Parameters
    ----------
    scenarios : Scenario or sequence of Scenario
        All must share controller type, ``duration_s``, ``sample_time_s`` and
        ``plant_step_s``; everything else (faults, parameters, disturbances, gains, seeds)
        may differ per run.
    seeds : sequence of int, optional
        Per-run noise seeds; default each scenario's own ``seed``.
    record_interval_s : float, optional
        Recording interval, a multiple of the sample time (default: every sample).
    groups : collection of str, optional
        Signal groups to return (default all); see :mod:`ehadata.result`.
    limits : Limits
        Divergence limits.

    Returns
    -------
    SimulationResult
    """
    from ehadata.scenario import Scenario

    if isinstance(scenarios, Scenario):
        scenarios = [scenarios]
    scenarios = tuple(scenarios)
    if not scenarios:
        raise ConfigError("scenarios must be a non-empty sequence of Scenario; got an empty one")
    first = scenarios[0]
    ctrl_type = type(first.controller)
    for i, sc in enumerate(scenarios):
        for attr in ("duration_s", "sample_time_s", "plant_step_s", "leakage_plant_step_s", "u_max_v"):
            if getattr(sc, attr) != getattr(first, attr):
                raise ConfigError(f"scenarios[{i}].{attr} must equal scenarios[0].{attr} = "
                                  f"{getattr(first, attr)} within one batch; got {getattr(sc, attr)}")
        if type(sc.controller) is not ctrl_type:
            raise ConfigError(f"scenarios[{i}].controller must be {first.controller.name} like scenarios[0] "
                              f"within one batch; got {sc.controller.name}")
    n = len(scenarios)
    if seeds is None:
        seeds = [sc.seed for sc in scenarios]
    if len(seeds) != n:
        raise ConfigError(f"seeds must have one entry per scenario ({n}); got {len(seeds)}")
    order = _schedule(scenarios)
    batch = [scenarios[i] for i in order]  # the runs in simulation order; records go back to row order[i]
    ts = first.sample_time_s
    n_samples = first.n_samples
    n_sub = first.n_substeps
    n_sub_leak = first.n_leak_substeps
    if record_interval_s is None:
        rec_every = 1
    else:
        ratio = record_interval_s / ts
        rec_every = int(round(ratio))
        if rec_every < 1 or abs(ratio - rec_every) > 1e-9 * max(1.0, ratio):
            raise ConfigError(f"record_interval_s must be a positive multiple of sample_time_s = {ts}; "
                              f"got {record_interval_s}")
    n_rec = -(-n_samples // rec_every)

    n_ft = max(1, max(len(sc.faults) for sc in batch))
    pp = np.stack([sc.true_plant.vector() for sc in batch])
    dp = np.stack([sc.disturbance.vector() for sc in batch])
    ft = np.stack([fault_table(sc.faults, n_ft) for sc in batch])
    nf = np.array([len(sc.faults) for sc in batch], dtype=np.int64)
    evs = [_events(sc) for sc in batch]
    ev = np.full((n, max(1, max(len(e) for e in evs))), np.inf)
    for i, e in enumerate(evs):
        ev[i, :len(e)] = e
    sp = np.stack([sc.sensors.vector() for sc in batch])
    rp = np.stack([sc.reference.vector() for sc in batch])
    x0 = np.stack([sc.initial_state() for sc in batch])
    cps = [sc.controller.parameters(sc.plant, ts) for sc in batch]
    cp = np.zeros((n, max(1, max(p.size for p in cps))))
    for i, p in enumerate(cps):
        cp[i, :p.size] = p
    ref0 = np.empty(4)
    cs_list = []
    for sc, p in zip(batch, cps):
        reference_derivatives(0.0, sc.reference.vector(), ref0)
        cs_list.append(sc.controller.initial_state(sc.initial_measurement(), ref0.copy(), p))
    cs = np.stack(cs_list) if cs_list[0].size else np.zeros((n, 0))
    seeds64 = np.array([noise_seed(seeds[i]) for i in order], dtype=np.uint64)
    ctrl = first.controller
    n_log = len(ctrl.signals)

    x_rec = _record_array((n, n_rec, 3))
    y_rec = _record_array((n, n_rec, 3))
    u_rec = _record_array((n, n_rec))
    r_rec = _record_array((n, n_rec))
    every_run_faulty = bool(np.all(nf > 0))
    mag_rec = _record_array((n, n_rec, 6), populate=every_run_faulty)
    act_rec = _record_array((n, n_rec, 6), np.int8, populate=every_run_faulty)
    log_rec = _record_array((n, n_rec, n_log))
    status = np.zeros(n, dtype=np.int8)
    div_t = np.zeros(n)
    div_reason = np.zeros(n, dtype=np.int8)
    u_max = first.u_max_v
    c = np.ascontiguousarray
    lanes = compiled_lane_kernel(type(ctrl))
    use_lanes = lanes is not None and not any(sc.controller.uses_true_state for sc in scenarios)
    _simulate_batch(compiled_kernel(type(ctrl)), lanes if use_lanes else no_lane_kernel, use_lanes,
                    c(pp), c(dp), c(ft), c(nf), c(ev), c(sp), c(rp), c(cp),
                    c(cs), c(x0), seeds64, n_samples, ts, n_sub, n_sub_leak, rec_every, u_max, limits.pressure_factor,
                    limits.position_m, any(sc.controller.uses_true_state for sc in scenarios),
                    x_rec, y_rec, u_rec, r_rec, mag_rec, act_rec, log_rec,
                    status, div_t, div_reason, order)
    status[order], div_t[order], div_reason[order] = status.copy(), div_t.copy(), div_reason.copy()

    signals = {
        "position_m": x_rec[:, :, 0], "velocity_m_s": x_rec[:, :, 1], "load_pressure_pa": x_rec[:, :, 2],
        "valve_voltage_v": u_rec,
        "measured_position_m": y_rec[:, :, 0], "measured_velocity_m_s": y_rec[:, :, 1],
        "measured_load_pressure_pa": y_rec[:, :, 2],
        "reference_position_m": r_rec,
    }
    truth_names = [s.name for s in _truth_specs()]
    for c, name in enumerate(truth_names[:6]):
        signals[name] = mag_rec[:, :, c]
    signals["fault_active"] = act_rec
    for c, spec in enumerate(ctrl.signals):
        signals[spec.name] = log_rec[:, :, c]
    specs = {s.name: s for s in BASE_SPECS + _truth_specs() + tuple(ctrl.signals)}
    if groups is not None:
        groups = set(groups)
        specs = {k: s for k, s in specs.items() if s.group in groups}
        signals = {k: v for k, v in signals.items() if k in specs}
    time_s = (np.arange(n_rec) * rec_every) * ts  # the same products k * T_s as the loop
    return SimulationResult(
        time_s=time_s,
        signals=signals,
        specs=specs,
        status=status,
        diverged_at_s=np.where(status == STATUS_DIVERGED, div_t, np.nan),
        divergence_reason=tuple(REASONS[int(c)] for c in div_reason),
        scenarios=scenarios,
        seeds=np.array([int(s) if not isinstance(s, np.random.SeedSequence) else noise_seed(s)
                        for s in seeds], dtype=np.uint64),
    )


__all__ = ["simulate", "Limits", "BASE_SPECS", "STATUS_OK", "SENSOR_CHANNELS"]
