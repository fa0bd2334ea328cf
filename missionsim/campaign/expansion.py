"""A campaign's runs: the expansion of its cases, sweep (axes and linked keys), sample and
replications into run specs, and the check of every run's scenario and map before any runs."""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from missionsim.campaign import inputs, seeds
from missionsim.campaign.model import Case, RunList, RunSpec
from missionsim.campaign.sampling import Distribution
from missionsim.config import Scenario
from missionsim.errors import ConfigError, PluginError

__all__ = ["build_scenario", "check_run_count", "expand", "unset_value", "validate_runs"]


def check_run_count(cases: int, axes: list[int], replications: int, most: int,
                     file: Path) -> None:
    """Raise ConfigError when the campaign would expand to more than ``most`` runs (counted,
    not expanded: a campaign of 10^8 runs fails at once)."""
    points = math.prod(axes)
    runs = cases * points * replications
    if runs > most:
        raise ConfigError(file, None, f"{runs} runs ({cases} case{'s' * (cases != 1)} x "
                          f"{points} sweep point{'s' * (points != 1)} x {replications} "
                          f"replications) are more than max_runs = {most}; raise max_runs (a "
                          "top-level key) to run them")



def expand(cases: tuple[Case, ...], sweep: dict[str, list], linked: dict[str, str],
           sample: dict[str, Distribution], replications: int, master: int, maps: int | None,
           crn: bool) -> RunList:
    """Every run, in a fixed order: case, then sweep point (the product of the axes, a linked
    key moving with its axis), then replication; each with its overrides and noise seed.

    The runs are held as columns (:class:`~missionsim.campaign.model.RunList`); the noise
    seeds are computed for all runs at once (:func:`.seeds.noise_seeds`), and with common
    random numbers once per replication."""
    axes = [k for k in sweep if k not in linked]
    points = []
    for index in itertools.product(*(range(len(sweep[k])) for k in axes)):
        at = dict(zip(axes, index))
        points.append({k: sweep[k][at[linked.get(k, k)]] for k in sweep})
    reps = np.arange(replications, dtype=np.uint64)
    shared_noise = seeds.noise_seeds(master, [reps]) if crn else None
    groups: list[tuple[str, int, dict[str, Any]]] = []
    seed_parts: list[np.ndarray | list[Any]] = []
    drawn: dict[str, list[Any]] = {k: [] for k in sample if k != "seed"}
    draws = _Draws(sample, master, replications)
    for case in cases:
        for p, point in enumerate(points):
            shared = {**case.overrides, **point}
            group_seed = shared.pop("seed", None) if "seed" in shared else None
            groups.append((case.name, p, shared))
            keys = (seeds.stable_key(case.name), seeds.stable_key(point))
            drawn_seeds: list[Any] = []
            for key in sample:  # each run's value from its own generator, a key at a time
                values = draws.of(key, () if crn else keys)
                if key == "seed":
                    drawn_seeds = values
                else:
                    drawn[key].extend(values)
            if "seed" in sample:
                seed_parts.append(drawn_seeds)
            elif "seed" in case.overrides or "seed" in point:
                seed_parts.append([group_seed] * replications)
            elif crn:
                assert shared_noise is not None
                seed_parts.append(shared_noise)
            else:
                seed_parts.append(seeds.noise_seeds(master, [*keys, reps]))
    all_seeds: np.ndarray | list[Any]
    if all(isinstance(part, np.ndarray) for part in seed_parts):
        all_seeds = (np.concatenate(seed_parts) if seed_parts  # type: ignore[arg-type]
                     else np.zeros(0, np.int64))
    else:  # a seed the campaign sets, as it is (checked with the run's scenario)
        all_seeds = [s for part in seed_parts for s in (
            part.tolist() if isinstance(part, np.ndarray) else part)]
    columns: dict[str, np.ndarray | list[Any]] = dict(drawn)
    if maps:
        map_seeds = np.array([seeds.map_seed(master, m) for m in range(maps)], dtype=np.int64)
        columns["map.seed"] = np.tile(map_seeds[np.arange(replications) % maps], len(groups))
    return RunList(groups, replications, all_seeds, columns)


class _Draws:
    """The ``[sample]`` values of a group's replications, key by key: the value of run
    identity ``(*group, r)`` is the first draw of its own generator,
    ``seeds.sample_rng(master, key, identity)``, computed for all replications at once
    (:func:`.seeds.spawn_states`, :meth:`.Distribution.draws`).  The first value of each key
    is compared with the one-generator-a-run draw; if they differ (another numpy or scipy),
    that key is drawn one generator a run, as before."""

    def __init__(self, sample: dict[str, Distribution], master: int, replications: int) -> None:
        self.sample, self.master = sample, master
        self.reps = np.arange(replications, dtype=np.uint64)
        self.exact: dict[str, bool] = {}
        self.memo: dict[tuple[str, tuple[int, ...]], list[Any]] = {}

    def of(self, key: str, group: tuple[int, ...]) -> list[Any]:
        if (key, group) in self.memo:  # common random numbers: the same in every group
            return list(self.memo[key, group])
        dist = self.sample[key]
        if self.exact.get(key, True):
            words = seeds.spawn_states(self.master, [seeds.SAMPLE, seeds.stable_key(key),
                                                     *group, self.reps])
            values = dist.draws(words)
            if key not in self.exact and len(values):
                first = dist.draw(seeds.sample_rng(self.master, key, (*group, 0)))
                self.exact[key] = values[0] == first and type(values[0]) is type(first)
        if not self.exact.get(key, True):
            values = [dist.draw(seeds.sample_rng(self.master, key, (*group, int(r))))
                      for r in self.reps]
        if not group:
            self.memo[key, group] = values
        return list(values)


def unset_value(key: str, overrides: dict[str, Any], base: dict[str, Any]) -> Any:
    """The value of the dotted ``key`` in a run that does not override it, from its other
    ``overrides`` and the base scenario (``Scenario.to_dict()``): the base's, unless the run
    chooses another component for the key's section (``cost.method``), of which it is then the
    default of that component's own key, or None where the component has no such key (a
    cost function without ``margin``, a fault model that does not use ``p1``)."""
    from missionsim import plugins
    from missionsim.config.schema import PLUGIN_SECTIONS
    from missionsim.sections import builtin_keys

    section, _, leaf = key.partition(".")
    base_value = dotted_value(base, key)
    kind = PLUGIN_SECTIONS.get(section)
    chooser = f"{section}.{kind.key}" if kind is not None else None
    if kind is None or chooser not in overrides or overrides[chooser] == dotted_value(
            base, chooser):
        return base_value
    reg = plugins.registry()
    factory = reg.component(kind.name, overrides[chooser])
    if leaf in builtin_keys(section):
        own = getattr(factory, "own_keys", None)
        return None if own is not None and leaf in _PARIS_KEYS and leaf not in own \
            else base_value
    params = reg.params(kind.name, overrides[chooser])
    return params[leaf].default if leaf in params else None


#: the built-in [fault] keys a fault model uses only when it names them in ``own_keys``
_PARIS_KEYS = ("p1", "p2", "p3")


def dotted_value(data: dict[str, Any], key: str) -> Any:
    """The value of a dotted key in a nested dict (``Scenario.to_dict()``); None when it has no
    such key (a fault model's p1 that the model does not use)."""
    node: Any = data
    for part in key.split("."):
        if not isinstance(node, dict) or part not in node:
            return None
        node = node[part]
    return node


def build_scenario(base: Scenario, spec: RunSpec) -> Scenario:
    """The scenario of one run: the base with the run's overrides (and seed) applied."""
    return base.replace(**{**spec.overrides, "seed": spec.seed})


def one_per_component_choice(runs: Iterable[RunSpec]) -> list[RunSpec]:
    """One run per distinct set of component choices (the scenarios differ only there)."""
    from missionsim.provenance import CHOOSERS

    keys = [f"{section}.{key}" for _, section, key in CHOOSERS]
    seen: dict[tuple, RunSpec] = {}
    if isinstance(runs, RunList) and not set(runs.drawn) & set(keys):
        runs = runs.first_of_groups(1)  # the choices are a group's: its first run has them
    for spec in runs:
        seen.setdefault(tuple(repr(spec.overrides.get(k)) for k in keys), spec)
    return list(seen.values())


def validate_runs(runs: Iterable[RunSpec], base: Scenario, cases: tuple[Case, ...],
                  sweep: dict[str, list], sample: dict[str, Distribution], maps: int | None,
                  file: Path) -> list[Path]:
    """Check every run as ``missionsim run`` would: its scenario (built once for runs that
    differ only by derived seeds) and its map (read or drawn once per distinct map).  Returns
    the files the runs read."""
    from missionsim.kernel.mission import build_fault_model
    from missionsim.world.grid import grid_for

    checked: dict[str, Scenario] = {}
    maps_seen: set[str] = set()
    read: dict[Path, None] = {}
    derived = {"map.seed"} if maps else set()
    # a seed the campaign sets (case, sweep or sample) is checked like any value; derived ones
    # are valid by construction
    explicit_seed = "seed" in sweep or "seed" in sample or any("seed" in c.overrides
                                                                for c in cases)
    if isinstance(runs, RunList) and not sample:
        # the runs of a group differ only by derived seeds: the first run checks the group's
        # scenario and the first ``maps`` runs its maps; every other run would find both
        # checked (the same error, if any, from the same run)
        runs = runs.first_of_groups(maps or 1)
    for spec in runs:
        key = repr((sorted((k, repr(v)) for k, v in spec.overrides.items() if k not in derived),
                    spec.seed if explicit_seed else None))
        scenario = checked.get(key)
        if scenario is None:
            try:
                scenario = build_scenario(base, spec)
            except ConfigError as err:
                raise _blame(err, spec, cases, sweep, sample, file) from None
            if maps and scenario.map.file is not None:
                raise ConfigError(file, "maps", f"needs random maps, but case {spec.case!r} "
                                  f"reads map.file = {scenario.map.file}")
            try:
                build_fault_model(scenario)  # the plugin contract `run` checks before a mission
            except PluginError as err:
                where = f"case {spec.case!r}: " if len(cases) > 1 else ""
                raise PluginError(f"{file}: {where}{err}") from None
            checked[key] = scenario
            read.update(dict.fromkeys(inputs.scenario_inputs(scenario)))
        if maps:  # the map of this replication
            scenario = dataclasses.replace(scenario, map=dataclasses.replace(
                scenario.map, seed=spec.overrides["map.seed"]))
        map_key = repr((scenario.map, scenario.vehicle.start, scenario.vehicle.goal,
                        scenario.limits))
        if map_key in maps_seen:
            continue
        maps_seen.add(map_key)
        try:
            grid_for(scenario)
        except ConfigError as err:
            if maps and err.key == "map.probabilities":
                raise ConfigError(file, "maps", f"the random map of replication "
                                  f"{spec.replication} (map.seed {scenario.map.seed}): "
                                  f"{err.message}") from None
            raise _blame(err, spec, cases, sweep, sample, file, own=True) from None
    return list(read)


def _blame(err: ConfigError, spec: RunSpec, cases: tuple[Case, ...], sweep: dict[str, list],
           sample: dict[str, Distribution], file: Path,
           own: bool = False) -> ConfigError:
    """Re-raise a scenario error of one run against the campaign table that set the key; with
    ``own``, an error on a key no table sets is the base scenario's and stays as it is."""
    case = next(c for c in cases if c.name == spec.case)
    sources = [("sample", list(sample)), ("sweep", list(sweep)),
               (f"case[{case.name}]", list(case.overrides))]
    bad = err.key or ""
    for table, keys in sources:
        for k in keys:
            if bad == k or k.startswith(f"{bad}.") or bad.startswith(f"{k}."):
                where = []
                if table == "sample":
                    drawn = spec.seed if k == "seed" else spec.overrides.get(k)
                    where.append(f"drawn value {drawn!r}")
                if not table.startswith("case[") and len(cases) > 1:
                    where.append(f"case {spec.case!r}")
                if table != "sweep" and sweep:
                    where.append("sweep point " + ", ".join(
                        f"{sk} = {spec.overrides.get(sk)!r}" for sk in sweep))
                where_text = f" ({'; '.join(where)})" if where else ""
                return ConfigError(file, f"{table}.{k}", f"{err.message}{where_text}")
    if own:
        return err
    return ConfigError(file, f"case[{case.name}]", f"{err.key}: {err.message}" if err.key
                       else err.message)
