"""The target's state from the pose sensor: a multiplicative extended Kalman
filter (MEKF) on the centre of mass, its velocity, the attitude and the body
rate.

State and error state
---------------------
The estimate is ``x = (r, v, q, w)``: the centre of mass and its velocity
(world frame), the attitude (unit quaternion body -> world) and the body
rate.  Its covariance is that of the 12-vector error

    dx = (dr, dv, dth, dw),   R = R_hat Exp(dth)   (dth in the body frame),

so the attitude is never added to (Markley 2003; Sola 2017): an update
corrects ``q <- q (x) Exp(dth)`` and resets the covariance by
``G = I - 1/2 [dth]x`` on the attitude block.

Prediction (the target's model: torque-free, known mass properties)
------------------------------------------------------------------
The mean follows the exact dynamics of :mod:`spacearm.mission.target`
(straight drift, RKMK4 on Euler's equations with the filter's inertia); the
error obeys ``dx' = F dx + G n`` with

    dr' = dv,   dv' = n_a,   dth' = -[w]x dth + dw,
    dw' = I^-1 ([I w]x - [w]x I) dw + n_alpha,

``n_a``, ``n_alpha`` white with power spectral densities ``accel_psd``
[m^2/s^3] and ``ang_accel_psd`` [rad^2/s^3] (what the model leaves out:
relative orbital motion, an inertia error).  The transition and the
discrete process noise of each step (at most ``max_step``) are Van Loan's:
one matrix exponential of the 24x24 block matrix (:func:`van_loan`).

Update (one pose sample, converted to the world with the servicer's pose)
------------------------------------------------------------------------
    z_p = y_o - (r - R_hat com),          H_p = [I, 0, R_hat [com]x, 0]
    z_th = Log(R_hat^T R_y),              H_th = [0, 0, I, 0]

with the noise covariance ``diag(noise_pos^2 I, noise_att^2 I)``, the Kalman
gain and the Joseph form of the covariance update.

Latency: a sample is processed at its stamp (the filter's time runs
``latency`` behind); :meth:`Track.at` predicts the last estimate forward to
the present, which is exact for in-order samples of constant latency.

Why no library: filterpy's Kalman filters (and its UKF) correct the state by
addition, ``x + K y``, and form sigma points the same way, which breaks a
unit quaternion; the multiplicative reset is the whole of what an attitude
filter adds to the covariance algebra, which is a dozen lines of NumPy.  The
rotation algebra is SciPy's (``Rotation``).

References
----------
Markley, F. L. (2003). Attitude error representations for Kalman filtering.
J. Guidance, Control, and Dynamics 26(2).
Sola, J. (2017). Quaternion kinematics for the error-state Kalman filter.
arXiv:1711.02508.
Van Loan, C. F. (1978). Computing integrals involving the matrix
exponential. IEEE Trans. Automatic Control 23(3).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from scipy.spatial.transform import Rotation

from spacearm.fields import Field
from spacearm.mission.sensing import Measurements, PoseSensor
from spacearm.mission.target import Fixture, Target, advance, skew
from spacearm.validation import SpacearmError

# the error state's blocks
R_, V_, TH_, W_ = slice(0, 3), slice(3, 6), slice(6, 9), slice(9, 12)
N_ERR = 12


class Estimate(NamedTuple):
    """The filter's estimate at time ``t`` [s]: centre of mass ``com`` and its
    ``velocity`` (world) [m], [m/s], attitude ``quat`` (body -> world),
    body ``rate`` [rad/s], and the error covariance ``P`` (12, 12) of
    (dr, dv, dth, dw)."""

    t: float
    com: np.ndarray
    velocity: np.ndarray
    quat: np.ndarray
    rate: np.ndarray
    P: np.ndarray

    def sigma(self) -> np.ndarray:
        """Standard deviations (12,) of the error state."""
        return np.sqrt(np.diag(self.P))

    def error(self, com, velocity, quat, rate) -> np.ndarray:
        """The error state (12,) of a true state with respect to this estimate."""
        dth = (Rotation.from_quat(self.quat).inv() * Rotation.from_quat(quat)).as_rotvec()
        return np.concatenate([np.asarray(com) - self.com, np.asarray(velocity) - self.velocity,
                               dth, np.asarray(rate) - self.rate])

    def nees(self, com, velocity, quat, rate) -> float:
        """The normalised estimation error squared of a true state."""
        e = self.error(com, velocity, quat, rate)
        return float(e @ np.linalg.solve(self.P, e))


class GraspPrediction(NamedTuple):
    """A fixture's origin predicted at time ``t``: position, velocity (3,) and
    their covariances (3, 3), in the world frame."""

    t: float
    position: np.ndarray
    velocity: np.ndarray
    position_cov: np.ndarray
    velocity_cov: np.ndarray

    def beside(self, position_true, velocity_true) -> dict:
        """The prediction reported beside the truth (for metrics.json)."""
        dp = self.position - np.asarray(position_true, float)
        dv = self.velocity - np.asarray(velocity_true, float)
        return {
            "t_s": float(self.t),
            "position_m": self.position.tolist(),
            "position_true_m": np.asarray(position_true, float).tolist(),
            "position_error_m": float(np.linalg.norm(dp)),
            "position_sigma_m": np.sqrt(np.diag(self.position_cov)).tolist(),
            "position_nees": float(dp @ np.linalg.solve(self.position_cov, dp)),
            "velocity_m_s": self.velocity.tolist(),
            "velocity_true_m_s": np.asarray(velocity_true, float).tolist(),
            "velocity_error_m_s": float(np.linalg.norm(dv)),
            "velocity_sigma_m_s": np.sqrt(np.diag(self.velocity_cov)).tolist(),
        }


@dataclass(frozen=True, eq=False)
class TargetFilter:
    """The MEKF (see the module's docstring).

    Parameters
    ----------
    inertia : (3, 3)
        The target's inertia about its centre of mass, body axes, as the
        filter knows it [kg m^2].
    com : (3,)
        Its centre of mass in the body frame (the sensor sees the body frame) [m].
    noise_pos, noise_att : float
        The sensor's noise standard deviations [m], [rad].
    accel_psd, ang_accel_psd : float
        Process noise: unmodelled linear and angular accelerations
        [m^2/s^3], [rad^2/s^3].
    max_step : float
        Longest prediction step [s].
    """

    inertia: np.ndarray
    com: np.ndarray
    noise_pos: float
    noise_att: float
    accel_psd: float = 1e-12
    ang_accel_psd: float = 1e-12
    max_step: float = 0.05

    def __post_init__(self) -> None:
        from spacearm.mission.target import check_inertia

        object.__setattr__(self, "inertia", check_inertia("inertia", self.inertia))
        object.__setattr__(self, "com", np.asarray(self.com, float).reshape(3))
        for key in ("noise_pos", "noise_att", "accel_psd", "ang_accel_psd", "max_step"):
            v = getattr(self, key)
            if not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0 \
                    or (key in ("noise_pos", "noise_att", "max_step") and v == 0):
                raise SpacearmError(f"{key}: expected a number > 0 (>= 0 for a PSD), "
                                    f"got {v!r}")
            object.__setattr__(self, key, float(v))
        object.__setattr__(self, "_I9", self.inertia.reshape(9).copy())
        object.__setattr__(self, "_Iinv", np.linalg.inv(self.inertia))
        object.__setattr__(self, "_Iinv9", self._Iinv.reshape(9).copy())

    @classmethod
    def for_sensor(cls, target: Target, sensor: PoseSensor, **kw) -> TargetFilter:
        """A filter that knows the target's mass properties and the sensor's noise."""
        return cls(target.inertia, target.com, sensor.noise_pos, sensor.noise_att, **kw)

    # -------------------------------------------------------------- predict
    def _jacobian(self, w: np.ndarray) -> np.ndarray:
        F = np.zeros((N_ERR, N_ERR))
        F[R_, V_] = np.eye(3)
        F[TH_, TH_] = -skew(w)
        F[TH_, W_] = np.eye(3)
        F[W_, W_] = self._Iinv @ (skew(self.inertia @ w) - skew(w) @ self.inertia)
        return F

    def _step(self, est: Estimate, h: float) -> Estimate:
        F = self._jacobian(est.rate)
        Qc = np.zeros((N_ERR, N_ERR))
        Qc[V_, V_] = self.accel_psd * np.eye(3)
        Qc[W_, W_] = self.ang_accel_psd * np.eye(3)
        Phi, Qd = van_loan(F, Qc, h)
        P = Phi @ est.P @ Phi.T + 0.5 * (Qd + Qd.T)
        q, w = est.quat.copy(), est.rate.copy()
        # the mean: the exact model, RKMK4 in steps of at most 2e-3 rad
        n = max(1, math.ceil(h * float(np.linalg.norm(w)) / 2e-3))
        advance(self._I9, self._Iinv9, q, w, h / n, n)
        return Estimate(est.t + h, est.com + h * est.velocity, est.velocity, q, w,
                        0.5 * (P + P.T))

    def _steps(self, est: Estimate, dt: float) -> int:
        """Steps over dt: at most max_step, and at most 0.1 of the rotational
        part of F per step (the series of :func:`van_loan` then converges to
        rounding in its 10 terms)."""
        F = self._jacobian(est.rate)
        rot = float(np.abs(F[TH_.start:, TH_.start:]).sum(axis=1).max())
        return max(1, math.ceil(dt / self.max_step - 1e-9), math.ceil(dt * rot / 0.1))

    def predict(self, est: Estimate, t: float) -> Estimate:
        """The estimate predicted to time ``t >= est.t``."""
        dt = t - est.t
        if dt < -1e-12:
            raise SpacearmError(f"predict: t = {t} is before the estimate's time {est.t}")
        if dt <= 1e-12:
            return est
        n = self._steps(est, dt)
        h = dt / n
        for _ in range(n):
            est = self._step(est, h)
        return est._replace(t=t)

    # --------------------------------------------------------------- update
    def update(self, est: Estimate, origin: np.ndarray, attitude: Rotation
               ) -> tuple[Estimate, float]:
        """The estimate corrected by one pose sample, given in the world
        frame (the body origin [m] and the attitude); and the sample's
        normalised innovation squared (6 degrees of freedom)."""
        Rh = Rotation.from_quat(est.quat)
        Rm = Rh.as_matrix()
        z = np.concatenate([origin - (est.com - Rm @ self.com),
                            (Rh.inv() * attitude).as_rotvec()])
        H = np.zeros((6, N_ERR))
        H[0:3, R_] = np.eye(3)
        H[0:3, TH_] = Rm @ skew(self.com)
        H[3:6, TH_] = np.eye(3)
        Rn = np.diag([self.noise_pos ** 2] * 3 + [self.noise_att ** 2] * 3)
        S = H @ est.P @ H.T + Rn
        K = np.linalg.solve(S, H @ est.P).T
        dx = K @ z
        A = np.eye(N_ERR) - K @ H
        P = A @ est.P @ A.T + K @ Rn @ K.T
        dth = dx[TH_]
        G = np.eye(N_ERR)
        G[TH_, TH_] -= 0.5 * skew(dth)
        P = G @ P @ G.T
        quat = (Rh * Rotation.from_rotvec(dth)).as_quat()
        nis = float(z @ np.linalg.solve(S, z))
        return Estimate(est.t, est.com + dx[R_], est.velocity + dx[V_], quat,
                        est.rate + dx[W_], 0.5 * (P + P.T)), nis

    # ----------------------------------------------------------------- runs
    def initial(self, com, velocity, quat, rate, sigma) -> Estimate:
        """An estimate at t = 0 with standard deviations ``sigma`` = (pos [m],
        vel [m/s], att [rad], rate [rad/s]) per axis."""
        s = np.repeat(np.asarray(sigma, float), 3)
        if s.shape != (N_ERR,) or np.any(s <= 0):
            raise SpacearmError("sigma: expected 4 standard deviations > 0 "
                                "(position, velocity, attitude, rate)")
        return Estimate(0.0, np.asarray(com, float), np.asarray(velocity, float),
                        np.asarray(quat, float) / np.linalg.norm(quat),
                        np.asarray(rate, float), np.diag(s * s))

    def run(self, est: Estimate, samples: Measurements) -> Track:
        """Process every sample, in order of arrival; the estimate after each."""
        out: list[Estimate] = []
        nis = np.empty(len(samples.stamp))
        for k in np.argsort(samples.arrival, kind="stable"):
            est = self.predict(est, float(samples.stamp[k]))
            est, nis[k] = self.update(est, *samples.world(int(k)))
            out.append(est)
        return Track(self, tuple(out), samples.arrival[np.argsort(samples.arrival,
                                                                  kind="stable")], nis)

    def predict_fixture(self, est: Estimate, fixture: Fixture, t: float) -> GraspPrediction:
        """Where a fixture's origin will be at time ``t`` (and how fast it
        moves), with the covariance carried through the prediction."""
        e = self.predict(est, t)
        Rm = Rotation.from_quat(e.quat).as_matrix()
        a = fixture.position - self.com
        wxa = np.cross(e.rate, a)
        Hp = np.zeros((3, N_ERR))
        Hp[:, R_] = np.eye(3)
        Hp[:, TH_] = -Rm @ skew(a)
        Hv = np.zeros((3, N_ERR))
        Hv[:, V_] = np.eye(3)
        Hv[:, TH_] = -Rm @ skew(wxa)
        Hv[:, W_] = -Rm @ skew(a)
        return GraspPrediction(t, e.com + Rm @ a, e.velocity + Rm @ wxa,
                               Hp @ e.P @ Hp.T, Hv @ e.P @ Hv.T)


def van_loan(F: np.ndarray, Qc: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """The transition ``Phi = exp(F h)`` and the discrete process noise
    ``Qd = int_0^h exp(F s) Qc exp(F s)^T ds`` of a linear system held over a
    step (Van Loan 1978): ``exp([[-F, Qc], [0, F^T]] h) = [[., Phi^-1 Qd],
    [0, Phi^T]]``, the exponential summed as its Taylor series (10 terms: the
    steps keep ``|F h|`` of the rotational block <= 0.1, and the block of
    position and velocity is nilpotent, so the series is exact to rounding;
    tests/test_estimation.py compares it with ``scipy.linalg.expm``)."""
    n = F.shape[0]
    M = np.zeros((2 * n, 2 * n))
    M[:n, :n] = -F * h
    M[:n, n:] = Qc * h
    M[n:, n:] = F.T * h
    E = np.eye(2 * n)
    term = np.eye(2 * n)
    for k in range(1, 11):
        term = term @ M / k
        E += term
    Phi = E[n:, n:].T
    return Phi, Phi @ E[:n, n:]


class Track(NamedTuple):
    """A filter's estimates after each sample (at the samples' stamps), the
    times they became available, and each sample's normalised innovation."""

    filter: TargetFilter
    estimates: tuple[Estimate, ...]
    available: np.ndarray
    nis: np.ndarray

    def at(self, t: float, prior: Estimate | None = None) -> Estimate:
        """The best estimate at time ``t``: the last one available by then,
        predicted forward (``prior`` before the first sample arrives)."""
        k = int(np.searchsorted(self.available, t, side="right")) - 1
        if k < 0:
            if prior is None:
                raise SpacearmError(f"no sample has arrived by t = {t}")
            return self.filter.predict(prior, t)
        return self.filter.predict(self.estimates[k], t)


ESTIMATOR_FIELDS: dict[str, Field] = {
    "accel_psd": Field("float", 1e-12, lo=0.0, hi=1.0,
                       doc="unmodelled linear acceleration PSD [m^2/s^3]"),
    "ang_accel_psd": Field("float", 1e-12, lo=0.0, hi=1.0,
                           doc="unmodelled angular acceleration PSD [rad^2/s^3]"),
    "max_step": Field("float", 0.05, lo=0.0, lo_open=True, hi=1.0, doc="prediction step [s]"),
    "sigma0_pos": Field("float", 0.05, lo=0.0, lo_open=True, hi=1e3,
                        doc="initial position std [m]"),
    "sigma0_vel": Field("float", 0.02, lo=0.0, lo_open=True, hi=1e3,
                        doc="initial velocity std [m/s]"),
    "sigma0_att_deg": Field("float", 3.0, lo=0.0, lo_open=True, hi=90.0,
                            doc="initial attitude std [deg]"),
    "sigma0_rate_deg_s": Field("float", 0.5, lo=0.0, lo_open=True, hi=360.0,
                               doc="initial body-rate std [deg/s]"),
}


def estimator_from_table(table: dict, target: Target, sensor: PoseSensor,
                         source: str = "<scenario>") -> tuple[TargetFilter, np.ndarray]:
    """The filter of an ``[estimator]`` table and its initial standard
    deviations (pos, vel, att, rate) in SI units."""
    from spacearm.scenarios.schema import validate

    t = validate({"estimator": table}, {"estimator": ESTIMATOR_FIELDS}, source)["estimator"]
    f = TargetFilter.for_sensor(target, sensor, accel_psd=t["accel_psd"],
                                ang_accel_psd=t["ang_accel_psd"], max_step=t["max_step"])
    sigma = np.array([t["sigma0_pos"], t["sigma0_vel"], math.radians(t["sigma0_att_deg"]),
                      math.radians(t["sigma0_rate_deg_s"])])
    return f, sigma
