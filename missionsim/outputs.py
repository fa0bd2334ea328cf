"""The files of a mission (docs/reference.md, Output files): summary.json, steps.parquet, plans.parquet; atomic writes,
and the checks that keep a mission from overwriting files that are not its own."""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from missionsim.errors import MissionsimError, option
from missionsim.lock import FolderLock, make_folder

#: The files a mission writes; ``summary.json`` (with its ``config`` and ``outcome``) marks a
#: mission folder, the only kind whose files a mission overwrites.
MISSION_FILES = ("summary.json", "steps.parquet", "plans.parquet")
CAMPAIGN_MANIFEST = "campaign.json"


def json_default(v: Any) -> Any:
    """``json.dumps(default=...)`` for numpy scalars and paths."""
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, Path):
        return str(v)
    raise TypeError(f"not JSON serialisable: {type(v).__name__}")


def _atomic(path: Path, write: Callable[[str], None]) -> None:
    """Write ``path`` through a temp file in its folder and a rename; an OSError names ``path``."""
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
        os.close(fd)
    except OSError as e:
        raise _naming(e, path) from None
    try:
        write(tmp)
        os.chmod(tmp, file_mode())  # mkstemp's 0600 -> what the umask gives a new file
        os.replace(tmp, path)
    except OSError as e:
        Path(tmp).unlink(missing_ok=True)
        raise _naming(e, path) from None
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _naming(e: OSError, path: Path) -> OSError:
    """The OSError ``e`` about ``path`` (not about a temp file, or about nothing)."""
    return OSError(e.errno, e.strerror or str(e), os.fspath(path))


def file_mode() -> int:
    """The mode a new file gets under this process's umask (0644 under umask 022): the
    temporary files below start 0600 (mkstemp) and take it before they are renamed."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def atomic_write_text(path: Path, text: str) -> None:
    """Write a file so that a reader (or a resumed campaign) sees all of it or nothing."""
    def write(tmp: str) -> None:
        with open(tmp, "w", encoding="utf-8") as fh:
            fh.write(text)
    _atomic(path, write)


def atomic_write_parquet(frame: pd.DataFrame, path: Path) -> None:
    """Write a DataFrame to parquet atomically (a reader never sees half a file)."""
    _atomic(path, lambda tmp: frame.to_parquet(tmp, index=False))


def is_mission_folder(out: Path) -> bool:
    """Whether ``out/summary.json`` is a mission summary that missionsim wrote."""
    try:
        summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    return (isinstance(summary, dict) and isinstance(summary.get("config"), dict)
            and "outcome" in summary)


def check_mission_folder(out: Path) -> None:
    """Raise MissionsimError unless a mission may write ``out``: absent, or a folder that holds
    none of a mission's file names, or a mission folder."""
    if out.exists() and not out.is_dir():
        raise MissionsimError(f"{out}: exists and is not a folder; choose another {option('out')}")
    if not out.is_dir():
        return
    if (out / CAMPAIGN_MANIFEST).exists():
        raise MissionsimError(f"{out}: is a campaign folder ({CAMPAIGN_MANIFEST}); a mission "
                              f"needs a folder of its own: choose another {option('out')}")
    clash = [name for name in MISSION_FILES if (out / name).exists()]
    if clash and not is_mission_folder(out):
        raise MissionsimError(f"{out}: holds {clash[0]}, which is not a mission's; a mission "
                              "overwrites only the files of an earlier mission: choose another "
                              f"{option('out')}")


@contextmanager
def mission_folder(out: str | os.PathLike, what: str = "missionsim run") -> Iterator[Path]:
    """Check ``out``, create it and hold its lock while the caller writes the mission."""
    out = Path(out)
    check_mission_folder(out)
    make_folder(out)
    with FolderLock.acquire(out, what):
        check_mission_folder(out)  # again, now that nobody else writes it
        yield out


def write_mission(result: Any, out_dir: str | os.PathLike) -> Path:
    """Write summary.json (with the run's ``provenance`` before its ``config``), steps.parquet
    and plans.parquet of a mission into ``out_dir`` (summary.json last: a folder with it holds
    the whole mission)."""
    from missionsim.config import load_scenario
    from missionsim.provenance import chosen_components, provenance

    out = Path(out_dir)
    make_folder(out)
    atomic_write_parquet(result.steps, out / "steps.parquet")
    atomic_write_parquet(result.plans, out / "plans.parquet")
    summary = dict(result.summary)
    config = summary.pop("config")  # the provenance of the run goes before its config
    summary["provenance"] = provenance(chosen_components([load_scenario(config)]))
    summary["config"] = config
    atomic_write_text(out / "summary.json", json.dumps(summary, indent=2, default=float) + "\n")
    return out
