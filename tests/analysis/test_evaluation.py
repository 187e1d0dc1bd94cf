"""The evaluation a reviewer reads: summary keys, default threshold rule, --param, earliest onsets,
refusals and progress of the CLI, per-sample ROC against the decision rule, isolation accuracy."""

import json

import numpy as np
import pytest
from sklearn.metrics import roc_auc_score

from ehadata.analysis.evaluation import evaluate, open_runs
from ehadata.cli import main
from ehadata.diagnosers import Runs, make_diagnoser
from ehadata.metrics import alarm_level

SIX_CALIBRATION = """
[campaign]
name = "six-calibration"
root_seed = 11
runs = 16
record_interval_s = 3e-3
dtype = "float64"
splits = { train = 0.5, test = 0.5 }

[base]
duration_s = 2.0
controller = "ch4-proposed"
sensors = { velocity_noise_m_s = 5e-4, pressure_noise_pa = 1e3 }

[classes.healthy]
weight = 3
[classes.leakage]
weight = 1
[[classes.leakage.faults]]
kind = "leakage"
ct0 = 3e-8
alpha_per_s = 100.0
onset_s = 1.5
"""

# a leakage listed first at 11.9 s and a valve bias listed second at 5.3 s: the onset is 5.3 s
MULTI_FAULT = """
[campaign]
name = "bias-then-leak"
root_seed = 3
runs = 2
record_interval_s = 1e-2
dtype = "float64"

[base]
duration_s = 12.5
controller = "ch4-proposed"

[classes.bias_then_leak]
[[classes.bias_then_leak.faults]]
kind = "leakage"
ct0 = 2e-8
alpha_per_s = 10.0
onset_s = 11.9
[[classes.bias_then_leak.faults]]
kind = "valve_bias"
bias_v = 0.2
onset_s = 5.3
"""

SUMMARY_KEYS = (
    "detected", "false_alarm", "missed", "detected_ci", "false_alarm_ci", "missed_ci", "n_detected",
    "n_false_alarm", "n_missed", "delay_median_s", "delay_p90_s", "delay_mean_s", "healthy_false_alarm_rate",
    "healthy_false_alarm_rate_ci", "false_alarms_per_hour", "exposure_h", "run_auc", "sample_auc", "threshold",
    "threshold_rule", "n_calibration_runs", "smallest_certifiable_far", "score_kind", "outcome_counts",
    "n_heldout_runs", "provenance")
ISOLATION_KEYS = ("isolation_accuracy", "isolation_accuracy_given_detected", "confusion", "isolation_vocabulary")


def _generate(tmp_path_factory, text, name):
    from ehadata.campaign import campaign_from_text
    from ehadata.dataset import generate

    out = tmp_path_factory.mktemp(name) / f"{name}.h5"
    generate(campaign_from_text(text, source="tests"), out, workers=1, stream=open("/dev/null", "w"))
    return out


@pytest.fixture(scope="module")
def six_file(tmp_path_factory):
    return _generate(tmp_path_factory, SIX_CALIBRATION, "six")


@pytest.fixture(scope="module")
def multi_file(tmp_path_factory):
    return _generate(tmp_path_factory, MULTI_FAULT, "multi")


def test_evaluate_without_far_on_six_calibration_runs_applies_and_names_the_certifiable_target(six_file, tmp_path,
                                                                                               capsys):
    js = tmp_path / "e.json"
    assert main(["evaluate", str(six_file), "--diagnoser", "fdtde-stored", "--json", str(js)]) == 0
    s = json.loads(js.read_text())
    assert s["n_calibration_runs"] == 6
    assert s["target_far"] == pytest.approx(1 / 7) and s["smallest_certifiable_far"] == pytest.approx(1 / 7)
    assert s["threshold_rule"] == ("default: false-alarm quantile per run at the smallest certifiable target "
                                   "1/(n+1) = 0.143 (the default 0.01 needs at least 99), 6 calibration runs, "
                                   "dwell 0.02 s = the largest calibration peak")
    assert "smallest certifiable target 1/(n+1) = 0.143" in capsys.readouterr().out
    ds, runs = open_runs(six_file)
    try:
        cal = runs.select(split="train", healthy=True, ok=True)
        d = make_diagnoser("fdtde-stored")
        level = alarm_level(d.score(cal), dwell_s=d.dwell_s, time_s=cal.time_s)
        assert s["threshold"] == level[:, cal.time_s >= 1.0 - 1e-9].max()   # the value the rule names
    finally:
        ds.close()
    # the same target typed by hand is refused with the flag's message, as is anything below it
    assert main(["evaluate", str(six_file), "--diagnoser", "fdtde-stored", "--far", "0.01"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["ehadata evaluate: error: a target false-alarm rate of 0.01 per run (--far) is impossible with "
                   "6 healthy calibration runs: the lowest they can certify is 1/(n+1) = 0.143"]


def test_nuio_replay_on_a_ch4_campaign_recorded_at_3_ms_is_finite(six_file, tmp_path):
    js = tmp_path / "n.json"
    assert main(["evaluate", str(six_file), "--diagnoser", "nuio-replay", "--json", str(js)]) == 0
    s = json.loads(js.read_text())
    assert s["threshold"] is not None and s["n_calibration_runs"] == 6 and s["run_auc"] is not None
    ds, runs = open_runs(six_file)
    try:
        assert runs.dt_s == pytest.approx(3e-3)
        scores = make_diagnoser("nuio-replay").score_channels(runs)
        assert np.all(np.isfinite(scores[:, runs.time_s >= 1.0]))
    finally:
        ds.close()


def test_summary_has_the_benchmark_keys_and_they_add_up(small_file):
    ds, runs = open_runs(small_file)
    try:
        s = evaluate(runs, "fdtde-stored").summary()
        for k in SUMMARY_KEYS:
            assert k in s, k
        assert s["detected"] + s["false_alarm"] + s["missed"] == pytest.approx(1.0)
        assert s["n_detected"] == round(s["detected"] * s["n_faulty"])
        assert sum(s["outcome_counts"].values()) == s["n_heldout_runs"]
        lo, hi = s["detected_ci"]
        assert lo <= s["detected"] <= hi
        assert s["score_kind"] == "residual" and s["smallest_certifiable_far"] == pytest.approx(
            1 / (s["n_calibration_runs"] + 1))
        p = s["provenance"]
        assert p["campaign_name"] == "test-small" and p["root_seed"] == 7 and len(p["campaign_sha256"]) == 64
        assert p["ehadata_version"]
        rf = evaluate(runs, make_diagnoser("random-forest", n_estimators=20)).summary()
        for k in ISOLATION_KEYS:
            assert k in rf, k
        assert rf["score_kind"] == "probability"
    finally:
        ds.close()


def test_isolation_accuracy_counts_missed_runs_as_wrong(small_file):
    ds, runs = open_runs(small_file)
    try:
        ev = evaluate(runs, make_diagnoser("random-forest", n_estimators=20))
        r = ev.report
        faulty = r.evaluated & r.faulty
        right = (ev.isolated_class == ev.true_class) & (r.outcome != "missed")
        iso = ev.isolation_summary()
        assert iso["isolation_accuracy"] == pytest.approx(right[faulty].mean())
        if r.detected.any():
            assert iso["isolation_accuracy_given_detected"] == pytest.approx(right[r.detected].mean())
        assert np.all(ev.isolated_class[r.outcome == "missed"] == "healthy")
        cm = ev.confusion
        assert cm.labels[:len(iso["isolation_vocabulary"])] == tuple(iso["isolation_vocabulary"])
        assert cm.matrix.sum() == r.evaluated.sum()
    finally:
        ds.close()


def test_sample_roc_point_is_the_decision_rule_at_that_threshold(small_file):
    ds, runs = open_runs(small_file)
    try:
        d = make_diagnoser("fdtde-stored", latch=False, hysteresis=0.0)
        ev = evaluate(runs, d)
        h, c = ev.heldout, ev.sample_roc
        level = alarm_level(ev.scores, dwell_s=d.dwell_s, time_s=h.time_s)
        armed = (h.time_s >= h.time_s[0] + d.arm_s - 1e-9)[None, :] & h.ok[:, None]
        positive = (h.time_s[None, :] >= h.onset_s[:, None] - 1e-9) & armed
        finite = level[armed]
        lv = np.where(np.isinf(level), finite[np.isfinite(finite)].min() - 1.0, level)
        assert c.auc == pytest.approx(roc_auc_score(positive[armed], lv[armed]), abs=1e-12)
        j = int(np.argmin(np.abs(c.fpr - 0.05)))
        alarm = d.decide(ev.scores, h.time_s, threshold=float(np.nextafter(c.thresholds[j], -np.inf))).astype(bool)
        assert alarm[positive].mean() == pytest.approx(c.tpr[j], abs=1e-12)
        assert alarm[armed & ~positive].mean() == pytest.approx(c.fpr[j], abs=1e-12)
    finally:
        ds.close()


def test_param_sets_a_hyperparameter_and_unknown_names_are_refused(small_file, tmp_path, capsys):
    js = tmp_path / "e.json"
    assert main(["evaluate", str(small_file), "--diagnoser", "pca", "--param", "window_s=0.1",
                 "--param", "latch=false", "--json", str(js)]) == 0
    s = json.loads(js.read_text())
    assert s["params"]["window_s"] == 0.1 and s["params"]["latch"] is False
    assert main(["evaluate", str(small_file), "--diagnoser", "stored", "--param", "signal=tde_residual_m_s3",
                 "--json", str(js)]) == 0
    stored = json.loads(js.read_text())
    assert stored["params"]["signal"] == "tde_residual_m_s3"
    capsys.readouterr()
    assert main(["evaluate", str(small_file), "--diagnoser", "pca", "--param", "colour=red"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--param colour: not a parameter of pca; allowed: " in err[0] and "window_s" in err[0]
    assert main(["evaluate", str(small_file), "--diagnoser", "pca", "--param", "window_s=wide"]) == 2
    assert "pca.window_s must be a float; got 'wide'" in capsys.readouterr().err
    assert main(["roc", str(small_file), "--diagnosers", "fdtde-stored,stored", "--param",
                 "stored:signal=tde_residual_m_s3", "--param", "dwell_s=0.03"]) == 0
    assert "stored: run AUC" in capsys.readouterr().out


def test_progress_goes_to_stderr_per_diagnoser_and_stage(small_file, tmp_path, capsys):
    assert main(["evaluate", str(small_file), "--diagnoser", "fdtde-stored"]) == 0
    err = capsys.readouterr().err
    for stage in ("fdtde-stored: fitting on 19 training runs", "fdtde-stored: scoring 17 held-out runs",
                  "fdtde-stored: outcomes, ROC and isolation"):
        assert stage in err
    assert main(["roc", str(small_file), "--diagnosers", "fdtde-stored,pca"]) == 0
    err = capsys.readouterr().err
    assert "ehadata roc" in err and "pca: fitting" in err
    assert main(["report", str(small_file), "-o", str(tmp_path / "r.html"), "--diagnosers", "fdtde-stored"]) == 0
    err = capsys.readouterr().err
    assert "fdtde-stored: threshold rules" in err and "plots" in err


def test_report_without_held_out_runs_refuses_like_evaluate(multi_file, tmp_path, capsys):
    out = tmp_path / "r.html"
    assert main(["evaluate", str(multi_file), "--diagnoser", "fdtde-stored"]) == 2
    evaluate_err = capsys.readouterr().err.strip().splitlines()
    assert main(["report", str(multi_file), "-o", str(out)]) == 2
    report_err = capsys.readouterr().err.strip().splitlines()
    assert len(evaluate_err) == len(report_err) == 1 and not out.exists()
    assert evaluate_err[0].split(": error: ")[1] == report_err[0].split(": error: ")[1] == (
        "no held-out run (splits validation, test) to evaluate on")


def test_earliest_onset_in_the_file_and_in_memory(multi_file):
    ds, runs = open_runs(multi_file)
    try:
        assert ds.attrs["schema_version"] == 2
        np.testing.assert_array_equal(ds.labels["onset_s"], [5.3, 5.3])
        np.testing.assert_array_equal(ds.labels["magnitude"], [0.2, 0.2])        # the bias, at onset_s
        assert np.all(np.isnan(ds.labels["alpha_per_s"])) and np.all(np.isnan(ds.labels["end_s"]))
        np.testing.assert_array_equal(ds.labels["fault_onset_s"], [[11.9, 5.3], [11.9, 5.3]])   # kept per fault
        np.testing.assert_array_equal(runs.onset_s, [5.3, 5.3])
        assert runs.labels["fault_kinds"].tolist() == ["leakage+valve_bias"] * 2
        from ehadata.simulation import simulate

        mem = Runs.from_result(simulate([ds.scenario(0), ds.scenario(1)], record_interval_s=1e-2))
        np.testing.assert_array_equal(mem.onset_s, [5.3, 5.3])
        for k in ("magnitude", "alpha_per_s", "fault_kinds"):
            np.testing.assert_array_equal(mem.labels[k], runs.labels[k])
        # an alarm after the bias and before the leak is a detection, not a false alarm
        from ehadata.metrics import detection_report

        alarm = (runs.time_s >= 6.0)[None, :].repeat(2, axis=0).astype(np.int8)
        assert detection_report(alarm, runs.time_s, runs.onset_s).outcome.tolist() == ["detected"] * 2
    finally:
        ds.close()


def test_report_ties_share_a_rank_and_show_provenance(small_file, tmp_path):
    out = tmp_path / "r.html"
    # 'stored' on the TDE residual is the very same score as 'fdtde-stored': identical results
    assert main(["report", str(small_file), "-o", str(out), "--diagnosers", "fdtde-stored,stored,pca",
                 "--param", "stored:signal=tde_residual_m_s3"]) == 0
    text = out.read_text()
    import ehadata

    for part in (f"ehadata = {ehadata.__version__}", "campaign = test-small", "root seed = 7", "campaign sha256 = "):
        assert part in text
    for c in ("leakage", "sensor_position"):
        section = text.split(f"<h3>{c} (")[1].split("</table>")[0]
        ranks = {name: rank for name, rank in
                 __import__("re").findall(r"<td class='l'>([\w-]+)</td><td>(\d+)</td>", section)}
        assert ranks["fdtde-stored"] == ranks["stored"]


def test_threshold_study_skips_residual_rules_on_a_probability_with_the_reason(small_file):
    from ehadata.analysis import threshold_study

    ds, runs = open_runs(small_file)
    try:
        rows = {r["rule"]: r for r in threshold_study(evaluate(runs, make_diagnoser("random-forest", n_estimators=20)))}
        for rule in ("thesis margin 1.5 x max", "k-sigma k=3"):
            assert rows[rule]["skipped"].startswith(("ThesisMargin assumes an unbounded residual; the score of "
                                                     "'random-forest' is a probability in [0, 1]",
                                                     "KSigma assumes an unbounded residual"))
            assert "threshold" not in rows[rule]
        quantile = [r for name, r in rows.items() if name.startswith("quantile")][0]
        assert quantile["detected"] + quantile["false_alarm"] + quantile["missed"] == pytest.approx(1.0)
        fdtde = {r["rule"]: r for r in threshold_study(evaluate(runs, "fdtde-stored"), far=0.01)}
        assert fdtde["quantile FAR 0.01/run"]["skipped"].startswith("a target false-alarm rate of 0.01 per run")
        assert "threshold" in fdtde["thesis margin 1.5 x max"]
    finally:
        ds.close()
