"""The share of a series' power above a cut-off frequency, from the series
read in chunks: :func:`spacearm.metrics.chattering_hf` for runs too long to
hold.

The share is that of ``numpy.fft.rfft`` of the first ``m`` samples (``m``
the FFT length of :func:`spacearm.metrics.fast_length`), mean removed, as
:func:`spacearm.metrics.chattering_hf` computes it, but in memory of one
chunk and of the bins of the smaller band (below or above the cut-off:
``cutoff * duration`` bins, 50 per second of run at 50 Hz).  With
``W = exp(-2 pi i / m)`` and ``x`` the series less its mean, the rfft bins
are ``X_k = sum_n x_n W^(k n)``, k = 0 .. m // 2, and the low band
``k <= K`` those at or below the cut-off.

* The low-band bins are summed chunk by chunk (a chirp-z transform of each
  chunk, Bluestein's convolution with ``scipy.fft``, the chunk's start as a
  phase factor; every phase reduced exactly in integers before the
  exponential).
* The high-band power is not the total less the low band (the share of a
  smooth torque can be 1e-12: the difference would keep nothing), but the
  energy of the series less its low-band part: ``y = x - lp``, ``lp_n =
  (1/m) sum_{|k| <= K} X_k W^(-k n)`` (a second pass over the chunks, the
  same transform backwards); ``y`` holds exactly the bins above the
  cut-off, so by Parseval the rfft's high-band power is ``(m sum y^2 +
  X_{m/2}^2) / 2`` (the Nyquist term for even m), and the total ``(m sum x^2
  + X_0^2 + X_{m/2}^2) / 2``.  An error in the low bins moves ``lp`` inside
  the low band, orthogonal to ``y``: it reaches the high power only squared.
* When the high band is the smaller one (a cut-off near the Nyquist
  frequency), its bins are summed directly instead.

The result equals the in-memory FFT's to its rounding: 1e-15 .. 1e-12
relative for shares above 1e-10; up to 1e-11 (2e-23 absolute) for shares
near 1e-12, where the in-memory FFT itself is off the exact share (a
long-double FFT's) by up to 5e-12, and this by as much.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import scipy.fft

CHUNK = 1 << 16  # samples per chunk (more when the band has more bins)


class _Sum:
    """A running float sum that keeps the rounding error of every addition
    (Knuth's two-sum): the sum of many chunks' sums as if exact."""

    def __init__(self):
        self.hi = 0.0
        self.lo = 0.0

    def add(self, v: float) -> None:
        a, b = self.hi, float(v)
        s = a + b
        if math.isfinite(s):
            bv = s - a
            self.lo += (a - (s - bv)) + (b - bv)
        self.hi = s

    @property
    def value(self) -> float:
        """The sum (inf or NaN once a term or the sum is: as numpy's)."""
        return self.hi + self.lo if math.isfinite(self.hi) else self.hi


def _turn(a, b, m: int) -> np.ndarray:
    """exp(-i pi a b / m) for integers a, b (arrays or ints): a b reduced
    exactly modulo 2 m first (in int64, or in Python's integers when the
    product could overflow it), so the angle is within pi of 0."""
    a, b = np.asarray(a, dtype=np.int64), np.asarray(b, dtype=np.int64)
    top = max(int(np.abs(a).max(initial=1)), 1) * max(int(np.abs(b).max(initial=1)), 1)
    if top < 2 ** 62:
        r = (a * b) % (2 * m)
    else:
        r = np.asarray((a.astype(object) * b.astype(object)) % (2 * m), dtype=np.int64)
    r = np.where(r > m, r - 2 * m, r)
    return np.exp(-1j * np.pi * (r / m))


class _Chirp:
    """Z_q = sum_p a_p W^(p q), q = 0 .. count - 1, W = exp(-2 pi i / m), for
    inputs of a given length: Bluestein's p q = (p^2 + q^2 - (q - p)^2) / 2,
    a convolution with the chirp W^(-d^2 / 2) by FFT."""

    def __init__(self, m: int, length: int, count: int):
        self.m, self.length, self.count = m, length, count
        self.size = scipy.fft.next_fast_len(length + count - 1)
        d = np.arange(self.size, dtype=np.int64)
        d = np.where(d < count, d, d - self.size)          # lags -(length-1) .. count-1
        kernel = np.where((d > -length) & (d < count), np.conj(_turn(d, d, m)), 0.0)
        self.kernel = scipy.fft.fft(kernel)
        p, q = np.arange(length, dtype=np.int64), np.arange(count, dtype=np.int64)
        self.pre, self.post = _turn(p, p, m), _turn(q, q, m)

    def __call__(self, a: np.ndarray) -> np.ndarray:
        u = np.zeros(self.size, dtype=complex)
        u[:a.size] = a * self.pre[:a.size]
        conv = scipy.fft.ifft(scipy.fft.fft(u, overwrite_x=True) * self.kernel,
                              overwrite_x=True)
        return conv[:self.count] * self.post


def low_bins(cutoff: float, m: int, dt: float) -> int | None:
    """K: the bins k <= K of ``numpy.fft.rfftfreq(m, dt)`` are those at or
    below ``cutoff`` (-1: none; m // 2: all); None when they are not the
    first ones (a time step that is not finite and positive)."""
    half = m // 2
    if not m * dt > 0:
        return None
    val = 1.0 / (m * dt)                   # numpy.fft.rfftfreq's bin spacing
    if not (math.isfinite(val) and val > 0 and math.isfinite(cutoff)):
        return None
    est = cutoff / val
    k = -1 if est < 0 else int(min(est, half))
    while k + 1 <= half and float(k + 1) * val <= cutoff:
        k += 1
    while k >= 0 and float(k) * val > cutoff:
        k -= 1
    return k


def high_share(read: Callable[[int, int], np.ndarray], m: int, n: int, K: int,
               chunk: int | None = None) -> np.ndarray:
    """Per column, the share of the rfft power of the first ``m`` rows (mean
    removed) in the bins above ``K`` (those of :func:`low_bins`); ``read(a,
    b)`` returns rows a .. b-1, (b - a, n), and is called three times per
    chunk of ``chunk`` rows (default :data:`CHUNK`; more when the band has
    more bins).  0 where the power is 0 (as the in-memory share)."""
    half = m // 2
    low = K + 1 <= half - K                # sum the low band's bins (else the high band's)
    bins = 0 if K >= half else (K + 1 if low else half - K)
    step = max(int(CHUNK if chunk is None else chunk), bins, 1)
    spans = [(a, min(a + step, m)) for a in range(0, m, step)]

    def chunks():
        """(start, the chunk less the mean, (n, step), zero-padded past m)."""
        buf = np.zeros((n, step))
        for a, b in spans:
            buf[:, :b - a] = read(a, b).T
            buf[:, :b - a] -= mean[:, None]
            buf[:, b - a:] = 0.0
            yield a, buf

    cols = [_Sum() for _ in range(n)]
    for a, b in spans:
        part = read(a, b).sum(axis=0)
        for j in range(n):
            cols[j].add(part[j])
    mean = np.array([c.value / m for c in cols])
    X0, Xn, Sxx = ([_Sum() for _ in range(n)] for _ in range(3))
    X = np.zeros((n, bins), dtype=complex)
    k_lo = 0 if low else K + 1
    k = np.arange(k_lo, k_lo + bins, dtype=np.int64)
    if bins:
        fwd = _Chirp(m, step, bins)
        turn = _turn(2 * k_lo, np.arange(step, dtype=np.int64), m) if k_lo else None
    for a, xs in chunks():
        shift = _turn(2 * k, a, m) if bins else None
        for j in range(n):
            x = xs[j]
            X0[j].add(x.sum())
            Sxx[j].add((x * x).sum())
            if m % 2 == 0:
                Xn[j].add((1 - 2 * (a % 2)) * (x[0::2].sum() - x[1::2].sum()))
            if bins:
                X[j] += fwd(x * turn if k_lo else x) * shift
    Xn2 = np.array([v.value * v.value if m % 2 == 0 else 0.0 for v in Xn])
    power = (m * np.array([v.value for v in Sxx]) + np.array([v.value for v in X0]) ** 2
             + Xn2) / 2
    positive = power > 0
    if K < 0:
        return np.where(positive, 1.0, 0.0)
    if K >= half:
        return np.zeros(n)
    if low:
        # the series less its low band: the bins above K alone
        g = np.conj(X)
        g[:, 0] = [v.value / 2 for v in X0]          # lp = (2/m) Re sum_k X_k W^(-k n)
        bwd = _Chirp(m, bins, step)
        Syy = [_Sum() for _ in range(n)]
        for a, xs in chunks():
            shift = _turn(2 * k, a, m)
            size = min(step, m - a)
            for j in range(n):
                y = xs[j, :size] - (2.0 / m) * bwd(g[j] * shift)[:size].real
                Syy[j].add((y * y).sum())
        high = (m * np.array([v.value for v in Syy]) + Xn2) / 2
    else:
        high = np.sum(X.real ** 2 + X.imag ** 2, axis=1)
    return np.where(positive, high / np.where(positive, power, 1.0), 0.0)
