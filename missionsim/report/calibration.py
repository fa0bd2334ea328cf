"""Calibration figures: how right the prognosis was (docs/design.md, "Calibration").

- a campaign: reliability diagrams of the PIT of the true end fault at the first, middle and
  last replan of every mission (the fraction of missions with PIT <= alpha against alpha, the
  diagonal and its binomial 95% band, the FVaR coverage at the nominal alpha), and the PIT
  histograms below them;
- a campaign whose missions ended at end of life: the alpha-lambda accuracy, the RUL coverage
  and the prognostic horizon of the predicted RUL per case;
- a mission: the PIT and the running coverage over its replans, the sharpness (predicted / true
  end fault), and for an end of life the predicted RUL in the alpha-lambda cone of the true one.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd
from scipy.stats import binom

from missionsim.campaign.intervals import map_units, proportion_ci
from missionsim.health.calibration import RUL_ALPHA, RUL_LAMBDA
from missionsim.outputs import atomic_save_figure
from missionsim.report.canvas import case_colours, figure_or_new
from missionsim.report.figures import group_labels

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure

#: The replans a campaign's figure shows: (summary suffix, title).
WHERE = [("first", "first replan"), ("mid", "middle replan"), ("last", "last replan")]
LEVELS = np.linspace(0.0, 1.0, 201)
BINS = np.linspace(0.0, 1.0, 11)


def has_calibration(runs: pd.DataFrame) -> bool:
    """Whether a runs table has PITs to draw (newer campaigns, with missions that ended at the
    goal)."""
    cols = [f"pit_{w}" for w, _ in WHERE]
    return all(c in runs for c in cols) and bool(runs[cols].notna().to_numpy().any())


def binomial_band(n: int, levels: np.ndarray = LEVELS) -> tuple[np.ndarray, np.ndarray]:
    """The central 95% range of the fraction of n uniform PITs at or below each level: where
    a calibrated prognosis's reliability curve falls (pointwise)."""
    return binom.ppf(0.025, n, levels) / n, binom.ppf(0.975, n, levels) / n


def reliability_band(ax, sizes: list[int]) -> list:
    """The binomial 95% band of the smallest case (when there is one) and the diagonal of a
    reliability panel; their handles, for the panel's legend."""
    keys: list = []
    if sizes:
        lo, hi = binomial_band(min(sizes))
        keys.append(ax.fill_between(LEVELS, lo, hi, color="0.6", alpha=0.3, lw=0,
                                    label=f"binomial 95% band (n = {min(sizes)})"))
    keys += ax.plot([0, 1], [0, 1], color="black", lw=1.0, ls="--", label="calibrated")
    return keys


def dress_panels(ax, hist, keys: list, risk: float, heading: str) -> None:
    """Axes, titles and legends of a reliability panel and the PIT histogram below it."""
    keys += ax.plot([], [], "o", color="0.5", mec="black",
                    label=f"FVaR{100 * risk:g} coverage (Wilson 95%, by map)")
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1.02)
    ax.set_xlabel("nominal level α [probability]")
    ax.set_ylabel("missions with PIT ≤ α [fraction]")
    ax.set_title(f"reliability at the {heading}", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(handles=keys, loc="lower right", fontsize=7)
    hist.axhline(1.0, color="black", lw=1.0, ls="--", label="uniform (calibrated)")
    hist.set_xlim(0, 1)
    hist.set_xlabel("PIT of the true end-of-mission fault [probability]")
    hist.set_ylabel("density [1 / probability]")
    hist.set_title(f"PIT histogram at the {heading} (10 bins)", fontsize=10)
    hist.grid(alpha=0.3)
    hist.legend(loc="upper center", fontsize=7)


def cases_legend(fig, cases: dict[str, Any]) -> None:
    """The cases' lines in one legend below the panels, four a row."""
    if cases:
        fig.legend(list(cases.values()), list(cases), loc="outside lower center",
                   ncol=min(4, len(cases)), fontsize=8, title="case (one line each)")


def draw_campaign_calibration(runs: pd.DataFrame, group_keys: list[str], title: str,
                              risk: float, fig: Any = None) -> Figure:
    """Reliability diagrams (top) and PIT histograms (bottom) at the first, middle and last
    replan, one line per case (and sweep point).  ``risk`` is the nominal alpha of FVaR_alpha
    (``prognosis.risk``), where each case's FVaR coverage is marked.  Returns the Figure."""
    ok = runs[runs.status == "ok"] if "status" in runs else runs
    labels, names = group_labels(ok, group_keys)
    colours = case_colours(len(names))
    rows = math.ceil(len(names) / 4)  # the cases' legend below the panels, four a row
    fig = figure_or_new(fig, (15.0, 9.0 + 0.22 * rows))
    axes = fig.subplots(2, 3)
    cases: dict[str, Any] = {}  # the cases' lines, for the figure's legend
    for j, (where, heading) in enumerate(WHERE):
        ax, hist = axes[0, j], axes[1, j]
        pits = [ok.loc[labels == n, f"pit_{where}"].to_numpy(dtype=float) for n in names]
        pits = [p[np.isfinite(p)] for p in pits]
        sizes = [p.size for p in pits if p.size]
        keys = reliability_band(ax, sizes)
        for name, p, c in zip(names, pits, colours):
            if not p.size:
                continue
            curve = (p[None, :] <= LEVELS[:, None]).mean(axis=1)
            label = f"{name.replace(chr(10), ' ')} ({p.size} missions)"
            (line,) = ax.plot(LEVELS, curve, color=c, lw=1.6, label=label)
            cases.setdefault(label, line)
            hist.hist(p, bins=BINS, density=True, histtype="step", color=c, lw=1.6)
        for name, c in zip(names, colours):
            flags, units = _with_units(ok[labels == name], f"covered_{where}")
            if flags.size:
                share = float(flags.mean())
                low, high = proportion_ci(flags > 0.5, units)
                ax.errorbar(risk, share, yerr=[[share - low], [high - share]], fmt="o",
                            color=c, mec="black", capsize=4, ms=6, zorder=5)
        dress_panels(ax, hist, keys, risk, heading)
    cases_legend(fig, cases)
    fig.suptitle(f"{title}: calibration of the predicted end-of-mission fault (PIT: F(true end "
                 "fault); missions that reached the goal)", fontsize=11)
    return fig


def _with_units(group: pd.DataFrame, column: str) -> tuple[np.ndarray, np.ndarray | None]:
    """The finite values of a 0/1 ``column`` and the map of each (None: one map), so that
    their interval has the map as the unit (:func:`~missionsim.campaign.intervals.proportion_ci`)."""
    values = group[column].to_numpy(dtype=float)
    keep = np.isfinite(values)
    units = map_units(group)
    return values[keep], None if units is None else units[keep]


def campaign_calibration(runs: pd.DataFrame, group_keys: list[str], title: str, risk: float,
                         path: Path) -> Path:
    """Draw :func:`draw_campaign_calibration` into the PNG file ``path``."""
    fig = draw_campaign_calibration(runs, group_keys, title, risk)
    atomic_save_figure(fig, path)
    return path


def has_rul_calibration(runs: pd.DataFrame) -> bool:
    """Whether a runs table has missions that ended at end of life with RUL metrics."""
    return "rul_coverage" in runs and bool(runs["rul_coverage"].notna().any())


def draw_rul_calibration(runs: pd.DataFrame, group_keys: list[str], title: str,
                         fig: Any = None) -> Figure:
    """Where the RUL constraint bound (missions that ended at end of life), per case: the
    share meeting the alpha-lambda accuracy (Wilson 95%), the share of replans whose true RUL
    was at or after the predicted one, and the prognostic horizon.  Returns the Figure."""
    ok = runs[runs.status == "ok"] if "status" in runs else runs
    labels, names = group_labels(ok, group_keys)
    colours = case_colours(len(names))
    fig = figure_or_new(fig, (max(14.0, 1.2 * len(names)), 5.0))
    ax_al, ax_cov, ax_ph = fig.subplots(1, 3)
    rng = np.random.default_rng(0)
    for i, (name, c) in enumerate(zip(names, colours)):
        group = ok[labels == name]
        met, units = _with_units(group, "rul_alpha_lambda")
        if met.size:
            share = float(met.mean())
            low, high = proportion_ci(met > 0.5, units)
            ax_al.bar(i, share, width=0.6, color=(*c[:3], 0.6), ec=c)
            ax_al.errorbar(i, share, yerr=[[share - low], [high - share]], color="black",
                           capsize=5)
            ax_al.text(i, min(share + 0.06, 1.0), f"{int(met.sum())}/{met.size}", ha="center",
                       fontsize=8)
        for ax, column in ((ax_cov, "rul_coverage"), (ax_ph, "rul_horizon")):
            v = group[column].to_numpy(dtype=float)
            v = v[np.isfinite(v)]
            ax.scatter(i + rng.uniform(-0.18, 0.18, v.size), v, s=10, color=c, alpha=0.6, lw=0)
            if v.size:
                ax.plot([i - 0.3, i + 0.3], [np.median(v)] * 2, color="black", lw=1.5)
    dress_rul_panels(ax_al, ax_cov, ax_ph, names, "median")
    n_eol = int(ok["rul_coverage"].notna().sum())
    fig.suptitle(f"{title}: the predicted RUL where the constraint bound ({n_eol} missions "
                 "ended at end of life)", fontsize=11)
    return fig


def dress_rul_panels(ax_al, ax_cov, ax_ph, names: list[str], median: str) -> None:
    """Ticks, labels, limits and titles of the RUL panels (α-λ accuracy, coverage, prognostic
    horizon) over the cases ``names``; ``median`` says what the coverage's bar is."""
    ticks = [n.replace("\n", " ") for n in names]
    for ax in (ax_al, ax_cov, ax_ph):
        ax.set_xticks(range(len(names)), ticks, fontsize=8, rotation=30 if len(names) > 4 else 0,
                      ha="right" if len(names) > 4 else "center")
        ax.set_xlabel("case")
        ax.grid(axis="y", alpha=0.3)
    ax_al.set_ylim(0, 1.08)
    ax_al.set_ylabel("missions meeting α-λ accuracy [fraction]")
    ax_al.set_title(f"α-λ accuracy (α = {RUL_ALPHA:g}, λ = {RUL_LAMBDA:g}), Wilson 95% by map",
                    fontsize=10)
    ax_cov.set_ylim(-0.03, 1.03)
    ax_cov.set_ylabel("replans with true RUL ≥ predicted [fraction]")
    ax_cov.set_title(f"RUL coverage per mission (bar: {median})", fontsize=10)
    ax_ph.set_ylim(bottom=0.0)
    ax_ph.set_ylabel("prognostic horizon [s]")
    ax_ph.set_title(f"prognostic horizon (within ±{RUL_ALPHA:g} of the true RUL)",
                    fontsize=10)


def rul_calibration(runs: pd.DataFrame, group_keys: list[str], title: str, path: Path) -> Path:
    """Draw :func:`draw_rul_calibration` into the PNG file ``path``."""
    fig = draw_rul_calibration(runs, group_keys, title)
    atomic_save_figure(fig, path)
    return path


def mission_has_calibration(plans: pd.DataFrame) -> bool:
    """Whether a mission's plans have calibration to draw (a PIT, a covered flag or a true
    RUL somewhere)."""
    cols = [c for c in ("pit", "covered", "rul_true") if c in plans]
    return bool(cols) and bool(plans[cols].notna().to_numpy().any())


def draw_mission_calibration(summary: dict, plans: pd.DataFrame,
                             fig: Any = None) -> Figure:
    """The calibration of one mission over its replans: PIT and running coverage, sharpness,
    and (end of life) the predicted RUL against the true one.  Returns the Figure."""
    risk = float(summary["config"]["prognosis"]["risk"])
    truth = float(summary["fault_eom_true"])
    eol = bool("rul_true" in plans and plans.rul_true.notna().any())
    sharp = summary["outcome"] == "goal_reached" and truth > 0
    n = 1 + int(sharp) + int(eol)
    fig = figure_or_new(fig, (9.0, 1.0 + 3.0 * n))
    axes = fig.subplots(n, 1, sharex=True, squeeze=False)
    axes = axes[:, 0]
    t = plans.t.to_numpy(dtype=float)
    covered = plans.covered.to_numpy(dtype=float)
    p = plans.pit.to_numpy(dtype=float)
    ax = axes[0]
    has_pit = np.isfinite(p)
    hit, miss = has_pit & (covered == 1.0), has_pit & (covered == 0.0)
    ax.plot(t[hit], p[hit], "o", color="#2ca02c", ms=5, label=f"PIT, FVaR{100 * risk:g} covered")
    ax.plot(t[miss], p[miss], "o", mfc="none", mec="#d62728", ms=5, label="PIT, not covered")
    ax.axhline(risk, color="black", lw=1.0, ls="--", label=f"nominal α = {risk:g}")
    known = np.isfinite(covered)
    if known.any():
        running = np.cumsum(np.where(known, covered, 0.0)) / np.maximum(np.cumsum(known), 1)
        running[np.cumsum(known) == 0] = np.nan
        ax.plot(t, running, "-", color="#1f77b4", lw=1.4, drawstyle="steps-post",
                label="share of replans covered so far")
    unknown = ~has_pit & (covered == 0.0)  # an end of life: not covered, the PIT unknown
    if unknown.any():
        ax.plot(t[unknown], np.zeros(unknown.sum()), "x", color="#d62728", ms=6,
                label="not covered (end of life before the goal; PIT unknown)")
    ax.set_ylim(-0.03, 1.03)
    ax.set_ylabel("PIT / share covered [probability]")
    ax.set_title("where the true end-of-mission fault fell in each replan's prediction",
                 fontsize=10)
    ax.legend(loc="best", fontsize=7)

    if sharp:
        ax = axes[1]
        ax.plot(t, plans.plan_fvar / truth, "^-", color="#1f77b4", ms=4, lw=1.0,
                label=f"predicted FVaR{100 * risk:g} / true end fault")
        if "plan_fault_mean" in plans:
            ax.plot(t, plans.plan_fault_mean / truth, "o-", color="#9467bd", ms=3, lw=1.0,
                    label="predicted mean / true end fault")
        ax.axhline(1.0, color="black", lw=1.0, ls="--", label="= truth (FVaR above: covered)")
        ax.set_yscale("log")
        ax.legend(loc="best", fontsize=7)
        ax.set_ylabel("predicted / true end fault [ratio] (log scale)")
        ax.set_title("sharpness of the prediction", fontsize=10)

    if eol:
        ax = axes[-1]
        rul_true = plans.rul_true.to_numpy(dtype=float)
        rul = plans.plan_rul.to_numpy(dtype=float)
        censored = plans.plan_rul_censored.to_numpy(dtype=bool)
        ax.plot(t, rul_true, color="#d62728", lw=1.2, label="true RUL (end of life − t)")
        ax.fill_between(t, (1 - RUL_ALPHA) * rul_true, (1 + RUL_ALPHA) * rul_true,
                        color="#d62728", alpha=0.15, lw=0, label=f"±{RUL_ALPHA:g} of the truth")
        ax.plot(t[~censored], rul[~censored], "o", color="#1f77b4", ms=4,
                label="predicted RUL (plan_rul)")
        ax.plot(t[censored], rul[censored], "o", mfc="none", mec="#1f77b4", ms=4,
                label="censored at the plan's end (a lower bound)")
        t_lambda = t[0] + RUL_LAMBDA * rul_true[0]  # t_first + lambda (t_eol - t_first)
        met = {1.0: "met", 0.0: "not met"}.get(float(summary.get("rul_alpha_lambda", "nan")),
                                                "undefined")
        ax.axvline(t_lambda, color="black", lw=1.0, ls=":",
                   label=f"t_λ (λ = {RUL_LAMBDA:g}): α-λ accuracy {met}")
        ax.set_ylim(bottom=0.0)
        ax.set_ylabel("RUL [s]")
        ax.set_title(f"predicted RUL in the α-λ cone (prognostic horizon "
                     f"{summary.get('rul_horizon', float('nan')):.1f} s)", fontsize=10)
        ax.legend(loc="upper right", fontsize=7)
    axes[-1].set_xlabel("time of the replan [s]")
    for a in axes:
        a.grid(alpha=0.3)
    fig.suptitle(f"{summary['name']} (seed {summary['seed']}): calibration, "
                 f"{summary['outcome']}", fontsize=11)
    return fig


def mission_calibration_figure(summary: dict, plans: pd.DataFrame, path: Path) -> Path:
    """Draw :func:`draw_mission_calibration` into the PNG file ``path``."""
    fig = draw_mission_calibration(summary, plans)
    atomic_save_figure(fig, path)
    return path
