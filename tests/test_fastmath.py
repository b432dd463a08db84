"""spacearm._fastmath against glibc (issue 22): tanh's error bound over the whole range
and its special values, sin1 and cos1 on [-1, 1], sincos with range reduction and
sincos_shift against glibc and mpmath, that LLVM vectorises the tanh, that NSMCTC's
default (no libm) leaves a 10 s paper run within 1e-13 of the libm one, and that the
fixed-base closed form without libm stays within 1e-13 of its glibc backend, which
gives glibc's bits (a pure-Python RK4 on math.sin and math.cos)."""

from __future__ import annotations

import math
import platform

import numpy as np
import pytest

from spacearm._fastmath import (
    MAX_ULP,
    MAX_ULP_SHIFT,
    MAX_ULP_SINCOS,
    MAX_ULP_SINCOS_ANY,
    SHIFT_MAX,
    SINCOS_MAX,
    cos1_array,
    libm_cos_array,
    libm_sin_array,
    libm_tanh_array,
    sin1_array,
    sincos_array,
    sincos_shift_array,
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


# ---- sincos with range reduction, sincos_shift, and the closed form without libm

def _sincos_both(x):
    x = np.ascontiguousarray(x, dtype=float)
    s, c, gs, gc = (np.empty_like(x) for _ in range(4))
    sincos_array(x, s, c)
    libm_sin_array(x, gs)
    libm_cos_array(x, gc)
    return s, c, gs, gc


def _nearest_to_multiples_of_half_pi(k_max):
    """The doubles nearest to k pi/2 and their neighbours, 1 <= k <= k_max: where the
    reduction x - k pi/2 cancels most."""
    mp = pytest.importorskip("mpmath")
    with mp.workdps(60):
        v = np.array([float(k * mp.pi / 2) for k in range(1, k_max + 1)])
    return np.concatenate([v, np.nextafter(v, 0.0), np.nextafter(v, np.inf)])


SINCOS_GRIDS = {
    "unit": np.linspace(-1.0, 1.0, 200_001),
    "angles": np.linspace(-7.0, 7.0, 400_001),
    "phases": np.linspace(-100.0, 100.0, 400_001),
    "far": np.linspace(-SINCOS_MAX, SINCOS_MAX, 400_001),
    "tiny": np.geomspace(5e-324, 1e-3, 20_001),
    "random": np.random.default_rng(22).uniform(-40.0, 40.0, 200_000),
}


@pytest.mark.parametrize("grid", sorted(SINCOS_GRIDS) + ["near k pi/2"])
def test_sincos_error_bound(grid):
    g = (_nearest_to_multiples_of_half_pi(int(SINCOS_MAX / (math.pi / 2)))
         if grid == "near k pi/2" else SINCOS_GRIDS[grid])
    x = np.concatenate([g, -g])
    s, c, gs, gc = _sincos_both(x)
    for a, b in ((s, gs), (c, gc)):
        u = np.abs(a - b) / np.spacing(np.abs(b))
        assert u.max() <= MAX_ULP_SINCOS_ANY, (grid, u.max(), x[np.argmax(u)])
        assert np.mean(u == 0.0) > 0.75
    assert np.array_equal(np.signbit(s[gs != 0.0]), np.signbit(gs[gs != 0.0]))


def test_sincos_special_values():
    x = np.array([0.0, -0.0, np.inf, -np.inf, np.nan, SINCOS_MAX * 1.5, 1e300, -1e17])
    s, c, gs, gc = _sincos_both(x)
    assert s[0] == 0.0 and not np.signbit(s[0]) and c[0] == 1.0
    assert s[1] == 0.0 and np.signbit(s[1]) and c[1] == 1.0      # sin(-0) = -0
    assert np.all(np.isnan(s[2:5])) and np.all(np.isnan(c[2:5]))
    assert np.array_equal(s[5:], gs[5:]) and np.array_equal(c[5:], gc[5:])  # glibc beyond


def test_sincos_shift_against_the_exact_sum():
    """sin and cos of x + d from those of x, against mpmath at the exact sum."""
    mp = pytest.importorskip("mpmath")
    rng = np.random.default_rng(7)
    x = np.concatenate([rng.uniform(-4.0, 4.0, 6000), rng.uniform(-1.0, 1.0, 2000)])
    d = np.concatenate([rng.uniform(-SHIFT_MAX, SHIFT_MAX, 6000),
                        rng.uniform(-1e-3, 1e-3, 2000)])
    s, c = np.empty_like(x), np.empty_like(x)
    sincos_shift_array(x, d, s, c)
    with mp.workdps(40):
        ts = np.array([float(mp.sin(mp.mpf(a) + mp.mpf(b))) for a, b in zip(x, d)])
        tc = np.array([float(mp.cos(mp.mpf(a) + mp.mpf(b))) for a, b in zip(x, d)])
    s0, c0, gs, gc = _sincos_both(x + d)             # of the rounded sum
    for a, g, t in ((s, gs, ts), (c, gc, tc)):
        big = np.abs(t) >= 1.0 / 64.0
        u = np.abs(a[big] - t[big]) / np.spacing(np.abs(t[big]))
        ug = np.abs(g[big] - t[big]) / np.spacing(np.abs(t[big]))
        assert u.max() <= MAX_ULP_SHIFT, u.max()
        assert np.mean(u <= 1.0) > 0.97
        assert u.max() < ug.max()    # closer to the exact sum than glibc at fl(x + d)
        # near a zero of the result: absolute, within an ulp of 1/4 (glibc at the
        # rounded sum: half an ulp of x, up to 2.2e-16 here)
        assert np.max(np.abs(a[~big] - t[~big])) <= np.spacing(0.25)
    # beyond SHIFT_MAX: sincos of the rounded sum
    x, d = np.array([0.3, -2.0]), np.array([0.5, -1.0])
    sincos_shift_array(x, d, s[:2], c[:2])
    s2, c2, _, _ = _sincos_both(x + d)
    assert np.array_equal(s[:2], s2) and np.array_equal(c[:2], c2)


def _python_rk4(p, x, t, dt, tau, dist, steps):
    """RK4 of the fixed-base arm in interpreted Python on math.sin and math.cos (glibc):
    the generated accelerations and the disturbance run as plain Python functions."""
    from spacearm.disturbances import disturbed2
    from spacearm.models import _generated as gen

    acc, dis = gen.fb_accel.py_func, disturbed2.py_func
    q1, q2, w1, w2 = x
    out = []
    for k in range(steps):
        tk = t + k * dt
        h = 0.5 * dt
        u1, u2 = dis(tau, dist, tk)
        a1, a2 = acc(p, q1, q2, w1, w2, u1, u2)
        u1, u2 = dis(tau, dist, tk + h)
        b1, b2 = acc(p, q1 + h * w1, q2 + h * w2, w1 + h * a1, w2 + h * a2, u1, u2)
        c1, c2 = acc(p, q1 + h * (w1 + h * a1), q2 + h * (w2 + h * a2), w1 + h * b1,
                     w2 + h * b2, u1, u2)
        u1, u2 = dis(tau, dist, tk + dt)
        d1, d2 = acc(p, q1 + dt * (w1 + h * b1), q2 + dt * (w2 + h * b2), w1 + dt * c1,
                     w2 + dt * c2, u1, u2)
        q1, q2, w1, w2 = (
            q1 + dt / 6.0 * (w1 + 2.0 * (w1 + h * a1) + 2.0 * (w1 + h * b1) + (w1 + dt * c1)),
            q2 + dt / 6.0 * (w2 + 2.0 * (w2 + h * a2) + 2.0 * (w2 + h * b2) + (w2 + dt * c2)),
            w1 + dt / 6.0 * (a1 + 2.0 * b1 + 2.0 * c1 + d1),
            w2 + dt / 6.0 * (a2 + 2.0 * b2 + 2.0 * c2 + d2))
        out.append((q1, q2, w1, w2))
    return np.array(out)


def test_closed_form_backends_against_a_python_rk4():
    """The glibc backend's step is glibc's bits (an interpreted RK4 on math.sin,
    math.cos); the default (no libm) is within a few ulps of it."""
    from numba import njit

    from spacearm.models.backends import closed_form as cf

    @njit
    def fast_steps(p, x, t, dt, tau, dist, out):
        plant = cf.ClosedFixedPlant(cf.NO_TOPOLOGY, p, p)
        for k in range(out.shape[0]):
            cf.fixed_step(plant, x, t + k * dt, dt, tau, dist)
            out[k] = x

    @njit
    def glibc_steps(p, x, t, dt, tau, dist, out):
        plant = cf.ClosedFixedPlantGlibc(cf.NO_TOPOLOGY, p, p)
        for k in range(out.shape[0]):
            cf.fixed_step_glibc(plant, x, t + k * dt, dt, tau, dist)
            out[k] = x

    sc = load_scenario("paper")
    p = sc.plant.two_link.vector
    dist = sc.disturbance.vector(2)
    tau = np.array([3.0, -1.5])
    x0 = np.array([0.4, 1.3, 0.8, -2.5])     # q2 crosses pi/2: sincos reduces
    ref = _python_rk4(p, x0, 0.25, 1e-3, tau, dist, 600)
    got = np.empty((600, 4))
    glibc_steps(p, x0.copy(), 0.25, 1e-3, tau, dist, got)
    assert np.array_equal(got, ref)
    fast_steps(p, x0.copy(), 0.25, 1e-3, tau, dist, got)
    assert 0.0 < np.max(np.abs(got - ref)) <= 1e-14


def test_closed_form_model_without_libm():
    """CTC's model terms M a + C v + G: the default within a few ulps of glibc's."""
    from numba import njit

    from spacearm.models.backends import closed_form as cf

    @njit
    def both(p, Q, out):
        w = np.zeros(cf.MW_END)
        a = np.array([0.7, -1.1])
        for k in range(Q.shape[0]):
            m = cf.ClosedFixedModel(cf.NO_TOPOLOGY, p, w)
            cf.fixed_torque(m, Q[k, :2], Q[k, 2:], a, Q[k, 2:], out[k, :2])
            g = cf.ClosedFixedModelGlibc(cf.NO_TOPOLOGY, p, w)
            cf.fixed_torque_glibc(g, Q[k, :2], Q[k, 2:], a, Q[k, 2:], out[k, 2:])

    Q = np.random.default_rng(3).uniform(-4.0, 4.0, (20_000, 4))
    out = np.empty((20_000, 4))
    both(load_scenario("paper").plant.two_link.vector, Q, out)
    d = np.abs(out[:, :2] - out[:, 2:])
    # a torque is a sum of terms up to ~60 N m that cancel: bounded by ulps of that scale
    assert d.max() <= 8 * np.spacing(64.0), d.max()
    assert np.mean(d == 0.0) > 0.3


def test_paper_run_on_the_closed_form_without_libm():
    """A 10 s paper run of CTC without libm in the plant and the model against the
    glibc backend (one law: each law's kernel on the glibc backend is a cold compile;
    NSMCTC and SMC: benchmarks/README.md): states within 1e-13, torques within 1e-13
    of their peak, the paper's metrics within 1e-12 relative."""
    import dataclasses

    from spacearm.metrics import evaluate
    from spacearm.models.backends.closed_form import GLIBC

    sc = load_scenario("paper")
    ctrl = sc.controller("ctc")
    fast = run(sc, ctrl, trajectory="sine", t_final=10.0)
    glibc_sc = dataclasses.replace(sc, plant=sc.plant.using(GLIBC))
    glibc = run(glibc_sc, dataclasses.replace(ctrl, model=ctrl.model.using(GLIBC)),
                trajectory="sine", t_final=10.0)
    assert fast.success and glibc.success and len(fast.t) > 10_000
    for key in ("q", "qd"):
        assert np.max(np.abs(getattr(fast, key) - getattr(glibc, key))) <= 1e-13, key
    assert np.max(np.abs(fast.tau - glibc.tau)) <= 1e-13 * np.max(np.abs(glibc.tau))
    mf, mg = evaluate(fast), evaluate(glibc)
    for key in ("rmse", "max_abs_error", "peak_torque", "effort"):
        a, b = np.asarray(mf[key], float), np.asarray(mg[key], float)
        assert np.all(np.abs(a - b) <= 1e-12 * np.abs(b)), (key, a, b)
