"""The chapter-4 front end: SOED, time-delay estimate (TDE) and FDTDE detector (4.11)-(4.16).

Shared by the three chapter-4 controllers (:mod:`ehadata.controllers.ch4`) and by the
offline FDTDE replay (:mod:`ehadata.diagnosers.fdtde`), on a block of runs (one column each)
through :func:`front_end`:

* the SOED (:mod:`ehadata.observers.soed`), sub-stepped with the measurement held, on a
  jump-aware input (``soed_reset_speed_m_s``, not in the thesis); or, for debugging, ideal
  derivatives from the plant truth (set by the controller before the call);
* the TDE (4.13)-(4.15) of the lumped disturbance
  ``delta_hat(k) = (psi3(k) - psi3(k-1))/T_s - v_rho(k-1)``, where ``v_rho(k-1)`` is the
  auxiliary input actually realised over the last sample,
  ``v_rho = L3_phi xi + w_a w_b(x3, u) u`` (4.9), computed from the applied command; or the
  pressure-aided jerk (``tde_jerk = "pressure"``, not the thesis's);
* the FDTDE detector (4.16), [DEF-17]: alarm when ``|delta_hat| > mu`` has held for the
  dwell ``tau_mu`` after the arming time (the first second is a start-up transient
  [DEF-18]); the alarm latches.

:class:`TdeFrontEnd` holds the gains and builds the parameter vector (layout ``C_*``, the
first :data:`N_FRONT_END_P` rows of a chapter-4 controller's parameters) and the initial
state (layout ``S_*``, the first :data:`N_FRONT_END_S` rows of its state). The front end
writes the :data:`FRONT_END_SIGNALS` to ``log[0:4]``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numba as nb
import numpy as np

from ehadata import compilation  # noqa: F401  (interleaves the loops compiled below; see ehadata.compilation)
from ehadata import validation as check
from ehadata.observers.soed import soed_gains, soed_substep
from ehadata.result import SignalSpec

# parameter layout: the nominal model, T_s, the SOED, the FDTDE, the options
(C_BM, C_WA, C_PA, C_PB, C_PC, C_PS, C_TS, C_A1, C_A2, C_A3, C_NSUB, C_IDEAL, C_MU, C_DWELL, C_ARM,
 C_JERK, C_JUMP, C_BLEND, C_BLEED, C_TAU) = range(20)
#: Rows of the front end's parameters (a controller's own follow).
N_FRONT_END_P = 20
# state layout: the SOED, the TDE's memory of the last sample, the FDTDE, the jump-aware input
(S_CHI0, S_CHI1, S_CHI2, S_PSI3_PREV, S_L3_PREV, S_X3_PREV, S_K, S_DWELL, S_ALARM, S_PHI1_PREV, S_DPHI1, S_OFF1,
 S_OFF2, S_OFF3, S_YPREV) = range(15)
#: Rows of the front end's state (a controller's own follow).
N_FRONT_END_S = 15
#: Names of the front end's state rows, in order.
FRONT_END_STATE = ("chi0", "chi1", "chi2", "psi3_prev", "L3_prev", "x3_prev", "k", "dwell", "alarm", "phi1_prev",
                   "dphi1", "jump_offset1", "jump_offset2", "jump_offset", "y_prev")

#: What the front end logs, in ``log[0:4]``.
FRONT_END_SIGNALS = (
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
class TdeFrontEnd:
    """Gains of the chapter-4 front end (differentiator, TDE and FDTDE detector).

    Errors name the fields as a controller's ``[gains]`` table does (``gains.soed_substeps``).

    Attributes
    ----------
    derivatives : str
        ``"soed"`` (default) or ``"ideal"`` (true velocity and acceleration; debugging only).
    soed_lipschitz_m_s3 : float
        L, the bound on the third derivative of y used by the SOED gains [DEF-7]. Default 300,
        not DEF-7's 10: with L = 10 the proposed loop diverges at about 2 s. L also sets how
        fast the acceleration estimate may slew (a3 T_s per sample), so a larger L tolerates
        faster transients (load start-up, leakage onsets) at the price of more chattering in
        delta_hat: L = 100 gives 0.020 mm healthy RMS on C4-S1, 300 gives 0.030 mm; without
        the jump-aware input (``soed_reset_speed_m_s``) L = 100 diverges after any
        position-sensor step of 1 mm or more.
    soed_substeps : int
        Euler sub-steps of the SOED per controller sample, in [1, 1000].
    fdtde_threshold_m_s3 : float
        mu of (4.16). Each chapter-4 controller's default is the calibration rule (1.5 x
        healthy max |delta_hat| over t in [1, T], §4.3.2) applied to its own run of scenario
        C4-S1 with the ``light`` disturbance preset, rounded to 10 m/s^3; see
        :func:`ehadata.reproduce.ch4.calibrate_fdtde` (a test recalibrates it). The thesis's
        150 (units not stated) would false-alarm on any of our presets (docs/model.md §5.1).
    fdtde_dwell_s : float
        tau_mu [DEF-17].
    fdtde_arm_s : float
        No alarm before this time (start-up transient, [DEF-18]).
    soed_reset_speed_m_s : float
        Jump-aware SOED (not in the thesis). A change of the measured position by more than
        this speed times T_s between two samples (4 m/s, above the no-load speed at 10 V,
        K_v 10 V sqrt(P_s)/A = 3.2 m/s; 0.8 mm at T_s = 0.2 ms) cannot be motion: it is a
        sensor jump (2.5 m/s fires on diverging runs with large leakages). The jump is then
        taken out of the differentiator's input and of psi_1 and bled back in smoothly
        (below), so the SOED (4.11)-(4.12) never differentiates a step. Without it a step of
        1-25 mm makes chi_2 slew at its limit a_3 = 1.1 L, the TDE (4.13) integrates the
        wrong jerk and the proposed and BCTDE loops saturate at 10 V and lose tracking by
        about 0.2 m for seconds. It never fires in the thesis's runs C4-S1/C4-S2 (Table 4.1
        and the FDTDE thresholds are unchanged); ``inf`` = the thesis's SOED.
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
        docs/model.md §4.1.2) and ``phi1_dot_f`` the SOED's rate of ``phi1 = psi3 + (B/m)
        psi2 - w_a x3`` low-passed at ``tde_blend_rad_s`` (a complementary split: hydraulics
        from the pressure, the slow load and friction rate from the SOED). Not the thesis's
        TDE: it moves Table 4.1 and the FDTDE thresholds, so it is an option. Why it exists:
        the SOED's chi_2 changes by at most a_3 T_s per sample, so once |y^(3)| exceeds ~L
        the TDE sees a rate-limited jerk. With a load, the start-up (delta_hat(0) = 0 against
        a true delta of order w_a p_c x3(0) x mismatch, ~1e5 m/s^3 at 2-4 kN) kicks the plant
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

    def __post_init__(self) -> None:
        check.choice("gains.derivatives", self.derivatives, ("soed", "ideal"))
        check.positive("gains.soed_lipschitz_m_s3", self.soed_lipschitz_m_s3)
        check.integer("gains.soed_substeps", self.soed_substeps, low=1, high=1000)
        check.positive("gains.fdtde_threshold_m_s3", self.fdtde_threshold_m_s3)
        check.non_negative("gains.fdtde_dwell_s", self.fdtde_dwell_s)
        check.non_negative("gains.fdtde_arm_s", self.fdtde_arm_s)
        check.positive("gains.soed_reset_speed_m_s", self.soed_reset_speed_m_s, finite=False)
        check.positive("gains.soed_jump_bleed_s", self.soed_jump_bleed_s)
        check.choice("gains.tde_jerk", self.tde_jerk, ("soed", "pressure"))
        check.non_negative("gains.tde_blend_rad_s", self.tde_blend_rad_s)

    def parameters(self, nominal, sample_time_s: float) -> np.ndarray:
        """The front end's parameter vector (layout ``C_*``) for the nominal model
        :class:`~ehadata.params.PlantParameters` ``nominal`` and the sample time T_s."""
        ts = sample_time_s
        a1, a2, a3 = soed_gains(self.soed_lipschitz_m_s3)
        return np.array([
            nominal.b_over_m, nominal.w_a, nominal.p_a, nominal.p_b, nominal.p_c,
            nominal.supply_pressure_pa, ts,
            a1, a2, a3, float(self.soed_substeps),
            1.0 if self.derivatives == "ideal" else 0.0,
            self.fdtde_threshold_m_s3, float(max(1, round(self.fdtde_dwell_s / ts))), self.fdtde_arm_s,
            1.0 if self.tde_jerk == "pressure" else 0.0, self.soed_reset_speed_m_s * ts, self.tde_blend_rad_s,
            min(ts / self.soed_jump_bleed_s, 1.0),
            ts / float(self.soed_substeps),      # the SOED's Euler step, not divided in every sub-step
        ])

    @staticmethod
    def initial_state(y0) -> np.ndarray:
        """The front end's state at t = 0 (layout ``S_*``): the SOED at the first measured
        position ``y0[0]``, the TDE's last pressure at ``y0[2]``."""
        s = np.zeros(N_FRONT_END_S)
        s[S_CHI0] = y0[0]
        s[S_X3_PREV] = y0[2]
        return s


#: The gains of :class:`TdeFrontEnd`, which a chapter-4 controller carries as its own.
FRONT_END_GAINS = tuple(f.name for f in fields(TdeFrontEnd))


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
def _soed_lanes(y, p, s, psi1):
    """The jump-aware SOED input and the SOED sub-steps of every lane (module docstring)."""
    nl = y.shape[1]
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


@nb.njit(cache=True, inline="always", error_model="numpy")
def front_end(t, y, u_prev, p, s, log, psi1):
    """SOED, TDE and FDTDE of every lane (column) of a block; writes ``psi1`` and ``log[0:4]``.

    ``y`` (3, n) is the measurement, ``u_prev`` (n,) the command applied over the last
    sample, ``p`` (P, n) and ``s`` (S, n) the parameters and state whose first rows are the
    front end's (layouts ``C_*``, ``S_*``). Afterwards ``s[S_CHI1]``, ``s[S_CHI2]`` hold
    psi2, psi3, ``log[0]`` delta_hat and ``s[S_L3_PREV]`` the sample's L3. ``p[C_IDEAL]`` is
    read from the first lane: the ideal-derivative mode runs one lane at a time (the caller
    sets chi from the plant truth first). ``psi1`` may be the kernel's output ``u`` (it is
    not read here before it is written), which saves an allocation per sample.

    Every loop runs over the lanes innermost. The sub-steps, where the time goes, are
    vectorised by LLVM; they run unmasked for the sub-step count common to all lanes and
    masked only for lanes with more. The other loops read and write too many rows for LLVM's
    runtime alias checks to pay off at 32 lanes, and stay scalar. Compiled once, as a function
    of its own, for every chapter-4 law and the offline replay.
    """
    nl = y.shape[1]
    if p[C_IDEAL, 0] == 0.0:
        _soed_lanes(y, p, s, psi1)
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
