"""Physical parameters of the arm and of the spacecraft base.

Parameters are immutable and validated when built: a negative mass fails at
construction, naming the field.  ``to_vector`` packs them into the flat
parameter vector that every compiled function takes (layout
:data:`spacearm.models.derivation.PARAM_NAMES`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from spacearm.models._generated import PARAM_NAMES
from spacearm.validation import check_pair, check_positive, check_real

N_PARAMS = len(PARAM_NAMES)
PARAM_INDEX = {name: i for i, name in enumerate(PARAM_NAMES)}


@dataclass(frozen=True)
class ArmParams:
    """Two-link planar arm.

    Parameters
    ----------
    m : (float, float)
        Link masses [kg].
    l : (float, float)
        Link lengths, joint to joint (link 2: joint to end effector) [m].
    lc : (float, float)
        Distance from each link's proximal joint to its centre of mass, along
        the link [m].
    I : (float, float)
        Inertia of each link about its centre of mass, about z [kg m^2].
    g : float
        Gravity along -y [m/s^2] (fixed base only; 0 in orbit).
    lc_perp : (float, float)
        Offset of each centre of mass perpendicular to the link [m]
        (default 0; non-zero once a payload is attached off-axis).

    The default is the classic two-link arm of Lewis, Abdallah & Dawson
    (point masses of 1 kg at the link ends, 1 m links, g = 9.8).
    """

    m: tuple[float, float] = (1.0, 1.0)
    l: tuple[float, float] = (1.0, 1.0)
    lc: tuple[float, float] = (1.0, 1.0)
    I: tuple[float, float] = (0.0, 0.0)  # noqa: E741
    g: float = 9.8
    lc_perp: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        object.__setattr__(self, "m", check_pair("m", self.m, positive=True))
        object.__setattr__(self, "l", check_pair("l", self.l, positive=True))
        object.__setattr__(self, "lc", check_pair("lc", self.lc))
        object.__setattr__(self, "I", check_pair("I", self.I, nonnegative=True))
        object.__setattr__(self, "lc_perp", check_pair("lc_perp", self.lc_perp))
        object.__setattr__(self, "g", check_real("g", self.g))

    def with_payload(self, payload: Payload) -> ArmParams:
        """Link 2 rigidly joined to ``payload`` (a capture), as one body."""
        m2, lc2, lcy2, I2 = self.m[1], self.lc[1], self.lc_perp[1], self.I[1]
        # payload centre of mass in the link-2 frame, from joint 2
        px = self.l[1] + payload.offset[0]
        py = payload.offset[1]
        mt = m2 + payload.m
        cx = (m2 * lc2 + payload.m * px) / mt
        cy = (m2 * lcy2 + payload.m * py) / mt
        It = (I2 + m2 * ((lc2 - cx) ** 2 + (lcy2 - cy) ** 2)
              + payload.I + payload.m * ((px - cx) ** 2 + (py - cy) ** 2))
        return replace(self, m=(self.m[0], mt), lc=(self.lc[0], cx),
                       lc_perp=(self.lc_perp[0], cy), I=(self.I[0], It))

    def scaled(self, mass: tuple[float, float] = (1.0, 1.0)) -> ArmParams:
        """Same arm with link masses and inertias scaled per link (uncertainty)."""
        f = check_pair("mass scale", mass, positive=True)
        return replace(self, m=(self.m[0] * f[0], self.m[1] * f[1]),
                       I=(self.I[0] * f[0], self.I[1] * f[1]))


@dataclass(frozen=True)
class BaseParams:
    """Planar spacecraft base.

    Parameters
    ----------
    m : float
        Base mass [kg].
    I : float
        Base inertia about its centre of mass [kg m^2].
    mount : (float, float)
        Joint 1 in the base frame, relative to the base's centre of mass [m].
    """

    m: float = 100.0
    I: float = 20.0  # noqa: E741
    mount: tuple[float, float] = (0.5, 0.0)

    def __post_init__(self) -> None:
        object.__setattr__(self, "m", check_positive("m", self.m))
        object.__setattr__(self, "I", check_positive("I", self.I))
        object.__setattr__(self, "mount", check_pair("mount", self.mount))


@dataclass(frozen=True)
class Payload:
    """A rigid body grasped by the end effector.

    ``offset`` is its centre of mass relative to the end effector, in the
    link-2 frame [m]; ``I`` its inertia about its own centre of mass.
    """

    m: float
    I: float = 0.0  # noqa: E741
    offset: tuple[float, float] = field(default=(0.0, 0.0))

    def __post_init__(self) -> None:
        if not (math.isfinite(self.m) and self.m >= 0):
            raise ValueError(f"m: expected a finite mass >= 0, got {self.m!r}")
        object.__setattr__(self, "I", check_real("I", self.I))
        if self.I < 0:
            raise ValueError(f"I: expected an inertia >= 0, got {self.I!r}")
        object.__setattr__(self, "offset", check_pair("offset", self.offset))


def to_vector(arm: ArmParams, base: BaseParams | None = None) -> np.ndarray:
    """Pack parameters into the compiled functions' vector."""
    p = np.zeros(N_PARAMS)
    p[PARAM_INDEX["m1"]], p[PARAM_INDEX["m2"]] = arm.m
    p[PARAM_INDEX["l1"]], p[PARAM_INDEX["l2"]] = arm.l
    p[PARAM_INDEX["lc1"]], p[PARAM_INDEX["lc2"]] = arm.lc
    p[PARAM_INDEX["lcy1"]], p[PARAM_INDEX["lcy2"]] = arm.lc_perp
    p[PARAM_INDEX["I1"]], p[PARAM_INDEX["I2"]] = arm.I
    p[PARAM_INDEX["g"]] = arm.g
    if base is not None:
        p[PARAM_INDEX["m0"]] = base.m
        p[PARAM_INDEX["I0"]] = base.I
        p[PARAM_INDEX["bx"]], p[PARAM_INDEX["by"]] = base.mount
    return p
