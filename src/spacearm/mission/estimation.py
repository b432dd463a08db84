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

Inertia ratios (optional, ``estimate_ratios``)
---------------------------------------------
The torque-free motion depends on the inertia only through its ratios, which
a ground model of debris knows poorly.  With ``estimate_ratios`` the state
also holds ``k = (ln(I2/I1), ln(I3/I1))`` along the principal axes of the
filter's inertia (which it keeps), constant (or a random walk of
``ratio_psd``), ``I(k) = I1 A diag(1, e^k1, e^k2) A^T``; its column of ``F``
is ``dw'/dk`` (from ``dI w' + I dw' = (dI w) x w``), and the tumble's
nutation makes it observable.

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
K_ = slice(12, 14)     # the log inertia ratios, when estimated
N_ERR = 12
N_AUG = 14


class Estimate(NamedTuple):
    """The filter's estimate at time ``t`` [s]: centre of mass ``com`` and its
    ``velocity`` (world) [m], [m/s], attitude ``quat`` (body -> world),
    body ``rate`` [rad/s], and the error covariance ``P`` (12, 12) of
    (dr, dv, dth, dw); with the inertia ratios estimated, ``ratios`` (2,) the
    log ratios ``(ln(I2/I1), ln(I3/I1))`` of the filter's principal axes and
    ``P`` (14, 14)."""

    t: float
    com: np.ndarray
    velocity: np.ndarray
    quat: np.ndarray
    rate: np.ndarray
    P: np.ndarray
    ratios: np.ndarray | None = None

    def sigma(self) -> np.ndarray:
        """Standard deviations (12,) of the error state."""
        return np.sqrt(np.diag(self.P))

    def error(self, com, velocity, quat, rate, ratios=None) -> np.ndarray:
        """The error state (12,) of a true state with respect to this estimate
        (14,: and of the true log ratios, when they are estimated)."""
        dth = (Rotation.from_quat(self.quat).inv() * Rotation.from_quat(quat)).as_rotvec()
        e = [np.asarray(com) - self.com, np.asarray(velocity) - self.velocity,
             dth, np.asarray(rate) - self.rate]
        if self.ratios is not None:
            if ratios is None:
                raise SpacearmError("ratios: this estimate holds the inertia ratios; give "
                                    "the true log ratios")
            e.append(np.asarray(ratios, float) - self.ratios)
        return np.concatenate(e)

    def nees(self, com, velocity, quat, rate, ratios=None) -> float:
        """The normalised estimation error squared of a true state."""
        e = self.error(com, velocity, quat, rate, ratios)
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
    estimate_ratios : bool
        Also estimate the inertia ratios (the torque-free motion depends on
        them only): the filter's inertia then gives the principal axes and a
        first guess of the ratios, ``I(k) = I1 A diag(1, e^k1, e^k2) A^T``.
    ratio_psd : float
        Process noise of the log ratios [1/s] (0: constants).
    ratio_sigma0 : float
        The default initial standard deviation of the log ratios.
    """

    inertia: np.ndarray
    com: np.ndarray
    noise_pos: float
    noise_att: float
    accel_psd: float = 1e-12
    ang_accel_psd: float = 1e-12
    max_step: float = 0.05
    estimate_ratios: bool = False
    ratio_psd: float = 0.0
    ratio_sigma0: float = 0.3

    def __post_init__(self) -> None:
        from spacearm.mission.target import check_inertia

        object.__setattr__(self, "inertia", check_inertia("inertia", self.inertia))
        object.__setattr__(self, "com", np.asarray(self.com, float).reshape(3))
        for key in ("noise_pos", "noise_att", "accel_psd", "ang_accel_psd", "max_step",
                    "ratio_psd", "ratio_sigma0"):
            v = getattr(self, key)
            if not isinstance(v, (int, float)) or not math.isfinite(v) or v < 0 \
                    or (key in ("noise_pos", "noise_att", "max_step", "ratio_sigma0")
                        and v == 0):
                raise SpacearmError(f"{key}: expected a number > 0 (>= 0 for a PSD), "
                                    f"got {v!r}")
            object.__setattr__(self, key, float(v))
        moments, axes = np.linalg.eigh(self.inertia)
        object.__setattr__(self, "_moments", moments)
        object.__setattr__(self, "_axes", axes)

    @property
    def n_err(self) -> int:
        """The size of the error state: 12, or 14 with the inertia ratios."""
        return N_AUG if self.estimate_ratios else N_ERR

    def nominal_ratios(self) -> np.ndarray:
        """The log ratios (ln(I2/I1), ln(I3/I1)) of the filter's inertia."""
        return np.log(self._moments[1:] / self._moments[0])

    def true_ratios(self, inertia) -> np.ndarray:
        """The log ratios of an inertia along the filter's principal axes."""
        m = np.einsum("ji,jk,ki->i", self._axes, np.asarray(inertia, float), self._axes)
        return np.log(m[1:] / m[0])

    def inertia_of(self, est: Estimate) -> np.ndarray:
        """The inertia the filter flies ``est`` with [kg m^2]."""
        if est.ratios is None:
            return self.inertia
        d = self._moments[0] * np.array([1.0, *np.exp(est.ratios)])
        return (self._axes * d) @ self._axes.T

    @classmethod
    def for_sensor(cls, target: Target, sensor: PoseSensor, **kw) -> TargetFilter:
        """A filter that knows the target's mass properties and the sensor's noise."""
        return cls(target.inertia, target.com, sensor.noise_pos, sensor.noise_att, **kw)

    # -------------------------------------------------------------- predict
    def _jacobian(self, est: Estimate) -> np.ndarray:
        w = est.rate
        inertia = self.inertia_of(est)
        Iinv = np.linalg.inv(inertia)
        F = np.zeros((self.n_err, self.n_err))
        F[R_, V_] = np.eye(3)
        F[TH_, TH_] = -skew(w)
        F[TH_, W_] = np.eye(3)
        F[W_, W_] = Iinv @ (skew(inertia @ w) - skew(w) @ inertia)
        if est.ratios is not None:
            # d w'/d k_j from I w' = (I w) x w: dI w' + I dw' = (dI w) x w, with
            # dI/dk_j = I1 e^k_j a a^T (a the principal axis j + 1)
            f = Iinv @ np.cross(inertia @ w, w)
            for j in range(2):
                a = self._axes[:, j + 1]
                dI = self._moments[0] * math.exp(est.ratios[j]) * np.outer(a, a)
                F[W_, K_.start + j] = Iinv @ (np.cross(dI @ w, w) - dI @ f)
        return F

    def _step(self, est: Estimate, h: float) -> Estimate:
        F = self._jacobian(est)
        Qc = np.zeros((self.n_err, self.n_err))
        Qc[V_, V_] = self.accel_psd * np.eye(3)
        Qc[W_, W_] = self.ang_accel_psd * np.eye(3)
        if est.ratios is not None:
            Qc[K_, K_] = self.ratio_psd * np.eye(2)
        Phi, Qd = van_loan(F, Qc, h)
        P = Phi @ est.P @ Phi.T + 0.5 * (Qd + Qd.T)
        q, w = est.quat.copy(), est.rate.copy()
        # the mean: the exact model, RKMK4 in steps of at most 2e-3 rad
        n = max(1, math.ceil(h * float(np.linalg.norm(w)) / 2e-3))
        inertia = self.inertia_of(est)
        advance(inertia.reshape(9).copy(), np.linalg.inv(inertia).reshape(9).copy(), q, w,
                h / n, n)
        return Estimate(est.t + h, est.com + h * est.velocity, est.velocity, q, w,
                        0.5 * (P + P.T), est.ratios)

    def _steps(self, est: Estimate, dt: float) -> int:
        """Steps over dt: at most max_step, and at most 0.1 of the rotational
        part of F per step (the series of :func:`van_loan` then converges to
        rounding in its 10 terms)."""
        F = self._jacobian(est)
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
        n = self.n_err
        H = np.zeros((6, n))
        H[0:3, R_] = np.eye(3)
        H[0:3, TH_] = Rm @ skew(self.com)
        H[3:6, TH_] = np.eye(3)
        Rn = np.diag([self.noise_pos ** 2] * 3 + [self.noise_att ** 2] * 3)
        S = H @ est.P @ H.T + Rn
        K = np.linalg.solve(S, H @ est.P).T
        dx = K @ z
        A = np.eye(n) - K @ H
        P = A @ est.P @ A.T + K @ Rn @ K.T
        dth = dx[TH_]
        G = np.eye(n)
        G[TH_, TH_] -= 0.5 * skew(dth)
        P = G @ P @ G.T
        quat = (Rh * Rotation.from_rotvec(dth)).as_quat()
        nis = float(z @ np.linalg.solve(S, z))
        ratios = None if est.ratios is None else est.ratios + dx[K_]
        return Estimate(est.t, est.com + dx[R_], est.velocity + dx[V_], quat,
                        est.rate + dx[W_], 0.5 * (P + P.T), ratios), nis

    # ----------------------------------------------------------------- runs
    def initial(self, com, velocity, quat, rate, sigma, ratios=None,
                sigma_ratios: float | None = None) -> Estimate:
        """An estimate at t = 0 with standard deviations ``sigma`` = (pos [m],
        vel [m/s], att [rad], rate [rad/s]) per axis; with the ratios
        estimated, their first guess (default the filter's inertia's) and
        the standard deviation of the log ratios (default ``ratio_sigma0``)."""
        s = np.repeat(np.asarray(sigma, float), 3)
        if s.shape != (N_ERR,) or np.any(s <= 0):
            raise SpacearmError("sigma: expected 4 standard deviations > 0 "
                                "(position, velocity, attitude, rate)")
        k = None
        if self.estimate_ratios:
            sigma_ratios = self.ratio_sigma0 if sigma_ratios is None else sigma_ratios
            if not sigma_ratios > 0:
                raise SpacearmError(f"sigma_ratios: expected > 0, got {sigma_ratios!r}")
            k = self.nominal_ratios() if ratios is None else np.asarray(ratios, float)
            s = np.concatenate([s, [sigma_ratios, sigma_ratios]])
        return Estimate(0.0, np.asarray(com, float), np.asarray(velocity, float),
                        np.asarray(quat, float) / np.linalg.norm(quat),
                        np.asarray(rate, float), np.diag(s * s), k)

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
        Hp = np.zeros((3, self.n_err))
        Hp[:, R_] = np.eye(3)
        Hp[:, TH_] = -Rm @ skew(a)
        Hv = np.zeros((3, self.n_err))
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
    "estimate_ratios": Field("bool", False, doc="also estimate the inertia ratios"),
    "sigma0_ratio": Field("float", 0.3, lo=0.0, lo_open=True, hi=5.0,
                          doc="initial std of the log inertia ratios"),
    "ratio_psd": Field("float", 0.0, lo=0.0, hi=1.0, doc="log-ratio process noise [1/s]"),
}


def estimator_from_table(table: dict, target: Target, sensor: PoseSensor,
                         source: str = "<scenario>") -> tuple[TargetFilter, np.ndarray]:
    """The filter of an ``[estimator]`` table and its initial standard
    deviations (pos, vel, att, rate) in SI units."""
    from spacearm.scenarios.schema import validate

    t = validate({"estimator": table}, {"estimator": ESTIMATOR_FIELDS}, source)["estimator"]
    f = TargetFilter.for_sensor(target, sensor, accel_psd=t["accel_psd"],
                                ang_accel_psd=t["ang_accel_psd"], max_step=t["max_step"],
                                estimate_ratios=t["estimate_ratios"],
                                ratio_psd=t["ratio_psd"], ratio_sigma0=t["sigma0_ratio"])
    sigma = np.array([t["sigma0_pos"], t["sigma0_vel"], math.radians(t["sigma0_att_deg"]),
                      math.radians(t["sigma0_rate_deg_s"])])
    return f, sigma
