"""Simulate one controller on a scenario and write its metrics, time series and plots.

The scenario (a packaged name such as "paper" or "paper-uncertain", or the
path of a TOML file) gives the plant, the controllers' gains, the disturbance,
sensor and actuator; the options below override the controller, the
reference trajectory and the duration.

Files written into --out (all at once, when the run is finished):

  metrics.json     spacearm.metrics.evaluate (RMSE, IAE, convergence time,
                   effort, chattering, Lyapunov summary; per joint, SI units),
                   with the scenario, controller, trajectory, success, message
  timeseries.csv   t, q1..qn, q1_ref..qn_ref, qd1..qdn, qd1_ref..qdn_ref,
                   tau1..taun, e1..en, s1..sn  (SI by joint type: radians, rad/s,
                   N m, seconds; metres, m/s and N for prismatic joints; the
                   unit of every column is in metrics.json, timeseries_units)
  tracking.png     q against q_d per joint (degrees; metres for a prismatic joint)
  error.png        tracking error e = q - q_d per joint (likewise)
  torque.png       applied torque per joint (N m; a prismatic joint's force, N)
  base.png         on a floating base: its position, attitude and the change
                   of the system's linear and angular momentum
                   (spacearm.basemotion); timeseries.csv then ends with the
                   base columns (position, attitude as quaternion and
                   roll-pitch-yaw or the planar angle, rates, momentum
                   Px..Lz) and metrics.json holds base_attitude_peak and the
                   momentum drift

The run is computed and written in windows of 50 000 control samples (bit
for bit the run in one piece): each window's rows go to the CSV as it ends,
and what stays in memory is a copy of at most about 20 000 logged samples for
the figures and the running metrics, in memory flat in the run length (the
torque goes, 8 bytes per joint and logged sample, to an unnamed temporary
file in the stage, read back in chunks for the chattering spectrum).  Before
the run, the RK4 steps (t_final / dt) and that memory are estimated; above
the limits (--max-steps, --max-memory) the command refuses, naming the keys.

Before the run, the gains are checked against the sample time (the
eigenvalues of the sampled loop of the law's linear part): a loop predicted
unstable is a warning line naming the controller, the keys and the remedy
(--strict: an error), and the run's message says so if it diverges.  The
size of timeseries.csv is estimated (an upper bound, 17 bytes a value) and a
run whose files would not fit on the output's filesystem is refused
(--force runs it anyway).

Exit status: 0 when the run completed; 1 when it diverged or a joint left
its safe region (the files are still written, the reason goes to stderr;
when it failed in the very first control sample there is nothing to write),
or when the disk filled or --out became read-only while the files were
written (one line; nothing half-written in --out, the stage removed);
2 on a bad option or scenario file (one line on stderr, nothing written).

Any robot: --robot takes a URDF file or a packaged robot (spacearm robot
info lists them) on a --base (fixed, planar, free); its joint limits and
efforts come from the URDF, the controllers' gains are fitted to the robot
(spacearm.controllers.defaults: from its joint-space inertia at the start,
its efforts and velocity limits and a 5 rad/s target bandwidth; a failed or
saturated run names them and where they came from), and the reference is a
set-point (--setpoint) or a sine (--offset, --amplitude, --period), one
value per joint or one for all, in SI by joint type: radians for a revolute
joint, metres for a prismatic one.  The -deg forms (--setpoint-deg,
--offset-deg, --amplitude-deg) are degrees and apply to revolute joints
only: on a robot with a prismatic joint they are an error naming the joint.
Without a reference option a prismatic joint's reference is 0 m.  A scenario
file with a [robot] table sets everything else.

One start state: a run starts at rest at q = 0 (a floating base at the
origin, at zero momentum), as spacearm.simulate does in Python, unless
--start reference puts the joints on the reference at t = 0 (at its rate).  A
scenario file says where its runs start ([scenario] start, default reference,
where the paper's runs start; or initial_q_deg); --start overrides it.

Examples:
  spacearm simulate --controller nsmctc --out out/nsmctc
  spacearm simulate --controller smc --switching sign --t-final 5
  spacearm simulate --scenario my-arm.toml --trajectory poly
  spacearm simulate --robot servicer_7dof --base free --setpoint-deg 20 --t-final 5
  spacearm simulate --robot arm.urdf --trajectory sine --amplitude-deg 10,20,30
  spacearm simulate --robot slider.urdf --setpoint 0.35,0.52,0.05  # rad, rad, m
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from spacearm import budget, disk
from spacearm.controllers import CONTROLLERS, SWITCHING, canonical
from spacearm.output import add_out_argument
from spacearm.simulation import sample_time
from spacearm.trajectories import TRAJECTORIES
from spacearm.validation import SpacearmError

HELP = "simulate one controller on a scenario; write metrics, time series and plots"

DEFAULT_OUT = "out-simulate"
MAX_T_FINAL = 3600.0  # the scenario schema's bound on [scenario] t_final

ROBOT_DT = 1e-3     # [s] RK4 step and control period of a --robot run
ROBOT_T_FINAL = 10.0
WINDOW = 50_000       # control samples per window of the run (memory: one window's logs)
PLOT_POINTS = 20_000  # at most about this many logged samples kept for the figures


def csv_units(n: int, plant=None) -> dict[str, str]:
    """The unit of each column of :func:`csv_header` by joint type
    (:mod:`spacearm.units`), as ``metrics.json`` gives them (``columns``)."""
    from spacearm import basemotion, units

    kinds = units.joint_kinds(plant, n)
    out = {"t": "s"}
    for name in csv_header(n, plant)[1:]:
        if name in basemotion.UNITS:
            out[name] = basemotion.UNITS[name]
            continue
        body = name.removesuffix("_ref")
        stem, digits = body.rstrip("0123456789"), body[len(body.rstrip("0123456789")):]
        stem += "_ref" if name.endswith("_ref") else ""
        out[name] = units.column_unit(stem, kinds[int(digits) - 1]) if digits else ""
    return out


def csv_header(n: int, plant=None) -> tuple[str, ...]:
    """The time-series columns of an n-joint run; on a floating base (``plant``)
    the base's and the momentum's after them (:func:`spacearm.basemotion.columns`)."""
    from spacearm import basemotion

    j = range(1, n + 1)
    return ("t", *(f"q{i}" for i in j), *(f"q{i}_ref" for i in j), *(f"qd{i}" for i in j),
            *(f"qd{i}_ref" for i in j), *(f"tau{i}" for i in j), *(f"e{i}" for i in j),
            *(f"s{i}" for i in j), *basemotion.columns(plant))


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


def joint_values(text: str) -> list[float]:
    """argparse type: one number, or comma-separated numbers (one per joint)."""
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected a number or comma-separated numbers, got {text!r}") from None
    if not all(math.isfinite(v) and abs(v) <= 1e6 for v in values):
        raise argparse.ArgumentTypeError(f"expected finite numbers of at most 1e6, got {text!r}")
    return values


def frame_number(text: str) -> int:
    """argparse type: a whole number of frames, 1 to 2000."""
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if not 1 <= v <= 2000:
        raise argparse.ArgumentTypeError(f"expected 1 to 2000 frames, got {text!r}")
    return v


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--controller", choices=tuple(CONTROLLERS), default="ctc", type=canonical,
        help="control law: pd, ctc (computed torque), smc (sliding mode), nsmctc "
             "(the paper's neural sliding-mode computed torque); default: %(default)s")
    parser.add_argument(
        "--trajectory", choices=tuple(TRAJECTORIES), default=None,
        help="reference: sine (the paper's), poly (quintic through waypoints), setpoint; "
             "default: the scenario's")
    parser.add_argument(
        "--t-final", type=positive_seconds, default=None, metavar="SECONDS",
        help="duration of the run [s], > 0 and <= 3600; default: the scenario's")
    parser.add_argument(
        "--start", choices=("rest", "reference"), default=None, type=str.lower,
        help="where the run starts: rest (every joint at q = 0, at rest; a floating base "
             "at the origin, at zero momentum) or reference (on the reference at t = 0, "
             "at its rate); default: rest with --robot (as spacearm.simulate), a "
             "scenario's [scenario] start (reference, where the paper's runs start) or "
             "initial_q_deg")
    parser.add_argument(
        "--scenario", default=None, metavar="NAME_OR_PATH",
        help="packaged scenario name (paper, paper-uncertain) or path of a TOML scenario "
             "file; default: paper")
    robot = parser.add_argument_group("any robot (instead of --scenario)")
    robot.add_argument(
        "--robot", default=None, metavar="URDF_OR_NAME",
        help="a URDF or MJCF (.xml) file or a packaged robot; the run uses gains fitted to "
             f"the robot (docs/robots.md), dt = sample time = {ROBOT_DT:g} s, a start at rest "
             "at q = 0 (--start) and a set-point reference")
    robot.add_argument("--base", choices=("file", "fixed", "planar", "free"), default=None,
                       type=str.lower,
                       help="the robot's base (with --robot); default: the base a packaged "
                            "robot is meant for (spacearm robot info NAME: free for the "
                            "servicers, planar for planar_3link); for a file, as it says (a "
                            "floating or planar root joint, an MJCF free joint), else fixed")
    robot.add_argument("--mimic", choices=("independent", "couple"), default=None,
                       help="URDF mimic joints (with --robot): independent joints (default) "
                            "or coupled to the joint they mimic")
    robot.add_argument("--gravity", type=joint_values, default=None, metavar="GX,GY,GZ",
                       help="[m/s^2] world frame (with --robot); default: 0,0,0 (space)")
    ref = parser.add_argument_group(
        "the reference, per joint (one value: every joint), in rad or m by joint type")
    ref.add_argument("--setpoint", type=joint_values, default=None, metavar="Q",
                     help="set-point [rad or m per joint] ([trajectory.setpoint] q)")
    ref.add_argument("--setpoint-deg", type=joint_values, default=None, metavar="Q",
                     help="set-point [deg], revolute joints only ([trajectory.setpoint] q_deg)")
    ref.add_argument("--offset", type=joint_values, default=None, metavar="Q",
                     help="sine offset [rad or m per joint] ([trajectory.sine] offset)")
    ref.add_argument("--offset-deg", type=joint_values, default=None, metavar="Q",
                     help="sine offset [deg], revolute joints only ([trajectory.sine] "
                          "offset_deg)")
    ref.add_argument("--amplitude", type=joint_values, default=None, metavar="A",
                     help="sine amplitude [rad or m per joint] ([trajectory.sine] amplitude)")
    ref.add_argument("--amplitude-deg", type=joint_values, default=None, metavar="A",
                     help="sine amplitude [deg], revolute joints only ([trajectory.sine] "
                          "amplitude_deg)")
    ref.add_argument("--period", type=positive_seconds, default=None, metavar="SECONDS",
                     help="sine period [s] ([trajectory.sine] period)")
    parser.add_argument(
        "--switching", choices=tuple(SWITCHING), default=None,
        help="switching function of the sliding term (smc only): sign, sat, tanh or sin; "
             "default: the scenario's")
    parser.add_argument(
        "--animate", action="store_true",
        help="also write animation.gif: the arm over the run (2-D for planar robots, 3-D "
             "for spatial ones)")
    parser.add_argument(
        "--frames", type=frame_number, default=100, metavar="N",
        help="frames of the animation (1 to 2000); default: %(default)s")
    add_out_argument(parser, DEFAULT_OUT)
    budget.add_arguments(parser)
    sample_time.add_argument(parser)
    disk.add_argument(parser)


def _document(args) -> tuple[dict, str]:
    """The raw scenario document of ``args`` and its source (for messages)."""
    from spacearm.cli import scenario_error
    from spacearm.models.robot import packaged_robots
    from spacearm.scenarios import load_document
    from spacearm.scenarios.schema import ScenarioError, require_scenario_table

    if args.robot is not None:
        if args.scenario is not None:
            raise SpacearmError("--robot: not with --scenario (a scenario file takes a "
                                "[robot] table)")
        if args.gravity is not None and len(args.gravity) != 3:
            raise SpacearmError(f"--gravity: expected three numbers gx,gy,gz, got "
                                f"{len(args.gravity)}")
        robot = {"base": args.base or "file", "gravity": args.gravity or [0.0, 0.0, 0.0]}
        if args.mimic is not None:
            robot["mimic"] = args.mimic
        if args.robot in packaged_robots():
            robot["packaged"] = args.robot
        elif Path(args.robot).is_file():
            robot["urdf"] = str(Path(args.robot).absolute())
        else:
            from spacearm.models.robot import closest_robot

            guess = closest_robot(args.robot)
            raise SpacearmError(f"--robot: {args.robot!r} is neither a packaged robot "
                                f"({', '.join(packaged_robots())}) nor a URDF or MJCF file"
                                + (f"; did you mean {guess!r}?" if guess else ""))
        source = f"--robot {args.robot}"
        name = Path(args.robot).stem
        return {"scenario": {"name": name, "t_final": ROBOT_T_FINAL, "dt": ROBOT_DT,
                             "sample_time": ROBOT_DT, "trajectory": "setpoint",
                             "start": args.start or "rest"},  # spacearm.simulate's default
                "robot": robot}, source
    for opt in ("base", "gravity", "mimic"):
        if getattr(args, opt) not in (None, "fixed"):
            raise SpacearmError(f"--{opt}: applies to --robot only")
    try:
        path, raw = load_document(args.scenario or "paper")
        kind = require_scenario_table(raw, str(path)).get("kind", "tracking")
        if kind != "tracking":
            raise ScenarioError(f"{path}: [scenario] kind is {kind!r}; simulate takes a "
                                "tracking scenario (use 'spacearm mission' for capture "
                                "scenarios)")
    except SpacearmError as exc:
        raise SpacearmError(f"--scenario: {scenario_error(exc)}") from None
    return raw, str(path)


# the reference options: (option's dest, trajectory table, key); an SI key and
# its _deg twin are one value (spacearm.scenarios.resolve_units)
REFERENCE_OPTIONS = (("setpoint", "setpoint", "q"), ("setpoint_deg", "setpoint", "q_deg"),
                     ("offset", "sine", "offset"), ("offset_deg", "sine", "offset_deg"),
                     ("amplitude", "sine", "amplitude"),
                     ("amplitude_deg", "sine", "amplitude_deg"), ("period", "sine", "period"))


def _option(dest: str) -> str:
    return "--" + dest.replace("_", "-")


def _override_reference(raw: dict, args) -> None:
    """The reference options written into the document's trajectory tables
    (an option replaces the file's key and its twin in other units)."""
    for dest in ("setpoint", "offset", "amplitude"):
        if getattr(args, dest) is not None and getattr(args, f"{dest}_deg") is not None:
            raise SpacearmError(f"{_option(dest)}: not with {_option(dest)}-deg (give the "
                                "values in one unit)")
    tables = raw.setdefault("trajectory", {})
    if not isinstance(tables, dict):
        return  # the schema names the bad table
    for opt, table, key in REFERENCE_OPTIONS:
        value = getattr(args, opt)
        if value is None:
            continue
        t = tables.setdefault(table, {})
        if isinstance(t, dict):
            if key != "period":   # the file's value in the other unit goes
                t.pop(key[:-4] if key.endswith("_deg") else f"{key}_deg", None)
            t[key] = value[0] if isinstance(value, list) and len(value) == 1 else value
    if args.trajectory is None:
        if args.setpoint_deg is not None or args.setpoint is not None:
            args.trajectory = "setpoint"
        elif any(getattr(args, o) is not None for o, table, _ in REFERENCE_OPTIONS
                 if table == "sine"):
            args.trajectory = "sine"


def _load(args):
    """The scenario, controller and reference for ``args``; SpacearmError if bad."""
    from spacearm.cli import scenario_error
    from spacearm.scenarios import DegreesOnPrismatic, build_scenario

    raw, source = _document(args)
    _override_reference(raw, args)
    if args.start is not None and args.robot is None:
        table = raw.get("scenario")
        if isinstance(table, dict):
            for key in ("initial_q_deg", "initial_q"):
                if key in table:
                    raise SpacearmError(f"--start: {source} sets [scenario] {key}, its "
                                        "start; edit the file")
            table["start"] = args.start
    opt = "--robot" if args.robot is not None else "--scenario"
    try:
        sc = build_scenario(raw, source)
    except DegreesOnPrismatic as exc:
        given = {(table, key): dest for dest, table, key in REFERENCE_OPTIONS
                 if getattr(args, dest) is not None}
        dest = given.get((exc.table.removeprefix("trajectory."), exc.key))
        if dest is None:
            raise SpacearmError(f"{opt}: {scenario_error(exc)}") from None
        raise SpacearmError(
            f"{_option(dest)}: joint {exc.joint + 1} ({exc.joint_name}) is prismatic and "
            f"{_option(dest)} applies to revolute joints only; give every joint's value in "
            f"SI with {_option(dest.removesuffix('_deg'))} (rad for revolute, m for "
            "prismatic joints)") from None
    except SpacearmError as exc:
        msg = scenario_error(exc)
        raise SpacearmError(msg if msg.startswith("--") else f"{opt}: {msg}") from None
    overrides = {}
    if args.switching is not None:
        if args.controller != "smc":
            raise SpacearmError(
                f"--switching: applies to --controller smc only, not {args.controller}")
        overrides["switching"] = args.switching
    trajectory = args.trajectory or sc.trajectory
    ctrl = sc.controller(args.controller, trajectory=trajectory, **overrides)
    sc.check_start(trajectory)
    t_final = args.t_final if args.t_final is not None else sc.t_final
    if args.t_final is not None:
        from spacearm.scenarios import check_reference
        from spacearm.scenarios.schema import check_timing

        check_timing(sc.source, sc.dt, sc.sample_time, {"--t-final": t_final})
        check_reference(sc.reference(trajectory), t_final, sc.source,
                        f"--t-final with [trajectory.{trajectory}]")
    given = [_option(dest) for dest, table, _ in REFERENCE_OPTIONS
             if table == trajectory and getattr(args, dest) is not None]
    # the reference inside the joint limits, the velocity limits and the efforts
    sc.check_limits(trajectory, t_final, ", ".join(given) if given
                    else f"[trajectory.{trajectory}]")
    keys = ("--t-final, [scenario] " if args.t_final is not None
            else "[scenario] t_final, ") + "dt, sample_time, log_every"
    budget.check(budget.streamed_cost(t_final, sc.dt, sc.sample_time, sc.log_every,
                                      sc.plant.n_joints, WINDOW, PLOT_POINTS, keys,
                                      hf_cutoff=sc.metrics["hf_cutoff"]),
                 sc.source, args.max_steps, args.max_memory)
    if args.animate:
        from spacearm.animation import FRAME_PX

        budget.check(budget.gif_cost(args.frames, *FRAME_PX, keys="--frames"), sc.source,
                     args.max_steps, args.max_memory)
    return sc, ctrl, trajectory, t_final


CSV_CHUNK = 20_000  # rows formatted at a time


def write_rows(fh, result, progress=None, base=None) -> None:
    """``result``'s rows of the time series as CSV into ``fh``, ``CSV_CHUNK``
    rows at a time; ``progress(rows)`` after each chunk.  On a floating base
    the base columns too (``base``: a :class:`spacearm.basemotion.RunningBase`
    that also takes them in)."""
    import numpy as np

    from spacearm import basemotion

    columns = (result.t[:, None], result.q, result.q_ref, result.qd, result.qd_ref,
               result.tau)
    n = result.q.shape[1]
    for a in range(0, result.t.size, CSV_CHUNK):
        rows = slice(a, a + CSV_CHUNK)
        e = result.q[rows] - result.q_ref[rows]
        s = np.column_stack([result.internals[f"s{j + 1}"][rows] for j in range(n)])
        extra = []
        if basemotion.floating(result.plant):
            b = basemotion.rows(result.plant, result.x[rows])
            if base is not None:
                base.add(result.x[rows], b)
            extra = [b]
        data = np.hstack([c[rows] for c in columns] + [e, s] + extra)
        np.savetxt(fh, data, delimiter=",", fmt="%.10g")
        if progress is not None:
            progress(data.shape[0])


def write_timeseries(path: Path, result, progress=None) -> None:
    """The time series of ``result`` as CSV (header and :func:`write_rows`)."""
    with open(path, "w", encoding="utf-8") as fh:
        fh.write(",".join(csv_header(result.q.shape[1], result.plant)) + "\n")
        write_rows(fh, result, progress)


class Decimated:
    """Every ``stride``-th logged sample of a run fed window by window, and its
    last one: the copy the figures and the animation are drawn from."""

    FIELDS = ("t", "q", "qd", "tau", "q_ref", "qd_ref", "qdd_ref", "x")

    def __init__(self, stride: int):
        self.stride = max(1, int(stride))
        self.parts: list[dict] = []
        self.seen = 0
        self.last = None

    def add(self, w) -> None:
        first = (-self.seen) % self.stride
        keep = slice(first, None, self.stride)
        if w.t[keep].size:  # a window with no kept sample adds nothing (not even a part)
            part = {f: getattr(w, f)[keep].copy() for f in self.FIELDS}
            part["internals"] = {k: v[keep].copy() for k, v in w.internals.items()}
            self.parts.append(part)
        self.seen += w.t.size
        if w.t.size:
            self.last = (w, w.t.size - 1, (w.t.size - 1 - first) % self.stride != 0)

    def result(self):
        """A SimResult of the kept samples (the run's last window's other fields)."""
        import dataclasses

        import numpy as np

        w, i, extra = self.last
        parts = self.parts + ([{**{f: getattr(w, f)[i:i + 1] for f in self.FIELDS},
                                "internals": {k: v[i:i + 1] for k, v in w.internals.items()}}]
                              if extra else [])
        joined = {f: np.concatenate([p[f] for p in parts]) for f in self.FIELDS}
        internals = {k: np.concatenate([p["internals"][k] for p in parts])
                     for k in w.internals}
        return dataclasses.replace(w, internals=internals, **joined)


def _warn_velocity(sc, peak_rate) -> None:
    """The URDF's velocity limits are not enforced in the run (the reference is
    checked against them before it): a warning line per joint that went beyond."""
    from spacearm import units

    tree = sc.plant.tree
    ju = units.joint_units(sc.plant, sc.plant.n_joints)
    for j, name in enumerate(sc.plant.joint_names):
        vmax = float(tree.velocity[j])
        if peak_rate[j] > vmax:
            unit = ju[j].rate
            sys.stderr.write(
                f"spacearm simulate: warning: joint {j + 1} ({name}) reached "
                f"{peak_rate[j]:.4g} {unit}, beyond its velocity limit {vmax:g} {unit} (the "
                "URDF's <limit velocity>: checked on the reference before the run, not "
                "enforced in it)\n")


def _compile_ahead(args) -> None:
    """A robot on a free base runs on the spatial tree: start compiling its
    plant step (the RK4 of the ABA, the longest part of a first run) in a
    forked copy now, beside the loading and the checks of the robot, which
    compile too (:func:`spacearm.simulation.kernel.compile_ahead`)."""
    if args.robot is None:
        return
    from spacearm.models.robot import intended_bases, packaged_robots

    base = args.base or (intended_bases(args.robot)[0] if args.robot in packaged_robots()
                         else None)
    if base == "free":
        from spacearm.models.backends import tree
        from spacearm.simulation import kernel

        kernel.compile_ahead(tree.SPATIAL)


def run(args) -> int:
    import numpy as np

    from spacearm.output import check_out_dir

    files = FILES + (("animation.gif",) if args.animate else ())
    out = check_out_dir(args.out, files)
    _compile_ahead(args)
    sc, ctrl, trajectory, t_final = _load(args)
    from spacearm import basemotion, units

    base = basemotion.RunningBase(sc.plant) if basemotion.floating(sc.plant) else None
    if base is not None:   # the base's pose and the momentum
        files = files + ("base.png",)
        out = check_out_dir(args.out, files)
    metrics_keys = ("--t-final, [scenario] " if args.t_final is not None
                    else "[scenario] t_final, ") + "sample_time, log_every"
    from spacearm.metrics import check_logged

    check_logged(t_final, sc.sample_time, sc.log_every, f"{sc.source}: {metrics_keys}")
    checked = sample_time.warn(sc, [args.controller], args.strict, "spacearm simulate",
                               trajectory, t_final, {args.controller: ctrl})
    logged, n = int(budget.run_cost(t_final, sc.dt, sc.sample_time, sc.log_every).logged), \
        sc.plant.n_joints
    disk.check_room(out, disk.csv_bytes(logged, n, len(basemotion.columns(sc.plant))),
                    "timeseries.csv", args.force,
                    keys=("--t-final, " if args.t_final is not None else "[scenario] t_final, ")
                    + "[scenario] log_every", spill=8 * n * logged)

    from spacearm import plots
    from spacearm.metrics import RunningMetrics
    from spacearm.output import staged_output, write_json
    from spacearm.progress import bar
    from spacearm.scenarios import run_windows

    cost = budget.run_cost(t_final, sc.dt, sc.sample_time, sc.log_every)
    n_sub = max(round(sc.sample_time / sc.dt), 1)
    label = args.controller.upper()
    # the run in windows: each window's rows go to the CSV in the stage as
    # it ends; what stays in memory is a decimated copy for the figures and
    # the running metrics.  One unit per RK4 step, and per logged sample for
    # the figures.
    with bar(cost.steps + cost.logged, "simulate", "step") as progress:
        windows = run_windows(sc, ctrl, trajectory=trajectory, t_final=t_final, window=WINDOW)
        first = next(windows)
        if first.t.size == 0:  # failed in the first control sample: nothing to write
            why = sample_time.predicted(first.message, checked.get(args.controller))
            sys.stderr.write(f"spacearm simulate: {label} on {sc.source}: "
                             f"{why}, in the first control sample (nothing "
                             f"written to {out}); "
                             f"{sc.gains_note(args.controller, ctrl, trajectory)}\n")
            return 1
        kept = Decimated(math.ceil(cost.logged / PLOT_POINTS))
        with staged_output(out, files) as stage:
            # the running metrics spill the torque to an unnamed file in the stage
            with RunningMetrics(int(cost.logged), band=sc.metrics["band"],
                                hf_cutoff=sc.metrics["hf_cutoff"], spill_dir=stage) as acc, \
                    open(stage / "timeseries.csv", "w", encoding="utf-8") as fh:
                fh.write(",".join(csv_header(first.q.shape[1], sc.plant)) + "\n")
                w = first
                peak_rate = np.zeros(first.q.shape[1])
                while w is not None:
                    if w.t.size:
                        np.maximum(peak_rate, np.abs(w.qd).max(axis=0), out=peak_rate)
                    acc.add(w)
                    kept.add(w)
                    write_rows(fh, w, base=base)
                    progress.update(w.t.size * sc.log_every * n_sub)
                    w = next(windows, None)
                metrics = {
                    "scenario": sc.name, "scenario_source": sc.source,
                    "controller": args.controller, "trajectory": trajectory,
                    "t_final_requested": t_final, "sample_time": sc.sample_time, "dt": sc.dt,
                    **acc.metrics(),
                    **(base.metrics() if base is not None else {}),
                    # the unit of each column of timeseries.csv, by joint type
                    "timeseries_units": csv_units(first.q.shape[1], sc.plant),
                }
            result = kept.result()
            if args.controller == "smc":
                metrics["switching"] = ctrl.switching
            write_json(stage / "metrics.json", metrics)
            for name, plot in (("tracking", plots.plot_tracking), ("error", plots.plot_error),
                               ("torque", plots.plot_torque)):
                plots.save(plot(result, [label]), stage / f"{name}.png")
                progress.update(cost.logged / 3)
            if base is not None:
                plots.save(basemotion.plot_base(result, label), stage / "base.png")
            if args.animate:
                from spacearm.animation import animate_run

                animate_run(result, stage / "animation.gif", frames=args.frames, label=label)

    _warn_velocity(sc, peak_rate)
    note = sc.gains_note(args.controller, ctrl, trajectory)
    tmax = np.broadcast_to(np.asarray(sc.actuator.tau_max, float), (result.q.shape[1],))
    peak = np.asarray([math.nan if v is None else v
                       for v in metrics.get("peak_torque") or []], float)
    saturated = [j for j in range(peak.size) if np.isfinite(tmax[j])
                 and peak[j] >= tmax[j] * (1 - 1e-9)]
    if saturated and result.success:
        sys.stderr.write(f"spacearm simulate: warning: joint{'s' if len(saturated) > 1 else ''} "
                         f"{', '.join(str(j + 1) for j in saturated)} saturated at "
                         f"[actuator] tau_max; {note}\n")
    rmse = metrics.get("rmse") or [math.nan] * result.q.shape[1]
    print(f"{sc.name}: {label} on the {trajectory} reference, {result.t[-1] - result.t[0]:g} s "
          f"({'completed' if result.success else 'FAILED'})")
    kinds = units.joint_kinds(sc.plant, result.q.shape[1])
    print("RMSE  " + "   ".join(f"joint {j + 1}: {units.position(v, kinds[j], deg=False)}"
                                for j, v in enumerate(rmse)))
    print(f"wrote {', '.join(files)} to {out}")
    if not result.success:
        why = sample_time.predicted(result.message, checked.get(args.controller))
        sys.stderr.write(f"spacearm simulate: {why} (outputs written to {out}); "
                         f"{note}\n")
        return 1
    return 0
