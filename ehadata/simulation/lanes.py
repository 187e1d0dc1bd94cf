"""The plant integration of a block of runs in lock-step: its state layout and its RK4.

The runs of a block (:data:`BLOCK` of them) advance together; every per-run quantity of the
plant is a row of one (row, run) array ``ls`` (rows ``L_*``), and each step of the
integration is a loop over the block's runs innermost, which LLVM vectorises. The loops read
the array flattened (:func:`flat_view`), so that its rows are a compile-time constant
``BLOCK`` apart.

The RK4 step here (:mod:`ehadata.rk4`) is :func:`ehadata.plant.rk4_core` with its four stages
(and the friction's ``tanh`` before each) as separate loops over the runs, the weighted sum of
the slopes kept in rows ``L_ACC`` between them: the same operations in the same order for each
run, so the same bits, with iterations short enough for the core to overlap them (see
:func:`rk4_lanes`).
"""

from __future__ import annotations

import numba as nb
from numba.core import types
from numba.core.extending import intrinsic
from numba.np.arrayobj import populate_array

from ehadata import compilation  # noqa: F401  (interleaves the loops compiled below; see ehadata.compilation)
from ehadata import vecmath as vm
from ehadata.faults import FT_END, FT_KIND, FT_ONSET, FT_P0
from ehadata.plant import (DP_F0, DP_FA, DP_INVVS, DP_LEAK, DP_QA, disturbance_column, fault_row, plant_column,
                           plant_rhs_given_tanh, segment_switches)

#: Runs simulated in lock-step: the plant is integrated for a block of runs at once, with the
#: loop over the block's runs innermost so that the compiler vectorises it.
BLOCK = 32

#: Rows of the plant's packed per-run state in the lock-step loop: the states, the held command,
#: the forcing sinusoids and their half-step rotations, the sample's step count and length,
#: whether an event splits the sample, the current step's start, length, midpoint and whether
#: it is taken, the fault values C_t, nu, zeta at the step's start, midpoint and end, and the
#: RK4 stages' scratch: the stage point (3 rows), the weighted sum of the slopes (3), the forcing
#: at the midpoint (2) and the friction's tanh at the stage point; then, for the step planning, the
#: load pressure at the previous sample's start and the sample's largest leakage coefficient.
(L_X1, L_X2, L_X3, L_U, L_SWL, L_CWL, L_SWQ, L_CWQ, L_RSL, L_RCL, L_RSQ, L_RCQ, L_N, L_HK, L_SPLIT,
 L_TC, L_H, L_TM, L_GO, L_F) = range(20)
L_XS, L_ACC, L_FEM, L_TANH, L_PPREV, L_CT = L_F + 9, L_F + 12, L_F + 15, L_F + 17, L_F + 18, L_F + 19
N_LANE = L_CT + 1


@intrinsic
def flat_view(typingctx, a):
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


@nb.njit(cache=True, inline="always")
def rotate(s0, c0, rs, rc):
    """sin and cos of a forcing sinusoid at a step's midpoint and end from their values at its
    start and the half-step rotation ``(sin, cos)(w h / 2)``: exact rotations (docs/model.md §2.2)."""
    sm = s0 * rc + c0 * rs
    cm = c0 * rc - s0 * rs
    return sm, cm, sm * rc + cm * rs, cm * rc - sm * rs


@nb.njit(cache=True, error_model="numpy")
def step_spans(ls, nl, s_i, t, t_end):
    """Span of every run's ``s_i``-th plant step of the sample, and whether the run takes it."""
    f = flat_view(ls)  # flat, so that rows are a constant BLOCK apart and the loops vectorise
    for l in range(nl):
        n = f[(L_N) * BLOCK + l]
        tc = t + (s_i - 1) * f[(L_HK) * BLOCK + l]
        f[(L_TC) * BLOCK + l] = tc
        f[(L_H) * BLOCK + l] = (t_end if s_i == n else t + s_i * f[(L_HK) * BLOCK + l]) - tc
        f[(L_TM) * BLOCK + l] = tc + 0.5 * f[(L_H) * BLOCK + l]
        f[(L_GO) * BLOCK + l] = 1.0 if s_i <= n and f[(L_SPLIT) * BLOCK + l] == 0.0 else 0.0


@nb.njit(cache=True, error_model="numpy")
def fault_values(ls, fts):
    """C_t, nu and zeta_u at every run's step start, midpoint and end (:func:`ehadata.plant.actuator_faults`
    over the (row, field, run) fault table, the same sums in the same order)."""
    f = flat_view(ls)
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
def _friction_lanes(f, dp, at_start):
    """The friction's ``tanh(x2 / v_s)`` at the step's start (``at_start``) or at the stage
    point (rows ``L_XS``) for every run, into row ``L_TANH``; ``at_start`` is a constant where
    this is inlined."""
    nl = dp.shape[1]
    for l in range(nl):
        x2 = f[L_X2 * BLOCK + l] if at_start else f[(L_XS + 1) * BLOCK + l]
        f[L_TANH * BLOCK + l] = vm.tanh(x2 * dp[DP_INVVS, l])


@nb.njit(cache=True, inline="always", error_model="numpy")
def _first_stage_lanes(f, pp, dp, leaky):
    """RK4 stage 1 of :func:`ehadata.plant.rk4_core` for every run of the block: the slope at
    the step's start into the weighted sum (rows ``L_ACC``), the next stage point (rows
    ``L_XS``) and the forcing at the midpoint (rows ``L_FEM``). ``leaky`` (a constant where
    this is inlined) False drops the orifice flow (3.8)."""
    nl = pp.shape[1]
    for l in range(nl):
        pv = plant_column(pp, l)
        dv = disturbance_column(dp, l)
        f0, fa, qa = dv[DP_F0], dv[DP_FA], dv[DP_QA]
        dist_on, leak = segment_switches(f[L_TM * BLOCK + l], dv)
        h = f[L_H * BLOCK + l]
        x1, x2, x3 = f[L_X1 * BLOCK + l], f[L_X2 * BLOCK + l], f[L_X3 * BLOCK + l]
        c = f[L_F * BLOCK + l] + leak if leaky else 0.0
        a1, a2, a3 = plant_rhs_given_tanh(x1, x2, x3, f[L_U * BLOCK + l], pv, dv, c, f[(L_F + 1) * BLOCK + l],
                                          f[(L_F + 2) * BLOCK + l], dist_on, f0 + fa * f[L_SWL * BLOCK + l],
                                          qa * f[L_SWQ * BLOCK + l], f[L_TANH * BLOCK + l])
        f[L_ACC * BLOCK + l], f[(L_ACC + 1) * BLOCK + l], f[(L_ACC + 2) * BLOCK + l] = a1, a2, a3
        f[L_XS * BLOCK + l] = x1 + 0.5 * h * a1
        f[(L_XS + 1) * BLOCK + l] = x2 + 0.5 * h * a2
        f[(L_XS + 2) * BLOCK + l] = x3 + 0.5 * h * a3
        sm_l = rotate(f[L_SWL * BLOCK + l], f[L_CWL * BLOCK + l], f[L_RSL * BLOCK + l], f[L_RCL * BLOCK + l])[0]
        sm_q = rotate(f[L_SWQ * BLOCK + l], f[L_CWQ * BLOCK + l], f[L_RSQ * BLOCK + l], f[L_RCQ * BLOCK + l])[0]
        f[L_FEM * BLOCK + l] = f0 + fa * sm_l
        f[(L_FEM + 1) * BLOCK + l] = qa * sm_q


@nb.njit(cache=True, inline="always", error_model="numpy")
def _middle_stage_lanes(f, pp, dp, leaky, half):
    """RK4 stage 2 (``half``: the next point half a step on) or 3 (a whole step on) of
    :func:`ehadata.plant.rk4_core` for every run: the slope at the stage point, twice, into the
    weighted sum, and the next stage point. ``leaky`` and ``half`` are constants where this is
    inlined."""
    nl = pp.shape[1]
    for l in range(nl):
        pv = plant_column(pp, l)
        dv = disturbance_column(dp, l)
        dist_on, leak = segment_switches(f[L_TM * BLOCK + l], dv)
        h = f[L_H * BLOCK + l]
        x1, x2, x3 = f[L_X1 * BLOCK + l], f[L_X2 * BLOCK + l], f[L_X3 * BLOCK + l]
        c = f[(L_F + 3) * BLOCK + l] + leak if leaky else 0.0
        b1, b2, b3 = plant_rhs_given_tanh(f[L_XS * BLOCK + l], f[(L_XS + 1) * BLOCK + l], f[(L_XS + 2) * BLOCK + l],
                                          f[L_U * BLOCK + l], pv, dv, c, f[(L_F + 4) * BLOCK + l],
                                          f[(L_F + 5) * BLOCK + l], dist_on, f[L_FEM * BLOCK + l],
                                          f[(L_FEM + 1) * BLOCK + l], f[L_TANH * BLOCK + l])
        f[L_ACC * BLOCK + l] = f[L_ACC * BLOCK + l] + 2.0 * b1
        f[(L_ACC + 1) * BLOCK + l] = f[(L_ACC + 1) * BLOCK + l] + 2.0 * b2
        f[(L_ACC + 2) * BLOCK + l] = f[(L_ACC + 2) * BLOCK + l] + 2.0 * b3
        f[L_XS * BLOCK + l] = x1 + 0.5 * h * b1 if half else x1 + h * b1
        f[(L_XS + 1) * BLOCK + l] = x2 + 0.5 * h * b2 if half else x2 + h * b2
        f[(L_XS + 2) * BLOCK + l] = x3 + 0.5 * h * b3 if half else x3 + h * b3


@nb.njit(cache=True, inline="always", error_model="numpy")
def _last_stage_lanes(f, pp, dp, leaky):
    """RK4 stage 4 of :func:`ehadata.plant.rk4_core` for every run: the slope at the step's
    end, then the end state ``x + h/6 (sum + k4)`` and the forcing sinusoids at the end, for
    the runs that take the step (row ``L_GO``). ``leaky`` is a constant where this is inlined."""
    nl = pp.shape[1]
    for l in range(nl):
        pv = plant_column(pp, l)
        dv = disturbance_column(dp, l)
        f0, fa, qa = dv[DP_F0], dv[DP_FA], dv[DP_QA]
        dist_on, leak = segment_switches(f[L_TM * BLOCK + l], dv)
        h = f[L_H * BLOCK + l]
        x1, x2, x3 = f[L_X1 * BLOCK + l], f[L_X2 * BLOCK + l], f[L_X3 * BLOCK + l]
        sw_l, cw_l, sw_q, cw_q = f[L_SWL * BLOCK + l], f[L_CWL * BLOCK + l], f[L_SWQ * BLOCK + l], f[L_CWQ * BLOCK + l]
        _, _, s1_l, c1_l = rotate(sw_l, cw_l, f[L_RSL * BLOCK + l], f[L_RCL * BLOCK + l])
        _, _, s1_q, c1_q = rotate(sw_q, cw_q, f[L_RSQ * BLOCK + l], f[L_RCQ * BLOCK + l])
        c = f[(L_F + 6) * BLOCK + l] + leak if leaky else 0.0
        d1, d2, d3 = plant_rhs_given_tanh(f[L_XS * BLOCK + l], f[(L_XS + 1) * BLOCK + l], f[(L_XS + 2) * BLOCK + l],
                                          f[L_U * BLOCK + l], pv, dv, c, f[(L_F + 7) * BLOCK + l],
                                          f[(L_F + 8) * BLOCK + l], dist_on, f0 + fa * s1_l, qa * s1_q,
                                          f[L_TANH * BLOCK + l])
        h6 = h / 6.0
        go = f[L_GO * BLOCK + l] != 0.0
        f[L_X1 * BLOCK + l] = x1 + h6 * (f[L_ACC * BLOCK + l] + d1) if go else x1
        f[L_X2 * BLOCK + l] = x2 + h6 * (f[(L_ACC + 1) * BLOCK + l] + d2) if go else x2
        f[L_X3 * BLOCK + l] = x3 + h6 * (f[(L_ACC + 2) * BLOCK + l] + d3) if go else x3
        f[L_SWL * BLOCK + l] = s1_l if go else sw_l
        f[L_CWL * BLOCK + l] = c1_l if go else cw_l
        f[L_SWQ * BLOCK + l] = s1_q if go else sw_q
        f[L_CWQ * BLOCK + l] = c1_q if go else cw_q


@nb.njit(cache=True, error_model="numpy")
def rk4_lanes(ls, pp, dp):
    """One RK4 plant step of every run of the block that takes it (:func:`ehadata.plant.rk4_core`),
    the forcing sinusoids advanced to the step's midpoint and end by exact rotation
    (docs/model.md §2.2).

    The step is split into loops over the block's runs, one per stage and, before each, one for
    the friction's ``tanh``: in one loop over the whole step, each vector iteration is one
    dependency chain (the ``tanh`` of four stages, one after the other) too long for the core to
    overlap two iterations; the short loops' iterations overlap. The arithmetic of each run is
    that of :func:`ehadata.plant.rk4_core`, in its order, so the same bits.

    The stages are inlined here, one level deep: numba copies an inlined function's whole IR
    into its caller, at a cost that grows with the square of the callee's size, so a function
    that gathers inlined stages is itself called, not inlined. A block without a leakage in
    any run (:func:`any_leakage`) takes :func:`rk4_lanes_dry` instead."""
    f = flat_view(ls)  # flat, so that rows are a constant BLOCK apart and the loops vectorise
    _friction_lanes(f, dp, True)
    _first_stage_lanes(f, pp, dp, True)
    _friction_lanes(f, dp, False)
    _middle_stage_lanes(f, pp, dp, True, True)
    _friction_lanes(f, dp, False)
    _middle_stage_lanes(f, pp, dp, True, False)
    _friction_lanes(f, dp, False)
    _last_stage_lanes(f, pp, dp, True)


@nb.njit(cache=True, error_model="numpy")
def rk4_lanes_dry(ls, pp, dp):
    """:func:`rk4_lanes` without the orifice flow (3.8), for a block without a leakage.

    LLVM does not unswitch the loops on ``leaky`` by itself, and the vector loops would compute
    the flow's two square roots and division in every stage and discard them. Both copies do
    the same arithmetic on every run whose leakage is zero (the flow is skipped there either
    way). docs/performance.md gives the measured gains."""
    f = flat_view(ls)
    _friction_lanes(f, dp, True)
    _first_stage_lanes(f, pp, dp, False)
    _friction_lanes(f, dp, False)
    _middle_stage_lanes(f, pp, dp, False, True)
    _friction_lanes(f, dp, False)
    _middle_stage_lanes(f, pp, dp, False, False)
    _friction_lanes(f, dp, False)
    _last_stage_lanes(f, pp, dp, False)


@nb.njit(cache=True, inline="always", error_model="numpy")
def any_leakage(ls, dp):
    """Whether any run of the block has a leakage (disturbance, or fault at the current step's
    start, midpoint or end): it then takes :func:`rk4_lanes`, else :func:`rk4_lanes_dry`.

    Inlined, and it calls nothing: an inlined function's array arguments are new references in
    the caller, which numba removes again only where no call lies between, while a function
    that calls others keeps the references it takes on every array argument (two atomic
    operations each, on every call); so the caller calls the two RK4 copies itself."""
    f = flat_view(ls)
    leaky = False
    for l in range(dp.shape[1]):
        leaky = leaky or dp[DP_LEAK, l] != 0.0 or f[L_F * BLOCK + l] != 0.0 or f[(L_F + 3) * BLOCK + l] != 0.0 \
            or f[(L_F + 6) * BLOCK + l] != 0.0
    return leaky


@nb.njit(cache=True, inline="always", error_model="numpy")
def measure(ls, y):
    """The true states of every run of a block into ``y`` (3, run); the simulator then adds the
    sensor faults and :func:`ehadata.simulation.noise.noise_and_quantise` (6.2)."""
    f = flat_view(ls)
    nl = y.shape[1]
    for c in range(3):
        for l in range(nl):
            y[c, l] = f[(L_X1 + c) * BLOCK + l]
