"""Plant parameters of the valve-controlled EHA (thesis Table 3.2, docs/model.md §1.2).

All values are SI. :class:`PlantParameters` is the *nominal* model the controllers use;
the simulated (true) plant may differ from it by the relative mismatches of a
:class:`ehadata.disturbances.Disturbance` (docs/model.md §2.2).
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace

import numpy as np

from ehadata import validation as check
from ehadata.errors import ConfigError


@dataclass(frozen=True, kw_only=True)
class PlantParameters:
    """Physical parameters of the actuator, Table 3.2.

    Attributes
    ----------
    bulk_modulus_pa : float
        Effective bulk modulus beta_e [Pa].
    valve_gain : float
        Valve flow gain k_t [m^3 s^-1 V^-1 Pa^-1/2], (3.2).
    damping_n_s_m : float
        Viscous damping B [N s/m], (3.4).
    mass_kg : float
        Moving mass m [kg].
    area_m2 : float
        Effective piston area A [m^2].
    supply_pressure_pa : float
        Supply pressure P_s [Pa].
    control_volume_m3 : float
        Total compressed volume V_c [m^3], (3.1).
    leakage_coefficient : float
        Nominal cross-port leakage C_0 [m^3/(s Pa)], (3.3).
    orifice_transition_pa : float
        Pressure p_tr [Pa] of the laminar-turbulent transition of the leakage-fault orifice
        (docs/model.md §11): the fault flow is ``C_t P_L (P_L^2 + p_tr^2)^(-1/4)``, which equals the
        thesis law ``C_t sqrt|P_L| sgn(P_L)`` (3.8) for ``|P_L| >> p_tr``. ``0`` gives the
        thesis-exact law, whose infinite slope at ``P_L = 0`` the simulator meets with its
        finest leakage step near ``P_L = 0`` (docs/model.md §11). Default 1 kPa, which changes
        the fault flow by less than 0.3 % above 0.1 bar.
    """

    bulk_modulus_pa: float = 1.25e9
    valve_gain: float = 3.2e-8
    damping_n_s_m: float = 450.0
    mass_kg: float = 4.5
    area_m2: float = 4e-4
    supply_pressure_pa: float = 16e6
    control_volume_m3: float = 6e-5
    leakage_coefficient: float = 1.2e-11
    orifice_transition_pa: float = 1e3

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name in ("leakage_coefficient", "orifice_transition_pa", "damping_n_s_m"):
                check.non_negative(f"plant.{f.name}", value)
            else:
                check.positive(f"plant.{f.name}", value)

    # Derived constants of (3.6), docs/model.md §1.3 -------------------------------------------------
    @property
    def hydraulic_gain(self) -> float:
        """4 beta_e / V_c [Pa/m^3]."""
        return 4.0 * self.bulk_modulus_pa / self.control_volume_m3

    @property
    def b_over_m(self) -> float:
        """B/m [1/s]."""
        return self.damping_n_s_m / self.mass_kg

    @property
    def w_a(self) -> float:
        """w_a = A/m [m^2/kg]."""
        return self.area_m2 / self.mass_kg

    @property
    def p_a(self) -> float:
        """p_a = 4 beta_e k_t / V_c [Pa s^-1 V^-1 Pa^-1/2]."""
        return self.hydraulic_gain * self.valve_gain

    @property
    def p_b(self) -> float:
        """p_b = 4 beta_e A / V_c [Pa/m]."""
        return self.hydraulic_gain * self.area_m2

    @property
    def p_c(self) -> float:
        """p_c = 4 beta_e C_0 / V_c [1/s]."""
        return self.hydraulic_gain * self.leakage_coefficient

    def with_mismatch(self, *, damping: float, bulk_modulus: float, leakage: float) -> "PlantParameters":
        """The true plant: B, beta_e and C_0 scaled by ``1 + delta`` (docs/model.md §2.2)."""
        return replace(
            self,
            damping_n_s_m=self.damping_n_s_m * (1.0 + damping),
            bulk_modulus_pa=self.bulk_modulus_pa * (1.0 + bulk_modulus),
            leakage_coefficient=self.leakage_coefficient * (1.0 + leakage),
        )

    def vector(self) -> np.ndarray:
        """Pack the derived constants for the compiled plant (layout: :data:`PLANT_VECTOR`)."""
        return np.array(
            [
                self.b_over_m,
                self.w_a,
                self.p_a,
                self.p_b,
                self.p_c,
                self.supply_pressure_pa,
                self.hydraulic_gain,
                1.0 / self.mass_kg,
                self.orifice_transition_pa,
                self.area_m2,
            ],
            dtype=np.float64,
        )

    @classmethod
    def from_dict(cls, table: dict, *, field_prefix: str = "plant") -> "PlantParameters":
        """Build from a ``[plant]`` table, refusing unknown names."""
        known = {f.name for f in fields(cls)}
        for key in table:
            if key not in known:
                raise ConfigError(
                    f"{field_prefix}.{key} is not a plant parameter; allowed: {', '.join(sorted(known))}"
                )
        return cls(**table)


#: Layout of :meth:`PlantParameters.vector` (index -> meaning), shared with :mod:`ehadata.plant`.
PLANT_VECTOR = ("b_over_m", "w_a", "p_a", "p_b", "p_c", "supply_pressure_pa", "hydraulic_gain",
                "inv_mass", "orifice_transition_pa", "area_m2")
