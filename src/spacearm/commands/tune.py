"""Tune NSMCTC by Levenberg-Marquardt on a training trajectory (section 4).

Fits NSMCTC's initial gains (Kp, Kd, Lambda1, Lambda2) and its network's
initial output weights with SciPy's least_squares(method="lm") so that the
closed loop on the training trajectory tracks best, prints the cost before and
after and the RMSE on a held-out trajectory, and writes the scenario with the
tuned NSMCTC table as a TOML file that `simulate` and `reproduce` accept.
An RMSE whose run failed (diverged, left the safe region) is printed as
"run failed".

Each run lasts --t-final seconds; by default the scenario's t_final, at most
10 s, and at most what fits the step limit (but at least 1 s, or the
command refuses): max_nfev + 5 Jacobians of one run
per parameter and one more take (t / dt) RK4 steps per run, so a scenario
sampled at 0.1 ms trains on the first ~1.7 s of its reference under the
default --max-steps (the chosen duration is printed).  Before tuning, the
steps and the memory of one Jacobian's batch of runs are estimated; above the
limits (--max-steps, --max-memory) the command refuses, naming the keys.
The default output name is the scenario's name, sanitised (no separators,
no "..", no control characters, bounded length).

Exit status: 0 when the tuned scenario was written; 1 when a run of the tuned
controller fails (nothing written); 2 on a bad option or scenario file, or
when the untuned NSMCTC already fails on the training trajectory.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

from spacearm import budget
from spacearm.commands.simulate import positive_seconds
from spacearm.simulation import sample_time
from spacearm.trajectories import TRAJECTORIES
from spacearm.validation import SpacearmError

MAX_NFEV = 10_000  # upper bound of --max-nfev

HELP = "tune NSMCTC's initial gains and network by Levenberg-Marquardt"


def _positive_int(text: str) -> int:
    import argparse

    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if not 1 <= v <= MAX_NFEV:
        raise argparse.ArgumentTypeError(
            f"expected a whole number from 1 to {MAX_NFEV}, got {text!r}")
    return v


def add_arguments(parser) -> None:
    parser.add_argument("scenario", metavar="SCENARIO",
                        help="packaged scenario name or TOML path (e.g. paper-uncertain)")
    parser.add_argument("--controller", choices=["nsmctc"], default="nsmctc", type=str.lower,
                        help="the controller to tune (only nsmctc has a network)")
    parser.add_argument("--train", choices=tuple(TRAJECTORIES), default="sine",
                        help="training trajectory (default: sine)")
    parser.add_argument("--test", choices=tuple(TRAJECTORIES), default="poly",
                        help="held-out trajectory (default: poly)")
    parser.add_argument("--max-nfev", type=_positive_int, default=40, metavar="N",
                        help="budget of Levenberg-Marquardt evaluations, 1 to 10000 "
                             "(default: 40)")
    parser.add_argument("--t-final", type=positive_seconds, default=None, metavar="SECONDS",
                        help="duration of every run [s]; default: the scenario's t_final, at "
                             "most 10 s and at most what fits --max-steps")
    parser.add_argument("--out", metavar="FILE", default=None,
                        help="tuned scenario file (default: ./NAME-tuned.toml, NAME the "
                             "scenario's name); an existing regular file is replaced")
    budget.add_arguments(parser)
    sample_time.add_argument(parser)


def run(args) -> int:
    import tomllib

    from spacearm.cli import scenario_error
    from spacearm.experiments.tuning import _pack, tune_nsmctc, tuned_document
    from spacearm.output import check_out_file, safe_name, write_file
    from spacearm.scenarios import build_scenario, load_scenario
    from spacearm.scenarios.schema import dump_toml

    try:
        sc = load_scenario(args.scenario)
    except SpacearmError as exc:
        raise SpacearmError(f"SCENARIO: {scenario_error(exc)}") from None
    if args.out is not None and not args.out.strip():
        raise SpacearmError(f"--out: expected a .toml file name, got {args.out!r}")
    out = (Path(args.out) if args.out is not None
           else Path(f"{safe_name(sc.name)}-tuned.toml"))
    check_out_file(out, "--out", suffix=".toml")
    n_params = len(_pack(sc.controller("nsmctc")))
    runs = (n_params + 1) * (args.max_nfev + 5)
    if args.t_final is not None:
        t_final = args.t_final
        keys = "--t-final, [scenario] dt, sample_time and --max-nfev"
    else:  # the longest run (whole control periods) whose steps fit the limit, but
        # no shorter than 1 s (a shorter training run says little: refused below)
        fit = math.floor(args.max_steps / runs / round(sc.sample_time / sc.dt)) - 1
        t_final = min(sc.t_final, 10.0, max(fit * sc.sample_time, 1.0))
        keys = "[scenario] t_final, dt, sample_time and --max-nfev"
    one = budget.run_cost(t_final, sc.dt, sc.sample_time, keys=keys)
    # a Jacobian is one batch of n_params + 1 runs, held at once; at most max_nfev of them
    jacobians = one.times(n_params + 1).times(args.max_nfev + 5, 1)
    budget.check(jacobians.named(one.keys, "use a larger sample_time or fewer evaluations"),
                 sc.source, args.max_steps, args.max_memory)
    if t_final < 10 * sc.sample_time:
        raise SpacearmError(f"{sc.source}: {keys}: runs of {t_final:g} s are fewer than 10 "
                            "control periods; use a longer --t-final")
    from spacearm.metrics import check_logged

    check_logged(t_final, sc.sample_time, sc.log_every, f"{sc.source}: {keys}, log_every")
    sample_time.warn(sc, ["nsmctc"], args.strict, "spacearm tune", args.train, t_final)
    print(f"tuning NSMCTC on {sc.name} ({args.train} for {t_final:g} s, held-out "
          f"{args.test}) ...", flush=True)
    from spacearm import progress

    seconds = 0.0
    if progress.shown():  # time one run: the bar's length is the budget of evaluations
        import os
        import time

        from spacearm.scenarios import run as run_scenario

        def one_run():
            run_scenario(sc, "nsmctc", trajectory=args.train, t_final=t_final)

        one_run()  # loads the compiled kernel
        t0 = time.perf_counter()
        one_run()
        seconds = ((time.perf_counter() - t0) * (args.max_nfev + 5) * (n_params + 1)
                   / max(os.cpu_count() or 1, 1))
    with progress.timed_bar(seconds, "tune"):
        res = tune_nsmctc(sc, train=args.train, test=args.test, max_nfev=args.max_nfev,
                          t_final=t_final)
    cost_after = FAILED if res.cost_after is None else f"{res.cost_after:.6g}"
    print(f"cost (1/2 sum e^2 on {args.train}): before {res.cost_before:.6g}, "
          f"after {cost_after}  ({res.nfev} evaluations; {res.message})")
    print(f"RMSE on {args.train} [rad]: before {_pair(res.rmse_train_before)}, "
          f"after {_pair(res.rmse_train_after)}")
    print(f"RMSE on held-out {args.test} [rad]: before {_pair(res.rmse_test_before)}, "
          f"after {_pair(res.rmse_test_after)}")
    tuned_failed = []
    for key, why in res.failures.items():
        run_of, when = key.split("_")
        line = f"{args.train if run_of == 'train' else args.test}: {why}"
        print(f"  {'tuned' if when == 'after' else 'untuned'} NSMCTC failed on {line}")
        if when == "after":
            tuned_failed.append(line)
    if tuned_failed:
        sys.stderr.write(f"spacearm tune: the tuned NSMCTC fails on {'; '.join(tuned_failed)}"
                         f" ({out} not written)\n")
        return 1
    text = dump_toml(tuned_document(sc, res.controller),
                     header=f"Written by 'spacearm tune {args.scenario}': NSMCTC tuned by "
                            f"Levenberg-Marquardt on '{args.train}'.")
    build_scenario(tomllib.loads(text), str(out))  # what we write must load
    write_file(out, text)
    print(f"wrote {out}")
    return 0


FAILED = "run failed"


def _pair(v) -> str:
    return FAILED if v is None else f"[{v[0]:.4g}, {v[1]:.4g}]"
