"""Offline replays of the ch5/ch6 observers reproduce the in-loop signals and detect faults.

Every run is short (<= 3 s) and recorded at the controller rate (T_s = 1e-4 s), float64:
the replay sees the very numbers the loop saw, so the tolerance on the stored signals is
1e-9 of their range (the measured difference is exactly 0).
"""

import dataclasses

import numpy as np
import pytest

from ehadata.diagnosers import DIAGNOSERS, EsoReplay, NdoReplay, NuioReplay, Runs, make_diagnoser
from ehadata.errors import NotApplicableError
from ehadata.metrics import detection_report
from ehadata.scenario import scenario_from_dict
from ehadata.simulation import simulate

SENSORS = {"velocity_noise_m_s": 5e-4, "pressure_noise_pa": 1e3}
ONSET6 = 1.5
VEL_FAULT = {"kind": "sensor_velocity", "d_s_per_s": -5.0, "theta": {"kind": "constant", "offset": 0.5},
             "onset_s": ONSET6}                                  # steady f_s2 = 0.1 m/s
ONSET5 = 1.8
TOL = 1e-9


def _ch6(seed, faults=()):
    return scenario_from_dict({"duration_s": 2.5, "controller": "ch6-dseso", "seed": seed,
                               "sensors": SENSORS, "faults": list(faults)})


def _ch5(seed, faults=()):
    return scenario_from_dict({"duration_s": 3.0, "controller": "ch5-proposed", "seed": seed,
                               "reference": "ch5", "sensors": SENSORS, "faults": list(faults),
                               "gains": {"bias_reference_start_s": 0.5, "bias_reference_end_s": 1.0}})


@pytest.fixture(scope="module")
def ch6_runs():
    return Runs.from_result(simulate([_ch6(1), _ch6(2), _ch6(3, [VEL_FAULT])]))


@pytest.fixture(scope="module")
def ch5_runs():
    faults = [[], [], [], [], [{"kind": "loe", "nu_final": 0.4, "onset_s": ONSET5}],
              [{"kind": "valve_bias", "bias_v": 0.3, "onset_s": ONSET5}]]
    return Runs.from_result(simulate([_ch5(10 + i, f) for i, f in enumerate(faults)]))


def _close(replay, stored):
    scale = np.nanmax(np.abs(stored))
    assert scale > 0
    return np.nanmax(np.abs(replay - stored)) <= TOL * scale


def _differs(replay, stored):
    return np.nanmax(np.abs(replay - stored)) > 1e-3 * np.nanmax(np.abs(stored))


def _first_alarm_s(d, runs, i):
    alarm = d.decide(runs)
    assert alarm[i].any(), f"run {i} never alarms"
    return runs.time_s[np.argmax(alarm[i])]


def test_registered_and_not_applicable_without_signals(ch6_runs):
    for name in ("nuio-replay", "eso-replay", "ndo-replay"):
        assert name in DIAGNOSERS
        d = make_diagnoser(name)
        stripped = dataclasses.replace(ch6_runs, names=tuple(n for n in ch6_runs.names
                                                             if n != "measured_velocity_m_s"), _cache={})
        with pytest.raises(NotApplicableError, match="measured_velocity_m_s"):
            d.score(stripped)
    no_z3 = NdoReplay(ndo_error_feedback="stored")
    with pytest.raises(NotApplicableError, match="z3_m_s2"):
        no_z3.score(ch6_runs)                 # ch6 files do not log the ch5 controller error


# ------------------------------------------------------------------ NUIO bank
NUIO_STORED = ("nuio_fault_estimate_position_m", "nuio_fault_estimate_velocity_m_s",
               "nuio_fault_estimate_pressure_pa")


def test_nuio_replay_reproduces_the_in_loop_bank(ch6_runs):
    out = NuioReplay().outputs(ch6_runs)
    for c, name in enumerate(NUIO_STORED):
        assert _close(out[:, :, c], ch6_runs.signal(name)), name
    np.testing.assert_array_equal(out[:, :, 9], ch6_runs.signal("nuio_isolated_class"))
    other = NuioReplay(design="decoupled").fault_estimates(ch6_runs)
    assert any(_differs(other[:, :, c], ch6_runs.signal(n)) for c, n in enumerate(NUIO_STORED))


def test_nuio_replay_detects_and_isolates_the_velocity_sensor_fault(ch6_runs):
    d = NuioReplay().fit(ch6_runs.subset(ch6_runs.healthy))
    alarm = d.decide(ch6_runs)
    assert alarm[:2].max() == 0 and alarm[2, -1] == 1
    assert ONSET6 <= _first_alarm_s(d, ch6_runs, 2) < ONSET6 + 0.2
    cls = d.predict_class(ch6_runs)
    assert set(cls[:2].ravel()) == {"healthy"}
    assert cls[2, -1] == "sensor_velocity"
    s = d.score_channels(ch6_runs)[2]
    before = s[(ch6_runs.time_s >= 1.0) & (ch6_runs.time_s < ONSET6), 1].max()
    assert s[-1, 1] > 10 * before           # |f_hat_s2|/mu_2 rises after the onset


# ------------------------------------------------------------------ ESOs
ESO_STORED = ("eso_phi1_estimate_m_s2", "eso_phi2_estimate_pa_s")


def test_eso_replay_reproduces_the_in_loop_estimates(ch6_runs):
    e = EsoReplay().estimates(ch6_runs)
    for c, name in enumerate(ESO_STORED):
        assert _close(e[:, :, c], ch6_runs.signal(name)), name
    other = EsoReplay(bandwidth1_per_s=300.0).estimates(ch6_runs)
    assert _differs(other[:, :, 0], ch6_runs.signal(ESO_STORED[0]))


def test_eso_replay_detects_the_velocity_sensor_fault(ch6_runs):
    d = EsoReplay().fit(ch6_runs.subset(ch6_runs.healthy))
    alarm = d.decide(ch6_runs)
    assert alarm[:2].max() == 0 and alarm[2, -1] == 1
    assert ONSET6 <= _first_alarm_s(d, ch6_runs, 2) < ONSET6 + 0.2


# ------------------------------------------------------------------ NDO 2 + RLS
def test_ndo_replay_reproduces_the_in_loop_estimates(ch5_runs):
    zero = NdoReplay().estimates(ch5_runs)
    # nu_hat depends on measurements and commands only: equal with either feedback
    assert _close(zero[:, :, 2], ch5_runs.signal("loe_estimate"))
    stored = NdoReplay(ndo_error_feedback="stored").estimates(ch5_runs)
    assert _close(stored[:, :, 0], ch5_runs.signal("ndo_matched_estimate_m_s3"))
    assert _close(stored[:, :, 1], ch5_runs.signal("ndo_bias_residual_m_s3"))
    assert _close(stored[:, :, 2], ch5_runs.signal("loe_estimate"))
    # z3 = 0 is another observer (close, but not the stored one)
    assert not _close(zero[:, :, 0], ch5_runs.signal("ndo_matched_estimate_m_s3"))
    other = NdoReplay(l2_per_s=65.0, loe_window_s=0.1, ndo_error_feedback="stored").estimates(ch5_runs)
    assert _differs(other[:, :, 0], ch5_runs.signal("ndo_matched_estimate_m_s3"))
    assert _differs(other[:, :, 2], ch5_runs.signal("loe_estimate"))


def test_ndo_replay_detects_loe_and_valve_bias(ch5_runs):
    d = NdoReplay().fit(ch5_runs.subset(ch5_runs.healthy))
    alarm = d.decide(ch5_runs)
    assert alarm[:4].max() == 0 and alarm[4, -1] == 1 and alarm[5, -1] == 1
    for i in (4, 5):
        assert ONSET5 <= _first_alarm_s(d, ch5_runs, i) < ONSET5 + 0.5
    s = d.score_channels(ch5_runs)
    after = ch5_runs.time_s > ONSET5 + 0.5
    assert s[4, after, 1].max() > 10.0          # 1 - nu_hat in healthy units, LOE run
    assert s[5, after, 0].max() > 10.0          # bias residual, valve-bias run


def test_nuio_true_class_in_the_bank_vocabulary():
    pos = {"kind": "sensor_position", "d_s_per_s": -5.0, "theta": {"kind": "constant", "offset": 0.02},
           "onset_s": 0.2}
    pres = {"kind": "sensor_pressure", "d_s_per_s": -5.0, "theta": {"kind": "constant", "offset": 1e5},
            "onset_s": 0.3}
    leak = {"kind": "leakage", "ct0": 1e-9, "alpha_per_s": 10.0, "onset_s": 0.1}
    faults = [[], [pos], [VEL_FAULT | {"onset_s": 0.2}, pres], [leak], [leak, pos]]
    runs = Runs.from_result(simulate([scenario_from_dict({"duration_s": 0.4, "controller": "ch6-dseso", "seed": i,
                                                          "sensors": SENSORS, "faults": f})
                                      for i, f in enumerate(faults)]))
    d = NuioReplay()
    assert d.isolation_vocabulary() == ("healthy", "sensor_position", "sensor_velocity", "sensor_pressure",
                                        "multiple")
    assert d.true_class(runs).tolist() == ["healthy", "sensor_position", "multiple", "actuator",
                                           "sensor_position"]
    np.testing.assert_allclose(runs.onset_s, [np.nan, 0.2, 0.2, 0.1, 0.1])


# ------------------------------------------------------------------ coarse recording intervals
@pytest.fixture(scope="module")
def ch6_coarse():
    return Runs.from_result(simulate([_ch6(1), _ch6(2), _ch6(3, [VEL_FAULT])], record_interval_s=3e-3))


def test_nuio_replay_at_3_ms_sub_steps_and_decides_like_the_controller_rate_replay(ch6_runs, ch6_coarse):
    # the 3 ms record is the controller-rate record sampled every 30th step
    np.testing.assert_array_equal(ch6_coarse.signal("measured_velocity_m_s"),
                                  ch6_runs.signal("measured_velocity_m_s")[:, ::30])
    # one RK4 step per recorded interval is unstable there (h |lambda| = 5.6), and says so
    with pytest.raises(NotApplicableError, match=r"^nuio-replay: the replay went non-finite at t = \d\.\d+ s in run 0 "
                                                 r"while its inputs are finite \(recording interval 0\.003 s, 1 replay "
                                                 r"steps of 0\.003 s\)"):
        NuioReplay(max_step_s=3e-3).fault_estimates(ch6_coarse)
    coarse, fine = NuioReplay(), NuioReplay()
    f_c = coarse.fault_estimates(ch6_coarse)                  # default: 3 steps of 1 ms
    f_f = fine.fault_estimates(ch6_runs)
    assert np.all(np.isfinite(f_c))
    mu = np.array(coarse._mu)[:, None, :]
    # estimates averaged over 21 ms agree within a tenth of the thresholds mu_i (median over samples)
    from scipy.ndimage import uniform_filter1d
    mean_c = uniform_filter1d(f_c / mu, 7, axis=1)
    mean_f = uniform_filter1d(f_f / mu, 210, axis=1)[:, ::30]
    after = ch6_coarse.time_s >= 1.0
    assert np.all(np.median(np.abs(mean_c - mean_f)[:, after], axis=1) < 0.1)
    # the same decisions at the thesis's alarm level |f_hat_si| = mu_i
    outcomes = []
    for d, runs in ((coarse, ch6_coarse), (fine, ch6_runs)):
        d.set_params(threshold=1.0).fit(runs.subset(runs.healthy))
        rep = detection_report(d.decide(runs), runs.time_s, runs.onset_s, arm_s=d.arm_s)
        outcomes.append((rep.outcome.tolist(), rep.first_alarm_s[2], d.predict_class(runs)[:, -1].tolist()))
    assert outcomes[0][0] == outcomes[1][0] == ["clean", "clean", "detected"]
    assert abs(outcomes[0][1] - outcomes[1][1]) < 0.1
    assert outcomes[0][2] == outcomes[1][2] == ["healthy", "healthy", "sensor_velocity"]


@pytest.mark.parametrize("interval_s", [3e-3, 2e-2])
def test_every_replay_is_finite_at_coarse_recording_intervals(interval_s):
    runs = Runs.from_result(simulate([_ch6(5), _ch6(6, [VEL_FAULT])], record_interval_s=interval_s))
    for name in ("nuio-replay", "eso-replay", "ndo-replay", "fdtde-replay"):
        d = make_diagnoser(name)
        raw = d._raw_channels(runs) if hasattr(d, "_raw_channels") else d._score_channels(runs)
        assert np.all(np.isfinite(raw)), name
    from ehadata.diagnosers.replay import replay_steps

    assert replay_steps(runs, 1e-3, "x", [None, None]).tolist() == [round(interval_s / 1e-3)] * 2
