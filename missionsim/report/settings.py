"""What differs between result folders: their settings as flat ``name -> value`` texts, and the
rows where the folders disagree (``missionsim compare``'s settings diff, ``settings.csv``).

A campaign's settings are its base scenario as it ran (``scenario: key``; a ``--set`` is in
it), the keys of its archived campaign file (``campaign: key``), its cases' overrides (``case
NAME: key``) and the plugins of its provenance; a mission's are its scenario as run, its seed
and its plugins.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import pandas as pd

#: The settings diff of a comparison folder.
SETTINGS_CSV = "settings.csv"


def flat(data: Any, prefix: str = "") -> dict[str, str]:
    """A nested mapping as dotted keys -> value text (lists and scalars as JSON)."""
    if isinstance(data, dict):
        out: dict[str, str] = {}
        for k, v in data.items():
            out.update(flat(v, f"{prefix}{k}." if prefix or k else ""))
        if not data and prefix:
            out[prefix[:-1]] = "{}"
        return out
    return {prefix[:-1]: json.dumps(data, default=str)}


def settings_diff(labels: Sequence[str], settings: Sequence[dict[str, str]]) -> pd.DataFrame:
    """One row per setting whose value is not the same in every folder (``–``: absent)."""
    keys = list(dict.fromkeys(k for s in settings for k in s))
    rows = [{"setting": k, **{label: s.get(k, "–") for label, s in zip(labels, settings)}}
            for k in keys if len({s.get(k, "–") for s in settings}) > 1]
    return pd.DataFrame(rows, columns=["setting", *labels])


def _plugins(provenance: Any) -> dict[str, str]:
    """The plugins and versions a result's provenance lists, as settings."""
    if not isinstance(provenance, dict):
        return {}
    out = {f"plugin {k}": str(v) for k, v in (provenance.get("plugins") or {}).items()}
    for k in ("missionsim", "python"):
        if k in provenance:
            out[f"version of {k}"] = str(provenance[k])
    return out


def campaign_settings(folder: Path, manifest: dict) -> dict[str, str]:
    """What made a campaign, as settings: the base scenario as it ran (``scenario: key``;
    ``--set`` included), the campaign file's own keys (``campaign: seed``, ``replications``,
    ``maps``, the sweep, ...), every case's overrides (``case NAME: key``) and the plugins."""
    import tomllib

    out = {f"scenario: {k}": v for k, v in flat(manifest.get("base", {})).items()}
    for key, value in (manifest.get("set") or {}).items():  # where a campaign records them
        out[f"--set {key}"] = json.dumps(value, default=str)
    try:
        spec = tomllib.loads((folder / "campaign.toml").read_text(encoding="utf-8-sig"))
    except (OSError, ValueError):
        spec = {k: manifest.get(k) for k in ("replications", "maps", "sweep")}
    spec = {k: v for k, v in spec.items() if k not in ("case", "name", "scenario", "report")}
    out.update({f"campaign: {k}": v for k, v in flat(spec).items()})
    for case in manifest.get("cases") or []:
        overrides = case.get("overrides") or {}
        out[f"case {case.get('name')}"] = "defined"
        out.update({f"case {case.get('name')}: {k}": json.dumps(v, default=str)
                    for k, v in overrides.items()})
    out.update(_plugins(manifest.get("provenance")))
    return out


def mission_settings(summary: dict) -> dict[str, str]:
    """What made a mission: its scenario as run (``scenario: key``) and its plugins."""
    out = {f"scenario: {k}": v for k, v in flat(summary.get("config", {})).items()}
    out["seed"] = json.dumps(summary.get("seed"))
    out.update(_plugins(summary.get("provenance")))
    return out
