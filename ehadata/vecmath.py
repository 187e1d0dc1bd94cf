"""Branch-free exp, tanh, sgn(x) |x|^(2/3), log, cos(2 pi u) and sin(2 pi u) that LLVM can vectorise.

Why: the simulator's inner loops run many independent runs in lock-step ("lanes"), with the
innermost loop over lanes so that LLVM vectorises it (AVX-512 or AVX2). This numba/llvmlite
build has no SVML, so ``math.exp``, ``math.tanh``, ``math.log``, ``math.cos`` and ``np.cbrt``
stay scalar libm calls and stop the loop vectoriser. The functions here are plain arithmetic,
integer bit manipulation (through the two bit-cast intrinsics :func:`float_bits` and
:func:`bits_float`) and selects (``a if cond else b`` on values that are computed anyway, which
LLVM if-converts), with no loops and no calls, so a lane loop over them becomes vector code.
The scalar code paths call the same functions, so a scalar run and the same run in a lane of
a vectorised batch give the same bits (numba does not contract ``a * b + c`` into an FMA
without ``fastmath``, so both paths round every operation the same way).

Accuracy, measured against 80-bit ``np.longdouble`` references with the sampling of
``tests/test_vecmath.py`` (log-uniform magnitudes of both signs over the whole range, uniform
near the switch points) at 4 x 10^6 samples per range; 1 ulp is the spacing of doubles at the
exact result:

===========================  =========================================  ==============================
function                     domain                                     max error measured
===========================  =========================================  ==============================
``exp(x)``                   every double; inf above x = 709.78;        0.90 ulp; subnormal results
                             gradual underflow below x = -708.40 (no    (x < -708.40) 0.75 of their
                             flush), 0 below x = -745.14                spacing
``tanh(x)``                  every double; exactly +-1 for |x| > 19.06  1.31 ulp (just above the
                                                                        switch point |x| = 0.625),
                                                                        0.88 below it
``signed_pow_two_thirds(x)`` every double (subnormals prescaled)        1.55 ulp
``log(x)``                   x > 0 (subnormals prescaled);              0.92 ulp
                             log(+-0) = -inf, log(x < 0) = nan
``cos_2pi(u)``,              u in [0, 1]; also tested on [-8, 8]       1.5e-16 absolute
``sin_2pi(u)``
===========================  =========================================  ==============================

Every function returns nan for a nan argument, and is exact where the answer is a small
number: ``exp(0) = 1``, ``log(1) = 0``, ``cos_2pi(0) = 1``,
``cos_2pi(0.5) = -1``, ``sin_2pi(0.25) = 1``, ``sin_2pi(0.75) = -1``.

All functions are ``njit(inline="always", error_model="numpy")``: they are inlined into the
caller's numba IR, and the caller must also use ``error_model="numpy"`` for its loop to
vectorise (the Python error model puts a zero-division check, a branch, before every
division).
"""

from __future__ import annotations

import math
from fractions import Fraction

import numba as nb
from llvmlite import ir
from numba.core import types
from numba.core.extending import intrinsic

from ehadata import compilation  # noqa: F401  (interleaves the loops compiled below; see ehadata.compilation)

__all__ = ["float_bits", "bits_float", "exp", "tanh", "signed_pow_two_thirds", "log", "cos_2pi", "sin_2pi"]


@intrinsic
def float_bits(typingctx, x):
    """The IEEE-754 bits of the float64 ``x`` as an int64 (LLVM ``bitcast``, no instruction)."""
    if not isinstance(x, types.Float):
        return None

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.IntType(64))

    return types.int64(types.float64), codegen


@intrinsic
def bits_float(typingctx, i):
    """The float64 whose IEEE-754 bits are the int64 ``i`` (LLVM ``bitcast``, no instruction)."""
    if not isinstance(i, types.Integer):
        return None

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.DoubleType())

    return types.float64(types.int64), codegen


# IEEE-754 double layout
_ABS_MASK = 0x7FFF_FFFF_FFFF_FFFF
_SIGN_BIT = -0x8000_0000_0000_0000
_INF_BITS = 0x7FF0_0000_0000_0000
_MIN_NORMAL_BITS = 0x0010_0000_0000_0000
_EXP_BIAS = 1023
_TWO54 = 2.0**54
# x + 1.5 * 2**52 rounds x to the nearest integer n (ties to even) for |x| < 2**51, and the low
# bits of the sum's representation are n in two's complement: a branch-free round-to-integer.
_ROUND_MAGIC = 6755399441055744.0
_ROUND_MAGIC_BITS = 0x4338_0000_0000_0000

# ln 2 in two parts (fdlibm): ln2_hi has 32 significant bits, so n * ln2_hi is exact for |n| < 2**21
_LN2_HI = 6.93147180369123816490e-01
_LN2_LO = 1.90821492927058770002e-10
_INV_LN2 = 1.4426950408889634

# exp: clamp the argument where the result is already inf (710) or rounds to 0 (-750)
_EXP_ARG_MAX = 710.0
_EXP_ARG_MIN = -750.0
# exp(r) = 1 + r + r^2 q(r) on |r| <= ln2/2, q the Taylor series to r^11 (degree 13 in total):
# the first omitted term r^14/14! is below 4.3e-18 = 0.04 ulp
(_E2, _E3, _E4, _E5, _E6, _E7, _E8, _E9, _E10, _E11, _E12, _E13) = (
    float(Fraction(1, math.factorial(k))) for k in range(2, 14))

# tanh(|x|): Cephes rational |x| + |x| z P(z)/Q(z), z = x^2, below this |x|; 1 - 2/(e^2|x| + 1) above
_TANH_RATIONAL_MAX = 0.625
_TANH_P0 = -9.64399179425052238628e-1
_TANH_P1 = -9.92877231001918586564e1
_TANH_P2 = -1.61468768441708447952e3
_TANH_Q0 = 1.12811678491632931402e2
_TANH_Q1 = 2.23548839060100448583e3
_TANH_Q2 = 4.84406305325125486048e3
# |x| is clamped here: 2/(e^44 + 1) < 2**-54, so 1 - 2/(e^2|x| + 1) is exactly 1 from |x| = 19.06 on
_TANH_ARG_MAX = 22.0

# signed_pow_two_thirds: |x|^(-1/3) guessed from the bits, refined by the series of (1 - e)^(-1/3)
_RCBRT_HI = 0x553E_F0FE  # high word 4/3 * 0x3FF0_0000 lowered to the minimax guess: error <= 3.43 %
_THIRD_MUL = 0x5555_5556  # (n * _THIRD_MUL) >> 32 == n // 3 for 0 <= n < 2**31
_TWO18 = 2.0**18          # (2**54)^(-1/3): undoes the subnormal prescale in |x|^(-1/3)
_RC1 = 1.0 / 3.0          # (1 - e)^(-1/3) = 1 + e/3 + 2 e^2/9 + 14 e^3/81 + 35 e^4/243 + ...
_RC2 = 2.0 / 9.0
_RC3 = 14.0 / 81.0
_RC4 = 35.0 / 243.0

# log (fdlibm e_log.c): log(1 + f) = f - hfsq + s (hfsq + R(s^2)), s = f/(2 + f), with
# |R - (2/3 s^2 + 2/5 s^4 + ...)| < 2**-58.45 on sqrt(2)/2 <= 1 + f < sqrt(2)
_LG1 = 6.666666666666735130e-01
_LG2 = 3.999999999940941908e-01
_LG3 = 2.857142874366239149e-01
_LG4 = 2.222219843214978396e-01
_LG5 = 1.818357216161805012e-01
_LG6 = 1.531383769920937332e-01
_LG7 = 1.479819860511658591e-01

# cos_2pi: with r = 4u - round(4u) in [-1/2, 1/2], cos(pi r/2) and sin(pi r/2) are Taylor series
# in r (to r^16 and r^17: the first omitted terms are below 2.1e-18 and 8.1e-20)
_PI = Fraction("3.14159265358979323846264338327950288419716939937510582097494459230781640628")
_QUARTER_TURN_RAD = _PI / 2
(_C0, _C2, _C4, _C6, _C8, _C10, _C12, _C14, _C16) = (
    float((-1) ** k * _QUARTER_TURN_RAD ** (2 * k) / math.factorial(2 * k)) for k in range(9))
(_S1, _S3, _S5, _S7, _S9, _S11, _S13, _S15, _S17) = (
    float((-1) ** k * _QUARTER_TURN_RAD ** (2 * k + 1) / math.factorial(2 * k + 1)) for k in range(9))
_S1_LO = float(_QUARTER_TURN_RAD - Fraction(_S1))  # pi/2 - fl(pi/2), 6.1e-17

_NAN = math.nan
_INF = math.inf


@nb.njit(cache=True, inline="always", error_model="numpy")
def _int_to_float(k):
    """``float(k)`` for ``|k| < 2**51`` by the rounding-magic bits (vectorises without AVX-512DQ)."""
    return bits_float(k + _ROUND_MAGIC_BITS) - _ROUND_MAGIC


@nb.njit(cache=True, inline="always", error_model="numpy")
def _pow2(n):
    """``2.0**n`` for integer ``-1022 <= n <= 1023``, built from its exponent bits."""
    return bits_float((n + _EXP_BIAS) << 52)


@nb.njit(cache=True, inline="always", error_model="numpy")
def exp(x):
    """e**x for every double, branch-free; max error 0.90 ulp (measured).

    Cody-Waite reduction ``x = n ln2 + r``, ``n = round(x / ln2)``, ``|r| <= ln2/2`` with
    ``ln2`` in two parts (``x - n ln2_hi`` is exact), ``e**r = 1 + (hi + (r^2 q(r) - lo))``
    with ``r = hi - lo`` and ``q`` a Taylor series evaluated by Estrin's scheme (pairs, then
    powers r^2, r^4, r^8: a dependency chain of 11 operations from r instead of Horner's 26, which
    matters because the friction ``tanh`` of every RK4 stage waits for it; Estrin since 0.3.0,
    Horner measured 0.83-0.88 ulp), and ``e**x = 2**n1 (2**n2 e**r)``,
    ``n1 = floor(n/2)``, ``n2 = n - n1``, so that both scale factors are normal doubles and
    results below the normal range underflow gradually (one rounding of the already rounded
    ``2**n2 e**r``). x > 709.78 gives inf, x < -745.14 gives 0, nan gives nan.
    """
    xc = _EXP_ARG_MAX if x > _EXP_ARG_MAX else x  # nan passes both clamps
    xc = _EXP_ARG_MIN if xc < _EXP_ARG_MIN else xc
    shifted = xc * _INV_LN2 + _ROUND_MAGIC
    n_float = shifted - _ROUND_MAGIC
    n = float_bits(shifted) - _ROUND_MAGIC_BITS
    hi = xc - n_float * _LN2_HI
    lo = n_float * _LN2_LO
    r = hi - lo
    r2 = r * r
    r4 = r2 * r2
    q = ((_E2 + r * _E3) + r2 * (_E4 + r * _E5)) + r4 * ((_E6 + r * _E7) + r2 * (_E8 + r * _E9)) \
        + (r4 * r4) * ((_E10 + r * _E11) + r2 * (_E12 + r * _E13))
    exp_r = 1.0 + (hi + (r2 * q - lo))
    n1 = n >> 1
    return exp_r * _pow2(n - n1) * _pow2(n1)


@nb.njit(cache=True, inline="always", error_model="numpy")
def _exp_tanh_range(x):
    """:func:`exp` for ``0 <= x <= 2 * 22`` (the arguments :func:`tanh` passes), with the same bits:
    there neither of exp's clamps acts and ``2**n`` (``n <= 64``) is one normal scale factor, so
    the clamps and the split of ``2**n`` into two factors (for gradual underflow) are left out."""
    shifted = x * _INV_LN2 + _ROUND_MAGIC
    n_float = shifted - _ROUND_MAGIC
    n = float_bits(shifted) - _ROUND_MAGIC_BITS
    hi = x - n_float * _LN2_HI
    lo = n_float * _LN2_LO
    r = hi - lo
    r2 = r * r
    r4 = r2 * r2
    q = ((_E2 + r * _E3) + r2 * (_E4 + r * _E5)) + r4 * ((_E6 + r * _E7) + r2 * (_E8 + r * _E9)) \
        + (r4 * r4) * ((_E10 + r * _E11) + r2 * (_E12 + r * _E13))
    return (1.0 + (hi + (r2 * q - lo))) * _pow2(n)


@nb.njit(cache=True, inline="always", error_model="numpy")
def tanh(x):
    """Hyperbolic tangent for every double, branch-free; max error 1.31 ulp (measured).

    ``sign(x)`` times, for ``|x| < 0.625``, the Cephes rational ``|x| + |x| z P(z)/Q(z)``,
    ``z = x^2``, and otherwise ``1 - 2/(e**(2|x|) + 1)`` with :func:`exp` (evaluated by
    :func:`_exp_tanh_range`, which gives exp's bits on tanh's clamped arguments with fewer
    operations). Both sides share one division (the numerator and denominator are selected before
    it). Odd, ``tanh(-0) = -0``, exactly +-1 for ``|x| > 19.06``, nan gives nan.
    """
    a = abs(x)
    a = _TANH_ARG_MAX if a > _TANH_ARG_MAX else a  # nan passes
    rational = a < _TANH_RATIONAL_MAX
    z = x * x
    p = (_TANH_P0 * z + _TANH_P1) * z + _TANH_P2
    q = ((z + _TANH_Q0) * z + _TANH_Q1) * z + _TANH_Q2
    e2a = _exp_tanh_range(a + a)
    numerator = a * z * p if rational else 2.0
    denominator = q if rational else e2a + 1.0
    ratio = numerator / denominator
    return math.copysign(a + ratio if rational else 1.0 - ratio, x)


@nb.njit(cache=True, inline="always", error_model="numpy")
def signed_pow_two_thirds(x):
    """``sgn(x) |x|^(2/3) = x |x|^(-1/3)`` for every double, branch-free and without a
    division; max error 1.55 ulp (measured). The SOED's first term (4.11).

    ``r`` guesses ``|x|^(-1/3)`` from the high word of ``|x|``'s bits (a third of it subtracted
    from a constant, within 3.43 %; subnormal ``|x|`` are scaled by 2**54 for it, and ``r`` back
    by 2**18). With ``e = 1 - |x| r^3``, one step ``r (1 - e)^(-1/3)`` by the series to ``e^4``
    leaves 1.2e-6, and the last step, to ``e^2``, is applied to ``y = x r``. Three
    multiply-add chains instead of fdlibm's cube root (three divisions), which shortened the
    SOED sub-step by 20 % (4.8 to 3.9 ns per run and sub-step in a lane loop); the cube root of
    ``x^2`` it replaces (0.3.0) had 0.84 ulp and underflowed for ``|x| < 1.5e-154``.
    Odd (``f(-x) = -f(x)`` exactly), ``f(+-0) = +-0``, ``f(+-inf) = +-inf``, nan gives nan.
    """
    a = abs(x)
    subnormal = float_bits(a) < _MIN_NORMAL_BITS
    s = a * _TWO54 if subnormal else a
    r = bits_float((_RCBRT_HI - (((float_bits(s) >> 32) * _THIRD_MUL) >> 32)) << 32)
    e = 1.0 - (s * r) * (r * r)
    e2 = e * e
    r = r * ((1.0 + e * _RC1) + e2 * ((_RC2 + e * _RC3) + e2 * _RC4))
    e = 1.0 - (s * r) * (r * r)
    y = x * (r * _TWO18 if subnormal else r)
    y = y + y * (e * (_RC1 + e * _RC2))
    return y if (a > 0.0) & (a < _INF) else x


@nb.njit(cache=True, inline="always", error_model="numpy")
def log(x):
    """Natural logarithm, branch-free; max error 0.92 ulp (measured; fdlibm's bound is < 1 ulp).

    fdlibm ``e_log.c``: ``x = 2**k (1 + f)`` with ``sqrt(2)/2 <= 1 + f < sqrt(2)`` from the
    bits (subnormal ``x`` are scaled by 2**54 first), ``log(1 + f)`` from the atanh series in
    ``s = f/(2 + f)``, ``log x = k ln2_hi - ((hfsq - (s (hfsq + R) + k ln2_lo)) - f)``.
    ``log(1) = 0``, ``log(+-0) = -inf``, ``log(inf) = inf``, ``log(x < 0) = nan``, nan gives nan.
    """
    subnormal = float_bits(x) < _MIN_NORMAL_BITS
    bits = float_bits(x * _TWO54 if subnormal else x)
    k = (-_EXP_BIAS - 54 if subnormal else -_EXP_BIAS) + (bits >> 52)
    high = (bits >> 32) & 0x000F_FFFF
    i = (high + 0x95F64) & 0x0010_0000  # 1 + f >= sqrt(2) in x's mantissa: halve it
    m = bits_float(((high | (i ^ 0x3FF0_0000)) << 32) | (bits & 0xFFFF_FFFF))
    k = k + (i >> 20)
    f = m - 1.0
    s = f / (2.0 + f)
    dk = _int_to_float(k)
    z = s * s
    w = z * z
    t1 = w * (_LG2 + w * (_LG4 + w * _LG6))
    t2 = z * (_LG1 + w * (_LG3 + w * (_LG5 + w * _LG7)))
    big_r = t2 + t1
    hfsq = 0.5 * f * f
    log_hfsq = dk * _LN2_HI - ((hfsq - (s * (hfsq + big_r) + dk * _LN2_LO)) - f)
    log_plain = dk * _LN2_HI - ((s * (f - big_r) - dk * _LN2_LO) - f)
    y = log_hfsq if ((high - 0x6147A) | (0x6B851 - high)) > 0 else log_plain
    y = x + x if (float_bits(x) & _ABS_MASK) >= _INF_BITS else y
    y = -_INF if x == 0.0 else y
    return _NAN if x < 0.0 else y


@nb.njit(cache=True, inline="always", error_model="numpy")
def _quarter_turns(u):
    """``4u = q + r`` with ``q = round(4u)`` quarter turns and ``|r| <= 1/2`` (both exact for
    ``|u| < 2**49``); returns the bits holding ``q`` (its low two bits are ``q mod 4``) and
    ``cos(pi r/2)``, ``sin(pi r/2)`` by Taylor series in ``r`` (the powers of pi/2 are in the
    coefficients, so no rounded angle is formed)."""
    v = 4.0 * u
    shifted = v + _ROUND_MAGIC
    q = float_bits(shifted)
    r = v - (shifted - _ROUND_MAGIC)
    r2 = r * r
    cos_r = _C0 + r2 * (_C2 + r2 * (_C4 + r2 * (_C6 + r2 * (_C8 + r2 * (_C10 + r2 * (
        _C12 + r2 * (_C14 + r2 * _C16)))))))
    sin_r = r * _S1 + r * (_S1_LO + r2 * (_S3 + r2 * (_S5 + r2 * (_S7 + r2 * (_S9 + r2 * (
        _S11 + r2 * (_S13 + r2 * (_S15 + r2 * _S17))))))))
    return q, cos_r, sin_r


@nb.njit(cache=True, inline="always", error_model="numpy")
def cos_2pi(u):
    """cos(2 pi u), branch-free, for u in [0, 1] (Box-Muller); max absolute error 1.5e-16.

    ``cos(q pi/2 + r pi/2)`` is ``+-cos(pi r/2)`` or ``+-sin(pi r/2)`` by ``q mod 4``
    (:func:`_quarter_turns`). Exact for ``u = 0, 1/2, 1``. The reduction is exact for any
    ``|u| < 2**49``, so the accuracy holds there too (tested on [-8, 8]).
    """
    q, cos_r, sin_r = _quarter_turns(u)
    value = sin_r if (q & 1) != 0 else cos_r
    return -value if ((q + 1) & 2) != 0 else value


@nb.njit(cache=True, inline="always", error_model="numpy")
def sin_2pi(u):
    """sin(2 pi u), as :func:`cos_2pi` (the same reduction and series, so a caller of both
    computes them once); exact for ``u = 0, 1/4, 3/4, 1`` and zero, of either sign, at 1/2."""
    q, cos_r, sin_r = _quarter_turns(u)
    value = cos_r if (q & 1) != 0 else sin_r
    return -value if (q & 2) != 0 else value
