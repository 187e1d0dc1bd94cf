"""``ehadata benchmark`` on a tiny suite: every cell, the numbers of ``evaluate``, workers, resume."""

import json
import math
import shutil
from pathlib import Path

import pytest

from ehadata.analysis.benchmark import SuiteEntry, scaled_campaign
from ehadata.cli import main
from ehadata.errors import ConfigError
from tests.diagnosers.data import CH6_WORKING_GAINS

#: A chapter-4 campaign of 3 s runs (onsets in [1.5, 2] s) with swept leakage C_t0 and alpha
#: and swept position-sensor biases, and a chapter-6 campaign with fixed sensor-fault sizes.
CH4 = """# tiny chapter-4 campaign
[campaign]
name = "t4"
root_seed = 41
runs = 40
runs_per_task = 8
record_interval_s = 1e-3
splits = { train = 0.5, validation = 0.25, test = 0.25 }

[base]
duration_s = 3.0
controller = "ch4-proposed"
sensors = "realistic"
disturbance = "light"

[classes.healthy]
weight = 2
[classes.leakage]
weight = 1
faults = [{ kind = "leakage", ct0 = { dist = "log-uniform", low = 1e-9, high = 5e-8 }, alpha_per_s = { dist = "log-uniform", low = 1.0, high = 1000.0 }, onset_s = { dist = "uniform", low = 1.5, high = 2.0 } }]
[classes.sensor_position]
weight = 1
faults = [{ kind = "sensor_position", theta = { kind = "step", offset = { dist = "uniform", low = 5e-3, high = 15e-3 } }, onset_s = { dist = "uniform", low = 1.5, high = 2.0 } }]
"""

CH6 = """# tiny chapter-6 campaign
[campaign]
name = "t6"
root_seed = 61
runs = 40
runs_per_task = 8
record_interval_s = 1e-3
splits = { train = 0.5, validation = 0.25, test = 0.25 }

[base]
duration_s = 3.0
controller = "ch6-proposed"
sensors = "realistic"
disturbance = "ch6"
[base.gains]
""" + CH6_WORKING_GAINS + """

[classes.healthy]
weight = 2
[classes.sensor_position]
weight = 1
faults = [{ kind = "sensor_position", onset_s = { dist = "uniform", low = 1.5, high = 2.0 }, d_s_per_s = -5.0, theta = { kind = "constant", offset = 50e-3 } }]
[classes.sensor_pressure]
weight = 1
faults = [{ kind = "sensor_pressure", onset_s = { dist = "uniform", low = 1.5, high = 2.0 }, d_s_per_s = -5.0, theta = { kind = "constant", offset = 15e5 } }]
"""

DIAGNOSERS = "fdtde-stored,ndo-stored,nuio-stored,random-forest"
PER_CLASS = 4


@pytest.fixture(scope="module")
def suite(tmp_path_factory):
    d = tmp_path_factory.mktemp("suite")
    (d / "t4.toml").write_text(CH4)
    (d / "t6.toml").write_text(CH6)
    (d / "suite.toml").write_text('[suite]\nname = "tiny"\n\n[[campaigns]]\nfile = "t4.toml"\nruns = 12\n\n'
                                  '[[campaigns]]\nfile = "t6.toml"\n')
    return d / "suite.toml"


def _bench(suite, out, *extra):
    return main(["benchmark", str(suite), "-o", str(out), "--runs-per-class", str(PER_CLASS),
                 "--diagnosers", DIAGNOSERS, *extra])


@pytest.fixture(scope="module")
def serial(suite, tmp_path_factory):
    out = tmp_path_factory.mktemp("serial")
    assert _bench(suite, out, "--workers", "1") == 0
    return out


def _files(out: Path) -> dict:
    return {n: (out / n).read_bytes() for n in ("benchmark.json", "benchmark.md", "benchmark.html")}


def test_every_cell_is_in_the_table_with_its_reason(serial):
    doc = json.loads((serial / "benchmark.json").read_text())
    assert list(doc["campaigns"]) == ["t4", "t6"]
    for name, camp in doc["campaigns"].items():
        assert camp["n_runs"] == 3 * PER_CLASS and set(camp["classes"].values()) == {PER_CLASS}
        assert list(camp["diagnosers"]) == DIAGNOSERS.split(",")
    t4, t6 = (doc["campaigns"][n]["diagnosers"] for n in ("t4", "t6"))
    assert t4["fdtde-stored"]["status"] == "ok" and t6["nuio-stored"]["status"] == "ok"
    for cell in (t4["ndo-stored"], t4["nuio-stored"], t6["ndo-stored"], t6["fdtde-stored"]):
        assert cell["status"] == "not_applicable" and "do not store" in cell["reason"]
    for c in (t4["fdtde-stored"], t6["nuio-stored"]):
        assert math.isclose(c["detected"] + c["false_alarm"] + c["missed"], 1.0)
    assert "isolation_accuracy" in t6["nuio-stored"] and "isolation_accuracy" not in t4["fdtde-stored"]
    md = (serial / "benchmark.md").read_text()
    assert md.count("\n## t") == 2 and md.count("| diagnoser | rank | det. | FA | miss. |") == 2
    rows = [r for r in md.splitlines() if r.startswith("| ") and not r.startswith("| diagnoser")]
    assert len(rows) == 2 * 4 and all(r.count(" | ") == len(rows[0].split(" | ")) - 1 for r in rows)
    assert any(r.startswith("| ndo-stored |") and "not applicable: diagnoser 'ndo-stored' needs" in r
               for r in rows)
    fd = next(r for r in rows if r.startswith("| fdtde-stored |")).split(" | ")
    c = t4["fdtde-stored"]
    assert fd[2].startswith(f"{c['detected']:.2f} [") and fd[3].startswith(f"{c['false_alarm']:.2f} [")
    assert fd[4].startswith(f"{c['missed']:.2f} [") and fd[10] == f"{c['run_auc']:.3f}"
    assert fd[8] == ("–" if c["delay_p90_s"] is None else f"{c['delay_p90_s']:.3g}")
    html = (serial / "benchmark.html").read_text()
    assert html.count("<h2>") == 2 and "data:image/png;base64," in html and "true \\ isolated" in html


def test_detection_curves_of_the_swept_campaign_are_drawn(serial):
    doc = json.loads((serial / "benchmark.json").read_text())
    t4, t6 = doc["campaigns"]["t4"], doc["campaigns"]["t6"]
    runs = t4["heldout_faulty_runs"]
    n = len(runs["run"])
    assert n > 0 and set(runs["fault_class"]) == {"leakage", "sensor_position"}
    assert all(len(v) == n for k, v in runs.items() if k != "units")
    assert runs["units"] == {"leakage": "m^3/(s Pa^0.5)", "sensor_position": "m"}
    for d, cell in t4["diagnosers"].items():
        if cell["status"] == "ok":
            assert len(cell["runs"]["outcome"]) == n and len(cell["runs"]["delay_s"]) == n
            detected = sum(o == "detected" for o in cell["runs"]["outcome"])
            assert detected == cell["n_detected"]
    curves = {(c["fault_class"], c["variable"]): c for c in t4["detection_curves"]}
    assert set(curves) == {("leakage", "magnitude"), ("leakage", "alpha_per_s"), ("sensor_position", "magnitude")}
    leak = curves[("leakage", "magnitude")]
    assert leak["unit"] == "m^3/(s Pa^0.5)" and sum(leak["n_runs"]) == runs["fault_class"].count("leakage")
    fd = leak["diagnosers"]["fdtde-stored"]
    rows = [i for i, c in enumerate(runs["fault_class"]) if c == "leakage"]
    outcome = t4["diagnosers"]["fdtde-stored"]["runs"]["outcome"]
    assert sum(fd["n_detected"]) == sum(outcome[i] == "detected" for i in rows)
    # the chapter-6 sensor-fault sizes are fixed: not drawn, and said so
    assert t6["detection_curves"] == [] and len(t6["detection_curves_not_drawn"]) == 2
    html = (serial / "benchmark.html").read_text()
    t4_html = html[html.index("<h2>t4</h2>"):html.index("<h2>t6</h2>")]
    assert t4_html.count("<img alt='t4 / ") == 3 and "detected fraction against alpha" in t4_html
    assert "Not drawn: sensor_position: a single magnitude" in html[html.index("<h2>t6</h2>"):]


def test_numbers_equal_ehadata_evaluate(serial, tmp_path):
    doc = json.loads((serial / "benchmark.json").read_text())
    for camp, diag in (("t4", "fdtde-stored"), ("t6", "nuio-stored"), ("t6", "random-forest")):
        assert main(["evaluate", str(serial / "datasets" / f"{camp}.h5"), "--diagnoser", diag,
                     "--json", str(tmp_path / "e.json")]) == 0
        direct = json.loads((tmp_path / "e.json").read_text())
        direct.pop("provenance")
        cell = doc["campaigns"][camp]["diagnosers"][diag]
        assert {k: cell[k] for k in direct} == direct


def test_workers_and_resume_give_the_same_files(suite, serial, tmp_path):
    two = tmp_path / "two"
    assert _bench(suite, two, "--workers", "2") == 0
    assert _files(two) == _files(serial)
    # an interrupted benchmark: one evaluation and the outputs lost
    (two / "cells" / "t6" / "random-forest.json").unlink()
    for n in ("benchmark.json", "benchmark.md", "benchmark.html"):
        (two / n).unlink()
    dataset_mtime = (two / "datasets" / "t4.h5").stat().st_mtime_ns
    assert _bench(suite, two, "--workers", "1") == 2          # refused without --resume
    assert _bench(suite, two, "--workers", "1", "--resume") == 0
    assert _files(two) == _files(serial)
    assert (two / "datasets" / "t4.h5").stat().st_mtime_ns == dataset_mtime
    shutil.rmtree(two)


@pytest.mark.parametrize("value", ["0", "1", "1001"])
def test_bad_runs_per_class_is_refused_in_one_line(suite, tmp_path, capsys, value):
    assert main(["benchmark", str(suite), "-o", str(tmp_path / "x"), "--runs-per-class", value]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--runs-per-class" in err[0] and "[2, 1000]" in err[0] and value in err[0]
    assert not (tmp_path / "x").exists()


def test_suite_size_replaces_the_campaign_runs_and_is_stored(suite):
    c = scaled_campaign(SuiteEntry(file=suite.parent / "t4.toml", runs=12))
    assert c.n_runs == 12 and [k.runs for k in c.classes] == [6, 3, 3]
    assert "runs = 12" in c.text
    c = scaled_campaign(SuiteEntry(file=suite.parent / "t4.toml", runs=12), runs_per_class=5)
    assert [k.runs for k in c.classes] == [5, 5, 5] and "runs = 40" not in c.text
    with pytest.raises(ConfigError, match="runs-per-class"):
        scaled_campaign(SuiteEntry(file=suite.parent / "t4.toml", runs=12), runs_per_class=True)


def test_unknown_diagnoser_is_refused_before_any_work(suite, tmp_path, capsys):
    assert main(["benchmark", str(suite), "-o", str(tmp_path / "x"), "--diagnosers", "fdtde-stored,kalman"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--diagnosers must be names from" in err[0] and "'kalman'" in err[0]
    assert not (tmp_path / "x").exists()


def test_the_help_states_the_range_the_benchmark_checks():
    from ehadata.analysis.benchmark import RUNS_PER_CLASS_RANGE
    from ehadata.commands import benchmark as command

    assert command.RUNS_PER_CLASS_RANGE == RUNS_PER_CLASS_RANGE
