"""Chapter 4: the thesis's claims (docs/model.md §6.1), FDTDE calibration, closed loop vs Radau, CLI."""

import json

import numpy as np
import pytest

from ehadata.cli import main
from ehadata.controllers import Ch4Bctde, Ch4Pid, Ch4Proposed
from ehadata.reproduce import ch4
from ehadata.scenario import scenario_from_dict
from ehadata.simulation import simulate
from tests.reference_integrator import radau_closed_loop


@pytest.fixture(scope="module")
def table():
    return ch4.reproduce(progress=lambda msg: None)


def test_healthy_ordering_pid_bctde_proposed(table):
    h = table["healthy"]
    assert h["pid"]["rms_error_mm"] > h["bctde"]["rms_error_mm"] > h["proposed"]["rms_error_mm"]
    # the thesis's PID / proposed ratio is about 26; ours is of the same order
    assert h["pid"]["rms_error_mm"] / h["proposed"]["rms_error_mm"] > 10


def test_fault_raises_every_error_and_proposed_stays_best(table):
    for key in ch4.CONTROLLERS:
        assert table["leakage"][key]["rms_error_mm"] > 2 * table["healthy"][key]["rms_error_mm"], key
    f = table["leakage"]
    assert f["proposed"]["rms_error_mm"] < min(f["pid"]["rms_error_mm"], f["bctde"]["rms_error_mm"])


@pytest.mark.parametrize("key", list(ch4.CONTROLLERS))
def test_fdtde_jumps_and_detects_within_0_2_s_without_false_alarm(table, key):
    f, h = table["leakage"][key], table["healthy"][key]
    assert f["residual_jump"] > 10
    assert not h["false_alarm"] and h["detection_time_s"] is None
    assert not f["false_alarm"]
    assert ch4.ONSET_S <= f["detection_time_s"] <= ch4.ONSET_S + 0.2


@pytest.mark.parametrize("cls", [Ch4Pid, Ch4Bctde, Ch4Proposed])
def test_default_threshold_is_the_calibration_rule(cls):
    mu = ch4.calibrate_fdtde(cls.name)
    assert cls().fdtde_threshold_m_s3 == pytest.approx(mu, rel=0.01)


def test_ideal_derivative_mode_tracks_at_least_as_well():
    res = simulate([ch4.scenario("ch4-proposed", fault=False, gains={"derivatives": d}) for d in ("soed", "ideal")])
    e = res["reference_position_m"] - res["position_m"]
    rms = np.sqrt(np.mean(e ** 2, axis=1))
    assert rms[1] < 1.5 * rms[0] and rms[1] < 5e-5


#: The closed-loop Radau window: the loop's start from rest, the leakage from 0.8 s (98 % of C_t0
#: by 1.2 s at alpha = 10 /s), then the load pressure's zero crossing near 1.2 s with the leakage
#: developed, where the fixed-step plant's error along the loop's commands is largest.
RADAU_LEAKAGE = {"kind": "leakage", "ct0": 2.5e-8, "alpha_per_s": 10.0, "onset_s": 0.8}
RADAU_DURATION_S = 1.3


def test_closed_loop_proposed_against_radau():
    """The ch4 proposed loop, 1.3 s with the leakage fault from 0.8 s, against Radau (rtol 1e-10).

    Two errors are stated. The closed-loop state error is dominated by the discontinuous SOED
    amplifying integrator round-off into command differences (~1e-3 V); the plant's own
    error along the reference loop's command sequence is what the fixed-step RK4 costs.
    """
    sc = scenario_from_dict({"duration_s": RADAU_DURATION_S, "controller": "ch4-proposed", "disturbance": "light",
                             "reference": "ch4", "faults": [RADAU_LEAKAGE]})
    ref, u_ref = radau_closed_loop(sc)
    res = simulate(sc)
    x = np.stack([res["position_m"][0], res["velocity_m_s"][0], res["load_pressure_pa"][0]], axis=1)
    cl = np.abs(x - ref).max(axis=0)
    print(f"closed loop: {cl[0] * 1e6:.3f} um, {cl[2] / 1e3:.3f} kPa")
    assert cl[0] <= 20e-6 and cl[2] <= 10e3
    # the plant alone, fed the reference loop's commands
    replay = scenario_from_dict({
        "duration_s": RADAU_DURATION_S, "controller": "open-loop", "disturbance": "light",
        "valve_voltage": {"kind": "sampled", "time_s": list(res.time_s), "voltage_v": list(u_ref)},
        "initial_state": dict(zip(("position_m", "velocity_m_s", "load_pressure_pa"), map(float, ref[0]))),
        "faults": [RADAU_LEAKAGE]})
    rp = simulate(replay)
    xr = np.stack([rp["position_m"][0], rp["velocity_m_s"][0], rp["load_pressure_pa"][0]], axis=1)
    pe = np.abs(xr - ref).max(axis=0)
    print(f"plant along the reference commands: {pe[0] * 1e6:.3f} um, {pe[2] / 1e3:.3f} kPa")
    assert pe[0] <= 1e-6 and pe[2] <= 1e3
    assert np.ptp(ref[:, 0]) > 1e-3  # not vacuous: the rod moves, and the leakage shows in the pressure
    healthy = simulate(scenario_from_dict({**replay.to_dict(), "faults": []}))
    assert np.max(np.abs(healthy["load_pressure_pa"][0] - ref[:, 2])) > 100 * 1e3   # 100x the tolerance


def test_cli_reproduce_ch4_json_and_plots(tmp_path, capsys):
    out = tmp_path / "ch4.json"
    assert main(["reproduce", "ch4", "--json", str(out), "--plots", str(tmp_path / "plots")]) == 0
    data = json.loads(out.read_text())
    for case in ("healthy", "leakage"):
        for key in ("pid", "bctde", "proposed"):
            assert {"rms_error_mm", "rms_u_v", "detection_time_s"} <= set(data[case][key])
    assert (tmp_path / "plots" / "ch4_fdtde.png").stat().st_size > 10_000
    text = capsys.readouterr().out
    assert "0.6031" in text and "Table 4.1" in text


def test_cli_simulate_csv(tmp_path):
    sc = tmp_path / "s.toml"
    sc.write_text('duration_s = 0.2\ncontroller = "ch4-pid"\nreference = "ch4"\n')
    out = tmp_path / "s.csv"
    assert main(["simulate", str(sc), "--csv", str(out)]) == 0
    header = out.read_text().splitlines()[0].split(",")
    assert header[:5] == ["time_s", "position_m", "velocity_m_s", "load_pressure_pa", "valve_voltage_v"]
    assert len(out.read_text().splitlines()) == 1 + 1000


@pytest.mark.parametrize("text, needle", [
    ('duration_s = 0.2\ncontroller = "ch4-pid"\nreference = "ch4"\n[gains]\nkp_v_m = -1.0\n', "gains.kp_v_m"),
    ('duration_s = 0.2\ncontroller = "ch4-pid"\nreference = "ch4"\nfaults = [{kind = "leakage"}]\n', "faults[0]"),
    ('duration_s = 0.2\ncontroller = \n', "toml"),
])
def test_cli_bad_scenario_exits_2_with_one_line(tmp_path, capsys, text, needle):
    sc = tmp_path / "bad.toml"
    sc.write_text(text)
    assert main(["simulate", str(sc), "--csv", str(tmp_path / "x.csv")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and needle in err.lower()
    assert not (tmp_path / "x.csv").exists()


def _sensor_step_runs(name, biases, gains=None):
    scs = []
    for bias in biases:
        d = {"duration_s": 8.0, "controller": name, "disturbance": "light", "reference": "ch4",
             "faults": [{"kind": "sensor_position", "theta": {"kind": "step", "offset": bias}, "onset_s": 4.0}]}
        if gains:
            d["gains"] = dict(gains)
        scs.append(scenario_from_dict(d))
    return simulate(scs)


@pytest.mark.parametrize("name", ["ch4-pid", "ch4-bctde", "ch4-proposed"])
def test_position_sensor_step_every_loop_settles_on_the_biased_measurement(name):
    """After a position-sensor step of 1-25 mm at 4 s the loop settles on the biased
    measurement within about 1 s (measured error < 1 mm from 5 s), its true position off by
    the bias, without saturating; the TDE loops need the jump-aware SOED (soed_reset_speed_m_s)."""
    biases = (0.0, 1e-3, 10e-3, 25e-3, -25e-3)  # 1 mm in one sample is 5 m/s > the 4 m/s bound
    res = _sensor_step_runs(name, biases)
    t = res.time_s
    assert not res.status.any()
    for k, bias in enumerate(biases[1:], start=1):
        measured_error = res["reference_position_m"][k] - res["measured_position_m"][k]
        assert np.max(np.abs(measured_error[t > 5.0])) < 1e-3, bias
        shift = res["position_m"][0] - res["position_m"][k]
        assert np.mean(shift[t > 7.0]) == pytest.approx(bias, rel=0.1), bias
        if name != "ch4-pid":
            assert np.max(np.abs(res["valve_voltage_v"][k][t > 4.0])) < 10.0, bias


@pytest.mark.parametrize("name", ["ch4-bctde", "ch4-proposed"])
def test_position_sensor_step_without_the_jump_reset_the_tde_loops_lose_tracking(name):
    """The thesis's SOED (soed_reset_speed_m_s = inf): chi_2 slews at a_3 after the step, the TDE
    loop saturates at 10 V and loses tracking by tens of mm (the failure the reset removes)."""
    res = _sensor_step_runs(name, (10e-3,), {"soed_reset_speed_m_s": float("inf")})
    late = res.time_s > 4.0
    e = res["reference_position_m"][0] - res["position_m"][0]
    assert np.nanmax(np.abs(e[late])) > 10e-3
    assert np.nanmax(np.abs(res["valve_voltage_v"][0][late])) >= 10.0


LOADED = [("heavy", "heavy"), ("2kN-leak-20", {"preset": "light", "load_offset_n": 2000.0, "leakage_mismatch": -0.2})]


@pytest.mark.parametrize("name", ["ch4-bctde", "ch4-proposed"])
def test_pressure_aided_tde_tracks_under_loads_where_the_soed_tde_fails(name):
    """With a load the SOED-only TDE (4.13) diverges (heavy: proposed; 2 kN with the leakage
    20 % below nominal: both); tde_jerk = "pressure" keeps both loops bounded below 1 mm RMS."""
    def runs(gains):
        return simulate([scenario_from_dict({"duration_s": 10.0, "controller": name, "disturbance": d,
                                             "reference": "ch4", "gains": gains}) for _, d in LOADED])
    fixed, thesis = runs({"tde_jerk": "pressure"}), runs({})
    e = fixed["reference_position_m"] - fixed["position_m"]
    assert not fixed.status.any()
    assert np.all(np.sqrt(np.mean(e ** 2, axis=1)) < 1e-3)
    assert thesis.status[1] != 0 and (name == "ch4-bctde" or thesis.status[0] != 0)


@pytest.mark.parametrize("load_n, leakage", [(4000.0, 0.2), (3000.0, -0.2), (4000.0, 0.0)])
def test_pressure_aided_proposed_over_the_randomisation_ranges(load_n, leakage):
    """docs/model.md §7 ranges (load up to 4 kN, mismatch +-20 %): the pressure-aided proposed loop
    stays bounded below 1 mm RMS (its known failure, 4 kN with -20 % leakage, is in README)."""
    res = simulate(scenario_from_dict({
        "duration_s": 10.0, "controller": "ch4-proposed", "reference": "ch4", "gains": {"tde_jerk": "pressure"},
        "disturbance": {"preset": "light", "load_offset_n": load_n, "leakage_mismatch": leakage,
                        "bulk_modulus_mismatch": -0.2, "damping_mismatch": 0.2}}))
    e = res["reference_position_m"][0] - res["position_m"][0]
    assert res.status[0] == 0 and np.sqrt(np.mean(e ** 2)) < 1e-3


def test_scenario_default_reference_follows_the_controller():
    sc = scenario_from_dict({"duration_s": 1.0, "controller": "ch5-proposed"})
    assert sc.reference == scenario_from_dict({"duration_s": 1.0, "controller": "ch5-proposed",
                                               "reference": "ch5"}).reference
