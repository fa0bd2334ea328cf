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
from typing import TYPE_CHECKING, Any

from missionsim.errors import MissionsimError, command_line_spelling, describe, os_error_text

if TYPE_CHECKING:  # pragma: no cover
    from rich.console import Console
    from rich.table import Table


class ExitCode(IntEnum):
    OK = 0
    RUNS_FAILED = 1
    INVALID_INPUT = 2
    INTERRUPTED = 130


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


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="missionsim", description=__doc__)
    debug = argparse.ArgumentParser(add_help=False)
    debug.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                       help="show the traceback of a failure")
    p.add_argument("--debug", action="store_true", help="show the traceback of a failure")
    sub = p.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="run one mission", parents=[debug])
    run.add_argument("scenario", type=Path)
    run.add_argument("--seed", type=_int, default=None,
                     help="noise seed (default: the scenario's)")
    run.add_argument("--set", type=_assignment, action="append", default=[], metavar="KEY=VALUE",
                     help="override a dotted scenario key (repeatable), e.g. cost.w_time=0.5")
    run.add_argument("--out", type=Path, default=None, help="output folder (default reports/<name>/)")
    sub.add_parser("plugins", help="list the installed plugins and what each registers",
                   parents=[debug])
    camp = sub.add_parser("campaign", help="run a Monte-Carlo campaign", parents=[debug])
    camp.add_argument("campaign", type=Path)
    camp.add_argument("--workers", type=_int, default=None,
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
    report = sub.add_parser("report", help="figures of a mission or campaign folder",
                            parents=[debug])
    report.add_argument("dir", type=Path)
    maps = sub.add_parser("map", help="map files: export the map a scenario drives on",
                          parents=[debug])
    maps_sub = maps.add_subparsers(dest="map_command", required=True)
    export = maps_sub.add_parser("export", help="write the true map of a scenario (its random "
                                 "draw or its map file) as a CSV or a north-up GeoTIFF",
                                 parents=[debug])
    export.add_argument("scenario", type=Path, help="the scenario file (TOML)")
    export.add_argument("out", type=Path, help="the map file to write: .csv, .tif or .tiff")
    export.add_argument("--force", action="store_true", help="overwrite an existing file")
    comp = sub.add_parser("compare", help="missions overlaid on one map, or campaigns side by "
                          "side with paired differences where they share maps and seeds",
                          parents=[debug])
    comp.add_argument("dirs", type=Path, nargs="+", metavar="DIR",
                      help="two or more mission folders, or two or more campaign folders")
    comp.add_argument("--out", type=Path, default=None,
                      help="output folder (default reports/compare-<first>-<second>...)")
    return p


def _cmd_run(args: argparse.Namespace, console: Console) -> ExitCode:
    from missionsim.config import load_scenario

    scenario = load_scenario(args.scenario)
    if args.set:
        scenario = scenario.replace(**dict(args.set))
    if args.seed is not None and args.seed < 0:
        raise MissionsimError(f"--seed: must be >= 0, got {args.seed}")
    from missionsim.kernel.mission import run_mission  # the engine, once the input is good
    from missionsim.outputs import mission_folder, write_mission
    from missionsim.tables import print_table
    from missionsim.world.grid import grid_for

    grid = grid_for(scenario)  # a map file's errors before the folder is touched
    out = args.out or Path("reports") / scenario.name
    with mission_folder(out, f"missionsim run {args.scenario}"):  # before the mission runs
        with console.status(f"running mission {scenario.name} ..."):
            result = run_mission(scenario, seed=args.seed, grid=grid)
        write_mission(result, out)
    print_table(summary_table(result.summary), console)
    console.print(f"wrote {out}/summary.json, steps.parquet, plans.parquet")
    return ExitCode.OK


def summary_table(summary: dict) -> Table:
    """A rich table of a mission summary."""
    from rich.table import Table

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
    from rich.table import Table

    from missionsim import plugins
    from missionsim.tables import print_table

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
    from rich.console import Console

    from missionsim.campaign import execute_campaign
    from missionsim.campaign.summary import summary_table
    from missionsim.tables import print_table

    err = Console(stderr=True)

    def log(text: str) -> None:
        if not args.quiet:
            err.print(text, markup=False, highlight=False, soft_wrap=True)

    try:
        done = execute_campaign(args.campaign, workers=args.workers, out=args.out,
                                resume=args.resume, force=args.force, executor=args.executor,
                                scheduler=args.scheduler, steps=args.steps,
                                progress="quiet" if args.quiet else "auto", log=log, warn=_say)
    except KeyboardInterrupt:
        where = f" --out {args.out}" if args.out else ""
        _say(f"interrupted; the finished runs are kept: continue with "
             f"missionsim campaign {args.campaign}{where} --resume")
        return ExitCode.INTERRUPTED
    title = f"campaign {done.campaign.name}: {len(done.runs)} runs"
    width = console.width if console.is_terminal else None  # a pipe or file: every column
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


def failure(exc: BaseException) -> tuple[ExitCode, str]:
    """The exit code and the one line of a failure: the one place that maps exceptions."""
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
    try:
        args = _parser().parse_args(argv)
        from rich.console import Console

        from missionsim.environment import check_environment

        check_environment()
        with command_line_spelling():  # messages name --resume, not resume=True
            return int(COMMANDS[args.command](args, Console()))
    except SystemExit:  # argparse: its usage line and exit 2
        raise
    except BaseException as exc:  # noqa: B036 - Ctrl-C included: one line, never a traceback
        code, text = failure(exc)
        if "--debug" in argv:
            traceback.print_exception(exc)
        elif code == ExitCode.RUNS_FAILED:
            text += " (--debug shows the traceback)"
        _say(text)
        return int(code)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
