"""The base types a Robot can stand on: one registry.

A base is the joint between the world and a tree's root link, as in
Pinocchio, where a floating base is just another joint type:

* ``fixed``: the root link welded to the world (no coordinates);
* ``planar``: the root link moves in the world's x-y plane,
  ``q = (x0, y0, th0)`` its origin and yaw, ``v`` their world-frame rates
  (a prismatic x, a prismatic y and a revolute z joint);
* ``free``: Pinocchio's free flyer, ``q = (x, y, z, qx, qy, qz, qw)`` the root
  link's pose in the world, ``v = (v, w)`` its linear and angular velocity in
  its own frame (one 6-DOF joint, integrated on SE(3)).

A base type names its coordinates, builds its joints into a tree
(:func:`spacearm.models.urdf.build_tree` calls ``build``), gives its neutral
configuration, and converts the world-frame momentum into the momentum
conjugate to its velocity (``base_momentum``).  The CLI's ``--base`` choices,
the scenarios' ``[robot] base`` and the URDF loader read :data:`BASES`.

Adding one is a new :class:`BaseType` (in its own file if it is more than a
few lines) and one :func:`register` line here.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from spacearm.validation import SpacearmError


@dataclass(frozen=True)
class BaseType:
    """A base joint.

    Attributes
    ----------
    name : str
    nq, nv : int
        Its configuration and velocity coordinates (first in q and v).
    coordinates, rates : tuple of str
        Their names in a state vector.
    neutral : tuple of float
        Its configuration at rest at the origin.
    build : (new_body) -> int
        Adds its bodies to a tree under construction with
        ``new_body(parent, joint_type, axis, placement)`` and returns the body
        that carries the root link (-1: the world).
    base_momentum : (robot, q, P, L) -> (nv,) array, or None
        The base rows of M v from the world-frame linear momentum P and the
        angular momentum L about the world origin (None: not floating).
    in_plane : bool
        Whether it keeps the root link in the world's x-y plane.
    check : (q_base) -> None, or None
        Raises a SpacearmError for an invalid base configuration.
    qdot : (q_base, v_base) -> (nq,) array
        The rate of its configuration under its velocity (kinematics).
    attitude : (q_base, q_ref) -> float
        Its rotation from the attitude ``q_ref`` [rad]: the signed yaw change
        of a planar base, the (positive) rotation angle of a free one.
    angular_rate : (q_base, v_base) -> (3,) array
        Its angular velocity in world axes [rad/s].
    n_position : int
        The leading coordinates that are its position in the world.
    """

    name: str
    nq: int
    nv: int
    coordinates: tuple[str, ...]
    rates: tuple[str, ...]
    neutral: tuple[float, ...]
    build: Callable
    base_momentum: Callable | None = None
    in_plane: bool = True
    check: Callable | None = None
    qdot: Callable | None = None
    attitude: Callable | None = None
    angular_rate: Callable | None = None
    n_position: int = 0
    doc: str = ""

    @property
    def floating(self) -> bool:
        return self.nv > 0


BASES: dict[str, BaseType] = {}


def register(base: BaseType) -> BaseType:
    if not isinstance(base, BaseType):
        raise SpacearmError(f"register: expected a BaseType, got {base!r}")
    if len(base.coordinates) != base.nq or len(base.rates) != base.nv \
            or len(base.neutral) != base.nq:
        raise SpacearmError(f"register: base {base.name!r}: coordinates, rates and neutral "
                            "must have nq, nv and nq entries")
    BASES[base.name] = base
    return base


def base_type(name: str) -> BaseType:
    """The registered base ``name``, or a SpacearmError listing them."""
    if name not in BASES:
        raise SpacearmError(f"base: expected one of {', '.join(BASES)}, got {name!r}")
    return BASES[name]


def _fixed(new_body) -> int:
    return -1


def _planar(new_body) -> int:
    from spacearm.models import spatial as sp

    bx = new_body(-1, sp.J_PRISMATIC, np.array([1.0, 0.0, 0.0]), np.eye(4))
    by = new_body(bx, sp.J_PRISMATIC, np.array([0.0, 1.0, 0.0]), np.eye(4))
    return new_body(by, sp.J_REVOLUTE, np.array([0.0, 0.0, 1.0]), np.eye(4))


def _planar_momentum(robot, q, P, L) -> np.ndarray:
    x, y = q[0], q[1]        # x, y world; yaw about the base origin
    return np.array([P[0], P[1], L[2] - (x * P[1] - y * P[0])])


def _planar_attitude(qb, q_ref) -> float:
    return float(qb[2] - q_ref[2])


def _planar_rate(qb, vb) -> np.ndarray:
    return np.array([0.0, 0.0, vb[2]])


def _rotation(qb) -> np.ndarray:
    from spacearm.models import spatial as sp

    return np.array(sp.quat_to_rot(qb[3], qb[4], qb[5], qb[6])).reshape(3, 3)


def _free_qdot(qb, vb) -> np.ndarray:
    """p' = R v; quat' = 1/2 quat (x) (w, 0), quaternions (x, y, z, w)."""
    x, y, z, w = qb[3], qb[4], qb[5], qb[6]
    wx, wy, wz = vb[3], vb[4], vb[5]
    return np.concatenate([_rotation(qb) @ vb[:3], 0.5 * np.array([
        w * wx + y * wz - z * wy, w * wy + z * wx - x * wz, w * wz + x * wy - y * wx,
        -x * wx - y * wy - z * wz])])


def _free_attitude(qb, q_ref) -> float:
    """The angle of the rotation between two attitudes."""
    d = abs(float(np.dot(qb[3:7], q_ref[3:7])))
    return 2.0 * math.acos(min(1.0, d))


def _free_rate(qb, vb) -> np.ndarray:
    return _rotation(qb) @ vb[3:6]


def _free(new_body) -> int:
    from spacearm.models import spatial as sp

    return new_body(-1, sp.J_FREE, np.zeros(3), np.eye(4))


def _unit_quaternion(qb) -> None:
    n = float(np.linalg.norm(qb[3:7]))
    if abs(n - 1.0) > 1e-6:
        raise SpacearmError(f"q: the base quaternion q[3:7] must be unit, has norm {n}")


def _free_momentum(robot, q, P, L) -> np.ndarray:
    R = robot.frame_pose(q, robot.link_names[0])[:3, :3]
    p = q[:3]                # linear and angular, base frame, about its origin
    return np.concatenate([R.T @ P, R.T @ (L - np.cross(p, P))])


FIXED = register(BaseType("fixed", 0, 0, (), (), (), _fixed,
                          qdot=lambda qb, vb: np.zeros(0), attitude=lambda qb, q_ref: 0.0,
                          angular_rate=lambda qb, vb: np.zeros(3),
                          doc="the root link welded to the world"))
PLANAR = register(BaseType(
    "planar", 3, 3, ("x0", "y0", "th0"), ("xd0", "yd0", "thd0"), (0.0, 0.0, 0.0), _planar,
    _planar_momentum, qdot=lambda qb, vb: np.asarray(vb, float).copy(),
    attitude=_planar_attitude, angular_rate=_planar_rate, n_position=2,
    doc="the root link moves in the world's x-y plane (x0, y0, yaw th0)"))
FREE = register(BaseType(
    "free", 7, 6, ("x0", "y0", "z0", "qx0", "qy0", "qz0", "qw0"),
    ("vx0", "vy0", "vz0", "wx0", "wy0", "wz0"), (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0), _free,
    _free_momentum, in_plane=False, check=_unit_quaternion, qdot=_free_qdot,
    attitude=_free_attitude, angular_rate=_free_rate, n_position=3,
    doc="a free flyer: the root link's pose in the world (Pinocchio's)"))

__all__ = ["BASES", "BaseType", "base_type", "register"]
