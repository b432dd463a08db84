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
from spacearm.experiments import claims as cl
from spacearm.experiments import failures
from spacearm.experiments.claims import tuned_spec
from spacearm.experiments.runs import (
    BASE_READING,
    READINGS,
    SWEEP_RUNS,
    SWEEP_T_FINAL,
    SWEEP_TS,
    UNTUNED,
    UNTUNED_LABEL,
    Experiment,
    _controller,
    execute,
    gas_specs,
    gas_tables,
    listed,
    noisy_sensor,
    paper_specs,
    reading_specs,
    reading_view,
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
TUNED_FIGURE = "lm_tuned.png"   # and this one when it makes the tuned run
LATE_FIGURES = (TUNED_FIGURE, SWEEP_FIGURE)
# file -> the runs (role, trajectory, label) a figure is drawn from (filled by _figures)
FIGURE_USES: dict[str, tuple] = {}
FIG6 = "fig06_nsmctc_untuned.png"
FIG7 = "fig07_nsmctc_paper_numbers.png"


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

    def add(draw, name, caption, paper_fig="", made=True, uses=()):
        nonlocal place
        place += 1
        FIGURE_USES[name] = tuple(uses)
        if made and (late is None or (name in LATE_FIGURES) == late):
            if name not in drawn and len(figs) % share[1] == share[0]:
                plots.save(draw(), out / name)
            figs.append((place, name, caption, paper_fig))

    def R(scn, label, traj="sine"):
        return runs[(scn, traj, label)].result

    p, u, tr = "paper", "paper-uncertain", cl.TUNE_ROLE
    f6, f7 = UNTUNED_LABEL + ", sensor noise", "NSMCTC, sensor noise"
    add(lambda: plots.plot_torque([R(p, "SMC (sin)"), R(p, "SMC, slope 2000/s")],
                                  ["SMC (sin), slope 100/s", "SMC, slope 2000/s"]),
        "fig04_smc_torque.png", "SMC output torque, paper scenario: the paper's sin switching "
        "with Lambda = 100 and with the equivalent slope 2000 1/s", "Fig. 4",
        uses=[(p, "sine", "SMC (sin)"), (p, "sine", "SMC, slope 2000/s")])
    add(lambda: plots.plot_error([R(p, "CTC"), R(p, "NSMCTC")], ["CTC", "NSMCTC"]),
        "fig05_ctc_error.png", "Tracking error of CTC (Kp = Kd = 12.5) and of NSMCTC (\"the "
        "proposed CTC\"), paper scenario", "Fig. 5",
        uses=[(p, "sine", "CTC"), (p, "sine", "NSMCTC")])
    add(lambda: plots.plot_torque([R(tr, f6)], ["NSMCTC, untuned start"]),
        FIG6, f"NSMCTC from our untuned start (Kp = Kd = 5, Lambda1/Lambda2 = 10/0.1) with "
        f"sensor noise, {tr}: torque", "Fig. 6", uses=[(tr, "sine", f6)])
    add(lambda: plots.plot_torque([R(tr, f7)], ["NSMCTC, the paper's numbers"]),
        FIG7, f"NSMCTC with the paper's section-4 numbers (the tuned ones) with sensor noise, "
        f"{tr}: torque", "Fig. 7", uses=[(tr, "sine", f7)])
    add(lambda: plots.plot_torque([R(tr, cl.TUNED_LABEL)], ["NSMCTC after LM"]),
        TUNED_FIGURE, f"NSMCTC after the Levenberg-Marquardt tuning from Fig. 6's start "
        f"(initial gains and network), {tr}: torque", "",
        made=(tr, "sine", cl.TUNED_LABEL) in runs, uses=[(tr, "sine", cl.TUNED_LABEL)])
    add(lambda: plots.plot_tracking([R(p, "NSMCTC")], ["NSMCTC"], joint=None),
        "fig08_position.png", "Position q against q_d, NSMCTC", "Fig. 8",
        uses=[(p, "sine", "NSMCTC")])
    add(lambda: plots.plot_velocity([R(p, "NSMCTC")], ["NSMCTC"]), "fig09_velocity.png",
        "Velocity q' against q'_d, NSMCTC", "Fig. 9", uses=[(p, "sine", "NSMCTC")])
    add(lambda: plots.plot_error([R(p, "NSMCTC")], ["NSMCTC"]), "fig10_error.png",
        "Tracking error e = q - q_d, NSMCTC, sinusoid", "Fig. 10", uses=[(p, "sine", "NSMCTC")])
    add(lambda: plots.plot_tracking([R(p, "NSMCTC", "poly")], ["NSMCTC"]),
        "fig11_poly_tracking.png", "NSMCTC tracking of the quintic polynomial reference",
        "Fig. 11", uses=[(p, "poly", "NSMCTC")])
    add(lambda: plots.plot_error([R(p, "NSMCTC", "poly")], ["NSMCTC"]), "fig12_poly_error.png",
        "Tracking error on the polynomial reference", "Fig. 12", uses=[(p, "poly", "NSMCTC")])
    def cmp_runs():
        return [R(u, "CTC"), R(u, "NSMCTC")]

    cmp_labels = ["CTC", "NSMCTC"]
    cmp_uses = [(u, "sine", "CTC"), (u, "sine", "NSMCTC")]
    add(lambda: plots.plot_torque(cmp_runs(), cmp_labels), "fig13_cmp_torque.png",
        "Torque under uncertainty (link-2 mass +30 %, sine disturbance): CTC vs NSMCTC",
        "Fig. 13", uses=cmp_uses)
    add(lambda: plots.plot_tracking(cmp_runs(), cmp_labels), "fig14_cmp_position.png",
        "Position under uncertainty: CTC vs NSMCTC", "Fig. 14", uses=cmp_uses)
    add(lambda: plots.plot_velocity(cmp_runs(), cmp_labels), "fig15_cmp_velocity.png",
        "Velocity under uncertainty: CTC vs NSMCTC", "Fig. 15", uses=cmp_uses)
    add(lambda: plots.plot_error(cmp_runs(), cmp_labels), "fig16_cmp_error.png",
        "Tracking error under uncertainty: CTC vs NSMCTC", "Fig. 16", uses=cmp_uses)
    add(lambda: plots.plot_error_rate(cmp_runs(), cmp_labels), "fig17_cmp_error_rate.png",
        "Rate of the tracking error under uncertainty: CTC vs NSMCTC", "Fig. 17",
        uses=cmp_uses)
    add(lambda: plots.plot_internals([R(u, "NSMCTC")], ["kp1", "kp2", "kd1", "kd2"],
                                     ["NSMCTC"]),
        "adapted_gains.png", "NSMCTC adapted gains Kp, Kd (eq. 47-52), paper-uncertain", "",
        uses=[(u, "sine", "NSMCTC")])
    add(lambda: plots.plot_internals([R(u, "NSMCTC"), R(u, "NSMCTC, eta_w = 5 (ours)")],
                                     ["tau_nn1", "tau_nn2"],
                                     ["eta_w = 0.05 (paper)", "eta_w = 5"]),
        "network_torque.png", "NSMCTC network torque tau_NN, learning the residual delta", "",
        uses=[(u, "sine", "NSMCTC"), (u, "sine", "NSMCTC, eta_w = 5 (ours)")])
    add(lambda: plots.plot_lyapunov([R(p, "NSMCTC, initial error")], ["NSMCTC"], log=True),
        "lyapunov_paper.png", "V = 1/2 s^T M s (the logged s = tanh(y)) and V' from an "
        "initial error of 0.1 rad, paper scenario (eq. 62-63)", "sec. 3.6",
        uses=[(p, "sine", "NSMCTC, initial error")])
    add(lambda: plots.plot_lyapunov([R(u, "NSMCTC")], ["NSMCTC"]), "lyapunov_uncertain.png",
        "V and V' under uncertainty, starting on the reference", "sec. 3.6",
        uses=[(u, "sine", "NSMCTC")])
    abl = ("NSMCTC", "NSMCTC, eta_w = 5 (ours)", "NSMCTC, no network", "NSMCTC, nothing adapted")
    add(lambda: plots.plot_error([R(u, lab) for lab in abl],
                                 ["NSMCTC (paper)", "eta_w = 5 (ours)", "no network",
                                  "nothing adapted"]),
        "ablation_error.png", "Ablation under uncertainty: what each adaptive part contributes",
        "", uses=[(u, "sine", lab) for lab in abl])
    add(lambda: plots.plot_tracking([R(u, "NSMCTC literal")], ["NSMCTC literal"]),
        "literal_tracking.png", "The printed equations taken literally (model feed-forward "
        "twice, eq. 44's product), paper-uncertain", "", uses=[(u, "sine", "NSMCTC literal")])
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
    specs += reading_specs(specs)
    if sweep:
        specs += sweep_specs(scs) + gas_specs(readings=True)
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
    if job is not None:  # the timing loops the second process times last, compiled here
        from spacearm.controllers import CONTROLLERS
        from spacearm.experiments.cost import warm_loops

        warm_loops(scs["paper"], [c for c in CONTROLLERS if c != "nsmctc"])
    runs = run_experiments(scs, progress, sweep=job is None)
    # the figures of this process's runs, while the second process still works
    early = _figures_in_two(runs, None, out, late=False) if job else []
    cost, tune, sweep, gas, tuned = _finish_sidecar(job) if job else (None,) * 5
    sweep_by_sidecar = sweep is not None and (out / SWEEP_FIGURE).is_file()
    if sweep is None:  # no second process, or it failed: run them here
        if job is not None:
            runs.update(execute(scs, sweep_specs(scs) + gas_specs(readings=True), progress))
        sweep, gas = sweep_table(runs), gas_tables(runs)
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
    contexts = reading_contexts(runs, cost, tune, gas)
    search = contexts[BASE_READING].search
    claims = cl.judge_readings(contexts)
    sens = None
    if sensitivity:
        from spacearm.experiments.sensitivity import run_sensitivity

        sens = run_sensitivity(names, claims, cost, tune, progress)
    # the second process drew the sweep's figure when it ran the sweep, and
    # the LM-tuned figure when it made the tuned run
    drawn = tuple(name for name, there in ((SWEEP_FIGURE, sweep_by_sidecar),
                                           (TUNED_FIGURE, tuned_by_sidecar)) if there)
    rest = _figures(runs, sweep, out, late=None if job is None else True, drawn=drawn)
    figs = [f[1:] for f in sorted(early + rest)]
    progress(f"figures: {len(figs)} written")
    failed = failures.collect(scs, runs, claims, *_figure_failures(runs, sweep),
                              untuned=None if measure_cost else TUNED_FIGURE)
    figures_doc = _figures_doc(scs, runs, figs)
    doc = {
        "scenarios": {role: sc.source for role, sc in scs.items()},
        "sample_time": {role: sc.sample_time for role, sc in scs.items()},
        "runs": [{"scenario": e.spec.role, "trajectory": e.spec.trajectory,
                  "controller": e.label, "reading": e.spec.reading or BASE_READING
                  if e.spec.controller == "nsmctc" or e.spec.reading else None,
                  **e.metrics} for e in runs.values() if listed(e)],
        "claims": claims,
        "readings": {rd: {"overrides": over, "agrees": sum(
            c["readings"].get(rd) == "agrees" for c in claims)} for rd, over in READINGS.items()},
        "figures": figures_doc,
        "sensor_noise": {role: {"noise_q": noisy_sensor(sc).noise_q[0],
                                "noise_qd": noisy_sensor(sc).noise_qd[0]}
                         for role, sc in scs.items()},
        "sample_time_sweep": sweep,
        "exact_model_tail_error": gas,
        "convergence_search": search,
        "cost_per_step": cost,
        "levenberg_marquardt": tune,
        "machine": {"platform": platform.platform(), "python": platform.python_version()},
        "failures": failed,
    }
    if sens is not None:
        from spacearm.experiments.sensitivity import depends_by_claim

        doc["sensitivity"] = {"values": sens, "depends": {
            c["key"]: depends_by_claim(sens).get(c["key"], []) for c in claims}}
    write_json(out / "metrics.json", doc)
    elapsed = time.perf_counter() - t_start
    _write_report(out, scs, runs, figs, claims, sweep, search, cost, sens, elapsed, failed,
                  tune)
    progress(f"report written ({elapsed:.1f} s)")
    return doc


def reading_contexts(runs: dict, cost, tune, gas) -> dict[str, cl.Context]:
    """reading -> the claims' context under it (Levenberg-Marquardt tunes under
    the base reading only)."""
    out = {}
    for rd in READINGS:
        view = reading_view(runs, rd)
        search = cl.convergence_search({k: v for k, v in view.items() if not v.spec.tag})
        t = tune
        if rd != BASE_READING and tune:
            t = {"error": f"Levenberg-Marquardt tunes under the {BASE_READING} reading only"}
        out[rd] = cl.Context(view, cost, t, search, (gas or {}).get(rd))
    return out


FIG_FIELDS = ("variant", "net", "eta_unit", "kp", "kd", "lam1", "lam2", "slope_max", "lam",
              "A", "alpha", "switching", "k1", "k2", "k0", "eta_kp", "eta_w", "w0")


def _figures_doc(scs, runs, figs) -> dict:
    """file -> what the figure shows: its scenario, controller, reading and
    parameters (of its first run), and every run it is drawn from."""
    out = {}
    for name, caption, paper_fig in figs:
        entries = []
        for key in FIGURE_USES.get(name, ()):
            ex = runs.get(key)
            if ex is None:
                continue
            spec = ex.spec
            ctrl = _controller(scs[spec.role], spec)
            params = {f: getattr(ctrl, f) for f in FIG_FIELDS if hasattr(ctrl, f)}
            if spec.noise:
                sen = noisy_sensor(scs[spec.role])
                params["sensor_noise"] = {"noise_q": sen.noise_q[0], "noise_qd": sen.noise_qd[0]}
            entries.append({"scenario": spec.role, "trajectory": spec.trajectory,
                            "controller": ex.label, "reading": params.get("variant"),
                            "parameters": params})
        first = entries[0] if entries else {}
        out[name] = {"paper_figure": paper_fig, "caption": caption,
                     "scenario": first.get("scenario"), "controller": first.get("controller"),
                     "reading": first.get("reading"), "parameters": first.get("parameters"),
                     "runs": entries}
    return out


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
            + f" ms, one RK4 step per period, {SWEEP_T_FINAL:g} s (half a period of the reference, "
            "through its peak). Chattering: RMS "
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
             "Levenberg-Marquardt tuning are not repeated (their verdicts, and LM's tuned "
             "initial values, are the baseline's).</p>")
    return body


def _controls_text(ctl: dict | None) -> str:
    if not ctl:
        return "–"
    word = {True: "ok", False: "FAILED", None: "none"}
    return f"{word[ctl.get('positive')]}, {word[ctl.get('negative')]}"


def _figs67_html(tune: dict | None, noise) -> str:
    rows = [["Fig. 6: our untuned start"] + [fmt(list(UNTUNED[k])) for k in cl.PAPER_NUMBERS],
            ["Fig. 7: the paper's numbers"] + [fmt(list(v)) for v in cl.PAPER_NUMBERS.values()]]
    if tune and "tuned" in tune:
        rows.append(["Levenberg-Marquardt from Fig. 6's start"]
                    + [fmt(tune["tuned"][k]) for k in cl.PAPER_NUMBERS])
    else:
        rows.append(["Levenberg-Marquardt from Fig. 6's start"]
                    + ["not tuned"] * len(cl.PAPER_NUMBERS))
    return (table(["run", "Kp", "Kd", "Lambda1", "Lambda2"], rows, left=1)
            + f"<p class=note>Both figures on paper-uncertain with sensor noise (std "
              f"{noise.noise_q[0]:g} rad, {noise.noise_qd[0]:g} rad/s); the network starts at "
              "zero in both. LM tunes the initial Kp, Kd, Lambda1, Lambda2 and the network's "
              "output weights from Fig. 6's start on a noise-free training run; where it lands "
              "is compared with the paper's list above (the paper's Fig. 7 values).</p>")


def _failures_html(failed: dict | None) -> str:
    """The report's top line: what could not be judged (nothing when all ran)."""
    found = failures.lines(failed or {})
    other = (failed or {}).get("runs_under_other_readings") or []
    note = ("<p class=note><b>Runs that failed under another reading of NSMCTC</b> (that "
            "reading's result; its verdicts say so): " + esc("; ".join(other)) + "</p>"
            if other else "")
    if not found:
        return note
    return ("<p class=note style='border:2px solid #b00;padding:0.5em'><b>Not everything "
            "could be judged</b> (<code>spacearm reproduce</code> exited with 1):<br>"
            + "<br>".join(esc(line) for line in found) + "</p>" + note)


# the claims judged under the base reading only (Levenberg-Marquardt tunes there)
BASE_ONLY = ("lm",)


def readings_paragraph(claims: list[dict]) -> str:
    """The report's opening: under which reading the paper's claims hold, and
    how many (of the claims with a valid rule that can be tested)."""
    judged = [c for c in claims if c["verdict"] != "rule not valid"
              and c["rule"].split(":")[0] != "untestable" and c["key"] not in BASE_ONLY]
    n = len(judged)
    counts = {rd: (sum(c["readings"].get(rd) == "agrees" for c in judged),
                   sum(c["readings"].get(rd) == "partly" for c in judged)) for rd in READINGS}
    top = max(a for a, _ in counts.values())
    best = [rd for rd in READINGS if counts[rd][0] == top]
    invalid = [c["key"] for c in claims if c["verdict"] == "rule not valid"]
    untestable = [c["key"] for c in claims if c["rule"].split(":")[0] == "untestable"]
    return ("Of the paper's claims that a valid rule tests (" + str(n) + "), "
            + "; ".join(f"{counts[rd][0]} hold under the {rd} reading ({counts[rd][1]} partly)"
                        for rd in READINGS)
            + f": the most ({top}) hold under the {' and the '.join(best)} reading"
            + ("s" if len(best) > 1 else "")
            + (f"; under none do all {n} hold." if top < n else f": all {n} hold there.")
            + (f" Rules whose controls failed (no verdict): {', '.join(invalid)}." if invalid
               else " Every rule passed its positive and its negative control.")
            + (f" Not testable: {', '.join(untestable)}." if untestable else "")
            + f" Not counted: {', '.join(BASE_ONLY)} (tuned under the {BASE_READING} reading "
              "only).")


def _write_report(out, scs, runs, figs, claims, sweep, search, cost, sens, elapsed,
                  failed=None, tune=None) -> None:
    noise = noisy_sensor(scs["paper-uncertain"])
    intro = _failures_html(failed) + (
        "<p class=note><b>" + esc(readings_paragraph(claims)) + "</b></p>"
        "<p class=note>Reproduction of section 4 of <i>Intelligent and Robust Control of Space "
        "Manipulator for Sustainable Removal of Space Debris</i> with spacearm, at a sample time "
        f"of {scs['paper'].sample_time * 1e3:g} ms (the paper's Simulink model was most likely "
        "continuous). Used as given: Lambda = [100, 0.05] (2000 1/s, no bound), A, alpha, K_i0, "
        "Kp = Kd = 12.5, k1 = k2 = 100. Reinterpreted: eta = 0.7 read per second (the paper "
        "writes its laws per sample, t -> t+1; the sensitivity study runs per sample too), and "
        "alpha = 0.05 also as the network's rate in eq. (42). Fig. 7 runs the paper's numbers "
        "(section 4 calls them the fine-tuned ones), Fig. 6 our untuned start, both on the "
        f"uncertain plant with sensor noise of std {noise.noise_q[0]:g} rad and "
        f"{noise.noise_qd[0]:g} rad/s ([metrics] noise_q, noise_qd). Our own choices (eta_w = "
        "5, the projection boxes, the hidden layer, the arm, the disturbance frequency, the "
        "polynomial, the initial state) are named and shown beside. Every verdict is computed by "
        "the rule in its row, under each reading of eq. (45)-(46) (literal, coherent, additive); "
        "each rule is proven on a positive and a negative control run first. Readings of the "
        "equations: <code>docs/paper-notes.md</code>.</p>")
    tally = {w: [c["claim"] for c in claims if c["verdict"] == w]
             for w in ("agrees", "partly", "differs", "undetermined", "rule not valid")}
    intro += (f"<p class=note><b>Where we disagree with the paper</b> under the {BASE_READING} "
              "reading (verdict differs): "
              + esc("; ".join(tally["differs"]) or "nowhere") + ". Partly: "
              + esc("; ".join(tally["partly"]) or "none") + ". Agrees: "
              + esc("; ".join(tally["agrees"]) or "none") + ". Rule not valid: "
              + esc("; ".join(tally["rule not valid"]) or "none") + ".</p>")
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
            ["claim", "paper's figure", "paper", "rule", "controls (+, -)", "ours",
             f"verdict ({BASE_READING})", *READINGS],
            [[esc(c["claim"]), esc(c["paper_figure"]), esc(c["paper"]), esc(c["rule"]),
              esc(_controls_text(c.get("controls"))), esc(c["ours"]), verdict(c["verdict"]),
              *[verdict(c["readings"].get(rd, "–")) for rd in READINGS]] for c in claims],
            left=6, raw=True)
         + "<p class=note>controls: the rule judged on a run known to have the property "
           "(+) and on one known to lack it (-); ok when they come out so. A rule whose "
           "controls fail gives <i>rule not valid</i>. The last columns: the verdict under "
           "each reading of NSMCTC.</p>"),
        ("Figs. 6 and 7, and the Levenberg-Marquardt tuning", _figs67_html(tune, noise)),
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
