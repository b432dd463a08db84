"""spacearm._jit.Linked: compiled functions called through a slot, not linked in.

The tree backends' plant step and model torque are compiled once and called
by every kernel through a process-wide symbol (issue 24, compile time); a
call before the slot is filled must raise, not crash, and a call with other
types must fail to compile, naming the function.
"""

import numpy as np
import pytest
from numba import njit, types
from numba.core.errors import TypingError

from spacearm._jit import Linked, jit, linked_call

F1 = types.Array(types.float64, 1, "C")


@jit(nrt=False)
def _fill(a, x):
    for i in range(a.shape[0]):
        a[i] = x * (i + 1)


def test_a_linked_call_runs_the_function():
    linked = Linked(_fill, (F1, types.float64), "test.fill_runs")
    call = linked_call(linked)

    @njit
    def caller(a):
        call(a, 2.5)
        return a.sum()

    a = np.zeros(4)
    assert caller(a) == 2.5 * (1 + 2 + 3 + 4)
    np.testing.assert_array_equal(a, [2.5, 5.0, 7.5, 10.0])


def test_an_empty_slot_raises_instead_of_crashing():
    linked = Linked(_fill, (F1, types.float64), "test.fill_empty")
    call = linked_call(linked)

    @njit
    def caller(a):
        call(a, 1.0)

    caller(np.zeros(2))            # typing filled the slot
    linked._default()              # as in a process that loaded `caller` from the cache
    linked._filled = False         # without preparing the slot
    with pytest.raises(RuntimeError, match="unresolved symbol"):
        caller(np.zeros(2))
    linked.ready()
    a = np.zeros(2)
    caller(a)
    np.testing.assert_array_equal(a, [1.0, 2.0])


def test_other_types_fail_to_compile_naming_the_function():
    linked = Linked(_fill, (F1, types.float64), "test.fill_types")
    call = linked_call(linked)

    @njit
    def caller(a):
        call(a[::2], 1.0)          # a strided view: not the compiled signature

    with pytest.raises(TypingError, match="spacearm.linked.test.fill_types"):
        caller(np.zeros(4))
