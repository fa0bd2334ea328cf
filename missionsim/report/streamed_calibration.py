"""The calibration figures of the streamed report (:mod:`missionsim.report.streamed`), drawn
from aggregates as :mod:`missionsim.report.calibration` draws them from the runs: reliability
curves and PIT histograms from sketches of the PITs (each curve a sketch's ranks at the levels,
within its rank error; line for line the held figure's while the sketches are exact), the FVaR
coverage and the α-λ share with their intervals from the summary (exact), the RUL coverage and
prognostic horizon as a sample of the runs with the sketches' medians."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from missionsim.campaign.streamed import Aggregates
from missionsim.outputs import atomic_save_figure
from missionsim.report.canvas import case_colours, figure_or_new


def eol_missions(agg: Aggregates) -> int:
    """The ok runs with RUL metrics (missions that ended at end of life)."""
    metrics = agg.metrics or []
    if "rul_coverage" not in metrics:
        return 0
    return int(agg.moments.count[:, metrics.index("rul_coverage")].sum())


def draw_rul(agg: Aggregates, summary: pd.DataFrame, names: list[str], title: str,
             note: str) -> Any:
    """:func:`missionsim.report.calibration.draw_rul_calibration` from aggregates: the α-λ
    share and its interval from the summary (exact), the RUL coverage and prognostic horizon
    per mission as the sample's dots with the sketch's median."""
    from missionsim.report.calibration import dress_rul_panels

    colours = case_colours(len(names))
    fig = figure_or_new(None, (max(14.0, 1.2 * len(names)), 5.0))
    ax_al, ax_cov, ax_ph = fig.subplots(1, 3)
    rng = np.random.default_rng(0)
    metrics = agg.metrics or []
    j = metrics.index("rul_alpha_lambda") if "rul_alpha_lambda" in metrics else None
    for i, c in enumerate(colours):
        if j is not None:
            at = agg.group_pairs(i)
            n = int(agg.moments.count[at, j].sum())
            met = int(agg.moments.above[at, j].sum())
            share, low, high = (float(summary[f"rul_alpha_lambda{k}"].iloc[i])
                                for k in ("_mean", "_ci95_low", "_ci95_high"))
            if n and math.isfinite(share):
                ax_al.bar(i, share, width=0.6, color=(*c[:3], 0.6), ec=c)
                if math.isfinite(low):
                    ax_al.errorbar(i, share, yerr=[[share - low], [high - share]],
                                   color="black", capsize=5)
                ax_al.text(i, min(share + 0.06, 1.0), f"{met}/{n}", ha="center", fontsize=8)
        for ax, column in ((ax_cov, "rul_coverage"), (ax_ph, "rul_horizon")):
            sample = agg.samples[i].get(column) if i < len(agg.samples) else None
            v = np.zeros(0) if sample is None else np.asarray(sample, dtype=float)
            v = v[np.isfinite(v)]
            ax.scatter(i + rng.uniform(-0.18, 0.18, v.size), v, s=10, color=c, alpha=0.6, lw=0)
            sketch = agg.sketches.get((i, column))
            if sketch is not None and sketch.n:
                ax.plot([i - 0.3, i + 0.3], [float(sketch.quantile(0.5)[0])] * 2,
                        color="black", lw=1.5)
    dress_rul_panels(ax_al, ax_cov, ax_ph, names, "median, from a sketch")
    fig.suptitle(f"{title}: the predicted RUL where the constraint bound ({eol_missions(agg)} "
                 f"missions ended at end of life)\ndrawn from streamed aggregates: "
                 f"{note}", fontsize=11)
    return fig


def has_calibration(agg: Aggregates) -> bool:
    """Whether the runs recorded PITs (a sketch of each replan's holds some)."""
    from missionsim.report.calibration import WHERE

    return all(any(s.n for (_, m), s in agg.sketches.items() if m == f"pit_{w}")
               for w, _ in WHERE)


def calibration_figure(agg: Aggregates, summary: pd.DataFrame, names: list[str], title: str,
                       risk: float, path: Path) -> Path:
    """Draw :func:`draw_calibration` into the PNG file ``path``."""
    atomic_save_figure(draw_calibration(agg, summary, names, title, risk), path)
    return path


def draw_calibration(agg: Aggregates, summary: pd.DataFrame, names: list[str], title: str,
                     risk: float) -> Any:
    """:func:`missionsim.report.calibration.draw_campaign_calibration` from the PIT sketches:
    each reliability curve is a sketch's estimated ranks at the levels (within its rank error),
    each histogram the differences of its ranks at the bin edges; the FVaR coverage and its
    interval are the summary's (``covered_*``, exact)."""
    from missionsim.report.calibration import (
        BINS,
        LEVELS,
        WHERE,
        cases_legend,
        dress_panels,
        reliability_band,
    )

    colours = case_colours(len(names))
    rows = math.ceil(len(names) / 4)
    fig = figure_or_new(None, (15.0, 9.0 + 0.22 * rows))
    axes = fig.subplots(2, 3)
    cases: dict[str, Any] = {}
    eps = 0.0
    for j, (where, heading) in enumerate(WHERE):
        ax, hist = axes[0, j], axes[1, j]
        sketches = [agg.sketches.get((g, f"pit_{where}")) for g in range(len(names))]
        sizes = [s.n for s in sketches if s is not None and s.n]
        keys = reliability_band(ax, sizes)
        for name, sketch, c in zip(names, sketches, colours):
            if sketch is None or not sketch.n:
                continue
            eps = max(eps, sketch.epsilon())
            curve = sketch.rank(LEVELS) / sketch.n
            label = f"{name.replace(chr(10), ' ')} ({sketch.n} missions)"
            (line,) = ax.plot(LEVELS, curve, color=c, lw=1.6, label=label)
            cases.setdefault(label, line)
            below = np.r_[0.0, sketch.rank(BINS[1:-1]), sketch.n]
            hist.stairs(np.diff(below) / (sketch.n * np.diff(BINS)), BINS, color=c, lw=1.6)
        column = f"covered_{where}"
        for i, c in enumerate(colours):
            if f"{column}_mean" not in summary:
                break
            share, low, high = (float(summary[f"{column}{k}"].iloc[i])
                                for k in ("_mean", "_ci95_low", "_ci95_high"))
            if math.isfinite(share) and math.isfinite(low):
                ax.errorbar(risk, share, yerr=[[share - low], [high - share]], fmt="o",
                            color=c, mec="black", capsize=4, ms=6, zorder=5)
        dress_panels(ax, hist, keys, risk, heading)
    cases_legend(fig, cases)
    bound = "exact" if eps == 0 else f"within {100 * eps:.2g}% of a case's missions"
    fig.suptitle(f"{title}: calibration of the predicted end-of-mission fault (PIT: F(true end "
                 "fault); missions that reached the goal)\ndrawn from streamed aggregates: "
                 f"curves and histograms from quantile sketches ({bound})", fontsize=11)
    return fig


def risk_of(agg: Aggregates, manifest: dict) -> float:
    """The nominal α of FVaR: the base scenario's, or the one every group sets."""
    risk = float((manifest.get("base", {}).get("prognosis") or {}).get("risk", 0.95))
    values = {float(r["prognosis.risk"]) for r in agg.first_rows if "prognosis.risk" in r}
    return values.pop() if len(values) == 1 else risk
