"""Chapter-4 family: SOED + feedback linearisation + adaptive integral sliding mode + TDE.

The three chapter-4 controllers share the front end of :mod:`ehadata.observers.tde` (docs/model.md
§4.1, §5.1): the second-order exact differentiator (SOED) (4.11)-(4.12), the time-delay
estimate (TDE) (4.13)-(4.15) of the lumped disturbance and the FDTDE detector (4.16), whose
gains (:class:`~ehadata.observers.tde.TdeFrontEnd`) every chapter-4 controller carries in its
``[gains]`` table. Each then applies its own law to the front end's estimates:

* :class:`Ch4Proposed` — FBL + adaptive integral sliding mode + TDE (4.17)-(4.31);
* :class:`Ch4Pid` — the PID baseline of section 4.4.1 (the FDTDE runs alongside as a monitor);
* :class:`Ch4Bctde` — backstepping with TDE on the linearised chain [DEF-9].

Chapter 4 uses ``e = desired - actual`` (4.17). Each law is a lane kernel (a block of runs,
one column each); the scalar kernel runs it on one column (:func:`one_lane`), so both give
the same bits.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numba as nb
import numpy as np

from ehadata import compilation  # noqa: F401  (interleaves the loops compiled below; see ehadata.compilation)
from ehadata import validation as check
from ehadata.controllers.base import Controller, on_one_column
from ehadata.observers.tde import (C_IDEAL, C_PA, C_PS, C_TS, C_WA, FRONT_END_GAINS, FRONT_END_SIGNALS,
                                   FRONT_END_STATE, N_FRONT_END_P, N_FRONT_END_S, S_CHI0, S_CHI1, S_CHI2, S_K,
                                   S_L3_PREV, TdeFrontEnd, front_end, wb)
from ehadata.result import SignalSpec

_DEFAULT = TdeFrontEnd()


@dataclass(frozen=True, kw_only=True)
class Ch4Controller(Controller):
    """A chapter-4 controller: the front-end gains of
    :class:`~ehadata.observers.tde.TdeFrontEnd` (``derivatives``, ``soed_lipschitz_m_s3``,
    ``soed_substeps``, ``fdtde_threshold_m_s3``, ``fdtde_dwell_s``, ``fdtde_arm_s``,
    ``soed_reset_speed_m_s``, ``soed_jump_bleed_s``, ``tde_jerk``, ``tde_blend_rad_s``; see
    there) and a law of its own on the front end's estimates."""

    derivatives: str = _DEFAULT.derivatives
    soed_lipschitz_m_s3: float = _DEFAULT.soed_lipschitz_m_s3
    soed_substeps: int = _DEFAULT.soed_substeps
    fdtde_threshold_m_s3: float = _DEFAULT.fdtde_threshold_m_s3
    fdtde_dwell_s: float = _DEFAULT.fdtde_dwell_s
    fdtde_arm_s: float = _DEFAULT.fdtde_arm_s
    soed_reset_speed_m_s: float = _DEFAULT.soed_reset_speed_m_s
    soed_jump_bleed_s: float = _DEFAULT.soed_jump_bleed_s
    tde_jerk: str = _DEFAULT.tde_jerk
    tde_blend_rad_s: float = _DEFAULT.tde_blend_rad_s

    family: ClassVar[str] = "ch4"
    signals: ClassVar[tuple[SignalSpec, ...]] = FRONT_END_SIGNALS
    default_sample_time_s: ClassVar[float] = 2e-4
    #: One RK4 step per sample, the largest step within the accuracy bound of a default step
    #: (docs/model.md §8); samples with a leakage take the finer leakage step.
    default_plant_step_s: ClassVar[float] = 2e-4

    def __post_init__(self) -> None:
        self.tde_front_end()
        self._check_gains()

    def _check_gains(self) -> None:
        """Subclasses validate their own gains."""

    def tde_front_end(self) -> TdeFrontEnd:
        """The controller's front-end gains as a :class:`~ehadata.observers.tde.TdeFrontEnd`."""
        return TdeFrontEnd(**{name: getattr(self, name) for name in FRONT_END_GAINS})

    @property
    def uses_true_state(self) -> bool:
        """The ideal-derivative mode reads the true velocity and acceleration."""
        return self.derivatives == "ideal"


@nb.njit(cache=True, inline="always", error_model="numpy")
def invert(wa, pa, ps, v, L3, x3):
    """u = (v - L3) / (w_a w_b(x3, sgn(v - L3))) (4.27) with RES-5 (scalars, as :func:`~ehadata.observers.tde.lie3`)."""
    num = v - L3
    return num / (wa * wb(pa, ps, x3, num))


@nb.njit(cache=True, inline="always", error_model="numpy")
def one_lane(kernel, t, y, ref, x_true, u_prev, p, s, log):
    """Run a lane kernel on one run's vectors (the scalar controller contract).

    The ideal-derivative mode takes chi from the plant truth here, before the kernel.
    """
    if p[C_IDEAL] != 0.0:
        s[S_CHI0] = y[0]
        s[S_CHI1] = x_true[1]
        s[S_CHI2] = x_true[3]
    return on_one_column(kernel, t, y, ref, u_prev, p, s, log)


# ----------------------------------------------------------------------------- proposed
P_K0, P_K1, P_K2, P_KS, P_GAMMA, P_EPS, P_EPSD, P_ETAMAX, P_DMAX = range(N_FRONT_END_P, N_FRONT_END_P + 9)
S_I, S_ETA = N_FRONT_END_S, N_FRONT_END_S + 1


@nb.njit(cache=True, error_model="numpy")
def _proposed_lanes(t, y, ref, u_prev, p, s, log, u):
    psi1 = u                                                 # psi1 in u until the law overwrites it
    front_end(t, y, u_prev, p, s, log, psi1)
    for l in range(y.shape[1]):
        ts = p[C_TS, l]
        psi2 = s[S_CHI1, l]
        psi3 = s[S_CHI2, l]
        e1 = ref[0, l] - psi1[l]                             # (4.17)
        e2 = ref[1, l] - psi2
        e3 = ref[2, l] - psi3
        s[S_I, l] += ts * e1
        k0, k1, k2 = p[P_K0, l], p[P_K1, l], p[P_K2, l]
        surf = k0 * s[S_I, l] + k1 * e1 + k2 * e2 + e3       # (4.19), RES-8
        eta = s[S_ETA, l]
        eta = min(eta + ts * abs(surf) / p[P_GAMMA, l], p[P_ETAMAX, l]) if abs(surf) > p[P_EPSD, l] else eta
        s[S_ETA, l] = eta                                    # (4.26), (4.31), projection
        sat = min(max(surf / p[P_EPS, l], -1.0), 1.0)        # (4.30)
        delta = min(max(log[0, l], -p[P_DMAX, l]), p[P_DMAX, l])   # bounded TDE
        v = ref[3, l] + k0 * e1 + k1 * e2 + k2 * e3 + p[P_KS, l] * surf + eta * sat - delta  # (4.23)-(4.25), RES-9
        log[4, l] = surf
        log[5, l] = eta
        log[6, l] = v
        u[l] = invert(p[C_WA, l], p[C_PA, l], p[C_PS, l], v, s[S_L3_PREV, l], y[2, l])


@nb.njit(cache=True, error_model="numpy")
def _proposed_kernel(t, y, ref, x_true, u_prev, p, s, log):
    return one_lane(_proposed_lanes, t, y, ref, x_true, u_prev, p, s, log)


@dataclass(frozen=True, kw_only=True)
class Ch4Proposed(Ch4Controller):
    """FBL + adaptive integral sliding mode + TDE, the chapter-4 "proposed" law (4.17)-(4.31).

    Attributes
    ----------
    bandwidth_rad_s : float
        varpi of (4.20)-(4.21): k0 = varpi^3, k1 = 3 varpi^2, k2 = 3 varpi.
    switching_gain_per_s : float
        k_s of (4.23).
    adaptation_gamma : float
        Gamma of (4.26).
    boundary_layer_m_s2 : float
        epsilon of sat(s/epsilon) (4.30) [DEF-8].
    dead_zone_m_s2 : float
        epsilon_d of the adaptation dead zone (4.31) [DEF-8].
    adaptive_gain_max_m_s3 : float
        Projection bound on eta_hat (not in the thesis; default inf = the thesis's law).
    tde_limit_m_s3 : float
        Bound on |delta_hat| used in the law (not in the thesis; default inf). A bound of
        3e4 keeps tracking through a 1 mm position-sensor step but clips the leakage
        compensation (|delta_hat| reaches 1.2e5 after the C4-S2 fault), so it is off by default.
    """

    bandwidth_rad_s: float = 40.0
    switching_gain_per_s: float = 5.5
    adaptation_gamma: float = 80.0
    boundary_layer_m_s2: float = 0.02
    dead_zone_m_s2: float = 0.005
    adaptive_gain_max_m_s3: float = float("inf")
    tde_limit_m_s3: float = float("inf")

    name: ClassVar[str] = "ch4-proposed"
    signals: ClassVar[tuple[SignalSpec, ...]] = FRONT_END_SIGNALS + (
        SignalSpec(name="sliding_surface_m_s2", unit="m/s^2", group="internal",
                   description="integral sliding surface s (4.19)"),
        SignalSpec(name="adaptive_gain_m_s3", unit="m/s^3", group="internal",
                   description="adaptive switching gain eta_hat (4.26)"),
        SignalSpec(name="virtual_input_m_s3", unit="m/s^3", group="internal",
                   description="auxiliary input v* (4.23)"),
    )
    state_names: ClassVar[tuple[str, ...]] = FRONT_END_STATE + ("integral", "eta_hat")
    kernel = staticmethod(_proposed_kernel)
    lane_kernel = staticmethod(_proposed_lanes)

    def _check_gains(self) -> None:
        for name in ("bandwidth_rad_s", "adaptation_gamma", "boundary_layer_m_s2"):
            check.positive(f"gains.{name}", getattr(self, name))
        for name in ("adaptive_gain_max_m_s3", "tde_limit_m_s3"):
            check.positive(f"gains.{name}", getattr(self, name), finite=False)
        for name in ("switching_gain_per_s", "dead_zone_m_s2"):
            check.non_negative(f"gains.{name}", getattr(self, name))

    def parameters(self, nominal, sample_time_s):
        w = self.bandwidth_rad_s
        own = [w**3, 3 * w**2, 3 * w, self.switching_gain_per_s, self.adaptation_gamma,
               self.boundary_layer_m_s2, self.dead_zone_m_s2, self.adaptive_gain_max_m_s3, self.tde_limit_m_s3]
        return np.concatenate([self.tde_front_end().parameters(nominal, sample_time_s), own])

    def initial_state(self, y0, ref0, params):
        return np.concatenate([TdeFrontEnd.initial_state(y0), [0.0, 0.0]])


# ----------------------------------------------------------------------------- PID
PID_KP, PID_KI, PID_KD = range(N_FRONT_END_P, N_FRONT_END_P + 3)
S_INT, S_EPREV = N_FRONT_END_S, N_FRONT_END_S + 1


@nb.njit(cache=True, error_model="numpy")
def _pid_lanes(t, y, ref, u_prev, p, s, log, u):
    front_end(t, y, u_prev, p, s, log, u)                  # FDTDE monitor only; psi1 in u, overwritten
    for l in range(y.shape[1]):
        ts = p[C_TS, l]
        e = ref[0, l] - y[0, l]
        s[S_INT, l] += ts * e
        de = 0.0 if s[S_K, l] <= 1.0 else (e - s[S_EPREV, l]) / ts   # backward difference
        s[S_EPREV, l] = e
        u[l] = p[PID_KP, l] * e + p[PID_KI, l] * s[S_INT, l] + p[PID_KD, l] * de


@nb.njit(cache=True, error_model="numpy")
def _pid_kernel(t, y, ref, x_true, u_prev, p, s, log):
    return one_lane(_pid_lanes, t, y, ref, x_true, u_prev, p, s, log)


@dataclass(frozen=True, kw_only=True)
class Ch4Pid(Ch4Controller):
    """PID baseline of section 4.4.1 on e = q_d - y [m]; the FDTDE runs alongside as a monitor.

    Attributes
    ----------
    kp_v_m, ki_v_m_s, kd_v_s_m : float
        K_p [V/m], K_i [V/(m s)], K_d [V s/m] (thesis: 120, 20, 0.001).
    """

    kp_v_m: float = 120.0
    ki_v_m_s: float = 20.0
    kd_v_s_m: float = 0.001
    fdtde_threshold_m_s3: float = 7540.0

    name: ClassVar[str] = "ch4-pid"
    state_names: ClassVar[tuple[str, ...]] = FRONT_END_STATE + ("integral", "e_prev")
    kernel = staticmethod(_pid_kernel)
    lane_kernel = staticmethod(_pid_lanes)

    def _check_gains(self) -> None:
        for name in ("kp_v_m", "ki_v_m_s", "kd_v_s_m"):
            check.non_negative(f"gains.{name}", getattr(self, name))

    def parameters(self, nominal, sample_time_s):
        return np.concatenate([self.tde_front_end().parameters(nominal, sample_time_s),
                               [self.kp_v_m, self.ki_v_m_s, self.kd_v_s_m]])

    def initial_state(self, y0, ref0, params):
        return np.concatenate([TdeFrontEnd.initial_state(y0), [0.0, 0.0]])


# ----------------------------------------------------------------------------- BCTDE
B_K1, B_K2, B_K3 = range(N_FRONT_END_P, N_FRONT_END_P + 3)


@nb.njit(cache=True, error_model="numpy")
def _bctde_lanes(t, y, ref, u_prev, p, s, log, u):
    psi1 = u                                                 # psi1 in u until the law overwrites it
    front_end(t, y, u_prev, p, s, log, psi1)
    for l in range(y.shape[1]):
        psi2 = s[S_CHI1, l]
        psi3 = s[S_CHI2, l]
        kb1, kb2, kb3 = p[B_K1, l], p[B_K2, l], p[B_K3, l]
        z1 = psi1[l] - ref[0, l]
        a1 = ref[1, l] - kb1 * z1
        z2 = psi2 - a1
        a1dot = ref[2, l] - kb1 * (psi2 - ref[1, l])
        a2 = a1dot - kb2 * z2 - z1
        z3 = psi3 - a2
        a2dot = ref[3, l] - kb1 * (psi3 - ref[2, l]) - kb2 * (psi3 - a1dot) - (psi2 - ref[1, l])
        v = a2dot - kb3 * z3 - z2 - log[0, l]
        u[l] = invert(p[C_WA, l], p[C_PA, l], p[C_PS, l], v, s[S_L3_PREV, l], y[2, l])


@nb.njit(cache=True, error_model="numpy")
def _bctde_kernel(t, y, ref, x_true, u_prev, p, s, log):
    return one_lane(_bctde_lanes, t, y, ref, x_true, u_prev, p, s, log)


@dataclass(frozen=True, kw_only=True)
class Ch4Bctde(Ch4Controller):
    """Backstepping with TDE on the linearised chain [DEF-9] (the thesis gives only the gains).

    Attributes
    ----------
    kb1_per_s, kb2_per_s, kb3_per_s : float
        k_b1, k_b2, k_b3 (thesis: 15, 100, 20).
    """

    kb1_per_s: float = 15.0
    kb2_per_s: float = 100.0
    kb3_per_s: float = 20.0
    fdtde_threshold_m_s3: float = 8520.0

    name: ClassVar[str] = "ch4-bctde"
    state_names: ClassVar[tuple[str, ...]] = FRONT_END_STATE
    kernel = staticmethod(_bctde_kernel)
    lane_kernel = staticmethod(_bctde_lanes)

    def _check_gains(self) -> None:
        for name in ("kb1_per_s", "kb2_per_s", "kb3_per_s"):
            check.positive(f"gains.{name}", getattr(self, name))

    def parameters(self, nominal, sample_time_s):
        return np.concatenate([self.tde_front_end().parameters(nominal, sample_time_s),
                               [self.kb1_per_s, self.kb2_per_s, self.kb3_per_s]])

    def initial_state(self, y0, ref0, params):
        return TdeFrontEnd.initial_state(y0)
