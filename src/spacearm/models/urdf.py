"""URDF -> the compiled tree arrays of :mod:`spacearm.models.spatial`.

The XML is read by ``urdf_parser_py`` (ROS's reference Python URDF parser,
urdfdom_py; pure Python, needs only lxml and PyYAML).  yourdfpy was
considered: it is also maintained, but it requires trimesh with its "easy"
extras (about 15 packages, ~150 MB) for meshes that dynamics never loads.

What this module adds to the parser: the tree (one parent per link, one
root), fixed joints merged into their parent body, link inertias moved into
body frames, the base joint, validation with one-line errors that name the
file and the link or joint, and the named arrays the compiled algorithms take.
"""

from __future__ import annotations

import io
import math
import warnings
from contextlib import redirect_stderr
from dataclasses import dataclass

import numpy as np

from spacearm.models import spatial as sp
from spacearm.models.bases import base_type
from spacearm.validation import SpacearmError

MOVABLE = {"revolute": sp.J_REVOLUTE, "continuous": sp.J_REVOLUTE,
           "prismatic": sp.J_PRISMATIC}


class URDFWarning(UserWarning):
    """Something in a URDF that loads, but that a user should know about."""


@dataclass(frozen=True)
class Tree:
    """A kinematic tree as the compiled algorithms see it (see ``spatial``).

    ``link_body[k]`` is the body that carries link k (-1: the world, for the
    root of a fixed-base robot), and ``link_pose[k]`` (4x4) the link frame in
    that body's frame (not the identity for links merged through fixed joints).
    """

    name: str
    base: str
    topo: np.ndarray
    body: np.ndarray
    joint_names: tuple[str, ...]
    joint_types: tuple[str, ...]
    joint_body: np.ndarray       # body of each actuated joint
    joint_link: tuple[str, ...]  # the link each actuated joint carries
    lower: np.ndarray            # joint limits [rad or m] (-inf/inf: none)
    upper: np.ndarray
    effort: np.ndarray           # [N m or N] (inf: none)
    velocity: np.ndarray         # [rad/s or m/s] (inf: none)
    link_names: tuple[str, ...]
    link_body: np.ndarray
    link_pose: np.ndarray
    link_parent: tuple[str | None, ...]   # parent link of each link (None: the root)
    link_mass: np.ndarray
    nq: int
    nv: int


def rpy_matrix(r: float, p: float, y: float) -> np.ndarray:
    """URDF's fixed-axis roll-pitch-yaw: R = Rz(y) Ry(p) Rx(r)."""
    cr, sr, cp, spp, cy, sy = (math.cos(r), math.sin(r), math.cos(p), math.sin(p),
                               math.cos(y), math.sin(y))
    return np.array([[cy * cp, cy * spp * sr - sy * cr, cy * spp * cr + sy * sr],
                     [sy * cp, sy * spp * sr + cy * cr, sy * spp * cr - cy * sr],
                     [-spp, cp * sr, cp * cr]])


def _pose(origin) -> np.ndarray:
    T = np.eye(4)
    if origin is not None:
        T[:3, :3] = rpy_matrix(*(origin.rpy or (0.0, 0.0, 0.0)))
        T[:3, 3] = origin.xyz or (0.0, 0.0, 0.0)
    return T


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split())


def parse(text: str, source: str):
    """The parser's robot object, or a SpacearmError naming ``source``."""
    from urdf_parser_py import urdf as urdf_mod
    from urdf_parser_py.xml_reflection import core

    messages: list[str] = []
    old = core.on_error
    core.on_error = messages.append   # the parser prints unknown tags to stderr
    try:
        with redirect_stderr(io.StringIO()):
            robot = urdf_mod.URDF.from_xml_string(text)
    except Exception as exc:  # the parser raises ParseError, ValueError, AssertionError...
        raise SpacearmError(f"{source}: not a valid URDF: {_one_line(exc)}") from None
    finally:
        core.on_error = old
    return robot


def _check_finite(source, what, values):
    a = np.asarray(values, dtype=float)
    if not np.all(np.isfinite(a)):
        raise SpacearmError(f"{source}: {what}: expected finite numbers, got {a.tolist()}")
    return a


def _link_inertia(source, link):
    """(mass, com (3,), inertia about the com (3x3)) in the link frame."""
    inertial = link.inertial
    if inertial is None:
        return 0.0, np.zeros(3), np.zeros((3, 3))
    what = f"link {link.name!r}"
    m = float(_check_finite(source, f"{what}: mass", inertial.mass or 0.0))
    if m < 0:
        raise SpacearmError(f"{source}: {what}: expected a mass >= 0, got {m}")
    T = _pose(inertial.origin)
    _check_finite(source, f"{what}: inertial origin", T)
    Iin = np.zeros((3, 3)) if inertial.inertia is None else np.array(
        inertial.inertia.to_matrix(), dtype=float)
    _check_finite(source, f"{what}: inertia", Iin)
    ev = np.linalg.eigvalsh(Iin)
    scale = max(1e-300, float(np.max(np.abs(ev))))
    if ev[0] < -1e-9 * scale or any(
            ev[k] > ev[(k + 1) % 3] + ev[(k + 2) % 3] + 1e-9 * scale for k in range(3)):
        raise SpacearmError(
            f"{source}: {what}: inertia is not physical (principal moments "
            f"{ev.tolist()} must be >= 0 and obey the triangle inequality)")
    R = T[:3, :3]
    return m, T[:3, 3].copy(), R @ Iin @ R.T


def _combine(bodies, bi, m, c, Ic, pose):
    """Add a rigid body (m, com c, inertia Ic in frame ``pose`` of body bi)."""
    if m == 0.0 and not np.any(Ic):
        return
    R, p = pose[:3, :3], pose[:3, 3]
    c_b = p + R @ c
    Ic_b = R @ Ic @ R.T
    m0, c0, I0 = bodies[bi]
    mt = m0 + m
    ct = (m0 * c0 + m * c_b) / mt if mt > 0 else np.zeros(3)

    def shift(mass, com, inertia):  # about the new com (parallel axis)
        d = com - ct
        return inertia + mass * (d @ d * np.eye(3) - np.outer(d, d))

    bodies[bi] = (mt, ct, shift(m0, c0, I0) + shift(m, c_b, Ic_b))


def spatial_inertia(m, c, Ic) -> np.ndarray:
    """6x6 inertia about the body origin, (linear, angular) order."""
    C = np.array([[0.0, -c[2], c[1]], [c[2], 0.0, -c[0]], [-c[1], c[0], 0.0]])
    I6 = np.zeros((6, 6))
    I6[:3, :3] = m * np.eye(3)
    I6[:3, 3:] = -m * C
    I6[3:, :3] = m * C
    I6[3:, 3:] = Ic - m * C @ C
    return I6


def _joint_axis(source, joint) -> np.ndarray:
    what = f"joint {joint.name!r}"
    axis = _check_finite(source, f"{what}: axis",
                         joint.axis if joint.axis is not None else (1.0, 0.0, 0.0))
    norm = float(np.linalg.norm(axis))
    if norm < 1e-12:
        raise SpacearmError(f"{source}: {what}: axis: expected a non-zero vector")
    return axis / norm


def _joint_limits(source, joint) -> tuple[float, float, float, float]:
    """(lower, upper, effort, velocity); inf where the URDF gives none."""
    what = f"joint {joint.name!r}"
    lo, hi, eff, vel = -np.inf, np.inf, np.inf, np.inf
    lim = joint.limit
    if joint.type != "continuous":
        if lim is None:
            warnings.warn(f"{source}: {what}: no <limit>; loaded as unlimited",
                          URDFWarning, stacklevel=4)
        elif (lim.lower or 0.0) != 0.0 or (lim.upper or 0.0) != 0.0:
            lo, hi = float(lim.lower or 0.0), float(lim.upper or 0.0)
            if not (math.isfinite(lo) and math.isfinite(hi)) or lo >= hi:
                raise SpacearmError(f"{source}: {what}: limit: expected lower < upper, "
                                    f"got lower={lo} upper={hi}")
    if lim is not None:
        if lim.effort is not None and lim.effort > 0 and math.isfinite(lim.effort):
            eff = float(lim.effort)
        if lim.velocity is not None and lim.velocity > 0 and math.isfinite(lim.velocity):
            vel = float(lim.velocity)
    return lo, hi, eff, vel


def build_tree(robot, source: str, base: str) -> Tree:
    """Validate the parsed robot and lay it out for the compiled algorithms."""
    base_joint = base_type(base)
    links = {}
    for link in robot.links:
        if link.name in links:
            raise SpacearmError(f"{source}: link {link.name!r}: defined twice")
        links[link.name] = link
    if not links:
        raise SpacearmError(f"{source}: no links")
    parent_joint = {}
    children: dict[str, list] = {name: [] for name in links}
    seen = set()
    for joint in robot.joints:
        what = f"joint {joint.name!r}"
        if joint.name in seen:
            raise SpacearmError(f"{source}: {what}: defined twice")
        seen.add(joint.name)
        for role, name in (("parent", joint.parent), ("child", joint.child)):
            if name not in links:
                raise SpacearmError(f"{source}: {what}: {role} link {name!r} is not defined")
        if joint.child in parent_joint:
            raise SpacearmError(
                f"{source}: link {joint.child!r}: has two parent joints "
                f"({parent_joint[joint.child].name!r} and {joint.name!r}); a URDF is a tree")
        if joint.type not in (*MOVABLE, "fixed"):
            raise SpacearmError(
                f"{source}: {what}: type {joint.type!r} is not supported "
                "(expected revolute, continuous, prismatic or fixed)")
        if joint.mimic is not None:
            raise SpacearmError(f"{source}: {what}: mimic joints are not supported")
        parent_joint[joint.child] = joint
        children[joint.parent].append(joint)
    roots = [name for name in links if name not in parent_joint]
    if len(roots) != 1:
        raise SpacearmError(
            f"{source}: expected one root link, found {len(roots)}"
            + (f" ({', '.join(map(repr, roots))})" if roots else " (the joints form a cycle)"))
    root = roots[0]

    # bodies: (parent body, joint type, axis, placement 4x4, joint name)
    topo_rows: list[list[int]] = []
    placements: list[np.ndarray] = []
    axes: list[np.ndarray] = []
    inertias: list[tuple] = []
    nq = nv = 0

    def new_body(parent, jtype, axis, placement):
        nonlocal nq, nv
        topo_rows.append([parent, jtype, nq, nv])
        placements.append(placement)
        axes.append(axis)
        inertias.append((0.0, np.zeros(3), np.zeros((3, 3))))
        nq += 7 if jtype == sp.J_FREE else 1
        nv += 6 if jtype == sp.J_FREE else 1
        return len(topo_rows) - 1

    root_body = base_joint.build(new_body)

    link_names, link_body, link_pose, link_parent = [], [], [], []
    joint_names, joint_types, joint_body, joint_link = [], [], [], []
    lower, upper, effort, velocity = [], [], [], []
    order = [(root, None, root_body, np.eye(4), None)]
    while order:   # depth first, children by joint name: urdfdom's, hence Pinocchio's, order
        name, joint, pb, ppose, parent_link = order.pop()
        if joint is None:
            bi, pose = pb, ppose
        else:
            what = f"joint {joint.name!r}"
            origin = _pose(joint.origin)
            _check_finite(source, f"{what}: origin", origin)
            placement = ppose @ origin   # the joint frame in the parent's body
            if joint.type == "fixed":
                bi, pose = pb, placement
            else:
                bi, pose = new_body(pb, MOVABLE[joint.type], _joint_axis(source, joint),
                                    placement), np.eye(4)
                joint_names.append(joint.name)
                joint_types.append(joint.type)
                joint_body.append(bi)
                joint_link.append(name)
                for out, value in zip((lower, upper, effort, velocity),
                                      _joint_limits(source, joint)):
                    out.append(value)
        link_names.append(name)
        link_body.append(bi)
        link_pose.append(pose)
        link_parent.append(parent_link)
        m, c, Ic = _link_inertia(source, links[name])
        if bi >= 0:
            _combine(inertias, bi, m, c, Ic, pose)
        for child in sorted(children[name], key=lambda j: j.name, reverse=True):
            order.append((child.child, child, bi, pose, name))

    nb = len(topo_rows)
    topo = np.array(topo_rows, dtype=np.int64).reshape(nb, sp.TOPO_SIZE)
    body = np.zeros((nb, sp.BODY_SIZE))
    for i in range(nb):
        body[i, sp.B_AXIS:sp.B_AXIS + 3] = axes[i]
        body[i, sp.B_ROT:sp.B_ROT + 9] = placements[i][:3, :3].ravel()
        body[i, sp.B_POS:sp.B_POS + 3] = placements[i][:3, 3]
        m, c, Ic = inertias[i]
        body[i, sp.B_MASS] = m
        body[i, sp.B_COM:sp.B_COM + 3] = c
        body[i, sp.B_ICOM:sp.B_ICOM + 9] = Ic.ravel()
        body[i, sp.B_I6:sp.B_I6 + 36] = spatial_inertia(m, c, Ic).ravel()
    masses = np.array([_link_inertia(source, links[n])[0] for n in link_names])
    if base_joint.floating and body[root_body, sp.B_MASS] <= 0:
        raise SpacearmError(
            f"{source}: link {root!r}: a {base} base needs a mass > 0 (the base carries the arm)")
    return Tree(
        name=str(robot.name or "robot"), base=base, topo=topo, body=body,
        joint_names=tuple(joint_names), joint_types=tuple(joint_types),
        joint_body=np.array(joint_body, dtype=np.int64), joint_link=tuple(joint_link),
        lower=np.array(lower), upper=np.array(upper), effort=np.array(effort),
        velocity=np.array(velocity), link_names=tuple(link_names),
        link_body=np.array(link_body, dtype=np.int64), link_pose=np.array(link_pose),
        link_parent=tuple(link_parent), link_mass=masses, nq=nq, nv=nv)
