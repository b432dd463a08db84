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

