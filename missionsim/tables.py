"""How the command line's tables reach the reader: never a truncated cell.

On a terminal a table is drawn to the terminal's width with its cells wrapped (folded), never
cut.  Anything else - a pipe, a file - gets the table in plain ASCII at its full natural width:
no wrapping, no colour, nothing cut, so ``missionsim plugins | cat`` and ``> file`` keep every
name whole; unless ``COLUMNS`` asks for a width, which it then gets with its cells folded as
on a terminal (a notebook's ``!missionsim plugins``, ``COLUMNS=100 missionsim plugins > f``).
"""

from __future__ import annotations

import io
import os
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
        _fold(table)
        console.print(table)
        return
    table.box = box.ASCII
    width = max(natural_width(table), 20)
    asked = requested_width()
    if asked is not None and asked < width:
        _fold(table)
        width = asked
    plain = Console(file=console.file if console.file is not None else sys.stdout,
                    width=width, color_system=None, force_terminal=False, highlight=False)
    plain.print(table)


def requested_width() -> int | None:
    """The width ``COLUMNS`` asks for (None when it is unset or not a positive number)."""
    text = os.environ.get("COLUMNS", "").strip()
    return int(text) if text.isdigit() and int(text) > 0 else None


def _fold(table: Table) -> None:
    """Wrap the cells of every column where they do not fit; never cut one."""
    for column in table.columns:
        column.overflow = "fold"
        column.no_wrap = False
