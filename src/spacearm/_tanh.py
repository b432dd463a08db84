"""A tanh without libm calls, for compiled loops that LLVM can vectorise.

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
  1e-17 relative at ``|r| = ln2/2``), in Horner form;
* ``2**k`` (0 <= k <= 58) built exactly from the bits of k by six selected
  multiplications by 2**32, 2**16, ..., 2 (no ``ldexp``, no bit casts);
* ``u = expm1(z) = 2**k * expm1(r) + (2**k - 1)`` (both parts exact for
  k <= 53: one rounding), ``tanh(a) = u / (u + 2)``: a relative error of u
  reaches tanh multiplied by ``2 / (u + 2) <= 1``, so there is no
  cancellation anywhere, even for tiny and subnormal x (``u / 2``);
* the sign by ``copysign(t, x)``: ``tanh(-0.0) = -0.0``.

Its error against ``math.tanh`` (glibc, itself within 1 ulp of the true
value) is measured by ``tests/test_tanh.py`` over dense grids of the whole
range: at most :data:`MAX_ULP` units in the last place.  It uses no fused
multiply-add (numba compiles without ``fastmath``), so it gives the same bits
scalar and vectorised.
"""

from __future__ import annotations

import math

from spacearm._jit import jit

# the largest difference from math.tanh, in ulps of math.tanh's result, over the
# grids of tests/test_tanh.py (their assertion)
MAX_ULP = 4

A_MAX = 20.0                       # tanh(a) == 1.0 in double for a > 19.07
INV_LN2 = 1.4426950408889634       # 1 / ln 2
LN2_HI = 6.93147180369123816490e-01   # ln 2, high part (32 trailing zero bits)
LN2_LO = 1.90821492927058770002e-10   # ln 2 - LN2_HI
ROUND = 6755399441055744.0         # 1.5 * 2**52: (v + ROUND) - ROUND rounds v to an integer
# 1/n! for n = 2 .. 13: expm1(r) = r + r^2 (C2 + r (C3 + ... + r C13))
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
C14 = 1.0 / 87178291200.0
C15 = 1.0 / 1307674368000.0
C16 = 1.0 / 20922789888000.0
C17 = 1.0 / 355687428096000.0
C18 = 1.0 / 6402373705728000.0
C19 = 1.0 / 121645100408832000.0
Z_SMALL = 1.0     # below: k = 0 and |r| = z < 1 (no cancellation in u)
# 2**k from the bits of k
B32, P32 = 32.0, 4294967296.0
B16, P16 = 16.0, 65536.0
B8, P8 = 8.0, 256.0
B4, P4 = 4.0, 16.0
B2, P2 = 2.0, 4.0
B1, P1 = 1.0, 2.0


@jit(inline="always")
def _pow2_bit(f, b, bit, power):
    """One bit of 2**b: ``(f * power, b - bit)`` if ``b >= bit``, else ``(f, b)``."""
    take = b >= bit
    return f * (power if take else 1.0), b - (bit if take else 0.0)


@jit(inline="always")
def tanh(x):
    """tanh(x) within MAX_ULP ulps of ``math.tanh``, vectorisable (no libm call)."""
    a = abs(x)
    a = A_MAX if a > A_MAX else a
    z = a + a
    k = (z * INV_LN2 + ROUND) - ROUND          # round(z / ln 2), 0 <= k <= 58
    k = 0.0 if z < Z_SMALL else k
    r = (z - k * LN2_HI) - k * LN2_LO          # |r| <= ln2 / 2
    q = C19
    q = q * r + C18
    q = q * r + C17
    q = q * r + C16
    q = q * r + C15
    q = q * r + C14
    q = q * r + C13
    q = q * r + C12
    q = q * r + C11
    q = q * r + C10
    q = q * r + C9
    q = q * r + C8
    q = q * r + C7
    q = q * r + C6
    q = q * r + C5
    q = q * r + C4
    q = q * r + C3
    q = q * r + C2
    p = r + (r * r) * q                        # expm1(r)
    f, b = _pow2_bit(1.0, k, B32, P32)
    f, b = _pow2_bit(f, b, B16, P16)
    f, b = _pow2_bit(f, b, B8, P8)
    f, b = _pow2_bit(f, b, B4, P4)
    f, b = _pow2_bit(f, b, B2, P2)
    f, b = _pow2_bit(f, b, B1, P1)             # f = 2**k exactly
    u = f * p + (f - 1.0)                      # expm1(z)
    return math.copysign(u / (u + 2.0), x)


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
