"""``[design]``: the points of a campaign design, each of which becomes a case.

``method = "sobol"`` (Saltelli's scheme on a scrambled Sobol' sequence, SALib), ``"morris"``
(Morris trajectories on a grid of ``levels``, SALib) and ``"lhs"`` (a scrambled Latin
hypercube, scipy.stats.qmc) draw points in the unit cube and map each column to its key: a
uniform ``bounds`` range, the same on a log scale (``log = true``), integers in the range
(``integer = true``) or the quantiles of a scipy.stats distribution.  ``method = "simplex"``
is the grid of weight triples (or pairs, quadruples) that sum to one at a ``step``.

Every point becomes a case of the campaign (:func:`design_cases`), so a design composes with
``replications``, ``maps``, ``--resume``, the workers and Dask exactly as cases do, and every
point's runs share the maps and noise of the other points (common random numbers).
"""

from __future__ import annotations

import difflib
import math
import numbers
import os
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, TypeGuard

import numpy as np

from missionsim.campaign.sampling import Distribution, parse_distribution
from missionsim.errors import ConfigError, MissionsimError

__all__ = ["METHODS", "Design", "DesignKey", "parse_design", "point_name", "point_width",
           "require_salib"]

METHODS = ("sobol", "morris", "lhs", "simplex")
#: The keys of ``[design]`` per method (besides ``method`` and ``keys``).
METHOD_KEYS = {"sobol": ("N", "second_order"), "morris": ("trajectories", "levels"),
               "lhs": ("samples",), "simplex": ("step",)}
#: The weight keys a simplex spans unless ``keys`` says otherwise.
WEIGHTS = ("cost.w_time", "cost.w_terrain", "cost.w_prognosis")
#: A quantile ``u`` of 0 or 1 (Morris's end levels) of an unbounded distribution is taken at
#: this distance from the end instead.
EDGE = 1e-3


@dataclass(frozen=True)
class DesignKey:
    """One input of a sampled design: a ``bounds`` range (uniform, ``log`` or ``integer``) or a
    distribution; :meth:`value` maps a unit-cube coordinate to the key's value."""

    name: str
    bounds: tuple[float, float] | None = None
    log: bool = False
    integer: bool = False
    dist: Distribution | None = None

    def value(self, u: float) -> int | float:
        if self.dist is not None:
            frozen = self.dist.frozen()
            v = float(frozen.ppf(u))
            if not math.isfinite(v):
                v = float(frozen.ppf(min(max(u, EDGE), 1 - EDGE)))
            return int(v) if self.dist.discrete else v
        assert self.bounds is not None
        lo, hi = self.bounds
        if self.integer:
            span = int(hi) - int(lo)
            return int(lo) + min(int(math.floor(u * (span + 1))), span)
        if self.log:
            return float(math.exp(math.log(lo) + u * (math.log(hi) - math.log(lo))))
        return float(lo + u * (hi - lo))

    def to_dict(self) -> dict[str, Any]:
        if self.dist is not None:
            return self.dist.to_dict()
        return {"bounds": list(self.bounds or ()), "log": self.log, "integer": self.integer}


@dataclass(frozen=True)
class Design:
    """A validated ``[design]`` table."""

    method: str
    keys: tuple[DesignKey, ...]
    N: int = 0
    second_order: bool = False
    trajectories: int = 0
    levels: int = 4
    samples: int = 0
    step: float = 0.0

    @property
    def names(self) -> list[str]:
        return [k.name for k in self.keys]

    @property
    def size(self) -> int:
        """The number of points, counted without drawing them."""
        d = len(self.keys)
        if self.method == "sobol":
            return self.N * (2 * d + 2 if self.second_order else d + 2)
        if self.method == "morris":
            return self.trajectories * (d + 1)
        if self.method == "lhs":
            return self.samples
        return math.comb(round(1 / self.step) + d - 1, d - 1)

    def problem(self) -> dict[str, Any]:
        """SALib's problem: the keys on the unit cube (the analysis works on the unit cube; the
        indices do not depend on how a coordinate maps to a value)."""
        return {"num_vars": len(self.keys), "names": self.names,
                "bounds": [[0.0, 1.0]] * len(self.keys)}

    def unit_sample(self, master: int) -> np.ndarray:
        """The points in the unit cube (one row per point), seeded from the campaign's master
        seed; for a simplex, the weights themselves."""
        from missionsim.campaign.seeds import design_seed

        seed = design_seed(master)
        if self.method == "simplex":
            return simplex_grid(len(self.keys), self.step)
        if self.method == "lhs":
            from scipy.stats import qmc

            return qmc.LatinHypercube(d=len(self.keys), scramble=True,
                                      rng=np.random.default_rng(seed)).random(self.samples)
        require_salib(self.method)
        if self.method == "sobol":
            from SALib.sample import sobol

            return sobol.sample(self.problem(), self.N, calc_second_order=self.second_order,
                                scramble=True, seed=seed)
        from SALib.sample import morris

        return morris.sample(self.problem(), self.trajectories, num_levels=self.levels,
                             seed=seed)

    def points(self, master: int) -> list[dict[str, Any]]:
        """Every point: dotted key -> value, in the design's order."""
        unit = self.unit_sample(master)
        if self.method == "simplex":
            return [{k.name: float(w) for k, w in zip(self.keys, row)} for row in unit]
        return [{k.name: k.value(float(u)) for k, u in zip(self.keys, row)} for row in unit]

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"method": self.method,
                               "keys": {k.name: k.to_dict() for k in self.keys}}
        out.update({k: getattr(self, k) for k in METHOD_KEYS[self.method]})
        return out


def require_salib(method: str) -> Any:
    """SALib, or a one-line error saying how to install it."""
    try:
        import SALib
    except ImportError:  # SALib is in the design and test extras
        raise MissionsimError(f"[design] method = \"{method}\" needs SALib: "
                              "pip install 'missionsim[design]'") from None
    return SALib


def simplex_grid(dims: int, step: float) -> np.ndarray:
    """Every point (w_1, ..., w_dims) with w_i = k_i * step, k_i >= 0 integers, Σ k_i = 1/step:
    the grid of the simplex, in lexicographic order of (k_1, k_2, ...)."""
    n = round(1 / step)
    rows: list[tuple[int, ...]] = []

    def fill(prefix: tuple[int, ...], left: int) -> None:
        if len(prefix) == dims - 1:
            rows.append((*prefix, left))
            return
        for k in range(left + 1):
            fill((*prefix, k), left - k)

    fill((), n)
    return np.asarray(rows, dtype=float) / n


def point_name(case: str | None, index: int, width: int) -> str:
    """A design point's case name: ``d007``, or ``s4:d007`` for the point of case ``s4``."""
    own = f"d{index:0{width}d}"
    return own if case is None else f"{case}:{own}"


def point_width(points: int) -> int:
    """The digits of the point numbers in the case names (at least 3: ``d007``)."""
    return max(3, len(str(points - 1)))


# ---- parsing ----------------------------------------------------------------------------------

def parse_design(raw: Any, file: str | os.PathLike) -> Design:
    """Check a ``[design]`` table; each problem is a ConfigError naming ``design.<key>``."""
    if not isinstance(raw, Mapping):
        raise ConfigError(file, "design", "must be a table with a method and keys")
    method = raw.get("method")
    if method not in METHODS:
        close = difflib.get_close_matches(str(method), METHODS, n=1)
        hint = f"did you mean '{close[0]}'? " if close else ""
        raise ConfigError(file, "design.method", f"expected one of {', '.join(METHODS)} "
                          f"({hint}got {method!r})")
    known = ("method", "keys", *METHOD_KEYS[method])
    for k in raw:
        if k not in known:
            raise ConfigError(file, f"design.{k}", f"unknown key for method = \"{method}\" "
                              f"(known: {', '.join(known)})")
    if method == "simplex":
        return _simplex(raw, file)
    keys = _sampled_keys(raw.get("keys"), file)
    if method == "sobol":
        n = _int(raw, file, "N", None, 2)
        if n & (n - 1):
            raise ConfigError(file, "design.N", f"must be a power of 2 (Sobol' sequences "
                              f"balance at 2^k points), got {n}")
        second = raw.get("second_order", False)
        if not isinstance(second, bool):
            raise ConfigError(file, "design.second_order", f"expected true or false, got "
                              f"{second!r}")
        if len(keys) < 2:
            raise ConfigError(file, "design.keys", "a Sobol design needs at least two keys")
        require_salib(method)
        return Design(method, keys, N=n, second_order=second)
    if method == "morris":
        levels = _int(raw, file, "levels", 4, 2)
        if levels % 2:
            raise ConfigError(file, "design.levels", f"must be even (Morris's step is "
                              f"levels / (2 (levels - 1))), got {levels}")
        require_salib(method)
        return Design(method, keys, trajectories=_int(raw, file, "trajectories", None, 2),
                      levels=levels)
    return Design(method, keys, samples=_int(raw, file, "samples", None, 1))


def _int(raw: Mapping, file: str | os.PathLike, key: str, default: int | None,
         least: int) -> int:
    if key not in raw:
        if default is None:
            raise ConfigError(file, f"design.{key}", "missing")
        return default
    v = raw[key]
    if isinstance(v, bool) or not isinstance(v, numbers.Integral):
        raise ConfigError(file, f"design.{key}", f"expected an integer, got {v!r}")
    if v < least:
        raise ConfigError(file, f"design.{key}", f"must be >= {least}, got {v}")
    return int(v)


def _number(v: Any) -> TypeGuard[float]:
    return not isinstance(v, bool) and isinstance(v, numbers.Real) and math.isfinite(v)


def _sampled_keys(raw: Any, file: str | os.PathLike) -> tuple[DesignKey, ...]:
    if not isinstance(raw, Mapping) or not raw:
        raise ConfigError(file, "design.keys", 'must be a table of dotted keys, e.g. '
                          '"fault.p3" = [2.0, 4.0]')
    flat = _flatten(raw)
    keys = []
    for name, spec in flat.items():
        where = f"design.keys.{name}"
        if name == "seed" or name == "map.seed":
            raise ConfigError(file, where, "seeds are not design inputs: the campaign derives "
                              "them (common random numbers)")
        if isinstance(spec, list):
            spec = {"bounds": spec}
        if not isinstance(spec, Mapping):
            raise ConfigError(file, where, f"expected [low, high] or a table (bounds, log, "
                              f"integer, or dist), got {spec!r}")
        if "dist" in spec:
            keys.append(DesignKey(name, dist=parse_distribution(spec, file, where)))
            continue
        unknown = sorted(set(spec) - {"bounds", "log", "integer"})
        if unknown:
            raise ConfigError(file, f"{where}.{unknown[0]}", "unknown key (known: bounds, log, "
                              "integer; or dist and its parameters)")
        bounds = spec.get("bounds")
        if (not isinstance(bounds, list) or len(bounds) != 2
                or not all(_number(b) for b in bounds)):
            raise ConfigError(file, f"{where}.bounds" if "bounds" in spec else where,
                              f"expected [low, high] (two finite numbers), got {bounds!r}")
        lo, hi = float(bounds[0]), float(bounds[1])
        if not lo < hi:
            raise ConfigError(file, where, f"the low bound must be below the high one, got "
                              f"[{bounds[0]}, {bounds[1]}]")
        flags = {}
        for flag in ("log", "integer"):
            flags[flag] = spec.get(flag, False)
            if not isinstance(flags[flag], bool):
                raise ConfigError(file, f"{where}.{flag}", f"expected true or false, got "
                                  f"{flags[flag]!r}")
        if flags["log"] and flags["integer"]:
            raise ConfigError(file, where, "log and integer exclude each other")
        if flags["log"] and lo <= 0:
            raise ConfigError(file, f"{where}.bounds", f"a log-scale key needs bounds > 0, got "
                              f"[{bounds[0]}, {bounds[1]}]")
        if flags["integer"] and not all(float(b).is_integer() for b in bounds):
            raise ConfigError(file, f"{where}.bounds", f"an integer key needs integer bounds, "
                              f"got [{bounds[0]}, {bounds[1]}]")
        keys.append(DesignKey(name, (lo, hi), log=flags["log"], integer=flags["integer"]))
    return tuple(keys)


def _flatten(table: Mapping, prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in table.items():
        key = f"{prefix}{k}"
        if isinstance(v, Mapping) and not ({"bounds", "dist", "log", "integer"} & set(v)):
            out.update(_flatten(v, f"{key}."))
        else:
            out[key] = v
    return out


def _simplex(raw: Mapping, file: str | os.PathLike) -> Design:
    keys = raw.get("keys", list(WEIGHTS))
    if (not isinstance(keys, list) or len(keys) < 2
            or not all(isinstance(k, str) and k for k in keys)):
        raise ConfigError(file, "design.keys", f"a simplex takes a list of at least two dotted "
                          f"keys (the weights), got {keys!r}")
    if len(set(keys)) != len(keys):
        raise ConfigError(file, "design.keys", f"names a key twice: {keys!r}")
    raw_step = raw.get("step")
    if not _number(raw_step) or not 0 < raw_step <= 0.5:
        raise ConfigError(file, "design.step", f"expected a number in (0, 0.5], got "
                          f"{raw_step!r}")
    step = float(raw_step)
    n = 1 / step
    if abs(n - round(n)) > 1e-9 * n:
        raise ConfigError(file, "design.step", f"must divide 1 into whole steps (0.1, 0.05, "
                          f"0.25, ...), got {step}")
    return Design("simplex", tuple(DesignKey(k, (0.0, 1.0)) for k in keys), step=step)
