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
See ``docs/mission.md``.
"""

from spacearm.mission.capture import Impact, grasp, system_momentum
from spacearm.mission.debris import Debris
from spacearm.mission.planning import ApproachPlan, PlanningError, plan_approach
from spacearm.mission.run import ControllerRun, Mission, fly, fly_all, mass_sweep
from spacearm.mission.scenario import (
    CAPTURE_SCHEMA,
    COMPARED,
    CaptureScenario,
    build_capture,
    load_capture,
)

__all__ = [
    "CAPTURE_SCHEMA", "COMPARED", "ApproachPlan", "CaptureScenario", "ControllerRun", "Debris",
    "Impact", "Mission", "PlanningError", "build_capture", "fly", "fly_all", "grasp",
    "load_capture", "mass_sweep", "plan_approach", "system_momentum",
]
