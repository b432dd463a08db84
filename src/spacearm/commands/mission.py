"""Fly the debris-capture mission: approach a tumbling object, grasp it, stow it.

The scenario (the packaged "capture" or "capture-faults", or the path of a
capture TOML file, [scenario] kind = "capture") gives the free-floating
chaser, the debris (mass, inertia, spin, drift, grasp point on its rim), the
capture time t_c, the stow pose, the faults (sensor noise and delay, loss of
actuator effectiveness, a sweep of debris masses), the joint safe region and
torque limits, and the controllers' gains.

For each controller: the approach reference is planned once (end-effector
path meeting the grasp point with matching velocity at t_c, turned into
joint references through the generalized Jacobian, base recoil included;
an unreachable target or a reference leaving the safe region is an error
before anything is simulated); the free-floating chaser tracks it to t_c;
the debris is attached (momentum conserved); the combined plant, whose
debris the controllers do not know (they keep the GIM model of the chaser
alone), is driven to the stow pose.  A joint leaving its safe region, or
with on_limit = "fail" a torque at its limit, fails that controller's run,
naming the time and the joint.

Files written into --out (all at once, when everything is finished):

  metrics.json    per controller: capture position/velocity error, impact
                  (momentum before/after), base attitude excursion, RMSE and
                  settling time after capture, peak torques, joint-limit
                  margins; the plan; the mass sweep; runtimes (SI units,
                  angles in degrees where the key says _deg)
  report.html     self-contained report: comparison table, animation, plots,
                  impact, sweep, the scenario as run, what is (not) modelled
  capture.gif     animation of base, arm and debris (one controller)
  joints.png errors.png capture.png torques.png base.png [sweep.png]
  scenario.toml   the scenario as run (every key, defaults filled in)

Before any run, the RK4 steps and the memory of the runs (approach, stow,
mass sweep) and of the GIF ([animation] frames, px_per_m) are estimated;
above the limits (--max-steps, --max-memory) the command refuses, naming the
keys.

Exit status: 0 when every controller completed the mission; 1 when one of
them failed (the files are still written; the reasons go to stderr); 2 on a
bad option, scenario file or unplannable approach (one line on stderr,
nothing written).

Examples:
  spacearm mission capture
  spacearm mission capture --out results/capture --controller nsmctc
  spacearm mission capture-faults --controller ctc,nsmctc
  spacearm mission my-capture.toml
  spacearm mission capture-3d --out results/capture-3d

A scenario of [scenario] kind = "capture-3d" (the packaged capture-3d and
capture-3d-flip) is the 3-D capture (docs/mission.md section 10.7): the
pose sensor and the MEKF, the approach re-planned from the estimate, the
grasp through contact, the hold and the arm's detumbling; it writes
metrics.json (success and its reason, peak contact force and impulse, the
servicer's attitude excursion, joint-limit margins, final relative rates,
energy, momentum, the grasp point predicted beside the truth),
contact.png rates.png base.png torques.png momentum.png, capture.gif
(base, arm, target and fixture, the estimated pose as a ghost; [animation]
frames, fps; frames = 0 writes none) and report.html.
Its --controller choices are damping (the scenario's [detumble] joint
damping, the default), ctc, smc, nsmctc, pd (joint space, from the lock on)
and impedance (Cartesian, the compliant capture from closure); with several,
metrics.json holds {"controllers": {NAME: metrics}}, each controller's plots
and GIF are NAME-contact.png ... NAME-capture.gif, compare-rates.png and
compare-base.png put them on one axis, and report.html compares them:

  spacearm mission capture-3d --controller ctc,smc,nsmctc,impedance
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from spacearm import budget
from spacearm.controllers import CONTROLLERS
from spacearm.output import add_out_argument
from spacearm.scenarios.schema import show
from spacearm.simulation import sample_time
from spacearm.validation import SpacearmError

HELP = "fly the debris-capture mission (approach, grasp, stow); compare controllers"

DEFAULT_CONTROLLERS = ("ctc", "smc", "nsmctc")
DEFAULT_OUT = "results-mission"
FILES_3D = ("metrics.json", "contact.png", "rates.png", "base.png", "torques.png",
            "momentum.png", "capture.gif", "report.html", "compare-rates.png",
            "compare-base.png")
FILES = ("metrics.json", "report.html", "capture.gif", "scenario.toml", "joints.png",
         "errors.png", "capture.png", "torques.png", "base.png", "sweep.png")
MAX_GIF_SIDE = 2 ** 15  # pixels per side of the animation (Agg draws below 2**16)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "scenario", nargs="?", default="capture", metavar="SCENARIO",
        help="packaged capture scenario (capture, capture-faults, capture-3d, "
             "capture-3d-flip) or path of a capture TOML file; default: %(default)s")
    parser.add_argument(
        "--controller", action="append", default=None, metavar="NAME[,NAME...]",
        help="controller(s) to fly, repeatable or comma-separated: pd, ctc, smc, nsmctc; "
             "default: ctc,smc,nsmctc (a capture-3d scenario: damping, ctc, smc, nsmctc, pd, "
             "impedance; default: damping)")
    add_out_argument(parser, DEFAULT_OUT)
    budget.add_arguments(parser)
    sample_time.add_argument(parser)


def _reach(sc) -> float:
    """The chaser's extent from its base's centre at q0: the base to its first
    joint, then the links of the gripper's chain [m]."""
    from spacearm.mission.planning import chain_to

    m = sc.model
    q = m.start_state(sc.q0)[:m.nq]
    points = np.array([m.frame_pose(q, link)[:3, 3] for link in
                       (m.link_names[0], *chain_to(m, sc.gripper), sc.gripper)])
    return float(np.sum(np.linalg.norm(np.diff(points, axis=0), axis=1)))


def check_budget(sc, n_controllers: int, max_steps: int, max_memory: int) -> budget.Cost:
    """The runs (approach, stow and hold, the mass sweep's stows per controller)
    and the GIF, refused above the limits naming the keys."""
    import math

    src = sc.source
    approach = budget.run_cost(sc.t_capture, sc.dt, sc.sample_time)
    stow = budget.run_cost(sc.stow_duration + sc.hold, sc.dt, sc.sample_time)
    one = approach + stow.times(1 + len(sc.mass_sweep), 1)
    one = one.named("[scenario] dt, sample_time, [approach] t_capture, [stow] duration, hold"
                    + (", [debris] mass_sweep" if sc.mass_sweep else ""),
                    "use a larger sample_time, shorter phases or fewer swept masses")
    runs = budget.check(one.times(n_controllers), src, max_steps, max_memory)
    # the scene holds at least the arm's reach (a plannable grasp point lies
    # within it), the debris and its drift: a lower bound, so that only what is
    # surely too large is refused here; gif_check measures the frames exactly
    # once the runs are done, before drawing any
    d = sc.debris
    t_end = sc.t_capture + sc.stow_duration + sc.hold
    side = (_reach(sc) + 2.0 * d.radius
            + math.hypot(*d.velocity) * t_end + 0.5) * sc.animation["px_per_m"]
    if side > MAX_GIF_SIDE:
        raise SpacearmError(f"{src}: [animation] px_per_m (and the scene's size: [arm] l, "
                            f"[debris] velocity): the animation would be at least "
                            f"{side:.3g} pixels wide, above {MAX_GIF_SIDE}; lower px_per_m")
    gif = budget.check(budget.gif_cost(sc.animation["frames"], side, side), src, max_steps,
                       max_memory)
    total = (runs + gif).named("the runs and [animation] frames, px_per_m together",
                               "use fewer frames or a larger sample_time")
    return budget.check(total, src, max_steps, max_memory)


def check_budget_3d(sc, max_steps: int, max_memory: int,
                    names=("damping",)) -> budget.Cost:
    """A 3-D capture's steps and memory, before anything runs, for the
    controllers ``names`` (:func:`spacearm.mission.compare3d.fly_controllers`):
    the approach (``[scenario] approach_step``) and the contact and hold
    (``dt``, 4 stages a step) once per flight (the damping and the joint laws
    share one, the impedance flies its own), the locked detumbling
    (``[detumble] step``; a registered law's plant at ``laws3d.SUBSTEPS``
    steps a period) once per controller, the filter's estimates (a 12 x 12
    covariance each) and the GIF (one at a time); refused above the limits
    naming the keys."""
    import math

    from spacearm.mission import laws3d

    s, det, src = sc.settings, sc.detumble, sc.source
    tc = sc.t_capture
    t0 = tc - s["grasp_lead"]
    grasp = s["grasp_lead"] + min(s["hold"], det["lock_after"])
    locked = max(s["hold"] - det["lock_after"], 0.0)
    flights = int(any(n != "impedance" for n in names)) + int("impedance" in names)
    flown = flights * sum(math.ceil(d / h) for d, h in ((t0, s["approach_step"]),
                                                         (grasp, s["dt"])))
    rows = math.ceil(locked / det["step"])
    logged = flown + len(names) * rows
    steps = flown + sum(rows * (1 if n == laws3d.DEFAULT else laws3d.SUBSTEPS) for n in names)
    estimates = math.ceil(tc * sc.sensor.rate_hz) + 1
    several = ", --controller" if len(names) > 1 else ""
    cost = budget.Cost(steps=float(steps), logged=float(logged),
                       memory=float(logged * budget.BYTES_PER_LOGGED
                                    + flights * estimates * 2048),
                       keys="[approach] t_capture, [scenario] approach_step, dt, grasp_lead, "
                            "hold, [detumble] step, lock_after" + several,
                       remedy="use larger steps or a shorter hold"
                              + (" or fewer controllers" if several else ""),
                       step_remedy="use larger steps ([scenario] approach_step, dt, "
                                   "[detumble] step) or a shorter hold"
                                   + (" or fewer controllers" if several else ""))
    runs = budget.check(cost, src, max_steps, max_memory)
    if not sc.animation["frames"]:
        return runs
    from spacearm.mission.animation3d import FRAME_PX

    gif = budget.check(budget.gif_cost(sc.animation["frames"], *FRAME_PX,
                                       keys="[animation] frames"), src, max_steps, max_memory)
    total = (runs + gif).named("the run and [animation] frames together",
                               "use fewer frames, larger steps or a shorter hold")
    return budget.check(total, src, max_steps, max_memory)


def _controllers(values, allowed=None, default=DEFAULT_CONTROLLERS) -> list[str]:
    allowed = tuple(CONTROLLERS) if allowed is None else tuple(allowed)
    if not values:
        return list(default)
    names: list[str] = []
    for v in values:
        for name in (s.strip().lower() for s in v.split(",")):
            if not name:
                continue
            if name not in allowed:
                raise SpacearmError(f"--controller: expected one of "
                                    f"{', '.join(allowed)}, got {show(name)}")
            if name not in names:
                names.append(name)
    if not names:
        raise SpacearmError("--controller: expected at least one controller name")
    return names


def run(args) -> int:
    t_start = time.perf_counter()
    from spacearm.mission import laws3d

    names = _controllers(args.controller, allowed=(*CONTROLLERS, laws3d.DEFAULT))

    from spacearm.output import check_out_dir

    out = check_out_dir(args.out, FILES + FILES_3D)

    from spacearm.cli import scenario_error
    from spacearm.mission import load_capture
    from spacearm.mission.capture3d import build_capture_3d, is_capture_3d
    from spacearm.scenarios import load_document

    try:
        path, raw = load_document(args.scenario)
        if is_capture_3d(raw):
            sc3 = build_capture_3d(raw, str(path))
        else:
            sc = load_capture(args.scenario)
    except SpacearmError as exc:
        raise SpacearmError(f"SCENARIO: {scenario_error(exc)}") from None
    if is_capture_3d(raw):
        names = _controllers(args.controller, (laws3d.DEFAULT, *laws3d.LAWS),
                             (laws3d.DEFAULT,))
        return _fly_3d(sc3, out, t_start, names, args)
    names = _controllers(args.controller)
    check_budget(sc, len(names), args.max_steps, args.max_memory)
    checked = sample_time.warn(sc, names, args.strict, "spacearm mission")
    from spacearm.progress import bar

    with bar(len(names) + 3, "mission", "step") as progress:
        return _fly(args, sc, names, out, t_start, progress, checked)


def _fly(args, sc, names, out, t_start, progress, checked=None) -> int:
    def say(line: str) -> None:
        progress.say(line)
        progress.update()

    say(f"{sc.name}: {', '.join(n.upper() for n in names)}; capture at t_c = "
        f"{sc.t_capture:g} s, stow {sc.stow_duration:g} s + hold {sc.hold:g} s"
        + (f", mass sweep {list(sc.mass_sweep)} kg" if sc.mass_sweep else ""))
    from spacearm.mission import fly_all

    mission = fly_all(sc, names, progress=say)

    from spacearm.mission.figures import animate, save_plots
    from spacearm.mission.report import write_report
    from spacearm.output import staged_output, write_json

    anim = sc.animation
    who = anim["controller"] if anim["controller"] in mission.runs else names[0]
    from spacearm.mission.figures import gif_size

    w, h = gif_size(mission, who, anim["frames"], anim["px_per_m"])
    if max(w, h) > MAX_GIF_SIDE:
        raise SpacearmError(f"{sc.source}: [animation] px_per_m: the animation is {w} x {h} "
                            f"pixels, above {MAX_GIF_SIDE} per side; lower px_per_m")
    budget.check(budget.gif_cost(anim["frames"], w, h), sc.source, args.max_steps,
                 args.max_memory)
    toml = sc.to_toml(f"Scenario {sc.name} as run by 'spacearm mission' (source: {sc.source})")
    with staged_output(out, FILES) as stage:
        t0 = time.perf_counter()
        images = save_plots(mission, stage)
        gif = animate(mission, who, stage / "capture.gif", frames=anim["frames"],
                      px_per_m=anim["px_per_m"], fps=anim["fps"])
        mission.runtime["figures"] = time.perf_counter() - t0
        (stage / "scenario.toml").write_text(toml)
        mission.runtime["total"] = time.perf_counter() - t_start
        write_report(mission, stage / "report.html", images, gif, toml)
        write_json(stage / "metrics.json", mission.metrics())
        files = sorted(p.name for p in stage.iterdir())
    say(f"wrote {', '.join(files)} to {out} ({time.perf_counter() - t_start:.1f} s)")
    failed = [r for r in mission.runs.values() if not r.success]
    for r in failed:
        why = sample_time.predicted(r.message, (checked or {}).get(r.name))
        sys.stderr.write(f"spacearm mission: {r.name}: {why}\n")
    return 1 if failed else 0


def _fly_3d(sc, out, t_start, names=("damping",), args=None) -> int:
    """A 3-D capture (``[scenario] kind = "capture-3d"``): sensor, MEKF,
    re-planned approach, grasp through contact, hold and detumble, once per
    controller of ``names``, after the budget check (``args.max_steps``,
    ``args.max_memory``; none without ``args``); writes metrics.json, the
    plots, capture.gif (``[animation] frames``, 0: none) and report.html.
    Exit 0 when every controller held, 1 otherwise (the reasons on stderr)."""
    from spacearm.mission.animation3d import animate_3d
    from spacearm.mission.capture3d import save_plots_3d
    from spacearm.mission.compare3d import fly_controllers
    from spacearm.mission.planning import PlanningError
    from spacearm.mission.report3d import save_compare_plots, write_report_3d
    from spacearm.output import staged_output, write_json

    def say(line):
        sys.stderr.write(f"spacearm mission: {line}\n")

    if args is not None:
        check_budget_3d(sc, args.max_steps, args.max_memory, tuple(names))
    try:
        runs = fly_controllers(sc, list(names), progress=say)
    except PlanningError as exc:
        raise SpacearmError(f"{sc.source}: [approach] {exc}") from None
    several = len(runs) > 1
    prefix = {name: f"{name}-" if several else "" for name in runs}
    metrics = {name: run.metrics() for name, run in runs.items()}
    anim = sc.animation
    with staged_output(out, FILES_3D) as stage:
        for i, (name, run) in enumerate(runs.items()):
            save_plots_3d(run, stage, prefix[name], rates=i == 0)
            if anim["frames"]:
                t0 = time.perf_counter()
                animate_3d(run, stage / f"{prefix[name]}capture.gif", frames=anim["frames"],
                           fps=anim["fps"])
                metrics[name]["runtime_s"]["gif"] = time.perf_counter() - t0
        if several:
            save_compare_plots(runs, stage)
        total = time.perf_counter() - t_start
        for m in metrics.values():
            m["runtime_s"]["total"] = total
        doc = ({"scenario": sc.name, "controllers": metrics} if several
               else next(iter(metrics.values())))
        write_json(stage / "metrics.json", doc)
        write_report_3d(runs, stage / "report.html", stage, prefix)
        files = sorted(p.name for p in stage.iterdir())
    failed = [name for name, m in metrics.items() if not m["success"]]
    outcome = ", ".join(f"{n}: {m['reason']}" for n, m in metrics.items())
    say(f"{outcome}; wrote {', '.join(files)} to {out} "
        f"({time.perf_counter() - t_start:.1f} s)")
    for name in failed:
        sys.stderr.write(f"spacearm mission: {name}: {metrics[name]['reason']}\n")
    return 1 if failed else 0
