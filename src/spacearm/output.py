"""Writing a command's outputs: all at once or not at all, nothing lost, nothing left.

Every command that writes files goes through this module:

* ``with staged_output(out_dir) as stage:`` gives a fresh hidden folder; the
  command writes there, and the files are moved into ``out_dir`` only when the
  block finishes without error.  ``out_dir`` itself is created only then (by
  renaming the stage, when it did not exist).  Files already in ``out_dir``
  that the command does not produce are left alone; a same-name *regular
  file* is replaced; anything else at an output's path (a directory, a
  symbolic link, a device) is an error naming the path, and nothing is moved.
* :func:`write_file` writes one file (``tune --out FILE``) the same way:
  through a temporary file beside it, renamed into place.
* On an error or an interrupt (SIGINT, or SIGTERM once :func:`signals` is
  active) the stage is removed, a directory the command created is removed,
  and every child process started with :func:`start_child` is ended.
* :func:`safe_name` turns a name taken from an input (a scenario's ``name``)
  into a file name: no separators, no ``..``, no control characters, bounded
  length.
"""

from __future__ import annotations

import errno
import json
import os
import shutil
import signal
import stat
import subprocess
import sys
import tempfile
import threading
import time
import unicodedata
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path

from spacearm.validation import SpacearmError

STAGE_PREFIX = ".spacearm-stage-"
MAX_NAME_BYTES = 100  # a file name stem taken from an input, in UTF-8 bytes


class CommandFailed(SpacearmError):
    """Not the input's fault: the command could not finish (its cluster went
    away, its files could not be written).  One line, exit code 1."""

    exit_code = 1


class WriteFailed(CommandFailed):
    """The runs were made but their files could not be written (a full disk,
    an output directory that became read-only): nothing in ``--out`` changed."""


class DiskFull(WriteFailed):
    """A write failed for want of room (exit code 1)."""


FULL_ERRNOS = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EFBIG})
_FULL_TEXT = ("no space left on device", "file too large", "disk quota exceeded")


def is_full(exc: BaseException) -> bool:
    """Whether ``exc`` is a write that failed for want of room: ``ENOSPC``,
    ``EDQUOT``, or ``EFBIG`` past a file-size limit (``RLIMIT_FSIZE``)."""
    if not isinstance(exc, OSError):
        return False
    if exc.errno in FULL_ERRNOS:
        return True
    text = f"{exc.strerror or ''} {exc}".lower()   # pyarrow's errors carry no errno
    return any(t in text for t in _FULL_TEXT)


def full_cause(exc: OSError) -> str:
    """The cause in a few words: "no space left on device", "file too large"."""
    if exc.errno in FULL_ERRNOS:
        return os.strerror(exc.errno).lower()
    text = str(exc).lower()
    return next((t for t in _FULL_TEXT if t in text), "no space left on device")


class Interrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM received; ``signum`` says which."""

    def __init__(self, signum: int = signal.SIGINT):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


# -- signals: interrupts become exceptions, deferred while files are moved -----

# received: the last signal of the block; an exception raised inside a C
# callback (numba's compiler calls back into Python) is swallowed there, so
# staged_output checks this before moving anything into place
_SIGNALS = {"defer": 0, "pending": None, "received": None, "done": True, "compiling": 0}


def _on_signal(signum, frame):  # noqa: ARG001 - the signal module's signature
    _SIGNALS["received"] = signum
    if _SIGNALS["defer"] or _SIGNALS["compiling"]:
        _SIGNALS["pending"] = signum
        return
    raise Interrupted(signum)


def _guard_compilation() -> None:
    """Hold SIGINT/SIGTERM while numba compiles (or loads a kernel from its
    cache): while it holds its compiler lock, LLVM calls back into Python
    through llvmlite's ctypes callbacks (the object cache's hooks), and an
    exception raised there by the signal handler cannot propagate: ctypes
    swallows it and hands LLVM whatever the callback had not yet written (an
    unset buffer pointer, a size), which then crashes the process (the
    SIGSEGV after SIGTERM seen once in CI) or leaves llvmlite objects whose
    disposal fails at exit.  The signal is raised again when the lock is
    released; the watchdog still ends a compilation longer than ``GRACE``."""
    if _SIGNALS.get("guarded"):
        return
    from numba.core import event

    class Guard(event.Listener):
        def on_start(self, ev):
            _SIGNALS["compiling"] += 1

        def on_end(self, ev):
            _SIGNALS["compiling"] -= 1
            if (not _SIGNALS["compiling"] and not _SIGNALS["defer"]
                    and _SIGNALS["pending"] is not None and not _SIGNALS["done"]):
                signum, _SIGNALS["pending"] = _SIGNALS["pending"], None
                signal.raise_signal(signum)   # handled once this frame returns to Python

    event.register("numba:compiler_lock", Guard())   # for the life of the process
    _SIGNALS["guarded"] = True


def _unraisable(hook):
    def quiet(args):
        if not isinstance(args.exc_value, Interrupted):
            hook(args)
    return quiet


def check_interrupted() -> None:
    """Raise :class:`Interrupted` if a signal arrived whose exception was lost."""
    if _SIGNALS["received"] is not None:
        raise Interrupted(_SIGNALS["received"])


GRACE = 4.0  # [s] a command not ended by then after a signal is stuck in C code (or
#            compiling, where signals are held): the watchdog ends it, within the 5 s promised


def _watchdog(fd: int, prefix: str) -> None:
    """Read the signal numbers the C-level handler writes to the wakeup fd
    (it does so even while the main thread runs a long C call, such as an LLVM
    compilation, during which Python's handler cannot run, or whose Python
    callbacks swallow the exception the handler raises).  If the command has
    not ended ``GRACE`` seconds later, and is not moving files into place,
    clean up as the command would have (end the child processes, remove the
    stage folders: nothing was moved into place yet), print the command's one
    line and exit with 128 + the signal."""
    while True:
        try:
            data = os.read(fd, 1)
        except OSError:
            return
        if not data or data[0] == 0:  # the block ended
            return
        signum = data[0]
        t_end = time.monotonic() + GRACE
        while time.monotonic() < t_end or _SIGNALS["defer"]:
            if _SIGNALS["done"]:
                break
            time.sleep(0.02)
        else:
            for proc in list(_CHILDREN):
                try:
                    proc.kill()
                except OSError:
                    pass
            for stage in list(_STAGES):
                _remove_tree(stage)
            name = signal.Signals(signum).name if signum in signal.Signals._value2member_map_ \
                else str(signum)
            os.write(2, f"{prefix}: interrupted ({name})\n".encode())
            os._exit(128 + signum)


def _remove_tree(path: Path, attempts: int = 20) -> None:
    """Remove ``path`` although the main thread may still be writing in it
    (the watchdog runs beside it): a file created while the tree is removed
    makes the last rmdir fail, so the removal is repeated until it is gone."""
    for _ in range(attempts):
        shutil.rmtree(path, ignore_errors=True)
        if not os.path.lexists(path):
            return
        time.sleep(0.01)


@contextmanager
def signals(prefix: str = "spacearm") -> Iterator[None]:
    """SIGINT and SIGTERM raise :class:`Interrupted` in the block (so that every
    ``finally`` runs); the previous handlers are restored afterwards.  A
    watchdog thread ends the command within ``GRACE`` seconds of a signal even
    when the main thread is inside a long C call (``prefix`` starts its line)."""
    old = {}
    _guard_compilation()
    _SIGNALS["received"] = None
    _SIGNALS["pending"] = None
    _SIGNALS["done"] = False
    for s in (signal.SIGINT, signal.SIGTERM):
        try:
            old[s] = signal.signal(s, _on_signal)
        except ValueError:  # not the main thread: leave the handlers alone
            pass
    watch = None
    if old:
        r, w = os.pipe()
        os.set_blocking(w, False)
        try:
            old_fd = signal.set_wakeup_fd(w, warn_on_full_buffer=False)
        except ValueError:
            os.close(r)
            os.close(w)
        else:
            watch = (r, w, old_fd, threading.Thread(target=_watchdog, args=(r, prefix),
                                                    daemon=True))
            watch[3].start()
    hook, sys.unraisablehook = sys.unraisablehook, _unraisable(sys.unraisablehook)
    try:
        yield
    finally:
        _SIGNALS["done"] = True
        sys.unraisablehook = hook
        if watch is not None:
            r, w, old_fd, thread = watch
            signal.set_wakeup_fd(old_fd)
            try:
                os.write(w, b"\0")
            except OSError:
                pass
            thread.join(GRACE + 1.0)
            os.close(w)
            os.close(r)
        for s, h in old.items():
            signal.signal(s, h)
        _SIGNALS["received"] = None


@contextmanager
def deferred_signals() -> Iterator[None]:
    """Hold SIGINT/SIGTERM while files are moved or removed; raise
    :class:`Interrupted` when the block ends if one arrived."""
    _SIGNALS["defer"] += 1
    try:
        yield
    finally:
        _SIGNALS["defer"] -= 1
        if not _SIGNALS["defer"] and _SIGNALS["pending"] is not None:
            signum, _SIGNALS["pending"] = _SIGNALS["pending"], None
            raise Interrupted(signum)


# -- child processes -----------------------------------------------------------

_CHILDREN: list = []   # subprocess.Popen and Forked
_STAGES: set[Path] = set()   # stage folders of the running commands (for the watchdog)


def start_child(cmd: list[str], **kwargs) -> subprocess.Popen:
    """Start a helper process that :func:`end_children` (run on every exit of
    :func:`staged_output` and of the CLI) ends.  It runs in a session of its
    own, so a terminal's Ctrl-C reaches this process only, which then ends it."""
    proc = subprocess.Popen(cmd, start_new_session=True, **kwargs)
    _CHILDREN.append(proc)
    return proc


def exit_with_parent(parent: int | None = None, period: float = 0.5) -> None:
    """End this process when the one that started it (``parent``, the pid it
    passed; default: the current parent) is gone, even killed with SIGKILL,
    which leaves it no chance to end its children.  The pid is passed because
    a parent killed while this process still imports would otherwise go
    unnoticed: by then this process has been handed to another parent."""
    parent = os.getppid() if parent is None else parent

    def watch():
        while True:
            time.sleep(period)
            if os.getppid() != parent:
                os._exit(1)

    threading.Thread(target=watch, daemon=True).start()


class Forked:
    """A forked copy of this process, with the part of the
    :class:`subprocess.Popen` interface :func:`end_children` uses."""

    stdin = stdout = stderr = None

    def __init__(self, pid: int):
        self.pid = pid
        self.returncode: int | None = None

    def poll(self) -> int | None:
        if self.returncode is None:
            try:
                pid, status = os.waitpid(self.pid, os.WNOHANG)
            except ChildProcessError:
                self.returncode = -1
                return self.returncode
            if pid:
                self.returncode = os.waitstatus_to_exitcode(status)
        return self.returncode

    def wait(self, timeout: float | None = None) -> int:
        end = None if timeout is None else time.monotonic() + timeout
        while self.poll() is None:
            if end is not None and time.monotonic() > end:
                raise subprocess.TimeoutExpired(f"fork {self.pid}", timeout)
            time.sleep(0.01)
        return self.returncode

    def _signal(self, signum: int) -> None:
        if self.poll() is None:
            try:
                os.kill(self.pid, signum)
            except ProcessLookupError:
                pass

    def terminate(self) -> None:
        self._signal(signal.SIGTERM)

    def kill(self) -> None:
        self._signal(signal.SIGKILL)


def fork_child(work) -> Forked | None:
    """Run ``work()`` in a forked copy of this process (Linux only; None
    elsewhere: the caller does the work itself).  The copy shares the
    parent's data as it was at the fork, without pickling; it ends with
    ``os._exit`` (0 if ``work`` returned, 1 if it raised), so none of the
    parent's clean-up runs twice, leaves SIGINT to the parent (which ends it
    through :func:`end_children`), and ends by itself if the parent dies."""
    if not sys.platform.startswith("linux"):
        return None
    parent = os.getpid()
    sys.stdout.flush()
    sys.stderr.flush()
    pid = os.fork()
    if pid:
        child = Forked(pid)
        _CHILDREN.append(child)
        return child
    code = 1
    try:   # the child: the parent's handlers and watchdog thread are not its own
        signal.set_wakeup_fd(-1)
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        exit_with_parent(parent)
        work()
        code = 0
    except BaseException:  # noqa: BLE001 - the parent redoes the work
        code = 1
    finally:
        os._exit(code)


def end_children(timeout: float = 5.0) -> None:
    """Terminate (then kill) every child still running, and reap it."""
    while _CHILDREN:
        proc = _CHILDREN.pop()
        if proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(timeout)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        for stream in (proc.stdin, proc.stdout, proc.stderr):
            if stream is not None:
                stream.close()


# -- names and paths -----------------------------------------------------------

def safe_name(text: str, default: str = "scenario") -> str:
    """``text`` as a file name stem: path separators, control and other
    unprintable characters and white space become ``_``, leading dots are
    dropped (no ``..``, no hidden file), at most :data:`MAX_NAME_BYTES` bytes
    of UTF-8; ``default`` when nothing is left."""
    text = unicodedata.normalize("NFC", str(text))
    chars = []
    for ch in text:
        cat = unicodedata.category(ch)
        bad = ch in "/\\:" or cat[0] in "CZ"  # control, format, surrogate, separators
        chars.append("_" if bad else ch)
    name = "".join(chars)
    while ".." in name:
        name = name.replace("..", ".")
    encoded = name.encode("utf-8")[:MAX_NAME_BYTES]
    name = encoded.decode("utf-8", errors="ignore").strip("._ ")
    return name or default


def _describe(path: Path) -> str:
    st = path.lstat()
    if stat.S_ISLNK(st.st_mode):
        return "a symbolic link"
    if stat.S_ISDIR(st.st_mode):
        return "a directory"
    return "not a regular file"


def _check_target(path: Path, option: str) -> None:
    """An output path may be absent or a regular file (replaced); anything
    else is refused, naming it."""
    try:
        st = path.lstat()
    except FileNotFoundError:
        return
    except OSError as exc:
        raise SpacearmError(f"{option}: cannot use {path} ({exc.strerror})") from None
    if not stat.S_ISREG(st.st_mode):
        raise SpacearmError(f"{option}: {path} is {_describe(path)}; an output of this "
                            "command has that name (only regular files are replaced)")


def _existing_ancestor(path: Path) -> Path:
    p = path.absolute()
    while not p.exists():
        p = p.parent
    return p


def check_out_dir(out_dir: str | Path, files: Iterable[str] = (),
                  option: str = "--out") -> Path:
    """``--out`` as a directory path, checked before any work: not empty, not an
    existing file, no path component that is a file, a writable place to
    create it, and none of ``files`` (the outputs known in advance) at a path
    that holds something other than a regular file."""
    text = str(out_dir)
    if not text.strip():
        raise SpacearmError(f"{option}: expected a directory path, got {text!r}")
    if "\x00" in text:
        raise SpacearmError(f"{option}: a path cannot contain a NUL character")
    out = Path(out_dir)
    try:
        if out.exists() and not out.is_dir():
            raise SpacearmError(f"{option}: {out} exists and is not a directory")
        anchor = _existing_ancestor(out)
        if not anchor.is_dir():
            raise SpacearmError(f"{option}: {anchor} is not a directory")
        if not os.access(anchor, os.W_OK | os.X_OK):
            raise SpacearmError(f"{option}: {anchor} is not writable")
        for name in (out.absolute().relative_to(anchor).parts if anchor != out.absolute()
                     else ()):
            if len(name.encode("utf-8", "surrogateescape")) > 255:
                raise SpacearmError(f"{option}: a path component is longer than 255 bytes")
    except OSError as exc:
        raise SpacearmError(f"{option}: cannot use {text!r} ({exc.strerror})") from None
    if out.is_dir():
        for name in files:
            _check_target(out / name, option)
    return out


@contextmanager
def staged_output(out_dir: str | Path, files: Iterable[str] = (),
                  option: str = "--out") -> Iterator[Path]:
    """A stage folder whose contents appear in ``out_dir`` when the block ends
    without error; see the module's docstring for the rules."""
    out = check_out_dir(out_dir, files, option)
    existed = out.is_dir()
    anchor = out if existed else _existing_ancestor(out)
    stage = None
    try:
        # made and registered with signals held: a signal between the folder's
        # creation and its registration left it behind (seen once in 3 runs
        # of the interrupt tests under load); held, it is raised at the end of
        # this block, where the ``finally`` below removes the folder
        with deferred_signals():
            try:
                stage = Path(tempfile.mkdtemp(prefix=STAGE_PREFIX, dir=anchor))
            except OSError as exc:
                raise SpacearmError(f"{option}: cannot write in {anchor} "
                                    f"({exc.strerror})") from None
            _STAGES.add(stage)
        try:
            yield stage
        except OSError as exc:
            if not is_full(exc):
                raise
            raise DiskFull(f"{option}: {full_cause(exc)} while writing the outputs "
                           f"(in {anchor}); nothing was written to {out} and the staging "
                           "folder was removed") from None
        check_interrupted()
        with deferred_signals():
            if existed:
                _move_into(stage, out, option)
            else:
                _rename_into_place(stage, out, anchor, option)
    finally:
        with deferred_signals():
            end_children()
            if stage is not None:
                shutil.rmtree(stage, ignore_errors=True)
                _STAGES.discard(stage)


BACKUP_PREFIX = ".spacearm-old-"


def _move_into(stage: Path, out: Path, option: str) -> None:
    """Every staged file into ``out``, all or none: a same-name file is first
    kept as a hard link in the stage, so that a move that fails half-way (an
    ``out`` that became read-only, a full disk) puts back every file it had
    replaced and removes every one it had added, before the one-line error."""
    items = sorted(stage.iterdir())
    for item in items:  # check everything before moving anything
        _check_target(out / item.name, option)
        if item.is_dir():
            raise AssertionError(f"a command staged a directory ({item.name})")
    # (target, its old file's link; None: there was none; False: not kept)
    done: list[tuple[Path, Path | None | bool]] = []
    try:
        for item in items:
            target = out / item.name
            old: Path | None | bool = None
            if os.path.lexists(target):
                old = stage / f"{BACKUP_PREFIX}{item.name}"
                try:
                    os.link(target, old, follow_symlinks=False)
                except OSError as exc:
                    if exc.errno not in (errno.EPERM, errno.EOPNOTSUPP, errno.EMLINK):
                        raise
                    old = False   # a filesystem without hard links: not restorable
            os.replace(item, target)
            done.append((target, old))
    except OSError as exc:
        lost = []
        for target, old in reversed(done):   # undo, newest first
            try:
                if old is None:
                    os.unlink(target)
                elif old is False:
                    lost.append(target.name)
                else:
                    os.replace(old, target)
            except OSError:
                lost.append(target.name)
        why = full_cause(exc) if is_full(exc) else (exc.strerror or str(exc))
        cls = DiskFull if is_full(exc) else WriteFailed
        state = (f"{out} is as it was" if not lost else
                 f"could not restore {', '.join(lost)} in {out}")
        raise cls(f"{option}: cannot write {out} ({why}) after the runs; {state}") from None


def _rename_into_place(stage: Path, out: Path, anchor: Path, option: str) -> None:
    """Create the missing parents of ``out`` and rename the stage to it; on a
    failure remove the parents created."""
    created = []
    parent = out.absolute().parent
    missing = []
    while parent != anchor and not parent.exists():
        missing.append(parent)
        parent = parent.parent
    try:
        for p in reversed(missing):
            p.mkdir()
            created.append(p)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(stage, 0o777 & ~umask)
        os.rename(stage, out)
    except OSError as exc:
        for p in reversed(created):
            try:
                p.rmdir()
            except OSError:
                pass
        cls = DiskFull if is_full(exc) else WriteFailed
        raise cls(f"{option}: cannot create {out} ({exc.strerror}) after the runs; nothing "
                  "was written") from None


def check_out_file(out: Path, option: str = "--out", suffix: str | None = None) -> Path:
    """An output file path, checked before a long run: the suffix, an existing
    writable directory, nothing but a regular file at the path."""
    text = str(out)
    if not text.strip() or "\x00" in text:
        raise SpacearmError(f"{option}: expected a file name, got {text!r}")
    if suffix and out.suffix != suffix:
        raise SpacearmError(f"{option}: expected a {suffix} file name, got {text!r}")
    if len(out.name.encode("utf-8", "surrogateescape")) > 255:
        raise SpacearmError(f"{option}: the file name is longer than 255 bytes")
    try:
        if out.is_dir():
            raise SpacearmError(f"{option}: {out} is a directory; expected a file name")
        parent = out.parent
        if not parent.exists():
            raise SpacearmError(f"{option}: directory {parent} does not exist")
        if not parent.is_dir():
            raise SpacearmError(f"{option}: {parent} is not a directory")
        if not os.access(parent, os.W_OK | os.X_OK):
            raise SpacearmError(f"{option}: directory {parent} is not writable")
    except OSError as exc:
        raise SpacearmError(f"{option}: cannot use {text!r} ({exc.strerror})") from None
    _check_target(out, option)
    return out


def write_file(out: Path, text: str, option: str = "--out") -> None:
    """Write ``text`` to ``out`` through a temporary file beside it, renamed
    into place (``out`` is either the new file or untouched)."""
    check_out_file(out, option)
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{out.name[:40]}.", suffix=".tmp", dir=out.parent)
    except OSError as exc:
        raise SpacearmError(f"{option}: cannot write in {out.parent} ({exc.strerror})") from None
    try:
        check_interrupted()
        with deferred_signals():
            with os.fdopen(fd, "w", encoding="utf-8") as fh:
                fh.write(text)
            umask = os.umask(0)
            os.umask(umask)
            os.chmod(tmp, 0o666 & ~umask)
            os.replace(tmp, out)
    except OSError as exc:
        raise SpacearmError(f"{option}: cannot write {out} ({exc.strerror})") from None
    finally:
        Path(tmp).unlink(missing_ok=True)


def jsonable(data):
    """``data`` with numpy scalars/arrays as Python numbers and NaN/inf as None
    (JSON has no NaN)."""
    import math

    import numpy as np

    if isinstance(data, dict):
        return {str(k): jsonable(v) for k, v in data.items()}
    if isinstance(data, (list, tuple)):
        return [jsonable(v) for v in data]
    if isinstance(data, np.ndarray):
        return jsonable(data.tolist())
    if isinstance(data, np.generic):
        data = data.item()
    if isinstance(data, float) and not math.isfinite(data):
        return None
    return data


def write_json(path: Path, data) -> None:
    path.write_text(json.dumps(jsonable(data), indent=2, allow_nan=False) + "\n")


def add_out_argument(parser, default: str) -> None:
    """The ``--out DIR`` option every command that writes a folder takes."""
    parser.add_argument(
        "--out", default=default, metavar="DIR",
        help="output directory, created (with its parents) only when the results are "
             "complete; existing regular files of the same names are replaced, anything "
             "else in it is left alone; default: ./%(default)s")
