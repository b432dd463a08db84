"""Where the chunks run: this process (``local``) or a Dask cluster (``dask``).

Both run the same task, :func:`spacearm.campaign.runner.run_chunk`, and hand
each finished chunk to ``done(start, stop, table)`` in this process, which
writes it at once.  The values of a sample depend only on (seed, index), and
each run of a batch is computed on its own, so the rows are bitwise the same
whatever the backend, the number of workers or the chunk size.

* ``local``: the chunks one after another, each through the compiled batch
  kernel on all cores, the Python work of one batch (metrics, the next
  chunk's scenarios, writing) overlapping the kernel of the next
  (:func:`spacearm.campaign.runner.run_chunks`).  The capture kinds' chunks
  are driven from Python (planning, phases), so on Linux they run in forked
  copies of this process, one per core, after this process has run the
  first chunk (which compiles or loads every kernel the copies then share);
  each copy sends its finished chunks back through a pipe, and this process
  writes them.  A copy that dies leaves its unfinished chunks to this
  process, which runs them itself: the rows are the same.
* ``dask``: ``dask.distributed``.  ``workers=N`` starts a ``LocalCluster`` of
  N worker processes (one thread each; numba's threads share the cores among
  them) listening on the loopback interface only, with its dashboard off
  unless ``dashboard``; ``scheduler=ADDRESS`` joins a running cluster
  (``tcp://host:8786``, or ``tls://...`` with Dask's own security
  configuration: ``distributed.comm.tls.*`` in a Dask config file or
  ``DASK_DISTRIBUTED__COMM__TLS__...`` variables).  Each chunk is one task.
"""

from __future__ import annotations

import logging
import os
import pickle
import selectors
import sys
from collections.abc import Callable, Iterator, Sequence
from contextlib import closing

from spacearm.campaign.runner import run_chunk, run_chunks
from spacearm.output import _CHILDREN, check_interrupted, fork_child
from spacearm.validation import SpacearmError

Done = Callable[[int, int, object], None]


class ClusterLost(Exception):
    """The Dask scheduler went away (or a task could not be run on any
    worker): the command ends with one line, the finished chunks kept."""


class LocalBackend:
    """The chunks in this process, each on all cores (the capture kinds':
    in forked copies of it, one per core)."""

    name = "local"

    def describe(self) -> str:
        return f"local ({os.cpu_count()} cores)"

    def run(self, camp, chunks: Sequence[tuple[int, int]], done: Done) -> None:
        forked = (camp.kind in PYTHON_DRIVEN and _cores() > 1 and len(chunks) > 1
                  and sys.platform.startswith("linux"))
        rows = (_forked_chunks(camp, chunks, _cores()) if forked
                else run_chunks(camp, chunks))   # the next batch runs meanwhile
        with closing(rows):   # a failed write ends the forked copies at once
            for a, b, table in rows:
                check_interrupted()   # a signal during the kernel call: stop before writing
                done(a, b, table)


PYTHON_DRIVEN = ("capture", "capture-3d")   # campaign kinds whose chunks hold the GIL


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:   # not Linux
        return os.cpu_count() or 1


def _threads_started() -> bool:
    """Whether numba's threading layer runs in this process (an OpenMP pool
    does not survive a fork): then the chunks stay in this process."""
    from numba.np.ufunc import parallel

    return bool(getattr(parallel, "_is_initialized", True))


def _forked_chunks(camp, chunks: Sequence[tuple[int, int]],
                   workers: int) -> Iterator[tuple[int, int, object]]:
    """``(start, stop, rows)`` of each chunk, in the order they finish: the
    first chunk here, the others dealt round-robin to ``workers`` forked
    copies (:func:`spacearm.output.fork_child`: SIGINT left to this process,
    which ends them; each ends by itself if this process dies).  Each copy
    writes ``len + pickle((start, stop, rows))`` per finished chunk to its
    pipe.  The chunks a copy did not deliver (it died) are run here at the
    end."""
    yield from run_chunks(camp, chunks[:1])
    rest = list(chunks[1:])
    if _threads_started():
        yield from run_chunks(camp, rest)
        return
    sel = selectors.DefaultSelector()
    children, pending = [], {}
    try:
        for k in range(min(workers, len(rest))):
            part = rest[k::workers]
            r, w = os.pipe()

            def work(part=part, r=r, w=w):
                os.close(r)
                with os.fdopen(w, "wb") as out:
                    for a, b, table in run_chunks(camp, part):
                        data = pickle.dumps((a, b, table), protocol=pickle.HIGHEST_PROTOCOL)
                        out.write(len(data).to_bytes(8, "little") + data)
                        out.flush()

            child = fork_child(work)
            os.close(w)
            pending[r] = list(part)
            if child is None:   # no fork here: the part is run below
                os.close(r)
                continue
            children.append(child)
            sel.register(r, selectors.EVENT_READ)
        while sel.get_map():
            for key, _ in sel.select():
                r = key.fd
                head = _read(r, 8)
                data = _read(r, int.from_bytes(head, "little")) if len(head) == 8 else b""
                if not data:   # the copy ended: every chunk sent, or it died
                    sel.unregister(r)
                    os.close(r)
                    continue
                a, b, table = pickle.loads(data)
                pending[r].remove((a, b))
                yield a, b, table
        yield from run_chunks(camp, sorted(ab for part in pending.values() for ab in part))
    finally:
        for key in list(sel.get_map().values()):
            os.close(key.fd)
        sel.close()
        for child in children:
            if child.poll() is None:
                child.terminate()
            child.wait()
            if child in _CHILDREN:
                _CHILDREN.remove(child)


def _read(fd: int, n: int) -> bytes:
    """``n`` bytes from the pipe ``fd``, or b"" if it ends before them."""
    parts, got = [], 0
    while got < n:
        chunk = os.read(fd, min(n - got, 1 << 20))
        if not chunk:
            return b""
        parts.append(chunk)
        got += len(chunk)
    return b"".join(parts)


class DaskBackend:
    """The chunks as tasks of a Dask cluster (started here, or joined)."""

    name = "dask"

    def __init__(self, workers: int | None = None, scheduler: str | None = None,
                 dashboard: bool = False):
        try:
            import distributed  # noqa: F401
        except ImportError:
            raise SpacearmError("--backend dask: needs dask.distributed; install it with "
                                "pip install 'spacearm[dask]'") from None
        if dashboard:
            import importlib.util

            if importlib.util.find_spec("bokeh") is None:
                raise SpacearmError("--dashboard: Dask's dashboard needs bokeh; install it "
                                    "with pip install 'bokeh>=3.1'")
        self.workers = workers or (None if scheduler else 2)
        self.scheduler = scheduler
        self.dashboard = dashboard
        self.link = None

    def describe(self) -> str:
        if self.scheduler:
            return f"dask (scheduler {self.scheduler})"
        return f"dask (LocalCluster of {self.workers} processes on 127.0.0.1)"

    def _client(self):
        from distributed import Client, LocalCluster

        if self.scheduler:
            try:
                return Client(self.scheduler, timeout="20s"), None
            except (OSError, TimeoutError, ValueError, TypeError) as exc:
                raise SpacearmError(f"--scheduler: cannot connect to {self.scheduler} "
                                    f"({exc})") from None
        cluster = LocalCluster(
            n_workers=self.workers, threads_per_worker=1, processes=True, host="127.0.0.1",
            dashboard_address="127.0.0.1:8787" if self.dashboard else None,
            silence_logs=logging.ERROR)
        try:
            return Client(cluster), cluster
        except BaseException:
            cluster.close()
            raise

    def run(self, camp, chunks: Sequence[tuple[int, int]], done: Done) -> None:
        from distributed import as_completed

        client, cluster = self._client()
        try:
            if self.dashboard:
                self.link = client.dashboard_link
            threads = (max(1, (os.cpu_count() or 1) // self.workers) if cluster is not None
                       else None)
            shared = client.scatter(camp, broadcast=True)
            futures = [client.submit(run_chunk, shared, a, b, threads, pure=False,
                                     key=f"spacearm-campaign-{camp.digest[:12]}-{a}-{b}")
                       for a, b in chunks]
            where = {f.key: ab for f, ab in zip(futures, chunks)}
            pending = as_completed(futures)
            del futures
            seen: set = set()
            for fut in pending:
                if fut.key in seen:   # finished again after a lost worker: written already
                    continue
                table = self._result(fut)
                seen.add(fut.key)
                # the chunk is ours now: released, its result is not recomputed when
                # the worker that holds it is lost later
                fut.release()
                a, b = where[fut.key]
                check_interrupted()
                done(a, b, table)   # a full disk here is the caller's
        finally:
            try:
                client.close(timeout=10)
            except (OSError, TimeoutError, RuntimeError):   # the scheduler is gone
                pass
            if cluster is not None:
                cluster.close()

    def _result(self, fut):
        """A chunk's rows; a lost scheduler (the futures cancelled, the comm
        closed) or a task that killed its workers too often is
        :class:`ClusterLost`.  A worker lost mid-chunk is not: the scheduler
        runs the task again on another worker (``distributed.scheduler
        .allowed-failures`` times), and the rows are the same."""
        from concurrent.futures import CancelledError

        from distributed import KilledWorker
        from distributed.comm.core import CommClosedError

        where = self.scheduler or "the LocalCluster"
        try:
            return fut.result()
        except KilledWorker as exc:
            raise ClusterLost(f"--backend dask: a chunk's task ended every worker it ran on "
                              f"({exc})") from None
        except (CancelledError, CommClosedError, TimeoutError, OSError) as exc:
            raise ClusterLost(f"--backend dask: lost the scheduler {where} "
                              f"({type(exc).__name__}: {exc or 'cancelled'})") from None


def backend(name: str, workers: int | None = None, scheduler: str | None = None,
            dashboard: bool = False):
    if name == "local":
        return LocalBackend()
    return DaskBackend(workers, scheduler, dashboard)


__all__ = ["ClusterLost", "DaskBackend", "LocalBackend", "backend"]
