"""``spacearm/Capture3D-v0``: the 3-D capture's grasp, through contact.

A 3-D capture scenario (``scenarios/data/capture-3d.toml``: the 7-DOF
servicer on a free base, the tumbling 300 kg upper stage and its handle)
is flown once, when the task is built, up to ``grasp_lead`` seconds before
the capture time t_c (:func:`spacearm.mission.capture3d.fly_capture_3d`:
the pose sensor, the MEKF, the re-planned approach).  An episode starts
there: the servicer on its planned approach, the target drawn around its
true state at that time (its centre of mass shifted by ``position_spread``
[m] per axis, its body rate scaled by ``1 + U(-rate_spread, rate_spread)``
per axis).  The gripper must bring the handle into its jaws at a low
relative speed so that they close (``[gripper] capture_tolerance``,
``capture_speed``).

The physics is the mission's own compiled grasp step
(:func:`spacearm.mission.grasp_kernel.grasp_step`: the Robot's ABA on its
free base, the target's free-body motion, the Hunt-Crossley contact with
friction between the gripper's spheres and the bar), ``dt`` = ``[scenario]
dt`` per grasp step, ``steps_per_action`` of them per environment step;
its vector environment (:class:`Capture3DVectorEnv`) advances N systems in
one parallel compiled call (:func:`spacearm.mission.grasp_kernel.batch_run`),
and a single environment is that batch with N = 1.

* **Action:** joint torques in [-1, 1], times ``residual_fraction`` of each
  joint's URDF effort, added to the mission's approach law (the plan's
  torque plus its joint PD, evaluated at every grasp step) with
  ``residual=True`` (default: a zero action flies the mission's grasp); the
  torques alone with ``residual=False``.
* **Observation** (31 entries, :data:`OBS_NAMES`): the handle's centre in the
  gripper's frame [m] (3), its velocity relative to the gripper, in the
  gripper's frame [m/s] (3), the joints q [rad] (7) and qd [rad/s] (7), the
  base's quaternion (4) and velocity (6, its frame), the time to t_c [s].
* **Reward:** ``-(w_position |d| + w_velocity |v| + w_effort |a|^2)
  step_time``, ``+ success_bonus`` when the jaws close, ``- failure_penalty``
  on a failure.
* **Ends:** terminated when the jaws close (``info["is_success"] = True``)
  or on a failure, whose reason is ``info["failure"]`` (``"force limit"``,
  ``"joint limit"``, ``"pushed away"``, ``"diverged"``); truncated after
  ``episode_time`` seconds (``info["failure"] = "missed"``).

See ``docs/envs.md``.
"""

from __future__ import annotations

import math
from functools import cache

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv

from spacearm.envs.tracking import _number, _whole, check_actions
from spacearm.envs.vector import declare_spaces, env_seeds, vector_arguments
from spacearm.mission import grasp_kernel as gk
from spacearm.mission.contact import S_C, S_H, S_P, STATE_SIZE
from spacearm.mission.gripper import OUTCOMES, target_state

OBS_NAMES = (tuple(f"handle_{a}" for a in "xyz") + tuple(f"handle_v{a}" for a in "xyz")
             + tuple(f"q{i + 1}" for i in range(7)) + tuple(f"qd{i + 1}" for i in range(7))
             + ("base_qx", "base_qy", "base_qz", "base_qw", "base_vx", "base_vy", "base_vz",
                "base_wx", "base_wy", "base_wz", "time_to_capture"))
OBS_BOUND = 1e3      # every observation entry is clipped to +-OBS_BOUND


@cache
def _flown(scenario: str):
    """The scenario flown to the grasp's start (cached per scenario): (the
    scenario, the robot's q and v at t0, t0, the approach law)."""
    from spacearm.mission.capture3d import fly_capture_3d, load_capture_3d

    sc = load_capture_3d(scenario)
    run = fly_capture_3d(sc, hold=min(sc.detumble["lock_after"], 0.1))
    robot, plan = sc.robot, run.plan
    Hs = robot.generalized_inertia(plan.x0[:robot.nq])
    law = gk.TrackingLaw(plan.t, plan.q, plan.qd, plan.t_plan, plan.tau, Hs,
                         np.array([sc.settings["kp"], sc.settings["kd"]], float))
    t0 = float(run.t_approach[-1])
    return sc, run.q_approach[-1].copy(), run.v_approach[-1].copy(), t0, law


class Capture3DTask:
    """What every environment of ``spacearm/Capture3D-v0`` shares (see the
    module's docstring for the keywords)."""

    def __init__(self, scenario: str = "capture-3d", steps_per_action: int = 10,
                 episode_time: float | None = None, residual: bool = True,
                 residual_fraction: float = 0.05, position_spread: float = 0.01,
                 rate_spread: float = 0.1, w_position: float = 1.0, w_velocity: float = 1.0,
                 w_effort: float = 1e-3, success_bonus: float = 10.0,
                 failure_penalty: float = 10.0) -> None:
        if not isinstance(scenario, str):
            raise ValueError(f"scenario: expected a capture-3d scenario name or path, got "
                             f"{scenario!r}")
        self.steps_per_action = _whole("steps_per_action", steps_per_action, 1, 10_000)
        self.residual = bool(residual)
        self.residual_fraction = _number("residual_fraction", residual_fraction, lo=0.0,
                                         lo_open=True, hi=1.0)
        self.position_spread = _number("position_spread", position_spread, hi=1.0)
        self.rate_spread = _number("rate_spread", rate_spread, hi=1.0)
        self.weights = tuple(_number(k, v, hi=1e6) for k, v in (
            ("w_position", w_position), ("w_velocity", w_velocity), ("w_effort", w_effort)))
        self.success_bonus = _number("success_bonus", success_bonus, hi=1e6)
        self.failure_penalty = _number("failure_penalty", failure_penalty, hi=1e6)
        from spacearm.validation import SpacearmError

        try:
            sc, q0, v0, t0, law = _flown(scenario)
        except SpacearmError as exc:
            raise ValueError(f"scenario: {exc}") from None
        self.scenario, self.q0, self.v0, self.t0 = sc, q0, v0, t0
        robot = sc.robot
        if robot.n_joints != 7:
            raise ValueError(f"scenario: the observation is laid out for a 7-joint arm, "
                             f"{robot.name} has {robot.n_joints}")
        self.robot, self.n_joints = robot, robot.n_joints
        self.law = law if self.residual else gk.TrackingLaw(
            np.zeros(0), np.zeros((0, 7)), np.zeros((0, 7)), np.zeros(0), np.zeros((0, 7)),
            np.zeros((7, 7)), np.zeros(2))
        self.model, self.contact = gk.pack(robot, sc.target, sc.fixture, sc.law, sc.gripper)
        self.h = float(sc.settings["dt"])
        self.step_time = self.h * self.steps_per_action
        lead = float(sc.settings["grasp_lead"])
        et = lead + 1.0 if episode_time is None else episode_time
        self.episode_time = _number("episode_time", et, lo=0.0, lo_open=True, hi=100.0)
        self.max_steps = max(1, math.ceil(self.episode_time / self.step_time - 1e-9))
        effort = np.asarray(robot.tree.effort, float)
        self.tau_scale = (self.residual_fraction if self.residual else 1.0) * effort
        self.obs_low = np.full(len(OBS_NAMES), -OBS_BOUND)
        self.obs_high = np.full(len(OBS_NAMES), OBS_BOUND)

    def draw(self, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """An episode's start: (q, y, s) of the robot (momentum coordinates)
        and the target (angular momentum about the origin)."""
        tgt = self.scenario.target
        com, quat, rate = tgt.state_at(self.t0)
        com = com + self.position_spread * rng.standard_normal(3)
        rate = rate * (1.0 + self.rate_spread * rng.uniform(-1.0, 1.0, 3))
        s = target_state(tgt, com, tgt.velocity, quat, rate)
        s[S_H:S_H + 3] += np.cross(s[S_C:S_C + 3], s[S_P:S_P + 3])
        lin, ang = self.robot.momentum(self.q0, self.v0)
        y = np.concatenate([lin, ang, self.v0[gk.NB:]])
        return self.q0.copy(), y, s


class Capture3DBatch:
    """N systems of a :class:`Capture3DTask` and the compiled step."""

    def __init__(self, task: Capture3DTask, n_envs: int) -> None:
        self.task = task
        r = task.robot
        nq, nv, nj = r.nq, r.nv, r.n_joints
        N = n_envs
        self.envs = gk.EnvBatch(np.zeros((N, nq)), np.zeros((N, nv)), np.zeros((N, STATE_SIZE)),
                                np.zeros((N, nv)), np.zeros((N, gk.HOLD_SIZE)),
                                np.zeros((N, gk.REPORT_SIZE)), np.zeros((N, nj)),
                                np.zeros(N, dtype=np.int64), np.full(N, gk.RUNNING, np.int64),
                                np.zeros(N, dtype=np.bool_), np.zeros(N))
        self.work = gk.make_batch_work(N, r.tree.topo.shape[0], nq, nv)
        self.one = gk.make_work(r.tree.topo.shape[0], nq, nv)

    def load(self, b: int, start) -> None:
        e = self.envs
        e.q[b], e.y[b], e.s[b] = start
        e.hold[b] = gk.HOLD.pack(0, armed=1.0)
        e.k[b] = 0
        e.outcome[b] = gk.RUNNING
        e.residual[b] = 0.0
        e.peak[b] = 0.0
        gk.observe(self.task.model, self.task.contact, (e.q[b], e.y[b], e.s[b], e.v[b]),
                   self.one, e.report[b])

    def step(self, actions: np.ndarray, running: np.ndarray) -> None:
        t = self.task
        e = self.envs
        e.residual[:] = np.clip(actions, -1.0, 1.0) * t.tau_scale
        e.active[:] = running
        gk.batch_run(t.model, t.contact, t.law, e, (t.t0, t.h, t.steps_per_action), self.work)

    def observations(self) -> np.ndarray:
        """Every system's observation (N, 31), in one pass over the batch."""
        e, t = self.envs, self.task
        rep = e.report
        left = t.scenario.t_capture - (t.t0 + t.h * e.k)
        o = np.concatenate([rep[:, gk.R_LOCAL:gk.R_LOCAL + 3], rep[:, gk.R_VLOCAL:gk.R_VLOCAL + 3],
                            e.q[:, 7:], e.v[:, 6:], e.q[:, 3:7], e.v[:, :6], left[:, None]],
                           axis=1)
        return np.clip(np.nan_to_num(o, nan=0.0), t.obs_low, t.obs_high)

    def rewards(self, actions: np.ndarray) -> np.ndarray:
        """Every system's reward of the step just taken (N,), ``actions``
        the clipped actions (N, nj)."""
        t, rep, out = self.task, self.envs.report, self.envs.outcome
        wp, wv, wu = t.weights
        d = np.sqrt(np.sum(np.square(rep[:, gk.R_LOCAL:gk.R_LOCAL + 3]), axis=1))
        r = -(wp * d + wv * rep[:, gk.R_VREL] + wu * np.sum(np.square(actions), axis=1)) \
            * t.step_time
        r = r + np.where(out == gk.HELD, t.success_bonus, 0.0) \
            - np.where((out != gk.HELD) & (out != gk.RUNNING), t.failure_penalty, 0.0)
        return np.where(np.isfinite(r), r, -t.failure_penalty)

    def infos(self, truncated: np.ndarray) -> dict:
        """Every system's info, as arrays (N, ...)."""
        e, t = self.envs, self.task
        out = e.outcome
        names = np.array(["", *OUTCOMES[1:], "diverged"], dtype=object)
        failure = names[np.where(out == gk.RUNNING, 0, out)]
        failure = np.where(truncated & (out == gk.RUNNING), "missed", failure)
        failure = np.where(out == gk.HELD, "", failure).astype(object)
        return {"is_success": out == gk.HELD, "failure": failure,
                "t": t.t0 + t.h * e.k, "peak_force": e.peak.copy(),
                "momentum": e.report[:, gk.R_MOM:gk.R_MOM + 6].copy()}

    def frame(self, b: int) -> np.ndarray:
        from spacearm.envs.render import _pixels
        from spacearm.mission.animation3d import draw_scene

        e = self.envs
        fig = draw_scene(self.task.scenario, e.q[b], e.s[b],
                         self.task.t0 + self.task.h * int(e.k[b]))
        return _pixels(fig)


class Capture3DEnv(gym.Env):
    """``spacearm/Capture3D-v0`` (see the module's docstring): a
    :class:`Capture3DBatch` of one."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, render_mode: str | None = None, **kwargs) -> None:
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode: expected None or 'rgb_array', got {render_mode!r}")
        self.render_mode = render_mode
        self.task = task = Capture3DTask(**kwargs)
        self.batch = Capture3DBatch(task, 1)
        self.action_space = spaces.Box(-1.0, 1.0, (task.n_joints,), np.float64)
        self.observation_space = spaces.Box(task.obs_low, task.obs_high, dtype=np.float64)
        self._steps = 0
        self._ready = False

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self.batch.load(0, self.task.draw(self.np_random))
        self._steps = 0
        self._ready = True
        return self.batch.observations()[0], self._info(False)

    def _info(self, truncated: bool) -> dict:
        info = self.batch.infos(np.array([truncated]))
        return {k: (v[0].item() if v.ndim == 1 and hasattr(v[0], "item") else v[0])
                for k, v in info.items()}

    def step(self, action):
        if not self._ready:
            raise RuntimeError("step: call reset() first")
        a = check_actions(action, (self.task.n_joints,))
        if not np.all(np.isfinite(a)):
            raise ValueError("action: expected finite numbers")
        self.batch.step(a[None, :], np.ones(1, dtype=bool))
        self._steps += 1
        b = self.batch
        terminated = int(b.envs.outcome[0]) != gk.RUNNING
        truncated = not terminated and self._steps >= self.task.max_steps
        if terminated or truncated:
            self._ready = False
        reward = float(b.rewards(np.clip(a, -1.0, 1.0)[None, :])[0])
        return b.observations()[0], reward, terminated, truncated, self._info(truncated)

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        return self.batch.frame(0)


class Capture3DVectorEnv(VectorEnv):
    """N environments of ``spacearm/Capture3D-v0`` in one parallel compiled
    call per step (the same keywords as :class:`Capture3DEnv`); next-step
    autoreset (Gymnasium's default).  Environment i seeded with ``seed + i``
    runs the episode of a single environment reset with that seed."""

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": ["rgb_array"]}

    def __init__(self, num_envs: int = 1, render_mode: str | None = None, **kwargs) -> None:
        self.render_mode = render_mode
        self.num_envs = N = vector_arguments(num_envs, render_mode, 100_000)
        self.task = task = Capture3DTask(**kwargs)
        self.batch = Capture3DBatch(task, N)
        declare_spaces(self, task, N)
        self._ready = False

    def _infos(self, truncated=None) -> dict:
        N = self.num_envs
        info = self.batch.infos(np.zeros(N, bool) if truncated is None else truncated)
        for k in list(info):
            info[f"_{k}"] = np.ones(N, dtype=bool)
        return info

    def _obs(self) -> np.ndarray:
        return self.batch.observations()

    def reset(self, *, seed: int | list[int] | None = None, options: dict | None = None):
        for b, s in enumerate(env_seeds(seed, self.num_envs)):
            if s is not None or not self._ready:
                self._rngs[b] = seeding.np_random(s)[0]
            self.batch.load(b, self.task.draw(self._rngs[b]))
        self._steps[:] = 0
        self._autoreset[:] = False
        self._ready = True
        return self._obs(), self._infos()

    def step(self, actions):
        if not self._ready:
            raise RuntimeError("step: call reset() first")
        N = self.num_envs
        a = check_actions(actions, (N, self.task.n_joints))
        if not np.all(np.isfinite(a)):
            raise ValueError("action: expected finite numbers")
        resetting = self._autoreset.copy()
        for b in np.flatnonzero(resetting):
            self.batch.load(b, self.task.draw(self._rngs[b]))
            self._steps[b] = 0
        running = ~resetting
        self.batch.step(a, running)
        self._steps[running] += 1
        out = self.batch.envs.outcome
        terminated = running & (out != gk.RUNNING)
        truncated = running & ~terminated & (self._steps >= self.task.max_steps)
        reward = np.where(running, self.batch.rewards(np.clip(a, -1.0, 1.0)), 0.0)
        self._autoreset = terminated | truncated
        return self._obs(), reward, terminated, truncated, self._infos(truncated)

    def render(self):
        if self.render_mode != "rgb_array" or not self._ready:
            return None
        return tuple(self.batch.frame(b) for b in range(self.num_envs))


__all__ = ["OBS_NAMES", "Capture3DBatch", "Capture3DEnv", "Capture3DTask",
           "Capture3DVectorEnv"]
