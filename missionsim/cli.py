"""The ``missionsim`` command line: parse, call, print.  The work lives in importable functions.

Every failure ends in :func:`main`, which turns it into one line on stderr and an exit code
(:func:`failure`): 2 for input a user can fix and for the environment (a file that cannot be
written, a full disk, a bad ``MISSIONSIM_*`` setting), 1 for a run that failed, 130 for Ctrl-C.
``--debug`` adds the traceback.  Only the standard library is imported at start-up, so that a
Ctrl-C while the command starts is caught here too.
"""

from __future__ import annotations

import argparse
import sys
import traceback
from enum import IntEnum
from pathlib import Path
from typing import TYPE_CHECKING, Any, NoReturn

from missionsim.errors import MissionsimError, command_line_spelling, describe, os_error_text

if TYPE_CHECKING:  # pragma: no cover
    from rich.console import Console
    from rich.table import Table


class ExitCode(IntEnum):
    OK = 0
    RUNS_FAILED = 1
    INVALID_INPUT = 2
    INTERRUPTED = 130  # 128 + SIGINT
    TERMINATED = 143  # 128 + SIGTERM


class _Parser(argparse.ArgumentParser):
    """argparse with errors in one line: the message and where the usage is (exit 2)."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"missionsim: error: {message} (usage: {self.prog} --help)\n")


def _int(text: str) -> int:
    """An argparse type: a decimal integer, strictly (``1_0`` and ``0x10`` are errors)."""
    from missionsim.environment import strict_int

    try:
        return strict_int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None


def _assignment(text: str) -> tuple[str, Any]:
    """An argparse type: ``KEY=VALUE``, the value read as TOML (a bare word is a string)."""
    from missionsim.config import toml_value

    key, sep, value = text.partition("=")
    if not sep or not key.strip():
        raise argparse.ArgumentTypeError(f"expected KEY=VALUE (a dotted scenario key), got "
                                         f"{text!r}")
    return key.strip(), toml_value(value.strip())


DESCRIPTION = """\
missionsim: prognostics-aware mission planning for a vehicle with a growing fault.

A receding-horizon planner (AIAA 2011-6294) crosses a partially known grid map, scoring every
next point and speed by travel time, terrain cost and the predicted fault at the end of the
mission.  Run one mission, a Monte-Carlo campaign, or draw and compare their figures.
Reference of every key, column and exit code: docs/reference.md."""

EXAMPLES = {
    "run": """examples:
  missionsim run scenarios/paper/s4_weighted.toml
  missionsim run scenarios/paper/s4_weighted.toml --seed 7 --out reports/s4-seed7
  missionsim run scenarios/paper/s1_time.toml --set fault.critical=150 --set vehicle.speeds=[0.2,0.4]""",
    "campaign": """examples:
  missionsim campaign scenarios/mc.toml
  missionsim campaign scenarios/mc.toml --dry-run                  # what it would run
  missionsim campaign scenarios/mc.toml --workers 2 --steps --out reports/mc
  missionsim campaign scenarios/mc.toml --out reports/mc --resume  # after a crash or Ctrl-C
  missionsim campaign scenarios/mc.toml --set replications=4 --set maps=2 --dry-run
  missionsim campaign scenarios/mc.toml --set 'case[s2-terrain].cost.w_terrain=0.8' --set seed=7
  missionsim campaign scenarios/studies/payoff.toml --set prognosis.method=particle""",
    "report": """examples:
  missionsim report reports/mc-table1
  missionsim report reports/paper-s4-weighted""",
    "compare": """examples:
  missionsim compare reports/paper-s1-time reports/paper-s3-prognosis   # missions on one map
  missionsim compare reports/mc-a reports/mc-b --out reports/a-vs-b     # campaigns, paired""",
    "plugins": """examples:
  missionsim plugins
  MISSIONSIM_BLOCK_PLUGINS=missionsim_ukf missionsim plugins""",
    "compile": """examples:
  missionsim compile                 # once after an install, before the first runs
  missionsim compile --processes 1   # one group at a time""",
    "map": """examples:
  missionsim map export scenarios/paper/s1_time.toml paper-map.csv
  missionsim map export scenarios/paper/s1_time.toml paper-map.tif
  missionsim map path reports/paper-s1-time paper-s1-path.geojson""",
}

EXIT_CODES = """exit codes: 0 done (any mission outcome), 1 some runs failed, 2 invalid input or
environment (one line on stderr naming the file and the key), 130 interrupted, 143 terminated."""


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("missionsim")
    except PackageNotFoundError:  # pragma: no cover - a bare source tree
        return "unknown"


def _parser() -> argparse.ArgumentParser:
    fmt = argparse.RawDescriptionHelpFormatter
    p = _Parser(prog="missionsim", description=DESCRIPTION, epilog=EXIT_CODES,
                formatter_class=fmt)
    p.add_argument("--version", action="version", version=f"missionsim {_version()}")
    debug = _Parser(add_help=False)
    debug.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                       help="show the traceback of a failure")
    p.add_argument("--debug", action="store_true", help="show the traceback of a failure")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    def command(name: str, help: str, description: str) -> argparse.ArgumentParser:
        return sub.add_parser(name, help=help, description=description,
                              epilog=EXAMPLES.get(name), formatter_class=fmt, parents=[debug])

    run = command("run", "run one mission",
                  "Run one mission of a scenario file: a summary on the terminal, and "
                  "summary.json, steps.parquet (one row per health tick) and plans.parquet "
                  "(one row per replan) in the output folder.")
    run.add_argument("scenario", type=Path, help="the scenario file (TOML)")
    run.add_argument("--seed", type=_int, default=None,
                     help="noise seed of the mission (default: the scenario's seed)")
    run.add_argument("--set", type=_assignment, action="append", default=[], metavar="KEY=VALUE",
                     help="override a dotted scenario key, validated like the file "
                          "(repeatable), e.g. cost.w_time=0.5")
    run.add_argument("--out", type=Path, default=None,
                     help="output folder (default reports/<name>/): a new or empty folder, or "
                          "an earlier mission's, whose files are replaced; any other folder "
                          "(one holding files missionsim did not write) is refused")
    command("plugins", "list the installed plugins and what each registers",
            "List every registered plugin: where it comes from, the components it registers "
            "with the scenario key that chooses each, and the observer hooks it implements "
            "(with its tick columns); then the components' own keys with their defaults, "
            "bounds and meanings.  On a terminal, and in a pipe when COLUMNS is set, the tables "
            "fit the width, their cells wrapped, never cut.")
    camp = command("campaign", "run a Monte-Carlo campaign",
                   "Run a campaign file: every case, sweep point and replication of its base "
                   "scenario, on a process pool or Dask.  Progress on stderr, the summary per "
                   "case on stdout, runs.parquet and summary.csv in the output folder.  Every "
                   "finished run is on disk at once, so a killed campaign continues with "
                   "--resume.")
    camp.add_argument("campaign", type=Path, help="the campaign file (TOML)")
    camp.add_argument("--workers", type=_int, default=None,
                      help="worker processes (default: the CPUs available)")
    camp.add_argument("--out", type=Path, default=None,
                      help="output folder (default reports/<name>/)")
    camp.add_argument("--set", type=_assignment, action="append", default=[], metavar="KEY=VALUE",
                      help="set a key of the campaign file (replications=4, maps=2, seed=5, "
                           "report.baseline=time, sweep.fault.p1=[1e-5,2e-5], a case's key "
                           "case[NAME].cost.w_time=0.5) or override a dotted key of the base "
                           "scenario for every run (prognosis.method=particle); repeatable")
    camp.add_argument("--dry-run", action="store_true",
                      help="print the cases, sweeps, number of runs, an estimate of the wall "
                           "time (from up to 3 missions timed here, spread over --workers) and "
                           "the output folder, and write nothing")
    camp.add_argument("--resume", action="store_true",
                      help="continue the campaign in --out (and retry its failed runs)")
    camp.add_argument("--force", action="store_true",
                      help="clear an earlier campaign's files in --out and start over")
    camp.add_argument("--executor", choices=["process", "dask"], default="process",
                      help="where the runs execute (default: a process pool on this machine)")
    camp.add_argument("--scheduler", default=None,
                      help="Dask scheduler address (default: a LocalCluster on this machine)")
    camp.add_argument("--steps", action="store_true",
                      help="also keep every run's per-tick steps (DIR/steps/, a parquet dataset)")
    camp.add_argument("--quiet", action="store_true", help="no progress on stderr")
    report = command("report", "draw the figures of a mission or campaign folder",
                     "Draw the figures of a mission folder (the path on the map, fault, load, "
                     "speed, the prognosis at every replan) or of a campaign folder "
                     "(distributions per case, the sweeps, the [report] comparisons) into "
                     "DIR/figures/ with DIR/index.html.  DIR must be a folder missionsim made; "
                     "an index.html it did not write, or a figures/ that is a link, is "
                     "refused, never overwritten.")
    report.add_argument("dir", type=Path, help="a mission or campaign output folder")
    report.add_argument("--streamed", action="store_true",
                        help="draw a campaign's figures from one pass of aggregates (moments, "
                             "quantile sketches, a sample of runs) instead of holding its runs "
                             "table; the default when the table would not fit the report's "
                             "memory budget")
    comp_k = command("compile", "compile the kernels for this machine ahead of a first run",
                     "Compile the built-in components' numba kernels into numba's on-disk cache "
                     "(__pycache__ beside missionsim's sources, or NUMBA_CACHE_DIR) by running "
                     "small missions, two groups of components at once.  Without it the first "
                     "run after an install compiles what its scenario uses (tens of seconds for "
                     "a paper-size mission); every later run loads them.")
    comp_k.add_argument("--processes", type=_int, default=2,
                        help="groups compiled at once, each in a process (default 2)")
    maps = command("map", "map files: export the map a scenario drives on, or a mission's path",
                   "Map files.  'export' writes the true map of a scenario (its random draw or "
                   "its map file) as a CSV (first line y = 0) or a north-up GeoTIFF with the "
                   "map's CRS and geotransform (map.crs, map.transform, else the GeoTIFF map "
                   "file's own); 'path' writes a mission folder's executed path, start and goal "
                   "as GeoJSON in the map's coordinates.")
    maps_sub = maps.add_subparsers(dest="map_command", required=True, metavar="ACTION")
    export = maps_sub.add_parser("export", help="write the map a scenario drives on",
                                 parents=[debug], formatter_class=fmt, epilog=EXAMPLES["map"])
    export.add_argument("scenario", type=Path, help="the scenario file (TOML)")
    export.add_argument("out", type=Path, help="the map file to write: .csv, .tif or .tiff")
    export.add_argument("--force", action="store_true",
                        help="replace an existing file (atomically: the old file stays whole "
                             "until the new one is written and read back)")
    route = maps_sub.add_parser("path", help="write a mission's executed path as GeoJSON",
                                parents=[debug], formatter_class=fmt, epilog=EXAMPLES["map"])
    route.add_argument("mission", type=Path, help="a mission folder (missionsim run --out)")
    route.add_argument("out", type=Path, help="the GeoJSON file to write (.geojson or .json)")
    route.add_argument("--force", action="store_true", help="replace an existing file")
    comp = command("compare", "compare missions on one map, or campaigns side by side",
                   "Compare two or more mission folders (paths overlaid on one map, fault, load "
                   "and speed against time) or campaign folders (every case side by side, "
                   "paired against the first campaign where the runs drove the same map with "
                   "the same noise seed).")
    comp.add_argument("dirs", type=Path, nargs="+", metavar="DIR",
                      help="two or more mission folders, or two or more campaign folders")
    comp.add_argument("--out", type=Path, default=None,
                      help="output folder (default reports/compare-<first>-<second>...): new, "
                           "empty or an earlier comparison's; any other folder is refused")
    return p


def _cmd_run(args: argparse.Namespace, console: Console) -> ExitCode:
    from missionsim.config import load_scenario
    from missionsim.environment import check_compiled_cache

    # the default registry, built once a plugin section needs it: a scenario that asks too
    # much of the machine fails before any plugin is imported
    scenario = load_scenario(args.scenario)
    if args.set:
        scenario = scenario.replace(**dict(args.set))
    if args.seed is not None and not 0 <= args.seed < 2 ** 63:  # a 64-bit column's range
        raise MissionsimError(f"--seed: must be >= 0 and a 64-bit integer, got {args.seed}")
    from missionsim.kernel.mission import run_mission  # the engine, once the input is good
    from missionsim.mission_files import write_mission
    from missionsim.outputs import mission_folder
    from missionsim.tables import print_table
    from missionsim.world.grid import grid_for

    grid = grid_for(scenario)  # a map file's errors before the folder is touched
    check_compiled_cache()
    out = args.out or Path("reports") / scenario.name
    with mission_folder(out, f"missionsim run {args.scenario}"):  # before the mission runs
        first = (f" (its prediction calibrated over {scenario.prognosis.calibration_missions} "
                 "missions first)" if scenario.prognosis.unseen_terrain == "conformal" else "")
        # a line, not a spinner: rich's refresh thread and its lock would be in the way of a
        # Ctrl-C or SIGTERM raised in the main thread (a mission takes a second or less)
        console.print(f"running mission {scenario.name}{first} ...", style="dim")
        if console.is_terminal:
            from missionsim.precompile import is_compiled

            if not is_compiled():
                console.print("compiling missionsim's kernels for this machine, once (tens "
                              "of seconds; 'missionsim compile' does it ahead) ...", style="dim")
        result = run_mission(scenario, seed=args.seed, grid=grid)
        write_mission(result, out)
    print_table(summary_table(result.summary), console)
    console.print(f"wrote {out}/summary.json, steps.parquet, plans.parquet")
    return ExitCode.OK


#: The rows of a mission's terminal summary, besides the outcome, the estimate and the
#: metrics a plugin declares for the tables: their formats and units are the metrics' own.
MISSION_ROWS = ("path_length", "mission_time", "travel_steps", "terrain_cost", "fault_eom_true",
                "replans", "infeasible_replans", "map_draws", "wall_time_s")


def summary_table(summary: dict) -> Table:
    """A rich table of a mission summary: each metric in its declared format and unit."""
    from rich.table import Table
    from rich.text import Text

    from missionsim import plugins

    table = Table(title=f"mission {summary['name']} (seed {summary['seed']})", show_header=False)
    table.add_column("metric", style="bold")
    table.add_column("value", justify="right")
    table.add_row("outcome", str(summary.get("outcome")))
    extra = [m.name for m in plugins.declared_metrics()
             if m.table and m.name not in MISSION_ROWS]
    for key in (*MISSION_ROWS, *extra):
        if key in summary:
            metric = plugins.metric(key)
            unit = f" {metric.unit}" if metric.unit else ""
            table.add_row(key, Text(f"{metric.text(summary[key])}{unit}"))  # not markup
    estimate = plugins.metric("fault_eom_mean")
    table.add_row("fault_eom (estimate)",
                  f"N({estimate.text(summary['fault_eom_mean'])}, "
                  f"{plugins.metric('fault_eom_var').text(summary['fault_eom_var'])})"
                  + (f" {estimate.unit}" if estimate.unit else ""))
    for key, value in observer_entries(summary).items():  # the observers' columns, last
        table.add_row(key, f"{value:.6g}" if isinstance(value, float) else str(value))
    return table


def observer_entries(summary: dict) -> dict:
    """The entries of a mission summary that observers added (not built-in keys)."""
    from missionsim.kernel.mission import SUMMARY_SCALARS

    builtin = {*SUMMARY_SCALARS, "config", "files", "provenance"}
    return {k: v for k, v in summary.items() if k not in builtin}


def _cmd_compile(args: argparse.Namespace, console: Console) -> ExitCode:
    from missionsim.environment import check_compiled_cache
    from missionsim.precompile import GROUPS, compile_kernels

    if args.processes < 1:
        raise MissionsimError(f"--processes: must be at least 1, got {args.processes}")
    check_compiled_cache()
    console.print(f"compiling missionsim's kernels for this machine ({len(GROUPS)} groups of "
                  f"components, {min(args.processes, len(GROUPS))} at once) ...", style="dim")
    done = compile_kernels(args.processes)
    console.print(f"compiled in {done.seconds:.1f} s; runs load them from numba's cache")
    return ExitCode.OK


def _cmd_plugins(args: argparse.Namespace, console: Console) -> ExitCode:
    from rich.table import Table

    from missionsim import plugins
    from missionsim.kernel.observing import declared_tick_columns
    from missionsim.params import value_text
    from missionsim.tables import print_table

    reg = plugins.registry()
    infos = plugins.describe(reg)
    table = Table(title="missionsim plugins")
    for column in ("plugin", "from", "chosen by", "observes"):
        table.add_column(column)
    keys = Table(title="their own keys (set in the section of the key that chooses them)")
    for column in ("chosen by", "key", "default", "bounds", "meaning"):
        keys.add_column(column)
    for info in infos:
        source = " ".join(x for x in (info.distribution, info.version) if x) or info.origin
        if info.distribution and info.origin != "built-in":
            source = f"{source} ({info.origin})"
        observes = ", ".join(h.removeprefix("missionsim_") for h in info.observers)
        ticks = declared_tick_columns(reg.pm.get_plugin(info.name), info.name) if (
            info.observers and reg.pm is not None) else {}
        if ticks:
            observes += f"; tick columns: {', '.join(ticks)}"
        declared = ", ".join(info.metrics[:4]) + (f", ... ({len(info.metrics)} in all)"
                                                  if len(info.metrics) > 4 else "")
        rows = (*info.components, *((("metrics", declared, "", ()),) if info.metrics else ()))
        rows = rows or (("observer", "", "", ()),)
        for i, (kind, name, key, _own) in enumerate(rows):
            first = i == 0
            shown = f"metrics: {name}" if kind == "metrics" else key
            table.add_row(info.name if first else "", source if first else "", shown,
                          observes if first else "")
            if kind == "metrics":
                continue
            section = key.partition(".")[0]
            for j, (own_key, param) in enumerate(reg.params(kind, name).items()):
                keys.add_row(key if j == 0 else "", f"{section}.{own_key}",
                             value_text(param.default), param.bounds or "-", param.doc)
    print_table(table, console)
    if keys.rows:
        console.print()
        print_table(keys, console)
    blocked = plugins.blocked_names()
    if blocked:
        console.print(f"blocked by {plugins.BLOCK_ENV}: {', '.join(blocked)}", soft_wrap=True)
    return ExitCode.OK


#: A design with more points than this prints one line after the campaign, not a table.
DESIGN_TABLE_ROWS = 40


def _cmd_campaign(args: argparse.Namespace, console: Console) -> ExitCode:
    from rich.console import Console

    from missionsim.campaign import execute_campaign
    from missionsim.campaign.summary import summary_table
    from missionsim.tables import print_table

    err = Console(stderr=True)

    def log(text: str) -> None:
        if not args.quiet:
            err.print(text, markup=False, highlight=False, soft_wrap=True)

    overrides = dict(args.set)
    if args.dry_run:
        from missionsim.campaign.runner import dry_run

        for line in dry_run(args.campaign, args.out, overrides, workers=args.workers):
            console.print(line, markup=False, highlight=False, soft_wrap=True)
        return ExitCode.OK
    try:
        done = execute_campaign(args.campaign, workers=args.workers, out=args.out,
                                resume=args.resume, force=args.force, executor=args.executor,
                                scheduler=args.scheduler, steps=args.steps,
                                progress="quiet" if args.quiet else "auto", log=log, warn=_say,
                                overrides=overrides)
    except KeyboardInterrupt as exc:
        from missionsim.interrupts import Terminated, stopped_by_code

        if stopped_by_code(exc):  # plugin code, not Ctrl-C: its one line
            raise
        where = f" --out {args.out}" if args.out else ""
        stop = "terminated" if isinstance(exc, Terminated) else "interrupted"
        _say(f"{stop}; the finished runs are kept: continue with "
             f"missionsim campaign {args.campaign}{where} --resume")
        return ExitCode.TERMINATED if isinstance(exc, Terminated) else ExitCode.INTERRUPTED
    title = f"campaign {done.campaign.name}: {len(done.runs)} runs"
    width = console.width if console.is_terminal else None  # a pipe or file: every column
    if done.campaign.design is not None and len(done.summary) > DESIGN_TABLE_ROWS:
        console.print(f"{title}: {len(done.summary)} design points (one row each in "
                      "summary.csv); missionsim report analyses the design", soft_wrap=True)
    else:
        print_table(summary_table(done.summary, done.campaign.group_keys, title, width=width),
                    console)
    console.print(f"wrote {done.out}/runs.parquet, summary.csv ({done.ran} runs run now); "
                  f"figures: missionsim report {done.out}", soft_wrap=True)
    if done.failed:
        _say(f"{done.failed} of {len(done.runs)} runs failed (status and error in "
             f"{done.out}/runs.parquet)")
        return ExitCode.RUNS_FAILED
    return ExitCode.OK


def _cmd_report(args: argparse.Namespace, console: Console) -> ExitCode:
    from missionsim.report import make_report

    report = make_report(args.dir, streamed=True if args.streamed else None)
    console.print(f"wrote {report.index} and {len(report.figures)} figures in "
                  f"{report.figures[0].parent}", soft_wrap=True)
    return ExitCode.OK


def _cmd_map(args: argparse.Namespace, console: Console) -> ExitCode:
    from missionsim.config import load_scenario
    from missionsim.world.georef import georef_of
    from missionsim.world.grid import grid_for, write_map_file

    if args.map_command == "path":
        return _cmd_map_path(args, console)
    if args.out.suffix.lower() not in (".csv", ".tif", ".tiff"):
        raise MissionsimError(f"{args.out}: the map file must end in .csv, .tif or .tiff")
    if args.out.exists() and not args.force:
        raise MissionsimError(f"{args.out}: exists; pass --force to overwrite it")
    scenario = load_scenario(args.scenario)
    grid = grid_for(scenario)
    georef = georef_of(scenario.map, grid.height, scenario.source)
    try:
        write_map_file(grid, args.out, georef)  # atomic, read back before it takes the name
    except OSError as e:
        raise MissionsimError(f"{args.out}: cannot write: {e.strerror or e}") from None
    where = f", {georef.crs}" if georef.crs and args.out.suffix.lower() != ".csv" else ""
    console.print(f"wrote {args.out} ({grid.width} x {grid.height} cells{where})",
                  soft_wrap=True)
    return ExitCode.OK


def _cmd_map_path(args: argparse.Namespace, console: Console) -> ExitCode:
    from missionsim.config import scenario_from_mapping
    from missionsim.mission_files import read_mission
    from missionsim.outputs import atomic_write_text
    from missionsim.report.figures import path_points
    from missionsim.world.georef import georef_of, path_geojson
    from missionsim.world.grid import grid_for

    if args.out.suffix.lower() not in (".geojson", ".json"):
        raise MissionsimError(f"{args.out}: the path file must end in .geojson or .json")
    if args.out.exists() and not args.force:
        raise MissionsimError(f"{args.out}: exists; pass --force to overwrite it")
    summary, steps, plans = read_mission(args.mission)
    scenario = scenario_from_mapping(summary["config"])
    grid = grid_for(scenario)
    xs, ys = path_points(plans, steps)
    v = summary["config"]["vehicle"]
    props = {k: summary.get(k) for k in ("name", "seed", "outcome", "path_length",
                                          "mission_time")}
    text = path_geojson(list(zip(xs, ys)), v["start"], v["goal"],
                        georef_of(scenario.map, grid.height), props)
    try:
        atomic_write_text(args.out, text)
    except OSError as e:
        raise MissionsimError(f"{args.out}: cannot write: {e.strerror or e}") from None
    console.print(f"wrote {args.out} ({len(xs)} points)", soft_wrap=True)
    return ExitCode.OK


def _cmd_compare(args: argparse.Namespace, console: Console) -> ExitCode:
    from missionsim.report.compare import compare, rich_tables
    from missionsim.tables import print_table

    out = args.out or Path("reports") / ("compare-" + "-".join(d.name for d in args.dirs))
    comparison = compare(args.dirs)
    report = comparison.save(out)
    for table in rich_tables(comparison):
        print_table(table, console)
    if comparison.settings.empty:
        console.print("their settings are the same", soft_wrap=True)
    console.print(comparison.note, soft_wrap=True)
    console.print(f"wrote {report.index} and {len(report.figures)} figures in "
                  f"{report.figures[0].parent}", soft_wrap=True)
    return ExitCode.OK


COMMANDS = {"run": _cmd_run, "plugins": _cmd_plugins, "campaign": _cmd_campaign,
            "report": _cmd_report, "compare": _cmd_compare, "map": _cmd_map,
            "compile": _cmd_compile}


def failure(exc: BaseException) -> tuple[ExitCode, str]:
    """The exit code and the one line of a failure: the one place that maps exceptions."""
    from missionsim.interrupts import Terminated, plugin_stop, stopped_by_code

    if isinstance(exc, (SystemExit, KeyboardInterrupt)) and stopped_by_code(exc):
        exc = plugin_stop(exc)  # a hook's sys.exit(0) is its error, never a silent exit 0
    if isinstance(exc, Terminated):
        return ExitCode.TERMINATED, "terminated (SIGTERM)"
    if isinstance(exc, KeyboardInterrupt):
        return ExitCode.INTERRUPTED, "interrupted"
    if isinstance(exc, MissionsimError):
        return ExitCode.INVALID_INPUT, f"error: {exc}"
    if isinstance(exc, OSError):  # a folder that cannot be written, a full disk, a lost file
        return ExitCode.INVALID_INPUT, f"error: {os_error_text(exc)}"
    if isinstance(exc, MemoryError):
        return ExitCode.INVALID_INPUT, ("error: out of memory (the limits.* keys of the "
                                        "scenario bound what a mission may take)")
    if isinstance(exc, ImportError):  # a broken installation
        return ExitCode.INVALID_INPUT, f"error: {describe(exc)}"
    return ExitCode.RUNS_FAILED, f"failed: {describe(exc)}"


def _say(text: str) -> None:
    """One line on stderr, whatever the text holds."""
    line = " ".join(str(text).split("\n"))
    sys.stderr.write(f"missionsim: {line}\n")
    sys.stderr.flush()


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    from missionsim.interrupts import handlers

    with handlers():  # Ctrl-C and SIGTERM: known to be signals, not plugin code
        return _main(argv)


def _main(argv: list[str]) -> int:
    try:
        args = _parser().parse_args(argv)
    except SystemExit:  # argparse: its one line and exit 2; --help and --version exit 0
        raise
    except BaseException as exc:  # noqa: B036 - Ctrl-C while parsing
        return _fail(exc, argv)
    try:
        from rich.console import Console

        from missionsim.environment import check_environment

        check_environment()
        with command_line_spelling():  # messages name --resume, not resume=True
            return int(COMMANDS[args.command](args, Console()))
    except BaseException as exc:  # noqa: B036 - Ctrl-C, SIGTERM and a hook's sys.exit included
        return _fail(exc, argv)


def _fail(exc: BaseException, argv: list[str]) -> int:
    """One line for a failure (the traceback too with ``--debug``); its exit code."""
    code, text = failure(exc)
    if "--debug" in argv:
        traceback.print_exception(exc)
    elif code == ExitCode.RUNS_FAILED:
        text += " (--debug shows the traceback)"
    _say(text)
    return int(code)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
