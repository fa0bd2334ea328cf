"""``[sample]`` distributions: scipy.stats distributions by name, frozen with their parameters."""

from __future__ import annotations

import difflib
import math
import numbers
import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, cast

import numpy as np

from missionsim.errors import ConfigError


def _stats():
    import scipy.stats  # deferred: a second of import that only [sample] needs

    return scipy.stats


def distribution_names() -> list[str]:
    """Every scipy.stats distribution a ``[sample]`` entry may name."""
    st = _stats()
    return sorted(n for n in dir(st) if isinstance(getattr(st, n), (st.rv_continuous, st.rv_discrete)))


@dataclass(frozen=True)
class Distribution:
    """A named scipy.stats distribution with its parameters (``loc``, ``scale``, shapes)."""

    name: str
    params: tuple[tuple[str, float], ...]

    def frozen(self) -> Any:
        return getattr(_stats(), self.name)(**dict(self.params))

    @property
    def discrete(self) -> bool:
        st = _stats()
        return isinstance(getattr(st, self.name), st.rv_discrete)

    def draw(self, rng: np.random.Generator) -> int | float:
        """One value from ``rng``: an int for a discrete distribution, else a float."""
        value = self.frozen().rvs(random_state=rng)
        return int(value) if self.discrete else float(value)

    def sampler(self) -> Callable[[np.random.Generator], int | float]:
        """:meth:`draw` with the distribution frozen once (the same values, for many runs)."""
        frozen, discrete = self.frozen(), self.discrete

        def draw(rng: np.random.Generator) -> int | float:
            value = frozen.rvs(random_state=rng)
            return int(value) if discrete else float(value)

        return draw

    def draws(self, words: np.ndarray) -> list[int | float]:
        """:meth:`draw` from each run's own generator, given the 4 seed words of each (the rows
        of :func:`.seeds.spawn_states`): one PCG64 is set to each run's stream in turn
        (:func:`.seeds.pcg64_state`) and the distribution's variate method is called as its
        ``rvs`` calls it, without ``rvs``'s checks of the parameters on every call (made once
        here).  The values are :meth:`draw`'s, bit for bit (tests/test_campaign_sampling.py;
        the caller also compares a first run); a distribution with its own ``rvs`` is drawn
        through it."""
        from missionsim.campaign.seeds import pcg64_state

        st = _stats()
        frozen, discrete = self.frozen(), self.discrete
        dist = frozen.dist
        bits = np.random.PCG64(0)
        rng = np.random.Generator(bits)
        values: list[int | float] = []
        own_rvs = type(dist).rvs not in (st.rv_continuous.rvs, st.rv_discrete.rvs)
        args, loc, scale, size = dist._parse_args_rvs(*frozen.args, **{**frozen.kwds,
                                                                        "size": None})
        if own_rvs or np.all(scale == 0) or size != ():
            for w in words:
                bits.state = pcg64_state(w)
                values.append(self._value(frozen.rvs(random_state=rng), discrete))
            return values
        variate = dist._rvs
        for w in words:
            bits.state = pcg64_state(w)
            value = variate(*args, size=size, random_state=rng) * scale + loc
            values.append(int(value) if discrete else float(value))
        return values

    @staticmethod
    def _value(value: Any, discrete: bool) -> int | float:
        return int(value) if discrete else float(value)

    def to_dict(self) -> dict[str, Any]:
        return {"dist": self.name, **dict(self.params)}


def parse_distribution(spec: Any, file: str | os.PathLike, key: str) -> Distribution:
    """Check a ``{dist = "norm", loc = 0, scale = 1}`` table; ConfigError names ``key``."""
    if not isinstance(spec, Mapping) or "dist" not in spec:
        raise ConfigError(file, key, 'must be a table such as { dist = "norm", loc = 0.0, '
                          f'scale = 1.0 }}, got {type(spec).__name__} {spec!r}')
    name = spec["dist"]
    st = _stats()
    if not isinstance(name, str) or not isinstance(getattr(st, name, None),
                                                   (st.rv_continuous, st.rv_discrete)):
        close = difflib.get_close_matches(str(name), distribution_names(), n=3)
        hint = f" (did you mean {', '.join(close)}?)" if close else ""
        raise ConfigError(file, f"{key}.dist", f"unknown distribution {name!r}: expected the name "
                          f"of a scipy.stats distribution{hint}")
    params = []
    for p, v in spec.items():
        if p == "dist":
            continue
        if isinstance(v, bool) or not isinstance(v, numbers.Real) or not math.isfinite(v):
            raise ConfigError(file, f"{key}.{p}", f"expected a finite number, got {v!r}")
        params.append((str(p), cast(float, v)))  # an int or a float, as TOML gave it
    dist = Distribution(name, tuple(params))
    try:
        probe = dist.frozen().rvs(random_state=np.random.default_rng(0))
    except (TypeError, ValueError) as e:
        raise ConfigError(file, key, f"bad parameters for {name}: {e}".splitlines()[0]) from None
    if not np.isfinite(probe):
        raise ConfigError(file, key, f"{name} with these parameters draws non-finite values")
    return dist
