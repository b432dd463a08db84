"""The campaign's directory: its identity, its finished chunks, its results.

::

    DIR/campaign.toml          the campaign file as run (written first)
    DIR/campaign.json          what identifies the campaign: the sha256 of the
                               campaign and scenario files, samples, seed
    DIR/chunks/START-STOP.parquet   one per finished chunk (samples START..STOP-1)
    DIR/samples.parquet  DIR/summary.json  DIR/report.html   at the end

A chunk is written to a hidden temporary file beside its final name, flushed
to the disk (``fsync``) and renamed (``os.replace``) with SIGINT/SIGTERM
held, so that a chunk file is either complete or absent.  ``--resume`` reads
which sample ranges exist and runs only the others (in chunks of any size: a
sample's values depend only on (seed, index)).  Before that it checks every
chunk file without reading its rows: a leftover temporary, or a file whose
parquet footer is missing or unreadable, whose schema or number of rows is
not the chunk's (a copy cut short, a disk that lost its tail), is removed
and its samples run again, never read.  A staging folder left in ``DIR`` by
a SIGKILL during the final assembly is removed too.  When the results are
written, the chunk files are removed (the campaign wrote them; ``samples.parquet`` holds every row).
"""

from __future__ import annotations

import json
import os
import re
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from spacearm.output import deferred_signals
from spacearm.validation import SpacearmError

MANIFEST = "campaign.json"
COPY = "campaign.toml"
CHUNKS = "chunks"
TMP_PREFIX = ".tmp-"
_NAME = re.compile(r"(\d{9})-(\d{9})\.parquet")


def identity(camp) -> dict:
    return {"format": 1, "campaign": camp.name, "source": camp.source,
            "sha256": camp.digest, "samples": camp.samples, "seed": camp.seed,
            "controllers": list(camp.controllers)}


def create(out: Path, camp) -> None:
    """A new campaign directory (``out`` must not exist)."""
    with deferred_signals():
        out.mkdir(parents=True)
        (out / CHUNKS).mkdir()
        _atomic_text(out / COPY, camp.text)
        _atomic_text(out / MANIFEST, json.dumps(identity(camp), indent=2) + "\n")


def check_resume(out: Path, camp, option: str = "--resume") -> None:
    """``out`` holds this campaign (same files, samples, seed), or a one-line error."""
    try:
        stored = json.loads((out / MANIFEST).read_text())
    except (OSError, ValueError):
        raise SpacearmError(f"{option}: {out} holds no campaign ({MANIFEST} missing or "
                            "unreadable); nothing was touched") from None
    mine = identity(camp)
    if stored.get("sha256") != mine["sha256"]:
        raise SpacearmError(f"{option}: {out} holds another campaign (its campaign or "
                            "scenario file differs: sha256 mismatch); nothing was touched")
    for key, opt in (("samples", "--samples"), ("seed", "--seed")):
        if stored.get(key) != mine[key]:
            raise SpacearmError(f"{opt}: {out} holds this campaign with {key} = "
                                f"{stored.get(key)}, not {mine[key]}; resume with the same")
    if not stored.get("complete") and not (out / CHUNKS).is_dir():
        raise SpacearmError(f"{option}: {out}/{CHUNKS} is missing; nothing was touched")


def _atomic_text(path: Path, text: str) -> None:
    tmp = path.with_name(TMP_PREFIX + path.name)
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)


def done_ranges(out: Path, camp=None) -> list[tuple[int, int]]:
    """The finished chunks' sample ranges, sorted; leftover temporaries removed.
    With ``camp``, a chunk file that is not whole (:func:`chunk_ok`) is removed
    too, so that its samples are run again."""
    ranges = []
    for p in (out / CHUNKS).iterdir():
        if p.name.startswith(TMP_PREFIX):
            p.unlink(missing_ok=True)   # ours: a chunk that was being written
            continue
        m = _NAME.fullmatch(p.name)
        if m:
            a, b = int(m.group(1)), int(m.group(2))
            if camp is not None and not chunk_ok(p, camp, a, b):
                p.unlink(missing_ok=True)   # ours, and cut short: redone
                continue
            ranges.append((a, b))
    return sorted(ranges)


def chunk_ok(path: Path, camp, start: int, stop: int) -> bool:
    """Whether a chunk file is whole: its parquet footer reads, its schema is
    the campaign's and it holds one row per sample and controller (read from
    the footer: no row is read)."""
    from spacearm.campaign.runner import schema

    try:
        meta = pq.ParquetFile(path)
        ok = (0 <= start < stop <= camp.samples
              and meta.metadata.num_rows == (stop - start) * len(camp.controllers)
              and meta.schema_arrow.equals(schema(camp)))
    except (OSError, ValueError, pa.ArrowException):
        return False
    return bool(ok)


def remove_stages(out: Path) -> list[str]:
    """Staging folders (``.spacearm-stage-*``) a killed final assembly left in
    ``out``; removed, their names returned."""
    import shutil

    from spacearm.output import STAGE_PREFIX

    gone = []
    for p in out.iterdir():
        if p.name.startswith(STAGE_PREFIX) and p.is_dir() and not p.is_symlink():
            shutil.rmtree(p, ignore_errors=True)
            gone.append(p.name)
    return gone


def missing(samples: int, done: list[tuple[int, int]], chunk: int) -> list[tuple[int, int]]:
    """The ranges of samples not yet done, cut into chunks of at most ``chunk``."""
    todo, at = [], 0
    for a, b in sorted(done) + [(samples, samples)]:
        lo, hi = at, min(a, samples)
        for s in range(lo, hi, chunk):
            todo.append((s, min(s + chunk, hi)))
        at = max(at, b)
    return todo


def write_chunk(out: Path, start: int, stop: int, table: pa.Table) -> None:
    """One finished chunk, atomically."""
    final = out / CHUNKS / f"{start:09d}-{stop:09d}.parquet"
    tmp = final.with_name(TMP_PREFIX + final.name)
    with deferred_signals():
        try:
            pq.write_table(table, tmp)
            fd = os.open(tmp, os.O_RDONLY)
            try:
                os.fsync(fd)   # whole on the disk before it has its name
            finally:
                os.close(fd)
            os.replace(tmp, final)
        finally:
            tmp.unlink(missing_ok=True)


ROW_GROUP = 16_384   # rows per row group of samples.parquet


def merge(out: Path, dest: Path, schema: pa.Schema) -> int:
    """Every chunk, in sample order, into one parquet file ``dest`` (streamed:
    at most a row group of ``ROW_GROUP`` rows in memory); returns the number
    of rows.  Row groups of many chunks, not one per chunk: the writer keeps
    every row group's metadata until it closes (at 100 000 samples in chunks
    of 256, 391 row groups took 20 MiB), and each file is read on its own
    (``ParquetFile``, not the dataset API, which keeps more per file)."""
    rows, pending, held = 0, [], 0
    with pq.ParquetWriter(dest, schema) as writer:
        for a, b in done_ranges(out):
            table = pq.ParquetFile(out / CHUNKS / f"{a:09d}-{b:09d}.parquet").read()
            pending.append(table)
            held += table.num_rows
            if held >= ROW_GROUP:
                writer.write_table(pa.concat_tables(pending))
                rows, pending, held = rows + held, [], 0
        if pending:
            writer.write_table(pa.concat_tables(pending))
            rows += held
    return rows


def remove_chunks(out: Path) -> None:
    with deferred_signals():
        for a, b in done_ranges(out):
            (out / CHUNKS / f"{a:09d}-{b:09d}.parquet").unlink(missing_ok=True)
        try:
            (out / CHUNKS).rmdir()
        except OSError:
            pass


def mark_complete(out: Path, camp) -> None:
    _atomic_text(out / MANIFEST, json.dumps({**identity(camp), "complete": True}, indent=2)
                 + "\n")


def is_complete(out: Path) -> bool:
    try:
        return bool(json.loads((out / MANIFEST).read_text()).get("complete"))
    except (OSError, ValueError):
        return False


__all__ = ["check_resume", "chunk_ok", "create", "done_ranges", "is_complete", "mark_complete",
           "merge", "missing", "remove_chunks", "remove_stages", "write_chunk"]
