"""What a worker process does with a run: build its scenario, run the mission, return a record.

A run never raises out of here: an exception becomes a ``failed`` record with its type and
message.  The same functions serve the process pool and Dask workers.
"""

from __future__ import annotations

import dataclasses
import os
import sys
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from missionsim import plugins
from missionsim.campaign.expansion import build_scenario
from missionsim.campaign.model import RunSpec
from missionsim.config import Scenario
from missionsim.errors import describe

#: Environment variables a worker takes over from the process that started the campaign
#: (``MISSIONSIM_PLUGINS`` and any other ``MISSIONSIM_*`` setting of the plugin manager).
ENV_PREFIX = "MISSIONSIM_"


@dataclass(frozen=True)
class Job:
    """What every run of a campaign shares; small, sent once per worker (or per Dask task)."""

    base: Scenario  # the base scenario, validated
    steps: bool = False  # return the per-tick steps of every run
    env: tuple[tuple[str, str], ...] = ()
    sys_path: tuple[str, ...] = ()

    @classmethod
    def here(cls, base: Scenario, steps: bool = False) -> Job:
        """A job carrying this process's ``MISSIONSIM_*`` environment and import path."""
        env = tuple(sorted((k, v) for k, v in os.environ.items() if k.startswith(ENV_PREFIX)))
        return cls(base=base, steps=steps, env=env, sys_path=tuple(sys.path))


@dataclass
class RunRecord:
    """The outcome of one run: its identity, status, resolved overrides and summary scalars."""

    index: int
    run_id: str
    case: str
    replication: int
    seed: int
    status: str  # "ok" or "failed"
    error: str | None
    overrides: dict[str, Any]
    summary: dict[str, Any] = field(default_factory=dict)
    steps: Any = None  # a DataFrame when the job asks for steps

    def to_json(self) -> dict[str, Any]:
        return {"index": self.index, "run_id": self.run_id, "case": self.case,
                "replication": self.replication, "seed": self.seed, "status": self.status,
                "error": self.error, "overrides": self.overrides, "summary": self.summary}

    @classmethod
    def failed(cls, spec: RunSpec, error: str) -> RunRecord:
        return cls(spec.index, spec.run_id, spec.case, spec.replication, spec.seed, "failed",
                   error, dict(spec.overrides))


_APPLIED: tuple | None = None


def prepare(job: Job) -> None:
    """Make this process's plugin registry match the campaign's (once per distinct setting)."""
    global _APPLIED
    fingerprint = (job.env, job.sys_path)
    if _APPLIED == fingerprint:
        return
    for k in [k for k in os.environ if k.startswith(ENV_PREFIX)]:
        del os.environ[k]
    os.environ.update(dict(job.env))
    # the workers already use the cores: their kernels run on one thread unless told otherwise
    os.environ.setdefault("MISSIONSIM_THREADS", "1")
    sys.path.extend(p for p in job.sys_path if p not in sys.path)
    plugins.reset()
    plugins.registry()
    _APPLIED = fingerprint


def scalars(summary: dict[str, Any]) -> dict[str, Any]:
    """The scalar entries of a mission summary as plain Python values (no ``config``)."""
    out: dict[str, Any] = {}
    for k, v in summary.items():
        if isinstance(v, np.generic):
            v = v.item()
        if v is None or isinstance(v, (bool, int, float, str)):
            out[k] = v
    return out


def execute(spec: RunSpec, job: Job) -> RunRecord:
    """Run one mission; any exception becomes a failed record."""
    from missionsim.kernel.mission import run_mission

    try:
        scenario = run_scenario(job.base, spec)
        resolved = scenario.to_dict()
        overrides = {k: _dotted(resolved, k) for k in spec.overrides}
        result = run_mission(scenario)
    except Exception as exc:  # a run never raises out of a campaign
        return RunRecord.failed(spec, describe(exc))
    steps = result.steps if job.steps else None
    return RunRecord(spec.index, spec.run_id, spec.case, spec.replication, spec.seed, "ok", None,
                     overrides, scalars(result.summary), steps)


#: (id of a base scenario, a run's overrides but its seeds) -> (that base, the scenario)
_VALIDATED: dict[tuple[int, str], tuple[Scenario, Scenario]] = {}
#: the overrides a campaign derives per run (valid by construction), set without validation
_DERIVED = frozenset({"map.seed"})


def run_scenario(base: Scenario, spec: RunSpec) -> Scenario:
    """:func:`~missionsim.campaign.expansion.build_scenario` of a run, validated once per
    process for the runs that differ only in their seeds: the noise seed and a derived
    ``map.seed`` are then set on the validated scenario, as the campaign's own check of every
    run does (:func:`~missionsim.campaign.expansion.validate_runs`).  The same scenario as
    ``build_scenario``'s (tests/test_campaign_runs.py)."""
    key = (id(base), repr(sorted((k, repr(v)) for k, v in spec.overrides.items()
                                 if k not in _DERIVED)))
    known = _VALIDATED.get(key)
    if known is None or known[0] is not base:
        scenario = build_scenario(base, spec)
        if len(_VALIDATED) > 256:
            _VALIDATED.clear()
        _VALIDATED[key] = (base, scenario)
        return scenario
    scenario = dataclasses.replace(known[1], seed=spec.seed)
    if "map.seed" in spec.overrides:
        scenario = dataclasses.replace(scenario, map=dataclasses.replace(
            scenario.map, seed=spec.overrides["map.seed"]))
    return scenario


def run_chunk(specs: list[RunSpec], job: Job) -> list[RunRecord]:
    """Run several specs in order (the unit of work of a Dask task)."""
    prepare(job)
    return [execute(spec, job) for spec in specs]


def _dotted(data: dict[str, Any], key: str) -> Any:
    node: Any = data
    for part in key.split("."):
        node = node[part]
    return node
