"""Real robot descriptions, not written by us, against Pinocchio.

The corpus is every URDF of ``example-robot-data`` (a test dependency; see
``support/corpus.py``): on a fixed and on a free base each file loads or
gives a one-line error naming it; where it loads, M, C v + g, forward
dynamics, the centre of mass and the kinetic energy agree with Pinocchio's
to 1e-10 relative at random states, joints matched by name.  Every file that
Pinocchio loads loads here, except the two Romeo files whose mass matrix is
singular (Pinocchio's own M there has zero eigenvalues: fingers and a
gripper on massless links), which are refused naming the joint.  With
``mimic="couple"`` the files with mimic joints agree with Pinocchio's mimic
support (``buildModel(..., mimic=True)``).
"""

from __future__ import annotations

import pytest

pytest.importorskip("pinocchio")

from support.corpus import compare, corpus_files, corpus_id  # noqa: E402

from spacearm.models.robot import Robot  # noqa: E402

RTOL = 1e-10
FILES = corpus_files()
if not FILES:
    pytest.skip("example-robot-data is not installed", allow_module_level=True)

# refused with reason, although Pinocchio builds a model: its M is singular there
SINGULAR = {"romeo_description/urdf/romeo.urdf": "LFinger21",
            "romeo_description/urdf/romeo_laas_small.urdf": "l_gripper_joint"}


@pytest.mark.parametrize("base", ["fixed", "free"])
@pytest.mark.parametrize("path", FILES, ids=corpus_id)
def test_a_real_robot_loads_and_agrees_with_pinocchio(path, base):
    r = compare(path, base)
    name = corpus_id(path)
    if r["spacearm"] != "ok":
        msg = r["spacearm"]
        assert "\n" not in msg and msg.startswith(str(path))
        if r["pinocchio"]:
            assert name in SINGULAR, f"Pinocchio loads {name}, spacearm refuses: {msg}"
            assert f"joint {SINGULAR[name]!r}: moves no inertia" in msg
        return
    assert name not in SINGULAR
    for quantity, err in r["errors"].items():
        assert err < RTOL, f"{name} ({base}): {quantity} differs by {err:.2e}"


MIMIC = [p for p in FILES if "<mimic" in p.read_text(encoding="utf-8")]


@pytest.mark.parametrize("base", ["fixed", "free"])
@pytest.mark.parametrize("path", MIMIC, ids=corpus_id)
def test_coupled_mimic_joints_agree_with_pinocchios_mimic_support(path, base):
    r = compare(path, base, mimic="couple")
    if not (r["pinocchio"] and r["spacearm"] == "ok"):
        return   # compared where both load (Pinocchio refuses some of Talos's chains)
    for quantity, err in r["errors"].items():
        assert err < RTOL, f"{corpus_id(path)} ({base}): {quantity} differs by {err:.2e}"


def test_the_corpus_covers_what_the_field_brings():
    """Arms of 6 and 7 DOF, a gripper with mimic joints, a tree of more than
    20 joints, CAD inertias that are warned about; every Pinocchio file but
    the singular ones loads."""
    import warnings

    by_name = {corpus_id(p): p for p in FILES}
    sizes = {}
    notes = []
    for name in ("ur_description/urdf/ur5_robot.urdf", "panda_description/urdf/panda.urdf",
                 "xarm_description/urdf/xarm7.urdf", "talos_data/robots/talos_reduced.urdf",
                 "icub_description/robots/icub.urdf"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            r = Robot.from_urdf(by_name[name], mimic="couple")
        sizes[name] = r.n_joints
        notes += r.warnings
    assert sizes["ur_description/urdf/ur5_robot.urdf"] == 6
    assert sizes["xarm_description/urdf/xarm7.urdf"] == 7
    assert sizes["panda_description/urdf/panda.urdf"] == 8   # 7 + the coupled fingers
    assert sizes["talos_data/robots/talos_reduced.urdf"] > 20
    assert any("inertia is not physical" in n for n in notes)
    loaded = sum(compare(p, "fixed", n_states=0)["spacearm"] == "ok" for p in FILES)
    assert loaded >= len(FILES) - len(SINGULAR) - 1   # ur3.urdf: an empty xacro stub
