"""A reference given as samples (references planned elsewhere: the capture approach)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from spacearm.trajectories.base import Trajectory, _times
from spacearm.validation import SpacearmError


@dataclass(frozen=True)
class Tabulated(Trajectory):
    """A reference given as samples (linear interpolation; holds at the ends).

    Used for references planned elsewhere, such as the capture approach.
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray

    def __post_init__(self) -> None:
        t = np.asarray(self.t, dtype=float)
        if t.ndim != 1 or t.size < 2 or np.any(np.diff(t) <= 0):
            raise SpacearmError("t: expected strictly increasing sample times")
        for name in ("q", "qd", "qdd"):
            a = np.asarray(getattr(self, name), dtype=float)
            if a.ndim != 2 or a.shape[0] != t.size or not np.all(np.isfinite(a)):
                raise SpacearmError(f"{name}: expected finite values of shape ({t.size}, n)")
            object.__setattr__(self, name, a)
        for name in ("qd", "qdd"):
            if getattr(self, name).shape != self.q.shape:
                raise SpacearmError(f"{name}: expected the shape of q {self.q.shape}, got "
                                    f"{getattr(self, name).shape}")
        object.__setattr__(self, "t", t)

    def evaluate(self, t):
        t = _times(t)
        n = self.q.shape[1]
        return tuple(np.column_stack([np.interp(t, self.t, a[:, j]) for j in range(n)])
                     for a in (self.q, self.qd, self.qdd))


