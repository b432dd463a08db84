"""The adaptive thread count (simulation/threads.py) picks the count that its
measurements find faster, and gives the calling thread its count back."""

import time

import numba
import pytest

from spacearm.simulation.threads import AdaptiveThreads

pytestmark = pytest.mark.skipif(numba.get_num_threads() < 2, reason="needs 2 threads")


def _work(slow_with: int):
    """A call that takes 2 ms with ``slow_with`` threads and 0.2 ms otherwise."""
    def fn():
        time.sleep(2e-3 if numba.get_num_threads() == slow_with else 2e-4)
    return fn


@pytest.mark.parametrize("slow_with", ["most", 1])
def test_it_settles_on_the_faster_count_and_trials_grow_rare(slow_with):
    chooser = AdaptiveThreads(trial=3, first=8, longest=64)
    slow = chooser.most if slow_with == "most" else 1
    fast = 1 if slow == chooser.most else chooser.most
    before = numba.get_num_threads()
    counts = []
    fn = _work(slow)
    for _ in range(300):
        counts.append(chooser._count())
        chooser(fn)
        assert numba.get_num_threads() == before
    assert chooser.chosen == fast
    # after the first trials, the slow count runs only in trials of 3 calls,
    # spaced by up to 64 calls: at most a few percent of the last 200 calls
    assert counts[-200:].count(slow) <= 3 * (200 // 64 + 1)


def test_it_follows_a_change_of_the_machine():
    chooser = AdaptiveThreads(trial=3, first=8, longest=32)
    for _ in range(100):
        chooser(_work(1))             # one thread slow: the full count wins
    assert chooser.chosen == chooser.most
    for _ in range(200):
        chooser(_work(chooser.most))  # now the full count is slow (a busy machine)
    assert chooser.chosen == 1
