"""Is a controller's sampled loop stable at its sample time?  Checked before any run.

Every law of the package holds its torque over one control period (zero-order
hold).  Near the reference, each law's *linear part* turns the error
``x = (e, e')`` (2n) into a joint acceleration held over the period,
``u_k = -(Kp_eff e_k + Kd_eff e'_k)`` (n x n matrices), and the error obeys the
double integrator ``e'' = u``.  Sampled exactly (ZOH), one period is::

    x_{k+1} = Ad x_k + Bd u_{k-d},   Ad = [[I, Ts I], [0, I]],
                                     Bd = [[Ts^2/2 I], [Ts I]]

with ``d`` the sensor's delay in samples.  The loop is stable when every
eigenvalue of that map lies inside the unit circle; the check computes its
spectral radius ``rho`` (the largest over the configurations of the
reference, since the inertia M(q) varies) and predicts a divergence when
``rho > 1`` (``rho = 1``, a law with no proportional gain, is marginal:
the error does not grow exponentially).  What each law contributes (one function per law below,
``CRITERIA``):

* **PD** ``tau = -Kp e - Kd e'``: no model, so the inertia divides the gains:
  ``Kp_eff = M^-1 Kp``, ``Kd_eff = M^-1 Kd``, M the controller's model of
  the plant (H* on a floating base) along the reference.  For one joint of
  inertia m and no delay, the Jury conditions below with ``Kp/m, Kd/m``.
* **CTC** eq. (23) ``tau = M (qdd_d - Kd e' - Kp e) + C qd + G``: the nominal
  model cancels the dynamics, ``Kp_eff = Kp``, ``Kd_eff = Kd``.  Per joint
  the characteristic polynomial is ``z^2 - (2 - Kd Ts - Kp Ts^2/2) z + 1 -
  Kd Ts + Kp Ts^2/2`` and the Jury conditions read: stable iff ``Kp > 0``,
  ``Kd Ts < 2`` and ``Kp Ts / 2 < Kd``.
* **SMC** eq. (17) with ``s = Lambda e + e'``: the reference acceleration
  ``qdd_d - Lambda e'`` (eq. 9) through the model plus the reaching term
  ``-A s - alpha f(s)``, linearised: ``Kd_eff = Lambda + M^-1 A'``,
  ``Kp_eff = M^-1 A' Lambda`` with ``A' = A + alpha f'(0)`` (``f'(0)`` = 1
  for ``sin``, ``1/phi`` for ``sat`` and ``tanh``; ``sign`` is a bounded
  relay with no linear part: it adds chattering of about ``alpha Ts / m``,
  not an unstable pole).  The slope dominates: the sliding surface is
  followed only if ``Lambda Ts < 2`` (well below, for a well-damped loop).
* **NSMCTC** (coherent reading, ``controllers/nsmctc.py``): the feed-forward
  ``M (qdd_d - (Lambda_c + Kd) e' - Kp e)`` with the equivalent slope
  ``Lambda_c = min(Lambda1 / Lambda2, slope_max)`` (eq. 61), plus the
  sliding terms ``-A s - alpha sin(s)`` with ``s = tanh(Lambda1 e +
  Lambda2 e')``: ``Kd_eff = (Lambda_c + Kd) + M^-1 (A + alpha) Lambda2``,
  ``Kp_eff = Kp + M^-1 (A + alpha) Lambda1``.  The paper's Lambda1/Lambda2 =
  2000 1/s needs ``Lambda_N Ts < 2``, i.e. Ts below about 1 ms, and well
  below for damping (the paper's numbers at 1 ms: ``Lambda_N Ts = 2.01``,
  rho = 1.01, a divergence in 14 ms).  The ``literal`` variant feeds the
  unbounded slope Lambda1/Lambda2 into the second model term:
  ``Kd_eff = Kd + Lambda1/Lambda2 + ...``.  The network's output is bounded
  (``w_max``) and starts at ``w0``: not part of the linear loop.

The check uses the *initial* gains: NSMCTC's adaptation moves them within
their boxes during a run, which no fixed-gain criterion can follow; a law
whose gains adapt far from their start may still diverge.  Noise, torque
limits, the actuator's loss of effectiveness and the plant's own model
error are not in it either: a stable prediction is necessary, not
sufficient.  A registered controller of another class is checked if it
defines ``sample_time_gains(self, M) -> (Kp_eff, Kd_eff, keys, remedy)``;
otherwise it is not checked.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from spacearm.controllers.ctc import CTC
from spacearm.controllers.nsmctc import NSMCTC
from spacearm.controllers.pd import PD
from spacearm.controllers.smc import SMC

MAX_DELAY = 50      # [samples] a longer sensor delay is left out of the check (its size)
PATH_POINTS = 21    # configurations of the reference at which M(q) is taken
TOLERANCE = 1e-9    # rho within this of 1: marginal, not unstable


@dataclass(frozen=True)
class SampleTimeCheck:
    """The verdict of the check on one controller at one sample time."""

    controller: str           # its registry name
    sample_time: float        # [s]
    radius: float             # spectral radius of the sampled error map (> 1: unstable)
    keys: tuple[str, ...]     # the scenario keys that set it
    detail: str               # the law's own criterion, with numbers
    remedy: str

    @property
    def stable(self) -> bool:
        return bool(self.radius <= 1.0 + TOLERANCE)

    def message(self) -> str:
        """One line: what, why, which keys, the remedy."""
        return (f"{self.controller.upper()} at sample_time = {self.sample_time:g} s: the "
                f"sampled loop is unstable (spectral radius {self.radius:.4g} > 1; "
                f"{self.detail}); keys {', '.join(self.keys)}; {self.remedy}")

    def brief(self) -> str:
        """A few words for a table or a run's message."""
        return f"predicted unstable (rho = {self.radius:.3g}; {self.detail})" \
            if not self.stable else f"predicted stable (rho = {self.radius:.3g})"


def _joint(v, n: int) -> np.ndarray:
    return np.broadcast_to(np.asarray(v, dtype=float), (n,)).copy()


def _f0(switching: str, phi: float) -> float:
    """f'(0) of a switching function (the relay ``sign`` has no linear part)."""
    return {"sign": 0.0, "sat": 1.0 / phi, "tanh": 1.0 / phi, "sin": 1.0}[switching]


Gains = tuple[np.ndarray, np.ndarray, tuple[str, ...], str, str]


def _pd(c: PD, Minv: np.ndarray) -> Gains:
    n = c.n_joints
    kp, kd = np.diag(_joint(c.kp, n)), np.diag(_joint(c.kd, n))
    return (Minv @ kp, Minv @ kd, ("sample_time", "kp", "kd"),
            f"max Kd Ts / m = {np.max(np.diag(Minv @ kd)) * c.sample_time:.3g}",
            "lower kd (and kp) or the sample_time")


def _ctc(c: CTC, Minv: np.ndarray) -> Gains:
    n = c.n_joints
    kp, kd = _joint(c.kp, n), _joint(c.kd, n)
    return (np.diag(kp), np.diag(kd), ("sample_time", "kp", "kd"),
            f"max Kd Ts = {np.max(kd) * c.sample_time:.3g}, max Kp Ts^2 = "
            f"{np.max(kp) * c.sample_time ** 2:.3g} (needs Kp Ts^2 < 4 - 2 Kd Ts)",
            "lower kd and kp or the sample_time")


def _smc(c: SMC, Minv: np.ndarray) -> Gains:
    n = c.n_joints
    lam = _joint(c.lam, n)
    a = np.diag(_joint(c.A, n) + _joint(c.alpha, n) * _f0(c.switching, c.phi))
    I = np.eye(n)
    return (Minv @ a @ np.diag(lam), np.diag(lam) @ I + Minv @ a,
            ("sample_time", "lam", "A", "alpha"),
            f"Lambda Ts = {np.max(lam) * c.sample_time:.4g} (needs < 2)",
            f"lower lam to at most about {0.2 / c.sample_time:g} 1/s (0.2 / Ts) or the "
            "sample_time")


def _nsmctc(c: NSMCTC, Minv: np.ndarray) -> Gains:
    n = c.n_joints
    l1, l2 = _joint(c.lam1, n), _joint(c.lam2, n)
    kp, kd = _joint(c.kp, n), _joint(c.kd, n)
    slope = l1 / l2
    keys = ["sample_time", "lam1", "lam2"]
    if c.variant == "literal":
        lam_c = slope
    else:
        lam_c = slope if c.slope_max is None else np.minimum(slope, c.slope_max)
        keys.append("slope_max")
    a = _joint(c.A, n) + _joint(c.alpha, n)
    kp_eff = np.diag(kp) + Minv @ np.diag(a * l1)
    kd_eff = np.diag(lam_c + kd) + Minv @ np.diag(a * l2)
    ts = c.sample_time
    remedy = (f"set slope_max to at most about {0.2 / ts:g} 1/s (0.2 / Ts, as paper-1khz "
              "does) or a smaller sample_time" if c.variant != "literal" else
              f"lower lam1/lam2 to at most about {0.2 / ts:g} 1/s or the sample_time")
    return (kp_eff, kd_eff, (*keys, "kp", "kd"),
            f"(Lambda_N + Kd) Ts = {np.max(lam_c + kd) * ts:.4g} with Lambda_N = "
            f"{np.max(lam_c):g} 1/s (needs < 2)", remedy)


CRITERIA: dict[type, Callable] = {PD: _pd, CTC: _ctc, SMC: _smc, NSMCTC: _nsmctc}


def _criterion(ctrl) -> Callable | None:
    own = getattr(ctrl, "sample_time_gains", None)
    if callable(own):
        return lambda c, Minv: own(Minv)
    for cls in type(ctrl).__mro__:
        if cls in CRITERIA:
            return CRITERIA[cls]
    return None


def closed_loop(kp_eff: np.ndarray, kd_eff: np.ndarray, ts: float, delay: int = 0) -> np.ndarray:
    """The sampled error map of ``e'' = -(Kp_eff e + Kd_eff e')`` held over ``ts``
    (ZOH), the measurement ``delay`` samples old: (2n (d + 1)) square."""
    n = kp_eff.shape[0]
    I, Z = np.eye(n), np.zeros((n, n))
    Ad = np.block([[I, ts * I], [Z, I]])
    Bd = np.vstack([0.5 * ts * ts * I, ts * I])
    K = np.hstack([kp_eff, kd_eff])
    m = 2 * n
    d = int(delay)
    if d == 0:
        return Ad - Bd @ K
    P = np.zeros((m * (d + 1), m * (d + 1)))
    P[:m, :m] = Ad
    P[:m, m * d:] = -Bd @ K
    P[m:, :m * d] = np.eye(m * d)     # shift the history
    return P


def check(ctrl, name: str, configurations: np.ndarray, delay: int = 0
          ) -> SampleTimeCheck | None:
    """The check of ``ctrl`` (registry ``name``) with its model's inertia at
    each row of ``configurations`` (N, n); None for a law without a criterion."""
    crit = _criterion(ctrl)
    if crit is None:
        return None
    q = np.atleast_2d(np.asarray(configurations, dtype=float))
    masses = ctrl.model.mass_matrices(q)
    delay = int(delay) if 0 <= delay <= MAX_DELAY else 0
    worst, info = -1.0, None
    for M in masses:
        Minv = np.linalg.inv(M)
        kp_eff, kd_eff, keys, detail, remedy = crit(ctrl, Minv)
        rho = float(np.max(np.abs(np.linalg.eigvals(
            closed_loop(kp_eff, kd_eff, ctrl.sample_time, delay)))))
        if not math.isfinite(rho):
            rho = math.inf
        if rho > worst:
            worst, info = rho, (keys, detail, remedy)
    keys, detail, remedy = info
    if delay:
        detail += f", with the sensor's delay of {delay} samples"
        keys = (*keys, "[sensor] delay")
    return SampleTimeCheck(name, float(ctrl.sample_time), worst, tuple(keys), detail, remedy)


def check_scenario(sc, name: str, ctrl=None, trajectory: str | None = None,
                   t_final: float | None = None) -> SampleTimeCheck | None:
    """:func:`check` of the scenario's controller ``name`` (or ``ctrl``) along
    its reference (``trajectory``, over ``t_final``) and its initial state."""
    ctrl = sc.controller(name) if ctrl is None else ctrl
    return check(ctrl, name, configurations(sc, trajectory, t_final),
                 getattr(sc.sensor, "delay", 0))


def configurations(sc, trajectory: str | None = None, t_final: float | None = None
                   ) -> np.ndarray:
    """Joint configurations (N, n) a scenario's runs pass through: its
    reference at ``PATH_POINTS`` times and its initial state (a tracking
    scenario), or the start and the stow pose (a capture scenario)."""
    if hasattr(sc, "reference"):
        tf = sc.t_final if t_final is None else t_final
        q = sc.reference(trajectory).evaluate(np.linspace(0.0, tf, PATH_POINTS))[0]
        if sc.initial_q is not None:
            q = np.vstack([np.radians(np.asarray(sc.initial_q, dtype=float))[None, :], q])
        return q
    return np.vstack([np.asarray(sc.q0, dtype=float), np.asarray(sc.stow_q, dtype=float)])


def add_argument(parser) -> None:
    """The ``--strict`` option of the commands that run a scenario's controllers."""
    parser.add_argument(
        "--strict", action="store_true",
        help="refuse (exit 2) a controller whose sampled loop the sample-time check "
             "predicts unstable at the scenario's sample_time, instead of warning")


def warn(sc, names, strict: bool, prefix: str, trajectory: str | None = None,
         t_final: float | None = None, ctrls: dict | None = None, write=None
         ) -> dict[str, SampleTimeCheck]:
    """Check each controller of ``names`` on ``sc`` before the runs: a warning
    line on stderr for each predicted unstable (``prefix: warning: ...``), or,
    with ``strict``, a :class:`~spacearm.validation.SpacearmError` naming the
    scenario file and keys (the command's exit code 2).  Returns the checks
    by name (the unstable ones), for the runs' messages."""
    import sys

    from spacearm.validation import SpacearmError

    write = write or sys.stderr.write
    found = {}
    for name in names:
        ctrl = (ctrls or {}).get(name)
        res = check_scenario(sc, name, ctrl, trajectory, t_final)
        if res is None or res.stable:
            continue
        found[name] = res
        where = f"{sc.source}: [scenario] sample_time and [controllers.{name}]"
        if strict:
            raise SpacearmError(f"--strict: {where}: {res.message()}")
        write(f"{prefix}: warning: {where}: {res.message()} (the run goes ahead; "
              "--strict makes this an error)\n")
    return found


def predicted(result_message: str, res: SampleTimeCheck | None) -> str:
    """A failed run's message, with the check's prediction when it made one."""
    if res is None or res.stable:
        return result_message
    return (f"{result_message}; the sample-time check predicted it (spectral radius "
            f"{res.radius:.4g} > 1; {res.detail})")


__all__ = ["CRITERIA", "SampleTimeCheck", "check", "check_scenario", "closed_loop",
           "predicted", "warn"]
