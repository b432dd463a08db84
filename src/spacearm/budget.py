"""Bounded work: what a command will cost, estimated before it runs.

From a validated scenario and the command's options, :func:`run_cost` gives
the RK4 steps, the control samples, the logged samples and the memory of one
closed-loop run; :func:`gif_cost` the memory of an animation.  A command adds
up its runs and calls :func:`check`, which refuses (``SpacearmError``, exit 2)
above the limits, naming the keys that set the cost and the remedy.  The
limits are raised only by the options ``--max-steps`` and ``--max-memory``
(:func:`add_arguments`).

The memory per sample was measured (``spacearm simulate --t-final 3000``:
3e6 logged samples, 1.2 GB above the start-up footprint, CSV and figures
included): about 400 bytes per logged sample; every control sample also holds
its reference row (seven floats, and the temporaries of evaluating it).  A GIF
holds every frame until it is written: 300 frames of 934 x 543 pixels took
0.7 GB, 4.6 bytes per pixel and frame.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import re
from dataclasses import dataclass

from spacearm.validation import SpacearmError

# RK4 steps per command: 3.6e6 steps (simulate --t-final 3600) take 4-7 s here, in
# one compiled call that an interrupt waits for; 2e7 is at most about half a minute
DEFAULT_MAX_STEPS = 20_000_000
DEFAULT_MAX_MEMORY = 2 * 1024 ** 3   # bytes of logs, figures and frames per command
CEILING_STEPS = 10 ** 12             # what --max-steps accepts at most
CEILING_MEMORY = 1024 ** 4           # what --max-memory accepts at most (1 TiB)

BYTES_PER_LOGGED = 512               # logs, result arrays, metrics, CSV, plotted lines
BYTES_PER_SAMPLE = 128               # reference row and its evaluation
BYTES_PER_PIXEL = 5                  # per pixel and frame of a GIF (measured: 4.6)
SPECTRUM_CHUNK = 1 << 16             # samples per chunk of a streamed run's spectrum
                                     # (spacearm.bandpower.CHUNK)


@dataclass(frozen=True)
class Cost:
    """What one or more runs cost; ``keys`` name what sets it."""

    steps: float = 0.0
    samples: float = 0.0
    logged: float = 0.0
    memory: float = 0.0
    keys: str = ""
    remedy: str = "use a larger sample_time or a shorter run"
    step_remedy: str = "use a larger dt or a shorter t_final"   # above --max-steps

    def __add__(self, other: Cost) -> Cost:
        """Both costs; the keys and remedy of the first that has keys."""
        first = self if self.keys else other
        return dataclasses.replace(first, steps=self.steps + other.steps,
                                   samples=self.samples + other.samples,
                                   logged=self.logged + other.logged,
                                   memory=self.memory + other.memory)

    def times(self, n: int, kept: int | None = None) -> Cost:
        """``n`` such runs in a row, of which ``kept`` (default all) stay in memory."""
        kept = n if kept is None else kept
        return dataclasses.replace(self, steps=self.steps * n, samples=self.samples * n,
                                   logged=self.logged * kept, memory=self.memory * kept)

    def named(self, keys: str, remedy: str | None = None,
              step_remedy: str | None = None) -> Cost:
        return dataclasses.replace(self, keys=keys, remedy=remedy or self.remedy,
                                   step_remedy=step_remedy or self.step_remedy)


def run_cost(t_final: float, dt: float, sample_time: float, log_every: int = 1,
             keys: str = "[scenario] t_final, dt, sample_time, log_every") -> Cost:
    """One closed-loop run of ``t_final`` seconds."""
    samples = math.floor(t_final / sample_time + 1e-9) + 1
    steps = samples * max(round(sample_time / dt), 1)
    logged = samples // max(log_every, 1) + 1
    return Cost(steps=float(steps), samples=float(samples), logged=float(logged),
                memory=float(samples * BYTES_PER_SAMPLE + logged * BYTES_PER_LOGGED),
                keys=keys, remedy="log fewer samples ([scenario] log_every) or use a larger "
                                  "sample_time")


def spectrum_memory(n_joints: int, bins: float) -> float:
    """The workspace of :func:`spacearm.bandpower.high_share` (the chattering
    spectrum of a streamed run, read back in chunks) for ``bins`` bins of
    its smaller band: the chirp kernels and FFT buffers of a chunk, the
    chunk itself and the bins (measured with tracemalloc: within this)."""
    chunk = max(SPECTRUM_CHUNK, bins)
    return (160 + 16 * n_joints) * chunk + (160 + 32 * n_joints) * bins


def streamed_cost(t_final: float, dt: float, sample_time: float, log_every: int,
                  n_joints: int, window: int, kept: int,
                  keys: str = "[scenario] t_final, dt, sample_time, log_every",
                  hf_cutoff: float = 50.0) -> Cost:
    """One run of ``t_final`` seconds, run and written ``window`` control
    samples at a time (``spacearm simulate``), with ``kept`` logged samples
    held for the figures: the logs of one window, the figures' copy, and
    the workspace of :class:`spacearm.metrics.RunningMetrics`' chattering
    spectrum at the end (:func:`spectrum_memory`; its bins, those of the
    smaller band at ``hf_cutoff``, ``hf_cutoff * t_final`` at most, are the
    only part that grows with the run: about 0.2 kB per bin with their
    workspace, 50 bins per second of run at 50 Hz).  The torque the spectrum
    is read from is on disk (8 B per joint and logged sample), as the time
    series is."""
    whole = run_cost(t_final, dt, sample_time, log_every, keys)
    one = run_cost(min(t_final, window * sample_time), dt, sample_time, log_every, keys)
    bins = min(max(hf_cutoff, 0.0) * t_final + 1, whole.logged / 4 + 1)
    memory = (one.memory + min(kept, whole.logged) * BYTES_PER_LOGGED
              + spectrum_memory(n_joints, bins))
    return dataclasses.replace(whole, memory=float(memory))


def gif_cost(frames: int, width_px: float, height_px: float,
             keys: str = "[animation] frames, px_per_m") -> Cost:
    """An animation of ``frames`` frames of ``width_px`` x ``height_px``."""
    return Cost(memory=float(frames) * width_px * height_px * BYTES_PER_PIXEL, keys=keys,
                remedy="use fewer frames or a lower px_per_m")


def _size(text: str) -> int:
    """argparse type: a memory size, ``512M``, ``4G``, ``1.5GiB`` or bytes."""
    m = re.fullmatch(r"\s*([0-9]*\.?[0-9]+(?:[eE][+-]?[0-9]+)?)\s*([kKmMgGtT]?)(?:i?[bB])?\s*",
                     text)
    if not m:
        raise argparse.ArgumentTypeError(f"expected a size such as 512M or 4G, got {text!r}")
    v = float(m.group(1)) * 1024 ** " KMGT".index((m.group(2) or " ").upper())
    if not 1 <= v <= CEILING_MEMORY:
        raise argparse.ArgumentTypeError(
            f"expected a size from 1 byte to {fmt_bytes(CEILING_MEMORY)}, got {text!r}")
    return int(v)


def _steps(text: str) -> int:
    """argparse type: a whole number of steps, ``2e8`` accepted."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of steps, got {text!r}") from None
    if not math.isfinite(v) or v < 1 or v != int(v) or v > CEILING_STEPS:
        raise argparse.ArgumentTypeError(
            f"expected a whole number from 1 to {CEILING_STEPS:.0e}, got {text!r}")
    return int(v)


def add_arguments(parser) -> None:
    """``--max-steps`` and ``--max-memory``, the only ways to raise the limits."""
    parser.add_argument(
        "--max-steps", type=_steps, default=DEFAULT_MAX_STEPS, metavar="N",
        help=f"refuse a command whose runs take more RK4 steps (t_final / dt per run); "
             f"default: {DEFAULT_MAX_STEPS:.0e}, at most {CEILING_STEPS:.0e}")
    parser.add_argument(
        "--max-memory", type=_size, default=DEFAULT_MAX_MEMORY, metavar="SIZE",
        help=f"refuse a command whose logs, figures and frames need more memory "
             f"(e.g. 512M, 8G); default: {fmt_bytes(DEFAULT_MAX_MEMORY)}")


def fmt_bytes(n: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB", "TiB"):
        if n < 1024 or unit == "TiB":
            return f"{n:.3g} {unit}"
        n /= 1024
    raise AssertionError


def check(cost: Cost, source: str, max_steps: int = DEFAULT_MAX_STEPS,
          max_memory: int = DEFAULT_MAX_MEMORY) -> Cost:
    """Refuse ``cost`` above the limits, naming ``source``, the keys and the remedy."""
    if cost.steps > max_steps:
        raise SpacearmError(
            f"{source}: {cost.keys}: {cost.steps:.3g} RK4 steps, above the limit of "
            f"{max_steps:.3g}; {cost.step_remedy}, or raise the limit with --max-steps")
    if cost.memory > max_memory:
        raise SpacearmError(
            f"{source}: {cost.keys}: about {fmt_bytes(cost.memory)} of logs and figures"
            + (f" ({cost.logged:.3g} logged samples)" if cost.logged else "")
            + f", above the limit of {fmt_bytes(max_memory)}; "
            f"{cost.remedy}, or raise the limit with --max-memory")
    return cost


__all__ = ["DEFAULT_MAX_MEMORY", "DEFAULT_MAX_STEPS", "Cost", "add_arguments", "check",
           "gif_cost", "run_cost", "spectrum_memory", "streamed_cost"]
