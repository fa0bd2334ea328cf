"""``missionsim report DIR``: figures and an index.html for a mission or a campaign folder."""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pandas as pd

from missionsim import plugins
from missionsim.errors import MissionsimError

if TYPE_CHECKING:  # pragma: no cover
    from missionsim.metrics import Metric

FIGURES_DIR = "figures"
PAIRED_CSV = "paired.csv"


@dataclass
class Report:
    """What :func:`make_report` wrote."""

    index: Path
    figures: list[Path]


def make_report(directory: str | os.PathLike, streamed: bool | None = None) -> Report:
    """Draw the figures of a mission folder (summary.json, steps.parquet, plans.parquet) or of a
    campaign folder (campaign.json, runs), into ``DIR/figures/`` with ``DIR/index.html``.

    A campaign's figures are drawn from streamed aggregates (:mod:`missionsim.report.streamed`)
    with ``streamed=True``, or by default (None) when its runs table would not fit the report's
    memory budget (:func:`missionsim.report.streamed.should_stream`); ``False`` holds it."""
    from missionsim.outputs import check_output_folder

    out = Path(directory)
    if (out / "campaign.json").is_file():
        check_output_folder(out, ("campaign",), "missionsim report")
        return _campaign_report(out, streamed)
    if (out / "summary.json").is_file():
        check_output_folder(out, ("mission",), "missionsim report")
        return _mission_report(out)
    raise MissionsimError(f"{out}: not a mission folder (summary.json) or a campaign folder "
                          "(campaign.json)")


def _mission_report(out: Path) -> Report:
    from missionsim.mission_files import read_mission
    from missionsim.report.calibration import mission_calibration_figure, mission_has_calibration
    from missionsim.report.figures import grid_of, mission_figure
    from missionsim.report.html import summary_table, write_index
    from missionsim.report.prognosis import prognosis_figure

    summary, steps, plans = read_mission(out)
    figures = out / FIGURES_DIR
    figures.mkdir(exist_ok=True)
    path = mission_figure(summary, steps, plans, grid_of(summary["config"]),
                          figures / "mission.png")
    made = [(path, "The mission: path over the terrain map with the observation windows, fault "
             "estimate, load and speed profiles")]
    if len(plans):
        made.append((prognosis_figure(summary, steps, plans, figures / "prognosis.png"),
                     "The prognosis at every replan against the truth: the predicted fault at "
                     "the end of the mission (mean and band up to FVaR) with the critical fault, "
                     "and the predicted RUL against the true one"))
    if mission_has_calibration(plans):
        made.append((mission_calibration_figure(summary, plans, figures / "calibration.png"),
                     "Calibration over the mission: where the true end fault fell in each "
                     "replan's prediction (PIT), the share of replans covered by FVaR, the "
                     "sharpness, and at an end of life the predicted RUL in the α-λ cone"))
    index = write_index(out, f"mission {summary['name']}", made, summary_table(summary))
    return Report(index, [p for p, _ in made])


def _campaign_report(out: Path, streamed: bool | None = None) -> Report:
    from missionsim.campaign.store import (
        read_manifest,
        read_runs,
        read_steps,
    )
    from missionsim.campaign.summary import interval_caption, summarize
    from missionsim.report.figures import campaign_figures, fault_trajectories
    from missionsim.report.html import write_index
    from missionsim.report.streamed import should_stream

    manifest = read_manifest(out)
    plugins.record_metrics(manifest.get("metrics"))  # a plugin's metrics, also uninstalled
    group_keys = manifest.get("group_keys", ["case"])
    if streamed or (streamed is None and should_stream(out, manifest)):
        return _streamed_campaign_report(out, manifest, forced=bool(streamed))
    runs = read_runs(out, manifest)  # runs.parquet, or what is on disk of an unfinished one
    if runs.empty:
        raise MissionsimError(f"{out}: the campaign has no finished runs yet")
    title = f"campaign {manifest.get('name', out.name)}"
    figures = out / FIGURES_DIR
    figures.mkdir(exist_ok=True)
    design = manifest.get("design")
    notes: list[str] = []
    if design:  # the points are many cases: the design's own figures instead of per case
        from missionsim.report.design import design_report

        made, notes = design_report(out, runs, manifest, title, figures)
    else:
        made = campaign_figures(runs, group_keys, title, figures)
        made += calibration_figures(runs, group_keys, title, manifest, figures)
    steps = None if design else read_steps(out, columns=["run", "t", "fault_true"])
    if steps is not None and len(steps):  # files per run and steps shards, in run order
        made.append((fault_trajectories(steps, runs, group_keys, title,
                                        figures / "fault_trajectories.png"),
                     "True fault over time per case"))
    spec = manifest.get("report") or {}
    if spec.get("optimum"):
        runs = with_damage_optimum(runs, manifest)
    summary = summarize(runs, group_keys, manifest.get("override_keys", []))
    made += comparison_figures(out, runs, summary, manifest, title, figures)
    tables = ["runs.parquet", "summary.csv", *(["paired.csv"] if spec.get("baseline") else []),
              *(design_tables(out) if design else [])]
    note = (f"{len(runs)} runs of {manifest.get('runs', len(runs))}; full tables: "
            f"{', '.join(tables)}.  Summary: {interval_caption(list(summary.maps))}."
            + "".join(f"  {n}." for n in notes))
    index = write_index(out, title, made, compact_summary(summary, group_keys), note,
                        settings=case_settings(manifest))
    return Report(index, [p for p, _ in made])


def _streamed_campaign_report(out: Path, manifest: dict, forced: bool) -> Report:
    """The campaign report from one pass of aggregates (:mod:`missionsim.report.streamed`)."""
    from missionsim.campaign.summary import interval_caption
    from missionsim.report.html import write_index
    from missionsim.report.streamed import budget_bytes, streamed_report, table_bytes

    group_keys = manifest.get("group_keys", ["case"])
    title = f"campaign {manifest.get('name', out.name)}"
    figures = out / FIGURES_DIR
    figures.mkdir(exist_ok=True)
    made, summary, agg, notes = streamed_report(out, manifest, title, figures)
    why = ("as asked (--streamed)" if forced else
           f"since the runs table would take about {table_bytes(out, manifest) / 2**30:.1f} GiB "
           f"held, over the report's budget of {budget_bytes() / 2**30:.1f} GiB")
    tables = ["runs.parquet", "summary.csv"]
    note = (f"Drawn from streamed aggregates {why}: one pass over the runs, per-case and per-map "
            "moments (the summary's intervals are exact), quantile sketches for the boxes, a "
            "sample of the runs for the dots.  "
            f"{agg.rows} runs of {manifest.get('runs', agg.rows)}; full tables: "
            f"{', '.join(tables)}.  Summary: {interval_caption(list(summary.maps))}."
            + "".join(f"  {n}." for n in notes))
    index = write_index(out, title, made, compact_summary(summary, group_keys), note,
                        settings=case_settings(manifest))
    return Report(index, [p for p, _ in made])


def design_tables(out: Path) -> list[str]:
    """The design analysis' tables in a campaign folder."""
    from missionsim.report.design import PARETO_CSV, SENSITIVITY_CSV

    return [name for name in (SENSITIVITY_CSV, PARETO_CSV) if (out / name).is_file()]


def calibration_figures(runs: pd.DataFrame, group_keys: list[str], title: str, manifest: dict,
                        figures: Path) -> list[tuple[Path, str]]:
    """The calibration figure of a campaign whose runs recorded PITs (none for older ones)."""
    from missionsim.report.calibration import (
        campaign_calibration,
        has_calibration,
        has_rul_calibration,
        rul_calibration,
    )

    made: list[tuple[Path, str]] = []
    if has_calibration(runs):
        risk = float((manifest.get("base", {}).get("prognosis") or {}).get("risk", 0.95))
        if "prognosis.risk" in runs and runs["prognosis.risk"].nunique() == 1:
            risk = float(runs["prognosis.risk"].iloc[0])
        path = campaign_calibration(runs, group_keys, title, risk, figures / "calibration.png")
        made.append((path, "Calibration of the predicted end-of-mission fault: reliability "
                     "diagrams (missions with PIT ≤ α against α, binomial 95% band, FVaR "
                     "coverage at the nominal α) and PIT histograms at the first, middle and "
                     "last replan"))
    if has_rul_calibration(runs):
        path = rul_calibration(runs, group_keys, title, figures / "rul_calibration.png")
        made.append((path, "The predicted RUL where the constraint bound (end of life): α-λ "
                     "accuracy, RUL coverage and prognostic horizon per case"))
    return made


def case_settings(manifest: dict) -> pd.DataFrame:
    """What each case of a campaign is: its overrides of the base scenario, the sweep (a linked
    key with the key it moves with) and the replications; empty for an older manifest."""
    cases = manifest.get("cases")
    if not cases:
        return pd.DataFrame()
    linked = manifest.get("linked", {})
    sweep = "; ".join(f"{k} in {v}" + (f" (with {linked[k]})" if k in linked else "")
                      for k, v in (manifest.get("sweep") or {}).items())
    rows = []
    for case in cases:
        overrides = ", ".join(f"{k} = {v}" for k, v in case["overrides"].items())
        rows.append({"case": case["name"], "overrides of the base scenario": overrides or "–",
                     "sweep": sweep or "–",
                     "replications": manifest.get("replications", "–")})
    return pd.DataFrame(rows)


def comparison_figures(out: Path, runs: pd.DataFrame, summary: pd.DataFrame, manifest: dict,
                       title: str, figures: Path) -> list[tuple[Path, str]]:
    """The figures of ``[report]`` and of a sweep: metrics against the swept key, paired
    differences against the baseline case (also written to ``paired.csv``), the damage against
    its full-knowledge optimum."""
    from missionsim.outputs import atomic_write_text
    from missionsim.report.comparisons import optimum_figure, paired_figure, sweep_figure
    from missionsim.report.paired import paired_differences

    spec = manifest.get("report") or {}
    group_keys = manifest.get("group_keys", ["case"])
    axes = [k for k in manifest.get("sweep_axes", group_keys[1:]) if k in runs and k != "seed"]
    x = spec.get("x") or (axes[0] if axes else None)
    facets = [k for k in axes if k != x]
    metrics = [m for m in spec.get("metrics") or ["fault_eom_true", "damage"] if m in runs]
    made: list[tuple[Path, str]] = []
    if x is not None:
        shown = list(dict.fromkeys([*metrics, "success_rate", "accomplished",
                                    *(["damage_ratio"] if "damage_ratio" in runs else [])]))
        for m in shown:
            if m != "success_rate" and f"{m}_mean" not in summary:
                continue
            made.append((sweep_figure(summary, m, x, facets, title,
                                      figures / f"sweep_{m}.png"),
                         f"{m} against {x}, per case (mean, 95% interval)"))
    if spec.get("baseline"):
        table = paired_differences(runs, spec["baseline"], metrics, axes, manifest.get("maps"))
        atomic_write_text(out / PAIRED_CSV, table.to_csv(index=False))
        for m in metrics:
            made.append((paired_figure(table, m, x, facets, title, figures / f"paired_{m}.png"),
                         f"{m} of every case paired against {spec['baseline']}: mean "
                         "difference and win rate, 95% intervals"))
    if "damage_ratio" in runs:
        made.append((optimum_figure(runs, group_keys, title, figures / "damage_optimum.png"),
                     "Executed damage over the full-knowledge damage optimum"))
    return made


def with_damage_optimum(runs: pd.DataFrame, manifest: dict) -> pd.DataFrame:
    """``runs`` with ``damage_optimum`` (each run's full-knowledge optimum on its true map,
    :func:`missionsim.report.oracle.damage_optimum`) and ``damage_ratio`` = damage / optimum."""
    from missionsim.config import apply_overrides, scenario_from_mapping
    from missionsim.report.oracle import damage_optimum

    base = manifest.get("base", {})
    keys = [k for k in manifest.get("override_keys", []) if k in runs]
    optimum = []
    for _, row in runs.iterrows():
        overrides = {k: _override_value(base, k, row[k]) for k in keys}
        data = apply_overrides(base, overrides)  # the optimum needs the map, vehicle and fault
        scenario = scenario_from_mapping({k: data[k] for k in ("map", "vehicle", "fault")})
        optimum.append(damage_optimum(scenario))
    out = runs.assign(damage_optimum=optimum)
    return out.assign(damage_ratio=out.damage / out.damage_optimum)


def _override_value(base: dict, key: str, value):
    """A runs.parquet cell as the override it was (list values are stored as JSON text)."""
    node: Any = base
    for part in key.split("."):
        node = node.get(part) if isinstance(node, dict) else None
    if isinstance(node, list) and isinstance(value, str):
        return json.loads(value)
    return value.item() if hasattr(value, "item") else value


def _rate(row: pd.Series) -> str:
    """The success rate with its 95% interval, in percent."""
    rate, low, high = row["success_rate"], row["success_ci95_low"], row["success_ci95_high"]
    if pd.isna(rate):
        return "–"
    text = f"{100 * rate:.1f}%"
    return text if pd.isna(low) else f"{text} [{100 * low:.1f}, {100 * high:.1f}]"


def compact_summary(summary: pd.DataFrame, group_keys: list[str]) -> pd.DataFrame:
    """One row per case: runs as maps × seeds, rates with the success rate's interval, and
    ``mean [95% interval]`` of the metrics of the terminal table (those declared with
    ``table``, a plugin's too; :func:`missionsim.campaign.summary.table_metrics`), each headed
    by its label and unit and written in its format (as text)."""
    from missionsim.campaign.intervals import unit_text
    from missionsim.campaign.summary import table_metrics

    def cell(row: pd.Series, m: Metric) -> str:
        n = m.name
        mean, low, high = row[f"{n}_mean"], row[f"{n}_ci95_low"], row[f"{n}_ci95_high"]
        if pd.isna(mean):
            return "–"
        return m.text(mean) if pd.isna(low) else \
            f"{m.text(mean)} [{m.text(low)}, {m.text(high)}]"

    rows = []
    for _, row in summary.iterrows():
        out = {k: row[k] for k in group_keys}
        out.update({"runs": row["runs"], "maps × seeds": unit_text(int(row["runs"]),
                                                                    int(row["maps"])),
                    "success": _rate(row), "failed": row["failed"]})
        for m in table_metrics(lambda name: f"{name}_mean" in summary):
            out[m.heading] = cell(row, m)
        rows.append(out)
    return pd.DataFrame(rows)
