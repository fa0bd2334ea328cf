"""Campaign files (docs/reference.md, Campaign file): parse, validate every run, and expand
into run specs.

A campaign names a base scenario and varies it: ``[[case]]`` tables of named overrides, a
``[sweep]`` (the Cartesian product of dotted keys' lists; a key may instead move *with* another
swept key, ``{ with = "fault.p3", values = [...] }``), a ``[sample]`` (scipy.stats
distributions drawn per run), ``replications`` of every (case, sweep point), and ``maps``
distinct random maps.  ``[report]`` says how ``missionsim report`` compares the cases;
``max_runs`` bounds the runs.  :func:`load_campaign` checks everything, every run's scenario
and map included, before anything runs; each problem is one
:class:`~missionsim.errors.ConfigError` naming the campaign file and the key.

This module reads the file's tables; :mod:`missionsim.campaign.model` holds what they become
and :mod:`missionsim.campaign.expansion` expands them into runs and checks every run.
"""

from __future__ import annotations

import dataclasses
import difflib
import numbers
import os
import unicodedata
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from missionsim.campaign import inputs
from missionsim.campaign.code import code_hashes
from missionsim.campaign.design import Design, parse_design, point_name, point_width
from missionsim.campaign.expansion import (
    build_scenario,
    check_run_count,
    expand,
    one_per_component_choice,
    validate_runs,
)
from missionsim.campaign.model import (
    DEFAULT_PAIRED,
    Campaign,
    Case,
    ReportSpec,
    RunList,
    RunSpec,
)
from missionsim.campaign.sampling import Distribution, parse_distribution
from missionsim.config import Scenario, dir_name_problem, load_scenario
from missionsim.config.loading import read_toml
from missionsim.errors import ConfigError, option
from missionsim.params import INT64_MAX, INT64_MIN
from missionsim.provenance import chosen_components
from missionsim.reading import file_kind

__all__ = ["MAX_RUNS", "REPORT_KEYS", "TOP_KEYS", "Campaign", "Case", "ReportSpec", "RunSpec",
           "build_scenario", "campaign_from_mapping", "load_campaign"]

TOP_KEYS = ("name", "scenario", "replications", "seed", "maps", "common_random_numbers",
            "case", "sweep", "sample", "design", "report", "max_runs")
#: The most runs a campaign may expand to unless its ``max_runs`` key says more.
MAX_RUNS = 100_000
REPORT_KEYS = ("baseline", "metrics", "x", "optimum")


def load_campaign(path: str | os.PathLike, overrides: Mapping[str, Any] | None = None,
                  expand_runs: bool = True) -> Campaign:
    """Read a campaign file, validate it and every run's scenario, and expand it into runs.

    ``overrides`` (dotted key -> value, the command line's ``--set``) set keys of the campaign
    file or of its base scenario (:func:`split_settings` tells which): a campaign key
    (``replications``, ``maps``, ``seed``, ``report.baseline``, ``sweep.fault.p1``, a case's
    key ``case[s2].cost.w_time`` ...) is set in the file's tables before they are read, as if
    the file said so; any other key changes the base scenario of every run, and may not be one
    that a case, the sweep or the sample varies.  ``expand_runs=False``: the tables and the base
    scenario only, with no runs (``runs`` is empty; :attr:`Campaign.run_count` counts them):
    what a dry run of very many runs shows."""
    file = Path(path)
    data = read_toml(file, "campaign file")
    settings = dict(overrides or {})
    in_file, base = split_settings(settings)
    if in_file:
        data = set_campaign_keys(data, in_file, file)
    try:
        campaign = campaign_from_mapping(data, file, base, expand_runs)
    except ConfigError as e:
        source = _set_source(e.key, in_file)
        if source is None:
            raise
        raise ConfigError(file, e.key, f"{e.message} (set by {option('set')} {source})") \
            from None
    return dataclasses.replace(campaign, settings=settings)


# ---- --set of campaign keys -------------------------------------------------------------------

def split_settings(settings: Mapping[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """The ``--set`` assignments of a campaign split into those of the campaign file and those
    of its base scenario.

    A key belongs to the campaign file when its first dotted part is one of the file's own keys
    (:data:`TOP_KEYS`: ``name``, ``seed``, ``replications``, ``maps``, ``case``, ``sweep``,
    ``sample``, ``report``, ...) or it starts with ``case[NAME]``; every other key is the base
    scenario's.  ``name`` and ``seed`` are therefore the campaign's (its folder and master
    seed): in a campaign the base scenario's own name and seed are not used, every run's seed
    derives from the master seed."""
    in_file: dict[str, Any] = {}
    base: dict[str, Any] = {}
    for key, value in settings.items():
        head = key.split(".", 1)[0]
        (in_file if head in TOP_KEYS or key.startswith("case[") else base)[key] = value
    return in_file, base


def set_campaign_keys(data: Mapping, settings: Mapping[str, Any], file: Path) -> dict:
    """A copy of the campaign file's tables with ``settings`` (dotted campaign keys, see
    :func:`split_settings`) set in them.

    ``case[NAME].KEY`` (or ``case.NAME.KEY`` for a name without a dot) sets ``KEY`` in the
    case named NAME; another dotted key is set in the tables it names, in whichever spelling the
    file used (``[sweep.fault] p1 = ...`` or ``[sweep] "fault.p1" = ...``), or created."""
    import copy

    out = copy.deepcopy(dict(data))
    for key, value in settings.items():
        if key.startswith("case[") or key.startswith("case."):
            name, rest = _case_key(key, out.get("case"), file)
            table = _case_table(out, name)
            _set_in(table, rest.split("."), value, key)
        else:
            _set_in(out, key.split("."), value, key)
    return out


def _case_key(key: str, cases: Any, file: Path) -> tuple[str, str]:
    """The case name and the key within it of ``case[NAME].KEY`` or ``case.NAME.KEY``."""
    names = [c.get("name", f"case{i}") for i, c in enumerate(cases or [], 1)
             if isinstance(c, Mapping)]
    if key.startswith("case["):
        name, sep, rest = key[len("case["):].partition("].")
    else:  # case.NAME.KEY: the longest case name that fits (a name may hold a dot)
        body = key[len("case."):]
        fits = [n for n in names if isinstance(n, str) and body.startswith(n + ".")]
        name = max(fits, key=len) if fits else body.split(".", 1)[0]
        sep, rest = ".", body[len(name) + 1:]
    if not sep or not rest:
        raise ConfigError(f"{option('set')} {key}", None, "expected case[NAME].KEY=VALUE (or "
                          "case.NAME.KEY=VALUE), a dotted key of the case named NAME")
    if name not in names:
        raise ConfigError(f"{option('set')} {key}", None, f"names no case of {file}: "
                          f"{name!r} (cases: {', '.join(map(str, names)) or 'none'})")
    return name, rest


def _case_table(data: dict, name: str) -> dict:
    for i, table in enumerate(data["case"], 1):
        if isinstance(table, Mapping) and table.get("name", f"case{i}") == name:
            return table  # type: ignore[return-value]  # a dict of the deep copy
    raise AssertionError(name)  # pragma: no cover - _case_key found it


def _set_in(table: dict, parts: list[str], value: Any, key: str) -> None:
    """Set the dotted ``parts`` in ``table``: where a level already holds the rest as one
    quoted dotted key, there; else one table per part (made where missing)."""
    for i in range(len(parts) - 1):
        rest = ".".join(parts[i:])
        if rest in table:
            table[rest] = value
            return
        node = table.get(parts[i])
        if node is None:
            node = table[parts[i]] = {}
        if not isinstance(node, dict):
            raise ConfigError(f"{option('set')} {key}", None, f"{'.'.join(parts[:i + 1])} is "
                              f"not a table in the campaign file (it is {node!r})")
        table = node
    table[parts[-1]] = value


def _set_source(error_key: str | None, settings: Mapping[str, Any]) -> str | None:
    """The ``--set`` assignment an error's key came from (the key itself, a table above or
    below it, or the case it sets a key of), or None."""
    if not error_key:
        return None
    for key, value in settings.items():
        spelled = ("case[" + key[len("case."):].replace(".", "].", 1)
                   if key.startswith("case.") else key)
        case = spelled.split("].", 1)[0] + "]" if spelled.startswith("case[") else None
        for k in (key, spelled):
            if (error_key == k or error_key.startswith(k + ".") or k.startswith(error_key + ".")
                    or (case is not None and error_key.startswith(case))):
                return f"{key}={value!r}"
    return None


def campaign_from_mapping(data: Mapping, file: str | os.PathLike,
                          overrides: Mapping[str, Any] | None = None,
                          expand_runs: bool = True) -> Campaign:
    """Validate parsed campaign data; ``file`` names errors and anchors ``scenario``;
    ``overrides`` change the base scenario (see :func:`load_campaign`)."""
    file = Path(file)
    for k in data:
        if k not in TOP_KEYS:
            close = difflib.get_close_matches(str(k), TOP_KEYS, n=1)
            hint = f"did you mean '{close[0]}'? " if close else ""
            raise ConfigError(file, str(k), f"unknown key ({hint}known: {', '.join(TOP_KEYS)})")
    name = _get(data, file, "name", str, file.stem)
    problem = dir_name_problem(name)
    if problem:
        raise ConfigError(file, "name", problem)
    replications = _get(data, file, "replications", int, 1)
    if replications < 1:
        raise ConfigError(file, "replications", f"must be >= 1, got {replications}")
    master = _get(data, file, "seed", int, 0)
    if master < 0:
        raise ConfigError(file, "seed", f"must be >= 0, got {master}")
    maps = _get(data, file, "maps", int, None)
    if maps is not None and not 1 <= maps <= replications:
        raise ConfigError(file, "maps", f"must be between 1 and replications ({replications}), "
                          f"got {maps}")
    crn = _get(data, file, "common_random_numbers", bool, True)
    max_runs = _get(data, file, "max_runs", int, MAX_RUNS)
    if max_runs < 1:
        raise ConfigError(file, "max_runs", f"must be >= 1, got {max_runs}")
    scenario_file, base = _base_scenario(data, file)
    cases = _cases(data.get("case"), file)
    sweep, linked = _sweep(data.get("sweep"), file)
    sample = _sample(data.get("sample"), file)
    design = None
    if "design" in data:
        design = parse_design(data["design"], file)
        cases = _design_cases(design, cases, "case" not in data, sweep, sample, base, master,
                              max_runs, replications, file)
    if overrides:
        _check_overrides(overrides, cases, sweep, sample, maps)
        base = base.replace(**dict(overrides))
    report = _report(data.get("report"), cases, sweep, linked, file, design)
    _check_conflicts(cases, sweep, sample, maps, file)
    check_run_count(len(cases), [len(v) for k, v in sweep.items() if k not in linked],
                    replications, max_runs, file)
    runs: RunList | tuple = ()
    hashes: dict[str, str] = {}
    code: dict[str, str] = {}
    fingerprint = ""
    if expand_runs:
        runs = expand(cases, sweep, linked, sample, replications, master, maps, crn)
        read = validate_runs(runs, base, cases, sweep, sample, maps, file)
        hashes = inputs.input_hashes(scenario_file, read)
        code = code_hashes(chosen_components(build_scenario(base, spec)
                                             for spec in one_per_component_choice(runs)))
        fingerprint = inputs.fingerprint(base.to_dict(), runs, hashes, code)
    return Campaign(name=name, file=file.absolute(), scenario_file=scenario_file, base=base,
                    replications=replications, seed=master, maps=maps,
                    common_random_numbers=crn, cases=cases, sweep=sweep, sample=sample,
                    runs=runs, linked=linked, report=report, input_hashes=hashes,
                    code=code, fingerprint=fingerprint, design=design,
                    design_cases=_base_names(data, cases, design))


# ---- sections ---------------------------------------------------------------------------------

def _get(data: Mapping, file: Path, key: str, kind: type, default: Any) -> Any:
    if key not in data:
        return default
    v = data[key]
    ok = isinstance(v, bool) if kind is bool else (
        isinstance(v, numbers.Integral) and not isinstance(v, bool) if kind is int
        else isinstance(v, kind))
    if not ok:
        raise ConfigError(file, key, f"expected {'an integer' if kind is int else kind.__name__}, "
                          f"got {type(v).__name__} {v!r}")
    if kind is int and not INT64_MIN <= v <= INT64_MAX:  # it could not be stored in a table
        raise ConfigError(file, key, f"must be a 64-bit integer (at most {INT64_MAX}), got {v}")
    return int(v) if kind is int else v


def _base_scenario(data: Mapping, file: Path) -> tuple[Path, Scenario]:
    if "scenario" not in data:
        raise ConfigError(file, "scenario", "missing: the base scenario file (relative to the "
                          "campaign file)")
    raw = data["scenario"]
    if not isinstance(raw, str) or not raw:
        raise ConfigError(file, "scenario", f"expected a path string, got {raw!r}")
    path = (file.parent / raw).absolute()
    kind = file_kind(path)
    if kind == "missing":
        raise ConfigError(file, "scenario", f"base scenario not found: {path}")
    if kind is not None:
        raise ConfigError(file, "scenario", f"the base scenario {path} is {kind}, not a file")
    return path, load_scenario(path)  # an invalid base scenario names its own file and key


def _check_overrides(overrides: Mapping[str, Any], cases: tuple[Case, ...],
                     sweep: dict[str, list], sample: dict[str, Distribution],
                     maps: int | None) -> None:
    """An override of the base may not set what the campaign varies (it would be lost)."""
    varied = [("sweep", list(sweep)), ("sample", list(sample)),
              *((f"case[{c.name}]", list(c.overrides)) for c in cases)]
    if maps:
        varied.append(("maps", ["map.seed"]))
    for key in overrides:
        for where, keys in varied:
            if key in keys or key == "seed" and "seed" in keys:
                raise ConfigError(f"{option('set')} {key}", None, f"{where} varies {key}; an "
                                  "override of the base scenario cannot set it")


def _flatten(table: Mapping, prefix: str = "",
             leaf: Callable[[Mapping], bool] = lambda v: False) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in table.items():
        key = f"{prefix}{k}"
        if isinstance(v, Mapping) and not leaf(v):
            out.update(_flatten(v, f"{key}.", leaf))
        else:
            out[key] = v
    return out


def _beside(file: Path, value: Any) -> Any:
    """A relative path written in the campaign file, made absolute against the campaign file's
    folder (as the base scenario's own ``map.file`` is against the scenario's)."""
    if isinstance(value, str) and value and not Path(value).is_absolute():
        return str((file.parent / value).absolute())
    return value


def _cases(raw: Any, file: Path) -> tuple[Case, ...]:
    if raw is None:
        return (Case("base", {}),)
    if not isinstance(raw, list) or not all(isinstance(c, Mapping) for c in raw):
        raise ConfigError(file, "case", "must be an array of tables: write [[case]], not [case]")
    if not raw:
        raise ConfigError(file, "case", "must not be empty")
    cases: list[Case] = []
    for i, table in enumerate(raw, 1):
        name = table.get("name", f"case{i}")
        if not isinstance(name, str) or not name.strip():
            raise ConfigError(file, f"case[{i}].name", f"expected a non-empty string, got {name!r}")
        if any(unicodedata.category(c) == "Cc" for c in name):
            raise ConfigError(file, f"case[{i}].name", f"must not contain a control character "
                              f"(a newline, a tab), got {name!r}")
        if any(c.name == name for c in cases):
            raise ConfigError(file, f"case[{name}].name", f"two cases are named {name!r}")
        overrides = _flatten({k: v for k, v in table.items() if k != "name"})
        if "map.file" in overrides:
            overrides["map.file"] = _beside(file, overrides["map.file"])
        cases.append(Case(name, overrides))
    return tuple(cases)


def _sweep(raw: Any, file: Path) -> tuple[dict[str, list], dict[str, str]]:
    """The swept keys and their lists, and the linked keys (key -> the axis it moves with)."""
    if raw is None:
        return {}, {}
    if not isinstance(raw, Mapping):
        raise ConfigError(file, "sweep", "must be a table of dotted keys and lists")
    flat = _flatten(raw, leaf=lambda v: "with" in v or "values" in v)
    if not flat:
        raise ConfigError(file, "sweep", "is empty: give at least one dotted key and its list of "
                          "values, or remove [sweep]")
    sweep: dict[str, list] = {}
    linked: dict[str, str] = {}
    for key, values in flat.items():
        if isinstance(values, Mapping):  # { with = "other.key", values = [...] }
            unknown = sorted(set(values) - {"with", "values"})
            if unknown:
                raise ConfigError(file, f"sweep.{key}.{unknown[0]}", "unknown key (a linked "
                                  "sweep takes 'with' and 'values')")
            leader = values.get("with")
            if not isinstance(leader, str):
                raise ConfigError(file, f"sweep.{key}.with", "expected the dotted key this one "
                                  f"moves with, got {leader!r}")
            linked[key] = leader
            values = values.get("values")
        if not isinstance(values, list):
            raise ConfigError(file, f"sweep.{key}", f"expected a list of values, got "
                              f"{type(values).__name__} {values!r}")
        if not values:
            raise ConfigError(file, f"sweep.{key}", "is an empty list: a sweep needs at least one "
                              "value")
        sweep[key] = [_beside(file, v) for v in values] if key == "map.file" else values
    for key, leader in linked.items():
        if leader not in sweep or leader in linked:
            raise ConfigError(file, f"sweep.{key}.with", f"{leader!r} is not a swept key with "
                              "its own list")
        if len(sweep[key]) != len(sweep[leader]):
            raise ConfigError(file, f"sweep.{key}.values", f"has {len(sweep[key])} values but "
                              f"{leader} has {len(sweep[leader])}: a linked key needs one value "
                              "per value of the key it moves with")
    return sweep, linked


def _report(raw: Any, cases: tuple[Case, ...], sweep: dict[str, list], linked: dict[str, str],
            file: Path, design: Design | None = None) -> ReportSpec:
    simplex = design is not None and design.method == "simplex"
    if raw is None:
        return ReportSpec(metrics=SIMPLEX_METRICS) if simplex else ReportSpec()
    if not isinstance(raw, Mapping):
        raise ConfigError(file, "report", "must be a table")
    for k in raw:
        if k not in REPORT_KEYS:
            raise ConfigError(file, f"report.{k}", f"unknown key (known: {', '.join(REPORT_KEYS)})")
    baseline = raw.get("baseline")
    names = [c.name for c in cases]
    if baseline is not None and baseline not in names:
        raise ConfigError(file, "report.baseline", f"names no case: {baseline!r} (cases: "
                          f"{', '.join(names)})")
    metrics = raw.get("metrics", list(SIMPLEX_METRICS if simplex else DEFAULT_PAIRED))
    if (not isinstance(metrics, list) or not metrics
            or not all(isinstance(m, str) and m for m in metrics)):
        raise ConfigError(file, "report.metrics", f"expected a list of summary metric names, "
                          f"got {metrics!r}")
    if simplex and (len(metrics) != 2 or metrics[0] == metrics[1]):
        raise ConfigError(file, "report.metrics", f"a simplex design trades off two outputs: "
                          f"name two metrics, got {metrics!r}")
    x = raw.get("x")
    axes = [k for k in sweep if k not in linked]
    if x is not None and x not in axes:
        raise ConfigError(file, "report.x", f"must be a swept key ({', '.join(axes) or 'none'}), "
                          f"got {x!r}")
    optimum = raw.get("optimum", False)
    if not isinstance(optimum, bool):
        raise ConfigError(file, "report.optimum", f"expected true or false, got {optimum!r}")
    return ReportSpec(baseline=baseline, metrics=tuple(metrics), x=x, optimum=optimum)


#: The two outputs a simplex design trades off unless ``[report] metrics`` names others.
SIMPLEX_METRICS = ("mission_time", "fault_eom_true")


def _design_cases(design: Design, cases: tuple[Case, ...], implicit: bool,
                  sweep: dict[str, list], sample: dict[str, Distribution], base: Scenario,
                  master: int, max_runs: int, replications: int,
                  file: Path) -> tuple[Case, ...]:
    """Every (case, design point) as a case: the case's overrides with the point's values
    (named ``d007``, or ``s4:d007`` when the file has ``[[case]]`` tables)."""
    if sweep:
        raise ConfigError(file, "sweep", "a campaign with [design] takes no [sweep]: put the "
                          "swept keys in the design, or the values in [[case]] tables")
    for key in design.names:
        if key in sample:
            raise ConfigError(file, f"sample.{key}", "is also a design key; vary a key in one "
                              "place only")
        for case in cases:
            if key in case.overrides:
                raise ConfigError(file, f"design.keys.{key}" if design.method != "simplex"
                                  else "design.keys", f"{key} is also set by case "
                                  f"{case.name!r}; vary a key in one place only")
    check_run_count(len(cases) * design.size, [], replications, max_runs, file)
    points = design.points(master)
    try:
        base.replace(**{**cases[0].overrides, **points[0]})
    except ConfigError as err:  # a key the scenario does not have, or a bad value
        bad = next((k for k in design.names if err.key == k or (err.key or "").startswith(
            f"{k}.") or k.startswith(f"{err.key}.")), None)
        if bad is not None:  # the rest is checked (and blamed) run by run
            where = f"design.keys.{bad}" if design.method != "simplex" else "design.keys"
            raise ConfigError(file, where, f"{err.key}: {err.message}") from None
    width = point_width(len(points))
    return tuple(Case(point_name(None if implicit else case.name, i, width),
                      {**case.overrides, **point})
                 for case in cases for i, point in enumerate(points))


def _base_names(data: Mapping, cases: tuple[Case, ...], design: Design | None) -> tuple[str, ...]:
    """The cases a design's points were made for (``base`` when the file has no [[case]])."""
    if design is None:
        return ()
    return tuple(dict.fromkeys(c.name.rsplit(":", 1)[0] if "case" in data else "base"
                               for c in cases))


def _sample(raw: Any, file: Path) -> dict[str, Distribution]:
    if raw is None:
        return {}
    if not isinstance(raw, Mapping):
        raise ConfigError(file, "sample", "must be a table of dotted keys and distributions")
    flat = _flatten(raw, leaf=lambda v: "dist" in v)
    if not flat:
        raise ConfigError(file, "sample", "is empty: give at least one dotted key and its "
                          "distribution, or remove [sample]")
    return {k: parse_distribution(v, file, f"sample.{k}") for k, v in flat.items()}


def _check_conflicts(cases: tuple[Case, ...], sweep: dict[str, list],
                     sample: dict[str, Distribution], maps: int | None, file: Path) -> None:
    for key in sample:
        if key in sweep:
            raise ConfigError(file, f"sample.{key}", "is also swept in [sweep]; vary a key in one "
                              "place only")
    for case in cases:
        for key in case.overrides:
            for table, keys in (("sweep", sweep), ("sample", sample)):
                if key in keys:
                    raise ConfigError(file, f"{table}.{key}", f"is also set by case "
                                      f"{case.name!r}; vary a key in one place only")
    if maps:
        tables: list[tuple[str, Mapping[str, Any]]] = [
            ("sweep", sweep), ("sample", sample),
            *((f"case[{c.name}]", c.overrides) for c in cases)]
        for table, varied in tables:
            if "map.seed" in varied:
                raise ConfigError(file, f"{table}.map.seed", "conflicts with maps (which derives "
                                  "map.seed per replication); set one of them")
