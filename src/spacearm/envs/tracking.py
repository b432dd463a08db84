"""``spacearm/Tracking-v0``: joint-space tracking on any scenario or robot.

The closed loop is the simulator's (the compiled control period of
:mod:`spacearm.simulation.kernel`); the agent's action is a joint torque
added to a base controller's output before the actuator (loss of
effectiveness, saturation or failure at the limit).  Without a base
controller (``base_controller=None``) the base is a PD law with zero gains,
whose output is zero: the action is the whole torque.

See ``docs/envs.md`` for the observation, the action and the reward.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np

from spacearm.controllers import CONTROLLERS, PD, Controller, canonical
from spacearm.disturbances import SineDisturbance
from spacearm.envs._batch import WEIGHTS, Batch, clip_observation
from spacearm.models import Robot
from spacearm.scenarios import Scenario, load_scenario, make_controller
from spacearm.simulation import Actuator, JointLimits, Sensor, kernel
from spacearm.simulation import status as st
from spacearm.simulation.simulate import _reference
from spacearm.trajectories import Sine, Trajectory
from spacearm.validation import SpacearmError

# the torque of a unit action on a joint whose actuator has no limit [N m]:
# above the peak torque the paper's arm needs on its sine reference (CTC,
# measured: 31 N m on joint 1 for `paper`, 38 N m for `paper-uncertain`)
DEFAULT_TAU_MAX = 50.0
# a residual's unit action, as a fraction of the joint's torque scale
RESIDUAL_FRACTION = 0.1
# the names in a plant's state_names that make up the base's attitude and rates
BASE_ATTITUDE = ("th0", "qx0", "qy0", "qz0", "qw0")
BASE_RATES = ("xd0", "yd0", "thd0", "vx0", "vy0", "vz0", "wx0", "wy0", "wz0")
QUATERNION = ("qx0", "qy0", "qz0", "qw0")


def _number(name: str, value, *, lo: float = 0.0, lo_open: bool = False,
            hi: float = math.inf) -> float:
    ok = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)
    v = float(value) if ok else math.nan
    if not ok or not math.isfinite(v) or v < lo or (lo_open and v == lo) or v > hi:
        rng = f"{'(' if lo_open else '['}{lo:g}, {hi:g}]"
        raise ValueError(f"{name}: expected a finite number in {rng}, got {value!r}")
    return v


def _whole(name: str, value, lo: int = 1, hi: int = 10**9) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) \
            or not lo <= value <= hi:
        raise ValueError(f"{name}: expected a whole number in [{lo}, {hi}], got {value!r}")
    return int(value)


def _joints(name: str, value, n: int, *, positive: bool = True) -> np.ndarray:
    a = np.asarray(value, dtype=float) if not isinstance(value, str) else np.array([np.nan])
    if a.ndim == 0:
        a = np.full(n, float(a))
    if a.shape != (n,) or not np.all(np.isfinite(a)) or (positive and np.any(a <= 0)):
        raise ValueError(f"{name}: expected one {'positive ' if positive else ''}finite number "
                         f"or {n} (one per joint), got {value!r}")
    return a


def dispersed_plant(plant, scale: np.ndarray):
    """``plant`` with the body of joint j ``scale[j]`` times as heavy (its
    inertia about the centre of mass too), the base unchanged: what a
    scenario's ``[plant] mass_scale`` does."""
    return plant.scaled(scale)


def draw_plant(rng: np.random.Generator, plant, options: dict | None, allowed: tuple,
               dispersion: float) -> tuple[dict, np.ndarray, object]:
    """(options, mass scale, plant) of a reset: ``options`` checked against
    ``allowed``, the scale drawn first from ``rng`` (when ``dispersion`` > 0)
    or set by ``options['mass_scale']``."""
    n = plant.n_joints
    options = dict(options or {})
    unknown = set(options) - set(allowed)
    if unknown:
        raise ValueError(f"options: unknown keys {', '.join(sorted(unknown))} "
                         f"(expected {', '.join(allowed)})")
    d = dispersion
    scale = rng.uniform(1.0 - d, 1.0 + d, n) if d > 0 else np.ones(n)
    if "mass_scale" in options:
        scale = _joints("options['mass_scale']", options["mass_scale"], n)
    return options, scale, plant if np.all(scale == 1.0) else dispersed_plant(plant, scale)


def dispersed_disturbance(dist: SineDisturbance, n: int, scale: np.ndarray,
                          phase: np.ndarray) -> SineDisturbance:
    """The disturbance with amplitudes and biases scaled per joint and its
    phases shifted."""
    v = dist.vector(n)
    from spacearm.disturbances import DISTURBANCE
    amp, omega, ph, bias = (DISTURBANCE.get(v, f, n) for f in ("amplitude", "omega", "phase",
                                                               "bias"))
    return SineDisturbance(amplitude=tuple(amp * scale), omega=tuple(omega),
                           phase=tuple(ph + phase), bias=tuple(bias * scale))


def check_actions(actions, shape: tuple[int, ...]) -> np.ndarray:
    """The actions as a float array of ``shape`` (their finiteness is checked
    by ``Batch.set_actions``); a clear error before any compiled code runs."""
    try:
        a = np.asarray(actions, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"action: expected {shape} numbers, got {actions!r}") from None
    if a.shape != shape:
        raise ValueError(f"action: expected shape {shape}, got {a.shape}")
    return a


def load_action(env, batch, task, action) -> None:
    """The start of a single environment's ``step``: refuse a step outside an
    episode, check the action and put it (and the step's noise draws, from
    the env's generator) into row 0 of its ``Batch``."""
    if env._sample is None:
        raise RuntimeError("step: call reset() first")
    if env._done:  # past the episode the kernel would read past the reference
        raise RuntimeError("step: the episode has ended; call reset()")
    a = check_actions(action, (task.n_joints,))
    batch.set_actions(a[None], task.tau_scale)
    if task.noisy:
        batch.Z[0] = env.np_random.standard_normal(batch.Z.shape[1:])


@dataclasses.dataclass
class Sample:
    """One environment's draw at a reset."""

    plant: object
    disturbance: SineDisturbance
    x0: np.ndarray
    mass_scale: np.ndarray
    disturbance_scale: np.ndarray


class TrackingTask:
    """What every Tracking-v0 environment of one configuration shares: the
    plant, the base controller, the hardware, the reference at every sample,
    the spaces and the reward.  ``TrackingEnv`` and ``TrackingVectorEnv``
    take the same keyword arguments (see :class:`TrackingEnv`)."""

    def __init__(self, scenario=None, *, robot=None, reference: Trajectory | None = None,
                 trajectory: str | None = None, base_controller: str | None = None,
                 t_final: float | None = None, sample_time: float | None = None,
                 dt: float | None = None, periods_per_step: int = 1, tau_max=None,
                 error_weight: float = 100.0, rate_weight: float = 1.0,
                 effort_weight: float = 0.01, failure_penalty: float = 10.0,
                 mass_dispersion: float = 0.0, disturbance_dispersion: float = 0.0,
                 initial_q_dispersion: float = 0.0, initial_qd_dispersion: float = 0.0) -> None:
        if scenario is not None and robot is not None:
            raise ValueError("robot: give a scenario or a robot, not both")
        if robot is not None:
            self._from_robot(robot, reference, sample_time, dt, t_final)
        else:
            if trajectory is not None and reference is not None:
                raise ValueError("reference: give a reference or a trajectory name, not both")
            self._from_scenario("paper-uncertain" if scenario is None else scenario,
                                reference, trajectory, sample_time, dt, t_final)
        n = self.plant.n_joints
        self.n_joints = n
        base_controller = canonical(base_controller)   # "CTC" as the summaries print it
        if base_controller is not None and (not isinstance(base_controller, str)
                                            or base_controller not in CONTROLLERS):
            raise ValueError(f"base_controller: expected None or one of "
                             f"{', '.join(CONTROLLERS)}, got {base_controller!r}")
        self.base_controller = base_controller
        if base_controller is None:  # its output is zero: the action is the torque
            self.controller: Controller = PD(model=self.model, kp=0.0, kd=0.0,
                                             sample_time=self.sample_time)
        elif self.scenario is not None:
            sc = self.scenario
            self.controller = make_controller(sc.doc, sc.source, base_controller, sc.model,
                                              self.sample_time)
        else:
            self.controller = CONTROLLERS[base_controller](model=self.model,
                                                           sample_time=self.sample_time)
        self.periods = _whole("periods_per_step", periods_per_step)
        Ts = self.sample_time
        n_sub = round(Ts / self.dt)
        if n_sub < 1 or abs(n_sub * self.dt - Ts) > 1e-9 * Ts:
            raise ValueError(f"dt: expected the sample time {Ts:g} s to be a whole multiple "
                             f"of dt, got {self.dt:g}")
        self.n_sub = n_sub
        n_samples = int(math.floor(self.t_final / Ts + 1e-9))
        self.max_steps = n_samples // self.periods
        if self.max_steps < 1:
            raise ValueError(f"t_final: expected at least one step of periods_per_step x "
                             f"sample_time = {self.periods * Ts:g} s, got {self.t_final:g}")
        self.step_time = self.periods * Ts
        t = 0.0 + Ts * np.arange(self.max_steps * self.periods + 1)
        qr, qdr, qddr = _reference(self.reference, t, n)
        self.ref = np.ascontiguousarray(np.hstack([qr, qdr, qddr]))
        if not np.all(np.isfinite(self.ref)):
            raise ValueError("reference: not finite over the episode")
        self.q_lower, self.q_upper = lo, hi = self.limits.bounds(n)
        if np.any(qr[0] < lo) or np.any(qr[0] > hi):
            raise ValueError("reference: starts outside the joints' safe region "
                             "(the episodes start on it)")

        # the torque of a unit action
        act_max = np.array([self.actuator.limit(j, n) for j in range(n)])
        if tau_max is None:
            scale = np.where(np.isfinite(act_max), act_max, DEFAULT_TAU_MAX)
            if base_controller is not None:
                scale = RESIDUAL_FRACTION * scale
        else:
            scale = _joints("tau_max", tau_max, n)
        self.tau_scale = scale
        self.error_weight = _number("error_weight", error_weight)
        self.rate_weight = _number("rate_weight", rate_weight)
        self.effort_weight = _number("effort_weight", effort_weight)
        self.failure_penalty = _number("failure_penalty", failure_penalty)
        self.weights = WEIGHTS.pack(0, error=self.error_weight, rate=self.rate_weight,
                                    effort=self.effort_weight, failure=self.failure_penalty)
        self.mass_dispersion = _number("mass_dispersion", mass_dispersion, hi=0.9)
        self.disturbance_dispersion = _number("disturbance_dispersion", disturbance_dispersion,
                                              hi=1.0)
        self.initial_q_dispersion = _number("initial_q_dispersion", initial_q_dispersion,
                                            hi=math.pi)
        self.initial_qd_dispersion = _number("initial_qd_dispersion", initial_qd_dispersion,
                                             hi=100.0)
        self.noisy = bool(np.any(np.asarray(self.sensor.noise_q) > 0)
                          or np.any(np.asarray(self.sensor.noise_qd) > 0))
        self._observation_layout()

    # ------------------------------------------------------------------ set-up
    def _from_scenario(self, scenario, reference, trajectory, sample_time, dt, t_final):
        if isinstance(scenario, Scenario):
            sc = scenario
        elif isinstance(scenario, (str, Path)):
            from spacearm.scenarios import load_document
            from spacearm.scenarios.schema import require_scenario_table

            path, raw = load_document(scenario)
            kind = require_scenario_table(raw, str(path)).get("kind", "tracking")
            if kind == "capture":
                raise ValueError(
                    f"scenario: {str(scenario)!r} is a capture scenario; Tracking-v0 takes "
                    f"a tracking scenario: use gymnasium.make(\"spacearm/Capture-v0\", "
                    f"scenario={str(scenario)!r})")
            sc = load_scenario(scenario)
        else:
            raise ValueError(f"scenario: expected a packaged name, a .toml path or a Scenario, "
                             f"got {type(scenario).__name__}")
        self.scenario = sc
        self.plant, self.model = sc.plant, sc.model
        if reference is not None and not isinstance(reference, Trajectory):
            raise ValueError(f"reference: expected a Trajectory, got {type(reference).__name__}")
        self.reference = reference if reference is not None else sc.reference(trajectory)
        self.sample_time = sc.sample_time if sample_time is None else _number(
            "sample_time", sample_time, lo_open=True, hi=1.0)
        self.dt = (sc.dt if sample_time is None else self.sample_time) if dt is None else \
            _number("dt", dt, lo_open=True, hi=1.0)
        self.t_final = sc.t_final if t_final is None else _number("t_final", t_final,
                                                                  lo_open=True, hi=3600.0)
        self.disturbance, self.sensor = sc.disturbance, sc.sensor
        self.actuator, self.limits, self.bound = sc.actuator, sc.limits, sc.bound
        if sc.initial_q is not None or sc.start == "rest":   # else: on the reference
            x0 = sc.initial_state(self.reference)
            self.q0, self.qd0 = (np.asarray(v, float) for v in self.plant.joint_state(x0))
        else:
            self.q0 = self.qd0 = None

    def _from_robot(self, robot, reference, sample_time, dt, t_final):
        if isinstance(robot, str):
            robot = Robot.packaged(robot)
        if not isinstance(robot, Robot):
            raise ValueError(f"robot: expected a Robot or a packaged robot's name, "
                             f"got {type(robot).__name__}")
        self.scenario = None
        self.plant = robot
        self.model = robot
        n = robot.n_joints
        lower, upper = robot.joint_limits
        if reference is None:  # a sine about the middle of each joint's range
            mid = np.where(np.isfinite(lower) & np.isfinite(upper), 0.5 * (lower + upper), 0.0)
            reference = Sine(offset=tuple(mid), amplitude=0.3, period=10.0, phase=0.0)
        if not isinstance(reference, Trajectory):
            raise ValueError(f"reference: expected a Trajectory, got {type(reference).__name__}")
        self.reference = reference
        self.sample_time = 1e-3 if sample_time is None else _number(
            "sample_time", sample_time, lo_open=True, hi=1.0)
        self.dt = self.sample_time if dt is None else _number("dt", dt, lo_open=True, hi=1.0)
        self.t_final = 10.0 if t_final is None else _number("t_final", t_final, lo_open=True,
                                                            hi=3600.0)
        self.disturbance = SineDisturbance.none()
        self.sensor = Sensor()
        effort = np.asarray(robot.effort, float)
        self.actuator = Actuator(tau_max=tuple(np.where(effort > 0, effort, math.inf)))
        self.limits = JointLimits(lower=tuple(lower), upper=tuple(upper)) if n else JointLimits()
        self.bound = 1e6
        self.q0 = self.qd0 = None

    def _observation_layout(self) -> None:
        n = self.n_joints
        names = self.plant.state_names
        jq, jv = self.plant.joint_index
        base = [i for i, s in enumerate(names) if s in BASE_ATTITUDE]
        rates = [i for i, s in enumerate(names) if s in BASE_RATES]
        self.sel = np.array([*range(jq, jq + n), *range(jv, jv + n), *base, *rates],
                            dtype=np.int64)
        self.obs_names = (*(f"e{i + 1}" for i in range(n)), *(f"ed{i + 1}" for i in range(n)),
                          *(f"q_d{i + 1}" for i in range(n)), *(f"qd_d{i + 1}" for i in range(n)),
                          *(names[i] for i in self.sel))
        B = self.bound
        lo_q, hi_q = self.limits.bounds(n)
        lo_q = np.where(np.isfinite(lo_q), lo_q, -B)
        hi_q = np.where(np.isfinite(hi_q), hi_q, B)
        r = self.ref
        qd_lo, qd_hi = r[:, :n].min(0), r[:, :n].max(0)
        v_lo, v_hi = r[:, n:2 * n].min(0), r[:, n:2 * n].max(0)
        low = np.concatenate([lo_q - qd_hi, np.full(n, -B) - v_hi, qd_lo, v_lo, lo_q,
                              np.full(n, -B)])
        high = np.concatenate([hi_q - qd_lo, np.full(n, B) - v_lo, qd_hi, v_hi, hi_q,
                               np.full(n, B)])
        extra = [names[i] for i in self.sel[2 * n:]]
        low = np.concatenate([low, [-1.0 if s in QUATERNION else -B for s in extra]])
        high = np.concatenate([high, [1.0 if s in QUATERNION else B for s in extra]])
        self.obs_low, self.obs_high = low, high

    # ---------------------------------------------------------------- episodes
    def batch(self, n_envs: int, parallel: bool) -> Batch:
        return Batch(self.plant, self.controller, n_envs, self.ref, self.n_sub, self.dt,
                     self.periods, self.sel, self.sensor.delay, parallel)

    def sample(self, rng: np.random.Generator, options: dict | None = None) -> Sample:
        """An environment's parameters and start state, drawn from ``rng`` in a
        fixed order (mass, disturbance, joints), each only when its dispersion
        is > 0; ``options`` may set ``mass_scale``, ``q0``, ``qd0``."""
        n = self.n_joints
        options, scale, plant = draw_plant(rng, self.plant, options, ("mass_scale", "q0", "qd0"),
                                           self.mass_dispersion)
        d = self.disturbance_dispersion
        if d > 0:
            dscale = rng.uniform(1.0 - d, 1.0 + d, n)
            dphase = rng.uniform(-math.pi, math.pi, n) * d
            dist = dispersed_disturbance(self.disturbance, n, dscale, dphase)
        else:
            dscale, dist = np.ones(n), self.disturbance
        q0 = self.ref[0, :n].copy() if self.q0 is None else self.q0.copy()
        qd0 = self.ref[0, n:2 * n].copy() if self.qd0 is None else self.qd0.copy()
        if self.initial_q_dispersion > 0:
            q0 += rng.uniform(-1.0, 1.0, n) * self.initial_q_dispersion
        if self.initial_qd_dispersion > 0:
            qd0 += rng.uniform(-1.0, 1.0, n) * self.initial_qd_dispersion
        if "q0" in options:
            q0 = _joints("options['q0']", options["q0"], n, positive=False)
        if "qd0" in options:
            qd0 = _joints("options['qd0']", options["qd0"], n, positive=False)
        margin = 1e-6 * np.maximum(1.0, np.abs(q0))
        q0 = np.clip(q0, self.q_lower + margin, self.q_upper - margin)
        return Sample(plant=plant, disturbance=dist, x0=self._start_state(plant, q0, qd0),
                      mass_scale=scale, disturbance_scale=dscale)

    def _start_state(self, plant, q0: np.ndarray, qd0: np.ndarray) -> np.ndarray:
        """``plant.start_state(q0, qd0)``, kept for the next reset from the
        same start (a floating base's zero-momentum velocity is a mass
        matrix and a solve, and most resets start on the reference)."""
        key = (q0.tobytes(), qd0.tobytes())
        last = getattr(self, "_start", None)
        if last is None or last[0] is not plant or last[1] != key:
            last = (plant, key, plant.start_state(q0, qd0))
            self._start = last
        return last[2].copy()

    def load(self, batch: Batch, b: int, sample: Sample) -> None:
        batch.set_env(b, sample.plant, self.controller, sample.disturbance, self.sensor,
                      self.actuator, self.limits, self.bound, sample.x0)

    def clip(self, obs: np.ndarray) -> np.ndarray:
        """An observation inside the space (a diverged state is not finite),
        as the compiled step clips it."""
        clip_observation(obs, self.obs_low, self.obs_high)
        return obs


try:  # the environment classes need gymnasium (the [gym] extra)
    import gymnasium as gym
    from gymnasium import spaces
except ImportError:  # pragma: no cover - without the extra the module still imports
    gym = None


class _MissingGym:
    def __init__(self, *args, **kwargs) -> None:
        raise SpacearmError("spacearm.envs: needs gymnasium (pip install 'spacearm[gym]')")


if gym is not None:

    class TrackingEnv(gym.Env):
        """Joint-space tracking through the compiled closed loop.

        Parameters
        ----------
        scenario : str, Path or Scenario, optional
            A tracking scenario (packaged name or TOML path; ``[robot]``
            scenarios too). Default ``"paper-uncertain"`` unless ``robot``.
        robot : Robot or str, optional
            A robot (or a packaged robot's name) instead of a scenario: its
            URDF limits and efforts, no disturbance, ``reference`` (default a
            0.3 rad sine about the middle of each joint's range, 10 s period).
        reference : Trajectory, optional
            The reference (default: the scenario's).
        trajectory : str, optional
            Another of the scenario's trajectory tables (sine, poly, setpoint).
        base_controller : None or a registered name ("ctc", "smc", "nsmctc", ...)
            None: the action is the joint torque; a name: the action is a
            residual torque added to that controller's output (its gains from
            the scenario).
        t_final : float, optional
            Episode length [s] (truncation); default the scenario's.
        sample_time, dt : float, optional
            Control period and RK4 step [s]; default the scenario's.
        periods_per_step : int
            Control periods per environment step (the action is held over
            them; the base controller runs every period). Default 1.
        tau_max : float or one per joint, optional
            The torque of a unit action [N m]. Default: the actuator's limit
            (``DEFAULT_TAU_MAX`` = 50 N m where it has none), times
            ``RESIDUAL_FRACTION`` = 0.1 with a base controller.
        error_weight, rate_weight, effort_weight : float
            Reward ``-(w_e |e|^2 + w_ed |e'|^2 + w_u |a|^2) * step_time``
            ([1/(rad^2 s)], [s/rad^2], [1/s]); defaults 100, 1, 0.01.
        failure_penalty : float
            Subtracted from the reward of a step that ends in a failure (10).
        mass_dispersion : float
            Each joint's body mass (and inertia) scaled by U(1 - d, 1 + d) at
            every reset (the controller's model keeps the nominal values).
        disturbance_dispersion : float
            The disturbance's amplitudes and biases scaled by U(1 - d, 1 + d),
            its phases shifted by U(-pi, pi) d.
        initial_q_dispersion, initial_qd_dispersion : float
            Start joints on the reference plus U(-d, d) [rad], [rad/s].
        render_mode : None or "rgb_array"
        """

        metadata = {"render_modes": ["rgb_array"], "render_fps": 30}

        def __init__(self, render_mode: str | None = None, **kwargs) -> None:
            if render_mode not in (None, "rgb_array"):
                raise ValueError(f"render_mode: expected None or 'rgb_array', "
                                 f"got {render_mode!r}")
            self.render_mode = render_mode
            self.task = task = TrackingTask(**kwargs)
            n = task.n_joints
            self.action_space = spaces.Box(-1.0, 1.0, (n,), np.float64)
            self.observation_space = spaces.Box(task.obs_low, task.obs_high,
                                                dtype=np.float64)
            self._batch = task.batch(1, parallel=False)
            self._sample: Sample | None = None
            self._trail: list = []

        def reset(self, *, seed: int | None = None, options: dict | None = None):
            super().reset(seed=seed)
            self._sample = self.task.sample(self.np_random, options)
            self.task.load(self._batch, 0, self._sample)
            self._steps = 0
            self._done = False
            obs = self.task.clip(self._batch.observe(0))
            self._trail = [obs]
            return obs, self._info(st.STATUS_OK)

        def _info(self, status: int) -> dict:
            b = self._batch
            info = {"t": float(b.S[0, b._k]) * self.task.sample_time, **b.episode(0),
                    "status": st.name(status), "mass_scale": self._sample.mass_scale.copy(),
                    "disturbance_scale": self._sample.disturbance_scale.copy()}
            return info

        def step(self, action):
            task, batch = self.task, self._batch
            load_action(self, batch, task, action)
            batch.step()
            batch.finish(task.obs_low, task.obs_high, task.weights, task.step_time)
            status = int(batch.out[0, kernel.EO_STATUS])
            obs = batch.obs[0].copy()
            terminated = status != st.STATUS_OK
            self._steps += 1
            truncated = not terminated and self._steps >= task.max_steps
            self._done = terminated or truncated
            if self.render_mode is not None:
                self._trail.append(obs)
            return obs, float(batch.reward[0]), terminated, truncated, self._info(status)

        def render(self):
            if self.render_mode != "rgb_array":
                return None
            from spacearm.envs.render import tracking_frame
            b = self._batch
            return tracking_frame(self.task, np.array(b.state(0)), self._trail,
                                  float(b.S[0, b._k]) * self.task.sample_time)

else:  # pragma: no cover
    TrackingEnv = _MissingGym
