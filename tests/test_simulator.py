"""The closed-loop simulator checked against numbers from outside its code.

References: scipy's DOP853 (rtol = atol = 1e-13) on the plant's Python
``forward_dynamics``, the analytic solution of CTC's linear error dynamics,
and hand recomputation of PD torques from the logged states.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from spacearm import (
    CTC,
    PD,
    Actuator,
    ArmParams,
    FixedBaseArm,
    FreeFloatingArm,
    JointLimits,
    Sensor,
    SetPoint,
    Sine,
    SineDisturbance,
    simulate,
    simulate_batch,
)
from spacearm.simulation import kernel
from spacearm.validation import SpacearmError

TOL = dict(rtol=1e-13, atol=1e-13)
X0 = np.array([0.3, -0.4, 0.5, -0.8])   # a generic fixed-base state


@pytest.fixture(scope="module")
def arm():
    return FixedBaseArm()


def zero_pd(model, ts):
    """Open loop: PD with zero gains, tau = 0."""
    return PD(model, sample_time=ts, kp=0.0, kd=0.0)


def fixed_rhs(plant, tau_of_t):
    def f(t, x):
        return np.concatenate([x[2:], plant.forward_dynamics(x[:2], x[2:], tau_of_t(t))])
    return f


def reference_solution(plant, x0, t_eval, tau_of_t=lambda t: np.zeros(2), dense=False):
    t_eval = np.asarray(t_eval, float)
    sol = solve_ivp(fixed_rhs(plant, tau_of_t), (t_eval[0], t_eval[-1]), np.asarray(x0, float),
                    method="DOP853", t_eval=t_eval, dense_output=dense, **TOL)
    assert sol.success
    return sol


def held_period(plant, x, t, ts, tau):
    """The state after one control period under the held torque ``tau``."""
    tau = np.array(tau, float)
    return reference_solution(plant, x, [t, t + ts], lambda _t: tau).y[:, -1]


def pd_torque(kp, kd, q, qd, q_ref, qd_ref):
    """Eq. (23)'s PD part by hand: tau = -Kp e - Kd e', e = q - q_d."""
    return -np.asarray(kp) * (q - q_ref) - np.asarray(kd) * (qd - qd_ref)


def first_crossing(sol, g, t0, t1, step=1e-5):
    """First time the scalar g(x) >= 0 on a dense solution (grid search)."""
    t = np.arange(t0, t1, step)
    vals = np.array([g(x) for x in sol.sol(t).T])
    k = np.argmax(vals >= 0)
    assert vals[k] >= 0
    return t[k]


# --------------------------------------------------------------------------
# (1) RK4 is fourth order


def test_rk4_is_fourth_order_against_dop853(arm):
    ts = 0.02
    ctrl = zero_pd(arm, ts)
    ref = SetPoint((0.0, 0.0))
    errs = []
    for n_sub in (1, 2, 4, 8, 16):
        r = simulate(arm, ctrl, ref, 2.0, ts / n_sub, x0=X0)
        assert r.success and r.meta["n_sub"] == n_sub
        np.testing.assert_array_equal(r.tau, 0.0)
        if n_sub == 1:
            exact = reference_solution(arm, X0, r.t).y.T
        errs.append(np.abs(r.x - exact).max())
    errs = np.array(errs)
    order = np.log2(errs[:-1] / errs[1:])
    print("RK4 errors", errs, "observed order", order)
    assert np.all((order >= 3.7) & (order <= 4.3)), order
    assert errs[-1] < 1e-8


# --------------------------------------------------------------------------
# (2) zero-order hold


def test_zero_order_hold_matches_held_torque_integration(arm):
    """Each control period is the plant under the sample's torque held
    constant (10 RK4 steps of 1 ms inside a 10 ms sample)."""
    ts, dt = 0.01, 0.001
    ctrl = PD(arm, sample_time=ts, kp=(60.0, 40.0), kd=(8.0, 6.0))
    ref = Sine.paper()
    x0 = np.array([0.2, -0.1, 0.0, 0.3])
    r = simulate(arm, ctrl, ref, 0.3, dt, x0=x0)
    assert r.success and r.meta["n_sub"] == 10
    # the torque is computed once per sample, from the sampled state
    np.testing.assert_allclose(r.tau, pd_torque(ctrl.kp, ctrl.kd, r.q, r.qd, r.q_ref, r.qd_ref),
                               rtol=0, atol=1e-12)
    worst, worst_continuous = 0.0, math.inf
    for k in range(len(r.t) - 1):
        nxt = held_period(arm, r.x[k], r.t[k], ts, r.tau[k])
        worst = max(worst, np.abs(nxt - r.x[k + 1]).max())
    # the same period with the torque recomputed continuously (no hold) is
    # visibly different: the comparison above can tell the two apart
    for k in (1, 5, 10):
        def tau_continuous(t, x):
            qr, qdr, _ = ref.evaluate(t)
            return pd_torque(ctrl.kp, ctrl.kd, x[:2], x[2:], qr[0], qdr[0])
        sol = solve_ivp(lambda t, x: np.concatenate(
            [x[2:], arm.forward_dynamics(x[:2], x[2:], tau_continuous(t, x))]),
            (r.t[k], r.t[k] + ts), r.x[k], method="DOP853", **TOL)
        worst_continuous = min(worst_continuous, np.abs(sol.y[:, -1] - r.x[k + 1]).max())
    print("ZOH: worst period error", worst, "continuous-torque difference", worst_continuous)
    assert worst < 1e-10
    assert worst_continuous > 1e3 * worst


# --------------------------------------------------------------------------
# (3) CTC on a perfect model: e'' + Kd e' + Kp e = 0


def linear_error(t, kp, kd, e0, ed0):
    """Analytic solution of e'' + kd e' + kp e = 0 (distinct roots)."""
    lam = np.roots([1.0, kd, kp]).astype(complex)
    c = np.linalg.solve(np.array([[1.0, 1.0], lam]), np.array([e0, ed0], complex))
    return (np.exp(np.outer(t, lam)) @ c).real


def ctc_error_vs_analytic(plant, ts, kp, kd, t_final=3.0):
    e0, ed0 = np.array([0.1, -0.15]), np.array([0.3, 0.2])
    ref = Sine.paper()
    ctrl = CTC(plant, sample_time=ts, kp=kp, kd=kd)
    qr, qdr, _ = ref.evaluate(0.0)
    q0, qd0 = qr[0] + e0, qdr[0] + ed0
    x0 = plant.start_state(q0, qd0)   # a floating base at zero momentum
    r = simulate(plant, ctrl, ref, t_final, x0=x0)
    assert r.success
    analytic = np.column_stack([linear_error(r.t, kp[j], kd[j], e0[j], ed0[j])
                                for j in range(2)])
    return np.abs(r.e - analytic).max()


@pytest.mark.parametrize("kp, kd", [((12.5, 12.5), (12.5, 12.5)), ((100.0, 60.0), (8.0, 5.0))],
                         ids=["paper-overdamped", "underdamped"])
def test_ctc_error_follows_linear_dynamics(arm, kp, kd):
    """On a plant identical to its model the only departure from the linear
    error ODE is the zero-order hold, an O(Ts) effect: the error vs the
    analytic solution is below 1e-4 rad at Ts = 0.1 ms and ten times larger
    at Ts = 1 ms (first order in Ts, so nothing else is left)."""
    err_fine = ctc_error_vs_analytic(arm, 1e-4, kp, kd)
    err_coarse = ctc_error_vs_analytic(arm, 1e-3, kp, kd)
    print("CTC vs analytic:", err_coarse, "(1 ms)", err_fine, "(0.1 ms)")
    assert err_fine < 1e-4
    assert 8.0 < err_coarse / err_fine < 12.0


def test_ctc_free_floating_gim_model_follows_linear_dynamics():
    """With zero momentum the GIM model is exact (H* qdd + C* qd = tau):
    CTC on it gives the same linear error dynamics on the free-floating plant."""
    plant = FreeFloatingArm()
    err = ctc_error_vs_analytic(plant, 2e-4, (12.5, 12.5), (12.5, 12.5), t_final=2.0)
    print("free-floating CTC vs analytic:", err)
    assert err < 2e-4


# --------------------------------------------------------------------------
# (4) divergence, (5) joint limits


def assert_truncated_and_finite(r):
    n = len(r.t)
    for a in (r.q, r.qd, r.tau, r.q_ref, r.qd_ref, r.qdd_ref, r.x):
        assert a.shape[0] == n
        assert np.all(np.isfinite(a))
    for v in r.internals.values():
        assert v.shape == (n,)
    assert math.isfinite(r.t_fail)
    if n:
        # the failure happened in the period after the last logged sample
        np.testing.assert_allclose(r.t_fail, r.t[-1] + r.sample_time, rtol=0, atol=1e-12)
    assert f"t = {r.t_fail:.4f} s" in r.message


def test_divergence_stops_cleanly(arm):
    """Stiff PD gains held over a long sample: stable in continuous time
    (the same gains at 1 ms converge), unstable at 50 ms."""
    ref = SetPoint((0.5, 0.5))
    x0 = np.array([0.45, 0.55, 0.0, 0.0])
    stable = simulate(arm, PD(arm, sample_time=1e-3, kp=1000.0, kd=20.0), ref, 2.0, x0=x0)
    assert stable.success and stable.status == kernel.STATUS_OK
    assert np.abs(stable.e[-1]).max() < 0.05
    r = simulate(arm, PD(arm, sample_time=0.05, kp=1000.0, kd=20.0), ref, 5.0, 0.005, x0=x0)
    assert not r.success
    assert r.status in (kernel.STATUS_NONFINITE, kernel.STATUS_BOUND)
    assert "diverged" in r.message
    assert len(r.t) >= 3 and r.t_fail < 5.0
    assert_truncated_and_finite(r)


def test_nonfinite_torque_is_not_logged(arm):
    """A torque that is not a number at the first sample (here: a controller
    state holding a NaN weight): the run fails at t0 and logs nothing (no NaN
    in the returned arrays)."""
    from spacearm.controllers import NSMCTC

    ctrl = NSMCTC(arm, sample_time=0.01)
    state = ctrl.initial_state()
    state[8] = np.nan  # the first network weight of joint 1
    r = simulate(arm, ctrl, SetPoint((0.5, 0.5)), 1.0, x0=np.array([0.6, 0.55, 0.0, 0.0]),
                 controller_state=state)
    assert not r.success and r.status == kernel.STATUS_NONFINITE
    assert len(r.t) == 0 and r.tau.shape == (0, 2)
    assert r.t_fail == 0.0 and "t = 0.0000 s" in r.message


def test_bound_is_configurable_and_timed(arm):
    """The arm falling freely under gravity: |qd| passes 2 rad/s within a
    second; the run stops in the period where DOP853 says it does."""
    ts, bound = 0.01, 2.0
    ctrl = zero_pd(arm, ts)
    x0 = np.zeros(4)
    free = simulate(arm, ctrl, SetPoint((0.0, 0.0)), 1.0, 1e-3, x0=x0)
    assert free.success and np.abs(free.x).max() > bound
    r = simulate(arm, ctrl, SetPoint((0.0, 0.0)), 1.0, 1e-3, x0=x0, bound=bound)
    assert not r.success and r.status == kernel.STATUS_BOUND
    assert f"bound {bound:g}" in r.message
    assert_truncated_and_finite(r)
    assert np.abs(r.x).max() <= bound
    sol = reference_solution(arm, x0, [0.0, 1.0], dense=True)
    t_cross = first_crossing(sol, lambda x: np.abs(x).max() - bound, 0.0, 1.0)
    assert r.t_fail - ts < t_cross <= r.t_fail + 1e-9


@pytest.mark.parametrize("limits, joint", [
    (JointLimits(upper=(math.inf, 0.3)), 2),
    (JointLimits(lower=(-0.5, -math.inf)), 1),
])
def test_joint_limits_stop_the_run(arm, limits, joint):
    ts = 0.01
    x0 = np.zeros(4)
    r = simulate(arm, zero_pd(arm, ts), SetPoint((0.0, 0.0)), 2.0, 1e-3, x0=x0, limits=limits)
    assert not r.success and r.status == kernel.STATUS_JOINT_LIMIT
    assert r.joint == joint - 1
    assert re.search(rf"\bjoint {joint}\b", r.message), r.message
    assert_truncated_and_finite(r)
    lower, upper = limits.bounds(2)   # per joint (a default is one number for all)
    lo, hi = lower[joint - 1], upper[joint - 1]
    assert np.all((r.q[:, joint - 1] >= lo) & (r.q[:, joint - 1] <= hi))
    sol = reference_solution(arm, x0, [0.0, 2.0], dense=True)
    t_cross = first_crossing(
        sol, lambda x: max(lo - x[joint - 1], x[joint - 1] - hi), 0.0, 2.0)
    assert r.t_fail - ts < t_cross <= r.t_fail + 1e-9


# --------------------------------------------------------------------------
# (6) sensor: delay and noise


@pytest.mark.parametrize("delay", [0, 1, 3])
def test_sensor_delay_uses_states_d_samples_earlier(arm, delay):
    ctrl = PD(arm, sample_time=0.01, kp=(30.0, 20.0), kd=(5.0, 4.0))
    x0 = np.array([0.2, -0.2, 0.1, 0.0])
    r = simulate(arm, ctrl, Sine.paper(), 1.0, 0.005, x0=x0, sensor=Sensor(delay=delay))
    assert r.success
    src = np.maximum(np.arange(len(r.t)) - delay, 0)   # before d samples: the first one
    # the reference is the current one; only the measurement is late
    expected = pd_torque(ctrl.kp, ctrl.kd, r.q[src], r.qd[src], r.q_ref, r.qd_ref)
    np.testing.assert_allclose(r.tau, expected, rtol=0, atol=1e-12)
    if delay:
        undelayed = pd_torque(ctrl.kp, ctrl.kd, r.q, r.qd, r.q_ref, r.qd_ref)
        assert np.abs(r.tau - undelayed).max() > 1e-3


def _noisy_run(arm, sensor):
    ctrl = PD(arm, sample_time=0.002, kp=(50.0, 40.0), kd=(5.0, 4.0))
    r = simulate(arm, ctrl, Sine.paper(), 4.0, x0=np.array([0.0, 0.0, 0.0, 0.0]), sensor=sensor)
    assert r.success
    clean = pd_torque(ctrl.kp, ctrl.kd, r.q, r.qd, r.q_ref, r.qd_ref)
    return r, ctrl, clean - r.tau   # = Kp n_q + Kd n_qd


def test_sensor_noise_statistics_and_seed(arm):
    std_q = np.array([1e-3, 3e-3])
    r1, ctrl, dev = _noisy_run(arm, Sensor(noise_q=tuple(std_q), seed=11))
    n_q = dev / np.asarray(ctrl.kp)           # the noise the controller saw
    n = n_q.shape[0]
    assert n == 2001
    np.testing.assert_allclose(n_q.std(axis=0), std_q, rtol=0.1)
    assert np.all(np.abs(n_q.mean(axis=0)) < 4 * std_q / math.sqrt(n))
    assert abs(np.corrcoef(n_q.T)[0, 1]) < 0.1
    # rate noise, through Kd
    _, ctrl, dev = _noisy_run(arm, Sensor(noise_qd=(0.0, 0.02), seed=11))
    np.testing.assert_allclose(dev[:, 0], 0.0, atol=1e-12)
    np.testing.assert_allclose((dev[:, 1] / ctrl.kd[1]).std(), 0.02, rtol=0.1)
    # reproducible for a seed, different for another
    r2, _, _ = _noisy_run(arm, Sensor(noise_q=tuple(std_q), seed=11))
    r3, _, _ = _noisy_run(arm, Sensor(noise_q=tuple(std_q), seed=12))
    np.testing.assert_array_equal(r1.tau, r2.tau)
    np.testing.assert_array_equal(r1.x, r2.x)
    assert np.abs(r1.tau - r3.tau).max() > 1e-2


# --------------------------------------------------------------------------
# (7) actuator


@pytest.mark.parametrize("actuator, applied", [
    (Actuator(tau_max=(5.0, 3.0)), lambda raw: np.clip(raw, [-5.0, -3.0], [5.0, 3.0])),
    (Actuator(effectiveness=(0.5, 0.8)), lambda raw: raw * [0.5, 0.8]),
    # loss of effectiveness first, then the drive's limit
    (Actuator(effectiveness=(0.5, 0.25), tau_max=8.0),
     lambda raw: np.clip(raw * [0.5, 0.25], -8.0, 8.0)),
], ids=["saturation", "effectiveness", "both"])
def test_actuator(arm, actuator, applied):
    ctrl = PD(arm, sample_time=0.01, kp=(100.0, 100.0), kd=(20.0, 20.0))
    x0 = np.array([-0.4, 0.5, 0.0, 0.0])
    r = simulate(arm, ctrl, Sine.paper(), 1.0, 0.001, x0=x0, actuator=actuator)
    assert r.success
    raw = pd_torque(ctrl.kp, ctrl.kd, r.q, r.qd, r.q_ref, r.qd_ref)
    np.testing.assert_allclose(r.tau, applied(raw), rtol=0, atol=1e-12)
    assert np.all(np.abs(r.tau) <= np.asarray(actuator.tau_max))
    assert np.abs(r.tau - raw).max() > 1.0          # the actuator did something
    # and the plant received the applied torque, not the commanded one
    nxt = held_period(arm, r.x[0], r.t[0], ctrl.sample_time, r.tau[0])
    np.testing.assert_allclose(r.x[1], nxt, rtol=0, atol=1e-8)


# --------------------------------------------------------------------------
# (8) batch


def test_batch_equals_single_runs():
    plants = [FixedBaseArm(ArmParams(m=(1.0 + 0.1 * b, 1.0 - 0.05 * b), g=9.8 - 0.2 * b))
              for b in range(8)]
    nominal = FixedBaseArm()
    ctrls = [CTC(nominal, sample_time=1e-3, kp=(10.0 + b, 12.5), kd=(12.5, 5.0 + b))
             for b in range(8)]
    x0s = [np.array([0.05 * b, -0.02 * b, 0.0, 0.1]) for b in range(8)]
    dists = [SineDisturbance(amplitude=(0.01 * b, 0.2), omega=(1.0 + b, 2.0)) for b in range(8)]
    ref = Sine.paper()
    batch = simulate_batch(plants, ctrls, ref, 1.0, x0=x0s, disturbance=dists)
    assert len(batch) == 8
    for b in range(8):
        single = simulate(plants[b], ctrls[b], ref, 1.0, x0=x0s[b], disturbance=dists[b])
        rb = batch[b]
        assert rb.success and single.success and rb.status == single.status
        np.testing.assert_array_equal(rb.t, single.t)
        np.testing.assert_allclose(rb.x, single.x, rtol=0, atol=1e-12)
        np.testing.assert_allclose(rb.tau, single.tau, rtol=0, atol=1e-12)
        for name, v in single.internals.items():
            np.testing.assert_allclose(rb.internals[name], v, rtol=0, atol=1e-12)
        np.testing.assert_allclose(rb.controller_state, single.controller_state, atol=1e-12)
        assert rb.plant is plants[b] and rb.controller is ctrls[b]
    # the runs did differ (each took its own parameters)
    assert np.abs(batch[0].x - batch[7].x).max() > 1e-3


@pytest.mark.parametrize("plants, ctrls, name", [
    (lambda a: [a, a], lambda a: [PD(a), CTC(a)], "controllers"),
    (lambda a: [a, a], lambda a: [PD(a, sample_time=1e-3), PD(a, sample_time=2e-3)],
     "controllers"),
    (lambda a: [a, FreeFloatingArm()], lambda a: PD(a), "plants"),
    (lambda a: [a, a], lambda a: [PD(a)] * 3, "controllers"),
    (lambda a: [a, "arm"], lambda a: PD(a), "plant"),
    (lambda a: a, lambda a: "pd", "controller"),
])
def test_batch_rejects_mixed_inputs(arm, plants, ctrls, name):
    with pytest.raises(SpacearmError, match=rf"^{name}\b"):
        simulate_batch(plants(arm), ctrls(arm), Sine.paper(), 0.1)


def test_batch_per_run_list_lengths_are_checked(arm):
    with pytest.raises(SpacearmError, match=r"^x0\b"):
        simulate_batch([arm, arm], PD(arm), Sine.paper(), 0.1,
                       x0=[np.zeros(4), np.zeros(4), np.zeros(4)])
    with pytest.raises(SpacearmError, match=r"^disturbance\b"):
        simulate_batch([arm, arm], PD(arm), Sine.paper(), 0.1,
                       disturbance=[SineDisturbance.none()])


# --------------------------------------------------------------------------
# (9) disturbance sign: M qdd + h + T_d = tau  (eq. 2)


def test_constant_disturbance_enters_with_a_minus_sign(arm):
    b = 0.7
    ts = 1e-3
    dist = SineDisturbance(amplitude=(0.0, 0.0), bias=(0.0, b))
    r = simulate(arm, zero_pd(arm, ts), SetPoint((0.0, 0.0)), 0.5, x0=X0, disturbance=dist)
    assert r.success
    np.testing.assert_array_equal(r.tau, 0.0)
    # acceleration at t1 from a central difference of the logged rates
    qdd_fd = (r.qd[2] - r.qd[0]) / (2 * ts)
    minus = arm.forward_dynamics(r.q[1], r.qd[1], [0.0, -b])
    plus = arm.forward_dynamics(r.q[1], r.qd[1], [0.0, b])
    np.testing.assert_allclose(qdd_fd, minus, rtol=0, atol=1e-4)
    assert np.abs(qdd_fd - plus).max() > 0.1
    # and the whole run is the plant under tau = -T_d
    exact = reference_solution(arm, X0, r.t, lambda t: np.array([0.0, -b])).y.T
    np.testing.assert_allclose(r.x, exact, rtol=0, atol=1e-9)


def test_time_varying_disturbance_acts_inside_rk4_stages(arm):
    """T_d(t) is evaluated at the RK4 stage times: the run agrees with DOP853
    at RK4 accuracy, ~1e-9 at dt = 1 ms (holding T_d over each 1 ms step
    instead moves the state at t = 1 s by 2e-3, measured with DOP853)."""
    dist = SineDisturbance(amplitude=(0.3, -0.5), omega=(2.0, 5.0), phase=(0.1, 1.0),
                           bias=(0.05, 0.0))
    ts = 0.01
    r = simulate(arm, zero_pd(arm, ts), SetPoint((0.0, 0.0)), 1.0, 1e-3, x0=X0,
                 disturbance=dist)
    exact = reference_solution(arm, X0, r.t, lambda t: -dist.evaluate(t)[0]).y.T
    err = np.abs(r.x - exact).max()
    print("time-varying disturbance vs DOP853:", err)
    assert err < 1e-8


# --------------------------------------------------------------------------
# (10) free-floating plant through the same simulate


def test_free_floating_plant_runs_and_controller_sees_only_joints():
    plant = FreeFloatingArm()
    ctrl = PD(plant, sample_time=0.01, kp=(20.0, 15.0), kd=(6.0, 5.0))
    ref = Sine.paper()
    x0 = plant.closed_form.zero_momentum_state([0.2, -0.3], [0.1, 0.0],
                                               base_pose=(0.4, -0.2, 0.3))
    r = simulate(plant, ctrl, ref, 1.0, 2e-3, x0=x0)
    assert r.success
    n = len(r.t)
    assert r.x.shape == (n, 10) and r.q.shape == (n, 2) and r.qd.shape == (n, 2)
    np.testing.assert_array_equal(r.q, r.x[:, 3:5])
    np.testing.assert_array_equal(r.qd, r.x[:, 8:10])
    # the torque is a function of the joints alone (the base state is
    # nonzero and moving, and does not enter)
    assert np.abs(r.x[:, :3]).min() > 0 and np.abs(r.x[:, 5:8]).max() > 1e-3
    np.testing.assert_allclose(r.tau, pd_torque(ctrl.kp, ctrl.kd, r.q, r.qd, r.q_ref, r.qd_ref),
                               rtol=0, atol=1e-12)
    # the plant's state against DOP853 on the free-floating dynamics, held torque
    for k in (0, 20, 60):
        tau = r.tau[k]
        sol = solve_ivp(lambda t, x, tau=tau: np.concatenate(
            [x[5:], plant.forward_dynamics(x[:5], x[5:], tau)]),
            (r.t[k], r.t[k] + ctrl.sample_time), r.x[k], method="DOP853", **TOL)
        np.testing.assert_allclose(r.x[k + 1], sol.y[:, -1], rtol=0, atol=1e-10)
    # nothing acts on the base: momentum stays zero
    for k in range(0, n, 10):
        p, L = plant.momentum(r.x[k, :5], r.x[k, 5:])
        assert np.abs(p).max() < 1e-10 and np.abs(L).max() < 1e-10


# --------------------------------------------------------------------------
# (11) argument validation


@pytest.mark.parametrize("kwargs, name", [
    (dict(dt=3e-3), "dt"),                 # 10 ms is not a multiple of 3 ms
    (dict(dt=0.02), "dt"),                 # dt longer than the sample time
    (dict(dt=-1e-3), "dt"),
    (dict(t_final=-1.0), "t_final"),
    (dict(t_final=0.0), "t_final"),
    (dict(t_final=1e-3), "t_final"),       # less than one sample period
    (dict(t_final=math.nan), "t_final"),
    (dict(x0=np.zeros(3)), "x0"),
    (dict(x0=np.zeros(10)), "x0"),
    (dict(x0=np.array([0.0, math.nan, 0.0, 0.0])), "x0"),
    (dict(reference=lambda t: t), "reference"),
    (dict(reference=(0.0, 0.0)), "reference"),
    (dict(bound=-1.0), "bound"),
    (dict(log_every=0), "log_every"),
    (dict(sensor="noisy"), "sensor"),
    (dict(limits=(0.0, 1.0)), "limits"),
    (dict(t0=math.inf), "t0"),
])
def test_simulate_validates_arguments(arm, kwargs, name):
    args = dict(reference=Sine.paper(), t_final=0.1)
    args.update(kwargs)
    ref, t_final = args.pop("reference"), args.pop("t_final")
    with pytest.raises(SpacearmError, match=rf"^{name}\b"):
        simulate(arm, PD(arm, sample_time=0.01), ref, t_final, **args)


def test_x0_as_plain_list_or_tuple(arm):
    """One state given as a list (or tuple) of numbers is the state of the run."""
    ctrl = zero_pd(arm, 0.01)
    ref = SetPoint((0.0, 0.0))
    a = simulate(arm, ctrl, ref, 0.1, x0=X0)
    for x0 in (list(X0), tuple(X0)):
        b = simulate(arm, ctrl, ref, 0.1, x0=x0)
        np.testing.assert_array_equal(a.x, b.x)


def test_log_every_subsamples_the_same_run(arm):
    ctrl = PD(arm, sample_time=0.01)
    full = simulate(arm, ctrl, Sine.paper(), 1.0, x0=X0)
    sparse = simulate(arm, ctrl, Sine.paper(), 1.0, x0=X0, log_every=7)
    np.testing.assert_array_equal(sparse.t, full.t[::7])
    np.testing.assert_array_equal(sparse.x, full.x[::7])
    np.testing.assert_array_equal(sparse.tau, full.tau[::7])
