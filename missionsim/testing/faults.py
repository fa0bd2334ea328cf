"""The contract of a fault model: :func:`check_fault_model`."""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
import pytest

from missionsim.health import filter_kernels as loops
from missionsim.health.ekf import tick_linearizer
from missionsim.health.protocols import (
    CompiledEKF,
    CompiledLinearizeTick,
    CompiledParticles,
    compiled_equation,
    undeclared_kernels,
    uses_kernel,
)
from missionsim.sections import FaultConfig
from missionsim.testing.common import (
    PAPER_SPEEDS,
    PAPER_TERRAINS,
    _drives,
    config_keys,
    paper_load,
    section_config,
    section_keys,
)


def _runs(model: Any, protocol: type, kernel: str) -> bool:
    """Whether a filter runs the model's own compiled ``kernel`` (declared by ``protocol``;
    the deprecated filter loops on a model)."""
    return isinstance(model, protocol) and uses_kernel(model, kernel)


def _compiled_ekf(model: Any) -> Callable[..., Any] | None:
    """The compiled EKF prediction a filter runs for ``model`` (the filter's loop over its
    compiled ``linearize``, or its own deprecated ``ekf_predict``), or None."""
    if compiled_equation(model, "linearize") is not None:
        def run(mean0: float, var0: float, drives: np.ndarray, n_ticks: np.ndarray,
                z: float) -> Any:
            params = np.ascontiguousarray(model.equation_parameters(), dtype=np.float64)
            return loops.run_ekf_predict(
                model.compiled_equations, params, 1, float(mean0), float(var0),
                np.ascontiguousarray(drives, dtype=np.float64),
                np.ascontiguousarray(n_ticks, dtype=np.int64), float(model.process_var),
                float(model.critical), float(z), float(model.floor))
        return run
    return model.ekf_predict if _runs(model, CompiledEKF, "ekf_predict") else None


def _compiled_particles(model: Any) -> Callable[..., Any] | None:
    """The compiled particle prediction a filter runs for ``model``, or None."""
    if compiled_equation(model, "mean_step") is not None:
        def run(start: np.ndarray, drives: np.ndarray, n_ticks: np.ndarray, noise: np.ndarray,
                critical: float) -> Any:
            params = np.ascontiguousarray(model.equation_parameters(), dtype=np.float64)
            return loops.run_particle_predict(
                model.compiled_equations, params, np.ascontiguousarray(start, dtype=np.float64),
                np.ascontiguousarray(drives, dtype=np.float64),
                np.ascontiguousarray(n_ticks, dtype=np.int64),
                np.ascontiguousarray(noise, dtype=np.float64), float(critical),
                float(model.floor))
        return run
    return model.particle_predict if _runs(model, CompiledParticles, "particle_predict") else None


def check_fault_model(factory: Callable[[Any], Any], fault: Mapping[str, Any] | None = None, *,
                      clear_of_zero: float = 20.0, static_without_load: bool = True,
                      seed: int = 0, config: Any = None) -> Any:
    """Check a fault model against the :class:`~missionsim.health.base.FaultModel` contract.

    ``factory(config)`` builds the model from the FaultConfig of ``fault``, a dict of
    ``[fault]`` keys (built-in or the model's own, as check_prognoser takes them; the rest at
    their defaults).  A FaultConfig, as ``fault`` or as the older ``config=``, is accepted for
    one release with a DeprecationWarning.  ``clear_of_zero`` is a fault level at which the
    model is smooth (finite differences and the EKF are checked there).  Pass
    ``static_without_load=False`` for a model that changes while the vehicle stands still.
    Checks: the drive and the damage proxy are finite, >= 0, zero for no time, additive over
    pieces and monotone in load and in duration; the noise-free end fault is monotone in the
    summed proxy (the proxy ranks plans as the model does, docs/reference.md §2.6);
    ``mean_step`` broadcasts, grows with the drive and matches ``truth_step`` on average with
    variance ``process_var``; ``linearize`` is finite near zero and equals ``mean_step`` and its
    derivative when clear of zero; the filters' compiled loops over the model's compiled
    equations (:func:`missionsim.health.protocols.compiled_equation`; or the deprecated
    compiled kernels a model declares in ``kernel_equations``), where they apply to the model,
    equal their numpy references.  Returns the model.
    """
    if config is not None:
        warnings.warn("check_fault_model: config= is deprecated; pass the [fault] keys as a "
                      "dict, fault={...}", DeprecationWarning, stacklevel=2)
        if fault is not None:
            raise TypeError("check_fault_model: pass fault= only (config= is its old name)")
        fault = config_keys(config) if isinstance(config, FaultConfig) else config
    keys = section_keys(fault, "fault", "check_fault_model")
    model = factory(section_config("fault", factory, **keys))
    for attr in ("name", "process_var", "critical", "initial_mean", "initial_var", "floor"):
        assert hasattr(model, attr), f"fault model lacks attribute {attr!r}"
    undeclared = undeclared_kernels(model)
    assert not undeclared, (f"compiled {', '.join(undeclared)} not declared in kernel_equations "
                            "(no filter runs it; see missionsim.health.protocols)")
    floor = model.floor
    assert isinstance(floor, (int, float)) and not math.isnan(floor), \
        f"floor must be a number (the fault's physical floor, or -inf), got {floor!r}"
    check_drive(model)
    _check_floor(model, seed)
    _check_proxy_ranks_plans(model, seed)
    _check_steps(model, clear_of_zero, static_without_load, seed)
    _check_linearize(model, clear_of_zero)
    _check_scalar_paths(model, clear_of_zero, seed)
    _check_compiled(model, clear_of_zero, seed)
    return model


def _at(L: np.ndarray, D: np.ndarray, where: np.ndarray) -> str:
    """The first (load, duration) where ``where`` holds, as text."""
    i = tuple(int(x[0]) for x in np.nonzero(where))
    return f"load {L[i]:.4g}, duration {D[i]:.4g}"


def _first(values: np.ndarray, where: np.ndarray) -> str:
    """The first value where ``where`` holds, with its index."""
    i = int(np.flatnonzero(where)[0])
    return f"{float(values.ravel()[i])!r} (entry {i})"


def _decrease(out: np.ndarray, L: np.ndarray, D: np.ndarray, axis: int,
              down: np.ndarray) -> str:
    """The first pair of grid points where the values decrease along ``axis``, as text."""
    i, j = (int(x[0]) for x in np.nonzero(down))
    a, b = (i, j), ((i + 1, j) if axis == 0 else (i, j + 1))
    return (f"{float(out[a])!r} at load {L[a]:.4g}, duration {D[a]:.4g} but "
            f"{float(out[b])!r} at load {L[b]:.4g}, duration {D[b]:.4g}")


def check_drive(model: Any) -> None:
    """The drive and the damage proxy of any model (scalar or given as its equations): finite,
    >= 0, zero for no time, monotone in load and duration, additive over pieces."""
    loads = np.array(sorted(paper_load(te, v) for te in PAPER_TERRAINS for v in PAPER_SPEEDS))
    durations = np.array([0.1, 0.5, 1.0, 2.5])
    L, D = np.meshgrid(loads, durations, indexing="ij")
    for what in ("drive", "proxy"):
        fn = getattr(model, what)
        out = np.asarray(fn(L, D), dtype=float)
        assert out.shape == L.shape, \
            f"{what} must broadcast elementwise: loads and durations {L.shape}, got {out.shape}"
        bad = ~(np.isfinite(out) & (out >= 0))
        assert not bad.any(), (f"{what} must be finite and >= 0: {what}({_at(L, D, bad)}) = "
                               f"{float(out[bad][0])!r}")
        none = np.asarray(fn(loads, np.zeros_like(loads)), dtype=float)
        assert np.allclose(none, 0.0), \
            f"{what} of no time must be 0: {what}(loads, 0) = {_first(none, none != 0)}"
        for axis, words in ((0, "load"), (1, "duration")):
            step = np.diff(out, axis=axis)
            later = out[1:] if axis == 0 else out[:, 1:]
            down = step < -1e-12 * np.abs(later)
            assert not down.any(), (
                f"{what} must not decrease with the {words}: {_decrease(out, L, D, axis, down)}")
        np.testing.assert_allclose(fn(loads, 0.3) + fn(loads, 0.7), fn(loads, 1.0), rtol=1e-9,
                                   atol=1e-300, err_msg=f"{what} must be additive over pieces")


def _check_floor(model: Any, seed: int) -> None:
    """The truth never goes below the floor: from at, below and just above it, with and without
    load, for arrays and for a mission's float."""
    floor = float(model.floor)
    if floor == -math.inf:
        return
    rng = np.random.default_rng(seed)
    sd = math.sqrt(max(model.process_var, 1e-4))
    starts = np.concatenate([np.full(5000, floor), floor - sd * rng.random(5000),
                             floor + sd * rng.random(5000)])
    for k in (0.0, float(_drives(model, [paper_load(0.75, 0.4)])[0])):
        out = np.asarray(model.truth_step(starts, k, rng), dtype=float)
        assert out.shape == starts.shape and np.all(out >= floor), \
            (f"truth_step must hold the fault at its floor {floor:g}: from starts at and near "
             f"it with drive {k:.4g}, min {out.min():.6g} (shape {out.shape}, in {starts.shape})")
        for f in (floor, floor + 0.1 * sd):
            for _ in range(200):
                x = float(model.truth_step(float(f), k, rng))
                assert x >= floor, (f"truth_step of a float went below the floor {floor:g}: "
                                    f"{x!r} from {f:g} with drive {k:.4g}")


def _check_proxy_ranks_plans(model: Any, seed: int) -> None:
    rng = np.random.default_rng(seed)
    loads = np.array([paper_load(te, v) for te in PAPER_TERRAINS for v in PAPER_SPEEDS])
    proxies, ends = [], []
    for _ in range(40):  # random plans of 30 one-second ticks
        profile = rng.choice(loads, size=30)
        proxies.append(float(np.sum(model.proxy(profile, np.ones(30)))))
        f = np.array(1.0)
        for k in _drives(model, profile):
            f = model.mean_step(f, k)
        ends.append(float(f))
    rank = lambda x: np.argsort(np.argsort(x))  # noqa: E731
    rho = np.corrcoef(rank(proxies), rank(ends))[0, 1]
    assert rho > 0.95, ("the summed damage proxy must rank plans like the noise-free end fault: "
                        f"Spearman correlation {rho:.3f} over 40 random plans, expected > 0.95")


def _check_steps(model: Any, clear: float, static: bool, seed: int) -> None:
    f = np.array([0.0, 0.5 * clear, clear, 2.0 * clear])
    k = _drives(model, [paper_load(0.55, 0.25)])[0]
    out = np.asarray(model.mean_step(f[None, :], np.array([[k], [2.0 * k]])))
    assert out.shape == (2, 4), \
        f"mean_step must broadcast (2, 1) drives over (1, 4) faults to (2, 4), got {out.shape}"
    assert np.all(np.isfinite(out)), f"mean_step must be finite: mean_step({f}, {k:.4g}) = {out}"
    assert np.all(out[1] >= out[0]) and np.all(out[0] >= f - 1e-12), \
        (f"mean_step must not decrease with the drive: from faults {f.tolist()}, drive "
         f"{k:.4g} gives {out[0].tolist()} and drive {2 * k:.4g} gives {out[1].tolist()}")
    if static:
        np.testing.assert_allclose(model.mean_step(f, 0.0), f, rtol=1e-12, atol=1e-12,
                                   err_msg="with no drive the noise-free fault must not change "
                                           "(actual: mean_step(f, 0), desired: f)")
    rng = np.random.default_rng(seed)
    n = 200_000
    start = np.full(n, clear)
    samples = np.asarray(model.truth_step(start, k, rng), dtype=float)
    assert samples.shape == (n,), \
        f"truth_step must keep the shape of the faults: ({n},) in, {samples.shape} out"
    expect = float(model.mean_step(np.array(clear), k))
    sd = math.sqrt(model.process_var)
    bound = 5 * sd / math.sqrt(n) + 1e-12
    assert abs(samples.mean() - expect) < bound, \
        (f"truth_step must be mean_step plus zero-mean noise: from {clear:g} with drive {k:.4g}, "
         f"the mean of {n} truth steps is {samples.mean():.6g}, mean_step gives {expect:.6g} "
         f"(allowed difference {bound:.3g}: 5 standard errors)")
    if model.process_var > 0:
        assert abs(samples.var() / model.process_var - 1.0) < 0.02, \
            (f"truth_step noise must have variance process_var: {samples.var():.6g} over {n} "
             f"steps, process_var {model.process_var:.6g} (allowed: within 2 %)")


def _check_linearize(model: Any, clear: float) -> None:
    k = _drives(model, [paper_load(0.55, 0.25)])[0]
    for mean, var in ((0.0, 0.01), (0.0, 0.0), (-0.5, 0.01), (1e-6, 1e-8)):
        m, jac = model.linearize(np.array([mean]), np.array([var]), np.array([k]))
        assert np.all(np.isfinite(m)) and np.all(np.isfinite(jac)), \
            (f"linearize must be finite near zero: linearize(mean {mean}, var {var}, drive "
             f"{k:.4g}) = ({m}, {jac})")
    f = np.array([clear, 2.0 * clear])
    m, jac = model.linearize(f, np.full(2, 1e-10), np.full(2, k))
    np.testing.assert_allclose(m, model.mean_step(f, k), rtol=1e-6,
                               err_msg="clear of zero with no spread, linearize's mean must be "
                                       "mean_step (actual: linearize, desired: mean_step)")
    h = 1e-4 * clear
    numeric = (model.mean_step(f + h, k) - model.mean_step(f - h, k)) / (2 * h)
    np.testing.assert_allclose(jac, numeric, rtol=1e-4,
                               err_msg="clear of zero, linearize's Jacobian must be d mean_step/df "
                                       "(actual: the Jacobian, desired: central differences)")


def _check_scalar_paths(model: Any, clear: float, seed: int) -> None:
    """A mission moves one scalar fault: ``truth_step`` of a float (and ``linearize_tick``,
    when the model has one) must give the numbers of the array versions."""
    k = _drives(model, [paper_load(0.55, 0.25)])[0]
    for f in (0.0, 0.5 * clear, clear):
        a = model.truth_step(float(f), float(k), np.random.default_rng(seed))
        b = model.truth_step(np.array(f), float(k), np.random.default_rng(seed))
        assert float(a) == _approx(float(b)), \
            (f"truth_step of a float ({float(a)!r}) != of an array ({float(b)!r}) from {f:g} "
             f"with drive {float(k):.4g} and the same generator")
    if (compiled_equation(model, "linearize") is not None
            or _runs(model, CompiledLinearizeTick, "linearize_tick")):
        tick = tick_linearizer(model)
        for mean, var in ((0.0, 0.01), (-0.5, 0.01), (0.5 * clear, 0.1), (clear, 1e-8)):
            m, jac = tick(mean, var, float(k))
            m0, jac0 = model.linearize(np.array([mean]), np.array([var]), np.array([k]))
            np.testing.assert_allclose([m, jac], [float(np.ravel(m0)[0]), float(np.ravel(jac0)[0])],
                                       rtol=1e-12, atol=1e-15,
                                       err_msg=f"linearize_tick != linearize at mean {mean}, "
                                               f"var {var} (actual: linearize_tick, desired: "
                                               "linearize)")


def _approx(value: float) -> Any:
    """Equality to 1e-12 (relative) in an assert."""

    return pytest.approx(value, rel=1e-12, abs=1e-15)


def _check_compiled(model: Any, clear: float, seed: int) -> None:
    from missionsim.health.ekf import ekf_predict_reference
    from missionsim.health.particle import particle_predict_reference

    rng = np.random.default_rng(seed)
    loads = rng.choice([paper_load(te, v) for te in PAPER_TERRAINS for v in PAPER_SPEEDS],
                       size=(6, 40))
    drives = _drives(model, loads.ravel()).reshape(loads.shape)
    n_ticks = np.array([40, 1, 17, 33, 40, 25])
    ekf = _compiled_ekf(model)
    if ekf is not None:
        for mean0, var0 in ((0.0, 0.01), (clear, 0.1)):
            mean, var, rul = ekf(mean0, var0, drives, n_ticks, 1.6448536269514722)
            ref = ekf_predict_reference(model, mean0, var0, drives, n_ticks, 1.6448536269514722)
            np.testing.assert_allclose(mean, ref.mean, rtol=1e-9, atol=1e-9,
                                       err_msg="compiled ekf_predict mean != reference")
            np.testing.assert_allclose(var, ref.var, rtol=1e-9, atol=1e-12,
                                       err_msg="compiled ekf_predict var != reference")
            np.testing.assert_array_equal(rul, ref.rul_ticks, "compiled ekf_predict RUL != reference")
    particles = _compiled_particles(model)
    if particles is not None:
        start = rng.normal(0.5 * clear, 0.5 * clear, 300)
        noise = math.sqrt(model.process_var) * rng.standard_normal((40, 300))
        critical = float(np.median(start)) * 3.0
        f, first = particles(start, drives, n_ticks, noise, critical)
        f_ref, first_ref = particle_predict_reference(model, start, drives, n_ticks, noise, critical)
        np.testing.assert_allclose(f, f_ref, rtol=1e-9, atol=1e-9,
                                   err_msg="compiled particle_predict != reference")
        np.testing.assert_array_equal(first, first_ref, "compiled particle_predict first "
                                      "passage != reference")
        if model.floor > -math.inf:  # particles at the floor, pushed down by noise
            near = float(model.floor) + 0.01 * rng.random(300)
            f, first = particles(near, 0.0 * drives, n_ticks, noise, critical)
            f_ref, _ = particle_predict_reference(model, near, 0.0 * drives, n_ticks, noise,
                                                  critical)
            assert np.all(f >= model.floor), \
                (f"compiled particle_predict must hold particles at the floor "
                 f"{float(model.floor):g}: min {float(np.min(f)):.6g}")
            np.testing.assert_allclose(f, f_ref, rtol=1e-9, atol=1e-12,
                                       err_msg="compiled particle_predict != reference at the "
                                               "floor")
