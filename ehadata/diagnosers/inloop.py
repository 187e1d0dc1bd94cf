"""The in-loop diagnosers of chapters 5 and 6, scored from the outputs their controllers logged.

The chapter-5 and chapter-6 controllers run their diagnosers inside the loop and log them in
the ``diagnoser`` group of a dataset. These diagnosers use the logged outputs as they are, as
:class:`~ehadata.diagnosers.fdtde.FdtdeStored` does for the chapter-4 TDE residual: ``fit``
only sets the alarm threshold on healthy training runs, and nothing is recomputed.

* :class:`NdoStored` (``ndo-stored``) — the NDO-2 bias residual of chapter 5,
  ``r_zeta = phi2_hat - mean(phi2_hat over the reference window)`` (5.22) [DEF-19], logged
  as ``ndo_bias_residual_m_s3``; score ``|r_zeta|`` [m/s^3]. It is 0 until the end of the
  reference window (the controller gains ``bias_reference_start_s``,
  ``bias_reference_end_s``), so a fault that starts before that end is not seen.
* :class:`LoeStored` (``loe-stored``) — the loss of effectiveness ``1 - nu_hat`` of the
  RLS estimate [DEF-21] that the ``ch5-proposed`` decision compares with ``T_h`` (RES-20),
  logged as ``loe_residual``; score ``max(1 - nu_hat, 0)`` (an effectiveness above 1 is not
  a fault). With ``threshold = T_h``, ``dwell_s = loe_dwell_s``, ``arm_s = loe_arm_s`` of the
  controller and a file recorded at the controller rate, :meth:`LoeStored.decide` gives the
  logged ``loe_alarm``.
* :class:`NuioStored` (``nuio-stored``) — the NUIO bank of chapter 6 (6.5): channel i scores
  ``|f_hat_si| / mu_i`` from the logged fault estimates, ``mu_i`` being the bank's in-loop
  thresholds of each run (so that 1 is the bank's own alarm level [DEF-22]). Isolating:
  :meth:`NuioStored.predict_class` reads the logged isolated class of the bank's
  innovation test [DEF-23], with the class names of
  :meth:`~ehadata.diagnosers.observers.NuioReplay.predict_class`.

Scores are per sample, higher = more faulty, as every diagnoser's
(:mod:`~ehadata.diagnosers.base`); each is an unbounded non-negative residual
(``score_kind = "residual"``). The offline replays of the same observers are
``ndo-replay`` and ``nuio-replay`` (:mod:`~ehadata.diagnosers.observers`).
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from ehadata.diagnosers.base import Diagnoser
from ehadata.diagnosers.observers import LOE_TRUTH, MULTIPLE, NUIO_CLASSES, SENSOR_TRUTH, NuioReplay
from ehadata.diagnosers.runs import HEALTHY, Runs
from ehadata.errors import bad_value
from ehadata.observers.nuio import ISOLATED_UNISOLABLE, THESIS_THRESHOLDS_SI

#: Logged NDO-2 bias residual r_zeta [m/s^3] of the chapter-5 controllers.
NDO_RESIDUAL = "ndo_bias_residual_m_s3"
#: Logged LOE residual 1 - nu_hat [1] of the chapter-5 controllers.
LOE_RESIDUAL = "loe_residual"
#: Logged NUIO fault estimates f_hat_s1 [m], f_hat_s2 [m/s], f_hat_s3 [Pa] of the chapter-6 controllers.
NUIO_ESTIMATES = ("nuio_fault_estimate_position_m", "nuio_fault_estimate_velocity_m_s",
                  "nuio_fault_estimate_pressure_pa")
#: Logged isolated class of the NUIO bank: 0 none, 1-3 the sensor, 4 multiple or unisolable.
NUIO_ISOLATED = "nuio_isolated_class"


class NdoStored(Diagnoser):
    """Chapter-5 NDO-2 bias residual as logged in the loop: score ``|r_zeta|`` [m/s^3].

    Parameters
    ----------
    **common
        See :class:`~ehadata.diagnosers.base.Diagnoser`.
    """

    name = "ndo-stored"
    summary = "chapter-5 NDO-2 bias residual |phi2_hat - healthy mean| as logged in the loop (5.22)"
    score_kind: ClassVar[str] = "residual"

    def __init__(self, **common) -> None:
        super().__init__(**common)

    @property
    def requires(self) -> tuple[str, ...]:
        return (NDO_RESIDUAL,)

    @property
    def channels(self) -> tuple[str, ...]:
        return ("bias",)

    def _score_channels(self, runs: Runs) -> np.ndarray:
        return np.abs(runs.signal(NDO_RESIDUAL).astype(np.float64))[:, :, None]


class LoeStored(Diagnoser):
    """Chapter-5 loss of effectiveness ``1 - nu_hat`` as logged in the loop: score ``max(1 - nu_hat, 0)``.

    Parameters
    ----------
    **common
        See :class:`~ehadata.diagnosers.base.Diagnoser`.
    """

    name = "loe-stored"
    summary = "chapter-5 RLS loss of effectiveness 1 - nu_hat as logged in the loop (RES-20)"
    score_kind: ClassVar[str] = "residual"
    size_quantities = (LOE_TRUTH,)

    def __init__(self, **common) -> None:
        super().__init__(**common)

    @property
    def requires(self) -> tuple[str, ...]:
        return (LOE_RESIDUAL,)

    @property
    def channels(self) -> tuple[str, ...]:
        return ("loe",)

    def _score_channels(self, runs: Runs) -> np.ndarray:
        return np.maximum(runs.signal(LOE_RESIDUAL).astype(np.float64), 0.0)[:, :, None]

    def estimate_size(self, runs: Runs) -> dict[str, np.ndarray]:
        """``{"truth_loss_of_effectiveness": 1 - nu_hat}``, the logged signed estimate."""
        self.check_applicable(runs)
        return {LOE_TRUTH: runs.signal(LOE_RESIDUAL).astype(np.float64)}


class NuioStored(Diagnoser):
    """Chapter-6 NUIO bank as logged in the loop: channel i scores ``|f_hat_si| / mu_i``.

    Parameters
    ----------
    thresholds_si : tuple of 3 float, optional
        mu_1 [m], mu_2 [m/s], mu_3 [Pa] dividing the channels; default: each run's in-loop
        thresholds (chapter-6 controllers), else the thesis's (4 mm, 30 mm/s, 1.5 bar).
    **common
        See :class:`~ehadata.diagnosers.base.Diagnoser`.
    """

    name = "nuio-stored"
    isolating = True
    summary = "chapter-6 NUIO bank |f_hat_si|/mu_i and isolated class as logged in the loop (6.5)"
    score_kind: ClassVar[str] = "residual"
    size_quantities = SENSOR_TRUTH

    def __init__(self, *, thresholds_si=None, **common) -> None:
        super().__init__(**common)
        self.thresholds_si = thresholds_si

    @property
    def requires(self) -> tuple[str, ...]:
        return NUIO_ESTIMATES + (NUIO_ISOLATED,)

    @property
    def channels(self) -> tuple[str, ...]:
        return NUIO_CLASSES

    def thresholds(self, runs: Runs) -> np.ndarray:
        """mu_i of every run, ``(n_runs, 3)`` [m, m/s, Pa]."""
        if self.thresholds_si is not None:
            mu = tuple(self.thresholds_si)
            if len(mu) != 3 or not all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                       and np.isfinite(v) and v > 0 for v in mu):
                raise bad_value(f"{self.name}.thresholds_si", "3 finite floats > 0", self.thresholds_si)
            return np.tile(np.array(mu, dtype=np.float64), (len(runs), 1))
        rows = []
        for i in range(len(runs)):
            bank = getattr(runs.scenario(i).controller, "bank", None)     # the chapter-6 controllers
            rows.append(bank().thresholds_si if callable(bank) else THESIS_THRESHOLDS_SI)
        return np.array(rows, dtype=np.float64).reshape(len(runs), 3)

    def fault_estimates(self, runs: Runs) -> np.ndarray:
        """Logged signed ``f_hat_s1`` [m], ``f_hat_s2`` [m/s], ``f_hat_s3`` [Pa], ``(n_runs, n_time, 3)``."""
        self.check_applicable(runs)
        return np.stack([runs.signal(n).astype(np.float64) for n in NUIO_ESTIMATES], axis=2)

    def _score_channels(self, runs: Runs) -> np.ndarray:
        return np.abs(self.fault_estimates(runs)) / self.thresholds(runs)[:, None, :]

    def estimate_size(self, runs: Runs) -> dict[str, np.ndarray]:
        """The logged signed ``f_hat_si``, keyed by the sensor-fault truth signals (SI)."""
        f = self.fault_estimates(runs)
        return {name: f[:, :, c] for c, name in enumerate(SENSOR_TRUTH)}

    #: The bank's vocabulary and true classes, as for the replayed bank.
    isolation_vocabulary = NuioReplay.isolation_vocabulary
    true_class = NuioReplay.true_class

    def predict_class(self, runs: Runs) -> np.ndarray:
        """``"healthy"`` until the alarm; then the bank's logged isolated sensor [DEF-23].

        Code 4 of the bank (several alarmed NUIOs consistent, or none) gives
        ``"multiple"``; while the bank itself has isolated nothing (code 0: no in-loop
        alarm), the channel with the largest score is taken.
        """
        self._check_fitted("threshold_")
        ch = self.score_channels(runs)
        alarm = self.decide(self._arm(self._combine(ch), runs), runs.time_s).astype(bool)
        code = np.nan_to_num(runs.signal(NUIO_ISOLATED).astype(np.float64), nan=0.0).astype(np.int64)
        best = np.array(NUIO_CLASSES)[np.argmax(np.nan_to_num(ch, nan=-1.0, neginf=-1.0), axis=2)]
        names = np.array(["", *NUIO_CLASSES, MULTIPLE], dtype=object)
        cls = np.where(code == 0, best, names[np.clip(code, 0, ISOLATED_UNISOLABLE)]).astype(str)
        return np.where(alarm, cls, HEALTHY)


__all__ = ["LoeStored", "NdoStored", "NuioStored"]
