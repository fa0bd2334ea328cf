"""Contract tests for missionsim plugin authors; also a pytest plugin (entry point ``pytest11``).

Call the checks from your own tests with your component::

    from missionsim.testing import check_fault_model, check_prognoser

    def test_my_fault_model_keeps_the_contract():
        check_fault_model(MyLaw)

    def test_my_prognoser_matches_monte_carlo():
        check_prognoser(MyPrognoser)

Each check raises ``AssertionError`` with a message saying which rule broke.  The oracles are
independent of the component under test: a brute-force Monte Carlo of the fault model's own truth
transition (:func:`monte_carlo`) for prognosers, finite differences and dense grids for fault
models.  Installing missionsim also installs the fixtures below into pytest:

- ``missionsim_use``: ``missionsim_use(plugin, ...)`` registers plugin objects (modules or
  instances with ``@hookimpl`` methods) for the rest of the test, as if they were installed;
- ``missionsim_small_scenario``: ``missionsim_small_scenario(**dotted)`` a validated, fast
  scenario (a 10 x 8 random map) with dotted overrides, e.g. ``{"fault.model": "mine"}``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Mapping
from typing import Any

import numpy as np
import pytest

from missionsim.health.protocols import (
    CompiledEKF,
    CompiledLinearizeTick,
    CompiledParticles,
    PrognosisTerm,
    SeededPrognoser,
    undeclared_kernels,
    uses_kernel,
)
from missionsim.hookspecs import hookimpl

#: The paper's loads L(te, v) = 50 (v te^0.2 + te v^0.5) on its terrains at its speeds.
PAPER_TERRAINS = (0.1, 0.35, 0.55, 0.75)
PAPER_SPEEDS = (0.2, 0.25, 0.4)


def paper_load(terrain: float, speed: float) -> float:
    """The paper's load (AIAA 2011-6294 eq. 14)."""
    return 50.0 * (speed * terrain ** 0.2 + terrain * speed ** 0.5)


#: A reference load profile, one load per health tick of 1 s: easy, hard, then medium terrain.
REFERENCE_LOADS = ([paper_load(0.1, 0.2)] * 20 + [paper_load(0.75, 0.4)] * 10
                   + [paper_load(0.35, 0.25)] * 30)


# ---- building components the way the engine does --------------------------------------------

def _with_defaults(config: Any, factory: Any) -> Any:
    """``config`` with the factory's declared keys (``params``) at their defaults where unset."""
    import dataclasses

    declared = dict(getattr(factory, "params", None) or {})
    given = dict(getattr(config, "params", ()) or ())
    values = tuple((k, given.get(k, p.default)) for k, p in declared.items())
    return dataclasses.replace(config, params=values) if declared else config


def fault_config(factory: Any = None, **keys: Any) -> Any:
    """A :class:`~missionsim.config.FaultConfig` with ``keys`` set (built-in or the model's own)."""
    import dataclasses

    from missionsim.config import FaultConfig

    builtin = {f.name for f in dataclasses.fields(FaultConfig)}
    own = {k: v for k, v in keys.items() if k not in builtin}
    cfg = FaultConfig(**{k: v for k, v in keys.items() if k in builtin},
                      params=tuple(own.items()))
    return _with_defaults(cfg, factory)


def scenario_for(fault: Any, prognoser: Any = None, **dotted: Any) -> Any:
    """A default :class:`~missionsim.config.Scenario` with ``fault`` (a FaultConfig) and dotted
    overrides of other sections (``{"prognosis.particles": 2000}``), built without validation so
    that unregistered components can be tested."""
    import dataclasses

    from missionsim.config import Scenario

    sc = Scenario(fault=fault)
    sections: dict[str, dict[str, Any]] = {}
    for key, value in dotted.items():
        section, name = key.split(".")
        sections.setdefault(section, {})[name] = value
    for section, values in sections.items():
        cfg = getattr(sc, section)
        builtin = {f.name for f in dataclasses.fields(cfg)}
        own = tuple((k, v) for k, v in values.items() if k not in builtin)
        cfg = dataclasses.replace(cfg, **{k: v for k, v in values.items() if k in builtin},
                                  **({"params": own} if own else {}))
        sc = dataclasses.replace(sc, **{section: cfg})
    if prognoser is not None:
        sc = dataclasses.replace(sc, prognosis=_with_defaults(sc.prognosis, prognoser))
    return sc


# ---- the oracle --------------------------------------------------------------------------------

def monte_carlo(model: Any, mean0: float, var0: float, drives: np.ndarray, n: int = 100_000,
                seed: int = 0) -> dict[str, np.ndarray]:
    """Brute-force Monte Carlo of ``model.truth_step`` from N(mean0, var0), held at the model's
    floor as the truth's first value is, along per-tick drives.

    Returns per tick t = 1..T the sample ``mean``, ``sd`` and 0.95-``quantile``, and ``samples``
    of the fault after the last tick.
    """
    rng = np.random.default_rng(seed)
    f = np.maximum(mean0 + math.sqrt(var0) * rng.standard_normal(n), model.floor)
    means, sds, q95 = [], [], []
    for k in np.asarray(drives, dtype=float):
        f = np.asarray(model.truth_step(f, k, rng), dtype=float)
        means.append(f.mean())
        sds.append(f.std())
        q95.append(np.quantile(f, 0.95))
    return {"mean": np.array(means), "sd": np.array(sds), "quantile": np.array(q95),
            "samples": f}


def _drives(model: Any, loads: Any, dt: float = 1.0) -> np.ndarray:
    return np.asarray(model.drive(np.asarray(loads, dtype=float), np.full(len(loads), dt)),
                      dtype=float)


# ---- fault models -------------------------------------------------------------------------------

def check_fault_model(factory: Callable[[Any], Any], config: Any = None, *,
                      clear_of_zero: float = 20.0, static_without_load: bool = True,
                      seed: int = 0) -> Any:
    """Check a fault model against the :class:`~missionsim.health.base.FaultModel` contract.

    ``factory(config)`` builds the model (``config``: a FaultConfig, by default the built-in
    defaults with the model's declared keys).  ``clear_of_zero`` is a fault level at which the
    model is smooth (finite differences and the EKF are checked there).  Pass
    ``static_without_load=False`` for a model that changes while the vehicle stands still.
    Checks: the drive and the damage proxy are finite, >= 0, zero for no time, additive over
    pieces and monotone in load and in duration; the noise-free end fault is monotone in the
    summed proxy (the proxy ranks plans as the model does, docs/reference.md §2.6);
    ``mean_step`` broadcasts, grows with the drive and matches ``truth_step`` on average with
    variance ``process_var``;
    ``linearize`` is finite near zero and equals ``mean_step`` and its derivative when clear of
    zero; every compiled kernel is declared in ``kernel_equations`` and, where it applies to
    the model (:func:`missionsim.health.protocols.uses_kernel`), equals its numpy reference.
    Returns the model.
    """
    config = fault_config(factory) if config is None else _with_defaults(config, factory)
    model = factory(config)
    for attr in ("name", "process_var", "critical", "initial_mean", "initial_var", "floor"):
        assert hasattr(model, attr), f"fault model lacks attribute {attr!r}"
    undeclared = undeclared_kernels(model)
    assert not undeclared, (f"compiled {', '.join(undeclared)} not declared in kernel_equations "
                            "(no filter runs it; see missionsim.health.protocols)")
    floor = model.floor
    assert isinstance(floor, (int, float)) and not math.isnan(floor), \
        f"floor must be a number (the fault's physical floor, or -inf), got {floor!r}"
    loads = np.array(sorted(paper_load(te, v) for te in PAPER_TERRAINS for v in PAPER_SPEEDS))
    durations = np.array([0.1, 0.5, 1.0, 2.5])
    L, D = np.meshgrid(loads, durations, indexing="ij")
    for what in ("drive", "proxy"):
        fn = getattr(model, what)
        out = np.asarray(fn(L, D), dtype=float)
        assert out.shape == L.shape, f"{what} must broadcast elementwise: shape {out.shape}"
        assert np.all(np.isfinite(out)) and np.all(out >= 0), f"{what} must be finite and >= 0"
        assert np.allclose(fn(loads, np.zeros_like(loads)), 0.0), f"{what} of no time must be 0"
        assert np.all(np.diff(out, axis=0) >= -1e-12 * np.abs(out[1:])), \
            f"{what} must not decrease with the load"
        assert np.all(np.diff(out, axis=1) >= -1e-12 * np.abs(out[:, 1:])), \
            f"{what} must not decrease with the duration"
        np.testing.assert_allclose(fn(loads, 0.3) + fn(loads, 0.7), fn(loads, 1.0), rtol=1e-9,
                                   atol=1e-300, err_msg=f"{what} must be additive over pieces")
    _check_floor(model, seed)
    _check_proxy_ranks_plans(model, seed)
    _check_steps(model, clear_of_zero, static_without_load, seed)
    _check_linearize(model, clear_of_zero)
    _check_scalar_paths(model, clear_of_zero, seed)
    _check_compiled(model, clear_of_zero, seed)
    return model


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
            f"truth_step must hold the fault at its floor {floor:g}: min {out.min():.4g}"
        for f in (floor, floor + 0.1 * sd):
            for _ in range(200):
                x = float(model.truth_step(float(f), k, rng))
                assert x >= floor, f"truth_step of a float went below the floor {floor:g}: {x}"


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
    assert rho > 0.95, f"the summed damage proxy must rank plans like the noise-free end fault " \
                       f"(Spearman {rho:.3f})"


def _check_steps(model: Any, clear: float, static: bool, seed: int) -> None:
    f = np.array([0.0, 0.5 * clear, clear, 2.0 * clear])
    k = _drives(model, [paper_load(0.55, 0.25)])[0]
    out = np.asarray(model.mean_step(f[None, :], np.array([[k], [2.0 * k]])))
    assert out.shape == (2, 4), f"mean_step must broadcast (2, 1) drives over (1, 4) faults: {out.shape}"
    assert np.all(np.isfinite(out)), "mean_step must be finite"
    assert np.all(out[1] >= out[0]) and np.all(out[0] >= f - 1e-12), \
        "mean_step must not decrease with the drive"
    if static:
        np.testing.assert_allclose(model.mean_step(f, 0.0), f, rtol=1e-12, atol=1e-12,
                                   err_msg="with no drive the noise-free fault must not change")
    rng = np.random.default_rng(seed)
    n = 200_000
    start = np.full(n, clear)
    samples = np.asarray(model.truth_step(start, k, rng), dtype=float)
    assert samples.shape == (n,), "truth_step must keep the shape of the faults"
    expect = float(model.mean_step(np.array(clear), k))
    sd = math.sqrt(model.process_var)
    assert abs(samples.mean() - expect) < 5 * sd / math.sqrt(n) + 1e-12, \
        "truth_step must be mean_step plus zero-mean noise"
    if model.process_var > 0:
        assert abs(samples.var() / model.process_var - 1.0) < 0.02, \
            "truth_step noise must have variance process_var"


def _check_linearize(model: Any, clear: float) -> None:
    k = _drives(model, [paper_load(0.55, 0.25)])[0]
    for mean, var in ((0.0, 0.01), (0.0, 0.0), (-0.5, 0.01), (1e-6, 1e-8)):
        m, jac = model.linearize(np.array([mean]), np.array([var]), np.array([k]))
        assert np.all(np.isfinite(m)) and np.all(np.isfinite(jac)), \
            f"linearize must be finite near zero (mean {mean}, var {var})"
    f = np.array([clear, 2.0 * clear])
    m, jac = model.linearize(f, np.full(2, 1e-10), np.full(2, k))
    np.testing.assert_allclose(m, model.mean_step(f, k), rtol=1e-6,
                               err_msg="clear of zero with no spread, linearize's mean must be "
                                       "mean_step")
    h = 1e-4 * clear
    numeric = (model.mean_step(f + h, k) - model.mean_step(f - h, k)) / (2 * h)
    np.testing.assert_allclose(jac, numeric, rtol=1e-4,
                               err_msg="clear of zero, linearize's Jacobian must be d mean_step/df")


def _check_scalar_paths(model: Any, clear: float, seed: int) -> None:
    """A mission moves one scalar fault: ``truth_step`` of a float (and ``linearize_tick``,
    when the model has one) must give the numbers of the array versions."""
    k = _drives(model, [paper_load(0.55, 0.25)])[0]
    for f in (0.0, 0.5 * clear, clear):
        a = model.truth_step(float(f), float(k), np.random.default_rng(seed))
        b = model.truth_step(np.array(f), float(k), np.random.default_rng(seed))
        assert float(a) == _approx(float(b)), \
            f"truth_step of a float ({float(a)}) != of an array ({float(b)})"
    if isinstance(model, CompiledLinearizeTick) and uses_kernel(model, "linearize_tick"):
        tick = model.linearize_tick
        for mean, var in ((0.0, 0.01), (-0.5, 0.01), (0.5 * clear, 0.1), (clear, 1e-8)):
            m, jac = tick(mean, var, float(k))
            m0, jac0 = model.linearize(np.array([mean]), np.array([var]), np.array([k]))
            np.testing.assert_allclose([m, jac], [float(np.ravel(m0)[0]), float(np.ravel(jac0)[0])],
                                       rtol=1e-12, atol=1e-15,
                                       err_msg="linearize_tick != linearize")


def _approx(value: float) -> Any:
    """Equality to 1e-12 (relative) in an assert."""
    import pytest

    return pytest.approx(value, rel=1e-12, abs=1e-15)


def _check_compiled(model: Any, clear: float, seed: int) -> None:
    from missionsim.health.ekf import ekf_predict_reference
    from missionsim.health.particle import particle_predict_reference

    rng = np.random.default_rng(seed)
    loads = rng.choice([paper_load(te, v) for te in PAPER_TERRAINS for v in PAPER_SPEEDS],
                       size=(6, 40))
    drives = _drives(model, loads.ravel()).reshape(loads.shape)
    n_ticks = np.array([40, 1, 17, 33, 40, 25])
    if isinstance(model, CompiledEKF) and uses_kernel(model, "ekf_predict"):
        for mean0, var0 in ((0.0, 0.01), (clear, 0.1)):
            mean, var, rul = model.ekf_predict(mean0, var0, drives, n_ticks, 1.6448536269514722)
            ref = ekf_predict_reference(model, mean0, var0, drives, n_ticks, 1.6448536269514722)
            np.testing.assert_allclose(mean, ref.mean, rtol=1e-9, atol=1e-9,
                                       err_msg="compiled ekf_predict mean != reference")
            np.testing.assert_allclose(var, ref.var, rtol=1e-9, atol=1e-12,
                                       err_msg="compiled ekf_predict var != reference")
            np.testing.assert_array_equal(rul, ref.rul_ticks, "compiled ekf_predict RUL != reference")
    if isinstance(model, CompiledParticles) and uses_kernel(model, "particle_predict"):
        start = rng.normal(0.5 * clear, 0.5 * clear, 300)
        noise = math.sqrt(model.process_var) * rng.standard_normal((40, 300))
        critical = float(np.median(start)) * 3.0
        f, first = model.particle_predict(start, drives, n_ticks, noise, critical)
        f_ref, first_ref = particle_predict_reference(model, start, drives, n_ticks, noise, critical)
        np.testing.assert_allclose(f, f_ref, rtol=1e-9, atol=1e-9,
                                   err_msg="compiled particle_predict != reference")
        np.testing.assert_array_equal(first, first_ref, "compiled particle_predict first "
                                      "passage != reference")
        if model.floor > -math.inf:  # particles at the floor, pushed down by noise
            near = float(model.floor) + 0.01 * rng.random(300)
            f, first = model.particle_predict(near, 0.0 * drives, n_ticks, noise, critical)
            f_ref, _ = particle_predict_reference(model, near, 0.0 * drives, n_ticks, noise,
                                                  critical)
            assert np.all(f >= model.floor), "compiled particle_predict must hold particles " \
                                             "at the floor"
            np.testing.assert_allclose(f, f_ref, rtol=1e-9, atol=1e-12,
                                       err_msg="compiled particle_predict != reference at the "
                                               "floor")


# ---- prognosers ---------------------------------------------------------------------------------

def check_prognoser(factory: Callable[[Any, Any], Any], fault_factory: Any = None,
                    fault: Mapping[str, Any] | None = None, *,
                    clear: tuple[float, float] = (20.0, 0.1), near_zero: tuple[float, float] = (0.0, 0.01),
                    loads: Any = None, tol: float = 0.02, tol_near_zero: float = 0.20,
                    prognosis: Mapping[str, Any] | None = None, n_mc: int = 100_000,
                    seed: int = 0) -> None:
    """Check a prognoser against a brute-force Monte Carlo of its fault model.

    ``factory(fault_model, scenario)`` builds the prognoser; ``fault_factory`` the fault model
    (default: the Paris law) with the built-in fault keys and the model's own from ``fault``.
    From N(mean, var) = ``clear`` (well clear of zero) the predicted mean and FVaR95 along the
    reference load profile (:data:`REFERENCE_LOADS`, or ``loads``) and its first 20 and 40 ticks
    (one batch of three plans) must be within ``tol`` (relative) and 0.25 MC standard deviations
    of the MC; from ``near_zero`` the FVaR within ``tol_near_zero`` (a looser bound: there the
    fault is not Gaussian).  The RUL must be -1 (censored) when the critical fault is out of
    reach and within a tick of the MC crossing otherwise.  The online estimate must follow a
    simulated truth.  ``prognosis`` overrides ``[prognosis]`` keys (``particles``, own keys).
    """
    from missionsim.health.paris import ParisLaw

    fault_factory = ParisLaw if fault_factory is None else fault_factory
    fault = dict(fault or {})
    loads = REFERENCE_LOADS if loads is None else list(loads)
    T = len(loads)
    lengths = [T // 3, 2 * T // 3, T]

    def build(mean0: float, var0: float, critical: float = 1e12, process_var: float | None = None):
        keys = {**fault, "initial_mean": mean0, "initial_var": var0, "critical": critical}
        if process_var is not None:
            keys["process_var"] = process_var
        cfg = fault_config(fault_factory, **keys)
        model = fault_factory(cfg)
        sc = scenario_for(cfg, factory, **{f"prognosis.{k}": v for k, v in (prognosis or {}).items()})
        prog = factory(model, sc)
        if isinstance(prog, SeededPrognoser):
            prog.seed(np.random.default_rng(seed + 1))
        return model, prog

    for (mean0, var0), rel in ((clear, tol), (near_zero, tol_near_zero)):
        model, prog = build(mean0, var0)
        drives_1 = _drives(model, loads)
        drives = np.zeros((3, T))
        for i, n in enumerate(lengths):
            drives[i, :n] = drives_1[:n]
        pred = prog.predict(drives, np.array(lengths))
        for field in ("mean", "var", "fvar", "rul_ticks"):
            arr = np.asarray(getattr(pred, field))
            assert arr.shape == (3,), f"Prediction.{field} must have one entry per plan"
        assert prog.mean >= model.floor, \
            f"the estimate {prog.mean:.4g} must respect the floor {model.floor:g}"
        assert np.all(pred.mean >= model.floor) and np.all(pred.fvar >= model.floor), \
            f"predicted means and FVaR must respect the floor {model.floor:g}"
        assert np.all(np.asarray(pred.rul_ticks) == -1), \
            "the RUL must be censored (-1) when the critical fault is out of reach"
        mc = monte_carlo(model, mean0, var0, drives_1, n=n_mc, seed=seed)
        for i, n in enumerate(lengths):
            q, sd, mu = mc["quantile"][n - 1], mc["sd"][n - 1], mc["mean"][n - 1]
            where = f"from N({mean0}, {var0}) after {n} ticks"
            err_q = abs(pred.fvar[i] - q)
            if rel == tol:  # clear of zero: relative and in units of the spread
                ok = err_q <= tol * abs(q) + 1e-9 and err_q <= 0.25 * sd + 1e-9
            else:  # near zero: the looser relative bound only
                ok = err_q <= rel * abs(q) + 1e-9
            assert ok, f"FVaR95 {pred.fvar[i]:.5g} vs Monte Carlo {q:.5g} {where}"
            if rel == tol:
                err_m = abs(pred.mean[i] - mu)
                assert err_m <= tol * abs(mu) + 0.25 * sd, \
                    f"mean {pred.mean[i]:.5g} vs Monte Carlo {mu:.5g} {where}"
    _check_rul(build, clear, loads, tol, n_mc, seed)
    _check_tracking(build, clear, seed)
    _check_floor_tracking(build, near_zero, seed)


def _check_floor_tracking(build: Callable, near_zero: tuple[float, float], seed: int) -> None:
    """From near the floor, with no load for a while (the truth at the floor, measurements
    below it half the time) and then the reference loads, the estimate is never below the floor
    after a prediction or an update."""
    model, prog = build(*near_zero)
    floor = float(model.floor)
    rng = np.random.default_rng(seed + 13)
    truth = max(near_zero[0] + math.sqrt(near_zero[1]) * rng.standard_normal(), floor)
    for k in [0.0] * 40 + list(_drives(model, REFERENCE_LOADS)):
        truth = float(model.truth_step(np.array(truth), k, rng))
        prog.predict_tick(float(k))
        assert prog.mean >= floor and prog.var >= 0, \
            f"the predicted estimate N({prog.mean:.4g}, {prog.var:.4g}) must respect the floor"
        prog.update(truth + 0.1 * rng.standard_normal())
        assert prog.mean >= floor and prog.var >= 0, \
            f"the updated estimate N({prog.mean:.4g}, {prog.var:.4g}) must respect the floor"


def _check_rul(build: Callable, clear: tuple[float, float], loads: list, tol: float, n_mc: int,
               seed: int) -> None:
    """With the critical fault just above the MC quantile after tick t_a, the RUL must fall after
    t_a and no later than the first tick whose MC quantile is surely above it (within ``tol``)."""
    mean0, var0 = clear
    model, _ = build(mean0, var0)
    drives = _drives(model, loads)
    q = monte_carlo(model, mean0, var0, drives, n=n_mc, seed=seed + 7)["quantile"]
    checked = 0
    for frac in (0.4, 0.6, 0.8):
        t_a = int(frac * len(loads))
        critical = q[t_a - 1] * (1 + tol) + 1e-9
        if critical >= q[-1] * (1 - tol):
            continue
        t_b = int(np.argmax(q * (1 - tol) >= critical)) + 1
        _, prog = build(mean0, var0, critical=critical)
        rul = int(prog.predict(drives[None, :], np.array([len(loads)])).rul_ticks[0])
        assert t_a < rul <= t_b, f"RUL {rul} ticks; the Monte Carlo quantile crosses the " \
                                 f"critical fault {critical:.5g} after tick {t_a}, by tick {t_b}"
        checked += 1
    assert checked, "the fault must grow along the load profile for the RUL to be checked"


def _check_tracking(build: Callable, clear: tuple[float, float], seed: int) -> None:
    mean0, var0 = clear
    model, prog = build(mean0, var0)
    rng = np.random.default_rng(seed + 11)
    truth = mean0 + math.sqrt(var0) * rng.standard_normal()
    r = 0.01  # the default health.measurement_var
    errors, normalised = [], []
    for k in _drives(model, REFERENCE_LOADS):
        truth = float(model.truth_step(np.array(truth), k, rng))
        prog.predict_tick(float(k))
        assert prog.mean >= model.floor, "the predicted estimate must respect the floor"
        prog.update(truth + math.sqrt(r) * rng.standard_normal())
        assert prog.mean >= model.floor, "the updated estimate must respect the floor"
        errors.append(prog.mean - truth)
        normalised.append(errors[-1] / math.sqrt(max(prog.var, 1e-12)))
    assert all(math.isfinite(e) for e in normalised), "the online estimate must stay finite"
    rms = math.sqrt(float(np.mean(np.square(normalised))))
    assert rms < 3.0, f"the online estimate must follow the truth within its own spread " \
                      f"(normalised RMS error {rms:.2f})"
    late = math.sqrt(float(np.mean(np.square(errors[len(errors) // 2:]))))
    assert late < 10 * math.sqrt(r), f"the online estimate must follow the truth: RMS error " \
                                     f"{late:.3g} with measurements of sd {math.sqrt(r):.3g}"


# ---- cost functions and terrain estimators -----------------------------------------------------

def check_cost_function(factory: Callable[[Any], Any], config: Any = None, seed: int = 0) -> Any:
    """Check a cost function: edge weights >= 0, finite and linear in the piece (so additive along
    a path); ``feasible`` a boolean per plan; ``score`` finite, one per plan, and no worse for a
    plan that is no worse in time, terrain and prognosis than another.  Returns the cost function.
    """
    from missionsim.config import CostConfig
    from missionsim.health.base import Prediction, gaussian_extras
    from missionsim.planning.costs import Scales

    if config is None:
        config = CostConfig(w_time=0.2, w_terrain=0.3, w_prognosis=0.5)
    cost = factory(_with_defaults(config, factory))
    rng = np.random.default_rng(seed)
    length = rng.uniform(0.1, 1.5, 50)
    te = rng.choice(PAPER_TERRAINS, 50)
    duration = length / 0.25
    damage = rng.uniform(0.0, 3.0, 50)
    scales = Scales(time=80.0, terrain=2.0, damage=5.0)
    w = np.asarray(cost.edge_weight(length, te, duration, damage, scales), dtype=float)
    assert w.shape == (50,) and np.all(np.isfinite(w)) and np.all(w >= 0), \
        "edge weights must be finite and >= 0, one per edge"
    w2 = cost.edge_weight(2 * length, te, 2 * duration, 2 * damage, scales)
    np.testing.assert_allclose(w2, 2 * w, rtol=1e-9, err_msg="edge weights must be linear in "
                               "the piece (a piece split in two weighs the same)")
    n = 40
    mean = rng.uniform(10, 400, n)
    var = rng.uniform(0.05, 50, n)
    z = 1.6448536269514722
    pred = Prediction(mean=mean, var=var, fvar=mean + z * np.sqrt(var),
                      rul_ticks=np.full(n, -1), **gaussian_extras(mean, var, 0.95, 300.0))
    feasible = np.asarray(cost.feasible(pred, 300.0))
    assert feasible.shape == (n,) and feasible.dtype == bool, "feasible must be a bool per plan"
    T, D = rng.uniform(50, 120, n), rng.uniform(5, 40, n)
    P = np.asarray(cost.prognosis_term(pred)) if isinstance(cost, PrognosisTerm) else pred.fvar
    J = np.asarray(cost.score(T, D, P), dtype=float)
    assert J.shape == (n,) and np.all(np.isfinite(J)), "score must be finite, one per plan"
    for i in range(n):
        for j in range(n):
            if T[i] <= T[j] and D[i] <= D[j] and P[i] <= P[j]:
                assert J[i] <= J[j] + 1e-12, "a plan no worse in every term must not cost more"
    return cost


def check_terrain_estimator(factory: Callable[[Any], Any], config: Any = None,
                            seed: int = 0) -> Any:
    """Check a terrain estimator: a finite scalar or (H, W) array, below the obstacle threshold,
    that depends on the true terrain only where it is observed.  Returns the estimator."""
    from missionsim.config import EstimatorConfig

    est = factory(_with_defaults(EstimatorConfig() if config is None else config, factory))
    rng = np.random.default_rng(seed)
    terrain = rng.choice([0.1, 0.35, 0.55, 0.75, 1.0], size=(8, 10))
    observed = rng.random((8, 10)) < 0.4
    for obs in (np.zeros_like(observed), observed, np.ones_like(observed)):
        value = np.asarray(est.estimate(terrain, obs, 1.0), dtype=float)
        assert value.shape in ((), (8, 10)), "estimate must be a scalar or an (H, W) array"
        assert np.all(np.isfinite(value)) and np.all(value < 1.0), \
            "estimates must be finite and below the obstacle threshold"
    other = np.where(observed, terrain, rng.choice([0.1, 1.0], size=terrain.shape))
    np.testing.assert_array_equal(est.estimate(terrain, observed, 1.0),
                                  est.estimate(other, observed, 1.0),
                                  "estimate must not read the terrain of unobserved cells")
    return est


# ---- calibration in missions -------------------------------------------------------------------

class FirstReplanObserver:
    """An observer plugin for calibration studies: the FVaR that the prognoser, as it was at the
    first replan, predicts along the load profile the vehicle then actually drove.

    Adds the summary columns ``first_fvar_executed`` and ``first_executed_ticks``.  Compare
    with ``fault_eom_true``: over many missions the fraction at or below should be ``risk``.
    (Row 0 of plans.parquet, ``plan_fvar``, is the prediction for the *planned* profile, which the
    receding horizon then revises.)
    """

    @hookimpl
    def missionsim_mission_started(self, mission):
        mission.store["first_replan"] = {"snapshot": None, "drives": []}

    @hookimpl
    def missionsim_replanned(self, mission, plan):
        import copy

        if plan.number == 0:
            mission.store["first_replan"]["snapshot"] = copy.deepcopy(mission.prognoser)

    @hookimpl
    def missionsim_tick(self, mission, tick):
        state = mission.store["first_replan"]
        if state["snapshot"] is not None and tick.number >= 1:
            state["drives"].append(tick.drive)

    @hookimpl
    def missionsim_mission_finished(self, mission, summary):
        state = mission.store["first_replan"]
        drives = np.array(state["drives"])
        if state["snapshot"] is None or drives.size == 0:
            return {"first_fvar_executed": None, "first_executed_ticks": 0}
        pred = state["snapshot"].predict(drives[None, :], np.array([drives.size]))
        return {"first_fvar_executed": float(pred.fvar[0]),
                "first_executed_ticks": int(drives.size)}


# ---- pytest fixtures ---------------------------------------------------------------------------

@pytest.fixture
def missionsim_use() -> Iterator[Callable[..., Any]]:
    """``missionsim_use(plugin, ...)``: register plugin objects for this test; undone after.

    A plugin that is registered already (the package under test, once pip-installed, comes in
    through its entry point) is used as it is, not registered twice."""
    from missionsim import plugins

    def use(*objs: Any) -> Any:
        pm = plugins.get_plugin_manager()
        for obj in objs:
            if pm.is_registered(obj):
                continue
            name = pm.get_canonical_name(obj)
            other = pm.get_plugin(name)
            if other is not None:
                raise ValueError(f"missionsim_use: another plugin is registered as {name!r} "
                                 f"({other!r}); pass that one or rename yours")
            pm.register(obj)
        return plugins.use(pm)

    try:
        yield use
    finally:
        plugins.reset()


@pytest.fixture
def missionsim_small_scenario() -> Callable[..., Any]:
    """``missionsim_small_scenario(**dotted)``: a validated scenario on a 10 x 8 random map."""
    def make(**dotted: Any) -> Any:
        from missionsim.config import apply_overrides, scenario_from_mapping

        base = {"name": "small", "seed": 3,
                "map": {"width": 10, "height": 8, "seed": 5},
                "vehicle": {"start": [1, 1], "goal": [9, 7]},
                "limits": {"max_steps": 2000}}
        return scenario_from_mapping(apply_overrides(base, dotted))
    return make
