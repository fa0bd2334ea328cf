"""What a campaign file says, validated: :class:`Campaign`, its cases and its runs
(:class:`RunSpec`), and how ``missionsim report`` compares the cases (:class:`ReportSpec`)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from missionsim.campaign.sampling import Distribution
from missionsim.config import Scenario

if TYPE_CHECKING:
    from missionsim.campaign.design import Design

__all__ = ["DEFAULT_PAIRED", "Campaign", "Case", "ReportSpec", "RunSpec"]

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
    runs: tuple[RunSpec, ...]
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
