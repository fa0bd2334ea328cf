"""What a campaign file says, validated: :class:`Campaign`, its cases and its runs
(:class:`RunSpec`), and how ``missionsim report`` compares the cases (:class:`ReportSpec`)."""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, overload

import numpy as np

from missionsim.campaign.sampling import Distribution
from missionsim.config import Scenario

if TYPE_CHECKING:
    from missionsim.campaign.design import Design

__all__ = ["DEFAULT_PAIRED", "Campaign", "Case", "ReportSpec", "RunList", "RunSpec"]

#: The metrics paired against the baseline case when ``[report] metrics`` is not given.
DEFAULT_PAIRED = ("fault_eom_true", "damage")


@dataclass(frozen=True)
class Case:
    """A named set of dotted-key overrides of the base scenario."""

    name: str
    overrides: dict[str, Any]


@dataclass(frozen=True)
class ReportSpec:
    """How ``missionsim report`` compares the cases (the ``[report]`` table).

    ``baseline``: the case every other case is paired against (same sweep point and
    replication: the same map and noise under common random numbers); ``metrics``: the summary
    metrics compared; ``x``: the swept key the sweep figures put on their x axis (default the
    first); ``optimum``: also compute each run's full-knowledge damage optimum (scipy on the
    true corner graph) and compare the damage with it.
    """

    baseline: str | None = None
    metrics: tuple[str, ...] = DEFAULT_PAIRED
    x: str | None = None
    optimum: bool = False

    def to_dict(self) -> dict[str, Any]:
        return {"baseline": self.baseline, "metrics": list(self.metrics), "x": self.x,
                "optimum": self.optimum}


@dataclass(frozen=True)
class RunSpec:
    """One run: its identity (case, sweep point, replication), its overrides and noise seed."""

    index: int
    case: str
    point: int
    replication: int
    seed: int
    overrides: dict[str, Any]

    @property
    def run_id(self) -> str:
        return f"{self.case}/p{self.point}/r{self.replication}"

    def to_dict(self) -> dict[str, Any]:
        return {"index": self.index, "case": self.case, "point": self.point,
                "replication": self.replication, "seed": self.seed, "overrides": self.overrides}


class RunList(Sequence[RunSpec]):
    """Every run of a campaign, in run order, held as columns: a :class:`RunSpec` is made
    when it is asked for (10^6 runs take a few megabytes, not a gigabyte of objects).

    The runs come in ``groups`` (a case and a sweep point: its name, point number and the
    overrides every run of it shares), each of ``replications`` runs: run ``i`` is replication
    ``i % replications`` of group ``i // replications``.  Per run: its ``seed`` and the
    ``drawn`` overrides (key -> one value per run: the ``[sample]`` draws and ``map.seed``),
    which follow the group's own in a run's overrides.
    """

    def __init__(self, groups: Sequence[tuple[str, int, dict[str, Any]]], replications: int,
                 seeds: np.ndarray | list[Any], drawn: dict[str, np.ndarray | list[Any]]
                 ) -> None:
        self.groups = list(groups)
        self.replications = replications
        self.seeds = seeds
        self.drawn = drawn
        self._n = len(self.groups) * replications

    def __len__(self) -> int:
        return self._n

    def _spec(self, i: int) -> RunSpec:
        g, r = divmod(i, self.replications)
        case, point, shared = self.groups[g]
        overrides = dict(shared)
        for key, values in self.drawn.items():
            v = values[i]
            overrides[key] = v.item() if isinstance(v, np.generic) else v
        seed = self.seeds[i]
        return RunSpec(i, case, point, r, seed.item() if isinstance(seed, np.generic) else seed,
                       overrides)

    @overload
    def __getitem__(self, i: int) -> RunSpec: ...

    @overload
    def __getitem__(self, i: slice) -> tuple[RunSpec, ...]: ...

    def __getitem__(self, i: int | slice) -> RunSpec | tuple[RunSpec, ...]:
        if isinstance(i, slice):
            return tuple(self._spec(j) for j in range(*i.indices(self._n)))
        j = int(i)
        if j < 0:
            j += self._n
        if not 0 <= j < self._n:
            raise IndexError(f"run {i} of {self._n}")
        return self._spec(j)

    def __iter__(self) -> Iterator[RunSpec]:
        return (self._spec(i) for i in range(self._n))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Sequence) or isinstance(other, str):
            return NotImplemented
        return len(self) == len(other) and all(a == b for a, b in zip(self, other))

    __hash__ = None  # type: ignore[assignment]  # a sequence of mutable specs

    def __repr__(self) -> str:
        return f"RunList({self._n} runs in {len(self.groups)} groups)"

    def first_of_groups(self, replications: int) -> Iterator[RunSpec]:
        """The first ``replications`` runs of every group, in run order."""
        for g in range(len(self.groups)):
            for r in range(min(replications, self.replications)):
                yield self._spec(g * self.replications + r)

    def identities(self) -> dict[str, np.ndarray]:
        """Every run's case (object array), replication and seed, by run index."""
        reps = self.replications
        names = np.empty(len(self.groups), dtype=object)
        names[:] = [g[0] for g in self.groups]
        return {"case": np.repeat(names, reps),
                "replication": np.tile(np.arange(reps, dtype=np.int64), len(self.groups)),
                "seed": np.asarray(self.seeds, dtype=np.int64)
                if isinstance(self.seeds, np.ndarray) else np.array(self.seeds, dtype=object)}

    def texts(self, dumps: Callable[[Any], str]) -> Iterator[str]:
        """``dumps(spec.to_dict())`` of every run, in run order, where ``dumps`` is
        ``json.dumps`` with ``sort_keys`` (and any mapping of the values) applied to values
        one by one: the same text, made from a template per group (for the fingerprint)."""
        drawn = list(self.drawn)
        reps = self.replications
        for g, (case, point, shared) in enumerate(self.groups):
            keys = sorted([*shared, *drawn])
            pieces = []
            for k in keys:
                value = "%s" if k in self.drawn else dumps(shared[k]).replace("%", "%%")
                pieces.append(json.dumps(k).replace("%", "%%") + ": " + value)
            template = ('{"case": ' + dumps(case).replace("%", "%%") + ', "index": %d, '
                        '"overrides": {' + ", ".join(pieces) + '}, "point": ' + str(point)
                        + ', "replication": %d, "seed": %s}')
            order = [k for k in keys if k in self.drawn]
            lo = g * reps
            seeds = self.seeds[lo:lo + reps]
            seed_text = ([str(s) for s in seeds.tolist()] if isinstance(seeds, np.ndarray)
                         else [dumps(s) for s in seeds])
            columns = [_value_texts(self.drawn[k][lo:lo + reps], dumps) for k in order]
            for r in range(reps):
                yield template % (lo + r, *(c[r] for c in columns), r, seed_text[r])


def _value_texts(values: np.ndarray | list[Any], dumps: Callable[[Any], str]) -> list[str]:
    """The JSON text of each value (ints and finite floats without ``json.dumps``)."""
    items = values.tolist() if isinstance(values, np.ndarray) else list(values)
    out = []
    for v in items:
        t = type(v)
        if t is int or (t is float and math.isfinite(v)):
            out.append(repr(v))
        else:
            out.append(dumps(v))
    return out


@dataclass(frozen=True)
class Campaign:
    """A validated campaign and the runs it expands to, in a fixed order."""

    name: str
    file: Path
    scenario_file: Path
    base: Scenario
    replications: int
    seed: int
    maps: int | None
    common_random_numbers: bool
    cases: tuple[Case, ...]
    sweep: dict[str, list]
    sample: dict[str, Distribution]
    runs: Sequence[RunSpec]
    #: swept keys that move with another one (key -> the key it follows), the rest are axes
    linked: dict[str, str] = field(default_factory=dict)
    report: ReportSpec = field(default_factory=ReportSpec)
    #: path -> SHA-256 of the base scenario and of every file a run reads (map files, the
    #: files components name), as they were when the campaign was loaded
    input_hashes: dict[str, str] = field(default_factory=dict)
    #: the plugins loaded and the source of every module that is not an installed release
    #: (:mod:`.code`), as they were when the campaign was loaded
    code: dict[str, str] = field(default_factory=dict)
    #: of the base scenario, every run spec, ``input_hashes`` and ``code`` (:mod:`.inputs`)
    fingerprint: str = ""
    #: the ``[design]`` whose points the cases are (:mod:`.design`), and the cases of the file
    #: the points were made for (``base`` without [[case]] tables)
    design: Design | None = None
    design_cases: tuple[str, ...] = ()

    def design_manifest(self) -> dict[str, Any] | None:
        """What ``missionsim report`` needs of the design: the table, the cases the points
        were made for, the number of points and (for Morris) the points in the unit cube."""
        if self.design is None:
            return None
        out = {**self.design.to_dict(), "seed": self.seed, "cases": list(self.design_cases),
               "points": len(self.cases) // max(1, len(self.design_cases))}
        if self.design.method == "morris":
            out["unit"] = self.design.unit_sample(self.seed).tolist()
        return out
    #: the ``--set`` assignments it was loaded with, as given (campaign keys and base scenario
    #: keys alike: :func:`missionsim.campaign.spec.split_settings`)
    settings: dict[str, Any] = field(default_factory=dict)

    @property
    def axes(self) -> list[str]:
        """The swept keys that span the sweep (the Cartesian product), in file order."""
        return [k for k in self.sweep if k not in self.linked]

    @property
    def override_keys(self) -> list[str]:
        """Every dotted key some run overrides (one runs.parquet column each), in file order."""
        keys: dict[str, None] = {}
        for case in self.cases:
            keys.update(dict.fromkeys(case.overrides))
        keys.update(dict.fromkeys(self.sweep))
        keys.update(dict.fromkeys(self.sample))
        if self.maps:
            keys["map.seed"] = None
        keys.pop("seed", None)  # the run's seed has its own column
        return list(keys)

    @property
    def group_keys(self) -> list[str]:
        """The columns that tell the summary's groups apart: the case and the swept keys (a
        linked key is fixed by the key it moves with)."""
        return ["case", *(k for k in self.axes if k != "seed")]

    @property
    def sweep_points(self) -> int:
        """The points of the sweep: the product of its axes' lengths (1 with no sweep)."""
        return math.prod(len(self.sweep[k]) for k in self.axes)

    @property
    def run_count(self) -> int:
        """The runs the campaign expands to: cases x sweep points x replications (counted,
        also when the runs were not expanded)."""
        return len(self.cases) * self.sweep_points * self.replications

    def describe(self) -> str:
        parts = [f"{len(self.cases)} case{'s' * (len(self.cases) != 1)}"]
        if self.design is not None:
            points = len(self.cases) // max(1, len(self.design_cases))
            parts[0] += (f" ({len(self.design_cases)} x {points} {self.design.method} design "
                         "points)")
        if self.sweep:
            parts.append(f"{self.sweep_points} sweep points")
        parts.append(f"{self.replications} replications")
        text = " x ".join(parts)
        if self.maps:
            text += f", {self.maps} random maps"
        return f"{self.run_count} runs ({text})"
