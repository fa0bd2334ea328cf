"""Joint estimation of the fault and the Paris law's coefficient (``prognosis.method =
"adaptive"``): an augmented-state EKF over x = (f, theta), theta = log p1.

The vehicle's p1 is not known (AIAA 2011-6294 §VII.C points to online parameter adaptation).
The drive K = p1 sum L^p3 dt the engine hands in is the scenario's, with its p1 = p1_0; the
filter's model of one tick is

    f'     = f + K exp(theta - theta_0) max(f, 0)^p2 + w,   w ~ N(0, process_var)
    theta' = theta + v,                                    v ~ N(0, p1_walk_var)

with theta_0 = log p1_0 and the prior theta ~ N(theta_0, p1_log_sd^2), independent of the
initial fault.  A prediction step linearises at the mean: the mean and the Jacobian dF/df are the
fault model's own rectified-Gaussian ``linearize`` under the drive K exp(mu_theta - theta_0)
(:meth:`missionsim.health.paris.ParisLaw.linearize`), and since the growth is linear in the
drive, dF/dtheta = K exp(mu_theta - theta_0) fbar^p2 is the predicted growth itself.  The
covariance moves by F P F' + Q with F = [[dF/df, dF/dtheta], [0, 1]].  A measurement z = f + N(0,
R) updates both through their covariance: the fault's growth teaches the filter p1.

The floor is respected as the EKF does: after every step the fault's marginal is replaced by the
moments of itself held at the floor (:func:`~missionsim.health.base.censored_moments`), and its
covariance with theta by Cov(max(floor, Y), theta) = Phi(z) Cov(Y, theta) (Stein's lemma for a
jointly Gaussian (Y, theta)), so that the joint covariance stays that of the held fault.

Prognosis runs the same prediction step along every plan at once (vectorised over plans, no
updates) and gives the fault's marginal at each plan's end: its mean, variance, FVaR_alpha =
mu + z_alpha sigma and the first tick at which that quantile reaches the critical fault.  With
``p1_log_sd = 0`` and ``p1_walk_var = 0`` it is the plain EKF, number for number.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from missionsim.health.base import Prediction, censored_moments, ndtr, normal_quantile
from missionsim.health.ekf import gaussian_prediction, tick_linearizer
from missionsim.hookspecs import hookimpl
from missionsim.params import Param, param_values


def share_above(mean: Any, var: Any, floor: float) -> np.ndarray:
    """P(Y > floor) for Y ~ N(mean, var), elementwise (a step where var = 0): the factor that
    holding Y at the floor puts on its covariance with any variable jointly Gaussian with it."""
    mean = np.asarray(mean, dtype=float)
    if floor == -math.inf:
        return np.ones_like(mean)
    sd = np.sqrt(np.maximum(np.asarray(var, dtype=float), 0.0))
    gap = mean - floor
    with np.errstate(divide="ignore", invalid="ignore"):
        z = np.where(sd > 0.0, gap / np.where(sd > 0.0, sd, 1.0), 0.0)
    return np.where(sd > 0.0, ndtr(z), (gap > 0.0).astype(float))


def transition(linearize: Any, mean: Any, var: Any, drive: Any, scale: float
               ) -> tuple[Any, Any, Any]:
    """The predicted mean of the fault after one tick under the scenario's ``drive`` with the
    rate factor ``scale`` = exp(mu_theta - theta_0), and the Jacobian (dF/df, dF/dtheta).

    ``linearize`` is the fault model's (its mean and dF/df from N(``mean``, ``var``)); the
    Paris law's growth K scale fbar^p2 is linear in the drive, so dF/dtheta, the derivative of
    K exp(theta - theta_0) fbar^p2 in theta, is the growth itself."""
    m_next, d_f = linearize(mean, var, drive * scale)
    return m_next, d_f, m_next - mean


def augmented_step(linearize: Any, mean: Any, var: Any, cov: Any, theta_var: Any, drive: Any,
                   scale: float, process_var: float, walk_var: float, floor: float
                   ) -> tuple[Any, Any, Any, Any]:
    """One EKF prediction of (f, theta) under the scenario's ``drive``, with the rate factor
    ``scale`` = exp(mu_theta - theta_0) and the fault's marginal N(``mean``, ``var``), its
    covariance ``cov`` with theta and theta's variance ``theta_var``.  Held at ``floor``;
    returns the next (mean, var, cov, theta_var).  Arrays broadcast (one entry per plan)."""
    m_next, d_f, d_theta = transition(linearize, mean, var, drive, scale)
    v_next = d_f * d_f * var + 2.0 * d_f * d_theta * cov + d_theta * d_theta * theta_var \
        + process_var
    c_next = d_f * cov + d_theta * theta_var
    share = share_above(m_next, v_next, floor)
    m_held, v_held = censored_moments(m_next, v_next, floor)
    return m_held, v_held, c_next * share, theta_var + walk_var


def adaptive_predict(model: Any, mean0: float, var0: float, cov0: float, theta_var0: float,
                     scale: float, walk_var: float, drives: np.ndarray, n_ticks: np.ndarray,
                     z_alpha: float) -> Prediction:
    """The joint Gaussian of (f, theta) along every plan (``drives`` (n, T), plan k using its
    first ``n_ticks[k]`` columns), one vectorised step per tick; the fault's marginal at each
    plan's end, its FVaR = mu + z_alpha sigma and the first tick at which that reaches the
    critical fault (-1: never within the plan)."""
    drives = np.atleast_2d(np.asarray(drives, dtype=float))
    n, horizon = drives.shape
    n_ticks = np.asarray(n_ticks)
    mean = np.full(n, float(mean0))
    var = np.full(n, float(var0))
    cov = np.full(n, float(cov0))
    theta_var = float(theta_var0)  # the same for every plan still running
    rul = np.full(n, -1, dtype=np.int64)
    critical = model.critical
    for t in range(min(horizon, int(n_ticks.max(initial=0)))):
        active = t < n_ticks
        m, v, c, theta_var = augmented_step(model.linearize, mean, var, cov, theta_var,
                                            drives[:, t], scale, model.process_var, walk_var,
                                            model.floor)
        mean = np.where(active, m, mean)
        var = np.where(active, v, var)
        cov = np.where(active, c, cov)
        hit = active & (rul < 0) & (mean + z_alpha * np.sqrt(var) >= critical)
        rul[hit] = t + 1
    return gaussian_prediction(mean, var, rul, z_alpha, critical)


class AdaptivePrognoser:
    """Augmented-state EKF over (f, log p1) and its prognosis (the Paris law only)."""

    name = "adaptive"
    params = {
        "p1_log_sd": Param(0.7, "prior standard deviation of log p1 around fault.p1 (0: p1 "
                           "known, the plain EKF)", ge=0.0),
        "p1_walk_var": Param(1e-5, "variance of the random walk of log p1 in one health tick "
                             "(lets the estimate follow a p1 that drifts)", ge=0.0),
    }

    @staticmethod
    def check_scenario(scenario: Any, registry: Any) -> tuple[str, str] | None:
        """The adaptive prognoser learns the Paris law's p1: refuse other fault models."""
        from missionsim.health.paris import ParisLaw

        factory = registry.component("fault_model", scenario.fault.model)
        if isinstance(factory, type) and issubclass(factory, ParisLaw):
            return None
        return ("prognosis.method", f'"adaptive" learns the Paris law\'s p1; fault.model = '
                f'"{scenario.fault.model}" is not the Paris law (use "ekf" or "particle")')

    def __init__(self, fault_model: Any, scenario: Any) -> None:
        self.model = fault_model
        self._linearize = tick_linearizer(fault_model)
        own = param_values(scenario.prognosis, self.params)
        self.walk_var = float(own["p1_walk_var"])
        self.z_alpha = normal_quantile(scenario.prognosis.risk)
        self.measurement_var = float(scenario.health.measurement_var)
        self.floor = float(fault_model.floor)
        self.theta0 = math.log(float(fault_model.p1))
        #: the estimate: the fault's mean and variance, theta's mean and variance, their
        #: covariance
        self._mean = float(fault_model.initial_mean)
        self._var = float(fault_model.initial_var)
        self.theta = self.theta0
        self.theta_var = float(own["p1_log_sd"]) ** 2
        self.cov = 0.0
        self._hold()

    @property
    def mean(self) -> float:
        return self._mean

    @property
    def var(self) -> float:
        return self._var

    @property
    def p1(self) -> float:
        """The posterior mean of p1, E[exp(theta)] of the Gaussian theta."""
        return math.exp(self.theta + 0.5 * self.theta_var)

    def predict_tick(self, drive: float) -> None:
        scale = math.exp(self.theta - self.theta0)
        m, v, c, tv = augmented_step(self._linearize, self._mean, self._var, self.cov,
                                     self.theta_var, float(drive), scale,
                                     self.model.process_var, self.walk_var, -math.inf)
        self._mean, self._var, self.cov, self.theta_var = float(m), float(v), float(c), tv
        self._hold()

    def update(self, measurement: float) -> None:
        s = self._var + self.measurement_var
        innovation = float(measurement) - self._mean
        gain_f, gain_theta = self._var / s, self.cov / s
        self._mean += gain_f * innovation
        self.theta += gain_theta * innovation
        self.theta_var -= gain_theta * self.cov
        self._var *= self.measurement_var / s
        self.cov *= self.measurement_var / s
        self._hold()

    def _hold(self) -> None:
        """The fault's marginal held at the floor, and its covariance with theta scaled by the
        share above it (nothing to do while it is more than 9 sd above the floor)."""
        if self.floor == -math.inf:
            return
        gap, var = self._mean - self.floor, max(self._var, 0.0)
        if gap > 0.0 and gap * gap > 81.0 * var:
            return
        share = float(share_above(self._mean, var, self.floor))
        held_mean, held_var = censored_moments(self._mean, var, self.floor)
        self._mean, self._var = float(held_mean), float(held_var)
        self.cov *= share

    def predict(self, drives: np.ndarray, n_ticks: np.ndarray) -> Prediction:
        return adaptive_predict(self.model, self._mean, self._var, self.cov, self.theta_var,
                                math.exp(self.theta - self.theta0), self.walk_var, drives,
                                n_ticks, self.z_alpha)


@hookimpl
def missionsim_register_prognosers(register: Any) -> None:
    register("adaptive", AdaptivePrognoser)
