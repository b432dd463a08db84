"""The 3-D capture flown once per controller (``spacearm mission capture-3d
--controller ...``), sharing what the controllers share.

The joint laws (:data:`laws3d.JOINT_LAWS`) change the run from the lock on
only: they share one flight to the lock (the damping's) and each flies its
own locked phase; the impedance acts from closure and flies its own grasp from the same
approach (estimation, plan and approach flight: seeded, and no law changes
them).
"""

from __future__ import annotations

import copy
import time

from spacearm.mission.capture3d import _lock_and_detumble, fly_capture_3d
from spacearm.mission.laws3d import DEFAULT, check_law


def fly_controllers(sc, names, hold: float | None = None, progress=None) -> dict:
    """The capture flown once per law of ``names`` (:data:`DEFAULT` and the
    registered :data:`laws3d.LAWS`): {name: Capture3DRun}.

    The joint laws change the run from the lock on only, so they share one
    flight to the lock (the damping's) and each flies its own locked phase;
    the impedance acts from closure and flies its own grasp from that
    flight's approach."""
    say = progress or (lambda line: None)
    runs: dict = {}
    shared = None
    for name in names:
        if name != DEFAULT:
            check_law(name)
        if shared is None and (name != "impedance"
                               or any(other != "impedance" for other in names)):
            shared = fly_capture_3d(sc, hold, progress)
        if name == "impedance":   # the same approach (seeded, no law changes it)
            say("impedance: the compliant capture from closure")
            runs[name] = fly_capture_3d(sc, hold, progress, controller=name, approach=shared)
            continue
        if name == DEFAULT:
            runs[name] = shared
            continue
        run = copy.copy(shared)
        run.controller, run.gains, run.runtime = name, {}, dict(shared.runtime)
        det = sc.detumble
        h = sc.settings["hold"] if hold is None else hold
        if run.grasp.success and h > det["lock_after"]:
            clock = time.perf_counter()
            _lock_and_detumble(run, h - det["lock_after"])
            run.runtime["detumble"] = time.perf_counter() - clock
            say(f"{name}: locked at t = {run.t_lock[0]:g} s, detumbled to "
                f"{run.t_lock[-1]:g} s")
        runs[name] = run
    return runs


__all__ = ["fly_controllers"]
