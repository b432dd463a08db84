"""Agreement with MuJoCo, an independent rigid-body engine (test-only).

The planar arm is written as MJCF: hinge joints about z, each link's inertial
frame at its centre of mass (``lc``, ``lc_perp``) with ``izz`` the inertia
about z; no damping, armature, friction or contacts (there are no geoms).
Compared at random states and parameters: the joint-space mass matrix
(``mj_fullM`` after ``mj_forward``), the bias forces ``qfrc_bias = C qd + G``
and the forward accelerations ``qacc`` under ``qfrc_applied = tau``.

MuJoCo requires each body's principal inertias to be positive and to satisfy
the triangle inequality (A + B >= C); the in-plane inertias ixx, iyy do not
enter planar motion about z, so they are set to izz (a valid body).
"""

from __future__ import annotations

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from support.closed_forms import Fixed, Free  # noqa: E402

N_SAMPLES = 40
RTOL = 1e-9


def rel_err(a, b) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


def _inertial(pos, mass, izz) -> str:
    # MuJoCo needs inertias > mjMINVAL (1e-15): a point mass (izz = 0) gets
    # 1e-12 kg m^2, far below the tolerances of the comparisons
    i = max(izz, 1e-12)
    return (f'<inertial pos="{pos[0]!r} {pos[1]!r} 0" mass="{mass!r}" '
            f'diaginertia="{i!r} {i!r} {i!r}"/>')


def _links_xml(p, mount=(0.0, 0.0)) -> str:
    return f"""
      <body name="link1" pos="{mount[0]!r} {mount[1]!r} 0">
        <joint name="q1" type="hinge" axis="0 0 1" pos="0 0 0"/>
        {_inertial((p.lc[0], p.lc_perp[0]), p.m[0], p.I[0])}
        <body name="link2" pos="{p.l[0]!r} 0 0">
          <joint name="q2" type="hinge" axis="0 0 1" pos="0 0 0"/>
          {_inertial((p.lc[1], p.lc_perp[1]), p.m[1], p.I[1])}
        </body>
      </body>"""


def fixed_base_mjcf(p) -> str:
    return f"""
<mujoco model="planar2">
  <option gravity="0 {-p.g!r} 0" integrator="RK4" timestep="0.001"/>
  <worldbody>{_links_xml(p)}
  </worldbody>
</mujoco>"""


def free_floating_mjcf(p, b) -> str:
    return f"""
<mujoco model="planar2_free">
  <option gravity="0 0 0" integrator="RK4" timestep="0.001"/>
  <worldbody>
    <body name="base" pos="0 0 0">
      <joint name="x0" type="slide" axis="1 0 0" pos="0 0 0"/>
      <joint name="y0" type="slide" axis="0 1 0" pos="0 0 0"/>
      <joint name="th0" type="hinge" axis="0 0 1" pos="0 0 0"/>
      {_inertial((0.0, 0.0), b.m, b.I)}{_links_xml(p, b.mount)}
    </body>
  </worldbody>
</mujoco>"""


def full_mass_matrix(model, data) -> np.ndarray:
    M = np.zeros((model.nv, model.nv))
    try:                                   # MuJoCo >= 4: (m, d, dst)
        mujoco.mj_fullM(model, data, M)
    except TypeError:                      # MuJoCo 3: (m, dst, qM)
        mujoco.mj_fullM(model, M, data.qM)
    return M


def mujoco_terms(model, data, qpos, qvel, tau):
    data.qpos[:] = qpos
    data.qvel[:] = qvel
    data.qfrc_applied[:] = tau
    mujoco.mj_forward(model, data)
    return full_mass_matrix(model, data), data.qfrc_bias.copy(), data.qacc.copy()


def _check_model(model, nv):
    assert model.nv == nv
    assert not np.any(model.dof_damping) and not np.any(model.dof_armature)
    assert not np.any(model.dof_frictionloss) and model.ngeom == 0


def test_fixed_base_vs_mujoco(rng, random_arm):
    worst = dict(M=0.0, bias=0.0, qacc=0.0)
    for _ in range(N_SAMPLES):
        arm = Fixed(random_arm(rng))
        model = mujoco.MjModel.from_xml_string(fixed_base_mjcf(arm.params))
        _check_model(model, 2)
        data = mujoco.MjData(model)
        for _ in range(3):
            q = rng.uniform(-np.pi, np.pi, 2)
            qd = rng.uniform(-3, 3, 2)
            tau = rng.uniform(-20, 20, 2)
            M, bias, qacc = mujoco_terms(model, data, q, qd, tau)
            h = arm.coriolis_matrix(q, qd) @ qd + arm.gravity(q)
            worst["M"] = max(worst["M"], rel_err(arm.mass_matrix(q), M))
            worst["bias"] = max(worst["bias"], rel_err(h, bias))
            worst["qacc"] = max(worst["qacc"], rel_err(arm.forward_dynamics(q, qd, tau), qacc))
    print("\nfixed base vs MuJoCo, max rel err: "
          + ", ".join(f"{k} {v:.2e}" for k, v in worst.items()))
    assert max(worst.values()) < RTOL


def test_fixed_base_gravity_only_vs_mujoco():
    """The Lewis arm (point masses): at rest the bias is gravity alone, a
    separate check of G's sign; M is the hand-written 3 + 2c, 1 + c, 1."""
    arm = Fixed()
    model = mujoco.MjModel.from_xml_string(fixed_base_mjcf(arm.params))
    data = mujoco.MjData(model)
    M, bias, _ = mujoco_terms(model, data, [0.0, 0.0], [0.0, 0.0], [0.0, 0.0])
    np.testing.assert_allclose(bias, [29.4, 9.8], rtol=1e-12)
    np.testing.assert_allclose(arm.gravity([0.0, 0.0]), bias, rtol=1e-12)
    np.testing.assert_allclose(M, [[5.0, 2.0], [2.0, 1.0]], rtol=1e-11)
    np.testing.assert_allclose(arm.mass_matrix([0.0, 0.0]), M, rtol=1e-11)


def test_free_floating_vs_mujoco(rng, random_arm, random_base):
    worst = dict(M=0.0, bias=0.0, qacc=0.0)
    for _ in range(N_SAMPLES):
        ff = Free(random_arm(rng, g=0.0), random_base(rng))
        model = mujoco.MjModel.from_xml_string(free_floating_mjcf(ff.arm, ff.base))
        _check_model(model, 5)
        data = mujoco.MjData(model)
        for _ in range(3):
            x = np.concatenate([rng.uniform(-2, 2, 2), rng.uniform(-np.pi, np.pi, 3)])
            xd = rng.uniform(-2, 2, 5)
            tau = rng.uniform(-20, 20, 2)
            M, bias, qacc = mujoco_terms(model, data, x, xd, np.r_[0.0, 0.0, 0.0, tau])
            worst["M"] = max(worst["M"], rel_err(ff.mass_matrix(x), M))
            worst["bias"] = max(worst["bias"], rel_err(ff.coriolis_matrix(x, xd) @ xd, bias))
            worst["qacc"] = max(worst["qacc"], rel_err(ff.forward_dynamics(x, xd, tau), qacc))
    print("\nfree-floating vs MuJoCo, max rel err: "
          + ", ".join(f"{k} {v:.2e}" for k, v in worst.items()))
    assert max(worst.values()) < RTOL
