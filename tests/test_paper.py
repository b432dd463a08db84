"""``spacearm reproduce``: every figure and both tables, and the paper's
comparison asserted on our numbers (thresholds of the NSMCTC issue)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from spacearm.cli import main
from spacearm.metrics import evaluate
from spacearm.scenarios import load_scenario, run

FIGURES = ["fig04_smc_torque.png", "fig05_ctc_torque.png", "fig06_smc_chattering.png",
           "fig07_nsmctc_tracking.png", "fig08_position.png", "fig09_velocity.png",
           "fig10_error.png", "fig11_poly_tracking.png", "fig12_poly_error.png",
           "fig13_cmp_torque.png", "fig14_cmp_position.png", "fig15_cmp_velocity.png",
           "fig16_cmp_error.png", "fig17_cmp_error_rate.png", "adapted_gains.png",
           "lyapunov_paper.png", "lyapunov_uncertain.png"]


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
    assert "Claims of sections 4 and 5" in html and "Metrics per controller" in html
    for claim in ("4.999", "4.994", "5.002", "-7.957e-6", "chattering", "under uncertainty",
                  "computational cost"):
        assert claim in html, claim
    assert not list(out.glob(".spacearm-*")), "staging folder left behind"


def test_claims_table_has_every_claim_with_a_verdict(reproduced):
    _, doc = reproduced
    claims = {c["key"]: c for c in doc["claims"]}
    assert set(claims) >= {"convergence_position", "convergence_error_sine",
                           "convergence_error_poly", "lyapunov", "chattering", "beats_ctc",
                           "overshoot", "cost", "lm", "noise", "asymptotic", "ctc_converges"}
    assert all(c["verdict"] in ("agrees", "differs", "partly", "undetermined")
               for c in claims.values())
    # verdicts that follow from our numbers (see the tests below for the numbers)
    assert claims["beats_ctc"]["verdict"] == "agrees"
    assert claims["lm"]["verdict"] == "agrees"
    assert claims["cost"]["verdict"] == "agrees"
    # the paper's initial state is unknown: convergence times cannot be judged
    assert claims["convergence_position"]["verdict"] == "undetermined"
    lm = doc["levenberg_marquardt"]
    assert all(a <= b for a, b in zip(lm["rmse_test_after"], lm["rmse_test_before"]))
    assert doc["cost_per_step"]["ns_per_step"]["nsmctc"] > 0


def test_nsmctc_beats_ctc_under_uncertainty(reproduced):
    _, doc = reproduced
    ctc = _run(doc, "paper-uncertain", "CTC")
    ns = _run(doc, "paper-uncertain", "NSMCTC")
    assert ctc["success"] and ns["success"]
    for j in range(2):
        assert ns["rmse"][j] <= 0.2 * ctc["rmse"][j]


def test_nsmctc_chatters_no_more_than_smc_with_tanh(reproduced):
    _, doc = reproduced
    smc = _run(doc, "paper-uncertain", "SMC (tanh)")
    ns = _run(doc, "paper-uncertain", "NSMCTC")
    for j in range(2):
        assert ns["chattering_tv"][j] <= smc["chattering_tv"][j]


def test_sign_switching_chatters_and_the_papers_slope_cannot_be_sampled(reproduced):
    _, doc = reproduced
    sign = _run(doc, "paper", "SMC (sign)")
    ns = _run(doc, "paper", "NSMCTC")
    assert all(a > 2 * b for a, b in zip(sign["chattering_tv"], ns["chattering_tv"]))
    # Lambda1/Lambda2 = 2000 1/s with a 1 ms sample: lambda Ts = 2, beyond stability
    assert not _run(doc, "paper", "SMC, slope 2000/s")["success"]


def test_literal_reading_is_reported(reproduced):
    _, doc = reproduced
    lit = _run(doc, "paper-uncertain", "NSMCTC literal")
    assert not lit["success"]  # the double feed-forward and eq. (44) product diverge


def test_each_adaptive_part_is_switchable():
    sc = load_scenario("paper-uncertain")
    full = evaluate(run(sc, "nsmctc", t_final=5.0))
    no_net = evaluate(run(sc, sc.controller("nsmctc", network=False), t_final=5.0))
    frozen = run(sc, sc.controller("nsmctc", adapt_gains=False, adapt_slope=False), t_final=5.0)
    assert np.all(np.array(full["rmse"]) < np.array(no_net["rmse"]))
    assert np.ptp(frozen.internals["kp1"]) == 0 and np.ptp(frozen.internals["lam1_1"]) == 0
    adapted = run(sc, "nsmctc", t_final=5.0)
    assert np.ptp(adapted.internals["kp1"]) > 0 and np.ptp(adapted.internals["lam2_1"]) > 0


def test_adapted_quantities_stay_in_their_boxes():
    sc = load_scenario("paper-uncertain")
    c = sc.controller("nsmctc", eta_kp=1e6, eta_kd=1e6, eta_lam1=1e6, eta_lam2=1e6)
    r = run(sc, c, t_final=5.0)
    for name, box in (("kp", c.kp_box), ("kd", c.kd_box), ("lam1_", c.lam1_box),
                      ("lam2_", c.lam2_box)):
        for j in (1, 2):
            v = r.internals[f"{name}{j}"][1:]
            assert v.min() >= box[0] - 1e-12 and v.max() <= box[1] + 1e-12
    w = r.controller_state[8:28]
    assert np.all(np.abs(w) <= c.w_max + 1e-12)
