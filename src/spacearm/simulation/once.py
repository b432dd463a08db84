"""One control sample of a registered controller, called from Python.

A loop that is not the kernel's (the 3-D capture's contact integrator, its
locked phase on :meth:`Robot.step`) still runs the controller's own compiled
step function, the one the kernel inlines (:func:`kernel.controller_step`):
no second copy of a control law.

>>> law = ControllerSample(ctrl)                # doctest: +SKIP
>>> tau = law(t, q, qd, q_d, qd_d, qdd_d)       # doctest: +SKIP

The controller's state (NSMCTC's adaptation) is kept between calls, updated
once per call, as the kernel does once per sample; ``law.log`` holds the
logged quantities of the last call (its ``LOG``).
"""

from __future__ import annotations

from functools import cache

import numpy as np

from spacearm._jit import jit, unique_cache_name, version
from spacearm.controllers.base import ControllerArrays
from spacearm.simulation import kernel


@cache
def _once(CTRL: int, MODEL: int, VERSION: int):
    # the model's backend may call through slots, filled before its first call
    kernel.prepare(MODEL, MODEL)

    def once(c, model, t, y, r, tau):
        if VERSION < 0:  # never: ties the cache entry to the source version
            return
        # a module's attribute, not a closure's variable: numba keys a cached
        # closure on the pickled values of its variables
        kernel.controller_step(CTRL, c, model, t, y, r, tau)
    return jit(unique_cache_name(once, "once", CTRL, MODEL))


class ControllerSample:
    """``ctrl``'s compiled step as a Python callable (see the module)."""

    def __init__(self, ctrl) -> None:
        robot = ctrl.model
        backend = robot.backend
        self.controller = ctrl
        self.n = n = robot.n_joints
        self._model = backend.model(np.ascontiguousarray(robot.topology),
                                    np.ascontiguousarray(robot.model_params),
                                    np.zeros(max(robot.model_work_size(), 1)))
        self._c = ControllerArrays(np.ascontiguousarray(ctrl.params_vector()),
                                   np.array(ctrl.initial_state(), dtype=float),
                                   np.zeros(max(ctrl.work_size(), 1)),
                                   np.zeros(len(ctrl.log_names())))
        self._fn = _once(ctrl.code, backend.code, version())
        self._y = np.zeros(2 * n)
        self._r = np.zeros(3 * n)
        self._tau = np.zeros(n)

    @property
    def state(self) -> np.ndarray:
        return self._c.state

    @property
    def log(self) -> np.ndarray:
        return self._c.log

    def __call__(self, t: float, q, qd, q_d, qd_d=None, qdd_d=None) -> np.ndarray:
        """The torque (n,) at time ``t`` for joints ``(q, qd)`` and the reference
        ``(q_d, qd_d, qdd_d)`` (rates and accelerations default to zero)."""
        n = self.n
        self._y[:n], self._y[n:] = q, qd
        self._r[:n] = q_d
        self._r[n:2 * n] = 0.0 if qd_d is None else qd_d
        self._r[2 * n:] = 0.0 if qdd_d is None else qdd_d
        self._c.log[:] = np.nan
        self._fn(self._c, self._model, float(t), self._y, self._r, self._tau)
        return self._tau.copy()


__all__ = ["ControllerSample"]
