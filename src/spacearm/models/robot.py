"""Robots of any size from URDF: kinematic trees on a fixed, planar or free base.

``Robot.from_urdf(path, base=...)`` loads a tree (:mod:`spacearm.models.urdf`)
whose dynamics run in the compiled O(n) algorithms of
:mod:`spacearm.models.spatial`.

Coordinates
-----------
* ``base="fixed"``: ``q`` the joint positions, ``v = qd``.
* ``base="planar"``: ``q = (x0, y0, th0, joints)`` the root link's frame in
  the world's x-y plane and its yaw, ``v`` their world-frame rates (the
  convention of :class:`~spacearm.models.FreeFloatingArm`).  The base moves
  in the plane only.
* ``base="free"``: Pinocchio's free flyer, ``q = (x, y, z, qx, qy, qz, qw,
  joints)`` the root link's pose in the world, ``v = (v, w, qd)`` its linear
  and angular velocity in its own frame.

Gravity defaults to zero (this is space).  Joints are ordered depth first,
siblings by joint name: the order of urdfdom, hence of Pinocchio.  Spatial
quantities are (linear, angular).

References
----------
Umetani, Y. and Yoshida, K. (1989). Resolved motion rate control of space
manipulators with generalized Jacobian matrix. IEEE Trans. Robot. Autom. 5(3).
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from functools import cached_property
from pathlib import Path
from typing import NamedTuple

import numpy as np

from spacearm._jit import version
from spacearm.models import backends, fastcall, planar
from spacearm.models import spatial as sp
from spacearm.models.backends.closed_form import (
    FixedArmForms,
    FreeArmForms,
    TwoLink,
    as_vector,
    recognize,
)
from spacearm.models.bases import BASES, BaseType, base_type
from spacearm.models.params import Payload
from spacearm.models.two_link import two_link_urdf
from spacearm.models.urdf import (
    Tree,
    URDFWarning,
    _combine,
    build_tree,
    parse,
    spatial_inertia,
)
from spacearm.validation import SpacearmError

PACKAGED_DIR = Path(__file__).resolve().parent / "robots"


def packaged_robots() -> dict[str, Path]:
    """Name -> path of the URDFs shipped with spacearm."""
    return {p.stem: p for p in sorted(PACKAGED_DIR.glob("*.urdf"))}


# the bases each packaged robot is meant for, the first its default (scripts/make_robots.py)
PACKAGED_BASES = {
    "paper_2link": ("fixed", "planar"),   # FixedBaseArm (with gravity), FreeFloatingArm
    "planar_3link": ("planar",),          # a free-floating base in the x-y plane
    "servicer_7dof": ("free",),           # a free-flying servicer
    "dual_arm_servicer": ("free",),
}


def intended_bases(name: str) -> tuple[str, ...]:
    """The bases a packaged robot is meant for, its default first (a robot not
    listed in :data:`PACKAGED_BASES`: fixed)."""
    return PACKAGED_BASES.get(name, ("fixed",))


def closest_robot(name: str) -> str | None:
    """The packaged robot's name closest to ``name`` (difflib), or None."""
    import difflib

    names = list(packaged_robots())
    by_case = {n.lower(): n for n in names}
    match = difflib.get_close_matches(str(name).lower(), list(by_case), n=1, cutoff=0.6)
    return by_case[match[0]] if match else None


def unknown_robot(name: str) -> str:
    """``"expected one of a, b, c, got 'x' (did you mean 'y'?)"``."""
    guess = closest_robot(name)
    hint = f" (did you mean {guess!r}?)" if guess else ""
    return f"expected one of {', '.join(packaged_robots())}, got {name!r}{hint}"


def _vector(name: str, value, n: int) -> np.ndarray:
    """``as_vector``, contiguous (one compiled specialisation)."""
    return np.ascontiguousarray(as_vector(name, value, n))


def _gravity(value) -> np.ndarray:
    return _vector("gravity", value, 3)


def quat_exp(w: np.ndarray) -> np.ndarray:
    """Unit quaternion (x, y, z, w) of the rotation vector ``w``."""
    th = float(np.linalg.norm(w))
    if th < 1e-8:
        xyz = 0.5 * w * (1.0 - th * th / 24.0)
        return np.array([*xyz, 1.0 - th * th / 8.0])
    return np.array([*(math.sin(0.5 * th) / th * w), math.cos(0.5 * th)])


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of quaternions in (x, y, z, w) order."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return np.array([aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw,
                     aw * bw - ax * bx - ay * by - az * bz])


_OK = fastcall.OK
_NDARRAY, _F64, _empty = np.ndarray, fastcall.F64, np.empty


class _FastArgs(NamedTuple):
    """A Robot's checked compiled entry and what it takes besides the call's
    inputs (unpacked at each call: a tuple's unpacking costs less than its
    fields read one by one, on a path of about a microsecond)."""
    call: object
    direct: object   # the same entry past numba's dispatch (fastcall.direct)
    pack: np.ndarray   # the tree's arrays and the Robot's workspace (fastcall.pack_tree)
    shape: tuple    # of the result


class _FastLink(NamedTuple):
    """The Jacobian's fast call for one link (one lookup on a path of 0.8 us)."""
    direct: object
    pack: np.ndarray
    link: int   # its row in the pack
    shape: tuple


class Robot:
    """A rigid-body tree with compiled dynamics.

    Build with :meth:`from_urdf`, :meth:`from_urdf_string` or :meth:`packaged`.

    Attributes
    ----------
    nq, nv : int
        Sizes of the configuration and of the velocity.
    n_joints : int
        Actuated joints (the base excluded).
    joint_names, link_names : tuple of str
    parents : tuple
        Parent link name of each link (None for the root).
    total_mass : float
        [kg], the base included.
    base : str
        "fixed", "planar" or "free".
    gravity : (3,) array
        [m/s^2], world frame.
    """

    def __init__(self, tree: Tree, gravity=(0.0, 0.0, 0.0), source: str = "<robot>",
                 urdf: str | None = None, two_link: TwoLink | None = None,
                 options: dict | None = None) -> None:
        self.tree = tree
        self._options = dict(options or {})   # strict, mimic of from_urdf (fixed_base_model)
        self.source = source
        self.urdf = urdf
        self._scaled_from = None   # (nominal Robot, mass_scale, inertia_scale) of scaled()
        # the tree's arrays and links in one vector for the fast path, the
        # workspace a view into it (fastcall.pack_tree)
        self._pack = fastcall.pack_tree(
            tree.topo, tree.body, tree.link_body,
            [np.asarray(pose)[:3, 3] for pose in tree.link_pose] or np.zeros((0, 3)),
            _gravity(gravity))
        self._W = fastcall.pack_workspace(self._pack)
        self._gravity = fastcall.pack_gravity(self._pack)
        # the two-link parameters this robot was built from (FixedBaseArm,
        # FreeFloatingArm): exactly the closed form's, where reading them back
        # from the tree could differ in the last bit
        self._two_link = two_link
        self._backend: str | None = None   # forced by using()

    # a copy (pickle, deepcopy) makes its workspace a view into its own pack
    # again, and compiles its fast entries anew on first use (a compiled
    # dispatcher does not pickle)
    def __getstate__(self) -> dict:
        return {k: v for k, v in self.__dict__.items()
                if k not in ("_W", "_gravity") and not k.startswith("_fast")}

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._W = fastcall.pack_workspace(self._pack)
        self._gravity = fastcall.pack_gravity(self._pack)

    @property
    def gravity(self) -> np.ndarray:
        """(3,) [m/s^2], world frame: a view into the pack the compiled entries
        read (assigning it, or writing into it, changes what they use)."""
        return self._gravity

    @gravity.setter
    def gravity(self, value) -> None:
        self._gravity[:] = _gravity(value)

    # ------------------------------------------------------------------ loading
    @classmethod
    def from_urdf_string(cls, text: str, base: str | None = None, gravity=(0.0, 0.0, 0.0),
                         source: str = "<string>", two_link: TwoLink | None = None,
                         strict: bool = False, mimic: str = "independent") -> Robot:
        """A Robot from URDF text (see :meth:`from_urdf`)."""
        if base is not None:
            base_type(base)
        notes: list[str] = []
        tree = build_tree(parse(text, source, notes), source, base, strict=bool(strict),
                          mimic=mimic, notes=notes, check_singular=two_link is None)
        return cls(tree, gravity, source, text, two_link,
                   {"strict": bool(strict), "mimic": mimic})

    @classmethod
    def from_urdf(cls, path, base: str | None = None, gravity=(0.0, 0.0, 0.0),
                  strict: bool = False, mimic: str = "independent") -> Robot:
        """A Robot from a URDF file.

        Parameters
        ----------
        path : str or Path
        base : {"fixed", "planar", "free"} or None
            How the root link is held; None: as the file says (a ``floating``
            or ``planar`` joint from the root link), else fixed.
        gravity : (3,) [m/s^2], world frame.
        strict : bool
            Refuse inertias that are not physical (else: a warning).
        mimic : {"independent", "couple"}
            Mimic joints as joints of their own (with a warning), or coupled
            to the joint they mimic (q = multiplier * q_parent + offset): they
            then leave ``nq``, ``nv``, ``n_joints`` and the actuated joints.

        Notes
        -----
        Warnings (:class:`~spacearm.models.urdf.URDFWarning`) are also kept
        in ``robot.warnings``.
        """
        path = Path(path)
        try:
            text = path.read_text(encoding="utf-8")
        except (OSError, UnicodeError) as exc:
            reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else exc
            raise SpacearmError(f"{path}: cannot read: {reason}") from None
        return cls.from_urdf_string(text, base, gravity, source=str(path), strict=strict,
                                    mimic=mimic)

    @classmethod
    def from_mjcf(cls, path, base: str | None = None, gravity=None) -> Robot:
        """A Robot from an MJCF file, compiled by MuJoCo (the ``mjcf`` extra):
        see :mod:`spacearm.models.mjcf`.  ``gravity`` None: the model's
        ``<option gravity>``."""
        from spacearm.models.mjcf import load_mjcf

        tree, g = load_mjcf(path, base)
        return cls(tree, g if gravity is None else gravity, str(path), None, None,
                   {"mjcf": str(path)})

    @classmethod
    def load(cls, path, base: str | None = None, gravity=None, **options) -> Robot:
        """A Robot from a URDF or (``.xml``, ``.mjcf``) an MJCF file."""
        if Path(path).suffix.lower() in (".xml", ".mjcf"):
            if options:
                raise SpacearmError(f"{path}: {', '.join(options)}: URDF options, not for "
                                    "MJCF")
            return cls.from_mjcf(path, base, gravity)
        return cls.from_urdf(path, base, (0.0, 0.0, 0.0) if gravity is None else gravity,
                             **options)

    @classmethod
    def packaged(cls, name: str, base: str | None = None, gravity=(0.0, 0.0, 0.0)) -> Robot:
        """A robot shipped with spacearm, on ``base`` (default: the base it is
        meant for, :func:`intended_bases`: free for the servicers)."""
        robots = packaged_robots()
        if name not in robots:
            raise SpacearmError(f"robot: {unknown_robot(name)}")
        return cls.from_urdf(robots[name], intended_bases(name)[0] if base is None else base,
                             gravity)

    @classmethod
    def from_arm(cls, arm, base=None) -> Robot:
        """The two-link planar arm of ``ArmParams`` as a tree: on a fixed base
        with gravity -g along y (``FixedBaseArm``), or with ``BaseParams`` on a
        planar free-floating base (``FreeFloatingArm``, no gravity)."""
        text = two_link_urdf(arm, base)
        if base is None:
            return cls.from_urdf_string(text, "fixed", (0.0, -arm.g, 0.0), "<two-link arm>",
                                        TwoLink(arm))
        return cls.from_urdf_string(text, "planar", (0.0, 0.0, 0.0), "<two-link arm>",
                                    TwoLink(arm, base))

    def __repr__(self) -> str:
        return (f"Robot({self.tree.name!r}, base={self.base!r}, n_joints={self.n_joints}, "
                f"nq={self.nq}, nv={self.nv})")

    # --------------------------------------------------------------- attributes
    @property
    def name(self) -> str:
        return self.tree.name

    @property
    def base(self) -> str:
        return self.tree.base

    @property
    def nq(self) -> int:
        return self.tree.nq - self._n_mimic

    @property
    def nv(self) -> int:
        return self.tree.nv - self._n_mimic

    @property
    def n_joints(self) -> int:
        """Actuated joints: the independent ones when mimic joints are coupled."""
        return len(self.joint_names)

    @property
    def _n_mimic(self) -> int:
        m = self.tree.mimic
        return 0 if m is None else m.G.shape[0] - m.G.shape[1]

    @property
    def warnings(self) -> tuple[str, ...]:
        """The warnings given while loading (mimic, inertia, skipped tags)."""
        return self.tree.notes

    @property
    def coupled(self) -> bool:
        """Whether mimic joints are coupled (``mimic="couple"``)."""
        return self.tree.mimic is not None

    @cached_property
    def coupling(self) -> np.ndarray | None:
        """G (tree.nv, nv): the full tree's velocity ``G @ v`` (None: uncoupled)."""
        m = self.tree.mimic
        if m is None:
            return None
        nb = self.n_base
        G = np.zeros((self.tree.nv, self.nv))
        G[:nb, :nb] = np.eye(nb)
        G[nb:, nb:] = m.G
        return G

    def full_q(self, q) -> np.ndarray:
        """The full tree's configuration (mimic joints included)."""
        q = self._q(q)
        m = self.tree.mimic
        if m is None:
            return q
        nqb = self.base_type.nq
        return np.concatenate([q[:nqb], m.G @ q[nqb:] + m.offset])

    def _full_v(self, name: str, v) -> np.ndarray:
        v = _vector(name, v, self.nv)
        G = self.coupling
        return v if G is None else np.ascontiguousarray(G @ v)

    def _reduce(self, f: np.ndarray) -> np.ndarray:
        G = self.coupling
        return f if G is None else G.T @ f

    def _select(self, values: np.ndarray) -> np.ndarray:
        """Per-joint values of the full tree -> of the actuated joints."""
        m = self.tree.mimic
        return values.copy() if m is None else values[m.independent]

    @property
    def base_type(self) -> BaseType:
        """The base joint (:data:`spacearm.models.bases.BASES`)."""
        return BASES[self.base]

    @property
    def n_base(self) -> int:
        """Velocity coordinates of the base: 0, 3 or 6."""
        return self.base_type.nv

    @property
    def joint_names(self) -> tuple[str, ...]:
        m = self.tree.mimic
        names = self.tree.joint_names
        return names if m is None else tuple(names[i] for i in m.independent)

    @property
    def link_names(self) -> tuple[str, ...]:
        return self.tree.link_names

    @property
    def parents(self) -> tuple[str | None, ...]:
        return self.tree.link_parent

    @property
    def total_mass(self) -> float:
        return float(np.sum(self.tree.link_mass))

    @property
    def joint_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) of the actuated joints (a coupled mimic joint's own
        limits are not enforced)."""
        return self._select(self.tree.lower), self._select(self.tree.upper)

    @property
    def effort(self) -> np.ndarray:
        """Effort limits of the actuated joints [N m or N] (inf: none)."""
        return self._select(self.tree.effort)

    @cached_property
    def is_planar(self) -> bool:
        """Every joint axis (and the base, if any) moves in the world's x-y plane
        at q = 0: revolute axes along z, prismatic axes in the plane."""
        if not self.base_type.in_plane:
            return False
        W = self._W
        sp.forward_kinematics(self.tree.topo, self.tree.body, self.full_q(self.neutral()), W)
        for b, jt in zip(self.tree.joint_body, self.tree.joint_types):
            R = W[b, sp.W_OR:sp.W_OR + 9].reshape(3, 3)
            a = R @ self.tree.body[b, sp.B_AXIS:sp.B_AXIS + 3]
            if jt == "prismatic" and abs(a[2]) > 1e-9:
                return False
            if jt != "prismatic" and (abs(a[0]) > 1e-9 or abs(a[1]) > 1e-9):
                return False
        return True

    def neutral(self) -> np.ndarray:
        """The configuration with every coordinate zero (identity base attitude)."""
        q = np.zeros(self.nq)
        b = self.base_type
        q[:b.nq] = b.neutral
        return q

    # ----------------------------------------------------------------- helpers
    def _q(self, q) -> np.ndarray:
        q = _vector("q", q, self.nq)
        check = self.base_type.check
        if check is not None:
            check(q[:self.base_type.nq])
        return q

    def _link(self, link) -> tuple[int, np.ndarray]:
        try:
            k = self.tree.link_names.index(link)
        except ValueError:
            raise SpacearmError(
                f"link: expected one of {', '.join(self.tree.link_names)}, got {link!r}"
            ) from None
        return int(self.tree.link_body[k]), self.tree.link_pose[k]

    def base_split(self, v) -> tuple[np.ndarray, np.ndarray]:
        """(base part, joint part) of a velocity-sized vector."""
        nb = self.n_base
        return v[:nb], v[nb:]

    # ------------------------------------------ the compiled dynamics (backend)
    @cached_property
    def moves_in_plane(self) -> bool:
        """Every body frame keeps z along the world's z (rotations about z,
        revolute axes along z, prismatic axes in the plane): the 3-vector
        algorithms of :mod:`spacearm.models.planar` run it exactly."""
        return planar.is_planar_layout(self.tree.topo, self.tree.body)

    @cached_property
    def two_link(self) -> TwoLink | None:
        """The paper's arm as parameters, when this robot is it
        (:func:`spacearm.models.backends.closed_form.recognize`), else None."""
        return self._two_link if self._two_link is not None else recognize(self)

    @property
    def closed_form(self):
        """The two-link closed forms from Python (``FixedArmForms`` or
        ``FreeArmForms``), or None."""
        tl = self.two_link
        if tl is None or self.base not in ("fixed", "planar"):
            return None
        return FixedArmForms(tl, self) if self.base == "fixed" else FreeArmForms(tl, self)

    @cached_property
    def backend(self) -> backends.Backend:
        """The compiled dynamics that run this robot: the first registered
        backend that accepts it (:mod:`spacearm.models.backends`)."""
        if self._backend is not None:
            return backends.BACKENDS[self._backend]
        return backends.choose(self)

    def using(self, backend: str) -> Robot:
        """The same robot on the named backend (tests and benchmarks compare
        backends; a user never needs it).  The backend must accept it."""
        b = backends.BACKENDS.get(backend)
        if b is None:
            raise SpacearmError(f"backend: expected one of {', '.join(backends.BACKENDS)}, "
                                f"got {backend!r}")
        if not b.accepts(self):
            raise SpacearmError(f"backend: {backend!r} does not run {self.name!r}")
        out = Robot(self.tree, self.gravity, self.source, self.urdf, self._two_link,
                    self._options)
        out._scaled_from = self._scaled_from
        out._backend = backend
        return out

    @property
    def state_size(self) -> int:
        return self.nq + self.nv

    @property
    def state_names(self) -> tuple[str, ...]:
        b = self.base_type
        return (*b.coordinates, *self.joint_names, *b.rates,
                *(f"{j}_rate" for j in self.joint_names))

    @property
    def joint_index(self) -> tuple[int, int]:
        return self.nq - self.n_joints, self.nq + self.nv - self.n_joints

    @cached_property
    def plant_params(self) -> np.ndarray:
        """The robot packed for its backend's plant."""
        return np.ascontiguousarray(self.backend.plant_params(self), dtype=float)

    @cached_property
    def model_params(self) -> np.ndarray:
        """The robot packed for its backend's joint-space model (a controller's)."""
        return np.ascontiguousarray(self.backend.model_params(self), dtype=float)

    @property
    def topology(self) -> np.ndarray:
        return self.backend.topology(self)

    def plant_work_size(self) -> int:
        """Scratch floats of one run's plant (its backend's)."""
        return int(self.backend.plant_work(self))

    def model_work_size(self) -> int:
        """Scratch floats of a controller's model of this robot."""
        return int(self.backend.model_work(self))

    def state(self, q, v) -> np.ndarray:
        """The state vector (q, v)."""
        return np.concatenate([self._q(q), _vector("v", v, self.nv)])

    def start_state(self, q0, qd0=None) -> np.ndarray:
        """Joints at (q0, qd0), the base (if any) at the origin, at rest
        relative to zero momentum."""
        n = self.n_joints
        q = self.neutral()
        q[self.nq - n:] = _vector("q0", q0, n)
        qd = np.zeros(n) if qd0 is None else _vector("qd0", qd0, n)
        v = self.zero_momentum_velocity(q, qd) if self.n_base else qd
        return np.concatenate([q, v])

    def joint_state(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        jq, jv = self.joint_index
        n = self.n_joints
        return x[..., jq:jq + n], x[..., jv:jv + n]

    def mass_matrices(self, q: np.ndarray) -> np.ndarray:
        """The joint-space inertia along an (N, n_joints) path: M for a fixed
        base, H* for a floating one."""
        q = np.asarray(q, dtype=float)
        forms = self.closed_form
        if forms is not None:   # a compiled loop over the closed form: the same numbers
            return forms.mass_matrices(q)
        out = np.zeros((q.shape[0], self.n_joints, self.n_joints))
        full = self.neutral()
        n = self.n_joints
        for k in range(q.shape[0]):
            full[self.nq - n:] = q[k]
            out[k] = self.generalized_inertia(full) if self.n_base else self.mass_matrix(full)
        return out

    def with_payload(self, link: str, mass: float, com, inertia) -> Robot:
        """The robot with a rigid body fixed to ``link`` (a grasped object):
        ``mass`` [kg], its centre of mass ``com`` (3,) and its inertia about it
        (3x3) in the link's frame.  The link's body carries both (parallel
        axes); the tree, the joints and their limits are unchanged.  The
        two-link arm keeps its closed form (``ArmParams.with_payload``)."""
        m = float(mass)
        if not (math.isfinite(m) and m >= 0):
            raise SpacearmError(f"mass: expected a finite mass >= 0, got {mass!r}")
        c = _vector("com", com, 3)
        Ic = np.asarray(inertia, dtype=float)
        if Ic.shape != (3, 3) or not np.all(np.isfinite(Ic)):
            raise SpacearmError("inertia: expected a finite 3x3 matrix")
        bi, pose = self._link(link)
        if bi < 0:
            raise SpacearmError(f"link: {link!r} is fixed to the world; a payload there "
                                "does not move")
        body = self.tree.body.copy()
        bodies = {bi: (body[bi, sp.B_MASS], body[bi, sp.B_COM:sp.B_COM + 3].copy(),
                       body[bi, sp.B_ICOM:sp.B_ICOM + 9].reshape(3, 3).copy())}
        _combine(bodies, bi, m, c, Ic, pose)
        mt, ct, It = bodies[bi]
        body[bi, sp.B_MASS] = mt
        body[bi, sp.B_COM:sp.B_COM + 3] = ct
        body[bi, sp.B_ICOM:sp.B_ICOM + 9] = It.ravel()
        body[bi, sp.B_I6:sp.B_I6 + 36] = spatial_inertia(mt, ct, It).ravel()
        link_mass = self.tree.link_mass.copy()
        link_mass[self.tree.link_names.index(link)] += m
        tree = dataclasses.replace(self.tree, body=body, link_mass=link_mass)
        two_link = None
        if self._two_link is not None and bi == int(self.tree.joint_body[-1]):
            # the closed form's payload: centre of mass from the end effector in
            # the link-2 frame (the body frame), inertia about z
            arm = self._two_link.arm
            R, p = pose[:3, :3], pose[:3, 3]
            cb = p + R @ c
            Iz = float((R @ Ic @ R.T)[2, 2])
            two_link = dataclasses.replace(self._two_link, arm=arm.with_payload(
                Payload(m=m, I=Iz, offset=(float(cb[0] - arm.l[1]), float(cb[1])))))
        # (not "mjcf": fixed_base_model would reload the file without the payload)
        options = {k: v for k, v in self._options.items() if k != "mjcf"}
        return Robot(tree, self.gravity, self.source, None, two_link, options)

    def scaled(self, mass_scale=1.0, inertia_scale=1.0) -> Robot:
        """The same tree with the body of joint j ``mass_scale[j]`` times as
        heavy and its rotational inertia about the centre of mass
        ``mass_scale[j] * inertia_scale[j]`` times as large (centres of mass
        kept; the base unchanged): a true plant that differs from the nominal
        model a controller holds.  A number scales every joint."""
        n = self.n_joints
        ms = _vector("mass_scale", np.broadcast_to(np.asarray(mass_scale, float), (n,)), n)
        js = _vector("inertia_scale", np.broadcast_to(np.asarray(inertia_scale, float), (n,)), n)
        if np.any(ms <= 0) or np.any(js <= 0):
            raise SpacearmError("mass_scale, inertia_scale: expected numbers > 0")
        body = self.tree.body.copy()
        mf, jf = ms, js   # per joint of the full tree
        if self.tree.mimic is not None:   # a mimic joint's body scales as its parent's
            cols = np.argmax(np.abs(self.tree.mimic.G), axis=1)
            mf, jf = ms[cols], js[cols]
        for j, b in enumerate(self.tree.joint_body):
            m = body[b, sp.B_MASS] * mf[j]
            c = body[b, sp.B_COM:sp.B_COM + 3]
            Ic = body[b, sp.B_ICOM:sp.B_ICOM + 9].reshape(3, 3) * (mf[j] * jf[j])
            body[b, sp.B_MASS] = m
            body[b, sp.B_ICOM:sp.B_ICOM + 9] = Ic.ravel()
            body[b, sp.B_I6:sp.B_I6 + 36] = spatial_inertia(m, c, Ic).ravel()
        link_mass = self.tree.link_mass.copy()
        # a link's mass scales once, by the last joint that carries it (an MJCF
        # body with several joints)
        for link, j in {link: j for j, link in enumerate(self.tree.joint_link)}.items():
            link_mass[self.tree.link_names.index(link)] *= mf[j]
        tree = dataclasses.replace(self.tree, body=body, link_mass=link_mass)
        two_link = None
        if self._two_link is not None:   # the same scaling of the closed form's parameters
            arm = self._two_link.arm
            two_link = dataclasses.replace(self._two_link, arm=dataclasses.replace(
                arm, m=tuple(float(m * f) for m, f in zip(arm.m, ms)),
                I=tuple(float(i * (f * g)) for i, f, g in zip(arm.I, ms, js))))
        out = Robot(tree, self.gravity, self.source, None, two_link, self._options)
        out._scaled_from = (self, ms, js)
        return out

    def fixed_base_model(self) -> Robot:
        """The same arm with its root welded to the world (a controller's
        fixed-base model of a floating plant)."""
        if self._two_link is not None and self._two_link.base is not None:
            # the closed form's own fixed-base arm (no gravity in orbit)
            return Robot.from_arm(dataclasses.replace(self._two_link.arm, g=0.0))
        if self.urdf is None:
            if self._scaled_from is not None:  # a scaled copy: scale the nominal's
                nominal, ms, js = self._scaled_from
                return nominal.fixed_base_model().scaled(ms, js)
            if "mjcf" in self._options:
                return Robot.from_mjcf(self._options["mjcf"], "fixed", self.gravity)
            raise SpacearmError("fixed_base_model: this Robot was not built from a URDF")
        with warnings.catch_warnings():   # given once, when this robot was loaded
            warnings.simplefilter("ignore", URDFWarning)
            return Robot.from_urdf_string(
                self.urdf, "fixed", self.gravity, self.source,
                strict=self._options.get("strict", False),
                mimic=self._options.get("mimic", "independent"))

    # ---------------------------------------------------------------- dynamics
    def inverse_dynamics(self, q, v, a, out=None) -> np.ndarray:
        """tau = M(q) a + C(q, v) v + g(q) (RNEA); a free base's part is the
        wrench on it in its own frame.  ``out``: an optional (nv,) float64
        array to write into (C-contiguous inputs of the right size take the
        fast path, :mod:`spacearm.models.fastcall`)."""
        f = self._fast_rnea
        if f is not None:
            call, _, pack, shape = f
            o = np.empty(shape) if out is None else out
            try:
                if call(pack, q, v, a, o) == _OK:
                    return o
            except TypeError:
                pass
        res = np.zeros(self.tree.nv)
        sp.rnea(self.tree.topo, self.tree.body, self.gravity, self.full_q(q),
                self._full_v("v", v), self._full_v("a", a), self._W, res)
        return self._into(out, self._reduce(res))

    def mass_matrix(self, q, out=None) -> np.ndarray:
        """M(q) (nv, nv) by the composite-rigid-body algorithm (coupled mimic
        joints: G^T M G).  ``out``: an optional (nv, nv) float64 array."""
        f = self._fast_crba
        if f is not None:
            call, direct, pack, shape = f
            if out is None and type(q) is _NDARRAY and q.dtype is _F64 and q.ndim == 1:
                o = _empty(shape)   # (q plain: fastcall.direct's rule, past numba's dispatch)
                if direct(pack, q, o) == _OK:
                    return o
            else:
                o = np.empty(shape) if out is None else out
                try:
                    if call(pack, q, o) == _OK:
                        return o
                except TypeError:
                    pass
        H = np.zeros((self.tree.nv, self.tree.nv))
        sp.crba(self.tree.topo, self.tree.body, self.full_q(q), self._W, H)
        G = self.coupling
        return self._into(out, H if G is None else G.T @ H @ G)

    def bias_forces(self, q, v) -> np.ndarray:
        """C(q, v) v + g(q)."""
        return self.inverse_dynamics(q, v, np.zeros(self.nv))

    def coriolis_matrix(self, q, v) -> np.ndarray:
        """C(q, v) (nv, nv) in the Christoffel form (M' - 2C skew-symmetric):
        ``C(q, v) w`` is the symmetric bilinear form of the velocity product
        c(u) = C(q, u) u, recovered column by column by polarisation,
        ``C e_k = (c(v + e_k) - c(v - e_k)) / 4`` (2 nv RNEA passes without gravity)."""
        q = self.full_q(q)
        v = _vector("v", v, self.nv)
        nf = self.tree.nv
        zero = np.zeros(nf)
        C = np.zeros((self.nv, self.nv))
        plus, minus = np.zeros(nf), np.zeros(nf)
        g0 = np.zeros(3)
        for k in range(self.nv):
            e = np.zeros(self.nv)
            e[k] = 1.0
            sp.rnea(self.tree.topo, self.tree.body, g0, q, self._full_v("v", v + e), zero,
                    self._W, plus)
            sp.rnea(self.tree.topo, self.tree.body, g0, q, self._full_v("v", v - e), zero,
                    self._W, minus)
            C[:, k] = 0.25 * self._reduce(plus - minus)
        return C

    def gravity_forces(self, q) -> np.ndarray:
        """g(q)."""
        return self.inverse_dynamics(q, np.zeros(self.nv), np.zeros(self.nv))

    def forward_dynamics(self, q, v, tau, out=None) -> np.ndarray:
        """Accelerations (nv,) under generalized forces ``tau`` (nv,) by the
        articulated-body algorithm.  For a floating base, ``tau`` may also be
        the joint torques alone (n_joints,): the base is then unactuated.
        ``out``: an optional (nv,) float64 array to write into."""
        f = self._fast_aba
        if f is not None:
            call, _, pack, shape = f
            o = np.empty(shape) if out is None else out
            try:
                if call(pack, q, v, tau, o) == _OK:
                    return o
            except TypeError:
                pass
        tau = np.asarray(tau, dtype=float)
        if tau.shape == (self.n_joints,) and self.n_base:
            tau = np.concatenate([np.zeros(self.n_base), tau])
        if self.coupled:   # M_c a = tau - b_c, M_c = G^T M G, b_c = G^T b (G constant)
            tau = _vector("tau", tau, self.nv)
            return self._into(out, np.linalg.solve(self.mass_matrix(q),
                                                   tau - self.bias_forces(q, v)))
        res = np.zeros(self.nv)
        sp.aba(self.tree.topo, self.tree.body, self.gravity, self._q(q),
               _vector("v", v, self.nv), _vector("tau", tau, self.nv), self._W, res)
        return self._into(out, res)

    def _fast_args(self, name: str) -> _FastArgs | None:
        """The arrays of a checked compiled entry of :mod:`~spacearm.models.fastcall`,
        after compiling it (on this first use; None: no fast path, a robot
        with coupled mimic joints)."""
        if self.coupled or fastcall.tree_sizes_py(self.tree.topo) != (self.nq, self.nv):
            return None
        shape = {"crba": (self.nv, self.nv), "jacobian": (6, self.nv)}.get(name, (self.nv,))
        compiled = fastcall.entry(name, version())
        return _FastArgs(compiled, fastcall.direct(compiled), self._pack, shape)

    # one per entry, so that a first call compiles its own entry only
    @cached_property
    def _fast_aba(self) -> _FastArgs | None:
        return self._fast_args("aba")

    @cached_property
    def _fast_rnea(self) -> _FastArgs | None:
        return self._fast_args("rnea")

    @cached_property
    def _fast_crba(self) -> _FastArgs | None:
        return self._fast_args("crba")

    @cached_property
    def _fast_jacobian(self) -> _FastArgs | None:
        return self._fast_args("jacobian")

    @cached_property
    def _fast_kinematics(self) -> _FastArgs | None:
        return self._fast_args("kinematics")

    def _into(self, out, value: np.ndarray) -> np.ndarray:
        """``value``, or written into ``out`` (checked) and ``out``."""
        if out is None:
            return value
        if (not isinstance(out, np.ndarray) or out.dtype != np.float64
                or out.shape != value.shape or not out.flags.writeable):
            got = (f"{out.dtype} array of shape {out.shape}" if isinstance(out, np.ndarray)
                   else type(out).__name__)
            raise SpacearmError(f"out: expected a writeable float64 array of shape "
                                f"{value.shape}, got {got}")
        out[...] = value
        return out

    def energy(self, q, v) -> tuple[float, float]:
        """(kinetic, potential) energy [J]."""
        ke, pe = sp.energy(self.tree.topo, self.tree.body, self.gravity, self.full_q(q),
                           self._full_v("v", v), self._W)
        return float(ke), float(pe)

    def momentum(self, q, v) -> tuple[np.ndarray, np.ndarray]:
        """Linear [kg m/s] and angular [kg m^2/s] momentum, world frame, about
        the world origin."""
        out = np.zeros(6)
        sp.momentum(self.tree.topo, self.tree.body, self.full_q(q), self._full_v("v", v),
                    self._W, out)
        return out[:3], out[3:]

    def center_of_mass(self, q) -> np.ndarray:
        """Centre of mass of the moving bodies in the world [m] (a fixed base's
        root link does not move and is left out)."""
        topo, body, W = self.tree.topo, self.tree.body, self._W
        sp.forward_kinematics(topo, body, self.full_q(q), W)
        total = np.zeros(3)
        for i in range(topo.shape[0]):
            R = W[i, sp.W_OR:sp.W_OR + 9].reshape(3, 3)
            total += body[i, sp.B_MASS] * (W[i, sp.W_OP:sp.W_OP + 3]
                                           + R @ body[i, sp.B_COM:sp.B_COM + 3])
        mass = body[:, sp.B_MASS].sum()
        return total / mass if mass > 0 else total

    # -------------------------------------------------------------- kinematics
    def frame_pose(self, q, link) -> np.ndarray:
        """World pose (4x4) of a link's frame."""
        bi, pose = self._link(link)
        f = self._fast_kinematics
        try:
            fast = f is not None and f.call(f.pack, q) == _OK
        except TypeError:
            fast = False
        if not fast:
            sp.forward_kinematics(self.tree.topo, self.tree.body, self.full_q(q), self._W)
        T = np.eye(4)
        if bi >= 0:
            T[:3, :3] = self._W[bi, sp.W_OR:sp.W_OR + 9].reshape(3, 3)
            T[:3, 3] = self._W[bi, sp.W_OP:sp.W_OP + 3]
        return T @ pose

    def jacobian(self, q, link, point=None, out=None) -> np.ndarray:
        """(6, nv): the linear velocity of ``point`` (link frame, default its
        origin) and the link's angular velocity, both in world axes.
        ``out``: an optional (6, nv) float64 array to write into."""
        if point is None and type(link) is str:
            fast = self._fast_links.get(link)   # (q plain: fastcall.direct's rule)
            if (fast is not None and out is None and type(q) is _NDARRAY and q.dtype is _F64
                    and q.ndim == 1):
                direct, pack, k, shape = fast
                o = _empty(shape)
                if direct(pack, q, k, o) == _OK:
                    return o
            elif fast is not None:
                o = np.empty(fast.shape) if out is None else out
                try:
                    if self._fast_jacobian.call(fast.pack, q, fast.link, o) == _OK:
                        return o
                except TypeError:
                    pass
        bi, pose = self._link(link)
        p = np.zeros(3) if point is None else _vector("point", point, 3)
        pb = pose[:3, :3] @ p + pose[:3, 3]
        J = np.zeros((6, self.tree.nv))
        sp.point_jacobian(self.tree.topo, self.tree.body, self.full_q(q), self._W, bi, pb, J)
        G = self.coupling
        return self._into(out, J if G is None else J @ G)

    @cached_property
    def _fast_links(self) -> dict:
        """link name -> what the Jacobian's fast path passes for it (its row in the
        pack, fastcall.pack_tree); empty without a fast path."""
        f = self._fast_jacobian
        if f is None:
            return {}
        return {name: _FastLink(f.direct, f.pack, k, f.shape)
                for k, name in enumerate(self.tree.link_names)}

    # ---------------------------------------------------- floating-base (GIM, J*)
    def _floating(self, what: str) -> int:
        if not self.base_type.floating:
            raise SpacearmError(f"{what}: defined for a floating base only, "
                                f"this robot's base is {self.base}")
        return self.n_base

    def base_momentum(self, q, momentum) -> np.ndarray:
        """The base rows of M v (the momentum conjugate to the base velocity)
        from the world-frame (linear, angular about the world origin) momentum."""
        self._floating("momentum")
        m = _vector("momentum", momentum, 6)
        return self.base_type.base_momentum(self, self._q(q), m[:3], m[3:])

    def generalized_inertia(self, q) -> np.ndarray:
        """Umetani and Yoshida's H*(q) = Hmm - Hbm^T Hbb^-1 Hbm (n_joints square).

        H* is the joint-space inertia of the free-floating system at any
        momentum: the momentum enters the reduced dynamics through the bias
        (:meth:`generalized_dynamics`) and the end-effector velocity through a
        drift term (:meth:`generalized_jacobian`), not through H*."""
        nb = self._floating("generalized_inertia")
        H = self.mass_matrix(q)
        Hbb, Hbm = H[:nb, :nb], H[:nb, nb:]
        return H[nb:, nb:] - Hbm.T @ np.linalg.solve(Hbb, Hbm)

    def base_velocity(self, q, qd, momentum=None) -> np.ndarray:
        """The base velocity that joint rates ``qd`` imply at the given momentum
        (world frame; default zero)."""
        nb = self._floating("base_velocity")
        qd = _vector("qd", qd, self.n_joints)
        H = self.mass_matrix(q)
        hb = np.zeros(nb) if momentum is None else self.base_momentum(q, momentum)
        return np.linalg.solve(H[:nb, :nb], hb - H[:nb, nb:] @ qd)

    def generalized_dynamics(self, q, qd, momentum=None) -> tuple[np.ndarray, np.ndarray]:
        """(H*, c*) with H*(q) qdd + c*(q, qd) = tau along the motions of the
        given momentum (world frame; default zero), the base unactuated.
        Gravity, if any, is included in c*."""
        nb = self._floating("generalized_dynamics")
        q = self._q(q)
        qd = _vector("qd", qd, self.n_joints)
        v = np.concatenate([self.base_velocity(q, qd, momentum), qd])
        H = self.mass_matrix(q)
        b = self.bias_forces(q, v)
        Hbb, Hbm = H[:nb, :nb], H[:nb, nb:]
        X = np.linalg.solve(Hbb, Hbm)
        return H[nb:, nb:] - Hbm.T @ X, b[nb:] - X.T @ b[:nb]

    def generalized_jacobian(self, q, link, point=None, momentum=None):
        """Umetani and Yoshida's J* (6, n_joints): the point's velocity (and the
        link's angular velocity, world axes) per joint rate, the base recoil
        included: J* = Jm - Jb Hbb^-1 Hbm.

        With ``momentum`` (world frame, (linear, angular about the origin))
        returns ``(J*, drift)``: the velocity is then ``J* qd + drift`` with
        ``drift = Jb Hbb^-1 h_b``."""
        nb = self._floating("generalized_jacobian")
        q = self._q(q)
        J = self.jacobian(q, link, point)
        H = self.mass_matrix(q)
        Jb, Jm = J[:, :nb], J[:, nb:]
        Js = Jm - Jb @ np.linalg.solve(H[:nb, :nb], H[:nb, nb:])
        if momentum is None:
            return Js
        return Js, Jb @ np.linalg.solve(H[:nb, :nb], self.base_momentum(q, momentum))

    def zero_momentum_velocity(self, q, qd) -> np.ndarray:
        """The full velocity (nv,) with joint rates ``qd`` and zero momentum."""
        return np.concatenate([self.base_velocity(q, qd), _vector("qd", qd, self.n_joints)])

    # ----------------------------------------------- the controller's model
    def model_torque(self, q, qd, a, vr=None) -> np.ndarray:
        """M(q) a + C(q, qd) vr + G(q) in joint space (``vr`` defaults to
        ``qd``): the model term of CTC, SMC and NSMCTC, from the joints alone.

        Fixed base: the robot's own M, C (Christoffel) and G.  Planar or free
        base: Umetani and Yoshida's H* and its Christoffel C* at zero momentum
        (no gravity), which do not depend on the base pose."""
        n = self.n_joints
        qj = _vector("q", q, n)
        qd = _vector("qd", qd, n)
        a = _vector("a", a, n)
        vr = qd if vr is None else _vector("vr", vr, n)
        qfull = self.neutral()
        qfull[self.nq - n:] = qj
        m = self.tree.mimic
        if m is not None:   # G_j^T tau(G_j q + b, G_j qd, G_j a, G_j vr): G_j constant
            qfull = self.full_q(qfull)
            qd, a, vr = (np.ascontiguousarray(m.G @ x) for x in (qd, a, vr))
        nf = self.tree.nv - self.n_base
        out = np.zeros(nf)
        scratch = np.zeros(sp.model_scratch_size(self.tree.nv))
        sp.model_torque(self.tree.topo, self.tree.body, self.gravity, self.n_base, (qfull, qd),
                        (a, vr), (self._W, scratch), out)
        return out if m is None else m.G.T @ out

    # -------------------------------------------------------------- integration
    def step(self, q, v, tau, dt: float, n: int = 1) -> tuple[np.ndarray, np.ndarray]:
        """``n`` RK4 steps of ``dt`` under constant generalized forces ``tau``
        (the compiled integrator of :func:`spacearm.models.spatial.rk4_step`)."""
        q = self._q(q).copy()
        v = _vector("v", v, self.nv).copy()
        tau = np.asarray(tau, dtype=float)
        if tau.shape == (self.n_joints,) and self.n_base:
            tau = np.concatenate([np.zeros(self.n_base), tau])
        tau = _vector("tau", tau, self.nv)
        if self.coupled:
            from spacearm.models.backends import coupled

            return coupled.step_robot(self, q, v, tau, float(dt), int(n))
        scratch = np.zeros(sp.rk4_scratch_size(self.nq, self.nv))
        for _ in range(int(n)):
            sp.rk4_step(self.tree.topo, self.tree.body, self.gravity, (q, v), (tau, tau, tau),
                        float(dt), (self._W, scratch))
        return q, v


def check_plant(plant, name: str = "plant") -> Robot:
    """``plant`` if it is a Robot, else a SpacearmError naming ``name``."""
    if not isinstance(plant, Robot):
        raise SpacearmError(
            f"{name}: expected a Robot (Robot.from_urdf, FixedBaseArm, FreeFloatingArm), "
            f"got {type(plant).__name__}")
    return plant
