"""The debris-capture mission: approach, grasp a tumbling target, stabilise.

``spacearm mission capture`` flies it from the packaged scenario
(``scenarios/data/capture.toml``); in Python:

>>> from spacearm.mission import load_capture, fly_all
>>> mission = fly_all(load_capture("capture"))
>>> mission.runs["nsmctc"].metrics["capture"]["position_error_m"]

Modules: ``debris`` (the tumbling target), ``planning`` (the approach
reference through the generalized Jacobian), ``capture`` (the impact),
``run`` (the phases, the comparison, the mass sweep), ``scenario`` (the TOML
schema and loader), ``figures`` and ``report`` (GIF, plots, report.html).

The 3-D capture's foundations (issue 19; not yet flown by the mission):
``target`` (a rigid body tumbling torque-free, its grasp fixtures),
``sensing`` (the servicer's pose sensor), ``estimation`` (the target's MEKF)
``contact`` (compliant contact in physical units) and ``approach`` (the
free-floating arm's gripper onto a fixture at t_c, in pose and twist, from
the estimate, re-planned) and ``gripper`` (the gripper's contact spheres on the
fixture and the hold, on the Robot's free-floating dynamics).
See ``docs/mission.md``.
"""

from spacearm.mission.approach import (
    Approach3DPlan,
    Approach3DSettings,
    FixtureMotion,
    approach_from_table,
    plan_approach_3d,
)
from spacearm.mission.capture import Impact, grasp, system_momentum
from spacearm.mission.contact import ContactLaw, contact_from_table
from spacearm.mission.debris import Debris
from spacearm.mission.estimation import Estimate, TargetFilter, estimator_from_table
from spacearm.mission.planning import ApproachPlan, PlanningError, plan_approach
from spacearm.mission.run import ControllerRun, Mission, fly, fly_all, mass_sweep
from spacearm.mission.scenario import (
    CAPTURE_SCHEMA,
    COMPARED,
    CaptureScenario,
    build_capture,
    load_capture,
)
from spacearm.mission.sensing import PoseSensor, pose_sensor_from_table
from spacearm.mission.target import Fixture, Target, load_target, target_from_table

__all__ = [
    "CAPTURE_SCHEMA", "COMPARED", "Approach3DPlan", "Approach3DSettings", "ApproachPlan",
    "CaptureScenario", "ContactLaw", "ControllerRun", "Debris", "Estimate", "Fixture",
    "FixtureMotion", "Impact", "Mission", "PlanningError", "PoseSensor", "Target",
    "TargetFilter", "approach_from_table", "build_capture", "contact_from_table",
    "estimator_from_table", "fly", "fly_all", "grasp", "load_capture", "load_target",
    "mass_sweep", "plan_approach", "plan_approach_3d", "pose_sensor_from_table",
    "system_momentum", "target_from_table",
]
