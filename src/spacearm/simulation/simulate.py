"""``simulate`` and ``simulate_batch``: the Python face of the compiled kernel.

The Python layer validates and packs inputs, calls
:func:`spacearm.simulation.kernel.run_batch` once, and wraps the logs in
:class:`SimResult`.  A single run is a batch of one.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterator, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np

from spacearm import units
from spacearm.controllers.base import Controller
from spacearm.disturbances import SineDisturbance
from spacearm.models.robot import check_plant
from spacearm.simulation import compiling, kernel
from spacearm.simulation import status as st
from spacearm.simulation.hardware import Actuator, JointLimits, Sensor
from spacearm.trajectories import Trajectory
from spacearm.validation import SpacearmError, check_positive, check_real


@dataclass
class SimResult:
    """One closed-loop run, logged at every ``stride``-th control sample.

    Attributes
    ----------
    t : (N,) times [s]
    q, qd : (N, n_joints) joint positions [rad] and rates [rad/s] (true, not measured)
    tau : (N, n_joints) torque applied over the following control period [N m]
    q_ref, qd_ref, qdd_ref : (N, n_joints) the reference at the same times
    x : (N, state_size) the plant's full state (the base's too, for a floating base)
    internals : dict of (N,) arrays, the controller's logged quantities
        (``s1``, ``s2``, adapted gains...: its ``LOG``, ``controller.log_names()``)
    success : bool, and ``message`` saying why a run stopped
    status : ``kernel.STATUS_*``; ``t_fail`` and ``joint`` (0-based) when it failed
    controller_state : the controller's explicit state at the end
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    tau: np.ndarray
    q_ref: np.ndarray
    qd_ref: np.ndarray
    qdd_ref: np.ndarray
    x: np.ndarray
    internals: dict[str, np.ndarray]
    success: bool
    message: str
    status: int
    controller_state: np.ndarray
    plant: object = None
    controller: object = None
    sample_time: float = 0.0
    t_fail: float = math.nan
    joint: int = -1
    meta: dict = field(default_factory=dict)

    @property
    def e(self) -> np.ndarray:
        """Tracking error e = q - q_d (paper eq. 4)."""
        return self.q - self.q_ref

    @property
    def ed(self) -> np.ndarray:
        """e' = qd - qd_d (paper eq. 5)."""
        return self.qd - self.qd_ref

    @property
    def n_joints(self) -> int:
        return self.q.shape[1]

    @property
    def s(self) -> np.ndarray:
        """The controller's sliding variable (N, n_joints)."""
        return np.column_stack([self.internals[f"s{i + 1}"] for i in range(self.n_joints)])

    def joint_units(self) -> list[tuple[str, str, str]]:
        """(position, rate, effort) units of each joint: ``("rad", "rad/s", "N m")``
        for a revolute joint, ``("m", "m/s", "N")`` for a prismatic one."""
        return [(u.position, u.rate, u.effort) for u in units.joint_units(self, self.n_joints)]

    def to_dataframe(self):
        """The logged run as a :class:`pandas.DataFrame` indexed by ``t`` [s].

        The columns are those of ``spacearm simulate``'s ``timeseries.csv``
        (``q1 .. qn``, ``q1_ref ..``, ``qd1 ..``, ``qd1_ref ..``, ``tau1 ..``,
        ``e1 ..``), then every quantity the controller logs (``s1 ..`` and the
        others of its ``LOG``) and, on a floating base, the base columns of
        :mod:`spacearm.basemotion` (planar: ``x0, y0, th0, xd0, yd0, thd0``;
        free: ``x0 .. z0``, the quaternion ``qx0 .. qw0``, ``roll0, pitch0,
        yaw0``, ``vx0 .. wz0``; both: the momentum ``Px .. Lz``).
        SI units per joint type (rad, rad/s, N m; m, m/s, N for a prismatic
        joint), given per column in ``df.attrs["units"]``; the run's ``status``,
        ``message`` and ``success`` in ``df.attrs`` too.  Needs pandas
        (``pip install spacearm[pandas]``).
        """
        try:
            import pandas as pd
        except ImportError:
            raise SpacearmError("to_dataframe: needs pandas (pip install "
                                "'spacearm[pandas]')") from None
        cols: dict[str, np.ndarray] = {}
        units: dict[str, str] = {}
        ju = self.joint_units()
        e = self.e
        for field_, arr, k in (("q", self.q, 0), ("q{}_ref", self.q_ref, 0),
                               ("qd", self.qd, 1), ("qd{}_ref", self.qd_ref, 1),
                               ("tau", self.tau, 2), ("e", e, 0)):
            for j in range(self.n_joints):
                name = field_.format(j + 1) if "{}" in field_ else f"{field_}{j + 1}"
                cols[name] = arr[:, j]
                units[name] = ju[j][k]
        for name, v in self.internals.items():
            if name not in cols:
                cols[name] = v
                units[name] = ""
        plant = self.plant
        n_base = getattr(plant, "n_base", 0) if plant is not None else 0
        if n_base and self.x.ndim == 2 and self.x.shape[1] == plant.state_size:
            from spacearm import basemotion  # the base columns of timeseries.csv

            rows = basemotion.rows(plant, self.x)
            for i, name in enumerate(basemotion.columns(plant)):
                cols[name] = rows[:, i]
                units[name] = basemotion.UNITS[name]
        df = pd.DataFrame(cols, index=pd.Index(self.t, name="t"))
        df.attrs.update(units=units, status=st.name(self.status), message=self.message,
                        success=bool(self.success))
        return df

    def plot(self, *, deg: bool = True, label: str | None = None):
        """One figure of the run: per joint (one row each) the position against
        the reference, the tracking error and the applied torque; the time of
        a failure marked.  Revolute joints in degrees (``deg=False``: radians),
        prismatic joints in metres and newtons.  Returns the
        :class:`matplotlib.figure.Figure` (never shown: ``fig.savefig`` it, or
        display it in a notebook).
        """
        from matplotlib.figure import Figure

        from spacearm import plots

        n = self.n_joints
        lab = label or plots._default_label(self)
        color = plots.colors_for([lab])[0]
        fig = Figure(figsize=(11.0, 2.4 * n + 0.6), layout="constrained")
        axes = fig.subplots(n, 3, sharex=True, squeeze=False)
        for j, u in enumerate(units.joint_units(self, n)):
            k, unit = units.shown(u.kind, deg)
            fu = u.effort
            a_q, a_e, a_t = axes[j]
            a_q.plot(self.t, plots.finite(k * self.q_ref[:, j]), **plots.REFERENCE, zorder=3)
            a_q.plot(self.t, plots.finite(k * self.q[:, j]), color=color, lw=plots.LINEWIDTH,
                     label=lab)
            a_e.plot(self.t, plots.finite(k * self.e[:, j]), color=color, lw=plots.LINEWIDTH)
            a_e.axhline(0.0, **{**plots.REFERENCE, "label": None, "linewidth": 0.8})
            a_t.plot(self.t, plots.finite(self.tau[:, j]), color=color, lw=plots.LINEWIDTH)
            for a, what, un in ((a_q, "q", unit), (a_e, "e", unit),
                                (a_t, "F" if u.prismatic else "τ", fu)):
                a.set_ylabel(f"{what}{j + 1} [{un}]")
                a.grid(True, alpha=0.3)
                if not self.success and self.t.size:
                    a.axvline(self.t[-1], color=color, lw=0.8, ls=":")
        for a, title in zip(axes[0], ("position", "tracking error", "torque")):
            a.set_title(title)
        for a in axes[-1]:
            a.set_xlabel("time t [s]")
        axes[0][0].legend(loc="best", fontsize="small", framealpha=0.8)
        fig.suptitle(f"{lab}: {'completed' if self.success else self.message}", fontsize=10)
        return fig


def _check_reference(reference) -> Trajectory:
    if not isinstance(reference, Trajectory):
        raise SpacearmError(
            f"reference: expected a Trajectory, got {type(reference).__name__}")
    return reference


def _broadcast(name: str, value, n: int, default):
    if value is None:
        value = default
    if isinstance(value, Sequence) and not isinstance(value, (str, tuple)):
        if len(value) != n:
            raise SpacearmError(f"{name}: expected {n} entries (one per run), got {len(value)}")
        return list(value)
    return [value] * n


def _per_run_vectors(name: str, value, n: int) -> list:
    """A vector for all runs (1-D array, tuple or list of numbers) or one per run
    (2-D array, list of vectors)."""
    if isinstance(value, np.ndarray):
        return _broadcast(name, value if value.ndim == 1 else list(value), n, None)
    if isinstance(value, list) and all(np.ndim(v) == 0 for v in value):
        return [value] * n
    return _broadcast(name, value, n, None)


def _message(status: int, t_fail: float, joint: int, limits: JointLimits, bound: float,
             actuator: Actuator, n: int, plant=None) -> str:
    u = units.joint_units(plant, n)[joint] if 0 <= joint < n else units.REVOLUTE
    if status == st.STATUS_TORQUE_LIMIT:
        return st.message(status, t_fail, joint=joint, tau_max=actuator.limit(joint, n),
                          units=u)
    if status == st.STATUS_JOINT_LIMIT:
        lo, hi = limits.bounds(n)
        return st.message(status, t_fail, joint=joint, lo=lo[joint], hi=hi[joint], units=u)
    return st.message(status, t_fail, bound=bound)


START = ("rest", "reference")
DEFAULT_START = "rest"   # the command line's too (spacearm simulate --robot, --start)


def _start(start, x0) -> str:
    """Where a run starts without ``x0``: "rest" (every joint at q = 0, at
    rest; a floating base at the origin, zero momentum) or "reference" (the
    joints on the reference at ``t0``, at its rate)."""
    if start is None:
        return DEFAULT_START
    if start not in START:
        raise SpacearmError(f"start: expected one of {', '.join(START)}, got {start!r}")
    if x0 is not None:
        raise SpacearmError("start: not with x0 (x0 is the start state)")
    return start


def _reference(reference: Trajectory, t: np.ndarray, n: int):
    """The reference at the sample times, (N, n) each; a one-joint reference
    (every field one number) is broadcast to every joint."""
    qr, qdr, qddr = reference.evaluate(t)
    if qr.shape[1] == 1 and n > 1:
        qr, qdr, qddr = (np.repeat(a, n, axis=1) for a in (qr, qdr, qddr))
    if qr.shape[1] != n:
        raise SpacearmError(f"reference: has {qr.shape[1]} joints, the plant {n}")
    return qr, qdr, qddr


def _slice_batch(batch: kernel.Batch, a: int, b: int) -> kernel.Batch:
    """Runs a .. b-1 of a batch (the topologies are shared)."""
    return kernel.Batch(**{name: v if name in kernel.SHARED else v[a:b]
                           for name, v in zip(kernel.Batch._fields, batch)})


SLICES_PER_THREAD = 8


def _run_sliced(run, batch: kernel.Batch, sizes: kernel.Sizes, clock: kernel.Clock,
                window: kernel.Window, ref: np.ndarray, logs: kernel.Logs, out: np.ndarray,
                threads: int):
    """``run`` over the batch, split into contiguous slices run by ``threads``
    threads at once (the kernel releases the GIL; every run is independent,
    so the result is the same whatever the split).  There are
    :data:`SLICES_PER_THREAD` slices per thread, taken by whichever thread is
    free: on a machine that other processes share, a thread that gets less
    of its core takes fewer slices instead of holding the batch up."""
    n = batch.x.shape[0]
    threads = max(1, min(threads, n))
    if threads == 1:
        run(batch, sizes, clock, window, ref, logs, out)
        return
    bounds = np.linspace(0, n, min(n, threads * SLICES_PER_THREAD) + 1).astype(int)

    def part(a: int, b: int) -> None:
        run(_slice_batch(batch, a, b), sizes, clock, window, ref,
            kernel.Logs(*(v[a:b] for v in logs)), out[a:b])

    with ThreadPoolExecutor(threads) as pool:
        for f in [pool.submit(part, a, b) for a, b in zip(bounds[:-1], bounds[1:])]:
            f.result()


class _Batch:
    """A validated, packed batch of runs that the kernel advances window by
    window (:meth:`window`): the plant, controller and sensor states are kept
    between windows, so consecutive windows are the whole run bit for bit."""

    def __init__(self, plants, controllers, reference: Trajectory, t_final: float,
                 dt: float | None = None, *, x0=None, disturbance=None, sensor=None,
                 actuator=None, limits=None, bound: float = 1e6, log_every: int = 1,
                 t0: float = 0.0, controller_state=None, parallel: bool | None = None,
                 start: str | None = None):
        _check_reference(reference)
        n = len(plants) if isinstance(plants, (list, tuple)) else (
            len(controllers) if isinstance(controllers, (list, tuple)) else 1)
        plants = _broadcast("plants", list(plants) if isinstance(plants, tuple) else plants, n,
                            None)
        ctrls = _broadcast("controllers", list(controllers) if isinstance(controllers, tuple)
                           else controllers, n, None)
        for c in ctrls:
            if not isinstance(c, Controller):
                raise SpacearmError(
                    f"controller: expected a Controller, got {type(c).__name__}")
        for p in plants:
            check_plant(p)
        if len({(p.backend.name, p.state_size, p.topology.tobytes(), p.plant_params.size)
                for p in plants}) != 1:
            raise SpacearmError("plants: a batch takes plants of one tree (their masses and "
                                "inertias may differ)")
        if len({(type(c), c.sample_time, c.model.backend.name, c.model.topology.tobytes(),
                 c.model.model_params.size) for c in ctrls}) != 1:
            raise SpacearmError("controllers: a batch takes controllers of one class, one "
                                "sample time and models of one tree")
        plant0, ctrl0 = plants[0], ctrls[0]
        nj = plant0.n_joints
        if ctrl0.n_joints != nj:
            raise SpacearmError(f"controller: its model has {ctrl0.n_joints} joints, "
                                f"the plant {nj}")
        ts = ctrl0.sample_time
        t_final = check_positive("t_final", t_final)
        t0 = check_real("t0", t0)
        dt = ts if dt is None else check_positive("dt", dt)
        n_sub = round(ts / dt)
        if n_sub < 1 or abs(n_sub * dt - ts) > 1e-9 * ts:
            raise SpacearmError(
                f"dt: expected the sample time {ts:g} s to be a whole multiple of dt, got {dt:g}")
        bound = check_positive("bound", bound)
        if isinstance(log_every, bool) or not isinstance(log_every, int) or log_every < 1:
            raise SpacearmError(f"log_every: expected a whole number >= 1, got {log_every!r}")
        n_steps = int(math.floor(t_final / ts + 1e-9))
        if n_steps < 1:
            raise SpacearmError(f"t_final: expected at least one sample period ({ts:g} s)")
        nx = plant0.state_size
        start = _start(start, x0)
        if x0 is not None:
            x0s = _per_run_vectors("x0", x0, n)
        elif start == "reference":
            qr, qdr, _ = _reference(reference, np.array([t0 + ts * 0]), nj)
            x0s = [p.start_state(qr[0], qdr[0]) for p in plants]
        else:
            x0s = [p.start_state(np.zeros(nj)) for p in plants]
        X0 = np.zeros((n, nx))
        for b, x in enumerate(x0s):
            a = np.asarray(x, dtype=float)
            if a.shape != (nx,) or not np.all(np.isfinite(a)):
                raise SpacearmError(
                    f"x0: expected {nx} finite numbers per run, got shape {a.shape}")
            X0[b] = a
        dists = _broadcast("disturbance", disturbance, n, SineDisturbance.none())
        sensors = _broadcast("sensor", sensor, n, Sensor())
        acts = _broadcast("actuator", actuator, n, Actuator())
        lims = _broadcast("limits", limits, n, JointLimits())
        for name, items, cls in (("disturbance", dists, SineDisturbance),
                                 ("sensor", sensors, Sensor), ("actuator", acts, Actuator),
                                 ("limits", lims, JointLimits)):
            for it in items:
                if not isinstance(it, cls):
                    raise SpacearmError(f"{name}: expected {cls.__name__}, got {type(it).__name__}")
        # the kernel checks the joints after each control period only: a start
        # outside the safe region would be reported as leaving it at t0 + ts
        for b in range(n):
            q = plants[b].joint_state(X0[b])[0]
            lo, hi = lims[b].bounds(nj)
            ju = units.joint_units(plants[b], nj)
            for j in range(nj):
                if not lo[j] <= q[j] <= hi[j]:
                    run = f" (run {b})" if n > 1 else ""
                    where = ("" if x0 is not None else ", on the reference"
                             if start == "reference" else ", at rest at q = 0")
                    p = ju[j].position
                    raise SpacearmError(
                        f"x0{run}: joint {j + 1} starts outside its safe region "
                        f"[{lo[j]:.4g}, {hi[j]:.4g}] {p} (q{j + 1} = {q[j]:.4g} {p}{where})")

        model0 = ctrl0.model
        self.batch = kernel.Batch(
            plant_topo=np.ascontiguousarray(plant0.topology),
            model_topo=np.ascontiguousarray(model0.topology),
            plant_params=np.stack([p.plant_params for p in plants]),
            x=X0,
            disturbance=np.stack([d.vector(nj) for d in dists]),
            actuator=np.stack([a.vector(nj) for a in acts]),
            sensor=np.stack([s.vector(nj) for s in sensors]),
            limits=np.stack([lm.vector(nj, bound) for lm in lims]),
            ctrl_params=np.stack([c.params_vector() for c in ctrls]),
            ctrl_state=self._controller_states(ctrls, controller_state, n),
            model_params=np.stack([c.model.model_params for c in ctrls]),
            # the sensors' delay lines
            ybuf=np.zeros((n, (max(int(s.delay) for s in sensors) + 1) * 2 * nj)),
            work=np.zeros((n, 0)))
        names = ctrl0.log_names()
        jq, jv = plant0.joint_index
        self.sizes = kernel.Sizes(
            joints=nj, nx=nx, jq=jq, jv=jv, plant_work=plant0.plant_work_size(),
            model_work=model0.model_work_size(), ctrl_work=ctrl0.work_size(), log=len(names))
        self.clock = kernel.Clock(dt=float(dt), n_sub=int(n_sub))
        self.batch = self.batch._replace(work=kernel.work_rows(
            n, self.sizes, self.batch.ctrl_state.shape[1]))
        # the kernel is fetched where it runs (window): what it may compile
        # first (kernel.prepare) is then announced with it
        codes = (plant0.backend.code, ctrl0.code, model0.backend.code)
        threads = (os.cpu_count() or 1) if (n > 1 if parallel is None else parallel) else 1
        self.reference, self.n, self.nj, self.nx, self.ts, self.t0 = reference, n, nj, nx, ts, t0
        self.dt, self.n_sub, self.n_steps, self.bound, self.log_every = (dt, n_sub, n_steps,
                                                                         bound, log_every)
        self.plants, self.ctrls, self.plant0, self.ctrl0 = plants, ctrls, plant0, ctrl0
        self.dists, self.sensors, self.acts, self.lims = dists, sensors, acts, lims
        self.CS = self.batch.ctrl_state
        self.names, self.codes, self.threads = names, codes, threads

    @staticmethod
    def _controller_states(ctrls, controller_state, n: int) -> np.ndarray:
        if controller_state is None:
            return np.stack([c.initial_state() for c in ctrls])
        states = _per_run_vectors("controller_state", controller_state, n)
        CS = np.stack([np.asarray(s, float) for s in states])
        if CS.shape[1] != ctrls[0].initial_state().size:
            raise SpacearmError("controller_state: wrong size for this controller")
        return CS

    def window(self, a: int, b: int) -> list[SimResult]:
        """Samples ``a .. b-1`` of every run (``a`` a multiple of ``log_every``,
        ``a`` where the previous window ended); ``b = n_steps + 1`` ends the
        runs.  The results hold that window's logs."""
        n, nj, nx, ts, t0, log_every = (self.n, self.nj, self.nx, self.ts, self.t0,
                                        self.log_every)
        t_samples = t0 + ts * np.arange(a, b)
        qr, qdr, qddr = _reference(self.reference, t_samples, nj)
        ref = np.ascontiguousarray(np.hstack([qr, qdr, qddr]))
        if not np.all(np.isfinite(ref)):
            raise SpacearmError("reference: non-finite values over the run")
        final = b == self.n_steps + 1
        n_log = (b - a - 1) // log_every + 1
        # rows past a failure are never read (results are sliced to n_logged)
        logs = kernel.Logs(x=np.empty((n, n_log, nx)), tau=np.empty((n, n_log, nj)),
                           internals=np.empty((n, n_log, len(self.names))))
        out = np.zeros((n, kernel.OUT_SIZE), dtype=np.int64)
        window = kernel.Window(t0=float(t0), k0=int(a), final=bool(final),
                               stride=int(log_every))
        with compiling.announced(f"simulator for {self.plant0.name} / {type(self.ctrl0).__name__}",
                                 self.plant0.backend.name, type(self.ctrl0).__name__):
            args = (self.batch, self.sizes, self.clock, window, ref, logs, out)
            _run_sliced(kernel.compiled_kernel(*self.codes, args), *args, self.threads)
        results = []
        idx_all = np.arange(0, b - a, log_every)
        for r in range(n):
            status, n_ok, joint, k_fail = (int(out[r, f]) for f in (
                kernel.OUT_STATUS, kernel.OUT_LOGGED, kernel.OUT_JOINT, kernel.OUT_K))
            rows = slice(0, n_ok)
            idx = idx_all[rows]
            x = logs.x[r, rows]
            q, qd = self.plants[r].joint_state(x)
            t_fail = t0 + (a + k_fail + 1) * ts if status != st.STATUS_OK else math.nan
            results.append(SimResult(
                t=t_samples[idx], q=q, qd=qd, tau=logs.tau[r, rows], q_ref=qr[idx],
                qd_ref=qdr[idx], qdd_ref=qddr[idx], x=x,
                internals={name: logs.internals[r, rows, i]
                           for i, name in enumerate(self.names)},
                success=status == st.STATUS_OK,
                message=_message(status, t_fail, joint, self.lims[r], self.bound, self.acts[r],
                                 nj, self.plants[r]), status=status,
                controller_state=self.CS[r] if final else self.CS[r].copy(),
                plant=self.plants[r], controller=self.ctrls[r], sample_time=ts,
                t_fail=t_fail, joint=joint,
                meta={"dt": self.dt, "n_sub": self.n_sub, "log_every": log_every,
                      "disturbance": self.dists[r], "sensor": self.sensors[r],
                      "actuator": self.acts[r], "limits": self.lims[r]}))
        return results


def simulate_batch(plants, controllers, reference: Trajectory, t_final: float,
                   dt: float | None = None, *, x0=None, disturbance=None, sensor=None,
                   actuator=None, limits=None, bound: float = 1e6, log_every: int = 1,
                   t0: float = 0.0, controller_state=None,
                   parallel: bool | None = None, start: str | None = None) -> list[SimResult]:
    """Run many closed loops through the compiled kernel in one call.

    Every argument that may differ per run takes one value for all, or a list
    with one entry per run.  All plants must be of one class, all controllers
    of one class with one model class and one sample time (the kernel's loop
    is shared); their parameters are free to differ.

    Parameters
    ----------
    plants : Robot or list of them (one tree; their parameters may differ)
    controllers : controller or list of them
    reference : Trajectory
    t_final : float
        Duration [s]; rounded down to whole control periods.
    dt : float, optional
        RK4 step [s]; the controller's sample time must be a whole multiple
        of it.  Default: the sample time (one step per period).
    x0 : initial plant states (default: from ``start``)
    start : "rest" or "reference", without ``x0``
        "rest": every joint at q = 0 and at rest; "reference": the joints on
        the reference at ``t0``, at its rate.  A floating base starts at the
        origin, at zero momentum (``plant.start_state``).  Default: see
        :data:`DEFAULT_START`.
    disturbance, sensor, actuator, limits : per-run hardware and disturbance
    bound : float
        A run whose |state| exceeds it stops as diverged.
    log_every : int
        Log every n-th control sample.
    t0 : float
        Start time [s] (for runs continued from another).
    parallel : bool, optional
        Run the batch on all cores (slices of it in threads; the compiled
        loop releases the GIL); default: when it has more than one run;
        ``False`` runs it on one thread.
    controller_state : initial controller states (default: each controller's
        ``initial_state()``)
    """
    batch = _Batch(plants, controllers, reference, t_final, dt, x0=x0,
                   disturbance=disturbance, sensor=sensor, actuator=actuator, limits=limits,
                   bound=bound, log_every=log_every, t0=t0, controller_state=controller_state,
                   parallel=parallel, start=start)
    return batch.window(0, batch.n_steps + 1)


def simulate_windows(plant, controller, reference: Trajectory, t_final: float,
                     dt: float | None = None, *, window: int = 100_000,
                     **options) -> Iterator[SimResult]:
    """One closed loop, run and returned in consecutive windows of about
    ``window`` control samples (a multiple of ``log_every``): memory in the
    window, not in the run length.

    The windows are the run of :func:`simulate` cut in time, bit for bit:
    their logs, concatenated, are its logs, and the last window's
    ``controller_state`` its final state.  A run that fails ends with the
    window it failed in.  The sensor noise continues numba's generator of
    the calling thread from one window to the next: consume the windows on
    one thread, with no other noisy run in between.  Options: those of
    :func:`simulate_batch` (one run).
    """
    if isinstance(window, bool) or not isinstance(window, int) or window < 1:
        raise SpacearmError(f"window: expected a whole number >= 1, got {window!r}")
    batch = _Batch(plant, controller, reference, t_final, dt, parallel=False, **options)
    size = max(1, window // batch.log_every) * batch.log_every
    end = batch.n_steps + 1
    for a in range(0, end, size):
        result = batch.window(a, min(a + size, end))[0]
        yield result
        if not result.success:
            return


def simulate(plant, controller, reference: Trajectory, t_final: float,
             dt: float | None = None, **options) -> SimResult:
    """Simulate one closed loop; see :func:`simulate_batch` for the options.

    Returns
    -------
    SimResult
        ``success`` is False, with the reason in ``message``, when the run
        diverged or a joint left its safe region; the logs stop there.
    """
    return simulate_batch(plant, controller, reference, t_final, dt, **options)[0]
