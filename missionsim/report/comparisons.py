"""Figures that compare a campaign's cases: metrics against a swept key, paired differences
against a baseline case, and the damage against the full-knowledge optimum.

Every function takes tables (DataFrames) and writes one PNG; axes carry units.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from missionsim import plugins
from missionsim.outputs import atomic_save_figure
from missionsim.report.canvas import colormap, new_figure

DPI = 110

def label(metric: str) -> str:
    """A metric's axis label with its unit, from its declaration
    (:func:`missionsim.plugins.metric`)."""
    return plugins.metric(metric).axis


def better(metric: str) -> str:
    """What a better value of ``metric`` is, in words: lower, higher or not ranked."""
    return plugins.metric(metric).better


def key_label(key: str) -> str:
    """A scenario key's axis label: the key with its label and unit where it declares them
    (:func:`missionsim.config.key_label`)."""
    from missionsim.config import key_label as scenario_key_label

    return scenario_key_label(key)


def _x_scale(ax, values: pd.Series) -> None:
    """A log x axis for positive values that span more than a factor 20."""
    v = pd.to_numeric(values, errors="coerce")
    if v.notna().all() and (v > 0).all() and v.max() > 20 * v.min():
        ax.set_xscale("log")


def _numeric(values: pd.Series) -> bool:
    return bool(pd.to_numeric(values, errors="coerce").notna().all())


def _facets(table: pd.DataFrame, facet_keys: Sequence[str]) -> list[tuple[str, pd.DataFrame]]:
    if not facet_keys:
        return [("", table)]
    out = []
    for key, part in table.groupby(list(facet_keys), sort=False):
        key = key if isinstance(key, tuple) else (key,)
        out.append((", ".join(f"{k} = {v}" for k, v in zip(facet_keys, key)), part))
    return out


def sweep_figure(summary: pd.DataFrame, metric: str, x: str, facet_keys: Sequence[str],
                 title: str, path: Path) -> Path:
    """``metric`` (mean and 95% interval) against the swept key ``x``, one line per case, one
    panel per value of the other swept keys.  ``summary`` is the per-group summary table (with
    ``<metric>_mean``, ``_ci95_low``, ``_ci95_high``, or ``success_rate`` and its interval)."""
    if metric == "success_rate":
        cols = ("success_rate", "success_ci95_low", "success_ci95_high")
    else:
        cols = (f"{metric}_mean", f"{metric}_ci95_low", f"{metric}_ci95_high")
    panels = _facets(summary, facet_keys)
    fig = new_figure((max(8.0, min(5.2 * len(panels), 16)), 4.6))
    axes = fig.subplots(1, len(panels), squeeze=False, sharey=True)
    colours = colormap("tab10")
    cases = list(dict.fromkeys(summary.case))
    numeric = _numeric(summary[x])
    for ax, (name, part) in zip(axes[0], panels):
        for i, case in enumerate(cases):
            rows = part[part.case == case]
            if rows.empty:
                continue
            xs = pd.to_numeric(rows[x]) if numeric else np.arange(len(rows))
            mean, lo, hi = (rows[c].to_numpy(dtype=float) for c in cols)
            ax.plot(xs, mean, "o-", color=colours(i % 10), lw=1.6, ms=4, label=case)
            ax.fill_between(xs, lo, hi, color=colours(i % 10), alpha=0.15, lw=0)
            if not numeric:
                ax.set_xticks(xs, rows[x].astype(str), fontsize=8)
        ax.set_xlabel(key_label(x))
        if numeric:
            _x_scale(ax, part[x])
        ax.set_title(name, fontsize=9)
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel(label(metric))
    axes[0][-1].legend(fontsize=8)
    over = " over the maps" if "maps" in summary and bool((summary.maps > 1).any()) else ""
    fig.suptitle(f"{title}: {label(metric)}\nagainst {x} (mean, 95% interval{over})",
                 fontsize=10)
    atomic_save_figure(fig, path)
    return path


def paired_figure(table: pd.DataFrame, metric: str, x: str | None, facet_keys: Sequence[str],
                  title: str, path: Path) -> Path:
    """Paired differences (case - baseline) of ``metric`` with their 95% intervals, the win
    rates and the median ratios baseline / case, from
    :func:`missionsim.report.paired.paired_differences`.  Without a sweep: one bar per case;
    with one: against ``x``, one line per case and value of the other swept keys."""
    t = table[table.metric == metric]
    baseline = t.baseline.iloc[0] if len(t) else "baseline"
    cases = list(dict.fromkeys(t.case))
    colours = colormap("tab10")
    fig = new_figure((16.0, 4.6))
    ax_d, ax_w, ax_r = fig.subplots(1, 3)
    if x is None:
        pos = np.arange(len(cases))
        means = np.abs(t.mean_diff.to_numpy(dtype=float))
        means = means[np.isfinite(means) & (means > 0)]
        if means.size > 1 and means.max() > 20 * means.min():  # cases far apart
            ax_d.set_yscale("symlog", linthresh=float(means.min()))
        for i, case in enumerate(cases):
            r = t[t.case == case].iloc[0]
            ax_d.bar(i, r.mean_diff, color=colours((i + 1) % 10), alpha=0.6)
            ax_d.errorbar(i, r.mean_diff, yerr=[[r.mean_diff - r.diff_ci95_low],
                                                [r.diff_ci95_high - r.mean_diff]],
                          color="black", capsize=5)
            ax_d.annotate(f"{r.mean_diff:.3g}\n[{r.diff_ci95_low:.3g}, {r.diff_ci95_high:.3g}]",
                          (i, r.diff_ci95_high if r.mean_diff >= 0 else r.diff_ci95_low),
                          xytext=(0, 6 if r.mean_diff >= 0 else -6), textcoords="offset points",
                          ha="center", va="bottom" if r.mean_diff >= 0 else "top", fontsize=7)
            ax_w.bar(i, r.win_rate, color=colours((i + 1) % 10), alpha=0.6)
            ax_w.errorbar(i, r.win_rate, yerr=[[max(0.0, r.win_rate - r.win_ci95_low)],
                                               [max(0.0, r.win_ci95_high - r.win_rate)]],
                          color="black", capsize=5)
            on = f" on {r.units} maps" if 1 < r.units < r.pairs else ""
            ax_w.annotate(f"{100 * r.win_rate:.0f}% of {r.pairs} pairs{on}"
                          + (f"\n({100 * r.tie_rate:.0f}% ties)" if r.tie_rate > 0 else ""),
                          (i, max(r.win_rate, r.win_ci95_high)), xytext=(0, 4),
                          textcoords="offset points", ha="center", va="bottom", fontsize=7)
            ax_r.bar(i, r.median_ratio, color=colours((i + 1) % 10), alpha=0.6)
            ax_r.annotate(f"{r.median_ratio:.3g}", (i, r.median_ratio), xytext=(0, 4),
                          textcoords="offset points", ha="center", va="bottom", fontsize=7)
        for ax in (ax_d, ax_w, ax_r):
            ax.set_xticks(pos, cases, fontsize=8)
            ax.margins(y=0.15)
    else:
        facets = _facets(t, facet_keys)
        for f, (name, part) in enumerate(facets):
            style = ["-", "--", ":", "-."][f % 4] if len(cases) > 1 else "-"
            for i, case in enumerate(cases):
                rows = part[part.case == case]
                if rows.empty:
                    continue
                xs = pd.to_numeric(rows[x])
                tag = (f"{case} {name}" if len(cases) > 1 else name or case).strip()
                c = colours((i + 1) % 10 if len(cases) > 1 else f % 10)
                ax_d.plot(xs, rows.mean_diff, "o" + style, color=c, ms=4, label=tag)
                ax_d.fill_between(xs, rows.diff_ci95_low, rows.diff_ci95_high, color=c,
                                  alpha=0.12, lw=0)
                ax_w.plot(xs, rows.win_rate, "o" + style, color=c, ms=4, label=tag)
                ax_w.fill_between(xs, rows.win_ci95_low, rows.win_ci95_high, color=c,
                                  alpha=0.12, lw=0)
                ax_r.plot(xs, rows.median_ratio, "o" + style, color=c, ms=4, label=tag)
        for ax in (ax_d, ax_w, ax_r):
            ax.set_xlabel(key_label(x))
            _x_scale(ax, t[x])
        ax_r.legend(fontsize=7)
    ax_d.axhline(0.0, color="0.3", lw=0.8)
    ax_w.axhline(0.5, color="0.3", lw=0.8, ls="--")
    ax_r.axhline(1.0, color="0.3", lw=0.8)
    direction = better(metric)
    ratio = "case / " + baseline if direction != "lower" else f"{baseline} / case"
    ax_r.set_ylabel(f"median of {ratio} [-]")
    ax_r.set_title(f"median ratio of {metric}, {ratio}"
                   + (" (above 1: the case is better)" if direction != "not ranked" else ""),
                   fontsize=9)
    symlog = x is None and ax_d.get_yscale() == "symlog"
    ax_d.set_ylabel(f"case - {baseline}: {label(metric)}"
                    + ("\n(symmetric log scale)" if symlog else ""))
    ax_w.set_ylabel(f"win rate: {direction} {metric} than {baseline} [fraction]"
                    if direction != "not ranked" else
                    f"win rate: none ({metric} declares no better direction)")
    ax_w.set_ylim(0, 1.12)
    over = " over the maps" if len(t) and bool((t.units < t.pairs).any()) else ""
    ax_d.set_title("paired mean difference, 95% interval" + over, fontsize=9)
    ax_w.set_title(f"fraction of pairs where the case is {direction}, 95% interval{over}"
                   if direction != "not ranked" else "no win rate: not ranked", fontsize=9)
    for ax in (ax_d, ax_w, ax_r):
        ax.grid(alpha=0.3)
    fig.suptitle(f"{title}: {metric} paired against {baseline} (same map and noise)",
                 fontsize=10)
    atomic_save_figure(fig, path)
    return path


def optimum_figure(runs: pd.DataFrame, group_keys: Sequence[str], title: str,
                   path: Path) -> Path:
    """The executed damage over the full-knowledge optimum (``damage_ratio``) per group."""
    ok = runs[(runs.status == "ok") & np.isfinite(runs.damage_ratio)]
    groups = list(ok.groupby(list(group_keys), sort=False))
    fig = new_figure((max(7.0, 0.55 * len(groups) + 3), 4.8))
    ax = fig.subplots()
    values = [g.damage_ratio.to_numpy() for _, g in groups]
    names = [" ".join(str(v) for v in (k if isinstance(k, tuple) else (k,))) for k, _ in groups]
    ax.boxplot(values, positions=range(len(values)), widths=0.55, showfliers=False)
    for i, v in enumerate(values):
        ax.scatter(i + np.random.default_rng(i).uniform(-0.18, 0.18, v.size), v, s=6,
                   alpha=0.5)
        ax.plot(i, v.mean(), "D", color="white", mec="black", ms=6, zorder=5)
    ax.axhline(1.0, color="0.3", lw=0.8)
    ax.set_xticks(range(len(names)), names, fontsize=7, rotation=30, ha="right")
    ax.set_xlabel(" / ".join(group_keys))
    ax.set_ylabel(label("damage_ratio"))
    ax.grid(axis="y", alpha=0.3)
    ax.set_title(f"{title}: executed damage over the full-knowledge optimum "
                 "(1 = optimal; boxes: quartiles, diamonds: means)", fontsize=10)
    atomic_save_figure(fig, path)
    return path
