"""The 3-D capture's GIF (mission/animation3d.py) and the command's budget
guards (`spacearm mission capture-3d --max-steps / --max-memory`).

Checked: the GIF's frames (count, size); the target's pose the frames draw
is continuous across the phases' hand-overs (free propagation -> grasp
integrator -> carried by the locked gripper), each from its own source; the
ghost (the filter's estimate) lies within the sensor's noise of the truth at
t_c; the budget refuses before anything runs, one line naming the keys.
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from PIL import Image
from scipy.spatial.transform import Rotation

from spacearm.mission.animation3d import FRAME_PX, animate_3d, ghost_poses, target_poses
from spacearm.mission.capture3d import fly_capture_3d, load_capture_3d
from spacearm.validation import SpacearmError


@pytest.fixture(scope="module")
def run():
    return fly_capture_3d(load_capture_3d("capture-3d"), hold=1.5)


def test_gif_frames(run, tmp_path):
    path = animate_3d(run, tmp_path / "capture.gif", frames=6, fps=5)
    im = Image.open(path)
    assert im.n_frames == 6 and im.size == FRAME_PX


def test_target_pose_continuous_across_the_phases(run):
    """The pose each phase's source gives at the hand-overs: the approach's
    last sample against the grasp's first, the grasp's last against the
    locked gripper's first (they are the same instant in the history)."""
    na, ng = len(run.t_approach) - 1, len(run.grasp.t)
    assert len(run.t_lock) > 1
    k = np.array([na - 1, na, na + ng - 1, na + ng])
    com, R = target_poses(run, k)
    tgt = run.scenario.target
    c, quat, _ = tgt.state_at(float(run.t[na - 1]))
    assert np.allclose(com[0], c, atol=1e-12)
    h_a, h_g = np.diff(run.t_approach[:2])[0], np.diff(run.grasp.t[:2])[0]
    v = np.linalg.norm(tgt.velocity) + np.linalg.norm(tgt.rate) * 1.0
    assert np.linalg.norm(com[1] - com[0]) < 2 * v * h_a      # one approach step apart
    assert np.linalg.norm(com[3] - com[2]) < 2 * v * h_g + 1e-4   # the plastic join
    for a, b in ((0, 1), (2, 3)):
        ang = Rotation.from_matrix(R[a].T @ R[b]).magnitude()
        assert ang < np.radians(0.1)


def test_ghost_near_the_truth_at_capture(run):
    sc = run.scenario
    tc = sc.t_capture
    (g,) = ghost_poses(run, np.array([tc]))
    com, quat, _ = sc.target.state_at(tc)
    assert np.linalg.norm(g[0] - com) < sc.sensor.noise_pos
    ang = Rotation.from_matrix(Rotation.from_quat(quat).as_matrix().T @ g[1]).magnitude()
    assert ang < sc.sensor.noise_att
    assert ghost_poses(run, np.array([tc + 0.5]))[0] is None   # no sample after t_c


def test_budget_refuses_before_running():
    from spacearm.commands.mission import check_budget_3d

    sc = load_capture_3d("capture-3d")
    cost = check_budget_3d(sc, 10 ** 9, 2 ** 40)
    # approach 11 s at 4 ms, contact and hold 1.5 s at 1 ms, locked 7.5 s at 4 ms
    assert cost.steps == pytest.approx(2750 + 1500 + 1875, abs=3)
    with pytest.raises(SpacearmError, match=r"\[animation\] frames"):
        check_budget_3d(sc, 10 ** 9, int(cost.memory - 1.0))
    with pytest.raises(SpacearmError, match="approach_step"):
        check_budget_3d(sc, 1000, 2 ** 40)
    # per controller (docs/mission.md 10.7): ctc and the damping share one flight,
    # the impedance flies its own; a registered law's locked phase at 4 RK4 steps a period
    cost = check_budget_3d(sc, 10 ** 9, 2 ** 40, ("ctc", "impedance"))
    assert cost.steps == pytest.approx(2 * (2750 + 1500) + 2 * 4 * 1875, abs=6)
    assert cost.logged == pytest.approx(2 * (2750 + 1500) + 2 * 1875, abs=6)
    with pytest.raises(SpacearmError, match="--controller"):
        check_budget_3d(sc, 20000, 2 ** 40, ("ctc", "impedance"))


def test_cli_max_steps_exit_2(tmp_path):
    res = subprocess.run([sys.executable, "-m", "spacearm", "mission", "capture-3d",
                          "--max-steps", "1000", "--out", str(tmp_path / "out")],
                         capture_output=True, text=True)
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "--max-steps" in lines[0]
    assert not (tmp_path / "out").exists()


def test_cli_writes_the_gif_and_frames_zero_writes_none(tmp_path):
    from spacearm.scenarios import SCENARIOS

    text = SCENARIOS["capture-3d"].read_text().replace("hold = 8.0", "hold = 0.6")
    for frames in (3, 0):
        path = tmp_path / f"f{frames}.toml"
        path.write_text(text + f"\n[animation]\nframes = {frames}\nfps = 5\n")
        out = tmp_path / f"out{frames}"
        res = subprocess.run([sys.executable, "-m", "spacearm", "mission", str(path),
                              "--out", str(out)], capture_output=True, text=True)
        assert res.returncode == 0, res.stderr
        gif = out / "capture.gif"
        if frames:
            assert Image.open(gif).n_frames == 3
        else:
            assert not gif.exists() and (out / "metrics.json").exists()
