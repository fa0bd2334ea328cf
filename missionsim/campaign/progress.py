"""Campaign progress on stderr: a rich bar on a terminal, plain lines otherwise, or nothing;
in a notebook (a Jupyter kernel) one bar that updates in place.

All show runs done / total, the rate of this session, the time left and the failures so far.
The bar is redrawn when a run finishes (at most every :data:`RICH_EVERY_S`), from the calling
thread: no refresh thread, so that the campaign process stays single-threaded and may fork
workers safely.

In a notebook, ``auto`` and ``rich`` both draw the notebook bar: one display output (an HTML
``<progress>`` and the text line) replaced in place through IPython's display id, at most every
:data:`NOTEBOOK_EVERY_S` and at the end.  It needs no ipywidgets (rich's and tqdm's notebook bars
do, and without them rich only warns and tqdm falls back to text lines).
"""

from __future__ import annotations

import sys
import time
from typing import Any, TextIO

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TaskID, TextColumn

#: Plain mode prints a line at every tenth of the campaign and at least this often (seconds).
PLAIN_EVERY_S = 15.0
#: The notebook bar is redrawn at most this often (seconds), and at the end.
NOTEBOOK_EVERY_S = 0.25
#: The terminal bar is redrawn at most this often (seconds), at the last run and at the end: a
#: redraw takes a millisecond or more, which at hundreds of runs a second would hold up the
#: campaign's supervisor
RICH_EVERY_S = 0.1


def in_notebook() -> bool:
    """Whether this process is a Jupyter kernel (IPython's ZMQ shell: a notebook, JupyterLab,
    VS Code's notebooks, qtconsole).  IPython is not imported for the question."""
    ipython = sys.modules.get("IPython")
    shell = getattr(ipython, "get_ipython", lambda: None)() if ipython else None
    return shell is not None and type(shell).__name__ == "ZMQInteractiveShell"


def _clock(seconds: float) -> str:
    if seconds != seconds or seconds == float("inf"):
        return "-:--:--"
    s = int(round(seconds))
    return f"{s // 3600}:{s % 3600 // 60:02d}:{s % 60:02d}"


class CampaignProgress:
    """``with CampaignProgress(label, total, done) as p: p.advance(failed=...)``."""

    def __init__(self, label: str, total: int, done: int = 0, mode: str = "auto",
                 stream: TextIO | None = None) -> None:
        self.stream = stream if stream is not None else sys.stderr
        if mode not in ("auto", "rich", "plain", "quiet"):
            raise ValueError(f"progress mode must be auto, rich, plain or quiet, got {mode!r}")
        if mode in ("auto", "rich") and stream is None and in_notebook():
            mode = "notebook"
        elif mode == "auto":
            mode = "rich" if getattr(self.stream, "isatty", lambda: False)() else "plain"
        self.mode = mode
        self.label = label
        self.total = total
        self.done = done
        self.start_done = done
        self.failed = 0
        self.t0 = time.monotonic()
        self._last_line = self.t0
        self._last_tenth = self._tenth(done)
        self._bar: Progress | None = None
        self._task: TaskID | None = None
        self._display: Any = None  # the notebook bar's display handle
        self._drawn = 0.0

    # ---- numbers ------------------------------------------------------------------------------

    def rate(self) -> float:
        elapsed = time.monotonic() - self.t0
        return (self.done - self.start_done) / elapsed if elapsed > 0 else 0.0

    def eta(self) -> float:
        rate = self.rate()
        return (self.total - self.done) / rate if rate > 0 else float("inf")

    def _tenth(self, done: int) -> int:
        return 10 * done // self.total if self.total else 10

    def line(self) -> str:
        pct = 100 * self.done / self.total if self.total else 100.0
        return (f"{self.label}: {self.done}/{self.total} runs ({pct:.0f}%), "
                f"{self.rate():.1f} runs/s, ETA {_clock(self.eta())}, {self.failed} failed")

    # ---- display ------------------------------------------------------------------------------

    def __enter__(self) -> CampaignProgress:
        if self.mode == "rich":
            console = Console(file=self.stream, stderr=self.stream is sys.stderr)
            self._bar = Progress(
                TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
                TextColumn("{task.fields[rate]}"), TextColumn("ETA {task.fields[eta]}"),
                TextColumn("{task.fields[failed]}"), console=console, transient=False,
                auto_refresh=False)  # no refresh thread: workers may be forked at any time
            self._bar.start()
            self._task = self._bar.add_task(self.label, total=self.total, completed=self.done,
                                            rate="", eta="-:--:--", failed=self._failed_text())
            self._bar.refresh()
        elif self.mode == "notebook":
            from IPython.display import display

            self._display = display(self._notebook_view(), display_id=True)
            self._drawn = time.monotonic()
        return self

    def _notebook_view(self) -> Any:
        """The notebook bar: an HTML <progress> with the text line (text/plain: the line)."""
        import html

        line = self.line()

        class View:
            def _repr_html_(self_) -> str:
                return (f"<div><progress value='{self.done}' max='{max(self.total, 1)}' "
                        f"style='width: 24em'></progress> <code>{html.escape(line)}</code>"
                        "</div>")

            def __repr__(self_) -> str:
                return line
        return View()

    def _failed_text(self) -> str:
        return f"[red]{self.failed} failed[/]" if self.failed else "0 failed"

    def advance(self, failed: bool = False) -> None:
        """One more run is done (``failed``: its status is failed)."""
        self.done += 1
        self.failed += bool(failed)
        if self.mode == "rich" and self._bar is not None and self._task is not None:
            now = time.monotonic()
            if now - self._drawn >= RICH_EVERY_S or self.done == self.total:
                self._drawn = now
                self._draw_rich()
        elif self.mode == "notebook" and self._display is not None:
            now = time.monotonic()
            if now - self._drawn >= NOTEBOOK_EVERY_S or self.done == self.total:
                self._drawn = now
                self._display.update(self._notebook_view())
        elif self.mode == "plain":
            now = time.monotonic()
            tenth = self._tenth(self.done)
            if tenth != self._last_tenth or now - self._last_line >= PLAIN_EVERY_S:
                self._last_tenth, self._last_line = tenth, now
                print(self.line(), file=self.stream, flush=True)

    def _draw_rich(self) -> None:
        assert self._bar is not None and self._task is not None
        self._bar.update(self._task, completed=self.done, rate=f"{self.rate():.1f} runs/s",
                         eta=_clock(self.eta()), failed=self._failed_text())
        self._bar.refresh()

    def __exit__(self, *exc) -> None:
        if self._bar is not None and self._task is not None:
            self._draw_rich()  # the runs since the last redraw
        if self._display is not None:
            self._display.update(self._notebook_view())
            self._display = None
        elif self._bar is not None:
            self._bar.stop()
            self._bar = None
        elif self.mode == "plain" and self._last_tenth != self._tenth(self.total):
            print(self.line(), file=self.stream, flush=True)
