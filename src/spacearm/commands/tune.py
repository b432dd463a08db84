"""Tune NSMCTC by Levenberg-Marquardt on a training trajectory (section 4).

Fits NSMCTC's initial gains (Kp, Kd, Lambda1, Lambda2) and its network's
initial output weights with SciPy's least_squares(method="lm") so that the
closed loop on the training trajectory tracks best, prints the cost before and
after and the RMSE on a held-out trajectory, and writes the scenario with the
tuned NSMCTC table as a TOML file that `simulate` and `reproduce` accept.
"""

from __future__ import annotations

from pathlib import Path

from spacearm.validation import SpacearmError

HELP = "tune NSMCTC's initial gains and network by Levenberg-Marquardt"


def _positive_int(text: str) -> int:
    import argparse

    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 1, got {text!r}")
    return v


def add_arguments(parser) -> None:
    parser.add_argument("scenario", metavar="SCENARIO",
                        help="packaged scenario name or TOML path (e.g. paper-uncertain)")
    parser.add_argument("--controller", choices=["nsmctc"], default="nsmctc",
                        help="the controller to tune (only nsmctc has a network)")
    parser.add_argument("--train", choices=["sine", "poly"], default="sine",
                        help="training trajectory (default: sine)")
    parser.add_argument("--test", choices=["sine", "poly"], default="poly",
                        help="held-out trajectory (default: poly)")
    parser.add_argument("--max-nfev", type=_positive_int, default=40, metavar="N",
                        help="budget of Levenberg-Marquardt evaluations (default: 40)")
    parser.add_argument("--out", metavar="FILE", default=None,
                        help="tuned scenario file (default: ./SCENARIO-tuned.toml)")


def run(args) -> int:
    from spacearm.experiments.tuning import tune_nsmctc, tuned_document
    from spacearm.scenarios import load_scenario
    from spacearm.scenarios.schema import dump_toml

    sc = load_scenario(args.scenario)
    out = Path(args.out) if args.out else Path(f"{sc.name}-tuned.toml")
    if out.suffix != ".toml":
        raise SpacearmError(f"--out: expected a .toml file name, got {str(out)!r}")
    if out.parent and not out.parent.exists():
        raise SpacearmError(f"--out: directory {out.parent} does not exist")
    print(f"tuning NSMCTC on {sc.name} ({args.train}, held-out {args.test}) ...", flush=True)
    res = tune_nsmctc(sc, train=args.train, test=args.test, max_nfev=args.max_nfev)
    print(f"cost (1/2 sum e^2 on {args.train}): before {res.cost_before:.6g}, "
          f"after {res.cost_after:.6g}  ({res.nfev} evaluations; {res.message})")
    print(f"RMSE on {args.train} [rad]: before {_pair(res.rmse_train_before)}, "
          f"after {_pair(res.rmse_train_after)}")
    print(f"RMSE on held-out {args.test} [rad]: before {_pair(res.rmse_test_before)}, "
          f"after {_pair(res.rmse_test_after)}")
    text = dump_toml(tuned_document(sc, res.controller),
                     header=f"Written by 'spacearm tune {args.scenario}': NSMCTC tuned by "
                            f"Levenberg-Marquardt on '{args.train}'.")
    tmp = out.with_name(f".{out.name}.tmp")
    tmp.write_text(text)
    tmp.replace(out)
    load_scenario(out)  # what we wrote must load
    print(f"wrote {out}")
    return 0


def _pair(v) -> str:
    return f"[{v[0]:.4g}, {v[1]:.4g}]"
