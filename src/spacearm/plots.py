"""Figures of closed-loop runs: tracking, errors, torques, internals, Lyapunov.

Every function takes one :class:`~spacearm.simulation.SimResult` or several
(with ``labels``), draws into the given ``ax`` / ``axes`` or into a new
figure, and returns the :class:`~matplotlib.figure.Figure`.  New figures are
built with :class:`matplotlib.figure.Figure`, not ``pyplot``: no GUI backend
is needed, nothing is kept alive by pyplot's figure registry, and a script
making many figures does not leak them (``save`` writes PNG through Agg).
Pass axes from ``plt.subplots`` to draw into a figure you show yourself.

Style (the same in every figure, so that a report reads consistently):

* one colour per controller: ``pd``, ``ctc``, ``smc``, ``nsmctc`` have fixed
  colours (:data:`COLORS`, matched on the label, case-insensitively, and on
  the first word of it); other labels take the next colour of
  :data:`PALETTE`; ``colors=`` overrides;
* the reference is a black dashed line;
* angles in degrees (``deg=False``: radians), SI otherwise, units in the axis
  labels by joint type (:mod:`spacearm.units`: a prismatic joint in m, m/s
  and N, never in degrees); one panel per joint, the joint number in the
  panel's title.

>>> fig = plot_tracking([r_ctc, r_nsmctc], ["CTC", "NSMCTC"])
>>> save(fig, "tracking.png")
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from spacearm import units

COLORS = {
    "pd": "#7f7f7f",      # grey
    "ctc": "#1f77b4",     # blue
    "smc": "#2ca02c",     # green
    "nsmctc": "#d62728",  # red
}
PALETTE = ("#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf", "#bcbd22")
REFERENCE = {"color": "black", "linestyle": "--", "linewidth": 1.2, "label": "reference"}
LINEWIDTH = 1.4
PANEL_SIZE = (7.0, 2.6)  # width, height [in] of one panel
PLOT_MAX = 1e100  # |values| drawn at most; larger ones (a run diverging to 1e308) are cut



# -- helpers --------------------------------------------------------------------------

def finite(values, limit: float | None = None) -> np.ndarray:
    """``values`` as floats with the points beyond ``limit`` (default
    :data:`PLOT_MAX`) or not finite as NaN, which matplotlib leaves out: a run
    that diverged to 1e308 still plots up to its failure."""
    v = np.asarray(values, dtype=float)
    lim = PLOT_MAX if limit is None else limit
    with np.errstate(invalid="ignore"):
        return np.where(np.abs(v) <= lim, v, np.nan)


def _as_list(results, labels):
    if not isinstance(results, (list, tuple)):
        results = [results]
    if labels is None:
        labels = [_default_label(r) for r in results]
    elif isinstance(labels, str):
        labels = [labels]
    labels = list(labels)
    if len(labels) != len(results):
        raise ValueError(f"labels: expected {len(results)} labels, got {len(labels)}")
    return list(results), labels


def _default_label(result) -> str:
    ctrl = getattr(result, "controller", None)
    return type(ctrl).__name__ if ctrl is not None else "run"


def colors_for(labels: Sequence[str], colors: dict | Sequence | None = None) -> list[str]:
    """The colour of each label: ``colors`` (dict by label or list), else the
    controller's fixed colour, else the next colour of the palette."""
    if colors is not None and not isinstance(colors, dict):
        colors = list(colors)
        if len(colors) != len(labels):
            raise ValueError(f"colors: expected {len(labels)} colours, got {len(colors)}")
        return colors
    out, spare = [], iter(PALETTE * (len(labels) // len(PALETTE) + 1))
    for lab in labels:
        if colors and lab in colors:
            out.append(colors[lab])
            continue
        key = str(lab).lower()
        first = key.replace("-", " ").replace("_", " ").split()
        if key in COLORS:
            out.append(COLORS[key])
        elif first and first[0] in COLORS:
            out.append(COLORS[first[0]])
        else:
            out.append(next(spare))
    return out


def _panels(n: int, ax, title_fig: str | None = None) -> tuple[Figure, list[Axes]]:
    """n vertically stacked axes (shared time axis), or the caller's."""
    if ax is None:
        fig = Figure(figsize=(PANEL_SIZE[0], PANEL_SIZE[1] * n + 0.4), layout="constrained")
        axes = fig.subplots(n, 1, sharex=True, squeeze=False)[:, 0].tolist()
        if title_fig:
            fig.suptitle(title_fig)
        return fig, axes
    axes = list(np.ravel(ax)) if isinstance(ax, (list, tuple, np.ndarray)) else [ax]
    if len(axes) != n:
        raise ValueError(f"ax: expected {n} axes, got {len(axes)}")
    return axes[0].figure, axes


def _joints(joint, n: int = 2) -> list[int]:
    """The 1-based joints to draw, one panel each (None: all n)."""
    if joint is None:
        return list(range(1, n + 1))
    if isinstance(joint, int) and not isinstance(joint, bool):
        joint = [joint]
    joint = list(joint)
    for j in joint:
        if not (isinstance(j, int) and 1 <= j <= n):
            raise ValueError(f"joint: expected 1 to {n} (or None for all), got {j!r}")
    return joint


def _finish(axes: list[Axes], ylabel, tlim, legend: bool = True) -> None:
    """Label, grid and limit every panel; ``ylabel`` one for all or one per panel;
    a legend on the first panel when it has labelled lines."""
    labels = [ylabel] * len(axes) if isinstance(ylabel, str) or ylabel is None else ylabel
    for a, lab in zip(axes, labels, strict=True):
        if lab is not None:
            a.set_ylabel(lab)
        a.grid(True, alpha=0.3)
        if tlim is not None:
            a.set_xlim(*tlim)
    axes[-1].set_xlabel("time t [s]")
    if legend:
        handles, _ = axes[0].get_legend_handles_labels()
        if handles:
            axes[0].legend(loc="best", fontsize="small", framealpha=0.8)


def _scale(result, joint: int, deg: bool, rate: int) -> tuple[float, str]:
    """(scale, unit) of a position (``rate`` 1: a rate) of ``joint`` (1-based) of
    ``result``: degrees for a revolute joint when ``deg``, metres for a prismatic
    one (:func:`spacearm.units.shown`)."""
    kinds = units.joint_kinds(result, result.q.shape[1] if hasattr(result, "q") else None)
    return units.shown(kinds[joint - 1], deg, rate)


def _effort(result, joint: int) -> tuple[float, str]:
    """(1, unit) of the effort of ``joint``: τ [N m], or a prismatic joint's F [N]."""
    kinds = units.joint_kinds(result, result.q.shape[1] if hasattr(result, "q") else None)
    return 1.0, units.of_kind(kinds[joint - 1]).effort


def _per_joint(results, labels, get, ref, *, joint, ax, ylabel, title, tlim, colors,
               scale=None, mark_failure=True):
    """One panel per joint; ``scale(result, joint) -> (factor, unit)`` of each
    joint's panel (the unit goes into ``ylabel``'s ``{}``; by joint type)."""
    results, labels = _as_list(results, labels)
    joints = _joints(joint, get(results[0]).shape[1] if results else 2)
    fig, axes = _panels(len(joints), ax)
    cols = colors_for(labels, colors)
    ylabels = []
    for a, j in zip(axes, joints, strict=True):
        k, unit = scale(results[0], j) if scale is not None and results else (1.0, "")
        ylabels.append(ylabel(j).format(unit) if callable(ylabel) else ylabel.format(unit))
        if ref is not None and results:
            r0 = results[0]
            a.plot(r0.t, finite(k * ref(r0)[:, j - 1]), **REFERENCE, zorder=3)
        for r, lab, c in zip(results, labels, cols, strict=True):
            a.plot(r.t, finite(k * get(r)[:, j - 1]), color=c, lw=LINEWIDTH, label=lab)
            if mark_failure and not getattr(r, "success", True) and r.t.size:
                a.axvline(r.t[-1], color=c, lw=0.8, ls=":")
        a.set_title(f"{title}, joint {j}")
    _finish(axes, ylabels, tlim)
    return fig


# -- per-joint signals ----------------------------------------------------------------

def plot_tracking(results, labels=None, *, joint=None, ax=None, deg=True, tlim=None,
                  colors=None) -> Figure:
    """Joint angle q against the reference q_d, one panel per joint.

    ``joint``: 1, 2 or None (both); ``ax``: one axis per plotted joint.
    """
    return _per_joint(results, labels, lambda r: r.q, lambda r: r.q_ref, joint=joint, ax=ax,
                      ylabel="q [{}]", title="Position", tlim=tlim, colors=colors,
                      scale=lambda r, j: _scale(r, j, deg, 0))


def plot_velocity(results, labels=None, *, joint=None, ax=None, deg=True, tlim=None,
                  colors=None) -> Figure:
    """Joint rate qd against the reference rate qd_d."""
    return _per_joint(results, labels, lambda r: r.qd, lambda r: r.qd_ref, joint=joint, ax=ax,
                      ylabel="q' [{}]", title="Velocity", tlim=tlim, colors=colors,
                      scale=lambda r, j: _scale(r, j, deg, 1))


def plot_error(results, labels=None, *, joint=None, ax=None, deg=True, tlim=None,
               colors=None) -> Figure:
    """Tracking error e = q - q_d (paper eq. 4)."""
    fig = _per_joint(results, labels, lambda r: r.e, None, joint=joint, ax=ax,
                     ylabel="e [{}]", title="Tracking error", tlim=tlim, colors=colors,
                     scale=lambda r, j: _scale(r, j, deg, 0))
    for a in fig.axes:
        a.axhline(0.0, **{**REFERENCE, "label": None, "linewidth": 0.8})
    return fig


def plot_error_rate(results, labels=None, *, joint=None, ax=None, deg=True, tlim=None,
                    colors=None) -> Figure:
    """Rate of the tracking error e' = qd - qd_d (paper eq. 5)."""
    fig = _per_joint(results, labels, lambda r: r.ed, None, joint=joint, ax=ax,
                     ylabel="e' [{}]", title="Tracking error rate", tlim=tlim,
                     colors=colors, scale=lambda r, j: _scale(r, j, deg, 1))
    for a in fig.axes:
        a.axhline(0.0, **{**REFERENCE, "label": None, "linewidth": 0.8})
    return fig


def plot_torque(results, labels=None, *, joint=None, ax=None, tlim=None,
                colors=None) -> Figure:
    """Applied joint torque tau [N m] (after the actuator); a prismatic joint's
    force F [N]."""
    def ylabel(j):
        r0 = results[0] if isinstance(results, (list, tuple)) else results
        kinds = units.joint_kinds(r0, r0.q.shape[1])
        return "F [{}]" if kinds[j - 1] == "prismatic" else "τ [{}]"

    return _per_joint(results, labels, lambda r: r.tau, None, joint=joint, ax=ax,
                      ylabel=ylabel, title="Torque", tlim=tlim, colors=colors,
                      scale=_effort)


# -- internals and Lyapunov -----------------------------------------------------------

def _split_internal(result, name: str) -> tuple[str, int | None, str | None]:
    """(quantity, joint (1-based) or None, unit or None) of a logged name, read
    off the declaration of the result's controller (its ``LOG``)."""
    from spacearm.controllers.base import split_log_name

    layout = getattr(result.controller, "LOG", None)
    if layout is None:
        return name, None, None
    stem, j = split_log_name(layout, name)
    return stem, j, layout.unit(stem)


def plot_internals(results, names: Sequence[str], labels=None, *, ax=None, tlim=None,
                   colors=None) -> Figure:
    """Logged controller quantities (``result.internals``), one panel per name.

    ``names`` such as ``("kp1", "kp2", "kd1", "kd2")`` or
    ``("lam1_1", "lam2_1")``: what the controllers log (their ``LOG``,
    ``controller.log_names()``), with the units they declare; a controller
    that does not log a quantity draws nothing in its panel.
    """
    results, labels = _as_list(results, labels)
    if isinstance(names, str):
        names = [names]
    names = list(names)
    logged = {n for r in results for n in r.internals}
    for n in names:
        if n not in logged:
            raise ValueError(f"names: {n!r} is not logged; expected one of "
                             f"{', '.join(sorted(logged))}")
    fig, axes = _panels(len(names), ax)
    cols = colors_for(labels, colors)
    for a, n in zip(axes, names, strict=True):
        stem, j, unit = _split_internal(next(r for r in results if n in r.internals), n)
        for r, lab, c in zip(results, labels, cols, strict=True):
            if n in r.internals:   # a controller that does not log it draws nothing
                a.plot(r.t, finite(r.internals[n]), color=c, lw=LINEWIDTH, label=lab)
        a.set_title(f"{stem}, joint {j}" if j else stem)
        a.set_ylabel(f"{stem} [{unit}]" if unit else stem)
    _finish(axes, None, tlim, legend=len(results) > 1)
    return fig


def plot_lyapunov(results, labels=None, *, ax=None, tlim=None, colors=None,
                  log=False) -> Figure:
    """V = 1/2 s^T M s (paper eq. 62) and its rate V' (eq. 63), two panels.

    ``log=True`` draws V on a logarithmic axis.
    """
    from spacearm.metrics import lyapunov

    results, labels = _as_list(results, labels)
    fig, axes = _panels(2, ax)
    cols = colors_for(labels, colors)
    for r, lab, c in zip(results, labels, cols, strict=True):
        V, Vd = lyapunov(r)
        axes[0].plot(r.t, finite(V), color=c, lw=LINEWIDTH, label=lab)
        axes[1].plot(r.t, finite(Vd), color=c, lw=LINEWIDTH, label=lab)
    axes[1].axhline(0.0, **{**REFERENCE, "label": None, "linewidth": 0.8})
    axes[0].set_title("Lyapunov function V = ½ sᵀ M s")
    axes[1].set_title("Its rate V'")
    if log:
        axes[0].set_yscale("log")
    _finish(axes, ("V [J]", "V' [W]"), tlim, legend=len(results) > 1)
    return fig


# -- output ---------------------------------------------------------------------------

def clip_lines(fig: Figure, limit: float = PLOT_MAX) -> int:
    """Blank (NaN) the points of every line of ``fig`` beyond ``limit`` or not
    finite, and rescale the axes: matplotlib cannot place ticks on a range of
    1e308.  Returns the number of points blanked."""
    blanked = 0
    for a in fig.axes:
        changed = False
        for line in a.get_lines():
            x = np.asarray(line.get_xdata(), dtype=float)
            y = np.asarray(line.get_ydata(), dtype=float)
            if x.size == 0 or x.shape != y.shape:
                continue
            bad = ~(np.abs(y) <= limit) | ~(np.abs(x) <= limit)
            if bad.any():
                blanked += int(bad.sum())
                line.set_data(np.where(bad, np.nan, x), np.where(bad, np.nan, y))
                changed = True
        if changed:
            a.relim()
            a.autoscale_view()
    return blanked


def _bin_extremes(x: np.ndarray, y: np.ndarray, bins: int) -> np.ndarray:
    """Mask of the points M4 keeps: in each of ``bins`` equal x-intervals the
    first, last, lowest and highest point (x ascending, all finite)."""
    n = x.size
    cut = np.searchsorted(x, np.linspace(x[0], x[-1], bins + 1)[1:-1])
    starts = np.unique(np.concatenate([[0], cut]))
    starts = starts[starts < n]
    ends = np.append(starts[1:], n)
    seg = np.repeat(np.arange(starts.size), ends - starts)
    keep = np.zeros(n, dtype=bool)
    keep[starts] = True
    keep[ends - 1] = True
    for extreme in (np.minimum.reduceat(y, starts), np.maximum.reduceat(y, starts)):
        at = np.flatnonzero(y == extreme[seg])
        keep[at[np.unique(seg[at], return_index=True)[1]]] = True   # the first of each bin
    return keep


def decimate_lines(fig: Figure, dpi: float, per_pixel: float = 3.0) -> int:
    """Thin the long lines of ``fig`` to what a raster at ``dpi`` can show.

    M4 decimation (Jugel et al., VLDB 2014): a line with more than 8 points
    per bin, ``per_pixel`` bins per pixel column of its axes, keeps in each
    bin its first, last, lowest and highest point, so that the drawn
    envelope is the same.  A 10 s run logged at 0.1 ms (100 001 points) is
    drawn from about 7 000 per panel, which halves the time of a figure;
    the images differ in the antialiasing of the edges of a dense
    (chattering, noisy) line.  Lines with markers, non-finite
    points or x not ascending are left as they are.  Returns the number of
    points removed."""
    removed = 0
    for a in fig.axes:
        bins = int(per_pixel * a.get_position().width * fig.get_figwidth() * dpi) + 1
        for line in a.get_lines():
            x = np.asarray(line.get_xdata(), dtype=float)
            y = np.asarray(line.get_ydata(), dtype=float)
            if (x.shape != y.shape or x.ndim != 1 or x.size < 8 * bins
                    or line.get_marker() not in (None, "", " ", "None")
                    or not (np.isfinite(x).all() and np.isfinite(y).all())
                    or np.any(np.diff(x) < 0)):
                continue
            keep = _bin_extremes(x, y, bins)
            removed += int(x.size - keep.sum())
            line.set_data(x[keep], y[keep])
    return removed


def save(fig: Figure, path: str | Path, *, dpi: int = 110) -> Path:
    """Write ``fig`` (format from the suffix, PNG by default) and close it.

    Points beyond :data:`PLOT_MAX` or not finite are not drawn
    (:func:`clip_lines`); in a raster format, long lines are drawn from
    their per-pixel extremes (:func:`decimate_lines`).  A figure with a
    layout engine (the ones of this module: constrained) is drawn once; one
    without is cropped to its contents (``bbox_inches="tight"``, which draws
    it twice)."""
    path = Path(path)
    if not path.suffix:
        path = path.with_suffix(".png")
    clip_lines(fig)
    if path.suffix.lower() in (".png", ".jpg", ".jpeg", ".tif", ".tiff", ".webp"):
        decimate_lines(fig, dpi)
    # PNG at zlib level 3: 40 % less time than the default 6, 9 % more bytes
    extra = {"pil_kwargs": {"compress_level": 3}} if path.suffix.lower() == ".png" else {}
    if fig.get_layout_engine() is None:
        fig.savefig(path, dpi=dpi, bbox_inches="tight", **extra)
    else:
        fig.savefig(path, dpi=dpi, **extra)
    if "matplotlib.pyplot" in sys.modules:  # a pyplot figure: drop it from the registry
        sys.modules["matplotlib.pyplot"].close(fig)
    return path


__all__ = ["COLORS", "PALETTE", "clip_lines", "colors_for", "decimate_lines", "finite",
           "plot_error", "plot_error_rate", "plot_internals", "plot_lyapunov", "plot_torque",
           "plot_tracking", "plot_velocity", "save"]
