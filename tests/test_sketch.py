"""The quantile sketch of the streamed report: its quantiles and ranks stay within the rank error
it reports (against numpy's exact ones), that bound stays within log2(n/k)/k, and a merge of
sketches keeps the same guarantee as one sketch of the union."""

from __future__ import annotations

import math

import numpy as np
import pytest

from missionsim.campaign.sketch import QuantileSketch

QS = np.linspace(0.0, 1.0, 41)


def _data(kind: str, seed: int, n: int = 100_000) -> np.ndarray:
    rng = np.random.default_rng(seed)
    if kind == "normal":
        return rng.normal(10.0, 2.0, n)
    if kind == "pareto":  # heavy-tailed: a few values orders of magnitude out
        return rng.pareto(1.1, n) * 1e3
    if kind == "ties":  # a handful of values, each many times
        return rng.integers(0, 7, n).astype(float)
    if kind == "mixed":  # a point mass at 0 beside a log-normal tail, negatives too
        x = rng.lognormal(0.0, 3.0, n) * rng.choice([-1.0, 1.0], n)
        x[rng.random(n) < 0.3] = 0.0
        return x
    raise AssertionError(kind)


def _exact(x: np.ndarray, p: np.ndarray) -> np.ndarray:
    """numpy's exact inverted-CDF quantile, with p clipped to [0, 1] (below 0: −inf)."""
    out = np.quantile(x, np.clip(p, 0.0, 1.0), method="inverted_cdf")
    return np.where(p < 0, -np.inf, np.where(p > 1, np.inf, out))


def _check(sketch: QuantileSketch, x: np.ndarray) -> None:
    n = x.size
    assert sketch.n == n
    assert sketch.min == x.min() and sketch.max == x.max()
    eps = sketch.epsilon()
    levels = len(sketch.levels) - 1  # the levels that compacted
    assert eps <= levels / sketch.k + 1e-12  # the documented bound H/k
    assert eps <= math.log2(n / sketch.k) / sketch.k * 1.5
    got = sketch.quantile(QS)
    # y lies between the exact quantiles at q − ε and q + ε
    assert np.all(_exact(x, QS - eps) <= got), (QS, got)
    assert np.all(got <= _exact(x, QS + eps)), (QS, got)
    # and the estimated rank of any value is within rank_error of the true rank
    probes = np.unique(np.r_[np.quantile(x, np.linspace(0, 1, 101)), x[:50]])
    true = np.searchsorted(np.sort(x), probes, side="right")
    assert np.max(np.abs(sketch.rank(probes) - true)) <= sketch.rank_error


@pytest.mark.parametrize("kind", ["normal", "pareto", "ties", "mixed"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_quantiles_within_the_documented_rank_error(kind, seed):
    x = _data(kind, seed)
    sketch = QuantileSketch(seed=seed)
    for chunk in np.array_split(x, 7):  # batches of unequal sizes, as a parquet file gives
        sketch.update(chunk)
    _check(sketch, x)
    assert sketch.rank_error > 0  # it compacted: the bound is not trivially met by holding all
    assert sketch.nbytes() < x.nbytes / 4


def test_small_k_still_within_the_bound():
    """With a small k the bound is wide and the sketch errs visibly: still within the bound."""
    x = _data("pareto", 5)
    sketch = QuantileSketch(k=32, seed=3)
    sketch.update(x)
    _check(sketch, x)
    assert sketch.epsilon() > 0.02  # a wide bound that the checks above had to meet


def test_merge_equals_one_sketch_of_the_union_within_the_bound():
    x = _data("mixed", 4)
    parts = np.array_split(x, 5)
    sketches = []
    for i, part in enumerate(parts):
        s = QuantileSketch(seed=10 + i)
        s.update(part)
        sketches.append(s)
    merged = sketches[0]
    for s in sketches[1:]:
        merged.merge(s)
    whole = QuantileSketch(seed=99)
    whole.update(x)
    _check(merged, x)
    _check(whole, x)
    # both are within their bounds of the truth, hence of each other
    ranks = np.quantile(x, np.linspace(0, 1, 51))
    assert np.max(np.abs(merged.rank(ranks) - whole.rank(ranks))) <= \
        merged.rank_error + whole.rank_error


def test_exact_while_below_capacity_and_empty():
    sketch = QuantileSketch(k=64)
    assert np.isnan(sketch.quantile(0.5)).all()
    x = np.array([3.0, 1.0, np.nan, 2.0, np.inf, 5.0])
    sketch.update(x)
    assert sketch.n == 4 and sketch.rank_error == 0
    assert list(sketch.quantile([0.0, 0.25, 0.5, 0.75, 1.0])) == [1.0, 1.0, 2.0, 3.0, 5.0]
    assert list(sketch.rank([0.5, 2.0, 9.0])) == [0, 2, 4]


def test_same_seed_same_sketch():
    x = _data("normal", 8)
    a, b = QuantileSketch(seed=4), QuantileSketch(seed=4)
    a.update(x)
    b.update(x)
    assert np.array_equal(a.quantile(QS), b.quantile(QS))
