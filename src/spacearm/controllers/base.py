"""What every controller shares: the contract with the compiled kernel.

A controller is a frozen dataclass with a compiled step function.  The
kernel sees it as:

* ``step``: the compiled step function (class attribute), called once per
  control sample;
* ``LOG``: the quantities it logs, declared once with their units and
  meaning (:func:`logged`); the kernel logs them beside the state, and
  ``SimResult.internals``, the CSV files and the plots read their names and
  units from this declaration;
* ``params_vector()``: its gains for n joints, packed by a :class:`Layout`;
* ``initial_state()``: its explicit state (one unused zero for static laws).
  A controller that adapts (NSMCTC) updates this state once per control
  sample; the simulator returns the final state in ``SimResult.controller_state``;
* ``work_size()``: the scratch its step needs;

plus the joint-space model it holds of the plant (``model``: a
:class:`~spacearm.models.Robot`) and its sample period ``sample_time`` [s],
over which its torque is held (zero-order hold).

Every step function has the signature ``step(c, model, t, y, r, tau)``:

* ``c`` its arrays, a :class:`ControllerArrays`: ``c.params``, ``c.state``,
  ``c.work`` (its scratch) and ``c.log`` (the row of its ``LOG`` for this
  sample, NaN until written);
* ``model`` the joint-space model's bundle (its backend's), for
  :func:`spacearm.models.backends.model_torque` ``(model, q, qd, a, vr, out)``
  = ``M a + C(q, qd) vr + G``;
* ``t`` the sample time [s]; ``y`` the measured joints ``(q (n), qd (n))``;
  ``r`` the reference ``(q_d (n), qd_d (n), qdd_d (n))``;
* writes ``tau`` (n,).  A step allocates nothing (no ``np.zeros``, no array
  results): the kernel's sample loop is compiled without reference counting
  (:mod:`spacearm._jit`), and numba refuses an allocation there at compile
  time.

Controllers are registered by name in :mod:`spacearm.controllers.registry`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar, NamedTuple

import numpy as np

from spacearm._jit import jit
from spacearm.controllers.registry import code_of
from spacearm.layout import Layout
from spacearm.validation import SpacearmError, check_joints, check_positive, per_joint

# switching functions f(s) of the sliding terms (paper eq. 17 uses sin)
SWITCHING = {"sign": 0, "sat": 1, "tanh": 2, "sin": 3}


class ControllerArrays(NamedTuple):
    """A controller's arrays in compiled code, for one run."""

    params: np.ndarray   # params_vector(): its gains (its PARAMS layout)
    state: np.ndarray    # initial_state(), updated in place once per sample
    work: np.ndarray     # work_size() floats of scratch
    log: np.ndarray      # this sample's logged quantities (its LOG layout)


def logged(name: str, **quantities: tuple[str, str]) -> Layout:
    """A controller's logged quantities, one value per joint each: ``name=(unit,
    meaning)``.  Logged as ``name1 .. namen`` (``lam1_1 ..`` for a name that
    ends in a digit)."""
    return Layout(f"{name} log", joint=tuple(quantities),
                  units=tuple((k, u) for k, (u, _) in quantities.items()),
                  docs=tuple((k, d) for k, (_, d) in quantities.items()))


def log_names(layout: Layout, n: int) -> tuple[str, ...]:
    """The names of a controller's logged quantities for n joints: per-joint
    blocks in the order of its ``LOG`` (``s1 .. sn``, ``kp1`` ..., ``lam1_1`` ...)."""
    stems = {f: f + "_" for f in layout.joint if f[-1:].isdigit()}
    return layout.names(n, stems)


def split_log_name(layout: Layout, name: str) -> tuple[str, int | None]:
    """``kp1`` -> (``kp``, 1); ``lam1_2`` -> (``lam1``, 2): the quantity and its
    joint (1-based) of a logged name."""
    for f in layout.joint:
        stem = f + "_" if f[-1:].isdigit() else f
        if name.startswith(stem) and name[len(stem):].isdigit():
            return f, int(name[len(stem):])
    return name, None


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
    LOG: ClassVar[Layout] = logged("controller")
    JOINT_FIELDS: ClassVar[tuple[str, ...]] = ()

    def __post_init__(self) -> None:
        from spacearm.models.robot import check_plant

        check_plant(self.model, "model")
        object.__setattr__(self, "sample_time",
                           check_positive("sample_time", self.sample_time))
        n = self.n_joints
        for name in self.JOINT_FIELDS:
            per_joint(name, getattr(self, name), n)

    @property
    def n_joints(self) -> int:
        from spacearm.models.robot import check_plant

        return int(check_plant(self.model, "model").n_joints)

    def log_names(self) -> tuple[str, ...]:
        """The names of its logged quantities (``SimResult.internals``)."""
        return log_names(self.LOG, self.n_joints)

    @property
    def code(self) -> int:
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


# kp_kd: Kp/Kd (0 where Kd is 0), the logged sliding variable's slope,
# divided once when packed rather than at every sample
PD_PARAMS = Layout("pd", joint=("kp", "kd", "kp_kd"))
PD_HEAD, PD_KP, PD_KD, PD_KP_KD = PD_PARAMS.constants()
# what PD and CTC log: the error dynamics' sliding variable and their gains
PD_LOG = logged("pd", s=("rad/s", "sliding variable e' + (Kp/Kd) e"),
                kp=("1/s²", "proportional gain"), kd=("1/s", "derivative gain"))
PD_LOG_HEAD, PL_S, PL_KP, PL_KD = PD_LOG.constants()


@jit(inline="always")
def pd_errors(c, y, r, n, i):
    """(e, e', Kp, Kd) of joint i for the laws with PD gains (PD, CTC), and
    their log: the sliding variable e' + (Kp/Kd) e and the gains."""
    e = y[i] - r[i]                     # eq. (4)
    ed = y[n + i] - r[n + i]            # eq. (5)
    kp = c.params[PD_HEAD + PD_KP * n + i]
    kd = c.params[PD_HEAD + PD_KD * n + i]
    c.log[PD_LOG_HEAD + PL_S * n + i] = (ed + c.params[PD_HEAD + PD_KP_KD * n + i] * e
                                         if kd > 0.0 else ed)
    c.log[PD_LOG_HEAD + PL_KP * n + i] = kp
    c.log[PD_LOG_HEAD + PL_KD * n + i] = kd
    return e, ed, kp, kd


@dataclass(frozen=True)
class PDGains(Controller):
    """A controller whose parameters are a proportional and a derivative gain
    per joint (PD, CTC): shared validation and packing."""

    kp: float | tuple[float, ...] = 100.0
    kd: float | tuple[float, ...] = 20.0

    LOG = PD_LOG
    JOINT_FIELDS = ("kp", "kd")

    def __post_init__(self) -> None:
        object.__setattr__(self, "kp", gains("kp", self.kp))
        object.__setattr__(self, "kd", gains("kd", self.kd))
        super().__post_init__()

    def params_vector(self) -> np.ndarray:
        n = self.n_joints
        kp, kd = per_joint("kp", self.kp, n), per_joint("kd", self.kd, n)
        ratio = np.divide(kp, kd, out=np.zeros(n), where=kd > 0.0)
        return PD_PARAMS.pack(n, kp=kp, kd=kd, kp_kd=ratio)
