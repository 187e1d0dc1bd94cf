"""The bank of three nonlinear unknown-input observers of chapter 6 (6.3)-(6.15), compiled.

NUIO_i (i = 1 position, 2 velocity, 3 pressure) estimates ξ_i = [x₁, x₂, x₃, f_si] of the
augmented system (6.3) under the assumption that only sensor i is faulty::

    ψ̇_i = H_i g(ξ̂_i, u) + K_i (y - S_i ξ̂_i),   ξ̂_i = ψ_i + R_i y,   H_i = I₄ - R_i S_i   (6.5)
    g(ξ, u) = A_g ξ + e₃ w_b'(ξ₃, u) u,   S_i = [I₃ | d_i]                          (6.3), [RES-21]

It runs in the scaled coordinates of docs/model.md §5.4.5 [RES-22] (mm, mm/s, bar; f_si in the unit
of its sensor) with the gain sets of :mod:`ehadata.observers.nuio_gains`: ``"printed"``
(Design A, the thesis's H and K with R = R₁) or ``"decoupled"`` (Design B, maximal
decoupling). Inputs and outputs of the public functions are SI; the conversion layer is
here.

Because ξ̂ = ψ + R y, the observer is rewritten once per sample with y held::

    ψ̇ = F ψ + B y + h₃ w_b'(ψ₃ + (R y)₃, u) u,    F = H A_g - K S,
    B = H A_g R + K (I₃ - S R),   h₃ = H e₃

and integrated by RK4 with ``substeps`` steps per controller sample (poles up to
≈ 1.9e3 s⁻¹, docs/model.md §8), with the measurement of the new sample and the command applied over
the elapsed sample held (the same convention as :mod:`ehadata.observers.eso`)::

    ψ(k) = RK4(ψ(k-1); y(k), u(k-1)),     ξ̂(k) = ψ(k) + R y(k)

Decision (docs/model.md §5.4.9, [DEF-22], [RES-23]): alarm_i rises when |f̂_si| > μ_i has held for the
dwell and falls when |f̂_si| < ``release_fraction`` μ_i has held for the dwell.

Isolation [DEF-23]: r_i = ‖W_y (y - S_i ξ̂_i)‖ with W_y = diag(1/μ) is NUIO_i's innovation.
The isolated class is 0 with no alarm; i (1, 2, 3) if exactly one alarmed NUIO has
r_i < ρ_i and every other alarmed NUIO j has r_j ≥ ρ_j; otherwise
:data:`ISOLATED_UNISOLABLE` (4, "multiple or unisolable").

Optional input compensation (docs/model.md §5.4.8 (iii)): with ``compensate_position_inputs``,
NUIO1 is fed y₂ - f̂_s2 and y₃ - f̂_s3 while the velocity and pressure alarms are on, so
that its dead-reckoned position does not integrate a velocity-sensor fault; with
``compensate_velocity_inputs`` NUIO2 is fed y₃ - f̂_s3 while the pressure alarm is on. The
bank is evaluated NUIO3 -> NUIO2 -> NUIO1 so that the chain is acyclic within a sample.

Cost: the RK4 linearises the valve term about the step's initial x̂₃ (one square root per
observer and step, see :func:`_observer_lanes`).

The bank step has one implementation, :func:`nuio_bank_lanes`, over a block of runs (one
column each, loops over the runs innermost): the in-loop controller calls it on its block,
the offline replay (:func:`nuio_bank_replay`) through :func:`nuio_bank_update` (in place) /
:func:`nuio_bank_step` (pure), which run it on one column, so both give the same bits.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numba as nb
import numpy as np

from ehadata import compilation  # noqa: F401  (interleaves the loops compiled below; see ehadata.compilation)
from ehadata import validation as check
from ehadata.errors import bad_value
from ehadata.observers.nuio_gains import SENSORS, STATE_SCALE, NuioGains, default_gains, scaled_model
from ehadata.params import PlantParameters

# parameter layout of the bank ----------------------------------------------------------------
NP_TS, NP_NSUB, NP_WBG, NP_PS, NP_DWELL, NP_RELEASE, NP_COMP = range(7)
NP_MU = 7          # 3 thresholds, scaled units (mm, mm/s, bar)
NP_RHO = 10        # 3 isolation thresholds (dimensionless)
NP_INVMU = 13      # 1/μ (3), for the innovation weights W_y
NP_OBS = 16        # first observer block
OBS_F, OBS_B, OBS_H3, OBS_R = 0, 16, 28, 32   # offsets inside one block: F (4x4), B (4x3), h3 (4), R (4x3)
OBS_WIDTH = 44
N_NUIO_P = NP_OBS + 3 * OBS_WIDTH

# state layout: psi (3 x 4), alarm (3), dwell counter (3) -------------------------------------
NS_PSI, NS_ALARM, NS_COUNT = 0, 12, 15
N_NUIO_S = 18

# output layout (SI) --------------------------------------------------------------------------
NO_FHAT = 0        # f̂_s1 [m], f̂_s2 [m/s], f̂_s3 [Pa]
NO_RES = 3         # r_1, r_2, r_3 [1]
NO_ALARM = 6       # alarm_1..3 (0/1)
NO_ISO = 9         # isolated class
NO_X1 = 10         # x̂₁ of NUIO1 [m]
NO_X2 = 11         # x̂₂ of NUIO2 [m/s]
NO_X3 = 12         # x̂₃ of NUIO3 [Pa]
N_NUIO_OUT = 13
#: Names and units of the output vector, in order.
NUIO_OUTPUTS = (
    ("fault_estimate_position_m", "m"), ("fault_estimate_velocity_m_s", "m/s"),
    ("fault_estimate_pressure_pa", "Pa"), ("residual_position", "1"), ("residual_velocity", "1"),
    ("residual_pressure", "1"), ("alarm_position", "1"), ("alarm_velocity", "1"),
    ("alarm_pressure", "1"), ("isolated_class", "1"), ("nuio1_position_estimate_m", "m"),
    ("nuio2_velocity_estimate_m_s", "m/s"), ("nuio3_pressure_estimate_pa", "Pa"),
)

#: Isolated-class codes: 0 none, 1-3 the sensor of :data:`SENSORS` (1-based), 4 multiple/unisolable.
ISOLATED_NONE, ISOLATED_UNISOLABLE = 0, 4

#: Thesis thresholds μ_i (§6.5.1), SI: 4 mm, 30 mm/s, 1.5 bar.
THESIS_THRESHOLDS_SI = (4e-3, 30e-3, 1.5e5)

#: Gain sets: Design A, Design B, and "mixed" (B for NUIO1 and NUIO3, A for NUIO2): the
#: per-sensor choice with the smallest healthy |f̂_si| under the ``ch6`` friction (docs/model.md §5.4.8).
NUIO_DESIGNS = ("printed", "decoupled", "mixed")

_SCALE = np.array(STATE_SCALE)          # SI -> scaled, per sensor channel


@dataclass(frozen=True, kw_only=True)
class NuioBank:
    """Configuration of the NUIO bank (gains, decision and isolation), docs/model.md §5.4.7-§5.4.9.

    Attributes
    ----------
    design : {"printed", "decoupled", "mixed"}
        Gain set of :func:`ehadata.observers.nuio_gains.default_gains` (Design A or B), or
        "mixed": Design B for NUIO1 (dead reckoning on y₂, decoupled from φ₁, φ₂) and NUIO3
        (decoupled from φ₁), Design A for NUIO2 (its Design-B gains pass φ₁ at up to 100 mm/s).
    gains : dict of str to NuioGains, optional
        Explicit gains per sensor (e.g. from :func:`~ehadata.observers.nuio_design.design_nuio`),
        overriding ``design`` for the sensors given.
    thresholds_si : tuple of 3 float
        μ₁ [m], μ₂ [m/s], μ₃ [Pa] on |f̂_si| (thesis: 4 mm, 30 mm/s, 1.5 bar).
    dwell_s : float
        Persistence before an alarm rises or falls [DEF-22], s.
    release_fraction : float
        Alarm falls below ``release_fraction`` μ_i (50 % hysteresis [DEF-22]), in [0, 1].
    isolation_thresholds : tuple of 3 float
        ρ_i on the normalised innovations r_i [DEF-23] (dimensionless).
    substeps : int
        RK4 steps per controller sample.
    compensate_position_inputs : bool
        Feed NUIO1 with fault-compensated velocity and pressure while their alarms are on
        (docs/model.md §5.4.8 (iii)).
    compensate_velocity_inputs : bool
        Feed NUIO2 with the fault-compensated pressure y₃ - f̂_s3 while the pressure alarm is on
        (evaluated after NUIO3, before NUIO1, so that the chain NUIO3 -> NUIO2 -> NUIO1 is acyclic).
    """

    design: str = "printed"
    gains: dict = field(default_factory=dict)
    thresholds_si: tuple[float, float, float] = THESIS_THRESHOLDS_SI
    dwell_s: float = 0.02
    release_fraction: float = 0.5
    isolation_thresholds: tuple[float, float, float] = (1.0, 1.0, 1.0)
    substeps: int = 1
    compensate_position_inputs: bool = False
    compensate_velocity_inputs: bool = False

    def __post_init__(self) -> None:
        check.choice("nuio_design", self.design, tuple(NUIO_DESIGNS))
        for key, g in dict(self.gains).items():
            if key not in SENSORS or not isinstance(g, NuioGains) or g.sensor != key:
                raise bad_value(f"nuio gains[{key!r}]", "NuioGains of that sensor", g)
        for name in ("thresholds_si", "isolation_thresholds"):
            v = getattr(self, name)
            if len(v) != 3:
                raise bad_value(name, "3 finite floats > 0", v)
            for i, x in enumerate(v):
                check.positive(f"{name}[{i}]", x)
        check.non_negative("nuio_dwell_s", self.dwell_s)
        check.real("nuio_release_fraction", self.release_fraction, low=0.0, high=1.0)
        check.integer("nuio_substeps", self.substeps, low=1, high=100)

    def resolved_gains(self) -> dict[str, NuioGains]:
        """Gains per sensor: ``gains`` where given, else the ``design`` set."""
        if self.design == "mixed":
            out = dict(default_gains("printed"))
            decoupled = default_gains("decoupled")
            out["position"], out["pressure"] = decoupled["position"], decoupled["pressure"]
        else:
            out = dict(default_gains(self.design))
        out.update(self.gains)
        return out

    def parameters(self, nominal: PlantParameters, sample_time_s: float) -> np.ndarray:
        """Pack the bank into its parameter vector (layout ``NP_*``, ``OBS_*``).

        Parameters
        ----------
        nominal : PlantParameters
            The observer's model (Table 3.2 nominal values).
        sample_time_s : float
            Controller sample time T_s, s.

        Returns
        -------
        ndarray, shape (N_NUIO_P,)
        """
        p = np.zeros(N_NUIO_P)
        gains = self.resolved_gains()
        p[NP_TS] = sample_time_s
        p[NP_NSUB] = self.substeps
        p[NP_DWELL] = max(1, round(self.dwell_s / sample_time_s))
        p[NP_RELEASE] = self.release_fraction
        p[NP_COMP] = (1.0 if self.compensate_position_inputs else 0.0) + \
            (2.0 if self.compensate_velocity_inputs else 0.0)
        p[NP_MU:NP_MU + 3] = np.array(self.thresholds_si) * _SCALE
        p[NP_RHO:NP_RHO + 3] = self.isolation_thresholds
        p[NP_INVMU:NP_INVMU + 3] = 1.0 / p[NP_MU:NP_MU + 3]
        for i, sensor in enumerate(SENSORS):
            model = scaled_model(nominal, sensor=sensor)
            g = gains[sensor]
            if i == 0:
                p[NP_WBG] = model.input_gain_per_sqrt_pa
                p[NP_PS] = model.supply_pressure_pa
            S = model.S
            F = g.H @ model.A_g - g.K @ S
            B = g.H @ model.A_g @ g.R + g.K @ (np.eye(3) - S @ g.R)
            o = NP_OBS + i * OBS_WIDTH
            p[o + OBS_F:o + OBS_F + 16] = F.ravel()
            p[o + OBS_B:o + OBS_B + 12] = B.ravel()
            p[o + OBS_H3:o + OBS_H3 + 4] = g.H[:, 2]
            p[o + OBS_R:o + OBS_R + 12] = g.R.ravel()
        return p


def nuio_bank_initial_state(params: np.ndarray, y0: np.ndarray) -> np.ndarray:
    """Bank state at t = 0, assuming healthy sensors: ξ̂_i(0) = [y(0); 0] (docs/model.md §5.4.2).

    Parameters
    ----------
    params : ndarray, shape (N_NUIO_P,)
    y0 : array_like, shape (3,)
        First measurement [m, m/s, Pa].

    Returns
    -------
    ndarray, shape (N_NUIO_S,)
        ψ_i = ξ̂_i(0) - R_i y(0) (scaled), alarms and counters 0.
    """
    ys = np.asarray(y0, dtype=np.float64) * _SCALE
    s = np.zeros(N_NUIO_S)
    for i in range(3):
        o = NP_OBS + i * OBS_WIDTH
        R = params[o + OBS_R:o + OBS_R + 12].reshape(4, 3)
        s[4 * i:4 * i + 4] = np.concatenate([ys, [0.0]]) - R @ ys
    return s


# workspace rows of nuio_bank_lanes (scaled units): y, the compensated inputs, and per NUIO_i
# (i = 0, 1, 2) its f̂, innovation norm and own state estimate ξ̂_i,i; u, the advance flag and
# the RK4 step; copies of the bank's scalar parameters (layout NP_*), of its state (layout NS_*)
# and of the parameter block (OBS_*) of the NUIO being advanced; the outputs (layout NO_*).
# The loops that compute read and write the workspace only (see _observer_lanes).
NW_Y, NW_Y2V, NW_Y1C, NW_Y2C, NW_F, NW_R, NW_X = 0, 3, 4, 5, 6, 9, 12
NW_U, NW_GO, NW_H, NW_HH, NW_W6 = 15, 16, 17, 18, 19
NW_P = 20
NW_S = NW_P + NP_OBS
NW_OBS = NW_S + N_NUIO_S
NW_OUT = NW_OBS + OBS_WIDTH
#: Rows of the workspace :func:`nuio_bank_lanes` needs.
N_NUIO_W = NW_OUT + N_NUIO_OUT
#: Columns of the workspace the in-loop controller gives :func:`nuio_bank_lanes`: the
#: simulator's block of runs (:data:`ehadata.simulation.BLOCK`).
NUIO_LANES = 32


@nb.njit(cache=True, inline="always", error_model="numpy")
def _affine4(d, fm, z0, z1, z2, z3):
    """``d + F z`` for a 4-vector, ``F`` row-major in the 16-tuple ``fm`` (tuples, not arrays,
    so that inlining adds no reference counting to the loop over runs)."""
    return (d[0] + fm[0] * z0 + fm[1] * z1 + fm[2] * z2 + fm[3] * z3,
            d[1] + fm[4] * z0 + fm[5] * z1 + fm[6] * z2 + fm[7] * z3,
            d[2] + fm[8] * z0 + fm[9] * z1 + fm[10] * z2 + fm[11] * z3,
            d[3] + fm[12] * z0 + fm[13] * z1 + fm[14] * z2 + fm[15] * z3)


@nb.njit(cache=True, inline="always", error_model="numpy")
def _observer_lanes(p, o, c, m, n_sub, i, w, in0, in1, in2):
    """Advance NUIO_i (parameter block at row ``o`` of ``p``, ψ_i in workspace rows
    ``NW_S + 4i``) of lanes ``c:c + m`` by RK4 with y (scaled, workspace rows ``in0``,
    ``in1``, ``in2``) and u held over ``n_sub`` substeps, then write f̂ (scaled), the
    innovation norm r_i and ξ̂_i,i to the workspace rows NW_F, NW_R, NW_X + i.

    Within one RK4 step the valve term w_b'(ξ̂₃, u) u is replaced by its first-order Taylor
    expansion about the step's initial ξ̂₃ (one square root per step instead of four). Over
    a step ξ̂₃ moves by ≲ 1e-3 of the head P_s ∓ ξ̂₃, so the neglected second-order term is
    ≲ 1e-7 of w_b' u, below RK4's own truncation error at T_s = 1e-4 s. The step sums the
    two middle slopes first, ``k1 + 2 (k2 + k3) + k4`` (see :mod:`ehadata.rk4`).

    The loops run over the lanes innermost (substeps outside). The parameter block is first
    copied to the workspace (row by row), so that the RK4 and output loops read and write
    the workspace only: its rows are a constant number of columns apart, the compiler sees
    that they do not overlap and vectorises those loops without run-time alias checks.
    """
    for r in range(OBS_WIDTH):
        for l in range(m):
            w[NW_OBS + r, l] = p[o + r, c + l]
    j = NW_S + NS_PSI + 4 * i
    rb = NW_OBS + OBS_R
    b = NW_OBS + OBS_B
    f = NW_OBS + OBS_F
    g = NW_OBS + OBS_H3
    for k in range(n_sub):
        for l in range(m):
            y0, y1, y2, u = w[in0, l], w[in1, l], w[in2, l], w[NW_U, l]
            q0, q1, q2, q3 = w[j, l], w[j + 1, l], w[j + 2, l], w[j + 3, l]
            c0 = w[b, l] * y0 + w[b + 1, l] * y1 + w[b + 2, l] * y2
            c1 = w[b + 3, l] * y0 + w[b + 4, l] * y1 + w[b + 5, l] * y2
            c2 = w[b + 6, l] * y0 + w[b + 7, l] * y1 + w[b + 8, l] * y2
            c3 = w[b + 9, l] * y0 + w[b + 10, l] * y1 + w[b + 11, l] * y2
            ry3 = w[rb + 6, l] * y0 + w[rb + 7, l] * y1 + w[rb + 8, l] * y2
            wbg = w[NW_P + NP_WBG, l]
            ps = w[NW_P + NP_PS, l]
            f00, f01, f02, f03 = w[f, l], w[f + 1, l], w[f + 2, l], w[f + 3, l]
            f10, f11, f12, f13 = w[f + 4, l], w[f + 5, l], w[f + 6, l], w[f + 7, l]
            f20, f21, f22, f23 = w[f + 8, l], w[f + 9, l], w[f + 10, l], w[f + 11, l]
            f30, f31, f32, f33 = w[f + 12, l], w[f + 13, l], w[f + 14, l], w[f + 15, l]
            g0, g1, g2, g3 = w[g, l], w[g + 1, l], w[g + 2, l], w[g + 3, l]
            h, hh, w6 = w[NW_H, l], w[NW_HH, l], w[NW_W6, l]
            sgn = 1e5 if u >= 0.0 else -1e5
            # w_b'(ξ̂₃, u) u ≈ nl0 + jac (ψ₃ - q2) over this step (ξ̂₃ = ψ₃ + (R y)₃, R y held)
            arg = ps - sgn * (q2 + ry3)
            live = arg > 1.0
            sq = math.sqrt(arg if live else 1.0)
            nl0 = wbg * sq * u if live else 0.0                    # [bar/s]
            jac = -0.5 * sgn * nl0 / arg if live else 0.0          # d(nl)/dξ̂₃ [1/s]
            # linear in ψ over the step: ψ̇ = F' ψ + c',  F' = F + h₃ jac e₃ᵀ
            k02, k12, k22, k32 = f02 + g0 * jac, f12 + g1 * jac, f22 + g2 * jac, f32 + g3 * jac
            dn = nl0 - jac * q2
            d0, d1, d2, d3 = c0 + g0 * dn, c1 + g1 * dn, c2 + g2 * dn, c3 + g3 * dn
            d = (d0, d1, d2, d3)
            fm = (f00, f01, k02, f03, f10, f11, k12, f13, f20, f21, k22, f23, f30, f31, k32, f33)
            a0, a1, a2, a3 = _affine4(d, fm, q0, q1, q2, q3)
            b0, b1, b2, b3 = _affine4(d, fm, q0 + hh * a0, q1 + hh * a1, q2 + hh * a2, q3 + hh * a3)
            e0, e1, e2, e3 = _affine4(d, fm, q0 + hh * b0, q1 + hh * b1, q2 + hh * b2, q3 + hh * b3)
            m0, m1, m2, m3 = _affine4(d, fm, q0 + h * e0, q1 + h * e1, q2 + h * e2, q3 + h * e3)
            go = w[NW_GO, l] != 0.0 and k < w[NW_P + NP_NSUB, l]
            w[j, l] = q0 + w6 * (a0 + 2.0 * (b0 + e0) + m0) if go else q0
            w[j + 1, l] = q1 + w6 * (a1 + 2.0 * (b1 + e1) + m1) if go else q1
            w[j + 2, l] = q2 + w6 * (a2 + 2.0 * (b2 + e2) + m2) if go else q2
            w[j + 3, l] = q3 + w6 * (a3 + 2.0 * (b3 + e3) + m3) if go else q3
    for l in range(m):
        y0, y1, y2 = w[in0, l], w[in1, l], w[in2, l]
        q0, q1, q2, q3 = w[j, l], w[j + 1, l], w[j + 2, l], w[j + 3, l]
        # ξ̂ = ψ + R y (6.5)
        x0 = q0 + w[rb, l] * y0 + w[rb + 1, l] * y1 + w[rb + 2, l] * y2
        x1 = q1 + w[rb + 3, l] * y0 + w[rb + 4, l] * y1 + w[rb + 5, l] * y2
        x2 = q2 + w[rb + 6, l] * y0 + w[rb + 7, l] * y1 + w[rb + 8, l] * y2
        x3 = q3 + w[rb + 9, l] * y0 + w[rb + 10, l] * y1 + w[rb + 11, l] * y2
        # innovation y - S_i ξ̂ weighted by W_y = diag(1/μ) [DEF-23]
        v0 = (y0 - x0 - (x3 if i == 0 else 0.0)) * w[NW_P + NP_INVMU, l]
        v1 = (y1 - x1 - (x3 if i == 1 else 0.0)) * w[NW_P + NP_INVMU + 1, l]
        v2 = (y2 - x2 - (x3 if i == 2 else 0.0)) * w[NW_P + NP_INVMU + 2, l]
        w[NW_F + i, l] = x3
        w[NW_R + i, l] = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
        w[NW_X + i, l] = x0 if i == 0 else (x1 if i == 1 else x2)


@nb.njit(cache=True, inline="always", error_model="numpy")
def _alarm(alarm, count, magnitude, mu, release, dwell):
    """Persistence and hysteresis of one alarm [DEF-22]: the new (alarm, dwell counter)."""
    cond = magnitude > mu if alarm == 0.0 else magnitude < release * mu
    count = count + 1.0 if cond else 0.0
    flip = count >= dwell
    return (1.0 - alarm if flip else alarm), (0.0 if flip else count)


@nb.njit(cache=True, inline="always", error_model="numpy")
def _bank_lanes(p, po, s, so, y, u_prev, advance, out, oo, w, c, m):
    """:func:`nuio_bank_lanes` on the lanes ``c:c + m`` (workspace columns ``0:m``)."""
    # copy in, one row per loop
    for l in range(m):
        w[NW_Y, l] = y[0, c + l] * 1e3
    for l in range(m):
        w[NW_Y + 1, l] = y[1, c + l] * 1e3
    for l in range(m):
        w[NW_Y + 2, l] = y[2, c + l] * 1e-5
    for l in range(m):
        w[NW_U, l] = u_prev[c + l]
    for l in range(m):
        w[NW_GO, l] = advance[c + l]
    for r in range(NP_OBS):
        for l in range(m):
            w[NW_P + r, l] = p[po + r, c + l]
    for r in range(N_NUIO_S):
        for l in range(m):
            w[NW_S + r, l] = s[so + r, c + l]
    n_sub = 0
    for l in range(m):
        n_sub = max(n_sub, int(w[NW_P + NP_NSUB, l]))
        h = w[NW_P + NP_TS, l] / w[NW_P + NP_NSUB, l]
        w[NW_H, l] = h
        w[NW_HH, l] = 0.5 * h
        w[NW_W6, l] = h / 6.0
    # NUIO 3, then 2, then 1: with input compensation a later NUIO uses the earlier estimates;
    # NP_COMP bit 0: NUIO1 inputs, bit 1: NUIO2 input (docs/model.md §5.4.8 (iii))
    _observer_lanes(p, po + NP_OBS + 2 * OBS_WIDTH, c, m, n_sub, 2, w, NW_Y, NW_Y + 1, NW_Y + 2)
    for l in range(m):
        comp = int(w[NW_P + NP_COMP, l])
        y2 = w[NW_Y + 2, l]
        w[NW_Y2V, l] = y2 - w[NW_F + 2, l] if ((comp & 2) != 0 and w[NW_S + NS_ALARM + 2, l] != 0.0) else y2
    _observer_lanes(p, po + NP_OBS + OBS_WIDTH, c, m, n_sub, 1, w, NW_Y, NW_Y + 1, NW_Y2V)
    for l in range(m):
        comp1 = (int(w[NW_P + NP_COMP, l]) & 1) != 0
        y1, y2 = w[NW_Y + 1, l], w[NW_Y + 2, l]
        w[NW_Y1C, l] = y1 - w[NW_F + 1, l] if (comp1 and w[NW_S + NS_ALARM + 1, l] != 0.0) else y1
        w[NW_Y2C, l] = y2 - w[NW_F + 2, l] if (comp1 and w[NW_S + NS_ALARM + 2, l] != 0.0) else y2
    _observer_lanes(p, po + NP_OBS, c, m, n_sub, 0, w, NW_Y, NW_Y1C, NW_Y2C)
    q = NW_P
    t = NW_S
    o = NW_OUT
    for l in range(m):
        f1, f2, f3 = w[NW_F, l], w[NW_F + 1, l], w[NW_F + 2, l]
        r1, r2, r3 = w[NW_R, l], w[NW_R + 1, l], w[NW_R + 2, l]
        w[o + NO_X1, l] = w[NW_X, l] * 1e-3
        w[o + NO_X2, l] = w[NW_X + 1, l] * 1e-3
        w[o + NO_X3, l] = w[NW_X + 2, l] * 1e5
        w[o + NO_FHAT, l] = f1 * 1e-3
        w[o + NO_FHAT + 1, l] = f2 * 1e-3
        w[o + NO_FHAT + 2, l] = f3 * 1e5
        w[o + NO_RES, l] = r1
        w[o + NO_RES + 1, l] = r2
        w[o + NO_RES + 2, l] = r3
        # detection with persistence and hysteresis [DEF-22], on |f̂_si| [RES-23]
        dwell = w[q + NP_DWELL, l]
        release = w[q + NP_RELEASE, l]
        a1, c1 = _alarm(w[t + NS_ALARM, l], w[t + NS_COUNT, l], abs(f1), w[q + NP_MU, l], release, dwell)
        a2, c2 = _alarm(w[t + NS_ALARM + 1, l], w[t + NS_COUNT + 1, l], abs(f2), w[q + NP_MU + 1, l],
                        release, dwell)
        a3, c3 = _alarm(w[t + NS_ALARM + 2, l], w[t + NS_COUNT + 2, l], abs(f3), w[q + NP_MU + 2, l],
                        release, dwell)
        w[t + NS_ALARM, l], w[t + NS_ALARM + 1, l], w[t + NS_ALARM + 2, l] = a1, a2, a3
        w[t + NS_COUNT, l], w[t + NS_COUNT + 1, l], w[t + NS_COUNT + 2, l] = c1, c2, c3
        w[o + NO_ALARM, l] = a1
        w[o + NO_ALARM + 1, l] = a2
        w[o + NO_ALARM + 2, l] = a3
        # isolation by innovation consistency [DEF-23]: exactly one alarmed NUIO consistent
        ok1 = a1 != 0.0 and r1 < w[q + NP_RHO, l]
        ok2 = a2 != 0.0 and r2 < w[q + NP_RHO + 1, l]
        ok3 = a3 != 0.0 and r3 < w[q + NP_RHO + 2, l]
        n_ok = (1 if ok1 else 0) + (1 if ok2 else 0) + (1 if ok3 else 0)
        single = 1.0 if ok1 else (2.0 if ok2 else 3.0)
        alarmed = a1 != 0.0 or a2 != 0.0 or a3 != 0.0
        w[o + NO_ISO, l] = (single if n_ok == 1 else float(ISOLATED_UNISOLABLE)) if alarmed \
            else float(ISOLATED_NONE)
    # copy out, one row per loop
    for r in range(N_NUIO_S):
        for l in range(m):
            s[so + r, c + l] = w[NW_S + r, l]
    for r in range(N_NUIO_OUT):
        for l in range(m):
            out[oo + r, c + l] = w[NW_OUT + r, l]


@nb.njit(cache=True, inline="always", error_model="numpy")
def nuio_bank_lanes(p, po, s, so, y, u_prev, advance, out, oo, w):
    """One sample of the bank of every lane (column) of a block, in place: propagate,
    estimate, decide, isolate.

    The only implementation of the bank step: the in-loop controller calls it on its block,
    :func:`nuio_bank_update` on one column. Every loop runs over the lanes innermost, in
    chunks of as many lanes as the workspace has columns. Give it a workspace of a
    compile-time constant width (:data:`NUIO_LANES`, allocated in the calling function) so
    that the compiler knows the distance between its rows and vectorises the RK4 loops.

    Parameters
    ----------
    p : ndarray, shape (P, n)
        The bank parameters (:meth:`NuioBank.parameters`) in rows ``po:po + N_NUIO_P``.
    po : int
        First row of the bank parameters in ``p``.
    s : ndarray, shape (S, n)
        Bank state at sample k-1 in rows ``so:so + N_NUIO_S`` (from
        :func:`nuio_bank_initial_state` at k = 0); overwritten with sample k.
    so : int
        First row of the bank state in ``s``.
    y : ndarray, shape (3, n)
        Measurement at sample k [m, m/s, Pa].
    u_prev : ndarray, shape (n,)
        Command applied over [t_{k-1}, t_k), V.
    advance : ndarray, shape (n,)
        Nonzero in the lanes with an elapsed sample; 0 at k = 0, where only the outputs and
        the decision are computed.
    out : ndarray, shape (L, n)
        Rows ``oo:oo + N_NUIO_OUT`` are written with the outputs at sample k (layout ``NO_*``,
        SI; see :data:`NUIO_OUTPUTS`).
    oo : int
        First output row in ``out``.
    w : ndarray, shape (N_NUIO_W, m), m >= 1
        Workspace, overwritten; it must not overlap the other arrays.
    """
    # unsigned lane indices, so that the compiler sees that they are not negative (no
    # wraparound test on the indices c + l) and vectorises the copies to and from the workspace
    nl = np.uint64(y.shape[1])
    width = np.uint64(w.shape[1])
    for c in range(np.uint64(0), nl, width):
        _bank_lanes(p, po, s, so, y, u_prev, advance, out, oo, w, c, min(width, nl - c))


@nb.njit(cache=True, error_model="numpy")
def nuio_bank_update(p, s, y, u_prev, out, advance=True):
    """One sample of the bank, in place: :func:`nuio_bank_lanes` on one column.

    Parameters
    ----------
    p : ndarray, shape (N_NUIO_P,)
        From :meth:`NuioBank.parameters`.
    s : ndarray, shape (N_NUIO_S,)
        Bank state at sample k-1 (from :func:`nuio_bank_initial_state` at k = 0);
        overwritten with sample k.
    y : ndarray, shape (3,)
        Measurement at sample k [m, m/s, Pa].
    u_prev : float
        Command applied over [t_{k-1}, t_k), V.
    out : ndarray, shape (N_NUIO_OUT,) or longer
        Its first N_NUIO_OUT entries are written with the outputs at sample k (layout
        ``NO_*``, SI; see :data:`NUIO_OUTPUTS`).
    advance : bool
        False at k = 0 (no elapsed sample): only the outputs and the decision are computed.
    """
    col = np.empty((5, 1))
    col[0, 0], col[1, 0], col[2, 0] = y[0], y[1], y[2]
    col[3, 0] = u_prev
    col[4, 0] = 1.0 if advance else 0.0
    nuio_bank_lanes(np.ascontiguousarray(p).reshape((p.size, 1)), 0, s.reshape((s.size, 1)), 0,
                    col[0:3], col[3], col[4], out.reshape((out.size, 1)), 0, np.empty((N_NUIO_W, 1)))


@nb.njit(cache=True, error_model="numpy")
def nuio_bank_step(p, state, y, u_prev):
    """Pure form of :func:`nuio_bank_update` (k ≥ 1).

    Returns
    -------
    new_state : ndarray, shape (N_NUIO_S,)
    outputs : ndarray, shape (N_NUIO_OUT,)
        Layout ``NO_*`` (SI), see :data:`NUIO_OUTPUTS`.
    """
    s = state.copy()
    out = np.empty(N_NUIO_OUT)
    nuio_bank_update(p, s, y, u_prev, out, True)
    return s, out


@nb.njit(cache=True, error_model="numpy")
def _replay(p, s, y, u, out):
    nuio_bank_update(p, s, y[0], 0.0, out[0], False)
    for k in range(1, y.shape[0]):
        nuio_bank_update(p, s, y[k], u[k - 1], out[k], True)


def nuio_bank_replay(params: np.ndarray, measurements: np.ndarray, commands: np.ndarray) -> np.ndarray:
    """Run the bank offline over one stored run (same arithmetic as in the loop).

    Parameters
    ----------
    params : ndarray, shape (N_NUIO_P,)
        From :meth:`NuioBank.parameters`; its T_s must be the spacing of the samples.
    measurements : ndarray, shape (T, 3)
        y at every controller sample [m, m/s, Pa].
    commands : ndarray, shape (T,)
        Applied (saturated) command per sample, V, held over [t_k, t_{k+1}).

    Returns
    -------
    ndarray, shape (T, N_NUIO_OUT)
        Outputs per sample, layout ``NO_*`` (see :data:`NUIO_OUTPUTS`).
    """
    y = np.ascontiguousarray(measurements, dtype=np.float64)
    u = np.ascontiguousarray(commands, dtype=np.float64)
    if y.ndim != 2 or y.shape[1] != 3 or u.shape != (y.shape[0],):
        raise bad_value("measurements, commands", "arrays of shapes (T, 3) and (T,)",
                        (y.shape, u.shape))
    p = np.ascontiguousarray(params, dtype=np.float64)
    s = nuio_bank_initial_state(p, y[0])
    out = np.empty((y.shape[0], N_NUIO_OUT))
    _replay(p, s, y, u, out)
    return out
