"""NSMCTC's torque and one adaptation step recomputed by hand from the
equations of docs/paper-notes.md (coherent reading), against the kernel."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import spacearm as sa
from spacearm.controllers.nsmctc import N_HIDDEN, STATE, _default_hidden


def _hand_step(arm, c, q, qd, q_ref):
    """Torque and next state of NSMCTC at one sample (reference at rest)."""
    e, ed = q - q_ref, qd.copy()
    kp, kd = c.joint_values("kp"), c.joint_values("kd")   # per joint (defaults: one number)
    l1, l2 = c.joint_values("lam1"), c.joint_values("lam2")
    A, al = c.joint_values("A"), c.joint_values("alpha")
    k0, k1, k2 = c.joint_values("k0"), c.joint_values("k1"), c.joint_values("k2")
    W = c.w0_values().reshape(2, N_HIDDEN)
    hidden = _default_hidden()
    V = hidden[: N_HIDDEN * 4].reshape(N_HIDDEN, 4)
    b = hidden[N_HIDDEN * 4:]
    y = l1 * e + l2 * ed                                   # eq. (27)
    s = np.tanh(y)                                         # eq. (28)
    lam_c = l1 / l2 if c.slope_max is None else np.minimum(l1 / l2, c.slope_max)  # eq. (61)
    vr = -lam_c * e                                        # eq. (8), qd_d = 0
    v = -lam_c * ed - kd * ed - kp * e                     # eq. (9) + (22), qdd_d = 0
    sw = -A * s - al * np.sin(s)                           # eq. (17)
    phi = np.array([np.tanh(V @ np.array([s[i], np.sin(s[i]), q[i], qd[i]]) + b + k0[i])
                    for i in range(2)])                    # eq. (29)-(32)
    tau_nn = np.sum(W * phi, axis=1)                       # eq. (41), (44)
    M = arm.mass_matrix(q)
    C = arm.coriolis_matrix(q, qd)
    tau = M @ v + C @ vr + arm.gravity_forces(q) + sw + tau_nn    # eq. (45)-(46)
    sig = k1 * e + k2 * ed                                 # eq. (42)
    W1 = np.clip(W - c.sample_time * c.eta_w * phi * sig[:, None], -c.w_max, c.w_max)
    ts = c.sample_time                                     # rates per second
    kp1 = np.clip(kp + ts * c.eta_kp * e * e, *c.kp_box)   # eq. (47), (49)
    kd1 = np.clip(kd + ts * c.eta_kd * e * ed, *c.kd_box)  # eq. (48), (50)
    g = (A + al * np.cos(s)) * (1 - s * s)
    l11 = np.clip(l1 + ts * c.eta_lam1 * e * e * g, *c.lam1_box)    # eq. (59)
    l21 = np.clip(l2 + ts * c.eta_lam2 * e * ed * g, *c.lam2_box)   # eq. (60)
    return tau, kp1, kd1, l11, l21, W1


@pytest.mark.parametrize("seed, slope_max", [(0, None), (1, None), (2, 200.0)])
def test_one_step_by_hand(seed, slope_max):
    rng = np.random.default_rng(seed)
    arm = sa.FixedBaseArm(sa.ArmParams(m=(1.2, 0.8), lc=(0.5, 0.6), I=(0.1, 0.05)))
    c = sa.NSMCTC(model=arm, eta_kp=5e4, eta_kd=5e4, eta_lam1=5e4, eta_lam2=5e4,
                  w0=tuple(rng.normal(0, 0.5, 2 * N_HIDDEN)), slope_max=slope_max)
    q_ref = rng.uniform(-1, 1, 2)
    q = q_ref + rng.uniform(-0.05, 0.05, 2)
    qd = rng.uniform(-0.3, 0.3, 2)
    r = sa.simulate(arm, c, sa.SetPoint(tuple(q_ref)), c.sample_time,
                    x0=np.concatenate([q, qd]))
    tau, kp1, kd1, l11, l21, W1 = _hand_step(arm, c, q, qd, q_ref)
    np.testing.assert_allclose(r.tau[0], tau, rtol=1e-12, atol=1e-12)
    cs = r.controller_state   # adapted once (after sample 0), not at the final sample
    np.testing.assert_allclose(STATE.get(cs, "kp", 2), kp1, rtol=1e-13)
    np.testing.assert_allclose(STATE.get(cs, "kd", 2), kd1, rtol=1e-13)
    np.testing.assert_allclose(STATE.get(cs, "lam1", 2), l11, rtol=1e-13)
    np.testing.assert_allclose(STATE.get(cs, "lam2", 2), l21, rtol=1e-13)
    np.testing.assert_allclose(STATE.get(cs, "w", 2), W1.ravel(), rtol=1e-12, atol=1e-15)
    # descent directions: gains grow with e^2, the network moves against phi * sig
    assert np.all(kp1 > np.array(c.kp)) and np.all(l11 > np.array(c.lam1))


def test_chained_runs_equal_one_run():
    """The last sample's torque is logged, not applied, and does not adapt:
    two chained runs are the single run (the mission relies on it)."""
    sc_arm = sa.FixedBaseArm()
    plant = sa.FixedBaseArm(sa.ArmParams(m=(1.0, 1.3)))
    c = sa.NSMCTC(model=sc_arm, slope_max=200.0)  # a 1 kHz loop: 2000 1/s is beyond it
    ref = sa.Sine.paper()
    whole = sa.simulate(plant, c, ref, 2.0)
    first = sa.simulate(plant, c, ref, 1.0)
    second = sa.simulate(plant, c, ref, 1.0, t0=1.0, x0=first.x[-1],
                         controller_state=first.controller_state)
    np.testing.assert_allclose(second.tau, whole.tau[1000:], rtol=0, atol=1e-12)
    np.testing.assert_allclose(second.controller_state, whole.controller_state, atol=1e-14)


def _hand_step_additive(arm, c, q, qd, q_ref):
    """The additive reading of eq. (45)-(46) with the paper's network (Fig. 3):
    tau_CTC (eq. 23) + U_SMC (-Lambda_N s - A s - alpha sin s) + tau_NN, the
    network one n-10-n map from every joint's s + K_i0 to every joint's torque."""
    from spacearm.controllers.nsmctc import paper_hidden

    e, ed = q - q_ref, qd.copy()
    kp, kd = c.joint_values("kp"), c.joint_values("kd")
    l1, l2 = c.joint_values("lam1"), c.joint_values("lam2")
    A, al = c.joint_values("A"), c.joint_values("alpha")
    k0, k1, k2 = c.joint_values("k0"), c.joint_values("k1"), c.joint_values("k2")
    W = c.w0_values().reshape(2, N_HIDDEN)                 # output neuron i: row i
    V = paper_hidden(2) * c.hidden_scale                   # input i -> hidden j
    b = _default_hidden()[N_HIDDEN * 4:]
    s = np.tanh(l1 * e + l2 * ed)                          # eq. (27)-(28)
    phi = np.tanh((s + k0) @ V + b)                        # one hidden layer (Fig. 3)
    tau_nn = W @ phi                                       # eq. (41), (44)
    lam_n = l1 / l2                                        # eq. (61)
    u_smc = -lam_n * s - A * s - al * np.sin(s)            # eq. (30)-(32)
    M = arm.mass_matrix(q)
    tau_ctc = (M @ (-kd * ed - kp * e) + arm.coriolis_matrix(q, qd) @ qd
               + arm.gravity_forces(q))                    # eq. (23), qdd_d = 0
    tau = tau_ctc + u_smc + tau_nn                         # eq. (45)-(46)
    W1 = np.clip(W - c.sample_time * c.eta_w * np.outer(k1 * e + k2 * ed, phi),
                 -c.w_max, c.w_max)                        # eq. (42)
    step = c.sample_time if c.eta_unit == "per second" else 1.0
    kp1 = np.clip(kp + step * c.eta_kp * e * e, *c.kp_box)
    g = (lam_n + A + al * np.cos(s)) * (1 - s * s)
    l11 = np.clip(l1 + step * c.eta_lam1 * e * e * g, *c.lam1_box)
    return tau, kp1, l11, W1


@pytest.mark.parametrize("seed, unit", [(0, "per second"), (3, "per sample")])
def test_additive_reading_with_the_papers_network_by_hand(seed, unit):
    rng = np.random.default_rng(seed)
    arm = sa.FixedBaseArm(sa.ArmParams(m=(1.2, 0.8), lc=(0.5, 0.6), I=(0.1, 0.05)))
    eta = 5e4 if unit == "per second" else 5.0
    c = sa.NSMCTC(model=arm, variant="additive", eta_kp=eta, eta_kd=eta, eta_lam1=eta,
                  eta_lam2=eta, eta_unit=unit, w0=tuple(rng.normal(0, 0.5, 2 * N_HIDDEN)))
    assert c.net == "paper"   # the additive reading's default network
    q_ref = rng.uniform(-1, 1, 2)
    q = q_ref + rng.uniform(-0.005, 0.005, 2)
    qd = rng.uniform(-0.03, 0.03, 2)
    r = sa.simulate(arm, c, sa.SetPoint(tuple(q_ref)), c.sample_time,
                    x0=np.concatenate([q, qd]))
    tau, kp1, l11, W1 = _hand_step_additive(arm, c, q, qd, q_ref)
    np.testing.assert_allclose(r.tau[0], tau, rtol=1e-12, atol=1e-10)
    cs = r.controller_state
    np.testing.assert_allclose(STATE.get(cs, "kp", 2), kp1, rtol=1e-13)
    np.testing.assert_allclose(STATE.get(cs, "lam1", 2), l11, rtol=1e-13)
    np.testing.assert_allclose(STATE.get(cs, "w", 2), W1.ravel(), rtol=1e-12, atol=1e-15)
    # the per-joint network stays available as a named variant, and differs
    pj = sa.simulate(arm, dataclasses.replace(c, net="per-joint"), sa.SetPoint(tuple(q_ref)),
                     c.sample_time, x0=np.concatenate([q, qd]))
    assert not np.allclose(pj.tau[0], r.tau[0])


def test_the_readings_are_scenario_keys_and_a_bad_one_names_its_key():
    import copy

    from spacearm.scenarios import build_scenario, load_document
    from spacearm.validation import SpacearmError

    path, raw = load_document("paper-uncertain")
    doc = copy.deepcopy(raw)
    doc["controllers"]["nsmctc"].update(variant="additive", eta_unit="per sample")
    c = build_scenario(doc, str(path)).controller("nsmctc")
    assert (c.variant, c.net, c.eta_unit) == ("additive", "paper", "per sample")
    for key, bad in (("net", "two"), ("eta_unit", "per hour"), ("variant", "mixed")):
        doc = copy.deepcopy(raw)
        doc["controllers"]["nsmctc"][key] = bad
        with pytest.raises(SpacearmError) as err:
            build_scenario(doc, str(path)).controller("nsmctc")
        assert str(path) in str(err.value) and key in str(err.value)


@pytest.mark.parametrize("reading", [{}, {"variant": "additive"}, {"variant": "literal"},
                                     {"net": "paper"}])
def test_the_scratch_contents_never_reach_the_torque(reading):
    """The work array is scratch: every entry the step reads it has written in
    the same step, and the lanes that pad its tanh loops to whole SIMD vectors
    are computed and never read.  Scratch full of nan gives the bits of scratch
    full of zeros, on the paper arm and on the 7-joint servicer."""
    from spacearm.experiments import cost
    from spacearm.scenarios import load_scenario

    for scenario in ("paper", "servicer"):
        sc = load_scenario(scenario)
        p = cost.step_loop(sc, sc.controller("nsmctc", **reading), 0.05)
        ends = []
        for fill in (0.0, np.nan):
            c = p.arrays(work_fill=fill)
            tau = np.zeros(p.ctrl.n_joints)
            acc = p.run(c, tau)
            ends.append((acc, tau.copy(), c.state.copy()))
        assert np.isfinite(ends[0][0])
        assert ends[0][0] == ends[1][0]
        assert np.array_equal(ends[0][1], ends[1][1]) and np.array_equal(ends[0][2], ends[1][2])
