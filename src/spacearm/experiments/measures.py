"""Chattering measured apart from the torque that inverse dynamics needs anyway.

The total variation of the torque cannot tell chattering from the smooth
torque that any controller must apply to follow the reference: on the
paper's arm that floor is ~7 N m/s on joint 1.  Here the torque's *residual*
against the controllers' model torque along the reference,
``tau - (M(q_d) q_d'' + C(q_d, q_d') q_d' + G(q_d))``, is split by frequency:
``chattering_rms`` is the RMS of its content above the cut-off (the
scenario's ``hf_cutoff``, 50 Hz: the residual minus its moving average over
20 ms), ``residual_tv`` its total variation per second; both from
``SETTLE`` on, after the start-up transient.  A smooth controller sits near
0 on both, whatever the reference.
"""

from __future__ import annotations

import numpy as np

from spacearm.simulation import SimResult
from spacearm.trajectories import Trajectory

REFERENCE_RATE = 50.0  # [Hz]: the model torque of a smooth reference, interpolated
SETTLE = 0.5  # [s]: the start-up transient is not chattering; measured from here on


def joint_model_torque(model, q, qd, qdd) -> np.ndarray:
    """``M(q) qdd + C(q, qd) qd + G(q)`` in joint space of a controller's model
    (a Robot: M, C, G of a fixed base, or H* and C* at zero momentum of a
    floating one), from the joints alone: the term its ``model_torque`` computes."""
    return np.asarray(model.model_torque(q, qd, qdd), dtype=float)


def reference_torque(model, reference: Trajectory, t_final: float) -> tuple[np.ndarray, ...]:
    """(t, tau) of the model's joint-space torque along the reference [s], [N m]
    (:func:`joint_model_torque`)."""
    t = np.linspace(0.0, t_final, int(round(t_final * REFERENCE_RATE)) + 1)
    q, qd, qdd = reference.evaluate(t)
    tau = np.array([joint_model_torque(model, q[k], qd[k], qdd[k]) for k in range(t.size)])
    return t, tau


def highpass_rms(t: np.ndarray, x: np.ndarray, cutoff: float) -> list[float]:
    """Per column: RMS of ``x`` minus its centred moving average over one period
    of ``cutoff`` [Hz] (a time-domain high-pass: no wrap-around of an FFT, whose
    jump from the last sample to the first would count as high frequency)."""
    dt = float(t[1] - t[0])
    w = max(3, int(round(1.0 / (cutoff * dt))) | 1)  # odd window [samples]
    if t.size <= w:
        return [0.0] * x.shape[1]
    c = np.cumsum(np.vstack([np.zeros((1, x.shape[1])), x]), axis=0)
    avg = (c[w:] - c[:-w]) / w
    h = w // 2
    hp = x[h:h + avg.shape[0]] - avg
    return np.sqrt(np.mean(hp**2, axis=0)).tolist()


def chattering_residual(r: SimResult, ref_tau: tuple[np.ndarray, np.ndarray],
                        cutoff: float) -> dict:
    """``chattering_rms`` [N m] and ``residual_tv`` [N m/s] per joint (None if failed)."""
    if not r.success or r.t.size < 4:
        return {"chattering_rms": None, "residual_tv": None}
    tr, taur = ref_tau
    ff = np.column_stack([np.interp(r.t, tr, taur[:, j]) for j in range(taur.shape[1])])
    keep = r.t >= r.t[0] + SETTLE
    if keep.sum() < 4:
        return {"chattering_rms": None, "residual_tv": None}
    t = r.t[keep]
    res = r.tau[keep] - ff[keep]
    duration = float(t[-1] - t[0])
    return {"chattering_rms": highpass_rms(t, res, cutoff),
            "residual_tv": (np.abs(np.diff(res, axis=0)).sum(axis=0) / duration).tolist()}
