"""The paper's two-link planar arm as a URDF, from its parameters.

``two_link_urdf(arm, base)`` writes the arm of :class:`ArmParams` (and, for a
floating base, the spacecraft of :class:`BaseParams`) so that
``Robot.from_urdf_string`` gives the same dynamics as the sympy-derived
``FixedBaseArm`` (``base=None``: joint 1 at the world origin, gravity -g
along y) or ``FreeFloatingArm`` (``base``: the root link frame is the base's
centre of mass, joint 1 at its mount; load with ``base="planar"``).  Links
move in the x-y plane about z; the in-plane inertias ixx, iyy, which planar
motion never excites, are set equal to izz so that the inertia is physical.
"""

from __future__ import annotations

from spacearm.models.params import ArmParams, BaseParams


def _g(v: float) -> str:
    return repr(float(v))


def _link(name: str, m: float, cx: float, cy: float, izz: float) -> str:
    return (f'<link name="{name}"><inertial><origin xyz="{_g(cx)} {_g(cy)} 0"/>'
            f'<mass value="{_g(m)}"/><inertia ixx="{_g(izz)}" ixy="0" ixz="0" '
            f'iyy="{_g(izz)}" iyz="0" izz="{_g(izz)}"/></inertial></link>')


def two_link_urdf(arm: ArmParams, base: BaseParams | None = None) -> str:
    if base is None:
        root = '<link name="base"/>'
        mx, my = 0.0, 0.0
    else:
        root = _link("base", base.m, 0.0, 0.0, base.I)
        mx, my = base.mount
    parts = [root,
             _link("link1", arm.m[0], arm.lc[0], arm.lc_perp[0], arm.I[0]),
             _link("link2", arm.m[1], arm.lc[1], arm.lc_perp[1], arm.I[1]),
             '<link name="end_effector"/>',
             '<joint name="joint1" type="continuous"><parent link="base"/>'
             f'<child link="link1"/><origin xyz="{_g(mx)} {_g(my)} 0"/><axis xyz="0 0 1"/>'
             "</joint>",
             '<joint name="joint2" type="continuous"><parent link="link1"/>'
             f'<child link="link2"/><origin xyz="{_g(arm.l[0])} 0 0"/><axis xyz="0 0 1"/>'
             "</joint>",
             '<joint name="ee" type="fixed"><parent link="link2"/><child link="end_effector"/>'
             f'<origin xyz="{_g(arm.l[1])} 0 0"/></joint>']
    return f'<robot name="two_link">{"".join(parts)}</robot>'


def FixedBaseArm(params: ArmParams | None = None):  # noqa: N802 (a constructor's name)
    """The paper's two-link arm on a fixed base (eq. 1-3), as a :class:`Robot`.

    ``params`` default: the Lewis-Abdallah-Dawson arm (point masses of 1 kg
    at the ends of 1 m links, g = 9.8 along -y).  The robot runs on the
    closed-form backend (its sympy-derived equations of motion); its Python
    face is ``robot.closed_form``.
    """
    from spacearm.models.robot import Robot
    from spacearm.validation import SpacearmError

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
    from spacearm.models.robot import Robot
    from spacearm.validation import SpacearmError

    arm = arm_params if arm_params is not None else ArmParams(g=0.0)
    base = base_params if base_params is not None else BaseParams()
    if not isinstance(arm, ArmParams):
        raise SpacearmError(f"arm_params: expected ArmParams, got {type(arm).__name__}")
    if not isinstance(base, BaseParams):
        raise SpacearmError(f"base_params: expected BaseParams, got {type(base).__name__}")
    return Robot.from_arm(arm, base)
