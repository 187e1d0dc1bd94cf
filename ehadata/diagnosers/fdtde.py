"""FDTDE, chapter 4 (4.13)-(4.16): the time-delay estimate of the lumped disturbance.

The residual is the TDE ``delta_hat(k) = (psi3(k) - psi3(k-1))/T - v_rho(k-1)`` with
``v_rho = L3_phi xi + w_a w_b(x3, u) u`` (4.9), ``psi3`` the SOED acceleration estimate
(4.11)-(4.12) of the measured position and ``x3`` the measured load pressure (docs/model.md §5.1).
Its score is ``|delta_hat|`` [m/s^3]: the absolute value is needed because the leakage
term changes sign with ``P_L`` (docs/model.md §5.1).

* :class:`FdtdeStored` uses the residual the in-loop controller logged
  (``tde_residual_m_s3``), as it is;
* :class:`FdtdeReplay` recomputes it offline from the stored measurements and commands
  with the very step function of the controller (:func:`ehadata.observers.tde.front_end`),
  at the file's recording interval ``T``, with any SOED gains and nominal model. On a file
  recorded at the controller rate with the in-loop gains it reproduces the stored residual
  (the inputs are the same numbers, so the difference is only the float32 rounding of a
  float32 file; zero for float64 files).

At a recording interval coarser than the controller's, ``u(k-1)`` stands for the command
over the whole last interval (the stored command is a sample of the zero-order-held one).

Size estimate (docs/model.md §5.1, optional [DEF]). The leakage adds
``-w_a (4 beta_e/V_c) C_t sqrt|P_L| sgn P_L`` to the lumped disturbance, so once the flag
has fixed the onset, the coefficient is backed out of the residual as::

    C_t_hat(k) = -delta_fault(k) / (w_a (4 beta_e/V_c) sqrt|P_L(k)| sgn P_L(k)),
    delta_fault(k) = delta_hat(k) - mean(delta_hat over [arm_s, t_a - dwell_s))

with ``t_a`` the first alarm sample, the nominal ``w_a, beta_e, V_c`` of the run and the
measured ``P_L``. It is NaN before the alarm and where ``|P_L| < 0.05 bar``
(:data:`MIN_ESTIMATION_PRESSURE_PA`), where the division amplifies the residual's noise.
Both FDTDE diagnosers give it as :meth:`FdtdeStored.estimate_size`, compared with
``truth_leakage_coefficient``.

References
----------
.. [1] Phan Van Du, PhD thesis, Univ. of Ulsan, 2023, section 4.3 (FDTDE), eqs.
   (4.11)-(4.16).
.. [2] K. Youcef-Toumi and O. Ito, "A time delay controller for systems with unknown
   dynamics", *ASME J. Dyn. Syst. Meas. Control* 112(1), 133-142, 1990.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from ehadata import compilation  # noqa: F401  (interleaves the loops compiled below; see ehadata.compilation)
from ehadata.controllers import Ch4Controller
from ehadata.diagnosers.base import Diagnoser
from ehadata.diagnosers.replay import alive, check_replay_finite
from ehadata.diagnosers.runs import Runs
from ehadata.errors import bad_value
from ehadata.observers.tde import C_ARM, C_MU, N_FRONT_END_S, S_CHI0, S_X3_PREV, TdeFrontEnd, front_end
from ehadata.params import PlantParameters

RESIDUAL = "tde_residual_m_s3"
PRESSURE = "measured_load_pressure_pa"
REPLAY_INPUTS = ("measured_position_m", PRESSURE, "valve_voltage_v")
LEAKAGE_TRUTH = "truth_leakage_coefficient"
#: ``|P_L|`` below which ``C_t`` is not backed out of ``delta_hat`` [Pa] (0.05 bar, docs/model.md §5.1).
MIN_ESTIMATION_PRESSURE_PA = 5e3


def leakage_coefficient_estimate(residual: np.ndarray, load_pressure_pa: np.ndarray, alarm: np.ndarray,
                                 gain: np.ndarray, *, reference_start_idx: int,
                                 dwell_samples: int) -> np.ndarray:
    """``C_t_hat`` [m^3/(s sqrt Pa)] from the TDE residual (module docstring, docs/model.md §5.1).

    Parameters
    ----------
    residual : ndarray, shape (n_runs, n_time)
        Signed ``delta_hat`` [m/s^3].
    load_pressure_pa : ndarray, shape (n_runs, n_time)
        Measured ``P_L`` [Pa].
    alarm : ndarray, shape (n_runs, n_time)
        The diagnoser's alarm (0/1); its first sample ``k_a`` is the flagged onset.
    gain : ndarray, shape (n_runs,)
        ``w_a 4 beta_e / V_c`` of each run's nominal model [m^2/kg Pa/m^3].
    reference_start_idx : int
        First sample of the healthy reference mean (the arming sample).
    dwell_samples : int
        Samples before ``k_a`` left out of the reference (the dwell the score was
        already above the threshold).

    Returns
    -------
    ndarray, shape (n_runs, n_time)
        NaN before ``k_a``, where ``|P_L| < 0.05 bar`` and where the inputs are NaN.
    """
    n_runs, n_time = residual.shape
    out = np.full((n_runs, n_time), np.nan)
    on = np.asarray(alarm).astype(bool)
    for i in range(n_runs):
        if not on[i].any():
            continue
        ka = int(np.argmax(on[i]))
        ref = residual[i, reference_start_idx:max(reference_start_idx, ka - dwell_samples)]
        ref = ref[np.isfinite(ref)]
        mean = float(np.mean(ref)) if ref.size else 0.0
        p = load_pressure_pa[i, ka:]
        with np.errstate(invalid="ignore", divide="ignore"):
            c = -(residual[i, ka:] - mean) / (gain[i] * np.sqrt(np.abs(p)) * np.sign(p))
        out[i, ka:] = np.where(np.abs(p) >= MIN_ESTIMATION_PRESSURE_PA, c, np.nan)
    return out


def _estimate_leakage(diag: Diagnoser, runs: Runs, residual: np.ndarray, plant) -> dict[str, np.ndarray]:
    """The size estimate of both FDTDE diagnosers from their signed residual."""
    diag._check_fitted("threshold_")
    runs.require((PRESSURE,), f"{diag.name} (size estimate)")
    t = runs.time_s
    alarm = diag.decide(diag._arm(np.abs(residual), runs), t)
    plants = [plant if plant is not None else runs.scenario(i).plant for i in range(len(runs))]
    gain = np.array([p.w_a * p.hydraulic_gain for p in plants])
    k0 = int(np.searchsorted(t, t[0] + diag.arm_s - 1e-9 * runs.dt_s))
    dwell = max(0, int(math.ceil(diag.dwell_s / runs.dt_s - 1e-9)))
    est = leakage_coefficient_estimate(residual, runs.signal(PRESSURE).astype(np.float64), alarm, gain,
                                       reference_start_idx=k0, dwell_samples=dwell)
    return {LEAKAGE_TRUTH: est}


class FdtdeStored(Diagnoser):
    """FDTDE on the stored in-loop residual: score ``|delta_hat|`` [m/s^3].

    Parameters
    ----------
    **common
        See :class:`~ehadata.diagnosers.base.Diagnoser`.
    """

    name = "fdtde-stored"
    summary = "chapter-4 TDE residual |delta_hat| as logged in the loop (4.13)-(4.16)"
    size_quantities = (LEAKAGE_TRUTH,)

    def __init__(self, **common) -> None:
        super().__init__(**common)

    @property
    def requires(self) -> tuple[str, ...]:
        return (RESIDUAL,)

    @property
    def channels(self) -> tuple[str, ...]:
        return ("tde",)

    def _score_channels(self, runs: Runs) -> np.ndarray:
        return np.abs(runs.signal(RESIDUAL))[:, :, None]

    def estimate_size(self, runs: Runs) -> dict[str, np.ndarray]:
        """``{"truth_leakage_coefficient": C_t_hat}`` from the stored residual (module docstring)."""
        self.check_applicable(runs)
        return _estimate_leakage(self, runs, runs.signal(RESIDUAL).astype(np.float64), None)


@nb.njit(cache=True, error_model="numpy")
def _replay(params, y0, ypos, ypres, u, out):
    """Run the ch4 front end (SOED + TDE) over every run, the runs in lock-step (the front end
    is vectorised across them); ``out`` gets delta_hat, NaN from a run's first missing sample."""
    n_runs, n_t = ypos.shape
    p = np.ascontiguousarray(params.T)
    s = np.zeros((N_FRONT_END_S, n_runs))
    y = np.zeros((3, n_runs))
    log = np.zeros((4, n_runs))
    psi1 = np.empty(n_runs)
    u_prev = np.zeros(n_runs)
    dead = np.zeros(n_runs, dtype=np.bool_)
    for r in range(n_runs):
        s[S_CHI0, r] = y0[r, 0]
        s[S_X3_PREV, r] = y0[r, 1]
    for k in range(n_t):
        for r in range(n_runs):
            dead[r] = dead[r] or ypos[r, k] != ypos[r, k] or ypres[r, k] != ypres[r, k]
            y[0, r] = 0.0 if dead[r] else ypos[r, k]
            y[2, r] = 0.0 if dead[r] else ypres[r, k]
            u_prev[r] = u[r, k - 1] if k > 0 else 0.0
        front_end(0.0, y, u_prev, p, s, log, psi1)
        for r in range(n_runs):
            out[r, k] = np.nan if dead[r] else log[0, r]


class FdtdeReplay(Diagnoser):
    """FDTDE recomputed offline from stored measurements and commands.

    Parameters
    ----------
    soed_lipschitz_m_s3 : float, optional
        L of the SOED gains ``(3 L^(1/3), 1.5 L^(1/2), 1.1 L)`` [DEF-7]; default: the
        file's in-loop value (chapter-4 controllers), else 100.
    soed_substeps : int, optional
        Euler sub-steps of the SOED per sample; default: the file's in-loop value, else 10.
    plant : PlantParameters, optional
        Nominal model of ``L3_phi`` and ``w_b``; default: each run's nominal plant.
    **common
        See :class:`~ehadata.diagnosers.base.Diagnoser`.
    """

    name = "fdtde-replay"
    summary = "chapter-4 TDE residual recomputed offline from y, P_L and u at the file's rate"
    size_quantities = (LEAKAGE_TRUTH,)

    def __init__(self, *, soed_lipschitz_m_s3: float | None = None, soed_substeps: int | None = None,
                 plant: PlantParameters | None = None, **common) -> None:
        super().__init__(**common)
        self.soed_lipschitz_m_s3 = soed_lipschitz_m_s3
        self.soed_substeps = soed_substeps
        self.plant = plant

    @property
    def requires(self) -> tuple[str, ...]:
        return REPLAY_INPUTS

    @property
    def channels(self) -> tuple[str, ...]:
        return ("tde",)

    def _params(self, runs: Runs) -> tuple[np.ndarray, np.ndarray]:
        """Kernel parameters per run, and the SOED initial state ``(y(0), P_L(0))``.

        The initial state is the scenario's initial measurement, as in the loop (the
        first stored sample may carry noise).
        """
        rows, init = [], []
        ts = runs.dt_s
        for i in range(len(runs)):
            sc = runs.scenario(i)
            ctrl = sc.controller
            L = self.soed_lipschitz_m_s3
            n = self.soed_substeps
            if isinstance(ctrl, Ch4Controller):
                L = ctrl.soed_lipschitz_m_s3 if L is None else L
                n = ctrl.soed_substeps if n is None else n
            L = 100.0 if L is None else L
            n = 10 if n is None else n
            if isinstance(L, bool) or not isinstance(L, (int, float)) or not math.isfinite(L) or L <= 0:
                raise bad_value("fdtde-replay.soed_lipschitz_m_s3", "a finite float > 0", L)
            if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or not 1 <= n <= 1000:
                raise bad_value("fdtde-replay.soed_substeps", "an integer in [1, 1000]", n)
            gains = TdeFrontEnd(soed_lipschitz_m_s3=float(L), soed_substeps=int(n))
            p = gains.parameters(self.plant if self.plant is not None else sc.plant, ts)
            p[C_MU] = np.inf          # the in-loop alarm is not used here
            p[C_ARM] = np.inf
            rows.append(p)
            y0 = sc.initial_measurement()
            init.append((y0[0], y0[2]))
        return np.ascontiguousarray(np.stack(rows)), np.array(init, dtype=np.float64)

    def residual(self, runs: Runs) -> np.ndarray:
        """The signed replayed residual ``delta_hat``, shape ``(n_runs, n_time)`` [m/s^3]."""
        self.check_applicable(runs)
        ypos = np.ascontiguousarray(runs.signal("measured_position_m"), dtype=np.float64)
        ypres = np.ascontiguousarray(runs.signal("measured_load_pressure_pa"), dtype=np.float64)
        u = np.ascontiguousarray(runs.signal("valve_voltage_v"), dtype=np.float64)
        out = np.empty_like(ypos)
        params, init = self._params(runs)
        _replay(params, init, ypos, ypres, u, out)
        check_replay_finite(self.name, out, alive(np.stack([ypos, ypres, u], axis=2)), runs,
                            np.ones(len(runs), dtype=np.int64))
        return out

    def _score_channels(self, runs: Runs) -> np.ndarray:
        return np.abs(self.residual(runs))[:, :, None]

    def estimate_size(self, runs: Runs) -> dict[str, np.ndarray]:
        """``{"truth_leakage_coefficient": C_t_hat}`` from the replayed residual (module docstring)."""
        return _estimate_leakage(self, runs, self.residual(runs), self.plant)
