"""The 3-D capture, end to end: sensor -> MEKF -> approach re-planned from the
estimate -> grasp through contact -> hold and detumble.

>>> sc = load_capture_3d("capture-3d")     # packaged, or a .toml path
>>> run = fly_capture_3d(sc)
>>> run.metrics()["success"]

A scenario of ``[scenario] kind = "capture-3d"`` holds the tables of the
models (``[target]`` with its ``[[target.fixture]]``, ``[pose_sensor]``,
``[estimator]``, ``[contact]``, ``[approach]``, ``[gripper]``, each read by its
own loader) plus ``[scenario]`` (the steps and the phases' lengths),
``[robot]`` (a packaged robot or URDF on a free base, the initial posture) and
``[detumble]`` (the arm's controller after closure).  See docs/mission.md
section 10.7.

The phases, one continuous run in time:

1. **Sensing and estimation** over [0, t_c]: the pose sensor's samples, the
   MEKF's track (the servicer's own pose known exactly to it: its navigation
   is idealised, and the sensor is modelled on a servicer at rest).
2. **Approach**: :func:`plan_approach_3d` re-planned at ``[approach]
   replan_rate`` from the newest estimate (the first plan from the estimate at
   ``[scenario] first_plan``); flown on the Robot's forward dynamics (its
   compiled RK4, ``approach_step``) under the plan's torque plus a joint PD
   ``H (kp e + kd e')`` until ``grasp_lead`` seconds before t_c; the target
   meanwhile moves torque-free (its exact propagation).
3. **Grasp and hold**: :func:`fly_grasp` from there (step ``dt``), the same
   torques until the jaws close; then the ``[detumble]`` controller, a joint
   damping ``tau = -kd H*(q_c) qd`` (``H*`` the servicer's generalized
   inertia matrix at closure; scaled by the target's instead, the damping on
   the light wrist outruns the explicit step): internal torques that start
   taking the relative motion of arm, servicer and target to rest.
4. **Lock and detumble**: ``[detumble] lock_after`` seconds after t_c the
   jaws lock, a rigid join (the target merged into the gripper link,
   :meth:`Robot.with_payload`; plastic: the generalized momentum is kept, so
   the total momentum, and the hold's small relative motion is lost), and
   the damping goes on with the generalized inertia of the robot carrying
   the target (stable now that the wrist carries it), on the Robot's compiled
   RK4 at ``[detumble] step``.  The system is *rigid* once the joint speeds
   stay below ``[detumble] rigid_rate``.  Compliant until the lock, because a
   joint damping through the compliant hold is limited by the light gripper
   link's inertia at the explicit step (tried: a time constant of minutes).

``fly_capture_3d(sc, controller=NAME)`` replaces the damping by a registered
law (:mod:`spacearm.mission.laws3d`: CTC, SMC, NSMCTC from the lock, the
Cartesian impedance from closure); :func:`spacearm.mission.compare3d.
fly_controllers` flies several, sharing what they share (docs/mission.md
section 10.8).
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from spacearm.fields import Field
from spacearm.mission.approach import (
    Approach3DPlan,
    Approach3DSettings,
    approach_from_table,
    plan_approach_3d,
    predictor_from_track,
)
from spacearm.mission.contact import S_C, S_H, S_P, S_Q, ContactLaw, contact_from_table
from spacearm.mission.estimation import TargetFilter, Track, estimator_from_table
from spacearm.mission.grasp_kernel import TrackingLaw, damped, law_driven, tracked
from spacearm.mission.gripper import (
    GraspRun,
    Gripper,
    fly_grasp,
    gripper_from_table,
    target_state,
)
from spacearm.mission.sensing import Measurements, PoseSensor, pose_sensor_from_table
from spacearm.mission.target import Fixture, Target, target_from_table
from spacearm.scenarios.schema import ScenarioError, require_scenario_table, validate
from spacearm.scenarios.sections import header

KIND = "capture-3d"

SCENARIO_FIELDS: dict[str, Field] = {
    **header(KIND),
    "dt": Field("float", 1e-3, lo=1e-5, hi=1e-2, doc="grasp and hold RK4 step [s]"),
    "approach_step": Field("float", 4e-3, lo=1e-4, hi=0.05, doc="approach RK4 step [s]"),
    "grasp_lead": Field("float", 1.0, lo=0.0, lo_open=True, hi=100.0,
                        doc="the contact integration starts this long before t_c [s]"),
    "hold": Field("float", 10.0, lo=0.0, lo_open=True, hi=3600.0,
                  doc="simulated after t_c [s]"),
    "first_plan": Field("float", 1.0, lo=0.0, hi=3600.0,
                        doc="the first plan, from the estimate at this time [s]"),
    "kp": Field("float", 40.0, lo=0.0, hi=1e4, doc="approach joint PD [1/s^2]"),
    "kd": Field("float", 12.0, lo=0.0, hi=1e3, doc="approach joint PD [1/s]"),
    "filter_seed": Field("int", 0, lo=0, hi=2 ** 31,
                         doc="seed of the estimator's first guess (drawn from P0)"),
    "inertia_scale": Field("float", 1.0, lo=0.1, hi=10.0,
                           doc="the target's inertia tensor times this (a dispersion of "
                               "the whole tensor: its principal ratios kept)"),
    "fixture_error": Field("floats", (0.0, 0.0, 0.0), size=3, lo=-0.5, hi=0.5,
                           doc="the servicer's error on the fixture's position in the "
                               "target's body frame [m]: it plans for the shifted fixture"),
}
ROBOT_FIELDS: dict[str, Field] = {
    "name": Field("str", "servicer_7dof", doc="a packaged robot"),
    "urdf": Field("str", doc="or a URDF file (relative to the scenario)"),
    "q0_deg": Field("floats", doc="initial joint positions [deg]"),
}
DETUMBLE_FIELDS: dict[str, Field] = {
    "lock_after": Field("float", 0.5, lo=0.0, lo_open=True, hi=100.0,
                        doc="the jaws lock (rigid join) this long after t_c [s]"),
    "kd": Field("float", 2.0, lo=0.0, hi=1e3, doc="joint damping gain [1/s]"),
    "step": Field("float", 4e-3, lo=1e-4, hi=0.05, doc="the locked phase's RK4 step [s]"),
    "rigid_rate": Field("float", 1e-3, lo=0.0, lo_open=True, hi=1.0,
                        doc="rigid once every joint speed stays below [rad/s]"),
    "attitude_bound_deg": Field("float", 30.0, lo=0.0, lo_open=True, hi=180.0,
                                doc="the servicer's attitude excursion allowed [deg]"),
}
ANIMATION_FIELDS: dict[str, Field] = {
    "frames": Field("int", 60, lo=0, hi=1000,
                    doc="frames of capture.gif, evenly spaced in time (0: no GIF)"),
    "fps": Field("float", 10.0, lo=1.0, hi=50.0, doc="frames per second of capture.gif"),
}
TABLES = ("scenario", "robot", "target", "pose_sensor", "estimator", "contact", "approach",
          "gripper", "detumble", "animation")
OPTIONAL_TABLES = ("robot", "animation")


def _schema_3d() -> dict:
    """Every table's keys (the campaigns' [vary] keys are looked up here)."""
    from spacearm.mission.approach import APPROACH_FIELDS
    from spacearm.mission.contact import CONTACT_FIELDS
    from spacearm.mission.estimation import ESTIMATOR_FIELDS
    from spacearm.mission.gripper import GRIPPER_FIELDS
    from spacearm.mission.sensing import POSE_SENSOR_FIELDS
    from spacearm.mission.target import TARGET_FIELDS

    return {"scenario": SCENARIO_FIELDS, "robot": ROBOT_FIELDS, "target": TARGET_FIELDS,
            "pose_sensor": POSE_SENSOR_FIELDS, "estimator": ESTIMATOR_FIELDS,
            "contact": CONTACT_FIELDS, "approach": APPROACH_FIELDS, "gripper": GRIPPER_FIELDS,
            "detumble": DETUMBLE_FIELDS, "animation": ANIMATION_FIELDS}


SCHEMA_3D = _schema_3d()


@dataclass
class Capture3DScenario:
    """A validated 3-D capture scenario (see the module's docstring)."""

    name: str
    source: str
    description: str
    robot: Any
    q0: np.ndarray
    target: Target
    fixture: Fixture
    sensor: PoseSensor
    filter: TargetFilter
    sigma0: np.ndarray
    law: ContactLaw
    approach: Approach3DSettings
    gripper: Gripper
    settings: dict
    detumble: dict
    doc: dict = field(default_factory=dict)
    animation: dict = field(default_factory=lambda: {"frames": 60, "fps": 10.0})

    @property
    def t_capture(self) -> float:
        return self.approach.t_capture


def is_capture_3d(raw: dict) -> bool:
    sc = raw.get("scenario")
    return isinstance(sc, dict) and sc.get("kind") == KIND


def build_capture_3d(raw: dict, source: str) -> Capture3DScenario:
    """A :class:`Capture3DScenario` from a parsed document (one-line errors
    naming the file, the table and the key)."""
    from spacearm.models.robot import Robot
    from spacearm.validation import SpacearmError

    require_scenario_table(raw, source)
    for name in raw:
        if name not in TABLES:
            raise ScenarioError(f"{source}: unknown section [{name}]; expected one of "
                                f"{', '.join('[' + t + ']' for t in TABLES)}")
    for name in TABLES[1:]:
        if name not in OPTIONAL_TABLES and name not in raw:
            raise ScenarioError(f"{source}: [{name}]: required in a {KIND} scenario")
    plain = validate({k: raw.get(k, {}) for k in ("scenario", "robot", "detumble", "animation")},
                     {"scenario": SCENARIO_FIELDS, "robot": ROBOT_FIELDS,
                      "detumble": DETUMBLE_FIELDS, "animation": ANIMATION_FIELDS}, source)
    s, rb = plain["scenario"], plain["robot"]
    base_dir = Path(source).parent
    try:
        if "urdf" in rb:
            robot = Robot.from_urdf(base_dir / rb["urdf"], base="free")
        else:
            robot = Robot.packaged(rb["name"], base="free")
    except SpacearmError as exc:
        key = "urdf" if "urdf" in rb else "name"
        raise ScenarioError(f"{source}: [robot] {key}: {exc}") from None
    if "q0_deg" in rb:
        if len(rb["q0_deg"]) != robot.n_joints:
            raise ScenarioError(f"{source}: [robot] q0_deg: expected {robot.n_joints} values "
                                f"(one per joint of {robot.name}), got {len(rb['q0_deg'])}")
        q0 = np.radians(rb["q0_deg"])
    else:
        q0 = np.zeros(robot.n_joints)
    target = target_from_table(raw["target"], source, base_dir)
    if s["inertia_scale"] != 1.0:
        target = dataclasses.replace(target, inertia=target.inertia * s["inertia_scale"])
    if not target.fixtures:
        raise ScenarioError(f"{source}: [target] fixture: a capture needs at least one "
                            "[[target.fixture]]")
    sensor = pose_sensor_from_table(raw["pose_sensor"], source)
    flt, sigma0 = estimator_from_table(raw["estimator"], target, sensor, source)
    law = contact_from_table(raw["contact"], source)
    approach = approach_from_table(raw["approach"], source)
    gripper = gripper_from_table(raw["gripper"], source)
    names = [f.name for f in target.fixtures]
    if approach.fixture is None:
        fixture = target.fixtures[0]
    elif approach.fixture in names:
        fixture = target.fixtures[names.index(approach.fixture)]
    else:
        raise ScenarioError(f"{source}: [approach] fixture: {approach.fixture!r} is not one "
                            f"of the target's fixtures ({', '.join(names)})")
    if fixture.shape != "bar":
        raise ScenarioError(f"{source}: [approach] fixture: the gripper closes on a bar; "
                            f"{fixture.name!r} is a {fixture.shape}")
    for link in (approach.gripper, gripper.link):
        if link not in robot.link_names:
            raise ScenarioError(f"{source}: [gripper] link: {link!r} is not a link of "
                                f"{robot.name}")
    tc = approach.t_capture
    if not s["first_plan"] < tc - approach.replan_stop:
        raise ScenarioError(f"{source}: [scenario] first_plan: {s['first_plan']:g} s must "
                            f"come before t_capture - replan_stop = "
                            f"{tc - approach.replan_stop:g} s")
    if not s["grasp_lead"] < tc - s["first_plan"]:
        raise ScenarioError(f"{source}: [scenario] grasp_lead: {s['grasp_lead']:g} s leaves "
                            "no approach before the grasp; lower it or raise t_capture")
    if s["first_plan"] < sensor.latency + sensor.period:
        raise ScenarioError(f"{source}: [scenario] first_plan: no sample has arrived by "
                            f"{s['first_plan']:g} s (sensor period + latency)")
    approach.hold_time = max(approach.hold_time, s["grasp_lead"])
    return Capture3DScenario(
        name=s.get("name") or Path(source).stem, source=source,
        description=s["description"], robot=robot, q0=q0, target=target, fixture=fixture,
        sensor=sensor, filter=flt, sigma0=np.asarray(sigma0, float), law=law,
        approach=approach, gripper=gripper, settings=s, detumble=plain["detumble"], doc=raw,
        animation=plain["animation"])


def load_capture_3d(name_or_path) -> Capture3DScenario:
    from spacearm.scenarios import load_document

    path, raw = load_document(name_or_path)
    if not is_capture_3d(raw):
        kind = require_scenario_table(raw, str(path)).get("kind")
        raise ScenarioError(f"{path}: [scenario] kind is {kind!r}; expected {KIND!r}")
    return build_capture_3d(raw, str(path))


# ---------------------------------------------------------------------- run
@dataclass
class Capture3DRun:
    """Everything a 3-D capture produced (see :meth:`metrics`)."""

    scenario: Capture3DScenario
    samples: Measurements
    track: Track
    plan: Approach3DPlan
    t_approach: np.ndarray          # the approach flight's times
    q_approach: np.ndarray
    v_approach: np.ndarray
    momentum_approach: np.ndarray   # (n, 6) robot + target
    tau_approach: np.ndarray
    grasp: GraspRun
    tau_grasp: np.ndarray
    prediction: dict
    runtime: dict
    locked: Any = None              # the robot carrying the target, after the lock
    t_lock: np.ndarray = field(default_factory=lambda: np.zeros(0))
    q_lock: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    v_lock: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    momentum_lock: np.ndarray = field(default_factory=lambda: np.zeros((0, 6)))
    tau_lock: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    lock_pose: Any = None           # the target's pose in the gripper frame (p, R)
    controller: str = "damping"     # the law after closure (mission.laws3d)
    gains: dict = field(default_factory=dict)   # its gains (after the lock)

    # -- histories over the whole run (no locked phase after a failed grasp) --
    @staticmethod
    def _joined(approach, grasp, lock) -> np.ndarray:
        parts = [approach[:-1], grasp] + ([lock[1:]] if len(lock) else [])
        return np.concatenate(parts)

    @property
    def t(self) -> np.ndarray:
        return self._joined(self.t_approach, self.grasp.t, self.t_lock)

    @property
    def q(self) -> np.ndarray:
        return self._joined(self.q_approach, self.grasp.q, self.q_lock)

    @property
    def v(self) -> np.ndarray:
        return self._joined(self.v_approach, self.grasp.v, self.v_lock)

    @property
    def momentum(self) -> np.ndarray:
        return self._joined(self.momentum_approach, self.grasp.momentum, self.momentum_lock)

    @property
    def tau(self) -> np.ndarray:
        return self._joined(self.tau_approach, self.tau_grasp, self.tau_lock)

    def momentum_drift(self) -> tuple[float, float]:
        """Largest change of the linear and angular momentum over the whole
        run, relative to their norms at t = 0."""
        P = self.momentum
        lin = np.abs(P[:, :3] - P[0, :3]).max() / np.linalg.norm(P[0, :3])
        ang = np.abs(P[:, 3:] - P[0, 3:]).max() / np.linalg.norm(P[0, 3:])
        return float(lin), float(ang)

    def base_attitude_deg(self) -> np.ndarray:
        """The servicer's rotation from its attitude at t = 0 [deg], (n,)."""
        q = self.q
        R0 = Rotation.from_quat(q[0, 3:7])
        return np.degrees((R0.inv() * Rotation.from_quat(q[:, 3:7])).magnitude())

    def relative_rates(self, k: int = -1) -> dict:
        """The gripper's twist relative to the fixture's at sample ``k`` of the
        grasp run, and the servicer's angular velocity minus the target's."""
        sc, g = self.scenario, self.grasp
        robot, tgt = sc.robot, sc.target
        q, v, s = g.q[k], g.v[k], g.target[k]
        R = Rotation.from_quat(s[S_Q:S_Q + 4]).as_matrix()
        w_t = R @ (tgt.inertia_inv @ (R.T @ s[S_H:S_H + 3]))
        T = robot.frame_pose(q, sc.gripper.link)
        tw = robot.jacobian(q, sc.gripper.link) @ v
        v_pt = s[S_P:S_P + 3] / tgt.mass + np.cross(w_t, T[:3, 3] - s[S_C:S_C + 3])
        w_base = Rotation.from_quat(q[3:7]).apply(v[3:6])
        return {"gripper_linear_m_s": float(np.linalg.norm(tw[:3] - v_pt)),
                "gripper_angular_deg_s": float(np.degrees(np.linalg.norm(tw[3:] - w_t))),
                "base_vs_target_deg_s": float(np.degrees(np.linalg.norm(w_base - w_t))),
                "joint_speed_max_deg_s": float(np.degrees(np.abs(v[6:]).max())),
                "target_rate_deg_s": float(np.degrees(np.linalg.norm(w_t))),
                "base_rate_deg_s": float(np.degrees(np.linalg.norm(w_base)))}

    def time_to_rigidise(self) -> float:
        """From closure to the last time a joint speed exceeded ``[detumble]
        rigid_rate`` [s] (nan: not held, or still not rigid at the end)."""
        g = self.grasp
        if not g.success:
            return math.nan
        t, v = self.t, self.v
        fast = np.abs(v[:, 6:]).max(axis=1) > self.scenario.detumble["rigid_rate"]
        idx = np.nonzero(fast & (t >= g.t_closure))[0]
        if len(idx) and idx[-1] == len(t) - 1:
            return math.nan
        t_last = t[idx[-1] + 1] if len(idx) else g.t_closure
        return float(t_last - g.t_closure)

    def final_rates(self) -> dict:
        """After the lock: the joint speeds, the servicer's angular velocity,
        and the common one of the system turning as one body."""
        if self.locked is None:
            return self.relative_rates(-1)
        q, v = self.q_lock[-1], self.v_lock[-1]
        w_base = Rotation.from_quat(q[3:7]).apply(v[3:6])
        return {"joint_speed_max_deg_s": float(np.degrees(np.abs(v[6:]).max())),
                "base_rate_deg_s": float(np.degrees(np.linalg.norm(w_base))),
                "base_rate_world_deg_s": np.degrees(w_base).tolist(),
                "hold_at_lock": self.relative_rates(-1)}

    def kinetic_energy(self, k: int = -1) -> float:
        g, tgt = self.grasp, self.scenario.target
        s = g.target[k]
        R = Rotation.from_quat(s[S_Q:S_Q + 4]).as_matrix()
        w_body = tgt.inertia_inv @ (R.T @ s[S_H:S_H + 3])
        ke_t = 0.5 * s[S_P:S_P + 3] @ s[S_P:S_P + 3] / tgt.mass \
            + 0.5 * w_body @ tgt.inertia @ w_body
        return self.scenario.robot.energy(g.q[k], g.v[k])[0] + float(ke_t)

    def success_reason(self) -> tuple[bool, str]:
        g, sc = self.grasp, self.scenario
        if not g.success:
            return False, g.outcome
        if self.base_attitude_deg().max() > sc.detumble["attitude_bound_deg"]:
            return False, "attitude bound"
        qj = self.q[:, sc.robot.nq - sc.robot.n_joints:]
        if not np.all(np.isfinite(qj)) or np.any(qj < sc.robot.tree.lower) \
                or np.any(qj > sc.robot.tree.upper):
            return False, "joint limit"
        return True, "held"

    def metrics(self) -> dict:
        sc, g, robot = self.scenario, self.grasp, self.scenario.robot
        ok, reason = self.success_reason()
        lo, hi = robot.tree.lower, robot.tree.upper
        qj = self.q[:, 7:]
        margin = np.minimum(qj - lo, hi - qj).min(axis=0)
        h = float(sc.settings["dt"])
        impulse = float(np.sum(g.contact_force[:-1]) * h)
        ke0, ke1 = self.kinetic_energy(0), self.kinetic_energy(-1)
        work = float(np.sum(np.einsum("ij,ij->i", self.tau_grasp[:-1], g.v[:-1, 6:])) * h)
        lock_loss = 0.0
        if self.locked is not None:   # the lock's plastic join, then the damping
            ke_l = self.locked.energy(self.q_lock[0], self.v_lock[0])[0]
            lock_loss = ke1 - ke_l
            ke1 = self.locked.energy(self.q_lock[-1], self.v_lock[-1])[0]
            hl = float(np.diff(self.t_lock[:2])[0]) if len(self.t_lock) > 1 else 0.0
            work += float(np.sum(np.einsum("ij,ij->i", self.tau_lock[:-1],
                                           self.v_lock[:-1, 6:])) * hl)
        lin, ang = self.momentum_drift()
        P = self.momentum[-1]
        return {
            "scenario": sc.name,
            "controller": self.controller,
            "gains": self.gains,
            "success": ok,
            "reason": reason,
            "outcome": g.outcome,
            "t_outcome_s": g.t_outcome,
            "t_capture_s": sc.t_capture,
            "t_closure_s": g.t_closure,
            "time_to_rigidise_s": self.time_to_rigidise(),
            "peak_contact_force_N": float(g.contact_force.max()),
            "contact_impulse_N_s": impulse,
            "peak_hold_force_N": float(g.hold_force.max()),
            "base_attitude_excursion_deg": float(self.base_attitude_deg().max()),
            "joint_limit_margin_deg": dict(zip(robot.joint_names,
                                               np.degrees(margin).tolist())),
            "final_relative_rates": self.final_rates(),
            "energy": {"kinetic_at_grasp_start_J": ke0, "kinetic_final_J": ke1,
                       "actuator_work_J": work, "lost_at_lock_J": lock_loss,
                       "dissipated_J": ke0 + work - ke1},
            "momentum": {"linear_kg_m_s": P[:3].tolist(), "angular_kg_m2_s": P[3:].tolist(),
                         "linear_drift_rel": lin, "angular_drift_rel": ang},
            "grasp_point": self.prediction,
            "approach": self.plan.summary(),
            "runtime_s": self.runtime,
        }


def _draw_initial(sc: Capture3DScenario):
    """The filter's first guess: the truth plus a draw from P0 (seeded)."""
    tgt = sc.target
    rng = np.random.default_rng(sc.settings["filter_seed"])
    s = np.repeat(sc.sigma0, 3) * rng.standard_normal(12)
    quat = (Rotation.from_quat(tgt.attitude) * Rotation.from_rotvec(s[6:9])).as_quat()
    return sc.filter.initial(tgt.position + s[:3], tgt.velocity + s[3:6], quat,
                             tgt.rate + s[9:12], sc.sigma0)


def interp_rows(t: float, xp: np.ndarray, fp: np.ndarray) -> np.ndarray:
    """``np.interp(t, xp, fp[:, j])`` for every column j at once (the same
    arithmetic: the bracketing interval's slope times the offset)."""
    if t <= xp[0]:
        return fp[0].copy()
    if t >= xp[-1]:
        return fp[-1].copy()
    j = int(np.searchsorted(xp, t, side="right")) - 1
    if t == xp[j]:
        return fp[j].copy()
    slope = (fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j])
    return slope * (t - xp[j]) + fp[j]


def _target_momenta(tgt: Target, times: np.ndarray) -> np.ndarray:
    """The free target's momentum (n, 6) on an evenly spaced grid from 0,
    from one propagation (:meth:`Target.propagate`)."""
    tum = tgt.propagate(times)
    p = tgt.mass * np.asarray(tgt.velocity, float)
    spin = Rotation.from_quat(tum.quat).apply(tum.rate @ tgt.inertia.T)
    return np.hstack([np.broadcast_to(p, (len(times), 3)), np.cross(tum.com, p) + spin])


def target_momentum(tgt: Target, t: float) -> np.ndarray:
    """The free target's momentum at t (linear, angular about the origin)."""
    com, quat, rate = tgt.state_at(t)
    p = tgt.mass * np.asarray(tgt.velocity, float)
    return np.concatenate([p, np.cross(com, p)
                           + Rotation.from_quat(quat).apply(tgt.inertia @ rate)])


def fly_capture_3d(sc: Capture3DScenario, hold: float | None = None,
                   progress=None, controller: str | None = None,
                   approach: Capture3DRun | None = None) -> Capture3DRun:
    """Fly the scenario (``hold`` overrides ``[scenario] hold``) with the
    ``[detumble]`` damping after closure, or the registered ``controller``
    (:mod:`spacearm.mission.laws3d`).

    ``approach``: an earlier flight of the same scenario whose estimation,
    plan and approach flight are taken instead of being flown again (no law
    changes them: every law acts from closure on, and they are seeded), as
    :func:`spacearm.mission.compare3d.fly_controllers` does."""
    from spacearm.mission import laws3d

    law_name = laws3d.DEFAULT if controller is None else laws3d.check_law(controller)
    say = progress or (lambda line: None)
    s = sc.settings
    robot, tgt, fx = sc.robot, sc.target, sc.fixture
    tc = sc.t_capture
    hold = s["hold"] if hold is None else hold
    t0 = tc - s["grasp_lead"]
    if approach is None:
        runtime: dict[str, float] = {}
        samples, track, plan, prediction, TA, QA, VA, PA, UA = _fly_approach(sc, runtime, say)
    else:
        if approach.scenario is not sc:
            raise ValueError("approach: a flight of another scenario")
        runtime = {k: approach.runtime[k] for k in ("estimation", "planning", "approach")}
        samples, track, plan, prediction = (approach.samples, approach.track, approach.plan,
                                            approach.prediction)
        TA, QA, VA, PA, UA = (approach.t_approach, approach.q_approach, approach.v_approach,
                              approach.momentum_approach, approach.tau_approach)
    q, v = QA[-1].copy(), VA[-1].copy()
    kp, kd = s["kp"], s["kd"]
    Hs = robot.generalized_inertia(plan.x0[:robot.nq])

    def control(t, q, v):   # the plan's torque and a joint PD (internal torques)
        qr = interp_rows(t, plan.t, plan.q)
        qdr = interp_rows(t, plan.t, plan.qd)
        ff = interp_rows(t, plan.t_plan, plan.tau)
        return ff + Hs @ (kp * (qr - q[7:]) + kd * (qdr - v[6:]))

    clock = time.perf_counter()
    com, quat, rate = tgt.state_at(t0)
    st = target_state(tgt, com, tgt.velocity, quat, rate)
    taus: list[np.ndarray] = []
    det = sc.detumble
    damp: dict = {}

    def logged(t, q, v):
        tau = control(t, q, v)
        taus.append(tau)
        return tau

    def detumble(t, q, v, t_close, st_now):
        if law_name == "impedance":   # the compliant capture, about the pose at closure
            if "law" not in damp:
                damp["target"] = laws3d.gripper_target(sc, q)
                damp["law"] = laws3d.impedance_law(sc, robot, q, damp["target"], s["dt"],
                                                   laws3d.carrying(sc, q, st_now))
            tau = damp["law"](t, q[7:], v[6:], q[7:])
            taus.append(tau)
            return tau
        if "D" not in damp:
            damp["D"] = det["kd"] * robot.generalized_inertia(q)
        tau = -damp["D"] @ v[6:]
        taus.append(tau)
        return tau

    grasp = fly_grasp(robot, q, v, tgt, st, fx, sc.law, sc.gripper, logged, t0,
                      s["grasp_lead"] + min(hold, det["lock_after"]), h=s["dt"],
                      stop_on_outcome=True,
                      after_closure=detumble)
    tau_g = np.array(taus + [taus[-1]])[:len(grasp.t)]
    runtime["grasp"] = time.perf_counter() - clock
    say(f"grasp: {grasp.outcome} at t = {grasp.t_outcome:g} s")
    # the target's momentum in the grasp run starts from its exact state at t0,
    # the approach's from the same propagation: one history
    run = Capture3DRun(sc, samples, track, plan, TA, QA, VA, PA, UA, grasp, tau_g,
                       prediction, runtime, controller=law_name)
    if "target" in damp:
        run.gains = {"target": list(damp["target"]), **laws3d.gains_of(damp["law"])}
    if grasp.success and hold > det["lock_after"]:
        clock = time.perf_counter()
        _lock_and_detumble(run, hold - det["lock_after"])
        runtime["detumble"] = time.perf_counter() - clock
        say(f"locked at t = {run.t_lock[0]:g} s, detumbled to {run.t_lock[-1]:g} s")
    return run


def _fly_approach(sc: Capture3DScenario, runtime: dict, say) -> tuple:
    """The estimation to t_c, the plan from the estimate and the approach flown
    to the grasp's start (t_c - grasp_lead): what every law shares."""
    s = sc.settings
    robot, tgt, fx = sc.robot, sc.target, sc.fixture
    tc = sc.t_capture
    t0 = tc - s["grasp_lead"]
    clock = time.perf_counter()
    samples = sc.sensor.measure(tgt, tc)
    track = sc.filter.run(_draw_initial(sc), samples)
    runtime["estimation"] = time.perf_counter() - clock
    say(f"estimation: {len(samples.stamp)} samples to t_c = {tc:g} s")

    clock = time.perf_counter()
    first = s["first_plan"]
    fx_plan = fx   # the fixture the servicer plans for: off by [scenario] fixture_error
    if any(s["fixture_error"]):
        fx_plan = dataclasses.replace(fx, position=np.asarray(fx.position, float)
                                      + np.asarray(s["fixture_error"], float))
    predict = predictor_from_track(tgt, fx_plan, sc.filter, track, None,
                                   tc + sc.approach.hold_time
                                   + 1.0)
    plan = plan_approach_3d(robot, sc.q0, tgt, sc.approach, s["approach_step"],
                            predict=lambda t: predict(max(t, first)))
    runtime["planning"] = time.perf_counter() - clock
    say(f"approach: {len(plan.replans)} plans from the estimate")
    # the grasp point predicted at t_c by the last re-plan's estimate, beside the truth
    t_last = float(plan.replans[-1]) if len(plan.replans) else first
    pred = sc.filter.predict_fixture(track.at(max(t_last, first)), fx_plan, tc)
    com, quat, rate = tgt.state_at(tc)
    p_true, v_true, _ = tgt.fixture_motion(com, quat, rate)
    prediction = {"from_estimate_at_s": max(t_last, first), **pred.beside(p_true, v_true)}

    nj = robot.n_joints
    Hs = robot.generalized_inertia(plan.x0[:robot.nq])
    kp, kd = s["kp"], s["kd"]

    clock = time.perf_counter()
    h = s["approach_step"]
    n = max(1, int(round(t0 / h)))
    h = t0 / n
    x = plan.x0
    q, v = x[:robot.nq].copy(), x[robot.nq:].copy()
    TA = h * np.arange(n + 1)
    QA, VA = np.empty((n + 1, robot.nq)), np.empty((n + 1, robot.nv))
    PA, UA = np.empty((n + 1, 6)), np.zeros((n + 1, nj))
    PA[:] = _target_momenta(tgt, TA)
    # the compiled loop: the Robot's RK4 under control()'s torques
    law = TrackingLaw(plan.t, plan.q, plan.qd, plan.t_plan, plan.tau, Hs, np.array([kp, kd]))
    QA, VA, PA, UA = tracked(robot, q, v, law, TA, PA)
    runtime["approach"] = time.perf_counter() - clock
    say(f"approach flown to t = {t0:g} s")
    return samples, track, plan, prediction, TA, QA, VA, PA, UA


def _lock_and_detumble(run: Capture3DRun, duration: float) -> None:
    """The jaws lock: the target becomes part of the gripper link (a rigid
    join, :meth:`Robot.with_payload`) in a plastic join that keeps the
    generalized momentum (so the total momentum; the hold's small relative
    motion is lost, reported); then the joint damping of
    ``[detumble]`` (or the run's registered law, :mod:`spacearm.mission.laws3d`)
    on the robot carrying it, by the Robot's compiled RK4, in a compiled loop
    (:func:`grasp_kernel.damped`, :func:`grasp_kernel.law_driven`)."""
    from spacearm.mission import laws3d

    sc, g = run.scenario, run.grasp
    robot, tgt, det = sc.robot, sc.target, sc.detumble
    q, v, s = g.q[-1].copy(), g.v[-1].copy(), g.target[-1]
    T = robot.frame_pose(q, sc.gripper.link)
    Rg, pg = T[:3, :3], T[:3, 3]
    R = Rotation.from_quat(s[S_Q:S_Q + 4]).as_matrix()
    c_local = Rg.T @ (s[S_C:S_C + 3] - pg)
    R_local = Rg.T @ R
    locked = robot.with_payload(sc.gripper.link, tgt.mass, c_local,
                                R_local @ tgt.inertia @ R_local.T)
    # the plastic join: the generalized momentum kept, M_l v_l = M v + J_c^T h_t
    # (J_c the gripper Jacobian moved to the target's centre of mass, h_t its
    # momentum there): the total momentum is kept, the energy can only drop
    J = robot.jacobian(q, sc.gripper.link)
    r = s[S_C:S_C + 3] - pg
    Jc = J.copy()
    Jc[:3] = J[:3] + np.cross(J[3:].T, r).T          # v_c = v_o + w x r
    w_t = R @ (tgt.inertia_inv @ (R.T @ s[S_H:S_H + 3]))
    h_t = np.concatenate([s[S_P:S_P + 3], R @ tgt.inertia @ R.T @ w_t])
    v = np.linalg.solve(locked.mass_matrix(q), robot.mass_matrix(q) @ v + Jc.T @ h_t)
    D = det["kd"] * locked.generalized_inertia(q)
    h = det["step"]
    n = max(1, int(round(duration / h)))
    law = None
    if run.controller == "impedance":
        target = tuple(run.gains["target"])
        law = laws3d.impedance_law(sc, locked, q, target, h)
    elif run.controller != laws3d.DEFAULT:
        law = laws3d.joint_law(run.controller, locked, q, duration, h)
    if law is not None:
        run.gains = {**run.gains, **laws3d.gains_of(law)}
    qr = q[robot.nq - robot.n_joints:].copy()
    t0 = float(g.t[-1])
    TL = t0 + h * np.arange(n + 1)
    if law is None:   # the compiled loop: the locked robot's RK4 under tau = -D qd
        QL, VL, PL, UL = damped(locked, q, v, D, h, n)
    else:   # the compiled loop under the law's step, held over h, the plant at h / SUBSTEPS
        QL, VL, PL, UL = law_driven(locked, q, v, law, qr, TL, h, laws3d.SUBSTEPS)
    run.locked, run.t_lock, run.q_lock, run.v_lock = locked, TL, QL, VL
    run.momentum_lock, run.tau_lock, run.lock_pose = PL, UL, (c_local, R_local)


PLOTS = ("contact.png", "rates.png", "base.png", "torques.png", "momentum.png")


def save_plots_3d(run: Capture3DRun, out: Path, prefix: str = "",
                  rates: bool = True) -> list[str]:
    """The plots of a 3-D capture into ``out``: contact and hold force, true
    and estimated target body rates with 3-sigma bands (unless not
    ``rates``), the servicer's attitude excursion, joint torques, the
    momentum's change; each file's name after ``prefix``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    g, sc = run.grasp, run.scenario
    files = []

    def save(fig, name):
        fig.tight_layout()
        name = name if name == "rates.png" else prefix + name
        fig.savefig(out / name, dpi=90)
        plt.close(fig)
        files.append(name)

    fig, ax = plt.subplots(figsize=(7, 3.5))
    ax.plot(g.t, g.contact_force, label="contact (normal) [N]")
    ax.plot(g.t, g.hold_force, label="hold [N]")
    if math.isfinite(g.t_closure):
        ax.axvline(g.t_closure, color="k", lw=0.8, ls="--", label="closure")
    ax.set_xlabel("t [s]")
    ax.legend()
    save(fig, "contact.png")

    if rates:
        est = run.track.estimates
        te = np.array([e.t for e in est])
        we = np.degrees(np.array([e.rate for e in est]))
        se = np.degrees(np.array([e.sigma()[9:12] for e in est]))
        order = np.argsort(run.samples.arrival, kind="stable")
        wt = np.degrees(run.samples.rate_true[order])
        fig, axes = plt.subplots(3, 1, figsize=(7, 6), sharex=True)
        for i, ax in enumerate(axes):
            ax.fill_between(te, we[:, i] - 3 * se[:, i], we[:, i] + 3 * se[:, i], alpha=0.3,
                            label="estimate +- 3 sigma")
            ax.plot(te, we[:, i], lw=0.8, label="estimate")
            ax.plot(te, wt[:, i], "k", lw=0.8, label="truth")
            ax.set_ylabel(f"w_{'xyz'[i]} [deg/s]")
        axes[0].legend(fontsize=7)
        axes[-1].set_xlabel("t [s] (body frame)")
        save(fig, "rates.png")

    t = run.t
    fig, ax = plt.subplots(figsize=(7, 3.5))
    ax.plot(t, run.base_attitude_deg())
    ax.set_xlabel("t [s]")
    ax.set_ylabel("servicer attitude excursion [deg]")
    save(fig, "base.png")

    fig, ax = plt.subplots(figsize=(7, 3.5))
    ax.plot(t, run.tau)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("joint torque [N m]")
    ax.legend(sc.robot.joint_names, fontsize=6, ncol=4)
    save(fig, "torques.png")

    P = run.momentum
    fig, ax = plt.subplots(figsize=(7, 3.5))
    ax.semilogy(t, np.abs(P[:, :3] - P[0, :3]).max(axis=1) / np.linalg.norm(P[0, :3])
                + 1e-18, label="linear")
    ax.semilogy(t, np.abs(P[:, 3:] - P[0, 3:]).max(axis=1) / np.linalg.norm(P[0, 3:])
                + 1e-18, label="angular")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("momentum change (relative)")
    ax.legend()
    save(fig, "momentum.png")
    return files
