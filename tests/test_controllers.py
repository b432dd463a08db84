"""Controllers: the kernel contract, validation, and torques recomputed by hand.

Every entry of ``CONTROLLERS`` (NSMCTC included) goes through the generic
contract; PD, CTC and SMC torques are recomputed with numpy from the
model's M, C, G (and, for the default arm, from the textbook two-link
formulas) and compared with the kernel's first logged torque.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from spacearm import (
    CTC,
    PD,
    SMC,
    ArmParams,
    FixedBaseArm,
    SetPoint,
    Sine,
    SineDisturbance,
    simulate,
)
from spacearm.controllers import CONTROLLERS, SWITCHING, Controller
from spacearm.controllers.base import switch
from spacearm.controllers.smc import PARAMS as smc_layout
from spacearm.validation import SpacearmError

NOMINAL = FixedBaseArm()
# a model unlike the plant, so that a torque computed from the plant would show
OTHER = FixedBaseArm(ArmParams(m=(1.3, 0.8), l=(1.1, 0.9), lc=(0.6, 0.5), I=(0.05, 0.03),
                               g=9.81))
# loose tracking bounds over 1 s of the paper's sine on the nominal plant [rad]
# (PD has no gravity compensation: its error is tenths of a radian)
TRACKING_BOUND = {"pd": 0.5}
DEFAULT_BOUND = 0.01
SIGNED_FIELDS = {"td_hat", "w0"}   # the only per-joint values that may be negative


# --------------------------------------------------------------------------
# the generic contract


def check_controller(name: str, cls: type) -> None:
    ctrl = cls(NOMINAL)
    assert isinstance(ctrl, Controller)
    assert dataclasses.is_dataclass(ctrl)
    with pytest.raises(dataclasses.FrozenInstanceError):
        ctrl.sample_time = 1.0
    assert ctrl.model is NOMINAL and ctrl.sample_time > 0
    assert isinstance(ctrl.code, int) and ctrl.code >= 0
    p = ctrl.params_vector()
    assert isinstance(p, np.ndarray) and p.ndim == 1 and p.dtype == float
    assert np.all(np.isfinite(p))
    np.testing.assert_array_equal(p, ctrl.params_vector())
    s0 = ctrl.initial_state()
    assert isinstance(s0, np.ndarray) and s0.ndim == 1 and s0.size >= 1
    assert np.all(np.isfinite(s0))

    r = simulate(NOMINAL, ctrl, Sine.paper(), 1.0)
    assert r.success, r.message
    n = len(r.t)
    assert n == round(1.0 / ctrl.sample_time) + 1
    assert np.all(np.isfinite(r.tau)) and np.all(np.isfinite(r.x))
    assert tuple(r.internals) == ctrl.log_names()
    assert all(v.shape == (n,) for v in r.internals.values())
    assert r.controller_state.shape == s0.shape
    assert np.all(np.isfinite(r.controller_state))
    np.testing.assert_array_equal(ctrl.initial_state(), s0)   # not mutated by the run
    bound = TRACKING_BOUND.get(name, DEFAULT_BOUND)
    err = np.abs(r.e).max()
    print(f"{name}: max |e| over 1 s = {err:.3g} rad")
    assert err < bound
    # the error started at zero (at rest on the reference): the law did act
    assert np.abs(r.tau).max() > 1.0
    # a second run from the same controller is the same run
    r2 = simulate(NOMINAL, ctrl, Sine.paper(), 1.0)
    np.testing.assert_array_equal(r.x, r2.x)


@pytest.mark.parametrize("name", sorted(CONTROLLERS))
def test_controller_contract(name):
    check_controller(name, CONTROLLERS[name])


def test_controller_codes_are_distinct():
    from spacearm.controllers.registry import code_of

    codes = [code_of(cls) for cls in CONTROLLERS.values()]
    assert len(set(codes)) == len(codes)
    assert [NOMINAL_CTRL.code for NOMINAL_CTRL in (PD(NOMINAL), SMC(NOMINAL))] == [
        code_of(PD), code_of(SMC)]


# --------------------------------------------------------------------------
# invalid parameters, generated from each dataclass's fields


def _invalid_cases():
    cases = []
    for cname, cls in sorted(CONTROLLERS.items()):
        for bad in (0.0, -1e-3, math.nan, math.inf, "fast"):
            cases.append((cname, "sample_time", bad))
        for bad in ("arm", None, ArmParams()):
            cases.append((cname, "model", bad))
        for f in dataclasses.fields(cls):
            if f.name in ("model", "sample_time"):
                continue
            d = f.default if f.default is not dataclasses.MISSING else f.default_factory()
            if isinstance(d, bool):
                continue
            if isinstance(d, str):
                cases.append((cname, f.name, "no-such-" + d))
            elif f.name in cls.JOINT_FIELDS or f.name in getattr(cls, "JOINT_ARRAYS", {}):
                # a per-joint value: one number for every joint, or one per joint
                size = 2 * getattr(cls, "JOINT_ARRAYS", {}).get(f.name, 1)
                cases += [(cname, f.name, math.nan), (cname, f.name, (math.nan,) * size),
                          (cname, f.name, (1.0,) * (size + 1)), (cname, f.name, "ab"),
                          (cname, f.name, (1.0,) * (size - 1) + (math.inf,))]
                if f.name not in SIGNED_FIELDS:
                    cases += [(cname, f.name, -1.0), (cname, f.name, (-1.0,) + (1.0,) * (size - 1))]
            elif isinstance(d, float) or d is None:   # None: an optional number
                cases += [(cname, f.name, math.nan)]
                if f.name not in SIGNED_FIELDS:
                    cases.append((cname, f.name, -1.0))
            elif isinstance(d, tuple) and len(d) == 2:
                cases += [(cname, f.name, (math.nan, 1.0)), (cname, f.name, (1.0, 2.0, 3.0)),
                          (cname, f.name, "ab"), (cname, f.name, (1.0, math.inf))]
                if f.name not in SIGNED_FIELDS:
                    cases.append((cname, f.name, (-1.0, 1.0)))
            elif isinstance(d, tuple):
                cases += [(cname, f.name, d + (0.0,)), (cname, f.name, (math.nan,) * len(d))]
            else:
                raise AssertionError(f"{cname}.{f.name}: no invalid values for {d!r}")
    return cases


@pytest.mark.parametrize("cname, field, bad", _invalid_cases(),
                         ids=lambda v: str(v) if not isinstance(v, ArmParams) else "ArmParams")
def test_invalid_parameter_raises_naming_it(cname, field, bad):
    cls = CONTROLLERS[cname]
    kwargs = {"model": NOMINAL, field: bad}
    with pytest.raises(SpacearmError) as info:
        cls(**kwargs)
    msg = str(info.value)
    assert msg.startswith(field) and msg[len(field)] in ":[", msg


@pytest.mark.parametrize("field, bad", [("lam", (0.0, 1.0)), ("phi", 0.0)])
def test_smc_strictly_positive_fields(field, bad):
    with pytest.raises(SpacearmError, match=rf"^{field}\b"):
        SMC(NOMINAL, **{field: bad})


def test_every_switching_name_is_accepted():
    for name in SWITCHING:
        vec = SMC(NOMINAL, switching=name).params_vector()
        assert smc_layout.get(vec, "switching", 2)[0] == SWITCHING[name]


# --------------------------------------------------------------------------
# SMC switching functions


@pytest.mark.parametrize("name, s, phi, value", [
    ("sign", 0.3, 0.05, 1.0), ("sign", -2.0, 0.05, -1.0), ("sign", 0.0, 0.05, 0.0),
    ("sign", 1e-300, 0.05, 1.0),
    ("sat", 0.2, 0.5, 0.4), ("sat", -0.2, 0.5, -0.4), ("sat", 0.5, 0.5, 1.0),
    ("sat", 0.7, 0.5, 1.0), ("sat", -3.0, 0.5, -1.0), ("sat", 0.0, 0.5, 0.0),
    ("tanh", 0.2, 0.5, 0.3799489622552249), ("tanh", -0.15, 0.05, -0.9950547536867305),
    ("tanh", 0.0, 0.5, 0.0),
    ("sin", 0.3, 0.05, 0.29552020666133955), ("sin", -1.2, 7.0, -0.9320390859672263),
    ("sin", math.pi / 2, 0.05, 1.0),
])
def test_switching_function_values(name, s, phi, value):
    assert switch(SWITCHING[name], s, phi) == pytest.approx(value, rel=1e-15, abs=1e-300)


def _f(name, s, phi):
    """The switching functions as documented, in numpy."""
    return {"sign": np.sign(s), "sat": np.clip(s / phi, -1.0, 1.0),
            "tanh": np.tanh(s / phi), "sin": np.sin(s)}[name]


@pytest.mark.parametrize("name", sorted(SWITCHING))
def test_smc_sliding_torque_in_the_kernel(name):
    """The logged robust torque is -alpha f(s) - A s with the logged s, and
    s = Lambda e + e' of the logged state."""
    ctrl = SMC(NOMINAL, lam=(4.0, 6.0), A=(10.0, 14.0), alpha=(0.3, 0.2), switching=name,
               phi=0.1)
    x0 = np.array([0.05, -0.04, 0.0, 0.0])
    r = simulate(NOMINAL, ctrl, Sine.paper(), 0.5, x0=x0,
                 disturbance=SineDisturbance(amplitude=(0.5, 0.5)))
    assert r.success
    s = r.s
    np.testing.assert_allclose(s, np.asarray(ctrl.lam) * r.e + r.ed, rtol=0, atol=1e-13)
    expected = -np.asarray(ctrl.alpha) * _f(name, s, ctrl.phi) - np.asarray(ctrl.A) * s
    sw = np.column_stack([r.internals["tau_sw1"], r.internals["tau_sw2"]])
    np.testing.assert_allclose(sw, expected, rtol=0, atol=1e-12)
    # the run crossed from outside the boundary layer to inside it
    assert np.abs(s).max() > ctrl.phi and np.abs(s[-1]).max() < ctrl.phi


# --------------------------------------------------------------------------
# SMC on a perfect model: V = 1/2 s^T M s decays


def test_smc_lyapunov_decay_on_a_perfect_model():
    """With the model equal to the plant and no disturbance,
    M s' + C s = -A s - alpha sin(s), and since M' - 2C is skew
    V' = -s^T A s - alpha s^T sin(s), so (for |s| < pi)
        -2 (A_max + alpha_max) / lambda_min(M) <= V'/V <= -2 A_min / lambda_max(M).
    """
    ctrl = SMC(NOMINAL)                     # paper: A = (12.5, 15), alpha = 0.05, sin
    ref = Sine.paper()
    qr, qdr, _ = ref.evaluate(0.0)
    e0, ed0 = np.array([0.2, -0.15]), np.array([0.0, 0.1])
    x0 = NOMINAL.start_state(qr[0] + e0, qdr[0] + ed0)
    r = simulate(NOMINAL, ctrl, ref, 4.0, x0=x0)
    assert r.success
    s = r.s
    s0 = np.asarray(ctrl.lam) * e0 + ed0
    np.testing.assert_allclose(s[0], s0, rtol=0, atol=1e-15)
    assert np.abs(s).max() < math.pi
    M = np.array([NOMINAL.mass_matrix(q) for q in r.q])
    V = 0.5 * np.einsum("ni,nij,nj->n", s, M, s)
    # s -> 0 and V never increases
    assert np.abs(s[-1]).max() < 1e-3 * np.abs(s0).max()
    assert np.all(np.diff(V[1:]) <= 1e-15 * V[0])
    # the decay rate, while V is well above the floor that the zero-order
    # hold leaves (an O(Ts) residual of the moving reference)
    early = V > 1e-3 * V[0]
    k = np.nonzero(early)[0][:-1]
    rate = np.log(V[k + 1] / V[k]) / ctrl.sample_time
    lam = np.linalg.eigvalsh(M[early])
    A, alpha = np.asarray(ctrl.A), np.asarray(ctrl.alpha)
    fastest = -2 * (A.max() + alpha.max()) / lam.min()
    slowest = -2 * A.min() / lam.max()
    print(f"SMC: V'/V in [{rate.min():.3g}, {rate.max():.3g}], bounds [{fastest:.3g}, "
          f"{slowest:.3g}]")
    assert rate.min() >= 1.05 * fastest
    assert rate.max() <= 0.95 * slowest


# --------------------------------------------------------------------------
# torques recomputed by hand


def textbook_terms(q, qd, g=9.8):
    """M, C, G of the Lewis-Abdallah-Dawson arm (unit point masses at the ends
    of unit links): the textbook closed form, independent of the derivation."""
    c1, c2, s2, c12 = math.cos(q[0]), math.cos(q[1]), math.sin(q[1]), math.cos(q[0] + q[1])
    M = np.array([[3 + 2 * c2, 1 + c2], [1 + c2, 1.0]])
    C = np.array([[-s2 * qd[1], -s2 * (qd[0] + qd[1])], [s2 * qd[0], 0.0]])
    G = np.array([2 * g * c1 + g * c12, g * c12])
    return M, C, G


def model_terms(model, q, qd):
    return model.mass_matrix(q), model.coriolis_matrix(q, qd), model.gravity_forces(q)


def first_torque(ctrl, x0, t0):
    """The kernel's torque at the first sample, measured state = x0."""
    r = simulate(NOMINAL, ctrl, Sine.paper(), ctrl.sample_time, x0=x0, t0=t0)
    assert r.success and r.t[0] == t0
    return r.tau[0]


STATES = [(0.0, np.array([0.1, -0.2, 0.3, 0.0])),
          (0.7, np.array([-0.4, 1.1, -0.5, 0.8])),
          (3.1, np.array([1.3, 0.2, 1.5, -2.0]))]


def hand_pd(ctrl, q, qd, r, rd, rdd):
    return -np.asarray(ctrl.kp) * (q - r) - np.asarray(ctrl.kd) * (qd - rd)


def hand_ctc(ctrl, q, qd, r, rd, rdd, terms):
    """Eq. (23) with e = q - q_d: tau = M (qdd_d - Kd e' - Kp e) + C qd + G."""
    M, C, G = terms
    e, ed = q - r, qd - rd
    return M @ (rdd - np.asarray(ctrl.kd) * ed - np.asarray(ctrl.kp) * e) + C @ qd + G


def hand_smc(ctrl, q, qd, r, rd, rdd, terms):
    """Eq. (17): tau = M qdd_r + C qd_r + G + Td_hat - alpha f(s) - A s."""
    M, C, G = terms
    lam = np.asarray(ctrl.lam)
    e, ed = q - r, qd - rd
    s = lam * e + ed
    qd_r, qdd_r = rd - lam * e, rdd - lam * ed
    return (M @ qdd_r + C @ qd_r + G + np.asarray(ctrl.td_hat)
            - np.asarray(ctrl.alpha) * _f(ctrl.switching, s, ctrl.phi) - np.asarray(ctrl.A) * s)


@pytest.mark.parametrize("t0, x0", STATES, ids=["t0=0", "t0=0.7", "t0=3.1"])
def test_torques_by_hand(t0, x0):
    q, qd = x0[:2], x0[2:]
    r, rd, rdd = (a[0] for a in Sine.paper().evaluate(t0))
    assert np.abs(rd).max() > 0 and np.abs(rdd).max() > 0   # the feed-forward matters
    pd = PD(OTHER, kp=(80.0, 60.0), kd=(9.0, 7.0))
    ctc_other = CTC(OTHER, kp=(30.0, 20.0), kd=(11.0, 9.0))
    ctc_nominal = CTC(NOMINAL, kp=(30.0, 20.0), kd=(11.0, 9.0))
    smc_other = SMC(OTHER, lam=(4.0, 6.0), A=(10.0, 14.0), alpha=(0.3, 0.2), switching="sat",
                    phi=0.1, td_hat=(0.05, -0.02))
    smc_nominal = SMC(NOMINAL)              # the paper's: sin switching
    cases = [
        (pd, hand_pd(pd, q, qd, r, rd, rdd)),
        (ctc_other, hand_ctc(ctc_other, q, qd, r, rd, rdd, model_terms(OTHER, q, qd))),
        (ctc_nominal, hand_ctc(ctc_nominal, q, qd, r, rd, rdd, textbook_terms(q, qd))),
        (smc_other, hand_smc(smc_other, q, qd, r, rd, rdd, model_terms(OTHER, q, qd))),
        (smc_nominal, hand_smc(smc_nominal, q, qd, r, rd, rdd, textbook_terms(q, qd))),
    ]
    for ctrl, expected in cases:
        np.testing.assert_allclose(first_torque(ctrl, x0, t0), expected, rtol=1e-12,
                                   atol=1e-12, err_msg=repr(ctrl))
    # the controllers use their model, not the plant: OTHER's torque differs
    # from the same law on the nominal model by more than the tolerance
    assert np.abs(first_torque(ctc_other, x0, t0) - first_torque(ctc_nominal, x0, t0)).max() > 0.1


def test_pd_ignores_its_model_and_ctc_needs_it_at_rest():
    """At rest on a set point, PD gives zero torque whatever its model; CTC
    gives exactly the model's gravity torque G(q)."""
    q = np.array([0.4, -0.9])
    x0 = np.concatenate([q, [0.0, 0.0]])
    for model in (NOMINAL, OTHER):
        r = simulate(NOMINAL, PD(model), SetPoint(tuple(q)), 0.01, x0=x0)
        np.testing.assert_array_equal(r.tau[0], 0.0)
        r = simulate(NOMINAL, CTC(model), SetPoint(tuple(q)), 0.01, x0=x0)
        np.testing.assert_allclose(r.tau[0], model.gravity_forces(q), rtol=1e-13)
    np.testing.assert_allclose(NOMINAL.gravity_forces(q), textbook_terms(q, [0.0, 0.0])[2],
                               rtol=1e-13)
