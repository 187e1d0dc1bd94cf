"""Names, units and groups of the signals every simulation records (see :mod:`ehadata.result`).

:data:`BASE_SPECS` are the plant states, the command, the measurements and the reference;
:data:`TRUTH_SPECS` the per-sample ground truth of every fault component (docs/model.md §3.4);
a controller adds its own (:attr:`ehadata.controllers.base.Controller.signals`).
"""

from __future__ import annotations

from ehadata.faults import TRUTH_CHANNELS
from ehadata.result import SignalSpec

BASE_SPECS = (
    SignalSpec(name="position_m", unit="m", group="state", description="piston position x1 = y"),
    SignalSpec(name="velocity_m_s", unit="m/s", group="state", description="piston velocity x2"),
    SignalSpec(name="load_pressure_pa", unit="Pa", group="state", description="load pressure x3 = P_L"),
    SignalSpec(name="valve_voltage_v", unit="V", group="command",
               description="valve command u after saturation, held over the sample"),
    SignalSpec(name="measured_position_m", unit="m", group="measurement", description="y1 = x1 + f_s1 (+ noise)"),
    SignalSpec(name="measured_velocity_m_s", unit="m/s", group="measurement",
               description="y2 = x2 + f_s2 (+ noise)"),
    SignalSpec(name="measured_load_pressure_pa", unit="Pa", group="measurement",
               description="y3 = x3 + f_s3 (+ noise)"),
    SignalSpec(name="reference_position_m", unit="m", group="reference", description="desired position"),
)

#: The ground truth: the magnitude of each fault component (leakage coefficient, loss of
#: effectiveness, valve bias, the three sensor faults; the first six, one signal each), then the
#: active flags of all six as one signal of six channels.
TRUTH_SPECS = (
    SignalSpec(name="truth_leakage_coefficient", unit="m^3/(s*Pa^0.5)", group="truth",
               description="internal-leakage coefficient C_t(t) (3.9)"),
    SignalSpec(name="truth_loss_of_effectiveness", unit="1", group="truth",
               description="loss of effectiveness 1 - nu(t) (2.1)"),
    SignalSpec(name="truth_valve_bias_v", unit="V", group="truth", description="valve bias zeta_u(t)"),
    SignalSpec(name="truth_position_sensor_fault_m", unit="m", group="truth",
               description="position sensor fault f_s1(t) (6.2)"),
    SignalSpec(name="truth_velocity_sensor_fault_m_s", unit="m/s", group="truth",
               description="velocity sensor fault f_s2(t) (6.2)"),
    SignalSpec(name="truth_pressure_sensor_fault_pa", unit="Pa", group="truth",
               description="pressure sensor fault f_s3(t) (6.2)"),
    SignalSpec(name="fault_active", unit="1", group="truth", channels=TRUTH_CHANNELS,
               description="1 where a fault component is present and above 1 % of its size"),
)
