"""Statistics of a campaign: success rates with Wilson intervals, quantiles,
rank correlations (Spearman, ``scipy.stats``), convergence of the estimate.

``summary(path, camp)`` reads ``samples.parquet`` one column at a time (a
column of 100 000 samples is 0.8 MB per controller), so that the memory
stays small whatever N.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq
from scipy import stats

from spacearm.campaign.spec import TRUNCATION_STD

QUANTILES = (0.05, 0.5, 0.95)


def wilson(successes: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (E. B. Wilson, 1927):
    ``scipy.stats.binomtest(successes, n).proportion_ci(confidence, "wilson")``;
    (nan, nan) for n = 0."""
    if n == 0:
        return math.nan, math.nan
    ci = stats.binomtest(int(successes), int(n)).proportion_ci(confidence, method="wilson")
    return float(ci.low), float(ci.high)


def spearman(x: np.ndarray, y: np.ndarray) -> float | None:
    """Spearman's rank correlation of the finite pairs (None: undefined, e.g. a
    constant or fewer than 3 pairs)."""
    x = np.asarray(x, float)
    y = np.asarray(y, float)
    ok = np.isfinite(x) & np.isfinite(y)
    if ok.sum() < 3 or np.ptp(x[ok]) == 0 or np.ptp(y[ok]) == 0:
        return None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rho = stats.spearmanr(x[ok], y[ok]).statistic
    return float(rho) if math.isfinite(rho) else None


def convergence(success: np.ndarray, points: int = 40) -> list[dict]:
    """The success-rate estimate and its Wilson interval after the first n
    samples, at about ``points`` values of n spaced logarithmically."""
    n_all = success.size
    if n_all == 0:
        return []
    ns = np.unique(np.geomspace(1, n_all, min(points, n_all)).round().astype(int))
    cum = np.cumsum(success.astype(int))
    out = []
    for n in ns:
        k = int(cum[n - 1])
        lo, hi = wilson(k, int(n))
        out.append({"n": int(n), "rate": k / int(n), "wilson_95": [lo, hi]})
    return out


def _column(table, name: str) -> np.ndarray:
    return table.column(name).to_numpy(zero_copy_only=False)


def summary(path, camp) -> dict:
    """``summary.json``: per controller its success rate, Wilson interval,
    metric quantiles, failure causes and convergence; per varied parameter its
    Spearman correlation with each metric and with success, per controller."""
    pf = pq.ParquetFile(path)
    base = pf.read(columns=["controller", "success", "status"])
    # the string columns stay in Arrow (no Python string per row)
    masks = {name: pc.equal(base.column("controller"), name).to_numpy(zero_copy_only=False)
             for name in camp.controllers}
    success = _column(base, "success").astype(bool)
    status = base.column("status")
    del base
    out: dict = {"campaign": camp.name, "source": camp.source, "scenario": camp.scenario_source,
                 "samples": camp.samples, "seed": camp.seed, "sha256": camp.digest,
                 "controllers": {}, "parameters": {},
                 # normals on bounded keys given no low/high: truncated at the key's bounds
                 "truncated_at_key_bounds": {
                     p.key: {"bounds": p.args["truncated_at_key_bounds"],
                             "note": f"normal truncated at the key's bounds, which lie beyond "
                                     f"{TRUNCATION_STD:g} standard deviations of its mean"}
                     for p in camp.params if "truncated_at_key_bounds" in p.args}}
    for name, m in masks.items():
        ok = success[m]
        k, n = int(ok.sum()), int(m.sum())
        counts = pc.value_counts(status.filter(pa.array(m & ~success)))
        causes = {str(c["values"]): int(c["counts"]) for c in counts.to_pylist()}
        out["controllers"][name] = {
            "runs": n, "successes": k, "success_rate": k / n if n else None,
            "wilson_95": list(wilson(k, n)), "failures": dict(sorted(causes.items())),
            "quantiles": {}, "convergence": convergence(ok)}
    for col in camp.metrics:
        values = _column(pf.read(columns=[col]), col)
        for name, m in masks.items():
            v = values[m]
            v = v[np.isfinite(v)]
            q = ({f"q{int(100 * p):02d}": float(x) for p, x in
                  zip(QUANTILES, np.quantile(v, QUANTILES))} if v.size else
                 {f"q{int(100 * p):02d}": None for p in QUANTILES})
            q["defined"] = int(v.size)
            out["controllers"][name]["quantiles"][col] = q
    for pcol in camp.parameter_columns:
        x = _column(pf.read(columns=[pcol]), pcol)
        entry: dict = {}
        for name, m in masks.items():
            entry[name] = {"success": spearman(x[m], success[m].astype(float))}
        out["parameters"][pcol] = entry
    # one metric column at a time against every parameter
    params = {pcol: _column(pf.read(columns=[pcol]), pcol) for pcol in camp.parameter_columns}
    for col in camp.metrics:
        metric_values = _column(pf.read(columns=[col]), col)
        for pcol, x in params.items():
            for name, m in masks.items():
                out["parameters"][pcol][name][col] = spearman(x[m], metric_values[m])
    return out


def failure_table(summary_: dict) -> list[tuple[str, str, int]]:
    rows = []
    for name, c in summary_["controllers"].items():
        for cause, count in c["failures"].items():
            rows.append((name, cause, count))
    return rows


def driver(summary_: dict, metric: str) -> tuple[str | None, float | None]:
    """The parameter whose rank correlation with ``metric`` is largest in
    magnitude over the controllers."""
    best, best_rho = None, None
    for pcol, per_ctrl in summary_["parameters"].items():
        for c in per_ctrl.values():
            rho = c.get(metric)
            if rho is not None and (best_rho is None or abs(rho) > abs(best_rho)):
                best, best_rho = pcol, rho
    return best, best_rho


__all__ = ["convergence", "driver", "failure_table", "spearman", "summary", "wilson"]
