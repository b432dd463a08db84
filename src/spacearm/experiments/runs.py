"""The run matrix of ``spacearm reproduce`` and its execution in batches.

A :class:`Spec` names one closed-loop run (scenario role, trajectory,
controller and its overrides, initial error, sensor noise, exact-model
plant).  :func:`execute` groups the specs that can share one compiled loop
(same scenario, trajectory, controller class) and runs each group through
:func:`spacearm.simulation.simulate_batch`, evaluates every result at the full
sample rate (all of :func:`spacearm.metrics.evaluate`, or only what the
sample-time sweep and the exact-model re-test read: ``Spec.measure``) and
keeps a decimated copy for the figures.

The run matrix holds the rules' control runs (a detuned and a stiff CTC from
an initial error, a CTC built to converge at 5 s, an SMC with dominant sign
switching: :func:`control_specs`), Figs. 6-7 (the untuned start and the
paper's numbers, both with the scenario's sensor noise), and, through
:func:`reading_specs`, NSMCTC's runs again under every other reading of
``READINGS``; :func:`reading_view` gives the claims the runs of one reading.

Nothing here judges a claim or draws anything (``claims.py``, ``paper.py``).
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

import numpy as np

from spacearm.disturbances import SineDisturbance
from spacearm.experiments.measures import chattering_residual, reference_torque
from spacearm.metrics import evaluate, rmse
from spacearm.models import FixedBaseArm, FreeFloatingArm
from spacearm.scenarios import Scenario
from spacearm.simulation import Sensor, SimResult, simulate_batch
from spacearm.trajectories import Trajectory

# sensor noise of the noisy runs (Figs. 6-7, the noise claim): the scenario's
# [metrics] noise_q, noise_qd (std, both joints; default these)
NOISE = {"noise_q": 1e-4, "noise_qd": 1e-3}  # [rad], [rad/s]
# runs per batch: a 20 s run at 0.1 ms logs ~35 MB; bounded so memory stays small
CHUNK = 4
# figures need no more than 1 kHz
FIGURE_RATE = 500.0  # [Hz]

# the paper's numbers, our variants beside them: (label, controller, overrides)
DETUNED = "CTC, detuned (control)"
PAPER_RUNS: tuple[tuple[str, str, dict], ...] = (
    ("CTC", "ctc", {}),
    ("SMC (sin)", "smc", {}),
    ("SMC (tanh)", "smc", {"switching": "tanh"}),
    ("SMC (sign)", "smc", {"switching": "sign"}),
    # s = (Lambda1 e + Lambda2 e') / Lambda2: the paper's [100, 0.05] as one slope
    ("SMC, slope 2000/s", "smc", {"lam": (2000.0, 2000.0)}),
    ("NSMCTC", "nsmctc", {}),
    # our earlier choice of the network's rate (eq. 42 gives alpha = 0.05)
    ("NSMCTC, eta_w = 5 (ours)", "nsmctc", {"eta_w": 5.0}),
    ("NSMCTC literal", "nsmctc", {"variant": "literal"}),
    ("NSMCTC, no network", "nsmctc", {"network": False}),
    ("NSMCTC, nothing adapted", "nsmctc",
     {"network": False, "adapt_gains": False, "adapt_slope": False}),
    # a CTC as stiff as NSMCTC's linear feedback: what NSMCTC gains by stiffness
    ("CTC, stiff gains", "ctc", {"kp": (2500.0, 2500.0), "kd": (100.0, 100.0)}),
    # "adaptation to the system's dynamic model without prior knowledge" (sec. 5)
    ("NSMCTC, no model", "nsmctc", {"model": "massless"}),
    # a CTC with NSMCTC's own linear gains per unit inertia (matched bandwidth,
    # :func:`matched_ctc_gains` for the reading judged): what the rest adds
    ("CTC, matched bandwidth", "ctc", {"matched": True}),
    # the controls' detuned CTC: lightly damped and slow (0.25 1/s decay)
    (DETUNED, "ctc", {"kp": (0.5, 0.5), "kd": (0.5, 0.5)}),
)
POLY_RUNS = ("CTC", "SMC (sin)", "NSMCTC")
NOISE_RUNS = ("CTC", "SMC (sin)", "NSMCTC")
# the re-test of global asymptotic stability: no disturbance, exact model
GAS_RUNS = ("CTC", "SMC (sin)", "NSMCTC", DETUNED)
GAS_ERRORS = (0.01, 0.05, 0.1, 0.2, 0.3)  # [rad], on both joints
GAS_T_FINAL = 10.0  # [s]
GAS_TAIL = 1.0  # [s]: the end of the run where |e| must have fallen below the band
# V' from an initial error (the paper gives no initial state)
INITIAL_ERROR = 0.1  # [rad]
OFFSET_RUNS = ("CTC", "NSMCTC", "SMC (sin)", "CTC, stiff gains", DETUNED)
# the runs the claims read on one scenario only (made there only: the whole
# reproduction stays within the default --max-steps)
ONE_ROLE = {"CTC, matched bandwidth": "paper-uncertain"}
OFFSET_ONE_ROLE = {"SMC (sin)": "paper", "CTC, stiff gains": "paper"}
# the NSMCTC runs not repeated under the other readings: no claim reads them
# there (figures only), or none reads them on the nominal plant
READING_SKIP = ("NSMCTC literal", "NSMCTC, eta_w = 5 (ours)")
READING_UNCERTAIN_ONLY = ("NSMCTC, no network", "NSMCTC, nothing adapted", "NSMCTC, no model",
                          "CTC, matched bandwidth")
# the readings of eq. (45)-(46) every claim is judged under (docs/paper-notes.md);
# BASE_READING drives the figures and the claims' own verdict
READINGS: dict[str, dict] = {"coherent": {}, "literal": {"variant": "literal"},
                             "additive": {"variant": "additive"}}
BASE_READING = "coherent"
# Fig. 6: the untuned start (ours: the paper prints none): Kp = Kd = 5, the
# slope Lambda1/Lambda2 = 100 1/s of the SMC's Lambda, the network at zero;
# the Levenberg-Marquardt tuning starts here, and Fig. 7 is the paper's numbers
UNTUNED = {"kp": (5.0, 5.0), "kd": (5.0, 5.0), "lam1": (10.0, 10.0), "lam2": (0.1, 0.1)}
UNTUNED_LABEL = "NSMCTC, untuned start (Fig. 6)"
# the sample-time sweep
SWEEP_TS = (1e-3, 5e-4, 2e-4, 1e-4, 5e-5)  # [s]
SWEEP_RUNS = ("CTC", "SMC (sin)", "SMC, slope 2000/s", "NSMCTC", "NSMCTC, eta_w = 5 (ours)")
SWEEP_T_FINAL = 5.0  # [s]: half a period of the reference, through its peak


def matched_ctc_gains(c) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """(Kp, Kd) of the CTC whose error dynamics e'' + Kd e' + Kp e per unit
    inertia (M = I) are NSMCTC ``c``'s linearised feedback at its initial
    values, under its reading: coherent M (Kd + Lambda_N) e' + M Kp e + A
    (Lambda1 e + Lambda2 e'); additive M (Kd e' + Kp e) + (Lambda_N + A +
    alpha) (Lambda1 e + Lambda2 e'); literal both model terms (M (Kd +
    Lambda_N) e' + M Kp e) and A."""
    kp, kd = c.joint_values("kp"), c.joint_values("kd")
    l1, l2 = c.joint_values("lam1"), c.joint_values("lam2")
    a, al = c.joint_values("A"), c.joint_values("alpha")
    ln = l1 / l2 if c.slope_max is None else np.minimum(l1 / l2, c.slope_max)
    if c.variant == "additive":
        g = ln + a + al
        KP, KD = kp + g * l1, kd + g * l2
    else:   # coherent; literal: its tau_SMC's slope acts on e' likewise
        g = a + al
        KP, KD = kp + g * l1, kd + ln + g * l2
    return tuple(float(v) for v in KP), tuple(float(v) for v in KD)


@dataclass(frozen=True)
class Spec:
    """One run: where, what, and from which state."""

    role: str                     # "paper" or "paper-uncertain"
    trajectory: str               # "sine" or "poly"
    label: str                    # the controller's label in the report
    controller: str               # registry name
    overrides: dict = field(default_factory=dict, hash=False, compare=False)
    tag: str = ""                 # "", "sensor noise", "initial error", "exact model"...
    reading: str = ""             # "": the base reading; else a key of READINGS
    error0: float = 0.0           # initial error on both joints [rad]
    noise: bool = False
    exact: bool = False           # plant = the controllers' model, no disturbance
    t_final: float | None = None  # default: the scenario's
    sample_time: float | None = None  # default: the scenario's (dt follows it)
    # what execute() measures: "full" (evaluate() and the chattering residual),
    # "sweep" (RMSE and the chattering residual), "tail" (max |e| over the last
    # GAS_TAIL s); the last two are summarised in their own tables, not listed
    measure: str = "full"

    @property
    def key(self) -> tuple:
        name = self.label + (f", {self.tag}" if self.tag else "")
        return (self.role, self.trajectory, name + (f" [{self.reading}]" if self.reading else ""))


@dataclass
class Experiment:
    """One simulated run, its metrics, and a decimated copy for the figures
    (``result`` None: a run made and drawn in ``spacearm reproduce``'s second
    process, which sent its metrics only)."""

    spec: Spec
    result: SimResult | None
    metrics: dict

    @property
    def label(self) -> str:
        return self.spec.key[2]


def at_sample_time(sc: Scenario, ts: float) -> Scenario:
    """The scenario at another control period (one RK4 step per period)."""
    return dataclasses.replace(sc, sample_time=ts, dt=ts)


def _controller(sc: Scenario, spec: Spec):
    over = dict(spec.overrides)
    if spec.controller == "nsmctc" and spec.reading:
        over.update(READINGS[spec.reading])
    if over.pop("matched", False):   # NSMCTC's linear gains under the reading
        ns = sc.controller("nsmctc", **READINGS[spec.reading or BASE_READING])
        over["kp"], over["kd"] = matched_ctc_gains(ns)
    if over.get("model") == "massless":
        params = dataclasses.replace(sc.model.two_link.arm, m=(1e-3, 1e-3), I=(0.0, 0.0))
        over["model"] = (FixedBaseArm(params) if sc.model.base == "fixed"
                         else FreeFloatingArm(params, sc.model.two_link.base))
    return sc.controller(spec.controller, **over)


def _decimate(r: SimResult, every: int) -> SimResult:
    if every <= 1:
        return r
    def dec(a):  # a copy: a strided view would keep the full-rate log alive
        return a[::every].copy()

    return dataclasses.replace(
        r, t=dec(r.t), q=dec(r.q), qd=dec(r.qd), tau=dec(r.tau), q_ref=dec(r.q_ref),
        qd_ref=dec(r.qd_ref), qdd_ref=dec(r.qdd_ref), x=dec(r.x),
        internals={k: dec(v) for k, v in r.internals.items()})


class _Tabled(Trajectory):
    """A trajectory that evaluates each grid of times once: the batches of
    one scenario, trajectory and sample time sample it on the same grid (the
    last few grids are kept; the simulator copies what it reads)."""

    KEEP = 4

    def __init__(self, inner: Trajectory):
        self.inner = inner
        self._grids: dict = {}

    def evaluate(self, t):
        t = np.asarray(t, dtype=float)
        key = (t.shape, hashlib.blake2b(t.tobytes(), digest_size=16).digest())
        hit = self._grids.get(key)
        if hit is None:
            hit = self.inner.evaluate(t)
            if len(self._grids) >= self.KEEP:
                self._grids.pop(next(iter(self._grids)))
            self._grids[key] = hit
        return hit


def _group_key(spec: Spec) -> tuple:
    return (spec.role, spec.trajectory, spec.controller, spec.t_final, spec.sample_time,
            spec.reading)


def execute(scenarios: dict[str, Scenario], specs: Iterable[Spec],
            progress: Callable[[str], None] = print, *,
            parallel: bool = True) -> dict[tuple, Experiment]:
    """Run every spec, in batches of one scenario, trajectory and controller class.

    ``parallel=False`` runs each batch on one thread.
    """
    specs = list(specs)
    groups: dict[tuple, list[Spec]] = {}
    for s in specs:
        groups.setdefault(_group_key(s), []).append(s)
    out: dict[tuple, Experiment] = {}
    ref_tau: dict[tuple, tuple] = {}
    refs: dict[tuple, _Tabled] = {}
    for (role, traj, _, t_final, ts, _), members in groups.items():
        sc = scenarios[role]
        if ts is not None:
            sc = at_sample_time(sc, ts)
        ref = refs.setdefault((role, traj), _Tabled(sc.reference(traj)))
        tf = sc.t_final if t_final is None else t_final
        band, hf = sc.metrics["band"], sc.metrics["hf_cutoff"]
        if (role, traj) not in ref_tau:
            ref_tau[(role, traj)] = reference_torque(sc.model, ref, max(tf, sc.t_final))
        q0, qd0, _ = ref.evaluate([0.0])
        if sc.initial_q is not None:  # the scenario's own initial state
            q0 = np.radians([sc.initial_q])
        for k in range(0, len(members), CHUNK):
            chunk = members[k:k + CHUNK]
            t0 = time.perf_counter()
            results = simulate_batch(
                [sc.model if s.exact else sc.plant for s in chunk],
                [_controller(sc, s) for s in chunk], ref, tf, sc.dt,
                x0=[sc.plant.start_state(q0[0] + s.error0, qd0[0]) for s in chunk],
                disturbance=[SineDisturbance.none() if s.exact else sc.disturbance
                             for s in chunk],
                sensor=[noisy_sensor(sc) if s.noise else sc.sensor for s in chunk],
                actuator=sc.actuator, limits=sc.limits, bound=sc.bound,
                parallel=parallel and len(chunk) > 1)
            dt_run = (time.perf_counter() - t0) / len(chunk)
            for s, r in zip(chunk, results):
                m = _measure(s, r, band, hf, ref_tau[(role, traj)])
                every = max(1, int(round(1.0 / (FIGURE_RATE * sc.sample_time))))
                out[s.key] = Experiment(s, _decimate(r, every), m)
                progress(run_line(s, m, dt_run))
    return out


def noisy_sensor(sc: Scenario) -> Sensor:
    """The encoder noise of the noisy runs: the scenario's [metrics] noise_q,
    noise_qd (std on every joint)."""
    nq = sc.metrics.get("noise_q", NOISE["noise_q"])
    nqd = sc.metrics.get("noise_qd", NOISE["noise_qd"])
    n = sc.model.n_joints
    return Sensor(noise_q=(nq,) * n, noise_qd=(nqd,) * n, seed=1)


def run_line(spec: Spec, metrics: dict, seconds: float) -> str:
    """The progress line of one run: where, what, its RMSE, its status."""
    rm = metrics.get("rmse") or [float("nan")] * 2
    rm = [float("nan") if v is None else v for v in rm]
    status = "ok" if metrics["success"] else metrics["message"]
    return (f"[{spec.role:15s}] {spec.trajectory:4s} {spec.key[2]:40s} rmse = {rm[0]:.3g}, "
            f"{rm[1]:.3g} rad  ({status}; {seconds:.2f} s)")


def _measure(spec: Spec, r: SimResult, band: float, hf: float, ref_tau) -> dict:
    """The metrics of ``spec.measure`` from the full-rate result."""
    if spec.measure == "full":
        m = evaluate(r, band=band, hf_cutoff=hf)
        m.update(chattering_residual(r, ref_tau, hf))
        return m
    m = {"success": bool(r.success), "message": r.message}
    if spec.measure == "sweep":
        m["rmse"] = rmse(r.e) if r.t.size else None
        m.update(chattering_residual(r, ref_tau, hf))
    elif spec.measure == "tail":   # a failed run has no tail (gas_table: None)
        m["tail_error"] = (float(np.max(np.abs(r.e[r.t >= r.t[-1] - GAS_TAIL])))
                           if r.success and r.t.size else None)
    else:
        raise ValueError(f"measure: expected 'full', 'sweep' or 'tail', got {spec.measure!r}")
    return m


def listed(ex: Experiment) -> bool:
    """Whether a run is listed with its own metrics (the sweep's and the
    re-test's runs are summarised in their own tables)."""
    return ex.spec.measure == "full"


def paper_specs(roles: Iterable[str] = ("paper", "paper-uncertain")) -> list[Spec]:
    """The runs of section 4 and the re-tests (except the sample-time sweep)."""
    specs: list[Spec] = []
    for role in roles:
        for label, name, over in PAPER_RUNS:
            if ONE_ROLE.get(label, role) != role:
                continue
            specs.append(Spec(role, "sine", label, name, over))
            if label in POLY_RUNS:
                specs.append(Spec(role, "poly", label, name, over))
            if label in NOISE_RUNS:
                specs.append(Spec(role, "sine", label, name, over, tag="sensor noise",
                                  noise=True))
            if label in OFFSET_RUNS and OFFSET_ONE_ROLE.get(label, role) == role:
                specs.append(Spec(role, "sine", label, name, over, tag="initial error",
                                  error0=INITIAL_ERROR))
    # Figs. 6-7: the untuned start and the paper's numbers, both with sensor noise
    # on the uncertain plant (the paper's numbers' noisy run is NOISE_RUNS' NSMCTC)
    specs.append(Spec("paper-uncertain", "sine", UNTUNED_LABEL, "nsmctc", UNTUNED,
                      tag="sensor noise", noise=True))
    return specs + control_specs()


def converging_gains(t_conv: float = 4.995, e0: float = INITIAL_ERROR,
                     band: float = 1e-3) -> tuple[float, float]:
    """(Kp, Kd) of a critically damped CTC whose error e0 (1 + w t) e^{-w t}
    (exact model, no disturbance) enters ``band`` at ``t_conv`` (4.995 s: the
    sampled loop and the figures' 2 ms grid put it at ~5.000 s, inside 0.01 s
    of each of the paper's 4.994, 4.999 and 5.002 s)."""
    from scipy.optimize import brentq

    x = brentq(lambda x: (1.0 + x) * math.exp(-x) - band / e0, 1e-6, 100.0)
    w = x / t_conv
    return w * w, 2.0 * w


CONVERGING = "CTC, converging at 5 s (control)"
SIGN_FAST = "SMC (sign), alpha = 20 (control)"


def control_specs() -> list[Spec]:
    """The control runs of the rules (claims.Rule) besides the run matrix: a CTC
    built to converge at the paper's 4.999 s (exact model, from an initial
    error), and an SMC whose sign switching dominates (finite-time reaching)."""
    kp, kd = converging_gains()
    return [Spec("paper", "sine", CONVERGING, "ctc", {"kp": (kp, kp), "kd": (kd, kd)},
                 error0=INITIAL_ERROR, exact=True, t_final=8.0),
            Spec("paper", "sine", SIGN_FAST, "smc", {"switching": "sign", "alpha": (20.0, 20.0)},
                 tag="initial error", error0=INITIAL_ERROR, t_final=5.0)]


def reading_specs(specs: Iterable[Spec]) -> list[Spec]:
    """The runs every other reading than the base one repeats: each NSMCTC run
    (and the matched-bandwidth CTC) of ``specs``, under each reading."""
    out = []
    for reading in READINGS:
        if reading == BASE_READING:
            continue
        for sp in specs:
            if sp.label in READING_SKIP or sp.measure == "sweep":
                continue
            if sp.label in READING_UNCERTAIN_ONLY and sp.role != "paper-uncertain":
                continue
            if sp.controller == "nsmctc" or sp.overrides.get("matched"):
                out.append(dataclasses.replace(sp, reading=reading))
    return out


def reading_view(runs: dict[tuple, Experiment], reading: str) -> dict[tuple, Experiment]:
    """The runs as the claims read them under ``reading``: the base runs, with
    each run repeated under the reading in place of its base twin."""
    if reading == BASE_READING:
        return {k: v for k, v in runs.items() if not v.spec.reading}
    view = {k: v for k, v in runs.items() if not v.spec.reading}
    suffix = f" [{reading}]"
    for (role, traj, name), ex in runs.items():
        if ex.spec.reading == reading:
            view[(role, traj, name[:-len(suffix)])] = ex
    return view


def gas_specs(readings: bool = False) -> list[Spec]:
    """The re-test of global asymptotic stability: exact model, no disturbance,
    every initial error of ``GAS_ERRORS``."""
    runs = {label: (name, over) for label, name, over in PAPER_RUNS}
    specs = [Spec("paper", "sine", label, runs[label][0], runs[label][1],
                  tag=f"exact model, {err:g} rad", error0=err, exact=True,
                  t_final=GAS_T_FINAL, measure="tail")
             for label in GAS_RUNS for err in GAS_ERRORS
             if label != DETUNED or err == INITIAL_ERROR]   # the control: one error
    return specs + reading_specs(specs) if readings else specs


def gas_table(runs: dict[tuple, Experiment]) -> dict[str, list]:
    """Per controller of ``GAS_RUNS``: max |e| over the last ``GAS_TAIL`` s of each
    run of :func:`gas_specs` (None: the run failed or was not made)."""
    out: dict[str, list] = {}
    for label in GAS_RUNS:
        vals: list = []
        for err in GAS_ERRORS:
            ex = runs.get(("paper", "sine", f"{label}, exact model, {err:g} rad"))
            if ex is None or not ex.result.success:
                vals.append(None)
                continue
            vals.append(ex.metrics["tail_error"])
        out[label] = vals
    return out


def gas_tables(runs: dict[tuple, Experiment]) -> dict[str, dict[str, list]]:
    """:func:`gas_table` under every reading: reading -> table."""
    return {rd: gas_table(reading_view(runs, rd)) for rd in READINGS}


def sweep_specs(roles: Iterable[str] = ("paper", "paper-uncertain")) -> list[Spec]:
    """Every controller of ``SWEEP_RUNS`` at every sample time of ``SWEEP_TS``."""
    runs = {label: (name, over) for label, name, over in PAPER_RUNS}
    return [Spec(role, "sine", label, runs[label][0], runs[label][1], tag=f"Ts = {ts * 1e3:g} ms",
                 t_final=SWEEP_T_FINAL, sample_time=ts, measure="sweep")
            for role in roles for label in SWEEP_RUNS for ts in SWEEP_TS]


def sweep_table(runs: dict[tuple, Experiment]) -> list[dict]:
    """One row per (scenario, controller, Ts) of the sample-time sweep."""
    rows = []
    for ex in runs.values():
        s = ex.spec
        if s.measure != "sweep":
            continue
        m = ex.metrics
        rows.append({"scenario": s.role, "controller": s.label, "sample_time": s.sample_time,
                     "success": m["success"], "message": m["message"],
                     "rmse": m.get("rmse") if m["success"] else None,
                     "chattering_rms": m.get("chattering_rms") if m["success"] else None,
                     "residual_tv": m.get("residual_tv") if m["success"] else None})
    return rows
