"""The derivation: the committed generated code is what the derivation gives,
and an independent derivation with ``sympy.physics.mechanics`` (frames,
points, rigid bodies and Lagrange's method, built here from scratch) agrees
with the compiled M and C qd + G.

The independent route differs from ``spacearm.models.derivation`` on every
step: velocities come from the kinematics of frames and points (``v2pt_theory``)
instead of Jacobians of positions, gravity enters as applied forces on the
centres of mass (generalized forces) instead of the gradient of a potential,
and the Coriolis/centrifugal terms come from d/dt dL/dqd - dL/dq instead of
Christoffel symbols.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

sp = pytest.importorskip("sympy")
me = pytest.importorskip("sympy.physics.mechanics")

from support.closed_forms import Fixed, Free  # noqa: E402

GENERATED = (Path(__file__).resolve().parents[1] / "src" / "spacearm" / "models"
             / "_generated.py")

N_SAMPLES = 50
RTOL = 1e-10


def rel_err(a, b) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


# ---------------------------------------------------------------------------
# (1) the committed file is the derivation's output
# ---------------------------------------------------------------------------
@pytest.fixture(scope="module")
def generated_source() -> str:
    """The derivation re-run (about 40 s): once per module."""
    from spacearm.models.derivation import generate_source

    return generate_source()


def test_generated_file_is_up_to_date(generated_source):
    committed = GENERATED.read_text()
    assert generated_source == committed, (
        "src/spacearm/models/_generated.py differs from the derivation: "
        "run python scripts/derive_dynamics.py")


# ---------------------------------------------------------------------------
# (2) independent derivation with sympy.physics.mechanics
# ---------------------------------------------------------------------------
PSYM = sp.symbols("m1 m2 l1 l2 lc1 lc2 lcy1 lcy2 I1 I2 g m0 I0 bx by", real=True)


def _chain(N, origin, base_frame, q1, q2, u1, u2, P):
    """Two links hinged about z at ``origin`` (a point of ``base_frame``):
    rigid bodies and gravity forces (along -N.y)."""
    m1, m2, l1, _l2, lc1, lc2, lcy1, lcy2, I1, I2, g = P[:11]
    A = base_frame.orientnew("A", "Axis", (q1, base_frame.z))
    B = A.orientnew("B", "Axis", (q2, A.z))
    A.set_ang_vel(base_frame, u1 * base_frame.z)
    B.set_ang_vel(A, u2 * A.z)
    C1 = origin.locatenew("C1", lc1 * A.x + lcy1 * A.y)
    J2 = origin.locatenew("J2", l1 * A.x)
    C2 = J2.locatenew("C2", lc2 * B.x + lcy2 * B.y)
    C1.v2pt_theory(origin, N, A)
    J2.v2pt_theory(origin, N, A)
    C2.v2pt_theory(J2, N, B)
    link1 = me.RigidBody("link1", C1, A, m1, (me.inertia(A, 0, 0, I1), C1))
    link2 = me.RigidBody("link2", C2, B, m2, (me.inertia(B, 0, 0, I2), C2))
    forces = [(C1, -m1 * g * N.y), (C2, -m2 * g * N.y)]
    return [link1, link2], forces


def _lagrange(coords, bodies, forces, N):
    """(mass matrix, forcing) of M qdd = forcing, with qd symbols plain."""
    L = me.Lagrangian(N, *bodies)
    LM = me.LagrangesMethod(L, coords, forcelist=forces, frame=N)
    LM.form_lagranges_equations()
    return LM.mass_matrix, LM.forcing


def _plain(exprs, coords):
    """Replace q(t), q'(t) by plain symbols for lambdify."""
    t = me.dynamicsymbols._t
    qs = sp.symbols(f"s0:{len(coords)}", real=True)
    us = sp.symbols(f"v0:{len(coords)}", real=True)
    sub = {c.diff(t): u for c, u in zip(coords, us, strict=True)}
    sub.update(dict(zip(coords, qs, strict=True)))
    return [me.msubs(e, sub) for e in exprs], qs, us


@pytest.fixture(scope="module")
def mechanics_fixed():
    q1, q2 = me.dynamicsymbols("q1 q2")
    t = me.dynamicsymbols._t
    N = me.ReferenceFrame("N")
    O = me.Point("O")
    O.set_vel(N, 0)
    bodies, forces = _chain(N, O, N, q1, q2, q1.diff(t), q2.diff(t), PSYM)
    Mm, F = _lagrange([q1, q2], bodies, forces, N)
    (Mm, F), qs, us = _plain([Mm, F], [q1, q2])
    return (sp.lambdify([qs, us, PSYM], Mm, "numpy"),
            sp.lambdify([qs, us, PSYM], F, "numpy"))


@pytest.fixture(scope="module")
def mechanics_free():
    x0, y0, th0, q1, q2 = coords = me.dynamicsymbols("x0 y0 th0 q1 q2")
    t = me.dynamicsymbols._t
    m0, I0, bx, by = PSYM[11:]
    N = me.ReferenceFrame("N")
    O = me.Point("O")
    O.set_vel(N, 0)
    F0 = N.orientnew("F0", "Axis", (th0, N.z))
    F0.set_ang_vel(N, th0.diff(t) * N.z)
    Cb = O.locatenew("Cb", x0 * N.x + y0 * N.y)
    Cb.set_vel(N, x0.diff(t) * N.x + y0.diff(t) * N.y)
    mount = Cb.locatenew("J1", bx * F0.x + by * F0.y)
    mount.v2pt_theory(Cb, N, F0)
    base = me.RigidBody("base", Cb, F0, m0, (me.inertia(F0, 0, 0, I0), Cb))
    # no gravity in orbit: g = 0 in the chain's forces
    P = list(PSYM[:10]) + [0]
    links, _ = _chain(N, mount, F0, q1, q2, q1.diff(t), q2.diff(t), P)
    Mm, F = _lagrange(list(coords), [base] + links, [], N)
    (Mm, F), qs, us = _plain([Mm, F], list(coords))
    return (sp.lambdify([qs, us, PSYM], Mm, "numpy"),
            sp.lambdify([qs, us, PSYM], F, "numpy"))


def test_mechanics_fixed_base(mechanics_fixed, rng, random_arm):
    f_mass, f_forcing = mechanics_fixed
    worst_m = worst_h = 0.0
    for _ in range(N_SAMPLES):
        arm = Fixed(random_arm(rng))
        p = arm.vector
        q = rng.uniform(-np.pi, np.pi, 2)
        qd = rng.uniform(-3, 3, 2)
        M_ref = np.asarray(f_mass(q, qd, p), float)
        # Lagrange: M qdd = forcing, so forcing = -(C qd + G) with tau = 0
        h_ref = -np.asarray(f_forcing(q, qd, p), float).ravel()
        h = arm.coriolis_matrix(q, qd) @ qd + arm.gravity(q)
        worst_m = max(worst_m, rel_err(arm.mass_matrix(q), M_ref))
        worst_h = max(worst_h, rel_err(h, h_ref))
    print(f"\nfixed base vs sympy.mechanics: max rel err M {worst_m:.2e}, "
          f"C qd + G {worst_h:.2e}")
    assert worst_m < RTOL
    assert worst_h < RTOL


def test_mechanics_free_floating(mechanics_free, rng, random_arm, random_base):
    f_mass, f_forcing = mechanics_free
    worst_m = worst_h = 0.0
    for _ in range(N_SAMPLES):
        ff = Free(random_arm(rng, g=0.0), random_base(rng))
        p = ff.vector
        x = np.concatenate([rng.uniform(-2, 2, 2), rng.uniform(-np.pi, np.pi, 3)])
        xd = rng.uniform(-2, 2, 5)
        M_ref = np.asarray(f_mass(x, xd, p), float)
        h_ref = -np.asarray(f_forcing(x, xd, p), float).ravel()
        h = ff.coriolis_matrix(x, xd) @ xd
        worst_m = max(worst_m, rel_err(ff.mass_matrix(x), M_ref))
        worst_h = max(worst_h, rel_err(h, h_ref))
    print(f"\nfree-floating vs sympy.mechanics: max rel err M {worst_m:.2e}, "
          f"C xd {worst_h:.2e}")
    assert worst_m < RTOL
    assert worst_h < RTOL


def test_mechanics_sign_convention(mechanics_fixed):
    """Guard for the comparison itself: the forcing of a hanging-down Lewis
    arm at rest is zero and of the horizontal one is -G (gravity pulls down)."""
    f_mass, f_forcing = mechanics_fixed
    arm = Fixed()
    p = arm.vector
    F = np.asarray(f_forcing([0.0, 0.0], [0.0, 0.0], p), float).ravel()
    # horizontal arm: torques g (m1 lc1 + m2 (l1 + lc2)), g m2 lc2 = 29.4, 9.8
    np.testing.assert_allclose(-F, [29.4, 9.8], rtol=1e-14)
    F = np.asarray(f_forcing([-np.pi / 2, 0.0], [0.0, 0.0], p), float).ravel()
    np.testing.assert_allclose(F, [0.0, 0.0], atol=1e-14)
