"""The other registries: a trajectory type from its own file runs through a
scenario file and the CLI; the base joints and the backends are where the
URDF loader, the schema and the kernel look them up."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from support.ramp import RAMP, Ramp

import spacearm as sa
from spacearm.cli import main
from spacearm.models import backends, bases
from spacearm.scenarios import ScenarioError, load_scenario, run
from spacearm.trajectories import TRAJECTORIES


def _ramp_scenario(tmp_path):
    path = tmp_path / "ramp.toml"
    path.write_text('[scenario]\nkind = "tracking"\ntrajectory = "ramp"\nt_final = 2.0\n'
                    'sample_time = 0.001\ndt = 0.001\n'
                    '[trajectory.ramp]\nq0_deg = [10.0, 20.0]\nrate_deg_s = [5.0, -5.0]\n'
                    '[plant]\nmodel = "fixed"\n')
    return path


def test_a_trajectory_type_from_its_own_file_is_a_scenario_choice(tmp_path):
    assert TRAJECTORIES["ramp"] is RAMP
    sc = load_scenario(_ramp_scenario(tmp_path))
    ref = sc.reference()
    assert isinstance(ref, Ramp)
    q, qd, qdd = ref.evaluate([0.0, 1.0])
    np.testing.assert_allclose(q[1], np.radians([15.0, 15.0]))   # q0 + rate t, by hand
    np.testing.assert_allclose(qd[0], np.radians([5.0, -5.0]))
    # the run samples it: its reference is the ramp, and CTC follows it
    r = run(sc, "ctc")
    np.testing.assert_allclose(r.q_ref, np.radians([10.0, 20.0]) + np.outer(r.t, np.radians(
        [5.0, -5.0])), rtol=1e-14, atol=1e-14)
    assert r.success and np.max(np.abs(r.e)) < 1e-4


def test_a_bad_key_of_a_registered_trajectory_names_its_table(tmp_path):
    path = _ramp_scenario(tmp_path)
    path.write_text(path.read_text().replace("rate_deg_s = [5.0, -5.0]",
                                             "rate_deg_s = [5.0, -5e9]"))
    with pytest.raises(ScenarioError, match=r"\[trajectory.ramp\] rate_deg_s"):
        load_scenario(path)


def test_the_cli_takes_the_registered_trajectory(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["simulate", "--scenario", str(_ramp_scenario(tmp_path)), "--controller", "ctc",
                 "--trajectory", "ramp", "--t-final", "0.5", "--out", str(out)]) == 0
    m = json.loads((out / "metrics.json").read_text())
    assert m["success"] is True


def test_the_bases_and_backends_are_one_registry_each():
    assert tuple(bases.BASES) == ("fixed", "planar", "free")
    free = bases.BASES["free"]
    assert free.nq == 7 and free.nv == 6 and free.neutral[6] == 1.0
    # the URDF loader builds the base from the registry: a free base's root is one body
    robot = sa.Robot.packaged("servicer_7dof", base="free")
    assert robot.nq == 7 + 7 and robot.nv == 6 + 7 and robot.base_type is free
    names = [b.name for b in backends.BACKENDS.values()]
    assert names[-1] == "spatial tree" and robot.backend.name == "spatial tree"
    assert sa.FixedBaseArm().backend is backends.BACKENDS[names[0]]
    # the kernel's code of a backend is its place in the registry
    assert [b.code for b in backends.BACKENDS.values()] == list(range(len(names)))
    # a planar base's yaw: the attitude it reports is the yaw change, signed
    assert bases.BASES["planar"].attitude(np.array([0.0, 0.0, 0.3]),
                                          np.array([1.0, 2.0, -0.1])) == pytest.approx(0.4)
    # a free base turned by 90 degrees about z: that angle
    q = np.array([0, 0, 0, 0, 0, math.sin(math.pi / 4), math.cos(math.pi / 4)])
    assert free.attitude(q, np.array(free.neutral)) == pytest.approx(math.pi / 2)
