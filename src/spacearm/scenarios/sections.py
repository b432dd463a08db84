"""Schema sections shared by the tracking and the capture scenarios.

Each is a dict of :class:`~spacearm.scenarios.schema.Field` for one TOML
table; a scenario kind whose table genuinely differs extends or overrides
one (``{**SENSOR, "seed": Field(...)}``, :func:`with_defaults`).

The physical quantities have ranges a real manipulator stays far inside
(masses up to 1e6 kg, lengths up to 1 km, inertias up to 1e9 kg m^2,
|g| up to 1e3 m/s^2, disturbances up to 1e6 N m and rad/s), so that an
absurd but finite value fails at load, naming file and key, instead of
overflowing in the first control sample.
"""

from __future__ import annotations

import dataclasses
import math

from spacearm.models import ArmParams
from spacearm.models.bases import BASES
from spacearm.scenarios.schema import Field

INF = math.inf
POS = {"lo": 0.0, "lo_open": True}
NONNEG = {"lo": 0.0}

MAX_MASS = 1e6          # [kg]
MAX_LENGTH = 1e3        # [m]
MAX_INERTIA = 1e9       # [kg m^2]
MAX_GRAVITY = 1e3       # [m/s^2]
MAX_DISTURBANCE = 1e6   # [N m], [rad/s]

_MASS = {**POS, "hi": MAX_MASS}
_LENGTH = {**POS, "hi": MAX_LENGTH}
_OFFSET = {"lo": -MAX_LENGTH, "hi": MAX_LENGTH}
_INERTIA = {**NONNEG, "hi": MAX_INERTIA}


def with_defaults(section: dict[str, Field], **defaults) -> dict[str, Field]:
    """``section`` with other defaults for some keys (same kinds and ranges)."""
    unknown = set(defaults) - set(section)
    if unknown:
        raise KeyError(f"not in the section: {', '.join(sorted(unknown))}")
    return {k: (dataclasses.replace(f, default=defaults[k]) if k in defaults else f)
            for k, f in section.items()}


def header(kind: str) -> dict[str, Field]:
    """The identifying keys of a ``[scenario]`` table of one kind."""
    return {
        "kind": Field("str", kind, choices=(kind,)),
        "name": Field("str"),
        "description": Field("str", ""),
    }


# the links as the controllers know them (the capture chaser has no gravity)
ARM: dict[str, Field] = {
    "m": Field("pair", (1.0, 1.0), **_MASS),
    "l": Field("pair", (1.0, 1.0), **_LENGTH),
    "lc": Field("pair", (1.0, 1.0), **_OFFSET),
    "I": Field("pair", (0.0, 0.0), **_INERTIA),
}
GRAVITY = Field("float", 9.8, lo=-MAX_GRAVITY, hi=MAX_GRAVITY)

# the true links, relative to the nominal arm
PLANT: dict[str, Field] = {
    # the controllers' model of a free-floating plant: its generalized
    # inertia matrix (H*, exact at zero momentum), or the fixed-base arm
    # (base recoil ignored)
    "controller_model": Field("str", "gim", choices=("gim", "fixed")),
    "mass_scale": Field("joints", 1.0, **POS, hi=100.0),
    "inertia_scale": Field("joints", 1.0, **POS, hi=100.0),
}

def true_arm(nominal: ArmParams, plant: dict) -> ArmParams:
    """The true links of a validated ``[plant]`` table: the nominal arm with its
    masses scaled by ``mass_scale`` and its inertias by both scales."""
    return dataclasses.replace(
        nominal,
        m=tuple(a * b for a, b in zip(nominal.m, plant["mass_scale"])),
        I=tuple(a * b * c for a, b, c in zip(nominal.I, plant["mass_scale"],
                                              plant["inertia_scale"])))


# any arm from a URDF (instead of [arm]): a file relative to the scenario, or
# a packaged robot (spacearm.models.robots)
ROBOT: dict[str, Field] = {
    "urdf": Field("str", doc="URDF or MJCF (.xml) file, relative to the scenario file"),
    "packaged": Field("str", doc="a packaged robot's name"),
    "base": Field("str", "file", choices=("file", *BASES),
                  doc="default file: a packaged robot's intended base (free for the "
                      "servicers); for a file, what it says (a floating or planar root "
                      "joint, an MJCF free joint), else fixed"),
    "mimic": Field("str", "independent", choices=("independent", "couple"),
                   doc="URDF mimic joints: independent joints, or coupled to their parent"),
    "gravity": Field("floats", (0.0, 0.0, 0.0), size=3, lo=-MAX_GRAVITY, hi=MAX_GRAVITY),
}

BASE: dict[str, Field] = {
    "m": Field("float", 100.0, **_MASS),
    "I": Field("float", 20.0, lo=0.0, lo_open=True, hi=MAX_INERTIA),
    "mount": Field("pair", (0.5, 0.0), **_OFFSET),
}

# T_d = amplitude sin(omega t + phase) + bias
DISTURBANCE: dict[str, Field] = {
    "amplitude": Field("joints", 0.0, lo=-MAX_DISTURBANCE, hi=MAX_DISTURBANCE),
    "omega": Field("joints", 1.0, **NONNEG, hi=MAX_DISTURBANCE),
    "phase": Field("joints", 0.0),
    "bias": Field("joints", 0.0, lo=-MAX_DISTURBANCE, hi=MAX_DISTURBANCE),
}

SENSOR: dict[str, Field] = {
    "noise_q": Field("joints", 0.0, **NONNEG),
    "noise_qd": Field("joints", 0.0, **NONNEG),
    "delay": Field("int", 0, lo=0, hi=10000),
    "seed": Field("int", 0, lo=0, hi=2**31 - 1),
}

ACTUATOR: dict[str, Field] = {
    "effectiveness": Field("joints", 1.0, lo=0.0, hi=1.0),
    "tau_max": Field("joints", INF, **POS, allow_inf=True),
    "on_limit": Field("str", "saturate", choices=("saturate", "fail")),
}

LIMITS: dict[str, Field] = {
    "lower_deg": Field("joints", -INF, allow_inf=True),
    "upper_deg": Field("joints", INF, allow_inf=True),
    "bound": Field("float", 1e6, **POS),
}

__all__ = ["ACTUATOR", "ARM", "BASE", "DISTURBANCE", "GRAVITY", "LIMITS", "PLANT", "ROBOT",
           "SENSOR", "header", "true_arm", "with_defaults"]
