"""Open-loop controller: plays a prescribed valve voltage.

Profiles (``valve_voltage`` table of a scenario):

* ``{kind = "constant", value_v}``
* ``{kind = "step", initial_v, final_v, step_s}``
* ``{kind = "sine", amplitude_v, frequency_hz, offset_v = 0, phase_rad = 0}``
* ``{kind = "sampled", time_s = [...], voltage_v = [...]}`` — zero-order hold of the last
  sample at or before t (before the first sample: the first value).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import ClassVar

import numba as nb
import numpy as np

from ehadata import compilation  # noqa: F401  (interleaves the loops compiled below; see ehadata.compilation)
from ehadata import validation as check
from ehadata.controllers.base import Controller
from ehadata.errors import ConfigError, bad_value

KINDS = {"constant": 0, "step": 1, "sine": 2, "sampled": 3}
_FIELDS = {
    "constant": {"value_v"},
    "step": {"initial_v", "final_v", "step_s"},
    "sine": {"amplitude_v", "frequency_hz", "offset_v", "phase_rad"},
    "sampled": {"time_s", "voltage_v"},
}
_REQUIRED = {"constant": {"value_v"}, "step": {"final_v", "step_s"}, "sine": {"amplitude_v", "frequency_hz"},
             "sampled": {"time_s", "voltage_v"}}


@nb.njit(cache=True)
def _open_loop_kernel(t, y, ref, x_true, u_prev, p, s, log):
    kind = int(p[0])
    if kind == 0:
        return p[1]
    if kind == 1:
        return p[2] if t >= p[3] else p[1]
    if kind == 2:
        return p[3] + p[1] * math.sin(2.0 * math.pi * p[2] * t + p[4])
    n = int(p[1])
    i = int(s[0])
    while i + 1 < n and p[2 + i + 1] <= t:
        i += 1
    s[0] = i
    return p[2 + n + i]


@dataclass(frozen=True, kw_only=True)
class OpenLoop(Controller):
    """Plays ``profile`` (see the module docstring); no feedback, no diagnoser."""

    profile: dict = field(default_factory=lambda: {"kind": "constant", "value_v": 0.0})

    name: ClassVar[str] = "open-loop"
    family: ClassVar[str] = "open-loop"
    state_names: ClassVar[tuple[str, ...]] = ("sample_index",)
    default_sample_time_s: ClassVar[float] = 2e-4
    kernel = staticmethod(_open_loop_kernel)

    def __post_init__(self) -> None:
        p = self.profile
        if not isinstance(p, dict):
            raise bad_value("valve_voltage", "a table with a kind", p)
        kind = check.choice("valve_voltage.kind", p.get("kind"), tuple(KINDS))
        for key in p:
            if key != "kind" and key not in _FIELDS[kind]:
                raise ConfigError(f"valve_voltage.{key} is not a field of a {kind} profile; allowed: "
                                  f"{', '.join(sorted(_FIELDS[kind]))}")
        for key in _REQUIRED[kind]:
            if key not in p:
                raise ConfigError(f"valve_voltage.{key} is required for a {kind} profile")
        if kind == "sampled":
            t, v = p["time_s"], p["voltage_v"]
            if not isinstance(t, (list, tuple)) or not isinstance(v, (list, tuple)) or len(t) != len(v) or not t:
                raise ConfigError("valve_voltage.time_s and valve_voltage.voltage_v must be non-empty lists "
                                  f"of equal length; got {len(t) if hasattr(t, '__len__') else t!r} and "
                                  f"{len(v) if hasattr(v, '__len__') else v!r}")
            ta = np.asarray(t, dtype=float)
            bad = np.flatnonzero(~np.isfinite(ta) | np.append(False, np.diff(ta) <= 0))
            if bad.size:   # name the first offending entry, not the whole (possibly long) list
                raise bad_value(f"valve_voltage.time_s[{bad[0]}]", "finite and greater than the previous time",
                                t[bad[0]])
            bad = np.flatnonzero(~np.isfinite(np.asarray(v, dtype=float)))
            if bad.size:
                raise bad_value(f"valve_voltage.voltage_v[{bad[0]}]", "a finite voltage", v[bad[0]])
        else:
            for key in _FIELDS[kind]:
                if key in p:
                    check.real(f"valve_voltage.{key}", p[key], low=0.0 if key == "frequency_hz" else None)

    def parameters(self, nominal, sample_time_s) -> np.ndarray:
        p = self.profile
        kind = p["kind"]
        if kind == "constant":
            return np.array([0.0, p["value_v"]])
        if kind == "step":
            return np.array([1.0, p.get("initial_v", 0.0), p["final_v"], p["step_s"]])
        if kind == "sine":
            return np.array([2.0, p["amplitude_v"], p["frequency_hz"], p.get("offset_v", 0.0),
                             p.get("phase_rad", 0.0)])
        t = np.asarray(p["time_s"], dtype=float)
        return np.concatenate([[3.0, len(t)], t, np.asarray(p["voltage_v"], dtype=float)])

    def initial_state(self, y0, ref0, params) -> np.ndarray:
        return np.zeros(1)
