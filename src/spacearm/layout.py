"""Named layouts of the packed vectors the compiled code reads.

Every float vector that crosses into compiled code (controller parameters
and state, logs, disturbance, actuator, sensor, limits) is described by one
:class:`Layout`: a head of fixed-size fields, then blocks of one value per
joint.  The packer (Python) and the reader (numba) use the same names:

* Python packs with ``LAYOUT.pack(n, name=value, ...)`` and reads back with
  ``LAYOUT.get(vector, name, n)``;
* compiled code reads ``vec[LAYOUT_HEAD + BLOCK * n + i]`` for joint i of a
  per-joint block, and ``vec[FIELD]`` for a head field, with module-level
  integer constants unpacked from the layout (``HEAD, A, B = L.constants()``):
  numba folds them at compile time, so a name costs nothing at run time.

A layout with a head only describes one row of a 2-D table: the columns of
the tree arrays (``topo``, ``body``) and of the rigid-body workspace ``W`` of
:mod:`spacearm.models.spatial` are such layouts (``body[i, B_MASS]``).

Inside a field, the entries are named by the component constants at the end
of this module (``X, Y, Z``, ``LIN, ANG``, ``XX ... ZZ``, the planar ``TH``,
``I_XX ... I_THTH``, ``COS, SIN``): ``W[i, W_V + ANG + Z]`` is the angular
z velocity of body i.  Like the layouts' constants they are module-level
integers, folded by numba at compile time.

No compiled code indexes such a vector by a bare number.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from spacearm.validation import SpacearmError, per_joint


@dataclass(frozen=True)
class Layout:
    """``head``: (name, size) fields at fixed offsets; ``joint``: names of
    blocks of n values (one per joint) after the head; ``arrays``: (name, m)
    regions of m values per joint (joint-major, element (i, j) at
    ``head_size + start * n + i * m + j``) after the blocks."""

    name: str
    head: tuple[tuple[str, int], ...] = ()
    joint: tuple[str, ...] = ()
    arrays: tuple[tuple[str, int], ...] = ()
    # optional (field, unit) and (field, meaning) pairs: a logged quantity's
    # declaration (``controllers.base.logged``), read by plots and the CSV
    units: tuple[tuple[str, str], ...] = ()
    docs: tuple[tuple[str, str], ...] = ()

    def unit(self, field: str) -> str | None:
        """The declared unit of a field (None: none declared)."""
        return dict(self.units).get(field)

    def doc(self, field: str) -> str | None:
        return dict(self.docs).get(field)

    @cached_property
    def head_size(self) -> int:
        return sum(size for _, size in self.head)

    @cached_property
    def _head_slots(self) -> dict[str, tuple[int, int]]:
        """field -> (offset, size) of each head field (computed once: ``pack``
        runs at every simulate of every controller)."""
        slots, off = {}, 0
        for name, size in self.head:
            slots[name] = (off, size)
            off += size
        return slots

    def offset(self, field: str) -> int:
        """Offset of a head field."""
        slot = self._head_slots.get(field)
        if slot is None:
            raise KeyError(f"{self.name}: no head field {field!r}")
        return slot[0]

    def block(self, field: str) -> int:
        """Index of a per-joint block (its values start at head_size + block * n)."""
        return self.joint.index(field)

    def array_start(self, field: str) -> int:
        """Start of a per-joint array region, in units of n after the head."""
        start = len(self.joint)
        for name, m in self.arrays:
            if name == field:
                return start
            start += m
        raise KeyError(f"{self.name}: no array {field!r}")

    def size(self, n: int) -> int:
        return self.head_size + (len(self.joint) + sum(m for _, m in self.arrays)) * n

    def constants(self) -> tuple[int, ...]:
        """(head_size, the offset of each head field..., the index of each
        block..., the start of each array...) in declaration order, for
        module-level constants of compiled code."""
        return (self.head_size, *(self.offset(f) for f, _ in self.head),
                *(self.block(f) for f in self.joint),
                *(self.array_start(f) for f, _ in self.arrays))

    def names(self, n: int, stems: dict[str, str] | None = None) -> tuple[str, ...]:
        """Element names: head fields (``f`` or ``f[k]``), then ``stem{i+1}``
        per joint block (``stems`` maps a block to its stem; default the
        block's name)."""
        out: list[str] = []
        for f, size in self.head:
            out += [f] if size == 1 else [f"{f}[{k}]" for k in range(size)]
        for f in self.joint:
            stem = (stems or {}).get(f, f)
            out += [f"{stem}{i + 1}" for i in range(n)]
        for f, m in self.arrays:
            out += [f"{f}{i + 1}_{j + 1}" for i in range(n) for j in range(m)]
        return tuple(out)

    def pack(self, n: int, **values) -> np.ndarray:
        """The vector for n joints; head fields take a number or ``size``
        numbers, blocks a number (broadcast) or n numbers."""
        v = np.zeros(self.size(n))
        for f, (off, size) in self._head_slots.items():
            if f in values:
                x = values.pop(f)
                if size == 1 and isinstance(x, (int, float)):   # (bool: an int)
                    v[off] = x
                else:
                    v[off:off + size] = np.broadcast_to(np.asarray(x, dtype=float), (size,))
        for f in self.joint:
            if f in values:
                start = self.head_size + self.block(f) * n
                v[start:start + n] = per_joint(f, values.pop(f), n)
        for f, m in self.arrays:
            if f in values:
                a = np.asarray(values.pop(f), dtype=float).ravel()
                if a.size != n * m:
                    raise SpacearmError(f"{f}: expected {n * m} values ({m} per joint), "
                                        f"got {a.size}")
                start = self.head_size + self.array_start(f) * n
                v[start:start + n * m] = a
        if values:
            raise SpacearmError(f"{self.name}: unknown fields {', '.join(values)}")
        return v

    def get(self, vector: np.ndarray, field: str, n: int) -> np.ndarray:
        """A field (head or block) of a packed vector (or of the last axis of
        an array of them)."""
        if field in self.joint:
            start = self.head_size + self.block(field) * n
            return vector[..., start:start + n]
        if field in dict(self.arrays):
            m = dict(self.arrays)[field]
            start = self.head_size + self.array_start(field) * n
            return vector[..., start:start + n * m]
        start = self.offset(field)
        size = dict(self.head)[field]
        return vector[..., start:start + size]


# ---------------------------------------------------------------- components
# The names of the entries inside a field, added to the field's offset
# (``W[i, W_IA + I_XY]``, ``body[i, B_AXIS + Z]``).  Sizes first, for the
# layouts that hold such fields.
VEC3 = 3       # a 3-vector
MAT3 = 9       # a 3x3 matrix, row major
VEC6 = 6       # a spatial vector: linear part, then angular (Pinocchio's order)
MAT6 = 36      # a 6x6 spatial matrix, row major
SYM3 = 6       # a symmetric 3x3 matrix: its upper triangle, row by row

# a 3-vector
X, Y, Z = 0, 1, 2
# the halves of a spatial vector: component k of the angular part is ANG + k
LIN, ANG = 0, 3
# a unit quaternion, Pinocchio's and SciPy's order (x, y, z, w)
QX, QY, QZ, QW = range(4)
# a 3x3 matrix, row major: XY is row x, column y
XX, XY, XZ, YX, YY, YZ, ZX, ZY, ZZ = range(MAT3)
# a symmetric 3x3 matrix (an inertia), upper triangle row by row
SYM_XX, SYM_XY, SYM_XZ, SYM_YY, SYM_YZ, SYM_ZZ = range(SYM3)

# a planar vector (x, y, theta): a motion (vx, vy, w) or a force (fx, fy, n),
# linear x and y, then the rotation about z (TH = Z: its place in a 3-vector)
TH = 2
# a planar 3x3 matrix (an inertia) over (x, y, theta), row major
I_XX, I_XY, I_XTH, I_YX, I_YY, I_YTH, I_THX, I_THY, I_THTH = range(MAT3)
# a planar rotation, stored as the (cos, sin) of its angle
COS, SIN = 0, 1
