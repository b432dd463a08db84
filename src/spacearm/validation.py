"""Small validators shared by parameters, controllers and scenarios.

Each raises :class:`ValueError` whose message starts with the name of the
offending argument, so that the CLI can print it as a one-line error.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np


class SpacearmError(ValueError):
    """An input a user can correct (bad argument, scenario key, file)."""


def check_real(name: str, value: object) -> float:
    try:
        v = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise SpacearmError(f"{name}: expected a number, got {value!r}") from None
    if isinstance(value, bool) or not math.isfinite(v):
        raise SpacearmError(f"{name}: expected a finite number, got {value!r}")
    return v


def check_positive(name: str, value: object) -> float:
    v = check_real(name, value)
    if v <= 0:
        raise SpacearmError(f"{name}: expected a number > 0, got {value!r}")
    return v


def check_nonnegative(name: str, value: object) -> float:
    v = check_real(name, value)
    if v < 0:
        raise SpacearmError(f"{name}: expected a number >= 0, got {value!r}")
    return v


def check_pair(name: str, value: object, *, positive: bool = False,
               nonnegative: bool = False) -> tuple[float, float]:
    """A per-joint pair; a scalar is broadcast to both joints."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        value = (value, value)
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if not isinstance(value, Sequence) or isinstance(value, str) or len(value) != 2:
        raise SpacearmError(f"{name}: expected two numbers (one per joint), got {value!r}")
    out = []
    for i, v in enumerate(value):
        item = f"{name}[{i}]"
        if positive:
            out.append(check_positive(item, v))
        elif nonnegative:
            out.append(check_nonnegative(item, v))
        else:
            out.append(check_real(item, v))
    return (out[0], out[1])


def check_joints(name: str, value: object, n: int | None = None, *, positive: bool = False,
                 nonnegative: bool = False, allow_inf: bool = False) -> float | tuple[float, ...]:
    """A per-joint value: a number (the same for every joint, kept as a float)
    or a sequence of numbers (one per joint, of length ``n`` when given)."""
    def one(item: str, v: object) -> float:
        if allow_inf and not isinstance(v, bool) and isinstance(v, (int, float, np.floating)) \
                and v == math.inf:
            return math.inf
        if positive:
            return check_positive(item, v)
        if nonnegative:
            return check_nonnegative(item, v)
        return check_real(item, v)

    if isinstance(value, np.ndarray):
        value = value.tolist()
    if isinstance(value, (int, float, np.floating)) and not isinstance(value, bool):
        return one(name, value)
    if not isinstance(value, Sequence) or isinstance(value, str) or len(value) == 0:
        raise SpacearmError(f"{name}: expected a number or one number per joint, got {value!r}")
    if n is not None and len(value) != n:
        raise SpacearmError(f"{name}: expected {n} values (one per joint), got {len(value)}")
    return tuple(one(f"{name}[{i}]", v) for i, v in enumerate(value))


def per_joint(name: str, value: float | Sequence[float], n: int) -> np.ndarray:
    """``value`` (a number, or one per joint) as an array of n values; a
    sequence of the wrong length names ``name``."""
    if isinstance(value, (int, float, np.floating)) and not isinstance(value, bool):
        return np.full(n, float(value))
    a = np.asarray(value, dtype=float).ravel()
    if a.size == 1:
        return np.full(n, float(a[0]))
    if a.size != n:
        raise SpacearmError(f"{name}: expected {n} values (one per joint), got {a.size}")
    return a
