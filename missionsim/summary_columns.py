"""What each entry of a mission's summary.json means, and its unit: (meaning, unit) by key.

The reference page (:mod:`missionsim.reference`, docs/reference.md) lists them, and the report's
summary tables show the units beside the values; this module imports nothing, so that both can.
"""

from __future__ import annotations

#: summary.json key -> (meaning, unit); "" for none.
SUMMARY_COLUMNS: dict[str, tuple[str, str]] = {
    "name": ("the scenario's name", ""),
    "seed": ("the noise seed the mission ran with", ""),
    "outcome": ("goal_reached, no_route, end_of_life (the true fault reached critical) or "
                "step_limit", ""),
    "path_length": ("length driven", "cells"),
    "mission_time": ("arrival time (or the end time when the goal was not reached)", "s"),
    "travel_steps": ("health ticks", "ticks"),
    "terrain_cost": ("sum of terrain x length driven", "terrain x cells"),
    "damage": ("the fault model's damage drive applied (Paris: p1 sum L^p3 dt)", ""),
    "fault_eom_mean": ("the estimate of the fault at the end", "fault units"),
    "fault_eom_var": ("its variance", "fault units^2"),
    "fault_eom_true": ("the true fault at the end", "fault units"),
    "replans": ("replanning points", ""),
    "infeasible_replans": ("replans where no plan was feasible", ""),
    "accomplished": ("1 - d(end)/d(start), d the corner-graph distance to the goal on the "
                     "true map; 1 at the goal", "fraction"),
    "coverage": ("share of the mission's replans whose FVaR_alpha (plan_fvar) covered the "
                 "true end fault, among those where it is known (plans.parquet covered)",
                 "fraction"),
    "pit_first": ("PIT of the true end fault at the first replan (plans.parquet pit)", ""),
    "pit_mid": ("PIT at the middle replan (row replans // 2)", ""),
    "pit_last": ("PIT at the last replan", ""),
    "covered_first": ("covered at the first replan: 1 or 0, NaN when unknown", ""),
    "covered_mid": ("covered at the middle replan (row replans // 2)", ""),
    "covered_last": ("covered at the last replan", ""),
    "sharpness_first": ("plan_fvar at the first replan / the true end fault (goal_reached "
                        "and a positive truth, else NaN); 1 is the sharpest that covers",
                        ""),
    "rul_coverage": ("end_of_life: share of replans whose true RUL was at or after the "
                     "predicted plan_rul (plans.parquet rul_covered); else NaN",
                     "fraction"),
    "rul_alpha_lambda": ("end_of_life: ProgPy's alpha-lambda accuracy (alpha = 0.2, lambda "
                         "= 0.5): 1 when plan_rul at the first replan at or after t_lambda "
                         "= t_first + lambda (t_eol - t_first) is within +-alpha rul_true, "
                         "else 0; NaN otherwise", ""),
    "rul_horizon": ("end_of_life: ProgPy's prognostic horizon, t_eol - t of the first "
                    "replan whose plan_rul is within +-alpha rul_true (alpha = 0.2); NaN "
                    "when none is or otherwise", "s"),
    "map_draws": ("draws a random map took to connect start and goal", ""),
    "wall_time_s": ("wall time of the mission", "s"),
    "files": ("the SHA-256 of steps.parquet and plans.parquet as this summary was "
              "written with them; missionsim.load, report and compare refuse a folder "
              "whose files differ", ""),
    "provenance": ("missionsim's and Python's versions and the plugin distributions "
                   "used", ""),
    "config": ("the resolved scenario exactly as run (--seed and --set included)", ""),
}
