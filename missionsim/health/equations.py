"""Health models as equations (:class:`missionsim.contracts.HealthModel`): what the filters
need of any model, and the one-state equations of the scalar fault models.

A filter asks a model for its transition ``next_state(x, u, dt)``, its output ``output(x)``,
its health indicator ``health(x)`` and their Jacobians.  A model may give the Jacobians
(:class:`~missionsim.health.protocols.StateJacobian`,
:class:`~missionsim.health.protocols.OutputJacobian`); otherwise they are taken by central
differences here (:func:`numeric_jacobian`), vectorised over every leading axis.

:class:`OneStateEquations` is the one-state case: state ``fault``, input ``drive``, output
``fault``, event ``failure``, health = the fault, all derived from a scalar model's
``mean_step``, ``process_var``, ``floor`` and ``critical``
(:class:`missionsim.health.base.FaultModelBase` mixes it in).  A scalar model keeps its scalar
filters (:mod:`missionsim.health.ekf`, :mod:`missionsim.health.particle`); the state filters
run it too, and the contract kit checks that they agree.
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np

from missionsim.health.protocols import HealthGradient, OutputJacobian, StateJacobian, implements

#: the relative step of the central differences (cube root of the machine epsilon)
DIFF_STEP = 6e-6


def has_states(model: Any) -> bool:
    """Whether the filters run ``model`` through its state equations: it has several states,
    or no scalar ``mean_step`` (a model given only as its equations)."""
    states = getattr(model, "states", None)
    return (states is not None and len(states) > 1) or not callable(getattr(model, "mean_step",
                                                                            None))


def numeric_jacobian(fn: Any, x: np.ndarray, scale: np.ndarray | None = None) -> np.ndarray:
    """d fn(x) / dx by central differences: (..., m, n) for x (..., n) and fn(x) (..., m).

    The step of state j is ``DIFF_STEP * max(|x_j|, scale_j)`` (``scale``: the states' typical
    size, default 1), so that a state of size 1e4 and one of size 1e-3 are both resolved."""
    x = np.asarray(x, dtype=float)
    n = x.shape[-1]
    floor = np.ones(n) if scale is None else np.maximum(np.asarray(scale, dtype=float), 1e-300)
    h = DIFF_STEP * np.maximum(np.abs(x), floor)
    cols = []
    for j in range(n):
        step = np.zeros_like(x)
        step[..., j] = h[..., j]
        up = np.asarray(fn(x + step), dtype=float)
        down = np.asarray(fn(x - step), dtype=float)
        cols.append((up - down) / (2.0 * h[..., j:j + 1]))
    return np.stack(cols, axis=-1)


def state_scale(model: Any) -> np.ndarray:
    """The states' typical sizes for the difference steps: the model's ``state_scale`` when
    it has one, else |initial mean| + initial standard deviation (at least 1e-6)."""
    own = getattr(model, "state_scale", None)
    if own is not None:
        return np.asarray(own, dtype=float)
    mean, cov = model.initialize()
    return np.maximum(np.abs(np.asarray(mean, dtype=float))
                      + np.sqrt(np.maximum(np.diag(np.asarray(cov, dtype=float)), 0.0)), 1e-6)


def transition_jacobian(model: Any, x: np.ndarray, u: np.ndarray, dt: float,
                        scale: np.ndarray | None = None) -> np.ndarray:
    """d next_state / dx (..., n_x, n_x): the model's own, or by central differences."""
    if implements(model, StateJacobian):
        return np.asarray(model.state_jacobian(x, u, dt), dtype=float)
    return numeric_jacobian(lambda y: model.next_state(y, u, dt), x, scale)


def output_jacobian(model: Any, x: np.ndarray, scale: np.ndarray | None = None) -> np.ndarray:
    """d output / dx (..., n_z, n_x): the model's own, or by central differences."""
    if implements(model, OutputJacobian):
        return np.asarray(model.output_jacobian(x), dtype=float)
    return numeric_jacobian(model.output, x, scale)


def health_gradient(model: Any, x: np.ndarray, scale: np.ndarray | None = None) -> np.ndarray:
    """d health / dx (..., n_x): the model's own, or by central differences (the health
    indicator of a state model is often a clipped function of an output, e.g. 1 - a
    battery's event state)."""
    if implements(model, HealthGradient):
        return np.asarray(model.health_gradient(x), dtype=float)
    return numeric_jacobian(lambda y: np.asarray(model.health(y), dtype=float)[..., None], x,
                            scale)[..., 0, :]


def measurement_variances(model: Any, health_cfg: Any) -> np.ndarray:
    """The variance of each output's measurement noise: the model's ``measurement_var``
    (n_z,) when it has one, else ``health.measurement_var`` for every output."""
    own = getattr(model, "measurement_var", None)
    n_z = len(model.outputs)
    if own is None:
        return np.full(n_z, float(health_cfg.measurement_var))
    var = np.broadcast_to(np.asarray(own, dtype=float), (n_z,)).copy()
    return var


def noisy_step(model: Any, x: np.ndarray, u: np.ndarray, dt: float,
               rng: np.random.Generator) -> np.ndarray:
    """One tick with process noise: the model's own ``noisy_step`` (a ProgPy model draws its
    own noise), else ``apply_limits(next_state + N(0, process_cov(dt)))``."""
    own = getattr(model, "noisy_step", None)
    if callable(own):
        return np.asarray(own(x, u, dt, rng), dtype=float)
    x = np.asarray(x, dtype=float)
    mean = np.asarray(model.next_state(x, u, dt), dtype=float)
    chol = process_cholesky(model, dt)
    noise = rng.standard_normal(mean.shape) @ chol.T
    return np.asarray(model.apply_limits(mean + noise), dtype=float)


def process_cholesky(model: Any, dt: float) -> np.ndarray:
    """A square root L (L L' = Q) of one tick's process noise covariance; zero rows for
    states without noise (Q may be singular)."""
    q = np.atleast_2d(np.asarray(model.process_cov(dt), dtype=float))
    if np.count_nonzero(q - np.diag(np.diag(q))) == 0:
        return np.diag(np.sqrt(np.maximum(np.diag(q), 0.0)))
    w, v = np.linalg.eigh(q)
    return v * np.sqrt(np.maximum(w, 0.0))


class OneStateEquations:
    """The equations of a scalar fault model as a one-state :class:`HealthModel`.

    Needs the scalar model's ``mean_step(fault, drive)``, ``process_var``, ``floor``,
    ``critical``, ``initial_mean`` and ``initial_var``."""

    states: tuple[str, ...] = ("fault",)
    inputs: tuple[str, ...] = ("drive",)
    outputs: tuple[str, ...] = ("fault",)
    events: tuple[str, ...] = ("failure",)

    def initialize(self) -> tuple[np.ndarray, np.ndarray]:
        m: Any = self
        return np.array([float(m.initial_mean)]), np.array([[float(m.initial_var)]])

    def tick_inputs(self, drive: Any, dt: float) -> np.ndarray:
        return np.asarray(drive, dtype=float)[..., None]

    def next_state(self, x: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
        m: Any = self
        f = np.asarray(x, dtype=float)[..., 0]
        return np.maximum(m.mean_step(f, np.asarray(u, dtype=float)[..., 0]), m.floor)[..., None]

    def process_cov(self, dt: float) -> np.ndarray:
        m: Any = self
        return np.array([[float(m.process_var)]])

    def apply_limits(self, x: np.ndarray) -> np.ndarray:
        m: Any = self
        return np.maximum(np.asarray(x, dtype=float), m.floor)

    def output(self, x: np.ndarray) -> np.ndarray:
        return np.asarray(x, dtype=float)

    def output_jacobian(self, x: np.ndarray) -> np.ndarray:
        return np.ones(np.shape(x)[:-1] + (1, 1))

    def event_state(self, x: np.ndarray) -> np.ndarray:
        """1 - fault / critical, within [0, 1]."""
        m: Any = self
        return np.clip(1.0 - np.asarray(x, dtype=float) / float(m.critical), 0.0, 1.0)

    def threshold_met(self, x: np.ndarray) -> np.ndarray:
        m: Any = self
        return np.asarray(x, dtype=float) >= float(m.critical)

    def health(self, x: np.ndarray) -> np.ndarray:
        return np.asarray(x, dtype=float)[..., 0]


_WARNED: set[tuple[type, str]] = set()


def warn_old_name(model: Any, member: str, instead: str) -> None:
    """A DeprecationWarning, once per class, that ``model`` brings an old-style member."""
    key = (type(model), member)
    if key in _WARNED:
        return
    _WARNED.add(key)
    warnings.warn(f"{type(model).__name__}.{member} is a filter loop on the fault model, which "
                  f"missionsim 0.x runs for one more release: {instead} (docs/plugins.md, "
                  "Health models)", DeprecationWarning, stacklevel=3)

