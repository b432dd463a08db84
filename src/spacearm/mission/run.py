"""The capture mission for one controller, and the comparison of several.

Per controller:

1. **approach** — the free-floating chaser (the true arm, zero momentum)
   tracks the planned joint reference from ``t = 0`` to ``t_c``;
2. **capture** — at ``t_c`` the debris is joined to the end effector
   (:func:`spacearm.mission.capture.grasp`), provided the end effector is
   within the gripper's tolerance of the grasp point;
3. **stabilisation** — the combined plant, whose debris the controller does
   not know, is driven from the joint angles at capture to the stow pose
   (rest-to-rest quintic, then holding it).  The run is chained: the second
   simulation starts at ``t0 = t_c`` from the post-impact state with the
   controller's state at the end of the first (adapted gains and network
   weights carry over).

A joint leaving its safe region stops the run (the kernel's check); with
``on_limit = "fail"`` a torque at its limit (the controller asked for more
than the drive gives) fails it too.  Either failure names the time and the
joint.  The debris-mass sweep re-flies phase 3 for each mass of
``[debris] mass_sweep`` in one :func:`spacearm.simulate_batch` call per
controller (phases 1-2 do not depend on the debris' mass).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from spacearm.mission.capture import Impact, grasp, system_momentum
from spacearm.mission.planning import ApproachPlan, task_dims
from spacearm.mission.scenario import COMPARED, CaptureScenario
from spacearm.simulation import SimResult, simulate, simulate_batch
from spacearm.simulation import kernel as _kernel


@dataclass
class ControllerRun:
    """One controller's mission."""

    name: str
    approach: SimResult
    impact: Impact | None
    stow: SimResult | None
    success: bool
    message: str
    phase: str                     # where it ended: "approach", "capture", "stow", "done"
    metrics: dict = field(default_factory=dict)
    sweep: list[dict] = field(default_factory=list)
    runtime: dict = field(default_factory=dict)

    def series(self) -> dict[str, np.ndarray]:
        """Both phases back to back (the capture instant appears twice, with
        the velocities before and after the impact)."""
        parts = [self.approach] + ([self.stow] if self.stow is not None else [])
        return {
            "t": np.concatenate([r.t for r in parts]),
            "x": np.concatenate([r.x for r in parts]),
            "q": np.concatenate([r.q for r in parts]),
            "qd": np.concatenate([r.qd for r in parts]),
            "q_ref": np.concatenate([r.q_ref for r in parts]),
            "qd_ref": np.concatenate([r.qd_ref for r in parts]),
            "tau": np.concatenate([r.tau for r in parts]),
        }


@dataclass
class Mission:
    """Every controller's mission on one scenario."""

    scenario: CaptureScenario
    plan: ApproachPlan
    runs: dict[str, ControllerRun]
    runtime: dict = field(default_factory=dict)

    def metrics(self) -> dict:
        sc = self.scenario
        return {
            "scenario": sc.name,
            "source": sc.source,
            "t_capture_s": sc.t_capture,
            "t_final_s": sc.t_final,
            "plan": self.plan.summary(),
            "controllers": {n: r.metrics for n, r in self.runs.items()},
            "sweep": {n: r.sweep for n, r in self.runs.items() if r.sweep},
            "runtime_s": self.runtime,
        }


# -- failures -------------------------------------------------------------------------

def _check(sc: CaptureScenario, result: SimResult, phase: str) -> tuple[SimResult, str | None]:
    """The result and its failure message, if any (the kernel stops a run at a
    joint-limit or, with ``on_limit = "fail"``, a torque-limit violation).  The
    message names the scenario file and, for a limit, the key that sets it."""
    msg = None
    if not result.success:
        if result.status == _kernel.STATUS_JOINT_LIMIT:
            j = result.joint
            lo, hi = (math.degrees(sc.limits.lower[j]), math.degrees(sc.limits.upper[j]))
            msg = (f"{sc.source}: [limits] lower_deg/upper_deg: {phase}: joint {j + 1} left "
                   f"its safe region [{lo:.4g}, {hi:.4g}] deg at t = {result.t_fail:.3f} s")
        elif result.status == _kernel.STATUS_TORQUE_LIMIT:
            msg = (f"{sc.source}: [actuator] tau_max (on_limit = \"fail\"): {phase}: "
                   f"{result.message}")
        elif result.status == _kernel.STATUS_BOUND:
            msg = f"{sc.source}: [limits] bound: {phase}: {result.message}"
        else:  # non-finite: no one key to blame
            msg = f"{sc.source}: {phase}: {result.message}"
    return result, msg


# -- metrics ----------------------------------------------------------------------------

def settling_time(t, q, qd, target, band: float, rate_band: float,
                  t_from: float) -> list[float | None]:
    """Per joint: time after ``t_from`` from which |q - target| <= band and
    |qd| <= rate_band hold to the end (None: not settled)."""
    out: list[float | None] = []
    for j in range(q.shape[1]):
        ok = (np.abs(q[:, j] - target[j]) <= band) & (np.abs(qd[:, j]) <= rate_band)
        bad = np.nonzero(~ok)[0]
        if bad.size == 0:
            out.append(0.0)
        elif bad[-1] == t.size - 1:
            out.append(None)
        else:
            out.append(float(t[bad[-1] + 1] - t_from))
    return out


def _deg(v):
    return np.degrees(np.asarray(v, float)).tolist()


def _margin_deg(sc: CaptureScenario, q: np.ndarray) -> list[float]:
    return _deg(sc.limits.margin(q)) if q.size else [math.nan] * sc.plant.n_joints


def relative_rate(plant, gripper: str, x: np.ndarray) -> float:
    """The gripper link's (hence the debris') rotation rate relative to the base
    at state x [rad/s]: the z rate for a chaser in the plane, the magnitude of
    the relative angular velocity on a free base."""
    nq, base = plant.nq, plant.base_type
    w_link = plant.jacobian(x[:nq], gripper)[3:] @ x[nq:]
    w = w_link - base.angular_rate(x[:base.nq], x[nq:nq + base.nv])
    return float(w[2]) if task_dims(plant) == 2 else float(np.linalg.norm(w))


def base_rate(plant, x: np.ndarray) -> float:
    """The base's rotation rate [rad/s]: its yaw rate in the plane, the
    magnitude of its angular velocity on a free base."""
    base, nq = plant.base_type, plant.nq
    w = base.angular_rate(x[:base.nq], x[nq:nq + base.nv])
    return float(w[2]) if task_dims(plant) == 2 else float(np.linalg.norm(w))


def base_attitude(plant, x: np.ndarray, x_ref: np.ndarray | None = None) -> np.ndarray:
    """The base's rotation from ``x_ref``'s attitude (default: the neutral
    one) along the rows of x [rad]: signed yaw in the plane, the rotation
    angle on a free base."""
    base = plant.base_type
    ref = (np.asarray(base.neutral, float) if x_ref is None else x_ref[:base.nq])
    return np.array([base.attitude(row[:base.nq], ref) for row in np.atleast_2d(x)])


def _split(plant, x):
    return x[..., :plant.nq], x[..., plant.nq:]


def stow_metrics(sc: CaptureScenario, result: SimResult, impact: Impact,
                 message: str | None) -> dict:
    """What the stabilisation phase did (also the sweep's row)."""
    band = math.radians(sc.metrics["settle_band_deg"])
    rate = math.radians(sc.metrics["settle_rate_deg_s"])
    t, q, qd, x = result.t, result.q, result.qd, result.x
    e = result.e
    settle = settling_time(t, q, qd, sc.stow_q, band, rate, sc.t_capture)
    complete = message is None and t.size and t[-1] >= sc.t_final - 1e-9
    overall = (max(settle) if complete and all(s is not None for s in settle) else None)
    plant = impact.plant
    lin0, ang0 = system_momentum(plant, *_split(plant, x[0]))
    lin1, ang1 = system_momentum(plant, *_split(plant, x[-1]))
    n = plant.n_joints
    tmax = np.array([sc.actuator.limit(j, n) for j in range(n)])
    peak = np.abs(result.tau).max(axis=0)
    return {
        "success": message is None,
        "message": message or "completed",
        "debris_mass_kg": impact.payload.m,
        "rmse_deg": _deg(np.sqrt(np.mean(e**2, axis=0))),
        "max_abs_error_deg": _deg(np.max(np.abs(e), axis=0)),
        "settling_time_s": settle if complete else [None] * len(settle),
        "settling_time_overall_s": overall,
        "final_stow_error_deg": _deg(q[-1] - sc.stow_q),
        "peak_torque_Nm": peak.tolist(),
        "torque_limit_share": (peak / tmax).tolist(),
        "saturated_share": [float(np.mean(np.abs(result.tau[:, j]) >= tmax[j] * (1 - 1e-12)))
                            for j in range(n)],
        "joint_limit_margin_deg": _margin_deg(sc, q),
        # the debris (the gripper's link) rotating relative to the base
        "relative_spin_after_impact_deg_s": math.degrees(relative_rate(plant, sc.gripper,
                                                                       x[0])),
        "relative_spin_final_deg_s": math.degrees(relative_rate(plant, sc.gripper, x[-1])),
        "stack_rate_final_deg_s": math.degrees(base_rate(plant, x[-1])),
        "base_attitude_excursion_deg": float(np.degrees(np.max(np.abs(base_attitude(plant,
                                                                                     x))))),
        "momentum_drift": {
            "linear": float(np.linalg.norm(lin1 - lin0) / max(np.linalg.norm(lin0), 1e-12)),
            "angular": float(np.linalg.norm(np.asarray(ang1) - ang0)
                             / max(np.linalg.norm(ang0), 1e-12)),
        },
    }


def _mission_metrics(sc: CaptureScenario, run: ControllerRun) -> dict:
    s = run.series()
    x = s["x"]
    r1 = run.approach
    plant = sc.plant
    th = base_attitude(plant, x, x[0])
    npos = plant.base_type.n_position
    out: dict = {
        "success": run.success,
        "message": run.message,
        "phase_reached": run.phase,
        "capture": {},
        "base": {
            "attitude_excursion_deg": float(np.degrees(np.max(np.abs(th)))),
            "attitude_excursion_approach_deg": float(np.degrees(np.max(np.abs(
                base_attitude(plant, r1.x, x[0]))))),
            "attitude_at_capture_deg": (float(np.degrees(base_attitude(plant, r1.x[-1],
                                                                       x[0])[0]))
                                        if run.impact is not None else None),
            "attitude_final_deg": float(np.degrees(th[-1])),
            "displacement_max_m": float(np.max(np.linalg.norm(x[:, :npos] - x[0, :npos],
                                                              axis=1))),
        },
        "peak_torque_Nm": np.abs(s["tau"]).max(axis=0).tolist(),
        "peak_torque_approach_Nm": np.abs(r1.tau).max(axis=0).tolist(),
        "tau_max_Nm": [sc.actuator.limit(j, plant.n_joints) for j in range(plant.n_joints)],
        "joint_limit_margin_deg": _margin_deg(sc, s["q"]),
        "approach_rmse_deg": _deg(np.sqrt(np.mean(r1.e**2, axis=0))),
    }
    if run.impact is not None:
        imp = run.impact
        out["capture"] = {
            "position_error_m": imp.position_error,
            "velocity_error_m_s": imp.velocity_error,
            "captured": run.phase != "capture",
            **{k: v for k, v in imp.summary().items()
               if k not in ("position_error_m", "velocity_error_m_s")},
            "debris_spin_deg_s": math.degrees(sc.debris.spin),
            "relative_spin_before_deg_s": math.degrees(sc.debris.spin
                                                       - base_rate(plant, imp.x_minus)),
        }
    if run.stow is not None:
        st = stow_metrics(sc, run.stow, run.impact,
                          None if run.success else run.message)
        out["after_capture"] = {k: v for k, v in st.items()
                                if k not in ("success", "message", "debris_mass_kg")}
    return out


# -- flying ---------------------------------------------------------------------------

def fly(sc: CaptureScenario, name: str, plan: ApproachPlan | None = None, *,
        sweep: bool = True) -> ControllerRun:
    """The mission of one controller (``name`` in ``CONTROLLERS``)."""
    plan = plan if plan is not None else sc.plan()
    ctrl = sc.controller(name)
    timing: dict = {}
    t0 = time.perf_counter()
    r1 = simulate(sc.plant, ctrl, plan.reference, sc.t_capture, sc.dt, x0=plan.x0,
                  sensor=sc.sensor, actuator=sc.actuator, limits=sc.limits, bound=sc.bound)
    timing["approach"] = time.perf_counter() - t0
    r1, msg = _check(sc, r1, "approach")
    if msg is not None:
        run = ControllerRun(name, r1, None, None, False, msg, "approach", runtime=timing)
        run.metrics = _mission_metrics(sc, run)
        return run
    if abs(r1.t[-1] - sc.t_capture) > 1e-9:
        raise AssertionError("the approach did not end at the capture time")
    impact = grasp(sc.plant, r1.x[-1], sc.debris, sc.t_capture, sc.gripper)
    if impact.position_error > sc.tol_pos or impact.velocity_error > sc.tol_vel:
        msg = (f"{sc.source}: [capture] tol_pos/tol_vel: capture: missed the grasp point at "
               f"t_c = {sc.t_capture:g} s by "
               f"{100 * impact.position_error:.2f} cm and {100 * impact.velocity_error:.2f} cm/s "
               f"(the gripper takes {100 * sc.tol_pos:g} cm, {100 * sc.tol_vel:g} cm/s)")
        run = ControllerRun(name, r1, impact, None, False, msg, "capture", runtime=timing)
        run.metrics = _mission_metrics(sc, run)
        return run
    ref2 = sc.stow_reference(sc.plant.joint_state(r1.x[-1])[0])
    t0 = time.perf_counter()
    r2 = simulate(impact.plant, ctrl, ref2, sc.stow_duration + sc.hold, sc.dt,
                  x0=impact.x_plus, t0=sc.t_capture,
                  controller_state=r1.controller_state.copy(),
                  sensor=sc.sensor_after_capture(), actuator=sc.actuator, limits=sc.limits,
                  bound=sc.bound)
    timing["stow"] = time.perf_counter() - t0
    r2, msg = _check(sc, r2, "after capture")
    run = ControllerRun(name, r1, impact, r2, msg is None, msg or "completed",
                        "stow" if msg else "done", runtime=timing)
    run.metrics = _mission_metrics(sc, run)
    if sweep and sc.mass_sweep:
        t0 = time.perf_counter()
        run.sweep = mass_sweep(sc, ctrl, r1, sc.mass_sweep)
        timing["sweep"] = time.perf_counter() - t0
    return run


def mass_sweep(sc: CaptureScenario, ctrl, approach: SimResult,
               masses: Sequence[float]) -> list[dict]:
    """Phase 3 for each debris mass, one batch through the compiled kernel."""
    x_c = approach.x[-1]
    impacts = [grasp(sc.plant, x_c, sc.debris.with_mass(m), sc.t_capture, sc.gripper)
               for m in masses]
    ref2 = sc.stow_reference(sc.plant.joint_state(x_c)[0])
    results = simulate_batch(
        [imp.plant for imp in impacts], ctrl, ref2, sc.stow_duration + sc.hold, sc.dt,
        x0=[imp.x_plus for imp in impacts], t0=sc.t_capture,
        controller_state=[approach.controller_state.copy() for _ in impacts],
        sensor=sc.sensor_after_capture(), actuator=sc.actuator, limits=sc.limits,
        bound=sc.bound)
    rows = []
    for imp, r in zip(impacts, results):
        r, msg = _check(sc, r, "after capture")
        row = stow_metrics(sc, r, imp, msg)
        row["angular_momentum_rel_error"] = imp.angular_momentum_error
        rows.append(row)
    return rows


def fly_all(sc: CaptureScenario, controllers: Sequence[str] = COMPARED, *,
            progress: Callable[[str], None] | None = None, sweep: bool = True) -> Mission:
    """Plan once, then fly the mission with every controller."""
    say = progress or (lambda s: None)
    for name in controllers:
        sc.controller(name)
    t0 = time.perf_counter()
    plan = sc.plan()
    runtime = {"plan": time.perf_counter() - t0}
    s = plan.summary()
    say(f"plan: end-effector path {s['path_length_m']:.2f} m to the grasp point in "
        f"{sc.t_capture:g} s, reference misses it by {s['reference_position_error_m']:.1e} m, "
        f"{s['reference_velocity_error_m_s']:.1e} m/s; base turns "
        f"{s['base_attitude_change_deg']:+.1f} deg ({runtime['plan']:.1f} s)")
    runs = {}
    for name in controllers:
        t0 = time.perf_counter()
        run = fly(sc, name, plan, sweep=sweep)
        runtime[name] = time.perf_counter() - t0
        runs[name] = run
        say(_progress_line(run, runtime[name]))
    return Mission(sc, plan, runs, runtime)


def _progress_line(run: ControllerRun, seconds: float) -> str:
    m = run.metrics
    parts = [f"{run.name}:"]
    cap = m.get("capture") or {}
    if "position_error_m" in cap:
        parts.append(f"capture error {1000 * cap['position_error_m']:.2f} mm, "
                     f"{1000 * cap['velocity_error_m_s']:.2f} mm/s;")
    after = m.get("after_capture")
    if after is not None and run.success:
        st = after["settling_time_overall_s"]
        parts.append("settled in " + (f"{st:.2f} s" if st is not None else "- (not settled)")
                     + f", peak torque {max(m['peak_torque_Nm']):.1f} N m;")
    if run.sweep:
        ok = sum(r["success"] for r in run.sweep)
        parts.append(f"mass sweep {ok}/{len(run.sweep)} ok;")
    parts.append(("completed" if run.success else "FAILED: " + run.message)
                 + f" ({seconds:.1f} s)")
    return " ".join(parts)


__all__ = ["ControllerRun", "Mission", "fly", "fly_all", "mass_sweep", "settling_time",
           "stow_metrics"]
