"""The README's picture of a campaign report: the figures embedded in a
``report.html`` written by ``spacearm campaign``, side by side in one PNG.

    spacearm campaign robustness --out results/robustness
    python scripts/campaign_figure.py results/robustness/report.html docs/campaign-report.png
"""

from __future__ import annotations

import base64
import io
import re
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.image as mpimg  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402


def main(report: str, out: str) -> None:
    text = open(report, encoding="utf-8").read()
    images = [mpimg.imread(io.BytesIO(base64.b64decode(m)), format="png")
              for m in re.findall(r'src="data:image/png;base64,([^"]+)"', text)]
    # success rates, convergence, then the drivers of the metrics
    picks = [images[0], images[1], images[3]] if len(images) > 3 else images
    widths = [im.shape[1] / im.shape[0] for im in picks[:2]]
    fig = plt.figure(figsize=(12, 8.5))
    top = fig.add_gridspec(2, 2, height_ratios=[1, 1.5], width_ratios=widths)
    for k, im in enumerate(picks[:2]):
        ax = fig.add_subplot(top[0, k])
        ax.imshow(im)
        ax.axis("off")
    if len(picks) > 2:
        ax = fig.add_subplot(top[1, :])
        ax.imshow(picks[2])
        ax.axis("off")
    fig.tight_layout()
    fig.savefig(out, dpi=110)


if __name__ == "__main__":
    main(*sys.argv[1:3])
