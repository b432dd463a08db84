"""The disk: room for a command's files, checked before the runs; a full one, survived.

* :func:`check_room` refuses, before a long ``spacearm simulate``, a run whose
  files would not fit on the output's filesystem (the free space a user may
  write, ``statvfs`` ``f_bavail``), naming the size and the keys; ``--force``
  (:func:`add_argument`) runs it anyway.
* :func:`is_full` tells a write that failed for want of room (``ENOSPC``,
  ``EDQUOT``, or ``EFBIG`` past a file-size limit, ``RLIMIT_FSIZE``) from any
  other error; the command line turns it into one line and exit code 1
  (:class:`spacearm.output.DiskFull`), after the staging folder is removed as on any error.
"""

from __future__ import annotations

import shutil
from pathlib import Path

from spacearm.output import DiskFull, full_cause, is_full

# the longest a value of timeseries.csv formats to ("%.10g": sign, 10 digits,
# point, exponent "e-05") plus its separator
CSV_VALUE_BYTES = 17
FIGURE_BYTES = 2 * 1024 ** 2     # the figures and metrics.json of one run, generously


def add_argument(parser) -> None:
    parser.add_argument(
        "--force", action="store_true",
        help="run even when the estimated size of the output files exceeds the free space "
             "of the output's filesystem")


def csv_bytes(rows: int, n_joints: int, extra: int = 0) -> int:
    """An upper bound of ``timeseries.csv``'s size: ``rows`` rows of 1 + 7n values
    (t, q, q_ref, qd, qd_ref, tau, e, s) and ``extra`` more (a floating base's
    columns), and the header."""
    k = 1 + 7 * n_joints + int(extra)
    return int(rows) * k * CSV_VALUE_BYTES + 64 * k


def free_bytes(path: Path) -> int:
    """The free space a user may write on the filesystem of ``path`` (or of
    its nearest existing ancestor)."""
    p = Path(path).absolute()
    while not p.exists() and p != p.parent:
        p = p.parent
    return int(shutil.disk_usage(p).free)


def check_room(out: Path, csv: int, what: str, force: bool, keys: str,
               spill: int = 0) -> None:
    """Refuse (one line, exit code 2) when ``csv`` bytes of ``what``, ``spill``
    bytes of temporary files and the figures would not fit on the filesystem
    of ``out``; ``force`` skips the check."""
    from spacearm.budget import fmt_bytes
    from spacearm.validation import SpacearmError

    if force:
        return
    need = csv + spill + FIGURE_BYTES
    free = free_bytes(out)
    if need > free:
        raise SpacearmError(
            f"--out: {what} and the other files of this run need up to {fmt_bytes(need)}, "
            f"but the filesystem of {out} has {fmt_bytes(free)} free; free some space, "
            f"shorten the run or log fewer samples ({keys}), or pass --force")


__all__ = ["DiskFull", "add_argument", "check_room", "csv_bytes", "free_bytes", "full_cause",
           "is_full"]
