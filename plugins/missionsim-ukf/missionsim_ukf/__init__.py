"""An unscented Kalman filter prognoser on filterpy (``prognosis.method = "ukf"``).

Estimation runs filterpy's :class:`~filterpy.kalman.UnscentedKalmanFilter` with the fault model's
noise-free transition; prognosis runs the same unscented prediction step along every candidate
plan at once (vectorised over plans), without updates.  After every prediction and update the
Gaussian is replaced by the moments of the fault held at the fault model's floor
(:func:`missionsim.health.base.censored_moments`), as the truth is.
"""

from __future__ import annotations

import numpy as np

from missionsim.health.base import Prediction, censored_moments, normal_quantile
from missionsim.health.ekf import gaussian_prediction
from missionsim.hookspecs import hookimpl
from missionsim.params import Param, param_values

__version__ = "0.1.0"


class UKFPrognoser:
    """Unscented Kalman filter estimation and unscented prognosis of a scalar fault."""

    name = "ukf"
    params = {
        "sigma_alpha": Param(1.0, "spread alpha of the scaled sigma points", gt=0.0),
        "sigma_beta": Param(0.0, "covariance weight term beta of the centre sigma point", ge=0.0),
        "sigma_kappa": Param(2.0, "secondary scaling kappa of the sigma points", gt=-1.0),
    }

    def __init__(self, fault_model, scenario) -> None:
        p = param_values(scenario.prognosis, self.params)
        self.model = fault_model
        self.z_alpha = normal_quantile(scenario.prognosis.risk)
        # filterpy on use: it imports scipy.stats, which registering the plugin does not need
        from filterpy.kalman import MerweScaledSigmaPoints, UnscentedKalmanFilter

        self.points = MerweScaledSigmaPoints(1, alpha=p["sigma_alpha"], beta=p["sigma_beta"],
                                             kappa=p["sigma_kappa"])
        self.filter = UnscentedKalmanFilter(dim_x=1, dim_z=1, dt=1.0, hx=_hx, fx=self._fx,
                                            points=self.points)
        self.filter.x = np.array([float(fault_model.initial_mean)])
        self.filter.P = np.array([[float(fault_model.initial_var)]])
        self._hold()
        self.filter.Q = np.array([[float(fault_model.process_var)]])
        self.filter.R = np.array([[float(scenario.health.measurement_var)]])

    def _fx(self, x, dt, drive=0.0):
        return np.asarray(self.model.mean_step(x, drive), dtype=float)

    @property
    def mean(self) -> float:
        return float(self.filter.x[0])

    @property
    def var(self) -> float:
        return float(self.filter.P[0, 0])

    def predict_tick(self, drive: float) -> None:
        self.filter.predict(drive=float(drive))
        if self._hold():  # the update's sigma points are those of the held prior
            self.filter.sigmas_f = self.points.sigma_points(self.filter.x, self.filter.P)

    def update(self, measurement: float) -> None:
        self.filter.update(np.array([measurement]))
        self._hold()

    def _hold(self) -> bool:
        """Hold the estimate at the fault model's floor; True when it changed."""
        mean, var = censored_moments(self.mean, self.var, self.model.floor)
        if float(mean) == self.mean and float(var) == self.var:
            return False
        self.filter.x = np.array([float(mean)])
        self.filter.P = np.array([[float(var)]])
        return True

    def predict(self, drives: np.ndarray, n_ticks: np.ndarray) -> Prediction:
        return ukf_predict(self.model, self.points, self.mean, self.var, drives, n_ticks,
                           self.z_alpha)


def _hx(x):
    return x


def ukf_predict(model, points, mean0: float, var0: float, drives: np.ndarray,
                n_ticks: np.ndarray, z_alpha: float) -> Prediction:
    """The unscented prediction step along every plan at once (no updates).

    Per tick: sigma points m, m +- sqrt((1 + lambda) P) through ``model.mean_step``, then
    m' = sum Wm y and P' = sum Wc (y - m')^2 + Q: filterpy's ``unscented_transform`` for one
    dimension, vectorised over the plans; then held at the model's floor.
    """
    drives = np.atleast_2d(np.asarray(drives, dtype=float))
    n, horizon = drives.shape
    n_ticks = np.asarray(n_ticks)
    wm, wc = np.asarray(points.Wm), np.asarray(points.Wc)
    scale = points.alpha ** 2 * (1 + points.kappa)  # n + lambda, lambda = alpha^2 (n + kappa) - n
    q = model.process_var
    critical = model.critical
    mean = np.full(n, float(mean0))
    var = np.full(n, float(var0))
    rul = np.full(n, -1, dtype=np.int64)
    for t in range(horizon):
        active = t < n_ticks
        c = np.sqrt(scale * np.maximum(var, 0.0))
        sigmas = np.stack([mean, mean + c, mean - c], axis=1)
        y = np.asarray(model.mean_step(sigmas, drives[:, t:t + 1]), dtype=float)
        m_next = y @ wm
        m_next, v_next = censored_moments(m_next, ((y - m_next[:, None]) ** 2) @ wc + q,
                                          model.floor)
        mean = np.where(active, m_next, mean)
        var = np.where(active, v_next, var)
        hit = active & (rul < 0) & (mean + z_alpha * np.sqrt(var) >= critical)
        rul[hit] = t + 1
    return gaussian_prediction(mean, var, rul, z_alpha, critical)


@hookimpl
def missionsim_register_prognosers(register) -> None:
    register("ukf", UKFPrognoser)
