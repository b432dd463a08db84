"""The thread count of a parallel call repeated many times, chosen by its
measured time.

A vector environment's step is one parallel region (``numba.prange`` over
the environments) of a few hundred microseconds, entered thousands of times
a second.  On a quiet machine every thread gets a core and the region runs
about as many times faster as there are threads.  On a shared one (the
learner of an RL user beside the environments) one thread of the region is
descheduled for a time slice of the operating system, and the others wait
for it at the join on every step: the region then runs many times slower
than a single thread would (22x slower on this 2-core machine with one busy
process beside it).  No thread count is right on both.

:class:`AdaptiveThreads` times each call and picks the count by what it
measures: it runs the count it believes faster, and now and then a short
trial of the other, compared by the median of a few calls; a trial that
confirms the choice doubles the time to the next one (up to a bound), so the
trials cost a few percent at most.  The counts it chooses between are all
the threads numba may use (``numba.get_num_threads()`` when it is made:
``NUMBA_NUM_THREADS`` or the user's ``numba.set_num_threads``) and one.  The
thread count of the calling thread is restored after each call.
"""

from __future__ import annotations

import time

import numba
import numpy as np


class AdaptiveThreads:
    """Run ``fn()`` with the faster of ``numba.get_num_threads()`` threads and
    one, by measurement.

    Parameters
    ----------
    trial : int
        Calls per trial of a count (their median is compared).
    first, longest : int
        Calls between trials: at first, and at most (doubling from ``first``
        while the trials confirm the choice).
    """

    def __init__(self, trial: int = 5, first: int = 64, longest: int = 8192) -> None:
        self.most = int(numba.get_num_threads())
        self.trial, self.first, self.longest = int(trial), int(first), int(longest)
        self.chosen = self.most          # the count believed faster
        self._gap = self.first           # calls until the next trial
        self._left = self.first
        self._times: dict[int, list[float]] = {self.most: [], 1: []}
        self._testing: int | None = self.most   # start by timing the full count

    @property
    def adaptive(self) -> bool:
        return self.most > 1

    def _count(self) -> int:
        return self._testing if self._testing is not None else self.chosen

    def __call__(self, fn) -> None:
        if not self.adaptive:
            fn()
            return
        n = self._count()
        before = numba.get_num_threads()
        numba.set_num_threads(n)
        t0 = time.perf_counter()
        try:
            fn()
        finally:
            dt = time.perf_counter() - t0
            numba.set_num_threads(before)
        self._record(n, dt)

    def _record(self, n: int, dt: float) -> None:
        if self._testing is None:
            self._left -= 1
            if self._left <= 0:   # time for a trial: the current choice, then the other
                self._times = {self.most: [], 1: []}
                self._testing = self.chosen
            return
        samples = self._times[n]
        samples.append(dt)
        if len(samples) < self.trial:
            return
        other = 1 if n == self.most else self.most
        if not self._times[other]:
            self._testing = other
            return
        fast = min(self._times, key=lambda k: float(np.median(self._times[k])))
        confirmed = fast == self.chosen
        self.chosen = fast
        self._gap = min(self.longest, self._gap * 2) if confirmed else self.first
        self._left = self._gap
        self._testing = None
