"""Linear model and gain sets of the chapter-6 NUIO bank, in scaled coordinates.

One nonlinear unknown-input observer (NUIO) per sensor i estimates the augmented state
ξ_i = [x₁, x₂, x₃, f_si] of (6.3), f_si being the additive fault of sensor i (6.2). The bank
runs in the scaled coordinates of docs/model.md §5.4.5 [RES-22]: x₁ in mm, x₂ in mm/s, x₃ in bar and
f_si in the unit of its sensor. In these units the thesis's printed gains are meaningful and
well conditioned; in SI they are not.

Linear part and output map (docs/model.md §5.4.1, §5.4.5)::

    ξ̇ = A_g ξ + e₃ w_b'(x₃, u) u + E χ,     y = S ξ,     S = [I₃ | d_i]      (6.3), [RES-21]
    A_g = blkdiag(A₃, d_s),  A₃ = [[0, 1, 0], [0, -B/m, w_a'], [0, -p_b', -p_c]]

Observer (6.5)::

    ψ̇ = H (A_g ξ̂ + e₃ w_b'(ξ̂₃, u) u) + K (y - S ξ̂),    ξ̂ = ψ + R y,    H = I₄ - R S

Two gain sets are shipped (docs/model.md §5.4.7): ``"printed"`` (the thesis's H and K of §6.5.1 with
the R that makes them consistent) and ``"decoupled"`` (maximal decoupling, designed with the
convex LMI of :mod:`ehadata.observers.nuio_design`). Neither needs cvxpy at run time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from types import MappingProxyType
from typing import Iterable, Mapping

import numpy as np

from ehadata import validation as check
from ehadata.errors import ConfigError, bad_value
from ehadata.params import PlantParameters

#: Sensor names; sensor i of the thesis is ``SENSORS[i - 1]``.
SENSORS = ("position", "velocity", "pressure")

#: Names of the unknown inputs χ of (6.3) and the state each one drives (0-based row of ξ).
UNKNOWN_INPUT_ROWS = MappingProxyType({"phi1": 1, "phi2": 2, "theta": 3})

#: Decouplable input sets, names in canonical order. θ_si (the fault's own driving input)
#: is always decoupled: without it f̂_si cannot follow an arbitrary fault.
DECOUPLING_SETS = (("theta",), ("phi1", "theta"), ("phi2", "theta"), ("phi1", "phi2", "theta"))

#: Largest set satisfying rank(S_i E) = rank(E) for each sensor (docs/model.md §5.4.3, §5.4.7).
MAXIMAL_DECOUPLING = MappingProxyType({
    "position": ("phi1", "phi2", "theta"),
    "velocity": ("phi2", "theta"),
    "pressure": ("phi1", "theta"),
})

#: Scale factors SI -> scaled coordinates of (x₁, x₂, x₃): mm/m, (mm/s)/(m/s), bar/Pa.
STATE_SCALE = (1e3, 1e3, 1e-5)

#: Fault evolution rate d_si of (6.2) used by the thesis for every sensor, in s⁻¹.
FAULT_RATE_PER_S = -1.0

#: Tolerance of the invariants H = I - R S (6.5) and H E = 0 (6.8), scaled by 1 + max|R|.
GAIN_IDENTITY_TOL = 1e-9


def _frozen(array: np.ndarray) -> np.ndarray:
    """Return a read-only float or complex copy of ``array``."""
    array = np.asarray(array)
    out = np.array(array, dtype=np.result_type(array.dtype, float), copy=True)
    out.setflags(write=False)
    return out


def sensor_index(sensor: str) -> int:
    """Return the thesis index i ∈ {1, 2, 3} of a sensor name."""
    check.choice("sensor", sensor, SENSORS)
    return SENSORS.index(sensor) + 1


def output_matrix(sensor: str) -> np.ndarray:
    """Output map S_i = [I₃ | d_i] of (6.3), shape (3, 4) [RES-21]."""
    i = sensor_index(sensor)
    return np.hstack([np.eye(3), np.eye(3)[:, [i - 1]]])


def decoupling_names(decoupled: str | Iterable[str]) -> tuple[str, ...]:
    """Canonical name tuple of a decoupled input set.

    Parameters
    ----------
    decoupled : str or iterable of str
        Input names among ``phi1``, ``phi2``, ``theta``, as an iterable or as one
        comma-separated string (``"phi2,theta"``). Order and repetition do not matter.

    Returns
    -------
    tuple of str
        One of :data:`DECOUPLING_SETS`.
    """
    try:
        items = decoupled.split(",") if isinstance(decoupled, str) else list(decoupled)
    except TypeError:
        items = [decoupled]
    names = {str(item).strip() for item in items}
    canonical = tuple(name for name in UNKNOWN_INPUT_ROWS if name in names)
    if canonical not in DECOUPLING_SETS or len(canonical) != len(names):
        raise bad_value("decoupled", "a subset of {phi1, phi2, theta} that contains theta",
                        decoupled)
    return canonical


def decoupling_matrix(names: Iterable[str]) -> np.ndarray:
    """Unknown-input distribution E of (6.3) for a decoupled set, shape (4, k).

    Column j is the unit vector of the state driven by input ``names[j]``: φ₁ -> x₂,
    φ₂ -> x₃, θ -> f_s (docs/model.md §5.4.1).
    """
    canonical = decoupling_names(tuple(names))
    return np.eye(4)[:, [UNKNOWN_INPUT_ROWS[name] for name in canonical]]


#: E matrices of every decouplable set, keyed by canonical name tuple.
E_SETS: Mapping[tuple[str, ...], np.ndarray] = MappingProxyType(
    {names: _frozen(decoupling_matrix(names)) for names in DECOUPLING_SETS})


def decoupling_projectors(S: np.ndarray, E: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """R₁ and R₂ of (6.10)–(6.11).

    ``R₁ = E[(SE)ᵀSE]⁻¹(SE)ᵀ`` and ``R₂ = I₃ - SE[(SE)ᵀSE]⁻¹(SE)ᵀ``; every R = R₁ + Y R₂
    satisfies (I - R S) E = 0 (6.8). Requires rank(S E) = rank(E) = k (docs/model.md §5.4.3).

    Returns
    -------
    R1 : ndarray, shape (4, 3)
    R2 : ndarray, shape (3, 3)
    """
    SE = S @ E
    pinv = np.linalg.solve(SE.T @ SE, SE.T)          # [(SE)ᵀSE]⁻¹(SE)ᵀ
    return E @ pinv, np.eye(S.shape[0]) - SE @ pinv   # (6.11)


@dataclass(frozen=True, kw_only=True)
class ScaledModel:
    """Linear part, output map and nonlinearity bound of NUIO_i in scaled units.

    Attributes
    ----------
    sensor : str
        Sensor the augmented state is built for.
    A_g : ndarray, shape (4, 4)
        blkdiag(A₃, d_s), the linear part of g_i in (6.3), in s⁻¹ with x₂ -> x₃ entries in
        bar s⁻¹ (mm/s)⁻¹ and x₃ -> x₂ entries in mm s⁻² bar⁻¹.
    S : ndarray, shape (3, 4)
        [I₃ | d_i] [RES-21].
    E_sets : mapping of tuple of str to ndarray, shape (4, k)
        E of every decouplable input set (:data:`E_SETS`).
    sigma_n : float
        σ_n = p_a u_max / (2√(P_s - P_max)), s⁻¹: the bound |∂(w_b u)/∂x₃| over
        |u| ≤ u_max, |x₃| ≤ P_max (docs/model.md §5.4.6). Dimensionless ratio of rates, hence the
        same in SI and in scaled units.
    input_gain_per_sqrt_pa : float
        1e-5 p_a, bar s⁻¹ V⁻¹ Pa⁻¹ᐟ²: w_b'(x₃, u) = input_gain_per_sqrt_pa ·
        √(P_s - 1e5 x₃ sgn u).
    supply_pressure_pa : float
        P_s, Pa.
    """

    sensor: str
    A_g: np.ndarray
    S: np.ndarray
    E_sets: Mapping[tuple[str, ...], np.ndarray]
    sigma_n: float
    input_gain_per_sqrt_pa: float
    supply_pressure_pa: float

    def input_term(self, x3_bar: np.ndarray | float, u_v: np.ndarray | float) -> np.ndarray:
        """Valve term w_b'(x₃, u)·u of row 3 of g, bar/s (3.6), docs/model.md §5.4.5.

        ``w_b' = 1e-5 p_a √max(P_s - 1e5 x₃ sgn u, 0)``; arrays broadcast.
        """
        x3_bar, u_v = np.asarray(x3_bar, float), np.asarray(u_v, float)
        head_pa = np.maximum(self.supply_pressure_pa - 1e5 * x3_bar * np.sign(u_v), 0.0)
        return self.input_gain_per_sqrt_pa * np.sqrt(head_pa) * u_v


def scaled_model(plant: PlantParameters | None = None, *, sensor: str, u_max_v: float = 1.0,
                 p_max_pa: float = 10e6,
                 fault_rate_per_s: float = FAULT_RATE_PER_S) -> ScaledModel:
    """Build the scaled-coordinate linear model of NUIO_i (docs/model.md §5.4.5, §5.4.6).

    Parameters
    ----------
    plant : PlantParameters, optional
        T3.2 defaults if omitted. Only the attributes ``bulk_modulus_pa``, ``valve_gain``,
        ``damping_n_s_m``, ``mass_kg``, ``area_m2``, ``supply_pressure_pa``,
        ``control_volume_m3`` and ``leakage_coefficient`` are read, so any object having
        them will do.
    sensor : {"position", "velocity", "pressure"}
        Sensor i of the augmented state (6.3).
    u_max_v : float
        Bound on |u| used for σ_n, V (> 0).
    p_max_pa : float
        Bound on |P_L| used for σ_n, Pa, in [0, P_s).
    fault_rate_per_s : float
        d_si of (6.2), s⁻¹; the thesis uses -1.

    Returns
    -------
    ScaledModel
    """
    plant = PlantParameters() if plant is None else plant
    S = output_matrix(sensor)
    check.positive("u_max_v", u_max_v)
    p_s = float(plant.supply_pressure_pa)
    check.real("p_max_pa", p_max_pa, low=0.0, high=p_s, high_open=True,
               allowed=f"a float in [0, {p_s:g}) Pa (below the supply pressure)")
    check.real("fault_rate_per_s", fault_rate_per_s)
    hydraulic = 4.0 * plant.bulk_modulus_pa / plant.control_volume_m3     # 4β_e/V_c
    p_a = hydraulic * plant.valve_gain                                     # (3.6)
    a3_si = np.array([
        [0.0, 1.0, 0.0],
        [0.0, -plant.damping_n_s_m / plant.mass_kg, plant.area_m2 / plant.mass_kg],  # f₂, w_a
        [0.0, -hydraulic * plant.area_m2, -hydraulic * plant.leakage_coefficient],  # -p_b, -p_c
    ])
    scale = np.diag(STATE_SCALE)
    A_g = np.zeros((4, 4))
    A_g[:3, :3] = scale @ a3_si @ np.linalg.inv(scale)     # A₃ in mm, mm/s, bar
    A_g[3, 3] = fault_rate_per_s                           # ḟ_s = d_s f_s + θ_s (6.2)
    return ScaledModel(
        sensor=sensor,
        A_g=_frozen(A_g),
        S=_frozen(S),
        E_sets=E_SETS,
        sigma_n=p_a * u_max_v / (2.0 * math.sqrt(p_s - p_max_pa)),   # docs/model.md §5.4.6
        input_gain_per_sqrt_pa=STATE_SCALE[2] * p_a,
        supply_pressure_pa=p_s,
    )


@dataclass(frozen=True, kw_only=True)
class NuioGains:
    """Gains of one NUIO of the bank, scaled coordinates (6.5).

    Invariants checked at construction: H = I₄ - R S_i (6.5), without which the error
    dynamics (6.9) do not hold, and H E = 0 (6.8) for the declared decoupled set.

    Attributes
    ----------
    sensor : str
        Sensor whose fault the observer estimates.
    H : ndarray, shape (4, 4)
        I₄ - R S_i.
    K : ndarray, shape (4, 3)
        Output-injection gain, s⁻¹ (entries mix scaled units).
    R : ndarray, shape (4, 3)
        Direct feed-through of y, R = R₁ + Y R₂ (6.10).
    E_names : tuple of str
        Decoupled unknown inputs (one of :data:`DECOUPLING_SETS`).
    design : str
        Origin: ``"printed"``, ``"decoupled"``, ``"lmi-form-A"``, ``"lmi-form-B"`` or
        ``"dead-reckoning"``.
    decay_rate : float
        Decay rate a ≥ 0, s⁻¹, the gains are verified for: every eigenvalue of
        H(A_g + γe₃e₃ᵀ) - K S, γ ∈ [-σ_n, 0], has real part ≤ -a.
    eigenvalues : ndarray of complex, shape (4,)
        Eigenvalues of H A_g - K S (γ = 0, i.e. u = 0), sorted by real part.
    solver : str or None
        LMI solver that produced the gains; None for closed-form or transcribed gains.
    solver_status : str
        Solver status, or how the gains were obtained otherwise.
    """

    sensor: str
    H: np.ndarray
    K: np.ndarray
    R: np.ndarray
    E_names: tuple[str, ...]
    design: str
    decay_rate: float
    eigenvalues: np.ndarray
    solver: str | None = None
    solver_status: str = "not solved"

    def __post_init__(self) -> None:
        S = output_matrix(self.sensor)
        if decoupling_names(self.E_names) != tuple(self.E_names):
            raise bad_value("E_names", f"one of {DECOUPLING_SETS}", self.E_names)
        for name, shape in (("H", (4, 4)), ("K", (4, 3)), ("R", (4, 3))):
            value = np.asarray(getattr(self, name), dtype=float)
            if value.shape != shape or not np.all(np.isfinite(value)):
                raise bad_value(name, f"a finite array of shape {shape}", value.shape)
            object.__setattr__(self, name, _frozen(value))
        eigenvalues = np.asarray(self.eigenvalues, dtype=complex)
        if eigenvalues.shape != (4,):
            raise bad_value("eigenvalues", "an array of shape (4,)", eigenvalues.shape)
        object.__setattr__(self, "eigenvalues", _frozen(np.sort_complex(eigenvalues)))
        check.non_negative("decay_rate", self.decay_rate)
        tol = GAIN_IDENTITY_TOL * (1.0 + np.abs(self.R).max())
        consistency = np.abs(self.H - (np.eye(4) - self.R @ S)).max()
        if consistency > tol:
            raise ConfigError(f"H must equal I - R S (6.5) within {tol:.1e}; "
                              f"got max|H - (I - R S)| = {consistency:.3g}")
        decoupling = np.abs(self.H @ E_SETS[self.E_names]).max()
        if decoupling > tol:
            raise ConfigError(f"H E must vanish (6.8) for E_names {self.E_names} within "
                              f"{tol:.1e}; got max|H E| = {decoupling:.3g}")

    def error_matrix(self, model: ScaledModel, gamma: float = 0.0) -> np.ndarray:
        """Error-dynamics matrix H(A_g + γ e₃e₃ᵀ) - K S of (6.9), shape (4, 4).

        γ ∈ [-σ_n, 0] is the mean-value slope of the valve term in x₃ (docs/model.md §5.4.6).
        """
        A = np.array(model.A_g)
        A[2, 2] += gamma
        return self.H @ A - self.K @ model.S


# Thesis §6.5.1, transcribed exactly (scaled units).
_PRINTED_H = {
    "position": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [-1, 0, 0, 0]],
    "velocity": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, -1, 0, 0]],
    "pressure": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, -1, 0]],
}
_PRINTED_K = {
    "position": [[0, -0.005, 0], [0, 300, 0], [0, 0, 260], [1.99, -0.005, 0]],
    "velocity": [[300, 0, 0], [0, 0, -0.005], [0, 0, 260], [777, 1.99, -0.005]],
    "pressure": [[300, -0.005, 0], [0, 300, 0], [0, 0.015, 0], [777, 0.015, 1.99]],
}
#: Slowest printed pole: the fault-estimate pole -1.99 s⁻¹, and the invariant zero at 0 of
#: the position NUIO (docs/model.md §5.4.4).
_PRINTED_DECAY = {"position": 0.0, "velocity": 1.99, "pressure": 1.99}

# Design B (docs/model.md §5.4.7): R = R₁ + Y R₂ and K from LMI form B at a = 20 s⁻¹, produced by
# ``ehadata design-nuio --sensor velocity|pressure --decay-rate 20`` (cvxpy 1.9.3, Clarabel,
# status "optimal"), rounded to 10 significant digits. Only the first column of R is
# designed (R₂ = e₁e₁ᵀ for both); the others are those of R₁.
_DECOUPLED_K = {
    "velocity": [
        [20.0910598, 1.357629784, 0.3845499974],
        [1.258724985, 7.103355926, 27.1998336],
        [0.01525576491, 0.09234490771, 0.3120418208],
        [0.06179827203, 27.22589988, -7.26403756],
    ],
    "pressure": [
        [20.00083583, 0.04358574591, -0.0156861756],
        [0.1014105837, 20.3013736, -0.5787300998],
        [-0.05356723113, -5.734111162, -0.8876432201],
        [0.03855007502, 0.3069833469, 21.05097221],
    ],
}
_DECOUPLED_R = {
    "velocity": [
        [0.1649065979, 0, 0],
        [19.97421152, 0, 0],
        [0.223717443, 0, 1],
        [-19.95162244, 1, 0],
    ],
    "pressure": [
        [0.9184096328, 0, 0],
        [19.33703347, 1, 0],
        [-5.752942674, 0, 0],
        [6.106605696, 0, 1],
    ],
}
_DECOUPLED_DECAY = 20.0


def _gains(sensor: str, H: np.ndarray, K: np.ndarray, R: np.ndarray, E_names: tuple[str, ...],
           design: str, decay_rate: float, solver: str | None, status: str) -> NuioGains:
    model = scaled_model(sensor=sensor)
    eigenvalues = np.linalg.eigvals(np.asarray(H) @ model.A_g - np.asarray(K) @ model.S)
    return NuioGains(sensor=sensor, H=H, K=K, R=R, E_names=E_names, design=design,
                     decay_rate=decay_rate, eigenvalues=eigenvalues, solver=solver,
                     solver_status=status)


def default_gains(design: str = "printed") -> dict[str, NuioGains]:
    """Shipped gain sets of the NUIO bank (docs/model.md §5.4.7), keyed by sensor name.

    Parameters
    ----------
    design : {"printed", "decoupled"}
        ``"printed"`` (Design A): E_i = e₄ (θ_si only), R_i = R₁ = e₄d_iᵀ (Y = 0), H_i and
        K_i as printed in §6.5.1; eigenvalues {-1.99, 0, -830 ± 1667j},
        {-1.99, -300, -680 ± 1621j}, {-1.99, -300, -700 ± 1695j} (docs/model.md §5.4.5). The
        thesis's printed R_i is *not* used: it contradicts H_i = I - R_i S_i.
        ``"decoupled"`` (Design B): the maximal decoupling sets E₁ = {φ₁, φ₂, θ₁} with
        K = 0 (dead reckoning, a = 0), E₂ = {φ₂, θ₂} and E₃ = {φ₁, θ₃} from LMI form B at
        a = 20 s⁻¹.

    Returns
    -------
    dict of str to NuioGains
    """
    check.choice("design", design, ("printed", "decoupled"))
    if design == "printed":
        gains = {}
        for sensor in SENSORS:
            S = output_matrix(sensor)
            R1, _ = decoupling_projectors(S, E_SETS[("theta",)])     # e₄ d_iᵀ
            gains[sensor] = _gains(sensor, np.array(_PRINTED_H[sensor], float),
                                   np.array(_PRINTED_K[sensor], float), R1, ("theta",),
                                   "printed", _PRINTED_DECAY[sensor], None,
                                   "transcribed from thesis §6.5.1")
        return gains
    names = MAXIMAL_DECOUPLING["position"]
    S = output_matrix("position")
    R1, _ = decoupling_projectors(S, E_SETS[names])
    gains = {"position": _gains("position", np.eye(4) - R1 @ S, np.zeros((4, 3)), R1, names,
                                "dead-reckoning", 0.0, None, "closed form (K = 0)")}
    for sensor in ("velocity", "pressure"):
        R = np.array(_DECOUPLED_R[sensor], float)
        gains[sensor] = _gains(sensor, np.eye(4) - R @ output_matrix(sensor),
                               np.array(_DECOUPLED_K[sensor], float), R,
                               MAXIMAL_DECOUPLING[sensor], "decoupled", _DECOUPLED_DECAY,
                               "CLARABEL", "optimal")
    return gains
