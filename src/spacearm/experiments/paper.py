"""Every experiment of the paper's section 4, our figures beside its claims.

:func:`reproduce` runs the experiments on the packaged ``paper`` and
``paper-uncertain`` scenarios (or copies of them), writes the counterparts of
Figs. 4-17, the adapted gains, V and V', ``metrics.json`` and a
self-contained ``report.html`` with a metrics table per scenario and a claims
table (claim | the paper's figure | ours | agrees or not).
"""

from __future__ import annotations

import dataclasses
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
from spacearm.output import start_child
from spacearm.report import esc, fmt, image, page, table, verdict
from spacearm.scenarios import Scenario, load_scenario, run
from spacearm.simulation import Sensor, SimResult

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
    # a CTC as stiff as NSMCTC's linear feedback (critically damped at 50 rad/s):
    # separates what NSMCTC gains by stiffness from what it gains by adaptation
    ("CTC, stiff gains", "ctc", {"kp": (2500.0, 2500.0), "kd": (100.0, 100.0)}),
    # "adaptation to the system's dynamic model without prior knowledge" (sec. 5):
    # NSMCTC with an almost massless model of the arm
    ("NSMCTC, no model", "nsmctc", {"model": "massless"}),
)
# sensor noise (Fig. 7: "reducing the impact of noise"): encoder noise std
NOISE = {"noise_q": (1e-4, 1e-4), "noise_qd": (1e-3, 1e-3)}  # [rad], [rad/s]
NOISE_RUNS = ("CTC", "SMC (tanh)", "NSMCTC")
# initial errors for the convergence claims (the paper gives no initial state)
CONVERGENCE_SWEEP = (0.01, 0.05, 0.1, 0.2, 0.3)  # [rad]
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
        for label, name, over in RUNS:
            if label in NOISE_RUNS:
                _one(runs, key, sc, "sine", label + ", sensor noise", name, over, band, hf,
                     progress, sensor=Sensor(**NOISE, seed=1))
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
    over = dict(over)
    if over.get("model") == "massless":
        params = dataclasses.replace(sc.model.params, m=(1e-3, 1e-3),
                                     I=(0.0, 0.0))
        over["model"] = type(sc.model)(params)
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


def _convergence_sweep(sc: Scenario, trajectory: str = "sine") -> dict[float, list]:
    """NSMCTC's convergence time from each initial error of CONVERGENCE_SWEEP."""
    band = sc.metrics["band"]
    out = {}
    q0, qd0, _ = sc.reference(trajectory).evaluate([0.0])
    for err in CONVERGENCE_SWEEP:
        x0 = sc.plant.initial_state(q0[0] + err, qd0[0])
        r = run(sc, "nsmctc", trajectory=trajectory, x0=x0)
        out[err] = evaluate(r, band=band)["convergence_time"] if r.success else [None, None]
    return out


def _claims(runs, cost: dict | None, tune: dict | None, sweeps: dict) -> list[dict]:
    """One row per claim of sections 4 and 5: key, claim, paper's figure, the
    paper's number, ours, verdict (agrees / partly / differs / undetermined).

    A claim whose runs produced no metrics (an edited scenario whose run fails
    at its first sample) is reported as undetermined, with the reason.
    """
    rows: list[dict] = []
    for key, claim, fig, paper, build in _CLAIMS:
        try:
            ours, verdict = build(runs, cost, tune, sweeps)
        except _NoData as exc:
            ours, verdict = f"not evaluated: {exc}", "undetermined"
        if ours is not None:
            rows.append({"key": key, "claim": claim, "paper_figure": fig, "paper": paper,
                         "ours": ours, "verdict": verdict})
    return rows


class _NoData(Exception):
    """A run a claim needs has no metrics."""


def _M(runs, scn, label, traj="sine") -> dict:
    m = runs[(scn, traj, label)].metrics
    if m.get("rmse") is None or None in m["rmse"]:
        raise _NoData(f"the {scn} {traj} run of {label} failed at once ({m['message']})")
    return m


def _sweep_text(sw) -> str:
    return "; ".join(f"{e:g} rad: {fmt(t)} s" for e, t in sw.items())


def _c_convergence_position(runs, cost, tune, sweeps):
    m = _M(runs, "paper", "NSMCTC")
    return (f"The paper gives neither its initial state nor its definition of convergence; "
            f"ours: |e| stays within {m['band']:g} rad. Starting on the reference: "
            f"{fmt(m['convergence_time'])} s. From an initial error of "
            + _sweep_text(sweeps["paper/sine"]) + " (joints 1, 2): the time is set by the "
            "initial state, which the paper does not give", "undetermined")


def _c_convergence_sine(runs, cost, tune, sweeps):
    return ("as above; under uncertainty: " + _sweep_text(sweeps["paper-uncertain/sine"]),
            "undetermined")


def _c_convergence_poly(runs, cost, tune, sweeps):
    return "from an initial error of " + _sweep_text(sweeps["paper/poly"]), "undetermined"


def _c_poly_larger(runs, cost, tune, sweeps):
    ns_s, ns_p = _M(runs, "paper", "NSMCTC"), _M(runs, "paper", "NSMCTC", "poly")
    larger = all(p >= s_ for p, s_ in zip(ns_p["rmse"], ns_s["rmse"]))
    return (f"NSMCTC RMSE polynomial {fmt(ns_p['rmse'])} rad, sinusoid {fmt(ns_s['rmse'])} rad",
            "agrees" if larger else "differs")


def _c_ctc_converges(runs, cost, tune, sweeps):
    m = _M(runs, "paper", "CTC")
    conv = m["convergence_time"]
    return (f"CTC with the paper's gains never stays within {m['band']:g} rad ({fmt(conv)}): "
            f"the disturbance leaves an error of {fmt(m['max_abs_error'])} rad",
            "differs" if any(v is None for v in conv) else "agrees")


def _c_asymptotic(runs, cost, tune, sweeps):
    never = [e for e, t in sweeps["paper/sine"].items() if any(v is None for v in t)]
    return ("the error stays bounded but not zero (the disturbance acts at all times: ultimate "
            "boundedness); " + (f"from {fmt(never)} rad NSMCTC does not converge within the "
                                "run: once tanh saturates the sliding term is a bounded push"
                                if never else "every initial error of the sweep converged"),
            "differs")


def _c_lyapunov(runs, cost, tune, sweeps):
    ly = _M(runs, "paper", "NSMCTC")["lyapunov"]
    ly_u = _M(runs, "paper-uncertain", "NSMCTC")["lyapunov"]
    ly_c = _M(runs, "paper", "CTC")["lyapunov"]
    share = ly["Vdot_nonpositive_share"]
    return (f"V' at the end {fmt(ly['Vdot_end'])}, mean {fmt(ly['Vdot_mean'])}; V' <= 0 on "
            f"{100 * share:.0f} % of samples (uncertain plant: "
            f"{100 * ly_u['Vdot_nonpositive_share']:.0f} %; CTC: "
            f"{100 * ly_c['Vdot_nonpositive_share']:.0f} %). V stays below {fmt(ly['V_max'])}: "
            "bounded, not decreasing. (V of NSMCTC uses its s = tanh(y), dimensionless; it is "
            "not comparable across controllers)", "agrees" if share > 0.99 else "differs")


def _c_chattering(runs, cost, tune, sweeps):
    sgn, sin_ = _M(runs, "paper", "SMC (sign)"), _M(runs, "paper", "SMC (sin)")
    ns = _M(runs, "paper", "NSMCTC")
    ok = all(a < b for a, b in zip(ns["chattering_tv"], sgn["chattering_tv"]))
    return (f"torque total variation [N m/s]: SMC sign {fmt(sgn['chattering_tv'])}, SMC sin "
            f"{fmt(sin_['chattering_tv'])}, NSMCTC {fmt(ns['chattering_tv'])}; power above the "
            f"cut-off: SMC sign {fmt(sgn['chattering_hf'])}, NSMCTC {fmt(ns['chattering_hf'])}. "
            "The paper's own sin switching with alpha = 0.05 chatters no more than NSMCTC at a "
            "1 ms sample; chattering appears with sign switching, or at the paper's equivalent "
            "slope 2000 1/s, which a 1 ms loop cannot follow (it diverges)",
            "partly" if ok else "differs")


def _c_beats_ctc(runs, cost, tune, sweeps):
    ctc, ns = _M(runs, "paper-uncertain", "CTC"), _M(runs, "paper-uncertain", "NSMCTC")
    stiff = _M(runs, "paper-uncertain", "CTC, stiff gains")
    none = _M(runs, "paper-uncertain", "NSMCTC, nothing adapted")
    if not all(ctc["rmse"]):  # a run stopped in its first samples has no error to compare
        raise _NoData(f"the CTC run has a zero RMSE ({ctc['message']})")
    ratio = [a / b for a, b in zip(ns["rmse"], ctc["rmse"])]
    c = runs[("paper-uncertain", "sine", "CTC")].result.controller
    return (f"RMSE CTC (Kp = {fmt(list(c.kp))}, Kd = {fmt(list(c.kd))}) {fmt(ctc['rmse'])} rad, "
            f"NSMCTC {fmt(ns['rmse'])} rad: "
            f"ratio {fmt(ratio)}. Much of it is stiffness: a CTC as stiff as NSMCTC's linear "
            f"feedback (Kp = 2500, Kd = 100) reaches {fmt(stiff['rmse'])} rad, NSMCTC with "
            f"nothing adapted {fmt(none['rmse'])} rad; the network takes it the rest of the way",
            "agrees" if all(r <= 0.2 for r in ratio) else "differs")


def _c_overshoot(runs, cost, tune, sweeps):
    _M(runs, "paper-uncertain", "NSMCTC")
    _M(runs, "paper-uncertain", "NSMCTC, nothing adapted")
    r_ns = runs[("paper-uncertain", "sine", "NSMCTC")].result
    r_none = runs[("paper-uncertain", "sine", "NSMCTC, nothing adapted")].result
    ed_full = np.max(np.abs(r_ns.ed[r_ns.t <= 1.0]), axis=0)
    ed_none = np.max(np.abs(r_none.ed[r_none.t <= 1.0]), axis=0)
    more = bool(np.all(ed_full > 1.1 * ed_none))
    why = ("the learning adds to the early peak" if more else
           "the early peak is the start-up transient, there without any learning")
    return (f"max |e'| in the first second: NSMCTC {fmt(ed_full.tolist())} rad/s, with nothing "
            f"adapted {fmt(ed_none.tolist())} rad/s: {why}", "agrees" if more else "differs")


def _c_noise(runs, cost, tune, sweeps):
    cn, nn = _M(runs, "paper", "CTC, sensor noise"), _M(runs, "paper", "NSMCTC, sensor noise")
    better = all(a < b for a, b in zip(nn["rmse"], cn["rmse"]))
    noisier = any(a > b for a, b in zip(nn["chattering_tv"], cn["chattering_tv"]))
    return (f"with encoder noise (std {NOISE['noise_q'][0]:g} rad, {NOISE['noise_qd'][0]:g} "
            f"rad/s): RMSE CTC {fmt(cn['rmse'])}, NSMCTC {fmt(nn['rmse'])} rad; torque variation "
            f"CTC {fmt(cn['chattering_tv'])}, NSMCTC {fmt(nn['chattering_tv'])} N m/s"
            + (": NSMCTC tracks better but its stiffer feedback passes more of the noise to the "
               "torque" if better and noisier else ""),
            ("agrees" if better and not noisier else "partly" if better else "differs"))


def _c_no_model(runs, cost, tune, sweeps):
    nm = runs[("paper-uncertain", "sine", "NSMCTC, no model")].metrics
    ns, ctc = _M(runs, "paper-uncertain", "NSMCTC"), _M(runs, "paper-uncertain", "CTC")
    tracked = nm["success"] and nm.get("rmse") and None not in nm["rmse"]
    outcome = f"tracks to {fmt(nm['rmse'])} rad" if tracked else f"fails: {nm['message']}"
    return (f"NSMCTC as read keeps CTC's model feed-forward (eq. 23); with an almost massless "
            f"model (1 g links) it {outcome} (with the nominal model: {fmt(ns['rmse'])} rad)",
            "partly" if tracked and max(nm["rmse"]) < min(ctc["rmse"]) else "differs")


def _c_lm(runs, cost, tune, sweeps):
    if not tune:
        return None, None  # not measured (--no-cost, or the second process failed)
    if "error" in tune:
        return f"not tuned: {tune['error']}", "undetermined"
    before, after = tune["rmse_test_before"], tune["rmse_test_after"]
    if None in before or None in after:
        return f"the tuning's runs failed: {tune.get('failures')}", "undetermined"
    return (f"on {tune['scenario']}: cost (1/2 sum e^2, training {tune['train']}) "
            f"{fmt(tune['cost_before'])} -> {fmt(tune['cost_after'])}; held-out {tune['test']} "
            f"RMSE {fmt(before)} -> {fmt(after)} rad",
            "agrees" if all(a <= b for a, b in zip(after, before)) else "differs")


def _c_cost(runs, cost, tune, sweeps):
    if not cost:
        return None, None
    c = cost["ns_per_step"]
    ts = runs[("paper", "sine", "NSMCTC")].result.sample_time
    return (f"controller cost per step (compiled, this machine): PD {c['pd']:.0f} ns, CTC "
            f"{c['ctc']:.0f} ns, SMC {c['smc']:.0f} ns, NSMCTC {c['nsmctc']:.0f} ns "
            f"({c['nsmctc'] / max(c['ctc'], 1e-9):.0f}x CTC, and "
            f"{100 * c['nsmctc'] * 1e-9 / ts:.2g} % of the {ts * 1e3:g} ms control period)",
            "agrees" if c["nsmctc"] < 20_000 else "differs")


# (key, claim, the paper's figure, the paper's number, how we judge it)
_CLAIMS = (
    ("convergence_position", "Position converges at 4.999 s", "Fig. 8", "4.999 s",
     _c_convergence_position),
    ("convergence_error_sine", "Error converges at 4.994 s (sinusoid)", "Fig. 10", "4.994 s",
     _c_convergence_sine),
    ("convergence_error_poly", "Error converges at 5.002 s (polynomial)", "Fig. 12", "5.002 s",
     _c_convergence_poly),
    ("poly_error_larger", "Tracking error slightly larger on the polynomial than on the "
     "sinusoid", "Figs. 10, 12", "qualitative", _c_poly_larger),
    ("ctc_converges", "CTC achieves convergence", "Fig. 5", "qualitative", _c_ctc_converges),
    ("asymptotic", "The error converges to zero at all times: global asymptotic stability",
     "Fig. 16, sec. 5", "qualitative", _c_asymptotic),
    ("lyapunov", "V' = -7.957e-6 < 0: stability", "sec. 4", "-7.957e-6", _c_lyapunov),
    ("chattering", "NSMCTC removes SMC's chattering", "Figs. 6-7", "qualitative",
     _c_chattering),
    ("beats_ctc", "The proposed controller beats traditional CTC under uncertainty",
     "Figs. 13-16", "qualitative", _c_beats_ctc),
    ("overshoot", "Slight overshoot in e' from the large learning rate", "Fig. 17",
     "qualitative", _c_overshoot),
    ("noise", "NSMCTC reduces the impact of noise", "Fig. 7", "qualitative", _c_noise),
    ("no_model", "Adapts to the dynamic model without prior knowledge", "sec. 5",
     "qualitative", _c_no_model),
    ("lm", "Levenberg-Marquardt training reduces the error", "sec. 4", "qualitative", _c_lm),
    ("cost", "Low computational cost", "sec. 4.1, 5", "qualitative", _c_cost),
)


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


def _start_sidecar(nominal: str, uncertain: str, out: Path):
    path = out / ".sidecar.json"
    cmd = [sys.executable, "-m", "spacearm.experiments.sidecar", nominal, uncertain, str(path)]
    # started through spacearm.output, which ends it with the command (error, interrupt)
    return start_child(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE), path


def _finish_sidecar(job) -> tuple[dict | None, dict | None]:
    """(cost, tune) from the second process; (None, None) if it failed."""
    proc, path = job
    _, err = proc.communicate()
    try:
        if proc.returncode != 0:
            raise RuntimeError(err.decode(errors="replace").strip().splitlines()[-1:])
        doc = json.loads(path.read_text())
        doc["cost"]["method"] += "; measured in a second process while the experiments ran"
        return doc["cost"], doc["tune"]
    except (OSError, ValueError, KeyError, RuntimeError) as exc:  # the report says so
        print(f"cost per step and tuning not measured: {exc}", file=sys.stderr)
        return None, None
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
    job = (_start_sidecar(scs["paper"].source, scs["paper-uncertain"].source, out)
           if measure_cost else None)
    runs = _run_all(scs, progress)
    sweeps = {f"{role}/{traj}": _convergence_sweep(scs[role], traj)
              for role, traj in (("paper", "sine"), ("paper-uncertain", "sine"),
                                 ("paper", "poly"))}
    progress(f"convergence from initial errors {CONVERGENCE_SWEEP} rad: done")
    figs = _figures(runs, out)
    progress(f"figures: {len(figs)} written")
    cost, tune = _finish_sidecar(job) if job else (None, None)
    if cost:
        progress("cost per control step: " + ", ".join(
            f"{k} {v:.0f} ns" for k, v in cost["ns_per_step"].items()))
    if tune and "error" not in tune:
        progress(f"Levenberg-Marquardt on {tune['scenario']}: held-out RMSE "
                 f"{fmt(tune['rmse_test_before'])} -> {fmt(tune['rmse_test_after'])} rad")
    claims = _claims(runs, cost, tune, sweeps)
    doc = {
        "scenarios": {role: sc.source for role, sc in scs.items()},
        "runs": [{"scenario": e.scenario, "trajectory": e.trajectory, "controller": e.label,
                  **e.metrics} for e in runs.values()],
        "claims": claims,
        "convergence_sweep": {k: {str(e): t for e, t in v.items()} for k, v in sweeps.items()},
        "cost_per_step": cost,
        "levenberg_marquardt": tune,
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
            [[esc(c["claim"]), esc(c["paper_figure"]), esc(c["paper"]), esc(c["ours"]),
              verdict(c["verdict"])] for c in claims],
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
