"""Offline replays of the chapter-5 and chapter-6 observers as diagnosers.

Each diagnoser recomputes an in-loop observer from the stored measurements and commands,
with the very step functions the controllers call (so that, on a file recorded at the
controller rate with the in-loop gains, the replay reproduces the stored diagnoser
signals), at the file's recording interval ``T`` and with any gains:

* :class:`NuioReplay` (``nuio-replay``) — the bank of three NUIOs of chapter 6
  (:func:`ehadata.observers.nuio.nuio_bank_update`); channel i scores
  ``|f_hat_si| / mu_i`` (the fault estimate in units of the bank's threshold, so that 1 is
  the thesis's alarm level). Isolating: :meth:`NuioReplay.predict_class` uses the bank's
  innovation-consistency isolation [DEF-23].
* :class:`EsoReplay` (``eso-replay``) — the two ESOs of chapter 6
  (:func:`ehadata.observers.eso.eso_update`); channels ``|phi1_hat|`` and ``|phi2_hat|``,
  each divided by its healthy level learned by :meth:`fit` (a high quantile over the
  healthy training runs from ``arm_s`` on): the healthy disturbances (friction, load) are
  not zero, so the raw estimates have no natural scale.
* :class:`NdoReplay` (``ndo-replay``) — NDO 2 (5.22) and the RLS LOE estimator of chapter 5
  (:func:`ehadata.observers.ndo.ndo2_step`, :func:`~ehadata.observers.ndo.rls_loe_update`);
  channels the bias residual ``|phi2_hat - mean(phi2_hat over the reference window)|``
  (docs/model.md §5.2) and the LOE residual ``1 - nu_hat`` (RES-20, signed: ``nu_hat > 1`` is not a
  fault), each divided by its healthy level learned by :meth:`fit` (a high quantile of the
  channel's absolute value).

Initial states are those of the loop: the NUIOs and ESOs start from the scenario's
noise-free initial measurement (``Scenario.initial_measurement``), NDO 2 and the RLS from
the first stored sample. The command stored at sample k is the one held over
``[t_k, t_k+1)``; at a recording interval coarser than the controller's it stands for the
command over the whole interval.

Sub-stepping. The observers are discrete-time at the controller's sample time and are not
stable at much coarser steps (the NUIO bank's RK4 has poles up to about 1.9e3 1/s with the
printed gains, the ESO and NDO-2 Euler steps poles of 150 and 200 1/s). Each replay
therefore runs at a step of at most ``h``: ``max_step_s`` when given, else
``2 / max |lambda|`` for the NUIOs (RK4) and ``1 / max |lambda|`` for the ESOs and NDO 2
(Euler), ``lambda`` the poles of the run's observer gains
(:func:`ehadata.diagnosers.replay.stable_step_s`). A recorded interval ``T > h`` is split
into ``m = ceil(T / h)`` steps, the measurement interpolated linearly between the two
recorded samples, the recorded command held. At the controller rate, and at any interval
up to ``h`` (1 ms for the printed NUIOs), ``m = 1`` and the replay is the computation it
was before, the loop's own one at the controller rate. A record coarser than the plant's
fastest dynamics (the hydraulic mode near 280 Hz) cannot give back the in-loop observer
exactly: the sub-stepped replay is stable and decides like the controller-rate one, but
its estimates differ where the record does not resolve the signals. A replay whose output
goes non-finite while its inputs are finite raises :class:`~ehadata.errors.NotApplicableError`
naming the run, the time and the step.

Exactness. NUIO, ESO and the RLS estimate ``nu_hat`` depend only on measurements and
commands: their replays equal the stored signals. NDO 2 in the loop is driven also by the
controller's compensated error ``z3`` (the proof's cross term) and by the effectiveness the
model assumes; by default (``ndo_error_feedback="zero"``) the replay uses ``z3 = 0`` (a plain
first-order disturbance observer, applicable to any file), which is *not* the stored
``ndo_matched_estimate_m_s3``. With ``ndo_error_feedback="stored"`` it reads the logged
``z3_m_s2`` and reproduces the in-loop NDO 2 as long as the modelled effectiveness is 1,
i.e. with the default ``reconfiguration = "adaptive-5.32"`` (the certainty-equivalence law
feeds ``nu_hat g3 u`` to NDO 2 after the switch, which is not replayed).
"""

from __future__ import annotations

import dataclasses
import math

import numba as nb
import numpy as np

from ehadata import compilation  # noqa: F401  (interleaves the loops compiled below; see ehadata.compilation)
from ehadata.controllers import Ch5Controller, Ch6Controller
from ehadata.diagnosers.base import Diagnoser
from ehadata.diagnosers.replay import alive as _alive
from ehadata.diagnosers.replay import check_replay_finite, replay_steps, stable_step_s
from ehadata.diagnosers.runs import HEALTHY, Runs
from ehadata.errors import bad_value
from ehadata.observers.eso import ES_PHI1, ES_PHI2, EsoGains, eso_initial_state, eso_parameters, eso_update
from ehadata.observers.ndo import RLS_SIZE, g3, ndo2_step, rls_loe_update
from ehadata.observers.nuio import (N_NUIO_OUT, NO_FHAT, NO_ISO, NP_OBS, OBS_F, OBS_WIDTH, NuioBank,
                                    nuio_bank_initial_state, nuio_bank_update)
from ehadata.params import PlantParameters

MEASURED = ("measured_position_m", "measured_velocity_m_s", "measured_load_pressure_pa")
COMMAND = "valve_voltage_v"
#: Fault classes of the bank's isolated codes 1, 2, 3 (sensor of the NUIO), and code 4.
NUIO_CLASSES = ("sensor_position", "sensor_velocity", "sensor_pressure")
#: The bank's code 4 (several sensors, or none isolable), and the true class of a run with
#: faults on several sensors.
MULTIPLE = "multiple"
#: True class of a faulty run without a sensor fault: the bank, which isolates sensor faults,
#: cannot name it.
ACTUATOR = "actuator"
#: Ground truth of the bank's fault estimates f_hat_s1..3 (sensor faults f_s of (6.2)).
SENSOR_TRUTH = ("truth_position_sensor_fault_m", "truth_velocity_sensor_fault_m_s", "truth_pressure_sensor_fault_pa")
#: Ground truth of the RLS loss-of-effectiveness estimate 1 - nu_hat.
LOE_TRUTH = "truth_loss_of_effectiveness"


def _measurements(runs: Runs, names=MEASURED) -> tuple[np.ndarray, np.ndarray]:
    y = np.ascontiguousarray(np.stack([runs.signal(n) for n in names], axis=2), dtype=np.float64)
    u = np.ascontiguousarray(runs.signal(COMMAND), dtype=np.float64)
    return y, u


def _quantile_scale(values: np.ndarray, runs: Runs, arm_s: float, q: float, who: str) -> np.ndarray:
    """Per-channel ``q``-quantile of ``values`` (n_runs, n_time, n_ch) from ``arm_s`` on."""
    t = runs.time_s
    k0 = int(np.searchsorted(t, t[0] + arm_s - 1e-9 * runs.dt_s))
    v = values[:, k0:, :].reshape(-1, values.shape[2])
    scale = np.empty(values.shape[2])
    for c in range(values.shape[2]):
        col = v[np.isfinite(v[:, c]), c]
        if col.size == 0:
            raise bad_value(f"{who}.fit", "healthy runs with finite samples after arm_s", "none")
        scale[c] = float(np.quantile(col, q))
    tiny = 1e-12 * max(float(np.max(np.abs(scale))), 1e-300)
    return np.maximum(scale, tiny)


def _check_quantile(who: str, q) -> None:
    if isinstance(q, bool) or not isinstance(q, (int, float)) or not 0.0 < q <= 1.0:
        raise bad_value(f"{who}.scale_quantile", "a float in (0, 1]", q)


class _HealthyScaled(Diagnoser):
    """Channel scores divided by their healthy ``scale_quantile`` learned by :meth:`fit`."""

    def _raw_channels(self, runs: Runs) -> np.ndarray:
        raise NotImplementedError

    def _fit(self, runs: Runs) -> None:
        _check_quantile(self.name, self.scale_quantile)
        healthy = runs.subset(runs.healthy)
        if len(healthy) == 0:
            raise bad_value(f"{self.name}.fit", "at least one healthy run that did not diverge", 0)
        # |.|: a signed channel (1 - nu_hat) is scaled by the size of its healthy spread
        self.scale_ = _quantile_scale(np.abs(self._raw_channels(healthy)), healthy, float(self.arm_s),
                                      float(self.scale_quantile), self.name)

    def _score_channels(self, runs: Runs) -> np.ndarray:
        self._check_fitted("scale_")
        return self._raw_channels(runs) / self.scale_[None, None, :]


# ====================================================================== NUIO bank (chapter 6)
@nb.njit(cache=True)
def _nuio_kernel(params, state0, y, u, steps, out):
    n_runs, n_t = y.shape[0], y.shape[1]
    yj = np.empty(3)
    for r in range(n_runs):
        p = params[r]
        s = state0[r].copy()
        m = steps[r]
        dead = False
        for k in range(n_t):
            if not dead:
                for c in range(3):
                    if y[r, k, c] != y[r, k, c]:
                        dead = True
            if dead:
                out[r, k, :] = np.nan
                continue
            if k == 0 or m == 1:
                nuio_bank_update(p, s, y[r, k], u[r, k - 1] if k > 0 else 0.0, out[r, k], k > 0)
                continue
            # m replay steps over the recorded interval: y interpolated, u held
            for j in range(1, m):
                for c in range(3):
                    yj[c] = y[r, k - 1, c] + (j / m) * (y[r, k, c] - y[r, k - 1, c])
                nuio_bank_update(p, s, yj, u[r, k - 1], out[r, k], True)
            nuio_bank_update(p, s, y[r, k], u[r, k - 1], out[r, k], True)


def _nuio_poles(params: np.ndarray) -> np.ndarray:
    """Eigenvalues of the three NUIOs' linear dynamics ``F = H A_g - K S`` [1/s]."""
    return np.concatenate([np.linalg.eigvals(params[o + OBS_F:o + OBS_F + 16].reshape(4, 4))
                           for o in (NP_OBS + i * OBS_WIDTH for i in range(3))])


class NuioReplay(Diagnoser):
    """The chapter-6 NUIO bank recomputed offline: channel i scores ``|f_hat_si| / mu_i``.

    Parameters
    ----------
    design : {"printed", "decoupled"}, optional
        NUIO gain set; default: the file's in-loop value (chapter-6 controllers), else
        ``"printed"``.
    thresholds_si : tuple of 3 float, optional
        mu_1 [m], mu_2 [m/s], mu_3 [Pa]: the scale of the channel scores and the bank's own
        alarm levels used by its isolation; default in-loop, else the thesis's.
    isolation_thresholds : tuple of 3 float, optional
        rho_i of [DEF-23]; default in-loop, else 1.
    bank_dwell_s, release_fraction : float, optional
        Persistence and hysteresis of the bank's alarms (which gate its isolation).
    substeps : int, optional
        RK4 steps per replay step; default in-loop, else 1.
    compensate_position_inputs : bool, optional
        docs/model.md §5.4.8 (iii); default in-loop, else False.
    max_step_s : float, optional
        Longest replay step [s] (module docstring); default ``2 / max |lambda|`` of the
        bank's poles (about 1 ms with the printed gains).
    plant : PlantParameters, optional
        The observers' model; default each run's nominal plant.
    **common
        See :class:`~ehadata.diagnosers.base.Diagnoser`.
    """

    name = "nuio-replay"
    isolating = True
    size_quantities = SENSOR_TRUTH
    summary = "chapter-6 NUIO bank |f_hat_si|/mu_i recomputed offline from y and u (6.5)"

    def __init__(self, *, design: str | None = None, thresholds_si=None, isolation_thresholds=None,
                 bank_dwell_s: float | None = None, release_fraction: float | None = None,
                 substeps: int | None = None, compensate_position_inputs: bool | None = None,
                 max_step_s: float | None = None, plant: PlantParameters | None = None, **common) -> None:
        super().__init__(**common)
        self.design = design
        self.thresholds_si = thresholds_si
        self.isolation_thresholds = isolation_thresholds
        self.bank_dwell_s = bank_dwell_s
        self.release_fraction = release_fraction
        self.substeps = substeps
        self.compensate_position_inputs = compensate_position_inputs
        self.max_step_s = max_step_s
        self.plant = plant

    @property
    def requires(self) -> tuple[str, ...]:
        return MEASURED + (COMMAND,)

    @property
    def channels(self) -> tuple[str, ...]:
        return NUIO_CLASSES

    def bank(self, scenario) -> NuioBank:
        """The bank of one run: the in-loop configuration with this diagnoser's overrides."""
        ctrl = scenario.controller
        base = ctrl.bank() if isinstance(ctrl, Ch6Controller) else NuioBank()
        over = {"design": self.design, "dwell_s": self.bank_dwell_s, "release_fraction": self.release_fraction,
                "substeps": self.substeps, "compensate_position_inputs": self.compensate_position_inputs}
        over = {k: v for k, v in over.items() if v is not None}
        if self.thresholds_si is not None:
            over["thresholds_si"] = tuple(float(v) for v in self.thresholds_si)
        if self.isolation_thresholds is not None:
            over["isolation_thresholds"] = tuple(float(v) for v in self.isolation_thresholds)
        return dataclasses.replace(base, **over)

    def outputs(self, runs: Runs) -> np.ndarray:
        """The replayed bank outputs, ``(n_runs, n_time, N_NUIO_OUT)``, layout ``NO_*`` (SI)."""
        self.check_applicable(runs)
        y, u = _measurements(runs)
        scens = [runs.scenario(i) for i in range(len(runs))]
        banks = [self.bank(sc) for sc in scens]
        plants = [self.plant if self.plant is not None else sc.plant for sc in scens]
        steps = replay_steps(runs, self.max_step_s, self.name,
                             [stable_step_s(_nuio_poles(b.parameters(pl, runs.dt_s)), 2.0)
                              for b, pl in zip(banks, plants)])
        params, state0, self._mu = [], [], []
        for i, (b, pl) in enumerate(zip(banks, plants)):
            p = b.parameters(pl, runs.dt_s / steps[i])
            params.append(p)
            state0.append(nuio_bank_initial_state(p, scens[i].initial_measurement()))
            self._mu.append(b.thresholds_si)
        out = np.empty(y.shape[:2] + (N_NUIO_OUT,))
        _nuio_kernel(np.ascontiguousarray(np.stack(params)), np.ascontiguousarray(np.stack(state0)), y, u, steps,
                     out)
        check_replay_finite(self.name, out[:, :, NO_FHAT:NO_FHAT + 3], _alive(np.concatenate([y, u[:, :, None]], 2)),
                            runs, steps)
        return out

    def fault_estimates(self, runs: Runs) -> np.ndarray:
        """Signed replayed ``f_hat_s1`` [m], ``f_hat_s2`` [m/s], ``f_hat_s3`` [Pa], ``(n_runs, n_time, 3)``."""
        return self.outputs(runs)[:, :, NO_FHAT:NO_FHAT + 3]

    def estimate_size(self, runs: Runs) -> dict[str, np.ndarray]:
        """The signed ``f_hat_si`` of the bank, keyed by the sensor-fault truth signals (SI)."""
        f = self.fault_estimates(runs)
        return {name: f[:, :, c] for c, name in enumerate(SENSOR_TRUTH)}

    def _score_channels(self, runs: Runs) -> np.ndarray:
        f = self.fault_estimates(runs)
        mu = np.array(self._mu, dtype=np.float64)          # (n_runs, 3)
        return np.abs(f) / mu[:, None, :]

    def isolation_vocabulary(self) -> tuple[str, ...]:
        """``healthy``, the three sensors and ``multiple`` (the bank's code 4)."""
        return (HEALTHY, *NUIO_CLASSES, MULTIPLE)

    def true_class(self, runs: Runs) -> np.ndarray:
        """The class of each run in the bank's vocabulary, from its fault kinds.

        ``healthy`` without faults; the sensor of the run's sensor faults when they are all
        on one sensor; ``multiple`` when they are on several sensors; ``actuator`` (outside
        the vocabulary: the bank cannot name it) for a faulty run without sensor faults.
        """
        out = []
        for kinds in runs.fault_kinds():
            sensors = sorted({k for k in kinds if k in NUIO_CLASSES})
            out.append(HEALTHY if not kinds else ACTUATOR if not sensors else
                       sensors[0] if len(sensors) == 1 else MULTIPLE)
        return np.array(out, dtype=str)

    def predict_class(self, runs: Runs) -> np.ndarray:
        """``"healthy"`` until the alarm; then the bank's isolated sensor [DEF-23].

        Code 4 of the bank (several alarmed NUIOs consistent, or none) gives
        ``"multiple"``; while the bank itself has no alarm, the channel with the largest
        score is taken.
        """
        self._check_fitted("threshold_")
        out = self.outputs(runs)
        mu = np.array(self._mu, dtype=np.float64)
        ch = self._arm(np.abs(out[:, :, NO_FHAT:NO_FHAT + 3]) / mu[:, None, :], runs)
        alarm = self.decide(self._arm(self._combine(ch), runs), runs.time_s).astype(bool)
        code = np.nan_to_num(out[:, :, NO_ISO], nan=0.0).astype(np.int64)
        best = np.array(NUIO_CLASSES)[np.argmax(np.nan_to_num(ch, nan=-1.0, neginf=-1.0), axis=2)]
        names = np.array(["", *NUIO_CLASSES, MULTIPLE], dtype=object)
        cls = np.where(code == 0, best, names[np.clip(code, 0, 4)]).astype(str)
        return np.where(alarm, cls, HEALTHY)


# ====================================================================== ESOs (chapter 6)
@nb.njit(cache=True)
def _eso_kernel(params, state0, y, u, steps, out):
    n_runs, n_t = y.shape[0], y.shape[1]
    yj = np.empty(3)
    for r in range(n_runs):
        p = params[r]
        s = state0[r].copy()
        m = steps[r]
        dead = False
        for k in range(n_t):
            if not dead and (y[r, k, 1] != y[r, k, 1] or y[r, k, 2] != y[r, k, 2]):
                dead = True
            if dead:
                out[r, k, :] = np.nan
                continue
            if k > 0:
                # m replay steps over the recorded interval: y interpolated, u held
                for j in range(1, m):
                    for c in range(3):
                        yj[c] = y[r, k - 1, c] + (j / m) * (y[r, k, c] - y[r, k - 1, c])
                    eso_update(p, s, yj, u[r, k - 1])
                eso_update(p, s, y[r, k], u[r, k - 1])
            out[r, k, 0] = s[ES_PHI1]
            out[r, k, 1] = s[ES_PHI2]


class EsoReplay(_HealthyScaled):
    """The chapter-6 ESOs recomputed offline: channels ``|phi1_hat|``, ``|phi2_hat|`` / healthy level.

    Parameters
    ----------
    r1, r2, r3, r4, bandwidth1_per_s, bandwidth2_per_s : float, optional
        Gains of (6.17); default: the file's in-loop values (chapter-6 controllers), else the
        thesis's (2, 1, 2, 1, 100, 150).
    scale_quantile : float, default 0.999
        Quantile of each channel over the healthy training runs (from ``arm_s`` on) that
        :meth:`fit` divides the channel by.
    max_step_s : float, optional
        Longest replay step [s] (module docstring); default ``1 / max |lambda|`` of the ESO
        error dynamics ``s^2 + r1 eps1 s + r2 eps1^2`` and ``s^2 + r3 eps2 s + r4 eps2^2``
        (6.7 ms with the thesis's gains).
    plant : PlantParameters, optional
        The observers' model; default each run's nominal plant.
    **common
        See :class:`~ehadata.diagnosers.base.Diagnoser`.
    """

    name = "eso-replay"
    summary = "chapter-6 ESO disturbance estimates |phi_hat| recomputed offline (6.17), healthy-scaled"

    def __init__(self, *, r1: float | None = None, r2: float | None = None, r3: float | None = None,
                 r4: float | None = None, bandwidth1_per_s: float | None = None,
                 bandwidth2_per_s: float | None = None, scale_quantile: float = 0.999,
                 max_step_s: float | None = None, plant: PlantParameters | None = None, **common) -> None:
        super().__init__(**common)
        self.r1, self.r2, self.r3, self.r4 = r1, r2, r3, r4
        self.bandwidth1_per_s = bandwidth1_per_s
        self.bandwidth2_per_s = bandwidth2_per_s
        self.scale_quantile = scale_quantile
        self.max_step_s = max_step_s
        self.plant = plant

    @property
    def requires(self) -> tuple[str, ...]:
        return MEASURED[1:] + (COMMAND,)

    @property
    def channels(self) -> tuple[str, ...]:
        return ("phi1", "phi2")

    def gains(self, scenario) -> EsoGains:
        """The ESO gains of one run: in-loop values with this diagnoser's overrides."""
        ctrl = scenario.controller
        base = ctrl.eso_gains() if isinstance(ctrl, Ch6Controller) else EsoGains()
        over = {k: getattr(self, k) for k in ("r1", "r2", "r3", "r4", "bandwidth1_per_s", "bandwidth2_per_s")
                if getattr(self, k) is not None}
        return dataclasses.replace(base, **over)

    def estimates(self, runs: Runs) -> np.ndarray:
        """Signed replayed ``phi1_hat`` [m/s^2] and ``phi2_hat`` [Pa/s], ``(n_runs, n_time, 2)``."""
        self.check_applicable(runs)
        y, u = _measurements(runs)
        gains = [self.gains(runs.scenario(i)) for i in range(len(runs))]
        poles = [np.r_[np.roots([1.0, g.r1 * g.bandwidth1_per_s, g.r2 * g.bandwidth1_per_s ** 2]),
                       np.roots([1.0, g.r3 * g.bandwidth2_per_s, g.r4 * g.bandwidth2_per_s ** 2])] for g in gains]
        steps = replay_steps(runs, self.max_step_s, self.name, [stable_step_s(p, 1.0) for p in poles])
        params, state0 = [], []
        for i in range(len(runs)):
            sc = runs.scenario(i)
            params.append(eso_parameters(gains[i], self.plant if self.plant is not None else sc.plant,
                                         runs.dt_s / steps[i]))
            state0.append(eso_initial_state(sc.initial_measurement()))
        out = np.empty(y.shape[:2] + (2,))
        _eso_kernel(np.ascontiguousarray(np.stack(params)), np.ascontiguousarray(np.stack(state0)), y, u, steps, out)
        check_replay_finite(self.name, out, _alive(np.concatenate([y[:, :, 1:], u[:, :, None]], 2)), runs, steps)
        return out

    def _raw_channels(self, runs: Runs) -> np.ndarray:
        return np.abs(self.estimates(runs))


# ====================================================================== NDO 2 + RLS (chapter 5)
@nb.njit(cache=True, inline="always")
def _lerp(a, b, j, m):
    """``a + (j/m)(b - a)``, exactly ``a`` at ``j = 0`` and ``b`` at ``j = m``."""
    if j == 0:
        return a
    if j == m:
        return b
    return a + (j / m) * (b - a)


@nb.njit(cache=True)
def _ndo_kernel(pv, vel, pres, u, z3, steps, out):
    """Columns of ``out``: phi2_hat [m/s^3], nu_hat [1]; pv rows: b/m, w_a, p_a, p_b, p_c,
    P_s, L2, replay step, forgetting per replay step, ridge; ``steps[r]`` replay steps per
    recorded interval (velocity and pressure interpolated, command and z3 held)."""
    n_runs, n_t = vel.shape
    stats = np.zeros(RLS_SIZE)
    for r in range(n_runs):
        w_a, p_a, p_b, p_c, p_s = pv[r, 1], pv[r, 2], pv[r, 3], pv[r, 4], pv[r, 5]
        l2, ts, lam, ridge = pv[r, 6], pv[r, 7], pv[r, 8], pv[r, 9]
        m = steps[r]
        stats[:] = 0.0
        chi2 = 0.0
        nu = 1.0
        dead = False
        for k in range(n_t):
            if not dead and (vel[r, k] != vel[r, k] or pres[r, k] != pres[r, k]):
                dead = True
            if dead:
                out[r, k, 0] = np.nan
                out[r, k, 1] = np.nan
                continue
            x3 = w_a * pres[r, k]
            if k == 0:
                chi2 = -l2 * x3
            else:
                up = u[r, k - 1]
                for j in range(1, m + 1):
                    x2a = _lerp(vel[r, k - 1], vel[r, k], j - 1, m)
                    pa_ = _lerp(pres[r, k - 1], pres[r, k], j - 1, m)
                    x2b = _lerp(vel[r, k - 1], vel[r, k], j, m)
                    x3a = w_a * pa_
                    x3b = w_a * _lerp(pres[r, k - 1], pres[r, k], j, m)
                    g3u = g3(w_a, p_a, p_s, pa_, up) * up
                    chi2 = ndo2_step(chi2, x2a, x3a, z3[r, k - 1], g3u, w_a, p_b, p_c, l2, ts)
                    phi3p = -p_c * x3a - w_a * p_b * x2a
                    phi3 = -p_c * x3b - w_a * p_b * x2b
                    nu = rls_loe_update(stats, x3a, x3b, phi3p, phi3, g3u, ts, lam, ridge)
            out[r, k, 0] = chi2 + l2 * x3
            out[r, k, 1] = nu


NDO_FEEDBACK = ("zero", "stored")


class NdoReplay(_HealthyScaled):
    """Chapter-5 NDO 2 bias residual and RLS LOE residual recomputed offline.

    Channels: ``bias`` = ``|phi2_hat - mean(phi2_hat)|`` with the mean over the reference
    window ``[t0, t1)`` (0 before ``t1``, docs/model.md §5.2), and ``loe`` = ``1 - nu_hat`` (RES-20),
    each divided by its healthy level learned by :meth:`fit`.

    Parameters
    ----------
    l2_per_s : float, optional
        NDO-2 gain L2; default: the file's in-loop value (chapter-5 controllers), else 200.
    loe_window_s, loe_ridge : float, optional
        Forgetting time constant and ridge of the RLS estimator; default in-loop, else
        0.5 s and 1e-3.
    bias_window_s : tuple of 2 float, optional
        The reference window ``(t0, t1)`` [s]; default in-loop, else (2, 4).
    ndo_error_feedback : {"zero", "stored"}, default "zero"
        ``z3`` fed to NDO 2: 0 (plain disturbance observer; any file) or the logged
        ``z3_m_s2`` (reproduces the in-loop NDO 2; needs that signal).
    scale_quantile : float, default 0.999
        Healthy quantile each channel is divided by.
    max_step_s : float, optional
        Longest replay step [s] (module docstring); default ``1 / L2`` (5 ms at L2 = 200).
    plant : PlantParameters, optional
        Nominal model; default each run's nominal plant.
    **common
        See :class:`~ehadata.diagnosers.base.Diagnoser`.
    """

    name = "ndo-replay"
    score_kind = "signed-residual"
    summary = "chapter-5 NDO-2 bias residual and RLS 1 - nu_hat recomputed offline (5.22), healthy-scaled"
    size_quantities = (LOE_TRUTH,)

    def __init__(self, *, l2_per_s: float | None = None, loe_window_s: float | None = None,
                 loe_ridge: float | None = None, bias_window_s=None, ndo_error_feedback: str = "zero",
                 scale_quantile: float = 0.999, max_step_s: float | None = None,
                 plant: PlantParameters | None = None, **common) -> None:
        super().__init__(**common)
        self.max_step_s = max_step_s
        self.l2_per_s = l2_per_s
        self.loe_window_s = loe_window_s
        self.loe_ridge = loe_ridge
        self.bias_window_s = bias_window_s
        self.ndo_error_feedback = ndo_error_feedback
        self.scale_quantile = scale_quantile
        self.plant = plant

    @property
    def requires(self) -> tuple[str, ...]:
        extra = ("z3_m_s2",) if self.ndo_error_feedback == "stored" else ()
        return MEASURED[1:] + (COMMAND,) + extra

    @property
    def channels(self) -> tuple[str, ...]:
        return ("bias", "loe")

    def _settings(self, scenario) -> tuple[float, float, float, float, float]:
        ctrl = scenario.controller
        ch5 = isinstance(ctrl, Ch5Controller)

        def pick(own, attr, default):
            if own is not None:
                return own
            return getattr(ctrl, attr) if ch5 else default

        l2 = pick(self.l2_per_s, "l2_per_s", 200.0)
        win = pick(self.loe_window_s, "loe_window_s", 0.5)
        ridge = pick(self.loe_ridge, "loe_ridge", 1e-3)
        if self.bias_window_s is not None:
            t0, t1 = self.bias_window_s
        elif ch5:
            t0, t1 = ctrl.bias_reference_start_s, ctrl.bias_reference_end_s
        else:
            t0, t1 = 2.0, 4.0
        for where, v, low in (("l2_per_s", l2, 0.0), ("loe_window_s", win, 0.0), ("loe_ridge", ridge, -1.0)):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= low:
                raise bad_value(f"ndo-replay.{where}", "a finite float > 0" if low == 0 else "a finite float >= 0", v)
        if not (math.isfinite(t0) and math.isfinite(t1) and t1 > t0):
            raise bad_value("ndo-replay.bias_window_s", "(t0, t1) with t1 > t0", (t0, t1))
        return float(l2), float(win), float(ridge), float(t0), float(t1)

    def estimates(self, runs: Runs) -> np.ndarray:
        """Replayed ``phi2_hat`` [m/s^3], bias residual [m/s^3] and ``nu_hat`` [1], ``(n_runs, n_time, 3)``."""
        if self.ndo_error_feedback not in NDO_FEEDBACK:
            raise bad_value("ndo-replay.ndo_error_feedback", "'zero' or 'stored'", self.ndo_error_feedback)
        self.check_applicable(runs)
        vel = np.ascontiguousarray(runs.signal("measured_velocity_m_s"), dtype=np.float64)
        pres = np.ascontiguousarray(runs.signal("measured_load_pressure_pa"), dtype=np.float64)
        u = np.ascontiguousarray(runs.signal(COMMAND), dtype=np.float64)
        z3 = (np.ascontiguousarray(runs.signal("z3_m_s2"), dtype=np.float64)
              if self.ndo_error_feedback == "stored" else np.zeros_like(vel))
        settings = [self._settings(runs.scenario(i)) for i in range(len(runs))]
        steps = replay_steps(runs, self.max_step_s, self.name, [stable_step_s([st[0]], 1.0) for st in settings])
        rows, windows = [], []
        for i in range(len(runs)):
            sc = runs.scenario(i)
            nom = self.plant if self.plant is not None else sc.plant
            l2, win, ridge, t0, t1 = settings[i]
            ts = runs.dt_s / steps[i]
            rows.append([nom.b_over_m, nom.w_a, nom.p_a, nom.p_b, nom.p_c, nom.supply_pressure_pa,
                         l2, ts, math.exp(-ts / win), ridge])
            windows.append((t0, t1))
        out = np.empty(vel.shape + (2,))
        _ndo_kernel(np.array(rows, dtype=np.float64), vel, pres, u, z3, steps, out)
        check_replay_finite(self.name, out, _alive(np.stack([vel, pres, u], axis=2)), runs, steps)
        phi2 = out[:, :, 0]
        t = runs.time_s
        bias = np.zeros_like(phi2)
        for i, (t0, t1) in enumerate(windows):
            in_win = (t >= t0) & (t < t1)
            if in_win.any():
                mean = float(np.cumsum(phi2[i, in_win])[-1] / np.count_nonzero(in_win))  # the loop's running sum
                after = t >= t1
                bias[i, after] = phi2[i, after] - mean
            bias[i, np.isnan(phi2[i])] = np.nan
        return np.stack([phi2, bias, out[:, :, 1]], axis=2)

    def _raw_channels(self, runs: Runs) -> np.ndarray:
        e = self.estimates(runs)
        return np.stack([np.abs(e[:, :, 1]), 1.0 - e[:, :, 2]], axis=2)

    def estimate_size(self, runs: Runs) -> dict[str, np.ndarray]:
        """``{"truth_loss_of_effectiveness": 1 - nu_hat}`` of the replayed RLS estimator."""
        return {LOE_TRUTH: 1.0 - self.estimates(runs)[:, :, 2]}


__all__ = ["EsoReplay", "NdoReplay", "NuioReplay"]
