"""The paper's claims, each judged by a named rule with its threshold as data.

A :class:`Rule` states its test (``text``, formatted with ``threshold``); a
judge function takes the runs and the rule's threshold and returns what we
measured (``ours``, a sentence built from the numbers), the numbers
themselves and a verdict: ``agrees``, ``partly``, ``differs`` or
``undetermined``.  No verdict is written by hand: change a threshold and the
verdict follows.  Rendering lives in ``paper.py``.

Every rule carries two controls, each a function of the reproduction's
context that returns the context of a run known to have the property
(``positive``: the rule must give one of its ``holds`` verdicts) and of a
run known to lack it (``negative``: the rule must give one of
``rejects``).  Most controls put another run of the run matrix in the place
of the judged one (a stiff CTC where NSMCTC was, a detuned CTC, SMC with
sign switching...); :func:`judge_all` runs both on the reproduction's own
runs, and a rule whose controls do not come out right gives the verdict
``rule not valid`` instead of its verdict.  The claims are judged under every
reading of eq. (45)-(46) (:func:`judge_readings`); the controls do not depend
on the reading.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from spacearm.experiments.runs import (
    BASE_READING,
    CONVERGING,
    DETUNED,
    GAS_ERRORS,
    GAS_T_FINAL,
    GAS_TAIL,
    INITIAL_ERROR,
    NOISE_RUNS,
    SIGN_FAST,
    UNTUNED,
    UNTUNED_LABEL,
    Spec,
)
from spacearm.metrics import convergence_time, lyapunov_v
from spacearm.report import fmt

PAPER_CONVERGENCE = {"position": 4.999, "error_sine": 4.994, "error_poly": 5.002}
PAPER_VDOT = -7.957e-6
# the paper's section-4 numbers, the values Fig. 7 runs (and LM is compared with)
PAPER_NUMBERS = {"kp": (12.5, 12.5), "kd": (12.5, 12.5), "lam1": (100.0, 100.0),
                 "lam2": (0.05, 0.05)}
VERDICTS = ("agrees", "partly", "differs", "undetermined", "rule not valid")
# the control runs the rules read besides the run matrix: runs.control_specs
# the role whose NSMCTC Levenberg-Marquardt tunes (Figs. 6 and 7)
TUNE_ROLE = "paper-uncertain"
TUNED_LABEL = "NSMCTC after LM"
TUNED_FIELDS = ("kp", "kd", "lam1", "lam2", "w0")


def tuned_spec(tune: dict | None) -> Spec | None:
    """NSMCTC with the initial values Levenberg-Marquardt found from Fig. 6's start
    (lm_tuned.png)."""
    if not tune or "tuned" not in tune:
        return None
    over = {k: tuple(v) for k, v in tune["tuned"].items() if k in TUNED_FIELDS}
    return Spec(TUNE_ROLE, "sine", TUNED_LABEL, "nsmctc", {**UNTUNED, **over})


@dataclass(frozen=True)
class Rule:
    """A named test: ``text`` with ``{threshold}`` fields filled in, and its
    controls (``positive``, ``negative``: context -> the control's context;
    None: the claim cannot be tested, and ``text`` says why)."""

    name: str
    text: str
    threshold: dict = field(default_factory=dict)
    positive: Callable | None = None
    negative: Callable | None = None
    holds: tuple[str, ...] = ("agrees",)
    rejects: tuple[str, ...] = ("differs",)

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
    period: float | None = None   # the control period the cost is judged against [s]
    reading: str = BASE_READING


def _with(ctx: Context, **changes) -> Context:
    return dataclasses.replace(ctx, **changes)


def relabel(*pairs):
    """A control: ``(destination, source)`` keys, each (role, trajectory,
    label); the judged run ``destination`` replaced by the run ``source``."""
    def control(ctx: Context) -> Context:
        runs = dict(ctx.runs)
        for dst, src in pairs:
            if src not in ctx.runs:
                raise NoData(f"no control run {src}")
            runs[dst] = ctx.runs[src]
        return _with(ctx, runs=runs)
    return control


def K(role: str, label: str, traj: str = "sine") -> tuple:
    return (role, traj, label)


P, U = "paper", "paper-uncertain"
IE = ", initial error"
NZ = ", sensor noise"
STIFF = "CTC, stiff gains"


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


def _vals(m: dict, key: str, what: str) -> list:
    """``m[key]``, every joint's number: a run that failed part way has none for
    some metrics, and the claim is then undetermined."""
    v = m.get(key)
    if v is None or None in v:
        raise NoData(f"the {what} run has no {key} ({m.get('message', '')})")
    return v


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


def _result(ctx: Context, key: tuple):
    ex = ctx.runs.get(key)
    if ex is None or ex.result is None or not ex.result.success:
        raise NoData(f"the run {' '.join(key)} failed or was not made")
    return ex.result


# --- convergence times ------------------------------------------------------

def convergence_search(runs: dict, bands=(1e-2, 1e-3, 1e-4, 1e-5, 1e-6),
                       label: str = "NSMCTC") -> list[dict]:
    """Candidate convergence times of ``label`` from the natural initial states.

    The paper gives neither its initial state nor its definition.  The natural
    initial states (at rest at q = 0, at rest at the first reference sample)
    coincide here: both references start at rest at 0.  Definitions: |e|
    stays within a band (per joint), and two read off the figures: the time
    of the position's peak (Fig. 8) and of the error's peak after the first
    second (Figs. 10, 12).  The figure-read times are the reference's own
    shape (its peak at the half period) whatever the controller does.
    """
    out = []
    for (role, traj, name), ex in runs.items():
        if name != label or ex.result is None or not ex.result.success:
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
        if not cands:
            raise NoData("no run to search")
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
                     + "), which the reference's own shape produces (q_d peaks at its half "
                       "period, 5 s): undetermined")
            return text, {"matches": fig}, "undetermined"
        return text + "none matches", {"matches": []}, "differs"
    return judge


def _search_control(label: str, trajectories: tuple[str, ...]):
    """The convergence search on one control run, its entries standing for
    ``trajectories`` (the control's error dynamics do not depend on the reference)."""
    def control(ctx: Context) -> Context:
        search = convergence_search(ctx.runs, label=label)
        if not search:
            raise NoData(f"no control run {label}")
        return _with(ctx, search=[{**c, "trajectory": t} for c in search
                                  for t in trajectories])
    return control


# --- the other claims -------------------------------------------------------

def _judge_poly_larger(ctx: Context, th: dict):
    parts, n_pass = [], 0
    for role in (P, U):
        s, p = _m(ctx, role, "NSMCTC"), _m(ctx, role, "NSMCTC", "poly")
        ok = all(a >= b for a, b in zip(p["rmse"], s["rmse"]))
        n_pass += ok
        parts.append(f"{role}: polynomial {fmt(p['rmse'])}, sinusoid {fmt(s['rmse'])} rad "
                     f"({'larger' if ok else 'not larger'})")
    return "NSMCTC RMSE " + "; ".join(parts), {}, _three(n_pass, 2)


def _judge_converges(label: str):
    def judge(ctx: Context, th: dict):
        m = _m(ctx, P, label + IE)
        conv = m["convergence_time"]
        ok = all(v is not None for v in conv)
        return (f"{label} (paper scenario) from an initial error of {INITIAL_ERROR:g} rad: "
                f"|e| stays within {m['band']:g} rad from {fmt(conv)} s; max |e| over the run "
                f"{fmt(m['max_abs_error'])} rad", {"convergence_time": conv},
                "agrees" if ok else "differs")
    return judge


def _judge_gas(ctx: Context, th: dict):
    per = ctx.gas or {}
    if "NSMCTC" not in per:
        raise NoData("the exact-model runs were not made")
    rel = [None if v is None else v / e0 for v, e0 in zip(per["NSMCTC"], GAS_ERRORS)]
    n_ok = sum(v is not None and v <= th["decay"] for v in rel)
    text = (f"no disturbance, exact model, initial errors {fmt(list(GAS_ERRORS))} rad; max |e| "
            f"over the last {GAS_TAIL:g} s of {GAS_T_FINAL:g} s over the initial error: "
            f"NSMCTC {fmt(rel, 2)} (absolute: " + "; ".join(
                f"{lab} {fmt(v, 2)}" for lab, v in per.items()) + " rad)")
    return text, {"tail_max_error": per, "relative": rel}, _three(n_ok, len(GAS_ERRORS))


def _surface(r) -> np.ndarray:
    """The unsaturated sliding surface of eq. (62): NSMCTC's y = Lambda1 e +
    Lambda2 e' (eq. 27, before the activation of eq. 28) with its logged
    Lambdas; every other controller's own logged s (linear already)."""
    if "lam1_1" in r.internals:
        n = r.n_joints
        l1 = np.column_stack([r.internals[f"lam1_{i + 1}"] for i in range(n)])
        l2 = np.column_stack([r.internals[f"lam2_{i + 1}"] for i in range(n)])
        return l1 * r.e + l2 * r.ed
    return r.s


def _judge_lyapunov(ctx: Context, th: dict):
    r = _result(ctx, K(P, "NSMCTC" + IE))
    V = lyapunov_v(_surface(r), r.plant.mass_matrices(r.q))
    Vd = np.gradient(V, r.t)
    reaching = V > th["fraction"] * V[0]
    share = float(np.mean(Vd[reaching] <= 0.0)) if reaching.any() else 0.0
    t_end = float(r.t[reaching][-1]) if reaching.any() else 0.0
    end = float(Vd[-1])
    same_order = end < 0 and abs(math.log10(abs(end) / abs(PAPER_VDOT))) <= th["decades"]
    text = (f"V = 1/2 s^T M s with the unsaturated s of eq. (62) (Lambda1 e + Lambda2 e'), "
            f"from {INITIAL_ERROR:g} rad (paper scenario): V0 = {fmt(float(V[0]))}; V' <= 0 on "
            f"{100 * share:.1f} % of the samples while V > {th['fraction']:g} V0 (until "
            f"{t_end:.3f} s); V' at the end of the run {fmt(end)} against the paper's "
            f"{PAPER_VDOT:g}: {'the same' if same_order else 'not the same'} order of magnitude "
            f"(within {th['decades']:g} decade, negative)")
    return text, {"share_reaching": share, "Vdot_end": end, "same_order": same_order}, (
        "agrees" if share >= th["share"] else "differs")


def _judge_chattering(ctx: Context, th: dict):
    before = _m(ctx, TUNE_ROLE, UNTUNED_LABEL + NZ)
    after = _m(ctx, TUNE_ROLE, "NSMCTC" + NZ)
    b = _vals(before, "chattering_rms", "Fig. 6")
    a = _vals(after, "chattering_rms", "Fig. 7")
    chatters = [v > th["floor"] for v in b]
    removed = [a[j] <= th["ratio"] * b[j] for j in range(2) if chatters[j]]
    text = (f"{TUNE_ROLE} with sensor noise: torque above the cut-off after removing the model "
            f"torque of the reference (RMS): Fig. 6 (untuned start) {fmt(b)} N m, Fig. 7 (the "
            f"paper's numbers) {fmt(a)} N m; residual variation {fmt(before['residual_tv'])} -> "
            f"{fmt(after['residual_tv'])} N m/s; total variation "
            f"{fmt(before['chattering_tv'])} -> {fmt(after['chattering_tv'])} N m/s")
    if not any(chatters):
        return text + ": Fig. 6 does not chatter", {}, "differs"
    return text, {}, "agrees" if all(removed) else "differs"


def _judge_beats_ctc(ctx: Context, th: dict):
    ctc, ns = _m(ctx, U, "CTC"), _m(ctx, U, "NSMCTC")
    matched = _m(ctx, U, "CTC, matched bandwidth")
    stiff = _m(ctx, U, STIFF)
    none = _m(ctx, U, "NSMCTC, nothing adapted")
    nonet = _m(ctx, U, "NSMCTC, no network")
    ratio = [a / b for a, b in zip(ns["rmse"], _divisor(ctc, "rmse", "paper-uncertain CTC"))]
    rm = [a / b for a, b in zip(ns["rmse"], _divisor(matched, "rmse", "matched CTC"))]
    first = all(r <= th["ratio"] for r in ratio)
    second = all(r <= th["matched"] for r in rm)
    verdict = "agrees" if first and second else ("partly" if first else "differs")
    return (f"RMSE CTC (Kp = Kd = 12.5) {fmt(ctc['rmse'])} rad, NSMCTC {fmt(ns['rmse'])} rad: "
            f"ratio {fmt(ratio)}; against the CTC of matched bandwidth (NSMCTC's own linear "
            f"gains) {fmt(matched['rmse'])} rad: ratio {fmt(rm)}. What the adaptation and the "
            f"network contribute: NSMCTC with nothing adapted {fmt(none['rmse'])}, without the "
            f"network {fmt(nonet['rmse'])} rad; a CTC with Kp = 2500, Kd = 100 "
            f"{fmt(stiff['rmse'])} rad",
            {"ratio": ratio, "ratio_matched": rm}, verdict)


def _judge_overshoot(ctx: Context, th: dict):
    r_ns = _result(ctx, K(U, "NSMCTC"))
    r_none = _result(ctx, K(U, "NSMCTC, nothing adapted"))
    ed_full = np.max(np.abs(r_ns.ed[r_ns.t <= th["window"]]), axis=0)
    ed_none = np.max(np.abs(r_none.ed[r_none.t <= th["window"]]), axis=0)
    more = bool(np.all(ed_full > th["factor"] * ed_none))
    return (f"max |e'| in the first {th['window']:g} s: NSMCTC {fmt(ed_full.tolist())} rad/s, "
            f"with nothing adapted {fmt(ed_none.tolist())} rad/s", {},
            "agrees" if more else "differs")


def _judge_noise(ctx: Context, th: dict):
    deg, noisy = {}, {}
    for label in NOISE_RUNS:
        c, n = _m(ctx, P, label), _m(ctx, P, label + NZ)
        what = f"paper {label}"
        noisy[label] = {"rmse": n["rmse"],
                        "torque_variation": _vals(n, "chattering_tv", what + " noisy")}
        deg[label] = {"rmse": [b / a for a, b in zip(_divisor(c, "rmse", what), n["rmse"])],
                      "torque_variation": [b / a for a, b in zip(
                          _divisor(c, "chattering_tv", what), n["chattering_tv"])]}
    ns = noisy["NSMCTC"]
    others = [lab for lab in noisy if lab != "NSMCTC"]
    tests = [all(max(ns[k]) <= min(noisy[o][k]) for o in others)
             for k in ("rmse", "torque_variation")]
    text = ("with encoder noise (paper scenario, joints 1, 2): " + "; ".join(
        f"{lab}: RMSE {fmt(noisy[lab]['rmse'], 3)} rad (x{fmt(d['rmse'], 3)} of its clean run), "
        f"torque variation {fmt(noisy[lab]['torque_variation'], 3)} N m/s "
        f"(x{fmt(d['torque_variation'], 3)})" for lab, d in deg.items()))
    return text, {"noisy": noisy, "degradation": deg}, _three(sum(tests), 2)


def _judge_no_model(ctx: Context, th: dict):
    nm = _m(ctx, U, "NSMCTC, no model")
    ns, ctc = _m(ctx, U, "NSMCTC"), _m(ctx, U, "CTC")
    tracked = nm["success"]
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
    stiff = tune.get("rmse_test_stiff")
    if any(v is None or None in v for v in (before, after, stiff)):
        return f"the tuning's runs failed: {tune.get('failures')}", {}, "undetermined"
    keep = 1.0 - th["margin"]
    first = all(a <= keep * b for a, b in zip(after, before))
    second = all(a <= keep * b for a, b in zip(after, stiff))
    landed = tune.get("tuned", {})
    where = "; ".join(f"{k} {fmt(landed[k])} (paper {fmt(list(PAPER_NUMBERS[k]))})"
                      for k in PAPER_NUMBERS if k in landed)
    text = (f"on {tune.get('scenario', '?')} from Fig. 6's start: held-out {tune.get('test')} "
            f"RMSE {fmt(before)} -> {fmt(after)} rad; an equally stiff untuned controller "
            f"(LM's gains, the network at zero) {fmt(stiff)} rad. LM lands at: {where or '-'}")
    return text, {}, "agrees" if first and second else ("partly" if first else "differs")


def _lm_control(after_key: tuple, before_key: tuple, stiff_key: tuple):
    """A control of the LM rule: held-out RMSEs of runs of the matrix."""
    def control(ctx: Context) -> Context:
        rm = {k: _m(ctx, *k[:1], k[2], k[1])["rmse"] for k in (after_key, before_key, stiff_key)}
        return _with(ctx, tune={"scenario": "control", "test": "poly",
                                "rmse_test_before": rm[before_key],
                                "rmse_test_after": rm[after_key],
                                "rmse_test_stiff": rm[stiff_key]})
    return control


def _period(ctx: Context) -> float:
    if ctx.period is not None:
        return ctx.period
    if "sample_time" not in ctx.cost:
        raise NoData("the cost measurement names no control period")
    return ctx.cost["sample_time"]


def _judge_cost_absolute(ctx: Context, th: dict):
    if not ctx.cost:
        return None
    c = ctx.cost["ns_per_step"]
    ts = _period(ctx)
    share = c["nsmctc"] * 1e-9 / ts
    return (f"NSMCTC's control step {c['nsmctc']:.0f} ns (compiled, this machine): "
            f"{100 * share:.2g} % of the {ts * 1e3:g} ms control period",
            {"share_period": share}, "agrees" if share <= th["share_period"] else "differs")


def _judge_cost_relative(ctx: Context, th: dict):
    if not ctx.cost:
        return None
    c = ctx.cost["ns_per_step"]
    ratio = c["nsmctc"] / max(c["ctc"], 1e-9)
    return (f"per control step, timed interleaved in one process: CTC {c['ctc']:.0f} ns, "
            f"SMC {c.get('smc', float('nan')):.0f} ns, NSMCTC {c['nsmctc']:.0f} ns: "
            f"{ratio:.1f}x CTC", {"ratio_ctc": ratio},
            "agrees" if ratio <= th["ratio_ctc"] else "differs")


def _cost_control(nsmctc: str, ctc: str = "ctc", period: float | None = None):
    def control(ctx: Context) -> Context:
        if not ctx.cost:
            raise NoData("no cost measured")
        c = ctx.cost["ns_per_step"]
        return _with(ctx, cost={**ctx.cost, "ns_per_step": {**c, "nsmctc": c[nsmctc],
                                                            "ctc": c[ctc]}},
                     period=period if period is not None else ctx.period)
    return control


ACCURATE = ("SMC (sin)", "CTC", "NSMCTC")


def _judge_accurate(ctx: Context, th: dict):
    worst = {lab: max(_m(ctx, P, lab)["rmse"]) for lab in ACCURATE}
    n_ok = sum(v <= th["rmse"] for v in worst.values())
    return ("worst-joint RMSE on the paper scenario: " + ", ".join(
        f"{lab} {fmt(v)}" for lab, v in worst.items()) + " rad", {"worst_rmse": worst}, (
        _three(n_ok, len(ACCURATE))))


def _judge_uub(ctx: Context, th: dict):
    r = _result(ctx, K(P, "NSMCTC" + IE))
    tail = np.max(np.abs(r.e[r.t >= r.t[-1] - th["tail"]]), axis=0)
    ok = bool(np.all(tail <= th["ball"] * INITIAL_ERROR))
    return (f"from {INITIAL_ERROR:g} rad under the disturbance (paper scenario): max |e| over "
            f"the last {th['tail']:g} s {fmt(tail.tolist())} rad (ball: "
            f"{th['ball'] * INITIAL_ERROR:g} rad); eq. (67)'s condition A_i >= |T_d,i| holds "
            f"with the paper's numbers (A = 12.5, 15 against 0.002, 0.2 N m)",
            {"tail_max_error": tail.tolist()}, "agrees" if ok else "differs")


def _judge_faster(ctx: Context, th: dict):
    ns, ctc = _m(ctx, U, "NSMCTC" + IE), _m(ctx, U, "CTC" + IE)
    rn, rc = _result(ctx, K(U, "NSMCTC" + IE)), _result(ctx, K(U, "CTC" + IE))

    def tail(r):
        return np.max(np.abs(r.e[r.t >= r.t[-1] - th["tail"]]), axis=0).tolist()

    inf = float("inf")
    cn = [inf if v is None else v for v in ns["convergence_time"]]
    cc = [inf if v is None else v for v in ctc["convergence_time"]]
    faster = all(a < inf and a <= b for a, b in zip(cn, cc))
    tn, tc = tail(rn), tail(rc)
    steadier = all(a <= b for a, b in zip(tn, tc))
    return (f"paper-uncertain from {INITIAL_ERROR:g} rad: time to stay within "
            f"{ns['band']:g} rad NSMCTC {fmt(ns['convergence_time'])} s, CTC "
            f"{fmt(ctc['convergence_time'])} s; max |e| over the last {th['tail']:g} s NSMCTC "
            f"{fmt(tn)}, CTC {fmt(tc)} rad", {}, _three(faster + steadier, 2))


def _judge_degraded(ctx: Context, th: dict):
    a, b = _m(ctx, P, "CTC"), _m(ctx, U, "CTC")
    ratio = [y / x for x, y in zip(_divisor(a, "rmse", "paper CTC"), b["rmse"])]
    v = "agrees" if max(ratio) >= th["factor"] else ("partly" if max(ratio) > 1.0
                                                      else "differs")
    return (f"CTC RMSE {fmt(a['rmse'])} rad (paper) -> {fmt(b['rmse'])} rad (paper-uncertain): "
            f"x{fmt(ratio, 3)}", {"ratio": ratio}, v)


def _decades(s: np.ndarray, t: np.ndarray, levels) -> list:
    s0 = abs(s[0])
    out = []
    for lv in levels:
        below = np.nonzero(np.abs(s) <= lv * s0)[0]
        out.append(float(t[below[0]]) if below.size else None)
    return out


def _judge_reaching(ctx: Context, th: dict):
    r = _result(ctx, K(P, "SMC (sin)" + IE))
    s = _surface(r)
    lv = (1e-1, 1e-2, 1e-3)
    ok, parts = [], []
    for j in range(s.shape[1]):
        t1, t2, t3 = _decades(s[:, j], r.t, lv)
        fast = None not in (t1, t2, t3) and (t3 - t2) <= th["ratio"] * (t2 - t1)
        ok.append(fast)
        parts.append(f"joint {j + 1}: |s| at 10, 1, 0.1 % of |s(0)| at {fmt([t1, t2, t3])} s")
    return ("SMC (sin) from an initial error (paper scenario): " + "; ".join(parts)
            + " (an exponential approach spends as long on each decade; a finite-time one "
              "less and less)", {}, "agrees" if all(ok) else "differs")


def _judge_rate(ctx: Context, th: dict):
    return ("the paper never defines a convergence rate in per cent (its 'convergence rate' "
            "elsewhere is a time in seconds): nothing to measure", {}, "undetermined")


@dataclass(frozen=True)
class Claim:
    key: str
    claim: str
    figure: str
    paper: str
    rule: Rule
    judge: Callable


CONV_TOL = {"tol": 0.01}


def _conv_rule(text: str, trajectories: tuple[str, ...]) -> Rule:
    return Rule("convergence-search", text, CONV_TOL,
                positive=_search_control(CONVERGING, trajectories),
                negative=_search_control(STIFF, trajectories),
                rejects=("differs", "undetermined"))


_IN_BAND = "|e| within the scenario band by the end of the run, both joints, from an " \
           "initial error"
CLAIMS: tuple[Claim, ...] = (
    Claim("convergence_position", "Position converges at 4.999 s", "Fig. 8", "4.999 s",
          _conv_rule("a natural initial state with a band definition gives the paper's time "
                     "within {tol} s: agrees; only a time read off the figures (which the "
                     "reference's own shape produces) matches: undetermined; none: differs",
                     ("sine",)),
          _judge_convergence("position", ("sine",))),
    Claim("convergence_error_sine", "Error converges at 4.994 s (sinusoid)", "Fig. 10",
          "4.994 s", _conv_rule("as above, within {tol} s", ("sine",)),
          _judge_convergence("error_sine", ("sine",))),
    Claim("convergence_error_poly", "Error converges at 5.002 s (polynomial)", "Fig. 12",
          "5.002 s", _conv_rule("as above, within {tol} s", ("poly",)),
          _judge_convergence("error_poly", ("poly",))),
    Claim("poly_error_larger", "Tracking error slightly larger on the polynomial than on "
          "the sinusoid", "Figs. 10, 12", "qualitative",
          Rule("poly-vs-sine", "NSMCTC RMSE polynomial >= sinusoid on both joints, on both "
               "plants: agrees; on one plant: partly; none: differs",
               positive=relabel((K(P, "NSMCTC", "poly"), K(P, "CTC", "poly")),
                                (K(U, "NSMCTC", "poly"), K(U, "CTC", "poly"))),
               negative=relabel((K(P, "NSMCTC"), K(P, "CTC")), (K(U, "NSMCTC"), K(U, "CTC")))),
          _judge_poly_larger),
    Claim("accurate", "The controllers accurately track (SMC, CTC, NSMCTC)", "Figs. 4-6",
          "qualitative",
          Rule("accurate-tracking", "worst-joint RMSE <= {rmse} rad (1 % of the 85 deg swing) "
               "on the paper scenario: all three: agrees; some: partly; none: differs",
               {"rmse": 0.0148},
               positive=relabel(*[(K(P, lab), K(P, STIFF)) for lab in ACCURATE]),
               negative=relabel(*[(K(P, lab), K(P, DETUNED)) for lab in ACCURATE])),
          _judge_accurate),
    Claim("ctc_converges", "CTC achieves convergence (reading: plain CTC)", "Fig. 5",
          "qualitative", Rule("stays-in-band", _IN_BAND,
                              positive=relabel((K(P, "CTC" + IE), K(P, STIFF + IE))),
                              negative=relabel((K(P, "CTC" + IE), K(P, DETUNED + IE)))),
          _judge_converges("CTC")),
    Claim("ctc_converges_nsmctc", "\"The proposed CTC\" achieves convergence (reading: "
          "NSMCTC, sec. 4.1)", "Fig. 5", "qualitative",
          Rule("stays-in-band", _IN_BAND,
               positive=relabel((K(P, "NSMCTC" + IE), K(P, STIFF + IE))),
               negative=relabel((K(P, "NSMCTC" + IE), K(P, DETUNED + IE)))),
          _judge_converges("NSMCTC")),
    Claim("asymptotic", "The error converges to zero: global asymptotic stability",
          "Fig. 16, sec. 5", "qualitative",
          Rule("gas-sweep", "no disturbance, exact model: NSMCTC's max |e| over the end of "
               "the run <= {decay} x the initial error, from every initial error of the sweep: "
               "agrees; from some: partly; none: differs", {"decay": 1e-2},
               positive=lambda ctx: _with(ctx, gas={**(ctx.gas or {}),
                                                    "NSMCTC": (ctx.gas or {})["CTC"]}),
               negative=lambda ctx: _with(ctx, gas={**(ctx.gas or {}),
                                                    "NSMCTC": (ctx.gas or {})[DETUNED]})),
          _judge_gas),
    Claim("uub", "Uniform ultimate boundedness (eq. 67's condition)", "sec. 5", "qualitative",
          Rule("ultimate-ball", "from an initial error, under the disturbance: max |e| over "
               "the last {tail} s <= {ball} x the initial error, both joints",
               {"tail": 5.0, "ball": 0.1},
               positive=relabel((K(P, "NSMCTC" + IE), K(P, STIFF + IE))),
               negative=relabel((K(P, "NSMCTC" + IE), K(P, DETUNED + IE)))),
          _judge_uub),
    Claim("lyapunov", "V' = -7.957e-6 <= 0: stability", "sec. 3.6, 4", "-7.957e-6",
          Rule("vdot-reaching", "V from the unsaturated s of eq. (62); from an initial error, "
               "V' <= 0 (eq. 67) on at least {share} of the samples while V > {fraction} V0; "
               "V' at the end compared with the paper's in order of magnitude (within "
               "{decades} decade; stated, not judged)",
               {"share": 0.99, "fraction": 0.01, "decades": 1.0},
               positive=relabel((K(P, "NSMCTC" + IE), K(P, "SMC (sin)" + IE))),
               negative=relabel((K(P, "NSMCTC" + IE), K(P, DETUNED + IE)))),
          _judge_lyapunov),
    Claim("chattering", "The LM fine tuning removes NSMCTC's chattering", "Figs. 6-7",
          "qualitative",
          Rule("residual-hf", "both with sensor noise: Fig. 6 (untuned start) chatters: RMS of "
               "the torque residual (torque minus the model torque of the reference) above the "
               "cut-off > {floor} N m on a joint; removed: Fig. 7's (the paper's numbers) <= "
               "{ratio} x Fig. 6's on each such joint", {"floor": 0.01, "ratio": 0.5},
               positive=relabel((K(U, UNTUNED_LABEL + NZ), K(P, "SMC (sign)")),
                                (K(U, "NSMCTC" + NZ), K(P, "SMC (sin)"))),
               negative=relabel((K(U, UNTUNED_LABEL + NZ), K(P, "SMC (sign)")),
                                (K(U, "NSMCTC" + NZ), K(P, "SMC (sign)")))),
          _judge_chattering),
    Claim("beats_ctc", "The proposed controller beats traditional CTC under uncertainty",
          "Figs. 13-16", "qualitative",
          Rule("rmse-ratio", "NSMCTC / CTC RMSE <= {ratio} on both joints (paper-uncertain), "
               "and NSMCTC / the matched-bandwidth CTC's <= {matched}: both: agrees; the first: "
               "partly; else differs", {"ratio": 0.2, "matched": 1.0},
               positive=relabel((K(U, "NSMCTC"), K(U, STIFF)),
                                (K(U, "CTC, matched bandwidth"), K(U, "CTC"))),
               negative=relabel((K(U, "NSMCTC"), K(U, "CTC")))),
          _judge_beats_ctc),
    Claim("faster_than_ctc", "Faster convergence, and a smaller steady-state error after "
          "it, than CTC", "Figs. 14-15", "qualitative",
          Rule("convergence-vs-ctc", "paper-uncertain from an initial error: NSMCTC stays "
               "within the band no later than CTC; its max |e| over the last {tail} s <= "
               "CTC's: both: agrees; one: partly; none: differs", {"tail": 2.0},
               positive=relabel((K(U, "NSMCTC" + IE), K(P, CONVERGING))),
               negative=relabel((K(U, "NSMCTC" + IE), K(U, DETUNED + IE)))),
          _judge_faster),
    Claim("ctc_degraded", "Traditional CTC is notably degraded under uncertainty",
          "sec. 4.1", "qualitative",
          Rule("degradation", "CTC's RMSE paper-uncertain / paper >= {factor} on a joint: "
               "agrees; > 1: partly; else differs", {"factor": 2.0},
               positive=relabel((K(P, "CTC"), K(P, STIFF)), (K(U, "CTC"), K(U, STIFF))),
               negative=relabel((K(P, "CTC"), K(U, "CTC")))),
          _judge_degraded),
    Claim("overshoot", "Slight overshoot in e' from the large learning rate", "Fig. 17",
          "qualitative",
          Rule("learning-overshoot", "max |e'| in the first {window} s > {factor} x the same "
               "controller with nothing adapted, both joints", {"window": 1.0, "factor": 1.1},
               positive=relabel((K(U, "NSMCTC"), K(U, "CTC")),
                                (K(U, "NSMCTC, nothing adapted"), K(U, STIFF))),
               negative=relabel((K(U, "NSMCTC"), K(U, "NSMCTC, nothing adapted")))),
          _judge_overshoot),
    Claim("noise", "NSMCTC reduces the impact of noise", "Fig. 7", "qualitative",
          Rule("noisy-absolute", "with sensor noise, NSMCTC's RMSE and its torque variation "
               "each <= every other controller's (absolute; the ratios to the clean runs "
               "beside): both: agrees; one: partly; none: differs",
               positive=relabel((K(P, "NSMCTC" + NZ), K(P, "SMC, slope 2000/s"))),
               negative=relabel((K(P, "NSMCTC" + NZ), K(P, "CTC" + NZ)),
                                (K(P, "CTC" + NZ), K(P, STIFF)),
                                (K(P, "SMC (sin)" + NZ), K(P, STIFF)))),
          _judge_noise),
    Claim("no_model", "Adapts to the dynamic model without prior knowledge", "sec. 5",
          "qualitative", Rule("massless-model", "with a 1 g model NSMCTC completes and its "
                              "worst RMSE is below CTC's best (with the true-ish model): "
                              "partly (it still uses a model); else differs",
                              positive=relabel((K(U, "NSMCTC, no model"), K(U, STIFF))),
                              negative=relabel((K(U, "NSMCTC, no model"), K(U, DETUNED))),
                              holds=("partly",)),
          _judge_no_model),
    Claim("smc_reaching", "SMC reaches the sliding surface in finite time", "eq. (15)",
          "qualitative",
          Rule("finite-time-reaching", "from an initial error, |s| falls to 0.1 % of |s(0)| "
               "and its last decade takes <= {ratio} x the time of the decade before (an "
               "exponential approach takes as long), both joints", {"ratio": 0.5},
               positive=relabel((K(P, "SMC (sin)" + IE), K(P, SIGN_FAST + IE))),
               negative=relabel((K(P, "SMC (sin)" + IE), K(P, DETUNED + IE)))),
          _judge_reaching),
    Claim("rate_100", "A 100 % convergence rate", "sec. 3", "100 %",
          Rule("untestable", "not testable: the paper never defines a convergence rate in "
               "per cent"), _judge_rate),
    Claim("lm", "Levenberg-Marquardt training reduces the error", "sec. 4", "qualitative",
          Rule("held-out", "from Fig. 6's start: held-out RMSE after <= (1 - {margin}) x "
               "before, and <= (1 - {margin}) x an equally stiff untuned controller's, both "
               "joints: both: agrees; the first: partly; else differs", {"margin": 0.5},
               positive=_lm_control(K(U, "NSMCTC", "poly"), K(U, "CTC", "poly"),
                                    K(U, "CTC", "poly")),
               negative=_lm_control(K(U, "CTC", "poly"), K(U, "CTC", "poly"),
                                    K(U, "CTC", "poly"))),
          _judge_lm),
    Claim("cost_absolute", "Low computational cost: fits a real control period", "sec. 4.1, 5",
          "qualitative",
          Rule("cost-period", "NSMCTC's step <= {share_period:.0%} of the control period",
               {"share_period": 0.1}, positive=_cost_control("pd"),
               negative=_cost_control("nsmctc", period=1e-7)),
          _judge_cost_absolute),
    Claim("cost_relative", "Low computational cost: against CTC", "sec. 4.1, 5", "qualitative",
          Rule("cost-ctc", "NSMCTC's step <= {ratio_ctc} x CTC's, timed interleaved in one "
               "process", {"ratio_ctc": 5.0}, positive=_cost_control("smc"),
               # the negative control: NSMCTC against PD (a step that evaluates no
               # model); CTC against PD was ~6x until the closed form's sin and cos
               # left libm (issue 22: CTC ~18 ns, PD ~4.5 ns), too close to the threshold
               negative=_cost_control("nsmctc", ctc="pd")),
          _judge_cost_relative),
)


def _judge(c: Claim, ctx: Context):
    try:
        return c.judge(ctx, c.rule.threshold)
    except NoData as exc:
        return f"not evaluated: {exc}", {}, "undetermined"
    except (TypeError, KeyError) as exc:   # a number a failed run does not have
        return f"not evaluated: a number is missing ({exc!r})", {}, "undetermined"


def controls(c: Claim, ctx: Context) -> dict:
    """{"positive": bool, "negative": bool} of the claim's rule on the runs of
    ``ctx`` (None: the rule has no control, the claim being untestable)."""
    out = {}
    for which, fn, want in (("positive", c.rule.positive, c.rule.holds),
                            ("negative", c.rule.negative, c.rule.rejects)):
        if fn is None:
            out[which] = None
            continue
        try:
            got = c.judge(fn(ctx), c.rule.threshold)
        except (NoData, KeyError, TypeError) as exc:  # a control run missing: not proven
            got = (str(exc), {}, "undetermined")
        out[which] = got is not None and got[2] in want
    return out


def judge_all(ctx: Context, claims=CLAIMS, with_controls: bool = True) -> list[dict]:
    """One row per claim: key, claim, figure, paper, rule, ours, numbers,
    verdict, and (``with_controls``) the controls; a rule whose controls do
    not come out right gives ``rule not valid``."""
    rows = []
    for c in claims:
        got = _judge(c, ctx)
        if got is None:  # not measured (--no-cost)
            continue
        ours, numbers, verdict = got
        row = {"key": c.key, "claim": c.claim, "paper_figure": c.figure,
               "paper": c.paper, "rule": c.rule.describe(), "ours": ours,
               "numbers": numbers, "verdict": verdict}
        if with_controls:
            ctl = controls(c, ctx)
            row["controls"] = ctl
            if False in ctl.values():
                row["measured_verdict"] = verdict
                row["verdict"] = "rule not valid"
        rows.append(row)
    return rows


def judge_readings(contexts: dict[str, Context], base: str = BASE_READING,
                   claims=CLAIMS) -> list[dict]:
    """:func:`judge_all` under the base reading, each row gaining
    ``readings``: reading -> verdict under it (``rule not valid`` under every
    reading where the controls failed)."""
    rows = judge_all(contexts[base], claims)
    by_key = {r["key"]: r for r in rows}
    for r in rows:
        r["readings"] = {base: r["verdict"]}
    for reading, ctx in contexts.items():
        if reading == base:
            continue
        for other in judge_all(ctx, claims, with_controls=False):
            row = by_key.get(other["key"])
            if row is None:
                continue
            row["readings"][reading] = ("rule not valid" if row["verdict"] == "rule not valid"
                                        else other["verdict"])
            row.setdefault("ours_by_reading", {})[reading] = other["ours"]
    return rows
