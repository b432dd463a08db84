"""Vector environments: N Tracking-v0 or Capture-v0 environments in one
compiled call per step.

``gymnasium.make_vec("spacearm/Tracking-v0", num_envs=N,
vectorization_mode="vector_entry_point")`` builds a :class:`TrackingVectorEnv`,
``"spacearm/Capture-v0"`` a :class:`CaptureVectorEnv`.  Every environment has
its own plant sample, state, controller state, sensor delay line, random
generator and sample index; one call of the parallel step kernel
(``numba.prange`` over the environments) advances all of them.  What the two
share (seeds, resets, autoreset, noise draws, truncation, rendering) is
:class:`BatchVectorEnv`; each adds its observation, reward and info.

Autoreset follows Gymnasium's default, ``AutoresetMode.NEXT_STEP``: the step
after an environment terminated or was truncated resets it (its action is
ignored) and returns the reset's observation with reward 0 and
``terminated = truncated = False``.  An environment seeded with ``seed + i``
runs bitwise the episode of a single environment reset with that seed.

``render_mode="rgb_array"``: :meth:`BatchVectorEnv.render` returns a tuple of
N frames, environment i's as its single environment draws it (Gymnasium's
``SyncVectorEnv`` convention).
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv

from spacearm.envs.capture import CaptureTask
from spacearm.envs.tracking import TrackingTask, check_actions
from spacearm.simulation import kernel
from spacearm.simulation import status as st


def vector_arguments(num_envs, render_mode, most: int) -> int:
    """``num_envs`` as an int, checked (1 .. ``most``), and ``render_mode``
    None or "rgb_array", or a ValueError naming the argument."""
    if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) \
            or not 1 <= num_envs <= most:
        raise ValueError(f"num_envs: expected a whole number in [1, {most}], got {num_envs!r}")
    if render_mode not in (None, "rgb_array"):
        raise ValueError(f"render_mode: expected None or 'rgb_array', got {render_mode!r}")
    return int(num_envs)


def env_seeds(seed, num_envs: int) -> list:
    """One seed per environment: ``seed + i`` for an int, a list of N as
    given, None for every one (Gymnasium's vector ``reset`` convention)."""
    if seed is None:
        return [None] * num_envs
    if isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
        return [int(seed) + i for i in range(num_envs)]
    seeds = list(seed)
    if len(seeds) != num_envs:
        raise ValueError(f"seed: expected {num_envs} seeds, got {len(seeds)}")
    return seeds


def declare_spaces(env, task, N: int) -> None:
    """``env``'s action and observation spaces (single and batched: actions in
    [-1, 1] per joint, the task's observation bounds), one seeded generator,
    step counter and autoreset flag per environment."""
    n = task.n_joints
    env.single_action_space = spaces.Box(-1.0, 1.0, (n,), np.float64)
    env.single_observation_space = spaces.Box(task.obs_low, task.obs_high, dtype=np.float64)
    env.action_space = spaces.Box(-1.0, 1.0, (N, n), np.float64)
    env.observation_space = spaces.Box(np.tile(task.obs_low, (N, 1)),
                                       np.tile(task.obs_high, (N, 1)), dtype=np.float64)
    env._rngs = [seeding.np_random(None)[0] for _ in range(N)]
    env._steps = np.zeros(N, dtype=np.int64)
    env._autoreset = np.zeros(N, dtype=bool)


class BatchVectorEnv(VectorEnv):
    """What the vector environments share: N environments of one task
    (``TrackingTask`` or ``CaptureTask``), its batch ``self._batch`` (the
    step kernel's :class:`spacearm.envs._batch.Batch`), one random generator
    per environment, next-step autoreset and truncation at the task's
    ``max_steps``.  A subclass calls :meth:`_setup`, builds ``self._batch``
    and defines ``_load(b, sample)`` (environment b from a draw, observed),
    ``_finish(running)`` (step the batch; observations, rewards,
    terminations), ``_observations()``, ``_info()``, ``_trail_entry(b)`` (what
    a frame draws of a step) and ``_frame(b)``."""

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": ["rgb_array"]}

    def _setup(self, make_task, num_envs, render_mode, kwargs: dict):
        """Check the arguments, then build the task ``make_task(**kwargs)``."""
        self.render_mode = render_mode
        self.num_envs = N = vector_arguments(num_envs, render_mode, 1_000_000)
        self.task = task = make_task(**kwargs)
        declare_spaces(self, task, N)
        self._samples: list = [None] * N
        self._status = np.zeros(N, dtype=np.int64)
        self._names = np.array([st.name(c) for c in sorted(st.STATUSES)], dtype=object)
        self._trails: list[list] = [[] for _ in range(N)]
        self._ready = False
        return task

    # --------------------------------------------------------------- shared
    def _reset_env(self, b: int, options: dict | None) -> None:
        sample = self.task.sample(self._rngs[b], options)
        self._samples[b] = sample
        self._load(b, sample)
        self._steps[b] = 0
        self._status[b] = st.STATUS_OK
        if self.render_mode is not None:
            self._trails[b] = [self._trail_entry(b)]

    def _with_masks(self, info: dict) -> dict:
        every = np.ones(self.num_envs, dtype=bool)
        for key in list(info):
            info[f"_{key}"] = every
        return info

    def reset(self, *, seed: int | list[int] | None = None, options: dict | None = None):
        """Reset every environment; ``seed`` an int (environment i gets
        ``seed + i``), a list of N seeds, or None."""
        for b, s in enumerate(env_seeds(seed, self.num_envs)):
            if s is not None or not self._ready:
                self._rngs[b] = seeding.np_random(s)[0]
            self._reset_env(b, options)
        self._autoreset[:] = False
        self._ready = True
        return self._observations(), self._info()

    def step(self, actions):
        if not self._ready:
            raise RuntimeError("step: call reset() first")
        task, batch = self.task, self._batch
        a = check_actions(actions, (self.num_envs, task.n_joints))
        batch.set_actions(a, task.tau_scale)
        resetting = self._autoreset.copy()
        for b in np.flatnonzero(resetting):
            self._reset_env(b, None)
        running = ~resetting
        batch.active[:] = running
        if task.noisy:
            for b in np.flatnonzero(running):
                batch.Z[b] = self._rngs[b].standard_normal(batch.Z.shape[1:])
        obs, reward, terminated = self._finish(running)
        self._steps[running] += 1
        truncated = running & ~terminated & (self._steps >= task.max_steps)
        self._autoreset = terminated | truncated
        if self.render_mode is not None:
            for b in np.flatnonzero(running):
                self._trails[b].append(self._trail_entry(b))
        return obs, reward, terminated, truncated, self._info()

    def render(self) -> tuple[np.ndarray, ...] | None:
        """A tuple of N rgb frames (H, W, 3) uint8, each environment's as its
        single environment draws it; None without ``render_mode="rgb_array"``."""
        if self.render_mode != "rgb_array" or not self._ready:
            return None
        return tuple(self._frame(b) for b in range(self.num_envs))


class TrackingVectorEnv(BatchVectorEnv):
    """N environments of ``spacearm/Tracking-v0`` (the same keyword
    arguments as :class:`spacearm.envs.tracking.TrackingEnv`).

    ``info`` holds per-environment arrays (``t``, ``rmse``, ``max_abs_error``,
    ``effort``, ``episode_return``, ``steps``, ``status``, ``mass_scale``,
    ``disturbance_scale``), each with its ``_name`` mask (all True).
    """

    metadata = {**BatchVectorEnv.metadata, "render_fps": 30}

    def __init__(self, num_envs: int = 1, render_mode: str | None = None, **kwargs) -> None:
        task = self._setup(TrackingTask, num_envs, render_mode, kwargs)
        self._batch = task.batch(self.num_envs, parallel=True)
        self._mass_scale = np.ones((self.num_envs, task.n_joints))
        self._disturbance_scale = np.ones((self.num_envs, task.n_joints))

    def _load(self, b: int, sample) -> None:
        self._mass_scale[b] = sample.mass_scale
        self._disturbance_scale[b] = sample.disturbance_scale
        self.task.load(self._batch, b, sample)
        self._batch.obs[b] = self.task.clip(self._batch.observe(b))

    def _observations(self) -> np.ndarray:
        return self._batch.obs.copy()

    def _finish(self, running):
        task, batch = self.task, self._batch
        batch.step()
        batch.finish(task.obs_low, task.obs_high, task.weights, task.step_time)
        self._status = np.where(running, batch.out[:, kernel.EO_STATUS], st.STATUS_OK)
        terminated = running & (self._status != st.STATUS_OK)
        return batch.obs.copy(), batch.reward.copy(), terminated

    def _info(self) -> dict:
        b = self._batch
        t = b.S[:, b._k] * self.task.sample_time
        info = {"t": t, **b.episode(slice(None)), "status": self._names[self._status],
                "mass_scale": self._mass_scale.copy(),
                "disturbance_scale": self._disturbance_scale.copy()}
        return self._with_masks(info)

    def _trail_entry(self, b: int):
        return self._batch.obs[b].copy()

    def _frame(self, b: int) -> np.ndarray:
        from spacearm.envs.render import tracking_frame
        batch = self._batch
        return tracking_frame(self.task, np.array(batch.state(b)), self._trails[b],
                              float(batch.S[b, batch._k]) * self.task.sample_time)


class CaptureVectorEnv(BatchVectorEnv):
    """N environments of ``spacearm/Capture-v0`` (the same keyword arguments
    as :class:`spacearm.envs.capture.CaptureEnv`).

    ``info`` holds per-environment arrays (``t``, ``position_error``,
    ``velocity_error``, ``min_position_error``, ``episode_return``,
    ``steps``, ``is_success``, ``collision``, ``status``, ``mass_scale``,
    ``spin``), each with its ``_name`` mask (all True).
    """

    metadata = {**BatchVectorEnv.metadata, "render_fps": 10}

    def __init__(self, num_envs: int = 1, render_mode: str | None = None, **kwargs) -> None:
        task = self._setup(CaptureTask, num_envs, render_mode, kwargs)
        self._cb = task.batch(self.num_envs, parallel=True)
        self._batch = self._cb.batch
        self._mass_scale = np.ones((self.num_envs, task.n_joints))
        self._spin = np.zeros(self.num_envs)

    def _load(self, b: int, sample) -> None:
        self._cb.load(b, sample)
        self._mass_scale[b] = sample.mass_scale
        self._spin[b] = sample.debris.spin

    def _observations(self) -> np.ndarray:
        return self._cb.obs.copy()

    def _finish(self, running):
        cb = self._cb
        cb.step()
        self._status = np.where(running, self._batch.out[:, kernel.EO_STATUS], st.STATUS_OK)
        return cb.obs.copy(), cb.reward.copy(), running & cb.done

    def _info(self) -> dict:
        from spacearm.envs.capture import episode_status

        ep = self._cb.episode(slice(None))
        info = {**ep, "status": episode_status(self._names, self._status, ep["collision"],
                                               ep["is_success"]),
                "mass_scale": self._mass_scale.copy(), "spin": self._spin.copy()}
        return self._with_masks(info)

    def _trail_entry(self, b: int):
        return self._cb.ee(b)

    def _frame(self, b: int) -> np.ndarray:
        from spacearm.envs.render import capture_frame
        s = self._samples[b]
        return capture_frame(self.task.scenario, s.plant, s.debris,
                             np.array(self._batch.state(b)), float(self._cb.t(b)),
                             self._trails[b])
