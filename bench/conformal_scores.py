"""The conformal scores compared (docs/design.md, "Unseen terrain in the prediction").

    python bench/conformal_scores.py [--missions 300] [--workers 2]

Flies N missions of scenarios/table1_base.toml with the s3 weights, the ``frequencies``
estimator and the point-value prediction, on random maps 9000 .. 9000 + N - 1 (none of the
shipped scenarios'), calibrates four conformal scores on the first half and reports on the
second half: coverage of the calibrated FVaR95 at the first and middle replans and the median
calibrated FVaR95 / true end fault there (the sharpness), with the 20 progress bins of
:mod:`missionsim.kernel.conformal`.  Also prints how well the point prediction's log
correlates with the log of the truth at those replans.
"""

from __future__ import annotations

import argparse
import math
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

import missionsim
from missionsim.kernel.conformal import table_of
from missionsim.planning.uncertainty import conformal_quantile, progress_of

ROOT = Path(__file__).resolve().parents[1]


def _mission(i: int) -> dict | None:
    sc = missionsim.load_scenario(ROOT / "scenarios/table1_base.toml")
    sc = sc.replace(**{"cost.w_time": 0.0, "cost.w_terrain": 0.0, "cost.w_prognosis": 1.0,
                       "estimator.method": "frequencies", "map.seed": 9000 + i,
                       "name": f"score-{i}"})
    r = missionsim.run_mission(sc, seed=i)
    if r.summary["outcome"] != "goal_reached":
        return None
    p = r.plans
    start, goal = tuple(sc.vehicle.start), tuple(sc.vehicle.goal)
    return {"truth": float(r.summary["fault_eom_true"]),
            "m0": p.estimate_mean.to_numpy(), "fvar": p.plan_fvar.to_numpy(),
            "progress": np.array([progress_of((x, y), start, goal)  # type: ignore[arg-type]
                                  for x, y in zip(p.x, p.y)])}


#: score name -> (score of a replan, calibrated FVaR from the bin's conformal quantile q)
SCORES = {
    "ratio (truth - m0) / (FVaR - m0)": (lambda y, m0, f: (y - m0) / (f - m0),
                                         lambda q, m0, f: m0 + q * (f - m0)),
    "additive truth - FVaR": (lambda y, m0, f: y - f, lambda q, m0, f: f + q),
    "remaining damage truth - m0": (lambda y, m0, f: y - m0, lambda q, m0, f: m0 + q),
}


def _loglinear(cal: list[dict], test: list[tuple[dict, int]]) -> np.ndarray:
    """Per progress bin: log(truth - m0) = a + b log(FVaR - m0) + e by least squares, and the
    conformal quantile of e."""
    prog = np.concatenate([r["progress"] for r in cal])
    x = np.concatenate([np.log(r["fvar"] - r["m0"]) for r in cal])
    y = np.concatenate([np.log(np.maximum(r["truth"] - r["m0"], 1e-12)) for r in cal])
    edges = np.linspace(0, 1, 21)
    which = np.clip(np.searchsorted(edges, prog, side="right") - 1, 0, 19)
    out = []
    for r, k in test:
        b_ = min(max(int(np.searchsorted(edges, r["progress"][k], side="right")) - 1, 0), 19)
        sel = which == b_
        slope, icpt = np.polyfit(x[sel], y[sel], 1)
        slope = max(slope, 0.05)
        q = conformal_quantile(np.sort(y[sel] - (icpt + slope * x[sel])), 0.95)
        out.append(r["m0"][k] + math.exp(icpt + slope * math.log(r["fvar"][k] - r["m0"][k]) + q))
    return np.array(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--missions", type=int, default=300)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    with ProcessPoolExecutor(args.workers) as pool:
        rows = [r for r in pool.map(_mission, range(args.missions)) if r is not None]
    half = len(rows) // 2
    cal, test = rows[:half], rows[half:]
    truth = np.array([r["truth"] for r in test])
    print(f"{len(rows)} missions reached the goal: {len(cal)} calibrate, {len(test)} test")
    print(f"{'score':38s} {'cover first':>11s} {'cover mid':>9s} {'sharp first':>11s} "
          f"{'sharp mid':>9s}")
    at = {"first": [(r, 0) for r in test], "mid": [(r, r["m0"].size // 2) for r in test]}
    for name, (score, calibrated) in SCORES.items():
        table = table_of(np.concatenate([r["progress"] for r in cal]),
                         np.concatenate([score(r["truth"], r["m0"], r["fvar"]) for r in cal]),
                         len(cal))
        cells = []
        for where in ("first", "mid"):
            f = np.array([calibrated(conformal_quantile(
                table.scores[table.bin_of(r["progress"][k])], 0.95), r["m0"][k], r["fvar"][k])
                for r, k in at[where]])
            cells.append((np.mean(truth <= f), np.median(f / truth)))
        print(f"{name:38s} {cells[0][0]:11.3f} {cells[1][0]:9.3f} {cells[0][1]:11.2f} "
              f"{cells[1][1]:9.2f}")
    cells = []
    for where in ("first", "mid"):
        f = _loglinear(cal, at[where])
        cells.append((np.mean(truth <= f), np.median(f / truth)))
    print(f"{'log-linear regression per bin':38s} {cells[0][0]:11.3f} {cells[1][0]:9.3f} "
          f"{cells[0][1]:11.2f} {cells[1][1]:9.2f}")
    every = np.array([r["truth"] for r in rows])
    for where, k_of in (("first", lambda r: 0), ("middle", lambda r: r["m0"].size // 2)):
        pred = np.array([r["fvar"][k_of(r)] for r in rows])
        print(f"corr(log point FVaR, log truth) at the {where} replan: "
              f"{np.corrcoef(np.log(pred), np.log(every))[0, 1]:.2f}")
    q = np.quantile(every, [0.5, 0.95])
    print(f"end fault over maps: median {q[0]:.1f}, 95% {q[1]:.1f}, q95 / q50 {q[1] / q[0]:.2f}")


if __name__ == "__main__":
    main()
