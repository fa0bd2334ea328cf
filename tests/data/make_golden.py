"""Write tests/data/golden_paper_missions.json: the plans and summaries of two noise seeds of each
of the paper's four scenarios (scenarios/paper/), as the current code computes them.

Run it only for a deliberate change of the model, and say in the commit what changed and why,
with the old and new numbers side by side (docs/results.md keeps the table):

    python tests/data/make_golden.py "what changed"
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import missionsim

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = ["s1_time", "s2_terrain", "s3_prognosis", "s4_weighted"]
SEEDS = [1, 2]
PLAN_COLUMNS = ["x", "y", "target_x", "target_y", "exec_x", "exec_y", "speed", "candidates",
                "feasible", "mode", "cost", "plan_time", "plan_terrain", "plan_fvar"]
SUMMARY_KEYS = ["outcome", "replans", "travel_steps", "path_length", "mission_time",
                "terrain_cost", "damage", "fault_eom_mean", "fault_eom_var", "fault_eom_true",
                "accomplished"]


def record(why: str) -> dict:
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT,
                            capture_output=True, text=True).stdout.strip()
    runs = []
    for name in SCENARIOS:
        sc = missionsim.load_scenario(ROOT / "scenarios" / "paper" / f"{name}.toml")
        for seed in SEEDS:
            r = missionsim.run_mission(sc, seed=seed)
            runs.append({"scenario": name, "seed": seed,
                         "summary": {k: r.summary[k] for k in SUMMARY_KEYS},
                         "plans": {c: r.plans[c].tolist() for c in PLAN_COLUMNS}})
    return {"made_by": f"missionsim after commit {commit}: {why}", "runs": runs}


if __name__ == "__main__":
    out = ROOT / "tests" / "data" / "golden_paper_missions.json"
    out.write_text(json.dumps(record(" ".join(sys.argv[1:]) or "regenerated"), indent=1) + "\n")
    print(f"wrote {out}")
