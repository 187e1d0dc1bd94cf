"""NUIO bank gains and LMI design: docs/model.md §5.4.3–§5.4.7, thesis (6.3)–(6.14), §6.5.1."""

from __future__ import annotations

import json
import re
import sys
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from ehadata.cli import main
from ehadata.errors import ConfigError, EhadataError
from ehadata.observers import nuio_design
from ehadata.observers.nuio_design import (
    design_nuio,
    invariant_zeros,
    output_null_vector,
    thesis_lmi_is_feasible,
    thesis_pi,
    verify_gains,
)
from ehadata.observers.nuio_gains import (
    DECOUPLING_SETS,
    E_SETS,
    MAXIMAL_DECOUPLING,
    SENSORS,
    NuioGains,
    decoupling_names,
    decoupling_projectors,
    default_gains,
    output_matrix,
    scaled_model,
)
from ehadata.params import PlantParameters

E_FULL = ("phi1", "phi2", "theta")

THESIS_GAINS_LATEX = (  # thesis §6.5.1, copied verbatim from the seed text  # noqa: E501
    r'$$\begin{aligned} \text{NUIO1: }'
    r' \mathbf{H} &= \begin{bmatrix} 1 & 0 & 0 & 0 \\ 0 & 1 & 0 & 0 \\ 0 & 0 & 1 & 0 \\ -1 & 0 & 0 & 0 \end{bmatrix},'
    r' \mathbf{K} = \begin{bmatrix} 0 & -0.005 & 0 \\ 0 & 300 & 0 \\ 0 & 0 & 260 \\ 1.99 & -0.005 & 0 \end{bmatrix},'
    r' \mathbf{R} = \begin{bmatrix} 0 & 0 & 0 \\ 0 & -1 & 0 \\ 0 & 0 & -1 \\ 1 & 0 & 0 \end{bmatrix},'
    r' \\ \text{NUIO2: }'
    r' \mathbf{H} &= \begin{bmatrix} 1 & 0 & 0 & 0 \\ 0 & 1 & 0 & 0 \\ 0 & 0 & 1 & 0 \\ 0 & -1 & 0 & 0 \end{bmatrix},'
    r' \mathbf{K} = \begin{bmatrix} 300 & 0 & 0 \\ 0 & 0 & -0.005 \\ 0 & 0 & 260 \\ 777 & 1.99 & -0.005 \end{bmatrix},'
    r' \mathbf{R} = \begin{bmatrix} 0 & 0 & 0 \\ 0 & 0 & 0 \\ 0 & 0 & -1 \\ 0 & 1 & 0 \end{bmatrix},'
    r' \\ \text{NUIO3: }'
    r' \mathbf{H} &= \begin{bmatrix} 1 & 0 & 0 & 0 \\ 0 & 1 & 0 & 0 \\ 0 & 0 & 1 & 0 \\ 0 & 0 & -1 & 0 \end{bmatrix},'
    r' \mathbf{K} = \begin{bmatrix} 300 & -0.005 & 0 \\ 0 & 300 & 0 \\ 0 & 0.015 & 0 \\ 777 & 0.015 & 1.99 \end{bmatrix},'
    r' \mathbf{R} = \begin{bmatrix} 0 & 0 & 0 \\ 0 & -1 & 0 \\ 0 & 0 & 0 \\ 0 & 0 & 1 \end{bmatrix}. \end{aligned}$$'
)


def _thesis_matrices():
    """{sensor: {"H", "K", "R"}} parsed from :data:`THESIS_GAINS_LATEX`."""
    blocks = re.findall(r"\\begin\{bmatrix\}(.*?)\\end\{bmatrix\}", THESIS_GAINS_LATEX)
    matrices = [np.array([[float(x) for x in row.split("&")] for row in block.split(r"\\")])
                for block in blocks]
    return {sensor: dict(zip("HKR", matrices[3 * i:3 * i + 3])) for i, sensor in enumerate(SENSORS)}


THESIS = _thesis_matrices()


# ---------------------------------------------------------------- scaled model (docs/model.md §5.4.5)

def test_scaled_model_matches_spec_constants():
    model = scaled_model(sensor="velocity")
    expected = np.array([[0, 1, 0, 0], [0, -100, 8888.889, 0], [0, -333.3333, -1000, 0],
                         [0, 0, 0, -1]])
    np.testing.assert_allclose(model.A_g, expected, rtol=1e-6)
    np.testing.assert_array_equal(model.S, [[1, 0, 0, 0], [0, 1, 0, 1], [0, 0, 1, 0]])
    assert model.sigma_n == pytest.approx(544.33, abs=0.01)          # docs/model.md §5.4.6: 544 s^-1
    assert scaled_model(sensor="velocity", u_max_v=2.0).sigma_n == pytest.approx(2 * 544.33,
                                                                                 abs=0.02)
    assert {k: v.shape for k, v in model.E_sets.items()} == {
        ("theta",): (4, 1), ("phi1", "theta"): (4, 2), ("phi2", "theta"): (4, 2),
        E_FULL: (4, 3)}
    with pytest.raises(ValueError):
        model.A_g[0, 0] = 1.0                                       # read-only


def test_scaled_model_reads_any_plant_with_the_parameter_fields():
    plant = SimpleNamespace(**{**vars(PlantParameters()), "mass_kg": 9.0})
    model = scaled_model(plant, sensor="position")
    assert model.A_g[1, 1] == pytest.approx(-50.0)                  # -B/m
    assert model.A_g[1, 2] == pytest.approx(4444.444, rel=1e-6)     # w_a' = 1e8 A/m


def test_input_term_is_the_scaled_valve_flow():
    model = scaled_model(sensor="pressure")
    assert model.input_term(0.0, 1.0) == pytest.approx(1.0667e5, rel=1e-4)   # 1e-5 p_a √P_s
    assert model.input_term(0.0, -0.5) == pytest.approx(-0.5 * 1.0667e5, rel=1e-4)
    assert model.input_term(100.0, 1.0) < model.input_term(0.0, 1.0)         # opposing P_L
    assert model.input_term(100.0, -1.0) < -model.input_term(0.0, 1.0)       # aiding P_L
    assert model.input_term(200.0, 1.0) == 0.0                              # √max(., 0)


@pytest.mark.parametrize("kwargs, field", [
    ({"sensor": "speed"}, "sensor"),
    ({"sensor": "position", "u_max_v": 0.0}, "u_max_v"),
    ({"sensor": "position", "p_max_pa": 16e6}, "p_max_pa"),
])
def test_scaled_model_rejects_bad_arguments(kwargs, field):
    with pytest.raises(ConfigError, match=f"^{field} must be"):
        scaled_model(**kwargs)


def test_decoupling_names_are_canonical():
    assert decoupling_names("theta, phi2") == ("phi2", "theta")
    assert decoupling_names(["theta", "phi1", "phi2"]) == E_FULL
    assert decoupling_names("theta,theta") == ("theta",)
    for bad in ("phi1,phi2", "phi2,theta,psi", "", ("theta", "x"), 3):
        with pytest.raises(ConfigError, match="^decoupled must be a subset"):
            decoupling_names(bad)


def test_rank_condition_table_of_spec_5_4_3():
    expected = {  # rank(S E) == rank(E) for ({theta}, {phi1,theta}, {phi2,theta}, full)
        "position": (True, True, True, True),
        "velocity": (True, False, True, False),
        "pressure": (True, True, False, False),
    }
    for sensor in SENSORS:
        S = output_matrix(sensor)
        got = tuple(np.linalg.matrix_rank(S @ E_SETS[names]) == len(names)
                    for names in DECOUPLING_SETS)
        assert got == expected[sensor], sensor


# ------------------------------------------------------- Design A, printed (docs/model.md §5.4.5, 5.4.7)

PRINTED_EIGENVALUES = {  # docs/model.md §5.4.5, with the printed number of decimals
    "position": ([-1.99, 0.0, -830 + 1667j, -830 - 1667j], 0.5),
    "velocity": ([-1.99, -300, -680 + 1621j, -680 - 1621j], 0.5),
    "pressure": ([-1.99, -300, -700 + 1695j, -700 - 1695j], 0.5),
}


@pytest.mark.parametrize("sensor", SENSORS)
def test_printed_gains_are_consistent_and_have_the_spec_eigenvalues(sensor):
    gains = default_gains("printed")[sensor]
    np.testing.assert_array_equal(gains.H, THESIS[sensor]["H"])              # transcription
    np.testing.assert_array_equal(gains.K, THESIS[sensor]["K"])
    S = output_matrix(sensor)
    np.testing.assert_array_equal(gains.R, np.outer(np.eye(4)[3], np.eye(3)[SENSORS.index(sensor)]))
    np.testing.assert_array_equal(gains.H, np.eye(4) - gains.R @ S)         # H = I - R S
    expected, half_unit = PRINTED_EIGENVALUES[sensor]
    got = gains.eigenvalues
    for value in expected:
        nearest = got[np.argmin(np.abs(got - value))]
        tol = 0.005 if value == -1.99 else half_unit                         # last printed digit
        assert abs(nearest.real - value.real) <= tol and abs(nearest.imag - np.imag(value)) <= tol
    model = scaled_model(sensor=sensor)
    assert verify_gains(gains, model).passed                                 # a = 0 or 1.99
    assert not verify_gains(gains, model, decay_rate=20.0).passed
    leak = gains.H @ E_SETS[E_FULL]                                          # φ₁, φ₂ not decoupled
    assert np.abs(leak[:, :2]).max() == 1.0 and np.abs(leak[:, 2]).max() == 0.0


@pytest.mark.parametrize("sensor", SENSORS)
def test_thesis_printed_r_contradicts_printed_h(sensor):
    printed = default_gains("printed")[sensor]
    R = THESIS[sensor]["R"]
    residual = np.eye(4) - R @ output_matrix(sensor)
    assert residual.diagonal().max() == 2.0                                  # docs/model.md §5.4.5
    with pytest.raises(ConfigError, match=r"^H must equal I - R S"):
        NuioGains(sensor=sensor, H=printed.H, K=printed.K, R=R, E_names=("theta",),
                  design="printed", decay_rate=0.0, eigenvalues=printed.eigenvalues)
    # ... and its sparsity is that of R₁ of the maximal decoupling set
    R1, _ = decoupling_projectors(output_matrix(sensor), E_SETS[MAXIMAL_DECOUPLING[sensor]])
    np.testing.assert_array_equal(R != 0, R1 != 0)


def test_nuio_gains_check_their_fields():
    good = default_gains("printed")["velocity"]
    fields = {k: getattr(good, k) for k in ("sensor", "H", "K", "R", "E_names", "design",
                                            "decay_rate", "eigenvalues")}
    for change, match in [({"K": np.zeros((3, 3))}, "^K must be a finite array"),
                          ({"E_names": "theta"}, "^E_names must be one of"),
                          ({"E_names": ("phi2", "theta")}, r"^H E must vanish"),
                          ({"decay_rate": -1.0}, "^decay_rate must be"),
                          ({"sensor": "flow"}, "^sensor must be one of")]:
        with pytest.raises(ConfigError, match=match):
            NuioGains(**{**fields, **change})
    with pytest.raises(ValueError):
        good.K[0, 0] = 1.0


def test_default_gains_rejects_unknown_design():
    with pytest.raises(ConfigError, match="^design must be 'printed' or 'decoupled'; got 'x'"):
        default_gains("x")


# ---------------------------------------------------- Design B, decoupled (docs/model.md §5.4.6, 5.4.7)

def test_shipped_decoupled_gains_pass_verification_without_cvxpy(monkeypatch):
    monkeypatch.setitem(sys.modules, "cvxpy", None)
    gains = default_gains("decoupled")
    for sensor in SENSORS:
        g = gains[sensor]
        assert g.E_names == MAXIMAL_DECOUPLING[sensor]
        check = verify_gains(g, scaled_model(sensor=sensor))
        assert check.passed and check.decoupling_error == 0.0
    assert gains["velocity"].decay_rate == gains["pressure"].decay_rate == 20.0
    pressure = verify_gains(gains["pressure"], scaled_model(sensor="pressure"))
    assert pressure.max_real_part.max() <= -20.0
    np.testing.assert_array_equal(gains["position"].K, 0.0)
    np.testing.assert_array_equal(gains["position"].eigenvalues, 0.0)


def test_position_sensor_has_an_invariant_zero_at_the_origin():
    model = scaled_model(sensor="position")
    for names in DECOUPLING_SETS:
        for gamma in (-model.sigma_n, 0.0):
            zeros, directions = invariant_zeros(model, E_SETS[names], gamma)
            np.testing.assert_allclose(zeros, [0.0], atol=1e-9)
            np.testing.assert_allclose(directions, [[1, 0, 0, -1]], atol=1e-9)
    # Rosenbrock matrix [[A - zI, E], [S, 0]] loses rank at z = 0, not elsewhere
    E = E_SETS[("theta",)]
    def rosenbrock_rank(z):
        return np.linalg.matrix_rank(np.block([[model.A_g - z * np.eye(4), E],
                                               [model.S, np.zeros((3, 1))]]))
    assert rosenbrock_rank(0.0) == 4 and rosenbrock_rank(-3.7) == 5


def test_invariant_zeros_of_the_velocity_and_pressure_sensors():
    velocity = scaled_model(sensor="velocity")
    for names in (("theta",), ("phi2", "theta")):
        assert invariant_zeros(velocity, E_SETS[names])[0].size == 0
    pressure = scaled_model(sensor="pressure")
    assert invariant_zeros(pressure, E_SETS[("theta",)])[0].size == 0
    for gamma in (-pressure.sigma_n, 0.0):          # φ₁ decoupled: zero at -p_c + γ
        zeros, directions = invariant_zeros(pressure, E_SETS[("phi1", "theta")], gamma)
        np.testing.assert_allclose(zeros, [-1000.0 + gamma], rtol=1e-9)
        np.testing.assert_allclose(directions, [[0, 0, 1, -1]], atol=1e-9)


def test_position_nuio_with_positive_decay_is_refused_structurally(monkeypatch):
    monkeypatch.setitem(sys.modules, "cvxpy", None)     # refused before any solver runs
    for names in DECOUPLING_SETS:
        with pytest.raises(ConfigError, match=r"invariant zero at s = 0 \(state direction "
                                              r"\[1, 0, 0, -1\]\).*got 20\.0$"):
            design_nuio("position", 20.0, decoupled=names)
    with pytest.raises(ConfigError, match="invariant zero at s = 0"):
        design_nuio("position", 0.0, decoupled="theta")   # not even a = 0 with a strict LMI


def test_position_nuio_at_zero_decay_is_dead_reckoning():
    gains = design_nuio("position", 0.0)
    np.testing.assert_array_equal(gains.K, 0.0)
    np.testing.assert_array_equal(gains.R, [[0, 0, 0], [0, 1, 0], [0, 0, 1], [1, 0, 0]])
    np.testing.assert_array_equal(gains.H, [[1, 0, 0, 0], [0, 0, 0, 0], [0, 0, 0, 0],
                                            [-1, 0, 0, 0]])
    assert gains.design == "dead-reckoning" and gains.E_names == E_FULL
    assert verify_gains(gains, scaled_model(sensor="position")).passed


def test_rank_condition_failure_is_refused():
    with pytest.raises(ConfigError, match=r"^decoupled must satisfy rank\(S E\) = rank\(E\).*"
                                          r"'velocity', i.e. be one of theta \| phi2,theta; got "
                                          r"phi1,phi2,theta with rank\(S E\) = 2 < rank\(E\) = 3$"):
        design_nuio("velocity", 20.0, decoupled=E_FULL)
    with pytest.raises(ConfigError, match="rank"):
        design_nuio("pressure", 20.0, decoupled="phi2,theta")


@pytest.mark.parametrize("kwargs, match", [
    ({"sensor": "flow", "decay_rate": 1.0}, "^sensor must be one of"),
    ({"sensor": "velocity", "decay_rate": -1.0}, "^decay_rate must be a finite float >= 0"),
    ({"sensor": "velocity", "decay_rate": float("nan")}, "^decay_rate must be"),
    ({"sensor": "velocity", "decay_rate": "fast"}, "^decay_rate must be"),
    ({"sensor": "velocity", "decay_rate": 1.0, "form": "C"}, "^form must be 'A' or 'B'"),
])
def test_design_rejects_bad_arguments(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        design_nuio(**kwargs)


def test_design_without_cvxpy_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "cvxpy", None)
    with pytest.raises(EhadataError, match=r"pip install 'ehadata\[lmi\]'"):
        design_nuio("velocity", 20.0)


# ---------------------------------------------------------- thesis LMI (6.12) (docs/model.md §5.4.6)

@pytest.mark.parametrize("sensor", SENSORS)
def test_thesis_pi_is_never_positive_definite(sensor):
    rng = np.random.default_rng(6)
    S = output_matrix(sensor)
    n = output_null_vector(sensor)
    np.testing.assert_array_equal(S @ n, 0.0)
    R1, R2 = decoupling_projectors(S, E_SETS[("theta",)])
    for _ in range(20):
        L = rng.normal(size=(4, 4))
        P = L @ L.T + 0.1 * np.eye(4)
        K = rng.normal(scale=300, size=(4, 3))
        H = np.eye(4) - (R1 + rng.normal(size=(4, 3)) @ R2) @ S
        sigma = rng.uniform(0.1, 1e4)
        value = n @ thesis_pi(P, K, H, S, sigma) @ n
        assert value == pytest.approx(-sigma * (np.sum((H.T @ P @ n) ** 2) + n @ n))
        assert value < 0


def test_thesis_lmi_is_infeasible_for_every_sensor():
    pytest.importorskip("cvxpy")
    for sensor in SENSORS:
        assert not thesis_lmi_is_feasible(sensor)
    assert not thesis_lmi_is_feasible("velocity", sigma=1.0)
    with pytest.raises(ConfigError, match="^sigma must be"):
        thesis_lmi_is_feasible("velocity", sigma=0.0)


# -------------------------------------------------- LMI feasibility findings (docs/model.md §5.4.6 [CHK])

@pytest.mark.parametrize("sensor, names", [("velocity", ("phi2", "theta")),
                                           ("pressure", ("phi1", "theta"))])
@pytest.mark.parametrize("form", ["B", "A"])
def test_maximal_decoupling_is_feasible_at_a_20(sensor, names, form):
    pytest.importorskip("cvxpy")
    gains = design_nuio(sensor, 20.0, decoupled=names, form=form)
    assert gains.design == f"lmi-form-{form}" and gains.solver in ("CLARABEL", "SCS")
    assert gains.solver_status in ("optimal", "optimal_inaccurate (accepted after verification)")
    check = verify_gains(gains, scaled_model(sensor=sensor))
    assert check.passed and check.decoupling_error == 0.0
    assert check.max_real_part.max() <= -20.0 * (1 - 1e-3)
    # the redesign agrees with the shipped Design B arrays: both verify, and the fixed mode
    # of the pressure NUIO (-p_c + γ) stays where it is
    shipped = default_gains("decoupled")[sensor]
    assert verify_gains(shipped, scaled_model(sensor=sensor)).passed
    if sensor == "pressure":
        assert check.min_real_part.min() == pytest.approx(-1000.0 - scaled_model(
            sensor=sensor).sigma_n, rel=1e-6)


@pytest.mark.parametrize("sensor", ["velocity", "pressure"])
def test_fault_only_decoupling_is_feasible_at_a_20(sensor):
    pytest.importorskip("cvxpy")
    gains = design_nuio(sensor, 20.0, decoupled="theta")
    assert verify_gains(gains, scaled_model(sensor=sensor)).passed


def test_position_lmi_is_infeasible_for_positive_decay():
    cp = pytest.importorskip("cvxpy")
    model = scaled_model(sensor="position")
    for names in DECOUPLING_SETS:
        R1, R2 = decoupling_projectors(model.S, E_SETS[names])
        for a in (1.0, 20.0):
            status, *_ = nuio_design._solve_lmi(cp, model, R1, R2, a, "B", "CLARABEL")
            assert status.startswith("infeasible"), (names, a, status)


def test_spec_form_a_is_infeasible_where_the_structured_form_a_is_not():
    cp = pytest.importorskip("cvxpy")
    model = scaled_model(sensor="velocity")
    S, sig, E = model.S, model.sigma_n, E_SETS[("phi2", "theta")]
    R1, R2 = decoupling_projectors(S, E)
    P = cp.Variable((4, 4), symmetric=True)
    W, Z = cp.Variable((4, 3)), cp.Variable((4, 3))
    M = P @ (np.eye(4) - R1 @ S) - Z @ (R2 @ S)
    N = M @ model.A_g - W @ S
    spec_form_a = cp.bmat([[N + N.T + 40.0 * P + sig * np.eye(4), M], [M.T, -np.eye(4) / sig]])
    problem = cp.Problem(cp.Minimize(0), [P >> np.eye(4), spec_form_a << -1e-6 * np.eye(8)])
    problem.solve(solver="CLARABEL")
    assert problem.status.startswith("infeasible")
    assert verify_gains(design_nuio("velocity", 20.0, form="A"), model).passed


def test_inaccurate_solutions_are_accepted_only_after_verification(monkeypatch):
    pytest.importorskip("cvxpy")
    solve = nuio_design._solve_lmi

    def inaccurate(*args):
        return ("optimal_inaccurate",) + tuple(solve(*args)[1:])
    monkeypatch.setattr(nuio_design, "_solve_lmi", inaccurate)
    gains = design_nuio("velocity", 20.0, solver="CLARABEL")
    assert gains.solver_status == "optimal_inaccurate (accepted after verification)"

    def wrong(*args):   # K = 0, Y = 0: the error keeps the integrator of x₁
        return "optimal_inaccurate", np.eye(4), np.zeros((4, 3)), np.zeros((4, 3))
    monkeypatch.setattr(nuio_design, "_solve_lmi", wrong)
    with pytest.raises(ConfigError, match="CLARABEL optimal_inaccurate but failed verification"):
        design_nuio("velocity", 20.0, solver="CLARABEL")

    monkeypatch.setattr(nuio_design, "_solve_lmi", lambda *args: ("infeasible", None, None, None))
    with pytest.raises(ConfigError, match=r"^decay_rate must be achievable by LMI form B .*"
                                          r"CLARABEL infeasible, SCS infeasible; got 20\.0$"):
        design_nuio("velocity", 20.0)


def test_unknown_solver_is_refused():
    pytest.importorskip("cvxpy")
    with pytest.raises(ConfigError, match="^solver must be an installed cvxpy solver"):
        design_nuio("velocity", 20.0, solver="NOPE")


# ------------------------------------------------------- convergence on a case with an answer

def _simulate(gains, disturbance, xi0, psi_offset, u_v, duration_s=0.6):
    """True augmented system (6.3) with valve term, and the observer (6.5), scaled units."""
    model = scaled_model(sensor=gains.sensor)
    A, S, e3 = model.A_g, model.S, np.eye(4)[2]

    def rhs(t, z):
        xi, psi = z[:4], z[4:]
        y = S @ xi
        xi_hat = psi + gains.R @ y
        dxi = A @ xi + e3 * model.input_term(xi[2], u_v(t)) + disturbance(t)
        dpsi = (gains.H @ (A @ xi_hat + e3 * model.input_term(xi_hat[2], u_v(t)))
                + gains.K @ (y - S @ xi_hat))
        return np.concatenate([dxi, dpsi])

    y0 = S @ xi0
    psi0 = np.append(y0, 0.0) - gains.R @ y0 + psi_offset        # docs/model.md §5.4.2 init + error
    t = np.linspace(0.0, duration_s, 301)
    sol = solve_ivp(rhs, (0.0, duration_s), np.concatenate([xi0, psi0]), t_eval=t,
                    method="DOP853", rtol=1e-10, atol=1e-12)
    xi = sol.y[:4]
    return t, xi, sol.y[4:] + gains.R @ (S @ xi)


def _u(t):
    return 0.02 * np.sin(2 * np.pi * t)                           # V, P_L stays below 1 bar


# unknown inputs in the decoupled set: a sinusoidal φ and a constant θ (f -> θ since d_s = -1)
DISTURBANCES = {
    "pressure": lambda t: np.array([0.0, 300.0 * np.sin(7 * t), 0.0, 5.0]),     # φ₁, θ₃
    "velocity": lambda t: np.array([0.0, 0.0, 400.0 * np.sin(9 * t), -70.0]),   # φ₂, θ₂
}
XI0 = np.array([1.0, 5.0, 0.5, 2.0])                               # f(0) = 2: already faulty


@pytest.mark.parametrize("sensor", ["pressure", "velocity"])
def test_designed_observer_converges_at_the_decay_rate(sensor):
    gains = default_gains("decoupled")[sensor]
    t, xi, xi_hat = _simulate(gains, DISTURBANCES[sensor], XI0, np.array([0.5, -3.0, 0.2, 1.0]),
                              _u)
    err = np.linalg.norm(xi - xi_hat, axis=0)
    a = gains.decay_rate
    assert np.all(err <= 100.0 * err[0] * np.exp(-a * t) + 1e-9)   # ‖ξ̃(t)‖ ≤ c e^{-at}‖ξ̃(0)‖
    tail = (t >= 0.2) & (t <= 0.5)
    rate = -np.polyfit(t[tail], np.log(err[tail]), 1)[0]
    assert rate >= 0.95 * a
    assert abs(xi[3, -1]) > 1.0                                    # the fault is there ...
    assert abs(xi_hat[3, -1] - xi[3, -1]) < 1e-3                   # ... and estimated


@pytest.mark.parametrize("sensor", ["pressure", "velocity"])
def test_printed_observer_does_not_reject_the_same_disturbance(sensor):
    gains = default_gains("printed")[sensor]
    t, xi, xi_hat = _simulate(gains, DISTURBANCES[sensor], XI0, np.zeros(4), _u)
    assert abs(xi_hat[3, -1] - xi[3, -1]) > 1e-2


def test_dead_reckoning_is_exact_when_started_fault_free_and_keeps_an_offset():
    gains = default_gains("decoupled")["position"]

    def disturbance(t):                                            # φ₁, φ₂, θ₁ all present
        return np.array([0.0, 200 * np.sin(5 * t), 300 * np.cos(3 * t), 20 + 5 * np.sin(np.pi * t)])
    xi0 = np.array([1.0, 5.0, 0.5, 0.0])
    _, xi, xi_hat = _simulate(gains, disturbance, xi0, np.zeros(4), _u, duration_s=0.3)
    assert np.abs(xi - xi_hat).max() < 1e-6
    offset = np.array([0.7, 0.0, 0.0, -0.7])                       # the invariant-zero direction
    _, xi, xi_hat = _simulate(gains, disturbance, xi0, offset, _u, duration_s=0.3)
    np.testing.assert_allclose(xi - xi_hat, -offset[:, None] * np.ones(xi.shape[1]), atol=1e-6)


# ----------------------------------------------------------------------------- CLI

def test_cli_designs_and_writes_json(tmp_path, capsys):
    pytest.importorskip("cvxpy")
    path = tmp_path / "nuio2.json"
    assert main(["design-nuio", "--sensor", "velocity", "--decay-rate", "20",
                 "--decoupled", "phi2,theta", "--form", "B", "--json", str(path)]) == 0
    out = capsys.readouterr().out
    assert "solver: CLARABEL" in out and "verification: passed" in out and "H =" in out
    report = json.loads(path.read_text())
    assert report["sensor"] == "velocity" and report["decoupled"] == ["phi2", "theta"]
    assert np.array(report["H"]).shape == (4, 4) and np.array(report["K"]).shape == (4, 3)
    assert np.array(report["eigenvalues"]).shape == (4, 2)
    assert max(report["max_real_part_per_s"]) <= -20.0 * (1 - 1e-3) and report["verified"]


def test_cli_dead_reckoning_needs_no_solver(capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "cvxpy", None)
    assert main(["design-nuio", "--sensor", "position", "--decay-rate", "0"]) == 0
    assert "status: closed form (K = 0)" in capsys.readouterr().out


@pytest.mark.parametrize("argv, message", [
    (["--sensor", "position", "--decay-rate", "20"], "invariant zero at s = 0"),
    (["--sensor", "speed", "--decay-rate", "20"], "sensor must be one of"),
    (["--sensor", "velocity", "--decay-rate", "20", "--decoupled", "phi1,theta"],
     "rank(S E) = 1 < rank(E) = 2"),
    (["--sensor", "velocity", "--decay-rate", "20", "--form", "C"], "form must be 'A' or 'B'"),
])
def test_cli_errors_are_one_line_and_exit_2(argv, message, capsys):
    assert main(["design-nuio", *argv]) == 2
    err = capsys.readouterr().err
    assert err.startswith("ehadata design-nuio: error: ") and message in err
    assert err.count("\n") == 1
