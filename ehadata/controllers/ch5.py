"""Chapter-5 family: BLF command-filtered backstepping + two NDOs + LOE reconfiguration.

docs/model.md §4.2, §5.2, §5.3; thesis (5.2)-(5.45). Chapter 5 uses ``e = actual - desired`` (5.7)
and the state ``x = [y, y', w_a P_L]`` (5.2): the controller scales the measured load
pressure by ``w_a = A/m`` on input, so ``x3`` is an acceleration [m/s^2]. The laws use the
measured velocity ``y[1]`` for ``x2`` (the thesis's laws use x2 directly and do not say
where it comes from; a velocity sensor is assumed, as in chapter 6).

One compiled kernel serves every chapter-5 controller (one specialisation of the simulator
loop); the classes differ only by their parameter vector:

``ch5-proposed``
    BLF-CFC + NDO 1 + NDO 2 (5.7)-(5.24); LOE decision on the recursive least-squares
    estimate of :func:`ehadata.observers.ndo.rls_loe_update` ([DEF-21], online form):
    ``1 - nu_hat >= T_h`` held for the dwell (RES-20), latched; then the thesis's
    reconfigurable law (5.32) with the adaptive law (5.33) in the normalised form of RES-14
    (``theta_hat = g3 Phi_hat``, started at ``1/nu_hat``). Gains: the thesis's, except
    ``k3 = 250``, ``L2 = 200``, ``Gamma = 1e-4``, ``T_h = 0.2`` (see below).
    ``reconfiguration = "certainty-equivalence"`` selects ``u = -alpha3/(nu_hat g3)`` instead
    (with ``nu_hat g3`` also in NDO 2, docs/model.md [DEF-11] made consistent).
``ch5-proposed-as-printed``
    The thesis's gains (k3 = 25, L2 = 65, Gamma = 0.5, T_h = 0.05) and its decision (5.43) on
    ``nu_hat = 1/theta_hat`` of (5.33) run from t = 0 (RES-14, RES-20). It false-alarms at
    the arming time and then tracks at about 12 mm RMS: kept to document the failure.
``ch5-c1``
    BLF backstepping with the two NDOs and no command filter (5.45), RES-15, RES-16,
    ``alpha1'``, ``alpha2'`` by backward differences [DEF-12]; no LOE compensation.
``ch5-c2``
    BLF-CFC without disturbance observers, always the reconfigurable law (5.32)-(5.33).

C1 and C2 take the same k1, k2, k3, L1, L2 as ``ch5-proposed`` (thesis §5.4.1).

Nominal law, per sample (docs/model.md §4.2.1, thesis numbers):

* bounds ``y_u, y_l`` (docs/model.md §4.2), margins ``k_x = x1d - y_l``, ``k_y = y_u - x1d``;
* ``e1 = x1 - x1d``, ``z1 = e1 - v1``; ``k_b = k_y`` if ``z1 >= 0`` else ``k_x`` (RES-10);
  ``phi_1 = 1/(k_b^2 - z1^2)`` with ``|z1|`` clipped at ``0.99 k_b`` and a latched
  violation flag [DEF-10];
* ``k_u = sqrt((k_x'/k_x)^2 + (k_y'/k_y)^2) + gamma_1``, ``alpha1 = -k1 e1 - k_u z1 + x1d'`` (5.12);
* command filters ``o_i alpha_i^c' + alpha_i^c = alpha_i``, ``alpha_i^c(0) = alpha_i(0)`` (5.8);
* ``e2 = x2 - alpha1^c``, ``z2 = e2 - v2``; NDO 1 (5.17), RES-11;
* ``alpha2 = -k2 e2 - f2 - phi1_hat + alpha1^c' - phi_1 z1`` (5.16), RES-12;
* ``e3 = z3 = x3 - alpha2^c`` (v3 = 0); NDO 2 (5.22);
* ``alpha3 = k3 e3 + phi3 + phi2_hat - alpha2^c' + z2`` (5.26); ``u = -alpha3/g3`` (5.24);
* compensators ``v1' = -k1 v1 + v2 + alpha1^c - alpha1``, ``v2' = -k2 v2 + alpha2^c - alpha2`` (5.9);
* reconfigured: ``u_a = -z3 Phi^2 alpha3^2 / sqrt(z3^2 Phi^2 alpha3^2 + sigma1^2)`` (5.32),
  ``theta' = Gamma z3 alpha3 - b0 theta``, ``Phi = theta/g3`` (5.33), RES-14.

Every internal ODE is explicit Euler at T_s (docs/model.md §4). NDO 2 is advanced at the start of a
sample over the previous one, with the command actually applied there (``u_prev``).
``default_sample_time_s = 1e-4`` (docs/model.md §8; the thesis gives none for chapter 5). The
command-filter constant is RES-13's ``o = 0.005 s``.

What was tried to make the printed reconfiguration work (this code, docs/model.md §4.2 schedule:
``light`` disturbance from 10 s, leakage C_f0 from 20 s, nu = 0.4 from 30 s; numbers are
RMS tracking errors; :data:`AS_PRINTED_TRIALS` holds them):

1. Thesis gains, printed decision (5.43) on the shadow-run (5.33): false alarm at the arming
   time (1.05 s; ``nu_hat = 1/theta_hat`` falls to 1e-4 then turns negative), then (5.32)
   in healthy conditions: 12.1 / 11.9 / 11.6 / 9.5 mm over [1,10] / [11,20] / [21,30] /
   [31,40] s. With Gamma = 1e-5 the false alarm comes at 2.95 s (2.5 / 4.2 / 4.3 / 0.61 mm).
   The decision (5.43) cannot work: theta_hat is only excited by the law it switches on.
2. The law (5.32)-(5.33) by itself (switch forced at the LOE onset, ``reconfigure_at_s``),
   thesis gains, RMS over [31, 34] s, grid sigma_10 in {0.2, 1e-2, 1e-4, 1e-7} x
   normalised Gamma in {0.5, 1e-3, 1e-5, 1e-7}: sigma_10 makes no difference (the law is a
   smoothed sliding mode on z3, docs/model.md §4.2.2). At T_s = 1e-4 s: Gamma = 0.5 -> 9.5 mm
   (theta_hat -> -1.7e7), 1e-3 -> 9.7 mm, **1e-5 -> 0.61 mm** (theta_hat -> 3.9, i.e. above
   1/nu = 2.5 as the smooth sign needs), 1e-7 -> 11.1 mm (too slow). At T_s = 2e-5 s:
   0.5 -> 1.63 mm, 1e-3 -> 1.15 mm, **1e-5 -> 0.24 mm**, 1e-7 -> 11.2 mm. Nothing diverged.
   So with RES-14's normalisation and Gamma scaled down ~5e4-fold the printed law works.
3. The nominal loop (k3 = 25, L2 = 65) is fragile to the input gain: in healthy runs a
   3 % over-estimate of g3 raises the RMS error from 0.73 to 2.7 mm (a 10 Hz oscillation,
   the NDO-2 band, with stick-slip at the Coulomb friction). Without reconfiguration it
   diverges at 36.4 s under nu = 0.4 (docs/model.md §4.2.2). With k3 = 250 the same over-estimate
   gives 0.23 -> 0.57 mm. Pairs (k3, L2) tried on the whole schedule with the RLS decision
   and certainty equivalence, RMS over [31,40] s: (25,65) 2.56 mm with the position bound
   violated by 15 mm after the LOE; (25,200) 1.03; (25,400) 0.57; (100,65) 1.33;
   (250,65) 0.60; **(250,200) 0.27 mm, bounds respected**.
4. The RLS decision with the thesis's T_h = 0.05 false-alarms in healthy runs: with the
   ``light`` parameter mismatch its estimate sits at 0.94-0.99; T_h = 0.2 detects nu = 0.4
   0.24-0.5 s after the onset (the reference is at rest at 30 s, so there is no excitation
   at first). Windows of 0.5, 1 and 2 s give the same healthy minimum (0.94).
5. Whole schedule, (k3, L2) = (250, 200), RLS decision, (5.32) with normalised Gamma in
   {1e-4, 1e-5, 1e-6}: [31,40] s RMS 0.31 / 0.63 / 0.91 mm, max error after 30 s 1.7 mm;
   certainty equivalence: 0.27 mm RMS but 10.2 mm max. With the thesis's (25, 65) the best
   was Gamma = 1e-6 at 0.97 mm, 10.8 mm max. Chosen default: (250, 200), Gamma = 1e-4.

Diagnoser signals (group ``diagnoser``): ``ndo_mismatched_estimate_m_s2`` (phi1_hat),
``ndo_matched_estimate_m_s3`` (phi2_hat), ``ndo_bias_residual_m_s3`` (phi2_hat minus its
mean over the reference window, docs/model.md §5.2), ``loe_estimate`` (the nu_hat the controller's
decision uses), ``loe_estimate_adaptive`` (1/theta_hat of (5.33), the thesis's (5.43)
feature), ``loe_residual`` (1 - nu_hat, RES-20) and ``loe_alarm``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numba as nb
import numpy as np

from ehadata import compilation  # noqa: F401  (interleaves the loops compiled below; see ehadata.compilation)
from ehadata import validation as check
from ehadata.controllers.base import Controller
from ehadata.errors import bad_value
from ehadata.observers.ndo import (RLS_SIZE, adaptive_loe_step, g3, ndo1_step, ndo2_step,
                                   rls_loe_update)
from ehadata.result import SignalSpec

# --------------------------------------------------------------------------- parameter layout
(P_BM, P_WA, P_PA, P_PB, P_PC, P_PS, P_TS,
 P_K1, P_K2, P_K3, P_O1, P_O2, P_G1, P_L1, P_L2,
 P_YU0, P_YL0, P_YA, P_YW, P_YPH,
 P_STRUCT, P_NDO, P_LAW,
 P_GAMMA, P_B0, P_SIG0, P_SIGD, P_NORM,
 P_TH, P_DWELL, P_ARM, P_RECONF_AT,
 P_LAMBDA, P_RIDGE, P_NUMIN,
 P_BIAS_T0, P_BIAS_T1, P_DECISION, P_RECONF) = range(39)
N_P = 39

STRUCT_CFC, STRUCT_C1 = 0, 1
LAW_NOMINAL, LAW_SWITCHED, LAW_ALWAYS = 0, 1, 2
DECISION_RLS, DECISION_ADAPTIVE = 0, 1
RECONF_CERTAINTY, RECONF_ADAPTIVE = 0, 1
DECISIONS = {"rls": DECISION_RLS, "adaptive-5.43": DECISION_ADAPTIVE}
RECONFIGURATIONS = {"certainty-equivalence": RECONF_CERTAINTY, "adaptive-5.32": RECONF_ADAPTIVE}

# --------------------------------------------------------------------------- state layout
(S_K, S_A1C, S_A2C, S_V1, S_V2, S_CHI1, S_CHI2, S_THETA, S_MODE, S_DWELL, S_ALARM, S_VIOL,
 S_Z3P, S_X2P, S_X3P, S_PLP, S_NUMP, S_A1P, S_A2P, S_NU,
 S_BSUM, S_BN, S_BMEAN) = range(23)
S_RLS = 23
N_S = S_RLS + RLS_SIZE

STATE_NAMES = ("k", "alpha1c", "alpha2c", "v1", "v2", "chi1", "chi2", "theta_hat", "mode", "dwell",
               "alarm", "blf_violation", "z3_prev", "x2_prev", "x3_prev", "pl_prev", "nu_model_prev",
               "alpha1_prev", "alpha2_prev", "nu_hat", "bias_sum", "bias_n", "bias_mean",
               "rls_r11", "rls_r12", "rls_r22", "rls_b1", "rls_b2")

SIGNALS = (
    SignalSpec(name="ndo_mismatched_estimate_m_s2", unit="m/s^2", group="diagnoser",
               description="NDO 1 estimate phi1_hat of the mismatched disturbance (5.17)"),
    SignalSpec(name="ndo_matched_estimate_m_s3", unit="m/s^3", group="diagnoser",
               description="NDO 2 estimate phi2_hat of matched disturbance + bias + (nu_m - nu) g3 u (5.22)"),
    SignalSpec(name="ndo_bias_residual_m_s3", unit="m/s^3", group="diagnoser",
               description="NDO-2 bias residual r_zeta = phi2_hat (5.22) minus its mean over the reference window [DEF-19]"),
    SignalSpec(name="loe_estimate", unit="1", group="diagnoser",
               description="LOE estimate nu_hat used by the decision (RLS [DEF-21], or 1/theta_hat (5.43))"),
    SignalSpec(name="loe_estimate_adaptive", unit="1", group="diagnoser",
               description="thesis LOE feature nu_hat = 1/theta_hat of (5.33), RES-14 normalised"),
    SignalSpec(name="loe_residual", unit="1", group="diagnoser",
               description="LOE residual 1 - nu_hat that the decision (5.43) compares with T_h (RES-20)"),
    SignalSpec(name="loe_alarm", unit="1", group="diagnoser",
               description="LOE decision 1 - nu_hat >= T_h held for the dwell, latched (5.43), RES-20"),
    SignalSpec(name="reconfigured", unit="1", group="internal",
               description="1 once the reconfigurable law (5.32) is in use"),
    SignalSpec(name="blf_violation", unit="1", group="internal",
               description="latched flag |z1| >= 0.99 k_b [DEF-10]"),
    SignalSpec(name="z1_m", unit="m", group="internal", description="compensated position error z1 (5.9)"),
    SignalSpec(name="z3_m_s2", unit="m/s^2", group="internal", description="pressure-channel error z3 (5.21)"),
    SignalSpec(name="alpha3_m_s3", unit="m/s^3", group="internal", description="intermediate control alpha3 (5.26)"),
    SignalSpec(name="theta_hat", unit="1", group="internal",
               description="normalised adaptive estimate theta_hat = g3 Phi_hat of 1/nu (5.33), RES-14"),
)
L_PHI1, L_PHI2, L_BIAS, L_NU, L_NUA, L_RHO, L_ALARM, L_MODE, L_VIOL, L_Z1, L_Z3, L_A3, L_THETA = range(13)


@nb.njit(cache=True, inline="always")
def _bounds(t, p):
    """y_u, y_l and their rates (docs/model.md §4.2): offset + a cos(w t + phase)."""
    c = math.cos(p[P_YW] * t + p[P_YPH])
    s = math.sin(p[P_YW] * t + p[P_YPH])
    a = p[P_YA]
    return p[P_YU0] + a * c, p[P_YL0] + a * c, -a * p[P_YW] * s


@nb.njit(cache=True, inline="always")
def _log_sample(t, p, s, log, phi1_hat, phi2_hat, nu_dec, nu_adaptive, rho, z1, z3, alpha3, theta):
    """The bias residual (docs/model.md §5.2: phi2_hat minus its mean over [t0, t1)) and the
    sample's log (layout ``L_*``)."""
    if p[P_BIAS_T0] <= t < p[P_BIAS_T1]:
        s[S_BSUM] += phi2_hat
        s[S_BN] += 1.0
        s[S_BMEAN] = s[S_BSUM] / s[S_BN]
    bias = phi2_hat - s[S_BMEAN] if t >= p[P_BIAS_T1] else 0.0
    log[L_PHI1] = phi1_hat
    log[L_PHI2] = phi2_hat
    log[L_BIAS] = bias
    log[L_NU] = nu_dec
    log[L_NUA] = nu_adaptive
    log[L_RHO] = rho
    log[L_ALARM] = s[S_ALARM]
    log[L_MODE] = s[S_MODE]
    log[L_VIOL] = s[S_VIOL]
    log[L_Z1] = z1
    log[L_Z3] = z3
    log[L_A3] = alpha3
    log[L_THETA] = theta


@nb.njit(cache=True)
def _ch5_kernel(t, y, ref, x_true, u_prev, p, s, log):
    ts = p[P_TS]
    bm, wa, pa, pb, pc, ps = p[P_BM], p[P_WA], p[P_PA], p[P_PB], p[P_PC], p[P_PS]
    k1, k2, k3 = p[P_K1], p[P_K2], p[P_K3]
    l1, l2 = p[P_L1], p[P_L2]
    use_ndo = p[P_NDO] != 0.0
    law = int(p[P_LAW])
    first = s[S_K] == 0.0
    x1 = y[0]
    x2 = y[1]
    pl = y[2]
    x3 = wa * pl                                                   # (5.2) x3 = w_a P_L
    phi3 = -pc * x3 - wa * pb * x2                                 # (5.2)
    f2 = -bm * x2

    # -- NDO 2 (5.22) and the LOE estimators over the previous sample, with the applied u
    if first:
        s[S_CHI1] = -l1 * x2
        s[S_CHI2] = -l2 * x3
        s[S_THETA] = 1.0
        s[S_NU] = 1.0
        s[S_NUMP] = 1.0
    else:
        x2p, x3p, plp = s[S_X2P], s[S_X3P], s[S_PLP]
        g3u = g3(wa, pa, ps, plp, u_prev) * u_prev
        s[S_CHI2] = ndo2_step(s[S_CHI2], x2p, x3p, s[S_Z3P], s[S_NUMP] * g3u, wa, pb, pc, l2, ts)
        phi3p = -pc * x3p - wa * pb * x2p
        s[S_NU] = rls_loe_update(s[S_RLS:S_RLS + RLS_SIZE], x3p, x3, phi3p, phi3, g3u, ts,
                                 p[P_LAMBDA], p[P_RIDGE])
    phi1_hat = s[S_CHI1] + l1 * x2 if use_ndo else 0.0            # (5.17), RES-11
    phi2_hat = s[S_CHI2] + l2 * x3 if use_ndo else 0.0            # (5.22)

    # -- time-varying bounds and margins (docs/model.md §4.2)
    yu, yl, ydot = _bounds(t, p)
    kx = ref[0] - yl
    ky = yu - ref[0]
    kx_dot = ref[1] - ydot
    ky_dot = ydot - ref[1]
    e1 = x1 - ref[0]                                               # (5.7)

    if p[P_STRUCT] == STRUCT_C1:
        # ---------------------------------------------------------------- C1 (5.45)
        kb = ky if e1 >= 0.0 else kx
        ee = min(abs(e1), 0.99 * kb)
        if abs(e1) >= 0.99 * kb:
            s[S_VIOL] = 1.0
        alpha1 = -k1 * (1.0 - ee * ee / (kb * kb)) * e1            # RES-16
        a1dot = 0.0 if first else (alpha1 - s[S_A1P]) / ts         # [DEF-12]
        e2 = x2 - ref[1] - alpha1
        alpha2 = -f2 - phi1_hat + a1dot - k2 * e2 - e1 / (kb * kb - ee * ee)
        a2dot = 0.0 if first else (alpha2 - s[S_A2P]) / ts
        e3 = x3 - ref[2] - alpha2
        num = -phi3 - phi2_hat + ref[3] + a2dot - k3 * e3 - e2      # RES-15
        z1 = e1
        z2 = e2
        z3 = e3
        alpha3 = -num
        s[S_A1P] = alpha1
        s[S_A2P] = alpha2
    else:
        # ---------------------------------------------------------------- BLF-CFC (5.7)-(5.26)
        z1 = e1 - s[S_V1]
        kb = ky if z1 >= 0.0 else kx                               # RES-10
        zz = min(abs(z1), 0.99 * kb)
        if abs(z1) >= 0.99 * kb:
            s[S_VIOL] = 1.0                                        # [DEF-10]
        phi_1 = 1.0 / (kb * kb - zz * zz)                          # (5.14)
        ku = math.sqrt((kx_dot / kx) ** 2 + (ky_dot / ky) ** 2) + p[P_G1]
        alpha1 = -k1 * e1 - ku * z1 + ref[1]                       # (5.12)
        if first:
            s[S_A1C] = alpha1                                      # (5.8) alpha_c(0) = alpha(0)
        a1c = s[S_A1C]
        a1c_dot = (alpha1 - a1c) / p[P_O1]                         # (5.8)
        e2 = x2 - a1c
        z2 = e2 - s[S_V2]
        alpha2 = -k2 * e2 - f2 - phi1_hat + a1c_dot - phi_1 * z1   # (5.16), RES-12
        if first:
            s[S_A2C] = alpha2
        a2c = s[S_A2C]
        a2c_dot = (alpha2 - a2c) / p[P_O2]
        e3 = x3 - a2c
        z3 = e3                                                    # v3 = 0
        alpha3 = k3 * e3 + phi3 + phi2_hat - a2c_dot + z2          # (5.26)
        # compensators (5.9) and command filters (5.8), explicit Euler
        v1, v2 = s[S_V1], s[S_V2]
        s[S_V1] = v1 + ts * (-k1 * v1 + v2 + (a1c - alpha1))
        s[S_V2] = v2 + ts * (-k2 * v2 + (a2c - alpha2))
        s[S_A1C] = a1c + ts * a1c_dot
        s[S_A2C] = a2c + ts * a2c_dot

    # -- thesis adaptive law (5.33), RES-14: theta_hat = g3 Phi_hat estimates 1/nu
    if first and p[P_NORM] == 0.0:
        s[S_THETA] = 1.0 / g3(wa, pa, ps, pl, 1.0)                 # thesis SI Phi_hat(0) = 1/g3
    theta = s[S_THETA]
    scale = 1.0 if p[P_NORM] != 0.0 else g3(wa, pa, ps, pl, -z3)
    nu_adaptive = 1.0 / (theta * scale) if theta != 0.0 else math.inf   # (5.43)
    # -- decision (5.43) with RES-20 on the estimate this controller uses
    nu_dec = nu_adaptive if p[P_DECISION] == DECISION_ADAPTIVE else s[S_NU]
    rho = 1.0 - nu_dec
    if law == LAW_SWITCHED and t >= p[P_ARM] and rho >= p[P_TH]:
        s[S_DWELL] += 1.0
    else:
        s[S_DWELL] = 0.0
    if s[S_DWELL] >= p[P_DWELL]:
        s[S_ALARM] = 1.0
    if s[S_MODE] == 0.0 and (law == LAW_ALWAYS or (law == LAW_SWITCHED and (s[S_ALARM] != 0.0
                                                                            or t >= p[P_RECONF_AT]))):
        s[S_MODE] = 1.0
        if p[P_DECISION] == DECISION_RLS and law == LAW_SWITCHED and p[P_NORM] != 0.0:
            # start (5.33) from the detected value: theta_hat = 1/nu_hat
            theta = 1.0 / min(max(s[S_NU], p[P_NUMIN]), 1.0)

    # -- the control
    nu_model = 1.0
    if s[S_MODE] != 0.0 and p[P_RECONF] == RECONF_ADAPTIVE:
        # reconfigurable law (5.32): u_a = -z3 Phi^2 a3^2 / sqrt(z3^2 Phi^2 a3^2 + sigma^2)
        gs = g3(wa, pa, ps, pl, -z3)
        phi_hat = theta / gs if p[P_NORM] != 0.0 else theta
        w = z3 * phi_hat * alpha3
        sig = p[P_SIG0] * math.exp(-p[P_SIGD] * t)
        den = math.sqrt(w * w + sig * sig)
        u = -w * phi_hat * alpha3 / den if den > 0.0 else 0.0
    elif s[S_MODE] != 0.0:
        nu_model = min(max(s[S_NU], p[P_NUMIN]), 1.0)
        u = -alpha3 / (nu_model * g3(wa, pa, ps, pl, -alpha3))   # (5.24) with g3 -> nu_hat g3
    else:
        u = -alpha3 / g3(wa, pa, ps, pl, -alpha3)                 # (5.24)
    # (5.33), shadow-run for every law so (5.43) is always logged
    s[S_THETA] = adaptive_loe_step(theta, z3, alpha3, p[P_GAMMA], p[P_B0], ts)

    # -- NDO 1 (5.17), explicit Euler; NDO 2 inputs stored for the next sample
    s[S_CHI1] = ndo1_step(s[S_CHI1], x2, x3, z2, bm, l1, ts)
    s[S_Z3P] = z3
    s[S_X2P] = x2
    s[S_X3P] = x3
    s[S_PLP] = pl
    s[S_NUMP] = nu_model
    s[S_K] += 1.0

    _log_sample(t, p, s, log, phi1_hat, phi2_hat, nu_dec, nu_adaptive, rho, z1, z3, alpha3, theta)
    return u


@dataclass(frozen=True, kw_only=True)
class Ch5Controller(Controller):
    """Gains shared by the chapter-5 controllers (thesis §5.4.1 simulation values).

    Attributes
    ----------
    k1_per_s, k2_per_s, k3_per_s : float
        Backstepping gains k1, k2, k3 (thesis: 50, 150, 25).
    o1_s, o2_s : float
        Command-filter time constants o1, o2 (5.8). RES-13: 0.005 s (thesis: 0.05, diverges).
    gamma1_per_s : float
        BLF robustness margin gamma_1 of (5.12) (thesis: 0.1).
    l1_per_s, l2_per_s : float
        NDO gains L1, L2 (thesis: 50, 65).
    upper_bound_offset_m, lower_bound_offset_m, bound_amplitude_m, bound_frequency_hz, bound_phase_rad : float
        ``y_u = 0.025 + 0.002 cos(pi t - pi)``, ``y_l = -0.005 + 0.002 cos(pi t - pi)`` m (§5.4.1).
    adaptation_gain : float
        Gamma of (5.33) for the normalised theta_hat (RES-14; thesis 0.5).
    sigma_decay_b0_per_s : float
        b0 of (5.33) (thesis 1.3).
    sigma1 : float
        sigma_10 of sigma_1(t) = sigma_10 exp(-c t) in (5.32) (thesis 0.2; units of z3 Phi alpha3).
    sigma1_decay_per_s : float
        c (thesis 0.03).
    normalised_estimate : bool
        RES-14: adapt theta_hat = g3 Phi_hat (True) or the thesis's SI Phi_hat (False).
    loe_threshold : float
        T_h of (5.43) on the loss 1 - nu_hat (RES-20; thesis 0.05).
    loe_dwell_s : float
        Dwell of the LOE decision [DEF-20].
    loe_arm_s : float
        No LOE decision before this time (start-up transient).
    reconfigure_at_s : float
        Switch to the reconfigured law at this time whatever the decision says
        (``inf`` = only on the decision); an oracle for studying the law by itself.
    loe_window_s : float
        Time constant of the RLS LOE estimator's exponential window.
    loe_ridge : float
        Regularisation of the RLS LOE estimator.
    nu_min : float
        Lower clamp of nu_hat in the reconfigured law [DEF-11].
    decision : str
        ``"rls"`` (RLS estimate, [DEF-21]) or ``"adaptive-5.43"`` (1/theta_hat of (5.33)).
    reconfiguration : str
        ``"adaptive-5.32"`` (the thesis's law) or ``"certainty-equivalence"``.
    disturbance_observers : bool
        Use NDO 1 and NDO 2 in the law (False for C2).
    bias_reference_start_s, bias_reference_end_s : float
        Window over which the healthy mean of phi2_hat is taken for the bias residual
        (docs/model.md §5.2: the last healthy window; the chapter-5 reproduction uses [18, 20) s).
    """

    k1_per_s: float = 50.0
    k2_per_s: float = 150.0
    k3_per_s: float = 250.0
    o1_s: float = 0.005
    o2_s: float = 0.005
    gamma1_per_s: float = 0.1
    l1_per_s: float = 50.0
    l2_per_s: float = 200.0
    upper_bound_offset_m: float = 0.025
    lower_bound_offset_m: float = -0.005
    bound_amplitude_m: float = 0.002
    bound_frequency_hz: float = 0.5
    bound_phase_rad: float = -math.pi
    adaptation_gain: float = 1e-4
    sigma_decay_b0_per_s: float = 1.3
    sigma1: float = 0.2
    sigma1_decay_per_s: float = 0.03
    normalised_estimate: bool = True
    loe_threshold: float = 0.2
    loe_dwell_s: float = 0.05
    loe_arm_s: float = 1.0
    reconfigure_at_s: float = math.inf
    loe_window_s: float = 0.5
    loe_ridge: float = 1e-3
    nu_min: float = 0.2
    bias_reference_start_s: float = 2.0
    bias_reference_end_s: float = 4.0
    decision: str = "rls"
    reconfiguration: str = "adaptive-5.32"
    disturbance_observers: bool = True

    family: ClassVar[str] = "ch5"
    signals: ClassVar[tuple[SignalSpec, ...]] = SIGNALS
    state_names: ClassVar[tuple[str, ...]] = STATE_NAMES
    default_sample_time_s: ClassVar[float] = 1e-4
    kernel = staticmethod(_ch5_kernel)
    _structure: ClassVar[int] = STRUCT_CFC
    _law: ClassVar[int] = LAW_SWITCHED

    def __post_init__(self) -> None:
        for name in ("k1_per_s", "k2_per_s", "k3_per_s", "o1_s", "o2_s", "l1_per_s", "l2_per_s",
                     "bound_frequency_hz", "loe_window_s", "upper_bound_offset_m"):
            check.positive(f"gains.{name}", getattr(self, name))
        for name in ("gamma1_per_s", "bound_amplitude_m", "adaptation_gain", "sigma_decay_b0_per_s",
                     "sigma1", "sigma1_decay_per_s", "loe_threshold", "loe_dwell_s", "loe_arm_s",
                     "loe_ridge", "bias_reference_start_s"):
            check.non_negative(f"gains.{name}", getattr(self, name))
        for name in ("lower_bound_offset_m", "bound_phase_rad"):
            check.real(f"gains.{name}", getattr(self, name))
        if self.lower_bound_offset_m + self.bound_amplitude_m >= self.upper_bound_offset_m - self.bound_amplitude_m:
            raise bad_value("gains.lower_bound_offset_m",
                            f"a float below upper_bound_offset_m - 2 bound_amplitude_m = "
                            f"{self.upper_bound_offset_m - 2 * self.bound_amplitude_m}", self.lower_bound_offset_m)
        check.boolean("gains.disturbance_observers", self.disturbance_observers)
        check.boolean("gains.normalised_estimate", self.normalised_estimate)
        check.non_negative("gains.reconfigure_at_s", self.reconfigure_at_s, finite=False)
        check.real("gains.nu_min", self.nu_min, low=0.0, high=1.0, low_open=True)
        check.choice("gains.decision", self.decision, tuple(DECISIONS))
        check.choice("gains.reconfiguration", self.reconfiguration, tuple(RECONFIGURATIONS))
        if not self.bias_reference_end_s > self.bias_reference_start_s:
            raise bad_value("gains.bias_reference_end_s",
                            f"a float > bias_reference_start_s = {self.bias_reference_start_s}",
                            self.bias_reference_end_s)

    def parameters(self, nominal, sample_time_s):
        p = np.zeros(N_P)
        p[P_BM], p[P_WA], p[P_PA], p[P_PB], p[P_PC], p[P_PS] = (
            nominal.b_over_m, nominal.w_a, nominal.p_a, nominal.p_b, nominal.p_c, nominal.supply_pressure_pa)
        p[P_TS] = sample_time_s
        p[P_K1], p[P_K2], p[P_K3] = self.k1_per_s, self.k2_per_s, self.k3_per_s
        p[P_O1], p[P_O2], p[P_G1] = self.o1_s, self.o2_s, self.gamma1_per_s
        p[P_L1], p[P_L2] = self.l1_per_s, self.l2_per_s
        p[P_YU0], p[P_YL0], p[P_YA] = self.upper_bound_offset_m, self.lower_bound_offset_m, self.bound_amplitude_m
        p[P_YW], p[P_YPH] = 2.0 * math.pi * self.bound_frequency_hz, self.bound_phase_rad
        p[P_STRUCT], p[P_NDO], p[P_LAW] = self._structure, 1.0 if self.disturbance_observers else 0.0, self._law
        p[P_GAMMA], p[P_B0] = self.adaptation_gain, self.sigma_decay_b0_per_s
        p[P_SIG0], p[P_SIGD] = self.sigma1, self.sigma1_decay_per_s
        p[P_NORM] = 1.0 if self.normalised_estimate else 0.0
        p[P_TH] = self.loe_threshold
        p[P_DWELL] = float(max(1, round(self.loe_dwell_s / sample_time_s)))
        p[P_ARM] = self.loe_arm_s
        p[P_RECONF_AT] = self.reconfigure_at_s
        p[P_LAMBDA] = math.exp(-sample_time_s / self.loe_window_s)
        p[P_RIDGE] = self.loe_ridge
        p[P_NUMIN] = self.nu_min
        p[P_BIAS_T0], p[P_BIAS_T1] = self.bias_reference_start_s, self.bias_reference_end_s
        p[P_DECISION] = DECISIONS[self.decision]
        p[P_RECONF] = RECONFIGURATIONS[self.reconfiguration]
        return p

    def initial_state(self, y0, ref0, params):
        s = np.zeros(N_S)
        s[S_THETA] = 1.0
        s[S_NU] = 1.0
        s[S_NUMP] = 1.0
        return s


@dataclass(frozen=True, kw_only=True)
class Ch5Proposed(Ch5Controller):
    """BLF-CFC + two NDOs + RLS LOE estimate, decision and ``nu_hat g3`` reconfiguration."""

    name: ClassVar[str] = "ch5-proposed"


@dataclass(frozen=True, kw_only=True)
class Ch5ProposedAsPrinted(Ch5Controller):
    """BLF-CFC + two NDOs; decision (5.43) on 1/theta_hat, then the reconfigurable law (5.32)-(5.33)."""

    name: ClassVar[str] = "ch5-proposed-as-printed"
    k3_per_s: float = 25.0
    l2_per_s: float = 65.0
    adaptation_gain: float = 0.5
    loe_threshold: float = 0.05
    decision: str = "adaptive-5.43"


@dataclass(frozen=True, kw_only=True)
class Ch5C1(Ch5Controller):
    """C1 (5.45): BLF backstepping with the two NDOs, no command filter, no LOE compensation."""

    name: ClassVar[str] = "ch5-c1"
    _structure: ClassVar[int] = STRUCT_C1
    _law: ClassVar[int] = LAW_NOMINAL


@dataclass(frozen=True, kw_only=True)
class Ch5C2(Ch5Controller):
    """C2: BLF-CFC without the NDOs, always the reconfigurable law (5.32)-(5.33) (thesis §5.4.1)."""

    name: ClassVar[str] = "ch5-c2"
    disturbance_observers: bool = False
    _law: ClassVar[int] = LAW_ALWAYS


#: Measured trials of the printed reconfiguration (module docstring, item 2): RMS error [mm]
#: over [31, 34] s with the switch forced at the LOE onset, thesis gains, keyed by
#: (sample time [s], normalised Gamma); sigma_10 in {0.2, 1e-2, 1e-4, 1e-7} changed < 3 %.
AS_PRINTED_TRIALS = {
    (1e-4, 0.5): 9.49, (1e-4, 1e-3): 9.68, (1e-4, 1e-5): 0.61, (1e-4, 1e-7): 11.39,
    (2e-5, 0.5): 1.63, (2e-5, 1e-3): 1.15, (2e-5, 1e-5): 0.26, (2e-5, 1e-7): 11.47,
}

CH5_CONTROLLERS = (Ch5Proposed, Ch5ProposedAsPrinted, Ch5C1, Ch5C2)

__all__ = ["Ch5Proposed", "Ch5ProposedAsPrinted", "Ch5C1", "Ch5C2", "CH5_CONTROLLERS", "AS_PRINTED_TRIALS"]
