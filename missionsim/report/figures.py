"""Figures: the paper's four panels of a mission, distributions of a campaign.

Every function takes plain tables (DataFrames) and draws on figures pyplot does not own
(:mod:`missionsim.report.canvas`); one panel takes ``ax=None``, several ``fig=None``.  None reads
files itself except through :func:`grid_of`, which rebuilds a mission's terrain map from its
resolved config.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd
from matplotlib import cbook
from matplotlib.colors import BoundaryNorm, ListedColormap
from matplotlib.patches import Rectangle

from missionsim import plugins
from missionsim.campaign.intervals import (
    Z95,
    count_units,
    map_units,
    proportion_ci,
    unit_text,
)
from missionsim.outputs import atomic_save_figure
from missionsim.report.canvas import (
    DPI,
    axes_or_new,
    case_colours,
    colormap,
    figure_or_new,
    new_figure,
)

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure
    from matplotlib.transforms import Transform

    from missionsim.world.grid import Grid

__all__ = ["DPI", "draw_mission", "plot_path", "plot_fault", "plot_load", "plot_speed",
           "draw_campaign", "plot_metric"]
WINDOW = (0.1, 0.3, 0.95, 0.55)  # observation window outline


def grid_of(config: dict) -> Grid:
    """The true terrain grid of a mission, rebuilt from its resolved scenario (summary config)."""
    from missionsim.config import load_scenario
    from missionsim.world.grid import grid_for

    return grid_for(load_scenario(config))


def _terrain_cmap(values: Sequence[float] | np.ndarray, obstacle: float):
    """A light-to-dark brown map for the terrain values, black for obstacles."""
    levels = sorted(set(float(v) for v in values))
    free = [v for v in levels if v < obstacle]
    browns = colormap("YlOrBr")(np.linspace(0.08, 0.75, max(1, len(free))))
    colours = [*browns[: len(free)], *([(0.12, 0.12, 0.12, 1.0)] * (len(levels) - len(free)))]
    edges = [levels[0] - 0.5] + [(a + b) / 2 for a, b in zip(levels, levels[1:])] + \
        [levels[-1] + 0.5]
    return ListedColormap(colours), BoundaryNorm(edges, len(levels)), levels


def mission_figure(summary: dict, steps: pd.DataFrame, plans: pd.DataFrame, grid: Grid,
                   path: Path) -> Path:
    """Draw :func:`draw_mission` into the PNG file ``path``."""
    fig = draw_mission(summary, steps, plans, grid)
    atomic_save_figure(fig, path)
    return path


#: At most this many observation windows on the map; a longer mission shows every k-th replan's.
WINDOWS_SHOWN = 12


def shown_windows(n: int) -> tuple[np.ndarray, int]:
    """The replans whose observation windows the map draws, and the step k between them: every
    replan's up to :data:`WINDOWS_SHOWN`, else every k-th (the first and the last included)."""
    if n <= WINDOWS_SHOWN:
        return np.arange(n), 1
    k = math.ceil((n - 1) / (WINDOWS_SHOWN - 1))
    return np.unique(np.r_[np.arange(0, n, k), n - 1]), k


def draw_mission(summary: dict, steps: pd.DataFrame, plans: pd.DataFrame, grid: Grid,
                 fig: Any = None) -> Figure:
    """The paper's four panels: path on the map with the observation windows, fault estimate
    with its 95% band and the truth, load profile, speed profile.  Draws into ``fig`` (a
    Figure or SubFigure) or a new figure; returns it."""
    fig = figure_or_new(fig, (12.5, 7.4))
    gs = fig.add_gridspec(3, 2, width_ratios=[1.25, 1.0])
    ax_map = fig.add_subplot(gs[:, 0])
    ax_fault = fig.add_subplot(gs[0, 1])
    ax_load = fig.add_subplot(gs[1, 1], sharex=ax_fault)
    ax_speed = fig.add_subplot(gs[2, 1], sharex=ax_fault)
    plot_path(summary, steps, plans, grid, ax=ax_map)
    plot_fault(summary, steps, ax=ax_fault)
    plot_load(steps, ax=ax_load)
    plot_speed(summary, steps, plans, ax=ax_speed)
    for ax in (ax_fault, ax_load):
        ax.tick_params(labelbottom=False)
        ax.set_xlabel("")
    return fig


def plot_path(summary: dict, steps: pd.DataFrame, plans: pd.DataFrame, grid: Grid,
              ax: Axes | None = None, **style: Any) -> Axes:
    """The executed path over the true terrain map with the observation windows (every k-th
    replan's on a long mission, :func:`shown_windows`), the start and the goal.  ``style``
    goes to the path's line (``color``, ``lw``, ...).  Returns the Axes."""
    ax = axes_or_new(ax, (7.0, 6.4))
    fig = ax.figure
    cfg = summary["config"]
    start, goal = cfg["vehicle"]["start"], cfg["vehicle"]["goal"]
    reach = cfg["vehicle"]["sensor_range"]
    terrain = grid.terrain
    h, w = terrain.shape
    cmap, norm, levels = _terrain_cmap(np.unique(terrain), grid.obstacle)
    image = ax.imshow(terrain, origin="lower", extent=(0, w, 0, h), cmap=cmap, norm=norm,
                      interpolation="nearest")
    bar = fig.colorbar(image, ax=ax, ticks=levels if len(levels) <= 12 else None, shrink=0.7,
                       pad=0.02)
    bar.set_label(f"terrain [-] (≥ {grid.obstacle:g}: obstacle)")
    chosen, k = shown_windows(len(plans))
    for x, y in zip(plans.x.to_numpy()[chosen], plans.y.to_numpy()[chosen]):
        x0, x1 = max(0.0, x - reach), min(float(w), x + reach)
        y0, y1 = max(0.0, y - reach), min(float(h), y + reach)
        ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, lw=0.9, ls="--",
                               ec=WINDOW))
    px, py = path_points(plans, steps)
    line = {"color": "#0b3d91", "lw": 2.2, "label": "path", **style}
    ax.plot(px, py, "-", **line)
    ax.plot(px, py, "o", color=line["color"], ms=2.5)
    ax.plot(*start, "o", ms=11, mfc="#2ca02c", mec="white", mew=1.5, label="start")
    ax.plot(*goal, "*", ms=17, mfc="#d62728", mec="white", mew=1.2, label="goal")
    which = "each replan" if k == 1 else f"one replan in {k} ({len(chosen)} of {len(plans)})"
    ax.plot([], [], "s", ms=9, mfc="none", mec=WINDOW, mew=1.2,
            label=f"observation window at {which} (R = {reach})")
    ax.set_xlim(0, w)
    ax.set_ylim(0, h)
    ax.set_aspect("equal")
    step = max(1, math.ceil(max(w, h) / 12))  # about a dozen ticks whatever the map's size
    ax.set_xticks(range(0, w + 1, step))
    ax.set_yticks(range(0, h + 1, step))
    ax.set_xlabel("x [cells]")
    ax.set_ylabel("y [cells]")
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.07), ncol=2, fontsize=8,
              frameon=False)
    ax.set_title(f"{summary['name']} (seed {summary['seed']}): {summary['outcome']}, "
                 f"path {summary['path_length']:.2f}, {summary['travel_steps']} steps",
                 fontsize=10)
    return ax


def plot_fault(summary: dict, steps: pd.DataFrame, ax: Axes | None = None,
               **style: Any) -> Axes:
    """The fault estimate (mean and 95% band) and the true fault against time.  ``style``
    goes to the estimate's line.  Returns the Axes."""
    ax = axes_or_new(ax)
    t = steps.t.to_numpy()
    mean = steps.fault_mean.to_numpy()
    sd = np.sqrt(np.maximum(steps.fault_var.to_numpy(), 0.0))
    line = {"color": "#1f77b4", "lw": 1.5, "label": "estimate (mean)", **style}
    ax.fill_between(t, mean - Z95 * sd, mean + Z95 * sd, color=line["color"], alpha=0.25,
                    lw=0, label="estimate 95% band")
    ax.plot(t, mean, **line)
    ax.plot(t, steps.fault_true, color="#d62728", lw=1.0, ls="--", label="truth")
    ax.set_ylabel("fault [fault units]")
    ax.set_xlabel("time [s]")
    ax.set_title(f"fault at end: estimate N({summary['fault_eom_mean']:.2f}, "
                 f"{summary['fault_eom_var']:.3f}), truth {summary['fault_eom_true']:.2f}",
                 fontsize=10)
    ax.legend(loc="upper left", fontsize=8)
    ax.grid(alpha=0.3)
    return ax


def plot_load(steps: pd.DataFrame, ax: Axes | None = None, **style: Any) -> Axes:
    """The load profile per health tick.  ``style`` goes to its line.  Returns the Axes."""
    ax = axes_or_new(ax)
    ax.step(steps.t.to_numpy(), steps.load, where="pre", **{"color": "#8c564b", "lw": 1.2,
                                                            **style})
    ax.set_ylabel("load L [-]")
    ax.set_xlabel("time [s]")
    ax.set_title("load profile (per health tick)", fontsize=10)
    ax.grid(alpha=0.3)
    return ax


def plot_speed(summary: dict, steps: pd.DataFrame, plans: pd.DataFrame,
               ax: Axes | None = None, **style: Any) -> Axes:
    """The speed of every leg, from replan to replan.  ``style`` goes to its line.  Returns
    the Axes."""
    ax = axes_or_new(ax)
    line = {"color": "#2ca02c", "lw": 1.4, **style}
    if len(plans):  # the speed of every leg, from replan to replan (exact, not per tick)
        end = max(float(summary["mission_time"]), float(plans.t.iloc[-1]))
        ax.step(np.r_[plans.t.to_numpy(), end], np.r_[plans.speed.to_numpy(),
                plans.speed.to_numpy()[-1:]], where="post", **line)
    else:
        ax.step(steps.t.to_numpy(), steps.speed, where="pre", **line)
    ax.set_ylabel("speed [cells/s]")
    ax.set_xlabel("time [s]")
    ax.set_title("speed profile (speed of each leg)", fontsize=10)
    speeds = summary["config"]["vehicle"]["speeds"]
    ax.set_yticks(sorted(set([0.0, *speeds])))
    ax.set_ylim(-0.02, max(speeds) * 1.15)
    ax.grid(alpha=0.3)
    return ax


def path_points(plans: pd.DataFrame, steps: pd.DataFrame) -> tuple[np.ndarray, np.ndarray]:
    """The executed path: every replanning point, then the last leg's end."""
    if len(plans):
        return (np.r_[plans.x.to_numpy(), plans.exec_x.to_numpy()[-1:]],
                np.r_[plans.y.to_numpy(), plans.exec_y.to_numpy()[-1:]])
    return steps.x.to_numpy(), steps.y.to_numpy()


def missions_figure(missions: Sequence[tuple], path: Path) -> Path:
    """Draw :func:`draw_missions` into the PNG file ``path``."""
    atomic_save_figure(draw_missions(missions), path)
    return path


def draw_missions(missions: Sequence[tuple], fig: Any = None) -> Figure:
    """Several missions overlaid: their paths on the map (one panel per distinct map), true and
    estimated fault, load and speed against time.  ``missions``: (name, summary, steps, plans,
    grid) each.  Draws into ``fig`` or a new figure; returns it."""
    maps: list = []
    for *_, grid in missions:
        if not any(np.array_equal(grid.terrain, g.terrain) for g in maps):
            maps.append(grid)
    fig = figure_or_new(fig, (13.5, max(7.4, 4.6 * len(maps))))
    gs = fig.add_gridspec(max(3, len(maps)), 2, width_ratios=[1.2, 1.0])
    map_axes = [fig.add_subplot(gs[k * max(3, len(maps)) // len(maps):
                                   (k + 1) * max(3, len(maps)) // len(maps), 0])
                for k in range(len(maps))]
    ax_fault = fig.add_subplot(gs[0, 1])
    ax_load = fig.add_subplot(gs[1, 1], sharex=ax_fault)
    ax_speed = fig.add_subplot(gs[2, 1], sharex=ax_fault)
    colours = colormap("tab10")
    for ax, grid in zip(map_axes, maps):
        h, w = grid.terrain.shape
        cmap, norm, levels = _terrain_cmap(np.unique(grid.terrain), grid.obstacle)
        image = ax.imshow(grid.terrain, origin="lower", extent=(0, w, 0, h), cmap=cmap,
                          norm=norm, interpolation="nearest")
        fig.colorbar(image, ax=ax, ticks=levels, shrink=0.7, pad=0.02).set_label(
            f"terrain [-] (≥ {grid.obstacle:g}: obstacle)")
        ax.set_xlim(0, w)
        ax.set_ylim(0, h)
        ax.set_aspect("equal")
        ax.set_xlabel("x [cells]")
        ax.set_ylabel("y [cells]")
    for i, (name, summary, steps, plans, grid) in enumerate(missions):
        c = colours(i % 10)
        ax = map_axes[next(k for k, g in enumerate(maps) if np.array_equal(g.terrain,
                                                                          grid.terrain))]
        px, py = path_points(plans, steps)
        ax.plot(px, py, "-", color=c, lw=2.0, label=f"{name}: {summary['outcome']}, path "
                f"{summary['path_length']:.2f}")
        cfg = summary["config"]["vehicle"]
        ax.plot(*cfg["start"], "o", ms=9, mfc="#2ca02c", mec="white")
        ax.plot(*cfg["goal"], "*", ms=14, mfc="#d62728", mec="white")
        t = steps.t.to_numpy()
        ax_fault.plot(t, steps.fault_true, color=c, lw=1.4, label=f"{name} (truth)")
        ax_fault.plot(t, steps.fault_mean, color=c, lw=1.0, ls="--")
        ax_load.step(t, steps.load, where="pre", color=c, lw=1.0)
        if len(plans):
            end = max(float(summary["mission_time"]), float(plans.t.iloc[-1]))
            ax_speed.step(np.r_[plans.t.to_numpy(), end],
                          np.r_[plans.speed.to_numpy(), plans.speed.to_numpy()[-1:]],
                          where="post", color=c, lw=1.3)
    for ax in map_axes:
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.1), fontsize=8, frameon=False)
    peaks = [max(float(steps.fault_true.abs().max()), 1.0) for _, _, steps, _, _ in missions]
    log = max(peaks) > 8 * min(peaks)  # missions orders of magnitude apart
    if log:
        ax_fault.set_yscale("symlog", linthresh=1.0)
    ax_fault.set_ylabel("fault [fault units]" + (" (symmetric log scale)" if log else ""))
    ax_fault.set_title("true fault (solid) and estimate (dashed)", fontsize=10)
    ax_fault.legend(fontsize=7)
    ax_load.set_ylabel("load L [-]")
    ax_speed.set_ylabel("speed [cells/s]")
    ax_speed.set_xlabel("time [s]")
    for ax in (ax_fault, ax_load, ax_speed):
        ax.grid(alpha=0.3)
    return fig


# ---- campaigns --------------------------------------------------------------------------------

#: How the success rate's interval is computed (:func:`missionsim.campaign.intervals.proportion_ci`).
SUCCESS_INTERVAL = "Wilson, over the maps where runs share them"

#: The metrics of the overview's distribution panels; their labels and units are their
#: declarations' (:func:`missionsim.plugins.metric`).
METRICS = ("fault_eom_true", "terrain_cost", "path_length", "mission_time")


def metric_label(metric: str) -> str:
    """A metric's axis label with its unit, from its declaration."""
    return plugins.metric(metric).axis


def plugins_builtin() -> tuple[str, ...]:
    """The names of the built-in metrics."""
    from missionsim.metrics import BUILTIN

    return tuple(BUILTIN)


def group_labels(runs: pd.DataFrame, group_keys: list[str]) -> tuple[pd.Series, list[str]]:
    """A label per run (its case and sweep point: the last part of each swept key and its
    value, on one line under the case) and the labels in run order."""
    def label(row: pd.Series) -> str:
        extra = ", ".join(f"{k.rsplit('.', 1)[-1]}={row[k]:g}" if isinstance(row[k], float)
                          else f"{k.rsplit('.', 1)[-1]}={row[k]}"
                          for k in group_keys if k != "case")
        return f"{row['case']}\n{extra}" if extra else str(row["case"])
    if not len(runs):
        return pd.Series([], dtype=str), []
    # one label per group (a million runs are a few groups), from the group's first row
    keys = list(dict.fromkeys(["case", *group_keys]))
    ids = pd.factorize(runs.groupby(keys, sort=False, dropna=False).ngroup().to_numpy())[0]
    first = np.unique(ids, return_index=True)[1]
    texts = np.empty(len(first), dtype=object)
    texts[:] = [label(runs.iloc[int(i)]) for i in first]
    labels = pd.Series(texts[ids], index=runs.index)
    return labels, list(dict.fromkeys(texts))


def box_stats(values: list[np.ndarray], transform: Transform) -> list[dict]:
    """Box-plot statistics (quartiles, whiskers at 1.5 IQR, mean) computed on the axis's scale:
    ``transform`` maps data to the scale (log, symlog or identity), so boxes and whiskers drawn
    on a log axis are those of the values as the axis shows them."""
    out = []
    for v in values:
        t = transform.transform(v.reshape(-1, 1)).ravel() if v.size else np.array([np.nan])
        stats = cbook.boxplot_stats(t)[0]
        back = transform.inverted()
        for key in ("med", "q1", "q3", "whislo", "whishi", "mean"):
            stats[key] = float(back.transform([[stats[key]]])[0, 0]) if v.size else np.nan
        stats["fliers"] = np.array([])
        out.append(stats)
    return out


def _distribution(ax, values: list[np.ndarray], names: list[str], ylabel: str,
                  rng: np.random.Generator, colours: Sequence | None = None,
                  dots: dict | None = None) -> None:
    shown: Any = case_colours(len(names)) if colours is None else colours
    kept = [v[np.isfinite(v)] for v in values]
    medians = [abs(float(np.median(v))) for v in kept if v.size]
    if medians and max(medians) > 8 * max(min(medians), 1.0):  # cases orders of magnitude apart
        if all(v.min() > 0 for v in kept if v.size):
            ax.set_yscale("log")
            ax.set_ylabel(f"{ylabel} (log scale)")
        else:  # values at or below zero too
            ax.set_yscale("symlog", linthresh=1.0)  # linear within ±1
            ax.set_ylabel(f"{ylabel} (symmetric log scale)")
    else:
        ax.set_ylabel(ylabel)
    parts = ax.bxp(box_stats(kept, ax.yaxis.get_transform()), positions=range(len(names)),
                   widths=0.55, showfliers=False, patch_artist=True,
                   medianprops={"color": "black", "lw": 1.5})
    for patch, c in zip(parts["boxes"], shown):
        patch.set_facecolor((*c[:3], 0.25))
        patch.set_edgecolor(c)
    for i, (v, c) in enumerate(zip(kept, shown)):
        jitter = rng.uniform(-0.18, 0.18, v.size)
        ax.scatter(i + jitter, v, **{"s": 7, "color": c, "alpha": 0.55, "lw": 0, **(dots or {})})
        if v.size:
            ax.plot(i, v.mean(), "D", color="white", mec="black", ms=6, zorder=5)
        else:
            ax.text(i, 0.5, "no ok runs", transform=ax.get_xaxis_transform(), ha="center",
                    va="center", fontsize=8, color="0.4")
    tick_labels(ax, names)
    ax.grid(axis="y", alpha=0.3)


def tick_labels(ax, names: Sequence[str], fontsize: float = 8.0) -> None:
    """Group names under the boxes, laid out so that they never overlap: as they are (a line
    per part) where each fits the width a group has, else on one line slanted 35 degrees, else
    at 90 degrees (smaller where even that is too tight).  The width of a label is estimated
    from its characters (0.62 em each: wider than the mean of the default sans-serif)."""
    width = ax.bbox.width / ax.figure.dpi * 72 / max(1, len(names))  # points per group
    longest = max((len(part) for n in names for part in str(n).split("\n")), default=0)
    if longest * 0.62 * fontsize <= 0.92 * width:
        ax.set_xticks(range(len(names)), list(names), fontsize=fontsize)
        return
    flat = [str(n).replace("\n", " ") for n in names]
    if 1.25 * fontsize / np.sin(np.radians(35)) <= width:  # slanted lines a line-height apart
        ax.set_xticks(range(len(names)), flat, fontsize=fontsize, rotation=35, ha="right",
                      rotation_mode="anchor")
        return
    size = min(fontsize, max(4.0, width / 1.25))
    ax.set_xticks(range(len(names)), flat, fontsize=size, rotation=90, ha="right",
                  va="center", rotation_mode="anchor")


def _success(ax, runs: pd.DataFrame, labels: pd.Series, names: list[str],
             colours: Sequence | None = None) -> None:
    shown: Any = case_colours(len(names)) if colours is None else colours
    for i, name in enumerate(names):
        group = runs[labels == name]
        n = len(group)
        hit = ((group.outcome == "goal_reached") & (group.status == "ok")).to_numpy() \
            if "outcome" in group else np.zeros(n, dtype=bool)
        goal = int(hit.sum())
        failed = int((group.status == "failed").sum())
        rate = goal / n if n else math.nan
        lo, hi = proportion_ci(hit, map_units(group))
        success_bar(ax, i, (rate, lo, hi), goal, n, failed, shown[i], len(names) <= 12)
    success_axes(ax, names)


def success_bar(ax, i: int, interval: tuple[float, float, float], goal: int, n: int,
                failed: int, colour, counted: bool) -> None:
    """Group ``i``'s bar of the success rate with its 95% interval (``rate, low, high``) and,
    when ``counted``, its goal/runs (and failed) count written on it."""
    rate, lo, hi = interval
    ax.bar(i, rate, width=0.6, color=(*colour[:3], 0.6), ec=colour)
    if n and math.isfinite(lo):
        ax.errorbar(i, rate, yerr=[[max(0.0, rate - lo)], [max(0.0, hi - rate)]],
                    color="black", capsize=5, lw=1.2)
    text = f"{goal}/{n}" + (f"\n{failed} failed" if failed else "")
    if counted:
        ax.text(i, min(rate, 1.0) / 2 if rate > 0.25 else rate + 0.08, text, ha="center",
                va="center", fontsize=8)


def success_axes(ax, names: list[str]) -> None:
    """The success-rate panel's limits, group names, label and grid."""
    ax.set_ylim(0, 1.08)
    tick_labels(ax, names)
    ax.set_ylabel(metric_label("success_rate"))
    ax.grid(axis="y", alpha=0.3)


def _colours_of(names: list[str], colours: dict | None) -> Sequence | None:
    """The colour of each group name from a mapping (groups it does not name: grey)."""
    if colours is None:
        return None
    return [colours.get(n, (0.5, 0.5, 0.5, 1.0)) for n in names]


def plot_metric(runs: pd.DataFrame, metric: str, group_keys: Sequence[str] = ("case",),
                ax: Axes | None = None, colours: dict | None = None, **style: Any) -> Axes:
    """The distribution of ``metric`` over the ok runs, one box per case (and sweep point),
    with the runs as dots and the mean as a diamond; ``metric = "success_rate"`` draws the
    success rate with its interval instead.  ``colours``: a colour per group label; ``style``
    goes to the runs' dots (``s``, ``alpha``, ``marker``, ...).  Returns the Axes."""
    labels, names = group_labels(runs, list(group_keys))
    ax = axes_or_new(ax, (max(7.5, 0.4 * len(names)), 4.8))
    shown = _colours_of(names, colours)
    if metric == "success_rate":
        _success(ax, runs, labels, names, shown)
        title = f"success rate, 95% interval ({SUCCESS_INTERVAL})"
    else:
        if metric not in runs:
            raise KeyError(f"no column {metric!r} in the runs table")
        ok = runs.status == "ok"
        values = [runs.loc[ok & (labels == n), metric].to_numpy(dtype=float) for n in names]
        _distribution(ax, values, names, metric_label(metric), np.random.default_rng(0), shown,
                      style)
        title = metric_label(metric)
    ax.set_title(title, fontsize=10)
    return ax


def draw_campaign(runs: pd.DataFrame, group_keys: list[str], title: str,
                  fig: Any = None, colours: dict | None = None) -> Figure:
    """The overview of a campaign: the distributions of the main metrics per case (and sweep
    point), the success rate and the fraction accomplished.  Draws into ``fig`` or a new
    figure; ``colours`` gives a group label its colour.  Returns the figure."""
    labels, names = group_labels(runs, group_keys)
    metrics = [m for m in METRICS if m in runs]
    units = {unit_text(int((labels == n).sum()), count_units(map_units(runs[labels == n])))
             for n in names}
    per = f"{len(runs) // max(1, len(names))} per case"
    per += f": {units.pop()}" if len(units) == 1 else ""
    many = len(names) > 12  # two wide panels a row, else three
    fig = figure_or_new(fig, (max(16.0, 0.55 * len(names)), 12.6 if many else 8.4))
    axes = fig.subplots(3 if many else 2, 2 if many else 3)
    for ax, m in zip(axes.flat, metrics):
        plot_metric(runs, m, group_keys, ax=ax, colours=colours)
    for ax in axes.flat[len(metrics):4]:
        ax.set_visible(False)
    plot_metric(runs, "success_rate", group_keys, ax=axes.flat[4], colours=colours)
    if "accomplished" in runs:
        plot_metric(runs, "accomplished", group_keys, ax=axes.flat[5], colours=colours)
        axes.flat[5].set_title("fraction of the mission accomplished", fontsize=10)
    else:
        axes.flat[5].set_visible(False)
    fig.suptitle(f"{title}: {len(runs)} runs, {per} (boxes: quartiles, "
                 "whiskers: 1.5 IQR, diamonds: means)", fontsize=11)
    return fig


def campaign_figures(runs: pd.DataFrame, group_keys: list[str], title: str,
                     out: Path, colours: dict | None = None) -> list[tuple[Path, str]]:
    """The overview (:func:`draw_campaign`) and one figure per metric and for the success rate."""
    made: list[tuple[Path, str]] = []
    declared = [m.name for m in plugins.declared_metrics()
                if m.table and m.name not in plugins_builtin()]  # a plugin's metrics too
    metrics = [m for m in dict.fromkeys([*METRICS, *declared]) if m in runs]
    fig = draw_campaign(runs, group_keys, title, colours=colours)
    made.append((out / "campaign.png", "Overview: distributions per case and success rate"))
    atomic_save_figure(fig, made[-1][0])
    for m in metrics:
        label = metric_label(m)
        ax = plot_metric(runs, m, group_keys, colours=colours)
        ax.set_title(f"{title}: {label} per case", fontsize=10)
        made.append((out / f"{m}.png", f"Distribution of {label} per case"))
        atomic_save_figure(ax.figure, made[-1][0])
    ax = plot_metric(runs, "success_rate", group_keys, colours=colours)
    ax.set_title(f"{title}: success rate per case (95% interval, {SUCCESS_INTERVAL})",
                 fontsize=10)
    made.append((out / "success_rate.png", "Success rate per case"))
    atomic_save_figure(ax.figure, made[-1][0])
    return made


def fault_trajectories(steps: pd.DataFrame, runs: pd.DataFrame, group_keys: list[str],
                       title: str, path: Path) -> Path:
    """True fault against time per case: median and 5-95% band over the runs (with --steps)."""
    labels, names = group_labels(runs, group_keys)
    by_run = dict(zip(runs.run, labels))
    colours = case_colours(len(names))
    ax = new_figure((8.0, 5.0)).subplots()
    fig = ax.figure
    steps = steps.assign(group=steps.run.map(by_run))
    peaks = steps.groupby("group").fault_true.max().abs()
    if len(peaks) > 1 and peaks.max() > 8 * max(peaks.min(), 1.0):  # orders of magnitude apart
        ax.set_yscale("symlog", linthresh=1.0)
    for name, c in zip(names, colours):
        s = steps[steps.group == name]
        if s.empty:
            continue
        q = s.groupby("t").fault_true.quantile(np.array([0.05, 0.5, 0.95])).unstack()
        count = s.groupby("t").run.nunique()
        q = q[count >= max(3, 0.2 * s.run.nunique())]  # where enough runs are still driving
        ax.fill_between(q.index, q[0.05], q[0.95], color=c, alpha=0.18, lw=0)
        ax.plot(q.index, q[0.5], color=c, lw=1.8, label=name.replace("\n", " "))
    ax.set_xlabel("time [s]")
    ax.set_ylabel("true fault [fault units]" + (" (symmetric log scale)" if ax.get_yscale() == "symlog"
                                  else ""))
    ax.set_title(f"{title}: true fault over time (median, 5-95% band over runs)", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    atomic_save_figure(fig, path)
    return path
