"""Every experiment of the paper's section 4, our figures beside its claims.

:func:`reproduce` runs the experiments on the packaged ``paper`` and
``paper-uncertain`` scenarios (or copies of them), writes the counterparts of
Figs. 4-17, the adapted gains, V and V', ``metrics.json`` and a
self-contained ``report.html`` with a metrics table per scenario and a claims
table (claim | the paper's figure | ours | agrees or not).
"""

from __future__ import annotations

import json
import platform
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from spacearm import plots
from spacearm.metrics import evaluate
from spacearm.report import esc, fmt, image, page, table, verdict
from spacearm.scenarios import Scenario, load_scenario, run
from spacearm.simulation import SimResult

# (label, controller name, overrides): the runs of each scenario
RUNS: tuple[tuple[str, str, dict], ...] = (
    ("PD", "pd", {}),
    ("CTC", "ctc", {}),
    ("SMC (sin)", "smc", {}),
    ("SMC (tanh)", "smc", {"switching": "tanh"}),
    ("SMC (sign)", "smc", {"switching": "sign"}),
    ("SMC, slope 2000/s", "smc", {"lam": (2000.0, 2000.0)}),
    ("NSMCTC", "nsmctc", {}),
    ("NSMCTC literal", "nsmctc", {"variant": "literal"}),
    ("NSMCTC, no network", "nsmctc", {"network": False}),
    ("NSMCTC, no gain adaptation", "nsmctc", {"adapt_gains": False}),
    ("NSMCTC, no slope adaptation", "nsmctc", {"adapt_slope": False}),
    ("NSMCTC, nothing adapted", "nsmctc",
     {"network": False, "adapt_gains": False, "adapt_slope": False}),
)
# the runs repeated on the polynomial trajectory (Figs. 11-12)
POLY_RUNS = ("CTC", "SMC (tanh)", "NSMCTC")
# runs from an initial error (the paper does not give its initial state): the
# reference starts at rest at q = 0; these start 0.1 rad off on both joints
OFFSET_RUNS = ("CTC", "NSMCTC")
INITIAL_ERROR = 0.1  # [rad]

# the paper's numbers
PAPER_CONVERGENCE = {"position": 4.999, "error_sine": 4.994, "error_poly": 5.002}
PAPER_VDOT = -7.957e-6


@dataclass
class Experiment:
    """One simulated run and its metrics."""

    scenario: str
    trajectory: str
    label: str
    result: SimResult
    metrics: dict


def _run_all(scenarios: dict[str, Scenario], progress: Callable[[str], None]):
    runs: dict[tuple[str, str, str], Experiment] = {}
    for key, sc in scenarios.items():
        band, hf = sc.metrics["band"], sc.metrics["hf_cutoff"]
        for traj in ("sine", "poly"):
            for label, name, over in RUNS:
                if traj == "poly" and label not in POLY_RUNS:
                    continue
                _one(runs, key, sc, traj, label, name, over, band, hf, progress)
        for traj in ("sine", "poly"):
            q0, qd0, _ = sc.reference(traj).evaluate([0.0])
            x0 = sc.plant.initial_state(q0[0] + INITIAL_ERROR, qd0[0])
            for label, name, over in RUNS:
                if label in OFFSET_RUNS and (traj == "sine" or label == "NSMCTC"):
                    _one(runs, key, sc, traj, label + ", initial error", name, over, band, hf,
                         progress, x0=x0)
    return runs


def _one(runs, key, sc, traj, label, name, over, band, hf, progress, **options):
    t0 = time.perf_counter()
    r = run(sc, sc.controller(name, **over), trajectory=traj, **options)
    m = evaluate(r, band=band, hf_cutoff=hf)
    runs[(key, traj, label)] = Experiment(key, traj, label, r, m)
    rm = m.get("rmse", [float("nan")] * 2)
    status = "ok" if r.success else r.message
    progress(f"[{key:15s}] {traj:4s} {label:28s} rmse = {rm[0]:.3g}, {rm[1]:.3g} rad"
             f"  ({status}; {time.perf_counter() - t0:.2f} s)")


def _figures(runs, out: Path) -> list[tuple[str, str, str]]:
    """Write the figures; returns (file, caption, paper figure) triples."""
    figs: list[tuple[str, str, str]] = []

    def add(fig, name, caption, paper_fig=""):
        plots.save(fig, out / name)
        figs.append((name, caption, paper_fig))

    def R(scn, label, traj="sine"):
        return runs[(scn, traj, label)].result

    p, u = "paper", "paper-uncertain"
    add(plots.plot_torque([R(p, "SMC (sin)"), R(p, "SMC (sign)")], ["SMC (sin)", "SMC (sign)"]),
        "fig04_smc_torque.png", "SMC output torque, paper scenario: sin switching (the paper's) "
        "and sign switching", "Fig. 4")
    add(plots.plot_torque([R(p, "CTC")], ["CTC"]), "fig05_ctc_torque.png",
        "CTC output torque, paper scenario", "Fig. 5")
    add(plots.plot_tracking([R(p, "SMC (sign)"), R(p, "SMC, slope 2000/s")],
                            ["SMC (sign)", "SMC, slope 2000/s"]),
        "fig06_smc_chattering.png",
        "SMC tracking with chattering: sign switching, and the paper's equivalent slope "
        "2000 1/s, which a 1 ms sampled loop cannot follow (the run diverges: dotted line)",
        "Fig. 6")
    add(plots.plot_torque([R(p, "SMC, slope 2000/s")], ["SMC, slope 2000/s"], tlim=(0, 0.5)),
        "fig06b_smc_2000_torque.png", "Torque of the SMC at slope 2000 1/s until it diverges",
        "Fig. 6")
    add(plots.plot_tracking([R(p, "NSMCTC")], ["NSMCTC"]), "fig07_nsmctc_tracking.png",
        "NSMCTC tracking, paper scenario (no chattering)", "Fig. 7")
    add(plots.plot_tracking([R(p, "NSMCTC")], ["NSMCTC"], joint=None), "fig08_position.png",
        "Position q against q_d, NSMCTC", "Fig. 8")
    add(plots.plot_velocity([R(p, "NSMCTC")], ["NSMCTC"]), "fig09_velocity.png",
        "Velocity q' against q'_d, NSMCTC", "Fig. 9")
    add(plots.plot_error([R(p, "NSMCTC")], ["NSMCTC"]), "fig10_error.png",
        "Tracking error e = q - q_d, NSMCTC, sinusoid", "Fig. 10")
    add(plots.plot_tracking([R(p, "NSMCTC", "poly")], ["NSMCTC"]), "fig11_poly_tracking.png",
        "NSMCTC tracking of the quintic polynomial reference", "Fig. 11")
    add(plots.plot_error([R(p, "NSMCTC", "poly")], ["NSMCTC"]), "fig12_poly_error.png",
        "Tracking error on the polynomial reference", "Fig. 12")
    cmp_runs = [R(u, "CTC"), R(u, "NSMCTC")]
    cmp_labels = ["CTC", "NSMCTC"]
    add(plots.plot_torque(cmp_runs, cmp_labels), "fig13_cmp_torque.png",
        "Torque under uncertainty (link-2 mass +30 %, sine disturbance): CTC vs NSMCTC",
        "Fig. 13")
    add(plots.plot_tracking(cmp_runs, cmp_labels), "fig14_cmp_position.png",
        "Position under uncertainty: CTC vs NSMCTC", "Fig. 14")
    add(plots.plot_velocity(cmp_runs, cmp_labels), "fig15_cmp_velocity.png",
        "Velocity under uncertainty: CTC vs NSMCTC", "Fig. 15")
    add(plots.plot_error(cmp_runs, cmp_labels), "fig16_cmp_error.png",
        "Tracking error under uncertainty: CTC vs NSMCTC", "Fig. 16")
    add(plots.plot_error_rate(cmp_runs, cmp_labels), "fig17_cmp_error_rate.png",
        "Rate of the tracking error under uncertainty: CTC vs NSMCTC", "Fig. 17")
    add(plots.plot_internals([R(u, "NSMCTC")], ["kp1", "kp2", "kd1", "kd2"], ["NSMCTC"]),
        "adapted_gains.png", "NSMCTC adapted gains Kp, Kd (eq. 47-52), paper-uncertain", "")
    add(plots.plot_internals([R(u, "NSMCTC")], ["lam1_1", "lam1_2", "lam2_1", "lam2_2"],
                             ["NSMCTC"]),
        "adapted_slope.png", "NSMCTC adapted sliding-layer weights (eq. 53-60)", "")
    add(plots.plot_internals([R(u, "NSMCTC")], ["tau_nn1", "tau_nn2"], ["NSMCTC"]),
        "network_torque.png", "NSMCTC network torque tau_NN, learning the residual delta", "")
    add(plots.plot_lyapunov([R(p, "NSMCTC")], ["NSMCTC"]), "lyapunov_paper.png",
        "V = 1/2 s^T M s and V' along the run, paper scenario (eq. 62-63)", "sec. 3.6")
    add(plots.plot_lyapunov([R(u, "NSMCTC")], ["NSMCTC"]), "lyapunov_uncertain.png",
        "V and V' under uncertainty", "sec. 3.6")
    add(plots.plot_error([R(u, lab) for lab in ("NSMCTC", "NSMCTC, no network",
                                                "NSMCTC, no gain adaptation",
                                                "NSMCTC, nothing adapted")],
                         ["NSMCTC", "no network", "no gain adaptation", "nothing adapted"]),
        "ablation_error.png", "Ablation under uncertainty: what each adaptive part contributes",
        "")
    add(plots.plot_tracking([R(u, "NSMCTC literal")], ["NSMCTC literal"]),
        "literal_tracking.png", "The printed equations taken literally (model feed-forward "
        "twice, eq. 44's product): the run diverges", "")
    return figs


def _claims(runs, cost: dict | None) -> list[tuple[str, str, str, str, str]]:
    """(claim, paper figure, paper's number, ours, verdict) rows."""
    def M(scn, label, traj="sine"):
        return runs[(scn, traj, label)].metrics

    rows = []
    band = runs[("paper", "sine", "NSMCTC")].metrics["band"]

    def conv(m):
        return m["convergence_time"]

    def conv_verdict(ours, theirs):
        if any(v is None for v in ours):
            return "differs"
        return "agrees" if all(abs(v - theirs) <= 0.1 * theirs for v in ours) else "differs"

    c_pos = conv(M("paper", "NSMCTC"))
    c_off = conv(M("paper", "NSMCTC, initial error"))
    c_off_ctc = conv(M("paper", "CTC, initial error"))
    rows.append(("Position converges at 4.999 s", "Fig. 8", "4.999 s",
                 f"starting on the reference, |e| stays within {band:g} rad from t = "
                 f"{fmt(c_pos)} s (joints 1, 2); from an initial error of {INITIAL_ERROR:g} rad: "
                 f"{fmt(c_off)} s (CTC: {fmt(c_off_ctc)} s). The paper gives neither its initial "
                 "state nor its definition of convergence", conv_verdict(c_off, 4.999)))
    c_unc = conv(M("paper-uncertain", "NSMCTC"))
    c_unc_off = conv(M("paper-uncertain", "NSMCTC, initial error"))
    rows.append(("Error converges at 4.994 s (sinusoid)", "Fig. 10", "4.994 s",
                 f"from an initial error of {INITIAL_ERROR:g} rad: {fmt(c_off)} s (nominal plant), "
                 f"{fmt(c_unc_off)} s (uncertain plant); starting on the reference: {fmt(c_pos)} s "
                 f"and {fmt(c_unc)} s", conv_verdict(c_off, 4.994)))
    c_poly = conv(M("paper", "NSMCTC", "poly"))
    c_poly_off = conv(M("paper", "NSMCTC, initial error", "poly"))
    rows.append(("Error converges at 5.002 s (polynomial)", "Fig. 12", "5.002 s",
                 f"from an initial error of {INITIAL_ERROR:g} rad: {fmt(c_poly_off)} s; starting "
                 f"on the reference: {fmt(c_poly)} s", conv_verdict(c_poly_off, 5.002)))
    ly = M("paper", "NSMCTC")["lyapunov"]
    ly_u = M("paper-uncertain", "NSMCTC")["lyapunov"]
    share = ly["Vdot_nonpositive_share"]
    rows.append(("V' = -7.957e-6 < 0: stability", "sec. 4", "-7.957e-6",
                 f"V' at the end {fmt(ly['Vdot_end'])}, mean {fmt(ly['Vdot_mean'])}; V' <= 0 on "
                 f"{100 * share:.0f} % of samples (uncertain: "
                 f"{100 * ly_u['Vdot_nonpositive_share']:.0f}"
                 f" %); V stays below {fmt(ly['V_max'])}: bounded, not monotone",
                 "partly"))
    sgn = M("paper", "SMC (sign)")
    sin_ = M("paper", "SMC (sin)")
    ns = M("paper", "NSMCTC")
    chat = (f"torque total variation [N m/s] per joint: SMC sign {fmt(sgn['chattering_tv'])}, "
            f"SMC sin {fmt(sin_['chattering_tv'])}, NSMCTC {fmt(ns['chattering_tv'])}; "
            f"power above the cut-off: SMC sign {fmt(sgn['chattering_hf'])}, "
            f"NSMCTC {fmt(ns['chattering_hf'])}")
    ok_chat = all(a < b for a, b in zip(ns["chattering_tv"], sgn["chattering_tv"]))
    rows.append(("NSMCTC removes SMC's chattering", "Figs. 6-7", "qualitative",
                 chat + ". The paper's sin switching with alpha = 0.05 chatters no more than "
                 "NSMCTC at a 1 ms sample; chattering appears with sign switching or at the "
                 "paper's equivalent slope 2000 1/s (which diverges)",
                 "partly" if ok_chat else "differs"))
    ctc_u = M("paper-uncertain", "CTC")
    ns_u = M("paper-uncertain", "NSMCTC")
    ratio = [a / b for a, b in zip(ns_u["rmse"], ctc_u["rmse"])]
    rows.append(("Proposed controller beats traditional CTC under uncertainty",
                 "Figs. 13-16", "qualitative",
                 f"RMSE CTC {fmt(ctc_u['rmse'])} rad, NSMCTC {fmt(ns_u['rmse'])} rad: ratio "
                 f"{fmt(ratio)}; max |e| CTC {fmt(ctc_u['max_abs_error'])}, NSMCTC "
                 f"{fmt(ns_u['max_abs_error'])}",
                 "agrees" if all(r <= 0.2 for r in ratio) else "differs"))
    r_ctc = runs[("paper-uncertain", "sine", "CTC")].result
    r_ns = runs[("paper-uncertain", "sine", "NSMCTC")].result
    early = r_ns.t <= 1.0
    late = r_ns.t >= 2.0
    ed_early = np.max(np.abs(r_ns.ed[early]), axis=0)
    ed_late = np.max(np.abs(r_ns.ed[late]), axis=0)
    ed_ctc = np.max(np.abs(r_ctc.ed), axis=0)
    overshoot = bool(np.any(ed_early > 2 * ed_late))
    rows.append(("Slight overshoot in e' from the large learning rate", "Fig. 17", "qualitative",
                 f"NSMCTC max |e'| in the first second {fmt(ed_early.tolist())} rad/s, after 2 s "
                 f"{fmt(ed_late.tolist())} rad/s (CTC: {fmt(ed_ctc.tolist())} rad/s); the early "
                 "peak is the network and gains learning the unknown mass. Our learning rates "
                 "0.7 barely move the gains (see adapted_gains.png): the overshoot is not theirs",
                 "partly" if overshoot else "differs"))
    if cost:
        c = cost["ns_per_step"]
        rows.append(("Low computational cost", "sec. 4.1, 5", "qualitative",
                     f"controller cost per step (compiled, this machine): PD {c['pd']:.0f} ns, "
                     f"CTC {c['ctc']:.0f} ns, SMC {c['smc']:.0f} ns, NSMCTC {c['nsmctc']:.0f} ns "
                     f"({c['nsmctc'] / max(c['ctc'], 1e-9):.1f}x CTC); a 1 kHz loop leaves "
                     "1e6 ns per step",
                     "agrees" if c["nsmctc"] < 20_000 else "differs"))
    return rows


def _metrics_tables(runs) -> str:
    header = ["scenario", "trajectory", "controller", "status", "RMSE [rad]", "max |e| [rad]",
              "convergence [s]", "TV [N m/s]", "HF share", "peak τ [N m]", "effort [N²m²s]"]
    rows = []
    for (scn, traj, label), ex in runs.items():
        m = ex.metrics
        rows.append([scn, traj, label, "ok" if m["success"] else "failed: " + m["message"],
                     m.get("rmse"), m.get("max_abs_error"), m.get("convergence_time"),
                     m.get("chattering_tv"), m.get("chattering_hf"), m.get("peak_torque"),
                     m.get("effort")])
    return table(header, rows, left=4)


def _start_cost(scenario: str, out: Path):
    path = out / ".cost.json"
    cmd = [sys.executable, "-m", "spacearm.experiments.cost", scenario, str(path)]
    return subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE), path


def _finish_cost(job) -> dict | None:
    proc, path = job
    _, err = proc.communicate()
    try:
        if proc.returncode != 0:
            raise RuntimeError(err.decode(errors="replace").strip().splitlines()[-1:])
        cost = json.loads(path.read_text())
        cost["method"] += "; measured in a second process while the experiments ran"
        return cost
    except (OSError, ValueError, RuntimeError) as exc:  # the report says it is missing
        print(f"cost per control step not measured: {exc}", file=sys.stderr)
        return None
    finally:
        path.unlink(missing_ok=True)


def reproduce(out: Path, scenarios: dict[str, str] | None = None,
              progress: Callable[[str], None] = print, measure_cost: bool = True) -> dict:
    """Run every experiment, write figures, ``metrics.json`` and ``report.html``.

    ``scenarios`` maps the two roles (``paper``, ``paper-uncertain``) to a
    packaged name or a TOML path.  Returns the metrics document.
    """
    from spacearm.output import write_json

    t_start = time.perf_counter()
    names = {"paper": "paper", "paper-uncertain": "paper-uncertain", **(scenarios or {})}
    scs = {role: load_scenario(src) for role, src in names.items()}
    # the cost measurement (and the NSMCTC kernel's compilation) runs in a
    # second process, on the other core, while this one runs the experiments
    cost_job = _start_cost(scs["paper"].source, out) if measure_cost else None
    runs = _run_all(scs, progress)
    figs = _figures(runs, out)
    progress(f"figures: {len(figs)} written")
    cost = _finish_cost(cost_job) if cost_job else None
    if cost:
        progress("cost per control step: " + ", ".join(
            f"{k} {v:.0f} ns" for k, v in cost["ns_per_step"].items()))
    claims = _claims(runs, cost)
    doc = {
        "scenarios": {role: sc.source for role, sc in scs.items()},
        "runs": [{"scenario": e.scenario, "trajectory": e.trajectory, "controller": e.label,
                  **e.metrics} for e in runs.values()],
        "claims": [dict(zip(("claim", "paper_figure", "paper", "ours", "verdict"), c))
                   for c in claims],
        "cost_per_step": cost,
        "machine": {"platform": platform.platform(), "python": platform.python_version()},
    }
    write_json(out / "metrics.json", doc)
    elapsed = time.perf_counter() - t_start
    _write_report(out, scs, runs, figs, claims, cost, elapsed)
    progress(f"report written ({elapsed:.1f} s)")
    return doc


def _write_report(out, scs, runs, figs, claims, cost, elapsed) -> None:
    intro = (
        "<p class=note>Reproduction of section 4 of <i>Intelligent and Robust Control of Space "
        "Manipulator for Sustainable Removal of Space Debris</i> with spacearm. The paper gives "
        "no physical parameters, sample time, disturbance frequency or polynomial coefficients; "
        "the choices made here, and every reading of an equation that cannot be taken "
        "literally, are in <code>docs/paper-notes.md</code>. Where our numbers disagree with the "
        "paper's, the claims table says so.</p>")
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
            ["claim", "paper's figure", "paper", "ours", "verdict"],
            [[esc(c), esc(f), esc(p), esc(o), verdict(v)] for c, f, p, o, v in claims],
            left=4, raw=True)),
        ("Metrics per controller and scenario",
         _metrics_tables(runs) + "<p class=note>convergence: the time after which |e| stays "
         "within the band of the scenario's [metrics] (– = never within the run); TV: total "
         "variation of the torque per second; HF share: share of the torque's power above the "
         "cut-off frequency.</p>"),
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
