"""The Python API's fast path (models/fastcall.py): the same numbers as
Pinocchio and as the validating path, the same one-line errors, no input
copied or converted behind the user's back."""

import warnings

import numpy as np
import pinocchio as pin
import pytest

from spacearm.models.robot import Robot, packaged_robots
from spacearm.validation import SpacearmError

warnings.simplefilter("ignore")
PATH = packaged_robots()["servicer_7dof"]


@pytest.fixture(scope="module", params=["free", "fixed"])
def pair(request):
    base = request.param
    robot = Robot.from_urdf(PATH, base)
    model = (pin.buildModelFromUrdf(str(PATH), pin.JointModelFreeFlyer()) if base == "free"
             else pin.buildModelFromUrdf(str(PATH)))
    model.gravity.setZero()
    return robot, model, model.createData()


def _state(model, seed):
    rng = np.random.default_rng(seed)
    np.random.seed(seed)
    q = pin.randomConfiguration(model, -np.ones(model.nq), np.ones(model.nq))
    return q, rng.normal(size=model.nv), rng.normal(size=model.nv)


def test_fast_path_matches_pinocchio(pair):
    robot, model, data = pair
    assert robot._fast_aba is not None
    for seed in range(5):
        q, v, x = _state(model, seed)
        assert np.allclose(robot.forward_dynamics(q, v, x), pin.aba(model, data, q, v, x),
                           rtol=1e-10, atol=1e-10)
        assert np.allclose(robot.inverse_dynamics(q, v, x), pin.rnea(model, data, q, v, x),
                           rtol=1e-10, atol=1e-10)
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        assert np.allclose(robot.mass_matrix(q), M, rtol=1e-12, atol=1e-12)
        link = robot.link_names[-1]
        fid = model.getFrameId(link)
        Jp = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)
        assert np.allclose(robot.jacobian(q, link), Jp, atol=1e-12)
        pin.framesForwardKinematics(model, data, q)
        assert np.allclose(robot.frame_pose(q, link), data.oMf[fid].homogeneous, atol=1e-12)


def test_a_gravity_set_after_construction_reaches_the_fast_path():
    """The fast entries read the gravity from the Robot's pack: assigning it (or
    writing into the array) must change their results as it changes Pinocchio's."""
    robot = Robot.from_urdf(PATH, "fixed")
    model = pin.buildModelFromUrdf(str(PATH))
    data = model.createData()
    for g in ((0.0, 0.0, -9.81), (1.5, -2.0, 0.5)):
        robot.gravity = g
        model.gravity.linear = np.array(g)
        q, v, x = _state(model, 3)
        assert np.allclose(robot.inverse_dynamics(q, v, x), pin.rnea(model, data, q, v, x),
                           rtol=1e-10, atol=1e-10)
        assert np.allclose(robot.forward_dynamics(q, v, x), pin.aba(model, data, q, v, x),
                           rtol=1e-10, atol=1e-10)
    robot.gravity[2] = 4.0                          # in place, as a numpy array allows
    model.gravity.linear = np.array([1.5, -2.0, 4.0])
    assert np.allclose(robot.gravity_forces(q), pin.computeGeneralizedGravity(model, data, q),
                       rtol=1e-10, atol=1e-10)
    with pytest.raises(SpacearmError, match="gravity"):
        robot.gravity = (0.0, 9.81)


def test_fast_and_validating_paths_agree_bitwise(pair):
    """A list takes the validating path (TypeError at dispatch), an array the
    fast one: the same compiled algorithm, the same bits."""
    robot, model, _ = pair
    q, v, x = _state(model, 7)
    link = robot.link_names[-1]
    for fast, slow in ((robot.forward_dynamics(q, v, x),
                        robot.forward_dynamics(list(q), list(v), list(x))),
                       (robot.inverse_dynamics(q, v, x), robot.inverse_dynamics(list(q), v, x)),
                       (robot.mass_matrix(q), robot.mass_matrix(list(q))),
                       (robot.jacobian(q, link), robot.jacobian(list(q), link)),
                       (robot.frame_pose(q, link), robot.frame_pose(list(q), link))):
        assert np.array_equal(fast, slow)


def test_out_arrays(pair):
    robot, model, _ = pair
    q, v, x = _state(model, 3)
    out = np.full(robot.nv, np.nan)
    assert robot.forward_dynamics(q, v, x, out=out) is out
    assert np.array_equal(out, robot.forward_dynamics(q, v, x))
    H = np.empty((robot.nv, robot.nv))
    assert robot.mass_matrix(q, out=H) is H
    J = np.empty((6, robot.nv))
    assert robot.jacobian(q, robot.link_names[-1], out=J) is J
    with pytest.raises(SpacearmError, match=r"^out: expected a writeable float64 array of shape"):
        robot.forward_dynamics(q, v, x, out=np.zeros(robot.nv + 1))
    with pytest.raises(SpacearmError, match=r"^out: .*got int64"):
        robot.mass_matrix(q, out=np.zeros((robot.nv, robot.nv), dtype=np.int64))


def test_bad_input_gets_the_same_one_line_errors(pair):
    robot, model, _ = pair
    q, v, x = _state(model, 4)
    bad_v = v.copy()
    bad_v[2] = np.nan
    with pytest.raises(SpacearmError, match=r"^v: expected finite values"):
        robot.forward_dynamics(q, bad_v, x)
    with pytest.raises(SpacearmError, match=r"^q: expected shape"):
        robot.inverse_dynamics(q[:-1], v, x)
    with pytest.raises(SpacearmError, match=r"^q: expected shape"):
        robot.mass_matrix(np.zeros(robot.nq + 2))
    with pytest.raises(SpacearmError, match=r"^link: expected one of"):
        robot.jacobian(q, "no_such_link")
    with pytest.raises(SpacearmError, match=r"^q: expected shape"):
        robot.frame_pose(q[:-1], robot.link_names[-1])
    # a strided view and an int array are converted by the validating path (the
    # view passes the Python guard of the call past numba's dispatch: the
    # compiled entry's own contiguity check sends it there)
    wide = np.zeros((robot.nq, 2))
    wide[:, 0] = q
    link = robot.link_names[-1]
    assert np.array_equal(robot.mass_matrix(wide[:, 0]), robot.mass_matrix(q))
    assert np.array_equal(robot.jacobian(wide[:, 0], link), robot.jacobian(q, link))
    for call in (robot.mass_matrix, lambda x: robot.jacobian(x, link)):
        with pytest.raises(SpacearmError, match=r"^q: expected shape"):
            call(q[None, :])    # 2-D: never unboxed as a vector
    if robot.base == "free":
        q2 = q.copy()
        q2[3:7] *= 2.0
        with pytest.raises(SpacearmError, match=r"quaternion q\[3:7\] must be unit"):
            robot.forward_dynamics(q2, v, x)
    else:
        qi = np.zeros(robot.nq, dtype=np.int64)
        assert np.array_equal(robot.mass_matrix(qi), robot.mass_matrix(np.zeros(robot.nq)))
        qi[1] = 1   # int64 items have float64's size: never reinterpreted as floats
        assert np.array_equal(robot.jacobian(qi, link), robot.jacobian(qi.astype(float), link))


MIMIC_URDF = """<robot name="m">
  <link name="base"/>
  <link name="a"><inertial><mass value="1"/><origin xyz="0.2 0 0"/>
    <inertia ixx="0.01" iyy="0.02" izz="0.03" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="b"><inertial><mass value="0.5"/><origin xyz="0.1 0 0"/>
    <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="a"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="10" velocity="1"/></joint>
  <joint name="j2" type="revolute"><parent link="a"/><child link="b"/><origin xyz="0.4 0 0"/>
    <axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="10" velocity="1"/>
    <mimic joint="j1" multiplier="0.5" offset="0.1"/></joint>
</robot>"""


def test_coupled_mimic_robot_takes_the_validating_path():
    robot = Robot.from_urdf_string(MIMIC_URDF, "fixed", mimic="couple")
    assert robot._fast_crba is None and robot.nv == 1
    H = robot.mass_matrix(np.array([0.3]))
    independent = Robot.from_urdf_string(MIMIC_URDF, "fixed")
    G = np.array([[1.0], [0.5]])
    full = independent.mass_matrix(np.array([0.3, 0.25]))
    assert np.allclose(H, G.T @ full @ G, rtol=1e-14)


@pytest.mark.parametrize("copy_of", ["pickle", "deepcopy"])
def test_a_copied_robot_keeps_its_workspace_in_its_pack(copy_of):
    """The fast entries write the workspace inside the Robot's pack, which
    ``frame_pose`` then reads as ``_W``: a copy must keep the one a view of the
    other (a plain copy of both would read poses the entries never wrote)."""
    import copy
    import pickle

    robot = Robot.from_urdf(PATH, "free")
    link = robot.link_names[-1]
    q = np.zeros(robot.nq)
    q[6] = 1.0
    robot.jacobian(q, link)          # entries compiled: the copy must not carry them
    twin = pickle.loads(pickle.dumps(robot)) if copy_of == "pickle" else copy.deepcopy(robot)
    assert np.shares_memory(twin._W, twin._pack)
    for k in range(3):
        q[7:] = 0.3 * (k + 1)
        assert np.array_equal(twin.frame_pose(q, link), robot.frame_pose(q, link))
        assert np.array_equal(twin.jacobian(q, link), robot.jacobian(q, link))
        assert np.array_equal(twin.mass_matrix(q), robot.mass_matrix(q))
