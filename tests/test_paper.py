"""``spacearm reproduce``: every figure and table, verdicts computed by rules, and
the physics of the sample-time sweep."""

from __future__ import annotations

import json

import numpy as np
import pytest

from spacearm.cli import main
from spacearm.controllers.nsmctc import STATE
from spacearm.experiments import claims as cl
from spacearm.experiments.measures import chattering_residual, highpass_rms, reference_torque
from spacearm.experiments.runs import SWEEP_RUNS, SWEEP_TS, Experiment, Spec, at_sample_time
from spacearm.metrics import evaluate
from spacearm.scenarios import load_scenario, run

FIGURES = ["fig04_smc_torque.png", "fig05_ctc_error.png", "fig06_nsmctc_untuned.png",
           "fig07_nsmctc_paper_numbers.png", "lm_tuned.png", "fig08_position.png",
           "fig09_velocity.png",
           "fig10_error.png", "fig11_poly_tracking.png", "fig12_poly_error.png",
           "fig13_cmp_torque.png", "fig14_cmp_position.png", "fig15_cmp_velocity.png",
           "fig16_cmp_error.png", "fig17_cmp_error_rate.png", "adapted_gains.png",
           "lyapunov_paper.png", "lyapunov_uncertain.png", "ts_sweep.png"]


@pytest.fixture(scope="module")
def reproduced(tmp_path_factory):
    out = tmp_path_factory.mktemp("results")
    assert main(["reproduce", "--out", str(out)]) == 0
    return out, json.loads((out / "metrics.json").read_text())


def _run(doc, scenario, controller, trajectory="sine"):
    for r in doc["runs"]:
        if (r["scenario"], r["controller"], r["trajectory"]) == (scenario, controller, trajectory):
            return r
    raise KeyError((scenario, controller, trajectory))


def test_every_figure_and_the_report(reproduced):
    out, doc = reproduced
    for name in FIGURES:
        assert (out / name).stat().st_size > 5000, name
    html = (out / "report.html").read_text()
    assert html.count("data:image/png;base64,") >= len(FIGURES)
    for section in ("Claims of sections 4 and 5", "Sample-time sweep",
                    "Convergence-time search", "Metrics per controller"):
        assert section in html, section
    for claim in ("chattering", "under uncertainty", "computational cost"):
        assert claim in html, claim
    # the computed values, not the paper's constants (which the report holds whatever
    # is computed): every claim's own reading is in the table, and the numbers behind
    # the convergence and Lyapunov claims are those of the runs
    from spacearm.report import esc

    claims = {c["key"]: c for c in doc["claims"]}
    for c in doc["claims"]:
        assert esc(c["ours"]) in html, c["key"]
    for key in ("convergence_position", "convergence_error_sine", "convergence_error_poly"):
        for m in claims[key]["numbers"]["matches"]:
            assert all(0.0 <= t <= 10.0 for t in m["times"]), (key, m)
            run = _run(doc, m["scenario"], "NSMCTC", m["trajectory"])
            assert run["success"]
    lyap = claims["lyapunov"]["numbers"]
    assert 0.0 <= lyap["share_reaching"] <= 1.0 and np.isfinite(lyap["Vdot_end"])
    assert not doc["failures"]["runs"], doc["failures"]   # every run of the paper completes
    assert "Not everything could be judged" not in html
    assert "sensitivity" not in doc  # only with --sensitivity
    assert not list(out.glob(".spacearm-*")), "staging folder left behind"


def test_the_paper_scenarios_run_near_continuously_with_the_papers_numbers():
    for name in ("paper", "paper-uncertain"):
        sc = load_scenario(name)
        assert sc.sample_time <= 1e-4
        c = sc.controller("nsmctc")
        assert c.lam1 == (100.0, 100.0) and c.lam2 == (0.05, 0.05) and c.slope_max is None
        assert c.eta_w == 0.05 and c.k1 == (100.0, 100.0) and c.kp == (12.5, 12.5)
    assert load_scenario("paper-1khz").sample_time == 1e-3


def test_every_claim_has_a_rule_and_a_computed_verdict(reproduced):
    _, doc = reproduced
    claims = {c["key"]: c for c in doc["claims"]}
    assert set(claims) >= {"convergence_position", "convergence_error_sine",
                           "convergence_error_poly", "lyapunov", "chattering", "beats_ctc",
                           "overshoot", "cost_absolute", "cost_relative", "lm", "noise",
                           "asymptotic", "ctc_converges", "ctc_converges_nsmctc",
                           "poly_error_larger"}
    for c in claims.values():
        assert c["verdict"] in cl.VERDICTS
        assert c["rule"] and ":" in c["rule"], c["key"]
    # verdicts that follow from the numbers asserted elsewhere in this file: NSMCTC
    # beats the paper's CTC (<= 0.2), not the CTC of its own linear gains
    assert claims["beats_ctc"]["verdict"] in ("agrees", "partly")
    assert max(claims["beats_ctc"]["numbers"]["ratio"]) <= 0.2
    assert claims["lm"]["verdict"] in ("agrees", "partly")
    # plain CTC with Kp = Kd = 12.5 keeps a 0.05 rad error under the 0.2 N m disturbance
    assert claims["ctc_converges"]["verdict"] == "differs"


def test_the_sweep_shows_where_each_law_breaks_and_converges(reproduced):
    _, doc = reproduced
    rows = doc["sample_time_sweep"]
    assert len(rows) == 2 * len(SWEEP_RUNS) * len(SWEEP_TS)
    by = {(r["scenario"], r["controller"], r["sample_time"]): r for r in rows}
    # 2000 1/s: Lambda Ts = 2 at 1 ms is beyond the sampled loop's stability limit
    assert not by[("paper", "SMC, slope 2000/s", 1e-3)]["success"]
    ok = by[("paper", "SMC, slope 2000/s", 1e-4)]
    assert ok["success"] and max(ok["rmse"]) < 1e-5
    # the paper's NSMCTC (Lambda1/Lambda2 = 2000 1/s) breaks at 1 ms and not below
    assert not by[("paper", "NSMCTC", 1e-3)]["success"]
    for role in ("paper", "paper-uncertain"):
        for label in SWEEP_RUNS:
            a, b = by[(role, label, 1e-4)], by[(role, label, 5e-5)]
            assert a["success"] and b["success"], (role, label)
            for j in range(2):  # converged: halving Ts changes the RMSE by < 2 %
                assert abs(a["rmse"][j] - b["rmse"][j]) <= 0.02 * b["rmse"][j], (role, label)


def test_nsmctc_beats_ctc_under_uncertainty(reproduced):
    _, doc = reproduced
    ctc = _run(doc, "paper-uncertain", "CTC")
    ns = _run(doc, "paper-uncertain", "NSMCTC")
    assert ctc["success"] and ns["success"]
    for j in range(2):
        assert ns["rmse"][j] <= 0.2 * ctc["rmse"][j]


def test_the_chattering_measure_separates_switching_from_the_model_torque(reproduced):
    _, doc = reproduced
    sign = _run(doc, "paper", "SMC (sign)")
    sin_ = _run(doc, "paper", "SMC (sin)")
    ctc = _run(doc, "paper", "CTC")
    # total variation sits at the floor of the torque the arm needs anyway ...
    assert min(ctc["chattering_tv"]) > 3.0
    # ... the residual above the cut-off does not: smooth laws share a floor far below
    for j in range(2):
        assert sin_["chattering_rms"][j] < 1e-3 and ctc["chattering_rms"][j] < 1e-3
        assert sign["chattering_rms"][j] > 50 * sin_["chattering_rms"][j]


def test_highpass_measure_on_known_signals():
    t = np.arange(0.0, 4.0, 1e-4)
    smooth = np.column_stack([5 * np.sin(2 * np.pi * 0.1 * t), 3 * np.cos(2 * np.pi * t)])
    # a moving average leaks (pi f / fc)^2 / 6 of a slow signal: 2e-4 of it at 1 Hz
    assert max(highpass_rms(t, smooth, 50.0)) < 1e-3 * 3
    square = 0.01 * np.sign(np.sin(2 * np.pi * 500 * t))
    got = highpass_rms(t, np.column_stack([smooth[:, 0] + square, square]), 50.0)
    np.testing.assert_allclose(got, [0.01, 0.01], rtol=0.05)


def test_residual_of_a_perfect_feed_forward_is_zero():
    sc = load_scenario("paper")
    ref = sc.reference("sine")
    r = run(sc, "ctc", t_final=2.0, disturbance=sc.disturbance.none())
    tr, taur = reference_torque(sc.model, ref, 2.0)
    # with no disturbance and an exact model, CTC's torque is the model torque
    got = chattering_residual(r, (tr, taur), 50.0)
    assert max(got["chattering_rms"]) < 1e-4 and max(got["residual_tv"]) < 0.05


# --- the physics of the sample time --------------------------------------------------

def test_smc_at_2000_per_second_diverges_at_1ms_and_converges_at_01ms():
    sc = load_scenario("paper")
    c = dict(lam=(2000.0, 2000.0))
    slow = run(at_sample_time(sc, 1e-3), at_sample_time(sc, 1e-3).controller("smc", **c),
               t_final=2.0)
    fast = run(sc, sc.controller("smc", **c), t_final=2.0)
    assert not slow.success and "diverged" in slow.message
    assert fast.success and max(evaluate(fast)["rmse"]) < 1e-5


def test_adaptation_integrates_in_time():
    """Rates per second: halving Ts leaves the adapted gains where they were (without
    the Ts factor they would move twice as far)."""
    sc = load_scenario("paper-uncertain")
    moved = {}
    for ts in (2e-4, 1e-4, 5e-5):
        s = at_sample_time(sc, ts)
        c = s.controller("nsmctc", eta_kp=1e4, eta_kd=1e4, eta_lam1=1e4, eta_lam2=1e4,
                         eta_w=5.0)
        r = run(s, c, t_final=1.0)
        assert r.success
        cs = r.controller_state
        moved[ts] = np.concatenate([cs[0:8] - c.initial_state()[0:8], cs[8:28]])
    d1 = np.abs(moved[2e-4] - moved[1e-4]).max()
    d2 = np.abs(moved[1e-4] - moved[5e-5]).max()
    scale = np.abs(moved[5e-5]).max()
    assert scale > 1e-3
    assert d2 < 0.05 * scale and d2 < d1  # converges as Ts falls


def test_papers_slope_needs_a_bound_at_1khz():
    sc = load_scenario("paper-1khz")
    assert run(sc, "nsmctc", t_final=3.0).success  # slope_max = 200 1/s
    assert not run(sc, sc.controller("nsmctc", slope_max=None), t_final=3.0).success


# --- rules: verdicts follow the numbers and the thresholds -----------------------------

def _fake(role, label, **metrics):
    spec = Spec(role, "sine", label, "nsmctc")
    return (role, "sine", label), Experiment(spec, None, {"rmse": [1.0, 1.0], "message": "",
                                                          **metrics})


def test_a_verdict_follows_its_threshold():
    runs = dict([_fake("paper-uncertain", "CTC", rmse=[0.1, 0.2]),
                 _fake("paper-uncertain", "NSMCTC", rmse=[0.01, 0.01]),
                 _fake("paper-uncertain", "CTC, stiff gains"),
                 _fake("paper-uncertain", "NSMCTC, nothing adapted"),
                 _fake("paper-uncertain", "NSMCTC, eta_w = 5 (ours)")])
    runs.update(dict([_fake("paper-uncertain", "CTC, matched bandwidth", rmse=[0.02, 0.02]),
                      _fake("paper-uncertain", "NSMCTC, no network")]))
    claim = next(c for c in cl.CLAIMS if c.key == "beats_ctc")
    ctx = cl.Context(runs)
    assert claim.judge(ctx, {"ratio": 0.2, "matched": 1.0})[2] == "agrees"
    assert claim.judge(ctx, {"ratio": 0.2, "matched": 0.1})[2] == "partly"
    assert claim.judge(ctx, {"ratio": 0.05, "matched": 1.0})[2] == "differs"
    row = next(r for r in cl.judge_all(ctx, (claim,), with_controls=False))
    assert "0.2" in row["rule"] and row["verdict"] == "agrees"
    # without its control runs the rule is not proven: no verdict
    assert cl.judge_all(ctx, (claim,))[0]["verdict"] == "rule not valid"


def test_a_ctc_run_with_zero_error_is_undetermined_not_a_division_by_zero():
    """A run stopped at its first sample has a zero RMSE (and torque variation):
    the claims that divide by it say so instead of raising."""
    from types import SimpleNamespace

    from spacearm.experiments.runs import NOISE_RUNS

    def ex(rmse):
        return SimpleNamespace(metrics={"rmse": [rmse, rmse], "chattering_tv": [rmse, rmse],
                                        "success": rmse > 0, "message": "diverged at 0 s"})

    runs = {("paper-uncertain", "sine", label): ex(0.0 if label == "CTC" else 0.1)
            for label in ("CTC", "NSMCTC", "CTC, stiff gains", "NSMCTC, nothing adapted",
                          "NSMCTC, eta_w = 5 (ours)", "CTC, matched bandwidth",
                          "NSMCTC, no network")}
    for label in NOISE_RUNS:
        runs[("paper", "sine", label)] = ex(0.0 if label == "CTC" else 0.1)
        runs[("paper", "sine", label + ", sensor noise")] = ex(0.1)
    claims = tuple(c for c in cl.CLAIMS if c.key in ("beats_ctc", "noise"))
    rows = cl.judge_all(cl.Context(runs), claims, with_controls=False)
    assert [r["key"] for r in rows] == ["beats_ctc", "noise"]
    for r in rows:
        assert r["verdict"] == "undetermined" and "zero" in r["ours"], r


def test_gas_rule_reads_the_exact_model_table():
    claim = next(c for c in cl.CLAIMS if c.key == "asymptotic")
    # relative decay: the tail over the initial error (0.01 ... 0.3 rad) <= 1e-2
    good = cl.Context({}, gas={"NSMCTC": [1e-8] * 5, "CTC": [1e-8] * 5})
    some = cl.Context({}, gas={"NSMCTC": [1e-8, 1e-8, 1e-3, None, 1e-2]})
    assert claim.judge(good, claim.rule.threshold)[2] == "agrees"
    assert claim.judge(some, claim.rule.threshold)[2] == "partly"
    # textbook CTC's own 0.1 ms floor (2.5e-5 rad from 0.01 rad) passes the relative rule
    ctc = cl.Context({}, gas={"NSMCTC": [2.5e-5] * 5})
    assert claim.judge(ctc, claim.rule.threshold)[2] == "agrees"
    assert cl.judge_all(cl.Context({}), (claim,), with_controls=False)[0]["verdict"] == (
        "undetermined")


def test_convergence_search_finds_a_planted_match():
    sc = load_scenario("paper")
    r = run(sc, "nsmctc", t_final=6.0)
    ex = Experiment(Spec("paper", "sine", "NSMCTC", "nsmctc"), r, {})
    search = cl.convergence_search({("paper", "sine", "NSMCTC"): ex})
    # the reference peaks at 5 s (half its period): read off Fig. 8 it gives ~5.0 s
    peak = next(c for c in search if c["definition"].startswith("peak of q"))
    assert all(abs(t - 5.0) < 0.01 for t in peak["times"])
    claim = next(c for c in cl.CLAIMS if c.key == "convergence_position")
    ours, _, verdict = claim.judge(cl.Context({}, search=search), claim.rule.threshold)
    # NSMCTC starts on the reference: only the reference's own peak matches
    assert verdict == "undetermined" and "own shape" in ours
    bands = [c for c in search if c["kind"] == "band"]
    none = claim.judge(cl.Context({}, search=bands), claim.rule.threshold)
    assert none[2] == "differs" and "none matches" in none[0]
    with pytest.raises(cl.NoData):
        claim.judge(cl.Context({}, search=[]), claim.rule.threshold)


def test_each_adaptive_part_is_switchable():
    sc = load_scenario("paper-uncertain")
    full = evaluate(run(sc, sc.controller("nsmctc", eta_w=5.0), t_final=3.0))
    no_net = evaluate(run(sc, sc.controller("nsmctc", network=False), t_final=3.0))
    frozen = run(sc, sc.controller("nsmctc", adapt_gains=False, adapt_slope=False),
                 t_final=3.0)
    assert np.all(np.array(full["rmse"]) < np.array(no_net["rmse"]))
    assert np.ptp(frozen.internals["kp1"]) == 0 and np.ptp(frozen.internals["lam1_1"]) == 0
    adapted = run(sc, "nsmctc", t_final=3.0)
    assert np.ptp(adapted.internals["kp1"]) > 0 and np.ptp(adapted.internals["lam2_1"]) > 0


def test_adapted_quantities_stay_in_their_boxes():
    sc = at_sample_time(load_scenario("paper-uncertain"), 1e-3)
    c = sc.controller("nsmctc", eta_kp=1e9, eta_kd=1e9, eta_lam1=1e9, eta_lam2=1e9,
                      eta_w=1e4, slope_max=200.0)
    r = run(sc, c, t_final=3.0)
    for name, box in (("kp", c.kp_box), ("kd", c.kd_box), ("lam1_", c.lam1_box),
                      ("lam2_", c.lam2_box)):
        for j in (1, 2):
            v = r.internals[f"{name}{j}"][1:]
            assert v.min() >= box[0] - 1e-12 and v.max() <= box[1] + 1e-12
    w = STATE.get(r.controller_state, "w", 2)
    assert np.all(np.abs(w) <= c.w_max + 1e-12)


def test_at_sample_time_keeps_everything_else():
    sc = load_scenario("paper")
    s2 = at_sample_time(sc, 5e-4)
    assert s2.sample_time == s2.dt == 5e-4 and s2.controller("ctc").sample_time == 5e-4
    assert s2.plant is sc.plant and s2.doc is sc.doc and sc.sample_time == 1e-4


# --- the sensitivity study ---------------------------------------------------------------

def test_sensitivity_covers_every_value_the_paper_leaves_open_and_each_edit_builds():
    import copy

    from spacearm.experiments.sensitivity import VALUES
    from spacearm.scenarios import build_scenario, load_document

    assert {v for v, _ in VALUES} == {"arm parameters", "sample time", "disturbance frequency",
                                      "polynomial waypoints", "eta_w", "projection boxes",
                                      "hidden layer", "initial state", "reading", "Lambda",
                                      "eta unit", "noise level", "uncertainty level",
                                      "convergence band"}
    path, raw = load_document("paper-uncertain")
    base = build_scenario(copy.deepcopy(raw), str(path))
    for value, alts in VALUES:
        assert [a for a, _, _ in alts] in (["low", "high"], ["literal", "additive"],
                                           ["per joint"], ["per sample"])
        for _, setting, edit in alts:
            doc = copy.deepcopy(raw)
            edit(doc)
            sc = build_scenario(doc, f"{path} [{setting}]")
            changed = (sc.sample_time != base.sample_time or sc.initial_q != base.initial_q
                       or sc.doc != base.doc
                       or sc.controller("nsmctc").params_vector().tolist()
                       != base.controller("nsmctc").params_vector().tolist())
            assert changed, (value, setting)


# --- issue 21: readings, controls, Figs. 6-7 ----------------------------------------------

def test_every_rule_passes_its_controls_under_every_reading(reproduced):
    """Each rule's positive control (a run with the property) passes and its
    negative control (a run without it) fails, on the reproduction's own runs;
    every claim has a verdict under every reading."""
    from spacearm.experiments.runs import READINGS

    out, doc = reproduced
    for c in doc["claims"]:
        if c["rule"].startswith("untestable"):
            assert c["controls"] == {"positive": None, "negative": None}
            assert c["verdict"] == "undetermined"
            continue
        assert c["controls"] == {"positive": True, "negative": True}, c["key"]
        assert c["verdict"] != "rule not valid"
        assert set(c["readings"]) == set(READINGS), c["key"]
        assert all(v in cl.VERDICTS for v in c["readings"].values())
    assert {"accurate", "uub", "faster_than_ctc", "ctc_degraded", "smc_reaching", "rate_100",
            "cost_absolute", "cost_relative"} <= {c["key"] for c in doc["claims"]}
    html = (out / "report.html").read_text()
    first = html[html.index("<h1>"):html.index("<h2>")]
    assert "hold under the additive reading" in first and "control" in first


def test_a_rule_whose_controls_fail_gives_no_verdict():
    runs = dict([_fake("paper-uncertain", lab) for lab in (
        "CTC", "NSMCTC", "CTC, stiff gains", "NSMCTC, nothing adapted",
        "CTC, matched bandwidth", "NSMCTC, no network")])
    claim = next(c for c in cl.CLAIMS if c.key == "beats_ctc")
    # a positive control that lacks the property: the rule cannot tell, no verdict
    bad = cl.Claim(claim.key, claim.claim, claim.figure, claim.paper,
                   cl.Rule("rmse-ratio", "x", claim.rule.threshold, positive=lambda ctx: ctx,
                           negative=lambda ctx: ctx), claim.judge)
    row = cl.judge_all(cl.Context(runs), (bad,))[0]
    assert row["controls"] == {"positive": False, "negative": True}
    assert row["verdict"] == "rule not valid" and row["measured_verdict"] == "differs"


def test_figs_6_and_7_are_named_and_fig_7_shows_the_papers_numbers(reproduced):
    _, doc = reproduced
    f7 = doc["figures"]["fig07_nsmctc_paper_numbers.png"]
    assert f7["paper_figure"] == "Fig. 7" and f7["scenario"] == "paper-uncertain"
    p = f7["parameters"]
    assert p["kp"] == p["kd"] == [12.5, 12.5] and p["lam1"] == [100.0, 100.0]
    assert p["lam2"] == [0.05, 0.05] and p["A"] == [12.5, 15.0] and p["k1"] == [100.0, 100.0]
    assert p["sensor_noise"] == {"noise_q": 1e-4, "noise_qd": 1e-3}
    f6 = doc["figures"]["fig06_nsmctc_untuned.png"]
    assert f6["parameters"]["sensor_noise"] == p["sensor_noise"]
    assert f6["parameters"]["kp"] != p["kp"]
    lm = doc["levenberg_marquardt"]
    assert lm["start"]["kp"] == f6["parameters"]["kp"]   # LM runs from Fig. 6's start
    assert len(lm["rmse_test_stiff"]) == 2
    assert doc["sensor_noise"]["paper-uncertain"] == p["sensor_noise"]


def test_sensitivity_names_the_choices_each_verdict_depends_on():
    from spacearm.experiments.sensitivity import VALUES, depends_by_claim

    names = [v for v, _ in VALUES]
    for choice in ("reading", "Lambda", "eta unit", "noise level", "uncertainty level",
                   "convergence band"):
        assert choice in names
    sens = [{"value": "reading", "depends": ["uub", "lyapunov"]},
            {"value": "eta unit", "depends": ["lyapunov"]}, {"value": "noise level",
                                                             "depends": []}]
    assert depends_by_claim(sens) == {"uub": ["reading"], "lyapunov": ["reading", "eta unit"]}
