"""The registered controllers in the 3-D capture (mission/laws3d.py,
``spacearm mission capture-3d --controller ...``).

For each of CTC, SMC, NSMCTC (joint space, from the lock) and the Cartesian
impedance (the compliant capture, from closure), on the packaged
``capture-3d`` as it ships, checked from physics:

* the momentum of servicer, arm and target over the whole run, to 1e-10
  relative (every torque is internal);
* the system rigidised and turning as one body at the composite's angular
  velocity: the target's momentum at t = 0 about the composite centre of
  mass over the composite inertia (Pinocchio's centroidal composite inertia
  of the robot, plus the target's placed where the gripper holds it), plus
  the base velocity the joints' residual rates imply, to 1 %;
* every metric of section 5 present, in its units; the energy dissipated
  positive, the lock's loss not negative.
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from spacearm.mission.capture3d import load_capture_3d, target_momentum
from spacearm.mission.compare3d import fly_controllers

LAWS = ("ctc", "smc", "nsmctc", "impedance")
METRICS = ("success", "reason", "peak_contact_force_N", "contact_impulse_N_s",
           "base_attitude_excursion_deg", "time_to_rigidise_s", "joint_limit_margin_deg",
           "final_relative_rates", "energy", "momentum", "controller", "gains")


@pytest.fixture(scope="module")
def runs():
    return fly_controllers(load_capture_3d("capture-3d"), list(LAWS))


def _composite_rate(run):
    pin = pytest.importorskip("pinocchio")
    sc = run.scenario
    q = run.q_lock[-1]
    model = pin.buildModelFromXML(sc.robot.urdf, pin.JointModelFreeFlyer())
    data = model.createData()
    pin.ccrba(model, data, q, np.zeros(model.nv))
    m_r, c_r, I_r = data.Ig.mass, data.com[0].copy(), data.Ig.inertia.copy()
    pin.updateFramePlacements(model, data)
    T = data.oMf[model.getFrameId(sc.gripper.link)]
    c_local, R_local = run.lock_pose
    c_t = T.translation + T.rotation @ c_local
    R_t = T.rotation @ R_local
    m_all = m_r + sc.target.mass
    cg = (m_r * c_r + sc.target.mass * c_t) / m_all

    def shift(I, mass, c):
        d = c - cg
        return I + mass * (d @ d * np.eye(3) - np.outer(d, d))

    J = shift(I_r, m_r, c_r) + shift(R_t @ sc.target.inertia @ R_t.T, sc.target.mass, c_t)
    P = target_momentum(sc.target, 0.0)
    return np.linalg.solve(J, P[3:] - np.cross(cg, P[:3]))


@pytest.mark.parametrize("law", LAWS)
def test_each_law_holds_keeps_the_momentum_and_rigidises(runs, law):
    run = runs[law]
    sc = run.scenario
    m = run.metrics()
    assert all(k in m for k in METRICS)
    assert m["controller"] == law and m["success"], m["reason"]
    lin, ang = run.momentum_drift()
    assert lin < 1e-10 and ang < 1e-10
    assert np.linalg.norm(run.momentum[0, 3:]) > 1.0          # the target brings momentum
    assert 0.0 < m["time_to_rigidise_s"] < run.t[-1] - run.grasp.t_closure
    assert np.abs(run.v_lock[-1, 6:]).max() < sc.detumble["rigid_rate"]
    assert m["base_attitude_excursion_deg"] < sc.detumble["attitude_bound_deg"]
    assert m["energy"]["dissipated_J"] > 0.0 and m["energy"]["lost_at_lock_J"] >= 0.0
    assert min(m["joint_limit_margin_deg"].values()) > 0.0
    # turning as one body with the momentum the target brought: the composite's
    # rate, plus what the joints still moving (SMC's residual, ~1e-4 rad/s)
    # take of the momentum, the base velocity -Hbb^-1 Hbm qd they imply
    q, v = run.q_lock[-1], run.v_lock[-1]
    w = _composite_rate(run)
    H = run.locked.mass_matrix(q)
    R_base = Rotation.from_quat(q[3:7])
    w_pred = w + R_base.apply(-(np.linalg.solve(H[:6, :6], H[:6, 6:]) @ v[6:])[3:])
    w_base = R_base.apply(v[3:6])
    assert np.linalg.norm(w) > np.radians(0.05)
    assert np.linalg.norm(w_base - w_pred) < 1e-2 * np.linalg.norm(w)


def test_the_joint_laws_share_the_flight_to_the_lock(runs):
    a, b = runs["ctc"], runs["nsmctc"]
    np.testing.assert_array_equal(a.grasp.q, b.grasp.q)
    assert not np.array_equal(a.q_lock[-1], b.q_lock[-1])
    # the impedance acts from closure: its hold differs
    c = runs["impedance"]
    k = int(np.searchsorted(a.grasp.t, a.grasp.t_closure)) + 5
    assert not np.array_equal(a.grasp.q[k], c.grasp.q[k])


def test_the_impedance_flown_alone_is_the_one_on_the_shared_approach(runs):
    """fly_controllers gives the impedance the joint laws' approach
    (estimation, plan, approach flight): a flight of its own from scratch
    gives the same bits, up to closure and after it."""
    from spacearm.mission.capture3d import fly_capture_3d

    shared = runs["impedance"]
    alone = fly_capture_3d(shared.scenario, controller="impedance")
    assert alone.plan is not shared.plan
    for name in ("q_approach", "v_approach", "tau_approach"):
        np.testing.assert_array_equal(getattr(alone, name), getattr(shared, name))
    np.testing.assert_array_equal(alone.plan.z, shared.plan.z)
    np.testing.assert_array_equal(alone.grasp.q, shared.grasp.q)
    np.testing.assert_array_equal(alone.tau_grasp, shared.tau_grasp)
    np.testing.assert_array_equal(alone.q_lock, shared.q_lock)


def test_the_impedance_brings_the_gripper_back_to_its_pose_at_closure(runs):
    """The compliant capture's spring: at the end the gripper sits at its
    pose relative to the base at closure (the set-point), to what the
    spring-damper's decay leaves."""
    from spacearm.controllers import Impedance

    run = runs["impedance"]
    sc = run.scenario
    target = np.array(run.gains["target"])
    R, p, _ = Impedance(sc.robot, link=sc.gripper.link).pose(run.q_lock[-1, 7:])
    # the set-point is the gripper's pose at closure (Pinocchio's, base frame)
    pin = pytest.importorskip("pinocchio")
    model = pin.buildModelFromXML(sc.robot.urdf, pin.JointModelFreeFlyer())
    data = model.createData()
    k = int(np.searchsorted(run.grasp.t, run.grasp.t_closure))
    qc = pin.neutral(model)
    qc[7:] = run.grasp.q[k, 7:]
    pin.framesForwardKinematics(model, data, qc)
    oMf = data.oMf[model.getFrameId(sc.gripper.link)]
    assert np.linalg.norm(oMf.translation - target[:3]) < 2e-3    # within a step of closure
    assert np.linalg.norm(p - target[:3]) < 5e-3
    err = (Rotation.from_rotvec(target[3:]).inv() * Rotation.from_matrix(R)).magnitude()
    assert err < np.radians(1.0)


@pytest.mark.parametrize("name", ["nsmctc", "impedance"])
def test_the_compiled_locked_loop_is_the_law_stepped_from_python(runs, name):
    """The locked phase's compiled loop (``grasp_kernel.law_driven``) against
    the law's compiled step called from Python (``ControllerSample``, fresh,
    so NSMCTC's adaptation starts as the run's did) and ``Robot.step`` at a
    quarter of the period, over the first 60 periods: bitwise."""
    from spacearm.mission import laws3d

    run = runs[name]
    sc, locked = run.scenario, run.locked
    h = sc.detumble["step"]
    q, v = run.q_lock[0].copy(), run.v_lock[0].copy()
    duration = (len(run.t_lock) - 1) * h
    law = (laws3d.impedance_law(sc, locked, q, tuple(run.gains["target"]), h)
           if name == "impedance" else laws3d.joint_law(name, locked, q, duration, h))
    qr = q[7:].copy()
    for k in range(60):
        assert np.array_equal(q, run.q_lock[k]) and np.array_equal(v, run.v_lock[k])
        tau = law(run.t_lock[k], q[7:], v[6:], qr)
        assert np.array_equal(tau, run.tau_lock[k])
        q, v = locked.step(q, v, tau, h / laws3d.SUBSTEPS, laws3d.SUBSTEPS)


def test_the_command_writes_the_comparison(runs, tmp_path, monkeypatch):
    """The command's 3-D path (``commands.mission._fly_3d``) on the fixture's
    runs (the flights themselves are the fixture's): metrics.json per
    controller, each controller's plots and GIF, the comparison figures and
    report.html with its headings and units."""
    from spacearm.commands import mission as command
    from spacearm.mission import compare3d

    names = ["ctc", "impedance"]
    monkeypatch.setattr(compare3d, "fly_controllers",
                        lambda sc, ns, progress=None: {n: runs[n] for n in ns})
    out = tmp_path / "out"
    sc = runs["ctc"].scenario
    monkeypatch.setitem(sc.animation, "frames", 3)   # a GIF per controller, kept short
    assert command._fly_3d(sc, out, 0.0, names) == 0
    doc = json.loads((out / "metrics.json").read_text())
    assert set(doc["controllers"]) == set(names)
    for m in doc["controllers"].values():
        assert m["success"] and m["momentum"]["angular_drift_rel"] < 1e-10
    html = (out / "report.html").read_text()
    for heading in ("time to rigidise [s]", "peak contact force [N]", "energy dissipated [J]",
                    "base attitude excursion [deg]", "angular momentum drift (rel.)",
                    "stiffness"):
        assert heading in html
    for f in ("compare-rates.png", "compare-base.png", "ctc-torques.png", "impedance-base.png",
              "rates.png", "ctc-capture.gif", "impedance-capture.gif"):
        assert (out / f).stat().st_size > 1000


def test_a_planar_scenario_refuses_the_3d_damping(tmp_path):
    """``damping`` names the 3-D scenarios' own law: a planar capture refuses
    it, one line, exit 2, nothing written."""
    res = subprocess.run([sys.executable, "-m", "spacearm", "mission", "capture",
                          "--controller", "damping", "--out", str(tmp_path / "out2")],
                         capture_output=True, text=True)
    assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1
    assert "--controller" in res.stderr and not (tmp_path / "out2").exists()
