"""URDF as the field writes it: CAD inertias, tags the dynamics never read,
floating and planar joints, massless links, mimic joints (independent and
coupled).

The coupled mimic joints are checked against the independent model with the
constraint eliminated by hand (M_c = G^T M G, b_c = G^T b, J_c = J G) and, in
time, against SciPy's integration of the reduced equations; Pinocchio's own
mimic support is the reference on the corpus (``test_robot_corpus.py``).
"""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import spacearm as sa
from spacearm.models.robot import Robot
from spacearm.models.urdf import CLAMP_RTOL, URDFWarning
from spacearm.validation import SpacearmError


def _inertial(m=1.0, ixx=0.01, iyy=0.01, izz=0.01, x=0.1):
    return (f'<inertial><origin xyz="{x} 0 0"/><mass value="{m}"/><inertia ixx="{ixx}" '
            f'ixy="0" ixz="0" iyy="{iyy}" iyz="0" izz="{izz}"/></inertial>')


def gripper(extra_links="", extra_joints="", mimic='<mimic joint="finger_l" '
            'multiplier="-1.5" offset="0.01"/>', root_inertial=True, name='name="gripper"'):
    """A 2-DOF arm with a two-finger gripper, one finger mimicking the other."""
    base = _inertial(10.0, 1.0, 1.2, 0.9, 0.0) if root_inertial else ""
    return f"""<robot {name}>
  <link name="base">{base}</link>
  <link name="upper">{_inertial(2.0, 0.01, 0.2, 0.2, 0.5)}</link>
  <link name="fore">{_inertial(1.0, 0.01, 0.05, 0.05, 0.25)}</link>
  <link name="finger_l_link">{_inertial(0.1, 1e-4, 2e-4, 2e-4, 0.02)}</link>
  <link name="finger_r_link">{_inertial(0.1, 1e-4, 2e-4, 2e-4, 0.02)}</link>
  {extra_links}
  <joint name="shoulder" type="revolute"><parent link="base"/><child link="upper"/>
    <axis xyz="0 1 0"/><limit lower="-2" upper="2" effort="30" velocity="1"/></joint>
  <joint name="elbow" type="revolute"><parent link="upper"/><child link="fore"/>
    <origin xyz="1 0 0" rpy="0.2 0 0.3"/><axis xyz="0 0 1"/>
    <limit lower="-2" upper="2" effort="10" velocity="1"/></joint>
  <joint name="finger_l" type="prismatic"><parent link="fore"/><child link="finger_l_link"/>
    <origin xyz="0.5 0.02 0"/><axis xyz="0 1 0"/>
    <limit lower="0" upper="0.04" effort="5" velocity="0.1"/></joint>
  <joint name="finger_r" type="revolute"><parent link="fore"/><child link="finger_r_link"/>
    <origin xyz="0.5 -0.02 0" rpy="0 0.4 0"/><axis xyz="1 0 1"/>
    <limit lower="-1" upper="1" effort="5" velocity="0.1"/>{mimic}</joint>
  {extra_joints}
</robot>"""


def _quiet(text, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", URDFWarning)
        return Robot.from_urdf_string(text, **kw)


# ------------------------------------------------------------------ inertias

def test_rounding_negative_moments_are_clamped_silently():
    text = gripper().replace('ixx="0.01" ixy="0" ixz="0" iyy="0.2"',
                             'ixx="-2.5e-22" ixy="0" ixz="0" iyy="0.2"', 1)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        r = Robot.from_urdf_string(text, mimic="couple", base="free")
    assert r.warnings == ()
    # a negative moment beyond the tolerance is not rounding: warned
    big = -10 * CLAMP_RTOL * 0.2
    text = gripper().replace('ixx="0.01" ixy="0" ixz="0" iyy="0.2"',
                             f'ixx="{big}" ixy="0" ixz="0" iyy="0.2"', 1)
    with pytest.warns(URDFWarning, match="link 'upper': inertia is not physical"):
        Robot.from_urdf_string(text, mimic="couple")


def test_triangle_violations_load_with_a_warning_and_strict_refuses():
    # a camera link of a real robot: [8.7e-06, 6.7e-04, 1.37e-03] misses A + B >= C
    cam = ('<link name="camera"><inertial><mass value="0.05"/><inertia ixx="8.7e-06" ixy="0" '
           'ixz="0" iyy="6.7e-04" iyz="0" izz="1.37e-03"/></inertial></link>')
    mount = ('<joint name="cam_mount" type="fixed"><parent link="fore"/><child link="camera"/>'
             '<origin xyz="0.3 0 0.05"/></joint>')
    text = gripper(cam, mount)
    with pytest.warns(URDFWarning) as record:
        r = Robot.from_urdf_string(text, mimic="couple")
    msgs = [str(w.message) for w in record]
    hit = [m for m in msgs if "link 'camera'" in m]
    assert len(hit) == 1 and "8.7e-06" in hit[0] and "0.00137" in hit[0]
    assert any("camera" in w for w in r.warnings)
    assert np.all(np.linalg.eigvalsh(r.mass_matrix(np.zeros(r.nq))) > 0)
    with pytest.raises(SpacearmError, match="link 'camera': inertia is not physical"):
        Robot.from_urdf_string(text, strict=True, mimic="couple")


def test_a_massless_leaf_on_a_movable_joint_is_a_singular_mass_matrix():
    leaf = '<link name="flag"/>'
    fixed = ('<joint name="flag_mount" type="fixed"><parent link="fore"/><child link="flag"/>'
             '</joint>')
    assert _quiet(gripper(leaf, fixed)).n_joints == 4
    moving = ('<joint name="flag_joint" type="revolute"><parent link="fore"/>'
              '<child link="flag"/><axis xyz="0 0 1"/>'
              '<limit lower="-1" upper="1" effort="1" velocity="1"/></joint>')
    with pytest.raises(SpacearmError, match="joint 'flag_joint': moves no inertia") as info:
        _quiet(gripper(leaf, moving), base="free")
    assert "\n" not in str(info.value)
    # a point mass on the axis of its own joint: the joint turns no inertia either
    point = '<link name="flag"><inertial><mass value="0.1"/></inertial></link>'
    with pytest.raises(SpacearmError, match="joint 'flag_joint': moves no inertia"):
        _quiet(gripper(point, moving))


def test_root_with_an_inertial_and_a_massless_world_root_both_load():
    world = '<link name="world"/>'
    weld = '<joint name="weld" type="fixed"><parent link="world"/><child link="base"/></joint>'
    for text in (gripper(), gripper(world, weld)):
        for base in ("fixed", "free"):
            r = _quiet(text, base=base, mimic="couple")
            assert r.n_joints == 3
    # a massless root on a free base: no body carries the arm
    with pytest.raises(SpacearmError, match="a free base needs a mass > 0"):
        _quiet(gripper(root_inertial=False), base="free")


# ---------------------------------------------------- tags the dynamics never read

def test_tags_the_dynamics_never_read_cannot_fail_a_file():
    junk_links = """
  <material name="blue"><color rgba="0 0 1 1"/><texture/></material>
  <transmission name="old" type="SimpleTransmission"><joint>shoulder</joint>
    <actuator>motor</actuator><mechanicalReduction>50</mechanicalReduction></transmission>
  <gazebo reference="upper"><material>Gazebo/Blue</material><sensor name="s" type="camera"/>
  </gazebo>
  <gazebo><plugin name="x" filename="libx.so"/></gazebo>
  <sensor name="imu" update_rate="100"><parent link="base"/></sensor>
  <link name="deco"><visual><geometry><mesh filename="package://nowhere/a.dae"/></geometry>
    <material name="m"><texture/></material></visual>
    <collision><geometry><mesh filename="../meshes/missing.stl"/></geometry></collision>
    <inertial><mass value="0.2"/><inertia ixx="1e-3" ixy="0" ixz="0" iyy="1e-3" iyz="0"
    izz="1e-3"/></inertial></link>"""
    joint = ('<joint name="deco_mount" type="fixed"><parent link="fore"/><child link="deco"/>'
             '<dynamics damping="0.1"/><calibration rising="0"/>'
             '<safety_controller k_velocity="1"/></joint>')
    clean = _quiet(gripper(), mimic="couple")
    with pytest.warns(URDFWarning) as record:
        r = Robot.from_urdf_string(gripper(junk_links, joint, name=""), mimic="couple",
                                   source="/some/where/my_arm.urdf")
    skipped = [str(w.message) for w in record if "skipped" in str(w.message)]
    assert skipped == ["/some/where/my_arm.urdf: skipped 2 <gazebo>, 1 <sensor>, "
                       "1 <transmission> (not used by the dynamics)"]
    assert r.name == "my_arm"          # a robot without a name
    assert r.total_mass == pytest.approx(clean.total_mass + 0.2)


# --------------------------------------------------------- floating and planar

def _on_a_joint(kind, extra=""):
    world = '<link name="world"/>'
    joint = (f'<joint name="root_joint" type="{kind}"><parent link="world"/>'
             f'<child link="base"/>{extra}</joint>')
    return gripper(world, joint)


def test_a_floating_root_joint_is_the_free_base():
    r = _quiet(_on_a_joint("floating"), mimic="couple")
    ref = _quiet(gripper(), base="free", mimic="couple")
    assert r.base == "free" and r.tree.root_joint == "root_joint"
    assert (r.nq, r.nv, r.joint_names) == (ref.nq, ref.nv, ref.joint_names)
    q = ref.neutral()
    q[:7] = [0.1, -0.2, 0.3, 0.1, 0.2, -0.3, 0.9]
    q[3:7] /= np.linalg.norm(q[3:7])
    q[7:] = [0.3, -0.4, 0.02]
    assert np.allclose(r.mass_matrix(q), ref.mass_matrix(q), rtol=0, atol=1e-14)
    # asked for explicitly, another base replaces it (the fixed-base model)
    fixed = _quiet(_on_a_joint("floating"), base="fixed", mimic="couple")
    assert fixed.base == "fixed" and fixed.nq == 3
    assert r.fixed_base_model().base == "fixed"


def test_a_planar_root_joint_is_the_planar_base():
    r = _quiet(_on_a_joint("planar", '<axis xyz="0 0 1"/>'), mimic="couple")
    assert r.base == "planar" and (r.nq, r.nv) == (6, 6)
    with pytest.raises(SpacearmError, match="joint 'root_joint': a planar root joint must "
                       "move in the x-y plane"):
        _quiet(_on_a_joint("planar", '<axis xyz="1 0 0"/>'))


def test_floating_or_planar_elsewhere_is_one_line_naming_the_joint():
    for kind in ("floating", "planar"):
        text = gripper().replace('name="elbow" type="revolute"', f'name="elbow" type="{kind}"')
        with pytest.raises(SpacearmError, match=f"joint 'elbow': a {kind} joint is supported "
                           "only as the one joint from the root link") as info:
            _quiet(text)
        assert "\n" not in str(info.value)


# ------------------------------------------------------------------- mimic joints

def test_mimic_joints_load_independent_by_default_with_a_warning():
    with pytest.warns(URDFWarning, match=r"1 mimic joint\(s\) loaded as independent joints: "
                      r"finger_r \(mimics finger_l\)"):
        r = Robot.from_urdf_string(gripper())
    assert r.n_joints == 4 and not r.coupled and r.backend.name == "spatial tree"
    with pytest.raises(SpacearmError, match="mimic: expected one of independent, couple"):
        Robot.from_urdf_string(gripper(), mimic="glue")


def _elimination(robot, full):
    """G of the coupling, by hand from the URDF's numbers (k = -1.5, b = 0.01)."""
    nb = robot.n_base
    G = np.zeros((full.nv, robot.nv))
    G[:nb + 3, :nb + 3] = np.eye(nb + 3)
    G[nb + 3, nb + 2] = -1.5
    b = np.zeros(full.nq)
    b[-1] = 0.01
    return G, b


@pytest.mark.parametrize("base", ["fixed", "planar", "free"])
def test_coupled_mimic_is_the_independent_model_with_the_constraint_eliminated(base, rng):
    gravity = (0.3, -0.2, -9.81) if base == "fixed" else (0.0, 0.0, 0.0)
    r = Robot.from_urdf_string(gripper(), base=base, mimic="couple", gravity=gravity)
    full = _quiet(gripper(), base=base, gravity=gravity)
    assert r.coupled and r.backend.name == "coupled tree"
    assert r.joint_names == ("shoulder", "elbow", "finger_l") and r.n_joints == 3
    assert (r.nq, r.nv) == (full.nq - 1, full.nv - 1)
    assert r.effort.tolist() == [30, 10, 5]
    G, b = _elimination(r, full)
    for _ in range(3):
        q = r.neutral()
        q[r.nq - 3:] = rng.uniform(-1, 1, 3)
        if base == "free":
            q[:3] = rng.normal(size=3)
            quat = rng.normal(size=4)
            q[3:7] = quat / np.linalg.norm(quat)
        qf = np.concatenate([q[:full.nq - 4], G[full.n_base:, full.n_base:] @ q[r.nq - 3:]])
        qf += b
        v, a, tau = (rng.normal(size=r.nv) for _ in range(3))
        M = G.T @ full.mass_matrix(qf) @ G
        bias = G.T @ full.bias_forces(qf, G @ v)
        assert np.allclose(r.mass_matrix(q), M, rtol=1e-13, atol=1e-13)
        assert np.allclose(r.bias_forces(q, v), bias, rtol=1e-12, atol=1e-12)
        assert np.allclose(r.inverse_dynamics(q, v, a), M @ a + bias, rtol=1e-12, atol=1e-12)
        assert np.allclose(r.forward_dynamics(q, v, tau), np.linalg.solve(M, tau - bias),
                           rtol=1e-10, atol=1e-10)
        assert np.allclose(r.jacobian(q, "finger_r_link"),
                           full.jacobian(qf, "finger_r_link") @ G, rtol=1e-13, atol=1e-13)
        assert np.allclose(r.frame_pose(q, "finger_r_link"), full.frame_pose(qf, "finger_r_link"))
        assert r.energy(q, v) == pytest.approx(full.energy(qf, G @ v), rel=1e-13)
        assert np.allclose(r.center_of_mass(q), full.center_of_mass(qf))
        C = r.coriolis_matrix(q, v)   # Christoffel: M' - 2C skew (M' along v, by differences)
        h = 1e-6
        dq = q.copy()
        dq[r.nq - 3:] += h * v[r.nv - 3:]
        if base == "fixed":
            Md = (r.mass_matrix(dq) - r.mass_matrix(q)) / h
            S = Md - 2 * C
            assert np.max(np.abs(S + S.T)) < 1e-4
        # the controller's joint-space model: M a + C qd + g (fixed), H* a + C* qd (floating)
        n = r.n_joints
        qj, qd, aj = q[r.nq - n:], v[r.nv - n:], a[r.nv - n:]
        if base == "fixed":
            assert np.allclose(r.model_torque(qj, qd, aj), M @ aj + r.bias_forces(q, qd),
                               rtol=1e-12, atol=1e-12)
        else:
            Hs, cs = r.generalized_dynamics(q, qd)
            assert np.allclose(r.model_torque(qj, qd, aj), Hs @ aj + cs, rtol=1e-10,
                               atol=1e-10)


def test_coupled_rk4_follows_scipy_on_the_reduced_equations():
    r = Robot.from_urdf_string(gripper(), base="fixed", mimic="couple", gravity=(0, 0, -9.81))
    q0, v0, tau = np.array([0.3, -0.5, 0.01]), np.array([0.2, 0.1, -0.05]), np.zeros(3)

    def f(t, y):
        return np.concatenate([y[3:], r.forward_dynamics(y[:3], y[3:], tau)])

    ref = solve_ivp(f, (0.0, 0.2), np.concatenate([q0, v0]), rtol=1e-12, atol=1e-12).y[:, -1]
    q, v = r.step(q0, v0, tau, 1e-3, 200)
    assert np.allclose(np.concatenate([q, v]), ref, rtol=0, atol=1e-9)


def test_a_coupled_gripper_on_a_free_flyer_runs_in_the_compiled_loop():
    """CTC holding the exact coupled model tracks to the zero-order hold's
    error; nothing external acts, so the momentum stays zero."""
    r = Robot.from_urdf_string(gripper(), base="free", mimic="couple")
    traj = sa.Sine(offset=(0.2, -0.3, 0.01), amplitude=(0.2, 0.3, 0.005), period=2.0,
                   phase=0.0)
    res = sa.simulate(r, sa.CTC(model=r, kp=25.0, kd=10.0), traj, 1.0, dt=1e-3,
                      start="reference")
    assert res.success, res.message
    assert res.q.shape[1] == 3
    assert np.max(np.abs(res.e)) < 1e-3
    P, L = r.momentum(res.x[-1, :r.nq], res.x[-1, r.nq:])
    assert np.max(np.abs(np.concatenate([P, L]))) < 1e-9
    assert np.max(np.abs(res.x[:, :3])) > 1e-5   # the base recoiled
    # on a fixed base under gravity (the same compiled kernel: the bundles' types)
    r = Robot.from_urdf_string(gripper(), base="fixed", mimic="couple", gravity=(0, 0, -9.81))
    res = sa.simulate(r, sa.CTC(model=r, kp=25.0, kd=10.0), traj, 1.0, dt=1e-3,
                      start="reference")
    assert res.success and np.max(np.abs(res.e)) < 1e-3
    # (a model torque off by gravity would leave kp e = 20 N m: errors of ~1 rad)
    q = res.q[500]
    assert np.max(np.abs(r.gravity_forces(q))) > 10.0
    assert np.allclose(r.model_torque(q, np.zeros(3), np.zeros(3)), r.gravity_forces(q),
                       rtol=1e-12, atol=1e-12)


def test_mimic_chains_and_bad_targets():
    chain = gripper().replace(
        '<mimic joint="finger_l" multiplier="-1.5" offset="0.01"/>',
        '<mimic joint="elbow" multiplier="2"/>').replace(
        '<limit lower="0" upper="0.04" effort="5" velocity="0.1"/>',
        '<limit lower="0" upper="0.04" effort="5" velocity="0.1"/>'
        '<mimic joint="finger_r" multiplier="0.5" offset="0.1"/>')
    r = Robot.from_urdf_string(chain, mimic="couple")
    assert r.joint_names == ("shoulder", "elbow")
    G = r.tree.mimic.G   # finger_l = 0.5 * (2 elbow) + 0.1
    i = r.tree.joint_names.index("finger_l")
    assert G[i].tolist() == [0.0, 1.0] and r.tree.mimic.offset[i] == pytest.approx(0.1)
    bad = gripper(mimic='<mimic joint="nothing"/>')
    with pytest.raises(SpacearmError, match="joint 'finger_r': mimics 'nothing'"):
        Robot.from_urdf_string(bad, mimic="couple")
    assert _quiet(bad).n_joints == 4   # independent: the tag is only reported


# ------------------------------------------------------------------------- CLI

def test_robot_info_prints_the_warnings_and_writes_json(tmp_path, capsys):
    import json

    from hostile import cli

    cam = ('<link name="camera"><inertial><mass value="0.05"/><inertia ixx="8.7e-06" ixy="0" '
           'ixz="0" iyy="6.7e-04" iyz="0" izz="1.37e-03"/></inertial></link>'
           '<gazebo reference="camera"><sensor name="c" type="camera"/></gazebo>')
    mount = ('<joint name="cam_mount" type="fixed"><parent link="fore"/><child link="camera"/>'
             '</joint>')
    path = tmp_path / "gripper.urdf"
    path.write_text(_on_a_joint("floating").replace("</robot>", f"{cam}{mount}</robot>"))
    assert cli(["robot", "info", str(path)]) == 0
    out, err = capsys.readouterr()
    assert "base: free (the file's root joint 'root_joint'); 4 joints" in out
    assert "finger_r (revolute, axis 0.707 0 0.707) mimics finger_l (x -1.5 + 0.01, " \
           "loaded independent)" in out
    warned = err.strip().splitlines()
    assert len(warned) == 3 and all(w.startswith("spacearm: warning: ") for w in warned)
    assert any("skipped 1 <gazebo>" in w for w in warned)
    assert any("link 'camera': inertia is not physical" in w for w in warned)
    assert any("mimic joint(s) loaded as independent joints: finger_r" in w for w in warned)
    assert cli(["robot", "info", str(path), "--mimic", "couple", "--json"]) == 0
    out, err = capsys.readouterr()
    doc = json.loads(out)
    assert doc["base"] == "free" and doc["base_from_file"] == "root_joint"
    assert doc["n_joints"] == 3 and doc["joint_names"] == ["shoulder", "elbow", "finger_l"]
    finger = next(j for j in doc["joints"] if j["name"] == "finger_r")
    assert finger["mimic"] == {"joint": "finger_l", "multiplier": -1.5, "offset": 0.01,
                               "coupled": True} and finger["actuated"] is False
    assert len(doc["warnings"]) == 2   # the inertia and the skipped tags
    assert cli(["robot", "info", str(path), "--strict"]) == 2
    out, err = capsys.readouterr()
    assert "link 'camera': inertia is not physical" in err.strip().splitlines()[-1]


def test_a_coupled_robot_scales_and_welds_as_its_independent_joints():
    r = Robot.from_urdf_string(gripper(), base="free", mimic="couple")
    heavy = r.scaled(mass_scale=(1.0, 1.0, 2.0))   # the finger pair (finger_l's factor)
    moving = r.total_mass - r.tree.link_mass[0]
    assert heavy.total_mass == pytest.approx(r.total_mass + 0.2)
    assert moving == pytest.approx(3.2)
    assert heavy.coupled and heavy.n_joints == 3
    fixed = heavy.fixed_base_model()
    assert fixed.base == "fixed" and fixed.coupled and fixed.total_mass == heavy.total_mass
