"""A key of a table in an input file: its kind, default, range and meaning.

The scenario, campaign and trajectory schemas are made of :class:`Field`\\ s
(:mod:`spacearm.scenarios.schema` validates documents against them).  This
module is the ground floor they share: it imports nothing of spacearm, so a
trajectory type or a controller can declare its table without importing the
scenarios.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class Field:
    """One key of a scenario section.

    kind: ``"float"``, ``"int"``, ``"bool"``, ``"str"``, ``"pair"`` (two
    floats; a single number is broadcast), ``"joints"`` (one float per joint
    of the scenario's arm; a single number is broadcast), ``"floats"`` (a list
    of floats of length ``size``, or ``per_joint`` floats per joint),
    ``"points"`` (a list of per-joint points).

    A per-joint default that is a tuple holds for an arm of that many joints;
    an arm of another size takes ``other_n`` (broadcast), or has no default.
    """

    kind: str
    default: Any = None
    lo: float = -math.inf
    hi: float = math.inf
    lo_open: bool = False
    choices: tuple[str, ...] = ()
    size: int | None = None
    allow_inf: bool = False
    doc: str = ""
    per_joint: int | None = None
    other_n: Any = None

    def default_for(self, n: int) -> Any:
        """The default for an arm of ``n`` joints (None: no default)."""
        d = self.default
        if self.kind in ("joints", "points") and isinstance(d, tuple):
            size = len(d[0]) if self.kind == "points" else len(d)
            if size != n:
                if self.other_n is None:
                    return None
                d = self.other_n
        if self.kind == "joints" and isinstance(d, (int, float)) and not isinstance(d, bool):
            return (float(d),) * n
        if self.kind == "points" and isinstance(d, tuple) and d and not isinstance(d[0], tuple):
            return tuple((float(v),) * n for v in d)
        if self.kind == "floats" and self.per_joint and isinstance(d, (int, float)):
            return (float(d),) * (n * self.per_joint)
        return d
