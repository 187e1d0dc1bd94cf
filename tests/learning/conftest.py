"""A tiny dataset for the window tests (6 runs of 0.5 s at 5 ms), generated once per session."""

from __future__ import annotations

import io
from pathlib import Path

import pytest

from ehadata.campaign import campaign_from_text
from ehadata.dataset import generate

#: Two runs per class, one per split; leakage onsets on and between samples, one leak that ends.
TINY = """
[campaign]
name = "tiny-windows"
root_seed = 5
runs_per_task = 6
record_interval_s = 5e-3
splits = { train = 0.5, validation = 0.0, test = 0.5 }

[base]
duration_s = 0.5
controller = "ch4-proposed"
sensors = "realistic"
disturbance = "light"

[classes.healthy]
runs = 2

[classes.leakage]
runs = 2
[[classes.leakage.faults]]
kind = "leakage"
ct0 = 3e-8
alpha_per_s = 1000.0
onset_s = { dist = "grid", values = [0.2, 0.2325] }
end_s = 0.4

[classes.sensor_position]
runs = 2
[[classes.sensor_position.faults]]
kind = "sensor_position"
theta = { kind = "step", offset = 4e-3 }
onset_s = 0.3
"""


@pytest.fixture(scope="session")
def tiny_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("windows") / "tiny.h5"
    generate(campaign_from_text(TINY), path, workers=1, stream=io.StringIO())
    return path
