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

from missionsim.health import equations
from missionsim.health import filter_kernels as loops
from missionsim.health.base import (
    Prediction,
    censor1,
    censored_moments,
    gaussian_extras,
    normal_cdf,
    normal_quantile,
)
from missionsim.health.equations import warn_old_name
from missionsim.health.protocols import (
    CompiledEKF,
    CompiledLinearizeTick,
    compiled_equation,
    implements,
    uses_kernel,
)
from missionsim.hookspecs import hookimpl
from missionsim.params import Param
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
    """EKF estimator and EKF prognosis (the paper's choice).

    The estimator's tick runs the scalar EKF in floats (``prognosis.implementation =
    "compiled"``, the default: the model's compiled ``linearize`` and no arrays), or filterpy's
    :class:`~filterpy.kalman.ExtendedKalmanFilter` (``"filterpy"``, the reference: the same
    numbers in the same order of operations; tests compare the two)."""

    name = "ekf"
    params = {
        "implementation": Param("compiled", "how the estimator's tick runs: the scalar EKF in "
                                "floats, or filterpy's ExtendedKalmanFilter (the reference)",
                                choices=("compiled", "filterpy")),
    }

    def __new__(cls, fault_model: Any = None, scenario: Any = None) -> Any:
        """A model given as its equations (several states) gets the :class:`StateEKF`."""
        # (without arguments: copy and pickle make the instance, then set its state)
        if cls is EKFPrognoser and fault_model is not None and equations.has_states(fault_model):
            return StateEKF(fault_model, scenario)
        return super().__new__(cls)

    def __init__(self, fault_model: Any, scenario: Any) -> None:
        self.model = fault_model
        self._linearize = tick_linearizer(fault_model)
        #: the compiled equation itself, called with floats (what _tick does, one call fewer)
        self._equation = (self._linearize.args if isinstance(self._linearize, functools.partial)
                          and self._linearize.func is _tick else None)
        self.z_alpha = normal_quantile(scenario.prognosis.risk)  # the Gaussian alpha-quantile
        self.measurement_var = float(scenario.health.measurement_var)
        self.floor = float(fault_model.floor)
        self.q = float(fault_model.process_var)
        implementation = dict(getattr(scenario.prognosis, "params", ()) or ()).get(
            "implementation", "compiled")
        self.filter: Any = None
        if implementation == "filterpy":
            self.filter = _fault_ekf_class()()
            self.filter.Q = np.array([[self.q]])
            self.filter.R = np.array([[self.measurement_var]])
        self._set(*self._held(float(fault_model.initial_mean), float(fault_model.initial_var)))

    def _set(self, mean: float, var: float) -> None:
        self._m, self._v = mean, var
        if self.filter is not None:
            self.filter.x = np.array([[mean]])
            self.filter.P = np.array([[var]])

    @property
    def mean(self) -> float:
        return self._m

    @property
    def var(self) -> float:
        return self._v

    def predict_tick(self, drive: float) -> None:
        if self._equation is not None:  # floats in, floats out
            equation, params = self._equation
            x_next, jac = equation(self._m, self._v, float(drive), params)
            if self.filter is None:  # filterpy's P = F P F' + Q, in its order; held inline
                var = jac * self._v * jac + self.q
                gap = x_next - self.floor
                if gap > 0.0 and gap * gap > 81.0 * max(var, 0.0):  # _held's clear case
                    self._m, self._v = x_next, var
                else:
                    self._m, self._v = self._held(x_next, var)
                return
        else:
            x_next, jac = self._linearize(self._m, self._v, drive)
            x_next, jac = float(x_next), float(jac)
        if self.filter is not None:
            self.filter._x_next = x_next
            self.filter.F = np.array([[jac]])
            self.filter.predict()
            mean, var = float(self.filter.x[0, 0]), float(self.filter.P[0, 0])
        else:  # filterpy's P = F P F' + Q, in its order
            mean, var = x_next, jac * self._v * jac + self.q
        self._set(*self._held(mean, var))

    def update(self, measurement: float) -> None:
        if self.filter is not None:
            self.filter.update(np.array([[measurement]]), _h_jacobian, _hx)
            mean, var = float(self.filter.x[0, 0]), float(self.filter.P[0, 0])
        else:  # filterpy's update with H = 1, in its order (Joseph form)
            m, v, r = self._m, self._v, self.measurement_var
            gain = v * (1.0 / (v + r))
            mean = m + gain * (float(measurement) - m)
            keep = 1.0 - gain
            var = keep * v * keep + gain * r * gain
            gap = mean - self.floor
            if gap > 0.0 and gap * gap > 81.0 * max(var, 0.0):  # _held's clear case, inline
                self._m, self._v = mean, var
                return
        self._set(*self._held(mean, var))

    def _held(self, mean: float, var: float) -> tuple[float, float]:
        """The moments of the estimate held at the fault model's floor (itself while it is
        more than 9 standard deviations above the floor)."""
        if self.floor == -math.inf:
            return mean, var
        gap = mean - self.floor
        if gap > 0.0 and gap * gap > 81.0 * max(var, 0.0):
            return mean, var
        return censor1(gap + self.floor, max(var, 0.0), self.floor)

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
    extras = gaussian_extras(mean, var, normal_cdf(z_alpha), critical)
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


class StateEKF:
    """The extended Kalman filter of a health model given as its equations (several states
    measured through outputs, :class:`missionsim.contracts.HealthModel`).

    Estimation: x' = next_state(x, u, dt), P' = F P F' + Q with F the transition's Jacobian
    (the model's, or by central differences); the update with the outputs' Jacobian H and the
    measurement noise R (Joseph form), the state then held within the model's limits.
    Prognosis: the same prediction step along every plan at once (states (n, n_x),
    covariances (n, n_x, n_x)); the health indicator h(x) of each plan is Gaussian by the
    delta method, mean h(x) and variance g P g' (g = dh/dx), FVaR = mean + z_alpha sd, and the
    RUL the first tick at which that quantile reaches the model's critical value.
    """

    name = "ekf"

    def __init__(self, model: Any, scenario: Any) -> None:
        self.model = model
        self.dt = float(scenario.health.dt)
        self.z_alpha = normal_quantile(scenario.prognosis.risk)
        mean, cov = model.initialize()
        self.x = np.array(mean, dtype=float).reshape(-1)
        self.P = np.array(cov, dtype=float).reshape(self.x.size, self.x.size)
        self.Q = np.atleast_2d(np.asarray(model.process_cov(self.dt), dtype=float))
        self.R = np.diag(equations.measurement_variances(model, scenario.health))
        self.scale = equations.state_scale(model)

    @property
    def state_mean(self) -> np.ndarray:
        return self.x

    @property
    def state_cov(self) -> np.ndarray:
        return self.P

    @property
    def mean(self) -> float:
        return float(self.model.health(self.x))

    @property
    def var(self) -> float:
        g = equations.health_gradient(self.model, self.x, self.scale)
        return float(max(g @ self.P @ g, 0.0))

    def predict_tick(self, drive: float) -> None:
        u = np.asarray(self.model.tick_inputs(np.asarray(float(drive)), self.dt), dtype=float)
        F = equations.transition_jacobian(self.model, self.x, u, self.dt, self.scale)
        self.x = np.asarray(self.model.next_state(self.x, u, self.dt), dtype=float)
        self.P = F @ self.P @ F.T + self.Q

    def update(self, measurement: Any) -> None:
        z = np.atleast_1d(np.asarray(measurement, dtype=float))
        H = equations.output_jacobian(self.model, self.x, self.scale)
        y = z - np.asarray(self.model.output(self.x), dtype=float)
        S = H @ self.P @ H.T + self.R
        K = np.linalg.solve(S, H @ self.P).T  # P H' S^-1 (S and P symmetric)
        self.x = np.asarray(self.model.apply_limits(self.x + K @ y), dtype=float)
        A = np.eye(self.x.size) - K @ H
        self.P = A @ self.P @ A.T + K @ self.R @ K.T

    def predict(self, drives: np.ndarray, n_ticks: np.ndarray) -> Prediction:
        return state_ekf_predict(self.model, self.x, self.P, drives, n_ticks, self.dt,
                                 self.z_alpha, self.scale)


def state_ekf_predict(model: Any, x0: np.ndarray, P0: np.ndarray, drives: np.ndarray,
                      n_ticks: np.ndarray, dt: float, z_alpha: float,
                      scale: np.ndarray | None = None) -> Prediction:
    """The EKF prediction of every plan for a model given as its equations: ``drives`` (n, T)
    and ``n_ticks`` (n,) as in :meth:`Prognoser.predict`; a :class:`Prediction` of the health
    indicator at each plan's end."""
    drives = np.atleast_2d(np.asarray(drives, dtype=float))
    n_ticks = np.asarray(n_ticks, dtype=np.int64)
    n, horizon = drives.shape
    critical = float(model.critical)
    Q = np.atleast_2d(np.asarray(model.process_cov(dt), dtype=float))
    order = np.argsort(-n_ticks, kind="stable")  # the plans still running form a prefix
    counts = n_ticks[order]
    d = drives[order]
    x = np.repeat(np.asarray(x0, dtype=float)[None, :], n, axis=0)
    P = np.repeat(np.asarray(P0, dtype=float)[None, :, :], n, axis=0)
    rul = np.full(n, -1, dtype=np.int64)
    h, vh = _health_moments(model, x, P, scale)
    for t in range(min(horizon, int(counts.max(initial=0)))):
        m = int(np.searchsorted(-counts, -t, side="left"))  # plans with n_ticks > t
        xs, Ps = x[:m], P[:m]
        u = np.asarray(model.tick_inputs(d[:m, t], dt), dtype=float)
        F = equations.transition_jacobian(model, xs, u, dt, scale)
        xs[:] = np.asarray(model.next_state(xs, u, dt), dtype=float)
        Ps[:] = F @ Ps @ np.swapaxes(F, -1, -2) + Q
        h[:m], vh[:m] = _health_moments(model, xs, Ps, scale)
        hit = (rul[:m] < 0) & (h[:m] + z_alpha * np.sqrt(vh[:m]) >= critical)
        rul[:m][hit] = t + 1
    out = np.empty_like(order)
    out[order] = np.arange(n)  # the sorted row of each plan
    return gaussian_prediction(h[out], vh[out], rul[out], z_alpha, critical)


def _health_moments(model: Any, x: np.ndarray, P: np.ndarray,
                    scale: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """Mean and variance of the health indicator of N(x, P), row by row (delta method)."""
    g = equations.health_gradient(model, x, scale)
    var = np.einsum("ni,nij,nj->n", g, P, g)
    return np.asarray(model.health(x), dtype=float), np.maximum(var, 0.0)
