"""Writing a command's outputs all at once: nothing half-written, nothing lost.

``with staged_output(out_dir) as stage:`` gives a fresh temporary folder next
to ``out_dir``; files are written there and moved into ``out_dir`` only when
the block finishes without error.  Files already in ``out_dir`` that the
command does not produce are left alone.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from spacearm.validation import SpacearmError


def check_out_dir(out_dir: str | Path) -> Path:
    """``--out`` as a directory path, before any work: not empty (``Path("")``
    would be the current directory), not an existing file."""
    if not str(out_dir).strip():
        raise SpacearmError(f"--out: expected a directory path, got {str(out_dir)!r}")
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise SpacearmError(f"--out: {out} exists and is not a directory")
    return out


def prepare_dir(out_dir: str | Path) -> Path:
    """Check ``out_dir`` (:func:`check_out_dir`), create it, make sure it is writable."""
    out = check_out_dir(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise SpacearmError(f"--out: cannot create {out} ({exc.strerror})") from None
    if not os.access(out, os.W_OK):
        raise SpacearmError(f"--out: {out} is not writable")
    return out


@contextmanager
def staged_output(out_dir: str | Path) -> Iterator[Path]:
    out = prepare_dir(out_dir)
    stage = Path(tempfile.mkdtemp(prefix=".spacearm-", dir=out))
    try:
        yield stage
        for item in stage.iterdir():
            target = out / item.name
            if target.is_dir() and not target.is_symlink():
                shutil.rmtree(target)
            os.replace(item, target)
    finally:
        shutil.rmtree(stage, ignore_errors=True)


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
        help="output directory, created if needed; existing files of the same names are "
             "replaced, others are left alone; default: ./%(default)s")
