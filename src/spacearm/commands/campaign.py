"""Run a Monte Carlo campaign: dispersed scenarios, every controller, statistics.

The campaign (a packaged name, robustness or capture-dispersions, or the
path of a campaign TOML file; see docs/campaigns.md) names a scenario, the
controllers, the number of samples and the seed, the scenario keys to vary
with their distributions, and the bounds a successful run keeps.  A sample's
values depend only on (seed, sample index): the results are bitwise the
same whatever --chunk, --workers and --backend.

DIR must not exist: it is created when the first run starts.  Each finished
chunk of samples is written there at once (atomically); after a crash or
Ctrl-C, the same command with --resume runs only what is missing (only on the
same campaign: the sha256 of the campaign and scenario files is kept in
DIR/campaign.json).  At the end DIR holds:

  samples.parquet  one row per (sample, controller): sample, controller,
                   success, status, message, every varied value (per joint:
                   KEY_1, KEY_2 ...), every metric per joint (rmse_1 ...)
  summary.json     per controller: success_rate, wilson_95, the 5/50/95 %
                   quantiles of each metric, the failures by cause, the
                   convergence of the estimate; per varied parameter: its
                   Spearman correlation with each metric and with success
  report.html      self-contained report (success rates with intervals,
                   convergence, metric CDFs, drivers of each metric with
                   failures marked, failure causes, the campaign file)
  campaign.toml campaign.json   the campaign as run, its identity

Backends: local (the compiled batch kernel on all cores; the capture kinds'
chunks, driven from Python, in forked copies of the process, one per core);
dask (a
LocalCluster of --workers processes on 127.0.0.1, dashboard off unless
--dashboard; or --scheduler ADDRESS to join a running cluster, tcp:// or
tls:// with Dask's own security configuration).

Before any run, the RK4 steps of every run and the memory of one chunk are
estimated; above the limits (--max-steps, --max-memory) the command refuses.

Before any run, the nominal scenario's controllers are checked against its
sample time (a warning line for a sampled loop predicted unstable; --strict
makes it an error).

Faults survived: a Dask worker lost mid-chunk (the scheduler runs its task
again elsewhere; the rows are the same); a scheduler lost, a full disk or a
DIR that became read-only (one line, exit 1, the finished chunks kept, and
--resume completes the campaign bitwise as an undisturbed run would); a
SIGKILL (--resume removes the chunk files cut short and the staging folder
of an assembly, and redoes what is missing).

Exit status: 0 when the campaign is complete (failed runs are results, not
errors); 1 when the cluster went away or the disk filled (one line; resume
with --resume); 2 on a bad option, campaign or scenario file, or an existing
DIR (one line on stderr, nothing written); 130/143 interrupted (the finished
chunks stay in DIR; the message says how to resume).

Examples:
  spacearm campaign robustness --out results/robustness
  spacearm campaign capture-dispersions --out results/capture --samples 50
  spacearm campaign my-campaign.toml --out mc --backend dask --workers 4
  spacearm campaign my-campaign.toml --out mc --resume
"""

from __future__ import annotations

import argparse
import math
import os
import shlex
import signal
import sys
import tempfile
import time
from pathlib import Path

from spacearm import budget
from spacearm.output import CommandFailed, DiskFull, Interrupted, WriteFailed, full_cause, is_full
from spacearm.validation import SpacearmError

HELP = "run a Monte Carlo campaign (dispersions in TOML; local cores or Dask); statistics"

DEFAULT_OUT = "results-campaign"
FILES = ("samples.parquet", "summary.json", "report.html")
CHUNK_MEMORY = 256 * 1024 ** 2    # default chunk: about this much of logs in memory
IN_FLIGHT = 2    # batches of logs held at once (one evaluated while the next runs)
MAX_CHUNK = 256
MAX_WORKERS = 1024


def _count(lo: int, hi: int, what: str):
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a whole number of {what}, "
                                             f"got {text!r}") from None
        if not lo <= v <= hi:
            raise argparse.ArgumentTypeError(f"expected {lo} to {hi:.3g}, got {text!r}")
        return v
    return parse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from spacearm.campaign.spec import MAX_SAMPLES, MAX_SEED

    parser.add_argument(
        "campaign", metavar="CAMPAIGN",
        help="packaged campaign (robustness, capture-dispersions) or path of a campaign "
             "TOML file")
    parser.add_argument("--out", default=DEFAULT_OUT, metavar="DIR",
                        help="output directory; must not exist, unless --resume continues "
                             "the same campaign there; default: ./%(default)s")
    parser.add_argument("--samples", type=_count(1, MAX_SAMPLES, "samples"), default=None,
                        metavar="N", help="number of samples; default: the campaign's")
    parser.add_argument("--seed", type=_count(0, MAX_SEED, "seed"), default=None,
                        metavar="S", help="seed; default: the campaign's")
    parser.add_argument("--backend", choices=("local", "dask"), default="local",
                        help="local: the compiled batch kernel on all cores; dask: "
                             "dask.distributed; default: %(default)s")
    parser.add_argument("--workers", type=_count(1, MAX_WORKERS, "workers"), default=None,
                        metavar="N", help="dask: worker processes of a LocalCluster on "
                                          "127.0.0.1; default: 2")
    parser.add_argument("--scheduler", default=None, metavar="ADDRESS",
                        help="dask: join this scheduler (tcp://host:8786, tls://...) "
                             "instead of starting a LocalCluster")
    parser.add_argument("--dashboard", action="store_true",
                        help="dask LocalCluster: serve its dashboard on 127.0.0.1:8787")
    parser.add_argument("--chunk", type=_count(1, 100_000, "samples"), default=None,
                        metavar="N", help="samples per chunk (a task; a file); default: the "
                                          "campaign's, else sized to ~256 MiB of logs")
    parser.add_argument("--resume", action="store_true",
                        help="continue the campaign in DIR (the same campaign only)")
    budget.add_arguments(parser)
    from spacearm.simulation import sample_time

    sample_time.add_argument(parser)


class _Stopped(Interrupted):
    """An interrupt, with how to resume."""

    def __init__(self, signum: int, hint: str):
        super().__init__(signum)
        self.hint = hint

    def __str__(self) -> str:
        return f"{signal.Signals(self.signum).name}; {self.hint}"


def _check_options(args) -> None:
    if args.backend == "local":
        for opt, v in (("--workers", args.workers), ("--scheduler", args.scheduler),
                       ("--dashboard", args.dashboard or None)):
            if v is not None:
                raise SpacearmError(f"{opt}: applies to --backend dask only")
    if args.scheduler is not None:
        if args.workers is not None:
            raise SpacearmError("--workers: a cluster joined with --scheduler has its own "
                                "workers")
        if args.dashboard:
            raise SpacearmError("--dashboard: a cluster joined with --scheduler serves its "
                                "own dashboard")
        if "://" not in args.scheduler or not args.scheduler.split("://", 1)[1].strip():
            raise SpacearmError(f"--scheduler: expected an address such as tcp://host:8786 "
                                f"or tls://host:8786, got {args.scheduler!r}")


def _check_out(args) -> Path:
    from spacearm.output import check_out_dir

    out = check_out_dir(args.out, FILES)
    if args.resume:
        if not out.is_dir():
            raise SpacearmError(f"--resume: {out} does not exist; run without --resume to "
                                "start the campaign")
    elif os.path.lexists(out):
        raise SpacearmError(f"--out: {out} exists; a campaign starts in a new directory "
                            "(--resume continues the same campaign there); nothing was "
                            "touched")
    return out


def _costs(camp):
    info = camp.info
    if camp.kind == "capture":
        one = (budget.run_cost(info["t_capture"], info["dt"], info["sample_time"])
               + budget.run_cost(info["t_stow"], info["dt"], info["sample_time"]))
        keys = ("[campaign] samples, controllers and the scenario's [scenario] dt, "
                "sample_time, [approach] t_capture, [stow] duration, hold")
    elif camp.kind == "capture-3d":   # approach, grasp and hold, locked phase
        t0 = info["t_capture"] - info["grasp_lead"]
        one = (budget.run_cost(t0, info["approach_step"], info["approach_step"])
               + budget.run_cost(info["grasp_lead"] + info["lock_after"], info["dt"],
                                 info["dt"])
               + budget.run_cost(max(info["hold"] - info["lock_after"], 0.0), info["step"],
                                 info["step"]))
        keys = ("[campaign] samples, controllers and the scenario's [scenario] dt, "
                "approach_step, grasp_lead, hold, [approach] t_capture, [detumble] step")
    else:
        one = budget.run_cost(info["t_final"], info["dt"], info["sample_time"],
                              info["log_every"])
        keys = ("[campaign] samples, controllers and the scenario's [scenario] t_final, dt, "
                "sample_time, log_every")
    return one, keys


def _chunk_size(args, camp, one) -> int:
    if args.chunk is not None:
        return args.chunk
    if camp.chunk is not None:
        return camp.chunk
    if camp.kind in ("capture", "capture-3d"):
        return min(camp.samples, 4)
    return int(max(1, min(MAX_CHUNK, camp.samples,
                           CHUNK_MEMORY // (IN_FLIGHT * max(one.memory, 1)))))


def _check_budget(args, camp, one, keys: str, remaining: int, chunk: int) -> None:
    src = camp.source
    per_sample = max(one.steps * len(camp.controllers), 1.0)
    fit = int(args.max_steps // per_sample) + (camp.samples - remaining)
    runs = one.times(remaining * len(camp.controllers), 0).named(
        keys, "use fewer samples, a shorter run or a larger sample_time",
        f"use fewer samples (--samples N: at most {fit} fit the limit), a larger dt or "
        "a shorter t_final")
    budget.check(runs, src, args.max_steps, args.max_memory)
    held = 1 if camp.kind in ("capture", "capture-3d") else IN_FLIGHT * chunk  # in memory
    mem = one.times(held).named(
        "--chunk" if args.chunk is not None else
        ("[campaign] chunk" if camp.chunk is not None else keys),
        "use a smaller --chunk or log fewer samples ([scenario] log_every)")
    budget.check(mem, src, args.max_steps, args.max_memory)


def _resume_hint(args, out: Path, total: int) -> str:
    from spacearm.campaign import store

    done = sum(b - a for a, b in store.done_ranges(out))   # what is on disk
    argv = ["spacearm", "campaign", args.campaign, "--out", str(out)]
    if args.samples is not None:
        argv += ["--samples", str(args.samples)]
    if args.seed is not None:
        argv += ["--seed", str(args.seed)]
    if args.backend != "local":
        argv += ["--backend", args.backend]
    return (f"{done} of {total} samples done in {out}; resume with: "
            f"{shlex.join(argv + ['--resume'])}")


def run(args) -> int:
    t_start = time.perf_counter()
    _check_options(args)
    out = _check_out(args)

    from spacearm.campaign import backends, store
    from spacearm.campaign.spec import load_campaign

    try:
        camp = load_campaign(args.campaign, samples=args.samples, seed=args.seed)
    except SpacearmError as exc:
        from spacearm.cli import one_line

        # the campaign's errors name its file (or the name given) first; any
        # other is prefixed with it
        msg = one_line(exc)
        named = msg.startswith((args.campaign, repr(args.campaign), str(Path(args.campaign))))
        raise SpacearmError(msg if named else f"{args.campaign}: {msg}") from None
    _check_nominal(args, camp)
    if args.resume:
        store.check_resume(out, camp)
        left = store.remove_stages(out)   # a final assembly killed outright
        if store.is_complete(out):
            print(f"{camp.name}: complete in {out} ({camp.samples} samples); nothing to run")
            return 0
        if left:
            print(f"removed the staging folder of an assembly that was cut short: "
                  f"{', '.join(left)}")
        done = store.done_ranges(out, camp)   # chunks cut short are removed and redone
    else:
        done = []
    one, keys = _costs(camp)
    chunk = _chunk_size(args, camp, one)
    todo = store.missing(camp.samples, done, chunk)
    remaining = sum(b - a for a, b in todo)
    _check_budget(args, camp, one, keys, remaining, chunk)
    engine = backends.backend(args.backend, args.workers, args.scheduler, args.dashboard)

    if not args.resume:
        try:
            store.create(out, camp)
        except OSError as exc:
            import shutil

            shutil.rmtree(out, ignore_errors=True)   # ours, just made: nothing of the user's
            if is_full(exc):
                raise DiskFull(f"--out: {full_cause(exc)} while creating {out}; nothing was "
                               "written") from None
            raise SpacearmError(f"--out: cannot create {out} ({exc.strerror})") from None
    print(f"{camp.name}: {camp.samples} samples x {len(camp.controllers)} controllers "
          f"({', '.join(c.upper() for c in camp.controllers)}) of {camp.scenario_source}, "
          f"seed {camp.seed}; {remaining} to run in chunks of {chunk} on "
          f"{engine.describe()}", flush=True)

    from spacearm.progress import bar

    t_run = time.perf_counter()
    try:
        with bar(remaining, "campaign", "sample") as progress:
            def write(a: int, b: int, table) -> None:
                store.write_chunk(out, a, b, table)
                progress.update(b - a)

            if todo:   # a --resume of a run killed in its final assembly has none
                engine.run(camp, todo, write)
    except Interrupted as exc:
        raise _Stopped(exc.signum, _resume_hint(args, out, camp.samples)) from None
    except KeyboardInterrupt:
        raise _Stopped(signal.SIGINT, _resume_hint(args, out, camp.samples)) \
            from None
    except backends.ClusterLost as exc:
        raise CommandFailed(f"{exc}; the finished chunks are kept: "
                            f"{_resume_hint(args, out, camp.samples)}") from None
    except OSError as exc:
        if not is_full(exc):
            raise
        raise DiskFull(f"--out: {full_cause(exc)} while writing a chunk in {out}/chunks (the "
                       "chunk was not kept); the finished chunks are kept: "
                       f"{_resume_hint(args, out, camp.samples)}") from None
    seconds = time.perf_counter() - t_run
    if getattr(engine, "link", None):
        print(f"dashboard: {engine.link}")
    try:
        summary = _finish(out, camp)
    except Interrupted as exc:
        raise _Stopped(exc.signum, _resume_hint(args, out, camp.samples)) from None
    except WriteFailed as exc:   # a full disk, a read-only DIR: the chunks stay
        raise type(exc)(f"{exc}; the finished chunks are kept: "
                        f"{_resume_hint(args, out, camp.samples)}") from None
    for name, c in summary["controllers"].items():
        lo, hi = c["wilson_95"]
        print(f"  {name.upper():7s} success {100 * c['success_rate']:5.1f} % "
              f"[{100 * lo:.1f}, {100 * hi:.1f}] ({c['successes']}/{c['runs']})"
              + ("; failures: " + ", ".join(f"{k} {v}" for k, v in c["failures"].items())
                 if c["failures"] else ""))
    rate = remaining / seconds if seconds > 0 else math.inf
    sys.stderr.write(f"spacearm campaign: {camp.name}: {remaining} samples in {seconds:.1f} s "
                     f"({rate:.3g} samples/s), {time.perf_counter() - t_start:.1f} s in all; "
                     f"wrote {', '.join(FILES)} to {out}\n")
    return 0


def _check_nominal(args, camp) -> None:
    """Before any run: the campaign's scenario as written (its nominal values)
    logs what the metrics need, and each controller's sampled loop is stable
    at its sample time (a warning line, or with --strict an error).  The
    samples' own values are not checked: a dispersed gain or sample time may
    still diverge, which the rows record."""
    from spacearm.campaign import sampling
    from spacearm.simulation import sample_time

    if camp.kind == "capture-3d":   # its laws' gains are fitted per run (mission.laws3d)
        return
    nominal = sampling.build(camp, 0, {})   # no key set: the scenario as written
    if camp.kind == "tracking":
        from spacearm.metrics import check_logged

        check_logged(nominal.t_final, nominal.sample_time, nominal.log_every,
                     f"{camp.scenario_source}: [scenario] t_final, sample_time, log_every")
    from spacearm.campaign.spec import controller_of

    sample_time.warn(nominal, [c for c in camp.controllers if c not in camp.variants],
                     args.strict, "spacearm campaign")
    for name, (base, _) in camp.variants.items():   # a variant: its base's criterion
        sample_time.warn(nominal, [base], args.strict, f"spacearm campaign: {name}",
                         ctrls={base: controller_of(camp, nominal, name)})


def _finish(out: Path, camp) -> dict:
    """samples.parquet, summary.json, report.html, all at once; then the chunk
    files go."""
    from spacearm.campaign import report, stats, store
    from spacearm.campaign.runner import schema
    from spacearm.output import staged_output, write_json

    with staged_output(out, FILES) as stage, tempfile.TemporaryDirectory() as work:
        samples = stage / "samples.parquet"
        store.merge(out, samples, schema(camp))
        summary = stats.summary(samples, camp)
        write_json(stage / "summary.json", summary)
        report.write(stage, samples, camp, summary, Path(work))
    store.mark_complete(out, camp)
    store.remove_chunks(out)
    return summary
