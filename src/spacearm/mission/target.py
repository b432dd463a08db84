"""The 3-D target: a rigid body tumbling torque-free, with grasp fixtures.

A :class:`Target` is a rigid body described in its own **body frame**: its
mass, centre of mass ``com`` and inertia tensor about the centre of mass
(any symmetric positive-definite 3x3 obeying the triangle inequality, not
necessarily diagonal: the body frame need not be principal), one or more
:class:`Fixture`\\ s (a frame and a shape in the body frame), and its state
at ``t = 0``: the centre of mass ``position`` and ``velocity`` in the world
(inertial) frame, the ``attitude`` (unit quaternion body -> world, (x, y, z,
w)) and the body-frame angular velocity ``rate``.

Nothing acts on it before the capture, so

* the centre of mass drifts in a straight line, ``c(t) = c0 + v t`` (exact);
* the rotation obeys Euler's equations and the attitude kinematics

      I w' = (I w) x w,        R' = R [w]x           (body frame)

  integrated on SO(3) by RKMK4 (the Munthe-Kaas Runge-Kutta method of order
  4: classical RK4 on the rotation vector of ``R = R_n exp(theta)``, through
  the inverse of the right Jacobian ``dexp^-1``, with the exponential map
  back to the unit quaternion).  Compiled with numba (:func:`advance`).

Checked in ``tests/test_target.py`` against the Euler-Poinsot solution in
Jacobi elliptic functions (``scipy.special.ellipj``): the body rate within
1e-9 relative over 1000 s, the kinetic energy and the world-frame angular
momentum to 1e-12 relative, and the flip period of the intermediate-axis
case (``2 K(k) / lambda``).

A **fixture** is where the gripper grasps: its frame (origin, rotation in
the body frame) and its shape, a ``"bar"`` (a handle: a capsule of
``length`` and ``radius`` about its axis) or a ``"cylinder"`` (flat-ended,
e.g. a launch-adapter ring or a nozzle).  The shape's axis is the fixture
frame's z axis; its x axis points out of the target, the side the gripper
comes from (the approach direction is -x).

The target comes from a ``[target]`` TOML table (:func:`target_from_table`,
:data:`TARGET_FIELDS`) or from a URDF link (:meth:`Target.from_urdf`); see
``docs/mission.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import numpy as np
from scipy.spatial.transform import Rotation

from spacearm._jit import jit
from spacearm.fields import Field
from spacearm.layout import QW, QX, XX, XY, XZ, YX, YY, YZ, ZX, ZY, ZZ, X, Y, Z
from spacearm.models.spatial import _dexp_inv, _quat_exp_mul
from spacearm.validation import SpacearmError

SHAPES = ("bar", "cylinder")
MAX_MASS = 1e6        # [kg]
MAX_LENGTH = 1e3      # [m]
MAX_INERTIA = 1e9     # [kg m^2]
# the default largest RKMK4 step: 2e-3 rad of rotation per step keeps the
# rate within 1e-9 relative over 1000 s of a tumble (tests/test_target.py)
MAX_ANGLE_STEP = 2e-3  # [rad]


class TargetError(SpacearmError):
    """A target that cannot be built (its message names the key)."""


# ------------------------------------------------------------------ helpers

def _vec(name: str, value, n: int = 3) -> np.ndarray:
    try:
        a = np.array(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise TargetError(f"{name}: expected {n} numbers, got {value!r}") from None
    if a.size != n or not np.all(np.isfinite(a)):
        raise TargetError(f"{name}: expected {n} finite numbers, got {value!r}")
    return a


def check_inertia(name: str, value) -> np.ndarray:
    """A rotational inertia about the centre of mass: symmetric, positive
    definite, its principal moments obeying the triangle inequality."""
    try:
        inertia = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise TargetError(f"{name}: expected a 3x3 matrix, got {value!r}") from None
    if inertia.shape != (3, 3) or not np.all(np.isfinite(inertia)):
        raise TargetError(f"{name}: expected a finite 3x3 matrix, got {value!r}")
    scale = float(np.max(np.abs(inertia)))
    if scale > MAX_INERTIA:
        raise TargetError(f"{name}: expected moments <= {MAX_INERTIA:g} kg m^2")
    if not np.allclose(inertia, inertia.T, rtol=0.0, atol=1e-12 * max(scale, 1e-300)):
        raise TargetError(f"{name}: the inertia tensor must be symmetric")
    ev = np.linalg.eigvalsh(inertia)
    if ev[0] <= 0.0 or ev[2] > ev[0] + ev[1] * (1.0 + 1e-12):
        raise TargetError(f"{name}: not physical (principal moments "
                          f"{[float(f'{e:.6g}') for e in ev]} kg m^2 must be > 0 and obey "
                          "the triangle inequality I3 <= I1 + I2)")
    return 0.5 * (inertia + inertia.T)


def unit_quaternion(name: str, value) -> np.ndarray:
    q = _vec(name, value, 4)
    n = float(np.linalg.norm(q))
    if abs(n - 1.0) > 1e-6:
        raise TargetError(f"{name}: expected a unit quaternion (x, y, z, w), its norm is {n:.6g}")
    return q / n


def skew(v) -> np.ndarray:
    """[v]x, the cross-product matrix: skew(a) @ b == cross(a, b)."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


# ----------------------------------------------------------------- fixtures

@dataclass(frozen=True, eq=False)
class Fixture:
    """A grasp fixture in the target's body frame.

    Parameters
    ----------
    name : str
    position : (3,)
        Origin of the fixture frame in the body frame [m] (the centre of the
        shape).
    rotation : (3, 3)
        The fixture frame's axes in the body frame (columns): z the shape's
        axis, x the outward normal the gripper approaches along (it moves in
        the direction -x).
    shape : {"bar", "cylinder"}
    length, radius : float
        [m] along and about the z axis.
    """

    name: str
    position: np.ndarray
    rotation: np.ndarray = field(default_factory=lambda: np.eye(3))
    shape: str = "bar"
    length: float = 0.3
    radius: float = 0.02

    def __post_init__(self) -> None:
        where = f"fixture {self.name!r}"
        object.__setattr__(self, "position", _vec(f"{where}: position", self.position))
        R = np.array(self.rotation, dtype=float)
        if R.shape != (3, 3) or not np.allclose(R.T @ R, np.eye(3), atol=1e-9) \
                or np.linalg.det(R) < 0:
            raise TargetError(f"{where}: rotation: expected a 3x3 rotation matrix")
        object.__setattr__(self, "rotation", R)
        if self.shape not in SHAPES:
            raise TargetError(f"{where}: shape: expected one of {', '.join(SHAPES)}, "
                              f"got {self.shape!r}")
        for key in ("length", "radius"):
            v = getattr(self, key)
            if not isinstance(v, (int, float)) or not math.isfinite(v) or not 0 < v <= MAX_LENGTH:
                raise TargetError(f"{where}: {key}: expected a number in (0, {MAX_LENGTH:g}] m, "
                                  f"got {v!r}")
            object.__setattr__(self, key, float(v))

    @property
    def axis(self) -> np.ndarray:
        """The shape's axis (the frame's z) in the body frame."""
        return self.rotation[:, 2].copy()

    @property
    def approach(self) -> np.ndarray:
        """The direction the gripper moves in to grasp (the frame's -x), body frame."""
        return -self.rotation[:, 0]


# --------------------------------------------------------------- the motion

@jit(nrt=False)
def _euler_rate(I, Iinv, wx, wy, wz):
    """w' = I^-1 ((I w) x w): Euler's equations, torque-free, body frame
    (``I``, ``Iinv``: the inertia and its inverse, row major (9,))."""
    hx = I[XX] * wx + I[XY] * wy + I[XZ] * wz
    hy = I[YX] * wx + I[YY] * wy + I[YZ] * wz
    hz = I[ZX] * wx + I[ZY] * wy + I[ZZ] * wz
    cx = hy * wz - hz * wy
    cy = hz * wx - hx * wz
    cz = hx * wy - hy * wx
    return (Iinv[XX] * cx + Iinv[XY] * cy + Iinv[XZ] * cz,
            Iinv[YX] * cx + Iinv[YY] * cy + Iinv[YZ] * cz,
            Iinv[ZX] * cx + Iinv[ZY] * cy + Iinv[ZZ] * cz)


@jit(nrt=False)
def advance(I, Iinv, quat, rate, h, n):
    """``n`` RKMK4 steps of ``h`` [s] of the torque-free rigid body, in place.

    ``I``, ``Iinv`` (9,): the inertia about the centre of mass and its
    inverse, body axes, row major.  ``quat`` (4,): the attitude body -> world
    (x, y, z, w); ``rate`` (3,): the body-frame angular velocity [rad/s].
    Classical RK4 on Euler's equations; the attitude
    ``R_{n+1} = R_n exp(theta)`` with theta from RK4 on
    ``theta' = dexp^-1(theta) w`` over the same stages (RKMK, order 4).
    """
    wx, wy, wz = rate[X], rate[Y], rate[Z]
    hh = 0.5 * h
    for _ in range(n):
        a1x, a1y, a1z = _euler_rate(I, Iinv, wx, wy, wz)
        w2x, w2y, w2z = wx + hh * a1x, wy + hh * a1y, wz + hh * a1z
        a2x, a2y, a2z = _euler_rate(I, Iinv, w2x, w2y, w2z)
        w3x, w3y, w3z = wx + hh * a2x, wy + hh * a2y, wz + hh * a2z
        a3x, a3y, a3z = _euler_rate(I, Iinv, w3x, w3y, w3z)
        w4x, w4y, w4z = wx + h * a3x, wy + h * a3y, wz + h * a3z
        a4x, a4y, a4z = _euler_rate(I, Iinv, w4x, w4y, w4z)
        # the rotation vector's stages (k1 = w at theta = 0)
        k2x, k2y, k2z = _dexp_inv(hh * wx, hh * wy, hh * wz, w2x, w2y, w2z)
        k3x, k3y, k3z = _dexp_inv(hh * k2x, hh * k2y, hh * k2z, w3x, w3y, w3z)
        k4x, k4y, k4z = _dexp_inv(h * k3x, h * k3y, h * k3z, w4x, w4y, w4z)
        s = h / 6.0
        tx = s * (wx + 2.0 * k2x + 2.0 * k3x + k4x)
        ty = s * (wy + 2.0 * k2y + 2.0 * k3y + k4y)
        tz = s * (wz + 2.0 * k2z + 2.0 * k3z + k4z)
        _quat_exp_mul(quat, QX, tx, ty, tz, quat, QX)
        wx += s * (a1x + 2.0 * a2x + 2.0 * a3x + a4x)
        wy += s * (a1y + 2.0 * a2y + 2.0 * a3y + a4y)
        wz += s * (a1z + 2.0 * a2z + 2.0 * a3z + a4z)
    rate[X] = wx
    rate[Y] = wy
    rate[Z] = wz


@jit(nrt=False)
def _trajectory(I, Iinv, quat, rate, h, stride, Q, W):
    """Rows of (quat, rate) every ``stride`` steps, row 0 the initial state."""
    for r in range(Q.shape[0]):
        if r > 0:
            advance(I, Iinv, quat, rate, h, stride)
        for j in range(4):
            Q[r, j] = quat[j]
        for j in range(3):
            W[r, j] = rate[j]
    return quat[QW]


class Tumble(NamedTuple):
    """Sampled motion of a target: times (n,) [s], attitude (n, 4) body -> world
    (x, y, z, w), body rate (n, 3) [rad/s], centre of mass (n, 3) [m], its
    velocity (3,) [m/s]."""

    t: np.ndarray
    quat: np.ndarray
    rate: np.ndarray
    com: np.ndarray
    velocity: np.ndarray

    def rotation(self) -> Rotation:
        return Rotation.from_quat(self.quat)


@dataclass(frozen=True, eq=False)
class Target:
    """A rigid body tumbling torque-free (see the module's docstring).

    Parameters
    ----------
    mass : float
        [kg]
    inertia : (3, 3)
        About the centre of mass, in body axes [kg m^2].
    com : (3,)
        Centre of mass in the body frame [m].
    position, velocity : (3,)
        Centre of mass at t = 0 and its drift, world frame [m], [m/s].
    attitude : (4,)
        Unit quaternion body -> world at t = 0, (x, y, z, w).
    rate : (3,)
        Body-frame angular velocity at t = 0 [rad/s].
    fixtures : tuple of Fixture
    name : str
    """

    mass: float
    inertia: np.ndarray
    com: np.ndarray = field(default_factory=lambda: np.zeros(3))
    position: np.ndarray = field(default_factory=lambda: np.zeros(3))
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))
    attitude: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 0.0, 1.0]))
    rate: np.ndarray = field(default_factory=lambda: np.zeros(3))
    fixtures: tuple[Fixture, ...] = ()
    name: str = "target"

    def __post_init__(self) -> None:
        m = self.mass
        if isinstance(m, bool) or not isinstance(m, (int, float)) or not math.isfinite(m) \
                or not 0 < m <= MAX_MASS:
            raise TargetError(f"mass: expected a number in (0, {MAX_MASS:g}] kg, got {m!r}")
        object.__setattr__(self, "mass", float(m))
        object.__setattr__(self, "inertia", check_inertia("inertia", self.inertia))
        for key in ("com", "position", "velocity", "rate"):
            object.__setattr__(self, key, _vec(key, getattr(self, key)))
        object.__setattr__(self, "attitude", unit_quaternion("attitude", self.attitude))
        fixtures = tuple(self.fixtures)
        if not all(isinstance(f, Fixture) for f in fixtures):
            raise TargetError("fixtures: expected Fixture objects")
        names = [f.name for f in fixtures]
        if len(set(names)) != len(names):
            raise TargetError(f"fixtures: names must be unique, got {names}")
        object.__setattr__(self, "fixtures", fixtures)

    # ------------------------------------------------------------ properties
    def principal(self) -> tuple[np.ndarray, np.ndarray]:
        """Principal moments (ascending) [kg m^2] and axes (columns, body frame,
        a right-handed rotation)."""
        ev, V = np.linalg.eigh(self.inertia)
        if np.linalg.det(V) < 0:
            V[:, 2] = -V[:, 2]
        return ev, V

    @property
    def inertia_inv(self) -> np.ndarray:
        return np.linalg.inv(self.inertia)

    def compiled_inertia(self) -> tuple[np.ndarray, np.ndarray]:
        """(I, I^-1) row major (9,) each, as :func:`advance` takes them."""
        return self.inertia.reshape(9).copy(), self.inertia_inv.reshape(9).copy()

    def fixture(self, name: str | None = None) -> Fixture:
        """The named fixture (default: the first)."""
        if not self.fixtures:
            raise TargetError(f"target {self.name!r} has no fixture")
        if name is None:
            return self.fixtures[0]
        for f in self.fixtures:
            if f.name == name:
                return f
        raise TargetError(f"no fixture {name!r}; the target has "
                          f"{', '.join(f.name for f in self.fixtures)}")

    def kinetic_energy(self, rate) -> np.ndarray:
        """Rotational kinetic energy 1/2 w.I w [J] of body rates (..., 3)."""
        w = np.asarray(rate, float)
        return 0.5 * np.einsum("...i,ij,...j->...", w, self.inertia, w)

    def angular_momentum(self, quat, rate) -> np.ndarray:
        """World-frame angular momentum about the centre of mass, R I w (..., 3)."""
        h = np.asarray(rate, float) @ self.inertia.T
        return Rotation.from_quat(quat).apply(h)

    # ---------------------------------------------------------------- motion
    def steps(self, duration: float, max_angle_step: float = MAX_ANGLE_STEP) -> tuple[float, int]:
        """(h, n): the RKMK4 step and count that cover ``duration`` [s] with at
        most ``max_angle_step`` [rad] of rotation per step (the rate's norm
        varies along a tumble; its bound is the energy's: |w|^2 <= 2E/I_min)."""
        ev = np.linalg.eigvalsh(self.inertia)
        w_max = math.sqrt(2.0 * float(self.kinetic_energy(self.rate)) / ev[0])
        if duration <= 0.0:
            return 0.0, 0
        n = max(1, math.ceil(duration * w_max / max_angle_step))
        return duration / n, n

    def propagate(self, times, max_angle_step: float = MAX_ANGLE_STEP) -> Tumble:
        """The motion sampled at ``times`` [s], an evenly spaced grid from 0
        (``np.arange(n) * dt``); the step is a whole fraction of the grid's."""
        t = np.asarray(times, dtype=float)
        if t.ndim != 1 or t.size < 1 or t[0] != 0.0:
            raise TargetError("times: expected an evenly spaced grid starting at 0")
        if t.size > 1:
            dt = t[1] - t[0]
            if dt <= 0 or not np.allclose(np.diff(t), dt, rtol=1e-9, atol=0.0):
                raise TargetError("times: expected an evenly spaced, increasing grid")
            h, stride = self.steps(dt, max_angle_step)
            stride = max(stride, 1)
            h = dt / stride
        else:
            h, stride = 0.0, 1
        Q = np.empty((t.size, 4))
        W = np.empty((t.size, 3))
        _trajectory(*self.compiled_inertia(), self.attitude.copy(), self.rate.copy(),
                    h, stride, Q, W)
        com = self.position + t[:, None] * self.velocity
        return Tumble(t, Q, W, com, self.velocity.copy())

    def state_at(self, t: float, max_angle_step: float = MAX_ANGLE_STEP
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(com (3,), quat (4,), rate (3,)) at time t >= 0."""
        if not t >= 0.0:
            raise TargetError(f"t: expected a time >= 0, got {t!r}")
        q, w = self.attitude.copy(), self.rate.copy()
        h, n = self.steps(t, max_angle_step)
        advance(*self.compiled_inertia(), q, w, h, n)
        return self.position + t * self.velocity, q, w

    def fixture_motion(self, com, quat, rate, fixture: str | Fixture | None = None):
        """World position, velocity (…, 3) and frame (…, 3, 3) of a fixture's
        origin, for states (com, quat, rate) (arrays of states or one)."""
        f = fixture if isinstance(fixture, Fixture) else self.fixture(fixture)
        rot = Rotation.from_quat(quat)
        arm = f.position - self.com                       # body frame, from the com
        w_arm = np.cross(np.asarray(rate, float), arm)
        pos = np.asarray(com, float) + rot.apply(arm)
        vel = self.velocity + rot.apply(w_arm)
        frame = rot.as_matrix() @ f.rotation
        return pos, vel, frame

    # ------------------------------------------------------------------ URDF
    @classmethod
    def from_urdf(cls, path, link: str | None = None, **state) -> Target:
        """The mass properties of a URDF link (with the links fixed to it
        merged in), and fixtures from its fixed children whose name starts
        with ``fixture``: a ``<cylinder>`` collision is a cylinder, a ``<box>``
        a bar (its length the box's z size, its radius half the larger of x
        and y).  ``state``: position, velocity, attitude, rate, extra
        fixtures (see :class:`Target`)."""
        path = Path(path)
        try:
            text = path.read_text()
        except OSError as exc:
            raise TargetError(f"{path}: cannot read ({exc.strerror or exc})") from None
        return _from_urdf_text(text, str(path), link, **state)


def _from_urdf_text(text: str, source: str, link: str | None, **state) -> Target:
    from spacearm.models import urdf as U

    robot = U.parse(text, source, collisions=True)
    links = {ln.name: ln for ln in robot.links}
    if link is None:
        roots = [n for n in links if n not in {j.child for j in robot.joints}]
        link = roots[0] if roots else robot.links[0].name
    if link not in links:
        raise TargetError(f"{source}: link: no link {link!r}; the URDF has "
                          f"{', '.join(links)}")
    children: dict[str, list] = {}
    for j in robot.joints:
        children.setdefault(j.parent, []).append(j)
    bodies = {0: U._link_inertia(source, links[link])}
    fixtures: list[Fixture] = []

    def merge(name: str, pose: np.ndarray) -> None:
        for j in children.get(name, []):
            if j.type != "fixed":
                continue
            T = pose @ U._pose(j.origin)
            child = links[j.child]
            m, c, Ic = U._link_inertia(source, child)
            U._combine(bodies, 0, m, c, Ic, T)
            if j.child.startswith("fixture"):
                fixtures.append(_urdf_fixture(source, child, T))
            merge(j.child, T)

    merge(link, np.eye(4))
    m, c, Ic = bodies[0]
    if m <= 0:
        raise TargetError(f"{source}: link {link!r}: expected a mass > 0 (an <inertial>)")
    try:
        check_inertia("inertia", Ic)
    except TargetError as exc:
        raise TargetError(f"{source}: link {link!r}: {exc}") from None
    extra = tuple(state.pop("fixtures", ()))
    return Target(mass=m, inertia=Ic, com=c, fixtures=tuple(fixtures) + extra,
                  name=link, **state)


def _urdf_fixture(source: str, link, T: np.ndarray) -> Fixture:
    geoms = [c for c in (link.collisions or []) if c.geometry is not None]
    if not geoms:
        raise TargetError(f"{source}: fixture link {link.name!r}: expected a <collision> "
                          "<cylinder> or <box>")
    col = geoms[0]
    from spacearm.models import urdf as U

    Tc = T @ U._pose(col.origin)
    g = col.geometry
    kind = type(g).__name__.lower()
    if kind == "cylinder":
        shape, length, radius = "cylinder", float(g.length), float(g.radius)
    elif kind == "box":
        sx, sy, sz = (float(v) for v in g.size)
        shape, length, radius = "bar", sz, 0.5 * max(sx, sy)
    else:
        raise TargetError(f"{source}: fixture link {link.name!r}: expected a <cylinder> or "
                          f"<box> collision, got <{kind}>")
    try:
        return Fixture(link.name, Tc[:3, 3], Tc[:3, :3], shape, length, radius)
    except TargetError as exc:
        raise TargetError(f"{source}: {exc}") from None


# --------------------------------------------------------------------- TOML

_POS = {"lo": 0.0, "lo_open": True}
_BOUND = {"lo": -MAX_LENGTH, "hi": MAX_LENGTH}

TARGET_FIELDS: dict[str, Field] = {
    "name": Field("str", "target"),
    "mass": Field("float", **_POS, hi=MAX_MASS, doc="[kg]"),
    "com": Field("floats", (0.0, 0.0, 0.0), size=3, **_BOUND,
                 doc="centre of mass in the body frame [m]"),
    "inertia": Field("floats", size=3, lo=0.0, hi=MAX_INERTIA,
                     doc="(Ixx, Iyy, Izz) about the centre of mass, in the axes of "
                         "inertia_rpy_deg [kg m^2]"),
    "products": Field("floats", (0.0, 0.0, 0.0), size=3, lo=-MAX_INERTIA, hi=MAX_INERTIA,
                      doc="(Ixy, Ixz, Iyz) [kg m^2]"),
    "inertia_rpy_deg": Field("floats", (0.0, 0.0, 0.0), size=3, lo=-360.0, hi=360.0,
                             doc="the axes of inertia and products in the body frame "
                                 "(URDF roll-pitch-yaw) [deg]"),
    "position": Field("floats", (0.0, 0.0, 0.0), size=3, **_BOUND,
                      doc="centre of mass at t = 0, world frame [m]"),
    "velocity": Field("floats", (0.0, 0.0, 0.0), size=3, lo=-1e3, hi=1e3,
                      doc="drift of the centre of mass [m/s]"),
    "attitude_rpy_deg": Field("floats", size=3, lo=-360.0, hi=360.0,
                              doc="attitude body -> world at t = 0 (URDF roll-pitch-yaw) [deg]"),
    "attitude_quat": Field("floats", size=4, lo=-1.0, hi=1.0,
                           doc="the same as a unit quaternion (x, y, z, w)"),
    "rate_deg_s": Field("floats", (0.0, 0.0, 0.0), size=3, lo=-3600.0, hi=3600.0,
                        doc="angular velocity at t = 0 [deg/s]"),
    "rate_frame": Field("str", "body", choices=("body", "world"),
                        doc="the frame rate_deg_s is given in"),
    "urdf": Field("str", doc="mass properties (and fixtures) from a URDF link, relative to "
                             "this file"),
    "link": Field("str", doc="the URDF link (default: its root)"),
}

FIXTURE_FIELDS: dict[str, Field] = {
    "name": Field("str"),
    "position": Field("floats", size=3, **_BOUND, doc="origin in the body frame [m]"),
    "rpy_deg": Field("floats", (0.0, 0.0, 0.0), size=3, lo=-360.0, hi=360.0,
                     doc="the frame in the body frame: z the shape's axis, x the outward "
                         "normal [deg]"),
    "shape": Field("str", "bar", choices=SHAPES),
    "length": Field("float", 0.3, **_POS, hi=MAX_LENGTH, doc="[m]"),
    "radius": Field("float", 0.02, **_POS, hi=MAX_LENGTH, doc="[m]"),
}


def _rpy(deg) -> np.ndarray:
    from spacearm.models.urdf import rpy_matrix

    return rpy_matrix(*np.radians(deg))


def target_from_table(table: dict, source: str = "<target>", base_dir: Path | None = None
                      ) -> Target:
    """A :class:`Target` from a ``[target]`` table (parsed TOML): every error
    is one line naming ``source`` and the key."""
    from spacearm.scenarios.schema import ScenarioError, validate

    if not isinstance(table, dict):
        raise ScenarioError(f"{source}: [target] must be a table")
    body = dict(table)
    raw_fixtures = body.pop("fixture", [])
    if isinstance(raw_fixtures, dict):
        raw_fixtures = [raw_fixtures]
    if not isinstance(raw_fixtures, list) or not all(isinstance(f, dict) for f in raw_fixtures):
        raise ScenarioError(f"{source}: [target] fixture: expected [[target.fixture]] tables")
    t = validate({"target": body}, {"target": TARGET_FIELDS}, source)["target"]
    where = f"{source}: [target]"

    fixtures = []
    for i, raw in enumerate(raw_fixtures):
        sec = f"target.fixture[{i}]"
        fx = validate({sec: raw}, {sec: FIXTURE_FIELDS}, source)[sec]
        if "position" not in fx:
            raise ScenarioError(f"{source}: [{sec}] position: required")
        try:
            fixtures.append(Fixture(fx.get("name", f"fixture{i}"), fx["position"],
                                    _rpy(fx["rpy_deg"]), fx["shape"], fx["length"],
                                    fx["radius"]))
        except TargetError as exc:
            raise ScenarioError(f"{source}: [{sec}] {exc}") from None

    if "attitude_rpy_deg" in t and "attitude_quat" in t:
        raise ScenarioError(f"{where} attitude_quat: give attitude_rpy_deg or attitude_quat, "
                            "not both")
    try:
        if "attitude_quat" in t:
            quat = unit_quaternion("attitude_quat", t["attitude_quat"])
        else:
            quat = Rotation.from_matrix(_rpy(t.get("attitude_rpy_deg", (0.0, 0.0, 0.0)))
                                        ).as_quat()
    except TargetError as exc:
        raise ScenarioError(f"{where} {exc}") from None
    rate = np.radians(t["rate_deg_s"])
    if t["rate_frame"] == "world":
        rate = Rotation.from_quat(quat).inv().apply(rate)
    state = dict(position=t["position"], velocity=t["velocity"], attitude=quat, rate=rate)

    if "urdf" in t:
        for key in ("mass", "inertia", "com"):
            if key in body:
                raise ScenarioError(f"{where} {key}: the mass properties come from the "
                                    f"URDF ({t['urdf']}); remove {key}")
        path = Path(t["urdf"])
        if base_dir is not None and not path.is_absolute():
            path = base_dir / path
        try:
            return Target.from_urdf(path, t.get("link"), fixtures=tuple(fixtures), **state)
        except SpacearmError as exc:
            raise ScenarioError(f"{where} urdf: {exc}") from None
    if "link" in t:
        raise ScenarioError(f"{where} link: needs urdf")
    for key in ("mass", "inertia"):
        if key not in t:
            raise ScenarioError(f"{where} {key}: required (or give urdf)")
    R = _rpy(t["inertia_rpy_deg"])
    ixx, iyy, izz = t["inertia"]
    ixy, ixz, iyz = t["products"]
    inertia = R @ np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]]) @ R.T
    try:
        check_inertia("inertia", inertia)
        return Target(mass=t["mass"], inertia=inertia, com=t["com"], fixtures=tuple(fixtures),
                      name=t["name"], **state)
    except TargetError as exc:
        raise ScenarioError(f"{where} {exc}") from None


def load_target(path) -> Target:
    """The ``[target]`` table of a TOML file."""
    from spacearm.scenarios.schema import ScenarioError, read_toml

    path = Path(path)
    doc = read_toml(path)
    if "target" not in doc:
        raise ScenarioError(f"{path}: expected a [target] table")
    return target_from_table(doc["target"], str(path), path.parent)
