"""Scenarios: an experiment as a TOML file, validated on load.

Packaged scenarios live in ``scenarios/data/NAME.toml`` (``SCENARIOS``); a
user copies one, edits it and passes its path.  Angles in scenario files are
in degrees (keys ending ``_deg``); everything else is SI.

>>> sc = load_scenario("paper")
>>> result = run(sc, controller="nsmctc")
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from spacearm import units
from spacearm.controllers import CONTROLLERS, SWITCHING, Controller, canonical
from spacearm.controllers.nsmctc import ETA_UNITS, NETWORKS, VARIANTS
from spacearm.disturbances import SineDisturbance
from spacearm.models import ArmParams, BaseParams, FixedBaseArm, FreeFloatingArm, Robot
from spacearm.scenarios.schema import (
    Field,
    ScenarioError,
    check_timing,
    dump_toml,
    read_toml,
    require_scenario_table,
    show,
    validate,
)
from spacearm.scenarios.sections import (
    ACTUATOR,
    ARM,
    BASE,
    DISTURBANCE,
    GRAVITY,
    LIMITS,
    PLANT,
    POS,
    ROBOT,
    SENSOR,
    header,
    true_arm,
)
from spacearm.simulation import Actuator, JointLimits, Sensor, SimResult, simulate
from spacearm.simulation.kernel import likely_next
from spacearm.trajectories import TRAJECTORIES, Trajectory
from spacearm.trajectories.base import si as si_value
from spacearm.validation import SpacearmError

DATA = Path(__file__).parent / "data"
SCENARIOS = {p.stem: p for p in sorted(DATA.glob("*.toml"))}


# the string fields of the controllers that take one of a few names
_STR_CHOICES = {"switching": SWITCHING, "variant": VARIANTS, "net": NETWORKS,
                "eta_unit": ETA_UNITS}


def _controller_fields(cls: type[Controller]) -> dict[str, Field]:
    """Schema of a controller's table, read off its dataclass fields."""
    out = {}
    per_joint = set(cls.JOINT_FIELDS)
    arrays = getattr(cls, "JOINT_ARRAYS", {})
    for f in dataclasses.fields(cls):
        if f.name in ("model", "sample_time"):
            continue
        if f.name in per_joint:       # one value per joint (one number: all joints)
            out[f.name] = Field("joints")
            continue
        if f.name in arrays:          # m values per joint, joint-major
            out[f.name] = Field("floats", per_joint=arrays[f.name])
            continue
        d = f.default if f.default is not dataclasses.MISSING else f.default_factory()
        if f.name in _STR_CHOICES:    # a named choice (switching function, reading...)
            out[f.name] = Field("str", choices=tuple(_STR_CHOICES[f.name]))
        elif d is None:  # an optional number (e.g. NSMCTC's slope_max)
            out[f.name] = Field("float", lo=0.0, lo_open=True)
        elif isinstance(d, bool):
            out[f.name] = Field("bool")
        elif isinstance(d, str):
            out[f.name] = Field("str")
        elif isinstance(d, (int, float)):
            out[f.name] = Field("float")
        elif isinstance(d, tuple) and len(d) == 2:
            out[f.name] = Field("pair")
        elif isinstance(d, tuple):
            out[f.name] = Field("floats", size=len(d))
    out.update(getattr(cls, "SCHEMA", {}))   # what the class declares itself
    return out


TRACKING_SCHEMA: dict[str, dict[str, Any]] = {
    "scenario": {
        **header("tracking"),
        "t_final": Field("float", 20.0, **POS, hi=3600.0),
        "dt": Field("float", 1e-3, **POS, hi=1.0, doc="RK4 step [s]"),
        "sample_time": Field("float", 1e-3, **POS, hi=1.0, doc="control period [s]"),
        "trajectory": Field("str", "sine", choices=tuple(TRAJECTORIES)),
        "initial_q": Field("joints", doc="initial joint positions [rad or m per joint type] "
                                         "(instead of initial_q_deg)"),
        "initial_q_deg": Field("joints", doc="initial joint angles (at the reference's "
                                             "rate); default: as start says"),
        "start": Field("str", choices=("reference", "rest"),
                       doc="without initial_q_deg: 'reference' (the joints on the reference "
                           "at t = 0, at its rate; the default of a scenario file) or 'rest' "
                           "(every joint at q = 0, at rest: simulate's default)"),
        "log_every": Field("int", 1, lo=1, hi=100000),
    },
    "robot": ROBOT,  # any arm from a URDF, instead of [arm] (and [base])
    "arm": {**ARM, "g": GRAVITY},  # the controllers' nominal model of the links
    "plant": {  # the true plant, relative to the nominal arm
        "model": Field("str", "fixed", choices=("fixed", "free-floating")),
        **PLANT,
    },
    "base": BASE,
    "disturbance": DISTURBANCE,
    "sensor": SENSOR,
    "actuator": ACTUATOR,
    "limits": {   # the shared section and, for prismatic joints, its SI twins
        **LIMITS,
        "lower": Field("joints", allow_inf=True,
                       doc="[rad or m per joint type] (instead of lower_deg)"),
        "upper": Field("joints", allow_inf=True,
                       doc="[rad or m per joint type] (instead of upper_deg)"),
    },
    # one table per registered trajectory type (spacearm.trajectories.TRAJECTORIES)
    "trajectory": {name: kind.table for name, kind in TRAJECTORIES.items()},
    "controllers": {name: _controller_fields(cls) for name, cls in CONTROLLERS.items()},
    "metrics": {
        "band": Field("float", 1e-3, **POS, doc="convergence band [rad]"),
        "hf_cutoff": Field("float", 50.0, **POS, doc="chattering cut-off [Hz]"),
        "noise_q": Field("float", 1e-4, lo=0.0, hi=1.0,
                         doc="encoder noise std of spacearm reproduce's noisy runs "
                             "(Figs. 6-7, the noise claim) [rad]"),
        "noise_qd": Field("float", 1e-3, lo=0.0, hi=100.0,
                          doc="rate noise std of those runs [rad/s]"),
    },
}


def make_controller(doc: dict, source: str, name: str, default_model, sample_time: float,
                    **overrides) -> Controller:
    """Controller ``name`` built from a scenario's ``[controllers.NAME]`` table
    (any override, ``model`` included, taking precedence); a bad value names
    the file and the table."""
    name = canonical(name)
    if name not in CONTROLLERS:
        raise SpacearmError(
            f"controller: expected one of {', '.join(CONTROLLERS)}, got {name!r}")
    params = {"model": default_model, "sample_time": sample_time,
              **doc["controllers"].get(name, {}), **overrides}
    try:
        return CONTROLLERS[name](**params)
    except SpacearmError as exc:
        raise ScenarioError(f"{source}: [controllers.{name}] {exc}") from None


@dataclass
class Scenario:
    """A loaded, validated scenario and the objects it builds."""

    name: str
    source: str
    doc: dict
    plant: object
    model: object
    t_final: float
    dt: float
    sample_time: float
    trajectory: str
    disturbance: SineDisturbance
    sensor: Sensor
    actuator: Actuator
    limits: JointLimits
    bound: float
    log_every: int
    initial_q: tuple[float, ...] | None
    metrics: dict = field(default_factory=dict)
    start: str = "reference"    # without initial_q: "reference" or "rest"

    def reference(self, name: str | None = None) -> Trajectory:
        """The scenario's reference, or another of its trajectory tables (a
        registered trajectory type: ``spacearm.trajectories.TRAJECTORIES``)."""
        name = name or self.trajectory
        if name not in TRAJECTORIES:
            raise ScenarioError(f"trajectory: expected one of {', '.join(TRAJECTORIES)}, "
                                f"got {name!r}")
        try:
            return TRAJECTORIES[name].build(self.doc["trajectory"][name])
        except ScenarioError:
            raise
        except SpacearmError as exc:
            raise ScenarioError(f"{self.source}: [trajectory.{name}] {exc}") from None

    def controller(self, name: str, *, trajectory: str | None = None,
                   **overrides) -> Controller:
        """The named controller with the scenario's gains (and any overrides).

        On a ``[robot]`` scenario without a ``[controllers.NAME]`` table the
        gains are fitted to the robot (:mod:`spacearm.controllers.defaults`,
        along ``trajectory``: default the scenario's); with one, its keys and
        the class defaults (the paper's numbers) for the rest, as on the
        paper's arm.  ``overrides`` win over both."""
        fitted = self.fitted(name, trajectory)
        extra = {} if fitted is None else {k: v for k, v in fitted.gains.items()
                                           if k not in overrides}
        return make_controller(self.doc, self.source, name, self.model, self.sample_time,
                               **extra, **overrides)

    def declared_codes(self) -> tuple[int, ...]:
        """The registry codes of the laws this scenario gives a
        ``[controllers.NAME]`` table of gains, in its order: the ones a user
        compares on it (:func:`run` compiles their steps ahead,
        :func:`spacearm.simulation.kernel.likely_next`)."""
        from spacearm.controllers import registry

        tables = self.doc.get("controllers") or {}
        return tuple(registry.code_of(CONTROLLERS[canonical(name)])
                     for name, table in tables.items() if table and canonical(name) in CONTROLLERS)

    def fitted(self, name: str, trajectory: str | None = None):
        """The gains :mod:`spacearm.controllers.defaults` fits to this
        scenario's robot for controller ``name`` (a ``Fitted``), or None: the
        paper's arm (no ``[robot]`` table), gains given in a
        ``[controllers.NAME]`` table, or a law with no rule."""
        from spacearm.controllers import defaults

        name = canonical(name)
        cls = CONTROLLERS.get(name)
        if ("robot" not in self.doc or cls is None or not defaults.fits(cls)
                or self.doc["controllers"].get(name)):
            return None
        return defaults.for_scenario(self, cls, trajectory)

    def gains_note(self, name: str, ctrl: Controller, trajectory: str | None = None) -> str:
        """Which gains ``ctrl`` ran with and where each came from: one line."""
        from spacearm.controllers import defaults

        name = canonical(name)
        given = self.doc["controllers"].get(name, {})
        fitted = self.fitted(name, trajectory)
        keys = [k for k in (fitted.gains if fitted else {})] or list(defaults.PAPER_KEYS.get(
            name, ()))
        keys += [k for k in given if k not in keys]

        def show(v):
            v = np.atleast_1d(np.asarray(v, float)) if not isinstance(v, (str, bool)) else v
            if isinstance(v, np.ndarray):
                return f"{v[0]:.4g}" if np.all(v == v[0]) else "[" + ", ".join(
                    f"{x:.4g}" for x in v) + "]"
            return repr(v)

        def origin(k):
            return "given" if k in given else ("fitted" if fitted and k in fitted.gains
                                               else "class")

        where = {"given": f"[controllers.{name}] of {self.source}",
                 "fitted": fitted.describe() if fitted else "",
                 "class": "the class defaults (the paper's 2-link numbers, "
                          f"spacearm.controllers.{type(ctrl).__name__})"}
        parts = [", ".join(f"{k} = {show(getattr(ctrl, k))}" for k in keys if origin(k) == o)
                 + f": {where[o]}" for o in where if any(origin(k) == o for k in keys)]
        return f"{name.upper()} gains " + "; ".join(parts)

    def initial_state(self, reference: Trajectory) -> np.ndarray:
        """The plant's state at t = 0: ``[scenario] initial_q_deg`` at the
        reference's rate; else, as ``[scenario] start`` says, on the reference
        (its position and rate at t = 0) or at rest at q = 0.  A floating base
        at the origin, at zero momentum."""
        n = self.plant.n_joints
        q, qd, _ = reference.evaluate([0.0])
        q, qd = (np.broadcast_to(a[0], (n,)) if a.shape[1] == 1 else a[0] for a in (q, qd))
        if self.initial_q is not None:
            return self.plant.start_state(np.radians(self.initial_q), qd)
        if self.start == "rest":
            return self.plant.start_state(np.zeros(n))
        return self.plant.start_state(q, qd)

    def to_toml(self, header: str = "") -> str:
        return dump_toml(self.doc, header)

    def check_start(self, trajectory: str | None = None) -> None:
        """Without ``[scenario] initial_q_deg`` a run starts on the reference: the
        reference's start must lie inside the safe region (else ScenarioError
        naming the file and the keys, before any run)."""
        if self.initial_q is not None:
            return
        kinds = self.joint_kinds()
        keys = self.limit_keys()
        if self.start == "rest":
            for j in range(self.plant.n_joints):
                lo, hi = self.limits.lower[j], self.limits.upper[j]
                if not lo <= 0.0 <= hi:
                    raise ScenarioError(
                        f"{self.source}: [scenario] start = 'rest' puts joint {j + 1} at "
                        f"q = 0, outside its safe region ({keys}: "
                        f"{units.interval(lo, hi, kinds[j])}); set [scenario] "
                        "initial_q_deg or start = 'reference'")
            return
        name = trajectory or self.trajectory
        q0 = self.reference(name).evaluate([0.0])[0][0]
        for j in range(q0.size):
            lo, hi = self.limits.lower[j], self.limits.upper[j]
            if not lo <= q0[j] <= hi:
                raise ScenarioError(
                    f"{self.source}: [trajectory.{name}] starts at q{j + 1} = "
                    f"{units.position(q0[j], kinds[j], digits=6)}, outside the safe region of "
                    f"joint {j + 1} ({keys}: {units.interval(lo, hi, kinds[j])}); set "
                    "[scenario] initial_q_deg or the limits")

    def joint_kinds(self) -> tuple[str, ...]:
        """The type of each joint of the plant (``revolute``, ``prismatic``)."""
        return units.joint_kinds(self.plant, self.plant.n_joints)

    def limit_keys(self) -> str:
        """The ``[limits]`` keys of the safe region (``lower_deg, upper_deg``, or
        the SI ``lower, upper`` on a robot with a prismatic joint)."""
        return ("[limits] lower, upper" if "lower" in self.doc["limits"]
                else "[limits] lower_deg, upper_deg")


    def check_limits(self, trajectory: str | None = None, t_final: float | None = None,
                     keys: str | None = None, points: int = 2001) -> None:
        """Before any run: the reference stays inside every joint's safe region,
        under the URDF's velocity limits, and the torque the controllers' model
        needs along it (M qdd + C qd + G; H*, C* on a floating base) under the
        actuator's ``tau_max``; else a ScenarioError naming the joint, the time
        and the keys (``keys``: what set the reference; default its table).
        Checked at ``points`` times over [0, t_final] and at the end (the
        model's torque at 201 of them)."""
        name = trajectory or self.trajectory
        keys = keys or f"[trajectory.{name}]"
        T = self.t_final if t_final is None else t_final
        t = np.linspace(0.0, T, points)
        q, qd, qdd = self.reference(name).evaluate(t)
        n = self.plant.n_joints
        if q.shape[1] == 1 and n > 1:
            q, qd, qdd = (np.repeat(a, n, axis=1) for a in (q, qd, qdd))
        tree = self.plant.tree
        names = self.plant.joint_names
        ju = units.joint_units(self.plant, n)

        def pos(j: int, v: float) -> str:
            return units.position(v, ju[j].kind)

        def where(j: int) -> str:
            return f"joint {j + 1} ({names[j]})"

        lo, hi = self.limits.bounds(n)
        lim_keys = self.limit_keys() + (" (default: the URDF's <limit lower upper>)"
                                        if self.doc.get("robot") else "")
        for j in range(n):
            bad = np.nonzero((q[:, j] < lo[j]) | (q[:, j] > hi[j]))[0]
            if bad.size:
                k = bad[0]
                raise ScenarioError(
                    f"{self.source}: {keys}: the reference of {where(j)} reaches "
                    f"{pos(j, q[k, j])} at t = {t[k]:.4g} s, outside its safe region "
                    f"[{pos(j, lo[j])}, {pos(j, hi[j])}] ({lim_keys})")
        vmax = np.asarray(tree.velocity, float)
        for j in range(n):
            bad = np.nonzero(np.abs(qd[:, j]) > vmax[j] * (1 + 1e-9))[0]
            if bad.size:
                k = bad[0]
                unit = ju[j].rate
                raise ScenarioError(
                    f"{self.source}: {keys}: the reference of {where(j)} moves at "
                    f"{abs(qd[k, j]):.4g} {unit} at t = {t[k]:.4g} s, beyond its velocity "
                    f"limit {vmax[j]:g} {unit} (the URDF's <limit velocity>)")
        tmax = np.array([self.actuator.limit(j, n) for j in range(n)])
        if not np.all(np.isinf(tmax)):
            rows = np.unique(np.linspace(0, points - 1, min(points, 201)).astype(int))
            for k in rows:
                tau = self.model.model_torque(q[k], qd[k], qdd[k])
                over = np.nonzero(np.abs(tau) > tmax * (1 + 1e-9))[0]
                if over.size:
                    j = int(over[0])
                    unit = ju[j].effort
                    raise ScenarioError(
                        f"{self.source}: {keys}: the reference of {where(j)} needs "
                        f"{abs(tau[j]):.4g} {unit} at t = {t[k]:.4g} s (the controllers' "
                        f"model), beyond its effort limit {tmax[j]:g} {unit} ([actuator] "
                        f"tau_max{' (default: the URDF effort)' if self.doc.get('robot') else ''}"
                        "); "
                        "change the reference or raise the limit")


def _resolve(name_or_path: str | Path) -> Path:
    p = Path(name_or_path)
    if str(name_or_path) in SCENARIOS:
        return SCENARIOS[str(name_or_path)]
    try:
        if p.suffix == ".toml" or p.exists():
            return p
    except (OSError, ValueError) as exc:  # a name too long, a NUL byte
        why = getattr(exc, "strerror", None) or exc
        raise ScenarioError(f"scenario: {show(str(name_or_path))}: cannot use ({why})") from None
    raise ScenarioError(
        f"scenario: {show(str(name_or_path))} is neither a packaged scenario "
        f"({', '.join(SCENARIOS)}) nor a .toml file")


def load_document(name_or_path: str | Path) -> tuple[Path, dict]:
    """Path and raw TOML document of a scenario (packaged name or file)."""
    path = _resolve(name_or_path)
    return path, read_toml(path)


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Load and validate a tracking scenario (packaged name or TOML path)."""
    path, raw = load_document(name_or_path)
    kind = require_scenario_table(raw, str(path)).get("kind", "tracking")
    if kind != "tracking":
        raise ScenarioError(f"{path}: [scenario] kind is {kind!r}; this command takes a "
                            "tracking scenario (use 'spacearm mission' for capture scenarios)")
    return build_scenario(raw, str(path))


def _robot(raw: dict, source: str, schema: dict | None = None) -> Robot | None:
    """The nominal robot of a scenario's ``[robot]`` table (None without one);
    a URDF path is relative to the scenario file.  ``schema``: the table's
    (default: the tracking scenarios')."""
    if "robot" not in raw:
        return None
    rob = validate({"robot": raw["robot"]}, {"robot": schema or ROBOT}, source)["robot"]
    for section, why in (("arm", "the links come from the robot's URDF"),
                         ("base", "the base comes from the robot's URDF and [robot] base")):
        if section in raw:
            raise ScenarioError(f"{source}: [{section}]: not used with [robot] ({why})")
    if isinstance(raw.get("plant"), dict) and "model" in raw["plant"]:
        raise ScenarioError(f"{source}: [plant] model: not used with [robot]; "
                            "set [robot] base (fixed, planar or free)")
    if ("urdf" in rob) == ("packaged" in rob):
        raise ScenarioError(f"{source}: [robot]: expected exactly one of urdf (a file) and "
                            "packaged (a name)")
    base = None if rob["base"] == "file" else rob["base"]
    try:
        if "packaged" in rob:
            return Robot.packaged(rob["packaged"], base, rob["gravity"])
        path = Path(rob["urdf"]).expanduser()
        if not path.is_absolute():
            path = Path(source).parent / path
        if path.suffix.lower() in (".xml", ".mjcf"):
            if rob["mimic"] != "independent":
                raise SpacearmError("mimic: applies to URDF files only")
            return Robot.from_mjcf(path, base, rob["gravity"])
        return Robot.from_urdf(path, base, rob["gravity"], mimic=rob["mimic"])
    except SpacearmError as exc:
        key = "packaged" if "packaged" in rob else "urdf"
        raise ScenarioError(f"{source}: [robot] {key}: {exc}") from None


class DegreesOnPrismatic(ScenarioError):
    """A ``KEY_deg`` value given for a prismatic joint (degrees apply to revolute
    joints only); ``table``, ``key`` and ``joint`` (0-based) say where, so that
    the command line can name its own option."""

    def __init__(self, message: str, table: str, key: str, joint: int, name: str):
        super().__init__(message)
        self.table, self.key, self.joint, self.joint_name = table, key, joint, name


def _twins(fields: dict) -> list[tuple[str, str]]:
    """(``KEY_deg``, ``KEY``) of a table: a per-joint key in degrees and its SI
    twin (rad or m per joint type)."""
    return [(k, k[:-4]) for k in fields if k.endswith("_deg") and k[:-4] in fields]


def resolve_units(raw: dict, doc: dict, robot: Robot | None, source: str) -> None:
    """Each table's per-joint keys in the units of the joints' types.

    A key in degrees (``[trajectory.setpoint] q_deg``, ``[limits] lower_deg``)
    and its SI twin (``q``, ``lower``: rad or m per joint) are one value: a
    file gives at most one.  Degrees apply to revolute joints only: on a
    robot with a prismatic joint a ``_deg`` key is an error naming the joint
    (:class:`DegreesOnPrismatic`), and the defaults of the ``_deg`` keys go
    to its revolute joints (in radians) while a prismatic joint's reference
    defaults to 0 m.  ``doc`` keeps exactly one of each pair: the SI key when
    it was given or the robot has a prismatic joint, else the degrees."""
    from spacearm import units

    n = 2 if robot is None else robot.n_joints
    kinds = units.joint_kinds(robot, n)
    names = robot.joint_names if robot is not None else tuple(f"q{j + 1}" for j in range(n))
    prismatic = [j for j, k in enumerate(kinds) if k == "prismatic"]
    raw_traj = raw.get("trajectory") if isinstance(raw.get("trajectory"), dict) else {}
    tables = [("limits", raw.get("limits"), doc["limits"], TRACKING_SCHEMA["limits"], False),
              ("scenario", raw.get("scenario"), doc["scenario"], TRACKING_SCHEMA["scenario"],
               False)]
    tables += [(f"trajectory.{name}", raw_traj.get(name), doc["trajectory"][name],
                kind.table, True) for name, kind in TRAJECTORIES.items()]
    for where, given, table, fields, reference in tables:
        given = given if isinstance(given, dict) else {}
        for deg, si in _twins(fields):
            if deg in given and si in given:
                raise ScenarioError(f"{source}: [{where}] {deg}, {si}: give one (degrees, for "
                                    f"revolute joints, or SI: rad or m per joint type)")
            if si in given:
                table.pop(deg, None)
                continue
            if deg in given:
                if prismatic:
                    j = prismatic[0]
                    raise DegreesOnPrismatic(
                        f"{source}: [{where}] {deg}: joint {j + 1} ({names[j]}) is prismatic "
                        f"and degrees apply to revolute joints only; give [{where}] {si} "
                        "(SI per joint: rad for revolute, m for prismatic joints)",
                        where, deg, j, names[j])
                continue
            if not prismatic or deg not in table:
                continue
            value = np.radians(np.asarray(table.pop(deg), dtype=float))
            if reference:   # a prismatic joint's reference: 0 m unless given
                value[..., prismatic] = 0.0
            table[si] = (tuple(float(v) for v in value) if value.ndim == 1
                         else tuple(tuple(float(v) for v in row) for row in value))


def _robot_defaults(raw: dict, doc: dict, robot: Robot) -> None:
    """The URDF's joint limits (position, effort) where the scenario sets none
    (in degrees; in SI, ``lower``/``upper``, on a robot with a prismatic joint)."""
    from spacearm import units

    lower, upper = robot.joint_limits
    given = {s: raw.get(s) if isinstance(raw.get(s), dict) else {} for s in ("limits", "actuator")}
    si = units.any_prismatic(robot, robot.n_joints)
    for key, value in (("lower", lower), ("upper", upper)):
        if key in given["limits"] or f"{key}_deg" in given["limits"]:
            continue
        if si:
            doc["limits"].pop(f"{key}_deg", None)
            doc["limits"][key] = tuple(float(v) for v in value)
        else:
            doc["limits"][f"{key}_deg"] = tuple(float(v) for v in np.degrees(value))
    if "tau_max" not in given["actuator"]:
        doc["actuator"]["tau_max"] = tuple(float(v) for v in robot.effort)


def build_scenario(raw: dict, source: str) -> Scenario:
    """Validate a parsed tracking document and build its objects."""
    require_scenario_table(raw, source)
    # controllers and trajectory types registered since import have a table too
    TRACKING_SCHEMA["controllers"] = {n: _controller_fields(c) for n, c in CONTROLLERS.items()}
    TRACKING_SCHEMA["trajectory"] = {name: kind.table for name, kind in TRAJECTORIES.items()}
    TRACKING_SCHEMA["scenario"]["trajectory"] = dataclasses.replace(
        TRACKING_SCHEMA["scenario"]["trajectory"], choices=tuple(TRAJECTORIES))
    robot = _robot(raw, source)
    n = 2 if robot is None else robot.n_joints
    doc = validate(raw, TRACKING_SCHEMA, source, n)
    sc, arm, plant, base = doc["scenario"], doc["arm"], doc["plant"], doc["base"]
    if "name" not in sc:
        sc["name"] = Path(source).stem

    def built(section: str, make):
        """``make()``; a parameter class's error names the file and the table."""
        try:
            return make()
        except ScenarioError:
            raise
        except SpacearmError as exc:
            raise ScenarioError(f"{source}: {section} {exc}") from None

    if robot is None:
        del doc["robot"]
        nominal = built("[arm]", lambda: ArmParams(m=arm["m"], l=arm["l"], lc=arm["lc"],
                                                   I=arm["I"], g=arm["g"]))
        real = built("[plant]", lambda: true_arm(nominal, plant))
        if plant["model"] == "fixed":
            plant_model = FixedBaseArm(real)
            model = FixedBaseArm(nominal)
        else:
            bp = built("[base]", lambda: BaseParams(m=base["m"], I=base["I"],
                                                    mount=base["mount"]))
            plant_model = FreeFloatingArm(dataclasses.replace(real, g=0.0), bp)
            nominal0 = dataclasses.replace(nominal, g=0.0)
            model = (FreeFloatingArm(nominal0, bp) if plant["controller_model"] == "gim"
                     else FixedBaseArm(nominal0))
    else:
        for section in ("arm", "base"):
            del doc[section]
        del plant["model"]
        if "urdf" in doc["robot"]:  # absolute, so that the document travels
            doc["robot"]["urdf"] = str(Path(robot.source).resolve())
        resolve_units(raw, doc, robot, source)
        _robot_defaults(raw, doc, robot)
        plant_model = built("[plant]", lambda: robot.scaled(plant["mass_scale"],
                                                            plant["inertia_scale"]))
        model = (robot.fixed_base_model() if robot.n_base and
                 plant["controller_model"] == "fixed" else robot)
    dist = built("[disturbance]", lambda: SineDisturbance(**doc["disturbance"]))
    sensor = built("[sensor]", lambda: Sensor(**doc["sensor"]))
    actuator = built("[actuator]", lambda: Actuator(**doc["actuator"]))
    if robot is None:
        resolve_units(raw, doc, None, source)
    lim = doc["limits"]
    lim_keys = "[limits] lower, upper:" if "lower" in lim else "[limits] lower_deg, upper_deg:"
    limits = built(lim_keys, lambda: JointLimits(lower=tuple(si_value(lim, "lower")),
                                                 upper=tuple(si_value(lim, "upper"))))
    key = "initial_q" if "initial_q" in sc else "initial_q_deg"
    q0 = sc.get(key)
    if q0 is not None and "start" in sc:
        raise ScenarioError(f"{source}: [scenario] start: not with {key} (which is "
                            "the start)")
    kinds = units.joint_kinds(plant_model, n)
    for j in range(n if q0 is not None else 0):
        if key == "initial_q":   # SI: rad or m
            lo, hi, v = limits.lower[j], limits.upper[j], q0[j]
            shown = units.interval(lo, hi, kinds[j], deg=False)
        else:
            lo, hi = ((lim["lower_deg"][j], lim["upper_deg"][j]) if "lower_deg" in lim
                      else (np.degrees(limits.lower[j]), np.degrees(limits.upper[j])))
            v, shown = q0[j], f"{lo:g} to {hi:g} deg"
        if not lo <= v <= hi:
            raise ScenarioError(
                f"{source}: [scenario] {key}[{j}]: expected inside the safe region of "
                f"joint {j + 1} ([limits] {shown}), got {v:g}")
    if key == "initial_q" and q0 is not None:   # the Scenario holds the start in degrees
        q0 = tuple(float(v) for v in np.degrees(q0))
    check_timing(source, sc["dt"], sc["sample_time"], {"[scenario] t_final": sc["t_final"]})
    scenario = Scenario(
        name=sc["name"], source=source, doc=doc, plant=plant_model, model=model,
        t_final=sc["t_final"], dt=sc["dt"], sample_time=sc["sample_time"],
        trajectory=sc["trajectory"], disturbance=dist, sensor=sensor, actuator=actuator,
        limits=limits, bound=lim["bound"], log_every=sc["log_every"],
        initial_q=q0, metrics=doc["metrics"],
        start=sc.get("start", "reference"))
    # build every controller and reference once, so that a bad value fails at load
    for name in CONTROLLERS:
        scenario.controller(name)
    for name in TRAJECTORIES:
        scenario.reference(name)
        check_reference(scenario.reference(name), sc["t_final"], source,
                        f"[trajectory.{name}] {', '.join(TRACKING_SCHEMA['trajectory'][name])}")
    return scenario


def check_reference(reference: Trajectory, t_final: float, source: str, keys: str,
                    n: int = 2001) -> None:
    """A reference that overflows (an amplitude or a rate too large for a float,
    a period or a segment too short) fails at load, naming the trajectory's keys,
    instead of as a numpy warning and a diverged run."""
    t = np.linspace(0.0, t_final, n)
    with np.errstate(all="raise"):
        try:
            values = reference.evaluate(t)
            finite = all(np.all(np.isfinite(v)) for v in values)
        except (FloatingPointError, OverflowError, ValueError):
            finite = False
    if not finite:
        raise ScenarioError(f"{source}: {keys}: the reference (angles, rates or "
                            f"accelerations) overflows over [0, {t_final:g}] s")


def _prepared(scenario, controller, trajectory, t_final, options):
    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    ctrl = sc.controller(controller) if isinstance(controller, str) else controller
    start = options.pop("start", None)
    if start is not None:   # the caller's start, over the scenario's
        if start not in ("reference", "rest"):
            raise SpacearmError(f"start: expected reference or rest, got {start!r}")
        if options.get("x0") is not None:
            raise SpacearmError("start: not with x0 (x0 is the start state)")
        sc = dataclasses.replace(sc, start=start, initial_q=None)
    if options.get("x0") is None:
        sc.check_start(trajectory)
    ref = sc.reference(trajectory)
    kw = dict(disturbance=sc.disturbance, sensor=sc.sensor, actuator=sc.actuator,
              limits=sc.limits, bound=sc.bound, log_every=sc.log_every,
              x0=sc.initial_state(ref))
    kw.update(options)
    return sc, ctrl, ref, sc.t_final if t_final is None else t_final, kw


def _reference_error(sc: Scenario, trajectory: str | None,
                     exc: SpacearmError) -> ScenarioError | None:
    """A reference that overflows, as an error naming the trajectory's keys."""
    if not str(exc).startswith("reference:"):
        return None
    name = trajectory or sc.trajectory
    keys = ", ".join(TRACKING_SCHEMA["trajectory"][name])
    return ScenarioError(f"{sc.source}: [trajectory.{name}] {keys}: the reference is not "
                         "finite over the run (it overflows)")


def run(scenario: Scenario | str | Path, controller: str | Controller = "nsmctc", *,
        trajectory: str | None = None, t_final: float | None = None, **options) -> SimResult:
    """Simulate one controller on a scenario.

    Parameters
    ----------
    scenario : Scenario, or a packaged name or TOML path
    controller : name in ``CONTROLLERS`` (gains from the scenario) or a Controller
    trajectory : ``sine``, ``poly`` or ``setpoint`` (default: the scenario's)
    t_final : duration [s] (default: the scenario's)
    options : passed on to :func:`spacearm.simulate`
    """
    sc, ctrl, ref, t_final, kw = _prepared(scenario, controller, trajectory, t_final, options)
    try:
        with np.errstate(all="ignore"), likely_next(sc.declared_codes()):
            return simulate(sc.plant, ctrl, ref, t_final, sc.dt, **kw)
    except SpacearmError as exc:
        err = _reference_error(sc, trajectory, exc)
        if err is None:
            raise
        raise err from None


def run_windows(scenario: Scenario | str | Path, controller: str | Controller = "nsmctc", *,
                trajectory: str | None = None, t_final: float | None = None,
                window: int = 100_000, **options) -> Iterator[SimResult]:
    """:func:`run` in consecutive windows of about ``window`` control samples
    (:func:`spacearm.simulation.simulate_windows`: the same run, bit for bit)."""
    from spacearm.simulation.simulate import simulate_windows

    sc, ctrl, ref, t_final, kw = _prepared(scenario, controller, trajectory, t_final, options)
    windows = simulate_windows(sc.plant, ctrl, ref, t_final, sc.dt, window=window, **kw)
    while True:
        try:
            with np.errstate(all="ignore"):
                w = next(windows, None)
        except SpacearmError as exc:
            err = _reference_error(sc, trajectory, exc)
            if err is None:
                raise
            raise err from None
        if w is None:
            return
        yield w


__all__ = ["SCENARIOS", "TRACKING_SCHEMA", "Field", "Scenario", "ScenarioError",
           "build_scenario", "check_reference", "load_document", "load_scenario",
           "make_controller", "run", "run_windows",
           "validate"]
