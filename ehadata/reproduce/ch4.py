"""Chapter 4: Table 4.1 (simulation) and the FDTDE detection of Figure 4.3 (docs/model.md §6.1, §7).

Scenarios (docs/model.md §7): C4-S1, the healthy tracking of ``20 sin(0.2 pi t - pi/2)`` mm over 30 s,
and C4-S2, the same with the internal-leakage fault ``C_t0 = 2.5e-8``, ``alpha = 10 /s``,
``T_m = 6 s`` [RES-24], for the PID, BCTDE and proposed controllers, with a disturbance preset
(``light`` by default: the thesis does not state its disturbances, docs/model.md §6.1).

Metrics: RMS tracking error (4.32) over the whole 30 s [mm] and RMS command [V]; the FDTDE
threshold of each controller is set by the calibration rule of §4.3.2 on its own healthy run
(:func:`calibrate_fdtde`), and the detection time is the first alarm at or after the onset
(an alarm before it is a false alarm and is reported as such).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ehadata.reproduce import rms
from ehadata.scenario import scenario_from_dict
from ehadata.simulation import simulate

#: Table 4.1 of the thesis (simulation): RMS error [mm] and RMS command [V].
THESIS = {
    "healthy": {"pid": {"rms_error_mm": 0.6031, "rms_u_v": 1.4671},
                "bctde": {"rms_error_mm": 0.0410, "rms_u_v": 1.4464},
                "proposed": {"rms_error_mm": 0.0229, "rms_u_v": 1.3527}},
    "leakage": {"pid": {"rms_error_mm": 0.8301, "rms_u_v": 2.0179},
                "bctde": {"rms_error_mm": 0.3812, "rms_u_v": 1.9940},
                "proposed": {"rms_error_mm": 0.1824, "rms_u_v": 1.9776}},
}
CONTROLLERS = {"pid": "ch4-pid", "bctde": "ch4-bctde", "proposed": "ch4-proposed"}
DURATION_S = 30.0
ONSET_S = 6.0
LEAKAGE = {"kind": "leakage", "ct0": 2.5e-8, "alpha_per_s": 10.0, "onset_s": ONSET_S}
#: Margin of the calibration rule mu = margin * max |delta_hat| over t in [arm, T] (§4.3.2, [DEF-18]).
CALIBRATION_MARGIN = 1.5


def scenario(controller: str, *, fault: bool, disturbance: str = "light", gains: dict | None = None):
    """C4-S1 (``fault=False``) or C4-S2 for one chapter-4 controller (scenario name)."""
    d = {"duration_s": DURATION_S, "controller": controller, "disturbance": disturbance, "reference": "ch4"}
    if gains:
        d["gains"] = dict(gains)
    if fault:
        d["faults"] = [dict(LEAKAGE)]
    return scenario_from_dict(d, source="C4-S2" if fault else "C4-S1")


def calibrate_fdtde(controller: str = "ch4-proposed", *, disturbance: str = "light",
                    margin: float = CALIBRATION_MARGIN, gains: dict | None = None) -> float:
    """The thesis's threshold rule: ``mu = margin * max |delta_hat|`` on the healthy run C4-S1.

    The maximum is taken over ``t >= fdtde_arm_s`` (the start-up transient is excluded,
    [DEF-18]). Returns mu [m/s^3].
    """
    sc = scenario(controller, fault=False, disturbance=disturbance, gains=gains)
    res = simulate(sc, groups={"diagnoser"})
    m = res.time_s >= sc.controller.fdtde_arm_s
    return float(margin * np.max(np.abs(res["tde_residual_m_s3"][0][m])))


def reproduce(*, plots_dir: Path | None = None, progress=print, disturbance: str = "light") -> dict:
    """Run C4-S1 and C4-S2 for the three controllers; return Table 4.1 and the FDTDE results.

    Returns
    -------
    dict
        ``{"healthy"|"leakage": {"pid"|"bctde"|"proposed": {"rms_error_mm", "rms_u_v",
        "detection_time_s", "false_alarm", "fdtde_threshold_m_s3", "residual_jump"}},
        "disturbance": preset}``. ``detection_time_s`` is None without an alarm;
        ``residual_jump`` is max |delta_hat| over [T_m, T_m + 1 s] over its max on [arm, T_m).
    """
    out: dict = {"disturbance": disturbance, "healthy": {}, "leakage": {}}
    traces = {}
    for key, name in CONTROLLERS.items():
        mu = calibrate_fdtde(name, disturbance=disturbance)
        progress(f"ch4 {key}: FDTDE threshold {mu:.4g} m/s^3 (calibrated on C4-S1, {disturbance})")
        scs = [scenario(name, fault=f, disturbance=disturbance, gains={"fdtde_threshold_m_s3": mu})
               for f in (False, True)]
        res = simulate(scs)
        t = res.time_s
        arm = scs[0].controller.fdtde_arm_s
        for i, case in enumerate(("healthy", "leakage")):
            e = res["reference_position_m"][i] - res["position_m"][i]
            alarm = res["fdtde_alarm"][i] > 0.5
            delta = np.abs(res["tde_residual_m_s3"][i])
            first = float(t[np.argmax(alarm)]) if alarm.any() else None
            before = delta[(t >= arm) & (t < ONSET_S)].max()
            after = delta[(t >= ONSET_S) & (t < ONSET_S + 1.0)].max()
            out[case][key] = {
                "rms_error_mm": rms(e) * 1e3,
                "rms_u_v": rms(res["valve_voltage_v"][i]),
                "detection_time_s": first,
                "false_alarm": bool(first is not None and (case == "healthy" or first < ONSET_S)),
                "fdtde_threshold_m_s3": mu,
                "residual_jump": float(after / before),
                "diverged": bool(res.status[i]),
            }
            traces[(case, key)] = (t, delta, mu)
        progress(f"ch4 {key}: RMS error {out['healthy'][key]['rms_error_mm']:.4f} / "
                 f"{out['leakage'][key]['rms_error_mm']:.4f} mm (healthy / leakage)")
    if plots_dir is not None:
        out["plots"] = [str(p) for p in _plot(traces, Path(plots_dir))]
    return out


def format_table(results: dict) -> str:
    """Table 4.1 with our values beside the thesis's, then the FDTDE detection."""
    lines = [f"Chapter 4, Table 4.1 (ours with the '{results['disturbance']}' disturbance preset; "
             "thesis in brackets)",
             f"{'scenario':10s} {'controller':10s} {'RMS e [mm]':>22s} {'RMS u [V]':>20s} {'detection [s]':>14s}"]
    for case in ("healthy", "leakage"):
        for key in CONTROLLERS:
            r = results[case][key]
            th = THESIS[case][key]
            det = "-" if r["detection_time_s"] is None else f"{r['detection_time_s']:.4f}"
            if r["false_alarm"]:
                det += " (false)"
            lines.append(f"{case:10s} {key:10s} {r['rms_error_mm']:10.4f} ({th['rms_error_mm']:.4f})"
                         f" {r['rms_u_v']:10.4f} ({th['rms_u_v']:.4f}) {det:>14s}")
    lines.append(f"fault onset T_m = {ONSET_S} s; thresholds by the calibration rule "
                 f"({CALIBRATION_MARGIN} x healthy max |delta_hat| over t >= 1 s)")
    return "\n".join(lines)


def _plot(traces: dict, plots_dir: Path) -> list[Path]:
    """Figure 4.3 style: |delta_hat| against the threshold, healthy and faulty, per controller."""
    from matplotlib.figure import Figure  # no pyplot: the caller's backend stays as it is

    plots_dir.mkdir(parents=True, exist_ok=True)
    fig = Figure(figsize=(8, 2.6 * len(CONTROLLERS)), layout="tight")
    axes = fig.subplots(len(CONTROLLERS), 1, sharex=True)
    for ax, key in zip(axes, CONTROLLERS):
        for case, colour in (("leakage", "tab:red"), ("healthy", "tab:blue")):  # healthy on top
            t, delta, mu = traces[(case, key)]
            ax.semilogy(t, np.maximum(delta, 1e-3), color=colour, lw=0.6, label=f"|delta_hat| {case}")
        ax.axhline(mu, color="k", ls="--", lw=1.0, label=f"threshold mu = {mu:.3g}")
        ax.axvline(ONSET_S, color="grey", ls=":", lw=1.0)
        ax.set_ylabel("|delta_hat| [m/s^3]")
        ax.set_title(f"FDTDE residual, {key}")
        ax.legend(loc="lower right", fontsize=7)
    axes[-1].set_xlabel("time [s]")
    path = plots_dir / "ch4_fdtde.png"
    fig.savefig(path, dpi=120)
    return [path]
