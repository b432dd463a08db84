"""One chunk of a campaign: samples ``start .. stop-1``, every controller.

:func:`run_chunk` is the task of both backends (in this process, or in a Dask
worker): it builds each sample's scenario from the campaign's values, runs
the chunk and returns one row per (sample, controller) as a ``pyarrow.Table``.

* **tracking** scenarios: one :func:`spacearm.simulate_batch` call per
  controller over the chunk's samples (the compiled kernel on all cores),
  then :func:`spacearm.metrics.evaluate`'s metrics over the batch
  (:func:`tracking_metrics`); :func:`run_chunks` overlaps that Python work
  with the next batch's kernel;
* **capture** scenarios: the mission of :mod:`spacearm.mission.run` per
  sample (its approach is planned per sample, since the debris is), with the
  mission's own success (a capture within the gripper's tolerances and a
  stabilisation with no joint or torque limit broken).

A run succeeds when it completes and every ``[success]`` bound holds on
every joint (a metric that is undefined, e.g. a convergence never reached,
fails its bound).
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np
import pyarrow as pa

from spacearm.campaign import sampling
from spacearm.campaign.spec import PER_JOINT, SCALAR, Campaign, controller_of


def schema(camp: Campaign) -> pa.Schema:
    """The columns of ``samples.parquet``, in order."""
    fields = [pa.field("sample", pa.int64()), pa.field("controller", pa.string()),
              pa.field("success", pa.bool_()), pa.field("status", pa.string()),
              pa.field("message", pa.string())]
    # a whole-number key (sensor.delay, a seed) stays whole: int64, not float64
    fields += [pa.field(c, pa.int64() if p.integer else pa.float64())
               for p in camp.varied for c in p.columns]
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
    return next(run_chunks(camp, [(start, stop)], threads))[2]


def run_chunks(camp: Campaign, chunks: Sequence[tuple[int, int]],
               threads: int | None = None) -> Iterator[tuple[int, int, pa.Table]]:
    """``(start, stop, rows)`` of each chunk in turn, the Python work overlapping
    the kernel.

    The compiled batch runs (one per chunk and controller, in order) go
    through one background thread, one ahead of this one (the kernel
    releases the GIL): while it runs the next batch, this thread evaluates
    the previous one, builds the next chunk's scenarios and lets the caller
    write the finished chunk.  At most two batches of logs are in memory.
    Every run is computed on its own, so the rows are those of running the
    chunks one at a time.
    """
    if not chunks:   # a --resume with every chunk on disk: nothing to run
        return
    if camp.kind in ("capture", "capture-3d"):
        fly = _capture_rows if camp.kind == "capture" else _capture3d_rows
        for a, b in chunks:
            with _numba_threads(threads), np.errstate(all="ignore"):
                chunk = _prepare(camp, a, b)
                rows = fly(camp, chunk.scs)
            yield a, b, _table(camp, chunk, rows)
        return
    names = camp.controllers
    jobs = [(c, name) for c in range(len(chunks)) for name in names]
    prepared: dict[int, _Chunk] = {}
    done: dict[int, dict[str, list]] = {}

    def prepare(c: int) -> None:
        if c < len(chunks) and c not in prepared:
            with np.errstate(all="ignore"):
                prepared[c] = _prepare(camp, *chunks[c])

    with ThreadPoolExecutor(1, thread_name_prefix="spacearm-kernel") as pool:
        def launch(k: int):
            c, name = jobs[k]
            fut = pool.submit(_simulate, prepared[c], name, threads)
            if name == names[-1]:
                prepare(c + 1)    # while the chunk's last batch runs
            return fut

        prepare(0)
        running = launch(0)
        for k, (c, name) in enumerate(jobs):
            results = running.result()
            if k + 1 < len(jobs):
                running = launch(k + 1)
            with np.errstate(all="ignore"):
                done.setdefault(c, {})[name] = _tracking_rows(camp, prepared[c], results)
            del results
            if name == names[-1]:
                a, b = chunks[c]
                yield a, b, _table(camp, prepared.pop(c), done.pop(c))


@dataclass
class _Chunk:
    """A chunk's inputs: its samples' values and scenarios, the shared reference."""

    start: int
    stop: int
    vals: list[dict]
    scs: list
    ref: object = None
    x0: list | None = None
    camp: Campaign | None = None


def _prepare(camp: Campaign, start: int, stop: int) -> _Chunk:
    vals = [sampling.values(camp, i) for i in range(start, stop)]
    scs = [sampling.build(camp, i, v) for i, v in zip(range(start, stop), vals)]
    chunk = _Chunk(start, stop, vals, scs, camp=camp)
    if camp.kind == "tracking":
        chunk.ref = scs[0].reference()
        for sc in scs:
            sc.check_start()
        x0 = [sc.initial_state(chunk.ref) for sc in scs]
        chunk.x0 = None if all(x is None for x in x0) else x0
    return chunk


def _table(camp: Campaign, chunk: _Chunk, rows: dict[str, list]) -> pa.Table:
    cols: dict[str, list] = {f.name: [] for f in schema(camp)}
    for k, i in enumerate(range(chunk.start, chunk.stop)):
        params = sampling.row(camp, chunk.vals[k])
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

def _simulate(chunk: _Chunk, name: str, threads: int | None) -> list:
    """One controller over the chunk's samples: one ``simulate_batch`` call."""
    from spacearm.simulation import simulate_batch

    scs, base = chunk.scs, chunk.scs[0]
    with _numba_threads(threads), np.errstate(all="ignore"):
        return simulate_batch(
            [sc.plant for sc in scs], [controller_of(chunk.camp, sc, name) for sc in scs],
            chunk.ref,
            base.t_final, base.dt, x0=chunk.x0, disturbance=[sc.disturbance for sc in scs],
            sensor=[sc.sensor for sc in scs], actuator=[sc.actuator for sc in scs],
            limits=[sc.limits for sc in scs], bound=base.bound, log_every=base.log_every)


def tracking_metrics(results: list, scs: list) -> list[dict[str, float]]:
    """The campaign's metric columns of each run (:func:`spacearm.metrics.evaluate`'s
    numbers, None as NaN), computed over the batch: runs with the same number of
    logged samples and the same ``[metrics]`` settings in one
    :func:`spacearm.metrics.series_metrics` call."""
    from spacearm.metrics import LYAPUNOV, lyapunov, series_metrics

    out: list[dict[str, float]] = [{} for _ in results]
    groups: dict[tuple, list[int]] = {}
    for k, (r, sc) in enumerate(zip(results, scs)):
        groups.setdefault((r.t.size, sc.metrics["band"], sc.metrics["hf_cutoff"]), []).append(k)
    for (N, band, hf_cutoff), ks in groups.items():
        n = results[ks[0]].n_joints
        if N == 0:    # failed at the first sample: every metric undefined
            m = {key: np.full((len(ks), n), math.nan) for key in PER_JOINT["tracking"]}
            m.update({key: np.full(len(ks), math.nan) for key in LYAPUNOV})
        else:
            E, TAU = np.empty((len(ks), n, N)), np.empty((len(ks), n, N))
            V, Vd = np.empty((len(ks), N)), np.empty((len(ks), N))
            for g, k in enumerate(ks):
                r = results[k]
                np.subtract(r.q.T, r.q_ref.T, out=E[g])
                TAU[g] = r.tau.T
                V[g], Vd[g] = lyapunov(r)
            m = series_metrics(results[ks[0]].t, E, TAU, V, Vd, band, hf_cutoff)
        for g, k in enumerate(ks):
            row = out[k]
            for key in PER_JOINT["tracking"]:
                for j, v in enumerate(m[key][g].tolist()):
                    row[f"{key}_{j + 1}"] = v
            for key in SCALAR["tracking"]:
                row[key] = float(m[key[len("lyapunov_"):]][g])
    return out


def _tracking_rows(camp: Campaign, chunk: _Chunk, results: list) -> list:
    from spacearm.simulation import status as st

    return [_outcome(camp, r.success, st.name(r.status), r.message, metrics)
            for r, metrics in zip(results, tracking_metrics(results, chunk.scs))]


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


# -- the 3-D capture ---------------------------------------------------------------------

def _capture3d_metrics(m: dict, n: int) -> dict[str, float]:
    """The campaign's columns of a 3-D capture's metrics (Capture3DRun.metrics)."""
    out = {}
    for j, v in enumerate(_per_joint(list(m["joint_limit_margin_deg"].values()), n)):
        out[f"joint_limit_margin_deg_{j + 1}"] = v
    rates = m["final_relative_rates"]
    for col, v in (("time_to_rigidise", m["time_to_rigidise_s"]),
                   ("t_closure", m["t_closure_s"]),
                   ("peak_contact_force", m["peak_contact_force_N"]),
                   ("contact_impulse", m["contact_impulse_N_s"]),
                   ("peak_hold_force", m["peak_hold_force_N"]),
                   ("base_attitude_excursion_deg", m["base_attitude_excursion_deg"]),
                   ("final_joint_speed_deg_s", rates.get("joint_speed_max_deg_s")),
                   ("energy_dissipated", m["energy"]["dissipated_J"]),
                   ("momentum_drift_linear", m["momentum"]["linear_drift_rel"]),
                   ("momentum_drift_angular", m["momentum"]["angular_drift_rel"]),
                   ("grasp_point_error", m["grasp_point"].get("position_error_m"))):
        out[col] = _scalar(v)
    return out


def _capture3d_rows(camp: Campaign, scs: list) -> dict[str, list]:
    """Each sample's capture once per controller (:func:`spacearm.mission.compare3d.
    fly_controllers`: the joint laws share the flight to the lock); success is
    the run's own (held, within the attitude bound and the joint limits) and
    the ``[success]`` bounds."""
    from spacearm.mission.compare3d import fly_controllers
    from spacearm.mission.planning import PlanningError

    n = camp.n_joints
    nan = {c: math.nan for c in camp.metrics}
    out: dict[str, list] = {name: [] for name in camp.controllers}
    for sc in scs:
        try:
            runs = fly_controllers(sc, list(camp.controllers))
        except PlanningError as exc:   # the dispersed target cannot be reached safely
            for name in camp.controllers:
                out[name].append((False, f"planning: {exc.cause or 'refused'}", str(exc),
                                  dict(nan)))
            continue
        for name in camp.controllers:
            m = runs[name].metrics()
            out[name].append(_outcome(camp, m["success"], m["reason"],
                                      f"{m['reason']} at t = {m['t_outcome_s']:g} s",
                                      _capture3d_metrics(m, n)))
    return out


__all__ = ["judge", "run_chunk", "run_chunks", "schema", "tracking_metrics"]
