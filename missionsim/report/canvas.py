"""Figures that pyplot does not own: every figure of the report is made here.

The report draws with matplotlib's object API on :class:`ReportFigure` objects, which pyplot
never sees: a user's ``plt.get_fignums()`` does not change, nothing piles up in pyplot, and no
backend is chosen or switched (saving a file needs none: ``savefig`` renders with Agg).  In a
notebook a returned figure shows itself: IPython displays an object's ``_repr_png_``, which
:class:`ReportFigure` has (a plain Figure displays only once pyplot's inline backend has
registered its formatter, i.e. after the user's own ``import matplotlib.pyplot``).

Functions that draw one panel take ``ax=None`` (drawing on a new figure of their own when it
is None) and ``**style`` for their main artist; functions that draw several panels take
``fig=None``: a Figure or SubFigure to fill (``fig.subfigures()``), a new one when None.
"""

from __future__ import annotations

import io
from typing import Any

import matplotlib
import numpy as np
from matplotlib.figure import Figure, SubFigure

DPI = 110


class ReportFigure(Figure):
    """A matplotlib Figure that displays itself in a notebook as a PNG."""

    def _repr_png_(self) -> bytes:
        buf = io.BytesIO()
        self.savefig(buf, format="png", bbox_inches="tight")
        return buf.getvalue()


def new_figure(figsize: tuple[float, float], dpi: float = DPI,
               layout: Any = "constrained") -> ReportFigure:
    """A figure pyplot does not own."""
    return ReportFigure(figsize=figsize, dpi=dpi, layout=layout)


def figure_or_new(fig: Figure | SubFigure | None, figsize: tuple[float, float]) -> Any:
    """``fig`` when given (a Figure or a SubFigure to draw into), else :func:`new_figure`."""
    return new_figure(figsize) if fig is None else fig


def axes_or_new(ax: Any, figsize: tuple[float, float] = (7.0, 4.8)) -> Any:
    """``ax`` when given, else the one Axes of a new figure."""
    return new_figure(figsize).subplots() if ax is None else ax


def colormap(name: str) -> Any:
    """A registered colormap (``plt.get_cmap`` without pyplot)."""
    return matplotlib.colormaps[name]


def figure_html(fig: Figure) -> str:
    """A matplotlib Figure as an inline PNG <img>."""
    import base64

    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    data = base64.b64encode(buf.getvalue()).decode("ascii")
    return f"<img src='data:image/png;base64,{data}' style='max-width: 100%'>"


def case_colours(n: int) -> np.ndarray:
    """One colour per case: tab10 up to 10 cases, tab20 up to 20, then a continuous map."""
    if n <= 10:
        return colormap("tab10")(np.arange(n))
    if n <= 20:
        return colormap("tab20")(np.arange(n))
    return colormap("turbo")(np.linspace(0.05, 0.95, n))
