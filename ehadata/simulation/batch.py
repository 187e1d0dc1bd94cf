"""The compiled closed loop of a batch: its typed inputs and outputs, and the lock-step loop.

:func:`simulate_batch` takes the controller's two kernels and one :class:`Batch`: the runs'
inputs (:class:`RunInputs`, one row per run in simulation order), the loop's settings
(:class:`LoopSettings`) and the output arrays (:class:`Records`). It simulates the runs in
blocks of :data:`~ehadata.simulation.lanes.BLOCK`, every block's runs advanced in lock-step,
sample by sample:

1. measurement (6.2): the true states, plus the sensor faults, noise and quantisation;
2. control: the lane kernel on the whole block when the settings say so, else the scalar
   kernel run by run; the command saturated at ``+-u_max_v`` and held over the sample;
3. recording of the sample (every ``record_every`` samples) into the block's buffer;
4. the plant over the sample (:mod:`ehadata.simulation.steps`, :mod:`ehadata.simulation.lanes`);
5. divergence: a diverged run stops, and its remaining records are NaN.

Each run's arithmetic is the same whatever block it is in, so a batch equals its runs one by
one. The structures are numba named tuples (:data:`BATCH_TYPE`), so one compiled loop serves
every controller: the kernels are passed as function pointers
(:data:`~ehadata.controllers.base.KERNEL_TYPE`).

Steps 1 and 2 are inlined into the loop; steps 3 and 4, and everything done once per block or
per divergence, are functions of their own: numba inlines by copying a function's whole IR
into its caller, at a cost that grows faster than the function's size, while a call once per
sample costs a few tens of nanoseconds against the microseconds a sample of a block takes.
Inside a sample, the loops over a block's runs (the plant's RK4 stages) are inlined, as a call
per plant step would cost more (docs/performance.md).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba as nb
import numpy as np
from numba.core import types

from ehadata import compilation  # noqa: F401  (interleaves the loops compiled below; see ehadata.compilation)
from ehadata.controllers.base import KERNEL_TYPE, LANE_KERNEL_TYPE, compiled
from ehadata.faults import FT_KIND, FT_P0, KIND_SENSOR
from ehadata.plant import (DP_FW, DP_QW, actuator_faults, disturbance_column, forcing, plant_column, plant_rhs,
                           segment_switches)
from ehadata.references import reference_derivatives
from ehadata.simulation.lanes import (BLOCK, L_CWL, L_CWQ, L_GO, L_H, L_N, L_HK, L_PPREV, L_RCL, L_RCQ, L_RSL, L_RSQ,
                                      L_SPLIT, L_SWL, L_SWQ, L_TC, L_TM, L_U, L_X1, L_X2, L_X3, N_LANE, any_leakage,
                                      fault_values, measure, rk4_lanes, rk4_lanes_dry, step_spans)
from ehadata.simulation.noise import noise_and_quantise
from ehadata.simulation.records import CHUNK, R_LOG, R_REF, R_U, R_X, R_Y, flush_records, record_truth
from ehadata.simulation.sensor_faults import sensor_fault_step
from ehadata.simulation.steps import ANCHOR_EVERY, divergence, plan_steps, split_sample


class RunInputs(NamedTuple):
    """Per-run inputs of a batch, one row per run in simulation order (float64 unless noted).

    Attributes
    ----------
    plant : ndarray, shape (n, 10)
        :meth:`ehadata.params.PlantParameters.vector` of the true plant.
    disturbance : ndarray, shape (n, 11)
        :meth:`ehadata.disturbances.Disturbance.vector`.
    faults : ndarray, shape (n, F, FT_WIDTH)
        :func:`ehadata.faults.fault_table`, padded to the batch's largest fault count.
    n_faults : ndarray of int64, shape (n,)
        Faults of each run (rows of ``faults`` in use).
    events : ndarray, shape (n, E)
        :func:`ehadata.simulation.steps.events`, padded with ``inf``.
    sensors : ndarray, shape (n, 6)
        :meth:`ehadata.sensors.SensorModel.vector`.
    reference : ndarray, shape (n, R)
        :meth:`ehadata.references.Reference.vector`.
    controller_params : ndarray, shape (n, P)
        :meth:`ehadata.controllers.base.Controller.parameters`, zero-padded.
    controller_state : ndarray, shape (n, S)
        :meth:`ehadata.controllers.base.Controller.initial_state`.
    initial_state : ndarray, shape (n, 3)
        The plant's state at t = 0.
    noise_state : ndarray of uint64, shape (n,)
        :func:`ehadata.simulation.noise.noise_seed` of each run.
    row : ndarray of int64, shape (n,)
        The row of :class:`Records` each run's records go to.
    """

    plant: np.ndarray
    disturbance: np.ndarray
    faults: np.ndarray
    n_faults: np.ndarray
    events: np.ndarray
    sensors: np.ndarray
    reference: np.ndarray
    controller_params: np.ndarray
    controller_state: np.ndarray
    initial_state: np.ndarray
    noise_state: np.ndarray
    row: np.ndarray


class LoopSettings(NamedTuple):
    """What every run of a batch shares.

    Attributes
    ----------
    n_samples : int
        Controller samples of a run.
    sample_time_s : float
        Controller sample time T_s.
    n_substeps, n_leak_substeps : int
        Plant steps per sample, normally and at most where a leakage is present
        (``n_substeps`` times a power of two; :func:`ehadata.simulation.steps.plan_steps`).
    record_every : int
        Samples per record.
    u_max_v : float
        Saturation of the valve command.
    pressure_limit_factor, position_limit_m : float
        Divergence limits (:class:`ehadata.simulation.steps.Limits`).
    use_lanes : bool
        Call the lane kernel on each block (else the scalar kernel run by run).
    need_truth : bool
        Fill the scalar kernel's ``x_true`` (a controller reads it).
    """

    n_samples: int
    sample_time_s: float
    n_substeps: int
    n_leak_substeps: int
    record_every: int
    u_max_v: float
    pressure_limit_factor: float
    position_limit_m: float
    use_lanes: bool
    need_truth: bool


class Records(NamedTuple):
    """The outputs of a batch. Records are indexed by :attr:`RunInputs.row`, the per-run
    status arrays by the simulation order (float64 unless noted; T records, L logged signals).

    Attributes
    ----------
    state, measured : ndarray, shape (n, T, 3)
        True states x1, x2, x3 and their measurements.
    command, reference : ndarray, shape (n, T)
        Saturated valve command and reference position.
    truth_magnitude : ndarray, shape (n, T, 6)
        Ground-truth magnitudes (:data:`ehadata.simulation.specs.TRUTH_SPECS`).
    truth_active : ndarray of int8, shape (n, T, 6)
        Ground-truth active flags.
    log : ndarray, shape (n, T, L)
        The controller's logged signals.
    status, reason : ndarray of int8, shape (n,)
        0 ok, 1 diverged; the divergence code (:data:`ehadata.simulation.steps.REASONS`).
    diverged_at_s : ndarray, shape (n,)
        End of the sample after which the run diverged (NaN when it did not).
    """

    state: np.ndarray
    measured: np.ndarray
    command: np.ndarray
    reference: np.ndarray
    truth_magnitude: np.ndarray
    truth_active: np.ndarray
    log: np.ndarray
    status: np.ndarray
    reason: np.ndarray
    diverged_at_s: np.ndarray


class Batch(NamedTuple):
    """Everything :func:`simulate_batch` reads and writes, but the controller's kernels."""

    inputs: RunInputs
    settings: LoopSettings
    records: Records


def _named_tuple_type(cls, field_types: dict):
    if tuple(field_types) != cls._fields:
        raise TypeError(f"numba field types of {cls.__name__} must follow its fields {cls._fields}")
    return types.NamedTuple(tuple(field_types.values()), cls)


_F1, _F2, _F3 = types.float64[::1], types.float64[:, ::1], types.float64[:, :, ::1]
_I1 = types.int64[::1]
#: The numba type of a :class:`Batch` (C-contiguous arrays of the documented dtypes; Python int,
#: float and bool settings).
BATCH_TYPE = _named_tuple_type(Batch, {
    "inputs": _named_tuple_type(RunInputs, {
        "plant": _F2, "disturbance": _F2, "faults": _F3, "n_faults": _I1, "events": _F2, "sensors": _F2,
        "reference": _F2, "controller_params": _F2, "controller_state": _F2, "initial_state": _F2,
        "noise_state": types.uint64[::1], "row": _I1}),
    "settings": _named_tuple_type(LoopSettings, {
        "n_samples": types.int64, "sample_time_s": types.float64, "n_substeps": types.int64,
        "n_leak_substeps": types.int64, "record_every": types.int64, "u_max_v": types.float64,
        "pressure_limit_factor": types.float64, "position_limit_m": types.float64, "use_lanes": types.boolean,
        "need_truth": types.boolean}),
    "records": _named_tuple_type(Records, {
        "state": _F3, "measured": _F3, "command": _F2, "reference": _F2, "truth_magnitude": _F3,
        "truth_active": types.int8[:, :, ::1], "log": _F3, "status": types.int8[::1],
        "reason": types.int8[::1], "diverged_at_s": _F1}),
})
#: The numba signature of :func:`simulate_batch`.
SIMULATE_BATCH_SIGNATURE = types.void(KERNEL_TYPE, LANE_KERNEL_TYPE, BATCH_TYPE)


class Block(NamedTuple):
    """The work arrays of one block of ``nl`` runs (runs ``b0:b0 + nl`` of the batch):
    (field, run) copies of the inputs and the loop's per-run state."""

    b0: int
    pp: np.ndarray          # (10, nl) plant parameters
    dp: np.ndarray          # (11, nl) disturbance
    sp: np.ndarray          # (6, nl) sensors
    fts: np.ndarray         # (F, 5, nl) fault tables' first five fields, for the vectorised fault values
    cp_l: np.ndarray        # (P, nl) lane kernel's parameters (empty for the scalar kernel)
    cs_l: np.ndarray        # (S, nl) lane kernel's state (empty for the scalar kernel)
    cs: np.ndarray          # (nl, S) scalar kernel's state (empty for the lane kernel)
    log_l: np.ndarray       # (max(L, 1), nl) controller log
    y_l: np.ndarray         # (3, nl) measurement
    ref_l: np.ndarray       # (4, nl) reference and derivatives
    u_l: np.ndarray         # (nl,) the kernel's command
    y: np.ndarray           # (nl, 3) scalar kernel's measurement
    ref: np.ndarray         # (nl, 4) scalar kernel's reference
    xt: np.ndarray          # (nl, 4) scalar kernel's x_true
    log: np.ndarray         # (nl, max(L, 1)) scalar kernel's log
    sf: np.ndarray          # (nl, F) sensor-fault states
    ls: np.ndarray          # (N_LANE, BLOCK) the plant's per-run state (rows L_*)
    rng: np.ndarray         # (nl,) noise stream states
    q: np.ndarray           # (nl,) int64 index of each run's next event
    active: np.ndarray      # (nl,) bool: not diverged
    reason: np.ndarray      # (nl,) int64 divergence code of the sample
    next_ev: np.ndarray     # (nl,) each run's first event after the current sample's start
    buf: np.ndarray         # (R_LOG + L, CHUNK, nl) buffered records
    last_rec: np.ndarray    # (nl,) int64 each run's last recorded sample
    has_sensor: np.ndarray  # (nl,) bool: the run has a sensor fault
    rot: np.ndarray         # (4 (j_max + 1), nl) half-step rotations of the forcing, at T_s / (n_substeps 2^j)
    u_prev: np.ndarray      # (nl,) the command held over the last sample


@nb.njit(cache=True)
def _columns(a, b0, b1):
    """Rows ``b0:b1`` of a (run, field) array as a C-contiguous (field, run) array."""
    out = np.empty((a.shape[1], b1 - b0))
    for j in range(a.shape[1]):
        for l in range(b1 - b0):
            out[j, l] = a[b0 + l, j]
    return out


@nb.njit(cache=True, inline="always", error_model="numpy")
def _new_block(batch, b0, b1):
    """The work arrays of runs ``b0:b1``, the plant at its initial state."""
    inp, cfg = batch.inputs, batch.settings
    nl = b1 - b0
    n_ft = inp.faults.shape[1]
    n_log = batch.records.log.shape[2]
    fts = np.empty((n_ft, 5, nl))
    for i in range(n_ft):
        for l in range(nl):
            for c in range(5):
                fts[i, c, l] = inp.faults[b0 + l, i, c]
    use_lanes = cfg.use_lanes
    blk = Block(
        b0, _columns(inp.plant, b0, b1), _columns(inp.disturbance, b0, b1), _columns(inp.sensors, b0, b1), fts,
        _columns(inp.controller_params, b0, b1) if use_lanes else np.empty((0, 0)),
        _columns(inp.controller_state, b0, b1) if use_lanes else np.empty((0, 0)),
        np.empty((0, 0)) if use_lanes else inp.controller_state[b0:b1].copy(),
        np.zeros((max(n_log, 1), nl)), np.empty((3, nl)), np.empty((4, nl)), np.empty(nl), np.empty((nl, 3)),
        np.empty((nl, 4)), np.zeros((nl, 4)), np.zeros((nl, max(n_log, 1))), np.zeros((nl, max(1, n_ft))),
        np.zeros((N_LANE, BLOCK)), inp.noise_state[b0:b1].copy(), np.zeros(nl, dtype=np.int64),
        np.ones(nl, dtype=np.bool_), np.zeros(nl, dtype=np.int64), np.empty(nl),
        np.empty((R_LOG + n_log, CHUNK, nl)), np.full(nl, -1, dtype=np.int64), np.zeros(nl, dtype=np.bool_),
        np.empty((4 * (leak_levels(cfg) + 1), nl)), np.zeros(nl))
    return blk


@nb.njit(cache=True, inline="always")
def leak_levels(cfg):
    """``j_max``: a leakage sample takes at most ``n_substeps 2^j_max = n_leak_substeps`` steps."""
    j = 0
    while cfg.n_substeps * 2 ** j < cfg.n_leak_substeps:
        j += 1
    return j


@nb.njit(cache=True, error_model="numpy")
def _start_block(batch, b0, b1):
    """The work arrays of runs ``b0:b1`` (:func:`_new_block`), their runs set to t = 0 and their
    status to ok, and what the block's runs need: ``(block, draws, three, noisy, shared_ref,
    any_sensor, any_actuator)`` (noise on some channel of a run, noise on all three channels of
    a run, any noise or quantisation, one reference for all, a sensor fault, an actuator fault)."""
    blk = _new_block(batch, b0, b1)
    inp, cfg, rec = batch.inputs, batch.settings, batch.records
    ls, dp, sp, q = blk.ls, blk.dp, blk.sp, blk.q
    ts, n_sub = cfg.sample_time_s, cfg.n_substeps
    n_ev = inp.events.shape[1]
    draws = three = noisy = any_sensor = any_actuator = False
    shared_ref = True
    for l in range(blk.u_l.size):
        r = b0 + l
        ls[L_X1, l], ls[L_X2, l], ls[L_X3, l] = inp.initial_state[r, 0], inp.initial_state[r, 1], \
            inp.initial_state[r, 2]
        ls[L_PPREV, l] = ls[L_X3, l]
        while q[l] < n_ev and inp.events[r, q[l]] <= 0.0:
            q[l] += 1
        blk.next_ev[l] = inp.events[r, q[l]] if q[l] < n_ev else np.inf
        rec.status[r] = 0
        rec.diverged_at_s[r] = np.nan
        rec.reason[r] = 0
        for c in range(6):
            noisy = noisy or sp[c, l] > 0.0
        draws = draws or sp[0, l] > 0.0 or sp[1, l] > 0.0 or sp[2, l] > 0.0
        three = three or (sp[0, l] > 0.0 and sp[1, l] > 0.0 and sp[2, l] > 0.0)
        for i in range(inp.n_faults[r]):
            if inp.faults[r, i, FT_KIND] == KIND_SENSOR:
                blk.has_sensor[l] = True
                any_sensor = True
            else:
                any_actuator = True
        for j in range(blk.rot.shape[0] // 4):
            hj = ts / (n_sub * 2 ** j)
            blk.rot[4 * j, l] = math.sin(0.5 * dp[DP_FW, l] * hj)
            blk.rot[4 * j + 1, l] = math.cos(0.5 * dp[DP_FW, l] * hj)
            blk.rot[4 * j + 2, l] = math.sin(0.5 * dp[DP_QW, l] * hj)
            blk.rot[4 * j + 3, l] = math.cos(0.5 * dp[DP_QW, l] * hj)
        for c in range(inp.reference.shape[1]):
            if inp.reference[r, c] != inp.reference[b0, c]:
                shared_ref = False
    if not any_actuator:
        fault_values(ls, blk.fts[:0])   # the fault-free values, once
    return blk, draws, three, noisy, shared_ref, any_sensor, any_actuator


@nb.njit(cache=True, inline="always", error_model="numpy")
def _measure(ls, y_l, sf, has_sensor, faults, n_faults, b0, any_sensor):
    """Step 1 but the noise: ``x + f_s`` (6.2) of every run of the block into ``y_l``.

    Inlined, and it calls nothing (the loop calls :func:`~ehadata.simulation.noise.noise_and_quantise`
    after it): the array arguments of an inlined function are new references, which numba
    removes again only where no call lies between."""
    measure(ls, y_l)
    if any_sensor:
        for l in range(y_l.shape[1]):
            if has_sensor[l]:
                r = b0 + l
                for i in range(n_faults[r]):
                    if faults[r, i, FT_KIND] == KIND_SENSOR:
                        y_l[int(faults[r, i, FT_P0]), l] += sf[l, i]


@nb.njit(cache=True, error_model="numpy")
def _true_acceleration(t, l, r, ls, u_prev, pp, dp, faults, n_faults, tm0):
    """The true acceleration x2' of the block's run ``l`` (batch run ``r``) at ``t`` (the
    scalar kernel's ``x_true[3]``, for the debugging modes that read it), with the faults and
    disturbances of the sample's first plant step, whose midpoint is ``tm0``."""
    ct0, nu0, z0 = actuator_faults(t, tm0, faults[r], n_faults[r])
    dv = disturbance_column(dp, l)
    on0, lk0 = segment_switches(tm0, dv)
    fe, ql = forcing(t, dv) if on0 else (0.0, 0.0)
    return plant_rhs(ls[L_X1, l], ls[L_X2, l], ls[L_X3, l], u_prev[l], plant_column(pp, l), dv, ct0 + lk0, nu0, z0,
                     on0, fe, ql)[1]


@nb.njit(cache=True, inline="always", error_model="numpy")
def _scalar_control(kernel, t, b0, ls, y_l, ref, shared_ref, u_l, u_prev, active, log_l, n_log, params, y, xt, cs,
                    log, pp, dp, faults, n_faults, tm0, need_truth):
    """Step 2 with the scalar kernel, run by run (controllers without a lane kernel, and the
    debugging modes that read the true state): the block's commands into ``u_l``. ``y``, ``xt``,
    ``cs`` and ``log`` are the scalar kernel's (run, field) arrays (measurement, true state,
    state, log)."""
    for l in range(u_l.size):
        if not active[l]:
            continue
        for c in range(3):
            y[l, c] = y_l[c, l]
            xt[l, c] = ls[L_X1 + c, l]
        if need_truth:
            xt[l, 3] = _true_acceleration(t, l, b0 + l, ls, u_prev, pp, dp, faults, n_faults, tm0)
        u_l[l] = kernel(t, y[l], ref[0 if shared_ref else l], xt[l], u_prev[l], params[b0 + l], cs[l], log[l])
        for c in range(n_log):
            log_l[c, l] = log[l, c]


@nb.njit(cache=True, inline="always", error_model="numpy")
def _reference(t, reference, b0, ref, ref_l, shared_ref):
    """The reference and its derivatives at ``t`` of every run of the block into ``ref_l``."""
    nl = ref_l.shape[1]
    if shared_ref:
        reference_derivatives(t, reference[b0], ref[0])
        for c in range(4):
            for l in range(nl):
                ref_l[c, l] = ref[0, c]
    else:
        for l in range(nl):
            reference_derivatives(t, reference[b0 + l], ref[l])
            for c in range(4):
                ref_l[c, l] = ref[l, c]


@nb.njit(cache=True, inline="always", error_model="numpy")
def _hold(u_l, u_prev, active, ls, u_max):
    """The kernel's commands saturated at ``+-u_max`` and held over the sample (NaN kept)."""
    for l in range(u_l.size):
        u = u_l[l]
        u = u if u != u else min(max(u, -u_max), u_max)
        u_prev[l] = u if active[l] else u_prev[l]
        ls[L_U, l] = u_prev[l]


@nb.njit(cache=True, error_model="numpy")
def _record(t, jrec, jj, ls, y_l, u_prev, ref_l, log_l, n_log, active, last_rec, sf, faults, n_faults, b0, buf):
    """Step 3: sample ``jrec`` (at ``t``) into record ``jj`` of the block's buffer ``buf``."""
    nl = u_prev.size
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
        if active[l] and n_faults[b0 + l] > 0:    # no faults: zero truth, never copied
            record_truth(t, faults, b0 + l, n_faults[b0 + l], sf, l, buf, jj)


@nb.njit(cache=True, inline="always", error_model="numpy")
def _split_samples(t, t_end, ls, pp, dp, q, next_ev, active, u_prev, sf, events, faults, n_faults, b0):
    """The runs of the block whose sample ``[t, t_end)`` an event splits, integrated run by run
    (:func:`~ehadata.simulation.steps.split_sample`); every run's next event."""
    n_ev = events.shape[1]
    for l in range(u_prev.size):
        split = next_ev[l] < t_end
        ls[L_SPLIT, l] = 1.0 if split else 0.0
        if split and active[l]:
            r = b0 + l
            (ls[L_X1, l], ls[L_X2, l], ls[L_X3, l], q[l], ls[L_SWL, l], ls[L_CWL, l], ls[L_SWQ, l],
             ls[L_CWQ, l]) = split_sample(
                t, t_end, int(ls[L_N, l]), ls[L_HK, l], ls[L_X1, l], ls[L_X2, l], ls[L_X3, l], u_prev[l],
                plant_column(pp, l), disturbance_column(dp, l), faults, r, n_faults[r], events, q[l], sf, l,
                ls[L_RSL, l], ls[L_RCL, l], ls[L_RSQ, l], ls[L_RCQ, l], ls[L_SWL, l], ls[L_CWL, l], ls[L_SWQ, l],
                ls[L_CWQ, l])
        if next_ev[l] <= t_end:          # the next event after this sample
            r = b0 + l
            while q[l] < n_ev and events[r, q[l]] <= t_end:
                q[l] += 1
            next_ev[l] = events[r, q[l]] if q[l] < n_ev else np.inf


@nb.njit(cache=True, error_model="numpy")
def _advance_plant(k, t, t_end, cfg, ls, pp, dp, fts, rot, sf, has_sensor, q, next_ev, active, u_prev, events, faults,
                   n_faults, b0, any_sensor, any_actuator):
    """Step 4: the plant of every run over ``[t, t_end)`` with the command held; finer steps
    under leakage; the samples an event splits integrated run by run."""
    nl = sf.shape[0]
    n_max = plan_steps(ls, fts, dp, pp, rot, t, t_end, cfg.sample_time_s, cfg.n_substeps, rot.shape[0] // 4 - 1)
    if k % ANCHOR_EVERY == 0:
        for l in range(nl):
            ls[L_SWL, l], ls[L_CWL, l] = math.sin(dp[DP_FW, l] * t), math.cos(dp[DP_FW, l] * t)
            ls[L_SWQ, l], ls[L_CWQ, l] = math.sin(dp[DP_QW, l] * t), math.cos(dp[DP_QW, l] * t)
    due = False
    for l in range(nl):
        due = due or next_ev[l] <= t_end
        ls[L_SPLIT, l] = 0.0
    if due:     # only then: the inlined function's arrays cost reference counts (see any_leakage)
        _split_samples(t, t_end, ls, pp, dp, q, next_ev, active, u_prev, sf, events, faults, n_faults, b0)
    for s_i in range(1, n_max + 1):
        step_spans(ls, nl, s_i, t, t_end)
        if any_actuator:
            fault_values(ls, fts)
        if any_sensor:
            sensor_fault_steps(ls, sf, has_sensor, faults, n_faults, b0)
        if any_leakage(ls, dp):
            rk4_lanes(ls, pp, dp)
        else:
            rk4_lanes_dry(ls, pp, dp)


@nb.njit(cache=True, error_model="numpy")
def sensor_fault_steps(ls, sf, has_sensor, faults, n_faults, b0):
    """The sensor-fault states of every run of the block with a sensor fault that takes the
    current plant step (:func:`~ehadata.simulation.sensor_faults.sensor_fault_step`).

    A function of its own rather than a loop of :func:`_advance_plant`, so that the row views
    ``sf[l]`` and ``faults[b0 + l]``, each of which takes and drops a reference to its array,
    are made only for the runs that have a sensor fault."""
    for l in range(sf.shape[0]):
        if has_sensor[l] and ls[L_GO, l] != 0.0:
            sensor_fault_step(ls[L_TC, l], ls[L_H, l], ls[L_TM, l], sf[l], faults[b0 + l], n_faults[b0 + l])


@nb.njit(cache=True, error_model="numpy")
def _stop_diverged(batch, blk, t_end, jrec):
    """Step 5 for the runs ``blk.reason`` marks: stop them at ``t_end`` and NaN their records
    after sample ``jrec``. Returns how many stopped."""
    rec, row = batch.records, batch.inputs.row
    state, measured, command, reference, log, mag = (rec.state, rec.measured, rec.command, rec.reference, rec.log,
                                                     rec.truth_magnitude)
    status, diverged_at_s, reasons = rec.status, rec.diverged_at_s, rec.reason
    b0, active, reason = blk.b0, blk.active, blk.reason
    n_log = log.shape[2]
    stopped = 0
    for l in range(active.size):
        if reason[l] == 0:
            continue
        r = b0 + l
        active[l] = False
        stopped += 1
        status[r] = 1
        diverged_at_s[r] = t_end
        reasons[r] = reason[l]
        r = row[r]
        for jj in range(jrec + 1, state.shape[1]):
            for c in range(3):
                state[r, jj, c] = np.nan
                measured[r, jj, c] = np.nan
            command[r, jj] = np.nan
            reference[r, jj] = np.nan
            for c in range(n_log):
                log[r, jj, c] = np.nan
            for c in range(6):
                mag[r, jj, c] = np.nan
    return stopped


@nb.njit(cache=True, error_model="numpy")
def simulation_loop(kernel, lane_kernel, batch):
    """The compiled loop of :func:`simulate_batch`: the batch's runs block by block, each block
    in lock-step, sample by sample (steps 1-5 of the module docstring). Compiled for
    :data:`SIMULATE_BATCH_SIGNATURE` only (:mod:`ehadata.simulation.compiled`).

    The arrays are taken out of the structures once, before the loops: reading an array from a
    tuple costs a reference count (two calls into numba's runtime) each time, which inside the
    loop over samples would cost more than the sample's arithmetic."""
    inp, cfg, rec = batch.inputs, batch.settings, batch.records
    faults, n_faults, events, reference, params, row = (inp.faults, inp.n_faults, inp.events, inp.reference,
                                                        inp.controller_params, inp.row)
    ts, rec_every, n_samples, u_max = cfg.sample_time_s, cfg.record_every, cfg.n_samples, cfg.u_max_v
    p_limit, y_limit, use_lanes, need_truth = cfg.pressure_limit_factor, cfg.position_limit_m, cfg.use_lanes, \
        cfg.need_truth
    n_sub_max = max(cfg.n_substeps, cfg.n_leak_substeps)
    n_log = rec.log.shape[2]
    n_runs = inp.initial_state.shape[0]
    for b0 in range(0, n_runs, BLOCK):
        b1 = min(b0 + BLOCK, n_runs)
        blk, draws, three, noisy, shared_ref, any_sensor, any_actuator = _start_block(batch, b0, b1)
        ls, pp, dp, sp, fts, rot, sf, rng = blk.ls, blk.pp, blk.dp, blk.sp, blk.fts, blk.rot, blk.sf, blk.rng
        y_l, ref, ref_l, u_l, u_prev, active, reason = blk.y_l, blk.ref, blk.ref_l, blk.u_l, blk.u_prev, \
            blk.active, blk.reason
        cp_l, cs_l, log_l, buf, last_rec = blk.cp_l, blk.cs_l, blk.log_l, blk.buf, blk.last_rec
        has_sensor, q, next_ev = blk.has_sensor, blk.q, blk.next_ev
        y, xt, cs, log = blk.y, blk.xt, blk.cs, blk.log
        n_active = b1 - b0
        j0 = 0                           # the first buffered record
        for k in range(n_samples):
            if n_active == 0:
                break
            t = k * ts
            t_end = (k + 1) * ts
            jrec = k // rec_every
            _measure(ls, y_l, sf, has_sensor, faults, n_faults, b0, any_sensor)    # step 1: measurement
            if noisy:
                noise_and_quantise(y_l, rng, sp, draws, three)
            _reference(t, reference, b0, ref, ref_l, shared_ref)           # step 2: control
            if use_lanes:
                lane_kernel(t, y_l, ref_l, u_prev, cp_l, cs_l, log_l, u_l)
            else:
                _scalar_control(kernel, t, b0, ls, y_l, ref, shared_ref, u_l, u_prev, active, log_l, n_log, params,
                                y, xt, cs, log, pp, dp, faults, n_faults, t + 0.25 * ts / n_sub_max, need_truth)
            _hold(u_l, u_prev, active, ls, u_max)
            if k % rec_every == 0:
                _record(t, jrec, jrec - j0, ls, y_l, u_prev, ref_l, log_l, n_log, active, last_rec, sf, faults,
                        n_faults, b0, buf)
                if jrec - j0 == CHUNK - 1:
                    flush_records(buf, buf.shape[1], j0, b0, row, last_rec, n_faults, rec)
                    j0 += CHUNK
            _advance_plant(k, t, t_end, cfg, ls, pp, dp, fts, rot, sf, has_sensor, q, next_ev, active, u_prev, events,
                           faults, n_faults, b0, any_sensor, any_actuator)
            if divergence(ls, pp, u_prev, active, p_limit, y_limit, reason) != 0:
                n_active -= _stop_diverged(batch, blk, t_end, jrec)
        flush_records(buf, (n_samples - 1) // rec_every + 1 - j0, j0, b0, row, last_rec, n_faults, rec)


def simulate_batch(kernel, lane_kernel, batch: Batch) -> None:
    """Simulate every run of ``batch``, writing ``batch.records`` (module docstring).

    Parameters
    ----------
    kernel, lane_kernel : numba dispatchers
        The controller's scalar kernel and lane kernel, compiled for
        :data:`~ehadata.controllers.base.KERNEL_SIGNATURE` and
        :data:`~ehadata.controllers.base.LANE_KERNEL_SIGNATURE`; the one the loop does not
        call (``batch.settings.use_lanes``) may be a stub
        (:func:`ehadata.simulation.compiled.loop_kernels`).
    batch : Batch
        Of the numba type :data:`BATCH_TYPE`.
    """
    compiled(simulation_loop, SIMULATE_BATCH_SIGNATURE, only=True)(kernel, lane_kernel, batch)
