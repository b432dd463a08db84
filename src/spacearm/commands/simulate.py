"""Simulate one controller on a scenario and write its metrics, time series and plots.

The scenario (a packaged name such as "paper" or "paper-uncertain", or the
path of a TOML file) gives the plant, the controllers' gains, the disturbance,
sensor and actuator; the options below override the controller, the
reference trajectory and the duration.

Files written into --out (all at once, when the run is finished):

  metrics.json     spacearm.metrics.evaluate (RMSE, IAE, convergence time,
                   effort, chattering, Lyapunov summary; per joint, SI units),
                   with the scenario, controller, trajectory, success, message
  timeseries.csv   t, q1, q2, q1_ref, q2_ref, qd1, qd2, qd1_ref, qd2_ref,
                   tau1, tau2, e1, e2, s1, s2  (radians, rad/s, N m, seconds)
  tracking.png     q against q_d per joint (degrees)
  error.png        tracking error e = q - q_d per joint (degrees)
  torque.png       applied torque per joint (N m)

Before the run, the RK4 steps (t_final / dt) and the memory of the logs
(t_final / (sample_time * log_every) samples) are estimated; above the limits
(--max-steps, --max-memory) the command refuses, naming the keys.

Exit status: 0 when the run completed; 1 when it diverged or a joint left
its safe region (the files are still written, the reason goes to stderr;
when it failed in the very first control sample there is nothing to write);
2 on a bad option or scenario file (one line on stderr, nothing written).

Examples:
  spacearm simulate --controller nsmctc --out out/nsmctc
  spacearm simulate --controller smc --switching sign --t-final 5
  spacearm simulate --scenario my-arm.toml --trajectory poly
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from spacearm import budget
from spacearm.controllers import CONTROLLERS
from spacearm.output import add_out_argument
from spacearm.validation import SpacearmError

HELP = "simulate one controller on a scenario; write metrics, time series and plots"

TRAJECTORY_NAMES = ("sine", "poly", "setpoint")
SWITCHING_NAMES = ("sign", "sat", "tanh", "sin")
DEFAULT_OUT = "out-simulate"
MAX_T_FINAL = 3600.0  # the scenario schema's bound on [scenario] t_final

CSV_HEADER = ("t", "q1", "q2", "q1_ref", "q2_ref", "qd1", "qd2", "qd1_ref", "qd2_ref",
              "tau1", "tau2", "e1", "e2", "s1", "s2")
FILES = ("metrics.json", "timeseries.csv", "tracking.png", "error.png", "torque.png")


def positive_seconds(text: str) -> float:
    """argparse type: a finite number of seconds > 0 (at most one hour)."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of seconds, got {text!r}") from None
    if not math.isfinite(v) or v <= 0:
        raise argparse.ArgumentTypeError(f"expected a finite number > 0, got {text!r}")
    if v > MAX_T_FINAL:
        raise argparse.ArgumentTypeError(f"expected at most {MAX_T_FINAL:g} s, got {text!r}")
    return v


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--controller", choices=tuple(CONTROLLERS), default="ctc",
        help="control law: pd, ctc (computed torque), smc (sliding mode), nsmctc "
             "(the paper's neural sliding-mode computed torque); default: %(default)s")
    parser.add_argument(
        "--trajectory", choices=TRAJECTORY_NAMES, default=None,
        help="reference: sine (the paper's), poly (quintic through waypoints), setpoint; "
             "default: the scenario's")
    parser.add_argument(
        "--t-final", type=positive_seconds, default=None, metavar="SECONDS",
        help="duration of the run [s], > 0 and <= 3600; default: the scenario's")
    parser.add_argument(
        "--scenario", default="paper", metavar="NAME_OR_PATH",
        help="packaged scenario name (paper, paper-uncertain) or path of a TOML scenario "
             "file; default: %(default)s")
    parser.add_argument(
        "--switching", choices=SWITCHING_NAMES, default=None,
        help="switching function of the sliding term (smc only): sign, sat, tanh or sin; "
             "default: the scenario's")
    add_out_argument(parser, DEFAULT_OUT)
    budget.add_arguments(parser)


def _load(args):
    """The scenario, controller and reference for ``args``; SpacearmError if bad."""
    from spacearm.cli import scenario_error
    from spacearm.scenarios import load_scenario

    try:
        sc = load_scenario(args.scenario)
    except SpacearmError as exc:
        raise SpacearmError(f"--scenario: {scenario_error(exc)}") from None
    overrides = {}
    if args.switching is not None:
        if args.controller != "smc":
            raise SpacearmError(
                f"--switching: applies to --controller smc only, not {args.controller}")
        overrides["switching"] = args.switching
    ctrl = sc.controller(args.controller, **overrides)
    trajectory = args.trajectory or sc.trajectory
    sc.check_start(trajectory)
    t_final = args.t_final if args.t_final is not None else sc.t_final
    if args.t_final is not None:
        from spacearm.scenarios import check_reference
        from spacearm.scenarios.schema import check_timing

        check_timing(sc.source, sc.dt, sc.sample_time, {"--t-final": t_final})
        check_reference(sc.reference(trajectory), t_final, sc.source,
                        f"--t-final with [trajectory.{trajectory}]")
    keys = ("--t-final, [scenario] " if args.t_final is not None
            else "[scenario] t_final, ") + "dt, sample_time, log_every"
    budget.check(budget.run_cost(t_final, sc.dt, sc.sample_time, sc.log_every, keys),
                 sc.source, args.max_steps, args.max_memory)
    return sc, ctrl, trajectory, t_final


CSV_CHUNK = 20_000  # rows formatted at a time


def write_timeseries(path: Path, result, progress=None) -> None:
    """The time series as CSV, written ``CSV_CHUNK`` rows at a time (no copy
    of the whole run in memory); ``progress(rows)`` after each chunk."""
    import numpy as np

    columns = (result.t[:, None], result.q, result.q_ref, result.qd, result.qd_ref,
               result.tau)
    with open(path, "w", encoding="utf-8") as fh:
        fh.write(",".join(CSV_HEADER) + "\n")
        for a in range(0, result.t.size, CSV_CHUNK):
            rows = slice(a, a + CSV_CHUNK)
            e = result.q[rows] - result.q_ref[rows]
            s = np.column_stack([result.internals["s1"][rows], result.internals["s2"][rows]])
            data = np.hstack([c[rows] for c in columns] + [e, s])
            np.savetxt(fh, data, delimiter=",", fmt="%.10g")
            if progress is not None:
                progress(data.shape[0])


def run(args) -> int:
    from spacearm.output import check_out_dir

    out = check_out_dir(args.out, FILES)
    sc, ctrl, trajectory, t_final = _load(args)

    from spacearm import plots
    from spacearm.metrics import evaluate
    from spacearm.output import staged_output, write_json
    from spacearm.progress import bar
    from spacearm.scenarios import run as run_scenario

    cost = budget.run_cost(t_final, sc.dt, sc.sample_time, sc.log_every)
    # one unit per RK4 step for the run, per logged sample for metrics, CSV, plots
    with bar(cost.steps + 3 * cost.logged, "simulate", "step") as progress:
        result = run_scenario(sc, ctrl, trajectory=trajectory, t_final=t_final)
        progress.update(cost.steps)
        if result.t.size == 0:  # failed in the first control sample: nothing to write
            sys.stderr.write(f"spacearm simulate: {args.controller.upper()} on {sc.source}: "
                             f"{result.message}, in the first control sample (nothing "
                             f"written to {out})\n")
            return 1
        metrics = {
            "scenario": sc.name, "scenario_source": sc.source, "controller": args.controller,
            "trajectory": trajectory, "t_final_requested": t_final,
            "sample_time": sc.sample_time, "dt": sc.dt,
            **evaluate(result, band=sc.metrics["band"], hf_cutoff=sc.metrics["hf_cutoff"]),
        }
        if args.controller == "smc":
            metrics["switching"] = ctrl.switching
        progress.update(cost.logged)

        label = args.controller.upper()
        with staged_output(out, FILES) as stage:
            write_json(stage / "metrics.json", metrics)
            write_timeseries(stage / "timeseries.csv", result, progress.update)
            for name, plot in (("tracking", plots.plot_tracking), ("error", plots.plot_error),
                               ("torque", plots.plot_torque)):
                plots.save(plot(result, [label]), stage / f"{name}.png")
                progress.update(cost.logged / 3)

    rmse = metrics.get("rmse") or [math.nan, math.nan]
    print(f"{sc.name}: {label} on the {trajectory} reference, {result.t[-1] - result.t[0]:g} s "
          f"({'completed' if result.success else 'FAILED'})")
    print("RMSE  " + "   ".join(
        f"joint {j + 1}: {v:.4g} rad ({math.degrees(v):.4g} deg)" for j, v in enumerate(rmse)))
    print(f"wrote {', '.join(FILES)} to {out}")
    if not result.success:
        sys.stderr.write(f"spacearm simulate: {result.message} (outputs written to {out})\n")
        return 1
    return 0
