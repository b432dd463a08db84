"""The one numba decorator of the package.

``cache=True`` keeps compiled code on disk between processes;
``error_model="numpy"`` makes a float division by zero give inf/nan (caught
by the simulator's divergence check) instead of a Python exception, which
removes a branch from every division in the hot loop.
"""

import hashlib
from functools import cache
from pathlib import Path

from numba import njit, types
from numba.core import cgutils
from numba.core.errors import TypingError
from numba.core.imputils import impl_ret_borrowed
from numba.extending import intrinsic
from numba.np.arrayobj import make_array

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


def shared(fn, *codes):
    """Compile ``fn``, a closure over compile-time codes, as a function of its
    own that every caller inlines at the LLVM level (numba's
    ``forceinline``), without reference counting.

    numba types and lowers it once; each kernel that calls it links its
    code and inlines it, so it runs as fast as code written into the caller.
    A function inlined at numba's level (``inline="always"``) is instead typed
    and lowered again in every caller: the controller steps, the models and
    the control period, the same in every kernel, were most of a cold compile.
    ``codes`` name its cache index (:func:`unique_cache_name`).  numba
    passes ``forceinline`` on to the functions it calls that do not set it:
    the small closed forms then inline too, while the tree algorithms
    (``spatial``, ``planar``: ABA inside RK4, RNEA, CRBA) set
    ``forceinline=False``, since forcing all of them into one function made
    LLVM's work on the servicer's kernel 8 s longer (58.0 against 49.8 s).
    """
    return jit(unique_cache_name(fn, *codes), nrt=False, forceinline=True)


def unique_cache_name(fn, *codes):
    """Give a closure its own name, hence its own numba cache index file.

    Closures made by one factory share a qualified name, so numba keeps all of
    them in one index; two processes compiling different combinations at once
    (``spacearm reproduce`` does) would then race on it and could map one
    combination's entry to another's code.  One index per combination removes
    the race; entries of the same combination are identical code.
    """
    fn.__qualname__ = f"{fn.__qualname__}_{'_'.join(str(c) for c in codes)}"
    return fn


# the source files of compiled code registered from anywhere (a controller
# defined in a user's file): the registries add them (:func:`track`), so that
# this ground-floor module imports nothing above it
_TRACKED: list[tuple[str, str]] = []


def track(name: str, path) -> None:
    """Add a compiled function's name and source file to :func:`source_version`
    (``controllers.registry.register`` calls it for every step function)."""
    _TRACKED.append((str(name), str(path)))


def source_version() -> int:
    """A hash of the sources the kernels are compiled from.

    numba's on-disk cache checks only the file of the cached function, not the
    files of the functions it calls (and inlines): a changed controller would
    run stale code.  The compiled closures capture this hash as a constant
    (:func:`version`), and numba keys a closure's cache entry on its
    constants, so any source change compiles afresh.  It covers the package's
    compiled files, the files of the layouts and codes the kernels read, and
    the source of every tracked function (:func:`track`), wherever it lives.
    """
    h = hashlib.sha1()
    root = Path(__file__).resolve().parent
    paths = [root / "_jit.py", root / "layout.py", root / "disturbances.py",
             *(root / "simulation" / f for f in ("kernel.py", "hardware.py", "status.py")),
             root / "models" / "_generated.py", root / "models" / "spatial.py",
             root / "models" / "planar.py", *(root / "models" / "backends").glob("*.py"),
             *(root / "controllers").glob("*.py")]
    for path in sorted(paths):
        h.update(path.relative_to(root).as_posix().encode())
        h.update(path.read_bytes())
    for name, path in _TRACKED:
        h.update(name.encode())
        h.update(Path(path).read_bytes())
    return int(h.hexdigest()[:15], 16)


@cache
def _version(n_tracked: int) -> int:
    return source_version()


def version() -> int:
    """:func:`source_version`, computed once per set of tracked functions."""
    return _version(len(_TRACKED))


@intrinsic
def view(typingctx, a, shape):
    """``a.reshape(shape)`` for a C-contiguous 1-D array whose size is the
    shape's product, as a view made in place: numba's ``reshape`` calls a
    helper of its runtime library that checks whether a copy is needed (about
    12 ns, more than the arithmetic of a two-link model's terms), where the
    strides of a contiguous array follow from the shape.  Compiled code only;
    the size is the caller's to get right (it is by construction: a named
    region of a packed work vector)."""
    if not (isinstance(a, types.Array) and a.ndim == 1 and a.layout == "C"
            and isinstance(shape, types.BaseTuple)
            and all(isinstance(d, types.Integer) for d in shape)):
        return None
    out = a.copy(ndim=len(shape), layout="C")

    def codegen(context, builder, signature, args):
        src = make_array(signature.args[0])(context, builder, args[0])
        dst = make_array(out)(context, builder)
        dims = [context.cast(builder, d, t, types.intp)
                for d, t in zip(cgutils.unpack_tuple(builder, args[1], len(shape)), shape)]
        strides = [src.itemsize]
        for d in reversed(dims[1:]):
            strides.insert(0, builder.mul(strides[0], d))
        context.populate_array(dst, data=src.data, shape=dims, strides=strides,
                               itemsize=src.itemsize, meminfo=src.meminfo, parent=src.parent)
        return impl_ret_borrowed(context, builder, out, dst._getvalue())

    return out(a, shape), codegen
