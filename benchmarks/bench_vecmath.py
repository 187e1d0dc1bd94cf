"""Benchmark: :mod:`ehadata.vecmath` against libm, ns per element in a compiled loop.

For each function, an ``njit(error_model="numpy")`` loop ``out[i] = f(a[i])`` over 10^6
float64 arguments (in the range the simulator uses) is timed with the vecmath function and
with the libm one (``math.exp``, ``math.tanh``, ``np.cbrt(x * x)`` with the sign of x,
``math.log``, ``math.cos(2 pi u)``, ``math.sin(2 pi u)``); the median of ``--repeats`` CPU
times (``time.process_time``: the other load of a shared machine distorts it less than wall
time) is printed per element, with the ratio libm / vecmath (> 1: vecmath is faster).
Compilation is done before timing.

    python benchmarks/bench_vecmath.py [--elements 1000000] [--repeats 5]
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import numba as nb
import numpy as np

from ehadata import vecmath


def elementwise(f):
    """An njit loop ``out[i] = f(a[i])``."""

    @nb.njit(error_model="numpy")
    def loop(a, out):
        for i in range(a.size):
            out[i] = f(a[i])

    return loop


@nb.njit(inline="always")
def libm_cos_2pi(u):
    return math.cos(2.0 * math.pi * u)


@nb.njit(inline="always")
def libm_sin_2pi(u):
    return math.sin(2.0 * math.pi * u)


@nb.njit(inline="always")
def libm_signed_pow_two_thirds(x):
    return math.copysign(np.cbrt(x * x), x)


def arguments(name: str, n: int, rng: np.random.Generator) -> np.ndarray:
    if name == "exp":
        return rng.uniform(-50.0, 50.0, n)
    if name == "tanh":
        return rng.uniform(-5.0, 5.0, n)
    if name == "signed_pow_two_thirds":
        return 10.0 ** rng.uniform(-10.0, 10.0, n) * rng.choice([-1.0, 1.0], n)
    if name == "log":
        return 10.0 ** rng.uniform(-10.0, 10.0, n)
    return rng.uniform(0.0, 1.0, n)


PAIRS = {
    "exp": (vecmath.exp, nb.njit(inline="always")(lambda x: math.exp(x))),
    "tanh": (vecmath.tanh, nb.njit(inline="always")(lambda x: math.tanh(x))),
    "signed_pow_two_thirds": (vecmath.signed_pow_two_thirds, libm_signed_pow_two_thirds),
    "log": (vecmath.log, nb.njit(inline="always")(lambda x: math.log(x))),
    "cos_2pi": (vecmath.cos_2pi, libm_cos_2pi),
    "sin_2pi": (vecmath.sin_2pi, libm_sin_2pi),
}


def time_per_element_ns(loop, a: np.ndarray, repeats: int) -> float:
    out = np.empty_like(a)
    loop(a, out)  # compile
    times = []
    for _ in range(repeats):
        t0 = time.process_time()
        loop(a, out)
        times.append(time.process_time() - t0)
    return statistics.median(times) / a.size * 1e9


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--elements", type=int, default=1_000_000)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    print(f"{'function':<10}{'vecmath ns':>12}{'libm ns':>10}{'libm/vecmath':>14}")
    for name, (ours, libm) in PAIRS.items():
        a = arguments(name, args.elements, rng)
        ours_ns = time_per_element_ns(elementwise(ours), a, args.repeats)
        libm_ns = time_per_element_ns(elementwise(libm), a, args.repeats)
        print(f"{name:<10}{ours_ns:>12.2f}{libm_ns:>10.2f}{libm_ns / ours_ns:>14.2f}")


if __name__ == "__main__":
    main()
