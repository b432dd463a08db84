"""spacearm._fastmath against glibc (issue 22): tanh's error bound over the whole range
and its special values, sin1 and cos1 on [-1, 1], that LLVM vectorises the tanh, and
that NSMCTC's default (no libm) leaves a 10 s paper run within 1e-13 of the libm one."""

from __future__ import annotations

import math
import platform

import numpy as np
import pytest

from spacearm._fastmath import (
    MAX_ULP,
    MAX_ULP_SINCOS,
    cos1_array,
    libm_cos_array,
    libm_sin_array,
    libm_tanh_array,
    sin1_array,
    tanh_array,
)
from spacearm.scenarios import load_scenario, run


def _both(x):
    x = np.ascontiguousarray(x, dtype=float)
    fast, libm = np.empty_like(x), np.empty_like(x)
    tanh_array(x, fast)
    libm_tanh_array(x, libm)
    return fast, libm


def _ulps(fast, libm):
    nz = libm != 0.0
    assert np.all(fast[~nz] == 0.0)
    return np.abs(fast[nz] - libm[nz]) / np.spacing(np.abs(libm[nz]))


GRIDS = {
    "tiny": np.geomspace(5e-324, 1e-8, 200_001),
    "small": np.geomspace(1e-8, 0.1, 200_001),
    "moderate": np.linspace(0.1, 2.0, 400_001),      # the k = 0 / 1 / 2 switches of 2|x|/ln2
    "large": np.linspace(2.0, 25.0, 200_001),        # tanh rounds to 1 above 19.07
    "huge": np.geomspace(25.0, 1.7e308, 20_001),
    "random": np.random.default_rng(22).normal(0.0, 3.0, 200_000),
}


@pytest.mark.parametrize("grid", sorted(GRIDS))
def test_error_bound(grid):
    x = np.concatenate([GRIDS[grid], -GRIDS[grid]])
    fast, libm = _both(x)
    u = _ulps(fast, libm)
    assert u.max() <= MAX_ULP, (grid, u.max(), x[np.argmax(u)])
    assert np.all(np.abs(fast) <= 1.0)
    assert np.all(np.sign(fast) == np.sign(x))       # odd, no sign flips near 0


def test_error_mostly_within_one_ulp():
    x = np.linspace(-20.0, 20.0, 400_001)
    u = _ulps(*_both(x))
    assert np.mean(u <= 1.0) > 0.99


@pytest.mark.parametrize("fast, libm", [(sin1_array, libm_sin_array),
                                        (cos1_array, libm_cos_array)])
def test_sin_cos_on_the_unit_interval(fast, libm):
    g = np.concatenate([np.linspace(-1.0, 1.0, 400_001), np.geomspace(5e-324, 1.0, 20_001)])
    x = np.concatenate([g, -g, [0.0, -0.0]])
    a, b = np.empty_like(x), np.empty_like(x)
    fast(x, a)
    libm(x, b)
    u = np.abs(a - b) / np.spacing(np.abs(b))
    assert u.max() <= MAX_ULP_SINCOS
    assert np.mean(u == 0.0) > 0.85
    assert np.array_equal(np.signbit(a), np.signbit(b))


def test_special_values():
    x = np.array([0.0, -0.0, np.inf, -np.inf, np.nan, 5e-324, -5e-324, 1e-300, 19.5, 1e308])
    fast, _ = _both(x)
    assert fast[0] == 0.0 and math.copysign(1.0, fast[0]) == 1.0
    assert fast[1] == 0.0 and math.copysign(1.0, fast[1]) == -1.0   # tanh(-0) = -0
    assert fast[2] == 1.0 and fast[3] == -1.0
    assert math.isnan(fast[4])
    assert fast[5] == 5e-324 and fast[6] == -5e-324 and fast[7] == 1e-300  # tanh(x) = x
    assert fast[8] == 1.0 and fast[9] == 1.0
    assert math.tanh(19.5) == 1.0


@pytest.mark.skipif(platform.machine() not in ("x86_64", "AMD64"), reason="x86 asm")
def test_vectorised():
    from numba import njit

    fresh = njit(error_model="numpy")(tanh_array.py_func)   # uncached: inspectable
    x = np.zeros(4)
    fresh(x, x)
    asm = fresh.inspect_asm(fresh.signatures[0])
    assert "divpd" in asm          # packed division: LLVM vectorised the loop


@pytest.mark.parametrize("over", [{}, {"variant": "additive"}, {"variant": "literal"}])
def test_paper_run_within_1e13_of_libm(over):
    sc = load_scenario("paper")
    fast, libm = (run(sc, sc.controller("nsmctc", libm=t, **over), trajectory="sine",
                      t_final=10.0) for t in (False, True))
    assert len(fast.t) == len(libm.t) > 10_000
    for key in ("q", "qd"):
        a, b = getattr(fast, key), getattr(libm, key)
        assert np.max(np.abs(a - b)) <= 1e-13, key
    # tau carries the stiff sliding feed-forward (Lambda_N = 2000 1/s): a few ulps of
    # s reach it multiplied, so its bound is relative to its size (|tau| ~ 30 N m)
    da = np.max(np.abs(fast.tau - libm.tau))
    assert da <= 1e-13 * np.max(np.abs(libm.tau)), da


def test_libm_flag_checked():
    from spacearm.validation import SpacearmError

    sc = load_scenario("paper")
    with pytest.raises(SpacearmError, match="libm: expected true or false"):
        sc.controller("nsmctc", libm="yes")
