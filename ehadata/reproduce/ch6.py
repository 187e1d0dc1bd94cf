"""Reproduction of chapter 6: NUIO bank FDEI (Figs. 6.3-6.6, Remark 6.5) and Table 6.1.

Settings (docs/model.md §4.3, §6.3, §7): 25 s runs [DEF-14], sensor faults at 5 s with the profiles of
§6.5.2 (d_s = -1; θ₁ = 20 + 5 sin πt mm/s, θ₂ = -70 + 10 saw(πt) mm/s², θ₃ = 5 bar/s)
[DEF-15]; FDEI runs disturbance-free (C6-FD-*), tracking runs with the ``ch6`` disturbance
preset (friction 10x₂ + 50 tanh(x₂/1e-3) N, light Q_Li and parameter mismatch) and all three
sensor faults (C6-C1, C6-C2); case 3 with the ``ch6case3`` preset (C6-C3). Controllers at
their default sample time (1e-4 s), NUIO Design A (printed gains).

Errors are true position minus reference (chapter-6 sign), RMS over the whole run as (4.32),
in mm. Detection time is the first sample at which the alarm is 1 (docs/model.md §8).

:func:`reproduce` returns a JSON-ready dict; :func:`format_table` prints ours beside the
thesis. Variants that docs/model.md §5.4.8 (iii) asks to make configurable are reported under
``"variants"``.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ehadata.errors import bad_value
from ehadata.reproduce import rms
from ehadata.scenario import scenario_from_dict
from ehadata.simulation import simulate

#: The thesis's chapter-6 numbers: Table 6.1, Remark 6.5 and the case-3 text.
THESIS = {
    "case1": {"proposed": {"rms_error_mm": 0.046, "max_error_mm": 0.5087},
              "dsnuio": {"rms_error_mm": 0.1337, "max_error_mm": 0.5336},
              "dseso": {"rms_error_mm": 17.1859, "max_error_mm": 20.5805}},
    "case2": {"proposed": {"rms_error_mm": 0.0179, "max_error_mm": 0.4843},
              "dsnuio": {"rms_error_mm": 0.0466, "max_error_mm": 0.4916},
              "dseso": {"rms_error_mm": 17.2089, "max_error_mm": 21.5574}},
    "case3": {"proposed": {"max_error_mm": 0.5324}, "dsnuio": {"max_error_mm": 0.4655}},
    "detection_time_s": {"position": 5.26, "velocity": 5.55, "pressure": 5.37},
}

SENSORS = ("position", "velocity", "pressure")
CONTROLLERS = {"proposed": "ch6-proposed", "dsnuio": "ch6-dsnuio", "dseso": "ch6-dseso"}
CASES = {"case1": "ch6-case1", "case2": "ch6-case2"}
DURATION_S = 25.0
ONSET_S = 5.0
RECORD_S = 1e-3

_ALARMS = tuple(f"nuio_alarm_{s}" for s in SENSORS)
_ESTIMATES = ("nuio_fault_estimate_position_m", "nuio_fault_estimate_velocity_m_s",
              "nuio_fault_estimate_pressure_pa")
_TRUTH = ("truth_position_sensor_fault_m", "truth_velocity_sensor_fault_m_s",
          "truth_pressure_sensor_fault_pa")
_RESIDUALS = tuple(f"nuio_residual_{s}" for s in SENSORS)
#: Display scale SI -> thesis units (mm, mm/s, bar) and unit names.
_DISPLAY = ((1e3, "mm"), (1e3, "mm/s"), (1e-5, "bar"))


def thesis_fault(sensor: str, onset_s: float = ONSET_S) -> dict:
    """The §6.5.2 sensor-fault profile of one sensor as a ``[[faults]]`` table (SI)."""
    theta = {
        "position": {"kind": "sine", "offset": 20e-3, "amplitude": 5e-3, "frequency_hz": 0.5},
        "velocity": {"kind": "sawtooth", "offset": -70e-3, "amplitude": 10e-3, "frequency_hz": 0.5},
        "pressure": {"kind": "constant", "offset": 5e5},
    }[sensor]
    return {"kind": f"sensor_{sensor}", "onset_s": onset_s, "d_s_per_s": -1.0, "theta": theta}


def scenario(controller: str, *, faults=SENSORS, reference: str = "ch6-case1",
             disturbance: str = "ideal", gains: dict | None = None):
    """A chapter-6 run: 25 s, the §6.5.2 faults of ``faults`` at 5 s."""
    table = {"duration_s": DURATION_S, "controller": controller, "reference": reference,
             "disturbance": disturbance, "faults": [thesis_fault(s) for s in faults]}
    if gains:
        table["gains"] = dict(gains)
    return scenario_from_dict(table)


def tracking_errors(res, run: int) -> dict:
    """RMS (4.32) and max |e| of e = x₁ - x₁d over the whole run, mm."""
    e = (res["position_m"][run] - res["reference_position_m"][run]) * 1e3
    if res.status[run] != 0 or not np.all(np.isfinite(e)):
        return {"rms_error_mm": math.nan, "max_error_mm": math.nan, "diverged": True}
    return {"rms_error_mm": rms(e), "max_error_mm": float(np.max(np.abs(e))),
            "diverged": False}


def detection_times(res, run: int, onset_s: float = ONSET_S) -> dict:
    """First alarm time at or after the onset per sensor (None = never), and false alarms before it."""
    t = res.time_s
    out, false = {}, {}
    for sensor, name in zip(SENSORS, _ALARMS):
        a = res[name][run]
        after = np.flatnonzero((a > 0) & (t >= onset_s))
        before = np.flatnonzero((a > 0) & (t < onset_s))
        out[sensor] = float(t[after[0]]) if after.size else None
        false[sensor] = float(t[before[0]]) if before.size else None
    return {"detection_time_s": out, "false_alarm_s": false}


def estimate_errors(res, run: int, t0: float = 8.0) -> dict:
    """Max |f̂_si - f_si| over t ≥ t0 per sensor, in thesis units (mm, mm/s, bar)."""
    k = res.time_s >= t0
    out = {}
    for sensor, est, tru, (scale, unit) in zip(SENSORS, _ESTIMATES, _TRUTH, _DISPLAY):
        err = np.abs(res[est][run][k] - res[tru][run][k]) * scale
        out[f"{sensor}_{unit.replace('/', '_per_')}"] = float(np.nanmax(err))
    return out


def calibrate_isolation(*, nuio_design: str = "printed", factor: float = 1.5) -> tuple[float, float, float]:
    """ρ_i = factor x max healthy r_i on the disturbance-free case-1 run [DEF-23].

    Returns
    -------
    tuple of 3 float
        ρ for NUIO1, NUIO2, NUIO3 (dimensionless), each at least 1e-6.
    """
    res = simulate([scenario("ch6-proposed", faults=(), gains={"nuio_design": nuio_design})],
                   record_interval_s=RECORD_S)
    return tuple(max(1e-6, factor * float(np.max(res[r][0]))) for r in _RESIDUALS)


_OFF = {"position_threshold_m": 1.0, "velocity_threshold_m_s": 1.0, "pressure_threshold_pa": 1e7}
#: Controllers whose healthy runs calibrate the working bank (DSESO equals the proposed loop
#: while no alarm rises, so it adds nothing to a calibration with the alarms disabled).
_CALIBRATION_CONTROLLERS = ("ch6-proposed", "ch6-dsnuio")


def _calibration_runs(gains: dict, *, disturbance: str, sensors: str, runs_per_reference: int, seed: int):
    """Healthy 25 s runs of the calibration set, one result per controller of
    :data:`_CALIBRATION_CONTROLLERS`: references of cases 1 and 2, ``runs_per_reference``
    noise seeds ``seed, seed + 1, ...`` each."""
    if isinstance(runs_per_reference, bool) or not isinstance(runs_per_reference, int) or runs_per_reference < 1:
        raise bad_value("runs_per_reference", "an integer >= 1", runs_per_reference)
    for ctrl in _CALIBRATION_CONTROLLERS:
        scs = []
        for ref in CASES.values():
            for k in range(runs_per_reference):
                table = {"duration_s": DURATION_S, "controller": ctrl, "reference": ref,
                         "disturbance": disturbance, "sensors": sensors, "seed": seed + k, "gains": gains}
                scs.append(scenario_from_dict(table, source="ch6 bank calibration"))
        yield simulate(scs, record_interval_s=RECORD_S)


def calibrate_thresholds(*, nuio_design: str = "mixed", factor: float = 1.5,
                         disturbance: str = "ch6") -> tuple[float, float, float]:
    """μ_i = factor x max healthy |f̂_si| [DEF-22], the calibration rule of docs/model.md §5.4.9.

    Healthy 25 s runs with ``disturbance`` of ch6-proposed and ch6-dsnuio, references of cases
    1 and 2, alarms disabled (so the loops never reconfigure); the maximum is over the four runs.

    Returns
    -------
    tuple of 3 float
        μ₁ [m], μ₂ [m/s], μ₃ [Pa].
    """
    return _max_estimates({"nuio_design": nuio_design, **_OFF}, factor=factor, disturbance=disturbance,
                          sensors="ideal", runs_per_reference=1, seed=0)


def _max_estimates(gains: dict, *, factor: float, **runs) -> tuple[float, float, float]:
    mx = np.zeros(3)
    for res in _calibration_runs(gains, **runs):
        for r in range(res.n_runs):
            mx = np.maximum(mx, [float(np.nanmax(np.abs(res[e][r]))) for e in _ESTIMATES])
    return tuple(float(factor * m) for m in mx)


def calibrate_working_bank(*, sensors: str = "realistic", runs_per_reference: int = 16, seed: int = 7000,
                           factor: float = 1.5, disturbance: str = "ch6") -> dict:
    """Thresholds μ_i and isolation thresholds ρ_i of :func:`working_gains` for ``sensors``.

    The calibration rule of [DEF-22] and [DEF-23] (factor x the healthy maximum) on the runs of
    the working configuration itself: healthy 25 s runs of ch6-proposed and ch6-dsnuio with
    ``disturbance`` and ``sensors``, references of cases 1 and 2, ``runs_per_reference`` noise
    seeds ``seed, seed + 1, ...`` each (so 4 x ``runs_per_reference`` runs):

    1. μ_i = factor x max |f̂_si| with the alarms disabled (the loops never reconfigure), over
       every run and every sample from t = 0 (the in-loop bank has no arming time);
    2. ρ_i = factor x max r_i with those μ (the innovations are weighted by W_y = diag(1/μ),
       so ρ follows μ; no alarm rises on these runs by construction), at least 1e-6: Design
       B's NUIO1 has no innovation (r₁ ≡ 0), so ρ₁ is the floor and NUIO1 is always
       consistent with the data.

    Returns
    -------
    dict
        ``{"thresholds_si": (μ₁ [m], μ₂ [m/s], μ₃ [Pa]), "isolation_thresholds": (ρ₁, ρ₂, ρ₃)}``.
    """
    runs = {"disturbance": disturbance, "sensors": sensors, "runs_per_reference": runs_per_reference, "seed": seed}
    mu = _max_estimates({**working_gains((1.0, 1.0, 1.0)), **_OFF}, factor=factor, **runs)
    mx = np.zeros(3)
    for res in _calibration_runs(working_gains(mu), **runs):
        for r in range(res.n_runs):
            mx = np.maximum(mx, [float(np.nanmax(res[name][r])) for name in _RESIDUALS])
    rho = tuple(max(1e-6, float(factor * m)) for m in mx)
    return {"thresholds_si": mu, "isolation_thresholds": rho}


def working_gains(thresholds: tuple[float, float, float] | None = None,
                  isolation_thresholds: tuple[float, float, float] | None = None) -> dict:
    """The reconfigurable configuration that works with a position(-and-pressure) fault.

    Mixed NUIO bank (Design B for NUIO1 and NUIO3, A for NUIO2), thresholds by the
    calibration rule on healthy ``ch6`` runs (:func:`calibrate_thresholds`), and w_b(x₃, u)
    evaluated at x₃ = 0 in (6.45) and ESO 2, so that a pressure-sensor bias does not enter the
    valve gain. Reconfiguration stays the thesis's: latched on the position alarm. With
    ``isolation_thresholds`` (:func:`calibrate_working_bank`) the gains also set ρ_i.
    """
    mu = calibrate_thresholds() if thresholds is None else thresholds
    gains = {"nuio_design": "mixed", "position_threshold_m": mu[0], "velocity_threshold_m_s": mu[1],
             "pressure_threshold_pa": mu[2], "valve_gain_pressure": "zero"}
    if isolation_thresholds is not None:
        rho = isolation_thresholds
        gains.update({"isolation_threshold_position": rho[0], "isolation_threshold_velocity": rho[1],
                      "isolation_threshold_pressure": rho[2]})
    return gains


#: Fault sets of the working-configuration runs.
WORKING_FAULTS = {"position": ("position",), "position+pressure": ("position", "pressure"), "all": SENSORS}


def _working(progress) -> dict:
    mu = calibrate_thresholds()
    gains = working_gains(mu)
    out: dict = {"thresholds_si": list(mu), "gains": gains}
    for key, ctrl in CONTROLLERS.items():
        labels = [(f, c) for f in WORKING_FAULTS for c in CASES]
        res = simulate([scenario(ctrl, faults=WORKING_FAULTS[f], reference=CASES[c], disturbance="ch6",
                                 gains=gains) for f, c in labels], record_interval_s=RECORD_S)
        for r, (f, c) in enumerate(labels):
            errs = tracking_errors(res, r)
            errs["detection"] = detection_times(res, r)
            out.setdefault(f, {}).setdefault(c, {})[key] = errs
        progress(f"  working {key}: " + ", ".join(
            f"{f} {c} {_fmt(out[f][c][key]['rms_error_mm'])} mm" for f, c in labels))
    # a 5 bar pressure-sensor bias alone, DSESO, disturbance-free: w_b at y₃ (literal) or 0
    res = simulate([scenario("ch6-dseso", faults=("pressure",), gains={"valve_gain_pressure": v})
                    for v in ("measured", "nuio", "zero")], record_interval_s=RECORD_S)
    out["pressure_bias_dseso"] = {v: tracking_errors(res, r) for r, v in enumerate(("measured", "nuio", "zero"))}
    return out


def _isolation_summary(res, run: int, onset_s: float = ONSET_S) -> dict:
    """Fraction of post-onset samples per isolated class (0 none, 1-3 sensor, 4 multiple)."""
    cls = res["nuio_isolated_class"][run][res.time_s >= onset_s]
    cls = cls[np.isfinite(cls)]
    return {str(int(c)): float(np.mean(cls == c)) for c in range(5)}


def _fdei(progress, gains) -> tuple[dict, object, list]:
    labels = [("position",), ("velocity",), ("pressure",), SENSORS, ()]
    res = simulate([scenario("ch6-proposed", faults=f, gains=gains) for f in labels],
                   record_interval_s=RECORD_S)
    out = {}
    for r, f in enumerate(labels):
        key = "+".join(f) if f else "healthy"
        out[key] = {**detection_times(res, r), "estimate_error_after_8s": estimate_errors(res, r),
                    "isolated_class_fraction": _isolation_summary(res, r)}
        progress(f"  FDEI {key}: detection {out[key]['detection_time_s']}")
    return out, res, labels


def reproduce(*, plots_dir=None, progress=print) -> dict:
    """Run every chapter-6 experiment and return the results (JSON-ready).

    Parameters
    ----------
    plots_dir : path, optional
        Write Figs. 6.3-6.7 style PNGs there (matplotlib).
    progress : callable
        Called with one line per stage.

    Returns
    -------
    dict
        ``case1``/``case2`` -> controller -> ``rms_error_mm``, ``max_error_mm``;
        ``detection_time_s`` (simultaneous-fault FDEI run) per sensor; ``fdei`` (every FDEI
        run), ``case3``, ``variants``, ``settings``.
    """
    progress("chapter 6: FDEI runs (disturbance-free, case-1 reference, Design A)")
    rho = calibrate_isolation()
    gains_a = {"isolation_threshold_position": rho[0], "isolation_threshold_velocity": rho[1],
               "isolation_threshold_pressure": rho[2]}
    fdei, fdei_res, fdei_labels = _fdei(progress, gains_a)
    results: dict = {"settings": {"duration_s": DURATION_S, "onset_s": ONSET_S, "nuio_design": "printed",
                                  "tracking_disturbance": "ch6", "isolation_thresholds": list(rho)}}
    results["detection_time_s"] = fdei["+".join(SENSORS)]["detection_time_s"]
    results["single_fault_detection_time_s"] = {s: fdei[s]["detection_time_s"][s] for s in SENSORS}
    results["fdei"] = fdei

    progress("chapter 6: tracking, cases 1-2 (all three sensor faults, ch6 disturbance)")
    variants_def = {
        "position_fault_only": {"faults": ("position",), "gains": {}},
        "healthy": {"faults": (), "gains": {}},
        "compensated_nuio1_inputs": {"faults": SENSORS, "gains": {"compensate_position_inputs": True}},
        "design_b": {"faults": SENSORS, "gains": {"nuio_design": "decoupled"}},
    }
    tracking_res = {}
    variants: dict = {v: {} for v in variants_def}
    for key, ctrl in CONTROLLERS.items():
        scs, tags = [], []
        for case, ref in CASES.items():
            scs.append(scenario(ctrl, reference=ref, disturbance="ch6"))
            tags.append((case, None))
            for v, spec in variants_def.items():
                scs.append(scenario(ctrl, faults=spec["faults"], reference=ref, disturbance="ch6",
                                    gains=spec["gains"]))
                tags.append((case, v))
        res = simulate(scs, record_interval_s=RECORD_S)
        tracking_res[key] = (res, tags)
        for r, (case, v) in enumerate(tags):
            errs = tracking_errors(res, r)
            errs["detection"] = detection_times(res, r)
            if v is None:
                results.setdefault(case, {})[key] = errs
            else:
                variants[v].setdefault(case, {})[key] = errs
        progress(f"  {key}: " + ", ".join(f"{c} RMS {results[c][key]['rms_error_mm']:.4g} mm"
                                          for c in CASES))
    results["variants"] = variants

    progress("chapter 6: working configuration (mixed bank, calibrated thresholds, w_b at x3 = 0)")
    results["working"] = _working(progress)

    progress("chapter 6: case 3 (ch6case3 disturbance, multistep)")
    results["case3"] = {}
    for key in ("proposed", "dsnuio"):
        res = simulate([scenario(CONTROLLERS[key], reference="ch6-case2", disturbance="ch6case3")],
                       record_interval_s=RECORD_S)
        results["case3"][key] = tracking_errors(res, 0)

    if plots_dir is not None:
        _plots(Path(plots_dir), fdei_res, fdei_labels, tracking_res)
        results["plots_dir"] = str(plots_dir)
    return results


def _plots(out: Path, fdei_res, fdei_labels, tracking_res) -> None:
    from matplotlib.figure import Figure  # no pyplot: the caller's backend stays as it is

    out.mkdir(parents=True, exist_ok=True)
    t = fdei_res.time_s
    mus = (4.0, 30.0, 1.5)
    figs = {("position",): "fig6_3_fdei_position.png", ("velocity",): "fig6_4_fdei_velocity.png",
            ("pressure",): "fig6_5_fdei_pressure.png", SENSORS: "fig6_6_fdei_simultaneous.png"}
    for r, f in enumerate(fdei_labels):
        if f not in figs:
            continue
        fig = Figure(figsize=(11, 8), layout="tight")
        axes = fig.subplots(3, 2, sharex=True)
        for i, sensor in enumerate(SENSORS):
            scale, unit = _DISPLAY[i]
            ax = axes[i, 0]
            ax.plot(t, fdei_res[_TRUTH[i]][r] * scale, "k--", label="fault")
            ax.plot(t, fdei_res[_ESTIMATES[i]][r] * scale, "r", label="NUIO estimate")
            ax.axhline(mus[i], color="g", lw=0.8)
            ax.axhline(-mus[i], color="g", lw=0.8)
            ax.set_ylabel(f"f_s{i + 1} [{unit}]")
            ax.legend(loc="upper left", fontsize=7)
            axes[i, 1].step(t, fdei_res[_ALARMS[i]][r], "b", where="post")
            axes[i, 1].set_ylim(-0.1, 1.1)
            axes[i, 1].set_ylabel(f"{sensor} flag")
        axes[-1, 0].set_xlabel("time [s]")
        axes[-1, 1].set_xlabel("time [s]")
        fig.suptitle(f"FDEI of the NUIO bank, faults: {', '.join(f)} (Design A, disturbance-free)")
        fig.savefig(out / figs[f], dpi=110)
    fig = Figure(figsize=(9, 9), layout="tight")
    axes = fig.subplots(3, 1, sharex=True)
    for key, (res, tags) in tracking_res.items():
        r = tags.index(("case1", None))
        tt = res.time_s
        if key == "proposed":
            axes[0].plot(tt, res["reference_position_m"][r] * 1e3, "k--", label="x1d")
        axes[0].plot(tt, res["position_m"][r] * 1e3, label=key)
        axes[1].plot(tt, (res["position_m"][r] - res["reference_position_m"][r]) * 1e3, label=key)
        axes[2].plot(tt, res["valve_voltage_v"][r], label=key)
    axes[0].set_ylabel("position [mm]")
    axes[1].set_ylabel("error [mm]")
    axes[2].set_ylabel("u [V]")
    axes[2].set_xlabel("time [s]")
    for ax in axes:
        ax.legend(fontsize=7)
    fig.suptitle("Case 1: comparative controllers, all three sensor faults at 5 s (Fig. 6.7 style)")
    fig.savefig(out / "fig6_7_case1_tracking.png", dpi=110)


def _fmt(x) -> str:
    if x is None:
        return "never"
    if isinstance(x, float) and math.isnan(x):
        return "diverged"
    return f"{x:.4g}"


def format_table(results: dict) -> str:
    """Ours beside the thesis: Table 6.1, case 3 and the detection times of Remark 6.5."""
    lines = ["Chapter 6 (Table 6.1; error e = x1 - x1d, mm)", f"{'':18s}{'thesis':>12s}{'ours':>12s}"]
    for case in CASES:
        for key in CONTROLLERS:
            for metric in ("rms_error_mm", "max_error_mm"):
                lines.append(f"{case} {key:8s} {metric[:3]}  {THESIS[case][key][metric]:>10.4g}  "
                             f"{_fmt(results[case][key][metric]):>10s}")
    for key in ("proposed", "dsnuio"):
        lines.append(f"case3 {key:8s} max  {THESIS['case3'][key]['max_error_mm']:>10.4g}  "
                     f"{_fmt(results['case3'][key]['max_error_mm']):>10s}")
    lines.append("Detection times, simultaneous faults at 5 s (Remark 6.5) [s]")
    for s in SENSORS:
        lines.append(f"{s:18s}{THESIS['detection_time_s'][s]:>12.4g}{_fmt(results['detection_time_s'][s]):>12s}"
                     f"   single fault: {_fmt(results['single_fault_detection_time_s'][s])}")
    if "variants" in results:
        lines.append("Variants (docs/model.md §5.4.8 (iii)): RMS error [mm] case1 / case2")
        for v, per_case in results["variants"].items():
            cells = [f"{k} " + "/".join(_fmt(per_case[c][k]["rms_error_mm"]) for c in CASES) for k in CONTROLLERS]
            lines.append(f"  {v}: " + ", ".join(cells))
    if "working" in results:
        w = results["working"]
        mu = w["thresholds_si"]
        lines.append(f"Working configuration (mixed bank, mu = {mu[0] * 1e3:.3g} mm, {mu[1] * 1e3:.3g} mm/s, "
                     f"{mu[2] * 1e-5:.3g} bar; w_b at x3 = 0): RMS / max [mm]")
        for f in WORKING_FAULTS:
            for c in CASES:
                cells = [f"{k} {_fmt(w[f][c][k]['rms_error_mm'])}/{_fmt(w[f][c][k]['max_error_mm'])}"
                         for k in CONTROLLERS]
                lines.append(f"  faults {f:18s} {c}: " + ", ".join(cells))
        lines.append("5 bar pressure bias alone, DSESO, disturbance-free, RMS [mm]: " + ", ".join(
            f"w_b at {v}: {_fmt(e['rms_error_mm'])}" for v, e in w["pressure_bias_dseso"].items()))
    return "\n".join(lines)
