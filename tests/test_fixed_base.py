"""Fixed-base arm: the paper's Properties 1-3, energy conservation, and
consistency of the model's faces, against invariants and hand-derived results.

Numbers for the default (Lewis-Abdallah-Dawson) arm, m = l = lc = (1, 1),
I = 0, g = 9.8, derived by hand below and checked numerically:

* M11 = 3 + 2 cos q2, M12 = 1 + cos q2, M22 = 1, so with c = cos q2
  trace = 4 + 2c, det = 2 - c^2 and the eigenvalues are
  lambda(c) = 2 + c -/+ sqrt(2) (1 + c).
  lambda_min decreases and lambda_max increases with c, hence over q
  alpha2 = min lambda_min = 3 - 2 sqrt(2) = 0.171572875 (at q2 = 0) and
  alpha3 = max lambda_max = 3 + 2 sqrt(2) = 5.828427125 (at q2 = 0);
  at q2 = pi both eigenvalues are 1.
* G = g (a c1 + b c12, b c12) with a = m1 lc1 + m2 l1 = 2, b = m2 lc2 = 1.
  The classic bound g (m1 lc1 + m2 l1 + m2 lc2) = 29.4 N m bounds |G1| (and
  the max-norm), NOT the Euclidean norm: at q = 0, ||G|| = g sqrt(10) =
  30.99 N m > 29.4.  ||G||^2 is convex in (c1, c12) in [-1, 1]^2, so its max
  is at a vertex: ||G|| <= g sqrt((a + b)^2 + b^2) = g sqrt(10) = 30.990321 N m,
  attained at q = (0, 0).  With centre-of-mass offsets lc_perp, a and b
  become the amplitudes sqrt((m1 lc1 + m2 l1)^2 + (m1 lcy1)^2) and
  m2 sqrt(lc2^2 + lcy2^2).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import spacearm
from spacearm.models import ArmParams, BaseParams, FixedBaseArm, Payload
from spacearm.models import _generated as gen

N_ARMS = 25
N_STATES = 40          # 25 x 40 = 1000 random states per property


def Closed(params=None):  # noqa: N802
    """The closed forms of the paper's arm (the backend's Python face)."""
    return FixedBaseArm(params).closed_form


def rel_err(a, b) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


def random_states(rng, random_arm, n_arms=N_ARMS, n_states=N_STATES):
    for _ in range(n_arms):
        arm = Closed(random_arm(rng))
        for _ in range(n_states):
            yield arm, rng.uniform(-np.pi, np.pi, 2), rng.uniform(-4, 4, 2)


# ---------------------------------------------------------------------------
# Property 1: M' - 2C skew-symmetric
# ---------------------------------------------------------------------------
def test_property1_skew_symmetry(rng, random_arm):
    h = 1e-5
    worst = worst_quad = 0.0
    n = 0
    for arm, q, qd in random_states(rng, random_arm):
        # M' = dM/dt along the motion: central difference of M along qd
        Mdot = (arm.mass_matrix(q + h * qd) - arm.mass_matrix(q - h * qd)) / (2 * h)
        C = arm.coriolis_matrix(q, qd)
        N = Mdot - 2 * C
        scale = np.linalg.norm(Mdot) + 2 * np.linalg.norm(C)
        worst = max(worst, np.linalg.norm(N + N.T) / scale)
        x = rng.normal(size=2)
        worst_quad = max(worst_quad, abs(x @ N @ x) / (scale * (x @ x)))
        n += 1
    print(f"\nProperty 1 over {n} states: max |N + N^T|/scale {worst:.2e}, "
          f"max |x^T N x|/(scale |x|^2) {worst_quad:.2e}")
    assert n >= 1000
    assert worst < 1e-6
    assert worst_quad < 1e-6


def test_property1_fails_for_a_non_christoffel_c(rng):
    """The check above discriminates: C + S with S qd = 0 (a valid factorisation
    of the same C qd that is not the Christoffel one) breaks skew-symmetry."""
    arm = Closed()
    q, qd = np.array([0.3, 1.1]), np.array([0.7, -1.3])
    h = 1e-5
    Mdot = (arm.mass_matrix(q + h * qd) - arm.mass_matrix(q - h * qd)) / (2 * h)
    S = np.array([[qd[1], -qd[0]], [0.0, 0.0]])   # S qd = 0
    N = Mdot - 2 * (arm.coriolis_matrix(q, qd) + S)
    assert np.linalg.norm(N + N.T) > 1e-2


# ---------------------------------------------------------------------------
# Property 2: M symmetric positive definite, bounded by alpha2, alpha3
# ---------------------------------------------------------------------------
def test_property2_spd_random(rng, random_arm):
    n = 0
    for arm, q, _ in random_states(rng, random_arm):
        M = arm.mass_matrix(q)
        assert np.array_equal(M, M.T)
        assert np.linalg.eigvalsh(M)[0] > 0
        # and M depends on q2 only
        np.testing.assert_allclose(arm.mass_matrix([q[0] + 1.234, q[1]]), M, rtol=1e-14,
                                   atol=1e-14)
        n += 1
    assert n >= 1000


def lewis_eigenvalues(q2):
    """Closed form eigenvalues of the Lewis arm's M: 2 + c -/+ sqrt(2)(1 + c)."""
    c = np.cos(q2)
    return 2 + c - math.sqrt(2) * (1 + c), 2 + c + math.sqrt(2) * (1 + c)


def test_property2_lewis_bounds():
    arm = Closed()
    q2 = np.linspace(-np.pi, np.pi, 20001)        # contains q2 = 0
    q = np.column_stack([np.zeros_like(q2), q2])
    M = arm.mass_matrices(q)
    c = np.cos(q2)
    # the hand-written entries
    np.testing.assert_allclose(M[:, 0, 0], 3 + 2 * c, rtol=1e-14)
    np.testing.assert_allclose(M[:, 0, 1], 1 + c, rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(M[:, 1, 1], 1.0, rtol=1e-15)
    eig = np.linalg.eigvalsh(M)
    lo, hi = lewis_eigenvalues(q2)
    np.testing.assert_allclose(eig[:, 0], lo, rtol=1e-10, atol=1e-13)
    np.testing.assert_allclose(eig[:, 1], hi, rtol=1e-12)
    alpha2, alpha3 = eig[:, 0].min(), eig[:, 1].max()
    alpha2_exact, alpha3_exact = 3 - 2 * math.sqrt(2), 3 + 2 * math.sqrt(2)
    print(f"\nLewis arm: alpha2 = {alpha2:.9f} (exact 3 - 2 sqrt 2 = {alpha2_exact:.9f}), "
          f"alpha3 = {alpha3:.9f} (exact 3 + 2 sqrt 2 = {alpha3_exact:.9f})")
    assert alpha2 == pytest.approx(alpha2_exact, rel=1e-10)
    assert alpha3 == pytest.approx(alpha3_exact, rel=1e-12)
    assert abs(q2[np.argmin(eig[:, 0])]) < 1e-12
    # at full fold-back both eigenvalues are 1
    np.testing.assert_allclose(np.linalg.eigvalsh(arm.mass_matrix([0.0, np.pi])), [1, 1],
                               rtol=1e-12)


# ---------------------------------------------------------------------------
# Property 3: bounded gravity; C qd quadratic in qd
# ---------------------------------------------------------------------------
def gravity_bound(p: ArmParams) -> tuple[float, float, float]:
    """(bound on ||G||_2, on |G1|, on |G2|) from the amplitudes a, b."""
    (m1, m2), (l1, _), (lc1, lc2), (ly1, ly2) = p.m, p.l, p.lc, p.lc_perp
    a = math.hypot(m1 * lc1 + m2 * l1, m1 * ly1)
    b = m2 * math.hypot(lc2, ly2)
    g = abs(p.g)
    return g * math.hypot(a + b, b), g * (a + b), g * b


def gravity_grid(arm, n=361):
    q1 = np.linspace(-np.pi, np.pi, n)
    G = np.array([[arm.gravity([a, b]) for b in q1] for a in q1])
    return G


def test_property3_gravity_bound_lewis():
    arm = Closed()
    bound, b1, b2 = gravity_bound(arm.params)
    assert bound == pytest.approx(9.8 * math.sqrt(10), rel=1e-15)
    assert b1 == pytest.approx(29.4, rel=1e-15)
    G = gravity_grid(arm)                       # 1 degree grid, contains q = 0
    norms = np.linalg.norm(G, axis=-1)
    print(f"\nLewis arm: max ||G|| over grid {norms.max():.9f}, bound g sqrt(10) = "
          f"{bound:.9f}; max |G1| {np.abs(G[..., 0]).max():.6f} (bound {b1})")
    assert norms.max() <= bound * (1 + 1e-14)
    assert bound - norms.max() < 1e-6
    assert np.abs(G[..., 0]).max() <= b1 * (1 + 1e-14)
    assert b1 - np.abs(G[..., 0]).max() < 1e-6
    assert b2 - np.abs(G[..., 1]).max() < 1e-6
    # the "sum of the terms" bound is not a bound on the Euclidean norm
    assert norms.max() > b1 + 1.0


def test_property3_gravity_bound_random(rng, random_arm):
    for _ in range(4):
        arm = Closed(random_arm(rng))
        p = arm.params
        bound, _, _ = gravity_bound(p)
        norms = np.linalg.norm(gravity_grid(arm, 121), axis=-1)
        assert norms.max() <= bound * (1 + 1e-13)
        # attained where both centres of mass point along +x (cosines = 1):
        # q1 = -phi1, q1 + q2 = -phi2, phi the angles of the amplitudes
        phi1 = math.atan2(p.m[0] * p.lc_perp[0], p.m[0] * p.lc[0] + p.m[1] * p.l[0])
        phi2 = math.atan2(p.lc_perp[1], p.lc[1])
        qstar = np.array([-phi1, phi1 - phi2])
        assert np.linalg.norm(arm.gravity(qstar)) == pytest.approx(bound, rel=1e-12)


def test_property3_coriolis_quadratic(rng, random_arm):
    for arm, q, qd in random_states(rng, random_arm, 10, 20):
        h1 = arm.coriolis_matrix(q, qd) @ qd
        h2 = arm.coriolis_matrix(q, 2 * qd) @ (2 * qd)
        np.testing.assert_allclose(h2, 4 * h1, rtol=1e-13, atol=1e-13 * np.abs(h1).max())
        # C is linear in qd
        v = rng.normal(size=2)
        np.testing.assert_allclose(
            arm.coriolis_matrix(q, qd + 3 * v),
            arm.coriolis_matrix(q, qd) + 3 * arm.coriolis_matrix(q, v), rtol=1e-12, atol=1e-12)


# ---------------------------------------------------------------------------
# Energy conservation with tau = 0
# ---------------------------------------------------------------------------
def lewis_energy(q, qd, g):
    """Hand-written energy of the Lewis arm (point masses at the link ends)."""
    q1, q2 = q
    w1, w2 = qd
    v1sq = w1 ** 2
    v2sq = w1 ** 2 + (w1 + w2) ** 2 + 2 * w1 * (w1 + w2) * math.cos(q2)
    V = g * (math.sin(q1) + math.sin(q1) + math.sin(q1 + q2))
    return 0.5 * v1sq + 0.5 * v2sq + V


@pytest.mark.parametrize("g", [0.0, 9.8])
def test_energy_conservation(rng, g):
    """10 s of free motion (tau = 0) with RK4, dt = 2.5e-4 s.

    Drift is measured relative to the kinetic energy at the start (the
    random initial rates make it O(10) J); the potential energy then swings
    by a comparable amount.
    """
    robot = FixedBaseArm(ArmParams(g=g))
    arm = robot.closed_form
    x0 = np.concatenate([rng.uniform(-np.pi, np.pi, 2), rng.uniform(-3, 3, 2)])
    for _ in range(3):   # the hand-written energy agrees with the model's
        q, qd = rng.uniform(-3, 3, 2), rng.uniform(-3, 3, 2)
        assert arm.energy(q, qd) == pytest.approx(lewis_energy(q, qd, g), rel=1e-13)
    ctrl = spacearm.PD(model=robot, kp=(0, 0), kd=(0, 0), sample_time=1e-2)
    res = spacearm.simulate(robot, ctrl, spacearm.SetPoint(), 10.0, 2.5e-4, x0=x0)
    assert res.success
    assert res.t[-1] == pytest.approx(10.0)
    assert np.all(res.tau == 0.0)
    E = np.array([arm.energy(q, qd) for q, qd in zip(res.q, res.qd, strict=True)])
    T0 = 0.5 * x0[2:] @ arm.mass_matrix(x0[:2]) @ x0[2:]
    drift = np.abs(E - E[0]).max() / T0
    print(f"\nenergy drift g = {g}: max |E - E0| / T0 = {drift:.2e} "
          f"(T0 = {T0:.3f} J, E range {np.ptp(E):.2e} J, q moved {np.ptp(res.q):.2f} rad)")
    assert np.ptp(res.q) > 1.0        # it actually moved
    assert drift <= 1e-8


# ---------------------------------------------------------------------------
# Faces of the model: forward/inverse dynamics, kinematics
# ---------------------------------------------------------------------------
def test_forward_inverse_dynamics(rng, random_arm):
    for arm, q, qd in random_states(rng, random_arm, 10, 20):
        tau = rng.uniform(-20, 20, 2)
        qdd = arm.forward_dynamics(q, qd, tau)
        np.testing.assert_allclose(arm.inverse_dynamics(q, qd, qdd), tau, rtol=1e-11,
                                   atol=1e-11 * np.abs(tau).max())
        qdd2 = rng.normal(size=2)
        np.testing.assert_allclose(
            arm.forward_dynamics(q, qd, arm.inverse_dynamics(q, qd, qdd2)), qdd2,
            rtol=1e-9, atol=1e-10)
        # the simulator's scalar path (fb_accel) gives the same accelerations
        acc = gen.fb_accel(arm.vector, q[0], q[1], qd[0], qd[1], tau[0], tau[1])
        np.testing.assert_allclose(acc, qdd, rtol=1e-11, atol=1e-11)


def test_end_effector_and_jacobian(rng, random_arm):
    h = 1e-6
    for _ in range(20):
        arm = Closed(random_arm(rng))
        (l1, l2) = arm.params.l
        q = rng.uniform(-np.pi, np.pi, 2)
        ee = np.array([l1 * math.cos(q[0]) + l2 * math.cos(q[0] + q[1]),
                       l1 * math.sin(q[0]) + l2 * math.sin(q[0] + q[1])])
        np.testing.assert_allclose(arm.end_effector(q), ee, rtol=1e-14, atol=1e-14)
        J_fd = np.column_stack([
            (arm.end_effector(q + h * e) - arm.end_effector(q - h * e)) / (2 * h)
            for e in np.eye(2)])
        np.testing.assert_allclose(arm.jacobian(q), J_fd, rtol=1e-8, atol=1e-9)


# ---------------------------------------------------------------------------
# Parameters: validation, payload
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("kwargs, field", [
    (dict(m=(-1.0, 1.0)), r"m\[0\]"),
    (dict(m=(1.0, 0.0)), r"m\[1\]"),
    (dict(l=(1.0, -2.0)), r"l\[1\]"),
    (dict(I=(-0.1, 0.0)), r"I\[0\]"),
    (dict(lc=("a", 1.0)), r"lc\[0\]"),
    (dict(lc_perp=(0.0, math.nan)), r"lc_perp\[1\]"),
    (dict(g=math.inf), r"g"),
    (dict(m=(1.0, 2.0, 3.0)), r"m"),
])
def test_arm_params_validation_names_field(kwargs, field):
    with pytest.raises(ValueError, match=rf"^{field}: "):
        ArmParams(**kwargs)


def test_base_and_payload_validation_names_field():
    with pytest.raises(ValueError, match=r"^m: "):
        BaseParams(m=0.0)
    with pytest.raises(ValueError, match=r"^I: "):
        BaseParams(I=-1.0)
    with pytest.raises(ValueError, match=r"^mount: "):
        BaseParams(mount=(1.0,))
    with pytest.raises(ValueError, match=r"^m: "):
        Payload(m=-1.0)
    with pytest.raises(ValueError, match=r"^I: "):
        Payload(m=1.0, I=-1.0)
    with pytest.raises(ValueError, match=r"^q: "):
        Closed().mass_matrix([0.0, 0.0, 0.0])


def test_payload_on_link_axis_parallel_axis():
    """A payload on the link-2 axis, computed by hand with the parallel-axis
    theorem: m2' = m2 + mp, lc2' = (m2 lc2 + mp (l2 + d)) / m2',
    I2' = I2 + m2 (lc2 - lc2')^2 + Ip + mp (l2 + d - lc2')^2."""
    base = ArmParams(m=(2.0, 1.5), l=(1.0, 0.8), lc=(0.5, 0.3), I=(0.2, 0.1), g=9.8)
    mp, Ip, d = 3.0, 0.05, 0.25
    got = base.with_payload(Payload(m=mp, I=Ip, offset=(d, 0.0)))
    m2h = 1.5 + 3.0                                   # 4.5
    lc2h = (1.5 * 0.3 + 3.0 * 1.05) / 4.5             # 0.8
    I2h = 0.1 + 1.5 * (0.3 - 0.8) ** 2 + 0.05 + 3.0 * (1.05 - 0.8) ** 2   # 0.7125
    assert lc2h == pytest.approx(0.8) and I2h == pytest.approx(0.7125)
    hand = ArmParams(m=(2.0, m2h), l=(1.0, 0.8), lc=(0.5, lc2h), I=(0.2, I2h), g=9.8)
    assert got.m == pytest.approx(hand.m, rel=1e-15)
    assert got.lc == pytest.approx(hand.lc, rel=1e-15)
    assert got.I == pytest.approx(hand.I, rel=1e-14)
    assert got.lc_perp == (0.0, 0.0)
    a, b = Closed(got), Closed(hand)
    rng = np.random.default_rng(7)
    for _ in range(20):
        q, qd = rng.uniform(-3, 3, 2), rng.uniform(-3, 3, 2)
        np.testing.assert_allclose(a.mass_matrix(q), b.mass_matrix(q), rtol=1e-13)
        np.testing.assert_allclose(a.inverse_dynamics(q, qd, [0.3, -0.4]),
                                   b.inverse_dynamics(q, qd, [0.3, -0.4]), rtol=1e-12,
                                   atol=1e-12)


def test_payload_superposition(rng, random_arm):
    """Any payload (off-axis too): M and G of the loaded arm are those of the
    bare arm plus the payload's own mp Jp^T Jp + Ip w w^T and mp g dy_p/dq."""
    for _ in range(10):
        p = random_arm(rng)
        pay = Payload(m=float(rng.uniform(0.1, 5)), I=float(rng.uniform(0, 1)),
                      offset=tuple(rng.uniform(-0.3, 0.3, 2)))
        bare, loaded = Closed(p), Closed(p.with_payload(pay))
        l1, l2 = p.l
        ox, oy = pay.offset
        for _ in range(10):
            q = rng.uniform(-np.pi, np.pi, 2)
            a1, a2 = q[0], q[0] + q[1]
            # payload position: joint 2 + R(a2) (l2 + ox, oy)
            dx2 = np.array([-(l2 + ox) * math.sin(a2) - oy * math.cos(a2),
                            (l2 + ox) * math.cos(a2) - oy * math.sin(a2)])
            Jp = np.column_stack([np.array([-l1 * math.sin(a1), l1 * math.cos(a1)]) + dx2,
                                  dx2])
            w = np.array([1.0, 1.0])
            M_hand = bare.mass_matrix(q) + pay.m * Jp.T @ Jp + pay.I * np.outer(w, w)
            G_hand = bare.gravity(q) + pay.m * p.g * Jp[1]
            np.testing.assert_allclose(loaded.mass_matrix(q), M_hand, rtol=1e-12)
            np.testing.assert_allclose(loaded.gravity(q), G_hand, rtol=1e-11,
                                       atol=1e-11 * np.abs(G_hand).max())
