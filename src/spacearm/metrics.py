"""Performance metrics of a run: tracking, effort, chattering, Lyapunov.

``evaluate(result)`` returns plain Python numbers (JSON-ready), per joint
where the quantity is per joint.  Integrals use the trapezoidal rule over the
logged samples.
"""

from __future__ import annotations

import math
import tempfile
from typing import TYPE_CHECKING

import numpy as np

from spacearm.bandpower import _Sum

if TYPE_CHECKING:   # annotations only: simulate's SimResult.plot draws through plots
    from spacearm.simulation.simulate import SimResult

# evaluate()'s per-joint metrics and its Lyapunov summary
PER_JOINT = ("rmse", "max_abs_error", "iae", "ise", "itae", "convergence_time", "effort",
             "peak_torque", "chattering_tv", "chattering_hf")
LYAPUNOV = ("V0", "V_end", "V_max", "Vdot_nonpositive_share", "Vdot_mean", "Vdot_end")

MIN_LOGGED = 3   # logged samples a run needs: V' by second-order differences (np.gradient)


def check_logged(t_final: float, sample_time: float, log_every: int, where: str) -> None:
    """Refuse, before any run, a run whose log cannot give the metrics: fewer
    than :data:`MIN_LOGGED` logged samples (``log_every`` against ``t_final``:
    the metrics would come out undefined, NaN, with the run "completed").
    ``where`` names the file and keys.  (A log coarser than the chattering
    band is not refused: it gives a chattering share of 0, not an undefined
    metric, and a slow control loop is a legitimate set-up.)"""
    from spacearm.validation import SpacearmError

    every = max(int(log_every), 1)
    logged = int(round(t_final / sample_time)) // every + 1
    if logged < MIN_LOGGED:
        raise SpacearmError(
            f"{where}: a run of {t_final:g} s logged every {every} samples of {sample_time:g} s "
            f"has {logged} logged samples; the metrics need at least {MIN_LOGGED}: lower "
            "log_every or lengthen the run")


def _trapz(y: np.ndarray, t: np.ndarray) -> np.ndarray:
    if t.size < 2:
        return np.zeros(y.shape[1:])
    return np.trapezoid(y, t, axis=0)


def _rows(a: np.ndarray) -> np.ndarray:
    """An (N, n) series as (1, n, N) with time along contiguous rows."""
    return np.ascontiguousarray(np.asarray(a, dtype=float).T)[None]


def rmse(e: np.ndarray) -> list[float]:
    """Per joint, the RMS of an (N, n) tracking error over its samples: the
    ``rmse`` of :func:`evaluate`, computed the same way (the same bits),
    without the other metrics."""
    e = _rows(e)
    return np.sqrt(np.mean(e * e, axis=-1))[0].tolist()


def _convergence(t: np.ndarray, e: np.ndarray, band: float) -> np.ndarray:
    """(B, n, N) errors -> (B, n): the time after the last sample outside the
    band (t[0] if none; NaN if the last sample is outside)."""
    N = t.size
    outside = np.abs(e) > band
    last = N - 1 - np.argmax(outside[..., ::-1], axis=-1)
    after = t[np.minimum(last + 1, N - 1)]
    return np.where(~outside.any(axis=-1), t[0], np.where(last == N - 1, np.nan, after))


def _tv(t: np.ndarray, tau: np.ndarray) -> np.ndarray:
    duration = float(t[-1] - t[0]) if t.size > 1 else 1.0
    return np.abs(np.diff(tau, axis=-1)).sum(axis=-1) / duration


def _hf_dt(t0: float, t_end: float, N: int) -> float:
    """The time step of the chattering spectrum's frequency grid: the mean
    step, (t[-1] - t[0]) / (N - 1) (a run's windows give it too)."""
    return (float(t_end) - float(t0)) / (N - 1)


def _hf_share(x: np.ndarray, high_f: np.ndarray) -> float:
    """The share of rfft power of ``x`` (mean removed) in the ``high_f`` bins."""
    x = x - x.mean()
    spec = np.abs(np.fft.rfft(x)) ** 2
    total = spec.sum()
    return spec[high_f].sum() / total if total > 0 else 0.0


def _hf(t: np.ndarray, tau: np.ndarray, cutoff: float) -> np.ndarray:
    hf = np.zeros(tau.shape[:-1])
    if t.size < 4:
        return hf
    dt = _hf_dt(t[0], t[-1], t.size)
    m = fast_length(t.size)  # the last few samples dropped: 200 001 points is a slow FFT
    high_f = np.fft.rfftfreq(m, dt) > cutoff
    for b in range(tau.shape[0]):   # one series per call: the same bits in any batch
        for j in range(tau.shape[1]):
            hf[b, j] = _hf_share(tau[b, j, :m], high_f)
    return hf


def convergence_time(t: np.ndarray, e: np.ndarray, band: float) -> list[float | None]:
    """Per joint: the first time after which |e| stays inside ``band``.

    ``None`` when the error is still outside the band at the end of the run.
    """
    t = np.asarray(t, dtype=float)
    return [None if math.isnan(v) else v for v in _convergence(t, _rows(e), band)[0].tolist()]


def chattering_tv(t: np.ndarray, tau: np.ndarray) -> list[float]:
    """Total variation of the torque per second [N m/s], per joint."""
    return _tv(np.asarray(t, dtype=float), _rows(tau))[0].tolist()


def fast_length(n: int) -> int:
    """The largest n' <= n whose prime factors are 2, 3 and 5 (a fast FFT size)."""
    from scipy.fft import next_fast_len

    m = n
    while next_fast_len(m, real=True) != m:
        m -= 1
    return m


def chattering_hf(t: np.ndarray, tau: np.ndarray, cutoff: float) -> list[float]:
    """Share of the torque's power (mean removed) above ``cutoff`` [Hz].

    The power is that of ``numpy.fft.rfft`` of the first ``fast_length(N)``
    samples, at the frequencies ``numpy.fft.rfftfreq(m, dt)`` with ``dt``
    the mean time step, ``(t[-1] - t[0]) / (N - 1)``; 0 for fewer than 4
    samples or no power.  (:class:`RunningMetrics` gives the same from a run
    in windows.)"""
    return _hf(np.asarray(t, dtype=float), _rows(tau), cutoff)[0].tolist()


def lyapunov_v(s: np.ndarray, M: np.ndarray) -> np.ndarray:
    """V = 1/2 s^T M s (eq. 62) at every sample: s (..., N, n), M (..., N, n, n).

    The double sum is taken term by term in one fixed order (i, then j), so a
    run's V does not depend on the shape of the batch it is computed in."""
    n = s.shape[-1]
    acc = np.zeros(s.shape[:-1])
    for i in range(n):
        for j in range(n):
            acc += s[..., i] * M[..., i, j] * s[..., j]
    return 0.5 * acc


def lyapunov(result: SimResult) -> tuple[np.ndarray, np.ndarray]:
    """V = 1/2 s^T M s (paper eq. 62) along the run, and V' (eq. 63).

    M is the plant's true joint-space inertia (the generalized inertia matrix
    for the free-floating plant); s the controller's logged sliding variable.
    V' is the time derivative of the logged V (central differences), so it
    is what the run did, not what the proof assumes.
    """
    V = lyapunov_v(result.s, result.plant.mass_matrices(result.q))
    if V.size < 3:
        return V, np.zeros_like(V)
    return V, np.gradient(V, result.t)


def series_metrics(t: np.ndarray, e: np.ndarray, tau: np.ndarray, V: np.ndarray,
                   Vd: np.ndarray, band: float, hf_cutoff: float) -> dict[str, np.ndarray]:
    """The metrics of :func:`evaluate` for B runs logged at the same N times.

    Parameters
    ----------
    t : (N,) times [s], N >= 1
    e, tau : (B, n, N) tracking error [rad] and torque [N m], time along the
        last axis (each reduction runs over contiguous rows: a run's numbers do
        not depend on B or on the other runs)
    V, Vd : (B, N) Lyapunov function and its derivative (NaN where undefined)
    band, hf_cutoff : as in :func:`evaluate`

    Returns
    -------
    dict
        ``PER_JOINT`` names -> (B, n) arrays; ``LYAPUNOV`` names -> (B,)
        arrays; NaN where :func:`evaluate` gives None.
    """
    N = t.size
    out: dict[str, np.ndarray] = {}
    ae, e2 = np.abs(e), e * e

    def trapz(y):
        if N < 2:
            return np.zeros(y.shape[:-1])
        return np.trapezoid(y, t, axis=-1)

    out["rmse"] = np.sqrt(np.mean(e2, axis=-1))   # as rmse()
    out["max_abs_error"] = np.max(ae, axis=-1)
    out["iae"] = trapz(ae)
    out["ise"] = trapz(e2)
    out["itae"] = trapz((t - t[0]) * ae)
    out["convergence_time"] = _convergence(t, e, band)
    out["effort"] = trapz(tau * tau)
    out["peak_torque"] = np.max(np.abs(tau), axis=-1)
    out["chattering_tv"] = _tv(t, tau)
    out["chattering_hf"] = _hf(t, tau, hf_cutoff)
    out.update(_lyapunov_summary(V, Vd))
    return out


def _lyapunov_summary(V: np.ndarray, Vd: np.ndarray) -> dict[str, np.ndarray]:
    """(B, N) V and V' -> the ``LYAPUNOV`` summary, (B,) each (NaN: undefined)."""
    out: dict[str, np.ndarray] = {}
    finite = np.isfinite(Vd)
    count = finite.sum(axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        out["V0"], out["V_end"] = V[:, 0], V[:, -1]
        out["V_max"] = np.where(np.isnan(V).all(axis=-1), np.nan,
                                np.max(np.where(np.isnan(V), -np.inf, V), axis=-1))
        out["Vdot_nonpositive_share"] = np.where(
            count > 0, ((Vd <= 1e-12) & finite).sum(axis=-1) / np.maximum(count, 1), np.nan)
        nonnan = ~np.isnan(Vd)
        out["Vdot_mean"] = np.where(nonnan.any(axis=-1),
                                    np.where(nonnan, Vd, 0.0).sum(axis=-1)
                                    / np.maximum(nonnan.sum(axis=-1), 1), np.nan)
        out["Vdot_end"] = Vd[:, -1]
    for key in LYAPUNOV:
        out[key] = np.where(np.isfinite(out[key]), out[key], np.nan)
    return out


def _finite_or_none(v: float) -> float | None:
    return float(v) if math.isfinite(v) else None


def evaluate(result: SimResult, *, band: float = 1e-3, hf_cutoff: float = 50.0,
             settle_from: float | None = None) -> dict:
    """Metrics of one run.

    Parameters
    ----------
    result : SimResult
    band : float
        Half-width of the error band for ``convergence_time`` [rad].
    hf_cutoff : float
        Frequency above which torque power counts as chattering [Hz].
    settle_from : float, optional
        Evaluate only from this time on (e.g. after a capture) [s].

    Returns
    -------
    dict
        Per-joint lists under ``rmse``, ``max_abs_error``, ``iae``, ``ise``,
        ``itae``, ``convergence_time``, ``effort``, ``peak_torque``,
        ``chattering_tv``, ``chattering_hf``; the Lyapunov summary under
        ``lyapunov`` (V at the start and end, max V, the share of samples with
        V' <= 1e-12, the mean and final V'); ``success`` and ``message``.
    """
    t, e, tau = result.t, result.e, result.tau
    if settle_from is not None:
        keep = t >= settle_from
        t, e, tau = t[keep], e[keep], tau[keep]
    out: dict = {"success": bool(result.success), "message": result.message,
                 "t_final": float(t[-1]) if t.size else 0.0, "band": band}
    if t.size == 0:  # failed at the first sample: every metric is undefined
        for key in PER_JOINT:
            out[key] = [None] * result.n_joints
        out["lyapunov"] = {k: None for k in LYAPUNOV}
        return out
    V, Vd = lyapunov(result)
    if settle_from is not None:
        keep = result.t >= settle_from
        V, Vd = V[keep], Vd[keep]
    m = series_metrics(t, _rows(e), _rows(tau), V[None], Vd[None], band, hf_cutoff)
    for key in PER_JOINT:
        vals = m[key][0].tolist()
        out[key] = [None if math.isnan(v) else v for v in vals] if key == "convergence_time" \
            else vals
    out["lyapunov"] = {key: _finite_or_none(m[key][0]) for key in LYAPUNOV}
    return out


class _RunningLyapunov:
    """:func:`_lyapunov_summary` of V and V' = ``numpy.gradient(V, t)``
    (:func:`lyapunov`), fed window by window, in memory of two samples.

    numpy's gradient takes its uniform-spacing formula when every step
    equals the first, else the non-uniform three-point one (both with
    one-sided differences at the ends): each interior V' is computed, with
    numpy's own expression, as soon as its right neighbour arrives, the
    non-uniform one always and the uniform one while the steps are all
    equal; the summary keeps what it needs of each (counts, the sum of the
    non-NaN values with its rounding kept), and the end picks the one numpy
    would have taken.  So the counts, V0, V_end, V_max and V'_end are
    numpy's bit for bit, and the mean V' to the rounding of numpy's sum."""

    VARIANTS = ("uniform", "nonuniform")

    def __init__(self):
        self.count = 0
        self.tail_t = np.empty(0)    # the last two samples (fewer at the start)
        self.tail_V = np.empty(0)
        self.V01 = None              # V[0], V[1]
        self.d0 = None               # the first time step
        self.uniform = True
        self.v_max, self.any_v = -np.inf, False
        self.acc = {v: {"finite": 0, "nonpos": 0, "nonnan": 0, "inf": 0, "sum": _Sum()}
                    for v in self.VARIANTS}

    def add(self, t: np.ndarray, V: np.ndarray) -> None:
        if t.size == 0:
            return
        p = self.tail_t.size
        tt = np.concatenate([self.tail_t, t])
        VV = np.concatenate([self.tail_V, V])
        d = np.diff(tt)
        if self.d0 is None and d.size:
            self.d0 = d[0]
            self.V01 = (VV[0], VV[1])
        if self.uniform and d.size:
            self.uniform = bool((d[max(p - 1, 0):] == self.d0).all())
        nan = np.isnan(V)
        if not nan.all():
            self.v_max = max(self.v_max, float(np.max(np.where(nan, -np.inf, V))))
            self.any_v = True
        if tt.size >= 3:   # the interior values of samples 1 .. -2 of tt: new ones only
            dx1, dx2 = d[:-1], d[1:]
            with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
                a = -(dx2) / (dx1 * (dx1 + dx2))
                b = (dx2 - dx1) / (dx1 * dx2)
                c = dx1 / (dx2 * (dx1 + dx2))
                self._count("nonuniform", a * VV[:-2] + b * VV[1:-1] + c * VV[2:])
                if self.uniform:
                    self._count("uniform", (VV[2:] - VV[:-2]) / (2. * self.d0))
        self.count += t.size
        self.tail_t, self.tail_V = tt[-2:].copy(), VV[-2:].copy()

    def _count(self, variant: str, vd: np.ndarray) -> None:
        acc = self.acc[variant]
        finite = np.isfinite(vd)
        nonnan = ~np.isnan(vd)
        acc["finite"] += int(finite.sum())
        acc["nonpos"] += int(((vd <= 1e-12) & finite).sum())
        acc["nonnan"] += int(nonnan.sum())
        acc["inf"] += int((nonnan & ~finite).sum())
        with np.errstate(over="ignore"):
            acc["sum"].add(vd[finite].sum())

    def summary(self) -> dict[str, float]:
        """The ``LYAPUNOV`` entries (NaN: undefined), as :func:`_lyapunov_summary`."""
        N = self.count
        out = {"V0": float(self.V01[0]) if N > 1 else float(self.tail_V[0]),
               "V_end": float(self.tail_V[-1]),
               "V_max": self.v_max if self.any_v else math.nan}
        if N < 3:   # lyapunov(): V' = 0 at every sample
            out.update(Vdot_nonpositive_share=1.0, Vdot_mean=0.0, Vdot_end=0.0)
        else:
            acc = dict(self.acc["uniform" if self.uniform else "nonuniform"])
            (t1, t2), (V1, V2) = self.tail_t, self.tail_V
            with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
                first = (self.V01[1] - self.V01[0]) / self.d0
                last = (V2 - V1) / (self.d0 if self.uniform else t2 - t1)
            total = _Sum()
            total.add(acc["sum"].value)
            for v in (first, last):
                v = float(v)
                acc["finite"] += math.isfinite(v)
                acc["nonpos"] += math.isfinite(v) and v <= 1e-12
                acc["nonnan"] += not math.isnan(v)
                acc["inf"] += math.isinf(v)
                if math.isfinite(v):
                    total.add(v)
            out["Vdot_nonpositive_share"] = (acc["nonpos"] / acc["finite"] if acc["finite"]
                                             else math.nan)
            out["Vdot_mean"] = (math.nan if acc["inf"] or not acc["nonnan"]
                                else total.value / acc["nonnan"])
            out["Vdot_end"] = float(last)
        return {k: v if math.isfinite(v) else math.nan for k, v in out.items()}


class RunningMetrics:
    """:func:`evaluate` of a run fed window by window (the windows of
    :func:`spacearm.simulation.simulate_windows`), in memory that does not
    grow with the run.

    The error and torque metrics are running sums over the windows (the
    trapezoids and total variation take the sample before each window
    along), so they equal the whole run's to the rounding of the summation
    order (about 1e-15 relative); the maxima and the convergence time are
    :func:`evaluate`'s bit for bit.  The Lyapunov summary comes from V and V'
    computed as the windows arrive (:class:`_RunningLyapunov`: numpy's
    gradient, bit for bit; the mean V' to the rounding of numpy's sum).

    The chattering spectrum needs the torque series twice, once its end is
    known (the FFT length, the mean and the low band are the whole run's,
    and a failing run is shorter than announced; the high-band power is
    the energy of the torque less its low band, a second pass): the torque
    is written, 8 B per joint and logged sample, to an unnamed temporary
    file (in ``spill_dir``, by default the system's temporary directory),
    and :meth:`metrics` reads it back in chunks (:mod:`spacearm.bandpower`).
    The share equals :func:`evaluate`'s to the rounding of the FFT (1e-15
    .. 1e-12 relative for shares above 1e-10; for shares near 1e-12, as
    smooth torques have above 50 Hz, up to 1e-11, 2e-23 absolute, where the
    in-memory FFT itself is off the exact share by as much).  In memory, at
    the end: a chunk's workspace and the bins of the spectrum's smaller band
    (``hf_cutoff`` times the duration; about 0.2 kB per bin with their
    workspace: :func:`spacearm.budget.spectrum_memory`).

    ``n_logged`` is the number of samples announced (more are refused);
    :meth:`close` (or a ``with`` block) removes the file.
    """

    def __init__(self, n_logged: int, band: float = 1e-3, hf_cutoff: float = 50.0,
                 spill_dir: str | None = None):
        self.capacity = int(n_logged)
        self.band, self.hf_cutoff = band, hf_cutoff
        self.spill_dir = spill_dir
        self.count = 0
        self.last = None      # (t, |e|, e^2, (t - t0)|e|, tau, tau^2) of the last sample
        self.sums: dict[str, np.ndarray] = {}
        self.conv: np.ndarray | None = None     # convergence time so far
        self.pending: np.ndarray | None = None  # joints last outside at a window's end
        self.lyap = _RunningLyapunov()
        self.spill = None     # the torque rows, float64, (count, n)
        self.t_first = self.t_last = math.nan
        self.result = None

    def __enter__(self) -> RunningMetrics:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        """Remove the torque's temporary file (the metrics are then final)."""
        if self.spill is not None:
            self.spill.close()
            self.spill = None

    def add(self, result: SimResult) -> None:
        """The next window's logs."""
        self.result = result
        t = result.t
        if t.size == 0:
            return
        e = np.ascontiguousarray((result.q - result.q_ref).T)
        tau = np.ascontiguousarray(result.tau.T)
        n = e.shape[0]
        if self.count + t.size > self.capacity:
            raise ValueError(f"RunningMetrics: more than the {self.capacity} samples announced")
        if self.count == 0:
            self.t_first = float(t[0])
            self.sums = {k: np.zeros(n) for k in ("e2", "iae", "ise", "itae", "effort", "tv")}
            self.sums.update(max_e=np.full(n, -np.inf), peak=np.full(n, -np.inf))
            self.conv = np.full(n, t[0])
            self.pending = np.zeros(n, dtype=bool)
            self.spill = tempfile.TemporaryFile(dir=self.spill_dir)
        ae = np.abs(e)
        now = (t, ae, e * e, (t - self.t_first) * ae, tau, tau * tau)
        cur = now if self.last is None else tuple(   # and the interval from the last sample
            np.concatenate([p, c], axis=-1) for p, c in zip(self.last, now))
        tt, ae_, e2_, tae_, tau_, tau2_ = cur
        s = self.sums
        s["e2"] += now[2].sum(axis=-1)
        np.maximum(s["max_e"], ae.max(axis=-1), out=s["max_e"])
        np.maximum(s["peak"], np.abs(tau).max(axis=-1), out=s["peak"])
        if tt.size > 1:
            s["iae"] += np.trapezoid(ae_, tt, axis=-1)
            s["ise"] += np.trapezoid(e2_, tt, axis=-1)
            s["itae"] += np.trapezoid(tae_, tt, axis=-1)
            s["effort"] += np.trapezoid(tau2_, tt, axis=-1)
            s["tv"] += np.abs(np.diff(tau_, axis=-1)).sum(axis=-1)
        # convergence: the time of the sample after the last one outside the band
        self.conv[self.pending] = t[0]
        self.pending[:] = False
        outside = ae > self.band
        for j in np.nonzero(outside.any(axis=-1))[0]:
            last = int(np.nonzero(outside[j])[0][-1])
            if last + 1 < t.size:
                self.conv[j] = t[last + 1]
            else:
                self.pending[j] = True
        self.last = tuple(c[..., -1:] for c in now)
        self.count += t.size
        self.t_last = float(t[-1])
        self.lyap.add(np.asarray(t, dtype=float),
                      lyapunov_v(result.s, result.plant.mass_matrices(result.q)))
        self.spill.seek(0, 2)
        self.spill.write(np.ascontiguousarray(result.tau, dtype=np.float64))

    def _torque(self, a: int, b: int) -> np.ndarray:
        """Rows a .. b-1 of the torque, (b - a, n), from the temporary file."""
        n = self.sums["e2"].size
        out = np.empty((b - a, n))
        self.spill.seek(a * n * 8)
        if self.spill.readinto(out) != out.nbytes:
            raise OSError("RunningMetrics: the torque's temporary file is short")
        return out

    def _chattering_hf(self) -> np.ndarray:
        """:func:`_hf` of the torque so far, from the temporary file."""
        from spacearm import bandpower

        N, n = self.count, self.sums["e2"].size
        if N < 4:
            return np.zeros(n)
        if self.spill is None:
            raise ValueError("RunningMetrics: closed (the torque's file is removed)")
        m = fast_length(N)
        dt = _hf_dt(self.t_first, self.t_last, N)
        K = bandpower.low_bins(self.hf_cutoff, m, dt)
        if K is None:   # not a time grid (t constant, decreasing, NaN): numpy's way, whole
            high_f = np.fft.rfftfreq(m, dt) > self.hf_cutoff
            tau = self._torque(0, m)
            return np.array([_hf_share(np.ascontiguousarray(tau[:, j]), high_f)
                             for j in range(n)])
        with np.errstate(over="ignore", invalid="ignore"):   # a diverged run: as numpy's
            return bandpower.high_share(self._torque, m, n, K)

    def metrics(self) -> dict:
        """:func:`evaluate`'s dictionary for the run so far (the whole run
        after its last window)."""
        r = self.result
        N = self.count
        out: dict = {"success": bool(r.success), "message": r.message,
                     "t_final": self.t_last if N else 0.0, "band": self.band}
        if N == 0:
            for key in PER_JOINT:
                out[key] = [None] * r.n_joints
            out["lyapunov"] = {k: None for k in LYAPUNOV}
            return out
        s = self.sums
        duration = self.t_last - self.t_first if N > 1 else 1.0
        vals = {"rmse": np.sqrt(s["e2"] / N), "max_abs_error": s["max_e"], "iae": s["iae"],
                "ise": s["ise"], "itae": s["itae"],
                "convergence_time": np.where(self.pending, np.nan, self.conv),
                "effort": s["effort"], "peak_torque": s["peak"],
                "chattering_tv": s["tv"] / duration,
                "chattering_hf": self._chattering_hf()}
        for key in PER_JOINT:
            v = vals[key].tolist()
            out[key] = [None if math.isnan(x) else x for x in v] if key == "convergence_time" \
                else v
        lyap = self.lyap.summary()
        out["lyapunov"] = {key: _finite_or_none(lyap[key]) for key in LYAPUNOV}
        return out
