"""Any in-loop diagnoser output stored in the file, used as it is.

The in-loop residuals of the chapter-5 and chapter-6 schemes (NDO bias residual, LOE
estimate, NUIO fault estimates, ESO disturbance estimates) are logged by their controllers
in the ``diagnoser`` group. :class:`StoredResidual` turns any such signal into a score:
``|x - baseline|`` (or ``x`` itself with ``absolute=False``), one channel per stored
channel, the detection score being the largest channel divided by its ``scale``.
"""

from __future__ import annotations

import numpy as np

from ehadata.diagnosers.base import Diagnoser
from ehadata.diagnosers.runs import Runs
from ehadata.errors import ConfigError


class StoredResidual(Diagnoser):
    """Score from a stored signal.

    Parameters
    ----------
    signal : str
        Name of the stored signal (``(run, time)`` or ``(run, time, channel)``).
    absolute : bool, default True
        Score ``|x - baseline|`` rather than ``x - baseline``.
    baseline : float, default 0.0
        Healthy value of the signal (1.0 for an effectiveness estimate nu_hat).
    scale : float or sequence of float, default 1.0
        Per-channel divisor before the channels are combined by their maximum (e.g. the
        thesis thresholds mu_i of the NUIO bank).
    **common
        See :class:`~ehadata.diagnosers.base.Diagnoser`.
    """

    name = "stored"
    summary = "any stored in-loop residual, |x - baseline| / scale"

    def __init__(self, *, signal: str = "", absolute: bool = True, baseline: float = 0.0, scale=1.0,
                 **common) -> None:
        super().__init__(**common)
        self.signal = signal
        self.absolute = absolute
        self.baseline = baseline
        self.scale = scale

    @property
    def score_kind(self) -> str:
        """``"residual"`` with ``absolute``, else ``"signed-residual"``."""
        return "residual" if self.absolute else "signed-residual"

    @property
    def requires(self) -> tuple[str, ...]:
        if not self.signal:
            raise ConfigError("stored.signal must name a stored signal; got ''")
        return (self.signal,)

    @property
    def channels(self) -> tuple[str, ...]:
        return (self.signal,)

    def _score_channels(self, runs: Runs) -> np.ndarray:
        x = runs.signal(self.signal).astype(np.float64)
        if x.ndim == 2:
            x = x[:, :, None]
        r = x - float(self.baseline)
        if self.absolute:
            r = np.abs(r)
        return r / np.broadcast_to(np.asarray(self.scale, dtype=np.float64), (x.shape[2],))
