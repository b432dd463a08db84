"""The pose sensor and the target's MEKF (mission/sensing.py, estimation.py).

Consistency by Monte Carlo (Bar-Shalom, Li & Kirubarajan 2001, section 5.4):
over N = 50 seeded runs, each started from an estimate drawn from its own
initial covariance, the average NEES of the 12-dimensional error at each
check time is chi^2(12 N) / N distributed for a consistent filter; its 95 %
bounds come from scipy.stats.chi2, outside the code under test.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import expm
from scipy.spatial.transform import Rotation
from scipy.stats import chi2

from spacearm.mission.estimation import (
    TargetFilter,
    estimator_from_table,
    van_loan,
)
from spacearm.mission.sensing import PoseSensor, fixed_pose, pose_sensor_from_table
from spacearm.mission.target import Fixture, Target
from spacearm.scenarios.schema import ScenarioError

AXES = Rotation.from_rotvec([0.3, -0.5, 0.8]).as_matrix()
TARGET = Target(
    mass=300.0, inertia=AXES @ np.diag([100.0, 150.0, 220.0]) @ AXES.T, com=(0.1, 0.0, 0.05),
    position=(3.0, 1.0, 0.0), velocity=(-0.01, 0.005, 0.002), rate=np.radians([1.5, -2.0, 2.5]),
    fixtures=(Fixture("handle", (0.8, 0.0, 0.3)),))
SENSOR = PoseSensor(rate_hz=10.0, noise_pos=0.01, noise_att=math.radians(0.5), latency=0.05,
                    dropout=0.1, mount_position=(0.4, 0.0, 0.2),
                    mount_rotation=Rotation.from_rotvec([0.0, 0.0, 0.3]).as_matrix())
SERVICER = fixed_pose((-0.5, 0.2, 0.1), Rotation.from_rotvec([0.1, 0.0, -0.2]).as_quat())
SIGMA0 = np.array([0.05, 0.02, math.radians(3.0), math.radians(0.5)])  # pos, vel, att, rate
N_RUNS, DURATION, T_CAPTURE = 50, 30.0, 40.0
CHECKS = np.arange(1.0, DURATION + 1e-9, 1.0)


@pytest.fixture(scope="module")
def runs():
    """50 seeded runs: NEES (runs, checks), errors (runs, checks, 12), the
    NIS of every sample, and the fixture predicted at t_c from t = 30 s."""
    flt = TargetFilter.for_sensor(TARGET, SENSOR)
    truth = [TARGET.state_at(t) for t in CHECKS]
    c_tc, q_tc, w_tc = TARGET.state_at(T_CAPTURE)
    fixture_true = TARGET.fixture_motion(c_tc, q_tc, w_tc)
    nees = np.empty((N_RUNS, len(CHECKS)))
    errors = np.empty((N_RUNS, len(CHECKS), 12))
    nis, grasp = [], []
    for s in range(N_RUNS):
        rng = np.random.default_rng(1000 + s)
        e0 = rng.normal(0.0, np.repeat(SIGMA0, 3))     # truth - estimate at t = 0
        q0 = (Rotation.from_quat(TARGET.attitude) * Rotation.from_rotvec(-e0[6:9])).as_quat()
        est0 = flt.initial(TARGET.position - e0[:3], TARGET.velocity - e0[3:6], q0,
                           TARGET.rate - e0[9:], SIGMA0)
        track = flt.run(est0, SENSOR.measure(TARGET, DURATION, SERVICER, seed=1000 + s))
        nis.append(track.nis)
        for i, t in enumerate(CHECKS):
            est = track.at(t)                          # latency-compensated, to the present
            c, q, w = truth[i]
            errors[s, i] = est.error(c, TARGET.velocity, q, w)
            nees[s, i] = est.nees(c, TARGET.velocity, q, w)
        pred = flt.predict_fixture(track.at(DURATION), TARGET.fixture(), T_CAPTURE)
        grasp.append(pred.beside(fixture_true[0], fixture_true[1]))
    return nees, errors, np.concatenate(nis), grasp


def test_average_nees_inside_its_chi2_bounds(runs):
    nees, *_ = runs
    anees = nees.mean(axis=0)
    lo, hi = chi2.ppf([0.025, 0.975], 12 * N_RUNS) / N_RUNS
    inside = (anees > lo) & (anees < hi)
    # the time average of the average NEES inside its 95 % bounds, and (time-
    # correlated samples: not exactly 95 %) nearly all of the check times
    assert lo < anees.mean() < hi, (anees.mean(), lo, hi)
    assert inside.mean() >= 0.9, np.round(anees, 2)


def test_innovations_are_consistent(runs):
    *_, nis, _ = runs
    lo, hi = chi2.ppf([0.025, 0.975], 6 * len(nis)) / len(nis)
    assert lo < nis.mean() < hi


def test_error_falls_below_the_sensor_noise(runs):
    _, errors, *_ = runs
    late = errors[:, CHECKS >= 20.0]
    pos_rms = np.sqrt(np.mean(late[..., 0:3] ** 2))
    att_rms = np.sqrt(np.mean(late[..., 6:9] ** 2))
    assert pos_rms < 0.25 * SENSOR.noise_pos, pos_rms
    assert att_rms < 0.25 * SENSOR.noise_att, att_rms
    # and the rates, which the sensor does not measure, are known to a small
    # fraction of the tumble
    rate_rms = np.sqrt(np.mean(late[..., 9:12] ** 2))
    assert rate_rms < 0.01 * np.linalg.norm(TARGET.rate)


def test_grasp_point_predicted_at_capture_beside_the_truth(runs, record_property):
    *_, grasp = runs
    g = grasp[0]
    assert set(g) >= {"position_m", "position_true_m", "position_error_m", "position_sigma_m",
                      "velocity_m_s", "velocity_true_m_s"}
    err = np.array([r["position_error_m"] for r in grasp])
    record_property("grasp_position_error_rms_m", float(np.sqrt(np.mean(err ** 2))))
    # 10 s ahead of the last sample the fixture is known to millimetres ...
    assert np.sqrt(np.mean(err ** 2)) < 0.5 * SENSOR.noise_pos
    # ... and the prediction's covariance is honest: its NEES (3 dof) averaged
    # over the runs inside the 95 % chi^2 bounds
    lo, hi = chi2.ppf([0.025, 0.975], 3 * N_RUNS) / N_RUNS
    assert lo < np.mean([r["position_nees"] for r in grasp]) < hi


def test_van_loan_series_matches_scipy_expm():
    flt = TargetFilter.for_sensor(TARGET, SENSOR)
    F = flt._jacobian(flt.initial(np.zeros(3), np.zeros(3), [0, 0, 0, 1], [0.05, -0.03, 0.04],
                                  SIGMA0))
    Qc = np.diag([0, 0, 0, 1e-6, 2e-6, 3e-6, 0, 0, 0, 4e-8, 5e-8, 6e-8])
    h = 0.05
    Phi, Qd = van_loan(F, Qc, h)
    M = np.block([[-F, Qc], [np.zeros((12, 12)), F.T]]) * h
    E = expm(M)
    assert np.allclose(Phi, expm(F * h), rtol=0, atol=1e-14)
    assert np.allclose(Qd, E[12:, 12:].T @ E[:12, 12:], rtol=1e-12, atol=1e-24)


def test_sensor_samples_rate_latency_dropout_and_noise():
    sensor = PoseSensor(rate_hz=20.0, noise_pos=0.02, noise_att=math.radians(1.0),
                        latency=0.15, dropout=0.25, seed=3)
    m = sensor.measure(TARGET, 200.0, SERVICER)
    assert np.allclose(np.round(m.stamp * 20.0), m.stamp * 20.0, atol=1e-9)
    assert np.allclose(m.arrival - m.stamp, 0.15) and m.arrival[-1] <= 200.0 + 1e-9
    kept = len(m.stamp) / (200.0 * 20.0)
    assert abs(kept - 0.75) < 4 * math.sqrt(0.75 * 0.25 / 4000)
    # the noise, in the world: its variance per axis against chi^2 bounds
    pos = np.empty((len(m.stamp), 3))
    att = np.empty((len(m.stamp), 3))
    for k in range(len(m.stamp)):
        o, R = m.world(k)
        Rt = Rotation.from_quat(m.quat_true[k])
        pos[k] = o - (m.com[k] - Rt.apply(TARGET.com))
        att[k] = (Rt.inv() * R).as_rotvec()
    n = pos.size
    lo, hi = chi2.ppf([0.001, 0.999], n) / n
    assert lo < np.mean(pos ** 2) / 0.02 ** 2 < hi
    assert lo < np.mean(att ** 2) / math.radians(1.0) ** 2 < hi
    # without noise the world pose is the truth
    exact = PoseSensor(noise_pos=0.0, noise_att=0.0, mount_position=(1, 2, 3),
                       mount_rotation=Rotation.from_rotvec([0.4, 0, 0]).as_matrix())
    def moving(t):       # a servicer drifting and turning
        return np.array([0.1, 0.0, 0.0]) + 0.02 * t, Rotation.from_rotvec([0.0, 0.01 * t, 0.05 * t])
    e = exact.measure(TARGET, 5.0, moving)
    for k in (0, len(e.stamp) - 1):
        o, R = e.world(k)
        Rt = Rotation.from_quat(e.quat_true[k])
        assert np.allclose(o, e.com[k] - Rt.apply(TARGET.com), atol=1e-12)
        assert (Rt.inv() * R).magnitude() < 1e-12
    # the sensor frame itself: the target seen from the sensor turns with it
    assert not np.allclose(e.quat[0], e.quat[-1])


@pytest.mark.parametrize("section, table, message", [
    ("pose_sensor", {"rate_hz": 0}, "[pose_sensor] rate_hz"),
    ("pose_sensor", {"dropout": 1.0}, "[pose_sensor] dropout"),
    ("pose_sensor", {"latency": -1}, "[pose_sensor] latency"),
    ("pose_sensor", {"noise": 1}, "[pose_sensor] unknown key 'noise'"),
    ("pose_sensor", {"mount_rpy_deg": [1, 2]}, "[pose_sensor] mount_rpy_deg: expected 3"),
    ("estimator", {"accel_psd": -1}, "[estimator] accel_psd"),
    ("estimator", {"sigma0_att_deg": 0}, "[estimator] sigma0_att_deg"),
])
def test_tables_fail_in_one_line_naming_the_key(section, table, message):
    with pytest.raises(ScenarioError) as exc:
        if section == "pose_sensor":
            pose_sensor_from_table(table, "s.toml")
        else:
            estimator_from_table(table, TARGET, SENSOR, "s.toml")
    assert message in str(exc.value) and str(exc.value).startswith("s.toml: ")


def test_tables_build_sensor_and_filter():
    s = pose_sensor_from_table({"rate_hz": 5, "noise_att_deg": 0.2, "latency": 0.1}, "s.toml")
    assert s.period == 0.2 and s.noise_att == pytest.approx(math.radians(0.2))
    f, sigma = estimator_from_table({"sigma0_rate_deg_s": 1.0}, TARGET, s, "s.toml")
    assert f.noise_att == s.noise_att and sigma[3] == pytest.approx(math.radians(1.0))


WRONG = AXES @ np.diag([100.0, 180.0, 190.0]) @ AXES.T   # the ratios 20 % and 14 % off


def _ratio_run(flt, seed, ratios0, sigma_k, duration=60.0):
    rng = np.random.default_rng(seed)
    e0 = rng.normal(0.0, np.repeat(SIGMA0, 3))
    q0 = (Rotation.from_quat(TARGET.attitude) * Rotation.from_rotvec(-e0[6:9])).as_quat()
    est0 = flt.initial(TARGET.position - e0[:3], TARGET.velocity - e0[3:6], q0,
                       TARGET.rate - e0[9:], SIGMA0, ratios=ratios0, sigma_ratios=sigma_k)
    return flt.run(est0, SENSOR.measure(TARGET, duration, SERVICER, seed=seed)).at(duration)


def test_inertia_ratios_estimated_consistently():
    """20 seeded runs of 60 s, the first guess of the log ratios drawn from
    N(truth, 0.2^2): the 14-state NEES inside its 95 % bounds, the ratios to 2 %."""
    flt = TargetFilter(WRONG, TARGET.com, SENSOR.noise_pos, SENSOR.noise_att,
                       estimate_ratios=True)
    k_true = flt.true_ratios(TARGET.inertia)
    assert np.allclose(np.exp(k_true), [1.5, 2.2])
    c, q, w = TARGET.state_at(60.0)
    n_runs, nees, err = 20, [], []
    for s in range(n_runs):
        k0 = k_true - np.random.default_rng(9000 + s).normal(0.0, 0.2, 2)
        est = _ratio_run(flt, 5000 + s, k0, 0.2)
        nees.append(est.nees(c, TARGET.velocity, q, w, k_true))
        err.append(est.ratios - k_true)
    lo, hi = chi2.ppf([0.025, 0.975], 14 * n_runs) / n_runs
    assert lo < np.mean(nees) < hi, np.mean(nees)
    assert np.sqrt(np.mean(np.square(err))) < 0.02


def test_estimated_ratios_predict_the_grasp_point():
    """From the wrong ratios of the filter's inertia (20 % and 14 % off): the
    estimated ratios predict the handle 30 s ahead to millimetres; the same
    filter with the wrong ratios held misses it by decimetres."""
    fixture_true = TARGET.fixture_motion(*TARGET.state_at(90.0))[0]
    flt = TargetFilter(WRONG, TARGET.com, SENSOR.noise_pos, SENSOR.noise_att,
                       estimate_ratios=True)
    est = _ratio_run(flt, 3000, None, 0.3)
    assert np.allclose(est.ratios, flt.true_ratios(TARGET.inertia), atol=0.02)
    miss = np.linalg.norm(flt.predict_fixture(est, TARGET.fixture(), 90.0).position
                          - fixture_true)
    fixed = TargetFilter(WRONG, TARGET.com, SENSOR.noise_pos, SENSOR.noise_att)
    held = np.linalg.norm(fixed.predict_fixture(_ratio_run(fixed, 3000, None, None),
                                                TARGET.fixture(), 90.0).position
                          - fixture_true)
    assert miss < 0.01 and held > 0.1, (miss, held)


def test_ratio_jacobian_against_finite_differences():
    flt = TargetFilter(WRONG, TARGET.com, 0.01, 0.01, estimate_ratios=True)
    est = flt.initial(np.zeros(3), np.zeros(3), [0, 0, 0, 1], [0.05, -0.03, 0.04], SIGMA0)
    F = flt._jacobian(est)
    w = est.rate

    def rate(k):
        inertia = flt.inertia_of(est._replace(ratios=k))
        return np.linalg.solve(inertia, np.cross(inertia @ w, w))
    for j in range(2):
        dk = np.zeros(2)
        dk[j] = 1e-6
        fd = (rate(est.ratios + dk) - rate(est.ratios - dk)) / 2e-6
        assert np.allclose(F[9:12, 12 + j], fd, rtol=1e-6, atol=1e-12)
