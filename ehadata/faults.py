"""Fault models (docs/model.md §3): internal leakage, loss of effectiveness, valve bias, sensor faults.

Any number of faults may be active at once. Each fault has an onset ``onset_s`` and an
optional end ``end_s`` (the fault is removed then); the simulator steps exactly to both.

* :class:`Leakage` — ``C_t(t) = C_t0 (1 - exp(-alpha (t - T_m)))`` for t >= T_m (3.9), adding
  ``C_t sqrt|P_L| sgn P_L`` to the leakage flow (3.8).
* :class:`LossOfEffectiveness` — ``u_f = nu(t) u`` (2.1), (3.10): nu steps (or ramps over
  ``ramp_s``) from 1 to ``nu_final``.
* :class:`ValveBias` — ``u_f = nu u + zeta_u``: an independent valve offset [V] (docs/model.md §3.2).
* :class:`SensorFault` — ``y_i = x_i + f_si`` with ``f' = d_s f + theta(t)`` integrated from the
  onset (6.2), or a step bias ``f = b`` when ``theta.kind == "step"``.

Ground truth per sample (docs/model.md §3.4): each fault component's magnitude (``C_t(t)``, ``1 - nu``,
``zeta_u``, ``f_si``) and an active flag ``t >= onset and |magnitude| > 1 % of the steady one``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import ClassVar

import numpy as np

from ehadata import validation as check
from ehadata.errors import ConfigError, bad_value

#: Ground-truth channels, one per fault component, in this order.
TRUTH_CHANNELS = ("leakage", "loe", "valve_bias", "sensor_position", "sensor_velocity", "sensor_pressure")
#: Units of the ground-truth magnitudes, per channel.
TRUTH_UNITS = ("m^3/(s*Pa^0.5)", "1", "V", "m", "m/s", "Pa")
#: Fraction of the steady magnitude above which a fault counts as active (docs/model.md §3.4).
ACTIVE_FRACTION = 0.01

# Fault-table layout used by the compiled simulator: one row per fault.
FT_KIND, FT_ONSET, FT_END = 0, 1, 2
FT_P0 = 3  # first kind-specific parameter
FT_WIDTH = 11
FT_STEADY = FT_WIDTH - 1  # the fault's steady magnitude, for the active flag
KIND_NONE, KIND_LEAKAGE, KIND_LOE, KIND_VBIAS, KIND_SENSOR = 0, 1, 2, 3, 4
THETA_KINDS = ("constant", "sine", "sawtooth", "ramp", "step")
SENSOR_CHANNELS = ("position", "velocity", "pressure")
SENSOR_UNITS = ("m", "m/s", "Pa")


@dataclass(frozen=True, kw_only=True)
class _Fault:
    onset_s: float
    end_s: float | None = None

    kind: ClassVar[str] = ""
    component: ClassVar[str] = "actuator"

    def _check_times(self, where: str) -> None:
        check.real(f"{where}.onset_s", self.onset_s, low=0.0)
        if self.end_s is not None:
            check.real(f"{where}.end_s", self.end_s, low=self.onset_s, low_open=True)

    def row(self) -> np.ndarray:
        """The fault-table row for the compiled simulator."""
        r = np.zeros(FT_WIDTH)
        r[FT_ONSET] = self.onset_s
        r[FT_END] = math.inf if self.end_s is None else self.end_s
        r[FT_STEADY] = self.magnitude
        return r

    def to_dict(self) -> dict:
        d = {"kind": self.kind}
        for f in fields(self):
            v = getattr(self, f.name)
            if v is None:
                continue
            d[f.name] = v.to_dict() if hasattr(v, "to_dict") else v
        return d


@dataclass(frozen=True, kw_only=True)
class Leakage(_Fault):
    """Internal leakage fault (3.8)-(3.9).

    Attributes
    ----------
    ct0 : float
        Final leakage coefficient C_t0 [m^3/(s sqrt Pa)], in [0, 1e-6].
    alpha_per_s : float
        Evolution rate alpha [1/s] (small = incipient, large = abrupt; ``inf`` = step).
    """

    ct0: float
    alpha_per_s: float = 10.0
    kind: ClassVar[str] = "leakage"

    def validate(self, where: str) -> None:
        self._check_times(where)
        check.real(f"{where}.ct0", self.ct0, low=0.0, high=1e-6)
        check.real(f"{where}.alpha_per_s", self.alpha_per_s, low=0.0, low_open=True, finite=False)

    @property
    def magnitude(self) -> float:
        return float(self.ct0)

    def row(self):
        r = super().row()
        r[FT_KIND] = KIND_LEAKAGE
        r[FT_P0], r[FT_P0 + 1] = self.ct0, self.alpha_per_s
        return r


@dataclass(frozen=True, kw_only=True)
class LossOfEffectiveness(_Fault):
    """Loss of effectiveness nu(t) of the valve (2.1), (3.10).

    Attributes
    ----------
    nu_final : float
        Effectiveness after the fault, in [0, 1] (1 = healthy, 0 = outage).
    ramp_s : float
        Duration [s] of a linear ramp from 1 to ``nu_final``; 0 = step.
    """

    nu_final: float
    ramp_s: float = 0.0
    kind: ClassVar[str] = "loe"

    def validate(self, where: str) -> None:
        self._check_times(where)
        check.real(f"{where}.nu_final", self.nu_final, low=0.0, high=1.0)
        check.real(f"{where}.ramp_s", self.ramp_s, low=0.0)

    @property
    def magnitude(self) -> float:
        return 1.0 - float(self.nu_final)

    def row(self):
        r = super().row()
        r[FT_KIND] = KIND_LOE
        r[FT_P0], r[FT_P0 + 1] = self.nu_final, self.ramp_s
        return r


@dataclass(frozen=True, kw_only=True)
class ValveBias(_Fault):
    """Valve offset zeta_u [V] added to the command after saturation (docs/model.md §3.2)."""

    bias_v: float
    kind: ClassVar[str] = "valve_bias"

    def validate(self, where: str) -> None:
        self._check_times(where)
        check.real(f"{where}.bias_v", self.bias_v, low=-10.0, high=10.0)

    @property
    def magnitude(self) -> float:
        return float(self.bias_v)

    def row(self):
        r = super().row()
        r[FT_KIND] = KIND_VBIAS
        r[FT_P0] = self.bias_v
        return r


@dataclass(frozen=True, kw_only=True)
class Theta:
    """Input theta(t) of a sensor-fault system f' = d_s f + theta (6.2), in [f]/s.

    Attributes
    ----------
    kind : str
        ``constant``: theta = offset; ``sine``: offset + amplitude sin(2 pi f t + phase);
        ``sawtooth``: offset + amplitude saw(2 pi f t + phase) with MATLAB's saw(x) = 2 frac(x/2pi) - 1;
        ``ramp``: offset + slope (t - onset); ``step``: no dynamics, f = offset from the onset.
        t is absolute simulation time (as in the thesis profiles).
    """

    kind: str = "constant"
    offset: float = 0.0
    amplitude: float = 0.0
    frequency_hz: float = 0.0
    phase_rad: float = 0.0
    slope: float = 0.0

    def validate(self, where: str) -> None:
        check.choice(f"{where}.kind", self.kind, THETA_KINDS)
        for name in ("offset", "amplitude", "phase_rad", "slope"):
            check.real(f"{where}.{name}", getattr(self, name))
        check.real(f"{where}.frequency_hz", self.frequency_hz, low=0.0)

    def to_dict(self) -> dict:
        return {f.name: getattr(self, f.name) for f in fields(self)}


@dataclass(frozen=True, kw_only=True)
class SensorFault(_Fault):
    """Additive sensor fault f_si on position, velocity or pressure (docs/model.md §3.3).

    Attributes
    ----------
    sensor : str
        ``position`` (f in m), ``velocity`` (m/s) or ``pressure`` (Pa).
    d_s_per_s : float
        Pole d_s [1/s] of (6.2), in [-1000, 0] (0 = pure integrator, i.e. drift).
    theta : Theta
        The driving input.
    """

    sensor: str
    theta: Theta = field(default_factory=Theta)
    d_s_per_s: float = -1.0
    component: ClassVar[str] = "sensor"

    @property
    def kind(self) -> str:  # type: ignore[override]
        return f"sensor_{self.sensor}"

    def validate(self, where: str) -> None:
        self._check_times(where)
        check.choice(f"{where}.sensor", self.sensor, SENSOR_CHANNELS)
        check.real(f"{where}.d_s_per_s", self.d_s_per_s, low=-1000.0, high=0.0)
        self.theta.validate(f"{where}.theta")
        if self.theta.kind not in ("step",) and self.d_s_per_s == 0 and self.theta.kind == "constant" \
                and self.theta.offset == 0:
            raise ConfigError(f"{where}.theta is zero with d_s_per_s = 0: the fault would never appear")

    @property
    def magnitude(self) -> float:
        """Steady bias: offset/|d_s| (offset for a step, or the drift rate when d_s = 0)."""
        th = self.theta
        if th.kind == "step" or self.d_s_per_s == 0:
            return float(th.offset)
        return float(th.offset / -self.d_s_per_s)

    def to_dict(self) -> dict:
        d = super().to_dict()
        d.pop("sensor")
        d["kind"] = self.kind
        return d

    def row(self):
        r = super().row()
        th = self.theta
        r[FT_KIND] = KIND_SENSOR
        r[FT_P0] = SENSOR_CHANNELS.index(self.sensor)
        r[FT_P0 + 1] = self.d_s_per_s
        r[FT_P0 + 2] = THETA_KINDS.index(th.kind)
        r[FT_P0 + 3] = th.offset
        r[FT_P0 + 4] = th.amplitude
        r[FT_P0 + 5] = 2.0 * math.pi * th.frequency_hz
        r[FT_P0 + 6] = th.slope if th.kind == "ramp" else th.phase_rad
        return r


Fault = Leakage | LossOfEffectiveness | ValveBias | SensorFault

_FAULT_CLASSES = {"leakage": Leakage, "loe": LossOfEffectiveness, "valve_bias": ValveBias}
FAULT_KINDS = ("leakage", "loe", "valve_bias", "sensor_position", "sensor_velocity", "sensor_pressure")


def fault_from_dict(table: dict, *, where: str, duration_s: float) -> Fault:
    """Build and validate one ``[[faults]]`` table.

    Raises
    ------
    ConfigError
        Unknown kind or field, a value out of range, or an onset at or after ``duration_s``.
    """
    if not isinstance(table, dict):
        raise bad_value(where, "a table", table)
    table = dict(table)
    kind = check.choice(f"{where}.kind", table.pop("kind", None), FAULT_KINDS)
    if kind.startswith("sensor_"):
        cls = SensorFault
        theta = table.pop("theta", {"kind": "constant"})
        if not isinstance(theta, dict):
            raise bad_value(f"{where}.theta", "a table", theta)
        known_theta = {f.name for f in fields(Theta)}
        for key in theta:
            if key not in known_theta:
                raise ConfigError(f"{where}.theta.{key} is not a theta field; allowed: "
                                  f"{', '.join(sorted(known_theta))}")
        extra = {"sensor": kind.removeprefix("sensor_"), "theta": Theta(**theta)}
    else:
        cls = _FAULT_CLASSES[kind]
        extra = {}
    known = {f.name for f in fields(cls)} - {"sensor", "theta"}
    for key in table:
        if key not in known:
            raise ConfigError(f"{where}.{key} is not a field of a {kind} fault; allowed: kind, "
                              f"{', '.join(sorted(known | ({'theta'} if extra else set())))}")
    if "onset_s" not in table:
        raise ConfigError(f"{where}.onset_s is required: a float in [0, duration_s)")
    try:
        fault = cls(**table, **extra)
    except TypeError as exc:  # a required field is missing
        missing = str(exc).split("argument")[-1].strip(": '")
        raise ConfigError(f"{where}: missing required field {missing}") from None
    fault.validate(where)
    if fault.onset_s >= duration_s:
        raise bad_value(f"{where}.onset_s", f"a float in [0, duration_s = {duration_s})", fault.onset_s)
    return fault


def fault_table(faults: tuple, n_rows: int) -> np.ndarray:
    """Stack fault rows, padded with empty rows to ``n_rows``."""
    table = np.zeros((n_rows, FT_WIDTH))
    table[:, FT_END] = math.inf
    for i, f in enumerate(faults):
        table[i] = f.row()
    return table
