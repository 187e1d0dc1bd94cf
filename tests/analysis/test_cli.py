"""CLI: evaluate, roc, report on a generated file; bad input is one stderr line and exit 2."""

import csv
import json

import pytest

from ehadata.cli import main


def test_evaluate_writes_json_and_per_run_csv(small_file, tmp_path, capsys):
    js, per = tmp_path / "e.json", tmp_path / "e.csv"
    assert main(["evaluate", str(small_file), "--diagnoser", "fdtde-stored", "--far", "0.1",
                 "--json", str(js), "--per-run", str(per), "--plots", str(tmp_path / "p")]) == 0
    s = json.loads(js.read_text())
    assert s["threshold_rule"].startswith("false-alarm quantile per run at the target 0.1,")
    assert s["n_heldout_runs"] == 17 and s["target_far"] == 0.1
    assert s["n_healthy"] + s["n_faulty"] + s["n_excluded"] == s["n_heldout_runs"]
    assert sum(s["outcome_counts"].values()) == s["n_heldout_runs"]   # one reason per run
    assert s["detected"] + s["false_alarm"] + s["missed"] == pytest.approx(1.0)
    assert s["n_detected"] + s["n_false_alarm"] + s["n_missed"] == s["n_faulty"]
    rows = list(csv.DictReader(per.open()))
    assert len(rows) == 17
    for col in ("run", "fault_class", "onset_s", "outcome", "detected", "first_alarm_s", "detection_delay_s",
                "persistent_detection_s", "exposure_s", "isolated_class"):
        assert col in rows[0]
    for r in rows:       # the CSV follows the one event definition
        assert (r["detected"] == "True") == (r["outcome"] == "detected")
        if r["outcome"] == "detected":
            assert float(r["detection_delay_s"]) == pytest.approx(float(r["first_alarm_s"]) - float(r["onset_s"]),
                                                                  abs=1e-9)
        else:
            assert r["detection_delay_s"] == ""
        if r["outcome"] == "false_alarm" and r["onset_s"]:
            assert float(r["first_alarm_s"]) < float(r["onset_s"])
    assert (tmp_path / "p" / "fdtde-stored_scores.png").stat().st_size > 1000


def test_fixed_threshold_changes_the_rates(small_file, tmp_path):
    js = tmp_path / "e.json"
    assert main(["evaluate", str(small_file), "--diagnoser", "fdtde-stored", "--threshold", "1e9", "--json", str(js)]) == 0
    s = json.loads(js.read_text())
    assert s["threshold"] == 1e9 and s["missed"] == 1.0 and s["healthy_false_alarm_rate"] == 0.0
    assert s["threshold_rule"] == "fixed threshold 1e+09" and s["n_calibration_runs"] == 0


def test_roc_csv_and_plot(small_file, tmp_path, capsys):
    assert main(["roc", str(small_file), "--diagnosers", "fdtde-stored,pca", "--csv", str(tmp_path / "r.csv"),
                 "--plot", str(tmp_path / "r.png")]) == 0
    out = capsys.readouterr().out
    assert "fdtde-stored: run AUC" in out and "pca: run AUC" in out
    rows = list(csv.DictReader((tmp_path / "r.csv").open()))
    assert {r["diagnoser"] for r in rows} == {"fdtde-stored", "pca"} and {r["kind"] for r in rows} == {"run", "sample"}


@pytest.mark.parametrize("argv, match", [
    (["evaluate", "{f}", "--diagnoser", "nope"], "must be one of fdtde-stored, fdtde-replay, ekf"),
    (["evaluate", "{f}", "--diagnoser", "fdtde-stored", "--far", "1e-4"], "impossible"),
    (["evaluate", "{f}", "--diagnoser", "fdtde-stored", "--far", "2"], "in (0, 1)"),
    (["evaluate", "{missing}", "--diagnoser", "pca"], "does not exist"),
    (["roc", "{f}", "--diagnosers", "pca,bogus"], "got 'bogus'"),
    (["evaluate", "{bad}", "--diagnoser", "pca"], "not a readable HDF5"),
])
def test_bad_input_exit_2_one_line(small_file, tmp_path, capsys, argv, match):
    bad = tmp_path / "bad.h5"
    bad.write_text("not hdf5")
    argv = [a.format(f=small_file, missing=tmp_path / "none.h5", bad=bad) for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and match in err[0]


def test_report_is_one_self_contained_page(small_file, tmp_path):
    out = tmp_path / "r.html"
    assert main(["report", str(small_file), "-o", str(out), "--diagnosers", "fdtde-stored,fdtde-replay,pca,random-forest,stored"]) == 0
    text = out.read_text()
    assert text.count("data:image/png;base64,") >= 3
    assert "src='http" not in text and "<script" not in text
    for part in ("ranking by detected fraction", "Wilson", "never reached the onset", "Threshold rules",
                 "Isolation: random-forest", "Not applicable", "rule applied", "smallest certifiable FAR"):
        assert part in text


def test_evaluate_reports_size_estimation_and_fraction_delay(small_file, tmp_path, capsys):
    js, per = tmp_path / "e.json", tmp_path / "e.csv"
    assert main(["evaluate", str(small_file), "--diagnoser", "fdtde-replay", "--size-fraction", "0.9",
                 "--json", str(js), "--per-run", str(per)]) == 0
    s = json.loads(js.read_text())
    e = s["size_estimation"]["truth_leakage_coefficient"]
    assert e["n_assessed"] >= 2 and e["median_abs_final_relative_error"] >= 0
    assert s["size_fraction"] == 0.9 and s["n_fraction_delay_runs"] >= 1
    rows = list(csv.DictReader(per.open()))
    sized = [r for r in rows if r["size_quantity"]]
    assert len(sized) == e["n_assessed"] and all(r["fault_class"] == "leakage" for r in sized)
    assert any(r["fraction_delay_s"] for r in rows)
    assert "size estimate of truth_leakage_coefficient" in capsys.readouterr().out
    assert main(["evaluate", str(small_file), "--diagnoser", "pca", "--json", str(js)]) == 0
    assert json.loads(js.read_text())["size_estimation"] == {}
    assert main(["evaluate", str(small_file), "--diagnoser", "pca", "--size-fraction", "0"]) == 2
    assert "--size-fraction must be a float in (0, 1]" in capsys.readouterr().err


def test_report_has_the_size_estimation_table(small_file, tmp_path):
    out = tmp_path / "r.html"
    assert main(["report", str(small_file), "-o", str(out), "--diagnosers", "fdtde-replay,iforest"]) == 0
    text = out.read_text()
    assert "Fault-size estimation" in text and "truth_leakage_coefficient" in text
