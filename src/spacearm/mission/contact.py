"""Compliant contact between a gripper's contact spheres and a fixture's shape.

The law, in physical units (:class:`ContactLaw`, the ``[contact]`` table)
------------------------------------------------------------------------
A contact sphere of radius ``r_s`` at ``s`` and a fixture's solid shape with
signed distance ``sd(s)`` (outward normal ``n``) overlap by the penetration
``delta = r_s - sd(s)``.  While ``delta > 0``:

* **normal force** on the sphere, along ``n``; ``delta_dot = -n . v_rel``
  (``v_rel`` the sphere's velocity relative to the fixture at the contact
  point), either

  - Hunt-Crossley (default): ``f_n = k delta^p (1 + d delta_dot)``, ``k``
    [N/m^p], ``p`` the exponent (1.5: Hertz, a sphere on a curved surface),
    ``d`` [s/m] (small impacts: ``e ~ 1 - 2/3 d v_in``, Hunt & Crossley 1975;
    Marhefka & Orin 1999).  The force vanishes with the penetration, so it is
    continuous at touch-down and at lift-off;
  - linear (Kelvin-Voigt): ``f_n = k delta + c delta_dot``, ``k`` [N/m],
    ``c`` [N s/m]: the textbook spring-damper, whose restitution is
    ``e = exp(-zeta pi / sqrt(1 - zeta^2))`` with ``zeta = c / (2 sqrt(k m))``
    when the damper may pull at the end of the contact (``tensile = True``;
    it then ends when ``delta`` returns to 0);

  clipped at 0 (a contact pushes; it ends when the force does) unless
  ``tensile``;
* **friction**, regularised Coulomb: ``f_t = -mu f_n v_t / sqrt(|v_t|^2 +
  v_s^2)``, ``v_t`` the tangential relative velocity, ``v_s`` [m/s] the slip
  velocity of the regularisation (``|f_t| < mu f_n``, and -> ``mu f_n`` once
  ``|v_t| >> v_s``; no stick state).

Both act at the point ``p = s - (r_s - delta / 2) n`` (mid-penetration), on
the sphere's body and, opposite, on the fixture's: the forces are internal,
so the momentum of the pair is conserved (checked to 1e-10 relative in
``tests/test_contact.py``).

Shapes (:func:`shape_distance`, the fixture's frame: z its axis)
---------------------------------------------------------------
``"bar"``: a capsule (the segment |z| <= L/2 swept by the radius);
``"cylinder"``: a flat-ended solid cylinder of radius r and length L.

Two free bodies (:func:`collide`)
--------------------------------
Each body's state is its centre of mass, linear momentum, angular momentum
about its centre of mass (world frame) and attitude; the momenta follow the
forces exactly (their rates are the forces and torques), the attitude
``R' = [w]x R`` by RKMK4 on the left (``R_{n+1} = exp(theta) R_n``), all on
the same RK4 stages.  The compiled step (:func:`pair_step`) is the check of
the law; the capture will apply the same :func:`contact_forces` to the arm's
gripper link and the target in its own loop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from scipy.spatial.transform import Rotation

from spacearm._jit import jit
from spacearm.fields import Field
from spacearm.layout import QW, QX, QY, QZ, XX, XY, XZ, YX, YY, YZ, ZX, ZY, ZZ, Layout, X, Y, Z
from spacearm.mission.target import Fixture, _vec, check_inertia
from spacearm.models.spatial import _dexp_inv
from spacearm.validation import SpacearmError

LAWS = ("hunt-crossley", "linear")
LAW_HUNT_CROSSLEY, LAW_LINEAR = 0, 1
SHAPE_BAR, SHAPE_CYLINDER = 0, 1
SHAPE_CODES = {"bar": SHAPE_BAR, "cylinder": SHAPE_CYLINDER}

# the law's parameters, packed for compiled code
LAW = Layout("contact law", head=(("law", 1), ("stiffness", 1), ("exponent", 1),
                                  ("damping", 1), ("friction", 1), ("slip", 1),
                                  ("tensile", 1)))
LAW_SIZE, C_LAW, C_K, C_P, C_D, C_MU, C_VS, C_TENSILE = LAW.constants()
# a fixture's shape in its body's centre-of-mass frame
SHAPE = Layout("contact shape", head=(("kind", 1), ("position", 3), ("rotation", 9),
                                      ("length", 1), ("radius", 1)))
SHAPE_SIZE, SH_KIND, SH_POS, SH_ROT, SH_LEN, SH_RAD = SHAPE.constants()
# a contact sphere on the other body: its centre (centre-of-mass frame) and radius
SPHERE = Layout("contact sphere", head=(("centre", 3), ("radius", 1)))
SPHERE_SIZE, SP_C, SP_R = SPHERE.constants()
# a free body: mass and inverse inertia about the centre of mass (body axes)
BODY = Layout("free body", head=(("mass", 1), ("inertia_inv", 9)))
BODY_SIZE, B_M, B_IINV = BODY.constants()
# its state: centre of mass, linear momentum, angular momentum about the
# centre of mass (world frame), attitude (x, y, z, w) body -> world
STATE = Layout("free body state", head=(("com", 3), ("momentum", 3), ("spin", 3),
                                        ("quat", 4)))
STATE_SIZE, S_C, S_P, S_H, S_Q = STATE.constants()
LINEAR_SIZE = S_Q                        # com, momentum, spin: the vector part
# the step's scratch, per body
WORK = Layout("pair step scratch", head=(("r0", 9), ("r", 9), ("s", 9), ("d", 9), ("acc", 9),
                                         ("th", 3), ("kth", 3), ("acc_th", 3), ("f", 6)))
WORK_SIZE, W_R0, W_R, W_S, W_D, W_ACC, W_TH, W_KTH, W_ACC_TH, W_F = WORK.constants()
FORCE, TORQUE = 0, 3     # the halves of W_F: force, then torque (world)


class ContactError(SpacearmError):
    """A contact law or geometry that cannot be built."""


# ----------------------------------------------------------------- the law

@jit(nrt=False)
def normal_force(c, delta, delta_dot):
    """The normal force [N] (>= 0 unless tensile) at penetration ``delta``
    [m] and its rate [m/s]; 0 without contact."""
    if delta <= 0.0:
        return 0.0
    if c[C_LAW] == LAW_LINEAR:
        f = c[C_K] * delta + c[C_D] * delta_dot
    else:
        f = c[C_K] * delta ** c[C_P] * (1.0 + c[C_D] * delta_dot)
    if f < 0.0 and c[C_TENSILE] == 0.0:
        return 0.0
    return f


@jit(nrt=False)
def friction_force(c, fn, vx, vy, vz):
    """Regularised Coulomb friction against the tangential velocity (vx, vy, vz)."""
    s = c[C_MU] * abs(fn) / math.sqrt(vx * vx + vy * vy + vz * vz + c[C_VS] * c[C_VS])
    return -s * vx, -s * vy, -s * vz


@jit(nrt=False)
def shape_distance(kind, length, radius, x, y, z):
    """Signed distance [m] of the point (x, y, z) (the shape's frame) from the
    solid shape, and the outward unit normal there."""
    half = 0.5 * length
    if kind == SHAPE_BAR:
        zc = min(max(z, -half), half)
        dz = z - zc
        d = math.sqrt(x * x + y * y + dz * dz)
        if d == 0.0:
            return -radius, 1.0, 0.0, 0.0
        return d - radius, x / d, y / d, dz / d
    rho = math.sqrt(x * x + y * y)
    dr = rho - radius
    dz = abs(z) - half
    sz = 1.0 if z >= 0.0 else -1.0
    if dr > 0.0 and dz > 0.0:                    # beyond the rim
        d = math.sqrt(dr * dr + dz * dz)
        return d, dr * x / (rho * d), dr * y / (rho * d), dz * sz / d
    if dr > dz:                                  # the curved face is nearer
        if rho == 0.0:
            return dr, 1.0, 0.0, 0.0
        return dr, x / rho, y / rho, 0.0
    return dz, 0.0, 0.0, sz                      # a flat end


@jit(nrt=False)
def _rot_apply(R, r, vx, vy, vz):
    """R v for R row-major at R[r:r+9] (a 1-D array)."""
    return (R[r + XX] * vx + R[r + XY] * vy + R[r + XZ] * vz,
            R[r + YX] * vx + R[r + YY] * vy + R[r + YZ] * vz,
            R[r + ZX] * vx + R[r + ZY] * vy + R[r + ZZ] * vz)


@jit(nrt=False)
def _rot_apply_t(R, r, vx, vy, vz):
    """R^T v."""
    return (R[r + XX] * vx + R[r + YX] * vy + R[r + ZX] * vz,
            R[r + XY] * vx + R[r + YY] * vy + R[r + ZY] * vz,
            R[r + XZ] * vx + R[r + YZ] * vy + R[r + ZZ] * vz)


@jit(nrt=False)
def _row_apply(M, b, r, vx, vy, vz):
    """R v for R row-major at M[b, r:r+9]."""
    return (M[b, r + XX] * vx + M[b, r + XY] * vy + M[b, r + XZ] * vz,
            M[b, r + YX] * vx + M[b, r + YY] * vy + M[b, r + YZ] * vz,
            M[b, r + ZX] * vx + M[b, r + ZY] * vy + M[b, r + ZZ] * vz)


@jit(nrt=False)
def _row_apply_t(M, b, r, vx, vy, vz):
    """R^T v for R row-major at M[b, r:r+9]."""
    return (M[b, r + XX] * vx + M[b, r + YX] * vy + M[b, r + ZX] * vz,
            M[b, r + XY] * vx + M[b, r + YY] * vy + M[b, r + ZY] * vz,
            M[b, r + XZ] * vx + M[b, r + YZ] * vy + M[b, r + ZZ] * vz)


@jit(nrt=False)
def _omega(body, S, W, b):
    """World angular velocity of body b: R I^-1 R^T h."""
    hx, hy, hz = _row_apply_t(W, b, W_R, S[b, S_H + X], S[b, S_H + Y], S[b, S_H + Z])
    ix, iy, iz = _row_apply(body, b, B_IINV, hx, hy, hz)
    return _row_apply(W, b, W_R, ix, iy, iz)


@jit(nrt=False)
def contact_forces(c, body, spheres, shape, S, W, A, B):
    """The contact forces between the spheres of body A and the shape of
    body B, states S[A], S[B] (rows of STATE, only com, momentum and spin
    read) with rotations W[., W_R]: force and torque about each centre of
    mass (world) into W[A, W_F], W[B, W_F]; returns (the total normal
    force [N], the deepest penetration [m])."""
    for k in range(6):
        W[A, W_F + k] = 0.0
        W[B, W_F + k] = 0.0
    cA = (S[A, S_C + X], S[A, S_C + Y], S[A, S_C + Z])
    cB = (S[B, S_C + X], S[B, S_C + Y], S[B, S_C + Z])
    mA = body[A, B_M]
    mB = body[B, B_M]
    wA = _omega(body, S, W, A)
    wB = _omega(body, S, W, B)
    # the shape's frame in the world: origin o, rotation Rf = R_B R_shape
    ox, oy, oz = _row_apply(W, B, W_R, shape[SH_POS + X], shape[SH_POS + Y], shape[SH_POS + Z])
    ox += cB[X]
    oy += cB[Y]
    oz += cB[Z]
    total = 0.0
    deepest = -math.inf
    for i in range(spheres.shape[0]):
        sx, sy, sz = _row_apply(W, A, W_R, spheres[i, SP_C + X], spheres[i, SP_C + Y],
                                spheres[i, SP_C + Z])
        sx += cA[X]
        sy += cA[Y]
        sz += cA[Z]
        # the sphere's centre in the shape's frame: Rs^T R_B^T (s - o)
        bx, by, bz = _row_apply_t(W, B, W_R, sx - ox, sy - oy, sz - oz)
        lx, ly, lz = _rot_apply_t(shape, SH_ROT, bx, by, bz)
        sd, nx, ny, nz = shape_distance(shape[SH_KIND], shape[SH_LEN], shape[SH_RAD],
                                        lx, ly, lz)
        r_s = spheres[i, SP_R]
        delta = r_s - sd
        deepest = max(deepest, delta)
        if delta <= 0.0:
            continue
        ux, uy, uz = _rot_apply(shape, SH_ROT, nx, ny, nz)
        nx, ny, nz = _row_apply(W, B, W_R, ux, uy, uz)        # world normal
        back = r_s - 0.5 * delta
        px, py, pz = sx - back * nx, sy - back * ny, sz - back * nz
        # the velocities of the two bodies' points at p
        ax_, ay_, az_ = px - cA[X], py - cA[Y], pz - cA[Z]
        bx_, by_, bz_ = px - cB[X], py - cB[Y], pz - cB[Z]
        vax = S[A, S_P + X] / mA + wA[Y] * az_ - wA[Z] * ay_
        vay = S[A, S_P + Y] / mA + wA[Z] * ax_ - wA[X] * az_
        vaz = S[A, S_P + Z] / mA + wA[X] * ay_ - wA[Y] * ax_
        vbx = S[B, S_P + X] / mB + wB[Y] * bz_ - wB[Z] * by_
        vby = S[B, S_P + Y] / mB + wB[Z] * bx_ - wB[X] * bz_
        vbz = S[B, S_P + Z] / mB + wB[X] * by_ - wB[Y] * bx_
        vx, vy, vz = vax - vbx, vay - vby, vaz - vbz
        vn = vx * nx + vy * ny + vz * nz
        fn = normal_force(c, delta, -vn)
        tx, ty, tz = friction_force(c, fn, vx - vn * nx, vy - vn * ny, vz - vn * nz)
        fx, fy, fz = fn * nx + tx, fn * ny + ty, fn * nz + tz
        total += fn
        W[A, W_F + FORCE + X] += fx
        W[A, W_F + FORCE + Y] += fy
        W[A, W_F + FORCE + Z] += fz
        W[A, W_F + TORQUE + X] += ay_ * fz - az_ * fy
        W[A, W_F + TORQUE + Y] += az_ * fx - ax_ * fz
        W[A, W_F + TORQUE + Z] += ax_ * fy - ay_ * fx
        W[B, W_F + FORCE + X] -= fx
        W[B, W_F + FORCE + Y] -= fy
        W[B, W_F + FORCE + Z] -= fz
        W[B, W_F + TORQUE + X] -= by_ * fz - bz_ * fy
        W[B, W_F + TORQUE + Y] -= bz_ * fx - bx_ * fz
        W[B, W_F + TORQUE + Z] -= bx_ * fy - by_ * fx
    return total, deepest


# ------------------------------------------------------------ two free bodies

@jit(nrt=False)
def _exp_times(tx, ty, tz, W, b):
    """W[b, W_R] = exp([theta]x) W[b, W_R0] (Rodrigues)."""
    th2 = tx * tx + ty * ty + tz * tz
    if th2 < 1e-12:
        s = 1.0 - th2 / 6.0
        k = 0.5 - th2 / 24.0
    else:
        th = math.sqrt(th2)
        s = math.sin(th) / th
        k = (1.0 - math.cos(th)) / th2
    e = (1.0 - k * (ty * ty + tz * tz), k * tx * ty - s * tz, k * tx * tz + s * ty,
         k * tx * ty + s * tz, 1.0 - k * (tx * tx + tz * tz), k * ty * tz - s * tx,
         k * tx * tz - s * ty, k * ty * tz + s * tx, 1.0 - k * (tx * tx + ty * ty))
    for i in range(3):
        for j in range(3):
            acc = 0.0
            for m in range(3):
                acc += e[3 * i + m] * W[b, W_R0 + 3 * m + j]
            W[b, W_R + 3 * i + j] = acc


@jit(nrt=False)
def _quat_rows(st, W, b):
    """W[b, W_R0] = the rotation of the quaternion st[b, S_Q]."""
    x, y, z, w = st[b, S_Q + QX], st[b, S_Q + QY], st[b, S_Q + QZ], st[b, S_Q + QW]
    r = (1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - z * w), 2.0 * (x * z + y * w),
         2.0 * (x * y + z * w), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - x * w),
         2.0 * (x * z - y * w), 2.0 * (y * z + x * w), 1.0 - 2.0 * (x * x + y * y))
    for k in range(9):
        W[b, W_R0 + k] = r[k]


@jit(nrt=False)
def _left_exp_quat(st, b, tx, ty, tz):
    """st[b, S_Q] = exp(theta) (x) st[b, S_Q] (world-frame increment), kept unit."""
    th = math.sqrt(tx * tx + ty * ty + tz * tz)
    if th < 1e-8:
        s = 0.5 * (1.0 - th * th / 24.0)
        cw = 1.0 - th * th / 8.0
    else:
        s = math.sin(0.5 * th) / th
        cw = math.cos(0.5 * th)
    ax, ay, az, aw = s * tx, s * ty, s * tz, cw
    bx, by, bz, bw = st[b, S_Q + QX], st[b, S_Q + QY], st[b, S_Q + QZ], st[b, S_Q + QW]
    x = aw * bx + ax * bw + ay * bz - az * by
    y = aw * by - ax * bz + ay * bw + az * bx
    z = aw * bz + ax * by - ay * bx + az * bw
    w = aw * bw - ax * bx - ay * by - az * bz
    n = math.sqrt(x * x + y * y + z * z + w * w)
    st[b, S_Q + QX] = x / n
    st[b, S_Q + QY] = y / n
    st[b, S_Q + QZ] = z / n
    st[b, S_Q + QW] = w / n


@jit(nrt=False)
def pair_step(c, body, spheres, shape, st, h, W, S):
    """One RK4 / RKMK4 step of ``h`` [s] of two free bodies (rows 0: the
    spheres' body, 1: the shape's) in contact; X (2, STATE) in place, W (2,
    WORK) and S (2, STATE) scratch.  Returns the normal force at the start."""
    a_coef = (0.0, 0.5, 0.5, 1.0)
    b_coef = (1.0 / 6.0, 1.0 / 3.0, 1.0 / 3.0, 1.0 / 6.0)
    f0 = 0.0
    for b in range(2):
        _quat_rows(st, W, b)
        for k in range(LINEAR_SIZE):
            W[b, W_ACC + k] = 0.0
            W[b, W_D + k] = 0.0
        for k in range(3):
            W[b, W_ACC_TH + k] = 0.0
            W[b, W_KTH + k] = 0.0
    for j in range(4):
        a = a_coef[j] * h
        for b in range(2):
            for k in range(LINEAR_SIZE):
                S[b, k] = st[b, k] + a * W[b, W_D + k]
            tx, ty, tz = a * W[b, W_KTH + X], a * W[b, W_KTH + Y], a * W[b, W_KTH + Z]
            W[b, W_TH + X] = tx
            W[b, W_TH + Y] = ty
            W[b, W_TH + Z] = tz
            _exp_times(tx, ty, tz, W, b)
        fn, _ = contact_forces(c, body, spheres, shape, S, W, 0, 1)
        if j == 0:
            f0 = fn
        for b in range(2):
            m = body[b, B_M]
            for k in range(3):
                W[b, W_D + S_C + k] = S[b, S_P + k] / m
                W[b, W_D + S_P + k] = W[b, W_F + FORCE + k]
                W[b, W_D + S_H + k] = W[b, W_F + TORQUE + k]
            wx, wy, wz = _omega(body, S, W, b)
            # the left-trivialised dexp^-1: J_l^-1(theta) = J_r^-1(-theta)
            kx, ky, kz = _dexp_inv(-W[b, W_TH + X], -W[b, W_TH + Y], -W[b, W_TH + Z],
                                   wx, wy, wz)
            W[b, W_KTH + X] = kx
            W[b, W_KTH + Y] = ky
            W[b, W_KTH + Z] = kz
            for k in range(LINEAR_SIZE):
                W[b, W_ACC + k] += b_coef[j] * W[b, W_D + k]
            for k in range(3):
                W[b, W_ACC_TH + k] += b_coef[j] * W[b, W_KTH + k]
    for b in range(2):
        for k in range(LINEAR_SIZE):
            st[b, k] += h * W[b, W_ACC + k]
        _left_exp_quat(st, b, h * W[b, W_ACC_TH + X], h * W[b, W_ACC_TH + Y],
                       h * W[b, W_ACC_TH + Z])
    return f0


@jit(nrt=False)
def _pair_run(pair, st, steps, logs, W, S):
    """n steps of h of the pair's state ``st``; ``pair`` = (c, body, spheres,
    shape) as :func:`pair_step` takes them, ``steps`` = (h, n, stride),
    ``logs`` = (out, force): the state every ``stride`` steps into out (rows,
    2, STATE), the normal force at each step into force (n + 1,)."""
    c, body, spheres, shape = pair
    h, n, stride = steps
    out, force = logs
    r = 0
    for b in range(2):
        for k in range(STATE_SIZE):
            out[r, b, k] = st[b, k]
    for i in range(n):
        force[i] = pair_step(c, body, spheres, shape, st, h, W, S)
        if (i + 1) % stride == 0:
            r += 1
            for b in range(2):
                for k in range(STATE_SIZE):
                    out[r, b, k] = st[b, k]
    for b in range(2):
        _quat_rows(st, W, b)
        for k in range(9):
            W[b, W_R + k] = W[b, W_R0 + k]
    fn, _ = contact_forces(c, body, spheres, shape, st, W, 0, 1)
    force[n] = fn


# --------------------------------------------------------------- Python side

@dataclass(frozen=True)
class ContactLaw:
    """A compliant contact law in physical units (see the module's docstring).

    Parameters
    ----------
    stiffness : float
        ``k`` [N/m^p] (N/m for the linear law).
    law : {"hunt-crossley", "linear"}
    exponent : float
        ``p`` of Hunt-Crossley's ``delta^p`` (1.5: Hertz); 1 for the linear law.
    damping : float
        Hunt-Crossley's ``d`` [s/m], or the linear law's ``c`` [N s/m].
    friction : float
        Coulomb coefficient ``mu``.
    slip_velocity : float
        ``v_s`` [m/s] of the regularisation.
    tensile : bool
        The damper may pull (the linear law's textbook restitution).
    """

    stiffness: float
    law: str = "hunt-crossley"
    exponent: float = 1.5
    damping: float = 0.0
    friction: float = 0.0
    slip_velocity: float = 1e-3
    tensile: bool = False

    def __post_init__(self) -> None:
        if self.law not in LAWS:
            raise ContactError(f"law: expected one of {', '.join(LAWS)}, got {self.law!r}")
        if self.law == "linear" and self.exponent != 1.0:
            object.__setattr__(self, "exponent", 1.0)
        for key, lo, hi, open_lo in (("stiffness", 0.0, 1e12, True), ("exponent", 1.0, 3.0, False),
                                     ("damping", 0.0, 1e9, False), ("friction", 0.0, 10.0, False),
                                     ("slip_velocity", 0.0, 10.0, True)):
            v = getattr(self, key)
            ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) \
                and (v > lo if open_lo else v >= lo) and v <= hi
            if not ok:
                raise ContactError(f"{key}: expected a number in {'(' if open_lo else '['}"
                                   f"{lo:g}, {hi:g}], got {v!r}")
            object.__setattr__(self, key, float(v))

    @classmethod
    def linear_with_ratio(cls, stiffness: float, zeta: float, mass: float, **kw) -> ContactLaw:
        """The linear law of damping ratio ``zeta`` for an effective mass [kg]."""
        return cls(stiffness, "linear", 1.0, 2.0 * zeta * math.sqrt(stiffness * mass), **kw)

    def vector(self) -> np.ndarray:
        return LAW.pack(0, law=LAWS.index(self.law), stiffness=self.stiffness,
                        exponent=self.exponent, damping=self.damping, friction=self.friction,
                        slip=self.slip_velocity, tensile=float(self.tensile))

    def normal(self, delta: float, delta_dot: float) -> float:
        return float(normal_force(self.vector(), float(delta), float(delta_dot)))

    def friction_force(self, fn: float, v_t) -> np.ndarray:
        v = _vec("v_t", v_t)
        return np.array(friction_force(self.vector(), float(fn), v[0], v[1], v[2]))


def shape_row(fixture: Fixture, com=(0.0, 0.0, 0.0)) -> np.ndarray:
    """A fixture's shape for compiled code, in its body's centre-of-mass frame."""
    return SHAPE.pack(0, kind=SHAPE_CODES[fixture.shape],
                      position=fixture.position - np.asarray(com, float),
                      rotation=fixture.rotation.reshape(9), length=fixture.length,
                      radius=fixture.radius)


def signed_distance(fixture: Fixture, point) -> tuple[float, np.ndarray]:
    """Signed distance [m] of a point (the body frame) from a fixture's solid
    shape, and the outward normal (body frame)."""
    p = fixture.rotation.T @ (_vec("point", point) - fixture.position)
    sd, nx, ny, nz = shape_distance(SHAPE_CODES[fixture.shape], fixture.length, fixture.radius,
                                    p[0], p[1], p[2])
    return float(sd), fixture.rotation @ np.array([nx, ny, nz])


@dataclass(frozen=True, eq=False)
class FreeBody:
    """A free rigid body for :func:`collide`: mass [kg], inertia about the
    centre of mass (body axes) [kg m^2], and its state at t = 0: centre of
    mass, velocity (world), attitude (x, y, z, w), body rate [rad/s]."""

    mass: float
    inertia: np.ndarray
    com: np.ndarray = (0.0, 0.0, 0.0)
    velocity: np.ndarray = (0.0, 0.0, 0.0)
    attitude: np.ndarray = (0.0, 0.0, 0.0, 1.0)
    rate: np.ndarray = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        if not (isinstance(self.mass, (int, float)) and math.isfinite(self.mass)
                and self.mass > 0):
            raise ContactError(f"mass: expected a number > 0, got {self.mass!r}")
        object.__setattr__(self, "inertia", check_inertia("inertia", self.inertia))
        for key in ("com", "velocity", "rate"):
            object.__setattr__(self, key, _vec(key, getattr(self, key)))
        q = _vec("attitude", self.attitude, 4)
        object.__setattr__(self, "attitude", q / np.linalg.norm(q))

    def row(self) -> np.ndarray:
        return BODY.pack(0, mass=self.mass, inertia_inv=np.linalg.inv(self.inertia).reshape(9))

    def state(self) -> np.ndarray:
        R = Rotation.from_quat(self.attitude)
        return STATE.pack(0, com=self.com, momentum=self.mass * self.velocity,
                          spin=R.apply(self.inertia @ self.rate), quat=self.attitude)


class PairRun(NamedTuple):
    """Two free bodies through a contact: t (m,) [s], states (m, 2, STATE) (rows
    of :data:`STATE`), the normal force at every step (n + 1,) [N], the step h."""

    t: np.ndarray
    states: np.ndarray
    force: np.ndarray
    h: float

    def momentum(self) -> tuple[np.ndarray, np.ndarray]:
        """Total linear momentum (m, 3) and angular momentum about the world
        origin (m, 3) of the pair."""
        S = self.states
        p = S[:, :, S_P:S_P + 3]
        c = S[:, :, S_C:S_C + 3]
        L = np.cross(c, p) + S[:, :, S_H:S_H + 3]
        return p.sum(axis=1), L.sum(axis=1)

    def velocity(self, b: int, masses) -> np.ndarray:
        return self.states[:, b, S_P:S_P + 3] / masses[b]

    def impulse(self) -> float:
        """The normal impulse [N s] (trapezoid over the steps)."""
        return float(np.trapezoid(self.force, dx=self.h))


def collide(law: ContactLaw, a: FreeBody, spheres, b: FreeBody, fixture: Fixture,
            duration: float, h: float = 1e-4, stride: int = 10) -> PairRun:
    """Two free bodies over ``duration`` [s]: body ``a`` carries contact
    spheres ``spheres`` (k, 4) (centre in its centre-of-mass frame [m],
    radius [m]); body ``b`` the fixture (its position in b's centre-of-mass
    frame)."""
    sph = np.array(spheres, dtype=float).reshape(-1, SPHERE_SIZE)
    if np.any(sph[:, SP_R] <= 0) or not np.all(np.isfinite(sph)):
        raise ContactError("spheres: expected rows (x, y, z, radius > 0)")
    if not (h > 0 and duration > 0):
        raise ContactError("duration, h: expected > 0")
    n = int(math.ceil(duration / h - 1e-9))
    stride = max(1, int(stride))
    rows = n // stride + 1
    X = np.stack([a.state(), b.state()])
    out = np.empty((rows, 2, STATE_SIZE))
    force = np.empty(n + 1)
    W = np.zeros((2, WORK_SIZE))
    S = np.zeros((2, STATE_SIZE))
    _pair_run((law.vector(), np.stack([a.row(), b.row()]), sph, shape_row(fixture)), X,
              (float(h), n, stride), (out, force), W, S)
    return PairRun(np.arange(rows) * stride * h, out, force, h)


CONTACT_FIELDS: dict[str, Field] = {
    "law": Field("str", "hunt-crossley", choices=LAWS),
    "stiffness": Field("float", 1e4, lo=0.0, lo_open=True, hi=1e12,
                       doc="k [N/m^p] (N/m for the linear law)"),
    "exponent": Field("float", 1.5, lo=1.0, hi=3.0, doc="Hunt-Crossley's p"),
    "hc_damping": Field("float", 0.2, lo=0.0, hi=1e3, doc="Hunt-Crossley's d [s/m]"),
    "damping": Field("float", lo=0.0, hi=1e9, doc="the linear law's c [N s/m]"),
    "friction": Field("float", 0.3, lo=0.0, hi=10.0, doc="Coulomb's mu"),
    "slip_velocity": Field("float", 1e-3, lo=0.0, lo_open=True, hi=10.0,
                           doc="regularisation [m/s]"),
}


def contact_from_table(table: dict, source: str = "<scenario>") -> ContactLaw:
    """A :class:`ContactLaw` from a ``[contact]`` table (one-line errors
    naming the key)."""
    from spacearm.scenarios.schema import ScenarioError, validate

    t = validate({"contact": table}, {"contact": CONTACT_FIELDS}, source)["contact"]
    where = f"{source}: [contact]"
    if t["law"] == "linear":
        for key in ("hc_damping", "exponent"):
            if key in table:
                raise ScenarioError(f"{where} {key}: only for law = \"hunt-crossley\"")
        if "damping" not in t:
            raise ScenarioError(f"{where} damping: required for law = \"linear\" [N s/m]")
        return ContactLaw(t["stiffness"], "linear", 1.0, t["damping"], t["friction"],
                          t["slip_velocity"])
    if "damping" in t:
        raise ScenarioError(f"{where} damping: only for law = \"linear\"; Hunt-Crossley's "
                            "is hc_damping [s/m]")
    return ContactLaw(t["stiffness"], "hunt-crossley", t["exponent"], t["hc_damping"],
                      t["friction"], t["slip_velocity"])
