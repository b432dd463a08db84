"""What stands between the controller and the plant: sensor, actuator, limits."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from spacearm.validation import SpacearmError, check_pair, check_positive


@dataclass(frozen=True)
class Sensor:
    """Joint encoders: Gaussian noise and a delay of whole control samples."""

    noise_q: tuple[float, float] = (0.0, 0.0)    # std [rad]
    noise_qd: tuple[float, float] = (0.0, 0.0)   # std [rad/s]
    delay: int = 0                               # [samples]
    seed: int = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "noise_q", check_pair("noise_q", self.noise_q, nonnegative=True))
        object.__setattr__(self, "noise_qd",
                           check_pair("noise_qd", self.noise_qd, nonnegative=True))
        if isinstance(self.delay, bool) or not isinstance(self.delay, (int, np.integer)) \
                or not 0 <= self.delay <= 10_000:
            raise SpacearmError(f"delay: expected a whole number of samples in [0, 10000], "
                                f"got {self.delay!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) \
                or not 0 <= self.seed < 2**31:
            raise SpacearmError(f"seed: expected an integer in [0, 2^31), got {self.seed!r}")

    def vector(self) -> np.ndarray:
        return np.array([*self.noise_q, *self.noise_qd, self.delay, self.seed], dtype=float)


@dataclass(frozen=True)
class Actuator:
    """Joint drives: loss of effectiveness, then the torque limit ``tau_max``.

    ``on_limit="saturate"`` clips a command beyond the limit;
    ``on_limit="fail"`` stops the run there, naming the joint and the time.
    """

    effectiveness: tuple[float, float] = (1.0, 1.0)     # [-], 1 = healthy
    tau_max: tuple[float, float] = (math.inf, math.inf)  # [N m]
    on_limit: str = "saturate"

    def __post_init__(self) -> None:
        eff = check_pair("effectiveness", self.effectiveness, nonnegative=True)
        if max(eff) > 1.0:
            raise SpacearmError(f"effectiveness: expected values in [0, 1], got {eff!r}")
        object.__setattr__(self, "effectiveness", eff)
        lim = []
        for i, v in enumerate(np.broadcast_to(np.asarray(self.tau_max, float), (2,))):
            lim.append(math.inf if v == math.inf else check_positive(f"tau_max[{i}]", v))
        object.__setattr__(self, "tau_max", tuple(lim))
        if self.on_limit not in ("saturate", "fail"):
            raise SpacearmError(
                f"on_limit: expected 'saturate' or 'fail', got {self.on_limit!r}")

    def vector(self) -> np.ndarray:
        return np.array([*self.effectiveness, *self.tau_max, float(self.on_limit == "fail")])


@dataclass(frozen=True)
class JointLimits:
    """The joints' safe region [rad]; leaving it stops the run."""

    lower: tuple[float, float] = (-math.inf, -math.inf)
    upper: tuple[float, float] = (math.inf, math.inf)

    def __post_init__(self) -> None:
        lo = tuple(float(v) for v in np.broadcast_to(np.asarray(self.lower, float), (2,)))
        hi = tuple(float(v) for v in np.broadcast_to(np.asarray(self.upper, float), (2,)))
        if any(math.isnan(v) for v in lo + hi) or any(a >= b for a, b in zip(lo, hi)):
            raise SpacearmError(f"lower/upper: expected lower < upper per joint, got {lo}, {hi}")
        object.__setattr__(self, "lower", lo)
        object.__setattr__(self, "upper", hi)

    def margin(self, q: np.ndarray) -> np.ndarray:
        """Smallest distance to a limit per joint along a path q (N, 2) [rad]."""
        q = np.asarray(q, float)
        return np.minimum(q - np.asarray(self.lower), np.asarray(self.upper) - q).min(axis=0)
