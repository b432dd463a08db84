"""One chunk of a campaign: samples ``start .. stop-1``, every controller.

:func:`run_chunk` is the task of both backends (in this process, or in a Dask
worker): it builds each sample's scenario from the campaign's values, runs
the chunk and returns one row per (sample, controller) as a ``pyarrow.Table``.

* **tracking** scenarios: one :func:`spacearm.simulate_batch` call per
  controller over the chunk's samples (the compiled kernel on all cores),
  then :func:`spacearm.metrics.evaluate` per run;
* **capture** scenarios: the mission of :mod:`spacearm.mission.run` per
  sample (its approach is planned per sample, since the debris is), with the
  mission's own success (a capture within the gripper's tolerances and a
  stabilisation with no joint or torque limit broken).

A run succeeds when it completes and every ``[success]`` bound holds on
every joint (a metric that is undefined, e.g. a convergence never reached,
fails its bound).
"""

from __future__ import annotations

import dataclasses
import math
from contextlib import contextmanager

import numpy as np
import pyarrow as pa

from spacearm.campaign import sampling
from spacearm.campaign.spec import PER_JOINT, SCALAR, Campaign


def schema(camp: Campaign) -> pa.Schema:
    """The columns of ``samples.parquet``, in order."""
    fields = [pa.field("sample", pa.int64()), pa.field("controller", pa.string()),
              pa.field("success", pa.bool_()), pa.field("status", pa.string()),
              pa.field("message", pa.string())]
    fields += [pa.field(c, pa.float64()) for c in camp.parameter_columns]
    fields += [pa.field(c, pa.float64()) for c in camp.metrics]
    return pa.schema(fields)


def _per_joint(value, n: int) -> list[float]:
    """A metric's per-joint list as n floats (None, a missing joint: NaN)."""
    vals = list(value) if isinstance(value, (list, tuple)) else []
    vals = (vals + [None] * n)[:n]
    return [math.nan if v is None else float(v) for v in vals]


def _scalar(value) -> float:
    return math.nan if value is None else float(value)


def judge(camp: Campaign, metrics: dict[str, float]) -> tuple[str, str] | None:
    """The first ``[success]`` bound that fails: (status, message), or None."""
    n = camp.n_joints
    for b in camp.bounds:
        per_joint = b.metric in PER_JOINT[camp.kind]
        cols = [f"{b.metric}_{j + 1}" for j in range(n)] if per_joint else [b.metric]
        for j, col in enumerate(cols):
            v = metrics[col]
            if b.hi is not None and not v <= b.hi[j]:
                return (f"{b.metric} above max",
                        f"{col} = {v:.4g} above the bound {b.hi[j]:g}" if math.isfinite(v)
                        else f"{col} undefined (max {b.hi[j]:g})")
            if b.lo is not None and not v >= b.lo[j]:
                return (f"{b.metric} below min",
                        f"{col} = {v:.4g} below the bound {b.lo[j]:g}" if math.isfinite(v)
                        else f"{col} undefined (min {b.lo[j]:g})")
    return None


@contextmanager
def _numba_threads(n: int | None):
    if n is None:
        yield
        return
    import numba

    before = numba.get_num_threads()
    numba.set_num_threads(max(1, min(n, numba.config.NUMBA_NUM_THREADS)))
    try:
        yield
    finally:
        numba.set_num_threads(before)


def run_chunk(camp: Campaign, start: int, stop: int, threads: int | None = None) -> pa.Table:
    """Rows of samples ``start .. stop-1`` for every controller, sample-major."""
    with _numba_threads(threads), np.errstate(all="ignore"):
        vals = [sampling.values(camp, i) for i in range(start, stop)]
        scs = [sampling.build(camp, i, v) for i, v in zip(range(start, stop), vals)]
        if camp.kind == "capture":
            rows = _capture_rows(camp, scs)
        else:
            rows = _tracking_rows(camp, scs)
    cols: dict[str, list] = {f.name: [] for f in schema(camp)}
    for k, i in enumerate(range(start, stop)):
        params = sampling.row(camp, vals[k])
        for name in camp.controllers:
            success, status, message, metrics = rows[name][k]
            cols["sample"].append(i)
            cols["controller"].append(name)
            cols["success"].append(success)
            cols["status"].append(status)
            cols["message"].append(message)
            for c in camp.parameter_columns:
                cols[c].append(params[c])
            for c in camp.metrics:
                cols[c].append(metrics[c])
    return pa.Table.from_pydict(cols, schema=schema(camp))


def _outcome(camp: Campaign, ok: bool, status: str, message: str,
             metrics: dict[str, float]) -> tuple[bool, str, str, dict]:
    if ok:
        bad = judge(camp, metrics)
        if bad is not None:
            return False, bad[0], bad[1], metrics
    return ok, status, message, metrics


# -- tracking --------------------------------------------------------------------------

def _columns(result):
    """The result with its (N, n) series column-major: ``evaluate`` reduces
    along time (axis 0), which numpy does about twice as fast on contiguous
    columns (the same numbers up to the order of the summation's terms)."""
    F = np.asfortranarray
    return dataclasses.replace(result, q=F(result.q), qd=F(result.qd), tau=F(result.tau),
                               q_ref=F(result.q_ref), qd_ref=F(result.qd_ref),
                               qdd_ref=F(result.qdd_ref))


def _tracking_rows(camp: Campaign, scs: list) -> dict[str, list]:
    from spacearm.metrics import evaluate
    from spacearm.simulation import simulate_batch
    from spacearm.simulation import status as st

    base = scs[0]
    ref = base.reference()
    for sc in scs:
        sc.check_start()
    x0 = [sc.initial_state(ref) for sc in scs]
    x0 = None if all(x is None for x in x0) else x0
    n = camp.n_joints
    out: dict[str, list] = {}
    for name in camp.controllers:
        results = simulate_batch(
            [sc.plant for sc in scs], [sc.controller(name) for sc in scs], ref, base.t_final,
            base.dt, x0=x0, disturbance=[sc.disturbance for sc in scs],
            sensor=[sc.sensor for sc in scs], actuator=[sc.actuator for sc in scs],
            limits=[sc.limits for sc in scs], bound=base.bound, log_every=base.log_every)
        rows = []
        for sc, r in zip(scs, results):
            m = evaluate(_columns(r), band=sc.metrics["band"],
                         hf_cutoff=sc.metrics["hf_cutoff"])
            metrics = {}
            for key in PER_JOINT["tracking"]:
                for j, v in enumerate(_per_joint(m[key], n)):
                    metrics[f"{key}_{j + 1}"] = v
            for key in SCALAR["tracking"]:
                metrics[key] = _scalar(m["lyapunov"][key[len("lyapunov_"):]])
            rows.append(_outcome(camp, r.success, st.name(r.status), r.message, metrics))
        out[name] = rows
        del results
    return out


# -- capture ------------------------------------------------------------------------------

def _capture_metrics(run, n: int) -> dict[str, float]:
    m = run.metrics
    cap = m.get("capture") or {}
    after = m.get("after_capture") or {}
    out = {}
    per_joint = {"peak_torque": m.get("peak_torque_Nm"),
                 "approach_rmse_deg": m.get("approach_rmse_deg"),
                 "stow_rmse_deg": after.get("rmse_deg"),
                 "settling_time": after.get("settling_time_s"),
                 "joint_limit_margin_deg": m.get("joint_limit_margin_deg"),
                 "torque_limit_share": after.get("torque_limit_share")}
    for key in PER_JOINT["capture"]:
        for j, v in enumerate(_per_joint(per_joint[key], n)):
            out[f"{key}_{j + 1}"] = v
    out["capture_position_error"] = _scalar(cap.get("position_error_m"))
    out["capture_velocity_error"] = _scalar(cap.get("velocity_error_m_s"))
    out["settling_time_overall"] = _scalar(after.get("settling_time_overall_s"))
    out["base_attitude_excursion_deg"] = _scalar(m["base"]["attitude_excursion_deg"])
    return out


def _capture_status(run) -> str:
    if run.success:
        return "completed"
    if run.phase == "capture":
        return "capture: missed the grasp point"
    from spacearm.simulation import status as st

    result = run.approach if run.phase == "approach" else run.stow
    phase = "approach" if run.phase == "approach" else "after capture"
    return f"{phase}: {st.name(result.status)}"


def _capture_rows(camp: Campaign, scs: list) -> dict[str, list]:
    from spacearm.mission.planning import PlanningError
    from spacearm.mission.run import fly

    n = camp.n_joints
    nan = {c: math.nan for c in camp.metrics}
    out: dict[str, list] = {name: [] for name in camp.controllers}
    for sc in scs:
        try:
            plan = sc.plan()
        except PlanningError as exc:   # the dispersed debris cannot be reached safely
            for name in camp.controllers:
                out[name].append((False, f"planning: {exc.cause or 'refused'}", str(exc),
                                  dict(nan)))
            continue
        for name in camp.controllers:
            run = fly(sc, name, plan, sweep=False)
            out[name].append(_outcome(camp, run.success, _capture_status(run), run.message,
                                      _capture_metrics(run, n)))
    return out


__all__ = ["judge", "run_chunk", "schema"]
