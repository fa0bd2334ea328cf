"""How the command line's tables reach the reader: never a truncated cell.

On a terminal a table is drawn to the terminal's width with its cells wrapped (folded), never
cut.  Anything else - a pipe, a file - gets the table in plain ASCII at its full natural width:
no wrapping, no colour, nothing cut, so ``missionsim plugins | cat`` and ``> file`` keep every
name whole.
"""

from __future__ import annotations

import io
import sys

from rich import box
from rich.console import Console
from rich.measure import Measurement
from rich.table import Table


def natural_width(table: Table) -> int:
    """The width the table takes when nothing has to wrap."""
    console = Console(width=100_000, file=io.StringIO())
    return int(Measurement.get(console, console.options, table).maximum)


def print_table(table: Table, console: Console | None = None) -> None:
    """Print ``table`` to ``console`` (default stdout): wrapped on a terminal, plain and full
    width elsewhere."""
    console = console or Console()
    if console.is_terminal:
        for column in table.columns:
            column.overflow = "fold"
            column.no_wrap = False
        console.print(table)
        return
    table.box = box.ASCII
    plain = Console(file=console.file if console.file is not None else sys.stdout,
                    width=max(natural_width(table), 20), color_system=None,
                    force_terminal=False, highlight=False)
    plain.print(table)
