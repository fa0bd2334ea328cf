"""A mission folder (docs/reference.md, Output files): its writer and its reader, side by side.

:func:`write_mission` writes summary.json (with the run's provenance), steps.parquet and
plans.parquet through the atomic writes of :mod:`missionsim.outputs`; :func:`read_mission`
reads them back and checks each file against the SHA-256 its summary names.  The writer reads
the scenario back and asks which plugins it used, so this module sits above the configuration
and the plugins, while :mod:`missionsim.outputs` (the atomic writes and the folder rule, used
by the map module too) imports neither.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

from missionsim.config import load_scenario
from missionsim.errors import MissionsimError
from missionsim.lock import make_folder
from missionsim.outputs import atomic_write_parquet, atomic_write_text, file_digest
from missionsim.provenance import chosen_components, provenance

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["read_mission", "write_mission"]


def write_mission(result: Any, out_dir: str | os.PathLike) -> Path:
    """Write summary.json (with the run's ``provenance`` before its ``config``), steps.parquet
    and plans.parquet of a mission into ``out_dir`` (summary.json last: a folder with it holds
    the whole mission)."""
    out = Path(out_dir)
    make_folder(out)
    files = {name: atomic_write_parquet(_table(result, name), out / f"{name}.parquet")
             for name in ("steps", "plans")}
    files = {f"{name}.parquet": digest for name, digest in files.items()}
    summary = dict(result.summary)
    config = summary.pop("config")  # the provenance of the run goes before its config
    summary["files"] = files
    summary["provenance"] = provenance(chosen_components([load_scenario(config)]))
    summary["config"] = config
    atomic_write_text(out / "summary.json", json.dumps(summary, indent=2, default=float) + "\n")
    return out


def _table(result: Any, name: str) -> Any:
    """A mission result's ``steps`` or ``plans`` as a pyarrow Table when it can give one (a
    :class:`~missionsim.kernel.mission.MissionResult`: no pandas import), else its DataFrame."""
    table = getattr(result, "table", None)
    return table(name) if callable(table) else getattr(result, name)


def read_mission(out: Path) -> tuple[dict[str, Any], pd.DataFrame, pd.DataFrame]:
    """The summary (without ``files``), steps and plans of a mission folder, each file checked
    against the SHA-256 its ``summary.json`` names (a summary of an earlier version names
    none).  MissionsimError (one line) for a file that is missing, unreadable or not the one
    the summary was written with (an overwrite that failed half-way)."""
    import pandas as pd
    import pyarrow

    try:
        summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    except (OSError, ValueError) as e:
        raise MissionsimError(f"{out / 'summary.json'}: cannot read the mission summary: "
                              f"{e}") from None
    if not isinstance(summary, dict) or not isinstance(summary.get("config"), dict):
        raise MissionsimError(f"{out / 'summary.json'}: not a mission summary")
    files = summary.pop("files", None) or {}
    for name in ("steps.parquet", "plans.parquet"):
        want = files.get(name) if isinstance(files, dict) else None
        if want is None:
            continue
        try:
            got = file_digest(out / name)
        except OSError as e:
            raise MissionsimError(f"{out / name}: cannot read it ({e.strerror or e}); "
                                  "run the mission again") from None
        if got != want:
            raise MissionsimError(f"{out / name}: is not the file summary.json was written with "
                                  "(its SHA-256 differs: an overwrite that failed half-way?); "
                                  "run the mission again")
    try:
        steps = pd.read_parquet(out / "steps.parquet")
        plans = pd.read_parquet(out / "plans.parquet")
    except (OSError, ValueError, pyarrow.ArrowException) as e:
        raise MissionsimError(f"{out}: cannot read the mission files: {e}") from None
    return summary, steps, plans
