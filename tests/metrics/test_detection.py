"""Detection events and rates: hand-computed runs, diverged runs, properties."""

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ehadata.errors import ConfigError
from ehadata.metrics import alarm_sequence, detection_report

FAST = settings(max_examples=60, deadline=None)
T = 10.0 + 0.5 * np.arange(10)  # 10.0 ... 14.5 s, dt = 0.5 s
NAN = np.nan


def rows(*on_lists):
    a = np.zeros((len(on_lists), 10), dtype=np.int8)
    for i, on in enumerate(on_lists):
        a[i, list(on)] = 1
    return a


# A: false alarm at 1, on from 6 to the end.     B: on at 5, 6 only (detected, delay 0.5).
# C: healthy, two alarm episodes.                D: healthy, silent.
# E: onset between samples, alarm on since 3.    F: detected at 12.5, diverges at 13.0.
# G: diverges at 11.6 before the onset 12.0.     H: onset after the end of the record.
ALARM = rows([1, 6, 7, 8, 9], [5, 6], [2, 3, 7], [], range(3, 10), [5], [0], [])
ONSET = np.array([12.0, 12.0, NAN, NAN, 12.2, 12.0, 12.0, 20.0])
STATUS = np.array([0, 0, 0, 0, 0, 1, 1, 0], dtype=np.int8)
DIV_AT = np.array([NAN, NAN, NAN, NAN, NAN, 13.0, 11.6, NAN])


@pytest.fixture
def report():
    return detection_report(ALARM, T, ONSET, status=STATUS, diverged_at_s=DIV_AT)


def test_per_run_outcomes_from_the_first_alarm(report):
    assert report.outcome.tolist() == ["false_alarm", "detected", "false_alarm", "clean", "false_alarm",
                                       "detected", "never_reached_onset", "never_reached_onset"]
    np.testing.assert_array_equal(report.first_alarm_s,
                                  [10.5, 12.5, 11.0, NAN, 11.5, 12.5, 10.0, NAN])
    np.testing.assert_allclose(report.detection_delay_s,
                               [NAN, 0.5, NAN, NAN, NAN, 0.5, NAN, NAN])
    np.testing.assert_array_equal(report.detected, [0, 1, 0, 0, 0, 1, 0, 0])
    np.testing.assert_array_equal(report.false_alarm, [1, 0, 1, 0, 1, 0, 0, 0])
    # armed valid samples before min(tau, onset, end of the valid record), times dt
    np.testing.assert_allclose(report.exposure_s, [0.5, 2.0, 1.0, 5.0, 1.5, 2.0, 0.0, 0.0])
    # DAMADICS persistent detection: kept, and it ignores the earlier false alarms
    np.testing.assert_array_equal(report.persistent_detection_s,
                                  [13.0, NAN, NAN, NAN, 12.5, 12.5, NAN, NAN])
    np.testing.assert_allclose(report.persistent_detection_delay_s,
                               [1.0, NAN, NAN, NAN, 0.3, 0.5, NAN, NAN])
    np.testing.assert_allclose(report.false_detection_fraction,
                               [0.25, 0, 0.3, 0, 0.4, 0, 0.25, 0])
    np.testing.assert_allclose(report.true_detection_fraction,
                               [4 / 6, 2 / 6, NAN, NAN, 1.0, 0.5, NAN, NAN])
    assert report.excluded_reason.tolist() == ["", "", "", "", "", "", "never_reached_onset",
                                               "never_reached_onset"]


def test_summary_rates_over_evaluated_runs_only(report):
    assert (report.n_runs, report.n_healthy, report.n_faulty) == (8, 2, 4)
    assert (report.n_detected, report.n_false_alarm, report.n_missed) == (2, 2, 0)
    assert (report.n_diverged, report.n_never_reached_onset, report.n_excluded) == (2, 2, 2)
    assert report.outcome_counts() == {"detected": 2, "false_alarm": 3, "missed": 0, "clean": 1,
                                       "never_reached_onset": 2, "never_armed": 0}
    assert (report.detected_fraction, report.false_alarm_fraction, report.missed_fraction) == (0.5, 0.5, 0.0)
    assert report.healthy_false_alarm_rate == 0.5
    assert report.exposure_h == pytest.approx(12.0 / 3600)
    assert report.false_alarms_per_hour == pytest.approx(3 / (12.0 / 3600))
    assert report.false_positive_rate == pytest.approx(3 / 6)
    assert report.detection_accuracy == pytest.approx(3 / 6)
    assert report.delay_mean_s == report.delay_median_s == report.delay_p90_s == pytest.approx(0.5)
    assert report.mean_persistent_detection_delay_s == pytest.approx((1.0 + 0.3 + 0.5) / 3)
    assert report.sample_detection_rate == pytest.approx(12 / 19)
    assert report.sample_false_alarm_rate == pytest.approx(6 / 37)
    assert report.mean_false_detection_fraction == pytest.approx((0.25 + 0.3 + 0.4) / 6)
    assert report.mean_true_detection_fraction == pytest.approx((4 / 6 + 2 / 6 + 1 + 0.5) / 4)
    assert np.isnan(report.mean_fraction_delay_s)


# --------------------------------------------------------------- hand-made alarm sequences
def test_latched_alarm_before_the_onset_is_a_false_alarm_not_a_detection():
    latched = np.maximum.accumulate(rows([3]), axis=1)           # on from 11.5 s, onset 12.0 s
    r = detection_report(latched, T, [12.0])
    assert r.outcome[0] == "false_alarm" and not r.detected[0] and r.false_alarm[0]
    assert np.isnan(r.detection_delay_s[0]) and np.isnan(r.delay_mean_s)
    assert (r.detected_fraction, r.false_alarm_fraction, r.missed_fraction) == (0.0, 1.0, 0.0)
    assert r.persistent_detection_s[0] == 12.0                   # DAMADICS would call it detected


def test_rising_edge_exactly_at_the_onset_sample_is_detected_with_delay_zero():
    r = detection_report(rows(range(4, 10)), T, [12.0])
    assert r.outcome[0] == "detected" and r.detection_delay_s[0] == 0.0 and r.first_alarm_s[0] == 12.0
    # an onset written with rounding noise falls on the same sample
    r = detection_report(rows(range(4, 10)), T, [12.0 + 1e-12])
    assert r.outcome[0] == "detected" and r.detection_delay_s[0] == 0.0


def test_hysteresis_alarm_that_clears_and_fires_again_after_the_onset_is_a_false_alarm():
    score = np.array([[0.0, 0.0, 2.0, 2.0, 0.5, 0.0, 2.0, 2.0, 2.0, 2.0]])   # onset 12.5 s (sample 5)
    alarm = alarm_sequence(score, 1.0, dwell_s=0.0, time_s=T, hysteresis=0.4)
    assert alarm[0].tolist() == [0, 0, 1, 1, 0, 0, 1, 1, 1, 1]
    r = detection_report(alarm, T, [12.5])
    assert r.outcome[0] == "false_alarm" and r.first_alarm_s[0] == 11.0    # tau is the first edge
    assert np.isnan(r.detection_delay_s[0])


def test_run_that_diverged_after_its_detection_stays_detected():
    r = detection_report(rows([5, 6, 7]), T, [12.0], status=[1], diverged_at_s=[13.2])
    assert r.outcome[0] == "detected" and r.detection_delay_s[0] == 0.5 and r.n_excluded == 0
    # diverged before any alarm after the onset: missed on its valid record
    r = detection_report(rows([8, 9]), T, [12.0], status=[1], diverged_at_s=[13.2])
    assert r.outcome[0] == "missed"
    # diverged before its onset: never reached it, excluded whatever its alarms
    r = detection_report(rows([1]), T, [12.0], status=[1], diverged_at_s=[11.9])
    assert r.outcome[0] == "never_reached_onset" and r.n_faulty == 0 and r.exposure_s[0] == 0.0


def test_the_three_fractions_of_faulty_runs_add_up_to_one():
    alarm = rows([1], [5], [], [6], [], [2, 8])
    onset = np.array([12.0, 12.0, 12.0, 12.0, NAN, 13.0])
    r = detection_report(alarm, T, onset)
    assert r.outcome.tolist() == ["false_alarm", "detected", "missed", "detected", "clean", "false_alarm"]
    assert (r.n_detected, r.n_false_alarm, r.n_missed) == (2, 2, 1)
    assert r.detected_fraction + r.false_alarm_fraction + r.missed_fraction == pytest.approx(1.0)


def test_exposure_by_hand_on_three_runs():
    # dt = 0.5 s, armed from 11.0 s (sample 2).
    # run 0: healthy, first alarm at 13.0 s (sample 6): exposure samples 2..5 = 4 -> 2.0 s
    # run 1: faulty, onset 12.5 s (sample 5), detected at 13.5 s: samples 2..4 = 3 -> 1.5 s
    # run 2: healthy, silent, diverged at 12.2 s (valid samples 0..4): samples 2..4 -> 1.5 s
    # an alarm before arming (run 2, sample 0) does not count
    alarm = rows([6, 7, 8, 9], [7, 8], [0])
    r = detection_report(alarm, T, [NAN, 12.5, NAN], status=[0, 0, 1], diverged_at_s=[NAN, NAN, 12.2],
                         arm_s=1.0)
    assert r.outcome.tolist() == ["false_alarm", "detected", "clean"]
    np.testing.assert_allclose(r.exposure_s, [2.0, 1.5, 1.5])
    assert r.exposure_h == pytest.approx(5.0 / 3600)
    assert r.false_alarms_per_hour == pytest.approx(1 / (5.0 / 3600))
    assert r.healthy_false_alarm_rate == 0.5 and r.detection_delay_s[1] == pytest.approx(1.0)


def test_a_record_that_ends_before_arming_is_never_armed():
    r = detection_report(rows([2]), T, [NAN], status=[1], diverged_at_s=[10.8], arm_s=1.0)
    assert r.outcome[0] == "never_armed" and r.n_healthy == 0 and r.n_never_armed == 1


def test_persistence_window_instead_of_until_the_end():
    r = detection_report(ALARM[:2], T, ONSET[:2], persist_s=1.0)
    np.testing.assert_allclose(r.persistent_detection_delay_s, [1.0, 0.5])
    r = detection_report(ALARM[:2], T, ONSET[:2], persist_s=1.1)  # 3 samples
    np.testing.assert_allclose(r.persistent_detection_delay_s, [1.0, NAN])
    r = detection_report(ALARM[:2], T, ONSET[:2], persist_s=0.0)  # first alarm after onset
    np.testing.assert_allclose(r.persistent_detection_delay_s, [1.0, 0.5])
    np.testing.assert_allclose(r.detection_delay_s, [NAN, 0.5])   # the outcome does not depend on it


def test_alarm_after_divergence_is_ignored():
    alarm = rows(range(4, 10))
    r = detection_report(alarm, T, [NAN], status=[1], diverged_at_s=[12.0])
    assert r.outcome[0] == "clean" and r.exposure_s[0] == 2.0
    assert r.false_detection_fraction[0] == 0.0


def test_never_detected_run():
    r = detection_report(rows([]), T, [11.0])
    assert r.outcome[0] == "missed" and np.isnan(r.detection_delay_s[0])
    assert r.missed_fraction == 1.0 and np.isnan(r.healthy_false_alarm_rate)
    assert np.isnan(r.delay_mean_s)


def test_fraction_delay_from_a_ramp_of_true_size():
    # Ramp from the onset 11.0 (sample 2) to 4 at sample 6, then constant: half size (2)
    # at sample 4 (12.0 s); first alarm at 12.5 -> +0.5 s; at 11.5 -> -0.5 s.
    size = np.clip(np.arange(10) - 2.0, 0, 4)[None, :].repeat(2, axis=0)
    alarm = rows(range(5, 10), range(3, 10))
    r = detection_report(alarm, T, [11.0, 11.0], true_size=size, size_fraction=0.5)
    np.testing.assert_allclose(r.fraction_delay_s, [0.5, -0.5])
    np.testing.assert_allclose(r.detection_delay_s, [1.5, 0.5])
    assert r.mean_fraction_delay_s == pytest.approx(0.0)


def test_sample_rates_follow_the_active_flag():
    # Intermittent fault: active on samples 4-5 and 8-9 only.
    active = rows([4, 5, 8, 9])
    alarm = rows([5, 6, 9])
    r = detection_report(alarm, T, [12.0], active=active)
    assert r.sample_detection_rate == pytest.approx(2 / 4)
    assert r.sample_false_alarm_rate == pytest.approx(1 / 6)
    assert r.true_detection_fraction[0] == pytest.approx(3 / 6)  # onset based


def test_to_dict_is_json_serialisable(report):
    d = report.to_dict()
    assert d["n_runs"] == 8 and d["outcome"][6] == "never_reached_onset"
    json.dumps(d)


def test_inputs_are_not_mutated():
    alarm, onset = ALARM.copy(), ONSET.copy()
    detection_report(alarm, T, onset, status=STATUS, diverged_at_s=DIV_AT)
    np.testing.assert_array_equal(alarm, ALARM)
    np.testing.assert_array_equal(onset, ONSET)


@pytest.mark.parametrize("kwargs, match", [
    (dict(status=STATUS), "status and diverged_at_s must be given together"),
    (dict(status=STATUS, diverged_at_s=np.full(8, NAN)), r"^diverged_at_s\[5\] must be"),
    (dict(status=STATUS * 2, diverged_at_s=DIV_AT), "^status must be"),
    (dict(persist_s=-1.0), "^persist_s must be"),
    (dict(size_fraction=0.0), "^size_fraction must be a float in"),
    (dict(onset_s=np.zeros(3)), r"^onset_s must be an array shaped \(8,\)"),
    (dict(alarm=ALARM * 2), "^alarm must be an array of 0 and 1"),
])
def test_bad_arguments(kwargs, match):
    args = dict(alarm=ALARM, onset_s=ONSET)
    args.update(kwargs)
    with pytest.raises(ConfigError, match=match):
        detection_report(args.pop("alarm"), T, args.pop("onset_s"), **args)


@st.composite
def labelled_alarms(draw):
    n_runs = draw(st.integers(1, 6))
    n_time = draw(st.integers(2, 30))
    dt = 2.0 ** -draw(st.integers(0, 6))
    t0 = dt * draw(st.integers(-1000, 1000))
    t = t0 + dt * np.arange(n_time)
    alarm = np.array(draw(st.lists(st.lists(st.booleans(), min_size=n_time, max_size=n_time),
                                   min_size=n_runs, max_size=n_runs)), dtype=np.int8)
    # Onsets and divergences on half-steps of the grid, possibly outside the record.
    half_steps = st.integers(-2, 2 * n_time + 2).map(lambda j: t0 + j * dt / 2)
    onset = np.array([draw(st.one_of(st.just(np.nan), half_steps)) for _ in range(n_runs)])
    status = np.array([draw(st.integers(0, 1)) for _ in range(n_runs)], dtype=np.int8)
    div = np.where(status == 1, t0 + dt / 2 * np.array(
        [draw(st.integers(0, 2 * n_time)) for _ in range(n_runs)]), np.nan)
    persist = draw(st.one_of(st.none(), st.integers(0, 5).map(lambda j: j * dt)))
    size = np.array(draw(st.lists(st.lists(st.floats(-3, 3), min_size=n_time, max_size=n_time),
                                  min_size=n_runs, max_size=n_runs)))
    shift = dt * draw(st.integers(-10**4, 10**4))
    arm = dt / 2 * draw(st.integers(0, 2 * n_time + 2))
    return dict(alarm=alarm, t=t, onset=onset, status=status, div=div, persist=persist,
                size=size, arm=arm, shift=shift)


RATES = ("healthy_false_alarm_rate", "false_positive_rate", "detected_fraction", "false_alarm_fraction",
         "missed_fraction", "detection_accuracy", "mean_false_detection_fraction",
         "mean_true_detection_fraction", "sample_detection_rate", "sample_false_alarm_rate")


def run(case, shift=0.0):
    return detection_report(case["alarm"], case["t"] + shift, case["onset"] + shift,
                            status=case["status"], diverged_at_s=case["div"] + shift, arm_s=case["arm"],
                            persist_s=case["persist"], true_size=case["size"])


@FAST
@given(case=labelled_alarms())
def test_rates_in_unit_interval_and_delays_non_negative(case):
    r = run(case)
    for name in RATES:
        v = getattr(r, name)
        assert np.isnan(v) or 0.0 <= v <= 1.0, name
    d = r.detection_delay_s
    assert np.all(d[np.isfinite(d)] >= 0)
    assert np.array_equal(np.isfinite(d), r.detected)
    assert not np.any(r.detected & ~r.faulty)
    assert r.false_alarms_per_hour >= 0 or np.isnan(r.false_alarms_per_hour)
    assert r.n_healthy + r.n_faulty + r.n_excluded == r.n_runs
    assert sum(r.outcome_counts().values()) == r.n_runs
    assert r.n_detected + r.n_false_alarm + r.n_missed == r.n_faulty
    if r.n_faulty:
        assert r.detected_fraction + r.false_alarm_fraction + r.missed_fraction == pytest.approx(1.0)
    # the outcome is the first armed valid alarm against the onset, recomputed by brute force
    k0 = int(np.searchsorted(case["t"], case["t"][0] + case["arm"] - 1e-9 * (case["t"][1] - case["t"][0])))
    for i in np.flatnonzero(r.evaluated):
        valid = ~(case["t"] >= case["div"][i] - 1e-9 * (case["t"][1] - case["t"][0]))
        on = np.flatnonzero(case["alarm"][i].astype(bool) & valid & (np.arange(case["t"].size) >= k0))
        tau = case["t"][on[0]] if on.size else np.nan
        if np.isnan(tau):
            assert r.outcome[i] == ("missed" if r.faulty[i] else "clean")
        elif r.faulty[i] and tau >= case["onset"][i] - 1e-9 * (case["t"][1] - case["t"][0]):
            assert r.outcome[i] == "detected" and r.first_alarm_s[i] == tau
        else:
            assert r.outcome[i] == "false_alarm" and r.first_alarm_s[i] == tau
    assert np.all(r.exposure_s >= 0)


@FAST
@given(case=labelled_alarms())
def test_shifting_the_time_axis_changes_no_delay_and_no_rate(case):
    a, b = run(case), run(case, case["shift"])
    for name in ("detection_delay_s", "fraction_delay_s", "exposure_s", "persistent_detection_delay_s",
                 "outcome", "detected", "false_alarm"):
        x, y = getattr(a, name), getattr(b, name)
        if x.dtype.kind == "f":
            np.testing.assert_allclose(x, y, rtol=0, atol=1e-9)
        else:
            np.testing.assert_array_equal(x, y)
    for name in RATES:
        np.testing.assert_allclose(getattr(a, name), getattr(b, name))
