"""The 3-D target (mission/target.py): torque-free tumble against the
Euler-Poinsot solution, invariants, the TOML table and the URDF link.

The reference is the closed-form solution of Euler's equations in Jacobi
elliptic functions (Landau & Lifshitz, Mechanics, section 37), evaluated with
scipy.special.ellipj / ellipk / ellipkinc: for principal moments I1 < I2 < I3,
energy E and momentum L with L^2 > 2 E I2,

    w1 = A1 cn(tau), w2 = A2 sn(tau), w3 = A3 dn(tau),   tau = lam (t + t0),
    A1^2 = (2E I3 - L^2) / (I1 (I3 - I1)),  A2^2 = (2E I3 - L^2) / (I2 (I3 - I2)),
    A3^2 = (L^2 - 2E I1) / (I3 (I3 - I1)),  lam^2 = (I3 - I2)(L^2 - 2E I1) / (I1 I2 I3),
    k^2 = (I2 - I1)(2E I3 - L^2) / ((I3 - I2)(L^2 - 2E I1)).

w2 = A2 sn changes sign every 2 K(k) / lam: the flip of the intermediate axis.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from scipy.special import ellipj, ellipk, ellipkinc

from spacearm.mission.target import Fixture, Target, load_target, target_from_table
from spacearm.scenarios.schema import ScenarioError

MOMENTS = np.array([100.0, 150.0, 220.0])                 # principal [kg m^2]
AXES = Rotation.from_rotvec([0.3, -0.5, 0.8]).as_matrix()  # principal axes in the body frame


def euler_poinsot(moments, w0, t):
    """The analytic body rate (principal axes) from w0 (w0[2] > 0, L^2 > 2 E I2)."""
    I1, I2, I3 = moments
    L2 = float(np.sum((moments * w0) ** 2))
    E2 = float(np.sum(moments * w0 * w0))
    assert L2 > E2 * I2 and w0[2] > 0
    lam = np.sqrt((I3 - I2) * (L2 - E2 * I1) / (I1 * I2 * I3))
    m = (I2 - I1) * (E2 * I3 - L2) / ((I3 - I2) * (L2 - E2 * I1))
    A = np.sqrt([(E2 * I3 - L2) / (I1 * (I3 - I1)), (E2 * I3 - L2) / (I2 * (I3 - I2)),
                 (L2 - E2 * I1) / (I3 * (I3 - I1))])
    # the initial phase: the Jacobi amplitude of (sn, cn) = (w2/A2, w1/A1)
    phi0 = np.arctan2(w0[1] / A[1], w0[0] / A[0])
    tau0 = ellipkinc(phi0, m)
    sn, cn, dn, _ = ellipj(lam * t + tau0, m)
    return np.stack([A[0] * cn, A[1] * sn, A[2] * dn], axis=-1), lam, m


def tumbling(w_principal, com=(0.1, -0.05, 0.2)):
    inertia = AXES @ np.diag(MOMENTS) @ AXES.T     # not diagonal in the body frame
    return Target(mass=300.0, inertia=inertia, com=com, position=(3.0, 1.0, -0.5),
                  velocity=(-0.01, 0.02, 0.005),
                  attitude=Rotation.from_rotvec([0.2, 0.4, -0.1]).as_quat(),
                  rate=AXES @ np.asarray(w_principal))


def check_against_analytic(w_principal, dt=0.5, duration=1000.0):
    target = tumbling(w_principal)
    t = np.arange(0.0, duration + 0.5 * dt, dt)
    run = target.propagate(t)
    w_true, lam, m = euler_poinsot(MOMENTS, np.asarray(w_principal), t)
    w = run.rate @ AXES                            # body -> principal axes
    rel = np.linalg.norm(w - w_true, axis=1) / np.linalg.norm(w_true, axis=1)
    E = target.kinetic_energy(run.rate)
    L = target.angular_momentum(run.quat, run.rate)
    return run, rel, E, L, lam, m


def test_major_axis_tumble_matches_euler_poinsot():
    """An asymmetric body spinning near its major axis, started at a generic
    phase, over 1000 s."""
    w0 = euler_poinsot(MOMENTS, np.array([0.02, 0.0, 0.05]), np.array([7.3]))[0][0]
    run, rel, E, L, _, m = check_against_analytic(w0)
    assert 0.05 < m < 0.95
    assert rel.max() < 1e-9
    assert np.max(np.abs(E / E[0] - 1.0)) < 1e-12
    assert np.max(np.linalg.norm(L - L[0], axis=1)) / np.linalg.norm(L[0]) < 1e-12
    # the centre of mass drifts in a straight line, the quaternion stays unit
    assert np.allclose(run.com[-1], run.com[0] + 1000.0 * run.velocity, rtol=0, atol=1e-12)
    assert np.max(np.abs(np.linalg.norm(run.quat, axis=1) - 1.0)) < 1e-14


def test_intermediate_axis_flips_with_the_analytic_period():
    """Near the intermediate axis (Dzhanibekov): w2 reverses every 2 K(k) / lam."""
    w0 = np.array([0.0, 0.2, 0.01])
    run, rel, E, L, lam, m = check_against_analytic(w0, dt=0.05)
    assert m > 0.99                                 # close to the separatrix
    assert rel.max() < 1e-9
    assert np.max(np.abs(E / E[0] - 1.0)) < 1e-12
    assert np.max(np.linalg.norm(L - L[0], axis=1)) / np.linalg.norm(L[0]) < 1e-12
    w2 = (run.rate @ AXES)[:, 1]
    k = np.nonzero(np.sign(w2[1:]) != np.sign(w2[:-1]))[0]
    crossings = run.t[k] - w2[k] * (run.t[k + 1] - run.t[k]) / (w2[k + 1] - w2[k])
    assert len(crossings) >= 8                      # the body flips, again and again
    period = np.diff(crossings)
    analytic = 2.0 * ellipk(m) / lam
    assert np.max(np.abs(period / analytic - 1.0)) < 1e-6
    # the flip turns the intermediate axis over in the world: the body's axis 2
    # points along L at the start and against it half a period later
    axis2 = Rotation.from_quat(run.quat).apply(np.tile(AXES[:, 1], (len(run.t), 1)))
    cos = axis2 @ (L[0] / np.linalg.norm(L[0]))
    assert cos.max() > 0.99 and cos.min() < -0.99


def test_fixture_motion_is_the_rigid_body_field():
    f = Fixture("handle", (0.9, 0.1, 0.3), Rotation.from_rotvec([0, 0.5, 0]).as_matrix())
    target = Target(mass=300.0, inertia=np.diag(MOMENTS), com=(0.1, 0.0, 0.0),
                    rate=(0.01, 0.03, 0.05), velocity=(0.0, 0.01, 0.0), fixtures=(f,))
    h = 1e-3
    pos, vel, frame = target.fixture_motion(*target.state_at(5.0))
    p_m = target.fixture_motion(*target.state_at(5.0 - h))[0]
    p_p = target.fixture_motion(*target.state_at(5.0 + h))[0]
    assert np.allclose(vel, (p_p - p_m) / (2 * h), rtol=0, atol=1e-9)
    assert np.allclose(frame.T @ frame, np.eye(3), atol=1e-12)
    assert np.allclose(f.approach, -f.rotation[:, 0])


# ---------------------------------------------------------------- the table

TABLE = {
    "mass": 300.0, "inertia": [120.0, 180.0, 250.0], "products": [5.0, -3.0, 2.0],
    "inertia_rpy_deg": [10.0, 0.0, 30.0], "com": [0.0, 0.05, 0.0],
    "position": [2.0, 0.0, 0.5], "velocity": [-0.01, 0.0, 0.0],
    "attitude_rpy_deg": [0.0, 0.0, 90.0], "rate_deg_s": [1.0, 2.0, 2.0],
    "fixture": [{"name": "bar", "position": [0.75, 0.0, 0.0], "length": 0.4},
                {"name": "ring", "position": [0.0, 0.0, -0.9], "rpy_deg": [0, 90, 0],
                 "shape": "cylinder", "radius": 0.3, "length": 0.1}],
}


def test_table_builds_the_target():
    t = target_from_table(TABLE, "t.toml")
    assert t.mass == 300.0 and [f.name for f in t.fixtures] == ["bar", "ring"]
    assert t.fixtures[1].shape == "cylinder" and t.fixtures[1].radius == 0.3
    # the inertia is the rotated tensor: its invariants are those of the table's
    I0 = np.array([[120.0, 5.0, -3.0], [5.0, 180.0, 2.0], [-3.0, 2.0, 250.0]])
    assert np.allclose(np.linalg.eigvalsh(t.inertia), np.linalg.eigvalsh(I0), atol=1e-10)
    assert not np.allclose(t.inertia, I0)
    assert np.allclose(t.rate, np.radians([1.0, 2.0, 2.0]))
    assert np.allclose(Rotation.from_quat(t.attitude).apply([1, 0, 0]), [0, 1, 0], atol=1e-12)
    world = target_from_table({**TABLE, "rate_frame": "world"}, "t.toml")
    assert np.allclose(Rotation.from_quat(world.attitude).apply(world.rate),
                       np.radians([1.0, 2.0, 2.0]))


@pytest.mark.parametrize("change, message", [
    ({"mass": -1.0}, "[target] mass"),
    ({"mass": None}, "[target] mass: required"),
    ({"inertia": [1.0, 1.0, 5.0]}, "[target] inertia: not physical"),
    ({"inertia": [1.0, 2.0]}, "[target] inertia: expected 3 numbers"),
    ({"colour": "red"}, "[target] unknown key 'colour'"),
    ({"rate_frame": "orbit"}, "[target] rate_frame: expected one of body, world"),
    ({"attitude_quat": [0, 0, 0, 1]}, "[target] attitude_quat: give attitude_rpy_deg"),
    ({"link": "x"}, "[target] link: needs urdf"),
    ({"fixture": [{"position": [0, 0, 0], "shape": "cone"}]},
     "[target.fixture[0]] shape: expected one of bar, cylinder"),
    ({"fixture": [{"name": "a"}]}, "[target.fixture[0]] position: required"),
    ({"fixture": [{"position": [0, 0, 0], "radius": 0}]}, "[target.fixture[0]] radius"),
    ({"fixture": "handle"}, "[target] fixture: expected [[target.fixture]] tables"),
])
def test_table_errors_are_one_line_naming_the_key(change, message):
    table = {k: v for k, v in {**TABLE, **change}.items() if v is not None}
    with pytest.raises(ScenarioError) as exc:
        target_from_table(table, "t.toml")
    text = str(exc.value)
    assert text.startswith("t.toml: ") and message in text and "\n" not in text


URDF = """<robot name="debris">
  <link name="stage">
    <inertial><origin xyz="0 0 0.1" rpy="0 0 0.3"/><mass value="280"/>
      <inertia ixx="120" ixy="0" ixz="0" iyy="200" iyz="0" izz="240"/></inertial>
  </link>
  <link name="fixture_handle">
    <inertial><mass value="20"/>
      <inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.01"/></inertial>
    <collision><geometry><box size="0.04 0.03 0.5"/></geometry></collision>
  </link>
  <joint name="mount" type="fixed"><parent link="stage"/><child link="fixture_handle"/>
    <origin xyz="0.8 0 0" rpy="0 0 0"/></joint>
</robot>"""


def test_urdf_link_with_a_fixture(tmp_path):
    path = tmp_path / "debris.urdf"
    path.write_text(URDF)
    toml = tmp_path / "t.toml"
    toml.write_text('[target]\nurdf = "debris.urdf"\nrate_deg_s = [0, 0, 3]\n')
    t = load_target(toml)
    assert t.mass == pytest.approx(300.0) and t.name == "stage"
    # the merged centre of mass and the parallel-axis theorem
    com = (280 * np.array([0, 0, 0.1]) + 20 * np.array([0.8, 0, 0])) / 300
    assert np.allclose(t.com, com)
    f = t.fixture("fixture_handle")
    assert f.shape == "bar" and f.length == pytest.approx(0.5) and f.radius == pytest.approx(0.02)
    assert np.allclose(f.position, [0.8, 0, 0])
    d1, d2 = np.array([0, 0, 0.1]) - com, np.array([0.8, 0, 0]) - com
    Rz = Rotation.from_rotvec([0, 0, 0.3]).as_matrix()
    expect = (Rz @ np.diag([120.0, 200.0, 240.0]) @ Rz.T + np.diag([0.1, 0.1, 0.01])
              + 280 * (d1 @ d1 * np.eye(3) - np.outer(d1, d1))
              + 20 * (d2 @ d2 * np.eye(3) - np.outer(d2, d2)))
    assert np.allclose(t.inertia, expect)
    toml.write_text('[target]\nurdf = "debris.urdf"\nmass = 3.0\n')
    with pytest.raises(ScenarioError, match=r"\[target\] mass: the mass properties come from"):
        load_target(toml)
    toml.write_text('[target]\nurdf = "debris.urdf"\nlink = "nope"\n')
    with pytest.raises(ScenarioError, match=r"\[target\] urdf: .*link: no link 'nope'"):
        load_target(toml)


def test_packaged_example_loads_every_table():
    """examples/target_upper_stage.toml: the target, sensor, estimator and contact."""
    from pathlib import Path

    from spacearm.mission.contact import contact_from_table
    from spacearm.mission.estimation import estimator_from_table
    from spacearm.mission.sensing import pose_sensor_from_table
    from spacearm.scenarios.schema import read_toml

    path = Path(__file__).resolve().parents[1] / "examples" / "target_upper_stage.toml"
    doc = read_toml(path)
    target = load_target(path)
    sensor = pose_sensor_from_table(doc["pose_sensor"], str(path))
    flt, sigma = estimator_from_table(doc["estimator"], target, sensor, str(path))
    law = contact_from_table(doc["contact"], str(path))
    assert target.mass == 300.0 and len(target.fixtures) == 2
    rate = np.degrees(np.linalg.norm(target.rate))
    assert 2.5 < rate < 3.5
    # about a non-principal axis: the rate is along no principal axis
    _, V = target.principal()
    cos = np.abs(V.T @ target.rate) / np.linalg.norm(target.rate)
    assert cos.max() < 0.95
    assert sensor.rate_hz == 10.0 and law.exponent == 1.5 and sigma.shape == (4,)
