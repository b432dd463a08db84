"""Plants: the fixed-base arm of the paper and the free-floating extension."""

from spacearm.models.fixed_base import FixedBaseArm
from spacearm.models.free_floating import FreeFloatingArm
from spacearm.models.params import ArmParams, BaseParams, Payload
from spacearm.models.robot import Robot, packaged_robots

MODELS = {"fixed": FixedBaseArm, "free-floating": FreeFloatingArm}

__all__ = ["ArmParams", "BaseParams", "FixedBaseArm", "FreeFloatingArm", "MODELS", "Payload",
           "Robot", "packaged_robots"]
