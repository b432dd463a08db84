"""Joint reference trajectories, and the one registry of the ones scenarios name.

Each trajectory gives q_d, qd_d, qdd_d analytically (:mod:`.base`).  The
registry :data:`TRAJECTORIES` maps a name to its :class:`TrajectoryType`:
the ``[scenario] trajectory`` choices, the ``[trajectory.NAME]`` tables of
the scenario schema, the CLI's ``--trajectory`` choices and the references a
scenario builds are read from it.

Adding a trajectory type is one file (the Trajectory subclass and its
TrajectoryType) and one :func:`register` line here.
"""

from spacearm.trajectories.base import Trajectory, TrajectoryType
from spacearm.trajectories.quintic import POLY, Quintic
from spacearm.trajectories.setpoint import SETPOINT, SetPoint
from spacearm.trajectories.sine import SINE, Sine
from spacearm.trajectories.tabulated import Tabulated
from spacearm.validation import SpacearmError

TRAJECTORIES: dict[str, TrajectoryType] = {}


def register(kind: TrajectoryType) -> TrajectoryType:
    """Add a trajectory type (its name must be new)."""
    if not isinstance(kind, TrajectoryType):
        raise SpacearmError(f"register: expected a TrajectoryType, got {kind!r}")
    if kind.name in TRAJECTORIES and TRAJECTORIES[kind.name] is not kind:
        raise SpacearmError(f"register: the trajectory name {kind.name!r} is taken")
    TRAJECTORIES[kind.name] = kind
    return kind


register(SINE)
register(POLY)
register(SETPOINT)

__all__ = ["TRAJECTORIES", "Quintic", "SetPoint", "Sine", "Tabulated", "Trajectory",
           "TrajectoryType", "register"]
