"""Position references of the three chapters, with analytic derivatives up to the third.

* ``sine``: q = offset + amplitude sin(2 pi f t + phase); chapter 4 uses
  20 sin(0.2 pi t - pi/2) mm (section 4.4.1), chapter 5 10 + 10 sin(pi t - pi/2) mm (5.44).
* ``smooth-cosine``: q = amplitude (1 - cos(2 pi f t)) (1 - exp(-t/tau)), chapter-6 case 1
  (10 mm, f = 0.5 Hz, tau = 1 s).
* ``multistep``: levels held ``hold_s`` each from t = 0, through the prefilter
  omega^3/(s + omega)^3 ([DEF-13], chapter-6 case 2), starting at rest at 0.
* ``zero``: q = 0 (open loop).

:func:`reference_derivatives` is compiled and evaluated inside the simulation loop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numba as nb
import numpy as np

from ehadata import validation as check
from ehadata import compilation  # noqa: F401  (interleaves the loops compiled below; see ehadata.compilation)
from ehadata.errors import ConfigError, bad_value

REF_ZERO, REF_SINE, REF_SMOOTH_COSINE, REF_MULTISTEP = 0, 1, 2, 3
REFERENCE_KINDS = {"zero": REF_ZERO, "sine": REF_SINE, "smooth-cosine": REF_SMOOTH_COSINE,
                   "multistep": REF_MULTISTEP}
MAX_LEVELS = 32
REF_WIDTH = 4 + MAX_LEVELS


@dataclass(frozen=True, kw_only=True)
class Reference:
    """A position reference; see the module docstring for the kinds.

    Attributes
    ----------
    kind : str
        ``zero``, ``sine``, ``smooth-cosine`` or ``multistep``.
    offset_m, amplitude_m, frequency_hz, phase_rad : float
        Sine parameters (``smooth-cosine`` uses amplitude_m and frequency_hz).
    tau_s : float
        Time constant of the ``smooth-cosine`` envelope.
    levels_m : tuple of float
        ``multistep`` levels (at most 32).
    hold_s : float
        ``multistep`` hold time per level.
    omega_rad_s : float
        ``multistep`` prefilter bandwidth.
    """

    kind: str = "zero"
    offset_m: float = 0.0
    amplitude_m: float = 0.0
    frequency_hz: float = 0.0
    phase_rad: float = 0.0
    tau_s: float = 1.0
    levels_m: tuple[float, ...] = field(default=())
    hold_s: float = 4.0
    omega_rad_s: float = 10.0

    def __post_init__(self) -> None:
        check.choice("reference.kind", self.kind, tuple(REFERENCE_KINDS))
        for name in ("offset_m", "amplitude_m", "phase_rad"):
            check.real(f"reference.{name}", getattr(self, name))
        check.non_negative("reference.frequency_hz", self.frequency_hz)
        for name in ("tau_s", "hold_s", "omega_rad_s"):
            check.positive(f"reference.{name}", getattr(self, name))
        if self.kind == "multistep":
            if not 1 <= len(self.levels_m) <= MAX_LEVELS:
                raise bad_value("reference.levels_m", f"a list of 1 to {MAX_LEVELS} levels", list(self.levels_m))
            for v in self.levels_m:
                if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                    raise bad_value("reference.levels_m", "a list of finite numbers", list(self.levels_m))

    def vector(self) -> np.ndarray:
        r = np.zeros(REF_WIDTH)
        r[0] = REFERENCE_KINDS[self.kind]
        if self.kind == "sine":
            r[1:5] = self.offset_m, self.amplitude_m, 2 * math.pi * self.frequency_hz, self.phase_rad
        elif self.kind == "smooth-cosine":
            r[1:4] = self.amplitude_m, 2 * math.pi * self.frequency_hz, self.tau_s
        elif self.kind == "multistep":
            r[1:4] = len(self.levels_m), self.hold_s, self.omega_rad_s
            r[4:4 + len(self.levels_m)] = self.levels_m
        return r

    def to_dict(self) -> dict:
        d = {"kind": self.kind}
        defaults = Reference()
        for name in ("offset_m", "amplitude_m", "frequency_hz", "phase_rad", "tau_s", "hold_s", "omega_rad_s"):
            if getattr(self, name) != getattr(defaults, name):
                d[name] = getattr(self, name)
        if self.levels_m:
            d["levels_m"] = list(self.levels_m)
        return d

    @classmethod
    def from_dict(cls, table) -> "Reference":
        if not isinstance(table, dict):
            raise bad_value("reference", "a table", table)
        known = set(cls.__dataclass_fields__)
        for key in table:
            if key not in known:
                raise ConfigError(f"reference.{key} is not a reference field; allowed: {', '.join(sorted(known))}")
        table = dict(table)
        if "levels_m" in table:
            if not isinstance(table["levels_m"], (list, tuple)):
                raise bad_value("reference.levels_m", "a list of numbers", table["levels_m"])
            table["levels_m"] = tuple(table["levels_m"])
        return cls(**table)


#: The thesis references (SI).
CH4_REFERENCE = Reference(kind="sine", amplitude_m=0.020, frequency_hz=0.1, phase_rad=-math.pi / 2)
CH5_REFERENCE = Reference(kind="sine", offset_m=0.010, amplitude_m=0.010, frequency_hz=0.5,
                          phase_rad=-math.pi / 2)
CH6_CASE1_REFERENCE = Reference(kind="smooth-cosine", amplitude_m=0.010, frequency_hz=0.5, tau_s=1.0)
CH6_CASE2_REFERENCE = Reference(kind="multistep", levels_m=(0.0, 0.010, 0.020, 0.005, 0.015, 0.0),
                                hold_s=4.0, omega_rad_s=10.0)


@nb.njit(cache=True)
def reference_derivatives(t, rp, out):
    """Write [q, q', q'', q'''] at time ``t`` for reference vector ``rp`` into ``out``."""
    kind = int(rp[0])
    if kind == REF_SINE:
        off, a, w, ph = rp[1], rp[2], rp[3], rp[4]
        s = math.sin(w * t + ph)
        c = math.cos(w * t + ph)
        out[0] = off + a * s
        out[1] = a * w * c
        out[2] = -a * w * w * s
        out[3] = -a * w * w * w * c
    elif kind == REF_SMOOTH_COSINE:
        a, w, tau = rp[1], rp[2], rp[3]
        # q = a g(t) h(t), g = 1 - cos(w t), h = 1 - exp(-t/tau)
        c = math.cos(w * t)
        s = math.sin(w * t)
        e = math.exp(-t / tau)
        g0, g1, g2, g3 = 1.0 - c, w * s, w * w * c, -w * w * w * s
        h0, h1, h2, h3 = 1.0 - e, e / tau, -e / tau**2, e / tau**3
        out[0] = a * g0 * h0
        out[1] = a * (g1 * h0 + g0 * h1)
        out[2] = a * (g2 * h0 + 2.0 * g1 * h1 + g0 * h2)
        out[3] = a * (g3 * h0 + 3.0 * g2 * h1 + 3.0 * g1 * h2 + g0 * h3)
    elif kind == REF_MULTISTEP:
        n = int(rp[1])
        hold, w = rp[2], rp[3]
        out[0] = 0.0
        out[1] = 0.0
        out[2] = 0.0
        out[3] = 0.0
        prev = 0.0
        for j in range(n):
            tj = j * hold
            if t < tj:
                break
            dl = rp[4 + j] - prev
            prev = rp[4 + j]
            tau = t - tj
            wt = w * tau
            e = math.exp(-wt)
            # step response of w^3/(s+w)^3 and its derivatives
            out[0] += dl * (1.0 - e * (1.0 + wt + 0.5 * wt * wt))
            out[1] += dl * 0.5 * w * wt * wt * e
            out[2] += dl * w * w * e * (wt - 0.5 * wt * wt)
            out[3] += dl * w * w * w * e * (1.0 - 2.0 * wt + 0.5 * wt * wt)
    else:
        out[0] = 0.0
        out[1] = 0.0
        out[2] = 0.0
        out[3] = 0.0
