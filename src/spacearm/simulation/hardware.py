"""What stands between the controller and the plant: sensor, actuator, limits.

Per-joint fields take one number for every joint or a sequence of one number
per joint; the length is checked against the plant when a run is packed
(``vector(n)``), with the field named.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from spacearm.layout import Layout
from spacearm.validation import SpacearmError, check_joints, per_joint

SENSOR = Layout("sensor", head=(("delay", 1), ("seed", 1)), joint=("noise_q", "noise_qd"))
ACTUATOR = Layout("actuator", head=(("fail", 1),), joint=("effectiveness", "tau_max"))
LIMITS = Layout("limits", head=(("bound", 1),), joint=("lower", "upper"))


@dataclass(frozen=True)
class Sensor:
    """Joint encoders: Gaussian noise and a delay of whole control samples."""

    noise_q: float | tuple[float, ...] = 0.0    # std [rad]
    noise_qd: float | tuple[float, ...] = 0.0   # std [rad/s]
    delay: int = 0                                     # [samples]
    seed: int = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "noise_q", check_joints("noise_q", self.noise_q,
                                                         nonnegative=True))
        object.__setattr__(self, "noise_qd", check_joints("noise_qd", self.noise_qd,
                                                          nonnegative=True))
        if isinstance(self.delay, bool) or not isinstance(self.delay, (int, np.integer)) \
                or not 0 <= self.delay <= 10_000:
            raise SpacearmError(f"delay: expected a whole number of samples in [0, 10000], "
                                f"got {self.delay!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) \
                or not 0 <= self.seed < 2**31:
            raise SpacearmError(f"seed: expected an integer in [0, 2^31), got {self.seed!r}")

    def vector(self, n: int = 2) -> np.ndarray:
        return SENSOR.pack(n, delay=self.delay, seed=self.seed, noise_q=self.noise_q,
                           noise_qd=self.noise_qd)


@dataclass(frozen=True)
class Actuator:
    """Joint drives: loss of effectiveness, then the torque limit ``tau_max``.

    ``on_limit="saturate"`` clips a command beyond the limit;
    ``on_limit="fail"`` stops the run there, naming the joint and the time.
    """

    effectiveness: float | tuple[float, ...] = 1.0     # [-], 1 = healthy
    tau_max: float | tuple[float, ...] = math.inf      # [N m]
    on_limit: str = "saturate"

    def __post_init__(self) -> None:
        eff = check_joints("effectiveness", self.effectiveness, nonnegative=True)
        if max(np.atleast_1d(eff)) > 1.0:
            raise SpacearmError(f"effectiveness: expected values in [0, 1], got {eff!r}")
        object.__setattr__(self, "effectiveness", eff)
        object.__setattr__(self, "tau_max", check_joints("tau_max", self.tau_max, positive=True,
                                                         allow_inf=True))
        if self.on_limit not in ("saturate", "fail"):
            raise SpacearmError(
                f"on_limit: expected 'saturate' or 'fail', got {self.on_limit!r}")

    def limit(self, joint: int, n: int) -> float:
        return float(per_joint("tau_max", self.tau_max, n)[joint])

    def vector(self, n: int = 2) -> np.ndarray:
        return ACTUATOR.pack(n, fail=float(self.on_limit == "fail"),
                             effectiveness=self.effectiveness, tau_max=self.tau_max)


@dataclass(frozen=True)
class JointLimits:
    """The joints' safe region [rad]; leaving it stops the run."""

    lower: float | tuple[float, ...] = -math.inf
    upper: float | tuple[float, ...] = math.inf

    def __post_init__(self) -> None:
        def norm(v):
            a = np.asarray(v, float)
            return float(a) if a.ndim == 0 else tuple(float(x) for x in a.ravel())

        lo, hi = norm(self.lower), norm(self.upper)
        n = max(np.size(lo), np.size(hi))
        lo_a = np.broadcast_to(np.asarray(lo, float), (n,)) if np.size(lo) in (1, n) else None
        hi_a = np.broadcast_to(np.asarray(hi, float), (n,)) if np.size(hi) in (1, n) else None
        if lo_a is None or hi_a is None or np.any(np.isnan(lo_a)) or np.any(np.isnan(hi_a)) \
                or np.any(lo_a >= hi_a):
            raise SpacearmError(f"lower/upper: expected lower < upper per joint, got {lo}, {hi}")
        object.__setattr__(self, "lower", lo)
        object.__setattr__(self, "upper", hi)

    def bounds(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        return per_joint("lower", self.lower, n), per_joint("upper", self.upper, n)

    def vector(self, n: int, bound: float) -> np.ndarray:
        return LIMITS.pack(n, bound=bound, lower=self.lower, upper=self.upper)

    def margin(self, q: np.ndarray) -> np.ndarray:
        """Smallest distance to a limit per joint along a path q (N, n) [rad]."""
        q = np.asarray(q, float)
        lo, hi = self.bounds(q.shape[-1])
        return np.minimum(q - lo, hi - q).min(axis=0)
