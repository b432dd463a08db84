"""Inspect a robot description.

  spacearm robot info FILE [--base fixed|planar|free] [--mimic couple] [--strict] [--json]
  spacearm robot info                  (the packaged robots)

prints the kinematic tree (each link under its parent, with the joint that
carries it, its type and axis, and the link's mass), the degrees of freedom,
the total mass and the base, then each joint's limits, effort and velocity
limit (rad, N m, rad/s; m, N, m/s for a prismatic joint).  FILE is a URDF,
an MJCF (.xml, compiled by MuJoCo: the ``mjcf`` extra) or the name of a
packaged robot (paper_2link, planar_3link, servicer_7dof, dual_arm_servicer),
shown on the base it is meant for unless --base says otherwise.  Without
FILE, the packaged robots are listed; an unknown name is an error that lists
them and suggests the closest.  The warnings of the load (mimic joints,
inertias that are not physical, skipped tags) go to stderr, one a line.
``--json`` prints the tree as JSON instead (for scripts).
"""

from __future__ import annotations

import json
import math
import sys
import warnings
from pathlib import Path

HELP = "inspect a robot (URDF, MJCF): its tree, joints, masses and degrees of freedom"


def add_arguments(parser) -> None:
    sub = parser.add_subparsers(dest="action", metavar="ACTION", required=True,
                                parser_class=type(parser))
    info = sub.add_parser("info", help="print the tree, joints, masses and DOF")
    info.add_argument("urdf", metavar="FILE", nargs="?", default=None,
                      help="a URDF or MJCF (.xml) file, or a packaged robot's name; without "
                           "it, the packaged robots are listed")
    info.add_argument("--base", choices=["fixed", "planar", "free"], default=None,
                      help="how the root link is held (default: a packaged robot's intended "
                           "base; for a file, as it says, a floating or planar root joint or "
                           "an MJCF free joint; else fixed)")
    info.add_argument("--mimic", choices=["independent", "couple"], default="independent",
                      help="URDF mimic joints: independent joints (default) or coupled to "
                           "the joint they mimic")
    info.add_argument("--strict", action="store_true",
                      help="refuse inertias that are not physical (default: a warning)")
    info.add_argument("--json", action="store_true", help="print the tree as JSON")


def load(name: str, base: str | None, mimic: str = "independent", strict: bool = False):
    """A Robot from a URDF or MJCF path or a packaged robot's name; warnings
    from the file (a joint without limits, mimic joints, inertias) are printed
    one per line on stderr."""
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
    if not exists and name not in packaged_robots() and path.suffix.lower() not in (
            ".urdf", ".xml") and len(path.parts) == 1:   # a name, not a path: a typo?
        from spacearm.models.robot import closest_robot

        guess = closest_robot(name)
        raise SpacearmError(f"FILE: {show(name)} is neither a URDF file nor a packaged robot "
                            f"({', '.join(packaged_robots())})"
                            + (f"; did you mean {guess!r}?" if guess else ""))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        if not exists and name in packaged_robots():
            robot = Robot.packaged(name, base=base)
        elif path.suffix.lower() in (".xml", ".mjcf"):
            if mimic != "independent" or strict:
                raise SpacearmError("--mimic, --strict: apply to URDF files only")
            robot = Robot.from_mjcf(name, base=base, gravity=(0.0, 0.0, 0.0))
        else:
            robot = Robot.from_urdf(name, base=base, mimic=mimic, strict=strict)
    for w in caught:
        sys.stderr.write(f"spacearm: warning: {w.message}\n")
    return robot


def describe(robot) -> str:
    """The tree as indented text, one link a line."""
    from spacearm.models import spatial as sp

    tree = robot.tree
    carried: dict = {}   # link -> its joints (an MJCF body may have several)
    for name, kind, b, link in zip(tree.joint_names, tree.joint_types, tree.joint_body,
                                   tree.joint_link):
        carried.setdefault(link, []).append((name, kind, tree.body[b, sp.B_AXIS:sp.B_AXIS + 3]))
    children: dict = {}
    for link, parent in zip(tree.link_names, tree.link_parent):
        children.setdefault(parent, []).append(link)
    base = robot.base
    if tree.root_joint is not None and tree.from_file_base == robot.base:
        base += f" (the file's root joint {tree.root_joint!r})"
    lines = [f"robot {robot.name!r} ({robot.source})",
             f"base: {base}; {robot.n_joints} joints; nq = {robot.nq}, nv = {robot.nv}; "
             f"total mass {robot.total_mass:.6g} kg"]
    mimics = {j: (p, k, b) for j, p, k, b in tree.mimic_joints}
    if robot.coupled:
        lines.append(f"coupled mimic joints: {len(tree.mimic.names)} (not actuated)")

    def walk(link, depth):
        mass = tree.link_mass[tree.link_names.index(link)]
        if link in carried:
            parts = []
            for j, kind, axis in carried[link]:
                part = f"{j} ({kind}, axis {' '.join(f'{a:.3g}' for a in axis)})"
                if j in mimics:
                    p, k, b = mimics[j]
                    part += (f" mimics {p} (x {k:g} + {b:g}"
                             + (", coupled)" if robot.coupled else ", loaded independent)"))
                parts.append(part)
            how = "  <- " + ", ".join(parts)
        elif tree.link_parent[tree.link_names.index(link)] is None:
            how = f"  (root, {robot.base} base)"
        else:
            how = "  (fixed, merged into its parent)"
        lines.append(f"{'  ' * depth}{link}: {mass:.6g} kg{how}")
        for c in children.get(link, []):
            walk(c, depth + 1)

    walk(tree.link_names[0], 1)
    return "\n".join(lines)


def packaged_list() -> str:
    """The packaged robots, one a line: joints, the bases each is meant for."""
    from spacearm.models.robot import Robot, intended_bases, packaged_robots

    lines = ["packaged robots (spacearm robot info NAME; spacearm simulate --robot NAME):"]
    for name in packaged_robots():
        r = Robot.packaged(name)
        lines.append(f"  {name}: {r.n_joints} joints, {r.total_mass:.6g} kg; meant for base "
                     f"{' or '.join(intended_bases(name))}")
    return "\n".join(lines)


def limits(robot) -> str:
    """Each joint's limits, effort and velocity limit, in its type's units."""
    from spacearm import units

    tree = robot.tree
    rows = [("joint", "type", "lower", "upper", "effort", "velocity")]
    for j, (name, kind) in enumerate(zip(tree.joint_names, tree.joint_types)):
        u = units.of_kind(kind)
        pos, rate, force = u.position, u.rate, u.effort

        def v(x: float, unit: str, deg: bool = False) -> str:
            if not math.isfinite(x):
                return "none"
            text = f"{x:.6g} {unit}"
            return text + (f" ({math.degrees(x):.4g} deg)" if deg else "")
        rows.append((name, kind, v(tree.lower[j], pos, pos == "rad"),
                     v(tree.upper[j], pos, pos == "rad"), v(tree.effort[j], force),
                     v(tree.velocity[j], rate)))
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    out = ["limits (the URDF's; 'none': not given):"]
    out += ["  " + "  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip() for r in rows]
    return "\n".join(out)


def _number(x: float):
    return float(x) if math.isfinite(x) else None   # JSON has no inf: null


def as_json(robot) -> dict:
    """The tree as plain data: the robot, its joints and links, the warnings."""
    from spacearm.models import spatial as sp

    tree = robot.tree
    mimics = {j: (p, k, b) for j, p, k, b in tree.mimic_joints}
    actuated = set(robot.joint_names)
    joints = []
    for i, (name, kind, b, link) in enumerate(zip(tree.joint_names, tree.joint_types,
                                                   tree.joint_body, tree.joint_link)):
        parent = tree.link_parent[tree.link_names.index(link)]
        entry = {"name": name, "type": kind, "parent_link": parent, "child_link": link,
                 "axis": [float(a) for a in tree.body[b, sp.B_AXIS:sp.B_AXIS + 3]],
                 "lower": _number(tree.lower[i]), "upper": _number(tree.upper[i]),
                 "effort": _number(tree.effort[i]), "velocity": _number(tree.velocity[i]),
                 "actuated": name in actuated, "mimic": None}
        if name in mimics:
            p, k, off = mimics[name]
            entry["mimic"] = {"joint": p, "multiplier": k, "offset": off,
                              "coupled": robot.coupled}
        joints.append(entry)
    carried = dict(zip(tree.joint_link, tree.joint_names))
    links = [{"name": n, "parent": p, "mass": float(m), "joint": carried.get(n)}
             for n, p, m in zip(tree.link_names, tree.link_parent, tree.link_mass)]
    return {"name": robot.name, "source": robot.source, "base": robot.base,
            "base_from_file": tree.root_joint if tree.from_file_base == robot.base else None,
            "nq": robot.nq, "nv": robot.nv, "n_joints": robot.n_joints,
            "joint_names": list(robot.joint_names), "total_mass": robot.total_mass,
            "gravity": [float(g) for g in robot.gravity], "joints": joints, "links": links,
            "warnings": list(robot.warnings)}


def run(args) -> int:
    if args.urdf is None:
        print(packaged_list())
        return 0
    robot = load(args.urdf, args.base, args.mimic, args.strict)
    if args.json:
        print(json.dumps(as_json(robot), indent=1))
        return 0
    print(describe(robot))
    print(limits(robot))
    from spacearm.models.robot import intended_bases, packaged_robots

    if not Path(args.urdf).exists() and args.urdf in packaged_robots():
        bases = intended_bases(args.urdf)
        print(f"meant for base: {' or '.join(bases)} (the default of simulate --robot "
              f"{args.urdf} and of a scenario's [robot] packaged = {args.urdf!r})")
    return 0

