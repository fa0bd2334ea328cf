"""The reference page, docs/reference.md: every key, column, command and exit code.

The tables are generated from the code that reads and writes them - the scenario schema
(:data:`missionsim.config.SCHEMA`: types, defaults, bounds), the built-in components' own keys
(their ``Param``s), the campaign file's keys, the command line's parser, the output columns -
with the meaning and unit of each written here.  Below the generated part, the page's model
section (docs/reference.md §2, which the code cites) is written by hand.  ``python -m
missionsim.reference`` prints the generated part; ``--write`` rewrites docs/reference.md with it
and keeps the hand-written part.  tests/test_reference.py fails when the page is stale, or when a
key or a column has no entry here.
"""

from __future__ import annotations

import argparse
import dataclasses
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from missionsim.metrics import BUILTIN, MISSION_METRICS

# ---- meanings and units -----------------------------------------------------------------------

def scenario_keys() -> dict[str, tuple[str, str]]:
    """Scenario keys: dotted key -> (meaning, unit), read from each key's declaration (its field
    in :mod:`missionsim.sections`).  "fault units": the fault model's own (a crack length for
    the Paris law, percent of capacity for the battery model); lengths are in cells."""
    from missionsim.sections import key_declarations

    return {k: (d.meaning, d.unit) for k, d in key_declarations().items()}


#: Scenario keys: dotted key -> (meaning, unit)
SCENARIO_KEYS: dict[str, tuple[str, str]] = scenario_keys()

#: Campaign file keys: key -> (type, default, meaning).
CAMPAIGN_KEYS: dict[str, tuple[str, str, str]] = {
    "name": ("string", "the file's stem", "the campaign's name; its folder is "
             "reports/<name>/"),
    "scenario": ("path", "required", "the base scenario file, relative to the campaign file"),
    "replications": ("integer >= 1", "1", "runs of every case and sweep point"),
    "seed": ("integer >= 0", "0", "master seed: every run's seeds derive from it and the run's "
             "identity (SeedSequence)"),
    "maps": ("integer, 1..replications", "absent", "replication r drives random map r mod "
             "maps (map.seed derived per map)"),
    "common_random_numbers": ("boolean", "true", "every case and sweep point of replication "
                              "r shares its noise (and map): a paired design"),
    "case": ("array of tables", "one case, 'base'", "[[case]] tables: a name and dotted "
             "overrides of the base scenario"),
    "sweep": ("table", "absent", "dotted keys -> lists: the Cartesian product; "
              "{ with = KEY, values = [...] } moves a key with another"),
    "sample": ("table", "absent", "dotted keys -> { dist = scipy.stats name, parameters }: a "
               "draw per run"),
    "design": ("table", "absent", "a campaign design (below): every point a case, sharing "
               "maps and noise"),
    "report": ("table", "absent", "how missionsim report compares the cases (below)"),
    "max_runs": ("integer >= 1", "100000", "the most runs the campaign may expand to"),
}
REPORT_TABLE: dict[str, tuple[str, str, str]] = {
    "baseline": ("string", "absent", "the case every other case is paired against (same "
                 "sweep point and replication): paired.csv and the paired figures"),
    "metrics": ("list of strings", '["fault_eom_true", "damage"]; a simplex: '
                '["mission_time", "fault_eom_true"]', "the summary metrics compared; of a "
                "design, the outputs analysed (success_rate too); a simplex trades off two"),
    "x": ("string", "the first swept key", "the swept key on the sweep figures' x axis"),
    "optimum": ("boolean", "false", "also the full-knowledge damage optimum of each run and "
                "damage / optimum"),
}

#: ``[design]`` keys: key -> (type, default, meaning).
DESIGN_TABLE: dict[str, tuple[str, str, str]] = {
    "method": ("string", "required", "sobol (Saltelli's scheme on a scrambled Sobol' sequence, "
               "SALib), morris (SALib), lhs (scrambled Latin hypercube, scipy.stats.qmc) or "
               "simplex (the grid of weights summing to 1)"),
    "keys": ("table; simplex: list", 'simplex: ["cost.w_time", "cost.w_terrain", '
             '"cost.w_prognosis"]', 'dotted key -> [low, high], { bounds = [low, high], log = '
             'true } (log scale, low > 0), { bounds = [low, high], integer = true } or '
             '{ dist = scipy.stats name, parameters } (its quantiles); a simplex: the weight keys'),
    "N": ("integer, a power of 2", "required (sobol)", "Sobol' base sample: N (d + 2) points, "
          "N (2d + 2) with second_order"),
    "second_order": ("boolean", "false", "sobol: also the second-order indices S2"),
    "trajectories": ("integer >= 2", "required (morris)", "Morris trajectories: "
                     "trajectories (d + 1) points"),
    "levels": ("even integer >= 2", "4", "morris: the grid levels per key"),
    "samples": ("integer >= 1", "required (lhs)", "lhs: the points"),
    "step": ("number dividing 1, in (0, 0.5]", "required (simplex)", "simplex: the grid step "
             "(66 triples at 0.1)"),
}

#: Output columns: file -> column -> (meaning, unit).
COLUMNS: dict[str, dict[str, tuple[str, str]]] = {
    "summary.json": {
        "name": ("the scenario's name", ""),
        "seed": ("the noise seed the mission ran with", ""),
        "outcome": ("goal_reached, no_route, end_of_life (the true fault reached critical) or "
                    "step_limit", ""),
        **{name: (m.doc, m.unit) for name, m in BUILTIN.items() if name in MISSION_METRICS},
        "<observer column>": ("a scalar an observer adds (missionsim_mission_finished; "
                              "docs/plugins.md), after the built-in ones", "the observer's"),
        "files": ("the SHA-256 of steps.parquet and plans.parquet as this summary was "
                  "written with them; missionsim.load, report and compare refuse a folder "
                  "whose files differ", ""),
        "provenance": ("missionsim's and Python's versions and the plugin distributions "
                       "used", ""),
        "config": ("the resolved scenario exactly as run (--seed and --set included)", ""),
    },
    "steps.parquet": {
        "t": ("time of the health tick", "s"),
        "x": ("position", "cells"), "y": ("position", "cells"),
        "speed": ("speed of the leg driven before t (0 standing)", "cells/s"),
        "terrain": ("terrain under the vehicle", "terrain"),
        "load": ("load L(te, v) averaged over the tick", ""),
        "fault_true": ("the true fault", "fault units"),
        "measurement": ("the health measurement z", "fault units"),
        "fault_mean": ("the estimate after the update", "fault units"),
        "fault_var": ("its variance", "fault units^2"),
        "<tick column>": ("one float column per tick column an observer declares "
                          "(tick_columns; docs/plugins.md): its value at the tick, NaN where it "
                          "gave none", "the observer's"),
    },
    "plans.parquet": {
        "t": ("time of the replan", "s"),
        "x": ("position s", "cells"), "y": ("position s", "cells"),
        "target_x": ("the chosen next point s'", "cells"),
        "target_y": ("the chosen next point s'", "cells"),
        "exec_x": ("where the vehicle stops executing, s''", "cells"),
        "exec_y": ("where the vehicle stops executing, s''", "cells"),
        "speed": ("the chosen speed", "cells/s"),
        "candidates": ("(node, speed) pairs scored", ""),
        "feasible": ("of which feasible", ""),
        "cost": ("J of the chosen pair", ""),
        "plan_time": ("time of the chosen plan s -> s' -> goal", "s"),
        "plan_terrain": ("its terrain cost", "terrain x cells"),
        "plan_fvar": ("its predicted FVaR_alpha at the end of the mission", "fault units"),
        "plan_fault_mean": ("its predicted mean fault at the end of the mission",
                            "fault units"),
        "plan_fault_var": ("its predicted variance at the end of the mission",
                           "fault units^2"),
        "plan_rul": ("predicted RUL: time until the alpha-quantile reaches critical (the "
                     "plan's time when censored)", "s"),
        "plan_rul_censored": ("the RUL is censored at the plan's horizon", ""),
        "plan_rul_censored_fraction": ("the RUL mass censored at the horizon", "fraction"),
        "mode": ("feasible, or the when_infeasible rule that chose", ""),
        "estimate_mean": ("the prognoser's fault estimate at the replan (m0; the plan's "
                          "prediction starts from it)", "fault units"),
        "pit": ("where the true end-of-mission fault fell in the chosen plan's predicted "
                "distribution, F(truth): the share of the prognoser's draws at or below it "
                "(particle), else Phi((truth - plan_fault_mean) / sqrt(plan_fault_var)); "
                "goal_reached only, else NaN", ""),
        "covered": ("1 when the true end fault <= plan_fvar, 0 when above (goal_reached); "
                    "end_of_life: 0 where plan_fvar < critical (the fault reached critical "
                    "before the goal), else NaN; NaN for step_limit and no_route", ""),
        "rul_true": ("end_of_life: the true time to failure from the replan, end of life - t; "
                     "else NaN (the true RUL is beyond the mission)", "s"),
        "rul_covered": ("end_of_life: 1 when rul_true >= plan_rul, else 0; NaN otherwise", ""),
    },
    "runs.parquet": {
        "case": ("the case", ""),
        "replication": ("the replication", ""),
        "seed": ("the run's noise seed", ""),
        "status": ("ok or failed", ""),
        "error": ("why a failed run failed", ""),
        "<dotted key>": ("one column per overridden scenario key, the value the run used", ""),
        "<summary scalar>": ("every scalar of the run's summary.json, as above", ""),
        "run": ("the run's index in the campaign's run order", ""),
    },
    "summary.csv": {
        "case": ("the case", ""),
        "<swept key>": ("the sweep point (one column per swept key)", ""),
        "runs": ("runs of the group", ""),
        "maps": ("distinct maps the runs drove on, the unit of the intervals when more than "
                 "1; 1: all on one map, the intervals are per run and about that map", ""),
        "ok": ("runs with status ok", ""),
        "failed": ("runs with status failed", ""),
        "goal_reached": ("ok runs that reached the goal", ""),
        "success_rate": ("goal_reached / runs", "fraction"),
        "success_ci95_low": ("its 95% interval: Wilson at the effective size over the maps "
                             "(per run on one map); never a point", "fraction"),
        "success_ci95_high": ("", "fraction"),
        "failure_rate": ("failed / runs", "fraction"),
        "<metric>_mean": ("mean over the ok runs, for every numeric summary scalar", "the "
                          "metric's"),
        "<metric>_std": ("standard deviation of the ok runs (n - 1)", "the metric's"),
        "<metric>_ci95_low": ("95% interval of the mean: t over the maps, cluster-robust "
                              "(per run on one map)", "the metric's"),
        "<metric>_ci95_high": ("", "the metric's"),
    },
    "sensitivity.csv": {
        "case": ("the case of the file the design points were made for (base without "
                 "[[case]])", ""),
        "metric": ("the output (report.metrics): per design point, the mean over its ok "
                   "runs; success_rate the share that reached the goal", ""),
        "index": ("sobol: S1 (first order), ST (total), S2 (second order); morris: mu, "
                  "mu_star, sigma", ""),
        "key": ("the design key (S2: 'key_a x key_b')", ""),
        "value": ("the index (SALib; Morris per the key's whole range)", "sobol: -; morris: "
                  "the metric's"),
        "conf": ("half-width of SALib's 95% bootstrap interval (NaN: none)", "as value"),
    },
    "pareto.csv": {
        "case": ("the case of the file the weights were flown for", ""),
        "point": ("the design point's case name", ""),
        "<weight key>": ("the point's weights (summing to 1)", ""),
        "runs": ("runs of the point", ""),
        "<metric>_mean": ("mean of each of the two outputs over the ok runs", "the metric's"),
        "<metric>_ci95_low": ("95% interval by map (t over the maps, cluster-robust)",
                              "the metric's"),
        "<metric>_ci95_high": ("", "the metric's"),
        "success_rate": ("runs that reached the goal / runs", "fraction"),
        "success_ci95_low": ("Wilson at the effective size over the maps", "fraction"),
        "success_ci95_high": ("", "fraction"),
        "front": ("true: no other point dominates it (paired differences by map, "
                  "docs/design.md)", ""),
        "dominated_by": ("the points that dominate it, space-separated", ""),
    },
    "paired.csv": {
        "<swept key>": ("the sweep point", ""),
        "case": ("the case paired against the baseline", ""),
        "baseline": ("the baseline case", ""),
        "metric": ("the summary metric compared", ""),
        "better": ("the metric's declared direction: lower or higher (is better), or not "
                   "ranked (no win rate)", ""),
        "pairs": ("pairs (same sweep point and replication, both ok)", ""),
        "units": ("independent units: maps (with maps) or pairs", ""),
        "mean_diff": ("mean paired difference case - baseline (over units)", "the metric's"),
        "diff_ci95_low": ("its 95% interval (t over units, cluster-robust)", "the metric's"),
        "diff_ci95_high": ("", "the metric's"),
        "win_rate": ("fraction of pairs where the case is better: lower or higher as the "
                     "metric's direction (better) says; NaN when not ranked", "fraction"),
        "win_ci95_low": ("its 95% interval (Wilson, at the effective size over maps); never "
                         "a point", "fraction"),
        "win_ci95_high": ("", "fraction"),
        "tie_rate": ("fraction of pairs with equal values", "fraction"),
        "median_ratio": ("median ratio, above 1 favouring the case: baseline / case where "
                         "lower is better, case / baseline where higher is (and where not "
                         "ranked); over the pairs where both are positive", ""),
        "compared case": ("missionsim compare of campaigns: the case the campaigns share; "
                          "`case` is then a campaign, `baseline` the first", ""),
    },
    "settings.csv": {
        "setting": ("missionsim compare: a setting that is not the same in every folder: "
                    "`scenario: <key>` (the scenario as it ran, --set included), `campaign: "
                    "<key>` (the campaign file's own keys), `case <name>: <key>` (a case's "
                    "overrides), `plugin <name>`, `version of missionsim`", ""),
        "<folder>": ("its value in that folder, as JSON; – where the folder has none", ""),
    },
}

ENVIRONMENT = {
    "MISSIONSIM_PLUGINS": "extra plugin modules (pkg.mod,other.mod) registered in every "
                          "process, campaign workers included; imported from the import path, "
                          "else from the current folder",
    "MISSIONSIM_BLOCK_PLUGINS": "plugin names (module or entry-point names) to leave out",
    "MISSIONSIM_THREADS": "the most numba threads a large replan may use (workers use 1)",
    "NUMBA_CACHE_DIR": "numba's own: where the compiled kernels are kept when the package's "
                       "__pycache__ folders are read-only (a system-wide install); run and "
                       "campaign stop with one line (exit 2) when no folder is writable",
    "MISSIONSIM_CHROMIUM": "the Chromium the browser test drives (default /usr/bin/chromium)",
    "MISSIONSIM_BROWSER_TEST": "1: the browser test must run, not skip (set by .ci/run)",
}

EXIT_CODES = [("0", "done: every mission outcome counts as done"),
              ("1", "some runs of a campaign failed, or a mission raised"),
              ("2", "invalid input or environment: one line on stderr naming the file and "
                    "the key, no traceback (--debug shows it)"),
              ("130", "interrupted (Ctrl-C); a campaign continues with --resume"),
              ("143", "terminated (SIGTERM); a campaign continues with --resume")]


# ---- the page ---------------------------------------------------------------------------------

def _cell(text: Any) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def _row(*cells: Any) -> str:
    return "| " + " | ".join(_cell(c) for c in cells) + " |"


def _default(value: Any) -> str:
    from missionsim.params import value_text

    return value_text(value)


def scenario_tables() -> list[str]:
    from missionsim.config import SCHEMA, converter_kind, rule_text
    from missionsim.sections import TopLevel

    lines = []
    for section, (cls, keys) in SCHEMA.items():
        defaults = {f.name: f.default for f in dataclasses.fields(cls or TopLevel)}
        lines += ["", f"### {'[' + section + ']' if section else 'Top level'}", "",
                  _row("key", "type", "default", "bounds", "meaning", "unit"),
                  "|---|---|---|---|---|---|"]
        for key, (conv, rule) in keys.items():
            dotted = f"{section}.{key}" if section else key
            meaning, unit = SCENARIO_KEYS[dotted]
            default = "the file's stem" if dotted == "name" else _default(defaults[key])
            lines.append(_row(f"`{dotted}`", converter_kind(conv), default,
                              rule_text(rule) or "–", meaning, unit or "–"))
    return lines


def truth_table() -> list[str]:
    """``[truth]``: the keys it may set, per built-in fault model."""
    from missionsim import plugins
    from missionsim.config.scenario import truth_keys

    reg = plugins.collect(plugins.get_plugin_manager(load_entry_points=False))
    lines = ["", "### [truth]", "",
             "Parameters of the fault model that hold for the ground truth only (a wrong model): "
             "the truth moves by a second instance of the scenario's fault model built with "
             "these values, under its own drive of the loads; the planner and the prognoser "
             "keep the scenario's.  Dotted keys, `\"fault.p1\" = 1.5e-4` (or a table "
             "`[truth.fault]`), each checked like the `[fault]` key it replaces; "
             "`--set truth.fault.p1=...` and a campaign's cases, sweep and sample set them too.  "
             "A key that is not a parameter of the chosen fault model is an error, and so are "
             "`fault.model`, `fault.critical` (the end of life is the mission's) and "
             "`fault.bounded`.  Absent (the default): the truth is the scenario's model.  "
             "summary.json's `config` records them (`truth.fault`).", "",
             _row("fault model", "keys [truth] may set"), "|---|---|"]
    for name in reg.names("fault_model"):
        lines.append(_row(f"`{name}`", ", ".join(f"`fault.{k}`" for k in truth_keys(reg, name))))
    return lines


def component_tables() -> list[str]:
    """The built-in components and their own keys (installed plugin packages document theirs)."""
    from missionsim import plugins

    reg = plugins.collect(plugins.get_plugin_manager(load_entry_points=False))
    lines = ["", _row("kind", "name", "chosen by", "own key", "type", "default", "bounds",
                      "meaning"), "|---|---|---|---|---|---|---|---|"]
    for kind, (_hook, key) in plugins.KINDS.items():
        for name in reg.names(kind):
            params = dict(getattr(reg.get(kind, name), "params", None) or {})
            if not params:
                lines.append(_row(kind, f"`{name}`", f'`{key} = "{name}"`', "–", "", "", "",
                                  ""))
            for own, p in params.items():
                lines.append(_row(kind, f"`{name}`", f'`{key} = "{name}"`',
                                  f"`{key.split('.')[0]}.{own}`", _param_type(p),
                                  _default(p.default), p.bounds or "–", p.doc))
    return lines


def _param_type(p: Any) -> str:
    """The type column of a component's own key: the default's type; "table" for a
    table-valued key, and "... or table" for a key that also takes one by name."""
    kind = "table" if isinstance(p.default, Mapping) else type(p.default).__name__
    return f"{kind} or table" if getattr(p, "by_name", False) else kind


def campaign_tables() -> list[str]:
    lines = ["", _row("key", "type", "default", "meaning"), "|---|---|---|---|"]
    lines += [_row(f"`{k}`", t, d, m) for k, (t, d, m) in CAMPAIGN_KEYS.items()]
    lines += ["", "`[report]`:", "", _row("key", "type", "default", "meaning"),
              "|---|---|---|---|"]
    lines += [_row(f"`report.{k}`", t, d, m) for k, (t, d, m) in REPORT_TABLE.items()]
    lines += ["", "`[design]` (docs/design.md, *Campaign designs*): every design point is a "
              "case (`d007`, or `s4:d007` for the point of case s4), so it composes with "
              "replications, maps, --resume, the workers and Dask as cases do; a design takes "
              "no [sweep].  Sobol' and Morris need SALib (`pip install 'missionsim[design]'`).  "
              "`missionsim report` writes sensitivity.csv (sobol, morris) or pareto.csv "
              "(simplex) with their figures.", "", _row("key", "type", "default", "meaning"),
              "|---|---|---|---|"]
    lines += [_row(f"`design.{k}`", t, d, m) for k, (t, d, m) in DESIGN_TABLE.items()]
    return lines


def metric_table() -> list[str]:
    """Every built-in metric's declaration (a plugin declares its own the same way)."""
    lines = ["", "### Metrics", "",
             "The numeric columns that the terminal tables, the report, `missionsim compare` "
             "and the paired comparisons read, each with its label, unit, the direction in which "
             "it is better (a paired win counts in it; `–`: not ranked, no win rate) and the "
             "format of a value; `table`: shown in the terminal and report tables.  A plugin "
             "declares its summary columns the same way (docs/plugins.md, "
             "`missionsim_register_metrics`).", "",
             _row("metric", "label", "unit", "better", "format", "table"),
             "|---|---|---|---|---|---|"]
    lines += [_row(f"`{m.name}`", m.label, m.unit or "–", m.direction or "–",
                   f"`{m.format}`", "yes" if m.table else "")
              for m in BUILTIN.values()]
    return lines


def column_tables() -> list[str]:
    lines = []
    for file, columns in COLUMNS.items():
        lines += ["", f"### {file}", "", _row("column", "meaning", "unit"), "|---|---|---|"]
        lines += [_row(f"`{c}`", m, u or "–") for c, (m, u) in columns.items()]
    return lines


def _actions(parser: argparse.ArgumentParser) -> list[str]:
    out = []
    for action in parser._actions:
        if isinstance(action, (argparse._HelpAction, argparse._SubParsersAction)):
            continue
        name = ", ".join(action.option_strings) or str(action.metavar or action.dest)
        if action.option_strings and action.nargs != 0:
            name += f" {action.metavar or action.dest.upper()}"
        out.append(f"- `{name}`: {action.help}")
    return out


def cli_section() -> list[str]:
    from missionsim.cli import _parser

    parser = _parser()
    lines = ["", "`missionsim [--version] [--debug] COMMAND ...`", ""]
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    for name, command in sub.choices.items():
        lines += [f"### `missionsim {name}`", "", " ".join((command.description or "").split()),
                  ""]
        lines += _actions(command)
        nested = [a for a in command._actions if isinstance(a, argparse._SubParsersAction)]
        for group in nested:
            for sub_name, sub_cmd in group.choices.items():
                lines += ["", f"`missionsim {name} {sub_name}`:", ""] + _actions(sub_cmd)
        lines.append("")
    lines += ["### Exit codes", "", _row("code", "meaning"), "|---|---|"]
    lines += [_row(c, m) for c, m in EXIT_CODES]
    return lines


def page() -> str:
    lines = [
        "# Reference", "",
        "Every key of a scenario and a campaign file, every output column, the command line, "
        "the exit codes and the map formats.  Generated by `python -m missionsim.reference "
        "--write` from the code that reads and writes them; tests/test_reference.py "
        "fails when this page is stale.  The model behind the keys is §2 at the end of this "
        "page; the choices where the paper leaves room: docs/design.md; plugins: "
        "docs/plugins.md.", "",
        "## Scenario file (TOML)", "",
        "Every key has the default shown; unknown keys are errors (one line naming the file "
        "and the key, exit 2).  Paths are relative to the scenario file.  Units: lengths in "
        "cells (unit squares), time in seconds, the fault in the fault model's own unit.",
        *scenario_tables(), *truth_table(), "",
        "## Components and their own keys", "",
        "A component's own keys live in its section (`fault`, `prognosis`, `estimator`, "
        "`cost`) and are accepted only when the scenario chooses that component.",
        *component_tables(), "",
        "## Campaign file (TOML)", "",
        "Every key below can also be set from the command line, `missionsim campaign FILE "
        "--set KEY=VALUE`, as if the file said so: `replications=4`, `maps=2`, `seed=7`, "
        "`report.baseline=s1-time`, `sweep.fault.p1=[1e-5, 2e-5]`, and a case's key as "
        "`case[NAME].KEY=VALUE` (or `case.NAME.KEY=VALUE` for a name without a dot).  Any other "
        "key overrides the base scenario of every run.  `name` and `seed` are the campaign's "
        "(a run's seed derives from the master seed; the base scenario's own are not used).",
        *campaign_tables(), "",
        "## Output files", "",
        "A mission folder holds summary.json, steps.parquet and plans.parquet; a campaign "
        "folder campaign.json (the manifest, format 4), runs/ (one record per run, until a "
        "thousand are packed), shards/ (the records packed a thousand runs to a parquet file, "
        "and index.json naming each shard with its SHA-256: the commit of a shard; "
        "docs/reliability.md), runs.parquet, "
        "summary.csv, steps/ (with --steps: the steps of every run, one parquet dataset with "
        "`run`, `case` and `replication` first: NNNNNN.parquet the steps of a run whose "
        "record is in runs/, shard-NNNNNN.parquet those of the ok runs of shard NNNNNN, named "
        "with its SHA-256 by the shard's index entry; `missionsim.campaign.store.read_steps` "
        "reads it in run order, a folder of every earlier layout too), copies of its inputs, "
        "and the report's "
        "figures/, index.html and paired.csv (a design: sensitivity.csv or pareto.csv); a "
        "comparison's folder (missionsim compare) compare.json (the folders compared), "
        "settings.csv, paired.csv (campaigns that share maps and noise seeds), figures/ and "
        "index.html.", *column_tables(), *metric_table(), "",
        "## Map files", "",
        "- CSV: H lines of W comma-separated terrain values; the first line is row j = 0, the "
        "cells y in [0, 1], at the bottom of the map.",
        "- GeoTIFF (`.tif`, `.tiff`, rasterio): one band, north-up as GIS tools write it (its "
        "first row is the map's top row, y = H - 1); nodata cells are obstacles; "
        "`map.raster = \"elevation\"` classes Horn's slope (the raster's cell size) into "
        "`map.terrain_values` at `map.slope_thresholds`.",
        "- `missionsim map export SCENARIO OUT.csv|OUT.tif` writes the map a scenario drives "
        "on in either format.", "",
        "## Command line", *cli_section(), "",
        "## Environment", "", _row("variable", "meaning"), "|---|---|",
        *[_row(f"`{k}`", v) for k, v in ENVIRONMENT.items()],
    ]
    return "\n".join(lines) + "\n"


#: The line that ends the generated part of docs/reference.md (the model follows it).
MARKER = "<!-- The generated part ends here."


def generated_part(text: str) -> str:
    """The part of a reference page above :data:`MARKER` (all of it when there is none), as
    :func:`page` would print it."""
    return text.split(MARKER, 1)[0].rstrip("\n") + "\n"


def write(path: Path) -> None:
    """Rewrite the generated part of the page at ``path``, keeping what follows :data:`MARKER`."""
    old = path.read_text(encoding="utf-8") if path.exists() else ""
    kept = old[len(old.split(MARKER, 1)[0]):]
    path.write_text(page() + ("\n" + kept if kept else ""), encoding="utf-8")


if __name__ == "__main__":
    import sys

    if sys.argv[1:] == ["--write"]:
        write(Path(__file__).resolve().parents[1] / "docs" / "reference.md")
    else:
        print(page(), end="")
