"""Study (f), planning under a wrong model: coverage of the predicted FVaR95, end fault and
success rate, plain EKF against the adaptive EKF (scenarios/studies/mismatch.toml).

A campaign keeps each run's summary, not its plans, so this script runs the campaign's missions
through the Python API (:func:`missionsim.run_mission`) and reads every mission's
``result.plans``.  For each mission it takes the FVaR95 predicted for the chosen plan at the first
replan and at the middle one (replan number n // 2 of n) and asks whether the true end fault
(``fault_eom_true``) is at or below it.  Missions with the unreachable critical fault (1e6) give
the coverage and the end fault; those with the binding one give the success rate (the share that
reaches the goal) and ``accomplished``.  Intervals have the map as the unit of replication
(missionsim.campaign.intervals): Wilson's at the effective size for a share, cluster-robust t
for a mean.

    python scenarios/studies/mismatch.py                # the campaign's maps (seed 1616)
    python scenarios/studies/mismatch.py --seed 2011    # other maps: scenarios/mc.toml's
    python scenarios/studies/mismatch.py --seed 2011 --replications 20 \
        --adaptive prognosis.p1_log_sd=0.35

``--seed`` draws the maps and noise from another master seed (the adaptive prior was tuned on
scenarios/mc.toml's, seed 2011); ``--set`` overrides the base scenario as ``missionsim campaign
--set`` does, ``--adaptive`` the adaptive case; ``--csv`` keeps the per-mission rows, ``--rows``
reads them back instead of running the missions, ``--figure`` draws the coverage
(docs/img/results/mismatch_coverage.png).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

import numpy as np
import pandas as pd

import missionsim
from missionsim.campaign.intervals import mean_ci, proportion_ci
from missionsim.campaign.spec import build_scenario, campaign_from_mapping
from missionsim.config import toml_value
from missionsim.outputs import _atomic, atomic_write_text

HERE = Path(__file__).resolve().parent
CAMPAIGN = HERE / "mismatch.toml"
#: the critical fault out of reach (coverage, end fault) in the campaign's sweep
FREE = 1e6


def campaign(seed: int | None = None, replications: int | None = None,
             overrides: dict | None = None, adaptive: dict | None = None):
    """The study's campaign, with another master seed or fewer replications if asked, the base
    scenario ``overrides`` and keys of the adaptive case (``{"prognosis.p1_log_sd": 1.0}``)."""
    data = tomllib.loads(CAMPAIGN.read_text())
    for case in data["case"]:
        if case["name"] == "adaptive":
            case.update(adaptive or {})
    if seed is not None:
        data["seed"] = seed
    if replications is not None:
        data["replications"] = replications
        data["maps"] = min(data["maps"], replications)
    return campaign_from_mapping(data, CAMPAIGN, overrides)


def mission_rows(camp, log=print) -> pd.DataFrame:
    """One row per mission: its case, weights (s1: time only, s3: prognosis only), truth p1,
    critical fault, map, outcome, true end fault, and the FVaR95 of the first and middle
    replans."""
    rows = []
    t0 = time.perf_counter()
    for i, spec in enumerate(camp.runs):
        result = missionsim.run_mission(build_scenario(camp.base, spec))
        s, plans = result.summary, result.plans
        fvar = plans.plan_fvar.to_numpy()
        weights = "s1" if spec.overrides["cost.w_time"] == 1.0 else "s3"
        rows.append({"case": spec.case, "weights": weights,
                     "truth_p1": spec.overrides["truth.fault.p1"],
                     "critical": spec.overrides["fault.critical"],
                     "map": spec.replication % (camp.maps or camp.replications),
                     "outcome": s["outcome"], "accomplished": s["accomplished"],
                     "mission_time": s["mission_time"],
                     "fault_eom_true": s["fault_eom_true"], "replans": len(fvar),
                     "fvar_first": fvar[0], "fvar_mid": fvar[len(fvar) // 2]})
        if log and (i + 1) % 200 == 0:
            log(f"  {i + 1}/{len(camp.runs)} missions, {time.perf_counter() - t0:.0f} s")
    return pd.DataFrame(rows)


def by_map(values: pd.Series, maps: pd.Series) -> tuple[float, float, float]:
    """The mean and its 95% interval with the map as the unit
    (:mod:`missionsim.campaign.intervals`: cluster-robust t for a mean)."""
    ci = mean_ci(values.to_numpy(dtype=float), maps.to_numpy())
    return ci.mean, ci.low, ci.high


def share_by_map(hits: pd.Series, maps: pd.Series) -> tuple[float, float, float]:
    """The share of true ``hits`` and its 95% interval with the map as the unit (Wilson's at
    the effective size: never a point, never outside [0, 1])."""
    h = hits.to_numpy(dtype=bool)
    low, high = proportion_ci(h, maps.to_numpy())
    return float(h.mean()), low, high


def study_table(rows: pd.DataFrame, p1: float) -> pd.DataFrame:
    """Per (weights, truth p1 / planner's p1, case): coverage at the first and middle replans, the
    median FVaR95 / true end fault at the middle replan and the mean end fault (critical out of
    reach); success rate, mean accomplished and mean mission time (binding critical)."""
    out = []
    for (weights, truth, case), group in rows.groupby(["weights", "truth_p1", "case"]):
        free = group[group.critical == FREE]
        tight = group[group.critical != FREE]
        entry = {"weights": weights, "truth p1 / p1": truth / p1, "prognosis": case,
                 "missions": len(free)}
        for when in ("first", "mid"):
            entry[f"coverage {when}"] = share_by_map(
                free.fault_eom_true <= free[f"fvar_{when}"], free["map"])
        entry["median FVaR/true (mid)"] = float((free.fvar_mid / free.fault_eom_true).median())
        entry["end fault"] = by_map(free.fault_eom_true, free["map"])
        if len(tight):
            entry["critical"] = float(tight.critical.iloc[0])
            entry["success"] = share_by_map(tight.outcome == "goal_reached", tight["map"])
            entry["accomplished"] = by_map(tight.accomplished, tight["map"])
            entry["time [s]"] = by_map(tight.mission_time, tight["map"])
        out.append(entry)
    order = {"ekf": 0, "adaptive": 1}
    table = pd.DataFrame(out)
    return table.sort_values(["weights", "truth p1 / p1", "prognosis"],
                             key=lambda c: c.map(order) if c.name == "prognosis" else c
                             ).reset_index(drop=True)


def markdown(table: pd.DataFrame) -> str:
    """The table as Markdown: shares in percent, means with their +- over the maps."""
    def cell(v, pct=False):
        if isinstance(v, tuple):
            m, lo, hi = v
            return (f"{100 * m:.0f} % [{100 * lo:.0f}, {100 * hi:.0f}]" if pct
                    else f"{m:.0f} [{lo:.0f}, {hi:.0f}]")
        if isinstance(v, float):
            return f"{v:.2g}"
        return str(v)

    pct = {"coverage first", "coverage mid", "success"}
    cols = [c for c in table.columns if c != "critical"]
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for _, r in table.iterrows():
        lines.append("| " + " | ".join(cell(r[c], c in pct) if c != "accomplished"
                                       else (f"{r[c][0]:.2f} [{r[c][1]:.2f}, {r[c][2]:.2f}]"
                                             if isinstance(r[c], tuple) else "")
                                       for c in cols) + " |")
    return "\n".join(lines)


def coverage_figure(table: pd.DataFrame):
    """Coverage of the FVaR95 at the first (dashed) and middle (solid) replans against the
    truth's p1, one panel per weight set: a matplotlib Figure (not pyplot's)."""
    from matplotlib.figure import Figure

    weights = sorted(table.weights.unique())
    fig = Figure(figsize=(4.2 * len(weights), 3.4), dpi=110, layout="constrained")
    axes = fig.subplots(1, len(weights), sharey=True, squeeze=False)[0]
    for ax, w in zip(axes, weights):
        for case, colour in (("ekf", "tab:blue"), ("adaptive", "tab:orange")):
            part = table[(table.weights == w) & (table.prognosis == case)]
            x = part["truth p1 / p1"].to_numpy()
            for when, style in (("mid", "-"), ("first", "--")):
                m, lo, hi = (np.array([v[k] for v in part[f"coverage {when}"]]) * 100
                             for k in range(3))
                ax.errorbar(x, m, yerr=[m - lo, hi - m], fmt="o" + style, color=colour, capsize=3,
                            label=f"{case}, {'middle' if when == 'mid' else 'first'} replan")
        ax.axhline(95, color="grey", lw=0.8, ls=":")
        ax.set_xscale("log")
        ax.set_xticks([0.5, 1, 2, 3], labels=["0.5", "1", "2", "3"])
        ax.set_xticks([], minor=True)
        ax.set_title(f"{w} weights")
        ax.set_xlabel("truth's p1 / planner's p1 [-]")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("true end fault <= FVaR95 [% of missions]")
    axes[0].set_ylim(-5, 105)
    axes[-1].legend(fontsize=7, loc="lower left")
    return fig


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seed", type=int, help="another master seed (other maps and noise)")
    parser.add_argument("--replications", type=int, help="fewer missions per cell")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="override the base scenario (as missionsim campaign --set)")
    parser.add_argument("--adaptive", action="append", default=[], metavar="KEY=VALUE",
                        help="set a key of the adaptive case (prognosis.p1_log_sd=1.0)")
    parser.add_argument("--csv", type=Path, help="write the per-mission rows here")
    parser.add_argument("--rows", type=Path, help="read the per-mission rows of an earlier "
                        "--csv instead of running the missions")
    parser.add_argument("--figure", type=Path, help="draw the coverage into this PNG file")
    args = parser.parse_args(argv)

    def assignments(items: list[str]) -> dict:
        return {k: toml_value(v) for k, _, v in (item.partition("=") for item in items)}

    camp = campaign(args.seed, args.replications, assignments(args.set) or None,
                    assignments(args.adaptive))
    print(f"{camp.name}: {len(camp.runs)} missions, master seed {camp.seed}, "
          f"{camp.maps} maps")
    rows = pd.read_csv(args.rows) if args.rows else mission_rows(camp)
    if args.csv:
        atomic_write_text(args.csv, rows.to_csv(index=False))
    table = study_table(rows, camp.base.fault.p1)
    if args.figure:
        fig = coverage_figure(table)
        _atomic(args.figure, lambda tmp: fig.savefig(tmp, format="png"))
    critical = table["critical"].dropna()
    print(markdown(table))
    if len(critical):
        print(f"\nsuccess and accomplished: fault.critical = {critical.iloc[0]:g}; the rest: "
              f"{FREE:g} (out of reach)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
