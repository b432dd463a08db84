"""A finished campaign's results in a notebook: :func:`load`.

>>> from spacearm import campaign
>>> samples, summary = campaign.load("results/robustness")
>>> samples.groupby("controller")["rmse_1"].median()
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, NamedTuple

from spacearm.validation import SpacearmError


class CampaignResults(NamedTuple):
    """``samples``: one row per (sample, controller), the columns of
    ``samples.parquet`` (a :class:`pandas.DataFrame`); ``summary``: the
    contents of ``summary.json`` (a dict)."""

    samples: Any
    summary: dict


def load(directory: str | Path) -> CampaignResults:
    """The samples (a DataFrame) and the summary (a dict) of a finished campaign.

    Parameters
    ----------
    directory : the ``--out`` directory of ``spacearm campaign``, holding
        ``samples.parquet`` and ``summary.json``.

    Returns
    -------
    CampaignResults
        ``(samples, summary)``: unpack it, or use the attributes.  Whole-number
        keys (``sensor.delay``) are integer columns, ``success`` is boolean.

    Raises
    ------
    SpacearmError
        One line naming the directory or the file when it holds no finished
        campaign (a run still going or interrupted: resume it first).
    """
    try:
        import pandas  # noqa: F401  (pyarrow's to_pandas needs it)
    except ImportError:
        raise SpacearmError("campaign.load: needs pandas (pip install "
                            "'spacearm[pandas]')") from None
    import pyarrow as pa
    import pyarrow.parquet as pq

    out = Path(directory)
    if not out.is_dir():
        raise SpacearmError(f"campaign.load: {out} is not a directory")
    samples_path, summary_path = out / "samples.parquet", out / "summary.json"
    for p in (samples_path, summary_path):
        if not p.is_file():
            hint = (" (the campaign is not finished: resume it with --resume)"
                    if (out / "chunks").is_dir() else "")
            raise SpacearmError(f"campaign.load: {p} is missing{hint}")
    try:
        summary = json.loads(summary_path.read_text(encoding="utf-8"))
    except (OSError, UnicodeError, ValueError) as exc:
        raise SpacearmError(f"campaign.load: {summary_path}: cannot read: {exc}") from None
    if not isinstance(summary, dict):
        raise SpacearmError(f"campaign.load: {summary_path}: expected a JSON object")
    try:
        table = pq.read_table(samples_path)
    except (OSError, pa.ArrowException) as exc:
        raise SpacearmError(f"campaign.load: {samples_path}: cannot read: {exc}") from None
    return CampaignResults(table.to_pandas(), summary)


__all__ = ["CampaignResults", "load"]
