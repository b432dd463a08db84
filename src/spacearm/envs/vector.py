"""``TrackingVectorEnv``: N Tracking-v0 environments in one compiled call per step.

``gymnasium.make_vec("spacearm/Tracking-v0", num_envs=N,
vectorization_mode="vector_entry_point")`` builds it.  Every environment
has its own plant sample, state, controller state, sensor delay line, random
generator and sample index; one call of the parallel step kernel
(``numba.prange`` over the environments) advances all of them.

Autoreset follows Gymnasium's default, ``AutoresetMode.NEXT_STEP``: the step
after an environment terminated or was truncated resets it (its action is
ignored) and returns the reset's observation with reward 0 and
``terminated = truncated = False``.  An environment seeded with ``seed + i``
runs bitwise the episode of a single ``TrackingEnv`` reset with that seed.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv

from spacearm.envs.tracking import TrackingTask
from spacearm.simulation import status as st


class TrackingVectorEnv(VectorEnv):
    """N environments of ``spacearm/Tracking-v0`` (the same keyword
    arguments as :class:`spacearm.envs.tracking.TrackingEnv`).

    ``info`` holds per-environment arrays (``t``, ``rmse``, ``max_abs_error``,
    ``effort``, ``episode_return``, ``steps``, ``status``, ``mass_scale``,
    ``disturbance_scale``), each with its ``_name`` mask (all True).
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, num_envs: int = 1, render_mode: str | None = None, **kwargs) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) \
                or not 1 <= num_envs <= 1_000_000:
            raise ValueError(f"num_envs: expected a whole number in [1, 1000000], "
                             f"got {num_envs!r}")
        if render_mode is not None:
            raise ValueError("render_mode: the vector environment does not render "
                             "(render a single spacearm/Tracking-v0)")
        self.render_mode = None
        self.num_envs = int(num_envs)
        self.task = task = TrackingTask(**kwargs)
        n = task.n_joints
        self.single_action_space = spaces.Box(-1.0, 1.0, (n,), np.float64)
        self.single_observation_space = spaces.Box(task.obs_low, task.obs_high,
                                                   dtype=np.float64)
        self.action_space = spaces.Box(-1.0, 1.0, (self.num_envs, n), np.float64)
        self.observation_space = spaces.Box(np.tile(task.obs_low, (self.num_envs, 1)),
                                            np.tile(task.obs_high, (self.num_envs, 1)),
                                            dtype=np.float64)
        self._batch = task.batch(self.num_envs, parallel=True)
        self._rngs = [seeding.np_random(None)[0] for _ in range(self.num_envs)]
        self._samples: list = [None] * self.num_envs
        self._steps = np.zeros(self.num_envs, dtype=np.int64)
        self._autoreset = np.zeros(self.num_envs, dtype=bool)
        self._status = np.zeros(self.num_envs, dtype=np.int64)
        self._mass_scale = np.ones((self.num_envs, n))
        self._disturbance_scale = np.ones((self.num_envs, n))
        self._names = np.array([st.name(c) for c in sorted(st.STATUSES)], dtype=object)
        self._ready = False

    def _reset_env(self, b: int, options: dict | None) -> None:
        sample = self.task.sample(self._rngs[b], options)
        self._samples[b] = sample
        self._mass_scale[b] = sample.mass_scale
        self._disturbance_scale[b] = sample.disturbance_scale
        self.task.load(self._batch, b, sample)
        self._steps[b] = 0
        self._status[b] = st.STATUS_OK
        self._batch.obs[b] = self.task.clip(self._batch.observe(b)[None])[0]

    def reset(self, *, seed: int | list[int] | None = None, options: dict | None = None):
        """Reset every environment; ``seed`` an int (environment i gets
        ``seed + i``), a list of N seeds, or None."""
        if seed is None:
            seeds = [None] * self.num_envs
        elif isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            seeds = [int(seed) + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f"seed: expected {self.num_envs} seeds, got {len(seeds)}")
        for b, s in enumerate(seeds):
            if s is not None or not self._ready:
                self._rngs[b] = seeding.np_random(s)[0]
            self._reset_env(b, options)
        self._autoreset[:] = False
        self._ready = True
        return self._batch.obs.copy(), self._info()

    def _info(self) -> dict:
        b = self._batch
        t = b.S[:, b._k] * self.task.sample_time
        info = {"t": t, **b.episode(slice(None)), "status": self._names[self._status]}
        info["mass_scale"] = self._mass_scale.copy()
        info["disturbance_scale"] = self._disturbance_scale.copy()
        every = np.ones(self.num_envs, dtype=bool)
        for key in list(info):
            info[f"_{key}"] = every
        return info

    def step(self, actions):
        if not self._ready:
            raise RuntimeError("step: call reset() first")
        task, batch = self.task, self._batch
        a = task.check_actions(actions, (self.num_envs, task.n_joints))
        batch.set_actions(a, task.tau_scale)
        resetting = self._autoreset.copy()
        for b in np.flatnonzero(resetting):
            self._reset_env(b, None)
        running = ~resetting
        batch.active[:] = running
        if task.noisy:
            for b in np.flatnonzero(running):
                batch.Z[b] = self._rngs[b].standard_normal(batch.Z.shape[1:])
        batch.step()
        batch.finish(task.obs_low, task.obs_high, task.weights, task.step_time)
        obs = batch.obs.copy()
        status = np.where(running, batch.out[:, 0], st.STATUS_OK)
        reward = batch.reward.copy()
        terminated = running & (status != st.STATUS_OK)
        self._steps[running] += 1
        truncated = running & ~terminated & (self._steps >= task.max_steps)
        self._status = status
        self._autoreset = terminated | truncated
        return obs, reward, terminated, truncated, self._info()
