"""The paper's two-link arm as a Robot: ``FixedBaseArm`` and ``FreeFloatingArm``.

Both return a :class:`~spacearm.models.robot.Robot` (the arm written as a URDF
by :mod:`spacearm.models.two_link`) that remembers its exact parameters
(``robot.two_link``) and so runs on the closed-form backend.
"""

from __future__ import annotations

from spacearm.models.params import ArmParams, BaseParams
from spacearm.models.robot import Robot
from spacearm.validation import SpacearmError


def FixedBaseArm(params: ArmParams | None = None):  # noqa: N802 (a constructor's name)
    """The paper's two-link arm on a fixed base (eq. 1-3), as a :class:`Robot`.

    ``params`` default: the Lewis-Abdallah-Dawson arm (point masses of 1 kg
    at the ends of 1 m links, g = 9.8 along -y).  The robot runs on the
    closed-form backend (its sympy-derived equations of motion); its Python
    face is ``robot.closed_form``.
    """
    params = params if params is not None else ArmParams()
    if not isinstance(params, ArmParams):
        raise SpacearmError(f"params: expected ArmParams, got {type(params).__name__}")
    return Robot.from_arm(params)


def FreeFloatingArm(arm_params: ArmParams | None = None,  # noqa: N802
                    base_params: BaseParams | None = None):
    """The two-link arm on a planar free-floating spacecraft base, as a
    :class:`Robot` with ``base="planar"``: state ``(x0, y0, th0, q1, q2, xd0,
    yd0, thd0, qd1, qd2)``, the base's centre of mass and yaw with their
    world-frame rates.  ``arm_params.g`` is ignored (no gravity in orbit)."""
    arm = arm_params if arm_params is not None else ArmParams(g=0.0)
    base = base_params if base_params is not None else BaseParams()
    if not isinstance(arm, ArmParams):
        raise SpacearmError(f"arm_params: expected ArmParams, got {type(arm).__name__}")
    if not isinstance(base, BaseParams):
        raise SpacearmError(f"base_params: expected BaseParams, got {type(base).__name__}")
    return Robot.from_arm(arm, base)
