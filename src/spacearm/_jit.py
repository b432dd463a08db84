"""The one numba decorator of the package.

``cache=True`` keeps compiled code on disk between processes;
``error_model="numpy"`` makes a float division by zero give inf/nan (caught
by the simulator's divergence check) instead of a Python exception, which
removes a branch from every division in the hot loop.
"""

import hashlib
import os
import time
from functools import cache
from pathlib import Path

from llvmlite import ir
from numba import njit, types
from numba.core import cgutils
from numba.core.errors import TypingError
from numba.core.imputils import impl_ret_borrowed
from numba.extending import intrinsic
from numba.np.arrayobj import make_array

from spacearm import _numba_tune

_numba_tune.apply()   # numba's inlining copies its IR in one go (_numba_tune)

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
    paths = [root / "_jit.py", root / "_numba_tune.py", root / "_fastmath.py",
             root / "layout.py", root / "disturbances.py",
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


# ------------------------------------------------------------ linked by a slot

class Linked:
    """A compiled function that other compiled functions call through a
    pointer slot instead of linking its code.

    numba links the machine code of every function a compiled function calls
    into its own library, and LLVM optimises and generates code for all of it
    again: a tree's RK4 (ABA at four stages) and its joint-space model (RNEA,
    CRBA) were optimised and code-generated once per layer of every kernel
    (the model, the controller step, the control period, the sample loop, the
    kernel), most of a URDF robot's cold compile.  A :class:`Linked`
    function is compiled once, for one signature (``argtypes``, numba
    types), cached on disk like any other; its callers (:meth:`call`, an
    ``@intrinsic``) load its address from a slot, a process-wide symbol that
    numba's linker resolves in compiled and in cached code alike, and LLVM
    sees a call, not a body.  The call itself costs what a call of a
    function that is not inlined costs (these are).

    :meth:`ready` compiles (or loads) the function and fills the slot; the
    typing of a call does it, and so must anything that runs compiled code
    loaded from the cache (the kernels' factories, the backends' packing).
    Until then the slot holds numba's ``nrt_unresolved_abort``: a call
    raises RuntimeError, it does not crash.

    :meth:`start` compiles it in a forked copy of the process instead, which
    writes numba's disk cache while this process compiles something else (the
    kernel that calls it: its typing does not wait for a function being
    compiled elsewhere); :meth:`ready` then waits for the copy and loads the
    function from the cache (or compiles it, should the copy have failed).
    """

    def __init__(self, fn, argtypes, name: str):
        import ctypes

        import llvmlite.binding as ll

        self.fn = fn
        self.argtypes = tuple(argtypes)
        digest = hashlib.sha1(repr(self.argtypes).encode()).hexdigest()[:12]
        self.symbol = f"spacearm.linked.{name}.{digest}"
        self._slot = ctypes.c_void_p(0)
        self._filled = False
        ll.add_symbol(self.symbol, ctypes.addressof(self._slot))
        self._default()

    def _default(self):
        from numba.core.registry import cpu_target
        from numba.core.runtime import rtsys

        rtsys.initialize(cpu_target.target_context)
        self._slot.value = rtsys.library.get_pointer_to_function("nrt_unresolved_abort")

    @property
    def pending(self) -> bool:
        """Whether a forked copy is compiling it (:meth:`start`)."""
        return compiling_away(self.fn, self.argtypes)

    def _fill(self):
        cres = self.fn.overloads[self.argtypes]
        self._slot.value = cres.library.get_pointer_to_function(cres.fndesc.mangled_name)
        self._filled = True
        return self

    def load(self) -> bool:
        """Fill the slot from numba's disk cache only (no compile): whether
        it is filled."""
        if not self._filled and not self.pending and load_cached(self.fn, self.argtypes):
            self._fill()
        return self._filled

    def start(self, fork) -> bool:
        """Compile it in a forked copy of this process (:func:`compile_away`),
        unless it is filled or being compiled already; whether a copy was
        started."""
        return not self._filled and compile_away(self.fn, self.argtypes, fork)

    def ready(self):
        """Compile or load the function; put its address in the slot.  If a
        forked copy compiles it (:meth:`start`), wait for it first and load
        what it wrote to the cache."""
        if self._filled:
            return self
        join_away(self.fn, self.argtypes)
        self.fn.compile(self.argtypes)
        return self._fill()


# ------------------------------------------------- compiled in a forked copy

# (dispatcher, argtypes) -> the forked copy of this process compiling it
_AWAY: dict = {}


def compile_away(fn, argtypes, fork) -> bool:
    """Compile the dispatcher ``fn`` for ``argtypes`` in a forked copy of this
    process, ``fork(work)`` (:func:`spacearm.output.fork_child`: the copy
    ignores SIGINT and ends with this process), which writes numba's disk
    cache while this process compiles something else; :func:`join_away`
    waits for it, and ``fn.compile`` then loads its work from the cache.
    Whether a copy was started (not if one runs already, if ``fn`` is
    compiled, or if ``fork`` returns None).

    The copy is forked while holding numba's compiler lock, so that no other
    thread of this process is inside numba's compiler (whose locks the copy
    would inherit held).  It says nothing on stderr (the compile notice is
    this process's)."""
    argtypes = tuple(argtypes)
    from numba.core.compiler_lock import global_compiler_lock

    def work():
        os.environ["SPACEARM_COMPILE_NOTICE"] = "0"
        fn.compile(argtypes)

    with global_compiler_lock:   # also makes the check and the fork one step for threads
        if (fn, argtypes) in _AWAY or argtypes in fn.overloads:
            return False
        child = fork(work)
        if child is None:
            return False
        _AWAY[(fn, argtypes)] = child
    return True


class _Turn:
    """Function ``i`` of a forked copy compiling several in turn
    (:func:`compile_away_in_turn`), and their shared state: per function
    WAITING, COMPILING (the copy), TAKEN (back by this process, which
    compiles it itself) or DONE (in the disk cache, or failed: this process
    then compiles it)."""

    WAITING, COMPILING, TAKEN, DONE = 0, 1, 2, 3

    def __init__(self, shared, i: int):
        self.shared, self.i = shared, i   # shared: [state bytes, lock, child]

    def _claim(self, to: int) -> bool:
        state, lock, _ = self.shared
        if not lock.acquire(timeout=2.0):   # a copy killed inside: take everything back
            return to == self.TAKEN
        try:
            if state[self.i] != self.WAITING:
                return False
            state[self.i] = to
            return True
        finally:
            lock.release()

    def take_back(self) -> bool:
        """Whether this process takes it back (the copy had not started it)."""
        return self._claim(self.TAKEN)

    def wait(self) -> None:
        state, _, child = self.shared
        while state[self.i] != self.DONE and child.poll() is None:
            time.sleep(0.02)


def compile_away_in_turn(items, fork) -> bool:
    """:func:`compile_away` for several ``(fn, argtypes)`` in one forked copy,
    one after the other in the order given (a copy each would share a free
    core between them and finish them all late).  :func:`compiling_away` of
    one that the copy has not started takes it back (this process compiles
    it, beside the copy's work on another); :func:`join_away` of one it
    compiles waits for that one only.  Those compiled, or compiling
    elsewhere already, are left out; whether a copy was started."""
    import mmap
    import multiprocessing

    from numba.core.compiler_lock import global_compiler_lock

    with global_compiler_lock:
        todo = [(fn, tuple(a)) for fn, a in items
                if (fn, tuple(a)) not in _AWAY and tuple(a) not in fn.overloads]
        if not todo:
            return False
        state = mmap.mmap(-1, len(todo))   # anonymous and shared with the copy
        lock = multiprocessing.get_context("fork").Lock()
        shared = [state, lock, None]   # the child, once forked
        turns = [_Turn(shared, i) for i in range(len(todo))]

        def work():
            os.environ["SPACEARM_COMPILE_NOTICE"] = "0"
            _AWAY.clear()   # the parent's copies are not this one's to wait for
            for turn, (fn, argtypes) in zip(turns, todo):
                if turn._claim(_Turn.COMPILING):
                    try:
                        fn.compile(argtypes)
                    finally:
                        state[turn.i] = _Turn.DONE

        child = fork(work)
        if child is None:
            return False
        shared[2] = child
        for turn, key in zip(turns, todo):
            _AWAY[key] = turn
    return True


def any_away() -> bool:
    """Whether a forked copy compiles anything for this process.  A copy
    compiling in turn that has ended is reaped and forgotten here (what it
    compiled is in the disk cache; what it did not, this process compiles):
    no kernel it was given need be asked for."""
    for key, entry in list(_AWAY.items()):
        if isinstance(entry, _Turn) and entry.shared[2].poll() is not None:
            _AWAY.pop(key, None)   # (another thread may have taken it meanwhile)
    return bool(_AWAY)


class _Away:
    """A call whose function a forked copy compiles (:func:`chosen_call`)."""

    def __init__(self, fn, argtypes):
        self.fn, self.argtypes = fn, argtypes


def compiling_away(fn, argtypes) -> bool:
    """Whether a forked copy compiles ``fn`` for ``argtypes`` (:func:`compile_away`);
    one that a copy compiling in turn has not started is taken back (False)."""
    key = (fn, tuple(argtypes))
    entry = _AWAY.get(key)
    if isinstance(entry, _Turn) and entry.take_back():
        _AWAY.pop(key, None)
        return False
    return entry is not None


def join_away(fn, argtypes) -> None:
    """Wait for the forked copy compiling ``fn`` for ``argtypes``, if any.  An
    interrupt (Ctrl-C) while waiting kills the copy (which ignores SIGINT)
    and goes on; a copy that failed leaves the compile to this process."""
    child = _AWAY.pop((fn, tuple(argtypes)), None)
    if child is None:
        return
    if isinstance(child, _Turn):
        if child.take_back():
            return
        turn, child = child, child.shared[2]
    else:
        turn = None
    try:
        if turn is not None:   # that one only: the copy goes on with the others
            turn.wait()
        else:
            child.wait()
    except BaseException:   # interrupted: the copy must not outlive the wait
        child.kill()
        child.wait()
        raise


def load_cached(fn, argtypes) -> bool:
    """Load ``fn`` (a dispatcher) for ``argtypes`` from numba's disk cache,
    never compiling: whether it is in memory now.  What ``Dispatcher.compile``
    does before it compiles (numba 0.6x); False where the dispatcher has no
    such cache."""
    from numba.core.compiler_lock import global_compiler_lock

    argtypes = tuple(argtypes)
    if argtypes in fn.overloads:
        return True
    cache_ = getattr(fn, "_cache", None)
    if cache_ is None or not hasattr(cache_, "load_overload"):
        return False
    with global_compiler_lock:
        cres = cache_.load_overload(argtypes, fn.targetctx)
        if cres is None:
            return False
        if hasattr(fn, "_cache_hits"):
            fn._cache_hits[argtypes] += 1
        if not cres.objectmode:
            fn.targetctx.insert_user_function(cres.entry_point, cres.fndesc, [cres.library])
        fn.add_overload(cres)
    return True


def linked_call(linked: Linked):
    """An ``@intrinsic`` calling ``linked`` through its slot (compiled code
    only; the arguments must have the types ``linked.argtypes``)."""
    from llvmlite import ir
    from numba.core import cgutils
    from numba.extending import intrinsic

    def typer(typingctx, args):
        got = tuple(types.unliteral(a) for a in args)
        if got != linked.argtypes:
            raise TypingError(f"{linked.symbol}: compiled for {linked.argtypes}, called with {got}")
        if not linked.pending:   # else a forked copy compiles it, and ready() waits
            linked.ready()
        return types.void(*linked.argtypes)

    def codegen(context, builder, sig, args):
        fnty = context.call_conv.get_function_type(types.void, linked.argtypes)
        mod = builder.module
        try:
            slot = mod.get_global(linked.symbol)
        except KeyError:
            slot = ir.GlobalVariable(mod, ir.IntType(8).as_pointer(), name=linked.symbol)
            slot.linkage = "external"
        fn = builder.bitcast(builder.load(slot), fnty.as_pointer())
        status, _ = context.call_conv.call_function(builder, fn, types.void, linked.argtypes,
                                                    args)
        with cgutils.if_unlikely(builder, status.is_error):
            context.call_conv.return_status_propagate(builder, status)
        return context.get_dummy_value()

    n = len(linked.argtypes)
    names = ", ".join(f"a{i}" for i in range(n))
    ns = {}
    exec(f"def call(typingctx, {names}):\n    return typer(typingctx, ({names},)), codegen\n",
         {"typer": typer, "codegen": codegen}, ns)
    # the typer returns (signature, codegen) as numba's intrinsic protocol wants
    return intrinsic(ns["call"])


def chosen_call(choose, n_args: int, n_codes: int):
    """An ``@intrinsic`` of ``n_args`` arguments that calls the compiled
    function ``choose(*types)`` picks when the call is typed, with the
    arguments after the first ``n_codes`` (compile-time codes, dropped).
    A function that a forked copy compiles (:func:`compile_away`; it must
    return nothing) is typed without waiting for it, and its code is awaited
    and loaded from the disk cache when the call is lowered: the caller's
    typing (and the compiles it starts) runs beside the copy.

    What numba does for a call of a dispatcher, without the overload that
    would otherwise pick it: numba compiles an ``@overload``'s implementation
    as a function of its own (optimised and code-generated with everything
    it calls) even when the call is inlined, so every such dispatch layer
    was a second or more of every cold kernel compile.
    """
    from numba.extending import intrinsic

    def typer(typingctx, args):
        fn = choose(*args)
        argtypes = tuple(types.unliteral(a) for a in args[n_codes:])
        if compiling_away(fn, argtypes):   # typed now (it returns nothing), awaited when lowered
            chosen[tuple(args)] = _Away(fn, argtypes)
            return types.none(*args)
        fn.compile(argtypes)
        cres = fn.overloads[argtypes]
        chosen[tuple(args)] = cres
        return cres.signature.return_type(*args)

    def codegen(context, builder, sig, args):
        cres = chosen[tuple(sig.args)]
        if isinstance(cres, _Away):   # compiled in a forked copy: in the disk cache now
            fn, argtypes = cres.fn, cres.argtypes
            join_away(fn, argtypes)
            fn.compile(argtypes)
            cres = fn.overloads[argtypes]
            if cres.signature.return_type != sig.return_type:
                raise TypingError(f"{fn.py_func.__qualname__}: returns "
                                  f"{cres.signature.return_type}, typed as {sig.return_type}")
        context.active_code_library.add_linking_library(cres.library)
        vals = [context.cast(builder, v, fr, to) for v, fr, to in
                zip(args[n_codes:], sig.args[n_codes:], cres.signature.args)]
        return context.call_internal(builder, cres.fndesc, cres.signature, vals)

    chosen = {}
    names = ", ".join(f"a{i}" for i in range(n_args))
    ns = {}
    exec(f"def call(typingctx, {names}):\n    return typer(typingctx, ({names},)), codegen\n",
         {"typer": typer, "codegen": codegen}, ns)
    return intrinsic(ns["call"])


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


@intrinsic
def prefetch(typingctx, a, start, stop):
    """Ask the processor to bring ``a[start:stop]`` (a C-contiguous 1-D array) into
    its caches, one hint per 64-byte line (LLVM's ``llvm.prefetch``: a read, to the
    second level and beyond, leaving the first to the work at hand).  Nothing is
    read or written and no result depends on it (a hint never faults).  For a loop
    over many environments whose data no cache holds: the next one's lines arrive
    while the current one computes.  Compiled code only."""
    if not (isinstance(a, types.Array) and a.ndim == 1 and a.layout == "C"
            and isinstance(start, types.Integer) and isinstance(stop, types.Integer)):
        return None

    def codegen(context, builder, signature, args):
        ary = make_array(signature.args[0])(context, builder, args[0])
        lo = context.cast(builder, args[1], signature.args[1], types.intp)
        hi = context.cast(builder, args[2], signature.args[2], types.intp)
        i8p = ir.IntType(8).as_pointer()
        i32 = ir.IntType(32)
        fn = cgutils.get_or_insert_function(
            builder.module, ir.FunctionType(ir.VoidType(), [i8p, i32, i32, i32]),
            "llvm.prefetch.p0i8")
        base = builder.bitcast(ary.data, i8p)
        item = ary.itemsize
        start_b = builder.mul(lo, item)
        stop_b = builder.mul(hi, item)
        with cgutils.for_range_slice(builder, start_b, stop_b, ir.Constant(lo.type, 64),
                                     intp=lo.type) as (off, _):
            builder.call(fn, [builder.gep(base, [off]), ir.Constant(i32, 0),
                              ir.Constant(i32, 2), ir.Constant(i32, 1)])
        return context.get_dummy_value()

    return types.none(a, start, stop), codegen
