"""Scenario files: one closed-loop (or open-loop) run described in TOML, validated.

Every field carries its unit in its name. The top level::

    duration_s = 30.0                 # (0, 3600]
    controller = "ch4-proposed"       # see ehadata.controllers.CONTROLLERS
    disturbance = "light"             # preset name or table (ehadata.disturbances)
    sensors = "ideal"                 # preset name or table (ehadata.sensors)
    seed = 0                          # noise seed, an integer >= 0
    sample_time_s = 2e-4              # controller sample time T_s (default: the controller's)
    plant_step_s = 1e-4               # RK4 plant step h; T_s / h must be an integer (default: the controller's)
    leakage_plant_step_s = 3.125e-6   # finest step where a leakage is present: plant_step_s / 2^j (default / 32)
    u_max_v = 10.0                    # valve command saturation [DEF-1]
    reference = "ch4"                 # or a table (ehadata.references.Reference); closed loop only
    valve_voltage = {...}             # open loop only (ehadata.controllers.open_loop)
    [gains]                           # controller gains overriding the defaults
    [plant]                           # nominal plant parameters (Table 3.2 defaults)
    [initial_state]                   # position_m, velocity_m_s, load_pressure_pa
    [[faults]]                        # any number (ehadata.faults)

Errors name the field as a dotted path, the allowed values and the value given.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ehadata import validation as check
from ehadata.controllers import CONTROLLERS, Controller, OpenLoop
from ehadata.disturbances import Disturbance, disturbance_from_config
from ehadata.errors import ConfigError, bad_value
from ehadata.faults import SENSOR_CHANNELS, fault_from_dict
from ehadata.params import PlantParameters
from ehadata.references import (CH4_REFERENCE, CH5_REFERENCE, CH6_CASE1_REFERENCE, CH6_CASE2_REFERENCE,
                                Reference)
from ehadata.sensors import SensorModel, sensors_from_config
from ehadata.tomlfiles import check_strings, parse, read_text

REFERENCE_PRESETS = {"ch4": CH4_REFERENCE, "ch5": CH5_REFERENCE, "ch6-case1": CH6_CASE1_REFERENCE,
                     "ch6-case2": CH6_CASE2_REFERENCE, "zero": Reference()}
DEFAULT_PLANT_STEP_S = 1e-4
#: The finest plant step while a leakage is present, as a power-of-two division of the plant step:
#: the sqrt-like orifice law is steep near P_L = 0 (slope C_t/sqrt(p_tr), unbounded for p_tr = 0),
#: and RK4 at the regular step loses its accuracy there; samples take the finer steps only
#: where |P_L| is small (docs/model.md §11).
DEFAULT_LEAKAGE_STEP_DIVISIONS = 32
#: The largest power-of-two division of the plant step allowed for ``leakage_plant_step_s``.
MAX_LEAKAGE_STEP_DIVISIONS = 1024
TOP_LEVEL = ("duration_s", "controller", "disturbance", "sensors", "seed", "sample_time_s", "plant_step_s",
             "leakage_plant_step_s",
             "u_max_v", "reference", "valve_voltage", "gains", "plant", "initial_state", "faults")


@dataclass(frozen=True, kw_only=True)
class Scenario:
    """One validated run description (see the module docstring for the fields)."""

    duration_s: float
    controller: Controller
    plant: PlantParameters = field(default_factory=PlantParameters)
    disturbance: Disturbance = field(default_factory=Disturbance)
    sensors: SensorModel = field(default_factory=SensorModel)
    reference: Reference = field(default_factory=Reference)
    faults: tuple = ()
    seed: int = 0
    sample_time_s: float = 2e-4
    plant_step_s: float = DEFAULT_PLANT_STEP_S
    leakage_plant_step_s: float = DEFAULT_PLANT_STEP_S / DEFAULT_LEAKAGE_STEP_DIVISIONS
    u_max_v: float = 10.0
    initial: tuple[float, float, float] | None = None
    source: dict = field(default_factory=dict, compare=False, repr=False)

    @property
    def n_samples(self) -> int:
        """Number of controller samples, ``duration_s / sample_time_s``."""
        return int(round(self.duration_s / self.sample_time_s))

    @property
    def n_substeps(self) -> int:
        """Plant steps per controller sample, ``sample_time_s / plant_step_s``."""
        return int(round(self.sample_time_s / self.plant_step_s))

    @property
    def n_leak_substeps(self) -> int:
        """The most plant steps per controller sample while a leakage is present,
        ``sample_time_s / leakage_plant_step_s`` (docs/model.md §11)."""
        return int(round(self.sample_time_s / self.leakage_plant_step_s))

    @property
    def true_plant(self) -> PlantParameters:
        """The simulated plant: nominal parameters with the disturbance's mismatch (docs/model.md §2.2)."""
        d = self.disturbance
        return self.plant.with_mismatch(damping=d.damping_mismatch, bulk_modulus=d.bulk_modulus_mismatch,
                                        leakage=d.leakage_mismatch)

    def initial_state(self) -> np.ndarray:
        """x(0): the given one, else ``[q_d(0), 0, F_ext(0)/A]`` (equilibrium under load) [DEF-6]."""
        if self.initial is not None:
            return np.array(self.initial, dtype=np.float64)
        ref0 = np.empty(4)
        from ehadata.references import reference_derivatives

        reference_derivatives(0.0, self.reference.vector(), ref0)
        d = self.disturbance
        p0 = d.load_offset_n / self.plant.area_m2 if d.start_s == 0.0 else 0.0
        return np.array([ref0[0], 0.0, p0])

    def initial_measurement(self) -> np.ndarray:
        """The ideal measurement at t = 0 (sensor faults start later, noise is not included)."""
        return self.initial_state()

    def to_dict(self) -> dict:
        """The scenario as the dict it was built from (round-trips through :func:`scenario_from_dict`)."""
        return dict(self.source)


def scenario_from_dict(d: dict, *, source: str = "<dict>") -> Scenario:
    """Validate a scenario table and build the :class:`Scenario`.

    Raises
    ------
    ConfigError
        On the first invalid field, naming it as a dotted path.
    """
    if not isinstance(d, dict):
        raise bad_value("scenario", "a table", d)
    for key in d:
        if key not in TOP_LEVEL:
            raise ConfigError(f"{key} is not a scenario field; allowed: {', '.join(TOP_LEVEL)}")
    if "duration_s" not in d:
        raise ConfigError("duration_s is required: a float in (0, 3600]")
    duration = check.real("duration_s", d["duration_s"], low=0.0, high=3600.0, low_open=True)
    name = check.choice("controller", d.get("controller"), tuple(CONTROLLERS))
    cls = CONTROLLERS[name]
    if cls is OpenLoop:
        if "reference" in d:
            raise ConfigError("reference is only for closed-loop controllers; controller is 'open-loop'")
        if "gains" in d:
            raise ConfigError("gains is not used by the open-loop controller; use valve_voltage")
        controller = OpenLoop(profile=dict(d.get("valve_voltage", {"kind": "constant", "value_v": 0.0})))
    else:
        if "valve_voltage" in d:
            raise ConfigError(f"valve_voltage is only for controller = 'open-loop'; controller is {name!r}")
        gains = d.get("gains", {})
        if not isinstance(gains, dict):
            raise bad_value("gains", "a table", gains)
        controller = cls.from_options(gains)
    ts = check.real("sample_time_s", d.get("sample_time_s", cls.default_sample_time_s), low=1e-6,
                    high=min(0.1, duration))
    h = check.real("plant_step_s", d.get("plant_step_s", min(cls.default_plant_step_s, ts)), low=1e-7, high=ts)
    h_leak = check.real("leakage_plant_step_s", d.get("leakage_plant_step_s", h / DEFAULT_LEAKAGE_STEP_DIVISIONS),
                        low=1e-9, high=h)
    divisions = h / h_leak
    if abs(divisions - round(divisions)) > 1e-9 * divisions or round(divisions) & (round(divisions) - 1) \
            or round(divisions) > MAX_LEAKAGE_STEP_DIVISIONS:
        raise bad_value("leakage_plant_step_s", f"plant_step_s / 2^j with 2^j <= {MAX_LEAKAGE_STEP_DIVISIONS} "
                        f"(plant_step_s = {h})", h_leak)
    for step_field, step in (("plant_step_s", h), ("leakage_plant_step_s", h_leak)):
        ratio = ts / step
        if abs(ratio - round(ratio)) > 1e-9 * ratio:
            raise bad_value(step_field, f"an integer fraction of sample_time_s = {ts}", step)
    n_samples = duration / ts
    if abs(n_samples - round(n_samples)) > 1e-6 * max(1.0, n_samples):
        raise bad_value("sample_time_s", f"an integer fraction of duration_s = {duration}", ts)
    if cls is OpenLoop:
        reference = Reference()
    else:
        ref = d.get("reference", _default_reference(name))
        if isinstance(ref, str):
            if ref not in REFERENCE_PRESETS:
                raise bad_value("reference", f"one of {', '.join(REFERENCE_PRESETS)} or a table", ref)
            reference = REFERENCE_PRESETS[ref]
        else:
            reference = Reference.from_dict(ref)
    plant = d.get("plant", {})
    if not isinstance(plant, dict):
        raise bad_value("plant", "a table", plant)
    plant = PlantParameters.from_dict(plant)
    faults_in = d.get("faults", [])
    if not isinstance(faults_in, list):
        raise bad_value("faults", "an array of tables ([[faults]])", faults_in)
    faults = tuple(fault_from_dict(f, where=f"faults[{i}]", duration_s=duration) for i, f in enumerate(faults_in))
    initial = d.get("initial_state")
    if initial is not None:
        keys = ("position_m", "velocity_m_s", "load_pressure_pa")
        if not isinstance(initial, dict):
            raise bad_value("initial_state", "a table", initial)
        for key in initial:
            if key not in keys:
                raise ConfigError(f"initial_state.{key} is not a state; allowed: {', '.join(keys)}")
        initial = tuple(check.real(f"initial_state.{k}", initial.get(k, 0.0)) for k in keys)
    return Scenario(
        duration_s=duration,
        controller=controller,
        plant=plant,
        disturbance=disturbance_from_config(d.get("disturbance", "ideal")),
        sensors=sensors_from_config(d.get("sensors", "ideal")),
        reference=reference,
        faults=faults,
        seed=check.integer("seed", d.get("seed", 0), low=0, high=2**63 - 1),
        sample_time_s=ts,
        plant_step_s=h,
        leakage_plant_step_s=h_leak,
        u_max_v=check.real("u_max_v", d.get("u_max_v", 10.0), low=0.0, high=100.0, low_open=True),
        initial=initial,
        source=dict(d),
    )


def _default_reference(controller: str) -> str:
    if controller.startswith("ch5"):
        return "ch5"
    if controller.startswith("ch6"):
        return "ch6-case1"
    return "ch4"


def load_scenario(path) -> Scenario:
    """Read and validate a scenario TOML file.

    Raises
    ------
    ConfigError
        The file cannot be read, is not UTF-8 TOML, holds control characters in a string, or
        has an invalid field; the message names the file or the field.
    """
    path = Path(path)
    data = parse(read_text(path, "scenario file"), str(path))
    check_strings(data)
    return scenario_from_dict(data, source=str(path))


__all__ = ["Scenario", "scenario_from_dict", "load_scenario", "REFERENCE_PRESETS", "SENSOR_CHANNELS"]
