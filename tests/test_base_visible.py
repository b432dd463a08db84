"""The floating base made visible (spacearm.basemotion, spacearm simulate,
animation.base_box).

Numbers from outside the code under test: the momentum of a free system with
no external force is constant (and equals total mass x base velocity when
the joints start at rest relative to the base), a unit quaternion has norm 1
and the rotation it gives equals Rz(yaw) Ry(pitch) Rx(roll) written out by
hand, and a uniform box's inertia gives back its sides."""

from __future__ import annotations

import json

import numpy as np
import pytest
from hostile import cli

from spacearm import basemotion
from spacearm.models.robot import Robot


def _rot_rpy(r, p, y):
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    Rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def _rot_quat(x, y, z, w):
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


@pytest.fixture
def servicer_run(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert cli(["simulate", "--robot", "servicer_7dof", "--controller", "ctc",
                "--setpoint-deg", "20", "--t-final", "0.5", "--out", "o"]) == 0
    return tmp_path / "o"


def test_free_base_columns(servicer_run):
    """timeseries.csv on a free base: the columns parse, the quaternion is unit,
    roll-pitch-yaw is the same rotation, the momentum (zero at the start, no
    external force) stays zero while the base turns; metrics.json's peak
    attitude and drift are those of the columns; base.png is written."""
    import pandas as pd

    csv = pd.read_csv(servicer_run / "timeseries.csv")
    want = ["x0", "y0", "z0", "qx0", "qy0", "qz0", "qw0", "roll0", "pitch0", "yaw0",
            "vx0", "vy0", "vz0", "wx0", "wy0", "wz0", "Px", "Py", "Pz", "Lx", "Ly", "Lz"]
    assert list(csv.columns[-len(want):]) == want and "s7" in csv.columns
    assert all(csv[c].dtype == float for c in want)
    quat = csv[["qx0", "qy0", "qz0", "qw0"]].to_numpy()
    np.testing.assert_allclose(np.linalg.norm(quat, axis=1), 1.0, atol=1e-9)
    for k in (0, len(csv) // 2, len(csv) - 1):
        r, p, y = csv.loc[k, ["roll0", "pitch0", "yaw0"]]
        np.testing.assert_allclose(_rot_rpy(r, p, y), _rot_quat(*quat[k]), atol=1e-8)
    h = csv[["Px", "Py", "Pz", "Lx", "Ly", "Lz"]].to_numpy()
    assert np.abs(h).max() < 1e-9          # zero momentum, conserved (the recoil)
    # the quaternion's rotation angle from the start (2 acos |<q0, q>|)
    angle = 2 * np.arccos(np.clip(np.abs(quat @ quat[0]), 0, 1))
    assert angle.max() > 1e-3              # the base did turn: the test means something
    m = json.loads((servicer_run / "metrics.json").read_text())
    assert m["base_attitude_peak"] == pytest.approx(angle.max(), rel=1e-6, abs=1e-9)
    assert m["base_attitude_peak_deg"] == pytest.approx(np.degrees(m["base_attitude_peak"]))
    assert m["momentum_drift_linear"] < 1e-9 and m["momentum_drift_angular"] < 1e-9
    assert (servicer_run / "base.png").stat().st_size > 10_000


def test_momentum_conserved_at_nonzero_momentum():
    """A free-floating servicer launched with a base velocity, joints at rest
    relative to it and driven by CTC: the linear momentum is the total mass
    times the centre of mass's velocity at the start and, with no external force, both
    momenta stay constant through the run (the integrator's drift only)."""
    import spacearm as sa

    robot = Robot.packaged("servicer_7dof")
    x0 = robot.state(robot.neutral(), np.r_[[0.02, -0.01, 0.03, 0.01, 0.02, -0.015],
                                          np.zeros(7)])
    ref = sa.SetPoint(q=0.2)
    r = sa.simulate(robot, sa.CTC(model=robot, kp=4.0, kd=4.0), ref, 0.5, 1e-3, x0=x0)
    assert r.success
    h = basemotion.momentum(robot, r.x)
    # rigid at the start: P = m (v + w x c), c the centre of mass (base at the origin)
    v, w = np.array([0.02, -0.01, 0.03]), np.array([0.01, 0.02, -0.015])
    c = robot.center_of_mass(robot.neutral())
    np.testing.assert_allclose(h[0, :3], robot.total_mass * (v + np.cross(w, c)), rtol=1e-12)
    assert np.abs(h[:, 3:]).max() > 1.0        # a real angular momentum about the origin
    np.testing.assert_allclose(h, np.broadcast_to(h[0], h.shape), rtol=0, atol=1e-9 *
                               np.abs(h).max())
    df = r.to_dataframe()                       # the same columns as the CSV
    np.testing.assert_allclose(df[["Px", "Py", "Pz", "Lx", "Ly", "Lz"]].to_numpy(), h)
    assert df.attrs["units"]["Lz"] == "kg m^2/s" and df.attrs["units"]["roll0"] == "rad"


def test_planar_base_columns(tmp_path, monkeypatch):
    """A planar base: its pose, rates and momentum columns; th0 is the yaw the
    metrics' peak attitude is taken from."""
    import pandas as pd

    monkeypatch.chdir(tmp_path)
    assert cli(["simulate", "--robot", "planar_3link", "--setpoint-deg", "20", "--t-final",
                "0.3", "--out", "o"]) == 0
    csv = pd.read_csv("o/timeseries.csv")
    assert list(csv.columns[-12:]) == ["x0", "y0", "th0", "xd0", "yd0", "thd0",
                                       "Px", "Py", "Pz", "Lx", "Ly", "Lz"]
    m = json.loads((tmp_path / "o" / "metrics.json").read_text())
    assert m["base_attitude_peak"] == pytest.approx(np.abs(csv.th0 - csv.th0[0]).max(),
                                                    rel=1e-6)
    assert np.abs(csv[["Px", "Py", "Lz"]].to_numpy()).max() < 1e-10
    fixed = tmp_path / "f"
    assert cli(["simulate", "--robot", "paper_2link", "--t-final", "0.1", "--out", str(fixed)]
               ) == 0
    assert not (fixed / "base.png").exists()    # a fixed base: no base columns, no figure
    assert pd.read_csv(fixed / "timeseries.csv").columns[-1] == "s2"


BASE_URDF = """<robot name="boxy">
  <link name="bus">
    <inertial><origin xyz="0.1 0 0"/><mass value="12"/>
      <inertia ixx="{ixx}" iyy="{iyy}" izz="{izz}" ixy="0" ixz="0" iyz="0"/></inertial>
    {geometry}
  </link>
  <joint name="j1" type="revolute"><parent link="bus"/><child link="l1"/>
    <origin xyz="0.5 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="10" velocity="2"/></joint>
  <link name="l1"><inertial><origin xyz="0.5 0 0"/><mass value="1"/>
    <inertia ixx="0.01" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial></link>
</robot>
"""


def test_the_gif_draws_the_base_to_scale(tmp_path):
    """The base box: from a uniform box's inertia (sides 0.6, 0.4, 0.2 m for
    12 kg: I_xx = m (b^2 + c^2) / 12 ...) at its centre of mass, or the URDF's
    collision box where given; its corners turn with the base."""
    from spacearm.animation import animate_run, base_box, box_corners

    a, b, c, m = 0.6, 0.4, 0.2, 12.0
    ixx, iyy, izz = m * (b * b + c * c) / 12, m * (a * a + c * c) / 12, m * (a * a + b * b) / 12
    f = tmp_path / "boxy.urdf"
    f.write_text(BASE_URDF.format(ixx=ixx, iyy=iyy, izz=izz, geometry=""))
    robot = Robot.from_urdf(f, "free")
    size, pose, where = base_box(robot)
    assert where == "inertia box"
    corners = box_corners(size, pose)
    np.testing.assert_allclose(np.ptp(corners, axis=0), [a, b, c], rtol=1e-9)
    np.testing.assert_allclose(corners.mean(axis=0), [0.1, 0, 0], atol=1e-12)
    f.write_text(BASE_URDF.format(ixx=ixx, iyy=iyy, izz=izz, geometry=(
        '<collision><origin xyz="0 0 0.05"/><geometry><box size="1 2 3"/></geometry>'
        '</collision>')))
    size, pose, where = base_box(Robot.from_urdf(f, "free"))
    assert where == "URDF box" and list(size) == [1.0, 2.0, 3.0] and pose[2, 3] == 0.05
    assert base_box(Robot.from_urdf(f, "fixed")) is None
    # the GIF of a planar run with the box (a run's last frame drawn)
    import spacearm as sa

    planar = Robot.from_urdf(f, "planar")
    r = sa.simulate(planar, sa.CTC(model=planar, kp=4.0, kd=4.0), sa.SetPoint(q=1.0), 0.2, 1e-3)
    from PIL import Image

    out = animate_run(r, tmp_path / "a.gif", frames=3)
    assert Image.open(out).n_frames == 3
