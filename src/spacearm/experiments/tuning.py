"""Levenberg-Marquardt tuning of NSMCTC's initial gains and network (section 4).

The paper trains its network offline with Levenberg-Marquardt "to minimise
the error between the network's predictions and the desired position".  Here
the decision vector is NSMCTC's *initial* state: the gains Kp, Kd, the
sliding-layer weights Lambda1, Lambda2 (each mapped into its projection box
by a logistic map, since MINPACK's LM takes no bounds) and the 20 output
weights of the network (a tanh map into |w| <= w_max); the residuals are the tracking
errors e = q - q_d of a closed-loop run on a training trajectory, every
``stride``-th sample, both joints.  SciPy's ``least_squares(method="lm")``
(MINPACK) minimises their sum of squares; its Jacobian is computed by forward
differences, all columns in one ``simulate_batch`` call (the kernel runs them
in parallel).  The online adaptation of eq. (42)-(61) then starts from the
tuned values.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import least_squares

from spacearm.controllers.nsmctc import N_HIDDEN, NSMCTC
from spacearm.scenarios import Scenario
from spacearm.simulation import simulate_batch
from spacearm.validation import SpacearmError

_GAINS = ("kp", "kd", "lam1", "lam2")


def _boxes(c: NSMCTC) -> tuple[np.ndarray, np.ndarray]:
    lo = np.repeat([getattr(c, f"{n}_box")[0] for n in _GAINS], 2)
    hi = np.repeat([getattr(c, f"{n}_box")[1] for n in _GAINS], 2)
    return lo, hi


def _pack(c: NSMCTC) -> np.ndarray:
    lo, hi = _boxes(c)
    g = np.concatenate([c.joint_values(n) for n in _GAINS])
    u = np.clip((g - lo) / (hi - lo), 1e-6, 1 - 1e-6)
    w = np.clip(c.w0_values() / c.w_max, -1 + 1e-6, 1 - 1e-6)
    return np.concatenate([np.log(u / (1 - u)), np.arctanh(w)])


def _unpack(c: NSMCTC, z: np.ndarray) -> NSMCTC:
    lo, hi = _boxes(c)
    g = lo + (hi - lo) / (1.0 + np.exp(-np.clip(z[:8], -30.0, 30.0)))
    w = c.w_max * np.tanh(z[8:])
    return dataclasses.replace(
        c, kp=tuple(g[0:2]), kd=tuple(g[2:4]), lam1=tuple(g[4:6]), lam2=tuple(g[6:8]),
        w0=tuple(w))


@dataclass
class TuneResult:
    """What the tuning did.

    An RMSE (or ``cost_after``) is ``None`` when its run failed (diverged, or
    left the safe region): a failed run has no tracking error to report.
    ``failures`` then names the run (``train_after``, ``test_before``...)
    and says why.
    """

    controller: NSMCTC
    cost_before: float
    cost_after: float | None
    rmse_train_before: list[float] | None
    rmse_train_after: list[float] | None
    rmse_test_before: list[float] | None
    rmse_test_after: list[float] | None
    nfev: int
    message: str
    failures: dict[str, str] = field(default_factory=dict)
    # the held-out RMSE of an equally stiff untuned controller: the start with
    # LM's gains and slopes but its own (untuned) network weights
    rmse_test_stiff: list[float] | None = None


FAILED_RESIDUAL = 10.0  # [rad]: what a failed run counts as, for the optimiser only


def _runs(sc: Scenario, ctrls: list[NSMCTC], trajectory: str, t_final: float,
          parallel: bool | None = None) -> list:
    ref = sc.reference(trajectory)
    return simulate_batch(sc.plant, ctrls, ref, t_final, sc.dt, disturbance=sc.disturbance,
                          sensor=sc.sensor, actuator=sc.actuator, limits=sc.limits,
                          bound=sc.bound, x0=sc.initial_state(ref), parallel=parallel)


def _residuals(sc: Scenario, results: list, t_final: float, stride: int) -> np.ndarray:
    """(n_ctrl, n_residuals) tracking errors; a failed run gives large residuals
    (the optimiser steers away from it; they are never reported as errors)."""
    n = int(math.floor(t_final / sc.sample_time + 1e-9)) + 1
    idx = np.arange(0, n, stride)
    out = np.full((len(results), 2 * idx.size), FAILED_RESIDUAL)
    for i, r in enumerate(results):
        if r.success:
            out[i] = r.e[idx].ravel()
    return out


def _errors(sc: Scenario, ctrls: list[NSMCTC], trajectory: str, t_final: float,
            stride: int, parallel: bool | None = None) -> np.ndarray:
    return _residuals(sc, _runs(sc, ctrls, trajectory, t_final, parallel), t_final, stride)


def tune_nsmctc(sc: Scenario, *, train: str = "sine", test: str = "poly",
                t_final: float | None = None, stride: int = 10, max_nfev: int = 40,
                diff_step: float = 1e-3, parallel: bool | None = None,
                start: dict | None = None, stiff: bool = False) -> TuneResult:
    """Fit NSMCTC's initial gains and network weights by Levenberg-Marquardt.

    Parameters
    ----------
    sc : Scenario
        The plant, disturbance and NSMCTC table to start from.
    train, test : str
        Training and held-out trajectories (``sine``, ``poly``).
    t_final : float, optional
        Duration of each run [s] (default: the scenario's, at most 10 s).
    stride : int
        Every ``stride``-th sample of e is a residual.
    max_nfev : int
        Budget of residual evaluations (each Jacobian counts once).
    parallel : bool, optional
        Evaluate the Jacobian's columns on all cores (default) or on one.
    start : dict, optional
        Overrides of the scenario's NSMCTC table where LM starts (``spacearm
        reproduce``: Fig. 6's untuned start).
    stiff : bool
        Also run, on the held-out trajectory, an equally stiff untuned
        controller (the start with LM's gains and slopes, its own network
        weights): ``rmse_test_stiff``.
    """
    if train == test:
        raise SpacearmError("--test: expected a trajectory other than the training one")
    t_final = min(sc.t_final, 10.0) if t_final is None else t_final
    c0 = sc.controller("nsmctc", **(start or {}))
    z0 = _pack(c0)
    h = diff_step

    def fun(z):
        return _errors(sc, [_unpack(c0, z)], train, t_final, stride)[0]

    def jac(z):
        steps = h * np.maximum(1.0, np.abs(z))
        zs = [z] + [z + np.eye(z.size)[j] * steps[j] for j in range(z.size)]
        E = _errors(sc, [_unpack(c0, zz) for zz in zs], train, t_final, stride, parallel)
        return ((E[1:] - E[0]) / steps[:, None]).T

    first = _runs(sc, [_unpack(c0, z0)], train, t_final)[0]  # LM's starting point
    if not first.success:
        raise SpacearmError(
            f"{sc.source}: the untuned NSMCTC fails on the training trajectory '{train}' "
            f"({first.message}): nothing to tune from")
    r0 = _residuals(sc, [first], t_final, stride)[0]
    sol = least_squares(fun, z0, jac=jac, method="lm", max_nfev=max_nfev, x_scale="jac")
    tuned = _unpack(c0, sol.x)
    failures: dict[str, str] = {}

    def rmse(c, traj, key):
        r = _runs(sc, [c], traj, t_final)[0]
        if not r.success:
            failures[key] = r.message
            return None
        return np.sqrt(np.mean(r.e**2, axis=0)).tolist()

    res = TuneResult(
        controller=tuned, cost_before=0.5 * float(r0 @ r0),
        cost_after=0.5 * float(sol.fun @ sol.fun),
        rmse_train_before=rmse(c0, train, "train_before"),
        rmse_train_after=rmse(tuned, train, "train_after"),
        rmse_test_before=rmse(c0, test, "test_before"),
        rmse_test_after=rmse(tuned, test, "test_after"),
        nfev=int(sol.nfev), message=str(sol.message), failures=failures)
    if stiff:
        twin = dataclasses.replace(c0, kp=tuned.kp, kd=tuned.kd, lam1=tuned.lam1,
                                   lam2=tuned.lam2)
        res.rmse_test_stiff = rmse(twin, test, "test_stiff")
    if "train_after" in failures:  # its cost is made of FAILED_RESIDUAL
        res.cost_after = None
    return res


def tuned_document(sc: Scenario, tuned: NSMCTC) -> dict:
    """The scenario's document with NSMCTC's table replaced by the tuned values."""
    doc = {k: (dict(v) if isinstance(v, dict) else v) for k, v in sc.doc.items()}
    doc["controllers"] = {k: dict(v) for k, v in sc.doc["controllers"].items()}
    table = doc["controllers"]["nsmctc"]
    for name in ("kp", "kd", "lam1", "lam2"):
        table[name] = [float(v) for v in getattr(tuned, name)]
    table["w0"] = [float(v) for v in tuned.w0]
    doc["scenario"] = dict(doc["scenario"], name=f"{sc.name}-tuned",
                           description=f"{sc.doc['scenario']['description']} "
                                       "(NSMCTC initial gains and network tuned by "
                                       "Levenberg-Marquardt)")
    # write back only what the file can hold: drop defaults that are None
    for sec in doc.values():
        if isinstance(sec, dict):
            for k in [k for k, v in sec.items() if v is None]:
                del sec[k]
    assert len(tuned.w0) == 2 * N_HIDDEN
    return doc
