"""report.html of the 3-D capture: the controllers compared.

One row per controller flown (``spacearm mission capture-3d --controller
...``): success and its reason, the metrics of docs/mission.md section 10.7
with their units, the momentum check; the comparison figures (joint speeds
and the servicer's attitude over time, every controller on one axis); each
controller's own plots; the gains; the estimation's plot (the same for every
controller: the estimate does not depend on the law after closure).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from spacearm.report import esc, fmt, image, page, table

# (metric path in Capture3DRun.metrics(), column heading with its unit)
COLUMNS = (
    (("success",), "success"),
    (("reason",), "reason"),
    (("t_closure_s",), "closure [s]"),
    (("time_to_rigidise_s",), "time to rigidise [s]"),
    (("peak_contact_force_N",), "peak contact force [N]"),
    (("contact_impulse_N_s",), "contact impulse [N s]"),
    (("peak_hold_force_N",), "peak hold force [N]"),
    (("base_attitude_excursion_deg",), "base attitude excursion [deg]"),
    (("joint_limit_margin_min_deg",), "min joint-limit margin [deg]"),
    (("final_relative_rates", "joint_speed_max_deg_s"), "final joint speed, max [deg/s]"),
    (("final_relative_rates", "base_rate_deg_s"), "final servicer rate [deg/s]"),
    (("energy", "dissipated_J"), "energy dissipated [J]"),
    (("energy", "lost_at_lock_J"), "lost at the lock [J]"),
    (("peak_torque_N_m",), "peak joint torque [N m]"),
    (("momentum", "linear_drift_rel"), "linear momentum drift (rel.)"),
    (("momentum", "angular_drift_rel"), "angular momentum drift (rel.)"),
)
PER_CONTROLLER_PLOTS = (("contact.png", "contact and hold force"),
                        ("base.png", "servicer attitude excursion"),
                        ("torques.png", "joint torques"),
                        ("momentum.png", "momentum change (relative)"))
COMPARE_PLOTS = ("compare-rates.png", "compare-base.png")


def _get(d: dict, path: tuple):
    for k in path:
        if not isinstance(d, dict) or k not in d:
            return None
        d = d[k]
    if isinstance(d, float) and not math.isfinite(d):
        return None
    return d


def summary(run) -> dict:
    """The run's metrics plus the two the table adds: the smallest joint-limit
    margin and the peak joint torque."""
    m = run.metrics()
    m["joint_limit_margin_min_deg"] = float(min(m["joint_limit_margin_deg"].values()))
    m["peak_torque_N_m"] = float(np.abs(run.tau).max())
    return m


def save_compare_plots(runs: dict, out: Path) -> list[str]:
    """The controllers on one axis: the largest joint speed (log scale) and
    the servicer's attitude excursion over time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    files = []
    fig, ax = plt.subplots(figsize=(7, 3.5))
    for name, run in runs.items():
        t = run.t
        ax.semilogy(t, np.degrees(np.abs(run.v[:, 6:]).max(axis=1)) + 1e-9, lw=0.9, label=name)
    sc = next(iter(runs.values())).scenario
    ax.axhline(np.degrees(sc.detumble["rigid_rate"]), color="k", lw=0.7, ls=":",
               label="rigid_rate")
    ax.set_xlim(next(iter(runs.values())).grasp.t[0], None)
    ax.set_xlabel("t [s] (from the grasp's start)")
    ax.set_ylabel("largest joint speed [deg/s]")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "compare-rates.png", dpi=90)
    plt.close(fig)
    files.append("compare-rates.png")
    fig, ax = plt.subplots(figsize=(7, 3.5))
    for name, run in runs.items():
        ax.plot(run.t, run.base_attitude_deg(), lw=0.9, label=name)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("servicer attitude excursion [deg]")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "compare-base.png", dpi=90)
    plt.close(fig)
    files.append("compare-base.png")
    return files


def write_report_3d(runs: dict, path: Path, stage: Path, prefix: dict) -> None:
    """report.html from the runs ({controller: Capture3DRun}), the plots in
    ``stage`` (``prefix[name]`` + a plot's name for each controller's)."""
    first = next(iter(runs.values()))
    sc = first.scenario
    sums = {name: summary(run) for name, run in runs.items()}
    rows = [[name, *(_get(m, p) for p, _ in COLUMNS)] for name, m in sums.items()]
    compare = table(["controller", *(h for _, h in COLUMNS)], rows, left=3)
    g = first.metrics()["grasp_point"]
    intro = (f"<p>{esc(sc.description)} (scenario <b>{esc(sc.name)}</b>, {esc(sc.source)}). "
             f"Capture time t<sub>c</sub> = {fmt(sc.t_capture)} s; the jaws lock "
             f"{fmt(sc.detumble['lock_after'])} s after t<sub>c</sub>; "
             f"{fmt(sc.settings['hold'])} s simulated after t<sub>c</sub>.</p>"
             '<p class="note">Every controller flies the same sensing, estimate and approach; '
             "they differ from closure on (impedance: the compliant capture about the "
             "gripper's pose at closure) or from the lock on (ctc, smc, nsmctc, pd: the "
             "detumble to the lock's posture; damping: the scenario's own [detumble] joint "
             "damping). Internal torques only: the momentum drift is the check "
             "(docs/mission.md section 10.7).</p>")
    sections = [("Controllers compared", compare)]
    figs = [image(stage / f, c) for f, c in
            (("compare-rates.png", "largest joint speed, every controller"),
             ("compare-base.png", "servicer attitude excursion, every controller"))
            if (stage / f).exists()]
    if figs:
        sections.append(("Comparison", "".join(figs)))
    est = (f"<p>Grasp point predicted at t<sub>c</sub> from the estimate at "
           f"{fmt(g.get('from_estimate_at_s'))} s: {fmt(g.get('position_error_m'))} m from the "
           "truth.</p>")
    if (stage / "rates.png").exists():
        est += image(stage / "rates.png", "true and estimated target body rates, 3 sigma")
    sections.append(("Estimation (shared)", est))
    for name in runs:
        figs = "".join(image(stage / (prefix[name] + f), c) for f, c in PER_CONTROLLER_PLOTS
                       if (stage / (prefix[name] + f)).exists())
        gif = prefix[name] + "capture.gif"
        if (stage / gif).exists():   # linked beside the report, not inlined (its size)
            figs += (f'<p>The capture animated (the estimated pose as a ghost): '
                     f'<a href="{esc(gif)}">{esc(gif)}</a>.</p>')
        gains = sums[name].get("gains") or {}
        gtab = table(["gain", "value"], [[k, fmt(v) if not isinstance(v, str) else v]
                                         for k, v in gains.items()]) if gains else \
            "<p>The scenario's [detumble] joint damping: tau = -kd H* qd, kd = " \
            f"{fmt(sc.detumble['kd'])} 1/s.</p>"
        sections.append((f"{name}", gtab + figs))
    path.write_text(page(f"spacearm mission {sc.name}: controllers compared", sections, intro))


__all__ = ["COLUMNS", "save_compare_plots", "summary", "write_report_3d"]
