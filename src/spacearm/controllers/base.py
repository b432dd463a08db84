"""What every controller shares: the contract with the compiled kernel.

A controller is a frozen dataclass.  The kernel sees it as three things:

* ``code``: which compiled step function to call (``CTRL_*`` below);
* ``params_vector()``: its gains, packed in a float vector;
* ``initial_state()``: its explicit state (one unused zero for static laws).  A
  controller that adapts (NSMCTC) updates this state once per control sample;
  the simulator returns the final state in ``SimResult.controller_state``.

plus the joint-space model it holds of the plant (``model``: a
:class:`~spacearm.models.FixedBaseArm` or, for the generalized inertia matrix,
a :class:`~spacearm.models.FreeFloatingArm`) and its sample period
``sample_time`` [s], over which its torque is held (zero-order hold).

Each step function has the signature
``step(cp, cs, model, mp, t, y, r, work, M, C, G, tau, log)`` with ``y`` the
measured ``(q1, q2, qd1, qd2)``, ``r`` the reference
``(q1d, q2d, qd1d, qd2d, qdd1d, qdd2d)``, and writes ``tau`` (2,) and
``log`` (``LOG_SIZE``,): the internals worth plotting, NaN where a controller
has no such quantity.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from spacearm._jit import jit
from spacearm.validation import SpacearmError, check_pair, check_positive

CTRL_PD = 0
CTRL_CTC = 1
CTRL_SMC = 2
CTRL_NSMCTC = 3

# switching functions f(s) of the sliding terms (paper eq. 17 uses sin)
SWITCHING = {"sign": 0, "sat": 1, "tanh": 2, "sin": 3}

LOG_NAMES = (
    "s1", "s2",            # sliding variable per joint
    "kp1", "kp2",          # proportional gains (adapted by NSMCTC)
    "kd1", "kd2",          # derivative gains
    "lam1_1", "lam1_2",    # sliding-surface weight on e (Lambda1)
    "lam2_1", "lam2_2",    # sliding-surface weight on e' (Lambda2)
    "tau_nn1", "tau_nn2",  # NSMCTC network torque
    "w1", "w2",            # NSMCTC adaptive CTC weight W-hat
    "tau_sw1", "tau_sw2",  # robust sliding torque -alpha f(s) - A s
)
LOG_SIZE = len(LOG_NAMES)


@jit
def switch(kind, s, phi):
    """Switching function f(s): sign, saturation, tanh (width phi) or sin."""
    if kind == 0:
        return 1.0 if s > 0.0 else (-1.0 if s < 0.0 else 0.0)
    if kind == 1:
        v = s / phi
        return 1.0 if v > 1.0 else (-1.0 if v < -1.0 else v)
    if kind == 2:
        return math.tanh(s / phi)
    return math.sin(s)


def model_code_and_vector(model) -> tuple[int, np.ndarray]:
    """The kernel's view of a controller's model: (MODEL_* code, params)."""
    try:
        return model.joint_model_code, model.vector
    except AttributeError:
        raise SpacearmError(
            f"model: expected FixedBaseArm or FreeFloatingArm, got {type(model).__name__}"
        ) from None


def switching_code(name: str) -> int:
    if name not in SWITCHING:
        raise SpacearmError(
            f"switching: expected one of {', '.join(SWITCHING)}, got {name!r}")
    return SWITCHING[name]


@dataclass(frozen=True)
class Controller:
    """Base of every controller: model and sample period, validated."""

    model: object
    sample_time: float = 1e-3

    code = -1

    def __post_init__(self) -> None:
        model_code_and_vector(self.model)
        object.__setattr__(self, "sample_time",
                           check_positive("sample_time", self.sample_time))

    def params_vector(self) -> np.ndarray:
        raise NotImplementedError

    def initial_state(self) -> np.ndarray:
        return np.zeros(1)

    @property
    def name(self) -> str:
        return type(self).__name__.lower()


GAIN_MAX = 1e7  # no physical loop needs more; beyond, torques overflow what a plot can show


def gains(name: str, value, *, positive: bool = False) -> tuple[float, float]:
    """Validate a per-joint gain pair (scalars broadcast); >= 0 by default,
    at most ``GAIN_MAX``."""
    pair = check_pair(name, value, positive=positive, nonnegative=not positive)
    if max(abs(v) for v in pair) > GAIN_MAX:
        raise SpacearmError(f"{name}: expected values <= {GAIN_MAX:g}, got {pair!r}")
    return pair


@dataclass(frozen=True)
class PDGains(Controller):
    """A controller whose parameters are a proportional and a derivative gain
    per joint (PD, CTC): shared validation and packing."""

    kp: tuple[float, float] = (100.0, 100.0)
    kd: tuple[float, float] = (20.0, 20.0)

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "kp", gains("kp", self.kp))
        object.__setattr__(self, "kd", gains("kd", self.kd))

    def params_vector(self) -> np.ndarray:
        return np.array([*self.kp, *self.kd])
