"""The paper's claims, each judged by a named rule with its threshold as data.

A :class:`Rule` states its test (``text``, formatted with ``threshold``); a
judge function takes the runs and the rule's threshold and returns what we
measured (``ours``, a sentence built from the numbers), the numbers
themselves and a verdict: ``agrees``, ``partly``, ``differs`` or
``undetermined``.  No verdict is written by hand: change a threshold and the
verdict follows.  Rendering lives in ``paper.py``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from spacearm.experiments.runs import (
    GAS_ERRORS,
    GAS_T_FINAL,
    GAS_TAIL,
    INITIAL_ERROR,
    NOISE_RUNS,
    Spec,
)
from spacearm.metrics import convergence_time, lyapunov
from spacearm.report import fmt

PAPER_CONVERGENCE = {"position": 4.999, "error_sine": 4.994, "error_poly": 5.002}
PAPER_VDOT = -7.957e-6
# the role whose NSMCTC Levenberg-Marquardt tunes (Figs. 6 and 7)
TUNE_ROLE = "paper-uncertain"
TUNED_LABEL = "NSMCTC after LM"
TUNED_FIELDS = ("kp", "kd", "lam1", "lam2", "w0")


def tuned_spec(tune: dict | None) -> Spec | None:
    """NSMCTC with the initial values Levenberg-Marquardt found (Fig. 7)."""
    if not tune or "tuned" not in tune:
        return None
    over = {k: tuple(v) for k, v in tune["tuned"].items() if k in TUNED_FIELDS}
    return Spec(TUNE_ROLE, "sine", TUNED_LABEL, "nsmctc", over)


@dataclass(frozen=True)
class Rule:
    """A named test: ``text`` with ``{threshold}`` fields filled in."""

    name: str
    text: str
    threshold: dict = field(default_factory=dict)

    def describe(self) -> str:
        return f"{self.name}: " + self.text.format(**self.threshold)


@dataclass
class Context:
    """Everything a judge may read."""

    runs: dict                    # (role, trajectory, label) -> Experiment
    cost: dict | None = None
    tune: dict | None = None
    search: list | None = None    # convergence-time search
    gas: dict | None = None       # runs.gas_table


class NoData(Exception):
    """A run a claim needs failed at once, or was not made."""


def _m(ctx: Context, role: str, label: str, traj: str = "sine") -> dict:
    ex = ctx.runs.get((role, traj, label))
    if ex is None:
        raise NoData(f"no {role} {traj} run of {label}")
    m = ex.metrics
    if m.get("rmse") is None or None in m["rmse"]:
        raise NoData(f"the {role} {traj} run of {label} failed at once ({m['message']})")
    return m


def _divisor(m: dict, key: str, what: str) -> list:
    """``m[key]`` to divide by: a run stopped in its first samples has a zero
    error (or torque variation) and nothing to compare, so the claim is
    undetermined rather than a division by zero."""
    v = m.get(key)
    if not v or None in v or not all(v):
        raise NoData(f"the {what} run has a zero {key} ({m['message']})")
    return v


def _three(n_pass: int, n: int) -> str:
    return "agrees" if n_pass == n else ("partly" if n_pass else "differs")


# --- convergence times ------------------------------------------------------

def convergence_search(runs: dict, bands=(1e-2, 1e-3, 1e-4, 1e-5, 1e-6)) -> list[dict]:
    """Candidate convergence times of NSMCTC from the natural initial states.

    The paper gives neither its initial state nor its definition.  The natural
    initial states (at rest at q = 0, at rest at the first reference sample)
    coincide here: both references start at rest at 0.  Definitions: |e|
    stays within a band (per joint), and two read off the figures: the time
    of the position's peak (Fig. 8) and of the error's peak after the first
    second (Figs. 10, 12).
    """
    out = []
    for (role, traj, label), ex in runs.items():
        if label != "NSMCTC" or not ex.result.success:
            continue
        r = ex.result
        for b in bands:
            out.append({"scenario": role, "trajectory": traj, "initial_state": "at rest at q = 0",
                        "definition": f"|e| stays within {b:g} rad", "kind": "band",
                        "times": convergence_time(r.t, r.e, b)})
        late = r.t >= 1.0
        out.append({"scenario": role, "trajectory": traj, "initial_state": "at rest at q = 0",
                    "definition": "peak of q (Fig. 8)", "kind": "figure",
                    "times": [float(r.t[np.argmax(r.q[:, j])]) for j in range(2)]})
        out.append({"scenario": role, "trajectory": traj, "initial_state": "at rest at q = 0",
                    "definition": "peak of |e| after 1 s (Figs. 10, 12)", "kind": "figure",
                    "times": [float(r.t[late][np.argmax(np.abs(r.e[late, j]))])
                              for j in range(2)]})
    return out


def _matches(search: list[dict], target: float, tol: float, trajectories) -> list[dict]:
    return [c for c in search if c["trajectory"] in trajectories
            and any(t is not None and abs(t - target) <= tol for t in c["times"])]


def _judge_convergence(which: str, trajectories: tuple[str, ...]):
    def judge(ctx: Context, th: dict):
        target = PAPER_CONVERGENCE[which]
        found = _matches(ctx.search or [], target, th["tol"], trajectories)
        band = [c for c in found if c["kind"] == "band"]
        fig = [c for c in found if c["kind"] == "figure"]
        cands = [c for c in (ctx.search or []) if c["trajectory"] in trajectories]
        ranged = [t for c in cands if c["kind"] == "band" for t in c["times"]]
        text = (f"searched {len(cands)} (initial state, definition) pairs on "
                f"{', '.join(trajectories)}; band definitions give "
                f"{fmt(sorted({round(t, 3) for t in ranged if t is not None})[:8])} s. ")
        if band:
            text += "match: " + "; ".join(f"{c['scenario']}, {c['definition']}: "
                                          f"{fmt(c['times'])} s" for c in band)
            return text, {"matches": band}, "agrees"
        if fig:
            text += ("no band definition matches; only the figure-read times do ("
                     + "; ".join(f"{c['scenario']}, {c['definition']}: {fmt(c['times'])} s"
                                 for c in fig)
                     + "): 5 s is the reference's half period, where q_d peaks")
            return text, {"matches": fig}, "partly"
        return text + "none found", {"matches": []}, "undetermined"
    return judge


# --- the other claims -------------------------------------------------------

def _judge_poly_larger(ctx: Context, th: dict):
    parts, n_pass = [], 0
    for role in ("paper", "paper-uncertain"):
        s, p = _m(ctx, role, "NSMCTC"), _m(ctx, role, "NSMCTC", "poly")
        ok = all(a >= b for a, b in zip(p["rmse"], s["rmse"]))
        n_pass += ok
        parts.append(f"{role}: polynomial {fmt(p['rmse'])}, sinusoid {fmt(s['rmse'])} rad "
                     f"({'larger' if ok else 'not larger'})")
    return "NSMCTC RMSE " + "; ".join(parts), {}, _three(n_pass, 2)


def _judge_converges(label: str):
    def judge(ctx: Context, th: dict):
        m = _m(ctx, "paper", label)
        conv = m["convergence_time"]
        ok = all(v is not None for v in conv)
        return (f"{label} (paper scenario): |e| stays within {m['band']:g} rad from "
                f"{fmt(conv)} s; max |e| {fmt(m['max_abs_error'])} rad",
                {"convergence_time": conv}, "agrees" if ok else "differs")
    return judge


def _judge_gas(ctx: Context, th: dict):
    per = ctx.gas or {}
    if "NSMCTC" not in per:
        raise NoData("the exact-model runs were not made")
    n_ok = sum(v is not None and v < th["band"] for v in per["NSMCTC"])
    text = (f"no disturbance, exact model, initial errors {fmt(list(GAS_ERRORS))} rad; max |e| "
            f"over the last {GAS_TAIL:g} s of {GAS_T_FINAL:g} s: " + "; ".join(
                f"{lab} {fmt(v, 2)}" for lab, v in per.items()) + " rad")
    return text, {"tail_max_error": per}, _three(n_ok, len(GAS_ERRORS))


def _judge_lyapunov(ctx: Context, th: dict):
    ex = ctx.runs.get(("paper", "sine", "NSMCTC, initial error"))
    if ex is None or not ex.result.success:
        raise NoData("the NSMCTC run from an initial error failed")
    V, Vd = lyapunov(ex.result)
    reaching = V > th["fraction"] * V[0]
    share = float(np.mean(Vd[reaching] < 0.0)) if reaching.any() else 0.0
    t_end = float(ex.result.t[reaching][-1]) if reaching.any() else 0.0
    after = Vd[~reaching]
    share_after = float(np.mean(after < 0.0)) if after.size else None
    text = (f"from {INITIAL_ERROR:g} rad (paper scenario): V0 = {fmt(float(V[0]))}; V' < 0 on "
            f"{100 * share:.1f} % of the samples while V > {th['fraction']:g} V0 (until "
            f"{t_end:.3f} s); afterwards on "
            f"{fmt(None if share_after is None else 100 * share_after, 3)} "
            f"% (V stays below {fmt(float(np.max(V[~reaching])) if after.size else None)}, the "
            f"disturbance keeps it from 0); V' at the end {fmt(float(Vd[-1]))} (paper "
            f"{PAPER_VDOT:g})")
    return text, {"share_reaching": share, "share_after": share_after,
                  "Vdot_end": float(Vd[-1])}, "agrees" if share >= th["share"] else "differs"


def _judge_chattering(ctx: Context, th: dict):
    before = _m(ctx, TUNE_ROLE, "NSMCTC")
    after = _m(ctx, TUNE_ROLE, TUNED_LABEL)
    sign = _m(ctx, "paper", "SMC (sign)")
    b, a = before["chattering_rms"], after["chattering_rms"]
    chatters = [v > th["floor"] for v in b]
    removed = [a[j] <= th["ratio"] * b[j] for j in range(2) if chatters[j]]
    text = (f"{TUNE_ROLE}: torque above the cut-off after removing the model torque of the "
            f"reference (RMS): Fig. 6 NSMCTC {fmt(b)} N m, Fig. 7 after LM "
            f"{fmt(a)} N m (SMC with sign switching: {fmt(sign['chattering_rms'])} N m); "
            f"residual variation {fmt(before['residual_tv'])} -> {fmt(after['residual_tv'])} "
            f"N m/s; total variation {fmt(before['chattering_tv'])} -> "
            f"{fmt(after['chattering_tv'])} N m/s")
    if not any(chatters):
        return text + ": Fig. 6 (NSMCTC before LM) does not chatter", {}, "differs"
    return text, {}, "agrees" if all(removed) else "differs"


def _judge_beats_ctc(ctx: Context, th: dict):
    ctc, ns = _m(ctx, "paper-uncertain", "CTC"), _m(ctx, "paper-uncertain", "NSMCTC")
    stiff = _m(ctx, "paper-uncertain", "CTC, stiff gains")
    none = _m(ctx, "paper-uncertain", "NSMCTC, nothing adapted")
    ours = _m(ctx, "paper-uncertain", "NSMCTC, eta_w = 5 (ours)")
    ratio = [a / b for a, b in zip(ns["rmse"], _divisor(ctc, "rmse", "paper-uncertain CTC"))]
    return (f"RMSE CTC {fmt(ctc['rmse'])} rad, NSMCTC {fmt(ns['rmse'])} rad: ratio "
            f"{fmt(ratio)}. NSMCTC with nothing adapted {fmt(none['rmse'])}, with eta_w = 5 "
            f"(ours) {fmt(ours['rmse'])}; a CTC as stiff as NSMCTC's linear feedback (Kp = 2500, "
            f"Kd = 100) {fmt(stiff['rmse'])} rad",
            {"ratio": ratio}, "agrees" if all(r <= th["ratio"] for r in ratio) else "differs")


def _judge_overshoot(ctx: Context, th: dict):
    _m(ctx, "paper-uncertain", "NSMCTC")
    _m(ctx, "paper-uncertain", "NSMCTC, nothing adapted")
    r_ns = ctx.runs[("paper-uncertain", "sine", "NSMCTC")].result
    r_none = ctx.runs[("paper-uncertain", "sine", "NSMCTC, nothing adapted")].result
    ed_full = np.max(np.abs(r_ns.ed[r_ns.t <= th["window"]]), axis=0)
    ed_none = np.max(np.abs(r_none.ed[r_none.t <= th["window"]]), axis=0)
    more = bool(np.all(ed_full > th["factor"] * ed_none))
    return (f"max |e'| in the first {th['window']:g} s: NSMCTC {fmt(ed_full.tolist())} rad/s, "
            f"with nothing adapted {fmt(ed_none.tolist())} rad/s", {},
            "agrees" if more else "differs")


def _judge_noise(ctx: Context, th: dict):
    deg = {}
    for label in NOISE_RUNS:
        c, n = _m(ctx, "paper", label), _m(ctx, "paper", label + ", sensor noise")
        what = f"paper {label}"
        deg[label] = {"rmse": [b / a for a, b in zip(_divisor(c, "rmse", what), n["rmse"])],
                      "torque_variation": [b / a for a, b in zip(
                          _divisor(c, "chattering_tv", what), n["chattering_tv"])]}
    ns = deg["NSMCTC"]
    others = [lab for lab in deg if lab != "NSMCTC"]
    tests = [all(max(ns[k]) <= min(deg[o][k]) for o in others)
             for k in ("rmse", "torque_variation")]
    text = ("each controller's own degradation with encoder noise (noisy / clean, joints 1, 2): "
            + "; ".join(f"{lab}: RMSE x{fmt(d['rmse'], 3)}, torque variation "
                        f"x{fmt(d['torque_variation'], 3)}" for lab, d in deg.items()))
    return text, {"degradation": deg}, _three(sum(tests), 2)


def _judge_no_model(ctx: Context, th: dict):
    nm = ctx.runs[("paper-uncertain", "sine", "NSMCTC, no model")].metrics
    ns, ctc = _m(ctx, "paper-uncertain", "NSMCTC"), _m(ctx, "paper-uncertain", "CTC")
    tracked = nm["success"] and nm.get("rmse") and None not in nm["rmse"]
    outcome = f"tracks to {fmt(nm['rmse'])} rad" if tracked else f"fails: {nm['message']}"
    return (f"NSMCTC keeps CTC's model feed-forward (eq. 23); with an almost massless model "
            f"(1 g links) it {outcome} (nominal model: {fmt(ns['rmse'])} rad, CTC "
            f"{fmt(ctc['rmse'])} rad)", {},
            "partly" if tracked and max(nm["rmse"]) < min(ctc["rmse"]) else "differs")


def _judge_lm(ctx: Context, th: dict):
    tune = ctx.tune
    if not tune:
        return None
    if "error" in tune:
        return f"not tuned: {tune['error']}", {}, "undetermined"
    before, after = tune["rmse_test_before"], tune["rmse_test_after"]
    if None in (before, after) or None in before or None in after:
        return f"the tuning's runs failed: {tune.get('failures')}", {}, "undetermined"
    return (f"on {tune['scenario']}: cost (1/2 sum e^2, training {tune['train']}, "
            f"{tune['t_final']:g} s) {fmt(tune['cost_before'])} -> {fmt(tune['cost_after'])}; "
            f"held-out {tune['test']} RMSE {fmt(before)} -> {fmt(after)} rad", {},
            "agrees" if all(a <= b for a, b in zip(after, before)) else "differs")


def _judge_cost(ctx: Context, th: dict):
    if not ctx.cost:
        return None
    c = ctx.cost["ns_per_step"]
    ts = ctx.runs[("paper", "sine", "NSMCTC")].result.sample_time
    ratio = c["nsmctc"] / max(c["ctc"], 1e-9)
    share = c["nsmctc"] * 1e-9 / ts
    ok = [ratio <= th["ratio_ctc"], share <= th["share_period"]]
    return (f"per control step (compiled, this machine): CTC {c['ctc']:.0f} ns, SMC "
            f"{c['smc']:.0f} ns, NSMCTC {c['nsmctc']:.0f} ns: {ratio:.1f}x CTC and "
            f"{100 * share:.2g} % of the {ts * 1e3:g} ms control period",
            {"ratio_ctc": ratio, "share_period": share}, _three(sum(ok), 2))


@dataclass(frozen=True)
class Claim:
    key: str
    claim: str
    figure: str
    paper: str
    rule: Rule
    judge: Callable


CONV_TOL = {"tol": 0.01}
CLAIMS: tuple[Claim, ...] = (
    Claim("convergence_position", "Position converges at 4.999 s", "Fig. 8", "4.999 s",
          Rule("convergence-search", "a natural initial state with a band definition gives the "
               "paper's time within {tol} s: agrees; only a time read off the figures "
               "matches: partly; none: undetermined", CONV_TOL),
          _judge_convergence("position", ("sine",))),
    Claim("convergence_error_sine", "Error converges at 4.994 s (sinusoid)", "Fig. 10",
          "4.994 s", Rule("convergence-search", "as above, within {tol} s", CONV_TOL),
          _judge_convergence("error_sine", ("sine",))),
    Claim("convergence_error_poly", "Error converges at 5.002 s (polynomial)", "Fig. 12",
          "5.002 s", Rule("convergence-search", "as above, within {tol} s", CONV_TOL),
          _judge_convergence("error_poly", ("poly",))),
    Claim("poly_error_larger", "Tracking error slightly larger on the polynomial than on "
          "the sinusoid", "Figs. 10, 12", "qualitative",
          Rule("poly-vs-sine", "NSMCTC RMSE polynomial >= sinusoid on both joints, on both "
               "plants: agrees; on one plant: partly; none: differs"), _judge_poly_larger),
    Claim("ctc_converges", "CTC achieves convergence (reading: plain CTC)", "Fig. 5",
          "qualitative", Rule("stays-in-band", "|e| within the scenario band by the end of "
                              "the run, both joints"), _judge_converges("CTC")),
    Claim("ctc_converges_nsmctc", "\"The proposed CTC\" achieves convergence (reading: "
          "NSMCTC, sec. 4.1)", "Fig. 5", "qualitative",
          Rule("stays-in-band", "|e| within the scenario band by the end of the run, both "
               "joints"), _judge_converges("NSMCTC")),
    Claim("asymptotic", "The error converges to zero: global asymptotic stability",
          "Fig. 16, sec. 5", "qualitative",
          Rule("gas-sweep", "no disturbance, exact model: NSMCTC's max |e| over the end of "
               "the run below {band} rad from every initial error of the sweep: agrees; "
               "from some: partly; none: differs", {"band": 1e-6}), _judge_gas),
    Claim("lyapunov", "V' = -7.957e-6 < 0: stability", "sec. 4", "-7.957e-6",
          Rule("vdot-reaching", "from an initial error, V' < 0 on at least {share} of the "
               "samples while V > {fraction} V0", {"share": 0.99, "fraction": 0.01}),
          _judge_lyapunov),
    Claim("chattering", "The LM fine tuning removes NSMCTC's chattering", "Figs. 6-7",
          "qualitative",
          Rule("residual-hf", "Fig. 6 chatters: RMS of the torque residual (torque minus the "
               "model torque of the reference) above the cut-off > {floor} N m on a joint; "
               "removed: Fig. 7's <= {ratio} x Fig. 6's on each such joint",
               {"floor": 0.01, "ratio": 0.5}), _judge_chattering),
    Claim("beats_ctc", "The proposed controller beats traditional CTC under uncertainty",
          "Figs. 13-16", "qualitative",
          Rule("rmse-ratio", "NSMCTC / CTC RMSE <= {ratio} on both joints (paper-uncertain)",
               {"ratio": 0.2}), _judge_beats_ctc),
    Claim("overshoot", "Slight overshoot in e' from the large learning rate", "Fig. 17",
          "qualitative",
          Rule("learning-overshoot", "max |e'| in the first {window} s > {factor} x the same "
               "controller with nothing adapted, both joints", {"window": 1.0, "factor": 1.1}),
          _judge_overshoot),
    Claim("noise", "NSMCTC reduces the impact of noise", "Fig. 7", "qualitative",
          Rule("own-degradation", "NSMCTC's noisy/clean ratios of RMSE and of torque "
               "variation each <= every other controller's: both: agrees; one: partly; "
               "none: differs"), _judge_noise),
    Claim("no_model", "Adapts to the dynamic model without prior knowledge", "sec. 5",
          "qualitative", Rule("massless-model", "with a 1 g model NSMCTC completes and its "
                              "worst RMSE is below CTC's best (with the true-ish model): "
                              "partly (it still uses a model); else differs"),
          _judge_no_model),
    Claim("lm", "Levenberg-Marquardt training reduces the error", "sec. 4", "qualitative",
          Rule("held-out", "held-out RMSE after <= before on both joints"), _judge_lm),
    Claim("cost", "Low computational cost", "sec. 4.1, 5", "qualitative",
          Rule("cost", "NSMCTC's step <= {ratio_ctc} x CTC's and <= {share_period:.0%} of "
               "the control period: both: agrees; one: partly; none: differs",
               {"ratio_ctc": 5.0, "share_period": 0.1}), _judge_cost),
)


def judge_all(ctx: Context, claims=CLAIMS) -> list[dict]:
    """One row per claim: key, claim, figure, paper, rule, ours, numbers, verdict."""
    rows = []
    for c in claims:
        try:
            got = c.judge(ctx, c.rule.threshold)
        except NoData as exc:
            got = (f"not evaluated: {exc}", {}, "undetermined")
        if got is None:  # not measured (--no-cost)
            continue
        ours, numbers, verdict = got
        rows.append({"key": c.key, "claim": c.claim, "paper_figure": c.figure,
                     "paper": c.paper, "rule": c.rule.describe(), "ours": ours,
                     "numbers": numbers, "verdict": verdict})
    return rows
