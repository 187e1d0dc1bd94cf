"""Chapter-4 family: SOED + feedback linearisation + adaptive integral sliding mode + TDE.

Shared by the three chapter-4 controllers (SPEC §4.1, §5.1):

* the second-order exact differentiator (SOED, Levant) (4.11)-(4.12) with RES-6 (exponent
  1/2 in the second stage) and [DEF-7] gains ``a = (3 L^(1/3), 1.5 L^(1/2), 1.1 L)``,
  sub-stepped with the measurement held; or, for debugging, ideal derivatives from the
  plant truth;
* the time-delay estimate (4.13)-(4.15) of the lumped disturbance
  ``delta_hat(k) = (psi3(k) - psi3(k-1))/T_s - v_rho(k-1)``, where ``v_rho(k-1)`` is the
  auxiliary input actually realised over the last sample,
  ``v_rho = L3_phi xi + w_a w_b(x3, u) u`` (4.9), computed from the applied command;
* robustness options documented on :class:`_Ch4Base`: a jump-aware SOED (default; it never
  fires in the thesis's runs) and a pressure-aided TDE jerk (option ``tde_jerk``);
* the FDTDE detector (4.16), [DEF-17]: alarm when ``|delta_hat| > mu`` has held for the
  dwell ``tau_mu`` after the arming time (the first second is a start-up transient
  [DEF-18]); the alarm latches.

Controllers:

* :class:`Ch4Proposed` — FBL + adaptive integral sliding mode + TDE (4.17)-(4.31);
* :class:`Ch4Pid` — the PID baseline of section 4.4.1;
* :class:`Ch4Bctde` — backstepping with TDE on the linearised chain [DEF-9].

Chapter 4 uses ``e = desired - actual`` (4.17).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numba as nb
import numpy as np

from ehadata import _jit  # noqa: F401  (interleaves the loops compiled below; see ehadata._jit)
from ehadata import vecmath as vm
from ehadata.controllers.base import LANE_KERNEL_SIGNATURE, Controller, non_negative, on_one_column, positive
from ehadata.errors import bad_value
from ehadata.result import SignalSpec

# common parameter layout
(C_BM, C_WA, C_PA, C_PB, C_PC, C_PS, C_TS, C_A1, C_A2, C_A3, C_NSUB, C_IDEAL, C_MU, C_DWELL, C_ARM,
 C_JERK, C_JUMP, C_BLEND, C_BLEED, C_TAU) = range(20)
N_COMMON_P = 20
# common state layout
(S_CHI0, S_CHI1, S_CHI2, S_PSI3_PREV, S_L3_PREV, S_X3_PREV, S_K, S_DWELL, S_ALARM, S_PHI1_PREV, S_DPHI1, S_OFF1, S_OFF2, S_OFF3,
 S_YPREV) = range(15)
N_COMMON_S = 15

COMMON_SIGNALS = (
    SignalSpec(name="tde_residual_m_s3", unit="m/s^3", group="diagnoser",
               description="FDTDE residual: TDE of the lumped disturbance delta_hat (4.13)-(4.15)"),
    SignalSpec(name="fdtde_alarm", unit="1", group="diagnoser",
               description="FDTDE alarm |delta_hat| > mu held for the dwell (4.16), latched"),
    SignalSpec(name="velocity_estimate_m_s", unit="m/s", group="internal",
               description="SOED velocity estimate chi_1 (4.12)"),
    SignalSpec(name="acceleration_estimate_m_s2", unit="m/s^2", group="internal",
               description="SOED acceleration estimate chi_2 (4.12)"),
)


@dataclass(frozen=True, kw_only=True)
class _Ch4Base(Controller):
    """Gains common to the chapter-4 family (differentiator and FDTDE detector).

    Attributes
    ----------
    derivatives : str
        ``"soed"`` (default) or ``"ideal"`` (true velocity and acceleration; debugging only).
    soed_lipschitz_m_s3 : float
        L, the bound on the third derivative of y used by the SOED gains [DEF-7]. Default 300,
        not DEF-7's 10: with L = 10 the proposed loop diverges at about 2 s. L also sets how
        fast the acceleration estimate may slew (a3 T_s per sample), so a larger L tolerates
        faster transients (load start-up, leakage onsets) at the price of more chattering in
        delta_hat: L = 100 gives 0.020 mm healthy RMS on C4-S1, 300 gives 0.030 mm; before the
        jump-aware input (``soed_reset_speed_m_s``) L = 100 diverged after any position-sensor
        step of 1 mm or more.
    soed_substeps : int
        Euler sub-steps of the SOED per controller sample.
    fdtde_threshold_m_s3 : float
        mu of (4.16). Each controller's default is the calibration rule (1.5 x healthy max
        |delta_hat| over t in [1, T], §4.3.2) applied to its own run of scenario C4-S1 with the
        ``light`` disturbance preset, rounded to 10 m/s^3; see
        :func:`ehadata.reproduce.ch4.calibrate_fdtde` (a test recalibrates it). The thesis's
        150 (units not stated) would false-alarm on any of our presets (SPEC §5.1).
    fdtde_dwell_s : float
        tau_mu [DEF-17].
    fdtde_arm_s : float
        No alarm before this time (start-up transient, [DEF-18]).
    soed_reset_speed_m_s : float
        Jump-aware SOED (not in the thesis). A change of the measured position by more than
        this speed times T_s between two samples (4 m/s, above the no-load speed at 10 V,
        K_v 10 V sqrt(P_s)/A = 3.2 m/s; 0.8 mm at T_s = 0.2 ms) cannot be motion: it is a
        sensor jump. (2.5 m/s was tried and fired on diverging runs with large leakages.) The jump is then taken out of
        the differentiator's input and of psi_1 and bled back in smoothly (below), so the
        SOED (4.11)-(4.12) never differentiates a step. Without it a step of 1-25 mm makes
        chi_2 slew at its limit a_3 = 1.1 L, the TDE (4.13) integrates the wrong jerk and
        the proposed and BCTDE loops saturate at 10 V and lose tracking by about 0.2 m for
        seconds. It never fires in the thesis's runs C4-S1/C4-S2 (Table 4.1 and the FDTDE
        thresholds are unchanged); ``inf`` = the thesis's SOED.
    soed_jump_bleed_s : float
        tau of the bleed: the removed jump is released through three first-order lags of
        time constant tau, ``b (1 + t/tau + t^2/(2 tau^2)) e^(-t/tau)``, continuous up to the
        second derivative, peak jerk ``b/tau^3`` (25 m/s^3 for 25 mm, below L), so the loop
        settles on the biased measurement in about 0.8 s. An exponential bleed would put a
        velocity step into the SOED input.
    tde_jerk : str
        ``"soed"`` (default, the thesis's (4.13): ``psi3_dot = (psi3(k) - psi3(k-1))/T_s``)
        or ``"pressure"``: ``psi3_dot = w_a (x3(k) - x3(k-1))/T_s - (B/m) psi3_mean +
        phi1_dot_f``, the jerk of the nominal model ``y^(3) = -(B/m) y^(2) + w_a dx3/dt +
        dphi1/dt`` (4.5)-(4.7) with the measured pressure (the rig has pressure sensors,
        SPEC §4.1.2) and ``phi1_dot_f`` the SOED's rate of ``phi1 = psi3 + (B/m) psi2 - w_a
        x3`` low-passed at ``tde_blend_rad_s`` (a complementary split: hydraulics from the
        pressure, the slow load and friction rate from the SOED). Not the thesis's TDE: it
        moves Table 4.1 and the FDTDE thresholds, so it is an option. Why it exists: the
        SOED's chi_2 changes by at most a_3 T_s per sample, so once |y^(3)| exceeds ~L the
        TDE sees a rate-limited jerk. With a load, the start-up (delta_hat(0) = 0 against a
        true delta of order w_a p_c x3(0) x mismatch, ~1e5 m/s^3 at 2-4 kN) kicks the plant
        far beyond L, and (4.27), fed the measured x3, cancels the hydraulic damping
        B/m + p_c, so the 1750 rad/s mode is undamped (unstable when the true leakage is
        below nominal) unless the TDE sees it. With ``"pressure"`` the ``heavy`` preset
        gives 0.42 mm (proposed) and 0.68 mm (BCTDE) instead of divergence and 0.29 mm.
    tde_blend_rad_s : float
        Corner frequency of ``phi1_dot_f`` for ``tde_jerk = "pressure"`` (0 ignores the
        load rate; BCTDE, which has no integral, then shows ~1.6 mm from the 0.5 Hz load).
    """

    derivatives: str = "soed"
    soed_lipschitz_m_s3: float = 300.0
    soed_substeps: int = 10
    fdtde_threshold_m_s3: float = 8580.0
    fdtde_dwell_s: float = 0.02
    fdtde_arm_s: float = 1.0
    soed_reset_speed_m_s: float = 4.0
    soed_jump_bleed_s: float = 0.1
    tde_jerk: str = "soed"
    tde_blend_rad_s: float = 10.0

    signals: ClassVar[tuple[SignalSpec, ...]] = COMMON_SIGNALS
    default_sample_time_s: ClassVar[float] = 2e-4

    def __post_init__(self) -> None:
        if self.derivatives not in ("soed", "ideal"):
            raise bad_value("gains.derivatives", "'soed' or 'ideal'", self.derivatives)
        positive("gains.soed_lipschitz_m_s3", self.soed_lipschitz_m_s3)
        if isinstance(self.soed_substeps, bool) or not isinstance(self.soed_substeps, int) \
                or not 1 <= self.soed_substeps <= 1000:
            raise bad_value("gains.soed_substeps", "an integer in [1, 1000]", self.soed_substeps)
        positive("gains.fdtde_threshold_m_s3", self.fdtde_threshold_m_s3)
        non_negative("gains.fdtde_dwell_s", self.fdtde_dwell_s)
        non_negative("gains.fdtde_arm_s", self.fdtde_arm_s)
        value = self.soed_reset_speed_m_s
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0:
            raise bad_value("gains.soed_reset_speed_m_s", "a float > 0 (inf allowed)", value)
        positive("gains.soed_jump_bleed_s", self.soed_jump_bleed_s)
        if self.tde_jerk not in ("soed", "pressure"):
            raise bad_value("gains.tde_jerk", "'soed' or 'pressure'", self.tde_jerk)
        non_negative("gains.tde_blend_rad_s", self.tde_blend_rad_s)
        self._check_gains()

    def _check_gains(self) -> None:
        """Subclasses validate their own gains."""

    @property
    def uses_true_state(self) -> bool:
        """The ideal-derivative mode reads the true velocity and acceleration."""
        return self.derivatives == "ideal"

    def _common(self, nominal, ts) -> np.ndarray:
        L = self.soed_lipschitz_m_s3
        return np.array([
            nominal.b_over_m, nominal.w_a, nominal.p_a, nominal.p_b, nominal.p_c,
            nominal.supply_pressure_pa, ts,
            3.0 * L ** (1.0 / 3.0), 1.5 * math.sqrt(L), 1.1 * L, float(self.soed_substeps),
            1.0 if self.derivatives == "ideal" else 0.0,
            self.fdtde_threshold_m_s3, float(max(1, round(self.fdtde_dwell_s / ts))), self.fdtde_arm_s,
            1.0 if self.tde_jerk == "pressure" else 0.0, self.soed_reset_speed_m_s * ts, self.tde_blend_rad_s,
            min(ts / self.soed_jump_bleed_s, 1.0),
            ts / float(self.soed_substeps),      # the SOED's Euler step, not divided in every sub-step
        ])

    def _common_state(self, y0) -> np.ndarray:
        s = np.zeros(N_COMMON_S)
        s[S_CHI0] = y0[0]
        s[S_X3_PREV] = y0[2]
        return s


@nb.njit(cache=True, inline="always", error_model="numpy")
def wb(pa, ps, x3, sign):
    """w_b(x3, u) = p_a sqrt(P_s - x3 sgn(u)) (3.6), guarded at zero."""
    arg = ps - x3 if sign >= 0.0 else ps + x3
    return pa * math.sqrt(arg) if arg > 1.0 else pa


@nb.njit(cache=True, inline="always", error_model="numpy")
def lie3(bm, wa, pb, pc, x2, x3):
    """L^3_phi xi = ((B/m)^2 - w_a p_b) x2 - w_a (B/m + p_c) x3 (4.7).

    Scalars only: an inlined helper that takes arrays adds reference counting to the loops
    over runs (and stops their vectorisation)."""
    return (bm * bm - wa * pb) * x2 - wa * (bm + pc) * x3


@nb.njit(cache=True, inline="always", error_model="numpy")
def soed_substep(tau, a1, a2, a3, psi1, c0, c1, c2):
    """One Euler sub-step of length ``tau`` of the SOED (4.11)-(4.12) from ``chi = (c0, c1, c2)``.

    Scalars only, as :func:`lie3`."""
    d0 = c0 - psi1
    w0 = -a1 * vm.signed_pow_two_thirds(d0) + c1                   # (4.11), |d|^(2/3) sgn d
    d1 = c1 - w0
    w1 = -a2 * math.copysign(math.sqrt(abs(d1)), d1) + c2          # RES-6: exponent 1/2
    d2 = c2 - w1
    return c0 + tau * w0, c1 + tau * w1, c2 + tau * (-a3 * (1.0 if d2 > 0.0 else (-1.0 if d2 < 0.0 else 0.0)))


@nb.njit(cache=True, inline="always", error_model="numpy")
def front_end(t, y, u_prev, p, s, log, psi1):
    """SOED, TDE and FDTDE of every lane (column) of a block; writes ``psi1`` and ``log[0:4]``.

    Afterwards ``s[S_CHI1]``, ``s[S_CHI2]`` hold psi2, psi3, ``log[0]`` delta_hat and
    ``s[S_L3_PREV]`` the sample's L3. ``p[C_IDEAL]`` is read from the first lane: the
    ideal-derivative mode runs one lane at a time (:func:`one_lane`, which sets chi from the
    plant truth first). ``psi1`` may be the kernel's output ``u`` (it is not read here before
    it is written), which saves an allocation per sample.

    Every loop runs over the lanes innermost. The sub-steps, where the time goes, are
    vectorised by LLVM; they run unmasked for the sub-step count common to all lanes and
    masked only for lanes with more. The other loops read and write too many rows for LLVM's
    runtime alias checks to pay off at 32 lanes, and stay scalar.
    """
    nl = y.shape[1]
    if p[C_IDEAL, 0] == 0.0:
        for l in range(nl):
            jump = y[0, l] - s[S_YPREV, l]                 # a sensor jump is not motion (soed_reset_speed_m_s)
            big = s[S_K, l] > 0.0 and abs(jump) > p[C_JUMP, l]
            s[S_OFF1, l] = s[S_OFF1, l] + jump if big else s[S_OFF1, l]
            s[S_OFF2, l] = s[S_OFF2, l] + jump if big else s[S_OFF2, l]
            s[S_OFF3, l] = s[S_OFF3, l] + jump if big else s[S_OFF3, l]
            psi1[l] = y[0, l] - s[S_OFF3, l]
        n_min = n_max = int(p[C_NSUB, 0])
        for l in range(nl):
            n_min = min(n_min, int(p[C_NSUB, l]))
            n_max = max(n_max, int(p[C_NSUB, l]))
        for i in range(n_min):                             # every lane sub-steps
            for l in range(nl):
                s[S_CHI0, l], s[S_CHI1, l], s[S_CHI2, l] = soed_substep(
                    p[C_TAU, l], p[C_A1, l], p[C_A2, l], p[C_A3, l], psi1[l], s[S_CHI0, l], s[S_CHI1, l],
                    s[S_CHI2, l])
        for i in range(n_min, n_max):                      # the lanes with more sub-steps than others
            for l in range(nl):
                c0, c1, c2 = s[S_CHI0, l], s[S_CHI1, l], s[S_CHI2, l]
                n0, n1, n2 = soed_substep(p[C_TAU, l], p[C_A1, l], p[C_A2, l], p[C_A3, l], psi1[l], c0, c1, c2)
                go = i < p[C_NSUB, l]
                s[S_CHI0, l] = n0 if go else c0
                s[S_CHI1, l] = n1 if go else c1
                s[S_CHI2, l] = n2 if go else c2
    for l in range(nl):
        ts = p[C_TS, l]
        s[S_YPREV, l] = y[0, l]
        psi1[l] = y[0, l] - s[S_OFF3, l]
        g = p[C_BLEED, l]                                  # bleed the jump back in (three lags tau)
        s[S_OFF3, l] += g * (s[S_OFF2, l] - s[S_OFF3, l])
        s[S_OFF2, l] += g * (s[S_OFF1, l] - s[S_OFF2, l])
        s[S_OFF1, l] -= g * s[S_OFF1, l]
        psi2 = s[S_CHI1, l]
        psi3 = s[S_CHI2, l]
        x3 = y[2, l]
        k = s[S_K, l]
        wa = p[C_WA, l]
        phi1 = psi3 + p[C_BM, l] * psi2 - wa * x3
        L3 = lie3(p[C_BM, l], wa, p[C_PB, l], p[C_PC, l], psi2, x3)
        # auxiliary input realised over the last sample (4.9): v_rho = L3 + w_a w_b u
        v_prev = s[S_L3_PREV, l] + wa * wb(p[C_PA, l], p[C_PS, l], s[S_X3_PREV, l], u_prev[l]) * u_prev[l]
        # tde_jerk = "pressure" (not the thesis): the rate of phi1 low-passed, plus the hydraulics
        dphi1 = s[S_DPHI1, l] + min(p[C_BLEND, l] * ts, 1.0) * ((phi1 - s[S_PHI1_PREV, l]) / ts - s[S_DPHI1, l])
        pressure_jerk = wa * (x3 - s[S_X3_PREV, l]) / ts - p[C_BM, l] * 0.5 * (psi3 + s[S_PSI3_PREV, l]) + dphi1
        by_pressure = p[C_JERK, l] != 0.0 and k != 0.0
        s[S_DPHI1, l] = dphi1 if by_pressure else s[S_DPHI1, l]
        jerk = pressure_jerk if by_pressure else (psi3 - s[S_PSI3_PREV, l]) / ts
        delta = 0.0 if k == 0.0 else jerk - v_prev         # (4.13)-(4.15)
        s[S_PSI3_PREV, l] = psi3
        s[S_PHI1_PREV, l] = phi1
        s[S_L3_PREV, l] = L3
        s[S_X3_PREV, l] = x3
        s[S_K, l] = k + 1.0
        # FDTDE (4.16) with dwell [DEF-17], armed after the start-up transient [DEF-18]
        dwell = s[S_DWELL, l] + 1.0 if t >= p[C_ARM, l] and abs(delta) > p[C_MU, l] else 0.0
        s[S_DWELL, l] = dwell
        s[S_ALARM, l] = 1.0 if dwell >= p[C_DWELL, l] else s[S_ALARM, l]
        log[0, l] = delta
        log[1, l] = s[S_ALARM, l]
        log[2, l] = psi2
        log[3, l] = psi3


@nb.njit(cache=True, inline="always", error_model="numpy")
def invert(wa, pa, ps, v, L3, x3):
    """u = (v - L3) / (w_a w_b(x3, sgn(v - L3))) (4.27) with RES-5 (scalars, as :func:`lie3`)."""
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
P_K0, P_K1, P_K2, P_KS, P_GAMMA, P_EPS, P_EPSD, P_ETAMAX, P_DMAX = range(N_COMMON_P, N_COMMON_P + 9)
S_I, S_ETA = N_COMMON_S, N_COMMON_S + 1


@nb.njit(LANE_KERNEL_SIGNATURE, cache=True, error_model="numpy")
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
class Ch4Proposed(_Ch4Base):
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
    signals: ClassVar[tuple[SignalSpec, ...]] = COMMON_SIGNALS + (
        SignalSpec(name="sliding_surface_m_s2", unit="m/s^2", group="internal",
                   description="integral sliding surface s (4.19)"),
        SignalSpec(name="adaptive_gain_m_s3", unit="m/s^3", group="internal",
                   description="adaptive switching gain eta_hat (4.26)"),
        SignalSpec(name="virtual_input_m_s3", unit="m/s^3", group="internal",
                   description="auxiliary input v* (4.23)"),
    )
    state_names: ClassVar[tuple[str, ...]] = ("chi0", "chi1", "chi2", "psi3_prev", "L3_prev", "x3_prev",
                                              "k", "dwell", "alarm", "phi1_prev", "dphi1", "jump_offset1", "jump_offset2", "jump_offset",
                                              "y_prev", "integral", "eta_hat")
    kernel = staticmethod(_proposed_kernel)
    lane_kernel = staticmethod(_proposed_lanes)

    def _check_gains(self) -> None:
        for name in ("bandwidth_rad_s", "adaptation_gamma", "boundary_layer_m_s2"):
            positive(f"gains.{name}", getattr(self, name))
        for name in ("adaptive_gain_max_m_s3", "tde_limit_m_s3"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0:
                raise bad_value(f"gains.{name}", "a float > 0 (inf allowed)", value)
        for name in ("switching_gain_per_s", "dead_zone_m_s2"):
            non_negative(f"gains.{name}", getattr(self, name))

    def parameters(self, nominal, sample_time_s):
        w = self.bandwidth_rad_s
        own = [w**3, 3 * w**2, 3 * w, self.switching_gain_per_s, self.adaptation_gamma,
               self.boundary_layer_m_s2, self.dead_zone_m_s2, self.adaptive_gain_max_m_s3, self.tde_limit_m_s3]
        return np.concatenate([self._common(nominal, sample_time_s), own])

    def initial_state(self, y0, ref0, params):
        return np.concatenate([self._common_state(y0), [0.0, 0.0]])


# ----------------------------------------------------------------------------- PID
PID_KP, PID_KI, PID_KD = range(N_COMMON_P, N_COMMON_P + 3)
S_INT, S_EPREV = N_COMMON_S, N_COMMON_S + 1


@nb.njit(LANE_KERNEL_SIGNATURE, cache=True, error_model="numpy")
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
class Ch4Pid(_Ch4Base):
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
    state_names: ClassVar[tuple[str, ...]] = ("chi0", "chi1", "chi2", "psi3_prev", "L3_prev", "x3_prev",
                                              "k", "dwell", "alarm", "phi1_prev", "dphi1", "jump_offset1", "jump_offset2", "jump_offset",
                                              "y_prev", "integral", "e_prev")
    kernel = staticmethod(_pid_kernel)
    lane_kernel = staticmethod(_pid_lanes)

    def _check_gains(self) -> None:
        for name in ("kp_v_m", "ki_v_m_s", "kd_v_s_m"):
            non_negative(f"gains.{name}", getattr(self, name))

    def parameters(self, nominal, sample_time_s):
        return np.concatenate([self._common(nominal, sample_time_s),
                               [self.kp_v_m, self.ki_v_m_s, self.kd_v_s_m]])

    def initial_state(self, y0, ref0, params):
        return np.concatenate([self._common_state(y0), [0.0, 0.0]])


# ----------------------------------------------------------------------------- BCTDE
B_K1, B_K2, B_K3 = range(N_COMMON_P, N_COMMON_P + 3)


@nb.njit(LANE_KERNEL_SIGNATURE, cache=True, error_model="numpy")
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
class Ch4Bctde(_Ch4Base):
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
    state_names: ClassVar[tuple[str, ...]] = ("chi0", "chi1", "chi2", "psi3_prev", "L3_prev", "x3_prev",
                                              "k", "dwell", "alarm", "phi1_prev", "dphi1", "jump_offset1", "jump_offset2", "jump_offset",
                                              "y_prev")
    kernel = staticmethod(_bctde_kernel)
    lane_kernel = staticmethod(_bctde_lanes)

    def _check_gains(self) -> None:
        for name in ("kb1_per_s", "kb2_per_s", "kb3_per_s"):
            positive(f"gains.{name}", getattr(self, name))

    def parameters(self, nominal, sample_time_s):
        return np.concatenate([self._common(nominal, sample_time_s),
                               [self.kb1_per_s, self.kb2_per_s, self.kb3_per_s]])

    def initial_state(self, y0, ref0, params):
        return self._common_state(y0)
