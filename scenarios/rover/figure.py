"""The rover study's figure (docs/results.md): success rate and mission accomplished against
the battery's initial charge, per weight set, one column per planner.when_infeasible rule.

    python scenarios/rover/figure.py reports/rover-charge docs/img/results/rover_charge.png
"""

from __future__ import annotations

import sys

import matplotlib
import numpy as np
import pandas as pd
from scipy.stats import norm

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

CASES = ("s1-time", "s2-terrain", "s3-prognosis", "s4-weighted")
X = "fault.parameters.x0.qb"


def wilson(p: np.ndarray, n: np.ndarray, z: float) -> tuple[np.ndarray, np.ndarray]:
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return centre - half, centre + half


def main(folder: str, out: str) -> None:
    runs = pd.read_parquet(f"{folder}/runs.parquet")
    runs["success"] = (runs.outcome == "goal_reached").astype(float)
    z = float(norm.ppf(0.975))
    rules = ("accomplish", "least_cost")
    fig, axes = plt.subplots(2, 2, figsize=(10, 7), sharex=True)
    for j, rule in enumerate(rules):
        for case, off in zip(CASES, (-12, -4, 4, 12)):
            d = runs[(runs["planner.when_infeasible"] == rule) & (runs.case == case)]
            g = d.groupby(X)
            q = np.array(sorted(d[X].unique()), dtype=float) + off
            n = g.success.count().to_numpy(dtype=float)
            p = g.success.mean().to_numpy()
            lo, hi = wilson(p, n, z)
            axes[0, j].errorbar(q, p, yerr=[np.maximum(p - lo, 0), np.maximum(hi - p, 0)],
                                marker="o", capsize=3, label=case)
            a = g.accomplished.mean().to_numpy()
            se = g.accomplished.std().fillna(0).to_numpy() / np.sqrt(n)
            axes[1, j].errorbar(q, a, yerr=z * se, marker="o", capsize=3, label=case)
        axes[0, j].set_title(f"planner.when_infeasible = {rule}")
        axes[0, j].set_ylabel("success rate (goal reached) [-]")
        axes[1, j].set_ylabel("mission accomplished [-]")
        axes[1, j].set_xlabel("initial charge qb of BatteryCircuit [C]")
        for i in range(2):
            axes[i, j].set_ylim(-0.05, 1.05)
            axes[i, j].grid(alpha=0.3)
    axes[0, 0].legend(loc="lower right")
    n_maps = int(runs["map.seed"].nunique())
    fig.suptitle(f"Rover on ProgPy's BatteryCircuit, {n_maps} random maps per point "
                 "(95% intervals: Wilson; mean ± 1.96 se)")
    fig.tight_layout()
    fig.savefig(out, dpi=110)


if __name__ == "__main__":
    main(*sys.argv[1:3])
