"""Reference trajectories checked against numbers from outside their code.

* derivatives: central finite differences of q (for qd) and of qd (for qdd),
  whose error must shrink at second order (x4 when h is halved);
* the paper's sine: at rest at 0, then 55 and 85 deg at t = 5 s (section 4);
* quintic: passes through its waypoints at rest (zero velocity and
  acceleration);
* validation: bad inputs raise SpacearmError naming the argument.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from spacearm.trajectories import Quintic, SetPoint, Sine, Tabulated, Trajectory
from spacearm.validation import SpacearmError

H0 = 1e-3          # largest finite-difference step [s]
N_HALVINGS = 3     # h = H0, H0/2, H0/4, H0/8


def central(f, t, h, which):
    """Central difference of output ``which`` (0: q, 1: qd) of a trajectory."""
    return (f(t + h)[which] - f(t - h)[which]) / (2.0 * h)


def fd_errors(traj: Trajectory, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Max FD error of qd (from q) and of qdd (from qd), for h = H0 / 2^k."""
    _, qd, qdd = traj.evaluate(t)
    e_qd, e_qdd = [], []
    for k in range(N_HALVINGS + 1):
        h = H0 / 2**k
        e_qd.append(np.abs(central(traj.evaluate, t, h, 0) - qd).max())
        e_qdd.append(np.abs(central(traj.evaluate, t, h, 1) - qdd).max())
    return np.array(e_qd), np.array(e_qdd)


def assert_second_order(errors: np.ndarray) -> None:
    ratios = errors[:-1] / errors[1:]
    # error = c h^2 + O(h^4): halving h divides it by 4
    assert np.all((ratios > 3.8) & (ratios < 4.2)), ratios
    # and the derivative is right, not merely smooth: the error is small
    assert errors[-1] < 1e-6


def custom_quintic() -> Quintic:
    """Four waypoints, unequal segment durations (the 1/h scaling matters)."""
    return Quintic(times=(0.0, 1.5, 4.0, 5.0),
                   waypoints=((0.0, 0.0), (0.8, -0.4), (-0.3, 1.2), (0.5, 0.5)))


def interior_times(traj: Quintic, n: int = 400) -> np.ndarray:
    """Times inside the segments, away (> 2 H0) from every waypoint.

    At a waypoint the third derivative jumps, so the FD of qd across it is
    only first order: those points are excluded.
    """
    T = np.asarray(traj.times)
    t = np.linspace(T[0], T[-1], n)
    far = np.min(np.abs(t[:, None] - T[None, :]), axis=1) > 2 * H0
    return t[far]


# --------------------------------------------------------------------------
# derivatives against finite differences


@pytest.mark.parametrize("traj", [Sine.paper(), Sine(offset=(0.1, -0.2), amplitude=(0.3, 0.7),
                                                     period=2.5, phase=0.4)],
                         ids=["paper", "custom"])
def test_sine_derivatives_match_finite_differences(traj):
    t = np.linspace(0.0, 12.0, 301)
    e_qd, e_qdd = fd_errors(traj, t)
    assert_second_order(e_qd)
    assert_second_order(e_qdd)


@pytest.mark.parametrize("traj", [Quintic.paper(), custom_quintic()], ids=["paper", "custom"])
def test_quintic_derivatives_match_finite_differences(traj):
    t = interior_times(traj)
    e_qd, e_qdd = fd_errors(traj, t)
    assert_second_order(e_qd)
    assert_second_order(e_qdd)


def test_setpoint_derivatives_are_zero():
    traj = SetPoint((0.3, -1.1))
    t = np.linspace(-1.0, 10.0, 50)
    q, qd, qdd = traj.evaluate(t)
    np.testing.assert_array_equal(q, np.tile([0.3, -1.1], (t.size, 1)))
    np.testing.assert_array_equal(qd, 0.0)
    np.testing.assert_array_equal(qdd, 0.0)
    for h in (1e-2, 1e-3):
        np.testing.assert_array_equal(central(traj.evaluate, t, h, 0), 0.0)
        np.testing.assert_array_equal(central(traj.evaluate, t, h, 1), 0.0)


def _tabulated_sine(spacing: float) -> tuple[Tabulated, Sine]:
    s = Sine(offset=(0.2, -0.1), amplitude=(0.5, 0.9), period=3.0, phase=0.3)
    t = np.arange(0.0, 6.0 + spacing / 2, spacing)
    return Tabulated(t, *s.evaluate(t)), s


def test_tabulated_reproduces_samples_and_interpolates_linearly():
    tab, s = _tabulated_sine(0.05)
    q, qd, qdd = tab.evaluate(tab.t)
    np.testing.assert_allclose(q, tab.q, rtol=0, atol=1e-15)
    np.testing.assert_allclose(qd, tab.qd, rtol=0, atol=1e-15)
    np.testing.assert_allclose(qdd, tab.qdd, rtol=0, atol=1e-15)
    # a quarter of the way into each interval: 3/4 of the left + 1/4 of the right
    tq = tab.t[:-1] + 0.25 * np.diff(tab.t)
    q, _, _ = tab.evaluate(tq)
    np.testing.assert_allclose(q, 0.75 * tab.q[:-1] + 0.25 * tab.q[1:], rtol=0, atol=1e-14)
    # holds its end values outside the table
    q, qd, qdd = tab.evaluate([-3.0, 100.0])
    np.testing.assert_array_equal(q, tab.q[[0, -1]])
    np.testing.assert_array_equal(qd, tab.qd[[0, -1]])


def test_tabulated_derivatives_consistent_at_second_order_in_the_table_spacing():
    """For a smooth function sampled every D, at each interval's midpoint the
    FD slope of the linear interpolant of q and the interpolated qd both equal
    the true derivative up to O(D^2): their difference shrinks x4 when D is
    halved (likewise qdd against the FD of qd)."""
    err_qd, err_qdd = [], []
    for spacing in (0.04, 0.02, 0.01):
        tab, _ = _tabulated_sine(spacing)
        mid = tab.t[:-1] + 0.5 * np.diff(tab.t)
        h = spacing / 10  # inside one interval: the FD is the exact segment slope
        _, qd, qdd = tab.evaluate(mid)
        err_qd.append(np.abs(central(tab.evaluate, mid, h, 0) - qd).max())
        err_qdd.append(np.abs(central(tab.evaluate, mid, h, 1) - qdd).max())
    for errs in (np.array(err_qd), np.array(err_qdd)):
        ratios = errs[:-1] / errs[1:]
        assert np.all((ratios > 3.8) & (ratios < 4.2)), ratios
    assert err_qd[-1] < 1e-3


# --------------------------------------------------------------------------
# the paper's sine and the quintic's waypoints


def test_sine_paper_starts_at_rest_at_zero_and_reaches_55_and_85_deg():
    q, qd, qdd = Sine.paper().evaluate([0.0, 5.0, 10.0])
    np.testing.assert_allclose(q[0], [0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(qd[0], [0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(np.degrees(q[1]), [55.0, 85.0], rtol=1e-13)
    np.testing.assert_allclose(qd[1], [0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(q[2], [0.0, 0.0], atol=1e-15)   # period 10 s
    # the turning points are the extremes: [0, 55] and [0, 85] deg over a period
    qs, _, _ = Sine.paper().evaluate(np.linspace(0.0, 10.0, 1001))
    np.testing.assert_allclose(np.degrees(qs.max(axis=0)), [55.0, 85.0], rtol=1e-13)
    assert qs.min() > -1e-15


@pytest.mark.parametrize("traj", [Quintic.paper(), custom_quintic()], ids=["paper", "custom"])
def test_quintic_passes_through_waypoints_at_rest(traj):
    q, qd, qdd = traj.evaluate(np.asarray(traj.times))
    np.testing.assert_allclose(q, np.asarray(traj.waypoints), rtol=0, atol=1e-14)
    np.testing.assert_allclose(qd, 0.0, atol=1e-13)
    np.testing.assert_allclose(qdd, 0.0, atol=1e-12)
    # and just around each waypoint: continuous, velocity O(dt^2), acceleration O(dt)
    for tk, wk in zip(traj.times, traj.waypoints):
        for dt in (-1e-6, 1e-6):
            q, qd, qdd = traj.evaluate(tk + dt)
            np.testing.assert_allclose(q[0], wk, atol=1e-12)
            assert np.abs(qd).max() < 1e-9 and np.abs(qdd).max() < 1e-3


def test_quintic_paper_swing_and_segment_midpoint():
    traj = Quintic.paper()
    q, _, _ = traj.evaluate([2.5, 5.0])
    # s(1/2) = 10/8 - 15/16 + 6/32 = 1/2: half way at the segment's middle
    np.testing.assert_allclose(np.degrees(q[0]), [27.5, 42.5], rtol=1e-13)
    np.testing.assert_allclose(np.degrees(q[1]), [55.0, 85.0], rtol=1e-13)
    # peak velocity of a rest-to-rest quintic: 15/8 * distance / duration
    _, qd, _ = traj.evaluate([2.5])
    np.testing.assert_allclose(qd[0], 15 / 8 * np.radians([55.0, 85.0]) / 5.0, rtol=1e-13)


def test_quintic_holds_end_waypoints_outside_its_times():
    traj = custom_quintic()
    q, qd, qdd = traj.evaluate([-2.0, 7.0])
    np.testing.assert_allclose(q, [traj.waypoints[0], traj.waypoints[-1]], atol=1e-15)
    np.testing.assert_array_equal(qd, 0.0)
    np.testing.assert_array_equal(qdd, 0.0)


def test_call_is_evaluate_and_shapes():
    for traj in (Sine.paper(), Quintic.paper(), SetPoint((0.1, 0.2)), _tabulated_sine(0.1)[0]):
        out = traj(np.linspace(0, 3, 7))
        assert len(out) == 3 and all(a.shape == (7, 2) for a in out)
        for a, b in zip(out, traj.evaluate(np.linspace(0, 3, 7))):
            np.testing.assert_array_equal(a, b)
        assert all(a.shape == (1, 2) for a in traj(1.0))   # a scalar time


# --------------------------------------------------------------------------
# validation


@pytest.mark.parametrize("build, name", [
    (lambda: Quintic(times=(0.0, 2.0, 2.0), waypoints=((0, 0), (1, 1), (0, 0))), "times"),
    (lambda: Quintic(times=(0.0, 3.0, 2.0), waypoints=((0, 0), (1, 1), (0, 0))), "times"),
    (lambda: Quintic(times=(0.0, 1.0, 2.0), waypoints=((0, 0), (1, 1))), "waypoints"),
    (lambda: Quintic(times=(0.0,), waypoints=((0, 0),)), "waypoints"),
    (lambda: Quintic(times=(0.0, 1.0), waypoints=((0, 0), (1, 1, 1))), "waypoints[1]"),
    (lambda: Quintic(times=(0.0, math.nan), waypoints=((0, 0), (1, 1))), "times[1]"),
    (lambda: Sine(period=0.0), "period"),
    (lambda: Sine(period=-1.0), "period"),
    (lambda: Sine(amplitude=(1.0, 2.0, 3.0)), "amplitude"),
    (lambda: Sine(offset=(0.0, math.inf)), "offset[1]"),
    (lambda: Sine(phase=math.nan), "phase"),
    (lambda: SetPoint(()), "q"),
    (lambda: SetPoint("ab"), "q"),
    (lambda: Tabulated([0.0, 1.0, 1.0], np.zeros((3, 2)), np.zeros((3, 2)), np.zeros((3, 2))),
     "t"),
    (lambda: Tabulated([0.0, 2.0, 1.0], np.zeros((3, 2)), np.zeros((3, 2)), np.zeros((3, 2))),
     "t"),
    (lambda: Tabulated([0.0], np.zeros((1, 2)), np.zeros((1, 2)), np.zeros((1, 2))), "t"),
    (lambda: Tabulated([0.0, 1.0], np.zeros((3, 2)), np.zeros((2, 2)), np.zeros((2, 2))), "q"),
    (lambda: Tabulated([0.0, 1.0], np.zeros((2, 2)), np.zeros((2, 3)), np.zeros((2, 2))), "qd"),
    (lambda: Tabulated([0.0, 1.0], np.zeros((2, 2)), np.zeros((2, 2)), np.full((2, 2), np.nan)),
     "qdd"),
    (lambda: Sine.paper().evaluate(np.zeros((2, 2))), "t"),
    (lambda: Quintic.paper().evaluate([0.0, math.nan]), "t"),
], ids=lambda v: v if isinstance(v, str) else "")
def test_invalid_arguments_raise_naming_the_argument(build, name):
    with pytest.raises(SpacearmError) as info:
        build()
    msg = str(info.value)
    # the message starts with the argument's name, followed by ':' (or '[')
    assert msg.startswith(name) and msg[len(name)] in ":[", msg
