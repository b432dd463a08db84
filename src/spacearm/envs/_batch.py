"""Environments packed for the compiled step kernel.

A :class:`Batch` holds N environments of one plant class and one controller
(their parameters free to differ) as the packed rows the step kernel of
:mod:`spacearm.simulation.kernel` reads: per environment a parameter row
(plant, disturbance, actuator, sensor, limits, controller, model), a state
row (plant state, controller state, sensor delay line, sample index) and a
scratch row.  One call of :meth:`Batch.step` advances every active
environment by ``periods`` control periods, each one ``control_period`` of
the kernel, the same compiled step as ``simulate``'s.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from spacearm._jit import jit
from spacearm.disturbances import DISTURBANCE
from spacearm.layout import Layout
from spacearm.simulation import compiling, kernel
from spacearm.simulation.hardware import ACTUATOR, LIMITS, SENSOR
from spacearm.simulation.status import STATUS_OK


class Batch:
    """N environments for the step kernel.

    Parameters
    ----------
    plant : the plant of environment 0 (sizes and topology of all)
    controller : the controller (every environment runs it)
    n_envs : int
    ref : (K + 1, 3n) the reference (q_d, qd_d, qdd_d) at every sample t_k = k Ts
    n_sub : RK4 steps per control period
    dt : RK4 step [s]
    periods : control periods per call of :meth:`step`
    sel : indices of the plant state appended to the observation
    delay : the sensor's delay [samples]
    parallel : run the environments on all cores
    """

    def __init__(self, plant, controller, n_envs: int, ref: np.ndarray, n_sub: int, dt: float,
                 periods: int, sel, delay: int, parallel: bool) -> None:
        n = plant.n_joints
        self.n_joints = n
        self.n_envs = n_envs
        self.ref = np.ascontiguousarray(ref, dtype=float)
        self.n_sub, self.dt, self.periods = int(n_sub), float(dt), int(periods)
        sel = np.ascontiguousarray(sel, dtype=np.int64)
        model = controller.model
        nx = plant.state_size
        jq, jv = plant.joint_index
        n_log = len(controller.log_names())
        self.sizes = kernel.Sizes(
            joints=n, nx=nx, jq=jq, jv=jv, plant_work=plant.plant_work_size(),
            model_work=model.model_work_size(), ctrl_work=controller.work_size(), log=n_log)
        self.clock = kernel.Clock(dt=self.dt, n_sub=self.n_sub)
        cs = controller.initial_state()
        sizes = {
            "pp": plant.plant_params.size, "dist": DISTURBANCE.size(n), "act": ACTUATOR.size(n),
            "meas": SENSOR.size(n), "lim": LIMITS.size(n), "cp": controller.params_vector().size,
            "mp": model.model_params.size, "x": nx, "cs": cs.size, "ybuf": (delay + 1) * 2 * n,
            "k": 1, "pw": max(plant.plant_work_size(), 1), "mw": max(model.model_work_size(), 1),
            "cw": max(controller.work_size(), 1), "tau": n, "tau_app": n, "log": n_log,
            "y": 2 * n, "keep": cs.size, "z": 2 * n}
        self.off = kernel.step_offsets(sizes)
        f_size = int(self.off[kernel.O_F_END])
        s_size = int(self.off[kernel.O_S_END])
        w_size = int(self.off[kernel.O_W_END])
        self.envs = kernel.EnvBatch(
            plant_topo=np.ascontiguousarray(plant.topology),
            model_topo=np.ascontiguousarray(model.topology), F=np.zeros((n_envs, f_size)),
            S=np.zeros((n_envs, s_size)), W=np.zeros((n_envs, w_size)), off=self.off,
            extra=np.zeros((n_envs, n)), Z=np.zeros((n_envs, self.periods, 2 * n)),
            active=np.ones(n_envs, dtype=np.int8), sel=sel)
        self.F, self.S, self.W = self.envs.F, self.envs.S, self.envs.W
        self.extra, self.Z, self.active, self.sel = (self.envs.extra, self.envs.Z,
                                                     self.envs.active, sel)
        self.result = kernel.EnvOutput(obs=np.zeros((n_envs, 4 * n + sel.size)),
                                       tau=np.zeros((n_envs, n)),
                                       out=np.zeros((n_envs, kernel.ENV_OUT_SIZE),
                                                    dtype=np.int64))
        self.obs, self.tau, self.out = self.result
        self.clipped = np.zeros((n_envs, n))
        self.reward = np.zeros(n_envs)
        self.metrics = np.zeros((n_envs, METRICS.size(n)))
        self._rmse = slice(MET_HEAD + MET_RMSE * n, MET_HEAD + (MET_RMSE + 1) * n)
        self._peak = slice(MET_HEAD + MET_PEAK * n, MET_HEAD + (MET_PEAK + 1) * n)
        self._x = slice(int(self.off[kernel.O_X]), int(self.off[kernel.O_CS]))
        self._k = int(self.off[kernel.O_K])
        self._kernel = kernel.step_kernel(plant.backend.code, controller.code,
                                          model.backend.code, parallel)
        self._announce = (f"environments' step for {plant.name} / {type(controller).__name__}",
                          f"{plant.backend.name}, step", type(controller).__name__)
        self._memo: dict = {}

    def _packed(self, part: str, key: tuple, pack):
        """``pack()``, or its value of the last call for the same objects
        ``key`` (compared by identity: the parameter objects are immutable).
        A vector environment resets thousands of environments with the same
        hardware and controller, and packing them cost more than a step."""
        last = self._memo.get(part)
        if last is None or len(last[0]) != len(key) \
                or any(a is not k for a, k in zip(last[0], key)):
            last = (key, pack())
            self._memo[part] = last
        return last[1]

    def set_env(self, b: int, plant, controller, disturbance, sensor, actuator, limits,
                bound: float, x0: np.ndarray) -> None:
        """Environment b from its plant, hardware and start state, at k = 0."""
        n = self.n_joints
        off = self.off
        F = self.F[b]
        F[off[kernel.O_PP]:off[kernel.O_DIST]] = self._packed("pp", (plant,),
                                                              lambda: plant.plant_params)
        F[off[kernel.O_DIST]:off[kernel.O_ACT]] = self._packed(
            "dist", (disturbance,), lambda: disturbance.vector(n))
        F[off[kernel.O_ACT]:off[kernel.O_F_END]] = self._packed(
            "fixed", (actuator, sensor, limits, bound, controller), lambda: np.concatenate([
                actuator.vector(n), sensor.vector(n), limits.vector(n, bound),
                controller.params_vector(), controller.model.model_params]))
        cs = self._packed("cs", (controller,), controller.initial_state)
        self.S[b] = 0.0
        self.S[b, self._x] = x0
        cs_at = int(off[kernel.O_CS])
        self.S[b, cs_at:cs_at + cs.size] = cs
        self.W[b] = 0.0
        self.metrics[b] = 0.0

    def state(self, b: int | slice = slice(None)) -> np.ndarray:
        """The plant states (a view)."""
        return self.S[b, self._x]

    def k(self) -> np.ndarray:
        """The sample index of every environment."""
        return self.S[:, self._k].astype(np.int64)

    def observe(self, b: int) -> np.ndarray:
        """The observation of environment b at its current sample, computed as
        the kernel computes it after a step (the observation of a reset)."""
        n = self.n_joints
        x = self.S[b, self._x]
        r = self.ref[int(self.S[b, self._k])]
        jq, jv = self.sizes.jq, self.sizes.jv
        return np.concatenate([x[jq:jq + n] - r[:n], x[jv:jv + n] - r[n:2 * n], r[:n],
                               r[n:2 * n], x[self.sel]])

    def set_actions(self, actions: np.ndarray, scale: np.ndarray) -> None:
        """Validated actions (N, n) to torques: ``ValueError`` if one is not
        finite, before any compiled step runs."""
        if not prepare_actions(actions, scale, self.clipped, self.extra):
            raise ValueError("action: expected finite numbers, got NaN or inf")

    def finish(self, low: np.ndarray, high: np.ndarray, weights: np.ndarray,
               step_time: float) -> None:
        """Observations clipped into the space, rewards and metrics (:func:`finish_step`)."""
        finish_step(Rewarded(self.obs, self.clipped, self.tau, self.active, self.out),
                    Shaping(low, high, weights, step_time), self.reward, self.metrics, STATUS_OK)

    def episode(self, b) -> dict:
        """The metrics of environment(s) b so far."""
        m = self.metrics[b]
        return {"rmse": m[..., self._rmse].copy(), "max_abs_error": m[..., self._peak].copy(),
                "effort": m[..., MET_EFFORT].copy(), "episode_return": m[..., MET_RET].copy(),
                "steps": m[..., MET_STEPS].astype(np.int64)}

    def step(self) -> None:
        """Advance every active environment (``active``) by ``periods``
        control periods under the torques ``extra`` added to the controller's;
        fills ``obs``, ``tau`` and ``out`` = (status, joint, periods run)."""
        if self._announce is None:
            self._kernel(self.envs, self.sizes, self.clock, self.ref, self.periods, self.result)
            return
        with compiling.announced(*self._announce):   # the first step may compile
            self._kernel(self.envs, self.sizes, self.clock, self.ref, self.periods, self.result)
        self._announce = None


# the episode so far, per environment (a row of Batch.metrics)
METRICS = Layout("metrics", head=(("effort", 1), ("ret", 1), ("steps", 1)),
                 joint=("se", "peak", "rmse"))
MET_HEAD, MET_EFFORT, MET_RET, MET_STEPS, MET_SE, MET_PEAK, MET_RMSE = METRICS.constants()
# the reward's weights (a vector: the compiled finish reads them by name)
WEIGHTS = Layout("weights", head=(("error", 1), ("rate", 1), ("effort", 1), ("failure", 1)))
_, W_ERROR, W_RATE, W_EFFORT, W_FAILURE = WEIGHTS.constants()


@jit
def prepare_actions(a, scale, clipped, extra):
    """``clipped`` = clip(a, -1, 1), ``extra`` = clipped * scale (the torques
    of the actions); False, with nothing written, if an action is not finite."""
    N, n = a.shape
    for b in range(N):
        for i in range(n):
            if not math.isfinite(a[b, i]):
                return False
    for b in range(N):
        for i in range(n):
            c = min(max(a[b, i], -1.0), 1.0)
            clipped[b, i] = c
            extra[b, i] = c * scale[i]
    return True


@jit(inline="always")
def clip_row(o, low, high):
    """o inside [low, high], in place; a NaN (of a diverged state) to 0 first."""
    for j in range(o.shape[0]):
        v = o[j]
        if math.isnan(v):
            v = 0.0
        o[j] = min(max(v, low[j]), high[j])


@jit
def clip_observation(o, low, high):
    """:func:`clip_row` of one observation (a reset's), in place."""
    clip_row(o, low, high)


class Rewarded(NamedTuple):
    """What a step of the kernel left per environment: its observation (the
    kernel's), its clipped action, the torque applied, whether it is active,
    the kernel's outcome (:data:`kernel.ENV_OUT`)."""

    obs: np.ndarray
    clipped: np.ndarray
    tau: np.ndarray
    active: np.ndarray
    out: np.ndarray


class Shaping(NamedTuple):
    """The observation's bounds and the reward's weights (:data:`WEIGHTS`) and step [s]."""

    low: np.ndarray
    high: np.ndarray
    weights: np.ndarray
    step_time: float


@jit
def finish_step(envs, shaping, reward, metrics, status_ok):
    """After a step of the kernel, per active environment: the observation
    clipped into [low, high] (a non-finite entry of a diverged state to 0 first),
    the reward -(w_e |e|^2 + w_ed |e'|^2 + w_u |a|^2) step_time (- w_failure on a
    failure), the episode's metrics; inactive environments get reward 0."""
    obs, clipped, tau, active, out = envs
    low, high, weights, step_time = shaping
    N, n = clipped.shape
    for b in range(N):
        if active[b] == 0:
            reward[b] = 0.0
            continue
        clip_row(obs[b], low, high)
        e2 = 0.0
        ed2 = 0.0
        a2 = 0.0
        u2 = 0.0
        for i in range(n):
            e = obs[b, i]
            ed = obs[b, n + i]
            e2 += e * e
            ed2 += ed * ed
            a2 += clipped[b, i] * clipped[b, i]
            u2 += tau[b, i] * tau[b, i]
        r = -(weights[W_ERROR] * e2 + weights[W_RATE] * ed2 + weights[W_EFFORT] * a2) * step_time
        if out[b, kernel.EO_STATUS] != status_ok:
            r -= weights[W_FAILURE]
        reward[b] = r
        m = metrics[b]
        steps = m[MET_STEPS] + 1.0
        m[MET_STEPS] = steps
        m[MET_EFFORT] += u2 * step_time
        m[MET_RET] += r
        for i in range(n):
            e = obs[b, i]
            se = m[MET_HEAD + MET_SE * n + i] + e * e
            m[MET_HEAD + MET_SE * n + i] = se
            m[MET_HEAD + MET_PEAK * n + i] = max(m[MET_HEAD + MET_PEAK * n + i], abs(e))
            m[MET_HEAD + MET_RMSE * n + i] = math.sqrt(se / steps)
