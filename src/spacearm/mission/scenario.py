"""The capture scenario: a TOML file, validated on load like the tracking ones.

>>> sc = load_capture("capture")          # packaged, or a path to a .toml
>>> plan = sc.plan()                      # checks reach and safety first
>>> ctrl = sc.controller("nsmctc")

Angles are in degrees in the file (keys ending ``_deg``; rates ``_deg_s``),
everything else SI.  ``[scenario] kind = "capture"`` tells the capture
scenarios apart from the tracking ones (each loader refuses the other kind).
See ``docs/mission.md`` for every key.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from spacearm.controllers import CONTROLLERS, Controller
from spacearm.mission.debris import Debris
from spacearm.mission.planning import ApproachPlan, PlanningError, chain_to, plan_approach
from spacearm.models import ArmParams, BaseParams, FixedBaseArm, FreeFloatingArm, Robot
from spacearm.scenarios import (
    _controller_fields,
    _robot,
    _robot_defaults,
    load_document,
    make_controller,
)
from spacearm.scenarios.schema import (
    Field,
    ScenarioError,
    check_timing,
    dump_toml,
    require_scenario_table,
    validate,
)
from spacearm.scenarios.sections import (
    ACTUATOR,
    ARM,
    BASE,
    LIMITS,
    NONNEG,
    PLANT,
    POS,
    ROBOT,
    SENSOR,
    header,
    true_arm,
    with_defaults,
)
from spacearm.simulation import Actuator, JointLimits, Sensor
from spacearm.trajectories import Quintic
from spacearm.validation import SpacearmError

# the controllers compared by default (the order of the report's table)
COMPARED = ("ctc", "smc", "nsmctc")


def _gain_fields(cls: type[Controller]) -> dict[str, Field]:
    """The tracking scenarios' schema of a controller's table, plus its
    optional numeric fields (default None, e.g. NSMCTC's ``slope_max``)."""
    out = _controller_fields(cls)
    for f in dataclasses.fields(cls):
        if f.name not in out and f.name not in ("model", "sample_time") and f.default is None:
            out[f.name] = Field("float", lo=0.0, lo_open=True)
    return out


CAPTURE_SCHEMA: dict[str, dict[str, Any]] = {
    "scenario": {
        **header("capture"),
        "dt": Field("float", 1e-3, **POS, hi=0.1, doc="RK4 step [s]"),
        "sample_time": Field("float", 1e-3, **POS, hi=0.1, doc="control period [s]"),
    },
    # any chaser from a URDF (instead of [arm] and [base]) on a planar or free
    # base, and the link that grasps
    "robot": {**with_defaults(ROBOT, base="free"),
              "gripper": Field("str", doc="the link that grasps (default: the deepest link "
                                          "the last joint carries)")},
    # the chaser's links as its controllers know them (no gravity)
    "arm": with_defaults(ARM, m=(10.0, 10.0), lc=(0.5, 0.5), I=(10.0 / 12.0, 10.0 / 12.0)),
    "plant": PLANT,  # the true links, relative to [arm]
    "base": BASE,
    "debris": {
        "mass": Field("float", 10.0, **POS, hi=1e5),
        "mass_sweep": Field("floats", (), **POS, hi=1e5),
        "radius": Field("float", 0.3, **POS, hi=100.0),
        "inertia": Field("float", **NONNEG),
        "spin_deg_s": Field("float", 17.0, lo=-3600.0, hi=3600.0),
        "centre": Field("floats", size=2),
        "velocity": Field("floats", (0.0, 0.0), size=2),
        "grasp_angle_deg": Field("float"),
        # the planner's error on where the grasp point is at t_c [m]: the approach
        # aims at the true grasp point shifted by it (0: perfect knowledge)
        "grasp_error": Field("floats", (0.0, 0.0), size=2, lo=-100.0, hi=100.0),
        # the height of the plane it moves in [m] (a chaser on a free base)
        "plane_z": Field("float", 0.0, lo=-1e3, hi=1e3),
    },
    "approach": {
        "q0_deg": Field("joints", (-20.0, 120.0)),
        "t_capture": Field("float", 9.0, **POS, hi=3600.0),
        "ik_gain": Field("float", 20.0, **NONNEG, hi=1e4),
        "min_sigma": Field("float", 0.05, **POS),
        "reach_margin": Field("float", 0.02, lo=0.0, hi=0.5),
    },
    "capture": {
        "tol_pos": Field("float", 0.03, **POS),
        "tol_vel": Field("float", 0.05, **POS),
    },
    "stow": {
        "q_deg": Field("joints", (20.0, 100.0)),
        "duration": Field("float", 10.0, **POS, hi=3600.0),
        "hold": Field("float", 6.0, **NONNEG, hi=3600.0),
    },
    # the sensor after the capture draws from seed + 1
    "sensor": {**SENSOR, "seed": Field("int", 0, lo=0, hi=2**31 - 2)},
    "actuator": with_defaults(ACTUATOR, on_limit="fail"),
    "limits": {
        **LIMITS,
        "lower_deg": Field("joints", (-170.0, -170.0), lo=-360.0, hi=360.0),
        "upper_deg": Field("joints", (170.0, 170.0), lo=-360.0, hi=360.0),
    },
    "controllers": {name: _gain_fields(cls) for name, cls in CONTROLLERS.items()},
    "metrics": {
        "settle_band_deg": Field("float", 0.5, **POS),
        "settle_rate_deg_s": Field("float", 0.5, **POS),
    },
    "animation": {
        "controller": Field("str", "nsmctc", choices=tuple(CONTROLLERS)),
        "frames": Field("int", 100, lo=2, hi=1000),
        "px_per_m": Field("float", 120.0, lo=20.0, hi=1000.0),
        "fps": Field("float", 10.0, lo=1.0, hi=50.0),
    },
}


# the keys that set what a planning check refused (PlanningError.cause)
PLANNING_KEYS = {
    "t_capture": "[approach] t_capture",
    "reach": "[debris] centre",
    "singular": "[debris] centre or [approach] min_sigma",
    "ik": "[approach] ik_gain",
    "limits": "[limits] lower_deg/upper_deg or [approach] q0_deg",
    "torque": "[actuator] tau_max or [approach] t_capture",
    "clearance": "[debris] grasp_angle_deg or [approach] q0_deg",
}


@dataclass
class CaptureScenario:
    """A loaded, validated capture scenario and the objects it builds."""

    name: str
    source: str
    doc: dict
    model: Robot                    # the nominal chaser (the planner's model)
    plant: Robot                    # the true chaser
    debris: Debris                  # the true debris
    q0: np.ndarray                  # [rad]
    t_capture: float
    dt: float
    sample_time: float
    stow_q: np.ndarray              # [rad]
    stow_duration: float
    hold: float
    sensor: Sensor
    actuator: Actuator
    on_limit: str
    limits: JointLimits
    bound: float
    tol_pos: float
    tol_vel: float
    mass_sweep: tuple[float, ...]
    metrics: dict = field(default_factory=dict)
    animation: dict = field(default_factory=dict)
    controller_model: object = None  # the controllers' model (default: ``model``, GIM)
    gripper: str = "end_effector"    # the link that grasps

    @property
    def t_final(self) -> float:
        return self.t_capture + self.stow_duration + self.hold

    def controller(self, name: str, **overrides) -> Controller:
        """The named controller with the scenario's gains, on the scenario's
        controller model (the GIM of the nominal chaser by default)."""
        model = self.controller_model if self.controller_model is not None else self.model
        return make_controller(self.doc, self.source, name, model, self.sample_time,
                               **overrides)

    def plan(self) -> ApproachPlan:
        """The approach reference (raises before any simulation if unsafe).

        A :class:`PlanningError` names the scenario file and the key(s) to change.
        """
        a = self.doc["approach"]
        err = self.doc["debris"]["grasp_error"]
        believed = dataclasses.replace(self.debris, centre=(self.debris.centre[0] + err[0],
                                                            self.debris.centre[1] + err[1]))
        try:
            return plan_approach(self.model, self.q0, believed, self.t_capture,
                                 self.sample_time, gripper=self.gripper, limits=self.limits,
                                 tau_max=self.actuator.tau_max, ik_gain=a["ik_gain"],
                                 min_sigma=a["min_sigma"], reach_margin=a["reach_margin"])
        except PlanningError as exc:
            keys = PLANNING_KEYS.get(exc.cause)
            where = f"{self.source}: {keys}" if keys else self.source
            raise PlanningError(f"{where}: {exc}", exc.cause) from None

    def stow_reference(self, q_capture) -> Quintic:
        """Rest-to-rest quintic from the joints at capture to the stow pose,
        then holding it."""
        q_capture = tuple(float(v) for v in q_capture)
        return Quintic(times=(self.t_capture, self.t_capture + self.stow_duration),
                       waypoints=(q_capture, tuple(self.stow_q)))

    def sensor_after_capture(self) -> Sensor:
        """The same sensor, another noise stream for the second phase."""
        return dataclasses.replace(self.sensor, seed=self.sensor.seed + 1)

    def to_toml(self, header: str = "") -> str:
        return dump_toml(self.doc, header)

    def parameters(self) -> dict:
        """The physical set-up, for the report."""
        d = self.debris
        tl = self.plant.two_link
        chaser = ({"arm": dataclasses.asdict(tl.arm), "base": dataclasses.asdict(tl.base)}
                  if tl is not None else
                  {"robot": {"name": self.plant.name, "source": self.plant.source,
                             "base": self.plant.base, "joints": list(self.plant.joint_names),
                             "gripper": self.gripper,
                             "total_mass_kg": self.plant.total_mass}})
        return {
            **chaser,
            "debris": {"mass": d.mass, "radius": d.radius, "inertia": d.inertia,
                       "spin_deg_s": math.degrees(d.spin), "centre_at_capture": d.centre,
                       "velocity": d.velocity,
                       "grasp_angle_deg": math.degrees(d.grasp_angle)},
        }


def load_capture(name_or_path: str | Path) -> CaptureScenario:
    """Load and validate a capture scenario (packaged name or TOML path)."""
    path, raw = load_document(name_or_path)
    kind = require_scenario_table(raw, str(path)).get("kind")
    if kind != "capture":
        raise ScenarioError(
            f"{path}: [scenario] kind is {kind!r}; 'spacearm mission' takes a capture "
            "scenario (kind = \"capture\"); tracking scenarios go to 'spacearm simulate'")
    return build_capture(raw, str(path))


def default_gripper(robot) -> str:
    """The link that grasps when a scenario names none: the deepest link that
    the last actuated joint carries (its end effector, fixed to it, if any)."""
    parents = dict(zip(robot.link_names, robot.parents))
    last = robot.tree.joint_link[-1]

    def depth(link):   # links from ``last`` down to ``link`` (None: not below it)
        k = 0
        while link is not None and link != last:
            link, k = parents[link], k + 1
        return k if link == last else None

    below = [(depth(link), i, link) for i, link in enumerate(robot.link_names)
             if depth(link) is not None]
    return max(below)[2]


def _chaser(robot, doc: dict, source: str, built):
    """(nominal, true, controllers' model, gripper) of a validated document:
    the two-link arm of ``[arm]`` and ``[base]``, or the robot of ``[robot]``
    scaled by ``[plant]`` (one path from either table to a Robot)."""
    plant = doc["plant"]
    if robot is not None:
        for section in ("arm", "base"):
            del doc[section]
        if robot.base not in ("planar", "free"):
            raise ScenarioError(f"{source}: [robot] base: a capture needs a planar or free "
                                f"base, got {robot.base!r}")
        links = robot.link_names
        gripper = doc["robot"].get("gripper") or default_gripper(robot)
        if gripper not in links:
            raise ScenarioError(f"{source}: [robot] gripper: expected one of "
                                f"{', '.join(links)}, got {gripper!r}")
        true_plant = built("[plant]", lambda: robot.scaled(plant["mass_scale"],
                                                           plant["inertia_scale"]))
        ctrl_model = robot if plant["controller_model"] == "gim" else robot.fixed_base_model()
        return robot, true_plant, ctrl_model, gripper
    del doc["robot"]
    arm, base = doc["arm"], doc["base"]
    nominal = built("[arm]", lambda: ArmParams(m=arm["m"], l=arm["l"], lc=arm["lc"],
                                               I=arm["I"], g=0.0))
    # a product of two valid scales can underflow to 0: name both tables
    real = built("[arm] with [plant] mass_scale, inertia_scale:",
                 lambda: true_arm(nominal, plant))
    bp = built("[base]", lambda: BaseParams(m=base["m"], I=base["I"], mount=base["mount"]))
    model = FreeFloatingArm(nominal, bp)
    ctrl_model = model if plant["controller_model"] == "gim" else FixedBaseArm(nominal)
    return model, FreeFloatingArm(real, bp), ctrl_model, "end_effector"


def build_capture(raw: dict, source: str) -> CaptureScenario:
    """Validate a parsed capture document and build its objects."""
    require_scenario_table(raw, source)
    robot = _robot(raw, source, CAPTURE_SCHEMA["robot"])
    n = 2 if robot is None else robot.n_joints
    doc = validate(raw, CAPTURE_SCHEMA, source, n)
    sc, deb = doc["scenario"], doc["debris"]
    app, stow, act, lim = doc["approach"], doc["stow"], doc["actuator"], doc["limits"]
    if "name" not in sc:
        sc["name"] = Path(source).stem
    if "centre" not in deb:
        raise ScenarioError(f"{source}: [debris] centre: missing (the debris' centre of mass "
                            "at the capture time, [x, y] in m)")
    check_timing(source, sc["dt"], sc["sample_time"])
    for key, sect in (("t_capture", "approach"), ("duration", "stow")):
        v = doc[sect][key]
        k = round(v / sc["sample_time"])
        if k < 2 or abs(k * sc["sample_time"] - v) > 1e-9 * max(v, 1.0):
            raise ScenarioError(f"{source}: [{sect}] {key}: expected a whole number (>= 2) of "
                                f"control periods of {sc['sample_time']:g} s, got {v:g}")

    def built(section: str, make):
        """``make()``; a parameter class's error names the file and the table(s)."""
        try:
            return make()
        except SpacearmError as exc:
            raise ScenarioError(f"{source}: {section} {exc}") from None

    if robot is not None:
        _robot_defaults(raw, doc, robot)   # the URDF's limits and efforts
    model, true_plant, ctrl_model, gripper = _chaser(robot, doc, source, built)
    try:
        sensor = Sensor(noise_q=doc["sensor"]["noise_q"], noise_qd=doc["sensor"]["noise_qd"],
                        delay=doc["sensor"]["delay"], seed=doc["sensor"]["seed"])
        actuator = Actuator(effectiveness=act["effectiveness"], tau_max=act["tau_max"],
                            on_limit=act["on_limit"])
    except SpacearmError as exc:
        raise ScenarioError(f"{source}: {exc}") from None
    lo, hi = lim["lower_deg"], lim["upper_deg"]
    for j in range(n):
        if not lo[j] < hi[j]:
            raise ScenarioError(f"{source}: [limits] lower_deg[{j}]: expected below "
                                f"upper_deg[{j}] = {hi[j]:g}, got {lo[j]:g}")
    limits = JointLimits(lower=tuple(np.radians(lo)), upper=tuple(np.radians(hi)))
    for key, q in (("[approach] q0_deg", app["q0_deg"]), ("[stow] q_deg", stow["q_deg"])):
        for j in range(n):
            if not lo[j] < q[j] < hi[j]:
                raise ScenarioError(
                    f"{source}: {key}[{j}]: expected inside the safe region of joint {j + 1} "
                    f"({lo[j]:g}, {hi[j]:g}) deg, got {q[j]:g}")

    # debris: given at the capture time; grasp point facing the shoulder by default
    centre = np.asarray(deb["centre"], float)
    t_c = app["t_capture"]
    if "grasp_angle_deg" in deb:
        grasp_angle = math.radians(deb["grasp_angle_deg"])
    else:   # the base starts at the origin, at rest, with the joints at q0
        x0 = model.start_state(np.radians(app["q0_deg"]))
        shoulder = model.frame_pose(x0[:model.nq], chain_to(model, gripper)[0])[:2, 3]
        d = shoulder - centre
        if np.linalg.norm(d) < 1e-9:
            raise ScenarioError(f"{source}: [debris] centre: on the shoulder")
        grasp_angle = math.atan2(d[1], d[0])
    inertia = deb.get("inertia", Debris.disc_inertia(deb["mass"], deb["radius"]))
    debris = Debris(mass=deb["mass"], radius=deb["radius"], inertia=inertia,
                    spin=math.radians(deb["spin_deg_s"]), centre=tuple(centre),
                    velocity=tuple(deb["velocity"]), grasp_angle=grasp_angle, t_capture=t_c,
                    plane_z=deb["plane_z"])
    scenario = CaptureScenario(
        name=sc["name"], source=source, doc=doc, model=model, plant=true_plant, debris=debris,
        q0=np.radians(app["q0_deg"]), t_capture=t_c, dt=sc["dt"],
        sample_time=sc["sample_time"], stow_q=np.radians(stow["q_deg"]),
        stow_duration=stow["duration"], hold=stow["hold"], sensor=sensor, actuator=actuator,
        on_limit=act["on_limit"], limits=limits, bound=lim["bound"],
        tol_pos=doc["capture"]["tol_pos"], tol_vel=doc["capture"]["tol_vel"],
        mass_sweep=tuple(deb["mass_sweep"]), metrics=doc["metrics"],
        animation=doc["animation"], controller_model=ctrl_model, gripper=gripper)
    for name in CONTROLLERS:   # a bad gain fails at load, naming its table
        scenario.controller(name)
    return scenario


__all__ = ["CAPTURE_SCHEMA", "COMPARED", "CaptureScenario", "build_capture", "load_capture"]
