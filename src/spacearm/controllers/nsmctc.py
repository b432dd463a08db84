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
keeping only the projection; the report shows both.  Every reading is listed
in ``docs/paper-notes.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from spacearm._jit import jit
from spacearm.controllers.base import CTRL_NSMCTC, Controller, gains
from spacearm.models.compiled import CTRL_WORK, joint_model_terms
from spacearm.validation import SpacearmError, check_nonnegative, check_pair, check_positive

N_HIDDEN = 10
N_INPUT = 4  # s, sin s, q, qd

# parameter vector layout
_P_KP, _P_KD, _P_L1, _P_L2, _P_A, _P_ALPHA, _P_K1, _P_K2 = 0, 2, 4, 6, 8, 10, 12, 14
_P_ETA = 16        # eta_kp, eta_kd, eta_l1, eta_l2, eta_w
_P_K0 = 21         # offset K_i0 (2)
_P_BOX = 23        # kp_min, kp_max, kd_min, kd_max, l1_min, l1_max, l2_min, l2_max, w_max
_P_FLAGS = 32      # adapt_gains, adapt_slope, network, literal
_P_TS = 36         # sample time
_P_LNMAX = 37      # bound on the equivalent slope Lambda_N used in the reference (0: none)
_P_V = 38          # hidden input weights (10 x 4), then biases (10)
_P_SIZE = _P_V + N_HIDDEN * N_INPUT + N_HIDDEN

# state vector layout
_S_KP, _S_KD, _S_L1, _S_L2 = 0, 2, 4, 6
_S_W = 8                        # W-hat, joint-major (2 x 10)
_S_EDPREV = _S_W + 2 * N_HIDDEN  # previous e' (2)
_S_EDD = _S_EDPREV + 2           # filtered e'' (2)
_S_INIT = _S_EDD + 2             # 0 before the first sample
_S_SIZE = _S_INIT + 1

VARIANTS = ("coherent", "literal")


def _default_hidden() -> np.ndarray:
    """Fixed hidden-layer weights: a deterministic spread over the inputs.

    Hidden neuron j sees ``v_j . z_scaled + b_j``; the directions are drawn
    once from a seeded generator so that every run (and LM tuning) starts
    from the same network.
    """
    rng = np.random.default_rng(20240101)
    v = rng.normal(0.0, 1.0, size=(N_HIDDEN, N_INPUT))
    b = np.linspace(-1.5, 1.5, N_HIDDEN)
    return np.concatenate([v.ravel(), b])


@dataclass(frozen=True)
class NSMCTC(Controller):
    """Neural-network sliding-mode computed-torque control (paper sec. 3.3-3.5).

    Parameters
    ----------
    kp, kd : (float, float)
        Initial CTC gains [1/s^2], [1/s] (paper: 12.5).
    lam1, lam2 : (float, float)
        Initial sliding-layer weights on e [1/rad] and e' [s/rad]
        (paper: Lambda_i = [100, 0.05]).
    A, alpha : (float, float)
        Robust sliding gains [N m] (paper: A = [12.5, 15], alpha = 0.05).
    k1, k2 : (float, float)
        Weights of e and e' in the adaptation signal of eq. (42) (paper: 100).
    eta_kp, eta_kd, eta_lam1, eta_lam2 : float
        Learning rates of eq. (47)-(60) (paper: 0.7), per second: one sample
        moves a gain by ``Ts * eta * gradient``.
    eta_w : float
        Learning rate of the network weights, eq. (42) [N m/(rad s)] per unit
        of ``k1 e + k2 e'``; default the paper's alpha = 0.05 of eq. (42).
    k0 : (float, float)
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
        ``"coherent"`` (default) or ``"literal"`` (the printed equations).
    w0 : tuple of 20 floats
        Initial output weights (joint-major); tuned by Levenberg-Marquardt.
    hidden_scale : float
        Factor on the fixed hidden-layer input weights (ours: 1; the paper
        gives none).
    state_inputs : bool
        Feed q and q' to the hidden layer besides eq. (29)'s s and sin s
        (ours: True).
    """

    kp: tuple[float, float] = (12.5, 12.5)
    kd: tuple[float, float] = (12.5, 12.5)
    lam1: tuple[float, float] = (100.0, 100.0)
    lam2: tuple[float, float] = (0.05, 0.05)
    A: tuple[float, float] = (12.5, 15.0)
    alpha: tuple[float, float] = (0.05, 0.05)
    k1: tuple[float, float] = (100.0, 100.0)
    k2: tuple[float, float] = (100.0, 100.0)
    eta_kp: float = 0.7
    eta_kd: float = 0.7
    eta_lam1: float = 0.7
    eta_lam2: float = 0.7
    eta_w: float = 0.05
    k0: tuple[float, float] = (0.001, 0.001)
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
    w0: tuple[float, ...] = field(default=(0.0,) * (2 * N_HIDDEN))
    hidden_scale: float = 1.0
    state_inputs: bool = True

    code = CTRL_NSMCTC

    def __post_init__(self) -> None:
        super().__post_init__()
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
            if not all(lo <= x <= hi for x in v):
                raise SpacearmError(
                    f"{name}: expected initial values inside {name}_box {[lo, hi]}, got {v!r}")
        if self.lam2_box[0] <= 0:
            raise SpacearmError(
                f"lam2_box: expected a minimum > 0 (Lambda1/Lambda2 divides by it), "
                f"got {self.lam2_box!r}")
        if self.variant not in VARIANTS:
            raise SpacearmError(
                f"variant: expected one of {', '.join(VARIANTS)}, got {self.variant!r}")
        w0 = np.asarray(self.w0, dtype=float).ravel()
        if w0.shape != (2 * N_HIDDEN,) or not np.all(np.isfinite(w0)):
            raise SpacearmError(
                f"w0: expected {2 * N_HIDDEN} finite numbers, got shape {w0.shape}")
        object.__setattr__(self, "w0", tuple(float(v) for v in w0))

    def params_vector(self) -> np.ndarray:
        p = np.zeros(_P_SIZE)
        p[_P_KP:_P_KP + 2] = self.kp
        p[_P_KD:_P_KD + 2] = self.kd
        p[_P_L1:_P_L1 + 2] = self.lam1
        p[_P_L2:_P_L2 + 2] = self.lam2
        p[_P_A:_P_A + 2] = self.A
        p[_P_ALPHA:_P_ALPHA + 2] = self.alpha
        p[_P_K1:_P_K1 + 2] = self.k1
        p[_P_K2:_P_K2 + 2] = self.k2
        p[_P_ETA:_P_ETA + 5] = (self.eta_kp, self.eta_kd, self.eta_lam1,
                                self.eta_lam2, self.eta_w)
        p[_P_K0:_P_K0 + 2] = self.k0
        p[_P_BOX:_P_BOX + 9] = (*self.kp_box, *self.kd_box, *self.lam1_box,
                                *self.lam2_box, self.w_max)
        p[_P_FLAGS:_P_FLAGS + 4] = (self.adapt_gains, self.adapt_slope, self.network,
                                    self.variant == "literal")
        p[_P_TS] = self.sample_time
        p[_P_LNMAX] = self.slope_max if self.slope_max is not None else 0.0  # 0: none
        v = _default_hidden()
        v[:N_HIDDEN * N_INPUT] *= self.hidden_scale
        if not self.state_inputs:  # the hidden layer sees s and sin s only (eq. 29)
            v[:N_HIDDEN * N_INPUT].reshape(N_HIDDEN, N_INPUT)[:, 2:] = 0.0
        p[_P_V:] = v
        return p

    def initial_state(self) -> np.ndarray:
        cs = np.zeros(_S_SIZE)
        cs[_S_KP:_S_KP + 2] = self.kp
        cs[_S_KD:_S_KD + 2] = self.kd
        cs[_S_L1:_S_L1 + 2] = self.lam1
        cs[_S_L2:_S_L2 + 2] = self.lam2
        cs[_S_W:_S_W + 2 * N_HIDDEN] = self.w0
        return cs

    @staticmethod
    def state_names() -> tuple[str, ...]:
        w = tuple(f"w{i + 1}_{j + 1}" for i in range(2) for j in range(N_HIDDEN))
        return ("kp1", "kp2", "kd1", "kd2", "lam1_1", "lam1_2", "lam2_1", "lam2_2",
                *w, "ed_prev1", "ed_prev2", "edd1", "edd2", "started")


@jit
def _clip(v, lo, hi):
    return lo if v < lo else (hi if v > hi else v)


@jit(inline="always")
def nsmctc_step(cp, cs, model, mp, t, y, r, work, M, C, G, tau, log):
    joint_model_terms(model, mp, y[0], y[1], y[2], y[3], work, M, C, G)
    ts = cp[_P_TS]
    adapt_gains = cp[_P_FLAGS] > 0.5
    adapt_slope = cp[_P_FLAGS + 1] > 0.5
    use_net = cp[_P_FLAGS + 2] > 0.5
    literal = cp[_P_FLAGS + 3] > 0.5
    started = cs[_S_INIT] > 0.5
    v = work[CTRL_WORK:CTRL_WORK + 2]
    ar = work[CTRL_WORK + 2:CTRL_WORK + 4]
    vr = work[CTRL_WORK + 4:CTRL_WORK + 6]
    e = work[CTRL_WORK + 6:CTRL_WORK + 8]
    ed = work[CTRL_WORK + 8:CTRL_WORK + 10]
    s = work[CTRL_WORK + 10:CTRL_WORK + 12]
    yv = work[CTRL_WORK + 12:CTRL_WORK + 14]
    extra = work[CTRL_WORK + 14:CTRL_WORK + 16]
    phi = work[CTRL_WORK + 16:CTRL_WORK + 16 + N_HIDDEN]
    for i in range(2):
        e[i] = y[i] - r[i]                                   # eq. (4)
        ed[i] = y[2 + i] - r[2 + i]                          # eq. (5)
        # e'' estimate (eq. 24-25): filtered backward difference of e'
        if started:
            raw = (ed[i] - cs[_S_EDPREV + i]) / ts
            cs[_S_EDD + i] += 0.1 * (raw - cs[_S_EDD + i])
        cs[_S_EDPREV + i] = ed[i]
        kp = cs[_S_KP + i]
        kd = cs[_S_KD + i]
        l1 = cs[_S_L1 + i]
        l2 = cs[_S_L2 + i]
        yv[i] = l1 * e[i] + l2 * ed[i]                       # eq. (27)
        s[i] = math.tanh(yv[i])                              # eq. (28)
        lam_eq = l1 / l2                                     # eq. (61)
        if literal:
            v[i] = r[4 + i] - kd * ed[i] - kp * e[i]         # eq. (22)-(23)
            vr[i] = r[2 + i] - lam_eq * e[i]                 # eq. (8)
            ar[i] = r[4 + i] - lam_eq * ed[i]                # eq. (9)
        else:
            # one model feed-forward for CTC and SMC: the sliding reference of
            # eq. (8)-(9) with the (bounded) equivalent slope, plus CTC's PD (eq. 22)
            lam_c = lam_eq if cp[_P_LNMAX] <= 0.0 else min(lam_eq, cp[_P_LNMAX])  # slope_max
            vr[i] = r[2 + i] - lam_c * e[i]                  # eq. (8)
            v[i] = r[4 + i] - lam_c * ed[i] - kd * ed[i] - kp * e[i]  # eq. (9) + (22)
        sw = -cp[_P_A + i] * s[i] - cp[_P_ALPHA + i] * math.sin(s[i])  # eq. (17)
        # network
        tau_nn = 0.0
        if use_net:
            w = cs[_S_W + i * N_HIDDEN:_S_W + (i + 1) * N_HIDDEN]
            if literal:
                # eq. (30)-(31), (41)-(44): U1, U2, U_CTC = W-hat (e + e' + e''),
                # tau_NN = (U1 + U2) U_CTC W_i, one scalar weight (w[0])
                u1 = -lam_eq * s[i] - lam_eq * cp[_P_K0 + i]
                u2 = -lam_eq * math.sin(s[i]) - lam_eq * cp[_P_K0 + i]
                u_ctc = w[0] * (e[i] + ed[i] + cs[_S_EDD + i])
                tau_nn = (u1 + u2) * u_ctc * 0.5 * e[i] * e[i]
            else:
                z0 = s[i]            # the inputs: s, sin s, q [rad], qd [rad/s]
                z1 = math.sin(s[i])
                z2 = y[i]
                z3 = y[2 + i]
                for j in range(N_HIDDEN):
                    base = _P_V + j * N_INPUT
                    a = (cp[base] * z0 + cp[base + 1] * z1 + cp[base + 2] * z2
                         + cp[base + 3] * z3
                         + cp[_P_V + N_HIDDEN * N_INPUT + j] + cp[_P_K0 + i])
                    phi[j] = math.tanh(a)                    # eq. (29)-(32)
                    tau_nn += w[j] * phi[j]                  # eq. (41), (44)
        extra[i] = sw + tau_nn
        log[i] = s[i]
        log[2 + i] = kp
        log[4 + i] = kd
        log[6 + i] = l1
        log[8 + i] = l2
        log[10 + i] = tau_nn
        log[12 + i] = cs[_S_W + i * N_HIDDEN]
        log[14 + i] = sw
        # --- adaptation for sample t+1 (eq. 42, 47-61), then projection ---
        if use_net:
            sig = cp[_P_K1 + i] * e[i] + cp[_P_K2 + i] * ed[i]
            wmax = cp[_P_BOX + 8]
            if literal:
                k = _S_W + i * N_HIDDEN
                cs[k] = _clip(cs[k] + ts * cp[_P_ETA + 4] * sig, -wmax, wmax)  # eq. (42)
            else:
                for j in range(N_HIDDEN):
                    k = _S_W + i * N_HIDDEN + j
                    cs[k] = _clip(cs[k] - ts * cp[_P_ETA + 4] * phi[j] * sig,
                                  -wmax, wmax)                # eq. (42)
        sech2 = 1.0 - s[i] * s[i]  # f'(y) = 1 - tanh(y)^2 = 4e^{-2y}/(1+e^{-2y})^2
        if adapt_gains:
            if literal:
                kp_new = kp + ts * cp[_P_ETA] * e[i] * s[i]            # eq. (51)
                kd_new = kd + ts * cp[_P_ETA + 1] * e[i] * ed[i] * math.sin(s[i])  # eq. (52)
            else:
                # dW/dKp = e * 1 * dtau/dKp = -e^2 ; dW/dKd = -e e'; rates per second
                kp_new = kp + ts * cp[_P_ETA] * e[i] * e[i]            # eq. (47), (49)
                kd_new = kd + ts * cp[_P_ETA + 1] * e[i] * ed[i]       # eq. (48), (50)
            cs[_S_KP + i] = _clip(kp_new, cp[_P_BOX], cp[_P_BOX + 1])
            cs[_S_KD + i] = _clip(kd_new, cp[_P_BOX + 2], cp[_P_BOX + 3])
        if adapt_slope:
            if literal:
                g = kp + kd * (1.0 - math.tanh(s[i]) ** 2)  # eq. (56): 4e^{-2s}/(1+e^{-2s})^2
            else:
                # dtau/ds = -(A + alpha cos s); ds/dy = f'(y)
                g = (cp[_P_A + i] + cp[_P_ALPHA + i] * math.cos(s[i])) * sech2
            l1_new = l1 + ts * cp[_P_ETA + 2] * e[i] * e[i] * g        # eq. (59)
            l2_new = l2 + ts * cp[_P_ETA + 3] * e[i] * ed[i] * g       # eq. (60)
            cs[_S_L1 + i] = _clip(l1_new, cp[_P_BOX + 4], cp[_P_BOX + 5])
            cs[_S_L2 + i] = _clip(l2_new, cp[_P_BOX + 6], cp[_P_BOX + 7])
    cs[_S_INIT] = 1.0
    for i in range(2):
        if literal:
            # tau_CTC of eq. (23) plus tau_SMC of eq. (17): the model twice
            t_i = (M[i, 0] * v[0] + M[i, 1] * v[1]
                   + C[i, 0] * y[2] + C[i, 1] * y[3] + G[i])
            t_i += (M[i, 0] * ar[0] + M[i, 1] * ar[1] + C[i, 0] * vr[0]
                    + C[i, 1] * vr[1] + G[i])
        else:
            t_i = (M[i, 0] * v[0] + M[i, 1] * v[1]
                   + C[i, 0] * vr[0] + C[i, 1] * vr[1] + G[i])
        tau[i] = t_i + extra[i]                                      # eq. (45)-(46)
