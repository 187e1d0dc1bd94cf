"""The fixed-step simulator against a tight-tolerance reference integrator (docs/model.md §8, §11)."""

from pathlib import Path

import numpy as np
import pytest

from ehadata.scenario import load_scenario, scenario_from_dict
from ehadata.simulation import simulate
from tests.reference_integrator import radau_open_loop

EXAMPLE = Path(__file__).resolve().parents[1] / "generators" / "examples" / "open_loop_leakage.toml"
#: The window compared: the leakage of the example starts at 0.2 s and, at alpha = 10 /s, reaches
#: 95 % of C_t0 by 0.5 s; the healthy plant is smooth, and in half a period of the 2 Hz valve sine
#: (0.25 s) the rod already travels its full swing.
DURATION_S = {True: 0.5, False: 0.25}


@pytest.mark.parametrize("with_fault, orifice_transition_pa", [(True, None), (True, 0.0), (False, None)],
                         ids=["leakage", "leakage-exact-sqrt", "healthy"])
def test_open_loop_matches_radau(with_fault, orifice_transition_pa):
    """The default steps (the state-dependent leakage step where the leakage is present) within
    0.1 um and 0.1 kPa of Radau, with the package's orifice law and with the thesis's exact
    square root (``orifice_transition_pa = 0``, whose slope at P_L = 0 is unbounded)."""
    sc = load_scenario(EXAMPLE)
    d = {**sc.to_dict(), "duration_s": DURATION_S[with_fault], **({} if with_fault else {"faults": []})}
    if orifice_transition_pa is not None:
        d["plant"] = {**d.get("plant", {}), "orifice_transition_pa": orifice_transition_pa}
    sc = scenario_from_dict(d)
    assert sc.true_plant.orifice_transition_pa == (1e3 if orifice_transition_pa is None else 0.0)
    res = simulate(sc)
    x = np.stack([res["position_m"][0], res["velocity_m_s"][0], res["load_pressure_pa"][0]], axis=1)
    ref = radau_open_loop(sc, res["valve_voltage_v"][0])
    pos_err = np.max(np.abs(x[:, 0] - ref[:, 0]))
    p_err = np.max(np.abs(x[:, 2] - ref[:, 2]))
    print(f"fault={with_fault}, p_tr={sc.true_plant.orifice_transition_pa}: max position error "
          f"{pos_err*1e6:.4f} um, max pressure error {p_err/1e3:.4f} kPa")
    assert pos_err <= 0.1e-6
    assert p_err <= 0.1e3
    if orifice_transition_pa == 0.0:   # the bound can fail: the regular step alone misses it by far
        coarse = simulate(scenario_from_dict({**d, "leakage_plant_step_s": sc.plant_step_s}))
        assert np.max(np.abs(coarse["load_pressure_pa"][0] - ref[:, 2])) > 1e3
    # the comparison is not vacuous: the run moves and builds pressure, and the leakage shows
    assert np.ptp(ref[:, 0]) > 1e-3 and np.max(np.abs(ref[:, 2])) > 5e4
    if with_fault:
        healthy = simulate(scenario_from_dict({**sc.to_dict(), "faults": []}))
        assert np.max(np.abs(healthy["load_pressure_pa"][0] - ref[:, 2])) > 5e3   # 6.8 kPa: 5x the tolerance


def test_chapter4_default_step_along_the_loop_matches_radau():
    """The chapter-4 default plant step (one RK4 step per sample), healthy, fed the chapter-4
    loop's commands: within 0.1 um and 0.1 kPa of Radau, the bound a default step must meet."""
    loop = scenario_from_dict({"duration_s": 0.5, "controller": "ch4-proposed", "disturbance": "light",
                               "reference": "ch4"})
    u = simulate(loop)["valve_voltage_v"][0]
    replay = scenario_from_dict({
        "duration_s": loop.duration_s, "controller": "open-loop", "disturbance": "light",
        "plant_step_s": loop.plant_step_s,
        "valve_voltage": {"kind": "sampled", "time_s": list(np.arange(u.size) * loop.sample_time_s),
                          "voltage_v": list(u)}})
    res = simulate(replay)
    x = np.stack([res["position_m"][0], res["velocity_m_s"][0], res["load_pressure_pa"][0]], axis=1)
    ref = radau_open_loop(replay, res["valve_voltage_v"][0])
    err = np.abs(x - ref).max(axis=0)
    print(f"chapter-4 step {loop.plant_step_s:g} s: {err[0] * 1e6:.4f} um, {err[2] / 1e3:.4f} kPa")
    assert loop.n_substeps == 1
    assert err[0] <= 0.1e-6 and err[2] <= 0.1e3
    assert np.ptp(ref[:, 0]) > 1e-3 and np.max(np.abs(ref[:, 2])) > 1e5   # the rod moves against a load
