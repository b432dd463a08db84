"""The compiled closed loop: plant + controller + RK4, over time and a batch.

One kernel serves every plant, controller and caller (a single run is a
batch of one), compiled once per (plant backend, controller, model backend)
combination and cached on disk.  Everything a run touches travels in named
bundles (``NamedTuple``s of arrays and numbers, typed natively by numba):

* the **plant** and the controller's **model**: their backend's bundles
  (:mod:`spacearm.models.backends`), ``(topo, params, work)`` each;
* the **controller**: :class:`~spacearm.controllers.base.ControllerArrays`
  ``(params, state, work, log)``;
* the **hardware**: :class:`Hardware` ``(disturbance, actuator, sensor,
  limits)``, vectors with the named layouts of ``disturbances`` and
  ``simulation.hardware``;
* the **signals** of a control period: :class:`Signals` (measurement, noise
  draws, delay line, torques);
* the run's **sizes** (:class:`Sizes`) and **clock** (:class:`Clock`: ``dt``,
  ``n_sub``), the window (:class:`Window`), the **logs** (:class:`Logs`).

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
import os
import sys
import time
from contextlib import contextmanager
from contextvars import ContextVar
from functools import cache
from typing import NamedTuple

import numpy as np
from numba import prange
from numba.core.errors import TypingError
from numba.extending import overload

from spacearm._jit import (
    chosen_call,
    jit,
    literal_code,
    prefetch,
    shared,
    unique_cache_name,
    version,
)
from spacearm.controllers import registry
from spacearm.controllers.base import ControllerArrays
from spacearm.layout import Layout
from spacearm.models import backends
from spacearm.models.backends import plant_step
from spacearm.simulation.hardware import ACTUATOR, LIMITS, SENSOR
from spacearm.simulation.status import (
    STATUS_BOUND,
    STATUS_JOINT_LIMIT,
    STATUS_NONFINITE,
    STATUS_OK,
    STATUS_TORQUE_LIMIT,
)

__all__ = ["OUT", "STATUS_BOUND", "STATUS_JOINT_LIMIT", "STATUS_NONFINITE", "STATUS_OK",
           "STATUS_TORQUE_LIMIT", "STEP", "Batch", "Clock", "EnvBatch", "EnvOutput",
           "Hardware", "Logs", "Sample", "Sizes", "Window", "control_period", "controller_step",
           "kernel", "step_kernel", "step_offsets"]

# the layouts the kernel reads (module-level ints: numba folds them)
ACT_HEAD, A_FAIL, A_EFF, A_TAU_MAX = ACTUATOR.constants()
MEAS_HEAD, M_DELAY, M_SEED, M_NOISE_Q, M_NOISE_QD = SENSOR.constants()
LIM_HEAD, L_BOUND, L_LOWER, L_UPPER = LIMITS.constants()
# a run's outcome, one row per run of a batch
OUT = Layout("run outcome", head=(("status", 1), ("logged", 1), ("joint", 1), ("k", 1)))
OUT_SIZE, OUT_STATUS, OUT_LOGGED, OUT_JOINT, OUT_K = OUT.constants()


# ------------------------------------------------------------------ the bundles

class Hardware(NamedTuple):
    """What stands between the controller and the plant, for one run."""

    disturbance: np.ndarray   # disturbances.DISTURBANCE
    actuator: np.ndarray      # hardware.ACTUATOR
    sensor: np.ndarray        # hardware.SENSOR
    limits: np.ndarray        # hardware.LIMITS


class Signals(NamedTuple):
    """A control period's signals (scratch of one run)."""

    y: np.ndarray         # the measured joints (q, qd), 2n
    z: np.ndarray         # this sample's standard normal noise draws, 2n
    ybuf: np.ndarray      # the sensor's delay line, (delay + 1) * 2n (kept between windows)
    tau: np.ndarray       # the controller's command, n
    tau_app: np.ndarray   # the torque applied (actuator), n
    extra: np.ndarray     # a torque added to the command (the environments' action), n
    keep: np.ndarray      # the controller's state before the last sample of a run
    draws: np.ndarray     # an environment's noise draws of a step (periods, 2n); unused by runs


class Sizes(NamedTuple):
    """The sizes of one run (the same for every run of a batch)."""

    joints: int        # n
    nx: int            # state size
    jq: int            # first joint position in the state
    jv: int            # first joint rate in the state
    plant_work: int    # floats of the plant's scratch
    model_work: int    # of the model's
    ctrl_work: int     # of the controller's
    log: int           # logged quantities of the controller


class Clock(NamedTuple):
    """The RK4 step ``dt`` [s] and the steps per control period ``n_sub``."""

    dt: float
    n_sub: int


class Window(NamedTuple):
    """Samples ``k0 ..`` of a run from ``t0`` [s]; ``final``: the window ends
    the run (its last sample is logged, never applied); log every ``stride``."""

    t0: float
    k0: int
    final: bool
    stride: int


class Sample(NamedTuple):
    """The sample a control period starts at: t_k [s], k, and whether it is
    the run's last (its torque is logged, never applied)."""

    t: float
    k: int
    last: bool


class Logs(NamedTuple):
    """What a run logs, one row per logged sample (the batch's first axis
    before the kernel slices a run)."""

    x: np.ndarray          # the plant state
    tau: np.ndarray        # the torque applied over the following period
    internals: np.ndarray  # the controller's logged quantities


class Run(NamedTuple):
    """Everything one run's control period touches (built in compiled code)."""

    plant: tuple           # the plant backend's bundle
    model: tuple           # the model backend's bundle
    ctrl: ControllerArrays
    hw: Hardware
    sig: Signals
    sizes: Sizes
    x: np.ndarray          # the plant state
    residual: bool         # add sig.extra to the command (the environments)


class Batch(NamedTuple):
    """A batch of runs for :func:`kernel`: per-run arrays stacked on their
    first axis, and the topologies every run shares."""

    plant_topo: np.ndarray
    model_topo: np.ndarray
    plant_params: np.ndarray
    x: np.ndarray
    disturbance: np.ndarray
    actuator: np.ndarray
    sensor: np.ndarray
    limits: np.ndarray
    ctrl_params: np.ndarray
    ctrl_state: np.ndarray
    model_params: np.ndarray
    ybuf: np.ndarray
    work: np.ndarray      # every run's scratch row (work_size floats), zeroed by the kernel


# the fields of a Batch that every run shares (the rest are sliced per run)
SHARED = ("plant_topo", "model_topo")


# ------------------------------------------------------------- controller dispatch

def _choose_controller(code, c, model, t, y, r, tau):
    model_code = backends._of_class(backends._bundle_class(model, "model"), "model").code
    return _controller_call(literal_code(code, "controller"), model_code, version())


controller_step = chosen_call(_choose_controller, 7, 1)
controller_step.__doc__ = """controller_step(code, c, model, t, y, r, tau): one control step of the
registered controller ``code`` with the joint-space model bundle ``model``
(compiled code only).

``code`` must be a compile-time constant (the kernels' closures hold it):
only that controller's step function is compiled, once per (controller,
model backend) as a function of its own (:func:`spacearm._jit.shared`) that
the kernel of every plant, the step kernel and the cost loop inline.  There
is no catch-all: an unregistered code fails to compile, naming it."""


@cache
def _controller_call(CTRL: int, MODEL: int, VERSION: int):
    def call(c, model, t, y, r, tau):
        if VERSION < 0:  # never: ties the cache entry to the source version
            return
        registered_step(CTRL, c, model, t, y, r, tau)
    return shared(call, "ctrl", CTRL, MODEL)


def registered_step(code, c, model, t, y, r, tau):
    """The registry's step function of ``code``, written into the caller
    (compiled code only; :func:`controller_step` is the shared one)."""
    raise NotImplementedError("registered_step runs in compiled code only")


@overload(registered_step, jit_options={"_nrt": False, "forceinline": True})
def _registered_step(code, c, model, t, y, r, tau):
    k = literal_code(code, "controller")
    steps = registry.steps()
    if not 0 <= k < len(steps):
        raise TypingError(f"controller: no controller is registered under code {k}")
    step = steps[k]

    def impl(code, c, model, t, y, r, tau):
        step(c, model, t, y, r, tau)
    return impl


# ------------------------------------------------------------- one control period

@jit(inline="always")
def control_period(CTRL, run, clock, r, sample, row, logs):
    """One control period of ``run`` from ``sample`` (:class:`Sample`: t = t_k, k,
    last), in place on ``run.x`` and
    the controller's state; returns (status, joint, before): ``before`` is
    True when the period failed before the plant moved (a non-finite or, with
    ``on_limit="fail"``, a too large torque command at t_k), False when it
    failed during the period (compiled code only; ``CTRL`` a compile-time
    constant).

    Both kernels call it: the whole-run loop once per sample, the step kernel
    once per control period of each environment.  ``r`` is the reference row
    (q_d, qd_d, qdd_d) at t_k; with ``last`` the controller's state is kept as
    it was (the last torque of a run is logged, never applied) and the plant
    does not move; row ``row`` of ``logs`` is written when ``row >= 0`` (not
    when the torque is not finite).
    """
    t, k, last = sample
    c = run.ctrl
    sig = run.sig
    # 1. measurement (noise, then delay); the controller's log row cleared
    _sense(run.x, run.hw, sig, c.log, run.sizes, k)
    # 2. control law (updates the controller's state in place, once per sample)
    if last:  # the last torque is logged, never applied: keep the state
        _copy(c.state, sig.keep)  # as it was, so that a chained run adapts t_N once
    controller_step(CTRL, c, run.model, t, sig.y, r, sig.tau)
    if last:
        _copy(sig.keep, c.state)
    # 3. actuator, logging
    status, joint = _actuate(run.x, run.hw, sig, c.log, run.sizes, run.residual, row,
                             logs)
    if status != STATUS_OK:
        return status, joint, True
    if last:
        return STATUS_OK, -1, True
    # 4. plant over one control period (zero-order hold on tau)
    for j in range(clock.n_sub):
        plant_step(run.plant, run.x, t + j * clock.dt, clock.dt, sig.tau_app,
                   run.hw.disturbance)
    status, joint = _check(run.x, run.hw, run.sizes)
    return status, joint, False


# The parts of a control period that do not depend on the plant, controller
# or model: each compiled once (``shared``) and inlined by every kernel.  They
# take only bundles whose types are the same for every combination (never a
# Run, whose type holds the backends' bundles), so that each has one
# signature: one compile, and one cache entry.
# (Element loops throughout: a slice assignment compiles numba's broadcast
# checks and their error messages into every kernel, ~3 s of a cold compile.)

def _sense_py(x, hw, sig, log, sizes, k):
    """The measured joints ``y`` at sample k: the state's joints plus noise
    (``z``: the standard normal draws), through the delay line ``ybuf``; the
    controller's log row set to NaN."""
    n = sizes.joints
    jq = sizes.jq
    jv = sizes.jv
    meas = hw.sensor
    ybuf = sig.ybuf
    delay = int(meas[M_DELAY])
    slot = k % (delay + 1)
    for i in range(n):
        ybuf[slot * 2 * n + i] = x[jq + i]
        ybuf[slot * 2 * n + n + i] = x[jv + i]
    for i in range(2 * n):
        std = meas[MEAS_HEAD + M_NOISE_Q * n + i]   # noise_q then noise_qd blocks
        if std > 0.0:
            ybuf[slot * 2 * n + i] += std * sig.z[i]
    src = (k - delay) % (delay + 1) if k >= delay else 0
    for i in range(2 * n):
        sig.y[i] = ybuf[src * 2 * n + i]
    for i in range(log.shape[0]):
        log[i] = np.nan


def _copy_py(src, dst):
    for i in range(src.shape[0]):
        dst[i] = src[i]


def _actuate_py(x, hw, sig, log, sizes, residual, row, logs):
    """The actuator (loss of effectiveness, then saturation) on the command
    ``tau`` (+ ``extra`` when ``residual``) into ``tau_app``; the sample logged
    in row ``row`` of ``logs`` when ``row >= 0``.  Returns (status, joint): a
    non-finite command fails at t_k, before it is logged; with
    ``on_limit="fail"``, a command beyond its limit fails after."""
    n = sizes.joints
    nx = sizes.nx
    act = hw.actuator
    tau, tau_app = sig.tau, sig.tau_app
    if residual:
        for i in range(n):
            tau[i] += sig.extra[i]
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
            logs.x[row, i] = x[i]
        for i in range(n):
            logs.tau[row, i] = tau_app[i]
        for i in range(log.shape[0]):
            logs.internals[row, i] = log[i]
    if over >= 0:
        return STATUS_TORQUE_LIMIT, over
    return STATUS_OK, -1


def _check_py(x, hw, sizes):
    """(status, joint) of the state after a period: non-finite, beyond the
    bound, or a joint outside its safe region."""
    n = sizes.joints
    nx = sizes.nx
    jq = sizes.jq
    lim = hw.limits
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


# ------------------------------------------------------------------ the run kernel

@jit(inline="always")
def _samples(CTRL, run, clock, window, ref, logs):
    """The loop over the samples of one run's window, one control period each
    (compiled code only; ``CTRL`` a compile-time constant): returns (status,
    n_logged, joint, k), ``k`` (local to the window) the sample whose control
    period ended in a failure.

    The run's state is updated in place: the plant state, the controller
    state, the sensor's delay line and the sensor noise's generator (numba's,
    of this thread: seeded at ``k0 == 0`` only).  ``ref`` is (K, 3n), the
    reference at samples ``k0 .. k0 + K - 1``; the last one is the run's last
    (logged, not applied) when ``window.final``.  So consecutive windows on
    one thread, each starting where the last ended, are the whole run, bit
    for bit."""
    meas = run.hw.sensor
    n = run.sizes.joints
    z = run.sig.z
    noisy = False
    for i in range(2 * n):
        if meas[MEAS_HEAD + M_NOISE_Q * n + i] > 0.0:   # noise_q then noise_qd blocks
            noisy = True
    if noisy and window.k0 == 0:
        np.random.seed(int(meas[M_SEED]))
    Ts = clock.n_sub * clock.dt
    n_samples = ref.shape[0]
    n_logged = 0
    stride = window.stride
    for k in range(n_samples):
        t = window.t0 + (window.k0 + k) * Ts
        if noisy:  # the draws of this sample, in the order of the joints' blocks
            for i in range(2 * n):
                if meas[MEAS_HEAD + M_NOISE_Q * n + i] > 0.0:
                    z[i] = np.random.standard_normal()
        row = k // stride if k % stride == 0 else -1
        sample = Sample(t, window.k0 + k, window.final and k == n_samples - 1)
        status, joint, before = control_period(CTRL, run, clock, ref[k], sample, row, logs)
        if row >= 0 and not (status == STATUS_NONFINITE and before):
            n_logged = row + 1
        if status != STATUS_OK:
            return status, n_logged, joint, k - 1 if before else k
    return STATUS_OK, n_logged, -1, n_samples - 1


# the parts of a run's scratch row start on cache lines (64 bytes), as the
# arrays the kernel allocated for them did: slower loads across lines otherwise
ALIGN = 8   # floats


@jit(inline="always")
def _aligned(o):
    return (o + ALIGN - 1) // ALIGN * ALIGN


def _work_offsets_py(sizes, n_state, _aligned):
    """Where a run's scratch row (:data:`Batch.work`) keeps its parts, each on
    a cache line: the plant's, the model's and the controller's scratch, the
    controller's log row, the signals y, z (2n each), tau, tau_app, extra (n
    each), the kept controller state (``n_state``), the draws (2n); the last
    entry is the row's size (a whole number of cache lines)."""
    n = sizes.joints
    o_pw = 0
    o_mw = _aligned(o_pw + max(sizes.plant_work, 1))
    o_cw = _aligned(o_mw + max(sizes.model_work, 1))
    o_log = _aligned(o_cw + max(sizes.ctrl_work, 1))
    o_y = _aligned(o_log + sizes.log)
    o_z = _aligned(o_y + 2 * n)
    o_tau = _aligned(o_z + 2 * n)
    o_tau_app = _aligned(o_tau + n)
    o_extra = _aligned(o_tau_app + n)
    o_keep = _aligned(o_extra + n)
    o_draws = _aligned(o_keep + n_state)
    return (o_pw, o_mw, o_cw, o_log, o_y, o_z, o_tau, o_tau_app, o_extra, o_keep, o_draws,
            _aligned(o_draws + 2 * n))


_work_offsets = jit(inline="always")(_work_offsets_py)   # called with the compiled _aligned


def work_size(sizes: Sizes, n_state: int) -> int:
    """Floats of one run's scratch row (:data:`Batch.work`)."""
    return int(_work_offsets_py(sizes, n_state, _aligned.py_func)[-1])


def work_rows(n: int, sizes: Sizes, n_state: int) -> np.ndarray:
    """:data:`Batch.work` for ``n`` runs: (n, :func:`work_size`) zeros whose
    rows start on cache lines."""
    size = work_size(sizes, n_state)
    buf = np.zeros(n * size + ALIGN)
    skip = (-buf.ctypes.data // buf.itemsize) % ALIGN
    return buf[skip:skip + n * size].reshape((n, size))


def _make_kernel(PLANT, CTRL, MODEL, VERSION):
    """Compile the run kernel of one (plant backend, controller, model
    backend) combination: the sample loop (:func:`_samples`) of every run of
    a batch.

    The three codes are closure constants, so the compiler keeps only the
    code the combination runs (a runtime code costs about twice the time per
    step, in reference counting of the arrays of the dead branches).  Each
    combination is compiled once and cached on disk: numba keys a closure's
    cache entry on the values it captures, so the closure holds only
    integers (a captured dispatcher or class would pickle differently in
    every process and never hit); the bundle classes come from the registry
    through :func:`_plant` and :func:`_model` at typing time.

    One function without reference counting (``jit(nrt=False)``): it
    allocates nothing (every run's scratch is a row of ``batch.work``, zeroed
    here), and the views and tuples of arrays it makes in every period (the
    reference row, the controller's and the model's views) would otherwise
    cost two atomic operations each, about a fifth of a paper-arm step.  The
    sample loop is written into it, not compiled as a function of its own:
    each function a kernel calls is optimised and code-generated again with
    everything it links, so every layer was seconds of a cold compile.
    """
    def make():
        def kernel(batch, sizes, clock, window, ref, logs, out):
            """The sample loop of every run of ``batch`` (its first axis),
            each with its own scratch; ``out[b]`` (:data:`OUT`) receives run
            b's (status, n_logged, joint, k)."""
            if VERSION < 0:  # never: ties the cache entry to the source version
                return
            n = sizes.joints
            n_state = batch.ctrl_state.shape[1]
            (o_pw, o_mw, o_cw, o_log, o_y, o_z, o_tau, o_tau_app, o_extra, o_keep, o_draws,
             o_end) = _work_offsets(sizes, n_state, _aligned)
            for b in range(batch.x.shape[0]):
                w = batch.work[b]
                for i in range(o_end):
                    w[i] = 0.0
                # every part exactly its size (a row's parts are padded apart)
                plant = _plant(PLANT, batch.plant_topo, batch.plant_params[b],
                               w[o_pw:o_pw + max(sizes.plant_work, 1)])
                model = _model(MODEL, batch.model_topo, batch.model_params[b],
                               w[o_mw:o_mw + max(sizes.model_work, 1)])
                ctrl = ControllerArrays(batch.ctrl_params[b], batch.ctrl_state[b],
                                        w[o_cw:o_cw + max(sizes.ctrl_work, 1)],
                                        w[o_log:o_log + sizes.log])
                sig = Signals(w[o_y:o_y + 2 * n], w[o_z:o_z + 2 * n], batch.ybuf[b],
                              w[o_tau:o_tau + n], w[o_tau_app:o_tau_app + n],
                              w[o_extra:o_extra + n], w[o_keep:o_keep + n_state],
                              w[o_draws:o_draws + 2 * n].reshape((1, 2 * n)))
                hw = Hardware(batch.disturbance[b], batch.actuator[b], batch.sensor[b],
                              batch.limits[b])
                run = Run(plant, model, ctrl, hw, sig, sizes, batch.x[b], False)
                st, nl, jt, kf = _samples(CTRL, run, clock, window, ref,
                                          Logs(logs.x[b], logs.tau[b], logs.internals[b]))
                out[b, OUT_STATUS] = st
                out[b, OUT_LOGGED] = nl
                out[b, OUT_JOINT] = jt
                out[b, OUT_K] = kf
        return kernel

    # one serial kernel per combination, released from the GIL: a batch runs
    # on all cores as slices in threads (simulate_batch), which compiles in
    # about 3/4 of the time of a numba parallel loop and gives the same bits
    return jit(unique_cache_name(make(), "batch", PLANT, CTRL, MODEL), nrt=False, nogil=True)


def _constructor(role: str):
    """``make(CODE, topo, params, work)``: the ``role`` ("plant" or "model")
    bundle of the backend with the compile-time code ``CODE`` on these arrays
    (compiled code only)."""
    def make(CODE, topo, params, work):
        raise NotImplementedError(f"the {role} bundle is made in compiled code only")

    @overload(make, inline="always")
    def _make(CODE, topo, params, work):
        cls = getattr(backends.by_code(literal_code(CODE, role)), role)

        def impl(CODE, topo, params, work):
            return cls(topo, params, work)
        return impl
    return make


_plant = _constructor("plant")
_model = _constructor("model")


@cache
def _kernel(plant: int, ctrl: int, model: int, version: int):
    return _make_kernel(plant, ctrl, model, version)


def prepare(plant: int, model: int) -> None:
    """Compile or load what the plant's and the model's backends call through
    slots (:meth:`spacearm.models.backends.Backend.prepare`): before any
    kernel of theirs runs, compiled now or loaded from the cache."""
    backends.by_code(plant).prepare()
    backends.by_code(model).prepare()


def kernel(plant: int, ctrl: int, model: int):
    """The compiled run kernel of one combination of codes (the plant's
    backend, the controller, the model's backend), over a batch (GIL released)."""
    prepare(plant, model)
    return _kernel(plant, ctrl, model, version())


def _linked(plant: int, model: int) -> tuple:
    """The slot functions of the plant's and the model's backends, each once."""
    return tuple(dict.fromkeys(backends.by_code(plant).linked
                               + backends.by_code(model).linked))


def compile_jobs() -> int:
    """How many processes a cold compile uses: ``SPACEARM_COMPILE_JOBS`` (1
    or 2) in the environment, else 2 when a core is free (Linux, two cores or
    more, fewer threads of other processes running now than the cores minus one,
    :func:`running_elsewhere`: on a busy machine a second compiling process
    would only share this one's core), else 1.  Never 2 where processes
    cannot be forked (not Linux)."""
    if not sys.platform.startswith("linux"):
        return 1
    cores = os.cpu_count() or 1
    given = os.environ.get("SPACEARM_COMPILE_JOBS", "").strip()
    if given in ("1", "2"):
        return min(int(given), max(cores, 1), 2)
    try:
        idle = running_elsewhere() < cores - 1
    except OSError:
        idle = False
    return 2 if cores >= 2 and idle else 1


def running_elsewhere(samples: int = 5, period: float = 0.004) -> int:
    """How many threads of other processes are running or runnable now (state
    R in /proc/PID/task/TID/stat), the median of a few samples ~20 ms apart
    (a scan costs ~2 ms).  Not this process's own threads: a BLAS pool
    spinning after a NumPy call is not a competing job.  A copy compiling
    ahead (:func:`_prefetch`) counts: a second compiling process beside it
    would take its core and delay the kernel it compiles.  Not the load
    average: that one lags a minute behind, so a machine that had just
    finished a job (``pip install``, the run before) looked busy, and a first
    run compiled in one process beside an idle core."""
    me = str(os.getpid())
    counts = []
    for k in range(samples):
        if k:
            time.sleep(period)
        n = 0
        for pid in os.listdir("/proc"):
            if not pid.isdigit() or pid == me:
                continue
            try:
                for tid in os.listdir(f"/proc/{pid}/task"):
                    with open(f"/proc/{pid}/task/{tid}/stat", "rb") as f:
                        stat = f.read()
                    end = stat.rindex(b")")   # the name may hold spaces and parentheses
                    n += stat[end + 2:end + 3] == b"R"
            except (OSError, ValueError):   # gone meanwhile
                continue
        counts.append(n)
    counts.sort()
    return counts[len(counts) // 2]


def compiled_kernel(plant: int, ctrl: int, model: int, args: tuple):
    """:func:`kernel`, compiled (or loaded) for the arguments ``args`` of its
    call, with every slot filled: ready to run.

    On a cold cache, with :func:`compile_jobs` 2, one independent part of
    the work is compiled in a forked copy of this process
    (:func:`spacearm._jit.compile_away`), which writes numba's disk cache,
    while this process compiles the rest; then it loads the copy's work.  The
    part is the first slot function that is not cached (a tree's plant step:
    the RK4 of the ABA, the largest single compile), else the controller's
    step (with its model), whose call the kernel's typing passes without
    waiting (:func:`spacearm._jit.chosen_call`).  Both cores work on a first
    run: the same compiled code, sooner.  Under :func:`likely_next` the same
    cold compile also starts the prefetch of the named controllers' kernels
    (:func:`_prefetch`), and a kernel such a copy is compiling is awaited
    instead of compiled again.  A kernel already in memory returns at once
    (nothing is read from the machine or the disk on a warm call)."""
    from spacearm import _jit

    run = _kernel(plant, ctrl, model, version())
    if run.signatures:   # compiled or loaded in this process: one signature per kernel
        prepare(plant, model)
        return run
    sig = tuple(run.typeof_pyval(a) for a in args)
    if _jit.any_away():   # a copy compiling this kernel ahead (_prefetch): wait for it
        if _jit.compiling_away(run, sig) and not _jit.load_cached(run, sig):
            from spacearm.simulation import compiling

            compiling.waiting()
        _jit.join_away(run, sig)
    todo = [fn for fn in _linked(plant, model) if not fn.load()]
    if not _jit.load_cached(run, sig):   # a cold compile
        if compile_jobs() > 1:   # a core free: a copy takes one part
            from spacearm.output import fork_child

            if todo:
                todo[0].start(fork_child)
            else:
                step = _controller_call(ctrl, model, version())
                argtypes = _controller_types(model)
                if not _jit.load_cached(step, argtypes):
                    _jit.compile_away(step, argtypes, fork_child)
                _prefetch(plant, ctrl, model, sig)
        # the rest now, beside any copy of this process (this one's, or one that
        # compile_ahead started, which running_elsewhere counts as busy)
        for fn in todo[1:]:
            fn.ready()
        run.compile(sig)
    prepare(plant, model)   # waits for a copy still running; loads or compiles what is left
    return run


# the controller codes a caller runs next on the same plant and model (a
# scenario's declared laws: :func:`likely_next`)
_LIKELY: ContextVar[tuple[int, ...]] = ContextVar("spacearm_likely_next", default=())


@contextmanager
def likely_next(codes):
    """Around a run whose caller will probably run the controllers ``codes``
    next on the same model (:func:`spacearm.scenarios.run`: the laws the
    scenario declares a table for): a cold compile of this run's kernel then
    starts the compile of those controllers' kernels (:func:`_prefetch`)."""
    token = _LIKELY.set(tuple(codes))
    try:
        yield
    finally:
        _LIKELY.reset(token)


def _prefetch(plant: int, ctrl: int, model: int, sig: tuple) -> None:
    """At a cold compile with a core free (:func:`compile_jobs` 2), of a
    kernel that needs no slot function compiled: the kernels of the
    controllers :func:`likely_next` names, other than ``ctrl`` and not
    cached, for the same plant, model and argument types ``sig``, compiled
    in turn in a forked copy of this process at the lowest priority
    (``nice`` 19: it takes only a core nobody else wants), silent, ending
    with this process; the longest compile first (NSMCTC's), since this
    process takes back any the copy has not started when it gets to it
    (:func:`spacearm._jit.compile_away_in_turn`), and waits for one the copy
    compiles.  The README's snippet runs CTC, SMC and NSMCTC in turn: the
    copy compiles NSMCTC's kernel while this process compiles CTC's and
    SMC's.  ``SPACEARM_PREFETCH=0`` switches it off."""
    if os.environ.get("SPACEARM_PREFETCH", "1") == "0":
        return
    from spacearm import _jit
    from spacearm.output import fork_child
    from spacearm.simulation.compiling import CONTROLLER_FACTOR

    codes = [c for c in dict.fromkeys(_LIKELY.get()) if c != ctrl]
    codes.sort(key=lambda c: -CONTROLLER_FACTOR.get(registry.class_of(c).__name__, 1.0))
    kernels = [_kernel(plant, code, model, version()) for code in codes]
    todo = [(k, sig) for k in kernels if not _jit.load_cached(k, sig)]
    _jit.compile_away_in_turn(todo, lambda work: fork_child(_in_background(work)))


def _in_background(work):
    """``work`` at the lowest priority, with /dev/null for its standard streams
    (a copy outliving its parent's last line must not hold a pipe open)."""
    def quiet():
        os.nice(19)
        null = os.open(os.devnull, os.O_RDWR)
        for fd in (0, 1, 2):
            os.dup2(null, fd)
        work()
    return quiet


def compile_ahead(backend) -> bool:
    """Start compiling the first slot function of ``backend`` (a
    :class:`~spacearm.models.backends.Backend`) that is not cached, in a
    forked copy of this process (:func:`compile_jobs` 2), for a kernel that
    this process compiles later (:func:`compiled_kernel` then waits for the
    copy): whether a copy was started.  For a caller that knows the backend
    before the robot is built and checked, which compiles too (``spacearm
    simulate`` with a robot on a free base: the spatial tree)."""
    from spacearm.output import fork_child

    for fn in backend.linked:
        if not fn.load():   # cold: only then is the machine's load read (~30 ms)
            return compile_jobs() > 1 and fn.start(fork_child)
    return False


def _controller_types(MODEL: int) -> tuple:
    """The types of a controller step's arguments after its code, as the
    kernels' control period passes them: the bundles of contiguous views,
    the time, y, r and tau (contiguous)."""
    from numba import typeof, types

    f1, i2 = np.zeros(1), np.zeros((1, 1), dtype=np.int64)
    vec = types.Array(types.float64, 1, "C")
    return (typeof(ControllerArrays(f1, f1, f1, f1)),
            typeof(backends.by_code(MODEL).model(i2, f1, f1)), types.float64, vec, vec, vec)


# ---------------------------------------------------------------- the step kernel

# where each environment's packed rows keep their parts (the step kernel's
# offsets into its parameter row F, its state row S and its work row W)
STEP = Layout("step", head=tuple((name, 1) for name in (
    "pp", "dist", "act", "meas", "lim", "cp", "mp", "f_end",
    "x", "cs", "ybuf", "k", "s_end",
    "pw", "mw", "cw", "tau", "tau_app", "log", "y", "keep", "z", "w_end")))
(STEP_HEAD, O_PP, O_DIST, O_ACT, O_MEAS, O_LIM, O_CP, O_MP, O_F_END, O_X, O_CS, O_YBUF, O_K,
 O_S_END, O_PW, O_MW, O_CW, O_TAU, O_TAU_APP, O_LOG, O_Y, O_KEEP, O_Z,
 O_W_END) = STEP.constants()
# an environment's outcome after a step
ENV_OUT = Layout("env outcome", head=(("status", 1), ("joint", 1), ("periods", 1)))
ENV_OUT_SIZE, EO_STATUS, EO_JOINT, EO_PERIODS = ENV_OUT.constants()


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


class EnvBatch(NamedTuple):
    """N environments packed for :func:`step_kernel`: per environment b a
    parameter row ``F[b]``, a state row ``S[b]`` and a work row ``W[b]`` (parts
    at the offsets ``off`` of :data:`STEP`), the torque ``extra[b]`` added to
    the controller's output (the action), the noise draws ``Z[b, p]`` of
    period p, ``active[b] == 0`` to skip it; the plant state entries ``sel``
    appended to the observation."""

    plant_topo: np.ndarray
    model_topo: np.ndarray
    F: np.ndarray
    S: np.ndarray
    W: np.ndarray
    off: np.ndarray
    extra: np.ndarray
    Z: np.ndarray
    active: np.ndarray
    sel: np.ndarray


class EnvOutput(NamedTuple):
    """What a step writes per environment: the observation (q - q_d,
    qd - qd_d, q_d, qd_d, x[sel]) at the new sample, the torque applied over
    the last period, and :data:`ENV_OUT` (status, joint, periods run)."""

    obs: np.ndarray
    tau: np.ndarray
    out: np.ndarray


class EnvSteps(NamedTuple):
    """An environment's step: ``n_periods`` control periods from sample ``k``."""

    k: int
    n_periods: int


def env_periods(PLANT, CTRL, MODEL, run, clock, ref, steps, logs):
    """:func:`_env_periods` of the combination, called from the step kernel
    (compiled code only; reached through an overload: a captured dispatcher would
    pickle differently in every process, and the closure's cache never hit)."""
    raise NotImplementedError("env_periods runs in compiled code only")


@overload(env_periods)
def _env_periods_impl(PLANT, CTRL, MODEL, run, clock, ref, steps, logs):
    periods = _env_periods(literal_code(PLANT, "plant"), literal_code(CTRL, "controller"),
                           literal_code(MODEL, "model"), version())

    def impl(PLANT, CTRL, MODEL, run, clock, ref, steps, logs):
        return periods(run, clock, ref, steps, logs)
    return impl


@cache
def _env_periods(PLANT: int, CTRL: int, MODEL: int, VERSION: int):
    """``steps.n_periods`` control periods of one environment from sample
    ``steps.k``, each with its row of noise draws (``run.sig.draws``, periods
    x 2n) copied into ``run.sig.z``; returns (status, joint, k, periods run).

    Compiled once per combination without reference counting, like the run
    kernel's sample loop: the bundles the step kernel made for the
    environment cost nothing per period (in the reference-counted parallel
    loop, each would update the shared count of its parent array, from
    every thread, in every period)."""
    def periods(run, clock, ref, steps, logs):
        k = steps.k
        if VERSION < 0:  # never: ties the cache entry to the source version
            return STATUS_OK, -1, k, 0
        Ts = clock.n_sub * clock.dt
        z, draws = run.sig.z, run.sig.draws
        status = STATUS_OK
        joint = -1
        done = 0
        for p in range(steps.n_periods):
            for i in range(z.shape[0]):   # this period's noise draws
                z[i] = draws[p, i]
            status, joint, before = control_period(CTRL, run, clock, ref[k],
                                                   Sample(k * Ts, k, False), -1, logs)
            if not before:  # the plant moved over this period
                k += 1
                done += 1
            if status != STATUS_OK:
                break
        return status, joint, k, done

    return jit(unique_cache_name(periods, "env", PLANT, CTRL, MODEL), nrt=False)


# an environment's rows (parameters and workspace, in doubles) from which the step
# kernel of a backend that asks for it (Backend.prefetch: the trees) prefetches the
# next environment's: measured on 1024 environments, two cores, the 7-DOF
# servicer's (3410 doubles) ~10 % faster; the paper arm's closed form (255) never
PREFETCH_ROW = 1024


def _make_step_kernel(PLANT, CTRL, MODEL, VERSION, PARALLEL):
    """Compile the step kernel of one combination: every active environment
    of a batch advances by ``n_periods`` control periods per call, each
    period one :func:`control_period` (the same compiled step as a whole
    run's, :func:`_env_periods`).  ``ref`` (K + 1, 3n) is the reference at
    every sample k (t_k = k Ts), shared by all environments."""
    PREFETCH = backends.by_code(PLANT).prefetch   # (a closed form's kernel: none)

    def make():
        def step(envs, sizes, clock, ref, n_periods, result):
            if VERSION < 0:  # never: ties the cache entry to the source version
                return
            n = sizes.joints
            jq = sizes.jq
            jv = sizes.jv
            off = envs.off
            scratch = np.zeros((1, 1))
            nenv = envs.F.shape[0]
            ahead = PREFETCH and envs.F.shape[1] + envs.W.shape[1] >= PREFETCH_ROW
            for b in prange(nenv):  # a plain range when not compiled parallel
                if ahead and b + 1 < nenv:
                    # the next environment's rows into the caches while this one
                    # computes (1024 servicers' rows: 28 MB, no cache holds them)
                    prefetch(envs.F[b + 1], 0, envs.F.shape[1])
                    prefetch(envs.S[b + 1], 0, envs.S.shape[1])
                    prefetch(envs.W[b + 1], 0, envs.W.shape[1])
                if envs.active[b] != 0:
                    f = envs.F[b]
                    s = envs.S[b]
                    w = envs.W[b]
                    plant = _plant(PLANT, envs.plant_topo, f[off[O_PP]:off[O_DIST]],
                                   w[off[O_PW]:off[O_MW]])
                    model = _model(MODEL, envs.model_topo, f[off[O_MP]:off[O_F_END]],
                                   w[off[O_MW]:off[O_CW]])
                    ctrl = ControllerArrays(f[off[O_CP]:off[O_MP]], s[off[O_CS]:off[O_YBUF]],
                                            w[off[O_CW]:off[O_TAU]], w[off[O_LOG]:off[O_Y]])
                    hw = Hardware(f[off[O_DIST]:off[O_ACT]], f[off[O_ACT]:off[O_MEAS]],
                                  f[off[O_MEAS]:off[O_LIM]], f[off[O_LIM]:off[O_CP]])
                    tau_app = w[off[O_TAU_APP]:off[O_LOG]]
                    sig = Signals(w[off[O_Y]:off[O_KEEP]], w[off[O_Z]:off[O_W_END]],
                                  s[off[O_YBUF]:off[O_K]], w[off[O_TAU]:off[O_TAU_APP]], tau_app,
                                  envs.extra[b], w[off[O_KEEP]:off[O_Z]], envs.Z[b])
                    x = s[off[O_X]:off[O_CS]]
                    run = Run(plant, model, ctrl, hw, sig, sizes, x, True)
                    status, joint, k, done = env_periods(
                        PLANT, CTRL, MODEL, run, clock, ref,
                        EnvSteps(int(s[off[O_K]]), n_periods), Logs(scratch, scratch, scratch))
                    s[off[O_K]] = k
                    obs = result.obs
                    for i in range(n):
                        obs[b, i] = x[jq + i] - ref[k, i]
                        obs[b, n + i] = x[jv + i] - ref[k, n + i]
                        obs[b, 2 * n + i] = ref[k, i]
                        obs[b, 3 * n + i] = ref[k, n + i]
                        result.tau[b, i] = tau_app[i]
                    for j in range(envs.sel.shape[0]):
                        obs[b, 4 * n + j] = x[envs.sel[j]]
                    result.out[b, EO_STATUS] = status
                    result.out[b, EO_JOINT] = joint
                    result.out[b, EO_PERIODS] = done
        return step

    return jit(parallel=PARALLEL)(unique_cache_name(make(), "step", PLANT, CTRL, MODEL,
                                                    int(PARALLEL)))


@cache
def _step_kernel(plant: int, ctrl: int, model: int, version: int, parallel: bool):
    return _make_step_kernel(plant, ctrl, model, version, parallel)


def step_kernel(plant: int, ctrl: int, model: int, parallel: bool = True):
    """The compiled step of one combination of codes: a batch of environments
    advanced by whole control periods (:func:`_make_step_kernel`); ``parallel``
    over all cores (a vector environment), or on the calling thread (one
    environment: no thread-pool start per call)."""
    prepare(plant, model)
    return _step_kernel(plant, ctrl, model, version(), bool(parallel))
