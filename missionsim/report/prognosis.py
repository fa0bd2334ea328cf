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
from typing import TYPE_CHECKING

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from missionsim.outputs import atomic_save_figure  # noqa: E402
from missionsim.report.figures import DPI  # noqa: E402

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure

PREDICTED = "#1f77b4"
TRUTH = "#d62728"
CRITICAL = "#000000"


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


def draw_prognosis(summary: dict, steps: pd.DataFrame, plans: pd.DataFrame) -> Figure:
    """Predicted end-of-mission fault and RUL at every replan against the truth.  Returns the
    Figure."""
    cfg = summary["config"]
    critical = float(cfg["fault"]["critical"])
    alpha = float(cfg["prognosis"]["risk"])
    fig, (ax_f, ax_r) = plt.subplots(2, 1, figsize=(9.0, 7.0), dpi=DPI, sharex=True,
                                     layout="constrained")
    t = plans.t.to_numpy(dtype=float)
    fvar = plans.plan_fvar.to_numpy(dtype=float)
    has_mean = "plan_fault_mean" in plans and plans.plan_fault_mean.notna().any()

    ax_f.plot(steps.t, steps.fault_true, color=TRUTH, lw=1.0, ls="--", label="true fault")
    ax_f.axhline(float(summary["fault_eom_true"]), color=TRUTH, lw=0.8, ls=":",
                 label=f"true fault at the end ({summary['fault_eom_true']:.1f})")
    if has_mean:
        mean = plans.plan_fault_mean.to_numpy(dtype=float)
        ax_f.fill_between(t, mean, fvar, step="post", color=PREDICTED, alpha=0.2, lw=0,
                          label=f"predicted band: mean to FVaR{alpha * 100:g}")
        ax_f.plot(t, mean, "o-", color=PREDICTED, ms=3, lw=1.0, drawstyle="steps-post",
                  label="predicted mean at the end of the mission")
    ax_f.plot(t, fvar, "^", color=PREDICTED, ms=4,
              label=f"predicted FVaR{alpha * 100:g} at the end of the mission")
    top = np.nanmax(np.r_[fvar, steps.fault_true.to_numpy(dtype=float), 0.0])
    shown = top > 0.5 * critical  # else the critical line would squash the predictions
    if shown:
        ax_f.axhline(critical, color=CRITICAL, lw=1.2, label=f"critical fault ({critical:g})")
    infeasible = plans["mode"] != "feasible" if "mode" in plans else np.zeros(len(t), bool)
    if np.any(infeasible):
        ax_f.plot(t[infeasible], fvar[infeasible], "x", color=CRITICAL, ms=6,
                  label="replan with no feasible plan")
    ax_f.set_ylim(bottom=min(0.0, float(np.nanmin(steps.fault_true, initial=0.0))),
                  top=max(top, critical) * 1.08 if shown else top * 1.15 + 1e-9)
    if not shown:  # say where it is
        ax_f.set_title(f"predicted fault at the end of the mission, per replan (critical "
                       f"{critical:g} is off the top)", fontsize=10)
    else:
        ax_f.set_title("predicted fault at the end of the mission, per replan", fontsize=10)
    ax_f.set_ylabel("fault [fault units]")
    ax_f.legend(loc="upper left", fontsize=8)

    rul = plans.plan_rul.to_numpy(dtype=float)
    censored = plans.plan_rul_censored.to_numpy(dtype=bool)
    truth, what = true_rul(summary, t)
    ax_r.plot(t, truth, color=TRUTH, lw=1.0, ls="--", label=what)
    ax_r.plot(t[~censored], rul[~censored], "o", color=PREDICTED, ms=4,
              label=f"predicted RUL{alpha * 100:g} (α-quantile reaches critical)")
    ax_r.plot(t[censored], rul[censored], "o", mfc="none", mec=PREDICTED, ms=4,
              label="censored at the plan's end: RUL at least this")
    ax_r.set_ylim(bottom=0.0)
    ax_r.set_xlabel("time of the replan [s]")
    ax_r.set_ylabel("RUL [s]")
    ax_r.set_title("predicted remaining useful life, per replan", fontsize=10)
    ax_r.legend(loc="upper right", fontsize=8)
    for ax in (ax_f, ax_r):
        ax.grid(alpha=0.3)
    fig.suptitle(f"{summary['name']} (seed {summary['seed']}): prognosis against the truth, "
                 f"{summary['outcome']}", fontsize=11)
    return fig
