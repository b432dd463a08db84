"""The compiled closed loop: plant + controller + RK4, over time and a batch.

One kernel serves every plant, controller and caller (a single run is a
batch of one), so it is compiled once and cached on disk.  Everything that
varies is data: integer codes pick the plant (``PLANT_*``), the controller
(``CTRL_*``) and its model (``MODEL_*``); float vectors carry parameters.

Per control sample k (t_k = t0 + k Ts, Ts = n_sub dt):

1. measure the joints ``y = (q, qd)`` (+ Gaussian noise, delayed by d samples);
2. the controller computes ``tau`` from ``y``, the reference at ``t_k`` and its
   own state (updated in place once per sample);
3. the actuator scales and saturates it; it is held for ``n_sub`` RK4 steps
   of ``dt`` (zero-order hold) while the disturbance T_d(t) acts inside
   every RK4 stage: ``M qdd + h + T_d = tau`` (paper eq. 2);
4. the run stops on a non-finite state, a state beyond ``bound``, a joint
   leaving its safe region, or (``Actuator(on_limit="fail")``) a torque
   command beyond its limit, and reports the status, time and joint.
"""

from __future__ import annotations

import hashlib
import math
from functools import cache
from pathlib import Path

import numpy as np
from numba import prange

from spacearm._jit import jit
from spacearm.controllers.base import CTRL_CTC, CTRL_PD, CTRL_SMC, LOG_SIZE
from spacearm.controllers.ctc import ctc_step
from spacearm.controllers.nsmctc import nsmctc_step
from spacearm.controllers.pd import pd_step
from spacearm.controllers.smc import smc_step
from spacearm.models._generated import fb_accel
from spacearm.models.compiled import PLANT_FIXED, joint_offset, make_work, plant_accel

STATUS_OK = 0
STATUS_NONFINITE = 1
STATUS_BOUND = 2
STATUS_JOINT_LIMIT = 3
STATUS_TORQUE_LIMIT = 4

# layouts of the per-run parameter vectors
DIST_SIZE = 8   # amplitude (2) [N m], angular frequency (2) [rad/s], phase (2), bias (2)
ACT_SIZE = 5    # effectiveness (2) [-], torque limit (2) [N m] (inf: none), fail at limit
MEAS_SIZE = 6   # noise std q (2) [rad], qd (2) [rad/s], delay [samples], seed
LIM_SIZE = 5    # joint lower (2), upper (2) [rad], bound on |state|


@jit(inline="always")
def controller_step(code, cp, cs, model, mp, t, y, r, work, M, C, G, tau, log):
    if code == CTRL_PD:
        pd_step(cp, cs, model, mp, t, y, r, work, M, C, G, tau, log)
    elif code == CTRL_CTC:
        ctc_step(cp, cs, model, mp, t, y, r, work, M, C, G, tau, log)
    elif code == CTRL_SMC:
        smc_step(cp, cs, model, mp, t, y, r, work, M, C, G, tau, log)
    else:
        nsmctc_step(cp, cs, model, mp, t, y, r, work, M, C, G, tau, log)


@jit(inline="always")
def _disturbed(tau, dist, t):
    """Joint torques net of the disturbance: tau - T_d(t)  (eq. 2)."""
    t1 = tau[0] - dist[6]
    t2 = tau[1] - dist[7]
    if dist[0] != 0.0:
        t1 -= dist[0] * math.sin(dist[2] * t + dist[4])
    if dist[1] != 0.0:
        t2 -= dist[1] * math.sin(dist[3] * t + dist[5])
    return t1, t2


@jit
def _deriv(plant, p, x, t, tau, dist, work, acc, out):
    nq = x.shape[0] // 2
    t1, t2 = _disturbed(tau, dist, t)
    plant_accel(plant, p, x, t1, t2, work, acc)
    for i in range(nq):
        out[i] = x[nq + i]
        out[nq + i] = acc[i]


@jit(inline="always")
def _rk4_fixed(p, x, t, dt, tau, dist):
    """RK4 for the fixed-base plant in scalars (the hot path of the paper's runs)."""
    q1, q2, w1, w2 = x[0], x[1], x[2], x[3]
    h = 0.5 * dt
    u1, u2 = _disturbed(tau, dist, t)
    a1, a2 = fb_accel(p, q1, q2, w1, w2, u1, u2)
    u1, u2 = _disturbed(tau, dist, t + h)
    b1, b2 = fb_accel(p, q1 + h * w1, q2 + h * w2, w1 + h * a1, w2 + h * a2, u1, u2)
    c1, c2 = fb_accel(p, q1 + h * (w1 + h * a1), q2 + h * (w2 + h * a2),
                      w1 + h * b1, w2 + h * b2, u1, u2)
    u1, u2 = _disturbed(tau, dist, t + dt)
    d1, d2 = fb_accel(p, q1 + dt * (w1 + h * b1), q2 + dt * (w2 + h * b2),
                      w1 + dt * c1, w2 + dt * c2, u1, u2)
    x[0] = q1 + dt / 6.0 * (w1 + 2.0 * (w1 + h * a1) + 2.0 * (w1 + h * b1) + (w1 + dt * c1))
    x[1] = q2 + dt / 6.0 * (w2 + 2.0 * (w2 + h * a2) + 2.0 * (w2 + h * b2) + (w2 + dt * c2))
    x[2] = w1 + dt / 6.0 * (a1 + 2.0 * b1 + 2.0 * c1 + d1)
    x[3] = w2 + dt / 6.0 * (a2 + 2.0 * b2 + 2.0 * c2 + d2)


@jit(inline="always")
def rk4_step(plant, p, x, t, dt, tau, dist, work, acc, k1, k2, k3, k4, tmp):
    """One classical Runge-Kutta step of the plant, in place on ``x``."""
    if plant == PLANT_FIXED:
        _rk4_fixed(p, x, t, dt, tau, dist)
        return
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


def source_version() -> int:
    """A hash of the source files the kernels are compiled from.

    numba's on-disk cache checks only the file of the cached function, not the
    files of the functions it calls (and inlines): a changed controller would
    run stale code.  The kernels capture this hash as a closure constant, and
    numba keys a closure's cache entry on its constants, so any source change
    compiles afresh.
    """
    h = hashlib.sha1()
    root = Path(__file__).resolve().parents[1]
    # the files with compiled code the kernels inline or call
    paths = [root / "_jit.py", root / "simulation" / "kernel.py",
             root / "models" / "_generated.py", root / "models" / "compiled.py",
             *(root / "controllers").glob("*.py")]
    for path in sorted(paths):
        h.update(path.relative_to(root).as_posix().encode())
        h.update(path.read_bytes())
    return int(h.hexdigest()[:15], 16)


@jit(inline="always")
def _run_one(PLANT, CTRL, MODEL, pp, x0, dist, act, meas, lim, cp, cs, mp, ref, t0, n_sub,
             dt, stride, x_log, tau_log, c_log):
    """One closed-loop run; fills the logs, returns (status, n_logged, joint, k).

    ``PLANT``, ``CTRL``, ``MODEL`` are always compile-time constants here: the
    function is inlined into the kernels of :func:`_make_kernels`, whose
    closure holds them, so the branches of other plants and controllers fold
    away.

    ``cs`` (the controller state) is updated in place; ``ref`` is (N+1, 6),
    the reference at every control sample; ``k`` is the sample whose
    control period ended in a failure.
    """
    n = x0.shape[0]
    j0 = joint_offset(PLANT)
    nq = n // 2
    x = x0.copy()
    work = make_work()
    acc = np.zeros(5)
    k1 = np.zeros(n)
    k2 = np.zeros(n)
    k3 = np.zeros(n)
    k4 = np.zeros(n)
    tmp = np.zeros(n)
    M = np.zeros((2, 2))
    C = np.zeros((2, 2))
    G = np.zeros(2)
    tau = np.zeros(2)
    tau_app = np.zeros(2)
    log = np.zeros(LOG_SIZE)
    y = np.zeros(4)
    cs_keep = np.empty_like(cs)
    delay = int(meas[4])
    ybuf = np.zeros((delay + 1, 4))
    noisy = meas[0] > 0.0 or meas[1] > 0.0 or meas[2] > 0.0 or meas[3] > 0.0
    if noisy:
        np.random.seed(int(meas[5]))
    Ts = n_sub * dt
    n_samples = ref.shape[0]
    n_logged = 0
    for k in range(n_samples):
        t = t0 + k * Ts
        # 1. measurement (noise, then delay)
        slot = k % (delay + 1)
        for i in range(2):
            ybuf[slot, i] = x[j0 + i]
            ybuf[slot, 2 + i] = x[nq + j0 + i]
        if noisy:
            for i in range(4):
                if meas[i] > 0.0:
                    ybuf[slot, i] += meas[i] * np.random.standard_normal()
        src = (k - delay) % (delay + 1) if k >= delay else 0
        for i in range(4):
            y[i] = ybuf[src, i]
        # 2. control law (updates cs in place, once per sample)
        for i in range(LOG_SIZE):
            log[i] = np.nan
        last = k == n_samples - 1
        if last:  # the last torque is logged, never applied: keep the state
            cs_keep[:] = cs  # as it was, so that a chained run adapts t_N once
        controller_step(CTRL, cp, cs, MODEL, mp, t, y, ref[k], work, M, C, G, tau, log)
        if last:
            cs[:] = cs_keep
        # 3. actuator: loss of effectiveness, then saturation (or failure)
        over = -1
        for i in range(2):
            u = act[i] * tau[i]
            lim_i = act[2 + i]
            if act[4] > 0.5 and abs(u) > lim_i and over < 0:
                over = i
            tau_app[i] = min(max(u, -lim_i), lim_i)
        # a non-finite torque fails at t_k, before it is logged (the period
        # that ended in the failure is k - 1)
        if not (math.isfinite(tau_app[0]) and math.isfinite(tau_app[1])):
            return STATUS_NONFINITE, n_logged, -1, k - 1
        if k % stride == 0:
            row = k // stride
            for i in range(n):
                x_log[row, i] = x[i]
            tau_log[row, 0] = tau_app[0]
            tau_log[row, 1] = tau_app[1]
            for i in range(LOG_SIZE):
                c_log[row, i] = log[i]
            n_logged = row + 1
        if over >= 0:  # on_limit = "fail": stop at t_k (logged if a log sample)
            return STATUS_TORQUE_LIMIT, n_logged, over, k - 1
        if k == n_samples - 1:
            break
        # 4. plant over one control period (zero-order hold on tau)
        for j in range(n_sub):
            rk4_step(PLANT, pp, x, t + j * dt, dt, tau_app, dist, work, acc,
                     k1, k2, k3, k4, tmp)
        for i in range(n):
            if not math.isfinite(x[i]):
                return STATUS_NONFINITE, n_logged, -1, k
            if abs(x[i]) > lim[4]:
                return STATUS_BOUND, n_logged, -1, k
        for i in range(2):
            qi = x[j0 + i]
            if qi < lim[i] or qi > lim[2 + i]:
                return STATUS_JOINT_LIMIT, n_logged, i, k
    return STATUS_OK, n_logged, -1, n_samples - 1


def _make_kernels(PLANT, CTRL, MODEL, VERSION):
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
        def loop(pp, x0, dist, act, meas, lim, cp, cs, mp, ref, t0, n_sub, dt, stride,
                 x_log, tau_log, c_log, out):
            """``_run_one`` over the leading (batch) axis of every per-run array;
            ``out[b]`` receives (status, n_logged, joint, k) of run b."""
            if VERSION < 0:  # never: ties the cache entry to the source version
                return
            for b in prange(pp.shape[0]):  # a plain range when not compiled parallel
                st, nl, jt, kf = _run_one(PLANT, CTRL, MODEL, pp[b], x0[b], dist[b], act[b],
                                          meas[b], lim[b], cp[b], cs[b], mp[b], ref, t0,
                                          n_sub, dt, stride, x_log[b], tau_log[b], c_log[b])
                out[b, 0] = st
                out[b, 1] = nl
                out[b, 2] = jt
                out[b, 3] = kf
        return loop

    # one thread (no thread-pool start-up: single runs), and all cores (batches)
    run_serial = jit(unique_cache_name(make_loop(), "serial", PLANT, CTRL, MODEL))
    run_batch = jit(parallel=True)(unique_cache_name(make_loop(), "batch", PLANT, CTRL, MODEL))
    return run_serial, run_batch


def unique_cache_name(fn, *codes):
    """Give a closure its own name, hence its own numba cache index file.

    Closures made by one factory share a qualified name, so numba keeps all of
    them in one index; two processes compiling different combinations at once
    (``spacearm reproduce`` does) would then race on it and could map one
    combination's entry to another's code.  One index per combination removes
    the race; entries of the same combination are identical code.
    """
    fn.__qualname__ = f"{fn.__qualname__}_{'_'.join(str(c) for c in codes)}"
    return fn


@cache
def kernels(plant: int, ctrl: int, model: int):
    """(run_serial, run_batch) for one combination of codes."""
    return _make_kernels(plant, ctrl, model, _VERSION)


_VERSION = source_version()
