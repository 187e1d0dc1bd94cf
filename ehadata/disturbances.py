"""Disturbance and model-uncertainty presets (docs/model.md §2, [DEF-4]).

The mechanical disturbance is ``phi_1 = -(F_fric(x2) + F_ext(t))/m + Delta_1`` with
``F_fric = k_v x2 + F_c tanh(x2/v_s)`` (RES-3, RES-4) and
``F_ext = F_0 + F_a sin(2 pi f_F t)``; the matched flow disturbance is
``Q_Li(t) = Q_a sin(2 pi f_Q t)`` (3.1), (3.7). ``Delta_1, Delta_2`` (3.5) are realised as the
relative mismatch of B, beta_e and C_0 between the true plant and the nominal model.
Everything is switched on at ``start_s`` (the chapter-5 schedule switches them on at 10 s).
The ``ch6case3`` preset adds the case-3 leakage term ``Q_f`` as a disturbance from 10 s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace

import numpy as np

from ehadata import validation as check
from ehadata.presets import from_preset_or_table


@dataclass(frozen=True, kw_only=True)
class Disturbance:
    """Friction, external load, matched flow disturbance and parameter mismatch.

    Attributes
    ----------
    viscous_friction_n_s_m : float
        k_v [N s/m] of the friction force.
    coulomb_friction_n : float
        F_c [N] of the friction force.
    stribeck_velocity_m_s : float
        Smoothing velocity v_s [m/s] of tanh(x2/v_s), RES-4.
    load_offset_n, load_amplitude_n, load_frequency_hz : float
        External load F_ext(t) = F_0 + F_a sin(2 pi f_F t) [N]; positive opposes positive motion.
    flow_amplitude_m3_s, flow_frequency_hz : float
        Matched flow disturbance Q_Li(t) = Q_a sin(2 pi f_Q t) [m^3/s].
    damping_mismatch, bulk_modulus_mismatch, leakage_mismatch : float
        Relative errors delta of B, beta_e, C_0 (true = nominal (1 + delta)), each in (-1, 1).
    start_s : float
        Time [s] at which all of the above switch on (0 = always).
    leak_coefficient, leak_start_s : float
        Extra leakage C_t [m^3/(s sqrt Pa)] acting as a disturbance from ``leak_start_s``
        (ch6 case 3); 0 = none.
    """

    viscous_friction_n_s_m: float = 0.0
    coulomb_friction_n: float = 0.0
    stribeck_velocity_m_s: float = 1e-3
    load_offset_n: float = 0.0
    load_amplitude_n: float = 0.0
    load_frequency_hz: float = 0.5
    flow_amplitude_m3_s: float = 0.0
    flow_frequency_hz: float = 1.0
    damping_mismatch: float = 0.0
    bulk_modulus_mismatch: float = 0.0
    leakage_mismatch: float = 0.0
    start_s: float = 0.0
    leak_coefficient: float = 0.0
    leak_start_s: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            where = f"disturbance.{f.name}"
            if f.name.endswith("_mismatch"):
                check.real(where, value, low=-1.0, high=1.0, low_open=True, high_open=True)
            elif f.name == "stribeck_velocity_m_s":
                check.positive(where, value)
            elif f.name in ("load_offset_n", "load_amplitude_n", "flow_amplitude_m3_s"):
                check.real(where, value)
            else:
                check.non_negative(where, value)

    def vector(self) -> np.ndarray:
        """Pack for the compiled plant (layout: :data:`DISTURBANCE_VECTOR`)."""
        return np.array(
            [
                self.viscous_friction_n_s_m,
                self.coulomb_friction_n,
                1.0 / self.stribeck_velocity_m_s,
                self.load_offset_n,
                self.load_amplitude_n,
                2.0 * math.pi * self.load_frequency_hz,
                self.flow_amplitude_m3_s,
                2.0 * math.pi * self.flow_frequency_hz,
                self.start_s,
                self.leak_coefficient,
                self.leak_start_s,
            ],
            dtype=np.float64,
        )


DISTURBANCE_VECTOR = ("viscous", "coulomb", "inv_stribeck", "load_offset", "load_amplitude",
                      "load_omega", "flow_amplitude", "flow_omega", "start_s", "leak_ct", "leak_start_s")

_LIGHT = Disturbance(
    viscous_friction_n_s_m=10.0,
    coulomb_friction_n=50.0,
    load_amplitude_n=100.0,
    load_frequency_hz=0.5,
    flow_amplitude_m3_s=2e-7,
    flow_frequency_hz=1.0,
    damping_mismatch=0.10,
    bulk_modulus_mismatch=0.05,
    leakage_mismatch=0.20,
)

#: The presets of docs/model.md §2.3 (all are choices, not thesis data).
PRESETS: dict[str, Disturbance] = {
    "ideal": Disturbance(),
    "light": _LIGHT,
    "heavy": replace(_LIGHT, load_offset_n=3800.0),
    "ch6case3": replace(
        _LIGHT,
        viscous_friction_n_s_m=20.0,
        coulomb_friction_n=100.0,
        load_amplitude_n=0.0,
        leak_coefficient=2.5e-8,
        leak_start_s=10.0,
    ),
    # ch6 cases 1-2: friction 10 x2 + 50 tanh plus light Q_Li and mismatch, no external load
    "ch6": replace(_LIGHT, load_amplitude_n=0.0),
}


def disturbance_from_config(value, *, field: str = "disturbance") -> Disturbance:
    """A preset name, or a table ``{preset = "light", <field> = value, ...}`` overriding it."""
    return from_preset_or_table(value, PRESETS, Disturbance, field=field, what="disturbance")
