"""The contract of a prognoser, against a Monte Carlo of its fault model:
:func:`check_prognoser`."""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from missionsim.health.protocols import SeededPrognoser
from missionsim.testing.common import (
    REFERENCE_LOADS,
    _drives,
    fault_config,
    monte_carlo,
    scenario_for,
)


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

    def build(mean0: float, var0: float, critical: float = 1e12,
              process_var: float | None = None) -> tuple[Any, Any]:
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
        samples = getattr(pred, "samples", None)
        if samples is not None:
            samples = np.asarray(samples)
            assert samples.ndim == 2 and samples.shape[0] == 3 and samples.shape[1] > 0, \
                "Prediction.samples must be (plans, draws): one row of draws per plan"
            assert np.all(samples >= model.floor), \
                f"Prediction.samples must respect the floor {model.floor:g}"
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
