"""Sensor models: seeded noise and quantisation of position, velocity and pressure (docs/model.md §8).

Measurements are ``y_i = Q_i(x_i + f_si + n_i)``: the true state, the sensor fault, white
Gaussian noise of standard deviation ``sigma_i`` and a mid-tread quantiser of step ``q_i``.
The thesis uses ideal sensors (preset ``ideal``); the ``realistic`` preset uses the rig's
position resolution 0.005 mm (Table 3.1), and for velocity and pressure a 16-bit DAQ over
+-1 m/s and +-20 MPa with the noise levels of docs/model.md §8 (0.5 mm/s, 0.01 bar).
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from ehadata import validation as check
from ehadata.presets import from_preset_or_table

_DAQ_LEVELS = 2.0**16


@dataclass(frozen=True, kw_only=True)
class SensorModel:
    """Noise standard deviations and quantisation steps of the three sensors (SI).

    Attributes
    ----------
    position_noise_m, velocity_noise_m_s, pressure_noise_pa : float
        Standard deviation of the additive white noise.
    position_step_m, velocity_step_m_s, pressure_step_pa : float
        Quantisation step (0 = none).
    """

    position_noise_m: float = 0.0
    velocity_noise_m_s: float = 0.0
    pressure_noise_pa: float = 0.0
    position_step_m: float = 0.0
    velocity_step_m_s: float = 0.0
    pressure_step_pa: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            check.non_negative(f"sensors.{f.name}", getattr(self, f.name))

    @property
    def is_ideal(self) -> bool:
        return all(getattr(self, f.name) == 0 for f in fields(self))

    def vector(self) -> np.ndarray:
        """Layout: [noise x3 (pos, vel, pres), step x3]."""
        return np.array([self.position_noise_m, self.velocity_noise_m_s, self.pressure_noise_pa,
                         self.position_step_m, self.velocity_step_m_s, self.pressure_step_pa])


PRESETS = {
    "ideal": SensorModel(),
    "realistic": SensorModel(
        position_noise_m=0.0,
        velocity_noise_m_s=0.5e-3,
        pressure_noise_pa=1e3,
        position_step_m=5e-6,
        velocity_step_m_s=2.0 / _DAQ_LEVELS,
        pressure_step_pa=40e6 / _DAQ_LEVELS,
    ),
}


def sensors_from_config(value, *, field: str = "sensors") -> SensorModel:
    """A preset name, or a table ``{preset = "realistic", <field> = value, ...}``."""
    return from_preset_or_table(value, PRESETS, SensorModel, field=field, what="sensor")
