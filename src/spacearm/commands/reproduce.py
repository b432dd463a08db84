"""Run every experiment of the paper's section 4 and write the report.

Writes into DIR (default ./results): the counterparts of Figs. 4-17 as PNG,
the adapted gains, V and V', metrics.json (evaluate() for every controller and
scenario) and a self-contained report.html with a metrics table per scenario
and a claims table (claim | paper's figure | ours | agrees or not).  Prints a
progress line per experiment.  The scenarios default to the packaged
``paper`` and ``paper-uncertain``; pass edited copies with --scenario and
--uncertain.  --sensitivity adds a table of every claim's verdict under a low
and a high alternative of each value the paper does not give.

Before any run, both scenarios are validated (their references start where
the arm can follow) and the RK4 steps and the memory of every run the
reproduction makes (the run matrix, the sample-time sweep, the re-tests, the
tuning and, with --sensitivity, every alternative) are estimated; above the
limits (--max-steps, --max-memory) the command refuses, naming the scenario
file and its keys.  A second process measures the cost per control step; it
ends with the command, however the command ends.

A scenario the reproduction cannot judge is refused at load: one that is
not the paper's two-link arm, or whose log (log_every) is too coarse for the
metrics.  When runs fail (diverged, left their safe region), the command
still writes everything, lists on stderr one line per kind (the runs that
failed, with what the sample-time check predicted; the figures that could
not be made whole; the claims that could not be judged), says the same at
the top of report.html, and exits with 1.  The sample-time sweep is exempt
(its divergences are its result); its table shows beside each point what
the sample-time check predicts.
"""

from __future__ import annotations

import sys

from spacearm import budget
from spacearm.output import add_out_argument

HELP = "run every experiment of the paper (section 4) and write report.html"
FILES = ("metrics.json", "report.html")  # the figures' names are known only at the end
OPTIONS = {"paper": "--scenario", "paper-uncertain": "--uncertain"}  # role -> option
KEYS = "[scenario] t_final, dt, sample_time"


def add_arguments(parser) -> None:
    add_out_argument(parser, "results")
    parser.add_argument("--scenario", default="paper", metavar="NAME_OR_PATH",
                        help="the nominal scenario (default: paper)")
    parser.add_argument("--uncertain", default="paper-uncertain", metavar="NAME_OR_PATH",
                        help="the scenario with model uncertainty (default: paper-uncertain)")
    parser.add_argument("--no-cost", action="store_true",
                        help="skip the measurement of the cost per control step")
    parser.add_argument("--sensitivity", action="store_true",
                        help="also rerun the claims with a low and a high alternative of every "
                             "value the paper does not give (a few minutes; --max-steps bounds "
                             "each alternative)")
    budget.add_arguments(parser)


def planned_runs(scs: dict, measure_cost: bool = True,
                 sensitivity: bool = False) -> dict[str, list[list[tuple]]]:
    """The runs :func:`spacearm.experiments.paper.reproduce` makes, from the
    definitions of :mod:`spacearm.experiments.runs` and ``.sensitivity``, as
    (scenario, spec) pairs grouped by the process that holds them at once:
    ``main`` (the run matrix), ``second`` (NSMCTC with the tuned values, the
    sample-time sweep and the exact-model re-test; in the main process with
    --no-cost, without the tuned run), ``tuning`` (the second process's, one
    group per batch) and
    ``sensitivity`` (one group per alternative, two at a time)."""
    from spacearm.experiments import claims as cl
    from spacearm.experiments import sensitivity as sn
    from spacearm.experiments.runs import (
        Spec,
        gas_specs,
        paper_specs,
        reading_specs,
        sweep_specs,
    )
    from spacearm.scenarios import load_document
    from spacearm.validation import SpacearmError

    def pairs(scenarios, specs):
        return [(scenarios[s.role], s) for s in specs]

    # the tuned values are known only after the tuning: count the run as if it fits
    tuned = Spec(cl.TUNE_ROLE, "sine", cl.TUNED_LABEL, "nsmctc")
    matrix = paper_specs(scs)
    matrix += reading_specs(matrix)   # the NSMCTC runs again under the other readings
    plan: dict[str, list[list[tuple]]] = {
        "main": [pairs(scs, matrix)],
        "second": [pairs(scs, [tuned] + sweep_specs(scs) + gas_specs(readings=True))],
        "sensitivity": [],
    }
    if measure_cost:
        # the second process's Levenberg-Marquardt tuning: as `spacearm tune` counts it,
        # at most max_nfev + 5 batches of one run per parameter and one more
        from spacearm.experiments.sidecar import TUNE
        from spacearm.experiments.tuning import _pack

        su = scs[cl.TUNE_ROLE]
        batch = [Spec(cl.TUNE_ROLE, TUNE["train"], "LM", "nsmctc", t_final=TUNE["t_final"])
                 ] * (len(_pack(su.controller("nsmctc"))) + 1)
        plan["tuning"] = [pairs(scs, batch)] * (TUNE["max_nfev"] + 5)
    else:  # no second process: the sweep and the re-tests run here, and no tuning
        plan["main"] = [pairs(scs, matrix + sweep_specs(scs) + gas_specs(readings=True))]
        del plan["second"]
    if sensitivity:
        docs = {role: load_document(sc.source) for role, sc in scs.items()}
        for i, (_, alts) in enumerate(sn.VALUES):
            for k in range(len(alts)):
                try:
                    vscs = sn.variant_scenarios(docs, i, k)
                except SpacearmError:  # the study reports it and runs nothing
                    continue
                plan["sensitivity"].append(pairs(vscs, sn.variant_specs(vscs, tuned)))
    return plan


def _costs(group: list[tuple], batch: bool = False) -> tuple[budget.Cost, float]:
    """(steps of the group, peak memory while it runs): ``CHUNK`` full-rate
    logs at once and the decimated copy of every run kept for the figures, or
    (``batch``) every run's full-rate log at once and nothing kept."""
    from spacearm.experiments.runs import CHUNK, FIGURE_RATE

    steps, full, kept = budget.Cost(keys=KEYS), [], 0.0
    for sc, spec in group:
        ts = sc.sample_time if spec.sample_time is None else spec.sample_time
        dt = sc.dt if spec.sample_time is None else ts  # runs.at_sample_time
        tf = sc.t_final if spec.t_final is None else spec.t_final
        one = budget.run_cost(tf, dt, ts)  # the batches log every sample
        steps = steps + one
        full.append(one.memory)
        kept += one.memory / max(1, int(round(1.0 / (FIGURE_RATE * ts))))
    return steps, sum(full) if batch else sum(sorted(full)[-CHUNK:]) + kept


def work(plan: dict[str, list[list[tuple]]]) -> budget.Cost:
    """Steps and peak memory of a plan: the main and the second process side by
    side (the tuning after the second's runs: the larger of the two), and two
    alternatives of the sensitivity study at a time."""
    total, peaks = budget.Cost(keys=KEYS), {}
    for name, groups in plan.items():
        peaks[name] = []
        for group in groups:
            steps, peak = _costs(group, batch=name == "tuning")
            total = total + steps
            peaks[name].append(peak)
    memory = (sum(peaks.get("main", [])) + sum(sorted(peaks.get("sensitivity", []))[-2:])
              + max(peaks.get("second", []) + peaks.get("tuning", []), default=0.0))
    return budget.Cost(steps=total.steps, samples=total.samples, memory=memory, keys=KEYS)


def check_budget(scs: dict, plan: dict, max_steps: int, max_memory: int) -> budget.Cost:
    """The cost of the whole reproduction (``plan``: :func:`planned_runs`),
    refused above the limits: each scenario's own runs first, naming its
    option and file, then all of them.

    The sensitivity study reruns the claims once per alternative, a number
    the package fixes (``sensitivity.VALUES``), so ``max_steps`` bounds the
    reproduction without it and each alternative, not their sum: the
    packaged scenarios pass with the default limit, and a scenario whose own
    runs are too long is refused, with or without ``--sensitivity``.  Memory
    is the peak of the whole plan (two alternatives at a time)."""
    base = {name: groups for name, groups in plan.items() if name != "sensitivity"}
    alternatives = [{"sensitivity": [g]} for g in plan.get("sensitivity", [])]
    for role, option in OPTIONS.items():
        for part in [base, *alternatives]:
            own = {name: [[(sc, s) for sc, s in g if s.role == role] for g in groups]
                   for name, groups in part.items()}
            what = "" if part is base else "one alternative of --sensitivity: "
            budget.check(work(own).named(f"{scs[role].source}: {what}{KEYS}"), option,
                         max_steps, max_memory)
    files = ", ".join(str(scs[role].source) for role in OPTIONS)
    for part in [base, *alternatives]:
        what = "" if part is base else "one alternative of --sensitivity: "
        budget.check(work(part).named(f"{files}: {what}{KEYS}"), "--scenario and --uncertain",
                     max_steps)
    # the steps are bounded above, part by part; the memory is the whole plan's peak
    return budget.check(work(plan).named(f"{files}: {KEYS}"), "--scenario and --uncertain",
                        float("inf"), max_memory)


def run(args) -> int:
    from spacearm.cli import scenario_error
    from spacearm.output import check_out_dir
    from spacearm.validation import SpacearmError

    check_out_dir(args.out, FILES)
    sidecar = None
    if not args.no_cost:   # its imports overlap this process's checks; it runs nothing yet
        from spacearm.experiments.paper import start_sidecar

        sidecar = start_sidecar(args.scenario, args.uncertain)

    from spacearm.experiments.paper import reproduce
    from spacearm.output import staged_output
    from spacearm.scenarios import load_scenario

    # validate both scenarios and the work before any run, so a bad file fails at once
    scs = {}
    for role, option in OPTIONS.items():
        value = args.scenario if option == "--scenario" else args.uncertain
        try:
            scs[role] = load_scenario(value)
        except SpacearmError as exc:
            raise SpacearmError(f"{option}: {scenario_error(exc)}") from None
    for role, sc in scs.items():
        try:
            check_reproducible(sc)
            for trajectory in ("sine", "poly"):  # the references the experiments run
                sc.check_start(trajectory)
        except SpacearmError as exc:
            raise SpacearmError(f"{OPTIONS[role]}: {exc}") from None
    measure_cost = not args.no_cost
    plan = planned_runs(scs, measure_cost, args.sensitivity)
    check_budget(scs, plan, args.max_steps, args.max_memory)
    from spacearm.progress import bar

    # a tick per progress line: one per run of the main process, one per
    # alternative, and the lines after them (sweep, tuned run, cost, tuning,
    # figures, report)
    ticks = sum(len(g) for g in plan["main"]) + len(plan["sensitivity"]) + 6
    with bar(ticks, "reproduce", "step") as b, staged_output(args.out, FILES) as stage:
        def progress(line: str) -> None:
            b.say(line)
            b.update()

        doc = reproduce(stage, {role: sc.source for role, sc in scs.items()},
                        progress=progress, measure_cost=measure_cost,
                        sensitivity=args.sensitivity, sidecar=sidecar)
    print(f"wrote {args.out}/report.html")
    from spacearm.cli import one_line
    from spacearm.experiments.failures import lines

    found = lines(doc.get("failures") or {})
    for line in found:   # one line per kind: runs, figures, claims
        sys.stderr.write(f"spacearm reproduce: {one_line(line)}\n")
    return 1 if found else 0


def check_reproducible(sc) -> None:
    """Refuse, before any run, a scenario the reproduction cannot judge: the
    paper's experiments are of a two-joint arm (an ``[arm]`` table; figures,
    claims and the tuning are per joint of it), and every run's log must give
    the metrics (:func:`spacearm.metrics.check_logged`, with the run matrix's
    ``t_final`` and the tuning's runs of at most 10 s)."""
    from spacearm.metrics import check_logged
    from spacearm.validation import SpacearmError

    n = sc.plant.n_joints
    if n != 2 or "arm" not in sc.doc:
        raise SpacearmError(
            f"{sc.source}: the reproduction runs the paper's experiments on its two-link arm "
            f"(an [arm] table); this scenario has a [robot] of {n} joints; use 'spacearm "
            "simulate' or 'spacearm campaign' with it")
    for tf in {sc.t_final, min(sc.t_final, 1.0)}:   # the run matrix; the tuning's shortest
        check_logged(tf, sc.sample_time, sc.log_every,
                     f"{sc.source}: [scenario] t_final, sample_time, log_every")
