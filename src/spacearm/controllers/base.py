"""What every controller shares: the contract with the compiled kernel.

A controller is a frozen dataclass with a compiled step function.  The
kernel sees it as:

* ``step``: the compiled step function (class attribute), called once per
  control sample;
* ``params_vector(n)``: its gains for n joints, packed by a :class:`Layout`;
* ``initial_state(n)``: its explicit state (one unused zero for static laws).
  A controller that adapts (NSMCTC) updates this state once per control
  sample; the simulator returns the final state in ``SimResult.controller_state``;
* ``work_size(n)``: the scratch its step needs;

plus the joint-space model it holds of the plant (``model``: a
``FixedBaseArm``, ``FreeFloatingArm`` or ``Robot``) and its sample period
``sample_time`` [s], over which its torque is held (zero-order hold).

Every step function has the signature
``step(cp, cs, model, mt, mp, mw, t, y, r, cw, tau, log)``:

* ``y`` the measured joints ``(q (n), qd (n))``; ``r`` the reference
  ``(q_d (n), qd_d (n), qdd_d (n))``;
* ``model, mt, mp, mw``: the model's code, topology, parameters and scratch,
  for :func:`spacearm.models.compiled.model_torque`;
* writes ``tau`` (n,) and ``log``: the internals worth plotting in the
  per-joint blocks of :data:`LOG` (NaN where a law has no such quantity);
  ``cw`` is its own scratch.  A step allocates nothing (no ``np.zeros``,
  no array results): the kernel's sample loop is compiled without
  reference counting (:mod:`spacearm._jit`), and numba refuses an
  allocation there at compile time.

Controllers are registered by name in :mod:`spacearm.controllers.registry`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from spacearm._jit import jit
from spacearm.layout import Layout
from spacearm.validation import SpacearmError, check_joints, check_positive, per_joint

# switching functions f(s) of the sliding terms (paper eq. 17 uses sin)
SWITCHING = {"sign": 0, "sat": 1, "tanh": 2, "sin": 3}

LOG = Layout("log", joint=("s", "kp", "kd", "lam1", "lam2", "tau_nn", "w", "tau_sw"))
LOG_HEAD, L_S, L_KP, L_KD, L_LAM1, L_LAM2, L_TAU_NN, L_W, L_TAU_SW = LOG.constants()
LOG_STEMS = {"lam1": "lam1_", "lam2": "lam2_"}
LOG_DOC = {
    "s": "sliding variable",
    "kp": "proportional gain (adapted by NSMCTC)",
    "kd": "derivative gain",
    "lam1": "sliding-surface weight on e (Lambda1)",
    "lam2": "sliding-surface weight on e' (Lambda2)",
    "tau_nn": "NSMCTC network torque",
    "w": "NSMCTC adaptive CTC weight W-hat",
    "tau_sw": "robust sliding torque -alpha f(s) - A s",
}


def log_names(n: int) -> tuple[str, ...]:
    """Names of the logged internals for n joints: ``s1 .. sn``, ``kp1`` ...,
    ``lam1_1`` ...; per-joint blocks in the order of :data:`LOG`."""
    return LOG.names(n, LOG_STEMS)


LOG_NAMES = log_names(2)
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
            f"model: expected FixedBaseArm, FreeFloatingArm or Robot, "
            f"got {type(model).__name__}") from None


def switching_code(name: str) -> int:
    if name not in SWITCHING:
        raise SpacearmError(
            f"switching: expected one of {', '.join(SWITCHING)}, got {name!r}")
    return SWITCHING[name]


GAIN_MAX = 1e7  # no physical loop needs more; beyond, torques overflow what a plot can show


def gains(name: str, value, *, positive: bool = False) -> float | tuple[float, ...]:
    """Validate a per-joint gain: one number (broadcast to every joint) or one
    per joint; >= 0 by default, at most ``GAIN_MAX``."""
    v = check_joints(name, value, positive=positive, nonnegative=not positive)
    if max(abs(x) for x in np.atleast_1d(v)) > GAIN_MAX:
        raise SpacearmError(f"{name}: expected values <= {GAIN_MAX:g}, got {v!r}")
    return v


@dataclass(frozen=True)
class Controller:
    """Base of every controller: model and sample period, validated.

    Subclasses set ``step`` (their compiled step function), ``PARAMS`` (the
    :class:`Layout` of their parameters), and define ``params_vector``; the
    per-joint gains they declare in ``JOINT_FIELDS`` are checked against the
    number of joints when a run is packed.
    """

    model: object
    sample_time: float = 1e-3

    step: ClassVar = None
    JOINT_FIELDS: ClassVar[tuple[str, ...]] = ()

    def __post_init__(self) -> None:
        model_code_and_vector(self.model)
        object.__setattr__(self, "sample_time",
                           check_positive("sample_time", self.sample_time))
        n = self.n_joints
        for name in self.JOINT_FIELDS:
            per_joint(name, getattr(self, name), n)

    @property
    def n_joints(self) -> int:
        return int(getattr(self.model, "n_joints", 2))

    @property
    def code(self) -> int:
        from spacearm.controllers.registry import code_of
        return code_of(type(self))

    def params_vector(self) -> np.ndarray:
        raise NotImplementedError

    def initial_state(self) -> np.ndarray:
        return np.zeros(1)

    def work_size(self) -> int:
        """Scratch floats the step function uses (per run)."""
        return 8 * self.n_joints

    def joint_values(self, name: str) -> np.ndarray:
        """A per-joint field as n values."""
        return per_joint(name, getattr(self, name), self.n_joints)

    @property
    def name(self) -> str:
        return type(self).__name__.lower()


PD_PARAMS = Layout("pd", joint=("kp", "kd"))
PD_HEAD, PD_KP, PD_KD = PD_PARAMS.constants()


@dataclass(frozen=True)
class PDGains(Controller):
    """A controller whose parameters are a proportional and a derivative gain
    per joint (PD, CTC): shared validation and packing."""

    kp: float | tuple[float, ...] = 100.0
    kd: float | tuple[float, ...] = 20.0

    JOINT_FIELDS = ("kp", "kd")

    def __post_init__(self) -> None:
        object.__setattr__(self, "kp", gains("kp", self.kp))
        object.__setattr__(self, "kd", gains("kd", self.kd))
        super().__post_init__()

    def params_vector(self) -> np.ndarray:
        return PD_PARAMS.pack(self.n_joints, kp=self.kp, kd=self.kd)
