"""What a worker process does with a run: build its scenario, run the mission, return a record.

A run never raises out of here: an exception becomes a ``failed`` record with its type and
message.  The same functions serve the process pool and Dask workers.

A worker builds its plugin registry afresh (the built-ins, the entry points, the
``MISSIONSIM_PLUGINS`` modules of the campaign's process) and adds the plugins that the
campaign's process registered at run time (:func:`missionsim.plugins.register`, the
``missionsim_use`` fixture, ``plugins.use(pm)``): a module by its name, any other object as a
copy pickled with cloudpickle.  One that can be neither is refused before the first run
(:func:`carried_plugins`), never left out.
"""

from __future__ import annotations

import dataclasses
import importlib
import importlib.machinery
import os
import sys
import types
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from missionsim import plugins
from missionsim.campaign.expansion import build_scenario, dotted_value
from missionsim.campaign.model import RunSpec
from missionsim.config import Scenario
from missionsim.errors import MissionsimError, describe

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
    #: the plugins this process registered at run time: (name, "module", module name) or
    #: (name, "pickle", cloudpickle bytes), in the order of registration
    plugins: tuple[tuple[str, str, Any], ...] = ()

    @classmethod
    def here(cls, base: Scenario, steps: bool = False) -> Job:
        """A job carrying this process's ``MISSIONSIM_*`` environment, import path and the
        plugins it registered at run time (MissionsimError for one that cannot be carried)."""
        env = tuple(sorted((k, v) for k, v in os.environ.items() if k.startswith(ENV_PREFIX)))
        return cls(base=base, steps=steps, env=env, sys_path=tuple(sys.path),
                   plugins=carried_plugins(plugins.registry()))


class WorkerStartError(MissionsimError):
    """A worker could not build the campaign's plugin registry (a carried plugin that does not
    import or unpickle there, a broken ``MISSIONSIM_PLUGINS`` module)."""


def carried_plugins(reg: plugins.Registry) -> tuple[tuple[str, str, Any], ...]:
    """How each plugin registered at run time (:func:`missionsim.plugins.run_time_plugins`)
    travels to a worker: a module that imports by its name, by that name; any other object
    pickled with cloudpickle (which takes a class defined in a notebook or ``__main__`` by
    value).  MissionsimError, naming the plugin, for one that can be neither."""
    out: list[tuple[str, str, Any]] = []
    for name, plugin in plugins.run_time_plugins(reg):
        if isinstance(plugin, types.ModuleType):
            module = plugin.__name__
            top = module.partition(".")[0]
            if sys.modules.get(module) is not plugin or (
                    importlib.machinery.PathFinder.find_spec(top, sys.path) is None
                    and top not in sys.builtin_module_names):
                raise MissionsimError(
                    f"plugin {name}: the module {module!r}, registered in this process, cannot "
                    "be imported by its name in the campaign's workers (it is not on the import "
                    "path); put its folder on PYTHONPATH or name it in MISSIONSIM_PLUGINS")
            out.append((name, "module", module))
            continue
        import cloudpickle

        try:
            data = cloudpickle.dumps(plugin)
        except Exception as exc:  # a lock, an open file, a generator: one line, exit 2
            raise MissionsimError(
                f"plugin {name}: registered in this process, it cannot be carried to the "
                f"campaign's workers: pickling it failed ({type(exc).__name__}: {exc}); keep "
                "what cannot be pickled out of the plugin object (per-mission state belongs in "
                "mission.store), or register it from a module named in MISSIONSIM_PLUGINS"
            ) from None
        out.append((name, "pickle", data))
    return tuple(out)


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
    fingerprint = (job.env, job.sys_path, job.plugins)
    if _APPLIED == fingerprint:
        return
    for k in [k for k in os.environ if k.startswith(ENV_PREFIX)]:
        del os.environ[k]
    os.environ.update(dict(job.env))
    # the workers already use the cores: their kernels run on one thread unless told otherwise
    os.environ.setdefault("MISSIONSIM_THREADS", "1")
    sys.path.extend(p for p in job.sys_path if p not in sys.path)
    plugins.reset()
    pm = plugins.get_plugin_manager()
    for name, how, what in job.plugins:
        try:
            if how == "module":
                plugin = importlib.import_module(what)
            else:
                import pickle

                plugin = pickle.loads(what)
        except Exception as exc:
            raise WorkerStartError(f"plugin {name}, registered in the campaign's process, "
                                   f"cannot be loaded in a worker: {describe(exc)}") from None
        if pm.get_plugin(name) is None and not pm.is_registered(plugin):
            pm.register(plugin, name=name)
    plugins.use(pm)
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
        overrides = {k: dotted_value(resolved, k) for k in spec.overrides}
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
    """Run several specs in order (the unit of work of a Dask task); WorkerStartError when
    the worker cannot build the campaign's registry."""
    try:
        prepare(job)
    except WorkerStartError:
        raise
    except Exception as exc:
        raise WorkerStartError(describe(exc)) from None
    return [execute(spec, job) for spec in specs]
