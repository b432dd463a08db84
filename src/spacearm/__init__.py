"""spacearm: control of space manipulators for active debris removal."""

from spacearm.controllers import CONTROLLERS, CTC, NSMCTC, PD, SMC
from spacearm.disturbances import SineDisturbance
from spacearm.models import (
    ArmParams,
    BaseParams,
    FixedBaseArm,
    FreeFloatingArm,
    Payload,
    Robot,
)
from spacearm.simulation import Actuator, JointLimits, Sensor, SimResult, simulate, simulate_batch
from spacearm.trajectories import TRAJECTORIES, Quintic, SetPoint, Sine, Tabulated

__version__ = "0.1.0"

# spacearm/Tracking-v0 and spacearm/Capture-v0, when gymnasium is installed
# (the [gym] extra); nothing is imported from gymnasium otherwise
from spacearm.envs import register_envs as _register_envs  # noqa: E402

_register_envs()

__all__ = [
    "CONTROLLERS", "CTC", "NSMCTC", "PD", "SMC", "TRAJECTORIES", "Actuator", "ArmParams",
    "BaseParams", "FixedBaseArm", "FreeFloatingArm", "JointLimits", "Payload", "Quintic", "Robot",
    "Sensor", "SetPoint", "SimResult", "Sine", "SineDisturbance", "Tabulated", "simulate",
    "simulate_batch",
]
