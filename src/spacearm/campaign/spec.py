"""The campaign file: a TOML description of a Monte Carlo dispersion analysis.

::

    [campaign]
    name = "mass-and-faults"
    scenario = "paper-uncertain"   # packaged name, or a path relative to this file
    controllers = ["ctc", "smc", "nsmctc"]
    samples = 2000
    seed = 1

    [vary]                         # dotted scenario key -> a distribution
    "plant.mass_scale" = { dist = "uniform", low = [0.7, 0.7], high = [1.6, 1.6] }
    "sensor.delay"     = { dist = "choice", values = [0, 1, 2, 5] }
    "scenario.t_final" = { dist = "fixed", value = 2.0 }

    [success]                      # every bound must hold, on every joint
    rmse = { max = 0.01 }

Everything is checked on load, against the scenario's own schema: a key
that is not in the scenario, a key that is not a number (a name, a choice,
a file), a key that every run of a batch shares (the time step, the
reference: those take ``fixed`` only), a distribution whose support leaves
the key's range: each is a :class:`CampaignError` naming the file and the key.
Per-joint keys take one bound for every joint or one per joint; the number of
joints is the length of the scenario's own value.
"""

from __future__ import annotations

import copy
import hashlib
import math
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from spacearm.campaign.sampling import build, set_key
from spacearm.scenarios.schema import Field, ScenarioError, read_toml, show
from spacearm.validation import SpacearmError

DATA = Path(__file__).parent / "data"
CAMPAIGNS = {p.stem: p for p in sorted(DATA.glob("*.toml"))}

DISTRIBUTIONS = {
    "uniform": (("low", "high"), ()),
    "normal": (("mean", "std"), ("low", "high")),
    "lognormal": (("mu", "sigma"), ()),
    "choice": (("values",), ("weights",)),
    "fixed": (("value",), ()),
}
MAX_SAMPLES = 10_000_000
MAX_SEED = 2 ** 63 - 1

# keys every run of one batch shares (one kernel call: one time step, one
# sample time, one duration, one reference, one divergence bound): ``fixed`` only
SHARED = {
    "tracking": {"scenario.t_final", "scenario.dt", "scenario.sample_time",
                 "scenario.log_every", "scenario.trajectory", "trajectory", "limits.bound"},
    "capture": {"scenario.dt", "scenario.sample_time", "approach.t_capture",
                "stow.duration", "stow.hold", "limits.bound", "debris.mass_sweep",
                "animation"},
    # one capture per sample and controller, no batch: nothing shared but the
    # phases' steps (the budget is counted from them)
    "capture-3d": {"scenario.dt", "scenario.approach_step", "detumble.step"},
}
# keys the campaign itself sets per sample
OWNED = {"sensor.seed": "the campaign draws each sample's sensor seed from (seed, sample)",
         "pose_sensor.seed": "the campaign draws each sample's sensor seed from (seed, sample)"}

CAMPAIGN_KEYS = ("name", "description", "scenario", "controllers", "samples", "seed", "chunk")


TRUNCATION_STD = 8.0   # a normal on a bounded key: the key's bounds truncate it this far out


class CampaignError(ScenarioError):
    """A campaign file that cannot be used; the message names file and key."""


@dataclass(frozen=True)
class Param:
    """One varied scenario key and its distribution.

    ``size`` is the number of values (the joints, for a per-joint key; 1 for a
    number); ``args`` holds the distribution's parameters as arrays of
    ``size`` (``values``: (k, size)); ``integer`` for whole-number keys.
    """

    key: str
    dist: str
    size: int
    per_joint: bool
    args: dict
    integer: bool = False

    @property
    def stream(self) -> int:
        """The key's own random stream id (adding a key changes no other's values)."""
        return zlib.crc32(self.key.encode("utf-8"))

    @property
    def columns(self) -> tuple[str, ...]:
        if not self.per_joint:
            return (self.key,)
        return tuple(f"{self.key}_{j + 1}" for j in range(self.size))

    @property
    def varies(self) -> bool:
        return self.dist != "fixed"


@dataclass(frozen=True)
class Bound:
    """A success bound on a metric: every joint's value within [lo, hi]."""

    metric: str
    lo: np.ndarray | None
    hi: np.ndarray | None


@dataclass
class Campaign:
    """A loaded, validated campaign: pure data, picklable (sent to Dask workers)."""

    name: str
    description: str
    source: str                   # the campaign file
    text: str                     # its text (copied into the output directory)
    digest: str                   # sha256 of the campaign and scenario files
    kind: str                     # "tracking", "capture" or "capture-3d"
    scenario_source: str
    scenario_raw: dict            # the scenario document as read
    controllers: tuple[str, ...]
    samples: int
    seed: int
    chunk: int | None
    params: tuple[Param, ...]
    bounds: tuple[Bound, ...]
    metrics: tuple[str, ...] = ()  # every metric column (per joint: ``rmse_1``...)
    n_joints: int = 2
    info: dict = field(default_factory=dict)
    # named variants of a registered controller: name -> (controller, overrides)
    variants: dict = field(default_factory=dict)

    @property
    def varied(self) -> tuple[Param, ...]:
        return tuple(p for p in self.params if p.varies)

    @property
    def parameter_columns(self) -> tuple[str, ...]:
        return tuple(c for p in self.varied for c in p.columns)


# -- reading -------------------------------------------------------------------------

def resolve(name_or_path: str | Path) -> Path:
    """A packaged campaign's path, or the path given."""
    text = str(name_or_path)
    if text in CAMPAIGNS:
        return CAMPAIGNS[text]
    p = Path(name_or_path)
    try:
        if p.suffix == ".toml" or p.exists():
            return p
    except (OSError, ValueError) as exc:
        why = getattr(exc, "strerror", None) or exc
        raise CampaignError(f"{show(text)}: cannot use ({why})") from None
    raise CampaignError(f"{show(text)} is neither a packaged campaign "
                        f"({', '.join(CAMPAIGNS)}) nor a .toml file")


def _where(source: str, section: str, key: str | None = None) -> str:
    return f"{source}: [{section}]" + (f" {show(key)}" if key is not None else "")


def _int(value, where: str, lo: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise CampaignError(f"{where}: expected a whole number from {lo} to {hi:.3g}, "
                            f"got {show(value)}")
    return int(value)


def _lookup(tree: dict, key: str):
    """What a dotted key names in nested tables: a schema Field, or a
    document's value (None if there is no such key)."""
    node: Any = tree
    for part in key.split("."):
        if not isinstance(node, dict) or part not in node:
            return None
        node = node[part]
    return node


def _shared(kind: str, key: str) -> bool:
    return any(key == s or key.startswith(s + ".") for s in SHARED[kind])


def _numbers(value, size: int, where: str, integer: bool) -> np.ndarray:
    """A number or a list of ``size`` numbers as an array of ``size``."""
    def num(v, w):
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise CampaignError(f"{w}: expected a number, got {show(v)}")
        if integer and not (isinstance(v, int) or float(v).is_integer()):
            raise CampaignError(f"{w}: expected a whole number (the key is an integer), "
                                f"got {show(v)}")
        try:
            f = float(v)
        except OverflowError:
            f = math.inf
        if not math.isfinite(f):
            raise CampaignError(f"{w}: expected a finite number, got {show(v)}")
        return f

    if isinstance(value, list):
        if len(value) != size:
            raise CampaignError(f"{where}: expected one number or {size} (one per joint), "
                                f"got {len(value)}")
        return np.array([num(v, f"{where}[{i}]") for i, v in enumerate(value)])
    return np.full(size, num(value, where))


def _check_range(values: np.ndarray, f: Field, where: str) -> None:
    lo_ok = values > f.lo if f.lo_open else values >= f.lo
    if not np.all(lo_ok & (values <= f.hi)):
        lo = f"> {f.lo:g}" if f.lo_open else f">= {f.lo:g}"
        rng = f"{lo} and <= {f.hi:g}" if math.isfinite(f.hi) else lo
        bad = values[~(lo_ok & (values <= f.hi))][0]
        raise CampaignError(f"{where}: the key takes values {rng}; this distribution reaches "
                            f"{bad:g}")


def _param(key: str, spec, f: Field, base_value, kind: str, source: str, n: int) -> Param:
    where = _where(source, "vary", key)
    if not isinstance(spec, dict):
        raise CampaignError(f"{where}: expected a table such as "
                            "{ dist = \"uniform\", low = 0.5, high = 1.5 }")
    dist = spec.get("dist")
    if dist not in DISTRIBUTIONS:
        raise CampaignError(f"{where} dist: expected one of {', '.join(DISTRIBUTIONS)}, "
                            f"got {show(dist)}")
    required, optional = DISTRIBUTIONS[dist]
    for k in spec:
        if k != "dist" and k not in required + optional:
            raise CampaignError(f"{where}: unknown key {show(k)} for dist = \"{dist}\"; "
                                f"expected {', '.join(required + optional)}")
    for k in required:
        if k not in spec:
            raise CampaignError(f"{where}: dist = \"{dist}\" needs {', '.join(required)}; "
                                f"{k} is missing")
    if dist == "fixed":   # any key: set as given, validated by the scenario's schema
        return Param(key, dist, 0, False, {"value": spec["value"]})
    if key in OWNED:
        raise CampaignError(f"{where}: cannot vary: {OWNED[key]}")
    if _shared(kind, key):
        raise CampaignError(f"{where}: cannot vary: every run of a batch shares it "
                            "(one kernel call: one time step, duration, reference and "
                            "bound); set it with dist = \"fixed\"")
    if f.kind not in ("float", "int", "pair", "joints", "floats"):
        what = {"str": "a string (a name, a choice or a file)", "bool": "true or false",
                "points": "a list of points"}.get(f.kind, f.kind)
        raise CampaignError(f"{where}: cannot vary: the key is {what}, not a number")
    integer = f.kind == "int"
    per_joint = f.kind in ("pair", "joints", "floats")
    # the number of values: the scenario's own (the joints, for a per-joint key)
    if not per_joint:
        size = 1
    elif isinstance(base_value, (list, tuple)):
        size = len(base_value)
    else:
        size = f.size or n
    args: dict = {}
    if dist in ("uniform", "normal", "lognormal") and integer:
        raise CampaignError(f"{where}: the key is a whole number: use dist = \"choice\" "
                            "or \"fixed\"")
    if dist == "choice":
        values = spec["values"]
        if not isinstance(values, list) or not values:
            raise CampaignError(f"{where} values: expected a non-empty list")
        arr = np.stack([_numbers(v, size, f"{where} values[{i}]", integer)
                        for i, v in enumerate(values)])
        _check_range(arr.ravel(), f, f"{where} values")
        args["values"] = arr
        w = spec.get("weights", [1.0] * len(values))
        if not isinstance(w, list) or len(w) != len(values):
            raise CampaignError(f"{where} weights: expected {len(values)} numbers")
        w = _numbers(w, len(values), f"{where} weights", False)
        if np.any(w < 0) or w.sum() <= 0:
            raise CampaignError(f"{where} weights: expected numbers >= 0, not all 0")
        args["cdf"] = np.cumsum(w) / w.sum()
    else:
        for k in required + optional:
            if k in spec:
                args[k] = _numbers(spec[k], size, f"{where} {k}", False)
        if dist == "uniform":
            if np.any(args["low"] > args["high"]):
                raise CampaignError(f"{where}: expected low <= high")
            _check_range(np.concatenate([args["low"], args["high"]]), f, where)
        elif dist == "normal":
            if np.any(args["std"] < 0):
                raise CampaignError(f"{where} std: expected >= 0")
            lo = args.get("low", np.full(size, -math.inf))
            hi = args.get("high", np.full(size, math.inf))
            if np.any(lo >= hi):
                raise CampaignError(f"{where}: expected low < high (the truncation)")
            open_lo = ~np.isfinite(lo) & math.isfinite(f.lo)
            open_hi = ~np.isfinite(hi) & math.isfinite(f.hi)
            if np.any(open_lo) or np.any(open_hi):
                # a bounded key: the key's bounds truncate the normal when they lie
                # beyond TRUNCATION_STD standard deviations of the mean (the
                # truncation then moves no sample that a double would tell apart
                # from the normal's own); nearer, the user chooses low and high
                far = ((~open_lo | (args["mean"] - TRUNCATION_STD * args["std"] >= f.lo))
                       & (~open_hi | (args["mean"] + TRUNCATION_STD * args["std"] <= f.hi)))
                if not np.all(far):
                    raise CampaignError(
                        f"{where}: the key is bounded ([{f.lo:g}, {f.hi:g}]) within "
                        f"{TRUNCATION_STD:g} standard deviations of the mean: truncate the "
                        "normal with low and high")
                # one ulp inside: a key's bound may be exclusive (mass_scale > 0)
                lo = np.where(open_lo, np.nextafter(f.lo, math.inf), lo)
                hi = np.where(open_hi, np.nextafter(f.hi, -math.inf), hi)
                args["truncated_at_key_bounds"] = [float(f.lo), float(f.hi)]
            _check_range(np.concatenate([lo[np.isfinite(lo)], hi[np.isfinite(hi)]]), f,
                         where)
            args["low"], args["high"] = lo, hi
        elif dist == "lognormal":
            if np.any(args["sigma"] < 0):
                raise CampaignError(f"{where} sigma: expected >= 0")
            if f.lo < 0 or math.isfinite(f.hi):
                raise CampaignError(f"{where}: a lognormal takes values in (0, inf); the "
                                    f"key's range is [{f.lo:g}, {f.hi:g}]")
    return Param(key, dist, size, per_joint, args, integer)


def _bounds(table, metrics: tuple[str, ...], n: int, source: str) -> tuple[Bound, ...]:
    if not isinstance(table, dict):
        raise CampaignError(f"{source}: [success] must be a table")
    out = []
    for metric, spec in table.items():
        where = _where(source, "success", metric)
        if metric not in metrics:
            raise CampaignError(f"{where}: unknown metric; expected one of "
                                f"{', '.join(metrics)}")
        if not isinstance(spec, dict) or not spec or set(spec) - {"min", "max"}:
            raise CampaignError(f"{where}: expected a table with min and/or max, such as "
                                "{ max = 0.01 }")
        size = n if metric in PER_JOINT[_kind_of(metrics)] else 1
        lo = _numbers(spec["min"], size, f"{where} min", False) if "min" in spec else None
        hi = _numbers(spec["max"], size, f"{where} max", False) if "max" in spec else None
        if lo is not None and hi is not None and np.any(lo > hi):
            raise CampaignError(f"{where}: expected min <= max")
        out.append(Bound(metric, lo, hi))
    return tuple(out)


# -- metrics of each kind ---------------------------------------------------------------

# evaluate(): per joint
TRACKING_PER_JOINT = ("rmse", "max_abs_error", "iae", "ise", "itae", "convergence_time",
                      "effort", "peak_torque", "chattering_tv", "chattering_hf")
TRACKING_SCALAR = ("lyapunov_V0", "lyapunov_V_end", "lyapunov_V_max",
                   "lyapunov_Vdot_nonpositive_share", "lyapunov_Vdot_mean",
                   "lyapunov_Vdot_end")
# the mission's metrics (spacearm.mission.run)
CAPTURE_PER_JOINT = ("peak_torque", "approach_rmse_deg", "stow_rmse_deg", "settling_time",
                     "joint_limit_margin_deg", "torque_limit_share")
CAPTURE_SCALAR = ("capture_position_error", "capture_velocity_error",
                  "settling_time_overall", "base_attitude_excursion_deg")
# the 3-D capture's metrics (spacearm.mission.capture3d, section 5 of issue 19)
CAPTURE3D_PER_JOINT = ("joint_limit_margin_deg",)
CAPTURE3D_SCALAR = ("time_to_rigidise", "t_closure", "peak_contact_force", "contact_impulse",
                    "peak_hold_force", "base_attitude_excursion_deg", "final_joint_speed_deg_s",
                    "energy_dissipated", "momentum_drift_linear", "momentum_drift_angular",
                    "grasp_point_error")
PER_JOINT = {"tracking": TRACKING_PER_JOINT, "capture": CAPTURE_PER_JOINT,
             "capture-3d": CAPTURE3D_PER_JOINT}
SCALAR = {"tracking": TRACKING_SCALAR, "capture": CAPTURE_SCALAR,
          "capture-3d": CAPTURE3D_SCALAR}


def _kind_of(metrics: tuple[str, ...]) -> str:
    if "time_to_rigidise" in metrics:
        return "capture-3d"
    return "capture" if "capture_position_error" in metrics else "tracking"


def metric_columns(kind: str, n: int) -> tuple[str, ...]:
    return tuple(f"{m}_{j + 1}" for m in PER_JOINT[kind] for j in range(n)) + SCALAR[kind]


# -- loading -------------------------------------------------------------------------------

def _schema_and_base(kind: str, raw: dict, source: str):
    """The scenario kind's schema and its validated base (defaults filled)."""
    if kind == "capture":
        from spacearm.mission.scenario import CAPTURE_SCHEMA, build_capture

        sc = build_capture(copy.deepcopy(raw), source)
        return CAPTURE_SCHEMA, sc.doc, len(sc.q0)
    if kind == "capture-3d":
        from spacearm.mission.capture3d import SCHEMA_3D, build_capture_3d

        sc = build_capture_3d(copy.deepcopy(raw), source)
        return SCHEMA_3D, raw, sc.robot.n_joints
    from spacearm.scenarios import TRACKING_SCHEMA, build_scenario

    sc = build_scenario(copy.deepcopy(raw), source)
    n = sc.plant.n_joints
    return TRACKING_SCHEMA, sc.doc, n


def _variants(table, src: str, registry) -> dict[str, tuple[str, dict]]:
    """``[variants.NAME]`` tables: ``controller = "ctc"`` and the overrides of
    that controller's scenario table (e.g. a CTC of other gains)."""
    if not isinstance(table, dict):
        raise CampaignError(f"{src}: [variants] must be a table of tables")
    out = {}
    for name, spec in table.items():
        where = _where(src, "variants", name)
        if name in registry:
            raise CampaignError(f"{where}: a variant may not take a controller's own name")
        if not isinstance(spec, dict) or spec.get("controller") not in registry:
            raise CampaignError(f"{where}: expected a table with controller = one of "
                                f"{', '.join(registry)}")
        over = {k: (tuple(v) if isinstance(v, list) else v) for k, v in spec.items()
                if k != "controller"}
        out[name] = (spec["controller"], over)
    return out


def controller_of(camp: Campaign, sc, name: str):
    """Controller ``name`` of the campaign (a registered one, or a variant) on
    scenario ``sc``."""
    if name in camp.variants:
        base, over = camp.variants[name]
        return sc.controller(base, **over)
    return sc.controller(name)


def load_campaign(name_or_path: str | Path, *, samples: int | None = None,
                  seed: int | None = None) -> Campaign:
    """Load and validate a campaign (packaged name or TOML path); ``samples``
    and ``seed`` override the file's."""
    path = resolve(name_or_path)
    try:
        doc = read_toml(path)
    except ScenarioError as exc:
        raise CampaignError(str(exc).replace("no such scenario file", "no such campaign file")
                            .replace("not a scenario file", "not a campaign file")) from None
    src = str(path)
    text = path.read_text(encoding="utf-8")
    for section in doc:
        if section not in ("campaign", "vary", "success", "variants"):
            raise CampaignError(f"{src}: unknown section [{show(section)[1:-1]}]; expected "
                                "[campaign], [vary], [success], [variants]")
    head = doc.get("campaign")
    if not isinstance(head, dict):
        raise CampaignError(f"{src}: expected a [campaign] table")
    for k in head:
        if k not in CAMPAIGN_KEYS:
            raise CampaignError(f"{_where(src, 'campaign', k)}: unknown key; expected one of "
                                f"{', '.join(CAMPAIGN_KEYS)}")
    for k in ("scenario", "controllers"):
        if k not in head:
            raise CampaignError(f"{_where(src, 'campaign', k)}: missing")
    for k in ("name", "description", "scenario"):
        if k in head and not isinstance(head[k], str):
            raise CampaignError(f"{_where(src, 'campaign', k)}: expected a string, got "
                                f"{show(head[k])}")

    from spacearm.controllers import CONTROLLERS, canonical
    from spacearm.scenarios import SCENARIOS

    variants = _variants(doc.get("variants", {}), src, CONTROLLERS)
    ctrls = head["controllers"]
    if isinstance(ctrls, str):
        ctrls = [ctrls]
    if not isinstance(ctrls, list) or not ctrls or not all(isinstance(c, str) for c in ctrls):
        raise CampaignError(f"{_where(src, 'campaign', 'controllers')}: expected a list of "
                            f"controller names ({', '.join(CONTROLLERS)})")
    ctrls = [canonical(c) for c in ctrls]   # "CTC" as the summaries print it
    for c in ctrls:
        if c not in CONTROLLERS and c not in variants and c != "damping":
            raise CampaignError(f"{_where(src, 'campaign', 'controllers')}: expected names "
                                f"from {', '.join([*CONTROLLERS, *variants])}, got {show(c)}")
    if len(set(ctrls)) != len(ctrls):
        raise CampaignError(f"{_where(src, 'campaign', 'controllers')}: a name is repeated")
    n_samples = samples if samples is not None else _int(
        head.get("samples", 100), _where(src, "campaign", "samples"), 1, MAX_SAMPLES)
    n_seed = seed if seed is not None else _int(head.get("seed", 0),
                                                _where(src, "campaign", "seed"), 0, MAX_SEED)
    chunk = (_int(head["chunk"], _where(src, "campaign", "chunk"), 1, 100_000)
             if "chunk" in head else None)

    # the scenario: packaged name, or a path relative to the campaign file
    scen = head["scenario"]
    if scen in SCENARIOS:
        spath = SCENARIOS[scen]
    else:
        spath = Path(scen) if Path(scen).is_absolute() else path.parent / scen
    where = _where(src, "campaign", "scenario")
    try:
        if not spath.is_file():
            raise CampaignError(f"{where}: {show(scen)} is neither a packaged scenario "
                                f"({', '.join(SCENARIOS)}) nor a file ({spath})")
        raw = read_toml(spath)
    except (OSError, ValueError) as exc:
        if isinstance(exc, CampaignError):
            raise
        raise CampaignError(f"{where}: {exc}") from None
    sc_table = raw.get("scenario")
    kind = sc_table.get("kind", "tracking") if isinstance(sc_table, dict) else "tracking"
    if kind not in ("tracking", "capture", "capture-3d"):
        raise CampaignError(f"{where}: {spath}: [scenario] kind: expected tracking, "
                            f"capture or capture-3d, got {show(kind)}")
    if kind == "capture-3d":   # its controllers: the 3-D capture's laws (mission.laws3d)
        from spacearm.mission import laws3d

        for c in ctrls:
            if c not in (laws3d.DEFAULT, *laws3d.LAWS):
                raise CampaignError(f"{_where(src, 'campaign', 'controllers')}: expected "
                                    f"names from {', '.join((laws3d.DEFAULT, *laws3d.LAWS))} "
                                    f"for a capture-3d scenario, got {show(c)}")
    elif "damping" in ctrls:
        raise CampaignError(f"{_where(src, 'campaign', 'controllers')}: damping is the "
                            "capture-3d scenarios' own law; expected names from "
                            f"{', '.join([*CONTROLLERS, *variants])}")
    try:
        schema, base, n = _schema_and_base(kind, raw, str(spath))
    except ScenarioError as exc:
        raise CampaignError(f"{where}: {exc}") from None

    vary = doc.get("vary", {})
    if not isinstance(vary, dict):
        raise CampaignError(f"{src}: [vary] must be a table")
    params = []
    for key, spec in vary.items():
        f = _lookup(schema, key)
        if not isinstance(f, Field) and not (isinstance(spec, dict) and spec.get("dist") ==
                                             "fixed" and f is not None):
            what = "a table, not a key" if isinstance(f, dict) else "not a key"
            raise CampaignError(f"{_where(src, 'vary', key)}: {what} of the {kind} scenario "
                                f"{spath.name} (dotted: section.key, e.g. plant.mass_scale)")
        params.append(_param(key, spec, f, _lookup(base, key), kind, src, n))
    metrics = metric_columns(kind, n)
    bounds = _bounds(doc.get("success", {}), PER_JOINT[kind] + SCALAR[kind], n, src)
    digest = hashlib.sha256(path.read_bytes() + b"\0" + spath.read_bytes()).hexdigest()
    camp = Campaign(
        name=head.get("name", path.stem), description=head.get("description", ""),
        source=src, text=text, digest=digest, kind=kind, scenario_source=str(spath),
        scenario_raw=raw, controllers=tuple(ctrls), samples=n_samples, seed=n_seed,
        chunk=chunk, params=tuple(params), bounds=bounds, metrics=metrics, n_joints=n,
        variants={k: v for k, v in variants.items() if k in ctrls})
    if camp.variants and kind != "tracking":
        raise CampaignError(f"{src}: [variants]: only a tracking campaign takes variants")
    # sample 0 through the scenario's own validation: a fixed value or a drawn
    # one the schema refuses fails here, before anything runs or is written
    try:
        built = build(camp, 0)
    except ScenarioError as exc:
        raise CampaignError(f"{src}: [vary] (sample 0): {exc}") from None
    for name in camp.variants:   # a variant's overrides through the controller's checks
        try:
            controller_of(camp, built, name)
        except SpacearmError as exc:
            raise CampaignError(f"{_where(src, 'variants', name)}: {exc}") from None
    camp.info = _timing(camp, built)
    return camp


def _timing(camp: Campaign, sc) -> dict:
    """The shared timing of every run (for the budget and the report)."""
    if camp.kind == "capture":
        return {"dt": sc.dt, "sample_time": sc.sample_time, "t_capture": sc.t_capture,
                "t_stow": sc.stow_duration + sc.hold}
    if camp.kind == "capture-3d":
        s = sc.settings
        return {"dt": s["dt"], "approach_step": s["approach_step"], "t_capture": sc.t_capture,
                "grasp_lead": s["grasp_lead"], "hold": s["hold"],
                "lock_after": sc.detumble["lock_after"], "step": sc.detumble["step"]}
    return {"dt": sc.dt, "sample_time": sc.sample_time, "t_final": sc.t_final,
            "log_every": sc.log_every}


__all__ = ["CAMPAIGNS", "Bound", "Campaign", "CampaignError", "Param", "load_campaign",
           "metric_columns", "resolve", "set_key"]
