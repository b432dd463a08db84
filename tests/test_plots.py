"""Decimation of long lines before rasterising (plots.decimate_lines, plots.save)."""

from __future__ import annotations

import io

import matplotlib.image as mpimg
import numpy as np
import pytest
from matplotlib.figure import Figure

from spacearm import plots

DPI = 110


def _figure(x, ys, layout="constrained"):
    fig = Figure(figsize=(7.0, 3.0), layout=layout)
    ax = fig.subplots()
    for y in ys:
        ax.plot(x, y, linewidth=1.4)
    return fig, ax


def _png(fig) -> np.ndarray:
    buf = io.BytesIO()
    fig.savefig(buf, dpi=DPI, format="png")
    return mpimg.imread(io.BytesIO(buf.getvalue()))


def _signals(n=100_001, seed=0):
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 10.0, n)
    smooth = 30.0 * np.cos(2 * np.pi * t / 10.0)
    chatter = smooth + 2.0 * np.sign(np.sin(2 * np.pi * 180.0 * t))   # 180 Hz switching
    noisy = np.cumsum(rng.normal(size=n)) * 0.05
    return t, [smooth, chatter, noisy]


@pytest.mark.parametrize("k", [0, 1, 2])
def test_decimated_raster_matches_the_full_one(k):
    """What matplotlib's own rasteriser draws from the kept points is the
    image of the whole line: the same pixels for a smooth and a switching
    torque (to antialiasing), the same ink and envelope for a random walk."""
    t, ys = _signals()
    full = _png(_figure(t, [ys[k]])[0])
    fig, ax = _figure(t, [ys[k]])
    ylim = ax.get_ylim()
    removed = plots.decimate_lines(fig, DPI)
    assert removed > 0.9 * t.size
    assert ax.get_ylim() == ylim
    thin = _png(fig)
    assert thin.shape == full.shape
    diff = np.abs(thin - full).max(axis=-1)
    ink_full, ink_thin = (1.0 - full[..., :3]).sum(), (1.0 - thin[..., :3]).sum()
    assert abs(ink_thin - ink_full) < 0.05 * ink_full
    if k < 2:
        assert diff.max() < 0.25
    else:
        assert (diff > 0.25).sum() < 0.01 * diff.size
        column_ink = lambda img: (img[..., :3] < 0.5).any(axis=(0, 2))   # noqa: E731
        assert (column_ink(thin) == column_ink(full)).all()


def test_each_bin_keeps_its_extremes_and_ends():
    t, ys = _signals(n=50_000, seed=3)
    y = ys[2]
    bins = 400
    keep = plots._bin_extremes(t, y, bins)
    edges = np.linspace(t[0], t[-1], bins + 1)
    kx, ky = t[keep], y[keep]
    assert kx[0] == t[0] and kx[-1] == t[-1]
    assert ky.min() == y.min() and ky.max() == y.max()
    for b in range(0, bins, 37):   # against a direct loop over the bins
        lo, hi = edges[b], edges[b + 1]
        inside = (t >= lo) & (t < hi) if b < bins - 1 else (t >= lo)
        sel = (kx >= lo) & (kx < hi) if b < bins - 1 else (kx >= lo)
        assert ky[sel].min() == y[inside].min()
        assert ky[sel].max() == y[inside].max()
        assert sel.sum() <= 4


@pytest.mark.parametrize("case", ["short", "nan", "descending", "marker"])
def test_lines_it_cannot_thin_are_left_whole(case):
    t, ys = _signals(n=100_001)
    y = ys[1].copy()
    marker = None
    if case == "short":
        t, y = t[:2000], y[:2000]
    elif case == "nan":
        y[500] = np.nan
    elif case == "descending":
        t = t[::-1].copy()
    else:
        marker = "o"
    fig = Figure(figsize=(7.0, 3.0))
    ax = fig.subplots()
    ax.plot(t, y, marker=marker)
    assert plots.decimate_lines(fig, DPI) == 0
    assert ax.get_lines()[0].get_xdata().size == t.size


def test_save_writes_a_figure_without_layout_engine_uncropped_and_whole(tmp_path):
    t, ys = _signals(n=20_001)
    fig, _ = _figure(t, ys, layout=None)
    fig.axes[0].set_ylabel("a label that must not be cut")
    path = plots.save(fig, tmp_path / "plain")
    img = mpimg.imread(path)
    assert path.suffix == ".png" and img.shape[1] < 7.0 * DPI   # cropped to its contents
