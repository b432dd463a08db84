"""The compiled closed loop: plant + controller + RK4, over time and a batch.

One kernel serves every plant, controller and caller (a single run is a
batch of one), compiled once per (plant, controller, model) combination and
cached on disk.  Everything that varies is data: integer codes pick the plant
(``PLANT_*``), the controller (its code in the registry) and its model
(``MODEL_*``); float vectors with named layouts carry parameters.

Per control sample k (t_k = t0 + k Ts, Ts = n_sub dt), for n joints:

1. measure the joints ``y = (q, qd)`` (+ Gaussian noise, delayed by d samples);
2. the controller computes ``tau`` from ``y``, the reference at ``t_k`` and its
   own state (updated in place once per sample);
3. the actuator scales and saturates it; it is held for ``n_sub`` RK4 steps
   of ``dt`` (zero-order hold) while the disturbance T_d(t) acts inside
   every RK4 stage: ``M qdd + h + T_d = tau`` (paper eq. 2);
4. the run stops on a non-finite state, a state beyond ``bound``, a joint
   leaving its safe region, or (``Actuator(on_limit="fail")``) a torque
   command beyond its limit, and reports the status, time and joint
   (:mod:`spacearm.simulation.status`).
"""

from __future__ import annotations

import math
import warnings
from functools import cache

import numpy as np
from numba import prange
from numba.core.errors import NumbaIRAssumptionWarning, TypingError
from numba.extending import overload

from spacearm._jit import jit, literal_code, shared, unique_cache_name, version
from spacearm.controllers import registry
from spacearm.controllers.base import LOG
from spacearm.disturbances import DISTURBANCE
from spacearm.layout import Layout
from spacearm.models import planar as pl
from spacearm.models import spatial as sp
from spacearm.models._generated import fb_accel
from spacearm.models.compiled import (
    PLANT_FIXED,
    PLANT_PLANAR,
    PLANT_TREE,
    plant_accel,
    tree_views,
)
from spacearm.simulation.hardware import ACTUATOR, LIMITS, SENSOR
from spacearm.simulation.status import (
    STATUS_BOUND,
    STATUS_JOINT_LIMIT,
    STATUS_NONFINITE,
    STATUS_OK,
    STATUS_TORQUE_LIMIT,
)

__all__ = ["STATUS_BOUND", "STATUS_JOINT_LIMIT", "STATUS_NONFINITE", "STATUS_OK",
           "STATUS_TORQUE_LIMIT", "STEP", "control_period", "kernel", "step_kernel",
           "step_offsets"]

# numba's pedantic check of its own SSA pass flags variables of the inlined
# overloads ("variable ... is not in scope"); the code is right (the tree path
# equals the closed form to 1e-9 in the tests), and users should not see it
warnings.filterwarnings("ignore", category=NumbaIRAssumptionWarning)

# the layouts the kernel reads (module-level ints: numba folds them)
DIST_HEAD, D_AMP, D_OMEGA, D_PHASE, D_BIAS = DISTURBANCE.constants()
ACT_HEAD, A_FAIL, A_EFF, A_TAU_MAX = ACTUATOR.constants()
MEAS_HEAD, M_DELAY, M_SEED, M_NOISE_Q, M_NOISE_QD = SENSOR.constants()
LIM_HEAD, L_BOUND, L_LOWER, L_UPPER = LIMITS.constants()
LOG_SIZE_PER_JOINT = len(LOG.joint)

# sizes of one run, computed in Python from the plant, model and controller
DIMS = Layout("dims", head=(("joints", 1), ("nx", 1), ("jq", 1), ("jv", 1), ("plant_work", 1),
                            ("model_work", 1), ("ctrl_work", 1), ("ref", 1)))
(DIMS_HEAD, DIM_N, DIM_NX, DIM_JQ, DIM_JV, DIM_PW, DIM_MW, DIM_CW,
 DIM_REF) = DIMS.constants()


def controller_step(code, cp, cs, model, mt, mp, mw, t, y, r, cw, tau, log):
    """One control step of the registered controller ``code`` with the
    joint-space model ``model`` (compiled code only).

    Both codes must be compile-time constants (the kernels' closures hold
    them): only that controller's step function is compiled, once per
    (controller, model) as a function of its own (:func:`spacearm._jit.shared`)
    that the kernel of every plant, the step kernel and the cost loop inline.
    There is no catch-all: an unregistered code fails to compile, naming the
    code.
    """
    raise NotImplementedError("controller_step runs in compiled code only")


@overload(controller_step, inline="always")
def _controller_step(code, cp, cs, model, mt, mp, mw, t, y, r, cw, tau, log):
    call = _controller_call(literal_code(code, "controller"), literal_code(model, "model"),
                            version())

    def impl(code, cp, cs, model, mt, mp, mw, t, y, r, cw, tau, log):
        call(cp, cs, mt, mp, mw, t, y, r, cw, tau, log)
    return impl


@cache
def _controller_call(CTRL: int, MODEL: int, VERSION: int):
    def call(cp, cs, mt, mp, mw, t, y, r, cw, tau, log):
        if VERSION < 0:  # never: ties the cache entry to the source version
            return
        registered_step(CTRL, cp, cs, MODEL, mt, mp, mw, t, y, r, cw, tau, log)
    return shared(call, "ctrl", CTRL, MODEL)


def registered_step(code, cp, cs, model, mt, mp, mw, t, y, r, cw, tau, log):
    """The registry's step function of ``code``, written into the caller
    (compiled code only; :func:`controller_step` is the shared one)."""
    raise NotImplementedError("registered_step runs in compiled code only")


@overload(registered_step, inline="always")
def _registered_step(code, cp, cs, model, mt, mp, mw, t, y, r, cw, tau, log):
    c = literal_code(code, "controller")
    steps = registry.steps()
    if not 0 <= c < len(steps):
        raise TypingError(f"controller: no controller is registered under code {c}")
    step = steps[c]

    def impl(code, cp, cs, model, mt, mp, mw, t, y, r, cw, tau, log):
        step(cp, cs, model, mt, mp, mw, t, y, r, cw, tau, log)
    return impl


@jit(nrt=False)
def _disturbed2(tau, dist, t):
    """Joint torques net of the disturbance: tau - T_d(t)  (eq. 2), two joints."""
    t1 = tau[0] - dist[DIST_HEAD + D_BIAS * 2]
    t2 = tau[1] - dist[DIST_HEAD + D_BIAS * 2 + 1]
    if dist[DIST_HEAD + D_AMP * 2] != 0.0:
        t1 -= dist[DIST_HEAD + D_AMP * 2] * math.sin(dist[DIST_HEAD + D_OMEGA * 2] * t
                                                     + dist[DIST_HEAD + D_PHASE * 2])
    if dist[DIST_HEAD + D_AMP * 2 + 1] != 0.0:
        t2 -= dist[DIST_HEAD + D_AMP * 2 + 1] * math.sin(
            dist[DIST_HEAD + D_OMEGA * 2 + 1] * t + dist[DIST_HEAD + D_PHASE * 2 + 1])
    return t1, t2


@jit(inline="always")
def _disturbed(tau, dist, t, out, at):
    """out[at + i] = tau_i - T_d,i(t)  (eq. 2), n joints."""
    n = tau.shape[0]
    for i in range(n):
        u = tau[i] - dist[DIST_HEAD + D_BIAS * n + i]
        amp = dist[DIST_HEAD + D_AMP * n + i]
        if amp != 0.0:
            u -= amp * math.sin(dist[DIST_HEAD + D_OMEGA * n + i] * t
                                + dist[DIST_HEAD + D_PHASE * n + i])
        out[at + i] = u


@jit
def _deriv(plant, p, x, t, tau, dist, work, acc, out):
    nq = x.shape[0] // 2
    t1, t2 = _disturbed2(tau, dist, t)
    plant_accel(plant, p, x, t1, t2, work, acc)
    for i in range(nq):
        out[i] = x[nq + i]
        out[nq + i] = acc[i]


@jit(inline="always")
def _rk4_fixed(p, x, t, dt, tau, dist):
    """RK4 for the fixed-base plant in scalars (the hot path of the paper's runs)."""
    q1, q2, w1, w2 = x[0], x[1], x[2], x[3]
    h = 0.5 * dt
    u1, u2 = _disturbed2(tau, dist, t)
    a1, a2 = fb_accel(p, q1, q2, w1, w2, u1, u2)
    u1, u2 = _disturbed2(tau, dist, t + h)
    b1, b2 = fb_accel(p, q1 + h * w1, q2 + h * w2, w1 + h * a1, w2 + h * a2, u1, u2)
    c1, c2 = fb_accel(p, q1 + h * (w1 + h * a1), q2 + h * (w2 + h * a2),
                      w1 + h * b1, w2 + h * b2, u1, u2)
    u1, u2 = _disturbed2(tau, dist, t + dt)
    d1, d2 = fb_accel(p, q1 + dt * (w1 + h * b1), q2 + dt * (w2 + h * b2),
                      w1 + dt * c1, w2 + dt * c2, u1, u2)
    x[0] = q1 + dt / 6.0 * (w1 + 2.0 * (w1 + h * a1) + 2.0 * (w1 + h * b1) + (w1 + dt * c1))
    x[1] = q2 + dt / 6.0 * (w2 + 2.0 * (w2 + h * a2) + 2.0 * (w2 + h * b2) + (w2 + dt * c2))
    x[2] = w1 + dt / 6.0 * (a1 + 2.0 * b1 + 2.0 * c1 + d1)
    x[3] = w2 + dt / 6.0 * (a2 + 2.0 * b2 + 2.0 * c2 + d2)


@jit(inline="always")
def _rk4_closed(plant, p, x, t, dt, tau, dist, work, acc, k1, k2, k3, k4, tmp):
    """RK4 of the free-floating two-link plant (closed form), in place on ``x``."""
    n = x.shape[0]
    _deriv(plant, p, x, t, tau, dist, work, acc, k1)
    for i in range(n):
        tmp[i] = x[i] + 0.5 * dt * k1[i]
    _deriv(plant, p, tmp, t + 0.5 * dt, tau, dist, work, acc, k2)
    for i in range(n):
        tmp[i] = x[i] + 0.5 * dt * k2[i]
    _deriv(plant, p, tmp, t + 0.5 * dt, tau, dist, work, acc, k3)
    for i in range(n):
        tmp[i] = x[i] + dt * k3[i]
    _deriv(plant, p, tmp, t + dt, tau, dist, work, acc, k4)
    for i in range(n):
        x[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


@jit(inline="always")
def _rk4_tree(rk4_fn, pt, p, x, t, dt, tau, dist, pw):
    """RK4 of a tree plant (``rk4_fn``: the manifold RK4 of ``spatial.rk4_step``
    or ``planar.rk4_step``): the held joint torques net of the disturbance at
    the three stage times."""
    body, gravity, nb, nv, nq, W, ws = tree_views(pt, p, tau.shape[0], pw)
    rs = sp.rk4_scratch_size(nq, nv)
    scratch = pw[ws:ws + rs]
    tau0 = pw[ws + rs:ws + rs + nv]
    tauh = pw[ws + rs + nv:ws + rs + 2 * nv]
    tau1 = pw[ws + rs + 2 * nv:ws + rs + 3 * nv]
    for k in range(nb):
        tau0[k] = 0.0
        tauh[k] = 0.0
        tau1[k] = 0.0
    _disturbed(tau, dist, t, tau0, nb)
    _disturbed(tau, dist, t + 0.5 * dt, tauh, nb)
    _disturbed(tau, dist, t + dt, tau1, nb)
    rk4_fn(pt, body, gravity, x[0:nq], x[nq:nq + nv], tau0, tauh, tau1, dt, W, scratch)


def plant_step(plant, pt, p, x, t, dt, tau, dist, pw, acc, k1, k2, k3, k4, tmp):
    """One RK4 step of ``plant`` under the held torque, in place on ``x``
    (compiled code only; ``plant`` is a compile-time constant, so only its
    integrator is compiled into the kernel).

    Unlike the controller and the model it is written into each kernel
    (numba's inlining), not shared: shared, the paper arm's step was 45 ns
    (9 %) slower, and what it inlines is small (the RK4 stages around calls
    of ``fb_accel`` or of the tree's ``rk4_step``, compiled once each)."""
    raise NotImplementedError("plant_step runs in compiled code only")


@overload(plant_step, inline="always")
def _plant_step(plant, pt, p, x, t, dt, tau, dist, pw, acc, k1, k2, k3, k4, tmp):
    code = literal_code(plant, "plant")
    if code == PLANT_FIXED:
        def impl(plant, pt, p, x, t, dt, tau, dist, pw, acc, k1, k2, k3, k4, tmp):
            _rk4_fixed(p, x, t, dt, tau, dist)
    elif code == PLANT_TREE:
        def impl(plant, pt, p, x, t, dt, tau, dist, pw, acc, k1, k2, k3, k4, tmp):
            _rk4_tree(sp.rk4_step, pt, p, x, t, dt, tau, dist, pw)
    elif code == PLANT_PLANAR:
        def impl(plant, pt, p, x, t, dt, tau, dist, pw, acc, k1, k2, k3, k4, tmp):
            _rk4_tree(pl.rk4_step, pt, p, x, t, dt, tau, dist, pw)
    else:
        def impl(plant, pt, p, x, t, dt, tau, dist, pw, acc, k1, k2, k3, k4, tmp):
            _rk4_closed(plant, p, x, t, dt, tau, dist, pw, acc, k1, k2, k3, k4, tmp)
    return impl


@jit(inline="always")
def control_period(PLANT, CTRL, MODEL, pt, mt, params, x, cs, r, t, k, last, n_sub, dt, dims,
                   ybuf, z, extra, residual, work, logs, row):
    """One control period from t = t_k, in place on ``x`` and ``cs``; returns
    (status, joint, before): ``before`` is True when the period failed before
    the plant moved (a non-finite or, with ``on_limit="fail"``, a too large
    torque command at t_k), False when it failed during the period.

    Both kernels call it: the whole-run loop (:func:`_run_one`) once per
    sample, the step kernel (:func:`_make_step_kernel`) once per control period
    of each environment.  It is inlined, so ``PLANT``, ``CTRL`` and ``MODEL``
    stay compile-time constants.

    * measurement: ``ybuf`` (flat, ``(delay + 1) * 2n``) is the delay line,
      ``z`` (2n) the standard normal draws of the noise (read where a
      standard deviation is > 0);
    * control: ``r`` is the reference row at t_k; ``extra`` (n) is a torque
      added to the controller's output before the actuator when
      ``residual`` (the environments' action); with ``last`` the
      controller's state is kept as it was (the last torque of a run is
      logged, never applied) and the plant does not move;
    * logging: row ``row`` of ``logs = (x_log, tau_log, c_log)`` when
      ``row >= 0`` (not written when the torque is not finite);
    * ``params = (pp, dist, act, meas, lim, cp, mp)``, the run's packed vectors;
      ``work = (pw, mw, cw, acc, k1, k2, k3, k4, tmp, tau, tau_app, log, y,
      cs_keep)``, its scratch (the arrays travel in tuples: a call of more than
      30 arguments compiles to a ``*args`` call, which numba cannot inline).
    """
    pp, dist, act, meas, lim, cp, mp = params
    pw, mw, cw, acc, k1, k2, k3, k4, tmp, tau, tau_app, log, y, cs_keep = work
    # 1. measurement (noise, then delay); the controller's log row cleared
    _sense(meas, x, ybuf, z, y, log, k, dims)
    # 2. control law (updates cs in place, once per sample)
    if last:  # the last torque is logged, never applied: keep the state
        _copy(cs, cs_keep)  # as it was, so that a chained run adapts t_N once
    controller_step(CTRL, cp, cs, MODEL, mt, mp, mw, t, y, r, cw, tau, log)
    if last:
        _copy(cs_keep, cs)
    # 3. actuator, logging
    status, joint = _actuate(act, tau, extra, residual, tau_app, x, log, logs, row, dims)
    if status != STATUS_OK:
        return status, joint, True
    if last:
        return STATUS_OK, -1, True
    # 4. plant over one control period (zero-order hold on tau)
    for j in range(n_sub):
        plant_step(PLANT, pt, pp, x, t + j * dt, dt, tau_app, dist, pw, acc,
                   k1, k2, k3, k4, tmp)
    status, joint = _check(x, lim, dims)
    return status, joint, False


# The parts of a control period that do not depend on the plant, controller
# or model: each compiled once (``shared``) and inlined by every kernel.
# (Element loops throughout: a slice assignment compiles numba's broadcast
# checks and their error messages into every kernel, ~3 s of a cold compile.)

def _sense_py(meas, x, ybuf, z, y, log, k, dims):
    """The measured joints ``y`` at sample k: the state's joints plus noise
    (``z``: the standard normal draws), through the delay line ``ybuf``;
    ``log`` (the controller's row) set to NaN."""
    n = dims[DIM_N]
    jq = dims[DIM_JQ]
    jv = dims[DIM_JV]
    delay = int(meas[M_DELAY])
    slot = k % (delay + 1)
    for i in range(n):
        ybuf[slot * 2 * n + i] = x[jq + i]
        ybuf[slot * 2 * n + n + i] = x[jv + i]
    for i in range(2 * n):
        std = meas[MEAS_HEAD + M_NOISE_Q * n + i]   # noise_q then noise_qd blocks
        if std > 0.0:
            ybuf[slot * 2 * n + i] += std * z[i]
    src = (k - delay) % (delay + 1) if k >= delay else 0
    for i in range(2 * n):
        y[i] = ybuf[src * 2 * n + i]
    for i in range(log.shape[0]):
        log[i] = np.nan


def _copy_py(src, dst):
    for i in range(src.shape[0]):
        dst[i] = src[i]


def _actuate_py(act, tau, extra, residual, tau_app, x, log, logs, row, dims):
    """The actuator (loss of effectiveness, then saturation) on the command
    ``tau`` (+ ``extra`` when ``residual``) into ``tau_app``; the sample logged
    in row ``row`` of ``logs`` when ``row >= 0``.  Returns (status, joint): a
    non-finite command fails at t_k, before it is logged; with
    ``on_limit="fail"``, a command beyond its limit fails after."""
    x_log, tau_log, c_log = logs
    n = dims[DIM_N]
    nx = dims[DIM_NX]
    if residual:
        for i in range(n):
            tau[i] += extra[i]
    over = -1
    fail = act[A_FAIL] > 0.5
    finite = True
    for i in range(n):
        u = act[ACT_HEAD + A_EFF * n + i] * tau[i]
        lim_i = act[ACT_HEAD + A_TAU_MAX * n + i]
        if fail and abs(u) > lim_i and over < 0:
            over = i
        tau_app[i] = min(max(u, -lim_i), lim_i)
        if not math.isfinite(tau_app[i]):
            finite = False
    if not finite:
        return STATUS_NONFINITE, -1
    if row >= 0:
        for i in range(nx):
            x_log[row, i] = x[i]
        for i in range(n):
            tau_log[row, i] = tau_app[i]
        for i in range(log.shape[0]):
            c_log[row, i] = log[i]
    if over >= 0:
        return STATUS_TORQUE_LIMIT, over
    return STATUS_OK, -1


def _check_py(x, lim, dims):
    """(status, joint) of the state after a period: non-finite, beyond the
    bound, or a joint outside its safe region."""
    n = dims[DIM_N]
    nx = dims[DIM_NX]
    jq = dims[DIM_JQ]
    bound = lim[L_BOUND]
    for i in range(nx):
        if not math.isfinite(x[i]):
            return STATUS_NONFINITE, -1
        if abs(x[i]) > bound:
            return STATUS_BOUND, -1
    for i in range(n):
        qi = x[jq + i]
        if qi < lim[LIM_HEAD + L_LOWER * n + i] or qi > lim[LIM_HEAD + L_UPPER * n + i]:
            return STATUS_JOINT_LIMIT, i
    return STATUS_OK, -1


# keyed on the source version like every compiled closure: their cache
# entries would otherwise be checked against this file only, not against the
# layouts (hardware, disturbances, status codes) whose offsets they freeze
_PERIOD = ("period", version())
_sense = shared(_sense_py, *_PERIOD)
_copy = shared(_copy_py, *_PERIOD)
_actuate = shared(_actuate_py, *_PERIOD)
_check = shared(_check_py, *_PERIOD)


@jit(inline="always")
def _run_one(PLANT, CTRL, MODEL, pt, pp, x, dist, act, meas, lim, cp, cs, mt, mp, ybuf, ref,
             t0, k0, final, n_sub, dt, stride, dims, x_log, tau_log, c_log):
    """One closed-loop run, or one window of it; fills the logs, returns
    (status, n_logged, joint, k).

    ``PLANT``, ``CTRL``, ``MODEL`` are always compile-time constants here: the
    function is inlined into the kernel of :func:`_make_kernel`, whose
    closure holds them, so the branches of other plants and controllers fold
    away.

    The run's state is updated in place: ``x`` (the plant), ``cs`` (the
    controller), ``ybuf`` (the sensor's delay line), and the sensor noise's
    generator (numba's, of this thread: seeded at ``k0 == 0`` only).  ``ref``
    is (K, 3n), the reference at samples ``k0 .. k0 + K - 1`` (t_k = t0 + k
    Ts); the last one is the run's last (logged, not applied) when
    ``final``.  So consecutive windows on one thread, each starting where the
    last ended, are the whole run, bit for bit.  ``k`` (local to the window)
    is the sample whose control period ended in a failure.  Each sample is
    one :func:`control_period`.
    """
    n = dims[DIM_N]
    nx = dims[DIM_NX]
    pw = np.zeros(max(dims[DIM_PW], 1))
    mw = np.zeros(max(dims[DIM_MW], 1))
    cw = np.zeros(max(dims[DIM_CW], 1))
    acc = np.zeros(5)
    k1 = np.zeros(nx)
    k2 = np.zeros(nx)
    k3 = np.zeros(nx)
    k4 = np.zeros(nx)
    tmp = np.zeros(nx)
    tau = np.zeros(n)
    tau_app = np.zeros(n)
    extra = np.zeros(n)
    log = np.zeros(c_log.shape[1])
    y = np.zeros(2 * n)
    z = np.zeros(2 * n)
    cs_keep = np.empty_like(cs)
    params = (pp, dist, act, meas, lim, cp, mp)
    work = (pw, mw, cw, acc, k1, k2, k3, k4, tmp, tau, tau_app, log, y, cs_keep)
    logs = (x_log, tau_log, c_log)
    return samples(PLANT, CTRL, MODEL, pt, mt, params, x, cs, ybuf, z, extra, ref, t0, k0,
                   final, n_sub, dt, stride, dims, work, logs)


def samples(PLANT, CTRL, MODEL, pt, mt, params, x, cs, ybuf, z, extra, ref, t0, k0, final,
            n_sub, dt, stride, dims, work, logs):
    """The sample loop of one run's window (compiled code only; the codes are
    compile-time constants): :func:`_sample_loop` of the combination."""
    raise NotImplementedError("samples runs in compiled code only")


@overload(samples, inline="always")
def _samples(PLANT, CTRL, MODEL, pt, mt, params, x, cs, ybuf, z, extra, ref, t0, k0, final,
             n_sub, dt, stride, dims, work, logs):
    loop = _sample_loop(literal_code(PLANT, "plant"), literal_code(CTRL, "controller"),
                        literal_code(MODEL, "model"), version())

    def impl(PLANT, CTRL, MODEL, pt, mt, params, x, cs, ybuf, z, extra, ref, t0, k0, final,
             n_sub, dt, stride, dims, work, logs):
        return loop(pt, mt, params, x, cs, ybuf, z, extra, ref, t0, k0, final, n_sub, dt,
                    stride, dims, work, logs)
    return impl


@cache
def _sample_loop(PLANT: int, CTRL: int, MODEL: int, VERSION: int):
    """The loop over the samples of a window, one :func:`control_period` each,
    compiled once per combination as a function of its own and without
    reference counting (``jit(nrt=False)``): it allocates nothing, and the
    views and tuples of arrays it makes in every period (the reference row,
    the controller's and the model's views) would otherwise cost two atomic
    operations each, about a fifth of a paper-arm step."""
    def loop(pt, mt, params, x, cs, ybuf, z, extra, ref, t0, k0, final, n_sub, dt, stride,
             dims, work, logs):
        if VERSION < 0:  # never: ties the cache entry to the source version
            return STATUS_OK, 0, -1, -1
        meas = params[3]
        n = dims[DIM_N]
        noisy = False
        for i in range(2 * n):
            if meas[MEAS_HEAD + M_NOISE_Q * n + i] > 0.0:   # noise_q then noise_qd blocks
                noisy = True
        if noisy and k0 == 0:
            np.random.seed(int(meas[M_SEED]))
        Ts = n_sub * dt
        n_samples = ref.shape[0]
        n_logged = 0
        for k in range(n_samples):
            t = t0 + (k0 + k) * Ts
            if noisy:  # the draws of this sample, in the order of the joints' blocks
                for i in range(2 * n):
                    if meas[MEAS_HEAD + M_NOISE_Q * n + i] > 0.0:
                        z[i] = np.random.standard_normal()
            row = k // stride if k % stride == 0 else -1
            status, joint, before = control_period(
                PLANT, CTRL, MODEL, pt, mt, params, x, cs, ref[k], t, k0 + k,
                final and k == n_samples - 1, n_sub, dt, dims, ybuf, z, extra, False, work, logs,
                row)
            if row >= 0 and not (status == STATUS_NONFINITE and before):
                n_logged = row + 1
            if status != STATUS_OK:
                return status, n_logged, joint, k - 1 if before else k
        return STATUS_OK, n_logged, -1, n_samples - 1

    return jit(unique_cache_name(loop, "samples", PLANT, CTRL, MODEL), nrt=False)


def _make_kernel(PLANT, CTRL, MODEL, VERSION):
    """Compile the loop for one (plant, controller, model) combination.

    The three codes are closure constants, so the compiler removes the
    branches of every other plant and controller: the loop carries only the
    code it runs (a runtime code costs about twice the time per step, in
    reference counting of the arrays of the dead branches).  Each combination
    is compiled once and cached on disk: numba keys a closure's cache entry on
    the values it captures, so the closure holds only integers (a captured
    dispatcher would pickle differently in every process and never hit).
    """

    def make_loop():
        def loop(pt, pp, x, dist, act, meas, lim, cp, cs, mt, mp, ybuf, ref, t0, k0, final,
                 n_sub, dt, stride, dims, x_log, tau_log, c_log, out):
            """``_run_one`` over the leading (batch) axis of every per-run array;
            ``out[b]`` receives (status, n_logged, joint, k) of run b."""
            if VERSION < 0:  # never: ties the cache entry to the source version
                return
            for b in range(pp.shape[0]):
                st, nl, jt, kf = _run_one(PLANT, CTRL, MODEL, pt, pp[b], x[b], dist[b], act[b],
                                          meas[b], lim[b], cp[b], cs[b], mt, mp[b], ybuf[b], ref,
                                          t0, k0, final, n_sub, dt, stride, dims, x_log[b],
                                          tau_log[b], c_log[b])
                out[b, 0] = st
                out[b, 1] = nl
                out[b, 2] = jt
                out[b, 3] = kf
        return loop

    # one serial kernel per combination, released from the GIL: a batch runs
    # on all cores as slices in threads (simulate_batch), which compiles in
    # about 3/4 of the time of a numba parallel loop and gives the same bits
    return jit(nogil=True)(unique_cache_name(make_loop(), "batch", PLANT, CTRL, MODEL))


# where each environment's packed rows keep their parts (the step kernel's
# offsets into its parameter row F, its state row S and its work row W)
STEP = Layout("step", head=tuple((name, 1) for name in (
    "pp", "dist", "act", "meas", "lim", "cp", "mp", "f_end",
    "x", "cs", "ybuf", "k", "s_end",
    "pw", "mw", "cw", "acc", "k1", "k2", "k3", "k4", "tmp", "tau", "tau_app", "log", "y",
    "cs_keep", "w_end")))
(STEP_HEAD, O_PP, O_DIST, O_ACT, O_MEAS, O_LIM, O_CP, O_MP, O_F_END, O_X, O_CS, O_YBUF, O_K,
 O_S_END, O_PW, O_MW, O_CW, O_ACC, O_K1, O_K2, O_K3, O_K4, O_TMP, O_TAU, O_TAU_APP, O_LOG, O_Y,
 O_CS_KEEP, O_W_END) = STEP.constants()


def step_offsets(sizes: dict[str, int]) -> np.ndarray:
    """The :data:`STEP` offsets of packed rows whose parts have ``sizes``
    (every part of ``STEP`` but the ``*_end`` markers, in its order)."""
    off = np.zeros(len(STEP.head), dtype=np.int64)
    pos = 0
    for name, _ in STEP.head:
        if name in ("f_end", "s_end"):
            off[STEP.offset(name)] = pos
            pos = 0
            continue
        off[STEP.offset(name)] = pos
        if name != "w_end":
            pos += int(sizes[name])
    return off


def _make_step_kernel(PLANT, CTRL, MODEL, VERSION, PARALLEL):
    """Compile the step kernel of one combination: every environment of a
    batch advances by ``n_periods`` control periods per call, each period one
    :func:`control_period` (the same compiled step as a whole run's).

    Per environment b (rows of the packed arrays, offsets ``off`` of
    :data:`STEP`): ``F[b]`` its parameters (plant, disturbance, actuator,
    sensor, limits, controller, model), ``S[b]`` its state (plant state,
    controller state, delay line, sample index k), ``W[b]`` its scratch;
    ``extra[b]`` the torque added to the controller's output (the action),
    ``Z[b, p]`` the noise draws of period p, ``active[b] == 0`` skips it.
    ``ref`` (K + 1, 3n) is the reference at every sample k (t_k = k Ts), shared
    by all environments.  Writes ``obs[b]`` = (q - q_d, qd - qd_d, q_d, qd_d,
    x[sel]) at the new sample, ``tau_out[b]`` the torque applied over the last
    period, ``out[b]`` = (status, joint, periods run).
    """

    def make_step():
        def step(pt, mt, F, S, W, ref, extra, Z, active, off, dims, n_sub, dt, n_periods, sel,
                 obs, tau_out, out, scratch):
            if VERSION < 0:  # never: ties the cache entry to the source version
                return
            n = dims[DIM_N]
            jq = dims[DIM_JQ]
            jv = dims[DIM_JV]
            Ts = n_sub * dt
            for b in prange(F.shape[0]):  # a plain range when not compiled parallel
                if active[b] != 0:
                    f = F[b]
                    s = S[b]
                    w = W[b]
                    pp = f[off[O_PP]:off[O_DIST]]
                    dist = f[off[O_DIST]:off[O_ACT]]
                    act = f[off[O_ACT]:off[O_MEAS]]
                    meas = f[off[O_MEAS]:off[O_LIM]]
                    lim = f[off[O_LIM]:off[O_CP]]
                    cp = f[off[O_CP]:off[O_MP]]
                    mp = f[off[O_MP]:off[O_F_END]]
                    x = s[off[O_X]:off[O_CS]]
                    cs = s[off[O_CS]:off[O_YBUF]]
                    ybuf = s[off[O_YBUF]:off[O_K]]
                    pw = w[off[O_PW]:off[O_MW]]
                    mw = w[off[O_MW]:off[O_CW]]
                    cw = w[off[O_CW]:off[O_ACC]]
                    acc = w[off[O_ACC]:off[O_K1]]
                    k1 = w[off[O_K1]:off[O_K2]]
                    k2 = w[off[O_K2]:off[O_K3]]
                    k3 = w[off[O_K3]:off[O_K4]]
                    k4 = w[off[O_K4]:off[O_TMP]]
                    tmp = w[off[O_TMP]:off[O_TAU]]
                    tau = w[off[O_TAU]:off[O_TAU_APP]]
                    tau_app = w[off[O_TAU_APP]:off[O_LOG]]
                    log = w[off[O_LOG]:off[O_Y]]
                    y = w[off[O_Y]:off[O_CS_KEEP]]
                    cs_keep = w[off[O_CS_KEEP]:off[O_W_END]]
                    ex = extra[b]
                    params = (pp, dist, act, meas, lim, cp, mp)
                    work = (pw, mw, cw, acc, k1, k2, k3, k4, tmp, tau, tau_app, log, y, cs_keep)
                    logs = (scratch, scratch, scratch)
                    k = int(s[off[O_K]])
                    status = STATUS_OK
                    joint = -1
                    done = 0
                    for p in range(n_periods):
                        status, joint, before = control_period(
                            PLANT, CTRL, MODEL, pt, mt, params, x, cs, ref[k], k * Ts, k, False,
                            n_sub, dt, dims, ybuf, Z[b, p], ex, True, work, logs, -1)
                        if not before:  # the plant moved over this period
                            k += 1
                            done += 1
                        if status != STATUS_OK:
                            break
                    s[off[O_K]] = k
                    for i in range(n):
                        obs[b, i] = x[jq + i] - ref[k, i]
                        obs[b, n + i] = x[jv + i] - ref[k, n + i]
                        obs[b, 2 * n + i] = ref[k, i]
                        obs[b, 3 * n + i] = ref[k, n + i]
                        tau_out[b, i] = tau_app[i]
                    for j in range(sel.shape[0]):
                        obs[b, 4 * n + j] = x[sel[j]]
                    out[b, 0] = status
                    out[b, 1] = joint
                    out[b, 2] = done
        return step

    return jit(parallel=PARALLEL)(unique_cache_name(make_step(), "step", PLANT, CTRL, MODEL,
                                                    int(PARALLEL)))


@cache
def _kernel(plant: int, ctrl: int, model: int, version: int):
    return _make_kernel(plant, ctrl, model, version)


def kernel(plant: int, ctrl: int, model: int):
    """The compiled loop of one combination of codes, over a batch (GIL released)."""
    return _kernel(plant, ctrl, model, version())


@cache
def _step_kernel(plant: int, ctrl: int, model: int, version: int, parallel: bool):
    return _make_step_kernel(plant, ctrl, model, version, parallel)


def step_kernel(plant: int, ctrl: int, model: int, parallel: bool = True):
    """The compiled step of one combination of codes: a batch of environments
    advanced by whole control periods (:func:`_make_step_kernel`); ``parallel``
    over all cores (a vector environment), or on the calling thread (one
    environment: no thread-pool start per call)."""
    return _step_kernel(plant, ctrl, model, version(), bool(parallel))

