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
from pathlib import Path
from typing import Any

# ---- meanings and units -----------------------------------------------------------------------

#: Scenario keys: dotted key -> (meaning, unit).  "fault units": the fault model's own (a crack
#: length for the Paris law, percent of capacity for the battery model); lengths are in cells.
SCENARIO_KEYS: dict[str, tuple[str, str]] = {
    "name": ("the mission's name; its output folder is reports/<name>/ (default: the file's "
             "stem)", ""),
    "seed": ("noise seed of the mission: truth, measurements and a prognoser's draws", ""),
    "map.width": ("random map: cells along x", "cells"),
    "map.height": ("random map: cells along y", "cells"),
    "map.seed": ("random map: its seed (draw k uses SeedSequence([seed, k]) until start and "
                 "goal connect)", ""),
    "map.terrain_values": ("the terrain values a random map draws from; with an elevation "
                           "raster, the value of each slope class", "terrain"),
    "map.probabilities": ("random map: the probability of each terrain value (absent: "
                          "uniform)", ""),
    "map.obstacle": ("terrain at or above this is an obstacle: no path enters its interior",
                     "terrain"),
    "map.file": ("a map file instead of a random map: CSV (first line y = 0) or GeoTIFF "
                 "(north-up), relative to the scenario file", ""),
    "map.raster": ("what a GeoTIFF's band holds: terrain values, or elevation classed by "
                   "slope", ""),
    "map.slope_thresholds": ("elevation raster: slope class boundaries (one fewer than "
                             "terrain_values)", "degrees"),
    "vehicle.start": ("start node [x, y]", "cells"),
    "vehicle.goal": ("goal node [x, y]", "cells"),
    "vehicle.speeds": ("the speeds a plan may drive at, in tie-break order", "cells/s"),
    "vehicle.sensor_range": ("the sensor sees every cell whose centre is within this "
                             "(Chebyshev) of the vehicle", "cells"),
    "fault.model": ("the fault model, by name (missionsim plugins lists them)", ""),
    "fault.p1": ("Paris law coefficient: K = p1 sum L^p3 dt", ""),
    "fault.p2": ("Paris law crack exponent: growth K max(f, 0)^p2", ""),
    "fault.p3": ("Paris law load exponent", ""),
    "fault.initial_mean": ("mean of the initial fault", "fault units"),
    "fault.initial_var": ("variance of the initial fault", "fault units^2"),
    "fault.process_var": ("variance of the process noise of one health tick", "fault units^2"),
    "fault.critical": ("the critical fault: end of life, and the feasibility bound of the "
                       "predicted FVaR", "fault units"),
    "fault.bounded": ("hold the fault at its physical floor (0); false runs the literal "
                      "unbounded equation, for reproduction only", ""),
    "health.dt": ("the health tick", "s"),
    "health.measurement": ("gaussian: z = f + N(0, measurement_var); paper: z uniform over "
                           "mu +- 2 sigma of the estimate", ""),
    "health.measurement_var": ("measurement noise variance (and the filters' R)",
                               "fault units^2"),
    "prognosis.method": ("the prognoser, by name", ""),
    "prognosis.risk": ("alpha of FVaR_alpha, the predicted fault's alpha-quantile", ""),
    "prognosis.particles": ("particles of a particle prognoser", ""),
    "prognosis.unseen_terrain": ("how a plan's prediction treats the unseen cells it crosses: "
                                 "belief (every one at the estimator's point value, the paper's), "
                                 "sampled (drawn from the estimator's distribution, "
                                 "prognosis.terrain_samples maps a replan), or conformal (the "
                                 "point-value prediction calibrated over "
                                 "prognosis.calibration_missions missions on maps drawn like the "
                                 "scenario's; needs a random map); §2.5", ""),
    "prognosis.terrain_samples": ("draws of the unseen cells per replan (unseen_terrain = "
                                  "sampled)", ""),
    "prognosis.calibration_missions": ("missions simulated on random maps to calibrate the "
                                       "prediction (unseen_terrain = conformal)", ""),
    "prognosis.calibration_seed": ("seed of the calibration missions' maps and noise "
                                   "(unseen_terrain = conformal); distinct from every map seed "
                                   "a scenario or campaign draws", ""),
    "estimator.method": ("the terrain estimator of unobserved cells, by name", ""),
    "estimator.guess": ("the fixed guess for unobserved cells (and the first value of the "
                        "others)", "terrain"),
    "cost.method": ("the cost function, by name", ""),
    "cost.w_time": ("weight of the travel time in J", ""),
    "cost.w_terrain": ("weight of the terrain cost in J", ""),
    "cost.w_prognosis": ("weight of the prognosis term (FVaR) in J; the three weights sum "
                         "to 1", ""),
    "planner.cost_to_go": ("the cost-to-go field: the 8-connected corner graph, or the Field "
                           "D* interpolation", ""),
    "planner.when_infeasible": ("when no plan is feasible: the least predicted remaining "
                                "length at failure (accomplish), the least FVaR (survive), or "
                                "every plan on J (least_cost)", ""),
    "limits.max_steps": ("a mission ends with step_limit after this many health ticks",
                         "ticks"),
    "limits.max_cells": ("the largest map a scenario may ask for", "cells"),
    "limits.max_plan_ticks": ("the longest plan (across the map at the slowest speed)",
                              "ticks"),
    "limits.max_replan_work": ("the most plan-ticks one replan may score", "plan-ticks"),
    "limits.max_particle_states": ("the most particle states one replan may hold", ""),
    "limits.max_tick_cells": ("the most cells one health tick may cover at the fastest speed "
                              "(and never more than the map's W + H)", "cells"),
    "limits.run_seconds": ("the wall time a mission may take; a run past it fails "
                           "(RunTimeout) and a campaign's worker that does not stop is "
                           "killed; absent: no limit", "s"),
}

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
    "report": ("table", "absent", "how missionsim report compares the cases (below)"),
    "max_runs": ("integer >= 1", "100000", "the most runs the campaign may expand to"),
}
REPORT_TABLE: dict[str, tuple[str, str, str]] = {
    "baseline": ("string", "absent", "the case every other case is paired against (same "
                 "sweep point and replication): paired.csv and the paired figures"),
    "metrics": ("list of strings", '["fault_eom_true", "damage"]', "the summary metrics "
                "compared"),
    "x": ("string", "the first swept key", "the swept key on the sweep figures' x axis"),
    "optimum": ("boolean", "false", "also the full-knowledge damage optimum of each run and "
                "damage / optimum"),
}

#: Output columns: file -> column -> (meaning, unit).
COLUMNS: dict[str, dict[str, tuple[str, str]]] = {
    "summary.json": {
        "name": ("the scenario's name", ""),
        "seed": ("the noise seed the mission ran with", ""),
        "outcome": ("goal_reached, no_route, end_of_life (the true fault reached critical) or "
                    "step_limit", ""),
        "path_length": ("length driven", "cells"),
        "mission_time": ("arrival time (or the end time when the goal was not reached)", "s"),
        "travel_steps": ("health ticks", "ticks"),
        "terrain_cost": ("sum of terrain x length driven", "terrain x cells"),
        "damage": ("the fault model's damage drive applied (Paris: p1 sum L^p3 dt)", ""),
        "fault_eom_mean": ("the estimate of the fault at the end", "fault units"),
        "fault_eom_var": ("its variance", "fault units^2"),
        "fault_eom_true": ("the true fault at the end", "fault units"),
        "replans": ("replanning points", ""),
        "infeasible_replans": ("replans where no plan was feasible", ""),
        "accomplished": ("1 - d(end)/d(start), d the corner-graph distance to the goal on the "
                         "true map; 1 at the goal", "fraction"),
        "coverage": ("share of the mission's replans whose FVaR_alpha (plan_fvar) covered the "
                     "true end fault, among those where it is known (plans.parquet covered)",
                     "fraction"),
        "pit_first": ("PIT of the true end fault at the first replan (plans.parquet pit)", ""),
        "pit_mid": ("PIT at the middle replan (row replans // 2)", ""),
        "pit_last": ("PIT at the last replan", ""),
        "covered_first": ("covered at the first replan: 1 or 0, NaN when unknown", ""),
        "covered_mid": ("covered at the middle replan (row replans // 2)", ""),
        "covered_last": ("covered at the last replan", ""),
        "sharpness_first": ("plan_fvar at the first replan / the true end fault (goal_reached "
                            "and a positive truth, else NaN); 1 is the sharpest that covers",
                            ""),
        "rul_coverage": ("end_of_life: share of replans whose true RUL was at or after the "
                         "predicted plan_rul (plans.parquet rul_covered); else NaN",
                         "fraction"),
        "rul_alpha_lambda": ("end_of_life: ProgPy's alpha-lambda accuracy (alpha = 0.2, lambda "
                             "= 0.5): 1 when plan_rul at the first replan at or after t_lambda "
                             "= t_first + lambda (t_eol - t_first) is within +-alpha rul_true, "
                             "else 0; NaN otherwise", ""),
        "rul_horizon": ("end_of_life: ProgPy's prognostic horizon, t_eol - t of the first "
                        "replan whose plan_rul is within +-alpha rul_true (alpha = 0.2); NaN "
                        "when none is or otherwise", "s"),
        "map_draws": ("draws a random map took to connect start and goal", ""),
        "wall_time_s": ("wall time of the mission", "s"),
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
    "paired.csv": {
        "<swept key>": ("the sweep point", ""),
        "case": ("the case paired against the baseline", ""),
        "baseline": ("the baseline case", ""),
        "metric": ("the summary metric compared", ""),
        "pairs": ("pairs (same sweep point and replication, both ok)", ""),
        "units": ("independent units: maps (with maps) or pairs", ""),
        "mean_diff": ("mean paired difference case - baseline (over units)", "the metric's"),
        "diff_ci95_low": ("its 95% interval (t over units, cluster-robust)", "the metric's"),
        "diff_ci95_high": ("", "the metric's"),
        "win_rate": ("fraction of pairs where the case is lower", "fraction"),
        "win_ci95_low": ("its 95% interval (Wilson, at the effective size over maps); never "
                         "a point", "fraction"),
        "win_ci95_high": ("", "fraction"),
        "tie_rate": ("fraction of pairs with equal values", "fraction"),
        "median_ratio": ("median of baseline / case", ""),
    },
}

ENVIRONMENT = {
    "MISSIONSIM_PLUGINS": "extra plugin modules (pkg.mod,other.mod) registered in every "
                          "process, campaign workers included",
    "MISSIONSIM_BLOCK_PLUGINS": "plugin names (module or entry-point names) to leave out",
    "MISSIONSIM_THREADS": "the most numba threads a large replan may use (workers use 1)",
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
    if value is None:
        return "absent"
    if isinstance(value, tuple):
        return "[" + ", ".join(_default(v) for v in value) + "]"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, float):
        return f"{value:g}"
    return str(value)


def scenario_tables() -> list[str]:
    from missionsim.config import SCHEMA, converter_kind, rule_text

    lines = []
    for section, (cls, keys) in SCHEMA.items():
        defaults = ({f.name: f.default for f in dataclasses.fields(cls)} if cls is not None
                    else {"name": None, "seed": 1})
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
                bounds = ", ".join(f"{op} {b:g}" for op, b in
                                   ((">", p.gt), (">=", p.ge), ("<", p.lt), ("<=", p.le))
                                   if b is not None)
                if p.choices:
                    bounds = "one of " + ", ".join(map(str, p.choices))
                lines.append(_row(kind, f"`{name}`", f'`{key} = "{name}"`',
                                  f"`{key.split('.')[0]}.{own}`", type(p.default).__name__,
                                  _default(p.default), bounds or "–", p.doc))
    return lines


def campaign_tables() -> list[str]:
    lines = ["", _row("key", "type", "default", "meaning"), "|---|---|---|---|"]
    lines += [_row(f"`{k}`", t, d, m) for k, (t, d, m) in CAMPAIGN_KEYS.items()]
    lines += ["", "`[report]`:", "", _row("key", "type", "default", "meaning"),
              "|---|---|---|---|"]
    lines += [_row(f"`report.{k}`", t, d, m) for k, (t, d, m) in REPORT_TABLE.items()]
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
        "## Campaign file (TOML)", "", *campaign_tables(), "",
        "## Output files", "",
        "A mission folder holds summary.json, steps.parquet and plans.parquet; a campaign "
        "folder campaign.json (the manifest, format 4), runs/ (one record per run, until a "
        "thousand are packed), shards/ (the records packed a thousand runs to a parquet file, "
        "and index.json naming each shard with its SHA-256: the commit of a shard; "
        "docs/reliability.md), runs.parquet, "
        "summary.csv, steps/ (with --steps: the steps of every run, one parquet dataset with "
        "`run`, `case` and `replication` first), copies of its inputs, and the report's "
        "figures/, index.html and paired.csv.", *column_tables(), "",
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
