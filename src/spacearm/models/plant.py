"""The plant protocol: what the simulator and the controllers need of a model.

``FixedBaseArm``, ``FreeFloatingArm`` (the paper's two-link arm in closed
form) and ``Robot`` (any URDF tree) implement it; every caller sizes itself
from it instead of asking which class it has.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from spacearm.validation import SpacearmError


@runtime_checkable
class Plant(Protocol):
    """A simulated plant.

    Attributes
    ----------
    plant_code : int
        ``models.compiled.PLANT_*``: which compiled dynamics run it.
    n_joints : int
        Actuated joints (the controller sees their positions and rates).
    state_size : int
        Length of the state vector ``x``.
    state_names : tuple of str
    joint_index : (int, int)
        Index in ``x`` of the first joint position and of the first joint rate;
        the joints are consecutive from there.
    vector : (P,) float array
        The parameters packed for the compiled dynamics.
    topology : (B, 4) int array
        The tree of :mod:`spacearm.models.spatial` (a placeholder row for the
        closed forms).
    """

    plant_code: int
    n_joints: int
    state_size: int
    state_names: tuple[str, ...]
    joint_index: tuple[int, int]

    @property
    def vector(self) -> np.ndarray: ...

    @property
    def topology(self) -> np.ndarray: ...

    def start_state(self, q0, qd0) -> np.ndarray:
        """The state with joints at (q0, qd0): a floating base at zero momentum."""

    def joint_state(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(q, qd) of a state, or of an (..., state_size) array of states."""

    def mass_matrices(self, q: np.ndarray) -> np.ndarray:
        """The joint-space inertia (H* for a floating base) along an (N, n) path."""

    def plant_work_size(self) -> int:
        """Scratch floats of one run's dynamics."""


@runtime_checkable
class JointModel(Protocol):
    """The joint-space model a controller holds of its plant."""

    joint_model_code: int
    n_joints: int

    @property
    def vector(self) -> np.ndarray: ...

    @property
    def topology(self) -> np.ndarray: ...

    def model_work_size(self) -> int: ...


NO_TOPOLOGY = np.zeros((1, 4), dtype=np.int64)


def check_plant(plant, name: str = "plant") -> Plant:
    if not isinstance(plant, Plant):
        raise SpacearmError(
            f"{name}: expected FixedBaseArm, FreeFloatingArm or Robot, got {type(plant).__name__}")
    return plant
