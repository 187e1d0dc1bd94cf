"""Simulator contracts: determinism, batch equals one-by-one, divergence isolation, bad input."""

from pathlib import Path

import numpy as np
import pytest

from ehadata.errors import ConfigError
from ehadata.scenario import scenario_from_dict
from ehadata.simulation import simulate


def _scenario(**over):
    d = {"duration_s": 1.0, "controller": "ch4-proposed", "disturbance": "light", "reference": "ch4",
         "sensors": "realistic", "seed": 3}
    d.update(over)
    return scenario_from_dict(d)


def _mixed_batch():
    """Runs that differ in faults, seeds, plant parameters and disturbances."""
    return [
        _scenario(),
        _scenario(seed=11, faults=[{"kind": "leakage", "ct0": 2.5e-8, "alpha_per_s": 10.0, "onset_s": 0.3}]),
        _scenario(seed=5, disturbance="heavy",
                  faults=[{"kind": "loe", "nu_final": 0.5, "ramp_s": 0.2, "onset_s": 0.4},
                          {"kind": "sensor_position", "theta": {"kind": "sine", "amplitude": 1e-4,
                                                                "frequency_hz": 2.0}, "onset_s": 0.5}]),
        _scenario(seed=7, plant={"supply_pressure_pa": 9e6}, sensors="ideal",
                  faults=[{"kind": "valve_bias", "bias_v": 0.02, "onset_s": 0.25, "end_s": 0.6}]),
    ]


def _equal(a, b):
    return all(np.array_equal(a.signals[k], b.signals[k], equal_nan=True) for k in a.signals)


def test_same_scenario_and_seed_give_identical_arrays():
    sc = _mixed_batch()[1]
    assert _equal(simulate(sc), simulate(sc))


def test_seed_changes_the_noise_and_only_the_noise():
    a, b = simulate(_scenario(seed=1)), simulate(_scenario(seed=2))
    assert not np.array_equal(a["measured_position_m"], b["measured_position_m"])
    assert np.array_equal(a["reference_position_m"], b["reference_position_m"])


@pytest.mark.parametrize("position_noise_m", [0.0, 2e-6])
def test_sensor_noise_has_its_sigma_and_independent_channels(position_noise_m):
    """Box-Muller pairs (cos to the first noisy channel, sin to the second, a second pair's
    cos to a third): each channel's noise has its sigma, and the channels are uncorrelated."""
    sensors = {"preset": "ideal", "position_noise_m": position_noise_m, "velocity_noise_m_s": 0.5e-3,
               "pressure_noise_pa": 1e3}
    scs = [_scenario(duration_s=0.5, seed=i, sensors=sensors) for i in range(8)]
    res = simulate(scs)
    noise = [np.ravel(res[f"measured_{q}"] - res[q]) for q in ("position_m", "velocity_m_s", "load_pressure_pa")]
    n = noise[0].size
    assert n > 10_000
    for z, sigma in zip(noise, (position_noise_m, 0.5e-3, 1e3)):
        if sigma == 0.0:
            assert not z.any()
        else:
            assert abs(z.std() / sigma - 1.0) < 4.0 / np.sqrt(2 * n) and abs(z.mean()) < 4.0 * sigma / np.sqrt(n)
    pairs = [(1, 2)] + ([(0, 1), (0, 2)] if position_noise_m else [])
    for a, b in pairs:
        assert abs(np.corrcoef(noise[a], noise[b])[0, 1]) < 4.0 / np.sqrt(n)


def test_batch_equals_runs_one_by_one():
    scs = _mixed_batch()
    batch = simulate(scs)
    for i, sc in enumerate(scs):
        solo = simulate(sc)
        for name, arr in batch.signals.items():
            assert np.array_equal(arr[i], solo.signals[name][0], equal_nan=True), (i, name)
    # the runs really differ (the comparison is not vacuous)
    assert not np.array_equal(batch["position_m"][0], batch["position_m"][1])


def test_divergent_run_is_marked_and_does_not_poison_its_batch():
    ok = scenario_from_dict({"duration_s": 0.5, "controller": "open-loop", "disturbance": "ideal",
                             "valve_voltage": {"kind": "sine", "amplitude_v": 0.1, "frequency_hz": 2.0}})
    runaway = scenario_from_dict({"duration_s": 0.5, "controller": "open-loop", "disturbance": "ideal",
                                  "valve_voltage": {"kind": "constant", "value_v": 10.0}})
    res = simulate([ok, runaway, ok])
    assert list(res.status) == [0, 1, 0]
    assert res.divergence_reason[1] == "position"
    t_div = res.diverged_at_s[1]
    assert 0.0 < t_div < 0.5 and np.isnan(res.diverged_at_s[0])
    after = res.time_s >= t_div - 1e-12  # the state at the divergence time is already out of bounds
    assert np.all(np.isnan(res["position_m"][1][after])) and np.all(np.isfinite(res["position_m"][1][~after]))
    solo = simulate(ok)
    assert np.array_equal(res["position_m"][0], solo["position_m"][0])
    assert np.array_equal(res["position_m"][2], solo["position_m"][0])


def test_runs_are_simulated_in_cost_order_and_returned_in_batch_order():
    """Runs that cost alike share blocks (leakage first, by onset; then actuator faults apart); the result
    keeps the batch order, divergence included."""
    from ehadata.simulation.driver import schedule

    def ol(voltage, faults=()):
        return scenario_from_dict({"duration_s": 0.5, "controller": "open-loop", "disturbance": "ideal",
                                   "valve_voltage": voltage, "faults": list(faults)})

    sine = {"kind": "sine", "amplitude_v": 0.1, "frequency_hz": 2.0}
    leak = {"kind": "leakage", "ct0": 2.5e-8, "alpha_per_s": 10.0}
    batch = [ol({"kind": "constant", "value_v": 10.0}),                         # diverges
             ol(sine, [dict(leak, onset_s=0.3)]),
             ol(sine),
             ol(sine, [dict(leak, onset_s=0.1)]),
             ol(sine, [{"kind": "valve_bias", "bias_v": 0.02, "onset_s": 0.2}])]
    assert list(schedule(batch)) == [3, 1, 0, 2, 4]
    res = simulate(batch)
    assert list(res.status) == [1, 0, 0, 0, 0] and res.divergence_reason[0] == "position"
    assert 0.0 < res.diverged_at_s[0] < 0.5 and np.all(np.isnan(res.diverged_at_s[1:]))
    for i, sc in enumerate(batch):
        solo = simulate(sc)
        assert solo.diverged_at_s[0] == res.diverged_at_s[i] or np.isnan(solo.diverged_at_s[0])
        for name, arr in res.signals.items():
            assert np.array_equal(arr[i], solo.signals[name][0], equal_nan=True), (i, name)


def test_large_record_arrays_are_zeroed_writable_and_shaped():
    from ehadata.simulation.records import record_array
    for shape, dtype in (((3, 5), np.float64), ((64, 30000, 3), np.float64), ((64, 30000, 6), np.int8)):
        a = record_array(shape, dtype)
        assert a.shape == shape and a.dtype == dtype and a.flags.c_contiguous and a.flags.writeable
        assert not a.any()
        a[-1, ...] = 1
        assert a.sum() == np.prod(shape[1:])


def test_ground_truth_follows_the_fault_profiles():
    sc = _scenario(sensors="ideal", faults=[
        {"kind": "leakage", "ct0": 2.5e-8, "alpha_per_s": 10.0, "onset_s": 0.3},
        {"kind": "loe", "nu_final": 0.5, "ramp_s": 0.2, "onset_s": 0.4, "end_s": 0.9}])
    res = simulate(sc)
    t = res.time_s
    ct = res["truth_leakage_coefficient"][0]
    expected = np.where(t >= 0.3, 2.5e-8 * (1 - np.exp(-10.0 * np.maximum(t - 0.3, 0))), 0.0)
    np.testing.assert_allclose(ct, expected, rtol=1e-12, atol=1e-20)                        # (3.9)
    loe = res["truth_loss_of_effectiveness"][0]
    age = t - 0.4
    expected_loe = np.where((t >= 0.4) & (t < 0.9), np.where(age < 0.2, 0.5 * age / 0.2, 0.5), 0.0)
    np.testing.assert_allclose(loe, expected_loe, atol=1e-12)
    active = res["fault_active"][0]
    # active once above 1 % of the final size
    first = t[np.argmax(active[:, 0] > 0)]
    assert first == pytest.approx(0.3 + np.log(1 / 0.99) / 10.0, abs=2e-4)
    assert active[:, 1][t >= 0.9].max() == 0


def test_fault_free_runs_have_zero_truth_beside_faulty_runs():
    """Fault-free runs skip the truth bookkeeping (their outputs stay zero): in a batch of 40
    runs (two blocks), half of them faulty, their truth is zero and the faulty runs' truth is
    what they get alone."""
    faults = [{"kind": "valve_bias", "bias_v": 0.05, "onset_s": 0.1},
              {"kind": "sensor_pressure", "theta": {"kind": "step", "offset": 1e5}, "onset_s": 0.15}]
    scs = [_scenario(duration_s=0.3, seed=i, faults=[] if i % 2 else [faults[(i // 2) % 2]]) for i in range(40)]
    res = simulate(scs)
    truth = [k for k, spec in res.specs.items() if spec.group == "truth"]
    assert len(truth) == 7
    for i in range(1, 40, 2):
        assert all(not res[k][i].any() for k in truth), i
    for i in (0, 2, 36, 38):
        solo = simulate(scs[i])
        assert res["fault_active"][i].any()
        for k in truth:
            assert np.array_equal(res[k][i], solo[k][0]), (i, k)


def test_sensor_fault_enters_the_measurement_only():
    sc = _scenario(sensors="ideal", faults=[{"kind": "sensor_velocity",
                                             "theta": {"kind": "step", "offset": 0.01}, "onset_s": 0.5}])
    res = simulate(sc)
    t = res.time_s
    diff = res["measured_velocity_m_s"][0] - res["velocity_m_s"][0]
    assert np.all(diff[t < 0.5] == 0.0)
    np.testing.assert_allclose(diff[t >= 0.5], 0.01, atol=1e-12)
    np.testing.assert_allclose(res["truth_velocity_sensor_fault_m_s"][0][t >= 0.5], 0.01)


def test_record_interval_and_groups():
    sc = _scenario(duration_s=0.1)
    full = simulate(sc)
    sub = simulate(sc, record_interval_s=1e-3, groups={"state", "command"})
    assert set(sub.signals) == {"position_m", "velocity_m_s", "load_pressure_pa", "valve_voltage_v"}
    np.testing.assert_array_equal(sub.time_s, full.time_s[::5])
    np.testing.assert_array_equal(sub["position_m"][0], full["position_m"][0][::5])
    for spec in full.specs.values():
        assert spec.unit, spec.name


@pytest.mark.parametrize("over, message", [
    ({"plant": {"mass_kg": -1.0}}, "plant.mass_kg"),
    ({"plant": {"supply_pressure_pa": float("nan")}}, "plant.supply_pressure_pa"),
    ({"plant": {"bulk_modulus_pa": float("inf")}}, "plant.bulk_modulus_pa"),
    ({"plant": {"mass": 1.0}}, "plant.mass"),
    ({"faults": [{"kind": "crack", "onset_s": 0.1}]}, "faults[0].kind"),
    ({"faults": [{"kind": "leakage", "ct0": 1e-8, "alpha_per_s": 1.0, "onset_s": 0.1, "size": 2}]},
     "faults[0].size"),
    ({"faults": [{"kind": "leakage", "ct0": 1e-8, "alpha_per_s": 1.0, "onset_s": 5.0}]}, "faults[0].onset_s"),
    ({"faults": [{"kind": "leakage", "ct0": -1e-8, "alpha_per_s": 1.0, "onset_s": 0.1}]}, "faults[0].ct0"),
    ({"faults": [{"kind": "loe", "nu_final": 1.5, "onset_s": 0.1}]}, "faults[0].nu_final"),
    ({"faults": [{"kind": "sensor_position", "theta": {"kind": "wobble"}, "onset_s": 0.1}]},
     "faults[0].theta.kind"),
    ({"sample_time_s": 0.0}, "sample_time_s"),
    ({"sample_time_s": 3e-4}, "sample_time_s"),
    ({"plant_step_s": 3e-5}, "plant_step_s"),
    ({"plant_step_s": 1e-3}, "plant_step_s"),
    ({"plant_step_s": 1e-4, "leakage_plant_step_s": 1e-4 / 3}, "leakage_plant_step_s"),
    ({"plant_step_s": 1e-4, "leakage_plant_step_s": 1e-4 / 2048}, "leakage_plant_step_s"),
    ({"duration_s": -1.0}, "duration_s"),
    ({"controller": "ch9"}, "controller"),
    ({"gains": {"bandwidth_rad_s": -40.0}}, "gains.bandwidth_rad_s"),
    ({"gains": {"bandwith": 40.0}}, "gains.bandwith"),
    ({"disturbance": "storm"}, "disturbance"),
    ({"sensors": "perfect"}, "sensors"),
    ({"seed": -1}, "seed"),
    ({"colour": "red"}, "colour"),
])
def test_bad_input_is_refused_naming_the_field(over, message):
    with pytest.raises(ConfigError) as err:
        _scenario(**over)
    text = str(err.value)
    assert text.startswith(message) or f" {message} " in f" {text} ", text
    assert "\n" not in text


@pytest.mark.parametrize("field, bad_at", [("voltage_v", float("nan")), ("time_s", 0.5)])
def test_bad_sampled_profile_names_the_first_bad_entry_in_one_short_line(field, bad_at):
    n = 20_000
    profile = {"kind": "sampled", "time_s": [i * 1e-3 for i in range(n)], "voltage_v": [0.1] * n}
    profile[field][12_345] = bad_at            # a NaN voltage; a time that goes back
    with pytest.raises(ConfigError) as err:
        scenario_from_dict({"duration_s": 1.0, "controller": "open-loop", "valve_voltage": profile})
    text = str(err.value)
    assert text.startswith(f"valve_voltage.{field}[12345] must be ") and "\n" not in text and len(text) < 200, text


EXAMPLES = sorted((Path(__file__).resolve().parents[1] / "generators" / "examples").glob("*.toml"))


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.stem)
def test_every_example_scenario_loads_and_runs(path):
    from ehadata.scenario import load_scenario

    sc = load_scenario(path)
    short = scenario_from_dict({**sc.to_dict(), "duration_s": 0.5,
                                "faults": [{**f, "onset_s": min(f["onset_s"], 0.25)}
                                           for f in sc.to_dict().get("faults", [])]})
    res = simulate(short)
    assert res.status[0] == 0 and np.isfinite(res["position_m"]).all()


def test_flat_view_is_the_flat_reshape_sharing_memory():
    """The simulator's ``flat_view``: the array's elements in C order, writes reaching the
    original, and the original kept alive by the view alone."""
    import numba as nb

    from ehadata.simulation.lanes import flat_view

    @nb.njit
    def flat_and_write(a):
        v = flat_view(a)
        v[5] = -1.0
        return v

    a = np.arange(12.0).reshape(3, 4)
    v = flat_and_write(a)
    assert v.shape == (12,) and a[1, 1] == -1.0
    assert np.array_equal(v, a.reshape(-1))
    v2 = flat_and_write(np.arange(6.0).reshape(2, 3))  # the temporary lives on in the view
    assert np.array_equal(v2, [0.0, 1.0, 2.0, 3.0, 4.0, -1.0])
