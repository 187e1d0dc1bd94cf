"""Accuracy, special values, scalar/lane bit identity and vectorisation of :mod:`ehadata.vecmath`.

References are the same functions in 80-bit ``np.longdouble`` (64-bit significand, so their
own error is about 2**-11 ulp of a double); errors are in ulps of the exact result (the
spacing of doubles at it, 2**-1074 for subnormal results), or absolute for ``cos_2pi`` and ``sin_2pi``.
"""

from __future__ import annotations

import functools
import math
import re

import numba as nb
import numpy as np
import pytest

from ehadata import vecmath

LONG = np.longdouble
PI_LONG = LONG("3.14159265358979323846264338327950288")
N_SAMPLES = 200_000
VECTOR_DOUBLE = re.compile(r"<\d+ x double>")
# a call that takes or returns doubles, other than sign-bit intrinsics that lower to bit operations
# and masked vector loads (llvm.masked.gather, which LLVM picks in some compile orders): a libm
# call, or a vector math intrinsic (llvm.tanh.v4f64) that codegen splits back into libm calls
MATH_CALL = re.compile(r"call [^\n]*?double>? @(?!llvm\.(?:fabs|copysign|masked\.\w+)\.)[\w.]+")
FUNCTIONS = ("exp", "tanh", "signed_pow_two_thirds", "log", "cos_2pi", "sin_2pi")


@functools.cache
def elementwise(name: str):
    """An njit loop ``out[i] = f(a[i])`` over a float64 array: the lane-loop shape."""
    f = getattr(vecmath, name)

    @nb.njit(error_model="numpy")
    def loop(a):
        out = np.empty_like(a)
        for i in range(a.size):
            out[i] = f(a[i])
        return out

    return loop


@functools.cache
def scalar(name: str):
    """An njit function calling ``f`` on one float64: the scalar-path shape."""
    f = getattr(vecmath, name)

    @nb.njit(error_model="numpy")
    def one(x):
        return f(x)

    return one


@nb.njit(error_model="numpy")
def libm_tanh_loop(a):
    out = np.empty_like(a)
    for i in range(a.size):
        out[i] = math.tanh(a[i])
    return out


def ulp_errors(y: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """|y - reference| in units of the double spacing at ``reference``."""
    _, exponent = np.frexp(reference)
    spacing = np.maximum(np.ldexp(LONG(1), (exponent - 53).astype(np.int32)), LONG(2.0) ** -1074)
    return np.abs(y.astype(LONG) - reference) / spacing


def log_uniform(rng, low_decade: float, high_decade: float, signed: bool = True) -> np.ndarray:
    x = 10.0 ** rng.uniform(low_decade, high_decade, N_SAMPLES)
    return x * rng.choice([-1.0, 1.0], N_SAMPLES) if signed else x


def samples(name: str) -> np.ndarray:
    rng = np.random.default_rng(list(FUNCTIONS).index(name))
    near = {"exp": (-1.0, 1.0), "tanh": (0.55, 0.7), "signed_pow_two_thirds": (-10.0, 10.0), "log": (0.7, 1.42)}
    if name == "exp":
        wide = [rng.uniform(-708.39, 709.78, N_SAMPLES), log_uniform(rng, -300, 2.85),
                rng.uniform(-745.1, -708.4, N_SAMPLES)]  # the last: subnormal results
    elif name == "tanh":
        wide = [log_uniform(rng, -300, 1.4)]
    elif name == "signed_pow_two_thirds":
        wide = [log_uniform(rng, -307, 308), log_uniform(rng, -323.3, -307.7)]
    else:
        wide = [log_uniform(rng, -307, 308, signed=False), log_uniform(rng, -323.3, -307.7, signed=False),
                1.0 + log_uniform(rng, -16, -1)]
    return np.concatenate(wide + [rng.uniform(*near[name], N_SAMPLES)])


def signed_pow_two_thirds_reference(x):
    return np.sign(x) * np.cbrt(x * x)  # x * x is far inside the 80-bit range


REFERENCES = {"exp": np.exp, "tanh": np.tanh, "signed_pow_two_thirds": signed_pow_two_thirds_reference, "log": np.log}
MAX_ULPS = {"exp": 1.0, "tanh": 1.5, "signed_pow_two_thirds": 1.6, "log": 1.0}


@pytest.mark.parametrize("name", list(REFERENCES))
def test_max_ulp_error(name):
    x = samples(name)
    errors = ulp_errors(elementwise(name)(x), REFERENCES[name](x.astype(LONG)))
    worst = int(np.argmax(errors))
    assert errors[worst] <= MAX_ULPS[name], f"{name}({x[worst]!r}): {errors[worst]:.3f} ulp"


@pytest.mark.parametrize(("name", "reference"), [("cos_2pi", np.cos), ("sin_2pi", np.sin)])
def test_turn_functions_absolute_error(name, reference):
    rng = np.random.default_rng(7)
    u = np.concatenate([rng.uniform(0.0, 1.0, N_SAMPLES), np.linspace(0.0, 1.0, 4097),
                        rng.uniform(-8.0, 8.0, N_SAMPLES)])
    errors = np.abs(elementwise(name)(u).astype(LONG) - reference(2 * PI_LONG * u.astype(LONG)))
    assert float(errors.max()) <= 2e-16


TINY = 5e-324
HUGE = 1.7976931348623157e308
EXACT = [
    ("exp", 0.0, 1.0), ("exp", -0.0, 1.0), ("exp", 1e-300, 1.0), ("exp", 709.79, math.inf),
    ("exp", 1000.0, math.inf), ("exp", math.inf, math.inf), ("exp", -745.13, TINY),
    ("exp", -745.14, 0.0), ("exp", -1000.0, 0.0), ("exp", -math.inf, 0.0),
    ("tanh", 0.0, 0.0), ("tanh", 1e-300, 1e-300), ("tanh", TINY, TINY), ("tanh", 19.1, 1.0),
    ("tanh", -19.1, -1.0), ("tanh", 1e300, 1.0), ("tanh", math.inf, 1.0), ("tanh", -math.inf, -1.0),
    ("signed_pow_two_thirds", 1.0, 1.0), ("signed_pow_two_thirds", 8.0, 4.0), ("signed_pow_two_thirds", -27.0, -9.0), ("signed_pow_two_thirds", 0.125, 0.25),
    ("signed_pow_two_thirds", 0.0, 0.0), ("signed_pow_two_thirds", TINY, 2.0**-716), ("signed_pow_two_thirds", math.inf, math.inf),
    ("signed_pow_two_thirds", -math.inf, -math.inf),
    ("log", 1.0, 0.0), ("log", 0.0, -math.inf), ("log", -0.0, -math.inf), ("log", math.inf, math.inf),
    ("cos_2pi", 0.0, 1.0), ("cos_2pi", 0.5, -1.0), ("cos_2pi", 1.0, 1.0),
    ("sin_2pi", 0.0, 0.0), ("sin_2pi", 0.25, 1.0), ("sin_2pi", 0.75, -1.0), ("sin_2pi", 1.0, 0.0),
]


@pytest.mark.parametrize(("name", "x", "expected"), EXACT)
def test_exact_values(name, x, expected):
    y = elementwise(name)(np.array([x]))[0]
    assert y == expected and math.copysign(1.0, y) == math.copysign(1.0, expected)


@pytest.mark.parametrize(("name", "x"), [("tanh", -0.0), ("signed_pow_two_thirds", -0.0)])
def test_negative_zero_keeps_its_sign(name, x):
    y = elementwise(name)(np.array([x]))[0]
    assert y == 0.0 and math.copysign(1.0, y) == -1.0


@pytest.mark.parametrize(("name", "x"), [(name, math.nan) for name in FUNCTIONS]
                         + [("log", -1.0), ("log", -TINY), ("log", -math.inf)])
def test_nan_results(name, x):
    assert math.isnan(elementwise(name)(np.array([x]))[0])


def test_tanh_saturates_and_is_odd():
    x = np.concatenate([np.geomspace(19.07, 1e300, 1000), np.linspace(-5.0, 5.0, 10001)])
    y = elementwise("tanh")(x)
    assert np.all(y[:1000] == 1.0)
    np.testing.assert_array_equal(elementwise("tanh")(-x), -y)


def test_tanh_at_the_switch_point():
    switch = 0.625
    x = np.array([np.nextafter(switch, 0.0), switch, np.nextafter(switch, 1.0)])
    x = np.concatenate([x, -x])
    assert ulp_errors(elementwise("tanh")(x), np.tanh(x.astype(LONG))).max() <= MAX_ULPS["tanh"]


def test_tanh_range_exp_has_exps_bits():
    """tanh's exp without clamps and with one scale factor equals exp bit for bit on [0, 44]."""
    rng = np.random.default_rng(13)
    x = np.concatenate([rng.uniform(0.0, 44.0, N_SAMPLES), np.linspace(0.0, 44.0, 100_001),
                        log_uniform(rng, -300, 1.64, signed=False), [0.0, 1.25, 44.0]])
    np.testing.assert_array_equal(elementwise("_exp_tanh_range")(x).view(np.int64),
                                  elementwise("exp")(x).view(np.int64))


def test_signed_pow_two_thirds_is_odd_and_nearly_exact_on_cubes():
    x = samples("signed_pow_two_thirds")
    np.testing.assert_array_equal(elementwise("signed_pow_two_thirds")(-x), -elementwise("signed_pow_two_thirds")(x))
    k = np.arange(1, 2**17, dtype=np.float64)  # k**3 < 2**51 is exact, and so is k**2
    y = elementwise("signed_pow_two_thirds")(k**3)
    assert np.mean(y == k * k) > 0.9 and ulp_errors(y, (k * k).astype(LONG)).max() <= MAX_ULPS["signed_pow_two_thirds"]
    # the subnormal prescale: the same cubes 2**-1050 lower give the same significands
    np.testing.assert_array_equal(elementwise("signed_pow_two_thirds")(-(k**3) * 2.0**-1050), -y * 2.0**-700)


def test_turn_functions_at_quarter_turns():
    assert np.all(np.abs(elementwise("cos_2pi")(np.array([0.25, 0.75]))) <= 2e-16)
    assert np.abs(elementwise("sin_2pi")(np.array([0.5]))[0]) == 0.0


def test_extremes_are_accurate():
    x = np.array([HUGE, 2.0**-1022, TINY, -HUGE, -(2.0**-1022)])
    for name in ("signed_pow_two_thirds", "tanh"):
        assert ulp_errors(elementwise(name)(x), REFERENCES[name](x.astype(LONG))).max() <= MAX_ULPS[name]
    positive = x[x > 0]
    assert ulp_errors(elementwise("log")(positive), np.log(positive.astype(LONG))).max() <= MAX_ULPS["log"]
    edges = np.array([709.782712893384, -708.3964185322641, 1.0, -1.0])
    assert ulp_errors(elementwise("exp")(edges), np.exp(edges.astype(LONG))).max() <= MAX_ULPS["exp"]


@pytest.mark.parametrize("name", FUNCTIONS)
def test_scalar_call_matches_lane_loop_bitwise(name):
    x = np.random.default_rng(11).uniform(0.0, 1.0, 257) if name.endswith("_2pi") else samples(name)[::1000]
    lane = elementwise(name)(x)
    one = np.array([scalar(name)(v) for v in x])
    np.testing.assert_array_equal(lane.view(np.int64), one.view(np.int64))


def vectorised(loop) -> bool:
    """Whether the compiled loop has vector double code and no math call (scalar or vector)."""
    loop(np.ones(4))
    llvm_ir = loop.inspect_llvm(loop.signatures[0])
    return VECTOR_DOUBLE.search(llvm_ir) is not None and MATH_CALL.search(llvm_ir) is None


@pytest.mark.parametrize("name", FUNCTIONS)
def test_lane_loop_vectorises(name):
    assert vectorised(elementwise(name))


def test_libm_loop_does_not_vectorise():
    assert not vectorised(libm_tanh_loop)
