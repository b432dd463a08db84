"""Campaigns: throughput against raw ``simulate_batch``, and memory against N.

**Throughput.**  The packaged ``robustness`` campaign (the paper's task at
1 kHz, 10 s, CTC, SMC and NSMCTC, ten dispersed keys) for ``--samples``
samples through the local backend, as ``spacearm campaign`` runs it:
sampling, building each sample's scenario, the kernel, ``evaluate``'s
metrics over each batch, the chunk files (the final merge, statistics and report are timed
apart).  Against it, in the same process, ``simulate_batch`` alone on the
same work: the same plants, controllers, hardware, reference and chunks,
built beforehand and not timed.  Both warm (kernels loaded first).

**Memory.**  ``spacearm campaign`` in a child process for N = 10 000 and
100 000 samples of the paper's task (the ``paper`` scenario at 0.1 ms, the
masses, disturbance and sensor noise dispersed, CTC, a 5 ms run so that
100 000 samples take minutes); the peak resident memory of each child from
``os.wait4``.  Flat in N means the chunks are written out, not held.

    python benchmarks/bench_campaign.py [--samples 96] [--memory 10000,100000]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

MEMORY_CAMPAIGN = """
[campaign]
name = "memory"
scenario = "paper"
controllers = ["ctc"]
samples = 1000
seed = 1

[vary]
"scenario.t_final"      = { dist = "fixed", value = 0.005 }
"plant.mass_scale"      = { dist = "uniform", low = [0.5, 0.5], high = [1.5, 1.5] }
"disturbance.amplitude" = { dist = "normal", mean = 0.0, std = 0.5, low = -2.0, high = 2.0 }
"sensor.noise_q"        = { dist = "uniform", low = 0.0, high = 1e-3 }

[success]
rmse = { max = 0.01 }
"""


def throughput(samples: int, chunk: int, repeat: int = 3) -> dict:
    """Best of ``repeat`` of each, interleaved (the machine is shared)."""
    best: dict = {}
    for _ in range(repeat):
        t = _throughput_once(samples, chunk)
        for key in ("campaign_s", "raw_s", "dask_s"):
            best[key] = min(best.get(key, float("inf")), t[key])
        best.update({k: v for k, v in t.items() if k not in ("campaign_s", "raw_s", "dask_s")})
    best["campaign_samples_per_s"] = samples / best["campaign_s"]
    best["raw_samples_per_s"] = samples / best["raw_s"]
    best["dask_samples_per_s"] = samples / best["dask_s"]
    best["ratio"] = best["raw_s"] / best["campaign_s"]
    best["dask_ratio"] = best["raw_s"] / best["dask_s"]
    best["repeat"] = repeat
    return best


def _throughput_once(samples: int, chunk: int) -> dict:
    from spacearm.campaign import load_campaign, sampling, store
    from spacearm.campaign.backends import LocalBackend
    from spacearm.campaign.runner import run_chunk
    from spacearm.simulation import simulate_batch

    camp = load_campaign("robustness", samples=samples)
    run_chunk(camp, 0, 2)   # warm: every controller's kernel loaded
    chunks = store.missing(samples, [], chunk)

    # the campaign, as the command runs it (chunk files included)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "c"
        store.create(out, camp)
        t0 = time.perf_counter()
        LocalBackend().run(camp, chunks, lambda a, b, t: store.write_chunk(out, a, b, t))
        t_campaign = time.perf_counter() - t0

    # the same campaign on a two-process Dask LocalCluster of this machine (the
    # cluster's start-up not timed: a warm-up chunk first)
    from spacearm.campaign.backends import DaskBackend

    dask = DaskBackend(workers=os.cpu_count())
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "d"
        store.create(out, camp)
        marks = []

        def done(a, b, t):
            store.write_chunk(out, a, b, t)
            marks.append(time.perf_counter())

        dask.run(camp, [(i, i + 1) for i in range(dask.workers)] + chunks, done)
        t_dask = marks[-1] - marks[dask.workers - 1]

    # raw simulate_batch on the same work (inputs built beforehand, not timed)
    t_raw = 0.0
    for a, b in chunks:
        scs = [sampling.build(camp, i) for i in range(a, b)]
        base = scs[0]
        ref = base.reference()
        for name in camp.controllers:
            kw = dict(disturbance=[s.disturbance for s in scs], sensor=[s.sensor for s in scs],
                      actuator=[s.actuator for s in scs], limits=[s.limits for s in scs],
                      bound=base.bound, log_every=base.log_every)
            plants, ctrls = [s.plant for s in scs], [s.controller(name) for s in scs]
            t0 = time.perf_counter()
            simulate_batch(plants, ctrls, ref, base.t_final, base.dt, **kw)
            t_raw += time.perf_counter() - t0
    return {"samples": samples, "chunk": chunk, "controllers": len(camp.controllers),
            "campaign_s": t_campaign, "raw_s": t_raw, "dask_s": t_dask}


def peak_rss(n: int, workdir: Path) -> dict:
    path = workdir / "memory.toml"
    path.write_text(MEMORY_CAMPAIGN)
    out = workdir / f"out-{n}"
    cmd = [sys.executable, "-m", "spacearm", "campaign", str(path), "--out", str(out),
           "--samples", str(n), "--max-steps", "1e12"]
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    trace = []   # (seconds, chunk files written, RSS MiB) every second while it runs
    while True:
        pid, status, usage = os.wait4(proc.pid, os.WNOHANG)   # reaps it (with its rusage)
        if pid:
            break
        try:
            rss = next(int(line.split()[1]) for line in
                       open(f"/proc/{proc.pid}/status") if line.startswith("VmRSS"))
            chunks = len(os.listdir(out / "chunks")) if (out / "chunks").is_dir() else -1
            trace.append((time.perf_counter() - t0, chunks, rss / 1024))
        except (OSError, StopIteration):
            pass
        time.sleep(1.0)
    proc.returncode = os.waitstatus_to_exitcode(status)
    seconds = time.perf_counter() - t0
    err = proc.stderr.read().decode()
    proc.stderr.close()
    if os.waitstatus_to_exitcode(status) != 0:
        raise SystemExit(f"campaign of {n} failed: {err}")
    rows = json.loads((out / "summary.json").read_text())["controllers"]["ctc"]["runs"]
    running = [r for _, c, r in trace if c > 0]
    return {"samples": n, "rows": rows, "seconds": seconds,
            "rss_while_running_mib": [min(running), max(running)] if running else None,
            "peak_rss_mib": usage.ru_maxrss / 1024, "parquet_mib":
            (out / "samples.parquet").stat().st_size / 1024 ** 2}


def _print_throughput(res: dict, args) -> None:
    t = throughput(args.samples, args.chunk, args.repeat)
    res["throughput"] = t
    print(f"throughput, robustness ({t['samples']} samples x {t['controllers']} controllers, "
          f"chunks of {t['chunk']}, {os.cpu_count()} cores):")
    print(f"  campaign        {t['campaign_samples_per_s']:8.2f} samples/s "
          f"({t['campaign_s']:.2f} s)")
    print(f"  simulate_batch  {t['raw_samples_per_s']:8.2f} samples/s ({t['raw_s']:.2f} s)")
    print(f"  ratio           {100 * t['ratio']:8.1f} %  (target >= 70 %; best of "
          f"{t['repeat']} each)")
    print(f"  dask LocalCluster of {os.cpu_count()} processes: "
          f"{t['dask_samples_per_s']:.2f} samples/s, {100 * t['dask_ratio']:.1f} % of raw")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--samples", type=int, default=96, help="throughput samples (0: skip)")
    ap.add_argument("--chunk", type=int, default=32)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--memory", default="10000,100000",
                    help="sample counts of the memory runs (comma-separated; empty: none)")
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    res: dict = {"cores": os.cpu_count()}
    if args.samples:
        _print_throughput(res, args)
    res["memory"] = []
    if args.memory:
        with tempfile.TemporaryDirectory() as tmp:
            for n in (int(x) for x in args.memory.split(",")):
                m = peak_rss(n, Path(tmp))
                res["memory"].append(m)
                lo, hi = m["rss_while_running_mib"] or (float("nan"),) * 2
                print(f"memory, {n} samples of the paper's task: peak RSS "
                      f"{m['peak_rss_mib']:.0f} MiB (while chunks run: {lo:.0f}-{hi:.0f} MiB), "
                      f"{m['seconds']:.0f} s, samples.parquet {m['parquet_mib']:.1f} MiB",
                      flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(res, indent=2) + "\n")


if __name__ == "__main__":
    main()
