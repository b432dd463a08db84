"""Run every experiment of the paper's section 4 and write the report.

Writes into DIR (default ./results): the counterparts of Figs. 4-17 as PNG,
the adapted gains, V and V', metrics.json (evaluate() for every controller and
scenario) and a self-contained report.html with a metrics table per scenario
and a claims table (claim | paper's figure | ours | agrees or not).  Prints a
progress line per experiment.  The scenarios default to the packaged
``paper`` and ``paper-uncertain``; pass edited copies with --scenario and
--uncertain.

Before any run, the RK4 steps and the memory of every run (about 60 runs of
each scenario's t_final, 46 of them kept for the figures) are estimated;
above the limits (--max-steps, --max-memory) the command refuses, naming the
scenario file and its keys.  A second process measures the cost per control
step; it ends with the command, however the command ends.
"""

from __future__ import annotations

from spacearm import budget
from spacearm.output import add_out_argument

HELP = "run every experiment of the paper (section 4) and write report.html"
FILES = ("metrics.json", "report.html")  # the figures' names are known only at the end


def add_arguments(parser) -> None:
    add_out_argument(parser, "results")
    parser.add_argument("--scenario", default="paper", metavar="NAME_OR_PATH",
                        help="the nominal scenario (default: paper)")
    parser.add_argument("--uncertain", default="paper-uncertain", metavar="NAME_OR_PATH",
                        help="the scenario with model uncertainty (default: paper-uncertain)")
    parser.add_argument("--no-cost", action="store_true",
                        help="skip the measurement of the cost per control step")
    budget.add_arguments(parser)


def runs_per_scenario() -> tuple[int, int]:
    """(runs, runs kept in memory) of :func:`spacearm.experiments.paper.reproduce`
    per scenario: the run matrix, the noise and initial-error runs, the sweeps."""
    from spacearm.experiments import paper as p

    kept = (len(p.RUNS) + len(p.POLY_RUNS) + len(p.NOISE_RUNS) + 2 * len(p.OFFSET_RUNS))
    sweeps = 2 * len(p.CONVERGENCE_SWEEP)  # at most two sweeps per scenario
    return kept + sweeps, kept


def check_budget(scs: dict, max_steps: int, max_memory: int) -> budget.Cost:
    """The cost of the whole reproduction, refused above the limits."""
    n, kept = runs_per_scenario()
    total = budget.Cost()
    for option, sc in scs.items():
        one = budget.run_cost(sc.t_final, sc.dt, sc.sample_time, sc.log_every,
                              keys=f"{sc.source}: [scenario] t_final, dt, sample_time, "
                                   "log_every")
        budget.check(one.times(n, kept), option, max_steps, max_memory)
        total = total + one.times(n, kept)
    return budget.check(total, "--scenario and --uncertain", max_steps, max_memory)


def run(args) -> int:
    from spacearm.cli import scenario_error
    from spacearm.output import check_out_dir
    from spacearm.validation import SpacearmError

    check_out_dir(args.out, FILES)

    from spacearm.experiments.paper import reproduce
    from spacearm.output import staged_output
    from spacearm.scenarios import load_scenario

    # validate both scenarios and the work before any run, so a bad file fails at once
    scs = {}
    for option, value in (("--scenario", args.scenario), ("--uncertain", args.uncertain)):
        try:
            scs[option] = load_scenario(value)
        except SpacearmError as exc:
            raise SpacearmError(f"{option}: {scenario_error(exc)}") from None
    for option, sc in scs.items():
        try:
            for trajectory in ("sine", "poly"):  # the references the experiments run
                sc.check_start(trajectory)
        except SpacearmError as exc:
            raise SpacearmError(f"{option}: {exc}") from None
    check_budget(scs, args.max_steps, args.max_memory)
    from spacearm.progress import bar

    # a tick per progress line: one per kept run, and the phases after them
    with bar(2 * runs_per_scenario()[1] + 5, "reproduce", "step") as b, \
            staged_output(args.out, FILES) as stage:
        def progress(line: str) -> None:
            b.say(line)
            b.update()

        reproduce(stage, {"paper": scs["--scenario"].source,
                          "paper-uncertain": scs["--uncertain"].source},
                  progress=progress, measure_cost=not args.no_cost)
    print(f"wrote {args.out}/report.html")
    return 0
