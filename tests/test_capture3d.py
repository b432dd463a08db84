"""The 3-D capture end to end (mission/capture3d.py, `spacearm mission
capture-3d`): the packaged scenario, its hold shortened, flown from the pose
sensor through the MEKF, the re-planned approach and the grasp through
contact.  Checked from physics: the momentum of servicer, arm and target
(the Robot's own ``momentum`` and the target's) over the whole run, approach
and grasp, to 1e-10 relative (every force is internal); the gripper holding
the handle at the end (from the stored states, not the grasp's own flags);
the predicted grasp point beside the truth of ``Target.state_at``.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tomllib

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from spacearm.mission.capture3d import build_capture_3d, fly_capture_3d, load_capture_3d
from spacearm.mission.contact import S_C, S_Q
from spacearm.scenarios import SCENARIOS
from spacearm.scenarios.schema import ScenarioError


@pytest.fixture(scope="module")
def run():
    return fly_capture_3d(load_capture_3d("capture-3d"))


def test_momentum_is_conserved_through_the_whole_run(run):
    P = run.momentum
    assert len(P) == len(run.t) and run.t[0] == 0.0 and run.t[-1] > run.scenario.t_capture
    lin, ang = run.momentum_drift()
    assert lin < 1e-10 and ang < 1e-10            # ~4e-13 measured
    assert np.linalg.norm(P[0, 3:]) > 1.0         # the target brings momentum


def test_held_and_the_final_state(run):
    m = run.metrics()
    assert m["success"] and m["reason"] == "held"
    sc, g = run.scenario, run.grasp
    assert sc.t_capture - 1.0 < g.t_closure < sc.t_capture + 0.5
    # at the lock: the handle's centre at the gripper's origin, from the stored states
    q, s = g.q[-1], g.target[-1]
    R = Rotation.from_quat(s[S_Q:S_Q + 4]).as_matrix()
    bar = s[S_C:S_C + 3] + R @ (sc.fixture.position - sc.target.com)
    T = sc.robot.frame_pose(q, sc.gripper.link)
    assert np.linalg.norm(bar - T[:3, 3]) < sc.gripper.capture_tolerance
    rel = m["final_relative_rates"]["hold_at_lock"]
    assert rel["gripper_linear_m_s"] < 1e-3 and rel["gripper_angular_deg_s"] < 0.5  # 0.22 measured
    assert m["peak_contact_force_N"] < sc.gripper.force_limit
    assert 0.0 < m["base_attitude_excursion_deg"] < sc.detumble["attitude_bound_deg"]
    assert min(m["joint_limit_margin_deg"].values()) > 0.0
    json.dumps(m, allow_nan=True)


def test_the_predicted_grasp_point_beside_the_truth(run):
    sc = run.scenario
    gp = run.metrics()["grasp_point"]
    com, quat, rate = sc.target.state_at(sc.t_capture)
    p, v, _ = sc.target.fixture_motion(com, quat, rate)
    assert np.allclose(gp["position_true_m"], p, atol=1e-12)
    err = np.linalg.norm(np.asarray(gp["position_m"]) - p)
    assert err == pytest.approx(gp["position_error_m"])
    assert err < 3.0 * np.sqrt(3.0) * max(gp["position_sigma_m"])   # within 3 sigma
    assert err < sc.sensor.noise_pos                                # below the sensor noise


def _raw(name="capture-3d"):
    return tomllib.loads(SCENARIOS[name].read_text())


@pytest.mark.parametrize("edit, needle", [
    (lambda r: r["scenario"].update(dtt=1.0), "[scenario] unknown key 'dtt'"),
    (lambda r: r["detumble"].update(kd=-1.0), "[detumble] kd"),
    (lambda r: r["robot"].update(q0_deg=[0.0]), "[robot] q0_deg"),
    (lambda r: r["approach"].update(fixture="nozzle"), "[approach] fixture"),
    (lambda r: r.pop("contact"), "[contact]: required"),
    (lambda r: r.update(extra={}), "unknown section [extra]"),
])
def test_bad_keys_one_line(edit, needle):
    raw = _raw()
    edit(raw)
    with pytest.raises(ScenarioError) as err:
        build_capture_3d(raw, "x.toml")
    assert needle in str(err.value) and "\n" not in str(err.value)


def test_packaged_flip_scenario_loads():
    sc = load_capture_3d("capture-3d-flip")
    I = np.linalg.eigvalsh(sc.target.inertia)
    w = sc.target.rate
    # the spin sits near the intermediate principal axis
    vals, vecs = np.linalg.eigh(sc.target.inertia)
    assert abs(vecs[:, 1] @ w) / np.linalg.norm(w) > 0.99 and I[0] < I[1] < I[2]


def test_cli_bad_key_exit_2(tmp_path):
    text = SCENARIOS["capture-3d"].read_text().replace("[detumble]", "[detumble]\nkdd = 1.0")
    path = tmp_path / "bad.toml"
    path.write_text(text)
    res = subprocess.run([sys.executable, "-m", "spacearm", "mission", str(path),
                          "--out", str(tmp_path / "out")], capture_output=True, text=True)
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "[detumble] unknown key 'kdd'" in lines[0]
    assert not (tmp_path / "out").exists()


def test_detumbled_it_turns_as_one_body_with_the_targets_momentum(run):
    """After the lock and the joint damping: the joints at rest, and the
    servicer turning at the composite body's angular velocity, the momentum
    the target brought (its own at t = 0: the servicer starts at rest) about
    the composite centre of mass divided by the composite inertia, summed
    from Pinocchio's centroidal composite inertia of the robot (its own URDF
    parser) and the target's inertia placed where the gripper holds it."""
    pin = pytest.importorskip("pinocchio")
    from spacearm.mission.capture3d import target_momentum

    sc = run.scenario
    m = run.metrics()
    assert 0.0 < m["time_to_rigidise_s"] < sc.detumble["lock_after"] + run.t_lock[-1] - \
        run.grasp.t_closure
    assert m["base_attitude_excursion_deg"] < sc.detumble["attitude_bound_deg"]
    assert m["energy"]["dissipated_J"] > 0.0 and m["energy"]["lost_at_lock_J"] >= 0.0
    q, v = run.q_lock[-1], run.v_lock[-1]
    assert np.abs(v[6:]).max() < sc.detumble["rigid_rate"]
    model = pin.buildModelFromXML(sc.robot.urdf, pin.JointModelFreeFlyer())
    data = model.createData()
    pin.ccrba(model, data, q, np.zeros(model.nv))
    m_r, c_r, I_r = data.Ig.mass, data.com[0].copy(), data.Ig.inertia.copy()
    pin.updateFramePlacements(model, data)
    T = data.oMf[model.getFrameId(sc.gripper.link)]
    c_local, R_local = run.lock_pose
    c_t = T.translation + T.rotation @ c_local
    R_t = T.rotation @ R_local
    I_t = R_t @ sc.target.inertia @ R_t.T
    m_all = m_r + sc.target.mass
    cg = (m_r * c_r + sc.target.mass * c_t) / m_all

    def shift(I, mass, c):
        d = c - cg
        return I + mass * (d @ d * np.eye(3) - np.outer(d, d))

    J = shift(I_r, m_r, c_r) + shift(I_t, sc.target.mass, c_t)
    P = target_momentum(sc.target, 0.0)
    w = np.linalg.solve(J, P[3:] - np.cross(cg, P[:3]))
    w_base = Rotation.from_quat(q[3:7]).apply(v[3:6])
    assert np.linalg.norm(w) > np.radians(0.05)            # it does turn (0.18 deg/s)
    assert np.linalg.norm(w_base - w) < 1e-2 * np.linalg.norm(w)


def test_cli_refuses_an_unknown_controller_for_3d(tmp_path):
    res = subprocess.run([sys.executable, "-m", "spacearm", "mission", "capture-3d",
                          "--controller", "ctc,lqr", "--out", str(tmp_path / "out")],
                         capture_output=True, text=True)
    assert res.returncode == 2 and "--controller" in res.stderr and "impedance" in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1 and not (tmp_path / "out").exists()


def test_a_failed_grasp_still_reports_its_metrics():
    """A grasp that fails has no locked phase: the run's histories end with
    the grasp and its metrics report the failure (here the servicer aims
    8 cm off the handle along y and misses it, as a campaign's sample can);
    the momentum is still kept (internal torques only)."""
    raw = _raw()
    raw["scenario"]["fixture_error"] = [0.0, 0.08, 0.0]
    run = fly_capture_3d(build_capture_3d(raw, "x.toml"))
    m = run.metrics()
    assert not m["success"] and m["reason"] == "missed" and run.locked is None
    assert len(run.q) == len(run.t) == len(run.q_approach) - 1 + len(run.grasp.t)
    assert m["momentum"]["angular_drift_rel"] < 1e-10
