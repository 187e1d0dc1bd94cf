"""``ehadata benchmark`` on a tiny suite: every cell, the numbers of ``evaluate``, workers, resume."""

import json
import math
import shutil
from pathlib import Path

import pytest

from ehadata.analysis.benchmark import SuiteEntry, scaled_campaign
from ehadata.cli import main
from ehadata.errors import ConfigError

#: A chapter-4 and a chapter-6 campaign of 3 s runs (onsets in [1.5, 2] s).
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
faults = [{ kind = "leakage", ct0 = 3e-8, alpha_per_s = 1000.0, onset_s = { dist = "uniform", low = 1.5, high = 2.0 } }]
[classes.sensor_position]
weight = 1
faults = [{ kind = "sensor_position", theta = { kind = "step", offset = 10e-3 }, onset_s = { dist = "uniform", low = 1.5, high = 2.0 } }]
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
nuio_design = "mixed"
valve_gain_pressure = "zero"
position_threshold_m = 0.00012808227539103
velocity_threshold_m_s = 0.020234690230542324
pressure_threshold_pa = 106551.31135609112
isolation_threshold_position = 1e-06
isolation_threshold_velocity = 1.9002722519955237
isolation_threshold_pressure = 0.01710797471282731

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
    rows = [r for r in md.splitlines() if r.startswith("| t")]
    assert len(rows) == 2 * 4
    assert any(r.startswith("| t4 | ndo-stored |") and "not applicable: diagnoser 'ndo-stored' needs" in r
               for r in rows)
    html = (serial / "benchmark.html").read_text()
    assert html.count("<h2>") == 2 and "data:image/png;base64," in html and "true \\ isolated" in html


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
