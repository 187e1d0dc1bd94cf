"""Chapter-5 controllers and diagnosers (docs/model.md §4.2, §5.2, §5.3): short closed-loop checks.

All chapter-5 controllers share one compiled kernel, so the simulator is compiled once.
"""

from __future__ import annotations

import numpy as np
import pytest

from ehadata.controllers.ch5 import Ch5C1, Ch5Proposed, Ch5ProposedAsPrinted
from ehadata.errors import ConfigError
from ehadata.observers.ndo import replay
from ehadata.params import PlantParameters
from ehadata.reproduce.ch5 import bounds
from ehadata.scenario import scenario_from_dict
from ehadata.simulation import simulate

def _sc(controller, *, duration_s, disturbance="ideal", faults=(), gains=None):
    return scenario_from_dict({"duration_s": duration_s, "controller": controller, "reference": "ch5",
                               "disturbance": disturbance, "faults": list(faults), "gains": dict(gains or {})})


def _err_mm(res, i, t0, t1):
    t = res.time_s
    m = (t >= t0) & (t < t1)
    e = (res["position_m"][i] - res["reference_position_m"][i])[m] * 1e3
    return float(np.sqrt(np.mean(e * e)))


@pytest.mark.parametrize("controller", ("ch5-proposed", "ch5-c1", "ch5-c2"))
def test_healthy_tracking_within_position_bounds(controller):
    res = simulate(_sc(controller, duration_s=3.0, disturbance="light"))
    assert res.status[0] == 0
    x = res["position_m"][0]
    yu, yl = bounds(res.time_s)
    assert np.all((x < yu) & (x > yl)), "position left the chapter-5 bounds"
    assert res["blf_violation"][0].max() == 0.0
    rms = _err_mm(res, 0, 0.5, 3.0)
    print(f"{controller}: healthy RMS {rms:.4f} mm")
    # C2 (no NDOs, always the chattering law (5.32)) tracks coarsely; the two nominal laws with
    # NDOs track to a fraction of a mm (the as-printed variant fails: see its own test)
    limit = 0.5 if controller in ("ch5-proposed", "ch5-c1") else 15.0
    assert rms < limit


def test_loe_raises_error_of_c1_not_of_proposed():
    loe = [{"kind": "loe", "onset_s": 2.0, "nu_final": 0.4}]
    out = {}
    for name in ("ch5-proposed", "ch5-c1"):
        res = simulate([_sc(name, duration_s=5.0, disturbance="light", faults=loe),
                        _sc(name, duration_s=5.0, disturbance="light")])
        out[name] = (_err_mm(res, 0, 3.0, 5.0), _err_mm(res, 1, 3.0, 5.0))
        if name == "ch5-proposed":
            alarm = res["loe_alarm"][0]
            t_det = res.time_s[np.argmax(alarm > 0)]
            assert alarm.max() == 1.0 and 2.0 <= t_det < 2.6 and res["loe_alarm"][1].max() == 0.0
    print(out)
    (p_f, p_h), (c_f, c_h) = out["ch5-proposed"], out["ch5-c1"]
    assert c_f > 4.0 * c_h            # C1 has no LOE compensation
    assert p_f - p_h < 0.5 * (c_f - c_h)   # the reconfigured law holds the rise down


def test_bias_raises_error_without_the_ndos():
    """The bias fault zeta of (5.1) needs NDO 2: without the observers (C2's structure, here with
    the nominal law so that C2's own chattering does not mask it) the error rises far more.
    (A bias realised as a large leakage, C_t0 = 2.5e-8, is not compensated by NDO 2: its
    sqrt|P_L| flow switches at every reversal faster than L2; see docs/reproduction.md.)"""
    leak = [{"kind": "valve_bias", "onset_s": 1.5, "bias_v": 0.02}]
    rise = {}
    for ndo in (True, False):
        g = {"disturbance_observers": ndo}
        res = simulate([_sc("ch5-proposed", duration_s=3.5, faults=leak, gains=g),
                        _sc("ch5-proposed", duration_s=3.5, gains=g)])
        rise[ndo] = _err_mm(res, 0, 2.0, 3.5) - _err_mm(res, 1, 2.0, 3.5)
        if ndo:
            jump = np.abs(res["ndo_matched_estimate_m_s3"][0] - res["ndo_matched_estimate_m_s3"][1])
            assert jump[res.time_s > 2.0].max() > 1e3    # NDO 2 picks the bias up
    print(rise)
    assert rise[False] > 0.05
    assert rise[False] > 5.0 * abs(rise[True])


def test_as_printed_decision_false_alarms_and_degrades_tracking():
    """Documents docs/model.md §5.3.2 / RES-14: (5.43) on the shadow-run (5.33) flags a healthy run,
    and (5.32) with the thesis's Gamma then tracks badly, leaving the position bounds."""
    light = simulate(_sc("ch5-proposed-as-printed", duration_s=3.0, disturbance="light"))
    yu, yl = bounds(light.time_s)
    x = light["position_m"][0]
    assert not np.all((x < yu) & (x > yl))
    res = simulate(_sc("ch5-proposed-as-printed", duration_s=3.0))
    ref = simulate(_sc("ch5-proposed", duration_s=3.0))
    t = res.time_s
    assert res["loe_alarm"][0].max() == 1.0
    t_fa = t[np.argmax(res["loe_alarm"][0] > 0)]
    assert t_fa < 1.5                                      # right after the arming time
    assert res["loe_estimate_adaptive"][0][-1] < 0.5       # 1/theta_hat has drifted away from 1
    assert ref["loe_alarm"][0].max() == 0.0               # the RLS decision does not
    assert _err_mm(res, 0, 2.0, 3.0) > 20.0 * _err_mm(ref, 0, 2.0, 3.0)


def test_loe_estimate_converges_to_true_nu():
    res = simulate(_sc("ch5-c1", duration_s=3.0, faults=[{"kind": "loe", "onset_s": 1.0, "nu_final": 0.6}]))
    t, nu = res.time_s, res["loe_estimate"][0]
    before = nu[(t > 0.6) & (t < 1.0)]
    after = nu[(t > 2.5)]
    print(before.mean(), after.mean())
    assert np.all(np.abs(before - 1.0) < 0.02)
    assert np.all(np.abs(after - 0.6) < 0.03)


def test_ndo_estimates_constant_load_and_valve_bias():
    load_n, bias_v = 50.0, 0.01
    sc = _sc("ch5-c1", duration_s=2.0, disturbance={"preset": "ideal", "load_offset_n": load_n},
             faults=[{"kind": "valve_bias", "onset_s": 1.0, "bias_v": bias_v}])
    res = simulate(sc)
    t = res.time_s
    nominal = PlantParameters()
    phi1 = res["ndo_mismatched_estimate_m_s2"][0]
    phi2 = res["ndo_matched_estimate_m_s3"][0]
    # mismatched disturbance: -F_ext/m (2.2)
    assert phi1[(t > 0.8) & (t < 1.0)].mean() == pytest.approx(-load_n / nominal.mass_kg, rel=0.05)
    # matched: a valve bias zeta adds g3 zeta to the pressure channel (5.1)-(5.2)
    pl = res["load_pressure_pa"][0][-1]
    g3 = nominal.w_a * nominal.p_a * np.sqrt(nominal.supply_pressure_pa - pl)
    jump = phi2[t > 1.8].mean() - phi2[(t > 0.8) & (t < 1.0)].mean()
    assert jump == pytest.approx(g3 * bias_v, rel=0.1)
    # the offline replay (z2 = z3 = 0) on the recorded signals sees the same constants
    out = replay(res["measured_velocity_m_s"][0], res["measured_load_pressure_pa"][0], res["valve_voltage_v"][0],
                 nominal=nominal, sample_time_s=sc.sample_time_s)
    assert out[(t > 0.8) & (t < 1.0), 0].mean() == pytest.approx(-load_n / nominal.mass_kg, rel=0.05)
    assert out[t > 1.8, 1].mean() - out[(t > 0.8) & (t < 1.0), 1].mean() == pytest.approx(g3 * bias_v, rel=0.1)


@pytest.mark.parametrize("cls, field, value", [
    (Ch5Proposed, "k1_per_s", -1.0), (Ch5Proposed, "o1_s", 0.0), (Ch5C1, "l2_per_s", float("nan")),
    (Ch5Proposed, "decision", "magic"), (Ch5ProposedAsPrinted, "reconfiguration", "none"),
    (Ch5Proposed, "nu_min", 0.0), (Ch5Proposed, "lower_bound_offset_m", 0.03),
])
def test_bad_gains_are_refused_naming_the_field(cls, field, value):
    with pytest.raises(ConfigError, match=f"gains.{field}"):
        cls(**{field: value})


def test_unknown_gain_is_refused_by_the_scenario():
    with pytest.raises(ConfigError, match="gains.k4_per_s"):
        _sc("ch5-proposed", duration_s=1.0, gains={"k4_per_s": 1.0})


def test_ch5_sample_time_default():
    assert _sc("ch5-proposed", duration_s=1.0).sample_time_s == Ch5Proposed.default_sample_time_s == 1e-4
