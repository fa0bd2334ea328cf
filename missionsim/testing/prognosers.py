"""The contract of a prognoser, against a Monte Carlo of its fault model:
:func:`check_prognoser`."""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from missionsim.health.protocols import SeededPrognoser
from missionsim.sections import FaultConfig
from missionsim.testing.common import (
    REFERENCE_LOADS,
    _drives,
    fault_config,
    monte_carlo,
    scenario_for,
    section_keys,
)


def check_prognoser(factory: Callable[[Any, Any], Any], fault_factory: Any = None,
                    fault: Mapping[str, Any] | None = None, *,
                    clear: tuple[float, float] = (20.0, 0.1), near_zero: tuple[float, float] = (0.0, 0.01),
                    loads: Any = None, tol: float = 0.02, tol_near_zero: float = 0.20,
                    prognosis: Mapping[str, Any] | None = None, n_mc: int = 100_000,
                    seed: int = 0) -> None:
    """Check a prognoser against a brute-force Monte Carlo of its fault model.

    ``factory(fault_model, scenario)`` builds the prognoser; ``fault_factory`` the fault model
    (default: the Paris law) from ``fault``, a dict of ``[fault]`` keys (built-in or the model's
    own, as :func:`~missionsim.testing.check_fault_model` takes them; a FaultConfig is accepted
    for one release with a DeprecationWarning).
    From N(mean, var) = ``clear`` (well clear of zero) the predicted mean and FVaR95 along the
    reference load profile (:data:`REFERENCE_LOADS`, or ``loads``) and its first 20 and 40 ticks
    (one batch of three plans) must be within ``tol`` (relative) and 0.25 MC standard deviations
    of the MC; from ``near_zero`` the FVaR within ``tol_near_zero`` (a looser bound: there the
    fault is not Gaussian).  The RUL must be -1 (censored) when the critical fault is out of
    reach and within a tick of the MC crossing otherwise.  The online estimate must follow a
    simulated truth.  ``prognosis`` overrides ``[prognosis]`` keys (``particles``, own keys).

    The critical fault: ``initial_mean``, ``initial_var`` and ``critical`` of ``fault`` are set
    by the check.  The mean, FVaR and censoring checks and the online checks run with the
    critical fault out of reach, at :func:`out_of_reach` of the Monte Carlo along their load
    profile (twice the largest 0.95-quantile, and at least 10 Monte Carlo standard deviations
    above it); the RUL check sets critical faults just above the Monte Carlo's quantile at 40,
    60 and 80 % of the profile.  Every failure message prints the critical fault it used.
    """
    fault_factory = _paris() if fault_factory is None else fault_factory
    keys = section_keys(fault, "fault", "check_prognoser")
    loads = REFERENCE_LOADS if loads is None else list(loads)
    T = len(loads)
    lengths = [T // 3, 2 * T // 3, T]

    def model_of(mean0: float, var0: float, critical: float,
                 process_var: float | None = None) -> tuple[Any, Any]:
        cfg_keys = {**keys, "initial_mean": mean0, "initial_var": var0, "critical": critical}
        if process_var is not None:
            cfg_keys["process_var"] = process_var
        cfg = fault_config(fault_factory, **cfg_keys)
        return fault_factory(cfg), cfg

    def build(mean0: float, var0: float, critical: float,
              process_var: float | None = None) -> tuple[Any, Any]:
        model, cfg = model_of(mean0, var0, critical, process_var)
        sc = scenario_for(cfg, factory, **{f"prognosis.{k}": v for k, v in (prognosis or {}).items()})
        prog = factory(model, sc)
        if isinstance(prog, SeededPrognoser):
            prog.seed(np.random.default_rng(seed + 1))
        return model, prog

    # the drives and the truth do not depend on the critical fault: a probe model with the
    # given one (or the default) gives them
    given = float(keys.get("critical", FaultConfig.critical))

    def reach(start: tuple[float, float], profile: list, n: int, at: int) -> tuple[Any, dict]:
        probe, _ = model_of(*start, given)
        drives = _drives(probe, profile)
        return drives, monte_carlo(probe, *start, drives, n=n, seed=at)

    for (mean0, var0), rel in ((clear, tol), (near_zero, tol_near_zero)):
        drives_1, mc = reach((mean0, var0), loads, n_mc, seed)
        critical = out_of_reach(mc)
        model, prog = build(mean0, var0, critical)
        drives = np.zeros((3, T))
        for i, n in enumerate(lengths):
            drives[i, :n] = drives_1[:n]
        pred = prog.predict(drives, np.array(lengths))
        for field in ("mean", "var", "fvar", "rul_ticks"):
            arr = np.asarray(getattr(pred, field))
            assert arr.shape == (3,), \
                f"Prediction.{field} must have one entry per plan: 3 plans, shape {arr.shape}"
        samples = getattr(pred, "samples", None)
        if samples is not None:
            samples = np.asarray(samples)
            assert samples.ndim == 2 and samples.shape[0] == 3 and samples.shape[1] > 0, \
                (f"Prediction.samples must be (plans, draws): one row of draws per plan, 3 "
                 f"plans, shape {samples.shape}")
            assert np.all(samples >= model.floor), \
                (f"Prediction.samples must respect the floor {model.floor:g}: min "
                 f"{float(samples.min()):.6g}")
        assert prog.mean >= model.floor, \
            f"the estimate {prog.mean:.4g} must respect the floor {model.floor:g}"
        assert np.all(pred.mean >= model.floor) and np.all(pred.fvar >= model.floor), \
            (f"predicted means and FVaR must respect the floor {model.floor:g}: means "
             f"{np.asarray(pred.mean).tolist()}, FVaR {np.asarray(pred.fvar).tolist()}")
        peak = float(mc["quantile"].max())
        assert np.all(np.asarray(pred.rul_ticks) == -1), \
            (f"the RUL must be censored (-1) when the critical fault is out of reach: critical "
             f"{critical:.6g} (set by the check), the Monte Carlo's 0.95-quantile peaks at "
             f"{peak:.6g}, the predicted FVaR at {float(np.max(pred.fvar)):.6g}; got rul_ticks "
             f"{np.asarray(pred.rul_ticks).tolist()} for plans of {lengths} ticks")
        for i, n in enumerate(lengths):
            q, sd, mu = mc["quantile"][n - 1], mc["sd"][n - 1], mc["mean"][n - 1]
            where = f"from N({mean0}, {var0}) after {n} ticks"
            err_q = abs(pred.fvar[i] - q)
            if rel == tol:  # clear of zero: relative and in units of the spread
                ok = err_q <= tol * abs(q) + 1e-9 and err_q <= 0.25 * sd + 1e-9
                allowed = (f"allowed: {tol:g} relative ({tol * abs(q):.4g}) and 0.25 MC sd "
                           f"({0.25 * sd:.4g})")
            else:  # near zero: the looser relative bound only
                ok = err_q <= rel * abs(q) + 1e-9
                allowed = f"allowed: {rel:g} relative ({rel * abs(q):.4g})"
            assert ok, (f"FVaR95 {pred.fvar[i]:.5g} vs Monte Carlo {q:.5g} {where}: off by "
                        f"{err_q:.4g} ({allowed}; {n_mc} MC draws, critical {critical:.6g})")
            if rel == tol:
                err_m = abs(pred.mean[i] - mu)
                assert err_m <= tol * abs(mu) + 0.25 * sd, \
                    (f"mean {pred.mean[i]:.5g} vs Monte Carlo {mu:.5g} {where}: off by "
                     f"{err_m:.4g} (allowed: {tol:g} relative + 0.25 MC sd = "
                     f"{tol * abs(mu) + 0.25 * sd:.4g})")
    _check_rul(build, clear, loads, tol, n_mc, seed, given)
    online = [0.0] * 40 + list(REFERENCE_LOADS)  # the longest profile of the online checks
    _check_tracking(build, clear, seed, out_of_reach(reach(clear, online, 20_000, seed + 3)[1]))
    _check_floor_tracking(build, near_zero, seed,
                          out_of_reach(reach(near_zero, online, 20_000, seed + 3)[1]))


def out_of_reach(mc: Mapping[str, np.ndarray]) -> float:
    """A critical fault the fault cannot reach along a Monte Carlo's profile: twice its largest
    0.95-quantile over the ticks, and at least 10 standard deviations (its largest) above it."""
    peak = float(np.max(mc["quantile"]))
    spread = float(np.max(mc["sd"]))
    return max(2.0 * abs(peak), peak + 10.0 * spread, peak + 1.0)


def _paris() -> Any:
    from missionsim.health.paris import ParisLaw

    return ParisLaw


def _online_critical(build: Callable, start: tuple[float, float], seed: int) -> float:
    """The critical fault out of reach of the online checks' profile (40 ticks at no load,
    then the reference loads), from a Monte Carlo of the model ``build`` makes."""
    model, _ = build(*start, math.inf)  # for the drives and the truth only
    drives = _drives(model, [0.0] * 40 + list(REFERENCE_LOADS))
    return out_of_reach(monte_carlo(model, *start, drives, n=20_000, seed=seed + 3))


def _check_floor_tracking(build: Callable, near_zero: tuple[float, float], seed: int,
                          critical: float | None = None) -> None:
    """From near the floor, with no load for a while (the truth at the floor, measurements
    below it half the time) and then the reference loads, the estimate is never below the floor
    after a prediction or an update (the critical fault out of reach: ``critical``, by default
    :func:`out_of_reach` of the profile)."""
    if critical is None:
        critical = _online_critical(build, near_zero, seed)
    model, prog = build(*near_zero, critical)
    floor = float(model.floor)
    rng = np.random.default_rng(seed + 13)
    truth = max(near_zero[0] + math.sqrt(near_zero[1]) * rng.standard_normal(), floor)
    for k in [0.0] * 40 + list(_drives(model, REFERENCE_LOADS)):
        truth = float(model.truth_step(np.array(truth), k, rng))
        prog.predict_tick(float(k))
        assert prog.mean >= floor and prog.var >= 0, \
            (f"the predicted estimate N({prog.mean:.4g}, {prog.var:.4g}) must respect the floor "
             f"{floor:g} (drive {k:.4g}, truth {truth:.4g})")
        z = truth + 0.1 * rng.standard_normal()
        prog.update(z)
        assert prog.mean >= floor and prog.var >= 0, \
            (f"the updated estimate N({prog.mean:.4g}, {prog.var:.4g}) must respect the floor "
             f"{floor:g} (measurement {z:.4g}, truth {truth:.4g})")


def _check_rul(build: Callable, clear: tuple[float, float], loads: list, tol: float, n_mc: int,
               seed: int, given: float) -> None:
    """With the critical fault just above the MC quantile after tick t_a, the RUL must fall after
    t_a and no later than the first tick whose MC quantile is surely above it (within ``tol``)."""
    mean0, var0 = clear
    model, _ = build(mean0, var0, given)  # for the drives only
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
    assert checked, ("the fault must grow along the load profile for the RUL to be checked: the "
                     f"Monte Carlo's 0.95-quantile goes from {q[0]:.5g} to only {q[-1]:.5g} "
                     f"(within {tol:g} of its value at 40 % of the profile)")


def _check_tracking(build: Callable, clear: tuple[float, float], seed: int,
                    critical: float | None = None) -> None:
    """The online estimate follows a simulated truth along the reference loads (the critical
    fault out of reach: ``critical``, by default :func:`out_of_reach` of the profile)."""
    if critical is None:
        critical = _online_critical(build, clear, seed)
    mean0, var0 = clear
    model, prog = build(mean0, var0, critical)
    rng = np.random.default_rng(seed + 11)
    truth = mean0 + math.sqrt(var0) * rng.standard_normal()
    r = 0.01  # the default health.measurement_var
    errors, normalised = [], []
    for k in _drives(model, REFERENCE_LOADS):
        truth = float(model.truth_step(np.array(truth), k, rng))
        prog.predict_tick(float(k))
        assert prog.mean >= model.floor, \
            f"the predicted estimate {prog.mean:.4g} must respect the floor {model.floor:g}"
        prog.update(truth + math.sqrt(r) * rng.standard_normal())
        assert prog.mean >= model.floor, \
            f"the updated estimate {prog.mean:.4g} must respect the floor {model.floor:g}"
        errors.append(prog.mean - truth)
        normalised.append(errors[-1] / math.sqrt(max(prog.var, 1e-12)))
    assert all(math.isfinite(e) for e in normalised), \
        (f"the online estimate must stay finite: first non-finite normalised error at tick "
         f"{next(i for i, e in enumerate(normalised) if not math.isfinite(e))}")
    rms = math.sqrt(float(np.mean(np.square(normalised))))
    assert rms < 3.0, f"the online estimate must follow the truth within its own spread " \
                      f"(normalised RMS error {rms:.2f}, expected < 3)"
    late = math.sqrt(float(np.mean(np.square(errors[len(errors) // 2:]))))
    assert late < 10 * math.sqrt(r), f"the online estimate must follow the truth: RMS error " \
                                     f"{late:.3g} with measurements of sd {math.sqrt(r):.3g} " \
                                     f"(expected < {10 * math.sqrt(r):.3g}, over the second half)"
