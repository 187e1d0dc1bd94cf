"""Fault diagnosers for offline evaluation, on one contract (:mod:`~ehadata.diagnosers.base`).

:data:`DIAGNOSERS` maps registry names to classes:

========================  =====================================================  =========
name                      what                                                   isolates
========================  =====================================================  =========
``fdtde-stored``          ch4 TDE residual as logged in the loop (4.13)-(4.16)   no
``fdtde-replay``          ch4 TDE residual recomputed offline (any gains/rate)   no
``ekf``, ``ukf``          filterpy EKF / UKF on the plant model, NIS chi-square  no
``pca``                   PCA T^2 / SPE on windowed features                     no
``iforest``               isolation forest on windowed features                  no
``random-forest``         random-forest window classifier                        yes
``minirocket``            MiniRocket window features + logistic regression       yes
``nuio-replay``           ch6 NUIO bank |f_hat_si|/mu_i recomputed offline       yes
``eso-replay``            ch6 ESO estimates |phi_hat| recomputed offline         no
``ndo-replay``            ch5 NDO-2 bias and RLS 1 - nu_hat recomputed offline   no
``ndo-stored``            ch5 NDO-2 bias residual as logged in the loop (5.22)   no
``loe-stored``            ch5 RLS loss 1 - nu_hat as logged in the loop          no
``nuio-stored``           ch6 NUIO bank |f_hat_si|/mu_i and class, as logged     yes
``stored``                any stored in-loop residual (NDO, NUIO, ESO outputs)   no
========================  =====================================================  =========

``stored`` needs ``signal=...`` and is therefore not part of the default report; ``ukf`` is
left out of it for time (:data:`DEFAULT_REPORT`).
"""

from ehadata.diagnosers.base import Diagnoser, NotFittedError
from ehadata.diagnosers.fdtde import FdtdeReplay, FdtdeStored
from ehadata.diagnosers.inloop import LoeStored, NdoStored, NuioStored
from ehadata.diagnosers.kalman import Ekf, Ukf
from ehadata.diagnosers.learned import IsolationForestDetector, PcaT2Spe, RandomForestIsolator, grouped_folds
from ehadata.diagnosers.minirocket import MiniRocketIsolator
from ehadata.diagnosers.observers import EsoReplay, NdoReplay, NuioReplay
from ehadata.diagnosers.runs import HEALTHY, Runs
from ehadata.diagnosers.stored import StoredResidual
from ehadata.errors import ConfigError

DIAGNOSERS: dict[str, type[Diagnoser]] = {
    c.name: c for c in (FdtdeStored, FdtdeReplay, Ekf, Ukf, PcaT2Spe, IsolationForestDetector,
                        RandomForestIsolator, MiniRocketIsolator, NuioReplay, EsoReplay, NdoReplay, NdoStored, LoeStored,
                        NuioStored, StoredResidual)
}
#: Diagnosers ``ehadata report`` tries by default: every registered one except ``stored``
#: (it needs ``signal=``) and ``ukf``. The UKF runs the same model and NIS test as the EKF at
#: about twice its cost (~65 us against ~30 us per filter step, 11 sigma points), so that the
#: report on the quickstart file (160 runs x 10 s at 1 kHz) stays around a minute; ask for it
#: with ``--diagnosers``.
DEFAULT_REPORT = tuple(n for n in DIAGNOSERS if n not in ("stored", "ukf"))


def make_diagnoser(name: str, **params) -> Diagnoser:
    """Instantiate the registered diagnoser ``name``.

    Raises
    ------
    ConfigError
        Unknown name (the message lists the allowed ones).
    """
    if name not in DIAGNOSERS:
        raise ConfigError(f"--diagnoser must be one of {', '.join(DIAGNOSERS)}; got {name!r}")
    return DIAGNOSERS[name](**params)


__all__ = ["DIAGNOSERS", "Diagnoser", "Ekf", "EsoReplay", "NdoReplay", "NuioReplay", "FdtdeReplay", "FdtdeStored", "HEALTHY",
           "IsolationForestDetector", "LoeStored", "MiniRocketIsolator", "NdoStored", "NotFittedError", "NuioStored", "PcaT2Spe", "RandomForestIsolator", "Runs",
           "StoredResidual", "Ukf", "DEFAULT_REPORT", "grouped_folds", "make_diagnoser"]
