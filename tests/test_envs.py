"""The Gymnasium environments: contract, determinism, vectorisation, physics.

Short episodes throughout (tens of ms of simulated time at the scenarios'
0.1 ms, or a few seconds at 10 ms steps): the kernels are the simulator's.
"""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")
from gymnasium.utils.env_checker import check_env  # noqa: E402

import spacearm as sa  # noqa: E402
from spacearm.scenarios import load_scenario, run  # noqa: E402

SRC = str(Path(__file__).resolve().parents[1] / "src")


def spacearm_ids() -> list[str]:
    return sorted(i for i in gym.registry if i.startswith("spacearm/"))


def test_both_environments_are_registered_on_import():
    assert spacearm_ids() == ["spacearm/Capture-v0", "spacearm/Capture3D-v0",
                              "spacearm/Tracking-v0"]
    assert gym.spec("spacearm/Tracking-v0").vector_entry_point is not None


@pytest.mark.parametrize("env_id", spacearm_ids())
def test_check_env_passes_for_every_registered_environment(env_id):
    env = gym.make(env_id, render_mode="rgb_array")
    check_env(env.unwrapped, skip_render_check=False)
    env.reset(seed=0)
    frame = env.render()
    assert frame.ndim == 3 and frame.shape[2] == 3 and frame.dtype == np.uint8


def _episode(env, seed: int, steps: int, action_seed: int = 7):
    rng = np.random.default_rng(action_seed)
    obs, info = env.reset(seed=seed)
    out = [obs]
    rewards = []
    for _ in range(steps):
        obs, r, term, trunc, info = env.step(rng.uniform(-1, 1, env.action_space.shape))
        out.append(obs)
        rewards.append(r)
        if term or trunc:
            break
    return np.array(out), np.array(rewards), info


def test_the_same_seed_gives_the_same_episode():
    kw = dict(t_final=0.02, mass_dispersion=0.2, disturbance_dispersion=0.5,
              initial_q_dispersion=0.05, initial_qd_dispersion=0.1)
    a = _episode(gym.make("spacearm/Tracking-v0", **kw), 3, 400)
    b = _episode(gym.make("spacearm/Tracking-v0", **kw), 3, 400)
    c = _episode(gym.make("spacearm/Tracking-v0", **kw), 4, 400)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    assert not np.array_equal(a[0][0], c[0][0])          # another seed, another start
    assert not np.array_equal(a[2]["mass_scale"], c[2]["mass_scale"])
    kw = dict(mass_dispersion=0.2, spin_dispersion=0.3, initial_q_dispersion=0.05,
              disturbance_amplitude=0.5, t_final=0.5)
    a = _episode(gym.make("spacearm/Capture-v0", **kw), 11, 100)
    b = _episode(gym.make("spacearm/Capture-v0", **kw), 11, 100)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])


def test_observations_stay_in_their_spaces_over_long_random_rollouts():
    # full-scale random torques on the paper's arm: joint limits, divergence, resets
    env = gym.make_vec("spacearm/Tracking-v0", num_envs=8, vectorization_mode="vector_entry_point",
                       t_final=0.5, periods_per_step=10, tau_max=200.0, mass_dispersion=0.3)
    space = env.single_observation_space
    env.action_space.seed(1)
    obs, _ = env.reset(seed=5)
    ends = 0
    for _ in range(600):
        assert all(space.contains(o) for o in obs)
        obs, r, term, trunc, _ = env.step(env.action_space.sample())
        assert np.all(np.isfinite(r))
        ends += int(np.sum(term | trunc))
    assert ends >= 8
    cap = gym.make("spacearm/Capture-v0", t_final=3.0)
    cap.action_space.seed(2)
    obs, _ = cap.reset(seed=0)
    for _ in range(1500):
        assert cap.observation_space.contains(obs)
        obs, _, term, trunc, _ = cap.step(cap.action_space.sample())
        if term or trunc:
            obs, _ = cap.reset()


def test_a_free_flying_seven_dof_robot_observes_its_base_in_the_space():
    robot = sa.Robot.packaged("servicer_7dof", base="free")
    env = gym.make_vec("spacearm/Tracking-v0", num_envs=4, vectorization_mode="vector_entry_point",
                       robot=robot, t_final=0.2, periods_per_step=5)
    names = env.task.obs_names
    assert len(names) == 4 * 7 + 2 * 7 + 4 + 6
    assert {"qx0", "qy0", "qz0", "qw0", "vx0", "vy0", "vz0", "wx0", "wy0", "wz0"} <= set(names)
    space = env.single_observation_space
    obs, _ = env.reset(seed=0)
    for _ in range(100):
        assert all(space.contains(o) for o in obs)
        obs, *_ = env.step(env.action_space.sample() * 0.1)
    quat = obs[:, [names.index(s) for s in ("qx0", "qy0", "qz0", "qw0")]]
    np.testing.assert_allclose(np.linalg.norm(quat, axis=1), 1.0, atol=1e-9)


def _noisy_scenario():
    sc = load_scenario("paper-uncertain")
    return dataclasses.replace(sc, sensor=sa.Sensor(noise_q=1e-4, noise_qd=1e-3, delay=2))


def test_vector_trajectories_equal_single_environments_bitwise():
    kw = dict(scenario=_noisy_scenario(), t_final=0.003, base_controller="nsmctc",
              mass_dispersion=0.2, disturbance_dispersion=0.5, initial_q_dispersion=0.01)
    N, steps, seed = 4, 75, 100     # 30 steps per episode: two autoresets each
    actions = np.random.default_rng(0).uniform(-1, 1, (steps, N, 2))
    V, _ = _compare_with_single_envs("spacearm/Tracking-v0", kw, N, seed, actions)
    assert sum(int(np.sum(v[3])) for v in V) == 2 * N


def test_a_batch_of_servicers_prefetching_rows_equals_single_environments_bitwise():
    # the servicer's rows are long enough for the step kernel to prefetch the next
    # environment's (kernel.PREFETCH_ROW), the paper arm's are not: the hint must
    # change no bit, and its last environment has no next one to read
    from spacearm.simulation.kernel import PREFETCH_ROW
    robot = sa.Robot.packaged("servicer_7dof", base="free")
    kw = dict(robot=robot, t_final=0.01)
    N, steps, seed = 3, 12, 7
    venv = gym.make_vec("spacearm/Tracking-v0", num_envs=N,
                        vectorization_mode="vector_entry_point", **kw)
    rows = venv._batch.F.shape[1] + venv._batch.W.shape[1]
    paper = gym.make_vec("spacearm/Tracking-v0", num_envs=1,
                         vectorization_mode="vector_entry_point", scenario="paper")
    assert rows >= PREFETCH_ROW > paper._batch.F.shape[1] + paper._batch.W.shape[1]
    actions = np.random.default_rng(1).uniform(-0.2, 0.2, (steps, N, robot.n_joints))
    V, _ = _compare_with_single_envs("spacearm/Tracking-v0", kw, N, seed, actions)
    assert sum(int(np.sum(v[3])) for v in V) == N     # each truncated once: 10 steps


def _compare_with_single_envs(env_id, kw, N, seed, actions):
    """Step a vector env and N single envs (seeds seed + i) with the same
    actions and next-step autoreset; the observations, rewards and flags
    agree bitwise.  Returns the vector env's info of every step."""
    venv = gym.make_vec(env_id, num_envs=N, vectorization_mode="vector_entry_point", **kw)
    steps = actions.shape[0]
    obs, _ = venv.reset(seed=seed)
    V = [(obs, np.zeros(N), np.zeros(N, bool), np.zeros(N, bool))]
    infos = []
    for k in range(steps):
        o, r, te, tr, info = venv.step(actions[k])
        V.append((o, r, te, tr))
        infos.append(info)
    for i in range(N):
        env = gym.make(env_id, **kw).unwrapped
        o, _ = env.reset(seed=seed + i)
        np.testing.assert_array_equal(o, V[0][0][i])
        done = False
        for k in range(steps):
            if done:   # next-step autoreset: the action is ignored
                o, _ = env.reset()
                r, te, tr = 0.0, False, False
            else:
                o, r, te, tr, _ = env.step(actions[k, i])
            done = te or tr
            np.testing.assert_array_equal(o, V[k + 1][0][i])
            assert r == V[k + 1][1][i] and te == V[k + 1][2][i] and tr == V[k + 1][3][i]
    return V, infos


def _noisy_capture():
    from spacearm.mission.scenario import load_capture
    sc = load_capture("capture")
    return dataclasses.replace(sc, sensor=sa.Sensor(noise_q=1e-4, noise_qd=1e-3, delay=1))


def test_capture_vector_trajectories_equal_single_environments_bitwise():
    # random torques, noise and dispersions: truncations at 0.3 s (30 steps)
    kw = dict(scenario=_noisy_capture(), t_final=0.3, mass_dispersion=0.2,
              spin_dispersion=0.3, disturbance_amplitude=0.5, initial_q_dispersion=0.05)
    N, steps = 3, 70
    actions = np.random.default_rng(1).uniform(-1, 1, (steps, N, 2))
    V, _ = _compare_with_single_envs("spacearm/Capture-v0", kw, N, 40, actions)
    assert sum(int(np.sum(v[3])) for v in V) == 2 * N    # two truncations each
    # CTC on the planned approach with small residuals: captures end the episodes
    kw = dict(base_controller="ctc", mass_dispersion=0.05, spin_dispersion=0.05)
    N, steps = 2, 960
    actions = np.random.default_rng(2).uniform(-0.1, 0.1, (steps, N, 2))
    V, infos = _compare_with_single_envs("spacearm/Capture-v0", kw, N, 7, actions)
    success = np.array([info["is_success"] for info in infos])
    assert success.any(axis=0).all()               # every environment captured
    ends = np.array([v[2] for v in V[1:]])
    np.testing.assert_array_equal(success, ends)   # and a capture terminates


def test_vector_environments_render_a_frame_per_environment():
    for env_id, kw in (("spacearm/Tracking-v0", dict(t_final=0.5, periods_per_step=50)),
                       ("spacearm/Capture-v0", dict(t_final=2.0))):
        venv = gym.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point",
                            render_mode="rgb_array", **kw)
        single = gym.make(env_id, render_mode="rgb_array", **kw).unwrapped
        assert venv.render() is None             # before a reset
        venv.reset(seed=3)
        first = venv.render()
        assert isinstance(first, tuple) and len(first) == 2
        single.reset(seed=3)
        np.testing.assert_array_equal(first[0], single.render())   # the single env's drawing
        for f in first:
            assert f.ndim == 3 and f.shape[2] == 3 and f.dtype == np.uint8
        push = np.ones((2, venv.single_action_space.shape[0]))
        for _ in range(5):
            venv.step(push)
            single.step(push[0])
        later = venv.render()
        np.testing.assert_array_equal(later[0], single.render())
        assert all(f.shape == g.shape for f, g in zip(first, later))
        # the arm moved: the frames changed
        assert all(np.mean(f != g) > 1e-3 for f, g in zip(first, later))


def test_autoreset_follows_next_step_mode():
    from gymnasium.vector import AutoresetMode

    venv = gym.make_vec("spacearm/Tracking-v0", num_envs=3,
                        vectorization_mode="vector_entry_point", t_final=0.001)
    assert venv.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    first, _ = venv.reset(seed=0)
    zero = np.zeros((3, 2))
    for k in range(10):
        obs, r, term, trunc, info = venv.step(zero)
        assert not term.any()
        assert trunc.all() == (k == 9)
    np.testing.assert_allclose(info["t"], 0.001, rtol=1e-12)
    obs, r, term, trunc, info = venv.step(np.ones((3, 2)))   # ignored: the reset step
    np.testing.assert_array_equal(obs, first)
    assert np.all(r == 0.0) and not term.any() and not trunc.any()
    assert np.all(info["t"] == 0.0) and np.all(info["steps"] == 0)
    obs, r, *_ = venv.step(zero)
    assert np.all(r < 0.0)


def test_a_zero_residual_over_ctc_reproduces_simulate_sample_by_sample():
    sc = load_scenario("paper-uncertain")
    ref = run(sc, "ctc", t_final=0.05)
    env = gym.make("spacearm/Tracking-v0", scenario=sc, base_controller="ctc",
                   t_final=0.05).unwrapped
    obs, _ = env.reset(seed=0)
    n = 2
    q, qd = [obs[4 * n:5 * n]], [obs[5 * n:6 * n]]
    while True:
        obs, r, term, trunc, info = env.step(np.zeros(2))
        q.append(obs[4 * n:5 * n])
        qd.append(obs[5 * n:6 * n])
        assert not term
        if trunc:
            break
    q, qd = np.array(q), np.array(qd)
    assert q.shape == ref.q.shape == (501, 2)
    np.testing.assert_allclose(q, ref.q, rtol=0, atol=1e-12)
    np.testing.assert_allclose(qd, ref.qd, rtol=0, atol=1e-12)
    # the episode's RMSE (at every sample but t = 0) is the run's
    e = ref.q[1:] - ref.q_ref[1:]
    np.testing.assert_allclose(info["rmse"], np.sqrt(np.mean(e**2, axis=0)), rtol=1e-12)


def test_a_capture_with_ctc_on_the_planned_approach_succeeds():
    env = gym.make("spacearm/Capture-v0", base_controller="ctc").unwrapped
    env.reset(seed=0)
    term = trunc = False
    while not (term or trunc):
        _, r, term, trunc, info = env.step(np.zeros(2))
    assert term and info["is_success"] and not info["collision"]
    assert info["position_error"] <= env.scenario.tol_pos
    assert r > 50.0   # the bonus
    assert info["t"] <= env.scenario.t_capture + 1e-9   # on the planned approach


@pytest.mark.filterwarnings("ignore:.*render_mode")
def test_bad_keyword_arguments_name_the_argument():
    with pytest.raises(TypeError, match="colour"):
        gym.make("spacearm/Tracking-v0", colour=1)
    for kw, name in ((dict(error_weight=-1.0), "error_weight"),
                     (dict(base_controller="lqr"), "base_controller"),
                     (dict(periods_per_step=0), "periods_per_step"),
                     (dict(tau_max=[1.0, 2.0, 3.0]), "tau_max"),
                     (dict(scenario="no-such-scenario"), "scenario"),
                     (dict(render_mode="ansi"), "render_mode")):
        with pytest.raises(ValueError, match=name):
            gym.make("spacearm/Tracking-v0", **kw)
    with pytest.raises(ValueError, match="num_envs"):
        gym.make_vec("spacearm/Tracking-v0", num_envs=0, vectorization_mode="vector_entry_point")
    with pytest.raises(ValueError, match="spin_dispersion"):
        gym.make("spacearm/Capture-v0", spin_dispersion=2.0)


def test_bad_actions_fail_before_the_kernel_runs():
    env = gym.make("spacearm/Tracking-v0", t_final=0.01).unwrapped
    env.reset(seed=0)
    state = env._batch.S.copy()
    for bad, what in (([0.1], "shape"), ([[0.1, 0.2]], "shape"), ([np.nan, 0.0], "finite"),
                      ([np.inf, 0.0], "finite"), ("ab", "action")):
        with pytest.raises(ValueError, match=what):
            env.step(bad)
    np.testing.assert_array_equal(env._batch.S, state)   # nothing ran
    venv = gym.make_vec("spacearm/Tracking-v0", num_envs=2, vectorization_mode="vector_entry_point",
                        t_final=0.01)
    venv.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        venv.step(np.zeros(2))
    with pytest.raises(ValueError, match="finite"):
        venv.step(np.array([[0.0, np.nan], [0.0, 0.0]]))
    cap = gym.make("spacearm/Capture-v0").unwrapped
    cap.reset(seed=0)
    with pytest.raises(ValueError, match="finite"):
        cap.step([np.nan, 0.0])


def test_importing_spacearm_without_gymnasium_works_and_imports_no_env():
    code = ("import sys; sys.modules['gymnasium'] = None; import spacearm; "
            "assert 'spacearm.envs.tracking' not in sys.modules; print('ok')")
    env = {**os.environ, "PYTHONPATH": SRC}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    code = ("import sys; import spacearm, gymnasium; "
            "assert 'spacearm.envs.tracking' not in sys.modules; "
            "assert 'spacearm/Tracking-v0' in gymnasium.registry; print('ok')")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                         timeout=120)
    assert out.returncode == 0, out.stderr


def test_a_robot_scenario_file_runs_with_the_urdf_efforts_as_torque_scale(tmp_path):
    path = tmp_path / "three.toml"
    path.write_text('[scenario]\nname = "three"\ntrajectory = "setpoint"\nt_final = 0.05\n\n'
                    '[robot]\npackaged = "planar_3link"\nbase = "planar"\n')
    venv = gym.make_vec("spacearm/Tracking-v0", num_envs=3, scenario=str(path),
                        vectorization_mode="vector_entry_point", mass_dispersion=0.1)
    task = venv.task
    assert task.n_joints == 3
    np.testing.assert_array_equal(task.tau_scale, task.scenario.actuator.tau_max)  # the URDF's
    assert {"th0", "xd0", "yd0", "thd0"} <= set(task.obs_names)
    obs, info = venv.reset(seed=1)
    assert len(set(map(tuple, info["mass_scale"]))) == 3     # one draw per environment
    for _ in range(60):
        assert all(venv.single_observation_space.contains(o) for o in obs)
        obs, r, term, trunc, info = venv.step(venv.action_space.sample())


def test_tracking_rewards_are_the_documented_formula_with_the_failure_penalty(tmp_path):
    """docs/envs.md: r = -(error_weight |e|^2 + rate_weight |e'|^2 + effort_weight
    |a|^2) step_time, minus failure_penalty on a failure; e, e' the observation
    after the step, a the action clipped to [-1, 1], step_time = periods_per_step
    sample_time.  Weights unlike the defaults and unlike each other, so that a
    swapped or dropped term shows; actions beyond [-1, 1] check the clipping."""
    from hostile import write_edited

    w = dict(error_weight=3.0, rate_weight=0.5, effort_weight=0.2, failure_penalty=7.0)

    def formula(obs, a, n, step_time, failed):
        a = np.clip(a, -1.0, 1.0)
        r = -(w["error_weight"] * np.sum(obs[:n] ** 2) + w["rate_weight"]
              * np.sum(obs[n:2 * n] ** 2) + w["effort_weight"] * np.sum(a ** 2)) * step_time
        return r - (w["failure_penalty"] if failed else 0.0)

    env = gym.make("spacearm/Tracking-v0", scenario="paper-1khz", periods_per_step=5,
                   t_final=0.1, **w).unwrapped
    step_time = 5 * load_scenario("paper-1khz").sample_time
    rng = np.random.default_rng(7)
    env.reset(seed=1)
    for _ in range(10):
        a = rng.uniform(-1.5, 1.5, 2)
        obs, r, term, trunc, info = env.step(a)
        assert not term
        assert r == pytest.approx(formula(obs, a, 2, step_time, False), rel=1e-12, abs=1e-15)
    # a joint leaves its safe region under full torque: terminated, the penalty
    tight = write_edited(tmp_path / "tight.toml", lambda d: d.update(
        limits={"lower_deg": [-5.0, -5.0], "upper_deg": [60.0, 90.0]}), "paper-1khz")
    env = gym.make("spacearm/Tracking-v0", scenario=str(tight), periods_per_step=5,
                   t_final=2.0, **w).unwrapped
    env.reset(seed=1)
    term = False
    while not term:
        a = np.array([-2.0, -2.0])
        obs, r, term, trunc, info = env.step(a)
        assert not trunc, "never left its safe region"
        assert r == pytest.approx(formula(obs, a, 2, step_time, term), rel=1e-12, abs=1e-15)
    assert info["status"] != "completed"


def test_capture_rewards_are_the_documented_formula():
    """docs/envs.md: -(position_weight |d| + velocity_weight |v| + effort_weight
    |a|^2) step_time, + success_bonus on a capture; d, v the observation's first
    four entries; step_time = periods_per_step sample_time."""
    w = dict(position_weight=2.0, velocity_weight=0.3, effort_weight=0.05, success_bonus=40.0,
             failure_penalty=6.0)
    env = gym.make("spacearm/Capture-v0", base_controller="ctc", **w).unwrapped
    step_time = 10 * env.scenario.sample_time
    env.reset(seed=0)
    rng = np.random.default_rng(3)
    term = trunc = False
    k = 0
    while not (term or trunc):
        a = rng.uniform(-1.5, 1.5, 2) * (k < 5)   # a few random residuals, then none
        obs, r, term, trunc, info = env.step(a)
        k += 1
        base = -(w["position_weight"] * np.linalg.norm(obs[0:2]) + w["velocity_weight"]
                 * np.linalg.norm(obs[2:4]) + w["effort_weight"]
                 * np.sum(np.clip(a, -1, 1) ** 2)) * step_time
        bonus = (w["success_bonus"] if info["is_success"] else 0.0) - (
            w["failure_penalty"] if term and not info["is_success"] else 0.0)
        assert r == pytest.approx(base + bonus, rel=1e-12, abs=1e-15), k
    assert info["is_success"]
