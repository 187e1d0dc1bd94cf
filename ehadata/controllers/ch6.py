"""Chapter-6 family: dynamic surface control + two ESOs + the NUIO bank (docs/model.md §4.3, §5.4-§5.6).

One kernel serves the three controllers of section 6.5; they differ only in which estimates
enter the law:

* :class:`Ch6Proposed` ("ch6-proposed") — DSC with the ESO disturbance estimates φ̂₁, φ̂₂ and
  the position reconfiguration (6.15);
* :class:`Ch6Dseso` ("ch6-dseso") — the same without NUIO: x₁r = y₁ always;
* :class:`Ch6Dsnuio` ("ch6-dsnuio") — the same without ESO: φ̂₁ = φ̂₂ = 0.

The NUIO bank and the ESOs run in every variant (as monitors where the law does not use
them), so that all three log the same diagnoser signals; the control law itself is exactly
the thesis's "without NUIO" / "without ESOs".

Law, step by step, chapter-6 convention e = actual - desired (6.28), x₃ = P_L in Pa::

    κ̇₁ = (x₁d - κ₁)/τ₁,  κ₁(0) = x₁d(0)                                 (6.29)
    e₁r = x₁r - x₁d                                                      (6.15), [RES-18]
    α₁ = κ̇₁ - λ₁e₁r                                                      (6.31)
    κ̇₂ = (α₁ - κ₂)/τ₂,  κ₂(0) = α₁(0);   e₂ = x₂ - α₁                    (6.36), (6.28)
    α₂ = (κ̇₂ - λ₂e₂ - e₁r - f₂(x₂) - φ̂₁)/w_a                              (6.38)
    κ̇₃ = (α₂ - κ₃)/τ₃,  κ₃(0) = α₂(0);   e₃ = x₃ - α₂                    (6.43), (6.28)
    u = (κ̇₃ - λ₃e₃ - f₃(x₂, x₃) - w_a e₂ - φ̂₂) / w_b(x₃, sgn(num))       (6.45), [RES-5], [RES-19]

x₂, x₃ are the measured y₂, y₃ [RES-17, literal]; with ``state_source = "nuio"`` they are
replaced by NUIO2's x̂₂ and NUIO3's x̂₃ while the velocity / pressure alarms are on (the
variant hinted at in §6.4). Reconfiguration (6.15), docs/model.md §5.6: x₁r = y₁ until the position
alarm rises, then x̂₁ of NUIO1; latched (the thesis defines no switch-back) unless
``latch_reconfiguration = False``. The filters κ are integrated by explicit Euler at T_s.

The law has one implementation, the lane kernel :func:`_ch6_lanes` (a block of runs, one
column each, on the lane functions :func:`~ehadata.observers.nuio.nuio_bank_lanes` and
:func:`~ehadata.observers.eso.eso_lanes`); the scalar kernel :func:`_ch6_kernel` runs it on
one column, so both give the same bits.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numba as nb
import numpy as np

from ehadata import compilation  # noqa: F401  (interleaves the loops compiled below; see ehadata.compilation)
from ehadata import validation as check
from ehadata.controllers.base import Controller, on_one_column
from ehadata.observers.eso import (ES_PHI1, ES_PHI2, N_ESO_P, N_ESO_S, EsoGains, eso_initial_state, eso_lanes,
                                   eso_parameters, valve_gain)
from ehadata.observers.nuio import (N_NUIO_P, N_NUIO_S, N_NUIO_W, NO_ALARM, NO_X1, NO_X2, NO_X3, NUIO_LANES,
                                    NuioBank, nuio_bank_initial_state, nuio_bank_lanes)
from ehadata.result import SignalSpec

#: Default controller sample time of chapter 6 (docs/model.md §8 recommends 1e-4 s).
CH6_SAMPLE_TIME_S = 1e-4

# parameter layout: own gains, then the ESO block, then the NUIO block
C_BM, C_WA, C_PA, C_PB, C_PC, C_PS, C_TS, C_L1, C_L2, C_L3, C_T1, C_T2, C_T3, C_USE_ESO, C_USE_NUIO, \
    C_STATE_NUIO, C_LATCH, C_GATE, C_WBP = range(19)
N_OWN_P = 19
#: Pressure at which w_b(x₃, u) is evaluated in (6.45) and ESO 2 (6.17), code in C_WBP.
VALVE_GAIN_PRESSURES = ("measured", "nuio", "zero")
OFF_ESO = N_OWN_P
OFF_NUIO = OFF_ESO + N_ESO_P
N_P = OFF_NUIO + N_NUIO_P

# state layout
S_K1, S_K2, S_K3, S_N, S_RECONF = range(5)
N_OWN_S = 5
SOFF_ESO = N_OWN_S
SOFF_NUIO = SOFF_ESO + N_ESO_S
N_S = SOFF_NUIO + N_NUIO_S

#: Logged signals; the first N_NUIO_OUT are the bank outputs in the layout NO_* of
#: :mod:`ehadata.observers.nuio`.
SIGNALS = (
    SignalSpec(name="nuio_fault_estimate_position_m", unit="m", group="diagnoser",
               description="NUIO1 position-sensor fault estimate f_hat_s1 (6.5)"),
    SignalSpec(name="nuio_fault_estimate_velocity_m_s", unit="m/s", group="diagnoser",
               description="NUIO2 velocity-sensor fault estimate f_hat_s2 (6.5)"),
    SignalSpec(name="nuio_fault_estimate_pressure_pa", unit="Pa", group="diagnoser",
               description="NUIO3 pressure-sensor fault estimate f_hat_s3 (6.5)"),
    SignalSpec(name="nuio_residual_position", unit="1", group="diagnoser",
               description="NUIO1 innovation ||W_y (y - S_1 xi_hat_1)|| of (6.5), W_y = diag(1/mu) [DEF-23]"),
    SignalSpec(name="nuio_residual_velocity", unit="1", group="diagnoser",
               description="NUIO2 innovation ||W_y (y - S_2 xi_hat_2)|| of (6.5), W_y = diag(1/mu) [DEF-23]"),
    SignalSpec(name="nuio_residual_pressure", unit="1", group="diagnoser",
               description="NUIO3 innovation ||W_y (y - S_3 xi_hat_3)|| of (6.5), W_y = diag(1/mu) [DEF-23]"),
    SignalSpec(name="nuio_alarm_position", unit="1", group="diagnoser",
               description="|f_hat_s1| > mu_1 with dwell and hysteresis (6.15), [DEF-22]"),
    SignalSpec(name="nuio_alarm_velocity", unit="1", group="diagnoser",
               description="|f_hat_s2| > mu_2 with dwell and hysteresis (Remark 6.4), [DEF-22]"),
    SignalSpec(name="nuio_alarm_pressure", unit="1", group="diagnoser",
               description="|f_hat_s3| > mu_3 with dwell and hysteresis (Remark 6.4), [DEF-22]"),
    SignalSpec(name="nuio_isolated_class", unit="1", group="diagnoser",
               description="isolated sensor of the NUIO bank (6.5): 0 none, 1 position, 2 velocity, 3 pressure, 4 multiple/unisolable [DEF-23]"),
    SignalSpec(name="nuio1_position_estimate_m", unit="m", group="internal",
               description="NUIO1 state estimate x_hat_1 (6.5)"),
    SignalSpec(name="nuio2_velocity_estimate_m_s", unit="m/s", group="internal",
               description="NUIO2 state estimate x_hat_2 (6.5)"),
    SignalSpec(name="nuio3_pressure_estimate_pa", unit="Pa", group="internal",
               description="NUIO3 state estimate x_hat_3 (6.5)"),
    SignalSpec(name="eso_phi1_estimate_m_s2", unit="m/s^2", group="diagnoser",
               description="ESO 1 mismatched-disturbance estimate phi_hat_1 (6.17)"),
    SignalSpec(name="eso_phi2_estimate_pa_s", unit="Pa/s", group="diagnoser",
               description="ESO 2 matched-disturbance estimate phi_hat_2 (6.17)"),
    SignalSpec(name="reconstructed_position_m", unit="m", group="internal",
               description="x_1r of the reconfiguration (6.15)"),
    SignalSpec(name="position_reconfigured", unit="1", group="internal",
               description="1 once the controller uses NUIO1's position estimate (6.15)"),
    SignalSpec(name="virtual_velocity_m_s", unit="m/s", group="internal",
               description="virtual control alpha_1 (6.31)"),
    SignalSpec(name="virtual_pressure_pa", unit="Pa", group="internal",
               description="virtual control alpha_2 (6.38)"),
)
N_LOG = len(SIGNALS)


# per-lane rows of the lane kernel
W_ADVANCE, W_X3WB = 0, 1
N_W = 2


@nb.njit(cache=True, error_model="numpy")
def _ch6_lanes(t, y, ref, u_prev, p, s, log, u):
    """The chapter-6 law of every lane (column) of a block: NUIO bank, ESOs, reconfiguration, DSC.

    Lane kernel of :mod:`ehadata.controllers.base`; the scalar kernel :func:`_ch6_kernel` is
    this on one column. Every loop runs over the lanes innermost.
    """
    nl = y.shape[1]
    w = np.empty((N_W, nl))
    for l in range(nl):
        w[W_ADVANCE, l] = 0.0 if s[S_N, l] == 0.0 else 1.0          # no elapsed sample at k = 0
    # the bank outputs go to log[0:N_NUIO_OUT] (layout NO_*), see SIGNALS; its workspace has a
    # constant width, so that its RK4 loops vectorise
    nuio_bank_lanes(p, OFF_NUIO, s, SOFF_NUIO, y, u_prev, w[W_ADVANCE], log, 0,
                    np.empty((N_NUIO_W, NUIO_LANES)))                                   # (6.5), §5.4.9
    for l in range(nl):
        # pressure for w_b(x₃, u): measured (literal), NUIO3's x̂₃ while its alarm is on, or 0
        wbp = p[C_WBP, l]
        x3_nuio = log[NO_X3, l] if log[NO_ALARM + 2, l] != 0.0 else y[2, l]
        w[W_X3WB, l] = y[2, l] if wbp == 0.0 else (x3_nuio if wbp == 1.0 else 0.0)
    eso_lanes(p, OFF_ESO, s, SOFF_ESO, y, u_prev, w[W_X3WB], w[W_ADVANCE])                # (6.17)
    for l in range(nl):
        first = s[S_N, l] == 0.0
        ts = p[C_TS, l]
        # reconfiguration (6.15), latched [docs/model.md §5.6]
        alarm1 = log[NO_ALARM, l]
        alarm2 = log[NO_ALARM + 1, l] != 0.0
        alarm3 = log[NO_ALARM + 2, l] != 0.0
        reconf = s[S_RECONF, l]
        latched = 1.0 if alarm1 != 0.0 else reconf
        reconf = (latched if p[C_LATCH, l] != 0.0 else alarm1) if p[C_USE_NUIO, l] != 0.0 else reconf
        s[S_RECONF, l] = reconf
        # dead reckoning is invalid on a faulty velocity (docs/model.md §5.4.4)
        use_x1hat = reconf != 0.0 and not (p[C_GATE, l] != 0.0 and alarm2)
        x1r = log[NO_X1, l] if use_x1hat else y[0, l]
        nuio_state = p[C_STATE_NUIO, l] != 0.0                            # RES-17 variant
        x2 = log[NO_X2, l] if (nuio_state and alarm2) else y[1, l]
        x3 = log[NO_X3, l] if (nuio_state and alarm3) else y[2, l]
        use_eso = p[C_USE_ESO, l] != 0.0
        phi1 = s[SOFF_ESO + ES_PHI1, l] if use_eso else 0.0
        phi2 = s[SOFF_ESO + ES_PHI2, l] if use_eso else 0.0
        bm, wa = p[C_BM, l], p[C_WA, l]
        l1, l2, l3 = p[C_L1, l], p[C_L2, l], p[C_L3, l]
        x1d = ref[0, l]
        k1 = x1d if first else s[S_K1, l]                                 # κ₁(0) = x₁d(0)
        k1dot = (x1d - k1) / p[C_T1, l]                                   # (6.29)
        e1r = x1r - x1d                                                   # (6.15), RES-18
        a1 = k1dot - l1 * e1r                                             # (6.31)
        k2 = a1 if first else s[S_K2, l]                                  # κ₂(0) = α₁(0)
        k2dot = (a1 - k2) / p[C_T2, l]                                    # (6.36)
        e2 = x2 - a1                                                      # (6.28)
        f2 = -bm * x2
        a2 = (k2dot - l2 * e2 - e1r - f2 - phi1) / wa                     # (6.38), RES-19
        k3 = a2 if first else s[S_K3, l]                                  # κ₃(0) = α₂(0)
        k3dot = (a2 - k3) / p[C_T3, l]                                    # (6.43)
        e3 = x3 - a2                                                      # (6.28)
        f3 = -p[C_PC, l] * x3 - p[C_PB, l] * x2
        num = k3dot - l3 * e3 - f3 - wa * e2 - phi2                       # (6.45), RES-19: -w_a e2
        x3_gain = w[W_X3WB, l] if p[C_WBP, l] != 0.0 else x3
        u[l] = num / valve_gain(p[C_PA, l], p[C_PS, l], x3_gain, num)     # RES-5
        s[S_K1, l] = k1 + ts * k1dot
        s[S_K2, l] = k2 + ts * k2dot
        s[S_K3, l] = k3 + ts * k3dot
        s[S_N, l] += 1.0
        # log[0:13] holds the bank outputs (layout NO_*), see SIGNALS
        log[13, l] = s[SOFF_ESO + ES_PHI1, l]
        log[14, l] = s[SOFF_ESO + ES_PHI2, l]
        log[15, l] = x1r
        log[16, l] = reconf
        log[17, l] = a1
        log[18, l] = a2


@nb.njit(cache=True, error_model="numpy")
def _ch6_kernel(t, y, ref, x_true, u_prev, p, s, log):
    """The scalar controller contract: :func:`_ch6_lanes` on one run's vectors (same bits)."""
    return on_one_column(_ch6_lanes, t, y, ref, u_prev, p, s, log)


@dataclass(frozen=True, kw_only=True)
class Ch6Controller(Controller):
    """Gains of the chapter-6 family (thesis §6.5.1), the ESOs and the NUIO bank.

    Attributes
    ----------
    lambda1_per_s, lambda2_per_s, lambda3_per_s : float
        λ₁, λ₂, λ₃ of (6.31), (6.38), (6.45) (thesis: 50, 150, 25).
    tau1_s, tau2_s, tau3_s : float
        DSC filter time constants τ₁, τ₂, τ₃ of (6.29), (6.36), (6.43) (thesis: 0.05 s).
    eso_r1, eso_r2, eso_r3, eso_r4 : float
        r₁…r₄ of (6.17) (thesis: 2, 1, 2, 1).
    eso_bandwidth1_per_s, eso_bandwidth2_per_s : float
        ε₁, ε₂ of (6.17) (thesis: 100, 150).
    nuio_design : {"printed", "decoupled", "mixed"}
        NUIO gain set (docs/model.md §5.4.7): Design A (thesis), B (maximal decoupling), or "mixed"
        (B for NUIO1 and NUIO3, A for NUIO2; :data:`ehadata.observers.nuio.NUIO_DESIGNS`).
    position_threshold_m, velocity_threshold_m_s, pressure_threshold_pa : float
        μ₁, μ₂, μ₃ (thesis: 4 mm, 30 mm/s, 1.5 bar).
    alarm_dwell_s : float
        Alarm persistence [DEF-22].
    alarm_release_fraction : float
        Hysteresis: an alarm falls below this fraction of μ [DEF-22].
    isolation_threshold_position, isolation_threshold_velocity, isolation_threshold_pressure : float
        ρ_i on the normalised innovations [DEF-23]. The default 1.0 (innovation of the size of
        the threshold μ) is not calibrated; :func:`ehadata.reproduce.ch6.calibrate_isolation`
        computes the thesis's rule (1.5 x the healthy maximum of r_i, disturbance-free case-1 run),
        which is what :func:`ehadata.reproduce.ch6.reproduce` uses.
    nuio_substeps : int
        RK4 steps of the NUIO bank per controller sample.
    compensate_position_inputs : bool
        Feed NUIO1 the fault-compensated y₂, y₃ while the velocity / pressure alarms are on
        (docs/model.md §5.4.8 (iii)).
    compensate_velocity_inputs : bool
        Feed NUIO2 the fault-compensated y₃ - f̂_s3 while the pressure alarm is on.
    state_source : {"measured", "nuio"}
        x₂, x₃ in the law: measured [RES-17], or NUIO2/NUIO3 estimates while alarmed.
    latch_reconfiguration : bool
        Keep x₁r = x̂₁ once the position alarm has risen (docs/model.md §5.6).
    reconfigure_requires_healthy_velocity : bool
        Use x̂₁ only while the velocity alarm is off (NUIO1 dead-reckons the velocity, docs/model.md
        §5.4.4). Off by default: NUIO2 also alarms on a position fault (it differentiates y₁),
        so this gate undoes the reconfiguration in the position-only case.
    valve_gain_pressure : {"measured", "nuio", "zero"}
        Load pressure at which w_b(x₃, u) is evaluated in (6.45) and in ESO 2 (6.17): the
        measured y₃ (literal), NUIO3's x̂₃ while the pressure alarm is on, or 0 (nominal
        w_b = p_a √P_s). A 5 bar pressure-sensor bias drives the literal DSC+ESO loop into a
        limit cycle; "zero" does not (docs/reproduction.md, chapter 6).
    """

    lambda1_per_s: float = 50.0
    lambda2_per_s: float = 150.0
    lambda3_per_s: float = 25.0
    tau1_s: float = 0.05
    tau2_s: float = 0.05
    tau3_s: float = 0.05
    eso_r1: float = 2.0
    eso_r2: float = 1.0
    eso_r3: float = 2.0
    eso_r4: float = 1.0
    eso_bandwidth1_per_s: float = 100.0
    eso_bandwidth2_per_s: float = 150.0
    nuio_design: str = "printed"
    position_threshold_m: float = 4e-3
    velocity_threshold_m_s: float = 30e-3
    pressure_threshold_pa: float = 1.5e5
    alarm_dwell_s: float = 0.02
    alarm_release_fraction: float = 0.5
    isolation_threshold_position: float = 1.0
    isolation_threshold_velocity: float = 1.0
    isolation_threshold_pressure: float = 1.0
    nuio_substeps: int = 1
    compensate_position_inputs: bool = False
    compensate_velocity_inputs: bool = False
    state_source: str = "measured"
    latch_reconfiguration: bool = True
    reconfigure_requires_healthy_velocity: bool = False
    valve_gain_pressure: str = "measured"

    family: ClassVar[str] = "ch6"
    signals: ClassVar[tuple[SignalSpec, ...]] = SIGNALS
    state_names: ClassVar[tuple[str, ...]] = (
        ("kappa1", "kappa2", "kappa3", "n", "reconfigured", "eso_x2", "eso_phi1", "eso_x3", "eso_phi2")
        + tuple(f"nuio{i}_psi{j}" for i in (1, 2, 3) for j in (1, 2, 3, 4))
        + ("alarm1", "alarm2", "alarm3", "count1", "count2", "count3"))
    default_sample_time_s: ClassVar[float] = CH6_SAMPLE_TIME_S
    kernel = staticmethod(_ch6_kernel)
    lane_kernel = staticmethod(_ch6_lanes)
    uses_eso: ClassVar[bool] = True
    uses_nuio: ClassVar[bool] = True

    def __post_init__(self) -> None:
        for name in ("lambda1_per_s", "lambda2_per_s", "lambda3_per_s", "tau1_s", "tau2_s", "tau3_s"):
            check.positive(f"gains.{name}", getattr(self, name))
        check.choice("gains.state_source", self.state_source, ("measured", "nuio"))
        check.choice("gains.valve_gain_pressure", self.valve_gain_pressure, VALVE_GAIN_PRESSURES)
        for name in ("compensate_position_inputs", "compensate_velocity_inputs", "latch_reconfiguration",
                     "reconfigure_requires_healthy_velocity"):
            check.boolean(f"gains.{name}", getattr(self, name))
        self.eso_gains()
        self.bank()

    def eso_gains(self) -> EsoGains:
        """The ESO gains as an :class:`~ehadata.observers.eso.EsoGains`."""
        return EsoGains(r1=self.eso_r1, r2=self.eso_r2, r3=self.eso_r3, r4=self.eso_r4,
                        bandwidth1_per_s=self.eso_bandwidth1_per_s,
                        bandwidth2_per_s=self.eso_bandwidth2_per_s)

    def bank(self) -> NuioBank:
        """The NUIO bank configuration as a :class:`~ehadata.observers.nuio.NuioBank`."""
        return NuioBank(
            design=self.nuio_design,
            thresholds_si=(self.position_threshold_m, self.velocity_threshold_m_s, self.pressure_threshold_pa),
            dwell_s=self.alarm_dwell_s, release_fraction=self.alarm_release_fraction,
            isolation_thresholds=(self.isolation_threshold_position, self.isolation_threshold_velocity,
                                  self.isolation_threshold_pressure),
            substeps=self.nuio_substeps, compensate_position_inputs=self.compensate_position_inputs,
            compensate_velocity_inputs=self.compensate_velocity_inputs)

    def parameters(self, nominal, sample_time_s):
        own = np.array([
            nominal.b_over_m, nominal.w_a, nominal.p_a, nominal.p_b, nominal.p_c,
            nominal.supply_pressure_pa, sample_time_s,
            self.lambda1_per_s, self.lambda2_per_s, self.lambda3_per_s,
            self.tau1_s, self.tau2_s, self.tau3_s,
            1.0 if self.uses_eso else 0.0, 1.0 if self.uses_nuio else 0.0,
            1.0 if self.state_source == "nuio" else 0.0, 1.0 if self.latch_reconfiguration else 0.0,
            1.0 if self.reconfigure_requires_healthy_velocity else 0.0,
            float(VALVE_GAIN_PRESSURES.index(self.valve_gain_pressure)),
        ])
        return np.concatenate([own, eso_parameters(self.eso_gains(), nominal, sample_time_s),
                               self.bank().parameters(nominal, sample_time_s)])

    def initial_state(self, y0, ref0, params):
        own = np.zeros(N_OWN_S)
        own[S_K1] = ref0[0]
        return np.concatenate([own, eso_initial_state(y0),
                               nuio_bank_initial_state(params[OFF_NUIO:N_P], y0)])


@dataclass(frozen=True, kw_only=True)
class Ch6Proposed(Ch6Controller):
    """DSC + two ESOs + NUIO-based position reconfiguration, the chapter-6 "proposed" FTC."""

    name: ClassVar[str] = "ch6-proposed"


@dataclass(frozen=True, kw_only=True)
class Ch6Dseso(Ch6Controller):
    """Baseline DSESO: the proposed law without NUIO (x₁r = y₁); the bank only monitors."""

    name: ClassVar[str] = "ch6-dseso"
    uses_nuio: ClassVar[bool] = False


@dataclass(frozen=True, kw_only=True)
class Ch6Dsnuio(Ch6Controller):
    """Baseline DSNUIO: the proposed law without ESOs (φ̂₁ = φ̂₂ = 0); the ESOs only monitor."""

    name: ClassVar[str] = "ch6-dsnuio"
    uses_eso: ClassVar[bool] = False


__all__ = ["Ch6Proposed", "Ch6Dseso", "Ch6Dsnuio", "CH6_SAMPLE_TIME_S"]
