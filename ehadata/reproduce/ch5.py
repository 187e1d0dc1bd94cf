"""Chapter 5: the simulated fault schedule of section 5.4 and Figures 5.3-5.6 (docs/model.md §4.2, §6.2).

Scenario C5-SIM (docs/model.md §4.2, §7): reference (5.44) ``10 + 10 sin(pi t - pi/2)`` mm over 40 s;
ideal for 0-10 s, the ``light`` disturbance from 10 s, the leakage (bias) fault
``C_t0 = C_f0 = 1.4e-10``, ``alpha = 10 /s`` from 20 s [DEF-2], and LOE ``nu = 0.4`` from
30 s (the bias persists). Controllers: ``ch5-proposed``, ``ch5-c1``, ``ch5-c2`` with the
package gains, the same with the thesis's k3 = 25, L2 = 65 ("thesis gains"), and
``ch5-proposed-as-printed``. A 10-s run with no disturbance at all checks the
"~0.01 mm in ideal conditions" of docs/model.md §6.2 (the platform applies the ``light`` parameter mismatch from
t = 0, so the first 10 s of C5-SIM are not disturbance-free).

Metrics: RMS (4.32) and max |e| over the whole run and per phase [mm]; the LOE detection
time (first ``loe_alarm`` at or after 30 s; an alarm before is reported as a false alarm);
the bias detection time from the NDO-2 residual (docs/model.md §5.2 [DEF-19]: threshold 1.5 x the
healthy maximum of ``|r_zeta|`` measured on the fault-free twin run over [20, 40) s, the
reference window being [18, 20) s); whether the position left the bounds y_l < y < y_u.

The thesis prints no simulation numbers (Figure 5.6 is a bar chart); its experimental
numbers are in :data:`THESIS` for the record (our simulation cannot reproduce a rig).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ehadata.reproduce import rms
from ehadata.scenario import scenario_from_dict
from ehadata.simulation import simulate

#: The thesis's chapter-5 numbers (section 5.5.2, experiments; the simulation results are only
#: plotted, Figure 5.6). ``None`` = not stated.
THESIS = {
    "simulation": {"proposed": {"rms_error_mm": None, "max_error_mm": None},
                   "c1": {"rms_error_mm": None, "max_error_mm": None},
                   "c2": {"rms_error_mm": None, "max_error_mm": None},
                   "ordering": "proposed < C2, C1 (Figure 5.6)",
                   "nominal_ideal_rms_mm": 0.01},
    "experiment1": {"proposed": {"rms_error_mm": 0.2634, "max_error_mm": 0.8854}},
    "experiment2": {"improvement_vs_c1_pct": 87.0, "improvement_vs_c2_pct": 66.0},
    "loe_threshold": 0.05,
}
CONTROLLERS = {"proposed": "ch5-proposed", "c1": "ch5-c1", "c2": "ch5-c2"}
AS_PRINTED = "ch5-proposed-as-printed"
THESIS_GAINS = {"k3_per_s": 25.0, "l2_per_s": 65.0}
DURATION_S = 40.0
DISTURBANCE_START_S = 10.0
LEAK_ONSET_S = 20.0
LOE_ONSET_S = 30.0
PHASES = {"ideal": (1.0, 10.0), "disturbance": (10.0, 20.0), "bias": (20.0, 30.0), "loe": (30.0, 40.0)}
LEAKAGE = {"kind": "leakage", "onset_s": LEAK_ONSET_S, "ct0": 1.4e-10, "alpha_per_s": 10.0}
LOE = {"kind": "loe", "onset_s": LOE_ONSET_S, "nu_final": 0.4}
#: Bias residual reference window (the last healthy 2 s, docs/model.md §5.2) and threshold margin [DEF-19].
BIAS_WINDOW = (18.0, 20.0)
BIAS_MARGIN = 1.5


def scenario(controller: str, *, faults: bool = True, gains: dict | None = None,
             duration_s: float = DURATION_S, disturbance=None):
    """C5-SIM for one chapter-5 controller (``faults=False``: the fault-free twin)."""
    g = {"bias_reference_start_s": BIAS_WINDOW[0], "bias_reference_end_s": BIAS_WINDOW[1]}
    g.update(gains or {})
    d = {"duration_s": duration_s, "controller": controller, "reference": "ch5",
         "disturbance": disturbance if disturbance is not None else
         {"preset": "light", "start_s": DISTURBANCE_START_S},
         "gains": g}
    if faults:
        d["faults"] = [f for f in (dict(LEAKAGE), dict(LOE)) if f["onset_s"] < duration_s]
    return scenario_from_dict(d, source="C5-SIM" if faults else "C5-SIM-healthy")


def bounds(t):
    """y_u(t), y_l(t) of section 5.4.1 [m]."""
    c = np.cos(np.pi * np.asarray(t) - np.pi)
    return 0.025 + 0.002 * c, -0.005 + 0.002 * c


def _metrics(res, i, healthy=None, hi=None) -> dict:
    t = res.time_s
    x = res["position_m"][i]
    e_mm = (x - res["reference_position_m"][i]) * 1e3
    out = {"rms_error_mm": rms(e_mm), "max_error_mm": float(np.nanmax(np.abs(e_mm))),
           "phases": {}, "diverged": bool(res.status[i] != 0)}
    for name, (a, b) in PHASES.items():
        m = (t >= a) & (t < b)
        out["phases"][name] = {"rms_error_mm": rms(e_mm[m]), "max_error_mm": float(np.nanmax(np.abs(e_mm[m])))}
    yu, yl = bounds(t)
    out["bounds_respected"] = bool(np.all((x < yu) & (x > yl)))
    alarm = res["loe_alarm"][i]
    on = np.flatnonzero(alarm > 0)
    out["loe_false_alarm_s"] = float(t[on[0]]) if on.size and t[on[0]] < LOE_ONSET_S else None
    out["loe_detection_time_s"] = (float(t[on[0]]) if on.size and t[on[0]] >= LOE_ONSET_S else None)
    if out["loe_false_alarm_s"] is not None:
        out["loe_detection_time_s"] = None
    nu = res["loe_estimate"][i]
    m = (t >= LOE_ONSET_S + 2.0)
    out["loe_estimate_mean_after_32s"] = float(np.nanmean(nu[m]))
    if healthy is not None:
        th = BIAS_MARGIN * float(np.nanmax(np.abs(healthy["ndo_bias_residual_m_s3"][hi][t >= LEAK_ONSET_S])))
        r = res["ndo_bias_residual_m_s3"][i]
        hit = np.flatnonzero((t >= LEAK_ONSET_S) & (np.abs(r) > th))
        out["bias_threshold_m_s3"] = th
        out["bias_detection_time_s"] = float(t[hit[0]]) if hit.size else None
    return out


def reproduce(*, plots_dir: Path | None = None, progress=print) -> dict:
    """Run C5-SIM for every chapter-5 controller and return JSON-ready results.

    Returns
    -------
    dict
        ``{"package_gains": {ctrl: metrics}, "thesis_gains": {ctrl: metrics},
        "as_printed": metrics, "ideal_10s": {ctrl: {"rms_error_mm": ...}},
        "improvement_vs_c1_pct": ..., "improvement_vs_c2_pct": ...}`` where metrics holds
        ``rms_error_mm``, ``max_error_mm``, per-phase values, ``loe_detection_time_s``,
        ``bias_detection_time_s`` and ``bounds_respected``.
    """
    results: dict = {"package_gains": {}, "thesis_gains": {}}
    traces = {}
    for label, extra in (("package_gains", {}), ("thesis_gains", THESIS_GAINS)):
        for key, name in CONTROLLERS.items():
            progress(f"ch5: {key} ({label.replace('_', ' ')})")
            res = simulate([scenario(name, gains=extra), scenario(name, gains=extra, faults=False)])
            results[label][key] = _metrics(res, 0, healthy=res, hi=1)
            if label == "package_gains":
                traces[key] = res
    progress("ch5: proposed as printed")
    res = simulate([scenario(AS_PRINTED), scenario(AS_PRINTED, faults=False)])
    results["as_printed"] = _metrics(res, 0, healthy=res, hi=1)
    traces["as_printed"] = res
    results["ideal_10s"] = {}
    for key, name in CONTROLLERS.items():
        res = simulate(scenario(name, faults=False, duration_s=10.0, disturbance="ideal"))
        m = res.time_s >= 1.0
        e = (res["position_m"][0] - res["reference_position_m"][0])[m] * 1e3
        results["ideal_10s"][key] = {"rms_error_mm": rms(e)}
    pg = results["package_gains"]
    for other in ("c1", "c2"):
        results[f"improvement_vs_{other}_pct"] = 100.0 * (1.0 - pg["proposed"]["rms_error_mm"] / pg[other]["rms_error_mm"])
    if plots_dir is not None:
        results["plots"] = [str(p) for p in _plot(traces, Path(plots_dir))]
    return results


def _f(v, fmt="{:.4f}"):
    return "-" if v is None or (isinstance(v, float) and math.isnan(v)) else fmt.format(v)


def format_table(results: dict) -> str:
    """Our chapter-5 numbers beside the thesis's."""
    lines = ["Chapter 5, C5-SIM (40 s; light from 10 s, leakage C_f0 from 20 s, nu = 0.4 from 30 s)",
             "RMS |e| [mm] per phase (ideal 1-10 / dist 10-20 / bias 20-30 / LOE 30-40), whole run, max",
             f"{'controller':28s} {'ideal':>8s} {'dist':>8s} {'bias':>8s} {'LOE':>8s} {'RMS':>8s} {'max':>8s}"
             f" {'LOE det [s]':>12s} {'bias det [s]':>12s} bounds"]
    rows = [(f"{k} (package gains)", v) for k, v in results["package_gains"].items()]
    rows += [(f"{k} (thesis k3, L2)", v) for k, v in results["thesis_gains"].items()]
    rows.append(("proposed as printed", results["as_printed"]))
    for label, m in rows:
        ph = m["phases"]
        det = _f(m["loe_detection_time_s"], "{:.3f}")
        if m.get("loe_false_alarm_s") is not None:
            det = f"FA {m['loe_false_alarm_s']:.2f}"
        lines.append(f"{label:28s} {_f(ph['ideal']['rms_error_mm']):>8s} {_f(ph['disturbance']['rms_error_mm']):>8s} "
                     f"{_f(ph['bias']['rms_error_mm']):>8s} {_f(ph['loe']['rms_error_mm']):>8s} "
                     f"{_f(m['rms_error_mm']):>8s} {_f(m['max_error_mm']):>8s} {det:>12s} "
                     f"{_f(m.get('bias_detection_time_s'), '{:.3f}'):>12s} {'ok' if m['bounds_respected'] else 'VIOLATED'}")
    lines.append("")
    lines.append("Thesis: simulation results only plotted (Fig. 5.6), ordering proposed best; "
                 "experiment 1 proposed RMS 0.2634 mm, max 0.8854 mm; experiment 2 proposed better "
                 "than C1 / C2 by 87 % / 66 %.")
    lines.append(f"Ours (package gains, whole run): proposed better than C1 / C2 by "
                 f"{results['improvement_vs_c1_pct']:.0f} % / {results['improvement_vs_c2_pct']:.0f} %.")
    ideal = ", ".join(f"{k} {_f(v['rms_error_mm'])}" for k, v in results["ideal_10s"].items())
    lines.append(f"No disturbance, no mismatch, 1-10 s RMS [mm]: {ideal} (thesis: ~0.01 for the nominal loop, docs/model.md §6.2)")
    return "\n".join(lines)


def _plot(traces: dict, plots_dir: Path) -> list[Path]:
    from matplotlib.figure import Figure  # no pyplot: the caller's backend stays as it is

    plots_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    res = traces["proposed"]
    t = res.time_s
    fig = Figure(figsize=(8, 8), layout="tight")
    ax = fig.subplots(3, 1, sharex=True)
    ax[0].plot(t, res["ndo_mismatched_estimate_m_s2"][0], lw=0.8)
    ax[0].set_ylabel("phi1_hat [m/s^2]")
    ax[0].set_title("ch5-proposed: mismatched, matched(+bias) disturbance and LOE estimates (cf. Fig. 5.3)")
    ax[1].plot(t, res["ndo_matched_estimate_m_s3"][0], lw=0.8)
    ax[1].set_ylabel("phi2_hat [m/s^3]")
    ax[2].plot(t, res["loe_estimate"][0], lw=0.8, label="nu_hat (RLS)")
    ax[2].plot(t, 1.0 - res["truth_loss_of_effectiveness"][0], "k--", lw=0.8, label="nu (truth)")
    thr = traces["proposed"].scenarios[0].controller.loe_threshold
    ax[2].axhline(1.0 - thr, color="r", lw=0.6, ls=":", label="1 - T_h")
    ax[2].set_ylim(0.0, 1.2)
    ax[2].set_ylabel("nu [1]")
    ax[2].set_xlabel("t [s]")
    ax[2].legend(loc="lower left", fontsize=8)
    for a in ax:
        for x in (DISTURBANCE_START_S, LEAK_ONSET_S, LOE_ONSET_S):
            a.axvline(x, color="0.7", lw=0.5)
    p = plots_dir / "ch5_fig5_3_estimates.png"
    fig.savefig(p, dpi=110)
    paths.append(p)

    fig = Figure(figsize=(8, 4), layout="tight")
    ax = fig.subplots()
    for key in ("c1", "c2", "proposed"):
        r = traces[key]
        ax.plot(r.time_s, (r["position_m"][0] - r["reference_position_m"][0]) * 1e3, lw=0.7, label=key)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("e [mm]")
    ax.set_title("C5-SIM tracking errors (cf. Fig. 5.5)")
    ax.legend(fontsize=8)
    p = plots_dir / "ch5_fig5_5_errors.png"
    fig.savefig(p, dpi=110)
    paths.append(p)
    return paths


__all__ = ["THESIS", "reproduce", "format_table", "scenario", "bounds"]
