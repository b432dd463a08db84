"""``report.html`` of a campaign: one self-contained file (figures embedded).

Sections: the success rates with their 95 % Wilson intervals side by side;
the convergence of each estimate with the number of samples; the empirical
CDFs of the main metrics per controller; each main metric against the
varied parameter most rank-correlated with it, failures marked; the failure
causes; the rank correlations; the campaign file itself.

Every table and axis gives its units (:mod:`spacearm.campaign.units`).  In
the scatter plots the vertical axis spans the runs that did not diverge:
a diverged run (its metric often 1e7 N m or more) is drawn as a triangle on
the top edge, clipped, and the panel's title counts them.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pyarrow.parquet as pq  # noqa: E402

from spacearm import report as html  # noqa: E402
from spacearm.campaign.stats import driver, failure_table  # noqa: E402
from spacearm.campaign.units import campaign_kinds, label, unit  # noqa: E402
from spacearm.plots import colors_for, save  # noqa: E402

MAX_POINTS = 5_000    # points per controller in a scatter (a random subset beyond)
ECDF_POINTS = 1_000   # steps per controller in an empirical CDF (its quantiles beyond)


def _log(axis) -> None:
    """A log axis with a few decades labelled and no minor ticks (a metric of a
    diverged run spans many decades; thousands of tick labels are slow to draw)."""
    from matplotlib.ticker import LogLocator, NullLocator

    axis.set_major_locator(LogLocator(numticks=6))
    axis.set_minor_locator(NullLocator())


def main_metrics(camp) -> list[str]:
    """The metrics shown: those with a success bound, then the usual ones."""
    usual = {"tracking": ["rmse", "peak_torque", "chattering_tv"],
             "capture": ["capture_position_error", "settling_time_overall", "peak_torque"],
             "capture-3d": ["time_to_rigidise", "base_attitude_excursion_deg",
                            "peak_contact_force", "grasp_point_error"]}[camp.kind]
    names = [b.metric for b in camp.bounds] + [m for m in usual
                                                if m not in [b.metric for b in camp.bounds]]
    cols = []
    for m in names:
        cols += [c for c in camp.metrics if c == m or c.rsplit("_", 1)[0] == m]
    return cols[:8]


def _success_figure(summary: dict, path: Path) -> Path:
    names = list(summary["controllers"])
    colors = colors_for(names)
    fig, ax = plt.subplots(figsize=(max(3.5, 1.4 * len(names) + 1.5), 3.2))
    for i, n in enumerate(names):
        c = summary["controllers"][n]
        rate = c["success_rate"] or 0.0
        lo, hi = c["wilson_95"]
        ax.bar(i, 100 * rate, color=colors[i], alpha=0.8)
        ax.errorbar(i, 100 * rate, yerr=[[100 * (rate - lo)], [100 * (hi - rate)]],
                    color="k", capsize=6)
        ax.text(i, 100 * hi + 2, f"{100 * rate:.1f} %", ha="center", fontsize=9)
    ax.set_xticks(range(len(names)), [n.upper() for n in names])
    ax.set_ylim(0, 112)
    ax.set_ylabel("success rate [%]")
    ax.set_title("success rate, 95 % Wilson interval")
    return save(fig, path)


def _convergence_figure(summary: dict, path: Path) -> Path:
    names = list(summary["controllers"])
    colors = colors_for(names)
    fig, ax = plt.subplots(figsize=(6, 3.4))
    for color, n in zip(colors, names):
        conv = summary["controllers"][n]["convergence"]
        if not conv:
            continue
        x = [c["n"] for c in conv]
        ax.plot(x, [100 * c["rate"] for c in conv], color=color, label=n.upper())
        ax.fill_between(x, [100 * c["wilson_95"][0] for c in conv],
                        [100 * c["wilson_95"][1] for c in conv], color=color, alpha=0.15)
    ax.set_xscale("log")
    ax.set_xlabel("samples")
    ax.set_ylabel("success rate [%]")
    ax.set_title("estimate and 95 % interval against N")
    ax.legend(fontsize=8)
    return save(fig, path)


def _ecdf_figure(data: dict, names: list[str], cols: list[str], path: Path,
                 kinds=None) -> Path:
    colors = colors_for(names)
    ncol = min(len(cols), 3)
    nrow = (len(cols) + ncol - 1) // ncol
    fig, axes = plt.subplots(nrow, ncol, figsize=(4.2 * ncol, 3.0 * nrow), squeeze=False)
    for ax, col in zip(axes.ravel(), cols):
        for color, n in zip(colors, names):
            v = data[col][data["controller"] == n]
            v = np.sort(v[np.isfinite(v)])
            if v.size:
                p = np.arange(1, v.size + 1) / v.size
                if v.size > ECDF_POINTS:   # the same curve, drawn at its quantiles
                    keep = np.unique(np.linspace(0, v.size - 1, ECDF_POINTS).astype(int))
                    v, p = v[keep], p[keep]
                ax.step(v, p, where="post", color=color, label=n.upper())
        positive = np.isfinite(data[col]) & (data[col] > 0)
        if positive.any() and np.nanmax(data[col]) / np.nanmin(data[col][positive]) > 1e3:
            ax.set_xscale("log")
            _log(ax.xaxis)
        ax.set_title(label(col, kinds), fontsize=9)
        ax.set_xlabel(label(col, kinds), fontsize=8)
        ax.set_ylabel("share of runs [1]")
        ax.grid(alpha=0.3)
    for ax in axes.ravel()[len(cols):]:
        ax.axis("off")
    axes.ravel()[0].legend(fontsize=8)
    fig.suptitle("empirical CDF of each metric per controller")
    fig.tight_layout()
    return save(fig, path)


def clip_range(values: np.ndarray, diverged: np.ndarray) -> tuple[float, float] | None:
    """The vertical range of a scatter panel: the finite values of the runs that
    did not diverge (None: there are none, the panel keeps every point)."""
    v = values[~diverged & np.isfinite(values)]
    if not v.size:
        return None
    return float(v.min()), float(v.max())


def _scatter_figure(data: dict, names: list[str], pairs: list[tuple[str, str, float]],
                    path: Path, kinds=None) -> Path:
    colors = colors_for(names)
    ncol = min(len(pairs), 3)
    nrow = (len(pairs) + ncol - 1) // ncol
    fig, axes = plt.subplots(nrow, ncol, figsize=(4.2 * ncol, 3.2 * nrow), squeeze=False)
    rng = np.random.default_rng(0)
    diverged_all = data["status"] == "diverged"
    for ax, (col, pcol, rho) in zip(axes.ravel(), pairs):
        span = clip_range(data[col], diverged_all)
        log = span is not None and span[0] > 0 and span[1] / span[0] > 1e3
        if span is not None:
            lo, hi = span
            if log:
                top = hi * 10 ** 0.15
                ylim = (lo / 10 ** 0.1, hi * 10 ** 0.25)
            else:
                pad = 0.08 * (hi - lo) if hi > lo else max(abs(hi), 1.0) * 0.1
                top = hi + pad
                ylim = (lo - pad, hi + 2 * pad)
        clipped = 0
        for color, n in zip(colors, names):
            m = np.nonzero(data["controller"] == n)[0]
            if m.size > MAX_POINTS:
                m = np.sort(rng.choice(m, MAX_POINTS, replace=False))
            x, y = data[pcol][m], data[col][m]
            ok, div = data["success"][m], diverged_all[m]
            beyond = div | (np.isfinite(y) & (y > top)) if span is not None else \
                np.zeros(m.size, bool)
            inside = ~beyond
            ax.scatter(x[ok & inside], y[ok & inside], s=6, color=color, alpha=0.6,
                       label=n.upper())
            ax.scatter(x[~ok & inside], y[~ok & inside], s=18, marker="x", color=color,
                       alpha=0.9)
            if beyond.any():
                ax.scatter(x[beyond], np.full(int(beyond.sum()), top), s=22, marker="^",
                           color=color, alpha=0.9, clip_on=False)
                clipped += int(beyond.sum())
        if log:
            ax.set_yscale("log")
            _log(ax.yaxis)
        if span is not None:
            ax.set_ylim(*ylim)
        ax.set_xlabel(label(pcol, kinds), fontsize=8)
        ax.set_ylabel(label(col, kinds), fontsize=8)
        note = f"; {clipped} diverged/beyond: ▲ at the top" if clipped else ""
        ax.set_title(f"{col} vs {pcol} (Spearman {rho:+.2f}){note}", fontsize=8)
        ax.grid(alpha=0.3)
    for ax in axes.ravel()[len(pairs):]:
        ax.axis("off")
    axes.ravel()[0].legend(fontsize=8, title="x: failed, ▲: diverged (clipped)",
                           title_fontsize=7)
    fig.tight_layout()
    return save(fig, path)


def write(out: Path, samples: Path, camp, summary: dict, work: Path) -> Path:
    """Figures into ``work`` (embedded), ``report.html`` into ``out``."""
    names = list(camp.controllers)
    kinds = campaign_kinds(camp)   # per-joint columns in their joint type's units
    cols = main_metrics(camp)
    pairs = []
    for col in cols:
        pcol, rho = driver(summary, col)
        if pcol is not None:
            pairs.append((col, pcol, rho))
    needed = ["controller", "success", "status"] + sorted(set(cols)
                                                          | {p for _, p, _ in pairs})
    table = pq.read_table(samples, columns=needed)
    data = {c: table.column(c).to_numpy(zero_copy_only=False) for c in needed}
    data["success"] = data["success"].astype(bool)
    figs = [html.image(_success_figure(summary, work / "success.png"),
                       "success rate per controller with its 95 % Wilson interval"),
            html.image(_convergence_figure(summary, work / "convergence.png"),
                       "the estimate after the first n samples: flat and narrow when N "
                       "was enough")]
    sections = [("Success rates", "".join(figs) + html.table(
        ["controller", "runs [count]", "successes [count]", "rate [1]",
         "95 % Wilson low [1]", "high [1]"],
        [(n.upper(), c["runs"], c["successes"], c["success_rate"], *c["wilson_95"])
         for n, c in summary["controllers"].items()]))]
    if cols:
        sections.append(("Distributions of the metrics", html.image(
            _ecdf_figure(data, names, cols, work / "ecdf.png", kinds),
            "empirical CDF per controller (failed runs included where defined)")))
    if pairs:
        sections.append(("What drives each metric", html.image(
            _scatter_figure(data, names, pairs, work / "drivers.png", kinds),
            "each metric against the varied parameter most rank-correlated with it")))
    fails = failure_table(summary)
    sections.append(("Failure causes", html.table(["controller", "cause", "runs [count]"],
                                                  fails,
                                                  left=2) if fails else
                     "<p>No run failed.</p>"))
    corr_rows = []
    for pcol, per in summary["parameters"].items():
        for n, c in per.items():
            corr_rows.append((pcol, unit(pcol, kinds), n.upper(), c.get("success"),
                              *[c.get(col) for col in cols]))
    if corr_rows:
        sections.append(("Rank correlations (Spearman's ρ, dimensionless: -1 to 1)",
                         html.table(["parameter", "its unit", "controller", "ρ success [1]",
                                     *[f"ρ {col} [1]" for col in cols]], corr_rows,
                                    left=3)))
    q_rows = [(n.upper(), col, unit(col, kinds),
               *[c["quantiles"][col][k] for k in ("q05", "q50", "q95")])
              for n, c in summary["controllers"].items() for col in cols]
    sections.append(("Quantiles", html.table(
        ["controller", "metric", "unit", "5 % [unit]", "50 % [unit]", "95 % [unit]"],
        q_rows, left=3)))
    sections.append(("The campaign file", f"<pre>{html.esc(camp.text)}</pre>"))
    intro = (f"<p>{html.esc(camp.description)}</p><p class=\"note\">{camp.samples} samples "
             f"(seed {camp.seed}) of the scenario {html.esc(camp.scenario_source)}, "
             f"controllers {', '.join(n.upper() for n in names)}; varied: "
             f"{html.esc(', '.join(p.key for p in camp.varied) or 'nothing')}. "
             "Samples depend only on (seed, index): the same campaign gives the same "
             "numbers on any backend.</p>")
    path = out / "report.html"
    path.write_text(html.page(f"Campaign {camp.name}", sections, intro), encoding="utf-8")
    return path


__all__ = ["main_metrics", "write"]
