"""Shared pieces of the dataset tests: a tiny campaign and its dataset, generated once.

Every generation test uses one controller (ch4-proposed), so the compiled simulator is
built once per process; runs last 0.3 s, so each simulation takes milliseconds.
"""

from __future__ import annotations

import io
from pathlib import Path

import pytest

from ehadata.campaign import campaign_from_text
from ehadata.dataset import generate

#: 12 runs in 4 shards of 3: healthy, leakage (with a grid over alpha), a position-sensor
#: bias, and a simultaneous leakage + velocity-sensor fault; disturbance drawn per run.
TINY = """
[campaign]
name = "tiny"
description = "dataset tests"
root_seed = 99
runs_per_task = 3
record_interval_s = 2e-3
splits = { train = 0.5, validation = 0.25, test = 0.25 }

[base]
duration_s = 0.3
controller = "ch4-proposed"
sensors = "realistic"

[[sweep]]
field = "disturbance"
dist = "choice"
values = ["light", "heavy"]

[classes.healthy]
runs = 3

[classes.leakage]
runs = 4
[[classes.leakage.faults]]
kind = "leakage"
ct0 = { dist = "log-uniform", low = 1e-9, high = 5e-8 }
alpha_per_s = { dist = "grid", values = [1.0, 1000.0] }
onset_s = { dist = "uniform", low = 0.05, high = 0.2 }

[classes.sensor_position]
runs = 3
[[classes.sensor_position.faults]]
kind = "sensor_position"
theta = { kind = "step", offset = { dist = "uniform", low = 1e-3, high = 5e-3 } }
onset_s = { dist = "uniform", low = 0.05, high = 0.2 }

[classes.leakage_and_velocity]
runs = 2
[[classes.leakage_and_velocity.faults]]
kind = "leakage"
ct0 = 2.5e-8
onset_s = 0.1
end_s = 0.25
[[classes.leakage_and_velocity.faults]]
kind = "sensor_velocity"
theta = { kind = "step", offset = 0.02 }
onset_s = { dist = "normal", mean = 0.15, std = 0.05, low = 0.05, high = 0.25 }
"""
N_RUNS = 12


#: 2026-01-01 00:00 UTC: every generation of these tests is dated that day (``date_created``), so
#: that comparing files byte for byte does not depend on the day, or the midnight, a test runs.
SOURCE_DATE_EPOCH = "1767225600"


@pytest.fixture(scope="session", autouse=True)
def fixed_creation_date():
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("SOURCE_DATE_EPOCH", SOURCE_DATE_EPOCH)
        yield


def make_campaign(text: str = TINY, **replace: str):
    """The campaign of ``text`` with settings replaced (``runs_per_task="5"``)."""
    for key, value in replace.items():
        lines = [ln for ln in text.splitlines() if not ln.startswith(f"{key} =")]
        at = lines.index("[campaign]") + 1
        text = "\n".join(lines[:at] + [f"{key} = {value}"] + lines[at:]) + "\n"
    return campaign_from_text(text)


def quiet_generate(campaign, output, **kwargs):
    """:func:`ehadata.dataset.generate` with the progress report captured."""
    stream = io.StringIO()
    summary = generate(campaign, output, stream=stream, **kwargs)
    return summary, stream.getvalue()


@pytest.fixture(scope="session")
def campaign_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("campaign") / "tiny.toml"
    path.write_text(TINY, encoding="utf-8")
    return path


@pytest.fixture(scope="session")
def reference(tmp_path_factory) -> Path:
    """The tiny campaign generated in this process with one worker: the reference file."""
    path = tmp_path_factory.mktemp("reference") / "tiny.h5"
    quiet_generate(campaign_from_text(TINY), path, workers=1)
    return path
