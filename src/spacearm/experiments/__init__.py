"""Experiments: the paper's section 4 (``paper``), tuning (``tuning``), cost (``cost``)."""
