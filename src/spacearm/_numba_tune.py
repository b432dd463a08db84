"""A lighter front end for numba's inlining of ``inline="always"`` functions.

The tree algorithms and NSMCTC's step are written with small helpers that
numba inlines in its own IR (``@jit(inline="always")``): at every call site
numba copies the helper's IR (``InlineWorker.inline_ir``, twice: one copy to
inline, one kept unmutated) with ``copy.deepcopy`` of each block on its own.
Each block's copy then copies the function's whole variable scope again (every
variable, each with its source location), and every source location
(``ir.Loc``) is copied too: a cost of blocks x variables per call site, about a
third of a tree's cold compile (the servicer's ABA alone: 13 s).

:func:`apply` changes two things in how those copies are made, nothing in
what they hold:

* the blocks of one inlined function are copied with one memo, as
  ``copy.deepcopy`` of the whole function would: its scope is copied once and
  shared by the copied blocks, as it is by the original ones;
* a source location is not copied (``ir.Loc`` is never changed after it is
  made; numba makes a new one where a location changes).

The IR numba then types and lowers is the same, statement for statement, so
the compiled code is the same (the packaged scenarios' results are compared
bit for bit before and after, benchmarks/README.md).  It is applied when
:mod:`spacearm._jit` is imported, to the numba versions it was checked
against (:data:`CHECKED`), and only if numba's code has the shape it
expects; ``SPACEARM_NUMBA_TUNE=0`` in the environment leaves numba as it is.
It applies to the whole process (a user's own numba functions get the same
copies, faster).
"""

from __future__ import annotations

import copy
import functools
import os

import numba

CHECKED = ("0.68",)   # the numba versions whose inline_closurecall this was read against
_applied = False


class _MemoCopy:
    """Stands for the ``copy`` module inside ``numba.core.inline_closurecall``:
    ``deepcopy`` shares one memo over the copies of one inlined function (the
    memo of the innermost :func:`_inline_ir` call running)."""

    def __init__(self):
        self.memo = None

    def deepcopy(self, x, memo=None):
        return copy.deepcopy(x, self.memo if memo is None and self.memo is not None else memo)

    def __getattr__(self, name):
        return getattr(copy, name)


def _loc_deepcopy(self, memo):
    return self


def applied() -> bool:
    """Whether :func:`apply` changed numba in this process."""
    return _applied


def apply() -> bool:
    """Apply the change once per process (see the module's docstring);
    returns whether it is in effect."""
    global _applied
    if _applied:
        return True
    if os.environ.get("SPACEARM_NUMBA_TUNE", "1").strip() == "0":
        return False
    if not numba.__version__.startswith(CHECKED):
        return False
    from numba.core import inline_closurecall as icc
    from numba.core import ir

    worker = getattr(icc, "InlineWorker", None)
    if (getattr(icc, "copy", None) is not copy or worker is None
            or not hasattr(worker, "inline_ir") or "__deepcopy__" in vars(ir.Loc)):
        return False
    shim = _MemoCopy()
    original = worker.inline_ir

    @functools.wraps(original)
    def _inline_ir(self, *args, **kwargs):
        outer, shim.memo = shim.memo, {}
        try:
            return original(self, *args, **kwargs)
        finally:
            shim.memo = outer

    worker.inline_ir = _inline_ir
    icc.copy = shim
    ir.Loc.__deepcopy__ = _loc_deepcopy
    _applied = True
    return True
