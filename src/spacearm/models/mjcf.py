"""MJCF -> the compiled tree of :mod:`spacearm.models.spatial`, through MuJoCo.

MuJoCo's own compiler (the ``mujoco`` package, ``pip install "spacearm[mjcf]"``)
reads the file: includes, defaults, ``<compiler>`` settings (angles, euler
sequences, ``inertiafromgeom``, ``balanceinertia``) and the body inertias it
computes from geoms when a body has no ``<inertial>``.  This module reads the
compiled ``mjModel``: each body's pose in its parent (``body_pos``,
``body_quat``), its joints (``jnt_type``, ``jnt_pos``, ``jnt_axis``), its mass,
centre of mass and principal inertia (``body_mass``, ``body_ipos``,
``body_iquat``, ``body_inertia``).

Structure:

* ``hinge`` and ``slide`` joints become revolute and prismatic joints; a body
  with several joints becomes a chain of joints at their anchors (MuJoCo
  composes them in order, each about its own anchor), the body's inertia on
  the last;
* a body without joints is welded to its parent;
* a ``free`` joint on a top-level body is the free base (``base=None``, the
  default, takes it); asked for another base, the body is held at its pose
  in the file (fixed) or moves in the plane;
* a ``ball`` joint is refused, naming it (Pinocchio's spherical joint has no
  equivalent here yet).

Coordinates: a joint's coordinate is MuJoCo's ``qpos - qpos0`` (``qpos0`` is
the joint's ``ref``, usually 0); a free base's velocity is spacearm's (linear
and angular in the body frame), where MuJoCo's linear part is in the world
frame.

What the rigid tree does not model is ignored, with one warning: joint
armature, damping, stiffness and friction loss, equality constraints,
tendons, actuators' dynamics and contacts.  Gravity is ``<option gravity>``.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from spacearm.models import spatial as sp
from spacearm.models.bases import base_type
from spacearm.models.urdf import (
    Bodies,
    Tree,
    _combine,
    singular_joint,
    warn,
)
from spacearm.validation import SpacearmError

# mjtJoint
FREE, BALL, SLIDE, HINGE = 0, 1, 2, 3


def _mujoco():
    try:
        import mujoco
    except ImportError:
        raise SpacearmError('MJCF: needs the mujoco package (pip install "spacearm[mjcf]")'
                            ) from None
    return mujoco


def quat_matrix(w: float, x: float, y: float, z: float) -> np.ndarray:
    """Rotation matrix of a unit quaternion in MuJoCo's (w, x, y, z) order."""
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def _pose(pos, quat) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = quat_matrix(*quat)
    T[:3, 3] = pos
    return T


def _translation(p) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = p
    return T


def compile_model(path):
    """MuJoCo's compiled model of an MJCF file, or a SpacearmError naming it."""
    mujoco = _mujoco()
    path = Path(path)
    if not path.is_file():
        raise SpacearmError(f"{path}: cannot read: no such file")
    try:
        return mujoco.MjModel.from_xml_path(str(path))
    except Exception as exc:  # mujoco raises ValueError with the compiler's message
        raise SpacearmError(f"{path}: not a valid MJCF: {' '.join(str(exc).split())}"
                            ) from None


def load_mjcf(path, base: str | None = None) -> tuple[Tree, np.ndarray]:
    """(tree, gravity) of an MJCF file (see the module's notes)."""
    mujoco = _mujoco()
    source = str(path)
    m = compile_model(path)
    notes: list[str] = []

    def name(kind, i, default):
        n = mujoco.mj_id2name(m, kind, i)
        return n if n else default

    body_name = [name(mujoco.mjtObj.mjOBJ_BODY, b, f"body{b}") for b in range(m.nbody)]
    joint_name = [name(mujoco.mjtObj.mjOBJ_JOINT, j, f"joint{j}") for j in range(m.njnt)]
    children: dict[int, list[int]] = {b: [] for b in range(m.nbody)}
    for b in range(1, m.nbody):
        children[int(m.body_parentid[b])].append(b)

    free_bodies = []
    for j in range(m.njnt):
        jt = int(m.jnt_type[j])
        if jt == BALL:
            raise SpacearmError(f"{source}: joint {joint_name[j]!r}: ball joints are not "
                                "supported (expected hinge, slide, or free on the base)")
        if jt == FREE:
            b = int(m.jnt_bodyid[j])
            if int(m.body_parentid[b]) != 0 or len(children[0]) != 1:
                raise SpacearmError(
                    f"{source}: joint {joint_name[j]!r}: a free joint is supported only on "
                    "the one top-level body (the base)")
            free_bodies.append(b)
    file_base = "free" if free_bodies else None
    if base is None:
        base = file_base or "fixed"
    base_joint = base_type(base)
    if base_joint.floating and len(children[0]) != 1:
        raise SpacearmError(f"{source}: a {base} base needs one top-level body (the root "
                            f"link), found {len(children[0])}")

    ignored = []
    for what, values in (("armature", m.dof_armature), ("damping", m.dof_damping),
                         ("friction loss", m.dof_frictionloss), ("stiffness", m.jnt_stiffness)):
        k = int(np.count_nonzero(values))
        if k:
            ignored.append(f"{what} of {k} joint(s)")
    for what, count in (("equality constraint", m.neq), ("tendon", m.ntendon)):
        if count:
            ignored.append(f"{count} {what}(s)")
    if ignored:
        warn(source, "ignored (the rigid tree does not model them): " + ", ".join(ignored),
             notes)

    bodies = Bodies()
    root_body = base_joint.build(bodies.new)

    link_names, link_body, link_pose, link_parent, link_mass = [], [], [], [], []
    joint_names, joint_types, joint_body, joint_link = [], [], [], []
    lower, upper, effort, velocity = [], [], [], []

    if base_joint.floating:
        top = children[0][0]
        start = [(top, root_body, np.eye(4), None, True)]
    else:
        link_names.append(body_name[0])
        link_body.append(-1)
        link_pose.append(np.eye(4))
        link_parent.append(None)
        link_mass.append(0.0)
        start = [(c, -1, np.eye(4), body_name[0], False) for c in reversed(children[0])]
    order = list(start)
    while order:
        b, pb, ppose, parent_link, is_root = order.pop()
        if is_root:   # the base's body: its frame is the base's (a free joint's pose)
            T = np.eye(4)
        else:
            T = ppose @ _pose(m.body_pos[b], m.body_quat[b])
        bi = pb
        anchor = np.zeros(3)
        for j in range(int(m.body_jntadr[b]), int(m.body_jntadr[b]) + int(m.body_jntnum[b])):
            jt = int(m.jnt_type[j])
            if jt == FREE:
                continue   # the base (or, for another base, held at the file's pose)
            p = np.asarray(m.jnt_pos[j], float)
            axis = np.asarray(m.jnt_axis[j], float)
            norm = float(np.linalg.norm(axis))
            if norm < 1e-12:
                raise SpacearmError(f"{source}: joint {joint_name[j]!r}: axis: expected a "
                                    "non-zero vector")
            bi = bodies.new(bi, sp.J_REVOLUTE if jt == HINGE else sp.J_PRISMATIC, axis / norm,
                          T @ _translation(p - anchor))
            T = np.eye(4)
            anchor = p
            joint_names.append(joint_name[j])
            joint_types.append("revolute" if jt == HINGE else "prismatic")
            joint_body.append(bi)
            joint_link.append(body_name[b])
            q0 = float(m.qpos0[m.jnt_qposadr[j]])
            if m.jnt_limited[j]:
                lo, hi = (float(x) - q0 for x in m.jnt_range[j])
            else:
                lo, hi = -math.inf, math.inf
            lower.append(lo)
            upper.append(hi)
            eff = (max(abs(float(x)) for x in m.jnt_actfrcrange[j])
                   if m.jnt_actfrclimited[j] else math.inf)
            effort.append(eff if eff > 0 else math.inf)
            velocity.append(math.inf)
        pose = T @ _translation(-anchor)   # the body frame in its carrier's frame
        link_names.append(body_name[b])
        link_body.append(bi)
        link_pose.append(pose)
        link_parent.append(parent_link)
        mass = float(m.body_mass[b])
        link_mass.append(mass)
        if bi >= 0 and mass > 0:
            Ri = quat_matrix(*m.body_iquat[b])
            Ic = Ri @ np.diag(np.asarray(m.body_inertia[b], float)) @ Ri.T
            _combine(bodies.inertias, bi, mass, np.asarray(m.body_ipos[b], float), Ic, pose)
        for c in reversed(children[b]):
            order.append((c, bi, pose, body_name[b], False))

    topo, body = bodies.arrays()
    nq, nv = bodies.nq, bodies.nv
    if base_joint.floating and body[root_body, sp.B_MASS] <= 0:
        raise SpacearmError(f"{source}: body {link_names[0]!r}: a {base} base needs a mass > 0")
    bad = singular_joint(topo, body, nq, nv, base_joint.nv, joint_names)
    if bad == "":
        raise SpacearmError(f"{source}: body {link_names[0]!r}: a {base} base needs a "
                            "rotational inertia (the mass matrix is singular)")
    if bad is not None:
        raise SpacearmError(f"{source}: joint {bad!r}: moves no inertia: the mass matrix is "
                            "singular")
    tree = Tree(
        name=bytes(m.names).split(b"\0", 1)[0].decode("utf-8", "replace") or Path(source).stem,
        base=base, topo=topo, body=body,
        joint_names=tuple(joint_names), joint_types=tuple(joint_types),
        joint_body=np.array(joint_body, dtype=np.int64), joint_link=tuple(joint_link),
        lower=np.array(lower), upper=np.array(upper), effort=np.array(effort),
        velocity=np.array(velocity), link_names=tuple(link_names),
        link_body=np.array(link_body, dtype=np.int64),
        link_pose=np.array(link_pose).reshape(len(link_names), 4, 4),
        link_parent=tuple(link_parent), link_mass=np.array(link_mass), nq=nq, nv=nv,
        notes=tuple(notes), from_file_base=file_base,
        root_joint=joint_name[int(m.body_jntadr[free_bodies[0]])] if free_bodies else None)
    return tree, np.array(m.opt.gravity, dtype=float)
