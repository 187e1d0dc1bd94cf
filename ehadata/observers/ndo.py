"""Chapter-5 diagnosers as pure compiled step functions: the two NDOs and the LOE estimators.

Everything here works in the chapter-5 coordinates (5.2): ``x2 = y'`` [m/s] and the
"acceleration-equivalent pressure" ``x3 = w_a P_L`` [m/s^2]. The functions are shared by the
in-loop controllers of :mod:`ehadata.controllers.ch5` and by offline replays on stored
measurements and commands (:func:`replay`), so that a dataset's diagnoser signals can be
recomputed, or recomputed with other gains, without re-simulating.

Symbols (docs/model.md §1.1, §4.2.1):

* ``f2 = -(B/m) x2``; ``phi3 = -p_c x3 - w_a p_b x2``;
  ``g3(x3, u) = w_a p_a sqrt(P_s - P_L sgn u)`` [m s^-3 V^-1];
* NDO 1 (5.17) with RES-11: ``phi1_hat = chi1 + L1 x2``,
  ``chi1' = -L1 chi1 + z2 - L1 (f2 + x3 + L1 x2)``;
* NDO 2 (5.22): ``phi2_hat = chi2 + L2 x3``,
  ``chi2' = -L2 chi2 + z3 - L2 (phi3 + nu_m g3 u + L2 x3)`` where ``nu_m`` is the
  effectiveness the model assumes (1 in the thesis).

The ``z2``, ``z3`` inputs are the controller's compensated tracking errors (the proof's
cross-term cancellation, docs/model.md §4.2.1 step 6); an offline replay that has no controller
states passes 0, which turns both into plain first-order disturbance observers
(``phi_hat' = L (phi - phi_hat)``).

The integration is explicit Euler at the controller sample time, with the command held over
the sample (zero-order hold), exactly as inside the loop.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from ehadata import compilation  # noqa: F401  (interleaves the loops compiled below; see ehadata.compilation)


@nb.njit(cache=True, inline="always")
def g3(w_a, p_a, p_s, p_l, sign):
    """Input gain of (5.2): ``g3 = w_a p_a sqrt(P_s - P_L sgn(u))`` [m s^-3 V^-1], guarded.

    ``sign`` is any number with the sign of u (RES-5: the sign of the law's numerator).
    """
    arg = p_s - p_l if sign >= 0.0 else p_s + p_l
    if arg < 1.0:
        arg = 1.0
    return w_a * p_a * math.sqrt(arg)


@nb.njit(cache=True, inline="always")
def ndo1_step(chi1, x2, x3, z2, b_over_m, l1, ts):
    """One Euler step of NDO 1 (5.17), RES-11; returns the new ``chi1``.

    Parameters
    ----------
    chi1 : float
        Internal state [m/s^2].
    x2, x3 : float
        Velocity [m/s] and scaled pressure ``w_a P_L`` [m/s^2] at the start of the step.
    z2 : float
        Compensated velocity error of the controller (0 offline) [m/s].
    b_over_m, l1, ts : float
        ``B/m`` [1/s], observer gain ``L1`` [1/s], step [s].
    """
    f2 = -b_over_m * x2
    return chi1 + ts * (-l1 * chi1 + z2 - l1 * (f2 + x3 + l1 * x2))


@nb.njit(cache=True, inline="always")
def ndo2_step(chi2, x2, x3, z3, g3u, w_a, p_b, p_c, l2, ts):
    """One Euler step of NDO 2 (5.22); returns the new ``chi2``.

    Parameters
    ----------
    chi2 : float
        Internal state [m/s^3].
    x2, x3 : float
        Velocity [m/s] and scaled pressure [m/s^2] at the start of the step.
    z3 : float
        Compensated pressure error of the controller (0 offline) [m/s^2].
    g3u : float
        Modelled input term ``nu_m g3(x3, u) u`` over the step, with ``u`` the command
        actually applied [m/s^3].
    w_a, p_b, p_c, l2, ts : float
        Nominal model constants (docs/model.md §1.3), observer gain ``L2`` [1/s], step [s].
    """
    phi3 = -p_c * x3 - w_a * p_b * x2
    return chi2 + ts * (-l2 * chi2 + z3 - l2 * (phi3 + g3u + l2 * x3))


@nb.njit(cache=True, inline="always")
def adaptive_loe_step(theta, z3, alpha3, gamma, b0, ts):
    """One Euler step of the adaptive law (5.33) in the normalised form of RES-14.

    ``theta = g3 Phi_hat`` estimates ``1/nu``; ``theta' = Gamma z3 alpha3 - b0 theta``.
    The thesis's LOE estimate (5.43) is ``nu_hat = 1/theta``. Returns the new ``theta``.
    (For the un-normalised thesis variable, pass ``Phi_hat`` and the same law applies.)
    """
    return theta + ts * (gamma * z3 * alpha3 - b0 * theta)


# Layout of the recursive least-squares LOE estimator state (5 floats).
RLS_R11, RLS_R12, RLS_R22, RLS_B1, RLS_B2 = range(5)
RLS_SIZE = 5
#: Normalisation of the regressor g3 u [m/s^3] (about g3(0) x 0.1 V) and of the constant column.
RLS_SCALE = 1e5


@nb.njit(cache=True, inline="always")
def _rls_solve(stats, dx3, phi3_mean, g3u, forgetting, ridge):
    # dx3: the sample-averaged rate of x3 [m/s^3]
    a = g3u / RLS_SCALE
    d = (dx3 - phi3_mean) / RLS_SCALE
    lam = forgetting
    stats[RLS_R11] = lam * stats[RLS_R11] + a * a
    stats[RLS_R12] = lam * stats[RLS_R12] + a
    stats[RLS_R22] = lam * stats[RLS_R22] + 1.0
    stats[RLS_B1] = lam * stats[RLS_B1] + a * d
    stats[RLS_B2] = lam * stats[RLS_B2] + d
    # ridge towards (nu, c) = (1, 0): minimise |A x - d|^2 + ridge |x - (1, 0)|^2
    r11 = stats[RLS_R11] + ridge
    r12 = stats[RLS_R12]
    r22 = stats[RLS_R22] + ridge
    b1 = stats[RLS_B1] + ridge
    b2 = stats[RLS_B2]
    det = r11 * r22 - r12 * r12
    if det <= 0.0:
        return 1.0
    return (r22 * b1 - r12 * b2) / det


@nb.njit(cache=True, inline="always")
def rls_loe_update(stats, x3_prev, x3, phi3_prev, phi3, g3u_prev, ts, forgetting, ridge):
    """One update of the recursive least-squares LOE estimator [DEF-21, online form].

    Over the last sample, the pressure channel of (5.2) integrates to
    ``(x3(k) - x3(k-1))/T_s - (phi3(k-1) + phi3(k))/2 = nu g3 u(k-1) + c`` where ``c``
    collects the slowly varying matched disturbance and bias (phi_2 of (5.2)). The pair
    ``(nu, c)`` is fitted by exponentially forgotten least squares on the regressor
    ``[g3 u, 1]``; unlike (5.33) it does not depend on the control law, so it is the same
    before and after reconfiguration. This is the windowed regression of docs/model.md §5.3.3 with
    an exponential window (time constant ``T_s / (1 - forgetting)``) and the leakage
    regressor folded into ``c``.

    Parameters
    ----------
    stats : ndarray (5,)
        Running sums ``R11, R12, R22, b1, b2``; updated in place.
    x3_prev, x3 : float
        Scaled pressure [m/s^2] at the start and the end of the sample.
    phi3_prev, phi3 : float
        ``phi3`` [m/s^3] at both ends.
    g3u_prev : float
        ``g3(x3, u) u`` of the command applied over the sample [m/s^3].
    ts : float
        Sample time [s].
    forgetting : float
        Forgetting factor per sample, in (0, 1).
    ridge : float
        Regularisation pulling the estimate to ``nu = 1, c = 0`` when there is no
        excitation (relative to the normalised sums).

    Returns
    -------
    nu_hat : float
        The LOE estimate (1 = healthy).
    """
    return _rls_solve(stats, (x3 - x3_prev) / ts, 0.5 * (phi3_prev + phi3), g3u_prev, forgetting, ridge)


@nb.njit(cache=True)
def _replay(velocity, pressure, command, pv, out):
    b_over_m, w_a, p_a, p_b, p_c, p_s, l1, l2, ts, forgetting, ridge = (
        pv[0], pv[1], pv[2], pv[3], pv[4], pv[5], pv[6], pv[7], pv[8], pv[9], pv[10])
    n = velocity.shape[0]
    stats = np.zeros(RLS_SIZE)
    x2 = velocity[0]
    x3 = w_a * pressure[0]
    chi1 = -l1 * x2
    chi2 = -l2 * x3
    nu = 1.0
    for k in range(n):
        x2 = velocity[k]
        x3 = w_a * pressure[k]
        if k > 0:
            x2p = velocity[k - 1]
            x3p = w_a * pressure[k - 1]
            u = command[k - 1]
            g3u = g3(w_a, p_a, p_s, pressure[k - 1], u) * u
            chi1 = ndo1_step(chi1, x2p, x3p, 0.0, b_over_m, l1, ts)
            chi2 = ndo2_step(chi2, x2p, x3p, 0.0, g3u, w_a, p_b, p_c, l2, ts)
            phi3p = -p_c * x3p - w_a * p_b * x2p
            phi3 = -p_c * x3 - w_a * p_b * x2
            nu = rls_loe_update(stats, x3p, x3, phi3p, phi3, g3u, ts, forgetting, ridge)
        out[k, 0] = chi1 + l1 * x2
        out[k, 1] = chi2 + l2 * x3
        out[k, 2] = nu


def replay(velocity_m_s, load_pressure_pa, valve_voltage_v, *, nominal, sample_time_s,
           l1_per_s=50.0, l2_per_s=65.0, forgetting_time_s=0.5, ridge=1e-3):
    """Run NDO 1, NDO 2 and the RLS LOE estimator offline on recorded signals.

    Parameters
    ----------
    velocity_m_s, load_pressure_pa, valve_voltage_v : array (T,)
        Measured velocity and load pressure and the applied command, one value per
        controller sample (the command at index k is held over [t_k, t_k+1)).
    nominal : PlantParameters
        The nominal model.
    sample_time_s : float
        The recording interval, equal to the controller sample time.
    l1_per_s, l2_per_s : float
        NDO gains ``L1``, ``L2`` (thesis: 50, 65).
    forgetting_time_s, ridge : float
        Window time constant and regularisation of :func:`rls_loe_update`.

    Returns
    -------
    ndarray (T, 3)
        Columns ``phi1_hat`` [m/s^2], ``phi2_hat`` [m/s^3] (with ``z2 = z3 = 0``) and
        ``nu_hat`` [1].
    """
    v = np.ascontiguousarray(velocity_m_s, dtype=np.float64)
    p = np.ascontiguousarray(load_pressure_pa, dtype=np.float64)
    u = np.ascontiguousarray(valve_voltage_v, dtype=np.float64)
    if not (v.ndim == p.ndim == u.ndim == 1 and v.shape == p.shape == u.shape):
        raise ValueError(f"velocity, pressure and command must be 1-D of equal length; got shapes "
                         f"{v.shape}, {p.shape}, {u.shape}")
    lam = math.exp(-sample_time_s / forgetting_time_s)
    pv = np.array([nominal.b_over_m, nominal.w_a, nominal.p_a, nominal.p_b, nominal.p_c,
                   nominal.supply_pressure_pa, l1_per_s, l2_per_s, sample_time_s, lam, ridge])
    out = np.empty((v.size, 3))
    _replay(v, p, u, pv, out)
    return out


__all__ = ["g3", "ndo1_step", "ndo2_step", "adaptive_loe_step", "rls_loe_update",
           "replay", "RLS_SIZE"]
