"""The one numba decorator of the package.

``cache=True`` keeps compiled code on disk between processes;
``error_model="numpy"`` makes a float division by zero give inf/nan (caught
by the simulator's divergence check) instead of a Python exception, which
removes a branch from every division in the hot loop.
"""

from numba import njit, types
from numba.core.errors import TypingError

OPTIONS = {"cache": True, "error_model": "numpy"}


def jit(fn=None, **extra):
    """``numba.njit`` with the package's options; ``@jit`` or ``@jit(inline="always")``."""
    if fn is None:
        return lambda f: njit(**OPTIONS, **extra)(f)
    return njit(**OPTIONS)(fn)


def literal_code(code, what: str) -> int:
    """The value of an integer code known at compile time, inside an
    ``@overload``: the kernels' codes are closure constants, typed as integer
    literals, so a dispatch on them compiles the chosen branch only (branches
    on a runtime code would all be typed and compiled, and slow the loop)."""
    if not isinstance(code, types.IntegerLiteral):
        raise TypingError(f"{what}: the code must be a compile-time constant, got {code}")
    return code.literal_value
