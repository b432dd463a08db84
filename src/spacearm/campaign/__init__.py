"""Monte Carlo campaigns: dispersions in TOML, seeded, resumable, local or on Dask.

>>> from spacearm.campaign import load_campaign, run_chunk
>>> camp = load_campaign("robustness", samples=8)
>>> table = run_chunk(camp, 0, 8)          # pyarrow.Table: one row per (sample, controller)
>>> samples, summary = load("results/robustness")   # a finished campaign: DataFrame, dict

``spacearm campaign FILE --out DIR`` runs a whole campaign (see
``docs/campaigns.md``).  Modules: ``spec`` (the file, its validation),
``sampling`` (values of (seed, index)), ``runner`` (one chunk), ``backends``
(local, Dask), ``store`` (chunk files, resume), ``stats`` (Wilson, quantiles,
Spearman), ``report`` (report.html), ``results`` (:func:`load`, pandas).
"""

from spacearm.campaign.results import CampaignResults, load
from spacearm.campaign.spec import CAMPAIGNS, Campaign, CampaignError, load_campaign

__all__ = ["CAMPAIGNS", "Campaign", "CampaignError", "CampaignResults", "load", "load_campaign",
           "run_chunk"]


def __getattr__(name: str):
    # the runner (and SciPy's samplers) on first use only: the command line
    # reads the campaign limits from ``spec`` to build its parser
    if name == "run_chunk":
        from spacearm.campaign.runner import run_chunk

        return run_chunk
    raise AttributeError(f"module 'spacearm.campaign' has no attribute {name!r}")
