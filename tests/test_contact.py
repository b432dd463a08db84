"""The compliant contact (mission/contact.py) between two free bodies.

* A head-on impact on the linear spring-damper: the relative motion is the
  damped oscillator m x'' + c x' + k x = 0 (m the reduced mass), so the
  restitution is e = exp(-zeta pi / sqrt(1 - zeta^2)) when the damper may pull
  at the end of the contact, and the impulse m v0 (1 + e).  Without pulling,
  the contact ends when k x + c x' = 0, at omega_d t = pi - atan(2 zeta
  sqrt(1 - zeta^2) / (1 - 2 zeta^2)), which gives its own closed form.
* Hunt-Crossley against the one-dimensional ODE solved by SciPy (DOP853).
* An oblique, frictional impact of two spinning bodies: the total linear and
  angular momentum conserved to 1e-10 relative, energy dissipated.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.spatial.transform import Rotation

from spacearm.mission.contact import (
    S_P,
    ContactLaw,
    FreeBody,
    collide,
    contact_from_table,
    signed_distance,
)
from spacearm.mission.target import Fixture
from spacearm.scenarios.schema import ScenarioError

M_A, M_B = 20.0, 300.0                    # [kg]
M_EFF = M_A * M_B / (M_A + M_B)
V0 = 0.1                                  # closing speed [m/s]
BAR = Fixture("bar", (0.0, 0.0, 0.0), length=0.4, radius=0.02)
SPHERE = [[0.0, 0.0, 0.0, 0.05]]          # at A's centre of mass, radius 0.05 m


def head_on(law: ContactLaw, h=1e-5):
    """A (a sphere) flies at B's bar along x through both centres of mass."""
    a = FreeBody(M_A, np.eye(3), com=(-0.0705, 0.0, 0.0), velocity=(V0, 0.0, 0.0))
    b = FreeBody(M_B, np.diag([100.0, 150.0, 200.0]))
    run = collide(law, a, SPHERE, b, BAR, 1.0, h=h, stride=100)
    va = run.states[-1, 0, S_P] / M_A
    vb = run.states[-1, 1, S_P] / M_B
    return run, (vb - va) / V0, M_B * vb


@pytest.mark.parametrize("zeta", [0.05, 0.2, 0.4])
def test_linear_spring_damper_restitution_and_impulse(zeta):
    law = ContactLaw.linear_with_ratio(2e4, zeta, M_EFF, tensile=True)
    run, e, impulse_b = head_on(law)
    e_true = math.exp(-zeta * math.pi / math.sqrt(1.0 - zeta * zeta))
    assert e == pytest.approx(e_true, rel=1e-3)       # the issue asks 1 %
    assert impulse_b == pytest.approx(M_EFF * V0 * (1.0 + e_true), rel=1e-3)
    assert run.impulse() == pytest.approx(M_EFF * V0 * (1.0 + e_true), rel=1e-3)
    # the contact lasts half a damped period
    wn = math.sqrt(2e4 / M_EFF)
    duration = np.count_nonzero(run.force != 0.0) * run.h
    assert duration == pytest.approx(math.pi / (wn * math.sqrt(1 - zeta * zeta)), rel=1e-3)


@pytest.mark.parametrize("zeta", [0.1, 0.4])
def test_linear_law_that_only_pushes(zeta):
    law = ContactLaw.linear_with_ratio(2e4, zeta, M_EFF)
    _, e, impulse_b = head_on(law)
    wd = math.sqrt(1.0 - zeta * zeta)
    th = math.pi - math.atan(2.0 * zeta * wd / (1.0 - 2.0 * zeta * zeta))
    e_true = -math.exp(-zeta * th / wd) * (math.cos(th) - zeta / wd * math.sin(th))
    assert e == pytest.approx(e_true, rel=1e-3)
    assert impulse_b == pytest.approx(M_EFF * V0 * (1.0 + e_true), rel=1e-3)
    # it returns more than the pulling damper lets go
    assert e > math.exp(-zeta * math.pi / wd)


def test_hunt_crossley_matches_the_one_dimensional_ode():
    law = ContactLaw(5e5, "hunt-crossley", 1.5, 2.0)
    _, e, _ = head_on(law)

    def rhs(t, y):
        d, dd = y
        f = law.stiffness * max(d, 0.0) ** 1.5 * (1.0 + 2.0 * dd) if d > 0 else 0.0
        return [dd, -max(f, 0.0) / M_EFF]

    def lift_off(t, y):
        return y[0]
    lift_off.terminal, lift_off.direction = True, -1
    sol = solve_ivp(rhs, (0.0, 1.0), [1e-12, V0], method="DOP853", rtol=1e-12, atol=1e-15,
                    events=lift_off)
    e_ode = -sol.y_events[0][0][1] / V0
    assert e == pytest.approx(e_ode, rel=1e-5)
    # Hunt and Crossley's small-speed estimate e ~ 1 - 2/3 d v0
    assert e == pytest.approx(1.0 - 2.0 / 3.0 * 2.0 * V0, abs=0.02)


def test_momentum_conserved_through_an_oblique_frictional_contact():
    law = ContactLaw(3e4, "hunt-crossley", 1.5, 0.5, friction=0.6, slip_velocity=1e-3)
    rot = Rotation.from_rotvec([0.3, 0.2, -0.4])
    a = FreeBody(40.0, [[2.0, 0.1, 0.0], [0.1, 3.0, 0.2], [0.0, 0.2, 2.5]],
                 com=(-0.05, -0.05, 0.05), velocity=(0.12, -0.01, 0.02),
                 attitude=Rotation.from_rotvec([0.0, 0.1, 0.0]).as_quat(), rate=(0.1, -0.2, 0.3))
    fixture = Fixture("ring", (0.3, -0.1, 0.05), rot.as_matrix(), "cylinder", 0.2, 0.15)
    b = FreeBody(300.0, np.diag([100.0, 150.0, 220.0]), com=(0.0, 0.0, 0.0),
                 velocity=(0.0, 0.01, 0.0), rate=(0.02, 0.05, -0.03))
    spheres = [[0.1, 0.05, 0.0, 0.03], [0.1, -0.05, 0.0, 0.03], [0.12, 0.0, 0.05, 0.03]]
    run = collide(law, a, spheres, b, fixture, 1.5, h=2e-5, stride=500)
    assert run.force.max() > 1.0                       # they did touch ...
    assert run.force[-1] == 0.0                        # ... and parted
    P, L = run.momentum()
    assert np.max(np.linalg.norm(P - P[0], axis=1)) / np.linalg.norm(P[0]) < 1e-10
    assert np.max(np.linalg.norm(L - L[0], axis=1)) / np.linalg.norm(L[0]) < 1e-10

    def kinetic(k):
        T = 0.0
        for i, body in enumerate((a, b)):
            s = run.states[k, i]
            R = Rotation.from_quat(s[9:13]).as_matrix()
            w = R @ np.linalg.solve(body.inertia, R.T @ s[6:9])
            T += s[3:6] @ s[3:6] / (2 * body.mass) + 0.5 * s[6:9] @ w
        return T
    assert kinetic(-1) < kinetic(0)                   # damping and friction dissipate


def test_friction_is_regularised_coulomb():
    law = ContactLaw(1e4, friction=0.4, slip_velocity=1e-3)
    f = law.friction_force(10.0, [0.3, -0.4, 0.0])
    assert np.linalg.norm(f) == pytest.approx(4.0, rel=1e-5)       # mu f_n when sliding
    assert np.dot(f, [0.3, -0.4, 0.0]) < 0                           # against the slip
    slow = law.friction_force(10.0, [1e-4, 0.0, 0.0])
    assert np.linalg.norm(slow) < 0.4 * 4.0                          # below it near rest


@pytest.mark.parametrize("shape", ["bar", "cylinder"])
def test_signed_distance_against_a_sampled_surface(shape):
    rot = Rotation.from_rotvec([0.4, -0.2, 0.7]).as_matrix()
    f = Fixture("f", (0.2, -0.1, 0.3), rot, shape, length=0.5, radius=0.1)
    # the surface, sampled in the fixture's frame
    th, z = np.meshgrid(np.linspace(0, 2 * np.pi, 361), np.linspace(-0.25, 0.25, 251))
    side = np.stack([0.1 * np.cos(th), 0.1 * np.sin(th), z], -1).reshape(-1, 3)
    if shape == "bar":
        u, v = np.meshgrid(np.linspace(0, 2 * np.pi, 361), np.linspace(0, np.pi / 2, 91))
        cap = np.stack([0.1 * np.sin(v) * np.cos(u), 0.1 * np.sin(v) * np.sin(u),
                        0.25 + 0.1 * np.cos(v)], -1).reshape(-1, 3)
    else:
        r, u = np.meshgrid(np.linspace(0, 0.1, 51), np.linspace(0, 2 * np.pi, 361))
        cap = np.stack([r * np.cos(u), r * np.sin(u), 0.25 + 0 * r], -1).reshape(-1, 3)
    cap2 = cap * [1, 1, -1]
    surface = np.concatenate([side, cap, cap2]) @ rot.T + f.position
    rng = np.random.default_rng(4)
    for _ in range(40):
        p = f.position + rng.uniform(-0.5, 0.5, 3)
        sd, n = signed_distance(f, p)
        d = np.min(np.linalg.norm(surface - p, axis=1))
        assert abs(abs(sd) - d) < 2e-3, (p, sd, d)
        assert np.linalg.norm(n) == pytest.approx(1.0)
        if sd > 1e-3:      # outside: the normal points away from the nearest surface point
            q = surface[np.argmin(np.linalg.norm(surface - p, axis=1))]
            assert np.dot(n, (p - q) / np.linalg.norm(p - q)) > 0.99


@pytest.mark.parametrize("table, message", [
    ({"stiffness": 0}, "[contact] stiffness"),
    ({"law": "spring"}, "[contact] law: expected one of hunt-crossley, linear"),
    ({"law": "linear"}, "[contact] damping: required"),
    ({"law": "linear", "damping": 10, "hc_damping": 0.1}, "[contact] hc_damping: only for"),
    ({"damping": 10}, "[contact] damping: only for law = \"linear\""),
    ({"friction": -0.1}, "[contact] friction"),
    ({"stifness": 1e4}, "[contact] unknown key 'stifness'"),
])
def test_contact_table_errors_name_the_key(table, message):
    with pytest.raises(ScenarioError) as exc:
        contact_from_table(table, "c.toml")
    assert message in str(exc.value) and str(exc.value).startswith("c.toml: ")


def test_contact_table_defaults():
    law = contact_from_table({"stiffness": 2e4}, "c.toml")
    assert law.law == "hunt-crossley" and law.exponent == 1.5 and law.damping == 0.2
    lin = contact_from_table({"law": "linear", "damping": 30.0}, "c.toml")
    assert lin.exponent == 1.0
    assert lin.normal(0.01, 0.1) == pytest.approx(1e4 * 0.01 + 30.0 * 0.1)
    assert lin.normal(0.01, -10.0) == 0.0 and lin.normal(-0.01, 0.0) == 0.0
