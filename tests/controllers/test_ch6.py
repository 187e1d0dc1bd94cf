"""Chapter-6 FTC: DSC + ESOs + NUIO bank (docs/model.md §4.3, §5.4-§5.6, §6.3; thesis §6.5).

Runs are batched in module-scoped fixtures (25 s at T_s = 1e-4 s, recorded every 1 ms).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ehadata.campaign import load_campaign
from ehadata.controllers import CONTROLLERS
from ehadata.controllers.ch6 import OFF_ESO, OFF_NUIO, N_P, Ch6Proposed
from ehadata.errors import ConfigError
from ehadata.observers.eso import eso_replay
from ehadata.observers.nuio import NO_FHAT, NuioBank, nuio_bank_replay
from ehadata.observers.nuio_gains import default_gains
from ehadata.params import PlantParameters
from ehadata.reproduce.ch6 import (SENSORS, calibrate_thresholds, calibrate_working_bank, detection_times,
                                   estimate_errors, scenario, thesis_fault, tracking_errors, working_gains)
from ehadata.scenario import scenario_from_dict
from ehadata.simulation import simulate

FDEI_RUNS = [("position",), ("velocity",), ("pressure",), SENSORS, ()]
#: True threshold crossings of the §6.5.2 profiles (docs/model.md §3.3): 5.250, 5.597, 5.357 s.
CROSSINGS = {"position": 5.25, "velocity": 5.60, "pressure": 5.36}


@pytest.fixture(scope="module")
def fdei():
    """Disturbance-free FDEI runs of the proposed loop (Design A): single, all, healthy."""
    return simulate([scenario("ch6-proposed", faults=f) for f in FDEI_RUNS], record_interval_s=1e-3)


@pytest.fixture(scope="module")
def tracking():
    """Cases 1-2 with the ch6 disturbance, for each controller: [case1 pos-only, case2 pos-only,
    case1 all faults, case1 healthy]."""
    out = {}
    for key in ("proposed", "dsnuio", "dseso"):
        ctrl = f"ch6-{key}"
        out[key] = simulate([
            scenario(ctrl, faults=("position",), reference="ch6-case1", disturbance="ch6"),
            scenario(ctrl, faults=("position",), reference="ch6-case2", disturbance="ch6"),
            scenario(ctrl, faults=SENSORS, reference="ch6-case1", disturbance="ch6"),
            scenario(ctrl, faults=(), reference="ch6-case1", disturbance="ch6"),
        ], record_interval_s=1e-3)
    return out


def test_registered_and_validated():
    for name in ("ch6-proposed", "ch6-dseso", "ch6-dsnuio"):
        assert name in CONTROLLERS
    with pytest.raises(ConfigError, match="state_source"):
        Ch6Proposed(state_source="estimated")
    with pytest.raises(ConfigError, match="nuio_design"):
        Ch6Proposed(nuio_design="lmi")
    with pytest.raises(ConfigError, match="valve_gain_pressure"):
        Ch6Proposed(valve_gain_pressure="estimated")


def test_healthy_disturbance_free_tracking(fdei):
    r = FDEI_RUNS.index(())
    errs = tracking_errors(fdei, r)
    assert errs["rms_error_mm"] < 0.3 and errs["max_error_mm"] < 0.5
    assert all(v is None for v in detection_times(fdei, r, onset_s=0.0)["detection_time_s"].values())


@pytest.mark.parametrize("sensor", SENSORS)
def test_single_fault_own_estimate_and_detection_time(fdei, sensor):
    r = FDEI_RUNS.index((sensor,))
    i = SENSORS.index(sensor)
    err = list(estimate_errors(fdei, r).values())[i]
    bound = {"position": 0.01, "velocity": 0.1, "pressure": 0.5}[sensor]     # mm, mm/s, bar
    assert err < bound
    det = detection_times(fdei, r)["detection_time_s"][sensor]
    assert det is not None and abs(det - CROSSINGS[sensor]) <= 0.1
    assert detection_times(fdei, r)["false_alarm_s"][sensor] is None


def test_thresholding_does_not_isolate(fdei):
    """docs/model.md §5.4.8: with Design A the other NUIOs alarm on a single fault, and the
    simultaneous-fault estimates are biased, so per-NUIO thresholding does not isolate."""
    pos = detection_times(fdei, FDEI_RUNS.index(("position",)))["detection_time_s"]
    vel = detection_times(fdei, FDEI_RUNS.index(("velocity",)))["detection_time_s"]
    assert pos["pressure"] is not None and pos["pressure"] < pos["position"]   # NUIO3 false alarm
    assert vel["position"] is not None                                         # NUIO1 dead-reckons f_s2
    errs = estimate_errors(fdei, FDEI_RUNS.index(SENSORS))
    assert errs["position_mm"] > 10.0 and errs["pressure_bar"] > 2.0


def test_dseso_error_is_fault_dominated(tracking):
    """Table 6.1: DSESO ≈ 17.19 / 17.21 mm RMS, i.e. the RMS of f_s1 over 25 s (docs/model.md §6.3)."""
    res = tracking["dseso"]
    for r in (0, 1):
        e = tracking_errors(res, r)
        f1 = res["truth_position_sensor_fault_m"][r] * 1e3
        assert e["rms_error_mm"] == pytest.approx(17.2, abs=0.3)
        assert e["rms_error_mm"] == pytest.approx(np.sqrt(np.mean(f1 ** 2)), rel=0.03)
    assert 15.0 < tracking_errors(res, 2)["rms_error_mm"] < 19.0          # all three faults


def test_ordering_with_position_fault(tracking):
    """proposed < DSNUIO < DSESO in cases 1 and 2 when only the position sensor is faulty.

    The thesis's DSNUIO << DSESO does not hold in case 1 (≈ 12.6 vs 17.2 mm): without the
    ESOs the friction corrupts NUIO1's velocity estimate and its dead-reckoned position."""
    for r in (0, 1):
        rms = {k: tracking_errors(tracking[k], r)["rms_error_mm"] for k in tracking}
        assert rms["proposed"] < rms["dsnuio"] < rms["dseso"]
        assert 2.5 * rms["proposed"] < rms["dseso"]


def test_literal_configuration_false_alarms_and_fails(tracking):
    """docs/model.md §5.4.8: under the ch6 friction NUIO1 (Design A) false-alarms before the onset, the
    proposed loop switches to a drifting dead-reckoned position, and with all three faults
    its error exceeds the fault-dominated DSESO: the Table-6.1 accuracy does not follow."""
    res = tracking["proposed"]
    assert detection_times(res, 3)["false_alarm_s"]["position"] is not None
    assert tracking_errors(res, 3)["rms_error_mm"] > 1.0
    assert tracking_errors(res, 2)["rms_error_mm"] > tracking_errors(tracking["dseso"], 2)["rms_error_mm"]


@pytest.fixture(scope="module")
def working():
    """The working configuration (mixed bank, calibrated thresholds, w_b at x₃ = 0), ch6
    disturbance: per controller [case1 pos-only, case2 pos-only, case1 all three faults]."""
    mu = calibrate_thresholds()
    gains = working_gains(mu)
    out = {"mu": mu}
    for key in ("proposed", "dsnuio", "dseso"):
        out[key] = simulate([
            scenario(f"ch6-{key}", faults=("position",), reference="ch6-case1", disturbance="ch6", gains=gains),
            scenario(f"ch6-{key}", faults=("position",), reference="ch6-case2", disturbance="ch6", gains=gains),
            scenario(f"ch6-{key}", faults=SENSORS, reference="ch6-case1", disturbance="ch6", gains=gains),
        ], record_interval_s=1e-3)
    return out


def test_working_configuration_tracks_position_fault(working):
    """Calibrated thresholds (1.5 x healthy max under the ch6 friction) and the mixed bank: no
    false alarm, NUIO1 dead-reckons the healthy y₂, and proposed < DSNUIO << DSESO with the
    position fault, in both cases; the proposed loop stays at its healthy level (≈ 1.2 mm)."""
    mu = working["mu"]
    assert mu[0] < 2e-5 and mu[1] < 30e-3 and mu[2] < 1.5e5        # tighter than the thesis's 4 mm / 1.5 bar
    for r in (0, 1):
        rms = {k: tracking_errors(working[k], r)["rms_error_mm"] for k in ("proposed", "dsnuio", "dseso")}
        assert rms["proposed"] < 1.5 and rms["proposed"] < rms["dsnuio"] < rms["dseso"]
        assert 2.0 * rms["dsnuio"] < rms["dseso"]
        d = detection_times(working["proposed"], r)
        assert d["false_alarm_s"]["position"] is None
        assert 5.0 < d["detection_time_s"]["position"] < 5.05
        assert working["proposed"]["position_reconfigured"][r][-1] == 1.0


def test_working_configuration_fails_with_velocity_fault(working):
    """With the velocity fault too, NUIO1 (dead reckoning on y₂) integrates f_s2 and the
    reconfigured loops diverge or do worse than DSESO: no configuration recovers x₁ when the
    position and velocity sensors are both faulty (docs/model.md §5.4.4, §5.4.8)."""
    dseso = tracking_errors(working["dseso"], 2)["rms_error_mm"]
    assert 15.0 < dseso < 19.0
    for key in ("proposed", "dsnuio"):
        e = tracking_errors(working[key], 2)
        assert e["diverged"] or e["rms_error_mm"] > dseso


def test_valve_gain_pressure_option_removes_pressure_bias_limit_cycle():
    """A 5 bar pressure-sensor bias, DSESO, disturbance-free: w_b(y₃, u) in (6.45) and ESO 2
    (literal) ends in a limit cycle; w_b at x₃ = 0 keeps the loop near its healthy level."""
    res = simulate([scenario("ch6-dseso", faults=("pressure",), gains={"valve_gain_pressure": v})
                    for v in ("measured", "zero")], record_interval_s=1e-3)
    assert tracking_errors(res, 0)["rms_error_mm"] > 10.0
    assert tracking_errors(res, 1)["rms_error_mm"] < 3.0


@pytest.fixture(scope="module")
def stored_run():
    """Every sample of a 7 s disturbance-free run with a velocity-sensor fault."""
    sc = scenario_from_dict({"duration_s": 7.0, "controller": "ch6-proposed", "reference": "ch6-case1",
                             "faults": [thesis_fault("velocity")]})
    res = simulate([sc])
    y = np.stack([res["measured_position_m"][0], res["measured_velocity_m_s"][0],
                  res["measured_load_pressure_pa"][0]], axis=1)
    return sc, res, y, res["valve_voltage_v"][0]


def test_offline_replay_equals_loop(stored_run):
    sc, res, y, u = stored_run
    p = sc.controller.parameters(sc.plant, sc.sample_time_s)
    out = nuio_bank_replay(p[OFF_NUIO:N_P], y, u)
    for c, name in enumerate(("position_m", "velocity_m_s", "pressure_pa")):
        np.testing.assert_allclose(out[:, NO_FHAT + c], res[f"nuio_fault_estimate_{name}"][0], rtol=0, atol=1e-12)
    eso = eso_replay(p[OFF_ESO:OFF_NUIO], y, u)
    np.testing.assert_allclose(eso[:, 1], res["eso_phi1_estimate_m_s2"][0], rtol=1e-12, atol=1e-12)


def test_designed_observer_converges(stored_run):
    """A NUIO2 designed by the LMI (form B, a = 20 s⁻¹) recovers a velocity fault on
    disturbance-free data; the known answer is the simulated f_s2."""
    pytest.importorskip("cvxpy")
    from ehadata.observers.nuio_design import design_nuio

    sc, res, y, u = stored_run
    g = design_nuio("velocity", 20.0)
    bank = NuioBank(design="printed", gains={"velocity": g})
    out = nuio_bank_replay(bank.parameters(PlantParameters(), sc.sample_time_s), y, u)
    truth = res["truth_velocity_sensor_fault_m_s"][0]
    k = res.time_s >= 6.0
    err = np.abs(out[k, NO_FHAT + 1] - truth[k])
    assert err.max() < 0.5e-3                  # 0.5 mm/s on a 66 mm/s fault
    assert default_gains("decoupled")["velocity"].decay_rate == 20.0
    # started cold in the middle of the fault (f_hat = 0 against 26 mm/s), the estimate's error
    # falls at least as fast as e^(-a t) with a = 20 /s: LMI designs for a = 2 and 5 /s leave
    # 0.33 and 0.40 mm/s after 0.25 s, above this bound of 0.18 mm/s (this one: 0.06 mm/s)
    k0 = int(np.searchsorted(res.time_s, 5.5))
    cold = np.abs(nuio_bank_replay(bank.parameters(PlantParameters(), sc.sample_time_s), y[k0:], u[k0:])[:, NO_FHAT + 1]
                  - truth[k0:])
    after = int(round(0.25 / sc.sample_time_s))
    assert cold[0] > 20e-3
    assert cold[after] < cold[0] * np.exp(-g.decay_rate * 0.25)


ESTIMATES = ("nuio_fault_estimate_position_m", "nuio_fault_estimate_velocity_m_s", "nuio_fault_estimate_pressure_pa")
RESIDUALS = ("nuio_residual_position", "nuio_residual_velocity", "nuio_residual_pressure")


def test_working_bank_calibration_is_the_thesis_margin_over_its_runs():
    """mu_i = 1.5 x max |f_hat_si| and rho_i = 1.5 x max r_i over the calibration runs, recomputed
    here from the four runs (one seed per reference) with the calibrated gains: no alarm rises on
    them, so their estimates are those of the alarm-free calibration runs [DEF-22], [DEF-23]."""
    cal = calibrate_working_bank(runs_per_reference=1, seed=11)
    mu, rho = cal["thresholds_si"], cal["isolation_thresholds"]
    gains = working_gains(mu, rho)
    fmax, rmax = np.zeros(3), np.zeros(3)
    for ctrl in ("ch6-proposed", "ch6-dsnuio"):
        res = simulate([scenario_from_dict({"duration_s": 25.0, "controller": ctrl, "reference": ref, "seed": 11,
                                            "sensors": "realistic", "disturbance": "ch6", "gains": gains})
                        for ref in ("ch6-case1", "ch6-case2")], record_interval_s=1e-3)
        for r in range(2):
            assert all(res[f"nuio_alarm_{s}"][r].max() == 0 for s in SENSORS)
            fmax = np.maximum(fmax, [np.abs(res[e][r]).max() for e in ESTIMATES])
            rmax = np.maximum(rmax, [res[e][r].max() for e in RESIDUALS])
    np.testing.assert_allclose(mu, 1.5 * fmax, rtol=1e-12)
    np.testing.assert_allclose(rho, np.maximum(1.5 * rmax, 1e-6), rtol=1e-12)
    assert rho[0] == 1e-6                       # Design B's NUIO1 has no innovation
    # the noise (0.5 mm/s on y2, dead-reckoned by NUIO1) sets mu above the noise-free 0.0074 mm
    assert 2e-5 < mu[0] < 4e-3 and mu[1] < 30e-3 and mu[2] < 1.5e5


def test_ch6_campaign_carries_the_calibrated_bank():
    """generators/ch6_sensor.toml's thresholds are calibrate_working_bank()'s (64 runs)."""
    gains = load_campaign(Path(__file__).parents[2] / "generators" / "ch6_sensor.toml").base["gains"]
    cal = calibrate_working_bank()
    np.testing.assert_allclose([gains["position_threshold_m"], gains["velocity_threshold_m_s"],
                                gains["pressure_threshold_pa"]], cal["thresholds_si"], rtol=1e-6)
    np.testing.assert_allclose([gains["isolation_threshold_position"], gains["isolation_threshold_velocity"],
                                gains["isolation_threshold_pressure"]], cal["isolation_thresholds"], rtol=1e-6)
