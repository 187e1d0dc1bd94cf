"""The two extended state observers of chapter 6 (6.16)-(6.17), docs/model.md §4.3, §5.5.

ESO 1 estimates the mismatched (mechanical) lumped disturbance φ₁ on the velocity channel,
ESO 2 the matched (flow) disturbance φ₂ on the pressure channel, each by extending the
channel with the disturbance as a state (6.16)::

    dx̂₂/dt = f₂(y₂) + w_a y₃ + φ̂₁ + r₁ε₁(y₂ - x̂₂),      dφ̂₁/dt = r₂ε₁²(y₂ - x̂₂)      (6.17)
    dx̂₃/dt = f₃(y₂, y₃) + w_b(y₃, u)u + φ̂₂ + r₃ε₂(y₃ - x̂₃),   dφ̂₂/dt = r₄ε₂²(y₃ - x̂₃)

with f₂ = -(B/m)x₂, f₃ = -p_c x₃ - p_b x₂ and w_b = p_a √(P_s - x₃ sgn u) (6.1), evaluated
on the *measured* velocity y₂ and pressure y₃ (docs/model.md §4.3). With r₁ = r₃ = 2, r₂ = r₄ = 1
the error polynomials are (s + ε_i)²; the thesis uses ε₁ = 100, ε₂ = 150 s⁻¹ (§6.5.1).
Everything is SI: x̂₂ in m/s, φ̂₁ in m/s², x̂₃ in Pa, φ̂₂ in Pa/s.

A velocity or pressure sensor fault is absorbed into the estimates (docs/model.md §5.5):
φ̂₁ ≈ φ₁ + (B/m) f_s2 + ḟ_s2 - w_a f_s3 and φ̂₂ picks up the pressure-channel image of both.

Discretisation: explicit Euler at the controller sample time T_s (poles ≤ 150 s⁻¹, docs/model.md §8),
using the measurement of the new sample and the command applied over the elapsed
sample::

    state(k) = state(k-1) + T_s · F(state(k-1), y(k), u(k-1))

One step function, :func:`eso_lanes` over a block of runs (one column each), serves the
controller in the loop and, on one column (:func:`eso_update_wb`), an offline replay on
stored measurements and commands (:func:`eso_replay`), with the same bits.

Parameter vector (:func:`eso_parameters`), layout ``E_*``; state vector ``[x̂₂, φ̂₁, x̂₃, φ̂₂]``
(layout ``ES_*``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba as nb
import numpy as np

from ehadata import compilation  # noqa: F401  (interleaves the loops compiled below; see ehadata.compilation)
from ehadata import validation as check
from ehadata.errors import bad_value
from ehadata.params import PlantParameters

# parameter layout
E_BM, E_WA, E_PA, E_PB, E_PC, E_PS, E_L1, E_G1, E_L2, E_G2, E_TS = range(11)
N_ESO_P = 11
# state layout
ES_X2, ES_PHI1, ES_X3, ES_PHI2 = range(4)
N_ESO_S = 4
#: Names of the ESO state, in order, with units.
ESO_STATE = (("velocity_estimate_m_s", "m/s"), ("phi1_estimate_m_s2", "m/s^2"),
             ("pressure_estimate_pa", "Pa"), ("phi2_estimate_pa_s", "Pa/s"))


@dataclass(frozen=True, kw_only=True)
class EsoGains:
    """Gains of the two ESOs (6.17), thesis §6.5.1.

    Attributes
    ----------
    r1, r2, r3, r4 : float
        Positive shape constants r₁…r₄ of (6.17) (thesis: 2, 1, 2, 1).
    bandwidth1_per_s, bandwidth2_per_s : float
        ε₁ and ε₂ of (6.17), s⁻¹ (thesis: 100, 150).
    """

    r1: float = 2.0
    r2: float = 1.0
    r3: float = 2.0
    r4: float = 1.0
    bandwidth1_per_s: float = 100.0
    bandwidth2_per_s: float = 150.0

    def __post_init__(self) -> None:
        for name in ("r1", "r2", "r3", "r4", "bandwidth1_per_s", "bandwidth2_per_s"):
            check.positive(f"eso.{name}", getattr(self, name))


def eso_parameters(gains: EsoGains, nominal: PlantParameters, sample_time_s: float) -> np.ndarray:
    """Pack the nominal model, the gains and T_s into the ESO parameter vector.

    Parameters
    ----------
    gains : EsoGains
    nominal : PlantParameters
        The controller's (nominal, Table 3.2) model.
    sample_time_s : float
        Euler step T_s, s.

    Returns
    -------
    ndarray, shape (N_ESO_P,)
        ``[B/m, w_a, p_a, p_b, p_c, P_s, r₁ε₁, r₂ε₁², r₃ε₂, r₄ε₂², T_s]``.
    """
    e1, e2 = gains.bandwidth1_per_s, gains.bandwidth2_per_s
    return np.array([nominal.b_over_m, nominal.w_a, nominal.p_a, nominal.p_b, nominal.p_c,
                     nominal.supply_pressure_pa, gains.r1 * e1, gains.r2 * e1 * e1,
                     gains.r3 * e2, gains.r4 * e2 * e2, float(sample_time_s)])


def eso_initial_state(y0: np.ndarray) -> np.ndarray:
    """ESO state at t = 0: x̂₂ = y₂(0), x̂₃ = y₃(0), φ̂₁ = φ̂₂ = 0 (docs/model.md §4.3).

    Parameters
    ----------
    y0 : array_like, shape (3,)
        First measurement [m, m/s, Pa].
    """
    y0 = np.asarray(y0, dtype=np.float64)
    return np.array([y0[1], 0.0, y0[2], 0.0])


@nb.njit(cache=True, inline="always", error_model="numpy")
def valve_gain(pa, ps, x3, sign):
    """w_b(x₃, u) = p_a √(P_s - x₃ sgn u) (6.1), guarded at zero head (SI)."""
    arg = ps - x3 if sign >= 0.0 else ps + x3
    return pa * math.sqrt(arg) if arg > 1.0 else pa


@nb.njit(cache=True, inline="always", error_model="numpy")
def eso_lanes(p, po, s, so, y, u_prev, x3_wb, advance):
    """Advance both ESOs of every lane (column) of a block by one sample in place (6.17).

    The only implementation of the ESO step: the in-loop controller calls it on its block,
    :func:`eso_update_wb` on one column. The loop runs over the lanes, so the compiler
    vectorises it.

    Parameters
    ----------
    p : ndarray, shape (P, n)
        The ESO parameters (:func:`eso_parameters`) in rows ``po:po + N_ESO_P``.
    po : int
        First row of the ESO parameters in ``p``.
    s : ndarray, shape (S, n)
        ``[x̂₂ m/s, φ̂₁ m/s², x̂₃ Pa, φ̂₂ Pa/s]`` at sample k-1 in rows ``so:so + 4``;
        overwritten with sample k in the lanes that advance.
    so : int
        First row of the ESO state in ``s``.
    y : ndarray, shape (3, n)
        Measurement at sample k [m, m/s, Pa] (y₁ is not used).
    u_prev : ndarray, shape (n,)
        Command applied over [t_{k-1}, t_k), V.
    x3_wb : ndarray, shape (n,)
        Load pressure at which w_b(x₃, u) of ESO 2 is evaluated, Pa (the literal (6.17):
        the measured y₃; a corrected or nominal pressure avoids feeding a pressure-sensor
        bias into the valve gain).
    advance : ndarray, shape (n,)
        Nonzero in the lanes that take the step (0 at k = 0: no elapsed sample).
    """
    for l in range(y.shape[1]):
        ts = p[po + E_TS, l]
        y2 = y[1, l]
        y3 = y[2, l]
        x2 = s[so + ES_X2, l]
        phi1 = s[so + ES_PHI1, l]
        x3 = s[so + ES_X3, l]
        phi2 = s[so + ES_PHI2, l]
        ex2 = y2 - x2
        ex3 = y3 - x3
        f2 = -p[po + E_BM, l] * y2                                           # f₂ (6.1)
        f3 = -p[po + E_PC, l] * y3 - p[po + E_PB, l] * y2                     # f₃ (6.1)
        wbu = valve_gain(p[po + E_PA, l], p[po + E_PS, l], x3_wb[l], u_prev[l]) * u_prev[l]   # w_b(x₃, u) u
        dx2 = f2 + p[po + E_WA, l] * y3 + phi1 + p[po + E_L1, l] * ex2        # (6.17) row 1
        dphi1 = p[po + E_G1, l] * ex2                                         # (6.17) row 2
        dx3 = f3 + wbu + phi2 + p[po + E_L2, l] * ex3                         # (6.17) row 3
        dphi2 = p[po + E_G2, l] * ex3                                         # (6.17) row 4
        go = advance[l] != 0.0
        s[so + ES_X2, l] = x2 + ts * dx2 if go else x2
        s[so + ES_PHI1, l] = phi1 + ts * dphi1 if go else phi1
        s[so + ES_X3, l] = x3 + ts * dx3 if go else x3
        s[so + ES_PHI2, l] = phi2 + ts * dphi2 if go else phi2


@nb.njit(cache=True, error_model="numpy")
def eso_update(p, s, y, u_prev):
    """Advance both ESOs by one sample in place (6.17), explicit Euler, with w_b(y₃, u).

    Same as :func:`eso_update_wb` with ``x3_wb = y[2]`` (the literal, docs/model.md §4.3).
    """
    eso_update_wb(p, s, y, u_prev, y[2])


@nb.njit(cache=True, error_model="numpy")
def eso_update_wb(p, s, y, u_prev, x3_wb):
    """Advance both ESOs by one sample in place (6.17), explicit Euler: :func:`eso_lanes` on one column.

    Parameters
    ----------
    p : ndarray, shape (N_ESO_P,)
        From :func:`eso_parameters`.
    s : ndarray, shape (4,)
        ``[x̂₂ m/s, φ̂₁ m/s², x̂₃ Pa, φ̂₂ Pa/s]`` at sample k-1; overwritten with sample k.
    y : ndarray, shape (3,)
        Measurement at sample k [m, m/s, Pa] (y₁ is not used).
    u_prev : float
        Command applied over [t_{k-1}, t_k), V.
    x3_wb : float
        Load pressure at which w_b(x₃, u) of ESO 2 is evaluated, Pa.
    """
    col = np.empty((3, 1))
    col[0, 0], col[1, 0], col[2, 0] = y[0], y[1], y[2]
    lane = np.empty((3, 1))
    lane[0, 0], lane[1, 0], lane[2, 0] = u_prev, x3_wb, 1.0
    eso_lanes(np.ascontiguousarray(p).reshape((p.size, 1)), 0, s.reshape((s.size, 1)), 0, col,
              lane[0], lane[1], lane[2])


@nb.njit(cache=True, error_model="numpy")
def eso_step(p, state, y, u_prev):
    """Pure form of :func:`eso_update`: returns the new state, leaves ``state`` untouched.

    Returns
    -------
    ndarray, shape (4,)
        ``[x̂₂, φ̂₁, x̂₃, φ̂₂]`` at sample k (SI).
    """
    out = state.copy()
    eso_update(p, out, y, u_prev)
    return out


@nb.njit(cache=True, error_model="numpy")
def _replay(p, y, u, out):
    s = np.empty(N_ESO_S)
    s[ES_X2] = y[0, 1]
    s[ES_PHI1] = 0.0
    s[ES_X3] = y[0, 2]
    s[ES_PHI2] = 0.0
    for c in range(N_ESO_S):
        out[0, c] = s[c]
    for k in range(1, y.shape[0]):
        eso_update(p, s, y[k], u[k - 1])
        for c in range(N_ESO_S):
            out[k, c] = s[c]


def eso_replay(params: np.ndarray, measurements: np.ndarray, commands: np.ndarray) -> np.ndarray:
    """Run both ESOs offline over one stored run.

    Parameters
    ----------
    params : ndarray, shape (N_ESO_P,)
        From :func:`eso_parameters`; its T_s must be the spacing of the samples.
    measurements : ndarray, shape (T, 3)
        y₁, y₂, y₃ at every controller sample [m, m/s, Pa].
    commands : ndarray, shape (T,)
        Applied (saturated) command at every sample, V; ``commands[k]`` is held over
        [t_k, t_{k+1}).

    Returns
    -------
    ndarray, shape (T, 4)
        ``[x̂₂ m/s, φ̂₁ m/s², x̂₃ Pa, φ̂₂ Pa/s]`` per sample, identical to the in-loop values.
    """
    y = np.ascontiguousarray(measurements, dtype=np.float64)
    u = np.ascontiguousarray(commands, dtype=np.float64)
    if y.ndim != 2 or y.shape[1] != 3 or u.shape != (y.shape[0],):
        raise bad_value("measurements, commands", "arrays of shapes (T, 3) and (T,)",
                        (y.shape, u.shape))
    out = np.empty((y.shape[0], N_ESO_S))
    _replay(np.ascontiguousarray(params, dtype=np.float64), y, u, out)
    return out
