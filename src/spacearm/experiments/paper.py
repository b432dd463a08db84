"""Every experiment of the paper's section 4, our figures beside its claims.

:func:`reproduce` runs the run matrix of :mod:`.runs` on the packaged
``paper`` and ``paper-uncertain`` scenarios (or copies of them) at the
scenarios' sample time (0.1 ms: the paper's Simulink model was most likely
continuous), the sample-time sweep, the re-tests, and (``sensitivity=True``)
the sensitivity study of :mod:`.sensitivity`; judges every claim by its rule
(:mod:`.claims`); writes the counterparts of Figs. 4-17, ``metrics.json`` and
a self-contained ``report.html``.  This module orchestrates and renders; it
holds no run definition and no verdict.
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

from spacearm import plots
from spacearm.controllers import CONTROLLERS
from spacearm.experiments import claims as cl
from spacearm.experiments import failures
from spacearm.experiments.claims import tuned_spec
from spacearm.experiments.cost import SECOND_PROCESS, cost_per_step
from spacearm.experiments.runs import (
    SWEEP_RUNS,
    SWEEP_TS,
    Experiment,
    execute,
    gas_specs,
    gas_table,
    listed,
    paper_specs,
    run_line,
    sweep_specs,
    sweep_table,
)
from spacearm.output import start_child
from spacearm.report import esc, fmt, image, page, table, verdict
from spacearm.scenarios import Scenario, load_scenario

# the figures drawn from the second process's results (the rest can be written
# while it still works)
SWEEP_FIGURE = "ts_sweep.png"   # drawn by the second process when it runs the sweep
TUNED_FIGURE = "fig07_nsmctc_after_lm.png"   # and this one when it makes the tuned run
LATE_FIGURES = (TUNED_FIGURE, SWEEP_FIGURE)


def _figures(runs: dict[tuple, Experiment], sweep: list[dict] | None, out: Path,
             late: bool | None = None, share: tuple[int, int] = (0, 1),
             drawn: tuple[str, ...] = ()) -> list[tuple[int, str, str, str]]:
    """Write the figures; returns (place, file, caption, paper figure), ``place``
    being the figure's rank in the report.  ``late``: only the figures of
    :data:`LATE_FIGURES` (True), only the others (False), all (None).
    ``share = (i, k)``: of those, draw only every k-th from the i-th (the
    list returned is all of them); ``drawn``: files already written (listed,
    not drawn)."""
    figs: list[tuple[int, str, str, str]] = []
    place = 0

    def add(draw, name, caption, paper_fig="", made=True):
        nonlocal place
        place += 1
        if made and (late is None or (name in LATE_FIGURES) == late):
            if name not in drawn and len(figs) % share[1] == share[0]:
                plots.save(draw(), out / name)
            figs.append((place, name, caption, paper_fig))

    def R(scn, label, traj="sine"):
        return runs[(scn, traj, label)].result

    p, u, tr = "paper", "paper-uncertain", cl.TUNE_ROLE
    add(lambda: plots.plot_torque([R(p, "SMC (sin)"), R(p, "SMC, slope 2000/s")],
                                  ["SMC (sin), slope 100/s", "SMC, slope 2000/s"]),
        "fig04_smc_torque.png", "SMC output torque, paper scenario: the paper's sin switching "
        "with Lambda = 100 and with the equivalent slope 2000 1/s", "Fig. 4")
    add(lambda: plots.plot_error([R(p, "CTC"), R(p, "NSMCTC")], ["CTC", "NSMCTC"]),
        "fig05_ctc_error.png", "Tracking error of CTC (Kp = Kd = 12.5) and of NSMCTC (\"the "
        "proposed CTC\"), paper scenario", "Fig. 5")
    add(lambda: plots.plot_torque([R(tr, "NSMCTC")], ["NSMCTC before LM"]),
        "fig06_nsmctc_before_lm.png", f"NSMCTC with the paper's numbers before the "
        f"Levenberg-Marquardt tuning, {tr}: torque", "Fig. 6")
    add(lambda: plots.plot_torque([R(tr, cl.TUNED_LABEL)], ["NSMCTC after LM"]),
        TUNED_FIGURE, f"NSMCTC after the Levenberg-Marquardt tuning of its "
        f"initial gains and network, {tr}: torque", "Fig. 7",
        made=(tr, "sine", cl.TUNED_LABEL) in runs)
    add(lambda: plots.plot_tracking([R(p, "NSMCTC")], ["NSMCTC"], joint=None),
        "fig08_position.png", "Position q against q_d, NSMCTC", "Fig. 8")
    add(lambda: plots.plot_velocity([R(p, "NSMCTC")], ["NSMCTC"]), "fig09_velocity.png",
        "Velocity q' against q'_d, NSMCTC", "Fig. 9")
    add(lambda: plots.plot_error([R(p, "NSMCTC")], ["NSMCTC"]), "fig10_error.png",
        "Tracking error e = q - q_d, NSMCTC, sinusoid", "Fig. 10")
    add(lambda: plots.plot_tracking([R(p, "NSMCTC", "poly")], ["NSMCTC"]),
        "fig11_poly_tracking.png", "NSMCTC tracking of the quintic polynomial reference",
        "Fig. 11")
    add(lambda: plots.plot_error([R(p, "NSMCTC", "poly")], ["NSMCTC"]), "fig12_poly_error.png",
        "Tracking error on the polynomial reference", "Fig. 12")
    def cmp_runs():
        return [R(u, "CTC"), R(u, "NSMCTC")]

    cmp_labels = ["CTC", "NSMCTC"]
    add(lambda: plots.plot_torque(cmp_runs(), cmp_labels), "fig13_cmp_torque.png",
        "Torque under uncertainty (link-2 mass +30 %, sine disturbance): CTC vs NSMCTC",
        "Fig. 13")
    add(lambda: plots.plot_tracking(cmp_runs(), cmp_labels), "fig14_cmp_position.png",
        "Position under uncertainty: CTC vs NSMCTC", "Fig. 14")
    add(lambda: plots.plot_velocity(cmp_runs(), cmp_labels), "fig15_cmp_velocity.png",
        "Velocity under uncertainty: CTC vs NSMCTC", "Fig. 15")
    add(lambda: plots.plot_error(cmp_runs(), cmp_labels), "fig16_cmp_error.png",
        "Tracking error under uncertainty: CTC vs NSMCTC", "Fig. 16")
    add(lambda: plots.plot_error_rate(cmp_runs(), cmp_labels), "fig17_cmp_error_rate.png",
        "Rate of the tracking error under uncertainty: CTC vs NSMCTC", "Fig. 17")
    add(lambda: plots.plot_internals([R(u, "NSMCTC")], ["kp1", "kp2", "kd1", "kd2"],
                                     ["NSMCTC"]),
        "adapted_gains.png", "NSMCTC adapted gains Kp, Kd (eq. 47-52), paper-uncertain", "")
    add(lambda: plots.plot_internals([R(u, "NSMCTC"), R(u, "NSMCTC, eta_w = 5 (ours)")],
                                     ["tau_nn1", "tau_nn2"],
                                     ["eta_w = 0.05 (paper)", "eta_w = 5"]),
        "network_torque.png", "NSMCTC network torque tau_NN, learning the residual delta", "")
    add(lambda: plots.plot_lyapunov([R(p, "NSMCTC, initial error")], ["NSMCTC"], log=True),
        "lyapunov_paper.png", "V = 1/2 s^T M s and V' from an initial error of 0.1 rad, "
        "paper scenario (eq. 62-63)", "sec. 3.6")
    add(lambda: plots.plot_lyapunov([R(u, "NSMCTC")], ["NSMCTC"]), "lyapunov_uncertain.png",
        "V and V' under uncertainty, starting on the reference", "sec. 3.6")
    add(lambda: plots.plot_error([R(u, lab) for lab in ("NSMCTC", "NSMCTC, eta_w = 5 (ours)",
                                                        "NSMCTC, no network",
                                                        "NSMCTC, nothing adapted")],
                                 ["NSMCTC (paper)", "eta_w = 5 (ours)", "no network",
                                  "nothing adapted"]),
        "ablation_error.png", "Ablation under uncertainty: what each adaptive part contributes",
        "")
    add(lambda: plots.plot_tracking([R(u, "NSMCTC literal")], ["NSMCTC literal"]),
        "literal_tracking.png", "The printed equations taken literally (model feed-forward "
        "twice, eq. 44's product), paper-uncertain", "")
    add(lambda: _sweep_figure(sweep), SWEEP_FIGURE, "Sample-time sweep: worst-joint RMSE and "
        "chattering (RMS of the torque residual above the cut-off) against Ts; a missing "
        "point is a run that diverged", "")
    return figs


class _Recorder:
    """Stands in for :mod:`spacearm.plots` in a dry run of :func:`_figures`:
    every plot returns the results it was given, ``save`` keeps them by file
    name; nothing is drawn."""

    def __init__(self):
        self.used: dict[str, list] = {}

    def save(self, results, path) -> None:
        self.used[Path(path).name] = list(results)

    def __getattr__(self, name):
        return lambda results, *args, **kwargs: results


def _figure_failures(runs: dict[tuple, Experiment], sweep) -> tuple[list, dict]:
    """(missing figures with why, {figure: labels of the failed runs it is drawn
    from}), by a dry run of :func:`_figures` (for :mod:`.failures`)."""
    global plots
    rec, real = _Recorder(), plots
    plots = rec
    try:
        made = {f[1] for f in _figures(runs, sweep, Path("."), drawn=(SWEEP_FIGURE,))}
    finally:
        plots = real
    missing = [] if TUNED_FIGURE in made else [
        (TUNED_FIGURE, "no tuned run: the Levenberg-Marquardt tuning did not give one")]
    labels = {id(ex.result): f"{ex.spec.role} {ex.spec.trajectory} {ex.label}"
              for ex in runs.values() if ex.result is not None}
    failed = {name: [labels.get(id(r), "?") for r in used
                     if r is not None and not getattr(r, "success", True)]
              for name, used in rec.used.items()}
    return missing, {name: r for name, r in failed.items() if r}


def _figures_in_two(runs: dict[tuple, Experiment], sweep: list[dict] | None, out: Path,
                    late: bool) -> list[tuple[int, str, str, str]]:
    """:func:`_figures`, drawn by this process and by a forked copy of it,
    half each (matplotlib's drawing is Python, one core per process; the
    copy shares the runs without pickling them).  If the copy fails, or
    there is no fork, this process draws its half too."""
    from spacearm.output import fork_child

    child = fork_child(lambda: _figures(runs, sweep, out, late=late, share=(1, 2)))
    if child is None:
        return _figures(runs, sweep, out, late=late)
    figs = _figures(runs, sweep, out, late=late, share=(0, 2))
    try:
        ok = child.wait(timeout=600.0) == 0
    except subprocess.TimeoutExpired:
        child.kill()
        child.wait()
        ok = False
    if not ok:
        _figures(runs, sweep, out, late=late, share=(1, 2))
    return figs


def _sweep_figure(rows: list[dict]):
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure
    from matplotlib.ticker import NullLocator

    fig = Figure(figsize=(10, 7), layout="constrained")
    axes = fig.subplots(2, 2)
    for col, role in enumerate(("paper", "paper-uncertain")):
        for label in SWEEP_RUNS:
            pts = sorted((r["sample_time"], r) for r in rows
                         if r["scenario"] == role and r["controller"] == label)
            ts = [t * 1e3 for t, r in pts if r["success"]]
            rm = [max(r["rmse"]) for _, r in pts if r["success"]]
            ch = [max(r["chattering_rms"]) for _, r in pts if r["success"]]
            line = axes[0, col].loglog(ts, rm, "o-", label=label)[0]
            axes[1, col].loglog(ts, [max(c, 1e-12) for c in ch], "o-", color=line.get_color(),
                                label=label)
        axes[0, col].set_title(f"{role}: RMSE (worst joint)")
        axes[1, col].set_title(f"{role}: chattering")
        axes[0, col].set_ylabel("RMSE [rad]")
        axes[1, col].set_ylabel("torque residual above cut-off, RMS [N m]")
        for a in axes[:, col]:
            a.set_xlabel("Ts [ms]")
            a.grid(True, which="major", alpha=0.3)
            a.grid(True, which="minor", axis="x", alpha=0.15)
            # no minor ticks on a y range of many decades (there they are a
            # hundred labels to lay out, a second of drawing); on less than
            # a few decades they carry the labels
            lo, hi = a.get_ylim()
            if lo > 0 and hi / lo > 1e4:
                a.yaxis.set_minor_locator(NullLocator())
            a.invert_xaxis()
    axes[0, 0].legend(fontsize=7)
    return fig


def start_sidecar(nominal: str, uncertain: str) -> subprocess.Popen:
    """Start the second process before the run is planned: it imports its
    modules (about a second of CPU, on the core the planning leaves idle),
    then waits for :func:`reproduce` to send it its output path.  It runs
    nothing before that; the command ends it on an error or an interrupt,
    and it ends by itself when this process is gone."""
    cmd = [sys.executable, "-m", "spacearm.experiments.sidecar", nominal, uncertain, "-",
           str(os.getpid())]
    # started through spacearm.output, which ends it with the command (error, interrupt)
    return start_child(cmd, stdin=subprocess.PIPE, stdout=subprocess.DEVNULL,
                       stderr=subprocess.PIPE)


def _start_sidecar(nominal: str, uncertain: str, out: Path, proc=None):
    """(process, path of its JSON): ``proc`` started by :func:`start_sidecar`
    and told its path now, or a new one."""
    path = out / ".sidecar.json"
    if proc is None:
        proc = start_sidecar(nominal, uncertain)
    try:
        proc.stdin.write(f"{path}\n".encode())
        proc.stdin.close()
    except OSError:   # it is gone already: _finish_sidecar reports it
        pass
    proc.stdin = None   # communicate() must not flush the closed pipe
    return proc, path


def _finish_sidecar(job) -> tuple:
    """(cost, tune, sweep, gas, tuned) from the second process; Nones if it
    failed (``tuned``: the metrics and seconds of the tuned run, or None if
    it did not make it)."""
    proc, path = job
    _, err = proc.communicate()
    try:
        if proc.returncode != 0:
            raise RuntimeError(err.decode(errors="replace").strip().splitlines()[-1:])
        doc = json.loads(path.read_text())
        doc["cost"]["method"] += ("; measured in the two processes of the run, "
                                  f"{', '.join(SECOND_PROCESS)} in the second")
        return doc["cost"], doc["tune"], doc["sweep"], doc["gas"], doc.get("tuned")
    except (OSError, ValueError, KeyError, RuntimeError) as exc:  # the report says so
        print(f"cost per step, tuning and sample-time sweep not measured: {exc}",
              file=sys.stderr)
        return None, None, None, None, None
    finally:
        path.unlink(missing_ok=True)


def run_experiments(scs: dict[str, Scenario], progress: Callable[[str], None], *,
                    sweep: bool = True, parallel: bool = True) -> dict[tuple, Experiment]:
    """The run matrix, the re-tests and (``sweep``) the sample-time sweep (which
    otherwise runs in the second process)."""
    specs = paper_specs(scs)
    if sweep:
        specs += sweep_specs(scs) + gas_specs()
    return execute(scs, specs, progress, parallel=parallel)


def reproduce(out: Path, scenarios: dict[str, str] | None = None,
              progress: Callable[[str], None] = print, measure_cost: bool = True,
              sensitivity: bool = False, sidecar: subprocess.Popen | None = None) -> dict:
    """Run every experiment, write figures, ``metrics.json`` and ``report.html``.

    ``scenarios`` maps the two roles (``paper``, ``paper-uncertain``) to a
    packaged name or a TOML path.  ``sensitivity`` adds the sensitivity
    study (minutes).  ``sidecar``: the second process, started early by
    :func:`start_sidecar` on the same scenarios.  Returns the metrics document.
    """
    from spacearm.output import write_json

    t_start = time.perf_counter()
    names = {"paper": "paper", "paper-uncertain": "paper-uncertain", **(scenarios or {})}
    scs = {role: load_scenario(src) for role, src in names.items()}
    # the cost measurement, the LM tuning and the sample-time sweep run in a
    # second process, on the other core, while this one runs the experiments
    job = (_start_sidecar(scs["paper"].source, scs["paper-uncertain"].source, out, sidecar)
           if measure_cost else None)
    here = None
    if job is not None:  # the cost of the controllers whose kernels this process compiles
        here = cost_per_step(scs["paper"],
                             names=[c for c in CONTROLLERS if c not in SECOND_PROCESS])
    runs = run_experiments(scs, progress, sweep=job is None)
    # the figures of this process's runs, while the second process still works
    early = _figures_in_two(runs, None, out, late=False) if job else []
    cost, tune, sweep, gas, tuned = _finish_sidecar(job) if job else (None,) * 5
    if cost is not None and here is not None:   # in the order of the registry
        both = {**here["ns_per_step"], **cost["ns_per_step"]}
        cost["ns_per_step"] = {c: both[c] for c in CONTROLLERS if c in both}
    sweep_by_sidecar = sweep is not None and (out / SWEEP_FIGURE).is_file()
    if sweep is None:  # no second process, or it failed: run them here
        if job is not None:
            runs.update(execute(scs, sweep_specs(scs) + gas_specs(), progress))
        sweep, gas = sweep_table(runs), gas_table(runs)
    progress(f"sample-time sweep: {len(sweep)} runs")
    failures.annotate_sweep(scs, sweep)   # what the sample-time check predicts per point
    spec = tuned_spec(tune)
    tuned_by_sidecar = (spec is not None and tuned is not None
                        and (out / TUNED_FIGURE).is_file())
    if tuned_by_sidecar:   # run and drawn there: its metrics
        runs[spec.key] = Experiment(spec, None, tuned["metrics"])
        progress(run_line(spec, tuned["metrics"], tuned["seconds"]))
    elif spec is not None:
        runs.update(execute(scs, [spec], progress))
    if cost:
        progress("cost per control step: " + ", ".join(
            f"{k} {v:.0f} ns" for k, v in cost["ns_per_step"].items()))
    if tune and "error" not in tune:
        progress(f"Levenberg-Marquardt on {tune['scenario']}: held-out RMSE "
                 f"{fmt(tune['rmse_test_before'])} -> {fmt(tune['rmse_test_after'])} rad")
    search = cl.convergence_search({k: v for k, v in runs.items() if not v.spec.tag})
    claims = cl.judge_all(cl.Context(runs, cost, tune, search, gas))
    sens = None
    if sensitivity:
        from spacearm.experiments.sensitivity import run_sensitivity

        sens = run_sensitivity(names, claims, cost, tune, progress)
    # the second process drew the sweep's figure when it ran the sweep, and
    # Fig. 7 when it made the tuned run
    drawn = tuple(name for name, there in ((SWEEP_FIGURE, sweep_by_sidecar),
                                           (TUNED_FIGURE, tuned_by_sidecar)) if there)
    rest = _figures(runs, sweep, out, late=None if job is None else True, drawn=drawn)
    figs = [f[1:] for f in sorted(early + rest)]
    progress(f"figures: {len(figs)} written")
    failed = failures.collect(scs, runs, claims, *_figure_failures(runs, sweep),
                              untuned=None if measure_cost else TUNED_FIGURE)
    doc = {
        "scenarios": {role: sc.source for role, sc in scs.items()},
        "sample_time": {role: sc.sample_time for role, sc in scs.items()},
        "runs": [{"scenario": e.spec.role, "trajectory": e.spec.trajectory,
                  "controller": e.label, **e.metrics} for e in runs.values()
                 if listed(e)],
        "claims": claims,
        "sample_time_sweep": sweep,
        "exact_model_tail_error": gas,
        "convergence_search": search,
        "cost_per_step": cost,
        "levenberg_marquardt": tune,
        "machine": {"platform": platform.platform(), "python": platform.python_version()},
        "failures": failed,
    }
    if sens is not None:
        doc["sensitivity"] = sens
    write_json(out / "metrics.json", doc)
    elapsed = time.perf_counter() - t_start
    _write_report(out, scs, runs, figs, claims, sweep, search, cost, sens, elapsed, failed)
    progress(f"report written ({elapsed:.1f} s)")
    return doc


# --- rendering --------------------------------------------------------------

def _metrics_table(runs) -> str:
    header = ["scenario", "trajectory", "controller", "status", "RMSE [rad]", "max |e| [rad]",
              "convergence [s]", "TV [N m/s]", "chattering [N m]", "residual TV [N m/s]",
              "peak τ [N m]"]
    rows = []
    for (scn, traj, label), ex in runs.items():
        if not listed(ex):
            continue
        m = ex.metrics
        rows.append([scn, traj, label, "ok" if m["success"] else "failed: " + m["message"],
                     m.get("rmse"), m.get("max_abs_error"), m.get("convergence_time"),
                     m.get("chattering_tv"), m.get("chattering_rms"), m.get("residual_tv"),
                     m.get("peak_torque")])
    return table(header, rows, left=4)


def _sweep_html(sweep: list[dict]) -> str:
    rows = []
    for r in sorted(sweep, key=lambda r: (r["scenario"], SWEEP_RUNS.index(r["controller"]),
                                          -r["sample_time"])):
        rows.append([r["scenario"], r["controller"], f"{r['sample_time'] * 1e3:g}",
                     "ok" if r["success"] else r["message"], r.get("check", ""), r["rmse"],
                     r["chattering_rms"], r["residual_tv"]])
    return (table(["scenario", "controller", "Ts [ms]", "status", "sample-time check",
                   "RMSE [rad]", "chattering [N m]", "residual TV [N m/s]"], rows, left=5)
            + "<p class=note>Each controller at " + ", ".join(f"{t * 1e3:g}" for t in SWEEP_TS)
            + " ms, one RK4 step per period, 10 s (one period of the reference). Chattering: RMS "
            "of the torque minus the model torque of the reference, above the cut-off. A law "
            "has reached its continuous-time behaviour where its row stops changing as Ts "
            "falls; it breaks where the run diverges.</p>")


def _search_html(search: list[dict]) -> str:
    rows = [[c["scenario"], c["trajectory"], c["initial_state"], c["definition"], c["times"]]
            for c in search]
    return (table(["scenario", "trajectory", "initial state", "definition", "time [s]"], rows,
                  left=4)
            + "<p class=note>The natural initial states (at rest at q = 0, at rest at the first "
            "reference sample) coincide: both references start at rest at 0. The paper's "
            "4.999, 4.994 and 5.002 s are matched within 0.01 s only where the claims table "
            "says so.</p>")


def _sensitivity_html(sens: list[dict], claims: list[dict]) -> str:
    keys = [c["key"] for c in claims]
    base = {c["key"]: c["verdict"] for c in claims}
    rows = [["baseline", "", "our choices"] + [verdict(base[k]) for k in keys]]
    for entry in sens:
        for alt in entry["alternatives"]:
            setting = alt["setting"] + (f" (not run: {alt['error']})" if "error" in alt else "")
            rows.append([esc(entry["value"]), esc(alt["alternative"]), esc(setting)]
                        + [verdict(alt["verdicts"].get(k, "–"))
                           + ("*" if k in alt["depends"] else "") for k in keys])
    depends = sorted({k for e in sens for k in e["depends"]}, key=keys.index)
    robust = [k for k in keys if k not in depends]
    why = "; ".join(f"{k}: {', '.join(e['value'] for e in sens if k in e['depends'])}"
                    for k in depends)
    body = table(["value", "alternative", "setting", *keys], rows, left=3, raw=True)
    body += (f"<p class=note>* the verdict differs from the baseline's. <b>Verdicts that hold "
             f"whatever we chose:</b> {esc(', '.join(robust)) or 'none'}. <b>Verdicts that "
             f"depend on our choices:</b> {esc(why) or 'none'}. The cost per step and the "
             "Levenberg-Marquardt tuning are not repeated (their verdicts, and Fig. 7's tuned "
             "initial values, are the baseline's).</p>")
    return body


def _failures_html(failed: dict | None) -> str:
    """The report's top line: what could not be judged (nothing when all ran)."""
    found = failures.lines(failed or {})
    if not found:
        return ""
    return ("<p class=note style='border:2px solid #b00;padding:0.5em'><b>Not everything "
            "could be judged</b> (<code>spacearm reproduce</code> exited with 1):<br>"
            + "<br>".join(esc(line) for line in found) + "</p>")


def _write_report(out, scs, runs, figs, claims, sweep, search, cost, sens, elapsed,
                  failed=None) -> None:
    intro = _failures_html(failed) + (
        "<p class=note>Reproduction of section 4 of <i>Intelligent and Robust Control of Space "
        "Manipulator for Sustainable Removal of Space Debris</i> with spacearm, at a sample time "
        f"of {scs['paper'].sample_time * 1e3:g} ms (the paper's Simulink model was most likely "
        "continuous) with the paper's numbers as given: Lambda = [100, 0.05] (2000 1/s, no "
        "bound), A, alpha, K_i0, Kp = Kd = 12.5, k1 = k2 = 100, eta = 0.7 per second, and "
        "alpha = 0.05 as the network's rate in eq. (42). Our own choices (eta_w = 5, the "
        "projection boxes, the hidden layer, the arm, the disturbance frequency, the polynomial, "
        "the initial state) are named and shown beside. Every verdict is computed by the rule "
        "in its row; where our numbers disagree with the paper's, the verdict says so. Readings "
        "of the equations: <code>docs/paper-notes.md</code>.</p>")
    tally = {w: [c["claim"] for c in claims if c["verdict"] == w]
             for w in ("agrees", "partly", "differs", "undetermined")}
    intro += ("<p class=note><b>Where we disagree with the paper</b> (verdict differs): "
              + esc("; ".join(tally["differs"]) or "nowhere") + ". Partly: "
              + esc("; ".join(tally["partly"]) or "none") + ". Agrees: "
              + esc("; ".join(tally["agrees"]) or "none") + ".</p>")
    sc_rows = []
    for role, sc in scs.items():
        d = sc.doc
        sc_rows.append([role, sc.source, d["scenario"]["description"],
                        f"m = {d['arm']['m']}, l = {d['arm']['l']}, lc = {d['arm']['lc']}, "
                        f"I = {d['arm']['I']}, g = {d['arm']['g']}",
                        f"mass × {d['plant']['mass_scale']}",
                        f"T_d = {d['disturbance']['amplitude']} N m at {d['disturbance']['omega']} "
                        "rad/s", f"{sc.sample_time * 1e3:g} ms"])
    sections = [
        ("Scenarios", table(["role", "file", "description", "nominal arm", "true plant",
                             "disturbance", "sample time"], sc_rows, left=7)),
        ("Claims of sections 4 and 5", table(
            ["claim", "paper's figure", "paper", "rule", "ours", "verdict"],
            [[esc(c["claim"]), esc(c["paper_figure"]), esc(c["paper"]), esc(c["rule"]),
              esc(c["ours"]), verdict(c["verdict"])] for c in claims],
            left=5, raw=True)),
        ("Sample-time sweep", _sweep_html(sweep)),
        ("Convergence-time search", _search_html(search)),
    ]
    sections.append(("Sensitivity to the values the paper does not give",
                     _sensitivity_html(sens, claims) if sens is not None else
                     "<p class=note>Not run: <code>spacearm reproduce --sensitivity</code> reruns "
                     "every claim under a low and a high alternative of each value the paper "
                     "does not give (a few minutes).</p>"))
    sections += [
        ("Metrics per controller and scenario",
         _metrics_table(runs) + "<p class=note>convergence: the time after which |e| stays "
         "within the band of the scenario's [metrics] (– = never within the run); TV: total "
         "variation of the torque per second; chattering: RMS of the torque residual (torque "
         "minus the model torque of the reference) above the cut-off; residual TV: its total "
         "variation per second.</p>"),
        ("Figures", "\n".join(image(out / f, f"{pf + ': ' if pf else ''}{cap}")
                              for f, cap, pf in figs)),
    ]
    if cost:
        rows = [[k, v] for k, v in cost["ns_per_step"].items()]
        sections.append(("Computational cost", table(["controller", "ns per control step"], rows)
                         + f"<p class=note>{esc(cost['method'])}</p>"))
    sections.append(("About this run", f"<p>Generated by <code>spacearm reproduce</code> in "
                     f"{elapsed:.1f} s on {esc(platform.platform())}.</p>"))
    (out / "report.html").write_text(page("spacearm: reproduction of the paper", sections, intro))


__all__ = ["reproduce", "run_experiments"]
