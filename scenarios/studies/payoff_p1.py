"""The p1 of study (b) (scenarios/studies/payoff.toml): for each damage exponent p3, the Paris
coefficient that keeps the terrain-optimal planner's median damage drive at the paper's.

The terrain-optimal path does not depend on the fault model (its cost has no prognosis term and
the RUL constraint cannot bind at ``fault.critical`` = 1e300), so on each of the study's 50 maps
its damage drive is p1 * S(p3), S(p3) = sum of L^p3 dt along that path.  With p1 = 1 a mission
reports S(p3) as its ``damage``; then

    p1(p3) = 5e-5 * median_maps S(3) / median_maps S(p3)

keeps the median damage at the paper's (p1 = 5e-5, p3 = 3).  Run it to print the values:

    python scenarios/studies/payoff_p1.py
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

import missionsim
from missionsim.campaign import seeds

HERE = Path(__file__).resolve().parent
BASE = HERE.parent / "table1_base.toml"
P1, P3 = 5e-5, 3.0  # the paper's
EXPONENTS = (1.0, 2.0, 3.0, 4.0, 5.0)
MASTER, MAPS = 2011, 50  # the study's master seed and maps


def path_sums(exponents=EXPONENTS, maps: int = MAPS, master: int = MASTER) -> dict[float, np.ndarray]:
    """S(p3) of the terrain-optimal path on each of the study's maps."""
    base = missionsim.load_scenario(BASE).replace(**{
        "cost.w_time": 0.0, "cost.w_terrain": 1.0, "cost.w_prognosis": 0.0,
        "fault.p1": 1.0, "fault.critical": 1e300})
    out = {}
    for p3 in exponents:
        out[p3] = np.array([
            missionsim.run_mission(base.replace(**{"fault.p3": p3,
                                                   "map.seed": seeds.map_seed(master, m)})
                                   ).summary["damage"] for m in range(maps)])
    return out


def rescaled_p1(exponents=EXPONENTS, maps: int = MAPS) -> dict[float, float]:
    """p1(p3), rounded to 4 significant digits (the values the study file holds)."""
    sums = path_sums(tuple(sorted({*exponents, P3})), maps)
    ref = np.median(sums[P3])
    return {p3: float(f"{P1 * ref / np.median(sums[p3]):.4g}") for p3 in exponents}


if __name__ == "__main__":
    values = rescaled_p1()
    print('"fault.p3" = [' + ", ".join(f"{p:g}" for p in values) + "]")
    print('"fault.p1" = { with = "fault.p3", values = ['
          + ", ".join(f"{v:.4g}" for v in values.values()) + "] }")
    sys.exit(0)
