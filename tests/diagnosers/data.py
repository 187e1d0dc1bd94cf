"""Small simulated data shared by tests/diagnosers and tests/analysis (built once per session).

* :func:`campaign_file` — a 36-run, 4-s campaign (healthy, leakage, position-sensor drift)
  generated with ``ehadata.dataset.generate`` at 1 ms, float64, train/test = 50/50;
* :func:`simulate_runs` — runs simulated directly (any record interval) as :class:`Runs`.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from ehadata.diagnosers import Runs
from ehadata.tomlfiles import parse
from ehadata.scenario import scenario_from_dict
from ehadata.simulation import simulate

CAMPAIGN = """
[campaign]
name = "test-small"
root_seed = 7
runs = 36
record_interval_s = 1e-3
dtype = "float64"
runs_per_task = 36
splits = { train = 0.5, validation = 0.0, test = 0.5 }

[base]
duration_s = 4.0
controller = "ch4-proposed"
sensors = { velocity_noise_m_s = 5e-4, pressure_noise_pa = 1e3 }
disturbance = { preset = "light" }
[[sweep]]
field = "disturbance.damping_mismatch"
dist = "uniform"
low = -0.2
high = 0.2
[[sweep]]
field = "disturbance.load_offset_n"
dist = "uniform"
low = 0.0
high = 1000.0

[classes.healthy]
weight = 2
[classes.leakage]
weight = 1
[[classes.leakage.faults]]
kind = "leakage"
ct0 = { dist = "log-uniform", low = 1e-9, high = 5e-8 }
alpha_per_s = { dist = "log-uniform", low = 1.0, high = 1000.0 }
onset_s = { dist = "uniform", low = 2.0, high = 3.0 }
[classes.sensor_position]
weight = 1
[[classes.sensor_position.faults]]
kind = "sensor_position"
d_s_per_s = -5.0
theta = { kind = "constant", offset = { dist = "log-uniform", low = 2e-3, high = 5e-2 } }
onset_s = { dist = "uniform", low = 2.0, high = 3.0 }
"""

_CACHE: dict = {}


def campaign_file() -> Path:
    """The generated dataset (created on first call, in a temporary directory)."""
    if "file" not in _CACHE:
        from ehadata.campaign import campaign_from_text
        from ehadata.dataset import generate

        d = Path(tempfile.mkdtemp(prefix="ehadata-diag-"))
        (d / "small.toml").write_text(CAMPAIGN)
        out = d / "small.h5"
        generate(campaign_from_text(CAMPAIGN, source="tests"), out, workers=1, stream=open("/dev/null", "w"))
        _CACHE["file"] = out
    return _CACHE["file"]


def scenario(seed: int, *, faults=(), duration_s: float = 3.0, sensors=None, damping=0.0, load=0.0):
    """A ch4-proposed scenario with the light preset and small sensor noise."""
    return scenario_from_dict({
        "duration_s": duration_s, "controller": "ch4-proposed", "seed": seed,
        "sensors": sensors or {"velocity_noise_m_s": 5e-4, "pressure_noise_pa": 1e3},
        "disturbance": {"preset": "light", "damping_mismatch": damping, "load_offset_n": load},
        "faults": list(faults),
    })


def simulate_runs(scenarios, *, record_interval_s=None, split=None) -> Runs:
    """Simulate and wrap."""
    res = simulate(list(scenarios), record_interval_s=record_interval_s)
    return Runs.from_result(res, split=split)


def healthy_variety(n: int, seed0: int, **kw):
    """``n`` healthy scenarios with different seeds, damping mismatch and load offset (seeded)."""
    rng = np.random.default_rng(seed0)
    return [scenario(seed0 + i, damping=float(rng.uniform(-0.2, 0.2)), load=float(rng.uniform(0, 1000)), **kw)
            for i in range(n)]


#: Chapter-5 in-loop diagnosers: 6 healthy runs, then a loss of effectiveness, a valve bias and
#: a leakage, 2.5 s recorded at the controller rate (1e-4 s) in float64, so that a replay sees
#: the very numbers the loop saw. The bias residual's reference window is [0.5, 1) s.
CH5_CAMPAIGN = """
[campaign]
name = "test-ch5"
root_seed = 51
record_interval_s = "controller"
dtype = "float64"
groups = ["truth", "diagnoser", "internal"]
runs_per_task = 9
splits = { train = 1.0 }

[base]
duration_s = 2.5
controller = "ch5-proposed"
sensors = { velocity_noise_m_s = 5e-4, pressure_noise_pa = 1e3 }
disturbance = { preset = "light", load_offset_n = 1000.0 }
gains = { bias_reference_start_s = 0.5, bias_reference_end_s = 1.0 }

[classes.healthy]
runs = 6
[classes.loe]
runs = 1
faults = [{ kind = "loe", nu_final = 0.4, onset_s = 1.6 }]
[classes.valve_bias]
runs = 1
faults = [{ kind = "valve_bias", bias_v = 0.3, onset_s = 1.6 }]
[classes.leakage]
runs = 1
faults = [{ kind = "leakage", ct0 = 2e-8, alpha_per_s = 1000.0, onset_s = 1.6 }]
"""

#: ``[base.gains]`` of generators/ch6_sensor.toml as TOML lines: ch6-proposed's working
#: configuration with the NUIO thresholds calibrated for the realistic sensors, read from the
#: shipped campaign so that the tests follow its calibration.
_CH6_SENSOR = Path(__file__).resolve().parents[2] / "generators" / "ch6_sensor.toml"
CH6_WORKING_GAINS = "\n".join(f"{k} = {v!r}" for k, v in
                               parse(_CH6_SENSOR.read_text(), str(_CH6_SENSOR))["base"]["gains"].items())

#: Chapter-6 in-loop diagnosers: ch6-proposed in the working configuration with the realistic
#: sensors' thresholds of generators/ch6_sensor.toml; 6 healthy runs, then a 5 mm position
#: bias, a 3 bar pressure bias and a 50 mm/s velocity bias (d_s = -5 /s), 2.5 s at 1e-4 s, float64.
CH6_CAMPAIGN = """
[campaign]
name = "test-ch6"
root_seed = 61
record_interval_s = "controller"
dtype = "float64"
groups = ["truth", "diagnoser"]
runs_per_task = 9
splits = { train = 1.0 }

[base]
duration_s = 2.5
controller = "ch6-proposed"
sensors = "realistic"
disturbance = "ch6"
[base.gains]
""" + CH6_WORKING_GAINS + """

[classes.healthy]
runs = 6
[classes.sensor_position]
runs = 1
faults = [{ kind = "sensor_position", onset_s = 1.5, d_s_per_s = -5.0, theta = { kind = "constant", offset = 25e-3 } }]
[classes.sensor_pressure]
runs = 1
faults = [{ kind = "sensor_pressure", onset_s = 1.5, d_s_per_s = -5.0, theta = { kind = "constant", offset = 15e5 } }]
[classes.sensor_velocity]
runs = 1
faults = [{ kind = "sensor_velocity", onset_s = 1.5, d_s_per_s = -5.0, theta = { kind = "constant", offset = 0.25 } }]
"""


def chapter_file(chapter: int) -> Path:
    """The generated chapter-5 or chapter-6 dataset (created on first call, in a temporary directory)."""
    key = f"ch{chapter}"
    if key not in _CACHE:
        from ehadata.campaign import campaign_from_text
        from ehadata.dataset import generate

        text = {5: CH5_CAMPAIGN, 6: CH6_CAMPAIGN}[chapter]
        d = Path(tempfile.mkdtemp(prefix=f"ehadata-{key}-"))
        out = d / f"{key}.h5"
        generate(campaign_from_text(text, source="tests"), out, workers=1, stream=open("/dev/null", "w"))
        _CACHE[key] = out
    return _CACHE[key]
