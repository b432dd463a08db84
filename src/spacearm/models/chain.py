"""A frame's kinematic chain, packed for compiled code: its pose and Jacobian
from the joints alone.

A controller that acts in Cartesian space (the impedance law of
:mod:`spacearm.controllers.impedance`) needs, at every control sample, the
pose of a frame on its model (a gripper) and its Jacobian.  The controller's
model bundle is a backend's (the paper arm's closed form, or a tree); the
chain from the base to the frame is the same for every backend, so it is
packed once, in Python, from the Robot's tree (:func:`pack_chain`) and
evaluated by :func:`chain_kinematics`, allocation free, in O(length).

**The base frame.**  Everything is expressed in the robot's base frame: on a
fixed base the world, on a planar or free base the base body's frame (the
base coordinates at their neutral values: the joints alone fix a frame's pose
relative to the base, as they fix Umetani and Yoshida's H*).

**The chain** (:data:`CHAIN`): its length L (the joints between the base and
the frame, root first), the point (in the frame's body) and the frame's
rotation in that body, then per chain joint k: the robot joint it is
(0 .. n-1), its type (revolute or prismatic), its axis (joint frame) and its
placement ``(R_t, p_t)`` in the previous body (the first one's in the base
frame).  Rows beyond L are unused (a chain is at most n joints long).

**The recursion** (the URDF's, as in :mod:`spacearm.models.spatial`): with
``(R, p)`` the previous body's pose, ``p <- p + R p_t``, ``R <- R R_t``; the
joint's world axis ``z_k = R a_k`` at ``o_k = p``; then ``R <- R Rot(a_k,
q_j)`` (revolute) or ``p <- p + z_k q_j`` (prismatic).  The point is at
``x = p + R point`` and the frame's rotation is ``R R_f``.  The geometric
Jacobian (6, n), rows (linear velocity of the point, angular velocity), has
the columns ``(z_k x (x - o_k), z_k)`` (revolute) and ``(z_k, 0)``
(prismatic); the joints off the chain have zero columns.

Checked against Pinocchio's frame Jacobian (``tests/test_impedance.py``).
"""

from __future__ import annotations

import math

import numpy as np

from spacearm._jit import jit
from spacearm.layout import (
    ANG,
    LIN,
    MAT3,
    VEC3,
    XX,
    XY,
    XZ,
    YX,
    YY,
    YZ,
    ZX,
    ZY,
    ZZ,
    Layout,
    X,
    Y,
    Z,
)
from spacearm.models import spatial as sp
from spacearm.validation import SpacearmError

# joint types in the chain (spatial's codes)
C_REVOLUTE = sp.J_REVOLUTE
C_PRISMATIC = sp.J_PRISMATIC

CHAIN = Layout("frame chain", head=(("length", 1), ("point", VEC3), ("frame", MAT3)),
               joint=("joint", "jtype"),
               arrays=(("axis", VEC3), ("rot", MAT3), ("pos", VEC3)))
(CH_HEAD, CH_LENGTH, CH_POINT, CH_FRAME, CH_JOINT, CH_JTYPE, CH_AXIS, CH_ROT,
 CH_POS) = CHAIN.constants()
# what chain_kinematics writes: the frame's rotation and point (base frame),
# then per chain joint its world axis and origin (its scratch)
POSE = Layout("frame pose", head=(("rot", MAT3), ("point", VEC3), ("r", MAT3), ("tmp", MAT3)),
              arrays=(("z", VEC3), ("o", VEC3)))
PO_HEAD, PO_ROT, PO_POINT, PO_R, PO_TMP, PO_Z, PO_O = POSE.constants()




def chain_size(n: int) -> int:
    return CHAIN.size(n)


@jit
def pose_size(n):
    """POSE.size(n), callable from compiled code."""
    return PO_HEAD + (PO_O + VEC3) * n


def _neutral_pose(topo, body, b: int) -> tuple[np.ndarray, np.ndarray]:
    """World rotation and position of body ``b`` at the neutral configuration
    (every joint at zero, a free joint at the identity): the product of the
    joint placements from the root, as ``spatial.forward_kinematics`` gives
    there (a free joint's placement is its coordinates, the identity), in
    NumPy (packing a chain compiles nothing)."""
    path = []
    while b >= 0:
        path.append(b)
        b = int(topo[b, sp.T_PARENT])
    R, p = np.eye(3), np.zeros(3)
    for i in reversed(path):
        if int(topo[i, sp.T_JTYPE]) == sp.J_FREE:
            continue
        p = p + R @ body[i, sp.B_POS:sp.B_POS + 3]
        R = R @ body[i, sp.B_ROT:sp.B_ROT + 9].reshape(3, 3)
    return R, p


def pack_chain(robot, link: str, point=(0.0, 0.0, 0.0)) -> np.ndarray:
    """The chain of ``link`` of ``robot`` (a point in the link's frame), packed
    by :data:`CHAIN` (``robot.n_joints`` rows)."""
    tree = robot.tree
    if robot.coupled:
        raise SpacearmError(f"link: {robot.name} has coupled (mimic) joints; a Cartesian "
                            "law needs independent joints")
    if link not in tree.link_names:
        raise SpacearmError(f"link: expected one of {', '.join(tree.link_names)}, "
                            f"got {link!r}")
    k = tree.link_names.index(link)
    bi = int(tree.link_body[k])
    pose = np.asarray(tree.link_pose[k], float)
    n, nb = robot.n_joints, robot.n_base
    topo, body = tree.topo, tree.body
    path = []
    j = bi
    while j >= 0:
        path.append(j)
        j = int(topo[j, sp.T_PARENT])
    path.reverse()
    joints = [b for b in path if int(topo[b, sp.T_VI]) >= nb]
    if not joints:
        raise SpacearmError(f"link: {link!r} is on the base of {robot.name}; no joint "
                            "moves it")
    rows = {f: np.zeros((n, m)) for f, m in CHAIN.arrays}
    jidx = np.zeros(n)
    jtype = np.zeros(n)
    for r, b in enumerate(joints):
        jt = int(topo[b, sp.T_JTYPE])
        if jt not in (C_REVOLUTE, C_PRISMATIC):
            raise SpacearmError(f"link: the chain of {link!r} has a joint of type {jt}")
        Rt = body[b, sp.B_ROT:sp.B_ROT + 9].reshape(3, 3)
        pt = body[b, sp.B_POS:sp.B_POS + 3]
        parent = int(topo[b, sp.T_PARENT])
        if r == 0 and parent >= 0:   # placed on a base body: fold its neutral pose in
            Rp, pp = _neutral_pose(topo, body, parent)
            Rt, pt = Rp @ Rt, pp + Rp @ pt
        jidx[r] = int(topo[b, sp.T_VI]) - nb
        jtype[r] = jt
        rows["axis"][r] = body[b, sp.B_AXIS:sp.B_AXIS + 3]
        rows["rot"][r] = Rt.ravel()
        rows["pos"][r] = pt
    p = np.asarray(point, float)
    return CHAIN.pack(n, length=float(len(joints)),
                      point=pose[:3, :3] @ p + pose[:3, 3], frame=pose[:3, :3].ravel(),
                      joint=jidx, jtype=jtype, **rows)


@jit(inline="always")
def _mat_mul(A, a, B, b, C, c):
    """C[c:c+9] = A[a:a+9] B[b:b+9] (row major 3x3; C distinct from A, B)."""
    for i in range(3):
        for k in range(3):
            s = 0.0
            for m in range(3):
                s += A[a + 3 * i + m] * B[b + 3 * m + k]
            C[c + 3 * i + k] = s


@jit(inline="always")
def _axis_rot(ax, ay, az, th, out, o):
    """out[o:o+9] = the rotation by ``th`` about the unit axis (Rodrigues)."""
    c = math.cos(th)
    s = math.sin(th)
    v = 1.0 - c
    out[o + XX] = c + ax * ax * v
    out[o + XY] = ax * ay * v - az * s
    out[o + XZ] = ax * az * v + ay * s
    out[o + YX] = ay * ax * v + az * s
    out[o + YY] = c + ay * ay * v
    out[o + YZ] = ay * az * v - ax * s
    out[o + ZX] = az * ax * v - ay * s
    out[o + ZY] = az * ay * v + ax * s
    out[o + ZZ] = c + az * az * v


@jit(nrt=False, forceinline=False)
def chain_kinematics(chain, q, pose, J):
    """The frame's pose and Jacobian at joints ``q`` (n,): ``pose`` (POSE) gets
    its rotation and point in the base frame (and the chain joints' axes and
    origins), ``J`` (6, n) the geometric Jacobian of the point (rows: linear,
    then angular velocity, base-frame axes)."""
    n = q.shape[0]
    L = int(chain[CH_LENGTH])
    R = pose[PO_R:PO_R + MAT3]
    T = pose[PO_TMP:PO_TMP + MAT3]
    for i in range(MAT3):
        R[i] = 0.0
    R[XX] = 1.0
    R[YY] = 1.0
    R[ZZ] = 1.0
    px = 0.0
    py = 0.0
    pz = 0.0
    for k in range(L):
        rot = CH_HEAD + CH_ROT * n + k * MAT3
        pos = CH_HEAD + CH_POS * n + k * VEC3
        ax_at = CH_HEAD + CH_AXIS * n + k * VEC3
        tx, ty, tz = chain[pos + X], chain[pos + Y], chain[pos + Z]
        px += R[XX] * tx + R[XY] * ty + R[XZ] * tz
        py += R[YX] * tx + R[YY] * ty + R[YZ] * tz
        pz += R[ZX] * tx + R[ZY] * ty + R[ZZ] * tz
        _mat_mul(R, 0, chain, rot, T, 0)
        ax, ay, az = chain[ax_at + X], chain[ax_at + Y], chain[ax_at + Z]
        zo = PO_HEAD + PO_Z * n + k * VEC3
        oo = PO_HEAD + PO_O * n + k * VEC3
        pose[zo + X] = T[XX] * ax + T[XY] * ay + T[XZ] * az
        pose[zo + Y] = T[YX] * ax + T[YY] * ay + T[YZ] * az
        pose[zo + Z] = T[ZX] * ax + T[ZY] * ay + T[ZZ] * az
        pose[oo + X] = px
        pose[oo + Y] = py
        pose[oo + Z] = pz
        qj = q[int(chain[CH_HEAD + CH_JOINT * n + k])]
        if int(chain[CH_HEAD + CH_JTYPE * n + k]) == C_REVOLUTE:
            # R <- T Rot(a, q): the rotation built in the frame slot, then multiplied
            _axis_rot(ax, ay, az, qj, pose, PO_ROT)
            _mat_mul(T, 0, pose, PO_ROT, R, 0)
        else:
            for i in range(MAT3):
                R[i] = T[i]
            px += pose[zo + X] * qj
            py += pose[zo + Y] * qj
            pz += pose[zo + Z] * qj
    # the point and the frame's rotation
    cx, cy, cz = chain[CH_POINT + X], chain[CH_POINT + Y], chain[CH_POINT + Z]
    xx = px + R[XX] * cx + R[XY] * cy + R[XZ] * cz
    xy = py + R[YX] * cx + R[YY] * cy + R[YZ] * cz
    xz = pz + R[ZX] * cx + R[ZY] * cy + R[ZZ] * cz
    pose[PO_POINT + X] = xx
    pose[PO_POINT + Y] = xy
    pose[PO_POINT + Z] = xz
    _mat_mul(R, 0, chain, CH_FRAME, pose, PO_ROT)
    for r in range(6):
        for j in range(n):
            J[r, j] = 0.0
    for k in range(L):
        j = int(chain[CH_HEAD + CH_JOINT * n + k])
        zo = PO_HEAD + PO_Z * n + k * VEC3
        oo = PO_HEAD + PO_O * n + k * VEC3
        zx, zy, zz = pose[zo + X], pose[zo + Y], pose[zo + Z]
        if int(chain[CH_HEAD + CH_JTYPE * n + k]) == C_REVOLUTE:
            rx = xx - pose[oo + X]
            ry = xy - pose[oo + Y]
            rz = xz - pose[oo + Z]
            J[LIN + X, j] = zy * rz - zz * ry
            J[LIN + Y, j] = zz * rx - zx * rz
            J[LIN + Z, j] = zx * ry - zy * rx
            J[ANG + X, j] = zx
            J[ANG + Y, j] = zy
            J[ANG + Z, j] = zz
        else:
            J[LIN + X, j] = zx
            J[LIN + Y, j] = zy
            J[LIN + Z, j] = zz


def frame_kinematics(chain: np.ndarray, q) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(rotation (3, 3), point (3,), Jacobian (6, n)) of a packed chain at
    joints ``q``, by :func:`chain_kinematics` (the Python face, for tests and
    set-points)."""
    q = np.ascontiguousarray(q, dtype=float)
    n = q.shape[0]
    pose = np.zeros(pose_size(n))
    J = np.zeros((6, n))
    chain_kinematics(np.ascontiguousarray(chain, dtype=float), q, pose, J)
    return (pose[PO_ROT:PO_ROT + MAT3].reshape(3, 3).copy(),
            pose[PO_POINT:PO_POINT + VEC3].copy(), J)


__all__ = ["CHAIN", "POSE", "chain_kinematics", "chain_size", "frame_kinematics",
           "pack_chain", "pose_size"]
