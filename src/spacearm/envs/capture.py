"""``spacearm/Capture-v0``: the capture mission's approach on the free-floating base.

The chaser of a capture scenario (``scenarios/data/capture.toml``: a
two-link arm on a free-floating base, no gravity) must bring its end
effector onto the grasp point of a tumbling debris object (``mission.Debris``)
with the grasp point's velocity, within the mission's tolerances
(``[capture] tol_pos``, ``tol_vel``).  The plant runs through the compiled
control period of :mod:`spacearm.simulation.kernel` (the same step as
``spacearm mission``'s runs).

* **Action:** normalised joint torques in [-1, 1] scaled by the actuator's
  ``tau_max``; with ``base_controller="ctc" | "smc" | "nsmctc"`` a residual
  torque (0.1 ``tau_max`` per unit) over that controller tracking the
  mission's planned approach (``CaptureScenario.plan``).
* **Observation** (13): grasp point minus end effector (2) [m], their
  velocity difference (2) [m/s], joints q (2) [rad], qd (2) [rad/s], base
  attitude th0 [rad] and rates (xd0, yd0 [m/s], thd0 [rad/s]), time to the
  planned capture t_c - t [s].
* **Reward** (shaped): ``-(w_p |d| + w_v |v| + w_u |a|^2) step_time`` with
  d, v the position and velocity differences; ``+ success_bonus`` on a
  capture; ``- failure_penalty`` on a collision or failure.
* **Ends:** terminated on a capture (``info["is_success"]``), a collision
  with the debris (its disc touching a link, the gripper deeper than
  ``tol_pos`` inside the rim), or a kernel failure (joint limit, torque limit
  under ``on_limit="fail"``, divergence); truncated at ``t_final``.

See ``docs/envs.md``.
"""

from __future__ import annotations

import dataclasses
import math

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from spacearm.controllers import CONTROLLERS, PD
from spacearm.disturbances import SineDisturbance
from spacearm.envs.tracking import (
    RESIDUAL_FRACTION,
    _joints,
    _number,
    _whole,
    draw_plant,
)
from spacearm.mission.scenario import CaptureScenario, load_capture
from spacearm.simulation import status as st
from spacearm.simulation.simulate import _reference
from spacearm.trajectories import SetPoint

OBS_NAMES = ("dx", "dy", "dvx", "dvy", "q1", "q2", "qd1", "qd2", "th0", "xd0", "yd0", "thd0",
             "t_to_capture")


def segment_distance(p, a, b) -> float:
    """Distance from point p to the segment a-b."""
    ab = b - a
    s = float(np.clip(np.dot(p - a, ab) / max(float(np.dot(ab, ab)), 1e-300), 0.0, 1.0))
    return float(np.linalg.norm(p - (a + s * ab)))


@dataclasses.dataclass(frozen=True)
class CaptureSample:
    """One episode's chaser (its links' mass scales drawn at the reset)."""

    plant: object
    mass_scale: np.ndarray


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

    def __init__(self, scenario="capture", *, base_controller: str | None = None,
                 t_final: float | None = None, periods_per_step: int = 10, tau_max=None,
                 position_weight: float = 1.0, velocity_weight: float = 0.1,
                 effort_weight: float = 0.01, success_bonus: float = 100.0,
                 failure_penalty: float = 10.0, mass_dispersion: float = 0.0,
                 spin_dispersion: float = 0.0, disturbance_amplitude: float = 0.0,
                 initial_q_dispersion: float = 0.0, render_mode: str | None = None) -> None:
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode: expected None or 'rgb_array', got {render_mode!r}")
        self.render_mode = render_mode
        if isinstance(scenario, CaptureScenario):
            sc = scenario
        elif isinstance(scenario, str) or hasattr(scenario, "__fspath__"):
            sc = load_capture(scenario)
        else:
            raise ValueError(f"scenario: expected a capture scenario's name or path, "
                             f"got {type(scenario).__name__}")
        self.scenario = sc
        self.plant = sc.plant
        n = self.plant.n_joints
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
        from spacearm.envs._batch import Batch
        self._batch = Batch(self.plant, self.controller, 1, self.ref, self.n_sub, sc.dt,
                            self.periods, np.zeros(0, np.int64), sc.sensor.delay, False)
        B = sc.bound
        low = np.full(len(OBS_NAMES), -B)
        high = np.full(len(OBS_NAMES), B)
        lo, hi = sc.limits.bounds(n)
        low[4:6], high[4:6] = lo, hi
        low[-1], high[-1] = sc.t_capture - self.max_steps * self.step_time, sc.t_capture
        self.observation_space = spaces.Box(low, high, dtype=np.float64)
        self.action_space = spaces.Box(-1.0, 1.0, (n,), np.float64)
        self._sample = None

    # -------------------------------------------------------------- episodes
    @property
    def t(self) -> float:
        return float(self._batch.S[0, self._batch._k]) * self.sample_time

    def _draw(self, rng: np.random.Generator, options: dict | None):
        sc = self.scenario
        n = self.plant.n_joints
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
        lo, hi = sc.limits.bounds(n)
        q0 = np.clip(q0, lo + 1e-6, hi - 1e-6)
        return plant, debris, dist, plant.start_state(q0, (0.0, 0.0)), scale

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        sc = self.scenario
        plant, debris, dist, x0, scale = self._draw(self.np_random, options)
        self._batch.set_env(0, plant, self.controller, dist, sc.sensor, sc.actuator, sc.limits,
                            sc.bound, x0)
        self._sample = CaptureSample(plant, scale)
        self._debris = debris
        self._steps = 0
        self._return = 0.0
        self._best = math.inf
        self._ee_path = []
        self._done = False
        obs, d, v = self._observe()
        self._best = d
        return obs, self._info(d, v, st.STATUS_OK, False, False)

    def _observe(self):
        x = np.array(self._batch.state(0))
        plant = self._sample.plant
        ee = plant.end_effector(x[:5])
        vee = plant.jacobian(x[:5]) @ x[5:]
        g, vg, _ = self._debris.grasp_point(self.t)
        dp, dv = g - ee, vg - vee
        self._ee_path.append(ee)
        obs = np.concatenate([dp, dv, x[3:5], x[8:10], x[2:3], x[5:8],
                              [self.scenario.t_capture - self.t]])
        obs = np.clip(np.nan_to_num(obs, nan=0.0), self.observation_space.low,
                      self.observation_space.high)
        return obs, float(np.linalg.norm(dp)), float(np.linalg.norm(dv))

    def collided(self) -> bool:
        """The debris' disc touches a link or the gripper is deeper than
        ``tol_pos`` inside its rim."""
        x = np.array(self._batch.state(0))
        plant = self._sample.plant
        arm = plant.arm
        th0 = x[2]
        R = np.array([[math.cos(th0), -math.sin(th0)], [math.sin(th0), math.cos(th0)]])
        sh = x[:2] + R @ np.asarray(plant.base.mount)
        a1 = th0 + x[3]
        el = sh + arm.l[0] * np.array([math.cos(a1), math.sin(a1)])
        ee = plant.end_effector(x[:5])
        c = self._debris.centre_at(self.t)
        r = self._debris.radius
        return (segment_distance(c, sh, el) < r
                or segment_distance(c, el, ee) < r - self.scenario.tol_pos)

    def _info(self, d: float, v: float, status: int, success: bool, collision: bool) -> dict:
        self._best = min(self._best, d)
        return {"t": self.t, "position_error": d, "velocity_error": v,
                "min_position_error": self._best, "episode_return": self._return,
                "steps": self._steps, "status": st.name(status), "is_success": success,
                "collision": collision, "mass_scale": self._sample.mass_scale.copy(),
                "spin": self._debris.spin}

    def step(self, action):
        if self._sample is None:
            raise RuntimeError("step: call reset() first")
        if self._done:  # past the episode the kernel would read past the reference
            raise RuntimeError("step: the episode has ended; call reset()")
        n = self.plant.n_joints
        try:
            a = np.asarray(action, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"action: expected ({n},) numbers, got {action!r}") from None
        if a.shape != (n,):
            raise ValueError(f"action: expected shape ({n},), got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError("action: expected finite numbers, got NaN or inf")
        a = np.clip(a, -1.0, 1.0)
        batch = self._batch
        batch.extra[0] = a * self.tau_scale
        if self.noisy:
            batch.Z[0] = self.np_random.standard_normal(batch.Z.shape[1:])
        batch.step()
        status = int(batch.out[0, 0])
        obs, d, v = self._observe()
        sc = self.scenario
        success = status == st.STATUS_OK and d <= sc.tol_pos and v <= sc.tol_vel
        collision = status == st.STATUS_OK and not success and self.collided()
        r = -(self.position_weight * d + self.velocity_weight * v
              + self.effort_weight * float(a @ a)) * self.step_time
        terminated = success or collision or status != st.STATUS_OK
        if success:
            r += self.success_bonus
        elif terminated:
            r -= self.failure_penalty
        self._steps += 1
        self._return += r
        truncated = not terminated and self._steps >= self.max_steps
        self._done = terminated or truncated
        return obs, r, terminated, truncated, self._info(d, v, status, success, collision)

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        from spacearm.envs.render import capture_frame
        return capture_frame(self)
