"""NSMCTC: the paper's neural-network sliding-mode computed-torque control.

Sections 3.3-3.5 of the paper, per joint i, once per control sample:

* input layer ``x_i1 = [e, e', e'']`` (eq. 24-26; e'' is estimated from the
  sampled e' by a filtered difference);
* sliding layer ``y = Lambda1 e + Lambda2 e'`` (eq. 27), ``s = f(y)`` with
  f = tanh (eq. 28; eq. 56 differentiates f as 4e^{-2s}/(1+e^{-2s})^2, the
  derivative of tanh);
* one model feed-forward for the CTC and SMC parts (eq. 8-9, 17, 22-23):
  ``M (qdd_d - Lambda_c e' - Kd e' - Kp e) + C (qd_d - Lambda_c e) + G``
  with the adapted gains Kp, Kd and the equivalent slope
  ``Lambda_c = Lambda1/Lambda2`` (eq. 61), 2000 1/s with the paper's numbers,
  used as given (a sampled loop follows it for Ts <= ~0.1 ms; ``slope_max``
  bounds it for a real 1 kHz loop); adding tau_CTC and tau_SMC as printed
  would count the model twice;
* SMC compensator (eq. 15-17, 45): the robust sliding terms
  ``tau_SW = -A s - alpha sin(s)``;
* network (Fig. 3, eq. 29-32, 41-44): 10 hidden tanh neurons over
  ``z = [s, sin s, q, qd]`` (eq. 29's [s, sin s]; its offsets K_Np, K_Nd
  become the neuron biases; the joint state is added because the residual
  delta of eq. 37 is a function of the state), output
  ``tau_NN = W-hat^T phi(z)``, weights adapted by the Lyapunov-type law of
  eq. (42) ``W-hat' = -eta_w phi (k1 e + k2 e')`` with eta_w = alpha = 0.05
  (section 4's alpha, the factor eq. 42 carries) so that the network
  learns the residual delta that CTC's nominal model leaves (eq. 40);
* total torque: feed-forward + tau_SW + tau_NN (eq. 45-46);
* steepest descent on ``W_i = 1/2 e_i^2`` (eq. 43) with dq/dtau = 1 (eq. 56)
  for Kp, Kd (eq. 47-52) and Lambda1, Lambda2 (eq. 53-61), learning rates
  0.7, then projection of every adapted quantity onto its [min, max] box.

Every adaptation law integrates in time: its rate is per second and one
sample moves it by ``Ts * rate`` (explicit Euler), so a run converges to the
continuous-time law as Ts falls instead of adapting faster at a faster
sample rate.

``variant="literal"`` follows the printed equations instead (model
feed-forward in both tau_CTC and tau_SMC, eq. 44's product
``tau_NN = (U1 + U2) U_CTC W_i``, the printed update laws 51-52 and 59-60),
keeping only the projection.  ``variant="additive"`` adds the three parts of
eq. (45)-(46): tau_CTC of eq. (23) (the model feed-forward once, CTC's PD
inside it), ``U_SMC = -Lambda_N s - A s - alpha sin s`` (eq. 30-32, 61) and
tau_NN, by default from the paper's network (``net="paper"``: ONE n-10-n
network, Fig. 3, whose input i is joint i's s_i + K_i0 and whose output i is
joint i's tau_NN; ``net="per-joint"`` is the network described above).  The
coherent form above is in no equation of the paper: it is our construction.
``eta_unit="per sample"`` reads the learning rates of eq. (47)-(60) per
sample, as the laws are written (t -> t+1).  The report judges every claim
under each reading; every reading is listed in ``docs/paper-notes.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cache

import numpy as np

from spacearm._fastmath import cos1, sin1
from spacearm._fastmath import tanh as fast_tanh
from spacearm._jit import jit
from spacearm.controllers.base import Controller, gains, logged
from spacearm.layout import Layout
from spacearm.models.backends import model_torque
from spacearm.validation import (
    SpacearmError,
    check_joints,
    check_nonnegative,
    check_pair,
    check_positive,
)

N_HIDDEN = 10
N_INPUT = 4  # s, sin s, q, qd
INPUTS = Layout("nsmctc hidden input", head=(("s", 1), ("sin_s", 1), ("q", 1), ("qd", 1)))
_, Z_S, Z_SIN_S, Z_Q, Z_QD = INPUTS.constants()

PARAMS = Layout(
    "nsmctc",
    head=(("eta_kp", 1), ("eta_kd", 1), ("eta_lam1", 1), ("eta_lam2", 1),   # learning rates
          ("eta_w", 1),
          ("kp_min", 1), ("kp_max", 1), ("kd_min", 1), ("kd_max", 1),         # projection
          ("lam1_min", 1), ("lam1_max", 1), ("lam2_min", 1), ("lam2_max", 1), ("w_max", 1),
          ("adapt_gains", 1), ("adapt_slope", 1), ("network", 1), ("literal", 1),  # flags
          ("ts", 1),       # sample time
          ("lnmax", 1),    # bound on the equivalent slope Lambda_N in the reference (0: none)
          ("v", N_HIDDEN * N_INPUT),   # hidden input weights (4 x 10: per INPUT, its neurons)
          ("bias", N_HIDDEN),          # hidden biases
          ("additive", 1),  # flag: the additive reading of eq. (45)-(46)
          ("paper_net", 1),  # flag: one n-10-n network over every joint's s (Fig. 3)
          ("eta_step", 1),  # what one sample multiplies a learning rate by: Ts or 1
          ("libm", 1)),  # flag: glibc's tanh, sin, cos instead of spacearm._fastmath's
    joint=("kp", "kd", "lam1", "lam2", "A", "alpha", "k1", "k2", "k0"),
    arrays=(("vj", N_HIDDEN),))   # the paper's network: input i -> hidden j weights
(P_HEAD, P_ETA_KP, P_ETA_KD, P_ETA_L1, P_ETA_L2, P_ETA_W, P_KP_MIN, P_KP_MAX, P_KD_MIN,
 P_KD_MAX, P_L1_MIN, P_L1_MAX, P_L2_MIN, P_L2_MAX, P_W_MAX, P_ADAPT_GAINS, P_ADAPT_SLOPE,
 P_NETWORK, P_LITERAL, P_TS, P_LNMAX, P_V, P_BIAS, P_ADDITIVE, P_PAPER_NET, P_ETA_STEP,
 P_LIBM, P_KP, P_KD, P_L1, P_L2, P_A, P_ALPHA, P_K1, P_K2, P_K0, P_VJ) = PARAMS.constants()

STATE = Layout("nsmctc state", head=(("started", 1),),
               joint=("kp", "kd", "lam1", "lam2", "ed_prev", "edd"),
               arrays=(("w", N_HIDDEN),))
S_HEAD, S_INIT, S_KP, S_KD, S_L1, S_L2, S_EDPREV, S_EDD, S_W = STATE.constants()

NSMCTC_LOG = logged(
    "nsmctc", s=("-", "sliding variable s = tanh(Lambda1 e + Lambda2 e') (eq. 27-28)"),
    kp=("1/s²", "proportional gain (adapted, eq. 47-52)"),
    kd=("1/s", "derivative gain (adapted)"),
    lam1=("1/rad", "sliding-layer weight on e, Lambda1 (adapted, eq. 53-61)"),
    lam2=("s/rad", "sliding-layer weight on e', Lambda2 (adapted)"),
    tau_nn=("N m", "network torque (eq. 41, 44)"),
    w=("N m", "first output weight of the network, W-hat (eq. 42)"),
    tau_sw=("N m", "robust sliding torque -A s - alpha sin s (eq. 17)"))
(L_HEAD, L_S, L_KP, L_KD, L_LAM1, L_LAM2, L_TAU_NN, L_W,
 L_TAU_SW) = NSMCTC_LOG.constants()

# a tanh loop over a whole number of SIMD vectors (8 doubles: one AVX-512 register,
# two AVX2 ones) leaves no scalar remainder, whose iterations cost more than a vector's
LANES = 8
PHI_LANES = -(-N_HIDDEN // LANES) * LANES     # the paper network's hidden layer, padded

# the controller's scratch: the paper network's hidden layer (padded), per-joint
# blocks, then the per-joint networks' hidden layers (joint-major, one tanh loop over
# all of them, padded to whole vectors by work_size: the lanes past n * N_HIDDEN are
# computed and never read)
WORK = Layout("nsmctc work", head=(("phi", PHI_LANES),),
              joint=("v", "ar", "vr", "e", "ed", "s", "yv", "extra", "tmp", "sin_s", "cos_s",
                     "lam"),
              arrays=(("hid", N_HIDDEN),))
(W_HEAD, W_PHI, W_V, W_AR, W_VR, W_E, W_ED, W_S, W_YV, W_EXTRA, W_TMP, W_SIN_S, W_COS_S,
 W_LAM, W_HID) = WORK.constants()

VARIANTS = ("coherent", "literal", "additive")
# the network: "per-joint" (one 4-10-1 network per joint over [s, sin s, q, q'],
# ours before issue 21) or "paper" (one n-10-n network, Fig. 3: 2-10-2 on two joints)
NETWORKS = ("per-joint", "paper")

# a learning rate's unit: per second (one sample moves by Ts * eta * gradient)
# or per sample (eq. 47-60 written t -> t+1: one sample moves by eta * gradient)
ETA_UNITS = ("per second", "per sample")


@cache
def paper_hidden(n: int) -> np.ndarray:
    """The input weights of the paper's network, (n inputs, N_HIDDEN hidden),
    input-major: a deterministic seeded spread, as :func:`_default_hidden`
    (drawn once per n; read-only)."""
    rng = np.random.default_rng(20240102)
    return _read_only(rng.normal(0.0, 1.0, size=(n, N_HIDDEN)))


@cache
def _default_hidden() -> np.ndarray:
    """Fixed hidden-layer weights: a deterministic spread over the inputs.

    Hidden neuron j sees ``v_j . z_scaled + b_j``; the directions are drawn
    once from a seeded generator so that every run (and LM tuning) starts
    from the same network (drawn once per process: every simulate packs the
    controller's parameters; read-only).
    """
    rng = np.random.default_rng(20240101)
    v = rng.normal(0.0, 1.0, size=(N_HIDDEN, N_INPUT))
    b = np.linspace(-1.5, 1.5, N_HIDDEN)
    return _read_only(np.concatenate([v.ravel(), b]))


def _read_only(a: np.ndarray) -> np.ndarray:
    a.flags.writeable = False
    return a


@jit(nrt=False, forceinline=True)   # inlined by LLVM: the update loops vectorise
def _clip(v, lo, hi):
    # (for lo <= hi the value of ``lo if v < lo else (hi if v > hi else v)``, nan
    # kept; two selects, which LLVM keeps branch-free in the unrolled update loops)
    v = hi if v > hi else v
    return lo if v < lo else v


@jit(inline="always")
def _padded(m):
    """m rounded up to whole SIMD vectors of LANES doubles."""
    return (m + LANES - 1) // LANES * LANES


@jit(inline="always")
def _block(a, k, n):
    """Per-joint block k of a packed vector with ``n`` joints after its head."""
    return a[W_HEAD + k * n:W_HEAD + (k + 1) * n]


@jit(inline="always")
def _tanh(x, libm):
    return math.tanh(x) if libm else fast_tanh(x)


@jit(inline="always")
def _tanh_all(a, libm):
    """``a[m] = tanh(a[m])`` for every m: one loop per path, so that the fast one
    vectorises (LLVM's SIMD code, no libm call)."""
    if libm:
        for m in range(a.shape[0]):
            a[m] = math.tanh(a[m])
    else:
        for m in range(a.shape[0]):
            a[m] = fast_tanh(a[m])


@jit(inline="always")
def _sincos_all(s, sin_s, cos_s, libm):
    """sin and cos of every s (|s| <= 1: s = tanh(y)), one loop per path."""
    if libm:
        for m in range(s.shape[0]):
            sin_s[m] = math.sin(s[m])
            cos_s[m] = math.cos(s[m])
    else:
        for m in range(s.shape[0]):
            sin_s[m] = sin1(s[m])
            cos_s[m] = cos1(s[m])


@jit(inline="always")
def nsmctc_step(c, model, t, y, r, tau):
    n = tau.shape[0]
    cp, cs, cw, log = c.params, c.state, c.work, c.log
    ts = cp[P_TS]
    adapt_gains = cp[P_ADAPT_GAINS] > 0.5
    adapt_slope = cp[P_ADAPT_SLOPE] > 0.5
    use_net = cp[P_NETWORK] > 0.5
    literal = cp[P_LITERAL] > 0.5
    additive = cp[P_ADDITIVE] > 0.5
    paper_net = cp[P_PAPER_NET] > 0.5
    es = cp[P_ETA_STEP]          # Ts (rates per second) or 1 (per sample)
    started = cs[S_INIT] > 0.5
    v = _block(cw, W_V, n)
    ar = _block(cw, W_AR, n)
    vr = _block(cw, W_VR, n)
    e = _block(cw, W_E, n)
    ed = _block(cw, W_ED, n)
    s = _block(cw, W_S, n)
    yv = _block(cw, W_YV, n)
    extra = _block(cw, W_EXTRA, n)
    tmp = _block(cw, W_TMP, n)
    sin_s = _block(cw, W_SIN_S, n)
    cos_s = _block(cw, W_COS_S, n)
    lam = _block(cw, W_LAM, n)      # the equivalent slope Lambda1 / Lambda2 (eq. 61)
    phi = cw[W_PHI:W_PHI + PHI_LANES]                     # (padded: never read beyond)
    h0 = W_HEAD + W_HID * n
    hid = cw[h0:h0 + _padded(n * N_HIDDEN)]
    libm = cp[P_LIBM] > 0.5
    for i in range(n):
        e[i] = y[i] - r[i]                                   # eq. (4)
        ed[i] = y[n + i] - r[n + i]                          # eq. (5)
        kp = cs[S_HEAD + S_KP * n + i]
        kd = cs[S_HEAD + S_KD * n + i]
        lam_eq = cs[S_HEAD + S_L1 * n + i] / cs[S_HEAD + S_L2 * n + i]   # eq. (61)
        lam[i] = lam_eq
        if literal:
            v[i] = r[2 * n + i] - kd * ed[i] - kp * e[i]     # eq. (22)-(23)
            vr[i] = r[n + i] - lam_eq * e[i]                 # eq. (8)
            ar[i] = r[2 * n + i] - lam_eq * ed[i]            # eq. (9)
        elif additive:
            # tau_CTC of eq. (23): the model feed-forward once, CTC's PD inside it
            v[i] = r[2 * n + i] - kd * ed[i] - kp * e[i]     # eq. (22)-(23)
        else:
            # one model feed-forward for CTC and SMC: the sliding reference of
            # eq. (8)-(9) with the (bounded) equivalent slope, plus CTC's PD (eq. 22)
            lam_c = lam_eq if cp[P_LNMAX] <= 0.0 else min(lam_eq, cp[P_LNMAX])  # slope_max
            vr[i] = r[n + i] - lam_c * e[i]                  # eq. (8)
            v[i] = r[2 * n + i] - lam_c * ed[i] - kd * ed[i] - kp * e[i]  # eq. (9) + (22)
    # the model's torque first: it needs none of the network, so the processor runs
    # it beside the chain of tanh that follows (placed after it, the chain's length
    # of code kept it out of the window of instructions in flight)
    q = y[0:n]
    qd = y[n:2 * n]
    if literal:
        # tau_CTC of eq. (23) plus tau_SMC of eq. (17): the model twice
        model_torque(model, q, qd, v, qd, tau)
        model_torque(model, q, qd, ar, vr, tmp)
        for i in range(n):
            tau[i] = tau[i] + tmp[i]
    elif additive:
        model_torque(model, q, qd, v, qd, tau)                      # tau_CTC, eq. (23)
    else:
        model_torque(model, q, qd, v, vr, tau)
    # then every tanh of the step, each layer in one loop (vectorised by LLVM with
    # the fast tanh): the sliding layer, then the network's hidden layer
    for i in range(n):
        yv[i] = (cs[S_HEAD + S_L1 * n + i] * e[i]
                 + cs[S_HEAD + S_L2 * n + i] * ed[i])        # eq. (27)
        s[i] = yv[i]
    _tanh_all(s, libm)                                       # eq. (28)
    _sincos_all(s, sin_s, cos_s, libm)
    if use_net and paper_net and not literal:
        # the paper's network (Fig. 3): one hidden layer of 10 tanh neurons over
        # every joint's sliding variable plus its offset K_i0 (eq. 28-31)
        # (input-major: the neurons of one input in one vectorised loop, each
        # neuron's sum in the order bias + input 0 + input 1 + ... as before)
        for j in range(N_HIDDEN):
            phi[j] = cp[P_BIAS + j]
        for i in range(n):
            x_i = s[i] + cp[P_HEAD + P_K0 * n + i]
            vj = P_HEAD + P_VJ * n + i * N_HIDDEN
            for j in range(N_HIDDEN):
                phi[j] += cp[vj + j] * x_i
        _tanh_all(phi, libm)
    elif use_net and not literal:
        # one network per joint over z = [s, sin s, q [rad], qd [rad/s]] (eq. 29)
        # (the weights input-major, PARAMS "v": one vectorised loop per joint)
        for i in range(n):
            k0_i = cp[P_HEAD + P_K0 * n + i]
            s_i, sin_i, q_i, qd_i = s[i], sin_s[i], y[i], y[n + i]
            h = hid[i * N_HIDDEN:(i + 1) * N_HIDDEN]   # (views: indices LLVM sees >= 0)
            for j in range(N_HIDDEN):
                h[j] = (
                    cp[P_V + Z_S * N_HIDDEN + j] * s_i + cp[P_V + Z_SIN_S * N_HIDDEN + j] * sin_i
                    + cp[P_V + Z_Q * N_HIDDEN + j] * q_i + cp[P_V + Z_QD * N_HIDDEN + j] * qd_i
                    + cp[P_BIAS + j] + k0_i)
        _tanh_all(hid, libm)                                 # eq. (29)-(32)
    for i in range(n):
        # e'' estimate (eq. 24-25): filtered backward difference of e'
        k_edd = S_HEAD + S_EDD * n + i
        k_edp = S_HEAD + S_EDPREV * n + i
        if started:
            raw = (ed[i] - cs[k_edp]) / ts
            cs[k_edd] += 0.1 * (raw - cs[k_edd])
        cs[k_edp] = ed[i]
        kp = cs[S_HEAD + S_KP * n + i]
        kd = cs[S_HEAD + S_KD * n + i]
        l1 = cs[S_HEAD + S_L1 * n + i]
        l2 = cs[S_HEAD + S_L2 * n + i]
        a_i = cp[P_HEAD + P_A * n + i]
        alpha_i = cp[P_HEAD + P_ALPHA * n + i]
        k0_i = cp[P_HEAD + P_K0 * n + i]
        lam_eq = lam[i]                                      # eq. (61), before the updates
        sw = -a_i * s[i] - alpha_i * sin_s[i]                # eq. (17)
        lam_s = 0.0
        if additive:
            # U_SMC: -Lambda_N s of eq. (30)-(32), (61) beside -A s - alpha sin s
            lam_s = lam_eq if cp[P_LNMAX] <= 0.0 else min(lam_eq, cp[P_LNMAX])
            sw = sw - lam_s * s[i]
        # network
        tau_nn = 0.0
        w0 = S_HEAD + S_W * n + i * N_HIDDEN
        w = cs[w0:w0 + N_HIDDEN]
        h = hid[i * N_HIDDEN:(i + 1) * N_HIDDEN]
        if use_net:
            if literal:
                # eq. (30)-(31), (41)-(44): U1, U2, U_CTC = W-hat (e + e' + e''),
                # tau_NN = (U1 + U2) U_CTC W_i, one scalar weight (the first)
                u1 = -lam_eq * s[i] - lam_eq * k0_i
                u2 = -lam_eq * sin_s[i] - lam_eq * k0_i
                u_ctc = cs[w0] * (e[i] + ed[i] + cs[k_edd])
                tau_nn = (u1 + u2) * u_ctc * 0.5 * e[i] * e[i]
            elif paper_net:
                for j in range(N_HIDDEN):                    # output neuron i (eq. 41, 44)
                    tau_nn += w[j] * phi[j]
            else:
                for j in range(N_HIDDEN):
                    tau_nn += w[j] * h[j]                    # eq. (41), (44)
        extra[i] = sw + tau_nn
        log[L_HEAD + L_S * n + i] = s[i]
        log[L_HEAD + L_KP * n + i] = kp
        log[L_HEAD + L_KD * n + i] = kd
        log[L_HEAD + L_LAM1 * n + i] = l1
        log[L_HEAD + L_LAM2 * n + i] = l2
        log[L_HEAD + L_TAU_NN * n + i] = tau_nn
        log[L_HEAD + L_W * n + i] = cs[w0]
        log[L_HEAD + L_TAU_SW * n + i] = sw
        # --- adaptation for sample t+1 (eq. 42, 47-61), then projection ---
        if use_net:
            sig = cp[P_HEAD + P_K1 * n + i] * e[i] + cp[P_HEAD + P_K2 * n + i] * ed[i]
            wmax = cp[P_W_MAX]
            if literal:
                cs[w0] = _clip(cs[w0] + ts * cp[P_ETA_W] * sig, -wmax, wmax)  # eq. (42)
            elif not paper_net:
                for j in range(N_HIDDEN):
                    w[j] = _clip(w[j] - ts * cp[P_ETA_W] * h[j] * sig, -wmax, wmax)  # eq. (42)
            else:
                for j in range(N_HIDDEN):
                    w[j] = _clip(w[j] - ts * cp[P_ETA_W] * phi[j] * sig, -wmax, wmax)  # eq. (42)
        sech2 = 1.0 - s[i] * s[i]  # f'(y) = 1 - tanh(y)^2 = 4e^{-2y}/(1+e^{-2y})^2
        if adapt_gains:
            if literal:
                kp_new = kp + es * cp[P_ETA_KP] * e[i] * s[i]            # eq. (51)
                kd_new = kd + es * cp[P_ETA_KD] * e[i] * ed[i] * sin_s[i]  # eq. (52)
            else:
                # dW/dKp = e * 1 * dtau/dKp = -e^2 ; dW/dKd = -e e'; rates per second
                kp_new = kp + es * cp[P_ETA_KP] * e[i] * e[i]            # eq. (47), (49)
                kd_new = kd + es * cp[P_ETA_KD] * e[i] * ed[i]       # eq. (48), (50)
            cs[S_HEAD + S_KP * n + i] = _clip(kp_new, cp[P_KP_MIN], cp[P_KP_MAX])
            cs[S_HEAD + S_KD * n + i] = _clip(kd_new, cp[P_KD_MIN], cp[P_KD_MAX])
        if adapt_slope:
            if literal:
                g = kp + kd * (1.0 - _tanh(s[i], libm) ** 2)  # eq. (56): 4e^{-2s}/(1+e^{-2s})^2
            else:
                # dtau/ds = -(A + alpha cos s); ds/dy = f'(y)
                # dtau/ds = -(Lambda_N + A + alpha cos s) (additive: Lambda_N held)
                g = (a_i + alpha_i * cos_s[i] + lam_s) * sech2
            l1_new = l1 + es * cp[P_ETA_L1] * e[i] * e[i] * g        # eq. (59)
            l2_new = l2 + es * cp[P_ETA_L2] * e[i] * ed[i] * g       # eq. (60)
            cs[S_HEAD + S_L1 * n + i] = _clip(l1_new, cp[P_L1_MIN], cp[P_L1_MAX])
            cs[S_HEAD + S_L2 * n + i] = _clip(l2_new, cp[P_L2_MIN], cp[P_L2_MAX])
    cs[S_INIT] = 1.0
    for i in range(n):
        tau[i] = tau[i] + extra[i]                                   # eq. (45)-(46)


@dataclass(frozen=True)
class NSMCTC(Controller):
    """Neural-network sliding-mode computed-torque control (paper sec. 3.3-3.5).

    Parameters
    ----------
    kp, kd : float or one per joint
        Initial CTC gains [1/s^2], [1/s] (paper: 12.5).
    lam1, lam2 : float or one per joint
        Initial sliding-layer weights on e [1/rad] and e' [s/rad]
        (paper: Lambda_i = [100, 0.05]).
    A, alpha : float or one per joint
        Robust sliding gains [N m] (paper: A = [12.5, 15], alpha = 0.05; the
        defaults are one number for every joint, 12.5 and 0.05).
    k1, k2 : float or one per joint
        Weights of e and e' in the adaptation signal of eq. (42) (paper: 100).
    eta_kp, eta_kd, eta_lam1, eta_lam2 : float
        Learning rates of eq. (47)-(60) (paper: 0.7), per second: one sample
        moves a gain by ``Ts * eta * gradient``.
    eta_w : float
        Learning rate of the network weights, eq. (42) [N m/(rad s)] per unit
        of ``k1 e + k2 e'``; default the paper's alpha = 0.05 of eq. (42).
    k0 : float or one per joint
        Offset signal K_i0 of eq. (29)-(31) (paper: 0.001).
    kp_box, kd_box, lam1_box, lam2_box : (float, float)
        Projection bounds [min, max] of each adapted quantity.
    w_max : float
        Bound on each network output weight [N m].
    slope_max : float, optional
        Bound on the equivalent slope Lambda_N = Lambda1/Lambda2 (eq. 61) used in
        the sliding reference [1/s]; default none (the paper's 2000 1/s as
        given, which a sampled loop follows for Ts <= ~0.1 ms). A real 1 kHz
        loop needs one (``paper-1khz``: 200 1/s = 0.2 / Ts).
    adapt_gains, adapt_slope, network : bool
        Switch off each adaptive part (ablation).
    variant : str
        ``"coherent"`` (default), ``"literal"`` (the printed equations) or
        ``"additive"`` (eq. 45-46 as three added parts: tau_CTC of eq. 23 with
        the model feed-forward once, U_SMC = -Lambda_N s - A s - alpha sin s,
        tau_NN).
    net : str, optional
        The network: ``"paper"`` (one n-10-n network, Fig. 3: its inputs are
        the joints' sliding variables s_i + K_i0, its outputs the joints'
        tau_NN) or ``"per-joint"`` (one network per joint over
        [s, sin s, q, q']); default ``"paper"`` for the additive reading,
        ``"per-joint"`` for the others (the literal reading has its own
        eq. 44 product and ignores it).
    eta_unit : str
        ``"per second"`` (default: one sample moves a gain or slope by
        ``Ts * eta * gradient``) or ``"per sample"`` (eq. 47-60 written
        t -> t+1 read literally: ``eta * gradient``); eta_w stays per second.
    libm : bool
        Compute tanh, sin and cos with glibc (``math.tanh``, ...: the results of
        spacearm before issue 22) instead of :mod:`spacearm._fastmath`'s
        straight-line arithmetic, which LLVM vectorises (default False: within
        ``MAX_ULP`` and ``MAX_ULP_SINCOS`` ulps of glibc's; a 10 s paper run
        agrees with the libm one within 1e-13).
    w0 : float, or 10 floats per joint
        Initial output weights (joint-major); tuned by Levenberg-Marquardt.
    hidden_scale : float
        Factor on the fixed hidden-layer input weights (ours: 1; the paper
        gives none).
    state_inputs : bool
        Feed q and q' to the hidden layer besides eq. (29)'s s and sin s
        (ours: True).
    """

    kp: float | tuple[float, ...] = 12.5
    kd: float | tuple[float, ...] = 12.5
    lam1: float | tuple[float, ...] = 100.0
    lam2: float | tuple[float, ...] = 0.05
    A: float | tuple[float, ...] = 12.5
    alpha: float | tuple[float, ...] = 0.05
    k1: float | tuple[float, ...] = 100.0
    k2: float | tuple[float, ...] = 100.0
    eta_kp: float = 0.7
    eta_kd: float = 0.7
    eta_lam1: float = 0.7
    eta_lam2: float = 0.7
    eta_w: float = 0.05
    k0: float | tuple[float, ...] = 0.001
    kp_box: tuple[float, float] = (1.0, 400.0)
    kd_box: tuple[float, float] = (1.0, 60.0)
    lam1_box: tuple[float, float] = (1.0, 400.0)
    lam2_box: tuple[float, float] = (0.01, 1.0)
    w_max: float = 20.0
    slope_max: float | None = None
    adapt_gains: bool = True
    adapt_slope: bool = True
    network: bool = True
    variant: str = "coherent"
    net: str | None = None
    eta_unit: str = "per second"
    libm: bool = False
    w0: float | tuple[float, ...] = 0.0
    hidden_scale: float = 1.0
    state_inputs: bool = True

    step = nsmctc_step
    LOG = NSMCTC_LOG
    JOINT_FIELDS = ("kp", "kd", "lam1", "lam2", "A", "alpha", "k1", "k2", "k0")
    JOINT_ARRAYS = {"w0": N_HIDDEN}

    def __post_init__(self) -> None:
        for name in ("kp", "kd", "A", "alpha", "k1", "k2", "k0"):
            object.__setattr__(self, name, gains(name, getattr(self, name)))
        for name in ("lam1", "lam2"):
            object.__setattr__(self, name, gains(name, getattr(self, name), positive=True))
        if self.slope_max is not None:
            object.__setattr__(self, "slope_max", check_positive("slope_max", self.slope_max))
        for name in ("eta_kp", "eta_kd", "eta_lam1", "eta_lam2", "eta_w", "w_max",
                     "hidden_scale"):
            object.__setattr__(self, name, check_nonnegative(name, getattr(self, name)))
        for name in ("kp_box", "kd_box", "lam1_box", "lam2_box"):
            lo, hi = check_pair(name, getattr(self, name))
            if not 0 <= lo <= hi:
                raise SpacearmError(f"{name}: expected 0 <= min <= max, got {(lo, hi)!r}")
            object.__setattr__(self, name, (lo, hi))
        for name in ("kp", "kd", "lam1", "lam2"):
            lo, hi = getattr(self, f"{name}_box")
            v = getattr(self, name)
            if not all(lo <= x <= hi for x in np.atleast_1d(v)):
                raise SpacearmError(
                    f"{name}: expected initial values inside {name}_box {[lo, hi]}, got {v!r}")
        if self.lam2_box[0] <= 0:
            raise SpacearmError(
                f"lam2_box: expected a minimum > 0 (Lambda1/Lambda2 divides by it), "
                f"got {self.lam2_box!r}")
        if self.variant not in VARIANTS:
            raise SpacearmError(
                f"variant: expected one of {', '.join(VARIANTS)}, got {self.variant!r}")
        if self.net is None:
            object.__setattr__(self, "net",
                               "paper" if self.variant == "additive" else "per-joint")
        if self.net not in NETWORKS:
            raise SpacearmError(f"net: expected one of {', '.join(NETWORKS)}, got {self.net!r}")
        if self.eta_unit not in ETA_UNITS:
            raise SpacearmError(
                f"eta_unit: expected one of {', '.join(ETA_UNITS)}, got {self.eta_unit!r}")
        if not isinstance(self.libm, (bool, np.bool_)):
            raise SpacearmError(f"libm: expected true or false, got {self.libm!r}")
        w0 = np.atleast_1d(np.asarray(check_joints("w0", self.w0), dtype=float))
        n = self.n_joints
        if w0.size not in (1, n * N_HIDDEN) or not np.all(np.isfinite(w0)):
            raise SpacearmError(
                f"w0: expected one number or {n * N_HIDDEN} finite numbers ({N_HIDDEN} per "
                f"joint), got {w0.size}")
        object.__setattr__(self, "w0", float(w0[0]) if w0.size == 1 and np.ndim(self.w0) == 0
                           else tuple(float(x) for x in w0))
        super().__post_init__()

    def work_size(self) -> int:
        n = self.n_joints
        return WORK.size(n) + _padded.py_func(n * N_HIDDEN) - n * N_HIDDEN

    def params_vector(self) -> np.ndarray:
        hidden = _default_hidden()
        v = hidden[:N_HIDDEN * N_INPUT].reshape(N_HIDDEN, N_INPUT) * self.hidden_scale
        if not self.state_inputs:  # the hidden layer sees s and sin s only (eq. 29)
            v[:, 2:] = 0.0
        return PARAMS.pack(
            self.n_joints,
            eta_kp=self.eta_kp, eta_kd=self.eta_kd, eta_lam1=self.eta_lam1,
            eta_lam2=self.eta_lam2, eta_w=self.eta_w,
            kp_min=self.kp_box[0], kp_max=self.kp_box[1], kd_min=self.kd_box[0],
            kd_max=self.kd_box[1], lam1_min=self.lam1_box[0], lam1_max=self.lam1_box[1],
            lam2_min=self.lam2_box[0], lam2_max=self.lam2_box[1], w_max=self.w_max,
            adapt_gains=self.adapt_gains, adapt_slope=self.adapt_slope, network=self.network,
            literal=self.variant == "literal",
            additive=self.variant == "additive", paper_net=self.net == "paper",
            eta_step=self.sample_time if self.eta_unit == "per second" else 1.0,
            libm=self.libm,
            vj=(paper_hidden(self.n_joints) * self.hidden_scale).ravel(),
            ts=self.sample_time,
            lnmax=self.slope_max if self.slope_max is not None else 0.0,   # 0: none
            v=v.T.ravel(), bias=hidden[N_HIDDEN * N_INPUT:],   # input-major
            kp=self.kp, kd=self.kd, lam1=self.lam1, lam2=self.lam2, A=self.A,
            alpha=self.alpha, k1=self.k1, k2=self.k2, k0=self.k0)

    def w0_values(self) -> np.ndarray:
        """The initial output weights, N_HIDDEN per joint (joint-major)."""
        w0 = np.asarray(self.w0, float).ravel()
        return np.full(self.n_joints * N_HIDDEN, w0[0]) if w0.size == 1 else w0.copy()

    def initial_state(self) -> np.ndarray:
        return STATE.pack(self.n_joints, kp=self.kp, kd=self.kd, lam1=self.lam1,
                          lam2=self.lam2, w=self.w0_values())

    def state_names(self) -> tuple[str, ...]:
        return STATE.names(self.n_joints)
