"""The report of a campaign too large to hold: figures and summary from one pass of aggregates.

``missionsim report DIR`` takes this path when the runs table would not fit its memory budget
(:func:`table_bytes` against :func:`budget_bytes`), or with ``--streamed``.  One pass over the
runs (:func:`missionsim.campaign.store.runs_batches`) gives the :class:`~missionsim.campaign.
streamed.Aggregates`; from them:

* the summary table, the same numbers as :func:`missionsim.campaign.summary.summarize` (exact
  per-map sums: the intervals over the maps are the in-memory ones);
* the overview, one figure per metric and the success rate: boxes from quantile sketches (their
  rank error bound on the figure), means exact, the dots a hashed sample of at most
  :data:`~missionsim.campaign.streamed.SAMPLE` runs per case, said so on the figure;
* the calibration figure (reliability curves and PIT histograms from sketches of the PITs)
  and the RUL figure (the α-λ share exact, coverage and horizon as sampled dots and medians);
* the sweep figures (from the summary alone).

Left out, each with a line in the index saying why: the figures that need every run at once
(the paired differences against a baseline, the damage against its full-knowledge optimum,
the true fault over time of ``--steps``, a design's figures).
docs/design.md, *The streamed report*, says why.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from missionsim import plugins
from missionsim.campaign.streamed import SAMPLE, Aggregates
from missionsim.outputs import atomic_save_figure
from missionsim.report.canvas import axes_or_new, case_colours, figure_or_new

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.transforms import Transform

    from missionsim.campaign.sketch import QuantileSketch

#: The report's memory budget for the table it would hold: this many bytes at most...
BUDGET_BYTES = 4 << 30
#: ...and at most this share of the memory available when it starts.
BUDGET_SHARE = 0.5
#: Bytes a report holds per byte of the runs table's columns (the table, then its copies in
#: the figures): the in-memory report peaked at ~1 kB a run over its imports at 10^6 runs of
#: the bench's records (docs/performance.md), whose columns take ~0.7 kB a run.
HELD_PER_BYTE = 1.5
#: The width of a text cell held in pandas (a Python str: its header and a short text).
TEXT_BYTES = 64
#: What a run takes held when the columns are not known yet (a folder without runs.parquet).
RUN_BYTES = 1000

LEFT_OUT = {
    "paired": "the paired differences against the baseline need every run of both cases at "
              "once (paired.csv is not written)",
    "optimum": "the damage against its full-knowledge optimum needs a planner run per run",
    "steps": "the true fault over time needs every tick of every run (steps/)",
    "design": "a design's figures (sensitivity, Pareto front, simplex) need every run",
}


def available_bytes() -> int | None:
    """The memory available now (``MemAvailable`` of /proc/meminfo), None where unknown."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def budget_bytes() -> int:
    """The most the report may hold of the table: :data:`BUDGET_BYTES`, or
    :data:`BUDGET_SHARE` of the memory available if that is less."""
    free = available_bytes()
    return BUDGET_BYTES if free is None else int(min(BUDGET_BYTES, BUDGET_SHARE * free))


def table_bytes(out: Path, manifest: dict) -> int:
    """The estimated memory the in-memory report would hold for the runs table: the runs times
    the width of a row (8 bytes a number, :data:`TEXT_BYTES` a text cell, from runs.parquet's
    schema; :data:`RUN_BYTES` a run before it is assembled) times :data:`HELD_PER_BYTE`."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from missionsim.campaign import shards as shard_store
    from missionsim.campaign.store import RUNS_DIR, RUNS_TABLE

    path = out / RUNS_TABLE
    if path.is_file():
        try:
            meta = pq.ParquetFile(path)
        except (OSError, ValueError, pa.ArrowException):
            return 0  # the in-memory reader says what is wrong with it
        width = sum(TEXT_BYTES if pa.types.is_string(f.type) or pa.types.is_large_string(f.type)
                    else 8 for f in meta.schema_arrow)
        return int(meta.metadata.num_rows * width * HELD_PER_BYTE)
    index, _ = shard_store.read_index(out)
    rows = sum(int(e["rows"]) for e in (index or {}).get("shards", []))
    try:
        rows += sum(1 for e in os.scandir(out / RUNS_DIR) if e.name.endswith(".json"))
    except OSError:
        pass
    return int(rows * RUN_BYTES * HELD_PER_BYTE)


def should_stream(out: Path, manifest: dict) -> bool:
    """Whether the runs table would not fit the report's budget."""
    return table_bytes(out, manifest) > budget_bytes()


# ---- figures ---------------------------------------------------------------------------------


def sketch_box(sketch: QuantileSketch | None, mean: float, transform: Transform) -> dict:
    """Box-plot statistics from a sketch, on the axis's scale as
    :func:`missionsim.report.figures.box_stats` computes them from the values: quartiles, and
    the whiskers at the furthest values the sketch holds within 1.5 IQR of the box."""
    nan = {k: math.nan for k in ("med", "q1", "q3", "whislo", "whishi", "mean")}
    if sketch is None or sketch.n == 0:
        return {**nan, "fliers": np.array([])}
    q1, med, q3 = sketch.quantile(np.array([0.25, 0.5, 0.75]))

    def on(v):
        return transform.transform(np.reshape(np.asarray(v, dtype=float), (-1, 1))).ravel()

    t1, t3 = on([q1, q3])
    iqr = t3 - t1
    items = sketch.items()
    t_items = on(items)
    low = items[t_items >= t1 - 1.5 * iqr]
    high = items[t_items <= t3 + 1.5 * iqr]
    whislo = min(float(low.min()), q1) if low.size else q1
    whishi = max(float(high.max()), q3) if high.size else q3
    return {"med": float(med), "q1": float(q1), "q3": float(q3), "whislo": whislo,
            "whishi": whishi, "mean": mean, "fliers": np.array([])}


def _names(agg: Aggregates, group_keys: list[str]) -> list[str]:
    """Each group's label, as :func:`missionsim.report.figures.group_labels` writes it."""
    from missionsim.report.figures import group_labels

    first = pd.DataFrame(agg.first_rows)
    labels, _ = group_labels(first, group_keys)
    return list(labels)


def plot_sketched(agg: Aggregates, summary: pd.DataFrame, metric: str, names: list[str],
                  ax: Any = None, colours: Sequence | None = None) -> Any:
    """The distribution of ``metric`` over the ok runs, one box per group from its quantile
    sketch, the mean (exact) as a diamond, a sample of the runs as dots."""
    from missionsim.report.figures import metric_label, tick_labels

    ax = axes_or_new(ax, (max(7.5, 0.4 * len(names)), 4.8))
    shown: Any = case_colours(len(names)) if colours is None else colours
    sketches = [agg.sketches.get((g, metric)) for g in range(len(names))]
    ylabel = metric_label(metric)
    filled = [s for s in sketches if s is not None and s.n]
    medians = [abs(float(s.quantile(0.5)[0])) for s in filled]
    if medians and max(medians) > 8 * max(min(medians), 1.0):  # as the in-memory figure
        if all(s.min > 0 for s in filled):
            ax.set_yscale("log")
            ylabel += " (log scale)"
        else:
            ax.set_yscale("symlog", linthresh=1.0)
            ylabel += " (symmetric log scale)"
    ax.set_ylabel(ylabel)
    means = summary[f"{metric}_mean"].to_numpy(dtype=float) if f"{metric}_mean" in summary \
        else np.full(len(names), math.nan)
    stats = [sketch_box(s, m, ax.yaxis.get_transform()) for s, m in zip(sketches, means)]
    parts = ax.bxp(stats, positions=range(len(names)), widths=0.55, showfliers=False,
                   patch_artist=True, medianprops={"color": "black", "lw": 1.5})
    for patch, c in zip(parts["boxes"], shown):
        patch.set_facecolor((*c[:3], 0.25))
        patch.set_edgecolor(c)
    rng = np.random.default_rng(0)
    for i, c in enumerate(shown):
        sample = agg.samples[i].get(metric) if i < len(agg.samples) else None
        v = np.zeros(0) if sample is None else np.asarray(sample, dtype=float)
        v = v[np.isfinite(v)]
        ax.scatter(i + rng.uniform(-0.18, 0.18, v.size), v, s=7, color=c, alpha=0.55, lw=0)
        if math.isfinite(means[i]):
            ax.plot(i, means[i], "D", color="white", mec="black", ms=6, zorder=5)
        else:
            ax.text(i, 0.5, "no ok runs", transform=ax.get_xaxis_transform(), ha="center",
                    va="center", fontsize=8, color="0.4")
    tick_labels(ax, names)
    ax.grid(axis="y", alpha=0.3)
    ax.set_title(metric_label(metric), fontsize=10)
    return ax


def sketch_note(agg: Aggregates) -> str:
    """What the boxes and dots of the streamed figures are: the sketches' largest rank error
    bound and the sample's size."""
    eps = max([s.epsilon() for s in agg.sketches.values()], default=0.0)
    boxes = ("boxes from quantile sketches, exact (every value held)" if eps == 0 else
             f"boxes from quantile sketches (rank error ≤ {100 * eps:.2g}% of a case's runs)")
    return f"{boxes}; dots: a sample of at most {SAMPLE} runs per case"


def plot_success(summary: pd.DataFrame, names: list[str], ax: Any = None,
                 colours: Sequence | None = None) -> Any:
    """The success rate per group with its interval, from the summary."""
    from missionsim.report.figures import SUCCESS_INTERVAL, success_axes, success_bar

    ax = axes_or_new(ax, (max(7.5, 0.4 * len(names)), 4.8))
    shown: Any = case_colours(len(names)) if colours is None else colours
    for i, (_, row) in enumerate(summary.iterrows()):
        interval = (row.success_rate, row.success_ci95_low, row.success_ci95_high)
        success_bar(ax, i, interval, int(row.goal_reached), int(row.runs), int(row.failed),
                    shown[i], len(names) <= 12)
    success_axes(ax, names)
    ax.set_title(f"success rate, 95% interval ({SUCCESS_INTERVAL})", fontsize=10)
    return ax


def streamed_figures(agg: Aggregates, summary: pd.DataFrame, group_keys: list[str], title: str,
                     out: Path) -> list[tuple[Path, str]]:
    """The overview and one figure per metric and for the success rate, from aggregates."""
    from missionsim.campaign.intervals import unit_text
    from missionsim.report.figures import METRICS, metric_label, plugins_builtin

    names = _names(agg, group_keys)
    declared = [m.name for m in plugins.declared_metrics()
                if m.table and m.name not in plugins_builtin()]
    metrics = [m for m in dict.fromkeys([*METRICS, *declared]) if m in agg.sketched
               and m in (agg.metrics or [])]
    made: list[tuple[Path, str]] = []
    many = len(names) > 12
    fig = figure_or_new(None, (max(16.0, 0.55 * len(names)), 12.6 if many else 8.4))
    axes = fig.subplots(3 if many else 2, 2 if many else 3)
    overview = [m for m in METRICS if m in metrics]
    for ax, m in zip(axes.flat, overview):
        plot_sketched(agg, summary, m, names, ax=ax)
    for ax in axes.flat[len(overview):4]:
        ax.set_visible(False)
    plot_success(summary, names, ax=axes.flat[4])
    if "accomplished" in agg.sketched and "accomplished" in (agg.metrics or []):
        plot_sketched(agg, summary, "accomplished", names, ax=axes.flat[5])
    else:
        axes.flat[5].set_visible(False)
    units = {unit_text(int(r), int(m)) for r, m in zip(summary.runs, summary.maps)}
    per = f"{agg.rows // max(1, len(names))} per case"
    per += f": {units.pop()}" if len(units) == 1 else ""
    fig.suptitle(f"{title}: {agg.rows} runs, {per} (boxes: quartiles, whiskers: 1.5 IQR, "
                 f"diamonds: means)\ndrawn from streamed aggregates: {sketch_note(agg)}",
                 fontsize=11)
    made.append((out / "campaign.png", "Overview: distributions per case and success rate "
                 "(from streamed aggregates: quantile sketches, exact means, sampled dots)"))
    atomic_save_figure(fig, made[-1][0])
    for m in metrics:
        label = metric_label(m)
        ax = plot_sketched(agg, summary, m, names)
        ax.set_title(f"{title}: {label} per case\n{sketch_note(agg)}", fontsize=9)
        made.append((out / f"{m}.png", f"Distribution of {label} per case (quantile "
                     "sketches, sampled dots)"))
        atomic_save_figure(ax.figure, made[-1][0])
    ax = plot_success(summary, names)
    made.append((out / "success_rate.png", "Success rate per case"))
    atomic_save_figure(ax.figure, made[-1][0])
    return made


def sweep_figures(agg: Aggregates, summary: pd.DataFrame, manifest: dict, title: str,
                  figures: Path) -> list[tuple[Path, str]]:
    """The metrics against the swept key (from the summary), as the in-memory report draws."""
    from missionsim.report.comparisons import sweep_figure

    spec = manifest.get("report") or {}
    group_keys = manifest.get("group_keys", ["case"])
    columns = agg.columns
    axes = [k for k in manifest.get("sweep_axes", group_keys[1:])
            if k in columns and k != "seed"]
    x = spec.get("x") or (axes[0] if axes else None)
    if x is None:
        return []
    facets = [k for k in axes if k != x]
    metrics = [m for m in spec.get("metrics") or ["fault_eom_true", "damage"] if m in columns]
    made = []
    for m in dict.fromkeys([*metrics, "success_rate", "accomplished"]):
        if m != "success_rate" and f"{m}_mean" not in summary:
            continue
        made.append((sweep_figure(summary, m, x, facets, title, figures / f"sweep_{m}.png"),
                     f"{m} against {x}, per case (mean, 95% interval)"))
    return made


def sketched_metrics(manifest: dict) -> list[str]:
    """The metrics whose distributions the streamed figures draw (the PITs: the calibration)."""
    from missionsim.report.calibration import WHERE
    from missionsim.report.figures import METRICS, plugins_builtin

    declared = [m.name for m in plugins.declared_metrics()
                if m.table and m.name not in plugins_builtin()]
    return list(dict.fromkeys([*METRICS, *declared, "accomplished",
                               *(f"pit_{w}" for w, _ in WHERE), "rul_coverage",
                               "rul_horizon"]))


def left_out(agg: Aggregates, manifest: dict, out: Path) -> list[str]:
    """The lines of the index that say which figures the streamed report leaves out, and why."""
    from missionsim.campaign.store import STEPS_DIR

    spec = manifest.get("report") or {}
    lines = []
    if manifest.get("design"):
        lines.append(LEFT_OUT["design"])
    if spec.get("baseline"):
        lines.append(LEFT_OUT["paired"])
    if spec.get("optimum"):
        lines.append(LEFT_OUT["optimum"])
    steps = out / STEPS_DIR
    if not manifest.get("design") and steps.is_dir() and any(steps.glob("*.parquet")):
        lines.append(LEFT_OUT["steps"])
    return [f"Left out of this streamed report: {line}" for line in lines]


def streamed_report(out: Path, manifest: dict, title: str, figures: Path,
                    progress: Any = None) -> tuple[list[tuple[Path, str]], pd.DataFrame,
                                                   Aggregates, list[str]]:
    """One pass over the runs of ``out``; the figures made, the summary, the aggregates and the
    index's lines on what was left out."""
    from missionsim.campaign.store import runs_batches
    from missionsim.campaign.streamed import aggregate, needed
    from missionsim.errors import MissionsimError

    group_keys = manifest.get("group_keys", ["case"])
    agg = aggregate(runs_batches(out, manifest, needed(group_keys)), group_keys, manifest.get("override_keys", []),
                    sketched_metrics(manifest), progress=progress)
    if agg.rows == 0:
        raise MissionsimError(f"{out}: the campaign has no finished runs yet")
    summary = agg.summary()
    made = streamed_figures(agg, summary, group_keys, title, figures)
    from missionsim.report.streamed_calibration import (
        calibration_figure,
        draw_rul,
        eol_missions,
        has_calibration,
        risk_of,
    )

    if has_calibration(agg):
        path = calibration_figure(agg, summary, _names(agg, group_keys), title,
                                  risk_of(agg, manifest), figures / "calibration.png")
        made.append((path, "Calibration of the predicted end-of-mission fault: reliability "
                     "diagrams and PIT histograms at the first, middle and last replan, from "
                     "quantile sketches of the PITs; FVaR coverage at the nominal α (exact)"))
    if eol_missions(agg):
        path = figures / "rul_calibration.png"
        atomic_save_figure(draw_rul(agg, summary, _names(agg, group_keys), title,
                                    sketch_note(agg)), path)
        made.append((path, "The predicted RUL where the constraint bound (end of life): α-λ "
                     "accuracy, RUL coverage and prognostic horizon per case (dots: a sample "
                     "of the runs, bars: medians from sketches)"))
    made += sweep_figures(agg, summary, manifest, title, figures)
    return made, summary, agg, left_out(agg, manifest, out)
