"""The lock-step simulator: lane kernels against scalar kernels, blocks against single runs."""

from dataclasses import dataclass, fields, replace

import numpy as np
import pytest

from ehadata.controllers.ch4 import Ch4Bctde, Ch4Pid, Ch4Proposed
from ehadata.controllers.ch6 import Ch6Dseso, Ch6Dsnuio, Ch6Proposed
from ehadata.params import PlantParameters
from ehadata.scenario import scenario_from_dict
from ehadata.simulation import BLOCK, simulate


def _scalar(cls):
    """``cls`` without its lane kernel: the simulator must fall back to the scalar kernel."""
    return dataclass(frozen=True, kw_only=True)(type(f"_Scalar{cls.__name__}", (cls,), {"lane_kernel": None}))


def _runs(controller, n, duration_s=0.6):
    """``n`` runs that differ in faults (with onsets inside samples), noise seeds and loads."""
    out = []
    for i in range(n):
        d = {"duration_s": duration_s, "controller": controller, "disturbance": "light" if i % 3 else "heavy",
             "reference": "ch4", "sensors": "realistic" if i % 2 else "ideal", "seed": 100 + i}
        if i % 4 == 1:
            d["faults"] = [{"kind": "leakage", "ct0": 2e-8 * (1 + i % 5), "alpha_per_s": 10.0 + i,
                            "onset_s": 0.1 + 0.00013 * i}]
        elif i % 4 == 2:
            d["faults"] = [{"kind": "sensor_position", "theta": {"kind": "step", "offset": 2e-3},
                            "onset_s": 0.2 + 0.00007 * i},
                           {"kind": "loe", "nu_final": 0.6, "ramp_s": 0.1, "onset_s": 0.3, "end_s": 0.45}]
        elif i % 4 == 3:
            d["faults"] = [{"kind": "valve_bias", "bias_v": 0.05, "onset_s": 0.25}]
        out.append(scenario_from_dict(d))
    return out


def _assert_runs_equal_solo(batch, scenarios, indices):
    """Runs ``indices`` of ``batch`` have the bits of the same scenarios simulated alone."""
    for i in indices:
        solo = simulate(scenarios[i])
        for name, arr in batch.signals.items():
            assert np.array_equal(arr[i], solo.signals[name][0], equal_nan=True), (i, name)


def _with(controller_obj, scenarios):
    from dataclasses import replace
    return [replace(sc, controller=controller_obj) for sc in scenarios]


@pytest.mark.parametrize("lanes, scalar", [(cls, _scalar(cls)) for cls in (Ch4Proposed, Ch4Pid, Ch4Bctde)])
def test_lane_kernel_gives_the_bits_of_the_scalar_kernel(lanes, scalar):
    base = _runs("ch4-proposed", 6)
    fast = simulate(_with(lanes(), base))
    slow = simulate(_with(scalar(), base))
    assert lanes.lane_kernel is not None and scalar.lane_kernel is None
    for name, arr in fast.signals.items():
        assert np.array_equal(arr, slow.signals[name], equal_nan=True), name
    # not vacuous: the runs differ and the fault runs move the residual
    assert not np.array_equal(fast["position_m"][0], fast["position_m"][1])


def test_batch_across_block_boundaries_equals_runs_one_by_one():
    scs = _runs("ch4-proposed", BLOCK + 5, duration_s=0.5)
    _assert_runs_equal_solo(simulate(scs), scs, (0, 1, 2, BLOCK - 1, BLOCK, BLOCK + 4))


@pytest.mark.parametrize("cls", (Ch4Proposed, Ch4Pid, Ch4Bctde))
@pytest.mark.parametrize("n", (9, 32, 70))
def test_controller_step_is_the_lane_kernel_on_one_column(cls, n):
    """Controller.step (the scalar kernel, run by run) against one lane-kernel call on a block
    of 9, 32 (the simulator's block) and 70 lanes, for each chapter-4 law."""
    ctrl = cls()
    rng = np.random.default_rng(4)
    p = ctrl.parameters(PlantParameters(), 2e-4)
    params = np.tile(p, (n, 1))
    state = np.tile(ctrl.initial_state(np.array([0.0, 0.0, 1e5]), np.zeros(4), p), (n, 1))
    state[:, 6] = 5.0                                   # past the first sample: the TDE is on
    state[:, :3] = rng.normal(size=(n, 3)) * [1e-3, 1e-2, 1.0]
    y = rng.normal(size=(n, 3)) * [1e-3, 1e-2, 1e5]
    ref = rng.normal(size=(n, 4)) * 1e-2
    u_prev = rng.normal(size=n)
    u, log, new_state = ctrl.step(1.5, y, ref, np.zeros((n, 4)), u_prev, params, state)
    s_cols = np.ascontiguousarray(state.T)
    log_cols = np.zeros((log.shape[1], n))
    u_cols = np.zeros(n)
    type(ctrl).lane_kernel(1.5, np.ascontiguousarray(y.T), np.ascontiguousarray(ref.T), u_prev,
                           np.ascontiguousarray(params.T), s_cols, log_cols, u_cols)
    assert np.array_equal(u, u_cols)
    assert np.array_equal(new_state, s_cols.T)
    assert np.array_equal(log, log_cols.T)
    assert np.all(np.isfinite(u)) and np.unique(u).size == n
    assert not np.array_equal(new_state, state)


def _ch6_runs(n, duration_s=0.6):
    """``n`` chapter-6 runs: sensor faults inside samples, noise, and the bank's options varied."""
    variants = ({}, {"state_source": "nuio", "valve_gain_pressure": "nuio", "latch_reconfiguration": False},
                {"nuio_design": "mixed", "valve_gain_pressure": "zero", "nuio_substeps": 2,
                 "compensate_position_inputs": True, "compensate_velocity_inputs": True,
                 "reconfigure_requires_healthy_velocity": True})
    out = []
    for i in range(n):
        d = {"duration_s": duration_s, "controller": "ch6-proposed", "disturbance": "ch6" if i % 2 else "ideal",
             "reference": "ch6-case1", "sensors": "realistic" if i % 2 else "ideal", "seed": 200 + i,
             "gains": {"position_threshold_m": 1e-3, "velocity_threshold_m_s": 5e-3, "pressure_threshold_pa": 3e4,
                       "alarm_dwell_s": 0.005, **variants[i % 3]},
             "faults": [{"kind": f"sensor_{s}", "onset_s": 0.2 + 0.00003 * i, "d_s_per_s": -1.0,
                         "theta": {"kind": "constant", "offset": v}}
                        for s, v in (("position", 0.3), ("velocity", -1.0), ("pressure", 5e6))[:1 + i % 3]]}
        out.append(scenario_from_dict(d))
    return out


def _as(cls, controller):
    """``controller``'s gains in the controller class ``cls``."""
    return cls(**{f.name: getattr(controller, f.name) for f in fields(controller) if f.init})


@pytest.mark.parametrize("lanes, scalar", [(cls, _scalar(cls)) for cls in (Ch6Proposed, Ch6Dsnuio, Ch6Dseso)])
def test_ch6_lane_kernel_gives_the_bits_of_the_scalar_kernel(lanes, scalar):
    base = _ch6_runs(6)
    fast = simulate([replace(sc, controller=_as(lanes, sc.controller)) for sc in base])
    slow = simulate([replace(sc, controller=_as(scalar, sc.controller)) for sc in base])
    assert lanes.lane_kernel is not None and scalar.lane_kernel is None
    for name, arr in fast.signals.items():
        assert np.array_equal(arr, slow.signals[name], equal_nan=True), name
    # not vacuous: the runs differ and the bank alarms
    assert not np.array_equal(fast["position_m"][0], fast["position_m"][1])
    assert np.any(fast["nuio_alarm_position"] != 0.0)


def test_block_with_different_references_equals_runs_one_by_one():
    """A block whose runs do not share the reference takes the per-run reference path."""
    refs = ["ch4", {"kind": "sine", "amplitude_m": 0.005, "frequency_hz": 1.0}, "ch4"]
    scs = [scenario_from_dict({"duration_s": 0.4, "controller": "ch4-proposed", "disturbance": "light",
                               "sensors": "realistic", "seed": i, "reference": ref}) for i, ref in enumerate(refs)]
    batch = simulate(scs)
    _assert_runs_equal_solo(batch, scs, range(len(scs)))
    assert not np.array_equal(batch["reference_position_m"][0], batch["reference_position_m"][1])
