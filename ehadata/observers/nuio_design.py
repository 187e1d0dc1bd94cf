"""LMI design and verification of NUIO gains (docs/model.md §5.4.3–§5.4.6, thesis (6.8)–(6.14)).

The thesis's condition (6.12) is infeasible for every sensor (:func:`thesis_lmi_is_feasible`,
docs/model.md §5.4.6): S_i has a null vector n_i, and n_iᵀΠn_i = -σ(‖HᵀPn_i‖² + ‖n_i‖²) < 0. The
design here uses the convex reformulation of docs/model.md §5.4.6 instead. Split
g = A_g ξ + e₃ w_b(x₃, u) u; by the mean-value theorem the error dynamics (6.9) are

    ξ̃̇ = (H(A_g + γ(t) e₃e₃ᵀ) - K S) ξ̃,     γ(t) ∈ [-σ_n, 0].

With V = ξ̃ᵀPξ̃ (6.13), W = P K, Z = P Y and M = P H = P(I - R₁S) - Z R₂ S (affine):

* form B (polytopic): He(M(A_g + γ_v e₃e₃ᵀ) - W S) + 2aP ≺ 0 for γ_v ∈ {-σ_n, 0};
* form A (Lipschitz): [[He(M A_g - W S) + 2aP + σ_n e₃e₃ᵀ, M e₃], [(M e₃)ᵀ, -σ_n⁻¹]] ≺ 0,

each with P ≻ I and the gain bounds [[tI, W], [Wᵀ, tI]] ⪰ 0, [[tI, Z], [Zᵀ, tI]] ⪰ 0,
minimising t. Form A departs from docs/model.md §5.4.6, which bounds the valve term by σ_n‖ξ̃‖
(blocks σ_n I and M): the term is e₃γx̃₃, so |Δg| ≤ σ_n|x̃₃| holds and that version
only adds conservatism (it is infeasible for NUIO2 with {φ₂, θ₂} at a = 20 s⁻¹, where the
valve term is decoupled altogether). When H e₃ = 0 for every Y (φ₂ decoupled) both forms
reduce to the single Lyapunov inequality at γ = 0.

cvxpy is imported only when an LMI is solved (``pip install 'ehadata[lmi]'``).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Iterable

import numpy as np

from ehadata import validation as check
from ehadata.errors import ConfigError, EhadataError, bad_value
from ehadata.observers.nuio_gains import (
    DECOUPLING_SETS,
    E_SETS,
    GAIN_IDENTITY_TOL,
    MAXIMAL_DECOUPLING,
    NuioGains,
    ScaledModel,
    decoupling_names,
    decoupling_projectors,
    scaled_model,
    sensor_index,
)
from ehadata.params import PlantParameters

#: Points of the γ grid over [-σ_n, 0] used by :func:`verify_gains` (both vertices included).
GAMMA_GRID_POINTS = 9

#: Margin ε of the strict LMIs, X ≺ -ε I (docs/model.md §5.4.6).
LMI_MARGIN = 1e-6

#: Relative tolerance on the decay rate: verified if max Re λ ≤ -a (1 - DECAY_RTOL) + round-off.
DECAY_RTOL = 1e-3

#: Solvers tried in turn when none is named.
DEFAULT_SOLVERS = ("CLARABEL", "SCS")

_E3 = np.eye(4)[:, 2]


def _with_slope(A: np.ndarray, gamma: float) -> np.ndarray:
    """A + γ e₃e₃ᵀ: the linear part plus the mean-value slope of the valve term."""
    out = np.array(A, dtype=float)
    out[2, 2] += gamma
    return out


@dataclass(frozen=True, kw_only=True)
class NuioVerification:
    """A posteriori check of NUIO gains against the scaled model.

    Attributes
    ----------
    decay_rate : float
        Required decay rate a, s⁻¹.
    consistency_error : float
        max|H - (I - R S)| (6.5).
    decoupling_error : float
        max|H E| (6.8).
    tolerance : float
        Tolerance applied to both errors.
    gamma : ndarray, shape (n,)
        Grid over [-σ_n, 0], s⁻¹.
    max_real_part, min_real_part : ndarray, shape (n,)
        Extreme real parts of the eigenvalues of H(A_g + γe₃e₃ᵀ) - K S at each γ, s⁻¹.
    """

    decay_rate: float
    consistency_error: float
    decoupling_error: float
    tolerance: float
    gamma: np.ndarray
    max_real_part: np.ndarray
    min_real_part: np.ndarray

    @property
    def decay_margin(self) -> float:
        """Allowed excess of max Re λ over -a (DECAY_RTOL of a, plus round-off)."""
        round_off = 1e-9 * max(1.0, float(np.abs(self.min_real_part).max()))
        return DECAY_RTOL * self.decay_rate + round_off

    @property
    def passed(self) -> bool:
        """True if H = I - RS, H E = 0 and max Re λ ≤ -a over the whole γ grid."""
        return bool(self.consistency_error <= self.tolerance
                    and self.decoupling_error <= self.tolerance
                    and self.max_real_part.max() <= -self.decay_rate + self.decay_margin)


def verify_gains(gains: NuioGains, model: ScaledModel,
                 decay_rate: float | None = None) -> NuioVerification:
    """Verify NUIO gains: consistency (6.5), decoupling (6.8) and decay over γ ∈ [-σ_n, 0].

    Parameters
    ----------
    gains : NuioGains
    model : ScaledModel
        Model of the same sensor.
    decay_rate : float, optional
        Required decay rate, s⁻¹; ``gains.decay_rate`` if omitted.
    """
    if model.sensor != gains.sensor:
        raise bad_value("model.sensor", f"the sensor of the gains ({gains.sensor!r})", model.sensor)
    gamma = np.linspace(-model.sigma_n, 0.0, GAMMA_GRID_POINTS)
    real_parts = np.array([np.linalg.eigvals(gains.error_matrix(model, g)).real for g in gamma])
    return NuioVerification(
        decay_rate=gains.decay_rate if decay_rate is None else float(decay_rate),
        consistency_error=float(np.abs(gains.H - (np.eye(4) - gains.R @ model.S)).max()),
        decoupling_error=float(np.abs(gains.H @ model.E_sets[gains.E_names]).max()),
        tolerance=GAIN_IDENTITY_TOL * (1.0 + float(np.abs(gains.R).max())),
        gamma=gamma,
        max_real_part=real_parts.max(axis=1),
        min_real_part=real_parts.min(axis=1),
    )


def invariant_zeros(model: ScaledModel, E: np.ndarray,
                    gamma: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Invariant zeros of (A_g + γe₃e₃ᵀ, E, S) and their state directions (docs/model.md §5.4.4).

    With rank(S E) = rank(E), the zeros are the modes of the NUIO error dynamics that no
    choice of K and Y moves: the unobservable eigenvalues of
    ((I - R₁S)A, [S; R₂SA]), since H A - K S = (I - R₁S)A - [Y K][R₂SA; S]. Each direction v
    satisfies S v = 0 and (A - zI)v ∈ range(E).

    Parameters
    ----------
    model : ScaledModel
    E : ndarray, shape (4, k)
        Decoupled-input distribution with rank(S E) = k.
    gamma : float
        Slope γ ∈ [-σ_n, 0] of the valve term, s⁻¹.

    Returns
    -------
    zeros : ndarray of complex, shape (q,)
        Distinct zeros.
    directions : ndarray, shape (q, 4)
        State directions, scaled so that the largest entry is +1.
    """
    A = _with_slope(model.A_g, gamma)
    S = model.S
    R1, R2 = decoupling_projectors(S, E)
    A1 = (np.eye(4) - R1 @ S) @ A
    C = np.vstack([S, R2 @ S @ A])
    scale = max(1.0, np.linalg.norm(A1, 2), np.linalg.norm(C, 2))
    zeros: list[complex] = []
    directions: list[np.ndarray] = []
    for lam in np.linalg.eigvals(A1):
        if any(abs(lam - z) <= 1e-6 * scale for z in zeros):
            continue
        _, sv, vh = np.linalg.svd(np.vstack([A1 - lam * np.eye(4), C]))   # PBH test
        if sv[-1] <= 1e-9 * scale:
            v = vh[-1].conj()
            v = v / v[np.flatnonzero(np.abs(v) >= (1 - 1e-9) * np.abs(v).max())[0]]
            zeros.append(complex(lam))
            directions.append(np.real_if_close(v) + 0.0)            # no negative zeros
    return np.array(zeros, dtype=complex), np.array(directions).reshape(len(zeros), 4)


def output_null_vector(sensor: str) -> np.ndarray:
    """Null vector n_i = [d_i; -1] of S_i = [I₃ | d_i], S_i n_i = 0 (docs/model.md §5.4.6)."""
    return np.append(np.eye(3)[sensor_index(sensor) - 1], -1.0)


def thesis_pi(P: np.ndarray, K: np.ndarray, H: np.ndarray, S: np.ndarray,
              sigma: float) -> np.ndarray:
    """Π = PKS + (KS)ᵀP - σPHHᵀP - σI of (6.12), (6.14); the thesis requires Π ≻ 0."""
    PKS = P @ K @ S
    return PKS + PKS.T - sigma * P @ H @ H.T @ P - sigma * np.eye(P.shape[0])


def _import_cvxpy():
    """Import cvxpy or fail with the install hint."""
    try:
        import cvxpy
    except ImportError as exc:
        raise EhadataError("the NUIO LMI design needs cvxpy; install it with "
                           "pip install 'ehadata[lmi]'") from exc
    return cvxpy


def _solver_names(cp, solver: str | None) -> tuple[str, ...]:
    installed = cp.installed_solvers()
    if solver is None:
        names = tuple(name for name in DEFAULT_SOLVERS if name in installed)
        if not names:
            raise EhadataError(f"none of the LMI solvers {DEFAULT_SOLVERS} is installed; "
                               "install them with pip install 'ehadata[lmi]'")
        return names
    if str(solver).upper() not in installed:
        raise bad_value("solver", f"an installed cvxpy solver ({', '.join(installed)})", solver)
    return (str(solver).upper(),)


def thesis_lmi_is_feasible(sensor: str, *, sigma: float | None = None,
                           solver: str | None = None, plant: PlantParameters | None = None) -> bool:
    """Try to solve the thesis's LMI (6.12) with cvxpy; True only for a verified solution.

    With W = PK and M = PH = P(I - R₁S) - Z R₂S (E = e₄, the printed design), Π ≻ 0 is,
    by a Schur complement, [[WS + (WS)ᵀ - σI, M], [Mᵀ, σ⁻¹I]] ≻ 0, an LMI in (P, W, Z)
    for fixed σ. It is infeasible: n_iᵀΠn_i < 0 for the null vector n_i of S_i
    (:func:`output_null_vector`), whatever P, K, Y and σ > 0.

    Parameters
    ----------
    sensor : {"position", "velocity", "pressure"}
    sigma : float, optional
        Lipschitz constant σ of (6.4), s⁻¹; default ‖A_g‖₂ + σ_n, a bound for the whole g.
    solver : str, optional
        cvxpy solver; Clarabel, then SCS, if omitted.
    plant : PlantParameters, optional
        Plant parameters, T3.2 defaults if omitted (see
        :func:`~ehadata.observers.nuio_gains.scaled_model`).
    """
    model = scaled_model(plant, sensor=sensor)
    sigma = np.linalg.norm(model.A_g, 2) + model.sigma_n if sigma is None else float(sigma)
    check.positive("sigma", sigma)
    cp = _import_cvxpy()
    S = model.S
    R1, R2 = decoupling_projectors(S, E_SETS[("theta",)])
    for name in _solver_names(cp, solver):
        P = cp.Variable((4, 4), symmetric=True)
        W, Z = cp.Variable((4, 3)), cp.Variable((4, 3))
        M = P @ (np.eye(4) - R1 @ S) - Z @ (R2 @ S)
        schur = cp.bmat([[W @ S + (W @ S).T - sigma * np.eye(4), M],
                         [M.T, np.eye(4) / sigma]])
        problem = cp.Problem(cp.Minimize(0), [P >> LMI_MARGIN * np.eye(4),
                                              schur >> LMI_MARGIN * np.eye(8)])
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            try:
                problem.solve(solver=name)
            except cp.error.SolverError:
                continue
        if problem.status in ("optimal", "optimal_inaccurate") and P.value is not None:
            K = np.linalg.solve(P.value, W.value)
            H = np.eye(4) - (R1 + np.linalg.solve(P.value, Z.value) @ R2) @ S
            if np.linalg.eigvalsh(thesis_pi(P.value, K, H, S, sigma)).min() > 0:
                return True
    return False


def _solve_lmi(cp, model: ScaledModel, R1: np.ndarray, R2: np.ndarray, decay_rate: float,
               form: str, solver: str):
    """Solve LMI form A or B; return (status, P, W, Z) (values None unless solved)."""
    S, A = model.S, model.A_g
    H0 = np.eye(4) - R1 @ S
    P = cp.Variable((4, 4), symmetric=True)
    W, Z, t = cp.Variable((4, 3)), cp.Variable((4, 3)), cp.Variable()
    M = P @ H0 - Z @ (R2 @ S)                                 # P H, affine in (P, Z)
    constraints = [P >> np.eye(4),
                   cp.bmat([[t * np.eye(4), W], [W.T, t * np.eye(3)]]) >> 0,
                   cp.bmat([[t * np.eye(4), Z], [Z.T, t * np.eye(3)]]) >> 0]

    def lyapunov(gamma: float):
        N = M @ _with_slope(A, gamma) - W @ S
        return N + N.T + 2.0 * decay_rate * P                # He(M A_γ - W S) + 2aP

    valve_decoupled = np.allclose(H0 @ _E3, 0) and np.allclose(R2 @ S @ _E3, 0)
    if valve_decoupled:                                       # H e₃ = 0 for every Y
        constraints.append(lyapunov(0.0) << -LMI_MARGIN * np.eye(4))
    elif form == "B":
        for gamma in (-model.sigma_n, 0.0):
            constraints.append(lyapunov(gamma) << -LMI_MARGIN * np.eye(4))
    else:
        Me3 = M @ _E3.reshape(4, 1)
        constraints.append(cp.bmat([
            [lyapunov(0.0) + model.sigma_n * np.outer(_E3, _E3), Me3],
            [Me3.T, -np.eye(1) / model.sigma_n]]) << -LMI_MARGIN * np.eye(5))
    problem = cp.Problem(cp.Minimize(t), constraints)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        problem.solve(solver=solver)
    return problem.status, P.value, W.value, Z.value


def _format_zero(z: complex) -> str:
    return f"{z.real:.4g}" if abs(z.imag) < 1e-9 else f"{z.real:.4g}{z.imag:+.4g}j"


def design_nuio(sensor: str, decay_rate: float, *, decoupled: str | Iterable[str] | None = None,
                form: str = "B", u_max_v: float = 1.0, p_max_pa: float = 10e6,
                solver: str | None = None, plant: PlantParameters | None = None) -> NuioGains:
    """Design NUIO_i gains H, K, R with decay rate a by the convex LMI of docs/model.md §5.4.6.

    Steps: check rank(S E) = rank(E) (docs/model.md §5.4.3); check the invariant zeros of
    (A_g + γe₃e₃ᵀ, E, S) at both vertices of γ, which no gain can move (docs/model.md §5.4.4); solve
    form A or B; recover K = P⁻¹W, Y = P⁻¹Z, R = R₁ + Y R₂ (6.10), H = I - R S; verify with
    :func:`verify_gains`. A solver status "optimal_inaccurate" is accepted only if the
    verification passes, and is reported so in ``solver_status``.

    The position sensor always has an invariant zero at s = 0 (direction [1, 0, 0, -1]: a
    constant offset between x₁ and f_s1 is unobservable), so it admits no a > 0. For a = 0
    and E = {φ₁, φ₂, θ} it gets the closed-form dead-reckoning observer K = 0,
    R = R₁ (x̂₂ = y₂, x̂₃ = y₃, f̂_s1 = y₁ - y₁(0) - ∫y₂ dt).

    Parameters
    ----------
    sensor : {"position", "velocity", "pressure"}
    decay_rate : float
        Required decay rate a ≥ 0 of the error, s⁻¹.
    decoupled : str or iterable of str, optional
        Decoupled unknown inputs among phi1, phi2, theta (must contain theta); the maximal
        set of the sensor (:data:`~ehadata.observers.nuio_gains.MAXIMAL_DECOUPLING`) if
        omitted.
    form : {"B", "A"}
        Polytopic (B) or Lipschitz (A) treatment of the valve nonlinearity.
    u_max_v, p_max_pa : float
        Bounds |u| ≤ u_max, |P_L| ≤ P_max defining σ_n (V, Pa).
    solver : str, optional
        cvxpy solver name; Clarabel, then SCS, if omitted.
    plant : PlantParameters, optional
        Plant parameters, T3.2 defaults if omitted (see
        :func:`~ehadata.observers.nuio_gains.scaled_model`).

    Returns
    -------
    NuioGains
        Verified gains; ``design`` is ``"lmi-form-A"``, ``"lmi-form-B"`` or
        ``"dead-reckoning"``.

    Raises
    ------
    ConfigError
        Bad argument, failed rank condition, invariant zero with Re z ≥ -a, or no solver
        found a verified solution (infeasible LMI).
    EhadataError
        cvxpy is not installed.
    """
    sensor_index(sensor)
    decay_rate = check.non_negative("decay_rate", decay_rate)
    check.choice("form", form, ("A", "B"))
    names = decoupling_names(MAXIMAL_DECOUPLING[sensor] if decoupled is None else decoupled)
    model = scaled_model(plant, sensor=sensor, u_max_v=u_max_v, p_max_pa=p_max_pa)
    S, E = model.S, model.E_sets[names]
    rank_se, rank_e = np.linalg.matrix_rank(S @ E), np.linalg.matrix_rank(E)
    if rank_se < rank_e:
        allowed = " | ".join(",".join(s) for s in DECOUPLING_SETS
                             if np.linalg.matrix_rank(S @ E_SETS[s]) == len(s))
        raise ConfigError(f"decoupled must satisfy rank(S E) = rank(E) (6.8) for sensor "
                          f"{sensor!r}, i.e. be one of {allowed}; got {','.join(names)} with "
                          f"rank(S E) = {rank_se} < rank(E) = {rank_e}")
    R1, R2 = decoupling_projectors(S, E)

    def result(H, K, R, design, solver_name, status) -> NuioGains:
        return NuioGains(sensor=sensor, H=H, K=K, R=R, E_names=names, design=design,
                         decay_rate=decay_rate,
                         eigenvalues=np.linalg.eigvals(H @ model.A_g - K @ S),
                         solver=solver_name, solver_status=status)

    if sensor == "position" and names == MAXIMAL_DECOUPLING["position"] and decay_rate == 0:
        return result(np.eye(4) - R1 @ S, np.zeros((4, 3)), R1, "dead-reckoning", None,
                      "closed form (K = 0)")
    blocking = [(z, v) for gamma in (-model.sigma_n, 0.0)
                for z, v in zip(*invariant_zeros(model, E, gamma))
                if z.real >= -decay_rate - 1e-9 * max(1.0, abs(z))]
    if blocking:
        z, v = max(blocking, key=lambda zv: zv[0].real)
        bound = min(-zv[0].real for zv in blocking)
        if bound > 1e-9:
            allowed = f"a float in [0, {bound:.4g}) s^-1"
        elif sensor == "position":
            allowed = "0 with decoupled=phi1,phi2,theta (dead reckoning)"
        else:
            allowed = "impossible (no stable NUIO exists)"
        direction = "[" + ", ".join(f"{c:.3g}" for c in np.real(v)) + "]"
        raise ConfigError(
            f"decay_rate must be {allowed} for sensor {sensor!r} with decoupled "
            f"{','.join(names)}: (A_g, E, S) has an invariant zero at s = {_format_zero(z)} "
            f"(state direction {direction}) that no gain K, Y can move (docs/model.md §5.4.4); "
            f"got {decay_rate!r}")

    cp = _import_cvxpy()
    statuses = []
    for name in _solver_names(cp, solver):
        try:
            status, P, W, Z = _solve_lmi(cp, model, R1, R2, decay_rate, form, name)
        except cp.error.SolverError:
            statuses.append(f"{name} failed")
            continue
        statuses.append(f"{name} {status}")
        if status not in ("optimal", "optimal_inaccurate") or P is None:
            continue
        K = np.linalg.solve(P, W)
        R = R1 + np.linalg.solve(P, Z) @ R2                                   # (6.10)
        note = status if status == "optimal" else f"{status} (accepted after verification)"
        gains = result(np.eye(4) - R @ S, K, R, f"lmi-form-{form}", name, note)
        if verify_gains(gains, model).passed:
            return gains
        statuses[-1] += " but failed verification"
    raise ConfigError(f"decay_rate must be achievable by LMI form {form} for sensor {sensor!r} "
                      f"with decoupled {','.join(names)}; solvers: {', '.join(statuses)}; "
                      f"got {decay_rate!r}")
