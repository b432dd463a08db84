"""The servicer's pose sensor: the target's position and attitude, measured
relative to the servicer, at a rate, with noise, latency and dropouts.

A camera or lidar pose-tracking pipeline gives, at each sample ``t_k = k /
rate_hz``, the pose of the target's body frame in the sensor frame:

    y_p = R_s^T (o(t_k) - p_s(t_k)) + n_p,        n_p ~ N(0, noise_pos^2 I)
    y_R = R_s^T R(t_k) Exp(n_th),                 n_th ~ N(0, noise_att^2 I)

where ``o = c - R com`` is the target body frame's origin, ``R`` its
attitude, and ``(p_s, R_s)`` the sensor's pose in the world: the servicer's
pose composed with the sensor's mount on it.  The attitude noise is a
rotation vector in the target's body frame (a right perturbation).  A sample
is lost with probability ``dropout`` (independent draws), and one that is
kept arrives ``latency`` seconds after its time stamp.

The servicer's own pose is taken as known exactly at each stamp (its own
navigation; idealised), so the estimator works in the world frame.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from scipy.spatial.transform import Rotation

from spacearm.fields import Field
from spacearm.mission.target import Target, TargetError, _vec
from spacearm.validation import SpacearmError

# a servicer pose in the world at time t: (position (3,), Rotation body -> world)
ServicerPose = Callable[[float], tuple[np.ndarray, Rotation]]


def fixed_pose(position=(0.0, 0.0, 0.0), quat=(0.0, 0.0, 0.0, 1.0)) -> ServicerPose:
    """A servicer at rest in the world."""
    p = np.asarray(position, float)
    R = Rotation.from_quat(quat)
    return lambda t: (p, R)


class Measurements(NamedTuple):
    """The samples a sensor delivered (dropouts removed), in arrival order.

    stamp, arrival (n,) [s]; position (n, 3) [m] and quat (n, 4) (target body
    -> sensor, (x, y, z, w)) in the sensor frame; sensor_position (n, 3),
    sensor_quat (n, 4) the sensor's pose in the world at the stamp (known);
    and the truth at the stamp: com (n, 3), quat_true (n, 4), rate_true (n, 3).
    """

    stamp: np.ndarray
    arrival: np.ndarray
    position: np.ndarray
    quat: np.ndarray
    sensor_position: np.ndarray
    sensor_quat: np.ndarray
    com: np.ndarray
    quat_true: np.ndarray
    rate_true: np.ndarray

    def world(self, k: int) -> tuple[np.ndarray, Rotation]:
        """Sample k in the world frame: the body origin [m] and attitude."""
        Rs = Rotation.from_quat(self.sensor_quat[k])
        return (self.sensor_position[k] + Rs.apply(self.position[k]),
                Rs * Rotation.from_quat(self.quat[k]))


@dataclass(frozen=True, eq=False)
class PoseSensor:
    """A pose sensor on the servicer (see the module's docstring).

    Parameters
    ----------
    rate_hz : float
        Samples per second.
    noise_pos : float
        Standard deviation of each position component [m].
    noise_att : float
        Standard deviation of each attitude-error component [rad].
    latency : float
        Time from a sample's stamp to its arrival [s].
    dropout : float
        Probability that a sample is lost, in [0, 1).
    seed : int
        Of the noise and dropout draws.
    mount_position : (3,)
        The sensor's origin in the servicer's body frame [m].
    mount_rotation : (3, 3)
        The sensor's axes in the servicer's body frame.
    """

    rate_hz: float = 10.0
    noise_pos: float = 0.01
    noise_att: float = math.radians(0.5)
    latency: float = 0.0
    dropout: float = 0.0
    seed: int = 0
    mount_position: np.ndarray = field(default_factory=lambda: np.zeros(3))
    mount_rotation: np.ndarray = field(default_factory=lambda: np.eye(3))

    def __post_init__(self) -> None:
        checks = (("rate_hz", 0.0, 1e4, True), ("noise_pos", 0.0, 1e3, False),
                  ("noise_att", 0.0, math.pi, False), ("latency", 0.0, 60.0, False),
                  ("dropout", 0.0, 1.0, False))
        for key, lo, hi, open_lo in checks:
            v = getattr(self, key)
            ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) \
                and (v > lo if open_lo else v >= lo) and (v < hi if key == "dropout" else v <= hi)
            if not ok:
                raise SpacearmError(f"{key}: expected a number in {'(' if open_lo else '['}"
                                    f"{lo:g}, {hi:g}{')' if key == 'dropout' else ']'}, "
                                    f"got {v!r}")
            object.__setattr__(self, key, float(v))
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise SpacearmError(f"seed: expected a whole number >= 0, got {self.seed!r}")
        try:
            object.__setattr__(self, "mount_position", _vec("mount_position",
                                                            self.mount_position))
        except TargetError as exc:
            raise SpacearmError(str(exc)) from None
        R = np.asarray(self.mount_rotation, float)
        if R.shape != (3, 3) or not np.allclose(R.T @ R, np.eye(3), atol=1e-9) \
                or np.linalg.det(R) < 0:
            raise SpacearmError("mount_rotation: expected a 3x3 rotation matrix")
        object.__setattr__(self, "mount_rotation", R)

    @property
    def period(self) -> float:
        return 1.0 / self.rate_hz

    def measure(self, target: Target, duration: float,
                servicer: ServicerPose | None = None, seed: int | None = None) -> Measurements:
        """The samples of ``target``'s true motion over [0, duration] [s] that
        arrive by ``duration``; ``seed`` overrides the sensor's."""
        servicer = servicer or fixed_pose()
        rng = np.random.default_rng(self.seed if seed is None else seed)
        n = int(math.floor(duration * self.rate_hz + 1e-9)) + 1
        t = np.arange(n) * self.period
        truth = target.propagate(t)
        keep = rng.random(n) >= self.dropout
        n_p = rng.normal(0.0, self.noise_pos, (n, 3))
        n_th = rng.normal(0.0, self.noise_att, (n, 3))
        keep &= t + self.latency <= duration + 1e-12
        mount = Rotation.from_matrix(self.mount_rotation)
        sp = np.empty((n, 3))
        sq = np.empty((n, 4))
        for k in range(n):
            pb, Rb = servicer(float(t[k]))
            sp[k] = np.asarray(pb, float) + Rb.apply(self.mount_position)
            sq[k] = (Rb * mount).as_quat()
        Rs = Rotation.from_quat(sq)
        Rt = Rotation.from_quat(truth.quat)
        origin = truth.com - Rt.apply(target.com)
        y_p = Rs.inv().apply(origin - sp) + n_p
        y_q = (Rs.inv() * Rt * Rotation.from_rotvec(n_th)).as_quat()
        idx = np.nonzero(keep)[0]
        return Measurements(t[idx], t[idx] + self.latency, y_p[idx], y_q[idx], sp[idx], sq[idx],
                            truth.com[idx], truth.quat[idx], truth.rate[idx])


POSE_SENSOR_FIELDS: dict[str, Field] = {
    "rate_hz": Field("float", 10.0, lo=0.0, lo_open=True, hi=1e4, doc="samples per second"),
    "noise_pos": Field("float", 0.01, lo=0.0, hi=1e3, doc="position noise, std per axis [m]"),
    "noise_att_deg": Field("float", 0.5, lo=0.0, hi=180.0,
                           doc="attitude noise, std per axis [deg]"),
    "latency": Field("float", 0.0, lo=0.0, hi=60.0, doc="stamp to arrival [s]"),
    "dropout": Field("float", 0.0, lo=0.0, hi=0.99, doc="probability a sample is lost"),
    "seed": Field("int", 0, lo=0, doc="of the noise and dropout draws"),
    "mount_position": Field("floats", (0.0, 0.0, 0.0), size=3, lo=-1e3, hi=1e3,
                            doc="sensor origin in the servicer's body frame [m]"),
    "mount_rpy_deg": Field("floats", (0.0, 0.0, 0.0), size=3, lo=-360.0, hi=360.0,
                           doc="sensor axes in the servicer's body frame [deg]"),
}


def pose_sensor_from_table(table: dict, source: str = "<scenario>") -> PoseSensor:
    """A :class:`PoseSensor` from a ``[pose_sensor]`` table (one-line errors
    naming the key)."""
    from spacearm.models.urdf import rpy_matrix
    from spacearm.scenarios.schema import ScenarioError, validate

    t = validate({"pose_sensor": table}, {"pose_sensor": POSE_SENSOR_FIELDS},
                 source)["pose_sensor"]
    try:
        return PoseSensor(t["rate_hz"], t["noise_pos"], math.radians(t["noise_att_deg"]),
                          t["latency"], t["dropout"], t["seed"], t["mount_position"],
                          rpy_matrix(*np.radians(t["mount_rpy_deg"])))
    except SpacearmError as exc:
        raise ScenarioError(f"{source}: [pose_sensor] {exc}") from None
