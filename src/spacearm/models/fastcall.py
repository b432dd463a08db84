"""Checked compiled entries of :class:`~spacearm.models.robot.Robot`'s
dynamics, for calls from Python.

A call from Python pays numba's dispatch and the validation of its inputs;
with the validation in Python (``np.asarray``, shape and finiteness checks,
the base quaternion's norm) ``Robot.forward_dynamics`` cost four times a
call of Pinocchio's binding.  These entries check their inputs in compiled
code instead: the vector sizes, finiteness and a free joint's unit
quaternion, and return :data:`OK` when the result is written, :data:`BAD`
otherwise, without raising.  The Robot then takes its validating path,
which raises the one-line error naming the argument.

Each entry is compiled for one signature (C-contiguous float64 arrays),
on its first use (:func:`entry`), and compiles no other: any other
input (a list, an int array, a strided view) raises TypeError at dispatch,
which the Robot catches for the same validating path.  No input is copied or
converted on the fast path, and nothing is allocated but the result.
"""

from __future__ import annotations

import math
from functools import cache

from numba import types

from spacearm._jit import jit, unique_cache_name
from spacearm.layout import QW, QX, QY, QZ, VEC3, VEC6, Layout
from spacearm.models import spatial as sp

OK, BAD = 0, 1
QUAT_TOL = 1e-6   # as the free base type's check (models.bases)
# a free joint's coordinates: its position, then its unit quaternion (x, y, z, w)
FREE_Q = Layout("free joint q", head=(("pos", VEC3), ("quat", 4)))
FREE_NQ, _, FREE_QUAT = FREE_Q.constants()
FREE_NV = VEC6


@jit(inline="always")
def tree_sizes(topo):
    """(nq, nv) of a tree whose coordinates follow its bodies' order."""
    last = topo.shape[0] - 1
    if last < 0:
        return 0, 0
    free = topo[last, sp.T_JTYPE] == sp.J_FREE
    return (topo[last, sp.T_QI] + (FREE_NQ if free else 1),
            topo[last, sp.T_VI] + (FREE_NV if free else 1))


def tree_sizes_py(topo) -> tuple[int, int]:
    """:func:`tree_sizes` from Python."""
    last = topo.shape[0] - 1
    if last < 0:
        return 0, 0
    free = int(topo[last, sp.T_JTYPE]) == sp.J_FREE
    return (int(topo[last, sp.T_QI]) + (FREE_NQ if free else 1),
            int(topo[last, sp.T_VI]) + (FREE_NV if free else 1))


@jit(inline="always")
def _finite(x):
    for k in range(x.shape[0]):
        if not math.isfinite(x[k]):
            return False
    return True


@jit(inline="always")
def _good_q(topo, q):
    """q of the right size, finite, every free joint's quaternion unit."""
    nq, _ = tree_sizes(topo)
    if q.shape[0] != nq or not _finite(q):
        return False
    for i in range(topo.shape[0]):
        if topo[i, sp.T_JTYPE] == sp.J_FREE:
            o = topo[i, sp.T_QI] + FREE_QUAT
            n = math.sqrt(q[o + QX] ** 2 + q[o + QY] ** 2 + q[o + QZ] ** 2 + q[o + QW] ** 2)
            if abs(n - 1.0) > QUAT_TOL:
                return False
    return True


@jit(inline="always")
def _good_v(topo, v):
    _, nv = tree_sizes(topo)
    return v.shape[0] == nv and _finite(v)


def _entries(VERSION: int) -> dict:
    """The checked entries (Python functions, not compiled) and their one
    signature each.  They capture the sources' version: numba's disk cache
    checks only the file of a cached function, not the files of the
    functions it calls and links in (``spatial``'s algorithms), and keys a
    closure's entry on the constants it captures."""

    def aba(topo, body, gravity, q, v, tau, W, out):
        """out = ABA(q, v, tau), checked."""
        _, nv = tree_sizes(topo)
        if VERSION < 0 or not (_good_q(topo, q) and _good_v(topo, v) and _good_v(topo, tau)
                               and out.shape[0] == nv):
            return BAD
        sp.aba(topo, body, gravity, q, v, tau, W, out)
        return OK

    def rnea(topo, body, gravity, q, v, a, W, out):
        """out = RNEA(q, v, a), checked."""
        _, nv = tree_sizes(topo)
        if VERSION < 0 or not (_good_q(topo, q) and _good_v(topo, v) and _good_v(topo, a)
                               and out.shape[0] == nv):
            return BAD
        sp.rnea(topo, body, gravity, q, v, a, W, out)
        return OK

    def crba(topo, body, q, W, H):
        """H = CRBA(q), checked."""
        _, nv = tree_sizes(topo)
        if VERSION < 0 or not (_good_q(topo, q) and H.shape[0] == nv and H.shape[1] == nv):
            return BAD
        sp.crba(topo, body, q, W, H)
        return OK

    def jacobian(topo, body, q, W, bi, point, J):
        """J = the point Jacobian (6, nv) of ``point`` in body ``bi``, checked."""
        _, nv = tree_sizes(topo)
        if VERSION < 0 or not (_good_q(topo, q) and J.shape[0] == VEC6 and J.shape[1] == nv):
            return BAD
        sp.point_jacobian(topo, body, q, W, bi, point, J)
        return OK

    def kinematics(topo, body, q, W):
        """W's poses = the forward kinematics at q, checked."""
        if VERSION < 0 or not _good_q(topo, q):
            return BAD
        sp.forward_kinematics(topo, body, q, W)
        return OK

    vec, mat, topo = types.float64[::1], types.float64[:, ::1], types.int64[:, ::1]
    return {
        "aba": (aba, (topo, mat, vec, vec, vec, vec, mat, vec)),
        "rnea": (rnea, (topo, mat, vec, vec, vec, vec, mat, vec)),
        "crba": (crba, (topo, mat, vec, mat, mat)),
        "jacobian": (jacobian, (topo, mat, vec, mat, types.int64, vec, mat)),
        "kinematics": (kinematics, (topo, mat, vec, mat)),
    }


ENTRIES = tuple(_entries(0))


@cache
def entry(name: str, VERSION: int):
    """The checked entry ``name`` (one of :data:`ENTRIES`) compiled (or
    loaded from numba's disk cache) for its one signature, and closed to any
    other; ``VERSION``: :func:`spacearm._jit.version`."""
    fn, signature = _entries(VERSION)[name]
    compiled = jit(unique_cache_name(fn, "fastcall", name), nrt=False)
    compiled.compile(signature)
    compiled.disable_compile()
    return compiled
