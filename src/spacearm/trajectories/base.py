"""What every joint reference shares: the Trajectory contract and the registry entry.

A trajectory maps an array of times ``t`` (N,) to three (N, n) arrays, q_d,
qd_d and qdd_d, n its number of joints (:attr:`Trajectory.n_joints`; 1 when
every per-joint field is one number, which the simulator broadcasts to every
joint).  The simulator samples it once per control period.

A trajectory that scenarios can name is a :class:`TrajectoryType`: its name,
its ``[trajectory.NAME]`` table (keys with units, angles in degrees as in the
file) and how the table builds it.  A per-joint key in degrees ``KEY_deg``
may have an SI twin ``KEY`` (rad or m, by joint type): degrees apply to
revolute joints only, so a robot with a prismatic joint takes the SI key.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from spacearm.fields import Field
from spacearm.validation import SpacearmError


class Trajectory:
    """Base: ``evaluate(t) -> (q_d, qd_d, qdd_d)``."""

    def evaluate(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        raise NotImplementedError

    def __call__(self, t):
        return self.evaluate(t)

    @property
    def n_joints(self) -> int:
        return self.evaluate(np.zeros(1))[0].shape[1]


def _joints(*named) -> None:
    """Per-joint fields of one trajectory have one common length (or are one
    number); the first field that differs is named."""
    sizes = [(name, len(v)) for name, v in named if isinstance(v, tuple)]
    for name, size in sizes[1:]:
        if size != sizes[0][1]:
            raise SpacearmError(f"{name}: expected {sizes[0][1]} values (one per joint, as "
                                f"{sizes[0][0]}), got {size}")


def si(table: dict, key: str) -> np.ndarray:
    """A per-joint value of a trajectory table in SI: the key itself (``q``:
    rad or m per joint type) when the table holds it, else its ``KEY_deg``
    twin in radians (the scenario keeps one of the two:
    :func:`spacearm.scenarios.resolve_units`)."""
    if table.get(key) is not None:
        return np.asarray(table[key], dtype=float)
    return np.radians(np.asarray(table[f"{key}_deg"], dtype=float))


def _times(t) -> np.ndarray:
    t = np.atleast_1d(np.asarray(t, dtype=float))
    if t.ndim != 1 or not np.all(np.isfinite(t)):
        raise SpacearmError("t: expected a finite 1-D array of times")
    return t



@dataclass(frozen=True)
class TrajectoryType:
    """A trajectory a scenario names: ``[scenario] trajectory = "NAME"`` and its
    table ``[trajectory.NAME]`` (``table``: the keys, with their defaults and
    ranges), built by ``build(table) -> Trajectory`` from the validated table."""

    name: str
    table: dict[str, Field]
    build: Callable[[dict], Trajectory]
    doc: str = ""
