"""Loading URDFs: attributes, fixed-joint merging, limits, and one-line errors."""

from __future__ import annotations

import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from spacearm.models.robot import Robot, packaged_robots
from spacearm.models.urdf import URDFWarning
from spacearm.validation import SpacearmError

ROOT = Path(__file__).resolve().parents[1]

ARM = """<robot name="arm">
  <link name="base"><inertial><mass value="10"/>
    <inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>
  <link name="a"><inertial><origin xyz="0.5 0 0"/><mass value="2"/>
    <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.2" iyz="0" izz="0.2"/></inertial></link>
  <link name="b"><inertial><origin xyz="0.25 0 0"/><mass value="1"/>
    <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.05" iyz="0" izz="0.05"/></inertial></link>
  <link name="tool"><inertial><origin xyz="0.1 0 0"/><mass value="0.5"/>
    <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="a"/>
    <axis xyz="0 0 1"/><limit lower="-2" upper="2" effort="30" velocity="1"/></joint>
  <joint name="j2" type="REPLACE"><parent link="a"/><child link="b"/>
    <origin xyz="1 0 0" rpy="0 0 0.3"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="10" velocity="1"/></joint>
  <joint name="mount" type="fixed"><parent link="b"/><child link="tool"/>
    <origin xyz="0.5 0 0"/></joint>
</robot>"""


def arm(kind="revolute"):
    return ARM.replace("REPLACE", kind)


def test_attributes():
    r = Robot.from_urdf_string(arm(), base="free")
    assert (r.nq, r.nv, r.n_joints) == (9, 8, 2)
    assert r.joint_names == ("j1", "j2")
    assert r.link_names == ("base", "a", "b", "tool")
    assert r.parents == (None, "base", "a", "b")
    assert r.total_mass == pytest.approx(13.5)
    assert r.gravity.tolist() == [0.0, 0.0, 0.0]   # space by default
    lo, hi = r.joint_limits
    assert lo.tolist() == [-2, -1] and hi.tolist() == [2, 1]
    fixed = Robot.from_urdf_string(arm(), base="fixed")
    assert (fixed.nq, fixed.nv) == (2, 2)
    planar = Robot.from_urdf_string(arm(), base="planar")
    assert (planar.nq, planar.nv) == (5, 5) and planar.is_planar


def test_fixed_joint_merges_into_parent():
    """The tool, fixed to link b, moves with it: the same dynamics as b with
    the tool's mass added at 0.6 m (parallel-axis theorem by hand)."""
    merged = Robot.from_urdf_string(arm(), base="fixed")
    m_b, c_b, m_t, c_t = 1.0, 0.25, 0.5, 0.6
    m = m_b + m_t
    c = (m_b * c_b + m_t * c_t) / m
    izz = 0.05 + m_b * (c - c_b) ** 2 + 0.001 + m_t * (c_t - c) ** 2
    by_hand = arm().replace(
        '<origin xyz="0.25 0 0"/><mass value="1"/>',
        f'<origin xyz="{c!r} 0 0"/><mass value="{m!r}"/>'
    ).replace('iyy="0.05" iyz="0" izz="0.05"', f'iyy="{izz!r}" iyz="0" izz="{izz!r}"')
    by_hand = by_hand.replace('<link name="tool">', '<link name="unused">').replace(
        '<child link="tool"/>', '<child link="unused"/>')
    by_hand = by_hand.replace('<mass value="0.5"/>', '<mass value="0.0"/>').replace(
        'ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"',
        'ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"')
    ref = Robot.from_urdf_string(by_hand, base="fixed")
    q, v = np.array([0.4, -0.9]), np.array([0.7, -0.2])
    assert np.allclose(merged.mass_matrix(q), ref.mass_matrix(q), atol=1e-14)
    assert np.allclose(merged.bias_forces(q, v), ref.bias_forces(q, v), atol=1e-14)
    # the tool frame sits 0.5 m along b
    T = merged.frame_pose(q, "tool")
    Tb = merged.frame_pose(q, "b")
    assert np.allclose(T[:3, 3], Tb[:3, 3] + Tb[:3, 0] * 0.5)


def test_continuous_and_prismatic():
    r = Robot.from_urdf_string(arm("continuous"))
    assert np.isinf(r.joint_limits[1][1])
    p = Robot.from_urdf_string(arm("prismatic"))
    q = np.array([0.0, 0.3])
    T = p.frame_pose(q, "b")   # moved 0.3 m along its z axis
    assert np.allclose(T[:3, 3], [1.0, 0.0, 0.3])


def test_missing_limit_warns_and_loads_unlimited():
    text = arm().replace('<limit lower="-2" upper="2" effort="30" velocity="1"/>', "")
    with pytest.warns(URDFWarning, match="joint 'j1': no <limit>"):
        r = Robot.from_urdf_string(text)
    assert np.isinf(r.joint_limits[0][0])


def test_meshes_are_not_loaded(tmp_path):
    text = arm().replace('<link name="a">', '<link name="a"><visual><geometry>'
                         '<mesh filename="package://nowhere/a.stl"/></geometry></visual>')
    assert Robot.from_urdf_string(text).n_joints == 2


BAD = [
    (arm().replace('<mass value="2"/>', '<mass value="-2"/>'), "link 'a': expected a mass >= 0"),
    (arm().replace('<mass value="2"/>', '<mass value="abc"/>'), "not a valid URDF"),
    (arm().replace('<child link="b"/>', '<child link="zz"/>'), "joint 'j2': child link 'zz'"),
    (arm().replace('<child link="b"/>', '<child link="a"/>'), "link 'a': has two parent joints"),
    (arm().replace('<axis xyz="0 0 1"/><limit lower="-2"', '<axis xyz="0 0 0"/><limit lower="-2"'),
     "joint 'j1': axis"),
    (arm("floating"), "joint 'j2': a floating joint is supported only as the one joint "
     "from the root link"),
    (arm("planar"), "joint 'j2': a planar joint is supported only"),
    (arm("ball"), "Invalid joint type: ball"),
    (arm().replace('lower="-2" upper="2"', 'lower="2" upper="-2"'), "joint 'j1': limit"),
    (arm().replace('xyz="1 0 0" rpy="0 0 0.3"', 'xyz="nan 0 0" rpy="0 0 0.3"'),
     "joint 'j2': origin"),
    ("<robot name='x'><link name='a'/><link name='b'/></robot>", "expected one root link"),
    ("<robot", "not a valid URDF"),
    ("", "not a valid URDF"),
]


@pytest.mark.parametrize("text,match", BAD)
def test_malformed_urdf_is_one_line_naming_file(tmp_path, text, match):
    path = tmp_path / "bad.urdf"
    path.write_text(text)
    with pytest.raises(SpacearmError) as info:
        Robot.from_urdf(path, base="free")
    msg = str(info.value)
    assert "\n" not in msg
    assert msg.startswith(str(path))
    assert match in msg


def test_unreadable_file(tmp_path):
    with pytest.raises(SpacearmError, match="cannot read"):
        Robot.from_urdf(tmp_path / "missing.urdf")
    with pytest.raises(SpacearmError, match="base: expected one of"):
        Robot.from_urdf_string(arm(), base="wobbly")


def test_floating_base_needs_mass():
    text = arm().replace('<mass value="10"/>', '<mass value="0"/>')
    with pytest.raises(SpacearmError, match="link 'base': a free base needs a mass > 0"):
        Robot.from_urdf_string(text, base="free")


def test_packaged_robots_load_without_warnings():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sizes = {name: Robot.packaged(name, base="free").n_joints for name in packaged_robots()}
    assert sizes == {"dual_arm_servicer": 14, "paper_2link": 2, "planar_3link": 3,
                     "servicer_7dof": 7}
    dual = Robot.packaged("dual_arm_servicer", base="free")
    assert dual.parents[dual.link_names.index("right_shoulder_yaw_link")] == "base"
    assert 500.0 < dual.total_mass < 600.0


def test_packaged_urdfs_are_what_the_script_writes(tmp_path):
    sys.path.insert(0, str(ROOT / "scripts"))
    try:
        import make_robots
    finally:
        sys.path.pop(0)
    for name, make in make_robots.ROBOTS.items():
        assert packaged_robots()[name].read_text() == make(), name


def test_robot_info_cli(tmp_path):
    path = packaged_robots()["servicer_7dof"]
    out = subprocess.run([sys.executable, "-m", "spacearm", "robot", "info", str(path),
                          "--base", "free"], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "7 joints" in out.stdout and "520" in out.stdout and "base: free" in out.stdout
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot")
    out = subprocess.run([sys.executable, "-m", "spacearm", "robot", "info", str(bad)],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 2
    assert out.stderr.count("\n") == 1 and str(bad) in out.stderr


@pytest.mark.parametrize("where", ["element", "attribute"])
def test_an_external_entity_is_never_read(tmp_path, capsys, where):
    """XXE: a URDF declaring an external entity (a local file here, as
    ``file:///etc/passwd`` would be) used in an element's text or in an
    attribute is refused with one line naming the file; the file's contents
    appear nowhere, neither in the output nor in a robot."""
    from hostile import cli, one_line

    secret = tmp_path / "secret.txt"
    secret.write_text("TOP-SECRET-4711")
    use = ('<link name="a"/><material name="m"><texture filename="x"/>&x;</material>'
           if where == "element" else '<link name="&x;"/>')
    evil = tmp_path / "evil.urdf"
    evil.write_text(f'<?xml version="1.0"?>\n<!DOCTYPE robot [<!ENTITY x SYSTEM '
                    f'"file://{secret}">]>\n<robot name="r">{use}</robot>\n')
    assert cli(["robot", "info", str(evil)]) == 2
    out, err = capsys.readouterr()
    assert len(err.strip().splitlines()) == 1 and "evil.urdf" in err
    assert "TOP-SECRET" not in out + err
    assert "entity" in one_line(err).lower()
