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

What such a call costs beyond the algorithm is mostly numba's (measured on
no-op functions): its compiled wrapper about 30 ns plus about 30 ns per array
argument to unbox, and the dispatcher's type resolution about as much again.
So the Robot's constant arrays and its gravity travel as one (:func:`pack_tree`), and where
its one input is a plain vector the Robot calls the compiled overload past
the type resolution (:func:`direct`).
"""

from __future__ import annotations

import math
from functools import cache

import numpy as np
from numba import types

from spacearm._jit import jit, unique_cache_name, view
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


# A Robot's constant arrays in one float64 vector, the first argument of every
# entry: each array argument costs about 30 ns to unbox and as much to type at
# a call from Python, and a Jacobian took seven.  The tree's topo (its int64
# entries' bits), its body rows, the Robot's workspace (which the Robot uses as
# a view into the pack) and a row per link: the body that carries it (-1: the
# world) and its origin there.
PACK = Layout("tree pack", head=(("nb", 1), ("nl", 1), ("gravity", VEC3)))
PACK_HEAD, PK_NB, PK_NL, PK_GRAVITY = PACK.constants()
LINK = Layout("tree pack link", head=(("body", 1), ("origin", VEC3)))
LINK_SIZE, LK_BODY, LK_ORIGIN = LINK.constants()


@jit(inline="always")
def pack_offsets(nb, nl):
    """Where the topo, body, workspace and link rows of a pack start, and its size."""
    topo0 = PACK_HEAD
    body0 = topo0 + nb * sp.TOPO_SIZE
    w0 = body0 + nb * sp.BODY_SIZE
    link0 = w0 + (nb + 1) * sp.W_SIZE
    return topo0, body0, w0, link0, link0 + nl * LINK_SIZE


def pack_tree(topo, body, link_body, link_origin, gravity) -> np.ndarray:
    """The pack of a tree (its workspace zero)."""
    nb, nl = topo.shape[0], len(link_body)
    topo0, body0, w0, link0, end = pack_offsets.py_func(nb, nl)
    pack = np.zeros(end)
    pack[PK_NB], pack[PK_NL] = nb, nl
    pack[PK_GRAVITY:PK_GRAVITY + VEC3] = gravity
    pack[topo0:body0].view(np.int64)[:] = np.asarray(topo, dtype=np.int64).ravel()
    pack[body0:w0] = np.asarray(body, dtype=float).ravel()
    links = pack[link0:end].reshape(nl, LINK_SIZE)
    links[:, LK_BODY] = link_body
    links[:, LK_ORIGIN:LK_ORIGIN + VEC3] = link_origin
    return pack


def pack_gravity(pack) -> np.ndarray:
    """The gravity in a pack (a view): the Robot's own."""
    return pack[PK_GRAVITY:PK_GRAVITY + VEC3]


def pack_workspace(pack) -> np.ndarray:
    """The workspace in a pack (a view): the Robot's own."""
    nb = int(pack[PK_NB])
    _, _, w0, link0, _ = pack_offsets.py_func(nb, int(pack[PK_NL]))
    return pack[w0:link0].reshape(nb + 1, sp.W_SIZE)


@jit(inline="always")
def _unpack(pack):
    """(topo, body, W) of a pack: views, nothing copied."""
    nb = int(pack[PK_NB])
    topo0, body0, w0, link0, _ = pack_offsets(nb, int(pack[PK_NL]))
    return (view(pack[topo0:body0].view(np.int64), (nb, sp.TOPO_SIZE)),
            view(pack[body0:w0], (nb, sp.BODY_SIZE)),
            view(pack[w0:link0], (nb + 1, sp.W_SIZE)))


@jit(inline="always")
def _finite(x):
    for k in range(x.shape[0]):
        if not math.isfinite(x[k]):
            return False
    return True


@jit(inline="always")
def _packed(x):
    """A vector's items adjacent (always so past numba's dispatch; checked for
    a call of :func:`direct`, whose unboxing takes a strided vector too)."""
    (step,) = x.strides
    return x.shape[0] <= 1 or step == x.itemsize


@jit(inline="always")
def _good_q(topo, q):
    """q of the right size, adjacent items, finite, every free joint's quaternion unit."""
    nq, _ = tree_sizes(topo)
    if q.shape[0] != nq or not _packed(q) or not _finite(q):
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

    def aba(pack, q, v, tau, out):
        """out = ABA(q, v, tau), checked (the gravity the pack's)."""
        topo, body, W = _unpack(pack)
        gravity = pack[PK_GRAVITY:PK_GRAVITY + VEC3]
        _, nv = tree_sizes(topo)
        if VERSION < 0 or not (_good_q(topo, q) and _good_v(topo, v) and _good_v(topo, tau)
                               and out.shape[0] == nv):
            return BAD
        sp.aba(topo, body, gravity, q, v, tau, W, out)
        return OK

    def rnea(pack, q, v, a, out):
        """out = RNEA(q, v, a), checked (the gravity the pack's)."""
        topo, body, W = _unpack(pack)
        gravity = pack[PK_GRAVITY:PK_GRAVITY + VEC3]
        _, nv = tree_sizes(topo)
        if VERSION < 0 or not (_good_q(topo, q) and _good_v(topo, v) and _good_v(topo, a)
                               and out.shape[0] == nv):
            return BAD
        sp.rnea(topo, body, gravity, q, v, a, W, out)
        return OK

    def crba(pack, q, H):
        """H = CRBA(q), checked."""
        topo, body, W = _unpack(pack)
        _, nv = tree_sizes(topo)
        if VERSION < 0 or not (_good_q(topo, q) and H.shape[0] == nv and H.shape[1] == nv):
            return BAD
        sp.crba(topo, body, q, W, H)
        return OK

    def jacobian(pack, q, link, J):
        """J = the Jacobian (6, nv) of the origin of the pack's link ``link``, checked."""
        topo, body, W = _unpack(pack)
        _, nv = tree_sizes(topo)
        nb, nl = int(pack[PK_NB]), int(pack[PK_NL])
        if VERSION < 0 or not (0 <= link < nl and _good_q(topo, q) and J.shape[0] == VEC6
                               and J.shape[1] == nv):
            return BAD
        row = pack_offsets(nb, nl)[3] + link * LINK_SIZE
        sp.point_jacobian(topo, body, q, W, int(pack[row + LK_BODY]),
                          pack[row + LK_ORIGIN:row + LK_ORIGIN + VEC3], J)
        return OK

    def kinematics(pack, q):
        """The pack's workspace poses = the forward kinematics at q, checked."""
        topo, body, W = _unpack(pack)
        if VERSION < 0 or not _good_q(topo, q):
            return BAD
        sp.forward_kinematics(topo, body, q, W)
        return OK

    vec, mat = types.float64[::1], types.float64[:, ::1]
    return {
        "aba": (aba, (vec, vec, vec, vec, vec)),
        "rnea": (rnea, (vec, vec, vec, vec, vec)),
        "crba": (crba, (vec, vec, mat)),
        "jacobian": (jacobian, (vec, vec, types.int64, mat)),
        "kinematics": (kinematics, (vec, vec)),
    }


ENTRIES = tuple(_entries(0))


def direct(compiled):
    """The one compiled overload of an :func:`entry`, called past numba's
    dispatch: no type resolution of its 3-6 arguments (about 0.1 us of a
    call from Python), and no check of their types either.  numba's unboxing
    checks only the item size (an int64 vector would be read as floats) and
    a wrong dimension overruns its array structure, so a caller passes an
    ndarray (not a subclass) of dtype :data:`F64` and the signature's
    dimension; the contiguity is the entry's own check (:func:`_packed`: a
    strided vector returns BAD like any bad input)."""
    return compiled.overloads[compiled.signatures[0]].entry_point


F64 = np.dtype(np.float64)   # (the descriptor itself: ``a.dtype is F64``)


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
