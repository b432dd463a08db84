"""Which verdicts depend on the values the paper does not give, and on our readings.

Each value the paper leaves open gets a low and a high alternative, and each
reading we chose its alternatives: the reading of eq. (45)-(46) (literal,
additive), Lambda per joint instead of a slope, eta per sample instead of
per second; besides, the noise level, the uncertainty level and the
convergence band (``VALUES``).  For each alternative both scenario documents are edited, the
run matrix and the exact-model re-test are run again (batches through
``simulate_batch``, two worker processes on this 2-core machine) and every
claim is judged again by its rule.  The cost per step and the
Levenberg-Marquardt tuning are not repeated: their verdicts and the tuned
initial values (lm_tuned.png) are the baseline's.
"""

from __future__ import annotations

import copy
import multiprocessing
import time
from collections.abc import Callable

from spacearm.experiments import claims as cl
from spacearm.experiments.runs import (
    CONVERGING,
    DETUNED,
    SIGN_FAST,
    Spec,
    _controller,
    execute,
    gas_specs,
    gas_table,
    paper_specs,
)
from spacearm.scenarios import Scenario, build_scenario, load_document
from spacearm.validation import SpacearmError


def _set(section: str, **values):
    def edit(doc: dict) -> None:
        doc.setdefault(section, {}).update(values)
    return edit


def _ctrl(**values):
    def edit(doc: dict) -> None:
        doc["controllers"].setdefault("nsmctc", {}).update(values)
    return edit


def _traj(**values):
    def edit(doc: dict) -> None:
        doc["trajectory"].setdefault("poly", {}).update(values)
    return edit


def _ts(ts: float):
    return _set("scenario", dt=ts, sample_time=ts)


def _per_joint_lambda(doc: dict) -> None:
    """Lambda_i = [100, 0.05] read per joint, Lambda = diag(100, 0.05): the SMC's
    slope and NSMCTC's weight on e per joint, NSMCTC's weight on e' 1 (eq. 7)."""
    ctrls = doc["controllers"]
    ctrls.setdefault("smc", {})["lam"] = [100.0, 0.05]
    ctrls.setdefault("nsmctc", {}).update(lam1=[100.0, 0.05], lam2=[1.0, 1.0],
                                          lam1_box=[0.01, 400.0], lam2_box=[0.01, 1.0])


def _uncertainty(scale: float):
    """The uncertain plant's link-2 mass scale (the nominal plant is left alone)."""
    def edit(doc: dict) -> None:
        plant = doc.setdefault("plant", {})
        if list(plant.get("mass_scale", [1.0, 1.0])) != [1.0, 1.0]:
            plant["mass_scale"] = [1.0, scale]
    return edit


# (value, [(alternative, setting, edit of both documents)])
VALUES: tuple[tuple[str, tuple[tuple[str, str, Callable], ...]], ...] = (
    ("arm parameters", (
        ("low", "m = 0.5 kg, l = lc = 0.7 m", _set("arm", m=[0.5, 0.5], l=[0.7, 0.7],
                                                   lc=[0.7, 0.7])),
        ("high", "m = 2 kg, l = lc = 1.5 m", _set("arm", m=[2.0, 2.0], l=[1.5, 1.5],
                                                 lc=[1.5, 1.5])))),
    ("sample time", (
        ("low", "Ts = 0.05 ms", _ts(5e-5)),
        ("high", "Ts = 0.2 ms", _ts(2e-4)))),
    ("disturbance frequency", (
        ("low", "omega = 0.1 rad/s", _set("disturbance", omega=[0.1, 0.1])),
        ("high", "omega = 10 rad/s", _set("disturbance", omega=[10.0, 10.0])))),
    ("polynomial waypoints", (
        ("low", "0 -> (27.5, 42.5) deg -> 0", _traj(waypoints_deg=[[0.0, 0.0], [27.5, 42.5],
                                                                    [0.0, 0.0]])),
        ("high", "0 -> (55, 85) deg at 3 s -> 0 at 10 s", _traj(times=[0.0, 3.0, 10.0])))),
    ("eta_w", (
        ("low", "eta_w = 0.005", _ctrl(eta_w=0.005)),
        ("high", "eta_w = 5 (ours before)", _ctrl(eta_w=5.0)))),
    ("projection boxes", (
        ("low", "narrow: Kp, Kd in [5, 50], Lambda1 in [50, 200], Lambda2 in [0.025, 0.1], "
                "|W| <= 2", _ctrl(kp_box=[5.0, 50.0], kd_box=[5.0, 50.0],
                                  lam1_box=[50.0, 200.0], lam2_box=[0.025, 0.1], w_max=2.0)),
        ("high", "wide: Kp, Kd in [0.1, 4000], Lambda1 in [0.1, 4000], Lambda2 in "
                 "[0.001, 10], |W| <= 200",
         _ctrl(kp_box=[0.1, 4000.0], kd_box=[0.1, 4000.0], lam1_box=[0.1, 4000.0],
               lam2_box=[0.001, 10.0], w_max=200.0)))),
    ("hidden layer", (
        ("low", "inputs s, sin s only (no q, q')", _ctrl(state_inputs=False)),
        ("high", "input weights x 3", _ctrl(hidden_scale=3.0)))),
    ("initial state", (
        ("low", "0.01 rad off the reference, at rest",
         _set("scenario", initial_q_deg=[0.5729578, 0.5729578])),
        ("high", "0.1 rad off the reference, at rest",
         _set("scenario", initial_q_deg=[5.729578, 5.729578])))),
    # the readings (issue 21): the baseline is the coherent reading, Lambda as a
    # slope Lambda1/Lambda2, eta per second
    ("reading", (
        ("literal", "the printed equations (model feed-forward twice, eq. 44's product)",
         _ctrl(variant="literal")),
        ("additive", "tau_CTC + U_SMC + tau_NN (eq. 45-46), the paper's 2-10-2 network",
         _ctrl(variant="additive")))),
    ("Lambda", (
        ("per joint", "Lambda = diag(100, 0.05) (per joint, not a slope)", _per_joint_lambda),)),
    ("eta unit", (
        ("per sample", "eta = 0.7 per sample (eq. 47-60 written t -> t+1)",
         _ctrl(eta_unit="per sample")),)),
    ("noise level", (
        ("low", "noise_q = 1e-5 rad, noise_qd = 1e-4 rad/s",
         _set("metrics", noise_q=1e-5, noise_qd=1e-4)),
        ("high", "noise_q = 1e-3 rad, noise_qd = 1e-2 rad/s",
         _set("metrics", noise_q=1e-3, noise_qd=1e-2)))),
    ("uncertainty level", (
        ("low", "link-2 mass +10 %", _uncertainty(1.1)),
        ("high", "link-2 mass +60 %", _uncertainty(1.6)))),
    ("convergence band", (
        ("low", "band = 1e-4 rad", _set("metrics", band=1e-4)),
        ("high", "band = 1e-2 rad", _set("metrics", band=1e-2)))),
)

# runs no claim's verdict reads (they are in the report's tables and figures,
# or only the rules' controls, which the baseline proves), and the exact-model
# runs of CTC and SMC (the GAS rule judges NSMCTC's): not repeated
UNJUDGED = ("SMC (tanh)", "NSMCTC literal", DETUNED, CONVERGING, SIGN_FAST)
_BASE: dict = {}


def variant_scenarios(docs: dict[str, tuple], i: int, k: int) -> dict[str, Scenario]:
    """Both scenarios under alternative ``k`` of value ``i`` of ``VALUES``, from
    ``docs`` (role -> (path, raw document) of :func:`load_document`)."""
    value, alts = VALUES[i]
    setting, edit = alts[k][1], alts[k][2]
    scs = {}
    for role, (path, raw) in docs.items():
        doc = copy.deepcopy(raw)
        edit(doc)
        scs[role] = build_scenario(doc, f"{path} [{value}: {setting}]")
    return scs


def variant_specs(scs: dict[str, Scenario], tuned: Spec | None) -> list[Spec]:
    """The runs of one alternative: the judged runs of the run matrix, NSMCTC's
    exact-model re-test, and NSMCTC with the baseline's tuned values if they fit."""
    specs = [sp for sp in paper_specs(scs) + gas_specs()
             if sp.label not in UNJUDGED and not (sp.exact and sp.label != "NSMCTC")
             and not (sp.tag == "initial error" and sp.label in ("SMC (sign)", "CTC, stiff gains"))]
    if tuned is not None:
        specs.append(tuned)

    def builds(sp: Spec) -> bool:
        try:  # the baseline's tuned values, or Fig. 6's untuned start, may lie
            _controller(scs[sp.role], sp)   # outside this variant's boxes
            return True
        except SpacearmError:
            return False

    return [sp for sp in specs if builds(sp)]


def _variant(job: tuple[str, str, str, int, int]) -> dict:
    value, alt, setting, i, k = job
    t0 = time.perf_counter()
    out = {"value": value, "alternative": alt, "setting": setting}
    try:
        scs = variant_scenarios(_BASE["docs"], i, k)
        specs = variant_specs(scs, _BASE["tuned"])
        runs = execute(scs, specs, progress=lambda line: None)
        search = cl.convergence_search({key: ex for key, ex in runs.items()
                                        if not ex.spec.tag})
        rows = cl.judge_all(cl.Context(runs, _BASE["cost"], _BASE["tune"], search,
                                       gas_table(runs)), with_controls=False)
        out["verdicts"] = {r["key"]: r["verdict"] for r in rows}
    except SpacearmError as exc:  # an alternative the scenario cannot take: say so
        out["verdicts"], out["error"] = {}, str(exc)
    out["seconds"] = time.perf_counter() - t0
    return out


def run_sensitivity(names: dict[str, str], baseline: list[dict], cost: dict | None,
                    tune: dict | None, progress: Callable[[str], None] = print,
                    processes: int = 2) -> list[dict]:
    """One entry per value of ``VALUES``: its alternatives (setting, every claim's
    verdict, the claims whose verdict differs from the baseline's) and
    ``depends``, the claims whose verdict changes under either alternative."""

    _BASE.update(docs={role: load_document(src) for role, src in names.items()},
                 cost=cost, tune=tune, tuned=cl.tuned_spec(tune))
    jobs = [(value, alt, setting, i, k) for i, (value, alts) in enumerate(VALUES)
            for k, (alt, setting, _) in enumerate(alts)]
    # the baseline's measured verdict (a rule whose controls failed still measured one)
    base = {r["key"]: r.get("measured_verdict", r["verdict"]) for r in baseline}
    ctx = multiprocessing.get_context("fork")
    by_value: dict[str, dict] = {}
    with ctx.Pool(processes) as pool:
        for alt in pool.imap(_variant, jobs):
            alt["depends"] = [key for key, v in alt["verdicts"].items() if base.get(key) != v]
            progress(f"sensitivity: {alt['value']}, {alt['alternative']} ({alt['setting']}): "
                     f"{len(alt['depends'])} verdicts change ({alt['seconds']:.1f} s)")
            entry = by_value.setdefault(alt["value"], {"value": alt.pop("value"),
                                                       "alternatives": [], "depends": []})
            entry["alternatives"].append(alt)
            entry["depends"] = sorted(set(entry["depends"]) | set(alt["depends"]))
    for entry in by_value.values():
        entry["baseline"] = base
    return list(by_value.values())


def depends_by_claim(sens: list[dict]) -> dict[str, list[str]]:
    """claim -> the choices (values of ``VALUES``) its verdict depends on."""
    out: dict[str, list[str]] = {}
    for entry in sens:
        for key in entry["depends"]:
            out.setdefault(key, []).append(entry["value"])
    return out
