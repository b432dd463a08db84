"""The one controller registry: name -> class; codes and dispatch derive from it.

``register(name, cls)`` adds a controller (a :class:`Controller` subclass
whose ``step`` is its compiled step function).  Its code is its position in
the registry (append only), the kernel's dispatch looks the step function up
in the registry when it compiles (only that controller is compiled into a
kernel; an unregistered code does not compile: no catch-all), and the CLI
takes its ``--controller`` choices from :data:`CONTROLLERS`.

Adding a controller is one new file (the dataclass and its step function)
and one ``register`` line, in ``spacearm/controllers/__init__.py`` or in the
user's own code before the first simulation with it.
"""

from __future__ import annotations

import inspect

from spacearm._jit import track
from spacearm.validation import SpacearmError

CONTROLLERS: dict[str, type] = {}
_CODES: dict[type, int] = {}
_STEPS: list = []


def register(name: str, cls: type) -> int:
    """Register ``cls`` under ``name``; returns its code."""
    if not (isinstance(cls, type) and callable(getattr(cls, "params_vector", None))
            and hasattr(cls, "LOG")):
        raise SpacearmError(f"register: expected a Controller subclass, got {cls!r}")
    if cls.step is None:
        raise SpacearmError(f"register: {cls.__name__} has no compiled step function")
    if not cls.LOG.joint or "s" not in cls.LOG.joint:
        raise SpacearmError(f"register: {cls.__name__}.LOG must declare its logged quantities "
                            "(controllers.base.logged), the sliding variable s among them")
    if name in CONTROLLERS and CONTROLLERS[name] is not cls:
        raise SpacearmError(f"register: the name {name!r} is taken by "
                            f"{CONTROLLERS[name].__name__}")
    if cls in _CODES:
        return _CODES[cls]
    CONTROLLERS[name] = cls
    _CODES[cls] = len(_STEPS)
    _STEPS.append(cls.step)
    # the kernels inline it: its source enters their cache key
    track(f"{cls.step.py_func.__module__}.{cls.step.py_func.__qualname__}",
          inspect.getsourcefile(cls.step.py_func))
    return _CODES[cls]


def canonical(name):
    """A controller's registered name for ``name`` in any case ("CTC", as the
    summaries print it, is "ctc"); anything else is returned unchanged, for
    the caller to refuse with its own message."""
    if isinstance(name, str) and name not in CONTROLLERS:
        low = name.lower()
        if low in CONTROLLERS:
            return low
    return name


def code_of(cls: type) -> int:
    try:
        return _CODES[cls]
    except KeyError:
        raise SpacearmError(f"controller: {cls.__name__} is not registered "
                            "(spacearm.controllers.register)") from None


def class_of(code: int) -> type:
    """The class registered under ``code``."""
    for cls, c in _CODES.items():
        if c == code:
            return cls
    raise SpacearmError(f"controller: no controller is registered under code {code}")


def steps() -> list:
    """The step functions, indexed by code."""
    return list(_STEPS)
