"""tanh, and sin and cos on [-1, 1], without libm calls, for compiled loops that LLVM
can vectorise.

glibc's ``tanh`` is an opaque call (about 20 ns on this machine), so a loop of
``math.tanh`` stays scalar; NSMCTC calls it 22 times per control step on the
paper's arm, most of its cost.  :func:`tanh` is straight-line arithmetic
(multiplications, additions, comparisons, one division, ``copysign``), which
LLVM turns into SIMD code when it is called in a loop.

Method, for ``a = |x|``:

* ``a`` is clamped to 20 (``tanh(a)`` rounds to 1.0 for ``a > 19.07``; inf
  gives 1, nan stays nan because the clamp compares with ``>``);
* ``z = 2 a = k ln2 + r`` with ``k = round(z / ln2)`` (the ``1.5 * 2**52``
  rounding trick, exact for ``|z| < 2**51``) and ``|r| <= ln2 / 2``,
  with a two-part ln2 (Cody and Waite: the high part has 32 trailing zero
  bits, so ``k * LN2_HI`` is exact);
* ``expm1(r)`` by its Taylor polynomial to degree 13 (truncation below
  1e-17 relative at ``|r| = ln2/2``), by Estrin's scheme (a dependency chain
  of 4 multiply-adds instead of Horner's 12: one step's tanh calls are in
  series, so their latency is the controller's cost);
* ``2**k`` (0 <= k <= 58) built exactly from its bits (``k + 1023`` shifted over
  the 52-bit mantissa, bit cast to a double: no ``ldexp`` call);
* ``u = expm1(z) = 2**k * expm1(r) + (2**k - 1)`` (both parts exact for
  k <= 53: one rounding), ``tanh(a) = u / (u + 2)``: a relative error of u
  reaches tanh multiplied by ``2 / (u + 2) <= 1``, so there is no
  cancellation anywhere, even for tiny and subnormal x (``u / 2``);
* the sign by ``copysign(t, x)``: ``tanh(-0.0) = -0.0``.

Its error against ``math.tanh`` (glibc, itself within 1 ulp of the true
value) is measured by ``tests/test_fastmath.py`` over dense grids of the whole
range: at most :data:`MAX_ULP` units in the last place.  It uses no fused
multiply-add (numba compiles without ``fastmath``), so it gives the same bits
scalar and vectorised.
"""

from __future__ import annotations

import math

from llvmlite import ir
from numba import types
from numba.extending import intrinsic

from spacearm._jit import jit

# the largest difference from math.tanh, in ulps of math.tanh's result, over the
# grids of tests/test_fastmath.py (their assertion)
MAX_ULP = 4

A_MAX = 20.0                       # tanh(a) == 1.0 in double for a > 19.07
INV_LN2 = 1.4426950408889634       # 1 / ln 2
LN2_HI = 6.93147180369123816490e-01   # ln 2, high part (32 trailing zero bits)
LN2_LO = 1.90821492927058770002e-10   # ln 2 - LN2_HI
ROUND = 6755399441055744.0         # 1.5 * 2**52: (v + ROUND) - ROUND rounds v to an integer
K_MAX = 64.0                       # above (never, but nan): k = 0
EXP_BIAS = 1023                    # IEEE double: 2**k has the biased exponent k + 1023
MANT_BITS = 52                     # ... in the bits above the 52-bit mantissa
# 1/n! for n = 2 .. 13: expm1(r) = r + r^2 (C2 + r C3 + ... + r^11 C13)
C2 = 1.0 / 2.0
C3 = 1.0 / 6.0
C4 = 1.0 / 24.0
C5 = 1.0 / 120.0
C6 = 1.0 / 720.0
C7 = 1.0 / 5040.0
C8 = 1.0 / 40320.0
C9 = 1.0 / 362880.0
C10 = 1.0 / 3628800.0
C11 = 1.0 / 39916800.0
C12 = 1.0 / 479001600.0
C13 = 1.0 / 6227020800.0


@intrinsic
def _pow2(typingctx, k):
    """2.0**k for an integer 0 <= k <= 1023, from its bits: the biased exponent
    ``k + 1023`` shifted over the mantissa, reinterpreted as a double (a bit cast,
    which LLVM vectorises; ``math.ldexp`` is a libm call)."""
    if not isinstance(k, types.Integer):
        return None

    def codegen(context, builder, signature, args):
        i64 = ir.IntType(64)
        kk = context.cast(builder, args[0], signature.args[0], types.int64)
        bits = builder.shl(builder.add(kk, ir.Constant(i64, EXP_BIAS)),
                           ir.Constant(i64, MANT_BITS))
        return builder.bitcast(bits, ir.DoubleType())

    return types.float64(k), codegen


@jit(inline="always")
def tanh(x):
    """tanh(x) within MAX_ULP ulps of ``math.tanh``, vectorisable (no libm call)."""
    a = abs(x)
    a = A_MAX if a > A_MAX else a
    z = a + a
    k = (z * INV_LN2 + ROUND) - ROUND          # round(z / ln 2), 0 <= k <= 58
    k = k if k <= K_MAX else 0.0               # nan: any k (the result is nan)
    r = (z - k * LN2_HI) - k * LN2_LO          # |r| <= ln2 / 2
    # expm1(r) - r = r^2 q(r), q of degree 11 by Estrin's scheme (a short
    # dependency chain: the latency of the step, not the count of flops, is its cost)
    r2 = r * r
    r4 = r2 * r2
    r8 = r4 * r4
    q01 = C2 + C3 * r
    q23 = C4 + C5 * r
    q45 = C6 + C7 * r
    q67 = C8 + C9 * r
    q89 = C10 + C11 * r
    qab = C12 + C13 * r
    q03 = q01 + q23 * r2
    q47 = q45 + q67 * r2
    q8b = q89 + qab * r2
    q = (q03 + q47 * r4) + q8b * r8
    p = r + r2 * q                             # expm1(r)
    f = _pow2(int(k))                          # 2**k exactly
    u = f * p + (f - 1.0)                      # expm1(z)
    return math.copysign(u / (u + 2.0), x)


# sin and cos on |x| <= 1 (NSMCTC's s = tanh(y)): Taylor to degree 19 and 20, in x^2
# (truncation below 2e-20 at |x| = 1; no range reduction)
S3, S5, S7, S9 = -1.0 / 6.0, 1.0 / 120.0, -1.0 / 5040.0, 1.0 / 362880.0
S11, S13 = -1.0 / 39916800.0, 1.0 / 6227020800.0
S15, S17 = -1.0 / 1307674368000.0, 1.0 / 355687428096000.0
S19 = -1.0 / 121645100408832000.0
K2, K4, K6, K8 = -1.0 / 2.0, 1.0 / 24.0, -1.0 / 720.0, 1.0 / 40320.0
K10, K12 = -1.0 / 3628800.0, 1.0 / 479001600.0
K14, K16 = -1.0 / 87178291200.0, 1.0 / 20922789888000.0
K18, K20 = -1.0 / 6402373705728000.0, 1.0 / 2432902008176640000.0
# the largest difference from math.sin / math.cos on [-1, 1], in ulps (tests/test_fastmath.py)
MAX_ULP_SINCOS = 2


@jit(inline="always")
def sin1(x):
    """sin(x) for |x| <= 1, within MAX_ULP_SINCOS ulps of ``math.sin`` (Estrin in x^2)."""
    w = x * x
    w2 = w * w
    w4 = w2 * w2
    w8 = w4 * w4
    p0 = S3 + S5 * w
    p1 = S7 + S9 * w
    p2 = S11 + S13 * w
    p3 = S15 + S17 * w
    p = ((p0 + p1 * w2) + (p2 + p3 * w2) * w4) + S19 * w8
    return math.copysign(x + (x * w) * p, x)      # sin(-0.0) = -0.0


@jit(inline="always")
def cos1(x):
    """cos(x) for |x| <= 1, within MAX_ULP_SINCOS ulps of ``math.cos`` (Estrin in x^2)."""
    w = x * x
    w2 = w * w
    w4 = w2 * w2
    w8 = w4 * w4
    p0 = K2 + K4 * w
    p1 = K6 + K8 * w
    p2 = K10 + K12 * w
    p3 = K14 + K16 * w
    p4 = K18 + K20 * w
    p = ((p0 + p1 * w2) + (p2 + p3 * w2) * w4) + p4 * w8
    return 1.0 + w * p


@jit
def sin1_array(x, out):
    for i in range(x.shape[0]):
        out[i] = sin1(x[i])


@jit
def cos1_array(x, out):
    for i in range(x.shape[0]):
        out[i] = cos1(x[i])


@jit
def libm_sin_array(x, out):
    for i in range(x.shape[0]):
        out[i] = math.sin(x[i])


@jit
def libm_cos_array(x, out):
    for i in range(x.shape[0]):
        out[i] = math.cos(x[i])


@jit
def tanh_array(x, out):
    """``out[i] = tanh(x[i])``: the compiled function, for tests and benchmarks."""
    for i in range(x.shape[0]):
        out[i] = tanh(x[i])


@jit
def libm_tanh_array(x, out):
    """``out[i] = math.tanh(x[i])`` in compiled code, for comparison."""
    for i in range(x.shape[0]):
        out[i] = math.tanh(x[i])


# ---- sin and cos of any moderate argument: Cody-Waite reduction by pi/2
#
# x = k pi/2 + r with k = round(x 2/pi) and |r| <= pi/4 (a hair more after the
# rounding of x 2/pi), pi/2 in three parts: PIO2_1 and PIO2_2 have 33
# significant bits (k PIO2_1 and k PIO2_2 are exact for |k| < 2**20, and
# x - k PIO2_1 is exact by Sterbenz's lemma), PIO2_3 is the next 53 bits; the
# three carry pi/2 to 1e-37.  Then sin r and cos r by the polynomials of sin1
# and cos1 (their Taylor truncation at |r| = pi/4 is below 1e-21 relative),
# the quadrant k mod 4 swapping them and their signs.  Above SINCOS_MAX (and
# for inf and nan) glibc's sin and cos are called: the reduction's absolute
# error grows with k, and no plant angle or disturbance phase gets there.
TWO_OVER_PI = 0.6366197723675814          # 2 / pi
PIO2_1 = 1.5707963267341256               # pi/2 to 33 bits
PIO2_2 = 6.077100506303966e-11            # the next 33 bits
PIO2_3 = 2.0222662487959506e-21           # the next 53 bits
SINCOS_MAX = 32768.0                      # |x| above: glibc (k < 2**15)
# the largest difference from math.sin / math.cos for |x| <= SINCOS_MAX, in ulps of
# glibc's result (tests/test_fastmath.py: dense grids and the doubles nearest to
# every multiple of pi/2 below SINCOS_MAX, where the reduction cancels most)
MAX_ULP_SINCOS_ANY = 2


@jit(inline="always")
def sincos(x):
    """``(sin x, cos x)`` within MAX_ULP_SINCOS_ANY ulps of glibc's, no libm call
    for |x| <= SINCOS_MAX (|x| <= 1: sin1 and cos1 directly; beyond, Cody-Waite
    reduction, then their polynomials)."""
    a = abs(x)
    if a <= 1.0:                               # no reduction needed
        return sin1(x), cos1(x)
    if not a <= SINCOS_MAX:                    # huge, inf, nan
        return math.sin(x), math.cos(x)
    k = (x * TWO_OVER_PI + ROUND) - ROUND      # round(x 2/pi)
    r = ((x - k * PIO2_1) - k * PIO2_2) - k * PIO2_3
    s = sin1(r)
    c = cos1(r)
    n = int(k)
    # the quadrant by selects, not branches (LLVM: blends; a branch on n & 3
    # mispredicts when the angle crosses quadrants often)
    sn = c if n & 1 else s
    cs = s if n & 1 else c
    sn = -sn if n & 2 else sn
    cs = -cs if (n + 1) & 2 else cs
    return sn, cs


@jit(inline="always")
def sin(x):
    """sin x within MAX_ULP_SINCOS_ANY ulps of ``math.sin`` (:func:`sincos`; LLVM drops
    the unused cosine)."""
    s, _ = sincos(x)
    return s


@jit(inline="always")
def cos(x):
    """cos x within MAX_ULP_SINCOS_ANY ulps of ``math.cos`` (:func:`sincos`)."""
    _, c = sincos(x)
    return c


@jit
def sincos_array(x, s, c):
    """``s[i], c[i] = sincos(x[i])``: the compiled function, for tests and benchmarks."""
    for i in range(x.shape[0]):
        s[i], c[i] = sincos(x[i])


# ---- sin and cos of x + d from those of x, for a small d (the stages of an RK4 step:
# the angle moves by h q' from the step's start).  sin(x + d) = s cos d + c sin d and
# cos(x + d) = c cos d - s sin d with sin d, cos d by short Taylor polynomials: for
# |d| <= SHIFT_MAX the first omitted terms, d^11 / 11! and d^10 / 10!, are below 3e-19
# relative.  This is sin and cos of the exact sum x + d, not of its rounding fl(x + d),
# which is what sin(x + d) evaluates: against the exact sum (mpmath, 40 000 random x
# in [-4, 4], |d| <= SHIFT_MAX) the shift is within 6 ulps where |result| >= 1/64
# (98.5 % within 1), glibc's sin and cos of fl(x + d) within 65 (the rounding of the
# sum moves the angle by up to half an ulp of x, i.e. many ulps of a small result).
SHIFT_MAX = 0.0625                        # |d| above: sincos(x + d)
# the largest error of sincos_shift(x, sincos(x), d) against sin and cos of the exact
# x + d (mpmath), in ulps of the result, where |result| >= 1/64 (tests/test_fastmath.py)
MAX_ULP_SHIFT = 6


@jit(inline="always")
def sincos_shift(x, s, c, d):
    """``(sin(x + d), cos(x + d))`` from ``s, c = sincos(x)`` in a few multiply-adds
    for |d| <= SHIFT_MAX (else :func:`sincos` of the rounded sum)."""
    if not abs(d) <= SHIFT_MAX:
        return sincos(x + d)
    w = d * d
    w2 = w * w
    sd = d + (d * w) * ((S3 + S5 * w) + (S7 + S9 * w) * w2)
    cd = 1.0 + w * ((K2 + K4 * w) + (K6 + K8 * w) * w2)
    return s * cd + c * sd, c * cd - s * sd


@jit
def sincos_shift_array(x, d, s, c):
    """``s[i], c[i] = sincos_shift(x[i], *sincos(x[i]), d[i])`` (tests, benchmarks)."""
    for i in range(x.shape[0]):
        s0, c0 = sincos(x[i])
        s[i], c[i] = sincos_shift(x[i], s0, c0, d[i])
