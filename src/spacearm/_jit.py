"""The one numba decorator of the package.

``cache=True`` keeps compiled code on disk between processes;
``error_model="numpy"`` makes a float division by zero give inf/nan (caught
by the simulator's divergence check) instead of a Python exception, which
removes a branch from every division in the hot loop.
"""

from numba import njit, types
from numba.core.errors import TypingError

OPTIONS = {"cache": True, "error_model": "numpy"}


def jit(fn=None, *, nrt: bool = True, **extra):
    """``numba.njit`` with the package's options; ``@jit``, ``@jit(inline="always")``
    or ``@jit(nrt=False)``.

    ``nrt=False`` (numba's ``_nrt`` option) compiles a function without
    numba's reference counting: for the algorithms of the hot loop, which
    only read and write the arrays they are given (no allocation, no array
    returned).  A call of a reference-counted function increments and
    decrements the count of each array argument, with atomic instructions:
    for the planar ABA of a two-link arm, 13 of them, 28 % of its time.
    """
    options = {**OPTIONS, **extra} if nrt else {**OPTIONS, **extra, "_nrt": False}
    if fn is None:
        return lambda f: njit(**options)(f)
    return njit(**options)(fn)


def literal_code(code, what: str) -> int:
    """The value of an integer code known at compile time, inside an
    ``@overload``: the kernels' codes are closure constants, typed as integer
    literals, so a dispatch on them compiles the chosen branch only (branches
    on a runtime code would all be typed and compiled, and slow the loop)."""
    if not isinstance(code, types.IntegerLiteral):
        raise TypingError(f"{what}: the code must be a compile-time constant, got {code}")
    return code.literal_value
