"""The ``missionsim`` command line: parse, call, print.  The work lives in importable functions."""

from __future__ import annotations

import argparse
import sys
from enum import IntEnum
from pathlib import Path

from rich.console import Console
from rich.table import Table

from missionsim.errors import MissionsimError
from missionsim.tables import print_table


class ExitCode(IntEnum):
    OK = 0
    RUNS_FAILED = 1
    INVALID_INPUT = 2
    INTERRUPTED = 130


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="missionsim", description=__doc__)
    sub = p.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="run one mission")
    run.add_argument("scenario", type=Path)
    run.add_argument("--seed", type=int, default=None, help="noise seed (default: the scenario's)")
    run.add_argument("--out", type=Path, default=None, help="output folder (default reports/<name>/)")
    sub.add_parser("plugins", help="list the installed plugins and what each registers")
    camp = sub.add_parser("campaign", help="run a Monte-Carlo campaign")
    camp.add_argument("campaign", type=Path)
    camp.add_argument("--workers", type=int, default=None,
                      help="worker processes (default: the CPUs available)")
    camp.add_argument("--out", type=Path, default=None,
                      help="output folder (default reports/<name>/)")
    camp.add_argument("--resume", action="store_true",
                      help="continue the campaign in --out (and retry its failed runs)")
    camp.add_argument("--force", action="store_true",
                      help="clear the campaign files in an existing --out and start over")
    camp.add_argument("--executor", choices=["process", "dask"], default="process")
    camp.add_argument("--scheduler", default=None,
                      help="Dask scheduler address (default: a LocalCluster on this machine)")
    camp.add_argument("--steps", action="store_true",
                      help="also keep every run's per-tick steps (DIR/steps/, a parquet dataset)")
    camp.add_argument("--quiet", action="store_true", help="no progress on stderr")
    report = sub.add_parser("report", help="figures of a mission or campaign folder")
    report.add_argument("dir", type=Path)
    maps = sub.add_parser("map", help="map files: export the map a scenario drives on")
    maps_sub = maps.add_subparsers(dest="map_command", required=True)
    export = maps_sub.add_parser("export", help="write the true map of a scenario (its random "
                                 "draw or its map file) as a CSV or a north-up GeoTIFF")
    export.add_argument("scenario", type=Path, help="the scenario file (TOML)")
    export.add_argument("out", type=Path, help="the map file to write: .csv, .tif or .tiff")
    export.add_argument("--force", action="store_true", help="overwrite an existing file")
    comp = sub.add_parser("compare", help="missions overlaid on one map, or campaigns side by "
                          "side with paired differences where they share maps and seeds")
    comp.add_argument("dirs", type=Path, nargs="+", metavar="DIR",
                      help="two or more mission folders, or two or more campaign folders")
    comp.add_argument("--out", type=Path, default=None,
                      help="output folder (default reports/compare-<first>-<second>...)")
    return p


def _cmd_run(args: argparse.Namespace, console: Console) -> ExitCode:
    from missionsim.config import load_scenario
    from missionsim.kernel.mission import run_mission
    from missionsim.outputs import write_mission

    scenario = load_scenario(args.scenario)
    if args.seed is not None and args.seed < 0:
        raise MissionsimError(f"--seed: must be >= 0, got {args.seed}")
    with console.status(f"running mission {scenario.name} ..."):
        result = run_mission(scenario, seed=args.seed)
    out = write_mission(result, args.out or Path("reports") / scenario.name)
    print_table(summary_table(result.summary), console)
    console.print(f"wrote {out}/summary.json, steps.parquet, plans.parquet")
    return ExitCode.OK


def summary_table(summary: dict) -> Table:
    """A rich table of a mission summary."""
    table = Table(title=f"mission {summary['name']} (seed {summary['seed']})", show_header=False)
    table.add_column("metric", style="bold")
    table.add_column("value", justify="right")
    fmt = {
        "outcome": "{}", "path_length": "{:.3f}", "mission_time": "{:.2f} s",
        "travel_steps": "{}", "terrain_cost": "{:.3f}", "fault_eom_true": "{:.3f}",
        "replans": "{}", "infeasible_replans": "{}", "map_draws": "{}", "wall_time_s": "{:.3f} s",
    }
    for key, f in fmt.items():
        if key in summary:
            table.add_row(key, f.format(summary[key]))
    table.add_row("fault_eom (estimate)",
                  f"N({summary['fault_eom_mean']:.3f}, {summary['fault_eom_var']:.4f})")
    return table


def _cmd_plugins(args: argparse.Namespace, console: Console) -> ExitCode:
    from missionsim import plugins

    table = Table(title="missionsim plugins")
    for column in ("plugin", "from", "kind", "name", "chosen by", "own keys", "observes"):
        table.add_column(column)
    for info in plugins.describe():
        source = " ".join(x for x in (info.distribution, info.version) if x) or info.origin
        if info.distribution and info.origin != "built-in":
            source = f"{source} ({info.origin})"
        observes = ", ".join(h.removeprefix("missionsim_") for h in info.observers)
        rows = info.components or (("observer", "", "", ()),)
        for i, (kind, name, key, own) in enumerate(rows):
            first = i == 0
            table.add_row(info.name if first else "", source if first else "", kind, name, key,
                          ", ".join(own), observes if first else "")
    print_table(table, console)
    blocked = plugins.blocked_names()
    if blocked:
        console.print(f"blocked by {plugins.BLOCK_ENV}: {', '.join(blocked)}", soft_wrap=True)
    return ExitCode.OK


def _cmd_campaign(args: argparse.Namespace, console: Console) -> ExitCode:
    from missionsim.campaign import execute_campaign
    from missionsim.campaign.summary import summary_table

    err = Console(stderr=True)

    def log(text: str) -> None:
        if not args.quiet:
            err.print(text, markup=False, highlight=False, soft_wrap=True)

    try:
        done = execute_campaign(args.campaign, workers=args.workers, out=args.out,
                                resume=args.resume, force=args.force, executor=args.executor,
                                scheduler=args.scheduler, steps=args.steps,
                                progress="quiet" if args.quiet else "auto", log=log)
    except KeyboardInterrupt:
        where = f" --out {args.out}" if args.out else ""
        err.print(f"missionsim: interrupted; the finished runs are kept: continue with "
                  f"missionsim campaign {args.campaign}{where} --resume",
                  markup=False, highlight=False, soft_wrap=True)
        return ExitCode.INTERRUPTED
    title = f"campaign {done.campaign.name}: {len(done.runs)} runs"
    width = console.width if console.is_terminal else None  # a pipe or file: every column
    print_table(summary_table(done.summary, done.campaign.group_keys, title, width=width),
                console)
    console.print(f"wrote {done.out}/runs.parquet, summary.csv ({done.ran} runs run now); "
                  f"figures: missionsim report {done.out}", soft_wrap=True)
    if done.failed:
        err.print(f"missionsim: {done.failed} of {len(done.runs)} runs failed (status and "
                  f"error in {done.out}/runs.parquet)", markup=False, soft_wrap=True)
        return ExitCode.RUNS_FAILED
    return ExitCode.OK


def _cmd_report(args: argparse.Namespace, console: Console) -> ExitCode:
    from missionsim.report import make_report

    report = make_report(args.dir)
    console.print(f"wrote {report.index} and {len(report.figures)} figures in "
                  f"{report.figures[0].parent}", soft_wrap=True)
    return ExitCode.OK


def _cmd_map(args: argparse.Namespace, console: Console) -> ExitCode:
    from missionsim.config import load_scenario
    from missionsim.world.grid import grid_for, write_map_file

    if args.out.suffix.lower() not in (".csv", ".tif", ".tiff"):
        raise MissionsimError(f"{args.out}: the map file must end in .csv, .tif or .tiff")
    if args.out.exists() and not args.force:
        raise MissionsimError(f"{args.out}: exists; pass --force to overwrite it")
    grid = grid_for(load_scenario(args.scenario))
    try:
        write_map_file(grid, args.out)
    except OSError as e:
        raise MissionsimError(f"{args.out}: cannot write: {e.strerror or e}") from None
    console.print(f"wrote {args.out} ({grid.width} x {grid.height} cells)", soft_wrap=True)
    return ExitCode.OK


def _cmd_compare(args: argparse.Namespace, console: Console) -> ExitCode:
    from missionsim.report.compare import compare

    out = args.out or Path("reports") / ("compare-" + "-".join(d.name for d in args.dirs))
    report = compare(args.dirs, out)
    console.print(f"wrote {report.index} and {len(report.figures)} figures in "
                  f"{report.figures[0].parent}", soft_wrap=True)
    return ExitCode.OK


COMMANDS = {"run": _cmd_run, "plugins": _cmd_plugins, "campaign": _cmd_campaign,
            "report": _cmd_report, "compare": _cmd_compare, "map": _cmd_map}


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    console = Console()
    err = Console(stderr=True)
    try:
        return int(COMMANDS[args.command](args, console))
    except MissionsimError as exc:
        err.print(f"missionsim: error: {exc}", markup=False, highlight=False, soft_wrap=True)
        return int(ExitCode.INVALID_INPUT)
    except KeyboardInterrupt:
        err.print("missionsim: interrupted", markup=False)
        return int(ExitCode.INTERRUPTED)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
