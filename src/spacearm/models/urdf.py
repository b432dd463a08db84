"""URDF -> the compiled tree arrays of :mod:`spacearm.models.spatial`.

The XML is read by ``urdf_parser_py`` (ROS's reference Python URDF parser,
urdfdom_py; pure Python, needs only lxml and PyYAML).  yourdfpy was
considered: it is also maintained, but it requires trimesh with its "easy"
extras (about 15 packages, ~150 MB) for meshes that dynamics never loads.

What this module adds to the parser: the tree (one parent per link, one
root), fixed joints merged into their parent body, link inertias moved into
body frames, the base joint, validation with one-line errors that name the
file and the link or joint, and the named arrays the compiled algorithms take.

URDF as the field writes it
---------------------------
* **Only what the dynamics read is parsed.**  urdf_parser_py validates every
  element it knows, so a ``<texture>`` without a filename, a ``<transmission>``
  of the older format or a robot without a name make it fail the whole file.
  It cannot be told to skip them, so the XML is pre-filtered first (with the
  standard library's ElementTree, which resolves no external entity): only
  ``<link>`` (with its ``<inertial>``) and ``<joint>`` (origin, parent, child,
  axis, limit, mimic) reach the parser.  Visuals, collisions and materials
  are dropped silently (meshes are never opened); any other top-level
  element (transmission, gazebo, sensor, ...) is dropped with one warning.
* **Inertias from CAD.**  Negative principal moments no larger than
  :data:`CLAMP_RTOL` times the largest are rounding of a zero and are
  clamped to zero silently.  Moments that are negative beyond it, or that
  miss the triangle inequality (by more than the same tolerance), load with
  a :class:`URDFWarning` naming the link and the moments, as Pinocchio
  loads them; ``strict=True`` refuses them.
* **A well-posed mass matrix.**  A massless link (or one of zero inertia)
  loads when the tree stays well posed; when a joint moves no inertia at all
  (a massless leaf on a movable joint) the mass matrix is singular and the
  file is refused, naming that joint (:func:`singular_joint`).
* **Joint types.**  A ``floating`` or ``planar`` joint from the root link is
  the robot's base: it becomes the ``free`` or ``planar`` base (the root link,
  usually a massless "world", is dropped); anywhere else it is an error
  naming the joint.
* **Mimic joints.**  ``mimic="independent"`` (the default, as Pinocchio's
  default) loads them as joints of their own, with one warning naming them;
  ``mimic="couple"`` records the coupling q_j = multiplier * q_parent +
  offset in :attr:`Tree.mimic`, which the coupled backend
  (:mod:`spacearm.models.backends.coupled`) carries into the dynamics.
"""

from __future__ import annotations

import io
import math
import sys
import warnings
import xml.etree.ElementTree as ET
from collections import Counter
from contextlib import redirect_stderr
from dataclasses import dataclass

import numpy as np

from spacearm.models import spatial as sp
from spacearm.models.bases import base_type
from spacearm.validation import SpacearmError

MOVABLE = {"revolute": sp.J_REVOLUTE, "continuous": sp.J_REVOLUTE,
           "prismatic": sp.J_PRISMATIC}


# Negative principal moments of an inertia no larger than CLAMP_RTOL times its
# largest moment are rounding of a zero (CAD exports write -2.5e-22): clamped
# to zero silently.  The triangle inequality is tested with the same slack.
CLAMP_RTOL = 1e-6

# A joint whose pivot in the Cholesky factorisation of M falls below
# SINGULAR_RTOL times M's largest diagonal entry moves no inertia of its own.
SINGULAR_RTOL = 1e-12

MIMIC_MODES = ("independent", "couple")

# what the dynamics read of a link and of a joint; the rest is never parsed
_LINK_KEEP = {"inertial"}
_JOINT_KEEP = {"origin", "parent", "child", "axis", "limit", "mimic"}
# standard URDF elements that never matter to the dynamics (dropped silently)
_SILENT = {"material"}


class URDFWarning(UserWarning):
    """Something in a URDF that loads, but that a user should know about."""


def warn(source: str, message: str, notes: list | None = None) -> None:
    """A :class:`URDFWarning` (``source: message``), also kept in ``notes``."""
    text = f"{source}: {message}"
    if notes is not None:
        notes.append(text)
    # attributed to the first caller outside spacearm (the user's load call)
    frame, level = sys._getframe(0), 1
    while frame is not None and frame.f_globals.get("__name__", "").startswith("spacearm"):
        frame, level = frame.f_back, level + 1
    warnings.warn(text, URDFWarning, stacklevel=level)


@dataclass(frozen=True)
class Mimic:
    """The coupling of mimic joints (``mimic="couple"``): joint coordinates of
    the full tree ``q_full = G @ q + offset`` from the independent ones.

    ``G`` is (n_full, n) with one 1 per independent joint's row and the
    multiplier in a mimic joint's row; ``independent[k]`` the full-tree index
    of independent joint k; ``names``, ``parents``, ``multiplier``, ``offset``
    describe each mimic joint (``offset`` is the full (n_full,) vector)."""

    G: np.ndarray
    offset: np.ndarray
    independent: np.ndarray
    names: tuple[str, ...]
    parents: tuple[str, ...]
    multiplier: tuple[float, ...]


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
    notes: tuple[str, ...] = ()          # the warnings given while loading
    mimic: Mimic | None = None           # mimic="couple": the coupling
    mimic_joints: tuple[tuple[str, str, float, float], ...] = ()  # (joint, parent, k, b)
    from_file_base: str | None = None    # the base a floating/planar root joint gave
    root_joint: str | None = None        # that joint's name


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


def _local(tag) -> str:
    return tag.rsplit("}", 1)[-1] if isinstance(tag, str) else ""


def prefilter(text: str, source: str, notes: list | None = None,
              collisions: bool = False) -> str:
    """The URDF reduced to what the dynamics read (see the module's notes),
    with one warning for the top-level elements skipped; a robot without a
    name is named after ``source``.  ``collisions``: the links' ``<collision>``
    kept too (a target's grasp fixtures are shapes)."""
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise SpacearmError(f"{source}: not a valid URDF: not well-formed XML: "
                            f"{_one_line(exc)}") from None
    if _local(root.tag) != "robot":
        raise SpacearmError(f"{source}: not a valid URDF: expected a <robot> root element, "
                            f"got <{_local(root.tag) or root.tag}>")
    skipped: Counter = Counter()
    for child in list(root):
        tag = _local(child.tag)
        keep = {"link": _LINK_KEEP | ({"collision"} if collisions else set()),
                "joint": _JOINT_KEEP}.get(tag)
        if keep is None:
            root.remove(child)
            if tag and tag not in _SILENT:
                skipped[tag] += 1
            continue
        child.tag = tag
        for sub in list(child):
            if _local(sub.tag) not in keep:
                child.remove(sub)
            else:
                sub.tag = _local(sub.tag)
    if skipped:
        what = ", ".join(f"{n} <{t}>" for t, n in sorted(skipped.items()))
        warn(source, f"skipped {what} (not used by the dynamics)", notes)
    if not root.get("name"):
        stem = source.replace("\\", "/").rsplit("/", 1)[-1].split(".", 1)[0]
        root.set("name", stem or "robot")
    return ET.tostring(root, encoding="unicode")


def parse(text: str, source: str, notes: list | None = None, collisions: bool = False):
    """The parser's robot object, or a SpacearmError naming ``source``
    (``collisions``: see :func:`prefilter`)."""
    from urdf_parser_py import urdf as urdf_mod
    from urdf_parser_py.xml_reflection import core

    text = prefilter(text, source, notes, collisions)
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


def _link_inertia(source, link, strict=False, notes=None):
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
    ev, V = np.linalg.eigh(Iin)
    scale = max(1e-300, float(np.max(np.abs(ev))))
    tol = CLAMP_RTOL * scale
    if ev[0] < 0 and ev[0] >= -tol:   # rounding of a zero: clamped, silently
        ev = np.maximum(ev, 0.0)
        Iin = (V * ev) @ V.T
    if ev[0] < -tol or any(
            ev[k] > ev[(k + 1) % 3] + ev[(k + 2) % 3] + tol for k in range(3)):
        moments = "[" + ", ".join(f"{e:.4g}" for e in ev) + "]"
        message = (f"{what}: inertia is not physical (principal moments {moments} "
                   "must be >= 0 and obey the triangle inequality)")
        if strict:
            raise SpacearmError(f"{source}: {message}")
        if notes is not None:
            warn(source, f"{message}; loaded as given", notes)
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

class Bodies:
    """The moving bodies of a tree as a loader meets them, parent first: each
    body's parent, joint type and offsets into q and v, its placement in its
    parent, its joint's axis and its inertia (its fixed children merged into
    it by :func:`_combine`); :meth:`arrays` packs them for :mod:`spatial`."""

    def __init__(self) -> None:
        self.topo_rows: list[list[int]] = []
        self.placements: list[np.ndarray] = []
        self.axes: list[np.ndarray] = []
        self.inertias: list[tuple] = []
        self.nq = self.nv = 0

    def new(self, parent: int, jtype: int, axis, placement: np.ndarray) -> int:
        """A body on ``parent``'s joint of type ``jtype``; its index."""
        self.topo_rows.append([parent, jtype, self.nq, self.nv])
        self.placements.append(placement)
        self.axes.append(axis)
        self.inertias.append((0.0, np.zeros(3), np.zeros((3, 3))))
        self.nq += 7 if jtype == sp.J_FREE else 1
        self.nv += 6 if jtype == sp.J_FREE else 1
        return len(self.topo_rows) - 1

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """(topo, body): the rows of :data:`spatial.TOPO` and :data:`spatial.BODY`."""
        nb = len(self.topo_rows)
        topo = np.array(self.topo_rows, dtype=np.int64).reshape(nb, sp.TOPO_SIZE)
        body = np.zeros((nb, sp.BODY_SIZE))
        for i in range(nb):
            body[i, sp.B_AXIS:sp.B_AXIS + 3] = self.axes[i]
            body[i, sp.B_ROT:sp.B_ROT + 9] = self.placements[i][:3, :3].ravel()
            body[i, sp.B_POS:sp.B_POS + 3] = self.placements[i][:3, 3]
            m, c, Ic = self.inertias[i]
            body[i, sp.B_MASS] = m
            body[i, sp.B_COM:sp.B_COM + 3] = c
            body[i, sp.B_ICOM:sp.B_ICOM + 9] = Ic.ravel()
            body[i, sp.B_I6:sp.B_I6 + 36] = spatial_inertia(m, c, Ic).ravel()
        return topo, body



def _joint_axis(source, joint) -> np.ndarray:
    what = f"joint {joint.name!r}"
    axis = _check_finite(source, f"{what}: axis",
                         joint.axis if joint.axis is not None else (1.0, 0.0, 0.0))
    norm = float(np.linalg.norm(axis))
    if norm < 1e-12:
        raise SpacearmError(f"{source}: {what}: axis: expected a non-zero vector")
    return axis / norm


def _joint_limits(source, joint, notes=None) -> tuple[float, float, float, float]:
    """(lower, upper, effort, velocity); inf where the URDF gives none."""
    what = f"joint {joint.name!r}"
    lo, hi, eff, vel = -np.inf, np.inf, np.inf, np.inf
    lim = joint.limit
    if joint.type != "continuous":
        if lim is None:
            warn(source, f"{what}: no <limit>; loaded as unlimited", notes)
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


def _root_joint(source, joint, kind):
    """Check a floating or planar root joint: its origin the identity (and a
    planar joint's normal along z)."""
    what = f"joint {joint.name!r}"
    T = _pose(joint.origin)
    if not np.allclose(T, np.eye(4), rtol=0.0, atol=1e-12):
        raise SpacearmError(f"{source}: {what}: a {joint.type} root joint must have the "
                            "identity origin (its child's pose is the base's coordinates)")
    if kind == "planar":
        axis = np.asarray(joint.axis if joint.axis is not None else (0.0, 0.0, 1.0), float)
        if not (abs(axis[0]) < 1e-12 and abs(axis[1]) < 1e-12 and axis[2] > 0):
            raise SpacearmError(f"{source}: {what}: a planar root joint must move in the "
                                f"x-y plane (axis 0 0 1), got axis {axis.tolist()}")


def build_tree(robot, source: str, base: str | None = None, strict: bool = False,
               mimic: str = "independent", notes: list | None = None,
               check_singular: bool = True) -> Tree:
    """Validate the parsed robot and lay it out for the compiled algorithms.

    ``base`` None: the base the file gives (a floating or planar root joint),
    else fixed.  ``notes`` collects the warnings given.  ``check_singular``
    False skips the test of the mass matrix (the paper's arm from its
    parameters, which its closed form runs whatever they are)."""
    if mimic not in MIMIC_MODES:
        raise SpacearmError(f"mimic: expected one of {', '.join(MIMIC_MODES)}, got {mimic!r}")
    notes = [] if notes is None else notes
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
    joints_by_name = {}
    for joint in robot.joints:
        what = f"joint {joint.name!r}"
        if joint.name in seen:
            raise SpacearmError(f"{source}: {what}: defined twice")
        seen.add(joint.name)
        joints_by_name[joint.name] = joint
        for role, name in (("parent", joint.parent), ("child", joint.child)):
            if name not in links:
                raise SpacearmError(f"{source}: {what}: {role} link {name!r} is not defined")
        if joint.child in parent_joint:
            raise SpacearmError(
                f"{source}: link {joint.child!r}: has two parent joints "
                f"({parent_joint[joint.child].name!r} and {joint.name!r}); a URDF is a tree")
        if joint.type not in (*MOVABLE, "fixed", "floating", "planar"):
            raise SpacearmError(
                f"{source}: {what}: type {joint.type!r} is not supported "
                "(expected revolute, continuous, prismatic, fixed, or floating or planar "
                "from the root link)")
        parent_joint[joint.child] = joint
        children[joint.parent].append(joint)
    roots = [name for name in links if name not in parent_joint]
    if len(roots) != 1:
        raise SpacearmError(
            f"{source}: expected one root link, found {len(roots)}"
            + (f" ({', '.join(map(repr, roots))})" if roots else " (the joints form a cycle)"))
    root = roots[0]
    # a floating or planar joint from the root link is the base
    file_base = root_joint = None
    for joint in robot.joints:
        if joint.type in ("floating", "planar"):
            if joint.parent != root or len(children[root]) != 1:
                raise SpacearmError(
                    f"{source}: joint {joint.name!r}: a {joint.type} joint is supported only "
                    "as the one joint from the root link (the base)")
            file_base = "free" if joint.type == "floating" else "planar"
            _root_joint(source, joint, joint.type)
            root_joint = joint.name
            if _link_inertia(source, links[root])[0] > 0:
                warn(source, f"link {root!r}: the world side of the {joint.type} joint "
                     f"{joint.name!r} has a mass; ignored", notes)
            root = joint.child
            children[joint.parent] = []
    if base is None:
        base = file_base or "fixed"
    base_joint = base_type(base)

    # mimic joints (a mimic tag on a fixed joint is meaningless: ignored)
    mimic_joints, ignored = [], []
    for joint in robot.joints:
        if joint.mimic is None:
            continue
        what = f"joint {joint.name!r}"
        if joint.type not in MOVABLE:
            ignored.append(joint.name)
            continue
        parent = joints_by_name.get(joint.mimic.joint)
        k = 1.0 if joint.mimic.multiplier is None else float(joint.mimic.multiplier)
        b = 0.0 if joint.mimic.offset is None else float(joint.mimic.offset)
        if mimic == "couple":
            if parent is None or parent.type not in MOVABLE:
                raise SpacearmError(
                    f"{source}: {what}: mimics {joint.mimic.joint!r}, which is not a "
                    "revolute, continuous or prismatic joint of this file")
            _check_finite(source, f"{what}: mimic multiplier and offset", [k, b])
        mimic_joints.append((joint.name, str(joint.mimic.joint), k, b))
    if ignored:
        warn(source, "mimic tags of fixed joints ignored: " + ", ".join(ignored), notes)
    if mimic_joints and mimic == "independent":
        warn(source, f"{len(mimic_joints)} mimic joint(s) loaded as independent joints: "
             + ", ".join(f"{j} (mimics {p})" for j, p, _, _ in mimic_joints)
             + '; mimic="couple" (the CLI: --mimic couple) couples them', notes)

    inertia_of = {name: _link_inertia(source, links[name], strict, notes) for name in links}

    # bodies: (parent body, joint type, axis, placement 4x4, joint name)
    bodies = Bodies()
    root_body = base_joint.build(bodies.new)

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
                bi, pose = bodies.new(pb, MOVABLE[joint.type], _joint_axis(source, joint),
                                    placement), np.eye(4)
                joint_names.append(joint.name)
                joint_types.append(joint.type)
                joint_body.append(bi)
                joint_link.append(name)
                for out, value in zip((lower, upper, effort, velocity),
                                      _joint_limits(source, joint, notes)):
                    out.append(value)
        link_names.append(name)
        link_body.append(bi)
        link_pose.append(pose)
        link_parent.append(parent_link)
        m, c, Ic = inertia_of[name]
        if bi >= 0:
            _combine(bodies.inertias, bi, m, c, Ic, pose)
        for child in sorted(children[name], key=lambda j: j.name, reverse=True):
            order.append((child.child, child, bi, pose, name))

    topo, body = bodies.arrays()
    nq, nv = bodies.nq, bodies.nv
    masses = np.array([inertia_of[n][0] for n in link_names])
    if base_joint.floating and body[root_body, sp.B_MASS] <= 0:
        raise SpacearmError(
            f"{source}: link {root!r}: a {base} base needs a mass > 0 (the base carries the arm)")
    coupling = None
    if mimic == "couple" and mimic_joints:
        coupling = _coupling(source, joint_names, mimic_joints)
    bad = (singular_joint(topo, body, nq, nv, base_joint.nv, joint_names, coupling)
           if check_singular else None)
    if bad == "":
        raise SpacearmError(
            f"{source}: link {root!r}: a {base} base needs a rotational inertia "
            "(the mass matrix is singular)")
    if bad is not None:
        raise SpacearmError(
            f"{source}: joint {bad!r}: moves no inertia (a massless link, or one whose "
            "inertia the joint cannot turn): the mass matrix is singular; give the links it "
            "carries an <inertial>, or make the joint fixed")
    return Tree(
        name=str(robot.name or "robot"), base=base, topo=topo, body=body,
        joint_names=tuple(joint_names), joint_types=tuple(joint_types),
        joint_body=np.array(joint_body, dtype=np.int64), joint_link=tuple(joint_link),
        lower=np.array(lower), upper=np.array(upper), effort=np.array(effort),
        velocity=np.array(velocity), link_names=tuple(link_names),
        link_body=np.array(link_body, dtype=np.int64), link_pose=np.array(link_pose),
        link_parent=tuple(link_parent), link_mass=masses, nq=nq, nv=nv, notes=tuple(notes),
        mimic=coupling, mimic_joints=tuple(mimic_joints), from_file_base=file_base,
        root_joint=root_joint)


def _coupling(source, joint_names, mimic_joints) -> Mimic:
    """The coupling matrix of the mimic joints (chains resolved)."""
    n = len(joint_names)
    index = {name: i for i, name in enumerate(joint_names)}
    rule = {index[j]: (index[p], k, b) for j, p, k, b in mimic_joints}

    def resolve(i, depth=0):   # (independent index, multiplier, offset)
        if i not in rule:
            return i, 1.0, 0.0
        if depth > n:
            raise SpacearmError(f"{source}: joint {joint_names[i]!r}: its mimic chain is a "
                                "cycle")
        p, k, b = rule[i]
        r, kp, bp = resolve(p, depth + 1)
        return r, k * kp, k * bp + b

    independent = [i for i in range(n) if i not in rule]
    col = {i: c for c, i in enumerate(independent)}
    G = np.zeros((n, len(independent)))
    offset = np.zeros(n)
    for i in range(n):
        r, k, b = resolve(i)
        G[i, col[r]] = k
        offset[i] = b
    names = tuple(j for j, _, _, _ in mimic_joints)
    return Mimic(G=G, offset=offset, independent=np.array(independent, dtype=np.int64),
                 names=names, parents=tuple(p for _, p, _, _ in mimic_joints),
                 multiplier=tuple(k for _, _, k, _ in mimic_joints))


def singular_joint(topo, body, nq, nv, n_base, joint_names, coupling=None,
                   q=None) -> str | None:
    """The first joint (in the tree's order) at which the Cholesky
    factorisation of the mass matrix breaks down (a pivot below
    :data:`SINGULAR_RTOL` times M's largest diagonal entry), at ``q`` (default:
    a fixed pseudo-random configuration), or None when M is positive definite.
    A breakdown in the base's own block gives "" (the base's inertia)."""
    if nv == 0:
        return None
    if q is None:
        q = np.random.default_rng(20).uniform(-1.0, 1.0, nq)
        if nq != nv:
            q[3:7] /= np.linalg.norm(q[3:7])
    H = np.zeros((nv, nv))
    sp.crba(topo, body, q, sp.make_workspace(topo.shape[0]), H)
    names = list(joint_names)
    if coupling is not None:
        G = np.eye(nv)[:, :n_base]
        Gj = np.zeros((nv, coupling.G.shape[1]))
        Gj[n_base:] = coupling.G
        G = np.hstack([G, Gj])
        H = G.T @ H @ G
        names = [joint_names[i] for i in coupling.independent]
    scale = max(float(np.max(np.abs(np.diag(H)))), 1e-300)
    L = np.zeros_like(H)
    for j in range(H.shape[0]):
        d = H[j, j] - L[j, :j] @ L[j, :j]
        if not d > SINGULAR_RTOL * scale:
            return names[j - n_base] if j >= n_base else ""
        L[j, j] = math.sqrt(d)
        L[j + 1:, j] = (H[j + 1:, j] - L[j + 1:, :j] @ L[j, :j]) / L[j, j]
    return None
