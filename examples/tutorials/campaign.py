"""Tutorial: a Monte Carlo campaign, run and read back.

Runs ``campaign.toml`` (beside this file) with ``spacearm campaign`` into a
folder, then reads its samples and summary in Python.  From a shell the
same is ``spacearm campaign examples/tutorials/campaign.toml --out OUT``.

Run: ``python examples/tutorials/campaign.py [OUT]`` (default: a temporary folder)
"""

import sys
import tempfile
from pathlib import Path

from spacearm.campaign import load
from spacearm.cli import main

CAMPAIGN = Path(__file__).with_name("campaign.toml")
out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(tempfile.mkdtemp()) / "tutorial"

code = main(["campaign", str(CAMPAIGN), "--out", str(out)])
assert code == 0, code
print("wrote", sorted(p.name for p in out.iterdir()))

samples, summary = load(out)                       # a pandas DataFrame and a dict
print(samples.shape[0], "rows:", ", ".join(list(samples.columns)[:6]), "...")
print(summary["controllers"]["ctc"]["success_rate"])
