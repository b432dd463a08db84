"""``metrics.evaluate`` on hand-built SimResults with known analytic answers.

Errors ``e1 = a sin(w t)`` (whole periods) and ``e2 = c exp(-t)``, torques
with known integrals, a square wave of known total variation, a two-tone
signal of known spectral split and a sliding variable whose V = 1/2 s^T M s
is computed from the textbook mass matrix of the default arm.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from spacearm import FixedBaseArm
from spacearm.metrics import chattering_hf, chattering_tv, convergence_time, evaluate, lyapunov
from spacearm.simulation import SimResult

ARM = FixedBaseArm()   # unit point masses at the ends of unit links


def make_result(t, e, tau=None, s=None, q_ref=None) -> SimResult:
    """A SimResult with q = q_ref + e, given torque and sliding variable."""
    t = np.asarray(t, float)
    n = t.size
    e = np.asarray(e, float)
    q_ref = np.zeros((n, 2)) if q_ref is None else np.asarray(q_ref, float)
    q = q_ref + e
    qd = np.zeros((n, 2))
    tau = np.zeros((n, 2)) if tau is None else np.asarray(tau, float)
    s = np.zeros((n, 2)) if s is None else np.asarray(s, float)
    internals = {}
    internals["s1"], internals["s2"] = s[:, 0].copy(), s[:, 1].copy()
    return SimResult(t=t, q=q, qd=qd, tau=tau, q_ref=q_ref, qd_ref=np.zeros((n, 2)),
                     qdd_ref=np.zeros((n, 2)), x=np.hstack([q, qd]), internals=internals,
                     success=True, message="completed", status=0,
                     controller_state=np.zeros(1), plant=ARM, sample_time=float(t[1] - t[0]))


def textbook_mass(q2):
    c2 = math.cos(q2)
    return np.array([[3 + 2 * c2, 1 + c2], [1 + c2, 1.0]])


# --------------------------------------------------------------------------
# tracking metrics against analytic integrals

A_E, W_E, N_PER = 0.02, 2 * math.pi * 0.5, 3   # e1 = a sin(w t): 3 periods of 2 s
C_E = 0.3                                       # e2 = c exp(-t)
T_E = N_PER * 2 * math.pi / W_E                 # 6 s
N_E = 24000                                     # samples hit every zero and peak of e1


@pytest.fixture(scope="module")
def tracking():
    t = np.linspace(0.0, T_E, N_E + 1)
    e = np.column_stack([A_E * np.sin(W_E * t), C_E * np.exp(-t)])
    return t, evaluate(make_result(t, e, q_ref=np.column_stack([np.sin(t), np.cos(t)])))


def test_rmse(tracking):
    t, m = tracking
    # mean over samples of a^2 sin^2 over whole periods (N+1 samples, both ends 0)
    rmse1 = A_E * math.sqrt(0.5 * N_E / (N_E + 1))
    assert m["rmse"][0] == pytest.approx(rmse1, rel=1e-12)
    # the sample mean of c^2 e^{-2t} is the integral / T to O(1/N)
    rmse2 = math.sqrt(C_E**2 / 2 * (1 - math.exp(-2 * T_E)) / T_E)
    assert m["rmse"][1] == pytest.approx(rmse2, rel=2 / N_E * T_E)


def test_max_abs_error(tracking):
    _, m = tracking
    assert m["max_abs_error"][0] == pytest.approx(A_E, rel=1e-12)
    assert m["max_abs_error"][1] == pytest.approx(C_E, rel=1e-15)


def test_iae_ise_itae(tracking):
    _, m = tracking
    h = T_E / N_E
    k = 2 * N_PER                 # half periods of e1
    # e1 = a sin(w t)
    iae1 = k * 2 * A_E / W_E
    ise1 = A_E**2 * T_E / 2
    itae1 = A_E * k**2 * math.pi / W_E**2   # sum over half periods of (2n+1) pi / w^2
    # e2 = c exp(-t)
    iae2 = C_E * (1 - math.exp(-T_E))
    ise2 = C_E**2 / 2 * (1 - math.exp(-2 * T_E))
    itae2 = C_E * (1 - (1 + T_E) * math.exp(-T_E))
    # trapezoid rule: relative error ~ h^2 (w^2 or 1) / 12
    rel = 10 * h**2 * max(W_E**2, 4.0)
    for key, exact in (("iae", (iae1, iae2)), ("ise", (ise1, ise2)), ("itae", (itae1, itae2))):
        assert m[key][0] == pytest.approx(exact[0], rel=rel), key
        assert m[key][1] == pytest.approx(exact[1], rel=rel), key


def test_itae_counts_time_from_the_start():
    """ITAE weights by the time since the first sample (a run that starts
    at t0 = 10 s, e.g. after a capture, gets the same ITAE)."""
    t = np.linspace(0.0, 5.0, 5001)
    e = np.column_stack([C_E * np.exp(-t), np.zeros_like(t)])
    base = evaluate(make_result(t, e))
    shifted = evaluate(make_result(t + 10.0, e))
    assert shifted["itae"][0] == pytest.approx(base["itae"][0], rel=1e-12)
    assert base["itae"][0] == pytest.approx(C_E * (1 - 6 * math.exp(-5.0)), rel=1e-6)
    assert base["itae"][1] == 0.0


def test_convergence_time_band_crossing():
    h = 1e-3
    t = np.arange(0, 4001) * h
    c, band = 0.3, 1e-2
    e = np.column_stack([c * np.exp(-t), np.full(t.size, 0.5 * band)])
    m = evaluate(make_result(t, e), band=band)
    # |e1| <= band from t* = ln(c / band) on: the first sample at or after it
    t_star = math.log(c / band)
    expected = math.ceil(t_star / h) * h
    assert abs(expected / h - round(expected / h)) < 1e-9 and t_star % h > 1e-6 * h
    assert m["convergence_time"][0] == pytest.approx(expected, abs=1e-12)
    assert m["convergence_time"][1] == 0.0          # inside the band throughout
    assert m["band"] == band
    # a band narrower than the final errors: neither joint converged
    m = evaluate(make_result(t, e), band=1e-5)
    assert m["convergence_time"] == [None, None]


def test_convergence_time_counts_the_last_exit():
    t = np.arange(0, 5001) * 1e-3
    e = np.zeros((t.size, 2))
    e[:200, 0] = 1.0                      # converges at 0.2 s ...
    e[(t >= 2.0) & (t <= 2.5), 0] = 0.5   # ... leaves the band again over [2, 2.5]
    ct = convergence_time(t, e, 1e-3)
    assert ct[0] == pytest.approx(2.501, abs=1e-12)
    assert ct[1] == 0.0


# --------------------------------------------------------------------------
# torque metrics


def test_effort_and_peak_torque():
    T, n = 4.0, 16000
    t = np.linspace(0.0, T, n + 1)
    A1, w1, A2 = 7.0, 2 * math.pi * 1.5, -3.0
    tau = np.column_stack([A1 * np.sin(w1 * t), np.full(t.size, A2)])
    m = evaluate(make_result(t, np.zeros((t.size, 2)), tau=tau))
    assert m["effort"][0] == pytest.approx(A1**2 * T / 2, rel=1e-9)   # 6 whole periods
    assert m["effort"][1] == pytest.approx(A2**2 * T, rel=1e-12)
    assert m["peak_torque"] == pytest.approx([A1, abs(A2)], rel=1e-12)


def test_chattering_tv_of_a_square_wave():
    """A square wave between -A and +A at f Hz jumps 2A twice per period:
    total variation per second = 2A * 2f."""
    A, f, T = 0.8, 7.0, 3.0
    t = np.linspace(0.0, T, 30001)
    square = A * np.sign(np.sin(2 * math.pi * f * t + 0.3))   # no jump at either end
    # 2 sin(pi t / 2) rises 0 -> 2 over [0, 1] and falls 2 -> -2 over [1, 3]
    smooth = 2.0 * np.sin(math.pi * t / 2)
    tau = np.column_stack([square, smooth])
    tv = chattering_tv(t, tau)
    assert tv[0] == pytest.approx(2 * A * 2 * f, rel=1e-12)
    assert tv[1] == pytest.approx((2.0 + 4.0) / T, rel=1e-6)
    m = evaluate(make_result(t, np.zeros((t.size, 2)), tau=tau))
    assert m["chattering_tv"] == pytest.approx(tv, rel=1e-15)


def test_chattering_hf_power_share():
    """tau = offset + a1 sin(2 pi f1 t) + a2 sin(2 pi f2 t), f1 < cutoff < f2,
    whole periods of both: the share above the cutoff is a2^2 / (a1^2 + a2^2)
    (the offset is removed)."""
    dt, T = 1e-3, 2.0
    t = np.arange(round(T / dt)) * dt
    a1, f1, a2, f2 = 3.0, 2.0, 0.5, 120.0
    hi = a2**2 / (a1**2 + a2**2)
    joint1 = 5.0 + a1 * np.sin(2 * math.pi * f1 * t) + a2 * np.sin(2 * math.pi * f2 * t)
    joint2 = a1 * np.sin(2 * math.pi * f1 * t)                    # nothing above the cutoff
    tau = np.column_stack([joint1, joint2])
    share = chattering_hf(t, tau, cutoff=50.0)
    assert share[0] == pytest.approx(hi, rel=1e-9)
    assert share[1] == pytest.approx(0.0, abs=1e-20)
    m = evaluate(make_result(t, np.zeros((t.size, 2)), tau=tau), hf_cutoff=50.0)
    assert m["chattering_hf"] == pytest.approx(share, rel=1e-15)
    # a cutoff above both tones: no chattering; below both: all of it
    assert chattering_hf(t, tau, cutoff=200.0)[0] == pytest.approx(0.0, abs=1e-20)
    assert chattering_hf(t, tau, cutoff=1.0)[0] == pytest.approx(1.0, rel=1e-12)
    # a constant torque has no power at all
    assert chattering_hf(t, np.full((t.size, 2), 4.0), cutoff=50.0) == [0.0, 0.0]


# --------------------------------------------------------------------------
# Lyapunov V = 1/2 s^T M s


def test_lyapunov_against_hand_computation():
    T, n = 2 * math.pi, 6284
    t = np.linspace(0.0, T, n + 1)
    q2 = 0.3 + 0.5 * np.sin(t)
    e = np.column_stack([0.1 * np.cos(t), np.zeros_like(t)])
    q_ref = np.column_stack([np.full(t.size, 0.2), q2])
    s = np.column_stack([np.sin(t), 0.5 * np.cos(2 * t)])
    res = make_result(t, e, s=s, q_ref=q_ref)
    V_hand = np.array([0.5 * s[k] @ textbook_mass(q2[k]) @ s[k] for k in range(t.size)])
    V, Vd = lyapunov(res)
    np.testing.assert_allclose(V, V_hand, rtol=1e-13)
    np.testing.assert_allclose(Vd, np.gradient(V_hand, t), rtol=1e-9, atol=1e-12)
    lyap = evaluate(res)["lyapunov"]
    assert lyap["V0"] == pytest.approx(V_hand[0], rel=1e-13)
    assert lyap["V_end"] == pytest.approx(V_hand[-1], rel=1e-13)
    assert lyap["V_max"] == pytest.approx(V_hand.max(), rel=1e-13)
    share = float(np.mean(np.gradient(V_hand, t) <= 1e-12))
    assert lyap["Vdot_nonpositive_share"] == pytest.approx(share, abs=1e-12)


def test_lyapunov_share_of_a_decaying_and_an_oscillating_v():
    """V = 1/2 M11 sin^2 t at a fixed configuration: V' = M11 sin t cos t is
    <= 0 on half of [0, 2 pi]; a decaying s gives V' <= 0 throughout."""
    t = np.linspace(0.0, 2 * math.pi, 20001)
    q_ref = np.tile([0.1, 0.7], (t.size, 1))
    zeros = np.zeros((t.size, 2))
    M11 = textbook_mass(0.7)[0, 0]
    osc = evaluate(make_result(t, zeros, s=np.column_stack([np.sin(t), np.zeros_like(t)]),
                               q_ref=q_ref))["lyapunov"]
    assert osc["Vdot_nonpositive_share"] == pytest.approx(0.5, abs=1e-3)
    assert osc["V_max"] == pytest.approx(0.5 * M11, rel=1e-8)
    assert osc["Vdot_mean"] == pytest.approx(0.0, abs=1e-3)
    # V'(2 pi) = M11 sin cos = 0 (one-sided difference at the end: O(h))
    assert osc["Vdot_end"] == pytest.approx(0.0, abs=M11 * 1e-3)
    dec = evaluate(make_result(t, zeros, s=np.column_stack([np.exp(-t), -2 * np.exp(-t)]),
                               q_ref=q_ref))["lyapunov"]
    assert dec["Vdot_nonpositive_share"] == 1.0
    s0 = np.array([1.0, -2.0])
    assert dec["V0"] == pytest.approx(0.5 * s0 @ textbook_mass(0.7) @ s0, rel=1e-13)
    assert dec["V_end"] == pytest.approx(dec["V0"] * math.exp(-4 * math.pi), rel=1e-12)


def test_settle_from_restricts_every_metric():
    t = np.linspace(0.0, 10.0, 10001)
    e = np.column_stack([np.where(t < 5.0, 1.0, 0.01), np.zeros_like(t)])
    tau = np.column_stack([np.where(t < 5.0, 100.0, 2.0), np.zeros_like(t)])
    m = evaluate(make_result(t, e, tau=tau), settle_from=5.0)
    assert m["max_abs_error"][0] == pytest.approx(0.01)
    assert m["peak_torque"][0] == pytest.approx(2.0)
    assert m["iae"][0] == pytest.approx(0.01 * 5.0, rel=1e-12)
    assert m["t_final"] == 10.0 and m["success"] is True and m["message"] == "completed"
