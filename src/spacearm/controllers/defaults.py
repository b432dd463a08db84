"""Default gains that fit the robot: every law's gains from its joint-space
inertia, its efforts and a target bandwidth.

The classes' own defaults are the paper's numbers for its 2-link arm (about
1 kg m^2 per joint, no effort limit).  On another robot they are off by
orders of magnitude (a 500 kg servicer's shoulder, a 1e-3 kg m^2 wrist), so a
scenario with a ``[robot]`` table and no ``[controllers.NAME]`` table (a
``spacearm simulate --robot`` run, or a file that gives no gains for that law)
takes its gains from :func:`fit`, by one rule for every law (a table that
gives some keys keeps the class defaults for the rest, as before; in Python,
:func:`controller` builds a fitted controller for any robot and reference):

1. **The design inputs**, at the run's start pose ``q0``: the controllers'
   joint-space inertia ``M = M(q0)`` (H* on a floating base), its diagonal
   ``m_i = M_ii``, the efforts ``tau_max`` and the *design step*
   ``d_i = max_t |q_d,i(t) - q0_i|`` over the run's reference (at least
   1 deg, or 1 cm for a prismatic joint): the largest error a joint starts
   with or is asked to make.
2. **One bandwidth for every joint**, ``wn = min(WN_TARGET, wn_effort,
   wn_velocity, wn_sample)``, within ``[WN_MIN, WN_MAX]``:

   * ``WN_TARGET = 5 rad/s`` (a critically damped step settles to 2 % in
     about 1.2 s);
   * ``wn_effort``: a step of the design step's size needs ``wn^2 |(M d)_i|``
     at t = 0 with CTC and NSMCTC (their model multiplies the whole M),
     ``wn^2 m_i d_i`` with PD and SMC, and that torque is at most
     ``EFFORT_SHARE = 1/2`` of ``tau_max_i`` on every joint (the other half
     for the reference's own feed-forward and the coupling);
   * ``wn_velocity``: the step's peak rate ``wn d_i / e`` (at t = 1/wn,
     critically damped) at most ``VELOCITY_SHARE = 0.8`` of the joint's
     velocity limit (the URDF's ``<limit velocity>``);
   * ``wn_sample``: the fastest closed-loop pole ``wn rho`` stays under
     ``SAMPLE_SHARE / Ts`` (``SAMPLE_SHARE = 0.05``), ``rho`` the largest
     eigenvalue of ``M^-1 diag(m)`` for the laws whose gains are per joint in
     torque units (PD, SMC: coupling makes a joint faster than its own
     ``m_i`` says), ``rho = 1`` for the laws that cancel M (CTC, NSMCTC).
3. **The gains**, each law critically damped at ``wn`` (its error dynamics a
   double pole at ``-wn`` on the nominal model):

   * **CTC** (acceleration units): ``Kp = wn^2``, ``Kd = 2 wn``;
   * **PD** (torque units): ``Kp_i = wn^2 m_i``, ``Kd_i = 2 wn m_i``;
   * **SMC**: ``Lambda = wn`` and ``A_i = wn m_i`` (the reaching rate
     ``A_i/m_i = wn``: e and s both decay at wn, and the step torque at
     t = 0 is ``A lambda d = wn^2 m_i d_i``); ``alpha_i = 0.01 A_i`` (the
     switching term worth a 0.01 rad/s sliding error);
   * **NSMCTC**: the CTC part ``Kp = wn^2``, ``Kd = wn`` with the equivalent
     slope bounded by ``slope_max = wn`` (so that ``Lambda_c + Kd = 2 wn``),
     Lambda1, Lambda2 the paper's; the sliding terms ``A_i = wn^2 m_i /
     Lambda1`` (near zero they add ``wn^2`` of stiffness; saturated,
     ``|tau_SW| <= A_i``, the torque of a 1/Lambda1 = 0.01 rad step),
     ``alpha_i = 0.1 A_i``, and the network bounded by ``w_max =
     0.1 min_i A_i`` (at most ``N_HIDDEN w_max`` per joint).

4. **The Cartesian impedance** (:class:`~spacearm.controllers.impedance.
   Impedance`, :func:`fit_impedance`) by the same bandwidth on the frame's
   apparent inertia ``Lambda = (J M^-1 J^T)^+`` at the reference's pose at
   the run's end (where the law settles; the start pose is often a
   stretched, singular arm), J its Jacobian in the base frame:
   ``K_i = Lambda_ii wn^2``, ``D_i = 2 Lambda_ii wn`` per Cartesian axis,
   ``D_q = 2 wn m_i`` per joint (the self-motion), with
   ``wn = WN_TARGET`` lowered until the sampled loop's fastest poles obey the
   sample-time rule: ``sqrt(max eig(M^-1 J^T K J)) Ts`` and ``max eig(M^-1
   (J^T D J + D_q)) Ts / 2`` at most ``SAMPLE_SHARE`` (a light wrist under a
   gripper's stiffness is what binds on the servicer).

The result carries the bandwidth, what bound it and a sentence saying where
the gains came from, which failure messages print.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from spacearm.controllers.ctc import CTC
from spacearm.controllers.nsmctc import NSMCTC
from spacearm.controllers.pd import PD
from spacearm.controllers.smc import SMC
from spacearm.validation import SpacearmError

WN_TARGET = 5.0      # [rad/s] target bandwidth
WN_MIN = 1.0         # [rad/s] floor (NSMCTC's kp_box starts at 1)
WN_MAX = 20.0        # [rad/s] ceiling (NSMCTC's kd_box, kp_box: wn, wn^2 inside them)
EFFORT_SHARE = 0.5   # share of tau_max a step of the design step may take at t = 0
VELOCITY_SHARE = 0.8  # share of the velocity limit the step's peak rate may reach
SAMPLE_SHARE = 0.05  # fastest pole times Ts
STEP_MIN_REVOLUTE = math.radians(1.0)   # [rad] smallest design step
STEP_MIN_PRISMATIC = 0.01               # [m]

FITTED = (CTC, PD, SMC, NSMCTC)


@dataclass(frozen=True)
class Fitted:
    """Gains fitted to a robot by :func:`fit`, and why."""

    law: str
    gains: dict = field(default_factory=dict)
    wn: float = math.nan          # [rad/s]
    bound_by: str = ""            # "the target bandwidth", "the efforts of joint j (name)", ...
    robot: str = ""

    def describe(self) -> str:
        return (f"derived from {self.robot} (wn = {self.wn:.3g} rad/s, bound by "
                f"{self.bound_by}; spacearm.controllers.defaults)")


def _law(cls: type) -> str | None:
    for base in FITTED:
        if issubclass(cls, base):
            return base.__name__.lower()
    return None


def _is_impedance(cls: type) -> bool:
    from spacearm.controllers.impedance import Impedance

    return isinstance(cls, type) and issubclass(cls, Impedance)


def fits(cls: type) -> bool:
    """Whether :func:`fit` (or :func:`fit_impedance`) knows a rule for
    controller class ``cls``."""
    return _law(cls) is not None or _is_impedance(cls)


def fit_impedance(robot, q0, sample_time: float, link: str | None = None,
                  point=(0.0, 0.0, 0.0)) -> Fitted:
    """The impedance's gains for ``robot`` designed at joints ``q0`` (rule 4
    of the module's docstring), for the frame ``link`` (default the last
    link)."""
    from spacearm.models.chain import frame_kinematics, pack_chain

    n = robot.n_joints
    q0 = np.broadcast_to(np.asarray(q0, float), (n,))
    frame = link if link is not None else robot.link_names[-1]
    _, _, J = frame_kinematics(pack_chain(robot, frame, point), q0)
    M = robot.mass_matrices(q0[None, :])[0]
    Minv = np.linalg.inv(M)
    lam = np.clip(np.diag(np.linalg.pinv(J @ Minv @ J.T)), 0.0, None)
    m = np.diag(M)
    why = "the target bandwidth"
    wn = WN_TARGET

    def poles(w):
        K, D = lam * w ** 2, 2 * lam * w
        stiff = np.max(np.abs(np.linalg.eigvals(Minv @ (J.T * K) @ J)))
        damp = np.max(np.abs(np.linalg.eigvals(Minv @ ((J.T * D) @ J + np.diag(2 * w * m)))))
        return max(math.sqrt(stiff), 0.5 * damp) * sample_time

    for _ in range(60):   # halve down to the sample-time rule
        if poles(wn) <= SAMPLE_SHARE or wn <= 1e-3:
            break
        wn *= 0.5
        why = f"the sample time {sample_time:g} s"
    r = lambda v: tuple(float(f"{x:.6g}") for x in np.atleast_1d(v))  # noqa: E731
    gains = {"stiffness": r(lam * wn ** 2), "damping": r(2 * lam * wn),
             "joint_damping": r(2 * wn * m)}
    return Fitted("impedance", gains, float(wn), why, robot.name)


def design_step(q_ref: np.ndarray, q0: np.ndarray, prismatic) -> np.ndarray:
    """``max_t |q_d(t) - q0|`` per joint (``q_ref`` (N, n)), floored at 1 deg
    (revolute) or 1 cm (prismatic)."""
    d = np.max(np.abs(np.asarray(q_ref, float) - np.asarray(q0, float)[None, :]), axis=0)
    floor = np.where(np.asarray(prismatic, bool), STEP_MIN_PRISMATIC, STEP_MIN_REVOLUTE)
    return np.maximum(d, floor)


def fit(cls: type, M: np.ndarray, step: np.ndarray, tau_max, sample_time: float, *,
        velocity=np.inf, robot: str = "the robot", joint_names=None) -> Fitted:
    """The default gains of law ``cls`` (PD, CTC, SMC, NSMCTC or a subclass)
    for joint-space inertia ``M`` (n, n) at the start pose, design step
    ``step`` (n,), efforts ``tau_max`` (n, or one number; inf: none),
    control period ``sample_time`` [s] and velocity limits ``velocity`` (n,
    or one number; inf: none), by the module's rule."""
    law = _law(cls)
    if law is None:
        raise SpacearmError(f"defaults: no rule for {cls.__name__} (one of "
                            f"{', '.join(c.__name__ for c in FITTED)})")
    M = np.asarray(M, float)
    n = M.shape[0]
    step = np.asarray(step, float)
    tmax = np.broadcast_to(np.asarray(tau_max, float), (n,))
    names = joint_names or [f"q{j + 1}" for j in range(n)]
    m = np.diag(M).copy()
    whole = law in ("ctc", "nsmctc")           # the model multiplies the whole M
    need = np.abs(M @ step) if whole else m * step  # step torque per wn^2
    if whole:
        # the coupling can cancel (M d)_i on a joint; never count less than its own share
        need = np.maximum(need, m * step)
    candidates = [(WN_TARGET, "the target bandwidth")]
    with np.errstate(divide="ignore", invalid="ignore"):
        room = np.where(np.isfinite(tmax), EFFORT_SHARE * tmax / need, np.inf)
    j = int(np.argmin(room))
    if np.isfinite(room[j]):
        candidates.append((math.sqrt(room[j]),
                           f"the efforts of joint {j + 1} ({names[j]}): {tmax[j]:g}"))
    vmax = np.broadcast_to(np.asarray(velocity, float), (n,))
    vroom = np.where(np.isfinite(vmax), math.e * VELOCITY_SHARE * vmax / step, np.inf)
    j = int(np.argmin(vroom))
    if np.isfinite(vroom[j]):
        candidates.append((float(vroom[j]), f"the velocity limit of joint {j + 1} "
                                            f"({names[j]}): {vmax[j]:g}"))
    rho = 1.0 if whole else float(np.max(np.linalg.eigvals(np.linalg.solve(M, np.diag(m))).real))
    candidates.append((SAMPLE_SHARE / (sample_time * max(rho, 1.0)),
                       f"the sample time {sample_time:g} s"))
    wn, why = min(candidates, key=lambda c: c[0])
    if wn < WN_MIN:
        wn, why = WN_MIN, f"its floor {WN_MIN:g} rad/s (below it {why})"
    wn = min(wn, WN_MAX)
    r = lambda v: tuple(float(f"{x:.6g}") for x in np.broadcast_to(v, (n,)))  # noqa: E731
    if law == "ctc":
        g = {"kp": r(wn ** 2), "kd": r(2 * wn)}
    elif law == "pd":
        g = {"kp": r(wn ** 2 * m), "kd": r(2 * wn * m)}
    elif law == "smc":
        a = wn * m
        g = {"lam": r(wn), "A": r(a), "alpha": r(0.01 * a)}
    else:
        lam1 = NSMCTC.lam1 if np.ndim(NSMCTC.lam1) == 0 else min(NSMCTC.lam1)
        a = wn ** 2 * m / lam1
        g = {"kp": r(wn ** 2), "kd": r(wn), "slope_max": float(f"{wn:.6g}"),
             "A": r(a), "alpha": r(0.1 * a), "w_max": float(f"{0.1 * a.min():.6g}")}
    return Fitted(law, g, float(wn), why, robot)


def for_scenario(sc, cls: type, trajectory: str | None = None) -> Fitted:
    """:func:`fit` for a scenario: its controllers' model at its start pose,
    the design step of its reference over its run, its actuator's efforts."""
    ref = sc.reference(trajectory)
    n = sc.plant.n_joints
    t = np.linspace(0.0, sc.t_final, 401)
    q_ref = ref.evaluate(t)[0]
    if q_ref.shape[1] == 1 and n > 1:
        q_ref = np.repeat(q_ref, n, axis=1)
    x0 = sc.initial_state(ref)
    q0 = sc.plant.joint_state(x0)[0]
    if _is_impedance(cls):
        table = sc.doc.get("controllers", {}).get("impedance", {})
        return fit_impedance(sc.model, q_ref[-1], sc.sample_time, table.get("link"),
                             table.get("point", (0.0, 0.0, 0.0)))
    M = sc.model.mass_matrices(q0[None, :])[0]
    tree = sc.plant.tree
    step = design_step(q_ref, q0, [k == "prismatic" for k in tree.joint_types])
    tau_max = np.broadcast_to(np.asarray(sc.actuator.tau_max, float), (n,))
    return fit(cls, M, step, tau_max, sc.sample_time, velocity=tree.velocity,
               robot=sc.plant.name, joint_names=list(tree.joint_names))


# the gains a failure message names for a law that is not fitted (the paper's arm)
PAPER_KEYS = {"ctc": ("kp", "kd"), "pd": ("kp", "kd"), "smc": ("lam", "A", "alpha"),
              "nsmctc": ("kp", "kd", "lam1", "lam2", "A", "alpha", "slope_max")}


def controller(name: str, robot, reference, t_final: float, *, sample_time: float = 1e-3,
               q0=None, tau_max=None, **overrides):
    """Controller ``name`` with gains fitted to ``robot`` (a Robot) for
    ``reference`` over ``[0, t_final]``, from the start pose ``q0`` (default
    at rest at q = 0, ``spacearm.simulate``'s start) and the efforts
    ``tau_max`` (default the URDF's); ``overrides`` win over the fitted gains.

    >>> ctrl = controller("nsmctc", robot, SetPoint(q=0.3), 5.0)   # doctest: +SKIP
    """
    from spacearm.controllers.registry import CONTROLLERS, canonical

    cls = CONTROLLERS[canonical(name)]
    n = robot.n_joints
    q0 = np.zeros(n) if q0 is None else np.broadcast_to(np.asarray(q0, float), (n,))
    if _is_impedance(cls):
        q_end = reference.evaluate(np.array([float(t_final)]))[0][-1]
        fitted = fit_impedance(robot, np.broadcast_to(q_end, (n,)), sample_time,
                               overrides.get("link"), overrides.get("point", (0.0, 0.0, 0.0)))
        return cls(model=robot, sample_time=sample_time, **{**fitted.gains, **overrides})
    q_ref = reference.evaluate(np.linspace(0.0, t_final, 401))[0]
    if q_ref.shape[1] == 1 and n > 1:
        q_ref = np.repeat(q_ref, n, axis=1)
    tree = robot.tree
    step = design_step(q_ref, q0, [k == "prismatic" for k in tree.joint_types])
    tmax = tree.effort if tau_max is None else tau_max
    fitted = fit(cls, robot.mass_matrices(q0[None, :])[0], step, tmax, sample_time,
                 velocity=tree.velocity, robot=robot.name, joint_names=list(tree.joint_names))
    return cls(model=robot, sample_time=sample_time, **{**fitted.gains, **overrides})
