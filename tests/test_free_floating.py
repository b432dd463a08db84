"""Free-floating arm: conservation laws, the heavy-base limit, the generalized
inertia matrix (Routh reduction at zero momentum) and the generalized Jacobian.

Reference quantities come from outside the model: momentum and centre of
mass from hand-written planar kinematics, H* from numpy's Schur complement,
the fixed-base limit from ``FixedBaseArm``, end-effector rates from finite
differences.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from support.closed_forms import Fixed, Free  # noqa: E402

import spacearm
from spacearm.models import ArmParams, BaseParams, FreeFloatingArm


def _rot(a, v):
    c, s = math.cos(a), math.sin(a)
    return np.array([c * v[0] - s * v[1], s * v[0] + c * v[1]])


def _cross(a, b) -> float:
    return float(a[0] * b[1] - a[1] * b[0])


def _wx(w, r):
    """omega z  x  r in the plane."""
    return w * np.array([-r[1], r[0]])


def hand_kinematics(ff: FreeFloatingArm, x, xd):
    """[(mass, inertia, com, com velocity, angular rate)] of base, link 1, link 2,
    and the end effector, from planar kinematics written out by hand."""
    p, b = ff.arm, ff.base
    x0, y0, th0, q1, q2 = x
    v0x, v0y, w0, qd1, qd2 = xd
    pb, vb = np.array([x0, y0]), np.array([v0x, v0y])
    mount = pb + _rot(th0, b.mount)
    v_mount = vb + _wx(w0, mount - pb)
    a1, w1 = th0 + q1, w0 + qd1
    a2, w2 = a1 + q2, w1 + qd2
    c1 = mount + _rot(a1, (p.lc[0], p.lc_perp[0]))
    j2 = mount + _rot(a1, (p.l[0], 0.0))
    c2 = j2 + _rot(a2, (p.lc[1], p.lc_perp[1]))
    ee = j2 + _rot(a2, (p.l[1], 0.0))
    v_j2 = v_mount + _wx(w1, j2 - mount)
    bodies = [(b.m, b.I, pb, vb, w0),
              (p.m[0], p.I[0], c1, v_mount + _wx(w1, c1 - mount), w1),
              (p.m[1], p.I[1], c2, v_j2 + _wx(w2, c2 - j2), w2)]
    return bodies, ee


def hand_com(ff, x):
    bodies, _ = hand_kinematics(ff, x, np.zeros(5))
    return sum(m * r for m, _, r, _, _ in bodies) / sum(m for m, *_ in bodies)


def hand_momentum(ff, x, xd):
    """Linear momentum and angular momentum about the system centre of mass."""
    bodies, _ = hand_kinematics(ff, x, xd)
    com = hand_com(ff, x)
    lin = sum(m * v for m, _, _, v, _ in bodies)
    ang = sum(m * _cross(r - com, v) + i * w for m, i, r, v, w in bodies)
    return lin, ang


def random_free(rng, random_arm, random_base):
    return Free(random_arm(rng, g=0.0), random_base(rng))


def random_pose(rng):
    return np.concatenate([rng.uniform(-2, 2, 2), rng.uniform(-np.pi, np.pi, 3)])


def schur(M5):
    """Hmm - Hbm^T Hbb^-1 Hbm (numpy)."""
    Hbb, Hbm, Hmm = M5[:3, :3], M5[:3, 3:], M5[3:, 3:]
    return Hmm - Hbm.T @ np.linalg.solve(Hbb, Hbm)


def zero_momentum_rates(ff, x, qd):
    """Base rates cancelling the momentum of joint rates qd (numpy)."""
    M5 = ff.mass_matrix(x)
    return np.concatenate([-np.linalg.solve(M5[:3, :3], M5[:3, 3:] @ qd), qd])


# ---------------------------------------------------------------------------
# Kinematic quantities of the model vs hand-written kinematics
# ---------------------------------------------------------------------------
def test_momentum_com_end_effector_vs_hand(rng, random_arm, random_base):
    h = 1e-6
    for _ in range(30):
        ff = random_free(rng, random_arm, random_base)
        x, xd = random_pose(rng), rng.uniform(-2, 2, 5)
        lin, ang = ff.momentum(x, xd)
        lin_h, ang_h = hand_momentum(ff, x, xd)
        np.testing.assert_allclose(lin, lin_h, rtol=1e-12, atol=1e-12 * np.abs(lin_h).max())
        assert ang == pytest.approx(ang_h, rel=1e-11, abs=1e-12)
        np.testing.assert_allclose(ff.center_of_mass(x), hand_com(ff, x), rtol=1e-13,
                                   atol=1e-13)
        _, ee = hand_kinematics(ff, x, xd)
        np.testing.assert_allclose(ff.end_effector(x), ee, rtol=1e-13, atol=1e-13)
        J_fd = np.column_stack([(ff.end_effector(x + h * e) - ff.end_effector(x - h * e))
                                / (2 * h) for e in np.eye(5)])
        np.testing.assert_allclose(ff.jacobian(x), J_fd, rtol=1e-8, atol=1e-9)
        # kinetic energy: 1/2 xd^T M xd = sum of the bodies' energies
        bodies, _ = hand_kinematics(ff, x, xd)
        T = sum(0.5 * m * v @ v + 0.5 * i * w * w for m, i, _, v, w in bodies)
        assert ff.energy(x, xd) == pytest.approx(T, rel=1e-12)


# ---------------------------------------------------------------------------
# Conservation laws in simulation
# ---------------------------------------------------------------------------
def _free_run(ff, x0, rng, t_final, dt):
    """Zero-gain PD (tau = 0) plus a random two-joint sine disturbance as the
    only torque source: internal torques, no external force or moment."""
    ctrl = spacearm.PD(model=ff.robot, kp=(0, 0), kd=(0, 0), sample_time=1e-2)
    dist = spacearm.SineDisturbance(amplitude=tuple(rng.uniform(0.3, 1.0, 2)),
                                    omega=tuple(rng.uniform(0.5, 3.0, 2)),
                                    phase=tuple(rng.uniform(0, 2 * np.pi, 2)),
                                    bias=tuple(rng.uniform(-0.2, 0.2, 2)))
    res = spacearm.simulate(ff.robot, ctrl, spacearm.SetPoint(), t_final, dt, x0=x0,
                            disturbance=dist)
    assert res.success
    assert res.t[-1] == pytest.approx(t_final)
    return res


def test_momentum_conserved_under_joint_torques(rng, random_arm, random_base):
    """20 s, RK4 with dt = 5e-4 s, every logged sample (2001).  Drift is
    relative to the initial momentum, made O(1)-O(100) by a random base
    velocity of O(1) m/s and rad/s."""
    ff = random_free(rng, random_arm, random_base)
    x0 = ff.initial_state(rng.uniform(-2, 2, 2), rng.uniform(-1, 1, 2),
                          base_pose=random_pose(rng)[:3],
                          base_velocity=rng.uniform(-1, 1, 3))
    res = _free_run(ff, x0, rng, 20.0, 5e-4)
    assert len(res.t) == 2001
    assert np.ptp(res.q, axis=0).min() > 1.0          # the joints really moved
    assert np.ptp(res.x[:, 2]) > 0.1                  # and the base recoiled
    mom = [ff.momentum(x[:5], x[5:]) for x in res.x]
    lin = np.array([m[0] for m in mom])
    ang = np.array([m[1] for m in mom])
    d_lin = np.linalg.norm(lin - lin[0], axis=1).max() / np.linalg.norm(lin[0])
    d_ang = np.abs(ang - ang[0]).max() / abs(ang[0])
    print(f"\nmomentum drift over 20 s: linear {d_lin:.2e} (|p0| = "
          f"{np.linalg.norm(lin[0]):.3f} kg m/s), angular {d_ang:.2e} "
          f"(L0 = {ang[0]:.3f} kg m^2/s)")
    assert d_lin <= 1e-10
    assert d_ang <= 1e-10


def test_center_of_mass_fixed_from_zero_momentum(rng, random_arm, random_base):
    ff = random_free(rng, random_arm, random_base)
    x = random_pose(rng)
    x0 = np.concatenate([x, zero_momentum_rates(ff, x, rng.uniform(-1, 1, 2))])
    # the model's zero-momentum state is the same one
    np.testing.assert_allclose(ff.zero_momentum_state(x[3:], x0[8:], x[:3]), x0,
                               rtol=1e-13, atol=1e-15)
    lin, ang = hand_momentum(ff, x0[:5], x0[5:])
    assert np.abs(lin).max() < 1e-13 and abs(ang) < 1e-13
    res = _free_run(ff, x0, rng, 10.0, 1e-3)
    com = np.array([hand_com(ff, xi[:5]) for xi in res.x])
    reach = sum(ff.arm.l) + np.linalg.norm(ff.base.mount)
    drift = np.linalg.norm(com - com[0], axis=1).max() / reach
    base_travel = np.linalg.norm(res.x[:, :2] - res.x[0, :2], axis=1).max() / reach
    print(f"\ncentre of mass drift over 10 s: {drift:.2e} of the reach "
          f"(base moved {base_travel:.3f} of it)")
    assert base_travel > 1e-3
    assert drift < 1e-10


# ---------------------------------------------------------------------------
# Heavy-base limit
# ---------------------------------------------------------------------------
def test_heavy_base_limit_is_fixed_base(rng):
    arm = ArmParams(m=(2.0, 1.5), l=(1.0, 0.8), lc=(0.5, 0.4), I=(0.2, 0.1), g=0.0,
                    lc_perp=(0.05, -0.03))
    fb = Fixed(arm)
    q, qd, tau = rng.uniform(-np.pi, np.pi, 2), rng.uniform(-2, 2, 2), rng.uniform(-5, 5, 2)
    ref = fb.forward_dynamics(q, qd, tau)
    errs = []
    for m0 in (1e2, 1e4, 1e6, 1e8):
        ff = Free(arm, BaseParams(m=m0, I=0.2 * m0, mount=(0.5, 0.1)))
        x = np.concatenate([[0.3, -0.2, 0.0], q])   # base at rest, th0 = 0
        acc = ff.forward_dynamics(x, np.concatenate([[0, 0, 0], qd]), tau)
        errs.append(np.linalg.norm(acc[3:] - ref) / np.linalg.norm(ref))
    print("\nheavy base: rel err of qdd vs fixed base, m0 = 1e2..1e8: "
          + ", ".join(f"{e:.2e}" for e in errs))
    ratios = np.array(errs[:-1]) / np.array(errs[1:])
    assert np.all(ratios > 1)                       # monotone
    assert np.all((ratios > 50) & (ratios < 200))   # ~ 1/m0 (factor 100 per step)
    assert errs[-1] < 1e-5


# ---------------------------------------------------------------------------
# Generalized inertia matrix and Routh reduction
# ---------------------------------------------------------------------------
def test_generalized_inertia_is_schur_complement(rng, random_arm, random_base):
    for _ in range(50):
        ff = random_free(rng, random_arm, random_base)
        x = random_pose(rng)                       # any base pose: H* ignores it
        H = ff.generalized_inertia(x[3:])
        np.testing.assert_allclose(H, schur(ff.mass_matrix(x)), rtol=1e-12)
        np.testing.assert_allclose(H, H.T, rtol=1e-14)
        assert np.linalg.eigvalsh(H)[0] > 0
        # lighter than the fixed-base arm: H* <= M_fixed (the base gives way)
        M_fixed = Fixed(ff.arm).mass_matrix(x[3:])
        assert np.linalg.eigvalsh(M_fixed - H)[0] > -1e-12
        np.testing.assert_allclose(ff.mass_matrices(x[None, 3:])[0], H, rtol=1e-14)


def test_routh_reduction_at_zero_momentum(rng, random_arm, random_base):
    worst = 0.0
    for _ in range(50):
        ff = random_free(rng, random_arm, random_base)
        x = random_pose(rng)
        qd = rng.uniform(-3, 3, 2)
        tau = rng.uniform(-10, 10, 2)
        xd = zero_momentum_rates(ff, x, qd)
        full = ff.forward_dynamics(x, xd, tau)[3:]
        H = ff.generalized_inertia(x[3:])
        Cs = ff.generalized_coriolis(x[3:], qd)
        reduced = np.linalg.solve(H, tau - Cs @ qd)
        err = np.linalg.norm(full - reduced) / np.linalg.norm(full)
        worst = max(worst, err)
    print(f"\nRouth reduction: max rel err of joint accelerations {worst:.2e}")
    assert worst < 1e-9


def test_generalized_coriolis_is_christoffel(rng, random_arm, random_base):
    """H*' - 2 C* is skew-symmetric (H*' by central differences)."""
    h = 1e-5
    for _ in range(50):
        ff = random_free(rng, random_arm, random_base)
        q, qd = rng.uniform(-np.pi, np.pi, 2), rng.uniform(-3, 3, 2)
        Hdot = (ff.generalized_inertia(q + h * qd) - ff.generalized_inertia(q - h * qd)) / (2 * h)
        C = ff.generalized_coriolis(q, qd)
        N = Hdot - 2 * C
        assert np.linalg.norm(N + N.T) < 1e-6 * (np.linalg.norm(Hdot) + np.linalg.norm(C))
        np.testing.assert_allclose(ff.generalized_coriolis(q, 2 * qd) @ (2 * qd),
                                   4 * C @ qd, rtol=1e-12, atol=1e-12)


def test_generalized_jacobian(rng, random_arm, random_base):
    h = 1e-6
    for _ in range(50):
        ff = random_free(rng, random_arm, random_base)
        x = random_pose(rng)
        qd = rng.uniform(-2, 2, 2)
        xd = zero_momentum_rates(ff, x, qd)
        v = ff.generalized_jacobian(x) @ qd
        np.testing.assert_allclose(v, ff.jacobian(x) @ xd, rtol=1e-12, atol=1e-13)
        v_fd = (ff.end_effector(x + h * xd) - ff.end_effector(x - h * xd)) / (2 * h)
        np.testing.assert_allclose(v, v_fd, rtol=1e-7, atol=1e-8)
