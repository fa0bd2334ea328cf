"""The prognosis view of a mission: what the planner predicted at each replan against what happened.

Drawn the way ProgPy draws its predictions, against the time each prediction was made:

- top: at every replan, the predicted fault at the end of the mission along the chosen plan -
  its mean and the band up to FVaR_alpha, the value the planner constrains - next to the true
  fault trajectory, the true fault at the end and the critical fault;
- bottom: the predicted RUL_alpha at every replan (hollow where censored at the plan's horizon,
  so the true RUL is at least that), against the true RUL (end of life minus t, when the true
  fault reached the critical fault) or the time the mission still had to run.

Reads plans.parquet's ``plan_fault_mean``/``plan_fault_var`` where present; older folders have
only ``plan_fvar``, and the view then draws the FVaR alone.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from missionsim.outputs import atomic_save_figure
from missionsim.report.canvas import axes_or_new, figure_or_new

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

PREDICTED = "#1f77b4"
TRUTH = "#d62728"
CRITICAL = "#000000"
#: Below this share of the fault axis's span the band (mean to FVaR) is drawn as a panel of
#: its own too: thinner, it would not show.
THIN = 0.03


def prognosis_figure(summary: dict, steps: pd.DataFrame, plans: pd.DataFrame,
                     path: Path) -> Path:
    """Draw :func:`draw_prognosis` into the PNG file ``path``."""
    fig = draw_prognosis(summary, steps, plans)
    atomic_save_figure(fig, path)
    return path


def true_rul(summary: dict, t: np.ndarray) -> tuple[np.ndarray, str]:
    """The true remaining life at the replan times ``t`` and what it is: the time to the end of
    life when the mission ended there, else the time the mission still ran (a lower bound)."""
    end = float(summary["mission_time"])
    if summary["outcome"] == "end_of_life":
        return end - t, "true RUL (end of life − t)"
    return end - t, "mission time left (true RUL is longer)"


def legend_outside(ax: Axes, **kw: Any) -> None:
    """The legend beside the axes (never over the data), listing only what the axes drew:
    an artist without data (a marker for replans that never happened) has no entry."""
    handles, labels = [], []
    for h, label in zip(*ax.get_legend_handles_labels()):
        if hasattr(h, "get_xdata") and len(np.atleast_1d(h.get_xdata())) == 0:
            continue
        if hasattr(h, "get_paths") and not any(len(p.vertices) for p in h.get_paths()):
            continue
        handles.append(h)
        labels.append(label)
    ax.legend(handles, labels, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0,
              fontsize=8, frameon=False, **kw)


def _fault_limits(summary: dict, steps: pd.DataFrame,
                  plans: pd.DataFrame) -> tuple[float, float, bool]:
    """The fault panel's y range and whether the critical fault is within it (it is not when
    far above everything else: it would squash the predictions)."""
    critical = float(summary["config"]["fault"]["critical"])
    fvar = plans.plan_fvar.to_numpy(dtype=float)
    top = float(np.nanmax(np.r_[fvar, steps.fault_true.to_numpy(dtype=float), 0.0]))
    shown = top > 0.5 * critical
    bottom = min(0.0, float(np.nanmin(steps.fault_true, initial=0.0)))
    return bottom, (max(top, critical) * 1.08 if shown else top * 1.15 + 1e-9), shown


def band_is_thin(summary: dict, steps: pd.DataFrame, plans: pd.DataFrame) -> bool:
    """Whether the predicted band (mean to FVaR) is, at its median, thinner than :data:`THIN`
    of the fault panel's span."""
    if "plan_fault_mean" not in plans or not plans.plan_fault_mean.notna().any():
        return False
    width = (plans.plan_fvar - plans.plan_fault_mean).to_numpy(dtype=float)
    low, high, _ = _fault_limits(summary, steps, plans)
    return bool(np.nanmedian(width) < THIN * (high - low))


def draw_prognosis(summary: dict, steps: pd.DataFrame, plans: pd.DataFrame,
                   fig: Any = None) -> Figure:
    """Predicted end-of-mission fault and RUL at every replan against the truth, and, when the
    band from the mean to FVaR is too thin to see beside the truth (:data:`THIN`), its width
    per replan in a panel of its own.  Draws into ``fig`` or a new figure; returns it."""
    thin = band_is_thin(summary, steps, plans)
    fig = figure_or_new(fig, (10.5, 9.6 if thin else 7.4))
    axes = fig.subplots(3 if thin else 2, 1, sharex=True,
                        height_ratios=[1.0, 0.55, 1.0] if thin else None)
    plot_predicted_fault(summary, steps, plans, ax=axes[0])
    if thin:
        plot_band_width(summary, plans, ax=axes[1])
    plot_predicted_rul(summary, plans, ax=axes[-1])
    for ax in axes[:-1]:
        ax.set_xlabel("")
    fig.suptitle(f"{summary['name']} (seed {summary['seed']}): prognosis against the truth, "
                 f"{summary['outcome']}", fontsize=11)
    return fig


def plot_predicted_fault(summary: dict, steps: pd.DataFrame, plans: pd.DataFrame,
                         ax: Axes | None = None, **style: Any) -> Axes:
    """At every replan the predicted fault at the end of the mission (mean, band up to FVaR)
    beside the true fault and the critical fault.  ``style`` goes to the FVaR markers."""
    ax = axes_or_new(ax, (9.0, 4.0))
    cfg = summary["config"]
    critical = float(cfg["fault"]["critical"])
    alpha = float(cfg["prognosis"]["risk"])
    t = plans.t.to_numpy(dtype=float)
    fvar = plans.plan_fvar.to_numpy(dtype=float)
    has_mean = "plan_fault_mean" in plans and plans.plan_fault_mean.notna().any()

    ax.plot(steps.t, steps.fault_true, color=TRUTH, lw=1.0, ls="--", label="true fault")
    ax.axhline(float(summary["fault_eom_true"]), color=TRUTH, lw=0.8, ls=":",
               label=f"true fault at the end ({summary['fault_eom_true']:.6g})")
    if has_mean:
        mean = plans.plan_fault_mean.to_numpy(dtype=float)
        ax.fill_between(t, mean, fvar, step="post", color=PREDICTED, alpha=0.2, lw=0,
                        label=f"predicted band: mean to FVaR{alpha * 100:g}")
        ax.vlines(t, mean, fvar, color=PREDICTED, lw=1.0, alpha=0.6)
        ax.plot(t, mean, "o-", color=PREDICTED, ms=3, lw=1.0, drawstyle="steps-post",
                label="predicted mean at the end of the mission")
    ax.plot(t, fvar, "^", **{"color": PREDICTED, "ms": 4,
                             "label": f"predicted FVaR{alpha * 100:g} at the end of the mission",
                             **style})
    bottom, top, shown = _fault_limits(summary, steps, plans)
    if shown:
        ax.axhline(critical, color=CRITICAL, lw=1.2, label=f"critical fault ({critical:g})")
    infeasible = plans["mode"] != "feasible" if "mode" in plans else np.zeros(len(t), bool)
    ax.plot(t[infeasible], fvar[infeasible], "x", color=CRITICAL, ms=6,
            label="replan with no feasible plan")
    ax.set_ylim(bottom, top)
    if not shown:  # say where it is
        ax.set_title(f"predicted fault at the end of the mission, per replan (critical "
                     f"{critical:g} is off the top)", fontsize=10)
    else:
        ax.set_title("predicted fault at the end of the mission, per replan", fontsize=10)
    ax.set_ylabel("fault [fault units]")
    ax.set_xlabel("time of the replan [s]")
    ax.grid(alpha=0.3)
    legend_outside(ax)
    return ax


def plot_band_width(summary: dict, plans: pd.DataFrame, ax: Axes | None = None,
                    **style: Any) -> Axes:
    """The width of the predicted band, FVaR - mean, at every replan, on its own scale (the
    band is too thin to see beside the truth when the variance is small).  ``style`` goes to
    its line."""
    ax = axes_or_new(ax, (9.0, 3.0))
    alpha = float(summary["config"]["prognosis"]["risk"])
    t = plans.t.to_numpy(dtype=float)
    width = (plans.plan_fvar - plans.plan_fault_mean).to_numpy(dtype=float)
    ax.plot(t, width, "o-", **{"color": PREDICTED, "ms": 3, "lw": 1.0,
                              "drawstyle": "steps-post",
                              "label": f"FVaR{alpha * 100:g} − mean", **style})
    ax.set_ylim(bottom=0.0)
    ax.set_ylabel("band width [fault units]")
    ax.set_xlabel("time of the replan [s]")
    ax.set_title("width of the predicted band (too thin to see above, at its own scale)",
                 fontsize=10)
    ax.grid(alpha=0.3)
    legend_outside(ax)
    return ax


def plot_predicted_rul(summary: dict, plans: pd.DataFrame, ax: Axes | None = None,
                       **style: Any) -> Axes:
    """The predicted RUL_alpha at every replan (hollow where censored) against the true RUL or
    the mission time left.  ``style`` goes to the predicted markers."""
    ax = axes_or_new(ax, (9.0, 4.0))
    alpha = float(summary["config"]["prognosis"]["risk"])
    t = plans.t.to_numpy(dtype=float)
    rul = plans.plan_rul.to_numpy(dtype=float)
    censored = plans.plan_rul_censored.to_numpy(dtype=bool)
    truth, what = true_rul(summary, t)
    ax.plot(t, truth, color=TRUTH, lw=1.0, ls="--", label=what)
    marker = {"color": PREDICTED, "ms": 4, **style}
    ax.plot(t[~censored], rul[~censored], "o", **marker,
            label=f"predicted RUL{alpha * 100:g} (α-quantile reaches critical)")
    ax.plot(t[censored], rul[censored], "o", mfc="none", mec=marker["color"], ms=marker["ms"],
            label="censored at the plan's end: RUL at least this")
    ax.set_ylim(bottom=0.0)
    ax.set_xlabel("time of the replan [s]")
    ax.set_ylabel("RUL [s]")
    ax.set_title("predicted remaining useful life, per replan", fontsize=10)
    ax.grid(alpha=0.3)
    legend_outside(ax)
    return ax
