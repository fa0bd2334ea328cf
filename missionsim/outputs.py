"""The files of a mission (SPEC 3.4): summary.json, steps.parquet, plans.parquet."""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

import pandas as pd


def file_mode() -> int:
    """The mode a new file gets under this process's umask (0644 under umask 022): the
    temporary files below start 0600 (mkstemp) and take it before they are renamed."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def atomic_write_text(path: Path, text: str) -> None:
    """Write a file so that a reader (or a resumed campaign) sees all of it or nothing."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        os.chmod(tmp, file_mode())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def atomic_write_parquet(frame: pd.DataFrame, path: Path) -> None:
    """Write a DataFrame to parquet atomically (a reader never sees half a file)."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    try:
        frame.to_parquet(tmp, index=False)
        os.chmod(tmp, file_mode())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_mission(result, out_dir: str | Path) -> Path:
    """Write summary.json (with the ``provenance`` of the run before its ``config``),
    steps.parquet and plans.parquet of a mission into ``out_dir``."""
    from missionsim.config import load_scenario
    from missionsim.provenance import chosen_components, provenance

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    summary = dict(result.summary)
    config = summary.pop("config")
    summary["provenance"] = provenance(chosen_components([load_scenario(config)]))
    summary["config"] = config
    atomic_write_text(out / "summary.json", json.dumps(summary, indent=2, default=float) + "\n")
    atomic_write_parquet(result.steps, out / "steps.parquet")
    atomic_write_parquet(result.plans, out / "plans.parquet")
    return out
