"""The contract of a health model given as its equations (several states measured through
outputs, :class:`missionsim.contracts.HealthModel`): :func:`check_health_model`."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from missionsim.testing.common import (
    PAPER_SPEEDS,
    PAPER_TERRAINS,
    _drives,
    _with_defaults,
    fault_config,
    paper_load,
)
from missionsim.testing.faults import check_drive


def check_health_model(factory: Callable[[Any], Any], config: Any = None, *, dt: float = 1.0,
                       fails_within: int | None = 100_000, seed: int = 0,
                       samples: int = 4000) -> Any:
    """Check a health model given as its equations against the contract.

    ``factory(config)`` builds the model (``config``: a FaultConfig, or a dict of keys; by
    default the built-in defaults with the model's declared keys); ``dt`` is the health tick.
    ``fails_within``: the number of ticks at the heaviest paper load within which the model
    must meet an event's threshold from its initial state (None: a model that never fails
    under load is not checked for it).  Checks: the names; the initial state and the process
    noise covariance (symmetric, positive semi-definite, of the states' size); the drive and
    the damage proxy (finite, >= 0, zero for no time, additive over pieces, monotone in load
    and duration); every equation broadcasts over leading axes and gives, row by row, the
    numbers of single states; the limits are idempotent; the model's own Jacobians (where it
    has them) equal central differences; the noisy step is the transition plus zero-mean
    noise of covariance ``process_cov`` (``samples`` draws, where the limits do not bind);
    event states lie in [0, 1] and the health indicator is where the planner expects it (at
    least ``critical`` once a threshold is met, below it at the start); and the state EKF and
    particle filter (:mod:`missionsim.health.ekf`, :mod:`missionsim.health.particle`) predict
    the health indicator of a plan as a brute-force Monte Carlo of the noisy step does.  Every
    failure message prints the values it compared.  Returns the model.
    """
    from missionsim.health import equations

    if isinstance(config, dict):
        config = fault_config(factory, **config)
    config = fault_config(factory) if config is None else _with_defaults(config, factory)
    model = factory(config)
    rng = np.random.default_rng(seed)
    for attr in ("name", "states", "inputs", "outputs", "events", "critical", "floor"):
        assert hasattr(model, attr), f"health model lacks attribute {attr!r}"
    for attr in ("states", "inputs", "outputs", "events"):
        names = tuple(getattr(model, attr))
        assert names and all(isinstance(n, str) for n in names), \
            f"{attr} must be a non-empty tuple of names, got {names!r}"
        assert len(set(names)) == len(names), f"{attr} has a name twice: {names!r}"
    n_x, n_u, n_z, n_e = (len(model.states), len(model.inputs), len(model.outputs),
                          len(model.events))
    critical = float(model.critical)
    assert math.isfinite(critical), f"critical must be a finite number, got {critical!r}"
    mean, cov = (np.asarray(a, dtype=float) for a in model.initialize())
    assert mean.shape == (n_x,), f"initialize() mean must be ({n_x},), got {mean.shape}"
    _check_covariance(cov, n_x, "initialize() covariance")
    q = np.atleast_2d(np.asarray(model.process_cov(dt), dtype=float))
    _check_covariance(q, n_x, f"process_cov({dt:g})")
    check_drive(model)

    loads = np.array([paper_load(te, v) for te in PAPER_TERRAINS for v in PAPER_SPEEDS])
    drives = _drives(model, loads, dt)
    u = np.asarray(model.tick_inputs(drives, dt), dtype=float)
    assert u.shape == (drives.size, n_u), \
        f"tick_inputs of {drives.size} drives must be ({drives.size}, {n_u}), got {u.shape}"
    assert np.all(np.isfinite(u)), f"tick_inputs must be finite, got {u}"
    # states around the start, within the limits
    spread = np.sqrt(np.maximum(np.diag(cov), 0.0)) + 1e-3 * np.maximum(np.abs(mean), 1.0)
    x = np.asarray(model.apply_limits(mean + spread * rng.standard_normal((drives.size, n_x))),
                   dtype=float)
    np.testing.assert_array_equal(np.asarray(model.apply_limits(x), dtype=float), x,
                                  err_msg="apply_limits must be idempotent")
    _check_broadcast(model, x, u, dt, n_x, n_z, n_e)
    scale = equations.state_scale(model)
    _check_jacobians(model, x, u, dt, scale)
    _check_noise(model, mean, u[np.argmax(drives)], dt, q, samples, rng)
    h0 = float(model.health(mean))
    assert h0 < critical, f"the initial state's health indicator {h0:g} must be below " \
                          f"critical {critical:g}"
    if fails_within is not None:
        _check_failure(model, mean, u[np.argmax(drives)], dt, critical, fails_within)
    _check_filters(model, mean, cov, float(drives.max()), dt, seed, samples)
    return model


def _check_covariance(c: np.ndarray, n: int, what: str) -> None:
    assert c.shape == (n, n), f"{what} must be ({n}, {n}), got {c.shape}"
    assert np.all(np.isfinite(c)), f"{what} must be finite, got {c}"
    np.testing.assert_allclose(c, c.T, rtol=1e-12, atol=0, err_msg=f"{what} must be symmetric")
    low = float(np.linalg.eigvalsh(c).min()) if n else 0.0
    assert low >= -1e-12 * max(float(np.abs(c).max()), 1e-300), \
        f"{what} must be positive semi-definite: least eigenvalue {low:g}"



def _check_broadcast(model: Any, x: np.ndarray, u: np.ndarray, dt: float, n_x: int, n_z: int,
                     n_e: int) -> None:
    n = x.shape[0]
    shapes = {"next_state": (n, n_x), "output": (n, n_z), "event_state": (n, n_e),
              "threshold_met": (n, n_e), "health": (n,)}
    batch = {"next_state": model.next_state(x, u, dt), "output": model.output(x),
             "event_state": model.event_state(x), "threshold_met": model.threshold_met(x),
             "health": model.health(x)}
    for name, value in batch.items():
        got = np.shape(value)
        assert got == shapes[name], f"{name} of ({n}, {n_x}) states must be {shapes[name]}, " \
                                    f"got {got}"
    for k in (0, n // 2, n - 1):  # row by row: the numbers of single states
        one = {"next_state": model.next_state(x[k], u[k], dt), "output": model.output(x[k]),
               "event_state": model.event_state(x[k]), "health": model.health(x[k])}
        for name, value in one.items():
            np.testing.assert_allclose(np.asarray(value, dtype=float),
                                       np.asarray(batch[name], dtype=float)[k], rtol=1e-12,
                                       atol=1e-300,
                                       err_msg=f"{name} of one state != its row of a batch")
    # a (plans, particles, states) batch too
    x3 = np.repeat(x[None, :3], 2, axis=0)
    u3 = np.repeat(u[None, :3], 2, axis=0)
    got3 = np.shape(model.next_state(x3, u3, dt))
    assert got3 == (2, 3, n_x), f"next_state of (2, 3, {n_x}) states must keep the shape, " \
                                f"got {got3}"
    es = np.asarray(batch["event_state"], dtype=float)
    assert np.all((es >= 0.0) & (es <= 1.0)), f"event states must lie in [0, 1], got {es}"
    assert np.all(np.isfinite(np.asarray(batch["health"], dtype=float))), "health must be finite"


def _check_jacobians(model: Any, x: np.ndarray, u: np.ndarray, dt: float,
                     scale: np.ndarray) -> None:
    from missionsim.health import equations
    from missionsim.health.protocols import OutputJacobian, StateJacobian

    step = model.next_state
    if isinstance(model, StateJacobian):
        own = np.asarray(model.state_jacobian(x, u, dt), dtype=float)
        numeric = equations.numeric_jacobian(lambda y: step(y, u, dt), x, scale)
        np.testing.assert_allclose(own, numeric, rtol=1e-5, atol=1e-7,
                                   err_msg="state_jacobian != central differences of "
                                           "next_state")
    output = model.output
    if isinstance(model, OutputJacobian):
        own = np.asarray(model.output_jacobian(x), dtype=float)
        numeric = equations.numeric_jacobian(output, x, scale)
        np.testing.assert_allclose(own, numeric, rtol=1e-5, atol=1e-7,
                                   err_msg="output_jacobian != central differences of output")


def _check_noise(model: Any, mean: np.ndarray, u: np.ndarray, dt: float, q: np.ndarray,
                 samples: int, rng: np.random.Generator) -> None:
    from missionsim.health import equations

    start = np.repeat(mean[None, :], samples, axis=0)
    ub = np.repeat(u[None, :], samples, axis=0)
    expect = np.asarray(model.next_state(mean, u, dt), dtype=float)
    out = equations.noisy_step(model, start, ub, dt, rng)
    assert out.shape == start.shape, f"the noisy step must keep the shape {start.shape}, " \
                                     f"got {out.shape}"
    inside = np.all(np.asarray(model.apply_limits(out), dtype=float) == out, axis=1)
    sd = np.sqrt(np.maximum(np.diag(q), 0.0))
    lo, hi = expect - 6 * sd, expect + 6 * sd  # where no limit binds within 6 sd
    free = ((np.asarray(model.apply_limits(lo), dtype=float) == lo)
            & (np.asarray(model.apply_limits(hi), dtype=float) == hi))
    got = out.mean(axis=0)
    tol = 5.0 * sd / math.sqrt(samples) + 1e-9 * np.maximum(np.abs(expect), 1.0)
    bad = free & (np.abs(got - expect) > tol)
    assert not bad.any(), (f"the noisy step's mean {got} must be next_state {expect} "
                           f"(within {tol}) where the limits do not bind")
    if inside.all():
        var = out.var(axis=0)
        ok = np.where(np.diag(q) > 0, np.abs(var / np.where(np.diag(q) > 0, np.diag(q), 1.0)
                                              - 1.0) < 0.15, var <= 1e-18 * np.maximum(
                                                  np.abs(expect) ** 2, 1.0))
        assert ok.all(), f"the noisy step's variances {var} must be process_cov's diagonal " \
                         f"{np.diag(q)}"


def _check_failure(model: Any, mean: np.ndarray, u: np.ndarray, dt: float, critical: float,
                   ticks: int) -> None:
    x = np.asarray(mean, dtype=float)
    for _ in range(ticks):
        x = np.asarray(model.next_state(x, u, dt), dtype=float)
        if np.any(model.threshold_met(x)):
            h = float(model.health(x))
            assert h >= critical - 1e-9, (f"once a threshold is met the health indicator "
                                          f"({h:g}) must be at least critical ({critical:g})")
            return
    raise AssertionError(f"no event threshold met within {ticks} ticks at the heaviest paper "
                         f"load (health {float(model.health(x)):g}, critical {critical:g}); "
                         "pass fails_within=None for a model that does not fail under load")


def _check_filters(model: Any, mean: np.ndarray, cov: np.ndarray, drive: float, dt: float,
                   seed: int, samples: int) -> None:
    """The state EKF and particle filter against a brute-force Monte Carlo of the noisy step:
    the health indicator's mean after a plan of 30 ticks at the heaviest load."""
    import missionsim
    from missionsim.health import equations
    from missionsim.health.ekf import StateEKF
    from missionsim.health.particle import StateParticles

    rng = np.random.default_rng(seed + 1)
    T = 30
    x = mean + rng.standard_normal((samples, mean.size)) @ np.linalg.cholesky(
        cov + 1e-300 * np.eye(mean.size)).T if np.any(cov) else np.repeat(mean[None], samples, 0)
    x = np.asarray(model.apply_limits(x), dtype=float)
    u = np.asarray(model.tick_inputs(np.full(samples, drive), dt), dtype=float)
    for _ in range(T):
        x = equations.noisy_step(model, x, u, dt, rng)
    h = np.asarray(model.health(x), dtype=float)
    mc_mean, mc_se = float(h.mean()), float(h.std() / math.sqrt(samples))
    sc = missionsim.load_scenario({"name": "kit", "health": {"dt": dt},
                                   "prognosis": {"particles": 1000}})
    drives = np.full((1, T), drive)
    n_ticks = np.array([T])
    ekf = StateEKF(model, sc).predict(drives, n_ticks)
    pf = StateParticles(model, sc)
    pf.seed(np.random.default_rng(seed + 2))
    part = pf.predict(drives, n_ticks)
    spread = float(h.std())
    ekf_tol = 0.1 * spread + 4 * mc_se + 1e-9
    assert abs(float(ekf.mean[0]) - mc_mean) <= ekf_tol, (
        f"the state EKF's predicted health {float(ekf.mean[0]):.6g} must be the Monte Carlo "
        f"mean {mc_mean:.6g} within {ekf_tol:.3g}")
    pf_tol = 4 * math.hypot(mc_se, spread / math.sqrt(1000)) + 1e-9
    assert abs(float(part.mean[0]) - mc_mean) <= pf_tol, (
        f"the state particle filter's predicted health {float(part.mean[0]):.6g} must be the "
        f"Monte Carlo mean {mc_mean:.6g} within {pf_tol:.3g}")
