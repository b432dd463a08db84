"""How a run ended: the one status table (code -> name, message).

The kernel returns a code, the time and (for joint events) the joint; every
caller turns it into words through :func:`message`.
"""

from __future__ import annotations

import math

STATUS_OK = 0
STATUS_NONFINITE = 1
STATUS_BOUND = 2
STATUS_JOINT_LIMIT = 3
STATUS_TORQUE_LIMIT = 4

STATUSES = {
    STATUS_OK: ("completed", "completed"),
    STATUS_NONFINITE: ("diverged", "diverged: non-finite state or torque at t = {t:.4f} s"),
    STATUS_BOUND: ("diverged", "diverged: |state| exceeded the bound {bound:g} at t = {t:.4f} s"),
    STATUS_JOINT_LIMIT: ("joint limit", "joint {joint} left its safe region [{lo:.4g}, {hi:.4g}] "
                                        "{position} at t = {t:.4f} s"),
    STATUS_TORQUE_LIMIT: ("torque limit", "joint {joint} {effort_name} command exceeded its limit "
                                          "{tau_max:g} {effort} at t = {t:.4f} s"),
}


def name(status: int) -> str:
    return STATUSES[status][0]


def message(status: int, t: float = math.nan, *, joint: int = -1, bound: float = math.nan,
            lo: float = math.nan, hi: float = math.nan, tau_max: float = math.nan,
            units=None) -> str:
    """The message of a status; ``joint`` is 0-based (printed 1-based); ``units``:
    the joint's :class:`spacearm.units.JointUnits` (default: a revolute joint's)."""
    from spacearm.units import REVOLUTE

    u = units or REVOLUTE
    return STATUSES[status][1].format(t=t, joint=joint + 1, bound=bound, lo=lo, hi=hi,
                                      tau_max=tau_max, position=u.position, effort=u.effort,
                                      effort_name=u.effort_name)
