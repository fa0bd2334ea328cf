"""The contracts of a cost function and a terrain estimator: :func:`check_cost_function`,
:func:`check_terrain_estimator`."""

from __future__ import annotations

import dataclasses
import warnings
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from missionsim.health.protocols import PrognosisTerm, TerrainDistributionMember, implements
from missionsim.testing.common import PAPER_TERRAINS, config_keys, section_config, section_keys


def _old_config(check: str, section: str, given: Any, config: Any) -> Any:
    """``given`` (the section's keys), or the deprecated ``config=`` with a warning."""
    if config is None:
        return given
    warnings.warn(f"{check}: config= is deprecated; pass the [{section}] keys as a dict, "
                  f"{section}={{...}}", DeprecationWarning, stacklevel=3)
    if given is not None:
        raise TypeError(f"{check}: pass {section}= only (config= is its old name)")
    return config_keys(config) if dataclasses.is_dataclass(config) else config


def check_cost_function(factory: Callable[[Any], Any], cost: Mapping[str, Any] | None = None,
                        seed: int = 0, *, config: Any = None) -> Any:
    """Check a cost function: edge weights >= 0, finite and linear in the piece (so additive along
    a path); ``feasible`` a boolean per plan; ``score`` finite, one per plan, and no worse for a
    plan that is no worse in time, terrain and prognosis than another.  Returns the cost function.

    ``cost``: a dict of ``[cost]`` keys, built-in or the function's own (default: the weights
    0.2, 0.3, 0.5); a CostConfig, as ``cost`` or as the older ``config=``, is accepted for one
    release with a DeprecationWarning.
    """
    from missionsim.health.base import Prediction, gaussian_extras
    from missionsim.planning.costs import Scales

    given = _old_config("check_cost_function", "cost", cost, config)
    keys = section_keys(given, "cost", "check_cost_function", stacklevel=3)
    if given is None:
        keys = {"w_time": 0.2, "w_terrain": 0.3, "w_prognosis": 0.5}
    fn = factory(section_config("cost", factory, **keys))
    rng = np.random.default_rng(seed)
    length = rng.uniform(0.1, 1.5, 50)
    te = rng.choice(PAPER_TERRAINS, 50)
    duration = length / 0.25
    damage = rng.uniform(0.0, 3.0, 50)
    scales = Scales(time=80.0, terrain=2.0, damage=5.0)
    w = np.asarray(fn.edge_weight(length, te, duration, damage, scales), dtype=float)
    assert w.shape == (50,) and np.all(np.isfinite(w)) and np.all(w >= 0), \
        (f"edge weights must be finite and >= 0, one per edge: 50 edges, shape {w.shape}, "
         f"min {np.min(w) if w.size else float('nan'):.4g}")
    w2 = fn.edge_weight(2 * length, te, 2 * duration, 2 * damage, scales)
    np.testing.assert_allclose(w2, 2 * w, rtol=1e-9, err_msg="edge weights must be linear in "
                               "the piece (a piece split in two weighs the same)")
    n = 40
    mean = rng.uniform(10, 400, n)
    var = rng.uniform(0.05, 50, n)
    z = 1.6448536269514722
    pred = Prediction(mean=mean, var=var, fvar=mean + z * np.sqrt(var),
                      rul_ticks=np.full(n, -1), **gaussian_extras(mean, var, 0.95, 300.0))
    feasible = np.asarray(fn.feasible(pred, 300.0))
    assert feasible.shape == (n,) and feasible.dtype == bool, \
        (f"feasible must be a bool per plan: {n} plans, got shape {feasible.shape} of "
         f"{feasible.dtype}")
    T, D = rng.uniform(50, 120, n), rng.uniform(5, 40, n)
    P = np.asarray(fn.prognosis_term(pred)) if isinstance(fn, PrognosisTerm) else pred.fvar
    J = np.asarray(fn.score(T, D, P), dtype=float)
    assert J.shape == (n,) and np.all(np.isfinite(J)), \
        f"score must be finite, one per plan: {n} plans, shape {J.shape}, scores {J.tolist()}"
    for i in range(n):
        for j in range(n):
            if T[i] <= T[j] and D[i] <= D[j] and P[i] <= P[j]:
                assert J[i] <= J[j] + 1e-12, \
                    (f"a plan no worse in every term must not cost more: (time, terrain, "
                     f"prognosis) ({T[i]:.4g}, {D[i]:.4g}, {P[i]:.4g}) scores {J[i]:.6g}, "
                     f"({T[j]:.4g}, {D[j]:.4g}, {P[j]:.4g}) scores {J[j]:.6g}")
    return fn


def check_terrain_estimator(factory: Callable[[Any], Any],
                            estimator: Mapping[str, Any] | None = None, seed: int = 0, *,
                            config: Any = None) -> Any:
    """Check a terrain estimator: a finite scalar or (H, W) array, below the obstacle threshold,
    that depends on the true terrain only where it is observed.  Returns the estimator.

    ``estimator``: a dict of ``[estimator]`` keys (default: the defaults); an EstimatorConfig,
    as ``estimator`` or as the older ``config=``, is accepted for one release with a
    DeprecationWarning."""
    given = _old_config("check_terrain_estimator", "estimator", estimator, config)
    keys = section_keys(given, "estimator", "check_terrain_estimator", stacklevel=3)
    est = factory(section_config("estimator", factory, **keys))
    rng = np.random.default_rng(seed)
    terrain = rng.choice([0.1, 0.35, 0.55, 0.75, 1.0], size=(8, 10))
    observed = rng.random((8, 10)) < 0.4
    for obs in (np.zeros_like(observed), observed, np.ones_like(observed)):
        value = np.asarray(est.estimate(terrain, obs, 1.0), dtype=float)
        assert value.shape in ((), (8, 10)), \
            f"estimate must be a scalar or an (H, W) array: the map is (8, 10), got {value.shape}"
        assert np.all(np.isfinite(value)) and np.all(value < 1.0), \
            (f"estimates must be finite and below the obstacle threshold 1: max "
             f"{np.max(value):.4g}, {int(np.sum(~np.isfinite(value)))} not finite")
    other = np.where(observed, terrain, rng.choice([0.1, 1.0], size=terrain.shape))
    np.testing.assert_array_equal(est.estimate(terrain, observed, 1.0),
                                  est.estimate(other, observed, 1.0),
                                  "estimate must not read the terrain of unobserved cells")
    if implements(est, TerrainDistributionMember):
        _check_distribution(est, terrain, other, observed)
    return est


def _check_distribution(est: Any, terrain: np.ndarray, other: np.ndarray,
                        observed: np.ndarray) -> None:
    """The optional ``distribution``: a TerrainDistribution of finite values and probabilities
    summing to 1, that reads observed cells only."""
    for obs in (np.zeros_like(observed), observed, np.ones_like(observed)):
        d = est.distribution(terrain, obs, 1.0)
        values, p = np.asarray(d.values, dtype=float), np.asarray(d.probabilities, dtype=float)
        assert values.ndim == 1 and values.shape == p.shape and values.size >= 1, \
            (f"distribution: values and probabilities must be 1-d of one length: shapes "
             f"{values.shape} and {p.shape}")
        assert np.all(np.isfinite(values)) and np.all(p >= 0) and abs(p.sum() - 1.0) < 1e-9, \
            (f"distribution: finite values, probabilities >= 0 summing to 1: values "
             f"{values.tolist()}, probabilities {p.tolist()} (sum {p.sum():.12g})")
    a, b = est.distribution(terrain, observed, 1.0), est.distribution(other, observed, 1.0)
    np.testing.assert_array_equal(np.asarray(a.probabilities), np.asarray(b.probabilities),
                                  "distribution must not read the terrain of unobserved cells")
