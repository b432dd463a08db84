"""Performance metrics of a run: tracking, effort, chattering, Lyapunov.

``evaluate(result)`` returns plain Python numbers (JSON-ready), per joint
where the quantity is per joint.  Integrals use the trapezoidal rule over the
logged samples.
"""

from __future__ import annotations

import math

import numpy as np

from spacearm.simulation.simulate import SimResult


def _trapz(y: np.ndarray, t: np.ndarray) -> np.ndarray:
    if t.size < 2:
        return np.zeros(y.shape[1:])
    return np.trapezoid(y, t, axis=0)


def convergence_time(t: np.ndarray, e: np.ndarray, band: float) -> list[float | None]:
    """Per joint: the first time after which |e| stays inside ``band``.

    ``None`` when the error is still outside the band at the end of the run.
    """
    out: list[float | None] = []
    for j in range(e.shape[1]):
        outside = np.nonzero(np.abs(e[:, j]) > band)[0]
        if outside.size == 0:
            out.append(float(t[0]))
        elif outside[-1] == t.size - 1:
            out.append(None)
        else:
            out.append(float(t[outside[-1] + 1]))
    return out


def chattering_tv(t: np.ndarray, tau: np.ndarray) -> list[float]:
    """Total variation of the torque per second [N m/s], per joint."""
    duration = float(t[-1] - t[0]) if t.size > 1 else 1.0
    return (np.abs(np.diff(tau, axis=0)).sum(axis=0) / duration).tolist()


def fast_length(n: int) -> int:
    """The largest n' <= n whose prime factors are 2, 3 and 5 (a fast FFT size)."""
    from scipy.fft import next_fast_len

    m = n
    while next_fast_len(m, real=True) != m:
        m -= 1
    return m


def chattering_hf(t: np.ndarray, tau: np.ndarray, cutoff: float) -> list[float]:
    """Share of the torque's power (mean removed) above ``cutoff`` [Hz]."""
    if t.size < 4:
        return [0.0, 0.0]
    dt = float(np.mean(np.diff(t)))
    n = fast_length(t.size)  # the last few samples dropped: 200 001 points is a slow FFT
    x = tau[:n] - tau[:n].mean(axis=0)
    spec = np.abs(np.fft.rfft(x, axis=0)) ** 2
    f = np.fft.rfftfreq(n, dt)
    total = spec.sum(axis=0)
    high = spec[f > cutoff].sum(axis=0)
    return [float(h / s) if s > 0 else 0.0 for h, s in zip(high, total)]


def lyapunov(result: SimResult) -> tuple[np.ndarray, np.ndarray]:
    """V = 1/2 s^T M s (paper eq. 62) along the run, and V' (eq. 63).

    M is the plant's true joint-space inertia (the generalized inertia matrix
    for the free-floating plant); s the controller's logged sliding variable.
    V' is the time derivative of the logged V (central differences), so it
    is what the run did, not what the proof assumes.
    """
    s = result.s
    M = result.plant.mass_matrices(result.q)
    V = 0.5 * np.einsum("ni,nij,nj->n", s, M, s)
    if V.size < 3:
        return V, np.zeros_like(V)
    return V, np.gradient(V, result.t)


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
        for key in ("rmse", "max_abs_error", "iae", "ise", "itae", "convergence_time",
                    "effort", "peak_torque", "chattering_tv", "chattering_hf"):
            out[key] = [None, None]
        out["lyapunov"] = {k: None for k in ("V0", "V_end", "V_max", "Vdot_nonpositive_share",
                                             "Vdot_mean", "Vdot_end")}
        return out
    tt = (t - t[0])[:, None]
    out["rmse"] = np.sqrt(np.mean(e**2, axis=0)).tolist()
    out["max_abs_error"] = np.max(np.abs(e), axis=0).tolist()
    out["iae"] = _trapz(np.abs(e), t).tolist()
    out["ise"] = _trapz(e**2, t).tolist()
    out["itae"] = _trapz(tt * np.abs(e), t).tolist()
    out["convergence_time"] = convergence_time(t, e, band)
    out["effort"] = _trapz(tau**2, t).tolist()
    out["peak_torque"] = np.max(np.abs(tau), axis=0).tolist()
    out["chattering_tv"] = chattering_tv(t, tau)
    out["chattering_hf"] = chattering_hf(t, tau, hf_cutoff)
    V, Vd = lyapunov(result)
    if settle_from is not None:
        keep = result.t >= settle_from
        V, Vd = V[keep], Vd[keep]
    finite = np.isfinite(Vd)
    out["lyapunov"] = {
        "V0": _finite_or_none(V[0]), "V_end": _finite_or_none(V[-1]),
        "V_max": _finite_or_none(np.nanmax(V)),
        "Vdot_nonpositive_share": float(np.mean(Vd[finite] <= 1e-12)) if finite.any() else None,
        "Vdot_mean": _finite_or_none(np.nanmean(Vd)), "Vdot_end": _finite_or_none(Vd[-1]),
    }
    return out
