"""Inspect a robot description.

  spacearm robot info FILE.urdf [--base fixed|planar|free]

prints the kinematic tree (each link under its parent, with the joint that
carries it, its type and axis, and the link's mass), the degrees of freedom,
the total mass and the base.  FILE may also be the name of a packaged robot
(paper_2link, planar_3link, servicer_7dof, dual_arm_servicer).
"""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

HELP = "inspect a URDF robot: its tree, joints, masses and degrees of freedom"


def add_arguments(parser) -> None:
    sub = parser.add_subparsers(dest="action", metavar="ACTION", required=True,
                                parser_class=type(parser))
    info = sub.add_parser("info", help="print the tree, joints, masses and DOF")
    info.add_argument("urdf", metavar="FILE", help="a URDF file or a packaged robot's name")
    info.add_argument("--base", choices=["fixed", "planar", "free"], default="fixed",
                      help="how the root link is held (default: fixed)")


def load(name: str, base: str):
    """A Robot from a URDF path or a packaged robot's name; warnings from the
    file (a joint without limits) are printed one per line on stderr."""
    from spacearm.models.robot import Robot, packaged_robots
    from spacearm.scenarios.schema import MAX_FILE_BYTES, show
    from spacearm.validation import SpacearmError

    try:
        if "\x00" in name:
            raise ValueError("a path cannot contain a NUL character")
        path = Path(name)
        exists = path.exists()
        size = path.stat().st_size if exists and path.is_file() else 0
    except (OSError, ValueError) as exc:  # a name too long, a NUL byte
        why = getattr(exc, "strerror", None) or exc
        raise SpacearmError(f"FILE: {show(name)}: cannot use ({why})") from None
    if size > MAX_FILE_BYTES:
        raise SpacearmError(f"{name}: larger than {MAX_FILE_BYTES // 1024 ** 2} MiB; "
                            "not a robot description")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        if not exists and name in packaged_robots():
            robot = Robot.packaged(name, base=base)
        else:
            robot = Robot.from_urdf(name, base=base)
    for w in caught:
        sys.stderr.write(f"spacearm: warning: {w.message}\n")
    return robot


def describe(robot) -> str:
    """The tree as indented text, one link a line."""
    from spacearm.models import spatial as sp

    tree = robot.tree
    carried = {link: (name, kind, tree.body[b, sp.B_AXIS:sp.B_AXIS + 3])
               for name, kind, b, link in zip(tree.joint_names, tree.joint_types,
                                              tree.joint_body, tree.joint_link)}
    children: dict = {}
    for link, parent in zip(tree.link_names, tree.link_parent):
        children.setdefault(parent, []).append(link)
    lines = [f"robot {robot.name!r} ({robot.source})",
             f"base: {robot.base}; {robot.n_joints} joints; nq = {robot.nq}, nv = {robot.nv}; "
             f"total mass {robot.total_mass:.6g} kg"]

    def walk(link, depth):
        mass = tree.link_mass[tree.link_names.index(link)]
        if link in carried:
            j, kind, axis = carried[link]
            how = f"  <- {j} ({kind}, axis {' '.join(f'{a:.3g}' for a in axis)})"
        elif tree.link_parent[tree.link_names.index(link)] is None:
            how = f"  (root, {robot.base} base)"
        else:
            how = "  (fixed, merged into its parent)"
        lines.append(f"{'  ' * depth}{link}: {mass:.6g} kg{how}")
        for c in children.get(link, []):
            walk(c, depth + 1)

    walk(tree.link_names[0], 1)
    return "\n".join(lines)


def run(args) -> int:
    robot = load(args.urdf, args.base)
    print(describe(robot))
    return 0

