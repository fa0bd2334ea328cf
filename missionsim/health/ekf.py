"""Extended Kalman filter estimation and prognosis of a scalar fault (docs/reference.md §2.5).

Estimation runs filterpy's :class:`~filterpy.kalman.ExtendedKalmanFilter` with the fault model's
guarded linearisation; prognosis runs the same prediction step along each candidate plan's
per-tick drives without updates, vectorised over the plans.  Both respect the fault model's
floor: after every prediction and update the Gaussian is replaced by the moments of the fault
held at the floor (:func:`~missionsim.health.base.censored_moments`), as the truth is.

A fault model's compiled ``linearize`` (:class:`~missionsim.health.protocols.CompiledEquations`)
replaces the plain numpy step when it applies to the model: the estimator's tick calls it, and
the prediction runs the filter's compiled loop over it
(:func:`missionsim.health.filter_kernels.ekf_predict`).
"""

from __future__ import annotations

import functools
import math
from typing import Any

import numpy as np
from scipy.special import ndtr, ndtri

from missionsim.health import filter_kernels as loops
from missionsim.health.base import Prediction, censor1, censored_moments, gaussian_extras
from missionsim.health.equations import warn_old_name
from missionsim.health.protocols import (
    CompiledEKF,
    CompiledLinearizeTick,
    compiled_equation,
    implements,
    uses_kernel,
)
from missionsim.hookspecs import hookimpl
from missionsim.threads import work_threads

_H = np.array([[1.0]])
_H.setflags(write=False)


def _h_jacobian(x: np.ndarray) -> np.ndarray:
    return _H  # the fault is measured directly: H = [[1]] (read-only, shared)


def _hx(x: np.ndarray) -> np.ndarray:
    return x


@functools.cache
def _fault_ekf_class() -> type:
    """filterpy's EKF with the nonlinear state transition supplied per tick (defined on first
    use: filterpy imports scipy.stats, which registering the plugin does not need)."""
    from filterpy.kalman import ExtendedKalmanFilter

    class FaultEKF(ExtendedKalmanFilter):
        def __init__(self) -> None:
            super().__init__(dim_x=1, dim_z=1)
            self._x_next = 0.0

        def predict_x(self, u: Any = 0) -> None:  # filterpy calls this before P = F P F' + Q
            self.x = np.array([[self._x_next]])

    return FaultEKF


def tick_linearizer(fault_model: Any) -> Any:
    """The model's ``linearize`` of one scalar state, for a filter's health tick: its compiled
    equation when that applies to the model (the same numbers)."""
    equation = compiled_equation(fault_model, "linearize")
    if equation is not None:
        params = np.ascontiguousarray(fault_model.equation_parameters(), dtype=np.float64)
        return functools.partial(_tick, equation, params)
    if implements(fault_model, CompiledLinearizeTick) and uses_kernel(fault_model,
                                                                     "linearize_tick"):
        warn_old_name(fault_model, "linearize_tick", "declare compiled_equations instead")
        return fault_model.linearize_tick
    return fault_model.linearize


def _tick(equation: Any, params: np.ndarray, mean: float, var: float,
          drive: float) -> tuple[float, float]:
    return equation(float(mean), float(var), float(drive), params)


class EKFPrognoser:
    """EKF estimator and EKF prognosis (the paper's choice)."""

    name = "ekf"

    def __init__(self, fault_model: Any, scenario: Any) -> None:
        self.model = fault_model
        self._linearize = tick_linearizer(fault_model)
        self.z_alpha = float(ndtri(scenario.prognosis.risk))  # the Gaussian alpha-quantile
        self.measurement_var = float(scenario.health.measurement_var)
        self.floor = float(fault_model.floor)
        self.filter = _fault_ekf_class()()
        self.filter.x = np.array([[float(fault_model.initial_mean)]])
        self.filter.P = np.array([[float(fault_model.initial_var)]])
        self._hold()
        self.filter.Q = np.array([[fault_model.process_var]])
        self.filter.R = np.array([[self.measurement_var]])

    @property
    def mean(self) -> float:
        return float(self.filter.x[0, 0])

    @property
    def var(self) -> float:
        return float(self.filter.P[0, 0])

    def predict_tick(self, drive: float) -> None:
        x_next, jac = self._linearize(self.mean, self.var, drive)
        self.filter._x_next = float(x_next)
        self.filter.F = np.array([[float(jac)]])
        self.filter.predict()
        self._hold()

    def update(self, measurement: float) -> None:
        self.filter.update(np.array([[measurement]]), _h_jacobian, _hx)
        self._hold()

    def _hold(self) -> None:
        """Replace the estimate by the moments of itself held at the fault model's floor
        (nothing to do while it is more than 9 standard deviations above the floor)."""
        if self.floor == -math.inf:
            return
        gap = float(self.filter.x[0, 0]) - self.floor
        var = max(float(self.filter.P[0, 0]), 0.0)
        if gap > 0.0 and gap * gap > 81.0 * var:
            return
        mean, var = censor1(gap + self.floor, var, self.floor)
        self.filter.x = np.array([[mean]])
        self.filter.P = np.array([[var]])

    def predict(self, drives: np.ndarray, n_ticks: np.ndarray) -> Prediction:
        return ekf_predict(self.model, self.mean, self.var, drives, n_ticks, self.z_alpha)


def ekf_predict(model: Any, mean0: float, var0: float, drives: np.ndarray, n_ticks: np.ndarray,
                z_alpha: float) -> Prediction:
    """Run the EKF prediction step along every plan at once (no updates).

    ``drives`` is (n, T); plan k uses its first ``n_ticks[k]`` columns.  Returns the moments and
    the Gaussian alpha-quantile mu + z_alpha sigma at each plan's end, and the first tick at which
    that quantile reaches the critical fault.  The filter's compiled loop runs over the model's
    compiled ``linearize`` when it applies to the model
    (:func:`~missionsim.health.protocols.compiled_equation`), else :func:`ekf_predict_reference`.
    """
    drives = np.atleast_2d(np.asarray(drives, dtype=float))
    n_ticks = np.asarray(n_ticks)
    critical = model.critical
    if compiled_equation(model, "linearize") is not None:  # decided once per class
        args = (float(mean0), float(var0), np.ascontiguousarray(drives, dtype=np.float64),
                np.ascontiguousarray(n_ticks, dtype=np.int64), float(model.process_var),
                float(critical), float(z_alpha), float(model.floor))
        params = np.ascontiguousarray(model.equation_parameters(), dtype=np.float64)
        mean, var, rul = loops.run_ekf_predict(model.compiled_equations, params,
                                               work_threads(drives.size), *args)
        return gaussian_prediction(mean, var, rul, z_alpha, critical)
    if implements(model, CompiledEKF) and uses_kernel(model, "ekf_predict"):  # deprecated
        warn_old_name(model, "ekf_predict", "declare compiled_equations instead")
        mean, var, rul = model.ekf_predict(mean0, var0, drives, n_ticks, z_alpha)
        return gaussian_prediction(mean, var, rul, z_alpha, critical)
    return ekf_predict_reference(model, mean0, var0, drives, n_ticks, z_alpha)


def gaussian_prediction(mean: np.ndarray, var: np.ndarray, rul: np.ndarray, z_alpha: float,
                        critical: float) -> Prediction:
    """A :class:`Prediction` of Gaussian end-of-plan faults, FVaR = mu + z_alpha sigma, with the
    Gaussian ``cvar``, ``exceed`` and ``censored_fraction``."""
    extras = gaussian_extras(mean, var, float(ndtr(z_alpha)), critical)
    return Prediction(mean=mean, var=var, fvar=mean + z_alpha * np.sqrt(var), rul_ticks=rul,
                      **extras)


def ekf_predict_reference(model: Any, mean0: float, var0: float, drives: np.ndarray,
                          n_ticks: np.ndarray, z_alpha: float) -> Prediction:
    """The plain version of :func:`ekf_predict` for any fault model: one numpy step per tick,
    each held at the model's floor.

    The compiled loop over a model's compiled ``linearize`` gives the same results (tests
    compare them).
    """
    drives = np.atleast_2d(np.asarray(drives, dtype=float))
    n, horizon = drives.shape
    n_ticks = np.asarray(n_ticks)
    mean = np.full(n, float(mean0))
    var = np.full(n, float(var0))
    rul = np.full(n, -1, dtype=np.int64)
    q = model.process_var
    critical = model.critical
    for t in range(horizon):
        active = t < n_ticks
        m_next, jac = model.linearize(mean, var, drives[:, t])
        m_next, v_next = censored_moments(m_next, jac * jac * var + q, model.floor)
        mean = np.where(active, m_next, mean)
        var = np.where(active, v_next, var)
        hit = active & (rul < 0) & (mean + z_alpha * np.sqrt(var) >= critical)
        rul[hit] = t + 1
    return gaussian_prediction(mean, var, rul, z_alpha, critical)


@hookimpl
def missionsim_register_prognosers(register: Any) -> None:
    register("ekf", EKFPrognoser)
