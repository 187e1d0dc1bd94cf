"""Campaign files: parsing, validation before any simulation, seeds and splits."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ehadata.campaign import load_campaign, plan_runs, run_seed_sequence
from ehadata.campaign.plan import PURPOSE_NOISE, noise_seed
from ehadata.dataset import generate
from ehadata.errors import ConfigError

from .conftest import N_RUNS, TINY, make_campaign

GENERATORS_DIR = Path(__file__).parents[2] / "generators"
#: The shipped campaigns (suite.toml lists campaigns; it is not one).
GENERATORS = sorted(p for p in GENERATORS_DIR.glob("*.toml") if p.name != "suite.toml")


def test_shipped_campaigns_plan():
    names = {p.stem for p in GENERATORS}
    assert {"leakage", "loe", "sensor_bias", "mixed", "quickstart", "ch5_actuator", "ch6_sensor"} <= names
    for path in GENERATORS:
        campaign = load_campaign(path)
        plans = plan_runs(campaign)
        assert len(plans) == campaign.n_runs
        assert {p.fault_class for p in plans} == {c.name for c in campaign.classes}
        assert "healthy" in {c.name for c in campaign.classes}, path.name


def test_benchmark_suite_names_shipped_campaigns():
    import tomllib

    suite = tomllib.loads((GENERATORS_DIR / "suite.toml").read_text())
    entries = suite["campaigns"]
    assert [e["file"] for e in entries] == ["mixed.toml", "ch5_actuator.toml", "ch6_sensor.toml"]
    controllers = []
    for e in entries:
        campaign = load_campaign(GENERATORS_DIR / e["file"])
        assert isinstance(e["runs"], int) and e["runs"] >= 10 * len(campaign.classes), e["file"]
        assert "diagnoser" in campaign.groups
        controllers.append(campaign.base["controller"])
    assert controllers == ["ch4-proposed", "ch5-proposed", "ch6-proposed"]


def test_chapter_campaigns_onsets_after_the_reference_windows():
    """ch5: every onset after the NDO bias residual's reference window [2, 4) s; ch6: sensor
    faults of each class, simultaneous pairs with two faults."""
    for plan in plan_runs(load_campaign(GENERATORS_DIR / "ch5_actuator.toml")):
        assert all(f["onset_s"] >= 5.0 for f in plan.scenario["faults"])
    plans = plan_runs(load_campaign(GENERATORS_DIR / "ch6_sensor.toml"))
    pairs = {"sensor_position_velocity", "sensor_position_pressure", "sensor_velocity_pressure"}
    assert pairs < {p.fault_class for p in plans}
    for p in plans:
        kinds = sorted(f["kind"] for f in p.scenario["faults"])
        if p.fault_class in pairs:
            assert kinds == sorted("sensor_" + s for s in p.fault_class.split("_")[1:])
        else:
            assert kinds == ([] if p.fault_class == "healthy" else [p.fault_class])
    assert {p.scenario["reference"] for p in plans} == {"ch6-case1", "ch6-case2"}


def test_mixed_has_every_fault_kind_and_simultaneous_faults():
    from ehadata.faults import FAULT_KINDS

    plans = plan_runs(load_campaign(Path(__file__).parents[2] / "generators" / "mixed.toml"))
    kinds = {f["kind"] for p in plans for f in p.scenario["faults"]}
    assert kinds == set(FAULT_KINDS)
    assert any(len(p.scenario["faults"]) > 1 for p in plans)


def test_quickstart_is_small():
    campaign = load_campaign(Path(__file__).parents[2] / "generators" / "quickstart.toml")
    plans = plan_runs(campaign)
    simulated_s = sum(p.scenario["duration_s"] for p in plans)
    assert simulated_s <= 2000.0  # ~0.005 s CPU per simulated second: well inside a minute


def test_plan_labels_counts_and_splits():
    plans = plan_runs(make_campaign())
    assert [p.index for p in plans] == list(range(N_RUNS))
    classes = [p.fault_class for p in plans]
    assert classes == ["healthy"] * 3 + ["leakage"] * 4 + ["sensor_position"] * 3 \
        + ["leakage_and_velocity"] * 2
    leak = [p for p in plans if p.fault_class == "leakage"]
    # the grid cycles over the class's runs, the other values are drawn
    assert [p.scenario["faults"][0]["alpha_per_s"] for p in leak] == [1.0, 1000.0, 1.0, 1000.0]
    assert len({p.scenario["faults"][0]["ct0"] for p in leak}) == 4
    assert all(1e-9 <= p.scenario["faults"][0]["ct0"] < 5e-8 for p in leak)
    both = [p for p in plans if p.fault_class == "leakage_and_velocity"]
    assert all(0.05 <= p.scenario["faults"][1]["onset_s"] <= 0.25 for p in both)
    # splits: round(fraction * n) per class, largest remainder
    for name, n in (("healthy", 3), ("leakage", 4)):
        splits = [p.split for p in plans if p.fault_class == name]
        assert len(splits) == n and set(splits) <= {"train", "validation", "test"}
    leak_splits = sorted(p.split for p in leak)
    assert leak_splits == ["test", "train", "train", "validation"]


def test_seeds_come_from_root_seed_and_index_alone():
    plans = plan_runs(make_campaign())
    for p in plans:
        ss = run_seed_sequence(99, p.index, PURPOSE_NOISE)
        assert ss.spawn_key == (p.index, PURPOSE_NOISE) and ss.entropy == 99
        assert p.noise_seed == int(ss.generate_state(1, np.uint64)[0] >> np.uint64(1))
        assert p.scenario["seed"] == p.noise_seed
    assert len({p.noise_seed for p in plans}) == N_RUNS
    # batching and other settings do not move any run's seed or draws
    other = plan_runs(make_campaign(runs_per_task="5", record_interval_s="4e-3"))
    assert [p.scenario for p in other] == [p.scenario for p in plans]
    # another root seed gives other seeds and other draws
    moved = plan_runs(make_campaign(root_seed="100"))
    assert all(a.noise_seed != b.noise_seed for a, b in zip(plans, moved))
    assert noise_seed(99, 5) == plans[5].noise_seed


@pytest.mark.parametrize("edit, message", [
    (("[campaign]", "[campaign]\nworkers = 3"),
     r"^campaign\.workers is not a known field; allowed: name, "),
    (('duration_s = 0.3', 'duration_s = 0.3\nbogus_field = 1'),
     r"^base\.bogus_field is not a scenario field; allowed: duration_s, .*\(run 0, class healthy\)"),
    (("low = 1e-9, high = 5e-8", "low = 5e-8, high = 1e-9"),
     r"^classes\.leakage\.faults\[0\]\.ct0\.high must be a float > low = 5e-08; got 1e-09$"),
    (("low = 1e-9, high = 5e-8", "low = 1e-5, high = 2e-5"),
     r"^classes\.leakage\.faults\[0\]\.ct0 \(the value drawn for faults\[0\]\.ct0\) must be a float "
     r"in \[0\.0, 1e-06\]; got .* \(run 3, class leakage\)$"),
    (('values = ["light", "heavy"]', "values = []"),
     r"^sweep\[0\]\.values must be a non-empty array; got \[\]$"),
    (('dist = "choice"', 'dist = "triangular"'),
     r"^sweep\[0\]\.dist must be one of uniform, log-uniform, normal, choice, fixed, grid; "
     r"got 'triangular'$"),
    (('field = "disturbance"', 'field = "seed"'),
     r"^sweep\[0\]\.field must be a scenario field other than seed, duration_s"),
    (("values = [1.0, 1000.0]", "values = [1.0, 10.0, 100.0, 1000.0, 1e4]"),
     r"^classes\.leakage\.runs must be enough runs for the 5 grid points of class leakage; got 4$"),
    (("test = 0.25 }", "test = 0.5 }"),
     r"^campaign\.splits must be fractions summing to 1; got"),
    (("record_interval_s = 2e-3", "record_interval_s = 3e-4"),
     r"^campaign\.record_interval_s must be a multiple of the controller sample time"),
    (("[classes.healthy]\nruns = 3", "[classes.healthy]\nruns = 0"),
     r"^classes\.healthy\.runs must be an integer in \[1, 10000000\]; got 0$"),
    (('controller = "ch4-proposed"', 'controller = "ch9"'),
     r"^base\.controller must be one of open-loop, ch4-proposed, .*; got 'ch9' \(run 0, class healthy\)$"),
    (('kind = "sensor_position"', 'kind = "sensor_gain"'),
     r"^classes\.sensor_position\.faults\[0\]\.kind must be one of leakage, loe, "),
])
def test_bad_campaign_names_field_allowed_and_value(edit, message, tmp_path):
    old, new = edit
    assert old in TINY
    text = TINY.replace(old, new, 1)

    def must_not_run(*args, **kwargs):
        raise AssertionError("simulation started before the campaign was validated")

    out = tmp_path / "out.h5"
    with pytest.raises(ConfigError, match=message) as info:
        from ehadata.campaign import campaign_from_text

        generate(campaign_from_text(text), out, simulate=must_not_run)
    assert "\n" not in str(info.value)
    assert list(tmp_path.iterdir()) == []  # nothing written
