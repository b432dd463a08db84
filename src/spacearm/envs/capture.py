"""``spacearm/Capture-v0``: the capture mission's approach on a floating base.

The chaser of a capture scenario (``scenarios/data/capture.toml``: the
two-link arm on a free-floating base, no gravity; or any ``[robot]`` on a
planar or free base) must bring its gripper onto the grasp point of a
tumbling debris object (``mission.Debris``) with the grasp point's velocity,
within the mission's tolerances (``[capture] tol_pos``, ``tol_vel``).  The
plant runs through the compiled control period of
:mod:`spacearm.simulation.kernel` (the same step as ``spacearm mission``'s
runs); the gripper's kinematics are the tree algorithms of
:mod:`spacearm.models.spatial`.

* **Action:** normalised joint torques in [-1, 1] scaled by the actuator's
  ``tau_max``; with ``base_controller="ctc" | "smc" | "nsmctc"`` a residual
  torque (0.1 ``tau_max`` per unit) over that controller tracking the
  mission's planned approach (``CaptureScenario.plan``).
* **Observation** (``obs_names``): grasp point minus gripper (d) [m], their
  velocity difference (d) [m/s], with d = 2 (the x-y plane) for a chaser in
  the plane and 3 on a free base; the joints q (n) [rad], qd (n) [rad/s]; the
  base's attitude (th0, or its quaternion) and rates; the time to the
  planned capture t_c - t [s].  The paper's two-link chaser: 13 entries.
* **Reward** (shaped): ``-(w_p |d| + w_v |v| + w_u |a|^2) step_time`` with
  d, v the position and velocity differences; ``+ success_bonus`` on a
  capture; ``- failure_penalty`` on a collision or failure.
* **Ends:** terminated on a capture (``info["is_success"]``), a collision
  with the debris (its disc touching a link, the gripper deeper than
  ``tol_pos`` inside the rim), or a kernel failure (joint limit, torque limit
  under ``on_limit="fail"``, divergence); truncated at ``t_final``.

Its vector environment, :class:`spacearm.envs.vector.CaptureVectorEnv`,
advances N of them in one compiled call per step; both compute the
observation, the reward and the ends of every environment in one compiled
pass (:func:`capture_finish`), so that an environment of the vector env runs
bitwise the episode of a single one with the same seed.

See ``docs/envs.md``.
"""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from spacearm._jit import jit
from spacearm.controllers import CONTROLLERS, PD, canonical
from spacearm.disturbances import SineDisturbance
from spacearm.envs._batch import Batch, clip_row
from spacearm.envs.tracking import (
    RESIDUAL_FRACTION,
    _joints,
    _number,
    _whole,
    draw_plant,
    load_action,
)
from spacearm.layout import VEC3, Layout, X, Y
from spacearm.mission.debris import Debris
from spacearm.mission.planning import chain_to, task_dims
from spacearm.mission.scenario import CaptureScenario, load_capture
from spacearm.models import spatial as sp
from spacearm.simulation import kernel
from spacearm.simulation import status as st
from spacearm.simulation.simulate import _reference
from spacearm.trajectories import SetPoint

_NAMES = [st.name(c) for c in sorted(st.STATUSES)]   # by status code

# one environment's debris (a row per environment: the spin is drawn at reset)
DEBRIS = Layout("debris", head=(("centre", 2), ("velocity", 2), ("radius", 1), ("spin", 1),
                                ("grasp_angle", 1), ("t_capture", 1), ("plane_z", 1)))
(_, DB_CENTRE, DB_VELOCITY, DB_RADIUS, DB_SPIN, DB_GRASP, DB_TC, DB_Z) = DEBRIS.constants()
# what every environment of a task shares: tolerances, reward
CAPTURE = Layout("capture", head=(
    ("tol_pos", 1), ("tol_vel", 1), ("t_capture", 1),
    ("w_position", 1), ("w_velocity", 1), ("w_effort", 1), ("bonus", 1), ("penalty", 1),
    ("step_time", 1), ("sample_time", 1)))
(_, C_TOL_POS, C_TOL_VEL, C_TC, C_WP, C_WV, C_WU, C_BONUS, C_PENALTY,
 C_STEP_TIME, C_TS) = CAPTURE.constants()
# the episode so far, per environment
CAP_METRICS = Layout("capture_metrics", head=(
    ("position_error", 1), ("velocity_error", 1), ("min_position_error", 1), ("ret", 1),
    ("steps", 1), ("success", 1), ("collision", 1), ("ee", VEC3)))
(_, CM_D, CM_V, CM_BEST, CM_RET, CM_STEPS, CM_SUCCESS, CM_COLLISION,
 CM_EE) = CAP_METRICS.constants()
# the observation's head: the grasp point minus the gripper, then their
# velocity difference (d = 2 or 3 entries each), then the plant state entries
# ``sel`` (joints, rates, the base's attitude and rates), then the time to t_c
OBS_REL, OBS_VEL = 0, 1   # blocks of d entries
POINT_MOTION_SIZE = sp.POINT_MOTION.size(0)


class Scene(NamedTuple):
    """What every environment of a task shares in :func:`capture_finish`: the
    chaser's (nominal) tree for its kinematics and a workspace, the gripper's
    body and point in it, the bodies of the gripper's chain (joint origins:
    the links checked for a collision), the constants (:data:`CAPTURE`), the
    state entries observed and the observation's bounds."""

    topo: np.ndarray
    body: np.ndarray
    W: np.ndarray
    gripper: int
    point: np.ndarray
    chain: np.ndarray
    const: np.ndarray
    sel: np.ndarray
    low: np.ndarray
    high: np.ndarray
    dims: int


class Envs(NamedTuple):
    """Per environment: plant states (N, nq + nv), sample indices (N,),
    debris rows (N, DEBRIS), clipped actions (N, n), kernel statuses, active flags."""

    X: np.ndarray
    K: np.ndarray
    debris: np.ndarray
    clipped: np.ndarray
    status: np.ndarray
    active: np.ndarray


class Finished(NamedTuple):
    """What :func:`capture_finish` writes per environment."""

    obs: np.ndarray
    reward: np.ndarray
    done: np.ndarray
    metrics: np.ndarray


@jit(inline="always")
def _segment_distance(px, py, ax, ay, bx, by):
    """Distance from the point p to the segment a-b."""
    abx, aby = bx - ax, by - ay
    s = ((px - ax) * abx + (py - ay) * aby) / max(abx * abx + aby * aby, 1e-300)
    s = min(max(s, 0.0), 1.0)
    dx, dy = px - (ax + s * abx), py - (ay + s * aby)
    return math.sqrt(dx * dx + dy * dy)


def episode_status(names, status, collision, success):
    """The ``status`` of a capture episode: "collision" when it ended on one,
    "captured" on a capture, else the kernel's status name ("completed"
    while it runs, "diverged", "joint limit"...).  Arrays or scalars."""
    name = np.asarray(names, dtype=object)[np.asarray(status)]
    name = np.where(np.asarray(success), "captured", name)
    out = np.where(np.asarray(collision), "collision", name)
    return out.item() if out.ndim == 0 else out.astype(object)


@jit
def capture_finish(scene, envs, out, nq, first, last, reset, status_ok):
    """Per active environment b of first <= b < last, after a step of the
    kernel (or, ``reset``, every one of them at the start of an episode): the
    observation (grasp point minus gripper, their velocity difference, the
    plant state ``X[b, sel]``, the time to the capture) clipped into [low,
    high] (a non-finite entry of a diverged state to 0 first), the capture
    (within ``tol_pos`` and ``tol_vel``), the collision (the debris' disc on a
    link of the gripper's chain, or on its last link deeper than
    ``tol_pos``), the reward, ``done`` (terminated) and the episode's
    metrics.  The gripper's kinematics are the chaser's tree algorithms; the
    task space is the x-y plane (d = 2) or 3-D (d = 3, a free base)."""
    d = scene.dims
    pm = np.empty(POINT_MOTION_SIZE)
    const = scene.const
    tc = const[C_TC]
    nc = scene.chain.shape[0]
    for b in range(first, last):
        if not reset and envs.active[b] == 0:
            out.reward[b] = 0.0
            continue
        x = envs.X[b]
        db = envs.debris[b]
        t = envs.K[b] * const[C_TS]
        s = t - db[DB_TC]
        phi = db[DB_GRASP] + db[DB_SPIN] * s
        r = db[DB_RADIUS]
        u0, u1 = math.cos(phi), math.sin(phi)
        cx = db[DB_CENTRE + X] + db[DB_VELOCITY + X] * s
        cy = db[DB_CENTRE + Y] + db[DB_VELOCITY + Y] * s
        w = db[DB_SPIN]
        grasp = (cx + r * u0, cy + r * u1, db[DB_Z])
        grasp_v = (db[DB_VELOCITY + X] - w * r * u1, db[DB_VELOCITY + Y] + w * r * u0, 0.0)
        sp.point_motion(scene.topo, scene.body, x[0:nq], x[nq:], scene.W, scene.gripper,
                        scene.point, pm)
        o = out.obs[b]
        d2 = 0.0
        v2 = 0.0
        for a in range(d):
            dp = grasp[a] - pm[sp.PM_POS + a]
            dv = grasp_v[a] - pm[sp.PM_VEL + a]
            o[OBS_REL * d + a] = dp
            o[OBS_VEL * d + a] = dv
            d2 += dp * dp
            v2 += dv * dv
        dist = math.sqrt(d2)
        vel = math.sqrt(v2)
        for j in range(scene.sel.shape[0]):
            o[2 * d + j] = x[scene.sel[j]]
        o[2 * d + scene.sel.shape[0]] = tc - t
        clip_row(o, scene.low, scene.high)
        m = out.metrics[b]
        for a in range(VEC3):
            m[CM_EE + a] = pm[sp.PM_POS + a]
        m[CM_D] = dist
        m[CM_V] = vel
        if reset:
            m[CM_BEST] = dist
            m[CM_RET] = 0.0
            m[CM_STEPS] = 0.0
            m[CM_SUCCESS] = 0.0
            m[CM_COLLISION] = 0.0
            out.done[b] = False
            continue
        m[CM_BEST] = min(m[CM_BEST], dist)
        ok = envs.status[b] == status_ok
        success = ok and dist <= const[C_TOL_POS] and vel <= const[C_TOL_VEL]
        collision = False
        if ok and not success:   # the chain's links in the debris' plane (x-y)
            W = scene.W
            for k in range(nc):
                a = scene.chain[k]
                ax, ay = W[a, sp.W_OP + X], W[a, sp.W_OP + Y]
                if k + 1 < nc:
                    bb = scene.chain[k + 1]
                    bx, by = W[bb, sp.W_OP + X], W[bb, sp.W_OP + Y]
                    if _segment_distance(cx, cy, ax, ay, bx, by) < r:
                        collision = True
                else:   # the last link, to the gripper: it may touch the rim
                    if _segment_distance(cx, cy, ax, ay, pm[sp.PM_POS + X],
                                         pm[sp.PM_POS + Y]) < r - const[C_TOL_POS]:
                        collision = True
        a2 = 0.0
        for i in range(envs.clipped.shape[1]):
            a2 += envs.clipped[b, i] * envs.clipped[b, i]
        rew = -(const[C_WP] * dist + const[C_WV] * vel + const[C_WU] * a2) * const[C_STEP_TIME]
        terminated = success or collision or not ok
        if success:
            rew += const[C_BONUS]
        elif terminated:
            rew -= const[C_PENALTY]
        out.reward[b] = rew
        out.done[b] = terminated
        m[CM_STEPS] += 1.0
        m[CM_RET] += rew
        m[CM_SUCCESS] = 1.0 if success else 0.0
        m[CM_COLLISION] = 1.0 if collision else 0.0


@dataclasses.dataclass(frozen=True)
class CaptureSample:
    """One episode's draw at a reset: the chaser (its links' mass scales),
    the debris (its spin), the disturbance and the start state."""

    plant: object
    debris: Debris
    disturbance: SineDisturbance
    x0: np.ndarray
    mass_scale: np.ndarray


class CaptureTask:
    """What every Capture-v0 environment of one configuration shares (the
    keyword arguments of :class:`CaptureEnv`, but ``render_mode``)."""

    def __init__(self, scenario="capture", *, base_controller: str | None = None,
                 t_final: float | None = None, periods_per_step: int = 10, tau_max=None,
                 position_weight: float = 1.0, velocity_weight: float = 0.1,
                 effort_weight: float = 0.01, success_bonus: float = 100.0,
                 failure_penalty: float = 10.0, mass_dispersion: float = 0.0,
                 spin_dispersion: float = 0.0, disturbance_amplitude: float = 0.0,
                 initial_q_dispersion: float = 0.0) -> None:
        if isinstance(scenario, CaptureScenario):
            sc = scenario
        elif isinstance(scenario, str) or hasattr(scenario, "__fspath__"):
            sc = load_capture(scenario)
        else:
            raise ValueError(f"scenario: expected a capture scenario's name or path, "
                             f"got {type(scenario).__name__}")
        self.scenario = sc
        self.plant = sc.plant
        if not self.plant.base_type.floating:
            raise ValueError(f"scenario: expected a chaser on a floating base, "
                             f"got {self.plant!r}")
        self.n_joints = n = self.plant.n_joints
        base_controller = canonical(base_controller)   # "CTC" as the summaries print it
        if base_controller is not None and (not isinstance(base_controller, str)
                                            or base_controller not in CONTROLLERS):
            raise ValueError(f"base_controller: expected None or one of "
                             f"{', '.join(CONTROLLERS)}, got {base_controller!r}")
        self.base_controller = base_controller
        if base_controller is None:
            self.controller = PD(model=sc.model, kp=0.0, kd=0.0, sample_time=sc.sample_time)
            reference = SetPoint(q=tuple(sc.q0))
        else:
            self.controller = sc.controller(base_controller)
            reference = sc.plan().reference
        self.periods = _whole("periods_per_step", periods_per_step)
        self.sample_time = Ts = sc.sample_time
        self.n_sub = round(Ts / sc.dt)
        self.t_final = sc.t_capture + 1.0 if t_final is None else _number(
            "t_final", t_final, lo_open=True, hi=3600.0)
        self.max_steps = int(math.floor(self.t_final / Ts + 1e-9)) // self.periods
        if self.max_steps < 1:
            raise ValueError(f"t_final: expected at least one step of {self.periods * Ts:g} s, "
                             f"got {self.t_final:g}")
        self.step_time = self.periods * Ts
        t = 0.0 + Ts * np.arange(self.max_steps * self.periods + 1)
        qr, qdr, qddr = _reference(reference, t, n)
        self.ref = np.ascontiguousarray(np.hstack([qr, qdr, qddr]))
        act_max = np.array([sc.actuator.limit(j, n) for j in range(n)])
        if tau_max is None:
            if not np.all(np.isfinite(act_max)):
                raise ValueError("tau_max: the scenario's actuator has no torque limit "
                                 "([actuator] tau_max); pass tau_max [N m]")
            scale = act_max * (RESIDUAL_FRACTION if base_controller is not None else 1.0)
        else:
            scale = _joints("tau_max", tau_max, n)
        self.tau_scale = scale
        self.position_weight = _number("position_weight", position_weight)
        self.velocity_weight = _number("velocity_weight", velocity_weight)
        self.effort_weight = _number("effort_weight", effort_weight)
        self.success_bonus = _number("success_bonus", success_bonus)
        self.failure_penalty = _number("failure_penalty", failure_penalty)
        self.mass_dispersion = _number("mass_dispersion", mass_dispersion, hi=0.9)
        self.spin_dispersion = _number("spin_dispersion", spin_dispersion, hi=1.0)
        self.disturbance_amplitude = _number("disturbance_amplitude", disturbance_amplitude,
                                             hi=1e3)
        self.initial_q_dispersion = _number("initial_q_dispersion", initial_q_dispersion,
                                            hi=math.pi)
        self.noisy = bool(np.any(np.asarray(sc.sensor.noise_q) > 0)
                          or np.any(np.asarray(sc.sensor.noise_qd) > 0))
        self.const = CAPTURE.pack(
            0, tol_pos=sc.tol_pos, tol_vel=sc.tol_vel, t_capture=sc.t_capture,
            w_position=self.position_weight, w_velocity=self.velocity_weight,
            w_effort=self.effort_weight, bonus=self.success_bonus,
            penalty=self.failure_penalty, step_time=self.step_time, sample_time=Ts)
        # the observation: the gripper relative to the grasp point in the task
        # space, then the joints, their rates, the base's attitude and rates
        plant = self.plant
        self.dims = d = task_dims(plant)
        base = plant.base_type
        jq, jv = plant.joint_index
        attitude = [i for i, name in enumerate(base.coordinates) if i >= base.n_position]
        self.sel = np.array([*range(jq, jq + n), *range(jv, jv + n), *attitude,
                             *range(plant.nq, plant.nq + base.nv)], dtype=np.int64)
        axes = "xyz"[:d]
        self.obs_names = (*(f"d{a}" for a in axes), *(f"dv{a}" for a in axes),
                          *(f"q{i + 1}" for i in range(n)), *(f"qd{i + 1}" for i in range(n)),
                          *(base.coordinates[i] for i in attitude), *base.rates,
                          "t_to_capture")
        B = sc.bound
        size = len(self.obs_names)
        low = np.full(size, -B)
        high = np.full(size, B)
        self.q_lower, self.q_upper = lo, hi = sc.limits.bounds(n)
        low[2 * d:2 * d + n], high[2 * d:2 * d + n] = lo, hi
        low[-1], high[-1] = sc.t_capture - self.max_steps * self.step_time, sc.t_capture
        self.obs_low, self.obs_high = low, high
        # the gripper's kinematics on the nominal tree (the masses do not enter)
        model = sc.model
        gi, pose = model._link(sc.gripper)
        self.scene = Scene(
            topo=np.ascontiguousarray(model.tree.topo), body=np.ascontiguousarray(model.tree.body),
            W=sp.make_workspace(model.tree.topo.shape[0]), gripper=int(gi),
            point=np.ascontiguousarray(pose[:3, 3]),
            chain=np.array([model._link(link)[0] for link in chain_to(model, sc.gripper)],
                           dtype=np.int64),
            const=self.const, sel=self.sel, low=low, high=high, dims=int(d))

    def batch(self, n_envs: int, parallel: bool) -> CaptureBatch:
        return CaptureBatch(self, n_envs, parallel)

    def sample(self, rng: np.random.Generator, options: dict | None = None) -> CaptureSample:
        """An episode's chaser, debris, disturbance and start, drawn from
        ``rng`` in a fixed order (mass, spin, disturbance, joints), each only
        when its dispersion is > 0; ``options`` may set ``mass_scale``, ``q0``."""
        sc = self.scenario
        n = self.n_joints
        options, scale, plant = draw_plant(rng, self.plant, options, ("mass_scale", "q0"),
                                           self.mass_dispersion)
        debris = sc.debris
        if self.spin_dispersion > 0:
            s = rng.uniform(1.0 - self.spin_dispersion, 1.0 + self.spin_dispersion)
            debris = dataclasses.replace(debris, spin=debris.spin * s)
        if self.disturbance_amplitude > 0:
            amp = rng.uniform(0.0, self.disturbance_amplitude, n)
            phase = rng.uniform(-math.pi, math.pi, n)
            dist = SineDisturbance(amplitude=tuple(amp), omega=1.0, phase=tuple(phase),
                                   bias=0.0)
        else:
            dist = SineDisturbance.none()
        q0 = np.array(sc.q0, float)
        if self.initial_q_dispersion > 0:
            q0 += rng.uniform(-1.0, 1.0, n) * self.initial_q_dispersion
        if "q0" in options:
            q0 = _joints("options['q0']", options["q0"], n, positive=False)
        q0 = np.clip(q0, self.q_lower + 1e-6, self.q_upper - 1e-6)
        return CaptureSample(plant, debris, dist, plant.start_state(q0), scale)


class CaptureBatch:
    """N capture environments: the step kernel's :class:`Batch` plus each
    one's debris, observation and episode metrics (:func:`capture_finish`)."""

    def __init__(self, task: CaptureTask, n_envs: int, parallel: bool) -> None:
        sc = task.scenario
        self.task = task
        self.batch = Batch(task.plant, task.controller, n_envs, task.ref, task.n_sub, sc.dt,
                           task.periods, np.zeros(0, np.int64), sc.sensor.delay, parallel)
        self.debris = np.zeros((n_envs, DEBRIS.size(0)))
        self.obs = np.zeros((n_envs, len(task.obs_names)))
        self.reward = np.zeros(n_envs)
        self.done = np.zeros(n_envs, dtype=bool)
        self.metrics = np.zeros((n_envs, CAP_METRICS.size(0)))
        self.samples: list[CaptureSample | None] = [None] * n_envs

    def load(self, b: int, sample: CaptureSample) -> None:
        """Environment b at the start of an episode, observed."""
        sc = self.task.scenario
        self.batch.set_env(b, sample.plant, self.task.controller, sample.disturbance, sc.sensor,
                           sc.actuator, sc.limits, sc.bound, sample.x0)
        d = sample.debris
        self.debris[b] = DEBRIS.pack(0, centre=d.centre, velocity=d.velocity, radius=d.radius,
                                     spin=d.spin, grasp_angle=d.grasp_angle,
                                     t_capture=d.t_capture, plane_z=d.plane_z)
        self.samples[b] = sample
        self._finish(b, b + 1, True)

    def _finish(self, first: int, last: int, reset: bool) -> None:
        b, task = self.batch, self.task
        envs = Envs(X=b.S[:, b._x], K=b.S[:, b._k], debris=self.debris, clipped=b.clipped,
                    status=b.out[:, kernel.EO_STATUS], active=b.active)
        capture_finish(task.scene, envs, Finished(self.obs, self.reward, self.done, self.metrics),
                       task.plant.nq, first, last, reset, st.STATUS_OK)

    def step(self) -> None:
        """Advance the active environments (``batch.active``) one step and
        finish them: ``obs``, ``reward``, ``done`` (terminated), ``metrics``."""
        self.batch.step()
        self._finish(0, self.obs.shape[0], False)

    def t(self, b) -> np.ndarray:
        return self.batch.S[b, self.batch._k] * self.task.sample_time

    def ee(self, b: int) -> np.ndarray:
        """The gripper of environment b at its last observation (3,) [m]."""
        return self.metrics[b, CM_EE:CM_EE + VEC3].copy()

    def episode(self, b) -> dict:
        """The metrics of environment(s) b so far."""
        m = self.metrics[b]
        return {"t": self.t(b), "position_error": m[..., CM_D].copy(),
                "velocity_error": m[..., CM_V].copy(),
                "min_position_error": m[..., CM_BEST].copy(),
                "episode_return": m[..., CM_RET].copy(),
                "steps": m[..., CM_STEPS].astype(np.int64),
                "is_success": m[..., CM_SUCCESS] > 0.5,
                "collision": m[..., CM_COLLISION] > 0.5}


class CaptureEnv(gym.Env):
    """The approach to a tumbling debris object, to a grasp within tolerance.

    Parameters
    ----------
    scenario : str, Path or CaptureScenario
        A capture scenario (default ``"capture"``).
    base_controller : None or a registered controller's name
        None: the action is the joint torque; a name: a residual over that
        controller tracking the planned approach.
    t_final : float, optional
        Episode length [s] (truncation); default t_c + 1 s.
    periods_per_step : int
        Control periods per step (default 10: 10 ms at the packaged 1 ms).
    tau_max : float or one per joint, optional
        The torque of a unit action [N m]; default the actuator's limit
        (x 0.1 with a base controller).
    position_weight, velocity_weight, effort_weight : float
        Reward weights (1 [1/(m s)], 0.1 [1/m], 0.01 [1/s]).
    success_bonus, failure_penalty : float
        Added on a capture (100), subtracted on a collision or failure (10).
    mass_dispersion : float
        The chaser's link masses scaled by U(1 - d, 1 + d) at each reset.
    spin_dispersion : float
        The debris' spin scaled by U(1 - d, 1 + d).
    disturbance_amplitude : float
        A joint disturbance of amplitude U(0, d) [N m], 1 rad/s, random phase.
    initial_q_dispersion : float
        The start joints plus U(-d, d) [rad].
    render_mode : None or "rgb_array"
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, scenario="capture", *, render_mode: str | None = None,
                 **kwargs) -> None:
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode: expected None or 'rgb_array', got {render_mode!r}")
        self.render_mode = render_mode
        self.task = task = CaptureTask(scenario, **kwargs)
        self.scenario = task.scenario
        self.plant = task.plant
        self.observation_space = spaces.Box(task.obs_low, task.obs_high, dtype=np.float64)
        self.action_space = spaces.Box(-1.0, 1.0, (task.n_joints,), np.float64)
        self._cb = task.batch(1, parallel=False)
        self._batch = self._cb.batch
        self._sample: CaptureSample | None = None

    @property
    def t(self) -> float:
        return float(self._cb.t(0))

    @property
    def _debris(self) -> Debris:
        return self._sample.debris

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self._sample = self.task.sample(self.np_random, options)
        self._cb.load(0, self._sample)
        self._status = st.STATUS_OK
        self._done = False
        self._ee_path = [self._cb.ee(0)]
        return self._cb.obs[0].copy(), self._info()

    def collided(self) -> bool:
        """The debris' disc touches a link or the gripper is deeper than
        ``tol_pos`` inside its rim (at the last step)."""
        return bool(self._cb.metrics[0, CM_COLLISION] > 0.5)

    def _info(self) -> dict:
        info = {k: v.item() for k, v in self._cb.episode(0).items()}
        info["status"] = episode_status(_NAMES, self._status, info["collision"],
                                        info["is_success"])
        info["mass_scale"] = self._sample.mass_scale.copy()
        info["spin"] = self._sample.debris.spin
        return info

    def step(self, action):
        task, cb = self.task, self._cb
        load_action(self, cb.batch, task, action)
        cb.step()
        self._status = int(cb.batch.out[0, kernel.EO_STATUS])
        terminated = bool(cb.done[0])
        truncated = not terminated and int(cb.metrics[0, CM_STEPS]) >= task.max_steps
        self._done = terminated or truncated
        self._ee_path.append(cb.ee(0))
        return (cb.obs[0].copy(), float(cb.reward[0]), terminated, truncated, self._info())

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        from spacearm.envs.render import capture_frame
        return capture_frame(self.scenario, self._sample.plant, self._sample.debris,
                             np.array(self._batch.state(0)), self.t, self._ee_path)
