"""Progress on stderr, shown only when stderr is a terminal (``tqdm``).

A command that may run longer than about two seconds wraps its phases in
:func:`bar` and advances it; when stderr is not a terminal (a pipe, a log
file, the tests) nothing is drawn and the bar costs nothing.  Lines a command
prints while a bar is shown go through :meth:`Bar.say`, so that the two do
not garble each other.
"""

from __future__ import annotations

import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager


class Bar:
    """A thin wrapper of a ``tqdm`` bar (or of nothing, off a terminal)."""

    def __init__(self, total: float, desc: str, unit: str):
        self._bar = None
        if sys.stderr.isatty():
            from tqdm import tqdm

            self._bar = tqdm(total=total, desc=desc, unit=unit, file=sys.stderr,
                             leave=False, dynamic_ncols=True, unit_scale=True, mininterval=0.5)

    def update(self, n: float = 1) -> None:
        if self._bar is not None:
            self._bar.update(n)

    def say(self, line: str) -> None:
        """Print ``line`` on stdout, above the bar."""
        if self._bar is not None:
            self._bar.clear()
        print(line, flush=True)
        if self._bar is not None:
            self._bar.refresh()

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None


@contextmanager
def bar(total: float, desc: str, unit: str = "it") -> Iterator[Bar]:
    b = Bar(total, desc, unit)
    try:
        yield b
    finally:
        b.close()


def shown() -> bool:
    """Whether a bar would be drawn (stderr is a terminal)."""
    return sys.stderr.isatty()


@contextmanager
def timed_bar(seconds: float, desc: str) -> Iterator[Bar]:
    """A bar over an estimated duration, advanced by the clock (for work that
    reports no progress of its own, such as an optimiser's evaluations); it
    stops just short of the end until the block ends."""
    b = Bar(seconds, desc, "s")
    stop = threading.Event()

    def tick():
        t0, done = time.monotonic(), 0.0
        while not stop.wait(0.5):
            now = min(time.monotonic() - t0, 0.99 * seconds)
            b.update(now - done)
            done = now

    clock = threading.Thread(target=tick, daemon=True) if b._bar is not None else None
    if clock is not None:
        clock.start()
    try:
        yield b
    finally:
        stop.set()
        if clock is not None:
            clock.join()
        b.close()


__all__ = ["Bar", "bar", "shown", "timed_bar"]
