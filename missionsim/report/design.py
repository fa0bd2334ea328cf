"""The analysis of a campaign design (``[design]``) in ``missionsim report``.

* Sobol: first-order, total (and with ``second_order`` second-order) indices with their
  bootstrap 95% intervals, by SALib from the per-point means over the replications;
* Morris: μ, μ* (with its bootstrap interval) and σ, by SALib;
* Latin hypercube: each output's per-point mean against each key;
* simplex: per weight triple, the mean of two outputs with its interval by map, the
  non-dominated set judged on the per-map paired differences (:func:`dominates`), ternary
  figures and the success rate over the simplex.

The indices are SALib's; nothing of them is computed here but the per-point means they are
computed from.  Written: ``sensitivity.csv`` (Sobol, Morris) or ``pareto.csv`` (simplex).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.figure import Figure
from matplotlib.tri import Triangulation

from missionsim import plugins
from missionsim.campaign.intervals import mean_ci, proportion_ci
from missionsim.outputs import atomic_save_figure, atomic_write_text
from missionsim.report.comparisons import key_label, label

DPI = 110
SENSITIVITY_CSV = "sensitivity.csv"
PARETO_CSV = "pareto.csv"
#: The bootstrap resamples of SALib's intervals.
RESAMPLES = 1000
#: The paper's four weight sets (w_time, w_terrain, w_prognosis), marked on simplex figures.
PAPER = {"s1": (1.0, 0.0, 0.0), "s2": (0.0, 1.0, 0.0), "s3": (0.0, 0.0, 1.0),
         "s4": (0.2, 0.3, 0.5)}
WEIGHTS = ("cost.w_time", "cost.w_terrain", "cost.w_prognosis")

Made = list[tuple[Path, str]]


def design_report(out: Path, runs: pd.DataFrame, manifest: dict, title: str,
                  figures: Path) -> tuple[Made, list[str]]:
    """The design's tables and figures; with the notes the index shows (what was left out)."""
    design = manifest["design"]
    metrics = list((manifest.get("report") or {}).get("metrics") or ["fault_eom_true"])
    groups = point_groups(manifest)
    seed = int(design.get("seed", 0))
    if design["method"] == "simplex":
        table = simplex_table(runs, groups, list(design["keys"]), metrics, manifest.get("maps"))
        atomic_write_text(out / PARETO_CSV, table.to_csv(index=False))
        return simplex_figures(table, list(design["keys"]), metrics, title, figures), []
    if design["method"] == "lhs":
        return lhs_figures(runs, groups, design, metrics, title, figures), []
    table, notes = sensitivity_table(runs, groups, design, metrics, seed)
    atomic_write_text(out / SENSITIVITY_CSV, table.to_csv(index=False))
    made = [(sensitivity_figure(table, m, design["method"], title,
                                figures / f"sensitivity_{m}.png"), m)
            for m in metrics if m in set(table.metric)]
    caption = ("Sobol' indices by SALib: first-order S1 and total ST per key with their "
               "bootstrap 95% intervals" if design["method"] == "sobol" else
               "Morris screening by SALib: μ* (mean absolute elementary effect, bootstrap 95% "
               "interval) against σ (spread of the effects) per key")
    return [(p, f"{caption}; {m}") for p, m in made], notes


def point_groups(manifest: dict) -> dict[str, list[str]]:
    """Case of the file -> its design points' case names, in design order (the manifest's
    cases are the (case, point) products in that order)."""
    design = manifest["design"]
    names = [c["name"] for c in manifest.get("cases", [])]
    points = int(design["points"])
    return {case: names[k * points:(k + 1) * points] for k, case in enumerate(design["cases"])}


def per_point(runs: pd.DataFrame, names: Sequence[str], metric: str) -> np.ndarray:
    """The mean of ``metric`` over each point's ok runs (``success_rate``: the share of all its
    runs that reached the goal); NaN for a point without such runs."""
    if metric == "success_rate":
        hit = (runs.outcome == "goal_reached") & (runs.status == "ok")
        means = hit.groupby(runs.case).mean()
    else:
        ok = runs[runs.status == "ok"]
        means = pd.to_numeric(ok[metric], errors="coerce").groupby(ok.case).mean()
    return means.reindex(list(names)).to_numpy(dtype=float)


# ---- Sobol and Morris -------------------------------------------------------------------------

def sensitivity_table(runs: pd.DataFrame, groups: dict[str, list[str]], design: dict,
                      metrics: Sequence[str], seed: int) -> tuple[pd.DataFrame, list[str]]:
    """Long table: case, metric, index (S1, ST, S2; mu, mu_star, sigma), key, value, conf (the
    half-width of the 95% interval SALib gives, NaN where it gives none)."""
    from missionsim.campaign.design import require_salib

    require_salib(design["method"])
    from SALib.analyze import morris, sobol

    keys = list(design["keys"])
    problem = {"num_vars": len(keys), "names": keys, "bounds": [[0.0, 1.0]] * len(keys)}
    rows: list[dict] = []
    notes: list[str] = []
    for case, names in groups.items():
        for metric in metrics:
            if metric != "success_rate" and metric not in runs:
                notes.append(f"{metric}: no such column in runs.parquet")
                continue
            y = per_point(runs, names, metric)
            if not np.isfinite(y).all():
                notes.append(f"{case}, {metric}: {int((~np.isfinite(y)).sum())} design points "
                             "have no ok run; the indices need every point")
                continue
            if np.ptp(y) == 0:
                notes.append(f"{case}, {metric}: the same value at every point; no index")
                continue
            base = {"case": case, "metric": metric}
            if design["method"] == "sobol":
                second = bool(design.get("second_order"))
                res = sobol.analyze(problem, y, calc_second_order=second,
                                    num_resamples=RESAMPLES, conf_level=0.95, seed=seed)
                for index in ("S1", "ST"):
                    for i, k in enumerate(keys):
                        rows.append({**base, "index": index, "key": k,
                                     "value": float(res[index][i]),
                                     "conf": float(res[f"{index}_conf"][i])})
                if second:
                    for i in range(len(keys)):
                        for j in range(i + 1, len(keys)):
                            rows.append({**base, "index": "S2", "key": f"{keys[i]} x {keys[j]}",
                                         "value": float(res["S2"][i, j]),
                                         "conf": float(res["S2_conf"][i, j])})
            else:
                x = np.asarray(design["unit"], dtype=float)
                res = morris.analyze(problem, x, y, num_resamples=RESAMPLES, conf_level=0.95,
                                     num_levels=int(design["levels"]), seed=seed)
                for i, k in enumerate(keys):
                    rows.append({**base, "index": "mu", "key": k, "value": float(res["mu"][i]),
                                 "conf": math.nan})
                    rows.append({**base, "index": "mu_star", "key": k,
                                 "value": float(res["mu_star"][i]),
                                 "conf": float(res["mu_star_conf"][i])})
                    rows.append({**base, "index": "sigma", "key": k,
                                 "value": float(res["sigma"][i]), "conf": math.nan})
    columns = ["case", "metric", "index", "key", "value", "conf"]
    return pd.DataFrame(rows, columns=columns), notes


def sensitivity_figure(table: pd.DataFrame, metric: str, method: str, title: str,
                       path: Path) -> Path:
    """One panel per case: S1 and ST bars with their intervals (Sobol), or μ* against σ with
    μ*'s interval (Morris)."""
    t = table[table.metric == metric]
    cases = list(dict.fromkeys(t.case))
    fig = Figure(figsize=(5.2 * len(cases), 4.4), dpi=DPI, layout="constrained")
    axes = fig.subplots(1, len(cases), squeeze=False)
    for ax, case in zip(axes[0], cases):
        c = t[t.case == case]
        if method == "sobol":
            keys = list(dict.fromkeys(c[c["index"] == "S1"].key))
            x = np.arange(len(keys))
            for shift, index, colour in ((-0.2, "S1", "tab:blue"), (0.2, "ST", "tab:orange")):
                rows = c[c["index"] == index].set_index("key").loc[keys]
                ax.bar(x + shift, rows.value, 0.4, yerr=rows.conf, capsize=3, color=colour,
                       label={"S1": "first order S1", "ST": "total ST"}[index])
            ax.set_xticks(x, [k.split(".")[-1] for k in keys], rotation=20)
            ax.set_xlabel("design key (section.key) [-]")
            ax.set_ylabel("Sobol' index [-], 95% bootstrap interval")
            ax.axhline(0, color="0.5", lw=0.6)
            ax.legend(fontsize=8)
        else:
            mu = c[c["index"] == "mu_star"].set_index("key")
            sigma = c[c["index"] == "sigma"].set_index("key").loc[mu.index]
            ax.errorbar(mu.value, sigma.value, xerr=mu.conf, fmt="o", capsize=3)
            for k in mu.index:
                ax.annotate(k.split(".")[-1], (mu.value[k], sigma.value[k]), fontsize=8,
                            xytext=(4, 4), textcoords="offset points")
            ax.set_xlabel(f"μ* of {label(metric)} (per key's range)")
            ax.set_ylabel(f"σ of {label(metric)} (per key's range)")
        ax.set_title(case, fontsize=9)
    fig.suptitle(f"{title}: {method} sensitivity of {metric}", fontsize=10)
    atomic_save_figure(fig, path)
    return path


def lhs_figures(runs: pd.DataFrame, groups: dict[str, list[str]], design: dict,
                metrics: Sequence[str], title: str, figures: Path) -> Made:
    """Each output's per-point mean against each key of a Latin hypercube, one colour a case."""
    keys = list(design["keys"])
    made: Made = []
    for metric in metrics:
        if metric != "success_rate" and metric not in runs:
            continue
        fig = Figure(figsize=(3.6 * len(keys), 3.6), dpi=DPI, layout="constrained")
        axes = fig.subplots(1, len(keys), squeeze=False)
        for case, names in groups.items():
            y = per_point(runs, names, metric)
            first = runs.drop_duplicates("case").set_index("case")
            for ax, k in zip(axes[0], keys):
                ax.plot(first.loc[names, k].to_numpy(dtype=float), y, "o", ms=3, label=case)
        for ax, k in zip(axes[0], keys):
            if design["keys"][k].get("log"):
                ax.set_xscale("log")
            ax.set_xlabel(key_label(k), fontsize=8)
            ax.set_ylabel(f"{label(metric)}, mean per point", fontsize=8)
        axes[0][0].legend(fontsize=7)
        fig.suptitle(f"{title}: {metric} over the Latin hypercube", fontsize=10)
        path = figures / f"lhs_{metric}.png"
        atomic_save_figure(fig, path)
        made.append((path, f"The mean of {metric} per design point against each key"))
    return made


# ---- simplex ----------------------------------------------------------------------------------

def _better(metric: str, d: float) -> float:
    """A paired difference a - b turned so that negative means ``a`` is better."""
    return -d if plugins.metric(metric).direction == "higher" else d


def paired_difference(a: np.ndarray, b: np.ndarray,
                      units: np.ndarray | None) -> tuple[float, float, float]:
    """The mean paired difference a - b of two points' values (aligned by replication, NaN
    where a run is missing or not ok) over the replications both ran (same map, same noise
    under common random numbers) with its 95% interval, the map ``units`` as clusters (t over
    the maps, cluster-robust; every pair its own unit without them)."""
    d = a - b
    keep = np.isfinite(d)
    _, mean, _, low, high = mean_ci(d[keep], None if units is None else units[keep])
    return mean, low, high


def _values(runs: pd.DataFrame, metric: str) -> pd.Series:
    if metric == "success_rate":
        v = ((runs.outcome == "goal_reached") & (runs.status == "ok")).astype(float)
    else:
        v = pd.to_numeric(runs[metric], errors="coerce").where(runs.status == "ok")
    return pd.Series(v.to_numpy(dtype=float), index=runs.replication.to_numpy())


def dominates(diffs: Sequence[tuple[str, float, float, float]]) -> bool:
    """Whether a point dominates another given, per output, (metric, mean, low, high) of their
    paired difference a - b: no worse on average in any output and better in at least one with
    the whole 95% interval on the better side of zero."""
    signed = []
    for metric, mean, low, high in diffs:
        lo, hi = sorted((_better(metric, low), _better(metric, high)))
        signed.append((_better(metric, mean), lo, hi))
    if not all(math.isfinite(m) for m, _, _ in signed):
        return False
    return all(m <= 0 for m, _, _ in signed) and any(hi < 0 for _, _, hi in signed)


def pareto_front(runs: pd.DataFrame, names: Sequence[str], metrics: Sequence[str],
                 maps: int | None) -> dict[str, list[str]]:
    """Point -> the points that dominate it (:func:`dominates`); the front is those with none."""
    reps = np.unique(runs.replication.to_numpy())
    units = reps % maps if maps and maps > 1 else None
    by = {n: {m: _values(g, m).reindex(reps).to_numpy(dtype=float) for m in metrics}
          for n, g in runs.groupby("case", sort=False) if n in set(names)}
    dominated: dict[str, list[str]] = {n: [] for n in names}
    for a in names:
        for b in names:
            if a == b or a not in by or b not in by:
                continue
            diffs = [(m, *paired_difference(by[a][m], by[b][m], units)) for m in metrics]
            if dominates(diffs):
                dominated[b].append(a)
    return dominated


def simplex_table(runs: pd.DataFrame, groups: dict[str, list[str]], keys: list[str],
                  metrics: Sequence[str], maps: int | None) -> pd.DataFrame:
    """One row per (case, weight triple): the weights, each output's mean and 95% interval by
    map, the success rate and its interval, ``front`` and ``dominated_by``."""
    from missionsim.campaign.intervals import map_units

    rows = []
    for case, names in groups.items():
        dominated = pareto_front(runs, names, metrics, maps)
        for name in names:
            g = runs[runs.case == name]
            if g.empty:
                continue
            row: dict = {"case": case, "point": name,
                         **{k: float(g[k].iloc[0]) for k in keys}, "runs": len(g)}
            units = map_units(g)
            ok = (g.status == "ok").to_numpy()
            for m in metrics:
                v = _values(g, m).to_numpy()
                _, mean, _, low, high = mean_ci(v, units)
                row.update({f"{m}_mean": mean, f"{m}_ci95_low": low, f"{m}_ci95_high": high})
            hit = ((g.outcome == "goal_reached").to_numpy() & ok)
            low, high = proportion_ci(hit, units)
            row.update({"success_rate": float(hit.mean()), "success_ci95_low": low,
                        "success_ci95_high": high, "front": not dominated[name],
                        "dominated_by": " ".join(dominated[name])})
            rows.append(row)
    return pd.DataFrame(rows)


def ternary_xy(weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Barycentric (w1, w2, w3) to the plane: w1 = 1 at (0, 0), w2 = 1 at (1, 0), w3 = 1 at
    (1/2, √3/2)."""
    w = np.asarray(weights, dtype=float)
    return w[:, 1] + w[:, 2] / 2, w[:, 2] * math.sqrt(3) / 2


def simplex_figures(table: pd.DataFrame, keys: list[str], metrics: Sequence[str], title: str,
                    figures: Path) -> Made:
    """A ternary figure per output (and of the success rate when it is below 1 anywhere), and
    the trade-off of the two outputs with the front marked."""
    made: Made = []
    shown = [*metrics]
    if (table.success_rate < 1).any():
        shown.append("success_rate")
    if len(keys) == 3:
        for m in shown:
            path = figures / f"simplex_{m}.png"
            ternary_figure(table, keys, m, title, path)
            made.append((path, f"{m} over the weight simplex (mean per triple); ringed: the "
                         "non-dominated triples (paired differences by map); letters: the "
                         "paper's weight sets"))
    path = figures / "pareto.png"
    tradeoff_figure(table, keys, metrics, title, path)
    made.append((path, f"{metrics[0]} against {metrics[1]} per weight triple (mean, 95% interval "
                 "by map); the non-dominated set in colour"))
    return made


def _column(table: pd.DataFrame, metric: str) -> str:
    return "success_rate" if metric == "success_rate" else f"{metric}_mean"


def ternary_figure(table: pd.DataFrame, keys: list[str], metric: str, title: str,
                   path: Path) -> Path:
    cases = list(dict.fromkeys(table.case))
    fig = Figure(figsize=(5.6 * len(cases), 4.8), dpi=DPI, layout="constrained")
    axes = fig.subplots(1, len(cases), squeeze=False)
    for ax, case in zip(axes[0], cases):
        t = table[table.case == case]
        x, y = ternary_xy(t[keys].to_numpy())
        z = t[_column(t, metric)].to_numpy(dtype=float)
        keep = np.isfinite(z)
        tri = Triangulation(x[keep], y[keep])
        scale = ({"vmin": 0.0, "vmax": 1.0} if plugins.metric(metric).unit == "fraction"
                 else {})
        art = ax.tripcolor(tri, z[keep], shading="gouraud", cmap="viridis", **scale)
        ax.scatter(x, y, c="w", s=6)
        front = t.front.to_numpy(dtype=bool)
        ax.scatter(x[front], y[front], s=70, facecolors="none", edgecolors="red", lw=1.4,
                   label="non-dominated")
        if tuple(keys) == WEIGHTS:
            for name, w in PAPER.items():
                px, py = ternary_xy(np.array([w]))
                ax.annotate(name, (px[0], py[0]), fontsize=9, weight="bold", color="k",
                            xytext=(5, -10), textcoords="offset points")
        ax.plot([0, 1, 0.5, 0], [0, 0, math.sqrt(3) / 2, 0], color="k", lw=0.8)
        ax.text(-0.02, -0.05, f"{keys[0]} = 1", ha="center", va="top", fontsize=8)
        ax.text(1.02, -0.05, f"{keys[1]} = 1", ha="center", va="top", fontsize=8)
        ax.text(0.5, math.sqrt(3) / 2 + 0.03, f"{keys[2]} = 1", ha="center", fontsize=8)
        ax.set_xlabel(f"{keys[1]} + {keys[2]} / 2 (barycentric) [-]", fontsize=8)
        ax.set_ylabel(f"{keys[2]} · √3/2 (barycentric) [-]", fontsize=8)
        ax.set_aspect("equal")
        ax.set_xlim(-0.1, 1.1)
        ax.set_ylim(-0.12, 1.0)
        fig.colorbar(art, ax=ax, shrink=0.8, label=label(metric))
        ax.set_title(case, fontsize=9)
        ax.legend(fontsize=7, loc="upper right")
    fig.suptitle(f"{title}: {metric} over the weight simplex", fontsize=10)
    atomic_save_figure(fig, path)
    return path


def tradeoff_figure(table: pd.DataFrame, keys: list[str], metrics: Sequence[str], title: str,
                    path: Path) -> Path:
    a, b = metrics[:2]
    cases = list(dict.fromkeys(table.case))
    fig = Figure(figsize=(5.6 * len(cases), 4.6), dpi=DPI, layout="constrained")
    axes = fig.subplots(1, len(cases), squeeze=False)
    for ax, case in zip(axes[0], cases):
        t = table[table.case == case]
        for front, style in ((False, dict(color="0.6", ms=3)), (True, dict(color="tab:red",
                                                                          ms=5))):
            s = t[t.front == front]
            ca, cb = _column(s, a), _column(s, b)
            xerr = None if a == "success_rate" else np.abs(
                s[[f"{a}_ci95_low", f"{a}_ci95_high"]].to_numpy().T - s[ca].to_numpy())
            yerr = None if b == "success_rate" else np.abs(
                s[[f"{b}_ci95_low", f"{b}_ci95_high"]].to_numpy().T - s[cb].to_numpy())
            ax.errorbar(s[ca], s[cb], xerr=xerr, yerr=yerr, fmt="o", lw=0.6, capsize=0,
                        label="non-dominated" if front else "dominated", **style)
            if front and len(s) <= 12:  # more would hide each other: pareto.csv has them
                for _, row in s.iterrows():
                    ax.annotate("(" + ", ".join(f"{row[k]:g}" for k in keys) + ")",
                                (row[ca], row[cb]), fontsize=6, xytext=(3, 3),
                                textcoords="offset points")
        if tuple(keys) == WEIGHTS:  # the paper's weight sets
            for name, w in PAPER.items():
                at = np.all(np.isclose(t[list(keys)].to_numpy(), w), axis=1)
                if at.any():
                    row = t[at].iloc[0]
                    ax.annotate(name, (row[_column(t, a)], row[_column(t, b)]), fontsize=9,
                                weight="bold", xytext=(6, -12), textcoords="offset points")
        ax.set_xlabel(label(a))
        ax.set_ylabel(label(b))
        ax.set_title(f"{case}: weights ({', '.join(k.split('.')[-1] for k in keys)})",
                     fontsize=9)
        ax.legend(fontsize=7)
    fig.suptitle(f"{title}: the trade-off over the simplex", fontsize=10)
    atomic_save_figure(fig, path)
    return path
