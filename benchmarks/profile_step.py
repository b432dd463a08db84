"""Where a controller's step spends its time, by machine-code block: samples of the
software clock (``perf record -e cpu-clock``; this VM exposes no hardware
counters) mapped onto the compiled step loop's own instructions.

The step loop is ``spacearm.experiments.cost``'s (the controller's step over the
states and references of a 1 s sine run, no plant), as ``bench_nsmctc_step.py``
times it.  A child process compiles it, writes its machine code (read from memory
at the address numba's library gives) and runs it for ``--seconds``; ``perf``
samples the child; ``objdump`` disassembles the code; the samples are summed per
basic block (split at jumps and their targets).  A block's share is where the
processor waited, not only what it executed: a long dependency chain shows as
samples on the instructions that wait for it.

Run: ``python benchmarks/profile_step.py [scenario] [--law nsmctc] [--set key=value ...]``
(needs ``perf`` and ``objdump``; ``perf_event_paranoid`` <= 2 for a user's own process).
"""

from __future__ import annotations

import argparse
import ast
import collections
import ctypes
import json
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

CODE_BYTES = 0x20000   # read past the function's end: its blocks are all inside


def child(args) -> None:
    """Compile the loop, dump its code, then run it until ``args.seconds`` pass."""
    import numpy as np

    from spacearm.experiments import cost
    from spacearm.scenarios import load_scenario

    sc = load_scenario(args.scenario)
    p = cost.step_loop(sc, sc.controller(args.law, **_overrides(args)), 1.0)
    cres = p.loop.overloads[p.loop.signatures[0]]
    address = cres.library.get_pointer_to_function(cres.fndesc.llvm_func_name)
    out = Path(args.dump)
    (out / "code.bin").write_bytes(ctypes.string_at(address, CODE_BYTES))
    (out / "address.json").write_text(json.dumps(address))
    c, tau = p.arrays(), np.zeros(p.Y.shape[1] // 2)
    t0, steps = time.perf_counter(), 0
    while time.perf_counter() - t0 < args.seconds:
        p.run(c, tau, 20)
        steps += 20 * p.Y.shape[0]
    (out / "ns_per_step.json").write_text(json.dumps((time.perf_counter() - t0) / steps * 1e9))


def _overrides(args) -> dict:
    pairs = (item.split("=", 1) for item in args.set)
    return {k: ast.literal_eval(v) for k, v in pairs}


def blocks(listing: str, hits: dict) -> list[tuple[int, int, int, int, str]]:
    """(start, end, samples, instructions, last instruction) of each basic block."""
    ins = []
    for line in listing.splitlines():
        m = re.match(r"\s*([0-9a-f]+):\s+(?:[0-9a-f]{2} )+\s*(.*)", line)
        if m and m.group(2):
            ins.append((int(m.group(1), 16), m.group(2).strip()))
    targets = {int(m.group(1), 16) for _, text in ins
               if (m := re.match(r"j\w+\s+0x([0-9a-f]+)", text))}
    out, current = [], []
    for at, text in ins:
        if at in targets and current:
            out.append(current)
            current = []
        current.append((at, text))
        if text.startswith(("j", "ret")):
            out.append(current)
            current = []
    if current:
        out.append(current)
    return [(b[0][0], b[-1][0], sum(hits.get(at, 0) for at, _ in b), len(b), b[-1][1])
            for b in out]


def profiler_options(ap: argparse.ArgumentParser, top: int) -> None:
    """The options every profiler here takes: how long, how many rows, and the
    child process's own two (it runs the workload, the parent runs perf)."""
    ap.add_argument("--seconds", type=float, default=5.0)
    ap.add_argument("--top", type=int, default=top)
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--dump", help=argparse.SUPPRESS)


def sampled_addresses(data: Path) -> list[int]:
    """The instruction address of every sample in perf's ``data`` file."""
    out = subprocess.run(["perf", "script", "-i", str(data), "-F", "ip"], check=True,
                         capture_output=True, text=True).stdout
    return [int(ip, 16) for ip in out.split()]


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("scenario", nargs="?", default="paper")
    ap.add_argument("--law", default="nsmctc")
    ap.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE",
                    help="controller options, e.g. variant='additive'")
    profiler_options(ap, top=20)
    args = ap.parse_args(argv)
    if args.child:
        child(args)
        return
    with tempfile.TemporaryDirectory() as tmp:
        data = Path(tmp) / "perf.data"
        cmd = [sys.executable, __file__, args.scenario, "--law", args.law, "--seconds",
               str(args.seconds), "--child", "--dump", tmp]
        if args.set:
            cmd += ["--set", *args.set]
        subprocess.run(["perf", "record", "-q", "-e", "cpu-clock", "-F", "10000", "-o",
                        str(data), *cmd], check=True)
        ips = sampled_addresses(data)
        address = json.loads((Path(tmp) / "address.json").read_text())
        ns = json.loads((Path(tmp) / "ns_per_step.json").read_text())
        listing = subprocess.run(["objdump", "-D", "-b", "binary", "-mi386:x86-64",
                                  str(Path(tmp) / "code.bin")], check=True,
                                 capture_output=True, text=True).stdout
    offsets = [ip - address for ip in ips]
    hits = collections.Counter(o for o in offsets if 0 <= o < CODE_BYTES)
    total = sum(hits.values())
    print(f"{args.law} {' '.join(args.set)} on {args.scenario}: {ns:.1f} ns per step under "
          f"perf; {total} of {len(ips)} samples in the step loop")
    print(f"{'block':>15} {'share':>6} {'instr':>6}  last instruction")
    for start, end, n, count, last in sorted(blocks(listing, hits), key=lambda b: -b[2])[:args.top]:
        print(f"{start:6x}-{end:6x} {100 * n / max(total, 1):5.1f}% {count:6d}  {last[:48]}")


if __name__ == "__main__":
    main()
