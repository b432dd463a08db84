"""Compile the simulator ahead of the first run.

  spacearm warmup                                  (the paper's arm, every controller)
  spacearm warmup --robot servicer_7dof --controller ctc nsmctc
  spacearm warmup --robot servicer_7dof --background

The first run of a robot kind and a controller compiles its kernel (numba):
about 8 s for the paper's two-link arm, 40 s for a URDF tree such as the
servicer (benchmarks/README.md).  The compiled kernel is kept on disk and
serves every later run, in any process, of every robot of the same kind
(two-link closed form, planar tree, spatial tree) with that controller.
This command makes one run of one sample of each (robot or scenario,
controller) asked for, so that the compile happens now instead of in the
first real run, and prints each one's time.  --background starts the same
work in a detached process and returns at once, naming its log file.

Exit status: 0 when everything asked for is compiled; 2 on a bad option
(an unknown robot or scenario file).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time

from spacearm.controllers import CONTROLLERS
from spacearm.validation import SpacearmError

HELP = "compile the simulator ahead of the first run (optionally in the background)"


def add_arguments(parser) -> None:
    from spacearm.controllers.registry import canonical

    what = parser.add_mutually_exclusive_group()
    what.add_argument("--robot", nargs="+", default=None, metavar="URDF_OR_NAME",
                      help="packaged robots or URDF files (on the base each is meant for "
                           "unless --base); default: the paper's scenario")
    what.add_argument("--scenario", nargs="+", default=None, metavar="NAME_OR_PATH",
                      help="packaged scenario names or TOML paths; default: paper")
    parser.add_argument("--base", choices=("fixed", "planar", "free"), default=None,
                        type=str.lower, help="the robots' base (with --robot)")
    parser.add_argument("--controller", nargs="+", choices=tuple(CONTROLLERS),
                        default=None, type=canonical, metavar="NAME",
                        help=f"control laws ({', '.join(CONTROLLERS)}); default: all")
    parser.add_argument("--background", action="store_true",
                        help="compile in a detached process and return at once")


def _simulate_args(target: str, is_robot: bool, base, controller: str):
    """The options ``spacearm simulate`` would get for this combination."""
    from spacearm.commands import simulate

    p = argparse.ArgumentParser()
    simulate.add_arguments(p)
    argv = (["--robot", target] + (["--base", base] if base else []) if is_robot
            else ["--scenario", target])
    return p.parse_args(argv + ["--controller", controller])


def _background(argv: list[str]) -> int:
    log = os.path.join(tempfile.gettempdir(), f"spacearm-warmup-{os.getpid()}.log")
    with open(log, "w") as fh:
        child = subprocess.Popen([sys.executable, "-m", "spacearm", "warmup", *argv],
                                 stdin=subprocess.DEVNULL, stdout=fh, stderr=fh,
                                 start_new_session=True)
    print(f"warming up in the background (process {child.pid}); its log: {log}")
    return 0


def run(args) -> int:
    from spacearm.commands.simulate import _load
    from spacearm.scenarios import run as run_scenario

    is_robot = args.robot is not None
    targets = args.robot if is_robot else (args.scenario or ["paper"])
    if args.base is not None and not is_robot:
        raise SpacearmError("--base: applies to --robot only")
    controllers = args.controller or list(CONTROLLERS)
    # every combination is loaded and checked first: a bad name fails before any compile
    jobs = []
    for target in targets:
        for name in controllers:
            sc, _, _, _ = _load(_simulate_args(target, is_robot, args.base, name))
            jobs.append((target, name, sc))
    if args.background:
        argv = ((["--robot", *targets] + (["--base", args.base] if args.base else []))
                if is_robot else ["--scenario", *targets]) + ["--controller", *controllers]
        return _background(argv)
    for target, name, sc in jobs:
        t0 = time.perf_counter()
        run_scenario(sc, name, t_final=sc.sample_time)
        print(f"{target} / {name}: ready ({time.perf_counter() - t0:.1f} s)", flush=True)
    return 0
