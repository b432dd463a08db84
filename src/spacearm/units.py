"""The units of a joint by its type: the one place every output reads them from.

A revolute (or continuous) joint moves in radians, rad/s and N m; a
prismatic joint in metres, m/s and N.  The console, the figures, the
messages, the limits ``spacearm robot info`` prints, the headers of
``timeseries.csv`` (:func:`header_units`) and the campaign tables
(:func:`for_kind`) take them from here.  Angles are shown in degrees where
a figure or a message asks for it (:func:`shown`); a prismatic joint is
never shown in degrees.

Examples
--------
>>> kinds = joint_kinds(robot)            # ("revolute", "revolute", "prismatic")
>>> tuple(u.position for u in joint_units(kinds))
('rad', 'rad', 'm')
>>> position(0.05, kinds[2])
'0.05 m'
"""

from __future__ import annotations

import math
from typing import NamedTuple


class JointUnits(NamedTuple):
    """The SI units of one joint's position, rate, acceleration and effort."""

    kind: str            # "revolute" or "prismatic"
    position: str        # rad | m
    rate: str            # rad/s | m/s
    acceleration: str    # rad/s² | m/s²
    effort: str          # N m | N (torque | force)
    effort_name: str     # torque | force

    @property
    def prismatic(self) -> bool:
        return self.kind == "prismatic"


REVOLUTE = JointUnits("revolute", "rad", "rad/s", "rad/s²", "N m", "torque")
PRISMATIC = JointUnits("prismatic", "m", "m/s", "m/s²", "N", "force")
DEG = 180.0 / math.pi


def of_kind(kind: str) -> JointUnits:
    """The units of a joint type (URDF's: anything but ``prismatic`` turns)."""
    return PRISMATIC if kind == "prismatic" else REVOLUTE


def joint_kinds(obj, n: int | None = None) -> tuple[str, ...]:
    """The type of each actuated joint of ``obj``: a :class:`~spacearm.models.Robot`
    (its independent joints when mimic joints are coupled), a tree, a
    :class:`~spacearm.simulation.SimResult` (its plant), a sequence of type
    names, or None / a plant without a tree (the paper's 2-link arm): ``n``
    revolute joints."""
    if obj is not None and not isinstance(obj, (list, tuple)):
        obj = getattr(obj, "plant", obj) if not hasattr(obj, "joint_types") else obj
        tree = getattr(obj, "tree", obj)
        types = getattr(tree, "joint_types", None)
        if types is not None:
            names = getattr(obj, "joint_names", None)
            if names is not None and hasattr(tree, "joint_names") and len(names) != len(types):
                index = {nm: i for i, nm in enumerate(tree.joint_names)}
                types = [types[index[nm]] for nm in names]
            obj = tuple(types)
        else:
            obj = None
    if obj is None:
        return ("revolute",) * (2 if n is None else n)
    return tuple(obj)


def joint_units(obj, n: int | None = None) -> list[JointUnits]:
    """:class:`JointUnits` of each joint of ``obj`` (see :func:`joint_kinds`)."""
    return [of_kind(k) for k in joint_kinds(obj, n)]


def any_prismatic(obj, n: int | None = None) -> bool:
    return any(k == "prismatic" for k in joint_kinds(obj, n))


def shown(kind: str, deg: bool = True, rate: int = 0) -> tuple[float, str]:
    """(scale, unit) to show a position (``rate`` 1: a rate, 2: an acceleration)
    of a joint of type ``kind``: degrees for a revolute joint when ``deg``, else
    SI; a prismatic joint always in metres."""
    u = of_kind(kind)
    si = (u.position, u.rate, u.acceleration)[rate]
    if deg and not u.prismatic:
        return DEG, ("deg", "deg/s", "deg/s²")[rate]
    return 1.0, si


def position(value: float, kind: str, *, deg: bool = True, digits: int = 4) -> str:
    """A joint position as text: ``"0.05 m"``; a revolute one in degrees
    (``"20 deg"``), or ``deg=False`` in radians with degrees beside it
    (``"0.3491 rad (20 deg)"``)."""
    if of_kind(kind).prismatic:
        return f"{value:.{digits}g} m"
    if deg:
        return f"{value * DEG:.{digits}g} deg"
    return f"{value:.{digits}g} rad ({value * DEG:.{digits}g} deg)"


def interval(lo: float, hi: float, kind: str, *, deg: bool = True) -> str:
    """``[lo, hi]`` in the joint's unit (revolute: degrees when ``deg``)."""
    k, unit = shown(kind, deg)
    return f"[{lo * k:.4g}, {hi * k:.4g}] {unit}"


# the column stems of timeseries.csv and what each holds (0: position, 1: rate, 2:
# effort); s, the sliding variable e' + Λ e, is a rate
_STEMS = {"q": 0, "q_ref": 0, "qd": 1, "qd_ref": 1, "tau": 2, "e": 0, "s": 1}


def column_unit(stem: str, kind: str) -> str:
    """The SI unit of a per-joint column of ``timeseries.csv`` (``q``, ``qd_ref``,
    ``tau``, ``e``...) for a joint of type ``kind`` ("" for the controller's
    other quantities)."""
    u = of_kind(kind)
    what = _STEMS.get(stem)
    return "" if what is None else (u.position, u.rate, u.effort)[what]


def for_kind(unit: str, kind: str) -> str:
    """A revolute joint's unit (``"rad s"``, ``"N m"``, ``"N² m² s"``) as it
    reads for a joint of type ``kind``: radians become metres and newton
    metres newtons on a prismatic joint (``"m s"``, ``"N"``, ``"N² s"``)."""
    if kind != "prismatic":
        return unit
    out = unit.replace("N² m²", "N²").replace("N m", "N")
    return out.replace("rad", "m")


__all__ = ["DEG", "PRISMATIC", "REVOLUTE", "JointUnits", "any_prismatic", "column_unit",
           "for_kind", "interval", "joint_kinds", "joint_units", "of_kind", "position",
           "shown"]
