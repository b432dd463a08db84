"""Run every experiment of the paper's section 4 and write the report.

Writes into DIR (default ./results): the counterparts of Figs. 4-17 as PNG,
the adapted gains, V and V', metrics.json (evaluate() for every controller and
scenario) and a self-contained report.html with a metrics table per scenario
and a claims table (claim | paper's figure | ours | agrees or not).  Prints a
progress line per experiment.  The scenarios default to the packaged
``paper`` and ``paper-uncertain``; pass edited copies with --scenario and
--uncertain.  --sensitivity adds a table of every claim's verdict under a low
and a high alternative of each value the paper does not give.
"""

from __future__ import annotations

from spacearm.output import add_out_argument

HELP = "run every experiment of the paper (section 4) and write report.html"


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
                             "value the paper does not give (a few minutes)")


def run(args) -> int:
    from spacearm.output import check_out_dir

    check_out_dir(args.out)

    from spacearm.experiments.paper import reproduce
    from spacearm.output import staged_output
    from spacearm.scenarios import load_scenario

    # validate both scenarios before any work, so a bad file fails at once
    load_scenario(args.scenario)
    load_scenario(args.uncertain)
    with staged_output(args.out) as stage:
        reproduce(stage, {"paper": args.scenario, "paper-uncertain": args.uncertain},
                  progress=lambda line: print(line, flush=True),
                  measure_cost=not args.no_cost, sensitivity=args.sensitivity)
    print(f"wrote {args.out}/report.html")
    return 0
