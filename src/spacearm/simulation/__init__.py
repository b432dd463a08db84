"""The closed-loop simulator: compiled kernel, hardware models, results."""

from spacearm.simulation.hardware import Actuator, JointLimits, Sensor
from spacearm.simulation.simulate import SimResult, simulate, simulate_batch

__all__ = ["Actuator", "JointLimits", "Sensor", "SimResult", "simulate", "simulate_batch"]
