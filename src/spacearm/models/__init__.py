"""Plants: the paper's arm (fixed base, free-floating base) in closed form, and any
URDF tree (``Robot``) on a fixed, planar or free-flying base."""

from spacearm.models.fixed_base import FixedBaseArm
from spacearm.models.free_floating import FreeFloatingArm
from spacearm.models.params import ArmParams, BaseParams, Payload
from spacearm.models.plant import JointModel, Plant
from spacearm.models.robot import Robot, packaged_robots

MODELS = {"fixed": FixedBaseArm, "free-floating": FreeFloatingArm}

__all__ = ["ArmParams", "BaseParams", "FixedBaseArm", "FreeFloatingArm", "JointModel", "MODELS",
           "Payload", "Plant", "Robot", "packaged_robots"]
