"""The ``missionsim`` command line: parse, call, print.  The work lives in importable functions."""

from __future__ import annotations

import argparse
import sys
from enum import IntEnum
from pathlib import Path

from rich.console import Console
from rich.table import Table

from missionsim.errors import MissionsimError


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
    console.print(summary_table(result.summary))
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

    reg = plugins.registry()
    table = Table(title="missionsim plugins")
    table.add_column("plugin")
    table.add_column("kind")
    table.add_column("name")
    table.add_column("chosen by")
    for (kind, name), owner in sorted(reg.owners.items(), key=lambda kv: (kv[1], kv[0])):
        table.add_row(owner, kind, name, f"{plugins.KINDS[kind][1]} = \"{name}\"")
    console.print(table)
    return ExitCode.OK


COMMANDS = {"run": _cmd_run, "plugins": _cmd_plugins}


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
