"""``index.html``: the figures of a report folder on one page, with the summary table."""

from __future__ import annotations

import html
from collections.abc import Sequence
from pathlib import Path

import pandas as pd

from missionsim.outputs import GENERATOR, atomic_write_text

_STYLE = """
body { font-family: system-ui, sans-serif; margin: 2em auto; max-width: 1400px; color: #222; }
h1 { font-size: 1.5em; } h2 { font-size: 1.1em; margin-top: 2em; }
img { max-width: 100%; border: 1px solid #ddd; }
table { border-collapse: collapse; font-size: 0.85em; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.6em; text-align: right; }
th { background: #f3f3f3; }
"""


def summary_table(summary: dict) -> pd.DataFrame:
    """A mission summary as rows of (summary, value, unit): every value at full precision (a
    float as Python writes it back, ``repr``), the unit of each from its metric's declaration
    (:func:`missionsim.plugins.metric`), and a nested entry (``provenance``, ``files``) as
    one row per leaf, ``provenance: plugins: name``.  ``config`` is left out."""
    from missionsim import plugins

    units = {k: plugins.metric(k).unit or "" for k in summary}
    rows: list[tuple[str, str, str]] = []

    def add(name: str, value: object, unit: str) -> None:
        if isinstance(value, dict):
            if not value:
                rows.append((name, "–", unit))
            for k, v in value.items():
                add(f"{name}: {k}", v, unit)
        else:
            rows.append((name, _full(value), unit or "–"))
    for key, value in summary.items():
        if key != "config":
            add(key, value, units.get(key, ""))
    return pd.DataFrame(rows, columns=["summary", "value", "unit"])


def _full(value: object) -> str:
    """A value as text at full precision: a float's shortest repr that reads back exactly."""
    if isinstance(value, bool) or value is None:
        return str(value)
    if isinstance(value, float):
        return repr(value)
    if hasattr(value, "item"):  # a numpy scalar
        return _full(value.item())  # type: ignore[attr-defined]
    return str(value)


def write_index(out: Path, title: str, figures: Sequence[tuple[Path, str]],
                table: pd.DataFrame | None = None, note: str = "",
                settings: pd.DataFrame | None = None, settings_title: str = "Cases") -> Path:
    """Write ``out/index.html`` showing ``figures`` (paths under ``out``) with captions, the
    ``settings`` table (what each case is) before them and the summary ``table`` after."""
    parts = [f"<!doctype html>\n<html><head><meta charset='utf-8'><title>{html.escape(title)}"
             f"</title>{GENERATOR}<link rel='icon' href='data:,'><style>{_STYLE}</style></head><body>",
             f"<h1>{html.escape(title)}</h1>"]
    if note:
        parts.append(f"<p>{html.escape(note)}</p>")
    if settings is not None and not settings.empty:
        parts.append(f"<h2>{html.escape(settings_title)}</h2>")
        parts.append(settings.to_html(index=False, border=0, na_rep="–"))
    for path, caption in figures:
        rel = Path(path).relative_to(out).as_posix()
        parts.append(f"<h2>{html.escape(caption)}</h2>\n<a href='{html.escape(rel)}'>"
                     f"<img src='{html.escape(rel)}' alt='{html.escape(caption)}'></a>")
    if table is not None and not table.empty:
        parts.append("<h2>Summary</h2>")
        parts.append(table.to_html(index=False, float_format=lambda v: f"{v:.4g}",
                                   border=0, na_rep="–"))
    parts.append("</body></html>\n")
    path = out / "index.html"
    atomic_write_text(path, "\n".join(parts))
    return path
