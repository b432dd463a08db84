"""The one numba decorator of the package.

``cache=True`` keeps compiled code on disk between processes;
``error_model="numpy"`` makes a float division by zero give inf/nan (caught
by the simulator's divergence check) instead of a Python exception, which
removes a branch from every division in the hot loop.
"""

from numba import njit

OPTIONS = {"cache": True, "error_model": "numpy"}


def jit(fn=None, **extra):
    """``numba.njit`` with the package's options; ``@jit`` or ``@jit(inline="always")``."""
    if fn is None:
        return lambda f: njit(**OPTIONS, **extra)(f)
    return njit(**OPTIONS)(fn)
